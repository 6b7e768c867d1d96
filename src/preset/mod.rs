//! Presets: TOML files → validated models and run settings.
//!
//! Two stages: the file is parsed into a `toml_edit` document (syntax errors
//! with line and column), command-line overrides and the chosen load case are
//! applied to it, and then [`vehicle`] and [`road`] read it into SI domain
//! types through [`reader::TableReader`], which reports every problem in one
//! pass as `file:line:column: message` and rejects unknown keys.

pub mod diag;
pub mod reader;
pub mod road;
pub mod vehicle;

use std::path::{Path, PathBuf};

use toml_edit::{DocumentMut, Item, Table, Value};

use crate::model::Model;
use crate::road::spec::RoadSpec;
use crate::solve::{Integrator, RunSettings};
use diag::{Diagnostic, Diagnostics, PresetError, Severity, SourceMap};
use reader::{Rule, TableReader};

/// Where results go, as the preset's `[outputs]` table says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outputs {
    pub csv: Option<PathBuf>,
    pub json: Option<PathBuf>,
    pub rrd: Option<PathBuf>,
}

/// A loaded preset: everything a run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Preset {
    pub path: PathBuf,
    /// `[preset] name`, or the file stem.
    pub name: String,
    pub description: String,
    /// The study or standard the numbers come from.
    pub source: String,
    /// Values that are assumed rather than taken from the source.
    pub assumed: Vec<String>,
    pub load_case: Option<String>,
    pub load_cases: Vec<String>,
    pub model: Model,
    pub road: RoadSpec,
    /// A coherent right track's width and where it comes from (None for
    /// other roads).
    pub track_width: Option<road::TrackWidth>,
    pub settings: RunSettings,
    /// Metric window `[from, to]`, s (None = whole run).
    pub window_s: Option<(f64, f64)>,
    /// More metric windows, each reported on its own (`run.windows_s`:
    /// JSON `windows`) from the same simulation.
    pub windows_s: Vec<(f64, f64)>,
    /// Speed for linearising tabulated dampers, m/s.
    pub linearisation_speed_mps: f64,
    /// A seat point for the comfort metrics (`run.seat`).
    pub seat: Option<crate::analysis::metrics::Seat>,
    pub outputs: Outputs,
    /// Warnings found while loading (e.g. unsprung heavier than sprung).
    pub warnings: Vec<Diagnostic>,
    /// The TOML text actually used (overrides applied), for recordings.
    pub effective_toml: String,
}

/// What to change before validating.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `path.to.key=value` strings (`--set`).
    pub set: Vec<String>,
    /// `--road SPEC`.
    pub road: Option<String>,
    /// `--load-case NAME`.
    pub load_case: Option<String>,
}

impl Preset {
    /// A short road description before the road is built (for names).
    pub fn road_label(&self) -> String {
        self.road.label()
    }
}

/// Most steps a run may take (its series would not fit in memory, and
/// no study needs more).
pub const MAX_STEPS: u64 = 50_000_000;

/// Load and validate a preset file with overrides.
pub fn load(path: &Path, overrides: &Overrides) -> Result<Preset, PresetError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        PresetError(vec![Diagnostic {
            severity: Severity::Error,
            location: shown.clone(),
            message: format!("cannot read preset: {e}"),
        }])
    })?;
    load_str(&text, path, overrides)
}

/// Load a preset from text (`path` names it and anchors relative paths).
/// A preset file's text as a TOML document, or its syntax error as
/// `file:line:column: TOML syntax: …` (for the TUI's saves, which edit the
/// file's text without loading it).
pub fn parse_document(text: &str, path: &Path) -> Result<DocumentMut, String> {
    text.parse().map_err(|e: toml_edit::TomlError| {
        let shown = path.display().to_string();
        let loc = e
            .span()
            .map(|s| SourceMap::new(&shown, text).locate(s.start))
            .unwrap_or(shown);
        format!("{loc}: TOML syntax: {}", e.message().trim())
    })
}

