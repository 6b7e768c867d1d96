//! The core: solver against closed forms, convergence orders, frequency
//! response, statics, energy balance, wheel hop, and the shipped presets.

mod common;

use std::path::{Path, PathBuf};

use roadrig::model::Model;
use roadrig::model::linear::linearise;
use roadrig::model::test_models::{quarter_car, sdof};
use roadrig::preset::{self, Overrides};
use roadrig::road::{Road, Track};
use roadrig::solve::{Integrator, RunOutput, RunSettings, Simulation};

fn sine_road(amplitude_m: f64, wavelength_m: f64) -> Road {
    let t = Track::Sine {
        amplitude_m,
        wavelength_m,
        phase_rad: 0.0,
    };
    Road {
        left: t.clone(),
        right: t,
        label: "sine".into(),
    }
}

fn run(model: &Model, road: &Road, set: &RunSettings) -> RunOutput {
    Simulation::new(model, road, set).unwrap().run().unwrap()
}

fn settings(speed: f64, duration: f64, dt: f64, integrator: Integrator) -> RunSettings {
    RunSettings {
        speed_mps: speed,
        duration_s: duration,
        dt_s: dt,
        integrator,
        output_every: 1,
        ..Default::default()
    }
}

/// Vehicle presets shipped in presets/ (study files excluded).
fn shipped_presets() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("presets"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .filter(|p| std::fs::read_to_string(p).unwrap().contains("[vehicle"))
            .collect();
    v.sort();
    assert!(
        v.len() >= 11,
        "expected the 11 vehicle presets, found {v:?}"
    );
    v
}

/// The largest |residual| of the energy ledger over the run and the scale it
/// is judged against, the largest |work| or dissipated energy (J).
fn ledger_residual(e: &roadrig::solve::output::EnergySeries) -> (f64, f64) {
    let max_abs = |v: &[f64]| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    (
        max_abs(&e.residual_j),
        max_abs(&e.work_j).max(max_abs(&e.dissipated_j)),
    )
}

/// The message of a preset that must not load with `set`.
fn load_error(p: &Path, set: &[&str]) -> String {
    let ov = Overrides {
        set: set.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    match preset::load(p, &ov) {
        Ok(_) => panic!("{set:?} must not load"),
        Err(e) => e.to_string(),
    }
}

fn load(p: &Path, set: &[&str], road: Option<&str>) -> preset::Preset {
    let ov = Overrides {
        set: set.iter().map(|s| s.to_string()).collect(),
        road: road.map(str::to_string),
        load_case: None,
    };
    preset::load(p, &ov).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn undamped_sdof_matches_closed_form_over_ten_periods() {
    // m ẍ = k (u − x), u = A sin ωt, from rest:
    // x(t) = A/(1 − r²) (sin ωt − r sin ωn t), r = ω/ωn.
    let (m, k): (f64, f64) = (300.0, 1.2e5);
    let wn = (k / m).sqrt();
    let (speed, wavelength, amp) = (10.0, 7.0, 0.002);
    let w = std::f64::consts::TAU * speed / wavelength;
    let r = w / wn;
    let periods = 10.0 * std::f64::consts::TAU / wn.min(w);
    let out = run(
        &sdof(m, k),
        &sine_road(amp, wavelength),
        &settings(speed, periods, 2e-4, Integrator::Rk4),
    );
    let x = &out.dofs[0].displacement;
    let peak = amp / (1.0 - r * r).abs() * (1.0 + r);
    let mut worst = 0.0_f64;
    for (i, &t) in out.time_s.iter().enumerate() {
        let exact = amp / (1.0 - r * r) * ((w * t).sin() - r * (wn * t).sin());
        worst = worst.max((x[i] - exact).abs());
    }
    assert!(
        worst / peak < 1e-6,
        "max error {worst:e} m of peak {peak:e} m = {:e}",
        worst / peak
    );
}

/// An undamped mode bounds rk4's and bs3's steps at their imaginary-axis
/// radii (2√2/ω, √3/ω); Heun has no stable step on it (|R(iy)|² =
/// 1 + y⁴/4), which the simulation reports as a limit of 0.
#[test]
fn an_undamped_mode_bounds_the_step_on_the_imaginary_axis() {
    let (m, k): (f64, f64) = (300.0, 1.2e5);
    let wn = (k / m).sqrt();
    for (integrator, radius) in [
        (Integrator::Rk4, 8.0_f64.sqrt()),
        (Integrator::BogackiShampine3, 3.0_f64.sqrt()),
        (Integrator::Heun2, 0.0),
    ] {
        let sim = Simulation::new(
            &sdof(m, k),
            &sine_road(0.001, 7.0),
            &settings(10.0, 1.0, 1e-3, integrator),
        )
        .unwrap();
        let dt = sim.max_stable_dt();
        assert!((dt * wn - radius).abs() < 1e-6, "{integrator}: {dt} s");
        assert!(
            sim.limiting_mode()
                .starts_with("mass.heave at 3.2 Hz, ζ = "),
            "{integrator}: {}",
            sim.limiting_mode()
        );
    }
}

fn convergence_order(integrator: Integrator) -> f64 {
    let model = quarter_car(400.0, 50.0, 20000.0, 1500.0, 200000.0, 100.0);
    let road = sine_road(0.01, 15.0);
    let final_state = |dt: f64| {
        let out = run(&model, &road, &settings(15.0, 2.0, dt, integrator));
        let n = out.len() - 1;
        (out.dofs[0].displacement[n], out.dofs[1].velocity[n])
    };
    let reference = final_state(1e-5);
    let errs: Vec<f64> = [8e-3, 4e-3, 2e-3]
        .iter()
        .map(|&dt| {
            let s = final_state(dt);
            ((s.0 - reference.0).powi(2) + (0.01 * (s.1 - reference.1)).powi(2)).sqrt()
        })
        .collect();
    ((errs[0] / errs[1]).log2() + (errs[1] / errs[2]).log2()) / 2.0
}

#[test]
fn rk4_converges_with_order_four() {
    let p = convergence_order(Integrator::Rk4);
    assert!((p - 4.0).abs() < 0.3, "observed order {p}");
}

#[test]
fn bogacki_shampine_converges_with_order_three() {
    let p = convergence_order(Integrator::BogackiShampine3);
    assert!((p - 3.0).abs() < 0.3, "observed order {p}");
}

/// Amplitude of a sinusoid of known angular frequency by least squares over `t`.
fn sine_amplitude(t: &[f64], y: &[f64], w: f64) -> f64 {
    let (mut ss, mut sc, mut cc, mut ys, mut yc, mut s1, mut c1, mut y1) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let n = t.len() as f64;
    for (&ti, &yi) in t.iter().zip(y) {
        let (s, c) = (w * ti).sin_cos();
        ss += s * s;
        sc += s * c;
        cc += c * c;
        ys += yi * s;
        yc += yi * c;
        s1 += s;
        c1 += c;
        y1 += yi;
    }
    // [ss sc s1; sc cc c1; s1 c1 n] [a b d] = [ys yc y1]
    let m = nalgebra::Matrix3::new(ss, sc, s1, sc, cc, c1, s1, c1, n);
    let x = m.lu().solve(&nalgebra::Vector3::new(ys, yc, y1)).unwrap();
    (x[0] * x[0] + x[1] * x[1]).sqrt()
}

#[test]
fn steady_state_sine_amplitude_matches_the_linear_frequency_response() {
    let model = quarter_car(400.0, 50.0, 20000.0, 1500.0, 200000.0, 100.0);
    for &(speed, wavelength) in &[(10.0, 10.0), (20.0, 5.0), (20.0, 2.0)] {
        let amp = 0.005;
        let w = std::f64::consts::TAU * speed / wavelength;
        let sim = Simulation::new(
            &model,
            &sine_road(amp, wavelength),
            &settings(speed, 30.0, 5e-4, Integrator::Rk4),
        )
        .unwrap();
        let out = sim.run().unwrap();
        // H = (K − ω² M + iω C)⁻¹ (k_t + iω c_t) e_u, by hand with nalgebra.
        let lin = linearise(&sim.model, &sim.equilibrium, 0.1);
        let c64 = nalgebra::Complex::new;
        let n = 2;
        let mut a = nalgebra::DMatrix::from_element(n, n, c64(0.0, 0.0));
        let mut b = nalgebra::DVector::from_element(n, c64(0.0, 0.0));
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = c64(lin.k[(i, j)] - w * w * lin.m[(i, j)], w * lin.c[(i, j)]);
            }
            b[i] = c64(lin.input_k[(i, 0)], w * lin.input_c[(i, 0)]);
        }
        let h = a.lu().solve(&b).unwrap();
        let start = out.window(20.0, 30.0);
        let t = &out.time_s[start.clone()];
        for dof in 0..2 {
            let sim_amp = sine_amplitude(t, &out.dofs[dof].displacement[start.clone()], w);
            let lin_amp = h[dof].norm() * amp;
            assert!(
                (sim_amp / lin_amp - 1.0).abs() < 0.005,
                "{} at {:.2} Hz: {sim_amp:e} vs {lin_amp:e}",
                out.dofs[dof].name,
                w / std::f64::consts::TAU
            );
        }
    }
}

