//! ISO 2631-1 whole-body vibration: frequency weightings Wk and Wd, weighted
//! RMS, running RMS (MTVV), vibration dose value (VDV), crest factor and the
//! comfort scale of Annex C (MODELS.md §8).
//!
//! # Weighting
//!
//! `W(s) = H_h(s) · H_l(s) · H_t(s) · H_s(s)` (ISO 2631-1:1997 Annex A, the
//! same definition as ISO 8041):
//!
//! - band limit, high pass `H_h = s² / (s² + ω1 s/Q1 + ω1²)`, f1 = 0.4 Hz;
//! - band limit, low pass `H_l = ω2² / (s² + ω2 s/Q2 + ω2²)`, f2 = 100 Hz,
//!   Q1 = Q2 = 1/√2;
//! - a–v transition `H_t = (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²)`;
//! - upward step `H_s = (1 + s/(Q5 ω5) + s²/ω5²) / (1 + s/(Q6 ω6) + s²/ω6²) · (ω5/ω6)²`.
//!
//! Wk (vertical): f3 = f4 = 12.5 Hz, Q4 = 0.63, f5 = 2.37 Hz, Q5 = 0.91,
//! f6 = 3.35 Hz, Q6 = 0.91. Wd (horizontal): f3 = f4 = 2.0 Hz, Q4 = 0.63, no
//! step. `ω = 2π f`.
//!
//! # Time-domain filter
//!
//! [`weight_signal`] applies the weighting as four cascaded biquads, one per
//! section, each discretised by the bilinear transform with frequency
//! pre-warping and run in direct form II transposed, from rest (zero initial
//! state: the 0.4 Hz high pass needs a few seconds, ~1.8 s per e-fold, to
//! forget the start). Pre-warp frequencies: the high pass at f1, the low pass
//! at f2, the upward step at √(f5 f6), and the a–v transition — whose −1
//! slope above f4 makes it the section most sensitive to the bilinear
//! frequency warping — at `min(0.045 fs, 45 Hz)` (but not below f4). That
//! choice minimises the worst magnitude error over 0.5–80 Hz at fs = 1 kHz
//! (computed: 0.73 % for Wk, 0.72 % for Wd; pre-warping every section at its
//! own corner gives 1.35 %).
//!
//! Below fs = 250 Hz ([`MIN_IIR_SAMPLE_RATE_HZ`]) the 100 Hz band limit is at
//! or above 0.4 fs, where a bilinear biquad is badly distorted, so
//! [`weight_signal`] switches to [`weight_signal_fft`]: the exact analog
//! response `W(j2πf)` (magnitude and phase) applied to the zero-padded FFT of
//! the signal, which is a linear (not circular) convolution with the causal
//! impulse response up to the padding length (8 s, against the 0.56 s time
//! constant of the slowest pole).
//!
//! # Metrics
//!
//! - weighted RMS `a_w = sqrt(mean(a_w(t)²))` (m/s²);
//! - MTVV: maximum of the running RMS with linear integration over τ = 1 s,
//!   `a_w(t0) = sqrt(1/τ ∫_{t0-τ}^{t0} a_w² dt)` (ISO 2631-1 6.3.1), the
//!   signal taken as zero before its start (so a record shorter than τ reads
//!   below its RMS, as the definition implies);
//! - VDV `= (∫ a_w⁴ dt)^(1/4)` (m/s^1.75), rectangle rule;
//! - crest factor = max |a_w| / a_w (ISO 2631-1 6.2.1); the basic method is
//!   considered sufficient up to 9.
//!
//! Empty input gives zeros; non-positive sample rates give zeros.

use std::f64::consts::{PI, SQRT_2};
use std::fmt;

use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;

use super::stats;

/// Frequency weightings of ISO 2631-1 implemented here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Weighting {
    /// Vertical (z) whole-body vibration, seated/standing/recumbent.
    Wk,
    /// Horizontal (x, y) whole-body vibration.
    Wd,
}

/// Corner frequencies and quality factors of one weighting (Hz, -).
/// `f5`/`f6` are `None` when the weighting has no upward step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightingParams {
    pub f1_hz: f64,
    pub f2_hz: f64,
    pub q1: f64,
    pub q2: f64,
    pub f3_hz: f64,
    pub f4_hz: f64,
    pub q4: f64,
    /// Upward step `(f5, Q5, f6, Q6)`.
    pub step: Option<(f64, f64, f64, f64)>,
}

impl Weighting {
    /// The parameters of ISO 2631-1 Table A.1 (MODELS §8).
    pub fn params(self) -> WeightingParams {
        let q = 1.0 / SQRT_2;
        match self {
            Weighting::Wk => WeightingParams {
                f1_hz: 0.4,
                f2_hz: 100.0,
                q1: q,
                q2: q,
                f3_hz: 12.5,
                f4_hz: 12.5,
                q4: 0.63,
                step: Some((2.37, 0.91, 3.35, 0.91)),
            },
            Weighting::Wd => WeightingParams {
                f1_hz: 0.4,
                f2_hz: 100.0,
                q1: q,
                q2: q,
                f3_hz: 2.0,
                f4_hz: 2.0,
                q4: 0.63,
                step: None,
            },
        }
    }
}

/// A second-order analog section `(b2 s² + b1 s + b0) / (a2 s² + a1 s + a0)`
/// with the frequency (rad/s) at which the bilinear transform is pre-warped.
#[derive(Debug, Clone, Copy)]
struct AnalogSection {
    b: [f64; 3],
    a: [f64; 3],
    prewarp_rad_s: f64,
}

impl AnalogSection {
    fn response(&self, s: Complex64) -> Complex64 {
        let [b2, b1, b0] = self.b;
        let [a2, a1, a0] = self.a;
        (s * s * b2 + s * b1 + b0) / (s * s * a2 + s * a1 + a0)
    }
}

