//! Running a study: every design point × seed through the [`Evaluate`]
//! function on a local rayon pool, collected by index (results never depend on
//! the number of threads), then the analysis, the desirability optimiser and
//! the direct optimiser.

use std::panic::AssertUnwindSafe;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::anova::{self, ResponseAnalysis};
use super::design::{self, Design, letter};
use super::desirability::{Desirability, composite};
use super::file::{Diagnostic, Goal, GoalKind, Study, StudyFileError};
use super::optimize::{NelderMeadOptions, nelder_mead};
use super::response::{ResponseSource, extract};
use super::{CheckPreset, Evaluate, WINDOW_KEY, WINDOWS_KEY};
use crate::solve::interrupt;

/// What the runs a study did not begin after Ctrl-C say.
pub const INTERRUPTED: &str = "not run: the study was interrupted (Ctrl-C)";

/// How to run.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Worker threads (None = rayon's default, one per core).
    pub jobs: Option<usize>,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// One run: one seed at one design point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub seed: Option<u64>,
    /// One value per response (None if the run failed, or the response).
    pub values: Vec<Option<f64>>,
    /// Why the run failed (no responses at all).
    pub error: Option<String>,
    /// Why single responses failed in a run that worked (a derived
    /// response that is not finite, say): the others are kept.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub response_errors: Vec<String>,
    /// The run was not begun, or was stopped, because of Ctrl-C: it did
    /// not fail.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
    /// What makes the run's results doubtful: the `warnings` of its `run
    /// --json` (a step above the integrator's stability limit, an energy
    /// balance that does not close, …), each at the study file's entry
    /// that set the value it is about where there is one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// Result of one design point over all seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Index of the point in the design (standard order).
    pub index: usize,
    pub label: Option<String>,
    /// Factor values in natural units.
    pub factors: Vec<f64>,
    pub runs: Vec<RunRecord>,
    /// Mean of each response over the seeds (None if the point failed).
    pub mean: Vec<Option<f64>>,
    /// Sample standard deviation over the seeds (None with one seed).
    pub std_dev: Vec<Option<f64>>,
    /// Why the point failed, with its factor values.
    pub error: Option<String>,
    /// Why single responses failed at a point that ran (their mean is None;
    /// the other responses are kept).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub response_errors: Vec<String>,
    /// The point has no result because the study was interrupted (Ctrl-C)
    /// before its runs finished, not because one failed.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
    /// Its runs' warnings (see [`RunRecord::warnings`]), each once, with
    /// the seeds that gave it when not all did (`seed 3: warning: …`).
    /// A point that ran with warnings is doubtful
    /// ([`PointResult::doubtful`]): its results are kept and analysed,
    /// and the reports mark it. (Partial results written before there
    /// were warnings have none.)
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// Factor as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FactorInfo {
    pub letter: char,
    pub name: String,
    pub key: String,
    pub low: Option<f64>,
    pub high: Option<f64>,
    pub base: Option<f64>,
    /// A categorical factor's categories at the coded −1 and +1 (`low`
    /// and `high`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub categories: Option<[toml::Value; 2]>,
}

impl FactorInfo {
    /// A categorical factor's category at the coded level `value` (None
    /// for a numeric factor).
    pub fn category(&self, value: f64) -> Option<&toml::Value> {
        self.categories
            .as_ref()
            .map(|[low, high]| if value < 0.0 { low } else { high })
    }

    /// The factor's value as reports show it: the category of a
    /// categorical factor, else the number by `number`.
    pub fn shown(&self, value: f64, number: impl Fn(f64) -> String) -> String {
        match self.category(value) {
            Some(c) => super::file::category_text(c),
            None => number(value),
        }
    }
}

/// The study's factors as reports list them.
pub fn factor_infos(study: &Study) -> Vec<FactorInfo> {
    study
        .factors
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let b = f.bounds();
            FactorInfo {
                letter: letter(i),
                name: f.name.clone(),
                key: f.key.clone(),
                low: b.map(|b| b.0),
                high: b.map(|b| b.1),
                base: f.base,
                categories: f.categories.clone(),
            }
        })
        .collect()
}

/// Response as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseInfo {
    pub name: String,
    /// The path or the expression.
    pub source: String,
    pub window_s: Option<[f64; 2]>,
    pub goal: Option<Goal>,
}

/// Analysis of one response, or why there is none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisOutcome {
    pub response: String,
    pub analysis: Option<ResponseAnalysis>,
    pub error: Option<String>,
    /// Design points left out because they failed.
    pub skipped_points: Vec<usize>,
    /// Design points in the analysis whose runs have warnings
    /// ([`PointResult::doubtful`]).
    #[serde(default)]
    pub doubtful_points: Vec<usize>,
}

/// The desirability optimiser's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesirabilityOutcome {
    pub responses: Vec<String>,
    pub functions: Vec<Desirability>,
    /// Optimum in coded units and natural units.
    pub optimum_coded: Vec<f64>,
    pub optimum: Vec<f64>,
    /// Model predictions at the optimum and their desirabilities.
    pub predicted: Vec<f64>,
    pub predicted_desirability: Vec<f64>,
    pub predicted_composite: f64,
    /// Simulated values at the optimum (mean over the seeds).
    pub simulated: Option<Vec<f64>>,
    pub simulated_desirability: Option<Vec<f64>>,
    pub simulated_composite: Option<f64>,
    pub simulation_error: Option<String>,
    pub grid_points: usize,
    /// Factors in none of the responses' reduced models: their value does
    /// not change the prediction, and the optimum's is one of many.
    #[serde(default)]
    pub free_factors: Vec<String>,
}

/// The direct optimiser's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectOutcome {
    pub objective: String,
    pub goal: GoalKind,
    pub variables: Vec<String>,
    pub bounds: Vec<(f64, f64)>,
    pub start: Vec<f64>,
    pub optimum: Vec<f64>,
    /// Objective at the optimum (mean over the seeds).
    pub value: f64,
    /// Every response at the optimum.
    pub responses_at_optimum: Vec<Option<f64>>,
    pub evaluations: usize,
    pub iterations: usize,
    pub converged: bool,
    /// Trial points met again (on a bound, say), answered without a run.
    #[serde(default)]
    pub reused: usize,
    /// The design point the search started from (the design's best, when
    /// the study gives no `start`), by index in the design.
    #[serde(default)]
    pub start_point: Option<usize>,
    /// Every evaluation: variables, objective, every response, warnings.
    pub path: Vec<DirectEvaluation>,
}

/// One evaluation of the direct optimiser: a simulation (the mean over the
/// seeds) at `x`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectEvaluation {
    /// The optimiser's variables.
    pub x: Vec<f64>,
    /// The objective (None when the evaluation failed).
    pub f: Option<f64>,
    pub error: Option<String>,
    /// Every response, in the study's order (the objective among them;
    /// all None when the evaluation failed).
    #[serde(default)]
    pub responses: Vec<Option<f64>>,
    /// The runs' warnings, as a design point's ([`PointResult::warnings`]).
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// Everything a study produced; [`StudyReport::to_json`] gives its JSON.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyReport {
    pub study_file: String,
    pub study_hash: String,
    pub preset: String,
    pub factors: Vec<FactorInfo>,
    pub responses: Vec<ResponseInfo>,
    pub seeds: Vec<Option<u64>>,
    pub design: Option<Design>,
    pub points: Vec<PointResult>,
    /// Indices of failed points.
    pub failed_points: Vec<usize>,
    /// Indices of the points that ran with warnings
    /// ([`PointResult::doubtful`]): kept in the analysis.
    pub doubtful_points: Vec<usize>,
    /// Indices of the points without a result because the study was
    /// interrupted (Ctrl-C) before they finished.
    pub interrupted_points: Vec<usize>,
    pub analyses: Vec<AnalysisOutcome>,
    pub desirability: Option<DesirabilityOutcome>,
    pub optimize: Option<DirectOutcome>,
    pub notes: Vec<String>,
}

