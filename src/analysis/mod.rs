//! Turning runs into the numbers the studies report.
pub mod comfort;
pub mod damage;
pub mod stats;
pub mod welch;
pub mod summary;
pub mod metrics;
