//! Integration tests of the roads part: ISO 8608 synthesis against its PSD,
//! reproducibility, two-track coherence, IRI against the golden car's transfer
//! function, enveloping, Welch/Parseval and file errors with positions.

mod common;

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rustfft::num_complex::Complex;

use roadrig::analysis::welch::{self, band_mean};
use roadrig::road::envelope::{default_truck_cams, envelope};
use roadrig::road::file::{self, HeightUnit};
use roadrig::road::iri::{self, iri};
use roadrig::road::iso8608::{self, IsoClass, IsoRoughness};
use roadrig::road::spec::{FileSpec, IsoSpec, RoadError, RoadSpec};
use roadrig::road::tracks::{Coherence, RightTrack, iso_pair};
use roadrig::road::{Profile, Track};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/roads")
        .join(name)
}

fn db(x: f64) -> f64 {
    10.0 * x.log10()
}

/// Welch PSD of every class A–H, averaged over the ISO octave bands
/// 0.0156 … 2 cycles/m, lies within ±1.5 dB of the class line averaged over
/// the same bins (20 km roads at 5 cm, fixed seeds, 819 m Welch segments).
#[test]
fn iso_classes_match_their_psd_in_octave_bands() {
    let dx = 0.05;
    for (i, class) in IsoClass::ALL.iter().enumerate() {
        let r = IsoRoughness::class(*class);
        let p = iso8608::synthesize(&r, dx, 20_000.0, 100 + i as u64).unwrap();
        let psd = welch::welch(&p.heights_m, 1.0 / dx, 1 << 14, 0.5);
        let model: Vec<f64> = psd.freq.iter().map(|&n| r.gd(n)).collect();
        for (lo, c, hi) in iso8608::octave_bands() {
            let m = band_mean(&psd.freq, &psd.psd, lo, hi).unwrap();
            let e = band_mean(&psd.freq, &model, lo, hi).unwrap();
            let err = db(m / e);
            assert!(
                err.abs() < 1.5,
                "class {class}, band {c} cycles/m: {err:+.2} dB"
            );
        }
        // and nothing outside the band (below n_min, above n_max) beyond leakage
        let above = band_mean(&psd.freq, &psd.psd, 4.0, 8.0).unwrap();
        assert!(above < 1e-3 * r.gd(4.0), "class {class}: power above n_max");
    }
}

