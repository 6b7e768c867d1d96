//! Signal metrics (damage, comfort) against closed forms and standard tables.
//! Every random input uses a fixed seed; every tolerance is stated and, where
//! it comes from sampling error, derived next to the check.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// `n` standard normal samples by the Box–Muller transform.
fn standard_normals(seed: u64, n: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
        let u2: f64 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        out.push(r * (2.0 * PI * u2).cos());
        out.push(r * (2.0 * PI * u2).sin());
    }
    out.truncate(n);
    out
}

fn sine(amplitude: f64, f_hz: f64, fs_hz: f64, duration_s: f64) -> Vec<f64> {
    let n = (duration_s * fs_hz).round() as usize;
    (0..n)
        .map(|i| amplitude * (2.0 * PI * f_hz * i as f64 / fs_hz).sin())
        .collect()
}

mod damage {
    use super::*;
    use roadrig::analysis::damage::*;

    /// F = F0 (1 + DLC Z), Z standard normal, 10⁶ samples.
    ///
    /// The sample mean of `(F/F0)⁴ = (1 + d Z)⁴` has standard error
    /// `σ₄/√N` with `σ₄² = E[(1+dZ)⁸] − E[(1+dZ)⁴]²`,
    /// `E[(1+dZ)⁸] = 1 + 28d² + 210d⁴ + 420d⁶ + 105d⁸` (Gaussian moments
    /// E Z^2k = (2k−1)!!). We allow 5 standard errors (two-sided
    /// probability of a false failure ≈ 6·10⁻⁷). For DLC 0.3, σ₄ = 1.76, so
    /// 5σ₄/√N = 0.0088 absolute on 1.564, i.e. 0.56 %. The DLC itself has
    /// relative standard error ≈ 1/√(2N) = 0.07 %, far inside the required
    /// 1 %.
    #[test]
    fn gaussian_dlc_and_fourth_power_damage() {
        let n = 1_000_000;
        let static_n = 40_000.0;
        let z = standard_normals(20261213, n);
        for dlc in [0.1, 0.2, 0.3] {
            let f: Vec<f64> = z.iter().map(|z| static_n * (1.0 + dlc * z)).collect();
            let s = tyre_force_stats(&f, static_n, 1e-3, None);
            assert!((s.dlc / dlc - 1.0).abs() < 0.01, "DLC {} vs {dlc}", s.dlc);

            let expected = gaussian_damage_ratio(dlc);
            assert!((expected - (1.0 + 6.0 * dlc * dlc + 3.0 * dlc.powi(4))).abs() < 1e-15);
            let d2 = dlc * dlc;
            let e8 = 1.0 + 28.0 * d2 + 210.0 * d2 * d2 + 420.0 * d2.powi(3) + 105.0 * d2.powi(4);
            let se = ((e8 - expected * expected) / n as f64).sqrt();
            let err = s.damage_ratio - expected;
            assert!(
                err.abs() < 5.0 * se,
                "DLC {dlc}: damage ratio {} vs {expected} (err {err:.2e}, 5 se {:.2e})",
                s.damage_ratio,
                5.0 * se
            );
            // ESAL scale: mean (F/80 kN)⁴ = ratio × (40/80)⁴.
            let esal_static = (static_n / STANDARD_AXLE_LOAD_N).powi(4);
            assert!((s.damage_static - esal_static).abs() < 1e-15);
            assert!((s.damage_fourth_power - s.damage_ratio * esal_static).abs() < 1e-12);
            assert!((esal(&f) - s.damage_fourth_power).abs() < 1e-15);
            assert!((s.mean_n / static_n - 1.0).abs() < 5.0 * dlc / (n as f64).sqrt());
        }
    }

    /// 100 samples at dt = 10 ms, zero force at samples 10..15 (5), 30 (1)
    /// and 95..100 (5, running to the end): 3 events, 11 samples = 0.11 s,
    /// longest 0.05 s.
    #[test]
    fn contact_loss_count_and_time() {
        let dt = 0.01;
        let mut f = vec![30_000.0; 100];
        for i in (10..15).chain(30..31).chain(95..100) {
            f[i] = 0.0;
        }
        let s = tyre_force_stats(&f, 30_000.0, dt, None);
        assert_eq!(s.contact_loss_count, 3);
        assert!((s.contact_loss_time_s - 0.11).abs() < 1e-12);
        assert!((s.contact_loss_fraction - 0.11).abs() < 1e-12);
        assert!((s.longest_contact_loss_s - 0.05).abs() < 1e-12);
        assert_eq!(s.min_n, 0.0);
        assert_eq!(s.p2p_n, 30_000.0);

        // Flags override the force test: two events (0..2 and 50..53), even
        // where the force is zero.
        let mut flags = vec![true; 100];
        for i in (0..2).chain(50..53) {
            flags[i] = false;
        }
        let s = tyre_force_stats(&f, 30_000.0, dt, Some(&flags));
        assert_eq!(s.contact_loss_count, 2);
        assert!((s.contact_loss_time_s - 0.05).abs() < 1e-12);

        // A signal starting out of contact counts that as an event.
        let g = [0.0, 0.0, 1.0, 1.0, 0.0];
        let s = tyre_force_stats(&g, 1.0, 1.0, None);
        assert_eq!(s.contact_loss_count, 2);
        assert_eq!(s.contact_loss_time_s, 3.0);
    }

