//! `roadrig run PRESET`: simulate a preset and report.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::preset::{self, Overrides, Preset};
use crate::run::{RunResult, execute};

/// The preset and the changes to its vehicle: shared by `run`, `frf` and
/// `modes` (which linearises the vehicle at rest and takes no more).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct VehicleArgs {
    /// Preset file (TOML), e.g. presets/truck-quarter-cabin.toml.
    pub preset: PathBuf,
    /// Override any preset value: `--set vehicle.dampers.suspension.coefficient_nspm=3000`
    /// (repeatable; values are TOML, bare words are strings).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Choose a load case defined in the preset (e.g. `laden`, `unladen`).
    #[arg(long, value_name = "NAME")]
    pub load_case: Option<String>,
}

impl VehicleArgs {
    pub fn load(&self) -> anyhow::Result<Preset> {
        let ov = Overrides {
            set: self.set.clone(),
            road: None,
            load_case: self.load_case.clone(),
        };
        Ok(preset::load(&self.preset, &ov)?)
    }
}

/// Options that change a preset before it is validated: its vehicle, and
/// the drive (road, speed, time steps); shared by `run` and `frf`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct PresetArgs {
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    /// Replace the road: KIND[:key=value,...], e.g. `iso:class=C,seed=7`,
    /// `sine:amplitude_m=0.01,frequency_hz=1`, `step:height_m=0.05`, `file:path=p.csv`.
    #[arg(long, value_name = "SPEC")]
    pub road: Option<String>,
    /// Simulated time, s.
    // (Negative values reach the checks that say what is allowed, instead
    // of being taken for flags.)
    #[arg(long, allow_hyphen_values = true, value_name = "S")]
    pub duration: Option<f64>,
    /// Distance to drive, m (instead of --duration).
    #[arg(long, allow_hyphen_values = true, value_name = "M")]
    pub distance: Option<f64>,
    /// Speed in m/s, or with a unit: 40km/h, 11m/s, 25mph.
    #[arg(long, allow_hyphen_values = true, value_name = "V")]
    pub speed: Option<String>,
    /// Fixed step, s.
    #[arg(long, allow_hyphen_values = true, value_name = "S")]
    pub dt: Option<f64>,
    /// rk4, bs3 (Bogacki–Shampine, "ode3") or heun2.
    #[arg(long)]
    pub integrator: Option<String>,
    /// Metric window FROM:TO in seconds (default: the whole run).
    #[arg(long, allow_hyphen_values = true, value_name = "FROM:TO")]
    pub window: Option<String>,
}

impl PresetArgs {
    /// All command-line changes as `--set` overrides, so that they are
    /// validated and reported like values in the file.
    pub fn overrides(&self) -> anyhow::Result<Overrides> {
        let mut set = self.vehicle.set.clone();
        if let Some(v) = &self.speed {
            let mps = preset::parse_speed(v)
                .map_err(anyhow::Error::msg)
                .context("--speed")?;
            set.push(format!("run.speed_mps={mps:?}"));
        }
        if self.duration.is_some() && self.distance.is_some() {
            bail!("give either --duration or --distance, not both");
        }
        if let Some(t) = self.duration {
            set.push(format!("run.duration_s={t:?}"));
        }
        if let Some(x) = self.distance {
            set.push(format!("run.distance_m={x:?}"));
        }
        if let Some(dt) = self.dt {
            set.push(format!("run.dt_s={dt:?}"));
        }
        if let Some(i) = &self.integrator {
            set.push(format!("run.integrator=\"{i}\""));
        }
        if let Some(w) = &self.window {
            let (a, b) = w
                .split_once(':')
                .with_context(|| format!("--window {w}: expected FROM:TO in seconds, e.g. 5:20"))?;
            let a: f64 = a
                .trim()
                .parse()
                .with_context(|| format!("--window {w}: `{a}` is not a number"))?;
            let b: f64 = b
                .trim()
                .parse()
                .with_context(|| format!("--window {w}: `{b}` is not a number"))?;
            set.push(format!("run.window_s=[{a:?}, {b:?}]"));
        }
        Ok(Overrides {
            set,
            road: self.road.clone(),
            load_case: self.vehicle.load_case.clone(),
        })
    }

