//! A request to stop the runs in progress (Ctrl-C in `roadrig run`): the
//! solver looks at it every [`CHECK_EVERY`] steps and returns what it has
//! simulated ([`super::SolveError::Interrupted`]), so that the command can
//! still write whole outputs of the part that ran.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Steps between two looks at the request (a power of two: a mask).
pub(crate) const CHECK_EVERY: usize = 1 << 12;

/// Ask every run in progress, and every run started later, to stop. Safe in
/// a signal handler (one atomic store).
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Whether `e` is (or was caused by) a run this request stopped, as a
/// study tells an interrupted run from one that failed.
pub fn stopped(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<super::SolveError>(),
            Some(super::SolveError::Interrupted { .. })
        )
    })
}
