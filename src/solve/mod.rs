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
pub mod output;

pub use integrator::Integrator;
pub use output::RunOutput;

use crate::model::Model;
use crate::model::eval::{Evaluator, Probe, TyreInput};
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
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            speed_mps: 20.0,
            duration_s: 10.0,
            dt_s: 1e-3,
            integrator: Integrator::Rk4,
            output_every: 1,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(transparent)]
    Statics(#[from] StaticsError),
    #[error(
        "the solution became unstable at t = {t_s:.4} s ({reason}); state: {state}.\n  likely cause: {likely}\n  the {kept} samples simulated before that are kept"
    )]
    Unstable {
        t_s: f64,
        reason: String,
        state: String,
        likely: String,
        kept: usize,
        partial: Box<RunOutput>,
    },
}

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
    /// |λ|max of the linearised model, rad/s, and the name of the DOF that dominates it.
    stiffest: (f64, String),
}

impl Simulation {
    pub fn new(model: &Model, road: &Road, settings: &RunSettings) -> Result<Self, SolveError> {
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
        let tyre_tracks: Vec<InputTrack> = model
            .tyres
            .iter()
            .zip(tyre_tracks)
            .map(|(t, tr)| match tr {
                Track::Flat => InputTrack::Analytic(Track::Flat),
                other => InputTrack::Aligned(AlignedTrack::new(&other, t.lag_m, settings)),
            })
            .collect();
        let inputs0: Vec<TyreInput> = model
            .tyres
            .iter()
            .zip(&tyre_tracks)
            .map(|(t, tr)| TyreInput {
                height_m: tr.eval(-t.lag_m).0,
                rate_mps: 0.0,
            })
            .collect();
        let equilibrium = statics::equilibrium(&mut model, &inputs0)?;
        let lin = linearise(&model, &equilibrium, 0.1);
        let rate = lin.stiffest_rate();
        let (omegas, shapes) = lin.undamped_modes();
        let dominant = if omegas.is_empty() {
            String::new()
        } else {
            let col = shapes.column(omegas.len() - 1);
            let (i, _) = col.iter().enumerate().fold((0, 0.0), |acc, (i, v)| {
                if v.abs() > acc.1 { (i, v.abs()) } else { acc }
            });
            format!(
                "{} at {:.1} Hz",
                model.dofs[i].name,
                omegas[omegas.len() - 1] / std::f64::consts::TAU
            )
        };
        Ok(Simulation {
            model,
            equilibrium,
            settings: settings.clone(),
            tyre_tracks,
            raw_tracks,
            stiffest: (rate, dominant),
        })
    }

    /// Largest stable step (s) for the chosen integrator, from the stiffest mode.
    pub fn max_stable_dt(&self) -> f64 {
        self.settings.integrator.stability_limit() / self.stiffest.0.max(1e-12)
    }

    /// Run to the end. On instability the error carries what was simulated.
    pub fn run(&self) -> Result<RunOutput, SolveError> {
        Stepper::new(self).run()
    }
}

/// What one tyre rolls over, as the stepper reads it.
enum InputTrack {
    Analytic(Track),
    Aligned(AlignedTrack),
}

impl InputTrack {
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
    heights: Vec<f64>,
    slopes: Vec<f64>,
}

impl AlignedTrack {
    fn new(track: &Track, lag_m: f64, set: &RunSettings) -> Self {
        let dx = set.speed_mps * set.dt_s;
        let x0 = -lag_m - 2.0 * dx;
        let n = (set.duration_s / set.dt_s).ceil() as usize + 6;
        let (heights, slopes) = (0..n).map(|k| track.eval(x0 + k as f64 * dx)).unzip();
        AlignedTrack {
            x0,
            dx,
            inv_dx: 1.0 / dx,
            heights,
            slopes,
        }
    }