    pub fn load(&self) -> anyhow::Result<Preset> {
        let ov = self.overrides()?;
        Ok(preset::load(&self.vehicle.preset, &ov)?)
    }
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub preset: PresetArgs,
    /// Write the machine-readable result as JSON to FILE, or `-` for stdout.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Write the time histories as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write a Rerun recording (.rrd) to FILE (a symbolic link is followed),
    /// or `-` for stdout (e.g. `| rerun -`).
    #[arg(long, value_name = "FILE|-")]
    pub rrd: Option<PathBuf>,
    #[command(flatten)]
    pub stream: crate::cli::record::StreamArgs,
    #[command(flatten)]
    pub recording: crate::cli::record::RecordingArgs,
    /// Share of the dissipated energy per road-frequency band by the low-pass
    /// sweep of [B]: cut-offs in Hz, e.g. `0.5,1,2,4,8,16` (one extra run each).
    #[arg(long, value_name = "HZ,HZ,...", value_delimiter = ',')]
    pub energy_bands: Vec<f64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let mut preset = args.preset.load()?;
    let json_target = args.json.clone().or_else(|| {
        preset
            .outputs
            .json
            .as_ref()
            .map(|p| p.display().to_string())
    });
    let csv_target = args.csv.clone().or_else(|| preset.outputs.csv.clone());
    if csv_target.as_deref() == Some(Path::new("-")) {
        bail!("--csv needs a file name (`-` for standard output is for --json only)");
    }
    let rrd_target = args.rrd.clone().or_else(|| preset.outputs.rrd.clone());
    let rrd_stdout = rrd_target.as_deref() == Some(Path::new("-"));
    let json_stdout = json_target.as_deref() == Some("-");
    if rrd_stdout && json_stdout {
        bail!("--json - and --rrd - both write to standard output: give one of them a file");
    }
    // The summary ends with every warning; without it they go to stderr.
    let stdout_free = !json_stdout && !rrd_stdout;
    let summary_shown = !args.quiet && stdout_free;
    if !summary_shown && !args.quiet {
        for w in &preset.warnings {
            eprintln!("{w}");
        }
    }
    // An output never overwrites an input or another output.
    let outputs: Vec<(&str, &Path)> = [
        (
            "--json",
            json_target.as_deref().filter(|j| *j != "-").map(Path::new),
        ),
        ("--csv", csv_target.as_deref()),
        ("--rrd", rrd_target.as_deref().filter(|_| !rrd_stdout)),
    ]
    .into_iter()
    .filter_map(|(flag, p)| p.map(|p| (flag, p)))
    .collect();
    let mut taken: Vec<(String, &Path)> = vec![("the preset".into(), preset.path.as_path())];
    if let crate::road::spec::RoadSpec::File(f) = &preset.road {
        taken.push(("the road profile".into(), f.path.as_path()));
    }
    for &(flag, out) in &outputs {
        if let Some((what, _)) = taken.iter().find(|(_, other)| same_path(out, other)) {
            bail!(
                "{flag} {} is also {what}: choose another file",
                out.display()
            );
        }
        taken.push((format!("the {flag} file"), out));
    }
    // Fail on unwritable outputs before simulating (a recording's file is
    // checked when it is opened).
    for &(_, p) in outputs.iter().filter(|(flag, _)| *flag != "--rrd") {
        check_writable(p)?;
    }
    // Options are checked before a recording is opened: opening truncates
    // the file, and a refused command must leave an existing one whole.
    let records = rrd_target.is_some() || args.stream.connect.is_some() || args.stream.serve;
    args.recording
        .check(records, "--rrd FILE (or --connect / --serve)")?;
    if !args.energy_bands.is_empty() {
        crate::run::check_cutoffs(&args.energy_bands)?;
    }
    // Without a CSV or a recording no series are stored: the metrics are
    // reduced as the solver goes.
    if csv_target.is_none() && !records {
        preset.settings.outputs = crate::solve::Outputs::Summary;
    }
    // Series too long for memory are refused before a recording is opened.
    crate::solve::check_memory(&preset.model, &preset.settings).map_err(|e| {
        if args.recording.decimate > 1 {
            anyhow::anyhow!(
                "{e}\n  (--decimate thins what the recording is sent, not the series the run keeps: run.output_every thins both)"
            )
        } else {
            e.into()
        }
    })?;
    let mut recorder = crate::cli::record::open(rrd_target.as_deref(), &args.stream, &preset)?;
    if let Some(rec) = recorder.as_mut() {
        args.recording.apply(rec);
        rec.set_overrides(crate::cli::record::overrides_given(&args.preset));
    }
    // Ctrl-C from here stops the solver, which returns what it simulated;
    // while the outputs are written it lets them finish (exit status 130).
    let _ctrl_c = super::interrupt::StopOnCtrlC::install();
    let result = execute(&preset);
    let (res, failure) = match result {
        Ok(r) => (Some(r), None),
        Err(p) => (None, Some(p)),
    };
    if let Some(failure) = failure {
        // Keep what was simulated: CSV and recording of the partial run.
        let mut notes = Vec::new();
        if let (Some(out), Some(sim), Some(road)) = (&failure.output, &failure.sim, &failure.road) {
            if let Some(p) = &csv_target {
                write_csv(out, p)?;
                notes.push(format!("the partial time histories are in {}", p.display()));
            }
            if let Some(rec) = recorder.as_mut() {
                let interrupted = matches!(
                    failure.error.downcast_ref::<crate::solve::SolveError>(),
                    Some(crate::solve::SolveError::Interrupted { .. })
                );
                let error = format!("{:#}", failure.error);
                rec.log_partial(&preset, sim, road, out, &error, interrupted)?;
                notes.push(match &rrd_target {
                    Some(_) if rrd_stdout => {
                        "the partial run is in the recording on standard output".into()
                    }
                    Some(p) => format!("the partial run is in the recording {}", p.display()),
                    None => "the partial run is in the recording".into(),
                });
            }
        }
        if let Some(rec) = recorder.take() {
            rec.finish()?;
        }
        // The JSON holds a finished run's figures only.
        if let Some(j) = json_target.as_deref().filter(|j| *j != "-") {
            notes.push(if Path::new(j).exists() {
                format!("no JSON was written ({j} is as it was)")
            } else {
                format!("no JSON was written to {j}")
            });
        }
        if summary_shown {
            for w in &preset.warnings {
                eprintln!("{w}");
            }
        }
        let mut msg = format!("{:#}", failure.error);
        for n in notes {
            msg.push_str(&format!("\n  {n}"));
        }
        bail!(msg);
    }
    let res = res.expect("either a result or a failure");
    report(
        &args,
        &preset,
        &res,
        json_target.as_deref(),
        csv_target.as_deref(),
        stdout_free,
    )?;
    if let Some(mut rec) = recorder.take() {
        rec.log_result(&preset, &res)?;
        rec.finish()?;
        // Said once the file is complete: on stderr when stdout is the JSON
        // (or the recording).
        if let Some(p) = rrd_target.as_ref().filter(|_| !rrd_stdout) {
            if summary_shown {
                println!("recording: {}", p.display());
            } else if !args.quiet {
                eprintln!("recording: {}", p.display());
            }
        }
    }
    Ok(())
}

