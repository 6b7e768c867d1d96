//! What a run produces: time histories of every DOF, tyre, damper and
//! spring, and the energy ledger, sampled on the output grid.
//!
//! Displacements are relative to the static equilibrium; tyre forces are
//! totals (static load included) with the static load kept alongside.

use crate::model::Model;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct DofSeries {
    /// `body.heave`, `body.pitch`, `body.roll`.
    pub name: String,
    /// `m` or `rad`.
    pub unit: &'static str,
    /// Displacement from static equilibrium (m or rad).
    pub displacement: Vec<f64>,
    /// m/s or rad/s.
    pub velocity: Vec<f64>,
    /// m/s² or rad/s².
    pub acceleration: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct TyreSeries {
    pub name: String,
    pub axle: String,
    /// Static load, N.
    pub static_n: f64,
    /// Total contact force, N (≥ 0).
    pub force_n: Vec<f64>,
    /// Compression Δ, m (negative while in the air).
    pub deflection_m: Vec<f64>,
    pub in_contact: Vec<bool>,
    /// Road height under the tyre, m.
    pub road_m: Vec<f64>,
    /// Effective road height fed to the tyre (enveloped), m.
    pub road_effective_m: Vec<f64>,
    /// Power dissipated in tyre damping, W.
    pub damping_power_w: Vec<f64>,
    /// Cumulative energy dissipated in tyre damping, J.
    pub damping_energy_j: Vec<f64>,
    /// Cumulative work done by the road on this tyre, J.
    pub road_work_j: Vec<f64>,
}

impl TyreSeries {
    /// Dynamic part of the force, N.
    pub fn dynamic_n(&self) -> impl Iterator<Item = f64> + '_ {
        self.force_n.iter().map(move |f| f - self.static_n)
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct DamperSeries {
    pub name: String,
    /// `suspension`, `cabin`, `pavement`, `other`.
    pub role: &'static str,
    /// Tension (resisting extension), N.
    pub force_n: Vec<f64>,
    /// Extension rate, m/s.
    pub velocity_mps: Vec<f64>,
    /// Dissipated power, W.
    pub power_w: Vec<f64>,
    /// Cumulative dissipated energy, J.
    pub energy_j: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpringSeries {
    pub name: String,
    /// Tension, N.
    pub force_n: Vec<f64>,
    /// Change of extension from static (positive = extension), m: the
    /// suspension travel.
    pub travel_m: Vec<f64>,
}

/// The energy ledger, relative to the start (J).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EnergySeries {
    pub kinetic_j: Vec<f64>,
    pub potential_j: Vec<f64>,
    pub dissipated_j: Vec<f64>,
    pub work_j: Vec<f64>,
    /// kinetic + potential + dissipated − work: zero up to integration error.
    pub residual_j: Vec<f64>,
}

/// The energy ledger at the last sample and its extremes over the run (J),
/// kept in every output mode (the series only with full outputs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LedgerTotals {
    pub kinetic_j: f64,
    pub potential_j: f64,
    pub dissipated_j: f64,
    pub work_j: f64,
    pub residual_j: f64,
    /// Largest |residual| over the run.
    pub max_abs_residual_j: f64,
    /// Largest |work| or |dissipated energy| over the run: the scale of the
    /// residual.
    pub max_abs_flow_j: f64,
}

impl LedgerTotals {
    /// Take the sample's ledger (relative to the start).
    #[inline]
    pub fn update(&mut self, kinetic_j: f64, potential_j: f64, dissipated_j: f64, work_j: f64) {
        let residual_j = kinetic_j + potential_j + dissipated_j - work_j;
        *self = LedgerTotals {
            kinetic_j,
            potential_j,
            dissipated_j,
            work_j,
            residual_j,
            max_abs_residual_j: self.max_abs_residual_j.max(residual_j.abs()),
            max_abs_flow_j: self
                .max_abs_flow_j
                .max(work_j.abs())
                .max(dissipated_j.abs()),
        };
    }
}

/// A finished (or partly finished) run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOutput {
    /// Each sample's time, s: empty for a run that stores no series
    /// ([`super::Outputs::Summary`]), which counts its samples only.
    pub time_s: Vec<f64>,
    /// Samples made, and the last one's time, s (every mode).
    samples: usize,
    end_s: f64,
    /// Distance travelled by the leading axle, m.
    pub distance_m: Vec<f64>,
    pub dofs: Vec<DofSeries>,
    pub tyres: Vec<TyreSeries>,
    pub dampers: Vec<DamperSeries>,
    pub springs: Vec<SpringSeries>,
    /// The ledger's series (full outputs only).
    pub energy: EnergySeries,
    pub ledger: LedgerTotals,
    /// Static displacement of each DOF, m or rad (to draw absolute positions).
    pub static_q: Vec<f64>,
}

