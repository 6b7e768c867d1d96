//! Modal analysis of the linearised model and the road-friendliness check.
//!
//! Conventions:
//! - The linear model is `M q̈ + C q̇ + K q = F u` ([`crate::model::linear`]),
//!   linearised at the static equilibrium on a flat road.
//! - Damped modes are the eigenvalues `λ` of the first-order system
//!   `A = [[0, I], [−M⁻¹K, −M⁻¹C]]`; one [`Mode`] per complex-conjugate pair
//!   (the member with `Im λ > 0`) and one per real (overdamped) eigenvalue.
//!   Natural (undamped) frequency `|λ| / 2π` Hz, damped frequency
//!   `Im λ / 2π` Hz, damping ratio `ζ = −Re λ / |λ|`. In `modes --json`, a
//!   mode's `frequency_hz` is the natural frequency (`f_n` in the table),
//!   `damped_frequency_hz` the damped one (`f_d`), and its eigenvalue is
//!   `eigenvalue_real_per_s` (Re λ, 1/s) and `eigenvalue_imag_rad_per_s`
//!   (Im λ, rad/s); a road-friendliness entry
//!   ([`AxleFriendliness`]) has `damped_frequency_hz` (the bounce frequency
//!   the directive limits) and `natural_frequency_hz`.
//! - Mode shapes are the displacement part `φ` of the eigenvector, scaled so
//!   that the largest entry has magnitude 1 and phase 0°; the other phases
//!   are relative to it (deg).
//! - Modes are named after the DOF with the largest kinetic-energy share
//!   `m_i |φ_i|²`: cabin → `cabin bounce`/`cabin pitch`/`cabin roll`; sprung
//!   body → `body bounce`/`pitch`/`roll` (with several sprung bodies:
//!   `<body> bounce`); unsprung → `<axle> wheel hop` (`<axle> <side> wheel hop`
//!   when the axle has tyres on both sides; plain `wheel hop` for an axle named
//!   `axle` or empty; when both sides of the axle take part — the
//!   symmetric full car — `<axle> wheel hop (in phase)` / `(anti-phase)`);
//!   pavement → `pavement`. Repeated names get ` 2`, ` 3`, …
//!   in order of frequency.
//! - Asymmetric dampers are linearised with the mean of their two
//!   coefficients by default ([`Linearisation`]).

use std::fmt;
use std::str::FromStr;

use anyhow::{Context, bail};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use crate::model::eval::TyreInput;
use crate::model::linear::{LinearModel, linearise};
use crate::model::statics::{Equilibrium, equilibrium};
use crate::model::{Attach, BodyRole, DamperLaw, DamperRole, DofKind, Model};
use crate::road::Side;

/// Which coefficient of a non-linear damper goes into the damping matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Linearisation {
    /// Mean of compression and extension coefficients (tables: mean of the
    /// secant slopes at ± the linearisation speed). [J]'s modal results use this.
    #[default]
    Mean,
    /// Compression coefficient (tables: secant slope at − speed).
    Compression,
    /// Extension (rebound) coefficient (tables: secant slope at + speed).
    Extension,
}

impl Linearisation {
    pub fn name(self) -> &'static str {
        match self {
            Linearisation::Mean => "mean",
            Linearisation::Compression => "compression",
            Linearisation::Extension => "extension",
        }
    }
}

impl fmt::Display for Linearisation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Linearisation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mean" => Ok(Linearisation::Mean),
            "compression" | "bump" => Ok(Linearisation::Compression),
            "extension" | "rebound" => Ok(Linearisation::Extension),
            other => Err(format!(
                "unknown linearisation `{other}`: expected mean, compression or extension"
            )),
        }
    }
}

/// How to linearise a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearOptions {
    pub linearisation: Linearisation,
    /// Speed for the secant slopes of tabulated dampers, m/s (> 0).
    pub damper_speed_mps: f64,
}

impl Default for LinearOptions {
    fn default() -> Self {
        LinearOptions {
            linearisation: Linearisation::Mean,
            damper_speed_mps: 0.1,
        }
    }
}

/// A model resolved at static equilibrium (flat road) and its linearisation.
#[derive(Debug, Clone)]
pub struct Linearised {
    /// The model with stops and air springs resolved at equilibrium.
    pub model: Model,
    pub equilibrium: Equilibrium,
    pub lin: LinearModel,
}