pub fn load_str(text: &str, path: &Path, overrides: &Overrides) -> Result<Preset, PresetError> {
    let shown = path.display().to_string();
    let syntax = |e: toml_edit::TomlError, map: &SourceMap| {
        let loc = e
            .span()
            .map(|s| map.locate(s.start))
            .unwrap_or_else(|| shown.clone());
        let msg = e.message().trim().to_string();
        PresetError(vec![Diagnostic {
            severity: Severity::Error,
            location: loc,
            message: format!("TOML syntax: {msg}"),
        }])
    };
    let plain = SourceMap::new(&shown, text);
    let mut doc: DocumentMut = text.parse().map_err(|e| syntax(e, &plain))?;
    // A study file given where a preset is expected: one message, not an
    // error for each of its tables.
    let study_tables = ["design", "factors", "responses"];
    if !doc.contains_key("vehicle") && study_tables.iter().any(|k| doc.contains_key(k)) {
        return Err(PresetError(vec![Diagnostic {
            severity: Severity::Error,
            location: shown.clone(),
            message: format!(
                "this is a study file (it has [design], [[factors]] or [[responses]]), not a vehicle preset: run it with `roadrig study {shown}`"
            ),
        }]));
    }

    // Apply the load case, the road spec and the --set overrides, in that order.
    let mut applied: Vec<String> = Vec::new();
    // (key, what set it): the effective TOML says so beside the value.
    let mut set_by: Vec<(String, String)> = Vec::new();
    let mut errors: Vec<Diagnostic> = Vec::new();
    let mut override_warnings: Vec<Diagnostic> = Vec::new();
    let ov_err = |msg: String| Diagnostic {
        severity: Severity::Error,
        location: format!("{shown} (overrides)"),
        message: msg,
    };
    let default_case = doc
        .get("preset")
        .and_then(|p| p.get("load_case"))
        .and_then(|v| v.as_str())
        .map(str::to_string);
    // `--set preset.load_case=NAME` (a study's factor, say) chooses the
    // case as `--load-case NAME` does: the case's values are applied first,
    // so that the other overrides can change them.
    let set_case = overrides.set.iter().rev().find_map(|s| {
        let (k, v) = s.split_once('=')?;
        (k.trim() == "preset.load_case").then(|| {
            parse_value(v.trim())
                .as_str()
                .map_or_else(|| v.trim().to_string(), str::to_string)
        })
    });
    if let (Some(a), Some(b)) = (&overrides.load_case, &set_case)
        && a != b
    {
        errors.push(ov_err(format!(
            "--load-case {a} and --set preset.load_case={b} choose different load cases"
        )));
    }
    // Where a case that is not defined was asked for: `--set` names it.
    let case_from_set = overrides.load_case.is_none() && set_case.is_some();
    let case = overrides.load_case.clone().or(set_case).or(default_case);
    let case_names: Vec<String> = doc
        .get("load_cases")
        .and_then(|t| t.as_table_like())
        .map(|t| t.iter().map(|(k, _)| k.to_string()).collect())
        .unwrap_or_default();
    // Every case's keys into the vehicle name elements it has, whichever
    // case runs: a misspelt name would add an element.
    if let Some(cases) = doc.get("load_cases").and_then(|t| t.as_table_like()) {
        for (name, t) in cases.iter() {
            let Some(t) = t.as_table_like() else { continue };
            for (k, _) in load_case_entries(t) {
                if let Err(e) = names_an_element(&doc, &k) {
                    errors.push(ov_err(format!("load case `{name}`: `{k}`: {e}")));
                }
            }
        }
    }
    if let Some(case) = &case {
        match doc
            .get("load_cases")
            .and_then(|t| t.get(case))
            .and_then(|t| t.as_table_like())
        {
            Some(t) => {
                for (k, v) in load_case_entries(t) {
                    let shown_ov = format!("{k}={} (load case `{case}`)", v.to_string().trim());
                    if let Err(e) = set_path(&mut doc, &k, Item::Value(v.decorated("", ""))) {
                        errors.push(ov_err(format!("load case `{case}`: {e}")));
                    }
                    set_by.push((k.clone(), format!("load case `{case}`")));
                    applied.push(shown_ov);
                }
            }
            None => {
                let mut e = ov_err(format!(
                    "load case `{case}` is not defined; this preset has: {}",
                    if case_names.is_empty() {
                        "none".to_string()
                    } else {
                        case_names.join(", ")
                    }
                ));
                if case_from_set {
                    e.location = format!("{shown} (override preset.load_case={case})");
                }
                errors.push(e);
            }
        }
        if let Some(p) = doc.get_mut("preset").and_then(|p| p.as_table_like_mut()) {
            p.insert("load_case", toml_edit::value(case.as_str()));
        }
    }
    if let Some(spec) = &overrides.road {
        match road::road_spec_to_table(spec) {
            Ok(mut t) => {
                // Typed in a shell: its files are where the shell is.
                if let Ok(here) = std::env::current_dir() {
                    road::anchor_paths(&mut t, &here);
                }
                // The whole table is replaced: a right track the preset set
                // goes too, which the user may not expect.
                let right_of = |road: Option<&Item>| {
                    road.and_then(|r| r.get("right"))
                        .map(|v| match v.as_value() {
                            Some(v) => {
                                let mut v = v.clone();
                                v.decor_mut().clear(); // not its comment
                                v.to_string()
                            }
                            None => "a table".into(),
                        })
                };
                if let (Some(was), None) = (right_of(doc.get("road")), t.get("right")) {
                    // A file's right track is its third column, when it has one.
                    let now = if t.get("kind").and_then(|k| k.as_str()) == Some("file") {
                        "the file's third column, or the left track if it has none"
                    } else {
                        "the left one"
                    };
                    override_warnings.push(Diagnostic {
                        severity: Severity::Warning,
                        location: format!("{shown} (overrides)"),
                        message: format!(
                            "--road {spec} replaces the preset's [road], and with it its `right = {was}`: the right track is now {now}; add `right=…` to --road to keep a right track of its own"
                        ),
                    });
                }
                doc.insert("road", Item::Table(t));
                applied.push(format!("road={spec}"));
            }
            Err(e) => errors.push(ov_err(format!("--road {spec}: {e}"))),
        }
    }
    for s in &overrides.set {
        let Some((k, v)) = s.split_once('=') else {
            errors.push(ov_err(format!(
                "--set {s}: expected key=value, e.g. run.dt_s=0.0005"
            )));
            continue;
        };
        // Setting one of a pair of alternatives replaces the other.
        const EXCLUSIVE: [(&str, &str); 3] = [
            ("run.duration_s", "run.distance_m"),
            ("run.speed_mps", "run.speed_kmh"),
            // An ISO road's roughness: its class or its Gd(n0).
            ("road.class", "road.gd_n0_m3"),
        ];
        for (a, b) in EXCLUSIVE {
            if k.trim() == a {
                remove_path(&mut doc, b);
            } else if k.trim() == b {
                remove_path(&mut doc, a);
            }
        }
        if v.trim() == "__remove__" {
            remove_path(&mut doc, k.trim());
            continue;
        }
        if let Err(e) = names_an_element(&doc, k.trim()) {
            errors.push(ov_err(format!("--set {s}: {e}")));
            continue;
        }
        let value = parse_value(v.trim());
        if k.trim() == "road.kind" {
            if let Some(w) = change_road_kind(&mut doc, &value, s) {
                override_warnings.push(Diagnostic {
                    severity: Severity::Warning,
                    location: format!("{shown} (overrides)"),
                    message: w,
                });
            }
        }
        if let Err(e) = set_path(&mut doc, k.trim(), Item::Value(value)) {
            errors.push(ov_err(format!("--set {s}: {e}")));
        }
        set_by.push((k.trim().to_string(), "--set".to_string()));
        applied.push(s.clone());
    }
    if !errors.is_empty() {
        return Err(PresetError(errors));
    }
    let edited = doc.to_string();
    let effective = if set_by.is_empty() {
        edited.clone()
    } else {
        noted_overrides(doc, &set_by)
    };
    let map = if applied.is_empty() {
        plain
    } else {
        SourceMap::with_overrides(&shown, text, edited.clone(), &applied)
    };
    let im = toml_edit::Document::parse(edited.clone()).map_err(|e| syntax(e, &map))?;
    let mut d = Diagnostics::new(map);
    let base_dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let root = im.as_table();
    let mut top = TableReader::new(root, "", None);
    let preset = read_preset(
        &mut top, &mut d, path, &base_dir, case, case_names, effective,
    );
    top.finish(
        &mut d,
        &["preset", "vehicle", "run", "road", "outputs", "load_cases"],
    );
    if d.has_errors() {
        return Err(PresetError(d.items));
    }
    let mut p = preset.expect("no errors means a preset");
    p.warnings = override_warnings
        .into_iter()
        .chain(d.warnings().cloned())
        .collect();
    Ok(p)
}

