//! One-at-a-time parameter effects on the frequency response ([J] Table 6,
//! MODELS 5).
//!
//! Every mass (and pitch/roll inertia), spring stiffness, damper coefficient
//! and tyre stiffness/damping of the model is scaled by each factor (0.5 and
//! 2 by default) on its own. For each variant the table gives
//! - the change of the FRF gain (road → the chosen output, by default the
//!   first tyre's dynamic force) in dB, averaged over a log-spaced grid
//!   inside each frequency band (0.5–2 Hz body range, 2–6, 6–15 Hz wheel-hop
//!   range, 15–50 Hz);
//! - the change (%) of the output's RMS on the preset's road when it is an
//!   ISO 8608 road (the table's `rms_method` names it), from
//!   the **linear prediction** `sqrt(∫ S_y df)` (deterministic, no
//!   simulation; `S_y = |H|² S_u` on one track, or as
//!   [`super::psd_predict`] combines a full car's left and right tracks).
//!   Absent when the road is not ISO.
//!
//! Each variant is re-linearised at its own static equilibrium; dampers use
//! the chosen [`Linearisation`](super::modes::Linearisation). A damper law is
//! scaled as a whole (both asymmetric coefficients, or every table force).

use serde::Serialize;

use super::frf::{FrfModel, FrfOutput, log_grid};
use super::modes::{LinearOptions, linearise_model};
use super::psd_predict::{IsoRoad, TrackGain, predicted_rms};
use crate::model::{DamperLaw, Model, SpringLaw};
use crate::road::iso8608::IsoRoughness;
use crate::road::tracks::RightTrack;

/// Default bands, Hz.
pub const DEFAULT_BANDS_HZ: [(f64, f64); 4] = [(0.5, 2.0), (2.0, 6.0), (6.0, 15.0), (15.0, 50.0)];
/// Default scale factors.
pub const DEFAULT_FACTORS: [f64; 2] = [0.5, 2.0];

/// A scalable parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Parameter {
    Mass(usize),
    PitchInertia(usize),
    RollInertia(usize),
    SpringStiffness(usize),
    DamperCoefficient(usize),
    TyreStiffness(usize),
    TyreDamping(usize),
}

impl Parameter {
    /// All parameters of a model with a non-zero value.
    pub fn all(model: &Model) -> Vec<Parameter> {
        let mut v = Vec::new();
        for (i, b) in model.bodies.iter().enumerate() {
            v.push(Parameter::Mass(i));
            if b.pitch_inertia_kgm2.is_some() {
                v.push(Parameter::PitchInertia(i));
            }
            if b.roll_inertia_kgm2.is_some() {
                v.push(Parameter::RollInertia(i));
            }
        }
        v.extend((0..model.springs.len()).map(Parameter::SpringStiffness));
        v.extend((0..model.dampers.len()).map(Parameter::DamperCoefficient));
        for (i, t) in model.tyres.iter().enumerate() {
            v.push(Parameter::TyreStiffness(i));
            if t.damping_nspm != 0.0 {
                v.push(Parameter::TyreDamping(i));
            }
        }
        v
    }

    /// Name like `mass sprung`, `stiffness spring suspension`, unit, and the
    /// base value (a damper's as it is linearised: tabulated ones at
    /// ±`table_speed_mps`).
    pub fn describe(&self, m: &Model, table_speed_mps: f64) -> (String, &'static str, f64) {
        match *self {
            Parameter::Mass(i) => (
                format!("mass {}", m.bodies[i].name),
                "kg",
                m.bodies[i].mass_kg,
            ),
            Parameter::PitchInertia(i) => (
                format!("pitch inertia {}", m.bodies[i].name),
                "kg m²",
                m.bodies[i].pitch_inertia_kgm2.unwrap_or(0.0),
            ),
            Parameter::RollInertia(i) => (
                format!("roll inertia {}", m.bodies[i].name),
                "kg m²",
                m.bodies[i].roll_inertia_kgm2.unwrap_or(0.0),
            ),
            Parameter::SpringStiffness(i) => {
                let k = match &m.springs[i].law {
                    SpringLaw::Linear { stiffness_npm }
                    | SpringLaw::Stops { stiffness_npm, .. }
                    | SpringLaw::Air { stiffness_npm, .. } => *stiffness_npm,
                };
                (format!("stiffness spring {}", m.springs[i].name), "N/m", k)
            }
            Parameter::DamperCoefficient(i) => (
                format!("damping damper {}", m.dampers[i].name),
                "N s/m",
                m.dampers[i].law.linearised(table_speed_mps),
            ),
            Parameter::TyreStiffness(i) => (
                format!("stiffness tyre {}", m.tyres[i].name),
                "N/m",
                m.tyres[i].stiffness_npm,
            ),
            Parameter::TyreDamping(i) => (
                format!("damping tyre {}", m.tyres[i].name),
                "N s/m",
                m.tyres[i].damping_nspm,
            ),
        }
    }

