//! The Rerun side of `run` (and the TUI): open the sink before simulating,
//! log the run, close the file. Without the `rerun` feature every request
//! for a recording is a clear error.

use std::path::Path;

use crate::cli::output;
use crate::preset::Preset;
use crate::road::Road;
use crate::road::spec::RoadSpec;
use crate::run::RunResult;
use crate::solve::{RunOutput, Simulation};

/// A change to the preset given with a run: the option and its value as
/// given (`--set`, `vehicle.dampers.front.coefficient_nspm=3000`). A
/// recording lists them all in `/run/info` and names the run by them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Override {
    pub option: &'static str,
    pub value: String,
}

impl Override {
    /// A `--set KEY=VALUE` (also the TUI's edits).
    pub fn set(value: impl Into<String>) -> Self {
        Override {
            option: "--set",
            value: value.into(),
        }
    }

    /// As given: `--set KEY=VALUE`, `--speed 40km/h`.
    pub fn shown(&self) -> String {
        format!("{} {}", self.option, self.value)
    }

    /// `key = value` for the recording's name, the key without its
    /// `vehicle.` or `run.` (`dampers.front.coefficient_nspm = 3000`,
    /// `duration_s = 2`); None for what the name shows anyway (the road and
    /// the speed).
    #[cfg_attr(not(feature = "rerun"), allow(dead_code))]
    fn compact(&self) -> Option<String> {
        let short = |k: &str| {
            let k = k.trim();
            k.strip_prefix("vehicle.")
                .or_else(|| k.strip_prefix("run."))
                .unwrap_or(k)
                .to_string()
        };
        let key = match self.option {
            "--set" => {
                return Some(match self.value.split_once('=') {
                    Some((k, v)) => format!("{} = {}", short(k), v.trim()),
                    None => self.value.trim().to_string(),
                });
            }
            "--road" | "--speed" => return None,
            "--load-case" => "load_case",
            "--duration" => "duration_s",
            "--distance" => "distance_m",
            "--dt" => "dt_s",
            "--integrator" => "integrator",
            "--window" => "window_s",
            other => other.trim_start_matches('-'),
        };
        Some(format!("{key} = {}", self.value.trim()))
    }
}

/// The label of a run with these overrides: their compact forms, by `, `.
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
pub fn override_label(overrides: &[Override]) -> String {
    overrides
        .iter()
        .filter_map(Override::compact)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Every change `run` (or `frf`) makes to its preset, as given, `--set`s
/// first in their order.
pub fn overrides_given(args: &crate::cli::run::PresetArgs) -> Vec<Override> {
    let v = &args.vehicle;
    let mut out: Vec<Override> = v.set.iter().map(Override::set).collect();
    let mut add = |option: &'static str, value: Option<String>| {
        if let Some(value) = value {
            out.push(Override { option, value });
        }
    };
    add("--load-case", v.load_case.clone());
    add("--road", args.road.clone());
    add("--speed", args.speed.clone());
    add("--duration", args.duration.map(|x| x.to_string()));
    add("--distance", args.distance.map(|x| x.to_string()));
    add("--dt", args.dt.map(|x| x.to_string()));
    add("--integrator", args.integrator.clone());
    add("--window", args.window.clone());
    out
}

/// Absolute paths of a road's files that lie inside the current
/// directory, and how a recording shows them: relative to it, as they were
/// given there (`--road file:path=assets/x.tsv` is read from
/// `/home/…/assets/x.tsv`, and shown as `assets/x.tsv`). Longest first.
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
fn shown_paths(spec: &RoadSpec) -> Vec<(String, String)> {
    let mut shown: Vec<(String, String)> = crate::cli::output::road_files(spec)
        .into_iter()
        .filter(|p| p.is_absolute())
        .filter_map(|p| {
            let (abs, rel) = (p.display().to_string(), crate::preset::shown_path(p));
            (rel != abs).then_some((abs, rel))
        })
        .collect();
    shown.sort_by(|a, b| b.0.len().cmp(&a.0.len()).then_with(|| a.cmp(b)));
    shown.dedup();
    shown
}

/// `text` with the paths of [`shown_paths`] as they are shown: as they
/// are written (the road's label, the printed metrics) and as TOML strings
/// (the parameters).
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
fn with_shown_paths(text: &str, shown: &[(String, String)]) -> String {
    let quoted = |s: &str| toml_edit::Value::from(s).to_string().trim().to_string();
    let mut t = text.to_string();
    for (abs, rel) in shown {
        t = t.replace(&quoted(abs), &quoted(rel)).replace(abs, rel);
    }
    t
}