#[test]
fn static_equilibrium_of_every_preset_has_zero_net_force() {
    for p in shipped_presets() {
        let pr = load(&p, &["run.duration_s=0.5"], Some("flat"));
        let sim = Simulation::new(&pr.model, &Road::flat(), &pr.settings).unwrap();
        let out = sim.run().unwrap();
        let weight = pr.model.vehicle_mass_kg() * pr.model.gravity_mps2;
        for d in &out.dofs {
            let max = d.acceleration.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
            assert!(
                max < 1e-9 * 9.81 * 1e3,
                "{}: {} accelerates by {max:e} at rest",
                p.display(),
                d.name
            );
            let drift = d.displacement.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
            assert!(
                drift < 1e-9,
                "{}: {} drifts by {drift:e}",
                p.display(),
                d.name
            );
        }
        let loads: f64 = sim.equilibrium.tyre_loads_n.iter().sum();
        let pavement: f64 = pr
            .model
            .bodies
            .iter()
            .filter(|b| b.role == roadrig::model::BodyRole::Pavement)
            .map(|b| b.mass_kg)
            .sum();
        // Tyres carry the vehicle (a pavement mass hangs below the tyres).
        assert!(
            (loads - weight).abs() < 1e-6 * weight,
            "{}: tyre loads {loads} N vs weight {weight} N",
            p.display()
        );
        let _ = pavement;
    }
}

/// A rigid body on four wheels is statically indeterminate: where its
/// tracks differ at the start (the truck's right track is the left one
/// 0.1 s later) the road warps it. The static loads that dynamic forces,
/// DLC and damage are measured from are still the vehicle's own on a level
/// road; only the start, at rest on the road, carries the warp. A quarter
/// car has none: its start only shifts.
#[test]
fn static_loads_are_the_level_roads_and_the_start_carries_the_warp() {
    let truck = Path::new("presets/truck-full.toml");
    let on_road = load(truck, &["run.duration_s=1"], None);
    let road = roadrig::run::build_road(&on_road).unwrap();
    let sim = Simulation::new(&on_road.model, &road, &on_road.settings).unwrap();
    let level = Simulation::new(&on_road.model, &Road::flat(), &on_road.settings).unwrap();
    let eq = &sim.equilibrium;
    let weight = on_road.model.vehicle_mass_kg() * on_road.model.gravity_mps2;
    let mut warp: f64 = 0.0;
    for i in 0..eq.tyre_loads_n.len() {
        let (static_n, flat_n) = (eq.tyre_loads_n[i], level.equilibrium.tyre_loads_n[i]);
        assert!(
            (static_n - flat_n).abs() < 1e-9 * flat_n,
            "tyre {i}: static {static_n} N, on a level road {flat_n} N"
        );
        warp = warp.max((eq.start_tyre_loads_n[i] - static_n).abs());
    }
    // The class B road's first heights differ by millimetres between the
    // tracks: a warp of about 200 N (the hand calculation's figure).
    assert!(warp > 100.0, "start loads warped by {warp} N");
    let start: f64 = eq.start_tyre_loads_n.iter().sum();
    assert!(
        (start - weight).abs() < 1e-9 * weight,
        "start loads {start} N"
    );
    // What a run reports as each tyre's static load.
    let run = roadrig::run::execute(&on_road).unwrap_or_else(|e| panic!("{}", e.error));
    for (t, flat_n) in run
        .summary
        .tyres
        .iter()
        .zip(&level.equilibrium.tyre_loads_n)
    {
        assert_eq!(t.static_n, *flat_n, "{}", t.name);
    }

    let quarter = Path::new("presets/truck-quarter-cabin.toml");
    let p = load(quarter, &["run.duration_s=1"], None);
    let road = roadrig::run::build_road(&p).unwrap();
    let eq = Simulation::new(&p.model, &road, &p.settings)
        .unwrap()
        .equilibrium;
    for (start, static_n) in eq.start_tyre_loads_n.iter().zip(&eq.tyre_loads_n) {
        assert!(
            (start - static_n).abs() < 1e-9 * static_n,
            "{start} N vs {static_n} N"
        );
    }
}

#[test]
fn energy_balance_holds_on_every_preset_over_a_bump_and_a_rough_road() {
    for p in shipped_presets() {
        for road in ["step:height_m=0.03,at_m=5,rise_m=0.3", "iso:class=C,seed=3"] {
            let pr = load(&p, &["run.duration_s=6"], Some(road));
            let res = roadrig::run::execute(&pr)
                .unwrap_or_else(|e| panic!("{}: {:#}", p.display(), e.error));
            let e = &res.output.energy;
            let (worst, scale) = ledger_residual(e);
            assert!(scale > 0.0);
            assert!(
                worst < 1e-4 * scale,
                "{} on {road}: residual {worst:e} J of {scale:e} J",
                p.display()
            );
            // The summary's share is this one: the largest residual over
            // the largest work or dissipation (the text says so).
            let share = res.summary.energy.residual_relative;
            assert!(
                (share - worst / scale).abs() <= 1e-12 * share.max(1e-300),
                "{share:e} vs {:e}",
                worst / scale
            );
            // The ledger's dissipation is the sum of the dampers and tyres.
            let n = e.dissipated_j.len() - 1;
            let parts: f64 = res
                .output
                .dampers
                .iter()
                .map(|d| d.energy_j[n])
                .sum::<f64>()
                + res
                    .output
                    .tyres
                    .iter()
                    .map(|t| t.damping_energy_j[n])
                    .sum::<f64>();
            assert!((parts - e.dissipated_j[n]).abs() <= 1e-12 * scale.max(1.0));
        }
    }
}

/// A duration that is not a whole number of steps: the run says so, and
/// reports the time it simulated (its last sample's), not the one asked.
#[test]
fn a_duration_between_steps_is_reported_as_simulated() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let pr = load(&p, &["run.dt_s=0.003", "run.duration_s=1"], None);
    let said: Vec<String> = pr.warnings.iter().map(|w| w.message.clone()).collect();
    assert!(
        said.iter().any(|w| w.contains(
            "run.duration_s = 1.0 s is not a whole number of steps of 0.003 s: the run takes 333 steps, to t = 0.999 s"
        )),
        "{said:?}"
    );
    let res = roadrig::run::execute(&pr).unwrap();
    let json = res.to_json(&pr);
    let last = res.output.end_s();
    assert!((last - 0.999).abs() < 1e-12, "{last}");
    assert_eq!(json["duration_s"].as_f64(), Some(last));
    // The default window and the distance say the same time, rounded.
    assert_eq!(json["window_s"][1].as_f64(), Some(0.999));
    assert_eq!(
        json["distance_m"].as_f64(),
        Some(0.999 * pr.settings.speed_mps)
    );
    assert!(res.to_text(&pr).contains("for 0.999 s = 19.98 m"));
    assert!(
        res.to_text(&pr).contains("(333 steps)"),
        "{}",
        res.to_text(&pr)
    );
    // A whole number of steps (the usual case) keeps the duration as given.
    let pr = load(&p, &["run.dt_s=0.001", "run.duration_s=3"], None);
    assert!(
        pr.warnings
            .iter()
            .all(|w| !w.message.contains("whole number"))
    );
    assert_eq!(pr.settings.simulated_s(), 3.0);
    // A distance (3000 m at 35 m/s: 85.714… s) is driven to the last whole
    // step without a warning: it is not a value the user gave in seconds.
    let pr = load(&p, &["run.distance_m=3000", "run.speed_mps=35"], None);
    assert!(
        pr.warnings
            .iter()
            .all(|w| !w.message.contains("whole number")),
        "{:?}",
        pr.warnings
    );
    assert_eq!(pr.settings.steps(), 85_714);
}

/// A whole number written as a float (`road.seed = 3.0`, as scripts and
/// studies write numbers) is that whole number at the keys that take only
/// whole numbers: the same road and the same run as `3`.
#[test]
fn a_whole_float_is_a_whole_number() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-2dof.toml");
    let figures = |seed: &str| {
        let pr = load(
            &p,
            &[
                "run.duration_s=2",
                &format!("road.seed={seed}"),
                "run.output_every=2.0",
            ],
            None,
        );
        assert_eq!(pr.settings.output_every, 2);
        let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
        serde_json::to_value(&r.summary).unwrap()
    };
    assert_eq!(figures("3.0"), figures("3"));
    assert_ne!(figures("3.0"), figures("4"), "the seed reaches the road");
    let e = load_error(&p, &["road.seed=1e300"]);
    assert!(e.contains("expected a whole number >= 0"), "{e}");
}