    /// The model with this parameter multiplied by `factor`.
    pub fn scaled(&self, model: &Model, factor: f64) -> Model {
        let mut m = model.clone();
        match *self {
            Parameter::Mass(i) => {
                m.bodies[i].mass_kg *= factor;
                let h = m.bodies[i].heave;
                m.dofs[h].inertia *= factor;
            }
            Parameter::PitchInertia(i) => {
                let dof = m.bodies[i].pitch;
                if let (Some(p), Some(d)) = (m.bodies[i].pitch_inertia_kgm2.as_mut(), dof) {
                    *p *= factor;
                    m.dofs[d].inertia *= factor;
                }
            }
            Parameter::RollInertia(i) => {
                let dof = m.bodies[i].roll;
                if let (Some(p), Some(d)) = (m.bodies[i].roll_inertia_kgm2.as_mut(), dof) {
                    *p *= factor;
                    m.dofs[d].inertia *= factor;
                }
            }
            Parameter::SpringStiffness(i) => match &mut m.springs[i].law {
                SpringLaw::Linear { stiffness_npm } | SpringLaw::Stops { stiffness_npm, .. } => {
                    *stiffness_npm *= factor
                }
                SpringLaw::Air {
                    rate_by_load,
                    stiffness_npm,
                } => {
                    *stiffness_npm *= factor;
                    rate_by_load.iter_mut().for_each(|p| p.1 *= factor);
                }
            },
            Parameter::DamperCoefficient(i) => match &mut m.dampers[i].law {
                DamperLaw::Linear { coefficient_nspm } => *coefficient_nspm *= factor,
                DamperLaw::Asymmetric {
                    compression_nspm,
                    extension_nspm,
                } => {
                    *compression_nspm *= factor;
                    *extension_nspm *= factor;
                }
                DamperLaw::Table { force_n, .. } => force_n.iter_mut().for_each(|f| *f *= factor),
            },
            Parameter::TyreStiffness(i) => m.tyres[i].stiffness_npm *= factor,
            Parameter::TyreDamping(i) => m.tyres[i].damping_nspm *= factor,
        }
        m
    }
}

/// One row: one parameter at one factor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OatRow {
    pub parameter: String,
    pub unit: String,
    pub base_value: f64,
    pub factor: f64,
    /// Mean change of `20 log10 |H|` in each band, dB (same order as `bands_hz`).
    pub gain_change_db: Vec<f64>,
    /// Change of the predicted RMS on the preset's road, % (None: not an ISO road).
    pub rms_change_pct: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OatTable {
    pub output: String,
    pub frf_unit: String,
    pub bands_hz: Vec<(f64, f64)>,
    /// Baseline mean gain in each band, dB re 1 unit/m.
    pub base_gain_db: Vec<f64>,
    /// Baseline predicted RMS of the output on the road, in `rms_unit`.
    pub base_rms: Option<f64>,
    /// Unit of `base_rms` (the output's own unit, e.g. `N`).
    pub rms_unit: String,
    /// How the RMS is obtained.
    pub rms_method: String,
    pub rows: Vec<OatRow>,
}

/// What the OAT table is computed for.
#[derive(Debug, Clone)]
pub struct OatSettings {
    pub options: LinearOptions,
    pub speed_mps: f64,
    /// Output name (None = dynamic force of the first tyre).
    pub output: Option<String>,
    pub bands_hz: Vec<(f64, f64)>,
    pub factors: Vec<f64>,
    /// Grid points per band.
    pub points_per_band: usize,
    /// The road for the RMS: roughness and sample spacing, m.
    pub road: Option<(IsoRoughness, f64)>,
    /// The road's right track, for the RMS of a full car (default: the same
    /// as the left).
    pub right: RightTrack,
    /// What the road is, for the table's text (e.g. `the preset's road,
    /// sine 20 mm, 1 Hz`); None = described from `road`.
    pub road_label: Option<String>,
}

impl OatSettings {
    pub fn new(speed_mps: f64, road: Option<(IsoRoughness, f64)>) -> Self {
        OatSettings {
            options: LinearOptions::default(),
            speed_mps,
            output: None,
            bands_hz: DEFAULT_BANDS_HZ.to_vec(),
            factors: DEFAULT_FACTORS.to_vec(),
            points_per_band: 60,
            road,
            right: RightTrack::Default,
            road_label: None,
        }
    }
}

struct Eval {
    band_db: Vec<f64>,
    rms: Option<f64>,
}

fn evaluate(
    model: &Model,
    s: &OatSettings,
    output_name: &str,
    grids: &[Vec<f64>],
) -> anyhow::Result<Eval> {
    let l = linearise_model(model, &s.options)?;
    let frf = FrfModel {
        model: &l.model,
        lin: &l.lin,
        speed_mps: s.speed_mps,
    };
    let out = FrfOutput::parse(&l.model, output_name)?;
    // The gain on both tracks as the road makes them (a full car's roll
    // on one track under every tyre would be zero).
    let gain = TrackGain::new(&l.model, &s.right, s.road.as_ref().map(|(r, _)| r));
    let mut band_db = Vec::new();
    for g in grids {
        let mut db = 0.0;
        for &f in g {
            db += 10.0 * gain.gain_sq(&frf, &out, f)?.log10();
        }
        band_db.push(db / g.len() as f64);
    }
    let rms = match &s.road {
        Some((r, dx)) => {
            let road = IsoRoad {
                roughness: *r,
                spacing_m: *dx,
                right: s.right.clone(),
            };
            Some(predicted_rms(&frf, &out, &road, 2000)?)
        }
        None => None,
    };
    Ok(Eval { band_db, rms })
}

