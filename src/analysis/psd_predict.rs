//! Predicted response spectra of the linear model on an ISO 8608 road, and
//! their comparison with the Welch PSD of a simulated run.
//!
//! Conventions: one-sided PSDs. The temporal road PSD at speed v is
//! `S_u(f) = G_d(n = f / v) / v` (m²/Hz) inside the road's synthesis band
//! `n_min ≤ n ≤ n_max` (n_max clipped to the Nyquist frequency of the road's
//! sample spacing) and 0 outside. The response PSD is
//! `S_y(f) = |H(f)|² S_u(f)` in output unit²/Hz, with H for one road track
//! driving all tyres with the wheelbase delay ([`FrfInput::all`]): exact for
//! a quarter or half car, and for a full car on identical left and right
//! tracks.

use anyhow::bail;
use serde::Serialize;

use super::frf::{FrfInput, FrfModel, FrfOutput};
use super::welch::welch;
use crate::model::linear::linearise;
use crate::road::iso8608::IsoRoughness;
use crate::road::spec::RoadSpec;
use crate::solve::{RunOutput, Simulation};

/// The ISO 8608 roughness of a road spec, if it is (a two-track variant of) an ISO road.
pub fn iso_roughness(spec: &RoadSpec) -> Option<(IsoRoughness, f64)> {
    match spec {
        RoadSpec::Iso(iso) => Some((iso.roughness, iso.spacing_m)),
        RoadSpec::TwoTrack { spec, .. } => iso_roughness(spec),
        _ => None,
    }
}

/// Temporal road PSD `S_u(f) = G_d(f/v)/v`, m²/Hz (0 outside the band).
pub fn road_psd_temporal(r: &IsoRoughness, spacing_m: f64, speed_mps: f64, f_hz: f64) -> f64 {
    let n = f_hz / speed_mps;
    let hi = r.n_max_cpm.min(0.5 / spacing_m);
    if n < r.n_min_cpm || n > hi || f_hz <= 0.0 {
        return 0.0;
    }
    r.gd(n) / speed_mps
}

/// Temporal band of the road, Hz.
pub fn road_band_hz(r: &IsoRoughness, spacing_m: f64, speed_mps: f64) -> (f64, f64) {
    (
        r.n_min_cpm * speed_mps,
        r.n_max_cpm.min(0.5 / spacing_m) * speed_mps,
    )
}

/// `S_y(f) = |H(f)|² S_u(f)` at `freq_hz`, output unit²/Hz.
pub fn predicted_psd(
    frf: &FrfModel,
    output: &FrfOutput,
    r: &IsoRoughness,
    spacing_m: f64,
    freq_hz: &[f64],
) -> anyhow::Result<Vec<f64>> {
    let input = FrfInput::all(frf.model);
    freq_hz
        .iter()
        .map(|&f| {
            let su = road_psd_temporal(r, spacing_m, frf.speed_mps, f);
            if su == 0.0 {
                return Ok(0.0);
            }
            Ok(frf.response(&input, output, f)?.norm_sqr() * su)
        })
        .collect()
}

/// Predicted RMS of `output`, `sqrt(∫ |H|² S_u df)` over the road band
/// (trapezoid on a log grid of `points` frequencies).
pub fn predicted_rms(
    frf: &FrfModel,
    output: &FrfOutput,
    r: &IsoRoughness,
    spacing_m: f64,
    points: usize,
) -> anyhow::Result<f64> {
    let (lo, hi) = road_band_hz(r, spacing_m, frf.speed_mps);
    let g = super::frf::log_grid(lo, hi, points.max(16))?;
    // interior points only, so that S_u is inside the band everywhere
    let s = predicted_psd(
        frf,
        output,
        r,
        spacing_m,
        &g.iter()
            .map(|f| f.clamp(lo * (1.0 + 1e-12), hi * (1.0 - 1e-12)))
            .collect::<Vec<_>>(),
    )?;
    let var: f64 = g
        .windows(2)
        .zip(s.windows(2))
        .map(|(f, y)| 0.5 * (y[0] + y[1]) * (f[1] - f[0]))
        .sum();
    Ok(var.sqrt())
}