/// `run.output_every` thins the stored series only: the summary and the
/// metrics are reduced from every step, so they are the same, bit for bit,
/// for any thinning (one that does not divide the steps too) and in every
/// output mode; the stored series hold every n-th step.
#[test]
fn output_every_thins_the_series_not_the_metrics() {
    use roadrig::solve::Outputs;
    // Wheel hop (the tyre leaves the road: its contact statistics and
    // peaks see every step) on the half truck, two axles (Cebon's
    // aggregate force), a window as well as the whole run.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-half.toml");
    let figures = |every: usize, outputs: Outputs| {
        let mut pr = load(
            &p,
            &[
                "run.duration_s=3.0",
                &format!("run.output_every={every}"),
                "run.windows_s=[[0.5, 2.5]]",
            ],
            Some("step:height_m=0.1,at_m=10"),
        );
        pr.settings.outputs = outputs;
        let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
        (
            serde_json::to_value(&r.summary).unwrap(),
            serde_json::to_value(&r.metrics).unwrap(),
            serde_json::to_value(&r.windows[0].summary).unwrap(),
            r.output.len(),
            r.output.time_s.clone(),
        )
    };
    let (summary, metrics, window, samples, _) = figures(1, Outputs::Summary);
    assert_eq!(samples, 3001);
    assert!(
        summary["tyres"][0]["contact_loss_fraction"]
            .as_f64()
            .unwrap()
            > 0.0,
        "the step makes the wheels hop: {}",
        summary["tyres"][0]
    );
    for (every, outputs) in [
        (7, Outputs::Summary),
        (7, Outputs::Full),
        (1, Outputs::Full),
        (100, Outputs::Metrics),
    ] {
        let (s, m, w, n, t) = figures(every, outputs);
        assert_eq!(s, summary, "summary, every {every}, {outputs:?}");
        assert_eq!(m, metrics, "metrics, every {every}, {outputs:?}");
        assert_eq!(w, window, "window, every {every}, {outputs:?}");
        assert_eq!(n, 3000 / every + 1, "samples kept, every {every}");
        if outputs != Outputs::Summary {
            assert_eq!(t.len(), n);
            let dt = t[1] - t[0];
            assert!((dt - every as f64 * 1e-3).abs() < 1e-12, "{dt}");
        }
    }
}

/// A right track on a vehicle without right tyres does nothing: said.
#[test]
fn a_right_track_a_vehicle_never_rolls_on_is_said() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let said = |preset: &str, road: Option<&str>| -> bool {
        load(&root.join(preset), &[], road)
            .warnings
            .iter()
            .any(|w| {
                w.message
                    .contains("no tyre of this vehicle is on the right track")
            })
    };
    assert!(said(
        "presets/car-quarter.toml",
        Some("iso:class=C,right=coherent")
    ));
    assert!(!said("presets/car-quarter.toml", Some("iso:class=C")));
    // The full truck's right wheels roll on its shifted right track.
    assert!(!said("presets/truck-full.toml", None));
    assert!(!said(
        "presets/truck-full.toml",
        Some("iso:class=C,right=coherent")
    ));
}

/// `--road` replaces the preset's whole `[road]`: a right track the
/// preset set is said to go with it, unless the new spec gives its own.
#[test]
fn a_road_override_says_when_it_drops_the_presets_right_track() {
    let truck = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
    let said = |road: &str| -> Option<String> {
        load(&truck, &[], Some(road))
            .warnings
            .iter()
            .map(|w| w.message.clone())
            .find(|m| m.contains("replaces the preset's [road]"))
    };
    let w = said("iso:class=F,seed=3").expect("a warning");
    assert!(w.contains("its `right = { shift_s = 0.1 }`"), "{w}");
    assert_eq!(said("iso:class=F,seed=3,right={shift_s=0.1}"), None);
    // A file brings its own right track (its third column) where it has one.
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/roads/iso-c-two-track-300m.csv");
    let w = said(&format!("file:path={}", file.display())).expect("a warning");
    assert!(
        w.contains("the right track is now the file's third column"),
        "{w}"
    );
    assert!(!w.contains("is now the left one"), "{w}");
}

/// A problem with a command-line override is placed at the `--set` that
/// made it (a study names its own entries instead: tests/study.rs).
#[test]
fn a_set_override_problem_is_placed_at_the_set() {
    let quarter = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let refused = |set: &str| {
        let ov = Overrides {
            set: vec![set.to_string()],
            ..Default::default()
        };
        preset::load(&quarter, &ov).unwrap_err().to_string()
    };
    let e = refused("vehicle.bodies.sprung.mass_kg=-250");
    assert!(
        e.starts_with(&format!(
            "{} (override vehicle.bodies.sprung.mass_kg=-250): error: `vehicle.bodies.sprung.mass_kg` = -250: must be positive",
            quarter.display()
        )),
        "{e}"
    );
    let e = refused("vehicle.bodies.sprng.mass_kg=250");
    assert!(
        e.contains("(overrides): error: --set vehicle.bodies.sprng.mass_kg=250: the preset has no body `sprng`"),
        "{e}"
    );
}

/// Recording options are checked one by one, and refused without a
/// recording (where they would do nothing).
#[test]
fn recording_options_say_what_is_wrong() {
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/car-quarter.toml");
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("q.rrd");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .args(["run", preset, "--duration", "1"])
            .args(args)
            .env("HOME", dir.path())
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} is refused");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let rrd_s = rrd.to_str().unwrap();
    let e = run(&["--decimate", "5"]);
    assert!(
        e.contains("--decimate only changes a recording: add --rrd FILE"),
        "{e}"
    );
    let e = run(&["--rrd-f64", "--scene-fps", "10"]);
    assert!(
        e.contains("--scene-fps, --rrd-f64 only change a recording"),
        "{e}"
    );
    // (Values out of range are usage errors, as clap reports them.)
    let e = run(&["--rrd", rrd_s, "--scene-fps", "0"]);
    assert!(
        e.contains("invalid value '0' for '--scene-fps <SCENE_FPS>': must be a positive number"),
        "{e}"
    );
    let e = run(&["--rrd", rrd_s, "--decimate", "0"]);
    assert!(
        e.contains("invalid value '0' for '--decimate <DECIMATE>': must be at least 1"),
        "{e}"
    );
    assert!(!rrd.exists(), "a refused command writes no recording");
}

#[test]
fn wheel_hop_on_a_large_step_and_the_tyre_never_pulls() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-2dof.toml");
    // A 15 cm drop at 20 m/s throws the wheel into the air.
    let pr = load(
        &p,
        &["run.duration_s=3"],
        Some("step:height_m=-0.15,at_m=10,rise_m=0.5"),
    );
    let res = roadrig::run::execute(&pr).unwrap();
    let t = &res.output.tyres[0];
    assert!(t.force_n.iter().all(|&f| f >= 0.0), "negative tyre force");
    let airborne = t.in_contact.iter().filter(|c| !**c).count();
    assert!(
        airborne > 10,
        "expected wheel hop, airborne samples: {airborne}"
    );
    assert!(res.summary.tyres[0].contact_loss_fraction > 0.0);
    // Landing and lift-off neither create nor lose energy.
    let e = &res.output.energy;
    let (worst, scale) = ledger_residual(e);
    assert!(worst < 1e-4 * scale, "residual {worst:e} of {scale:e}");
}

#[test]
fn every_shipped_preset_parses_validates_and_runs() {
    for p in shipped_presets() {
        let pr = load(&p, &["run.duration_s=2"], None);
        let res =
            roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{}: {:#}", p.display(), e.error));
        assert!(res.output.len() > 100);
        // [J] leaves the subgrade undamped (no data), and the run says so.
        let expected = usize::from(p.ends_with("truck-quarter-pavement.toml"));
        assert!(
            res.warnings.len() == expected
                && res.warnings.iter().all(|w| w.contains("mode `pavement`")),
            "{}: nothing else about a shipped preset's run is doubtful: {:?}",
            p.display(),
            res.warnings
        );
        let json = res.to_json(&pr);
        for key in [
            "preset",
            "duration_s",
            "speed_mps",
            "dt_s",
            "integrator",
            "tyres",
            "dampers",
            "energy",
            "bodies",
            "window_s",
            "metrics",
        ] {
            assert!(
                json.get(key).is_some(),
                "{}: JSON lacks `{key}`",
                p.display()
            );
        }
        for t in json["tyres"].as_array().unwrap() {
            for key in [
                "name",
                "static_n",
                "mean_n",
                "rms_dynamic_n",
                "min_n",
                "max_n",
                "p2p_n",
                "dlc",
                "contact_loss_fraction",
            ] {
                assert!(t.get(key).is_some(), "tyre JSON lacks `{key}`");
            }
        }
    }
}

#[test]
fn bus_presets_have_both_load_cases_and_the_air_spring_follows_the_load() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bus-electric-rear.toml");
    let mut rates = Vec::new();
    for case in ["unladen", "laden"] {
        let ov = Overrides {
            set: vec!["run.distance_m=50".into()],
            road: Some("flat".into()),
            load_case: Some(case.into()),
        };
        let pr = preset::load(&p, &ov).unwrap();
        let sim = Simulation::new(&pr.model, &Road::flat(), &pr.settings).unwrap();
        match &sim.model.springs[0].law {
            roadrig::model::SpringLaw::Air { stiffness_npm, .. } => rates.push(*stiffness_npm),
            other => panic!("expected an air spring, got {other:?}"),
        }
    }
    // [B] Table 2: 175 000 N/m unladen, 236 000 N/m laden.
    assert!(
        (rates[0] - 175_000.0).abs() < 1.0 && (rates[1] - 236_000.0).abs() < 1.0,
        "{rates:?}"
    );
}

