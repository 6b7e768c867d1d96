//! The terminal UI: tune a preset live.
//!
//! One event channel feeds [`app::App::update`]: key presses and resizes
//! (input thread), finished runs (worker thread, newest request wins), file
//! changes (notify watcher, debounced), streaming errors and ticks. The
//! update returns an [`app::Action`] that the [`Runtime`] carries out;
//! drawing only reads the app. Shown results are streamed to Rerun on a
//! thread of their own ([`stream`]), never on the UI thread. Tests drive the
//! same `Runtime` headless (see [`Runtime::wait_until`]).
//!
//! The parameter list is the last model's the file made (its load case and
//! the start-up overrides applied, the edits not): it shows the values
//! simulated, and a file that does not validate leaves it as it was. Hot
//! reload keeps the user's edits where the key is still a number of the
//! reloaded model and drops the rest (the worker runs without them; the
//! status line names them).

pub mod app;
pub mod event;
pub mod keys;
pub mod params;
pub mod spectra;
pub mod stream;
pub mod ui;
pub mod watcher;
pub mod worker;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event as ct;

use app::{Action, App};
use event::Event;
use stream::{RunSink, Streamer};
use watcher::FileWatcher;
use worker::{RunRequest, Worker};

const TICK: Duration = Duration::from_millis(250);

/// The app plus the threads around it.
pub struct Runtime {
    pub app: App,
    events_tx: Sender<Event>,
    events_rx: Receiver<Event>,
    watcher: Option<FileWatcher>,
    watch: bool,
    /// The file being watched (follows `app.path` after a preset switch).
    watched: PathBuf,
    /// Streams shown results to Rerun (`--serve`, `--connect`).
    streamer: Option<Streamer>,
    // Declared last: dropped after the app, joins the worker thread.
    worker: Worker,
}

impl Runtime {
    /// Start on `path` with initial edits; `watch` turns the file watcher on.
    pub fn new(path: &Path, initial_set: &[String], watch: bool) -> Runtime {
        let (events_tx, events_rx) = mpsc::channel();
        let worker = Worker::spawn(events_tx.clone());
        let (app, first) = App::new(path, initial_set);
        let mut rt = Runtime {
            app,
            events_tx,
            events_rx,
            watcher: None,
            watch,
            watched: path.to_path_buf(),
            streamer: None,
            worker,
        };
        rt.rewatch(path);
        rt.worker.submit(first);
        rt
    }

    /// Whether the preset file is being watched (the watcher started).
    pub fn is_watching(&self) -> bool {
        self.watcher.is_some()
    }

    pub fn sender(&self) -> Sender<Event> {
        self.events_tx.clone()
    }

    fn rewatch(&mut self, path: &Path) {
        self.watched = path.to_path_buf();
        if !self.watch {
            return;
        }
        self.watcher = None;
        match FileWatcher::watch(path, self.events_tx.clone()) {
            Ok(w) => self.watcher = Some(w),
            Err(e) => self.app.status = format!("not watching {}: {e}", path.display()),
        }
    }

    /// Stream every shown result to `sink` from now on (on its own thread).
    /// Its description goes into the status line and the help overlay.
    pub fn stream_to(&mut self, sink: Box<dyn RunSink>) {
        let streamer = Streamer::spawn(sink, self.events_tx.clone());
        self.app.stream_info = Some(streamer.description.clone());
        self.app.status = streamer.description.clone();
        if let Some(fin) = self.app.current.clone() {
            streamer.send(fin);
        }
        self.streamer = Some(streamer);
    }

    /// Stop streaming: waits for the run being logged (and the newest
    /// queued one), then returns the sink to close, with the runs logged.
    pub fn finish_stream(&mut self) -> Option<(Box<dyn RunSink>, usize)> {
        self.streamer.take().and_then(Streamer::finish)
    }

    /// Update the app with one event and carry out what it asks for.
    pub fn handle(&mut self, event: Event) {
        match self.app.update(event) {
            Action::None | Action::Quit => {}
            Action::Run(req) => self.worker.submit(req),
            Action::Shown(fin) => {
                if let Some(s) = &self.streamer {
                    s.send(fin);
                }
            }
        }
        // A preset switch took effect: watch the new file.
        if self.app.path != self.watched {
            let path = self.app.path.clone();
            self.rewatch(&path);
        }
    }

    /// Handle the next event, waiting up to `timeout`; false on timeout.
    pub fn pump(&mut self, timeout: Duration) -> bool {
        match self.events_rx.recv_timeout(timeout) {
            Ok(ev) => {
                self.handle(ev);
                true
            }
            Err(RecvTimeoutError::Timeout) => false,
            Err(RecvTimeoutError::Disconnected) => false,
        }
    }

