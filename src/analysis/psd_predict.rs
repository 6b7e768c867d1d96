//! Predicted response spectra of the linear model on an ISO 8608 road, and
//! their comparison with the Welch PSD of a simulated run.
//!
//! Conventions: one-sided PSDs. The temporal road PSD at speed v is
//! `S_u(f) = G_d(n = f / v) / v` (m²/Hz) inside the road's synthesis band
//! `n_min ≤ n ≤ n_max` (n_max clipped to the Nyquist frequency of the road's
//! sample spacing) and 0 outside; both tracks have it.
//!
//! `H_L` is the response to the left track driving the left-side tyres
//! ([`Tyre::side`](crate::model::Tyre)), `H_R` to the right track driving the
//! right-side ones, both with the wheelbase delay `e^{−iω lag/v}`. The
//! response PSD (output unit²/Hz) follows from how the right track is made
//! ([`RightTrack`], defined in [`crate::road::tracks`]):
//!
//! - default / same (identical tracks): `S_y = |H_L + H_R|² S_u`, i.e.
//!   `|H|² S_u` with H for one track under every tyre ([`FrfInput::all`]);
//! - shift by τ (the right track is the left one read `τ v` ahead, so
//!   `u_R(t) = u_L(t + τ)`): `S_y = |H_L + H_R e^{+iωτ}|² S_u`;
//! - independent (uncorrelated tracks): `S_y = (|H_L|² + |H_R|²) S_u`;
//! - coherent (right spectrum `R = γ L + sqrt(1 − γ²) N`, so the cross
//!   spectrum is `S_LR = γ S_u`, with γ of [`Coherence::for_roughness`] at
//!   the spatial frequency `n = f / v`):
//!   `S_y = (|H_L|² + |H_R|² + 2 γ Re(H_L conj(H_R))) S_u`.
//!
//! A one-sided model (quarter or half car: no right-side tyre) has `H_R = 0`
//! and `S_y = |H_L|² S_u` on any road. The prediction is exact for the
//! linear model in expectation; a simulation differs by its nonlinearity
//! (asymmetric dampers, tyre lift-off) and the scatter of the Welch estimate.

use std::f64::consts::TAU;

use anyhow::bail;
use nalgebra::Complex;
use serde::Serialize;

use super::frf::{FrfInput, FrfModel, FrfOutput};
use super::welch::welch;
use crate::model::Model;
use crate::model::linear::linearise;
use crate::road::Side;
use crate::road::iso8608::IsoRoughness;
use crate::road::spec::RoadSpec;
use crate::road::tracks::{Coherence, RightTrack};
use crate::solve::{RunOutput, Simulation};

/// An ISO 8608 road as the prediction needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct IsoRoad {
    pub roughness: IsoRoughness,
    /// Sample spacing of the synthesised profile, m.
    pub spacing_m: f64,
    /// How the right track relates to the left one.
    pub right: RightTrack,
}

impl IsoRoad {
    /// Identical left and right tracks.
    pub fn one_track(roughness: IsoRoughness, spacing_m: f64) -> Self {
        IsoRoad {
            roughness,
            spacing_m,
            right: RightTrack::Default,
        }
    }

    /// The formula of the predicted PSD for `model` on this road and what it
    /// assumes of the input, e.g. `(|H_L|² + |H_R|²) S_u (H_L, H_R: …)`.
    pub fn prediction(&self, model: &Model) -> String {
        let both = "H_L, H_R: left- and right-side tyres on their tracks, wheelbase delay";
        match Tracks::of(&self.right, Some(&self.roughness), model) {
            Tracks::One if has_right_tyres(model) => {
                "|H|² S_u (H: one track under every tyre, right = left, wheelbase delay)".into()
            }
            Tracks::One => "|H|² S_u (H: one track under every tyre, wheelbase delay)".into(),
            Tracks::Shift(tau) => format!(
                "|H_L + H_R e^(+iωτ)|² S_u (right track = left read τ = {tau} s ahead; {both})"
            ),
            Tracks::Independent => {
                format!("(|H_L|² + |H_R|²) S_u (independent right track; {both})")
            }
            Tracks::Coherent(c) => format!(
                "(|H_L|² + |H_R|² + 2γ Re(H_L H_R*)) S_u (coherent right track, γ(f/v) for track width {} m; {both})",
                c.track_width_m
            ),
        }
    }
}

/// The ISO 8608 road of a road spec (with its right track), if it is (a
/// two-track variant of) an ISO road.
pub fn iso_road(spec: &RoadSpec) -> Option<IsoRoad> {
    match spec {
        RoadSpec::Iso(iso) => Some(IsoRoad::one_track(iso.roughness, iso.spacing_m)),
        RoadSpec::TwoTrack { spec, right } => iso_road(spec).map(|r| IsoRoad {
            right: right.clone(),
            ..r
        }),
        _ => None,
    }
}

