//! The `[road]` table of a preset, and `--road SPEC`.
//!
//! # `[road]` keys
//!
//! Every table has `kind`; keys carry their unit in the name. Common to all
//! kinds: `length_m` (road or segment length, m), `repeat` (whole number ≥ 1:
//! the road or segment this many times end to end). Top level only:
//! `right` and `track_width_m`.
//!
//! | kind | keys (default) |
//! |---|---|
//! | `flat` | – |
//! | `sine` | `amplitude_m`, exactly one of `wavelength_m` / `frequency_hz`, `phase_rad` (0) |
//! | `step` | `height_m`, `at_m` (5), `rise_m` (0.05) |
//! | `iso` | exactly one of `class` (`"A"`…`"H"`) / `gd_n0_m3`; `waviness` (2), `seed` (1), `spacing_m` (0.05), `n_min_cpm` (0.011), `n_max_cpm` (2.83), `length_m` (what the run needs) |
//! | `ramp` | `height_m`, `ramp_length_m`, `at_m` (5), `spacing_m` (0.01) |
//! | `bump` | `points = [[distance_m, height_m], …]` (piecewise affine, distances from `at_m`), `at_m` (5), `spacing_m` (0.01) |
//! | `pothole` | `depth_m` (> 0), `pothole_length_m`, `at_m` (5), `edge_m` (0), `spacing_m` (0.01) |
//! | `cleat` | `height_m` (> 0), `cleat_length_m`, `at_m` (5), `edge_m` (0), `spacing_m` (0.01) |
//! | `file` | `path` (relative to the preset's folder; in `--road SPEC`, to the current directory), `height_unit` (`"m"`/`"mm"`; default from the header, else m), `spacing_m` (the file's); a run starts at the file's first distance |
//! | `concat` | `segments = [{kind = …, length_m = …}, …]` (or `[[road.segments]]` tables), `spacing_m` (smallest of the segments') |
//!
//! Distances (`at_m`) are from the start of the road, or of the segment in a
//! `concat`. The run starts with the leading wheels at 0 m, at rest on the
//! road there: an event's default place on a whole road, 5 m on, lies ahead
//! of them; in a segment it is the segment's start (0).
//!
//! `right = "same" | "independent" | "coherent" | {shift_s = 0.1}` sets the
//! right track (default: same as the left, or a file's third column);
//! `track_width_m` is the track width of the coherence model: by default
//! the vehicle's (the lateral distance between its left and right tyres,
//! [`vehicle_track_width_m`]), or 2.0 m ([`DEFAULT_TRACK_WIDTH_M`]) for a
//! vehicle without tyres on both sides. The preset's [`TrackWidth`] says
//! which width a coherent right track has and where it comes from.
//!
//! # `--road SPEC`
//!
//! ```text
//! SPEC = KIND [ ":" KEY "=" VALUE { "," KEY "=" VALUE } ]
//! ```
//!
//! `KIND` and the keys are those of the `[road]` table. Each `VALUE` is read
//! as a TOML value when it parses as one (`7`, `0.01`, `true`, `"C"`,
//! `[[0,0],[0.1,0.05]]`, `{shift_s=0.1}`), otherwise as a string (`C`,
//! `prof.csv`, `independent`). Commas inside brackets, braces or quotes do not
//! split. Examples:
//!
//! ```text
//! iso:class=C,seed=7
//! iso:class=D,seed=3,right=coherent,track_width_m=1.8
//! sine:amplitude_m=0.01,frequency_hz=1
//! file:path=prof.csv,height_unit=mm
//! bump:points=[[0,0],[0.1,0.05],[0.6,0]],at_m=20
//! concat:segments=[{kind="flat",length_m=200},{kind="iso",class="D",length_m=300}]
//! ```
//!
//! The result is exactly the table a `[road]` section with those keys would be.

use std::path::Path;

use toml_edit::{Item, TableLike, Value};

use crate::model::Model;
use crate::road::Side;
use crate::road::file::HeightUnit;
use crate::road::iso8608::{self, IsoClass, IsoRoughness};
use crate::road::shapes::Shape;
use crate::road::spec::{FileSpec, IsoSpec, RoadSpec, Segment};
use crate::road::tracks::{DEFAULT_TRACK_WIDTH_M, RightTrack};

use super::diag::Diagnostics;
use super::reader::{Rule, TableReader};

/// The width a coherent right track's coherence model uses, and where it
/// comes from (`roadrig run`: the summary's `track width` line, JSON
/// `coherent_track_width`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackWidth {
    pub track_width_m: f64,
    /// `road.track_width_m` (the preset's, or `--road`'s), `vehicle` (the
    /// lateral distance between its left and right tyres) or `default`.
    pub source: &'static str,
    /// Where it comes from, in words.
    pub note: String,
}

impl TrackWidth {
    /// `2.2 m for the coherent right track, the vehicle's: …`, for the
    /// run's summary.
    pub fn describe(&self) -> String {
        format!(
            "{} m for the coherent right track, {}",
            self.track_width_m, self.note
        )
    }
}

