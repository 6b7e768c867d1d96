//! Watch the preset file for changes.
//!
//! Editors often save by writing a new file and renaming it over the old
//! one, which drops a watch on the file itself; so the parent directory is
//! watched and events are filtered by file name. Bursts of events (write,
//! chmod, rename) are debounced: FileChanged is sent once the directory has
//! been quiet for DEBOUNCE.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::time::Duration;

use notify::{RecursiveMode, Watcher};

use super::event::Event;

pub const DEBOUNCE: Duration = Duration::from_millis(150);

pub struct FileWatcher {
    // Dropping the watcher closes the raw channel, which ends the debounce thread.
    _watcher: notify::RecommendedWatcher,
    pub path: PathBuf,
}

impl FileWatcher {
    pub fn watch(path: &Path, events: Sender<Event>) -> notify::Result<Self> {
        let path = path.to_path_buf();
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_default();
        let (raw_tx, raw_rx) = mpsc::channel::<()>();
        let mut watcher =
            notify::recommended_watcher(move |res: notify::Result<notify::Event>| {
                if let Ok(ev) = res {
                    let ours = ev
                        .paths
                        .iter()
                        .any(|p| p.file_name() == Some(name.as_os_str()));
                    let content = !matches!(ev.kind, notify::EventKind::Access(_));
                    if ours && content {
                        let _ = raw_tx.send(());
                    }
                }
            })?;
        watcher.watch(&dir, RecursiveMode::NonRecursive)?;
        let changed = path.clone();
        std::thread::Builder::new()
            .name("roadrig-tui-watch".into())
            .spawn(move || {
                while raw_rx.recv().is_ok() {
                    // Wait until the burst is over.
                    loop {
                        match raw_rx.recv_timeout(DEBOUNCE) {
                            Ok(()) => continue,
                            Err(RecvTimeoutError::Timeout) => break,
                            Err(RecvTimeoutError::Disconnected) => return,
                        }
                    }
                    if events.send(Event::FileChanged(changed.clone())).is_err() {
                        return;
                    }
                }
            })
            .map_err(|e| notify::Error::generic(&e.to_string()))?;
        Ok(FileWatcher {
            _watcher: watcher,
            path,
        })
    }
}