/// `--set preset.load_case=NAME` (how a study varies the load) chooses
/// the case as `--load-case NAME` does; the two disagreeing is an error.
#[test]
fn a_load_case_chosen_by_set_is_applied() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bus-electric-rear.toml");
    let mass = |set: &[&str], case: Option<&str>| {
        let ov = Overrides {
            set: set.iter().map(|s| s.to_string()).collect(),
            road: None,
            load_case: case.map(str::to_string),
        };
        preset::load(&p, &ov).map(|pr| (pr.load_case.clone(), pr.model.bodies[0].mass_kg))
    };
    let by_flag = mass(&[], Some("unladen")).unwrap();
    let by_set = mass(&["preset.load_case=unladen"], None).unwrap();
    let default = mass(&[], None).unwrap();
    assert_eq!(by_set, by_flag);
    assert_eq!(by_set.0.as_deref(), Some("unladen"));
    assert!(
        default.1 > by_set.1,
        "laden {default:?} vs unladen {by_set:?}"
    );
    let both = mass(&["preset.load_case=unladen"], Some("laden")).unwrap_err();
    assert!(
        both.to_string().contains("choose different load cases"),
        "{both}"
    );
}

#[test]
fn too_large_a_step_is_reported_with_time_state_and_cause() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-cabin.toml");
    let pr = load(&p, &["run.dt_s=0.08", "run.duration_s=20"], None);
    let err = match roadrig::run::execute(&pr) {
        Ok(_) => panic!("dt = 80 ms must be unstable for the 9.6 Hz wheel-hop mode with RK4"),
        Err(e) => e,
    };
    let msg = format!("{:#}", err.error);
    assert!(msg.contains("unstable at t ="), "{msg}");
    assert!(msg.contains("wheel.heave"), "{msg}");
    assert!(
        msg.contains("too large for the mode that limits the step (wheel.heave at 9.6 Hz"),
        "{msg}"
    );
    assert!(msg.contains("rk4 is stable for dt < 4.722e-2 s"), "{msg}");
    assert!(
        err.output.is_some_and(|o| o.len() > 1),
        "the partial run is kept"
    );
}

/// `run` of an unstable run: the CSV holds the part simulated before it,
/// and the error says so; the JSON (a whole run's summary) is not written.
#[test]
fn an_unstable_run_writes_its_partial_series_and_says_so() {
    let preset = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/truck-quarter-cabin.toml"
    );
    let dir = tempfile::tempdir().unwrap();
    let (csv, json) = (dir.path().join("h.csv"), dir.path().join("r.json"));
    std::fs::write(&csv, "earlier").unwrap();
    std::fs::write(&json, "earlier").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args([
            "run",
            preset,
            "--set",
            "run.dt_s=0.08",
            "--duration",
            "20",
            "-q",
        ])
        .arg("--csv")
        .arg(&csv)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("unstable at t = 0.6400 s"), "{stderr}");
    assert!(
        stderr.contains("8 sample(s) were simulated before that"),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!(
            "the partial time histories are in {}",
            csv.display()
        )),
        "{stderr}"
    );
    // The 8 samples, every 80 ms up to the last before the instability.
    let text = std::fs::read_to_string(&csv).unwrap();
    let times: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(times.len(), 8, "{text}");
    assert_eq!(times.last(), Some(&"0.56"));
    assert_eq!(std::fs::read_to_string(&json).unwrap(), "earlier");
    assert!(
        stderr.contains(&format!(
            "no JSON was written ({} is as it was)",
            json.display()
        )),
        "{stderr}"
    );
    // A JSON that was not there before is not said to be as it was.
    let new = dir.path().join("new.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(["run", preset, "--set", "run.dt_s=0.08", "-q", "--json"])
        .arg(&new)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("no JSON was written to {}", new.display())),
        "{stderr}"
    );
    assert!(!new.exists());
}

/// A run that ends but whose numbers are not the vehicle's says so in its
/// warnings (the summary's end and the JSON's `warnings`): a step above
/// the integrator's stability limit, an energy balance that does not
/// close, a road that ends before the run.
#[test]
fn doubtful_runs_say_why() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let truck = root.join("presets/truck-full.toml");
    // 50 ms: above RK4's limit for the 11 Hz wheel hop (ζ = 0.37: below
    // 2.828 / |λ|, as the rk4 region is narrower off the imaginary axis);
    // the wheels leave the road, so the state stays bounded and the run
    // ends.
    let pr = load(&truck, &["run.dt_s=0.05", "run.distance_m=400"], None);
    let res = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
    let all = res.warnings.join("\n");
    assert!(
        all.contains("above rk4's stability limit 3.942e-2 s for the mode that limits the step (rear_right_wheel.heave at 11.0 Hz, ζ = 0.37)"),
        "{all}"
    );
    assert!(all.contains("the energy balance is off by"), "{all}");
    let json = res.to_json(&pr);
    assert_eq!(json["warnings"].as_array().unwrap().len(), 2, "{json:#}");
    assert!(res.to_text(&pr).contains("stability limit"));
    // 30 ms is stable but far too coarse: the balance gives it away.
    let pr = load(&truck, &["run.dt_s=0.03", "run.distance_m=400"], None);
    let res = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
    assert_eq!(res.warnings.len(), 1, "{:?}", res.warnings);
    assert!(res.warnings[0].contains("energy balance"));
    assert!(res.summary.energy.residual_relative > roadrig::run::DOUBTFUL_RESIDUAL);

    // A 300 m road under a 400 m run; and under a 290 m one.
    let road = format!(
        "file:path={}",
        root.join("assets/roads/iso-c-two-track-300m.csv").display()
    );
    let long = roadrig::run::execute(&load(&truck, &["run.distance_m=400"], Some(&road))).unwrap();
    assert_eq!(long.warnings.len(), 1, "{:?}", long.warnings);
    assert!(
        long.warnings[0].contains(
            "ends 300.0 m from the run's start, but the run drives its leading wheels to 400.0 m"
        ),
        "{}",
        long.warnings[0]
    );
    let fits = roadrig::run::execute(&load(&truck, &["run.distance_m=290"], Some(&road))).unwrap();
    assert!(fits.warnings.is_empty(), "{:?}", fits.warnings);

    // A truck that barely moves does round-off work: its round-off residual
    // is not a doubtful balance.
    let still = roadrig::run::execute(&load(&truck, &["run.speed_mps=1e-300"], None)).unwrap();
    let e = &still.summary.energy;
    assert!(
        e.work_j.abs() < 1e-12 && e.residual_j.abs() < 1e-12,
        "{e:?}"
    );
    assert!(e.residual_relative < 1e-9, "{e:?}");
    assert!(still.warnings.is_empty(), "{:?}", still.warnings);
}

/// Windows past the run's end, steps too small to count and `--set` keys
/// naming an element the preset does not have are errors in the preset.
#[test]
fn impossible_runs_are_preset_errors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = root.join("presets/truck-quarter-cabin.toml");
    let err = |set: &[&str]| load_error(&p, set);
    let e = err(&["run.duration_s=10", "run.window_s=[20, 30]"]);
    assert!(
        e.contains("the run lasts 10 s; the window must lie within it"),
        "{e}"
    );
    let e = err(&["run.duration_s=10", "run.window_s=[5, 10.5]"]);
    assert!(e.contains("the window must lie within it"), "{e}");
    // Against the time the steps reach, not the duration asked for.
    let e = err(&[
        "run.duration_s=20",
        "run.dt_s=0.009",
        "run.window_s=[10, 20]",
    ]);
    assert!(e.contains("the run lasts 19.998 s"), "{e}");
    // A study file where a preset is expected says so, once.
    let e = load_error(&root.join("presets/graduation-doe.toml"), &[]);
    assert!(
        e.contains("this is a study file")
            && e.contains("roadrig study")
            && e.matches("error:").count() == 1,
        "{e}"
    );
    let e = err(&["run.dt_s=1e-9"]);
    assert!(e.contains("steps; at most 50000000 are allowed"), "{e}");
    let e = err(&["vehicle.bodies.cabn.mass_kg=3"]);
    assert!(
        e.contains("the preset has no body `cabn` (did you mean `cabin`?)"),
        "{e}"
    );
    let e = err(&["vehicle.tyres.frnt.stiffness_npm=3"]);
    assert!(e.contains("no tyre `frnt` (did you mean `front`?)"), "{e}");
    // The window may end at the run's end, and existing names still work.
    let ov = Overrides {
        set: vec![
            "run.duration_s=10".into(),
            "run.window_s=[5, 10]".into(),
            "vehicle.bodies.cabin.mass_kg=700".into(),
        ],
        ..Default::default()
    };
    preset::load(&p, &ov).unwrap();
}

