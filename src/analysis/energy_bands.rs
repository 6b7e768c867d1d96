//! Where the dissipated energy comes from on the road's spectrum: the
//! low-pass sweep of [B] 4.2.1 (MODELS 4). The road is low-pass filtered at a
//! series of cut-off frequencies (temporal, at the run's speed), the run is
//! repeated on each filtered road, and the dissipated energy E(f_c) gives the
//! share of each band [f_(k-1), f_k] as (E(f_k) − E(f_(k-1))) / E(∞). For a
//! linear vehicle the road's harmonics dissipate independently (cross terms
//! average out over a long run), so the shares add up to one; nonlinear
//! dampers and wheel hop make them approximate.

use rustfft::FftPlanner;
use rustfft::num_complex::Complex;
use serde::Serialize;

use crate::road::{Profile, Road, Track};

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EnergyBand {
    pub from_hz: f64,
    /// Upper edge, Hz (`None`: the rest of the road's spectrum).
    pub to_hz: Option<f64>,
    /// Energy dissipated by the road content in this band, J.
    pub energy_j: f64,
    /// Share of the energy dissipated on the unfiltered road.
    pub share: f64,
}

/// A track low-pass filtered at `cutoff_cpm` (cycles/m) by zeroing its FFT
/// above the cut-off. Analytic tracks are sampled at `dx_m` over
/// `[x0, x0 + length]` first.
pub fn low_pass(track: &Track, cutoff_cpm: f64, x0_m: f64, length_m: f64, dx_m: f64) -> Track {
    let p = match track {
        Track::Flat => return Track::Flat,
        Track::Sampled { profile, offset_m } => {
            let p = profile.as_ref();
            Profile::new(p.x0_m - offset_m, p.dx_m, p.heights_m.clone())
        }
        other => other.sample(x0_m, length_m, dx_m),
    };
    let n = p.heights_m.len();
    if n < 4 {
        return Track::sampled(p);
    }
    // Remove the straight line between the ends so the periodic FFT sees no jump.
    let (a, b) = (p.heights_m[0], p.heights_m[n - 1]);
    let line = |i: usize| a + (b - a) * i as f64 / (n - 1) as f64;
    let mut buf: Vec<Complex<f64>> = p
        .heights_m
        .iter()
        .enumerate()
        .map(|(i, h)| Complex::new(h - line(i), 0.0))
        .collect();
    let mut planner = FftPlanner::new();
    planner.plan_fft_forward(n).process(&mut buf);
    let df = 1.0 / (n as f64 * p.dx_m);
    for (k, c) in buf.iter_mut().enumerate() {
        let f = k.min(n - k) as f64 * df;
        if f > cutoff_cpm {
            *c = Complex::new(0.0, 0.0);
        }
    }
    planner.plan_fft_inverse(n).process(&mut buf);
    let heights = buf
        .iter()
        .enumerate()
        .map(|(i, c)| c.re / n as f64 + line(i))
        .collect();
    Track::sampled(Profile::new(p.x0_m, p.dx_m, heights))
}

/// The road with both tracks low-pass filtered at `cutoff_hz` for `speed_mps`.
pub fn low_pass_road(
    road: &Road,
    cutoff_hz: f64,
    speed_mps: f64,
    length_m: f64,
    dx_m: f64,
) -> Road {
    let n_c = cutoff_hz / speed_mps;
    let x0 = -length_m.min(50.0);
    Road {
        left: low_pass(&road.left, n_c, x0, length_m - x0, dx_m),
        right: low_pass(&road.right, n_c, x0, length_m - x0, dx_m),
        label: format!("{} low-passed at {cutoff_hz} Hz", road.label),
    }
}

/// Band shares from the dissipated energies `energies[k]` at `cutoffs_hz[k]`
/// (ascending) and the energy on the whole road `total_j`.
pub fn bands(cutoffs_hz: &[f64], energies_j: &[f64], total_j: f64) -> Vec<EnergyBand> {
    let mut out = Vec::new();
    let mut prev_f = 0.0;
    let mut prev_e = 0.0;
    let share = |e: f64| if total_j > 0.0 { e / total_j } else { 0.0 };
    for (&f, &e) in cutoffs_hz.iter().zip(energies_j) {
        out.push(EnergyBand {
            from_hz: prev_f,
            to_hz: Some(f),
            energy_j: e - prev_e,
            share: share(e - prev_e),
        });
        prev_f = f;
        prev_e = e;
    }
    out.push(EnergyBand {
        from_hz: prev_f,
        to_hz: None,
        energy_j: total_j - prev_e,
        share: share(total_j - prev_e),
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_pass_keeps_slow_waves_and_removes_fast_ones() {
        let dx = 0.05;
        let h: Vec<f64> = (0..4000)
            .map(|i| {
                let x = i as f64 * dx;
                0.01 * (std::f64::consts::TAU * x / 20.0).sin()
                    + 0.002 * (std::f64::consts::TAU * x / 0.5).sin()
            })
            .collect();
        let t = Track::sampled(Profile::new(0.0, dx, h));
        let lp = low_pass(&t, 0.5, 0.0, 200.0, dx);
        for i in (100..3900).step_by(37) {
            let x = i as f64 * dx;
            let slow = 0.01 * (std::f64::consts::TAU * x / 20.0).sin();
            assert!((lp.eval(x).0 - slow).abs() < 1e-4, "x = {x}");
        }
    }

    #[test]
    fn band_shares_add_up_to_one() {
        let b = bands(&[1.0, 2.0, 4.0], &[10.0, 30.0, 35.0], 40.0);
        assert_eq!(b.len(), 4);
        assert!((b.iter().map(|x| x.share).sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(b[1].energy_j, 20.0);
        assert_eq!(b[3].to_hz, None);
    }
}
