//! The file an output path names: `FILE.partial` beside it, written and
//! renamed onto the final target of its symbolic links (the link stays a
//! link); what is not a regular file is refused. Shared by the JSON and
//! CSV writers (`cli::output`) and the recordings (`record::rerun`); and
//! the partial files in flight, which a signal that ends the process
//! removes first ([`InFlight`]).

use std::io;
use std::path::{Path, PathBuf};

use anyhow::bail;

/// An I/O error's words without Rust's ` (os error N)`.
pub(crate) fn reason(e: &io::Error) -> String {
    let text = e.to_string();
    match text.find(" (os error ") {
        Some(i) if text.ends_with(')') => text[..i].to_string(),
        _ => text,
    }
}

/// `FILE` → `FILE.partial`, in the same folder (so that the rename at the
/// end is one step).
pub(crate) fn partial_path(target: &Path) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    target.with_file_name(name)
}

/// `path` with its symbolic links followed to the last one's target, which
/// need not exist (a link to a file not written yet stays a link).
pub(crate) fn resolve_links(path: &Path) -> anyhow::Result<PathBuf> {
    let mut target = path.to_path_buf();
    let mut links = 0;
    while std::fs::symlink_metadata(&target).is_ok_and(|m| m.file_type().is_symlink()) {
        links += 1;
        if links > 40 {
            bail!(
                "cannot write {}: too many levels of symbolic links",
                path.display()
            );
        }
        let to = std::fs::read_link(&target).map_err(|e| {
            anyhow::anyhow!(
                "cannot write {}: cannot read the symbolic link {}: {}",
                path.display(),
                target.display(),
                reason(&e)
            )
        })?;
        target = match target.parent() {
            Some(dir) if to.is_relative() => dir.join(to),
            _ => to,
        };
    }
    Ok(target)
}

/// The file that writing `path` replaces: `path`, or the final target of
/// its symbolic links. Refused: something there that is not a regular file
/// (a folder, a FIFO, a device such as `/dev/stdout`, a socket), which the
/// rename would replace, and a link into `/proc` (a process's open file).
pub fn file_target(path: &Path) -> anyhow::Result<PathBuf> {
    if let Ok(m) = std::fs::metadata(path)
        && !m.is_file()
    {
        bail!(
            "cannot write {}: it is {}, not a regular file (an output is written beside its file and renamed onto it): give a file name, or `-` for standard output",
            path.display(),
            file_kind(&m.file_type())
        );
    }
    let target = resolve_links(path)?;
    if target != path && target.starts_with("/proc") {
        bail!(
            "cannot write {}: it is a link to an open file ({}), not a file to replace: give a file name, or `-` for standard output",
            path.display(),
            target.display()
        );
    }
    // A file that is there must be the one the links name.
    #[cfg(unix)]
    if let Ok(m) = std::fs::metadata(path) {
        use std::os::unix::fs::MetadataExt as _;
        let same =
            std::fs::metadata(&target).is_ok_and(|t| t.dev() == m.dev() && t.ino() == m.ino());
        if !same {
            bail!(
                "cannot write {}: cannot tell which file its symbolic link names",
                path.display()
            );
        }
    }
    Ok(target)
}

/// "a FIFO", "a directory", … for messages.
fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_file() {
        "a regular file"
    } else {
        "not a file"
    }
}

/// The partial file of `target` must be absent or a regular file (an
/// earlier partial, which is replaced).
pub(crate) fn check_partial(path: &Path, partial: &Path) -> anyhow::Result<()> {
    if let Ok(m) = std::fs::symlink_metadata(partial)
        && !m.file_type().is_file()
    {
        bail!(
            "cannot write {}: it is written to {} first, and that is {}, not a regular file: move it away",
            path.display(),
            partial.display(),
            file_kind(&m.file_type())
        );
    }
    Ok(())
}

/// Partial files being written, by name (NUL-terminated), for a signal
/// that ends the process to remove first ([`remove_in_flight`]).
#[cfg(unix)]
mod in_flight {
    use std::sync::atomic::AtomicPtr;
    /// More than any command writes at once (a run's JSON, CSV and
    /// recording, a study's three).
    pub(super) const SLOTS: usize = 32;
    pub(super) static NAMES: [AtomicPtr<libc::c_char>; SLOTS] =
        [const { AtomicPtr::new(std::ptr::null_mut()) }; SLOTS];
}

/// A partial file in flight: while this lives, a signal that ends the
/// process (`cli::interrupt`) removes it first, so that a `.partial` is
/// never left behind (SIGKILL aside). Its owner renames or removes it;
/// this only takes it off the list.
pub(crate) struct InFlight {
    #[cfg(unix)]
    slot: Option<usize>,
}

impl InFlight {
    pub(crate) fn new(partial: &Path) -> Self {
        #[cfg(unix)]
        {
            use std::os::unix::ffi::OsStrExt as _;
            use std::sync::atomic::Ordering;
            let Ok(name) = std::ffi::CString::new(partial.as_os_str().as_bytes()) else {
                return InFlight { slot: None };
            };
            // Never freed once listed: a handler may still read it after
            // the file is off the list (one short name per file written).
            let name = name.into_raw();
            for (i, s) in in_flight::NAMES.iter().enumerate() {
                if s.compare_exchange(
                    std::ptr::null_mut(),
                    name,
                    Ordering::SeqCst,
                    Ordering::SeqCst,
                )
                .is_ok()
                {
                    return InFlight { slot: Some(i) };
                }
            }
            // SAFETY: the name from `into_raw` above, never listed.
            drop(unsafe { std::ffi::CString::from_raw(name) });
            InFlight { slot: None }
        }
        #[cfg(not(unix))]
        {
            let _ = partial;
            InFlight {}
        }
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Some(i) = self.slot {
            in_flight::NAMES[i].store(std::ptr::null_mut(), std::sync::atomic::Ordering::SeqCst);
        }
    }
}

/// Removes every partial file in flight ([`InFlight`]). Async-signal-safe
/// (atomic loads and `unlink`): for a signal handler that ends the process.
pub fn remove_in_flight() {
    #[cfg(unix)]
    for s in &in_flight::NAMES {
        let p = s.load(std::sync::atomic::Ordering::SeqCst);
        if !p.is_null() {
            // SAFETY: a NUL-terminated name that is never freed.
            unsafe { libc::unlink(p) };
        }
    }
}

/// A file written as `FILE.partial` beside its final target, to be renamed
/// onto it ([`Staged::commit`]); dropped before that, the partial file is
/// removed, and an old FILE is as it was. Listed [`InFlight`] while it
/// lives. Shared by the JSON and CSV files (`cli::output`) and the
/// recordings.
pub struct Staged {
    path: PathBuf,
    target: PathBuf,
    partial: PathBuf,
    committed: bool,
    _in_flight: InFlight,
}

impl Staged {
    /// The file `path` names ([`file_target`]) and its partial file, which
    /// must be absent or a regular file ([`check_partial`]). Creates nothing.
    pub fn new(path: &Path) -> anyhow::Result<Staged> {
        let target = file_target(path)?;
        let partial = partial_path(&target);
        check_partial(path, &partial)?;
        let in_flight = InFlight::new(&partial);
        Ok(Staged {
            path: path.to_path_buf(),
            target,
            partial,
            committed: false,
            _in_flight: in_flight,
        })
    }

    /// The path as given, for messages.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the file is written until the commit.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// The file the commit replaces (the final target of `path`'s links).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the partial file onto the target. On a failure the partial
    /// file is removed (the old file stays).
    pub fn commit(mut self) -> io::Result<()> {
        std::fs::rename(&self.partial, &self.target)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
