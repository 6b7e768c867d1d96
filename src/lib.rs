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

/// Batch runs (studies, the TUI's re-runs) allocate and free tens of MB of
/// outputs again and again. glibc would hand that memory back to the kernel
/// after each run and fault it in again for the next (about 400 000 page
/// faults, a tenth of the CPU time of a 128-point study); keep it instead.
/// The binary calls this first thing; benchmarks call it to measure the same.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is meant to be
    // called at start, before other threads allocate.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