/// The model with every damper replaced by the linear damper of the chosen
/// coefficient (for `Mean` the model is returned unchanged: the linear model
/// already uses [`DamperLaw::linearised`]).
pub fn with_linear_dampers(model: &Model, opts: &LinearOptions) -> Model {
    let mut m = model.clone();
    if opts.linearisation == Linearisation::Mean {
        return m;
    }
    let v = opts.damper_speed_mps;
    for d in &mut m.dampers {
        let c = match (&d.law, opts.linearisation) {
            (DamperLaw::Linear { coefficient_nspm }, _) => *coefficient_nspm,
            (
                DamperLaw::Asymmetric {
                    compression_nspm, ..
                },
                Linearisation::Compression,
            ) => *compression_nspm,
            (DamperLaw::Asymmetric { extension_nspm, .. }, _) => *extension_nspm,
            (law @ DamperLaw::Table { .. }, Linearisation::Compression) => law.force(-v) / -v,
            (law @ DamperLaw::Table { .. }, _) => law.force(v) / v,
        };
        d.law = DamperLaw::Linear {
            coefficient_nspm: c,
        };
    }
    m
}

/// Static equilibrium on a flat road and linearisation there.
pub fn linearise_model(model: &Model, opts: &LinearOptions) -> anyhow::Result<Linearised> {
    if !(opts.damper_speed_mps.is_finite() && opts.damper_speed_mps > 0.0) {
        bail!(
            "linearisation speed {} m/s must be positive",
            opts.damper_speed_mps
        );
    }
    let mut m = with_linear_dampers(model, opts);
    let inputs = vec![TyreInput::default(); m.tyres.len()];
    let eq = equilibrium(&mut m, &inputs).context("static equilibrium for the linear analysis")?;
    let lin = linearise(&m, &eq, opts.damper_speed_mps);
    Ok(Linearised {
        model: m,
        equilibrium: eq,
        lin,
    })
}

/// One entry of a mode shape.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeEntry {
    /// DOF name, `body.heave|pitch|roll`.
    pub dof: String,
    /// |φ_i| / max |φ| (m or rad per unit of the largest entry).
    pub magnitude: f64,
    /// Phase relative to the largest entry, deg.
    pub phase_deg: f64,
}

/// One damped mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    pub name: String,
    /// Re λ, 1/s (`modes --json`: `eigenvalue_real_per_s`).
    #[serde(rename = "eigenvalue_real_per_s")]
    pub eigenvalue_re: f64,
    /// Im λ, rad/s (≥ 0; `modes --json`: `eigenvalue_imag_rad_per_s`).
    #[serde(rename = "eigenvalue_imag_rad_per_s")]
    pub eigenvalue_im: f64,
    /// Undamped natural frequency |λ| / 2π, Hz.
    pub frequency_hz: f64,
    /// Damped frequency Im λ / 2π, Hz (0 for an overdamped mode).
    pub damped_frequency_hz: f64,
    /// −Re λ / |λ| (1 for an overdamped mode).
    pub damping_ratio: f64,
    pub shape: Vec<ShapeEntry>,
    /// Index of the DOF with the largest kinetic-energy share.
    #[serde(skip)]
    pub dominant_dof: usize,
    /// The displacement part of the eigenvector (same scaling as `shape`).
    #[serde(skip)]
    pub vector: Vec<Complex<f64>>,
}

impl Mode {
    pub fn eigenvalue(&self) -> Complex<f64> {
        Complex::new(self.eigenvalue_re, self.eigenvalue_im)
    }
}

/// An undamped mode `K φ = ω² M φ`.
#[derive(Debug, Clone, PartialEq)]
pub struct UndampedMode {
    /// ω, rad/s.
    pub omega_rad_s: f64,
    pub frequency_hz: f64,
    /// Mass-normalised shape (φᵀ M φ = 1).
    pub shape: DVector<f64>,
}