/// The analog sections of a weighting. `fs_hz` only sets the pre-warp
/// frequency of the a–v transition (see the module docs).
fn analog_sections(w: Weighting, fs_hz: f64) -> Vec<AnalogSection> {
    let p = w.params();
    let tau = 2.0 * PI;
    let w1 = tau * p.f1_hz;
    let w2 = tau * p.f2_hz;
    let w3 = tau * p.f3_hz;
    let w4 = tau * p.f4_hz;
    let transition_prewarp_hz = (0.045 * fs_hz).min(45.0).max(p.f4_hz);
    let mut out = vec![
        AnalogSection {
            b: [1.0, 0.0, 0.0],
            a: [1.0, w1 / p.q1, w1 * w1],
            prewarp_rad_s: w1,
        },
        AnalogSection {
            b: [0.0, 0.0, w2 * w2],
            a: [1.0, w2 / p.q2, w2 * w2],
            prewarp_rad_s: w2,
        },
        AnalogSection {
            b: [0.0, 1.0 / w3, 1.0],
            a: [1.0 / (w4 * w4), 1.0 / (p.q4 * w4), 1.0],
            prewarp_rad_s: tau * transition_prewarp_hz,
        },
    ];
    if let Some((f5, q5, f6, q6)) = p.step {
        let w5 = tau * f5;
        let w6 = tau * f6;
        let g = (w5 / w6) * (w5 / w6);
        out.push(AnalogSection {
            b: [g / (w5 * w5), g / (q5 * w5), g],
            a: [1.0 / (w6 * w6), 1.0 / (q6 * w6), 1.0],
            prewarp_rad_s: (w5 * w6).sqrt(),
        });
    }
    out
}

/// Complex analog response `W(j 2π f)` of a weighting.
pub fn weighting_response(w: Weighting, f_hz: f64) -> Complex64 {
    let s = Complex64::new(0.0, 2.0 * PI * f_hz);
    analog_sections(w, 1.0)
        .iter()
        .fold(Complex64::new(1.0, 0.0), |h, sec| h * sec.response(s))
}

/// Weighting factor `|W(j 2π f)|` (-) at frequency `f_hz`.
pub fn weighting_gain(w: Weighting, f_hz: f64) -> f64 {
    weighting_response(w, f_hz).norm()
}

/// A digital biquad `(b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)`, run in
/// direct form II transposed.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
}

impl Biquad {
    /// Bilinear transform `s = K (1 - z⁻¹)/(1 + z⁻¹)` with
    /// `K = ω_p / tan(ω_p T / 2)` (pre-warped at `ω_p`).
    fn bilinear(sec: &AnalogSection, fs_hz: f64) -> Self {
        let t = 1.0 / fs_hz;
        let k = sec.prewarp_rad_s / (sec.prewarp_rad_s * t / 2.0).tan();
        let k2 = k * k;
        let [b2, b1, b0] = sec.b;
        let [a2, a1, a0] = sec.a;
        let n0 = b2 * k2 + b1 * k + b0;
        let n1 = 2.0 * (b0 - b2 * k2);
        let n2 = b2 * k2 - b1 * k + b0;
        let d0 = a2 * k2 + a1 * k + a0;
        let d1 = 2.0 * (a0 - a2 * k2);
        let d2 = a2 * k2 - a1 * k + a0;
        Biquad {
            b0: n0 / d0,
            b1: n1 / d0,
            b2: n2 / d0,
            a1: d1 / d0,
            a2: d2 / d0,
        }
    }

    /// One sample through the section (direct form II transposed, state z1, z2).
    #[inline(always)]
    fn step(&self, input: f64, z1: &mut f64, z2: &mut f64) -> f64 {
        let y = self.b0 * input + *z1;
        *z1 = self.b1 * input - self.a1 * y + *z2;
        *z2 = self.b2 * input - self.a2 * y;
        y
    }
}

/// Below this sample rate [`weight_signal`] uses [`weight_signal_fft`].
pub const MIN_IIR_SAMPLE_RATE_HZ: f64 = 250.0;

/// Frequency-weighted acceleration (m/s²) of `accel` (m/s²) sampled at
/// `fs_hz`: the IIR cascade [`weight_signal_iir`] for `fs_hz >= 250 Hz`,
/// otherwise [`weight_signal_fft`]. Empty output for empty input or a
/// non-positive sample rate.
pub fn weight_signal(w: Weighting, accel: &[f64], fs_hz: f64) -> Vec<f64> {
    if fs_hz >= MIN_IIR_SAMPLE_RATE_HZ {
        weight_signal_iir(w, accel, fs_hz)
    } else {
        weight_signal_fft(w, accel, fs_hz)
    }
}

/// Time-domain weighting: cascaded pre-warped bilinear biquads (DF2T), zero
/// initial state. Meant for `fs_hz >= 250 Hz`; accuracy at fs = 1 kHz is
/// better than 1 % in magnitude over 0.5–80 Hz (module docs). Empty output
/// for empty input or a non-positive / non-finite sample rate; the low pass
/// is skipped if `f2 >= 0.49 fs` (it cannot be represented).
pub fn weight_signal_iir(w: Weighting, accel: &[f64], fs_hz: f64) -> Vec<f64> {
    if accel.is_empty() || !positive(fs_hz) || !fs_hz.is_finite() {
        return Vec::new();
    }
    let sections: Vec<Biquad> = analog_sections(w, fs_hz)
        .iter()
        .filter(|sec| sec.prewarp_rad_s / (2.0 * PI) < 0.49 * fs_hz)
        .map(|sec| Biquad::bilinear(sec, fs_hz))
        .collect();
    // The whole cascade sample by sample (the same arithmetic as filtering
    // section after section): the sections' recursions overlap in the CPU
    // instead of each waiting on its own previous sample.
    let mut state = vec![(0.0, 0.0); sections.len()];
    accel
        .iter()
        .map(|&a| {
            let mut v = a;
            for (b, (z1, z2)) in sections.iter().zip(state.iter_mut()) {
                v = b.step(v, z1, z2);
            }
            v
        })
        .collect()
}