#[test]
fn same_seed_same_road_different_seed_different_road() {
    let r = IsoRoughness::class(IsoClass::C);
    let a = iso8608::synthesize(&r, 0.05, 3000.0, 7).unwrap();
    let b = iso8608::synthesize(&r, 0.05, 3000.0, 7).unwrap();
    assert!(
        a.heights_m
            .iter()
            .zip(&b.heights_m)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
    let c = iso8608::synthesize(&r, 0.05, 3000.0, 8).unwrap();
    let differ = a
        .heights_m
        .iter()
        .zip(&c.heights_m)
        .filter(|(x, y)| x != y)
        .count();
    assert!(differ > a.heights_m.len() * 99 / 100);
    // through the road spec as the solver builds it
    let s = RoadSpec::Iso(IsoSpec::class(IsoClass::C, 7));
    let r1 = s.build(20.0, 1000.0).unwrap();
    let r2 = s.build(20.0, 1000.0).unwrap();
    assert_eq!(r1, r2);
    assert_eq!(r1.label, "ISO 8608 class C (seed 7)");
}

/// Golden values: the seed-7 class C road (3 km at 5 cm) must not change
/// between versions or machines (tolerance: rounding, 1e-12 relative to the rms).
#[test]
fn seed_golden_values() {
    let r = IsoRoughness::class(IsoClass::C);
    let a = iso8608::synthesize(&r, 0.05, 3000.0, 7).unwrap();
    let rms = (a.heights_m.iter().map(|h| h * h).sum::<f64>() / a.heights_m.len() as f64).sqrt();
    let golden = [
        (0usize, GOLDEN[0]),
        (1000, GOLDEN[1]),
        (30000, GOLDEN[2]),
        (60000, GOLDEN[3]),
    ];
    for (i, g) in golden {
        assert!(
            (a.heights_m[i] - g).abs() < 1e-12 * rms,
            "sample {i}: {:e} vs golden {g:e}",
            a.heights_m[i]
        );
    }
}
const GOLDEN: [f64; 4] = [
    -1.0844935295010093e-2,
    -1.2803055581325686e-3,
    7.559702247094817e-3,
    1.2924219526713989e-2,
];

/// Coherence of generated two-track roads matches the model: the Welch
/// magnitude-squared coherence over each octave band (band sums of the
/// cross- and auto-spectra) is within 0.06 of the band's model value
/// (Gd-weighted mean of γ, squared). Independent tracks: below 0.05;
/// identical: 1.
#[test]
fn two_track_coherence_matches_model() {
    let dx = 0.05;
    for (class, seed) in [(IsoClass::B, 3u64), (IsoClass::C, 5), (IsoClass::D, 9)] {
        let r = IsoRoughness::class(class);
        let width = 2.0;
        let (l, rt) = iso_pair(
            &r,
            dx,
            20_000.0,
            seed,
            &RightTrack::Coherent {
                track_width_m: width,
            },
        )
        .unwrap();
        let rt = rt.unwrap();
        let cross = welch::welch_cross(&l.heights_m, &rt.heights_m, 1.0 / dx, 4096, 0.5);
        let model = Coherence::for_class(class, width, 2.0);
        for (lo, c, hi) in iso8608::octave_bands() {
            let est = cross.band_coherence(lo, hi).unwrap();
            let (mut num, mut den) = (0.0, 0.0);
            for &n in cross.freq.iter().filter(|&&n| n >= lo && n < hi) {
                num += model.gamma(n) * r.gd(n);
                den += r.gd(n);
            }
            let expect = (num / den).powi(2);
            assert!(
                (est - expect).abs() < 0.06,
                "class {class} band {c}: coherence {est:.3} vs model {expect:.3}"
            );
        }
        // the right track keeps the ISO PSD (within 1.5 dB per band)
        let pr = welch::welch(&rt.heights_m, 1.0 / dx, 1 << 14, 0.5);
        let gd: Vec<f64> = pr.freq.iter().map(|&n| r.gd(n)).collect();
        for (lo, c, hi) in iso8608::octave_bands() {
            let e = db(band_mean(&pr.freq, &pr.psd, lo, hi).unwrap()
                / band_mean(&pr.freq, &gd, lo, hi).unwrap());
            assert!(
                e.abs() < 1.5,
                "right track class {class} band {c}: {e:+.2} dB"
            );
        }
    }
    let r = IsoRoughness::class(IsoClass::C);
    let (l, ri) = iso_pair(&r, dx, 20_000.0, 1, &RightTrack::Independent).unwrap();
    let cross = welch::welch_cross(&l.heights_m, &ri.unwrap().heights_m, 1.0 / dx, 4096, 0.5);
    for (lo, c, hi) in iso8608::octave_bands() {
        let est = cross.band_coherence(lo, hi).unwrap();
        assert!(est < 0.05, "independent band {c}: {est}");
    }
    let same = welch::welch_cross(&l.heights_m, &l.heights_m, 1.0 / dx, 4096, 0.5);
    assert!((same.band_coherence(0.1, 1.0).unwrap() - 1.0).abs() < 1e-12);
}

/// Steady-state response of the golden car (independent of the state-space
/// code): suspension stroke over road height, `(Zs - Zu)/Y` at `s = iω`.
fn golden_car_stroke_gain(omega: f64) -> f64 {
    let s = Complex::new(0.0, omega);
    let p = s * iri::C_PER_S + iri::K2_PER_S2;
    let zu = iri::K1_PER_S2 / (s * s * iri::MU + p + iri::K1_PER_S2 - p * p / (s * s + p));
    (zu * s * s / (s * s + p)).norm()
}

/// IRI of a sinusoid equals (2/π) × the stroke-slope amplitude: road slope
/// amplitude after the 250 mm moving average, `2A |sin(k b/2)| / b`, times the
/// golden car's gain at `ω = v k`. Within 1 % on 100 m segments after the
/// first (the lead-in transient decays within a few metres).
#[test]
fn iri_of_sinusoid_matches_transfer_function() {
    let dx = 0.025;
    let amp = 0.005;
    for wavelength in [1.25, 2.0, 5.0, 10.0, 25.0, 50.0] {
        let k = std::f64::consts::TAU / wavelength;
        let n = (1000.0 / dx) as usize + 1;
        let p = Profile::new(
            0.0,
            dx,
            (0..n).map(|i| amp * (k * i as f64 * dx).sin()).collect(),
        );
        let res = iri(&p, Some(100.0));
        let b = iri::BASE_M;
        let slope_amp = 2.0 * amp * (k * b / 2.0).sin().abs() / b;
        let expect = 1000.0 * 2.0 / std::f64::consts::PI
            * slope_amp
            * golden_car_stroke_gain(iri::SPEED_MPS * k);
        assert_eq!(res.segments.len(), 10);
        for s in &res.segments[1..] {
            let err = s.iri_m_per_km / expect - 1.0;
            assert!(
                err.abs() < 0.01,
                "λ = {wavelength} m, segment {}–{}: {} vs {expect} m/km ({:+.2} %)",
                s.from_m,
                s.to_m,
                s.iri_m_per_km,
                100.0 * err
            );
        }
        let whole = res.iri_m_per_km / expect - 1.0;
        assert!(
            whole.abs() < 0.02,
            "λ = {wavelength} m whole: {:+.2} %",
            100.0 * whole
        );
    }
}

#[test]
fn iri_of_flat_and_constant_slope_is_zero() {
    let flat = Profile::new(0.0, 0.05, vec![0.123; 20001]);
    assert_eq!(iri(&flat, None).iri_m_per_km, 0.0);
    for grade in [0.01, -0.05, 0.1] {
        let p = Profile::new(
            0.0,
            0.05,
            (0..20001).map(|i| grade * i as f64 * 0.05).collect(),
        );
        let r = iri(&p, None);
        assert!(
            r.iri_m_per_km.abs() < 1e-9,
            "grade {grade}: {}",
            r.iri_m_per_km
        );
        assert!(r.segments.iter().all(|s| s.iri_m_per_km.abs() < 1e-9));
    }
}

/// The IRI of ISO class roads agrees with the rule of thumb of Project
/// Chrono's RandomSurfaceTerrain, `IRI ≈ 2.21 sqrt(Φ0 · 1e6)` m/km with Φ0 the
/// PSD per rad/m at 1 rad/m (`Φ0 = Gd(n0) · 2π n0²` for w = 2), within 15 %,
/// and doubles per class.
#[test]
fn iri_of_iso_classes_matches_rule_of_thumb() {
    let mut prev: Option<f64> = None;
    for class in [IsoClass::A, IsoClass::B, IsoClass::C, IsoClass::D] {
        let p = iso8608::synthesize(&IsoRoughness::class(class), 0.05, 5000.0, 21).unwrap();
        let v = iri(&p, None).iri_m_per_km;
        let phi0 = class.gd_n0_m3() * std::f64::consts::TAU * 0.1 * 0.1;
        let thumb = 2.21 * (phi0 * 1e6).sqrt();
        assert!(
            (v / thumb - 1.0).abs() < 0.15,
            "class {class}: IRI {v} vs {thumb} m/km"
        );
        if let Some(pv) = prev {
            let ratio = v / pv;
            assert!(
                (ratio - 2.0).abs() < 0.3,
                "class {class}: IRI ratio {ratio}"
            );
        }
        prev = Some(v);
    }
}

fn truck_cams() -> roadrig::model::CamParams {
    // 11.00 R20 ([F]): r0 = 0.5425 m; assumed contact half-length 0.10 m
    default_truck_cams(0.5425, 0.10)
}

#[test]
fn enveloping_smooths_a_step_over_about_the_contact_length() {
    let dx = 0.005;
    let h = 0.02;
    let p = Profile::new(
        0.0,
        dx,
        (0..4001)
            .map(|i| if i as f64 * dx >= 10.0 { h } else { 0.0 })
            .collect(),
    );
    let cam = truck_cams();
    let e = envelope(&p, &cam);
    let z = &e.height.heights_m;
    // monotonic rise from 0 to h
    assert!(z.windows(2).all(|w| w[1] >= w[0] - 1e-15));
    assert!(z[0].abs() < 1e-15 && (z[z.len() - 1] - h).abs() < 1e-15);
    let start = z.iter().position(|v| *v > 1e-6).unwrap() as f64 * dx;
    let end = z.iter().position(|v| *v > h - 1e-6).unwrap() as f64 * dx;
    let contact = 2.0 * 0.10;
    assert!(
        end - start > 0.5 * contact && end - start < 1.5 * contact,
        "rise from {start} to {end} m (contact length {contact} m)"
    );
    assert!(start < 10.0 && end > 10.0);
    // much gentler than the raw step (h/dx = 4)
    let max_slope = e.slope.iter().fold(0.0f64, |m, s| m.max(s.abs()));
    assert!(max_slope < 0.6, "max effective slope {max_slope}");
    // the effective slope (difference of the cam heights over l_s) is not the
    // derivative of the mean height, but it integrates to the same rise
    let area: f64 = e.slope.iter().sum::<f64>() * dx;
    assert!((area / h - 1.0).abs() < 0.01, "∫ slope dx = {area} vs {h}");
    let min_slope = e.slope.iter().fold(0.0f64, |m, s| m.min(*s));
    assert!(min_slope >= -1e-12, "min slope {min_slope}");
}

#[test]
fn enveloping_leaves_long_waves_alone() {
    let dx = 0.05;
    let a = 0.01;
    let k = std::f64::consts::TAU / 20.0;
    let p = Profile::new(
        0.0,
        dx,
        (0..4001).map(|i| a * (k * i as f64 * dx).sin()).collect(),
    );
    let e = envelope(&p, &truck_cams());
    for i in 100..3900 {
        let d = (e.height.heights_m[i] - p.heights_m[i]).abs();
        assert!(
            d < 0.01 * a,
            "x = {}: {} vs {}",
            i as f64 * dx,
            e.height.heights_m[i],
            p.heights_m[i]
        );
    }
}

/// The effective profile's spectrum dips near wavelengths of the contact
/// length: the tandem averages over l_s = 0.08 m, a zero at n = 1/(2 l_s) =
/// 6.25 cycles/m (λ = 0.16 m, contact length 0.2 m), while long waves pass.
#[test]
fn enveloping_spectrum_dips_near_the_contact_length() {
    let dx = 0.01;
    let mut r = IsoRoughness::class(IsoClass::C);
    r.n_max_cpm = 40.0;
    let p = iso8608::synthesize(&r, dx, 600.0, 5).unwrap();
    let e = envelope(&p, &truck_cams());
    let raw = welch::welch(&p.heights_m, 1.0 / dx, 4096, 0.5);
    let env = welch::welch(&e.height.heights_m, 1.0 / dx, 4096, 0.5);
    let ratio: Vec<f64> = raw
        .psd
        .iter()
        .zip(&env.psd)
        .map(|(a, b)| if *a > 0.0 { b / a } else { 0.0 })
        .collect();
    let low = band_mean(&raw.freq, &ratio, 0.05, 0.5).unwrap();
    assert!((low - 1.0).abs() < 0.02, "long waves changed: ratio {low}");
    let (mut kmin, mut rmin) = (0, f64::INFINITY);
    for k in 0..raw.freq.len() {
        let n = raw.freq[k];
        // smooth over ±0.25 cycles/m
        if (2.0..12.0).contains(&n) {
            let v = band_mean(&raw.freq, &ratio, n - 0.25, n + 0.25).unwrap();
            if v < rmin {
                rmin = v;
                kmin = k;
            }
        }
    }
    let n_dip = raw.freq[kmin];
    let l_s = truck_cams().spacing_m;
    assert!(
        (n_dip * 2.0 * l_s - 1.0).abs() < 0.1,
        "dip at {n_dip} cycles/m (λ = {} m), expected 1/(2 l_s) = {}",
        1.0 / n_dip,
        0.5 / l_s
    );
    assert!(rmin < 0.05, "dip depth {rmin}");
    let after = band_mean(&raw.freq, &ratio, 11.0, 13.0).unwrap();
    assert!(
        after > 10.0 * rmin && after > 0.3,
        "no recovery after the dip: {after} vs {rmin}"
    );
    // below the dip the tandem factor cos²(π n l_s) explains the ratio
    for n in [1.0, 2.0, 3.0, 4.0, 5.0] {
        let v = band_mean(&raw.freq, &ratio, n - 0.25, n + 0.25).unwrap();
        let t = (std::f64::consts::PI * n * l_s).cos().powi(2);
        assert!((v - t).abs() < 0.05, "n = {n}: ratio {v} vs tandem {t}");
    }
}

/// Parseval: ∫ PSD df = variance within 2 % for an AR(1) process and a sine.
/// (Removing each segment's mean removes the variance of that mean, about
/// σ² (1+φ)/((1−φ) L) for segments of L samples: 0.5 % at L = 4096, φ = 0.9.)
#[test]
fn welch_parseval() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let mut x = vec![0.0; 1 << 17];
    for i in 1..x.len() {
        x[i] = 0.9 * x[i - 1] + (rng.random::<f64>() - 0.5);
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    for (fs, seg) in [(200.0, 4096), (1.0 / 0.05, 8192)] {
        let p = welch::welch(&x, fs, seg, 0.5);
        let area = p.psd.iter().sum::<f64>() * (p.freq[1] - p.freq[0]);
        assert!(
            (area / var - 1.0).abs() < 0.02,
            "fs {fs}: ∫PSD = {area}, variance {var}"
        );
    }
    let s: Vec<f64> = (0..50_000).map(|i| 0.3 * (0.37 * i as f64).sin()).collect();
    let p = welch::welch(&s, 10.0, 2048, 0.5);
    let area = p.psd.iter().sum::<f64>() * (p.freq[1] - p.freq[0]);
    assert!((area / 0.045 - 1.0).abs() < 0.02, "{area}");
}

fn file_err(name: &str) -> (usize, usize, String, String) {
    match file::read_tracks(&data(name), None) {
        Err(RoadError::File {
            path,
            line,
            column,
            message,
        }) => (line, column, message, path),
        other => panic!("{name}: expected a file error, got {other:?}"),
    }
}

#[test]
fn bad_files_report_line_and_column() {
    let cases: [(&str, usize, usize, &str); 12] = [
        ("bad_text.csv", 3, 5, "`abc` is not a number"),
        ("bad_nan.csv", 3, 5, "not a finite number"),
        ("bad_inf.txt", 3, 7, "not a finite number"),
        ("bad_order.csv", 4, 1, "does not increase"),
        ("empty.csv", 1, 1, "no data rows"),
        ("header_only.csv", 1, 1, "no data rows"),
        ("too_few.csv", 2, 4, "too few columns"),
        ("bad_right.csv", 3, 11, "`x` is not a number"),
        (
            "bad_four.csv",
            3,
            17,
            "at most 3 are read (distance, left height, right height)",
        ),
        (
            "bad_four_header.csv",
            2,
            13,
            "too many columns: found 4; at most 3",
        ),
        (
            "bad_extra.csv",
            3,
            11,
            "found 3 fields but the header has 2 columns",
        ),
        (
            "bad_right_only.csv",
            1,
            12,
            "a right track needs a left one",
        ),
    ];
    for (name, line, column, msg) in cases {
        let (l, c, m, path) = file_err(name);
        assert_eq!((l, c), (line, column), "{name}: {m}");
        assert!(m.contains(msg), "{name}: message `{m}` lacks `{msg}`");
        assert!(path.ends_with(name));
    }
    // the Display form is file:line:column: message, also through a road spec
    let spec = RoadSpec::File(FileSpec {
        path: data("bad_text.csv"),
        height_unit: None,
        spacing_m: None,
    });
    let e = spec.build(10.0, 10.0).unwrap_err().to_string();
    assert!(
        e.ends_with("bad_text.csv:3:5: `abc` is not a number"),
        "{e}"
    );
    let e = file::read_tracks(&data("missing.csv"), None).unwrap_err();
    assert!(matches!(e, RoadError::Io { .. }));
}

#[test]
fn good_files_read_both_tracks_and_units() {
    let m = file::read_tracks(&data("good_two_track.csv"), None).unwrap();
    assert_eq!(m.left.dx_m, 0.5);
    assert_eq!(m.right.as_ref().unwrap().heights_m[0], 0.001);
    let m = file::read_tracks(&data("good_mm.tsv"), None).unwrap();
    assert!((m.left.heights_m[2] - 0.003).abs() < 1e-15);
    assert!(file::read_tracks(&data("good_mm.tsv"), Some(HeightUnit::M)).is_err());
    // the road uses the third column as the right track by default
    let spec = RoadSpec::File(FileSpec {
        path: data("good_two_track.csv"),
        height_unit: None,
        spacing_m: None,
    });
    let road = spec.build(10.0, 1.0).unwrap();
    assert!((road.left.eval(0.5).0 - 0.002).abs() < 1e-12);
    assert!((road.right.eval(0.5).0 - 0.0).abs() < 1e-12);
    assert!((road.right.eval(1.5).0 - 0.002).abs() < 1e-12);
    let same = RoadSpec::TwoTrack {
        spec: Box::new(spec),
        right: RightTrack::Same,
    }
    .build(10.0, 1.0)
    .unwrap();
    assert_eq!(same.left, same.right);
}

#[test]
fn generated_csv_round_trips() {
    let r = IsoRoughness::class(IsoClass::D);
    let (l, rt) = iso_pair(&r, 0.1, 200.0, 3, &RightTrack::Independent).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("road.csv");
    let mut f = std::fs::File::create(&path).unwrap();
    file::write_csv(&mut f, &l, rt.as_ref()).unwrap();
    drop(f);
    let m = file::read_tracks(&path, None).unwrap();
    assert_eq!(m.left.heights_m.len(), l.heights_m.len());
    for (a, b) in m.left.heights_m.iter().zip(&l.heights_m) {
        assert_eq!(a, b); // `{:e}` prints the shortest round-tripping form
    }
    assert_eq!(m.right.unwrap().heights_m, rt.unwrap().heights_m);
}

#[test]
fn time_shifted_right_track() {
    let spec = RoadSpec::TwoTrack {
        spec: Box::new(RoadSpec::Iso(IsoSpec::class(IsoClass::C, 2))),
        right: RightTrack::Shift { shift_s: 0.1 },
    };
    let road = spec.build(20.0, 500.0).unwrap();
    for x in [0.0, 13.7, 250.0, 497.9] {
        assert_eq!(road.right.eval(x), road.left.eval(x + 2.0));
    }
    assert!(
        road.label.ends_with("right track 0.1 s ahead of the left"),
        "{}",
        road.label
    );
    let sine = RoadSpec::TwoTrack {
        spec: Box::new(RoadSpec::Sine {
            amplitude_m: 0.01,
            wavelength_m: Some(7.0),
            frequency_hz: None,
            phase_rad: 0.0,
        }),
        right: RightTrack::Shift { shift_s: 1.0 },
    };
    let road = sine.build(5.0, 100.0).unwrap();
    assert!((road.right.eval(3.0).0 - road.left.eval(8.0).0).abs() < 1e-12);
    assert!(matches!(road.right, Track::Sine { .. }));
}

#[derive(clap::Parser)]
struct RoadCli {
    #[command(subcommand)]
    cmd: roadrig::cli::road::RoadCommand,
}

fn cli(args: &[&str]) -> anyhow::Result<()> {
    use clap::Parser;
    let c = RoadCli::try_parse_from(std::iter::once("road").chain(args.iter().copied()))?;
    roadrig::cli::road::run(c.cmd)
}

#[test]
fn cli_gen_psd_iri() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("c.csv");
    let csv_s = csv.to_str().unwrap();
    cli(&[
        "gen",
        "--class",
        "C",
        "--length",
        "3000",
        "--spacing",
        "0.05",
        "--seed",
        "7",
        "--csv",
        csv_s,
    ])
    .unwrap();
    let m = file::read_tracks(&csv, None).unwrap();
    assert_eq!(m.left.heights_m.len(), 60001);
    assert!(m.right.is_none());
    // the file holds exactly the library's road
    let lib = iso8608::synthesize(&IsoRoughness::class(IsoClass::C), 0.05, 3000.0, 7).unwrap();
    assert_eq!(m.left.heights_m, lib.heights_m[..60001].to_vec());
    let a = roadrig::cli::road::psd_analysis(&m.left, None).unwrap();
    assert_eq!(a.class, IsoClass::C);
    assert!(
        (a.gd_n0_m3 / IsoClass::C.gd_n0_m3() - 1.0).abs() < 0.3,
        "{}",
        a.gd_n0_m3
    );
    let out = dir.path().join("psd.csv");
    cli(&["psd", csv_s, "--csv", out.to_str().unwrap()]).unwrap();
    cli(&["psd", csv_s, "--json"]).unwrap();
    cli(&["iri", csv_s, "--segment", "500"]).unwrap();
    cli(&["iri", csv_s, "--json"]).unwrap();
    let two = dir.path().join("two.csv");
    cli(&[
        "gen",
        "--gd-n0",
        "1e-3",
        "--waviness",
        "2.5",
        "--length",
        "100",
        "--two-track",
        "coherent",
        "--csv",
        two.to_str().unwrap(),
    ])
    .unwrap();
    assert!(file::read_tracks(&two, None).unwrap().right.is_some());
    // errors, never panics
    assert!(cli(&["gen", "--class", "Q", "--csv", csv_s]).is_err());
    assert!(cli(&["gen", "--length", "10"]).is_err());
    assert!(cli(&["gen", "--class", "C", "--spacing", "-1", "--csv", csv_s]).is_err());
    assert!(
        cli(&["iri", data("bad_text.csv").to_str().unwrap()])
            .unwrap_err()
            .to_string()
            .contains("bad_text.csv:3:5")
    );
    // Too short, and said with the file's name.
    let short = data("good_two_track.csv");
    let e = cli(&["psd", short.to_str().unwrap()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("{}: profile has", short.display())) && e.contains("at least 64"),
        "{e}"
    );
    assert!(cli(&["iri", csv_s, "--segment", "0"]).is_err());
}