/// Options for streaming to Rerun, shared by `run` and `tui`.
#[derive(Debug, Clone, clap::Args)]
pub struct StreamArgs {
    /// Stream to a running Rerun viewer (start one with `rerun`). `--connect`
    /// alone uses rerun+http://127.0.0.1:9876/proxy; give another address
    /// with `=`: `--connect=rerun+http://HOST:PORT/proxy` or
    /// `--connect=HOST:PORT` (so `--connect PRESET` never takes the preset
    /// for an address).
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        require_equals = true,
        default_missing_value = "",
        conflicts_with = "serve",
        value_parser = parse_connect
    )]
    pub connect: Option<String>,
    /// Host Rerun's web viewer and stream to it (the URL to open is printed;
    /// in the TUI it is in the status line and the `?` help); keeps serving
    /// until Ctrl-C.
    #[arg(long)]
    pub serve: bool,
    /// Web viewer port for --serve.
    #[arg(long, default_value_t = 9090)]
    pub web_port: u16,
    /// gRPC port for --serve.
    #[arg(long, default_value_t = 9876)]
    pub grpc_port: u16,
}

/// `--connect=ADDR`: a Rerun address (a usage error otherwise), kept as
/// given; empty for the default.
fn parse_connect(s: &str) -> Result<String, String> {
    #[cfg(feature = "rerun")]
    if !s.is_empty() {
        crate::record::rerun::connect_url(Some(s)).map_err(|e| e.to_string())?;
    }
    Ok(s.to_string())
}

impl Default for StreamArgs {
    fn default() -> Self {
        StreamArgs {
            connect: None,
            serve: false,
            web_port: 9090,
            grpc_port: 9876,
        }
    }
}

pub struct Recording {
    #[cfg(feature = "rerun")]
    inner: crate::record::rerun::Recorder,
    #[cfg(feature = "rerun")]
    options: crate::record::rerun::RerunOptions,
    serve: bool,
    /// The changes to the preset of the runs logged: in their names and
    /// their `/run/info`.
    overrides: Vec<Override>,
}

/// Open the requested sink (at most one of file, connect, serve), or None.
/// The file `-` is standard output.
pub fn open(
    rrd: Option<&Path>,
    stream: &StreamArgs,
    preset: &Preset,
) -> anyhow::Result<Option<Recording>> {
    let (connect, serve, web_port, grpc_port) = (
        stream.connect.as_deref(),
        stream.serve,
        stream.web_port,
        stream.grpc_port,
    );
    let n = usize::from(rrd.is_some()) + usize::from(connect.is_some()) + usize::from(serve);
    if n == 0 {
        return Ok(None);
    }
    if n > 1 {
        anyhow::bail!("choose one of --rrd, --connect and --serve");
    }
    #[cfg(feature = "rerun")]
    {
        use crate::record::rerun::{Recorder, RerunOptions, RerunTarget};
        let target = if let Some(p) = rrd {
            if p == Path::new("-") {
                RerunTarget::Stdout
            } else {
                RerunTarget::File(p.to_path_buf())
            }
        } else if let Some(a) = connect {
            RerunTarget::Connect(if a.is_empty() {
                None
            } else {
                Some(a.to_string())
            })
        } else {
            RerunTarget::Serve {
                web_port,
                grpc_port,
            }
        };
        let name = format!(
            "{} on {} at {:.1} km/h",
            preset.name,
            preset.road_label(),
            preset.settings.speed_mps * 3.6
        );
        let inner = Recorder::open(&target, &name).map_err(|e| {
            // A device or a pipe given for the output: say how to get one.
            let special = rrd.is_some_and(|p| {
                p.starts_with("/dev")
                    || std::fs::metadata(p).is_ok_and(|m| !m.is_file() && !m.is_dir())
            });
            if special {
                anyhow::anyhow!("{e:#} (`--rrd -` writes the recording to standard output)")
            } else {
                e
            }
        })?;
        if let Some(url) = inner.url() {
            output::eprint_line(format_args!("Rerun web viewer: {url}"));
        }
        Ok(Some(Recording {
            inner,
            options: RerunOptions::default(),
            serve,
            overrides: Vec::new(),
        }))
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (web_port, grpc_port, preset);
        anyhow::bail!("this roadrig was built without Rerun support (cargo feature `rerun`)")
    }
}