fn report(
    args: &RunArgs,
    preset: &Preset,
    res: &RunResult,
    json: Option<&str>,
    csv: Option<&Path>,
    stdout_free: bool,
) -> anyhow::Result<()> {
    let bands = if args.energy_bands.is_empty() {
        None
    } else {
        Some(crate::run::energy_band_sweep(
            preset,
            res,
            &args.energy_bands,
        )?)
    };
    if let Some(target) = json {
        let mut value = res.to_json(preset);
        if let Some(b) = &bands {
            value["metrics"]["energy_bands"] = serde_json::to_value(b)?;
        }
        let text = serde_json::to_string_pretty(&value)?;
        if target == "-" {
            println!("{text}");
        } else {
            std::fs::write(target, text + "\n").with_context(|| format!("writing {target}"))?;
        }
    }
    if let Some(p) = csv {
        write_csv(&res.output, p)?;
    }
    if !args.quiet && !stdout_free {
        for w in &res.warnings {
            eprintln!("{w}");
        }
    }
    if !args.quiet && stdout_free {
        print!("{}", res.to_text(preset));
        if let Some(b) = &bands {
            println!("\ndissipated energy by road frequency (low-pass sweep)");
            for band in b {
                let from = band.from_hz;
                let span = match band.to_hz {
                    Some(to) => format!("{from:>7.2} – {to:>7.2} Hz"),
                    None => format!("{from:>7.2} Hz and above"),
                };
                println!(
                    "  {span:<21}   {:>10.2} J   {:>6.1} %",
                    super::rounded(band.energy_j, 2),
                    super::rounded(100.0 * band.share, 1)
                );
            }
        }
        if let Some(p) = csv {
            println!("time histories: {}", p.display());
        }
        if let Some(j) = json {
            println!("result: {j}");
        }
    }
    Ok(())
}

fn write_csv(out: &crate::solve::RunOutput, p: &Path) -> anyhow::Result<()> {
    let mut f = std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?;
    crate::record::csv::write(out, &mut f).with_context(|| format!("writing {}", p.display()))?;
    f.flush()?;
    Ok(())
}

/// Whether two paths name one file: as written, or resolved (a file that
/// does not exist yet by its folder).
pub(crate) fn same_path(a: &Path, b: &Path) -> bool {
    let resolved = |p: &Path| {
        std::fs::canonicalize(p).ok().or_else(|| {
            let dir = match p.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => Path::new("."),
            };
            Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
        })
    };
    a == b || matches!((resolved(a), resolved(b)), (Some(x), Some(y)) if x == y)
}

/// Fail early if `p` can't be created. Something there that is not a
/// regular file or a folder (a FIFO, a device) is not opened to find out:
/// opening a FIFO waits for its reader, a device may act on it.
pub fn check_writable(p: &Path) -> anyhow::Result<()> {
    if std::fs::metadata(p).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
        return Ok(());
    }
    let existed = p.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(p)
        .with_context(|| format!("cannot write {}", p.display()))?;
    if !existed {
        let _ = std::fs::remove_file(p);
    }
    Ok(())
}
