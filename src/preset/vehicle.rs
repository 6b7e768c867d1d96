//! The `[vehicle]` table: bodies, springs, dampers and tyres → [`Model`].
//!
//! ```toml
//! [vehicle]
//! gravity_mps2 = 9.81
//! [vehicle.bodies.sprung]      # kind = "point" (heave) or "rigid" (heave + pitch/roll)
//! role = "sprung"              # cabin | sprung | unsprung | pavement
//! mass_kg = 2750
//! [vehicle.springs.suspension]
//! between = ["sprung", "unsprung"]   # upper, lower ("ground" allowed)
//! stiffness_npm = 300000             # linear; add bump_/rebound_ keys for stops; or rate_by_load for air
//! [vehicle.dampers.suspension]
//! between = ["sprung", "unsprung"]
//! compression_nspm = 2000            # or coefficient_nspm, or table = [[v_mps, f_n], ...]
//! extension_nspm = 20000
//! [vehicle.tyres.front]
//! wheel = "unsprung"
//! stiffness_npm = 1.0e6
//! damping_nspm = 500
//! ```

use crate::model::{
    Attach, BodyRole, CamParams, Damper, DamperLaw, DamperRole, Model, ModelBuilder, Spring,
    SpringLaw, Tyre,
};
use crate::road::Side;

use super::diag::Diagnostics;
use super::reader::{Rule, TableReader};

const BODY_KEYS: &[&str] = &[
    "kind",
    "role",
    "mass_kg",
    "pitch_inertia_kgm2",
    "roll_inertia_kgm2",
    "x_m",
    "y_m",
    "z_m",
    "size_m",
];
const SPRING_KEYS: &[&str] = &[
    "between",
    "at_m",
    "stiffness_npm",
    "bump_clearance_m",
    "bump_stiffness_npm",
    "rebound_clearance_m",
    "rebound_stiffness_npm",
    "rate_by_load",
    "count",
];
const DAMPER_KEYS: &[&str] = &[
    "between",
    "at_m",
    "role",
    "coefficient_nspm",
    "compression_nspm",
    "extension_nspm",
    "table",
    "count",
    "curve_note",
];
const TYRE_KEYS: &[&str] = &[
    "wheel",
    "pavement",
    "at_m",
    "axle",
    "side",
    "stiffness_npm",
    "damping_nspm",
    "radius_m",
    "count",
    "enveloping",
];

struct BodyRef {
    name: String,
    index: usize,
    rigid: bool,
}