/// Open an `.rrd` file for several runs (studies: one recording per design
/// point); `-` is standard output.
pub fn open_file(path: &Path) -> anyhow::Result<Recording> {
    #[cfg(feature = "rerun")]
    {
        use crate::record::rerun::{Recorder, RerunOptions, RerunTarget};
        let target = if output::is_stdout(path) {
            RerunTarget::Stdout
        } else {
            RerunTarget::File(path.to_path_buf())
        };
        let inner = Recorder::open(&target, "roadrig study")?;
        Ok(Recording {
            inner,
            options: RerunOptions::default(),
            serve: false,
            overrides: Vec::new(),
        })
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = path;
        anyhow::bail!("this roadrig was built without Rerun support (cargo feature `rerun`)")
    }
}

impl Recording {
    /// Log a run as its own recording, named by the preset and `label`
    /// (e.g. a study's factor values); its `/run/info` lists `set` (a study
    /// point's changes to its preset, `KEY=VALUE`) as `--set`s after the
    /// recording's own overrides.
    pub fn log_result_as(
        &self,
        preset: &Preset,
        res: &RunResult,
        label: &str,
        set: &[String],
    ) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        {
            let overrides: Vec<Override> = self
                .overrides
                .iter()
                .cloned()
                .chain(set.iter().map(Override::set))
                .collect();
            let mut info = Self::info(
                preset,
                &res.sim,
                &res.road,
                res.to_json(preset),
                format!("```\n{}\n```", res.to_text(preset)),
                &overrides,
            );
            info.label = label.to_string();
            self.inner
                .log_run(&res.sim.model, &res.road, &res.output, &info, &self.options)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (preset, res, label, set);
        Ok(())
    }

    /// Scene frames per simulated second, decimation of the time series and
    /// whether they are stored as 32-bit floats.
    pub fn set_options(&mut self, scene_fps: f64, decimate: usize, f32: bool) {
        #[cfg(feature = "rerun")]
        {
            self.options = crate::record::rerun::RerunOptions {
                scene_fps,
                decimate: decimate.max(1),
                f32,
            };
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (scene_fps, decimate, f32);
    }

    /// The changes to the preset that the runs logged from now on were
    /// given: `run`'s options, the TUI's edits.
    pub fn set_overrides(&mut self, overrides: Vec<Override>) {
        self.overrides = overrides;
    }

    #[cfg(feature = "rerun")]
    fn info(
        preset: &Preset,
        sim: &Simulation,
        road: &Road,
        metrics: serde_json::Value,
        text: String,
        overrides: &[Override],
    ) -> crate::record::rerun::RecordingInfo {
        // Files of the current directory by the paths given there, not by
        // the user's absolute ones (a recording is shared).
        let shown = shown_paths(&preset.road);
        crate::record::rerun::RecordingInfo {
            preset: preset.name.clone(),
            label: override_label(overrides),
            overrides: overrides.iter().map(Override::shown).collect(),
            road: with_shown_paths(&road.label, &shown),
            speed_mps: sim.settings.speed_mps,
            dt_s: sim.settings.dt_s,
            integrator: sim.settings.integrator.name().to_string(),
            metrics_text: with_shown_paths(&text, &shown),
            metrics,
            parameters_toml: parameters_with_shown_paths(&preset.effective_toml, &shown),
        }
    }

    pub fn log_result(&mut self, preset: &Preset, res: &RunResult) -> anyhow::Result<()> {
        self.log_result_with(preset, res, res.to_json(preset), res.to_text(preset))
    }

    /// [`Self::log_result`] with the run's JSON and text as the command
    /// made them (`run --energy-bands` adds its sweep to both).
    pub fn log_result_with(
        &mut self,
        preset: &Preset,
        res: &RunResult,
        json: serde_json::Value,
        text: String,
    ) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        {
            let info = Recording::info(
                preset,
                &res.sim,
                &res.road,
                json,
                format!("```\n{text}\n```"),
                &self.overrides,
            );
            self.inner
                .log_run(&res.sim.model, &res.road, &res.output, &info, &self.options)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (preset, res, json, text);
        Ok(())
    }

    pub fn log_partial(
        &mut self,
        preset: &Preset,
        sim: &Simulation,
        road: &Road,
        out: &RunOutput,
        error: &str,
        interrupted: bool,
    ) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        {
            let (how, why) = if interrupted {
                ("interrupted", "was interrupted")
            } else {
                ("failed", "failed part-way")
            };
            let mut info = Self::info(
                preset,
                sim,
                road,
                serde_json::json!({"failed": !interrupted, "interrupted": interrupted, "error": error}),
                format!("The run {why}; this is what was simulated.\n\n```\n{error}\n```"),
                &self.overrides,
            );
            // The viewer's list of recordings tells it from a whole run.
            info.preset = format!("{} ({how})", info.preset);
            self.inner
                .log_run(&sim.model, road, out, &info, &self.options)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (preset, sim, road, out, error, interrupted);
        Ok(())
    }

    /// Close the sink: the file is complete when this returns. With --serve,
    /// keep serving until the process is stopped.
    pub fn finish(self) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        {
            if self.serve {
                output::eprint_line("serving the recording; press Ctrl-C to stop");
                self.inner.serve_forever();
            }
            self.inner.finish()?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = self.serve;
        Ok(())
    }

    /// Whether this recording is served (`--serve`): [`Recording::finish`]
    /// then serves until the process is stopped.
    pub fn serves(&self) -> bool {
        self.serve
    }

    /// Closes the recording, complete; a file's stays as its partial file,
    /// for the caller to rename with the command's other outputs
    /// ([`crate::cli::output::Batch::add`]). Not for a served recording
    /// ([`Recording::finish`] serves it).
    pub fn close(self) -> anyhow::Result<Option<crate::record::file::Staged>> {
        #[cfg(feature = "rerun")]
        return self.inner.close();
        #[cfg(not(feature = "rerun"))]
        Ok(None)
    }

    /// Closes a file's recording without putting it in place: its
    /// `FILE.partial` goes, and a `FILE` from before stays as it was.
    pub fn discard(self) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        self.inner.discard()?;
        Ok(())
    }
}

