//! Time histories as CSV: one row per output sample, one column per series,
//! units in the column names.

use std::io::{self, Write};

use crate::solve::RunOutput;

/// Column names in order.
pub fn header(out: &RunOutput) -> Vec<String> {
    let mut h = vec!["time_s".to_string(), "distance_m".to_string()];
    for d in &out.dofs {
        let u = d.unit;
        h.push(format!("{}.displacement_{u}", d.name));
        h.push(format!("{}.velocity_{u}ps", d.name));
        h.push(format!("{}.acceleration_{u}ps2", d.name));
    }
    for t in &out.tyres {
        let n = &t.name;
        h.extend([
            format!("tyre.{n}.force_n"),
            format!("tyre.{n}.dynamic_n"),
            format!("tyre.{n}.contact"),
            format!("tyre.{n}.deflection_m"),
            format!("tyre.{n}.road_m"),
            format!("tyre.{n}.road_effective_m"),
            format!("tyre.{n}.damping_power_w"),
        ]);
    }
    for d in &out.dampers {
        let n = &d.name;
        h.extend([
            format!("damper.{n}.force_n"),
            format!("damper.{n}.velocity_mps"),
            format!("damper.{n}.power_w"),
            format!("damper.{n}.energy_j"),
        ]);
    }
    for s in &out.springs {
        h.extend([
            format!("spring.{}.force_n", s.name),
            format!("spring.{}.travel_m", s.name),
        ]);
    }
    h.extend(
        [
            "energy.kinetic_j",
            "energy.potential_j",
            "energy.dissipated_j",
            "energy.work_j",
            "energy.residual_j",
        ]
        .map(String::from),
    );
    h
}

/// `v` rounded to 12 significant digits: a step's time `k · dt` is written
/// as `0.009`, not `0.009000000000000001` (so that a script can compare it
/// with the time it means), and so is its distance.
fn twelve_digits(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(11 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

pub fn write(out: &RunOutput, w: &mut dyn Write) -> io::Result<()> {
    let mut w = io::BufWriter::with_capacity(1 << 20, w);
    writeln!(w, "{}", header(out).join(","))?;
    let mut line = String::with_capacity(1024);
    let mut buf = ryu::Buffer::new();
    for i in 0..out.len() {
        line.clear();
        let mut push = |line: &mut String, v: f64| {
            if !line.is_empty() {
                line.push(',');
            }
            line.push_str(buf.format(v));
        };
        push(&mut line, twelve_digits(out.time_s[i]));
        push(&mut line, twelve_digits(out.distance_m[i]));
        for d in &out.dofs {
            push(&mut line, d.displacement[i]);
            push(&mut line, d.velocity[i]);
            push(&mut line, d.acceleration[i]);
        }
        for t in &out.tyres {
            push(&mut line, t.force_n[i]);
            push(&mut line, t.force_n[i] - t.static_n);
            line.push_str(if t.in_contact[i] { ",1" } else { ",0" });
            push(&mut line, t.deflection_m[i]);
            push(&mut line, t.road_m[i]);
            push(&mut line, t.road_effective_m[i]);
            push(&mut line, t.damping_power_w[i]);
        }
        for d in &out.dampers {
            push(&mut line, d.force_n[i]);
            push(&mut line, d.velocity_mps[i]);
            push(&mut line, d.power_w[i]);
            push(&mut line, d.energy_j[i]);
        }
        for s in &out.springs {
            push(&mut line, s.force_n[i]);
            push(&mut line, s.travel_m[i]);
        }
        let e = &out.energy;
        for v in [
            e.kinetic_j[i],
            e.potential_j[i],
            e.dissipated_j[i],
            e.work_j[i],
            e.residual_j[i],
        ] {
            push(&mut line, v);
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}