/// The effective TOML with each overridden value's comment replaced by
/// what set it (`coefficient_nspm = 3000 # --set`): the file's comment
/// described the file's value. (Values inside inline tables keep theirs:
/// a comment cannot stand there.)
fn noted_overrides(mut doc: DocumentMut, set_by: &[(String, String)]) -> String {
    for (key, by) in set_by {
        let parts: Vec<&str> = key.split('.').map(str::trim).collect();
        let Some((last, path)) = parts.split_last() else {
            continue;
        };
        let mut table: Option<&mut toml_edit::Table> = Some(doc.as_table_mut());
        for part in path {
            table = table
                .and_then(|t| t.get_mut(part))
                .and_then(Item::as_table_mut);
        }
        if let Some(v) = table
            .and_then(|t| t.get_mut(last))
            .and_then(Item::as_value_mut)
        {
            v.decor_mut().set_suffix(format!(" # {by}"));
        }
    }
    doc.to_string()
}

/// A path as the user gave it, or relative to the current folder where it
/// is inside it (`presets/bus.toml`): what titles and messages show.
pub fn shown_path(path: &Path) -> String {
    if path.is_absolute()
        && let Ok(here) = std::env::current_dir()
        && let Ok(rel) = path.strip_prefix(&here)
        && !rel.as_os_str().is_empty()
    {
        return rel.display().to_string();
    }
    path.display().to_string()
}

