//! ISO 8608 random road profiles.
//!
//! Conventions (ISO 8608:2016 and MODELS 3.1):
//! - spatial frequency `n` in cycles/m, reference `n0 = 0.1` cycles/m;
//! - one-sided displacement PSD `Gd(n) = Gd(n0) (n/n0)^-w` in m³
//!   (m² per cycle/m), waviness `w` = 2 by default;
//! - class mean values `Gd(n0)` = 16, 64, …, 262 144 × 10⁻⁶ m³ for A…H; each
//!   class spans a factor 2 either side of its mean (log scale).
//!
//! Synthesis: a random-phase spectrum `X_k = sqrt(2 Gd(n_k) Δn) e^{iφ_k}` on
//! the FFT grid `n_k = k Δn`, `Δn = 1/(N dx)`, for `n_min <= n_k <= n_max`
//! (zero elsewhere), inverse FFT (rustfft), real part:
//! `h(x_j) = Σ_k sqrt(2 Gd(n_k) Δn) cos(2π n_k x_j + φ_k)` — the harmonic sum of
//! MODELS 3.1 evaluated in O(N log N). `N` is a power of two at least as long as
//! the road and long enough (≥ 8 / (n_min dx)) that the lowest band holds
//! several harmonics even on short roads. Phases are drawn in increasing `k`
//! from `ChaCha8Rng::seed_from_u64(seed)` (stream 0 for the left track) as
//! unit phasors without trigonometric functions, and the inverse FFT uses
//! rustfft's scalar planner, so the same seed gives the same road on every
//! machine: bit for bit for the same build; across platforms the only
//! possible difference is rustfft's twiddle factors (computed with the
//! platform's `sin`/`cos`) and, for `w != 2`, `powf`, i.e. at rounding level.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::FftPlannerScalar;
use rustfft::num_complex::Complex;
use std::sync::{LazyLock, Mutex};

use super::Profile;
use super::spec::RoadError;

/// Reference spatial frequency n0, cycles/m.
pub const N0_CPM: f64 = 0.1;
/// Default lower band limit, cycles/m: lower edge of the ISO 8608 octave band
/// centred at 1/64 cycles/m (0.0156 / √2 ≈ 0.011), i.e. wavelengths up to 90 m.
pub const DEFAULT_N_MIN_CPM: f64 = 0.011;
/// Default upper band limit, cycles/m: upper edge of the octave band centred at
/// 2 cycles/m (2·√2 ≈ 2.83), i.e. wavelengths down to 0.35 m. Clipped to just
/// below the Nyquist frequency 1/(2 dx) of the spacing.
pub const DEFAULT_N_MAX_CPM: f64 = 2.83;
/// Default waviness w.
pub const DEFAULT_WAVINESS: f64 = 2.0;
/// Default sample spacing of a generated road, m.
pub const DEFAULT_SPACING_M: f64 = 0.05;
/// Largest number of samples a generated road may have.
pub const MAX_SAMPLES: usize = 50_000_000;

/// ISO 8608 road classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum IsoClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl IsoClass {
    pub const ALL: [IsoClass; 8] = [
        IsoClass::A,
        IsoClass::B,
        IsoClass::C,
        IsoClass::D,
        IsoClass::E,
        IsoClass::F,
        IsoClass::G,
        IsoClass::H,
    ];

    /// Class mean `Gd(n0)`, m³.
    pub fn gd_n0_m3(self) -> f64 {
        16e-6 * 4f64.powi(self as i32)
    }

    /// `A`…`H` (case-insensitive).
    pub fn from_name(s: &str) -> Option<IsoClass> {
        let s = s.trim();
        if s.len() != 1 {
            return None;
        }
        let c = s.chars().next()?.to_ascii_uppercase();
        IsoClass::ALL.iter().copied().find(|k| k.letter() == c)
    }

    pub fn letter(self) -> char {
        (b'A' + self as u8) as char
    }

    /// The class whose range contains `gd_n0_m3` (ranges: a factor 2 either
    /// side of the class mean; below A's range is A, above H's is H).
    pub fn containing(gd_n0_m3: f64) -> IsoClass {
        for k in IsoClass::ALL {
            if gd_n0_m3 < 2.0 * k.gd_n0_m3() {
                return k;
            }
        }
        IsoClass::H
    }

    /// Lower and upper `Gd(n0)` limits of the class, m³ (A starts at 0, H is open).
    pub fn limits_m3(self) -> (f64, f64) {
        let lo = if self == IsoClass::A {
            0.0
        } else {
            0.5 * self.gd_n0_m3()
        };
        let hi = if self == IsoClass::H {
            f64::INFINITY
        } else {
            2.0 * self.gd_n0_m3()
        };
        (lo, hi)
    }
}

