//! Roads: what each wheel rolls over.
//!
//! A road is one or two [`Track`]s (left and right). A track is either an
//! analytic shape (flat, sine, smoothed step) or a sampled [`Profile`]
//! (ISO 8608 synthesis, measured files, bumps, concatenations). The solver only
//! ever calls [`Track::eval`], which returns the height and the slope at a
//! distance, so every kind of road reaches the tyre the same way.
//!
//! Conventions: distance `x` in m along the road, height in m (up positive),
//! slope dimensionless (dh/dx). Before the start of a sampled profile the road
//! holds the first height (flat lead-in), after its end the last one.

pub mod envelope;
pub mod file;
pub mod iri;
pub mod iso8608;
pub mod shapes;
pub mod spec;
pub mod tracks;

use std::sync::Arc;

/// A road height profile sampled at a constant spacing.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Distance of the first sample, m.
    pub x0_m: f64,
    /// Sample spacing, m (> 0).
    pub dx_m: f64,
    /// Heights, m.
    pub heights_m: Vec<f64>,
}

impl Profile {
    pub fn new(x0_m: f64, dx_m: f64, heights_m: Vec<f64>) -> Self {
        assert!(dx_m > 0.0, "profile spacing must be positive");
        Self {
            x0_m,
            dx_m,
            heights_m,
        }
    }

    /// Length covered by the samples, m.
    pub fn length_m(&self) -> f64 {
        self.heights_m.len().saturating_sub(1) as f64 * self.dx_m
    }

    /// Distance of sample `i`, m.
    pub fn x_at(&self, i: usize) -> f64 {
        self.x0_m + i as f64 * self.dx_m
    }

    /// Height (m) and slope (dh/dx) at distance `x_m`, by cubic Hermite
    /// (Catmull-Rom) interpolation: continuous height and slope, so that the
    /// integrators keep their order between samples.
    #[inline]
    pub fn eval(&self, x_m: f64) -> (f64, f64) {
        let h = &self.heights_m;
        let n = h.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        if n == 1 {
            return (h[0], 0.0);
        }
        let s = (x_m - self.x0_m) / self.dx_m;
        if s <= 0.0 {
            return (h[0], 0.0);
        }
        let last = (n - 1) as f64;
        if s >= last {
            return (h[n - 1], 0.0);
        }
        let i = s as usize; // floor, s >= 0
        let t = s - i as f64;
        let p0 = h[i];
        let p1 = h[i + 1];
        // End tangents: one-sided at the ends.
        let m0 = if i == 0 {
            p1 - p0
        } else {
            0.5 * (p1 - h[i - 1])
        };
        let m1 = if i + 2 >= n {
            p1 - p0
        } else {
            0.5 * (h[i + 2] - p0)
        };
        let t2 = t * t;
        let t3 = t2 * t;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        let height = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1;
        let d00 = 6.0 * t2 - 6.0 * t;
        let d10 = 3.0 * t2 - 4.0 * t + 1.0;
        let d01 = -6.0 * t2 + 6.0 * t;
        let d11 = 3.0 * t2 - 2.0 * t;
        let slope = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) / self.dx_m;
        (height, slope)
    }
}

/// One track of a road as the solver sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum Track {
    Flat,
    /// `h = amplitude · sin(2π x / wavelength + phase)`.
    Sine {
        amplitude_m: f64,
        wavelength_m: f64,
        phase_rad: f64,
    },
    /// A rise of `height_m` at `at_m`, smoothed by a half cosine over `rise_m`
    /// (a true step would give an infinite tyre-damper force).
    Step {
        at_m: f64,
        height_m: f64,
        rise_m: f64,
    },
    /// A sampled profile read at `x + offset_m` (offset > 0 reads ahead: this
    /// is how a time-shifted right track is made without copying).
    Sampled {
        profile: Arc<Profile>,
        offset_m: f64,
    },
}

impl Track {
    pub fn sampled(profile: Profile) -> Self {
        Track::Sampled {
            profile: Arc::new(profile),
            offset_m: 0.0,
        }
    }

