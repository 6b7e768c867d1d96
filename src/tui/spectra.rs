//! Frequency-domain views for the TUI: modes and FRF gains of the linearised
//! model, and the PSD of the road under each tyre. Computed on the
//! worker thread with each run.

use crate::analysis::frf::{FrfInput, FrfModel, FrfOutput, log_grid};
use crate::analysis::modes::damped_modes;
use crate::analysis::welch::welch;
use crate::model::linear::linearise;
use crate::model::{BodyRole, DofKind};
use crate::run::RunResult;

/// One row of the modes table.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// `cabin bounce`, `body bounce`, `front wheel hop`, … (see `analysis::modes`).
    pub name: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
}

/// One curve of the frequency view: a name and its values on a grid.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Named {
    pub name: String,
    pub values: Vec<f64>,
}

/// Gains on a log frequency grid, plus the road PSDs, for every tyre and
/// every body of the vehicle (the view shows one of each: `o` cycles).
#[derive(Debug, Clone, Default)]
pub struct Spectra {
    pub freq_hz: Vec<f64>,
    /// |F_tyre / u|, N/m, of each tyre, every tyre driven by one road.
    pub tyre_force_gains: Vec<Named>,
    /// |a / u|, (m/s²)/m, of each sprung, then each cabin, then each
    /// unsprung (wheel) heave DOF.
    pub body_accel_gains: Vec<Named>,
    pub road_psd_freq_hz: Vec<f64>,
    /// Road height PSD under each tyre, m²/Hz (temporal frequency), on
    /// `road_psd_freq_hz`.
    pub road_psds: Vec<Named>,
}

impl Spectra {
    /// The view's `k`-th choice: a tyre's gain and the road under it, and a
    /// body's gain (each list cycled on its own).
    pub fn choice(&self, k: usize) -> (Option<&Named>, Option<&Named>, Option<&Named>) {
        fn pick(v: &[Named], k: usize) -> Option<&Named> {
            (!v.is_empty()).then(|| &v[k % v.len()])
        }
        (
            pick(&self.tyre_force_gains, k),
            pick(&self.body_accel_gains, k),
            pick(&self.road_psds, k),
        )
    }

    /// How many choices `o` cycles through before it comes back.
    pub fn choices(&self) -> usize {
        self.tyre_force_gains
            .len()
            .max(self.body_accel_gains.len())
            .max(1)
    }
}

/// Modes and spectra of a finished run, linearised as `roadrig modes` does:
/// each damper with its mean coefficient (of compression and extension),
/// a tabulated one with the mean of its secant slopes at ±`table_speed_mps`
/// (the preset's `run.linearisation_speed_mps`).
pub fn analyse(res: &RunResult, table_speed_mps: f64) -> (Vec<Mode>, Spectra) {
    let model = &res.sim.model;
    let lin = linearise(model, &res.sim.equilibrium, table_speed_mps);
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
    let heave_of = |role: BodyRole| {
        model
            .dofs
            .iter()
            .filter(move |d| d.kind == DofKind::Heave && model.bodies[d.body].role == role)
            .map(|d| d.body)
    };
    // Pavement masses are the road's, not the vehicle's (`FrfOutput::names`
    // offers no acceleration of theirs either).
    let bodies: Vec<usize> = heave_of(BodyRole::Sprung)
        .chain(heave_of(BodyRole::Cabin))
        .chain(heave_of(BodyRole::Unsprung))
        .collect();
    // Every tyre driven by one road (rear wheels delayed), as on the road.
    if let (false, Ok(grid)) = (model.tyres.is_empty(), log_grid(0.3, 40.0, 160)) {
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
                .ok()
                .filter(|g| g.len() == grid.len())
        };
        let tyres: Option<Vec<Named>> = model
            .tyres
            .iter()
            .map(|t| {
                gain(&format!("tyre:{}", t.name)).map(|values| Named {
                    name: t.name.clone(),
                    values,
                })
            })
            .collect();
        let bodies: Option<Vec<Named>> = bodies
            .iter()
            .map(|&b| {
                let name = &model.bodies[b].name;
                gain(&format!("accel:{name}")).map(|values| Named {
                    name: name.clone(),
                    values,
                })
            })
            .collect();
        if let (Some(tyres), Some(bodies)) = (tyres, bodies) {
            sp.tyre_force_gains = tyres;
            sp.body_accel_gains = bodies;
            sp.freq_hz = grid;
        }
    }
    let dt = res
        .output
        .time_s
        .get(1)
        .zip(res.output.time_s.first())
        .map(|(b, a)| b - a)
        .unwrap_or(0.0);
    for (i, t) in res.output.tyres.iter().enumerate() {
        // The road under the tyre at each sample: stored with full
        // outputs, read from the road otherwise.
        let road_m: std::borrow::Cow<[f64]> = if t.road_m.is_empty() {
            let tyre = &res.sim.model.tyres[i];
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
        if !(dt > 0.0 && road_m.len() >= 256) {
            break;
        }
        let seg = 4096.min(road_m.len());
        let psd = welch(&road_m, 1.0 / dt, seg, 0.5);
        // The band shown, on the frequencies of the first tyre's (the
        // same for every tyre: one length, one rate).
        let shown = |f: f64| (0.3..=40.0).contains(&f);
        if i == 0 {
            sp.road_psd_freq_hz = psd.freq.iter().copied().filter(|f| shown(*f)).collect();
        }
        sp.road_psds.push(Named {
            name: t.name.clone(),
            values: psd
                .freq
                .iter()
                .zip(&psd.psd)
                .filter(|(f, _)| shown(**f))
                .map(|(_, p)| *p)
                .collect(),
        });
    }
    (modes, sp)
}
