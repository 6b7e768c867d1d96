//! Where the commands' outputs go, and how they get there safely:
//!
//! - [`check_no_overwrite`]: no output file is an input (the preset, a road
//!   profile it reads, a profile analysed) or another output;
//! - [`check_file`]: an output file can be written, checked before the work;
//! - [`write_file`]: a file is written whole or not at all: to
//!   `FILE.partial` beside it, then renamed onto FILE (a symbolic link is
//!   followed to its final target, which is replaced, so that the link stays
//!   a link), as the `.rrd` recordings are; a failure, or a Ctrl-C that ends
//!   the process, leaves the old FILE as it was and no `.partial`;
//! - [`write_stdout`]: standard output through one handle, whose failure is
//!   an error (`cannot write to standard output: …`), not a panic.
//!
//! `-` names standard output wherever a command takes `FILE|-`.

use std::io::{self, Write};
use std::path::Path;

use anyhow::bail;

use crate::record::file::{check_partial, file_target, partial_path, reason, resolve_links};

/// Whether an output path is `-`, standard output.
pub(crate) fn is_stdout(p: &Path) -> bool {
    p.as_os_str() == "-"
}

/// Writes to standard output through one locked, buffered handle, flushed
/// at the end. A failure is `cannot write to standard output: REASON`; a
/// reader that went away (EPIPE, where SIGPIPE does not end the process)
/// stays an [`io::Error`] of kind `BrokenPipe`, which `main` ends quietly on.
pub fn write_stdout(write: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> anyhow::Result<()> {
    let stdout = io::stdout();
    let mut out = io::BufWriter::with_capacity(1 << 16, stdout.lock());
    let done = write(&mut out).and_then(|_| out.flush());
    match done {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Err(e.into()),
        Err(e) => {
            // What is left in the buffer can't be written either: drop it
            // (a BufWriter's drop would try once more).
            let (_, _) = out.into_parts();
            bail!("cannot write to standard output: {}", reason(&e))
        }
    }
}

/// [`write_stdout`] of a text.
pub fn print(text: &str) -> anyhow::Result<()> {
    write_stdout(|w| w.write_all(text.as_bytes()))
}

/// Writes `target`: standard output for `-`, else the file, whole or not at
/// all ([`write_file`]).
pub fn write_to(
    target: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> anyhow::Result<()> {
    if is_stdout(target) {
        write_stdout(write)
    } else {
        write_file(target, write)
    }
}

/// Writes `text` and a line end to `target` (`-` or a file).
pub fn write_text(target: &Path, text: &str) -> anyhow::Result<()> {
    write_to(target, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })
}

/// Fails early, before the work, when [`write_file`] could not write
/// `path`: what [`file_target`] refuses, an existing file that is not
/// writable, a folder where no file can be created. Leaves nothing behind
/// and removes nothing it did not create.
pub fn check_file(path: &Path) -> anyhow::Result<()> {
    let target = file_target(path)?;
    // (The I/O error stays the cause: `cannot write PATH: why (os error N)`.)
    let cannot =
        |e: io::Error| anyhow::Error::new(e).context(format!("cannot write {}", path.display()));
    if std::fs::symlink_metadata(&target).is_ok() {
        // (Opened to append, never truncated: the file stays as it is.)
        std::fs::OpenOptions::new()
            .append(true)
            .open(&target)
            .map_err(cannot)?;
    }
    let partial = partial_path(&target);
    check_partial(path, &partial)?;
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&partial)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&partial);
            Ok(())
        }
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => std::fs::OpenOptions::new()
            .append(true)
            .open(&partial)
            .map(|_| ())
            .map_err(cannot),
        Err(e) => Err(cannot(e)),
    }
}

/// Writes the file `path` whole or not at all: to `FILE.partial` beside
/// its final target ([`file_target`]), flushed, then renamed onto it (an
/// existing file's permissions are kept). On a failure the partial file is
/// removed and the old file is as it was; so it is when Ctrl-C ends the
/// process meanwhile (the partial file is removed before it ends).
pub fn write_file(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> anyhow::Result<()> {
    let target = file_target(path)?;
    let partial = partial_path(&target);
    check_partial(path, &partial)?;
    let cannot = |e: io::Error| anyhow::anyhow!("cannot write {}: {}", path.display(), reason(&e));
    let mut open = std::fs::OpenOptions::new();
    open.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        // The partial file is never a link: nothing is written through one.
        open.custom_flags(libc::O_NOFOLLOW);
    }
    let file = open.open(&partial).map_err(cannot)?;
    let _cleanup = on_ctrl_c::RemoveOnExit::new(&partial);
    let written = (|| -> io::Result<()> {
        if let Ok(m) = std::fs::metadata(&target) {
            file.set_permissions(m.permissions())?;
        }
        let mut w = io::BufWriter::with_capacity(1 << 20, &file);
        write(&mut w)?;
        w.flush()?;
        drop(w);
        std::fs::rename(&partial, &target)
    })();
    if let Err(e) = written {
        drop(file);
        let _ = std::fs::remove_file(&partial);
        return Err(cannot(e));
    }
    Ok(())
}

