//! Deterministic road shapes and joining sampled segments.
//!
//! Every shape is a height function of the distance `x` (m) from the start of
//! its segment, zero before its feature and constant after it; it is sampled
//! at the road's spacing into a [`Profile`]. Vertical edges (`edge_m = 0`) are
//! as steep as the spacing allows: the height changes between two samples
//! (and the Hermite interpolation of [`Profile::eval`] smooths that over one
//! spacing). Give `edge_m > 0` for a linear edge of that length.

use super::Profile;
use super::spec::RoadError;

/// Default spacing for sampled shapes, m.
pub const DEFAULT_SHAPE_SPACING_M: f64 = 0.01;

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Linear rise of `height_m` (negative: a fall) from `at_m` over
    /// `ramp_length_m`, holding `height_m` after.
    Ramp {
        at_m: f64,
        ramp_length_m: f64,
        height_m: f64,
    },
    /// Piecewise-affine table of `(distance, height)` points (m, m), distances
    /// increasing and relative to `at_m`. Before the first point the height is
    /// the first point's, after the last point the last point's: start and end
    /// the table at height 0 for a bump on a flat road.
    Bump { at_m: f64, points: Vec<(f64, f64)> },
    /// Depression of `depth_m` (> 0 goes down) over `pothole_length_m`
    /// starting at `at_m`, with linear edges of `edge_m` inside that length.
    Pothole {
        at_m: f64,
        pothole_length_m: f64,
        depth_m: f64,
        edge_m: f64,
    },
    /// Raised cleat of `height_m` over `cleat_length_m` from `at_m`, linear
    /// edges of `edge_m` inside that length.
    Cleat {
        at_m: f64,
        cleat_length_m: f64,
        height_m: f64,
        edge_m: f64,
    },
}

fn finite(what: &str, v: f64) -> Result<(), RoadError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(RoadError::Invalid(format!(
            "{what} must be a finite number, got {v}"
        )))
    }
}

impl Shape {
    pub fn validate(&self) -> Result<(), RoadError> {
        let pos = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RoadError::Invalid(format!(
                    "{what} must be positive, got {v}"
                )))
            }
        };
        match self {
            Shape::Ramp {
                at_m,
                ramp_length_m,
                height_m,
            } => {
                finite("ramp at_m", *at_m)?;
                pos("ramp ramp_length_m", *ramp_length_m)?;
                finite("ramp height_m", *height_m)
            }
            Shape::Bump { at_m, points } => {
                finite("bump at_m", *at_m)?;
                if points.len() < 2 {
                    return Err(RoadError::Invalid(
                        "bump needs at least two [distance, height] points".into(),
                    ));
                }
                for (i, w) in points.windows(2).enumerate() {
                    if !(w[1].0 > w[0].0) {
                        return Err(RoadError::Invalid(format!(
                            "bump point {}: distance {} m does not increase (previous {} m)",
                            i + 2,
                            w[1].0,
                            w[0].0
                        )));
                    }
                }
                for (x, h) in points {
                    finite("bump point distance", *x)?;
                    finite("bump point height", *h)?;
                }
                Ok(())
            }
            Shape::Pothole {
                at_m,
                pothole_length_m: l,
                depth_m: h,
                edge_m,
            }
            | Shape::Cleat {
                at_m,
                cleat_length_m: l,
                height_m: h,
                edge_m,
            } => {
                let name = if matches!(self, Shape::Pothole { .. }) {
                    "pothole"
                } else {
                    "cleat"
                };
                finite(&format!("{name} at_m"), *at_m)?;
                pos(&format!("{name} length"), *l)?;
                finite(&format!("{name} height/depth"), *h)?;
                if !(edge_m.is_finite() && *edge_m >= 0.0 && 2.0 * edge_m <= *l) {
                    return Err(RoadError::Invalid(format!(
                        "{name} edge_m = {edge_m} m must be between 0 and half the length ({} m)",
                        l / 2.0
                    )));
                }
                Ok(())
            }
        }
    }

    /// Distance where the shape ends (constant after), m.
    pub fn extent_m(&self) -> f64 {
        match self {
            Shape::Ramp {
                at_m,
                ramp_length_m,
                ..
            } => at_m + ramp_length_m,
            Shape::Bump { at_m, points } => at_m + points.last().map(|p| p.0).unwrap_or(0.0),
            Shape::Pothole {
                at_m,
                pothole_length_m,
                ..
            } => at_m + pothole_length_m,
            Shape::Cleat {
                at_m,
                cleat_length_m,
                ..
            } => at_m + cleat_length_m,
        }
    }

    /// Height at `x_m`, m.
    pub fn height(&self, x_m: f64) -> f64 {
        match self {
            Shape::Ramp {
                at_m,
                ramp_length_m,
                height_m,
            } => height_m * ((x_m - at_m) / ramp_length_m).clamp(0.0, 1.0),
            Shape::Bump { at_m, points } => piecewise_affine(points, x_m - at_m),
            Shape::Pothole {
                at_m,
                pothole_length_m,
                depth_m,
                edge_m,
            } => -depth_m * plateau(x_m - at_m, *pothole_length_m, *edge_m),
            Shape::Cleat {
                at_m,
                cleat_length_m,
                height_m,
                edge_m,
            } => height_m * plateau(x_m - at_m, *cleat_length_m, *edge_m),
        }
    }

    /// Words for a road label.
    pub fn describe(&self) -> String {
        match self {
            Shape::Ramp {
                at_m,
                ramp_length_m,
                height_m,
            } => format!(
                "ramp {} mm over {ramp_length_m} m at {at_m} m",
                height_m * 1e3
            ),
            Shape::Bump { at_m, points } => {
                let peak = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
                format!(
                    "bump {} mm ({} points) at {at_m} m",
                    peak * 1e3,
                    points.len()
                )
            }
            Shape::Pothole {
                at_m,
                pothole_length_m,
                depth_m,
                ..
            } => {
                format!(
                    "pothole {} mm deep, {pothole_length_m} m long at {at_m} m",
                    depth_m * 1e3
                )
            }
            Shape::Cleat {
                at_m,
                cleat_length_m,
                height_m,
                ..
            } => {
                format!(
                    "cleat {} mm high, {cleat_length_m} m long at {at_m} m",
                    height_m * 1e3
                )
            }
        }
    }

    /// Sample on `[0, length_m]` at `spacing_m`.
    pub fn sample(&self, spacing_m: f64, length_m: f64) -> Vec<f64> {
        let n = sample_count(length_m, spacing_m);
        (0..n).map(|i| self.height(i as f64 * spacing_m)).collect()
    }
}

