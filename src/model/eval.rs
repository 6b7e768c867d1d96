//! The right-hand side of the equations of motion, with the energy
//! accumulators that make the ledger exact to integrator accuracy.
//!
//! State layout (see [`Layout`]): `[q (n) | q̇ (n) | E_damper (nd) |
//! E_tyre_damping (nt) | W_road (nt)]`. The last two groups are integrated
//! powers: energy dissipated in each damper and tyre, and work done by the
//! road on each tyre.

use super::Model;

mod lanes;

/// Whether the processor has AVX: the evaluator's lanes and the solver's
/// loops over the state use it.
pub(crate) fn has_avx() -> bool {
    lanes::available()
}

/// The road as one tyre sees it at one instant (in this field order: the
/// lanes read four in a row as one block).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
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

/// Element values at one instant, as [`Evaluator::rhs_probed`] last found them.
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
    /// Kinetic energy Σ ½ m v², J.
    pub kinetic_j: f64,
    /// Potential energy: gravity (Σ m g z), springs and the tyres'
    /// ½ k max(Δ,0)², J.
    pub potential_j: f64,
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
            kinetic_j: 0.0,
            potential_j: 0.0,
        }
    }
}

/// The relative coordinates of the elements, `r_i = u_a − u_b = Σ c q[j]`.
/// Elements between the same two points share a coordinate (a spring and
/// the damper beside it), so each coordinate and its rate are formed once
/// per evaluation and each coordinate's force is scattered once.
#[derive(Debug, Clone)]
struct Coordinates {
    /// Number of DOFs: every term's DOF is below it.
    n: usize,
    /// Each coordinate's terms (DOF, coefficient), to find equal ones and
    /// for single lookups.
    rows: Vec<Vec<(usize, f64)>>,
    /// The same in fixed-width chunks padded with zero coefficients, for
    /// straight-line evaluations. A coordinate between point masses (or a
    /// point mass and the ground) has one or two terms: one `pairs` chunk;
    /// one with a rigid-body end has up to six (three per end): its first
    /// four in `quads`, any others in `rest`. Each coordinate has exactly
    /// one chunk in `pairs` or `quads`.
    pairs: Vec<Chunk<2>>,
    quads: Vec<Chunk<4>>,
    rest: Vec<Chunk<4>>,
    /// Per quad, its coordinate's other chunks in `rest`.
    rest_of: Vec<std::ops::Range<usize>>,
}

#[derive(Debug, Clone, Copy)]
struct Chunk<const W: usize> {
    row: usize,
    dof: [usize; W],
    c: [f64; W],
}

impl<const W: usize> Chunk<W> {
    fn of(row: usize, terms: &[(usize, f64)]) -> Self {
        let mut chunk = Chunk {
            row,
            dof: [0; W],
            c: [0.0; W],
        };
        for (k, &(j, c)) in terms.iter().enumerate() {
            chunk.dof[k] = j;
            chunk.c[k] = c;
        }
        chunk
    }

    /// (Σ c q[dof], Σ c v[dof]).
    #[inline(always)]
    fn apply(&self, q: &[f64], v: &[f64]) -> (f64, f64) {
        debug_assert!(self.dof.iter().all(|&j| j < q.len() && j < v.len()));
        let (mut a, mut b) = (0.0, 0.0);
        for k in 0..W {
            // SAFETY: `Coordinates::add` admits only DOFs below n (padding
            // uses DOF 0), and callers pass q and v of length n.
            unsafe {
                let j = *self.dof.get_unchecked(k);
                a += self.c[k] * *q.get_unchecked(j);
                b += self.c[k] * *v.get_unchecked(j);
            }
        }
        (a, b)
    }

    /// `forces[dof] += c f`.
    #[inline(always)]
    fn scatter(&self, f: f64, forces: &mut [f64]) {
        for k in 0..W {
            // SAFETY: as in `apply`, with forces of length n.
            unsafe { *forces.get_unchecked_mut(self.dof[k]) += self.c[k] * f };
        }
    }
}

impl Coordinates {
    fn new(n: usize) -> Self {
        Coordinates {
            n,
            rows: Vec::new(),
            pairs: Vec::new(),
            quads: Vec::new(),
            rest: Vec::new(),
            rest_of: Vec::new(),
        }
    }

    fn len(&self) -> usize {
        self.rows.len()
    }

    /// The coordinate `u_a − u_b` (b = ground when `None`), shared with an
    /// equal one added before.
    fn add(&mut self, a: &super::Attach, b: Option<&super::Attach>) -> usize {
        let mut row: Vec<(usize, f64)> = Vec::with_capacity(6);
        let b_terms = b.map(|b| b.terms()).unwrap_or(&[]);
        for (&(i, c), sign) in a
            .terms()
            .iter()
            .map(|t| (t, 1.0))
            .chain(b_terms.iter().map(|t| (t, -1.0)))
        {
            match row.iter_mut().find(|(j, _)| *j == i) {
                Some((_, cj)) => *cj += sign * c,
                None => row.push((i, sign * c)),
            }
        }
        row.retain(|(_, c)| *c != 0.0);
        assert!(
            self.n > 0 && row.iter().all(|&(j, _)| j < self.n),
            "an element refers to a DOF the model does not have"
        );
        if let Some(i) = self.rows.iter().position(|r| *r == row) {
            return i;
        }
        let index = self.rows.len();
        if row.len() <= 2 {
            self.pairs.push(Chunk::of(index, &row));
        } else {
            let (head, tail) = row.split_at(4.min(row.len()));
            self.quads.push(Chunk::of(index, head));
            let from = self.rest.len();
            self.rest
                .extend(tail.chunks(4).map(|part| Chunk::of(index, part)));
            self.rest_of.push(from..self.rest.len());
        }
        self.rows.push(row);
        index
    }