/// A `--set` value: TOML when it parses (`1500`, `"rk4"`, `[0, 5]`, `true`), else a string.
pub fn parse_value(v: &str) -> Value {
    let doc = format!("x = {v}");
    match doc.parse::<DocumentMut>() {
        Ok(d) => d
            .get("x")
            .and_then(|i| i.as_value())
            .cloned()
            .map(|v| v.decorated(" ", ""))
            .unwrap_or_else(|| Value::from(v)),
        Err(_) => Value::from(v).decorated(" ", ""),
    }
}

/// `--set road.kind=NEW` on a `[road]` of another kind: the keys the new
/// kind does not have (a sine's `amplitude_m` on an ISO road) are dropped,
/// and the warning returned names them. Keys both kinds have stay.
fn change_road_kind(doc: &mut DocumentMut, value: &Value, set: &str) -> Option<String> {
    let new = value.as_str()?;
    let keys = road::top_keys(new)?;
    let road = doc.get_mut("road")?.as_table_like_mut()?;
    let old = road.get("kind").and_then(|k| k.as_str())?.to_string();
    if old == new {
        return None;
    }
    let dropped: Vec<String> = road
        .iter()
        .map(|(k, _)| k.to_string())
        .filter(|k| !keys.contains(&k.as_str()))
        .collect();
    for k in &dropped {
        road.remove(k);
    }
    (!dropped.is_empty()).then(|| {
        format!(
            "--set {set}: the {old} road's {} do not apply to the kind `{new}` and are dropped",
            dropped
                .iter()
                .map(|k| format!("`road.{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// Remove `a.b.c` from the document if present (command-line flags that
/// replace a preset key, e.g. --duration replacing run.distance_m).
fn remove_path(doc: &mut DocumentMut, key: &str) {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
    for part in &parts[..parts.len() - 1] {
        match table.get_mut(part).and_then(|i| i.as_table_like_mut()) {
            Some(t) => table = t,
            None => return,
        }
    }
    table.remove(parts[parts.len() - 1]);
}

/// A load case's values as dotted keys: quoted keys
/// (`"vehicle.bodies.sprung.mass_kg" = 3`) as written, and dotted keys or
/// sub-tables (`vehicle.bodies.sprung.mass_kg = 3`) joined into one.
fn load_case_entries(case: &dyn toml_edit::TableLike) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    fn walk(prefix: &str, t: &dyn toml_edit::TableLike, out: &mut Vec<(String, Value)>) {
        for (k, item) in t.iter() {
            let key = if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            };
            match item {
                Item::Value(v) => out.push((key, v.clone())),
                Item::Table(sub) => walk(&key, sub, out),
                _ => {}
            }
        }
    }
    walk("", case, &mut out);
    out
}

/// Whether `--set KEY=VALUE` gives a whole element of the vehicle
/// (`vehicle.dampers.NAME={…}`): it replaces the preset's element of that
/// name, or adds one.
fn replaces_an_element(key: &str, value: &toml_edit::Value) -> bool {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    matches!(
        parts[..],
        ["vehicle", "bodies" | "springs" | "dampers" | "tyres", _]
    ) && value.is_inline_table()
}

/// Set `a.b.c` in the document, creating tables as needed.
/// A `--set` key into `vehicle.bodies`, `.springs`, `.dampers` or `.tyres`
/// must name an element the preset has: a misspelt name would otherwise
/// add a new element with one value (and a puzzling error about it).
fn names_an_element(doc: &DocumentMut, key: &str) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let [
        "vehicle",
        group @ ("bodies" | "springs" | "dampers" | "tyres"),
        name,
        _,
        ..,
    ] = parts[..]
    else {
        return Ok(());
    };
    let names: Vec<&str> = doc
        .get("vehicle")
        .and_then(|v| v.get(group))
        .and_then(|g| g.as_table_like())
        .map(|g| g.iter().map(|(k, _)| k).collect())
        .unwrap_or_default();
    if names.contains(&name) {
        return Ok(());
    }
    let kind = group.trim_end_matches('s').replace("bodie", "body");
    let hint = crate::suggest::closest(name, &names)
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    Err(format!(
        "the preset has no {kind} `{name}`{hint}; its {group}: {}",
        if names.is_empty() {
            "none".to_string()
        } else {
            names
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    ))
}

pub fn set_path(doc: &mut DocumentMut, key: &str, item: Item) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{key}` is not a dotted key path"));
    }
    if item.as_value().is_some_and(|v| replaces_an_element(key, v)) {
        // `vehicle.springs.air={…}`: the element as given, none of the
        // preset's keys of it kept (its law may change: air to steel).
        remove_path(doc, key);
    }
    let mut table: &mut dyn toml_edit::TableLike = doc.as_table_mut();
    for (i, part) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            match table.get_mut(part) {
                Some(existing) if existing.is_table_like() => {
                    let hint = if key == "road" {
                        ": set its keys (`road.kind=iso`, `road.class=C`), or replace the whole table with --road iso:class=C"
                    } else {
                        ""
                    };
                    return Err(format!("`{key}` is a table, not a value{hint}"));
                }
                Some(existing) => {
                    // Keep the file's decoration (comments) around the value.
                    if let (Some(old), Item::Value(mut new)) = (existing.as_value(), item.clone()) {
                        let decor = old.decor().clone();
                        *new.decor_mut() = decor;
                        *existing = Item::Value(new);
                    } else {
                        *existing = item;
                    }
                }
                None => {
                    table.insert(part, item);
                }
            }
            return Ok(());
        }
        if table.get(part).is_none() {
            let mut t = Table::new();
            t.set_implicit(true);
            table.insert(part, Item::Table(t));
        }
        table = match table.get_mut(part).and_then(|i| i.as_table_like_mut()) {
            Some(t) => t,
            None => {
                return Err(format!(
                    "`{}` is a value, not a table",
                    parts[..=i].join(".")
                ));
            }
        };
    }
    Ok(())
}

fn read_preset(
    top: &mut TableReader<'_>,
    d: &mut Diagnostics,
    path: &Path,
    base_dir: &Path,
    load_case: Option<String>,
    load_cases: Vec<String>,
    effective_toml: String,
) -> Option<Preset> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "preset".into());
    let (mut name, mut description, mut source, mut assumed) =
        (stem, String::new(), String::new(), Vec::new());
    if let Some(mut p) = top.opt_table(d, "preset") {
        name = p.opt_str(d, "name").unwrap_or(name);
        description = p.opt_str(d, "description").unwrap_or_default();
        source = p.opt_str(d, "source").unwrap_or_default();
        p.mark_used("load_case");
        if p.has("assumed") {
            let span = p.value_span("assumed");
            match p.opt_table(d, "assumed") {
                Some(mut t) => {
                    for k in t.keys() {
                        if let Some(s) = t.opt_str(d, &k) {
                            assumed.push(format!("{k}: {s}"));
                        }
                    }
                }
                None => d.error(
                    span,
                    "`preset.assumed`: expected a table of `key = \"why\"`",
                ),
            }
        }
        p.finish(
            d,
            &["name", "description", "source", "assumed", "load_case"],
        );
    }
    if top.has("load_cases") {
        top.mark_used("load_cases");
    }

    let model = match top.opt_table(d, "vehicle") {
        Some(mut v) => vehicle::read_vehicle(&mut v, d, &name),
        None => {
            d.error(None, "the preset has no [vehicle] table");
            None
        }
    };

    let mut settings = RunSettings::default();
    let mut window_s = None;
    let mut window_span = None;
    // The extra windows, each with its span for the checks against the run.
    let mut windows_s: Vec<(f64, f64)> = Vec::new();
    let mut windows_span = None;
    let mut linearisation_speed_mps = 0.1;
    let mut distance = None;
    let mut duration = None;
    let mut seat_request: Option<(String, Option<f64>, f64, Option<std::ops::Range<usize>>)> = None;
    if let Some(mut r) = top.opt_table(d, "run") {
        let mps = r.opt_f64(d, "speed_mps", "m/s", Rule::Positive);
        let kmh = r.opt_f64(d, "speed_kmh", "km/h", Rule::Positive);
        match (mps, kmh) {
            (Some(_), Some(_)) => d.error(
                r.key_span("speed_kmh"),
                "give either `run.speed_mps` or `run.speed_kmh`, not both",
            ),
            (Some(v), None) => settings.speed_mps = v,
            (None, Some(v)) => settings.speed_mps = v / 3.6,
            _ => {}
        }
        duration = r.opt_f64(d, "duration_s", "s", Rule::Positive);
        distance = r.opt_f64(d, "distance_m", "m", Rule::Positive);
        if duration.is_some() && distance.is_some() {
            d.error(
                r.key_span("distance_m"),
                "give either `run.duration_s` or `run.distance_m`, not both",
            );
        }
        if let Some(dt) = r.opt_f64(d, "dt_s", "s", Rule::Positive) {
            settings.dt_s = dt;
        }
        let span = r.value_span("integrator");
        if let Some(s) = r.opt_str(d, "integrator") {
            match s.parse::<Integrator>() {
                Ok(i) => settings.integrator = i,
                Err(e) => d.error(span, format!("`run.integrator` = \"{s}\": {e}")),
            }
        }
        if let Some(n) = r.opt_u64(d, "output_every", Rule::Positive) {
            settings.output_every = n.max(1) as usize;
        }
        let wspan = r.value_span("window_s");
        if let Some(w) = r.opt_f64_array(d, "window_s", "s") {
            if w.len() == 2 && w[0] >= 0.0 && w[1] > w[0] {
                window_s = Some((w[0], w[1]));
                window_span = wspan;
            } else {
                d.error(
                    wspan,
                    format!("`run.window_s` = {w:?}: expected [from, to] in s with 0 <= from < to"),
                );
            }
        }
        windows_span = r.value_span("windows_s");
        if let Some(ws) = r.opt_pairs(d, "windows_s", "from, to") {
            for &(a, b) in &ws {
                if !(a >= 0.0 && b > a) {
                    d.error(
                        windows_span.clone(),
                        format!("`run.windows_s`: [{a}, {b}] is not a window: expected [from, to] in s with 0 <= from < to"),
                    );
                }
            }
            windows_s = ws;
        }
        if let Some(v) = r.opt_f64(d, "linearisation_speed_mps", "m/s", Rule::Positive) {
            linearisation_speed_mps = v;
        }
        if let Some(mut st) = r.opt_table(d, "seat") {
            let body = st.str(d, "body");
            let span = st.value_span("body");
            let x = st.opt_f64(d, "x_m", "m", Rule::Any);
            let y = st.opt_f64(d, "y_m", "m", Rule::Any).unwrap_or(0.0);
            st.finish(d, &["body", "x_m", "y_m"]);
            if let Some(b) = body {
                seat_request = Some((b, x, y, span));
            }
        }
        r.finish(
            d,
            &[
                "speed_mps",
                "speed_kmh",
                "duration_s",
                "distance_m",
                "dt_s",
                "integrator",
                "output_every",
                "window_s",
                "windows_s",
                "linearisation_speed_mps",
                "seat",
            ],
        );
    }
    settings.duration_s = match (duration, distance) {
        (Some(t), _) => t,
        (None, Some(x)) => x / settings.speed_mps,
        _ => 10.0,
    };
    if settings.dt_s >= settings.duration_s {
        d.error(
            None,
            format!(
                "run.dt_s = {:?} s is not shorter than the duration {:?} s",
                settings.dt_s, settings.duration_s
            ),
        );
    } else if settings.duration_s / settings.dt_s > MAX_STEPS as f64 {
        d.error(
            None,
            format!(
                "run.dt_s = {:?} s over {:?} s is {:.3e} steps; at most {MAX_STEPS} are allowed (a larger step, or a shorter run)",
                settings.dt_s,
                settings.duration_s,
                settings.duration_s / settings.dt_s
            ),
        );
    } else if duration.is_some() && settings.simulated_s() != settings.duration_s {
        // (A duration that follows from a distance falls between steps as a
        // rule: the drive line gives the time and distance the steps reach.)
        d.warning(
            None,
            format!(
                "run.duration_s = {:?} s is not a whole number of steps of {:?} s: the run takes {} steps, to t = {} s",
                settings.duration_s,
                settings.dt_s,
                settings.steps(),
                settings.simulated_s()
            ),
        );
    }
    let checked = window_s
        .map(|w| ("run.window_s", w, window_span.clone()))
        .into_iter()
        .chain(
            windows_s
                .iter()
                .filter(|(a, b)| *a >= 0.0 && b > a)
                .map(|&w| ("run.windows_s", w, windows_span.clone())),
        );
    for (key, (from, to), window_span) in checked {
        // The last step is at the simulated time (the duration, unless
        // that is not a whole number of steps).
        let lasts = settings.simulated_s();
        if to > lasts + 1e-9 * lasts.max(1.0) {
            d.error(
                window_span,
                format!(
                    "`{key}` = [{from}, {to}]: the run lasts {lasts} s; the window must lie within it"
                ),
            );
        } else {
            // The metrics need samples to work on (one a step, whatever
            // `output_every` stores): a window between two steps would
            // report zero forces.
            let interval = settings.dt_s;
            let last_sample = settings.steps() as f64;
            let first = ((from - 1e-12) / interval).ceil().max(0.0);
            let last = ((to + 1e-12) / interval).floor().min(last_sample);
            let held = (last - first + 1.0).max(0.0);
            if held < 2.0 {
                d.error(
                    window_span,
                    format!(
                        "`{key}` = [{from}, {to}]: it holds {held} sample(s), one every {interval:?} s; the metrics need at least two"
                    ),
                );
            }
        }
    }

    let (road, track_width) = match top.opt_table(d, "road") {
        Some(mut r) => match road::read_road(&mut r, d, base_dir, model.as_ref()) {
            Some((spec, width)) => (Some(spec), width),
            None => (None, None),
        },
        None => (Some(RoadSpec::Flat), None),
    };

    let mut outputs = Outputs::default();
    if let Some(mut o) = top.opt_table(d, "outputs") {
        outputs.csv = o.opt_str(d, "csv").map(PathBuf::from);
        outputs.json = o.opt_str(d, "json").map(PathBuf::from);
        outputs.rrd = o.opt_str(d, "rrd").map(PathBuf::from);
        o.finish(d, &["csv", "json", "rrd"]);
    }

    let model = model?;
    let seat = match seat_request {
        Some((name, x, y, span)) => match model.body_index(&name) {
            Some(i) => Some(crate::analysis::metrics::Seat {
                body: i,
                x_m: x.unwrap_or(model.bodies[i].position_m[0]),
                y_m: y,
            }),
            None => {
                let names: Vec<&str> = model.bodies.iter().map(|b| b.name.as_str()).collect();
                d.error(
                    span,
                    format!(
                        "`run.seat.body`: no body named `{name}`; bodies: {}",
                        names.join(", ")
                    ),
                );
                None
            }
        },
        None => None,
    };
    // A right track the vehicle never rolls on (a quarter car) is a
    // setting that does nothing: said, not refused.
    if let Some(RoadSpec::TwoTrack { right, .. }) = &road
        && !right.describe().is_empty()
        && !model
            .tyres
            .iter()
            .any(|t| t.side == crate::road::Side::Right)
    {
        d.warning(
            None,
            format!(
                "road: {}: no tyre of this vehicle is on the right track, so it has no effect",
                right.describe()
            ),
        );
    }
    Some(Preset {
        path: path.to_path_buf(),
        name,
        description,
        source,
        assumed,
        load_case,
        load_cases,
        model,
        road: road?,
        track_width,
        settings,
        window_s,
        windows_s,
        linearisation_speed_mps,
        seat,
        outputs,
        warnings: Vec::new(),
        effective_toml,
    })
}

