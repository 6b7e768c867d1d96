//! The signals that end a command: Ctrl-C (SIGINT), SIGTERM (`kill`, a
//! batch system's time limit) and SIGHUP (a closed terminal or ssh
//! session).
//!
//! [`install`] (called first thing by `main`) makes each of them end the
//! process as its default action does, but only after removing the output
//! files being written (`FILE.partial`, [`crate::record::file::InFlight`]):
//! an old FILE stays as it was and no `.partial` is left. A signal the
//! process was started with ignored (`nohup`, a shell's background job)
//! stays ignored. SIGKILL cannot be caught: it leaves a `.partial` behind.
//!
//! While `roadrig run` simulates (and `roadrig study` runs), a
//! [`StopOnSignal`] guard lives: the first such signal asks the solver to
//! stop at its next check, and the command writes what was simulated (CSV,
//! a recording marked as interrupted) before it exits; outputs of a
//! finished run being written are finished first. Either way the exit
//! status is 128 + the signal's number ([`exit_status`]: 130 for Ctrl-C,
//! 143 for SIGTERM, 129 for SIGHUP). A second signal, more than half a
//! second after the first, ends the process at once, as above.

use crate::solve::interrupt;

#[cfg(unix)]
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// The signals handled, each of which ends a process by default.
#[cfg(unix)]
const SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// Handles SIGINT, SIGTERM and SIGHUP for the process (see the module
/// docs). Called once, before any output is written.
pub fn install() {
    #[cfg(unix)]
    // SAFETY: sigaction() with a handler that only reads the clock, uses
    // atomics, unlinks files and resets and raises the signal, all
    // async-signal-safe.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        action.sa_flags = libc::SA_RESTART;
        // One handler at a time: a SIGTERM during a Ctrl-C's handler waits.
        libc::sigemptyset(&mut action.sa_mask);
        for s in SIGNALS {
            libc::sigaddset(&mut action.sa_mask, s);
        }
        for s in SIGNALS {
            let mut before: libc::sigaction = std::mem::zeroed();
            libc::sigaction(s, std::ptr::null(), &mut before);
            // Started with the signal ignored: it stays ignored.
            if before.sa_sigaction != libc::SIG_IGN {
                libc::sigaction(s, &action, std::ptr::null_mut());
            }
        }
    }
}

/// While this guard lives, the first SIGINT, SIGTERM or SIGHUP asks the
/// solver to stop instead of ending the process.
pub struct StopOnSignal {
    _private: (),
}

impl StopOnSignal {
    pub fn install() -> Self {
        #[cfg(unix)]
        {
            // A press before this guard (under an earlier one) is not the
            // first press of this one.
            FIRST_NS.store(0, Ordering::SeqCst);
            STOPPING.fetch_add(1, Ordering::SeqCst);
        }
        StopOnSignal { _private: () }
    }
}

impl Drop for StopOnSignal {
    fn drop(&mut self) {
        #[cfg(unix)]
        STOPPING.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The exit status of a command a signal stopped: 128 + its number, as a
/// shell shows a process that signal ended (130 for Ctrl-C).
pub fn exit_status() -> u8 {
    let signal = interrupt::signal().unwrap_or(2);
    u8::try_from(128 + signal).unwrap_or(130)
}

/// [`StopOnSignal`] guards alive.
#[cfg(unix)]
static STOPPING: AtomicUsize = AtomicUsize::new(0);

/// When the first signal came, ns on the monotonic clock (0: none yet).
#[cfg(unix)]
static FIRST_NS: AtomicU64 = AtomicU64::new(0);

/// A second signal this soon after the first is the same one delivered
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
extern "C" fn on_signal(signal: libc::c_int) {
    if STOPPING.load(Ordering::SeqCst) > 0 {
        let now = monotonic_ns().max(1);
        match FIRST_NS.compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst) {
            Ok(_) => {
                interrupt::request_by_signal(signal);
                return;
            }
            Err(first) if now.saturating_sub(first) <= SAME_PRESS_NS => return,
            // A second press: the usual end, so that a run that does not
            // stop can still be ended.
            Err(_) => {}
        }
    }
    crate::record::file::remove_in_flight();
    // SAFETY: signal() and raise() are async-signal-safe; the signal is
    // blocked in its handler and ends the process as this returns.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
        libc::raise(signal);
    }
}