    #[inline]
    fn dot(&self, i: usize, x: &[f64]) -> f64 {
        self.rows[i].iter().map(|&(j, c)| c * x[j]).sum()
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
    /// Each DOF's mass or moment of inertia.
    inertia: Vec<f64>,
    /// Their inverses.
    inv_inertia: Vec<f64>,
    gravity_force: Vec<f64>,
    /// Generalised forces (scratch; holds `gravity_force` between calls).
    forces: Vec<f64>,
    /// The coordinates (their chunks are the kernels'; evaluations read
    /// `rows` for the contact functions and `rest` for long coordinates).
    coords: Coordinates,
    /// The force along each coordinate with more than four terms (scratch,
    /// for scattering its other terms last).
    fr: Vec<f64>,
    elements: Elements,
    kernels: Kernels,
    /// The springs' laws in model order (for their energies).
    spring_laws: Vec<SpringKernel>,
    /// (coordinate of wheel minus road surface, stiffness N/m, damping
    /// N s/m) per tyre; the surface is the pavement mass or the rigid road.
    tyres: Vec<(usize, f64, f64)>,
    /// Element values of the last evaluation.
    probe: Probe,
    /// Each tyre's contact switching function g at the last evaluation.
    switching: Vec<f64>,
    /// Whether the kernels run four at a time ([`lanes`]).
    lanes: bool,
}

impl<'m> Evaluator<'m> {
    pub fn new(model: &'m Model) -> Self {
        let n = model.n_dofs();
        let inv_inertia = model.dofs.iter().map(|d| 1.0 / d.inertia).collect();
        let mut gravity_force = vec![0.0; n];
        for b in &model.bodies {
            gravity_force[b.heave] = -b.mass_kg * model.gravity_mps2;
        }
        let mut coords = Coordinates::new(n);
        let springs: Vec<(usize, SpringKernel)> = model
            .springs
            .iter()
            .map(|s| {
                (
                    coords.add(&s.upper, Some(&s.lower)),
                    SpringKernel::of(&s.law),
                )
            })
            .collect();
        let dampers: Vec<(usize, DamperKernel)> = model
            .dampers
            .iter()
            .map(|d| {
                (
                    coords.add(&d.upper, Some(&d.lower)),
                    DamperKernel::of(&d.law),
                )
            })
            .collect();
        let tyres: Vec<(usize, f64, f64)> = model
            .tyres
            .iter()
            .map(|t| {
                (
                    coords.add(&t.wheel, t.pavement.as_ref()),
                    t.stiffness_npm,
                    t.damping_nspm,
                )
            })
            .collect();
        let m = coords.len();
        let spring_laws = springs.iter().map(|(_, law)| *law).collect();
        let elements = Elements::new(m, springs, dampers, tyres.clone());
        let kernels = Kernels::new(&coords, &elements);
        // Without four of a kind the lanes would only add a call.
        let kernels_have_lanes = !kernels.tyre_lanes.is_empty()
            || kernels
                .corner_quads
                .iter()
                .any(|c| matches!(c, QuadCorners::Run(run) if !run.lanes.is_empty()));
        Evaluator {
            model,
            layout: Layout::of(model),
            inertia: model.dofs.iter().map(|d| d.inertia).collect(),
            inv_inertia,
            forces: gravity_force.clone(),
            gravity_force,
            coords,
            fr: vec![0.0; m],
            elements,
            kernels,
            spring_laws,
            tyres,
            probe: Probe::for_model(model),
            switching: vec![0.0; model.tyres.len()],
            lanes: lanes::available() && kernels_have_lanes,
        }
    }

    /// The same evaluator with the scalar kernels only (to check the lanes
    /// against them).
    #[cfg(test)]
    fn scalar(mut self) -> Self {
        self.lanes = false;
        self
    }

    /// The contact switching function g = k Δ + c Δ̇ of tyre `i`: the force
    /// the tyre would carry. Contact holds while g > 0.
    #[inline]
    pub fn contact_function(&self, i: usize, y: &[f64], input: TyreInput) -> f64 {
        let n = self.layout.n;
        let (row, k, c) = self.tyres[i];
        let d = input.height_m - self.coords.dot(row, &y[..n]);
        let dd = input.rate_mps - self.coords.dot(row, &y[n..2 * n]);
        k * d + c * dd
    }

    /// Element values (forces, powers, deflections) of the last [`Self::rhs_probed`].
    pub fn probe(&self) -> &Probe {
        &self.probe
    }

    /// Each tyre's [`Self::contact_function`] at the state and inputs of
    /// the last evaluation ([`Self::rhs`] or [`Self::rhs_probed`]): for a
    /// tyre coordinate of up to four terms (a wheel on the road or on a
    /// pavement mass) the same sums over the same terms, so the same
    /// value; a longer one adds its terms in chunks and may differ in the
    /// last bit.
    pub fn switching(&self) -> &[f64] {
        &self.switching
    }

    /// dy/dt. `contact[i]` fixes each tyre's mode for the step (the solver
    /// locates the switches), so the right-hand side is smooth within a step.
    #[inline]
    pub fn rhs(&mut self, y: &[f64], inputs: &[TyreInput], contact: &[bool], dy: &mut [f64]) {
        self.derivatives::<false>(y, inputs, contact, dy)
    }

    /// [`Self::rhs`], keeping the element values for [`Self::probe`].
    #[inline]
    pub fn rhs_probed(
        &mut self,
        y: &[f64],
        inputs: &[TyreInput],
        contact: &[bool],
        dy: &mut [f64],
    ) {
        self.derivatives::<true>(y, inputs, contact, dy)
    }

    #[inline(always)]
    fn derivatives<const PROBE: bool>(
        &mut self,
        y: &[f64],
        inputs: &[TyreInput],
        contact: &[bool],
        dy: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.lanes {
            // SAFETY: `lanes` is set only where the processor has AVX.
            return unsafe { self.derivatives_avx::<PROBE>(y, inputs, contact, dy) };
        }
        self.derivatives_with::<PROBE, false>(y, inputs, contact, dy)
    }

    /// [`Self::derivatives_with`] compiled for AVX, with the lanes.
    ///
    /// # Safety
    /// The processor has AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn derivatives_avx<const PROBE: bool>(
        &mut self,
        y: &[f64],
        inputs: &[TyreInput],
        contact: &[bool],
        dy: &mut [f64],
    ) {
        self.derivatives_with::<PROBE, true>(y, inputs, contact, dy)
    }