/// Removing a partial file when Ctrl-C ends the process while it is
/// written. The handler before it (none, or the one of
/// [`super::interrupt::StopOnCtrlC`], which lets a first Ctrl-C finish the
/// outputs and ends the process at a second) still decides: when it ends
/// the process, the partial file is removed first (`unlink` is
/// async-signal-safe).
mod on_ctrl_c {
    use std::path::Path;

    pub(super) struct RemoveOnExit {
        #[cfg(unix)]
        previous: (libc::sighandler_t, usize, *mut libc::c_char),
    }

    #[cfg(unix)]
    mod state {
        use std::sync::atomic::{AtomicPtr, AtomicUsize};
        /// The partial file's name, NUL-terminated (null: none).
        pub static PARTIAL: AtomicPtr<libc::c_char> = AtomicPtr::new(std::ptr::null_mut());
        /// The SIGINT handler before this one.
        pub static PREVIOUS: AtomicUsize = AtomicUsize::new(libc::SIG_DFL);
    }

    #[cfg(unix)]
    extern "C" fn on_sigint(sig: libc::c_int) {
        use std::sync::atomic::Ordering;
        let previous = state::PREVIOUS.load(Ordering::SeqCst);
        let remove = || {
            let p = state::PARTIAL.load(Ordering::SeqCst);
            if !p.is_null() {
                // SAFETY: a NUL-terminated name that is never freed.
                unsafe { libc::unlink(p) };
            }
        };
        if previous == libc::SIG_DFL {
            remove();
            // SAFETY: signal() and raise() are async-signal-safe.
            unsafe {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                libc::raise(libc::SIGINT);
            }
            return;
        }
        if previous == libc::SIG_IGN || previous == libc::SIG_ERR {
            return;
        }
        // SAFETY: a handler that signal() returned, of this signature.
        let handler: extern "C" fn(libc::c_int) = unsafe { std::mem::transmute(previous) };
        handler(sig);
        // It ends the process by setting the default action and raising
        // the signal, which comes once this handler returns.
        // SAFETY: sigaction() only reads the action here; async-signal-safe.
        let now = unsafe {
            let mut now: libc::sigaction = std::mem::zeroed();
            libc::sigaction(libc::SIGINT, std::ptr::null(), &mut now);
            now.sa_sigaction
        };
        if now == libc::SIG_DFL {
            remove();
        }
    }

    impl RemoveOnExit {
        pub(super) fn new(partial: &Path) -> Self {
            #[cfg(unix)]
            {
                use std::os::unix::ffi::OsStrExt as _;
                use std::sync::atomic::Ordering;
                // Never freed (a handler may read it at any time): one short
                // name per file written.
                let name = std::ffi::CString::new(partial.as_os_str().as_bytes())
                    .map(|c| c.into_raw())
                    .unwrap_or(std::ptr::null_mut());
                let old_partial = state::PARTIAL.swap(name, Ordering::SeqCst);
                let handler =
                    on_sigint as extern "C" fn(libc::c_int) as *const () as libc::sighandler_t;
                // SAFETY: `on_sigint` only uses atomics and async-signal-safe
                // calls, and the handler it calls is one of those.
                let previous = unsafe { libc::signal(libc::SIGINT, handler) };
                if previous == libc::SIG_IGN {
                    // Started with Ctrl-C ignored: it stays ignored.
                    // SAFETY: restoring the previous handler.
                    unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) };
                }
                let old_previous = state::PREVIOUS.swap(previous, Ordering::SeqCst);
                RemoveOnExit {
                    previous: (previous, old_previous, old_partial),
                }
            }
            #[cfg(not(unix))]
            {
                let _ = partial;
                RemoveOnExit {}
            }
        }
    }

    impl Drop for RemoveOnExit {
        fn drop(&mut self) {
            #[cfg(unix)]
            {
                use std::sync::atomic::Ordering;
                let (previous, old_previous, old_partial) = self.previous;
                if previous != libc::SIG_ERR {
                    // SAFETY: restoring the handler that was there before.
                    unsafe { libc::signal(libc::SIGINT, previous) };
                }
                state::PARTIAL.store(old_partial, Ordering::SeqCst);
                state::PREVIOUS.store(old_previous, Ordering::SeqCst);
            }
        }
    }
}

/// The files a road reads (profiles), in a preset's road spec.
pub(crate) fn road_files(spec: &crate::road::spec::RoadSpec) -> Vec<&Path> {
    use crate::road::spec::RoadSpec;
    match spec {
        RoadSpec::File(f) => vec![f.path.as_path()],
        RoadSpec::Concat { segments, .. } => {
            segments.iter().flat_map(|s| road_files(&s.spec)).collect()
        }
        RoadSpec::Repeat { spec, .. } | RoadSpec::TwoTrack { spec, .. } => road_files(spec),
        _ => Vec::new(),
    }
}

