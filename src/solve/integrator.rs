//! Fixed-step explicit Runge–Kutta methods given by their Butcher tableaux.

use std::fmt;
use std::str::FromStr;

use nalgebra::Complex;

use crate::model::linear::{LinearModel, SystemMode};

/// |cos θ| of an eigenvalue below this is the imaginary axis (an undamped
/// mode, to the eigen-solver's accuracy).
const UNDAMPED: f64 = 1e-9;
/// Eigenvalues below this share of the largest |λ| are rigid modes.
const RIGID: f64 = 1e-9;
/// The scan for the edge of the stable region, in |z| = h |λ|: from here…
const SCAN_START: f64 = 1e-6;
/// …by this factor a point.
const SCAN_RATIO: f64 = 1.01;

/// The largest stable step of an integrator on a linearised model
/// ([`Integrator::step_limit`]) and the mode that sets it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLimit {
    /// s.
    pub dt_s: f64,
    pub mode: SystemMode,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta.
    Rk4,
    /// Bogacki–Shampine third-order method (MATLAB/Simulink "ode3"), the
    /// fixed-step solver of the bus study.
    BogackiShampine3,
    /// Heun's second-order method (explicit trapezoidal rule).
    Heun2,
}

impl Integrator {
    pub const ALL: [Integrator; 3] = [
        Integrator::Rk4,
        Integrator::BogackiShampine3,
        Integrator::Heun2,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::BogackiShampine3 => "bs3",
            Integrator::Heun2 => "heun2",
        }
    }

    pub fn order(self) -> u32 {
        self.tableau().order
    }

    /// The coefficients `r_k` of the method's stability polynomial
    /// `R(z) = Σ r_k z^k`, the factor one step multiplies `y` by on
    /// `y' = λy` (`z = hλ`): `r_0 = 1`, `r_k = bᵀ A^{k−1} 𝟙` from the
    /// tableau. With as many stages as its order (all three methods), `R` is
    /// the Taylor polynomial of `e^z` to that degree.
    pub fn stability_polynomial(self) -> Vec<f64> {
        let t = self.tableau();
        let s = t.stages();
        let mut coefficients = vec![1.0];
        let mut v = vec![1.0; s];
        for _ in 0..s {
            coefficients.push(t.b.iter().zip(&v).map(|(b, v)| b * v).sum());
            v = (0..s)
                .map(|i| t.a[i].iter().zip(&v).map(|(a, v)| a * v).sum())
                .collect();
        }
        coefficients
    }

    /// The largest stable step (s) of the method on `y' = λy`: the first
    /// `h > 0` where `|R(hλ)|` exceeds 1 along the ray `hλ`. A mode within
    /// the eigen-solver's accuracy of the imaginary axis (undamped) is taken
    /// on it: 0 when the method is unstable there at any step (Heun). None
    /// when `λ` bounds no step: `λ = 0` (a rigid mode) or a mode that grows
    /// by itself (Re λ > 0).
    pub fn stable_step(self, lambda: Complex<f64>) -> Option<f64> {
        let rate = lambda.norm();
        if !(rate > 0.0 && rate.is_finite()) {
            return None;
        }
        let cos = lambda.re / rate;
        if cos > UNDAMPED {
            return None;
        }
        let direction = if cos >= -UNDAMPED {
            Complex::new(0.0, 1.0)
        } else {
            Complex::new(cos, lambda.im.abs() / rate)
        };
        Some(self.stable_radius(direction) / rate)
    }

    /// The first `r > 0` where `|R(r w)|` exceeds 1, for `|w| = 1`,
    /// `Re w ≤ 0`. `g(r) = |R(r w)|² − 1 = Σ_{n=1}^{2s} d_n r^n` with
    /// `d_n = Σ_{j+k=n} r_j r_k cos((j−k)θ)`; up to the method's order
    /// `|R|²` is `|e^z|² = e^{2r cos θ}`, so those `d_n` are
    /// `(2 cos θ)^n / n!`, taken so: exact, and 0 on the imaginary axis,
    /// where the sums would leave rounding errors to compete with `g` near
    /// `r = 0`. `g(r) / r` (`2 cos θ ≤ 0` at 0) is scanned on a geometric
    /// grid in `r` up to a bound on its roots, then the first sign change
    /// is bisected; 0 when it is positive from the start.
    fn stable_radius(self, w: Complex<f64>) -> f64 {
        let r = self.stability_polynomial();
        let s = r.len() - 1;
        let p = self.order() as usize;
        let mut powers = vec![Complex::new(1.0, 0.0); s + 1];
        for m in 1..=s {
            powers[m] = powers[m - 1] * w;
        }
        // p(x) = g(x) / x = Σ d_{n+1} x^n.
        let mut d = vec![0.0; 2 * s];
        let mut factorial = 1.0;
        for (n, dn) in d.iter_mut().enumerate() {
            let n = n + 1;
            if n <= p {
                factorial *= n as f64;
                *dn = (2.0 * w.re).powi(n as i32) / factorial;
            } else {
                *dn = (n.saturating_sub(s)..=n.min(s))
                    .map(|j| r[j] * r[n - j] * powers[j.abs_diff(n - j)].re)
                    .sum();
            }
        }
        let g_over_r = |x: f64| d.iter().rev().fold(0.0, |acc, &c| acc * x + c);
        // Every root of g is below Fujiwara's bound.
        let lead = d[2 * s - 1];
        let bound = 2.0
            * (1..2 * s)
                .map(|n| (d[n - 1] / lead).abs().powf(1.0 / (2 * s - n) as f64))
                .fold(0.0, f64::max);
        let mut lo = SCAN_START;
        if g_over_r(lo) >= 0.0 {
            return 0.0;
        }
        let mut hi = lo;
        while hi < bound {
            hi = lo * SCAN_RATIO;
            if g_over_r(hi) >= 0.0 {
                break;
            }
            lo = hi;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if g_over_r(mid) >= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lo
    }

    /// The largest stable step (s) of the method on the linearised model
    /// and the mode that sets it: the least [`Self::stable_step`] of the
    /// first-order system's eigenvalues, rigid modes (|λ| below 1e-9 of the
    /// largest) aside. It may be another mode than the stiffest: a damped
    /// mode's direction in the complex plane matters as well as |λ|. None
    /// when no mode bounds the step.
    pub fn step_limit(self, lin: &LinearModel) -> Option<StepLimit> {
        let eig = lin.eigenvalues()?;
        let largest = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let (dt_s, lam) = eig
            .iter()
            .filter(|z| z.im >= 0.0 && z.norm() > RIGID * largest)
            .filter_map(|&z| Some((self.stable_step(z)?, z)))
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        Some(StepLimit {
            dt_s,
            mode: lin.system_mode(lam)?,
        })
    }

    pub fn tableau(self) -> Tableau {
        match self {
            Integrator::Rk4 => Tableau {
                order: 4,
                c: &[0.0, 0.5, 0.5, 1.0],
                a: &[&[], &[0.5], &[0.0, 0.5], &[0.0, 0.0, 1.0]],
                b: &[1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
            },
            Integrator::BogackiShampine3 => Tableau {
                order: 3,
                c: &[0.0, 0.5, 0.75],
                a: &[&[], &[0.5], &[0.0, 0.75]],
                b: &[2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0],
            },
            Integrator::Heun2 => Tableau {
                order: 2,
                c: &[0.0, 1.0],
                a: &[&[], &[1.0]],
                b: &[0.5, 0.5],
            },
        }
    }
}

impl fmt::Display for Integrator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "rk4" => Ok(Integrator::Rk4),
            "bs3" | "ode3" | "bogacki-shampine" => Ok(Integrator::BogackiShampine3),
            "heun2" | "heun" => Ok(Integrator::Heun2),
            _ => Err(format!(
                "unknown integrator `{s}`: expected rk4, bs3 (Bogacki–Shampine, ode3) or heun2"
            )),
        }
    }
}