/// Parse a speed: m/s, or with a unit (`40km/h`, `40 kmh`, `11 m/s`, `50mph`).
pub fn parse_speed(s: &str) -> Result<f64, String> {
    let t = s.trim().to_ascii_lowercase().replace(' ', "");
    let (num, factor) = if let Some(n) = t
        .strip_suffix("km/h")
        .or_else(|| t.strip_suffix("kmh"))
        .or_else(|| t.strip_suffix("kph"))
    {
        (n, 1.0 / 3.6)
    } else if let Some(n) = t.strip_suffix("m/s").or_else(|| t.strip_suffix("mps")) {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix("mph") {
        (n, 0.44704)
    } else {
        (t.as_str(), 1.0)
    };
    const UNITS: &str = "m/s, or with a unit: 40km/h, 11m/s, 25mph";
    match num.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v * factor),
        Ok(v) => Err(format!(
            "`{s}`: a speed must be positive and finite, not {v} ({UNITS})"
        )),
        Err(_) => {
            // A number followed by letters: the unit is the problem.
            let digits = num.trim_end_matches(|c: char| c.is_alphabetic() || c == '/');
            match digits.parse::<f64>() {
                Ok(_) if digits.len() < num.len() => Err(format!(
                    "`{s}`: unknown speed unit `{}` (m/s, km/h, mph; a bare number is m/s)",
                    &num[digits.len()..]
                )),
                _ => Err(format!("`{s}` is not a speed ({UNITS})")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse_with_units() {
        assert!((parse_speed("40km/h").unwrap() - 11.1111111).abs() < 1e-6);
        assert_eq!(parse_speed("20").unwrap(), 20.0);
        assert_eq!(parse_speed("20 m/s").unwrap(), 20.0);
        assert!(parse_speed("-3").is_err());
        assert!(parse_speed("fast").is_err());
        let unit = parse_speed("22kn").unwrap_err();
        assert!(unit.contains("unknown speed unit `kn`"), "{unit}");
        let negative = parse_speed("-3 km/h").unwrap_err();
        assert!(negative.contains("must be positive"), "{negative}");
    }

    #[test]
    fn set_path_creates_and_replaces() {
        let mut doc: DocumentMut = "[run]\ndt_s = 0.001 # step\n".parse().unwrap();
        set_path(&mut doc, "run.dt_s", Item::Value(parse_value("0.002"))).unwrap();
        set_path(&mut doc, "run.integrator", Item::Value(parse_value("bs3"))).unwrap();
        let s = doc.to_string();
        assert!(s.contains("dt_s = 0.002 # step"), "{s}");
        assert!(s.contains("integrator = \"bs3\""), "{s}");
        assert!(set_path(&mut doc, "run", Item::Value(parse_value("1"))).is_err());
    }

    #[test]
    fn a_whole_element_replaces_the_presets() {
        let mut doc: DocumentMut =
            "[vehicle.springs.air]\nbetween = [\"a\", \"b\"]\nrate_by_load = [[1, 2]]\n[run]\ndt_s = 0.001\n"
                .parse()
                .unwrap();
        let steel = r#"{between=["a","b"],stiffness_npm=5}"#;
        set_path(
            &mut doc,
            "vehicle.springs.air",
            Item::Value(parse_value(steel)),
        )
        .unwrap();
        let air = &doc["vehicle"]["springs"]["air"];
        assert_eq!(
            air.get("stiffness_npm").and_then(|v| v.as_integer()),
            Some(5)
        );
        assert!(air.get("rate_by_load").is_none(), "{doc}");
        // Only elements: a table elsewhere is not replaced by a value.
        assert!(set_path(&mut doc, "run", Item::Value(parse_value("{dt_s=1}"))).is_err());
        assert!(set_path(&mut doc, "vehicle.springs", Item::Value(parse_value("{}"))).is_err());
    }
}
