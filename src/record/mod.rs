//! Writing results: CSV, JSON and Rerun recordings.
pub mod csv;
#[cfg(feature = "rerun")]
pub mod rerun;
