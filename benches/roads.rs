//! Road generation and analysis speed.
//!
//! `cargo bench --bench roads`: a 10 km ISO 8608 class C road at 5 cm
//! (200 001 samples, 262 144-point inverse FFT), its two-track coherent
//! variant, enveloping a 3 km road at 5 cm, and the IRI of 10 km.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use roadrig::road::envelope::{default_truck_cams, envelope};
use roadrig::road::iri::iri;
use roadrig::road::iso8608::{IsoClass, IsoRoughness, synthesize};
use roadrig::road::tracks::{RightTrack, iso_pair};

fn roads(c: &mut Criterion) {
    let r = IsoRoughness::class(IsoClass::C);
    c.bench_function("iso8608 class C 10 km at 5 cm", |b| {
        b.iter(|| synthesize(black_box(&r), 0.05, 10_000.0, 7).unwrap())
    });
    c.bench_function("iso8608 class C 10 km at 5 cm, coherent two-track", |b| {
        b.iter(|| {
            iso_pair(
                black_box(&r),
                0.05,
                10_000.0,
                7,
                &RightTrack::Coherent { track_width_m: 2.0 },
            )
            .unwrap()
        })
    });
    let p3 = synthesize(&r, 0.05, 3_000.0, 7).unwrap();
    let cam = default_truck_cams(0.5425, 0.10);
    c.bench_function("envelope 3 km at 5 cm (truck cams)", |b| {
        b.iter(|| envelope(black_box(&p3), &cam))
    });
    let p10 = synthesize(&r, 0.05, 10_000.0, 7).unwrap();
    c.bench_function("IRI 10 km at 5 cm", |b| {
        b.iter(|| iri(black_box(&p10), Some(100.0)))
    });
}

criterion_group!(benches, roads);
criterion_main!(benches);
