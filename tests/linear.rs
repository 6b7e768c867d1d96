//! Linear analysis: modes, frequency response, predicted PSD, road friendliness.

mod common;

use std::f64::consts::TAU;
use std::path::Path;

use nalgebra::{Complex, DMatrix, DVector};
use roadrig::analysis::frf::{FrfInput, FrfModel, FrfOutput};
use roadrig::analysis::modes::{
    LinearOptions, damped_modes, linearise_model, modes_of, quadratic_residual, road_friendliness,
    undamped_modes,
};
use roadrig::analysis::psd_predict::{IsoRoad, compare_psd, iso_road};
use roadrig::model::linear::LinearModel;
use roadrig::model::test_models::quarter_car;
use roadrig::model::{Damper, DamperLaw, DamperRole, Model};
use roadrig::preset::{self, Overrides};
use roadrig::road::iso8608::{IsoClass, IsoRoughness};
use roadrig::road::spec::{IsoSpec, RoadSpec};
use roadrig::road::{Road, Track};
use roadrig::solve::{Integrator, RunSettings, Simulation};

fn preset_model(name: &str) -> Model {
    preset::load(Path::new(&format!("presets/{name}")), &Overrides::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .model
}

/// A linear quarter car with linear suspension and tyre damping.
fn test_car() -> Model {
    quarter_car(300.0, 40.0, 20_000.0, 1500.0, 200_000.0, 100.0)
}

#[test]
fn undamped_two_dof_matches_closed_form_and_reconstructs() {
    let (ms, mu, ks, kt) = (3400.0, 350.0, 300_000.0, 1.0e6);
    let l = linearise_model(
        &quarter_car(ms, mu, ks, 0.0, kt, 0.0),
        &LinearOptions::default(),
    )
    .unwrap();
    // characteristic quadratic in ω²: ms mu ω⁴ − (ms (ks + kt) + mu ks) ω² + ks kt = 0
    let (a, b, c) = (ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt);
    let disc = (b * b - 4.0 * a * c).sqrt();
    let w = [
        ((-b - disc) / (2.0 * a)).sqrt(),
        ((-b + disc) / (2.0 * a)).sqrt(),
    ];
    let u = undamped_modes(&l.lin);
    assert_eq!(u.len(), 2);
    for i in 0..2 {
        assert!(
            (u[i].omega_rad_s - w[i]).abs() < 1e-9 * w[i],
            "mode {i}: {} vs {} rad/s",
            u[i].omega_rad_s,
            w[i]
        );
        // K φ = ω² M φ
        let phi = &u[i].shape;
        let r = &l.lin.k * phi - &l.lin.m * phi * (u[i].omega_rad_s * u[i].omega_rad_s);
        let scale = (&l.lin.k * phi).norm();
        assert!(
            r.norm() < 1e-9 * scale,
            "undamped residual {}",
            r.norm() / scale
        );
    }
    // the damped solver with zero damping gives the same frequencies
    let d = damped_modes(&l.model, &l.lin).unwrap();
    assert_eq!(d.len(), 2);
    for i in 0..2 {
        assert!((d[i].frequency_hz * TAU - w[i]).abs() < 1e-9 * w[i]);
        assert!(d[i].damping_ratio.abs() < 1e-9);
    }
    assert_eq!(d[0].name, "body bounce");
    assert_eq!(d[1].name, "wheel hop");
}

#[test]
fn undamped_modes_reconstruct_on_presets() {
    for p in [
        "truck-quarter-cabin.toml",
        "truck-half.toml",
        "truck-half-cabin.toml",
        "truck-full.toml",
        "truck-quarter-pavement.toml",
    ] {
        let l = linearise_model(&preset_model(p), &LinearOptions::default()).unwrap();
        for m in undamped_modes(&l.lin) {
            let phi: &DVector<f64> = &m.shape;
            let r = &l.lin.k * phi - &l.lin.m * phi * (m.omega_rad_s * m.omega_rad_s);
            let scale = (&l.lin.k * phi).norm();
            assert!(
                r.norm() < 1e-9 * scale,
                "{p}: {} Hz residual {}",
                m.frequency_hz,
                r.norm() / scale
            );
        }
    }
}

#[test]
fn damped_modes_reconstruct_quadratic_eigenproblem_on_presets() {
    for p in [
        "truck-quarter-cabin.toml",
        "truck-half.toml",
        "truck-half-cabin.toml",
        "truck-full.toml",
        "truck-quarter-pavement.toml",
        "car-quarter.toml",
    ] {
        let (l, modes) = modes_of(&preset_model(p), &LinearOptions::default()).unwrap();
        assert_eq!(
            modes
                .iter()
                .map(|m| if m.eigenvalue_im > 0.0 { 2 } else { 1 })
                .sum::<usize>(),
            2 * l.lin.m.nrows(),
            "{p}: every eigenvalue accounted for"
        );
        for m in &modes {
            let r = quadratic_residual(&l.lin, m);
            assert!(r < 1e-9, "{p} {}: (λ²M + λC + K)φ residual {r:e}", m.name);
            let max = m.shape.iter().map(|s| s.magnitude).fold(0.0, f64::max);
            assert!((max - 1.0).abs() < 1e-12);
        }
    }
}

/// The stiffest mode, which bounds an explicit integrator's step and is
/// named in its instability message, is the damped eigenvalue of largest
/// magnitude and the DOF that carries it: the wheel's hop on a quarter car,
/// and an overdamped wheel mode when the tyre's damping is huge (|λ| ≈
/// (c_s + c_t) / m_u, far above the undamped wheel hop's ω).
#[test]
fn the_stiffest_mode_is_the_largest_eigenvalue_and_its_dof() {
    for (c_t, overdamped) in [(100.0, false), (1.0e6, true)] {
        let model = quarter_car(300.0, 40.0, 20_000.0, 1500.0, 200_000.0, c_t);
        let (l, modes) = modes_of(&model, &LinearOptions::default()).unwrap();
        let s = l.lin.stiffest().unwrap();
        let largest = modes
            .iter()
            .map(|m| m.eigenvalue().norm())
            .fold(0.0, f64::max);
        assert!(
            (s.rate - largest).abs() < 1e-9 * largest,
            "{} {largest}",
            s.rate
        );
        assert_eq!(l.lin.dof_names[s.dof], "unsprung.heave", "c_t = {c_t}");
        let text = s.describe(&l.lin.dof_names);
        assert_eq!(text.contains("overdamped"), overdamped, "{text}");
        if overdamped {
            let expected = (1500.0 + c_t) / 40.0;
            assert!(
                (s.rate / expected - 1.0).abs() < 0.01,
                "{} {expected}",
                s.rate
            );
            assert!(
                text.contains(&format!("|λ| = {:.3e} 1/s", s.rate)),
                "{text}"
            );
        } else {
            assert!(text.starts_with("unsprung.heave at "), "{text}");
            assert!(text.contains(" Hz, ζ = "), "{text}");
        }
    }
}

/// |R(z)| of the Taylor polynomial of e^z of degree `p`: the stability
/// polynomial of an explicit Runge–Kutta method of p stages and order p
/// (rk4, bs3, heun2), evaluated directly.
fn amplification(p: u32, z: Complex<f64>) -> f64 {
    let mut term = Complex::new(1.0, 0.0);
    let mut sum = term;
    for k in 1..=p {
        term = term * z / k as f64;
        sum += term;
    }
    sum.norm()
}

/// The first h where |R(h λ)| exceeds 1, by a plain scan of 10⁵ points
/// up to 4/|λ| (for damping ratios where |R| − 1 is not lost to rounding).
fn first_unstable_step(p: u32, lam: Complex<f64>) -> f64 {
    let step = 4e-5 / lam.norm();
    (1..100_000)
        .map(|k| k as f64 * step)
        .find(|&h| amplification(p, lam * h) > 1.0)
        .unwrap()
}

/// The step limit of each integrator on a damped quarter car is where the
/// amplification of one of its modes first exceeds 1: every mode has
/// |R(hλ)| ≤ 1 just below it, the mode it names has |R| > 1 just above,
/// and it is the least of the modes' first unstable steps found by a plain
/// scan. It is not the rule of thumb (imaginary-axis radius / |λ|max):
/// the wheel hop's damping (ζ ≈ 0.24) moves its eigenvalue off the axis.
#[test]
fn step_limits_are_where_a_modes_amplification_first_exceeds_one() {
    let l = linearise_model(&test_car(), &LinearOptions::default()).unwrap();
    let eig = l.lin.eigenvalues().unwrap();
    for m in Integrator::ALL {
        let p = m.order();
        let limit = m.step_limit(&l.lin).unwrap();
        let h = limit.dt_s;
        for &lam in &eig {
            let below = amplification(p, lam * (h * (1.0 - 1e-6)));
            assert!(below <= 1.0 + 1e-12, "{m}: |R| = {below} at λ = {lam}");
        }
        let lam = limit.mode.eigenvalue;
        assert!(
            eig.iter().any(|z| (z - lam).norm() < 1e-9 * lam.norm()),
            "{m}: {lam} is an eigenvalue"
        );
        let above = amplification(p, lam * (h * (1.0 + 1e-6)));
        assert!(above > 1.0, "{m}: |R| = {above} just above the limit");
        let scanned = eig
            .iter()
            .map(|&z| first_unstable_step(p, z))
            .fold(f64::INFINITY, f64::min);
        assert!(
            (scanned / h - 1.0).abs() < 1e-4,
            "{m}: {h} vs the scan's {scanned}"
        );
        assert_eq!(l.lin.dof_names[limit.mode.dof], "unsprung.heave", "{m}");
        let text = limit.mode.describe(&l.lin.dof_names);
        assert!(
            text.starts_with("unsprung.heave at ") && text.contains("ζ = 0.2"),
            "{m}: {text}"
        );
        let rule_of_thumb = match m {
            Integrator::Rk4 => 2.828,
            Integrator::BogackiShampine3 => 1.732,
            Integrator::Heun2 => 0.5,
        } / l.lin.stiffest().unwrap().rate;
        assert!(
            (h / rule_of_thumb - 1.0).abs() > 0.01,
            "{m}: {h} is the rule of thumb's {rule_of_thumb}"
        );
    }
}

/// How much a small disturbance (a 1 nm step in the road) grows over a
/// run of the quarter car at step `dt`: its largest deviation from the new
/// rest (every DOF `height` up) over the last quarter of the run over that
/// of the first quarter after the step. The tyre must stay on the road (a
/// linear model).
fn disturbance_growth(model: &Model, integrator: Integrator, dt: f64, steps: usize) -> f64 {
    let height = 1e-9;
    let step = Track::Step {
        at_m: 1.0,
        height_m: height,
        rise_m: 0.2,
    };
    let road = Road {
        left: step.clone(),
        right: step,
        label: "step".into(),
    };
    let speed = 10.0;
    let set = RunSettings {
        speed_mps: speed,
        duration_s: 0.2 + steps as f64 * dt,
        dt_s: dt,
        integrator,
        output_every: 1,
        ..Default::default()
    };
    let out = Simulation::new(model, &road, &set).unwrap().run().unwrap();
    assert!(
        out.tyres[0].in_contact.iter().all(|&c| c),
        "{integrator} dt = {dt}: the tyre left the road"
    );
    let after: Vec<usize> = (0..out.len())
        .filter(|&i| out.time_s[i] > 1.2 / speed)
        .collect();
    let deviation = |i: usize| {
        out.dofs
            .iter()
            .map(|d| (d.displacement[i] - height).abs())
            .fold(0.0, f64::max)
    };
    let quarter = after.len() / 4;
    let first = after[..quarter]
        .iter()
        .map(|&i| deviation(i))
        .fold(0.0, f64::max);
    let last = after[after.len() - quarter..]
        .iter()
        .map(|&i| deviation(i))
        .fold(0.0, f64::max);
    last / first
}

/// The limit is the simulation's: on the damped quarter car a disturbance
/// dies out at 0.95 of each integrator's limit and grows at 1.05 of it
/// (as the amplification of the mode that sets it says).
#[test]
fn runs_are_stable_below_the_step_limit_and_grow_above_it() {
    let model = test_car();
    let l = linearise_model(&model, &LinearOptions::default()).unwrap();
    for m in Integrator::ALL {
        let limit = m.step_limit(&l.lin).unwrap();
        let h = limit.dt_s;
        // Enough steps for the mode's amplification just above the limit
        // to grow a disturbance 10⁴ times (the tyre stays on the road).
        let rho = amplification(m.order(), limit.mode.eigenvalue * (1.05 * h));
        let steps = ((1e4_f64.ln() / rho.ln()).ceil() as usize).clamp(40, 4000);
        let stable = disturbance_growth(&model, m, 0.95 * h, steps);
        let unstable = disturbance_growth(&model, m, 1.05 * h, steps);
        assert!(stable < 0.5, "{m}: grew {stable}× at 0.95 × {h} s");
        assert!(unstable > 100.0, "{m}: grew {unstable}× at 1.05 × {h} s");
    }
}

/// The limiting mode is not always the stiffest. A real eigenvalue −a (a
/// wheel held by a huge tyre damping) gives the closed forms: rk4 2.785/a,
/// bs3 2.513/a, Heun 2/a. A nearly undamped body (ζ ≈ 1e-4) under a
/// well-damped wheel bounds Heun's step (|R|² ≈ 1 − 2ζr + r⁴/4 on it, so
/// r ≈ (8ζ)^{1/3}) but not rk4's or bs3's, which are stable on the
/// imaginary axis.
#[test]
fn the_limiting_mode_follows_the_eigenvalues_direction() {
    let overdamped = quarter_car(300.0, 40.0, 20_000.0, 1500.0, 200_000.0, 1.0e6);
    let l = linearise_model(&overdamped, &LinearOptions::default()).unwrap();
    for (m, x) in [
        (Integrator::Rk4, 2.785_293_563),
        (Integrator::BogackiShampine3, 2.512_745_327),
        (Integrator::Heun2, 2.0),
    ] {
        let limit = m.step_limit(&l.lin).unwrap();
        assert_eq!(limit.mode.eigenvalue.im, 0.0, "{m}");
        let a = limit.mode.rate;
        assert!(
            (limit.dt_s * a / x - 1.0).abs() < 1e-8,
            "{m}: {} vs {x}",
            limit.dt_s * a
        );
        let text = limit.mode.describe(&l.lin.dof_names);
        assert!(
            text.starts_with("unsprung.heave, overdamped"),
            "{m}: {text}"
        );
    }

    // Two uncoupled oscillators: 100 rad/s at ζ = 0.5 and 30 rad/s at ζ = 1e-4.
    let (stiff, light) = ((100.0, 0.5), (30.0, 1e-4));
    let lin = LinearModel {
        dof_names: vec!["stiff.heave".into(), "light.heave".into()],
        m: DMatrix::identity(2, 2),
        c: DMatrix::from_diagonal(&DVector::from_vec(vec![
            2.0 * stiff.1 * stiff.0,
            2.0 * light.1 * light.0,
        ])),
        k: DMatrix::from_diagonal(&DVector::from_vec(vec![
            stiff.0 * stiff.0,
            light.0 * light.0,
        ])),
        input_k: DMatrix::zeros(2, 0),
        input_c: DMatrix::zeros(2, 0),
    };
    assert_eq!(lin.dof_names[lin.stiffest().unwrap().dof], "stiff.heave");
    let heun = Integrator::Heun2.step_limit(&lin).unwrap();
    assert_eq!(lin.dof_names[heun.mode.dof], "light.heave");
    let r = heun.dt_s * heun.mode.rate;
    assert!((r / (8.0 * light.1).cbrt() - 1.0).abs() < 0.01, "{r}");
    assert!((heun.mode.rate / light.0 - 1.0).abs() < 1e-9);
    let text = heun.mode.describe(&lin.dof_names);
    assert!(text.contains("light.heave at 4.8 Hz, ζ = 1.0e-4"), "{text}");
    for m in [Integrator::Rk4, Integrator::BogackiShampine3] {
        let limit = m.step_limit(&lin).unwrap();
        assert_eq!(lin.dof_names[limit.mode.dof], "stiff.heave", "{m}");
    }
}

#[test]
fn mode_names_on_shipped_presets() {
    let names = |p: &str| -> Vec<String> {
        let (_, modes) = modes_of(&preset_model(p), &LinearOptions::default()).unwrap();
        modes.into_iter().map(|m| m.name).collect()
    };
    let q = names("truck-quarter-cabin.toml");
    for n in ["cabin bounce", "body bounce", "front wheel hop"] {
        assert!(q.contains(&n.to_string()), "truck-quarter-cabin: {q:?}");
    }
    let h = names("truck-half.toml");
    for n in ["pitch", "body bounce", "front wheel hop", "rear wheel hop"] {
        assert!(h.contains(&n.to_string()), "truck-half: {h:?}");
    }
    let pv = names("truck-quarter-pavement.toml");
    assert!(
        pv.contains(&"pavement".to_string()),
        "truck-quarter-pavement: {pv:?}"
    );
    let f = names("truck-full.toml");
    for n in [
        "roll",
        "pitch",
        "body bounce",
        "front wheel hop (in phase)",
        "front wheel hop (anti-phase)",
        "rear wheel hop (in phase)",
        "rear wheel hop (anti-phase)",
    ] {
        assert!(f.contains(&n.to_string()), "truck-full: {f:?}");
    }
    // names are unique
    for list in [&q, &h, &pv, &f] {
        let mut s = list.clone();
        s.sort();
        s.dedup();
        assert_eq!(s.len(), list.len(), "{list:?}");
    }
}

/// Least-squares fit of `a sin ωt + b cos ωt + c`; returns (amplitude, phase rad).
fn sine_fit(t: &[f64], y: &[f64], w: f64) -> (f64, f64) {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut aty = nalgebra::Vector3::<f64>::zeros();
    for (&ti, &yi) in t.iter().zip(y) {
        let r = nalgebra::Vector3::new((w * ti).sin(), (w * ti).cos(), 1.0);
        ata += r * r.transpose();
        aty += r * yi;
    }
    let x = ata.lu().solve(&aty).unwrap();
    ((x[0] * x[0] + x[1] * x[1]).sqrt(), x[1].atan2(x[0]))
}

#[test]
fn frf_matches_time_domain_sine_runs() {
    let model = test_car();
    let l = linearise_model(&model, &LinearOptions::default()).unwrap();
    let speed = 20.0;
    let frf = FrfModel {
        model: &l.model,
        lin: &l.lin,
        speed_mps: speed,
    };
    let input = FrfInput::all(&l.model);
    let tyre = FrfOutput::parse(&l.model, "tyre:tyre").unwrap();
    let accel = FrfOutput::parse(&l.model, "accel:sprung").unwrap();
    let amp = 0.002;
    for &f in &[0.5f64, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0, 11.0, 15.0, 25.0] {
        let periods = (4.0f64).max((2.0 * f).ceil());
        let fit_s = periods / f;
        let settle_s = 8.0;
        let settings = RunSettings {
            speed_mps: speed,
            duration_s: settle_s + fit_s,
            dt_s: 1e-3,
            integrator: Integrator::Rk4,
            output_every: 1,
            ..Default::default()
        };
        let track = Track::Sine {
            amplitude_m: amp,
            wavelength_m: speed / f,
            phase_rad: 0.0,
        };
        let road = Road {
            left: track.clone(),
            right: track,
            label: "sine".into(),
        };
        let sim = Simulation::new(&model, &road, &settings).unwrap();
        let out = sim.run().unwrap();
        assert!(
            out.tyres[0].in_contact.iter().all(|&c| c),
            "{f} Hz: the tyre must stay in contact"
        );
        // whole periods at the end of the run
        let n_fit = (fit_s / settings.dt_s).round() as usize;
        let n = out.len();
        let t = &out.time_s[n - n_fit - 1..n - 1];
        let w = TAU * f;
        for (o, series) in [
            (&tyre, out.tyres[0].dynamic_n().collect::<Vec<_>>()),
            (&accel, out.dofs[0].acceleration.clone()),
        ] {
            let (a_sim, ph_sim) = sine_fit(t, &series[n - n_fit - 1..n - 1], w);
            let h = frf.response(&input, o, f).unwrap();
            let a_lin = h.norm() * amp;
            let rel = (a_sim - a_lin).abs() / a_lin;
            assert!(
                rel < 0.005,
                "{f} Hz {}: simulated amplitude {a_sim:.6e}, FRF {a_lin:.6e} ({:.3} %)",
                o.name,
                100.0 * rel
            );
            let dph = ((ph_sim - h.arg() + 3.0 * std::f64::consts::PI).rem_euclid(TAU)
                - std::f64::consts::PI)
                .to_degrees();
            assert!(
                dph.abs() < 1.0,
                "{f} Hz {}: phase off by {dph:.3} deg",
                o.name
            );
        }
    }
}

#[test]
fn predicted_psd_matches_simulated_on_iso_road() {
    let model = test_car();
    let speed = 20.0;
    let settings = RunSettings {
        speed_mps: speed,
        duration_s: 300.0,
        dt_s: 1e-3,
        integrator: Integrator::Rk4,
        output_every: 2,
        ..Default::default()
    };
    let road = RoadSpec::Iso(IsoSpec::class(IsoClass::B, 7))
        .build(speed, speed * settings.duration_s + 20.0)
        .unwrap();
    let sim = Simulation::new(&model, &road, &settings).unwrap();
    let out = sim.run().unwrap();
    assert!(
        out.tyres[0].in_contact.iter().all(|&c| c),
        "class B should keep the tyre on the road"
    );
    let r = IsoRoughness::class(IsoClass::B);
    for name in ["tyre:tyre", "accel:sprung", "travel:suspension"] {
        let o = FrfOutput::parse(&sim.model, name).unwrap();
        let c = compare_psd(&sim, &out, &o, &IsoRoad::one_track(r, 0.05), 5.0, 8192, 0.1).unwrap();
        // octave bands inside the road band (0.22–56.6 Hz at 20 m/s), well below
        // the 250 Hz output Nyquist frequency
        let bands: Vec<_> = c
            .bands
            .iter()
            .filter(|b| b.lo_hz >= 0.5 && b.hi_hz <= 32.0)
            .collect();
        assert_eq!(bands.len(), 6, "{name}: {:?}", c.bands);
        for b in bands {
            assert!(
                b.difference_db.abs() < 1.5,
                "{name} {}–{} Hz: simulated vs predicted {:+.2} dB",
                b.lo_hz,
                b.hi_hz,
                b.difference_db
            );
        }
    }
}

/// The truck-full preset with its dampers made linear at the mean of their
/// compression and extension coefficients (what the linearisation uses), so
/// that the simulation is the linear model (the preset's 1:10 asymmetric
/// dampers alone move some bands by ~2 dB, one track or two), on `road`.
fn linear_full_truck(road: &str, duration_s: u32) -> preset::Preset {
    let mut set = vec![
        format!("run.duration_s={duration_s}"),
        "run.output_every=2".to_string(),
    ];
    for (d, c) in [
        ("front_left", 11_000),
        ("front_right", 11_000),
        ("rear_left", 22_000),
        ("rear_right", 22_000),
    ] {
        set.push(format!("vehicle.dampers.{d}.compression_nspm={c}"));
        set.push(format!("vehicle.dampers.{d}.extension_nspm={c}"));
    }
    preset::load(
        Path::new("presets/truck-full.toml"),
        &Overrides {
            set,
            road: Some(road.to_string()),
            ..Default::default()
        },
    )
    .unwrap()
}

/// A full car's predicted PSD combines the left- and right-side responses as
/// the road's right track relates the tracks (shifted, independent, coherent):
/// body roll and heave agree with the simulation per octave band as the one
/// track case does (before, the prediction drove every tyre with the left
/// track: roll ~1e-40 rad² against ~1e-6, +310 dB). The single tyre force,
/// which is not left–right symmetric, fixes the sign of the shift: the right
/// track read τ ahead is `H_R e^{+iωτ}` (the other sign is off by −7 dB in
/// 0.5–1 Hz with τ = 0.3 s).
#[test]
fn full_car_psd_prediction_follows_the_right_track() {
    use roadrig::analysis::psd_predict::predicted_rms;
    use roadrig::road::tracks::RightTrack;
    let cases: [(&str, &[&str], Option<RightTrack>); 4] = [
        (
            "iso:class=B,seed=1,right={shift_s=0.1}",
            &["disp:body.roll", "disp:body"],
            Some(RightTrack::Shift { shift_s: 0.1 }),
        ),
        (
            "iso:class=B,seed=1,right={shift_s=0.3}",
            &["tyre:front_left"],
            None,
        ),
        (
            "iso:class=B,seed=2,right=independent",
            &["disp:body.roll", "disp:body"],
            Some(RightTrack::Independent),
        ),
        (
            "iso:class=B,seed=3,right=coherent",
            &["disp:body.roll", "disp:body"],
            // the truck's own track: wheels at y = ±1.1 m
            Some(RightTrack::Coherent { track_width_m: 2.2 }),
        ),
    ];
    for (spec, outputs, right) in cases {
        let p = linear_full_truck(spec, 300);
        let road = iso_road(&p.road).unwrap();
        if let Some(right) = right {
            assert_eq!(road.right, right, "{spec}");
        }
        let res = roadrig::run::execute(&p).map_err(|e| e.error).unwrap();
        assert!(
            res.output
                .tyres
                .iter()
                .all(|t| t.in_contact.iter().all(|&c| c)),
            "{spec}: class B should keep the tyres on the road"
        );
        for name in outputs {
            let o = FrfOutput::parse(&res.sim.model, name).unwrap();
            let c = compare_psd(&res.sim, &res.output, &o, &road, 5.0, 8192, 0.1).unwrap();
            assert!(c.prediction.contains("H_L"), "{spec}: {}", c.prediction);
            let bands: Vec<_> = c
                .bands
                .iter()
                .filter(|b| b.lo_hz >= 0.5 && b.hi_hz <= 32.0)
                .collect();
            assert_eq!(bands.len(), 6, "{spec} {name}: {:?}", c.bands);
            for b in bands {
                assert!(
                    b.difference_db.abs() < 1.5,
                    "{spec} {name} {}–{} Hz: simulated {:.4e} vs predicted {:.4e} ({:+.2} dB)",
                    b.lo_hz,
                    b.hi_hz,
                    b.simulated,
                    b.predicted,
                    b.difference_db
                );
            }
            // the predicted RMS is the same prediction's: the simulated
            // variance over the road band
            let lin = roadrig::model::linear::linearise(&res.sim.model, &res.sim.equilibrium, 0.1);
            let frf = FrfModel {
                model: &res.sim.model,
                lin: &lin,
                speed_mps: res.sim.settings.speed_mps,
            };
            let rms = predicted_rms(&frf, &o, &road, 2000).unwrap();
            let df = c.freq_hz[1] - c.freq_hz[0];
            let (lo, hi) = (
                road.roughness.n_min_cpm * frf.speed_mps,
                road.roughness.n_max_cpm.min(0.5 / road.spacing_m) * frf.speed_mps,
            );
            let sim_var: f64 = c
                .freq_hz
                .iter()
                .zip(&c.simulated)
                .filter(|(f, _)| **f >= lo && **f <= hi)
                .map(|(_, s)| s * df)
                .sum();
            let ratio = sim_var.sqrt() / rms;
            assert!(
                (ratio - 1.0).abs() < 0.1,
                "{spec} {name}: simulated RMS {:.4e}, predicted {rms:.4e}",
                sim_var.sqrt()
            );
        }
    }
}

/// `frf --psd` on the truck-full preset as it is (right track shifted 0.1 s,
/// asymmetric dampers): the road's right track reaches the prediction. Before,
/// every roll band was off by +308…+327 dB.
#[test]
fn frf_psd_of_full_truck_roll_uses_the_shifted_right_track() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "frf",
            concat!(env!("CARGO_MANIFEST_DIR"), "/presets/truck-full.toml"),
            "--to",
            "disp:body.roll",
            "--psd",
            "--duration",
            "120",
            "--json",
            "-",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let psd = &v["psd"];
    let prediction = psd["prediction"].as_str().unwrap();
    assert!(
        prediction.contains("e^(+iωτ)") && prediction.contains("τ = 0.1 s"),
        "{prediction}"
    );
    let bands = psd["bands"].as_array().unwrap();
    assert!(bands.len() >= 6, "{bands:?}");
    for b in bands {
        let d = b["difference_db"].as_f64().unwrap();
        // the nonlinear dampers: up to ~2 dB (16–32 Hz)
        assert!(d.abs() < 3.0, "{b}");
    }
}