/// Zero padding of [`weight_signal_fft`] (s).
const FFT_PADDING_S: f64 = 8.0;

/// Frequency-domain weighting: multiplies the FFT of the zero-padded signal
/// by the exact analog response `W(j2πf)` (conjugate-symmetric, so the
/// output is real) and returns the first `accel.len()` samples. Equivalent
/// to causal filtering from rest up to the 8 s padding. Works at any sample
/// rate; cost O(N log N) and memory for the padded length. Empty output for
/// empty input or a non-positive sample rate.
pub fn weight_signal_fft(w: Weighting, accel: &[f64], fs_hz: f64) -> Vec<f64> {
    if accel.is_empty() || !positive(fs_hz) || !fs_hz.is_finite() {
        return Vec::new();
    }
    let n = accel.len();
    let padded = n + (FFT_PADDING_S * fs_hz).ceil() as usize;
    let mut buf: Vec<Complex64> = accel
        .iter()
        .map(|&v| Complex64::new(v, 0.0))
        .chain(std::iter::repeat(Complex64::new(0.0, 0.0)))
        .take(padded)
        .collect();
    let mut planner = FftPlanner::<f64>::new();
    planner.plan_fft_forward(padded).process(&mut buf);
    let df = fs_hz / padded as f64;
    buf[0] *= weighting_response(w, 0.0).re; // 0 (high pass)
    for k in 1..=padded / 2 {
        let h = weighting_response(w, k as f64 * df);
        if 2 * k == padded {
            // Nyquist bin of an even length: keep it real.
            buf[k] *= h.norm() * h.re.signum();
        } else {
            buf[k] *= h;
            buf[padded - k] *= h.conj();
        }
    }
    planner.plan_fft_inverse(padded).process(&mut buf);
    let scale = 1.0 / padded as f64;
    buf[..n].iter().map(|c| c.re * scale).collect()
}

/// Running RMS with linear integration over `tau_s`, sample by sample:
/// `sqrt(Σ_{window} x² / (τ fs))` over the last `round(τ fs)` samples
/// (at least one), the signal taken as zero before its start.
pub fn running_rms(x: &[f64], fs_hz: f64, tau_s: f64) -> Vec<f64> {
    if x.is_empty() || !positive(fs_hz) || !positive(tau_s) {
        return Vec::new();
    }
    let window = ((tau_s * fs_hz).round() as usize).max(1);
    let mut out = Vec::with_capacity(x.len());
    let mut sum = 0.0;
    for i in 0..x.len() {
        sum += x[i] * x[i];
        if i >= window {
            sum -= x[i - window] * x[i - window];
        }
        // Guard against tiny negative sums from cancellation.
        out.push((sum.max(0.0) / window as f64).sqrt());
    }
    out
}

/// Vibration dose value `(Σ x⁴ / fs)^(1/4)` (m/s^1.75 for x in m/s²).
pub fn vdv(x: &[f64], fs_hz: f64) -> f64 {
    if x.is_empty() || !positive(fs_hz) {
        return 0.0;
    }
    (x.iter().map(|v| (v * v) * (v * v)).sum::<f64>() / fs_hz).powf(0.25)
}

/// Comfort reactions of ISO 2631-1 Annex C (C.2.3) to the overall weighted
/// RMS acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ComfortLabel {
    /// < 0.315 m/s².
    NotUncomfortable,
    /// 0.315–0.63 m/s².
    ALittleUncomfortable,
    /// 0.5–1 m/s².
    FairlyUncomfortable,
    /// 0.8–1.6 m/s².
    Uncomfortable,
    /// 1.25–2.5 m/s².
    VeryUncomfortable,
    /// > 2 m/s².
    ExtremelyUncomfortable,
}

impl ComfortLabel {
    /// Lower bounds of the Annex C ranges (m/s²), in the order of the variants.
    pub const LOWER_BOUNDS_MPS2: [f64; 6] = [0.0, 0.315, 0.5, 0.8, 1.25, 2.0];

    /// The label for a weighted RMS acceleration `a_w` (m/s²).
    ///
    /// The Annex C ranges overlap (e.g. 0.5–0.63 m/s² is both "a little" and
    /// "fairly uncomfortable"). Rule used here: the label of the highest
    /// range whose lower bound is reached (`a_w >= bound`); so 0.55 m/s²
    /// reads "fairly uncomfortable". [`ComfortLabel::ranges_containing`] lists
    /// every range that contains a value.
    pub fn from_weighted_rms(a_w_mps2: f64) -> Self {
        use ComfortLabel::*;
        const ORDER: [ComfortLabel; 6] = [
            NotUncomfortable,
            ALittleUncomfortable,
            FairlyUncomfortable,
            Uncomfortable,
            VeryUncomfortable,
            ExtremelyUncomfortable,
        ];
        let mut label = NotUncomfortable;
        for (bound, l) in Self::LOWER_BOUNDS_MPS2.iter().zip(ORDER) {
            if a_w_mps2 >= *bound {
                label = l;
            }
        }
        label
    }

    /// Every Annex C range containing `a_w` (one or two labels), lowest first.
    pub fn ranges_containing(a_w_mps2: f64) -> Vec<ComfortLabel> {
        use ComfortLabel::*;
        let ranges = [
            (NotUncomfortable, f64::NEG_INFINITY, 0.315),
            (ALittleUncomfortable, 0.315, 0.63),
            (FairlyUncomfortable, 0.5, 1.0),
            (Uncomfortable, 0.8, 1.6),
            (VeryUncomfortable, 1.25, 2.5),
            (ExtremelyUncomfortable, 2.0, f64::INFINITY),
        ];
        ranges
            .iter()
            .filter(|(_, lo, hi)| a_w_mps2 >= *lo && a_w_mps2 < *hi)
            .map(|r| r.0)
            .collect()
    }

