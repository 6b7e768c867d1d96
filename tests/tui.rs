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

/// A temporary folder in the package's `target/`: the TUI shows paths
/// relative to the current folder (the package's, in tests), so what it
/// shows does not depend on where the system keeps temporary files.
/// Snapshots mask its random name with [`masked`].
fn tmp() -> tempfile::TempDir {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/tui-tests");
    std::fs::create_dir_all(&root).unwrap();
    tempfile::Builder::new()
        .prefix("t-")
        .tempdir_in(root)
        .unwrap()
}

/// `screen` with the random name of `dir` (`t-` and 6 characters) masked.
fn masked(screen: &str, dir: &tempfile::TempDir) -> String {
    let name = dir
        .path()
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_string();
    screen.replace(&name, "t-XXXXXX")
}

/// A path as the TUI shows it.
fn shown(path: &Path) -> String {
    roadrig::tui::app::shown_path(path)
}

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
    for _ in 0..=rt.app.params.len() {
        if rt.app.selected == i {
            return;
        }
        press(rt, KeyCode::Down);
    }
    panic!(
        "Down never reached {key_path} (selected {}; status {:?})",
        rt.app.selected, rt.app.status
    );
}

/// Enter, clear the field, type `text`, Enter.
fn type_value(rt: &mut Runtime, text: &str) {
    press(rt, KeyCode::Enter);
    for _ in 0..12 {
        press(rt, KeyCode::Backspace);
    }
    for c in text.chars() {
        press(rt, KeyCode::Char(c));
    }
    press(rt, KeyCode::Enter);
}

fn temp_copy(dir: &Path) -> PathBuf {
    let path = dir.join("truck.toml");
    std::fs::copy(PRESET, &path).unwrap();
    path
}

/// A copy of the preset in `dir`, opened, with the cabin damper's
/// coefficient raised by 10 % and the run of that edit done.
fn copy_with_one_edit(dir: &Path) -> (PathBuf, Runtime) {
    let path = temp_copy(dir);
    let mut rt = start(&path, false);
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    (path, rt)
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
        vec!["vehicle.dampers.suspension.extension_nspm=22000".to_string()]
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
    let dir = tmp();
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
    insta::assert_snapshot!("reload_error", masked(&rt.render(W, H), &dir));
}

/// Wait for the watcher to pick up a change and for its run to finish.
fn wait_reload(rt: &mut Runtime, done: impl Fn(&roadrig::tui::app::App) -> bool) -> bool {
    rt.wait_until(WAIT, |a| !a.is_running() && done(a))
}

#[test]
fn hot_reload_with_the_real_watcher() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, true);
    assert!(
        rt.is_watching(),
        "the watcher did not start: {}",
        rt.app.status
    );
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
            .base_value,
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
    let dir = tmp();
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
        vec!["vehicle.dampers.cabin.coefficient_nspm=7575".to_string()]
    );
    assert_eq!(mass(&rt, "sprung"), 2800.0);
}

#[test]
fn save_keeps_comments_and_order() {
    let dir = tmp();
    let (path, mut rt) = copy_with_one_edit(dir.path());
    press(&mut rt, KeyCode::Char('s'));
    let tuned = std::fs::read_to_string(dir.path().join("truck-tuned.toml")).unwrap();
    let original = std::fs::read_to_string(&path).unwrap();
    // The file writes an integer: so does the save.
    let edited = original.replace("coefficient_nspm = 7500", "coefficient_nspm = 8250");
    // The copy is named after its file: titles and recordings tell it apart.
    assert_eq!(
        tuned,
        edited.replace("name = \"truck-quarter-cabin\"", "name = \"truck-tuned\"")
    );
    assert!(tuned.contains("# [J]: static load"));
    assert_eq!(
        rt.app.status,
        format!(
            "saved 1 edit(s) to {}",
            shown(&dir.path().join("truck-tuned.toml"))
        )
    );
    // A second save never overwrites the first: the next free name.
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('s'));
    assert_eq!(
        rt.app.status,
        format!(
            "saved 1 edit(s) to {}",
            shown(&dir.path().join("truck-tuned-2.toml"))
        )
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("truck-tuned.toml")).unwrap(),
        tuned,
        "the first save is untouched"
    );
    assert!(
        std::fs::read_to_string(dir.path().join("truck-tuned-2.toml"))
            .unwrap()
            .contains("coefficient_nspm = 9075")
    );
    // Back to the first save's value, typed, for the in-place save below.
    type_value(&mut rt, "8250");
    assert!(rt.settle(WAIT));
    assert_eq!(
        rt.app.overrides(),
        vec!["vehicle.dampers.cabin.coefficient_nspm=8250".to_string()]
    );
    // S asks first; n keeps the file.
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('n'));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original);
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('y'));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), edited);
    assert!(rt.app.edits.is_empty());
    // With no edits there is nothing to save, and no file is written.
    press(&mut rt, KeyCode::Char('s'));
    assert_eq!(rt.app.status, "nothing to save: no edits");
    assert!(!dir.path().join("truck-tuned-3.toml").exists());
}

#[test]
fn saving_over_a_broken_file_names_where_it_breaks() {
    let dir = tmp();
    let (path, mut rt) = copy_with_one_edit(dir.path());
    // The file breaks in an editor (no reload: the watcher is off).
    let text = std::fs::read_to_string(&path).unwrap();
    let (line, _) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.starts_with("mass_kg"))
        .unwrap();
    let broken: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == line {
                "mass_kg = = 3".into()
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&path, broken.join("\n")).unwrap();
    press(&mut rt, KeyCode::Char('s'));
    let expected = format!("{}:{}:11: TOML syntax", path.display(), line + 1);
    assert!(
        rt.app.status.starts_with("save failed: ") && rt.app.status.contains(&expected),
        "{:?} does not name {expected}",
        rt.app.status
    );
    assert!(!dir.path().join("truck-tuned.toml").exists());
    assert_eq!(rt.app.edits.len(), 1, "the edit is kept");
}