    /// Handle events until `done(app)` or the timeout; returns whether it became true.
    pub fn wait_until(&mut self, timeout: Duration, done: impl Fn(&App) -> bool) -> bool {
        let end = Instant::now() + timeout;
        while !done(&self.app) {
            let now = Instant::now();
            if now >= end {
                return false;
            }
            self.pump(end - now);
        }
        true
    }

    /// Wait until no run is outstanding.
    pub fn settle(&mut self, timeout: Duration) -> bool {
        self.wait_until(timeout, |a| !a.is_running())
    }

    /// Draw into a test backend and return the screen as text.
    pub fn render(&mut self, width: u16, height: u16) -> String {
        let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("test backend");
        terminal
            .draw(|f| ui::draw(&self.app, f))
            .expect("drawing into a test buffer");
        self.app.mark_drawn();
        buffer_text(terminal.backend().buffer())
    }

    /// Send a request straight to the worker (benchmarks).
    pub fn submit(&self, req: RunRequest) {
        self.worker.submit(req);
    }
}

/// A buffer as lines of text (styles dropped), for snapshots.
pub fn buffer_text(buf: &ratatui::buffer::Buffer) -> String {
    let area = buf.area;
    let mut out = String::new();
    for y in 0..area.height {
        let mut line = String::new();
        for x in 0..area.width {
            line.push_str(buf[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// Why the terminal UI cannot start here, and what to run instead.
pub fn not_a_terminal_message() -> String {
    "roadrig tui: stdout is not a terminal, so the terminal UI does not start.\n\
     Run it in a terminal, or use the headless commands: `roadrig run PRESET [--json -]`, \
     `roadrig modes PRESET`, `roadrig study FILE`; see `roadrig --help`."
        .to_string()
}

/// Run the TUI in the terminal until the user quits; with a sink, every
/// shown run is streamed to it, and it is handed back (not yet closed) with
/// the number of runs logged. The terminal is restored on every exit:
/// `ratatui::try_init` installs a panic hook that restores it, and
/// `restore` runs after the loop whatever it returned.
pub fn run_terminal(
    path: &Path,
    initial_set: &[String],
    sink: Option<Box<dyn RunSink>>,
) -> anyhow::Result<Option<(Box<dyn RunSink>, usize)>> {
    if !path.is_file() {
        anyhow::bail!("cannot open preset {}: no such file", path.display());
    }
    if !std::io::stdout().is_terminal() {
        anyhow::bail!("{}", not_a_terminal_message());
    }
    let mut rt = Runtime::new(path, initial_set, true);
    if let Some(sink) = sink {
        rt.stream_to(sink);
    }
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => {
            ratatui::restore();
            anyhow::bail!(
                "cannot start the terminal UI: {e}\n{}",
                not_a_terminal_message()
            );
        }
    };
    let result = event_loop(&mut terminal, &mut rt);
    ratatui::restore();
    // The last run may still be on its way to Rerun: wait for it.
    if rt.streamer.is_some() {
        crate::cli::output::eprint_line("finishing the Rerun stream…");
    }
    let stream = rt.finish_stream();
    result?;
    Ok(stream)
}

fn event_loop(terminal: &mut ratatui::DefaultTerminal, rt: &mut Runtime) -> anyhow::Result<()> {
    let input = rt.sender();
    // Input thread: blocking reads; ends when the app's channel is gone.
    std::thread::Builder::new()
        .name("roadrig-tui-input".into())
        .spawn(move || {
            loop {
                let ev = match ct::read() {
                    Ok(ct::Event::Key(k)) => Event::Key(k),
                    Ok(ct::Event::Resize(w, h)) => Event::Resize(w, h),
                    Ok(_) => continue,
                    // Once reading fails it keeps failing (the terminal is
                    // gone): say so once and stop.
                    Err(e) => {
                        let _ = input.send(Event::InputError(e.to_string()));
                        return;
                    }
                };
                if input.send(ev).is_err() {
                    return;
                }
            }
        })?;
    while !rt.app.quit {
        terminal.draw(|f| ui::draw(&rt.app, f))?;
        rt.app.mark_drawn();
        match rt.events_rx.recv_timeout(TICK) {
            Ok(ev) => rt.handle(ev),
            Err(RecvTimeoutError::Timeout) => rt.handle(Event::Tick),
            Err(RecvTimeoutError::Disconnected) => break,
        }
        // Handle whatever else queued up before drawing again (key repeat).
        while let Ok(ev) = rt.events_rx.try_recv() {
            rt.handle(ev);
            if rt.app.quit {
                break;
            }
        }
    }
    match &rt.app.input_error {
        Some(e) => anyhow::bail!("cannot read the terminal's input: {e}"),
        None => Ok(()),
    }
}
