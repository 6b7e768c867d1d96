//! The hand-written RK4 loop for the electric-bus rear corner as a process
//! of its own, to compare with `roadrig run presets/bus-electric-rear.toml`
//! process against process (BENCHMARKS.md): it reads the same preset,
//! builds the same road and steps the same corner.
//!
//! `cargo run --release --example hand_rk4`

use std::path::Path;

use roadrig::preset::{self, Overrides};

#[path = "../benches/common/hand_rk4.rs"]
mod hand;

fn main() -> anyhow::Result<()> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bus-electric-rear.toml");
    let p = preset::load(&path, &Overrides::default())?;
    let m = &p.model;
    let set = &p.settings;
    // The laden air-spring rate, which roadrig's statics resolve from the
    // preset's rate-by-load table.
    let ks = match &m.springs[0].law {
        roadrig::model::SpringLaw::Air { rate_by_load, .. } => rate_by_load[1].1,
        other => anyhow::bail!("expected the bus's air spring, found {other:?}"),
    };
    let road = roadrig::run::build_road(&p)?;
    let steps = (set.duration_s / set.dt_s).round() as usize;
    let sum = hand::hand_rk4(
        m.bodies[0].mass_kg,
        m.bodies[1].mass_kg,
        ks,
        m.tyres[0].stiffness_npm,
        m.tyres[0].damping_nspm,
        &m.dampers[0].law,
        &road.left,
        set.speed_mps,
        set.dt_s,
        steps,
    );
    println!("{steps} RK4 steps; sum of the wheel's height {sum:.6} m");
    Ok(())
}
