//! The TUI state and its one update function. Rendering (ui.rs) only reads
//! this; every change goes through [`App::update`].

use std::cell::Cell;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use toml_edit::{DocumentMut, Item};

use crate::preset;
use crate::solve::Outputs;

use super::event::Event;
use super::keys::{Command, command_for};
use super::params::{self, Origin, Param};
use super::worker::{Finished, Outcome, RunOutcome, RunReason, RunRequest};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    Time,
    Frequency,
    Modes,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    Normal,
    /// Typing a value for the selected parameter, with the cursor before
    /// the `cursor`-th character. `fresh`: the text is selected (the value
    /// the box started with, or a value that was refused), so the first
    /// character typed replaces it; Backspace, Delete and the cursor keys
    /// (← → Home End) edit it instead.
    Editing {
        text: String,
        cursor: usize,
        fresh: bool,
    },
    /// Choosing another preset.
    Presets {
        items: Vec<PathBuf>,
        selected: usize,
    },
    /// `S`: overwrite the preset file? (y/n)
    ConfirmOverwrite,
    /// Switch to this preset and drop the unsaved edits? (y/n)
    ConfirmSwitch(PathBuf),
    /// Quit and drop the unsaved edits? (`q`, `y` or Ctrl-C again quits)
    ConfirmQuit,
    /// `0`: reset every edit? (`0` or `y` again resets)
    ConfirmResetAll,
    /// The help overlay, scrolled down by `scroll` lines where it does not
    /// fit (then ↑↓ scroll it; any other key closes it).
    Help {
        scroll: usize,
    },
}

/// What the runtime has to do after an update.
#[derive(Debug)]
pub enum Action {
    None,
    Quit,
    /// Send to the worker.
    Run(RunRequest),
    /// A new result is shown: stream it to Rerun, if streaming.
    Shown(Arc<Finished>),
}

/// Where the errors on screen came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// The file (or the edits on top of it) does not validate.
    Invalid,
    /// The run itself failed.
    RunFailed,
    /// Switching to this preset (file name) failed; the previous one is kept.
    OpenFailed(String),
}

/// A preset switch whose first run has not come back yet: nothing of the
/// app changes until it succeeds, so a preset that fails leaves the old one whole.
#[derive(Debug, Clone, PartialEq)]
pub struct PendingSwitch {
    pub id: u64,
    pub path: PathBuf,
    /// The current file changed meanwhile: reload it if the switch fails.
    pub reload_after: bool,
}

/// One edit as a save writes it.
#[derive(Debug, Clone, PartialEq)]
pub struct SavedValue {
    pub key: String,
    /// The value as TOML text.
    pub value: String,
    /// Written into `[load_cases.NAME]`, where the key's value comes from.
    pub load_case: Option<String>,
}

impl SavedValue {
    /// `key = value`, and where when not at the key's own line.
    pub fn describe(&self) -> String {
        match &self.load_case {
            Some(case) => format!("{} = {} (in [load_cases.{case}])", self.key, self.value),
            None => format!("{} = {}", self.key, self.value),
        }
    }
}

pub struct App {
    pub path: PathBuf,
    pub presets_dir: PathBuf,
    /// The parameters of the last model the file made (with its load case
    /// and `fixed_set`, without the edits): the values it simulates. Empty
    /// until the file first validates; a file that does not validate
    /// leaves it as it was.
    pub params: Vec<Param>,
    /// The user's edits, key → value; applied as `--set` overrides.
    pub edits: BTreeMap<String, f64>,
    /// The edits as the last `s` wrote them into a copy: those are not
    /// lost by quitting or switching.
    saved_edits: BTreeMap<String, f64>,
    /// The command line's `--set` overrides that are not numbers of the
    /// file's parameters (`road.class=D`, a key the file lacks, …): applied
    /// to every run before the edits, as `run --set` applies them, but not
    /// saved (the prompt says so); dropped when another preset is opened.
    pub fixed_set: Vec<String>,
    pub selected: usize,
    pub view: View,
    /// Where `m` goes back to from the modes table.
    view_before_modes: View,
    /// Which tyre and body the frequency view shows (`o` counts up; each
    /// list is cycled on its own).
    pub frequency_output: usize,
    pub mode: Mode,
    /// The newest successful run (the last good model) and the one before it.
    pub current: Option<Arc<Finished>>,
    pub previous: Option<Arc<Finished>>,
    /// `file:line:column: error: …` lines (paths shown relative to the preset's folder).
    pub problems: Vec<String>,
    pub problem_kind: Option<Problem>,
    /// The newest event worth telling (each one replaces the one before).
    pub status: String,
    /// Where the runs are streamed (`--serve`, `--connect`): shown at start and in the help.
    pub stream_info: Option<String>,
    /// Draw measured times; tests turn this off so snapshots do not depend on the machine.
    pub show_timings: bool,
    /// Key press → result received, of the last shown run if a key asked for it.
    pub latency: Option<Duration>,
    /// Key press → frame drawn, of the last shown run (set by the runtime).
    pub frame_latency: Option<Duration>,
    /// Set when a key's result is in and not drawn yet: when its request was made.
    pub awaiting_draw: Option<Instant>,
    pub pending_switch: Option<PendingSwitch>,
    /// Edits dropped since the last reload's outcome because the file no
    /// longer has their key: named in the status line with that outcome.
    dropped_edits: Vec<String>,
    /// Edited keys whose base value changed under the edit since the last
    /// outcome (the file changed them, or another load case sets them):
    /// key, new base value, the edit (kept). Named in the status line.
    changed_under_edits: Vec<(String, f64, f64)>,
    /// The text typed for an edit whose unit was converted (`80 km/h` for
    /// `speed_mps`), by key: the save prompt says how it is written.
    pub typed: BTreeMap<String, String>,
    /// The load case `l` chose (runs get `--set preset.load_case=NAME`
    /// after the start-up overrides); None: the file's (or the start-up one).
    pub load_case: Option<String>,
    /// How far the help overlay can scroll at the size last drawn (0: it
    /// fits, and any key closes it). Set by drawing.
    pub help_max_scroll: Cell<usize>,
    next_id: u64,
    /// Id of the newest request sent, and of the newest outcome seen.
    submitted_id: u64,
    finished_id: u64,
    pub quit: bool,
    /// Why reading the terminal failed: the TUI quits with this error.
    pub input_error: Option<String>,
}

