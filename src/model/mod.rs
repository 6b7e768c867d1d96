//! The one vehicle assembly.
//!
//! Every vehicle (quarter car, cabin, pavement, half and full car) is a set of
//! [`Body`]s, each giving degrees of freedom (heave; pitch and roll for a rigid
//! body, small angles), and force elements between attachment points: springs,
//! dampers and tyres. The vertical displacement of an attachment point is a
//! linear combination of the DOFs ([`Attach`]), so the equations of motion are
//! `M q̈ = Σ -Bᵀ f(B q, B q̇) + gravity + road terms` for all of them.
//!
//! Coordinates: `q` are absolute vertical displacements (m) and rotations
//! (rad) measured from the configuration where every spring and tyre is at its
//! free length, with gravity acting; the static equilibrium ([`statics`]) is
//! where a run starts, and results are reported relative to it. x points
//! forward, y to the left, z up; pitch is positive nose up (a point at x moves
//! `z + x θ`), roll is positive left side up (a point at y moves `z + y φ`).

pub mod eval;
pub mod linear;
pub mod statics;

use crate::road::Side;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DofKind {
    Heave,
    Pitch,
    Roll,
}

impl DofKind {
    pub fn label(self) -> &'static str {
        match self {
            DofKind::Heave => "heave",
            DofKind::Pitch => "pitch",
            DofKind::Roll => "roll",
        }
    }
    /// Unit of the displacement.
    pub fn unit(self) -> &'static str {
        match self {
            DofKind::Heave => "m",
            _ => "rad",
        }
    }
}

/// What a body is, for naming modes and metrics and for drawing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyRole {
    Cabin,
    Sprung,
    Unsprung,
    Pavement,
}

impl BodyRole {
    pub fn label(self) -> &'static str {
        match self {
            BodyRole::Cabin => "cabin",
            BodyRole::Sprung => "sprung",
            BodyRole::Unsprung => "unsprung",
            BodyRole::Pavement => "pavement",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    pub name: String,
    pub role: BodyRole,
    pub mass_kg: f64,
    /// Pitch moment of inertia about the CG, kg m² (rigid bodies with pitch).
    pub pitch_inertia_kgm2: Option<f64>,
    /// Roll moment of inertia about the CG, kg m² (rigid bodies with roll).
    pub roll_inertia_kgm2: Option<f64>,
    /// Position of the CG in the vehicle frame (m): longitudinal from the
    /// vehicle reference, lateral (left +), and nominal height for drawing.
    pub position_m: [f64; 3],
    /// Size of the box drawn for this body (length, width, height), m.
    pub size_m: [f64; 3],
    pub heave: usize,
    pub pitch: Option<usize>,
    pub roll: Option<usize>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Dof {
    /// `body.heave`, `body.pitch`, `body.roll`.
    pub name: String,
    pub body: usize,
    pub kind: DofKind,
    /// Mass (kg) or moment of inertia (kg m²).
    pub inertia: f64,
}

/// A point on a body (or on the ground) and how its vertical displacement
/// follows the DOFs: `u = Σ coeff · q[dof]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attach {
    /// `None` = fixed ground.
    pub body: Option<usize>,
    /// Position in the vehicle frame (m), for drawing and reporting.
    pub x_m: f64,
    pub y_m: f64,
    terms: [(usize, f64); 3],
    n: usize,
}

impl Attach {
    pub fn ground(x_m: f64, y_m: f64) -> Self {
        Attach {
            body: None,
            x_m,
            y_m,
            terms: [(0, 0.0); 3],
            n: 0,
        }
    }

    /// A point at (x, y) in the vehicle frame on `body`.
    pub fn on(bodies: &[Body], body: usize, x_m: f64, y_m: f64) -> Self {
        let b = &bodies[body];
        let mut a = Attach {
            body: Some(body),
            x_m,
            y_m,
            terms: [(0, 0.0); 3],
            n: 0,
        };
        a.push(b.heave, 1.0);
        if let Some(p) = b.pitch {
            a.push(p, x_m - b.position_m[0]);
        }
        if let Some(r) = b.roll {
            a.push(r, y_m - b.position_m[1]);
        }
        a
    }

    fn push(&mut self, dof: usize, c: f64) {
        self.terms[self.n] = (dof, c);
        self.n += 1;
    }

    pub fn terms(&self) -> &[(usize, f64)] {
        &self.terms[..self.n]
    }

    #[inline]
    pub fn value(&self, q: &[f64]) -> f64 {
        let mut s = 0.0;
        for &(i, c) in &self.terms[..self.n] {
            s += c * q[i];
        }
        s
    }