/// `roadrig road gen | head -1`: the reader goes, roadrig ends quietly
/// (by SIGPIPE, as other tools do), not with an error or a panic.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_binary_quietly() {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(["road", "gen", "--class", "C", "--length", "200000"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 64];
    child
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut first)
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?}", out.status);
}

/// Ctrl-C after the run has finished, while its outputs are written: they
/// are finished whole, and the exit status still says "interrupted" (130),
/// so that a script's loop stops.
#[cfg(unix)]
#[test]
fn ctrl_c_while_the_outputs_are_written_lets_them_finish() {
    use std::io::Read;
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/golden-car.toml");
    // 100 metric windows make a JSON of some 370 kB, more than a pipe
    // holds: the command waits on its standard output until it is read.
    let windows: Vec<String> = (0..100)
        .map(|i| format!("[{:.2}, {:.2}]", i as f64 * 0.04, i as f64 * 0.04 + 0.5))
        .collect();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(["run", preset, "--duration", "5", "--json", "-", "--set"])
        .arg(format!("run.windows_s=[{}]", windows.join(", ")))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    // The first byte of the JSON: the run is over, its output is going out.
    let mut text = vec![0u8; 1];
    stdout.read_exact(&mut text).unwrap();
    // SAFETY: signalling the child process started above.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    stdout.read_to_end(&mut text).unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted (Ctrl-C) after the run had finished"),
        "{stderr}"
    );
    assert!(text.len() > 200_000, "{} bytes", text.len());
    let json: serde_json::Value = serde_json::from_slice(&text).expect("the JSON is whole");
    assert_eq!(json["windows"].as_array().map(Vec::len), Some(100));
    assert_eq!(json["duration_s"], 5.0);
}

#[test]
fn invalid_presets_give_their_expected_messages() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/invalid");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let expected: Vec<String> = text
            .lines()
            .filter_map(|l| l.strip_prefix("# expect: "))
            .map(|s| s.replace("FILE", &path.display().to_string()))
            .collect();
        assert!(
            !expected.is_empty(),
            "{} has no `# expect:` lines",
            path.display()
        );
        let err = preset::load(&path, &Overrides::default())
            .expect_err(&format!("{} must not load", path.display()));
        let msg = err.to_string();
        for e in &expected {
            assert!(
                msg.contains(e.as_str()),
                "{}:\n  expected: {e}\n  got:\n{msg}",
                path.display()
            );
        }
        // Follow-on errors that must not appear.
        for absent in text.lines().filter_map(|l| l.strip_prefix("# absent: ")) {
            assert!(
                !msg.contains(absent),
                "{}:\n  not expected: {absent}\n  got:\n{msg}",
                path.display()
            );
        }
        n += 1;
    }
    assert!(n >= 8, "only {n} invalid presets");
}

/// `roadrig run` prints a bad preset's problems one per line, each as
/// `file:line:column: error: message` (as compilers do, so that editors
/// jump to them), and exits with failure.
#[test]
fn the_binary_prints_preset_problems_at_their_positions() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .current_dir(root)
        .args(["run", "tests/data/invalid/many-problems.toml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 3, "{stderr}");
    assert!(
        lines[0].starts_with("tests/data/invalid/many-problems.toml:5:11: error: ")
            && lines[1].starts_with("tests/data/invalid/many-problems.toml:21:1: error: ")
            && lines[2] == "2 errors in preset",
        "{stderr}"
    );
}

#[test]
fn enveloping_tyre_smooths_a_cleat_in_a_run() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-2dof.toml");
    let road = Some("cleat:height_m=0.02,cleat_length_m=0.05,at_m=10");
    let point = roadrig::run::execute(&load(&p, &["run.duration_s=2"], road)).unwrap();
    let env = roadrig::run::execute(&load(
        &p,
        &["run.duration_s=2", "vehicle.tyres.front.enveloping=true"],
        road,
    ))
    .unwrap();
    let (tp, te) = (&point.output.tyres[0], &env.output.tyres[0]);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // The raw road is the same; the enveloped one is lower and wider over the cleat.
    assert!((max(&tp.road_m) - max(&te.road_m)).abs() < 1e-12);
    assert!(
        max(&te.road_effective_m) < max(&tp.road_effective_m) - 5e-4,
        "{} vs {}",
        max(&te.road_effective_m),
        max(&tp.road_effective_m)
    );
    let wide = |v: &[f64]| v.iter().filter(|h| **h > 0.002).count();
    assert!(wide(&te.road_effective_m) > wide(&tp.road_effective_m));
    assert!(
        max(&te.force_n) < max(&tp.force_n),
        "enveloping lowers the peak tyre force"
    );
    let e = &env.output.energy;
    let (worst, scale) = ledger_residual(e);
    assert!(worst < 1e-4 * scale, "residual {worst:e} of {scale:e}");
}

#[test]
fn energy_band_sweep_puts_a_sine_in_its_band_and_shares_add_up() {
    // A 1 Hz sine: all of the dissipated energy is in the band around 1 Hz.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let pr = load(&p, &["run.duration_s=10"], None);
    let base = roadrig::run::execute(&pr).unwrap();
    let bands = roadrig::run::energy_band_sweep(&pr, &base, &[0.5, 2.0, 8.0]).unwrap();
    assert_eq!(bands.len(), 4);
    assert!((bands[1].share - 1.0).abs() < 0.01, "{bands:?}");
    for b in [&bands[0], &bands[2], &bands[3]] {
        assert!(b.share.abs() < 0.01, "{bands:?}");
    }
    // An ISO road: a cut-off above the road's content changes nothing.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-2dof.toml");
    let pr = load(&p, &["run.duration_s=20"], Some("iso:class=C,seed=2"));
    let base = roadrig::run::execute(&pr).unwrap();
    let bands = roadrig::run::energy_band_sweep(&pr, &base, &[1.0, 4.0, 16.0, 200.0]).unwrap();
    assert!((bands.iter().map(|b| b.share).sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(bands[4].share.abs() < 0.005, "{bands:?}");
    assert!(bands.iter().take(4).all(|b| b.share > -0.05), "{bands:?}");
}

#[test]
fn seat_comfort_includes_pitch_and_roll_and_equals_the_cg_at_the_cg() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
    let at_cg = roadrig::run::execute(&load(
        &p,
        &["run.duration_s=10", "run.seat.x_m=0", "run.seat.y_m=0"],
        None,
    ))
    .unwrap();
    let body = at_cg
        .metrics
        .comfort
        .iter()
        .find(|c| c.name == "body")
        .unwrap();
    let seat = at_cg
        .metrics
        .comfort
        .iter()
        .find(|c| c.name.starts_with("seat"))
        .unwrap();
    assert!((seat.weighted_rms_mps2 - body.weighted_rms_mps2).abs() < 1e-12);
    let driver = roadrig::run::execute(&load(&p, &["run.duration_s=10"], None)).unwrap();
    let seat = driver
        .metrics
        .comfort
        .iter()
        .find(|c| c.name.starts_with("seat"))
        .unwrap();
    assert!(
        (seat.weighted_rms_mps2 / body.weighted_rms_mps2 - 1.0).abs() > 0.02,
        "pitch and roll change the seat's a_w"
    );
}

#[test]
fn metrics_outputs_give_the_same_results_as_full_outputs() {
    // Wheel hop (contact events) on a two-axle vehicle with a cabin and a
    // seat, a window, a tabulated damper on the bus corner, and a sample
    // rate below the comfort filter's 250 Hz (its frequency-domain path):
    // storing only the series the metrics read, or none (the metrics
    // reduced as the solver goes), must not change a single number of the
    // JSON.
    for (file, road, set) in [
        (
            "truck-half-cabin.toml",
            Some("step:height_m=-0.12,at_m=10,rise_m=0.5"),
            &["run.duration_s=4"][..],
        ),
        (
            "truck-full.toml",
            None,
            &["run.duration_s=6", "run.window_s=[1.5, 5]"][..],
        ),
        (
            "truck-full.toml",
            None,
            &["run.duration_s=6", "run.dt_s=0.005"][..],
        ),
        // A window to the run's very end.
        (
            "truck-full.toml",
            None,
            &["run.duration_s=1", "run.window_s=[0.5, 1]"][..],
        ),
        ("bus-electric-rear.toml", None, &["run.duration_s=4"][..]),
    ] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("presets")
            .join(file);
        let full = load(&p, set, road);
        let mut lean = full.clone();
        lean.settings.outputs = roadrig::solve::Outputs::Metrics;
        let mut none = full.clone();
        none.settings.outputs = roadrig::solve::Outputs::Summary;
        let a = roadrig::run::execute(&full).unwrap();
        let b = roadrig::run::execute(&lean).unwrap();
        let c = roadrig::run::execute(&none).unwrap();
        assert_eq!(a.to_json(&full), b.to_json(&lean), "{file}");
        assert_eq!(a.to_json(&full), c.to_json(&none), "{file} {set:?}");
        assert!(b.output.dofs[0].displacement.is_empty());
        assert!(c.output.dofs[0].acceleration.is_empty() && c.output.tyres[0].force_n.is_empty());
        assert_eq!(a.output.len(), b.output.len());
        assert_eq!(a.output.len(), c.output.len());
        assert_eq!(a.output.end_s(), c.output.end_s());
        assert_eq!(a.output.end_s(), *a.output.time_s.last().unwrap());
        // Without stored series not even the times are kept.
        assert!(c.output.time_s.is_empty());
        // The ledger's totals are kept in every mode, its series only in full.
        assert!(b.output.energy.residual_j.is_empty());
        assert_eq!(a.output.ledger, b.output.ledger);
        assert_eq!(a.output.ledger, c.output.ledger);
        let (e, l) = (&a.output.energy, &a.output.ledger);
        assert_eq!(l.residual_j, *e.residual_j.last().unwrap());
        assert_eq!(l.work_j, *e.work_j.last().unwrap());
        assert_eq!((l.max_abs_residual_j, l.max_abs_flow_j), ledger_residual(e));
    }
}