impl std::fmt::Display for IsoClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.letter())
    }
}

/// The displacement PSD of an ISO 8608 road and the band it is synthesised in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoRoughness {
    /// `Gd(n0)`, m³.
    pub gd_n0_m3: f64,
    /// Waviness w (PSD slope on log-log axes, negative sign implied).
    pub waviness: f64,
    /// Lower band limit, cycles/m.
    pub n_min_cpm: f64,
    /// Upper band limit, cycles/m (clipped below Nyquist at synthesis).
    pub n_max_cpm: f64,
}

impl IsoRoughness {
    /// A class mean with the default waviness and band.
    pub fn class(class: IsoClass) -> Self {
        IsoRoughness::from_gd(class.gd_n0_m3(), DEFAULT_WAVINESS)
    }

    pub fn from_gd(gd_n0_m3: f64, waviness: f64) -> Self {
        IsoRoughness {
            gd_n0_m3,
            waviness,
            n_min_cpm: DEFAULT_N_MIN_CPM,
            n_max_cpm: DEFAULT_N_MAX_CPM,
        }
    }

    /// `Gd(n)`, m³ (no band limits applied).
    pub fn gd(&self, n_cpm: f64) -> f64 {
        let r = n_cpm / N0_CPM;
        if self.waviness == 2.0 {
            // exact IEEE arithmetic (portable bit for bit), the usual case
            self.gd_n0_m3 / (r * r)
        } else {
            self.gd_n0_m3 * r.powf(-self.waviness)
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), RoadError> {
        let bad = |m: String| Err(RoadError::Invalid(m));
        if !(self.gd_n0_m3.is_finite() && self.gd_n0_m3 > 0.0) {
            return bad(format!(
                "ISO 8608: Gd(n0) = {} m³ must be a positive number",
                self.gd_n0_m3
            ));
        }
        if !(self.waviness.is_finite() && (0.0..=6.0).contains(&self.waviness)) {
            return bad(format!(
                "ISO 8608: waviness {} must be between 0 and 6",
                self.waviness
            ));
        }
        if !(self.n_min_cpm.is_finite() && self.n_min_cpm > 0.0) {
            return bad(format!(
                "ISO 8608: n_min = {} cycles/m must be positive",
                self.n_min_cpm
            ));
        }
        if !(self.n_max_cpm.is_finite() && self.n_max_cpm > self.n_min_cpm) {
            return bad(format!(
                "ISO 8608: n_max = {} cycles/m must be greater than n_min = {} cycles/m",
                self.n_max_cpm, self.n_min_cpm
            ));
        }
        Ok(())
    }

    /// Variance of the band-limited road, m² (∫ Gd dn over the band, with
    /// `n_max` clipped to the Nyquist frequency of `spacing_m`).
    pub fn variance_m2(&self, spacing_m: f64) -> f64 {
        let hi = self.n_max_cpm.min(0.5 / spacing_m);
        let lo = self.n_min_cpm;
        if hi <= lo {
            return 0.0;
        }
        let c = self.gd_n0_m3 * N0_CPM.powf(self.waviness);
        if (self.waviness - 1.0).abs() < 1e-12 {
            c * (hi / lo).ln()
        } else {
            c * (hi.powf(1.0 - self.waviness) - lo.powf(1.0 - self.waviness))
                / (1.0 - self.waviness)
        }
    }
}

/// Layout of one synthesis: FFT length and the band of bins.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Grid {
    pub n_samples: usize,
    pub n_fft: usize,
    pub dn_cpm: f64,
    pub k_lo: usize,
    pub k_hi: usize,
}

