//! Ctrl-C while `roadrig run` simulates: the solver stops at its next check
//! and the command writes what was simulated (CSV, a recording marked as
//! interrupted) before it exits. While the outputs of a finished run are
//! written, they are finished first. Either way the exit status is 130. A
//! second Ctrl-C, more than half a second after the first, ends the process
//! at once, as usual; before the run starts Ctrl-C has its usual effect too.

use crate::solve::interrupt;

/// SIGINT asks the solver to stop while this guard lives.
pub struct StopOnCtrlC {
    #[cfg(unix)]
    previous: libc::sighandler_t,
}

impl StopOnCtrlC {
    pub fn install() -> Self {
        #[cfg(unix)]
        {
            // A press before this guard (under an earlier one) is not the
            // first press of this one.
            FIRST_NS.store(0, std::sync::atomic::Ordering::Relaxed);
            // SAFETY: `on_sigint` only reads the clock, uses atomics and
            // resets and raises the signal, all async-signal-safe.
            let handler =
                on_sigint as extern "C" fn(libc::c_int) as *const () as libc::sighandler_t;
            let previous = unsafe { libc::signal(libc::SIGINT, handler) };
            if previous == libc::SIG_IGN {
                // Started with Ctrl-C ignored (`nohup`, a shell's background
                // job): it stays ignored.
                // SAFETY: restoring the previous handler.
                unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) };
            }
            StopOnCtrlC { previous }
        }
        #[cfg(not(unix))]
        StopOnCtrlC {}
    }
}

impl Drop for StopOnCtrlC {
    fn drop(&mut self) {
        #[cfg(unix)]
        // SAFETY: restoring the handler that was there before.
        unsafe {
            libc::signal(libc::SIGINT, self.previous);
        }
    }
}

/// When the first Ctrl-C came, ns on the monotonic clock (0: none yet).
#[cfg(unix)]
static FIRST_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A second Ctrl-C this soon after the first is the same one delivered
/// twice (`timeout` signals the child, then its process group), not a user
/// who wants out at once.
#[cfg(unix)]
const SAME_PRESS_NS: u64 = 500_000_000;

#[cfg(unix)]
fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the struct given; async-signal-safe.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(unix)]
extern "C" fn on_sigint(_: libc::c_int) {
    use std::sync::atomic::Ordering;
    let now = monotonic_ns().max(1);
    let first = FIRST_NS.load(Ordering::Relaxed);
    if first == 0 {
        FIRST_NS.store(now, Ordering::Relaxed);
        interrupt::request();
    } else if now.saturating_sub(first) > SAME_PRESS_NS {
        // A second press: the usual Ctrl-C, a run that does not stop can
        // still be ended.
        // SAFETY: signal() and raise() are async-signal-safe.
        unsafe {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::raise(libc::SIGINT);
        }
    }
}
