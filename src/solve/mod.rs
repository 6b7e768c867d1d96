//! Integrators, the stepping loop with contact events, and run output.
//!
//! [`Simulation`] binds a model to a road at a constant speed: it finds the
//! static equilibrium, then steps with a fixed-step Runge–Kutta method. Each
//! tyre's contact mode is fixed within a step so that the right-hand side is
//! smooth; when a tyre lifts off or touches down inside a step, the step is
//! cut at the switch (located by the Illinois method on the tyre force) and
//! resumed in the new mode, so the integrator keeps its order and no energy
//! appears or vanishes at the switch.

pub mod integrator;
pub mod interrupt;
mod lanes;
pub mod memory;
pub mod output;

pub use integrator::{Integrator, StepLimit};
pub use memory::{check_memory, stored_bytes};
pub use output::{RunOutput, Sample, SampleSink};

use crate::model::Model;
use crate::model::eval::{Evaluator, TyreInput};
use crate::model::linear::linearise;
use crate::model::statics::{self, Equilibrium, StaticsError};
use crate::road::{Road, Track};

/// How to run: speed, duration, step and method.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Constant forward speed, m/s (> 0).
    pub speed_mps: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Fixed step, s.
    pub dt_s: f64,
    pub integrator: Integrator,
    /// Store every n-th step (1 = all).
    pub output_every: usize,
    /// Which series to store.
    pub outputs: Outputs,
}

/// Which series of [`RunOutput`] a run stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Outputs {
    /// Every series (CSV, recordings, the TUI's charts, frequency checks).
    #[default]
    Full,
    /// Only what the TUI's charts and spectra read: time,
    /// distance, the accelerations, tyre forces, contact and damping, damper
    /// power and energy, suspension travel (and the ledger's totals, kept
    /// in every mode). Displacements, velocities, tyre deflections, road
    /// heights, road work, damper forces and velocities, spring forces and
    /// the ledger's series stay empty. The TUI uses it (unless it streams
    /// to Rerun): less memory traffic, the same numbers.
    Metrics,
    /// No series (the samples are only counted). As in every mode, each
    /// step's sample goes to a [`SampleSink`] (the metrics' reductions,
    /// [`Simulation::run_reduced`]) as the solver makes it. Batch runs
    /// (`run` without `--csv` or a recording, studies, sweeps) use it: the
    /// least memory, the same numbers.
    Summary,
}

impl RunSettings {
    /// Steps of the run: the duration over the step, rounded.
    pub fn steps(&self) -> usize {
        (self.duration_s / self.dt_s).round() as usize
    }

    /// The time the run simulates, s: its steps × dt, which is the duration
    /// unless that is not a whole number of steps (to 1e-9 of it); then
    /// rounded to the nanosecond (2222 steps of 9 ms: 19.998 s, not
    /// 19.997999999999998 s).
    pub fn simulated_s(&self) -> f64 {
        let t = self.steps() as f64 * self.dt_s;
        if (t - self.duration_s).abs() <= 1e-9 * self.duration_s {
            self.duration_s
        } else {
            (t * 1e9).round() / 1e9
        }
    }

    /// Every how many steps a sample is recorded (at least 1).
    pub fn every(&self) -> usize {
        self.output_every.max(1)
    }
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            speed_mps: 20.0,
            duration_s: 10.0,
            dt_s: 1e-3,
            integrator: Integrator::Rk4,
            output_every: 1,
            outputs: Outputs::Full,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(transparent)]
    Statics(#[from] StaticsError),
    #[error(
        "the solution became unstable at t = {t_s:.4} s ({reason}); state: {state}.\n  likely cause: {likely}\n  {kept} sample(s) were simulated before that"
    )]
    Unstable {
        t_s: f64,
        reason: String,
        state: String,
        likely: String,
        kept: usize,
        partial: Box<RunOutput>,
    },
    #[error(
        "interrupted ({}) at t = {t_s:.3} s of {duration_s} s; {kept} sample(s) were simulated",
        interrupt::cause()
    )]
    Interrupted {
        t_s: f64,
        duration_s: f64,
        kept: usize,
        partial: Box<RunOutput>,
    },
    #[error(
        "storing the run's {samples} samples takes {need_gb:.1} GB, more than the {budget_gb:.1} GB a run's series may take (70 % of the {free_gb:.1} GB of memory free{held}): {advice}",
        held = held_note(*.held_gb),
        advice = memory_advice(*.every)
    )]
    TooMuchMemory {
        need_gb: f64,
        budget_gb: f64,
        free_gb: f64,
        /// Held by the other runs of this process that go on at once.
        held_gb: f64,
        samples: usize,
        /// The `run.output_every` that would fit (None: the other runs
        /// leave no room).
        every: Option<usize>,
    },
}

fn held_note(held_gb: f64) -> String {
    if held_gb > 0.0 {
        format!(", less {held_gb:.1} GB held by the other runs going on")
    } else {
        String::new()
    }
}

fn memory_advice(every: Option<usize>) -> String {
    match every {
        Some(every) => format!(
            "keep fewer samples (--set run.output_every={every}), shorten the run, or store no series (no --csv, --rrd or stream: the summary and metrics need none)"
        ),
        None => "run fewer at once (study --jobs), keep fewer samples (run.output_every), or store no series (no --rrd)".into(),
    }
}

impl SolveError {
    /// What was simulated before the run stopped, if it stopped part-way
    /// (the error keeps the rest).
    pub fn take_partial(&mut self) -> Option<RunOutput> {
        match self {
            SolveError::Unstable { partial, .. } | SolveError::Interrupted { partial, .. } => {
                Some(std::mem::take(partial.as_mut()))
            }
            SolveError::Statics(_) | SolveError::TooMuchMemory { .. } => None,
        }
    }
}

/// |q − q_static| beyond this (m or rad) is an explosion, not a vehicle.
const EXPLOSION_BOUND: f64 = 1e3;

/// A model bound to a road and settings, at static equilibrium, ready to step.
pub struct Simulation {
    /// The model with stops and air springs resolved at static equilibrium.
    pub model: Model,
    pub equilibrium: Equilibrium,
    pub settings: RunSettings,
    /// What each tyre rolls over (enveloped where the tyre asks for it).
    tyre_tracks: Vec<InputTrack>,
    /// The raw road under each tyre (for output).
    raw_tracks: Vec<Track>,
    /// The integrator's largest stable step on the linearised model, s
    /// (infinite when no mode bounds it), and the mode that sets it, as
    /// [`crate::model::linear::SystemMode::describe`] names it.
    step_limit: (f64, String),
    /// Memory for the run's series, held while the simulation lives.
    memory: memory::MemoryClaim,
}