    /// The wording of the standard.
    pub fn as_str(self) -> &'static str {
        match self {
            ComfortLabel::NotUncomfortable => "not uncomfortable",
            ComfortLabel::ALittleUncomfortable => "a little uncomfortable",
            ComfortLabel::FairlyUncomfortable => "fairly uncomfortable",
            ComfortLabel::Uncomfortable => "uncomfortable",
            ComfortLabel::VeryUncomfortable => "very uncomfortable",
            ComfortLabel::ExtremelyUncomfortable => "extremely uncomfortable",
        }
    }
}

impl fmt::Display for ComfortLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// ISO 2631-1 comfort summary of one acceleration signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComfortStats {
    /// Length of the record (s).
    pub duration_s: f64,
    /// RMS of the unweighted acceleration (m/s²).
    pub rms_mps2: f64,
    /// Weighted RMS a_w (m/s²).
    pub weighted_rms_mps2: f64,
    /// Largest |a_w(t)| (m/s²).
    pub weighted_peak_mps2: f64,
    /// Vibration dose value of the weighted signal (m/s^1.75).
    pub vdv_mps175: f64,
    /// Peak / RMS of the weighted signal (-); 0 when the RMS is 0.
    pub crest_factor: f64,
    /// Maximum transient vibration value, running RMS over 1 s (m/s²).
    pub mtvv_mps2: f64,
    /// MTVV / a_w (-); ISO 2631-1 6.3.3 suggests the additional methods
    /// when it exceeds 1.5. 0 when a_w is 0.
    pub mtvv_ratio: f64,
    /// VDV / (a_w T^(1/4)) (-); the threshold of 6.3.3 is 1.75. 0 when a_w
    /// or T is 0.
    pub vdv_ratio: f64,
    /// Annex C label of a_w (rule: [`ComfortLabel::from_weighted_rms`]).
    pub label: ComfortLabel,
}

/// Integration time of the running RMS for the MTVV (s).
pub const MTVV_INTEGRATION_S: f64 = 1.0;

/// Weighted RMS, VDV, crest factor, MTVV and comfort label of an
/// acceleration record `accel_mps2` sampled at `fs_hz`, weighted with `w`
/// (via [`weight_signal`], from rest; [`comfort_stats_after`] weights a
/// lead-in without counting it).
/// Empty input or a non-positive sample rate gives zeros and
/// "not uncomfortable".
pub fn comfort_stats(accel_mps2: &[f64], fs_hz: f64, w: Weighting) -> ComfortStats {
    comfort_stats_after(accel_mps2, 0, fs_hz, w)
}

/// [`comfort_stats`] of the samples after the first `lead_in` of
/// `accel_mps2` (all of them when `lead_in` is 0): the weighting runs from
/// rest at the record's start, through the lead-in, and the statistics —
/// weighted and unweighted RMS, peak, VDV, the MTVV (the largest running
/// RMS at the rest's samples, which at its start integrates the lead-in's
/// last second) and duration — are of the rest alone. A metric window's figures, so the weighting's start-up transient
/// lies at the start of the run instead of the window's. Zeros when nothing
/// is left after the lead-in.
pub fn comfort_stats_after(
    accel_mps2: &[f64],
    lead_in: usize,
    fs_hz: f64,
    w: Weighting,
) -> ComfortStats {
    let lead_in = lead_in.min(accel_mps2.len());
    if let Some(mut acc) = ComfortAccumulator::new(w, fs_hz) {
        let (before, after) = accel_mps2.split_at(lead_in);
        for &a in before {
            acc.warm(a);
        }
        for &a in after {
            acc.push(a);
        }
        return acc.finish();
    }
    let weighted_all = weight_signal(w, accel_mps2, fs_hz);
    let aw = weighted_all.get(lead_in..).unwrap_or(&[]);
    let weighted = WeightedSummary {
        rms: stats::rms(aw),
        peak: stats::max_abs(aw),
        vdv: vdv(aw, fs_hz),
        // The running RMS integrates the second before the window too.
        mtvv: stats::max(
            running_rms(&weighted_all, fs_hz, MTVV_INTEGRATION_S)
                .get(lead_in..)
                .unwrap_or(&[]),
        ),
    };
    let rms = if aw.is_empty() {
        0.0
    } else {
        stats::rms(&accel_mps2[lead_in..])
    };
    stats_of(aw.len(), fs_hz, rms, &weighted)
}

/// The comfort statistics of `n` samples at `fs_hz` with unweighted RMS
/// `rms_mps2` and the weighted signal's summary.
fn stats_of(n: usize, fs_hz: f64, rms_mps2: f64, weighted: &WeightedSummary) -> ComfortStats {
    let duration_s = if fs_hz > 0.0 { n as f64 / fs_hz } else { 0.0 };
    let &WeightedSummary {
        rms: weighted_rms_mps2,
        peak: weighted_peak_mps2,
        vdv: vdv_mps175,
        mtvv: mtvv_mps2,
    } = weighted;
    ComfortStats {
        duration_s,
        rms_mps2,
        weighted_rms_mps2,
        weighted_peak_mps2,
        vdv_mps175,
        crest_factor: if positive(weighted_rms_mps2) {
            weighted_peak_mps2 / weighted_rms_mps2
        } else {
            0.0
        },
        mtvv_mps2,
        mtvv_ratio: if positive(weighted_rms_mps2) {
            mtvv_mps2 / weighted_rms_mps2
        } else {
            0.0
        },
        vdv_ratio: if positive(weighted_rms_mps2) && positive(duration_s) {
            vdv_mps175 / (weighted_rms_mps2 * duration_s.powf(0.25))
        } else {
            0.0
        },
        label: ComfortLabel::from_weighted_rms(weighted_rms_mps2),
    }
}