impl App {
    /// A new app for `path` with initial edits (`key=value`), and the first run to do.
    pub fn new(path: &Path, initial_set: &[String]) -> (App, RunRequest) {
        let presets_dir = if Path::new("presets").is_dir() {
            PathBuf::from("presets")
        } else {
            parent_dir(path)
        };
        let mut app = App {
            path: path.to_path_buf(),
            presets_dir,
            params: Vec::new(),
            edits: BTreeMap::new(),
            saved_edits: BTreeMap::new(),
            fixed_set: Vec::new(),
            selected: 0,
            view: View::Time,
            view_before_modes: View::Time,
            frequency_output: 0,
            mode: Mode::Normal,
            current: None,
            previous: None,
            problems: Vec::new(),
            problem_kind: None,
            status: String::new(),
            stream_info: None,
            show_timings: true,
            latency: None,
            frame_latency: None,
            awaiting_draw: None,
            pending_switch: None,
            dropped_edits: Vec::new(),
            changed_under_edits: Vec::new(),
            typed: BTreeMap::new(),
            load_case: None,
            help_max_scroll: Cell::new(0),
            next_id: 0,
            submitted_id: 0,
            finished_id: 0,
            quit: false,
            input_error: None,
        };
        // The list comes with the first run; the file's keys tell the
        // edits among the start-up overrides.
        let keys: Vec<String> = std::fs::read_to_string(path)
            .ok()
            .and_then(|t| params::collect(&t, &[]).ok())
            .unwrap_or_default()
            .into_iter()
            .map(|p| p.key)
            .collect();
        for s in initial_set {
            // A number for one of the file's parameters is an edit (the
            // arrows and `r` work on it); anything else goes to every run
            // as it is, and the preset's checks report what is wrong with
            // it. (A file that does not parse yet has no parameters.)
            let edit = s.split_once('=').and_then(|(k, v)| {
                let k = params::normal_key(k);
                let known = keys.is_empty() || keys.contains(&k);
                params::parse_typed(v).filter(|_| known).map(|x| (k, x))
            });
            match edit {
                Some((k, x)) => {
                    app.edits.insert(k, x);
                }
                None => app.fixed_set.push(s.clone()),
            }
        }
        let req = app.request(RunReason::Start);
        (app, req)
    }

    /// True while a run is asked for and its result has not arrived.
    pub fn is_running(&self) -> bool {
        self.finished_id < self.submitted_id
    }

    pub fn selected_param(&self) -> Option<&Param> {
        self.params.get(self.selected)
    }

    /// The value in use for a parameter: the edit, else the base value.
    pub fn value_of(&self, p: &Param) -> f64 {
        self.edits.get(&p.key).copied().unwrap_or(p.base_value)
    }

    /// The edits as `--set` strings (by key).
    fn edit_overrides(&self) -> Vec<String> {
        let text = |k: &str, v: f64| match self.params.iter().find(|p| p.key == k) {
            Some(p) => params::edit_value(p, v),
            None => params::format_value(v, false),
        };
        self.edits
            .iter()
            .map(|(k, v)| format!("{k}={}", text(k, *v)))
            .collect()
    }

    /// Every `--set` a run gets: the fixed ones (and the load case `l`
    /// chose), then the edits.
    pub fn overrides(&self) -> Vec<String> {
        let mut set = self.fixed_overrides();
        set.extend(self.edit_overrides());
        set
    }

    /// What a save writes: the edits of the model's parameters, in list
    /// order, each where its value comes from (the start-up `--set`s that
    /// are not edits are not written).
    pub fn writes(&self) -> Vec<SavedValue> {
        self.params
            .iter()
            .filter_map(|p| {
                let v = *self.edits.get(&p.key)?;
                Some(SavedValue {
                    key: p.key.clone(),
                    value: params::edit_value(p, v),
                    load_case: match &p.origin {
                        Origin::LoadCase(case) => Some(case.clone()),
                        Origin::File | Origin::Set => None,
                    },
                })
            })
            .collect()
    }

    /// The start-up overrides that are not edits, and the load case `l` chose.
    fn fixed_overrides(&self) -> Vec<String> {
        let mut fixed = self.fixed_set.clone();
        if let Some(case) = &self.load_case {
            fixed.push(format!("preset.load_case={case}"));
        }
        fixed
    }

    /// Edits that neither the file nor a copy saved with `s` holds.
    pub fn unsaved_edits(&self) -> usize {
        self.edits
            .iter()
            .filter(|(k, v)| self.saved_edits.get(*k) != Some(v))
            .count()
    }

    fn request(&mut self, reason: RunReason) -> RunRequest {
        let (path, fixed, edits) = (
            self.path.clone(),
            self.fixed_overrides(),
            self.edit_overrides(),
        );
        self.request_for(path, fixed, edits, reason)
    }

    fn request_for(
        &mut self,
        path: PathBuf,
        fixed: Vec<String>,
        edits: Vec<String>,
        reason: RunReason,
    ) -> RunRequest {
        self.next_id += 1;
        self.submitted_id = self.next_id;
        RunRequest {
            id: self.next_id,
            path,
            fixed,
            edits,
            reason,
            submitted: Instant::now(),
            // A stream records every run: it needs every series.
            outputs: if self.stream_info.is_some() {
                Outputs::Full
            } else {
                Outputs::Metrics
            },
        }
    }