fn corner(ks: f64, cs: f64) -> Model {
    quarter_car(4000.0, 400.0, ks, cs, 2.0e6, 0.0)
}

fn stiff_corner(ks: f64, cs: f64) -> Model {
    // a stiff tyre, so that a stiff suspension can still be damped to > 20 %
    quarter_car(4000.0, 400.0, ks, cs, 1.0e7, 0.0)
}

#[test]
fn road_friendliness_hand_cases() {
    let opts = LinearOptions::default();
    // soft, well damped: passes
    let rf = road_friendliness(&corner(2.5e5, 25_000.0), &opts).unwrap();
    assert_eq!(rf.len(), 1);
    assert!(rf[0].pass, "{:?}", rf[0]);
    assert!(rf[0].damped_frequency_hz < 2.0 && rf[0].damping_ratio >= 0.2);
    assert_eq!(
        rf[0].damping_ratio_without_dampers.map(|z| z.abs() < 1e-9),
        Some(true)
    );

    // stiff: fails on frequency only
    let rf = road_friendliness(&stiff_corner(1.5e6, 54_000.0), &opts).unwrap();
    assert!(!rf[0].pass);
    assert!(rf[0].damped_frequency_hz > 2.0, "{:?}", rf[0]);
    assert_eq!(rf[0].reasons.len(), 1, "{:?}", rf[0].reasons);
    assert!(rf[0].reasons[0].contains("frequency"));

    // underdamped: fails on damping only
    let rf = road_friendliness(&corner(2.5e5, 3000.0), &opts).unwrap();
    assert!(!rf[0].pass);
    assert_eq!(rf[0].reasons.len(), 1, "{:?}", rf[0].reasons);
    assert!(
        rf[0].reasons[0].contains("damping ratio"),
        "{:?}",
        rf[0].reasons
    );

    // most of the damping from a non-suspension damper: fails the "dampers removed" rule
    let mut m = corner(2.5e5, 10_000.0);
    let d = &m.dampers[0];
    m.dampers.push(Damper {
        name: "friction".into(),
        role: DamperRole::Other,
        upper: d.upper,
        lower: d.lower,
        law: DamperLaw::Linear {
            coefficient_nspm: 15_000.0,
        },
    });
    let rf = road_friendliness(&m, &opts).unwrap();
    assert!(!rf[0].pass);
    assert_eq!(rf[0].reasons.len(), 1, "{:?}", rf[0].reasons);
    assert!(
        rf[0].reasons[0].contains("dampers removed"),
        "{:?}",
        rf[0].reasons
    );
}