/// The vehicle's track width, m, and how it was found: per axle with tyres
/// on both sides, the mean lateral position of its left tyres less that of
/// its right ones (twin tyres: the middle of the pair), and over several
/// such axles their mean. Err says why there is none (no tyre on a right
/// track, or tyres whose positions put the right ones not to the right).
pub fn vehicle_track_width_m(model: &Model) -> Result<(f64, String), String> {
    let mean_y = |side: Side, axle: Option<&str>| {
        let ys: Vec<f64> = model
            .tyres
            .iter()
            .filter(|t| t.side == side && axle.is_none_or(|a| t.axle == a))
            .map(|t| t.wheel.y_m)
            .collect();
        (!ys.is_empty()).then(|| ys.iter().sum::<f64>() / ys.len() as f64)
    };
    if mean_y(Side::Right, None).is_none() {
        return Err("no tyre of this vehicle is on the right track".into());
    }
    let mut axles: Vec<&str> = Vec::new();
    for t in &model.tyres {
        if !axles.contains(&t.axle.as_str()) {
            axles.push(&t.axle);
        }
    }
    let widths: Vec<(&str, f64)> = axles
        .into_iter()
        .filter_map(|a| {
            Some((
                a,
                mean_y(Side::Left, Some(a))? - mean_y(Side::Right, Some(a))?,
            ))
        })
        .collect();
    let (width, how) = match &widths[..] {
        // Tyres on both sides, but no axle with both: the sides' means.
        [] => {
            let w = mean_y(Side::Left, None).zip(mean_y(Side::Right, None));
            let w = w.map_or(f64::NAN, |(l, r)| l - r);
            (w, format!("its left and right tyres are {w} m apart"))
        }
        [(_, w), rest @ ..] if rest.iter().all(|(_, o)| (o - w).abs() <= 1e-9 * w.abs()) => {
            (*w, format!("its left and right tyres are {w} m apart"))
        }
        all => {
            let w = all.iter().map(|(_, w)| w).sum::<f64>() / all.len() as f64;
            let each: Vec<String> = all.iter().map(|(a, w)| format!("{a} {w} m")).collect();
            (
                w,
                format!("the mean of its axles' tracks ({})", each.join(", ")),
            )
        }
    };
    if width.is_finite() && width > 0.0 {
        Ok((width, how))
    } else {
        Err(format!(
            "the lateral positions (y_m) of its left and right tyres give no positive track width ({how})"
        ))
    }
}

/// A coherent right track's width (see the module docs): the preset's
/// `track_width_m` when given, else the vehicle's, else the default. The
/// spec's right track is given that width.
fn coherent_track_width(
    spec: &mut RoadSpec,
    given: bool,
    vehicle: Option<&Model>,
) -> Option<TrackWidth> {
    let RoadSpec::TwoTrack {
        right: RightTrack::Coherent { track_width_m },
        ..
    } = spec
    else {
        return None;
    };
    let width = if given {
        TrackWidth {
            track_width_m: *track_width_m,
            source: "road.track_width_m",
            note: "as road.track_width_m gives it".into(),
        }
    } else {
        match vehicle.map(vehicle_track_width_m) {
            Some(Ok((w, how))) => TrackWidth {
                track_width_m: w,
                source: "vehicle",
                note: format!("the vehicle's: {how} (road.track_width_m sets another)"),
            },
            Some(Err(why)) => TrackWidth {
                track_width_m: DEFAULT_TRACK_WIDTH_M,
                source: "default",
                note: format!("the default, as {why} (road.track_width_m sets another)"),
            },
            None => TrackWidth {
                track_width_m: DEFAULT_TRACK_WIDTH_M,
                source: "default",
                note: "the default (road.track_width_m sets another)".into(),
            },
        }
    };
    *track_width_m = width.track_width_m;
    Some(width)
}

const KINDS: &[&str] = &[
    "flat", "sine", "step", "iso", "ramp", "bump", "pothole", "cleat", "file", "concat",
];

/// The keys a top-level `[road]` table of `kind` may have (None for an
/// unknown kind).
pub(crate) fn top_keys(kind: &str) -> Option<Vec<&'static str>> {
    KINDS.contains(&kind).then(|| {
        let mut keys = vec!["kind", "length_m", "repeat", "right", "track_width_m"];
        keys.extend(kind_keys(kind));
        keys
    })
}

fn kind_keys(kind: &str) -> &'static [&'static str] {
    match kind {
        "flat" => &[],
        "sine" => &["amplitude_m", "wavelength_m", "frequency_hz", "phase_rad"],
        "step" => &["height_m", "at_m", "rise_m"],
        "iso" => &[
            "class",
            "gd_n0_m3",
            "waviness",
            "seed",
            "spacing_m",
            "n_min_cpm",
            "n_max_cpm",
        ],
        "ramp" => &["height_m", "ramp_length_m", "at_m", "spacing_m"],
        "bump" => &["points", "at_m", "spacing_m"],
        "pothole" => &["depth_m", "pothole_length_m", "at_m", "edge_m", "spacing_m"],
        "cleat" => &["height_m", "cleat_length_m", "at_m", "edge_m", "spacing_m"],
        "file" => &["path", "height_unit", "spacing_m"],
        "concat" => &["segments", "spacing_m"],
        _ => &[],
    }
}