    /// Take the parameter list of a model the file made, keeping the
    /// selection on the same key, and drop the edits whose key it no
    /// longer has (the worker left them out of the run: an edit of a
    /// renamed damper would make every run fail). Those are added to
    /// `dropped_edits` for the status line.
    fn set_params(&mut self, list: Vec<Param>) {
        let key = self.selected_param().map(|p| p.key.clone());
        // An edited key whose value the file (or the load case) changed:
        // the edit is kept, and the status line says so. One that now has
        // the edit's value is an edit no more.
        for (k, edit) in self.edits.clone() {
            let old = self.params.iter().find(|p| p.key == k);
            let new = list.iter().find(|p| p.key == k);
            if let (Some(old), Some(new)) = (old, new)
                && old.base_value != new.base_value
            {
                if new.base_value == edit {
                    self.edits.remove(&k);
                    self.typed.remove(&k);
                }
                self.changed_under_edits.retain(|(key, ..)| *key != k);
                self.changed_under_edits.push((k, new.base_value, edit));
            }
        }
        self.params = list;
        // A key that went (a renamed table) leaves the selection where it
        // was: on its new name, most often.
        self.selected = key
            .and_then(|k| self.params.iter().position(|p| p.key == k))
            .unwrap_or(self.selected)
            .min(self.params.len().saturating_sub(1));
        let gone: Vec<String> = self
            .edits
            .keys()
            .filter(|k| !self.params.iter().any(|p| &p.key == *k))
            .cloned()
            .collect();
        for k in gone {
            self.edits.remove(&k);
            self.typed.remove(&k);
            self.dropped_edits.push(k);
        }
    }

    /// Add the edited keys whose base value changed under them to the
    /// status line (once): `the file changed run.speed_mps to 25 m/s, your
    /// edit 30 m/s is kept (0 drops edits)`.
    fn tell_changed_under_edits(&mut self, reason: RunReason) {
        let changed = std::mem::take(&mut self.changed_under_edits);
        if changed.is_empty() {
            return;
        }
        let source = match (reason, &self.load_case) {
            (RunReason::LoadCase, Some(case)) => format!("load case {case} sets"),
            _ => "the file changed".to_string(),
        };
        let mut kept = 0;
        let notes: Vec<String> = changed
            .iter()
            .map(|(k, base, edit)| {
                let shown = |v: f64| match self.params.iter().find(|p| &p.key == k) {
                    Some(p) => p.show(v),
                    None => params::display_value(v),
                };
                if base == edit {
                    format!(
                        "{source} {k} to {}, your edit's value (no longer an edit)",
                        shown(*base)
                    )
                } else {
                    kept += 1;
                    format!(
                        "{source} {k} to {}, your edit {} is kept",
                        shown(*base),
                        shown(*edit)
                    )
                }
            })
            .collect();
        let hint = if kept > 0 {
            " (r takes the new value, 0 drops edits)"
        } else {
            ""
        };
        self.status = format!("{}; {}{hint}", self.status, notes.join("; "));
    }

    /// Add the edits a file change dropped, by key, to the status line (once).
    fn tell_dropped_edits(&mut self) {
        let dropped = std::mem::take(&mut self.dropped_edits);
        let note = match dropped.len() {
            0 => return,
            1 => format!(
                "the edit of {} is dropped: the file no longer has it",
                dropped[0]
            ),
            n => format!(
                "{n} edits are dropped, the file no longer has them: {}",
                dropped.join(", ")
            ),
        };
        self.status = format!("{}; {note}", self.status);
    }

    pub fn update(&mut self, event: Event) -> Action {
        match event {
            Event::Key(key) if key.kind != KeyEventKind::Release => self.on_key(key),
            // The help's room changed: start it from its top again.
            Event::Resize(..) if matches!(self.mode, Mode::Help { .. }) => {
                self.mode = Mode::Help { scroll: 0 };
                Action::None
            }
            Event::Key(_) | Event::Resize(..) | Event::Tick => Action::None,
            Event::RunFinished(outcome) => self.on_finished(*outcome),
            Event::FileChanged(path) => {
                if path != self.path {
                    return Action::None;
                }
                if let Some(p) = self.pending_switch.as_mut() {
                    // Reloaded only if the switch fails; otherwise it is left anyway.
                    p.reload_after = true;
                    return Action::None;
                }
                // The list follows the file when the reload's outcome comes.
                self.status = "file changed: reloading".into();
                Action::Run(self.request(RunReason::Reload))
            }
            Event::WatchError(e) => {
                self.status = format!("file watcher: {e}");
                Action::None
            }
            Event::StreamError(e) => {
                self.status = format!("rerun stream: {e}");
                Action::None
            }
            Event::InputError(e) => {
                self.status = format!("terminal input: {e}");
                self.input_error = Some(e);
                self.quit = true;
                Action::None
            }
        }
    }

