//! Writing results: CSV, JSON and Rerun recordings.
pub mod csv;
pub mod file;
#[cfg(feature = "rerun")]
pub mod rerun;