/// Undamped modes, ascending in frequency.
pub fn undamped_modes(lin: &LinearModel) -> Vec<UndampedMode> {
    let (omegas, shapes) = lin.undamped_modes();
    omegas
        .iter()
        .enumerate()
        .map(|(i, &w)| UndampedMode {
            omega_rad_s: w,
            frequency_hz: w / std::f64::consts::TAU,
            shape: shapes.column(i).into_owned(),
        })
        .collect()
}

/// Damped modes of a linearised model, ascending in natural frequency, named
/// after `model` (which must be the model `lin` was built from).
pub fn damped_modes(model: &Model, lin: &LinearModel) -> anyhow::Result<Vec<Mode>> {
    let n = lin.m.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let a = lin
        .state_matrix()
        .context("the mass matrix is singular (a DOF without mass or inertia)")?;
    let eig = a.complex_eigenvalues();
    let scale = eig.iter().map(|z| z.norm()).fold(0.0, f64::max).max(1e-300);
    let tol = 1e-9 * scale;
    let ac: DMatrix<Complex<f64>> = a.map(|v| Complex::new(v, 0.0));
    let mut modes = Vec::new();
    for &l in eig.iter() {
        if l.im < -tol {
            continue; // the conjugate partner is kept
        }
        let l = if l.im.abs() <= tol {
            Complex::new(l.re, 0.0)
        } else {
            l
        };
        let (mut lam, x) = crate::model::linear::inverse_iteration(&ac, l, scale);
        if l.im == 0.0 {
            lam.im = 0.0;
        }
        if lam.im < 0.0 {
            lam = lam.conj();
        }
        let mut phi: Vec<Complex<f64>> = (0..n).map(|i| x[i]).collect();
        if l.im == 0.0 {
            // real eigenvector: remove the arbitrary complex factor
            let (imax, _) = phi.iter().enumerate().fold((0, 0.0), |b, (i, z)| {
                if z.norm() > b.1 { (i, z.norm()) } else { b }
            });
            let p = phi[imax] / phi[imax].norm();
            phi.iter_mut().for_each(|z| *z /= p);
        }
        let (imax, _) =
            phi.iter().enumerate().fold(
                (0, 0.0),
                |b, (i, z)| if z.norm() > b.1 { (i, z.norm()) } else { b },
            );
        let pivot = phi[imax];
        if pivot.norm() == 0.0 {
            continue;
        }
        phi.iter_mut().for_each(|z| *z /= pivot);
        let dominant = (0..n).fold(0, |b, i| {
            if lin.m[(i, i)] * phi[i].norm_sqr() > lin.m[(b, b)] * phi[b].norm_sqr() {
                i
            } else {
                b
            }
        });
        let r = lam.norm();
        let shape = (0..n)
            .map(|i| ShapeEntry {
                dof: lin.dof_names[i].clone(),
                magnitude: phi[i].norm(),
                phase_deg: phi[i].arg().to_degrees(),
            })
            .collect();
        modes.push(Mode {
            name: String::new(),
            eigenvalue_re: lam.re,
            eigenvalue_im: lam.im,
            frequency_hz: r / std::f64::consts::TAU,
            damped_frequency_hz: lam.im / std::f64::consts::TAU,
            damping_ratio: if r > 0.0 { -lam.re / r } else { 0.0 },
            shape,
            dominant_dof: dominant,
            vector: phi,
        });
    }
    modes.sort_by(|a, b| {
        a.frequency_hz
            .total_cmp(&b.frequency_hz)
            .then(a.damping_ratio.total_cmp(&b.damping_ratio))
    });
    name_modes(model, &mut modes);
    Ok(modes)
}

/// Damped modes of a model: statics, linearisation and eigen-analysis.
pub fn modes_of(model: &Model, opts: &LinearOptions) -> anyhow::Result<(Linearised, Vec<Mode>)> {
    let l = linearise_model(model, opts)?;
    let modes = damped_modes(&l.model, &l.lin)?;
    Ok((l, modes))
}