    /// The derivatives, with the kernels four at a time when `LANES`.
    #[inline(always)]
    fn derivatives_with<const PROBE: bool, const LANES: bool>(
        &mut self,
        y: &[f64],
        inputs: &[TyreInput],
        contact: &[bool],
        dy: &mut [f64],
    ) {
        let lay = self.layout;
        let (n, nd, nt) = (lay.n, lay.n_dampers, lay.n_tyres);
        // One test of the callers' lengths; the evaluator's own lists have
        // the layout's (`Evaluator::new`), so the slices below are taken
        // without a test each (this runs four times a step).
        assert!(
            y.len() >= 2 * n && dy.len() >= lay.len() && inputs.len() >= nt && contact.len() >= nt,
            "a state, derivative or input of the wrong length"
        );
        debug_assert!(self.switching.len() == nt && self.forces.len() == n);
        // SAFETY: the lengths tested above and the evaluator's invariants.
        let (q, v, dqv, power_out, diss_out, road_work, inputs, contact, switching, forces) = unsafe {
            let (q, rest) = y.split_at_unchecked(n);
            let (dqv, accumulated) = dy.split_at_mut_unchecked(2 * n);
            let (power_out, rest_out) = accumulated.split_at_mut_unchecked(nd);
            let (diss_out, rest_out) = rest_out.split_at_mut_unchecked(nt);
            (
                q,
                rest.get_unchecked(..n),
                dqv,
                power_out,
                diss_out,
                rest_out.get_unchecked_mut(..nt),
                inputs.get_unchecked(..nt),
                contact.get_unchecked(..nt),
                self.switching.get_unchecked_mut(..nt),
                // `forces` holds the gravity forces between evaluations: the
                // last loop resets it (short loops instead of library copies).
                self.forces.get_unchecked_mut(..n),
            )
        };
        let mut out = ElementOutputs {
            inputs,
            contact,
            damper_power: power_out,
            tyre_dissipation: diss_out,
            road_work,
            switching,
        };
        let (el, p, coords) = (&mut self.elements, &mut self.probe, &self.coords);
        let kernels = &self.kernels;
        // Each coordinate, the force along it from its elements, and that
        // force scattered to the DOFs, kind by kind (see `Kernels` for the
        // order); the longer coordinates' terms past the fourth last.
        // SAFETY: the kernels' chunks hold DOFs below n (`Coordinates::add`;
        // padding is DOF 0, and n > 0), q, v and `forces` have length n (the
        // splits above), the model indices come from the model's element
        // lists, whose lengths `out` and `p` have, and a listed damper's
        // position is in `el.dampers` (`Kernels::new` takes it from there).
        unsafe {
            for c in &kernels.corner_pairs {
                c.add_force::<PROBE>(q, v, forces, el, &mut out, p);
            }
            for c in &kernels.tabled_pairs {
                c.add_force::<PROBE>(q, v, forces, el, &mut out, p);
            }
            for ch in &kernels.other_pairs {
                let (r, rd) = ch.apply(q, v);
                let f = el.force::<PROBE>(ch.row, r, rd, &mut out, p);
                ch.scatter(f, forces);
            }
            #[allow(unused_mut)]
            let mut singles = &kernels.tyre_singles[..];
            #[cfg(target_arch = "x86_64")]
            if LANES {
                for g in &kernels.tyre_lanes {
                    lanes::tyres::<PROBE>(g, q, v, forces, &mut out, p);
                }
                singles = &singles[4 * kernels.tyre_lanes.len()..];
            }
            for t in singles {
                t.add_force::<PROBE>(q, v, forces, &mut out, p);
            }
            for t in &kernels.tyre_pairs {
                t.add_force::<PROBE>(q, v, forces, &mut out, p);
            }
            for corners in &kernels.corner_quads {
                match corners {
                    #[cfg(target_arch = "x86_64")]
                    QuadCorners::Run(run) if LANES => lanes::corner_run::<PROBE>(
                        run.shared,
                        &run.lanes,
                        &run.corners[4 * run.lanes.len()..],
                        q,
                        v,
                        forces,
                        el,
                        &mut out,
                        p,
                    ),
                    QuadCorners::Run(run) => run.add_forces::<PROBE>(q, v, forces, el, &mut out, p),
                    QuadCorners::Three(c) => c.add_force::<PROBE>(q, v, forces, el, &mut out, p),
                }
            }
            for c in &kernels.tabled_quads {
                c.add_force::<PROBE>(q, v, forces, el, &mut out, p);
            }
        }
        for (ch, more) in &kernels.other_quads {
            let (mut r, mut rd) = ch.apply(q, v);
            for part in &coords.rest[more.clone()] {
                let (a, b) = part.apply(q, v);
                r += a;
                rd += b;
            }
            let f = el.force::<PROBE>(ch.row, r, rd, &mut out, p);
            ch.scatter(f, forces);
            self.fr[ch.row] = f;
        }
        for ch in &coords.rest {
            ch.scatter(self.fr[ch.row], forces);
        }
        let (dq, dv) = dqv.split_at_mut(n);
        let (gravity, inv_inertia) = (&self.gravity_force[..n], &self.inv_inertia[..n]);
        let inertia = &self.inertia[..n];
        // Σ m g z and Σ m v², in the loop that forms the accelerations
        // (from −0, as `Iterator::sum` adds).
        let (mut gravity_work, mut twice_kinetic) = (-0.0, -0.0);
        for j in 0..n {
            dq[j] = v[j];
            dv[j] = forces[j] * inv_inertia[j];
            forces[j] = gravity[j];
            if PROBE {
                gravity_work += gravity[j] * q[j];
                twice_kinetic += inertia[j] * v[j] * v[j];
            }
        }
        if PROBE {
            // Potential energy: the springs', then the tyres' (model order).
            let mut potential = 0.0;
            for (law, &d) in self.spring_laws.iter().zip(&p.spring_extension_m) {
                potential += law.energy(d);
            }
            for (&(_, k, _), d) in self.tyres.iter().zip(&p.tyre_compression_m) {
                potential += 0.5 * k * d.max(0.0).powi(2);
            }
            p.potential_j = potential - gravity_work;
            p.kinetic_j = 0.5 * twice_kinetic;
        }
    }
}

/// `(coordinate, item)` pairs in model order as `(model index, item)`
/// grouped by coordinate (model order within a group), with each
/// coordinate's range of the result.
fn group<T>(
    coordinates: usize,
    items: Vec<(usize, T)>,
) -> (Vec<(usize, T)>, Vec<std::ops::Range<usize>>) {
    let mut order: Vec<(usize, usize, T)> = items
        .into_iter()
        .enumerate()
        .map(|(i, (row, item))| (row, i, item))
        .collect();
    order.sort_by_key(|&(row, i, _)| (row, i));
    let mut ranges = vec![0..0; coordinates];
    for (at, &(row, _, _)) in order.iter().enumerate() {
        assert!(
            row < coordinates,
            "an element along a coordinate the model does not have"
        );
        let range = &mut ranges[row];
        if range.start == range.end {
            range.start = at;
        }
        range.end = at + 1;
    }
    let grouped = order.into_iter().map(|(_, i, item)| (i, item)).collect();
    (grouped, ranges)
}

/// Where the elements' inputs come from and their powers go (the
/// accumulators' derivatives), by model index.
struct ElementOutputs<'a> {
    inputs: &'a [TyreInput],
    contact: &'a [bool],
    damper_power: &'a mut [f64],
    tyre_dissipation: &'a mut [f64],
    road_work: &'a mut [f64],
    switching: &'a mut [f64],
}

/// The elements grouped by the coordinate they act along: each group's
/// springs, dampers and tyres are contiguous (in model order within the
/// group), so one pass over the coordinates evaluates them all.
#[derive(Debug, Clone)]
struct Elements {
    /// Per coordinate, its elements' ranges in the lists below.
    along: Vec<Along>,
    /// (model index, law).
    springs: Vec<(usize, SpringKernel)>,
    dampers: Vec<(usize, DamperKernel)>,
    /// (model index, stiffness N/m, damping N s/m).
    tyres: Vec<(usize, f64, f64)>,
}

#[derive(Debug, Clone, Default)]
struct Along {
    springs: std::ops::Range<usize>,
    dampers: std::ops::Range<usize>,
    tyres: std::ops::Range<usize>,
}

impl Elements {
    /// Group `(coordinate, element)` lists (model order) by coordinate.
    fn new(
        coordinates: usize,
        springs: Vec<(usize, SpringKernel)>,
        dampers: Vec<(usize, DamperKernel)>,
        tyres: Vec<(usize, f64, f64)>,
    ) -> Self {
        let (springs, spring_ranges) = group(coordinates, springs);
        let (dampers, damper_ranges) = group(coordinates, dampers);
        let tyres = tyres.into_iter().map(|(row, k, c)| (row, (k, c))).collect();
        let (tyres, tyre_ranges) = group(coordinates, tyres);
        let along: Vec<Along> = spring_ranges
            .into_iter()
            .zip(damper_ranges)
            .zip(tyre_ranges)
            .map(|((springs, dampers), tyres)| Along {
                springs,
                dampers,
                tyres,
            })
            .collect();
        Elements {
            along,
            springs,
            dampers,
            tyres: tyres.into_iter().map(|(i, (k, c))| (i, k, c)).collect(),
        }
    }

