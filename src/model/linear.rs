//! Linearisation at static equilibrium: `M q̈ + C q̇ + K q = Σ_i (k_i u_i + c_i u̇_i) e_i`,
//! the road heights `u_i` under each tyre as inputs. Modal analysis and
//! frequency response work on this.

use nalgebra::{Complex, DMatrix, DVector, SymmetricEigen};

use super::statics::Equilibrium;
use super::{Attach, Model};

#[derive(Debug, Clone)]
pub struct LinearModel {
    pub dof_names: Vec<String>,
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
    /// Column i: generalised force per metre of road height under tyre i (k_t e).
    pub input_k: DMatrix<f64>,
    /// Column i: generalised force per m/s of road rate under tyre i (c_t e).
    pub input_c: DMatrix<f64>,
}

/// Add the stiffness `s` of an element between `a` and `b` (b may be ground) to `mat`.
fn add_element(mat: &mut DMatrix<f64>, a: &Attach, b: Option<&Attach>, s: f64) {
    let mut terms: Vec<(usize, f64)> = a.terms().to_vec();
    if let Some(b) = b {
        terms.extend(b.terms().iter().map(|&(i, c)| (i, -c)));
    }
    for &(i, ci) in &terms {
        for &(j, cj) in &terms {
            mat[(i, j)] += ci * cj * s;
        }
    }
}

/// Linearise at `eq`. Dampers use [`crate::model::DamperLaw::linearised`] at
/// `damper_speed_mps`. Tyres are taken as in contact.
pub fn linearise(model: &Model, eq: &Equilibrium, damper_speed_mps: f64) -> LinearModel {
    let n = model.n_dofs();
    let nt = model.tyres.len();
    let mut m = DMatrix::zeros(n, n);
    for (i, d) in model.dofs.iter().enumerate() {
        m[(i, i)] = d.inertia;
    }
    let mut k = DMatrix::zeros(n, n);
    let mut c = DMatrix::zeros(n, n);
    for s in &model.springs {
        let d = s.upper.value(&eq.q) - s.lower.value(&eq.q);
        add_element(&mut k, &s.upper, Some(&s.lower), s.law.tangent(d));
    }
    for dmp in &model.dampers {
        add_element(
            &mut c,
            &dmp.upper,
            Some(&dmp.lower),
            dmp.law.linearised(damper_speed_mps),
        );
    }
    let mut input_k = DMatrix::zeros(n, nt);
    let mut input_c = DMatrix::zeros(n, nt);
    for (i, t) in model.tyres.iter().enumerate() {
        add_element(&mut k, &t.wheel, t.pavement.as_ref(), t.stiffness_npm);
        add_element(&mut c, &t.wheel, t.pavement.as_ref(), t.damping_nspm);
        // Road height pushes the wheel up and the pavement down.
        for &(j, cj) in t.wheel.terms() {
            input_k[(j, i)] += cj * t.stiffness_npm;
            input_c[(j, i)] += cj * t.damping_nspm;
        }
        if let Some(p) = &t.pavement {
            for &(j, cj) in p.terms() {
                input_k[(j, i)] -= cj * t.stiffness_npm;
                input_c[(j, i)] -= cj * t.damping_nspm;
            }
        }
    }
    LinearModel {
        dof_names: model.dofs.iter().map(|d| d.name.clone()).collect(),
        m,
        c,
        k,
        input_k,
        input_c,
    }
}