fn side_label(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// The base name of a mode dominated by `dof` (see the module docs).
pub fn dof_mode_name(model: &Model, dof: usize) -> String {
    let d = &model.dofs[dof];
    let body = &model.bodies[d.body];
    match body.role {
        BodyRole::Cabin => match d.kind {
            DofKind::Heave => "cabin bounce".into(),
            DofKind::Pitch => "cabin pitch".into(),
            DofKind::Roll => "cabin roll".into(),
        },
        BodyRole::Sprung => {
            let several = model
                .bodies
                .iter()
                .filter(|b| b.role == BodyRole::Sprung)
                .count()
                > 1;
            match (d.kind, several) {
                (DofKind::Heave, false) => "body bounce".into(),
                (DofKind::Pitch, false) => "pitch".into(),
                (DofKind::Roll, false) => "roll".into(),
                (DofKind::Heave, true) => format!("{} bounce", body.name),
                (k, true) => format!("{} {}", body.name, k.label()),
            }
        }
        BodyRole::Unsprung => {
            let mine: Vec<_> = model
                .tyres
                .iter()
                .filter(|t| t.wheel.body == Some(d.body))
                .collect();
            let Some(t) = mine.first() else {
                return format!(
                    "{} {}",
                    body.name,
                    if d.kind == DofKind::Heave {
                        "hop"
                    } else {
                        d.kind.label()
                    }
                );
            };
            let axle = if t.axle.is_empty() || t.axle == "axle" {
                String::new()
            } else {
                format!("{} ", t.axle)
            };
            let axle_sides: Vec<Side> = model
                .tyres
                .iter()
                .filter(|o| o.axle == t.axle)
                .map(|o| o.side)
                .collect();
            let two_sided = axle_sides.contains(&Side::Left) && axle_sides.contains(&Side::Right);
            let my_sides: Vec<Side> = mine.iter().map(|o| o.side).collect();
            let one_side = my_sides.iter().all(|s| *s == my_sides[0]);
            let side = if two_sided && one_side {
                format!("{} ", side_label(my_sides[0]))
            } else {
                String::new()
            };
            match d.kind {
                DofKind::Heave => format!("{axle}{side}wheel hop"),
                k => format!("{axle}{side}axle {}", k.label()),
            }
        }
        BodyRole::Pavement => {
            let several = model
                .bodies
                .iter()
                .filter(|b| b.role == BodyRole::Pavement)
                .count()
                > 1;
            if several {
                format!("pavement {}", body.name)
            } else {
                "pavement".into()
            }
        }
    }
}

/// For a wheel-hop mode of an axle with wheels on both sides: when both
/// sides move (the smaller kinetic energy at least a quarter of the larger),
/// the mode is not one wheel's: `(in phase)` or `(anti-phase)` by the relative
/// phase of the two sides' wheel heave.
fn axle_phase_suffix(model: &Model, mode: &Mode) -> Option<&'static str> {
    let d = &model.dofs[mode.dominant_dof];
    let body = &model.bodies[d.body];
    if body.role != BodyRole::Unsprung || d.kind != DofKind::Heave {
        return None;
    }
    let axle = &model
        .tyres
        .iter()
        .find(|t| t.wheel.body == Some(d.body))?
        .axle;
    let side_wheel = |side: Side| -> Option<(f64, Complex<f64>)> {
        // the most active wheel heave of that side on this axle
        model
            .tyres
            .iter()
            .filter(|t| &t.axle == axle && t.side == side)
            .filter_map(|t| t.wheel.body)
            .map(|b| {
                let h = model.bodies[b].heave;
                (
                    model.dofs[h].inertia * mode.vector[h].norm_sqr(),
                    mode.vector[h],
                )
            })
            .max_by(|a, b| a.0.total_cmp(&b.0))
    };
    let (el, zl) = side_wheel(Side::Left)?;
    let (er, zr) = side_wheel(Side::Right)?;
    if el.min(er) < 0.25 * el.max(er) {
        return None;
    }
    let cos = (zl * zr.conj()).re;
    Some(if cos >= 0.0 { "in phase" } else { "anti-phase" })
}

