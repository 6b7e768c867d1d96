//! Frequency-domain views for the TUI: modes and FRF gains of the linearised
//! model, and the PSD of the road under the first tyre. Computed on the
//! worker thread with each run.

use crate::analysis::frf::{FrfInput, FrfModel, FrfOutput, log_grid};
use crate::analysis::modes::damped_modes;
use crate::analysis::welch::welch;
use crate::model::linear::linearise;
use crate::model::{BodyRole, DofKind};
use crate::run::RunResult;

/// Damper speed for linearising tabulated dampers, m/s (asymmetric dampers
/// use the mean of their coefficients).
const LINEARISE_SPEED_MPS: f64 = 0.1;

/// One row of the modes table.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// `cabin bounce`, `body bounce`, `front wheel hop`, … (see `analysis::modes`).
    pub name: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
}

/// Gains on a log frequency grid, plus the road PSD.
#[derive(Debug, Clone, Default)]
pub struct Spectra {
    pub freq_hz: Vec<f64>,
    /// |F_tyre / u|, N/m, of the first tyre, every tyre driven by one road.
    pub tyre_force_gain: Vec<f64>,
    /// |a_body / u|, (m/s²)/m, of the first sprung (or cabin) heave DOF.
    pub body_accel_gain: Vec<f64>,
    pub body_name: String,
    pub road_psd_freq_hz: Vec<f64>,
    /// Road height PSD under the first tyre, m²/Hz (temporal frequency).
    pub road_psd: Vec<f64>,
}

/// Modes and spectra of a finished run.
pub fn analyse(res: &RunResult) -> (Vec<Mode>, Spectra) {
    let model = &res.sim.model;
    let lin = linearise(model, &res.sim.equilibrium, LINEARISE_SPEED_MPS);
    let modes = damped_modes(model, &lin)
        .map(|ms| {
            ms.into_iter()
                .map(|m| Mode {
                    name: m.name,
                    frequency_hz: m.frequency_hz,
                    damping_ratio: m.damping_ratio,
                })
                .collect()
        })
        .unwrap_or_default();
    let mut sp = Spectra::default();
    let body_dof = model
        .dofs
        .iter()
        .position(|d| d.kind == DofKind::Heave && model.bodies[d.body].role == BodyRole::Sprung)
        .or_else(|| {
            model.dofs.iter().position(|d| {
                d.kind == DofKind::Heave && model.bodies[d.body].role == BodyRole::Cabin
            })
        });
    sp.body_name = body_dof
        .map(|i| model.dofs[i].name.clone())
        .unwrap_or_default();
    // Every tyre driven by one road (rear wheels delayed), as on the road.
    if let (Some(tyre), Ok(grid)) = (model.tyres.first(), log_grid(0.3, 40.0, 160)) {
        let frf = FrfModel {
            model,
            lin: &lin,
            speed_mps: res.sim.settings.speed_mps,
        };
        let input = FrfInput::all(model);
        let gain = |name: &str| {
            FrfOutput::parse(model, name)
                .and_then(|o| frf.frf(&input, &o, &grid))
                .map(|h| h.magnitude())
                .unwrap_or_default()
        };
        sp.tyre_force_gain = gain(&format!("tyre:{}", tyre.name));
        sp.body_accel_gain = match body_dof {
            Some(i) => gain(&format!("accel:{}", model.bodies[model.dofs[i].body].name)),
            None => vec![0.0; grid.len()],
        };
        if sp.tyre_force_gain.len() == grid.len() && sp.body_accel_gain.len() == grid.len() {
            sp.freq_hz = grid;
        } else {
            sp.tyre_force_gain.clear();
            sp.body_accel_gain.clear();
        }
    }
    if let Some(t) = res.output.tyres.first() {
        let dt = res
            .output
            .time_s
            .get(1)
            .zip(res.output.time_s.first())
            .map(|(b, a)| b - a)
            .unwrap_or(0.0);
        // The road under the first tyre at each sample: stored with full
        // outputs, read from the road otherwise.
        let road_m: std::borrow::Cow<[f64]> = if t.road_m.is_empty() {
            let tyre = &res.sim.model.tyres[0];
            let track = res.road.track(tyre.side);
            res.output
                .distance_m
                .iter()
                .map(|d| track.eval(d - tyre.lag_m).0)
                .collect::<Vec<f64>>()
                .into()
        } else {
            t.road_m.as_slice().into()
        };
        if dt > 0.0 && road_m.len() >= 256 {
            let seg = 4096.min(road_m.len());
            let psd = welch(&road_m, 1.0 / dt, seg, 0.5);
            for (f, p) in psd.freq.iter().zip(&psd.psd) {
                if *f >= 0.3 && *f <= 40.0 && *p > 0.0 {
                    sp.road_psd_freq_hz.push(*f);
                    sp.road_psd.push(*p);
                }
            }
        }
    }
    (modes, sp)
}