impl StudyReport {
    /// The report as `study --json` writes it. The points of the design
    /// space in natural units (each point's `factors`, `design.points`,
    /// `desirability.optimum`) give a categorical factor's level as its
    /// category (`"laden"`, `true`), the numeric factors as numbers; the
    /// coded ones (`design.coded`, `desirability.optimum_coded`) stay −1/+1.
    /// The direct optimiser's variables are numeric (the study file refuses
    /// a categorical one). Infinite and NaN values are written as `null`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut json = serde_json::to_value(self).expect("a report is plain data");
        let factors = &self.factors;
        let name = |point: &mut serde_json::Value| {
            for (value, f) in point.as_array_mut().into_iter().flatten().zip(factors) {
                if let Some(c) = value.as_f64().and_then(|v| f.category(v)) {
                    *value = serde_json::to_value(c).expect("a category is a string or a bool");
                }
            }
        };
        let points = json.pointer_mut("/points").and_then(|p| p.as_array_mut());
        for p in points.into_iter().flatten() {
            if let Some(f) = p.get_mut("factors") {
                name(f);
            }
        }
        let design = json
            .pointer_mut("/design/points")
            .and_then(|p| p.as_array_mut());
        for p in design.into_iter().flatten() {
            name(p);
        }
        if let Some(optimum) = json.pointer_mut("/desirability/optimum") {
            name(optimum);
        }
        json
    }
}

/// The design of a study (None without `[design]`).
pub fn study_design(study: &Study) -> Result<Option<Design>, String> {
    match &study.design {
        None => Ok(None),
        Some(spec) => design::generate(spec, &study.factors, study.analysis.max_order).map(Some),
    }
}

/// Runs a whole study (all points, analysis, optimisers).
pub fn run_study(
    study: &Study,
    eval: &Evaluate,
    options: RunOptions,
) -> anyhow::Result<StudyReport> {
    let design = study_design(study).map_err(anyhow::Error::msg)?;
    let indices: Vec<usize> = (0..design.as_ref().map(|d| d.points.len()).unwrap_or(0)).collect();
    let points = match &design {
        Some(d) => run_points(study, d, &indices, eval, options)?,
        None => vec![],
    };
    finish(study, design, points, eval, options)
}

/// Checks once, before any run, what every run needs, through `check` (which
/// loads the preset, no simulation): that the base preset loads, alone, with
/// the `[fixed]` overrides and with the first seed; that it accepts every
/// factor's key (set to the factor's base value or first level); and every
/// response window. Each problem is reported at its place in the study file.
///
/// A factor whose key the preset file already has is accepted: if it
/// rejects a value, only the points with that value fail.
pub fn preflight(study: &Study, check: &CheckPreset) -> Result<(), StudyFileError> {
    let pos = &study.positions;
    let preset = &study.preset;
    let seed = study.seeds.first().copied().flatten();
    let problem = |(line, column): (usize, usize), what: String, e: anyhow::Error| Diagnostic {
        line,
        column,
        message: format!(
            "{what}:\n{}",
            indent(&at_study_entries(study, &format!("{e:#}")))
        ),
    };
    let fail = |d: Diagnostic| study.error(vec![d]);
    // What every run needs: nothing else can be checked without it.
    if let Err(e) = check(preset, &[], None) {
        let what = format!("the base preset {} does not load", preset.display());
        return Err(fail(problem(pos.preset, what, e)));
    }
    if !study.fixed.is_empty()
        && let Err(e) = check(preset, &study.fixed, None)
    {
        let at = pos.fixed.unwrap_or(pos.preset);
        let what = "the preset does not accept the `[fixed]` overrides".to_string();
        return Err(fail(problem(at, what, e)));
    }
    if seed.is_some()
        && let Err(e) = check(preset, &study.fixed, seed)
    {
        let at = pos.seeds.unwrap_or(pos.preset);
        let what =
            "the preset does not take a road seed (`seeds` and `repeats` need a random road)"
                .to_string();
        return Err(fail(problem(at, what, e)));
    }
    let mut diagnostics = Vec::new();
    // Factors already reported: one problem each.
    let mut refused = std::collections::BTreeSet::new();
    let mut preset_doc = None;
    for (i, f) in study.factors.iter().enumerate() {
        let first = f.levels.as_ref().and_then(|l| l.first().copied());
        let Some(v) = f.base.or(first).or(f.low) else {
            continue;
        };
        let mut ov = study.fixed.clone();
        ov.push((f.key.clone(), f.preset_value(v)));
        let v = f.shown(v).unwrap_or_else(|| v.to_string());
        if let Err(e) = check(preset, &ov, seed) {
            let doc = preset_doc.get_or_insert_with(|| super::file::read_preset(preset).ok());
            if doc
                .as_ref()
                .is_some_and(|d| super::file::read_dotted(d, &f.key).is_some())
            {
                continue;
            }
            let at = pos.factor_keys.get(i).copied().unwrap_or((1, 1));
            let what = format!(
                "factor `{}`: the preset does not accept `{} = {v}`",
                f.name, f.key
            );
            diagnostics.push(problem(at, what, e));
            refused.insert(i);
        }
    }
    // Each factor's extreme levels, the others as the preset has them: a
    // level the preset refuses for its own sake (a negative mass) would
    // fail every point that uses it. Only errors located at the factor's
    // own override count; what fails only in combination is left to the
    // runs.
    //
    // The first of factor `f`'s extreme levels (levels, low/high, or a
    // one-at-a-time design's base × scale) at which the preset, given
    // `base` and that level, refuses the override `own` names.
    let refused_level =
        |f: &super::file::Factor, base: &[(String, toml_edit::Value)], own: &str| {
            f.values().into_iter().flatten().find_map(|v| {
                let mut ov = base.to_vec();
                ov.push((f.key.clone(), f.preset_value(v)));
                match check(preset, &ov, seed) {
                    Err(e) if format!("{e:#}").contains(own) => Some((v, e)),
                    _ => None,
                }
            })
        };
    for (i, f) in study.factors.iter().enumerate() {
        if refused.contains(&i) {
            continue;
        }
        let own = format!("(override {}=", f.key);
        if let Some((v, e)) = refused_level(f, &study.fixed, &own) {
            let v = f.shown(v).unwrap_or_else(|| v.to_string());
            let at = pos.factor_values.get(i).copied().unwrap_or((1, 1));
            let what = format!(
                "factor `{}`: the preset refuses the level `{} = {v}` (the points at it would all fail)",
                f.name, f.key
            );
            diagnostics.push(problem(at, what, e));
        }
    }
    let mut windows: Vec<[u64; 2]> = Vec::new();
    for (k, r) in study.responses.iter().enumerate() {
        let ResponseSource::Path {
            window: Some([a, b]),
            ..
        } = &r.source
        else {
            continue;
        };
        if windows.contains(&[a.to_bits(), b.to_bits()]) {
            continue;
        }
        windows.push([a.to_bits(), b.to_bits()]);
        let mut ov = study.fixed.clone();
        ov.push((
            WINDOW_KEY.to_string(),
            toml_edit::Value::Array(toml_edit::Array::from_iter([*a, *b])),
        ));
        let at = pos.responses.get(k).copied().unwrap_or((1, 1));
        if let Err(e) = check(preset, &ov, seed) {
            let what = format!(
                "response `{}`: the preset does not accept `window = [{a}, {b}]`",
                r.name
            );
            diagnostics.push(problem(at, what, e));
            continue;
        }
        // A factor's extreme level that leaves the window outside the run
        // (a shorter run, say) fails every point at that level.
        let own = format!("(override {WINDOW_KEY}=");
        let first = study.factors.iter().enumerate().find_map(|(i, f)| {
            let refused_here = (!refused.contains(&i)).then(|| refused_level(f, &ov, &own));
            refused_here.flatten().map(|(v, e)| (f, v, e))
        });
        if let Some((f, v, e)) = first {
            let v = f.shown(v).unwrap_or_else(|| short_number(v));
            let what = format!(
                "response `{}`: its window [{a}, {b}] s does not fit the run at factor `{}` = {v} (the points at that level would all fail)",
                r.name, f.name
            );
            diagnostics.push(problem(at, what, e));
        }
    }
    if diagnostics.is_empty() {
        Ok(())
    } else {
        Err(study.error(diagnostics))
    }
}