    /// A narrow-band Gaussian dynamic load: 40 sines of equal amplitude with
    /// random frequencies in 9.5–10.5 Hz and random phases, variance
    /// (DLC F0)², DLC = 0.1, 1000 s at 500 Hz (~10⁴ peaks). Its peaks follow
    /// the Rayleigh law, `P(peak > F0(1+r)) = exp(−r²/(2 DLC²))`.
    ///
    /// Tolerance: the peak heights are correlated over the envelope
    /// correlation time ≈ 1/bandwidth = 1 s, so the sample holds about
    /// N_eff = 1000 independent peak heights; we allow
    /// 4·sqrt(p(1−p)/N_eff) + 0.005 (the last term for the finite number of
    /// sines and the sampled peak, which is low by at most 1 − cos(π·10/500)
    /// = 0.2 % of the amplitude).
    #[test]
    fn sun_rayleigh_matches_narrow_band_peaks() {
        let static_n = 40_000.0;
        let dlc = 0.1;
        let sigma = dlc * static_n;
        let m = 40;
        let fs = 500.0;
        let n = (1000.0 * fs) as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let comps: Vec<(f64, f64)> = (0..m)
            .map(|_| (9.5 + rng.random::<f64>(), 2.0 * PI * rng.random::<f64>()))
            .collect();
        let amp = sigma * (2.0 / m as f64).sqrt();
        let f: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                static_n
                    + comps
                        .iter()
                        .map(|(fr, ph)| amp * (2.0 * PI * fr * t + ph).sin())
                        .sum::<f64>()
            })
            .collect();
        // The cross terms of close frequencies (beat periods up to ~10³ s)
        // do not average out in 1000 s: the sample DLC is within a few % of
        // the design value. The prediction uses the measured one.
        let measured_dlc = tyre_force_stats(&f, static_n, 1.0 / fs, None).dlc;
        assert!(
            (measured_dlc / dlc - 1.0).abs() < 0.05,
            "DLC {measured_dlc}"
        );

        let levels = [1.05, 1.1, 1.2, 1.3];
        let res = sun_peak_exceedance(&f, static_n, &levels);
        for (e, k) in res.iter().zip(levels) {
            assert_eq!(e.level_ratio, k);
            assert!((e.level_n - k * static_n).abs() < 1e-9);
            let p = e.rayleigh;
            assert!((p - rayleigh_peak_exceedance(measured_dlc, k)).abs() < 1e-15);
            let tol = 4.0 * (p * (1.0 - p) / 1000.0).sqrt() + 0.005;
            assert!(
                (e.empirical - p).abs() < tol,
                "level {k}: empirical {} vs Rayleigh {p} (tol {tol})",
                e.empirical
            );
            assert!((e.empirical - empirical_peak_exceedance(&f, static_n, k)).abs() < 1e-15);
            assert!(e.gaussian_time_fraction < e.rayleigh);
        }
    }

    /// Two identical axles with constant forces: the aggregate force is
    /// exactly 2 P⁴ at every grid point, and its ratio to static is 1.
    #[test]
    fn aggregate_force_of_constant_axles() {
        let p = 50_000.0;
        let d: Vec<f64> = (0..=2000).map(|i| i as f64 * 0.05).collect();
        let f = vec![p; d.len()];
        let a = aggregate_force(&[(0.0, &f), (5.0, &f)], &d, 0.1);
        // Grid from 0 m (first axle's start) to 95 m (second axle's end).
        assert_eq!(a.positions_m.len(), 951);
        assert_eq!(a.positions_m[0], 0.0);
        assert!((a.positions_m[950] - 95.0).abs() < 1e-9);
        let two_p4 = 2.0 * p.powi(2) * p.powi(2);
        for &w in &a.weighted_sum {
            assert_eq!(w, two_p4);
        }
        assert_eq!(a.static_value, two_p4);
        assert_eq!(a.max_ratio, 1.0);
        assert_eq!(a.percentile_95_ratio, 1.0);
        // The mean sums 951 terms: allow rounding.
        assert!((a.mean_ratio - 1.0).abs() < 1e-12);
    }

    /// A pulse on the first axle at 50 m and on the second axle (5 m behind)
    /// when the first is at 55 m load the same road point: the aggregate
    /// peaks there at 2 (P + ΔP)⁴. The same pulses at the same instant land
    /// on different points (45 m and 50 m).
    #[test]
    fn aggregate_force_lines_up_lagged_pulse() {
        let p = 40_000.0;
        let dp = 20_000.0;
        let d: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.1).collect();
        let mut f1 = vec![p; d.len()];
        let mut f2 = vec![p; d.len()];
        f1[500] += dp;
        f2[550] += dp;
        let a = aggregate_force(&[(0.0, &f1), (5.0, &f2)], &d, 0.1);
        let k_max = a
            .weighted_sum
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.total_cmp(y.1))
            .unwrap()
            .0;
        assert!((a.positions_m[k_max] - 50.0).abs() < 1e-9);
        let peak = 2.0 * (p + dp).powi(4);
        assert!((a.max / peak - 1.0).abs() < 1e-9, "{} vs {peak}", a.max);
        // Away from the pulse: 2 P⁴.
        assert!((a.weighted_sum[100] / (2.0 * p.powi(4)) - 1.0).abs() < 1e-12);
        // One grid point out of 951 is raised: with the static loads given,
        // the 95th percentile is exactly static. With the default (mean of
        // each history, raised by the pulse) it is (P / P̄)⁴.
        let c = aggregate_force_n(&[(0.0, &f1), (5.0, &f2)], &d, 0.1, 4.0, Some(&[p, p]));
        assert!((c.percentile_95_ratio - 1.0).abs() < 1e-12);
        assert!((c.max_ratio - ((p + dp) / p).powi(4)).abs() < 1e-9);
        let mean = p + dp / d.len() as f64;
        assert!((a.percentile_95_ratio - (p / mean).powi(4)).abs() < 1e-12);

        let mut f2_same_time = vec![p; d.len()];
        f2_same_time[500] += dp;
        let b = aggregate_force(&[(0.0, &f1), (5.0, &f2_same_time)], &d, 0.1);
        let expected = (p + dp).powi(4) + p.powi(4);
        assert!((b.max / expected - 1.0).abs() < 1e-9);
    }

    /// Three axles with irregular loads over a long grid: every point is,
    /// bit for bit, the sum of the axles' fourth powers read by plain
    /// linear interpolation in axle order, and the metrics' stream, fed
    /// sample by sample without the series, has the same numbers.
    #[test]
    fn aggregate_force_in_stretches_is_the_pointwise_sum() {
        use roadrig::analysis::stats::{interp_linear, percentile};
        let n = 150_001; // 3 km at 0.02 m: several stretches of the grid
        let d: Vec<f64> = (0..n).map(|i| 20.0 * (i as f64 * 0.001)).collect();
        // Deterministic, irregular loads (no two samples alike).
        let load = |a: f64, i: usize| 40_000.0 + 9_000.0 * (a * i as f64).sin() + (i % 7) as f64;
        let (f1, f2, f3): (Vec<f64>, Vec<f64>, Vec<f64>) = (
            (0..n).map(|i| load(0.013, i)).collect(),
            (0..n).map(|i| load(0.0071, i)).collect(),
            (0..n).map(|i| load(0.029, i)).collect(),
        );
        // Lags not on the sample grid, and not in ascending order.
        let axles: [(f64, &[f64]); 3] = [(0.0, &f1), (4.317, &f3), (1.3, &f2)];
        let dx = 0.02;
        let a = aggregate_force(&axles, &d, dx);
        assert!(a.positions_m.len() > 100_000, "{}", a.positions_m.len());
        for (k, (&x, &w)) in a.positions_m.iter().zip(&a.weighted_sum).enumerate() {
            let expected: f64 = axles
                .iter()
                .map(|(lag, f)| interp_linear(&d, f, x + lag))
                .fold(0.0, |s, p| s + (p * p) * (p * p));
            assert_eq!(w, expected, "grid point {k} at {x} m");
        }
        assert_eq!(a.percentile_95, percentile(&a.weighted_sum, 95.0));
        // As the metrics form it: sample by sample, without the series.
        let lags: Vec<f64> = axles.iter().map(|a| a.0).collect();
        let mut stream = AggregateStream::new(&lags, dx, 4.0, n);
        for (i, &x) in d.iter().enumerate() {
            stream.push(x, &axles.map(|(_, f)| f[i]));
        }
        let summary = stream.finish(None, Series::Drop);
        assert_eq!(
            summary,
            AggregateForce {
                positions_m: Vec::new(),
                weighted_sum: Vec::new(),
                ..a.clone()
            }
        );
        assert!(a.percentile_95_ratio > 1.0 && a.max_ratio > a.percentile_95_ratio);
    }
}