/// An output never overwrites the preset, the road profile or another
/// output of the same command (however the paths are spelt); nothing is
/// written and the command fails.
#[test]
fn outputs_that_are_inputs_or_each_other_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let preset = dir.path().join("car.toml");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml"),
        &preset,
    )
    .unwrap();
    let profile = dir.path().join("road.csv");
    std::fs::write(
        &profile,
        "distance_m,height_m\n0,0\n50,0.01\n100,0\n300,0\n",
    )
    .unwrap();
    let before = std::fs::read(&preset).unwrap();
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .current_dir(dir.path())
            .args(["run", "car.toml", "--duration", "1", "-q"])
            .args(args)
            .output()
            .unwrap()
    };
    for (args, says) in [
        (
            &["--csv", "car.toml"][..],
            "--csv car.toml is also the preset",
        ),
        (
            &["--road", "file:path=road.csv", "--csv", "./road.csv"],
            "is also the road profile",
        ),
        (
            &["--json", "out.json", "--csv", "./out.json"],
            "is also the --json file",
        ),
    ] {
        let out = run(args);
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    assert_eq!(std::fs::read(&preset).unwrap(), before);
    assert!(
        std::fs::read_to_string(&profile)
            .unwrap()
            .starts_with("distance_m")
    );
    assert!(!dir.path().join("out.json").exists());
}

/// A metric window between two output samples would report zero forces:
/// it is a preset error, as a window past the run is.
#[test]
fn a_window_without_samples_is_an_error() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let err = |window: &str| {
        let ov = Overrides {
            set: vec![format!("run.window_s=[{window}]")],
            ..Default::default()
        };
        preset::load(&p, &ov).err().map(|e| e.to_string())
    };
    let e = err("5.0001, 5.0002").expect("no samples: an error");
    assert!(e.contains("holds 0 sample(s), one every 0.001 s"), "{e}");
    let e = err("9.9995, 10").expect("one sample: an error");
    assert!(e.contains("holds 1 sample(s)"), "{e}");
    assert_eq!(err("9.999, 10"), None, "two samples are enough");
}

/// A model with values far out of range runs to NaN: the run says its
/// numbers mean nothing, and the JSON's relative residual is not 0.
#[test]
fn a_run_whose_numbers_are_not_finite_says_so() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let pr = load(
        &p,
        &["vehicle.bodies.sprung.mass_kg=1e300", "run.duration_s=1"],
        None,
    );
    let res = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
    let warnings = res.all_warnings(&pr).join("\n");
    assert!(warnings.contains("not finite"), "{warnings}");
    assert!(!res.summary.energy.residual_relative.is_finite());
    let sound = load(&p, &["run.duration_s=1"], None);
    let res = roadrig::run::execute(&sound).unwrap_or_else(|e| panic!("{:#}", e.error));
    assert!(!res.all_warnings(&sound).join("\n").contains("not finite"));
}

/// The memory check before a run counts what the run stores: the bytes of
/// its series, mode by mode.
#[test]
fn stored_bytes_are_the_series_a_run_keeps() {
    use roadrig::solve::{Outputs, RunOutput, stored_bytes};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let kept = |o: &RunOutput| {
        let mut n = o.time_s.len() + o.distance_m.len();
        for d in &o.dofs {
            n += d.displacement.len() + d.velocity.len() + d.acceleration.len();
        }
        let mut flags = 0;
        for t in &o.tyres {
            n += t.force_n.len() + t.deflection_m.len() + t.road_m.len();
            n += t.road_effective_m.len() + t.damping_power_w.len();
            n += t.damping_energy_j.len() + t.road_work_j.len();
            flags += t.in_contact.len();
        }
        for d in &o.dampers {
            n += d.force_n.len() + d.velocity_mps.len() + d.power_w.len() + d.energy_j.len();
        }
        for s in &o.springs {
            n += s.force_n.len() + s.travel_m.len();
        }
        let e = &o.energy;
        n += e.kinetic_j.len() + e.potential_j.len() + e.dissipated_j.len();
        n += e.work_j.len() + e.residual_j.len();
        (8 * n + flags) as f64
    };
    for name in [
        "truck-full.toml",
        "truck-half-cabin.toml",
        "bus-electric-rear.toml",
    ] {
        for outputs in [Outputs::Full, Outputs::Metrics, Outputs::Summary] {
            let mut pr = load(
                &root.join("presets").join(name),
                &["run.duration_s=0.5"],
                None,
            );
            pr.settings.outputs = outputs;
            pr.settings.output_every = 3;
            let road = roadrig::run::build_road(&pr).unwrap();
            let sim = Simulation::new(&pr.model, &road, &pr.settings).unwrap();
            let out = sim.run().unwrap();
            assert_eq!(
                stored_bytes(&pr.model, &pr.settings),
                kept(&out),
                "{name}, {outputs:?}"
            );
        }
    }
}

/// Extra windows come from the same simulation and give, window by window,
/// the numbers of a run with that window as its own, in every output mode.
#[test]
fn extra_windows_match_runs_of_their_own() {
    use roadrig::solve::Outputs;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let truck = root.join("presets/truck-full.toml");
    let windows = [[0.0, 10.0], [7.5, 20.0]];
    for outputs in [Outputs::Summary, Outputs::Full] {
        let mut pr = load(&truck, &["run.windows_s=[[0, 10], [7.5, 20]]"], None);
        pr.settings.outputs = outputs;
        let all = roadrig::run::execute(&pr).unwrap().to_json(&pr);
        assert_eq!(all["windows"].as_array().unwrap().len(), 2);
        for (i, [a, b]) in windows.iter().enumerate() {
            let mut own = load(&truck, &[&format!("run.window_s=[{a}, {b}]")], None);
            own.settings.outputs = outputs;
            let one = roadrig::run::execute(&own).unwrap().to_json(&own);
            let w = &all["windows"][i];
            for key in ["window_s", "tyres", "dampers", "bodies", "metrics"] {
                assert_eq!(w[key], one[key], "{outputs:?}, window {i}, {key}");
            }
        }
        // The run's own window is the whole run, as without extra windows.
        let plain = load(&truck, &[], None);
        let plain = roadrig::run::execute(&plain).unwrap().to_json(&plain);
        assert_eq!(all["metrics"], plain["metrics"]);
        assert_eq!(plain["windows"].as_array().unwrap().len(), 0);
    }
    // Windows outside the run or not windows at all are preset errors.
    let e = load_error(&truck, &["run.windows_s=[[0, 10], [15, 30]]"]);
    assert!(
        e.contains("`run.windows_s` = [15, 30]: the run lasts 20 s"),
        "{e}"
    );
    let e = load_error(&truck, &["run.windows_s=[[5, 1]]"]);
    assert!(e.contains("[5, 1] is not a window"), "{e}");
}