    /// The force along coordinate `row` at (r, ṙ) from the element lists:
    /// tension of its springs and dampers against, tyre contact force
    /// with; the dampers' and tyres' powers into `out`, their values into
    /// the probe.
    #[inline(always)]
    fn force<const PROBE: bool>(
        &mut self,
        row: usize,
        r: f64,
        rd: f64,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) -> f64 {
        debug_assert!(row < self.along.len());
        // SAFETY: `row` is a coordinate of the model (below `along.len()`),
        // the ranges lie in the lists they index (`Elements::new`), and the
        // model indices are below the lengths of the model's element lists,
        // which `out` and `p` have.
        unsafe {
            let along = self.along.get_unchecked(row).clone();
            let mut fr = 0.0;
            for at in along.springs {
                let (i, law) = self.springs.get_unchecked(at);
                let t = law.tension(r);
                fr -= t;
                if PROBE {
                    *p.spring_force_n.get_unchecked_mut(*i) = t;
                    *p.spring_extension_m.get_unchecked_mut(*i) = r;
                }
            }
            for at in along.dampers {
                fr -= self.damper::<PROBE>(at, rd, out, p);
            }
            for at in along.tyres {
                let (i, k, c) = *self.tyres.get_unchecked(at);
                fr += tyre_force::<PROBE>(i, k, c, r, rd, out, p);
            }
            fr
        }
    }

    /// The tension of the damper at `at` in `dampers` at extension rate
    /// `rd`; its power into `out`.
    ///
    /// # Safety
    /// `at` is below `dampers.len()`; `out` and `p` have the model's
    /// element lists' lengths.
    #[inline(always)]
    unsafe fn damper<const PROBE: bool>(
        &mut self,
        at: usize,
        rd: f64,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) -> f64 {
        unsafe {
            let (i, law) = self.dampers.get_unchecked_mut(at);
            let t = law.force(rd);
            let power = t * rd;
            *out.damper_power.get_unchecked_mut(*i) = power;
            if PROBE {
                *p.damper_force_n.get_unchecked_mut(*i) = t;
                *p.damper_velocity_mps.get_unchecked_mut(*i) = rd;
                *p.damper_power_w.get_unchecked_mut(*i) = power;
            }
            t
        }
    }
}

/// The contact force of tyre `i` (model index; stiffness k, damping c) at
/// wheel-minus-surface coordinate (r, ṙ); its dissipation and road work
/// into `out`, its values into the probe.
///
/// # Safety
/// `i` is below the model's tyre count, which `out` and `p` have.
#[inline(always)]
unsafe fn tyre_force<const PROBE: bool>(
    i: usize,
    k: f64,
    c: f64,
    r: f64,
    rd: f64,
    out: &mut ElementOutputs,
    p: &mut Probe,
) -> f64 {
    unsafe {
        let input = *out.inputs.get_unchecked(i);
        let d = input.height_m - r;
        let dd = input.rate_mps - rd;
        // The force the tyre would carry: its contact switching function.
        let g = k * d + c * dd;
        *out.switching.get_unchecked_mut(i) = g;
        let f = if *out.contact.get_unchecked(i) {
            g
        } else {
            0.0
        };
        // Stored energy is ½ k max(Δ,0)²; everything else the tyre
        // absorbs is dissipated: F Δ̇ − k Δ⁺ Δ̇ (≥ 0 in both modes).
        let diss = (f - k * d.max(0.0)) * dd;
        *out.tyre_dissipation.get_unchecked_mut(i) = diss;
        *out.road_work.get_unchecked_mut(i) = f * input.rate_mps;
        if PROBE {
            *p.tyre_force_n.get_unchecked_mut(i) = f;
            *p.tyre_compression_m.get_unchecked_mut(i) = d;
            *p.tyre_power_w.get_unchecked_mut(i) = diss;
        }
        f
    }
}

/// The coordinates sorted by what they carry, each kind in a list of its
/// own that the right-hand side evaluates in a straight loop: the common
/// shapes (a linear spring with a damper beside it, a tyre alone) without
/// walking element lists.
///
/// The lists run in the order in which coordinates are made (springs',
/// then dampers', then tyres'): pairs — corners, corners with tabulated
/// dampers, others, tyres — then the longer coordinates in the same order
/// without tyres. So the forces add up as they did coordinate by
/// coordinate, bit for bit, unless a model interleaves kinds (say a spring
/// with stops among linear ones), where the order of two additions may
/// change in the last bit.
#[derive(Debug, Clone, Default)]
struct Kernels {
    corner_pairs: Vec<Corner<2, TwoRate>>,
    tabled_pairs: Vec<Corner<2, Listed>>,
    other_pairs: Vec<Chunk<2>>,
    /// Tyres on one DOF (a wheel on the rigid road), then on two (a wheel
    /// on a pavement mass).
    tyre_singles: Vec<TyreKernel<1>>,
    /// `tyre_singles` four at a time, as far as they go.
    tyre_lanes: Vec<lanes::TyreLanes>,
    tyre_pairs: Vec<TyreKernel<2>>,
    /// Two-rate corners of three or four terms: those of four in runs that
    /// share their first three DOFs (a rigid body's corners).
    corner_quads: Vec<QuadCorners>,
    tabled_quads: Vec<Corner<4, Listed>>,
    /// Other coordinates of three or more terms, each with its chunks
    /// past the fourth term in `Coordinates::rest`.
    other_quads: Vec<(Chunk<4>, std::ops::Range<usize>)>,
}

#[derive(Debug, Clone)]
enum QuadCorners {
    Run(CornerRun),
    /// A corner of three terms (its fourth is padding).
    Three(Corner<4, TwoRate>),
}

/// Corners of four terms in a row whose first three are on the same DOFs (the
/// heave, pitch and roll of the body they hang from): those DOFs are read
/// once and their forces summed in registers, in the same order as one
/// corner after the other.
#[derive(Debug, Clone)]
struct CornerRun {
    shared: [usize; 3],
    corners: Vec<Corner<4, TwoRate>>,
    /// `corners` four at a time, as far as they go.
    lanes: Vec<lanes::CornerLanes>,
}

impl CornerRun {
    /// The run's forces scattered to the DOFs; the dampers' powers into
    /// `out`, the values into the probe.
    ///
    /// # Safety
    /// As [`Corner::add_force`].
    #[inline(always)]
    unsafe fn add_forces<const PROBE: bool>(
        &self,
        q: &[f64],
        v: &[f64],
        forces: &mut [f64],
        el: &mut Elements,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) {
        unsafe {
            let (shared, mut sums) = Self::read_shared(self.shared, q, v, forces);
            for c in &self.corners {
                c.add_in_run::<PROBE>(shared, &mut sums, q, v, forces, el, out, p);
            }
            Self::write_shared(self.shared, sums, forces);
        }
    }

    /// The shared DOFs' positions and velocities, and their forces so far.
    ///
    /// # Safety
    /// The DOFs are below the slices' lengths.
    #[inline(always)]
    unsafe fn read_shared(
        dofs: [usize; 3],
        q: &[f64],
        v: &[f64],
        forces: &[f64],
    ) -> (([f64; 3], [f64; 3]), [f64; 3]) {
        unsafe {
            let at = |x: &[f64]| dofs.map(|d| *x.get_unchecked(d));
            ((at(q), at(v)), at(forces))
        }
    }

    /// The shared DOFs' forces, summed in registers, back.
    ///
    /// # Safety
    /// The DOFs are below `forces.len()`.
    #[inline(always)]
    unsafe fn write_shared(dofs: [usize; 3], sums: [f64; 3], forces: &mut [f64]) {
        for (d, f) in dofs.into_iter().zip(sums) {
            unsafe { *forces.get_unchecked_mut(d) = f };
        }
    }
}