#[test]
fn cli_refuses_what_the_methods_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("c.csv");
    let csv_s = csv.to_str().unwrap();
    let make = |len: &str, dx: &str| {
        cli(&[
            "gen",
            "--class",
            "C",
            "--length",
            len,
            "--spacing",
            dx,
            "--csv",
            csv_s,
        ])
        .unwrap()
    };
    let err = |args: &[&str]| cli(args).unwrap_err().to_string();
    // IRI: a profile shorter than the 11 m lead-in, a segment below 0.25 m
    make("3", "0.05");
    let e = err(&["iri", csv_s]);
    assert!(e.contains("3 m long") && e.contains("11 m lead-in"), "{e}");
    make("3000", "0.05");
    let e = err(&["iri", csv_s, "--segment", "0.1"]);
    assert!(
        e.contains("--segment 0.1 m") && e.contains("at least 0.25 m"),
        "{e}"
    );
    cli(&["iri", csv_s, "--segment", "0.25"]).unwrap();
    // IRI: a segment longer than the profile, as psd says it
    let e = err(&["iri", csv_s, "--segment", "10000"]);
    assert!(
        e.starts_with(&format!(
            "{csv_s}: --segment 10000 m is longer than the profile (3000 m at 0.05 m)"
        )) && e.contains("give at most 3000 m"),
        "{e}"
    );
    cli(&["iri", csv_s, "--segment", "3000"]).unwrap();
    // PSD: a segment too short names the segment and the lowest band's need
    for s in ["0.1", "1"] {
        let e = err(&["psd", csv_s, "--segment", s]);
        assert!(
            e.contains(&format!("--segment {s} m is too short"))
                && e.contains(
                    "the lowest band (0.0110–0.0221 cycles/m) needs a segment of at least"
                ),
            "{e}"
        );
        assert!(!e.contains("the profile ("), "{e}");
    }
    let e = err(&["psd", csv_s, "--segment", "10000"]);
    assert!(e.contains("longer than the profile (3000.0 m"), "{e}");
    assert!(e.starts_with(&format!("{csv_s}: ")), "{e}");
    let a = roadrig::cli::road::psd_analysis(&file::read_tracks(&csv, None).unwrap().left, None)
        .unwrap();
    assert!((a.segment_m - 409.6).abs() < 1e-9, "{}", a.segment_m);
    cli(&["psd", csv_s, "--segment", "3000"]).unwrap();
    // the default 100 m IRI segment on a shorter profile is the whole profile
    make("50", "0.05");
    cli(&["iri", csv_s]).unwrap();
}

