//! One run from a preset: build the road, simulate, summarise. Shared by the
//! CLI, the TUI and studies so that they all compute the same numbers.

use anyhow::Context;
use serde_json::{Value, json};

use crate::analysis::metrics::{self, Metrics, name_column};
use crate::analysis::summary::{RunSummary, summarize};
use crate::preset::Preset;
use crate::road::Road;
use crate::solve::{Outputs, RunOutput, Simulation};

/// A finished run and everything derived from it.
pub struct RunResult {
    pub sim: Simulation,
    pub road: Road,
    pub output: RunOutput,
    pub summary: RunSummary,
    pub metrics: Metrics,
    /// The summary and metrics over each of `run.windows_s`, in order.
    pub windows: Vec<WindowResult>,
    /// What makes these results doubtful (besides the preset's own warnings).
    pub warnings: Vec<String>,
}

/// The run's numbers over one of its extra metric windows.
pub struct WindowResult {
    pub summary: RunSummary,
    pub metrics: Metrics,
}

/// Hands each sample to the reducers of every window of the run.
struct Reducers(Vec<metrics::MetricsReducer>);

impl crate::solve::SampleSink for Reducers {
    fn push(&mut self, sample: &crate::solve::Sample) {
        for r in &mut self.0 {
            r.push(sample);
        }
    }
}

/// A run that failed part-way: the error and what was simulated before it.
pub struct PartialRun {
    pub error: anyhow::Error,
    pub road: Option<Road>,
    pub sim: Option<Simulation>,
    pub output: Option<RunOutput>,
}

/// Distance the road must cover, m: the run plus the wheelbase and a margin.
pub fn road_length_m(preset: &Preset) -> f64 {
    let lag = preset
        .model
        .tyres
        .iter()
        .map(|t| t.lag_m)
        .fold(0.0, f64::max);
    preset.settings.speed_mps * preset.settings.duration_s + lag + 20.0
}

pub fn build_road(preset: &Preset) -> anyhow::Result<Road> {
    preset
        .road
        .build(preset.settings.speed_mps, road_length_m(preset))
        .with_context(|| format!("building the road of {}", preset.path.display()))
}

/// Simulate a preset. On failure the partial output (if any) is returned
/// with the error so that callers can still write what was simulated.
pub fn execute(preset: &Preset) -> Result<RunResult, Box<PartialRun>> {
    let road = build_road(preset).map_err(|e| {
        Box::new(PartialRun {
            error: e,
            road: None,
            sim: None,
            output: None,
        })
    })?;
    execute_on(preset, road)
}

/// Simulate a preset on a given road (instead of the preset's own).
pub fn execute_on(preset: &Preset, road: Road) -> Result<RunResult, Box<PartialRun>> {
    let sim = match Simulation::new(&preset.model, &road, &preset.settings) {
        Ok(s) => s,
        Err(e) => {
            return Err(Box::new(PartialRun {
                error: anyhow::Error::new(e),
                road: Some(road),
                sim: None,
                output: None,
            }));
        }
    };
    // The run's window, then its extra ones: one simulation for all.
    let windows: Vec<Option<(f64, f64)>> = std::iter::once(preset.window_s)
        .chain(preset.windows_s.iter().copied().map(Some))
        .collect();
    let seat = preset.seat.as_ref();
    // The metrics are reduced as the solver goes, from every step (the
    // stored series may keep only every `output_every`-th).
    let mut reducers: Vec<metrics::MetricsReducer> = windows
        .iter()
        .map(|&w| metrics::MetricsReducer::new(&sim, w, seat))
        .collect();
    let run = match reducers.len() {
        // One window (the common case) without the fan-out's loop.
        1 => sim.run_reduced(&mut reducers[0]),
        _ => {
            let mut all = Reducers(std::mem::take(&mut reducers));
            let run = sim.run_reduced(&mut all);
            reducers = all.0;
            run
        }
    };
    match run {
        Ok(output) => {
            let mut results: Vec<(RunSummary, Metrics)> = windows
                .iter()
                .zip(reducers)
                .map(|(&w, reducer)| {
                    let metrics = reducer.finish();
                    // The whole run as `duration_s` reports it.
                    let window = w.unwrap_or((0.0, sim.settings.simulated_s()));
                    (summarize(&sim.model, &output, window, &metrics), metrics)
                })
                .collect();
            let (summary, metrics) = results.remove(0);
            let warnings = doubts(preset, &sim, &road, &summary);
            Ok(RunResult {
                sim,
                road,
                output,
                summary,
                metrics,
                windows: results
                    .into_iter()
                    .map(|(summary, metrics)| WindowResult { summary, metrics })
                    .collect(),
                warnings,
            })
        }
        Err(mut e) => {
            let output = e.take_partial();
            Err(Box::new(PartialRun {
                error: anyhow::Error::new(e),
                road: Some(road),
                sim: Some(sim),
                output,
            }))
        }
    }
}

