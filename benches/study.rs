//! A study of 128 Latin-hypercube design points of the truck quarter car with
//! cabin (`presets/truck-quarter-cabin.toml`) on 60 s of a class C road, run
//! through the real evaluator on 2 threads (target: under 2 s).

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use roadrig::study::file::Study;
use roadrig::study::runner::{RunOptions, run_study};

fn study_128_points(c: &mut Criterion) {
    // As the binary does.
    roadrig::tune_memory();
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/study/truck-cabin-lhs128.toml");
    let study = Study::load(&path).expect("benchmark study file");
    let options = RunOptions {
        jobs: Some(2),
        progress: false,
    };
    // Fail early and loudly if the core rejects the study.
    let report = run_study(&study, &roadrig::run::evaluate, options).expect("study runs");
    assert!(
        report.failed_points.is_empty(),
        "failed points: {:?}",
        report.points.iter().find_map(|p| p.error.clone())
    );
    let mut group = c.benchmark_group("study");
    group.sample_size(10);
    group.bench_function("truck_cabin_lhs128_class_c_60s_2_threads", |b| {
        b.iter(|| run_study(&study, &roadrig::run::evaluate, options).expect("study runs"))
    });
    group.finish();
}

criterion_group!(benches, study_128_points);
criterion_main!(benches);