mod comfort {
    use super::*;
    use roadrig::analysis::comfort::*;

    /// ISO 2631-1:1997 Table 3, Wk factors × 1000 at the nominal
    /// one-third-octave frequencies 0.1–400 Hz (band numbers −10 … 26).
    ///
    /// Source: the principal-weighting table of ISO 2631-1:1997 (Table 3),
    /// transcribed from the standard as we know it (not from a fetched copy
    /// — see the report). Cross-checks: ISO 8041-1:2017 Table B.8 gives
    /// 1.054 at the exact 6.31 Hz centre (quoted in the public test data of
    /// the `phonometry` project), and a public ISO 2631/VDI 2057 table gives
    /// the same curve at exact band centres (e.g. 0.899 at 12.59 Hz, 0.807 at
    /// 3.16 Hz), both consistent with the transfer function. The table is
    /// evaluated at the nominal frequencies: at exact centres
    /// (10^(n/10) Hz) the steep ends differ by up to 2.5 %.
    const WK_TABLE_3: [(f64, f64); 37] = [
        (0.1, 31.2),
        (0.125, 48.6),
        (0.16, 79.0),
        (0.2, 121.0),
        (0.25, 182.0),
        (0.315, 263.0),
        (0.4, 352.0),
        (0.5, 418.0),
        (0.63, 459.0),
        (0.8, 477.0),
        (1.0, 482.0),
        (1.25, 484.0),
        (1.6, 494.0),
        (2.0, 531.0),
        (2.5, 631.0),
        (3.15, 804.0),
        (4.0, 967.0),
        (5.0, 1039.0),
        (6.3, 1054.0),
        (8.0, 1036.0),
        (10.0, 988.0),
        (12.5, 902.0),
        (16.0, 768.0),
        (20.0, 636.0),
        (25.0, 513.0),
        (31.5, 405.0),
        (40.0, 314.0),
        (50.0, 246.0),
        (63.0, 186.0),
        (80.0, 132.0),
        (100.0, 88.7),
        (125.0, 54.0),
        (160.0, 28.5),
        (200.0, 15.2),
        (250.0, 7.90),
        (315.0, 3.98),
        (400.0, 1.95),
    ];