impl RunOutput {
    pub fn with_names(model: &Model) -> Self {
        RunOutput {
            dofs: model
                .dofs
                .iter()
                .map(|d| DofSeries {
                    name: d.name.clone(),
                    unit: d.kind.unit(),
                    ..Default::default()
                })
                .collect(),
            tyres: model
                .tyres
                .iter()
                .map(|t| TyreSeries {
                    name: t.name.clone(),
                    axle: t.axle.clone(),
                    ..Default::default()
                })
                .collect(),
            dampers: model
                .dampers
                .iter()
                .map(|d| DamperSeries {
                    name: d.name.clone(),
                    role: d.role.label(),
                    ..Default::default()
                })
                .collect(),
            springs: model
                .springs
                .iter()
                .map(|s| SpringSeries {
                    name: s.name.clone(),
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    /// Samples made (a run that stores no series has no `time_s`).
    pub fn len(&self) -> usize {
        self.samples
    }

    pub fn is_empty(&self) -> bool {
        self.samples == 0
    }

    /// The last sample's time, s (0 before the first).
    pub fn end_s(&self) -> f64 {
        self.end_s
    }

    /// One more sample at `t_s`, its time stored or only counted.
    #[inline]
    pub fn push_time(&mut self, t_s: f64, store: bool) {
        self.samples += 1;
        self.end_s = t_s;
        if store {
            self.time_s.push(t_s);
        }
    }

    /// Sample times of an output built by hand (synthetic series).
    pub fn set_time_s(&mut self, time_s: Vec<f64>) {
        self.samples = time_s.len();
        self.end_s = time_s.last().copied().unwrap_or(0.0);
        self.time_s = time_s;
    }

    /// Indices of samples with `from <= t <= to`.
    pub fn window(&self, from_s: f64, to_s: f64) -> std::ops::Range<usize> {
        let a = self.time_s.partition_point(|&t| t < from_s - 1e-12);
        let b = self.time_s.partition_point(|&t| t <= to_s + 1e-12);
        a..b.max(a)
    }

    pub fn dof(&self, name: &str) -> Option<&DofSeries> {
        self.dofs.iter().find(|d| d.name == name)
    }
}

/// One output sample as the solver records it: what a run that stores no
/// series ([`super::Outputs::Summary`]) hands to its [`SampleSink`].
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    pub t_s: f64,
    /// Distance travelled by the leading axle, m.
    pub distance_m: f64,
    /// Each DOF's acceleration, m/s² or rad/s².
    pub acceleration: &'a [f64],
    /// Each tyre's contact force (total), N.
    pub tyre_force_n: &'a [f64],
    /// Each tyre's damping power, W.
    pub tyre_power_w: &'a [f64],
    /// Each tyre's cumulative damping energy, J.
    pub tyre_energy_j: &'a [f64],
    /// Each damper's power, W.
    pub damper_power_w: &'a [f64],
    /// Each damper's cumulative energy, J.
    pub damper_energy_j: &'a [f64],
}

/// Takes the samples of a run as the solver makes them (the metrics'
/// reductions).
pub trait SampleSink {
    fn push(&mut self, sample: &Sample);
}