fn name_modes(model: &Model, modes: &mut [Mode]) {
    let mut seen: Vec<(String, usize)> = Vec::new();
    for m in modes.iter_mut() {
        let base = match axle_phase_suffix(model, m) {
            Some(sfx) => {
                let d = &model.dofs[m.dominant_dof];
                let axle = &model
                    .tyres
                    .iter()
                    .find(|t| t.wheel.body == Some(d.body))
                    .map(|t| t.axle.clone())
                    .unwrap_or_default();
                let axle = if axle.is_empty() || axle == "axle" {
                    String::new()
                } else {
                    format!("{axle} ")
                };
                format!("{axle}wheel hop ({sfx})")
            }
            None => dof_mode_name(model, m.dominant_dof),
        };
        // A real eigenvalue decays without oscillating: not a bounce or a
        // hop in the usual sense, and named so.
        let base = if m.eigenvalue_im == 0.0 {
            format!("{base} (overdamped)")
        } else {
            base
        };
        let count = match seen.iter_mut().find(|(n, _)| *n == base) {
            Some((_, c)) => {
                *c += 1;
                *c
            }
            None => {
                seen.push((base.clone(), 1));
                1
            }
        };
        m.name = if count == 1 {
            base
        } else {
            format!("{base} {count}")
        };
    }
}

/// Residual of the quadratic eigenproblem, `‖(λ²M + λC + K) φ‖ / ((|λ|²‖M‖ + |λ|‖C‖ + ‖K‖) ‖φ‖)`.
pub fn quadratic_residual(lin: &LinearModel, mode: &Mode) -> f64 {
    let lam = mode.eigenvalue();
    let n = lin.m.nrows();
    let c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
    let p = c(&lin.m) * (lam * lam) + c(&lin.c) * lam + c(&lin.k);
    let phi = DVector::from_vec(mode.vector.clone());
    let r = (&p * &phi).norm();
    let denom =
        (lam.norm_sqr() * lin.m.norm() + lam.norm() * lin.c.norm() + lin.k.norm()) * phi.norm();
    let _ = n;
    if denom > 0.0 { r / denom } else { r }
}

/// Road-friendliness result for one axle (EU Directive 96/53/EC, Annex II).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxleFriendliness {
    pub axle: String,
    /// The sprung-body mode assigned to this axle ([`axle_bounce_mode`]).
    pub mode: String,
    /// The share of that mode's strain energy in this axle's suspension
    /// springs bouncing together (see [`axle_bounce_mode`]), 0–1; None
    /// when no mode was found or the axle has no suspension spring.
    pub bounce_energy_share: Option<f64>,
    /// Damped bounce frequency Im λ / 2π (what the Annex III drop test
    /// measures; the one checked against 2.0 Hz), Hz. (A [`Mode`]'s
    /// `frequency_hz` is the undamped natural one: `natural_frequency_hz`
    /// here.)
    pub damped_frequency_hz: f64,
    /// Undamped natural frequency of the same mode, Hz.
    pub natural_frequency_hz: f64,
    /// Damping ratio with the dampers in place.
    pub damping_ratio: f64,
    /// Damping ratio of the same mode with the suspension dampers removed
    /// (None when that mode cannot be found).
    pub damping_ratio_without_dampers: Option<f64>,
    pub pass: bool,
    /// Why it fails (empty when it passes).
    pub reasons: Vec<String>,
}

/// Limit on the bounce frequency, Hz.
pub const RF_MAX_FREQUENCY_HZ: f64 = 2.0;
/// Lower limit on the mean damping ratio.
pub const RF_MIN_DAMPING_RATIO: f64 = 0.20;
/// Largest share of that damping left with the dampers removed.
pub const RF_MAX_UNDAMPED_SHARE: f64 = 0.5;