/// RMS, peak, VDV and MTVV of a weighted signal.
struct WeightedSummary {
    rms: f64,
    peak: f64,
    vdv: f64,
    mtvv: f64,
}

/// [`comfort_stats`] sample by sample for sample rates of at least
/// [`MIN_IIR_SAMPLE_RATE_HZ`]: [`weight_signal_iir`] followed by the RMS,
/// peak, VDV and 1 s running RMS of its output, without storing the
/// weighted signal (the same arithmetic in the same order as the functions
/// one by one: the results are identical). The solver's reductions use it.
#[derive(Debug, Clone)]
pub struct ComfortAccumulator {
    fs_hz: f64,
    sections: Vec<Biquad>,
    state: Vec<(f64, f64)>,
    /// The running RMS's window of the last weighted samples, and where
    /// the next one goes.
    recent: Vec<f64>,
    slot: usize,
    /// Samples counted, and samples weighted (those warmed with them).
    n: usize,
    seen: usize,
    sum_raw_sq: f64,
    sum_sq: f64,
    peak: f64,
    sum_fourth: f64,
    running_sq: f64,
    /// The largest windowed sum of squares: the MTVV is its RMS (the root
    /// and the division are monotonic, so the largest RMS is the RMS of
    /// the largest sum, bit for bit).
    max_running_sq: f64,
}

impl ComfortAccumulator {
    /// `None` below [`MIN_IIR_SAMPLE_RATE_HZ`] (or for a rate that is not
    /// positive and finite): the weighting then needs the whole record.
    pub fn new(w: Weighting, fs_hz: f64) -> Option<Self> {
        if !(fs_hz >= MIN_IIR_SAMPLE_RATE_HZ && fs_hz.is_finite()) {
            return None;
        }
        let sections: Vec<Biquad> = analog_sections(w, fs_hz)
            .iter()
            .filter(|sec| sec.prewarp_rad_s / (2.0 * PI) < 0.49 * fs_hz)
            .map(|sec| Biquad::bilinear(sec, fs_hz))
            .collect();
        let window = ((MTVV_INTEGRATION_S * fs_hz).round() as usize).max(1);
        Some(ComfortAccumulator {
            fs_hz,
            state: vec![(0.0, 0.0); sections.len()],
            sections,
            recent: vec![0.0; window],
            slot: 0,
            n: 0,
            seen: 0,
            sum_raw_sq: 0.0,
            sum_sq: 0.0,
            peak: 0.0,
            sum_fourth: 0.0,
            running_sq: 0.0,
            max_running_sq: f64::NEG_INFINITY,
        })
    }

    /// One acceleration sample (m/s²).
    #[inline]
    pub fn push(&mut self, a: f64) {
        let v = self.weigh(a);
        self.sum_raw_sq += a * a;
        self.sum_sq += v * v;
        self.peak = self.peak.max(v.abs());
        self.sum_fourth += (v * v) * (v * v);
        self.run_window(v);
        self.max_running_sq = self.max_running_sq.max(self.running_sq.max(0.0));
        self.n += 1;
    }

    /// The running RMS's window moved on by the weighted sample `v`.
    #[inline(always)]
    fn run_window(&mut self, v: f64) {
        let window = self.recent.len();
        let slot = &mut self.recent[self.slot];
        self.running_sq += v * v;
        if self.seen >= window {
            self.running_sq -= *slot * *slot;
        }
        *slot = v;
        self.slot += 1;
        if self.slot == window {
            self.slot = 0;
        }
        self.seen += 1;
    }

    /// One acceleration sample (m/s²) through the weighting only, counted
    /// in no statistic: a sample before the metric window, which the
    /// weighting has to see from the start of the record (those before the
    /// first [`push`](Self::push)). It enters the running RMS's window, so
    /// that the MTVV at the metric window's start integrates the second
    /// before it, as the weighted signal has it.
    #[inline]
    pub fn warm(&mut self, a: f64) {
        let v = self.weigh(a);
        self.run_window(v);
    }

    /// The weighted value of `a`, the filter's state advanced.
    #[inline(always)]
    fn weigh(&mut self, a: f64) -> f64 {
        let mut v = a;
        for (b, (z1, z2)) in self.sections.iter().zip(self.state.iter_mut()) {
            v = b.step(v, z1, z2);
        }
        v
    }

    pub fn finish(&self) -> ComfortStats {
        if self.n == 0 {
            return stats_of(0, self.fs_hz, 0.0, &WeightedSummary::zero());
        }
        let nf = self.n as f64;
        let weighted = WeightedSummary {
            rms: (self.sum_sq / nf).sqrt(),
            peak: self.peak,
            vdv: (self.sum_fourth / self.fs_hz).powf(0.25),
            mtvv: (self.max_running_sq.max(0.0) / self.recent.len() as f64).sqrt(),
        };
        stats_of(self.n, self.fs_hz, (self.sum_raw_sq / nf).sqrt(), &weighted)
    }
}

/// Two [`ComfortAccumulator`]s side by side, in the two lanes of an SSE2
/// register (a vehicle's comfort channels share the weighting and the
/// rate): each lane does the accumulator's arithmetic in the same order,
/// so the results are the same bit for bit, for about half the
/// instructions.
#[derive(Debug, Clone)]
pub struct ComfortPair {
    fs_hz: f64,
    sections: Vec<Biquad>,
    /// Per section, (z1, z2) of both lanes.
    state: Vec<[[f64; 2]; 2]>,
    recent: Vec<[f64; 2]>,
    slot: usize,
    /// Samples counted, and samples weighted (those warmed with them).
    n: usize,
    seen: usize,
    sum_raw_sq: [f64; 2],
    sum_sq: [f64; 2],
    peak: [f64; 2],
    sum_fourth: [f64; 2],
    running_sq: [f64; 2],
    max_running_sq: [f64; 2],
}