/// What a recording of a finished run says about it (`run`, and the TUI's
/// recordings and streams): its name, `/run/info`, metrics and parameters.
#[cfg(feature = "rerun")]
pub fn recording_info(
    preset: &Preset,
    res: &RunResult,
    overrides: &[Override],
) -> crate::record::rerun::RecordingInfo {
    Recording::info(
        preset,
        &res.sim,
        &res.road,
        res.to_json(preset),
        format!("```\n{}\n```", res.to_text(preset)),
        overrides,
    )
}

/// The parameters' TOML with [`shown_paths`], saying which paths are
/// relative to the current directory (the others are the preset's, relative
/// to its folder).
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
fn parameters_with_shown_paths(toml: &str, shown: &[(String, String)]) -> String {
    let text = with_shown_paths(toml, shown);
    let changed: Vec<&str> = shown
        .iter()
        .filter(|(abs, _)| toml.contains(abs.as_str()))
        .map(|(_, rel)| rel.as_str())
        .collect();
    if changed.is_empty() {
        text
    } else {
        format!(
            "# relative to the folder roadrig ran in: {}\n{text}",
            changed.join(", ")
        )
    }
}

/// 3D scene frames per simulated second unless `--scene-fps` says otherwise.
const DEFAULT_SCENE_FPS: f64 = 60.0;

/// How a recording is written: shared by `run` and `study`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct RecordingArgs {
    /// 3D scene frames per simulated second in recordings.
    #[arg(long, default_value_t = DEFAULT_SCENE_FPS, value_parser = parse_scene_fps)]
    pub scene_fps: f64,
    /// Record every n-th solver sample of the time series.
    #[arg(long, default_value_t = 1, value_parser = parse_decimate)]
    pub decimate: usize,
    /// Record the time series as 64-bit floats, the solver's own values
    /// (by default they are stored as 32-bit floats: 7 significant digits,
    /// a 40 % smaller file; the CSV and JSON always keep 64 bits).
    #[arg(long)]
    pub rrd_f64: bool,
}

