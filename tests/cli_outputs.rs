//! Where the commands write, and that they never lose data doing it: no
//! output over an input or another output, files written whole or not at
//! all (`FILE.partial`, then a rename) and a command's outputs together,
//! no `.partial` left by Ctrl-C, SIGTERM or SIGHUP, symbolic links kept,
//! `-` for standard output, a failed write to standard output an error and
//! one to standard error ignored (never a panic), and the exit statuses
//! the README gives.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A temporary folder with copies of the presets the tests use and a
/// generated road profile, `g.csv`.
struct Dir(tempfile::TempDir);

impl Dir {
    fn new() -> Self {
        let d = Dir(tempfile::tempdir().unwrap());
        for p in ["car-quarter.toml", "truck-quarter-pavement.toml"] {
            std::fs::copy(
                Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("presets")
                    .join(p),
                d.path(p),
            )
            .unwrap();
        }
        let out = d.run(&[
            "road", "gen", "--class", "C", "--length", "200", "--csv", "g.csv",
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        d
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.path().join(name)
    }

    fn command(&self, args: &[&str]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_roadrig"));
        c.current_dir(self.0.path())
            .args(args)
            .env("HOME", self.0.path())
            .env_remove("RUST_BACKTRACE");
        c
    }

    fn run(&self, args: &[&str]) -> Output {
        self.command(args).stdin(Stdio::null()).output().unwrap()
    }

    fn read(&self, name: &str) -> Vec<u8> {
        std::fs::read(self.path(name)).unwrap()
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Every subcommand refuses an output that is its input (the preset, the
/// profile) or another of its outputs, however spelt, with status 1 and
/// the file untouched.
#[test]
fn outputs_never_overwrite_inputs_or_each_other() {
    let d = Dir::new();
    let preset = d.read("car-quarter.toml");
    let profile = d.read("g.csv");
    let tyre = ["--to", "tyre:tyre"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["modes", "car-quarter.toml", "--json", "car-quarter.toml"],
            "--json car-quarter.toml is also the preset: choose another file",
        ),
        (
            [
                &["frf", "car-quarter.toml"][..],
                &tyre,
                &["--csv", "car-quarter.toml"],
            ]
            .concat(),
            "--csv car-quarter.toml is also the preset: choose another file",
        ),
        (
            [
                &["frf", "car-quarter.toml"][..],
                &tyre,
                &["--json", "./car-quarter.toml"],
            ]
            .concat(),
            "--json ./car-quarter.toml is also the preset: choose another file",
        ),
        (
            [
                &["frf", "car-quarter.toml"][..],
                &tyre,
                &["--json", "f.json", "--csv", "./f.json"],
            ]
            .concat(),
            "--csv ./f.json is also the --json file: choose another file",
        ),
        (
            vec![
                "frf",
                "car-quarter.toml",
                "--to",
                "tyre:tyre",
                "--road",
                "file:path=g.csv",
                "--oat",
                "--json",
                "g.csv",
            ],
            "--json g.csv is also the road profile: choose another file",
        ),
        (
            vec!["road", "psd", "g.csv", "--csv", "g.csv"],
            "--csv g.csv is also the profile file: choose another file",
        ),
        (
            vec!["road", "psd", "g.csv", "--csv", "p.csv", "--json", "p.csv"],
            "--json p.csv is also the --csv file: choose another file",
        ),
        (
            vec!["road", "iri", "g.csv", "--json", "g.csv"],
            "--json g.csv is also the profile file: choose another file",
        ),
        (
            vec![
                "run",
                "car-quarter.toml",
                "--duration",
                "1",
                "--json",
                "car-quarter.toml",
            ],
            "--json car-quarter.toml is also the preset: choose another file",
        ),
    ];
    for (args, says) in cases {
        let out = d.run(&args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    assert_eq!(d.read("car-quarter.toml"), preset);
    assert_eq!(d.read("g.csv"), profile);
    assert!(!d.path("f.json").exists() && !d.path("p.csv").exists());
    // A hard link is the same file too.
    std::fs::hard_link(d.path("g.csv"), d.path("same.csv")).unwrap();
    let out = d.run(&["road", "psd", "g.csv", "--csv", "same.csv"]);
    assert!(
        text(&out.stderr).contains("--csv same.csv is also the profile file"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(d.read("g.csv"), profile);
}

/// `-` is standard output for every `--csv` and `--json`; never a file
/// named `-`; and only one output at a time takes it.
#[test]
fn a_dash_is_standard_output() {
    let d = Dir::new();
    let out = d.run(&[
        "road", "gen", "--class", "C", "--length", "100", "--csv", "-",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).starts_with("distance_m,height_m\n"));
    assert!(!text(&out.stderr).contains("-> -"), "{}", text(&out.stderr));
    let out = d.run(&["road", "psd", "g.csv", "--csv", "-"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = text(&out.stdout);
    assert!(csv.starts_with("n_cpm,psd_m3\n"), "{csv}");
    assert!(
        csv.lines().skip(1).all(|l| l.split(',').count() == 2),
        "the CSV alone: {csv}"
    );
    // The JSON names its columns as the CSV does.
    let out = d.run(&["road", "psd", "g.csv", "--json", "-"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let n = v["n_cpm"].as_array().unwrap();
    assert_eq!(n.len(), v["psd_m3"].as_array().unwrap().len());
    assert_eq!(n.len(), csv.lines().count() - 1);
    let out = d.run(&[
        "frf",
        "car-quarter.toml",
        "--to",
        "tyre:tyre",
        "--csv",
        "-",
        "--points",
        "5",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(
        text(&out.stdout).lines().count(),
        6,
        "{}",
        text(&out.stdout)
    );
    assert!(text(&out.stdout).starts_with("frequency_hz,magnitude_n_per_m,"));
    let out = d.run(&["run", "car-quarter.toml", "--duration", "1", "--csv", "-"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).starts_with("time_s,distance_m,"),
        "no summary with it"
    );
    assert!(!d.path("-").exists(), "no file named -");
    for args in [
        &["road", "psd", "g.csv", "--csv", "-", "--json"][..],
        &["road", "psd", "g.csv", "--csv", "-", "--json", "-"],
        &[
            "frf",
            "car-quarter.toml",
            "--to",
            "tyre:tyre",
            "--csv",
            "-",
            "--json",
            "-",
        ],
        &[
            "run",
            "car-quarter.toml",
            "--duration",
            "1",
            "--csv",
            "-",
            "--json",
            "-",
        ],
    ] {
        let out = d.run(args);
        let stderr = text(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "a usage error: {args:?}: {stderr}"
        );
        assert!(
            stderr.contains("both write to standard output: give one of them a file"),
            "{args:?}: {stderr}"
        );
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    assert!(!d.path("-").exists(), "no file named -");
}

/// `road psd` and `road iri` take `--json` alone (stdout), `--json -` and
/// `--json FILE`, as the other commands do.
#[test]
fn road_json_takes_a_file_or_a_dash() {
    let d = Dir::new();
    for cmd in ["psd", "iri"] {
        let bare = d.run(&["road", cmd, "g.csv", "--json"]);
        assert!(bare.status.success(), "{}", text(&bare.stderr));
        let v: serde_json::Value = serde_json::from_slice(&bare.stdout).unwrap();
        let dash = d.run(&["road", cmd, "g.csv", "--json", "-"]);
        assert_eq!(dash.stdout, bare.stdout, "{cmd}");
        let file = d.run(&["road", cmd, "g.csv", "--json", "out.json"]);
        assert!(file.status.success(), "{}", text(&file.stderr));
        assert!(file.stdout.is_empty(), "JSON instead of the table");
        let w: serde_json::Value = serde_json::from_slice(&d.read("out.json")).unwrap();
        assert_eq!(v, w, "{cmd}");
    }
}

/// A two-point study of the car's suspension stiffness, 1 s runs.
const STUDY: &str = r#"preset = "car-quarter.toml"

[fixed]
"run.duration_s" = 1.0

[design]
kind = "full-factorial"
levels = 2

[[factors]]
name = "k_s"
key = "vehicle.springs.suspension.stiffness_npm"
low = 16000.0
high = 22000.0

[[responses]]
name = "rms_tyre"
path = "tyres.0.rms_dynamic_n"
"#;

/// A symbolic link given as an output stays a link, and the output lands
/// at its target: a dangling one's too; a check never removes what it did
/// not create.
#[cfg(unix)]
#[test]
fn a_link_stays_a_link() {
    let d = Dir::new();
    std::os::unix::fs::symlink("nowhere.csv", d.path("dang.csv")).unwrap();
    std::os::unix::fs::symlink("there.json", d.path("link.json")).unwrap();
    std::fs::write(d.path("there.json"), "old\n").unwrap();
    let out = d.run(&[
        "run",
        "car-quarter.toml",
        "--duration",
        "1",
        "--csv",
        "dang.csv",
        "--json",
        "link.json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    for (link, target) in [("dang.csv", "nowhere.csv"), ("link.json", "there.json")] {
        let m = std::fs::symlink_metadata(d.path(link)).unwrap();
        assert!(m.file_type().is_symlink(), "{link} is still a link");
        assert!(!d.path(&format!("{target}.partial")).exists());
    }
    assert!(text(&d.read("nowhere.csv")).starts_with("time_s,"));
    let v: serde_json::Value = serde_json::from_slice(&d.read("there.json")).unwrap();
    assert!(v["tyres"].is_array());
    // A refused run (its outputs checked, then refused: a usage error)
    // leaves a dangling link as it was.
    std::os::unix::fs::symlink("absent.csv", d.path("dang2.csv")).unwrap();
    let out = d.run(&["run", "car-quarter.toml", "--csv", "dang2.csv", "--rrd-f64"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        std::fs::symlink_metadata(d.path("dang2.csv"))
            .unwrap()
            .is_symlink()
    );
    assert!(!d.path("absent.csv").exists());
    // The same output through a link and by its target's name.
    let out = d.run(&[
        "road",
        "psd",
        "g.csv",
        "--csv",
        "dang2.csv",
        "--json",
        "absent.csv",
    ]);
    assert!(
        text(&out.stderr).contains("--json absent.csv is also the --csv file"),
        "{}",
        text(&out.stderr)
    );
}

/// What is not a regular file is refused as an output file, before the
/// work: it would be replaced.
#[test]
fn a_folder_is_no_output_file() {
    let d = Dir::new();
    std::fs::create_dir(d.path("folder")).unwrap();
    for args in [
        &["road", "psd", "g.csv", "--csv", "folder"][..],
        &["modes", "car-quarter.toml", "--json", "folder"],
        &[
            "run",
            "car-quarter.toml",
            "--duration",
            "1",
            "--csv",
            "folder",
        ],
    ] {
        let out = d.run(args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains("cannot write folder: it is a directory, not a regular file"),
            "{args:?}: {stderr}"
        );
    }
    assert!(d.path("folder").is_dir());
}

/// No file the command writes may grow past `bytes` (a write past it fails
/// with "File too large", as on a full disk; the check before the work
/// passes).
#[cfg(unix)]
fn limit_file_size(c: &mut Command, bytes: u64) {
    use std::os::unix::process::CommandExt as _;
    // SAFETY: only setrlimit() and signal(), async-signal-safe, between
    // fork and exec.
    unsafe {
        c.pre_exec(move || {
            let limit = libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &limit);
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
}

/// A write to standard output that fails is an error, status 1, in every
/// command: not a panic. (Standard output is a file that may not grow past
/// 16 bytes, as a full disk would stop it.)
#[cfg(unix)]
#[test]
fn a_failed_write_to_standard_output_is_an_error() {
    let d = Dir::new();
    for args in [
        &["run", "car-quarter.toml", "--duration", "1", "--json", "-"][..],
        &["run", "car-quarter.toml", "--duration", "1"],
        &["run", "car-quarter.toml", "--duration", "1", "--csv", "-"],
        &["road", "psd", "g.csv", "--json"],
        &["road", "psd", "g.csv"],
        &["road", "iri", "g.csv"],
        &["road", "gen", "--class", "C", "--length", "100"],
        &["modes", "car-quarter.toml"],
        &["frf", "car-quarter.toml", "--to", "tyre:tyre"],
    ] {
        let stdout = std::fs::File::create(d.path("stdout")).unwrap();
        let mut c = d.command(args);
        limit_file_size(&mut c, 16);
        let out = c.stdout(stdout).stdin(Stdio::null()).output().unwrap();
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: cannot write to standard output: File too large"),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// `-q` silences the summary, not the warnings of a doubtful run.
#[test]
fn quiet_keeps_the_warnings() {
    let d = Dir::new();
    let args = [
        "run",
        "truck-quarter-pavement.toml",
        "--duration",
        "2",
        "--dt",
        "0.02",
    ];
    let out = d.run(&[&args[..], &["-q"]].concat());
    assert_eq!(out.status.code(), Some(0), "a doubtful run succeeds");
    assert!(out.stdout.is_empty());
    let stderr = text(&out.stderr);
    assert!(stderr.contains("above rk4's stability limit"), "{stderr}");
    // Without -q they end the summary, on stdout.
    let out = d.run(&args);
    assert!(text(&out.stdout).contains("above rk4's stability limit"));
}

/// Exit statuses: 0 success, 1 an error found while working (the files
/// judge the value), 2 a usage error: an option's value out of its range,
/// in every subcommand, and options that conflict or need another.
#[test]
fn exit_statuses() {
    let d = Dir::new();
    std::fs::write(d.path("bad.toml"), "[vehicle\n").unwrap();
    let p = "car-quarter.toml";
    let usage: &[(&[&str], &str)] = &[
        (
            &["road", "gen", "--class", "Z"],
            "expected an ISO 8608 class A…H",
        ),
        (
            &["road", "gen", "--waviness", "9"],
            "must be between 0 and 6",
        ),
        (
            &["road", "gen", "--class", "C", "--spacing", "0"],
            "must be a positive length in m",
        ),
        (&["road", "gen", "--gd-n0", "-1"], "must be a positive"),
        (
            &["road", "gen", "--class", "C", "--n-min", "5"],
            "must be greater than n_min = 5 cycles/m",
        ),
        (&["road", "gen"], "give --class A…H or --gd-n0 M3"),
        (
            &["frf", p, "--fmin", "0"],
            "'--fmin <FMIN>': must be a positive frequency in Hz",
        ),
        (
            &["frf", p, "--to", "tyre:tyre", "--fmin", "10", "--fmax", "1"],
            "the highest frequency must be above the lowest",
        ),
        (
            &["frf", p],
            "give an output with --to; this model offers: tyre:tyre",
        ),
        (
            &["frf", p, "--to", "tyre:tyre", "--dt", "0.01"],
            "--dt would have no effect",
        ),
        (&["run", p, "--speed", "abc"], "`abc` is not a speed"),
        (
            &["run", p, "--duration", "-1"],
            "must be a positive time in s",
        ),
        (
            &["run", p, "--dt", "0"],
            "must be a positive time step in s",
        ),
        (
            &["run", p, "--integrator", "rk9"],
            "unknown integrator `rk9`",
        ),
        (&["run", p, "--window", "5:2"], "with 0 <= FROM < TO"),
        (&["run", p, "--window", "x"], "expected FROM:TO in seconds"),
        (
            &["run", p, "--energy-bands", "5,2"],
            "--energy-bands: energy band cut-offs must be positive and ascending",
        ),
        (
            &["run", p, "--duration", "1", "--distance", "5"],
            "cannot be used with",
        ),
        (
            &["run", p, "--decimate", "3"],
            "--decimate only changes a recording",
        ),
        (&["run", p, "--connect=no:such:port"], "bad Rerun address"),
        (&["tui", p, "--connect=no:such:port"], "bad Rerun address"),
        (
            &["study", "s.toml", "--shard", "1/2"],
            "--shard 1/2 needs --json FILE for the partial result",
        ),
        (
            &["study", "s.toml", "--json", "-", "--csv", "-"],
            "--json - and --csv - both write to standard output",
        ),
        (
            &["modes", p, "--linearisation", "sideways"],
            "invalid value",
        ),
    ];
    std::fs::write(d.path("s.toml"), STUDY).unwrap();
    for &(args, says) in usage {
        let out = d.run(args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    // Values only the preset can judge are errors of status 1.
    let by_the_files: &[(&[&str], &str)] = &[
        (
            &["run", p, "--window", "5:200"],
            "the run lasts 10 s; the window must lie within it",
        ),
        (
            &["run", p, "--load-case", "none"],
            "load case `none` is not defined",
        ),
        (&["frf", p, "--to", "tyre:nope"], "unknown"),
        (
            &["road", "psd", "g.csv", "--segment", "5000"],
            "is longer than the profile",
        ),
    ];
    for &(args, says) in by_the_files {
        let out = d.run(args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    for (args, code) in [
        (&["modes", "car-quarter.toml"][..], 0),
        (&["modes", "bad.toml"], 1),
        (&["run", "car-quarter.toml", "--set", "run.nope=1"], 1),
        (&["run", "car-quarter.toml", "--nope"], 2),
        (
            &[
                "run",
                "car-quarter.toml",
                "--rrd",
                "x.rrd",
                "--decimate",
                "0",
            ],
            2,
        ),
        (
            &[
                "run",
                "car-quarter.toml",
                "--rrd",
                "x.rrd",
                "--scene-fps",
                "0",
            ],
            2,
        ),
        (
            &[
                "frf",
                "car-quarter.toml",
                "--to",
                "tyre:tyre",
                "--points",
                "1",
            ],
            2,
        ),
        (&["road", "iri", "g.csv", "--segment", "0"], 2),
        (&["road", "psd", "g.csv", "--segment", "-5"], 2),
        (&["road", "psd"], 2),
    ] {
        let out = d.run(args);
        assert_eq!(
            out.status.code(),
            Some(code),
            "{args:?}: {}",
            text(&out.stderr)
        );
    }
    assert!(!d.path("x.rrd").exists());
    let out = d.run(&[
        "run",
        "car-quarter.toml",
        "--rrd",
        "x.rrd",
        "--decimate",
        "0",
    ]);
    assert!(
        text(&out.stderr).contains("'--decimate <DECIMATE>': must be at least 1"),
        "{}",
        text(&out.stderr)
    );
}

/// Sends SIGINT to a child started with SIGINT's default action.
#[cfg(unix)]
fn interrupt(child: &std::process::Child) {
    // SAFETY: signalling the child process started by the test.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
}

/// Spawns a child with SIGINT's, SIGTERM's and SIGHUP's default actions
/// (whatever the test runner's are), stderr piped.
#[cfg(unix)]
fn spawn_interruptible(mut c: Command) -> std::process::Child {
    use std::os::unix::process::CommandExt as _;
    // SAFETY: only signal(), async-signal-safe, between fork and exec.
    unsafe {
        c.pre_exec(|| {
            for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
                libc::signal(s, libc::SIG_DFL);
            }
            Ok(())
        });
    }
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until `partial` appears (true) or the child ends (false).
#[cfg(unix)]
fn partial_appears(child: &mut std::process::Child, partial: &Path) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(120) {
        if partial.exists() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("the command neither ended nor began its output");
}

/// Ctrl-C while an output file is written ends the command with the old
/// file as it was and no `.partial` left (or, when the write was done
/// first, with the whole new file): never a truncated file.
#[cfg(unix)]
#[test]
fn ctrl_c_while_writing_leaves_the_old_file() {
    let d = Dir::new();
    std::fs::write(d.path("road.csv"), "old\n").unwrap();
    // 4e6 samples: a second or more of writing.
    let mut child = spawn_interruptible(d.command(&[
        "road", "gen", "--class", "C", "--length", "200000", "--csv", "road.csv",
    ]));
    assert!(
        partial_appears(&mut child, &d.path("road.csv.partial")),
        "written to road.csv.partial first"
    );
    interrupt(&child);
    let out = child.wait_with_output().unwrap();
    assert!(
        !d.path("road.csv.partial").exists(),
        "{}",
        text(&out.stderr)
    );
    let now = text(&d.read("road.csv"));
    if out.status.success() {
        eprintln!("road gen had written its file before the Ctrl-C");
        assert_eq!(now.lines().count(), 4_000_002, "whole");
    } else {
        use std::os::unix::process::ExitStatusExt as _;
        assert_eq!(out.status.signal(), Some(libc::SIGINT));
        assert_eq!(now, "old\n");
    }

    // `run`: the first Ctrl-C stops the run, whose outputs are written; a
    // second, while they are, ends it at once.
    std::fs::write(d.path("out.csv"), "old\n").unwrap();
    let mut child = spawn_interruptible(d.command(&[
        "run",
        "car-quarter.toml",
        "--duration",
        "20000",
        "--csv",
        "out.csv",
        "-q",
    ]));
    std::thread::sleep(Duration::from_millis(1000));
    interrupt(&child);
    let first = Instant::now();
    let seen = partial_appears(&mut child, &d.path("out.csv.partial"));
    assert!(seen, "written to out.csv.partial first");
    // (A second press within half a second is taken for the same one.)
    while first.elapsed() < Duration::from_millis(600) {
        std::thread::sleep(Duration::from_millis(5));
    }
    interrupt(&child);
    let out = child.wait_with_output().unwrap();
    let stderr = text(&out.stderr);
    assert!(!d.path("out.csv.partial").exists(), "{stderr}");
    let now = text(&d.read("out.csv"));
    if out.status.code() == Some(130) {
        eprintln!("run had written its file before the second Ctrl-C");
        assert!(now.starts_with("time_s,"), "{stderr}");
    } else {
        use std::os::unix::process::ExitStatusExt as _;
        assert_eq!(out.status.signal(), Some(libc::SIGINT), "{stderr}");
        assert_eq!(now, "old\n");
    }
}

/// Sends `signal` to a child.
#[cfg(unix)]
fn send(child: &std::process::Child, signal: libc::c_int) {
    // SAFETY: signalling the child process started by the test.
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
}

/// The `.partial` files in the test's folder.
fn partials(d: &Dir) -> Vec<String> {
    std::fs::read_dir(d.0.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect()
}

/// SIGTERM while `run` simulates does what Ctrl-C does: the run stops,
/// its CSV and recording keep what was simulated, no `.partial` is left,
/// and the status is 128 + 15. SIGHUP where nothing stops (`road gen`)
/// ends the process as the signal does, with the file being written
/// removed first: the old file stays, and no `.partial`.
#[cfg(unix)]
#[test]
fn sigterm_and_sighup_leave_no_partial_file() {
    let d = Dir::new();
    std::fs::write(d.path("out.csv"), "old\n").unwrap();
    std::fs::write(d.path("out.json"), "old\n").unwrap();
    // 2e7 steps (many seconds), 1 sample in 1000 kept: small outputs.
    let mut child = spawn_interruptible(d.command(&[
        "run",
        "car-quarter.toml",
        "--duration",
        "20000",
        "--set",
        "run.output_every=1000",
        "--csv",
        "out.csv",
        "--json",
        "out.json",
        "--rrd",
        "out.rrd",
        "-q",
    ]));
    // The recording is written as the run goes.
    assert!(
        partial_appears(&mut child, &d.path("out.rrd.partial")),
        "written to out.rrd.partial first"
    );
    // (Well into the run, whose signal guard comes just after the
    // recording is opened.)
    std::thread::sleep(Duration::from_millis(1000));
    send(&child, libc::SIGTERM);
    let out = child.wait_with_output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("interrupted (SIGTERM) at t = "), "{stderr}");
    assert!(partials(&d).is_empty(), "{:?}: {stderr}", partials(&d));
    assert!(text(&d.read("out.csv")).starts_with("time_s,"), "{stderr}");
    assert_eq!(text(&d.read("out.json")), "old\n", "a finished run's only");
    assert!(d.path("out.rrd").exists(), "{stderr}");

    std::fs::write(d.path("road.csv"), "old\n").unwrap();
    // 4e6 samples: a second or more of writing.
    let mut child = spawn_interruptible(d.command(&[
        "road", "gen", "--class", "C", "--length", "200000", "--csv", "road.csv",
    ]));
    assert!(
        partial_appears(&mut child, &d.path("road.csv.partial")),
        "written to road.csv.partial first"
    );
    send(&child, libc::SIGHUP);
    let out = child.wait_with_output().unwrap();
    assert!(partials(&d).is_empty(), "{}", text(&out.stderr));
    if out.status.success() {
        eprintln!("road gen had written its file before the SIGHUP");
    } else {
        use std::os::unix::process::ExitStatusExt as _;
        assert_eq!(out.status.signal(), Some(libc::SIGHUP));
        assert_eq!(text(&d.read("road.csv")), "old\n");
    }
}

/// Warnings and errors written to a standard error that fails (a full
/// disk: `2>/dev/full`) are lost, not a panic: the status is the
/// command's own.
#[cfg(target_os = "linux")]
#[test]
fn a_failing_standard_error_changes_no_status() {
    let d = Dir::new();
    std::fs::write(d.path("bad.toml"), "[vehicle\n").unwrap();
    let warns = [
        "run",
        "truck-quarter-pavement.toml",
        "--duration",
        "2",
        "--dt",
        "0.02",
        "-q",
    ];
    for (args, code) in [
        // A doubtful run: its warnings go to stderr.
        (&warns[..], 0),
        (
            &[
                "road", "gen", "--class", "C", "--length", "50", "--csv", "r.csv",
            ],
            0,
        ),
        (&["modes", "bad.toml"], 1),
        (&["run", "car-quarter.toml", "--json", "-", "--csv", "-"], 2),
        (&["run", "car-quarter.toml", "--nope"], 2),
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = d
            .command(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(full)
            .status()
            .unwrap();
        assert_eq!(out.code(), Some(code), "{args:?} (101 is a panic)");
    }
}

/// A command's outputs are each written to their partial file first and
/// all renamed together, so a write that fails (past a file-size limit
/// that the early check passes) leaves every old output as it was and no
/// `.partial`: `run --json --csv --rrd` whose CSV fails keeps its old JSON
/// and recording, `road psd --csv --json` whose JSON fails its old CSV.
#[cfg(unix)]
#[test]
fn outputs_are_replaced_together_or_not_at_all() {
    let d = Dir::new();
    let run = [
        "run",
        "car-quarter.toml",
        "--duration",
        "1",
        "--json",
        "o.json",
        "--csv",
        "o.csv",
        "--rrd",
        "o.rrd",
        "--decimate",
        "10",
        "--scene-fps",
        "5",
        "-q",
    ];
    let psd = ["road", "psd", "g.csv", "--csv", "p.csv", "--json", "p.json"];
    // (The run's JSON takes about 4 kB, its CSV 450 kB; the PSD's CSV
    // 8 kB, its JSON 13 kB.)
    for (args, outputs, limit, fails) in [
        (
            &run[..],
            &["o.json", "o.csv", "o.rrd"][..],
            64 << 10,
            "o.csv",
        ),
        (&psd, &["p.csv", "p.json"], 10 << 10, "p.json"),
    ] {
        for f in outputs {
            std::fs::write(d.path(f), "old\n").unwrap();
        }
        let mut c = d.command(args);
        limit_file_size(&mut c, limit);
        let out = c.stdin(Stdio::null()).output().unwrap();
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains(&format!("cannot write {fails}: File too large")),
            "{args:?}: {stderr}"
        );
        for f in outputs {
            assert_eq!(text(&d.read(f)), "old\n", "{f}: {stderr}");
        }
        assert!(partials(&d).is_empty(), "{:?}", partials(&d));
        // Without the limit all are replaced.
        let out = d.run(args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        for f in outputs {
            assert_ne!(text(&d.read(f)), "old\n", "{f}");
        }
        assert!(partials(&d).is_empty(), "{:?}", partials(&d));
    }
}

/// A study never writes an output over the road profile its preset reads
/// (as the preset's `[road]` has it, or as the study's `[fixed]` sets it):
/// refused before any run, the profile untouched.
#[test]
fn a_study_never_overwrites_its_road_profile() {
    let d = Dir::new();
    let preset = text(&d.read("car-quarter.toml"));
    let on_file = preset.replace(
        "kind = \"sine\"\namplitude_m = 0.02\nfrequency_hz = 1.0",
        "kind = \"file\"\npath = \"g.csv\"",
    );
    assert_ne!(on_file, preset, "the sine road replaced");
    std::fs::write(d.path("on-file.toml"), on_file).unwrap();
    std::fs::write(
        d.path("s.toml"),
        STUDY.replace("car-quarter.toml", "on-file.toml"),
    )
    .unwrap();
    std::fs::copy(d.path("g.csv"), d.path("h.csv")).unwrap();
    std::fs::write(
        d.path("fixed.toml"),
        STUDY
            .replace("car-quarter.toml", "on-file.toml")
            .replace("[fixed]\n", "[fixed]\n\"road.path\" = \"h.csv\"\n"),
    )
    .unwrap();
    let profile = d.read("g.csv");
    for (args, says) in [
        (
            &["study", "s.toml", "--csv", "g.csv"][..],
            "--csv g.csv is also the road profile: choose another file",
        ),
        (
            &["study", "fixed.toml", "--json", "./h.csv"],
            "--json ./h.csv is also the road profile: choose another file",
        ),
    ] {
        let out = d.run(args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    assert_eq!(d.read("g.csv"), profile);
    assert_eq!(d.read("h.csv"), profile);
    // The study runs on that road, its outputs elsewhere.
    let out = d.run(&["study", "s.toml", "--csv", "points.csv", "-q"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

/// `study --csv -` (and `--json -`, `--rrd -`) writes to standard output,
/// as `run` does: that output alone, without the tables; two outputs on
/// `-` are a usage error.
#[test]
fn a_study_writes_to_standard_output() {
    let d = Dir::new();
    std::fs::write(d.path("s.toml"), STUDY).unwrap();
    let out = d.run(&["study", "s.toml", "--csv", "-", "--json", "r.json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = text(&out.stdout);
    assert!(
        csv.starts_with("index,label,k_s,rms_tyre,error,warnings\n"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 3, "the CSV alone: {csv}");
    assert!(csv.ends_with("\n") && !csv.ends_with("\n\n"), "{csv:?}");
    let v: serde_json::Value = serde_json::from_slice(&d.read("r.json")).unwrap();
    assert!(v.is_object());
    assert!(!d.path("-").exists(), "no file named -");
    let out = d.run(&["study", "s.toml", "--json", "-"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.is_object());
    #[cfg(feature = "rerun")]
    {
        let out = d.run(&["study", "s.toml", "--rrd", "-"]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert!(out.stdout.starts_with(b"RRF2"), "a recording alone");
    }
    let out = d.run(&["study", "s.toml", "--csv", "-", "--rrd", "-"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("--csv - and --rrd - both write to standard output"),
        "{}",
        text(&out.stderr)
    );
    assert!(out.stdout.is_empty());
}