#[test]
fn help_overlay_lists_every_binding_and_small_terminal_draws() {
    let mut rt = start(Path::new(PRESET), false);
    press(&mut rt, KeyCode::Char('?'));
    let screen = rt.render(W, H);
    let overlay: String = screen
        .lines()
        .take(H as usize - 1)
        .collect::<Vec<_>>()
        .join("\n");
    for h in roadrig::tui::keys::help_rows() {
        assert_eq!(
            overlay.matches(h.text).count(),
            1,
            "help overlay shows `{}` once:\n{screen}",
            h.text
        );
    }
    // ↓ and → are described with ↑ and ←, not on lines of their own.
    for repeated in ["select next parameter", "+1 %", "+10 %"] {
        assert!(
            !screen
                .lines()
                .any(|l| l.contains(repeated) && !l.contains("−/+")),
            "{repeated} repeats:\n{screen}"
        );
    }
    insta::assert_snapshot!("help_overlay_80x24", rt.render(80, 24));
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
    let param = rt
        .app
        .params
        .iter()
        .find(|p| p.key == "vehicle.dampers.cabin.coefficient_nspm")
        .unwrap();
    let expected = (0..5).fold(7500.0, |v, _| param.step(v, 0.01));
    assert_eq!(
        rt.app.overrides(),
        vec![format!(
            "vehicle.dampers.cabin.coefficient_nspm={}",
            roadrig::tui::params::edit_value(param, expected)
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

/// The screen's last lines: the status line(s) and the help bar.
fn bottom(screen: &str, n: usize) -> String {
    let lines: Vec<&str> = screen.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

fn presets_dir_with(dir: &Path, files: &[(&str, &str)]) -> PathBuf {
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    dir.to_path_buf()
}

#[test]
fn small_terminal_80x24() {
    let mut rt = start(Path::new(PRESET), false);
    let screen = rt.render(80, 24);
    assert!(!screen.contains("30.00.0"), "x labels collide:\n{screen}");
    assert!(screen.contains("? help") && screen.contains("q quit"));
    assert!(screen.contains("suspension"), "damper names:\n{screen}");
    insta::assert_snapshot!("main_screen_80x24", screen);
    press(&mut rt, KeyCode::Char('m'));
    let screen = rt.render(80, 24);
    assert!(screen.contains("front wheel hop"), "mode names:\n{screen}");
    insta::assert_snapshot!("modes_table_80x24", screen);
}

#[test]
fn full_truck_metrics_at_100x30() {
    let mut rt = start(Path::new("presets/truck-full.toml"), false);
    let screen = rt.render(100, 30);
    let fin = rt.app.current.as_ref().unwrap();
    for t in &fin.result.metrics.damage.tyres {
        assert!(
            screen.lines().any(|l| l.contains(&format!("│{} ", t.name))),
            "tyre row {}:\n{screen}",
            t.name
        );
    }
    for d in &fin.result.summary.dampers {
        assert!(
            screen.contains(&format!(" {} ", d.name)),
            "damper row {}:\n{screen}",
            d.name
        );
    }
    insta::assert_snapshot!("full_truck_100x30", screen);
    // At 60×20 the two tables do not fit side by side with a number each:
    // the tyres keep their numbers and the dampers get a line of totals.
    let tyres = fin.result.metrics.damage.tyres.clone();
    let screen = rt.render(60, 20);
    for t in &tyres {
        let row = screen
            .lines()
            .find(|l| l.contains(&format!("│{} ", t.name)))
            .unwrap_or_else(|| panic!("tyre row {}:\n{screen}", t.name));
        assert!(row.contains(&format!("{:.4}", t.dlc)), "{row}\n{screen}");
    }
    insta::assert_snapshot!("full_truck_60x20", screen);
    rt.handle(key(KeyCode::Char('m')));
    let screen = rt.render(60, 20);
    for m in &rt.app.current.as_ref().unwrap().modes {
        assert!(
            screen.contains(&format!("{:.3}", m.frequency_hz)),
            "{} Hz:\n{screen}",
            m.frequency_hz
        );
    }
}

/// Every chart names its x axis with its unit on the axis line and labels
/// round values from the window's start to its end: the time charts in s
/// (the 20 s run every 5 s), the spectra in Hz on their log axis.
#[test]
fn every_chart_names_its_x_axis_and_labels_round_values() {
    let mut rt = start(Path::new("presets/truck-full.toml"), false);
    let screen = rt.render(160, 48);
    assert_eq!(screen.matches("─ time [s] ─").count(), 4, "{screen}");
    let ticks: Vec<&str> = screen
        .lines()
        .filter(|l| l.contains(" 0 ") && l.contains(" 10 "))
        .collect();
    assert_eq!(ticks.len(), 2, "{screen}");
    for row in &ticks {
        // Right of the parameter list.
        let (_, charts) = row.split_once("││").unwrap();
        let words: Vec<&str> = charts
            .split(['│', ' '])
            .filter(|w| w.chars().all(|c| c.is_ascii_digit()) && !w.is_empty())
            .collect();
        assert_eq!(
            words,
            ["0", "5", "10", "15", "20", "0", "5", "10", "15", "20"],
            "{row}"
        );
    }
    insta::assert_snapshot!("full_truck_160x48", screen);
    press(&mut rt, KeyCode::Tab);
    let screen = rt.render(160, 48);
    assert_eq!(screen.matches("─ frequency [Hz] ─").count(), 3, "{screen}");
    assert!(!screen.contains("time [s]"), "{screen}");
    for f in ["0.3", " 1 ", " 10 ", "40│"] {
        assert!(screen.contains(f), "{f}:\n{screen}");
    }
    insta::assert_snapshot!("full_truck_frequency_160x48", screen);
}

#[test]
fn status_messages_are_whole_at_80_columns_and_the_newest_wins() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    select(&mut rt, "vehicle.dampers.suspension.extension_nspm");
    // A typing mistake, then a good edit: the mistake's message goes.
    press(&mut rt, KeyCode::Enter);
    for _ in 0..8 {
        press(&mut rt, KeyCode::Backspace);
    }
    press(&mut rt, KeyCode::Enter);
    let told = "no value typed: extension_nspm stays 20000 N s/m";
    assert_eq!(rt.app.status, told);
    assert!(bottom(&rt.render(80, 24), 3).contains(told));
    press(&mut rt, KeyCode::Esc);
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.status, "extension_nspm = 22000 N s/m");
    press(&mut rt, KeyCode::Char('s'));
    let screen = rt.render(80, 24);
    assert!(
        bottom(&screen, 3).contains(&format!(
            "saved 1 edit(s) to {}",
            shown(&dir.path().join("truck-tuned.toml"))
        )),
        "{screen}"
    );
    // A reload's message is replaced by the next edit's.
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.status, "reloaded");
    press(&mut rt, KeyCode::Char('r'));
    assert!(rt.settle(WAIT));
    assert_eq!(
        rt.app.status,
        "extension_nspm reset to the file's 20000 N s/m"
    );
    // The longest messages still fit at 80 columns, beside the state.
    rt.app.status = "the preset does not validate: the last good model is kept".into();
    let screen = rt.render(80, 24);
    assert!(bottom(&screen, 2).contains(&rt.app.status), "{screen}");
    // Longer ones wrap instead of being cut.
    rt.app.status = "Rerun web viewer (open in a browser): http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy".into();
    let screen = rt.render(80, 24);
    assert_eq!(screen.lines().count(), 24);
    assert!(
        bottom(&screen, 3)
            .contains("http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"),
        "the URL is whole on a line of its own:\n{screen}"
    );
    insta::assert_snapshot!("long_status_80x24", bottom(&screen, 3));
}

#[test]
fn all_errors_are_listed_and_wrapped() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("mass_kg = 650", "mass_kg = -3")
        .replace("mass_kg = 2750", "mass_kg = -4")
        .replace("mass_kg = 350", "mass_kg = -5");
    std::fs::write(&path, text).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.problems.len(), 3, "{:?}", rt.app.problems);
    let screen = rt.render(W, H);
    for p in [
        "truck.toml:18:11",
        "`vehicle.bodies.sprung.mass_kg` = -4",
        "`vehicle.bodies.wheel.mass_kg` = -5",
    ] {
        assert!(screen.contains(p), "{p}:\n{screen}");
    }
    insta::assert_snapshot!("reload_errors_120x40", masked(&screen, &dir));
    let screen = rt.render(80, 24);
    assert!(screen.contains("truck.toml:18:11"), "{screen}");
    assert!(screen.contains("mass_kg` = -4"), "{screen}");
    assert!(
        screen.contains("+1 more"),
        "what does not fit is counted:\n{screen}"
    );
    insta::assert_snapshot!("reload_errors_80x24", masked(&screen, &dir));
}

#[test]
fn latency_is_reported_for_key_presses_only() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    rt.render(W, H);
    assert_eq!(rt.app.latency, None, "no key pressed at start");
    assert_eq!(rt.app.frame_latency, None);
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    rt.render(W, H);
    assert!(rt.app.latency.is_some() && rt.app.frame_latency.is_some());
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    rt.render(W, H);
    assert_eq!(rt.app.latency, None, "a reload is not a key press");
    assert_eq!(rt.app.frame_latency, None);
    rt.app.show_timings = true;
    let screen = rt.render(W, H);
    assert!(!screen.contains("key→screen"), "{screen}");
}

#[test]
fn switching_presets_lists_vehicles_only_asks_about_edits_and_keeps_the_old_one_on_failure() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let truck = std::fs::read_to_string(&path).unwrap();
    let car = std::fs::read_to_string("presets/car-quarter.toml").unwrap();
    presets_dir_with(
        dir.path(),
        &[
            (
                "broken.toml",
                &truck.replace("mass_kg = 650", "mass_kg = -3"),
            ),
            ("car.toml", &car),
            (
                "study.toml",
                "preset = \"truck.toml\"\n[design]\nkind = \"full\"\n[factors]\n",
            ),
        ],
    );
    let mut rt = start(&path, true);
    rt.app.presets_dir = dir.path().to_path_buf();
    press(&mut rt, KeyCode::Char('p'));
    let roadrig::tui::app::Mode::Presets { items, selected } = rt.app.mode.clone() else {
        panic!("no preset list: {}", rt.app.status);
    };
    let names: Vec<String> = items
        .iter()
        .map(|p| roadrig::tui::app::file_name(p))
        .collect();
    assert_eq!(names, ["broken.toml", "car.toml", "truck.toml"]);
    assert_eq!(selected, 2);

    // A preset that does not validate: the old one stays, whole.
    let before = rt.render(W, H);
    let title = before.lines().next().unwrap().to_string();
    let params = rt.app.params.clone();
    press(&mut rt, KeyCode::Up);
    press(&mut rt, KeyCode::Up);
    press(&mut rt, KeyCode::Enter);
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.path, path);
    assert_eq!(rt.app.params, params);
    assert_eq!(
        rt.app.problem_kind,
        Some(roadrig::tui::app::Problem::OpenFailed("broken.toml".into()))
    );
    assert_eq!(
        rt.app.status,
        format!(
            "cannot open {}: {} stays open",
            shown(&dir.path().join("broken.toml")),
            shown(&path)
        )
    );
    let screen = rt.render(W, H);
    assert_eq!(
        screen.lines().next().unwrap(),
        title,
        "the header is the old preset's"
    );
    assert!(
        screen.contains("broken.toml does not open (truck.toml kept)"),
        "{screen}"
    );
    assert!(screen.contains("broken.toml:18:11"), "{screen}");
    insta::assert_snapshot!("switch_failed", masked(&screen, &dir));

    // With edits, switching asks first; n keeps them.
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    assert!(rt.app.problems.is_empty());
    press(&mut rt, KeyCode::Char('p'));
    press(&mut rt, KeyCode::Up); // car.toml
    press(&mut rt, KeyCode::Enter);
    assert!(matches!(
        rt.app.mode,
        roadrig::tui::app::Mode::ConfirmSwitch(_)
    ));
    let screen = rt.render(W, H);
    assert!(
        screen.contains(&format!(
            "Drop the 1 unsaved edit(s) and open {}?",
            shown(&dir.path().join("car.toml"))
        )),
        "{screen}"
    );
    press(&mut rt, KeyCode::Char('n'));
    assert_eq!(rt.app.path, path);
    assert_eq!(rt.app.edits.len(), 1);
    assert!(!rt.app.is_running());
    // y switches: the new preset's header, tree and charts, no edits.
    press(&mut rt, KeyCode::Char('p'));
    press(&mut rt, KeyCode::Up);
    press(&mut rt, KeyCode::Enter);
    press(&mut rt, KeyCode::Char('y'));
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.path, dir.path().join("car.toml"));
    assert!(rt.app.edits.is_empty());
    assert!(rt.app.previous.is_none());
    let fin = rt.app.current.as_ref().unwrap();
    assert_eq!(fin.preset.name, "car-quarter");
    assert!(rt.app.params.iter().all(|p| !p.key.contains("cabin")));
    assert_eq!(
        rt.app.status,
        format!("switched to {}", shown(&dir.path().join("car.toml")))
    );
    let screen = rt.render(W, H);
    assert!(screen.lines().next().unwrap().contains(&format!(
        "car-quarter ({})",
        shown(&dir.path().join("car.toml"))
    )));
}

