//! The simulation worker: one thread, newest request wins.
//!
//! Requests queue on a channel; before each run the worker drains it and
//! runs only the last one, so a burst of key presses costs one run, not N.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::preset::{self, Overrides, Preset};
use crate::run::{self, RunResult};
use crate::solve::Outputs;

use super::event::Event;
use super::spectra::{self, Mode, Spectra};

#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Increases with every request; results of older requests are ignored.
    pub id: u64,
    pub path: PathBuf,
    /// The user's edits as `key=value` (`--set`) on top of the file.
    pub set: Vec<String>,
    /// Why this run was asked for (edit, reload, preset switch).
    pub reason: RunReason,
    pub submitted: Instant,
    /// Which series to keep: the charts' and metrics' only, unless the run
    /// is streamed to Rerun (then all).
    pub outputs: Outputs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunReason {
    Start,
    Edit,
    Reload,
    Switch,
}

impl RunReason {
    /// Asked for by a key press (the key→screen latency is measured for these only).
    pub fn from_key(self) -> bool {
        matches!(self, RunReason::Edit | RunReason::Switch)
    }
}

/// A finished simulation and everything the screens draw from it.
pub struct Finished {
    pub preset: Preset,
    /// The edits (`--set`) it ran with.
    pub set: Vec<String>,
    pub result: RunResult,
    pub modes: Vec<Mode>,
    pub spectra: Spectra,
    pub run_time: Duration,
}

impl std::fmt::Debug for Finished {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Finished")
            .field("preset", &self.preset.name)
            .field("run_time", &self.run_time)
            .finish()
    }
}

#[derive(Debug)]
pub enum Outcome {
    /// Shared with the streaming thread (`--serve`, `--connect`), which logs it.
    Done(Arc<Finished>),
    /// The preset (file + overrides) does not validate: `file:line:column: error: …` lines.
    Invalid(Vec<String>),
    /// It validated but the run failed (unstable, road error, …).
    Failed(String),
}

#[derive(Debug)]
pub struct RunOutcome {
    pub request: RunRequest,
    pub outcome: Outcome,
}

/// Load, validate and run one request (also used synchronously).
pub fn perform(req: &RunRequest) -> Outcome {
    let overrides = Overrides {
        set: req.set.clone(),
        ..Overrides::default()
    };
    let mut preset = match preset::load(&req.path, &overrides) {
        Ok(p) => p,
        Err(e) => {
            return Outcome::Invalid(
                e.0.iter()
                    .filter(|d| d.severity == preset::diag::Severity::Error)
                    .map(|d| d.to_string())
                    .collect(),
            );
        }
    };
    preset.settings.outputs = req.outputs;
    let start = Instant::now();
    match run::execute(&preset) {
        Ok(result) => {
            let run_time = start.elapsed();
            let (modes, spectra) = spectra::analyse(&result, preset.linearisation_speed_mps);
            Outcome::Done(Arc::new(Finished {
                preset,
                set: req.set.clone(),
                result,
                modes,
                spectra,
                run_time,
            }))
        }
        Err(partial) => Outcome::Failed(format!("{:#}", partial.error)),
    }
}

/// `fin` with every series stored (for a recording): itself if it has
/// them, else a re-run of the same preset and edits with full outputs.
pub fn with_all_series(fin: &Arc<Finished>) -> Result<Arc<Finished>, String> {
    if fin.preset.settings.outputs == Outputs::Full {
        return Ok(fin.clone());
    }
    match perform(&RunRequest {
        id: 0,
        path: fin.preset.path.clone(),
        set: fin.set.clone(),
        reason: RunReason::Edit,
        submitted: Instant::now(),
        outputs: Outputs::Full,
    }) {
        Outcome::Done(f) => Ok(f),
        Outcome::Invalid(e) => Err(e.join("; ")),
        Outcome::Failed(e) => Err(e),
    }
}

pub struct Worker {
    requests: Option<Sender<RunRequest>>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    pub fn spawn(events: Sender<Event>) -> Self {
        let (tx, rx) = mpsc::channel::<RunRequest>();
        let handle = std::thread::Builder::new()
            .name("roadrig-tui-worker".into())
            .spawn(move || worker_loop(rx, events))
            .expect("spawning the worker thread");
        Worker {
            requests: Some(tx),
            handle: Some(handle),
        }
    }

    pub fn submit(&self, req: RunRequest) {
        if let Some(tx) = &self.requests {
            let _ = tx.send(req);
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Closing the channel ends the loop after the current run.
        self.requests.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn worker_loop(rx: Receiver<RunRequest>, events: Sender<Event>) {
    while let Ok(mut req) = rx.recv() {
        while let Ok(newer) = rx.try_recv() {
            req = newer;
        }
        let outcome = perform(&req);
        if events
            .send(Event::RunFinished(Box::new(RunOutcome {
                request: req,
                outcome,
            })))
            .is_err()
        {
            return;
        }
    }
}