impl Corner<4, TwoRate> {
    /// One corner of a run: its force from the shared DOFs' positions and
    /// velocities `shared` and its wheel's (the fourth term), added to the
    /// shared DOFs' sums `sums` and to the wheel's force.
    ///
    /// # Safety
    /// As [`Corner::add_force`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn add_in_run<const PROBE: bool>(
        &self,
        ([q0, q1, q2], [v0, v1, v2]): ([f64; 3], [f64; 3]),
        sums: &mut [f64; 3],
        q: &[f64],
        v: &[f64],
        forces: &mut [f64],
        el: &mut Elements,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) {
        unsafe {
            let (w, cc) = (self.at.dof[3], self.at.c);
            // `Chunk::apply`'s sums, term by term.
            let (mut r, mut rd) = (0.0, 0.0);
            r += cc[0] * q0;
            rd += cc[0] * v0;
            r += cc[1] * q1;
            rd += cc[1] * v1;
            r += cc[2] * q2;
            rd += cc[2] * v2;
            r += cc[3] * *q.get_unchecked(w);
            rd += cc[3] * *v.get_unchecked(w);
            let f = self.force::<PROBE>(r, rd, el, out, p);
            sums[0] += cc[0] * f;
            sums[1] += cc[1] * f;
            sums[2] += cc[2] * f;
            *forces.get_unchecked_mut(w) += cc[3] * f;
        }
    }
}

/// One linear spring and one damper along a coordinate of at most `W`
/// terms (a suspension corner; a mount between point masses or planar
/// bodies: a 3D cab mount has six terms and takes the element lists).
#[derive(Debug, Clone, Copy)]
struct Corner<const W: usize, D> {
    at: Chunk<W>,
    /// Spring rate, N/m.
    k: f64,
    damping: D,
    /// Model indices of the spring and the damper.
    spring: usize,
    damper: usize,
}

/// A damper's tension at extension rate ṙ, N, for [`Corner`].
trait Damping {
    /// # Safety
    /// A [`Listed`] damper's position is below `el.dampers.len()`.
    unsafe fn tension(&self, rd: f64, el: &mut Elements) -> f64;
}

/// Linear or two-rate damping, N s/m (equal rates: linear).
#[derive(Debug, Clone, Copy)]
struct TwoRate {
    extension: f64,
    compression: f64,
}

impl Damping for TwoRate {
    #[inline(always)]
    unsafe fn tension(&self, rd: f64, _: &mut Elements) -> f64 {
        let c = if rd >= 0.0 {
            self.extension
        } else {
            self.compression
        };
        c * rd
    }
}

/// Any other damper law: the damper at `at` in `Elements::dampers`
/// (tables keep their last segment there).
#[derive(Debug, Clone, Copy)]
struct Listed {
    at: usize,
}

impl Damping for Listed {
    #[inline(always)]
    unsafe fn tension(&self, rd: f64, el: &mut Elements) -> f64 {
        unsafe { el.dampers.get_unchecked_mut(self.at).1.force(rd) }
    }
}

/// A tyre alone on a coordinate of at most `W` terms.
#[derive(Debug, Clone, Copy)]
struct TyreKernel<const W: usize> {
    at: Chunk<W>,
    k: f64,
    c: f64,
    /// Model index.
    tyre: usize,
}

/// What a coordinate carries, when it is a kernel's.
enum Carries {
    Corner(CornerParts),
    Tyre { k: f64, c: f64, tyre: usize },
    Other,
}

/// A corner's spring rate, damping and model indices, to be placed on its
/// coordinate's chunk.
struct CornerParts {
    k: f64,
    damping: CornerDamping,
    spring: usize,
    damper: usize,
}

enum CornerDamping {
    TwoRate(TwoRate),
    Listed(Listed),
}

impl CornerParts {
    /// The corner on `at`, into the list of its damping.
    fn place<const W: usize>(
        self,
        at: Chunk<W>,
        two_rate: &mut Vec<Corner<W, TwoRate>>,
        listed: &mut Vec<Corner<W, Listed>>,
    ) {
        let CornerParts {
            k,
            damping,
            spring,
            damper,
        } = self;
        match damping {
            CornerDamping::TwoRate(damping) => two_rate.push(Corner {
                at,
                k,
                damping,
                spring,
                damper,
            }),
            CornerDamping::Listed(damping) => listed.push(Corner {
                at,
                k,
                damping,
                spring,
                damper,
            }),
        }
    }
}

impl Kernels {
    fn new(coords: &Coordinates, el: &Elements) -> Self {
        let carries = |row: usize| {
            let a = &el.along[row];
            match (a.springs.len(), a.dampers.len(), a.tyres.len()) {
                (1, 1, 0) => {
                    let (spring, law) = &el.springs[a.springs.start];
                    let (damper, damping) = &el.dampers[a.dampers.start];
                    let SpringKernel::Linear { k } = *law else {
                        return Carries::Other;
                    };
                    let two_rate = |extension, compression| {
                        CornerDamping::TwoRate(TwoRate {
                            extension,
                            compression,
                        })
                    };
                    let damping = match *damping {
                        DamperKernel::Linear { c } => two_rate(c, c),
                        DamperKernel::Asymmetric {
                            compression,
                            extension,
                        } => two_rate(extension, compression),
                        DamperKernel::Table { .. } => CornerDamping::Listed(Listed {
                            at: a.dampers.start,
                        }),
                    };
                    Carries::Corner(CornerParts {
                        k,
                        damping,
                        spring: *spring,
                        damper: *damper,
                    })
                }
                (0, 0, 1) => {
                    let (tyre, k, c) = el.tyres[a.tyres.start];
                    Carries::Tyre { k, c, tyre }
                }
                _ => Carries::Other,
            }
        };
        let mut kernels = Kernels::default();
        let ks = &mut kernels;
        for &at in &coords.pairs {
            match carries(at.row) {
                Carries::Corner(parts) => {
                    parts.place(at, &mut ks.corner_pairs, &mut ks.tabled_pairs)
                }
                Carries::Tyre { k, c, tyre } => match coords.rows[at.row].as_slice() {
                    single @ [_] => ks.tyre_singles.push(TyreKernel {
                        at: Chunk::of(at.row, single),
                        k,
                        c,
                        tyre,
                    }),
                    _ => ks.tyre_pairs.push(TyreKernel { at, k, c, tyre }),
                },
                Carries::Other => ks.other_pairs.push(at),
            }
        }
        let mut corner_quads = Vec::new();
        for (&at, more) in coords.quads.iter().zip(&coords.rest_of) {
            match carries(at.row) {
                Carries::Corner(parts) if more.is_empty() => {
                    parts.place(at, &mut corner_quads, &mut ks.tabled_quads)
                }
                _ => ks.other_quads.push((at, more.clone())),
            }
        }
        for c in corner_quads {
            // A padding term is on DOF 0, which may be one of the shared:
            // only corners of four terms form runs.
            if coords.rows[c.at.row].len() < 4 {
                ks.corner_quads.push(QuadCorners::Three(c));
                continue;
            }
            let shared = [c.at.dof[0], c.at.dof[1], c.at.dof[2]];
            match ks.corner_quads.last_mut() {
                Some(QuadCorners::Run(run)) if run.shared == shared => run.corners.push(c),
                _ => ks.corner_quads.push(QuadCorners::Run(CornerRun {
                    shared,
                    corners: vec![c],
                    lanes: Vec::new(),
                })),
            }
        }
        let fours = |n: usize| (0..n / 4).map(|g| 4 * g..4 * g + 4);
        kernels.tyre_lanes = fours(kernels.tyre_singles.len())
            .map(|at| lanes::TyreLanes::of(kernels.tyre_singles[at].try_into().expect("four")))
            .collect();
        for quads in &mut kernels.corner_quads {
            if let QuadCorners::Run(run) = quads {
                run.lanes = fours(run.corners.len())
                    .map(|at| lanes::CornerLanes::of(run.corners[at].try_into().expect("four")))
                    .collect();
            }
        }
        kernels
    }
}

