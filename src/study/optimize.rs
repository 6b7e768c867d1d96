//! A bounded Nelder–Mead simplex minimiser.
//!
//! Variables are scaled to the unit box; every trial point is projected onto
//! the box (clamped), so minima on a bound are reached. Standard coefficients
//! (reflection 1, expansion 2, contraction 0.5, shrink 0.5). Stops when the
//! spread of the simplex values is below `f_tolerance·(1 + |f_best|)` and the
//! simplex diameter (unit-box scale) below `x_tolerance`, or after
//! `max_evaluations` function evaluations. Deterministic. A trial point
//! that was evaluated before (clamping sends several trials to the same
//! corner of the box) reuses its value: each evaluation is a simulation.

use serde::{Deserialize, Serialize};

/// Options of the minimiser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NelderMeadOptions {
    pub max_evaluations: usize,
    /// Relative tolerance on the function values of the simplex.
    pub f_tolerance: f64,
    /// Tolerance on the simplex diameter in unit-box coordinates.
    pub x_tolerance: f64,
    /// Initial step in unit-box coordinates.
    pub initial_step: f64,
}

impl Default for NelderMeadOptions {
    fn default() -> Self {
        Self {
            max_evaluations: 1000,
            f_tolerance: 1e-10,
            x_tolerance: 1e-8,
            initial_step: 0.2,
        }
    }
}

/// One function evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub x: Vec<f64>,
    /// None when the evaluation failed (treated as +infinity).
    pub f: Option<f64>,
    pub error: Option<String>,
}

/// Result of a minimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Minimum {
    pub x: Vec<f64>,
    pub f: f64,
    pub evaluations: usize,
    pub iterations: usize,
    pub converged: bool,
    /// Trial points that had been evaluated before, answered from those
    /// evaluations (not counted in `evaluations`, not repeated in `path`).
    #[serde(default)]
    pub reused: usize,
    /// Every evaluation in order.
    pub path: Vec<Evaluation>,
}

/// Minimises `f` over the box `bounds` from `start` (clamped into the box).
/// `f` may fail: a failed point counts as +infinity and is kept in the path.
pub fn nelder_mead(
    f: &mut dyn FnMut(&[f64]) -> Result<f64, String>,
    start: &[f64],
    bounds: &[(f64, f64)],
    options: NelderMeadOptions,
) -> Result<Minimum, String> {
    let n = start.len();
    if n == 0 || bounds.len() != n {
        return Err(format!("{} start values for {} bounds", n, bounds.len()));
    }
    for (i, (lo, hi)) in bounds.iter().enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(format!(
                "bounds of variable {i} are not a finite interval: [{lo}, {hi}]"
            ));
        }
    }
    let to_x = |u: &[f64]| -> Vec<f64> {
        u.iter()
            .zip(bounds)
            .map(|(u, (lo, hi))| lo + u * (hi - lo))
            .collect()
    };
    let clamp = |u: &mut Vec<f64>| u.iter_mut().for_each(|v| *v = v.clamp(0.0, 1.0));
    let mut path = Vec::new();
    let mut evals = 0usize;
    // The unit-box points evaluated so far and their values.
    let mut known: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut reused = 0usize;
    let mut eval = |u: &[f64], path: &mut Vec<Evaluation>, evals: &mut usize| -> f64 {
        if let Some((_, v)) = known.iter().find(|(k, _)| k.as_slice() == u) {
            reused += 1;
            return *v;
        }
        let x = to_x(u);
        *evals += 1;
        let v = match f(&x) {
            Ok(v) if v.is_finite() => {
                path.push(Evaluation {
                    x,
                    f: Some(v),
                    error: None,
                });
                v
            }
            Ok(v) => {
                path.push(Evaluation {
                    x,
                    f: None,
                    error: Some(format!("objective is {v}")),
                });
                f64::INFINITY
            }
            Err(e) => {
                path.push(Evaluation {
                    x,
                    f: None,
                    error: Some(e),
                });
                f64::INFINITY
            }
        };
        known.push((u.to_vec(), v));
        v
    };
    let mut u0: Vec<f64> = start
        .iter()
        .zip(bounds)
        .map(|(x, (lo, hi))| (x - lo) / (hi - lo))
        .collect();
    clamp(&mut u0);
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let f0 = eval(&u0, &mut path, &mut evals);
    simplex.push((u0.clone(), f0));
    for i in 0..n {
        let mut u = u0.clone();
        u[i] = if u0[i] + options.initial_step <= 1.0 {
            u0[i] + options.initial_step
        } else {
            u0[i] - options.initial_step
        };
        let fu = eval(&u, &mut path, &mut evals);
        simplex.push((u, fu));
    }
    let mut iterations = 0;
    let mut converged = false;
    let order = |s: &mut Vec<(Vec<f64>, f64)>| s.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Reused points cost no evaluation, so the iterations have a bound of
    // their own (a simplex that only revisits points cannot run forever).
    let max_iterations = 10 * options.max_evaluations + 100;
    while evals < options.max_evaluations && iterations < max_iterations {
        order(&mut simplex);
        let best = simplex[0].1;
        let worst = simplex[n].1;
        let diameter = simplex[1..]
            .iter()
            .map(|(u, _)| {
                u.iter()
                    .zip(&simplex[0].0)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if (worst - best).abs() <= options.f_tolerance * (1.0 + best.abs())
            && diameter <= options.x_tolerance
        {
            converged = true;
            break;
        }
        iterations += 1;
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|(u, _)| u[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            let mut u: Vec<f64> = centroid
                .iter()
                .zip(&simplex[n].0)
                .map(|(c, w)| c + t * (c - w))
                .collect();
            u.iter_mut().for_each(|v| *v = v.clamp(0.0, 1.0));
            u
        };
        let ur = along(1.0);
        let fr = eval(&ur, &mut path, &mut evals);
        if fr < simplex[0].1 {
            let ue = along(2.0);
            let fe = if evals < options.max_evaluations {
                eval(&ue, &mut path, &mut evals)
            } else {
                f64::INFINITY
            };
            simplex[n] = if fe < fr { (ue, fe) } else { (ur, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (ur, fr);
        } else {
            let (uc, fc) = if fr < simplex[n].1 {
                let uc = along(0.5);
                let fc = eval(&uc, &mut path, &mut evals);
                (uc, fc)
            } else {
                let uc = along(-0.5);
                let fc = eval(&uc, &mut path, &mut evals);
                (uc, fc)
            };
            if fc < simplex[n].1.min(fr) {
                simplex[n] = (uc, fc);
            } else {
                // Shrink towards the best vertex.
                let best_u = simplex[0].0.clone();
                for v in simplex.iter_mut().skip(1) {
                    if evals >= options.max_evaluations {
                        break;
                    }
                    let u: Vec<f64> = best_u
                        .iter()
                        .zip(&v.0)
                        .map(|(b, x)| b + 0.5 * (x - b))
                        .collect();
                    let fu = eval(&u, &mut path, &mut evals);
                    *v = (u, fu);
                }
            }
        }
    }
    order(&mut simplex);
    let (u, fbest) = simplex[0].clone();
    if !fbest.is_finite() {
        let first = path.iter().find_map(|e| e.error.as_deref()).unwrap_or("-");
        return Err(format!(
            "every evaluation of the objective failed ({evals} tried); first error: {first}"
        ));
    }
    Ok(Minimum {
        x: to_x(&u),
        f: fbest,
        evaluations: evals,
        iterations,
        converged,
        reused,
        path,
    })
}