/// Where a step, ramp, bump, pothole or cleat of a whole road is by
/// default, m: ahead of the leading wheels, which start at 0 m (in a concat
/// segment, at the segment's start).
const EVENT_AT_M: f64 = 5.0;

/// Read the `[road]` table, for `vehicle` (whose track width a coherent
/// right track takes when the table gives none: [`TrackWidth`]). Problems
/// go to `d` with positions; None if any.
pub fn read_road(
    t: &mut TableReader<'_>,
    d: &mut Diagnostics,
    base_dir: &Path,
    vehicle: Option<&Model>,
) -> Option<(RoadSpec, Option<TrackWidth>)> {
    let before = d.errors().count();
    let raw = t.raw();
    let (spec, allowed) = read_table(t, d, base_dir, Some(raw), true);
    t.finish(d, &allowed);
    if d.errors().count() > before {
        None
    } else {
        let mut spec = spec?;
        let width = coherent_track_width(&mut spec, t.has("track_width_m"), vehicle);
        Some((spec, width))
    }
}

fn value_text<'t>(t: &TableReader<'_>, d: &'t Diagnostics, key: &str) -> Option<&'t str> {
    let span = t.value_span(key)?;
    d.map.text().get(span)
}

/// Read one road table (top level or a segment). Returns the spec and the
/// keys allowed in this table.
fn read_table<'a>(
    t: &mut TableReader<'a>,
    d: &mut Diagnostics,
    base_dir: &Path,
    raw: Option<&'a dyn TableLike>,
    top: bool,
) -> (Option<RoadSpec>, Vec<&'static str>) {
    let mut allowed: Vec<&'static str> = vec!["kind", "length_m", "repeat"];
    if top {
        allowed.extend(["right", "track_width_m"]);
    }
    let kind = if t.has("kind") {
        t.opt_choice(d, "kind", KINDS)
    } else {
        d.error(
            t.span(),
            format!(
                "[{}] is missing `kind`; one of {}",
                t.path,
                KINDS
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
        None
    };
    let Some(kind) = kind else {
        // still mark the usual keys so that only the kind is reported
        for k in t.keys() {
            t.mark_used(&k);
        }
        return (None, allowed);
    };
    allowed.extend(kind_keys(&kind));
    let length_m = t.opt_f64(d, "length_m", "m", Rule::Positive);
    let repeat_span = t.value_span("repeat");
    let repeat = t.opt_u64(d, "repeat", Rule::Any);
    if repeat == Some(0) {
        d.error(
            repeat_span,
            format!("`{}.repeat` = 0: must be at least 1", t.path),
        );
    }

    // Where an event is unless placed: ahead of the wheels at the top
    // level, at the start of a concat segment (whose length is its own).
    let event_at_m = if top { EVENT_AT_M } else { 0.0 };
    let spec: Option<RoadSpec> = match kind.as_str() {
        "flat" => Some(RoadSpec::Flat),
        "sine" => {
            let amplitude_m = t.f64(d, "amplitude_m", "m", Rule::NonNegative);
            let wavelength_m = t.opt_f64(d, "wavelength_m", "m", Rule::Positive);
            let frequency_hz = t.opt_f64(d, "frequency_hz", "Hz", Rule::Positive);
            let phase_rad = t.opt_f64(d, "phase_rad", "rad", Rule::Any).unwrap_or(0.0);
            if t.has("wavelength_m") == t.has("frequency_hz") {
                d.error(
                    t.span(),
                    format!(
                        "[{}]: a sine road needs exactly one of `wavelength_m` and `frequency_hz`",
                        t.path
                    ),
                );
            }
            amplitude_m.map(|a| RoadSpec::Sine {
                amplitude_m: a,
                wavelength_m,
                frequency_hz,
                phase_rad,
            })
        }
        "step" => {
            let height_m = t.f64(d, "height_m", "m", Rule::Any);
            let at_m = t.opt_f64(d, "at_m", "m", Rule::Any).unwrap_or(event_at_m);
            let rise_m = t.opt_f64(d, "rise_m", "m", Rule::Positive).unwrap_or(0.05);
            height_m.map(|h| RoadSpec::Step {
                at_m,
                height_m: h,
                rise_m,
            })
        }
        "iso" => read_iso(t, d, length_m),
        "ramp" => {
            let height_m = t.f64(d, "height_m", "m", Rule::Any);
            let ramp_length_m = t.f64(d, "ramp_length_m", "m", Rule::Positive);
            let at_m = t.opt_f64(d, "at_m", "m", Rule::Any).unwrap_or(event_at_m);
            let spacing_m = t.opt_f64(d, "spacing_m", "m", Rule::Positive);
            match (height_m, ramp_length_m) {
                (Some(h), Some(l)) => Some(RoadSpec::Shape {
                    shape: Shape::Ramp {
                        at_m,
                        ramp_length_m: l,
                        height_m: h,
                    },
                    spacing_m,
                }),
                _ => None,
            }
        }
        "bump" => {
            let span = t.value_span("points");
            let points = if t.has("points") {
                t.opt_pairs(d, "points", "distance_m, height_m")
            } else {
                d.error(
                    t.span(),
                    format!(
                        "[{}] is missing `points = [[distance_m, height_m], ...]`",
                        t.path
                    ),
                );
                None
            };
            let at_m = t.opt_f64(d, "at_m", "m", Rule::Any).unwrap_or(event_at_m);
            let spacing_m = t.opt_f64(d, "spacing_m", "m", Rule::Positive);
            points.and_then(|points| {
                let shape = Shape::Bump { at_m, points };
                match shape.validate() {
                    Ok(()) => Some(RoadSpec::Shape { shape, spacing_m }),
                    Err(e) => {
                        d.error(span, format!("`{}.points`: {e}", t.path));
                        None
                    }
                }
            })
        }
        "pothole" | "cleat" => {
            let pothole = kind == "pothole";
            let (hkey, lkey) = if pothole {
                ("depth_m", "pothole_length_m")
            } else {
                ("height_m", "cleat_length_m")
            };
            // The sign is the kind's: a raised pothole is a cleat.
            let h = t.f64(d, hkey, "m", Rule::Positive);
            let l = t.f64(d, lkey, "m", Rule::Positive);
            let at_m = t.opt_f64(d, "at_m", "m", Rule::Any).unwrap_or(event_at_m);
            let edge_span = t.value_span("edge_m");
            let edge_m = t
                .opt_f64(d, "edge_m", "m", Rule::NonNegative)
                .unwrap_or(0.0);
            let spacing_m = t.opt_f64(d, "spacing_m", "m", Rule::Positive);
            match (h, l) {
                (Some(h), Some(l)) => {
                    if 2.0 * edge_m > l {
                        d.error(
                            edge_span,
                            format!(
                                "`{}.edge_m` = {edge_m}: must be at most half of `{lkey}` ({} m)",
                                t.path,
                                l / 2.0
                            ),
                        );
                        None
                    } else {
                        let shape = if pothole {
                            Shape::Pothole {
                                at_m,
                                pothole_length_m: l,
                                depth_m: h,
                                edge_m,
                            }
                        } else {
                            Shape::Cleat {
                                at_m,
                                cleat_length_m: l,
                                height_m: h,
                                edge_m,
                            }
                        };
                        Some(RoadSpec::Shape { shape, spacing_m })
                    }
                }
                _ => None,
            }
        }
        "file" => {
            let path_span = t.value_span("path");
            let path = t.str(d, "path");
            let unit = t
                .opt_choice(d, "height_unit", &["m", "mm"])
                .and_then(|u| HeightUnit::from_name(&u));
            let spacing_m = t.opt_f64(d, "spacing_m", "m", Rule::Positive);
            path.and_then(|p| {
                let full = base_dir.join(&p);
                // Read it now so that a bad file is reported with the preset's other problems.
                match crate::road::file::read_tracks(&full, unit) {
                    Ok(_) => Some(RoadSpec::File(FileSpec {
                        path: full,
                        height_unit: unit,
                        spacing_m,
                    })),
                    Err(e) => {
                        d.error(path_span, format!("`{}.path` = \"{p}\": {e}", t.path));
                        None
                    }
                }
            })
        }
        "concat" => read_concat(t, d, base_dir, raw),
        _ => None,
    };

    let mut spec = spec;
    // length_m: ISO keeps its own; other kinds become a one-segment concat at the top.
    if let (Some(s), Some(l)) = (spec.as_ref(), length_m)
        && !matches!(s, RoadSpec::Iso(_))
        && top
    {
        spec = Some(RoadSpec::Concat {
            segments: vec![Segment {
                spec: s.clone(),
                length_m: Some(l),
            }],
            spacing_m: None,
        });
    }
    if let (Some(s), Some(n)) = (spec.as_ref(), repeat)
        && n > 1
    {
        let inner = match (top, length_m, s) {
            (false, Some(l), s) if !matches!(s, RoadSpec::Iso(_)) => RoadSpec::Concat {
                segments: vec![Segment {
                    spec: s.clone(),
                    length_m: Some(l),
                }],
                spacing_m: None,
            },
            _ => s.clone(),
        };
        spec = Some(RoadSpec::Repeat {
            spec: Box::new(inner),
            count: n as usize,
        });
    }

    if top {
        let right = read_right(t, d);
        let width_span = t.value_span("track_width_m");
        let width = t.opt_f64(d, "track_width_m", "m", Rule::Positive);
        let right = match (right, width) {
            (Some(RightTrack::Coherent { .. }), Some(w)) => {
                Some(RightTrack::Coherent { track_width_m: w })
            }
            (r, Some(_)) => {
                d.error(
                    width_span,
                    format!(
                        "`{}.track_width_m` is only used with right = \"coherent\"",
                        t.path
                    ),
                );
                r
            }
            (r, None) => r,
        };
        if let (Some(s), Some(r)) = (spec.as_ref(), right) {
            if matches!(r, RightTrack::Independent | RightTrack::Coherent { .. }) && !has_iso(s) {
                d.error(t.value_span("right"), format!("`{}.right`: independent and coherent right tracks need an ISO road (kind = \"iso\" or ISO segments)", t.path));
            }
            spec = Some(RoadSpec::TwoTrack {
                spec: Box::new(s.clone()),
                right: r,
            });
        }
    }
    (spec, allowed)
}

fn has_iso(s: &RoadSpec) -> bool {
    match s {
        RoadSpec::Iso(_) => true,
        RoadSpec::Concat { segments, .. } => segments.iter().any(|g| has_iso(&g.spec)),
        RoadSpec::Repeat { spec, .. } | RoadSpec::TwoTrack { spec, .. } => has_iso(spec),
        _ => false,
    }
}

fn read_iso(
    t: &mut TableReader<'_>,
    d: &mut Diagnostics,
    length_m: Option<f64>,
) -> Option<RoadSpec> {
    let class_span = t.value_span("class");
    let class = t.opt_str(d, "class");
    let gd = t.opt_f64(d, "gd_n0_m3", "m³", Rule::Positive);
    let waviness = t
        .opt_f64(d, "waviness", "", Rule::Range(0.0, 6.0))
        .unwrap_or(iso8608::DEFAULT_WAVINESS);
    let seed = t.opt_u64(d, "seed", Rule::Any).unwrap_or(1);
    let spacing_m = t
        .opt_f64(d, "spacing_m", "m", Rule::Positive)
        .unwrap_or(iso8608::DEFAULT_SPACING_M);
    let n_min = t
        .opt_f64(d, "n_min_cpm", "cycles/m", Rule::Positive)
        .unwrap_or(iso8608::DEFAULT_N_MIN_CPM);
    let nmax_span = t.value_span("n_max_cpm");
    let n_max = t
        .opt_f64(d, "n_max_cpm", "cycles/m", Rule::Positive)
        .unwrap_or(iso8608::DEFAULT_N_MAX_CPM);
    if t.has("class") && t.has("gd_n0_m3") {
        d.error(
            t.key_span("gd_n0_m3"),
            format!("[{}]: give either `class` or `gd_n0_m3`, not both", t.path),
        );
        return None;
    }
    let (class, gd) = match (class, gd) {
        (Some(c), _) => match IsoClass::from_name(&c) {
            Some(k) => (Some(k), k.gd_n0_m3()),
            None => {
                d.error(
                    class_span,
                    format!(
                        "`{}.class` = \"{c}\": expected an ISO 8608 class \"A\" … \"H\"",
                        t.path
                    ),
                );
                return None;
            }
        },
        (None, Some(g)) => (None, g),
        (None, None) => {
            if !t.has("gd_n0_m3") {
                d.error(
                    t.span(),
                    format!(
                        "[{}]: an ISO road needs `class` (\"A\"…\"H\") or `gd_n0_m3` (m³)",
                        t.path
                    ),
                );
            }
            return None;
        }
    };
    let nyq = 0.5 / spacing_m;
    if n_max <= n_min {
        d.error(
            nmax_span,
            format!(
                "`{}.n_max_cpm` = {n_max}: must be greater than `n_min_cpm` = {n_min} cycles/m",
                t.path
            ),
        );
        return None;
    }
    if n_min >= nyq {
        d.error(t.value_span("n_min_cpm").or(t.span()), format!("`{}.n_min_cpm` = {n_min}: at or above the Nyquist frequency {nyq} cycles/m of `spacing_m` = {spacing_m}", t.path));
        return None;
    }
    let roughness = IsoRoughness {
        gd_n0_m3: gd,
        waviness,
        n_min_cpm: n_min,
        n_max_cpm: n_max,
    };
    Some(RoadSpec::Iso(IsoSpec {
        roughness,
        class,
        seed,
        spacing_m,
        length_m,
    }))
}

fn read_right(t: &mut TableReader<'_>, d: &mut Diagnostics) -> Option<RightTrack> {
    if !t.has("right") {
        return None;
    }
    if t.holds_table("right") {
        let mut r = t.opt_table(d, "right")?;
        let shift = r.f64(d, "shift_s", "s", Rule::Any);
        r.finish(d, &["shift_s"]);
        return shift.map(|s| RightTrack::Shift { shift_s: s });
    }
    let span = t.value_span("right");
    let s = t.opt_str(d, "right")?;
    match s.as_str() {
        "same" => Some(RightTrack::Same),
        "independent" => Some(RightTrack::Independent),
        "coherent" => Some(RightTrack::Coherent {
            track_width_m: DEFAULT_TRACK_WIDTH_M,
        }),
        _ => {
            d.error(span, format!("`{}.right` = \"{s}\": expected \"same\", \"independent\", \"coherent\" or {{shift_s = 0.1}}", t.path));
            None
        }
    }
}

fn read_concat<'a>(
    t: &mut TableReader<'a>,
    d: &mut Diagnostics,
    base_dir: &Path,
    raw: Option<&'a dyn TableLike>,
) -> Option<RoadSpec> {
    let spacing_m = t.opt_f64(d, "spacing_m", "m", Rule::Positive);
    if !t.has("segments") {
        d.error(
            t.span(),
            format!(
                "[{}] is missing `segments = [{{kind = ..., length_m = ...}}, ...]`",
                t.path
            ),
        );
        return None;
    }
    let span = t.value_span("segments");
    t.mark_used("segments");
    let Some(item) = raw.and_then(|r| r.get("segments")) else {
        d.error(
            span,
            format!("`{}.segments` could not be read here", t.path),
        );
        return None;
    };
    let mut tables: Vec<(&'a dyn TableLike, Option<std::ops::Range<usize>>)> = Vec::new();
    match item {
        Item::ArrayOfTables(a) => {
            for tb in a.iter() {
                tables.push((tb as &dyn TableLike, tb.span()));
            }
        }
        Item::Value(Value::Array(a)) => {
            for v in a.iter() {
                match v.as_inline_table() {
                    Some(it) => tables.push((it as &dyn TableLike, it.span())),
                    None => {
                        d.error(v.span().or(span.clone()), format!("`{}.segments`: {} is not a table like {{kind = \"flat\", length_m = 100}}", t.path, v.to_string().trim()));
                        return None;
                    }
                }
            }
        }
        _ => {
            d.error(
                span,
                format!("`{}.segments`: expected an array of tables", t.path),
            );
            return None;
        }
    }
    if tables.is_empty() {
        d.error(span, format!("`{}.segments` is empty", t.path));
        return None;
    }
    let mut segments = Vec::new();
    let mut ok = true;
    for (i, (tb, sp)) in tables.into_iter().enumerate() {
        let mut r = TableReader::new(tb, format!("{}.segments[{}]", t.path, i + 1), sp);
        let seg_len = peek_length(&r, d);
        let (seg_path, seg_span) = (r.path.clone(), r.span());
        let (spec, allowed) = read_table(&mut r, d, base_dir, Some(tb), false);
        r.finish(d, &allowed);
        match spec {
            Some(s) => {
                let needs = matches!(
                    s,
                    RoadSpec::Flat | RoadSpec::Sine { .. } | RoadSpec::Step { .. }
                ) || matches!(&s, RoadSpec::Iso(iso) if iso.length_m.is_none());
                if needs && seg_len.is_none() {
                    d.error(
                        seg_span,
                        format!(
                            "[{seg_path}]: {} segment needs `length_m`",
                            crate::suggest::with_article(label_kind(&s))
                        ),
                    );
                    ok = false;
                }
                // Repeat wraps its own length; others carry it on the segment.
                let length_m = if matches!(s, RoadSpec::Repeat { .. }) {
                    None
                } else {
                    seg_len
                };
                segments.push(Segment { spec: s, length_m });
            }
            None => ok = false,
        }
    }
    if ok {
        Some(RoadSpec::Concat {
            segments,
            spacing_m,
        })
    } else {
        None
    }
}

fn label_kind(s: &RoadSpec) -> &'static str {
    match s {
        RoadSpec::Flat => "flat",
        RoadSpec::Sine { .. } => "sine",
        RoadSpec::Step { .. } => "step",
        RoadSpec::Iso(_) => "iso",
        _ => "road",
    }
}

/// The segment's `length_m` if it is a valid positive number (without marking it read).
fn peek_length(r: &TableReader<'_>, d: &Diagnostics) -> Option<f64> {
    let text = value_text(r, d, "length_m")?;
    let v: f64 = text.trim().replace('_', "").parse().ok()?;
    (v.is_finite() && v > 0.0).then_some(v)
}

/// Makes the relative file paths of a road table (its own `path` and its
/// segments') relative to `dir` instead of the preset's folder: for
/// `--road SPEC`, whose paths are the shell's.
pub fn anchor_paths(t: &mut toml_edit::Table, dir: &Path) {
    fn anchor(path: &mut toml_edit::Value, dir: &Path) {
        if let Some(p) = path.as_str().filter(|p| Path::new(p).is_relative()) {
            *path = toml_edit::Value::from(dir.join(p).display().to_string());
        }
    }
    fn segments(v: &mut toml_edit::Value, dir: &Path) {
        if let Some(a) = v.as_array_mut() {
            for seg in a.iter_mut().filter_map(|s| s.as_inline_table_mut()) {
                if let Some(p) = seg.get_mut("path") {
                    anchor(p, dir);
                }
                if let Some(inner) = seg.get_mut("segments") {
                    segments(inner, dir);
                }
            }
        }
    }
    if let Some(p) = t.get_mut("path").and_then(|p| p.as_value_mut()) {
        anchor(p, dir);
    }
    if let Some(s) = t.get_mut("segments").and_then(|s| s.as_value_mut()) {
        segments(s, dir);
    }
}

/// `--road SPEC` → the `[road]` table it stands for (syntax in the module docs).
pub fn road_spec_to_table(spec: &str) -> Result<toml_edit::Table, String> {
    let spec = spec.trim();
    let (kind, rest) = match spec.split_once(':') {
        Some((k, r)) => (k.trim(), r),
        None => (spec, ""),
    };
    if kind.is_empty() {
        return Err(format!(
            "`{spec}`: expected KIND[:key=value,...], e.g. iso:class=C,seed=7 (kinds: {})",
            KINDS.join(", ")
        ));
    }
    let mut t = toml_edit::Table::new();
    t.insert("kind", toml_edit::value(kind));
    for part in split_top(rest)? {
        let part = part.trim();
        if part.is_empty() {
            continue;
        }
        let (k, v) = part
            .split_once('=')
            .ok_or_else(|| format!("`{part}` is not key=value"))?;
        let k = k.trim();
        if k.is_empty()
            || !k
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(format!(
                "`{k}` is not a valid key (letters, digits, `_`, `-`)"
            ));
        }
        if t.contains_key(k) {
            return Err(format!("`{k}` is given twice"));
        }
        t.insert(k, Item::Value(spec_value(v.trim())));
    }
    Ok(t)
}