impl ComfortPair {
    /// As [`ComfortAccumulator::new`], for two channels.
    pub fn new(w: Weighting, fs_hz: f64) -> Option<Self> {
        ComfortAccumulator::new(w, fs_hz).map(|one| Self::like(&one))
    }

    /// Two channels weighted as `one` is, from the start.
    pub fn like(one: &ComfortAccumulator) -> Self {
        ComfortPair {
            fs_hz: one.fs_hz,
            state: vec![[[0.0; 2]; 2]; one.sections.len()],
            sections: one.sections.clone(),
            recent: vec![[0.0; 2]; one.recent.len()],
            slot: 0,
            n: 0,
            seen: 0,
            sum_raw_sq: [0.0; 2],
            sum_sq: [0.0; 2],
            peak: [0.0; 2],
            sum_fourth: [0.0; 2],
            running_sq: [0.0; 2],
            max_running_sq: [f64::NEG_INFINITY; 2],
        }
    }

    /// One acceleration sample of each channel (m/s²).
    #[cfg(target_arch = "x86_64")]
    #[inline]
    pub fn push(&mut self, a: [f64; 2]) {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64; the loads and stores are of
        // [f64; 2] values.
        unsafe {
            let load = |x: &[f64; 2]| _mm_loadu_pd(x.as_ptr());
            let x = load(&a);
            let v = self.weigh(x);
            let add = |acc: &mut [f64; 2], x: __m128d| {
                _mm_storeu_pd(acc.as_mut_ptr(), _mm_add_pd(load(acc), x))
            };
            let vv = _mm_mul_pd(v, v);
            add(&mut self.sum_raw_sq, _mm_mul_pd(x, x));
            add(&mut self.sum_sq, vv);
            // `peak.max(|v|)`: |v| where it is larger, else the peak (also
            // for a NaN).
            let abs = _mm_andnot_pd(_mm_set1_pd(-0.0), v);
            _mm_storeu_pd(self.peak.as_mut_ptr(), _mm_max_pd(abs, load(&self.peak)));
            add(&mut self.sum_fourth, _mm_mul_pd(vv, vv));
            let running = self.run_window(v, vv);
            let positive = _mm_max_pd(running, _mm_setzero_pd());
            let most = _mm_max_pd(positive, load(&self.max_running_sq));
            _mm_storeu_pd(self.max_running_sq.as_mut_ptr(), most);
        }
        self.n += 1;
    }

    /// Both running RMS windows moved on by the weighted samples `v`
    /// (`vv` = v²; `ComfortAccumulator::run_window`); their sums.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_window(
        &mut self,
        v: std::arch::x86_64::__m128d,
        vv: std::arch::x86_64::__m128d,
    ) -> std::arch::x86_64::__m128d {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64; the loads and stores are of
        // [f64; 2] values.
        unsafe {
            let load = |x: &[f64; 2]| _mm_loadu_pd(x.as_ptr());
            let window = self.recent.len();
            let slot = &mut self.recent[self.slot];
            let mut running = _mm_add_pd(load(&self.running_sq), vv);
            if self.seen >= window {
                let old = load(slot);
                running = _mm_sub_pd(running, _mm_mul_pd(old, old));
            }
            _mm_storeu_pd(self.running_sq.as_mut_ptr(), running);
            _mm_storeu_pd(slot.as_mut_ptr(), v);
            self.advance();
            running
        }
    }

    /// Both lanes through the weighting (`ComfortAccumulator::weigh`).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn weigh(&mut self, x: std::arch::x86_64::__m128d) -> std::arch::x86_64::__m128d {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64; the loads and stores are of
        // [f64; 2] values.
        unsafe {
            let load = |x: &[f64; 2]| _mm_loadu_pd(x.as_ptr());
            let mut v = x;
            for (b, [z1, z2]) in self.sections.iter().zip(self.state.iter_mut()) {
                // `Biquad::step`.
                let y = _mm_add_pd(_mm_mul_pd(_mm_set1_pd(b.b0), v), load(z1));
                let bx = _mm_mul_pd(_mm_set1_pd(b.b1), v);
                let n1 = _mm_add_pd(_mm_sub_pd(bx, _mm_mul_pd(_mm_set1_pd(b.a1), y)), load(z2));
                let n2 = _mm_sub_pd(
                    _mm_mul_pd(_mm_set1_pd(b.b2), v),
                    _mm_mul_pd(_mm_set1_pd(b.a2), y),
                );
                _mm_storeu_pd(z1.as_mut_ptr(), n1);
                _mm_storeu_pd(z2.as_mut_ptr(), n2);
                v = y;
            }
            v
        }
    }

    /// One acceleration sample of each channel through the weighting only,
    /// as [`ComfortAccumulator::warm`].
    #[cfg(target_arch = "x86_64")]
    #[inline]
    pub fn warm(&mut self, a: [f64; 2]) {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64; the load is of a [f64; 2].
        let v = self.weigh(unsafe { _mm_loadu_pd(a.as_ptr()) });
        self.run_window(v, unsafe { _mm_mul_pd(v, v) });
    }

    /// Both lanes through the weighting (`ComfortAccumulator::weigh`).
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    fn weigh(&mut self, a: [f64; 2]) -> [f64; 2] {
        let mut v = a;
        for (b, [z1, z2]) in self.sections.iter().zip(self.state.iter_mut()) {
            for l in 0..2 {
                v[l] = b.step(v[l], &mut z1[l], &mut z2[l]);
            }
        }
        v
    }

    /// One acceleration sample of each channel through the weighting only,
    /// as [`ComfortAccumulator::warm`].
    #[cfg(not(target_arch = "x86_64"))]
    #[inline]
    pub fn warm(&mut self, a: [f64; 2]) {
        let v = self.weigh(a);
        self.run_window(v);
    }

    /// Both running RMS windows moved on by the weighted samples `v`
    /// (`ComfortAccumulator::run_window`).
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    fn run_window(&mut self, v: [f64; 2]) {
        let window = self.recent.len();
        let slot = &mut self.recent[self.slot];
        for l in 0..2 {
            self.running_sq[l] += v[l] * v[l];
            if self.seen >= window {
                self.running_sq[l] -= slot[l] * slot[l];
            }
            slot[l] = v[l];
        }
        self.advance();
    }

    /// One acceleration sample of each channel (m/s²).
    #[cfg(not(target_arch = "x86_64"))]
    #[inline]
    pub fn push(&mut self, a: [f64; 2]) {
        let v = self.weigh(a);
        for l in 0..2 {
            self.sum_raw_sq[l] += a[l] * a[l];
            self.sum_sq[l] += v[l] * v[l];
            self.peak[l] = self.peak[l].max(v[l].abs());
            self.sum_fourth[l] += (v[l] * v[l]) * (v[l] * v[l]);
        }
        self.run_window(v);
        for l in 0..2 {
            self.max_running_sq[l] = self.max_running_sq[l].max(self.running_sq[l].max(0.0));
        }
        self.n += 1;
    }

    #[inline(always)]
    fn advance(&mut self) {
        self.slot += 1;
        if self.slot == self.recent.len() {
            self.slot = 0;
        }
        self.seen += 1;
    }

    /// Each channel's statistics, as [`ComfortAccumulator::finish`].
    pub fn finish(&self) -> [ComfortStats; 2] {
        std::array::from_fn(|l| {
            if self.n == 0 {
                return stats_of(0, self.fs_hz, 0.0, &WeightedSummary::zero());
            }
            let nf = self.n as f64;
            let weighted = WeightedSummary {
                rms: (self.sum_sq[l] / nf).sqrt(),
                peak: self.peak[l],
                vdv: (self.sum_fourth[l] / self.fs_hz).powf(0.25),
                mtvv: (self.max_running_sq[l].max(0.0) / self.recent.len() as f64).sqrt(),
            };
            stats_of(
                self.n,
                self.fs_hz,
                (self.sum_raw_sq[l] / nf).sqrt(),
                &weighted,
            )
        })
    }
}