/// The ISO 8608 roughness and sample spacing of a road spec, if it is (a
/// two-track variant of) an ISO road; [`iso_road`] also gives the right track.
pub fn iso_roughness(spec: &RoadSpec) -> Option<(IsoRoughness, f64)> {
    iso_road(spec).map(|r| (r.roughness, r.spacing_m))
}

fn has_right_tyres(model: &Model) -> bool {
    model.tyres.iter().any(|t| t.side == Side::Right)
}

/// How the two tracks combine in the prediction.
#[derive(Debug, Clone, Copy)]
enum Tracks {
    /// Identical tracks, or no right-side tyre: `|H|² S_u`.
    One,
    /// Right = left `τ` s ahead.
    Shift(f64),
    Independent,
    Coherent(Coherence),
}

impl Tracks {
    /// The coherent track's coherence follows the road's roughness; without
    /// one it is taken as independent.
    fn of(right: &RightTrack, roughness: Option<&IsoRoughness>, model: &Model) -> Self {
        if !has_right_tyres(model) {
            return Tracks::One;
        }
        match (right, roughness) {
            (RightTrack::Default | RightTrack::Same, _) => Tracks::One,
            (RightTrack::Shift { shift_s }, _) => Tracks::Shift(*shift_s),
            (RightTrack::Independent, _) | (RightTrack::Coherent { .. }, None) => {
                Tracks::Independent
            }
            (RightTrack::Coherent { track_width_m }, Some(r)) => {
                Tracks::Coherent(Coherence::for_roughness(r, *track_width_m))
            }
        }
    }
}