/// A SPEC value: TOML when it parses, else a string.
fn spec_value(v: &str) -> Value {
    match v.parse::<Value>() {
        Ok(val) => val.decorated(" ", ""),
        Err(_) => Value::from(v).decorated(" ", ""),
    }
}

/// Split on commas outside brackets, braces and quotes.
fn split_top(s: &str) -> Result<Vec<&str>, String> {
    let mut out = Vec::new();
    let mut depth: i32 = 0;
    let mut quote: Option<char> = None;
    let mut start = 0;
    for (i, c) in s.char_indices() {
        match quote {
            Some(q) => {
                if c == q {
                    quote = None;
                }
            }
            None => match c {
                '"' | '\'' => quote = Some(c),
                '[' | '{' => depth += 1,
                ']' | '}' => {
                    depth -= 1;
                    if depth < 0 {
                        return Err(format!("unbalanced `{c}` in `{s}`"));
                    }
                }
                ',' if depth == 0 => {
                    out.push(&s[start..i]);
                    start = i + 1;
                }
                _ => {}
            },
        }
    }
    if depth != 0 || quote.is_some() {
        return Err(format!("unbalanced brackets or quotes in `{s}`"));
    }
    out.push(&s[start..]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset::diag::SourceMap;

    fn read(text: &str) -> (Option<RoadSpec>, Vec<String>) {
        let map = SourceMap::new("p.toml", text);
        let mut d = Diagnostics::new(map);
        let doc = toml_edit::Document::parse(text.to_string()).unwrap();
        let mut top = TableReader::new(doc.as_table(), "", None);
        let mut r = top.opt_table(&mut d, "road").unwrap();
        let spec = read_road(&mut r, &mut d, Path::new("."), None).map(|(s, _)| s);
        (spec, d.items.iter().map(|i| i.to_string()).collect())
    }

    #[test]
    fn reads_iso_with_right_track() {
        let (s, e) =
            read("[road]\nkind = \"iso\"\nclass = \"C\"\nseed = 7\nright = {shift_s = 0.1}\n");
        assert!(e.is_empty(), "{e:?}");
        match s.unwrap() {
            RoadSpec::TwoTrack { spec, right } => {
                assert_eq!(right, RightTrack::Shift { shift_s: 0.1 });
                assert_eq!(*spec, RoadSpec::Iso(IsoSpec::class(IsoClass::C, 7)));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn reads_concat_inline_and_array_of_tables() {
        let (s, e) = read(
            "[road]\nkind = \"concat\"\nsegments = [{kind = \"flat\", length_m = 200}, {kind = \"iso\", class = \"D\", length_m = 300}]\n",
        );
        assert!(e.is_empty(), "{e:?}");
        let RoadSpec::Concat { segments, .. } = s.unwrap() else {
            panic!()
        };
        assert_eq!(segments.len(), 2);
        assert_eq!(segments[1].length_m, Some(300.0));
        let (s, e) = read(
            "[road]\nkind = \"concat\"\n[[road.segments]]\nkind = \"flat\"\nlength_m = 10\n[[road.segments]]\nkind = \"cleat\"\nheight_m = 0.02\ncleat_length_m = 0.02\n",
        );
        assert!(e.is_empty(), "{e:?}");
        let RoadSpec::Concat { segments, .. } = s.unwrap() else {
            panic!()
        };
        assert_eq!(segments.len(), 2);
    }

    #[test]
    fn errors_have_positions() {
        let (s, e) = read("[road]\nkind = \"iso\"\nclass = \"Q\"\nsede = 3\n");
        assert!(s.is_none());
        assert!(
            e.iter()
                .any(|m| m.starts_with("p.toml:3:9") && m.contains("class")),
            "{e:?}"
        );
        assert!(
            e.iter()
                .any(|m| m.starts_with("p.toml:4:1") && m.contains("did you mean `seed`")),
            "{e:?}"
        );
        let (_, e) = read(
            "[road]\nkind = \"concat\"\nsegments = [{kind = \"flat\"}, {kind = \"iso\", class = \"C\", length_m = -1}]\n",
        );
        assert!(e.iter().any(|m| m.contains("needs `length_m`")), "{e:?}");
        assert!(
            e.iter()
                .any(|m| m.starts_with("p.toml:3:") && m.contains("length_m")),
            "{e:?}"
        );
        let (_, e) = read("[road]\nkind = \"bump\"\npoints = [[0, 0], [0, 0.1]]\n");
        assert!(
            e.iter()
                .any(|m| m.starts_with("p.toml:3:10") && m.contains("does not increase")),
            "{e:?}"
        );
    }

    /// Events lie ahead of the leading wheels (which start at 0 m, at rest)
    /// unless placed; a pothole or cleat of the wrong sign is refused at
    /// its value.
    #[test]
    fn events_start_ahead_and_have_their_kinds_sign() {
        for kind in [
            "kind = \"pothole\"\ndepth_m = 0.05\npothole_length_m = 0.3",
            "kind = \"cleat\"\nheight_m = 0.02\ncleat_length_m = 0.1",
            "kind = \"ramp\"\nheight_m = 0.02\nramp_length_m = 0.5",
            "kind = \"bump\"\npoints = [[0, 0], [0.1, 0.05], [0.6, 0]]",
            "kind = \"step\"\nheight_m = 0.02",
        ] {
            let (spec, e) = read(&format!("[road]\n{kind}\n"));
            assert!(e.is_empty(), "{e:?}");
            let road = spec.unwrap().build(20.0, 20.0).unwrap();
            for x in [-1.0, 0.0, 4.9] {
                assert_eq!(road.left.eval(x), (0.0, 0.0), "{kind} at {x} m");
            }
            let hit = (50..70).any(|i| road.left.eval(i as f64 * 0.1).0 != 0.0);
            assert!(hit, "{kind}: nothing from 5 m on");
        }
        // In a concat segment an event starts at the segment's start: a
        // short segment keeps it.
        let (spec, e) = read(
            "[road]\nkind = \"concat\"\nsegments = [{kind = \"flat\", length_m = 10}, {kind = \"pothole\", depth_m = 0.03, pothole_length_m = 0.3, length_m = 2}]\n",
        );
        assert!(e.is_empty(), "{e:?}");
        let road = spec.unwrap().build(20.0, 12.0).unwrap();
        assert!(
            (road.left.eval(10.15).0 + 0.03).abs() < 1e-9,
            "{:?}",
            road.left.eval(10.15)
        );
        let (s, e) = read("[road]\nkind = \"pothole\"\ndepth_m = -0.05\npothole_length_m = 0.3\n");
        assert!(s.is_none());
        assert!(
            e.iter()
                .any(|m| m.starts_with("p.toml:3:11") && m.contains("must be positive")),
            "{e:?}"
        );
    }

    #[test]
    fn spec_strings() {
        let t = road_spec_to_table("iso:class=C,seed=7").unwrap();
        assert_eq!(t.get("kind").unwrap().as_str(), Some("iso"));
        assert_eq!(t.get("class").unwrap().as_str(), Some("C"));
        assert_eq!(t.get("seed").unwrap().as_integer(), Some(7));
        let t = road_spec_to_table("bump:points=[[0,0],[0.1,0.05]],at_m=2,right={shift_s=0.1}")
            .unwrap();
        assert_eq!(t.get("points").unwrap().as_array().unwrap().len(), 2);
        assert!(t.get("right").unwrap().as_inline_table().is_some());
        let mut t = road_spec_to_table("file:path=prof.csv").unwrap();
        assert_eq!(t.get("path").unwrap().as_str(), Some("prof.csv"));
        anchor_paths(&mut t, Path::new("/here"));
        assert_eq!(t.get("path").unwrap().as_str(), Some("/here/prof.csv"));
        let mut t = road_spec_to_table(
            "concat:segments=[{kind=\"file\",path=\"a.csv\"},{kind=\"file\",path=\"/abs/b.csv\"},{kind=\"flat\",length_m=5}]",
        )
        .unwrap();
        anchor_paths(&mut t, Path::new("/here"));
        let segs = t.get("segments").unwrap().as_array().unwrap();
        let path = |i: usize| {
            segs.get(i)
                .unwrap()
                .as_inline_table()
                .unwrap()
                .get("path")
                .map(|p| p.as_str().unwrap().to_string())
        };
        assert_eq!(path(0).as_deref(), Some("/here/a.csv"));
        assert_eq!(path(1).as_deref(), Some("/abs/b.csv"));
        assert_eq!(path(2), None);
        assert!(road_spec_to_table("iso:class").is_err());
        assert!(road_spec_to_table("iso:a=[1,2").is_err());
        assert!(road_spec_to_table(":x=1").is_err());
        // round trip through a document: same as a [road] table
        let mut doc = toml_edit::DocumentMut::new();
        doc.insert(
            "road",
            Item::Table(road_spec_to_table("sine:amplitude_m=0.01,frequency_hz=1").unwrap()),
        );
        let (s, e) = read(&doc.to_string());
        assert!(e.is_empty(), "{e:?}");
        assert!(matches!(s, Some(RoadSpec::Sine { frequency_hz: Some(f), .. }) if f == 1.0));
    }
}
