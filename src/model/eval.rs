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

    // Straight-line code for the common lengths (a wheel: 1; a wheel on a
    // pavement or a spring between two heaves: 2; a corner of a rigid body
    // and a wheel: 3–4).
    #[inline(always)]
    fn dot(&self, x: &[f64]) -> f64 {
        let (i, c) = (&self.idx, &self.c);
        match self.n {
            1 => c[0] * x[i[0]],
            2 => c[0] * x[i[0]] + c[1] * x[i[1]],
            3 => c[0] * x[i[0]] + c[1] * x[i[1]] + c[2] * x[i[2]],
            4 => c[0] * x[i[0]] + c[1] * x[i[1]] + (c[2] * x[i[2]] + c[3] * x[i[3]]),
            n => i.iter().zip(c).take(n).map(|(&i, &c)| c * x[i]).sum(),
        }
    }

    /// Add a force `f` acting on end a (and −f on end b).
    #[inline(always)]
    fn scatter(&self, f: f64, out: &mut [f64]) {
        let (i, c) = (&self.idx, &self.c);
        match self.n {
            1 => out[i[0]] += c[0] * f,
            2 => {
                out[i[0]] += c[0] * f;
                out[i[1]] += c[1] * f;
            }
            3 => {
                out[i[0]] += c[0] * f;
                out[i[1]] += c[1] * f;
                out[i[2]] += c[2] * f;
            }
            n => {
                for (&i, &c) in i.iter().zip(c).take(n) {
                    out[i] += c * f;
                }
            }
        }
    }
}

/// A spring's law in the form the right-hand side evaluates (air springs
/// are linear once their rate is resolved at static equilibrium): the one
/// place of the tension, tangent and energy of every spring law.
#[derive(Debug, Clone, Copy)]
pub(crate) enum SpringKernel {
    Linear {
        k: f64,
    },
    Stops {
        k: f64,
        bump_k: f64,
        bump_at: f64,
        rebound_k: f64,
        rebound_at: f64,
    },
}

impl SpringKernel {
    pub(crate) fn of(law: &super::SpringLaw) -> Self {
        use super::SpringLaw as L;
        match *law {
            L::Linear { stiffness_npm } | L::Air { stiffness_npm, .. } => {
                SpringKernel::Linear { k: stiffness_npm }
            }
            L::Stops {
                stiffness_npm,
                bump_stiffness_npm,
                rebound_stiffness_npm,
                bump_at_m,
                rebound_at_m,
                ..
            } => SpringKernel::Stops {
                k: stiffness_npm,
                bump_k: bump_stiffness_npm,
                bump_at: bump_at_m,
                rebound_k: rebound_stiffness_npm,
                rebound_at: rebound_at_m,
            },
        }
    }

    /// Tension at extension `d`, N ([`super::SpringLaw::tension`] is this).
    #[inline(always)]
    pub(crate) fn tension(&self, d: f64) -> f64 {
        match *self {
            SpringKernel::Linear { k } => k * d,
            SpringKernel::Stops {
                k,
                bump_k,
                bump_at,
                rebound_k,
                rebound_at,
            } => {
                let mut t = k * d;
                if d < bump_at {
                    t += bump_k * (d - bump_at);
                } else if d > rebound_at {
                    t += rebound_k * (d - rebound_at);
                }
                t
            }
        }
    }

    /// dT/dδ, N/m.
    pub(crate) fn tangent(&self, d: f64) -> f64 {
        match *self {
            SpringKernel::Linear { k } => k,
            SpringKernel::Stops {
                k,
                bump_k,
                bump_at,
                rebound_k,
                rebound_at,
            } => {
                if d < bump_at {
                    k + bump_k
                } else if d > rebound_at {
                    k + rebound_k
                } else {
                    k
                }
            }
        }
    }

    /// Stored energy ∫₀^δ T dδ, J.
    pub(crate) fn energy(&self, d: f64) -> f64 {
        match *self {
            SpringKernel::Linear { k } => 0.5 * k * d * d,
            SpringKernel::Stops {
                k,
                bump_k,
                bump_at,
                rebound_k,
                rebound_at,
            } => {
                let mut e = 0.5 * k * d * d;
                if d < bump_at {
                    e += 0.5 * bump_k * (d - bump_at).powi(2);
                } else if d > rebound_at {
                    e += 0.5 * rebound_k * (d - rebound_at).powi(2);
                }
                e
            }
        }
    }
}

/// A damper's law as the right-hand side evaluates it. Tables keep each
/// segment's slope and remember the last segment used (velocities change
/// little from one evaluation to the next).
#[derive(Debug, Clone)]
enum DamperKernel {
    Linear {
        c: f64,
    },
    Asymmetric {
        compression: f64,
        extension: f64,
    },
    Table {
        v: Vec<f64>,
        f: Vec<f64>,
        slope: Vec<f64>,
        last: usize,
    },
}

impl DamperKernel {
    fn of(law: &super::DamperLaw) -> Self {
        use super::DamperLaw as L;
        match law {
            L::Linear { coefficient_nspm } => DamperKernel::Linear {
                c: *coefficient_nspm,
            },
            L::Asymmetric {
                compression_nspm,
                extension_nspm,
            } => DamperKernel::Asymmetric {
                compression: *compression_nspm,
                extension: *extension_nspm,
            },
            L::Table {
                velocity_mps,
                force_n,
            } => DamperKernel::Table {
                slope: velocity_mps
                    .windows(2)
                    .zip(force_n.windows(2))
                    .map(|(v, f)| (f[1] - f[0]) / (v[1] - v[0]))
                    .collect(),
                v: velocity_mps.clone(),
                f: force_n.clone(),
                last: 0,
            },
        }
    }

