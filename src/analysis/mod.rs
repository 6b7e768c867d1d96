//! Turning runs into the numbers the studies report.
pub mod comfort;
pub mod damage;
pub mod energy_bands;
pub mod frf;
pub mod metrics;
pub mod modes;
pub mod oat;
pub mod psd_predict;
pub mod stats;
pub mod summary;
pub mod welch;
