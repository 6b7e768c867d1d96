//! The terminal UI, driven headless through the same Runtime (events →
//! App::update → actions → worker/watcher) as the real loop.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ratatui::crossterm::event::KeyCode;
use roadrig::tui::Runtime;
use roadrig::tui::app::key;
use roadrig::tui::event::Event;

const PRESET: &str = "presets/truck-quarter-cabin.toml";
const W: u16 = 120;
const H: u16 = 40;
const WAIT: Duration = Duration::from_secs(60);

fn start(path: &Path, watch: bool) -> Runtime {
    let mut rt = Runtime::new(path, &[], watch);
    rt.app.show_timings = false;
    assert!(rt.settle(WAIT), "first run did not finish");
    assert!(
        rt.app.current.is_some(),
        "first run failed: {:?}",
        rt.app.problems
    );
    rt
}

fn press(rt: &mut Runtime, code: KeyCode) {
    rt.handle(key(code));
}

fn select(rt: &mut Runtime, key_path: &str) {
    let i = rt
        .app
        .params
        .iter()
        .position(|p| p.key == key_path)
        .unwrap_or_else(|| panic!("{key_path} not in the parameter list"));
    while rt.app.selected != i {
        press(rt, KeyCode::Down);
    }
}

fn temp_copy(dir: &Path) -> PathBuf {
    let path = dir.join("truck.toml");
    std::fs::copy(PRESET, &path).unwrap();
    path
}

fn mass(rt: &Runtime, body: &str) -> f64 {
    let m = &rt.app.current.as_ref().unwrap().preset.model;
    m.bodies[m.body_index(body).unwrap()].mass_kg
}

#[test]
fn main_screen() {
    let mut rt = start(Path::new(PRESET), false);
    insta::assert_snapshot!("main_screen", rt.render(W, H));
}

#[test]
fn frequency_view() {
    let mut rt = start(Path::new(PRESET), false);
    press(&mut rt, KeyCode::Tab);
    insta::assert_snapshot!("frequency_view", rt.render(W, H));
}

#[test]
fn modes_table() {
    let mut rt = start(Path::new(PRESET), false);
    press(&mut rt, KeyCode::Char('m'));
    let screen = rt.render(W, H);
    assert!(screen.contains("Modes"));
    insta::assert_snapshot!("modes_table", screen);
}

#[test]
fn edit_damping_reruns() {
    let mut rt = start(Path::new(PRESET), false);
    let before = rt.app.current.as_ref().unwrap().result.summary.tyres[0].rms_dynamic_n;
    select(&mut rt, "vehicle.dampers.suspension.extension_nspm");
    press(&mut rt, KeyCode::Char(']')); // +10 %
    assert!(rt.app.is_running());
    assert!(rt.settle(WAIT));
    assert_eq!(
        rt.app.overrides(),
        vec!["vehicle.dampers.suspension.extension_nspm=22000.0".to_string()]
    );
    let after = rt.app.current.as_ref().unwrap().result.summary.tyres[0].rms_dynamic_n;
    assert!(
        rt.app.previous.is_some(),
        "the previous run is kept for the faint curve"
    );
    assert_ne!(before, after, "more damping changes the tyre force");
    insta::assert_snapshot!("edit_damping", rt.render(W, H));
    // Reset goes back to the file's value.
    press(&mut rt, KeyCode::Char('r'));
    assert!(rt.settle(WAIT));
    assert!(rt.app.edits.is_empty());
    assert_eq!(
        rt.app.current.as_ref().unwrap().result.summary.tyres[0].rms_dynamic_n,
        before
    );
}

#[test]
fn typed_value_and_validation_error_from_an_edit() {
    let mut rt = start(Path::new(PRESET), false);
    select(&mut rt, "vehicle.bodies.cabin.mass_kg");
    press(&mut rt, KeyCode::Enter);
    for _ in 0..4 {
        press(&mut rt, KeyCode::Backspace);
    }
    for c in "-3".chars() {
        press(&mut rt, KeyCode::Char(c));
    }
    press(&mut rt, KeyCode::Enter);
    assert!(rt.settle(WAIT));
    assert!(!rt.app.problems.is_empty(), "a negative mass is rejected");
    assert_eq!(mass(&rt, "cabin"), 650.0, "the last good model stays");
    press(&mut rt, KeyCode::Char('r'));
    assert!(rt.settle(WAIT));
    assert!(rt.app.problems.is_empty());
}

#[test]
fn reload_error_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("mass_kg = 650", "mass_kg = -3");
    std::fs::write(&path, text).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert!(
        rt.app
            .problems
            .iter()
            .any(|l| l.starts_with("truck.toml:18:11")),
        "{:?}",
        rt.app.problems
    );
    insta::assert_snapshot!("reload_error", rt.render(W, H));
}

/// Wait for the watcher to pick up a change and for its run to finish.
fn wait_reload(rt: &mut Runtime, done: impl Fn(&roadrig::tui::app::App) -> bool) -> bool {
    rt.wait_until(WAIT, |a| !a.is_running() && done(a))
}