/// Cebon's aggregate force is taken along each wheel path from the loads
/// its wheels put on it: for the full truck on two independent tracks, the
/// reducer's left and right figures are those of `aggregate_force_n` on the
/// stored left and right tyre forces, and differ from the aggregate of the
/// axles' totals (which averages the two paths' peaks away).
#[test]
fn aggregate_force_is_per_wheel_path() {
    use roadrig::analysis::damage::aggregate_force_n;
    use roadrig::solve::Outputs;
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
    let mut pr = load(
        &p,
        &["run.distance_m=600"],
        Some("iso:class=C,seed=5,right=independent"),
    );
    pr.settings.outputs = Outputs::Full;
    let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
    let paths = &r.metrics.damage.aggregate_force;
    let names: Vec<&str> = paths.iter().map(|a| a.wheel_path.as_str()).collect();
    assert_eq!(names, ["left", "right"]);
    let out = &r.output;
    let dx = pr.settings.speed_mps * pr.settings.dt_s;
    let tyre = |name: &str| out.tyres.iter().find(|t| t.name == name).unwrap();
    let lag = |name: &str| {
        let i = pr.model.tyres.iter().position(|t| t.name == name).unwrap();
        pr.model.tyres[i].lag_m
    };
    for (path, [front, rear]) in paths
        .iter()
        .zip([["front_left", "rear_left"], ["front_right", "rear_right"]])
    {
        let (f, b) = (tyre(front), tyre(rear));
        let a = aggregate_force_n(
            &[(lag(front), &f.force_n), (lag(rear), &b.force_n)],
            &out.distance_m,
            dx,
            4.0,
            Some(&[f.static_n, b.static_n]),
        );
        for (got, want) in [
            (path.p95_ratio, a.percentile_95_ratio),
            (path.max_ratio, a.max_ratio),
            (path.mean_ratio, a.mean_ratio),
        ] {
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "{}: {got} vs {want}",
                path.wheel_path
            );
        }
        assert!(path.p95_ratio > 1.05, "{path:?}");
    }
    // The axles' totals: left and right peaks do not coincide, so their
    // sum's aggregate is lower than either path's.
    let axle = |a: &str, b: &str| -> Vec<f64> {
        tyre(a)
            .force_n
            .iter()
            .zip(&tyre(b).force_n)
            .map(|(x, y)| x + y)
            .collect()
    };
    let (front, rear) = (
        axle("front_left", "front_right"),
        axle("rear_left", "rear_right"),
    );
    let by_axle = aggregate_force_n(
        &[(lag("front_left"), &front), (lag("rear_left"), &rear)],
        &out.distance_m,
        dx,
        4.0,
        None,
    );
    let lowest = paths
        .iter()
        .map(|a| a.max_ratio)
        .fold(f64::INFINITY, f64::min);
    assert!(
        by_axle.max_ratio < lowest - 0.05,
        "{} vs {lowest}",
        by_axle.max_ratio
    );
}

/// A vehicle whose centre of gravity lies outside its axles has no static
/// equilibrium, and the message says so (not that a spring is too soft):
/// the half truck with its cabin above x = 2.54 m, the front axle moved
/// back to x = 0.1 m (the centre of gravity is at about 0.11 m).
#[test]
fn statics_name_a_centre_of_gravity_outside_the_axles() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-half-cabin.toml");
    let pr = load(&p, &["vehicle.bodies.front_wheel.x_m=0.1"], None);
    let e = match roadrig::run::execute(&pr) {
        Ok(_) => panic!("the vehicle tips over: no equilibrium"),
        Err(e) => format!("{:#}", e.error),
    };
    assert!(e.contains("tyre `rear` ("), "{e}");
    assert!(
        e.contains(
            "centre of gravity (x = 0.114 m, 10250 kg) lies outside its axles (x -1.16 to 0.1 m)"
        ),
        "{e}"
    );
    assert!(!e.contains("too soft"), "{e}");
    // Within the axles it stands.
    let pr = load(&p, &["vehicle.bodies.front_wheel.x_m=0.3"], None);
    assert!(roadrig::run::execute(&pr).is_ok());
}

/// `--set road.kind=…` changes a road's kind: the keys the new kind does
/// not have are dropped with a warning naming them, the ones both kinds
/// have (and later `--set`s) stay; `--set road={…}` points to `--road`.
#[test]
fn set_road_kind_drops_the_old_kinds_keys() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let pr = load(&p, &["road.kind=iso", "road.class=C", "road.seed=4"], None);
    match &pr.road {
        roadrig::road::spec::RoadSpec::Iso(iso) => assert_eq!(iso.seed, 4),
        other => panic!("an ISO road, not {other:?}"),
    }
    let w: Vec<String> = pr.warnings.iter().map(|d| d.to_string()).collect();
    assert!(
        w.iter().any(|m| m.contains(
            "--set road.kind=iso: the sine road's `road.amplitude_m`, `road.frequency_hz` do not apply to the kind `iso` and are dropped"
        )),
        "{w:?}"
    );
    // The same kind again drops nothing.
    let pr = load(&p, &["road.kind=sine"], None);
    assert!(
        pr.warnings
            .iter()
            .all(|d| !d.to_string().contains("dropped"))
    );
    let e = load_error(&p, &["road={kind=\"iso\"}"]);
    assert!(
        e.contains("replace the whole table with --road iso:class=C"),
        "{e}"
    );
}

/// The CSV writes each step's time and distance as the decimals they mean
/// (`0.009`, not `0.009000000000000001`): a script can compare them.
#[test]
fn csv_times_and_distances_are_clean_decimals() {
    use roadrig::solve::Outputs;
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let mut pr = load(&p, &["run.duration_s=0.5", "run.dt_s=0.001"], None);
    pr.settings.outputs = Outputs::Full;
    let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
    let mut text = Vec::new();
    roadrig::record::csv::write(&r.output, &mut text).unwrap();
    let text = String::from_utf8(text).unwrap();
    let v = pr.settings.speed_mps;
    let mut noisy = 0;
    for (k, line) in text.lines().skip(1).enumerate() {
        let mut cols = line.split(',');
        let (t, x) = (cols.next().unwrap(), cols.next().unwrap());
        assert_eq!(t, ryu::Buffer::new().format(k as f64 / 1000.0), "row {k}");
        assert_eq!(
            x.parse::<f64>().unwrap(),
            (k as f64 * v / 1000.0 * 1e9).round() / 1e9
        );
        noisy += usize::from((k as f64 * 0.001).to_string() != t);
    }
    // The unrounded times would have been noisy on some rows.
    assert!(noisy > 10, "{noisy}");
}

/// The subgrade's load under a pavement mass, `m_p (z̈_p + g) + F_tyre`,
/// is the force of the subgrade spring the solver stored, sample by
/// sample: its RMS about the static load and its extremes.
#[test]
fn pavement_load_is_the_subgrade_force() {
    use roadrig::solve::Outputs;
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-pavement.toml");
    let mut pr = load(&p, &["run.duration_s=4"], None);
    pr.settings.outputs = Outputs::Full;
    let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
    let [pav] = &r.metrics.damage.pavement[..] else {
        panic!("one pavement mass: {:?}", r.metrics.damage.pavement)
    };
    let spring = r
        .output
        .springs
        .iter()
        .find(|s| s.name == "subgrade")
        .unwrap();
    // The spring's tension; the subgrade pushes up, in compression.
    let f: Vec<f64> = spring.force_n.iter().map(|t| -t).collect();
    let g = pr.model.gravity_mps2;
    let weight = pr.model.bodies.iter().map(|b| b.mass_kg).sum::<f64>() * g;
    assert!(
        (pav.static_n - weight).abs() < 1e-9 * weight,
        "{} vs {weight}",
        pav.static_n
    );
    let rms = (f.iter().map(|x| (x - pav.static_n).powi(2)).sum::<f64>() / f.len() as f64).sqrt();
    assert!(
        (pav.rms_dynamic_n - rms).abs() < 1e-6 * rms,
        "{} vs {rms}",
        pav.rms_dynamic_n
    );
    let (lo, hi) = f
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    assert!(
        (pav.min_n - lo).abs() < 1e-6 * pav.static_n
            && (pav.max_n - hi).abs() < 1e-6 * pav.static_n
    );
    // Undamped, the pavement mode makes the subgrade's load far more
    // dynamic than the tyre's.
    assert!(pav.dlc > 2.0 * pav.tyre_dlc, "{pav:?}");
    // Per unit of wheel load: the tyres' static loads, without the
    // pavement's weight.
    let pavement_weight = pr
        .model
        .bodies
        .iter()
        .find(|b| b.name == "pavement")
        .unwrap()
        .mass_kg
        * g;
    let tyre_static = pav.static_n - pavement_weight;
    assert!((pav.tyre_static_n - tyre_static).abs() < 1e-9 * tyre_static);
    assert!(
        (pav.rms_dynamic_per_tyre_static - rms / tyre_static).abs() < 1e-6 * pav.dlc,
        "{pav:?}"
    );
    let text = r.metrics.to_text();
    assert!(
        text.contains("of the tyres' static load (the tyres' DLC"),
        "{text}"
    );
    // Vehicles without a pavement mass have none.
    let truck = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-cabin.toml");
    let r = roadrig::run::execute(&load(&truck, &["run.duration_s=1"], None))
        .unwrap_or_else(|e| panic!("{:#}", e.error));
    assert!(r.metrics.damage.pavement.is_empty());
}

