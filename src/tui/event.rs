//! Everything that can happen to the app, from any thread, as one enum.

use std::path::PathBuf;

use ratatui::crossterm::event::KeyEvent;

use super::worker::RunOutcome;

#[derive(Debug)]
pub enum Event {
    Key(KeyEvent),
    Resize(u16, u16),
    /// Periodic wake-up (the loop redraws; nothing else changes).
    Tick,
    RunFinished(Box<RunOutcome>),
    /// The watched preset file changed on disk (debounced).
    FileChanged(PathBuf),
    /// The file watcher failed; shown in the status line.
    WatchError(String),
    /// Logging a run to Rerun failed (streaming thread); shown in the status line.
    StreamError(String),
    /// Reading the terminal failed (the input thread has ended): the event
    /// loop ends with this error, as no key can reach the TUI any more.
    InputError(String),
}