/// The suspension of `axle`: every spring between a sprung body and an
/// unsprung body that carries a tyre of that axle, as (sprung end, wheel
/// end, weight), the weight its tangent stiffness at the equilibrium (N/m).
/// Without such springs, the dampers there (weight 1); without those, the
/// first sprung body's CG against the ground (weight 1). The flag says
/// whether they are springs.
fn axle_suspension(l: &Linearised, axle: &str) -> (Vec<(Attach, Option<Attach>, f64)>, bool) {
    let model = &l.model;
    let wheels: Vec<usize> = model
        .tyres
        .iter()
        .filter(|t| t.axle == axle)
        .filter_map(|t| t.wheel.body)
        .collect();
    let is_sprung = |a: &Attach| {
        a.body
            .is_some_and(|b| model.bodies[b].role == BodyRole::Sprung)
    };
    let is_wheel = |a: &Attach| a.body.is_some_and(|b| wheels.contains(&b));
    // (sprung end, wheel end) of an element between the two, either way up.
    let ends = |u: &Attach, w: &Attach| {
        if is_sprung(u) && is_wheel(w) {
            Some((*u, *w))
        } else if is_sprung(w) && is_wheel(u) {
            Some((*w, *u))
        } else {
            None
        }
    };
    let springs: Vec<(Attach, Option<Attach>, f64)> = model
        .springs
        .iter()
        .filter_map(|s| {
            let (top, wheel) = ends(&s.upper, &s.lower)?;
            let extension = s.upper.value(&l.equilibrium.q) - s.lower.value(&l.equilibrium.q);
            Some((top, Some(wheel), s.law.tangent(extension)))
        })
        .collect();
    if springs.iter().any(|&(_, _, k)| k > 0.0) {
        return (springs, true);
    }
    let dampers: Vec<(Attach, Option<Attach>, f64)> = model
        .dampers
        .iter()
        .filter_map(|d| ends(&d.upper, &d.lower).map(|(top, wheel)| (top, Some(wheel), 1.0)))
        .collect();
    if !dampers.is_empty() {
        return (dampers, false);
    }
    let centre = model
        .bodies
        .iter()
        .position(|b| b.role == BodyRole::Sprung)
        .map(|b| {
            let p = model.bodies[b].position_m;
            (Attach::on(&model.bodies, b, p[0], p[1]), None, 1.0)
        });
    (centre.into_iter().collect(), false)
}

fn attach_value(a: &Attach, phi: &[Complex<f64>]) -> Complex<f64> {
    a.terms().iter().map(|&(i, c)| phi[i] * c).sum()
}

/// How much of a mode is the bounce of `axle`'s suspension: the strain
/// energy of the axle's springs moving together, `K_axle |d̄|²`, over the
/// mode's strain energy `Re(φᴴ K φ)`, with `d̄` the stiffness-weighted mean
/// of the springs' deflections (sprung end minus wheel end) and `K_axle`
/// their total stiffness. In [0, 1]: 1 when all the mode's strain is in
/// that suspension; 0 for a roll mode of a symmetric axle (its sides
/// deflect against each other), whatever its amplitude. (For the fallbacks
/// of [`axle_suspension`], a score to compare modes by, not a share.)
fn axle_bounce_share(
    lin: &LinearModel,
    suspension: &[(Attach, Option<Attach>, f64)],
    mode: &Mode,
) -> f64 {
    let phi = &mode.vector;
    let total_k: f64 = suspension.iter().map(|&(_, _, k)| k).sum();
    if suspension.is_empty() || total_k <= 0.0 {
        return 0.0;
    }
    let mean = suspension
        .iter()
        .map(|(top, wheel, k)| {
            let below = wheel.map_or(Complex::new(0.0, 0.0), |w| attach_value(&w, phi));
            (attach_value(top, phi) - below) * *k
        })
        .sum::<Complex<f64>>()
        / total_k;
    let v = DVector::from_vec(phi.clone());
    let strain = (v.adjoint() * lin.k.map(|x| Complex::new(x, 0.0)) * &v)[(0, 0)].re;
    if strain > 0.0 {
        total_k * mean.norm_sqr() / strain
    } else {
        0.0
    }
}