/// How long the check of the response paths simulates, s: long enough
/// for a run's JSON (every member is there after a few steps), short
/// enough to cost nothing beside the study.
const PATH_CHECK_S: f64 = 0.05;

/// Checks once, before any design point runs, that the run's JSON has
/// every response's path: the base preset with the `[fixed]` overrides
/// and the first seed, simulated for [`PATH_CHECK_S`] through `eval`, and
/// each path looked up in it (a windowed response's too: a window's part
/// of the JSON has the same members). Every path it lacks is reported at
/// its response, with the member it likely meant. A check run that fails
/// (a step longer than the check, say) leaves the paths to the first
/// point, which checks them as well.
pub fn check_paths(study: &Study, eval: &Evaluate) -> Result<(), StudyFileError> {
    if !study
        .responses
        .iter()
        .any(|r| matches!(r.source, ResponseSource::Path { .. }))
    {
        return Ok(());
    }
    let mut overrides = study.fixed.clone();
    overrides.push((
        "run.duration_s".to_string(),
        toml_edit::Value::from(PATH_CHECK_S),
    ));
    // The preset's own metric windows would lie past the check's end.
    let check_window = toml_edit::Value::Array(toml_edit::Array::from_iter([0.0, PATH_CHECK_S]));
    overrides.push(("run.window_s".to_string(), check_window));
    overrides.push((
        WINDOWS_KEY.to_string(),
        toml_edit::Value::Array(toml_edit::Array::new()),
    ));
    let seed = study.seeds.first().copied().flatten();
    let Ok(json) = eval(&study.preset, &overrides, seed) else {
        return Ok(());
    };
    let bad_paths: Vec<(usize, String)> = study
        .responses
        .iter()
        .enumerate()
        .filter_map(|(k, r)| match &r.source {
            ResponseSource::Path {
                path, aggregate, ..
            } => match extract(path, *aggregate, &json) {
                Err(e) if e.missing => Some((k, format!("response `{}`: {e}", r.name))),
                _ => None,
            },
            _ => None,
        })
        .collect();
    if bad_paths.is_empty() {
        return Ok(());
    }
    let e = RunError {
        message: String::new(),
        bad_paths,
        interrupted: false,
    };
    Err(bad_path_error(
        study,
        &e,
        &format!("a {PATH_CHECK_S} s check run of the base preset, before any design point"),
    ))
}

/// A preset's message with each problem at one of the study's own
/// overrides (a factor, `[fixed]`, the seed, a response's window) put at
/// the study file's entry that set it, `file:line:column: error:` as the
/// study's other problems: `doe.toml:24:1: error: factor `k_s` (level
/// -16000): …`, `doe.toml:30:1: error: response `late` (window [8, 10] s):
/// the run lasts 5 s; …`. The preset
/// writes such a problem at the override (`p.toml (override k=v): error:
/// …`, or `p.toml (overrides): error: --set k=v: …` when the key cannot be
/// set), as for the command line's `--set`, which a study's user never typed.
pub fn at_study_entries(study: &Study, message: &str) -> String {
    let pos = &study.positions;
    let file = study.file.display();
    let place = |at: Option<(usize, usize)>| match at {
        Some((line, column)) => format!("{file}:{line}:{column}"),
        None => file.to_string(),
    };
    enum Sets<'a> {
        Factor(&'a str),
        Fixed,
        Seed,
    }
    let what = |sets: &Sets, value: &str| match sets {
        Sets::Factor(name) => format!("factor `{name}` (level {})", level_text(value)),
        Sets::Fixed => "`[fixed]`".to_string(),
        Sets::Seed => format!("seed {value}"),
    };
    // (key, where the study file sets it, what sets it)
    let mut entries: Vec<(&str, String, Sets)> = Vec::new();
    for (i, f) in study.factors.iter().enumerate() {
        let at = place(pos.factor_keys.get(i).copied());
        entries.push((f.key.trim(), at, Sets::Factor(&f.name)));
    }
    for (i, (k, _)) in study.fixed.iter().enumerate() {
        let at = pos.fixed_keys.get(i).copied().or(pos.fixed);
        entries.push((k.trim(), place(at), Sets::Fixed));
    }
    entries.push((super::SEED_KEY, place(pos.seeds), Sets::Seed));
    // The responses' windows reach a run through one override of them all
    // (`run.windows_s`), the preflight's checks through `run.window_s`; the
    // preset's message names the window it refuses.
    let windowed: Vec<(&str, [f64; 2], String)> = study
        .responses
        .iter()
        .enumerate()
        .filter_map(|(k, r)| match &r.source {
            ResponseSource::Path {
                window: Some(w), ..
            } => Some((r.name.as_str(), *w, place(pos.responses.get(k).copied()))),
            _ => None,
        })
        .collect();
    let on_window = |body: &str, indent: &str| -> Option<String> {
        let (key, rest) = [WINDOWS_KEY, WINDOW_KEY].iter().find_map(|key| {
            let set_at = format!(" (override {key}=");
            let i = body.find(&set_at)?;
            Some((*key, &body[i + set_at.len()..]))
        })?;
        let (_, after) = rest.split_once("): ")?;
        let (severity, msg) = ["error: ", "warning: "]
            .iter()
            .find_map(|sev| Some((*sev, after.strip_prefix(sev)?)))?;
        // The first response of the window the message names (the preflight
        // checks each window once, at that response).
        let (name, [a, b], at) = windowed
            .iter()
            .find(|(_, [a, b], _)| msg.contains(&format!("[{a}, {b}]")))?;
        // The key is the study's, not the user's: the window says it.
        let msg = msg
            .strip_prefix(&format!("`{key}` = [{a}, {b}]: "))
            .unwrap_or(msg);
        Some(format!(
            "{indent}{at}: {severity}response `{name}` (window [{a}, {b}] s): {msg}"
        ))
    };
    let on_line = |line: &str| -> Option<String> {
        let body = line.trim_start();
        let indent = &line[..line.len() - body.len()];
        if let Some(l) = on_window(body, indent) {
            return Some(l);
        }
        for (key, at, sets) in &entries {
            // A value the preset refuses: `<preset> (override <key>=<value>): <severity>: …`
            let set_at = format!(" (override {key}=");
            if let Some(i) = body.find(&set_at) {
                let rest = &body[i + set_at.len()..];
                if let Some((value, after)) = rest.split_once("): ") {
                    for severity in ["error: ", "warning: "] {
                        if let Some(msg) = after.strip_prefix(severity) {
                            return Some(format!(
                                "{indent}{at}: {severity}{}: {msg}",
                                what(sets, value)
                            ));
                        }
                    }
                }
            }
            // A key it cannot set: `<preset> (overrides): error: --set <key>=<value>: …`
            let set = format!(" (overrides): error: --set {key}=");
            if let Some(i) = body.find(&set)
                && let Some((value, msg)) = body[i + set.len()..].split_once(": ")
            {
                return Some(format!(
                    "{indent}{at}: error: {}: `{key}`: {msg}",
                    what(sets, value)
                ));
            }
        }
        None
    };
    message
        .lines()
        .map(|l| on_line(l).unwrap_or_else(|| l.to_string()))
        .collect::<Vec<_>>()
        .join("\n")
}

/// An override's value as a level: a number to 6 significant digits, a
/// category without its quotes.
fn level_text(value: &str) -> String {
    let v = value.trim();
    match v.parse::<f64>() {
        Ok(x) => short_number(x),
        Err(_) => v
            .strip_prefix('"')
            .and_then(|s| s.strip_suffix('"'))
            .unwrap_or(v)
            .to_string(),
    }
}