    #[inline]
    fn eval(&self, x: f64) -> (f64, f64) {
        let s = (x - self.x0) * self.inv_dx;
        let last = self.heights.len() - 1;
        if s <= 0.0 {
            return (self.heights[0], self.slopes[0]);
        }
        // Round to the nearest grid point when within rounding of it, so
        // that a step boundary never falls into the previous segment.
        let mut i = s.floor() as usize;
        let mut t = s - i as f64;
        if t > 1.0 - 1e-9 {
            i += 1;
            t = 0.0;
        }
        if i >= last {
            return (self.heights[last], self.slopes[last]);
        }
        let (p0, p1) = (self.heights[i], self.heights[i + 1]);
        let (m0, m1) = (self.slopes[i] * self.dx, self.slopes[i + 1] * self.dx);
        let t2 = t * t;
        let t3 = t2 * t;
        let h = (2.0 * t3 - 3.0 * t2 + 1.0) * p0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * p1
            + (t3 - t2) * m1;
        let d = (6.0 * t2 - 6.0 * t) * p0
            + (3.0 * t2 - 4.0 * t + 1.0) * m0
            + (-6.0 * t2 + 6.0 * t) * p1
            + (3.0 * t2 - 2.0 * t) * m1;
        (h, d * self.inv_dx)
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

struct Stepper<'s> {
    sim: &'s Simulation,
    eval: Evaluator<'s>,
    k: Vec<Vec<f64>>,
    stage: Vec<f64>,
    inputs: Vec<TyreInput>,
    /// Time at which `inputs` were read (NaN: never).
    inputs_time: f64,
    /// Each tyre's distance behind the leading axle, m.
    lags: Vec<f64>,
    contact: Vec<bool>,
}

impl<'s> Stepper<'s> {
    fn new(sim: &'s Simulation) -> Self {
        let eval = Evaluator::new(&sim.model);
        let len = eval.layout.len();
        let stages = sim.settings.integrator.tableau().stages();
        let nt = sim.model.tyres.len();
        Stepper {
            sim,
            eval,
            k: vec![vec![0.0; len]; stages],
            stage: vec![0.0; len],
            inputs: vec![TyreInput::default(); nt],
            inputs_time: f64::NAN,
            lags: sim.model.tyres.iter().map(|t| t.lag_m).collect(),
            contact: vec![true; nt],
        }
    }