    /// Tension at extension rate `rate` (same as [`super::DamperLaw::force`]:
    /// piecewise linear, the end segments extrapolated).
    #[inline(always)]
    fn force(&mut self, rate: f64) -> f64 {
        match self {
            DamperKernel::Linear { c } => *c * rate,
            DamperKernel::Asymmetric {
                compression,
                extension,
            } => {
                if rate >= 0.0 {
                    *extension * rate
                } else {
                    *compression * rate
                }
            }
            DamperKernel::Table { v, f, slope, last } => {
                let segs = slope.len();
                let i = *last;
                let fits = (i == 0 || v[i] <= rate) && (i + 1 == segs || rate < v[i + 1]);
                let i = if fits {
                    i
                } else {
                    match v.partition_point(|&x| x <= rate) {
                        0 => 0,
                        k if k > segs => segs - 1,
                        k => (k - 1).min(segs - 1),
                    }
                };
                *last = i;
                f[i] + (rate - v[i]) * slope[i]
            }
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
    springs: Vec<SpringKernel>,
    damper_rows: Vec<Row>,
    dampers: Vec<DamperKernel>,
    /// Wheel minus road surface (pavement mass, or nothing on a rigid road).
    tyre_rows: Vec<Row>,
    /// (stiffness N/m, damping N s/m) per tyre.
    tyres: Vec<(f64, f64)>,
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
            springs: model
                .springs
                .iter()
                .map(|s| SpringKernel::of(&s.law))
                .collect(),
            damper_rows: model
                .dampers
                .iter()
                .map(|d| Row::between(&d.upper, Some(&d.lower)))
                .collect(),
            dampers: model
                .dampers
                .iter()
                .map(|d| DamperKernel::of(&d.law))
                .collect(),
            tyre_rows: model
                .tyres
                .iter()
                .map(|t| Row::between(&t.wheel, t.pavement.as_ref()))
                .collect(),
            tyres: model
                .tyres
                .iter()
                .map(|t| (t.stiffness_npm, t.damping_nspm))
                .collect(),
        }
    }

    /// The contact switching function g = k Δ + c Δ̇ of tyre `i`: the force
    /// the tyre would carry. Contact holds while g > 0.
    #[inline]
    pub fn contact_function(&self, i: usize, y: &[f64], input: TyreInput) -> f64 {
        let n = self.layout.n;
        let row = &self.tyre_rows[i];
        let (k, c) = self.tyres[i];
        let d = input.height_m - row.dot(&y[..n]);
        let dd = input.rate_mps - row.dot(&y[n..2 * n]);
        k * d + c * dd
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
        let forces = &mut self.forces[..n];
        for (f, g) in forces.iter_mut().zip(&self.gravity_force) {
            *f = *g;
        }

        for (i, (law, row)) in self.springs.iter().zip(&self.spring_rows).enumerate() {
            let d = row.dot(q);
            let t = law.tension(d);
            row.scatter(-t, forces);
            if let Some(p) = probe.as_deref_mut() {
                p.spring_force_n[i] = t;
                p.spring_extension_m[i] = d;
            }
        }
        let power_out = &mut dy[lay.damper_energy()..lay.damper_energy() + lay.n_dampers];
        for (i, ((law, row), pw)) in self
            .dampers
            .iter_mut()
            .zip(&self.damper_rows)
            .zip(power_out)
            .enumerate()
        {
            let rate = row.dot(v);
            let t = law.force(rate);
            row.scatter(-t, forces);
            let power = t * rate;
            *pw = power;
            if let Some(p) = probe.as_deref_mut() {
                p.damper_force_n[i] = t;
                p.damper_velocity_mps[i] = rate;
                p.damper_power_w[i] = power;
            }
        }
        let nt = lay.n_tyres;
        let (diss_out, work_out) =
            dy[lay.tyre_energy()..lay.tyre_energy() + 2 * nt].split_at_mut(nt);
        for (i, ((((&(k, c), row), input), &on), (diss_o, work_o))) in self
            .tyres
            .iter()
            .zip(&self.tyre_rows)
            .zip(inputs)
            .zip(contact)
            .zip(diss_out.iter_mut().zip(work_out.iter_mut()))
            .enumerate()
        {
            let d = input.height_m - row.dot(q);
            let dd = input.rate_mps - row.dot(v);
            let f = if on { k * d + c * dd } else { 0.0 };
            row.scatter(f, forces);
            // Stored energy is ½ k max(Δ,0)²; everything else the tyre absorbs
            // is dissipated: F Δ̇ − k Δ⁺ Δ̇ (≥ 0 in both modes).
            let diss = (f - k * d.max(0.0)) * dd;
            *diss_o = diss;
            *work_o = f * input.rate_mps;
            if let Some(p) = probe.as_deref_mut() {
                p.tyre_force_n[i] = f;
                p.tyre_compression_m[i] = d;
                p.tyre_power_w[i] = diss;
            }
        }
        let (dq, dv) = dy[..2 * n].split_at_mut(n);
        for (d, v) in dq.iter_mut().zip(v) {
            *d = *v;
        }
        for ((a, f), inv_m) in dv.iter_mut().zip(forces.iter()).zip(&self.inv_inertia) {
            *a = f * inv_m;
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
        let mut potential: f64 = -self
            .gravity_force
            .iter()
            .zip(q)
            .map(|(f, q)| f * q)
            .sum::<f64>();
        for (law, row) in self.springs.iter().zip(&self.spring_rows) {
            potential += law.energy(row.dot(q));
        }
        for ((t, row), input) in m.tyres.iter().zip(&self.tyre_rows).zip(inputs) {
            let d = (input.height_m - row.dot(q)).max(0.0);
            potential += 0.5 * t.stiffness_npm * d * d;
        }
        (kinetic, potential)
    }
}
