//! Tyre enveloping by tandem elliptical cams (MODELS 3.3, after Schmeitz).
//!
//! One cam of half-length `a`, half-height `b` and exponent `c`
//! (`(x/a)^c + (z/b)^c = 1`) centred at `X` rests on the highest road point
//! under it:
//!
//! ```text
//! h(X) = max over |u| <= a of [ w(X+u) - b (1 - (1 - |u/a|^c)^(1/c)) ]
//! ```
//!
//! (so `h = w` on a flat road). Two cams sit at `X ± l_s/2`; the effective
//! height is their mean and the effective slope their difference over `l_s`:
//!
//! ```text
//! z_e(X) = (h(X - l_s/2) + h(X + l_s/2)) / 2,   z_e'(X) = (h(X + l_s/2) - h(X - l_s/2)) / l_s
//! ```
//!
//! On a sampled profile the maximum runs over the samples within the cam's
//! support (O(N · a/dx)); the cam heights at `X ± l_s/2` between samples come
//! from the Hermite interpolation of [`Profile::eval`]. Outside the profile the
//! road holds its end heights, as everywhere in `road`.

use crate::model::CamParams;

use super::Profile;

/// Assumed dimensionless cam scalings of commercial tyre property files
/// (MF-Swift style: `ELLIPS_*`). Typical values; **assumed**, not measured for
/// any particular tyre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipsScalings {
    /// l_s = ELLIPS_SHIFT · contact half-length.
    pub shift: f64,
    /// a = ELLIPS_LENGTH · unloaded radius.
    pub length: f64,
    /// b = ELLIPS_HEIGHT · unloaded radius.
    pub height: f64,
    /// c = ELLIPS_ORDER.
    pub order: f64,
}

/// ELLIPS_SHIFT 0.8, ELLIPS_LENGTH 1.0, ELLIPS_HEIGHT 1.0, ELLIPS_ORDER 1.75
/// (MODELS 3.3 gives 1.5–1.8 for the order; assumed).
pub const DEFAULT_ELLIPS: EllipsScalings = EllipsScalings {
    shift: 0.8,
    length: 1.0,
    height: 1.0,
    order: 1.75,
};

/// Cam parameters from a tyre's unloaded radius `r0` and contact half-length
/// `a_c` with the given scalings:
/// `a = ELLIPS_LENGTH · r0`, `b = ELLIPS_HEIGHT · r0`, `c = ELLIPS_ORDER`,
/// `l_s = ELLIPS_SHIFT · a_c`.
pub fn cam_params(
    unloaded_radius_m: f64,
    contact_half_length_m: f64,
    s: &EllipsScalings,
) -> CamParams {
    CamParams {
        half_length_m: s.length * unloaded_radius_m,
        half_height_m: s.height * unloaded_radius_m,
        exponent: s.order,
        spacing_m: s.shift * contact_half_length_m,
    }
}

/// **Assumed** default cams for a truck tyre: [`DEFAULT_ELLIPS`] applied to
/// the unloaded radius and contact half-length (e.g. an 11.00 R20 tyre of [F]:
/// r0 = 0.5425 m, contact half-length ≈ 0.10 m).
pub fn default_truck_cams(unloaded_radius_m: f64, contact_half_length_m: f64) -> CamParams {
    cam_params(unloaded_radius_m, contact_half_length_m, &DEFAULT_ELLIPS)
}

/// An enveloped road: effective height (same grid as the input) and the
/// effective slope at each sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Enveloped {
    pub height: Profile,
    pub slope: Vec<f64>,
}

/// Height of one cam centred on every sample of `profile`.
pub fn single_cam(profile: &Profile, cam: &CamParams) -> Vec<f64> {
    let h = &profile.heights_m;
    let n = h.len();
    if n == 0 {
        return Vec::new();
    }
    let dx = profile.dx_m;
    let a = cam.half_length_m.max(0.0);
    let b = cam.half_height_m.max(0.0);
    let c = if cam.exponent.is_finite() && cam.exponent > 0.0 {
        cam.exponent
    } else {
        2.0
    };
    let m = if a.is_finite() {
        ((a / dx).floor() as usize).min(n)
    } else {
        n
    };
    // cam drop below its centre height at offset j·dx
    let drop: Vec<f64> = (0..=m)
        .map(|j| {
            let r = ((j as f64 * dx) / a).min(1.0);
            if a == 0.0 {
                0.0
            } else {
                b * (1.0 - (1.0 - r.powf(c)).max(0.0).powf(1.0 / c))
            }
        })
        .collect();
    let at = |k: isize| h[k.clamp(0, n as isize - 1) as usize];
    (0..n as isize)
        .map(|i| {
            let mut best = at(i);
            for j in 1..=m as isize {
                let d = drop[j as usize];
                let v = at(i + j).max(at(i - j)) - d;
                if v > best {
                    best = v;
                }
            }
            best
        })
        .collect()
}

/// Tandem-cam effective road of `profile` (MODELS 3.3).
pub fn envelope(profile: &Profile, cam: &CamParams) -> Enveloped {
    let single = Profile {
        x0_m: profile.x0_m,
        dx_m: profile.dx_m,
        heights_m: single_cam(profile, cam),
    };
    let half = 0.5 * cam.spacing_m.max(0.0);
    let n = profile.heights_m.len();
    let mut height = Vec::with_capacity(n);
    let mut slope = Vec::with_capacity(n);
    for i in 0..n {
        let x = profile.x_at(i);
        if half > 0.0 {
            let (hr, _) = single.eval(x + half);
            let (hf, _) = single.eval(x - half);
            height.push(0.5 * (hr + hf));
            slope.push((hr - hf) / (2.0 * half));
        } else {
            let (h, s) = single.eval(x);
            height.push(h);
            slope.push(s);
        }
    }
    Enveloped {
        height: Profile {
            x0_m: profile.x0_m,
            dx_m: profile.dx_m,
            heights_m: height,
        },
        slope,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_stays_flat_and_defaults() {
        let p = Profile::new(0.0, 0.05, vec![0.01; 100]);
        let cam = default_truck_cams(0.5425, 0.1);
        assert!((cam.spacing_m - 0.08).abs() < 1e-12);
        let e = envelope(&p, &cam);
        assert!(e.height.heights_m.iter().all(|h| (h - 0.01).abs() < 1e-15));
        assert!(e.slope.iter().all(|s| s.abs() < 1e-12));
    }
}