/// A sink that waits for a go-ahead before each run, so the test controls
/// how long logging takes, and tells what it logged.
struct GatedSink {
    gate: std::sync::mpsc::Receiver<()>,
    logged: std::sync::mpsc::Sender<f64>,
    finished: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl roadrig::tui::stream::RunSink for GatedSink {
    fn log(&mut self, fin: &roadrig::tui::worker::Finished) -> anyhow::Result<()> {
        self.gate.recv()?;
        let cabin = fin.preset.model.dampers.iter().find(|d| d.name == "cabin");
        let c = cabin.map_or(f64::NAN, |d| d.law.linearised(0.1));
        self.logged.send(c)?;
        Ok(())
    }
    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        self.finished
            .store(true, std::sync::atomic::Ordering::SeqCst);
        Ok(())
    }
    fn describe(&self) -> String {
        "streaming to the test sink".into()
    }
}

#[test]
fn streaming_is_off_the_ui_thread_newest_wins_and_closes_on_quit() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let mut rt = start(Path::new(PRESET), false);
    let (gate_tx, gate_rx) = std::sync::mpsc::channel();
    let (logged_tx, logged_rx) = std::sync::mpsc::channel();
    let finished = std::sync::Arc::new(AtomicBool::new(false));
    rt.stream_to(Box::new(GatedSink {
        gate: gate_rx,
        logged: logged_tx,
        finished: finished.clone(),
    }));
    assert_eq!(rt.app.status, "streaming to the test sink");
    let screen = rt.render(80, 24);
    assert!(
        bottom(&screen, 2).contains("streaming to the test sink"),
        "{screen}"
    );
    press(&mut rt, KeyCode::Char('?'));
    assert!(rt.render(W, H).contains("streaming to the test sink"));
    press(&mut rt, KeyCode::Esc);
    // The sink is stuck on the first run; edits still come back.
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    for _ in 0..3 {
        press(&mut rt, KeyCode::Right);
        assert!(rt.settle(WAIT), "a result waits for the stream");
    }
    assert!(logged_rx.try_recv().is_err(), "nothing logged yet");
    // Let it go: the first run, then only the newest of the three edits.
    for _ in 0..10 {
        gate_tx.send(()).unwrap();
    }
    let (sink, runs) = rt.finish_stream().expect("the sink comes back");
    let logged: Vec<f64> = logged_rx.try_iter().collect();
    let param = rt.app.selected_param().unwrap().clone();
    let newest = (0..3).fold(7500.0, |v, _| param.step(v, 0.01));
    // The first run (taken before the edits) and the newest; results that
    // came in while the logger was busy or within its quiet time are skipped.
    assert_eq!(runs, logged.len());
    assert!((1..=2).contains(&runs), "{logged:?}");
    assert!(
        (logged.last().unwrap() - newest).abs() < 1e-6,
        "{logged:?} vs {newest}"
    );
    assert!(!finished.load(Ordering::SeqCst));
    sink.finish().unwrap();
    assert!(finished.load(Ordering::SeqCst));

    // Quitting without finish_stream (the runtime dropped) still closes the sink.
    let mut rt = start(Path::new(PRESET), false);
    let (gate_tx, gate_rx) = std::sync::mpsc::channel();
    let (logged_tx, _logged_rx) = std::sync::mpsc::channel();
    let finished = std::sync::Arc::new(AtomicBool::new(false));
    rt.stream_to(Box::new(GatedSink {
        gate: gate_rx,
        logged: logged_tx,
        finished: finished.clone(),
    }));
    gate_tx.send(()).unwrap();
    drop(rt);
    assert!(finished.load(Ordering::SeqCst));
}

#[cfg(feature = "rerun")]
#[test]
fn connect_says_where_it_streamed() {
    // Something listening is all `--connect` checks before the first run.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let sink = roadrig::tui::stream::open_rerun(
        &roadrig::tui::stream::Target::Connect(Some(format!("127.0.0.1:{port}"))),
        "test",
    )
    .unwrap();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    assert_eq!(
        sink.describe(),
        format!("streaming to the Rerun viewer at {url}")
    );
    let bye = sink.farewell(3);
    assert_eq!(
        bye,
        format!("3 run(s) streamed to the Rerun viewer at {url}")
    );
    assert!(!bye.contains("web viewer"));
    sink.finish().unwrap();
}

#[test]
fn without_a_terminal_it_explains_instead_of_panicking() {
    for args in [&["tui"][..], &["tui", "--connect", PRESET][..]] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
            .args(args)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("not a terminal"), "{err}");
        assert!(err.contains("roadrig run PRESET"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn shown_runs_keep_the_charts_series_and_recordings_get_all_of_them() {
    use roadrig::solve::Outputs;
    use roadrig::tui::worker::{Outcome, RunReason, RunRequest, perform, with_all_series};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-cabin.toml");
    let req = RunRequest {
        id: 1,
        path,
        fixed: vec!["run.duration_s=5".into()],
        edits: vec!["vehicle.dampers.cabin.coefficient_nspm=9000".into()],
        reason: RunReason::Start,
        submitted: Instant::now(),
        outputs: Outputs::Metrics,
    };
    let Outcome::Done(lean) = perform(req).outcome else {
        panic!("the run failed")
    };
    let out = &lean.result.output;
    // What the charts draw is there; what only recordings need is not.
    assert!(!out.tyres[0].force_n.is_empty() && !out.springs[0].travel_m.is_empty());
    assert!(out.dofs[0].displacement.is_empty() && out.tyres[0].road_m.is_empty());
    assert!(
        !lean.spectra.road_psds.is_empty() && !lean.spectra.road_psds[0].values.is_empty(),
        "road PSD from the road itself"
    );
    let full = with_all_series(&lean).unwrap();
    let f = &full.result.output;
    assert_eq!(f.len(), out.len());
    assert!(!f.dofs[0].displacement.is_empty() && !f.tyres[0].road_m.is_empty());
    // The same model and edits: the same numbers.
    assert_eq!(f.tyres[0].force_n, out.tyres[0].force_n);
    assert_eq!(
        full.result.to_json(&full.preset),
        lean.result.to_json(&lean.preset)
    );
    // The road PSD is the same whether read from the stored series or the
    // road (positions computed in another order: rounding only).
    assert_eq!(full.spectra.road_psds.len(), lean.spectra.road_psds.len());
    for (a, b) in full.spectra.road_psds.iter().zip(&lean.spectra.road_psds) {
        assert_eq!(a.values.len(), b.values.len());
        for (a, b) in a.values.iter().zip(&b.values) {
            assert!((a - b).abs() <= 1e-9 * a.abs(), "{a} vs {b}");
        }
    }
}

/// A terminal whose input fails ends the TUI, saying why: no key could
/// reach it any more, not even the one that quits.
#[test]
fn failed_terminal_input_quits() {
    let mut rt = start(Path::new(PRESET), false);
    rt.handle(Event::InputError("input/output error".into()));
    assert!(rt.app.quit);
    assert!(
        rt.app.status.contains("input/output error"),
        "{}",
        rt.app.status
    );
}

/// A run that ends but is doubtful says why in the metrics panel: here a
/// step above RK4's stability limit for the truck's wheel hop.
#[test]
fn doubtful_runs_are_flagged_in_the_metrics_panel() {
    let mut rt = Runtime::new(
        Path::new("presets/truck-full.toml"),
        &["run.dt_s=0.05".into()],
        false,
    );
    rt.app.show_timings = false;
    assert!(rt.settle(WAIT));
    assert!(rt.app.current.is_some(), "{:?}", rt.app.problems);
    let screen = rt.render(160, 48);
    assert!(
        screen.contains("warning: run.dt_s = 0.05 s is above rk4's stability"),
        "{screen}"
    );
    // A sound run shows none.
    let mut rt = start(Path::new(PRESET), false);
    assert!(!rt.render(160, 48).contains("warning:"));
}

/// The edit box starts with the exact value; typing replaces it, an
/// unchanged Enter changes nothing, `_` groups digits as in TOML, and a
/// value too large for a TOML integer is still a number to the preset.
#[test]
fn typing_replaces_the_value_and_an_unchanged_enter_is_no_edit() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let text = std::fs::read_to_string(&path).unwrap();
    // A value that the list rounds for display (5 significant digits).
    let text = text.replacen("mass_kg = 650", "mass_kg = 650.123456", 1);
    std::fs::write(&path, text).unwrap();
    let mut rt = start(&path, false);
    select(&mut rt, "vehicle.bodies.cabin.mass_kg");
    assert_eq!(mass(&rt, "cabin"), 650.123456);
    // Enter, Enter: the exact value comes back, no edit, no run.
    press(&mut rt, KeyCode::Enter);
    assert_eq!(
        rt.app.mode,
        roadrig::tui::app::Mode::Editing {
            text: "650.123456".into(),
            cursor: 10,
            fresh: true
        }
    );
    press(&mut rt, KeyCode::Enter);
    assert!(rt.app.edits.is_empty(), "{:?}", rt.app.edits);
    assert!(rt.app.status.contains("unchanged"), "{}", rt.app.status);
    // Typing replaces the value shown.
    press(&mut rt, KeyCode::Enter);
    for c in "7_00".chars() {
        press(&mut rt, KeyCode::Char(c));
    }
    press(&mut rt, KeyCode::Enter);
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "cabin"), 700.0, "{:?}", rt.app.problems);
    // Backspace edits the value instead: 700 → 70 → 705.
    press(&mut rt, KeyCode::Enter);
    press(&mut rt, KeyCode::Backspace);
    press(&mut rt, KeyCode::Char('5'));
    press(&mut rt, KeyCode::Enter);
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "cabin"), 705.0);
    // 1e30 kg: the preset's own check, not "expected a number".
    press(&mut rt, KeyCode::Enter);
    for c in "1e30".chars() {
        press(&mut rt, KeyCode::Char(c));
    }
    press(&mut rt, KeyCode::Enter);
    assert!(rt.settle(WAIT));
    let problems = rt.app.problems.join("\n");
    assert!(!problems.contains("expected a number"), "{problems}");
    assert_eq!(rt.app.edits["vehicle.bodies.cabin.mass_kg"], 1e30);
}