pub fn read_vehicle(v: &mut TableReader<'_>, d: &mut Diagnostics, name: &str) -> Option<Model> {
    let gravity = v
        .opt_f64(d, "gravity_mps2", "m/s²", Rule::Positive)
        .unwrap_or(9.81);
    let mut b = ModelBuilder::default();
    let mut refs: Vec<BodyRef> = Vec::new();
    let bodies_span = v.span();
    for (bname, mut t) in v.named_tables(d, "bodies") {
        if bname == "ground" {
            d.error(
                t.span(),
                "`ground` is reserved for the fixed ground; name the body differently",
            );
        }
        let kind = t
            .opt_choice(d, "kind", &["point", "rigid"])
            .unwrap_or_else(|| "point".into());
        let role = match t
            .opt_choice(d, "role", &["cabin", "sprung", "unsprung", "pavement"])
            .as_deref()
        {
            Some("cabin") => BodyRole::Cabin,
            Some("unsprung") => BodyRole::Unsprung,
            Some("pavement") => BodyRole::Pavement,
            Some("sprung") => BodyRole::Sprung,
            _ => guess_role(&bname),
        };
        let mass = t.f64(d, "mass_kg", "kg", Rule::Positive);
        let (pitch, roll) = if kind == "rigid" {
            let p = t.opt_f64(d, "pitch_inertia_kgm2", "kg m²", Rule::Positive);
            let r = t.opt_f64(d, "roll_inertia_kgm2", "kg m²", Rule::Positive);
            if p.is_none()
                && r.is_none()
                && !t.has("pitch_inertia_kgm2")
                && !t.has("roll_inertia_kgm2")
            {
                d.error(
                    t.span(),
                    format!(
                        "rigid body `{bname}` needs `pitch_inertia_kgm2` and/or `roll_inertia_kgm2`"
                    ),
                );
            }
            (p, r)
        } else {
            for k in ["pitch_inertia_kgm2", "roll_inertia_kgm2"] {
                if t.has(k) {
                    d.error(
                        t.key_span(k),
                        format!(
                            "`{}.{k}`: only a body with kind = \"rigid\" rotates",
                            t.path
                        ),
                    );
                    t.mark_used(k);
                }
            }
            (None, None)
        };
        let x = t.opt_f64(d, "x_m", "m", Rule::Any).unwrap_or(0.0);
        let y = t.opt_f64(d, "y_m", "m", Rule::Any).unwrap_or(0.0);
        let default_z = match role {
            BodyRole::Cabin => 2.7,
            BodyRole::Sprung => 1.3,
            BodyRole::Unsprung => 0.5,
            BodyRole::Pavement => -0.3,
        };
        let z = t.opt_f64(d, "z_m", "m", Rule::Any).unwrap_or(default_z);
        let span = t.value_span("size_m");
        let size = match t.opt_f64_array(d, "size_m", "m") {
            Some(s) if s.len() == 3 && s.iter().all(|v| *v > 0.0) => [s[0], s[1], s[2]],
            Some(s) => {
                d.error(
                    span,
                    format!(
                        "`{}.size_m` = {s:?}: expected [length, width, height] in m, all > 0",
                        t.path
                    ),
                );
                [1.0; 3]
            }
            None => default_size(role, kind == "rigid"),
        };
        t.finish(d, BODY_KEYS);
        // A body with a bad mass is still registered (the error is already
        // reported), so that elements naming it don't add false errors.
        let index = b.body(
            &bname,
            role,
            mass.unwrap_or(1.0),
            pitch,
            roll,
            [x, y, z],
            size,
        );
        refs.push(BodyRef {
            name: bname,
            index,
            rigid: kind == "rigid",
        });
    }
    if refs.is_empty() && !d.has_errors() {
        d.error(
            bodies_span.clone(),
            "the vehicle has no bodies: add [vehicle.bodies.NAME] tables",
        );
    }

    let find =
        |d: &mut Diagnostics, t: &TableReader, key: &str, name: &str| -> Option<Option<usize>> {
            if name == "ground" {
                return Some(None);
            }
            match refs.iter().find(|r| r.name == name) {
                Some(r) => Some(Some(r.index)),
                None => {
                    let known: Vec<&str> = refs.iter().map(|r| r.name.as_str()).collect();
                    d.error(
                        t.value_span(key),
                        format!(
                            "`{}.{key}`: no body named `{name}`; bodies: {}, or `ground`",
                            t.path,
                            known.join(", ")
                        ),
                    );
                    None
                }
            }
        };
    // The attachment point of an element between `upper` and `lower`: `at_m`
    // if given, else the position of the end that is a point mass.
    let attach_points = |d: &mut Diagnostics,
                         t: &mut TableReader,
                         upper: Option<usize>,
                         lower: Option<usize>,
                         b: &ModelBuilder|
     -> Option<(Attach, Attach)> {
        let span = t.value_span("at_m");
        let at = t.opt_f64_array(d, "at_m", "m");
        let (x, y) = match at {
            Some(a) if a.len() == 2 => (a[0], a[1]),
            Some(a) => {
                d.error(span, format!("`{}.at_m` = {a:?}: expected [x, y] in m (forward, left of the CG reference)", t.path));
                return None;
            }
            None => {
                let is_rigid = |i: Option<usize>| {
                    i.is_some_and(|i| refs.iter().any(|r| r.index == i && r.rigid))
                };
                let pick = [upper, lower]
                    .into_iter()
                    .flatten()
                    .find(|&i| !is_rigid(Some(i)))
                    .or(upper.or(lower));
                match pick {
                    Some(i) if !is_rigid(Some(i)) => {
                        (b.bodies[i].position_m[0], b.bodies[i].position_m[1])
                    }
                    _ => {
                        d.error(
                            t.span(),
                            format!("[{}] joins rigid bodies: give `at_m = [x, y]`", t.path),
                        );
                        return None;
                    }
                }
            }
        };
        let mk = |i: Option<usize>| match i {
            Some(i) => Attach::on(&b.bodies, i, x, y),
            None => Attach::ground(x, y),
        };
        Some((mk(upper), mk(lower)))
    };

    let mut springs = Vec::new();
    for (sname, mut t) in v.named_tables(d, "springs") {
        let Some((upper, lower)) = read_between(d, &mut t, &find) else {
            // The element is unusable; don't report its other keys as unknown.
            SPRING_KEYS.iter().for_each(|k| t.mark_used(k));
            t.finish(d, SPRING_KEYS);
            continue;
        };
        let count = t.opt_f64(d, "count", "", Rule::Positive).unwrap_or(1.0);
        let k = t.opt_f64(d, "stiffness_npm", "N/m", Rule::Positive);
        let span = t.value_span("rate_by_load");
        let air = t.opt_pairs(d, "rate_by_load", "load_kg, stiffness_npm");
        let bump = (
            t.opt_f64(d, "bump_clearance_m", "m", Rule::Positive),
            t.opt_f64(d, "bump_stiffness_npm", "N/m", Rule::NonNegative),
        );
        let rebound = (
            t.opt_f64(d, "rebound_clearance_m", "m", Rule::Positive),
            t.opt_f64(d, "rebound_stiffness_npm", "N/m", Rule::NonNegative),
        );
        // A law key given with a bad value has its own error already.
        let bad_value =
            (k.is_none() && t.has("stiffness_npm")) || (air.is_none() && t.has("rate_by_load"));
        // A stop needs its clearance and its stiffness: one alone would do
        // nothing.
        let mut stops_ok = true;
        for (side, (clearance, stiffness)) in [("bump", bump), ("rebound", rebound)] {
            if clearance.is_some() != stiffness.is_some() {
                let (given, missing) = if clearance.is_some() {
                    ("clearance_m", "stiffness_npm")
                } else {
                    ("stiffness_npm", "clearance_m")
                };
                d.error(
                    t.value_span(&format!("{side}_{given}")),
                    format!(
                        "[{}]: `{side}_{given}` needs `{side}_{missing}` too: a stop is a clearance (m) and the stiffness (N/m) beyond it",
                        t.path
                    ),
                );
                stops_ok = false;
            }
        }
        let has_stops = [bump.0, bump.1, rebound.0, rebound.1]
            .iter()
            .any(Option::is_some);
        if has_stops && air.is_some() {
            d.error(
                span.clone(),
                format!(
                    "[{}]: bump and rebound stops are for a spring with `stiffness_npm`, not an air spring (`rate_by_load`): give the stops a spring of their own between the same bodies",
                    t.path
                ),
            );
            stops_ok = false;
        }
        let law = match (k, air) {
            _ if bad_value || !stops_ok => None,
            (Some(_), Some(_)) => {
                d.error(
                    span,
                    format!(
                        "[{}]: give `stiffness_npm` or `rate_by_load`, not both",
                        t.path
                    ),
                );
                None
            }
            (None, Some(points)) => {
                let ok = !points.is_empty()
                    && points.windows(2).all(|w| w[1].0 > w[0].0)
                    && points.iter().all(|p| p.0 > 0.0 && p.1 > 0.0);
                if !ok {
                    d.error(span, format!("`{}.rate_by_load`: expected [[load_kg, stiffness_npm], ...] with increasing positive loads and positive rates", t.path));
                    None
                } else {
                    // The table is one spring's: `count` of them carry
                    // `count` times the load at `count` times the rate.
                    let g = gravity;
                    Some(SpringLaw::Air {
                        rate_by_load: points
                            .iter()
                            .map(|(m, k)| (m * g * count, k * count))
                            .collect(),
                        stiffness_npm: 0.0,
                    })
                }
            }
            (Some(k), None) => {
                let k = k * count;
                if bump.0.is_some()
                    || bump.1.is_some()
                    || rebound.0.is_some()
                    || rebound.1.is_some()
                {
                    let inf = f64::INFINITY;
                    Some(SpringLaw::Stops {
                        stiffness_npm: k,
                        bump_clearance_m: bump.0.unwrap_or(inf),
                        bump_stiffness_npm: bump.1.unwrap_or(0.0) * count,
                        rebound_clearance_m: rebound.0.unwrap_or(inf),
                        rebound_stiffness_npm: rebound.1.unwrap_or(0.0) * count,
                        bump_at_m: -inf,
                        rebound_at_m: inf,
                    })
                } else {
                    Some(SpringLaw::Linear { stiffness_npm: k })
                }
            }
            (None, None) => {
                d.error(
                    t.span(),
                    format!(
                        "[{}] is missing `stiffness_npm` (N/m) or `rate_by_load`",
                        t.path
                    ),
                );
                None
            }
        };
        let points = attach_points(d, &mut t, upper, lower, &b);
        t.finish(d, SPRING_KEYS);
        if let (Some(law), Some((u, l))) = (law, points) {
            springs.push(Spring {
                name: sname,
                upper: u,
                lower: l,
                law,
            });
        }
    }

    let mut dampers = Vec::new();
    for (dname, mut t) in v.named_tables(d, "dampers") {
        let Some((upper, lower)) = read_between(d, &mut t, &find) else {
            // The element is unusable; don't report its other keys as unknown.
            DAMPER_KEYS.iter().for_each(|k| t.mark_used(k));
            t.finish(d, DAMPER_KEYS);
            continue;
        };
        let count = t.opt_f64(d, "count", "", Rule::Positive).unwrap_or(1.0);
        let _ = t.opt_str(d, "curve_note");
        let role_default = match (upper, lower) {
            (Some(u), _) if b.bodies[u].role == BodyRole::Cabin => DamperRole::Cabin,
            (Some(u), _) if b.bodies[u].role == BodyRole::Pavement => DamperRole::Pavement,
            (_, None) if upper.is_some_and(|u| b.bodies[u].role == BodyRole::Pavement) => {
                DamperRole::Pavement
            }
            _ => DamperRole::Suspension,
        };
        let role = match t
            .opt_choice(d, "role", &["suspension", "cabin", "pavement", "other"])
            .as_deref()
        {
            Some("suspension") => DamperRole::Suspension,
            Some("cabin") => DamperRole::Cabin,
            Some("pavement") => DamperRole::Pavement,
            Some("other") => DamperRole::Other,
            _ => role_default,
        };
        let c = t.opt_f64(d, "coefficient_nspm", "N s/m", Rule::NonNegative);
        let cc = t.opt_f64(d, "compression_nspm", "N s/m", Rule::NonNegative);
        let ce = t.opt_f64(d, "extension_nspm", "N s/m", Rule::NonNegative);
        let tspan = t.value_span("table");
        let table = t.opt_pairs(d, "table", "velocity_mps, force_n");
        // A law key given with a bad value has its own error already.
        let bad_value = (c.is_none() && t.has("coefficient_nspm"))
            || (cc.is_none() && t.has("compression_nspm"))
            || (ce.is_none() && t.has("extension_nspm"))
            || (table.is_none() && t.has("table"));
        let law = match (c, cc, ce, table) {
            _ if bad_value => None,
            (Some(c), None, None, None) => Some(DamperLaw::Linear {
                coefficient_nspm: c * count,
            }),
            (None, Some(cc), Some(ce), None) => Some(DamperLaw::Asymmetric {
                compression_nspm: cc * count,
                extension_nspm: ce * count,
            }),
            (None, None, None, Some(points)) => {
                let ok = points.len() >= 2
                    && points
                        .windows(2)
                        .all(|w| w[1].0 > w[0].0 && w[1].1 >= w[0].1)
                    && points.iter().all(|(v, f)| v * f >= 0.0);
                if ok {
                    let mut pts = points.clone();
                    if !pts.iter().any(|p| p.0 == 0.0) {
                        pts.push((0.0, 0.0));
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    }
                    Some(DamperLaw::Table {
                        velocity_mps: pts.iter().map(|p| p.0).collect(),
                        force_n: pts.iter().map(|p| p.1 * count).collect(),
                    })
                } else {
                    d.error(tspan, format!("`{}.table`: expected [[velocity_mps, force_n], ...] with increasing velocities, forces not decreasing, and force of the same sign as velocity (extension positive)", t.path));
                    None
                }
            }
            (None, None, None, None) => {
                d.error(t.span(), format!("[{}] needs `coefficient_nspm`, or `compression_nspm` and `extension_nspm`, or `table`", t.path));
                None
            }
            _ => {
                d.error(t.span(), format!("[{}]: give exactly one damper law: `coefficient_nspm`, or `compression_nspm` + `extension_nspm`, or `table`", t.path));
                None
            }
        };
        let points = attach_points(d, &mut t, upper, lower, &b);
        t.finish(d, DAMPER_KEYS);
        if let (Some(law), Some((u, l))) = (law, points) {
            dampers.push(Damper {
                name: dname,
                role,
                upper: u,
                lower: l,
                law,
            });
        }
    }

    let mut tyres = Vec::new();
    for (tname, mut t) in v.named_tables(d, "tyres") {
        let wheel = t
            .str(d, "wheel")
            .and_then(|w| find(d, &t, "wheel", &w))
            .flatten();
        if t.value_span("wheel").is_some() && wheel.is_none() && !d.has_errors() {
            d.error(
                t.value_span("wheel"),
                format!(
                    "`{}.wheel`: a tyre needs a wheel body, not the ground",
                    t.path
                ),
            );
        }
        let pavement = match t.opt_str(d, "pavement") {
            Some(p) => find(d, &t, "pavement", &p).flatten(),
            None => None,
        };
        let count = t.opt_f64(d, "count", "", Rule::Positive).unwrap_or(1.0);
        let k = t.f64(d, "stiffness_npm", "N/m", Rule::Positive);
        let c = t
            .opt_f64(d, "damping_nspm", "N s/m", Rule::NonNegative)
            .unwrap_or(0.0);
        let radius = t.opt_f64(d, "radius_m", "m", Rule::Positive).unwrap_or(0.5);
        let axle = t.opt_str(d, "axle").unwrap_or_else(|| tname.clone());
        let span = t.value_span("at_m");
        let at = t.opt_f64_array(d, "at_m", "m");
        let side_s = t.opt_choice(d, "side", &["left", "right"]);
        let envelope = read_envelope(&mut t, d, radius);
        t.finish(d, TYRE_KEYS);
        let Some(w) = wheel else { continue };
        let (x, y) = match at {
            Some(a) if a.len() == 2 => (a[0], a[1]),
            Some(a) => {
                d.error(span, format!("`at_m` = {a:?}: expected [x, y] in m"));
                continue;
            }
            None => (b.bodies[w].position_m[0], b.bodies[w].position_m[1]),
        };
        let side = match side_s.as_deref() {
            Some("right") => Side::Right,
            Some("left") => Side::Left,
            _ if y < 0.0 => Side::Right,
            _ => Side::Left,
        };
        let wheel_at = Attach::on(&b.bodies, w, x, y);
        let pav_at = pavement.map(|p| Attach::on(&b.bodies, p, x, y));
        if let Some(k) = k {
            tyres.push(Tyre {
                name: tname,
                axle,
                wheel: wheel_at,
                pavement: pav_at,
                stiffness_npm: k * count,
                damping_nspm: c * count,
                side,
                lag_m: 0.0,
                radius_m: radius,
                envelope,
            });
        }
    }
    if tyres.is_empty() && !d.has_errors() {
        d.error(
            bodies_span,
            "the vehicle has no tyres: add [vehicle.tyres.NAME] with `wheel = \"...\"`",
        );
    }
    // Wheels behind the leading axle see the road later.
    let lead = tyres
        .iter()
        .map(|t| t.wheel.x_m)
        .fold(f64::NEG_INFINITY, f64::max);
    for t in &mut tyres {
        t.lag_m = lead - t.wheel.x_m;
    }
    v.finish(
        d,
        &["gravity_mps2", "bodies", "springs", "dampers", "tyres"],
    );
    if d.has_errors() {
        return None;
    }
    let model = b.finish(name, gravity, springs, dampers, tyres);
    check_physics(&model, d);
    Some(model)
}