#[test]
fn gen_ends_at_the_first_sample_at_or_past_the_length_without_float_noise() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("c.csv");
    let csv_s = csv.to_str().unwrap();
    let distances = |len: &str, dx: &str| -> Vec<String> {
        cli(&[
            "gen",
            "--class",
            "C",
            "--length",
            len,
            "--spacing",
            dx,
            "--csv",
            csv_s,
        ])
        .unwrap();
        std::fs::read_to_string(&csv)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().to_string())
            .collect()
    };
    assert_eq!(distances("1", "0.3"), ["0.0", "0.3", "0.6", "0.9", "1.2"]);
    assert_eq!(distances("1", "2"), ["0", "2"]);
    assert_eq!(
        distances("1", "0.25"),
        ["0.00", "0.25", "0.50", "0.75", "1.00"]
    );
    let d = distances("10", "0.05");
    assert_eq!(d.len(), 201);
    assert_eq!(d[199], "9.95");
    assert_eq!(d[200], "10.00");
    for x in distances("300", "0.1") {
        assert!(x.len() <= 5, "{x}");
    }
    assert_eq!(roadrig::cli::road::gen_sample_count(300.0, 0.1), 3001);
    assert_eq!(roadrig::cli::road::gen_sample_count(3000.0, 0.05), 60001);
}