/// `tui --set` takes what `run --set` takes: values that are not numbers
/// of the file's parameters go to every run as they are (and are shown),
/// bad ones are reported like the preset's own errors.
#[test]
fn set_overrides_that_are_not_numbers_apply_as_in_run() {
    let set = ["road.class=D".to_string()];
    let mut rt = Runtime::new(Path::new(PRESET), &set, false);
    rt.app.show_timings = false;
    assert!(rt.settle(WAIT));
    let fin = rt.app.current.as_ref().expect("the run with class D");
    assert!(
        fin.result.road.label.contains("class D"),
        "{}",
        fin.result.road.label
    );
    assert!(rt.render(120, 40).contains("--set road.class=D"));
    assert!(rt.app.overrides().contains(&"road.class=D".to_string()));

    // A misspelt key: an error and no model, said as such.
    let set = ["vehicle.bodies.cabin.mas_kg=700".to_string()];
    let mut rt = Runtime::new(Path::new(PRESET), &set, false);
    rt.app.show_timings = false;
    assert!(rt.settle(WAIT));
    assert!(rt.app.current.is_none());
    assert!(
        rt.app.problems.join("\n").contains("mas_kg"),
        "{:?}",
        rt.app.problems
    );
    let screen = rt.render(120, 40);
    assert!(screen.contains("no model yet"), "{screen}");
    assert!(!screen.contains("last good model kept"), "{screen}");
    assert!(!screen.contains("running the first simulation"), "{screen}");
}

/// Ctrl-C quits from every mode, as the help says.
#[test]
fn ctrl_c_quits_while_typing_picking_or_asked() {
    use ratatui::crossterm::event::{KeyEvent, KeyModifiers};
    let ctrl_c = || Event::Key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL));
    for first in [KeyCode::Enter, KeyCode::Char('p'), KeyCode::Char('?')] {
        let mut rt = start(Path::new(PRESET), false);
        press(&mut rt, first);
        assert_ne!(rt.app.mode, roadrig::tui::app::Mode::Normal);
        rt.handle(ctrl_c());
        assert!(rt.app.quit, "after {first:?}");
    }
}

#[test]
fn o_cycles_the_frequency_views_tyre_and_body() {
    let mut rt = start(Path::new("presets/truck-half-cabin.toml"), false);
    let sp = rt.app.current.as_ref().unwrap().spectra.clone();
    let tyres: Vec<String> = sp.tyre_force_gains.iter().map(|n| n.name.clone()).collect();
    let bodies: Vec<String> = sp.body_accel_gains.iter().map(|n| n.name.clone()).collect();
    assert!(
        tyres.len() >= 2 && bodies.len() >= 2,
        "{tyres:?} {bodies:?}"
    );
    // Each tyre's own gain and road: the rear axle's stiffer tyre has another gain.
    assert_ne!(sp.tyre_force_gains[0].values, sp.tyre_force_gains[1].values);
    assert_eq!(sp.road_psds.len(), tyres.len());
    // From the time view, the first `o` shows the first tyre and body.
    press(&mut rt, KeyCode::Char('o'));
    for k in 0..sp.choices() + 1 {
        let screen = rt.render(W, H);
        let (tyre, body) = (&tyres[k % tyres.len()], &bodies[k % bodies.len()]);
        assert!(
            screen.contains(&format!("{tyre}: FRF tyre force")),
            "{k}:\n{screen}"
        );
        assert!(
            screen.contains(&format!("{body}: FRF accel")),
            "{k}:\n{screen}"
        );
        assert!(
            screen.contains(&format!("Road PSD under {tyre}")),
            "{k}:\n{screen}"
        );
        press(&mut rt, KeyCode::Char('o'));
        assert_eq!(rt.app.view, roadrig::tui::app::View::Frequency);
    }
    assert!(
        rt.app.status.starts_with("frequency view: tyre "),
        "{}",
        rt.app.status
    );
}

/// A copy of the full truck in `dir` with its rear left damper renamed
/// (an 18-character name) when `renamed`.
fn full_truck_copy(dir: &Path, renamed: bool) -> PathBuf {
    let path = dir.join("tf.toml");
    let text = std::fs::read_to_string("presets/truck-full.toml").unwrap();
    let text = if renamed {
        rename_rear_left_damper(&text)
    } else {
        text
    };
    std::fs::write(&path, text).unwrap();
    path
}

fn rename_rear_left_damper(text: &str) -> String {
    text.replace(
        "[vehicle.dampers.rear_left]",
        "[vehicle.dampers.rear_left_renamed]",
    )
}

/// A reload drops the edits whose key the file no longer has (naming them)
/// and keeps the others; the list follows the file. A broken file keeps
/// the last good model, the list and the edits.
#[test]
fn reload_drops_edits_of_keys_the_file_no_longer_has() {
    let dir = tmp();
    let path = full_truck_copy(dir.path(), false);
    let mut rt = start(&path, false);
    select(&mut rt, "vehicle.bodies.body.mass_kg");
    press(&mut rt, KeyCode::Right);
    select(&mut rt, "vehicle.dampers.rear_left.extension_nspm");
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.edits.len(), 2);

    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, rename_rear_left_damper(&text)).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert!(rt.app.problems.is_empty(), "{:?}", rt.app.problems);
    let fin = rt.app.current.as_ref().unwrap();
    assert!(
        fin.preset
            .model
            .dampers
            .iter()
            .any(|d| d.name == "rear_left_renamed")
    );
    assert_eq!(
        rt.app.overrides(),
        vec!["vehicle.bodies.body.mass_kg=19090".to_string()],
        "the mass edit still applies"
    );
    assert_eq!(mass(&rt, "body"), 19090.0);
    assert!(
        rt.app
            .status
            .contains("vehicle.dampers.rear_left.extension_nspm is dropped"),
        "{}",
        rt.app.status
    );
    let keys: Vec<&str> = rt.app.params.iter().map(|p| p.key.as_str()).collect();
    assert!(keys.contains(&"vehicle.dampers.rear_left_renamed.extension_nspm"));
    assert!(!keys.contains(&"vehicle.dampers.rear_left.extension_nspm"));
    // The selection stays where it was: on the renamed damper.
    assert_eq!(
        rt.app.selected_param().unwrap().key,
        "vehicle.dampers.rear_left_renamed.extension_nspm"
    );
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    assert!(rt.app.problems.is_empty(), "{:?}", rt.app.problems);

    // Broken TOML: the model, the list and the edits stay.
    let before = rt.app.params.clone();
    std::fs::write(&path, "[vehicle\nbroken").unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert!(!rt.app.problems.is_empty());
    assert_eq!(rt.app.params, before);
    assert_eq!(rt.app.edits.len(), 2);
    assert_eq!(mass(&rt, "body"), 19090.0, "the last good model stays");
}