impl LinearModel {
    /// Undamped natural angular frequencies (rad/s), ascending, and the mode
    /// shapes (columns, mass-normalised) from `K φ = ω² M φ`.
    pub fn undamped_modes(&self) -> (Vec<f64>, DMatrix<f64>) {
        let n = self.m.nrows();
        let inv_sqrt: DVector<f64> =
            DVector::from_iterator(n, (0..n).map(|i| 1.0 / self.m[(i, i)].sqrt()));
        let mut a = self.k.clone();
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] *= inv_sqrt[i] * inv_sqrt[j];
            }
        }
        let eig = SymmetricEigen::new(a);
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y]));
        let omegas = idx
            .iter()
            .map(|&i| eig.eigenvalues[i].max(0.0).sqrt())
            .collect();
        let mut shapes = DMatrix::zeros(n, n);
        for (col, &i) in idx.iter().enumerate() {
            for r in 0..n {
                shapes[(r, col)] = eig.eigenvectors[(r, i)] * inv_sqrt[r];
            }
        }
        (omegas, shapes)
    }

    /// The first-order system matrix `A = [[0, I], [−M⁻¹K, −M⁻¹C]]` (M is
    /// diagonal: masses and principal inertias); None when a DOF has no
    /// mass or inertia.
    pub fn state_matrix(&self) -> Option<DMatrix<f64>> {
        let n = self.m.nrows();
        let diagonal: Vec<f64> = (0..n).map(|i| self.m[(i, i)]).collect();
        if diagonal.iter().any(|&m| !(m.is_finite() && m > 0.0)) {
            return None;
        }
        let minv =
            DMatrix::from_diagonal(&DVector::from_iterator(n, diagonal.iter().map(|m| 1.0 / m)));
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, n), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &self.k));
        a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &self.c));
        Some(a)
    }

    /// The eigenvalues of the first-order system ([`Self::state_matrix`]);
    /// None when a DOF has no mass or inertia.
    pub fn eigenvalues(&self) -> Option<Vec<Complex<f64>>> {
        Some(
            self.state_matrix()?
                .complex_eigenvalues()
                .iter()
                .copied()
                .collect(),
        )
    }

    /// The mode of the first-order system of eigenvalue `lam` (one of
    /// [`Self::eigenvalues`]) and the DOF that dominates its eigenvector
    /// (the largest kinetic-energy share m_i |φ_i|²). None for a model
    /// without DOFs or with a DOF without mass or inertia.
    pub fn system_mode(&self, lam: Complex<f64>) -> Option<SystemMode> {
        let n = self.m.nrows();
        if n == 0 {
            return None;
        }
        let a = self.state_matrix()?;
        let rate = lam.norm();
        let ac: DMatrix<Complex<f64>> = a.map(|v| Complex::new(v, 0.0));
        let (_, x) = inverse_iteration(&ac, lam, rate.max(1e-300));
        let dof = (0..n)
            .max_by(|&i, &j| {
                let share = |k: usize| self.m[(k, k)] * x[k].norm_sqr();
                share(i).total_cmp(&share(j))
            })
            .unwrap_or(0);
        Some(SystemMode {
            rate,
            eigenvalue: if lam.im < 0.0 { lam.conj() } else { lam },
            dof,
        })
    }

    /// The eigenvalue of largest magnitude of the first-order system and
    /// the DOF that dominates its eigenvector. It is not what bounds an
    /// explicit integrator's step (a damped mode's direction matters too:
    /// [`crate::solve::Integrator::step_limit`]). None for a model without
    /// DOFs.
    pub fn stiffest(&self) -> Option<SystemMode> {
        let eig = self.eigenvalues()?;
        let lam = eig.iter().copied().fold(Complex::new(0.0, 0.0), |b, z| {
            if z.norm() > b.norm() { z } else { b }
        });
        self.system_mode(lam)
    }
}

/// A mode of the first-order system of a linearised model
/// ([`LinearModel::system_mode`]): the stiffest one, the one that bounds an
/// integrator's step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SystemMode {
    /// |λ|, rad/s.
    pub rate: f64,
    /// λ (Im λ ≥ 0): Re λ in 1/s, Im λ in rad/s.
    pub eigenvalue: Complex<f64>,
    /// The DOF that dominates the mode.
    pub dof: usize,
}

impl SystemMode {
    /// `wheel.heave at 10.2 Hz, ζ = 0.25` (`ζ = 4.1e-4` below 0.01, `0.00`
    /// below 1e-9) or, for a real eigenvalue,
    /// `wheel.heave, overdamped, |λ| = 2.00e4 1/s`.
    pub fn describe(&self, dof_names: &[String]) -> String {
        let name = dof_names.get(self.dof).map_or("?", String::as_str);
        // Real to the accuracy of the eigen-solver: an overdamped mode.
        if self.eigenvalue.im <= 1e-9 * self.rate {
            format!("{name}, overdamped, |λ| = {:.3e} 1/s", self.rate)
        } else {
            let zeta = -self.eigenvalue.re / self.rate;
            // A nearly undamped mode keeps its damping's size (it sets
            // Heun's step); below the eigen-solver's accuracy it is 0.
            let zeta = if zeta.abs() < 1e-9 {
                "0.00".to_string()
            } else if zeta.abs() >= 0.01 {
                format!("{zeta:.2}")
            } else {
                format!("{zeta:.1e}")
            };
            format!(
                "{name} at {:.1} Hz, ζ = {zeta}",
                self.rate / std::f64::consts::TAU
            )
        }
    }
}

/// Eigenvector of the complex matrix `a` for the eigenvalue estimate `lam`
/// by inverse iteration with a complex LU; returns the refined eigenvalue
/// (Rayleigh quotient) and the unit eigenvector.
pub fn inverse_iteration(
    a: &DMatrix<Complex<f64>>,
    lam: Complex<f64>,
    scale: f64,
) -> (Complex<f64>, DVector<Complex<f64>>) {
    let n = a.nrows();
    let mut x = DVector::from_iterator(
        n,
        (0..n).map(|i| Complex::new(1.0 + 0.37 * i as f64, 0.11 * i as f64)),
    );
    x /= Complex::new(x.norm(), 0.0);
    let mut mu = lam;
    for _ in 0..4 {
        // a tiny shift off the eigenvalue keeps the LU regular
        let shift = mu + Complex::new(1e-11 * scale, 1e-11 * scale);
        let mut s = a.clone();
        for i in 0..n {
            s[(i, i)] -= shift;
        }
        let lu = s.lu();
        let Some(y) = lu.solve(&x) else { break };
        let nrm = y.norm();
        if !(nrm.is_finite() && nrm > 0.0) {
            break;
        }
        x = y / Complex::new(nrm, 0.0);
        let ax = a * &x;
        mu = x.dotc(&ax) / x.dotc(&x);
    }
    (mu, x)
}