    fn on_finished(&mut self, out: RunOutcome) -> Action {
        let RunOutcome {
            request,
            outcome,
            params,
        } = out;
        if request.id < self.finished_id {
            return Action::None; // an older request finished after a newer one: keep the newest
        }
        self.finished_id = request.id;
        // The switch's own outcome (nothing newer can be asked for meanwhile).
        let switch = self
            .pending_switch
            .take_if(|p| request.id >= p.id)
            .filter(|_| request.reason == RunReason::Switch);
        let dir = parent_dir(&request.path);
        match outcome {
            Outcome::Done(fin) => {
                if let Some(sw) = &switch {
                    // The new preset runs: only now does it replace the old one.
                    self.path = sw.path.clone();
                    self.edits.clear();
                    self.saved_edits.clear();
                    self.typed.clear();
                    self.fixed_set.clear();
                    self.load_case = None;
                    self.selected = 0;
                    self.params.clear();
                    self.changed_under_edits.clear();
                    self.status = format!("switched to {}", shown_path(&self.path));
                }
                // The run read the file: its parameters are the reference
                // (also after an edit, in case a change was not seen).
                self.params_from(params);
                match request.reason {
                    RunReason::Reload => self.status = "reloaded".into(),
                    RunReason::LoadCase => {
                        self.status = format!(
                            "load case {} (of {})",
                            fin.preset.load_case.as_deref().unwrap_or("-"),
                            fin.preset.load_cases.join(", ")
                        )
                    }
                    _ => {}
                }
                self.tell_changed_under_edits(request.reason);
                self.tell_dropped_edits();
                if request.reason.from_key() {
                    self.latency = Some(request.submitted.elapsed());
                    self.awaiting_draw = Some(request.submitted);
                } else {
                    // Start and file reloads: no key was pressed, nothing to time.
                    self.latency = None;
                    self.frame_latency = None;
                    self.awaiting_draw = None;
                }
                self.problems.clear();
                self.problem_kind = None;
                let old = self.current.replace(fin.clone());
                // Comparing across presets means nothing: no faint curve after a switch.
                self.previous = if request.reason == RunReason::Switch {
                    None
                } else {
                    old
                };
                Action::Shown(fin)
            }
            Outcome::Invalid(lines) => {
                self.problems = lines.iter().map(|l| relative_to(l, &dir)).collect();
                if let Some(sw) = switch {
                    return self.switch_failed(sw);
                }
                // The file may still make a model (the edits broke it).
                self.params_from(params);
                self.problem_kind = Some(Problem::Invalid);
                self.status = match (request.reason, self.current.is_some()) {
                    (_, false) => "the preset does not validate: no model yet, fix the errors",
                    (RunReason::Reload, true) => "the file has errors: the last good model is kept",
                    _ => "the preset does not validate: the last good model is kept",
                }
                .into();
                self.tell_changed_under_edits(request.reason);
                self.tell_dropped_edits();
                Action::None
            }
            Outcome::Failed(msg) => {
                self.problems = msg.lines().map(|l| relative_to(l, &dir)).collect();
                if let Some(sw) = switch {
                    return self.switch_failed(sw);
                }
                self.params_from(params);
                self.problem_kind = Some(Problem::RunFailed);
                self.status = if self.current.is_some() {
                    "the run failed: the last good result is kept".into()
                } else {
                    "the run failed: no result yet".into()
                };
                self.tell_changed_under_edits(request.reason);
                self.tell_dropped_edits();
                Action::None
            }
        }
    }

    /// A run's list of parameters, if the file made a model.
    fn params_from(&mut self, list: Option<Vec<Param>>) {
        if let Some(list) = list {
            self.set_params(list);
        }
    }

    /// The new preset did not validate or run: the old one stays, whole.
    fn switch_failed(&mut self, sw: PendingSwitch) -> Action {
        let name = shown_path(&sw.path);
        self.problem_kind = Some(Problem::OpenFailed(file_name(&sw.path)));
        self.status = format!("cannot open {name}: {} stays open", shown_path(&self.path));
        if sw.reload_after {
            return Action::Run(self.request(RunReason::Reload));
        }
        Action::None
    }

    fn on_key(&mut self, key: KeyEvent) -> Action {
        // Ctrl-C quits from every mode (typing, the picker, a question);
        // with unsaved edits it asks first, and a second one quits.
        if key.code == KeyCode::Char('c') && key.modifiers.contains(KeyModifiers::CONTROL) {
            if std::mem::replace(&mut self.mode, Mode::Normal) == Mode::ConfirmQuit {
                return self.quit();
            }
            return self.on_command(Command::Quit);
        }
        match std::mem::replace(&mut self.mode, Mode::Normal) {
            Mode::Help { scroll } => {
                // Where it does not fit, ↑↓ (PgUp PgDn, Space) scroll it;
                // any other key closes it.
                let max = self.help_max_scroll.get();
                let scroll = match key.code {
                    _ if max == 0 => return Action::None,
                    KeyCode::Down | KeyCode::Char('j') => scroll + 1,
                    KeyCode::PageDown | KeyCode::Char(' ') => scroll + 10,
                    KeyCode::Up | KeyCode::Char('k') => scroll.saturating_sub(1),
                    KeyCode::PageUp => scroll.saturating_sub(10),
                    _ => return Action::None,
                };
                self.mode = Mode::Help {
                    scroll: scroll.min(max),
                };
                Action::None
            }
            Mode::Editing {
                text,
                cursor,
                fresh,
            } => self.on_edit_key(key, text, cursor, fresh),
            Mode::Presets { items, selected } => self.on_presets_key(key, items, selected),
            Mode::ConfirmOverwrite => {
                match key.code {
                    KeyCode::Char('y') | KeyCode::Char('Y') => self.save_in_place(),
                    _ => self.status = "not saved".into(),
                }
                Action::None
            }
            Mode::ConfirmResetAll => match key.code {
                KeyCode::Char('0' | 'y' | 'Y') => self.reset_all(),
                _ => {
                    self.status = format!("not reset: {} edit(s) kept", self.edits.len());
                    Action::None
                }
            },
            Mode::ConfirmSwitch(path) => match key.code {
                KeyCode::Char('y') | KeyCode::Char('Y') => self.start_switch(path),
                _ => {
                    self.status = format!(
                        "not switched: {} edit(s) kept on {}",
                        self.edits.len(),
                        shown_path(&self.path)
                    );
                    Action::None
                }
            },
            Mode::ConfirmQuit => match key.code {
                KeyCode::Char('q' | 'y' | 'Y') => self.quit(),
                _ => {
                    self.status = format!("not quit: {} edit(s) kept", self.edits.len());
                    Action::None
                }
            },
            Mode::Normal => match command_for(&key) {
                Some(cmd) => self.on_command(cmd),
                None => Action::None,
            },
        }
    }

