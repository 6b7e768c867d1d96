//! Where the commands' outputs go, and how they get there safely:
//!
//! - [`check_no_overwrite`]: no output file is an input (the preset, a road
//!   profile it reads, a profile analysed) or another output;
//! - [`check_file`]: an output file can be written, checked before the work;
//! - [`write_file`]: a file is written whole or not at all: to
//!   `FILE.partial` beside it, then renamed onto FILE (a symbolic link is
//!   followed to its final target, which is replaced, so that the link stays
//!   a link), as the `.rrd` recordings are; a failure, or a signal that ends
//!   the process, leaves the old FILE as it was and no `.partial`;
//! - [`Batch`]: a command's outputs replaced together, or none of them;
//! - [`write_stdout`]: standard output through one handle, whose failure is
//!   an error (`cannot write to standard output: …`), not a panic;
//! - [`eprint_line`]: a line on standard error, whose failure is ignored
//!   (never a panic).
//!
//! `-` names standard output wherever a command takes `FILE|-`.

use std::io::{self, Write};
use std::path::Path;

use anyhow::bail;

use crate::record::file::{
    InFlight, Staged, check_partial, file_target, partial_path, reason, resolve_links,
};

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

/// A line on standard error: a warning, a note, an error. A failure to
/// write it (a full disk, a closed stream: `2>/dev/full`) is ignored, for
/// there is nowhere left to say it; `eprintln!` would panic instead, and
/// the command would end with a panic's status, not its own.
pub fn eprint_line(line: impl std::fmt::Display) {
    let _ = writeln!(io::stderr().lock(), "{line}");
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
    // (A signal that ends the process meanwhile removes it.)
    let _in_flight = InFlight::new(&partial);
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
/// removed and the old file is as it was; so it is when a signal ends the
/// process meanwhile (`cli::interrupt` removes the partial file first).
pub fn write_file(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> anyhow::Result<()> {
    commit(stage_file(path, write)?)
}

/// Writes `path`'s `FILE.partial` ([`write_file`] without the rename).
fn stage_file(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> anyhow::Result<Staged> {
    let staged = Staged::new(path)?;
    let cannot = |e: io::Error| anyhow::anyhow!("cannot write {}: {}", path.display(), reason(&e));
    let mut open = std::fs::OpenOptions::new();
    open.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        // The partial file is never a link: nothing is written through one.
        open.custom_flags(libc::O_NOFOLLOW);
    }
    let file = open.open(staged.partial()).map_err(cannot)?;
    let written = (|| -> io::Result<()> {
        if let Ok(m) = std::fs::metadata(staged.target()) {
            file.set_permissions(m.permissions())?;
        }
        let mut w = io::BufWriter::with_capacity(1 << 20, &file);
        write(&mut w)?;
        w.flush()?;
        Ok(())
    })();
    // (On a failure, dropping `staged` removes the partial file.)
    written.map_err(cannot)?;
    Ok(staged)
}

/// Renames a staged file onto its target.
fn commit(staged: Staged) -> anyhow::Result<()> {
    let path = staged.path().to_path_buf();
    staged
        .commit()
        .map_err(|e| anyhow::anyhow!("cannot write {}: {}", path.display(), reason(&e)))
}

/// The outputs of one command, replaced together: each file is written to
/// its `FILE.partial` as it is added ([`Batch::write`]), a recording closed
/// as its partial file ([`Batch::add`]); [`Batch::commit`] then writes
/// standard output's (at most one) and renames every file onto its name. A
/// failure before the renames (a write, a full disk, a recording that
/// cannot be closed), or a batch dropped uncommitted, removes every
/// partial file and leaves every old output as it was: never a new JSON
/// beside an old CSV.
pub struct Batch<'a> {
    files: Vec<Staged>,
    stdout: Option<StdoutWrite<'a>>,
}

/// What a batch writes to standard output, at its commit.
type StdoutWrite<'a> = Box<dyn FnOnce(&mut dyn Write) -> io::Result<()> + 'a>;

impl<'a> Batch<'a> {
    pub fn new() -> Self {
        Batch {
            files: Vec::new(),
            stdout: None,
        }
    }

    /// Adds `target`: a file, written to its partial file now; standard
    /// output (`-`: [`check_one_stdout`] allows one), written at the commit.
    pub fn write(
        &mut self,
        target: &Path,
        write: impl FnOnce(&mut dyn Write) -> io::Result<()> + 'a,
    ) -> anyhow::Result<()> {
        if is_stdout(target) {
            self.stdout = Some(Box::new(write));
        } else {
            self.files.push(stage_file(target, write)?);
        }
        Ok(())
    }

    /// Adds `text` and a line end to `target` (`-` or a file).
    pub fn text(&mut self, target: &Path, text: String) -> anyhow::Result<()> {
        self.write(target, move |w| {
            w.write_all(text.as_bytes())?;
            w.write_all(b"\n")
        })
    }

    /// Adds a file written elsewhere (a recording closed as its partial).
    pub fn add(&mut self, staged: Staged) {
        self.files.push(staged);
    }

    /// Writes standard output's part, then renames every file, in the order
    /// added. (Should a rename fail, the files renamed before it stay new:
    /// renames in a folder of one's own do not fail as writes do.)
    pub fn commit(self) -> anyhow::Result<()> {
        let Batch { files, stdout } = self;
        if let Some(write) = stdout {
            write_stdout(write)?;
        }
        for f in files {
            commit(f)?;
        }
        Ok(())
    }
}

impl Default for Batch<'_> {
    fn default() -> Self {
        Self::new()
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
        // (The command line alone is wrong: a usage error.)
        return Err(super::usage(format!(
            "{} {all} write to standard output: give {but} of them a file",
            on_stdout
                .iter()
                .map(|f| format!("{f} -"))
                .collect::<Vec<_>>()
                .join(" and ")
        )));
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

    #[test]
    fn a_batch_replaces_its_files_together_or_none() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.json"), dir.path().join("b.csv"));
        std::fs::write(&a, "old a\n").unwrap();
        std::fs::write(&b, "old b\n").unwrap();
        let mut batch = Batch::new();
        batch.text(&a, "new a".into()).unwrap();
        assert!(partial_path(&a).exists(), "written to its partial file");
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a\n");
        let e = batch
            .write(&b, |w| {
                w.write_all(b"new, half")?;
                Err(io::Error::other("disk gone"))
            })
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("cannot write {}: disk gone", b.display())
        );
        drop(batch);
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a\n");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "old b\n");
        assert!(!partial_path(&a).exists() && !partial_path(&b).exists());
        let mut batch = Batch::new();
        batch.text(&a, "new a".into()).unwrap();
        batch.write(&b, |w| w.write_all(b"new b\n")).unwrap();
        batch.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new a\n");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "new b\n");
        assert!(!partial_path(&a).exists() && !partial_path(&b).exists());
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