impl Simulation {
    pub fn new(model: &Model, road: &Road, settings: &RunSettings) -> Result<Self, SolveError> {
        let memory = memory::claim_memory(model, settings)?;
        let mut model = model.clone();
        let raw_tracks: Vec<Track> = model
            .tyres
            .iter()
            .map(|t| road.track(t.side).clone())
            .collect();
        let tyre_tracks: Vec<Track> = model
            .tyres
            .iter()
            .zip(&raw_tracks)
            .map(|(t, tr)| match (&t.envelope, tr) {
                (Some(cam), Track::Sampled { profile, offset_m }) => {
                    let env = crate::road::envelope::envelope(profile, cam);
                    Track::Sampled {
                        profile: std::sync::Arc::new(env.height),
                        offset_m: *offset_m,
                    }
                }
                (Some(cam), other) => {
                    // Analytic shapes are sampled finely enough for the cams first.
                    let dx = (cam.half_length_m / 20.0).min(0.01);
                    let length = settings.speed_mps * settings.duration_s + 2.0 * t.lag_m + 10.0;
                    let p = other.sample(-t.lag_m - 5.0, length, dx);
                    Track::sampled(crate::road::envelope::envelope(&p, cam).height)
                }
                (None, tr) => tr.clone(),
            })
            .collect();
        // Roads are re-read on a grid aligned with the solver steps (heights
        // and slopes of the road at the tyre's position at each step time), so
        // that every step sees one cubic per tyre: the kinks of sampled
        // profiles and the ends of ramps fall between steps, never inside
        // one, and the integrator keeps its order.
        let lags: Vec<f64> = model.tyres.iter().map(|t| t.lag_m).collect();
        let tyre_tracks = aligned_tracks(tyre_tracks, &lags, settings);
        let inputs0: Vec<TyreInput> = model
            .tyres
            .iter()
            .zip(&tyre_tracks)
            .map(|(t, tr)| TyreInput {
                height_m: tr.eval(-t.lag_m).0,
                rate_mps: 0.0,
            })
            .collect();
        // The stops, the air springs and the static tyre loads are the
        // vehicle's on a level road; the run starts at rest on its road.
        let level = vec![TyreInput::default(); model.tyres.len()];
        let level = statics::equilibrium(&mut model, &level)?;
        let equilibrium = statics::at_rest_on(&model, &level, &inputs0)?;
        let lin = linearise(&model, &equilibrium, 0.1);
        let step_limit = settings.integrator.step_limit(&lin).map_or_else(
            || (f64::INFINITY, String::new()),
            |l| (l.dt_s, l.mode.describe(&lin.dof_names)),
        );
        Ok(Simulation {
            model,
            equilibrium,
            settings: settings.clone(),
            tyre_tracks,
            raw_tracks,
            step_limit,
            memory,
        })
    }

    /// Bytes of memory held for the run's stored series.
    pub fn claimed_memory_bytes(&self) -> f64 {
        self.memory.bytes()
    }

    /// The mode that bounds the integrator's step ([`Self::max_stable_dt`]),
    /// as its dominant DOF, frequency and damping ratio name it (empty when
    /// no mode bounds it).
    pub fn limiting_mode(&self) -> &str {
        &self.step_limit.1
    }

    /// Largest stable step (s) of the chosen integrator on the linearised
    /// model ([`Integrator::step_limit`]; infinite when no mode bounds it,
    /// 0 when the integrator is unstable at any step on an undamped mode).
    pub fn max_stable_dt(&self) -> f64 {
        self.step_limit.0
    }

    /// Run to the end. On instability the error carries what was simulated.
    /// With [`Outputs::Summary`] only the samples are counted (use
    /// [`Self::run_reduced`]).
    pub fn run(&self) -> Result<RunOutput, SolveError> {
        Stepper::new(self).run(None::<&mut dyn SampleSink>)
    }

    /// Run to the end handing each sample to `sink` (and storing the
    /// series that `settings.outputs` asks for).
    pub fn run_reduced<S: SampleSink + ?Sized>(
        &self,
        sink: &mut S,
    ) -> Result<RunOutput, SolveError> {
        Stepper::new(self).run(Some(sink))
    }

    /// Time of the run's last step, s (the last sample a sink is handed:
    /// a sink sees every step, whatever `output_every` stores).
    pub fn end_s(&self) -> f64 {
        let set = &self.settings;
        set.steps() as f64 * set.dt_s
    }
}

/// What one tyre rolls over, as the stepper reads it.
enum InputTrack {
    Analytic(Track),
    Aligned(AlignedTrack),
}

impl InputTrack {
    /// Height (m) and slope (–) at road position `x`.
    #[inline]
    fn eval(&self, x: f64) -> (f64, f64) {
        match self {
            InputTrack::Analytic(t) => t.eval(x),
            InputTrack::Aligned(a) => a.eval(x),
        }
    }
}

/// A track sampled at the positions a tyre has at the solver's step times
/// (`x_k = k v dt − lag`), with the track's own heights and slopes, read
/// back by cubic Hermite interpolation: within one step the input is one
/// cubic polynomial, whatever the road's own sample spacing.
struct AlignedTrack {
    x0: f64,
    dx: f64,
    inv_dx: f64,
    /// (height m, slope –) at `x0 + (k − start) dx`: tyres that read the
    /// same road a whole number of steps apart share the points.
    points: std::sync::Arc<Vec<[f64; 2]>>,
    start: usize,
}

/// Grid offset of step 0: the aligned grid starts two steps before the run.
const GRID_LEAD: usize = 2;

impl AlignedTrack {
    fn new(track: &Track, lag_m: f64, set: &RunSettings) -> Self {
        Self::sharing(track, lag_m, set, 0)
    }

    /// The grid of a tyre `lag_m` behind the leading axle, with `ahead`
    /// more points at its end for tyres that read the same road that many
    /// steps further on.
    fn sharing(track: &Track, lag_m: f64, set: &RunSettings, ahead: usize) -> Self {
        let dx = set.speed_mps * set.dt_s;
        let x0 = -lag_m - GRID_LEAD as f64 * dx;
        let n = set.steps() + 6 + ahead;
        // One road evaluation per step: a noticeable share of a short run's
        // set-up, split over the cores.
        use rayon::prelude::*;
        let points = (0..n)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|k| {
                let (h, s) = track.eval(x0 + k as f64 * dx);
                [h, s]
            })
            .collect();
        AlignedTrack {
            x0,
            dx,
            inv_dx: 1.0 / dx,
            points: std::sync::Arc::new(points),
            start: 0,
        }
    }

    /// The same points read by a tyre `steps` steps ahead of this one's
    /// (its own grid starts at `x0`).
    fn ahead_by(&self, steps: usize, x0: f64) -> Self {
        AlignedTrack {
            x0,
            dx: self.dx,
            inv_dx: self.inv_dx,
            points: self.points.clone(),
            start: self.start + steps,
        }
    }

    #[inline]
    fn eval(&self, x: f64) -> (f64, f64) {
        let s = (x - self.x0) * self.inv_dx;
        if s <= 0.0 {
            let [h, slope] = self.points[self.start];
            return (h, slope);
        }
        // Round to the nearest grid point when within rounding of it, so
        // that a step boundary never falls into the previous segment.
        let mut i = s.floor() as usize;
        let mut t = s - i as f64;
        if t > 1.0 - 1e-9 {
            i += 1;
            t = 0.0;
        }
        self.at(i, &Hermite::at(t, self.dx))
    }

    /// Height and slope at the fraction `w` of segment `i`.
    #[inline]
    fn at(&self, i: usize, w: &Hermite) -> (f64, f64) {
        let ([p0, s0], [p1, s1]) = self.segment(i);
        w.apply(p0, s0, p1, s1)
    }

    /// The (height, slope) at both ends of segment `i` (clamped at the end).
    #[inline]
    fn segment(&self, i: usize) -> ([f64; 2], [f64; 2]) {
        let i = self.start + i;
        match self.points.get(i..i + 2) {
            Some(&[a, b]) => (a, b),
            _ => {
                let last = self.points[self.points.len() - 1];
                (last, last)
            }
        }
    }
}