    /// Commands that change the model wait while a preset is being opened.
    fn busy_switching(&mut self, cmd: Command) -> bool {
        let changes = matches!(
            cmd,
            Command::FineDown
                | Command::FineUp
                | Command::CoarseDown
                | Command::CoarseUp
                | Command::Edit
                | Command::Reset
                | Command::ResetAll
                | Command::LoadCase
                | Command::Presets
                | Command::SaveNew
                | Command::SaveInPlace
        );
        match &self.pending_switch {
            Some(p) if changes => {
                self.status = format!("opening {}: wait for its first run", shown_path(&p.path));
                true
            }
            _ => false,
        }
    }

    fn on_command(&mut self, cmd: Command) -> Action {
        if self.busy_switching(cmd) {
            return Action::None;
        }
        let n = self.params.len();
        match cmd {
            Command::Up => {
                self.selected = if n == 0 {
                    0
                } else {
                    (self.selected + n - 1) % n
                }
            }
            Command::Down => self.selected = if n == 0 { 0 } else { (self.selected + 1) % n },
            Command::FineDown => return self.step_selected(-0.01),
            Command::FineUp => return self.step_selected(0.01),
            Command::CoarseDown => return self.step_selected(-0.1),
            Command::CoarseUp => return self.step_selected(0.1),
            Command::Edit => {
                if let Some(p) = self.selected_param() {
                    let text = p.edit_text(self.value_of(p));
                    self.mode = Mode::Editing {
                        cursor: text.chars().count(),
                        text,
                        fresh: true,
                    };
                }
            }
            Command::Reset => {
                if let Some(p) = self.selected_param().cloned() {
                    self.typed.remove(&p.key);
                    if self.edits.remove(&p.key).is_some() {
                        self.status =
                            format!("{} reset to {} {}", p.leaf, p.whose(), p.show(p.base_value));
                        return Action::Run(self.request(RunReason::Edit));
                    }
                    self.status = format!("{} is not edited", p.leaf);
                }
            }
            Command::ResetAll => {
                if self.edits.is_empty() {
                    self.status = "no edits to reset".into();
                } else {
                    // Every edit at once: ask first, as `q` does.
                    self.mode = Mode::ConfirmResetAll;
                }
            }
            Command::LoadCase => return self.next_load_case(),
            Command::ToggleFrequency => {
                self.view = if self.view == View::Frequency {
                    View::Time
                } else {
                    View::Frequency
                }
            }
            Command::NextOutput => {
                let Some(cur) = self.current.as_ref() else {
                    self.status = "no run yet".into();
                    return Action::None;
                };
                let sp = &cur.spectra;
                // From another view, `o` shows the current choice first.
                if self.view == View::Frequency {
                    self.frequency_output = (self.frequency_output + 1) % sp.choices();
                }
                self.view = View::Frequency;
                let (tyre, body, _) = sp.choice(self.frequency_output);
                let name = |n: Option<&super::spectra::Named>| {
                    n.map_or_else(|| "-".to_string(), |n| n.name.clone())
                };
                self.status = format!("frequency view: tyre {}, body {}", name(tyre), name(body));
            }
            Command::Modes => {
                if self.view == View::Modes {
                    self.view = self.view_before_modes;
                } else {
                    self.view_before_modes = self.view;
                    self.view = View::Modes;
                }
            }
            Command::Presets => {
                let items = list_presets(&self.presets_dir);
                let selected = items
                    .iter()
                    .position(|p| same_file(p, &self.path))
                    .unwrap_or(0);
                if items.is_empty() {
                    self.status =
                        format!("no vehicle presets in {}", shown_path(&self.presets_dir));
                } else {
                    self.mode = Mode::Presets { items, selected };
                }
            }
            Command::SaveNew => {
                // A copy also holds the load case `l` chose: edits or not,
                // it has something to write.
                if self.load_case.is_some() || self.can_save() {
                    self.save_new();
                }
            }
            Command::SaveInPlace => {
                if self.can_save() {
                    self.mode = Mode::ConfirmOverwrite;
                }
            }
            Command::Record => self.record(),
            Command::Help => self.mode = Mode::Help { scroll: 0 },
            Command::Quit if self.unsaved_edits() > 0 => self.mode = Mode::ConfirmQuit,
            Command::Quit => return self.quit(),
        }
        Action::None
    }

    fn quit(&mut self) -> Action {
        self.quit = true;
        Action::Quit
    }

    fn reset_all(&mut self) -> Action {
        self.status = format!("{} edit(s) reset", self.edits.len());
        self.edits.clear();
        self.typed.clear();
        Action::Run(self.request(RunReason::Edit))
    }

    /// `l`: run the preset's next load case (the edits stay; where one is
    /// of a key the case sets, the status line says so).
    fn next_load_case(&mut self) -> Action {
        let Some(fin) = self.current.as_ref() else {
            self.status = "no run yet".into();
            return Action::None;
        };
        let cases = fin.preset.load_cases.clone();
        if cases.len() < 2 {
            self.status = match cases.first() {
                Some(c) => format!("{} has one load case only ({c})", shown_path(&self.path)),
                None => format!("{} has no load cases", shown_path(&self.path)),
            };
            return Action::None;
        }
        let now = self
            .load_case
            .clone()
            .or_else(|| fin.preset.load_case.clone());
        let next = match now.and_then(|c| cases.iter().position(|x| *x == c)) {
            Some(i) => cases[(i + 1) % cases.len()].clone(),
            None => cases[0].clone(),
        };
        self.status = format!("load case {next}: running…");
        self.load_case = Some(next);
        Action::Run(self.request(RunReason::LoadCase))
    }