/// A preset's input files, named for messages: the preset, then the road
/// profiles it reads.
pub(crate) fn preset_inputs(preset: &crate::preset::Preset) -> Vec<(String, &Path)> {
    let mut inputs = vec![("the preset".to_string(), preset.path.as_path())];
    for f in road_files(&preset.road) {
        inputs.push(("the road profile".to_string(), f));
    }
    inputs
}

/// Whether two paths name one file: as written or resolved
/// ([`super::run::same_path`]), through a dangling symbolic link, or as two
/// names (hard links) of one file.
fn same_file(a: &Path, b: &Path) -> bool {
    if super::run::same_path(a, b) {
        return true;
    }
    let (ra, rb) = (
        resolve_links(a).unwrap_or_else(|_| a.to_path_buf()),
        resolve_links(b).unwrap_or_else(|_| b.to_path_buf()),
    );
    if super::run::same_path(&ra, &rb) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// An output never overwrites an input or another output: `inputs` are
/// (what, path), e.g. ("the preset", p.toml); `outputs` are (option, path),
/// e.g. ("--csv", out.csv), `-` (standard output) left out. Refused as
/// `--csv p.toml is also the preset: choose another file`, before anything
/// is written. Shared by `run`, `modes`, `frf`, `road` (and for the study).
pub(crate) fn check_no_overwrite(
    inputs: &[(String, &Path)],
    outputs: &[(&str, &Path)],
) -> anyhow::Result<()> {
    let mut taken: Vec<(String, &Path)> = inputs.to_vec();
    for &(flag, out) in outputs.iter().filter(|(_, p)| !is_stdout(p)) {
        if let Some((what, _)) = taken.iter().find(|(_, other)| same_file(out, other)) {
            bail!(
                "{flag} {} is also {what}: choose another file",
                out.display()
            );
        }
        taken.push((format!("the {flag} file"), out));
    }
    Ok(())
}

/// `-` given to more than one output: standard output carries one.
pub(crate) fn check_one_stdout(outputs: &[(&str, &Path)]) -> anyhow::Result<()> {
    let on_stdout: Vec<&str> = outputs
        .iter()
        .filter(|(_, p)| is_stdout(p))
        .map(|(flag, _)| *flag)
        .collect();
    if on_stdout.len() > 1 {
        let (all, but) = if on_stdout.len() == 2 {
            ("both", "one")
        } else {
            ("all", "all but one")
        };
        bail!(
            "{} {all} write to standard output: give {but} of them a file",
            on_stdout
                .iter()
                .map(|f| format!("{f} -"))
                .collect::<Vec<_>>()
                .join(" and ")
        );
    }
    Ok(())
}

/// The checks before a command's work: at most one output on standard
/// output, none over an input or another output, each file writable.
pub(crate) fn check_outputs(
    inputs: &[(String, &Path)],
    outputs: &[(&str, &Path)],
) -> anyhow::Result<()> {
    check_one_stdout(outputs)?;
    check_no_overwrite(inputs, outputs)?;
    for &(_, p) in outputs.iter().filter(|(_, p)| !is_stdout(p)) {
        check_file(p)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        std::fs::write(&p, "old\n").unwrap();
        let e = write_file(&p, |w| {
            w.write_all(b"new, half")?;
            Err(io::Error::other("disk gone"))
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("cannot write {}: disk gone", p.display())
        );
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old\n");
        assert!(!partial_path(&p).exists());
        write_file(&p, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        assert!(!partial_path(&p).exists());
    }

    #[cfg(unix)]
    #[test]
    fn a_link_stays_a_link_and_its_target_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("dang.csv");
        let target = dir.path().join("nowhere.csv");
        std::os::unix::fs::symlink("nowhere.csv", &link).unwrap();
        check_file(&link).unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
        assert!(!target.exists(), "a check leaves nothing behind");
        write_file(&link, |w| w.write_all(b"x\n")).unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "x\n");
    }

    #[test]
    fn outputs_never_overwrite_inputs_or_each_other() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.toml");
        std::fs::write(&p, "").unwrap();
        let inputs = [("the preset".to_string(), p.as_path())];
        let e = check_no_overwrite(&inputs, &[("--json", &p)]).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "--json {} is also the preset: choose another file",
                p.display()
            )
        );
        let f = dir.path().join("f.json");
        let e = check_no_overwrite(&inputs, &[("--json", &f), ("--csv", &f)]).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("is also the --json file: choose another file")
        );
        let dash = Path::new("-");
        check_no_overwrite(&inputs, &[("--json", dash), ("--csv", dash)]).unwrap();
        assert!(check_one_stdout(&[("--json", dash), ("--csv", dash)]).is_err());
    }
}