impl WeightedSummary {
    fn zero() -> Self {
        WeightedSummary {
            rms: 0.0,
            peak: 0.0,
            vdv: 0.0,
            mtvv: 0.0,
        }
    }
}

/// Vertical acceleration of a point on a rigid body (m/s²):
/// `a = z̈ + x θ̈ + y φ̈` (small angles), with `heave` = z̈ of the CG (m/s²),
/// `pitch` = θ̈ (rad/s², nose-up positive), `roll` = φ̈ (rad/s², left side up
/// positive), `x_m` forward of the CG and `y_m` to the left of it.
/// A missing pitch or roll counts as zero; the output has the length of the
/// shortest series given.
pub fn point_acceleration(
    heave: &[f64],
    pitch: Option<&[f64]>,
    roll: Option<&[f64]>,
    x_m: f64,
    y_m: f64,
) -> Vec<f64> {
    let mut n = heave.len();
    if let Some(p) = pitch {
        n = n.min(p.len());
    }
    if let Some(r) = roll {
        n = n.min(r.len());
    }
    (0..n)
        .map(|i| point_value(heave[i], pitch.map(|p| p[i]), roll.map(|r| r[i]), x_m, y_m))
        .collect()
}

/// [`point_acceleration`] at one instant.
#[inline]
pub fn point_value(heave: f64, pitch: Option<f64>, roll: Option<f64>, x_m: f64, y_m: f64) -> f64 {
    heave + pitch.map_or(0.0, |p| x_m * p) + roll.map_or(0.0, |r| y_m * r)
}