/// Each tyre's input on a grid aligned with the steps. Tyres that read the
/// same sampled profile at positions a whole number of steps apart (the
/// rear axle behind the front one, a right track shifted in time from the
/// left) share one grid, built for the one furthest behind.
fn aligned_tracks(tracks: Vec<Track>, lags: &[f64], set: &RunSettings) -> Vec<InputTrack> {
    let dx = set.speed_mps * set.dt_s;
    // How far behind on the profile each sampled track reads, m.
    let behind = |j: usize| match &tracks[j] {
        Track::Sampled { profile, offset_m } => Some((profile, lags[j] - offset_m)),
        _ => None,
    };
    let mut out: Vec<Option<InputTrack>> = (0..tracks.len()).map(|_| None).collect();
    for i in 0..tracks.len() {
        if out[i].is_some() {
            continue;
        }
        let Some((profile, e_i)) = behind(i) else {
            out[i] = Some(match &tracks[i] {
                Track::Flat => InputTrack::Analytic(Track::Flat),
                other => InputTrack::Aligned(AlignedTrack::new(other, lags[i], set)),
            });
            continue;
        };
        // The tyres on the same profile a whole number of steps from this one.
        let group: Vec<(usize, f64)> = (i..tracks.len())
            .filter(|&j| out[j].is_none())
            .filter_map(|j| {
                let (p, e) = behind(j)?;
                let steps = (e - e_i) / dx;
                let whole = (steps - steps.round()).abs() <= 1e-9;
                (std::sync::Arc::ptr_eq(p, profile) && whole).then_some((j, e))
            })
            .collect();
        let &(last, e_last) = group
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .expect("the group holds tyre i");
        let ahead = |e: f64| ((e_last - e) / dx).round() as usize;
        let most = group.iter().map(|&(_, e)| ahead(e)).max().unwrap_or(0);
        let grid = AlignedTrack::sharing(&tracks[last], lags[last], set, most);
        for &(j, e) in &group {
            let x0 = -lags[j] - GRID_LEAD as f64 * dx;
            out[j] = Some(InputTrack::Aligned(grid.ahead_by(ahead(e), x0)));
        }
    }
    out.into_iter()
        .map(|t| t.expect("every tyre has a track"))
        .collect()
}

/// Weights of the cubic Hermite interpolant at a fraction `t` of a segment
/// of length `dx`, applied to (p0, slope0, p1, slope1): `h` gives the
/// height, `d` the slope.
#[derive(Debug, Clone, Copy)]
struct Hermite {
    h: [f64; 4],
    d: [f64; 4],
}

impl Hermite {
    /// (height, slope) of the segment with ends (p0, s0) and (p1, s1).
    #[inline(always)]
    fn apply(&self, p0: f64, s0: f64, p1: f64, s1: f64) -> (f64, f64) {
        let (h, d) = (&self.h, &self.d);
        (
            h[0] * p0 + h[1] * s0 + h[2] * p1 + h[3] * s1,
            d[0] * p0 + d[1] * s0 + d[2] * p1 + d[3] * s1,
        )
    }

    fn at(t: f64, dx: f64) -> Self {
        let (t2, t3) = (t * t, t * t * t);
        Hermite {
            h: [
                2.0 * t3 - 3.0 * t2 + 1.0,
                (t3 - 2.0 * t2 + t) * dx,
                -2.0 * t3 + 3.0 * t2,
                (t3 - t2) * dx,
            ],
            d: [
                (6.0 * t2 - 6.0 * t) / dx,
                3.0 * t2 - 4.0 * t + 1.0,
                (-6.0 * t2 + 6.0 * t) / dx,
                3.0 * t2 - 2.0 * t,
            ],
        }
    }
}

/// Convenience: prepare and run.
pub fn simulate(
    model: &Model,
    road: &Road,
    settings: &RunSettings,
) -> Result<(Simulation, RunOutput), SolveError> {
    let sim = Simulation::new(model, road, settings)?;
    let out = sim.run()?;
    Ok((sim, out))
}

/// The methods with a fast regular step: three or four stages, each
/// reading only the one before ([`Stepper::regular_step`]); (a, b).
#[derive(Debug, Clone, Copy)]
enum Regular {
    Three([f64; 3], [f64; 3]),
    Four([f64; 4], [f64; 4]),
}

impl Regular {
    fn of(stage_a: &[Vec<(usize, f64)>], b: &[f64]) -> Option<Self> {
        // Stage s > 0 must read stage s − 1 alone.
        let mut a = vec![0.0; stage_a.len()];
        for (s, row) in stage_a.iter().enumerate().skip(1) {
            match row.as_slice() {
                [(j, c)] if *j + 1 == s => a[s] = *c,
                _ => return None,
            }
        }
        if !stage_a.first().is_some_and(|r| r.is_empty()) {
            return None;
        }
        match (a.as_slice(), b) {
            (&[a0, a1, a2], &[b0, b1, b2]) => Some(Regular::Three([a0, a1, a2], [b0, b1, b2])),
            (&[a0, a1, a2, a3], &[b0, b1, b2, b3]) => {
                Some(Regular::Four([a0, a1, a2, a3], [b0, b1, b2, b3]))
            }
            _ => None,
        }
    }
}

/// Where the road inputs in `Stepper::inputs` were read.
#[derive(Debug, Clone, Copy, PartialEq)]
enum InputsAt {
    Nowhere,
    /// Any time (f64 bits), inside steps cut at contact switches.
    Time(u64),
}

struct Stepper<'s> {
    sim: &'s Simulation,
    eval: Evaluator<'s>,
    /// State length.
    len: usize,
    stages: usize,
    /// Stage derivatives, `stages × len`, stage after stage.
    k: Vec<f64>,
    stage: Vec<f64>,
    /// Per stage, then for the step's end: its time fraction c.
    stage_c: Vec<f64>,
    /// The distinct fractions of `stage_c` (RK4's 0, ½, ½, 1 and the end's
    /// 1 are three), with the road weights at each (regular steps), and for
    /// each stage and the end, which of them it reads.
    points_c: Vec<f64>,
    stage_point: Vec<usize>,
    /// The points strictly inside the step, with their road weights, and
    /// the step's end (c = 1); the start (c = 0) is point 0.
    inner_points: Vec<(usize, Hermite)>,
    end_point: usize,
    /// Per stage: the nonzero (j, a_sj) of its row.
    stage_a: Vec<Vec<(usize, f64)>>,
    /// Weights b of the update.
    b: Vec<f64>,
    /// Road inputs at one time (steps cut at contact switches, output).
    inputs: Vec<TyreInput>,
    inputs_at: InputsAt,
    /// Road inputs of the current regular step at each of `points_c`,
    /// `n_tyres` each (the first is the step's start).
    step_inputs: Vec<TyreInput>,
    /// Each tyre's distance behind the leading axle, m.
    lags: Vec<f64>,
    contact: Vec<bool>,
    /// Tyres `0..4`, `4..8`, … that read aligned grids, four at a time
    /// (where the processor has AVX).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    input_lanes: Vec<lanes::InputLanes<'s>>,
    /// Whether [`Self::regular_step`] runs four values at a time: the
    /// processor has AVX and the state fills a few vectors.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    avx: bool,
}

