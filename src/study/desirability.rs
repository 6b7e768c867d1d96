//! Derringer–Suich desirability functions and their combination.
//!
//! - minimise (target `T`, upper `U`): `d = 1` for `y <= T`,
//!   `((U - y)/(U - T))^w` between, `0` for `y >= U`;
//! - maximise (lower `L`, target `T`): `d = 0` for `y <= L`,
//!   `((y - L)/(T - L))^w` between, `1` for `y >= T`;
//! - target (`L < T < U`): `((y - L)/(T - L))^w` below `T`,
//!   `((U - y)/(U - T))^w` above, 0 outside `[L, U]`;
//! - composite `D = (Π d_i^{r_i})^{1/Σ r_i}` with importances `r_i`.
//!
//! Bounds left out of the study file default to the observed range of the
//! response (minimise: `T = min`, `U = max`; maximise: `L = min`, `T = max`;
//! target: `L = min`, `U = max`), as Minitab's response optimiser does.

use serde::{Deserialize, Serialize};

use super::file::{Goal, GoalKind};

/// A desirability function with all bounds resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Desirability {
    pub kind: GoalKind,
    pub lower: f64,
    pub target: f64,
    pub upper: f64,
    pub weight: f64,
    pub importance: f64,
}

impl Desirability {
    /// Resolves `goal`'s missing bounds from the observed range `[min, max]`.
    pub fn resolve(
        goal: &Goal,
        observed_min: f64,
        observed_max: f64,
    ) -> Result<Desirability, String> {
        let (lower, target, upper) = match goal.kind {
            GoalKind::Minimize => {
                let t = goal.target.or(goal.lower).unwrap_or(observed_min);
                let u = goal.upper.unwrap_or(observed_max);
                (f64::NEG_INFINITY, t, u)
            }
            GoalKind::Maximize => {
                let l = goal.lower.unwrap_or(observed_min);
                let t = goal.target.or(goal.upper).unwrap_or(observed_max);
                (l, t, f64::INFINITY)
            }
            GoalKind::Target => {
                let t = goal.target.ok_or("goal = target needs a target")?;
                (
                    goal.lower.unwrap_or(observed_min),
                    t,
                    goal.upper.unwrap_or(observed_max),
                )
            }
        };
        let d = Desirability {
            kind: goal.kind,
            lower,
            target,
            upper,
            weight: goal.weight,
            importance: goal.importance,
        };
        let ok = match goal.kind {
            GoalKind::Minimize => target < upper,
            GoalKind::Maximize => lower < target,
            GoalKind::Target => lower < target && target < upper,
        };
        if !ok {
            return Err(format!(
                "desirability bounds are degenerate (lower = {lower}, target = {target}, upper = {upper}); give them in the study file"
            ));
        }
        Ok(d)
    }

    /// `d(y)` in [0, 1].
    pub fn value(&self, y: f64) -> f64 {
        if !y.is_finite() {
            return 0.0;
        }
        let w = self.weight;
        match self.kind {
            GoalKind::Minimize => {
                if y <= self.target {
                    1.0
                } else if y >= self.upper {
                    0.0
                } else {
                    ((self.upper - y) / (self.upper - self.target)).powf(w)
                }
            }
            GoalKind::Maximize => {
                if y >= self.target {
                    1.0
                } else if y <= self.lower {
                    0.0
                } else {
                    ((y - self.lower) / (self.target - self.lower)).powf(w)
                }
            }
            GoalKind::Target => {
                if y <= self.lower || y >= self.upper {
                    0.0
                } else if y <= self.target {
                    ((y - self.lower) / (self.target - self.lower)).powf(w)
                } else {
                    ((self.upper - y) / (self.upper - self.target)).powf(w)
                }
            }
        }
    }
}

/// Composite desirability `(Π d_i^{r_i})^{1/Σ r_i}` (0 if any `d_i` is 0).
pub fn composite(values: &[f64], importances: &[f64]) -> f64 {
    let total: f64 = importances.iter().sum();
    if values.is_empty() || total <= 0.0 {
        return 0.0;
    }
    if values.iter().any(|&d| d <= 0.0) {
        return 0.0;
    }
    let log: f64 = values
        .iter()
        .zip(importances)
        .map(|(d, r)| r * d.ln())
        .sum();
    (log / total).exp()
}