/// A residual of the energy balance above this share of the work or the
/// dissipated energy means the step is too coarse for the input (accurate
/// runs stay below 1e-4).
pub const DOUBTFUL_RESIDUAL: f64 = 1e-3;

/// What makes a finished run's results doubtful: a step above the
/// integrator's stability limit (the run may stay bounded where wheels
/// leave the road, but its numbers are not the vehicle's), an energy
/// balance that does not close, a road that ends before the run does.
fn doubts(preset: &Preset, sim: &Simulation, road: &Road, summary: &RunSummary) -> Vec<String> {
    let set = &preset.settings;
    let mut w = Vec::new();
    let dt_max = sim.max_stable_dt();
    if dt_max == 0.0 {
        w.push(format!(
            "warning: {} is unstable at any step for the undamped mode ({}): these results are not the vehicle's; use rk4 or bs3",
            set.integrator.name(),
            sim.limiting_mode()
        ));
    } else if set.dt_s > dt_max {
        w.push(format!(
            "warning: run.dt_s = {} s is above {}'s stability limit {dt_max:.3e} s for the mode that limits the step ({}): these results are not the vehicle's; use dt below {dt_max:.3e} s",
            set.dt_s,
            set.integrator.name(),
            sim.limiting_mode()
        ));
    }
    let e = &summary.energy;
    let ledger = [
        e.kinetic_j,
        e.potential_j,
        e.dissipated_j,
        e.work_j,
        e.residual_j,
    ];
    let forces = summary
        .tyres
        .iter()
        .flat_map(|t| [t.static_n, t.mean_n, t.rms_dynamic_n, t.min_n, t.max_n]);
    if ledger.into_iter().chain(forces).any(|v| !v.is_finite()) {
        w.push(
            "warning: some of the run's numbers are not finite (NaN or infinite): a value of the model is out of any physical range (a mass, stiffness or road height of 1e300?); these results mean nothing"
                .into(),
        );
    }
    if e.residual_relative > DOUBTFUL_RESIDUAL {
        w.push(format!(
            "warning: the energy balance is off by {:.2} % of the work or dissipation (accurate runs stay below 0.01 %): the step dt = {} s is too coarse for this road at this speed; try a smaller one",
            100.0 * e.residual_relative,
            set.dt_s
        ));
    }
    w.extend(air_springs_off_their_tables(sim));
    w.extend(lightly_damped_modes(sim, preset.linearisation_speed_mps));
    let driven_m = set.speed_mps * set.duration_s;
    for (side, track) in [("left", &road.left), ("right", &road.right)] {
        if let Some(end) = track.end_m().filter(|&end| end < driven_m - 1e-9) {
            w.push(format!(
                "warning: the road's {side} track ends {end:.1} m from the run's start, but the run drives its leading wheels to {driven_m:.1} m: past the end the road is flat (shorten the run with --distance, or lengthen the road with `repeat` or `concat`)"
            ));
            break;
        }
    }
    w
}

/// Damping ratio below which a mode's resonance is warned about.
const LIGHT_DAMPING: f64 = 0.01;

