//! Writing results: CSV, JSON and Rerun recordings.
#[cfg(feature = "rerun")]
pub mod rerun;
pub mod csv;
