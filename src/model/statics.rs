//! Static equilibrium: the vehicle's own on a level road, and where a run
//! starts, at rest on the road.
//!
//! Newton's method on the static forces (springs, tyres in contact, gravity),
//! with the nonlinear elements: bump/rebound stops get their engagement
//! points from the static position, and air springs take the rate that
//! belongs to the static load they carry (a fixed point: the load depends on
//! the rates only through the statics of an indeterminate vehicle).

use nalgebra::{DMatrix, DVector};

use super::eval::TyreInput;
use super::{BodyRole, Model, SpringLaw};

#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// Static displacements (m, rad) of every DOF.
    pub q: Vec<f64>,
    /// Static tyre loads (N), in tyre order: the vehicle's own, on a level
    /// road (see [`at_rest_on`]).
    pub tyre_loads_n: Vec<f64>,
    /// Tyre loads (N) at `q` on the road's heights there: the same as
    /// `tyre_loads_n` unless the vehicle stands on more tyres than its
    /// bodies can level (a rigid body on four wheels whose tracks differ
    /// at the start is warped by the road).
    pub start_tyre_loads_n: Vec<f64>,
    /// Static spring tensions (N), in spring order.
    pub spring_tensions_n: Vec<f64>,
    /// Largest remaining generalised force, N (or N m).
    pub residual: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StaticsError {
    #[error(
        "no static equilibrium: the stiffness matrix is singular (a body is not held by any spring or tyre: {0})"
    )]
    Singular(String),
    #[error(
        "no static equilibrium: tyre `{0}` carries no load at rest (the vehicle would lift off)"
    )]
    TyreUnloaded(String),
    #[error(
        "static equilibrium did not converge after {0} iterations (residual {1:.3e} N): is a spring or tyre far too soft, or far too stiff, for the weight it carries?"
    )]
    NoConvergence(usize, f64),
    #[error("no static equilibrium: {0}")]
    TyrePulls(String),
}

/// Static forces and tangent stiffness at `q` (tyres in `contact` only).
fn forces(
    model: &Model,
    q: &[f64],
    inputs: &[TyreInput],
    contact: &[bool],
) -> (DVector<f64>, DMatrix<f64>) {
    let n = model.n_dofs();
    let mut f = DVector::zeros(n);
    let mut k = DMatrix::zeros(n, n);
    for b in &model.bodies {
        f[b.heave] -= b.mass_kg * model.gravity_mps2;
    }
    let add = |a: &super::Attach,
               b: Option<&super::Attach>,
               force_on_a: f64,
               stiff: f64,
               f: &mut DVector<f64>,
               k: &mut DMatrix<f64>| {
        // element with relative coordinate r = u_a - u_b and force on a = force_on_a
        let mut terms: Vec<(usize, f64)> = a.terms().to_vec();
        if let Some(b) = b {
            terms.extend(b.terms().iter().map(|&(i, c)| (i, -c)));
        }
        for &(i, ci) in &terms {
            f[i] += ci * force_on_a;
            for &(j, cj) in &terms {
                k[(i, j)] += ci * cj * stiff;
            }
        }
    };
    for s in &model.springs {
        let d = s.upper.value(q) - s.lower.value(q);
        add(
            &s.upper,
            Some(&s.lower),
            -s.law.tension(d),
            s.law.tangent(d),
            &mut f,
            &mut k,
        );
    }
    for (i, t) in model.tyres.iter().enumerate() {
        if !contact[i] {
            continue;
        }
        let zs = t.pavement.as_ref().map_or(0.0, |p| p.value(q));
        let comp = zs + inputs[i].height_m - t.wheel.value(q);
        // force on the wheel = k (zs + h - zw): relative coordinate wheel - surface
        add(
            &t.wheel,
            t.pavement.as_ref(),
            t.stiffness_npm * comp,
            t.stiffness_npm,
            &mut f,
            &mut k,
        );
    }
    (f, k)
}

fn newton(
    model: &Model,
    q0: &[f64],
    inputs: &[TyreInput],
) -> Result<(Vec<f64>, f64), StaticsError> {
    let n = model.n_dofs();
    let mut q = DVector::from_column_slice(q0);
    let mut contact = vec![true; model.tyres.len()];
    let scale = model.vehicle_mass_kg() * model.gravity_mps2;
    for it in 0..100 {
        let (f, k) = forces(model, q.as_slice(), inputs, &contact);
        let res = f.amax();
        if res <= 1e-9 * scale.max(1.0) && it > 0 {
            return Ok((q.as_slice().to_vec(), res));
        }
        let lu = k.clone().lu();
        let dq = lu.solve(&f).ok_or_else(|| {
            let free: Vec<String> = (0..n)
                .filter(|&i| k.row(i).amax() == 0.0)
                .map(|i| model.dofs[i].name.clone())
                .collect();
            StaticsError::Singular(if free.is_empty() {
                "check the attachments".into()
            } else {
                free.join(", ")
            })
        })?;
        q += dq; // K is dF/d(-q): F(q + dq) ≈ F - K dq = 0
        // Tyres that would pull are out of contact.
        for (i, t) in model.tyres.iter().enumerate() {
            let zs = t.pavement.as_ref().map_or(0.0, |p| p.value(q.as_slice()));
            contact[i] = zs + inputs[i].height_m - t.wheel.value(q.as_slice()) > 0.0;
        }
        if n == 0 {
            break;
        }
    }
    let (f, _) = forces(model, q.as_slice(), inputs, &contact);
    Err(tyres_that_pull(model, q0, inputs).map_or(
        StaticsError::NoConvergence(100, f.amax()),
        StaticsError::TyrePulls,
    ))
}