/// The tyres of one side, driven with the wheelbase delay.
fn side_input(model: &Model, side: Side) -> FrfInput {
    FrfInput {
        tyres: (0..model.tyres.len())
            .filter(|&i| model.tyres[i].side == side)
            .collect(),
        delayed: true,
        label: format!(
            "road under the {} tyres (wheelbase delay)",
            match side {
                Side::Left => "left",
                Side::Right => "right",
            }
        ),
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

/// The response power per unit road PSD, `|H_eff(f)|² = S_y / S_u`, of a
/// model on two tracks made as `right` says (module docs): `|H|²` for one
/// track under every tyre, `|H_L + H_R e^{iωτ}|²` for a shifted right track,
/// and so on. The coherent track needs the road's roughness (its class sets
/// the coherence); without one it is taken as independent.
pub struct TrackGain {
    tracks: Tracks,
    all: FrfInput,
    left: FrfInput,
    right: FrfInput,
}

impl TrackGain {
    pub fn new(model: &Model, right: &RightTrack, roughness: Option<&IsoRoughness>) -> Self {
        TrackGain {
            tracks: Tracks::of(right, roughness, model),
            all: FrfInput::all(model),
            left: side_input(model, Side::Left),
            right: side_input(model, Side::Right),
        }
    }

    /// `|H_eff|²` of `output` at `f_hz`, output unit² per m².
    pub fn gain_sq(&self, frf: &FrfModel, output: &FrfOutput, f_hz: f64) -> anyhow::Result<f64> {
        if let Tracks::One = self.tracks {
            return Ok(frf.response(&self.all, output, f_hz)?.norm_sqr());
        }
        let hl = frf.response(&self.left, output, f_hz)?;
        let hr = frf.response(&self.right, output, f_hz)?;
        Ok(match self.tracks {
            Tracks::One => unreachable!(),
            Tracks::Shift(tau) => (hl + hr * Complex::from_polar(1.0, TAU * f_hz * tau)).norm_sqr(),
            Tracks::Independent => hl.norm_sqr() + hr.norm_sqr(),
            Tracks::Coherent(c) => {
                let g = c.gamma(f_hz / frf.speed_mps);
                hl.norm_sqr() + hr.norm_sqr() + 2.0 * g * (hl * hr.conj()).re
            }
        })
    }
}

/// The predicted response PSD `S_y(f)` at `freq_hz` on both tracks of
/// `road` (module docs), output unit²/Hz.
pub fn predicted_psd(
    frf: &FrfModel,
    output: &FrfOutput,
    road: &IsoRoad,
    freq_hz: &[f64],
) -> anyhow::Result<Vec<f64>> {
    let gain = TrackGain::new(frf.model, &road.right, Some(&road.roughness));
    freq_hz
        .iter()
        .map(|&f| {
            let su = road_psd_temporal(&road.roughness, road.spacing_m, frf.speed_mps, f);
            if su == 0.0 {
                return Ok(0.0);
            }
            Ok(gain.gain_sq(frf, output, f)? * su)
        })
        .collect()
}

/// Predicted RMS of `output`, `sqrt(∫ S_y df)` over the road band, `S_y`
/// as [`predicted_psd`] ([`predicted_power`] with a log grid of `points`
/// frequencies).
pub fn predicted_rms(
    frf: &FrfModel,
    output: &FrfOutput,
    road: &IsoRoad,
    points: usize,
) -> anyhow::Result<f64> {
    let (lo, hi) = road_band_hz(&road.roughness, road.spacing_m, frf.speed_mps);
    Ok(predicted_power(frf, output, road, lo, hi, points)?.sqrt())
}

/// `∫ S_y df` from `lo_hz` to `hi_hz` (output unit²), `S_y` as
/// [`predicted_psd`]: the trapezoid rule on a log grid of `points`
/// frequencies refined around each lightly damped mode. A mode's
/// resonance peak is about its half-power bandwidth `|Re λ| / π` wide
/// (0.02 Hz for a mode damped at 0.04 %), far narrower than any even grid
/// of a few thousand points; points at fractions and multiples of that
/// bandwidth on either side of the damped frequency catch its area.
pub fn predicted_power(
    frf: &FrfModel,
    output: &FrfOutput,
    road: &IsoRoad,
    lo_hz: f64,
    hi_hz: f64,
    points: usize,
) -> anyhow::Result<f64> {
    let mut g = super::frf::log_grid(lo_hz, hi_hz, points.max(16))?;
    for mode in super::modes::damped_modes(frf.model, frf.lin)? {
        let (f_d, half_width) = (
            mode.damped_frequency_hz,
            mode.eigenvalue_re.abs() / std::f64::consts::TAU,
        );
        if f_d <= 0.0 || half_width <= 0.0 || half_width > 0.05 * f_d {
            continue; // overdamped, undamped (no finite area) or broad
        }
        for k in -48i32..=48 {
            // offsets 0, ±b/8 … ±b (steps of b/8), then growing by 2^(1/4)
            // to ±2^5 b
            let x = if k.abs() <= 8 {
                k as f64 / 8.0
            } else {
                k.signum() as f64 * 2f64.powf((k.abs() - 8) as f64 / 8.0)
            };
            let f = f_d + x * half_width;
            if f > lo_hz && f < hi_hz {
                g.push(f);
            }
        }
    }
    g.sort_by(f64::total_cmp);
    g.dedup();
    // interior points only, so that S_u is inside the band everywhere
    let s = predicted_psd(
        frf,
        output,
        road,
        &g.iter()
            .map(|f| f.clamp(lo_hz * (1.0 + 1e-12), hi_hz * (1.0 - 1e-12)))
            .collect::<Vec<_>>(),
    )?;
    Ok(g.windows(2)
        .zip(s.windows(2))
        .map(|(f, y)| 0.5 * (y[0] + y[1]) * (f[1] - f[0]))
        .sum())
}

/// Frequencies of the log grid each octave band's prediction is
/// integrated on (before the points around its modes).
const BAND_POINTS: usize = 400;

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
    /// The formula of the prediction and the road input it assumes
    /// ([`IsoRoad::prediction`]).
    pub prediction: String,
    /// Octave bands (…, 0.5–1, 1–2, … Hz) inside the road band.
    pub bands: Vec<BandComparison>,
}

/// Welch PSD of `output` in a finished run (after `skip_s` seconds of
/// transient) next to the linear prediction for the ISO road `road` (both
/// tracks, module docs), linearised at the run's
/// equilibrium with the mean damper coefficients (tabulated dampers: the
/// mean secant slope at ±`table_speed_mps`, the preset's
/// `run.linearisation_speed_mps`). Octave bands with edges 2^k Hz entirely
/// inside the road band and below a quarter of the output sampling rate are
/// compared.
pub fn compare_psd(
    sim: &Simulation,
    run: &RunOutput,
    output: &FrfOutput,
    road: &IsoRoad,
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
    let pred = predicted_psd(&frf, output, road, &w.freq)?;
    let (lo, hi) = road_band_hz(&road.roughness, road.spacing_m, sim.settings.speed_mps);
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
        let (mut s, mut span) = (0.0, (f64::INFINITY, f64::NEG_INFINITY));
        for (&f, &sim_psd) in w.freq.iter().zip(&w.psd) {
            if f >= a && f < b {
                s += sim_psd * df;
                span = (span.0.min(f - 0.5 * df), span.1.max(f + 0.5 * df));
            }
        }
        // The prediction is integrated over the frequencies the band's
        // Welch bins stand for (each bin df wide about its centre), on its
        // own grid: a lightly damped mode's peak falls between the bins.
        let (from, to) = (span.0.max(lo), span.1.min(hi));
        let p = if from < to {
            predicted_power(&frf, output, road, from, to, BAND_POINTS)?
        } else {
            0.0
        };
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
        prediction: road.prediction(&sim.model),
        bands,
    })
}