    /// Whether a save has anything to write; if not, the status says why.
    fn can_save(&mut self) -> bool {
        if !self.writes().is_empty() {
            return true;
        }
        self.status = if self.edits.is_empty() {
            "nothing to save: no edits".into()
        } else {
            // Start-up edits of a file that never made a model.
            "nothing to save: no model yet to check the edits against".into()
        };
        false
    }

    fn step_selected(&mut self, fraction: f64) -> Action {
        let Some(p) = self.selected_param().cloned() else {
            return Action::None;
        };
        let next = p.step(self.value_of(&p), fraction);
        self.set_value(&p, next, None)
    }

    /// Set `p` to `value`; `typed`: the text it was typed as, where its
    /// unit was converted (`80 km/h` for a key in m/s).
    fn set_value(&mut self, p: &Param, value: f64, typed: Option<&str>) -> Action {
        if value == self.value_of(p) {
            self.status = format!("{} = {} (unchanged)", p.leaf, p.show(value));
            return Action::None;
        }
        if value == p.base_value {
            self.edits.remove(&p.key);
            self.status = format!("{} = {} ({} value)", p.leaf, p.show(value), p.whose());
        } else {
            self.edits.insert(p.key.clone(), value);
            self.status = format!("{} = {}", p.leaf, p.show(value));
        }
        match typed {
            Some(t) if self.edits.contains_key(&p.key) => {
                self.status = format!("{} (typed {t})", self.status);
                self.typed.insert(p.key.clone(), t.to_string());
            }
            _ => {
                self.typed.remove(&p.key);
            }
        }
        Action::Run(self.request(RunReason::Edit))
    }

    fn on_edit_key(
        &mut self,
        key: KeyEvent,
        mut buffer: String,
        mut cursor: usize,
        mut fresh: bool,
    ) -> Action {
        let len = buffer.chars().count();
        cursor = cursor.min(len);
        // The byte offset of the `i`-th character.
        let at = |b: &String, i: usize| b.char_indices().nth(i).map_or(b.len(), |(o, _)| o);
        match key.code {
            KeyCode::Esc => {
                self.status = "edit cancelled".into();
                return Action::None;
            }
            KeyCode::Enter => {
                let Some(p) = self.selected_param().cloned() else {
                    return Action::None;
                };
                return match p.parse(&buffer) {
                    Some(v) => {
                        let v = if p.is_int { v.round() } else { v };
                        // Said where a unit was converted (`80 km/h`).
                        let typed = buffer.trim();
                        let converted = p.choices.is_empty() && params::is_converted(typed, p.unit);
                        self.set_value(&p, v, converted.then_some(typed))
                    }
                    None => {
                        // The box stays open with the text selected: typing
                        // replaces it, the cursor keys edit it.
                        let stays = format!("{} stays {}", p.leaf, p.show(self.value_of(&p)));
                        self.status = match buffer.trim() {
                            "" => format!("no value typed: {stays}"),
                            typed => format!("`{typed}` is not {}: {stays}", p.accepted()),
                        };
                        self.mode = Mode::Editing {
                            cursor: buffer.chars().count(),
                            text: buffer,
                            fresh: true,
                        };
                        Action::None
                    }
                };
            }
            KeyCode::Backspace => {
                fresh = false;
                if cursor > 0 {
                    let o = at(&buffer, cursor - 1);
                    buffer.remove(o);
                    cursor -= 1;
                }
            }
            KeyCode::Delete => {
                fresh = false;
                if cursor < len {
                    let o = at(&buffer, cursor);
                    buffer.remove(o);
                }
            }
            KeyCode::Left => {
                fresh = false;
                cursor = cursor.saturating_sub(1);
            }
            KeyCode::Right => {
                fresh = false;
                cursor = (cursor + 1).min(len);
            }
            KeyCode::Home => {
                fresh = false;
                cursor = 0;
            }
            KeyCode::End => {
                fresh = false;
                cursor = len;
            }
            // Any character goes in, so what was typed is seen (and a
            // mistyped letter is told as not a number, not ignored).
            KeyCode::Char(c) if !c.is_control() => {
                if std::mem::take(&mut fresh) {
                    buffer.clear();
                    cursor = 0;
                }
                let o = at(&buffer, cursor);
                buffer.insert(o, c);
                cursor += 1;
            }
            _ => {}
        }
        self.mode = Mode::Editing {
            text: buffer,
            cursor,
            fresh,
        };
        Action::None
    }

    fn on_presets_key(
        &mut self,
        key: KeyEvent,
        items: Vec<PathBuf>,
        mut selected: usize,
    ) -> Action {
        let n = items.len().max(1);
        match key.code {
            KeyCode::Esc | KeyCode::Char('p') | KeyCode::Char('q') => return Action::None,
            KeyCode::Up | KeyCode::Char('k') => selected = (selected + n - 1) % n,
            KeyCode::Down | KeyCode::Char('j') => selected = (selected + 1) % n,
            KeyCode::Enter => {
                let Some(path) = items.get(selected).cloned() else {
                    return Action::None;
                };
                if same_file(&path, &self.path) {
                    self.status = format!("{} is open already", shown_path(&path));
                    return Action::None;
                }
                if self.unsaved_edits() > 0 {
                    self.mode = Mode::ConfirmSwitch(path);
                    return Action::None;
                }
                return self.start_switch(path);
            }
            _ => {}
        }
        self.mode = Mode::Presets { items, selected };
        Action::None
    }

    /// Run the other preset; the app switches to it when that run comes back good.
    fn start_switch(&mut self, path: PathBuf) -> Action {
        self.status = format!("opening {}…", shown_path(&path));
        let req = self.request_for(path.clone(), Vec::new(), Vec::new(), RunReason::Switch);
        self.pending_switch = Some(PendingSwitch {
            id: req.id,
            path,
            reload_after: false,
        });
        Action::Run(req)
    }

