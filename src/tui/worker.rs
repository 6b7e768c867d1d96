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
use super::params::{self, Param};
use super::spectra::{self, Mode, Spectra};

#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Increases with every request; results of older requests are ignored.
    pub id: u64,
    pub path: PathBuf,
    /// Overrides (`--set`) that belong to the model the edits start from:
    /// the start-up ones that are not edits (`road.class=D`).
    pub fixed: Vec<String>,
    /// The user's edits as `key=value`, applied after `fixed`.
    pub edits: Vec<String>,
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
    /// `l`: the next load case.
    LoadCase,
}

impl RunReason {
    /// Asked for by a key press (the key→screen latency is measured for these only).
    pub fn from_key(self) -> bool {
        matches!(
            self,
            RunReason::Edit | RunReason::Switch | RunReason::LoadCase
        )
    }
}

/// A finished simulation and everything the screens draw from it.
pub struct Finished {
    pub preset: Preset,
    /// The overrides (`--set`) it ran with: the fixed ones and the edits.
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
    /// The parameters of the model without the edits (the file with its
    /// load case and the fixed overrides), when that validates, whatever
    /// the edits did: the list the TUI shows and edits.
    pub params: Option<Vec<Param>>,
}

/// Load, validate and run one request (also used synchronously).
pub fn perform(request: RunRequest) -> RunOutcome {
    let (outcome, params) = match std::fs::read_to_string(&request.path) {
        Ok(text) => load_and_run(&request, &text),
        Err(e) => (
            Outcome::Invalid(vec![format!(
                "{}: error: cannot read preset: {e}",
                request.path.display()
            )]),
            None,
        ),
    };
    RunOutcome {
        request,
        outcome,
        params,
    }
}

/// [`perform`] on the file's text (read once: the list and the model
/// come from the same version of the file).
fn load_and_run(req: &RunRequest, text: &str) -> (Outcome, Option<Vec<Param>>) {
    let load = |set: Vec<String>| {
        let overrides = Overrides {
            set,
            ..Overrides::default()
        };
        preset::load_str(text, &req.path, &overrides)
    };
    let base = load(req.fixed.clone()).ok();
    let params = base
        .as_ref()
        .and_then(|p| params::collect(&p.effective_toml, &req.fixed).ok());
    // An edit of a key the model no longer has (a damper renamed in the
    // file) would fail every run: it is left out (the app drops it too).
    let edits: Vec<String> = req
        .edits
        .iter()
        .filter(|e| {
            let key = params::override_key(e);
            params
                .as_ref()
                .is_none_or(|list| list.iter().any(|p| p.key == key))
        })
        .cloned()
        .collect();
    let set: Vec<String> = req.fixed.iter().chain(&edits).cloned().collect();
    let loaded = match base {
        Some(p) if edits.is_empty() => Ok(p),
        _ => load(set.clone()),
    };
    let mut preset = match loaded {
        Ok(p) => p,
        Err(e) => {
            let lines =
                e.0.iter()
                    .filter(|d| d.severity == preset::diag::Severity::Error)
                    .map(|d| d.to_string())
                    .collect();
            return (Outcome::Invalid(lines), params);
        }
    };
    preset.settings.outputs = req.outputs;
    let start = Instant::now();
    let outcome = match run::execute(&preset) {
        Ok(result) => {
            let run_time = start.elapsed();
            let (modes, spectra) = spectra::analyse(&result, preset.linearisation_speed_mps);
            Outcome::Done(Arc::new(Finished {
                preset,
                set,
                result,
                modes,
                spectra,
                run_time,
            }))
        }
        Err(partial) => Outcome::Failed(format!("{:#}", partial.error)),
    };
    (outcome, params)
}

/// `fin` with every series stored (for a recording): itself if it has
/// them, else a re-run of the same preset and edits with full outputs.
pub fn with_all_series(fin: &Arc<Finished>) -> Result<Arc<Finished>, String> {
    if fin.preset.settings.outputs == Outputs::Full {
        return Ok(fin.clone());
    }
    match perform(RunRequest {
        id: 0,
        path: fin.preset.path.clone(),
        fixed: fin.set.clone(),
        edits: Vec::new(),
        reason: RunReason::Edit,
        submitted: Instant::now(),
        outputs: Outputs::Full,
    })
    .outcome
    {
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
        if events
            .send(Event::RunFinished(Box::new(perform(req))))
            .is_err()
        {
            return;
        }
    }
}
