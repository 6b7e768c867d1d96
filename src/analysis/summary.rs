//! The summary of one run: the numbers `roadrig run` prints and writes as
//! JSON (field names are a contract: scripts and studies read them).

use serde::Serialize;

use super::metrics::Metrics;
use crate::model::Model;
use crate::solve::RunOutput;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TyreSummary {
    pub name: String,
    pub axle: String,
    pub static_n: f64,
    pub mean_n: f64,
    pub rms_dynamic_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    pub p2p_n: f64,
    pub dlc: f64,
    pub contact_loss_fraction: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DamperSummary {
    pub name: String,
    pub role: String,
    /// Energy dissipated within the window, J.
    pub energy_j: f64,
    pub mean_power_w: f64,
    pub rms_power_w: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BodySummary {
    pub name: String,
    pub role: String,
    /// RMS of the heave acceleration, m/s².
    pub rms_accel_mps2: f64,
    pub max_abs_accel_mps2: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_pitch_accel_radps2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_roll_accel_radps2: Option<f64>,
}

/// The smallest energy flow the balance's relative residual is measured
/// against: a vehicle that barely moves (a speed of 1e-300 m/s) does work
/// of round-off size, and its residual of round-off size is not 100 % of
/// anything a user can measure (a picojoule: a micrometre input on a tyre
/// still moves a million times more).
pub const NEGLIGIBLE_FLOW_J: f64 = 1e-12;

/// The ledger at the end of the run (relative to the start), J.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EnergySummary {
    pub kinetic_j: f64,
    pub potential_j: f64,
    pub dissipated_j: f64,
    pub work_j: f64,
    pub residual_j: f64,
    /// max |residual| over the run / max(|work|, dissipated, [`NEGLIGIBLE_FLOW_J`]).
    pub residual_relative: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RunSummary {
    pub tyres: Vec<TyreSummary>,
    pub dampers: Vec<DamperSummary>,
    pub bodies: Vec<BodySummary>,
    pub energy: EnergySummary,
    pub window_s: [f64; 2],
}

/// The summary over the window `(from, to)` (s) the metrics were computed
/// over, from their tyre statistics and damper energies (computed once, in
/// `metrics`).
pub fn summarize(
    model: &Model,
    out: &RunOutput,
    (from, to): (f64, f64),
    metrics: &Metrics,
) -> RunSummary {
    let tyres = out
        .tyres
        .iter()
        .zip(&metrics.damage.tyres)
        .map(|(t, m)| {
            let st = &m.force;
            TyreSummary {
                name: t.name.clone(),
                axle: t.axle.clone(),
                static_n: t.static_n,
                mean_n: st.mean_n,
                rms_dynamic_n: st.rms_dynamic_n,
                min_n: st.min_n,
                max_n: st.max_n,
                p2p_n: st.p2p_n,
                dlc: st.dlc,
                contact_loss_fraction: st.contact_loss_fraction,
            }
        })
        .collect();
    // The metrics list the dampers first, in model order.
    let dampers = out
        .dampers
        .iter()
        .zip(&metrics.energy.items)
        .map(|(dm, item)| DamperSummary {
            name: dm.name.clone(),
            role: dm.role.to_string(),
            energy_j: item.energy_j,
            mean_power_w: item.mean_power_w,
            rms_power_w: item.rms_power_w,
        })
        .collect();
    let bodies = model
        .bodies
        .iter()
        .zip(&metrics.bodies)
        .map(|(b, a)| BodySummary {
            name: b.name.clone(),
            role: b.role.label().to_string(),
            rms_accel_mps2: a.rms_heave_mps2,
            max_abs_accel_mps2: a.max_abs_heave_mps2,
            rms_pitch_accel_radps2: a.rms_pitch_radps2,
            rms_roll_accel_radps2: a.rms_roll_radps2,
        })
        .collect();
    let l = &out.ledger;
    let (scale, max_res) = (l.max_abs_flow_j, l.max_abs_residual_j);
    RunSummary {
        tyres,
        dampers,
        bodies,
        energy: EnergySummary {
            kinetic_j: l.kinetic_j,
            potential_j: l.potential_j,
            dissipated_j: l.dissipated_j,
            work_j: l.work_j,
            residual_j: l.residual_j,
            // NaN when the ledger is not finite (a NaN residual is not 0).
            residual_relative: if !(l.residual_j.is_finite() && scale.is_finite()) {
                f64::NAN
            } else {
                max_res / scale.max(NEGLIGIBLE_FLOW_J)
            },
        },
        window_s: [from, to],
    }
}