/// At 100×30 the full truck's metrics lack rows: the seat comfort the
/// preset asks for stays (before the generic lines) and the cut is told.
#[test]
fn the_seat_line_is_kept_when_metrics_lack_rows() {
    let mut rt = start(Path::new("presets/truck-full.toml"), false);
    let screen = rt.render(100, 30);
    assert!(
        screen.contains("seat a_w 0.330 m/s², a little uncomfortable"),
        "{screen}"
    );
    assert!(screen.contains("… 1 more (enlarge)"), "{screen}");
    // With room for every line, the seat's position is named and nothing is cut.
    let screen = rt.render(140, 50);
    assert!(screen.contains("seat (body at x = 2.37 m, y = 0.6 m) a_w 0.330 m/s²"));
    assert!(!screen.contains("more (enlarge)"), "{screen}");
}

/// A long damper name is cut before the c_r column goes.
#[test]
fn long_damper_names_are_cut_before_a_column_goes() {
    let dir = tmp();
    let path = full_truck_copy(dir.path(), true);
    let mut rt = start(&path, false);
    let screen = rt.render(100, 30);
    let header = screen
        .lines()
        .find(|l| l.contains("mean power"))
        .unwrap_or_else(|| panic!("{screen}"));
    assert!(header.contains("c_r"), "{screen}");
    assert!(screen.contains("rear_left_…"), "{screen}");
}

/// A typed value that is not a number is said to be one, with the value kept.
#[test]
fn a_typed_value_that_is_not_a_number_is_told() {
    let mut rt = start(Path::new(PRESET), false);
    select(&mut rt, "vehicle.bodies.cabin.mass_kg");
    type_value(&mut rt, "abc");
    assert_eq!(
        rt.app.status,
        "`abc` is not a number (or one in kg): mass_kg stays 650 kg"
    );
    assert!(rt.app.edits.is_empty());
    assert!(!rt.app.is_running());
    // The box keeps the text to correct it.
    assert!(matches!(
        &rt.app.mode,
        roadrig::tui::app::Mode::Editing { text, .. } if text == "abc"
    ));
}

/// From 0 the arrows step by a share of the file's typical value in the
/// same unit: 1 % of the suspension damper's 2000 N s/m.
#[test]
fn stepping_from_zero_takes_a_useful_step() {
    let mut rt = start(Path::new("presets/car-quarter.toml"), false);
    select(&mut rt, "vehicle.tyres.tyre.damping_nspm");
    press(&mut rt, KeyCode::Right);
    assert_eq!(rt.app.edits["vehicle.tyres.tyre.damping_nspm"], 20.0);
    assert_eq!(rt.app.status, "damping_nspm = 20 N s/m");
    press(&mut rt, KeyCode::Char(']'));
    assert_eq!(rt.app.edits["vehicle.tyres.tyre.damping_nspm"], 22.0);
    assert!(rt.settle(WAIT));
    assert!(rt.app.problems.is_empty(), "{:?}", rt.app.problems);
}

/// The modes title says how the dampers were linearised: their mean
/// coefficients, a tabulated one at the preset's speed.
#[test]
fn the_modes_title_says_how_dampers_are_linearised() {
    let mut rt = start(Path::new(PRESET), false);
    press(&mut rt, KeyCode::Char('m'));
    let screen = rt.render(W, H);
    assert!(
        screen.contains("Modes (linearised at equilibrium, mean damper coefficients)"),
        "{screen}"
    );
    assert!(!screen.contains("0.1 m/s"), "{screen}");

    let dir = tmp();
    let path = temp_copy(dir.path());
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace(
            "coefficient_nspm = 7500",
            "table = [[-1.0, -5000.0], [0.0, 0.0], [1.0, 10000.0]]",
        )
        .replace("[run]\n", "[run]\nlinearisation_speed_mps = 0.3\n");
    std::fs::write(&path, text).unwrap();
    let mut rt = start(&path, false);
    assert_eq!(
        rt.app
            .current
            .as_ref()
            .unwrap()
            .preset
            .linearisation_speed_mps,
        0.3
    );
    press(&mut rt, KeyCode::Char('m'));
    let screen = rt.render(W, H);
    assert!(screen.contains("tables at ±0.3 m/s"), "{screen}");
}

/// Legends: in the bottom border where the names fit (they cover no
/// curve), none on small charts; titles keep their unit; mode names keep
/// their phase.
#[test]
fn legends_cover_no_curves_and_small_charts_keep_units() {
    let mut rt = start(Path::new("presets/truck-full.toml"), false);
    let screen = rt.render(140, 45);
    assert!(
        screen.contains("└ front_left front_right rear_left rear_right ─"),
        "{screen}"
    );
    let screen = rt.render(100, 30);
    assert!(screen.contains("└ body ─"), "{screen}");
    // The tyres' legend does not fit in the border and a box would hide
    // much of the chart: none.
    assert!(!screen.contains("front_right│"), "{screen}");
    let screen = rt.render(60, 20);
    for title in ["Tyre F [kN]", "Accel [m/s²]", "Travel [mm]", "Energy [kJ]"] {
        assert!(screen.contains(title), "{title}:\n{screen}");
    }
    press(&mut rt, KeyCode::Char('m'));
    let screen = rt.render(60, 20);
    assert!(
        screen.contains("(in)") && screen.contains("(anti)"),
        "{screen}"
    );
}

fn param<'a>(rt: &'a Runtime, key: &str) -> &'a roadrig::tui::params::Param {
    rt.app
        .params
        .iter()
        .find(|p| p.key == key)
        .unwrap_or_else(|| panic!("{key} not in the parameter list"))
}

const SPRUNG_MASS: &str = "vehicle.bodies.sprung.mass_kg";

/// A copy of the electric bus's rear corner (`load_case = "laden"`: its
/// `[load_cases.laden]` sets the sprung mass to 5037 kg) whose own
/// `mass_kg` line says 6000 kg, which no run uses.
fn bus_copy(dir: &Path) -> PathBuf {
    let path = dir.join("bus.toml");
    let text = std::fs::read_to_string("presets/bus-electric-rear.toml").unwrap();
    let marker = "[vehicle.bodies.sprung]\nrole = \"sprung\"\nmass_kg = 5037";
    assert!(text.contains(marker));
    let text = text.replace(
        marker,
        "[vehicle.bodies.sprung]\nrole = \"sprung\"\nmass_kg = 6000",
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The list shows the value the load case makes the model run with, and
/// says where it comes from; the title panel names the load case; the
/// key's own line in the file changes nothing; `r` resets to the load
/// case's value; `S` writes the edit into the load case, where it takes
/// effect.
#[test]
fn load_case_values_are_listed_reset_and_saved_where_they_take_effect() {
    use roadrig::tui::params::Origin;
    let dir = tmp();
    let path = bus_copy(dir.path());
    let mut rt = start(&path, false);
    assert_eq!(mass(&rt, "sprung"), 5037.0);
    let p = param(&rt, SPRUNG_MASS);
    assert_eq!(p.base_value, 5037.0);
    assert_eq!(p.origin, Origin::LoadCase("laden".into()));
    assert_eq!(
        param(&rt, "vehicle.bodies.wheel.mass_kg").origin,
        Origin::File
    );
    select(&mut rt, SPRUNG_MASS);
    let screen = rt.render(W, H);
    assert!(
        screen.contains("load case laden (of unladen, laden)"),
        "{screen}"
    );
    assert!(
        bottom(&screen, 2).contains("vehicle.bodies.sprung.mass_kg (load case laden)"),
        "{screen}"
    );
    assert!(screen.contains("5037 kg"), "{screen}");
    assert!(!screen.contains("6000"), "{screen}");

    // The key's own line changes: neither the model nor the list does.
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("mass_kg = 6000", "mass_kg = 6500")).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 5037.0);
    assert_eq!(param(&rt, SPRUNG_MASS).base_value, 5037.0);

    // An edit runs; `r` goes back to the load case's value.
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 5541.0);
    press(&mut rt, KeyCode::Char('r'));
    assert_eq!(rt.app.status, "mass_kg reset to load case laden's 5037 kg");
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 5037.0);

    // `S` says where it writes, and writes there.
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('S'));
    let screen = rt.render(W, H);
    assert!(
        screen.contains(&format!("Write 1 edit(s) into {}? (y/n)", shown(&path))),
        "{screen}"
    );
    assert!(
        screen.contains("vehicle.bodies.sprung.mass_kg = 5541 (in [load_cases.laden])"),
        "{screen}"
    );
    press(&mut rt, KeyCode::Char('y'));
    let saved = std::fs::read_to_string(&path).unwrap();
    assert!(
        saved.contains("[load_cases.laden]\n\"vehicle.bodies.sprung.mass_kg\" = 5541\n"),
        "{saved}"
    );
    assert!(
        saved.contains("[load_cases.unladen]\n\"vehicle.bodies.sprung.mass_kg\" = 3685\n"),
        "{saved}"
    );
    assert!(saved.contains("mass_kg = 6500"), "the key's own line stays");
    assert!(rt.app.edits.is_empty());
    assert_eq!(param(&rt, SPRUNG_MASS).base_value, 5541.0);
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 5541.0, "{:?}", rt.app.problems);
    assert_eq!(param(&rt, SPRUNG_MASS).base_value, 5541.0);

    // Another load case chosen at start: its values, and its table written.
    let set = ["preset.load_case=unladen".to_string()];
    let mut rt = Runtime::new(&path, &set, false);
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 3685.0);
    let p = param(&rt, SPRUNG_MASS);
    assert_eq!(
        (p.base_value, &p.origin),
        (3685.0, &Origin::LoadCase("unladen".into()))
    );
    select(&mut rt, SPRUNG_MASS);
    type_value(&mut rt, "3700");
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('s'));
    let tuned = std::fs::read_to_string(dir.path().join("bus-tuned.toml")).unwrap();
    assert!(
        tuned.contains("[load_cases.unladen]\n\"vehicle.bodies.sprung.mass_kg\" = 3700\n"),
        "{tuned}"
    );
    assert!(tuned.contains("load_case = \"laden\""), "{tuned}");
    assert_eq!(
        rt.app.status,
        format!(
            "saved 1 edit(s) to {} (not written: --set preset.load_case=unladen)",
            shown(&dir.path().join("bus-tuned.toml"))
        )
    );
}