    /// The file's text with the edits applied, comments and order kept.
    pub fn tuned_text(&self) -> Result<String, String> {
        self.edited_text(None)
    }

    /// [`Self::tuned_text`] for a copy: with `[preset] name` set to `name`
    /// (a tuned copy is told from its original in titles and recordings),
    /// and with `[preset] load_case` the case `l` chose, so that the copy
    /// opens as the model on screen.
    fn edited_text(&self, name: Option<&str>) -> Result<String, String> {
        let text = std::fs::read_to_string(&self.path)
            .map_err(|e| format!("cannot read {}: {e}", self.path.display()))?;
        let mut doc: DocumentMut = preset::parse_document(&text, &self.path)?;
        for w in self.writes() {
            let value = preset::parse_value(&w.value);
            match &w.load_case {
                Some(case) => set_in_load_case(&mut doc, case, &w.key, value)?,
                None => preset::set_path(&mut doc, &w.key, Item::Value(value))?,
            }
        }
        if name.is_some()
            && let Some(case) = &self.load_case
        {
            preset::set_path(
                &mut doc,
                "preset.load_case",
                Item::Value(toml_edit::Value::from(case.as_str())),
            )?;
        }
        if let Some(name) = name
            && let Some(p) = doc.get_mut("preset").and_then(|p| p.as_table_like_mut())
            && let Some(old) = p.get_mut("name").and_then(|v| v.as_value_mut())
        {
            // The comment after the old name stays.
            let decor = old.decor().clone();
            *old = toml_edit::Value::from(name);
            *old.decor_mut() = decor;
        }
        Ok(doc.to_string())
    }

    /// Where `s` saves: the first of `NAME-tuned.toml`, `NAME-tuned-2.toml`, …
    /// next to the preset that does not exist yet (NAME without a `-tuned[-N]` of its own).
    pub fn tuned_path(&self) -> PathBuf {
        let stem = self
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "preset".into());
        let base = strip_tuned(&stem);
        let dir = parent_dir(&self.path);
        (1..)
            .map(|n| match n {
                1 => dir.join(format!("{base}-tuned.toml")),
                n => dir.join(format!("{base}-tuned-{n}.toml")),
            })
            .find(|p| !p.exists())
            .unwrap_or_default()
    }

    fn save_new(&mut self) {
        let target = self.tuned_path();
        let stem = target.file_stem().map(|s| s.to_string_lossy().to_string());
        let written = self.edited_text(stem.as_deref()).and_then(|t| {
            // create_new: never overwrite, even if the file appeared meanwhile.
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&target)
                .and_then(|mut f| f.write_all(t.as_bytes()))
                .map_err(|e| format!("{}: {e}", target.display()))
        });
        self.status = match written {
            Ok(()) => {
                self.saved_edits = self.edits.clone();
                let what = match (self.writes().len(), &self.load_case) {
                    (n, None) => format!("{n} edit(s)"),
                    (0, Some(case)) => format!("load case {case}"),
                    (n, Some(case)) => format!("{n} edit(s) and load case {case}"),
                };
                format!(
                    "saved {what} to {}{}",
                    shown_path(&target),
                    self.not_written_note(false)
                )
            }
            Err(e) => format!("save failed: {e}"),
        };
    }

    fn save_in_place(&mut self) {
        let writes = self.writes();
        let result = self
            .tuned_text()
            .and_then(|t| std::fs::write(&self.path, t).map_err(|e| e.to_string()));
        self.status = match result {
            Ok(()) => {
                let note = self.not_written_note(true);
                // The file now holds the edits: they are base values from
                // here on (the next run's list says the same), and a
                // start-up `--set` of a saved key would hide them.
                for p in &mut self.params {
                    if let Some(v) = self.edits.get(&p.key) {
                        p.base_value = *v;
                        if p.origin == Origin::Set {
                            p.origin = Origin::File;
                        }
                    }
                }
                let saved = |s: &String| writes.iter().any(|w| params::override_key(s) == w.key);
                self.fixed_set.retain(|s| !saved(s));
                self.edits.clear();
                self.saved_edits.clear();
                self.typed.clear();
                format!(
                    "saved {} edit(s) into {}{note}",
                    writes.len(),
                    shown_path(&self.path)
                )
            }
            Err(e) => format!("save failed: {e}"),
        };
    }

    /// For a save's status: the start-up `--set`s it did not write, and
    /// for a save `in_place`, the load case `l` chose (the file's
    /// `load_case` stays; a copy holds the choice).
    fn not_written_note(&self, in_place: bool) -> String {
        let mut not = Vec::new();
        if !self.fixed_set.is_empty() {
            not.push(format!("--set {}", self.fixed_set.join(" ")));
        }
        if in_place && let Some(case) = &self.load_case {
            not.push(format!("the choice of load case {case}"));
        }
        if not.is_empty() {
            String::new()
        } else {
            format!(" (not written: {})", not.join(", "))
        }
    }

    /// The title's count of edits: `2 edit(s)`, `2 edit(s), saved` once a
    /// save holds them all, `2 edit(s), 1 unsaved` after a later edit.
    pub fn edit_count(&self) -> Option<String> {
        let n = self.edits.len();
        if n == 0 {
            return None;
        }
        let unsaved = self.unsaved_edits();
        Some(if unsaved == 0 {
            format!("{n} edit(s), saved")
        } else if unsaved < n {
            format!("{n} edit(s), {unsaved} unsaved")
        } else {
            format!("{n} edit(s)")
        })
    }

    fn record(&mut self) {
        let Some(fin) = self.current.as_ref() else {
            self.status = "nothing to record yet".into();
            return;
        };
        let name = fin.preset.name.clone();
        // In the working directory, as `run --rrd FILE` writes (a recording
        // needs nothing beside the preset, unlike a tuned copy); the status
        // names it in full.
        let dir = std::env::current_dir().unwrap_or_default();
        let path = (1..)
            .map(|n| dir.join(format!("roadrig-{name}-{n}.rrd")))
            .find(|p| !p.exists())
            .unwrap_or_default();
        // Runs shown on screen keep only the charts' series: record a full
        // re-run of the same model (the same numbers, every series).
        let full = match super::worker::with_all_series(fin) {
            Ok(f) => f,
            Err(e) => {
                self.status = format!("record failed: {e}");
                return;
            }
        };
        let result = crate::cli::record::open(
            Some(&path),
            &crate::cli::record::StreamArgs::default(),
            &full.preset,
        )
        .and_then(|rec| {
            let mut rec = rec.ok_or_else(|| anyhow::anyhow!("no recording opened"))?;
            rec.set_overrides(
                full.set
                    .iter()
                    .map(crate::cli::record::Override::set)
                    .collect(),
            );
            rec.log_result(&full.preset, &full.result)?;
            rec.finish()
        });
        self.status = match result {
            // What is recorded is what is on screen: the last good run.
            Ok(()) if !self.problems.is_empty() => format!(
                "recorded the last good run to {} (the edits since do not run)",
                path.display()
            ),
            Ok(()) => format!("recorded {}", path.display()),
            Err(e) => format!("record failed: {e:#}"),
        };
    }

    /// The runtime calls this after each drawn frame.
    pub fn mark_drawn(&mut self) {
        if let Some(t) = self.awaiting_draw.take() {
            self.frame_latency = Some(t.elapsed());
        }
    }
}