fn read_between(
    d: &mut Diagnostics,
    t: &mut TableReader<'_>,
    find: &dyn Fn(&mut Diagnostics, &TableReader, &str, &str) -> Option<Option<usize>>,
) -> Option<(Option<usize>, Option<usize>)> {
    let span = t.value_span("between");
    if !t.has("between") {
        d.error(
            t.span(),
            format!("[{}] is missing `between = [\"upper\", \"lower\"]`", t.path),
        );
        return None;
    }
    let names = read_str_pair(t, d, "between");
    let Some((u, l)) = names else {
        d.error(span, format!("`{}.between`: expected two body names [\"upper\", \"lower\"] (\"ground\" for the fixed ground)", t.path));
        return None;
    };
    if u == l {
        d.error(
            span,
            format!(
                "`{}.between`: an element needs two different bodies",
                t.path
            ),
        );
        return None;
    }
    let upper = find(d, t, "between", &u)?;
    let lower = find(d, t, "between", &l)?;
    if upper.is_none() && lower.is_none() {
        d.error(
            span,
            format!("`{}.between`: both ends are the ground", t.path),
        );
        return None;
    }
    Some((upper, lower))
}

fn read_str_pair(
    t: &mut TableReader<'_>,
    d: &mut Diagnostics,
    key: &str,
) -> Option<(String, String)> {
    let out = t.opt_str_array(d, key)?;
    if out.len() == 2 {
        Some((out[0].clone(), out[1].clone()))
    } else {
        None
    }
}