pub(crate) fn grid(r: &IsoRoughness, spacing_m: f64, length_m: f64) -> Result<Grid, RoadError> {
    r.validate()?;
    if !(spacing_m.is_finite() && spacing_m > 0.0) {
        return Err(RoadError::Invalid(format!(
            "ISO 8608: spacing {spacing_m} m must be positive"
        )));
    }
    if !(length_m.is_finite() && length_m > 0.0) {
        return Err(RoadError::Invalid(format!(
            "ISO 8608: length {length_m} m must be positive"
        )));
    }
    let n_samples_f = (length_m / spacing_m).ceil() + 1.0;
    if n_samples_f > MAX_SAMPLES as f64 {
        return Err(RoadError::Invalid(format!(
            "ISO 8608: {length_m} m at {spacing_m} m spacing is {n_samples_f:.0} samples (limit {MAX_SAMPLES}); use a coarser spacing"
        )));
    }
    let n_samples = n_samples_f as usize;
    let min_fft = (8.0 / (r.n_min_cpm * spacing_m))
        .ceil()
        .min(MAX_SAMPLES as f64) as usize;
    let n_fft = n_samples.max(min_fft).max(16).next_power_of_two();
    let dn = 1.0 / (n_fft as f64 * spacing_m);
    let nyq = 0.5 / spacing_m;
    let n_hi = r.n_max_cpm.min(nyq);
    let k_lo = ((r.n_min_cpm / dn).ceil() as usize).max(1);
    // strictly below Nyquist (a Nyquist bin would lose its sine part)
    let k_hi = ((n_hi / dn).floor() as usize).min(n_fft / 2 - 1);
    if k_hi < k_lo {
        return Err(RoadError::Invalid(format!(
            "ISO 8608: the band {}–{} cycles/m is empty at {spacing_m} m spacing (Nyquist {nyq} cycles/m)",
            r.n_min_cpm, r.n_max_cpm
        )));
    }
    Ok(Grid {
        n_samples,
        n_fft,
        dn_cpm: dn,
        k_lo,
        k_hi,
    })
}

/// The random-phase half spectrum (bins `k_lo..=k_hi`), phases from `rng`.
pub(crate) fn spectrum(r: &IsoRoughness, g: &Grid, rng: &mut ChaCha8Rng) -> Vec<Complex<f64>> {
    (g.k_lo..=g.k_hi)
        .map(|k| {
            let n = k as f64 * g.dn_cpm;
            let amp = (2.0 * r.gd(n) * g.dn_cpm).sqrt();
            unit_phasor(rng) * amp
        })
        .collect()
}

/// `e^{iφ}` with φ uniform on [0, 2π): a point drawn uniformly in the unit
/// disc (rejection) and normalised. Uses only IEEE-exact operations (no
/// platform `sin`/`cos`), so the phases are bit-identical everywhere.
fn unit_phasor(rng: &mut ChaCha8Rng) -> Complex<f64> {
    loop {
        let u = 2.0 * rng.random::<f64>() - 1.0;
        let v = 2.0 * rng.random::<f64>() - 1.0;
        let r2 = u * u + v * v;
        if r2 > 1e-12 && r2 <= 1.0 {
            let r = r2.sqrt();
            return Complex::new(u / r, v / r);
        }
    }
}

/// Inverse FFT of a half spectrum laid on bins `k_lo..`; returns the first
/// `n_samples` heights.
pub(crate) fn heights(g: &Grid, half: &[Complex<f64>]) -> Vec<f64> {
    let mut buf = vec![Complex::new(0.0, 0.0); g.n_fft];
    buf[g.k_lo..g.k_lo + half.len()].copy_from_slice(half);
    let fft = inverse_plan(g.n_fft);
    fft.process(&mut buf); // unnormalised: Σ X_k e^{+2πi k j / N}
    buf.truncate(g.n_samples);
    buf.into_iter().map(|c| c.re).collect()
}