    /// Add `f` (a force on this point, up positive) to the generalised forces.
    #[inline]
    pub fn apply(&self, f: f64, forces: &mut [f64]) {
        for &(i, c) in &self.terms[..self.n] {
            forces[i] += c * f;
        }
    }
}

/// Spring force laws. Tension positive, as a function of the extension δ
/// from the free length (m).
#[derive(Debug, Clone, PartialEq)]
pub enum SpringLaw {
    Linear {
        stiffness_npm: f64,
    },
    /// Linear spring with bump (compression) and rebound (extension) stops:
    /// extra stiffness beyond a clearance measured from the static position.
    /// `bump_at_m`/`rebound_at_m` are the extensions where the stops engage,
    /// set by [`statics::equilibrium`].
    Stops {
        stiffness_npm: f64,
        bump_clearance_m: f64,
        bump_stiffness_npm: f64,
        rebound_clearance_m: f64,
        rebound_stiffness_npm: f64,
        bump_at_m: f64,
        rebound_at_m: f64,
    },
    /// Air spring whose rate follows the static load it carries (levelled
    /// bellows): linear with a rate interpolated in `rate_by_load` (load in N,
    /// rate in N/m), resolved at static equilibrium into `stiffness_npm`.
    Air {
        rate_by_load: Vec<(f64, f64)>,
        stiffness_npm: f64,
    },
}

impl SpringLaw {
    /// Tension (N) at extension `d` (m): the right-hand side's kernel.
    #[inline]
    pub fn tension(&self, d: f64) -> f64 {
        eval::SpringKernel::of(self).tension(d)
    }

    /// dT/dδ, N/m.
    pub fn tangent(&self, d: f64) -> f64 {
        eval::SpringKernel::of(self).tangent(d)
    }

    /// Stored energy ∫₀^δ T dδ, J.
    pub fn energy(&self, d: f64) -> f64 {
        eval::SpringKernel::of(self).energy(d)
    }

    pub fn kind(&self) -> &'static str {
        match self {
            SpringLaw::Linear { .. } => "linear",
            SpringLaw::Stops { .. } => "stops",
            SpringLaw::Air { .. } => "air",
        }
    }
}

/// Damper force laws: tension positive as a function of the extension rate
/// (m/s, positive = extension / rebound).
#[derive(Debug, Clone, PartialEq)]
pub enum DamperLaw {
    Linear {
        coefficient_nspm: f64,
    },
    Asymmetric {
        compression_nspm: f64,
        extension_nspm: f64,
    },
    /// Piecewise-linear force–velocity points, sorted by velocity, through
    /// the origin; linear extrapolation beyond the ends.
    Table {
        velocity_mps: Vec<f64>,
        force_n: Vec<f64>,
    },
}

impl DamperLaw {
    #[inline]
    pub fn force(&self, v: f64) -> f64 {
        match self {
            DamperLaw::Linear { coefficient_nspm } => coefficient_nspm * v,
            DamperLaw::Asymmetric {
                compression_nspm,
                extension_nspm,
            } => {
                if v >= 0.0 {
                    extension_nspm * v
                } else {
                    compression_nspm * v
                }
            }
            DamperLaw::Table {
                velocity_mps: vs,
                force_n: fs,
            } => {
                let n = vs.len();
                // index of the segment [i, i+1] containing v (ends extrapolate)
                let i = match vs.partition_point(|&x| x <= v) {
                    0 => 0,
                    k if k >= n => n - 2,
                    k => k - 1,
                };
                let t = (v - vs[i]) / (vs[i + 1] - vs[i]);
                fs[i] + t * (fs[i + 1] - fs[i])
            }
        }
    }

    /// Linear coefficient for modal analysis and frequency response: the mean
    /// of the secant slopes at ±`speed_mps` (for an asymmetric damper the mean
    /// of its two coefficients, whatever the speed).
    pub fn linearised(&self, speed_mps: f64) -> f64 {
        match self {
            DamperLaw::Linear { coefficient_nspm } => *coefficient_nspm,
            DamperLaw::Asymmetric {
                compression_nspm,
                extension_nspm,
            } => 0.5 * (compression_nspm + extension_nspm),
            DamperLaw::Table { .. } => {
                0.5 * (self.force(speed_mps) / speed_mps + self.force(-speed_mps) / -speed_mps)
            }
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            DamperLaw::Linear { .. } => "linear",
            DamperLaw::Asymmetric { .. } => "asymmetric",
            DamperLaw::Table { .. } => "table",
        }
    }
}

/// Where a damper sits, for the energy breakdown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DamperRole {
    Suspension,
    Cabin,
    Pavement,
    Other,
}

