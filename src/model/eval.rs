//! The right-hand side of the equations of motion, with the energy
//! accumulators that make the ledger exact to integrator accuracy.
//!
//! State layout (see [`Layout`]): `[q (n) | q̇ (n) | E_damper (nd) |
//! E_tyre_damping (nt) | W_road (nt)]`. The last two groups are integrated
//! powers: energy dissipated in each damper and tyre, and work done by the
//! road on each tyre.

use super::Model;

/// The road as one tyre sees it at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TyreInput {
    /// Effective road height z_e, m.
    pub height_m: f64,
    /// Its time derivative ż_e = v · dz_e/dx, m/s.
    pub rate_mps: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub n: usize,
    pub n_dampers: usize,
    pub n_tyres: usize,
}

impl Layout {
    pub fn of(model: &Model) -> Self {
        Layout {
            n: model.n_dofs(),
            n_dampers: model.dampers.len(),
            n_tyres: model.tyres.len(),
        }
    }
    pub fn len(&self) -> usize {
        2 * self.n + self.n_dampers + 2 * self.n_tyres
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn vel(&self) -> usize {
        self.n
    }
    pub fn damper_energy(&self) -> usize {
        2 * self.n
    }
    pub fn tyre_energy(&self) -> usize {
        2 * self.n + self.n_dampers
    }
    pub fn road_work(&self) -> usize {
        2 * self.n + self.n_dampers + self.n_tyres
    }
}

/// Element values at one instant, filled by [`Evaluator::rhs`] when asked.
#[derive(Debug, Clone, Default)]
pub struct Probe {
    /// Tyre contact force (road on tyre, up), N — total, not dynamic.
    pub tyre_force_n: Vec<f64>,
    /// Tyre compression Δ, m (negative = in the air).
    pub tyre_compression_m: Vec<f64>,
    /// Power dissipated in each tyre's damping, W.
    pub tyre_power_w: Vec<f64>,
    /// Damper tension (positive = pulling, i.e. resisting extension), N.
    pub damper_force_n: Vec<f64>,
    /// Damper extension rate (positive = rebound), m/s.
    pub damper_velocity_mps: Vec<f64>,
    /// Damper dissipated power, W (≥ 0).
    pub damper_power_w: Vec<f64>,
    /// Spring tension, N.
    pub spring_force_n: Vec<f64>,
    /// Spring extension from free length, m.
    pub spring_extension_m: Vec<f64>,
}

impl Probe {
    pub fn for_model(m: &Model) -> Self {
        Probe {
            tyre_force_n: vec![0.0; m.tyres.len()],
            tyre_compression_m: vec![0.0; m.tyres.len()],
            tyre_power_w: vec![0.0; m.tyres.len()],
            damper_force_n: vec![0.0; m.dampers.len()],
            damper_velocity_mps: vec![0.0; m.dampers.len()],
            damper_power_w: vec![0.0; m.dampers.len()],
            spring_force_n: vec![0.0; m.springs.len()],
            spring_extension_m: vec![0.0; m.springs.len()],
        }
    }
}

/// The relative coordinate of an element, `r = u_a − u_b = Σ c q[idx]`, as
/// one flat row (up to three DOFs per end).
#[derive(Debug, Clone, Copy)]
struct Row {
    idx: [usize; 6],
    c: [f64; 6],
    n: usize,
}

impl Row {
    fn between(a: &super::Attach, b: Option<&super::Attach>) -> Row {
        let mut row = Row {
            idx: [0; 6],
            c: [0.0; 6],
            n: 0,
        };
        let b_terms = b.map(|b| b.terms()).unwrap_or(&[]);
        for (&(i, c), sign) in a
            .terms()
            .iter()
            .map(|t| (t, 1.0))
            .chain(b_terms.iter().map(|t| (t, -1.0)))
        {
            match row.idx[..row.n].iter().position(|&j| j == i) {
                Some(k) => row.c[k] += sign * c,
                None => {
                    row.idx[row.n] = i;
                    row.c[row.n] = sign * c;
                    row.n += 1;
                }
            }
        }
        row
    }

    #[inline(always)]
    fn dot(&self, x: &[f64]) -> f64 {
        self.idx
            .iter()
            .zip(&self.c)
            .take(self.n)
            .map(|(&i, &c)| c * x[i])
            .sum()
    }

    /// Add a force `f` acting on end a (and −f on end b).
    #[inline(always)]
    fn scatter(&self, f: f64, out: &mut [f64]) {
        for (&i, &c) in self.idx.iter().zip(&self.c).take(self.n) {
            out[i] += c * f;
        }
    }
}

/// Evaluates the model's derivatives without allocating.
pub struct Evaluator<'m> {
    pub model: &'m Model,
    pub layout: Layout,
    inv_inertia: Vec<f64>,
    gravity_force: Vec<f64>,
    forces: Vec<f64>,
    spring_rows: Vec<Row>,
    damper_rows: Vec<Row>,
    /// Wheel minus road surface (pavement mass, or nothing on a rigid road).
    tyre_rows: Vec<Row>,
}

