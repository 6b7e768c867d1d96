//! Road descriptions (what a preset or `--road SPEC` asks for) and building
//! them into a [`Road`] for a given speed.
//!
//! Flat, sine and step roads stay analytic; everything else is sampled into a
//! [`Profile`] at one common spacing: the concat's `spacing_m` if given, else
//! the smallest spacing any part asks for (ISO: its `spacing_m`, default
//! 0.05 m; shapes: `spacing_m`, default 0.01 m; files: their own spacing;
//! sines: wavelength / 20; steps: rise / 5).
//!
//! Lengths: an ISO road on its own is as long as the run needs (`length_m` of
//! [`RoadSpec::build`], plus any right-track shift) rounded up to whole 10 m,
//! unless it gives `length_m`; a shape on its own reaches at least as far as
//! the run needs; a concatenation is as long as its segments (each segment:
//! `length_m`, or the shape's extent, or the file's length). Beyond its end a
//! sampled road holds its last height.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use super::file::{HeightUnit, Measured};
use super::iso8608::{IsoClass, IsoRoughness, MAX_SAMPLES};
use super::shapes::{self, Shape};
use super::tracks::{self, RightTrack};
use super::{Profile, Road, Track};

/// A road as described by a user.
#[derive(Debug, Clone, PartialEq)]
pub enum RoadSpec {
    Flat,
    /// Sine of `amplitude_m`; give the wavelength (m) or the temporal
    /// frequency (Hz) at the run's speed.
    Sine {
        amplitude_m: f64,
        wavelength_m: Option<f64>,
        frequency_hz: Option<f64>,
        phase_rad: f64,
    },
    /// Smoothed step of `height_m` at `at_m` rising over `rise_m`.
    Step {
        at_m: f64,
        height_m: f64,
        rise_m: f64,
    },
    /// ISO 8608 random road.
    Iso(IsoSpec),
    /// A deterministic shape sampled at `spacing_m` (default 0.01 m).
    Shape {
        shape: Shape,
        spacing_m: Option<f64>,
    },
    /// Measured profile file.
    File(FileSpec),
    /// Segments end to end (continuous heights), optionally resampled at `spacing_m`.
    Concat {
        segments: Vec<Segment>,
        spacing_m: Option<f64>,
    },
    /// `count` copies of a road end to end.
    Repeat {
        spec: Box<RoadSpec>,
        count: usize,
    },
    /// A road with a non-default right track.
    TwoTrack {
        spec: Box<RoadSpec>,
        right: RightTrack,
    },
}

/// One part of a concatenation.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub spec: RoadSpec,
    /// Segment length, m (required for flat, sine, step and ISO segments
    /// unless the ISO spec has its own `length_m`; shapes default to their
    /// extent, files to their length).
    pub length_m: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct IsoSpec {
    pub roughness: IsoRoughness,
    /// The class asked for by name (for the label), if any.
    pub class: Option<IsoClass>,
    pub seed: u64,
    pub spacing_m: f64,
    /// Road length, m (None = what the run needs).
    pub length_m: Option<f64>,
}

impl IsoSpec {
    /// A class road with default waviness, band and spacing.
    pub fn class(class: IsoClass, seed: u64) -> Self {
        IsoSpec {
            roughness: IsoRoughness::class(class),
            class: Some(class),
            seed,
            spacing_m: super::iso8608::DEFAULT_SPACING_M,
            length_m: None,
        }
    }

