//! `roadrig run PRESET`: simulate a preset and report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::cli::output;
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
    // (Negative values reach the value parser, which says what is allowed,
    // instead of being taken for flags.)
    #[arg(long, allow_hyphen_values = true, value_name = "S", value_parser = parse_duration, conflicts_with = "distance")]
    pub duration: Option<f64>,
    /// Distance to drive, m (instead of --duration).
    #[arg(long, allow_hyphen_values = true, value_name = "M", value_parser = parse_distance)]
    pub distance: Option<f64>,
    /// Speed in m/s, or with a unit: 40km/h, 11m/s, 25mph.
    #[arg(long, allow_hyphen_values = true, value_name = "V", value_parser = parse_speed)]
    pub speed: Option<String>,
    /// Fixed step, s.
    #[arg(long, allow_hyphen_values = true, value_name = "S", value_parser = parse_dt)]
    pub dt: Option<f64>,
    /// rk4, bs3 (Bogacki–Shampine, "ode3") or heun2.
    #[arg(long, value_parser = parse_integrator)]
    pub integrator: Option<String>,
    /// Metric window FROM:TO in seconds (default: the whole run).
    #[arg(long, allow_hyphen_values = true, value_name = "FROM:TO", value_parser = check_window)]
    pub window: Option<String>,
}

// The drive's values are checked as the command line is read (a usage
// error, status 2); what only the preset can judge (a step not shorter
// than the run, a window beyond it) is checked with the preset's values.

fn parse_duration(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive time in s")
}

fn parse_distance(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive distance in m")
}

fn parse_dt(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive time step in s")
}

/// `--speed`: checked, and kept as given (a recording shows it so).
fn parse_speed(s: &str) -> Result<String, String> {
    preset::parse_speed(s).map(|_| s.to_string())
}

/// `--integrator`: checked, and kept as given.
fn parse_integrator(s: &str) -> Result<String, String> {
    s.parse::<crate::solve::Integrator>().map(|_| s.to_string())
}

/// `--window FROM:TO`: checked, and kept as given.
fn check_window(w: &str) -> Result<String, String> {
    parse_window(w).map(|_| w.to_string())
}

/// `FROM:TO` in s, with 0 <= FROM < TO.
fn parse_window(w: &str) -> Result<(f64, f64), String> {
    let (a, b) = w
        .split_once(':')
        .ok_or_else(|| "expected FROM:TO in seconds, e.g. 5:20".to_string())?;
    let number = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("`{x}` is not a number of seconds"))
    };
    let (a, b) = (number(a)?, number(b)?);
    if !(a >= 0.0 && b > a && b.is_finite()) {
        return Err("expected FROM:TO in s with 0 <= FROM < TO".to_string());
    }
    Ok((a, b))
}