    /// Wd factors × 1000 of the same table at frequencies where we are sure
    /// of the value (same source caveat).
    const WD_TABLE_3: [(f64, f64); 8] = [
        (0.5, 853.0),
        (1.0, 1011.0),
        (2.0, 890.0),
        (4.0, 512.0),
        (8.0, 253.0),
        (16.0, 125.0),
        (31.5, 63.2),
        (63.0, 29.5),
    ];

    #[test]
    fn wk_matches_iso_2631_table_3_within_1_percent() {
        for (f, v) in WK_TABLE_3 {
            let g = weighting_gain(Weighting::Wk, f) * 1000.0;
            assert!((g / v - 1.0).abs() < 0.01, "Wk({f} Hz) = {g:.2}, table {v}");
        }
    }

    #[test]
    fn wd_matches_iso_2631_table_3_within_1_percent() {
        for (f, v) in WD_TABLE_3 {
            let g = weighting_gain(Weighting::Wd, f) * 1000.0;
            assert!((g / v - 1.0).abs() < 0.01, "Wd({f} Hz) = {g:.2}, table {v}");
        }
    }

    /// Minimal complex numbers, written independently of the library.
    #[derive(Clone, Copy)]
    struct C(f64, f64);
    impl C {
        fn mul(self, o: C) -> C {
            C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
        }
        fn div(self, o: C) -> C {
            let d = o.0 * o.0 + o.1 * o.1;
            C(
                (self.0 * o.0 + self.1 * o.1) / d,
                (self.1 * o.0 - self.0 * o.1) / d,
            )
        }
        fn abs(self) -> f64 {
            self.0.hypot(self.1)
        }
    }

    /// |W(j2πf)| from the product formula of MODELS §8, with ω = 2πf:
    /// the quadratic `1 + j ω/(Q w) − ω²/w²` and friends written out.
    fn product_formula(
        f: f64,
        f3: f64,
        f4: f64,
        q4: f64,
        step: Option<(f64, f64, f64, f64)>,
    ) -> f64 {
        let w = 2.0 * PI * f;
        let q = 1.0 / 2f64.sqrt();
        let (w1, w2) = (2.0 * PI * 0.4, 2.0 * PI * 100.0);
        // High pass: (jω)² / ((jω)² + jω w1/q + w1²)
        let hh = C(-w * w, 0.0).div(C(w1 * w1 - w * w, w * w1 / q));
        let hl = C(w2 * w2, 0.0).div(C(w2 * w2 - w * w, w * w2 / q));
        let (w3, w4) = (2.0 * PI * f3, 2.0 * PI * f4);
        let ht = C(1.0, w / w3).div(C(1.0 - (w / w4).powi(2), w / (q4 * w4)));
        let mut h = hh.mul(hl).mul(ht);
        if let Some((f5, q5, f6, q6)) = step {
            let (w5, w6) = (2.0 * PI * f5, 2.0 * PI * f6);
            let hs = C(1.0 - (w / w5).powi(2), w / (q5 * w5))
                .div(C(1.0 - (w / w6).powi(2), w / (q6 * w6)))
                .mul(C((w5 / w6).powi(2), 0.0));
            h = h.mul(hs);
        }
        h.abs()
    }