    /// Height (m) and slope (dh/dx) at distance `x_m`.
    #[inline]
    pub fn eval(&self, x_m: f64) -> (f64, f64) {
        match self {
            Track::Flat => (0.0, 0.0),
            Track::Sine {
                amplitude_m,
                wavelength_m,
                phase_rad,
            } => {
                let k = std::f64::consts::TAU / wavelength_m;
                let arg = k * x_m + phase_rad;
                (amplitude_m * arg.sin(), amplitude_m * k * arg.cos())
            }
            Track::Step {
                at_m,
                height_m,
                rise_m,
            } => {
                if x_m <= *at_m {
                    (0.0, 0.0)
                } else if x_m >= at_m + rise_m {
                    (*height_m, 0.0)
                } else {
                    let u = (x_m - at_m) / rise_m * std::f64::consts::PI;
                    (
                        0.5 * height_m * (1.0 - u.cos()),
                        0.5 * height_m * u.sin() * std::f64::consts::PI / rise_m,
                    )
                }
            }
            Track::Sampled { profile, offset_m } => profile.eval(x_m + offset_m),
        }
    }

    /// Where a sampled track's profile ends, m (past it the road is flat);
    /// `None` for a track defined everywhere.
    pub fn end_m(&self) -> Option<f64> {
        match self {
            Track::Sampled { profile, offset_m } => Some(
                profile.x0_m + profile.heights_m.len().saturating_sub(1) as f64 * profile.dx_m
                    - offset_m,
            ),
            _ => None,
        }
    }

    /// Sample the track on `[x0, x0 + length]` at `dx` (for plots, PSDs, IRI).
    pub fn sample(&self, x0_m: f64, length_m: f64, dx_m: f64) -> Profile {
        let n = (length_m / dx_m).round() as usize + 1;
        let heights = (0..n)
            .map(|i| self.eval(x0_m + i as f64 * dx_m).0)
            .collect();
        Profile::new(x0_m, dx_m, heights)
    }
}

/// Left and right tracks. Single-track vehicles use `left`.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    pub left: Track,
    pub right: Track,
    /// Human description for summaries and recording names, e.g. `ISO C (seed 7)`.
    pub label: String,
}

impl Road {
    pub fn flat() -> Self {
        Road {
            left: Track::Flat,
            right: Track::Flat,
            label: "flat".into(),
        }
    }

    pub fn track(&self, side: Side) -> &Track {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }
}

/// Which track a wheel runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_interpolates_samples_and_cubic_exactly() {
        // Catmull-Rom reproduces quadratics exactly in the interior.
        let dx = 0.1;
        let f = |x: f64| 0.3 * x * x - 0.2 * x + 0.05;
        let p = Profile::new(0.0, dx, (0..50).map(|i| f(i as f64 * dx)).collect());
        for &x in &[0.55, 1.234, 3.0, 4.01] {
            let (h, s) = p.eval(x);
            assert!((h - f(x)).abs() < 1e-12, "x = {x}: {h} vs {}", f(x));
            assert!((s - (0.6 * x - 0.2)).abs() < 1e-10);
        }
        assert_eq!(p.eval(-1.0), (f(0.0), 0.0));
        // Next to a step of the samples it undershoots by 2/27 of the step
        // at a third of the spacing before it (what the README says).
        let step = Profile::new(0.0, 1.0, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let low = (0..=1000)
            .map(|i| step.eval(1.0 + i as f64 / 1000.0).0)
            .fold(f64::INFINITY, f64::min);
        assert!((low + 2.0 / 27.0).abs() < 1e-6, "{low}");
        assert!((step.eval(1.0 + 2.0 / 3.0).0 + 2.0 / 27.0).abs() < 1e-12);
    }

    #[test]
    fn step_is_smooth_and_reaches_height() {
        let t = Track::Step {
            at_m: 1.0,
            height_m: 0.05,
            rise_m: 0.2,
        };
        assert_eq!(t.eval(0.9).0, 0.0);
        assert!((t.eval(1.1).0 - 0.025).abs() < 1e-15);
        assert_eq!(t.eval(1.3).0, 0.05);
        // slope integrates to the height
        let n = 2000;
        let area: f64 = (0..n)
            .map(|i| t.eval(1.0 + (i as f64 + 0.5) * 0.2 / n as f64).1 * 0.2 / n as f64)
            .sum();
        assert!((area - 0.05).abs() < 1e-8);
    }
}