fn read_envelope(t: &mut TableReader<'_>, d: &mut Diagnostics, radius: f64) -> Option<CamParams> {
    if !t.has("enveloping") {
        return None;
    }
    if let Some(on) = t.peek_bool("enveloping") {
        t.mark_used("enveloping");
        return on.then(|| default_cam(radius));
    }
    let mut e = t.opt_table(d, "enveloping")?;
    let contact = e
        .opt_f64(d, "contact_half_length_m", "m", Rule::Positive)
        .unwrap_or(DEFAULT_CONTACT_HALF_LENGTH_M);
    let def = crate::road::envelope::default_truck_cams(radius, contact);
    let cam = CamParams {
        half_length_m: e
            .opt_f64(d, "half_length_m", "m", Rule::Positive)
            .unwrap_or(def.half_length_m),
        half_height_m: e
            .opt_f64(d, "half_height_m", "m", Rule::Positive)
            .unwrap_or(def.half_height_m),
        exponent: e
            .opt_f64(d, "exponent", "", Rule::Range(1.0, 10.0))
            .unwrap_or(def.exponent),
        spacing_m: e
            .opt_f64(d, "spacing_m", "m", Rule::Positive)
            .unwrap_or(def.spacing_m),
    };
    e.finish(
        d,
        &[
            "contact_half_length_m",
            "half_length_m",
            "half_height_m",
            "exponent",
            "spacing_m",
        ],
    );
    Some(cam)
}