impl DamperRole {
    pub fn label(self) -> &'static str {
        match self {
            DamperRole::Suspension => "suspension",
            DamperRole::Cabin => "cabin",
            DamperRole::Pavement => "pavement",
            DamperRole::Other => "other",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Spring {
    pub name: String,
    pub upper: Attach,
    pub lower: Attach,
    pub law: SpringLaw,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Damper {
    pub name: String,
    pub role: DamperRole,
    pub upper: Attach,
    pub lower: Attach,
    pub law: DamperLaw,
}

/// Tandem elliptical cam enveloping parameters (MODELS 3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamParams {
    /// Cam half-length a, m.
    pub half_length_m: f64,
    /// Cam half-height b, m.
    pub half_height_m: f64,
    /// Ellipse exponent c.
    pub exponent: f64,
    /// Distance between the two cams l_s, m.
    pub spacing_m: f64,
}

/// A tyre: radial spring and damper at a point contact (or enveloped road),
/// force never negative. Force of the road on the tyre, up positive:
/// `F = k Δ + c Δ̇` while in contact, 0 in the air, with the compression
/// `Δ = z_surface + z_e − z_wheel` (`z_surface` = 0 on a rigid road, the
/// pavement mass's displacement on a deformable one).
#[derive(Debug, Clone, PartialEq)]
pub struct Tyre {
    pub name: String,
    /// Axle name, for per-axle metrics (`front`, `rear`).
    pub axle: String,
    pub wheel: Attach,
    /// The pavement mass under this tyre, if any.
    pub pavement: Option<Attach>,
    pub stiffness_npm: f64,
    pub damping_nspm: f64,
    pub side: Side,
    /// Distance behind the leading axle, m: the wheel sees the road that the
    /// leading axle saw `lag_m / v` seconds earlier.
    pub lag_m: f64,
    /// Unloaded radius, m (drawing and enveloping).
    pub radius_m: f64,
    /// Enveloping (None = point contact).
    pub envelope: Option<CamParams>,
}

/// A validated vehicle model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub name: String,
    pub gravity_mps2: f64,
    pub bodies: Vec<Body>,
    pub dofs: Vec<Dof>,
    pub springs: Vec<Spring>,
    pub dampers: Vec<Damper>,
    pub tyres: Vec<Tyre>,
}

impl Model {
    pub fn n_dofs(&self) -> usize {
        self.dofs.len()
    }

    /// Total mass (kg) of the vehicle, pavement masses excluded.
    pub fn vehicle_mass_kg(&self) -> f64 {
        self.bodies
            .iter()
            .filter(|b| b.role != BodyRole::Pavement)
            .map(|b| b.mass_kg)
            .sum()
    }

    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
}

/// Builds the DOF list for bodies given in order; used by the preset layer
/// and by tests that assemble models by hand.
#[derive(Debug, Default)]
pub struct ModelBuilder {
    pub bodies: Vec<Body>,
    pub dofs: Vec<Dof>,
}

impl ModelBuilder {
    /// Add a body; returns its index.
    pub fn body(
        &mut self,
        name: &str,
        role: BodyRole,
        mass_kg: f64,
        pitch_inertia_kgm2: Option<f64>,
        roll_inertia_kgm2: Option<f64>,
        position_m: [f64; 3],
        size_m: [f64; 3],
    ) -> usize {
        let idx = self.bodies.len();
        let add = |kind: DofKind, inertia: f64, dofs: &mut Vec<Dof>| {
            dofs.push(Dof {
                name: format!("{name}.{}", kind.label()),
                body: idx,
                kind,
                inertia,
            });
            dofs.len() - 1
        };
        let heave = add(DofKind::Heave, mass_kg, &mut self.dofs);
        let pitch = pitch_inertia_kgm2.map(|i| add(DofKind::Pitch, i, &mut self.dofs));
        let roll = roll_inertia_kgm2.map(|i| add(DofKind::Roll, i, &mut self.dofs));
        self.bodies.push(Body {
            name: name.to_string(),
            role,
            mass_kg,
            pitch_inertia_kgm2,
            roll_inertia_kgm2,
            position_m,
            size_m,
            heave,
            pitch,
            roll,
        });
        idx
    }

    /// A point on a body at its CG position offset by nothing: the body's own point.
    pub fn at(&self, body: usize) -> Attach {
        let p = self.bodies[body].position_m;
        Attach::on(&self.bodies, body, p[0], p[1])
    }

    pub fn point(&self, body: usize, x_m: f64, y_m: f64) -> Attach {
        Attach::on(&self.bodies, body, x_m, y_m)
    }