/// Set `key` in the document's `[load_cases.CASE]` table (its keys are
/// whole dotted paths: `"vehicle.bodies.sprung.mass_kg" = 5037`), keeping
/// the entry's comment.
fn set_in_load_case(
    doc: &mut DocumentMut,
    case: &str,
    key: &str,
    mut value: toml_edit::Value,
) -> Result<(), String> {
    let table = doc
        .get_mut("load_cases")
        .and_then(|t| t.get_mut(case))
        .and_then(|t| t.as_table_like_mut())
        .ok_or_else(|| format!("the file no longer has the load case `{case}`"))?;
    let entry = table
        .iter()
        .find(|(k, _)| params::normal_key(k) == key)
        .map(|(k, _)| k.to_string());
    match entry.and_then(|k| table.get_mut(&k)) {
        Some(Item::Value(old)) => {
            *value.decor_mut() = old.decor().clone();
            *old = value;
        }
        _ => {
            table.insert(key, Item::Value(value));
        }
    }
    Ok(())
}

/// `truck-tuned-3` → `truck`.
fn strip_tuned(stem: &str) -> &str {
    if let Some(base) = stem.strip_suffix("-tuned") {
        return base;
    }
    if let Some((head, n)) = stem.rsplit_once('-')
        && !n.is_empty()
        && n.chars().all(|c| c.is_ascii_digit())
        && let Some(base) = head.strip_suffix("-tuned")
    {
        return base;
    }
    stem
}

pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

pub use crate::preset::shown_path;

pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| path.display().to_string())
}

/// Diagnostics name the file as it was given; the folder is in the title
/// already, so show `file.toml:line:col` (keeps lines short).
fn relative_to(line: &str, dir: &Path) -> String {
    let prefix = format!("{}/", dir.display());
    line.replace(&prefix, "")
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// A vehicle preset has a `[vehicle]` table; study files (`[design]`,
/// `[factors]`, with a `preset = …` key) and other TOML do not.
pub fn is_vehicle_preset(text: &str) -> bool {
    text.parse::<DocumentMut>()
        .ok()
        .is_some_and(|doc| doc.get("vehicle").is_some_and(|v| v.is_table_like()))
}

/// The vehicle presets in `dir`, sorted by name.
pub fn list_presets(dir: &Path) -> Vec<PathBuf> {
    let mut items: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .filter(|p| {
                    std::fs::read_to_string(p)
                        .map(|t| is_vehicle_preset(&t))
                        .unwrap_or(false)
                })
                .collect()
        })
        .unwrap_or_default();
    items.sort();
    items
}

/// Shift+letter arrives as the upper-case char with SHIFT on most terminals.
pub fn key(code: KeyCode) -> Event {
    let mods = match code {
        KeyCode::Char(c) if c.is_ascii_uppercase() => KeyModifiers::SHIFT,
        _ => KeyModifiers::NONE,
    };
    Event::Key(KeyEvent::new(code, mods))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuned_names() {
        assert_eq!(strip_tuned("truck"), "truck");
        assert_eq!(strip_tuned("truck-tuned"), "truck");
        assert_eq!(strip_tuned("truck-tuned-12"), "truck");
        assert_eq!(strip_tuned("truck-2"), "truck-2");
        assert_eq!(strip_tuned("truck-tuned-"), "truck-tuned-");
    }

    #[test]
    fn only_vehicle_presets_are_listed() {
        assert!(is_vehicle_preset("[vehicle]\ngravity_mps2 = 9.81\n"));
        assert!(is_vehicle_preset("vehicle.bodies.a.mass_kg = 1\n"));
        assert!(!is_vehicle_preset(
            "preset = \"x.toml\"\n[design]\nkind = \"full\"\n[factors]\n"
        ));
        assert!(!is_vehicle_preset("vehicle = 3\n"));
        assert!(!is_vehicle_preset("not toml ["));
        let listed = list_presets(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets")));
        let names: Vec<String> = listed.iter().map(|p| file_name(p)).collect();
        assert!(names.contains(&"truck-quarter-cabin.toml".to_string()));
        assert!(
            !names.contains(&"graduation-doe.toml".to_string()),
            "{names:?}"
        );
    }
}