#[test]
fn road_friendliness_per_axle_on_half_car() {
    let rf =
        road_friendliness(&preset_model("truck-half.toml"), &LinearOptions::default()).unwrap();
    let axles: Vec<&str> = rf.iter().map(|a| a.axle.as_str()).collect();
    assert_eq!(axles, ["front", "rear"]);
    for a in &rf {
        assert!(a.mode == "body bounce" || a.mode == "pitch", "{a:?}");
        assert!(
            a.damped_frequency_hz > 0.5 && a.damped_frequency_hz < 3.0,
            "{a:?}"
        );
    }
}

/// `modes --json` names which frequency is which: a mode's `frequency_hz`
/// is the undamped natural one (the table's f_n), and a road-friendliness
/// entry gives the damped bounce frequency the directive limits as
/// `damped_frequency_hz` (the table's f_d), next to `natural_frequency_hz`.
#[test]
fn modes_json_names_the_natural_and_damped_frequencies() {
    let bin = env!("CARGO_BIN_EXE_roadrig");
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/truck-half.toml");
    let v = common::roadrig_json(["modes", preset, "--json", "-"]);
    let modes = v["modes"].as_array().unwrap();
    let rf = v["road_friendliness"].as_array().unwrap();
    assert_eq!(rf.len(), 2);
    for a in rf {
        assert!(a.get("frequency_hz").is_none(), "{a}");
        let m = modes
            .iter()
            .find(|m| m["name"] == a["mode"])
            .unwrap_or_else(|| panic!("{a}"));
        let (fd, fn_) = (
            m["damped_frequency_hz"].as_f64().unwrap(),
            m["frequency_hz"].as_f64().unwrap(),
        );
        assert!(fd < fn_, "{m}");
        assert_eq!(a["damped_frequency_hz"].as_f64(), Some(fd), "{a}");
        assert_eq!(a["natural_frequency_hz"].as_f64(), Some(fn_), "{a}");
    }
    let text = std::process::Command::new(bin)
        .args(["modes", preset])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("f_n (Hz)") && text.contains("f_d (Hz)"),
        "{text}"
    );
    let fd = rf[0]["damped_frequency_hz"].as_f64().unwrap();
    let fn_ = rf[0]["natural_frequency_hz"].as_f64().unwrap();
    assert!(
        text.contains(&format!("f_d {fd:.2} Hz (f_n {fn_:.2} Hz)")),
        "{text}"
    );
}