/// Modes damped below [`LIGHT_DAMPING`] (the pavement mass on an undamped
/// subgrade, as [J] has it): what such a mode moves rings at its
/// resonance, so its figures grow with the run's length and hang on the
/// few road lines near its frequency.
fn lightly_damped_modes(sim: &Simulation, table_speed_mps: f64) -> Vec<String> {
    let lin = crate::model::linear::linearise(&sim.model, &sim.equilibrium, table_speed_mps);
    let Ok(modes) = crate::analysis::modes::damped_modes(&sim.model, &lin) else {
        return Vec::new();
    };
    modes
        .iter()
        .filter(|m| m.damped_frequency_hz > 0.0 && m.damping_ratio < LIGHT_DAMPING)
        .map(|m| {
            format!(
                "warning: mode `{}` ({:.2} Hz) is damped at {:.3} % of critical: the figures of what it moves (`roadrig modes` shows its shape) are its resonance's, and grow with the run's length; give it a damper for a realistic figure",
                m.name,
                m.damped_frequency_hz,
                100.0 * m.damping_ratio.max(0.0) // not −0.000
            )
        })
        .collect()
}

/// Air springs whose static load lies outside their `rate_by_load` table:
/// the rate is held at the table's end value there, not extrapolated.
fn air_springs_off_their_tables(sim: &Simulation) -> Vec<String> {
    let g = sim.model.gravity_mps2;
    let q = &sim.equilibrium.q;
    sim.model
        .springs
        .iter()
        .filter_map(|s| {
            let crate::model::SpringLaw::Air {
                rate_by_load,
                stiffness_npm,
            } = &s.law
            else {
                return None;
            };
            let load_n = -stiffness_npm * (s.upper.value(q) - s.lower.value(q));
            let (first, last) = (rate_by_load.first()?, rate_by_load.last()?);
            let (end, beyond) = if load_n < first.0 * (1.0 - 1e-9) {
                (first, "below")
            } else if load_n > last.0 * (1.0 + 1e-9) {
                (last, "above")
            } else {
                return None;
            };
            Some(format!(
                "warning: air spring `{}` carries {:.0} kg ({:.0} N) at rest, {beyond} its `rate_by_load` table ({:.0}–{:.0} kg): its rate is held at the end value, {:.0} N/m, not extrapolated",
                s.name,
                load_n / g,
                load_n,
                first.0 / g,
                last.0 / g,
                end.1
            ))
        })
        .collect()
}

impl std::fmt::Debug for PartialRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.error)
    }
}

impl RunResult {
    /// The machine-readable result (`roadrig run --json`). The top-level
    /// names are a contract; more fields may be added.
    pub fn to_json(&self, preset: &Preset) -> Value {
        let s = &self.summary;
        json!({
            "preset": preset.name,
            "preset_file": preset.path.display().to_string(),
            "load_case": preset.load_case,
            "road": self.road.label,
            // {track_width_m, source, note}, or null without a coherent right track.
            "coherent_track_width": preset.track_width,
            "duration_s": preset.settings.simulated_s(),
            // To the nanometre, as the time is to the nanosecond.
            "distance_m": (preset.settings.simulated_s() * preset.settings.speed_mps * 1e9).round() / 1e9,
            "speed_mps": preset.settings.speed_mps,
            "dt_s": preset.settings.dt_s,
            "integrator": preset.settings.integrator.name(),
            // Stored samples (every `output_every`-th step, and the first).
            "samples": self.output.len(),
            "window_s": s.window_s,
            // Where each tyre is on the road: the leading axle is at x =
            // distance_m (from 0 at the start), a tyre this far behind it.
            "tyre_positions": self.sim.model.tyres.iter().map(|t| json!({
                "name": t.name,
                "axle": t.axle,
                "side": match t.side { crate::road::Side::Left => "left", crate::road::Side::Right => "right" },
                "behind_leading_axle_m": t.lag_m,
            })).collect::<Vec<_>>(),
            "static_equilibrium": {
                "tyre_loads_n": self.sim.equilibrium.tyre_loads_n,
                "start_tyre_loads_n": self.sim.equilibrium.start_tyre_loads_n,
                "dofs": self.sim.model.dofs.iter().zip(&self.sim.equilibrium.q).map(|(d, q)| json!({"name": d.name, "value": q, "unit": d.kind.unit()})).collect::<Vec<_>>(),
            },
            "tyres": s.tyres,
            "dampers": s.dampers,
            "bodies": s.bodies,
            "energy": s.energy,
            "metrics": self.metrics,
            "windows": self.windows.iter().map(|w| json!({
                "window_s": w.summary.window_s,
                "tyres": w.summary.tyres,
                "dampers": w.summary.dampers,
                "bodies": w.summary.bodies,
                "metrics": w.metrics,
            })).collect::<Vec<_>>(),
            "warnings": self.all_warnings(preset),
        })
    }