/// Contact half-length assumed when a preset gives none, m: the 11.00 R20
/// truck tyre of [F] at 25 kN (MODELS 6), about 0.10 m.
const DEFAULT_CONTACT_HALF_LENGTH_M: f64 = 0.10;

/// Cam geometry from the unloaded radius and the contact half-length with the
/// dimensionless ELLIPS_* scalings of commercial tyre property files
/// (MODELS 3.3; assumed values, see `road::envelope::DEFAULT_ELLIPS`).
pub fn default_cam(radius_m: f64) -> CamParams {
    crate::road::envelope::default_truck_cams(radius_m, DEFAULT_CONTACT_HALF_LENGTH_M)
}

fn guess_role(name: &str) -> BodyRole {
    let n = name.to_ascii_lowercase();
    if n.contains("cab") {
        BodyRole::Cabin
    } else if n.contains("pave") {
        BodyRole::Pavement
    } else if n.contains("wheel") || n.contains("unsprung") || n.contains("axle") {
        BodyRole::Unsprung
    } else {
        BodyRole::Sprung
    }
}

fn default_size(role: BodyRole, rigid: bool) -> [f64; 3] {
    match (role, rigid) {
        (BodyRole::Sprung, true) => [6.0, 2.4, 0.8],
        (BodyRole::Sprung, false) => [1.2, 1.0, 0.6],
        (BodyRole::Cabin, _) => [1.8, 2.2, 1.6],
        (BodyRole::Unsprung, _) => [0.5, 0.4, 0.4],
        (BodyRole::Pavement, _) => [1.0, 1.0, 0.3],
    }
}

/// Warnings that are physically odd but legal.
fn check_physics(m: &Model, d: &mut Diagnostics) {
    let sprung: f64 = m
        .bodies
        .iter()
        .filter(|b| matches!(b.role, BodyRole::Sprung | BodyRole::Cabin))
        .map(|b| b.mass_kg)
        .sum();
    let unsprung: f64 = m
        .bodies
        .iter()
        .filter(|b| b.role == BodyRole::Unsprung)
        .map(|b| b.mass_kg)
        .sum();
    if unsprung > sprung && sprung > 0.0 {
        d.warning(
            None,
            format!("unsprung mass {unsprung} kg is larger than the sprung mass {sprung} kg"),
        );
    }
}