/// One frequency band of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandComparison {
    pub lo_hz: f64,
    pub hi_hz: f64,
    /// ∫ S_y df over the band from the simulation (Welch), unit².
    pub simulated: f64,
    /// The same from the linear prediction, unit².
    pub predicted: f64,
    /// `10 log10(simulated / predicted)`, dB.
    pub difference_db: f64,
}

/// Simulated (Welch) and predicted PSD of one output on the Welch grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PsdComparison {
    pub output: String,
    /// Output unit²/Hz.
    pub unit: String,
    pub freq_hz: Vec<f64>,
    pub simulated: Vec<f64>,
    pub predicted: Vec<f64>,
    /// Octave bands (…, 0.5–1, 1–2, … Hz) inside the road band.
    pub bands: Vec<BandComparison>,
}

/// Welch PSD of `output` in a finished run (after `skip_s` seconds of
/// transient) next to the linear prediction for the ISO road `r`
/// (`spacing_m` = the road's sample spacing), linearised at the run's
/// equilibrium with the mean damper coefficients (tabulated dampers: the
/// mean secant slope at ±`table_speed_mps`, the preset's
/// `run.linearisation_speed_mps`). Octave bands with edges 2^k Hz entirely
/// inside the road band and below a quarter of the output sampling rate are
/// compared.
pub fn compare_psd(
    sim: &Simulation,
    run: &RunOutput,
    output: &FrfOutput,
    (r, spacing_m): (&IsoRoughness, f64),
    skip_s: f64,
    segment_len: usize,
    table_speed_mps: f64,
) -> anyhow::Result<PsdComparison> {
    if run.len() < 4 {
        bail!("the run has too few samples for a PSD");
    }
    let dt = run.time_s[1] - run.time_s[0];
    let fs = 1.0 / dt;
    let start = run.time_s.partition_point(|&t| t < skip_s);
    let y = output.series(&sim.model, run);
    let y = &y[start.min(y.len())..];
    if y.len() < segment_len {
        bail!(
            "after {skip_s} s the run has {} samples, fewer than one Welch segment ({segment_len})",
            y.len()
        );
    }
    let w = welch(y, fs, segment_len, 0.5);
    let lin = linearise(&sim.model, &sim.equilibrium, table_speed_mps);
    let frf = FrfModel {
        model: &sim.model,
        lin: &lin,
        speed_mps: sim.settings.speed_mps,
    };
    let pred = predicted_psd(&frf, output, r, spacing_m, &w.freq)?;
    let (lo, hi) = road_band_hz(r, spacing_m, sim.settings.speed_mps);
    let hi = hi.min(fs / 4.0);
    let df = if w.freq.len() > 1 {
        w.freq[1] - w.freq[0]
    } else {
        0.0
    };
    let mut bands = Vec::new();
    for k in -10..=12 {
        let (a, b) = (2f64.powi(k), 2f64.powi(k + 1));
        if a < lo || b > hi {
            continue;
        }
        let (mut s, mut p) = (0.0, 0.0);
        for i in 0..w.freq.len() {
            if w.freq[i] >= a && w.freq[i] < b {
                s += w.psd[i] * df;
                p += pred[i] * df;
            }
        }
        if p > 0.0 && s > 0.0 {
            bands.push(BandComparison {
                lo_hz: a,
                hi_hz: b,
                simulated: s,
                predicted: p,
                difference_db: 10.0 * (s / p).log10(),
            });
        }
    }
    Ok(PsdComparison {
        output: output.name.clone(),
        unit: if output.unit.contains('/') {
            format!("({})²/Hz", output.unit)
        } else {
            format!("{}²/Hz", output.unit)
        },
        freq_hz: w.freq,
        simulated: w.psd,
        predicted: pred,
        bands,
    })
}