impl<const W: usize> TyreKernel<W> {
    /// The tyre's contact force at (q, q̇), scattered to the DOFs; its
    /// powers into `out`, its values into the probe.
    ///
    /// # Safety
    /// As [`tyre_force`].
    #[inline(always)]
    unsafe fn add_force<const PROBE: bool>(
        &self,
        q: &[f64],
        v: &[f64],
        forces: &mut [f64],
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) {
        let (r, rd) = self.at.apply(q, v);
        let f = unsafe { tyre_force::<PROBE>(self.tyre, self.k, self.c, r, rd, out, p) };
        self.at.scatter(f, forces);
    }
}

impl<const W: usize, D: Damping> Corner<W, D> {
    /// The force along the corner's coordinate at (q, q̇), scattered to the
    /// DOFs; the damper's power into `out`, the values into the probe.
    ///
    /// # Safety
    /// `q` and `v` have a value for each of the chunk's DOFs (the model's
    /// n, which `Coordinates::add` bounds them by); the model indices are below the lengths of
    /// the model's element lists, which `out` and `p` have, and a listed
    /// damper is in `el`.
    #[inline(always)]
    unsafe fn add_force<const PROBE: bool>(
        &self,
        q: &[f64],
        v: &[f64],
        forces: &mut [f64],
        el: &mut Elements,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) {
        let (r, rd) = self.at.apply(q, v);
        let f = unsafe { self.force::<PROBE>(r, rd, el, out, p) };
        self.at.scatter(f, forces);
    }