    pub fn label(&self) -> String {
        let mut s = match self.class {
            Some(c) if (self.roughness.gd_n0_m3 - c.gd_n0_m3()).abs() <= 1e-12 * c.gd_n0_m3() => {
                format!("ISO 8608 class {c}")
            }
            _ => format!(
                "ISO 8608 Gd(n0) = {:.4e} m³ (class {})",
                self.roughness.gd_n0_m3,
                IsoClass::containing(self.roughness.gd_n0_m3)
            ),
        };
        if (self.roughness.waviness - 2.0).abs() > 1e-12 {
            s.push_str(&format!(", w = {}", self.roughness.waviness));
        }
        s.push_str(&format!(" (seed {})", self.seed));
        s
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct FileSpec {
    /// Path as it will be opened (preset paths are already joined to the preset's folder).
    pub path: PathBuf,
    /// Height unit; None = from the header (`_mm`/`_m`), else m.
    pub height_unit: Option<HeightUnit>,
    /// Resample at this spacing (None = the file's own).
    pub spacing_m: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum RoadError {
    #[error("{0}")]
    Invalid(String),
    #[error("{path}:{line}:{column}: {message}")]
    File {
        path: String,
        line: usize,
        column: usize,
        message: String,
    },
    // Not `source`: the message already says it, and a source would be
    // printed a second time after it.
    #[error("{path}: {error}")]
    Io { path: String, error: std::io::Error },
}

fn invalid<T>(m: impl Into<String>) -> Result<T, RoadError> {
    Err(RoadError::Invalid(m.into()))
}

/// A sampled left track and, when it differs, the right one.
struct Pair {
    left: Vec<f64>,
    right: Option<Vec<f64>>,
}

struct Ctx {
    dx: f64,
    speed: f64,
    right: RightTrack,
    files: HashMap<PathBuf, Arc<Measured>>,
}

impl RoadSpec {
    /// Build the road for a vehicle at `speed_mps` that must cover `length_m`
    /// (the distance driven, wheelbase included).
    pub fn build(&self, speed_mps: f64, length_m: f64) -> Result<Road, RoadError> {
        let (spec, right) = match self {
            RoadSpec::TwoTrack { spec, right } => (&**spec, right.clone()),
            s => (s, RightTrack::Default),
        };
        if matches!(spec, RoadSpec::TwoTrack { .. }) {
            return invalid("a road can set its right track only once");
        }
        let need = if length_m.is_finite() {
            length_m.max(0.0)
        } else {
            return invalid(format!("road length {length_m} m is not finite"));
        };
        let shift_m = match right {
            RightTrack::Shift { shift_s } => {
                if !shift_s.is_finite() {
                    return invalid(format!("right track shift {shift_s} s is not finite"));
                }
                if !(speed_mps.is_finite() && speed_mps > 0.0) {
                    return invalid("a time-shifted right track needs a positive speed");
                }
                shift_s * speed_mps
            }
            _ => 0.0,
        };
        let suffix = match right.describe() {
            s if s.is_empty() => String::new(),
            s => format!("; {s}"),
        };

        // Analytic roads stay analytic when both tracks are the same (or shifted).
        if matches!(
            spec,
            RoadSpec::Flat | RoadSpec::Sine { .. } | RoadSpec::Step { .. }
        ) && matches!(
            right,
            RightTrack::Default | RightTrack::Same | RightTrack::Shift { .. }
        ) {
            let (left, label) = analytic(spec, speed_mps)?;
            let right_track = shifted_analytic(&left, shift_m);
            return Ok(Road {
                left,
                right: right_track,
                label: format!("{label}{suffix}"),
            });
        }

        let mut files = HashMap::new();
        load_files(spec, &mut files)?;
        let dx =
            spacing_hint(spec, speed_mps, &files)?.unwrap_or(super::iso8608::DEFAULT_SPACING_M);
        if !(dx.is_finite() && dx > 0.0) {
            return invalid(format!("road spacing {dx} m must be positive"));
        }
        let mut ctx = Ctx {
            dx,
            speed: speed_mps,
            right: right.clone(),
            files,
        };
        let need_total = need + shift_m.abs();
        let len = match spec {
            RoadSpec::Iso(iso) => iso
                .length_m
                .unwrap_or_else(|| ((need_total / 10.0).ceil() * 10.0).max(10.0)),
            RoadSpec::Shape { shape, .. } => shape.extent_m().max(need_total),
            RoadSpec::Flat | RoadSpec::Sine { .. } | RoadSpec::Step { .. } => need_total.max(10.0),
            other => natural_length(other, &ctx)?
                .ok_or_else(|| RoadError::Invalid("road has no length".into()))?,
        };
        check_samples(len, dx)?;
        let pair = render(spec, &mut ctx, len)?;
        let left = Arc::new(Profile::new(0.0, dx, pair.left));
        let right_track = match (&right, pair.right) {
            (RightTrack::Shift { .. }, _) => Track::Sampled {
                profile: left.clone(),
                offset_m: shift_m,
            },
            (RightTrack::Same, _) | (_, None) => Track::Sampled {
                profile: left.clone(),
                offset_m: 0.0,
            },
            (_, Some(r)) => Track::sampled(Profile::new(0.0, dx, r)),
        };
        if matches!(right, RightTrack::Independent | RightTrack::Coherent { .. })
            && !contains_iso(spec)
        {
            return invalid(
                "an independent or coherent right track needs an ISO 8608 road (or a concat with ISO segments)",
            );
        }
        Ok(Road {
            left: Track::Sampled {
                profile: left,
                offset_m: 0.0,
            },
            right: right_track,
            label: format!("{}{suffix}", label(spec)),
        })
    }

    /// Human description, e.g. `ISO 8608 class C (seed 7)`.
    pub fn label(&self) -> String {
        label(self)
    }
}

fn contains_iso(spec: &RoadSpec) -> bool {
    match spec {
        RoadSpec::Iso(_) => true,
        RoadSpec::Concat { segments, .. } => segments.iter().any(|s| contains_iso(&s.spec)),
        RoadSpec::Repeat { spec, .. } | RoadSpec::TwoTrack { spec, .. } => contains_iso(spec),
        _ => false,
    }
}

fn check_samples(len: f64, dx: f64) -> Result<(), RoadError> {
    let n = len / dx;
    if !n.is_finite() || n > MAX_SAMPLES as f64 {
        return invalid(format!(
            "{len} m at {dx} m spacing is more than {MAX_SAMPLES} samples; set a coarser `spacing_m`"
        ));
    }
    Ok(())
}

fn sine_wavelength(spec: &RoadSpec, speed: f64) -> Result<Option<f64>, RoadError> {
    if let RoadSpec::Sine {
        wavelength_m,
        frequency_hz,
        ..
    } = spec
    {
        let wl = match (wavelength_m, frequency_hz) {
            (Some(w), _) => *w,
            (None, Some(f)) => {
                if !(speed.is_finite() && speed > 0.0) {
                    return invalid("a sine road given by frequency_hz needs a positive speed");
                }
                speed / f
            }
            (None, None) => return invalid("sine road needs wavelength_m or frequency_hz"),
        };
        if !(wl.is_finite() && wl > 0.0) {
            return invalid(format!("sine wavelength {wl} m must be positive"));
        }
        return Ok(Some(wl));
    }
    Ok(None)
}

fn analytic(spec: &RoadSpec, speed: f64) -> Result<(Track, String), RoadError> {
    Ok(match spec {
        RoadSpec::Flat => (Track::Flat, "flat".to_string()),
        RoadSpec::Sine {
            amplitude_m,
            wavelength_m,
            frequency_hz,
            phase_rad,
        } => {
            let wl = sine_wavelength(spec, speed)?.unwrap_or(1.0);
            (
                Track::Sine {
                    amplitude_m: *amplitude_m,
                    wavelength_m: wl,
                    phase_rad: *phase_rad,
                },
                sine_label(*amplitude_m, *wavelength_m, *frequency_hz, wl),
            )
        }
        RoadSpec::Step {
            at_m,
            height_m,
            rise_m,
        } => {
            if !(rise_m.is_finite() && *rise_m > 0.0) {
                return invalid(format!("step rise_m = {rise_m} m must be positive"));
            }
            (
                Track::Step {
                    at_m: *at_m,
                    height_m: *height_m,
                    rise_m: *rise_m,
                },
                format!("step {} mm at {at_m} m", height_m * 1e3),
            )
        }
        _ => return invalid("not an analytic road"),
    })
}

fn sine_label(a: f64, wavelength_m: Option<f64>, frequency_hz: Option<f64>, wl: f64) -> String {
    match frequency_hz {
        Some(f) if wavelength_m.is_none() => format!("sine {} mm, {f} Hz", a * 1e3),
        _ => format!("sine {} mm, {wl} m", a * 1e3),
    }
}

/// The analytic track read `shift_m` ahead.
fn shifted_analytic(t: &Track, shift_m: f64) -> Track {
    if shift_m == 0.0 {
        return t.clone();
    }
    match t {
        Track::Sine {
            amplitude_m,
            wavelength_m,
            phase_rad,
        } => Track::Sine {
            amplitude_m: *amplitude_m,
            wavelength_m: *wavelength_m,
            phase_rad: phase_rad + std::f64::consts::TAU * shift_m / wavelength_m,
        },
        Track::Step {
            at_m,
            height_m,
            rise_m,
        } => Track::Step {
            at_m: at_m - shift_m,
            height_m: *height_m,
            rise_m: *rise_m,
        },
        Track::Sampled { profile, offset_m } => Track::Sampled {
            profile: profile.clone(),
            offset_m: offset_m + shift_m,
        },
        Track::Flat => Track::Flat,
    }
}

fn load_files(
    spec: &RoadSpec,
    files: &mut HashMap<PathBuf, Arc<Measured>>,
) -> Result<(), RoadError> {
    match spec {
        RoadSpec::File(f) if !files.contains_key(&f.path) => {
            let m = super::file::read_tracks(&f.path, f.height_unit)?;
            files.insert(f.path.clone(), Arc::new(m));
        }
        RoadSpec::Concat { segments, .. } => {
            for s in segments {
                load_files(&s.spec, files)?;
            }
        }
        RoadSpec::Repeat { spec, .. } | RoadSpec::TwoTrack { spec, .. } => load_files(spec, files)?,
        _ => {}
    }
    Ok(())
}

fn min_opt(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, None) => x,
        (None, y) => y,
    }
}

fn spacing_hint(
    spec: &RoadSpec,
    speed: f64,
    files: &HashMap<PathBuf, Arc<Measured>>,
) -> Result<Option<f64>, RoadError> {
    Ok(match spec {
        RoadSpec::Flat => None,
        RoadSpec::Sine { .. } => sine_wavelength(spec, speed)?.map(|w| w / 20.0),
        RoadSpec::Step { rise_m, .. } => Some(rise_m / 5.0),
        RoadSpec::Iso(iso) => Some(iso.spacing_m),
        RoadSpec::Shape { spacing_m, .. } => {
            Some(spacing_m.unwrap_or(shapes::DEFAULT_SHAPE_SPACING_M))
        }
        RoadSpec::File(f) => f
            .spacing_m
            .or_else(|| files.get(&f.path).map(|m| m.left.dx_m)),
        RoadSpec::Concat {
            segments,
            spacing_m,
        } => match spacing_m {
            Some(s) => Some(*s),
            None => {
                let mut best = None;
                for s in segments {
                    best = min_opt(best, spacing_hint(&s.spec, speed, files)?);
                }
                best
            }
        },
        RoadSpec::Repeat { spec, .. } | RoadSpec::TwoTrack { spec, .. } => {
            spacing_hint(spec, speed, files)?
        }
    })
}

/// Natural length of a road used as a segment (None = it has none).
fn natural_length(spec: &RoadSpec, ctx: &Ctx) -> Result<Option<f64>, RoadError> {
    Ok(match spec {
        RoadSpec::Flat | RoadSpec::Sine { .. } | RoadSpec::Step { .. } => None,
        RoadSpec::Iso(iso) => iso.length_m,
        RoadSpec::Shape { shape, .. } => Some(shape.extent_m()),
        RoadSpec::File(f) => ctx.files.get(&f.path).map(|m| m.left.length_m()),
        RoadSpec::Concat { segments, .. } => {
            let mut total = 0.0;
            for (i, s) in segments.iter().enumerate() {
                total += segment_length(s, i, ctx)?;
            }
            Some(total)
        }
        RoadSpec::Repeat { spec, count } => natural_length(spec, ctx)?.map(|l| l * *count as f64),
        RoadSpec::TwoTrack { spec, .. } => natural_length(spec, ctx)?,
    })
}

fn segment_length(s: &Segment, i: usize, ctx: &Ctx) -> Result<f64, RoadError> {
    let l = match s.length_m {
        Some(l) => l,
        None => natural_length(&s.spec, ctx)?.ok_or_else(|| {
            RoadError::Invalid(format!(
                "segment {} ({}) needs `length_m`",
                i + 1,
                label(&s.spec)
            ))
        })?,
    };
    if !(l.is_finite() && l > 0.0) {
        return invalid(format!(
            "segment {} ({}) has length {l} m; it must be positive",
            i + 1,
            label(&s.spec)
        ));
    }
    Ok(l)
}

/// Sample a road on `[0, len]` at `ctx.dx`.
fn render(spec: &RoadSpec, ctx: &mut Ctx, len: f64) -> Result<Pair, RoadError> {
    let dx = ctx.dx;
    let n = shapes::sample_count(len, dx);
    let sampled = |t: &Track| {
        (0..n)
            .map(|i| t.eval(i as f64 * dx).0)
            .collect::<Vec<f64>>()
    };
    Ok(match spec {
        RoadSpec::Flat => Pair {
            left: vec![0.0; n],
            right: None,
        },
        RoadSpec::Sine { .. } | RoadSpec::Step { .. } => {
            let (t, _) = analytic(spec, ctx.speed)?;
            Pair {
                left: sampled(&t),
                right: None,
            }
        }
        RoadSpec::Iso(iso) => {
            let (l, r) = tracks::iso_pair(&iso.roughness, dx, len, iso.seed, &ctx.right)?;
            let mut left = l.heights_m;
            left.truncate(n);
            left.resize(n, *left.last().unwrap_or(&0.0));
            let right = r.map(|p| {
                let mut h = p.heights_m;
                h.truncate(n);
                h.resize(n, *h.last().unwrap_or(&0.0));
                h
            });
            Pair { left, right }
        }
        RoadSpec::Shape { shape, .. } => {
            shape.validate()?;
            Pair {
                left: shape.sample(dx, len),
                right: None,
            }
        }
        RoadSpec::File(f) => {
            let m =
                ctx.files.get(&f.path).cloned().ok_or_else(|| {
                    RoadError::Invalid(format!("{}: not loaded", f.path.display()))
                })?;
            let x0 = m.left.x0_m;
            let left = shapes::resample(&m.left, x0, dx, n);
            let right = match (&ctx.right, &m.right) {
                (RightTrack::Same, _) => None,
                (_, Some(r)) => Some(shapes::resample(r, x0, dx, n)),
                _ => None,
            };
            Pair { left, right }
        }
        RoadSpec::Concat { segments, .. } => {
            if segments.is_empty() {
                return invalid("a concat road needs at least one segment");
            }
            let mut parts = Vec::with_capacity(segments.len());
            for (i, s) in segments.iter().enumerate() {
                let l = segment_length(s, i, ctx)?;
                parts.push(render(&s.spec, ctx, l)?);
            }
            let pair = join(parts);
            fit(pair, n)
        }
        RoadSpec::Repeat { spec, count } => {
            if *count == 0 {
                return invalid("repeat count must be at least 1");
            }
            let one = natural_length(spec, ctx)?.unwrap_or(len / *count as f64);
            let part = render(spec, ctx, one)?;
            let parts: Vec<Pair> = (0..*count)
                .map(|_| Pair {
                    left: part.left.clone(),
                    right: part.right.clone(),
                })
                .collect();
            fit(join(parts), n)
        }
        RoadSpec::TwoTrack { .. } => {
            return invalid("a road can set its right track only once (at the top level)");
        }
    })
}

fn join(parts: Vec<Pair>) -> Pair {
    let any_right = parts.iter().any(|p| p.right.is_some());
    let lefts: Vec<Vec<f64>> = parts.iter().map(|p| p.left.clone()).collect();
    let right = if any_right {
        let rights: Vec<Vec<f64>> = parts
            .into_iter()
            .map(|p| p.right.unwrap_or(p.left))
            .collect();
        Some(shapes::concat(&rights))
    } else {
        None
    };
    Pair {
        left: shapes::concat(&lefts),
        right,
    }
}

/// Make a pair exactly `n` samples (segment lengths are rounded to the spacing).
fn fit(mut p: Pair, n: usize) -> Pair {
    let f = |v: &mut Vec<f64>| {
        v.truncate(n);
        let last = *v.last().unwrap_or(&0.0);
        v.resize(n, last);
    };
    f(&mut p.left);
    if let Some(r) = p.right.as_mut() {
        f(r);
    }
    p
}

fn label(spec: &RoadSpec) -> String {
    match spec {
        RoadSpec::Flat => "flat".into(),
        RoadSpec::Sine {
            amplitude_m,
            wavelength_m,
            frequency_hz,
            ..
        } => sine_label(
            *amplitude_m,
            *wavelength_m,
            *frequency_hz,
            wavelength_m.unwrap_or(f64::NAN),
        ),
        RoadSpec::Step { at_m, height_m, .. } => format!("step {} mm at {at_m} m", height_m * 1e3),
        RoadSpec::Iso(iso) => iso.label(),
        RoadSpec::Shape { shape, .. } => shape.describe(),
        RoadSpec::File(f) => format!("profile {}", f.path.display()),
        RoadSpec::Concat { segments, .. } => segments
            .iter()
            .map(|s| match s.length_m {
                Some(l) => format!("{} ({l} m)", label(&s.spec)),
                None => label(&s.spec),
            })
            .collect::<Vec<_>>()
            .join(" + "),
        RoadSpec::Repeat { spec, count } => format!("{count} × [{}]", label(spec)),
        RoadSpec::TwoTrack { spec, right } => {
            let s = right.describe();
            if s.is_empty() {
                label(spec)
            } else {
                format!("{}; {s}", label(spec))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_road_is_long_enough_and_labelled() {
        let r = RoadSpec::Iso(IsoSpec::class(IsoClass::C, 7))
            .build(20.0, 1234.0)
            .unwrap();
        assert_eq!(r.label, "ISO 8608 class C (seed 7)");
        match &r.left {
            Track::Sampled { profile, .. } => {
                assert!(profile.length_m() >= 1234.0 && profile.length_m() <= 1250.0)
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(r.left, r.right);
    }

    #[test]
    fn concat_flat_then_iso() {
        let spec = RoadSpec::Concat {
            segments: vec![
                Segment {
                    spec: RoadSpec::Flat,
                    length_m: Some(200.0),
                },
                Segment {
                    spec: RoadSpec::Iso(IsoSpec::class(IsoClass::D, 1)),
                    length_m: Some(300.0),
                },
            ],
            spacing_m: None,
        };
        let r = spec.build(10.0, 100.0).unwrap();
        let Track::Sampled { profile, .. } = &r.left else {
            panic!()
        };
        assert!((profile.length_m() - 500.0).abs() < 1e-9);
        assert_eq!(profile.dx_m, 0.05);
        assert!(profile.heights_m[..4000].iter().all(|h| *h == 0.0));
        assert!(profile.heights_m[4001..].iter().any(|h| h.abs() > 1e-3));
        assert!(
            r.label
                .contains("flat (200 m) + ISO 8608 class D (seed 1) (300 m)"),
            "{}",
            r.label
        );
    }

    #[test]
    fn shift_uses_offset() {
        let spec = RoadSpec::TwoTrack {
            spec: Box::new(RoadSpec::Iso(IsoSpec::class(IsoClass::B, 2))),
            right: RightTrack::Shift { shift_s: 0.1 },
        };
        let r = spec.build(20.0, 100.0).unwrap();
        match (&r.left, &r.right) {
            (
                Track::Sampled { profile: a, .. },
                Track::Sampled {
                    profile: b,
                    offset_m,
                },
            ) => {
                assert!(Arc::ptr_eq(a, b));
                assert!((offset_m - 2.0).abs() < 1e-12);
                assert!(a.length_m() >= 102.0);
            }
            other => panic!("{other:?}"),
        }
        assert!((r.right.eval(10.0).0 - r.left.eval(12.0).0).abs() < 1e-15);
        let bad = RoadSpec::TwoTrack {
            spec: Box::new(RoadSpec::Flat),
            right: RightTrack::Independent,
        };
        assert!(bad.build(10.0, 10.0).is_err());
    }
}
