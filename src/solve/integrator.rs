//! Fixed-step explicit Runge–Kutta methods given by their Butcher tableaux.

use std::fmt;
use std::str::FromStr;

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

    /// Radius (in units of |λ| h) of the stable region along the imaginary
    /// axis, where a lightly damped mode's eigenvalues lie.
    pub fn stability_limit(self) -> f64 {
        match self {
            Integrator::Rk4 => 2.828,
            Integrator::BogackiShampine3 => 1.732,
            // Heun is unstable on the imaginary axis: growth is (|λ|h)^4/4 per
            // step, so only small steps are usable.
            Integrator::Heun2 => 0.5,
        }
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
}