/// A Butcher tableau of an explicit method.
#[derive(Debug, Clone, Copy)]
pub struct Tableau {
    pub order: u32,
    pub c: &'static [f64],
    pub a: &'static [&'static [f64]],
    pub b: &'static [f64],
}

impl Tableau {
    pub fn stages(&self) -> usize {
        self.b.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableaux_are_consistent() {
        for m in Integrator::ALL {
            let t = m.tableau();
            assert!((t.b.iter().sum::<f64>() - 1.0).abs() < 1e-15, "{m}");
            for (i, row) in t.a.iter().enumerate() {
                assert!(
                    (row.iter().sum::<f64>() - t.c[i]).abs() < 1e-15,
                    "{m} row {i}"
                );
            }
            // second-order condition Σ b c = 1/2
            let bc: f64 = t.b.iter().zip(t.c).map(|(b, c)| b * c).sum();
            assert!((bc - 0.5).abs() < 1e-15);
            assert_eq!(m.name().parse::<Integrator>().unwrap(), m);
        }
    }

    /// With as many stages as their order, the three methods' stability
    /// polynomials are the Taylor polynomials of e^z to that degree.
    #[test]
    fn stability_polynomials_are_taylor_polynomials() {
        for m in Integrator::ALL {
            let r = m.stability_polynomial();
            assert_eq!(r.len(), m.order() as usize + 1, "{m}");
            let mut factorial = 1.0;
            for (k, &rk) in r.iter().enumerate() {
                if k > 0 {
                    factorial *= k as f64;
                }
                assert!((rk * factorial - 1.0).abs() < 1e-14, "{m}: r_{k} = {rk}");
            }
        }
    }

    /// |R(z)| for the Taylor polynomial of degree `p`, evaluated directly.
    fn amplification(p: usize, z: Complex<f64>) -> f64 {
        let mut term = Complex::new(1.0, 0.0);
        let mut sum = term;
        for k in 1..=p {
            term = term * z / k as f64;
            sum += term;
        }
        sum.norm()
    }

    /// Closed forms: on the negative real axis the edge is the real root of
    /// `R(−x) = ±1` (rk4: x³ − 4x² + 12x − 24 = 0, 2.7853; bs3:
    /// x³ − 3x² + 6x − 12 = 0, 2.5127; Heun: 2); on the imaginary axis
    /// |R(iy)|² = 1 − y⁶/72 + y⁸/576 (rk4, 2√2), 1 − y⁴/12 + y⁶/36 (bs3,
    /// √3), 1 + y⁴/4 (Heun: no stable step); a rigid or growing mode bounds
    /// none.
    #[test]
    fn stable_steps_on_the_axes_are_the_closed_forms() {
        let cubic_root = |b: f64, c: f64, d: f64| {
            // the one real root of x³ + b x² + c x + d, by Newton from 3
            let mut x = 3.0_f64;
            for _ in 0..50 {
                x -= (((x + b) * x + c) * x + d) / ((3.0 * x + 2.0 * b) * x + c);
            }
            x
        };
        let real = [
            (Integrator::Rk4, cubic_root(-4.0, 12.0, -24.0)),
            (Integrator::BogackiShampine3, cubic_root(-3.0, 6.0, -12.0)),
            (Integrator::Heun2, 2.0),
        ];
        assert!((real[0].1 - 2.785_293_563).abs() < 1e-8);
        assert!((real[1].1 - 2.512_745_327).abs() < 1e-8);
        for (m, x) in real {
            for a in [1e-3, 1.0, 250.0, 3e5] {
                let h = m.stable_step(Complex::new(-a, 0.0)).unwrap();
                assert!(
                    (h * a / x - 1.0).abs() < 1e-10,
                    "{m} a = {a}: {} vs {x}",
                    h * a
                );
            }
        }
        let imaginary = [
            (Integrator::Rk4, 8.0_f64.sqrt()),
            (Integrator::BogackiShampine3, 3.0_f64.sqrt()),
            (Integrator::Heun2, 0.0),
        ];
        for (m, y) in imaginary {
            for w in [1.0, 60.0, 2e4] {
                // exactly on the axis, and within the solver's noise of it
                for re in [0.0, 1e-13 * w, -1e-13 * w] {
                    let h = m.stable_step(Complex::new(re, w)).unwrap();
                    assert!(
                        (h * w - y).abs() < 1e-10 * y.max(1.0),
                        "{m}: {} vs {y}",
                        h * w
                    );
                }
            }
            assert_eq!(m.stable_step(Complex::new(0.0, 0.0)), None);
            assert_eq!(m.stable_step(Complex::new(1.0, 50.0)), None);
            assert_eq!(m.stable_step(Complex::new(1.0, 0.0)), None);
        }
    }

    /// Along rays of every damping ratio (and nearly undamped ones), the
    /// edge found is where a direct evaluation of |R| on a fine uniform grid
    /// first exceeds 1; just inside it |R| ≤ 1, just outside |R| > 1. Heun's
    /// edge for a lightly damped mode follows |R|² ≈ 1 − 2ζr + r⁴/4:
    /// r ≈ (8ζ)^{1/3}.
    #[test]
    fn stable_steps_match_a_direct_scan_of_the_amplification() {
        for m in Integrator::ALL {
            let p = m.order() as usize;
            for i in 0..=60 {
                let zeta = i as f64 / 60.0;
                let w = Complex::new(-zeta, (1.0 - zeta * zeta).sqrt());
                let r = m.stable_step(w).unwrap();
                assert!(
                    amplification(p, w * (r * (1.0 - 1e-7))) <= 1.0 + 1e-15,
                    "{m} ζ = {zeta}"
                );
                if r > 0.0 {
                    assert!(
                        amplification(p, w * (r * (1.0 + 1e-6))) > 1.0,
                        "{m} ζ = {zeta}"
                    );
                }
                if zeta < 0.02 {
                    continue; // |R| − 1 is lost to rounding at small r
                }
                let step = 2e-4;
                let first = (1..40_000)
                    .map(|k| k as f64 * step)
                    .find(|&x| amplification(p, w * x) > 1.0)
                    .unwrap();
                assert!(
                    (first - r).abs() <= step * (1.0 + 1e-9),
                    "{m} ζ = {zeta}: {r} vs the scan's {first}"
                );
            }
            for zeta in [1e-8_f64, 1e-6, 1e-4, 1e-2] {
                let w = Complex::new(-zeta, (1.0 - zeta * zeta).sqrt());
                let r = m.stable_step(w).unwrap();
                let expected = match m {
                    Integrator::Rk4 => 8.0_f64.sqrt(),
                    Integrator::BogackiShampine3 => 3.0_f64.sqrt(),
                    Integrator::Heun2 => (8.0 * zeta).cbrt(),
                };
                assert!(
                    (r / expected - 1.0).abs() < 0.1,
                    "{m} ζ = {zeta}: {r} vs {expected}"
                );
            }
        }
    }
}
