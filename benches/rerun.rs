//! Rerun recording write time and file size for the bus-like case: a 2-DOF
//! quarter car (electric-bus rear corner) over 3 km at 40 km/h, 1 ms steps:
//! 270 000 samples, all series, 3D scene at 60 frames per simulated second.
//!
//! `cargo bench --bench rerun` prints the file sizes (full rate and decimated)
//! before the timings. The synthetic output has 25 series, two of them exact
//! duplicates that are not logged (the effective road equals the road, the
//! only tyre's road work is the ledger's work): 23 series are written.

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use roadrig::model::Model;
use roadrig::model::test_models::quarter_car;
use roadrig::record::rerun::{Recorder, RecordingInfo, RerunOptions, RerunTarget};
use roadrig::road::{Road, Track};
use roadrig::solve::output::RunOutput;

const N: usize = 270_000;
/// Series written (25 in the output, less the two exact duplicates).
const SERIES: usize = 23;
const DT: f64 = 1e-3;
const SPEED: f64 = 40.0 / 3.6;

fn bus() -> Model {
    quarter_car(4_250.0, 450.0, 3.2e5, 1.8e4, 1.8e6, 0.0)
}

fn road() -> Road {
    Road {
        left: Track::Sine {
            amplitude_m: 0.005,
            wavelength_m: 4.0,
            phase_rad: 0.0,
        },
        right: Track::Flat,
        label: "sine".into(),
    }
}

/// Full-entropy doubles like a solver's (sums of incommensurate sines and a little noise).
fn synthetic(model: &Model) -> RunOutput {
    let mut out = RunOutput::with_names(model);
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let w = |k: f64, i: usize| (k * i as f64 * DT).sin() + 0.3 * (k * 2.6457 * i as f64 * DT).sin();
    out.set_time_s((0..N).map(|i| i as f64 * DT).collect());
    out.distance_m = out.time_s.iter().map(|t| t * SPEED).collect();
    out.static_q = vec![-0.08, -0.02];
    for (j, d) in out.dofs.iter_mut().enumerate() {
        let k = 7.3 + 11.0 * j as f64;
        d.displacement = (0..N).map(|i| 0.01 * w(k, i) + 1e-5 * noise()).collect();
        d.velocity = (0..N)
            .map(|i| 0.1 * w(k + 0.5, i) + 1e-4 * noise())
            .collect();
        d.acceleration = (0..N)
            .map(|i| 2.0 * w(k + 1.0, i) + 1e-2 * noise())
            .collect();
    }
    for t in &mut out.tyres {
        t.static_n = 46_100.0;
        t.force_n = (0..N)
            .map(|i| (46_100.0 + 9_000.0 * w(11.1, i) + 100.0 * noise()).max(0.0))
            .collect();
        t.in_contact = t.force_n.iter().map(|&f| f > 0.0).collect();
        t.deflection_m = t.force_n.iter().map(|f| f / 1.8e6).collect();
        t.road_m = out
            .distance_m
            .iter()
            .map(|x| 0.005 * (x * std::f64::consts::TAU / 4.0).sin())
            .collect();
        t.road_effective_m = t.road_m.clone();
        t.damping_power_w = (0..N).map(|i| 10.0 * w(13.0, i).powi(2)).collect();
        let mut e = 0.0;
        t.damping_energy_j = t
            .damping_power_w
            .iter()
            .map(|p| {
                e += p * DT;
                e
            })
            .collect();
        let mut e = 0.0;
        t.road_work_j = (0..N)
            .map(|i| {
                e += w(3.0, i) * DT;
                e
            })
            .collect();
    }
    for d in &mut out.dampers {
        d.velocity_mps = (0..N).map(|i| 0.2 * w(9.0, i) + 1e-4 * noise()).collect();
        d.force_n = d.velocity_mps.iter().map(|v| 1.8e4 * v).collect();
        d.power_w = d.velocity_mps.iter().map(|v| 1.8e4 * v * v).collect();
        let mut e = 0.0;
        d.energy_j = d
            .power_w
            .iter()
            .map(|p| {
                e += p * DT;
                e
            })
            .collect();
    }
    for s in &mut out.springs {
        s.travel_m = (0..N).map(|i| 0.03 * w(5.0, i) + 1e-5 * noise()).collect();
        s.force_n = s.travel_m.iter().map(|x| 3.2e5 * x).collect();
    }
    let e = &mut out.energy;
    e.kinetic_j = (0..N).map(|i| 500.0 + 500.0 * w(3.0, i)).collect();
    e.potential_j = (0..N)
        .map(|i| 500.0 - 500.0 * w(3.0, i) + noise())
        .collect();
    e.dissipated_j = out.dampers[0]
        .energy_j
        .iter()
        .zip(&out.tyres[0].damping_energy_j)
        .map(|(a, b)| a + b)
        .collect();
    e.work_j = out.tyres[0].road_work_j.clone();
    e.residual_j = (0..N).map(|_| 1e-7 * noise()).collect();
    out
}

fn info() -> RecordingInfo {
    RecordingInfo {
        preset: "bus-electric-rear".into(),
        road: "sine 5 mm / 4 m".into(),
        speed_mps: SPEED,
        dt_s: DT,
        integrator: "rk4".into(),
        metrics_text: "# Metrics".into(),
        metrics: serde_json::json!({"dlc": 0.2}),
        parameters_toml: String::new(),
        ..Default::default()
    }
}

fn write(path: &std::path::Path, model: &Model, out: &RunOutput, opts: &RerunOptions) {
    let rec = Recorder::open(&RerunTarget::File(path.to_path_buf()), "bench").unwrap();
    rec.log_run(model, &road(), out, &info(), opts).unwrap();
    rec.finish().unwrap();
}

fn bench(c: &mut Criterion) {
    let model = bus();
    let out = synthetic(&model);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bus.rrd");
    for (decimate, f32) in [(1, true), (1, false), (2, true), (5, true), (10, true)] {
        let opts = RerunOptions {
            decimate,
            f32,
            ..Default::default()
        };
        let t0 = Instant::now();
        write(&path, &model, &out, &opts);
        let dt = t0.elapsed();
        let size = std::fs::metadata(&path).unwrap().len();
        eprintln!(
            "rerun bus-like: {N} samples, decimate {decimate}, {}: {:.1} MB ({:.2} B/sample/series incl. scene, {SERIES} series), written in {:.3} s",
            if f32 { "f32" } else { "f64" },
            size as f64 / 1e6,
            size as f64 / (N.div_ceil(decimate) as f64 * SERIES as f64),
            dt.as_secs_f64()
        );
    }
    let mut g = c.benchmark_group("rerun");
    g.sample_size(10);
    g.bench_function("bus_270k_full_rate", |b| {
        b.iter(|| write(&path, &model, &out, &RerunOptions::default()))
    });
    g.bench_function("bus_270k_full_rate_f64", |b| {
        b.iter(|| {
            write(
                &path,
                &model,
                &out,
                &RerunOptions {
                    f32: false,
                    ..Default::default()
                },
            )
        })
    });
    g.bench_function("bus_270k_decimate_5", |b| {
        b.iter(|| {
            write(
                &path,
                &model,
                &out,
                &RerunOptions {
                    decimate: 5,
                    ..Default::default()
                },
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
