//! `roadrig modes`: the road-friendliness check per axle and the JSON's
//! names and units.

mod common;

use std::path::Path;

use roadrig::analysis::modes::{AxleFriendliness, LinearOptions, modes_of, road_friendliness};
use roadrig::preset::{self, Overrides};

fn preset_with(name: &str, set: &[&str]) -> preset::Preset {
    preset::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("presets")
            .join(name),
        &Overrides {
            set: set.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Each axle's check, with the mode it used looked up in the modes list:
/// its frequencies and damping ratio are that mode's.
fn checked(name: &str, set: &[&str]) -> Vec<(AxleFriendliness, f64)> {
    let p = preset_with(name, set);
    let opts = LinearOptions::default();
    let (_, modes) = modes_of(&p.model, &opts).unwrap();
    road_friendliness(&p.model, &opts)
        .unwrap()
        .into_iter()
        .map(|a| {
            let m = modes
                .iter()
                .find(|m| m.name == a.mode)
                .unwrap_or_else(|| panic!("{name}: {a:?}"));
            assert_eq!(a.damped_frequency_hz, m.damped_frequency_hz, "{a:?}");
            assert_eq!(a.natural_frequency_hz, m.frequency_hz, "{a:?}");
            assert_eq!(a.damping_ratio, m.damping_ratio, "{a:?}");
            let share = a.bounce_energy_share.unwrap();
            assert!(share > 0.0 && share <= 1.0, "{a:?}");
            let fd = a.damped_frequency_hz;
            (a, fd)
        })
        .collect()
}

/// The EU 96/53/EC check is per axle, on the body mode in which that
/// axle's suspension bounces most: on a rigid body over two axles whose
/// suspensions differ, the front and the rear get different modes (before,
/// both got `body bounce`). truck-half's rear (400 kN/m under 6 t of the
/// body) is the softer-sprung end, and bounces most in the lower mode
/// (named `pitch` after its dominant DOF); made soft at the front and stiff
/// at the rear, the assignment follows. A full car's roll mode, in which
/// the two sides deflect against each other, is no axle's bounce.
#[test]
fn each_axle_is_checked_on_its_own_bounce_mode() {
    for name in ["truck-half.toml", "truck-full.toml"] {
        let rf = checked(name, &[]);
        let axles: Vec<&str> = rf.iter().map(|(a, _)| a.axle.as_str()).collect();
        assert_eq!(axles, ["front", "rear"], "{name}");
        let (front, rear) = (&rf[0], &rf[1]);
        assert_eq!(front.0.mode, "body bounce", "{name}: {rf:?}");
        assert_eq!(rear.0.mode, "pitch", "{name}: {rf:?}");
        assert!(rear.1 < front.1, "{name}: {rf:?}");
        for (a, _) in &rf {
            assert!(!a.pass, "{name}: [J]'s trucks are damped below 20 %: {a:?}");
        }
    }
    let swapped = checked(
        "truck-half.toml",
        &[
            "vehicle.springs.front.stiffness_npm=100000",
            "vehicle.springs.rear.stiffness_npm=1200000",
        ],
    );
    assert_eq!(swapped[0].0.mode, "pitch", "{swapped:?}");
    assert_eq!(swapped[1].0.mode, "body bounce", "{swapped:?}");
    assert!(swapped[0].1 < swapped[1].1, "{swapped:?}");
    // Soft at the front, it bounces at 0.7 Hz with 22 % damping: the front
    // passes while the stiff rear fails on its damping only.
    assert!(swapped[0].0.pass, "{swapped:?}");
    assert!(!swapped[1].0.pass, "{swapped:?}");
    assert_eq!(swapped[1].0.reasons.len(), 1, "{swapped:?}");
}

/// A quarter car has one axle and one body mode to check it on.
#[test]
fn a_quarter_car_is_checked_on_its_body_bounce() {
    let rf = checked("car-quarter.toml", &[]);
    assert_eq!(rf.len(), 1);
    let a = &rf[0].0;
    assert_eq!(a.mode, "body bounce");
    assert!(a.pass, "{a:?}");
    // One spring: the share is that spring's share of the strain energy.
    assert!(a.bounce_energy_share.unwrap() > 0.5, "{a:?}");
}

/// `modes --json` gives an eigenvalue's parts with their units in their
/// names (`eigenvalue_real_per_s`, 1/s; `eigenvalue_imag_rad_per_s`,
/// rad/s), consistent with the mode's frequencies and damping ratio; the
/// text table prints the same numbers, and each road-friendliness entry
/// has its mode's strain-energy share.
#[test]
fn modes_json_names_the_eigenvalue_with_its_units() {
    let bin = env!("CARGO_BIN_EXE_roadrig");
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/truck-full.toml");
    let v = common::roadrig_json(["modes", preset, "--json", "-"]);
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 7);
    let text = std::process::Command::new(bin)
        .args(["modes", preset])
        .output()
        .unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    for m in modes {
        assert!(
            m.get("eigenvalue_re").is_none() && m.get("eigenvalue_im").is_none(),
            "{m}"
        );
        let re = m["eigenvalue_real_per_s"].as_f64().unwrap();
        let im = m["eigenvalue_imag_rad_per_s"].as_f64().unwrap();
        let norm = re.hypot(im);
        let tau = std::f64::consts::TAU;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        assert!(
            close(m["frequency_hz"].as_f64().unwrap(), norm / tau),
            "{m}"
        );
        assert!(
            close(m["damped_frequency_hz"].as_f64().unwrap(), im / tau),
            "{m}"
        );
        assert!(
            close(m["damping_ratio"].as_f64().unwrap(), -re / norm),
            "{m}"
        );
        let name = m["name"].as_str().unwrap();
        let row = text
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("{name} not in\n{text}"));
        assert!(
            row.contains(&format!("{re:.3}")) && row.contains(&format!("{im:.3}")),
            "{row}"
        );
    }
    for a in v["road_friendliness"].as_array().unwrap() {
        let share = a["bounce_energy_share"].as_f64().unwrap();
        assert!(
            text.contains(&format!(
                "{:.0} % of the mode's strain energy in this axle's springs",
                100.0 * share
            )),
            "{text}"
        );
    }
}