/// The sprung-body mode that belongs to `axle`, and its
/// [`axle_bounce_share`] (None when the axle has no suspension spring to
/// measure it by): among the modes dominated by a sprung-body DOF
/// (`body bounce`, `pitch`, `roll`), the one in which that axle's
/// suspension bounces most. On a rigid body over two axles the body's two
/// vertical modes (named `body bounce` and `pitch` after their dominant
/// DOF) are each mostly one axle's: the softer-sprung end's in the lower
/// one (truck-half: the rear axle's in `pitch`, the front's in `body
/// bounce`). If no mode is sprung-dominated, cabin-dominated modes are
/// considered too.
pub fn axle_bounce_mode<'a>(
    l: &Linearised,
    modes: &'a [Mode],
    axle: &str,
) -> Option<(&'a Mode, Option<f64>)> {
    let model = &l.model;
    let (suspension, springs) = axle_suspension(l, axle);
    let role = |m: &Mode| model.bodies[model.dofs[m.dominant_dof].body].role;
    // An oscillating mode first: a heavily damped suspension also has
    // real (overdamped) roots dominated by the body, which are no bounce.
    let pick = |roles: &[BodyRole], oscillating: bool| {
        modes
            .iter()
            .filter(|m| roles.contains(&role(m)) && (m.eigenvalue_im > 0.0) == oscillating)
            .map(|m| (m, axle_bounce_share(&l.lin, &suspension, m)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    };
    let (sprung, with_cabin) = (
        &[BodyRole::Sprung][..],
        &[BodyRole::Sprung, BodyRole::Cabin][..],
    );
    pick(sprung, true)
        .or_else(|| pick(with_cabin, true))
        .or_else(|| pick(sprung, false))
        .or_else(|| pick(with_cabin, false))
        .map(|(m, share)| (m, springs.then_some(share)))
}

/// The road-friendliness check of EU Directive 96/53/EC Annex II, per axle
/// (axles in tyre order): bounce frequency ≤ 2.0 Hz (the damped frequency of
/// the axle's sprung-body mode, see [`axle_bounce_mode`]), damping ratio
/// ≥ 20 % of critical, and with the suspension dampers removed
/// (`DamperRole::Suspension`) the damping ratio of the same mode at most 50 %
/// of that.
pub fn road_friendliness(
    model: &Model,
    opts: &LinearOptions,
) -> anyhow::Result<Vec<AxleFriendliness>> {
    let (l, modes) = modes_of(model, opts)?;
    let mut bare = model.clone();
    bare.dampers.retain(|d| d.role != DamperRole::Suspension);
    let (lb, modes_b) =
        modes_of(&bare, opts).context("model with the suspension dampers removed")?;
    let mut axles: Vec<String> = Vec::new();
    for t in &l.model.tyres {
        if !axles.contains(&t.axle) {
            axles.push(t.axle.clone());
        }
    }
    let mut out = Vec::new();
    for axle in axles {
        let Some((m, share)) = axle_bounce_mode(&l, &modes, &axle) else {
            out.push(AxleFriendliness {
                axle,
                mode: String::new(),
                bounce_energy_share: None,
                damped_frequency_hz: f64::NAN,
                natural_frequency_hz: f64::NAN,
                damping_ratio: f64::NAN,
                damping_ratio_without_dampers: None,
                pass: false,
                reasons: vec!["no sprung-body bounce mode found".into()],
            });
            continue;
        };
        let mb = axle_bounce_mode(&lb, &modes_b, &axle);
        let zeta0 = mb.map(|(x, _)| x.damping_ratio);

        let mut reasons = Vec::new();
        if m.eigenvalue_im == 0.0 {
            reasons.push(
                "the body's bounce is overdamped: it does not oscillate, so there is no bounce frequency to check"
                    .into(),
            );
        }
        if m.damped_frequency_hz > RF_MAX_FREQUENCY_HZ {
            reasons.push(format!(
                "bounce frequency {:.2} Hz is above {:.1} Hz",
                m.damped_frequency_hz, RF_MAX_FREQUENCY_HZ
            ));
        }
        if m.damping_ratio < RF_MIN_DAMPING_RATIO {
            reasons.push(format!(
                "damping ratio {:.1} % is below {:.0} % of critical",
                100.0 * m.damping_ratio,
                100.0 * RF_MIN_DAMPING_RATIO
            ));
        }
        match zeta0 {
            // (With no damping at all both are round-off: the ratio's own
            // check above already fails.)
            Some(z0) if z0 > RF_MAX_UNDAMPED_SHARE * m.damping_ratio + 1e-9 => reasons.push(format!(
                "with the dampers removed the damping ratio is {:.1} %, more than {:.0} % of {:.1} %",
                100.0 * z0,
                100.0 * RF_MAX_UNDAMPED_SHARE,
                100.0 * m.damping_ratio
            )),
            Some(_) => {}
            None => reasons.push("no bounce mode found with the dampers removed".into()),
        }
        out.push(AxleFriendliness {
            axle,
            mode: m.name.clone(),
            bounce_energy_share: share,
            damped_frequency_hz: m.damped_frequency_hz,
            natural_frequency_hz: m.frequency_hz,
            damping_ratio: m.damping_ratio,
            damping_ratio_without_dampers: zeta0,
            pass: reasons.is_empty(),
            reasons,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::test_models::quarter_car;

    #[test]
    fn damped_modes_satisfy_quadratic_eigenproblem() {
        let l = linearise_model(
            &quarter_car(400.0, 50.0, 20_000.0, 1500.0, 200_000.0, 200.0),
            &LinearOptions::default(),
        )
        .unwrap();
        let modes = damped_modes(&l.model, &l.lin).unwrap();
        assert_eq!(modes.len(), 2);
        for m in &modes {
            let r = quadratic_residual(&l.lin, m);
            assert!(r < 1e-12, "{}: residual {r}", m.name);
            assert!(m.damping_ratio > 0.0 && m.damping_ratio < 1.0);
        }
    }

    #[test]
    fn overdamped_modes_are_real() {
        // a heavily damped SDOF-like body: c > 2 sqrt(k m) on the suspension
        let l = linearise_model(
            &quarter_car(400.0, 50.0, 20_000.0, 40_000.0, 200_000.0, 0.0),
            &LinearOptions::default(),
        )
        .unwrap();
        let modes = damped_modes(&l.model, &l.lin).unwrap();
        assert!(
            modes
                .iter()
                .any(|m| m.eigenvalue_im == 0.0 && (m.damping_ratio - 1.0).abs() < 1e-12)
        );
        for m in &modes {
            assert!(quadratic_residual(&l.lin, m) < 1e-10, "{}", m.name);
        }
    }

    /// A heavily damped suspension has real roots dominated by the body
    /// (named overdamped); the road-friendliness check takes the mode
    /// that oscillates — here body and wheel together on the tyre, far
    /// above 2 Hz — and fails it, not the overdamped root.
    #[test]
    fn road_friendliness_checks_the_oscillating_bounce() {
        // c = 12 kN s/m on 400 kg / 20 kN/m: twice critical for the body alone.
        let m = quarter_car(400.0, 50.0, 20_000.0, 12_000.0, 200_000.0, 0.0);
        let (_, modes) = modes_of(&m, &LinearOptions::default()).unwrap();
        assert!(
            modes.iter().any(|m| m.name == "body bounce (overdamped)"),
            "{:?}",
            modes.iter().map(|m| &m.name).collect::<Vec<_>>()
        );
        let rf = road_friendliness(&m, &LinearOptions::default()).unwrap();
        assert_eq!(rf.len(), 1);
        assert_eq!(rf[0].mode, "body bounce");
        assert!(rf[0].damped_frequency_hz > 2.0, "{:?}", rf[0]);
        assert!(!rf[0].pass);
        // No damping at all: one reason, the damping ratio's.
        let bare = quarter_car(400.0, 50.0, 20_000.0, 0.0, 200_000.0, 0.0);
        let rf = road_friendliness(&bare, &LinearOptions::default()).unwrap();
        assert!(!rf[0].pass);
        assert_eq!(rf[0].reasons.len(), 1, "{:?}", rf[0].reasons);
        assert!(
            rf[0].reasons[0].contains("below 20 %"),
            "{:?}",
            rf[0].reasons
        );
    }

    #[test]
    fn linearisation_choice_changes_damping() {
        let mut m = quarter_car(400.0, 50.0, 20_000.0, 0.0, 200_000.0, 0.0);
        m.dampers[0].law = DamperLaw::Asymmetric {
            compression_nspm: 500.0,
            extension_nspm: 2500.0,
        };
        let z = |lz: Linearisation| {
            let (_, modes) = modes_of(
                &m,
                &LinearOptions {
                    linearisation: lz,
                    damper_speed_mps: 0.1,
                },
            )
            .unwrap();
            modes[0].damping_ratio
        };
        let (zc, zm, ze) = (
            z(Linearisation::Compression),
            z(Linearisation::Mean),
            z(Linearisation::Extension),
        );
        assert!(zc < zm && zm < ze, "{zc} {zm} {ze}");
        assert_eq!(
            "rebound".parse::<Linearisation>(),
            Ok(Linearisation::Extension)
        );
        assert!("soft".parse::<Linearisation>().is_err());
    }
}