/// `x > 0`, false for NaN (so `!positive(x)` also rejects NaN).
fn positive(x: f64) -> bool {
    x > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_rule_uses_highest_reached_lower_bound() {
        use ComfortLabel::*;
        assert_eq!(ComfortLabel::from_weighted_rms(0.0), NotUncomfortable);
        assert_eq!(ComfortLabel::from_weighted_rms(0.3), NotUncomfortable);
        assert_eq!(ComfortLabel::from_weighted_rms(0.315), ALittleUncomfortable);
        assert_eq!(ComfortLabel::from_weighted_rms(0.55), FairlyUncomfortable);
        assert_eq!(ComfortLabel::from_weighted_rms(0.9), Uncomfortable);
        assert_eq!(ComfortLabel::from_weighted_rms(1.3), VeryUncomfortable);
        assert_eq!(ComfortLabel::from_weighted_rms(2.0), ExtremelyUncomfortable);
        assert_eq!(
            ComfortLabel::ranges_containing(0.55),
            vec![ALittleUncomfortable, FairlyUncomfortable]
        );
        assert_eq!(ComfortLabel::ranges_containing(0.1), vec![NotUncomfortable]);
    }

    #[test]
    fn biquad_bilinear_is_exact_at_dc_and_prewarp_frequency() {
        let fs = 1000.0;
        for sec in analog_sections(Weighting::Wk, fs) {
            let bq = Biquad::bilinear(&sec, fs);
            let eval = |w: f64| {
                let z1 = Complex64::from_polar(1.0, -w / fs);
                (z1 * z1 * bq.b2 + z1 * bq.b1 + bq.b0) / (z1 * z1 * bq.a2 + z1 * bq.a1 + 1.0)
            };
            let wp = sec.prewarp_rad_s;
            let d = eval(wp);
            let a = sec.response(Complex64::new(0.0, wp));
            assert!((d - a).norm() < 1e-9 * a.norm().max(1.0), "{d} vs {a}");
            let d0 = eval(0.0);
            let a0 = sec.response(Complex64::new(0.0, 0.0));
            assert!((d0 - a0).norm() < 1e-12);
        }
    }

    #[test]
    fn empty_input_gives_zeros() {
        let s = comfort_stats(&[], 1000.0, Weighting::Wk);
        assert_eq!(s.weighted_rms_mps2, 0.0);
        assert_eq!(s.crest_factor, 0.0);
        assert_eq!(s.label, ComfortLabel::NotUncomfortable);
        assert!(weight_signal(Weighting::Wd, &[1.0], 0.0).is_empty());
        assert!(point_acceleration(&[], None, None, 1.0, 1.0).is_empty());
    }

    #[test]
    fn one_pass_summary_equals_the_functions_one_by_one() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let fs = 1000.0;
        // 2.5 s of noise plus a 3 Hz tone: longer than the 1 s MTVV window.
        let accel: Vec<f64> = (0..2500)
            .map(|i| {
                let t = i as f64 / fs;
                (std::f64::consts::TAU * 3.0 * t).sin() + rng.random_range(-0.5..0.5)
            })
            .collect();
        for w in [Weighting::Wk, Weighting::Wd] {
            let s = comfort_stats(&accel, fs, w);
            let aw = weight_signal_iir(w, &accel, fs);
            assert_eq!(s.weighted_rms_mps2, stats::rms(&aw));
            assert_eq!(s.weighted_peak_mps2, stats::max_abs(&aw));
            assert_eq!(s.vdv_mps175, vdv(&aw, fs));
            let mtvv = stats::max(&running_rms(&aw, fs, MTVV_INTEGRATION_S));
            assert_eq!(s.mtvv_mps2, mtvv);
            assert_eq!(s.duration_s, 2.5);
            assert!(s.mtvv_mps2 > 0.0 && s.weighted_rms_mps2 > 0.0);
        }
    }

    #[test]
    fn running_rms_of_constant() {
        let x = vec![2.0; 3000];
        let r = running_rms(&x, 1000.0, 1.0);
        assert!((r[999] - 2.0).abs() < 1e-12);
        assert!((r[499] - 2.0 * 0.5_f64.sqrt()).abs() < 1e-12);
        assert!((r[2999] - 2.0).abs() < 1e-12);
    }

    /// Two channels side by side give each channel's accumulator, bit for
    /// bit: random signals of different sizes, one with a stretch of zeros,
    /// past the running RMS's window, at two rates, without and with a
    /// lead-in that is only weighted (`warm`).
    #[test]
    fn pair_gives_the_accumulators_results() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut uniform = move || rng.random_range(-1.0..1.0);
        for fs in [1000.0, 400.0] {
            for lead_in in [0, 1200] {
                let mut pair = ComfortPair::new(Weighting::Wk, fs).unwrap();
                let mut one = [
                    ComfortAccumulator::new(Weighting::Wk, fs).unwrap(),
                    ComfortAccumulator::new(Weighting::Wk, fs).unwrap(),
                ];
                for k in 0..3500 {
                    let quiet = (1000..1700).contains(&k);
                    let a = [2.0 * uniform(), if quiet { 0.0 } else { 0.3 * uniform() }];
                    if k < lead_in {
                        pair.warm(a);
                        one[0].warm(a[0]);
                        one[1].warm(a[1]);
                    } else {
                        pair.push(a);
                        one[0].push(a[0]);
                        one[1].push(a[1]);
                    }
                }
                let both = pair.finish();
                for (p, o) in both.iter().zip(&one) {
                    let o = o.finish();
                    assert_eq!(format!("{p:?}"), format!("{o:?}"), "{fs} Hz, {lead_in}");
                    assert_eq!(o.duration_s, (3500 - lead_in) as f64 / fs);
                }
            }
        }
    }

    /// The statistics after a lead-in are those of the rest of the record
    /// weighted from its start (not from the lead-in's end), on both paths
    /// of the weighting (the streaming one at 1 kHz, the frequency-domain
    /// one at 200 Hz); the whole record without a lead-in, nothing after a
    /// lead-in as long as the record.
    #[test]
    fn stats_after_a_lead_in_weight_from_the_start() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for fs in [1000.0, 200.0] {
            let n = (6.0 * fs) as usize;
            let accel: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 / fs;
                    (std::f64::consts::TAU * 2.0 * t).sin() + rng.random_range(-0.5..0.5)
                })
                .collect();
            let lead_in = (3.5 * fs) as usize;
            let s = comfort_stats_after(&accel, lead_in, fs, Weighting::Wk);
            let weighted = weight_signal(Weighting::Wk, &accel, fs);
            let aw = &weighted[lead_in..];
            assert_eq!(s.weighted_rms_mps2, stats::rms(aw), "{fs} Hz");
            assert_eq!(s.weighted_peak_mps2, stats::max_abs(aw));
            assert_eq!(s.vdv_mps175, vdv(aw, fs));
            // The running RMS over the whole weighted record, at the tail.
            let running = running_rms(&weighted, fs, MTVV_INTEGRATION_S);
            assert_eq!(s.mtvv_mps2, stats::max(&running[lead_in..]));
            assert_ne!(
                s.mtvv_mps2,
                stats::max(&running_rms(aw, fs, MTVV_INTEGRATION_S))
            );
            assert_eq!(s.rms_mps2, stats::rms(&accel[lead_in..]));
            assert_eq!(s.duration_s, (n - lead_in) as f64 / fs);
            // Not the rest weighted from rest at the lead-in's end.
            let restarted = comfort_stats(&accel[lead_in..], fs, Weighting::Wk);
            assert_ne!(s.weighted_rms_mps2, restarted.weighted_rms_mps2);
            assert_eq!(
                comfort_stats_after(&accel, 0, fs, Weighting::Wk),
                comfort_stats(&accel, fs, Weighting::Wk)
            );
            let none = comfort_stats_after(&accel, n + 5, fs, Weighting::Wk);
            assert_eq!(none, comfort_stats(&[], fs, Weighting::Wk));
        }
    }
}