/// How the RMS column is obtained, naming the road it is computed on.
fn rms_method(s: &OatSettings, model: &Model) -> String {
    let speed = (s.speed_mps * 1e4).round() / 1e4;
    let formula = |r: &IsoRoughness, dx: f64| {
        IsoRoad {
            roughness: *r,
            spacing_m: dx,
            right: s.right.clone(),
        }
        .prediction(model)
    };
    match (&s.road, &s.road_label) {
        (Some((r, dx)), Some(label)) => format!(
            "linear prediction sqrt(∫ S_y df), S_y = {}, on {label}, at {speed} m/s (no simulation)",
            formula(r, *dx)
        ),
        (Some((r, dx)), None) => format!(
            "linear prediction sqrt(∫ S_y df), S_y = {}, on the ISO 8608 road Gd(n0) = {:.4e} m³, w = {}, {}–{} cycles/m, {dx} m spacing{}, at {speed} m/s (no simulation)",
            formula(r, *dx),
            r.gd_n0_m3,
            r.waviness,
            r.n_min_cpm,
            r.n_max_cpm,
            match s.right.describe() {
                d if d.is_empty() => d,
                d => format!(", {d}"),
            }
        ),
        (None, label) => format!(
            "not computed: {} is not an ISO 8608 road (the prediction needs one, e.g. --road iso:class=B,seed=1)",
            label.as_deref().unwrap_or("the road")
        ),
    }
}

/// The one-at-a-time table for `model`.
pub fn oat_table(model: &Model, s: &OatSettings) -> anyhow::Result<OatTable> {
    let output_name = match &s.output {
        Some(o) => o.clone(),
        None => format!(
            "tyre:{}",
            model
                .tyres
                .first()
                .map(|t| t.name.as_str())
                .ok_or_else(|| anyhow::anyhow!("the model has no tyre"))?
        ),
    };
    let out = FrfOutput::parse(model, &output_name)?;
    let grids = s
        .bands_hz
        .iter()
        .map(|&(a, b)| log_grid(a, b, s.points_per_band))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let base = evaluate(model, s, &output_name, &grids)?;
    // Base values as the model has them at rest: an air spring's rate is
    // only known there (it follows the static load).
    let at_rest = linearise_model(model, &s.options)?.model;
    let mut rows = Vec::new();
    for p in Parameter::all(model) {
        let (name, unit, value) = p.describe(&at_rest, s.options.damper_speed_mps);
        if value == 0.0 {
            continue;
        }
        for &f in &s.factors {
            let e = evaluate(&p.scaled(model, f), s, &output_name, &grids)
                .map_err(|e| e.context(format!("{name} × {f}")))?;
            rows.push(OatRow {
                parameter: name.clone(),
                unit: unit.to_string(),
                base_value: value,
                factor: f,
                gain_change_db: e
                    .band_db
                    .iter()
                    .zip(&base.band_db)
                    .map(|(a, b)| a - b)
                    .collect(),
                rms_change_pct: match (e.rms, base.rms) {
                    (Some(a), Some(b)) if b > 0.0 => Some(100.0 * (a / b - 1.0)),
                    _ => None,
                },
            });
        }
    }
    Ok(OatTable {
        output: output_name,
        frf_unit: out.frf_unit(),
        bands_hz: s.bands_hz.clone(),
        base_gain_db: base.band_db,
        base_rms: base.rms,
        rms_unit: out.unit.clone(),
        rms_method: rms_method(s, model),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::test_models::quarter_car;

    #[test]
    fn softer_tyre_lowers_wheel_hop_tyre_force_and_more_damping_lowers_body_peak() {
        let m = quarter_car(3400.0, 350.0, 3e5, 11_000.0, 1e6, 500.0);
        let t = oat_table(
            &m,
            &OatSettings::new(
                20.0,
                Some((IsoRoughness::class(crate::road::iso8608::IsoClass::B), 0.05)),
            ),
        )
        .unwrap();
        let row = |p: &str, f: f64| {
            t.rows
                .iter()
                .find(|r| r.parameter == p && r.factor == f)
                .unwrap()
        };
        assert!(row("stiffness tyre tyre", 0.5).gain_change_db[2] < 0.0);
        assert!(row("stiffness tyre tyre", 0.5).rms_change_pct.unwrap() < 0.0);
        assert!(row("damping damper suspension", 2.0).gain_change_db[0] < 0.0);
        assert_eq!(t.rows.len(), 2 * 6);
    }
}