impl<'s> Stepper<'s> {
    fn new(sim: &'s Simulation) -> Self {
        let eval = Evaluator::new(&sim.model);
        let len = eval.layout.len();
        let tab = sim.settings.integrator.tableau();
        let stages = tab.stages();
        let nt = sim.model.tyres.len();
        let dx = sim.settings.speed_mps * sim.settings.dt_s;
        // The stages' fractions and the step's end (c = 1).
        let stage_c: Vec<f64> = tab.c.iter().copied().chain([1.0]).collect();
        let mut points_c: Vec<f64> = Vec::new();
        let stage_point: Vec<usize> = stage_c
            .iter()
            .map(|&c| match points_c.iter().position(|&p| p == c) {
                Some(i) => i,
                None => {
                    points_c.push(c);
                    points_c.len() - 1
                }
            })
            .collect();
        debug_assert_eq!(
            points_c[0], 0.0,
            "explicit methods start at the step's start"
        );
        debug_assert!(
            points_c.iter().all(|c| (0.0..=1.0).contains(c)),
            "the regular step reads its inputs inside the step"
        );
        Stepper {
            sim,
            eval,
            len,
            stages,
            k: vec![0.0; len * stages],
            stage: vec![0.0; len],
            stage_a: tab
                .a
                .iter()
                .map(|row| {
                    row.iter()
                        .enumerate()
                        .filter(|(_, a)| **a != 0.0)
                        .map(|(j, a)| (j, *a))
                        .collect()
                })
                .collect(),
            inner_points: (points_c.iter().enumerate())
                .filter(|&(_, &c)| c > 0.0 && c < 1.0)
                .map(|(p, &c)| (p, Hermite::at(c, dx)))
                .collect(),
            end_point: stage_point[stages],
            step_inputs: vec![TyreInput::default(); nt * points_c.len()],
            points_c,
            stage_point,
            stage_c,
            b: tab.b.to_vec(),
            inputs: vec![TyreInput::default(); nt],
            inputs_at: InputsAt::Nowhere,
            lags: sim.model.tyres.iter().map(|t| t.lag_m).collect(),
            contact: vec![true; nt],
            // A short state (a quarter car's) runs as fast in two lanes.
            avx: crate::model::eval::has_avx() && len >= 12,
            input_lanes: if crate::model::eval::has_avx() {
                let aligned = |i: usize| match &sim.tyre_tracks[i] {
                    InputTrack::Aligned(a) => Some(a),
                    InputTrack::Analytic(_) => None,
                };
                (0..nt / 4)
                    .map_while(|g| {
                        let four: Option<Vec<&AlignedTrack>> =
                            (4 * g..4 * g + 4).map(aligned).collect();
                        Some(lanes::InputLanes::of(4 * g, four?.try_into().ok()?))
                    })
                    .collect()
            } else {
                Vec::new()
            },
        }
    }

    /// Road inputs at any time t.
    #[inline]
    fn set_inputs(&mut self, t: f64) {
        let at = InputsAt::Time(t.to_bits());
        if at == self.inputs_at {
            return;
        }
        self.inputs_at = at;
        let v = self.sim.settings.speed_mps;
        let x = v * t;
        for ((input, track), lag) in self
            .inputs
            .iter_mut()
            .zip(&self.sim.tyre_tracks)
            .zip(&self.lags)
        {
            let (h, s) = track.eval(x - lag);
            *input = TyreInput {
                height_m: h,
                rate_mps: v * s,
            };
        }
    }

    /// Road inputs of regular step `step` at its stages' distinct times,
    /// read straight from the aligned grid: one segment per tyre, whose
    /// ends are the step's start (c = 0) and end (c = 1).
    fn fill_step_inputs(&mut self, step: usize) {
        let nt = self.lags.len();
        let v = self.sim.settings.speed_mps;
        let dx = v * self.sim.settings.dt_s;
        #[allow(unused_mut)]
        let mut from = 0;
        #[cfg(target_arch = "x86_64")]
        if let Some(last) = self.input_lanes.last()
            && self.input_lanes.iter().all(|g| g.reads(step + GRID_LEAD))
        {
            for g in &self.input_lanes {
                // SAFETY: the lanes exist only where the processor has AVX
                // (`Stepper::new`), they read this segment, and the inputs
                // hold every point's tyres.
                unsafe {
                    lanes::step_inputs(
                        g,
                        step + GRID_LEAD,
                        v,
                        &self.inner_points,
                        self.end_point,
                        nt,
                        &mut self.step_inputs,
                    )
                };
            }
            from = last.first + 4;
            if from == nt {
                return;
            }
        }
        let tracks = self.sim.tyre_tracks.iter().zip(&self.lags).enumerate();
        for (i, (track, lag)) in tracks.skip(from) {
            match track {
                InputTrack::Aligned(a) => {
                    let ([p0, s0], [p1, s1]) = a.segment(step + GRID_LEAD);
                    let input = |h: f64, s: f64| TyreInput {
                        height_m: h,
                        rate_mps: v * s,
                    };
                    self.step_inputs[i] = input(p0, s0);
                    for (p, w) in &self.inner_points {
                        let (h, s) = w.apply(p0, s0, p1, s1);
                        self.step_inputs[p * nt + i] = input(h, s);
                    }
                    self.step_inputs[self.end_point * nt + i] = input(p1, s1);
                }
                InputTrack::Analytic(t) => {
                    for (p, &c) in self.points_c.iter().enumerate() {
                        let (h, s) = t.eval(dx * (step as f64 + c) - lag);
                        self.step_inputs[p * nt + i] = TyreInput {
                            height_m: h,
                            rate_mps: v * s,
                        };
                    }
                }
            }
        }
    }