/// The run's metrics as `run --json` has them.
fn metrics_json(rt: &Runtime) -> serde_json::Value {
    let fin = rt.app.current.as_ref().unwrap();
    fin.result.to_json(&fin.preset)["metrics"].clone()
}

/// A copy saved with `s` selects the load case `l` chose: reopened, it is
/// the model that was on screen (with or without edits); `S` leaves the
/// file's `load_case` as it is.
#[test]
fn a_saved_copy_selects_the_load_case_chosen() {
    let dir = tmp();
    let path = bus_copy(dir.path());
    let mut rt = start(&path, false);
    assert_eq!(mass(&rt, "sprung"), 5037.0);
    // `l`: the next of `unladen, laden` after the file's `laden`.
    press(&mut rt, KeyCode::Char('l'));
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 3685.0);
    // No edits: the copy still has the load case to hold.
    press(&mut rt, KeyCode::Char('s'));
    let copy = dir.path().join("bus-tuned.toml");
    assert_eq!(
        rt.app.status,
        format!("saved load case unladen to {}", shown(&copy))
    );
    let tuned = std::fs::read_to_string(&copy).unwrap();
    assert!(tuned.contains("load_case = \"unladen\""), "{tuned}");
    assert!(!tuned.contains("load_case = \"laden\""), "{tuned}");
    let reopened = start(&copy, false);
    assert_eq!(mass(&reopened, "sprung"), 3685.0);
    assert_eq!(metrics_json(&reopened), metrics_json(&rt));

    // With an edit of a key the case sets: both in the copy.
    select(&mut rt, SPRUNG_MASS);
    type_value(&mut rt, "3700");
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('s'));
    let copy = dir.path().join("bus-tuned-2.toml");
    assert_eq!(
        rt.app.status,
        format!("saved 1 edit(s) and load case unladen to {}", shown(&copy))
    );
    let reopened = start(&copy, false);
    assert_eq!(mass(&reopened, "sprung"), 3700.0);
    assert_eq!(
        reopened
            .app
            .current
            .as_ref()
            .unwrap()
            .preset
            .load_case
            .as_deref(),
        Some("unladen")
    );
    assert_eq!(metrics_json(&reopened), metrics_json(&rt));

    // `S` writes the edit into the case's table, not the choice of case.
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('y'));
    assert_eq!(
        rt.app.status,
        format!(
            "saved 1 edit(s) into {} (not written: the choice of load case unladen)",
            shown(&path)
        )
    );
    let saved = std::fs::read_to_string(&path).unwrap();
    assert!(saved.contains("load_case = \"laden\""), "{saved}");
    assert!(
        saved.contains("[load_cases.unladen]\n\"vehicle.bodies.sprung.mass_kg\" = 3700\n"),
        "{saved}"
    );
}

/// While the file does not validate, the list is the last good model's:
/// a bad value does not show, a key the model lacks is not there to tune
/// or save.
#[test]
fn a_broken_file_leaves_the_list_of_the_last_good_model() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    let before = rt.app.params.clone();
    let text = std::fs::read_to_string(&path).unwrap();
    let broken = text
        .replace("mass_kg = 650", "mass_kg = -650\nmass_kgg = 3")
        .replace("stiffness_npm = 1.0e6", "stiffness_npm = 0");
    std::fs::write(&path, &broken).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    let problems = rt.app.problems.join("\n");
    for p in ["truck.toml:18:11", "mass_kgg", "stiffness_npm"] {
        assert!(problems.contains(p), "{p}: {problems}");
    }
    assert_eq!(rt.app.params, before);
    assert!(rt.app.params.iter().all(|p| p.leaf != "mass_kgg"));
    let screen = rt.render(W, H);
    // The parameter panel: the left 40 columns.
    let panel: String = screen
        .lines()
        .map(|l| l.chars().take(40).collect::<String>() + "\n")
        .collect();
    assert!(
        panel.contains("mass_kg                  650 kg"),
        "{screen}"
    );
    assert!(
        !panel.contains("-650") && !panel.contains("mass_kgg"),
        "{screen}"
    );
    // Every parameter, one after the other: none is the unknown key.
    for _ in 0..rt.app.params.len() {
        press(&mut rt, KeyCode::Down);
        assert_ne!(rt.app.selected_param().unwrap().leaf, "mass_kgg");
    }
    // An edit of a key the model has is saved; the file's own lines stay.
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('y'));
    let saved = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        saved,
        broken.replace("coefficient_nspm = 7500", "coefficient_nspm = 8250")
    );
}

/// `S` lists every value it writes; start-up overrides that are not
/// edits are named as not written, and are not.
#[test]
fn the_save_prompt_lists_exactly_what_is_written() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let set = [
        "road.class=D".to_string(),
        "vehicle.bodies.cabin.mass_kg=700".to_string(),
    ];
    let mut rt = Runtime::new(&path, &set, false);
    rt.app.show_timings = false;
    assert!(rt.settle(WAIT));
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('S'));
    let screen = rt.render(W, H);
    for line in [
        &format!("Write 2 edit(s) into {}? (y/n)", shown(&path)),
        "vehicle.bodies.cabin.mass_kg = 700",
        "vehicle.dampers.cabin.coefficient_nspm = 8250",
        "Not written (start-up overrides, for the runs only): --set",
        "road.class=D",
    ] {
        assert!(screen.contains(line), "{line}:\n{screen}");
    }
    let original = std::fs::read_to_string(&path).unwrap();
    press(&mut rt, KeyCode::Char('y'));
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        original
            .replace("mass_kg = 650", "mass_kg = 700")
            .replace("coefficient_nspm = 7500", "coefficient_nspm = 8250")
    );
    assert_eq!(
        rt.app.status,
        format!(
            "saved 2 edit(s) into {} (not written: --set road.class=D)",
            shown(&path)
        )
    );
    // The road class still applies to the runs.
    assert_eq!(rt.app.overrides(), vec!["road.class=D".to_string()]);
}

/// `q` and Ctrl-C ask before dropping unsaved edits (a second one
/// quits); edits saved with `s` are not unsaved: quitting and switching
/// then ask nothing.
#[test]
fn quitting_or_switching_asks_only_about_unsaved_edits() {
    use ratatui::crossterm::event::{KeyEvent, KeyModifiers};
    use roadrig::tui::app::Mode;
    let ctrl_c = || Event::Key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL));
    let dir = tmp();
    let (_path, mut rt) = copy_with_one_edit(dir.path());
    press(&mut rt, KeyCode::Char('q'));
    assert!(!rt.app.quit);
    assert_eq!(rt.app.mode, Mode::ConfirmQuit);
    let screen = rt.render(W, H);
    assert!(
        screen.contains("Quit and drop the 1 unsaved edit(s)?"),
        "{screen}"
    );
    press(&mut rt, KeyCode::Char('n'));
    assert!(!rt.app.quit);
    assert_eq!(rt.app.status, "not quit: 1 edit(s) kept");
    press(&mut rt, KeyCode::Char('q'));
    press(&mut rt, KeyCode::Char('q'));
    assert!(rt.app.quit);
    // Ctrl-C too, from typing a value.
    let dir = tmp();
    let (_path, mut rt) = copy_with_one_edit(dir.path());
    press(&mut rt, KeyCode::Enter);
    rt.handle(ctrl_c());
    assert!(!rt.app.quit);
    assert_eq!(rt.app.mode, Mode::ConfirmQuit);
    rt.handle(ctrl_c());
    assert!(rt.app.quit);

    // Saved with `s`: the switch does not ask, nor would quitting.
    let dir = tmp();
    let car = std::fs::read_to_string("presets/car-quarter.toml").unwrap();
    presets_dir_with(dir.path(), &[("car.toml", &car)]);
    let (_path, mut rt) = copy_with_one_edit(dir.path());
    rt.app.presets_dir = dir.path().to_path_buf();
    press(&mut rt, KeyCode::Char('s'));
    assert_eq!(rt.app.unsaved_edits(), 0);
    // A later edit is unsaved again.
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.unsaved_edits(), 1);
    press(&mut rt, KeyCode::Char('s'));
    press(&mut rt, KeyCode::Char('p'));
    // The list also has the copies saved: go to car.toml.
    let on_car = |m: &Mode| matches!(m, Mode::Presets { items, selected } if items[*selected].ends_with("car.toml"));
    for _ in 0..10 {
        if on_car(&rt.app.mode) {
            break;
        }
        press(&mut rt, KeyCode::Down);
    }
    assert!(on_car(&rt.app.mode), "{:?}", rt.app.mode);
    press(&mut rt, KeyCode::Enter);
    assert_eq!(
        rt.app.mode,
        Mode::Normal,
        "no question: the edits are saved"
    );
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.path, dir.path().join("car.toml"));
    press(&mut rt, KeyCode::Char('q'));
    assert!(rt.app.quit);
}