    /// The human summary `roadrig run` prints.
    pub fn to_text(&self, preset: &Preset) -> String {
        use std::fmt::Write;
        let s = &self.summary;
        let set = &preset.settings;
        let mut o = String::new();
        let _ = writeln!(
            o,
            "roadrig run: {} ({})",
            preset.name,
            preset.path.display()
        );
        if let Some(lc) = &preset.load_case {
            let _ = writeln!(o, "  load case     {lc}");
        }
        let _ = writeln!(o, "  road          {}", self.road.label);
        if let Some(w) = &preset.track_width {
            let _ = writeln!(o, "  track width   {}", w.describe());
        }
        let _ = writeln!(
            o,
            "  drive         {:.2} m/s ({:.1} km/h) for {} s = {} m; {} at dt = {} s ({} steps{})",
            set.speed_mps,
            set.speed_mps * 3.6,
            // As many decimals as the time has (1 ms steps: 0.999 s).
            crate::cli::rounded(set.simulated_s(), 6),
            crate::cli::rounded(set.speed_mps * set.simulated_s(), 3),
            set.integrator.name(),
            set.dt_s,
            set.steps(),
            // The metrics see every step; the series keep every n-th.
            if set.every() > 1 {
                format!(", one in {} stored", set.every())
            } else {
                String::new()
            }
        );
        let _ = writeln!(
            o,
            "  window        {:.2} – {:.2} s",
            s.window_s[0], s.window_s[1]
        );
        let (unit, per) = metrics::force_unit(s.tyres.iter().map(|t| t.static_n));
        let (w, header) = name_column(
            &"tyres              static kN   RMS dyn kN     DLC    min kN    max kN    p2p kN   airborne"
                .replace("kN", unit),
            16,
            s.tyres.iter().map(|t| t.name.as_str()),
        );
        let _ = writeln!(o, "\n{header}");
        for t in &s.tyres {
            let _ = writeln!(
                o,
                "  {:<w$} {:>9.2} {:>12.3} {:>7.4} {:>9.2} {:>9.2} {:>9.2} {:>9.2} %",
                t.name,
                t.static_n / per,
                t.rms_dynamic_n / per,
                t.dlc,
                t.min_n / per,
                t.max_n / per,
                t.p2p_n / per,
                100.0 * t.contact_loss_fraction
            );
        }
        let (w, header) = name_column(
            "bodies             RMS accel m/s²   max |accel| m/s²",
            16,
            s.bodies.iter().map(|b| b.name.as_str()),
        );
        let _ = writeln!(o, "\n{header}");
        for b in &s.bodies {
            let _ = writeln!(
                o,
                "  {:<w$} {:>15.4} {:>18.4}",
                b.name, b.rms_accel_mps2, b.max_abs_accel_mps2
            );
        }
        let (w, header) = name_column(
            "dampers            energy J   mean power W   RMS power W",
            16,
            s.dampers.iter().map(|d| d.name.as_str()),
        );
        let _ = writeln!(o, "\n{header}");
        for d in &s.dampers {
            let _ = writeln!(
                o,
                "  {:<w$} {:>9.1} {:>14.2} {:>13.2}",
                d.name, d.energy_j, d.mean_power_w, d.rms_power_w
            );
        }
        let e = &s.energy;
        let _ = writeln!(
            o,
            "\nenergy (whole run) kinetic {:.2} J, potential {:.2} J, dissipated {:.2} J, road work {:.2} J, residual {} J at the end (over the run at most {:.1e} % of the largest work or dissipation)",
            // Rounded first: a small negative energy shows as 0.00, not -0.00.
            crate::cli::rounded(e.kinetic_j, 2),
            crate::cli::rounded(e.potential_j, 2),
            crate::cli::rounded(e.dissipated_j, 2),
            crate::cli::rounded(e.work_j, 2),
            crate::analysis::metrics::readable(e.residual_j),
            100.0 * e.residual_relative
        );
        o.push_str(&self.metrics.to_text());
        for win in &self.windows {
            let ws = &win.summary;
            let (w, header) = name_column(
                &"tyres              RMS dyn kN     DLC    max kN   airborne".replace("kN", unit),
                16,
                ws.tyres.iter().map(|t| t.name.as_str()),
            );
            let _ = writeln!(
                o,
                "\nwindow {:.2} – {:.2} s (run.windows_s)\n{header}",
                ws.window_s[0], ws.window_s[1]
            );
            for t in &ws.tyres {
                let _ = writeln!(
                    o,
                    "  {:<w$} {:>10.3} {:>7.4} {:>9.2} {:>8.2} %",
                    t.name,
                    t.rms_dynamic_n / per,
                    t.dlc,
                    t.max_n / per,
                    100.0 * t.contact_loss_fraction
                );
            }
            o.push_str(&win.metrics.damage.axles_text());
            for b in &ws.bodies {
                let _ = writeln!(o, "  {}: RMS accel {:.4} m/s²", b.name, b.rms_accel_mps2);
            }
            for d in &ws.dampers {
                let _ = writeln!(
                    o,
                    "  damper {}: {:.1} J, mean power {:.2} W",
                    d.name, d.energy_j, d.mean_power_w
                );
            }
            for c in &win.metrics.comfort {
                let _ = writeln!(
                    o,
                    "  {}: a_w {:.4} m/s², {}",
                    c.name, c.weighted_rms_mps2, c.label
                );
            }
        }
        for w in self.all_warnings(preset) {
            let _ = writeln!(o, "{w}");
        }
        o
    }

