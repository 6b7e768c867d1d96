//! International Roughness Index (ASTM E1926, World Bank Technical Paper 46).
//!
//! The "golden car" quarter car normalised by the sprung mass:
//! `k_t/m_s = 653 s⁻²`, `k_s/m_s = 63.3 s⁻²`, `m_u/m_s = 0.15`,
//! `c_s/m_s = 6.0 s⁻¹`, at 80 km/h. With states
//! `z = [z_s, ż_s, z_u, ż_u]` and road input `y`:
//!
//! ```text
//! z̈_s = -K2 (z_s - z_u) - C (ż_s - ż_u)
//! z̈_u = [K2 (z_s - z_u) + C (ż_s - ż_u) + K1 (y - z_u)] / μ
//! ```
//!
//! Following the standard's algorithm, the model runs on *slopes*: the input
//! is the slope of the 250 mm moving-average profile,
//! `y'_i = (Y_{i+k} - Y_i) / (k dx)`, `k = max(1, round(0.25 m / dx))`, held
//! constant over each sample interval, and the states are the derivatives of
//! the displacements with respect to distance. Per interval `dt = dx / v`
//! the update is exact: `Z ← ST Z + PR y'` with `ST = e^{A dt}` and
//! `PR = A⁻¹ (ST − I) B` (matrix exponential with nalgebra). The state starts
//! at `Z1 = Z3 = (Y(11 m) − Y(0)) / 11 m`, `Z2 = Z4 = 0`. The rectified
//! suspension slope `|Z1 − Z3|` averaged over the profile is the IRI in m/m,
//! reported in m/km (= mm/m).

use nalgebra::{Matrix4, Vector4};

use super::Profile;

pub const K1_PER_S2: f64 = 653.0;
pub const K2_PER_S2: f64 = 63.3;
pub const MU: f64 = 0.15;
pub const C_PER_S: f64 = 6.0;
/// Simulation speed, m/s (80 km/h).
pub const SPEED_MPS: f64 = 80.0 / 3.6;
/// Moving-average base length, m.
pub const BASE_M: f64 = 0.25;
/// Lead-in length for the initial slope, m.
pub const LEAD_IN_M: f64 = 11.0;
/// Default reporting segment, m.
pub const DEFAULT_SEGMENT_M: f64 = 100.0;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Segment {
    pub from_m: f64,
    pub to_m: f64,
    pub iri_m_per_km: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IriResult {
    /// IRI of the whole profile, m/km.
    pub iri_m_per_km: f64,
    /// IRI per segment of `segment_m` (the last one may be shorter), m/km.
    pub segments: Vec<Segment>,
}

/// Continuous golden-car matrices `(A, B)`.
pub fn golden_car() -> (Matrix4<f64>, Vector4<f64>) {
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -K2_PER_S2, -C_PER_S, K2_PER_S2, C_PER_S,
        0.0, 0.0, 0.0, 1.0,
        K2_PER_S2 / MU, C_PER_S / MU, -(K1_PER_S2 + K2_PER_S2) / MU, -C_PER_S / MU,
    );
    let b = Vector4::new(0.0, 0.0, 0.0, K1_PER_S2 / MU);
    (a, b)
}

/// The standard's state-transition matrix and input vector for a sample interval `dx_m`.
pub fn transition(dx_m: f64) -> (Matrix4<f64>, Vector4<f64>) {
    let (a, b) = golden_car();
    let dt = dx_m / SPEED_MPS;
    let st = (a * dt).exp();
    // A is invertible (det = K1 K2 / μ > 0)
    let a_inv = a.try_inverse().unwrap_or_else(Matrix4::zeros);
    let pr = a_inv * (st - Matrix4::identity()) * b;
    (st, pr)
}

/// Coarsest sample spacing ASTM E1926 accepts for an IRI, m.
pub const MAX_SPACING_M: f64 = 0.3;

/// What the method needs of a profile `length_m` long sampled at `dx_m`
/// and of the reporting segment `segment_m`: the profile at least the
/// [`LEAD_IN_M`] lead-in (the initial slope is taken over it), the segment
/// at least the [`BASE_M`] moving-average base and one sample spacing, and
/// at most the profile's length (to the nearest sample).
/// `Err` says what is missing, in words for the user.
pub fn check(length_m: f64, dx_m: f64, segment_m: f64) -> Result<(), String> {
    if !(segment_m.is_finite() && segment_m > 0.0) {
        return Err(format!(
            "segment {segment_m} m: must be a positive length in m"
        ));
    }
    // the lead-in is 11 m to the nearest sample
    if length_m + 0.5 * dx_m < LEAD_IN_M {
        return Err(format!(
            "the profile is {} m long, shorter than the {LEAD_IN_M} m lead-in the IRI (ASTM E1926) needs for its initial slope; give a profile of at least {LEAD_IN_M} m",
            round_um(length_m)
        ));
    }
    let min_seg = BASE_M.max(dx_m);
    if segment_m < min_seg {
        return Err(format!(
            "segment {segment_m} m is shorter than the IRI can report: at least {} m (the {} mm moving-average base of ASTM E1926 and the profile's {} m spacing)",
            round_um(min_seg),
            BASE_M * 1e3,
            round_um(dx_m)
        ));
    }
    if segment_m > length_m + 0.5 * dx_m {
        let len = round_um(length_m);
        return Err(format!(
            "segment {segment_m} m is longer than the profile ({len} m at {dx_m} m); give at most {len} m"
        ));
    }
    Ok(())
}