/// 1 on `[edge, len - edge]`, 0 outside `[0, len]`, linear in between. With
/// `edge == 0` the plateau is `(0, len]`: at its start the road is still
/// the road's (so a pothole at a concat segment's start is not taken for
/// the segment's level, which the join makes continuous).
fn plateau(u: f64, len: f64, edge: f64) -> f64 {
    if u <= 0.0 || u > len {
        0.0
    } else if edge <= 0.0 {
        1.0
    } else {
        (u / edge).min((len - u) / edge).clamp(0.0, 1.0)
    }
}

/// Linear interpolation in a table with increasing x; constant outside.
pub fn piecewise_affine(points: &[(f64, f64)], x: f64) -> f64 {
    match points {
        [] => 0.0,
        [p] => p.1,
        _ => {
            if x <= points[0].0 {
                return points[0].1;
            }
            let last = points[points.len() - 1];
            if x >= last.0 {
                return last.1;
            }
            let j = points.partition_point(|p| p.0 <= x).saturating_sub(1);
            let (x0, h0) = points[j];
            let (x1, h1) = points[j + 1];
            h0 + (h1 - h0) * (x - x0) / (x1 - x0)
        }
    }
}

/// Samples covering `[0, length]` at `dx` (length rounded to whole spacings).
pub fn sample_count(length_m: f64, spacing_m: f64) -> usize {
    (length_m / spacing_m).round().max(0.0) as usize + 1
}

/// Sample an existing profile on a new grid `x0 + i·dx`, `i < n` (Hermite;
/// held flat outside the profile).
pub fn resample(p: &Profile, x0_m: f64, spacing_m: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| p.eval(x0_m + i as f64 * spacing_m).0)
        .collect()
}

/// Join sampled segments (all at the same spacing) end to end. Each segment
/// after the first is offset vertically so that it starts at the height where
/// the previous one ended (the road stays continuous: a ramp followed by a flat
/// segment stays up), and its first sample, which falls on the previous
/// segment's last, is dropped.
pub fn concat(parts: &[Vec<f64>]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(parts.iter().map(Vec::len).sum());
    for part in parts {
        if part.is_empty() {
            continue;
        }
        match out.last().copied() {
            None => out.extend_from_slice(part),
            Some(end) => {
                let off = end - part[0];
                out.extend(part[1..].iter().map(|h| h + off));
            }
        }
    }
    out
}

/// `count` copies of `part` joined by [`concat`].
pub fn repeat(part: &[f64], count: usize) -> Vec<f64> {
    let copies: Vec<Vec<f64>> = (0..count).map(|_| part.to_vec()).collect();
    concat(&copies)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_heights() {
        let r = Shape::Ramp {
            at_m: 1.0,
            ramp_length_m: 2.0,
            height_m: 0.1,
        };
        assert_eq!(r.height(0.5), 0.0);
        assert!((r.height(2.0) - 0.05).abs() < 1e-15);
        assert_eq!(r.height(5.0), 0.1);
        let b = Shape::Bump {
            at_m: 10.0,
            points: vec![(0.0, 0.0), (0.2, 0.08), (1.0, 0.0)],
        };
        assert!((b.height(10.1) - 0.04).abs() < 1e-12);
        assert!((b.height(10.6) - 0.04).abs() < 1e-12);
        assert_eq!(b.height(12.0), 0.0);
        let p = Shape::Pothole {
            at_m: 2.0,
            pothole_length_m: 0.5,
            depth_m: 0.05,
            edge_m: 0.1,
        };
        assert_eq!(p.height(2.25), -0.05);
        assert!((p.height(2.05) + 0.025).abs() < 1e-12);
        assert_eq!(p.height(2.6), 0.0);
        let c = Shape::Cleat {
            at_m: 0.0,
            cleat_length_m: 0.02,
            height_m: 0.02,
            edge_m: 0.0,
        };
        assert_eq!(c.height(0.01), 0.02);
        assert!(c.validate().is_ok());
        assert!(
            Shape::Bump {
                at_m: 0.0,
                points: vec![(0.0, 0.0), (0.0, 1.0)]
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn concat_is_continuous_and_repeat_counts() {
        let a = vec![0.0, 0.5, 1.0];
        let b = vec![0.0, 0.0, 0.0];
        assert_eq!(concat(&[a.clone(), b]), vec![0.0, 0.5, 1.0, 1.0, 1.0]);
        let bump = vec![0.0, 1.0, 0.0];
        assert_eq!(repeat(&bump, 3), vec![0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
    }
}