/// The road profiles shipped in `assets/roads`: each reads, says what it is,
/// and drives a vehicle through `--road file:path=…` typed from the
/// repository's root (paths in `--road` are the shell's, not the preset
/// folder's). The synthetic road is exactly what the command in its header
/// makes today (the same seed, the same road on every machine and version).
#[test]
fn shipped_road_profiles() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let two = root.join("assets/roads/iso-c-two-track-300m.csv");
    let text = std::fs::read_to_string(&two).unwrap();
    let command = text
        .lines()
        .find_map(|l| l.strip_prefix("# Made with: roadrig road "))
        .expect("the header says how the file was made");
    let dir = tempfile::tempdir().unwrap();
    let again = dir.path().join("again.csv");
    let mut args: Vec<&str> = command.split_whitespace().collect();
    let again_s = again.to_str().unwrap();
    args.extend(["--csv", again_s]);
    cli(&args).unwrap();
    let (shipped, made) = (
        file::read_tracks(&two, None).unwrap(),
        file::read_tracks(&again, None).unwrap(),
    );
    assert_eq!(shipped.left.heights_m.len(), 3001);
    assert_eq!(shipped.left.heights_m, made.left.heights_m);
    assert_eq!(
        shipped.right.unwrap().heights_m,
        made.right.unwrap().heights_m
    );
    let a = roadrig::cli::road::psd_analysis(&shipped.left, None).unwrap();
    assert_eq!(a.class, IsoClass::C);

    // The hump: heights in mm by its header, resampled at 5 cm; 75 mm at
    // the crown (the middle of its 3.7 m), flat before and after.
    let hump = root.join("assets/roads/round-top-hump-75mm.tsv");
    let h = file::read_tracks(&hump, None).unwrap().left;
    assert!((h.dx_m - 0.05).abs() < 1e-12, "{}", h.dx_m);
    let (i_max, max) = h
        .heights_m
        .iter()
        .copied()
        .enumerate()
        .fold((0, f64::MIN), |m, (i, z)| if z > m.1 { (i, z) } else { m });
    assert!((max - 0.075).abs() < 1e-6, "crown {max} m");
    let crown_m = h.x0_m + i_max as f64 * h.dx_m;
    assert!((crown_m - 6.85).abs() <= 0.05, "crown at {crown_m} m");
    assert_eq!(h.heights_m[(4.9 / 0.05) as usize], 0.0);
    assert_eq!(h.heights_m[(9.0 / 0.05) as usize], 0.0);

    for (road, preset) in [
        (
            "assets/roads/round-top-hump-75mm.tsv",
            "presets/car-quarter.toml",
        ),
        (
            "assets/roads/iso-c-two-track-300m.csv",
            "presets/truck-full.toml",
        ),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .current_dir(root)
            .args(["run", preset, "--distance", "20", "--json", "-"])
            .arg("--road")
            .arg(format!("file:path={road}"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{road}: {stderr}");
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let max_n = json["tyres"][0]["max_n"].as_f64().unwrap();
        let static_n = json["tyres"][0]["static_n"].as_f64().unwrap();
        assert!(
            max_n > 1.05 * static_n,
            "{road}: the road moves the tyre: {max_n} N"
        );
    }
}

/// `road psd --track right` analyses a two-track file's third column (the
/// left track is the default, and a note says the right one is there); a
/// file of one track refuses it.
#[test]
fn road_psd_analyses_either_track() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let psd = |file: &str, extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .current_dir(root)
            .args(["road", "psd", file])
            .args(extra)
            .output()
            .unwrap()
    };
    let two = "assets/roads/iso-c-two-track-300m.csv";
    let json = |out: &std::process::Output| -> serde_json::Value {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let left = json(&psd(two, &["--json"]));
    let right = json(&psd(two, &["--json", "--track", "right"]));
    assert_eq!(left["track"], "left");
    assert_eq!(right["track"], "right");
    let tracks = file::read_tracks(&root.join(two), None).unwrap();
    let expected = roadrig::cli::road::psd_analysis(&tracks.right.unwrap(), None).unwrap();
    assert_eq!(right["gd_n0_m3"].as_f64(), Some(expected.gd_n0_m3));
    assert_ne!(left["gd_n0_m3"], right["gd_n0_m3"]);
    let table = psd(two, &[]);
    assert!(String::from_utf8_lossy(&table.stderr).contains("--track right analyses it"));
    let one = psd(
        "assets/roads/round-top-hump-75mm.tsv",
        &["--track", "right"],
    );
    assert!(!one.status.success());
    assert!(
        String::from_utf8_lossy(&one.stderr).contains("the file has one track"),
        "{}",
        String::from_utf8_lossy(&one.stderr)
    );
}