/// `x` rounded to 1 µm, for messages without float noise.
fn round_um(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// IRI of a profile, and per segment (`None` = [`DEFAULT_SEGMENT_M`]). A
/// profile shorter than the moving-average base gives 0 and no segments.
pub fn iri(profile: &Profile, segment_m: Option<f64>) -> IriResult {
    let h = &profile.heights_m;
    let dx = profile.dx_m;
    let n = h.len();
    let k = ((BASE_M / dx).round() as usize).max(1);
    if n <= k || !(dx > 0.0) {
        return IriResult {
            iri_m_per_km: 0.0,
            segments: Vec::new(),
        };
    }
    let seg = segment_m
        .filter(|s| s.is_finite() && *s > 0.0)
        .unwrap_or(DEFAULT_SEGMENT_M);
    let (st, pr) = transition(dx);
    let i11 = ((LEAD_IN_M / dx).round() as usize).min(n - 1).max(1);
    let s0 = (h[i11] - h[0]) / (i11 as f64 * dx);
    let mut z = Vector4::new(s0, 0.0, s0, 0.0);
    let n_slopes = n - k;
    let base = k as f64 * dx;
    let total_len = (n - 1) as f64 * dx;
    let n_seg = ((total_len / seg).ceil() as usize).max(1);
    let mut seg_sum = vec![0.0; n_seg];
    let mut seg_cnt = vec![0usize; n_seg];
    let mut sum = 0.0;
    for i in 0..n_slopes {
        let yp = (h[i + k] - h[i]) / base;
        z = st * z + pr * yp;
        let rs = (z[0] - z[2]).abs();
        sum += rs;
        // interval i covers [x_i, x_{i+1}]
        let mid = (i as f64 + 0.5) * dx;
        let s = ((mid / seg).floor() as usize).min(n_seg - 1);
        seg_sum[s] += rs;
        seg_cnt[s] += 1;
    }
    let segments = (0..n_seg)
        .filter(|&s| seg_cnt[s] > 0)
        .map(|s| Segment {
            from_m: profile.x0_m + s as f64 * seg,
            to_m: profile.x0_m + ((s + 1) as f64 * seg).min(total_len),
            iri_m_per_km: 1000.0 * seg_sum[s] / seg_cnt[s] as f64,
        })
        .collect();
    IriResult {
        iri_m_per_km: 1000.0 * sum / n_slopes as f64,
        segments,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_and_constant_slope_give_zero() {
        let flat = Profile::new(0.0, 0.25, vec![0.0; 4001]);
        assert_eq!(iri(&flat, None).iri_m_per_km, 0.0);
        let slope = Profile::new(
            0.0,
            0.1,
            (0..10001).map(|i| 0.02 * i as f64 * 0.1).collect(),
        );
        let r = iri(&slope, None);
        assert!(r.iri_m_per_km.abs() < 1e-9, "{}", r.iri_m_per_km);
        assert_eq!(r.segments.len(), 10);
    }

    #[test]
    fn check_refuses_short_profiles_and_segments() {
        let e = check(3.0, 0.05, 100.0).unwrap_err();
        assert!(e.contains("3 m long") && e.contains("11 m lead-in"), "{e}");
        assert!(check(11.0, 0.05, 11.0).is_ok());
        assert!(check(10.96, 0.1, 10.96).is_ok()); // 11 m to the nearest sample
        let e = check(300.0, 0.05, 0.1).unwrap_err();
        assert!(e.contains("at least 0.25 m"), "{e}");
        let e = check(300.0, 0.5, 0.3).unwrap_err();
        assert!(e.contains("at least 0.5 m"), "{e}");
        assert!(check(300.0, 0.05, 0.25).is_ok());
        assert!(check(300.0, 0.05, 0.0).is_err());
        let e = check(50.0, 0.05, 100.0).unwrap_err();
        assert!(
            e.contains("segment 100 m is longer than the profile (50 m at 0.05 m)")
                && e.contains("give at most 50 m"),
            "{e}"
        );
        assert!(check(50.0, 0.05, 50.0).is_ok());
        assert!(check(50.0, 0.1, 50.04).is_ok()); // the length to the nearest sample
    }
}