/// A mode damped below 1 % of critical (the pavement on [J]'s undamped
/// subgrade) and an air spring loaded outside its `rate_by_load` table are
/// warned about, in the text and the JSON; a damped subgrade and a load
/// inside the table are not.
#[test]
fn light_damping_and_air_springs_off_their_tables_are_warned_about() {
    let warnings = |preset: &str, set: &[&str]| -> Vec<String> {
        let mut args = vec!["run", preset, "--duration", "1", "--json", "-"];
        for s in set {
            args.extend(["--set", s]);
        }
        common::roadrig_json(&args)["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_str().unwrap().to_string())
            .collect()
    };
    let pavement = "presets/truck-quarter-pavement.toml";
    let w = warnings(pavement, &[]);
    assert!(
        w.iter()
            .any(|w| w.contains("mode `pavement` (27.88 Hz) is damped at 0.039 % of critical")),
        "{w:?}"
    );
    let damped = r#"vehicle.dampers.subgrade={between=["pavement","ground"],coefficient_nspm=1e5}"#;
    assert!(
        warnings(pavement, &[damped])
            .iter()
            .all(|w| !w.contains("damped at"))
    );

    let bus = "presets/bus-electric-rear.toml";
    assert!(warnings(bus, &[]).iter().all(|w| !w.contains("air spring")));
    let w = warnings(bus, &["vehicle.bodies.sprung.mass_kg=6000"]);
    assert!(
        w.iter().any(|w| w.contains(
            "air spring `air` carries 6000 kg (58860 N) at rest, above its `rate_by_load` table (3685–5037 kg): its rate is held at the end value, 236000 N/m"
        )),
        "{w:?}"
    );
    let w = warnings(bus, &["vehicle.bodies.sprung.mass_kg=3000"]);
    assert!(
        w.iter()
            .any(|w| w.contains("below its `rate_by_load` table")),
        "{w:?}"
    );
}

/// `--set vehicle.springs.NAME={…}` replaces the element as a whole: the
/// laden bus's air spring (236 000 N/m at its laden load) swapped for a
/// steel spring of that rate gives the same run; on the unladen bus the two
/// differ (the air spring softens to 175 000 N/m).
#[test]
fn a_whole_element_in_an_override_replaces_the_presets() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bus-electric-rear.toml");
    let steel = r#"vehicle.springs.air={between=["sprung","wheel"],stiffness_npm=236000}"#;
    let dlc = |case: &str, set: &[&str]| {
        let ov = Overrides {
            set: set.iter().map(|s| s.to_string()).collect(),
            road: None,
            load_case: Some(case.to_string()),
        };
        let pr = preset::load(&p, &ov).unwrap_or_else(|e| panic!("{e}"));
        let mut pr = pr;
        pr.settings.duration_s = 10.0;
        roadrig::run::execute(&pr)
            .unwrap_or_else(|e| panic!("{:#}", e.error))
            .summary
            .tyres[0]
            .dlc
    };
    let (air, steel_laden) = (dlc("laden", &[]), dlc("laden", &[steel]));
    assert!(
        (air / steel_laden - 1.0).abs() < 1e-9,
        "{air} {steel_laden}"
    );
    let (air, steel_unladen) = (dlc("unladen", &[]), dlc("unladen", &[steel]));
    assert!(
        (air / steel_unladen - 1.0).abs() > 1e-3,
        "{air} {steel_unladen}"
    );
}

/// An ISO road's roughness is its `class` or its `gd_n0_m3`: setting one
/// replaces the other, so a study can sweep Gd(n0) over a preset that
/// names a class. Class C's mean is 256e-6 m³.
#[test]
fn setting_gd_n0_replaces_the_class() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-half.toml");
    let figures = |set: &str| {
        let pr = load(&p, &["run.duration_s=2", set], None);
        let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
        serde_json::to_value(&r.summary.tyres).unwrap()
    };
    assert_eq!(figures("road.gd_n0_m3=256e-6"), figures("road.class=C"));
    assert_ne!(figures("road.gd_n0_m3=64e-6"), figures("road.class=C"));
}

/// A load case may write its keys quoted (`"vehicle.bodies.sprung.mass_kg"
/// = 600`), dotted (`vehicle.bodies.sprung.mass_kg = 600`) or as
/// sub-tables: all three set the same value.
#[test]
fn a_load_cases_keys_may_be_quoted_dotted_or_tables() {
    let dir = tempfile::tempdir().unwrap();
    let base = r#"[vehicle.bodies.sprung]
mass_kg = 400
[vehicle.bodies.wheel]
mass_kg = 50
[vehicle.springs.suspension]
between = ["sprung", "wheel"]
stiffness_npm = 20000
[vehicle.tyres.tyre]
wheel = "wheel"
stiffness_npm = 200000
"#;
    let cases = [
        "[load_cases.c]\n\"vehicle.bodies.sprung.mass_kg\" = 600\n",
        "[load_cases.c]\nvehicle.bodies.sprung.mass_kg = 600\n",
        "[load_cases.c.vehicle.bodies.sprung]\nmass_kg = 600\n",
    ];
    for (i, case) in cases.iter().enumerate() {
        let p = dir.path().join(format!("p{i}.toml"));
        std::fs::write(&p, format!("{base}{case}")).unwrap();
        let ov = Overrides {
            load_case: Some("c".into()),
            ..Default::default()
        };
        let pr = preset::load(&p, &ov).unwrap_or_else(|e| panic!("{case}: {e}"));
        let sprung = pr.model.bodies.iter().find(|b| b.name == "sprung").unwrap();
        assert_eq!(sprung.mass_kg, 600.0, "{case}");
    }
}

/// An air spring's `rate_by_load` is one spring's: `count = 2` such springs
/// carry twice the load at twice the rate, the same as one spring whose
/// table has both doubled.
#[test]
fn an_air_springs_count_scales_its_tables_loads_and_rates() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bus-electric-rear.toml");
    let run = |set: &[&str]| {
        let mut all = vec!["run.duration_s=5"];
        all.extend_from_slice(set);
        let pr = load(&p, &all, None);
        let r = roadrig::run::execute(&pr).unwrap_or_else(|e| panic!("{:#}", e.error));
        serde_json::to_value(&r.summary.tyres).unwrap()
    };
    let twin = run(&[
        "vehicle.springs.air.count=2",
        "vehicle.springs.air.rate_by_load=[[1842.5, 87500], [2518.5, 118000]]",
    ]);
    assert_eq!(twin, run(&[]), "two springs of half the table: one spring");
    let doubled = run(&["vehicle.springs.air.count=2"]);
    let one_of_double =
        run(&["vehicle.springs.air.rate_by_load=[[7370, 350000], [10074, 472000]]"]);
    assert_eq!(doubled, one_of_double);
}

/// `[road.right]` may be written as a table of its own as well as inline.
#[test]
fn a_right_track_may_be_a_table_of_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml"),
    )
    .unwrap();
    let inline = "right = { shift_s = 0.1 }";
    assert!(base.contains(inline));
    let line = base.lines().find(|l| l.starts_with(inline)).unwrap();
    let table = base.replace(line, "") + "\n[road.right]\nshift_s = 0.1\n";
    let p = dir.path().join("t.toml");
    std::fs::write(&p, table).unwrap();
    let pr = load(&p, &[], None);
    let full = load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml"),
        &[],
        None,
    );
    assert_eq!(pr.road, full.road);
}

/// The effective TOML (a recording's `/run/parameters`) says what set an
/// overridden value in place of the file's comment, which described the
/// file's value; other comments stay.
#[test]
fn the_effective_toml_names_what_set_a_value() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let text = std::fs::read_to_string(&p).unwrap();
    let line = |t: &str, key: &str| {
        t.lines()
            .find(|l| l.trim_start().starts_with(key))
            .unwrap_or_else(|| panic!("{key}"))
            .to_string()
    };
    let before = line(&text, "coefficient_nspm");
    assert!(before.contains('#'), "{before}");
    let pr = load(
        &p,
        &["vehicle.dampers.suspension.coefficient_nspm=3000"],
        None,
    );
    let after = line(&pr.effective_toml, "coefficient_nspm");
    assert_eq!(after.trim(), "coefficient_nspm = 3000 # --set");
    let mass = line(&text, "mass_kg");
    assert_eq!(line(&pr.effective_toml, "mass_kg"), mass, "untouched");
    pr.effective_toml.parse::<toml_edit::DocumentMut>().unwrap();
}
