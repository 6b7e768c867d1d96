//! Ctrl-C while `roadrig run` simulates: the solver stops at its next check
//! and the command writes what was simulated (CSV, a recording marked as
//! interrupted) before it exits. A second Ctrl-C ends the process at once,
//! as usual; outside the simulation Ctrl-C has its usual effect too.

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
            // SAFETY: `on_sigint` only stores to an atomic and resets the
            // handler, both async-signal-safe.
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

#[cfg(unix)]
extern "C" fn on_sigint(_: libc::c_int) {
    interrupt::request();
    // The next Ctrl-C is the usual one: a run that does not stop can still
    // be ended.
    // SAFETY: signal() is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_DFL);
    }
}