#[test]
fn hot_reload_with_the_real_watcher() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, true);
    let original = std::fs::read_to_string(&path).unwrap();
    // Give the watcher a moment to be armed on slow machines.
    std::thread::sleep(Duration::from_millis(100));

    std::fs::write(&path, original.replace("mass_kg = 650", "mass_kg = 700")).unwrap();
    assert!(
        wait_reload(&mut rt, |a| a.current.as_ref().is_some_and(|c| c
            .preset
            .model
            .bodies[0]
            .mass_kg
            == 700.0)),
        "the model reloads"
    );
    assert_eq!(
        rt.app
            .params
            .iter()
            .find(|p| p.key == "vehicle.bodies.cabin.mass_kg")
            .unwrap()
            .file_value,
        700.0
    );

    // Editors save by writing another file and renaming it over the preset.
    let tmp = dir.path().join(".truck.toml.swp");
    std::fs::write(&tmp, original.replace("mass_kg = 650", "mass_kg = -3")).unwrap();
    std::fs::rename(&tmp, &path).unwrap();
    assert!(
        wait_reload(&mut rt, |a| !a.problems.is_empty()),
        "the broken file is reported"
    );
    let err = rt.app.problems.join("\n");
    assert!(
        err.contains("truck.toml:18:11"),
        "line and column of the bad value: {err}"
    );
    assert_eq!(mass(&rt, "cabin"), 700.0, "the last good model stays");
    let screen = rt.render(W, H);
    assert!(
        screen.contains("truck.toml:18:11"),
        "the error is on screen:\n{screen}"
    );

    std::fs::write(&path, original.replace("mass_kg = 650", "mass_kg = 710")).unwrap();
    assert!(
        wait_reload(&mut rt, |a| a.problems.is_empty()
            && a.current
                .as_ref()
                .is_some_and(|c| c.preset.model.bodies[0].mass_kg == 710.0)),
        "fixing it recovers"
    );
}

#[test]
fn edits_survive_reload_when_they_still_apply() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("mass_kg = 2750", "mass_kg = 2800");
    std::fs::write(&path, text).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(
        rt.app.overrides(),
        vec!["vehicle.dampers.cabin.coefficient_nspm=7575.0".to_string()]
    );
    assert_eq!(mass(&rt, "sprung"), 2800.0);
}

#[test]
fn save_keeps_comments_and_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('s'));
    let tuned = std::fs::read_to_string(dir.path().join("truck-tuned.toml")).unwrap();
    let original = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        tuned,
        original.replace("coefficient_nspm = 7500", "coefficient_nspm = 8250.0")
    );
    assert!(tuned.contains("# [J]: static load"));
    // S asks first; n keeps the file.
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('n'));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original);
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('y'));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), tuned);
    assert!(rt.app.edits.is_empty());
}

#[test]
fn help_overlay_lists_every_binding_and_small_terminal_draws() {
    let mut rt = start(Path::new(PRESET), false);
    press(&mut rt, KeyCode::Char('?'));
    let screen = rt.render(W, H);
    for b in roadrig::tui::keys::BINDINGS {
        assert!(screen.contains(b.help), "help overlay misses {}", b.help);
    }
    press(&mut rt, KeyCode::Esc);
    for (w, h) in [(80, 24), (60, 15), (200, 60), (20, 5)] {
        let s = rt.render(w, h);
        assert_eq!(s.lines().count(), h as usize);
    }
    press(&mut rt, KeyCode::Char('q'));
    assert!(rt.app.quit);
}

#[test]
fn newest_request_wins_and_latency() {
    let mut rt = start(Path::new(PRESET), false);
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    // A burst of presses: only the newest result is shown.
    for _ in 0..5 {
        press(&mut rt, KeyCode::Right);
    }
    assert!(rt.settle(WAIT));
    let shown = rt
        .app
        .current
        .as_ref()
        .unwrap()
        .preset
        .model
        .dampers
        .iter()
        .map(|d| d.law.linearised(0.1))
        .collect::<Vec<_>>();
    let expected = (0..5).fold(7500.0, |v, _| roadrig::tui::params::step(v, 0.01, false));
    assert_eq!(
        rt.app.overrides(),
        vec![format!(
            "vehicle.dampers.cabin.coefficient_nspm={}",
            roadrig::tui::params::format_value(expected, false)
        )]
    );
    assert!(
        shown.iter().any(|c| (c - expected).abs() < 1e-6),
        "{shown:?}"
    );
    // Key press → result → frame, measured through the real update path.
    let mut times = Vec::new();
    for i in 0..8 {
        let t = Instant::now();
        press(
            &mut rt,
            if i % 2 == 0 {
                KeyCode::Left
            } else {
                KeyCode::Right
            },
        );
        assert!(rt.settle(WAIT));
        rt.render(W, H);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    eprintln!(
        "key→screen latency, ms: median {:.1}, max {:.1} (60 s at 1 ms, this build)",
        times[times.len() / 2],
        times[times.len() - 1]
    );
}
