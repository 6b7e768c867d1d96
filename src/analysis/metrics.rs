//! The `metrics` of a run (MODELS 4): road damage per tyre and axle, energy
//! per damper with rolling-resistance contributions, and ISO 2631-1 comfort
//! per body. Computed over the metric window; the comfort weighting (Wk)
//! runs from the run's start, through the samples before the window, and
//! only its statistics are of the window's samples (the MTVV's 1 s running
//! RMS at the window's start integrates the second before it).

use serde::Serialize;

use super::comfort::{
    ComfortAccumulator, ComfortPair, ComfortStats, Weighting, comfort_stats_after,
};
use super::damage::{self, AggregateStream, PeakCounter, TyreForceAccumulator, TyreForceStats};
use crate::model::BodyRole;
use crate::road::Side;
use crate::solve::{Sample, SampleSink, Simulation};

/// The aggregate force's grid spacing: one sample's travel, but no finer
/// than this, m.
const AGGREGATE_MIN_SPACING_M: f64 = 0.01;

/// Levels (× static load) at which Sun's peak exceedance is reported.
pub const EXCEEDANCE_LEVELS: [f64; 3] = [1.2, 1.5, 2.0];

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TyreDamage {
    pub name: String,
    pub static_n: f64,
    pub rms_dynamic_n: f64,
    pub dlc: f64,
    pub contact_losses: usize,
    pub contact_loss_time_s: f64,
    /// Mean of (F / 40 kN)^4 — a wheel is half a standard 80 kN axle.
    pub damage_ratio: f64,
    pub exceedance: Vec<Exceedance>,
    /// All statistics of the force in the window (the run summary reads them).
    #[serde(skip)]
    pub force: TyreForceStats,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Exceedance {
    pub level_ratio: f64,
    pub empirical: f64,
    pub rayleigh: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AxleDamage {
    pub axle: String,
    pub static_n: f64,
    pub dlc: f64,
    /// Equivalent standard (80 kN) axle loads per passage, (P/80 kN)^4 averaged.
    pub esal: f64,
    /// ESAL of the static load.
    pub esal_static: f64,
    /// esal / esal_static = E[(P/P0)^4].
    pub damage_ratio: f64,
    /// The model is one side of the vehicle (quarter and half cars, bus
    /// corners: no tyre on a right track), so the axle is its wheel
    /// station doubled, the other side taken alike: `static_n` and `esal`
    /// are of both; `dlc` and `damage_ratio` are the station's.
    pub one_side_doubled: bool,
}

/// Cebon's aggregate force along one wheel path: at each point of the
/// path, A = Σ P⁴ over the axles' wheel loads there (the tyres of one
/// axle on that side together), as ratios to its static value.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Aggregate {
    /// `left` or `right`.
    pub wheel_path: String,
    /// 95th percentile of A along the path over its static value (a ratio of
    /// fourth powers: its fourth root is the equivalent force ratio).
    pub p95_ratio: f64,
    pub max_ratio: f64,
    pub mean_ratio: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DamageMetrics {
    pub tyres: Vec<TyreDamage>,
    pub axles: Vec<AxleDamage>,
    /// The whole vehicle's ESAL per passage: the sum of the axles' `esal`
    /// (80 kN standard axles).
    pub esal_total: f64,
    /// The sum of the axles' `esal_static`.
    pub esal_static_total: f64,
    /// Cebon's aggregate fourth-power force, per wheel path that several
    /// axles load (empty for a single axle).
    pub aggregate_force: Vec<Aggregate>,
    /// The load each pavement mass passes to the subgrade under it.
    pub pavement: Vec<PavementLoad>,
}

/// What the subgrade under a pavement mass carries: the force its springs
/// and dampers to the ground exert, `m_p (z̈_p + g) + Σ F_tyre` (the tyres
/// standing on it), over the window.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PavementLoad {
    /// The pavement body.
    pub name: String,
    /// At rest: the pavement's weight and the static loads of its tyres, N.
    pub static_n: f64,
    pub rms_dynamic_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// `rms_dynamic_n / static_n`: of its own static load, which holds
    /// the pavement mass's weight as well as the tyres' loads.
    pub dlc: f64,
    /// The static loads of the tyres standing on it, N.
    pub tyre_static_n: f64,
    /// `rms_dynamic_n / tyre_static_n`: the dynamic load per unit of the
    /// wheel load, the figure to set beside the tyres' DLC.
    pub rms_dynamic_per_tyre_static: f64,
    /// The tyres' DLC (of their summed force), for comparison.
    pub tyre_dlc: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EnergyItem {
    pub name: String,
    /// `suspension`, `cabin`, `pavement`, `tyre`.
    pub kind: String,
    pub energy_j: f64,
    pub mean_power_w: f64,
    pub rms_power_w: f64,
    pub kwh_per_km: f64,
    /// Share of the rolling-resistance coefficient: E / (m g d).
    pub c_r: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EnergyMetrics {
    pub items: Vec<EnergyItem>,
    pub dissipated_j: f64,
    pub kwh_per_km: f64,
    /// Σ over suspension and cabin dampers of E / (m g d).
    pub c_r_damp: f64,
    /// Σ over tyre damping of E / (m g d).
    pub c_r_tyre: f64,
    pub distance_m: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BodyComfort {
    pub name: String,
    pub rms_mps2: f64,
    /// ISO 2631-1 Wk-weighted RMS a_w, m/s².
    pub weighted_rms_mps2: f64,
    pub vdv_mps175: f64,
    pub crest_factor: f64,
    pub mtvv_mps2: f64,
    pub label: String,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Metrics {
    pub damage: DamageMetrics,
    pub energy: EnergyMetrics,
    pub comfort: Vec<BodyComfort>,
    /// Each body's accelerations, in model order (the run summary reads them).
    #[serde(skip)]
    pub bodies: Vec<BodyAccel>,
}

/// A seat: a point on a body (x forward, y left, in the vehicle frame, m)
/// whose vertical acceleration includes the body's pitch and roll.
#[derive(Debug, Clone, PartialEq)]
pub struct Seat {
    pub body: usize,
    pub x_m: f64,
    pub y_m: f64,
}

/// Acceleration statistics of one body over the metric window (the run
/// summary reads them).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyAccel {
    /// RMS of the heave acceleration, m/s².
    pub rms_heave_mps2: f64,
    /// Largest |heave acceleration|, m/s².
    pub max_abs_heave_mps2: f64,
    pub rms_pitch_radps2: Option<f64>,
    pub rms_roll_radps2: Option<f64>,
}

/// The metrics of a run sample by sample, fed by the solver at every step
/// ([`Simulation::run_reduced`]) whatever the run stores: every output mode
/// and every `run.output_every` give the same numbers.
pub struct MetricsReducer {
    from_s: f64,
    to_s: f64,
    dt_s: f64,
    speed_mps: f64,
    weight_n: f64,
    /// Time of the first and the last sample in the window, s.
    first_s: Option<f64>,
    last_s: f64,
    tyres: Vec<TyreReduction>,
    /// No tyre runs on a right track: each axle is one side's ([`AxleDamage::one_side_doubled`]).
    one_side: bool,
    /// The first four tyres' force sums side by side (where the processor
    /// has AVX); their own accumulators take the sums at the finish.
    tyre_lanes: Option<damage::TyreForceLanes>,
    axles: Vec<AxleReduction>,
    /// Cebon's aggregate force along each wheel path that several axles
    /// load.
    aggregate: Vec<WheelPathReduction>,
    pavement: Vec<PavementReduction>,
    /// Dampers (the first `n_dampers`), then the tyres' damping.
    energies: Vec<EnergyReduction>,
    n_dampers: usize,
    comfort: Vec<ComfortReduction>,
    comfort_weighting: ComfortWeighting,
    /// The comfort channels' accelerations at one sample (scratch).
    comfort_values: Vec<f64>,
    bodies: Vec<BodyReduction>,
    /// Per DOF: Σ a² and max |a| of its acceleration over the window's
    /// samples (the bodies' figures read their DOFs').
    dofs: DofReduction,
}

struct DofReduction {
    samples: usize,
    sum_sq: Vec<f64>,
    max_abs: Vec<f64>,
}

struct TyreReduction {
    name: String,
    static_n: f64,
    force: TyreForceAccumulator,
    peaks: PeakCounter,
}

/// One wheel path's aggregate force: the axles' wheel loads on it, each
/// the sum of that axle's tyres on this side.
struct WheelPathReduction {
    side: &'static str,
    /// Per axle, its tyres on this side.
    stations: Vec<Vec<usize>>,
    static_n: Vec<f64>,
    stream: AggregateStream,
    /// The stations' loads of one sample (scratch).
    loads: Vec<f64>,
}

struct PavementReduction {
    name: String,
    heave: usize,
    weight_n: f64,
    mass_kg: f64,
    tyres: Vec<usize>,
    static_n: f64,
    tyre_static_n: f64,
    samples: usize,
    sum_dyn_sq: f64,
    tyre_sum_dyn_sq: f64,
    min_n: f64,
    max_n: f64,
}

impl PavementReduction {
    fn push(&mut self, acc: &[f64], tyre_force_n: &[f64]) {
        let on_it: f64 = self.tyres.iter().map(|&i| tyre_force_n[i]).sum();
        let f = self.mass_kg * acc[self.heave] + self.weight_n + on_it;
        self.samples += 1;
        self.sum_dyn_sq += (f - self.static_n) * (f - self.static_n);
        let tyre_dyn = on_it - self.tyre_static_n;
        self.tyre_sum_dyn_sq += tyre_dyn * tyre_dyn;
        self.min_n = self.min_n.min(f);
        self.max_n = self.max_n.max(f);
    }

    fn finish(&self) -> PavementLoad {
        let n = self.samples.max(1) as f64;
        let rms = (self.sum_dyn_sq / n).sqrt();
        let tyre_rms = (self.tyre_sum_dyn_sq / n).sqrt();
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        PavementLoad {
            name: self.name.clone(),
            static_n: self.static_n,
            rms_dynamic_n: rms,
            min_n: if self.samples == 0 { 0.0 } else { self.min_n },
            max_n: if self.samples == 0 { 0.0 } else { self.max_n },
            dlc: ratio(rms, self.static_n),
            tyre_static_n: self.tyre_static_n,
            rms_dynamic_per_tyre_static: ratio(rms, self.tyre_static_n),
            tyre_dlc: ratio(tyre_rms, self.tyre_static_n),
        }
    }
}

struct AxleReduction {
    name: String,
    tyres: Vec<usize>,
    static_n: f64,
    lag_m: f64,
    /// Sums of the axle load (axles of several tyres: a one-tyre axle's
    /// are its tyre's).
    samples: usize,
    sum_esal: f64,
    sum_dyn_sq: f64,
}

struct EnergyReduction {
    name: String,
    kind: String,
    first_j: f64,
    last_j: f64,
    samples: usize,
    sum_power_sq: f64,
}

impl EnergyReduction {
    /// One sample: power `p` (W) and energy `e` (J) so far.
    #[inline(always)]
    fn push(&mut self, p: f64, e: f64, first: bool) {
        if first {
            self.first_j = e;
        }
        self.last_j = e;
        self.samples += 1;
        self.sum_power_sq += p * p;
    }
}

struct ComfortReduction {
    name: String,
    heave: usize,
    pitch: Option<usize>,
    roll: Option<usize>,
    /// The seat's offset from the body's CG (m), none at the CG.
    offset_m: Option<(f64, f64)>,
}

/// The comfort channels' weighting: streaming at the usual rates (the
/// channels two by two, an odd one alone); below 250 Hz the
/// frequency-domain weighting needs the whole records. Either way the
/// weighting runs from the run's start and the statistics are of the
/// window's samples: those before it only pass through the weighting
/// ([`ComfortWeighting::warm`]).
enum ComfortWeighting {
    Streaming {
        pairs: Vec<ComfortPair>,
        odd: Option<Box<ComfortAccumulator>>,
    },
    Record {
        /// Each channel from the run's start.
        records: Vec<Vec<f64>>,
        /// How many samples of each record are before the window.
        lead_in: usize,
    },
}

impl ComfortWeighting {
    fn new(channels: usize, fs_hz: f64) -> Self {
        match ComfortAccumulator::new(Weighting::Wk, fs_hz) {
            Some(one) => ComfortWeighting::Streaming {
                pairs: (0..channels / 2).map(|_| ComfortPair::like(&one)).collect(),
                odd: (channels % 2 == 1).then(|| Box::new(one)),
            },
            None => ComfortWeighting::Record {
                records: vec![Vec::new(); channels],
                lead_in: 0,
            },
        }
    }

    /// One sample of every channel before the window: weighted, not
    /// counted.
    fn warm(&mut self, a: &[f64]) {
        match self {
            ComfortWeighting::Streaming { pairs, odd } => {
                for (pair, a) in pairs.iter_mut().zip(a.chunks_exact(2)) {
                    pair.warm([a[0], a[1]]);
                }
                if let (Some(one), Some(&a)) = (odd, a.last()) {
                    one.warm(a);
                }
            }
            ComfortWeighting::Record { records, lead_in } => {
                for (r, &a) in records.iter_mut().zip(a) {
                    r.push(a);
                }
                *lead_in += 1;
            }
        }
    }

    /// One sample of every channel.
    #[inline(always)]
    fn push(&mut self, a: &[f64]) {
        match self {
            ComfortWeighting::Streaming { pairs, odd } => {
                for (pair, a) in pairs.iter_mut().zip(a.chunks_exact(2)) {
                    pair.push([a[0], a[1]]);
                }
                if let (Some(one), Some(&a)) = (odd, a.last()) {
                    one.push(a);
                }
            }
            ComfortWeighting::Record { records, .. } => {
                for (r, &a) in records.iter_mut().zip(a) {
                    r.push(a);
                }
            }
        }
    }

    /// Each channel's statistics, in order.
    fn finish(self, fs_hz: f64) -> Vec<ComfortStats> {
        match self {
            ComfortWeighting::Streaming { pairs, odd } => pairs
                .iter()
                .flat_map(|p| p.finish())
                .chain(odd.map(|one| one.finish()))
                .collect(),
            ComfortWeighting::Record { records, lead_in } => records
                .iter()
                .map(|a| comfort_stats_after(a, lead_in, fs_hz, Weighting::Wk))
                .collect(),
        }
    }
}

struct BodyReduction {
    heave: usize,
    pitch: Option<usize>,
    roll: Option<usize>,
}

impl MetricsReducer {
    /// For the run `sim` over the window `window_s` (the whole run when
    /// `None`), with comfort also at `seat`.
    pub fn new(sim: &Simulation, window_s: Option<(f64, f64)>, seat: Option<&Seat>) -> Self {
        let model = &sim.model;
        let (from_s, to_s) = window_s.unwrap_or((0.0, sim.end_s()));
        let dt_s = sim.settings.dt_s;
        let fs = 1.0 / dt_s;
        let loads = &sim.equilibrium.tyre_loads_n;
        let tyres: Vec<TyreReduction> = model
            .tyres
            .iter()
            .zip(loads)
            .map(|(t, &static_n)| TyreReduction {
                name: t.name.clone(),
                static_n,
                force: TyreForceAccumulator::new(static_n, dt_s),
                peaks: PeakCounter::new(static_n, &EXCEEDANCE_LEVELS),
            })
            .collect();
        // Axles in order of appearance.
        let mut axles: Vec<AxleReduction> = Vec::new();
        for (i, t) in model.tyres.iter().enumerate() {
            match axles.iter_mut().find(|a| a.name == t.axle) {
                Some(a) => {
                    a.tyres.push(i);
                    a.static_n += loads[i];
                }
                None => axles.push(AxleReduction {
                    name: t.axle.clone(),
                    tyres: vec![i],
                    static_n: loads[i],
                    lag_m: t.lag_m,
                    samples: 0,
                    sum_esal: 0.0,
                    sum_dyn_sq: 0.0,
                }),
            }
        }
        // The aggregate force's grid has about one point per sample of the
        // window (as far as the run goes: a user's window may reach far
        // beyond it), reserved at once: a long run's are megabytes, and
        // growing them would copy and fault pages in again and again.
        let (from, to) = (from_s.max(0.0), to_s.min(sim.end_s()));
        let samples = if to >= from {
            (((to - from) / dt_s).floor() as usize).saturating_add(2)
        } else {
            0
        };
        // Pavement damage is local: each wheel path gets its own aggregate,
        // from the loads its wheels put on it (not the axles' totals).
        let aggregate = [(Side::Left, "left"), (Side::Right, "right")]
            .into_iter()
            .filter_map(|(side, name)| {
                let on_path: Vec<(&AxleReduction, Vec<usize>)> = axles
                    .iter()
                    .map(|a| {
                        let tyres = a.tyres.iter().copied();
                        (a, tyres.filter(|&i| model.tyres[i].side == side).collect())
                    })
                    .filter(|(_, t): &(_, Vec<usize>)| !t.is_empty())
                    .collect();
                if on_path.len() < 2 {
                    return None;
                }
                let lags: Vec<f64> = on_path.iter().map(|(a, _)| a.lag_m).collect();
                let dx = (sim.settings.speed_mps * dt_s).max(AGGREGATE_MIN_SPACING_M);
                let points = (samples as f64 * (sim.settings.speed_mps * dt_s) / dx) as usize + 2;
                Some(WheelPathReduction {
                    side: name,
                    static_n: on_path
                        .iter()
                        .map(|(_, t)| t.iter().map(|&i| loads[i]).sum())
                        .collect(),
                    stations: on_path.into_iter().map(|(_, t)| t).collect(),
                    stream: AggregateStream::new(&lags, dx, 4.0, points),
                    loads: vec![0.0; lags.len()],
                })
            })
            .collect();
        let pavement = model
            .bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| b.role == BodyRole::Pavement)
            .map(|(k, b)| {
                let tyres: Vec<usize> = (0..model.tyres.len())
                    .filter(|&i| model.tyres[i].pavement.as_ref().and_then(|a| a.body) == Some(k))
                    .collect();
                let tyre_static_n: f64 = tyres.iter().map(|&i| loads[i]).sum();
                let weight_n = b.mass_kg * model.gravity_mps2;
                PavementReduction {
                    name: b.name.clone(),
                    heave: b.heave,
                    weight_n,
                    mass_kg: b.mass_kg,
                    static_n: weight_n + tyre_static_n,
                    tyre_static_n,
                    tyres,
                    samples: 0,
                    sum_dyn_sq: 0.0,
                    tyre_sum_dyn_sq: 0.0,
                    min_n: f64::INFINITY,
                    max_n: f64::NEG_INFINITY,
                }
            })
            .collect();
        let energy = |name: String, kind: &str| EnergyReduction {
            name,
            kind: kind.to_string(),
            first_j: 0.0,
            last_j: 0.0,
            samples: 0,
            sum_power_sq: 0.0,
        };
        let energies = model
            .dampers
            .iter()
            .map(|d| energy(d.name.clone(), d.role.label()))
            .chain(
                model
                    .tyres
                    .iter()
                    .map(|t| energy(format!("{} damping", t.name), "tyre")),
            )
            .collect();
        let mut comfort: Vec<ComfortReduction> = model
            .bodies
            .iter()
            .filter(|b| matches!(b.role, BodyRole::Cabin | BodyRole::Sprung))
            .map(|b| ComfortReduction {
                name: b.name.clone(),
                heave: b.heave,
                pitch: None,
                roll: None,
                offset_m: None,
            })
            .collect();
        if let Some(seat) = seat {
            let b = &model.bodies[seat.body];
            comfort.push(ComfortReduction {
                name: format!(
                    "seat ({} at x = {} m, y = {} m)",
                    b.name, seat.x_m, seat.y_m
                ),
                heave: b.heave,
                pitch: b.pitch,
                roll: b.roll,
                offset_m: Some((seat.x_m - b.position_m[0], seat.y_m - b.position_m[1])),
            });
        }
        let bodies = model
            .bodies
            .iter()
            .map(|b| BodyReduction {
                heave: b.heave,
                pitch: b.pitch,
                roll: b.roll,
            })
            .collect();
        let n = model.n_dofs();
        MetricsReducer {
            from_s,
            to_s,
            dt_s,
            speed_mps: sim.settings.speed_mps,
            weight_n: model.vehicle_mass_kg() * model.gravity_mps2,
            first_s: None,
            last_s: 0.0,
            one_side: model.tyres.iter().all(|t| t.side == Side::Left),
            tyre_lanes: match &tyres[..] {
                [a, b, c, d, ..] => damage::TyreForceLanes::of(
                    [a, b, c, d].map(|t: &TyreReduction| t.force.clone()),
                ),
                _ => None,
            },
            tyres,
            axles,
            aggregate,
            pavement,
            energies,
            n_dampers: model.dampers.len(),
            comfort_weighting: ComfortWeighting::new(comfort.len(), fs),
            comfort_values: vec![0.0; comfort.len()],
            comfort,
            bodies,
            dofs: DofReduction {
                samples: 0,
                sum_sq: vec![0.0; n],
                max_abs: vec![0.0; n],
            },
        }
    }

    /// The metrics over the samples pushed.
    pub fn finish(mut self) -> Metrics {
        if let Some(lanes) = self.tyre_lanes.take() {
            for (t, force) in self.tyres.iter_mut().zip(lanes.finish()) {
                t.force = force;
            }
        }
        let span = self.first_s.map_or(0.0, |first| self.last_s - first);
        let tyres: Vec<TyreDamage> = self
            .tyres
            .iter()
            .map(|t| {
                let s = t.force.finish();
                TyreDamage {
                    name: t.name.clone(),
                    static_n: t.static_n,
                    rms_dynamic_n: s.rms_dynamic_n,
                    dlc: s.dlc,
                    contact_losses: s.contact_loss_count,
                    contact_loss_time_s: s.contact_loss_time_s,
                    damage_ratio: s.damage_ratio,
                    force: s,
                    exceedance: t
                        .peaks
                        .finish(s.dlc)
                        .into_iter()
                        .map(|e| Exceedance {
                            level_ratio: e.level_ratio,
                            empirical: e.empirical,
                            rayleigh: e.rayleigh,
                        })
                        .collect(),
                }
            })
            .collect();
        let axles: Vec<AxleDamage> = self
            .axles
            .iter()
            .map(|a| {
                let p0 = a.static_n;
                let mean = |sum: f64| {
                    if a.samples == 0 {
                        0.0
                    } else {
                        sum / a.samples as f64
                    }
                };
                let (esal, dyn_rms) = match a.tyres[..] {
                    // The same sums over the same loads as the tyre's.
                    [i] => {
                        let s = &tyres[i].force;
                        (s.damage_fourth_power, s.rms_dynamic_n)
                    }
                    _ => (mean(a.sum_esal), mean(a.sum_dyn_sq).sqrt()),
                };
                let dlc = if p0 > 0.0 { dyn_rms / p0 } else { 0.0 };
                let damage_ratio = {
                    let esal_static = damage::esal(&[p0]);
                    if esal_static > 0.0 {
                        esal / esal_static
                    } else {
                        0.0
                    }
                };
                // Both sides of a one-side model's axle: twice the load,
                // 2⁴ times the ESAL (the ratio and the DLC unchanged).
                let sides = if self.one_side { 2.0 } else { 1.0 };
                AxleDamage {
                    axle: a.name.clone(),
                    static_n: sides * p0,
                    dlc,
                    esal: esal * damage::fourth(sides),
                    esal_static: damage::esal(&[sides * p0]),
                    damage_ratio,
                    one_side_doubled: self.one_side,
                }
            })
            .collect();
        let aggregate_force = std::mem::take(&mut self.aggregate)
            .into_iter()
            .map(|path| {
                let a = path
                    .stream
                    .finish(Some(&path.static_n), damage::Series::Drop);
                Aggregate {
                    wheel_path: path.side.to_string(),
                    p95_ratio: a.percentile_95_ratio,
                    max_ratio: a.max_ratio,
                    mean_ratio: a.mean_ratio,
                }
            })
            .collect();

        let distance = span * self.speed_mps;
        let items: Vec<EnergyItem> = self
            .energies
            .iter()
            .map(|r| {
                let e = if r.samples == 0 {
                    0.0
                } else {
                    r.last_j - r.first_j
                };
                EnergyItem {
                    name: r.name.clone(),
                    kind: r.kind.clone(),
                    energy_j: e,
                    mean_power_w: if span > 0.0 { e / span } else { 0.0 },
                    rms_power_w: if r.samples == 0 {
                        0.0
                    } else {
                        (r.sum_power_sq / r.samples as f64).sqrt()
                    },
                    kwh_per_km: if distance > 0.0 {
                        e / 3.6e6 / (distance / 1e3)
                    } else {
                        0.0
                    },
                    c_r: if distance > 0.0 {
                        e / (self.weight_n * distance)
                    } else {
                        0.0
                    },
                }
            })
            .collect();
        let energy = EnergyMetrics {
            c_r_damp: items
                .iter()
                .filter(|i| i.kind == "suspension" || i.kind == "cabin")
                .map(|i| i.c_r)
                .sum(),
            c_r_tyre: items
                .iter()
                .filter(|i| i.kind == "tyre")
                .map(|i| i.c_r)
                .sum(),
            kwh_per_km: items.iter().map(|i| i.kwh_per_km).sum(),
            dissipated_j: items.iter().map(|i| i.energy_j).sum(),
            items,
            distance_m: distance,
        };

        let fs = 1.0 / self.dt_s;
        let comfort = self
            .comfort
            .into_iter()
            .zip(self.comfort_weighting.finish(fs))
            .map(|(c, s)| BodyComfort {
                name: c.name,
                rms_mps2: s.rms_mps2,
                weighted_rms_mps2: s.weighted_rms_mps2,
                vdv_mps175: s.vdv_mps175,
                crest_factor: s.crest_factor,
                mtvv_mps2: s.mtvv_mps2,
                label: s.label.to_string(),
            })
            .collect();
        let bodies = self
            .bodies
            .iter()
            .map(|b| {
                let d = &self.dofs;
                let rms = |dof: usize| {
                    if d.samples == 0 {
                        0.0
                    } else {
                        (d.sum_sq[dof] / d.samples as f64).sqrt()
                    }
                };
                BodyAccel {
                    rms_heave_mps2: rms(b.heave),
                    max_abs_heave_mps2: d.max_abs[b.heave],
                    rms_pitch_radps2: b.pitch.map(rms),
                    rms_roll_radps2: b.roll.map(rms),
                }
            })
            .collect();
        Metrics {
            damage: DamageMetrics {
                tyres,
                esal_total: axles.iter().map(|a| a.esal).sum(),
                esal_static_total: axles.iter().map(|a| a.esal_static).sum(),
                axles,
                aggregate_force,
                pavement: self
                    .pavement
                    .iter()
                    .map(PavementReduction::finish)
                    .collect(),
            },
            energy,
            comfort,
            bodies,
        }
    }

    /// The comfort channels' accelerations at a sample whose DOF
    /// accelerations are `acc`, into `comfort_values`.
    #[inline(always)]
    fn set_comfort_values(&mut self, acc: &[f64]) {
        for (c, value) in self.comfort.iter().zip(&mut self.comfort_values) {
            *value = match c.offset_m {
                None => acc[c.heave],
                Some((x, y)) => super::comfort::point_value(
                    acc[c.heave],
                    c.pitch.map(|p| acc[p]),
                    c.roll.map(|r| acc[r]),
                    x,
                    y,
                ),
            };
        }
    }

    /// A sample before the window (DOF accelerations `acc`): the comfort
    /// weighting has to run from the run's start (from rest, as the run
    /// starts), so the window's figures carry no start-up transient of
    /// its own; nothing is counted.
    #[cold]
    fn warm(&mut self, acc: &[f64]) {
        self.set_comfort_values(acc);
        self.comfort_weighting.warm(&self.comfort_values);
    }
}

impl SampleSink for MetricsReducer {
    #[inline]
    fn push(&mut self, s: &Sample) {
        // The window's samples, as `RunOutput::window` picks them; those
        // before it only go through the comfort weighting.
        if !(s.t_s >= self.from_s - 1e-12 && s.t_s <= self.to_s + 1e-12) {
            if s.t_s < self.from_s - 1e-12 {
                self.warm(s.acceleration);
            }
            return;
        }
        let first = self.first_s.is_none();
        if first {
            self.first_s = Some(s.t_s);
        }
        self.last_s = s.t_s;
        let forces = s.tyre_force_n;
        // In contact while the force is positive (as the series store it).
        let lost = |f: f64| {
            let in_contact = f > 0.0;
            !in_contact
        };
        match (&mut self.tyre_lanes, forces.first_chunk::<4>()) {
            (Some(lanes), Some(four)) => {
                lanes.push(four);
                for (t, &f) in self.tyres.iter_mut().zip(forces) {
                    t.peaks.push(f);
                }
                for (t, &f) in self.tyres[4..].iter_mut().zip(&forces[4..]) {
                    t.force.push(f, lost(f));
                }
            }
            _ => {
                for (t, &f) in self.tyres.iter_mut().zip(forces) {
                    t.force.push(f, lost(f));
                    t.peaks.push(f);
                }
            }
        }
        for a in self.axles.iter_mut() {
            // A one-tyre axle's sums are its tyre's.
            if a.tyres.len() > 1 {
                let p: f64 = a.tyres.iter().map(|&i| s.tyre_force_n[i]).sum();
                a.samples += 1;
                a.sum_esal += damage::fourth(p / damage::STANDARD_AXLE_LOAD_N);
                a.sum_dyn_sq += (p - a.static_n) * (p - a.static_n);
            }
        }
        for path in &mut self.aggregate {
            for (p, tyres) in path.loads.iter_mut().zip(&path.stations) {
                *p = match tyres[..] {
                    [i] => s.tyre_force_n[i],
                    _ => tyres.iter().map(|&i| s.tyre_force_n[i]).sum(),
                };
            }
            path.stream.push(s.distance_m, &path.loads);
        }
        // The dampers' reductions, then the tyres' (two plain loops: a
        // chained iterator costs a test per item).
        let (dampers, tyres) = self.energies.split_at_mut(self.n_dampers);
        let of_dampers = s.damper_power_w.iter().zip(s.damper_energy_j);
        let of_tyres = s.tyre_power_w.iter().zip(s.tyre_energy_j);
        for (r, (&p, &e)) in dampers.iter_mut().zip(of_dampers) {
            r.push(p, e, first);
        }
        for (r, (&p, &e)) in tyres.iter_mut().zip(of_tyres) {
            r.push(p, e, first);
        }
        let acc = s.acceleration;
        for p in &mut self.pavement {
            p.push(acc, s.tyre_force_n);
        }
        self.set_comfort_values(acc);
        self.comfort_weighting.push(&self.comfort_values);
        let d = &mut self.dofs;
        d.samples += 1;
        let n = acc.len().min(d.sum_sq.len()).min(d.max_abs.len());
        let (sum_sq, max_abs) = (&mut d.sum_sq[..n], &mut d.max_abs[..n]);
        for i in 0..n {
            let a = acc[i];
            sum_sq[i] += a * a;
            // `max_abs[i].max(|a|)`, as the maxima start at 0 and never
            // become NaN (a NaN sample leaves them, as `max` would); a
            // select, not a branch.
            let m = max_abs[i];
            max_abs[i] = if a.abs() > m { a.abs() } else { m };
        }
    }
}

/// The name column's width for a text table of `names` (at least `base`
/// characters, as wide as the longest name), and the table's header line
/// `header` (written for a column of `base`) widened to match.
/// `x` with four significant digits: plain between 1e-3 and 1e5 (`6.524`,
/// `0.7333`, `18.28`), in exponent form outside (`2.812e-5`), 0 as `0`.
pub(crate) fn readable(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        return format!("{}", x + 0.0);
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// The unit the text tables give tyre forces in, as `(label, newtons per
/// unit)`: kN for vehicles whose static loads reach 1 kN, N below (the
/// golden car, normalised by its sprung mass, carries 10 N). The label is
/// two characters wide, as the tables' headers are laid out for "kN".
pub(crate) fn force_unit(static_loads_n: impl IntoIterator<Item = f64>) -> (&'static str, f64) {
    let largest = static_loads_n
        .into_iter()
        .fold(0.0, |m: f64, f| m.max(f.abs()));
    if largest >= 1e3 {
        ("kN", 1e3)
    } else {
        (" N", 1.0)
    }
}

pub(crate) fn name_column<'a>(
    header: &str,
    base: usize,
    names: impl IntoIterator<Item = &'a str>,
) -> (usize, String) {
    let w = names
        .into_iter()
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(0)
        .max(base);
    // The header's columns start after the indent, the name and a space.
    let split = header
        .char_indices()
        .nth(base + 3)
        .map_or(header.len(), |(i, _)| i);
    let (title, columns) = header.split_at(split);
    (
        w,
        format!("{:<pad$}{columns}", title.trim_end(), pad = w + 3),
    )
}

impl DamageMetrics {
    /// The axle lines of the text summaries (the run's and each window's):
    /// each axle's static load, DLC, ESAL per passage and its ratio to
    /// static, then the whole vehicle's ESAL (their sum).
    pub fn axles_text(&self) -> String {
        use std::fmt::Write;
        let mut o = String::new();
        let (unit, per) = force_unit(self.axles.iter().map(|a| a.static_n));
        let w = self
            .axles
            .iter()
            .map(|a| a.axle.chars().count())
            .max()
            .unwrap_or(0)
            .max(11);
        for a in &self.axles {
            let _ = writeln!(
                o,
                "  axle {:<w$} static {:.1} {}{}, DLC {:.4}, ESAL {} per passage (80 kN standard axle), ratio to static {:.4}",
                a.axle,
                a.static_n / per,
                unit.trim(),
                if a.one_side_doubled {
                    " (this side doubled)"
                } else {
                    ""
                },
                a.dlc,
                readable(a.esal),
                a.damage_ratio
            );
        }
        if !self.axles.is_empty() {
            let ratio = if self.esal_static_total > 0.0 {
                self.esal_total / self.esal_static_total
            } else {
                0.0
            };
            let _ = writeln!(
                o,
                "  vehicle {:<w$} ESAL {} per passage (the axles' sum), ratio to static {ratio:.4}",
                "",
                readable(self.esal_total),
                w = w.saturating_sub(3)
            );
        }
        o
    }
}

impl Metrics {
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut o = String::new();
        let (w, header) = name_column(
            "road damage        DLC     damage ratio E[(F/F0)^4]   contact losses   P(peak > 1.5 F0)",
            16,
            self.damage.tyres.iter().map(|t| t.name.as_str()),
        );
        let _ = writeln!(o, "\n{header}");
        for t in &self.damage.tyres {
            let ex = t
                .exceedance
                .iter()
                .find(|e| e.level_ratio == 1.5)
                .map(|e| e.empirical)
                .unwrap_or(0.0);
            let _ = writeln!(
                o,
                "  {:<w$} {:>6.4} {:>19.4} {:>16} ({:.3} s) {:>10.4}",
                t.name, t.dlc, t.damage_ratio, t.contact_losses, t.contact_loss_time_s, ex
            );
        }
        o.push_str(&self.damage.axles_text());
        if !self.damage.aggregate_force.is_empty() {
            let _ = writeln!(
                o,
                "  aggregate force (Cebon): A = Σ P⁴ over the axles along a wheel path, A / A_static (its fourth root: the equivalent force ratio)"
            );
        }
        for p in &self.damage.pavement {
            let _ = writeln!(
                o,
                "  subgrade under {}: static {:.1} kN (its own {:.1} kN and the tyres' {:.1} kN), RMS dynamic {:.3} kN: {:.4} of the tyres' static load (the tyres' DLC {:.4}), {:.4} of its own static load; min {:.1} kN, max {:.1} kN",
                p.name,
                p.static_n / 1e3,
                (p.static_n - p.tyre_static_n) / 1e3,
                p.tyre_static_n / 1e3,
                p.rms_dynamic_n / 1e3,
                p.rms_dynamic_per_tyre_static,
                p.tyre_dlc,
                p.dlc,
                p.min_n / 1e3,
                p.max_n / 1e3
            );
        }
        // A one-sided model (a half car) has one wheel path: its side is
        // the model's convention, not a left of the vehicle.
        let one_side = self.damage.axles.iter().all(|a| a.one_side_doubled);
        for a in &self.damage.aggregate_force {
            let _ = writeln!(
                o,
                "    {:<17}  95th percentile {:.4} ({:.4}), max {:.4} ({:.4})",
                if one_side {
                    "the wheel path".to_string()
                } else {
                    format!("{} wheel path", a.wheel_path)
                },
                a.p95_ratio,
                a.p95_ratio.powf(0.25),
                a.max_ratio,
                a.max_ratio.powf(0.25)
            );
        }
        let (w, header) = name_column(
            "energy             J          mean W     kWh/km       c_r",
            16,
            self.energy.items.iter().map(|i| i.name.as_str()),
        );
        let _ = writeln!(o, "\n{header}");
        for i in &self.energy.items {
            let _ = writeln!(
                o,
                "  {:<w$} {:>10.2} {:>10.3} {:>10.3e} {:>10.3e}",
                i.name, i.energy_j, i.mean_power_w, i.kwh_per_km, i.c_r
            );
        }
        let _ = writeln!(
            o,
            "  c_r,damp = {:.3e}, c_r,tyre = {:.3e} over {:.0} m; in all {:.2} kJ, {:.3e} kWh/km",
            self.energy.c_r_damp,
            self.energy.c_r_tyre,
            self.energy.distance_m,
            self.energy.dissipated_j / 1e3,
            self.energy.kwh_per_km
        );
        let (w, header) = name_column(
            "comfort (ISO 2631-1 Wk)   a_w m/s²   VDV m/s^1.75   crest   label",
            22,
            self.comfort.iter().map(|c| c.name.as_str()),
        );
        let _ = writeln!(o, "\n{header}");
        for c in &self.comfort {
            let _ = writeln!(
                o,
                "  {:<w$} {:>9.4} {:>13.4} {:>7.2}   {}",
                c.name, c.weighted_rms_mps2, c.vdv_mps175, c.crest_factor, c.label
            );
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::name_column;

    /// A name longer than the column widens it, and the header's labels
    /// move with the values: each label still ends where its values end.
    #[test]
    fn long_names_widen_the_name_column_and_its_header() {
        let header = "bodies             RMS accel m/s²   max |accel| m/s²";
        let row = |w: usize, name: &str| format!("  {name:<w$} {:>15.4} {:>18.4}", 1.0, 2.0);
        let end_of = |s: &str, what: &str| s.find(what).unwrap() + what.len();
        // Where the first label ends against where its values end.
        let offset = |names: &[&str]| {
            let (w, h) = name_column(header, 16, names.iter().copied());
            assert_eq!(w, names.iter().map(|n| n.len()).max().unwrap().max(16));
            assert!(h.starts_with("bodies "));
            let r = row(w, names.last().unwrap());
            let label_end = h[..end_of(&h, "m/s²")].chars().count() as i64;
            label_end - r[..end_of(&r, "1.0000")].chars().count() as i64
        };
        assert_eq!(
            offset(&["body"]),
            offset(&["body", "front_right_wheel_of_the_trailer"])
        );
        // The shipped layout is unchanged for short names.
        assert_eq!(name_column(header, 16, ["body"]).1, header);
    }
}