/// The inverse FFT of length `n`, planned once per process: re-runs (the
/// TUI's, a study's points, benchmarks) synthesise roads of the same
/// lengths, and planning a long FFT (its twiddle factors) costs about as
/// much as running it. The scalar planner: the same algorithm and rounding
/// on every CPU (the SIMD planners pick code paths by CPU features).
fn inverse_plan(n: usize) -> std::sync::Arc<dyn rustfft::Fft<f64>> {
    static PLANNER: LazyLock<Mutex<FftPlannerScalar<f64>>> =
        LazyLock::new(|| Mutex::new(FftPlannerScalar::new()));
    // A panic while planning leaves the planner's cache as it was.
    let mut planner = PLANNER.lock().unwrap_or_else(|e| e.into_inner());
    planner.plan_fft_inverse(n)
}

/// The left-track random number generator for `seed`.
pub(crate) fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Synthesise one ISO 8608 track covering `[0, length_m]` at `spacing_m`.
pub fn synthesize(
    r: &IsoRoughness,
    spacing_m: f64,
    length_m: f64,
    seed: u64,
) -> Result<Profile, RoadError> {
    let g = grid(r, spacing_m, length_m)?;
    let half = spectrum(r, &g, &mut rng(seed, 0));
    Ok(Profile::new(0.0, spacing_m, heights(&g, &half)))
}

/// ISO 8608 octave bands: centre frequencies 2^k cycles/m, k = -6..=1
/// (0.0156 … 2 cycles/m), edges at centre / √2 and centre · √2.
pub fn octave_bands() -> Vec<(f64, f64, f64)> {
    (-6..=1)
        .map(|k| {
            let c = 2f64.powi(k);
            (
                c / std::f64::consts::SQRT_2,
                c,
                c * std::f64::consts::SQRT_2,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_values_and_names() {
        assert_eq!(IsoClass::A.gd_n0_m3(), 16e-6);
        assert!((IsoClass::H.gd_n0_m3() - 262144e-6).abs() < 1e-12);
        assert_eq!(IsoClass::from_name("c"), Some(IsoClass::C));
        assert_eq!(IsoClass::from_name("Z"), None);
        assert_eq!(IsoClass::containing(256e-6), IsoClass::C);
        assert_eq!(IsoClass::containing(600e-6), IsoClass::D);
        assert_eq!(IsoClass::containing(1e-9), IsoClass::A);
        assert_eq!(IsoClass::containing(1.0), IsoClass::H);
    }

    #[test]
    fn variance_matches_band_integral() {
        let r = IsoRoughness::class(IsoClass::C);
        let p = synthesize(&r, 0.05, 20_000.0, 3).unwrap();
        let n = p.heights_m.len() as f64;
        let mean = p.heights_m.iter().sum::<f64>() / n;
        let var = p.heights_m.iter().map(|h| (h - mean).powi(2)).sum::<f64>() / n;
        let expect = r.variance_m2(0.05);
        // long waves dominate the variance; a 20 km sample holds ~200 of the longest
        assert!((var / expect - 1.0).abs() < 0.15, "var {var} vs {expect}");
    }

    #[test]
    fn rejects_bad_parameters() {
        let mut r = IsoRoughness::class(IsoClass::C);
        assert!(synthesize(&r, 0.0, 100.0, 1).is_err());
        assert!(synthesize(&r, 0.05, -1.0, 1).is_err());
        r.n_min_cpm = 20.0;
        r.n_max_cpm = 30.0;
        assert!(synthesize(&r, 0.05, 100.0, 1).is_err()); // band above Nyquist
        r = IsoRoughness::from_gd(f64::NAN, 2.0);
        assert!(synthesize(&r, 0.05, 100.0, 1).is_err());
    }
}
