//! Solver benchmarks for the record (BENCHMARKS.md):
//! - the electric-bus rear corner over 3 km at 40 km/h, dt = 1 ms (270 000
//!   steps, tabulated damper, ISO 8608 class C): the whole run as
//!   `roadrig run` does it (road, statics, simulation, metrics), and the
//!   simulation alone, next to a minimal hand-written fixed-step RK4 loop for
//!   the same corner and road;
//! - the full truck (7 DOF) over 10 km at 20 m/s.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use roadrig::model::DamperLaw;
use roadrig::preset::{self, Overrides};
use roadrig::solve::Simulation;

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

/// The bus corner written out by hand: 2 DOF, RK4, tabulated damper, the
/// same road (sampled, linear interpolation), no outputs but the tyre force.
fn hand_rk4(
    ms: f64,
    mu: f64,
    ks: f64,
    kt: f64,
    ct: f64,
    damper: &DamperLaw,
    road: &roadrig::road::Track,
    v: f64,
    dt: f64,
    steps: usize,
) -> f64 {
    let g = 9.81;
    let zu0 = -(ms + mu) * g / kt;
    let mut y = [zu0 - ms * g / ks, zu0, 0.0, 0.0]; // zs, zu, vs, vu
    let f = |t: f64, y: &[f64; 4]| {
        let (h, s) = road.eval(v * t);
        let fd = damper.force(y[2] - y[3]);
        let fs = ks * (y[0] - y[1]);
        let ft = (kt * (h - y[1]) + ct * (v * s - y[3])).max(0.0);
        [y[2], y[3], (-fs - fd) / ms - g, (fs + fd + ft) / mu - g]
    };
    let mut acc = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let k1 = f(t, &y);
        let y2: [f64; 4] = std::array::from_fn(|j| y[j] + 0.5 * dt * k1[j]);
        let k2 = f(t + 0.5 * dt, &y2);
        let y3: [f64; 4] = std::array::from_fn(|j| y[j] + 0.5 * dt * k2[j]);
        let k3 = f(t + 0.5 * dt, &y3);
        let y4: [f64; 4] = std::array::from_fn(|j| y[j] + dt * k3[j]);
        let k4 = f(t + dt, &y4);
        for j in 0..4 {
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        acc += y[1];
    }
    acc
}

fn bench(c: &mut Criterion) {
    // As the binary does.
    roadrig::keep_freed_memory();
    let mut g = c.benchmark_group("solver");
    g.sample_size(10);

    // As `roadrig run` does it without --csv or a recording: only the series
    // the metrics read are stored.
    let lean = |mut p: preset::Preset| {
        p.settings.outputs = roadrig::solve::Outputs::Metrics;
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
        "bus rear corner, simulation only (rk4, metrics outputs)",
        |b| {
            b.iter(|| {
                Simulation::new(&bus_rk4.model, &road, &bus_rk4.settings)
                    .unwrap()
                    .run()
                    .unwrap()
                    .len()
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
            let set = &bus_rk4.settings;
            let steps = (set.duration_s / set.dt_s).round() as usize;
            b.iter(|| {
                let road = roadrig::run::build_road(&bus_rk4).unwrap();
                hand_rk4(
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
                )
            })
        },
    );

    let truck = lean(preset_at("truck-full.toml", &["run.distance_m=10000"]));
    g.bench_function("full truck (7 DOF), 10 km at 20 m/s, whole run", |b| {
        b.iter(|| roadrig::run::execute(&truck).unwrap().summary.tyres[0].dlc)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
