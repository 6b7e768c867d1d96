//! Turning runs into the numbers the studies report.
pub mod comfort;
pub mod damage;
pub mod stats;
pub mod welch;
pub mod summary;
pub mod metrics;
pub mod modes;
pub mod frf;
pub mod psd_predict;
pub mod oat;
pub mod energy_bands;
