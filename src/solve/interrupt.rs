//! A request to stop the runs in progress (Ctrl-C, SIGTERM or SIGHUP in
//! `roadrig run` and `roadrig study`): the solver looks at it every
//! [`CHECK_EVERY`] steps and returns what it has simulated
//! ([`super::SolveError::Interrupted`]), so that the command can still
//! write whole outputs of the part that ran.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// The signal that made the request (0: none, or not a signal).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// Steps between two looks at the request (a power of two: a mask).
pub(crate) const CHECK_EVERY: usize = 1 << 12;

/// Ask every run in progress, and every run started later, to stop. Safe in
/// a signal handler (one atomic store).
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// [`request`] on behalf of the signal `signal` (SIGINT, SIGTERM,
/// SIGHUP), which the messages and the exit status name. Safe in a signal
/// handler (atomic stores).
pub fn request_by_signal(signal: i32) {
    SIGNAL.store(signal, Ordering::Relaxed);
    request();
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// The signal that requested the stop, if a signal did.
pub fn signal() -> Option<i32> {
    Some(SIGNAL.load(Ordering::Relaxed)).filter(|&s| s != 0)
}

/// What asked the runs to stop, for messages: `Ctrl-C` (SIGINT, and a
/// request not made by a signal), `SIGTERM` or `SIGHUP`.
pub fn cause() -> &'static str {
    #[cfg(unix)]
    match signal() {
        Some(libc::SIGTERM) => return "SIGTERM",
        Some(libc::SIGHUP) => return "SIGHUP",
        _ => {}
    }
    "Ctrl-C"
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