    /// The force along the corner's coordinate at (r, ṙ); the damper's
    /// power into `out`, the values into the probe.
    ///
    /// # Safety
    /// As [`Self::add_force`].
    #[inline(always)]
    unsafe fn force<const PROBE: bool>(
        &self,
        r: f64,
        rd: f64,
        el: &mut Elements,
        out: &mut ElementOutputs,
        p: &mut Probe,
    ) -> f64 {
        let t = self.k * r;
        unsafe {
            let td = self.damping.tension(rd, el);
            let power = td * rd;
            *out.damper_power.get_unchecked_mut(self.damper) = power;
            if PROBE {
                *p.spring_force_n.get_unchecked_mut(self.spring) = t;
                *p.spring_extension_m.get_unchecked_mut(self.spring) = r;
                *p.damper_force_n.get_unchecked_mut(self.damper) = td;
                *p.damper_velocity_mps.get_unchecked_mut(self.damper) = rd;
                *p.damper_power_w.get_unchecked_mut(self.damper) = power;
            }
            // As the element lists add it up: springs, then dampers.
            (0.0 - t) - td
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::*;

    /// A rigid cab (heave, pitch, roll) on four mounts on a rigid chassis
    /// (heave, pitch, roll) on two point-mass axles: mount coordinates have
    /// six terms, the others one or two.
    fn two_rigid_bodies() -> Model {
        let mut b = ModelBuilder::default();
        let cab = b.body(
            "cab",
            BodyRole::Cabin,
            900.0,
            Some(700.0),
            Some(500.0),
            [0.4, 0.1, 2.0],
            [2.0, 2.2, 1.8],
        );
        let chassis = b.body(
            "chassis",
            BodyRole::Sprung,
            6000.0,
            Some(30000.0),
            Some(4000.0),
            [-1.5, 0.0, 1.0],
            [6.0, 2.4, 0.6],
        );
        let point_mass = |b: &mut ModelBuilder, name, role, mass_kg, at_m, size_m| {
            b.body(name, role, mass_kg, None, None, at_m, size_m)
        };
        let front = point_mass(
            &mut b,
            "front",
            BodyRole::Unsprung,
            600.0,
            [0.0; 3],
            [0.3; 3],
        );
        let rear = point_mass(
            &mut b,
            "rear",
            BodyRole::Unsprung,
            900.0,
            [-4.0, 0.0, 0.5],
            [0.3; 3],
        );
        let payload = point_mass(
            &mut b,
            "payload",
            BodyRole::Sprung,
            1200.0,
            [-2.5, 0.3, 1.2],
            [1.0; 3],
        );
        // The rear tyre stands on a pavement mass (a tyre of two terms).
        let pavement = point_mass(
            &mut b,
            "pavement",
            BodyRole::Pavement,
            3000.0,
            [-4.0, 0.0, 0.0],
            [1.0; 3],
        );
        let mut springs = Vec::new();
        let mut dampers = Vec::new();
        for (i, (x, y)) in [(1.2, 0.9), (1.1, -0.8), (-0.4, 0.85), (-0.5, -0.9)]
            .into_iter()
            .enumerate()
        {
            springs.push(Spring {
                name: format!("mount{i}"),
                upper: b.point(cab, x, y),
                lower: b.point(chassis, x, y + 0.05),
                law: SpringLaw::Linear {
                    stiffness_npm: 1e5 * (1.0 + i as f64),
                },
            });
            dampers.push(Damper {
                name: format!("mount{i}"),
                role: DamperRole::Cabin,
                upper: b.point(cab, x, y),
                lower: b.point(chassis, x, y + 0.05),
                law: DamperLaw::Asymmetric {
                    compression_nspm: 3e3,
                    extension_nspm: 9e3,
                },
            });
        }
        let table = DamperLaw::Table {
            velocity_mps: vec![-1.0, -0.1, 0.0, 0.1, 1.0],
            force_n: vec![-3e3, -800.0, 0.0, 2e3, 9e3],
        };
        let two_rate = DamperLaw::Asymmetric {
            compression_nspm: 2e3,
            extension_nspm: 7e3,
        };
        let stops = SpringLaw::Stops {
            stiffness_npm: 4e5,
            bump_clearance_m: 0.005,
            bump_stiffness_npm: 2e6,
            rebound_clearance_m: 0.005,
            rebound_stiffness_npm: 1e6,
            bump_at_m: -0.005,
            rebound_at_m: 0.005,
        };
        let linear = |k| SpringLaw::Linear { stiffness_npm: k };
        // Spring and damper pairs chosen so that every kind of coordinate
        // in `Kernels` occurs: (name, upper, lower, spring, damper).
        let pairs = [
            // Chassis points to axles: on the centre line three terms (one
            // corner with a two-rate damper, one with a tabulated one), off
            // it four, and two corners of four on the chassis in a row (a
            // run sharing its DOFs).
            (
                "front",
                b.point(chassis, 0.0, 0.0),
                b.at(front),
                linear(4e5),
                two_rate.clone(),
            ),
            (
                "front bump",
                b.point(chassis, 0.5, 0.0),
                b.at(front),
                linear(1e5),
                table.clone(),
            ),
            (
                "rear",
                b.point(chassis, -4.0, 0.3),
                b.at(rear),
                linear(4e5),
                two_rate.clone(),
            ),
            (
                "payload",
                b.point(chassis, -2.5, 0.3),
                b.at(payload),
                linear(2e5),
                two_rate.clone(),
            ),
            // Point mass to point mass: corners of two terms.
            ("axle link", b.at(front), b.at(rear), linear(5e4), two_rate),
            (
                "payload link",
                b.at(payload),
                b.at(front),
                linear(3e4),
                table,
            ),
        ];
        for (name, upper, lower, law, damping) in pairs {
            springs.push(Spring {
                name: name.into(),
                upper,
                lower,
                law,
            });
            dampers.push(Damper {
                name: name.into(),
                role: DamperRole::Suspension,
                upper,
                lower,
                law: damping,
            });
        }
        // A spring with stops and a damper (payload to ground): a pair for
        // the element lists.
        springs.push(Spring {
            name: "payload to ground".into(),
            upper: b.at(payload),
            lower: Attach::ground(-2.5, 0.3),
            law: stops,
        });
        dampers.push(Damper {
            name: "payload to ground".into(),
            role: DamperRole::Suspension,
            upper: b.at(payload),
            lower: Attach::ground(-2.5, 0.3),
            law: DamperLaw::Linear {
                coefficient_nspm: 800.0,
            },
        });
        springs.push(Spring {
            name: "pavement".into(),
            upper: b.at(pavement),
            lower: Attach::ground(-4.0, 0.0),
            law: linear(5e7),
        });
        dampers.push(Damper {
            name: "pavement".into(),
            role: DamperRole::Pavement,
            upper: b.at(pavement),
            lower: Attach::ground(-4.0, 0.0),
            law: DamperLaw::Linear {
                coefficient_nspm: 2e5,
            },
        });
        let tyres = [
            ("front", front, 0.0, None),
            ("rear", rear, 4.0, Some(pavement)),
        ]
        .into_iter()
        .map(|(name, axle, lag, under)| Tyre {
            name: name.into(),
            axle: name.into(),
            wheel: b.at(axle),
            pavement: under.map(|p| b.at(p)),
            stiffness_npm: 1.5e6,
            damping_nspm: 500.0,
            side: Side::Left,
            lag_m: lag,
            radius_m: 0.5,
            envelope: None,
        })
        .collect();
        b.finish("two rigid bodies", 9.81, springs, dampers, tyres)
    }

    #[test]
    fn chunked_coordinates_give_the_element_by_element_forces() {
        let m = two_rigid_bodies();
        let mut eval = Evaluator::new(&m);
        assert!(
            !eval.coords.rest.is_empty() && !eval.coords.pairs.is_empty(),
            "the model exercises all chunk kinds"
        );
        let k = &eval.kernels;
        assert!(
            !k.corner_pairs.is_empty()
                && !k.tabled_pairs.is_empty()
                && !k.other_pairs.is_empty()
                && !k.tyre_singles.is_empty()
                && !k.tyre_pairs.is_empty()
                && k.corner_quads
                    .iter()
                    .any(|c| matches!(c, QuadCorners::Three(_)))
                && k.corner_quads
                    .iter()
                    .any(|c| matches!(c, QuadCorners::Run(run) if run.corners.len() > 1))
                && !k.tabled_quads.is_empty()
                && !k.other_quads.is_empty(),
            "the model exercises every kind of coordinate: {k:?}"
        );
        let lay = eval.layout;
        let n = lay.n;
        let inputs = [
            TyreInput {
                height_m: 0.02,
                rate_mps: -0.3,
            },
            TyreInput {
                height_m: -0.01,
                rate_mps: 0.2,
            },
        ];
        // Fixed states, small and large (the tabulated dampers move between
        // segments, remembering the last), in every pair of contact modes.
        let modes = [[false, true], [true, false], [true, true], [false, false]];
        for (scale, contact) in [1.0, 30.0, 3.0]
            .into_iter()
            .flat_map(|s| modes.map(|c| (s, c)))
        {
            let mut y = vec![0.0; lay.len()];
            for (i, v) in y.iter_mut().enumerate().take(2 * n) {
                *v = scale * 0.01 * ((i as f64 * 1.7).sin() + 0.3);
            }
            let mut dy = vec![0.0; lay.len()];
            eval.rhs_probed(&y, &inputs, &contact, &mut dy);
            element_by_element(&m, &eval, &y, &inputs, &contact, &dy);
            // A second evaluation gives the same (scratch is reset each time).
            let mut dy2 = vec![0.0; lay.len()];
            eval.rhs(&y, &inputs, &contact, &mut dy2);
            assert_eq!(dy, dy2);
        }
    }

    /// `dy` and the probe of an evaluation at `y` against the model's
    /// elements one by one with their attachment points.
    fn element_by_element(
        m: &Model,
        eval: &Evaluator,
        y: &[f64],
        inputs: &[TyreInput],
        contact: &[bool],
        dy: &[f64],
    ) {
        let lay = eval.layout;
        let n = lay.n;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        let p = eval.probe();
        let (q, v) = (&y[..n], &y[n..2 * n]);
        let mut f = vec![0.0; n];
        for b in &m.bodies {
            f[b.heave] -= b.mass_kg * m.gravity_mps2;
        }
        let mut potential = 0.0;
        for (i, s) in m.springs.iter().enumerate() {
            let d = s.upper.value(q) - s.lower.value(q);
            let t = s.law.tension(d);
            s.upper.apply(-t, &mut f);
            s.lower.apply(t, &mut f);
            potential += s.law.energy(d);
            assert!(close(p.spring_force_n[i], t) && close(p.spring_extension_m[i], d));
        }
        for (i, d) in m.dampers.iter().enumerate() {
            let rate = d.upper.value(v) - d.lower.value(v);
            let t = d.law.force(rate);
            d.upper.apply(-t, &mut f);
            d.lower.apply(t, &mut f);
            assert!(close(dy[lay.damper_energy() + i], t * rate), "damper {i}");
            assert!(close(p.damper_force_n[i], t) && close(p.damper_velocity_mps[i], rate));
        }
        for (i, ((t, input), &on)) in m.tyres.iter().zip(inputs).zip(contact).enumerate() {
            // The wheel's height over the surface it stands on.
            let over = |x: &[f64]| t.wheel.value(x) - t.pavement.map_or(0.0, |p| p.value(x));
            let d = input.height_m - over(q);
            let dd = input.rate_mps - over(v);
            let force = if on {
                t.stiffness_npm * d + t.damping_nspm * dd
            } else {
                0.0
            };
            t.wheel.apply(force, &mut f);
            if let Some(p) = &t.pavement {
                p.apply(-force, &mut f);
            }
            potential += 0.5 * t.stiffness_npm * d.max(0.0).powi(2);
            let dissipated = (force - t.stiffness_npm * d.max(0.0)) * dd;
            assert!(close(p.tyre_force_n[i], force), "tyre {i}");
            assert!(close(dy[lay.tyre_energy() + i], dissipated), "tyre {i}");
            assert!(
                close(dy[lay.road_work() + i], force * input.rate_mps),
                "tyre {i}"
            );
            // The switching function kept by the evaluation is the contact
            // function, in and out of contact.
            assert_eq!(eval.switching()[i], eval.contact_function(i, y, *input));
        }
        for b in &m.bodies {
            potential += b.mass_kg * m.gravity_mps2 * q[b.heave];
        }
        for j in 0..n {
            assert_eq!(dy[j], v[j]);
            let a = f[j] / m.dofs[j].inertia;
            assert!(close(dy[n + j], a), "DOF {j}: {} vs {a}", dy[n + j]);
        }
        assert!((p.potential_j - potential).abs() <= 1e-9 * potential.abs().max(1.0));
        let kinetic: f64 = m
            .dofs
            .iter()
            .zip(v)
            .map(|(d, v)| 0.5 * d.inertia * v * v)
            .sum();
        assert!((p.kinetic_j - kinetic).abs() <= 1e-12 * kinetic);
    }

    /// A rigid body on wheels at `corners` (x, y), each wheel hung by a
    /// linear spring and a two-rate damper and standing on a tyre: the
    /// corners listed in the order `corner_order`, the tyres in
    /// `tyre_order`, and with `dual` a second tyre under the first wheel.
    fn rigid_body_on_wheels(
        corners: &[(f64, f64)],
        corner_order: &[usize],
        tyre_order: &[usize],
        dual: bool,
    ) -> Model {
        let mut b = ModelBuilder::default();
        let body = b.body(
            "body",
            BodyRole::Sprung,
            12000.0,
            Some(60000.0),
            Some(9000.0),
            [0.0, 0.0, 1.0],
            [6.0, 2.4, 0.8],
        );
        let wheels: Vec<usize> = corners
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let name = format!("wheel{i}");
                b.body(
                    &name,
                    BodyRole::Unsprung,
                    300.0 + 40.0 * i as f64,
                    None,
                    None,
                    [x, y, 0.5],
                    [0.5; 3],
                )
            })
            .collect();
        let (mut springs, mut dampers) = (Vec::new(), Vec::new());
        for &i in corner_order {
            let (x, y) = corners[i];
            let (upper, lower) = (b.point(body, x, y), b.at(wheels[i]));
            springs.push(Spring {
                name: format!("corner{i}"),
                upper,
                lower,
                law: SpringLaw::Linear {
                    stiffness_npm: 2e5 + 3e4 * i as f64,
                },
            });
            dampers.push(Damper {
                name: format!("corner{i}"),
                role: DamperRole::Suspension,
                upper,
                lower,
                law: DamperLaw::Asymmetric {
                    compression_nspm: 2e3 + 100.0 * i as f64,
                    extension_nspm: 1.5e4 + 700.0 * i as f64,
                },
            });
        }
        let tyre = |name: String, wheel: usize, k: f64| Tyre {
            name: name.clone(),
            axle: name,
            wheel: b.at(wheels[wheel]),
            pavement: None,
            stiffness_npm: k,
            damping_nspm: 400.0 + 50.0 * wheel as f64,
            side: Side::Left,
            lag_m: 0.0,
            radius_m: 0.5,
            envelope: None,
        };
        let mut tyres: Vec<Tyre> = tyre_order
            .iter()
            .map(|&i| tyre(format!("tyre{i}"), i, 1e6 + 1e5 * i as f64))
            .collect();
        if dual {
            tyres.push(tyre("dual".into(), 0, 8e5));
        }
        b.finish("rigid body on wheels", 9.81, springs, dampers, tyres)
    }