    /// The preset's warnings, then the run's.
    pub fn all_warnings(&self, preset: &Preset) -> Vec<String> {
        preset
            .warnings
            .iter()
            .map(|w| w.to_string())
            .chain(self.warnings.iter().cloned())
            .collect()
    }
}

/// Run one design point of a study: `preset` with `overrides` (dotted keys)
/// and an optional road seed; returns the `run --json` object.
pub fn evaluate(
    preset: &std::path::Path,
    overrides: &[(String, toml_edit::Value)],
    seed: Option<u64>,
) -> anyhow::Result<Value> {
    evaluate_storing(preset, overrides, seed, Outputs::Summary, &|_, _, _| Ok(()))
}

/// What a study does with each finished run besides reading its JSON
/// (e.g. record it): called with the preset, the result and the overrides.
pub type OnRun<'a> = dyn Fn(&Preset, &RunResult, &[String]) -> anyhow::Result<()> + Sync + 'a;

/// [`evaluate`], handing each finished run (with every series stored) to
/// `on_run`.
pub fn evaluate_with(
    preset: &std::path::Path,
    overrides: &[(String, toml_edit::Value)],
    seed: Option<u64>,
    on_run: &OnRun,
) -> anyhow::Result<Value> {
    evaluate_storing(preset, overrides, seed, Outputs::Full, on_run)
}

/// A study point's changes to its preset as `--set` strings: the
/// overrides, then the road's seed.
pub fn point_settings(overrides: &[(String, toml_edit::Value)], seed: Option<u64>) -> Vec<String> {
    let mut set: Vec<String> = overrides
        .iter()
        .map(|(k, v)| format!("{k}={}", v.to_string().trim()))
        .collect();
    if let Some(s) = seed {
        set.push(format!("road.seed={s}"));
    }
    set
}