/// The viewer's URL is whole on one line, to copy it: in the status line
/// beside the wider `running…` state at 80 columns, and in the help.
#[test]
fn the_viewer_url_is_never_broken() {
    let url = "http://127.0.0.1:40123/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A40124%2Fproxy";
    let info = format!("Rerun web viewer (open in a browser): {url}");
    let mut rt = start(Path::new(PRESET), false);
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Right);
    assert!(rt.app.is_running());
    rt.app.status = info.clone();
    let screen = rt.render(80, 24);
    assert!(screen.contains(" running… "), "{screen}");
    assert!(bottom(&screen, 3).contains(url), "{screen}");
    assert!(rt.settle(WAIT));
    rt.app.stream_info = Some(info);
    // Right after the keys; where the help is cut, ↓ scrolls to it.
    for (w, h) in [(120, 40), (80, 24)] {
        press(&mut rt, KeyCode::Char('?'));
        let mut screen = rt.render(w, h);
        for _ in 0..10 {
            if screen.contains(url) {
                break;
            }
            press(&mut rt, KeyCode::Down);
            screen = rt.render(w, h);
        }
        assert!(screen.contains(url), "{w}×{h}:\n{screen}");
        press(&mut rt, KeyCode::Esc);
    }
}

/// `o` shows every body of the model in turn, the wheels too, and every tyre.
#[test]
fn o_shows_every_body_and_every_tyre() {
    let mut rt = start(Path::new("presets/truck-half.toml"), false);
    let mut bodies = std::collections::BTreeSet::new();
    let mut tyres = std::collections::BTreeSet::new();
    let choices = rt.app.current.as_ref().unwrap().spectra.choices();
    for _ in 0..choices {
        press(&mut rt, KeyCode::Char('o'));
        let screen = rt.render(W, H);
        for (set, title) in [
            (&mut bodies, ": FRF accel"),
            (&mut tyres, ": FRF tyre force"),
        ] {
            let line = screen.lines().find(|l| l.contains(title)).unwrap();
            let name = line
                .split(title)
                .next()
                .unwrap()
                .rsplit(' ')
                .next()
                .unwrap();
            set.insert(name.to_string());
        }
    }
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
    assert_eq!(bodies, names(&["body", "front_wheel", "rear_wheel"]));
    assert_eq!(tyres, names(&["front", "rear"]));
}

/// `m` goes back to the view it was opened from.
#[test]
fn the_modes_table_goes_back_where_it_came_from() {
    use roadrig::tui::app::View;
    let mut rt = start(Path::new(PRESET), false);
    for (first, back) in [
        (None, View::Time),
        (Some(KeyCode::Char('f')), View::Frequency),
    ] {
        if let Some(k) = first {
            press(&mut rt, k);
        }
        press(&mut rt, KeyCode::Char('m'));
        assert_eq!(rt.app.view, View::Modes);
        press(&mut rt, KeyCode::Char('m'));
        assert_eq!(rt.app.view, back);
    }
}

/// The grey curves are explained: in the help, and in the charts' legend
/// where it has room.
#[test]
fn the_previous_runs_curves_are_explained() {
    let mut rt = start(Path::new(PRESET), false);
    press(&mut rt, KeyCode::Char('?'));
    assert!(rt.render(W, H).contains("Grey curves: the previous run"));
    press(&mut rt, KeyCode::Esc);
    assert!(
        !rt.render(W, H).contains("previous run"),
        "no previous run yet"
    );
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    assert!(rt.render(W, H).contains("└ front · previous run ─"));
}

/// The help's lines inside its border, top to bottom.
fn help_box(screen: &str) -> Vec<String> {
    screen
        .lines()
        .skip_while(|l| !l.contains("┌ Keys"))
        .skip(1)
        .take_while(|l| !l.contains('└'))
        .map(|l| {
            let start = l.find('│').map_or(0, |i| i + '│'.len_utf8());
            let end = l.rfind('│').unwrap_or(l.len()).max(start);
            l[start..end].trim_end().to_string()
        })
        .collect()
}

/// On a small terminal the help shows the keys first, in their order,
/// nothing else before them, and says on its last line that more follows
/// (↓ scrolls to it: the rest of the keys, then what the metrics mean).
#[test]
fn the_help_shows_the_keys_first_and_says_where_it_is_cut() {
    let mut rt = start(Path::new(PRESET), false);
    let rows: Vec<&roadrig::tui::keys::Help> = roadrig::tui::keys::help_rows().collect();
    for (w, h) in [(60, 16), (30, 8)] {
        press(&mut rt, KeyCode::Char('?'));
        let screen = rt.render(w, h);
        let lines = help_box(&screen);
        assert!(lines.len() >= 2, "{w}×{h}:\n{screen}");
        let (last, keys) = lines.split_last().unwrap();
        assert!(last.contains("more"), "{w}×{h}: {last:?}\n{screen}");
        for (line, row) in keys.iter().zip(&rows) {
            assert!(line.starts_with(row.keys), "{w}×{h}: {line:?}\n{screen}");
        }
        assert!(!screen.contains("Metrics"), "{screen}");
        // ↓ goes on to the last keys and the metrics' explanations.
        let mut seen = String::new();
        for _ in 0..80 {
            seen.push_str(&help_box(&rt.render(w, h)).join("\n"));
            press(&mut rt, KeyCode::Down);
        }
        assert_eq!(
            rt.app.mode,
            roadrig::tui::app::Mode::Help {
                scroll: rt.app.help_max_scroll.get()
            },
            "↓ scrolls, it does not close"
        );
        for text in ["q Ctrl-C", "Metrics", "DLC", "airborne"] {
            assert!(seen.contains(text), "{w}×{h}: {text}\n{seen}");
        }
        press(&mut rt, KeyCode::Char('x'));
        assert_eq!(rt.app.mode, roadrig::tui::app::Mode::Normal);
    }
    // Where it all fits, every key and what the metrics mean are there,
    // and any key closes it.
    press(&mut rt, KeyCode::Char('?'));
    let screen = rt.render(120, 50);
    let lines = help_box(&screen).join("\n");
    for text in [
        "q Ctrl-C",
        "Metrics",
        "RMS dynamic tyre force / F0",
        "E[(F/F0)⁴]",
        "(1 = static)",
        "the roughness share",
        "out of contact",
        "ISO 2631-1 frequency-weighted RMS",
    ] {
        assert!(lines.contains(text), "{text}:\n{screen}");
    }
    assert!(!lines.contains("more line"), "{screen}");
    press(&mut rt, KeyCode::Down);
    assert_eq!(rt.app.mode, roadrig::tui::app::Mode::Normal);
}

/// A speed key in km/h takes every speed `--speed` takes, as the one in
/// m/s does; a value typed in another unit is saved as a short number in
/// the key's unit, and the prompt says so.
#[test]
fn speeds_take_every_unit_on_either_key_and_the_save_says_how_written() {
    let dir = tmp();
    let bus = bus_copy(dir.path());
    let mut rt = start(&bus, false);
    select(&mut rt, "run.speed_kmh");
    for (typed, kmh) in [("20 m/s", 72.0), ("13.9m/s", 50.04), ("30mph", 48.28032)] {
        type_value(&mut rt, typed);
        assert_eq!(rt.app.edits["run.speed_kmh"], kmh, "{}", rt.app.status);
        assert!(rt.settle(WAIT));
        let speed = rt.app.current.as_ref().unwrap().preset.settings.speed_mps;
        assert!((speed - kmh / 3.6).abs() < 1e-9, "{typed}: {speed}");
    }
    let truck = temp_copy(dir.path());
    let mut rt = start(&truck, false);
    select(&mut rt, "run.speed_mps");
    type_value(&mut rt, "80 km/h");
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.edits["run.speed_mps"], 22.2222222222);
    assert_eq!(rt.app.status, "speed_mps = 22.222 m/s (typed 80 km/h)");
    press(&mut rt, KeyCode::Char('S'));
    let screen = rt.render(W, H);
    assert!(
        screen.contains("run.speed_mps = 22.2222222222 (80 km/h written as 22.2222222222 m/s)"),
        "{screen}"
    );
    press(&mut rt, KeyCode::Char('y'));
    let text = std::fs::read_to_string(&truck).unwrap();
    assert!(text.contains("speed_mps = 22.2222222222\n"), "{text}");
    // A product with a middle dot is the unit with a space.
    select(&mut rt, "vehicle.dampers.cabin.coefficient_nspm");
    type_value(&mut rt, "8 kN·s/m");
    assert_eq!(
        rt.app.edits["vehicle.dampers.cabin.coefficient_nspm"], 8000.0,
        "{}",
        rt.app.status
    );
}