    /// The four-lane kernels give the scalar kernels' derivatives, probe
    /// and switching functions bit for bit: four corners and tyres in the
    /// model's order (read as vectors), six in a shuffled order (read lane
    /// by lane, with two left for the scalar kernels), with a dual tyre
    /// beside them, over random states with every tyre in and out of
    /// contact and velocities of exactly zero (the dampers' rate switch).
    #[test]
    fn lanes_give_the_scalar_kernels_results() {
        if !lanes::available() {
            eprintln!("this processor has no AVX: the lanes are not used");
            return;
        }
        let four = [(2.4, 1.0), (2.4, -1.0), (-1.3, 1.0), (-1.3, -1.0)];
        let six = [
            (2.4, 1.0),
            (2.4, -1.0),
            (0.2, 1.1),
            (0.2, -1.1),
            (-1.3, 1.0),
            (-1.3, -1.0),
        ];
        let models = [
            rigid_body_on_wheels(&four, &[0, 1, 2, 3], &[0, 1, 2, 3], false),
            rigid_body_on_wheels(&six, &[3, 0, 5, 1, 4, 2], &[2, 5, 0, 4, 1, 3], true),
        ];
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut uniform = move || rng.random_range(-1.0..1.0);
        let mut consecutive = [false, false];
        for m in &models {
            let mut lanes = Evaluator::new(m);
            let mut scalar = Evaluator::new(m).scalar();
            assert!(lanes.lanes && !scalar.lanes);
            let k = &lanes.kernels;
            for g in &k.tyre_lanes {
                consecutive[usize::from(g.tyre_reads_a_block())] = true;
            }
            assert!(!k.tyre_lanes.is_empty());
            assert!(
                k.corner_quads
                    .iter()
                    .any(|c| matches!(c, QuadCorners::Run(r) if !r.lanes.is_empty()))
            );
            let lay = lanes.layout;
            let (n, nt) = (lay.n, lay.n_tyres);
            for case in 0..200 {
                let mut y = vec![0.0; lay.len()];
                for (i, x) in y.iter_mut().enumerate().take(2 * n) {
                    let scale = if i < n { 0.05 } else { 0.6 };
                    // Every fifth state at rest: rates of exactly zero.
                    *x = if i >= n && case % 5 == 0 {
                        0.0
                    } else {
                        scale * uniform()
                    };
                }
                let inputs: Vec<TyreInput> = (0..nt)
                    .map(|_| TyreInput {
                        height_m: 0.05 * uniform(),
                        rate_mps: 0.6 * uniform(),
                    })
                    .collect();
                let contact: Vec<bool> = (0..nt)
                    .map(|i| (case >> (i % 7)) & 1 == 1 || case % 3 == 0)
                    .collect();
                let mut dy = [vec![0.0; lay.len()], vec![0.0; lay.len()]];
                for probed in [false, true] {
                    for (e, dy) in [&mut lanes, &mut scalar].into_iter().zip(&mut dy) {
                        if probed {
                            e.rhs_probed(&y, &inputs, &contact, dy);
                        } else {
                            e.rhs(&y, &inputs, &contact, dy);
                        }
                    }
                    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&dy[0]), bits(&dy[1]), "case {case}, probed {probed}");
                    assert_eq!(
                        bits(lanes.switching()),
                        bits(scalar.switching()),
                        "case {case}"
                    );
                    if probed {
                        let (a, b) = (lanes.probe(), scalar.probe());
                        for (x, y) in [
                            (&a.tyre_force_n, &b.tyre_force_n),
                            (&a.tyre_compression_m, &b.tyre_compression_m),
                            (&a.tyre_power_w, &b.tyre_power_w),
                            (&a.damper_force_n, &b.damper_force_n),
                            (&a.damper_velocity_mps, &b.damper_velocity_mps),
                            (&a.damper_power_w, &b.damper_power_w),
                            (&a.spring_force_n, &b.spring_force_n),
                            (&a.spring_extension_m, &b.spring_extension_m),
                        ] {
                            assert_eq!(bits(x), bits(y), "case {case}");
                        }
                        assert_eq!(a.kinetic_j.to_bits(), b.kinetic_j.to_bits());
                        assert_eq!(a.potential_j.to_bits(), b.potential_j.to_bits());
                    }
                }
            }
        }
        assert_eq!(
            consecutive,
            [true, true],
            "both ways of reading the tyres ran"
        );
    }
}