impl PresetArgs {
    /// All command-line changes as `--set` overrides, so that they are
    /// validated and reported like values in the file.
    pub fn overrides(&self) -> anyhow::Result<Overrides> {
        let mut set = self.vehicle.set.clone();
        // (The values were checked as the command line was read.)
        if let Some(v) = &self.speed {
            let mps = preset::parse_speed(v)
                .map_err(anyhow::Error::msg)
                .context("--speed")?;
            set.push(format!("run.speed_mps={mps:?}"));
        }
        if self.duration.is_some() && self.distance.is_some() {
            return Err(super::usage(
                "give either --duration or --distance, not both",
            ));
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
            let (a, b) = parse_window(w).map_err(|e| super::usage(format!("--window {w}: {e}")))?;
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
    /// Write the machine-readable result as JSON to FILE, or `-` for stdout
    /// (instead of the summary; warnings go to stderr).
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<PathBuf>,
    /// Write the time histories as CSV to FILE, or `-` for stdout (instead
    /// of the summary; warnings go to stderr).
    #[arg(long, value_name = "FILE|-")]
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
    /// No summary: print nothing but warnings and errors (on stderr).
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    if !args.energy_bands.is_empty() {
        crate::run::check_cutoffs(&args.energy_bands)
            .map_err(|e| super::usage(format!("--energy-bands: {e}")))?;
    }
    let mut preset = args.preset.load()?;
    let json_target = args.json.clone().or_else(|| preset.outputs.json.clone());
    let csv_target = args.csv.clone().or_else(|| preset.outputs.csv.clone());
    let rrd_target = args.rrd.clone().or_else(|| preset.outputs.rrd.clone());
    let on_stdout = |t: &Option<PathBuf>| t.as_deref().is_some_and(output::is_stdout);
    let (json_stdout, csv_stdout, rrd_stdout) = (
        on_stdout(&json_target),
        on_stdout(&csv_target),
        on_stdout(&rrd_target),
    );
    let outputs: Vec<(&str, &Path)> = [
        ("--json", json_target.as_deref()),
        ("--csv", csv_target.as_deref()),
        ("--rrd", rrd_target.as_deref()),
    ]
    .into_iter()
    .filter_map(|(flag, p)| p.map(|p| (flag, p)))
    .collect();
    output::check_one_stdout(&outputs)?;
    // The summary ends with every warning; without it (-q, or stdout
    // taken by an output) they go to stderr.
    let stdout_free = !json_stdout && !csv_stdout && !rrd_stdout;
    let summary_shown = !args.quiet && stdout_free;
    if !summary_shown {
        for w in &preset.warnings {
            output::eprint_line(w);
        }
    }
    // An output never overwrites an input or another output.
    output::check_no_overwrite(&output::preset_inputs(&preset), &outputs)?;
    // Fail on unwritable outputs before simulating (a recording's file is
    // checked when it is opened).
    for &(_, p) in outputs
        .iter()
        .filter(|(flag, p)| *flag != "--rrd" && !output::is_stdout(p))
    {
        output::check_file(p)?;
    }
    // Options are checked before a recording is opened: opening truncates
    // the file, and a refused command must leave an existing one whole.
    let records = rrd_target.is_some() || args.stream.connect.is_some() || args.stream.serve;
    args.recording
        .check(records, "--rrd FILE (or --connect / --serve)")?;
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
    // Ctrl-C (SIGTERM, SIGHUP) from here stops the solver, which returns
    // what it simulated; while the outputs are written it lets them finish
    // (exit status 128 + the signal's number).
    let stop = super::interrupt::StopOnSignal::install();
    let result = execute(&preset);
    let (res, failure) = match result {
        Ok(r) => (Some(r), None),
        Err(p) => (None, Some(p)),
    };
    if let Some(failure) = failure {
        // Keep what was simulated: CSV and recording of the partial run,
        // replaced together.
        let mut batch = output::Batch::new();
        let mut notes = Vec::new();
        if let (Some(out), Some(sim), Some(road)) = (&failure.output, &failure.sim, &failure.road) {
            if let Some(p) = &csv_target {
                batch.write(p, |w| crate::record::csv::write(out, w))?;
                notes.push(if output::is_stdout(p) {
                    "the partial time histories are on standard output".to_string()
                } else {
                    format!("the partial time histories are in {}", p.display())
                });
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
        close_into(&mut recorder, &mut batch)?;
        batch.commit()?;
        serve(recorder, stop)?;
        // The JSON holds a finished run's figures only.
        if let Some(j) = json_target.as_deref().filter(|j| !output::is_stdout(j)) {
            let j = j.display();
            notes.push(if json_target.as_deref().is_some_and(Path::exists) {
                format!("no JSON was written ({j} is as it was)")
            } else {
                format!("no JSON was written to {j}")
            });
        }
        if summary_shown {
            for w in &preset.warnings {
                output::eprint_line(w);
            }
        }
        let mut msg = format!("{:#}", failure.error);
        for n in notes {
            msg.push_str(&format!("\n  {n}"));
        }
        bail!(msg);
    }
    let res = res.expect("either a result or a failure");
    let recorded = recorder.as_ref().is_some_and(|r| !r.serves());
    // The JSON, the CSV and the recording are replaced together, before
    // the summary.
    let commit = |mut batch: output::Batch<'_>, json: &serde_json::Value, text: &str| {
        if let Some(rec) = recorder.as_mut() {
            rec.log_result_with(&preset, &res, json.clone(), text.to_string())?;
        }
        close_into(&mut recorder, &mut batch)?;
        batch.commit()
    };
    report(
        &args,
        &preset,
        &res,
        json_target.as_deref(),
        csv_target.as_deref(),
        stdout_free,
        commit,
    )?;
    // Said once the file is complete: on stderr when stdout is the JSON
    // (or the recording).
    if let Some(p) = rrd_target.as_ref().filter(|_| recorded && !rrd_stdout) {
        if summary_shown {
            output::print(&format!("recording: {}\n", p.display()))?;
        } else if !args.quiet {
            output::eprint_line(format_args!("recording: {}", p.display()));
        }
    }
    serve(recorder, stop)
}

/// Closes a recording that is not served into the command's outputs
/// (its file is renamed with them).
fn close_into(
    recorder: &mut Option<crate::cli::record::Recording>,
    batch: &mut output::Batch<'_>,
) -> anyhow::Result<()> {
    if let Some(rec) = recorder.take_if(|r| !r.serves())
        && let Some(staged) = rec.close()?
    {
        batch.add(staged);
    }
    Ok(())
}

/// Serves a `--serve` recording until the process is stopped: the first
/// Ctrl-C ends it (the guard goes), as the message says.
fn serve(
    recorder: Option<crate::cli::record::Recording>,
    stop: super::interrupt::StopOnSignal,
) -> anyhow::Result<()> {
    if let Some(rec) = recorder {
        drop(stop);
        rec.finish()?;
    }
    Ok(())
}

fn report(
    args: &RunArgs,
    preset: &Preset,
    res: &RunResult,
    json: Option<&Path>,
    csv: Option<&Path>,
    stdout_free: bool,
    commit: impl FnOnce(output::Batch<'_>, &serde_json::Value, &str) -> anyhow::Result<()>,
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
    // The JSON and the text as every output has them (the recording too).
    let mut value = res.to_json(preset);
    let mut o = res.to_text(preset);
    if let Some(b) = &bands {
        value["metrics"]["energy_bands"] = serde_json::to_value(b)?;
        let _ = writeln!(o, "\ndissipated energy by road frequency (low-pass sweep)");
        for band in b {
            let from = band.from_hz;
            let span = match band.to_hz {
                Some(to) => format!("{from:>7.2} – {to:>7.2} Hz"),
                None => format!("{from:>7.2} Hz and above"),
            };
            let _ = writeln!(
                o,
                "  {span:<21}   {:>10.2} J   {:>6.1} %",
                super::rounded(band.energy_j, 2),
                super::rounded(100.0 * band.share, 1)
            );
        }
    }
    // Every output to its partial file, then all renamed (`commit`).
    let mut batch = output::Batch::new();
    if let Some(target) = json {
        batch.text(target, serde_json::to_string_pretty(&value)?)?;
    }
    if let Some(p) = csv {
        batch.write(p, |w| crate::record::csv::write(&res.output, w))?;
    }
    commit(batch, &value, &o)?;
    // (-q too: it silences the summary, not the warnings.)
    if args.quiet || !stdout_free {
        for w in &res.warnings {
            output::eprint_line(w);
        }
    }
    if !args.quiet && stdout_free {
        if let Some(p) = csv {
            let _ = writeln!(o, "time histories: {}", p.display());
        }
        if let Some(j) = json {
            let _ = writeln!(o, "result: {}", j.display());
        }
        output::print(&o)?;
    }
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