fn evaluate_storing(
    preset: &std::path::Path,
    overrides: &[(String, toml_edit::Value)],
    seed: Option<u64>,
    outputs: Outputs,
    on_run: &OnRun,
) -> anyhow::Result<Value> {
    let set = point_settings(overrides, seed);
    let mut p = crate::preset::load(
        preset,
        &crate::preset::Overrides {
            set: set.clone(),
            ..Default::default()
        },
    )?;
    p.settings.outputs = outputs;
    let road = study_road(&p)?;
    match execute_on(&p, road) {
        Ok(r) => {
            on_run(&p, &r, &set)?;
            Ok(r.to_json(&p))
        }
        Err(f) => Err(f.error),
    }
}

/// The road of a study point. Design points that vary only the vehicle
/// drive the same road, so each thread keeps the last road it built with
/// what it was built from (spec, speed, length) and reuses it when they
/// are equal: the road is then the same, value for value.
fn study_road(preset: &Preset) -> anyhow::Result<Road> {
    use std::cell::RefCell;
    type Built = (crate::road::spec::RoadSpec, f64, f64, Road);
    thread_local! {
        static LAST: RefCell<Option<Built>> = const { RefCell::new(None) };
    }
    let speed = preset.settings.speed_mps;
    let length = road_length_m(preset);
    let hit = LAST.with_borrow(|last| match last {
        Some((spec, v, l, road)) if *spec == preset.road && *v == speed && *l == length => {
            Some(road.clone())
        }
        _ => None,
    });
    if let Some(road) = hit {
        return Ok(road);
    }
    let road = build_road(preset)?;
    LAST.set(Some((preset.road.clone(), speed, length, road.clone())));
    Ok(road)
}

/// Cut-offs for [`energy_band_sweep`]: positive, finite, ascending (Hz).
pub fn check_cutoffs(cutoffs_hz: &[f64]) -> anyhow::Result<()> {
    if cutoffs_hz.is_empty()
        || cutoffs_hz.windows(2).any(|w| w[1] <= w[0])
        || cutoffs_hz.iter().any(|f| !(*f > 0.0 && f.is_finite()))
    {
        anyhow::bail!(
            "energy band cut-offs must be positive and ascending (Hz), e.g. 0.5,1,2,4,8,16"
        );
    }
    Ok(())
}

/// The low-pass sweep of [B] 4.2.1: the share of the dissipated energy that
/// comes from each band of the road's spectrum, by re-running `preset` on its
/// road low-pass filtered at each of `cutoffs_hz` (temporal frequency at the
/// run's speed; ascending). Runs in parallel; the result does not depend on
/// the number of threads.
pub fn energy_band_sweep(
    preset: &Preset,
    base: &RunResult,
    cutoffs_hz: &[f64],
) -> anyhow::Result<Vec<crate::analysis::energy_bands::EnergyBand>> {
    use crate::analysis::energy_bands::{bands, low_pass_road};
    use rayon::prelude::*;
    check_cutoffs(cutoffs_hz)?;
    let set = &preset.settings;
    let dx = (set.speed_mps * set.dt_s).min(0.02);
    let length = road_length_m(preset);
    let mut lean = preset.clone();
    lean.settings.outputs = Outputs::Summary;
    let energies: Vec<f64> = cutoffs_hz
        .par_iter()
        .map(|&f| {
            let road = low_pass_road(&base.road, f, set.speed_mps, length, dx);
            execute_on(&lean, road)
                .map(|r| r.metrics.energy.dissipated_j)
                .map_err(|e| anyhow::anyhow!("road low-passed at {f} Hz: {:#}", e.error))
        })
        .collect::<anyhow::Result<_>>()?;
    Ok(bands(
        cutoffs_hz,
        &energies,
        base.metrics.energy.dissipated_j,
    ))
}
