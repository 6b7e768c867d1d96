//! Welch power spectral density.
//!
//! Conventions: one-sided density, Hann window (periodic form), the mean of
//! each segment removed, density scaling `P_k = c |X_k|² / (fs Σ w²)` with
//! `c = 2` except at 0 and Nyquist (`c = 1`), averaged over segments. With
//! this scaling `Σ P_k Δf ≈ variance` (Parseval), `Δf = fs / segment_len`.
//! Units: signal unit² per unit of `fs` (m² per cycle/m = m³ for a road with
//! `fs = 1/dx` in cycles/m; unit²/Hz for a time signal with `fs` in Hz).

use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

/// A one-sided PSD estimate.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Psd {
    /// Frequencies, in the unit of `fs` (Hz or cycles/m).
    pub freq: Vec<f64>,
    /// Density, signal unit² per frequency unit.
    pub psd: Vec<f64>,
}

/// A one-sided cross-spectrum estimate of two signals (same conventions).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CrossPsd {
    pub freq: Vec<f64>,
    pub pxx: Vec<f64>,
    pub pyy: Vec<f64>,
    /// `E[X Y*]` density (complex).
    pub pxy: Vec<Complex<f64>>,
}

impl CrossPsd {
    /// Magnitude-squared coherence per frequency, `|Pxy|² / (Pxx Pyy)`.
    pub fn coherence(&self) -> Vec<f64> {
        (0..self.freq.len())
            .map(|k| {
                let d = self.pxx[k] * self.pyy[k];
                if d > 0.0 {
                    self.pxy[k].norm_sqr() / d
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Magnitude-squared coherence over the bins with `lo <= f < hi`, from
    /// band sums of the spectra (`|Σ Pxy|² / (Σ Pxx Σ Pyy)`).
    pub fn band_coherence(&self, lo: f64, hi: f64) -> Option<f64> {
        let (mut sxy, mut sxx, mut syy, mut cnt) = (Complex::new(0.0, 0.0), 0.0, 0.0, 0);
        for k in 0..self.freq.len() {
            if self.freq[k] >= lo && self.freq[k] < hi {
                sxy += self.pxy[k];
                sxx += self.pxx[k];
                syy += self.pyy[k];
                cnt += 1;
            }
        }
        if cnt == 0 || sxx * syy <= 0.0 {
            None
        } else {
            Some(sxy.norm_sqr() / (sxx * syy))
        }
    }
}

/// Mean of `values` over the bins with `lo <= freq < hi` (None if no bin).
pub fn band_mean(freq: &[f64], values: &[f64], lo: f64, hi: f64) -> Option<f64> {
    let (s, c) = freq
        .iter()
        .zip(values)
        .filter(|(f, _)| **f >= lo && **f < hi)
        .fold((0.0, 0usize), |(s, c), (_, v)| (s + v, c + 1));
    if c == 0 { None } else { Some(s / c as f64) }
}

fn segments(n: usize, segment_len: usize, overlap: f64) -> (usize, Vec<usize>) {
    let seg = segment_len.clamp(2, n.max(2)).min(n);
    let ov = if overlap.is_finite() {
        overlap.clamp(0.0, 0.95)
    } else {
        0.5
    };
    let step = ((seg as f64 * (1.0 - ov)).round() as usize).max(1);
    let mut starts = Vec::new();
    let mut s = 0;
    while s + seg <= n {
        starts.push(s);
        s += step;
    }
    (seg, starts)
}

fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 * (1.0 - (std::f64::consts::TAU * i as f64 / n as f64).cos()))
        .collect()
}

/// Welch PSD of `x` sampled at `fs` with segments of `segment_len` samples
/// (clamped to the signal length) overlapping by `overlap` (0–0.95, 0.5 is
/// usual). Returns an empty estimate for fewer than 2 samples or `fs <= 0`.
pub fn welch(x: &[f64], fs: f64, segment_len: usize, overlap: f64) -> Psd {
    let c = welch_cross(x, x, fs, segment_len, overlap);
    Psd {
        freq: c.freq,
        psd: c.pxx,
    }
}

/// Welch cross-spectrum of `x` and `y` (same length; the shorter length is used).
pub fn welch_cross(x: &[f64], y: &[f64], fs: f64, segment_len: usize, overlap: f64) -> CrossPsd {
    let n = x.len().min(y.len());
    if n < 2 || !(fs.is_finite() && fs > 0.0) {
        return CrossPsd::default();
    }
    let same = std::ptr::eq(x.as_ptr(), y.as_ptr());
    let (seg, starts) = segments(n, segment_len, overlap);
    let w = hann(seg);
    let wss: f64 = w.iter().map(|v| v * v).sum();
    let nf = seg / 2 + 1;
    let fft = FftPlanner::<f64>::new().plan_fft_forward(seg);
    let mut pxx = vec![0.0; nf];
    let mut pyy = vec![0.0; nf];
    let mut pxy = vec![Complex::new(0.0, 0.0); nf];
    let mut bx = vec![Complex::new(0.0, 0.0); seg];
    let mut by = vec![Complex::new(0.0, 0.0); seg];
    let load = |src: &[f64], buf: &mut [Complex<f64>]| {
        let mean = src.iter().sum::<f64>() / src.len() as f64;
        for (i, v) in src.iter().enumerate() {
            buf[i] = Complex::new((v - mean) * w[i], 0.0);
        }
    };
    for &s in &starts {
        load(&x[s..s + seg], &mut bx);
        fft.process(&mut bx);
        if !same {
            load(&y[s..s + seg], &mut by);
            fft.process(&mut by);
        }
        for k in 0..nf {
            let a = bx[k];
            let b = if same { a } else { by[k] };
            pxx[k] += a.norm_sqr();
            pyy[k] += b.norm_sqr();
            pxy[k] += a * b.conj();
        }
    }
    let m = starts.len() as f64;
    let freq: Vec<f64> = (0..nf).map(|k| k as f64 * fs / seg as f64).collect();
    for k in 0..nf {
        let edge = k == 0 || (seg % 2 == 0 && k == seg / 2);
        let scale = if edge { 1.0 } else { 2.0 } / (fs * wss * m);
        pxx[k] *= scale;
        pyy[k] *= scale;
        pxy[k] *= scale;
    }
    CrossPsd {
        freq,
        pxx,
        pyy,
        pxy,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn parseval_white_and_sine() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let x: Vec<f64> = (0..1 << 16).map(|_| rng.random::<f64>() - 0.5).collect();
        let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
            - (x.iter().sum::<f64>() / x.len() as f64).powi(2);
        let p = welch(&x, 100.0, 1024, 0.5);
        let df = p.freq[1] - p.freq[0];
        let area: f64 = p.psd.iter().sum::<f64>() * df;
        assert!((area / var - 1.0).abs() < 0.02, "area {area} var {var}");
        // a sine of amplitude 2 has variance 2
        let s: Vec<f64> = (0..20000)
            .map(|i| 2.0 * (std::f64::consts::TAU * 3.3 * i as f64 / 100.0).sin())
            .collect();
        let p = welch(&s, 100.0, 2048, 0.5);
        let area: f64 = p.psd.iter().sum::<f64>() * (p.freq[1] - p.freq[0]);
        assert!((area / 2.0 - 1.0).abs() < 0.02, "{area}");
        let peak = p.freq[p
            .psd
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0];
        assert!((peak - 3.3).abs() < 0.05);
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        assert!(welch(&[], 1.0, 16, 0.5).freq.is_empty());
        assert!(welch(&[1.0], 1.0, 16, 0.5).freq.is_empty());
        let p = welch(&[1.0, 2.0, 3.0], 1.0, 16, 2.0);
        assert_eq!(p.freq.len(), 2);
        assert!(welch(&[1.0, 2.0], 0.0, 16, 0.5).freq.is_empty());
    }
}
