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

/// How roadrig takes memory from glibc; the binary calls this first thing,
/// benchmarks call it to measure the same.
///
/// - Batch runs (studies, the TUI's re-runs) allocate and free tens of MB
///   of outputs again and again. glibc would hand that memory back to the
///   kernel after each run and fault it in again for the next (about
///   400 000 page faults, a tenth of the CPU time of a 128-point study);
///   keep it instead.
/// - A long run's road and step grid are tens of MB that
///   one process faults in once: the heap grows by a large reserve at once,
///   all of it advised to use transparent huge pages, so those are faulted
///   in 2 MiB at a time, not 4 KiB (the full truck's 10 km: about 10 000
///   faults fewer). Untouched, the reserve costs nothing; where the
///   kernel's `transparent_hugepage` setting is `never` the advice is ignored.
pub fn tune_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters, meant to be set at
    // start, before other threads allocate. The block taken and freed is
    // the allocator's own; MADV_HUGEPAGE changes how the heap's pages are
    // backed, never what they hold (a failure only leaves small pages).
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, HEAP_RESERVE_BYTES as i32);
        // A block larger than what the heap has left grows it by the pad
        // at once; all of the heap from there may use transparent huge pages.
        let first = libc::malloc(HUGE_PAGE_BYTES);
        let end = libc::sbrk(0) as usize;
        let start = (first as usize).next_multiple_of(HUGE_PAGE_BYTES);
        if !first.is_null() && end > start {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
        libc::free(first);
    }
}

/// How much the heap grows at a time (bytes); its first growth is advised
/// to use transparent huge pages.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const HEAP_RESERVE_BYTES: usize = 128 << 20;
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const HUGE_PAGE_BYTES: usize = 2 << 20;
