//! Streaming every finished run to Rerun (`tui --serve`, `tui --connect`)
//! on a thread of its own, so the UI never waits for a recording to be
//! written: the UI hands each result it shows to [`Streamer::send`] (a
//! channel send) and goes on drawing.
//!
//! Newest result wins here too: the logger waits until no newer result has
//! come for [`QUIET`] (a burst of key presses is logged once, and logging
//! does not compete with the runs for the CPU), and when runs finish faster
//! than they can be logged it skips to the newest one it has been handed. On quit
//! [`Streamer::finish`] waits for the run being logged and the newest one
//! queued, then hands the sink back so the caller can close it (flush, or
//! keep serving with `--serve`) after the terminal is restored.

use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::thread::JoinHandle;
use std::time::Duration;

use super::event::Event;
use super::worker::Finished;

/// A result is logged once no newer one has come for this long.
pub const QUIET: Duration = Duration::from_millis(200);

/// Where finished runs go. [`RerunSink`] in the real program; tests use their own.
pub trait RunSink: Send {
    /// Log one run (called on the logging thread).
    fn log(&mut self, fin: &Finished) -> anyhow::Result<()>;
    /// Flush and close (`--serve`: keep serving until Ctrl-C). Called after the TUI is gone.
    fn finish(self: Box<Self>) -> anyhow::Result<()>;
    /// Flush and close at once, servers too: the TUI ended early (an error
    /// or a panic), so nobody is told to open the viewer.
    fn close(self: Box<Self>) -> anyhow::Result<()> {
        self.finish()
    }
    /// One line for the status bar and the help overlay: where the runs go.
    fn describe(&self) -> String;
    /// What to print when the TUI has quit (the terminal is restored by then).
    fn farewell(&self, runs: usize) -> String {
        format!("{}; {runs} run(s) logged", self.describe())
    }
}

/// The logging thread.
pub struct Streamer {
    tx: Option<Sender<Arc<Finished>>>,
    handle: Option<JoinHandle<(Box<dyn RunSink>, usize)>>,
    pub description: String,
}

impl Streamer {
    /// Start the thread; errors while logging come back as [`Event::StreamError`].
    pub fn spawn(sink: Box<dyn RunSink>, events: Sender<Event>) -> Streamer {
        let description = sink.describe();
        let (tx, rx) = mpsc::channel::<Arc<Finished>>();
        let handle = std::thread::Builder::new()
            .name("roadrig-tui-stream".into())
            .spawn(move || {
                let mut sink = sink;
                let mut runs = 0;
                while let Ok(mut fin) = rx.recv() {
                    // Wait for a quiet moment: while keys are being pressed the
                    // worker needs the CPU, and only the newest result counts.
                    loop {
                        match rx.recv_timeout(QUIET) {
                            Ok(newer) => fin = newer,
                            Err(RecvTimeoutError::Timeout) => break,
                            // Quitting: log the newest now.
                            Err(RecvTimeoutError::Disconnected) => break,
                        }
                    }
                    // A recording needs every series.
                    let fin = match super::worker::with_all_series(&fin) {
                        Ok(f) => f,
                        Err(e) => {
                            let _ = events.send(Event::StreamError(e));
                            continue;
                        }
                    };
                    match sink.log(&fin) {
                        Ok(()) => runs += 1,
                        Err(e) => {
                            let _ = events.send(Event::StreamError(format!("{e:#}")));
                        }
                    }
                }
                (sink, runs)
            })
            .expect("spawning the streaming thread");
        Streamer {
            tx: Some(tx),
            handle: Some(handle),
            description,
        }
    }

    /// Queue a shown result for logging; returns at once.
    pub fn send(&self, fin: Arc<Finished>) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(fin);
        }
    }

    /// Stop taking results, wait for the queued one to be logged, and hand
    /// back the sink (to [`RunSink::finish`]) with the number of runs logged.
    pub fn finish(mut self) -> Option<(Box<dyn RunSink>, usize)> {
        self.tx.take();
        self.handle.take().and_then(|h| h.join().ok())
    }
}

impl Drop for Streamer {
    fn drop(&mut self) {
        // Dropped without finish (a panic, an early error): still let the
        // thread log what it has and close the sink, without serving on:
        // the error has to reach the user and the process has to end.
        self.tx.take();
        if let Some(h) = self.handle.take()
            && let Ok((sink, _)) = h.join()
        {
            let _ = sink.close();
        }
    }
}