    #[test]
    fn gain_matches_independent_product_formula() {
        let mut f = 0.05;
        while f < 1000.0 {
            let wk = product_formula(f, 12.5, 12.5, 0.63, Some((2.37, 0.91, 3.35, 0.91)));
            let wd = product_formula(f, 2.0, 2.0, 0.63, None);
            let gk = weighting_gain(Weighting::Wk, f);
            let gd = weighting_gain(Weighting::Wd, f);
            assert!((gk / wk - 1.0).abs() < 1e-12, "Wk at {f}: {gk} vs {wk}");
            assert!((gd / wd - 1.0).abs() < 1e-12, "Wd at {f}: {gd} vs {wd}");
            f *= 1.05;
        }
        // Well-known values: Wk peaks at ≈ 1.054 near 6.3 Hz; Wd ≈ 1.011 at 1 Hz.
        assert!((weighting_gain(Weighting::Wk, 6.3) - 1.054).abs() < 5e-4);
        assert!((weighting_gain(Weighting::Wd, 1.0) - 1.011).abs() < 5e-4);
    }

    /// RMS of `y` over the last whole number of periods of `f_hz` that fits
    /// after `skip_s` (to exclude the start-up transient of the 0.4 Hz high
    /// pass, which decays by e⁻¹ every 0.56 s).
    fn steady_rms(y: &[f64], f_hz: f64, fs: f64, skip_s: f64) -> f64 {
        let available_s = y.len() as f64 / fs - skip_s;
        let periods = (available_s * f_hz).floor();
        let len = (periods / f_hz * fs).round() as usize;
        let tail = &y[y.len() - len..];
        (tail.iter().map(|v| v * v).sum::<f64>() / len as f64).sqrt()
    }

    const THIRD_OCTAVES_0P5_TO_80: [f64; 23] = [
        0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0,
        25.0, 31.5, 40.0, 50.0, 63.0, 80.0,
    ];

    /// Weighted RMS of a sine = |W(f)| × RMS within 1 %, 0.5–80 Hz, at
    /// fs = 1 kHz (IIR path), for both weightings, at the third-octave
    /// frequencies and at 79 extra log-spaced frequencies in between.
    #[test]
    fn time_domain_filter_matches_gain_for_sines() {
        let fs = 1000.0;
        let mut freqs = THIRD_OCTAVES_0P5_TO_80.to_vec();
        freqs.extend((0..=78).map(|i| 0.5 * 160f64.powf(i as f64 / 78.0)));
        for w in [Weighting::Wk, Weighting::Wd] {
            for &f in &freqs {
                let x = sine(1.0, f, fs, 40.0);
                let y = weight_signal(w, &x, fs);
                let got = steady_rms(&y, f, fs, 12.0);
                let want = weighting_gain(w, f) / 2f64.sqrt();
                assert!(
                    (got / want - 1.0).abs() < 0.01,
                    "{w:?} {f:.3} Hz: {got} vs {want}"
                );
            }
        }
    }

