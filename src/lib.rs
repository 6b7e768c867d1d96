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
pub mod suggest;
pub mod tui;

/// How roadrig takes memory from glibc; the binary calls this first thing,
/// benchmarks call it to measure the same.
///
/// - Batch runs (studies, the TUI's re-runs) allocate and free tens of MB
///   of outputs again and again. glibc would hand that memory back to the
///   kernel after each run and fault it in again for the next (about
///   400 000 page faults, a tenth of the CPU time of a 128-point study);
///   keep it instead, and grow the heap by a large reserve at a time
///   (untouched, the reserve costs nothing).
/// - The heap keeps small pages. Transparent huge pages fault a long run's
///   memory in 2 MiB at a time, which pays only when the kernel has such
///   pages at hand: on a virtual machine, a run started seconds after the
///   last one waited for fresh huge pages, and the full truck's 10 km took
///   about 25 ms longer as a process than with small pages (BENCHMARKS.md).
pub fn tune_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters, meant to be set at
    // start, before other threads allocate.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, HEAP_RESERVE_BYTES as i32);
    }
}

/// How much the heap grows at a time (bytes).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const HEAP_RESERVE_BYTES: usize = 128 << 20;