/// `modes` offers only the options that change the vehicle (it linearises
/// at rest: no road, speed or time steps), and `frf` refuses the options
/// that only a simulation (`--psd`) would use, instead of ignoring them.
#[test]
fn modes_and_frf_take_only_the_options_they_use() {
    let bin = env!("CARGO_BIN_EXE_roadrig");
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/car-quarter.toml");
    let cmd = |args: &[&str]| {
        let out = std::process::Command::new(bin).args(args).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        (out.status.code(), text)
    };
    let (code, help) = cmd(&["modes", "--help"]);
    assert_eq!(code, Some(0));
    for absent in ["--speed", "--road", "--dt", "--duration", "--window"] {
        assert!(!help.contains(absent), "{absent} in {help}");
    }
    assert!(
        help.contains("--set") && help.contains("--load-case"),
        "{help}"
    );
    let (code, text) = cmd(&["modes", preset, "--speed", "40km/h"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("unexpected argument '--speed'"), "{text}");

    let (code, text) = cmd(&[
        "frf",
        preset,
        "--to",
        "tyre:tyre",
        "--dt",
        "0.01",
        "--integrator",
        "heun2",
    ]);
    assert_eq!(code, Some(2), "a usage error: {text}");
    assert!(
        text.contains("--dt, --integrator would have no effect: without --psd"),
        "{text}"
    );
    let (code, text) = cmd(&["frf", preset, "--to", "tyre:tyre", "--road", "iso:class=C"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--road would have no effect"), "{text}");
    // The road is the one-at-a-time table's, and the speed the FRF's.
    let (code, text) = cmd(&[
        "frf",
        preset,
        "--oat",
        "--road",
        "iso:class=C",
        "--speed",
        "15",
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("class C") && text.contains("at 15 m/s"),
        "{text}"
    );
}

/// A tabulated damper is linearised with its secant slope at the preset's
/// `run.linearisation_speed_mps` everywhere a linear model is made: the
/// predicted PSD of `frf --psd` and the one-at-a-time table's base value,
/// as `modes` does.
#[test]
fn tabulated_dampers_are_linearised_at_the_presets_speed() {
    use roadrig::analysis::oat::Parameter;
    let p = preset::load(
        Path::new("presets/bus-electric-rear.toml"),
        &Overrides {
            set: vec!["run.duration_s=20".into(), "run.output_every=2".into()],
            ..Default::default()
        },
    )
    .unwrap();
    let law = &p.model.dampers[0].law;
    assert_eq!(law.kind(), "table");
    let (slow, fast) = (law.linearised(0.1), law.linearised(0.5));
    assert!((slow - fast).abs() > 0.01 * slow, "{slow} {fast}");
    let d = Parameter::all(&p.model)
        .into_iter()
        .find(|x| matches!(x, Parameter::DamperCoefficient(0)))
        .unwrap();
    assert_eq!(d.describe(&p.model, 0.5).2, fast);
    assert_eq!(d.describe(&p.model, 0.1).2, slow);

    let res = roadrig::run::execute(&p).map_err(|e| e.error).unwrap();
    let road = iso_road(&p.road).unwrap();
    let o = FrfOutput::parse(&res.sim.model, "accel:sprung").unwrap();
    let at = |v: f64| compare_psd(&res.sim, &res.output, &o, &road, 2.0, 2048, v).unwrap();
    let (a, b) = (at(0.1), at(0.5));
    assert_eq!(a.simulated, b.simulated);
    assert_ne!(a.predicted, b.predicted);
}

/// The one-at-a-time table varies an air spring too: its base rate is the
/// one it has at rest under its static load (the laden bus rear corner
/// carries 5 037 kg: 236 000 N/m), not the unresolved zero it has before.
#[test]
fn one_at_a_time_varies_an_air_spring_at_its_static_rate() {
    use roadrig::analysis::oat::{OatSettings, oat_table};
    let bus = preset_model("bus-electric-rear.toml");
    let t = oat_table(&bus, &OatSettings::new(11.0, None)).unwrap();
    let rows: Vec<_> = t
        .rows
        .iter()
        .filter(|r| r.parameter == "stiffness spring air")
        .collect();
    assert_eq!(
        rows.len(),
        2,
        "{:?}",
        t.rows.iter().map(|r| &r.parameter).collect::<Vec<_>>()
    );
    for r in rows {
        assert!((r.base_value - 236_000.0).abs() < 1.0, "{}", r.base_value);
        assert!(r.gain_change_db.iter().any(|d| d.abs() > 0.1), "{r:?}");
    }
}

/// The pavement preset's pavement mode is damped at 0.04 % (its half-power
/// bandwidth is about 0.02 Hz): the predicted band power must be its area,
/// as a brute-force trapezoid on an even grid 100 times finer than that
/// bandwidth gives it, however few points the band's own log grid has, and
/// the simulation must agree with it.
#[test]
fn predicted_band_power_catches_a_sharp_resonance() {
    use roadrig::analysis::psd_predict::{predicted_power, predicted_psd};
    let p = preset::load(
        Path::new("presets/truck-quarter-pavement.toml"),
        &Overrides::default(),
    )
    .unwrap();
    let road = iso_road(&p.road).unwrap();
    let l = linearise_model(&p.model, &LinearOptions::default()).unwrap();
    let frf = FrfModel {
        model: &l.model,
        lin: &l.lin,
        speed_mps: p.settings.speed_mps,
    };
    let out = FrfOutput::parse(&l.model, "pavement:pavement").unwrap();
    let pavement = damped_modes(&l.model, &l.lin)
        .unwrap()
        .into_iter()
        .find(|m| m.name == "pavement")
        .unwrap();
    assert!(pavement.damping_ratio < 1e-3 && pavement.damping_ratio > 0.0);
    let (a, b) = (16.0, 32.0);
    let n = 400_000; // 4e-5 Hz apart, the bandwidth / 500
    let grid: Vec<f64> = (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect();
    let s = predicted_psd(&frf, &out, &road, &grid).unwrap();
    let brute: f64 = s
        .windows(2)
        .map(|y| 0.5 * (y[0] + y[1]) * (b - a) / n as f64)
        .sum();
    for points in [50, 400, 4000] {
        let p = predicted_power(&frf, &out, &road, a, b, points).unwrap();
        assert!(
            (p / brute - 1.0).abs() < 0.01,
            "{points} points: {p:e} against {brute:e}"
        );
    }
    // A plain log grid of 200 points (0.1 Hz apart at the mode) does not.
    let g = roadrig::analysis::frf::log_grid(a, b, 200).unwrap();
    let s = predicted_psd(&frf, &out, &road, &g).unwrap();
    let plain: f64 = g
        .windows(2)
        .zip(s.windows(2))
        .map(|(f, y)| 0.5 * (y[0] + y[1]) * (f[1] - f[0]))
        .sum();
    assert!((plain / brute - 1.0).abs() > 0.05, "{plain:e} {brute:e}");

    // The simulation of 200 s agrees within 1 dB in that band.
    let v = common::roadrig_json([
        "frf",
        "presets/truck-quarter-pavement.toml",
        "--to",
        "pavement:pavement",
        "--psd",
        "--duration",
        "200",
        "--json",
        "-",
    ]);
    let band = v["psd"]["bands"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["lo_hz"].as_f64() == Some(16.0))
        .unwrap()
        .clone();
    assert!(
        band["difference_db"].as_f64().unwrap().abs() < 1.0,
        "{band}"
    );
}