/// A file change to a key the user edited keeps the edit, and says so.
#[test]
fn a_file_change_under_an_edit_is_told_and_the_edit_kept() {
    let dir = tmp();
    let path = temp_copy(dir.path());
    let mut rt = start(&path, false);
    select(&mut rt, "run.speed_mps");
    type_value(&mut rt, "30");
    assert!(rt.settle(WAIT));
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("speed_mps = 20", "speed_mps = 25")).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(
        rt.app.status,
        "reloaded; the file changed run.speed_mps to 25 m/s, your edit 30 m/s is kept \
         (r takes the new value, 0 drops edits)"
    );
    assert_eq!(param(&rt, "run.speed_mps").base_value, 25.0);
    let fin = rt.app.current.as_ref().unwrap();
    assert_eq!(fin.preset.settings.speed_mps, 30.0);
    // A change that is not under an edit is just reloaded.
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("mass_kg = 650", "mass_kg = 660")).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.status, "reloaded");
    // The file takes the edit's value: it is an edit no more.
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("speed_mps = 25", "speed_mps = 30")).unwrap();
    rt.handle(Event::FileChanged(path.clone()));
    assert!(rt.settle(WAIT));
    assert!(rt.app.edits.is_empty(), "{:?}", rt.app.edits);
    assert_eq!(
        rt.app.status,
        "reloaded; the file changed run.speed_mps to 30 m/s, your edit's value (no longer an edit)"
    );
}

/// The value box: ← → Home End move the cursor, typing inserts at it; a
/// unit typed hides the parameter's; a refused value stays selected, so
/// that the next character typed replaces it.
#[test]
fn the_value_box_has_a_cursor_and_a_refused_value_is_replaced() {
    let mut rt = start(Path::new(PRESET), false);
    select(&mut rt, "vehicle.bodies.cabin.mass_kg");
    press(&mut rt, KeyCode::Enter);
    press(&mut rt, KeyCode::Left);
    press(&mut rt, KeyCode::Left);
    press(&mut rt, KeyCode::Char('9'));
    press(&mut rt, KeyCode::Home);
    press(&mut rt, KeyCode::Char('1'));
    press(&mut rt, KeyCode::End);
    press(&mut rt, KeyCode::Char('0'));
    press(&mut rt, KeyCode::Home);
    press(&mut rt, KeyCode::Delete);
    assert!(matches!(
        &rt.app.mode,
        roadrig::tui::app::Mode::Editing { text, cursor: 0, fresh: false } if text == "69500"
    ));
    press(&mut rt, KeyCode::Esc);
    // A unit typed: the list's own unit is not shown beside it.
    press(&mut rt, KeyCode::Enter);
    for c in "5 t".chars() {
        press(&mut rt, KeyCode::Char(c));
    }
    let screen = rt.render(W, H);
    let row = screen.lines().find(|l| l.contains("5 t▏")).expect(&screen);
    assert!(!row.contains("t▏ kg"), "{row}");
    press(&mut rt, KeyCode::Esc);
    // Refused: the text stays, selected; typing replaces it.
    type_value(&mut rt, "20 m/s");
    assert!(
        rt.app.status.starts_with("`20 m/s` is not"),
        "{}",
        rt.app.status
    );
    for c in "700".chars() {
        press(&mut rt, KeyCode::Char(c));
    }
    assert!(matches!(
        &rt.app.mode,
        roadrig::tui::app::Mode::Editing { text, .. } if text == "700"
    ));
    press(&mut rt, KeyCode::Enter);
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "cabin"), 700.0);
}

/// `0` asks before it drops every edit; after `s` the title says the edits
/// are saved, until the next one.
#[test]
fn reset_all_asks_and_the_title_says_when_edits_are_saved() {
    let dir = tmp();
    let (_, mut rt) = copy_with_one_edit(dir.path());
    let title = |rt: &mut Runtime| rt.render(W, H).lines().next().unwrap().to_string();
    assert!(title(&mut rt).ends_with("1 edit(s)"), "{}", title(&mut rt));
    press(&mut rt, KeyCode::Char('s'));
    assert!(
        title(&mut rt).ends_with("1 edit(s), saved"),
        "{}",
        title(&mut rt)
    );
    select(&mut rt, "vehicle.bodies.cabin.mass_kg");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    assert!(
        title(&mut rt).ends_with("2 edit(s), 1 unsaved"),
        "{}",
        title(&mut rt)
    );
    press(&mut rt, KeyCode::Char('0'));
    assert_eq!(rt.app.mode, roadrig::tui::app::Mode::ConfirmResetAll);
    assert!(
        rt.render(W, H)
            .contains("Reset all 2 edit(s) to the values of"),
        "{}",
        rt.render(W, H)
    );
    press(&mut rt, KeyCode::Char('n'));
    assert_eq!(rt.app.edits.len(), 2);
    assert!(!rt.app.is_running());
    press(&mut rt, KeyCode::Char('0'));
    press(&mut rt, KeyCode::Char('0'));
    assert!(rt.app.edits.is_empty());
    assert!(rt.settle(WAIT));
    assert_eq!(rt.app.status, "2 edit(s) reset");
}

/// Paths are shown as given (relative to the current folder), in the
/// title and the prompts; the list writes small times in ms as the Road &
/// run panel does, and the metrics show the static tyre load.
#[test]
fn paths_number_formats_and_the_static_load_are_shown() {
    let mut rt = start(Path::new(PRESET), false);
    let screen = rt.render(W, H);
    let first = screen.lines().next().unwrap();
    assert!(first.contains(&format!("({PRESET})")), "{first}");
    let dt = screen.lines().find(|l| l.contains("dt_s")).expect(&screen);
    assert!(dt.contains(" 1 ms"), "{dt}");
    assert!(screen.contains("dt 1 ms"), "{screen}");
    assert!(screen.contains("static F0"), "{screen}");
    let fin = rt.app.current.as_ref().unwrap();
    let f0 = fin.result.summary.tyres[0].static_n;
    // The cabin's mass is on the tyre: its static load follows the edit.
    select(&mut rt, "vehicle.bodies.cabin.mass_kg");
    press(&mut rt, KeyCode::Char(']'));
    assert!(rt.settle(WAIT));
    let f1 = rt.app.current.as_ref().unwrap().result.summary.tyres[0].static_n;
    assert!((f1 - f0 - 65.0 * 9.81).abs() < 1.0, "{f0} → {f1}");
    // Shortened from the left where the title lacks room.
    let narrow = rt.render(100, 30);
    let first = narrow.lines().next().unwrap();
    assert!(
        first.contains("(…/truck-quarter-cabin.toml)") || first.contains(&format!("({PRESET})")),
        "{first}"
    );
}

/// `l` runs the next load case (an edit of a key it sets is kept and told);
/// an ISO road's class is in the list and ←→ cycle it.
#[test]
fn load_cases_and_road_classes_are_knobs() {
    let dir = tmp();
    let bus = bus_copy(dir.path());
    let mut rt = start(&bus, false);
    assert_eq!(mass(&rt, "sprung"), 5037.0);
    press(&mut rt, KeyCode::Char('l'));
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 3685.0);
    assert_eq!(rt.app.status, "load case unladen (of unladen, laden)");
    assert_eq!(
        param(&rt, "vehicle.bodies.sprung.mass_kg").origin,
        roadrig::tui::params::Origin::LoadCase("unladen".into())
    );
    select(&mut rt, "vehicle.bodies.sprung.mass_kg");
    type_value(&mut rt, "4000");
    assert!(rt.settle(WAIT));
    press(&mut rt, KeyCode::Char('l'));
    assert!(rt.settle(WAIT));
    assert_eq!(mass(&rt, "sprung"), 4000.0);
    assert_eq!(
        rt.app.status,
        "load case laden (of unladen, laden); load case laden sets vehicle.bodies.sprung.mass_kg \
         to 5037 kg, your edit 4000 kg is kept (r takes the new value, 0 drops edits)"
    );
    // The road class: C → D → C, by name in the list.
    select(&mut rt, "road.class");
    assert_eq!(param(&rt, "road.class").base_value, 2.0);
    let screen = rt.render(W, H);
    let row = screen
        .lines()
        .find(|l| l.contains("class  "))
        .expect(&screen);
    assert!(row.contains(" C "), "{row}");
    press(&mut rt, KeyCode::Right);
    assert!(rt.settle(WAIT));
    let fin = rt.app.current.as_ref().unwrap();
    assert!(
        fin.result.road.label.contains("class D"),
        "{}",
        fin.result.road.label
    );
    assert!(rt.app.overrides().contains(&"road.class=\"D\"".to_string()));
    assert_eq!(rt.app.status, "class = D");
    type_value(&mut rt, "a");
    assert!(rt.settle(WAIT));
    assert!(
        rt.app
            .current
            .as_ref()
            .unwrap()
            .result
            .road
            .label
            .contains("class A")
    );
    press(&mut rt, KeyCode::Char('S'));
    press(&mut rt, KeyCode::Char('y'));
    let text = std::fs::read_to_string(&bus).unwrap();
    assert!(text.contains("class = \"A\"\n"), "{text}");
}
