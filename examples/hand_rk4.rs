//! The hand-written RK4 loops as processes of their own, to compare with
//! `roadrig run` process against process (BENCHMARKS.md): each reads the
//! same preset, builds the same road and steps the same vehicle.
//!
//! `cargo run --release --example hand_rk4`: the electric-bus rear corner
//! (`presets/bus-electric-rear.toml`);
//! `cargo run --release --example hand_rk4 -- truck`: the full truck over
//! 10 km (`presets/truck-full.toml`), with its tyres' mean force and rms
//! dynamic force, to set beside `roadrig run`'s.

use std::path::Path;

use roadrig::preset::{self, Overrides};

#[path = "../benches/common/hand_rk4.rs"]
mod hand;

fn main() -> anyhow::Result<()> {
    match std::env::args().nth(1).as_deref() {
        None | Some("bus") => bus(),
        Some("truck") => truck(),
        Some(other) => anyhow::bail!("unknown case {other:?}: `bus` or `truck`"),
    }
}

fn bus() -> anyhow::Result<()> {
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

fn truck() -> anyhow::Result<()> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
    let set = Overrides {
        set: vec!["run.distance_m=10000".into()],
        ..Default::default()
    };
    let p = preset::load(&path, &set)?;
    let road = roadrig::run::build_road(&p)?;
    // The static tyre loads from roadrig's statics (the loop starts there).
    let sim = roadrig::solve::Simulation::new(&p.model, &road, &p.settings)?;
    let eq = &sim.equilibrium;
    let tyres = hand::full_truck(&p, &road, &eq.start_tyre_loads_n, &eq.tyre_loads_n);
    println!("{} RK4 steps", p.settings.steps());
    for (t, (mean, rms_dynamic)) in p.model.tyres.iter().zip(tyres) {
        println!(
            "  {:<12} mean {mean:.3} N, rms dynamic {rms_dynamic:.3} N",
            t.name
        );
    }
    Ok(())
}