    #[inline]
    fn set_inputs(&mut self, t: f64) {
        // The end of one step is the start of the next: don't read the road twice.
        if t == self.inputs_time {
            return;
        }
        self.inputs_time = t;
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

    /// One RK step of size h from (t, y) into `out`, with the contact modes
    /// fixed. If `k1_ready`, `self.k[0]` already holds f(t, y).
    fn rk_step(&mut self, t: f64, y: &[f64], h: f64, out: &mut [f64], k1_ready: bool) {
        let tab = self.sim.settings.integrator.tableau();
        for s in 0..tab.stages() {
            if s == 0 && k1_ready {
                continue;
            }
            self.stage.copy_from_slice(y);
            for (j, &a) in tab.a[s].iter().enumerate() {
                if a != 0.0 {
                    let ha = h * a;
                    for (st, kj) in self.stage.iter_mut().zip(&self.k[j]) {
                        *st += ha * kj;
                    }
                }
            }
            self.set_inputs(t + tab.c[s] * h);
            let (ks, rest) = self.k.split_at_mut(s);
            let _ = ks;
            self.eval
                .rhs(&self.stage, &self.inputs, &self.contact, &mut rest[0], None);
        }
        out.copy_from_slice(y);
        for (s, &b) in tab.b.iter().enumerate() {
            let hb = h * b;
            for (o, ks) in out.iter_mut().zip(&self.k[s]) {
                *o += hb * ks;
            }
        }
    }

    /// The first tyre whose mode disagrees with its force at (t, y).
    fn inconsistent(&mut self, t: f64, y: &[f64]) -> Option<(usize, f64)> {
        self.set_inputs(t);
        let mut worst = None;
        for i in 0..self.contact.len() {
            let g = self.eval.contact_function(i, y, self.inputs[i]);
            if (self.contact[i] && g < 0.0) || (!self.contact[i] && g > 0.0) {
                worst = Some((i, g));
                break;
            }
        }
        worst
    }

    fn run(mut self) -> Result<RunOutput, SolveError> {
        let sim = self.sim;
        let set = &sim.settings;
        let lay = self.eval.layout;
        let n = lay.n;
        let steps = (set.duration_s / set.dt_s).round() as usize;
        let every = set.output_every.max(1);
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
        let cap = steps / every + 1;
        reserve(&mut out, cap);

        let mut y = vec![0.0; lay.len()];
        y[..n].copy_from_slice(&sim.equilibrium.q);
        let mut y_new = y.clone();
        let mut yc = y.clone();
        let mut probe = Probe::for_model(&sim.model);
        self.set_inputs(0.0);
        let e0 = self.eval.energies(&y, &self.inputs);
        for i in 0..self.contact.len() {
            self.contact[i] = self.eval.contact_function(i, &y, self.inputs[i]) > 0.0;
        }
        let h = set.dt_s;
        let bound = 1e3; // |q| beyond this (m or rad) is an explosion, not a vehicle
        for step in 0..=steps {
            let t = step as f64 * h;
            // k1 = f(t, y), recorded when this is an output sample.
            self.set_inputs(t);
            let record = step % every == 0;
            {
                let (k1, _) = self.k.split_at_mut(1);
                self.eval.rhs(
                    &y,
                    &self.inputs,
                    &self.contact,
                    &mut k1[0],
                    if record { Some(&mut probe) } else { None },
                );
            }
            if record {
                let (ke, pe) = self.eval.energies(&y, &self.inputs);
                self.push_sample(&mut out, t, &y, &probe, ke, pe, e0, &spring_static);
            }
            if step == steps {
                break;
            }
            // Step to t + h, cutting it at contact switches.
            let mut t_local = t;
            let mut remaining = h;
            let mut k1_ready = true;
            for _event in 0..16 {
                yc.copy_from_slice(&y);
                self.rk_step(t_local, &yc, remaining, &mut y_new, k1_ready);
                // Without events so far the step ends exactly on the grid.
                let t_end = if t_local == t {
                    (step + 1) as f64 * h
                } else {
                    t_local + remaining
                };
                let Some((tyre, _)) = self.inconsistent(t_end, &y_new) else {
                    std::mem::swap(&mut y, &mut y_new);
                    remaining = 0.0;
                    break;
                };
                // Illinois on g(h') for this tyre; keep the bracket end where
                // the mode has switched.
                let mut a = 0.0;
                let mut b = remaining;
                self.set_inputs(t_local);
                let mut ga = self.eval.contact_function(tyre, &yc, self.inputs[tyre]);
                self.set_inputs(t_local + b);
                let mut gb = self.eval.contact_function(tyre, &y_new, self.inputs[tyre]);
                let mut side = 0;
                let mut y_b = y_new.clone();
                for _ in 0..60 {
                    if b - a <= 1e-13 * h.max(1e-300) * 1e3 {
                        break;
                    }
                    let m = if ga != gb {
                        (a * gb - b * ga) / (gb - ga)
                    } else {
                        0.5 * (a + b)
                    };
                    let m = m.clamp(a + 0.01 * (b - a), b - 0.01 * (b - a));
                    self.recompute_k1(t_local, &yc);
                    self.rk_step(t_local, &yc, m, &mut y_new, true);
                    self.set_inputs(t_local + m);
                    let gm = self.eval.contact_function(tyre, &y_new, self.inputs[tyre]);
                    let switched = if self.contact[tyre] {
                        gm < 0.0
                    } else {
                        gm > 0.0
                    };
                    if switched {
                        b = m;
                        gb = gm;
                        y_b.copy_from_slice(&y_new);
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
                y.copy_from_slice(&y_b);
                self.contact[tyre] = !self.contact[tyre];
                t_local += b;
                remaining -= b;
                if remaining <= 1e-15 * h {
                    remaining = 0.0;
                    break;
                }
                yc.copy_from_slice(&y);
                self.recompute_k1(t_local, &yc);
                k1_ready = true;
            }
            if remaining > 0.0 {
                // Too many switches in one step (chattering): finish plainly.
                yc.copy_from_slice(&y);
                self.recompute_k1(t_local, &yc);
                self.rk_step(t_local, &yc, remaining, &mut y_new, true);
                std::mem::swap(&mut y, &mut y_new);
            }
            // Keep modes consistent with the new state (touchdown/lift-off
            // exactly at the grid point).
            if let Some(reason) = self.check(&y, bound) {
                let tn = t + h;
                let state = (0..n)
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
                let likely = if h > dt_max {
                    format!(
                        "step dt = {h} s too large for the stiffest mode ({}); {} is stable for dt < {:.3e} s",
                        sim.stiffest.1,
                        set.integrator.name(),
                        dt_max
                    )
                } else {
                    format!(
                        "dt = {h} s is within the linear stability limit ({dt_max:.3e} s for {}); check the road input (steep or discontinuous) and nonlinear elements (very stiff stops)",
                        set.integrator.name()
                    )
                };
                let kept = out.len();
                return Err(SolveError::Unstable {
                    t_s: tn,
                    reason,
                    state,
                    likely,
                    kept,
                    partial: Box::new(out),
                });
            }
        }
        Ok(out)
    }

    fn recompute_k1(&mut self, t: f64, y: &[f64]) {
        self.set_inputs(t);
        let (k1, _) = self.k.split_at_mut(1);
        self.eval
            .rhs(y, &self.inputs, &self.contact, &mut k1[0], None);
    }

    fn check(&self, y: &[f64], bound: f64) -> Option<String> {
        let n = self.eval.layout.n;
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            let what = if i < n {
                self.sim.model.dofs[i].name.clone()
            } else {
                "an energy accumulator".into()
            };
            return Some(format!("{what} is not finite"));
        }
        if let Some(i) = (0..n).find(|&i| (y[i] - self.sim.equilibrium.q[i]).abs() > bound) {
            return Some(format!(
                "{} left ±{bound} from static",
                self.sim.model.dofs[i].name
            ));
        }
        None
    }

    #[allow(clippy::too_many_arguments)]
    fn push_sample(
        &self,
        out: &mut RunOutput,
        t: f64,
        y: &[f64],
        probe: &Probe,
        ke: f64,
        pe: f64,
        e0: (f64, f64),
        spring_static: &[f64],
    ) {
        let sim = self.sim;
        let lay = self.eval.layout;
        let n = lay.n;
        let dy = &self.k[0];
        out.time_s.push(t);
        let x = sim.settings.speed_mps * t;
        out.distance_m.push(x);
        for (i, d) in out.dofs.iter_mut().enumerate() {
            d.displacement.push(y[i] - sim.equilibrium.q[i]);
            d.velocity.push(y[n + i]);
            d.acceleration.push(dy[n + i]);
        }
        let mut dissipated = 0.0;
        let mut work = 0.0;
        for (i, ts) in out.tyres.iter_mut().enumerate() {
            ts.force_n.push(probe.tyre_force_n[i]);
            ts.deflection_m.push(probe.tyre_compression_m[i]);
            ts.in_contact.push(probe.tyre_force_n[i] > 0.0);
            let tyre = &sim.model.tyres[i];
            // Without enveloping the effective road is the road.
            let raw = if tyre.envelope.is_some() {
                sim.raw_tracks[i].eval(x - tyre.lag_m).0
            } else {
                self.inputs[i].height_m
            };
            ts.road_m.push(raw);
            ts.road_effective_m.push(self.inputs[i].height_m);
            ts.damping_power_w.push(probe.tyre_power_w[i]);
            let e = y[lay.tyre_energy() + i];
            let w = y[lay.road_work() + i];
            ts.damping_energy_j.push(e);
            ts.road_work_j.push(w);
            dissipated += e;
            work += w;
        }
        for (i, ds) in out.dampers.iter_mut().enumerate() {
            ds.force_n.push(probe.damper_force_n[i]);
            ds.velocity_mps.push(probe.damper_velocity_mps[i]);
            ds.power_w.push(probe.damper_power_w[i]);
            let e = y[lay.damper_energy() + i];
            ds.energy_j.push(e);
            dissipated += e;
        }
        for (i, ss) in out.springs.iter_mut().enumerate() {
            ss.force_n.push(probe.spring_force_n[i]);
            ss.travel_m
                .push(probe.spring_extension_m[i] - spring_static[i]);
        }
        let en = &mut out.energy;
        let (kinetic, potential) = (ke - e0.0, pe - e0.1);
        en.kinetic_j.push(kinetic);
        en.potential_j.push(potential);
        en.dissipated_j.push(dissipated);
        en.work_j.push(work);
        en.residual_j.push(kinetic + potential + dissipated - work);
    }
}

fn reserve(out: &mut RunOutput, cap: usize) {
    out.time_s.reserve(cap);
    out.distance_m.reserve(cap);
    for d in &mut out.dofs {
        d.displacement.reserve(cap);
        d.velocity.reserve(cap);
        d.acceleration.reserve(cap);
    }
    for t in &mut out.tyres {
        for v in [
            &mut t.force_n,
            &mut t.deflection_m,
            &mut t.road_m,
            &mut t.road_effective_m,
            &mut t.damping_power_w,
            &mut t.damping_energy_j,
            &mut t.road_work_j,
        ] {
            v.reserve(cap);
        }
        t.in_contact.reserve(cap);
    }
    for d in &mut out.dampers {
        for v in [
            &mut d.force_n,
            &mut d.velocity_mps,
            &mut d.power_w,
            &mut d.energy_j,
        ] {
            v.reserve(cap);
        }
    }
}