/// Why Newton's iteration found no equilibrium when it is a matter of
/// geometry: the tyres that would have to pull the vehicle down to hold it
/// (the linear solution from `q0` with every tyre on the road), and where
/// the vehicle's centre of gravity lies against its tyres' footprint.
fn tyres_that_pull(model: &Model, q0: &[f64], inputs: &[TyreInput]) -> Option<String> {
    let contact = vec![true; model.tyres.len()];
    let (f, k) = forces(model, q0, inputs, &contact);
    let q = DVector::from_column_slice(q0) + k.lu().solve(&f)?;
    let pulling: Vec<String> = model
        .tyres
        .iter()
        .enumerate()
        .filter_map(|(i, t)| {
            let zs = t.pavement.as_ref().map_or(0.0, |p| p.value(q.as_slice()));
            let load = t.stiffness_npm * (zs + inputs[i].height_m - t.wheel.value(q.as_slice()));
            (load < 0.0).then(|| format!("`{}` ({:.3} kN)", t.name, load / 1e3))
        })
        .collect();
    if pulling.is_empty() {
        return None;
    }
    let bodies = model.bodies.iter().filter(|b| b.role != BodyRole::Pavement);
    let mass: f64 = bodies.clone().map(|b| b.mass_kg).sum();
    let cg = |axis: usize| {
        bodies
            .clone()
            .map(|b| b.mass_kg * b.position_m[axis])
            .sum::<f64>()
            / mass
    };
    let span = |of: fn(&super::Attach) -> f64| {
        let v = model.tyres.iter().map(|t| of(&t.wheel));
        (
            v.clone().fold(f64::INFINITY, f64::min),
            v.fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let ((x_lo, x_hi), (y_lo, y_hi)) = (span(|a| a.x_m), span(|a| a.y_m));
    let (x, y) = (cg(0), cg(1));
    // Rounded for the message (a centre of gravity at 1e-17 m is at 0).
    let r = |v: f64| (v * 1e3).round() / 1e3 + 0.0;
    let outside = x < x_lo || x > x_hi || ((y_hi - y_lo) > 0.0 && (y < y_lo || y > y_hi));
    let why = if outside && y_hi > y_lo {
        format!(
            "the vehicle's centre of gravity (x = {} m, y = {} m, {mass:.0} kg) lies outside its tyres' footprint (x {} to {} m, y {} to {} m)",
            r(x),
            r(y),
            r(x_lo),
            r(x_hi),
            r(y_lo),
            r(y_hi)
        )
    } else if outside {
        format!(
            "the vehicle's centre of gravity (x = {} m, {mass:.0} kg) lies outside its axles (x {} to {} m)",
            r(x),
            r(x_lo),
            r(x_hi)
        )
    } else {
        "its bodies' positions, springs and tyres do not let every tyre carry load".to_string()
    };
    Some(format!(
        "tyre{} {} would have to pull the vehicle down to hold it level: {why}; check the bodies' and wheels' x_m and y_m",
        if pulling.len() > 1 { "s" } else { "" },
        pulling.join(", ")
    ))
}

/// Find the static equilibrium of `model` on the road heights `inputs`,
/// resolving stops and air springs in place. Returns the equilibrium.
pub fn equilibrium(model: &mut Model, inputs: &[TyreInput]) -> Result<Equilibrium, StaticsError> {
    let n = model.n_dofs();
    // Stops disengaged while their positions are unknown.
    for s in &mut model.springs {
        if let SpringLaw::Stops {
            bump_at_m,
            rebound_at_m,
            ..
        } = &mut s.law
        {
            *bump_at_m = f64::NEG_INFINITY;
            *rebound_at_m = f64::INFINITY;
        }
        if let SpringLaw::Air {
            rate_by_load,
            stiffness_npm,
        } = &mut s.law
        {
            *stiffness_npm = interpolate(rate_by_load, rate_by_load[0].0);
        }
    }
    let mut q = vec![0.0; n];
    // Air springs: fixed point on the static load.
    for _ in 0..50 {
        let (qs, _) = newton(model, &q, inputs)?;
        q = qs;
        let mut change: f64 = 0.0;
        for s in &mut model.springs {
            let d = s.upper.value(&q) - s.lower.value(&q);
            if let SpringLaw::Air {
                rate_by_load,
                stiffness_npm,
            } = &mut s.law
            {
                let load = -(*stiffness_npm * d); // compression carries load
                let k_new = interpolate(rate_by_load, load);
                change = change.max((k_new - *stiffness_npm).abs() / k_new);
                *stiffness_npm = k_new;
            }
        }
        if change < 1e-12 {
            break;
        }
    }
    for s in &mut model.springs {
        let d = s.upper.value(&q) - s.lower.value(&q);
        if let SpringLaw::Stops {
            bump_clearance_m,
            rebound_clearance_m,
            bump_at_m,
            rebound_at_m,
            ..
        } = &mut s.law
        {
            *bump_at_m = d - *bump_clearance_m;
            *rebound_at_m = d + *rebound_clearance_m;
        }
    }
    settle(model, &q, inputs)
}

/// The vehicle at rest on the road heights `inputs` under its tyres, with
/// the stops and air springs as [`equilibrium`] resolved them on a level
/// road (`level`, whose tyre loads stay the static loads: a run's dynamic
/// forces, DLC and damage are measured from them). For a vehicle whose
/// bodies can level themselves on its tyres (a quarter or half car) the
/// start only shifts, and its loads are the level ones; a rigid body on
/// four wheels over tracks that differ at the start is warped by the road,
/// and its start loads differ by the warp.
pub fn at_rest_on(
    model: &Model,
    level: &Equilibrium,
    inputs: &[TyreInput],
) -> Result<Equilibrium, StaticsError> {
    let start = settle(model, &level.q, inputs)?;
    Ok(Equilibrium {
        tyre_loads_n: level.tyre_loads_n.clone(),
        ..start
    })
}

/// Newton from `q` to rest on `inputs`, with the model's laws as they are.
fn settle(model: &Model, q: &[f64], inputs: &[TyreInput]) -> Result<Equilibrium, StaticsError> {
    let (q, residual) = newton(model, q, inputs)?;
    let mut tyre_loads_n = Vec::new();
    for (i, t) in model.tyres.iter().enumerate() {
        let zs = t.pavement.as_ref().map_or(0.0, |p| p.value(&q));
        let load = t.stiffness_npm * (zs + inputs[i].height_m - t.wheel.value(&q));
        if load <= 0.0 {
            return Err(StaticsError::TyreUnloaded(t.name.clone()));
        }
        tyre_loads_n.push(load);
    }
    let spring_tensions_n = model
        .springs
        .iter()
        .map(|s| s.law.tension(s.upper.value(&q) - s.lower.value(&q)))
        .collect();
    Ok(Equilibrium {
        q,
        start_tyre_loads_n: tyre_loads_n.clone(),
        tyre_loads_n,
        spring_tensions_n,
        residual,
    })
}

/// Piecewise-linear interpolation in (x, y) points sorted by x, held at the ends.
pub fn interpolate(points: &[(f64, f64)], x: f64) -> f64 {
    if points.len() == 1 || x <= points[0].0 {
        return points[0].1;
    }
    for w in points.windows(2) {
        if x <= w[1].0 {
            let t = (x - w[0].0) / (w[1].0 - w[0].0);
            return w[0].1 + t * (w[1].1 - w[0].1);
        }
    }
    points[points.len() - 1].1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::test_models::quarter_car;

    #[test]
    fn quarter_car_static_deflections_match_closed_form() {
        let mut m = quarter_car(400.0, 50.0, 20000.0, 1500.0, 200000.0, 0.0);
        let eq = equilibrium(&mut m, &[TyreInput::default()]).unwrap();
        let g = 9.81;
        let zu = -(450.0 * g) / 200000.0;
        let zs = zu - 400.0 * g / 20000.0;
        assert!((eq.q[1] - zu).abs() < 1e-12);
        assert!((eq.q[0] - zs).abs() < 1e-12);
        assert!((eq.tyre_loads_n[0] - 450.0 * g).abs() < 1e-9);
    }

    #[test]
    fn air_spring_takes_the_rate_of_its_load() {
        let mut m = quarter_car(2000.0, 400.0, 1.0, 1500.0, 1e6, 0.0);
        let table = vec![(1000.0 * 9.81, 100_000.0), (3000.0 * 9.81, 200_000.0)];
        m.springs[0].law = SpringLaw::Air {
            rate_by_load: table,
            stiffness_npm: 0.0,
        };
        equilibrium(&mut m, &[TyreInput::default()]).unwrap();
        match m.springs[0].law {
            SpringLaw::Air { stiffness_npm, .. } => {
                assert!((stiffness_npm - 150_000.0).abs() < 1e-6, "{stiffness_npm}")
            }
            _ => unreachable!(),
        }
    }
}
