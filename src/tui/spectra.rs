//! Frequency-domain views for the TUI: modes and FRF gains of the linearised
//! model, and the PSD of the road under the first tyre. Computed on the
//! worker thread with each run.

use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;

use crate::analysis::welch::welch;
use crate::model::linear::{linearise, LinearModel};
use crate::model::{BodyRole, DofKind};
use crate::run::RunResult;

/// Damper speed for linearising asymmetric dampers, m/s.
const LINEARISE_SPEED_MPS: f64 = 0.1;

#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// The DOF with the largest share of the mode's kinetic energy.
    pub name: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
}

/// Gains on a log frequency grid, plus the road PSD.
#[derive(Debug, Clone, Default)]
pub struct Spectra {
    pub freq_hz: Vec<f64>,
    /// |F_tyre / u|, N/m, of the first tyre with every tyre driven in phase.
    pub tyre_force_gain: Vec<f64>,
    /// |a_body / u|, (m/s²)/m, of the first sprung (or cabin) heave DOF.
    pub body_accel_gain: Vec<f64>,
    pub body_name: String,
    pub road_psd_freq_hz: Vec<f64>,
    /// Road height PSD under the first tyre, m²/Hz (temporal frequency).
    pub road_psd: Vec<f64>,
}

pub fn modes(lin: &LinearModel) -> Vec<Mode> {
    let (omegas, shapes) = lin.undamped_modes();
    (0..omegas.len())
        .map(|i| {
            let phi = shapes.column(i);
            let w = omegas[i];
            // Mass-normalised shapes: modal damping c = φᵀCφ = 2ζω.
            let c = (phi.transpose() * &lin.c * phi)[(0, 0)];
            let damping_ratio = if w > 0.0 { c / (2.0 * w) } else { 0.0 };
            let dominant = (0..phi.len())
                .max_by(|&a, &b| (phi[a] * phi[a] * lin.m[(a, a)]).total_cmp(&(phi[b] * phi[b] * lin.m[(b, b)])))
                .map(|j| lin.dof_names[j].clone())
                .unwrap_or_default();
            Mode { name: dominant, frequency_hz: w / (2.0 * std::f64::consts::PI), damping_ratio }
        })
        .collect()
}

/// Modes and spectra of a finished run.
pub fn analyse(res: &RunResult) -> (Vec<Mode>, Spectra) {
    let model = &res.sim.model;
    let lin = linearise(model, &res.sim.equilibrium, LINEARISE_SPEED_MPS);
    let modes = modes(&lin);
    let mut sp = Spectra::default();
    let n = lin.m.nrows();
    let body_dof = model
        .dofs
        .iter()
        .position(|d| d.kind == DofKind::Heave && model.bodies[d.body].role == BodyRole::Sprung)
        .or_else(|| model.dofs.iter().position(|d| d.kind == DofKind::Heave && model.bodies[d.body].role == BodyRole::Cabin));
    sp.body_name = body_dof.map(|i| model.dofs[i].name.clone()).unwrap_or_default();
    if n > 0 && !model.tyres.is_empty() {
        let points = 160;
        let (f_lo, f_hi) = (0.3f64, 40.0f64);
        let tyre = &model.tyres[0];
        for p in 0..points {
            let f = f_lo * (f_hi / f_lo).powf(p as f64 / (points - 1) as f64);
            let w = 2.0 * std::f64::consts::PI * f;
            let iw = Complex64::new(0.0, w);
            let a = DMatrix::from_fn(n, n, |r, c| Complex64::from(lin.k[(r, c)] - w * w * lin.m[(r, c)]) + iw * lin.c[(r, c)]);
            let rhs = DVector::from_fn(n, |r, _| (0..lin.input_k.ncols()).map(|t| Complex64::from(lin.input_k[(r, t)]) + iw * lin.input_c[(r, t)]).sum());
            let Some(x) = a.lu().solve(&rhs) else { continue };
            let wheel: Complex64 = tyre.wheel.terms().iter().map(|&(j, c)| x[j] * c).sum();
            let pavement: Complex64 = tyre.pavement.as_ref().map(|p| p.terms().iter().map(|&(j, c)| x[j] * c).sum()).unwrap_or_default();
            let force = (Complex64::from(tyre.stiffness_npm) + iw * tyre.damping_nspm) * (Complex64::from(1.0) - wheel + pavement);
            sp.freq_hz.push(f);
            sp.tyre_force_gain.push(force.norm());
            sp.body_accel_gain.push(body_dof.map(|i| x[i].norm() * w * w).unwrap_or(0.0));
        }
    }
    if let Some(t) = res.output.tyres.first() {
        let dt = res.output.time_s.get(1).zip(res.output.time_s.first()).map(|(b, a)| b - a).unwrap_or(0.0);
        if dt > 0.0 && t.road_m.len() >= 256 {
            let seg = 4096.min(t.road_m.len());
            let psd = welch(&t.road_m, 1.0 / dt, seg, 0.5);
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