/// `road iri` on a profile sampled coarser than ASTM E1926's 0.3 m still
/// rates it, and warns that the figure comes out low; a fine one does not.
#[test]
fn iri_warns_of_a_profile_coarser_than_the_standard_asks() {
    let dir = tempfile::tempdir().unwrap();
    let rate = |spacing: &str| {
        let csv = dir.path().join(format!("road-{spacing}.csv"));
        let bin = env!("CARGO_BIN_EXE_roadrig");
        let generated = std::process::Command::new(bin)
            .args([
                "road",
                "gen",
                "--class",
                "C",
                "--length",
                "200",
                "--spacing",
                spacing,
                "--csv",
            ])
            .arg(&csv)
            .output()
            .unwrap();
        assert!(generated.status.success());
        let out = std::process::Command::new(bin)
            .args(["road", "iri"])
            .arg(&csv)
            .output()
            .unwrap();
        assert!(out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(rate("1").contains("ASTM E1926 asks for 0.3 m or finer"));
    assert!(!rate("0.1").contains("warning"));
}

/// An ISO road is the same realisation for every length in one synthesis
/// block (819.2 m at the default band and spacing, README), cut to that
/// length, and another from the first metre on past it; the presets' note
/// on class B's IRI (4.36 m/km for the block of their own runs) holds.
#[test]
fn iso_roads_of_one_synthesis_block_are_one_road() {
    let bin = env!("CARGO_BIN_EXE_roadrig");
    let road_gen = |length: &str| -> Vec<String> {
        let o = std::process::Command::new(bin)
            .args([
                "road", "gen", "--class", "B", "--seed", "1", "--length", length,
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout)
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    };
    let (short, block, past) = (road_gen("200"), road_gen("800"), road_gen("820"));
    assert_eq!(short.len(), 4002, "header and 0–200 m at 0.05 m");
    assert_eq!(short[..], block[..short.len()], "200 m and 800 m: one road");
    assert_ne!(short[100], past[100], "820 m: another road from the start");

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("b800.csv");
    std::fs::write(&file, block.join("\n")).unwrap();
    let v = common::roadrig_json([
        "road",
        "iri",
        file.to_str().unwrap(),
        "--segment",
        "800",
        "--json",
        "-",
    ]);
    let iri = v["iri_m_per_km"].as_f64().unwrap();
    assert!((iri - 4.36).abs() < 0.005, "{iri}");
}

/// A coherent right track's coherence model takes the vehicle's own track
/// width (truck-full: wheels at y = ±1.1 m, 2.2 m apart) unless the road
/// gives `track_width_m`: the road it builds is the one an explicit width
/// of the same value builds, and follows the vehicle's track when that
/// changes. A vehicle without a right side keeps the 2.0 m default. The
/// run says which width it used and where it came from (text and JSON).
#[test]
fn a_coherent_right_track_takes_the_vehicles_track_width() {
    use roadrig::preset::{self, Overrides};
    use roadrig::road::tracks::DEFAULT_TRACK_WIDTH_M;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let load = |name: &str, road: &str, set: &[&str]| {
        preset::load(
            &root.join("presets").join(name),
            &Overrides {
                set: set.iter().map(|s| s.to_string()).collect(),
                road: Some(road.to_string()),
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("{road}: {e}"))
    };
    let coherent = "iso:class=C,seed=3,length_m=400,right=coherent";
    let width_of = |p: &preset::Preset| match &p.road {
        RoadSpec::TwoTrack {
            right: RightTrack::Coherent { track_width_m },
            ..
        } => *track_width_m,
        other => panic!("{other:?}"),
    };
    let built = |p: &preset::Preset| roadrig::run::build_road(p).unwrap();
    // 0.9 m either side: a 1.8 m track.
    let narrow: Vec<String> = ["front_left", "front_right", "rear_left", "rear_right"]
        .iter()
        .map(|w| {
            let y = if w.ends_with("left") { 0.9 } else { -0.9 };
            format!("vehicle.bodies.{w}_wheel.y_m={y}")
        })
        .collect();
    let narrow: Vec<&str> = narrow.iter().map(String::as_str).collect();

    let own = load("truck-full.toml", coherent, &[]);
    assert_eq!(width_of(&own), 2.2);
    let w = own.track_width.as_ref().unwrap();
    assert_eq!((w.track_width_m, w.source), (2.2, "vehicle"));
    let explicit = load(
        "truck-full.toml",
        &format!("{coherent},track_width_m=2.2"),
        &[],
    );
    assert_eq!(
        explicit.track_width.as_ref().unwrap().source,
        "road.track_width_m"
    );
    let own_road = built(&own);
    assert_eq!(own_road.right, built(&explicit).right);
    assert_ne!(own_road.right, own_road.left);

    let narrowed = load("truck-full.toml", coherent, &narrow);
    assert_eq!(width_of(&narrowed), 1.8);
    let explicit_narrow = load(
        "truck-full.toml",
        &format!("{coherent},track_width_m=1.8"),
        &[],
    );
    let narrow_road = built(&narrowed);
    assert_eq!(narrow_road.right, built(&explicit_narrow).right);
    assert_ne!(narrow_road.right, own_road.right);
    assert_eq!(narrow_road.left, own_road.left);
    // Axles of different tracks: their mean, each named.
    let splayed = load(
        "truck-full.toml",
        coherent,
        &[
            "vehicle.bodies.rear_left_wheel.y_m=1.2",
            "vehicle.bodies.rear_right_wheel.y_m=-1.2",
        ],
    );
    let w = splayed.track_width.as_ref().unwrap();
    assert!((w.track_width_m - 2.3).abs() < 1e-12, "{w:?}");
    assert!(w.note.contains("(front 2.2 m, rear 2.4 m)"), "{w:?}");
    // An explicit width wins over the vehicle's.
    let kept = load(
        "truck-full.toml",
        &format!("{coherent},track_width_m=2.2"),
        &narrow,
    );
    assert_eq!(built(&kept).right, own_road.right);

    // No right side: the default, said so.
    let quarter = load("car-quarter.toml", coherent, &[]);
    assert_eq!(width_of(&quarter), DEFAULT_TRACK_WIDTH_M);
    let w = quarter.track_width.as_ref().unwrap();
    assert_eq!(w.source, "default");
    assert!(
        w.note
            .contains("no tyre of this vehicle is on the right track"),
        "{w:?}"
    );
    // Other right tracks have no width to report.
    assert!(
        load("truck-full.toml", "iso:class=C", &[])
            .track_width
            .is_none()
    );

    let bin = env!("CARGO_BIN_EXE_roadrig");
    let truck = root.join("presets/truck-full.toml");
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(bin)
            .arg("run")
            .arg(&truck)
            .args(["--road", coherent, "--duration", "0.2"])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let text = run(&[]);
    assert!(
        text.contains(
            "track width   2.2 m for the coherent right track, the vehicle's: its left and right tyres are 2.2 m apart"
        ),
        "{text}"
    );
    let v: serde_json::Value = serde_json::from_str(&run(&["--json", "-"])).unwrap();
    let w = &v["coherent_track_width"];
    assert_eq!(w["track_width_m"].as_f64(), Some(2.2), "{w}");
    assert_eq!(w["source"].as_str(), Some("vehicle"), "{w}");
    assert!(
        v["road"].as_str().unwrap().contains("track width 2.2 m"),
        "{v}"
    );
}
