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
    // The air-spring rate at the load it carries (the sprung body's weight,
    // one of the preset's table points), as roadrig's statics resolve it.
    let m = &p.model;
    let load_n = m.bodies[0].mass_kg * m.gravity_mps2;
    let ks = match &m.springs[0].law {
        roadrig::model::SpringLaw::Air { rate_by_load, .. } => rate_by_load
            .iter()
            .find(|(load, _)| (load - load_n).abs() <= 1e-9 * load_n)
            .map(|&(_, rate)| rate)
            .ok_or_else(|| anyhow::anyhow!("no rate for the load {load_n} N"))?,
        other => anyhow::bail!("expected the bus's air spring, found {other:?}"),
    };
    let road = roadrig::run::build_road(&p)?;
    let steps = p.settings.steps();
    let sum = hand::bus_corner(&p, ks, &road.left);
    println!("{steps} RK4 steps; sum of the wheel's height {sum:.6} m");
    Ok(())
}