/// Every line of `text` indented by four spaces.
fn indent(text: &str) -> String {
    text.lines()
        .map(|l| format!("    {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn pool(options: RunOptions) -> anyhow::Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = options.jobs {
        b = b.num_threads(j.max(1));
    }
    b.build().map_err(|e| {
        anyhow::anyhow!(
            "cannot start {} worker threads: {e}",
            options.jobs.unwrap_or(0)
        )
    })
}

/// `v` to 6 significant digits, for words (`21886.6`, not `21886.566095976334`).
fn short_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return v.to_string();
    }
    // Powers of ten held exactly: divide by 10^k, not multiply by 10^-k.
    let e = 5 - v.abs().log10().floor() as i32;
    let p = 10f64.powi(e.abs());
    let r = if e >= 0 {
        (v * p).round() / p
    } else {
        (v / p).round() * p
    };
    r.to_string()
}

/// `k_s = 16000, c_s = 1000` (numbers to 6 significant digits: a Latin
/// hypercube's `21886.566095976334` reads `21886.6`).
pub fn describe_point(study: &Study, values: &[f64]) -> String {
    study
        .factors
        .iter()
        .zip(values)
        .map(|(f, v)| {
            format!(
                "{} = {}",
                f.name,
                f.shown(*v).unwrap_or_else(|| short_number(*v))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs the design points `indices` (each with every seed) in parallel.
pub fn run_points(
    study: &Study,
    design: &Design,
    indices: &[usize],
    eval: &Evaluate,
    options: RunOptions,
) -> anyhow::Result<Vec<PointResult>> {
    let pool = pool(options)?;
    let nseeds = study.seeds.len();
    let tasks: Vec<(usize, usize)> = indices
        .iter()
        .flat_map(|&i| (0..nseeds).map(move |s| (i, s)))
        .collect();
    let bar = if options.progress {
        let b =
            ProgressBar::with_draw_target(Some(tasks.len() as u64), ProgressDrawTarget::stderr());
        if let Ok(style) =
            ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed} (eta {eta})")
        {
            b.set_style(style);
        }
        b
    } else {
        ProgressBar::hidden()
    };
    // A response path the run's JSON lacks fails every run: stop at the first.
    let stop = AtomicBool::new(false);
    // (task, point, error) of the first task, in order, that showed it.
    let bad_path: Mutex<Option<(usize, usize, RunError)>> = Mutex::new(None);
    let runs: Vec<RunRecord> = pool.install(|| {
        tasks
            .par_iter()
            .enumerate()
            .map(|(t, &(i, s))| {
                let seed = study.seeds[s];
                if stop.load(Ordering::Relaxed) {
                    return RunRecord::failed(seed, study, "not run".into(), false);
                }
                // Ctrl-C (`roadrig study`): the runs not begun are not begun.
                if interrupt::requested() {
                    return RunRecord::failed(seed, study, INTERRUPTED.into(), true);
                }
                let overrides = factor_overrides(study, &design.points[i], None);
                let purpose = format!("#{i} {}", describe_point(study, &design.points[i]));
                let r = match evaluate_responses(study, eval, &overrides, seed, &purpose) {
                    Ok(RunResponses { values, warnings }) => RunRecord {
                        seed,
                        response_errors: values
                            .iter()
                            .filter_map(|v| v.as_ref().err().cloned())
                            .collect(),
                        values: values.into_iter().map(Result::ok).collect(),
                        error: None,
                        interrupted: false,
                        warnings,
                    },
                    Err(e) => {
                        if !e.bad_paths.is_empty() {
                            stop.store(true, Ordering::Relaxed);
                            if let Ok(mut first) = bad_path.lock()
                                && first.as_ref().is_none_or(|(u, _, _)| t < *u)
                            {
                                *first = Some((t, i, e.clone()));
                            }
                        }
                        RunRecord::failed(seed, study, e.message, e.interrupted)
                    }
                };
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    if let Some((_, point, e)) = bad_path.into_inner().ok().flatten() {
        return Err(bad_path_error(study, &e, &format!("point {point}")).into());
    }
    let mut out = Vec::with_capacity(indices.len());
    for (j, &i) in indices.iter().enumerate() {
        let runs = runs[j * nseeds..(j + 1) * nseeds].to_vec();
        out.push(point_result(study, design, i, runs));
    }
    Ok(out)
}

impl PointResult {
    /// The point has no result because a run failed (not because Ctrl-C
    /// stopped the study before it finished).
    pub fn failed(&self) -> bool {
        self.error.is_some() && !self.interrupted
    }

    /// The point ran, and its runs have warnings: its results are
    /// doubtful (they are kept, and the analysis includes them).
    pub fn doubtful(&self) -> bool {
        self.error.is_none() && !self.warnings.is_empty()
    }

    /// Why the point, or some of its responses, failed: the error column
    /// of the tables.
    pub fn problem(&self) -> Option<String> {
        match (&self.error, self.response_errors.is_empty()) {
            (Some(e), _) => Some(e.clone()),
            (None, false) => Some(self.response_errors.join("; ")),
            (None, true) => None,
        }
    }
}

impl RunRecord {
    /// A run that gave no responses: `interrupted` when Ctrl-C kept it
    /// from beginning or stopped it (it did not fail).
    fn failed(seed: Option<u64>, study: &Study, why: String, interrupted: bool) -> Self {
        RunRecord {
            seed,
            values: vec![None; study.responses.len()],
            error: Some(why),
            response_errors: Vec::new(),
            interrupted,
            warnings: Vec::new(),
        }
    }
}

/// The warnings of the runs of one point (each run's seed and warnings),
/// each once, in order: with the seeds that gave it (`seed 3: …`, `seeds
/// 3, 4: …`) when some of the runs did not.
fn merge_warnings(runs: &[(Option<u64>, &[String])]) -> Vec<String> {
    let mut distinct: Vec<(&str, Vec<Option<u64>>)> = Vec::new();
    for (seed, warnings) in runs {
        for w in warnings.iter() {
            match distinct.iter_mut().find(|(text, _)| text == w) {
                Some((_, seeds)) if !seeds.contains(seed) => seeds.push(*seed),
                Some(_) => {}
                None => distinct.push((w.as_str(), vec![*seed])),
            }
        }
    }
    distinct
        .into_iter()
        .map(|(text, seeds)| {
            let named: Vec<String> = seeds.iter().flatten().map(u64::to_string).collect();
            if seeds.len() == runs.len() || named.is_empty() {
                text.to_string()
            } else if named.len() == 1 {
                format!("seed {}: {text}", named[0])
            } else {
                format!("seeds {}: {text}", named.join(", "))
            }
        })
        .collect()
}

fn point_result(study: &Study, design: &Design, index: usize, runs: Vec<RunRecord>) -> PointResult {
    let values = design.points[index].clone();
    let failed: Vec<String> = runs
        .iter()
        .filter_map(|r| {
            r.error.as_ref().map(|e| match r.seed {
                Some(s) => format!("seed {s}: {e}"),
                None => e.clone(),
            })
        })
        .collect();
    let error = (!failed.is_empty()).then(|| {
        format!(
            "point {index} ({}): {}",
            describe_point(study, &values),
            failed.join("; ")
        )
    });
    let nr = study.responses.len();
    let (mean, std_dev) = if error.is_some() {
        (vec![None; nr], vec![None; nr])
    } else {
        let mut mean = Vec::with_capacity(nr);
        let mut sd = Vec::with_capacity(nr);
        for k in 0..nr {
            // A response some seed could not give has no mean.
            let v: Option<Vec<f64>> = runs.iter().map(|r| r.values[k]).collect();
            let (m, s) = v.map_or((None, None), |v| mean_sd(&v));
            mean.push(m);
            sd.push(s);
        }
        (mean, sd)
    };
    let response_errors = runs
        .iter()
        .flat_map(|r| {
            r.response_errors.iter().map(move |e| match r.seed {
                Some(s) => format!("seed {s}: {e}"),
                None => e.clone(),
            })
        })
        .collect();
    let interrupted = error.is_some()
        && runs
            .iter()
            .filter(|r| r.error.is_some())
            .all(|r| r.interrupted);
    let warnings = merge_warnings(
        &runs
            .iter()
            .map(|r| (r.seed, r.warnings.as_slice()))
            .collect::<Vec<_>>(),
    );
    PointResult {
        index,
        label: design.labels.get(index).cloned(),
        factors: values,
        runs,
        mean,
        std_dev,
        error,
        response_errors,
        interrupted,
        warnings,
    }
}

fn mean_sd(v: &[f64]) -> (Option<f64>, Option<f64>) {
    if v.is_empty() {
        return (None, None);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let s = (v.len() > 1)
        .then(|| (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt());
    (Some(m), s)
}

/// The study's `[fixed]` overrides, then the factors (all of them, or only
/// `only`) set to `values`.
pub fn factor_overrides(
    study: &Study,
    values: &[f64],
    only: Option<&[usize]>,
) -> Vec<(String, toml_edit::Value)> {
    let mut out = study.fixed.clone();
    out.extend(match only {
        None => study
            .factors
            .iter()
            .zip(values)
            .map(|(f, v)| (f.key.clone(), f.preset_value(*v)))
            .collect::<Vec<_>>(),
        Some(idx) => idx
            .iter()
            .zip(values)
            .map(|(&i, v)| {
                let f = &study.factors[i];
                (f.key.clone(), f.preset_value(*v))
            })
            .collect::<Vec<_>>(),
    });
    out
}

/// Why a run gave no responses.
#[derive(Debug, Clone, PartialEq)]
pub struct RunError {
    pub message: String,
    /// The path responses the run's JSON has nothing at (no such member
    /// or element), each with its message: the same in every run, so the
    /// study stops, naming them all.
    pub bad_paths: Vec<(usize, String)>,
    /// The run was stopped by Ctrl-C (it did not fail).
    pub interrupted: bool,
}

impl From<String> for RunError {
    fn from(message: String) -> Self {
        RunError {
            message,
            bad_paths: Vec::new(),
            interrupted: false,
        }
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The error of a study stopped by response paths its runs do not have,
/// each at its response's place in the study file; `run` says which run
/// showed them.
fn bad_path_error(study: &Study, e: &RunError, run: &str) -> StudyFileError {
    let diagnostics = e
        .bad_paths
        .iter()
        .map(|(k, message)| {
            let (line, column) = study.positions.responses.get(*k).copied().unwrap_or((1, 1));
            Diagnostic {
                line,
                column,
                message: format!(
                    "{message} (in the result of {run}: every run would fail the same way, so the study stopped)"
                ),
            }
        })
        .collect();
    study.error(diagnostics)
}

thread_local! {
    /// What the simulation this thread runs is for: [`run_purpose`].
    static PURPOSE: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// What the study's simulation in progress on this thread is for, in
/// words: `#3 k_s = 16000, c_s = 1000`, `optimum check k_s = …`,
/// `optimiser step 5 c_s = …`, with ` (seed 7)` where the study has seeds.
/// Empty outside a study's run. A study's recording names its runs so.
pub fn run_purpose() -> String {
    PURPOSE.with(|p| p.borrow().clone())
}

fn call(
    eval: &Evaluate,
    study: &Study,
    overrides: &[(String, toml_edit::Value)],
    seed: Option<u64>,
    purpose: &str,
) -> Result<serde_json::Value, RunError> {
    let with_seed = match seed {
        Some(s) => format!("{purpose} (seed {s})"),
        None => purpose.to_string(),
    };
    PURPOSE.with(|p| *p.borrow_mut() = with_seed);
    let result =
        std::panic::catch_unwind(AssertUnwindSafe(|| eval(&study.preset, overrides, seed)));
    PURPOSE.with(|p| p.borrow_mut().clear());
    match result {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(RunError {
            message: at_study_entries(study, &format!("{e:#}")),
            bad_paths: Vec::new(),
            interrupted: interrupt::stopped(&e),
        }),
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(format!("the simulation panicked: {msg}").into())
        }
    }
}

/// Evaluates every response for one set of overrides and one seed: one
/// simulation, whose JSON holds the whole run and each distinct response
/// window (`windows`, through [`WINDOWS_KEY`]), then the expressions.
/// The responses of one run: an error if the run gave none (it failed, or
/// its JSON lacks a path), else each response's value or why it failed
/// (a derived response that is not finite), and the run's warnings.
pub fn evaluate_responses(
    study: &Study,
    eval: &Evaluate,
    overrides: &[(String, toml_edit::Value)],
    seed: Option<u64>,
    purpose: &str,
) -> Result<RunResponses, RunError> {
    let n = study.responses.len();
    let mut values: Vec<Option<f64>> = vec![None; n];
    // Distinct windows in order of first appearance.
    let bits = |w: &[f64; 2]| w.map(f64::to_bits);
    let mut windows: Vec<[f64; 2]> = Vec::new();
    for r in &study.responses {
        if let ResponseSource::Path {
            window: Some(w), ..
        } = &r.source
            && !windows.iter().any(|x| bits(x) == bits(w))
        {
            windows.push(*w);
        }
    }
    let mut ov = overrides.to_vec();
    if !windows.is_empty() {
        let pairs = windows
            .iter()
            .map(|w| toml_edit::Value::Array(toml_edit::Array::from_iter(*w)));
        ov.push((
            WINDOWS_KEY.to_string(),
            toml_edit::Value::Array(toml_edit::Array::from_iter(pairs)),
        ));
    }
    let json = call(eval, study, &ov, seed, purpose)?;
    let warnings = run_warnings(study, &json);
    // Each window's numbers over the run's own, once per window (the
    // members that do not depend on the window, `static_equilibrium` say,
    // stay).
    let mut views: Vec<serde_json::Value> = Vec::with_capacity(windows.len());
    for (i, w) in windows.iter().enumerate() {
        let Some(serde_json::Value::Object(part)) = json.get("windows").and_then(|ws| ws.get(i))
        else {
            return Err(format!(
                "the run's JSON has no `windows.{i}` for the window [{}, {}] s",
                w[0], w[1]
            )
            .into());
        };
        let mut merged = json.clone();
        if let serde_json::Value::Object(m) = &mut merged {
            for (key, v) in part {
                m.insert(key.clone(), v.clone());
            }
        }
        views.push(merged);
    }
    let mut missing = Vec::new();
    for (k, r) in study.responses.iter().enumerate() {
        let ResponseSource::Path {
            path,
            aggregate,
            window,
        } = &r.source
        else {
            continue;
        };
        let view = match window {
            None => &json,
            Some(w) => &views[windows.iter().position(|x| bits(x) == bits(w)).unwrap_or(0)],
        };
        match extract(path, *aggregate, view) {
            Ok(v) => values[k] = Some(v),
            // Every path the JSON lacks, not only the first.
            Err(e) if e.missing => missing.push((k, format!("response `{}`: {e}", r.name))),
            Err(e) => return Err(format!("response `{}`: {e}", r.name).into()),
        }
    }
    if !missing.is_empty() {
        return Err(RunError {
            message: missing
                .iter()
                .map(|(_, m)| m.as_str())
                .collect::<Vec<_>>()
                .join("\n"),
            bad_paths: missing,
            interrupted: false,
        });
    }
    let mut failed: Vec<Option<String>> = vec![None; n];
    for &k in &study.eval_order {
        if let ResponseSource::Expr(e) = &study.responses[k].source {
            let name = &study.responses[k].name;
            // A response it uses that failed fails it too, saying which.
            let broken = e
                .names()
                .into_iter()
                .find_map(|used| study.response_index(&used).filter(|&j| failed[j].is_some()));
            let v = match broken {
                Some(j) => Err(format!(
                    "response `{name}`: it uses `{}`, which failed",
                    study.responses[j].name
                )),
                None => {
                    let lookup = |used: &str| study.response_index(used).and_then(|j| values[j]);
                    e.eval(&lookup)
                        .map_err(|err| format!("response `{name}`: {err}"))
                        .and_then(|v| {
                            v.is_finite().then_some(v).ok_or_else(|| {
                                format!("response `{name}` = {e} is not finite ({v})")
                            })
                        })
                }
            };
            match v {
                Ok(v) => values[k] = Some(v),
                Err(why) => failed[k] = Some(why),
            }
        }
    }
    let values = values
        .into_iter()
        .zip(failed)
        .enumerate()
        .map(|(k, (v, why))| match (v, why) {
            (Some(v), _) => Ok(v),
            (None, Some(why)) => Err(why),
            (None, None) => Err(format!(
                "response `{}` was not computed",
                study.responses[k].name
            )),
        })
        .collect();
    Ok(RunResponses { values, warnings })
}

/// What one run gave a study.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResponses {
    /// Each response's value, or why it failed.
    pub values: Vec<Result<f64, String>>,
    /// The run's warnings ([`RunRecord::warnings`]).
    pub warnings: Vec<String>,
}

/// The `warnings` of a run's JSON, each problem at one of the study's own
/// overrides put at the study file's entry that set it
/// ([`at_study_entries`]).
fn run_warnings(study: &Study, json: &serde_json::Value) -> Vec<String> {
    json.get("warnings")
        .and_then(serde_json::Value::as_array)
        .into_iter()
        .flatten()
        .filter_map(serde_json::Value::as_str)
        .map(|w| at_study_entries(study, &with_shown_preset(study, w)))
        .collect()
}

/// `message` with the base preset's absolute path (the study resolves it
/// so) as the user would write it: relative to the current folder where
/// the preset is inside it.
fn with_shown_preset(study: &Study, message: &str) -> String {
    let absolute = study.preset.display().to_string();
    let shown = crate::preset::shown_path(&study.preset);
    if shown == absolute {
        message.to_string()
    } else {
        message.replace(&absolute, &shown)
    }
}

/// Every response's value and the warnings, of a run or over the seeds.
type Values = (Vec<f64>, Vec<String>);

/// Every response of a run, or the first that failed as the run's error
/// (what the optimisers, which need them all, take), with its warnings.
fn all_responses(run: RunResponses) -> Result<Values, RunError> {
    let values = run
        .values
        .into_iter()
        .map(|v| v.map_err(RunError::from))
        .collect::<Result<_, _>>()?;
    Ok((values, run.warnings))
}

/// Mean of every response over the study's seeds at one set of overrides,
/// and the runs' warnings (as a design point's, [`PointResult::warnings`]).
fn evaluate_mean(
    study: &Study,
    eval: &Evaluate,
    overrides: &[(String, toml_edit::Value)],
    pool: &rayon::ThreadPool,
    purpose: &str,
) -> Result<Values, RunError> {
    let runs: Vec<Result<Values, RunError>> = pool.install(|| {
        study
            .seeds
            .par_iter()
            .map(|&s| {
                evaluate_responses(study, eval, overrides, s, purpose).and_then(all_responses)
            })
            .collect()
    });
    let mut sums = vec![0.0; study.responses.len()];
    let mut warnings = Vec::with_capacity(runs.len());
    for (r, seed) in runs.into_iter().zip(&study.seeds) {
        let (v, w) = r.map_err(|e| match seed {
            Some(s) => RunError {
                message: format!("seed {s}: {}", e.message),
                bad_paths: e.bad_paths,
                interrupted: e.interrupted,
            },
            None => e,
        })?;
        sums.iter_mut().zip(v).for_each(|(s, x)| *s += x);
        warnings.push((*seed, w));
    }
    let n = study.seeds.len() as f64;
    let warnings = merge_warnings(
        &warnings
            .iter()
            .map(|(s, w)| (*s, w.as_slice()))
            .collect::<Vec<_>>(),
    );
    Ok((sums.into_iter().map(|s| s / n).collect(), warnings))
}

/// Analysis and optimisers over computed points (shared by a whole run and a merge).
pub fn finish(
    study: &Study,
    design: Option<Design>,
    points: Vec<PointResult>,
    eval: &Evaluate,
    options: RunOptions,
) -> anyhow::Result<StudyReport> {
    let factor_names: Vec<String> = study.factors.iter().map(|f| f.name.clone()).collect();
    let indices = |keep: fn(&PointResult) -> bool| -> Vec<usize> {
        points.iter().filter(|p| keep(p)).map(|p| p.index).collect()
    };
    let failed_points = indices(PointResult::failed);
    let interrupted_points = indices(|p| p.interrupted);
    let doubtful_points = indices(PointResult::doubtful);
    let mut notes = design.as_ref().map(|d| d.notes.clone()).unwrap_or_default();
    if !failed_points.is_empty() {
        notes.push(format!(
            "{} of {} design points failed and are left out of the analysis: {:?}",
            failed_points.len(),
            points.len(),
            failed_points
        ));
    }
    if !interrupted_points.is_empty() {
        notes.push(format!(
            "{} of {} design points did not finish (Ctrl-C) and are left out of the analysis: {:?}",
            interrupted_points.len(),
            points.len(),
            interrupted_points
        ));
    }
    for p in points.iter().filter(|p| !p.response_errors.is_empty()) {
        notes.push(format!(
            "point {} ({}): {}; its other responses are kept",
            p.index,
            describe_point(study, &p.factors),
            p.response_errors.join("; ")
        ));
    }
    let mut analyses = Vec::new();
    if let Some(d) = &design
        && let (Some(coded), false) = (&d.coded, d.model_terms.is_empty())
    {
        for (k, r) in study.responses.iter().enumerate() {
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            let mut doubtful = Vec::new();
            for p in points.iter().filter(|p| p.error.is_none()) {
                for run in &p.runs {
                    if let Some(y) = run.values[k] {
                        xs.push(coded[p.index].clone());
                        ys.push(y);
                    }
                }
                if p.doubtful() && p.runs.iter().any(|run| run.values[k].is_some()) {
                    doubtful.push(p.index);
                }
            }
            let result = anova::analyse(
                &r.name,
                &d.model_terms,
                &factor_names,
                &xs,
                &ys,
                &study.analysis,
            );
            let (analysis, error) = match result {
                Ok(a) => (Some(a), None),
                Err(e) => (None, Some(e)),
            };
            analyses.push(AnalysisOutcome {
                response: r.name.clone(),
                analysis,
                error,
                skipped_points: {
                    let mut all = [failed_points.as_slice(), &interrupted_points].concat();
                    all.sort_unstable();
                    all
                },
                doubtful_points: doubtful,
            });
        }
    }
    // Doubtful points are not left out (a warning is not a failure, and
    // which points to trust is the user's call): the notes say they are in.
    if !doubtful_points.is_empty() {
        let kept = if analyses.iter().any(|a| !a.doubtful_points.is_empty()) {
            "and the analysis includes them"
        } else {
            "and are kept"
        };
        notes.push(format!(
            "{} of {} design points ran with warnings (see each point's `warnings`): their results are doubtful, {kept}: {:?}",
            doubtful_points.len(),
            points.len(),
            doubtful_points
        ));
    }
    let pool = pool(options)?;
    // An interrupted study reports the points it ran; its optimisers,
    // which would run more, do not run.
    let interrupted = interrupt::requested();
    if interrupted && (study.optimize.is_some() || design.is_some()) {
        notes.push(format!("{INTERRUPTED}: the optimisers did not run"));
    }
    let desirability = if interrupted {
        None
    } else {
        desirability_optimum(
            study,
            design.as_ref(),
            &points,
            &analyses,
            eval,
            &pool,
            &mut notes,
        )
    };
    let optimize = match &study.optimize {
        Some(_) if !interrupted => {
            Some(direct_optimum(study, &points, eval, &pool).map_err(anyhow::Error::msg)?)
        }
        _ => None,
    };
    if let Some(o) = &optimize {
        let doubtful: Vec<usize> = (0..o.path.len())
            .filter(|&i| o.path[i].f.is_some() && !o.path[i].warnings.is_empty())
            .map(|i| i + 1)
            .collect();
        if !doubtful.is_empty() {
            let at_optimum = o
                .path
                .iter()
                .any(|e| e.x == o.optimum && !e.warnings.is_empty());
            notes.push(format!(
                "direct optimiser: {} of {} evaluations ran with warnings (see each evaluation's `warnings`): their values are doubtful{}: evaluations {:?}",
                doubtful.len(),
                o.path.len(),
                if at_optimum {
                    ", the optimum's among them"
                } else {
                    ""
                },
                doubtful
            ));
        }
    }
    Ok(StudyReport {
        study_file: study.origin.display().to_string(),
        study_hash: study.hash.clone(),
        preset: study.preset.display().to_string(),
        factors: factor_infos(study),
        responses: study
            .responses
            .iter()
            .map(|r| {
                let (source, window) = match &r.source {
                    ResponseSource::Path {
                        path,
                        aggregate,
                        window,
                    } => (
                        match aggregate {
                            Some(a) => format!("{:?}({})", a, path.text).to_lowercase(),
                            None => path.text.clone(),
                        },
                        *window,
                    ),
                    ResponseSource::Expr(e) => (e.to_string(), None),
                };
                ResponseInfo {
                    name: r.name.clone(),
                    source,
                    window_s: window,
                    goal: r.goal.clone(),
                }
            })
            .collect(),
        seeds: study.seeds.clone(),
        design,
        points,
        failed_points,
        doubtful_points,
        interrupted_points,
        analyses,
        desirability,
        optimize,
        notes,
    })
}

fn desirability_optimum(
    study: &Study,
    design: Option<&Design>,
    points: &[PointResult],
    analyses: &[AnalysisOutcome],
    eval: &Evaluate,
    pool: &rayon::ThreadPool,
    notes: &mut Vec<String>,
) -> Option<DesirabilityOutcome> {
    let design = design?;
    let with_goal: Vec<usize> = (0..study.responses.len())
        .filter(|&k| study.responses[k].goal.is_some())
        .collect();
    if with_goal.is_empty() {
        return None;
    }
    if analyses.is_empty() {
        notes.push(
            "desirability optimiser: needs a fitted model (two-level design or Latin hypercube)"
                .into(),
        );
        return None;
    }
    let mut names = Vec::new();
    let mut functions = Vec::new();
    let mut models = Vec::new();
    for &k in &with_goal {
        let r = &study.responses[k];
        let Some(a) = analyses[k].analysis.as_ref() else {
            notes.push(format!(
                "desirability optimiser: response `{}` has no model, left out",
                r.name
            ));
            continue;
        };
        let observed: Vec<f64> = points.iter().filter_map(|p| p.mean[k]).collect();
        let lo = observed.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = observed.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        match Desirability::resolve(r.goal.as_ref()?, lo, hi) {
            Ok(d) => {
                names.push(r.name.clone());
                functions.push(d);
                models.push((k, a.reduced.fit.clone()));
            }
            Err(e) => notes.push(format!(
                "desirability optimiser: response `{}`: {e}",
                r.name
            )),
        }
    }
    if models.is_empty() {
        return None;
    }
    let k = study.factors.len();
    let importances: Vec<f64> = functions.iter().map(|f| f.importance).collect();
    let total_d = |c: &[f64]| -> f64 {
        let ds: Vec<f64> = models
            .iter()
            .zip(&functions)
            .map(|((_, m), f)| f.value(m.predict(c)))
            .collect();
        composite(&ds, &importances)
    };
    // Dense grid over the coded box.
    let g = study.desirability.grid.unwrap_or_else(|| {
        let mut g = 21usize;
        while g > 3 && (g as f64).powi(k as i32) > 200_000.0 {
            g -= 1;
        }
        g
    });
    // A categorical factor takes its two categories (−1, +1) only.
    let sizes: Vec<usize> = study
        .factors
        .iter()
        .map(|f| if f.categories.is_some() { 2 } else { g })
        .collect();
    // The file's check keeps a grid it was given within the cap.
    let total = sizes
        .iter()
        .map(|&n| n as f64)
        .product::<f64>()
        .min(super::file::MAX_GRID_POINTS) as usize;
    let mut best: Vec<(f64, usize)> = Vec::new();
    let grid_point = |mut j: usize| -> Vec<f64> {
        sizes
            .iter()
            .map(|&n| {
                let v = -1.0 + 2.0 * (j % n) as f64 / (n - 1) as f64;
                j /= n;
                v
            })
            .collect()
    };
    let scores: Vec<f64> = pool.install(|| {
        (0..total)
            .into_par_iter()
            .map(|j| total_d(&grid_point(j)))
            .collect()
    });
    for (j, &s) in scores.iter().enumerate() {
        best.push((s, j));
    }
    // The five best (ties by grid index): a selection, not a sort of the grid.
    let order = |a: &(f64, usize), b: &(f64, usize)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
    if best.len() > 5 {
        best.select_nth_unstable_by(4, order);
        best.truncate(5);
    }
    best.sort_by(order);
    // Local refinement from the best grid points, in the numeric factors
    // (the categorical ones stay at the grid point's categories).
    let numeric: Vec<usize> = (0..k)
        .filter(|&i| study.factors[i].categories.is_none())
        .collect();
    let bounds = vec![(-1.0, 1.0); numeric.len()];
    let mut optimum = grid_point(best[0].1);
    let mut optimum_d = best[0].0;
    for &(_, j) in &best {
        let point = grid_point(j);
        let start: Vec<f64> = numeric.iter().map(|&i| point[i]).collect();
        let full = |c: &[f64]| {
            let mut x = point.clone();
            for (&i, &v) in numeric.iter().zip(c) {
                x[i] = v;
            }
            x
        };
        let options = NelderMeadOptions {
            max_evaluations: 400 * k.max(1),
            f_tolerance: 1e-12,
            x_tolerance: 1e-9,
            initial_step: 1.0 / (g - 1) as f64,
        };
        // (No numeric factor: nothing to refine; the minimiser refuses.)
        if let Ok(m) = nelder_mead(
            &mut |c: &[f64]| Ok(-total_d(&full(c))),
            &start,
            &bounds,
            options,
        ) && -m.f > optimum_d + 1e-15
        {
            optimum_d = -m.f;
            optimum = full(&m.x);
        }
    }
    if optimum_d <= 0.0 {
        notes.push("desirability optimiser: composite desirability is 0 everywhere in the factor box (bounds too strict?)".into());
    }
    let natural: Vec<f64> = study
        .factors
        .iter()
        .zip(&optimum)
        .map(|(f, c)| {
            let (lo, hi) = f.bounds().unwrap_or((0.0, 0.0));
            0.5 * (lo + hi) + 0.5 * c * (hi - lo)
        })
        .collect();
    let predicted: Vec<f64> = models.iter().map(|(_, m)| m.predict(&optimum)).collect();
    let predicted_desirability: Vec<f64> = predicted
        .iter()
        .zip(&functions)
        .map(|(y, f)| f.value(*y))
        .collect();
    let predicted_composite = composite(&predicted_desirability, &importances);
    let (mut simulated, mut simulated_desirability, mut simulated_composite, mut simulation_error) =
        (None, None, None, None);
    // An optimum at a design point (a corner, often) was simulated already.
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let at_point = points.iter().find(|p| {
        p.error.is_none()
            && p.factors.len() == natural.len()
            && p.factors.iter().zip(&natural).all(|(&a, &b)| same(a, b))
            && models.iter().all(|(k, _)| p.mean[*k].is_some())
    });
    if study.desirability.verify {
        let purpose = format!("optimum check {}", describe_point(study, &natural));
        let result = match at_point {
            Some(p) => {
                notes.push(format!(
                    "desirability optimiser: the optimum is design point {}: its simulated responses are the check (no new run)",
                    p.index
                ));
                Ok((
                    p.mean.iter().map(|m| m.unwrap_or(f64::NAN)).collect(),
                    Vec::new(),
                ))
            }
            None => evaluate_mean(
                study,
                eval,
                &factor_overrides(study, &natural, None),
                pool,
                &purpose,
            ),
        };
        match result {
            Ok((v, warnings)) => {
                if !warnings.is_empty() {
                    notes.push(format!(
                        "desirability optimiser: the check run at the optimum has warnings, so its simulated values are doubtful: {}",
                        warnings.join("; ")
                    ));
                }
                let sim: Vec<f64> = models.iter().map(|(k, _)| v[*k]).collect();
                let ds: Vec<f64> = sim
                    .iter()
                    .zip(&functions)
                    .map(|(y, f)| f.value(*y))
                    .collect();
                simulated_composite = Some(composite(&ds, &importances));
                simulated_desirability = Some(ds);
                simulated = Some(sim);
            }
            Err(e) => {
                simulation_error = Some(format!(
                    "verification at {}: {e}",
                    describe_point(study, &natural)
                ));
            }
        }
    }
    let _ = design;
    // The model's optimum can miss what the design itself found: say when a
    // design point's own (simulated) responses are more desirable.
    let reached = simulated_composite.unwrap_or(predicted_composite);
    let best_point = points
        .iter()
        .filter_map(|p| {
            let ds: Option<Vec<f64>> = models
                .iter()
                .zip(&functions)
                .map(|((k, _), f)| p.mean[*k].map(|y| f.value(y)))
                .collect();
            Some((p, composite(&ds?, &importances)))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((p, d)) = best_point
        && d > reached + 1e-9
    {
        notes.push(format!(
            "desirability optimiser: design point #{} ({}) has composite desirability {d:.4} from its simulation, above the optimum's {} {reached:.4}: the fitted models miss it there; prefer that point, or fit a model with more terms",
            p.index,
            describe_point(study, &p.factors),
            if simulated_composite.is_some() {
                "simulated"
            } else {
                "predicted"
            },
        ));
    }
    let free_factors = (0..k)
        .filter(|&i| {
            !models
                .iter()
                .any(|(_, m)| m.terms.iter().any(|t| t.factors().any(|f| f == i)))
        })
        .map(|i| study.factors[i].name.clone())
        .collect();
    Some(DesirabilityOutcome {
        responses: names,
        functions,
        optimum_coded: optimum,
        optimum: natural,
        predicted,
        predicted_desirability,
        predicted_composite,
        simulated,
        simulated_desirability,
        simulated_composite,
        simulation_error,
        grid_points: total,
        free_factors,
    })
}

/// The design point with the best objective, and its values of the
/// optimiser's variables, when the design varies just those (its points are
/// then points of the optimiser's space).
fn best_design_point(
    study: &Study,
    spec: &super::file::DirectSpec,
    points: &[PointResult],
    sign: f64,
) -> Option<(usize, Vec<f64>)> {
    let all_are_variables = (0..study.factors.len()).all(|i| spec.variables.contains(&i));
    if !all_are_variables {
        return None;
    }
    points
        .iter()
        .filter_map(|p| Some((p, sign * p.mean[spec.objective]?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(p, _)| {
            (
                p.index,
                spec.variables.iter().map(|&i| p.factors[i]).collect(),
            )
        })
}

fn direct_optimum(
    study: &Study,
    points: &[PointResult],
    eval: &Evaluate,
    pool: &rayon::ThreadPool,
) -> Result<DirectOutcome, String> {
    let spec = study.optimize.as_ref().ok_or("no [optimize] section")?;
    let bounds: Vec<(f64, f64)> = spec
        .variables
        .iter()
        .map(|&i| {
            study.factors[i]
                .bounds()
                .ok_or_else(|| format!("factor `{}` has no bounds", study.factors[i].name))
        })
        .collect::<Result<_, _>>()?;
    let sign = if spec.goal == GoalKind::Maximize {
        -1.0
    } else {
        1.0
    };
    // The search keeps its best point: started from the design's best, it
    // cannot end worse than a point the study's own table shows.
    let from_design = match spec.start {
        Some(_) => None,
        None => best_design_point(study, spec, points, sign),
    };
    let (start, start_point) = match (&spec.start, from_design) {
        (Some(s), _) => (s.clone(), None),
        (None, Some((i, x))) => (x, Some(i)),
        (None, None) => (
            bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect(),
            None,
        ),
    };
    // What each call of the objective gave, in order: one for each entry
    // of the minimiser's path (a trial point met again makes no call).
    let n = study.responses.len();
    type Seen = (Vec<f64>, Vec<Option<f64>>, Vec<String>);
    let mut seen: Vec<Seen> = Vec::new();
    // A response path the runs lack: no further simulations.
    let mut bad_path: Option<(usize, RunError)> = None;
    let mut count = 0usize;
    let mut objective = |x: &[f64]| -> Result<f64, String> {
        seen.push((x.to_vec(), vec![None; n], Vec::new()));
        if bad_path.is_some() {
            return Err("not run".into());
        }
        count += 1;
        let ov = factor_overrides(study, x, Some(&spec.variables));
        let purpose = format!(
            "optimiser step {count} {}",
            spec.variables
                .iter()
                .zip(x)
                .map(|(&i, v)| format!("{} = {}", study.factors[i].name, short_number(*v)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let (v, warnings) = evaluate_mean(study, eval, &ov, pool, &purpose).map_err(|e| {
            if !e.bad_paths.is_empty() {
                bad_path = Some((count, e.clone()));
            }
            e.message
        })?;
        let f = sign * v[spec.objective];
        if let Some(last) = seen.last_mut() {
            last.1 = v.into_iter().map(Some).collect();
            last.2 = warnings;
        }
        Ok(f)
    };
    let options = NelderMeadOptions {
        max_evaluations: spec.max_evaluations,
        f_tolerance: spec.tolerance,
        x_tolerance: spec.tolerance,
        initial_step: 0.25,
    };
    let m = nelder_mead(&mut objective, &start, &bounds, options);
    if let Some((n, e)) = &bad_path {
        return Err(
            bad_path_error(study, e, &format!("evaluation {n} of the direct optimiser"))
                .to_string(),
        );
    }
    let m = m?;
    let at = seen
        .iter()
        .find(|(x, v, _)| *x == m.x && v.iter().all(Option::is_some))
        .map(|(_, v, _)| v.clone());
    let path = m
        .path
        .into_iter()
        .zip(seen.into_iter().map(Some).chain(std::iter::repeat(None)))
        .map(|(e, seen)| {
            let (responses, warnings) = match seen {
                Some((x, v, w)) if x == e.x => (v, w),
                _ => (vec![None; n], Vec::new()),
            };
            DirectEvaluation {
                x: e.x,
                f: e.f.map(|f| sign * f),
                error: e.error,
                responses,
                warnings,
            }
        })
        .collect();
    Ok(DirectOutcome {
        objective: study.responses[spec.objective].name.clone(),
        goal: spec.goal,
        variables: spec
            .variables
            .iter()
            .map(|&i| study.factors[i].name.clone())
            .collect(),
        bounds,
        start,
        optimum: m.x,
        value: sign * m.f,
        responses_at_optimum: at.unwrap_or_else(|| vec![None; study.responses.len()]),
        evaluations: m.evaluations,
        iterations: m.iterations,
        converged: m.converged,
        reused: m.reused,
        start_point,
        path,
    })
}