/// Where to stream: `--connect[=ADDR]` or `--serve`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A running viewer's gRPC address (None: Rerun's default).
    Connect(Option<String>),
    /// Host the gRPC server and the web viewer on 127.0.0.1.
    Serve { web_port: u16, grpc_port: u16 },
}

/// Open the Rerun sink before the terminal is taken over (fails early if
/// no viewer listens at the address, or the ports are taken).
#[cfg(feature = "rerun")]
pub fn open_rerun(target: &Target, name: &str) -> anyhow::Result<Box<dyn RunSink>> {
    use crate::record::rerun::{Recorder, RerunOptions, RerunTarget};
    let (rt, serve) = match target {
        Target::Connect(addr) => (RerunTarget::Connect(addr.clone()), false),
        Target::Serve {
            web_port,
            grpc_port,
        } => (
            RerunTarget::Serve {
                web_port: *web_port,
                grpc_port: *grpc_port,
            },
            true,
        ),
    };
    let recorder = Recorder::open(&rt, name)?;
    let url = recorder.url().unwrap_or_default();
    Ok(Box::new(RerunSink {
        recorder,
        options: RerunOptions::default(),
        serve,
        url,
    }))
}

#[cfg(not(feature = "rerun"))]
pub fn open_rerun(_target: &Target, _name: &str) -> anyhow::Result<Box<dyn RunSink>> {
    anyhow::bail!("this roadrig was built without Rerun support (cargo feature `rerun`)")
}

/// Every run as its own recording in a Rerun viewer.
#[cfg(feature = "rerun")]
pub struct RerunSink {
    recorder: crate::record::rerun::Recorder,
    options: crate::record::rerun::RerunOptions,
    serve: bool,
    /// The web viewer page (`--serve`) or the viewer's gRPC address (`--connect`).
    url: String,
}

#[cfg(feature = "rerun")]
impl RunSink for RerunSink {
    fn log(&mut self, fin: &Finished) -> anyhow::Result<()> {
        let (preset, res) = (&fin.preset, &fin.result);
        // Named, and described, like `run`'s recordings: the edits are `--set`s.
        let overrides: Vec<_> = fin
            .set
            .iter()
            .map(crate::cli::record::Override::set)
            .collect();
        let info = crate::cli::record::recording_info(preset, res, &overrides);
        self.recorder
            .log_run(&res.sim.model, &res.road, &res.output, &info, &self.options)
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        if self.serve {
            crate::cli::output::eprint_line("serving the recordings; press Ctrl-C to stop");
            self.recorder.serve_forever();
        }
        self.close()
    }

    fn close(self: Box<Self>) -> anyhow::Result<()> {
        self.recorder.finish()
    }

    fn describe(&self) -> String {
        if self.serve {
            format!("Rerun web viewer (open in a browser): {}", self.url)
        } else {
            format!("streaming to the Rerun viewer at {}", self.url)
        }
    }

    fn farewell(&self, runs: usize) -> String {
        if self.serve {
            format!("{runs} run(s) streamed; Rerun web viewer: {}", self.url)
        } else {
            format!("{runs} run(s) streamed to the Rerun viewer at {}", self.url)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// A sink whose `finish` would serve for ever, as `--serve`'s does.
    struct Serving {
        closed: Arc<AtomicBool>,
    }

    impl RunSink for Serving {
        fn log(&mut self, _: &Finished) -> anyhow::Result<()> {
            Ok(())
        }
        fn finish(self: Box<Self>) -> anyhow::Result<()> {
            loop {
                std::thread::park();
            }
        }
        fn close(self: Box<Self>) -> anyhow::Result<()> {
            self.closed.store(true, Ordering::SeqCst);
            Ok(())
        }
        fn describe(&self) -> String {
            "serving".into()
        }
    }

    /// A TUI that ends early (its terminal fails to start, say) drops its
    /// streamer unfinished: the sink is closed, not left serving, so the
    /// error reaches the user and the process ends.
    #[test]
    fn a_dropped_streamer_closes_its_sink_without_serving() {
        let closed = Arc::new(AtomicBool::new(false));
        let (events, _rx) = mpsc::channel();
        let sink = Serving {
            closed: closed.clone(),
        };
        let (done_tx, done_rx) = mpsc::channel();
        std::thread::spawn(move || {
            drop(Streamer::spawn(Box::new(sink), events));
            let _ = done_tx.send(());
        });
        assert!(
            done_rx.recv_timeout(Duration::from_secs(30)).is_ok(),
            "the drop served on"
        );
        assert!(closed.load(Ordering::SeqCst));
    }
}