    pub fn finish(
        self,
        name: &str,
        gravity_mps2: f64,
        springs: Vec<Spring>,
        dampers: Vec<Damper>,
        tyres: Vec<Tyre>,
    ) -> Model {
        Model {
            name: name.to_string(),
            gravity_mps2,
            bodies: self.bodies,
            dofs: self.dofs,
            springs,
            dampers,
            tyres,
        }
    }
}

/// Hand-built models with known answers, for tests and benchmarks.
pub mod test_models {
    use super::*;

    /// Linear 2-DOF quarter car (sprung on spring+damper, unsprung on tyre).
    pub fn quarter_car(ms: f64, mu: f64, ks: f64, cs: f64, kt: f64, ct: f64) -> Model {
        let mut b = ModelBuilder::default();
        let s = b.body(
            "sprung",
            BodyRole::Sprung,
            ms,
            None,
            None,
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 0.4],
        );
        let u = b.body(
            "unsprung",
            BodyRole::Unsprung,
            mu,
            None,
            None,
            [0.0, 0.0, 0.5],
            [0.3, 0.3, 0.3],
        );
        let springs = vec![Spring {
            name: "suspension".into(),
            upper: b.at(s),
            lower: b.at(u),
            law: SpringLaw::Linear { stiffness_npm: ks },
        }];
        let dampers = vec![Damper {
            name: "suspension".into(),
            role: DamperRole::Suspension,
            upper: b.at(s),
            lower: b.at(u),
            law: DamperLaw::Linear {
                coefficient_nspm: cs,
            },
        }];
        let tyres = vec![Tyre {
            name: "tyre".into(),
            axle: "axle".into(),
            wheel: b.at(u),
            pavement: None,
            stiffness_npm: kt,
            damping_nspm: ct,
            side: Side::Left,
            lag_m: 0.0,
            radius_m: 0.5,
            envelope: None,
        }];
        b.finish("quarter car", 9.81, springs, dampers, tyres)
    }

    /// Undamped single mass on a tyre spring.
    pub fn sdof(m: f64, k: f64) -> Model {
        let mut b = ModelBuilder::default();
        let u = b.body(
            "mass",
            BodyRole::Unsprung,
            m,
            None,
            None,
            [0.0, 0.0, 0.5],
            [0.3, 0.3, 0.3],
        );
        let tyres = vec![Tyre {
            name: "tyre".into(),
            axle: "axle".into(),
            wheel: b.at(u),
            pavement: None,
            stiffness_npm: k,
            damping_nspm: 0.0,
            side: Side::Left,
            lag_m: 0.0,
            radius_m: 0.5,
            envelope: None,
        }];
        b.finish("sdof", 9.81, vec![], vec![], tyres)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_damper_interpolates_and_extrapolates() {
        let d = DamperLaw::Table {
            velocity_mps: vec![-1.0, 0.0, 0.5, 1.0],
            force_n: vec![-1000.0, 0.0, 2500.0, 4000.0],
        };
        assert_eq!(d.force(0.25), 1250.0);
        assert_eq!(d.force(2.0), 7000.0);
        assert_eq!(d.force(-2.0), -2000.0);
        assert_eq!(d.force(0.0), 0.0);
        assert!((d.linearised(0.5) - 0.5 * (5000.0 + 1000.0)).abs() < 1e-9);
    }

    #[test]
    fn stops_energy_is_integral_of_tension() {
        let s = SpringLaw::Stops {
            stiffness_npm: 1e5,
            bump_clearance_m: 0.05,
            bump_stiffness_npm: 1e6,
            rebound_clearance_m: 0.05,
            rebound_stiffness_npm: 5e5,
            bump_at_m: -0.1,
            rebound_at_m: 0.02,
        };
        for &d in &[-0.15, -0.05, 0.0, 0.03, 0.08] {
            let n = 20000;
            let num: f64 = (0..n)
                .map(|i| s.tension(d * (i as f64 + 0.5) / n as f64) * d / n as f64)
                .sum();
            assert!(
                (num - s.energy(d)).abs() < 1e-6 * s.energy(d).abs().max(1.0),
                "{d}"
            );
        }
    }

    #[test]
    fn rigid_body_points_follow_pitch_and_roll() {
        let mut b = ModelBuilder::default();
        let s = b.body(
            "body",
            BodyRole::Sprung,
            1000.0,
            Some(500.0),
            Some(200.0),
            [0.0, 0.0, 1.0],
            [4.0, 2.0, 1.0],
        );
        let p = b.point(s, 2.0, -0.5);
        // q = [heave, pitch, roll]
        assert!((p.value(&[0.1, 0.01, 0.02]) - (0.1 + 2.0 * 0.01 - 0.5 * 0.02)).abs() < 1e-15);
    }
}