impl<'m> Evaluator<'m> {
    pub fn new(model: &'m Model) -> Self {
        let n = model.n_dofs();
        let inv_inertia = model.dofs.iter().map(|d| 1.0 / d.inertia).collect();
        let mut gravity_force = vec![0.0; n];
        for b in &model.bodies {
            gravity_force[b.heave] = -b.mass_kg * model.gravity_mps2;
        }
        Evaluator {
            model,
            layout: Layout::of(model),
            inv_inertia,
            gravity_force,
            forces: vec![0.0; n],
            spring_rows: model
                .springs
                .iter()
                .map(|s| Row::between(&s.upper, Some(&s.lower)))
                .collect(),
            damper_rows: model
                .dampers
                .iter()
                .map(|d| Row::between(&d.upper, Some(&d.lower)))
                .collect(),
            tyre_rows: model
                .tyres
                .iter()
                .map(|t| Row::between(&t.wheel, t.pavement.as_ref()))
                .collect(),
        }
    }

    /// Tyre compression Δ and its rate Δ̇.
    #[inline]
    fn tyre_compression(&self, i: usize, q: &[f64], v: &[f64], input: TyreInput) -> (f64, f64) {
        let t = &self.model.tyres[i];
        let (zs, vs) = match &t.pavement {
            Some(p) => (p.value(q), p.value(v)),
            None => (0.0, 0.0),
        };
        (
            zs + input.height_m - t.wheel.value(q),
            vs + input.rate_mps - t.wheel.value(v),
        )
    }

    /// The contact switching function g = k Δ + c Δ̇ of tyre `i`: the force
    /// the tyre would carry. Contact holds while g > 0.
    pub fn contact_function(&self, i: usize, y: &[f64], input: TyreInput) -> f64 {
        let n = self.layout.n;
        let (d, dd) = self.tyre_compression(i, &y[..n], &y[n..2 * n], input);
        let t = &self.model.tyres[i];
        t.stiffness_npm * d + t.damping_nspm * dd
    }

    /// dy/dt. `contact[i]` fixes each tyre's mode for the step (the solver
    /// locates the switches), so the right-hand side is smooth within a step.
    pub fn rhs(
        &mut self,
        y: &[f64],
        inputs: &[TyreInput],
        contact: &[bool],
        dy: &mut [f64],
        mut probe: Option<&mut Probe>,
    ) {
        let lay = self.layout;
        let n = lay.n;
        let (q, rest) = y.split_at(n);
        let v = &rest[..n];
        self.forces.copy_from_slice(&self.gravity_force);
        let forces = &mut self.forces;
        let m = self.model;

        for (i, (s, row)) in m.springs.iter().zip(&self.spring_rows).enumerate() {
            let d = row.dot(q);
            let t = s.law.tension(d);
            row.scatter(-t, forces);
            if let Some(p) = probe.as_deref_mut() {
                p.spring_force_n[i] = t;
                p.spring_extension_m[i] = d;
            }
        }
        let e0 = lay.damper_energy();
        for (i, (dmp, row)) in m.dampers.iter().zip(&self.damper_rows).enumerate() {
            let rate = row.dot(v);
            let t = dmp.law.force(rate);
            row.scatter(-t, forces);
            let power = t * rate;
            dy[e0 + i] = power;
            if let Some(p) = probe.as_deref_mut() {
                p.damper_force_n[i] = t;
                p.damper_velocity_mps[i] = rate;
                p.damper_power_w[i] = power;
            }
        }
        let te = lay.tyre_energy();
        let tw = lay.road_work();
        for (i, (t, row)) in m.tyres.iter().zip(&self.tyre_rows).enumerate() {
            let d = inputs[i].height_m - row.dot(q);
            let dd = inputs[i].rate_mps - row.dot(v);
            let f = if contact[i] {
                t.stiffness_npm * d + t.damping_nspm * dd
            } else {
                0.0
            };
            row.scatter(f, forces);
            // Stored energy is ½ k max(Δ,0)²; everything else the tyre absorbs
            // is dissipated: F Δ̇ − k Δ⁺ Δ̇ (≥ 0 in both modes).
            let diss = (f - t.stiffness_npm * d.max(0.0)) * dd;
            dy[te + i] = diss;
            dy[tw + i] = f * inputs[i].rate_mps;
            if let Some(p) = probe.as_deref_mut() {
                p.tyre_force_n[i] = f;
                p.tyre_compression_m[i] = d;
                p.tyre_power_w[i] = diss;
            }
        }
        dy[..n].copy_from_slice(v);
        for j in 0..n {
            dy[n + j] = forces[j] * self.inv_inertia[j];
        }
    }

    /// Kinetic and potential energy (J) of a state; potential includes
    /// gravity (Σ m g z) and the tyres' ½ k max(Δ,0)².
    pub fn energies(&self, y: &[f64], inputs: &[TyreInput]) -> (f64, f64) {
        let n = self.layout.n;
        let m = self.model;
        let (q, v) = (&y[..n], &y[n..2 * n]);
        let kinetic: f64 = m
            .dofs
            .iter()
            .zip(v)
            .map(|(d, v)| 0.5 * d.inertia * v * v)
            .sum();
        let mut potential: f64 = m
            .bodies
            .iter()
            .map(|b| b.mass_kg * m.gravity_mps2 * q[b.heave])
            .sum();
        for s in &m.springs {
            potential += s.law.energy(s.upper.value(q) - s.lower.value(q));
        }
        for (i, t) in m.tyres.iter().enumerate() {
            let (d, _) = self.tyre_compression(i, q, v, inputs[i]);
            potential += 0.5 * t.stiffness_npm * d.max(0.0).powi(2);
        }
        (kinetic, potential)
    }
}