    /// The FFT path is the exact analog response: 0.1 % at fs = 1 kHz and at
    /// fs = 200 Hz (where [`weight_signal`] uses it because the 100 Hz band
    /// limit is at Nyquist), 0.5–80 Hz.
    #[test]
    fn frequency_domain_filter_matches_gain_for_sines() {
        for fs in [1000.0, 200.0] {
            for w in [Weighting::Wk, Weighting::Wd] {
                for f in THIRD_OCTAVES_0P5_TO_80 {
                    let x = sine(1.0, f, fs, 40.0);
                    let y = if fs < MIN_IIR_SAMPLE_RATE_HZ {
                        weight_signal(w, &x, fs)
                    } else {
                        weight_signal_fft(w, &x, fs)
                    };
                    let got = steady_rms(&y, f, fs, 12.0);
                    let want = weighting_gain(w, f) / 2f64.sqrt();
                    assert!(
                        (got / want - 1.0).abs() < 1e-3,
                        "fs {fs} {w:?} {f} Hz: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// A 5 Hz sine of 1 m/s² for T = 60 s, faded in over T_r = 4 s with a
    /// raised cosine `r(t) = (1 − cos(π t/T_r))/2` so that the weighting
    /// filter has no start-up overshoot (an abrupt start overshoots the
    /// steady peak by ~3 %, which would spoil the crest factor). After
    /// weighting it is a sine of amplitude `A = |Wk(5)|` times the slowly
    /// varying envelope, so with the means of r² and r⁴ over the fade, 3/8
    /// and 35/128:
    /// - VDV = A (3/8 (T − T_r + 35/128 T_r))^(1/4) (∫ sin⁴ = 3/8 per unit
    ///   time over whole periods);
    /// - a_w = A/√2 · sqrt((T − T_r + 3/8 T_r)/T);
    /// - crest factor = A / a_w (→ √2 for the steady part), MTVV = A/√2.
    ///
    /// Tolerance 0.5 % (the envelope is not exactly passed through the
    /// filter; sampled peak low by at most 1 − cos(π·5/1000) = 10⁻⁴).
    #[test]
    fn sine_vdv_crest_factor_and_mtvv() {
        let fs = 1000.0;
        let t = 60.0;
        let t_r = 4.0;
        let f = 5.0;
        let x: Vec<f64> = sine(1.0, f, fs, t)
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let ti = i as f64 / fs;
                let r = if ti < t_r {
                    0.5 * (1.0 - (PI * ti / t_r).cos())
                } else {
                    1.0
                };
                v * r
            })
            .collect();
        let s = comfort_stats(&x, fs, Weighting::Wk);
        let amp = weighting_gain(Weighting::Wk, f);
        let a_w = amp / 2f64.sqrt() * ((t - t_r + 3.0 / 8.0 * t_r) / t).sqrt();
        let vdv = amp * (3.0 / 8.0 * (t - t_r + 35.0 / 128.0 * t_r)).powf(0.25);
        let tol = 0.005;
        assert!(
            (s.weighted_rms_mps2 / a_w - 1.0).abs() < tol,
            "{} vs {a_w}",
            s.weighted_rms_mps2
        );
        assert!(
            (s.vdv_mps175 / vdv - 1.0).abs() < tol,
            "{} vs {vdv}",
            s.vdv_mps175
        );
        assert!(
            (s.weighted_peak_mps2 / amp - 1.0).abs() < tol,
            "{}",
            s.weighted_peak_mps2
        );
        assert!(
            (s.crest_factor / (amp / a_w) - 1.0).abs() < tol,
            "{}",
            s.crest_factor
        );
        assert!(
            (s.mtvv_mps2 / (amp / 2f64.sqrt()) - 1.0).abs() < tol,
            "{}",
            s.mtvv_mps2
        );
        assert!((s.duration_s - t).abs() < 1e-9);
        // a_w ≈ 0.73 m/s² reads "fairly uncomfortable" (0.5–1, overlapping
        // "a little uncomfortable" 0.315–0.63 only below 0.63).
        assert_eq!(s.label, ComfortLabel::FairlyUncomfortable);
    }

    /// Crest factor of a steady sine is √2 and VDV = A (3T/8)^(1/4): checked
    /// on the weighted signal past the start-up transient (12 s), over whole
    /// periods, so only the weighting gain enters.
    #[test]
    fn steady_sine_crest_factor_is_sqrt2() {
        let fs = 1000.0;
        let f = 8.0;
        let x = sine(2.0, f, fs, 42.0);
        let y = weight_signal(Weighting::Wk, &x, fs);
        let tail = &y[12_000..]; // 30 s = 240 whole periods
        let rms = (tail.iter().map(|v| v * v).sum::<f64>() / tail.len() as f64).sqrt();
        let peak = tail.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            (peak / rms / 2f64.sqrt() - 1.0).abs() < 1e-3,
            "{}",
            peak / rms
        );
        let amp = 2.0 * weighting_gain(Weighting::Wk, f);
        let want = amp * (3.0 * 30.0 / 8.0f64).powf(0.25);
        assert!(
            (vdv(tail, fs) / want - 1.0).abs() < 0.01,
            "{} vs {want}",
            vdv(tail, fs)
        );
    }

    /// VDV with the rectangle rule is exact for a constant: (a⁴ T)^(1/4).
    #[test]
    fn vdv_of_constant() {
        let x = vec![0.5; 8000];
        assert!((vdv(&x, 1000.0) - 0.5 * 8f64.powf(0.25)).abs() < 1e-12);
    }

    /// a = z̈ + x θ̈ + y φ̈: x forward, y left, pitch nose-up and roll
    /// left-up positive.
    #[test]
    fn point_acceleration_signs() {
        let heave = [1.0, 2.0, 0.0];
        let pitch = [0.5, -1.0, 1.0];
        let roll = [0.25, 2.0, 1.0];
        // Seat 2 m ahead of and 0.5 m to the right of the CG.
        let a = point_acceleration(&heave, Some(&pitch), Some(&roll), 2.0, -0.5);
        assert_eq!(a, vec![1.0 + 1.0 - 0.125, 2.0 - 2.0 - 1.0, 0.0 + 2.0 - 0.5]);
        // Nose-up pitch lifts the front and drops the rear.
        let front = point_acceleration(&[0.0], Some(&[1.0]), None, 1.5, 0.0);
        let rear = point_acceleration(&[0.0], Some(&[1.0]), None, -1.5, 0.0);
        assert_eq!((front[0], rear[0]), (1.5, -1.5));
        // Left-up roll lifts the left side.
        let left = point_acceleration(&[0.0], None, Some(&[2.0]), 0.0, 0.8);
        assert_eq!(left, vec![1.6]);
        // Missing angles count as zero; length is the shortest series.
        assert_eq!(
            point_acceleration(&heave, None, None, 3.0, 3.0),
            heave.to_vec()
        );
        assert_eq!(
            point_acceleration(&heave, Some(&pitch[..2]), None, 0.0, 0.0).len(),
            2
        );
    }
}

/// Comfort over a metric window of a simulated run: the weighting runs from
/// the run's start, only the statistics are of the window.
mod windowed_comfort {
    use roadrig::analysis::comfort::{ComfortStats, Weighting, comfort_stats_after};
    use roadrig::analysis::metrics::BodyComfort;
    use roadrig::preset::{self, Overrides};
    use roadrig::solve::Outputs;
    use std::path::Path;

    /// The car quarter on a steady 2 Hz sine for 60 s (its transients die
    /// out within a few seconds), at `dt_s`, over `window`, storing
    /// `outputs`: the sprung mass's comfort, and its comfort computed here
    /// from the stored acceleration (full outputs only).
    fn sprung_comfort(
        dt_s: f64,
        window: &str,
        outputs: Outputs,
    ) -> (BodyComfort, Option<ComfortStats>) {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
        let ov = Overrides {
            set: vec![
                "run.duration_s=60".into(),
                format!("run.dt_s={dt_s}"),
                format!("run.window_s={window}"),
            ],
            road: Some("sine:amplitude_m=0.001,frequency_hz=2".into()),
            load_case: None,
        };
        let mut preset = preset::load(&p, &ov).unwrap();
        preset.settings.outputs = outputs;
        let (from, to) = preset.window_s.unwrap();
        let run = roadrig::run::execute(&preset).unwrap_or_else(|e| panic!("{}", e.error));
        let c = run.metrics.comfort.iter().find(|c| c.name == "sprung");
        let heave = run.sim.model.bodies.iter().find(|b| b.name == "sprung");
        let direct = (outputs == Outputs::Full).then(|| {
            let out = &run.output;
            let range = out.window(from, to);
            let a = &out.dofs[heave.unwrap().heave].acceleration[..range.end];
            comfort_stats_after(a, range.start, 1.0 / dt_s, Weighting::Wk)
        });
        (c.unwrap().clone(), direct)
    }

    /// A steady sine's a_w does not depend on the window (the late 1 s
    /// window against the last 30 s, within 0.5 %), its crest factor is √2
    /// and its MTVV its a_w (within 0.5 %: the windows are whole periods of
    /// the 2 Hz sine up to one sample). With the weighting restarted at the
    /// window's start its transient made a_w 9 % high over 59–60 s, the
    /// crest factor 2.1 over 30–60 s and the MTVV 9 % above a_w. At 1 kHz
    /// (the streaming weighting) and at 200 Hz (the frequency-domain one),
    /// reduced as the solver goes and from the stored series, the same
    /// numbers; those of the stored series are the window's of the whole
    /// record weighted from the start.
    #[test]
    fn steady_sine_comfort_does_not_depend_on_the_window() {
        let tol = 0.005;
        for dt in [0.001, 0.005] {
            let mut late = Vec::new();
            for window in ["[30, 60]", "[59, 60]"] {
                let (streamed, _) = sprung_comfort(dt, window, Outputs::Summary);
                let (stored, direct) = sprung_comfort(dt, window, Outputs::Full);
                assert_eq!(streamed, stored, "{dt} s, {window}");
                let direct = direct.unwrap();
                assert_eq!(stored.weighted_rms_mps2, direct.weighted_rms_mps2);
                assert_eq!(stored.crest_factor, direct.crest_factor);
                assert_eq!(stored.mtvv_mps2, direct.mtvv_mps2);
                assert_eq!(stored.vdv_mps175, direct.vdv_mps175);
                assert_eq!(stored.rms_mps2, direct.rms_mps2);
                let c = stored;
                assert!(
                    (c.crest_factor / 2f64.sqrt() - 1.0).abs() < tol,
                    "{dt} s, {window}: crest factor {}",
                    c.crest_factor
                );
                assert!(
                    (c.mtvv_mps2 / c.weighted_rms_mps2 - 1.0).abs() < tol,
                    "{dt} s, {window}: MTVV {} vs a_w {}",
                    c.mtvv_mps2,
                    c.weighted_rms_mps2
                );
                late.push(c.weighted_rms_mps2);
            }
            assert!(
                (late[1] / late[0] - 1.0).abs() < tol,
                "{dt} s: a_w over 59–60 s {} vs over 30–60 s {}",
                late[1],
                late[0]
            );
        }
    }

    /// The MTVV's 1 s running RMS integrates the second before a window
    /// too: over a half-second window of a steady sine (a whole period of
    /// it) the MTVV is the a_w, not √½ of it (which the running RMS of the
    /// window's samples alone gives), streamed and stored alike.
    #[test]
    fn mtvv_of_a_short_window_counts_the_second_before_it() {
        for dt in [0.001, 0.005] {
            let (streamed, _) = sprung_comfort(dt, "[59.5, 60]", Outputs::Summary);
            let (stored, direct) = sprung_comfort(dt, "[59.5, 60]", Outputs::Full);
            assert_eq!(streamed, stored, "{dt} s");
            assert_eq!(stored.mtvv_mps2, direct.unwrap().mtvv_mps2, "{dt} s");
            let ratio = stored.mtvv_mps2 / stored.weighted_rms_mps2;
            assert!((ratio - 1.0).abs() < 0.005, "{dt} s: MTVV / a_w = {ratio}");
        }
    }
}

/// A one-side model (quarter and half cars, bus corners) stands for one
/// side of each axle: the axle's static load and ESAL are of both sides,
/// its wheel station doubled (2⁴ × the station's ESAL against the 80 kN
/// axle); its DLC and damage ratio are the station's. A full car's axles
/// are their two tyres.
#[test]
fn axle_loads_of_one_side_models_are_doubled() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let run = |name: &str| {
        let p = roadrig::preset::load(
            &root.join("presets").join(name),
            &roadrig::preset::Overrides {
                set: vec!["run.duration_s=5".into()],
                ..Default::default()
            },
        )
        .unwrap();
        roadrig::run::execute(&p).unwrap().metrics
    };
    let quarter = run("truck-quarter-2dof.toml");
    let (axle, tyre) = (&quarter.damage.axles[0], &quarter.damage.tyres[0]);
    assert!(axle.one_side_doubled);
    assert_eq!(axle.static_n, 2.0 * tyre.static_n);
    let station_esal = tyre.force.damage_fourth_power;
    assert!(
        (axle.esal / (16.0 * station_esal) - 1.0).abs() < 1e-12,
        "{axle:?}"
    );
    assert!((axle.esal_static - (axle.static_n / 80_000.0).powi(4)).abs() < 1e-15);
    assert!((axle.damage_ratio - tyre.damage_ratio).abs() < 1e-12);
    assert!((axle.dlc - tyre.dlc).abs() < 1e-15);

    let full = run("truck-full.toml");
    let front = &full.damage.axles[0];
    assert!(!front.one_side_doubled);
    let pair: f64 = full.damage.tyres[..2].iter().map(|t| t.static_n).sum();
    assert!((front.static_n - pair).abs() < 1e-9 * pair, "{front:?}");
    assert!((front.esal_static - (pair / 80_000.0).powi(4)).abs() < 1e-15);
}

/// The whole vehicle's ESAL per passage is the sum of its axles' (in the
/// JSON `metrics.damage.esal_total`, and each window's), and the text
/// summary says it, with each axle's DLC, in the run's road-damage table
/// and in every `run.windows_s` table.
#[test]
fn vehicle_esal_and_axle_dlc_are_in_the_text_and_the_json() {
    let bin = env!("CARGO_BIN_EXE_roadrig");
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/truck-full.toml");
    let args = [
        "run",
        preset,
        "--duration",
        "3",
        "--set",
        "run.windows_s=[[0, 1.5], [1.5, 3]]",
    ];
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(bin)
            .args(args)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let v: serde_json::Value = serde_json::from_str(&run(&["--json", "-"])).unwrap();
    let text = run(&[]);
    let readable = |x: f64| {
        // the summary's four significant digits (ESAL between 1e-3 and 1e5)
        let decimals = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    };
    let damages: Vec<&serde_json::Value> = std::iter::once(&v["metrics"]["damage"])
        .chain(
            v["windows"]
                .as_array()
                .unwrap()
                .iter()
                .map(|w| &w["metrics"]["damage"]),
        )
        .collect();
    assert_eq!(damages.len(), 3);
    // Each table's lines, in order: the run's, then the windows'.
    let mut rest = text.as_str();
    for d in damages {
        let axles = d["axles"].as_array().unwrap();
        assert_eq!(axles.len(), 2, "{d}");
        let sum: f64 = axles.iter().map(|a| a["esal"].as_f64().unwrap()).sum();
        let total = d["esal_total"].as_f64().unwrap();
        assert_eq!(total, sum, "{d}");
        assert!(total > 1.0, "{d}");
        let static_sum: f64 = axles
            .iter()
            .map(|a| a["esal_static"].as_f64().unwrap())
            .sum();
        assert_eq!(d["esal_static_total"].as_f64(), Some(static_sum), "{d}");
        for a in axles {
            let line = format!(
                "DLC {:.4}, ESAL {} per passage",
                a["dlc"].as_f64().unwrap(),
                readable(a["esal"].as_f64().unwrap())
            );
            let at = rest
                .find(&line)
                .unwrap_or_else(|| panic!("`{line}` not in\n{rest}"));
            rest = &rest[at..];
        }
        let line = format!(
            "ESAL {} per passage (the axles' sum), ratio to static {:.4}",
            readable(total),
            total / static_sum
        );
        let at = rest
            .find(&line)
            .unwrap_or_else(|| panic!("`{line}` not in\n{rest}"));
        assert!(rest[..at].trim_end().ends_with("vehicle"), "{rest}");
        rest = &rest[at..];
    }
}