/// `--scene-fps`: a positive number (a usage error otherwise).
fn parse_scene_fps(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        Ok(_) => Err("must be a positive number of frames per simulated second".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// `--decimate`: at least 1 (a usage error otherwise).
fn parse_decimate(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1 (every n-th sample is recorded)".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

impl RecordingArgs {
    /// The options' values, each on its own; and none given without a
    /// recording (`records`), where they would do nothing (`how` says how
    /// to ask for one). Checked before a recording is opened: opening
    /// truncates the file, and a refused command must leave an existing
    /// one whole.
    pub fn check(&self, records: bool, how: &str) -> anyhow::Result<()> {
        if !(self.scene_fps > 0.0 && self.scene_fps.is_finite()) {
            anyhow::bail!(
                "--scene-fps {}: must be a positive number of frames per simulated second",
                self.scene_fps
            );
        }
        if self.decimate == 0 {
            anyhow::bail!("--decimate 0: must be at least 1 (every n-th sample is recorded)");
        }
        let given = [
            ("--scene-fps", self.scene_fps != DEFAULT_SCENE_FPS),
            ("--decimate", self.decimate != 1),
            ("--rrd-f64", self.rrd_f64),
        ];
        let idle: Vec<&str> = given
            .iter()
            .filter_map(|&(flag, given)| given.then_some(flag))
            .collect();
        if !records && !idle.is_empty() {
            let verb = if idle.len() == 1 { "changes" } else { "change" };
            // (Options without effect: a usage error.)
            return Err(super::usage(format!(
                "{} only {verb} a recording: add {how}",
                idle.join(", ")
            )));
        }
        Ok(())
    }

    /// Set the recorder to write as these options say.
    pub fn apply(&self, rec: &mut Recording) {
        rec.set_options(self.scene_fps, self.decimate, !self.rrd_f64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn overrides_name_a_run_compactly() {
        let given = [
            Override::set("vehicle.dampers.front.extension_nspm=30000"),
            Override::set("run.output_every = 10"),
            Override::set("road.seed=7"),
            Override {
                option: "--road",
                value: "iso:class=C".into(),
            },
            Override {
                option: "--speed",
                value: "40km/h".into(),
            },
            Override {
                option: "--duration",
                value: "2".into(),
            },
            Override {
                option: "--load-case",
                value: "laden".into(),
            },
        ];
        // The road and the speed are in the name already.
        assert_eq!(
            override_label(&given),
            "dampers.front.extension_nspm = 30000, output_every = 10, road.seed = 7, duration_s = 2, load_case = laden"
        );
        assert_eq!(given[3].shown(), "--road iso:class=C");
        assert_eq!(override_label(&[]), "");
    }

    #[test]
    fn paths_inside_the_current_directory_are_shown_relative() {
        let cwd = std::env::current_dir().unwrap();
        let abs = cwd.join("assets/roads/x.tsv").display().to_string();
        let outside = "/elsewhere/y.tsv".to_string();
        let shown = vec![(abs.clone(), "assets/roads/x.tsv".to_string())];
        let toml = format!("[road]\nkind = \"file\"\npath = \"{abs}\"\n# {outside}\n");
        let text = parameters_with_shown_paths(&toml, &shown);
        assert!(!text.contains(&cwd.display().to_string()), "{text}");
        assert!(text.contains("path = \"assets/roads/x.tsv\""), "{text}");
        assert!(text.starts_with("# relative to the folder roadrig ran in: assets/roads/x.tsv\n"));
        assert!(text.contains(&outside), "other paths as they are");
        assert_eq!(
            with_shown_paths(&format!("profile {abs}"), &shown),
            "profile assets/roads/x.tsv"
        );
    }

    #[test]
    fn road_files_of_the_current_directory_are_found_in_the_spec() {
        let cwd = std::env::current_dir().unwrap();
        let file = |p: PathBuf| {
            RoadSpec::File(crate::road::spec::FileSpec {
                path: p,
                height_unit: None,
                spacing_m: None,
            })
        };
        let spec = RoadSpec::Repeat {
            spec: Box::new(RoadSpec::Concat {
                segments: vec![
                    crate::road::spec::Segment {
                        spec: file(cwd.join("a.tsv")),
                        length_m: None,
                    },
                    crate::road::spec::Segment {
                        spec: file(cwd.join("../b.tsv")),
                        length_m: None,
                    },
                    crate::road::spec::Segment {
                        spec: file(PathBuf::from("/elsewhere/c.tsv")),
                        length_m: None,
                    },
                ],
                spacing_m: None,
            }),
            count: 2,
        };
        let shown: Vec<String> = shown_paths(&spec).into_iter().map(|(_, r)| r).collect();
        assert_eq!(shown, ["../b.tsv", "a.tsv"]);
    }
}
