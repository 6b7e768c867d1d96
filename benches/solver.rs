//! Solver benchmarks for the record (BENCHMARKS.md):
//! - the electric-bus rear corner over 3 km at 40 km/h, dt = 1 ms (270 000
//!   steps, tabulated damper, ISO 8608 class C): the whole run as
//!   `roadrig run` does it (road, statics, simulation, metrics), and the
//!   simulation alone, next to a minimal hand-written fixed-step RK4 loop for
//!   the same corner and road;
//! - the full truck (7 DOF) over 10 km at 20 m/s, whole run, next to a
//!   minimal hand-written RK4 loop for the same truck and road.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use roadrig::analysis::metrics::MetricsReducer;
use roadrig::preset::{self, Overrides};
use roadrig::solve::Simulation;

#[path = "common/hand_rk4.rs"]
mod hand;

fn preset_at(name: &str, set: &[&str]) -> preset::Preset {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("presets")
        .join(name);
    preset::load(
        &p,
        &Overrides {
            set: set.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        },
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    // As the binary does.
    roadrig::tune_memory();
    let mut g = c.benchmark_group("solver");
    g.sample_size(10);

    // As `roadrig run` does it without --csv or a recording: no series are
    // stored, the metrics are reduced as the solver goes.
    let lean = |mut p: preset::Preset| {
        p.settings.outputs = roadrig::solve::Outputs::Summary;
        p
    };
    let bus = lean(preset_at("bus-electric-rear.toml", &[]));
    g.bench_function("bus rear corner, 3 km at 40 km/h, whole run (bs3)", |b| {
        b.iter(|| roadrig::run::execute(&bus).unwrap().summary.tyres[0].dlc)
    });
    let bus_rk4 = lean(preset_at("bus-electric-rear.toml", &["run.integrator=rk4"]));
    g.bench_function("bus rear corner, 3 km at 40 km/h, whole run (rk4)", |b| {
        b.iter(|| roadrig::run::execute(&bus_rk4).unwrap().summary.tyres[0].dlc)
    });
    let road = roadrig::run::build_road(&bus_rk4).unwrap();
    g.bench_function(
        "bus rear corner, simulation only (rk4, statics, stepping and the metrics' reductions)",
        |b| {
            b.iter(|| {
                let sim = Simulation::new(&bus_rk4.model, &road, &bus_rk4.settings).unwrap();
                let mut metrics = MetricsReducer::new(&sim, None, None);
                sim.run_reduced(&mut metrics).unwrap();
                metrics.finish().damage.tyres[0].dlc
            })
        },
    );
    g.bench_function(
        "bus rear corner, hand-written RK4 loop incl. road generation",
        |b| {
            let m = &bus_rk4.model;
            let sim = Simulation::new(m, &road, &bus_rk4.settings).unwrap();
            let ks = match &sim.model.springs[0].law {
                roadrig::model::SpringLaw::Air { stiffness_npm, .. } => *stiffness_npm,
                _ => unreachable!(),
            };
            b.iter(|| {
                let road = roadrig::run::build_road(&bus_rk4).unwrap();
                hand::bus_corner(&bus_rk4, ks, &road.left)
            })
        },
    );

    let truck = lean(preset_at("truck-full.toml", &["run.distance_m=10000"]));
    g.bench_function("full truck (7 DOF), 10 km at 20 m/s, whole run", |b| {
        b.iter(|| roadrig::run::execute(&truck).unwrap().summary.tyres[0].dlc)
    });
    g.bench_function(
        "full truck, hand-written RK4 loop incl. road generation",
        |b| {
            let road = roadrig::run::build_road(&truck).unwrap();
            let sim = Simulation::new(&truck.model, &road, &truck.settings).unwrap();
            let eq = &sim.equilibrium;
            b.iter(|| {
                let road = roadrig::run::build_road(&truck).unwrap();
                hand::full_truck(&truck, &road, &eq.start_tyre_loads_n, &eq.tyre_loads_n)[0].0
            })
        },
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