    /// A regular (uncut) step of size h from y into `out` for a method of
    /// `S` stages whose stage `s` reads only stage `s − 1` (`a[s]` its
    /// coefficient; RK4 and Bogacki–Shampine are such methods), with k1
    /// ready and the road inputs from the aligned grid: [`Self::rk_step`]'s
    /// arithmetic in the same order, without its general bookkeeping.
    fn regular_step<const S: usize>(
        &mut self,
        y: &[f64],
        h: f64,
        out: &mut [f64],
        a: [f64; S],
        b: [f64; S],
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is set only where the processor has AVX.
            return unsafe { self.regular_step_avx(y, h, out, a, b) };
        }
        self.regular_step_with(y, h, out, a, b)
    }

    /// [`Self::regular_step`] compiled for AVX: its loops over the state
    /// run four values at a time (in the same order: the same results).
    ///
    /// # Safety
    /// The processor has AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn regular_step_avx<const S: usize>(
        &mut self,
        y: &[f64],
        h: f64,
        out: &mut [f64],
        a: [f64; S],
        b: [f64; S],
    ) {
        self.regular_step_with(y, h, out, a, b)
    }

    #[inline(always)]
    fn regular_step_with<const S: usize>(
        &mut self,
        y: &[f64],
        h: f64,
        out: &mut [f64],
        a: [f64; S],
        b: [f64; S],
    ) {
        let len = self.len;
        let mech = 2 * self.eval.layout.n;
        let nt = self.lags.len();
        let y = &y[..len];
        let k = &mut self.k[..S * len];
        for s in 1..S {
            let (done, rest) = k.split_at_mut(s * len);
            let prev = &done[(s - 1) * len..(s - 1) * len + mech];
            let ha = h * a[s];
            // The stages need only q and q̇ (see `rk_step`).
            for ((st, y), k) in self.stage[..mech].iter_mut().zip(&y[..mech]).zip(prev) {
                *st = y + ha * k;
            }
            let p = self.stage_point[s];
            let inputs = &self.step_inputs[p * nt..(p + 1) * nt];
            self.eval
                .rhs(&self.stage, inputs, &self.contact, &mut rest[..len]);
        }
        let hb: [f64; S] = std::array::from_fn(|s| h * b[s]);
        let ks: [&[f64]; S] = std::array::from_fn(|s| &k[s * len..(s + 1) * len]);
        for (i, (o, y)) in out[..len].iter_mut().zip(y).enumerate() {
            let mut v = *y;
            for s in 0..S {
                v += hb[s] * ks[s][i];
            }
            *o = v;
        }
    }

    /// One RK step of size h from (t, y) into `out`, with the contact modes
    /// fixed. If `k1_ready`, the first stage already holds f(t, y). `grid`:
    /// the index of a regular (uncut) step, whose road inputs come from the
    /// aligned grid directly.
    fn rk_step(
        &mut self,
        t: f64,
        y: &[f64],
        h: f64,
        out: &mut [f64],
        k1_ready: bool,
        grid: Option<usize>,
    ) {
        let len = self.len;
        let y = &y[..len];
        // The stages need only q and q̇: the right-hand side never reads
        // the energy accumulators, which only the update below adds up.
        let mech = 2 * self.eval.layout.n;
        for s in 0..self.stages {
            if s == 0 && k1_ready {
                continue;
            }
            if grid.is_none() {
                self.set_inputs(t + self.stage_c[s] * h);
            }
            let (done, rest) = self.k.split_at_mut(s * len);
            let (stage, y) = (&mut self.stage[..mech], &y[..mech]);
            match self.stage_a[s].as_slice() {
                [] => stage.copy_from_slice(y),
                [(j, a)] => {
                    let (kj, ha) = (&done[j * len..j * len + mech], h * a);
                    for ((st, y), k) in stage.iter_mut().zip(y).zip(kj) {
                        *st = y + ha * k;
                    }
                }
                terms => {
                    for (i, st) in stage.iter_mut().enumerate() {
                        *st = y[i]
                            + terms
                                .iter()
                                .map(|(j, a)| h * a * done[j * len + i])
                                .sum::<f64>();
                    }
                }
            }
            let nt = self.lags.len();
            let inputs = match grid {
                Some(_) => {
                    let p = self.stage_point[s];
                    &self.step_inputs[p * nt..(p + 1) * nt]
                }
                None => &self.inputs[..],
            };
            self.eval
                .rhs(&self.stage, inputs, &self.contact, &mut rest[..len]);
        }
        let out = &mut out[..len];
        match (self.stages, self.b.as_slice()) {
            (4, &[b0, b1, b2, b3]) => {
                let (k0, r) = self.k.split_at(len);
                let (k1, r) = r.split_at(len);
                let (k2, k3) = r.split_at(len);
                let (b0, b1, b2, b3) = (h * b0, h * b1, h * b2, h * b3);
                let ks = k0.iter().zip(k1).zip(k2).zip(&k3[..len]);
                for ((o, y), (((k0, k1), k2), k3)) in out.iter_mut().zip(y).zip(ks) {
                    *o = y + b0 * k0 + b1 * k1 + b2 * k2 + b3 * k3;
                }
            }
            (3, &[b0, b1, b2]) => {
                let (k0, r) = self.k.split_at(len);
                let (k1, k2) = r.split_at(len);
                let (b0, b1, b2) = (h * b0, h * b1, h * b2);
                let ks = k0.iter().zip(k1).zip(&k2[..len]);
                for ((o, y), ((k0, k1), k2)) in out.iter_mut().zip(y).zip(ks) {
                    *o = y + b0 * k0 + b1 * k1 + b2 * k2;
                }
            }
            _ => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = y[i]
                        + self
                            .b
                            .iter()
                            .enumerate()
                            .map(|(s, b)| h * b * self.k[s * len + i])
                            .sum::<f64>();
                }
            }
        }
    }

    /// f(t, y) into the first stage.
    fn recompute_k1(&mut self, t: f64, y: &[f64]) {
        self.set_inputs(t);
        let len = self.len;
        self.eval
            .rhs(y, &self.inputs, &self.contact, &mut self.k[..len]);
    }

    /// The first tyre whose mode disagrees with its force at `y` under the
    /// current inputs.
    #[inline]
    fn inconsistent(&self, y: &[f64], inputs: &[TyreInput]) -> Option<usize> {
        (0..self.contact.len())
            .find(|&i| disagrees(self.contact[i], self.eval.contact_function(i, y, inputs[i])))
    }

    /// Generic over the sink so that a concrete one (the metrics' reducer)
    /// is called directly, not through a vtable.
    fn run<S: SampleSink + ?Sized>(
        mut self,
        mut sink: Option<&mut S>,
    ) -> Result<RunOutput, SolveError> {
        let sim = self.sim;
        let set = &sim.settings;
        let lay = self.eval.layout;
        let n = lay.n;
        let len = self.len;
        let (steps, every) = (set.steps(), set.every());
        let mut out = RunOutput::with_names(&sim.model);
        out.static_q = sim.equilibrium.q.clone();
        for (t, l) in out.tyres.iter_mut().zip(&sim.equilibrium.tyre_loads_n) {
            t.static_n = *l;
        }
        let spring_static: Vec<f64> = sim
            .model
            .springs
            .iter()
            .map(|s| s.upper.value(&sim.equilibrium.q) - s.lower.value(&sim.equilibrium.q))
            .collect();
        reserve(&mut out, steps / every + 1, set.outputs);

        let mut y = vec![0.0; len];
        y[..n].copy_from_slice(&sim.equilibrium.q);
        let mut y_new = y.clone();
        let mut y_b = y.clone();
        let nt = self.lags.len();
        let end_point = self.end_point;
        let end = end_point * nt..(end_point + 1) * nt;
        self.set_inputs(0.0);
        // Energies are reported relative to the first sample's.
        let mut e0 = (0.0, 0.0);
        for i in 0..self.contact.len() {
            self.contact[i] = self.eval.contact_function(i, &y, self.inputs[i]) > 0.0;
        }
        let h = set.dt_s;
        let regular = Regular::of(&self.stage_a, &self.b);
        // k1 = f(t, y) is evaluated at each step's start with the element
        // values kept: every step goes to the ledger and the sink (the
        // metrics), every `every`-th to the stored series. The evaluation
        // at a step's end (the next step's k1) also gives each tyre's
        // switching function.
        self.load_inputs(0, steps);
        self.evaluate_k1(&y);
        for step in 0..=steps {
            let t = step as f64 * h;
            if step == 0 {
                e0 = (self.eval.probe().kinetic_j, self.eval.probe().potential_j);
            }
            let inputs = &self.step_inputs[..nt];
            let stored = step % every == 0;
            self.push_sample(&mut out, t, &y, inputs, e0, &spring_static, stored);
            if let Some(sink) = sink.as_deref_mut() {
                self.send_sample(sink, t, &y);
            }
            if step == steps {
                break;
            }
            if step % interrupt::CHECK_EVERY == 0 && step > 0 && interrupt::requested() {
                return Err(SolveError::Interrupted {
                    t_s: t,
                    duration_s: set.duration_s,
                    kept: out.len(),
                    partial: Box::new(out),
                });
            }
            match regular {
                Some(Regular::Three(a, b)) => self.regular_step(&y, h, &mut y_new, a, b),
                Some(Regular::Four(a, b)) => self.regular_step(&y, h, &mut y_new, a, b),
                None => self.rk_step(t, &y, h, &mut y_new, true, Some(step)),
            }
            // The last step's end reads the road itself, not the grid: its
            // modes are checked against the grid's end of the step, as the
            // step took them.
            let switch = if step + 1 < steps {
                self.load_inputs(step + 1, steps);
                self.evaluate_k1(&y_new);
                self.first_switch()
            } else {
                let switch = self.inconsistent(&y_new, &self.step_inputs[end.clone()]);
                self.load_inputs(step + 1, steps);
                switch
            };
            match switch {
                Some(tyre) => {
                    self.step_with_switches(step, tyre, &mut y, &mut y_new, &mut y_b);
                    if step + 1 < steps {
                        // Again, at the step's end in the new modes.
                        self.evaluate_k1(&y);
                    }
                }
                None => std::mem::swap(&mut y, &mut y_new),
            }
            if step + 1 == steps {
                self.evaluate_k1(&y);
            }
            if let Some(reason) = self.check(&y) {
                return Err(self.unstable(t + h, reason, &y, out));
            }
        }
        Ok(out)
    }

    /// The road inputs of step `step` into `step_inputs` (the grid's), or
    /// at the run's end (`step == steps`) the road's own into its first
    /// `n_tyres`.
    fn load_inputs(&mut self, step: usize, steps: usize) {
        if step < steps {
            self.fill_step_inputs(step);
        } else {
            let nt = self.lags.len();
            self.set_inputs(step as f64 * self.sim.settings.dt_s);
            self.step_inputs[..nt].copy_from_slice(&self.inputs);
        }
    }

    /// k1 = f(t, y) at the start of the step whose inputs are loaded,
    /// with the element values kept (every step is a sample of the ledger
    /// and the metrics).
    fn evaluate_k1(&mut self, y: &[f64]) {
        let (nt, len) = (self.lags.len(), self.len);
        let (inputs, k1) = (&self.step_inputs[..nt], &mut self.k[..len]);
        self.eval.rhs_probed(y, inputs, &self.contact, k1);
    }

    /// The first tyre whose mode disagrees with its force at the last
    /// evaluation ([`Self::inconsistent`] without evaluating again).
    #[inline]
    fn first_switch(&self) -> Option<usize> {
        let g = self.eval.switching();
        (0..self.contact.len()).find(|&i| disagrees(self.contact[i], g[i]))
    }

    /// Step `step` from `y` (into `y`), cut at each contact switch: the
    /// first switching tyre is `tyre`; `y_new` holds the uncut step's end.
    fn step_with_switches(
        &mut self,
        step: usize,
        mut tyre: usize,
        y: &mut Vec<f64>,
        y_new: &mut Vec<f64>,
        y_b: &mut Vec<f64>,
    ) {
        let h = self.sim.settings.dt_s;
        let t = step as f64 * h;
        let mut t_local = t;
        let mut remaining = h;
        for _event in 0..16 {
            // Illinois on g(h') for this tyre; keep the bracket end where
            // the mode has switched.
            let mut a = 0.0;
            let mut b = remaining;
            self.set_inputs(t_local);
            let mut ga = self.eval.contact_function(tyre, y, self.inputs[tyre]);
            self.set_inputs(t_local + b);
            let mut gb = self.eval.contact_function(tyre, y_new, self.inputs[tyre]);
            let mut side = 0;
            y_b.copy_from_slice(y_new);
            for _ in 0..60 {
                if b - a <= 1e-10 * h {
                    break;
                }
                let m = if ga != gb {
                    (a * gb - b * ga) / (gb - ga)
                } else {
                    0.5 * (a + b)
                };
                let m = m.clamp(a + 0.01 * (b - a), b - 0.01 * (b - a));
                self.recompute_k1(t_local, y);
                self.rk_step(t_local, y, m, y_new, true, None);
                self.set_inputs(t_local + m);
                let gm = self.eval.contact_function(tyre, y_new, self.inputs[tyre]);
                let switched = if self.contact[tyre] {
                    gm < 0.0
                } else {
                    gm > 0.0
                };
                if switched {
                    b = m;
                    gb = gm;
                    y_b.copy_from_slice(y_new);
                    if side == -1 {
                        ga *= 0.5;
                    }
                    side = -1;
                } else {
                    a = m;
                    ga = gm;
                    if side == 1 {
                        gb *= 0.5;
                    }
                    side = 1;
                }
            }
            y.copy_from_slice(y_b);
            self.contact[tyre] = !self.contact[tyre];
            t_local += b;
            remaining -= b;
            if remaining <= 1e-15 * h {
                return;
            }
            // The rest of the step in the new mode; the step's end lies on
            // the grid.
            self.recompute_k1(t_local, y);
            self.rk_step(t_local, y, remaining, y_new, true, None);
            self.set_inputs((step + 1) as f64 * h);
            match self.inconsistent(y_new, &self.inputs) {
                None => {
                    std::mem::swap(y, y_new);
                    return;
                }
                Some(next) => tyre = next,
            }
        }
        // Too many switches in one step (chattering): finish plainly.
        self.recompute_k1(t_local, y);
        self.rk_step(t_local, y, remaining, y_new, true, None);
        std::mem::swap(y, y_new);
    }

    fn unstable(&self, t_s: f64, reason: String, y: &[f64], out: RunOutput) -> SolveError {
        let sim = self.sim;
        let set = &sim.settings;
        let h = set.dt_s;
        let state = (0..self.eval.layout.n)
            .map(|i| {
                format!(
                    "{} = {:.4e} {}",
                    sim.model.dofs[i].name,
                    y[i] - sim.equilibrium.q[i],
                    sim.model.dofs[i].kind.unit()
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        let dt_max = sim.max_stable_dt();
        let likely = if dt_max == 0.0 {
            format!(
                "{} is unstable at any step for the undamped mode ({}); use rk4 or bs3",
                set.integrator.name(),
                sim.limiting_mode()
            )
        } else if h > dt_max {
            format!(
                "step dt = {h} s too large for the mode that limits the step ({}); {} is stable for dt < {:.3e} s",
                sim.limiting_mode(),
                set.integrator.name(),
                dt_max
            )
        } else if dt_max.is_infinite() {
            "no mode of the linearised model bounds the step; check the road input (steep or discontinuous) and nonlinear elements (very stiff stops)".to_string()
        } else {
            format!(
                "dt = {h} s is within the linear stability limit ({dt_max:.3e} s for {}); check the road input (steep or discontinuous) and nonlinear elements (very stiff stops)",
                set.integrator.name()
            )
        };
        SolveError::Unstable {
            t_s,
            reason,
            state,
            likely,
            kept: out.len(),
            partial: Box::new(out),
        }
    }

    /// Why the state is not a vehicle's any more, if it is not: a value that
    /// is not finite, or a DOF more than [`EXPLOSION_BOUND`] from static.
    #[inline]
    fn check(&self, y: &[f64]) -> Option<String> {
        let n = self.eval.layout.n;
        let q0 = &self.sim.equilibrium.q;
        // Without early exits (this runs every step): the common case
        // reads the whole state anyway. A DOF that is not finite fails the
        // bound too; a velocity or accumulator that is not finite makes
        // their sum so (a sum of finite values that overflows only sends
        // this to `why_unfit`, which then finds nothing).
        let fine = y[n..].iter().sum::<f64>().is_finite()
            & y[..n]
                .iter()
                .zip(q0)
                .fold(true, |ok, (q, q0)| ok & ((q - q0).abs() <= EXPLOSION_BOUND));
        if fine { None } else { self.why_unfit(y) }
    }

    /// The reason behind a failed [`Self::check`] (rare: kept out of the
    /// step loop).
    #[cold]
    #[inline(never)]
    fn why_unfit(&self, y: &[f64]) -> Option<String> {
        let n = self.eval.layout.n;
        let q0 = &self.sim.equilibrium.q;
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            let lay = self.eval.layout;
            let model = &self.sim.model;
            let what = if i < n {
                format!("the displacement of {}", model.dofs[i].name)
            } else if i < 2 * n {
                format!("the velocity of {}", model.dofs[i - n].name)
            } else if i < lay.tyre_energy() {
                let d = &model.dampers[i - lay.damper_energy()];
                format!("the energy dissipated in damper {}", d.name)
            } else if i < lay.road_work() {
                let t = &model.tyres[i - lay.tyre_energy()];
                format!("the energy dissipated in tyre {}", t.name)
            } else {
                let t = &model.tyres[i - lay.road_work()];
                format!("the road's work on tyre {}", t.name)
            };
            return Some(format!("{what} is not finite"));
        }
        let i = (0..n).find(|&i| (y[i] - q0[i]).abs() > EXPLOSION_BOUND)?;
        let dof = &self.sim.model.dofs[i];
        Some(format!(
            "{} moved more than {EXPLOSION_BOUND} {} from static",
            dof.name,
            dof.kind.unit()
        ))
    }

    /// The sample at time t (state `y`, the probe and `k1` of y) to `sink`.
    fn send_sample<S: SampleSink + ?Sized>(&self, sink: &mut S, t: f64, y: &[f64]) {
        let (lay, probe) = (self.eval.layout, self.eval.probe());
        let (n, nd, nt) = (lay.n, lay.n_dampers, lay.n_tyres);
        sink.push(&Sample {
            t_s: t,
            distance_m: self.sim.settings.speed_mps * t,
            acceleration: &self.k[n..2 * n],
            tyre_force_n: &probe.tyre_force_n,
            tyre_power_w: &probe.tyre_power_w,
            tyre_energy_j: &y[lay.tyre_energy()..lay.tyre_energy() + nt],
            damper_power_w: &probe.damper_power_w,
            damper_energy_j: &y[lay.damper_energy()..lay.damper_energy() + nd],
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn push_sample(
        &self,
        out: &mut RunOutput,
        t: f64,
        y: &[f64],
        inputs: &[TyreInput],
        e0: (f64, f64),
        spring_static: &[f64],
        stored: bool,
    ) {
        let probe = self.eval.probe();
        let (ke, pe) = (probe.kinetic_j, probe.potential_j);
        let sim = self.sim;
        let lay = self.eval.layout;
        let n = lay.n;
        let full = sim.settings.outputs == Outputs::Full;
        let dy = &self.k[..self.len];
        // The ledger (every step, in every mode): the tyres' dissipation
        // and road work, then the dampers' dissipation.
        let (mut dissipated, mut work) = (0.0, 0.0);
        for i in 0..lay.n_tyres {
            dissipated += y[lay.tyre_energy() + i];
            work += y[lay.road_work() + i];
        }
        for i in 0..lay.n_dampers {
            dissipated += y[lay.damper_energy() + i];
        }
        let (kinetic, potential) = (ke - e0.0, pe - e0.1);
        out.ledger.update(kinetic, potential, dissipated, work);
        if !stored {
            return;
        }
        out.push_time(t, sim.settings.outputs != Outputs::Summary);
        if sim.settings.outputs == Outputs::Summary {
            return;
        }
        let x = sim.settings.speed_mps * t;
        out.distance_m.push(x);
        for (i, d) in out.dofs.iter_mut().enumerate() {
            if full {
                d.displacement.push(y[i] - sim.equilibrium.q[i]);
                d.velocity.push(y[n + i]);
            }
            d.acceleration.push(dy[n + i]);
        }
        for (i, ts) in out.tyres.iter_mut().enumerate() {
            ts.force_n.push(probe.tyre_force_n[i]);
            ts.in_contact.push(probe.tyre_force_n[i] > 0.0);
            ts.damping_power_w.push(probe.tyre_power_w[i]);
            ts.damping_energy_j.push(y[lay.tyre_energy() + i]);
            if full {
                ts.deflection_m.push(probe.tyre_compression_m[i]);
                let tyre = &sim.model.tyres[i];
                // Without enveloping the effective road is the road.
                let raw = if tyre.envelope.is_some() {
                    sim.raw_tracks[i].eval(x - tyre.lag_m).0
                } else {
                    inputs[i].height_m
                };
                ts.road_m.push(raw);
                ts.road_effective_m.push(inputs[i].height_m);
                ts.road_work_j.push(y[lay.road_work() + i]);
            }
        }
        for (i, ds) in out.dampers.iter_mut().enumerate() {
            ds.power_w.push(probe.damper_power_w[i]);
            ds.energy_j.push(y[lay.damper_energy() + i]);
            if full {
                ds.force_n.push(probe.damper_force_n[i]);
                ds.velocity_mps.push(probe.damper_velocity_mps[i]);
            }
        }
        for (i, ss) in out.springs.iter_mut().enumerate() {
            if full {
                ss.force_n.push(probe.spring_force_n[i]);
            }
            ss.travel_m
                .push(probe.spring_extension_m[i] - spring_static[i]);
        }
        if full {
            let en = &mut out.energy;
            en.kinetic_j.push(kinetic);
            en.potential_j.push(potential);
            en.dissipated_j.push(dissipated);
            en.work_j.push(work);
            en.residual_j.push(out.ledger.residual_j);
        }
    }
}

/// A tyre in contact (`on`) whose switching function `g` is negative, or
/// in the air with `g` positive: its mode has to switch.
#[inline]
fn disagrees(on: bool, g: f64) -> bool {
    (on && g < 0.0) || (!on && g > 0.0)
}

fn reserve(out: &mut RunOutput, cap: usize, outputs: Outputs) {
    if outputs == Outputs::Summary {
        return;
    }
    let full = outputs == Outputs::Full;
    let cap_full = if full { cap } else { 0 };
    out.time_s.reserve(cap);
    out.distance_m.reserve(cap);
    for d in &mut out.dofs {
        d.displacement.reserve(cap_full);
        d.velocity.reserve(cap_full);
        d.acceleration.reserve(cap);
    }
    for t in &mut out.tyres {
        for v in [
            &mut t.force_n,
            &mut t.damping_power_w,
            &mut t.damping_energy_j,
        ] {
            v.reserve(cap);
        }
        for v in [
            &mut t.deflection_m,
            &mut t.road_m,
            &mut t.road_effective_m,
            &mut t.road_work_j,
        ] {
            v.reserve(cap_full);
        }
        t.in_contact.reserve(cap);
    }
    for d in &mut out.dampers {
        d.power_w.reserve(cap);
        d.energy_j.reserve(cap);
        d.force_n.reserve(cap_full);
        d.velocity_mps.reserve(cap_full);
    }
    for s in &mut out.springs {
        s.force_n.reserve(cap_full);
        s.travel_m.reserve(cap);
    }
    let e = &mut out.energy;
    for v in [
        &mut e.kinetic_j,
        &mut e.potential_j,
        &mut e.dissipated_j,
        &mut e.work_j,
        &mut e.residual_j,
    ] {
        v.reserve(cap_full);
    }
}

#[cfg(test)]
mod tests {

    use super::*;
    use crate::road::Profile;
    use std::sync::Arc;

    #[test]
    fn a_simulation_holds_memory_for_the_series_it_stores() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/golden-car.toml");
        let mut pr = crate::preset::load(&path, &Default::default()).unwrap();
        let sim = Simulation::new(&pr.model, &Road::flat(), &pr.settings).unwrap();
        assert_eq!(pr.settings.outputs, Outputs::Full);
        let need = stored_bytes(&pr.model, &pr.settings);
        assert!(need > 0.0);
        assert_eq!(sim.claimed_memory_bytes(), need);
        pr.settings.outputs = Outputs::Summary;
        let lean = Simulation::new(&pr.model, &Road::flat(), &pr.settings).unwrap();
        assert_eq!(lean.claimed_memory_bytes(), 0.0);
    }

    #[test]
    fn a_state_that_is_not_a_vehicle_any_more_is_named() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("presets/truck-quarter-pavement.toml");
        let pr = crate::preset::load(&path, &Default::default()).unwrap();
        let sim = Simulation::new(&pr.model, &Road::flat(), &pr.settings).unwrap();
        let stepper = Stepper::new(&sim);
        let lay = stepper.eval.layout;
        let mut y = vec![0.0; lay.len()];
        y[..lay.n].copy_from_slice(&sim.equilibrium.q);
        assert_eq!(stepper.check(&y), None);
        // Huge but finite values are fine (their sum overflows: the slow
        // path finds nothing).
        let mut huge = y.clone();
        huge[lay.n] = 1.5e308;
        huge[lay.n + 1] = 1.5e308;
        assert_eq!(stepper.check(&huge), None);
        let dof = |i: usize| &pr.model.dofs[i].name;
        let (damper, tyre) = (&pr.model.dampers[0].name, &pr.model.tyres[0].name);
        let cases = [
            (
                lay.n + 1,
                format!("the velocity of {} is not finite", dof(1)),
            ),
            (0, format!("the displacement of {} is not finite", dof(0))),
            (
                lay.damper_energy(),
                format!("the energy dissipated in damper {damper} is not finite"),
            ),
            (
                lay.tyre_energy(),
                format!("the energy dissipated in tyre {tyre} is not finite"),
            ),
            (
                lay.road_work(),
                format!("the road's work on tyre {tyre} is not finite"),
            ),
        ];
        // Each value alone (the fast check must catch it), NaN and infinite.
        for (i, expected) in cases {
            for bad_value in [f64::NAN, f64::INFINITY] {
                let mut bad = y.clone();
                bad[i] = bad_value;
                assert_eq!(stepper.check(&bad), Some(expected.clone()));
            }
        }
        let mut far = y.clone();
        far[1] += 2.0 * EXPLOSION_BOUND;
        let why = stepper
            .check(&far)
            .expect("a DOF far from static is caught");
        assert!(
            why.contains(dof(1)) && why.contains("moved more than"),
            "{why}"
        );
    }

    #[test]
    fn tyres_a_whole_number_of_steps_apart_share_one_grid() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let heights: Vec<f64> = (0..4000).map(|_| rng.random_range(-0.01..0.01)).collect();
        let profile = Arc::new(Profile::new(-30.0, 0.05, heights));
        let track = |offset_m: f64| Track::Sampled {
            profile: profile.clone(),
            offset_m,
        };
        let set = RunSettings {
            speed_mps: 20.0,
            duration_s: 5.0,
            dt_s: 1e-3,
            ..Default::default()
        };
        // dx = 2 cm: front left, rear left 3.70 m behind, front right read
        // 2 m behind (a time shift), and a tyre 3.71 m behind (not a whole
        // number of steps: its own grid), and another profile.
        let other = Arc::new(Profile::new(-30.0, 0.05, vec![0.001; 4000]));
        let tracks = vec![
            track(0.0),
            track(0.0),
            track(-2.0),
            track(0.0),
            Track::Sampled {
                profile: other,
                offset_m: 0.0,
            },
        ];
        let lags = [0.0, 3.7, 0.0, 3.71, 0.0];
        let aligned = aligned_tracks(tracks.clone(), &lags, &set);
        let grid = |t: &InputTrack| match t {
            InputTrack::Aligned(a) => (a.points.clone(), a.start),
            InputTrack::Analytic(_) => panic!("sampled tracks are aligned"),
        };
        let (shared, _) = grid(&aligned[0]);
        for i in [1, 2] {
            assert!(Arc::ptr_eq(&grid(&aligned[i]).0, &shared), "tyre {i}");
        }
        for i in [3, 4] {
            assert!(!Arc::ptr_eq(&grid(&aligned[i]).0, &shared), "tyre {i}");
        }
        // Every tyre reads what its own grid would hold, at every step and
        // between steps.
        for (i, (t, lag)) in tracks.iter().zip(lags).enumerate() {
            let own = AlignedTrack::new(t, lag, &set);
            let InputTrack::Aligned(a) = &aligned[i] else {
                unreachable!()
            };
            for step in (0..5000).step_by(7) {
                let (p, q) = (a.segment(step), own.segment(step));
                for (x, y) in [p.0, p.1].iter().flatten().zip([q.0, q.1].iter().flatten()) {
                    assert!(
                        (x - y).abs() <= 1e-12 * (1.0 + y.abs()),
                        "tyre {i} step {step}"
                    );
                }
                let x = (step as f64 + 0.3) * 0.02 - lag;
                let (shared, own) = (a.eval(x), own.eval(x));
                let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + y.abs());
                assert!(close(shared.0, own.0) && close(shared.1, own.1), "tyre {i}");
            }
        }
    }

    /// Four tyres' road inputs read in lanes are the inputs read tyre by
    /// tyre, bit for bit: the full truck's four (one shared grid at four
    /// offsets) and a fifth beside them (read alone), for RK4 (one inner
    /// point) and Bogacki–Shampine (two), at every step of the run and past
    /// its end (where the grids clamp and the lanes step aside).
    #[test]
    fn road_inputs_in_lanes_are_the_tyre_by_tyre_inputs() {
        if !crate::model::eval::has_avx() {
            eprintln!("this processor has no AVX: the lanes are not used");
            return;
        }
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
        for integrator in ["rk4", "bs3"] {
            let overrides = crate::preset::Overrides {
                set: vec![
                    "run.duration_s=2".into(),
                    format!("run.integrator={integrator}"),
                ],
                ..Default::default()
            };
            let preset = crate::preset::load(&path, &overrides).unwrap();
            let road = crate::run::build_road(&preset).unwrap();
            let mut model = preset.model.clone();
            let mut fifth = model.tyres[0].clone();
            fifth.name = "fifth".into();
            fifth.lag_m = 1.234;
            model.tyres.push(fifth);
            let sim = Simulation::new(&model, &road, &preset.settings).unwrap();
            let mut lanes = Stepper::new(&sim);
            let mut scalar = Stepper::new(&sim);
            assert_eq!(
                lanes.input_lanes.len(),
                1,
                "tyres 0..4 in lanes, the fifth alone"
            );
            scalar.input_lanes.clear();
            let bits = |s: &Stepper| {
                s.step_inputs
                    .iter()
                    .flat_map(|i| [i.height_m.to_bits(), i.rate_mps.to_bits()])
                    .collect::<Vec<_>>()
            };
            let steps = preset.settings.steps();
            let mut read_in_lanes = 0;
            for step in 0..steps + 12 {
                lanes.fill_step_inputs(step);
                scalar.fill_step_inputs(step);
                assert_eq!(bits(&lanes), bits(&scalar), "{integrator}, step {step}");
                read_in_lanes += usize::from(lanes.input_lanes[0].reads(step + GRID_LEAD));
            }
            assert!(
                read_in_lanes >= steps,
                "{integrator}: {read_in_lanes} of {steps} steps in lanes"
            );
            assert!(read_in_lanes < steps + 12, "past the end the grids clamp");
        }
    }
}
