//! The Rerun side of `run` (and the TUI): open the sink before simulating,
//! log the run, close the file. Without the `rerun` feature every request
//! for a recording is a clear error.

use std::path::Path;

use crate::preset::Preset;
use crate::road::Road;
use crate::run::RunResult;
use crate::solve::{RunOutput, Simulation};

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
        conflicts_with = "serve"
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
}

/// Open the requested sink (at most one of file, connect, serve), or None.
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
            RerunTarget::File(p.to_path_buf())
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
        let inner = Recorder::open(&target, &name)?;
        if let Some(url) = inner.url() {
            eprintln!("Rerun web viewer: {url}");
        }
        Ok(Some(Recording {
            inner,
            options: RerunOptions::default(),
            serve,
        }))
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (web_port, grpc_port, preset);
        anyhow::bail!("this roadrig was built without Rerun support (cargo feature `rerun`)")
    }
}

/// Open an `.rrd` file for several runs (studies: one recording per design point).
pub fn open_file(path: &Path) -> anyhow::Result<Recording> {
    #[cfg(feature = "rerun")]
    {
        use crate::record::rerun::{Recorder, RerunOptions, RerunTarget};
        let inner = Recorder::open(&RerunTarget::File(path.to_path_buf()), "roadrig study")?;
        Ok(Recording {
            inner,
            options: RerunOptions::default(),
            serve: false,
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
    /// (e.g. a study's factor values).
    pub fn log_result_as(
        &self,
        preset: &Preset,
        res: &RunResult,
        label: &str,
    ) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        {
            let mut info = Self::info(
                preset,
                &res.sim,
                &res.road,
                res.to_json(preset),
                format!("```\n{}\n```", res.to_text(preset)),
            );
            info.preset = format!("{} [{label}]", preset.name);
            self.inner
                .log_run(&res.sim.model, &res.road, &res.output, &info, &self.options)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (preset, res, label);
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

    #[cfg(feature = "rerun")]
    fn info(
        preset: &Preset,
        sim: &Simulation,
        road: &Road,
        metrics: serde_json::Value,
        text: String,
    ) -> crate::record::rerun::RecordingInfo {
        crate::record::rerun::RecordingInfo {
            preset: preset.name.clone(),
            road: road.label.clone(),
            speed_mps: sim.settings.speed_mps,
            dt_s: sim.settings.dt_s,
            integrator: sim.settings.integrator.name().to_string(),
            metrics_text: text,
            metrics,
            parameters_toml: preset.effective_toml.clone(),
        }
    }

    pub fn log_result(&mut self, preset: &Preset, res: &RunResult) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        {
            let info = Self::info(
                preset,
                &res.sim,
                &res.road,
                res.to_json(preset),
                format!("```\n{}\n```", res.to_text(preset)),
            );
            self.inner
                .log_run(&res.sim.model, &res.road, &res.output, &info, &self.options)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (preset, res);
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
                eprintln!("serving the recording; press Ctrl-C to stop");
                self.inner.serve_forever();
            }
            self.inner.finish()?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = self.serve;
        Ok(())
    }

    /// Closes a file's recording without putting it in place: its
    /// `FILE.partial` goes, and a `FILE` from before stays as it was.
    pub fn discard(self) -> anyhow::Result<()> {
        #[cfg(feature = "rerun")]
        self.inner.discard()?;
        Ok(())
    }
}

/// 3D scene frames per simulated second unless `--scene-fps` says otherwise.
const DEFAULT_SCENE_FPS: f64 = 60.0;

/// How a recording is written: shared by `run` and `study`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct RecordingArgs {
    /// 3D scene frames per simulated second in recordings.
    #[arg(long, default_value_t = DEFAULT_SCENE_FPS)]
    pub scene_fps: f64,
    /// Record every n-th solver sample of the time series.
    #[arg(long, default_value_t = 1)]
    pub decimate: usize,
    /// Record the time series as 64-bit floats, the solver's own values
    /// (by default they are stored as 32-bit floats: 7 significant digits,
    /// a 40 % smaller file; the CSV and JSON always keep 64 bits).
    #[arg(long)]
    pub rrd_f64: bool,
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
            anyhow::bail!("{} only {verb} a recording: add {how}", idle.join(", "));
        }
        Ok(())
    }

    /// Set the recorder to write as these options say.
    pub fn apply(&self, rec: &mut Recording) {
        rec.set_options(self.scene_fps, self.decimate, !self.rrd_f64);
    }
}
