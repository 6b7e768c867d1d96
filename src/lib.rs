//! roadrig: a virtual test rig for vehicle–road interaction.
//!
//! The numeric core (`model`, `road`, `solve`, `analysis`, `study`) knows
//! nothing of TOML, terminals or Rerun. `preset` turns files into validated
//! models; `record` writes results (CSV, JSON, Rerun); `cli` and `tui` are the
//! front ends. See ARCHITECTURE.md.

pub mod analysis;
pub mod cli;
pub mod model;
pub mod preset;
pub mod record;
pub mod road;
pub mod run;
pub mod solve;
pub mod study;
pub mod tui;
