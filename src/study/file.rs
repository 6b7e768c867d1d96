//! The study file: TOML parsed into raw serde types (unknown keys are errors),
//! then validated into a [`Study`]. Every problem is reported, each at its
//! key or value, as `file:line:column: error: message` in file order: the
//! shape problems serde finds (unknown keys, wrong types), or when there are
//! none, the others.
//!
//! ```toml
//! preset = "car-quarter.toml"        # base preset, relative to this file
//! seeds = [1, 2, 3]                  # optional: Monte Carlo repeats per point
//!
//! [fixed]                            # optional: constant overrides of every run
//! "road.class" = "C"
//!
//! [design]
//! kind = "full-factorial"            # one-at-a-time | full-factorial |
//!                                    # fractional-factorial | latin-hypercube
//! levels = 2                         # full factorial: levels between low and high
//! # generators = ["D = ABC"]         # fractional factorial
//! # points = 20, seed = 7            # latin hypercube
//!
//! [[factors]]
//! name = "k_s"
//! key = "vehicle.springs.suspension.stiffness_npm"
//! low = 16000.0                      # or levels = [...]
//! high = 22000.0                     # one-at-a-time: scale = [0.5, 1, 2] times
//!                                    # base = ... (or the preset's value)
//! # levels = ["unladen", "laden"]    # a categorical factor (key = "preset.load_case"):
//!                                    # two names (or booleans), coded −1 / +1
//!
//! [[responses]]
//! name = "rms_tyre"
//! path = "tyres.0.rms_dynamic_n"     # or expr = "p2p / rms_tyre"
//! window = [9.0, 10.0]               # optional
//! aggregate = "max"                  # with `*` in the path
//! goal = "minimize"                  # minimize | maximize | target
//! lower = 0.0  target = 10.0  upper = 100.0  weight = 1.0  importance = 1.0
//!
//! [analysis]                         # optional
//! alpha = 0.05  stepwise = true  max_order = 2
//!
//! [desirability]                     # optional
//! grid = 11  verify = true
//!
//! [optimize]                         # optional: Nelder–Mead on the simulation
//! objective = "rms_tyre"  goal = "minimize"  variables = ["c_s"]
//! max_evaluations = 60  tolerance = 1e-4
//! ```

use std::collections::BTreeSet;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::design::{DesignKind, Generator};
use super::expr::Expr;
use super::response::{Aggregate, PathSegment, ResponsePath, ResponseSource};
use super::{SEED_KEY, WINDOWED_MEMBERS};

// ---------------------------------------------------------------- raw types

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    /// Base preset path, relative to the study file.
    preset: Spanned<String>,
    /// Seeds of the random road, one run per seed and point.
    seeds: Option<Spanned<Vec<u64>>>,
    /// Alternative to `seeds`: this many seeds `first_seed, first_seed + 1, ...`.
    repeats: Option<Spanned<u64>>,
    /// First seed for `repeats` (default 1).
    first_seed: Option<Spanned<u64>>,
    /// Constant overrides applied to every run, e.g. `"road.class" = "C"`.
    fixed: Option<Spanned<std::collections::BTreeMap<String, toml::Value>>>,
    design: Option<Spanned<RawDesign>>,
    #[serde(default)]
    factors: Vec<Spanned<RawFactor>>,
    #[serde(default)]
    responses: Vec<Spanned<RawResponse>>,
    analysis: Option<Spanned<RawAnalysis>>,
    desirability: Option<Spanned<RawDesirability>>,
    optimize: Option<Spanned<RawOptimize>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDesign {
    kind: DesignKind,
    levels: Option<usize>,
    generators: Option<Vec<String>>,
    points: Option<usize>,
    seed: Option<u64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFactor {
    name: String,
    key: String,
    low: Option<f64>,
    high: Option<f64>,
    /// Numbers, or two names (strings or booleans: a categorical factor).
    levels: Option<Vec<toml::Value>>,
    scale: Option<Vec<f64>>,
    base: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawResponse {
    name: String,
    path: Option<String>,
    expr: Option<String>,
    window: Option<Vec<f64>>,
    aggregate: Option<Aggregate>,
    goal: Option<GoalKind>,
    lower: Option<f64>,
    upper: Option<f64>,
    target: Option<f64>,
    weight: Option<f64>,
    importance: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAnalysis {
    alpha: Option<f64>,
    stepwise: Option<bool>,
    max_order: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDesirability {
    grid: Option<usize>,
    verify: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOptimize {
    objective: String,
    goal: Option<GoalKind>,
    variables: Option<Vec<String>>,
    start: Option<Vec<f64>>,
    max_evaluations: Option<usize>,
    tolerance: Option<f64>,
}

// ------------------------------------------------------------ domain types

/// Optimisation goal of a response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GoalKind {
    #[serde(alias = "minimise", alias = "min")]
    Minimize,
    #[serde(alias = "maximise", alias = "max")]
    Maximize,
    Target,
}

/// A response's desirability goal; bounds left `None` default to the observed
/// range (Minitab's convention).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    pub kind: GoalKind,
    pub lower: Option<f64>,
    pub target: Option<f64>,
    pub upper: Option<f64>,
    /// Shape exponent of the desirability function (1 = linear).
    pub weight: f64,
    /// Importance in the combined desirability.
    pub importance: f64,
}

/// One factor: a preset key and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Factor {
    pub name: String,
    /// Preset key in dotted form.
    pub key: String,
    /// Explicit levels (`levels = [...]`), or `low`/`high`. A categorical
    /// factor's are its two categories coded −1 and +1.
    pub levels: Option<Vec<f64>>,
    /// A categorical factor's two values (`"unladen"`, `true`), for the
    /// coded levels −1 and +1: a load case, a road class, a switch. None
    /// for a numeric factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub categories: Option<[toml::Value; 2]>,
    pub low: Option<f64>,
    pub high: Option<f64>,
    /// One-at-a-time multipliers of the base value.
    pub scale: Option<Vec<f64>>,
    /// Base value (given, or read from the base preset as the runs have it
    /// before the factors: with its load case and the `[fixed]` overrides).
    pub base: Option<f64>,
}

/// A category as reports show it: a name without quotes, `true`.
pub fn category_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

impl Factor {
    /// The preset value of the factor at `value`: the number, or for a
    /// categorical factor the category of the coded level's sign.
    pub fn preset_value(&self, value: f64) -> toml_edit::Value {
        match &self.categories {
            Some([low, high]) => match if value < 0.0 { low } else { high } {
                toml::Value::String(s) => toml_edit::Value::from(s.as_str()),
                toml::Value::Boolean(b) => toml_edit::Value::from(*b),
                other => crate::preset::parse_value(&other.to_string()),
            },
            // (The preset takes a whole float, `3.0`, where it wants a
            // whole number: `road.seed`.)
            None => toml_edit::Value::from(value),
        }
    }

    /// The factor's value at `value` as reports show it (a category as
    /// written, without quotes).
    pub fn shown(&self, value: f64) -> Option<String> {
        self.categories
            .as_ref()
            .map(|[low, high]| category_text(if value < 0.0 { low } else { high }))
    }

    /// The values the factor is declared to take: its `levels`, `low` and
    /// `high`, or `base` times each `scale` multiplier.
    pub fn values(&self) -> Option<Vec<f64>> {
        if let Some(levels) = &self.levels {
            return Some(levels.clone());
        }
        if let (Some(l), Some(h)) = (self.low, self.high) {
            return Some(vec![l, h]);
        }
        let (scale, base) = (self.scale.as_ref()?, self.base?);
        Some(scale.iter().map(|s| s * base).collect())
    }

    /// Lowest and highest value the factor takes (the box of the optimisers).
    pub fn bounds(&self) -> Option<(f64, f64)> {
        let v = self.values()?;
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some((lo, hi))
    }
}

/// One response.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    pub name: String,
    pub source: ResponseSource,
    pub goal: Option<Goal>,
}

/// The design section.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSpec {
    pub kind: DesignKind,
    /// Full factorial: number of levels between low and high (default 2).
    pub levels: usize,
    /// Fractional factorial generators.
    pub generators: Vec<Generator>,
    /// Latin hypercube: number of points.
    pub points: usize,
    /// Latin hypercube: seed of the ChaCha8 generator.
    pub seed: u64,
}

/// Analysis settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisSettings {
    /// Significance level of the stepwise removal (default 0.05).
    pub alpha: f64,
    /// Whether to remove insignificant terms (default true).
    pub stepwise: bool,
    /// Highest interaction order in the model (default: all the design can estimate).
    pub max_order: Option<usize>,
}

/// Most points of the desirability grid (`grid` to the number of factors).
pub const MAX_GRID_POINTS: f64 = 5e6;

/// Desirability optimiser settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesirabilitySettings {
    /// Grid points per factor (default: 21 for up to 3 factors, fewer for more).
    pub grid: Option<usize>,
    /// Simulate the optimum (default true).
    pub verify: bool,
}

/// The direct optimiser on the simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectSpec {
    /// Index of the objective response.
    pub objective: usize,
    pub goal: GoalKind,
    /// Indices of the factors varied; the others keep the preset's value.
    pub variables: Vec<usize>,
    /// Start point in natural units (default: centre of the box).
    pub start: Option<Vec<f64>>,
    pub max_evaluations: usize,
    pub tolerance: f64,
}

/// A validated study.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study file's text, as read.
    pub source: String,
    /// Hex SHA-256 of `source`.
    pub hash: String,
    /// The study file as the user named it, for messages.
    pub file: PathBuf,
    /// The study file's absolute path, which names it in reports and
    /// partial results independently of the working folder.
    pub origin: PathBuf,
    /// Base preset, resolved against the study file's folder.
    pub preset: PathBuf,
    pub factors: Vec<Factor>,
    /// Constant overrides applied before the factors in every run (`[fixed]`).
    pub fixed: Vec<(String, toml_edit::Value)>,
    pub responses: Vec<Response>,
    /// Order in which responses are computed (expressions after their inputs).
    pub eval_order: Vec<usize>,
    pub design: Option<DesignSpec>,
    /// One run per seed and point; `[None]` = the preset's own road.
    pub seeds: Vec<Option<u64>>,
    pub analysis: AnalysisSettings,
    pub desirability: DesirabilitySettings,
    pub optimize: Option<DirectSpec>,
    /// Where the parts of the study are in its file, for problems found
    /// after parsing (the preset does not accept a factor's key, ...).
    pub positions: Positions,
}

/// 1-based (line, column) in the study file of what a [`Study`] was read
/// from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Positions {
    /// The `preset = ...` value.
    pub preset: (usize, usize),
    /// `seeds` or `repeats` (None = the preset's own road).
    pub seeds: Option<(usize, usize)>,
    /// The `[fixed]` table, and each of its keys (in the order of
    /// [`Study::fixed`]).
    pub fixed: Option<(usize, usize)>,
    pub fixed_keys: Vec<(usize, usize)>,
    /// Each `[[factors]]` table.
    pub factors: Vec<(usize, usize)>,
    /// Each factor's `key`, and the first of its values (`levels`, `low`,
    /// `high`, `scale`, `base`): where the preflight's problems point.
    pub factor_keys: Vec<(usize, usize)>,
    pub factor_values: Vec<(usize, usize)>,
    /// Each `[[responses]]` table.
    pub responses: Vec<(usize, usize)>,
}

/// One problem in a study file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    pub line: usize,
    pub column: usize,
    pub message: String,
}

/// Everything wrong with a study file.
#[derive(Debug, Clone, thiserror::Error)]
pub struct StudyFileError {
    pub file: PathBuf,
    pub diagnostics: Vec<Diagnostic>,
}

impl StudyFileError {
    /// The problems of `file` (named as the user gave it), in file order.
    pub fn new(file: impl Into<PathBuf>, mut diagnostics: Vec<Diagnostic>) -> Self {
        diagnostics.sort_by_key(|d| (d.line, d.column));
        StudyFileError {
            file: file.into(),
            diagnostics,
        }
    }
}

impl fmt::Display for StudyFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.diagnostics.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            // As a preset's problems are shown (`preset::diag`).
            write!(
                f,
                "{}:{}:{}: error: {}",
                self.file.display(),
                d.line,
                d.column,
                d.message
            )?;
        }
        Ok(())
    }
}

/// 1-based line and column of byte `offset` in `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rsplit('\n')
        .next()
        .map(|s| s.chars().count())
        .unwrap_or(0)
        + 1;
    (line, col)
}

/// The problems found so far, each at its place in the parsed document.
struct Diags<'a> {
    text: &'a str,
    doc: &'a DeTable<'a>,
    list: Vec<Diagnostic>,
}

impl Diags<'_> {
    fn at(&mut self, span: Range<usize>, message: impl Into<String>) {
        let (line, column) = line_column(self.text, span.start);
        self.list.push(Diagnostic {
            line,
            column,
            message: message.into(),
        });
    }

    /// The span of the first of `keys` that the table at `table` has (the
    /// table's own without any).
    fn key_span(&self, table: &Range<usize>, keys: &[&str]) -> Range<usize> {
        table_at(self.doc, table)
            .and_then(|t| keys.iter().find_map(|k| t.get_key_value(*k)))
            .map_or(table.clone(), |(k, _)| k.span())
    }

    /// The span of the top-level key `key` (`fallback` without it).
    fn top_key_span(&self, key: &str, fallback: Range<usize>) -> Range<usize> {
        self.doc
            .get_key_value(key)
            .map_or(fallback, |(k, _)| k.span())
    }

    /// At `key` of the table at `table` (the table itself without the key).
    fn at_key(&mut self, table: &Range<usize>, key: &str, message: impl Into<String>) {
        self.at(self.key_span(table, &[key]), message);
    }

    /// At the first of `keys` that the table at `table` has.
    fn at_first(&mut self, table: &Range<usize>, keys: &[&str], message: impl Into<String>) {
        self.at(self.key_span(table, keys), message);
    }

    /// At element `i` of the array `key` of the table at `table`.
    fn at_element(
        &mut self,
        table: &Range<usize>,
        key: &str,
        i: usize,
        message: impl Into<String>,
    ) {
        let element = table_at(self.doc, table)
            .and_then(|t| t.get(key))
            .and_then(|v| v.get_ref().as_array()?.get(i).map(Spanned::span));
        match element {
            Some(span) => self.at(span, message),
            None => self.at_key(table, key, message),
        }
    }
}

/// The table whose span is `span` in `table` or below it (`[design]`, a
/// `[[factors]]` entry).
fn table_at<'a, 'i>(table: &'a DeTable<'i>, span: &Range<usize>) -> Option<&'a DeTable<'i>> {
    table.values().find_map(|v| match v.get_ref() {
        DeValue::Table(t) if v.span() == *span => Some(t),
        DeValue::Table(t) => table_at(t, span),
        DeValue::Array(a) => a.iter().find_map(|x| match x.get_ref() {
            DeValue::Table(t) if x.span() == *span => Some(t),
            DeValue::Table(t) => table_at(t, span),
            _ => None,
        }),
        _ => None,
    })
}

/// Deserialises the study, reporting every unknown key, wrong type and
/// missing key: serde stops at the first, so each problem's entry is
/// removed and the rest deserialised again. None after any problem.
fn deserialize(doc: &Spanned<DeTable>, d: &mut Diags) -> Option<RawStudy> {
    let mut doc = doc.clone();
    // (table, key) of the entries removed: a required key removed for its
    // bad value is not reported missing too.
    let mut removed: Vec<(Range<usize>, String)> = Vec::new();
    loop {
        let e = match RawStudy::deserialize(toml::de::Deserializer::from(doc.clone())) {
            Ok(raw) => return d.list.is_empty().then_some(raw),
            Err(e) => e,
        };
        let Some(span) = e.span() else {
            d.at(0..0, e.message().trim());
            return None;
        };
        let message = e.message().trim();
        let follow_on = removed
            .iter()
            .any(|(t, k)| *t == span && message.contains(&format!("`{k}`")));
        let root = doc.span();
        let gone = remove_at(doc.get_mut(), root, &span);
        if !follow_on {
            // Serde names an unknown key, not the key of a bad value.
            match &gone {
                Some((_, key)) if !key.is_empty() && !message.contains(&format!("`{key}`")) => {
                    d.at(span, format!("`{key}`: {message}"))
                }
                _ => d.at(span, message),
            }
        }
        removed.push(gone?);
    }
}

/// Removes from `table` (at `span`) the innermost entry, or element of an
/// array of tables, at `at`; returns the table it was in and its key. A
/// table's span is its header's, so every level is searched.
fn remove_at(
    table: &mut DeTable,
    span: Range<usize>,
    at: &Range<usize>,
) -> Option<(Range<usize>, String)> {
    let inside = |s: Range<usize>| !at.is_empty() && s.start <= at.start && at.end <= s.end;
    // A table that is itself the problem (`[factors.x]` makes `factors` a
    // table where an array belongs) goes whole: what it holds is not
    // reported for it, and it is reported once.
    let whole = table
        .iter()
        .find(|(_, v)| matches!(v.get_ref(), DeValue::Table(_)) && v.span() == *at)
        .map(|(k, _)| k.get_ref().to_string());
    if let Some(key) = whole {
        table.remove(key.as_str());
        return Some((span, key));
    }
    for (_, value) in table.iter_mut() {
        let value_span = value.span();
        match value.get_mut() {
            DeValue::Table(t) => {
                if let Some(r) = remove_at(t, value_span, at) {
                    return Some(r);
                }
            }
            DeValue::Array(a) => {
                for i in 0..a.len() {
                    let element = a[i].span();
                    if let DeValue::Table(t) = a.as_mut()[i].get_mut() {
                        if let Some(r) = remove_at(t, element.clone(), at) {
                            return Some(r);
                        }
                        if inside(element.clone()) {
                            // The element's own problem (a missing key): drop it.
                            let rest = std::mem::replace(a, toml::de::DeArray::new());
                            *a = rest
                                .into_iter()
                                .enumerate()
                                .filter_map(|(j, x)| (j != i).then_some(x))
                                .collect();
                            return Some((element, String::new()));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    let key = table
        .iter()
        .find(|(k, v)| inside(k.span()) || inside(v.span()))?
        .0
        .get_ref()
        .to_string();
    table.remove(key.as_str());
    Some((span, key))
}

/// SHA-256 of a text, in hex.
pub fn hash_text(text: &str) -> String {
    let digest = Sha256::digest(text.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// The hash of a study file's content: of its TOML as parsed, so comments,
/// blank lines and layout do not change it (a comment
/// added between two shards' runs leaves them one study); of the text
/// itself when it does not parse.
pub fn study_hash(text: &str) -> String {
    match text.parse::<toml::Table>() {
        Ok(table) => hash_text(&table.to_string()),
        Err(_) => hash_text(text),
    }
}

impl Study {
    /// Reads and validates a study file.
    pub fn load(path: &Path) -> anyhow::Result<Study> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read study file {}: {e}", path.display()))?;
        // Resolve against the absolute path, so a shard's partial result names
        // the study (and its base preset) independently of the working folder;
        // diagnostics name the file as given.
        let absolute = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        let mut study = Study::parse(&text, &absolute).map_err(|mut e| {
            e.file = path.to_path_buf();
            e
        })?;
        study.file = path.to_path_buf();
        Ok(study)
    }

    /// Validates study text; `origin` names the file (relative paths in the
    /// study resolve against its folder).
    pub fn parse(text: &str, origin: &Path) -> Result<Study, StudyFileError> {
        let fail = |diagnostics: Vec<Diagnostic>| StudyFileError::new(origin, diagnostics);
        let syntax = |e: toml::de::Error| {
            let (line, column) = e.span().map_or((1, 1), |s| line_column(text, s.start));
            let message = e.message().trim().to_string();
            fail(vec![Diagnostic {
                line,
                column,
                message,
            }])
        };
        let doc = DeTable::parse(text).map_err(syntax)?;
        let mut d = Diags {
            text,
            doc: doc.get_ref(),
            list: Vec::new(),
        };
        let Some(raw) = deserialize(&doc, &mut d) else {
            return Err(fail(vehicle_preset(text).map_or(d.list, |v| vec![v])));
        };
        let dir = origin.parent().unwrap_or(Path::new("."));
        let preset = dir.join(raw.preset.get_ref());

        // Seeds.
        if let Some(first) = &raw.first_seed
            && raw.repeats.is_none()
        {
            let f = *first.get_ref();
            let message = if raw.seeds.is_some() {
                format!(
                    "`first_seed = {f}` goes with `repeats`, not `seeds` (which lists every seed itself): leave it out, or give `repeats = N` instead of `seeds`"
                )
            } else {
                format!(
                    "`first_seed = {f}` needs `repeats = N`: it is the first of N seeds ({f}, {}, …); without `repeats` or `seeds`, each point runs once on the preset's own road",
                    f.wrapping_add(1)
                )
            };
            d.at(d.top_key_span("first_seed", first.span()), message);
        }
        let seeds: Vec<Option<u64>> = match (&raw.seeds, &raw.repeats) {
            (Some(s), Some(r)) => {
                d.at(r.span(), "give either `seeds` or `repeats`, not both");
                s.get_ref().iter().map(|x| Some(*x)).collect()
            }
            (Some(s), None) => {
                if s.get_ref().is_empty() {
                    d.at(
                        s.span(),
                        "`seeds` is empty: leave it out to use the preset's road",
                    );
                }
                let unique: BTreeSet<u64> = s.get_ref().iter().copied().collect();
                if unique.len() != s.get_ref().len() {
                    d.at(s.span(), "`seeds` has duplicates");
                }
                s.get_ref().iter().map(|x| Some(*x)).collect()
            }
            (None, Some(r)) => {
                if *r.get_ref() == 0 || *r.get_ref() > 100_000 {
                    d.at(
                        r.span(),
                        format!("`repeats = {}` must be between 1 and 100000", r.get_ref()),
                    );
                }
                let first = raw.first_seed.as_ref().map_or(1, |f| *f.get_ref());
                (0..*r.get_ref())
                    .map(|i| Some(first.wrapping_add(i)))
                    .collect()
            }
            (None, None) => vec![None],
        };
        let seeds = if seeds.is_empty() { vec![None] } else { seeds };

        // What sets the road's seed run by run, if anything: a `road.seed`
        // of the study's own would be replaced by it.
        let seeded_by = if raw.seeds.is_some() {
            Some("seeds")
        } else {
            raw.repeats.as_ref().map(|_| "repeats")
        };

        // Constant overrides.
        let mut fixed = Vec::new();
        if let Some(sf) = &raw.fixed {
            for (key, value) in sf.get_ref() {
                if key.trim().is_empty() || key.split('.').any(|p| p.is_empty()) {
                    d.at_key(&sf.span(), key, format!("[fixed]: `{key}` is not a dotted preset key (quote it: \"road.class\" = \"C\")"));
                }
                if raw
                    .factors
                    .iter()
                    .any(|f| f.get_ref().key.trim() == key.trim())
                {
                    d.at_key(
                        &sf.span(),
                        key,
                        format!("[fixed]: `{key}` is also a factor"),
                    );
                }
                if key.trim() == SEED_KEY
                    && let Some(by) = seeded_by
                    && !raw
                        .factors
                        .iter()
                        .any(|f| f.get_ref().key.trim() == SEED_KEY)
                {
                    d.at_key(
                        &sf.span(),
                        key,
                        format!("[fixed]: `{SEED_KEY}` is also set by `{by}` (each run's seed from `{by}` would replace this value): vary the road's seed through `seeds`/`repeats` or set it in `[fixed]`, not both"),
                    );
                }
                match value.to_string().parse::<toml_edit::Value>() {
                    Ok(v) => fixed.push((key.trim().to_string(), v)),
                    Err(e) => d.at_key(&sf.span(), key, format!("[fixed]: `{key}`: {e}")),
                }
            }
        }

        // Factors.
        let mut factors = Vec::new();
        // Factors whose values (`levels`, `low`/`high`) are reported
        // already: the design's checks of them say nothing more (one
        // message a problem, at its key).
        let mut bad_values: BTreeSet<String> = BTreeSet::new();
        let mut preset_doc: Option<Result<toml_edit::DocumentMut, String>> = None;
        let one_at_a_time = raw
            .design
            .as_ref()
            .is_some_and(|d| d.get_ref().kind == DesignKind::OneAtATime);
        for sf in &raw.factors {
            let span = sf.span();
            let f = sf.get_ref();
            if !valid_name(&f.name) {
                d.at_key(
                    &span,
                    "name",
                    format!("factor name `{}` must be letters, digits and `_`", f.name),
                );
            }
            if factors.iter().any(|g: &Factor| g.name == f.name) {
                d.at_key(&span, "name", format!("factor `{}` appears twice", f.name));
            }
            // Two factors on one key: the later one's value wins, and the
            // analysis would blame the other for what it did.
            if let Some(g) = factors
                .iter()
                .find(|g: &&Factor| g.key.trim() == f.key.trim())
            {
                d.at_key(
                    &span,
                    "key",
                    format!(
                        "factor `{}`: key `{}` is already factor `{}`'s",
                        f.name,
                        f.key.trim(),
                        g.name
                    ),
                );
            }
            if f.key.trim() == SEED_KEY
                && let Some(by) = seeded_by
            {
                d.at_key(
                    &span,
                    "key",
                    format!(
                        "factor `{}`: `{SEED_KEY}` is also set by `{by}` (each run's seed from `{by}` would replace the factor's level): vary the road's seed through `seeds`/`repeats` or through a factor, not both",
                        f.name
                    ),
                );
            }
            if f.key.trim().is_empty() || f.key.split('.').any(|p| p.is_empty()) {
                d.at_key(
                    &span,
                    "key",
                    format!(
                        "factor `{}`: `key = \"{}\"` is not a dotted preset key",
                        f.name, f.key
                    ),
                );
            }
            let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
            // A one-at-a-time design refuses numeric `levels` and
            // `low`/`high` whatever they are (below, with what to write
            // instead): what else is wrong with them is not said too.
            match (f.low, f.high) {
                _ if one_at_a_time => {}
                (Some(_), _) | (_, Some(_)) if f.levels.is_some() => {
                    bad_values.insert(f.name.clone());
                    d.at_first(
                        &span,
                        &["low", "high"],
                        format!(
                            "factor `{}`: give `levels` or `low`/`high`, not both",
                            f.name
                        ),
                    );
                }
                (Some(l), Some(h)) if !(l.is_finite() && h.is_finite() && l < h) => {
                    bad_values.insert(f.name.clone());
                    d.at_key(
                        &span,
                        "low",
                        format!(
                            "factor `{}`: need low < high (low = {l}, high = {h})",
                            f.name
                        ),
                    );
                }
                (Some(_), None) | (None, Some(_)) => {
                    bad_values.insert(f.name.clone());
                    d.at_first(
                        &span,
                        &["low", "high"],
                        format!("factor `{}`: give both `low` and `high`", f.name),
                    );
                }
                _ => {}
            }
            // Numbers, or two categories coded −1 / +1.
            let (levels, categories): (Option<Vec<f64>>, Option<[toml::Value; 2]>) = match &f.levels
            {
                None => (None, None),
                Some(values) if values.iter().all(|v| v.is_integer() || v.is_float()) => (
                    Some(
                        values
                            .iter()
                            .map(|v| {
                                v.as_float()
                                    .unwrap_or_else(|| v.as_integer().unwrap_or(0) as f64)
                            })
                            .collect(),
                    ),
                    None,
                ),
                Some(values) => {
                    // Two names, or two booleans: not one of each.
                    let named =
                        values.iter().all(|v| v.is_str()) || values.iter().all(|v| v.is_bool());
                    match values.as_slice() {
                        [a, b] if named && a != b => {
                            if f.scale.is_some() || f.base.is_some() {
                                d.at_first(&span, &["scale", "base"], format!("factor `{}`: a categorical factor has two `levels`, no `scale` or `base`", f.name));
                            }
                            (Some(vec![-1.0, 1.0]), Some([a.clone(), b.clone()]))
                        }
                        _ => {
                            // Say what is wrong with these levels in particular.
                            let why = if named && values.len() != 2 {
                                format!(
                                    "a categorical factor takes two levels, these are {}",
                                    values.len()
                                )
                            } else if named {
                                "its two levels are the same".to_string()
                            } else {
                                "they are not all numbers, all names or all booleans".to_string()
                            };
                            d.at_key(&span, "levels",
                                format!(
                                    "factor `{}`: {why}; `levels` are numbers, or two different names for a categorical factor (`[\"unladen\", \"laden\"]`, `[false, true]`)",
                                    f.name
                                ),
                            );
                            bad_values.insert(f.name.clone());
                            (None, None)
                        }
                    }
                }
            };
            if let Some(levels) = levels.as_ref().filter(|_| !one_at_a_time) {
                let unique: BTreeSet<u64> = levels.iter().map(|x| x.to_bits()).collect();
                if levels.len() < 2 || !all_finite(levels) || unique.len() != levels.len() {
                    bad_values.insert(f.name.clone());
                    d.at_key(
                        &span,
                        "levels",
                        format!(
                            "factor `{}`: `levels` needs at least two distinct finite values",
                            f.name
                        ),
                    );
                }
            }
            let mut base = f.base;
            if let Some(scale) = &f.scale {
                if scale.is_empty() || !all_finite(scale) {
                    d.at_key(
                        &span,
                        "scale",
                        format!(
                            "factor `{}`: `scale` needs finite multipliers, e.g. [0.5, 1, 2]",
                            f.name
                        ),
                    );
                }
                if base.is_none() {
                    let doc =
                        preset_doc.get_or_insert_with(|| preset_before_factors(&preset, &fixed));
                    match doc {
                        Ok(doc) => match read_dotted(doc, &f.key) {
                            Some(v) => base = Some(v),
                            None => d.at_key(&span, "scale",
                                format!(
                                    "factor `{}`: `{}` is not a number in {}: give `base = ...`",
                                    f.name,
                                    f.key,
                                    preset.display()
                                ),
                            ),
                        },
                        Err(e) => d.at_key(&span, "scale",
                            format!("factor `{}`: `scale` needs the base value: give `base = ...` ({e})", f.name),
                        ),
                    }
                }
            }
            // (A one-at-a-time design says what it needs.)
            if f.levels.is_none()
                && f.low.is_none()
                && f.high.is_none()
                && f.scale.is_none()
                && !one_at_a_time
            {
                d.at(
                    span.clone(),
                    format!(
                        "factor `{}`: give `low`/`high`, `levels` or `scale`",
                        f.name
                    ),
                );
            }
            factors.push(Factor {
                name: f.name.clone(),
                // As the preset reads it (and its messages quote it).
                key: f.key.trim().to_string(),
                levels,
                categories,
                low: f.low,
                high: f.high,
                scale: f.scale.clone(),
                base,
            });
        }

        // Responses.
        let mut responses: Vec<Response> = Vec::new();
        let mut spans = Vec::new();
        if raw.responses.is_empty() {
            d.at(
                0..0,
                "no `[[responses]]`: a study needs at least one response",
            );
        }
        for sr in &raw.responses {
            let span = sr.span();
            let r = sr.get_ref();
            if !valid_name(&r.name) {
                d.at_key(&span, "name", format!("response name `{}` must be letters, digits and `_` (it is used in expressions)", r.name));
            }
            if responses.iter().any(|g| g.name == r.name)
                || factors.iter().any(|f| f.name == r.name)
            {
                d.at_key(&span, "name", format!("name `{}` is used twice", r.name));
            }
            let source = match (&r.path, &r.expr) {
                (Some(p), None) => {
                    let path = match ResponsePath::parse(p) {
                        Ok(p) => p,
                        Err(e) => {
                            d.at_key(&span, "path", format!("response `{}`: {e}", r.name));
                            ResponsePath {
                                text: p.clone(),
                                segments: vec![],
                            }
                        }
                    };
                    if !path.has_wildcard() && r.aggregate.is_some() {
                        d.at_key(&span, "aggregate", format!("response `{}`: `aggregate` combines the values a path with `*` matches (`tyres.*.dlc`): `{}` has no `*`", r.name, path.text));
                    }
                    if path.has_wildcard() && r.aggregate.is_none() {
                        d.at_key(&span, "path", format!("response `{}`: `*` in the path needs `aggregate = \"max\"|\"min\"|\"mean\"|\"sum\"`", r.name));
                    }
                    let window = match &r.window {
                        None => None,
                        Some(w)
                            if w.len() == 2
                                && w[0].is_finite()
                                && w[1].is_finite()
                                && w[0] >= 0.0
                                && w[0] < w[1] =>
                        {
                            Some([w[0], w[1]])
                        }
                        Some(w) => {
                            d.at_key(&span, "window", format!("response `{}`: `window = {w:?}` must be [from_s, to_s] with 0 <= from_s < to_s", r.name));
                            None
                        }
                    };
                    if window.is_some()
                        && let Some(why) = window_leaves_unchanged(&path)
                    {
                        d.at_key(&span, "window", format!("response `{}`: {why}", r.name));
                    }
                    ResponseSource::Path {
                        path,
                        aggregate: r.aggregate,
                        window,
                    }
                }
                (None, Some(e)) => {
                    if r.window.is_some() || r.aggregate.is_some() {
                        d.at_first(&span, &["window", "aggregate"], format!("response `{}`: `window` and `aggregate` belong to the responses the expression uses", r.name));
                    }
                    match Expr::parse(e) {
                        Ok(x) => ResponseSource::Expr(x),
                        Err(err) => {
                            d.at_key(&span, "expr", format!("response `{}`: {err}", r.name));
                            ResponseSource::Expr(Expr::Number(f64::NAN))
                        }
                    }
                }
                _ => {
                    d.at_key(
                        &span,
                        "expr",
                        format!(
                            "response `{}`: give exactly one of `path` and `expr`",
                            r.name
                        ),
                    );
                    ResponseSource::Expr(Expr::Number(f64::NAN))
                }
            };
            let goal = match r.goal {
                None => {
                    if r.lower.is_some()
                        || r.upper.is_some()
                        || r.target.is_some()
                        || r.weight.is_some()
                        || r.importance.is_some()
                    {
                        d.at_first(
                            &span,
                            &["lower", "target", "upper", "weight", "importance"],
                            format!("response `{}`: bounds and weights need a `goal`", r.name),
                        );
                    }
                    None
                }
                Some(kind) => {
                    let weight = r.weight.unwrap_or(1.0);
                    let importance = r.importance.unwrap_or(1.0);
                    let positive = |x: f64| x.is_finite() && x > 0.0;
                    if !positive(weight) || !positive(importance) {
                        d.at_first(
                            &span,
                            &["weight", "importance"],
                            format!(
                                "response `{}`: `weight` and `importance` must be positive",
                                r.name
                            ),
                        );
                    }
                    if kind == GoalKind::Target && r.target.is_none() {
                        d.at_key(
                            &span,
                            "goal",
                            format!(
                                "response `{}`: `goal = \"target\"` needs `target = ...`",
                                r.name
                            ),
                        );
                    }
                    let ordered = |a: Option<f64>, b: Option<f64>| match (a, b) {
                        (Some(a), Some(b)) => a < b,
                        _ => true,
                    };
                    if !ordered(r.lower, r.target)
                        || !ordered(r.target, r.upper)
                        || !ordered(r.lower, r.upper)
                    {
                        d.at_first(
                            &span,
                            &["lower", "target", "upper"],
                            format!("response `{}`: need lower < target < upper", r.name),
                        );
                    }
                    Some(Goal {
                        kind,
                        lower: r.lower,
                        target: r.target,
                        upper: r.upper,
                        weight,
                        importance,
                    })
                }
            };
            responses.push(Response {
                name: r.name.clone(),
                source,
                goal,
            });
            spans.push(span);
        }
        // Responses with a `window` are read from `run.windows_s`, which the
        // study sets for every run: a value of the study file's own would be
        // replaced.
        let windowed = responses.iter().find(|r| {
            matches!(
                r.source,
                ResponseSource::Path {
                    window: Some(_),
                    ..
                }
            )
        });
        if let (Some(r), Some(sf)) = (windowed, &raw.fixed) {
            for key in sf
                .get_ref()
                .keys()
                .filter(|k| k.trim() == super::WINDOWS_KEY)
            {
                d.at_key(
                    &sf.span(),
                    key,
                    format!(
                        "[fixed]: `{}` is the study's own while responses have a `window` (response `{}`): give each response its `window` instead",
                        super::WINDOWS_KEY,
                        r.name
                    ),
                );
            }
        }
        if let Some(r) = windowed {
            for sf in &raw.factors {
                let f = sf.get_ref();
                if f.key.trim() == super::WINDOWS_KEY {
                    d.at_key(
                        &sf.span(),
                        "key",
                        format!(
                            "factor `{}`: `{}` is the study's own while responses have a `window` (response `{}`)",
                            f.name,
                            super::WINDOWS_KEY,
                            r.name
                        ),
                    );
                }
            }
        }

        // Expression names and evaluation order (no cycles).
        for (i, r) in responses.iter().enumerate() {
            if let ResponseSource::Expr(e) = &r.source {
                let names: Vec<&str> = responses.iter().map(|g| g.name.as_str()).collect();
                for n in e.names() {
                    if !names.contains(&n.as_str()) {
                        let hint = crate::suggest::closest(&n, &names)
                            .map(|c| format!("did you mean `{c}`? "))
                            .unwrap_or_default();
                        d.at_key(
                            &spans[i],
                            "expr",
                            format!(
                                "response `{}`: expression uses `{n}`, which is not a response ({hint}responses: {})",
                                r.name,
                                names.join(", ")
                            ),
                        );
                    }
                }
            }
        }
        let eval_order = match evaluation_order(&responses) {
            Ok(o) => o,
            Err(name) => {
                d.at(0..0, format!("responses form a cycle through `{name}`"));
                (0..responses.len()).collect()
            }
        };

        // Design.
        let design = raw.design.as_ref().map(|sd| {
            let span = sd.span();
            let rd = sd.get_ref();
            let levels = rd.levels.unwrap_or(2);
            let mut generators = Vec::new();
            // A factor's problem with the design is reported at the factor.
            let at = |i: usize| raw.factors[i].span();
            match rd.kind {
                DesignKind::FullFactorial => {
                    if !(2..=100).contains(&levels) {
                        d.at_key(&span, "levels", format!("`levels = {levels}` must be between 2 and 100"));
                    }
                    let mut count: f64 = 1.0;
                    for (i, f) in factors.iter().enumerate() {
                        count *= f.levels.as_ref().map(|l| l.len()).unwrap_or(levels) as f64;
                        if f.levels.is_none() && f.low.is_none() && !bad_values.contains(&f.name) {
                            d.at(at(i), format!("factor `{}` needs `low`/`high` or `levels` in a full factorial", f.name));
                        }
                    }
                    if count > 1e6 {
                        d.at_key(&span, "kind", format!("the full factorial has {count} points (at most 1000000)"));
                    }
                }
                DesignKind::FractionalFactorial => {
                    // Where each parsed generator is in `generators`.
                    let mut places = Vec::new();
                    match &rd.generators {
                        None => d.at_key(&span, "kind", "a fractional factorial needs `generators = [\"D = ABC\", ...]`"),
                        Some(g) => {
                            for (j, text) in g.iter().enumerate() {
                                match Generator::parse(text, factors.len()) {
                                    Ok(g) => {
                                        generators.push(g);
                                        places.push(j);
                                    }
                                    Err(e) => d.at_element(&span, "generators", j, e),
                                }
                            }
                        }
                    }
                    for (i, f) in factors.iter().enumerate() {
                        if !bad_values.contains(&f.name) && (f.bounds().is_none() || f.levels.as_ref().is_some_and(|l| l.len() != 2)) {
                            d.at_first(&at(i), &["levels", "low", "high"], format!("factor `{}` needs `low`/`high` (or two levels) in a fractional factorial", f.name));
                        }
                    }
                    if let Err((j, e)) = super::design::check_generators(&generators, factors.len()) {
                        d.at_element(&span, "generators", places.get(j).copied().unwrap_or(0), e);
                    }
                }
                DesignKind::LatinHypercube => {
                    let n = rd.points.unwrap_or(0);
                    if !(2..=1_000_000).contains(&n) {
                        d.at_first(&span, &["points", "kind"], "a Latin hypercube needs `points = N` with 2 <= N <= 1000000");
                    }
                    for (i, f) in factors.iter().enumerate() {
                        if f.categories.is_some() {
                            d.at_key(&at(i), "levels", format!("factor `{}` is categorical: a Latin hypercube samples numbers between `low` and `high` (use a full or fractional factorial)", f.name));
                        } else if f.bounds().is_none() && !bad_values.contains(&f.name) {
                            d.at_first(&at(i), &["levels", "low", "high"], format!("factor `{}` needs `low`/`high` in a Latin hypercube", f.name));
                        }
                    }
                }
                DesignKind::OneAtATime => {
                    for (i, f) in factors.iter().enumerate() {
                        if f.categories.is_some() {
                            d.at_key(&at(i), "levels", format!("factor `{}` is categorical: a one-at-a-time design scales a base value (use a full factorial)", f.name));
                        } else if bad_values.contains(&f.name) {
                        } else if let Some(problem) = one_at_a_time_range(f) {
                            // The runs are base × scale: a range or levels
                            // would only be shown, never run.
                            d.at_first(&at(i), &["levels", "low", "high"], problem);
                        } else if f.scale.is_none() {
                            d.at(at(i), format!("factor `{}` needs `scale = [...]` in a one-at-a-time design: multipliers of `base` (given, or the preset's value), e.g. [0.5, 1, 2]", f.name));
                        }
                    }
                }
            }
            if rd.kind != DesignKind::FullFactorial && rd.levels.is_some() {
                d.at_key(&span, "levels", "`levels` belongs to `kind = \"full-factorial\"` (a factor's own levels go in its `[[factors]]` table)");
            }
            if rd.kind != DesignKind::FractionalFactorial && rd.generators.is_some() {
                d.at_key(&span, "generators", "`generators` belongs to `kind = \"fractional-factorial\"`");
            }
            if rd.kind != DesignKind::LatinHypercube && (rd.points.is_some() || rd.seed.is_some()) {
                d.at_first(&span, &["points", "seed"], "`points` and `seed` belong to `kind = \"latin-hypercube\"`");
            }
            DesignSpec {
                kind: rd.kind,
                levels,
                generators,
                points: rd.points.unwrap_or(0),
                seed: rd.seed.unwrap_or(0),
            }
        });
        if factors.is_empty() {
            d.at(0..0, "no `[[factors]]`: a study needs at least one factor");
        }
        if factors.len() > 20 {
            d.at(0..0, format!("{} factors (at most 20)", factors.len()));
        }
        if design.is_none() && raw.optimize.is_none() {
            d.at(0..0, "give a `[design]`, an `[optimize]` section, or both");
        }

        let analysis = match &raw.analysis {
            None => AnalysisSettings {
                alpha: 0.05,
                stepwise: true,
                max_order: None,
            },
            Some(sa) => {
                let a = sa.get_ref();
                let alpha = a.alpha.unwrap_or(0.05);
                if !(alpha > 0.0 && alpha < 1.0) {
                    d.at_key(
                        &sa.span(),
                        "alpha",
                        format!("`alpha = {alpha}` must be between 0 and 1"),
                    );
                }
                if a.max_order == Some(0) {
                    d.at_key(&sa.span(), "max_order", "`max_order` must be at least 1");
                }
                AnalysisSettings {
                    alpha,
                    stepwise: a.stepwise.unwrap_or(true),
                    max_order: a.max_order,
                }
            }
        };
        let desirability = match &raw.desirability {
            None => DesirabilitySettings {
                grid: None,
                verify: true,
            },
            Some(s) => {
                let r = s.get_ref();
                if let Some(g) = r.grid
                    && !(2..=1001).contains(&g)
                {
                    d.at_key(
                        &s.span(),
                        "grid",
                        format!("`grid = {g}` must be between 2 and 1001"),
                    );
                }
                // The grid has grid^k points for k factors.
                let k = factors.len() as i32;
                if let Some(g) = r.grid
                    && (g as f64).powi(k) > MAX_GRID_POINTS
                {
                    let most = (2..=g)
                        .rev()
                        .find(|&n| (n as f64).powi(k) <= MAX_GRID_POINTS)
                        .unwrap_or(2);
                    d.at_key(&s.span(), "grid",
                        format!(
                            "`grid = {g}` with {k} factors is {:.2e} points; at most {MAX_GRID_POINTS:.0e} (grid = {most} or less)",
                            (g as f64).powi(k)
                        ),
                    );
                }
                DesirabilitySettings {
                    grid: r.grid,
                    verify: r.verify.unwrap_or(true),
                }
            }
        };
        let optimize = raw.optimize.as_ref().map(|so| {
            let span = so.span();
            let o = so.get_ref();
            let objective = match responses.iter().position(|r| r.name == o.objective) {
                Some(i) => i,
                None => {
                    d.at_key(&span, "objective", format!("`objective = \"{}\"` is not a response", o.objective));
                    0
                }
            };
            let goal = o.goal.unwrap_or(GoalKind::Minimize);
            if goal == GoalKind::Target {
                d.at_key(&span, "goal", "the direct optimiser minimises or maximises: use `goal = \"minimize\"` or `\"maximize\"`");
            }
            let variables: Vec<usize> = match &o.variables {
                None => (0..factors.len()).collect(),
                Some(v) => v
                    .iter()
                    .filter_map(|n| {
                        let i = factors.iter().position(|f| &f.name == n);
                        if i.is_none() {
                            d.at_key(&span, "variables", format!("`variables`: `{n}` is not a factor"));
                        }
                        i
                    })
                    .collect(),
            };
            if variables.is_empty() {
                d.at_key(&span, "variables", "`variables` is empty");
            }
            for &v in &variables {
                if factors[v].categories.is_some() {
                    d.at(span.clone(), format!("factor `{}` is categorical: the direct optimiser moves numbers (list the numeric factors in `variables`; the factors left out keep the preset's values)", factors[v].name));
                } else if factors[v].bounds().is_none() {
                    d.at(span.clone(), format!("factor `{}` needs bounds (`low`/`high`) to be optimised", factors[v].name));
                }
            }
            if let Some(s) = &o.start
                && s.len() != variables.len() {
                    d.at_key(&span, "start", format!("`start` has {} values for {} variables", s.len(), variables.len()));
                }
            // The search stays inside each variable's range: a start outside
            // it would be moved to the bound, not started from.
            if let Some(s) = o.start.as_ref().filter(|s| s.len() == variables.len()) {
                for (&v, x) in variables.iter().zip(s) {
                    let f = &factors[v];
                    if let Some((lo, hi)) = f.bounds()
                        && !(lo <= *x && *x <= hi)
                    {
                        d.at_key(&span, "start", format!("`start`: {} = {x} is outside its bounds [{lo}, {hi}] (the optimiser searches only between them): give a start inside them, or widen the factor's range", f.name));
                    }
                }
            }
            let max_evaluations = o.max_evaluations.unwrap_or(100);
            if max_evaluations == 0 || max_evaluations > 1_000_000 {
                d.at_key(&span, "max_evaluations", "`max_evaluations` must be between 1 and 1000000");
            }
            let tolerance = o.tolerance.unwrap_or(1e-4);
            if !(tolerance.is_finite() && tolerance > 0.0) {
                d.at_key(&span, "tolerance", "`tolerance` must be positive");
            }
            DirectSpec { objective, goal, variables, start: o.start.clone(), max_evaluations, tolerance }
        });

        if !d.list.is_empty() {
            return Err(fail(d.list));
        }
        let at = |span: Range<usize>| line_column(text, span.start);
        let key_in = |table: &Range<usize>, keys: &[&str]| at(d.key_span(table, keys));
        let positions = Positions {
            preset: at(raw.preset.span()),
            seeds: raw
                .seeds
                .as_ref()
                .map(|s| at(s.span()))
                .or_else(|| raw.repeats.as_ref().map(|r| at(r.span()))),
            fixed: raw.fixed.as_ref().map(|f| at(f.span())),
            fixed_keys: raw
                .fixed
                .iter()
                .flat_map(|f| f.get_ref().keys().map(|k| key_in(&f.span(), &[k.as_str()])))
                .collect(),
            factors: raw.factors.iter().map(|f| at(f.span())).collect(),
            factor_keys: raw
                .factors
                .iter()
                .map(|f| key_in(&f.span(), &["key"]))
                .collect(),
            factor_values: raw
                .factors
                .iter()
                // A one-at-a-time factor's levels are `base × scale`: the
                // scale's entries are what makes a level, so they come first.
                .map(|f| key_in(&f.span(), &["levels", "low", "high", "scale", "base"]))
                .collect(),
            responses: raw.responses.iter().map(|r| at(r.span())).collect(),
        };
        Ok(Study {
            source: text.to_string(),
            hash: study_hash(text),
            file: origin.to_path_buf(),
            origin: origin.to_path_buf(),
            preset,
            factors,
            fixed,
            responses,
            eval_order,
            design,
            seeds,
            analysis,
            desirability,
            optimize,
            positions,
        })
    }

    /// Problems found after parsing (by the preflight, by a run), at their
    /// places in the study file, which is named as the user gave it.
    pub fn error(&self, diagnostics: Vec<Diagnostic>) -> StudyFileError {
        StudyFileError::new(&self.file, diagnostics)
    }

    /// Index of a response by name.
    pub fn response_index(&self, name: &str) -> Option<usize> {
        self.responses.iter().position(|r| r.name == name)
    }
}

/// A diagnostic for a vehicle preset given where a study file belongs (its
/// `[preset]` is a table and it has a `[vehicle]`), or None.
fn vehicle_preset(text: &str) -> Option<Diagnostic> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let preset_table = table.get("preset").is_some_and(toml::Value::is_table);
    if !preset_table && !table.contains_key("vehicle") {
        return None;
    }
    let line = text
        .lines()
        .position(|l| {
            let l = l.trim_start();
            l.starts_with("[preset") || l.starts_with("[vehicle")
        })
        .map_or(1, |i| i + 1);
    Some(Diagnostic {
        line,
        column: 1,
        message: "this looks like a vehicle preset (`[preset]` and `[vehicle]` tables), \
                  not a study file: run a preset with `roadrig run FILE`. A study file names \
                  its base preset with `preset = \"car-quarter.toml\"` and lists \
                  `[[factors]]`, `[[responses]]` and a `[design]` or `[optimize]` \
                  (an example: presets/graduation-doe.toml)"
            .into(),
    })
}

/// Why a factor's `levels` or `low`/`high` have no place in a one-at-a-time
/// design (which runs its base value times each `scale` multiplier), with
/// what to write instead; None without them.
fn one_at_a_time_range(f: &Factor) -> Option<String> {
    let round = |x: f64| format!("{}", (x * 1e6).round() / 1e6);
    let list = |v: Vec<String>| v.join(", ");
    let intro = format!(
        "factor `{}`: a one-at-a-time design runs `base` (given, or the preset's value) times each `scale` multiplier, so",
        f.name
    );
    if let Some(levels) = &f.levels {
        let instead = match f.base.filter(|b| b.is_finite() && *b != 0.0) {
            Some(b) => format!(
                "give them as `scale = [{}]` (multipliers of base = {b})",
                list(levels.iter().map(|v| round(v / b)).collect())
            ),
            None => "give them as `scale` multipliers of `base`".into(),
        };
        return Some(format!("{intro} `levels` would not be run: {instead}"));
    }
    if f.low.is_none() && f.high.is_none() {
        return None;
    }
    let runs = match (&f.scale, f.base) {
        (Some(scale), Some(b)) => format!(
            " (it runs {})",
            list(scale.iter().map(|s| round(s * b)).collect())
        ),
        _ => String::new(),
    };
    Some(format!(
        "{intro} `low`/`high` would not be run{runs}: leave them out, and choose `scale` to cover the range"
    ))
}

/// Why a `window` would not change what `path` reads (it names a member
/// of the whole run's JSON that a window does not recompute), with the
/// windowed member to read instead where there is one; None when the
/// window applies.
fn window_leaves_unchanged(path: &ResponsePath) -> Option<String> {
    let text = path.text.trim();
    let member = match path.segments.first()? {
        PathSegment::Key(k) if WINDOWED_MEMBERS.contains(&k.as_str()) => return None,
        _ if path.segments.len() == 1 => format!("`{text}`"),
        PathSegment::Key(k) => format!("`{text}` (in `{k}`)"),
        PathSegment::Index(i) => format!("`{text}` (in `{i}`)"),
        PathSegment::All => format!("`{text}` (`*`: every member)"),
    };
    let names: Vec<String> = WINDOWED_MEMBERS.iter().map(|m| format!("`{m}`")).collect();
    let (last, rest) = names.split_last()?;
    let intro = format!(
        "a `window` recomputes only {} and {last} of a run's result; {member} is the whole run's with or without it",
        rest.join(", ")
    );
    // The whole-run members whose windowed value is under `metrics`.
    let keys: Option<Vec<&str>> = path
        .segments
        .iter()
        .map(|s| match s {
            PathSegment::Key(k) => Some(k.as_str()),
            _ => None,
        })
        .collect();
    let instead = match keys.as_deref() {
        Some(["energy", "dissipated_j"]) => Some("metrics.energy.dissipated_j"),
        Some(["distance_m"]) => Some("metrics.energy.distance_m"),
        _ => None,
    };
    Some(match instead {
        Some(m) => format!("{intro}: for its value over the window, read `{m}`"),
        None => format!("{intro}: leave `window` out, or read a member the window recomputes"),
    })
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !name.chars().next().is_some_and(|c| c.is_ascii_digit())
}

/// The preset file as a TOML document.
pub fn read_preset(path: &Path) -> Result<toml_edit::DocumentMut, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    text.parse::<toml_edit::DocumentMut>()
        .map_err(|e| format!("cannot parse {}: {e}", path.display()))
}

/// The base preset as every run has it before the factors: the file, then
/// its load case (the one `[fixed]` chooses with `"preset.load_case"`, else
/// the preset's own `[preset] load_case`), then the `[fixed]` overrides, in
/// the order the preset applies them (`preset::load_str`). A value that
/// cannot be set is left out here: the check before the first run reports
/// it.
fn preset_before_factors(
    path: &Path,
    fixed: &[(String, toml_edit::Value)],
) -> Result<toml_edit::DocumentMut, String> {
    let mut doc = read_preset(path)?;
    let chosen = fixed
        .iter()
        .rev()
        .find(|(k, _)| k.trim() == LOAD_CASE_KEY)
        .map(|(_, v)| {
            v.as_str()
                .map_or_else(|| v.to_string().trim().to_string(), str::to_string)
        });
    let own = || {
        doc.get("preset")
            .and_then(|p| p.get("load_case"))
            .and_then(|v| v.as_str())
            .map(str::to_string)
    };
    if let Some(case) = chosen.or_else(own) {
        let entries: Vec<(String, toml_edit::Value)> = doc
            .get("load_cases")
            .and_then(|t| t.get(&case))
            .and_then(|t| t.as_table_like())
            .map(|t| {
                t.iter()
                    .filter_map(|(k, v)| v.as_value().map(|v| (k.to_string(), v.clone())))
                    .collect()
            })
            .unwrap_or_default();
        for (k, v) in entries {
            let _ = crate::preset::set_path(&mut doc, &k, toml_edit::Item::Value(v));
        }
    }
    for (k, v) in fixed {
        let _ = crate::preset::set_path(&mut doc, k, toml_edit::Item::Value(v.clone()));
    }
    Ok(doc)
}

/// The preset key that chooses a load case.
const LOAD_CASE_KEY: &str = "preset.load_case";

/// Reads a number at a dotted key (`a.b.c`) of a TOML document.
pub fn read_dotted(doc: &toml_edit::DocumentMut, key: &str) -> Option<f64> {
    let mut item: &toml_edit::Item = doc.as_item();
    for part in key.split('.') {
        item = item.get(part)?;
    }
    let value = item.as_value()?;
    value
        .as_float()
        .or_else(|| value.as_integer().map(|i| i as f64))
}

/// Topological order of responses (expressions after what they use); on a
/// cycle, the name of a response on it.
fn evaluation_order(responses: &[Response]) -> Result<Vec<usize>, String> {
    let n = responses.len();
    let deps: Vec<Vec<usize>> = responses
        .iter()
        .map(|r| match &r.source {
            ResponseSource::Expr(e) => e
                .names()
                .iter()
                .filter_map(|name| responses.iter().position(|g| &g.name == name))
                .collect(),
            ResponseSource::Path { .. } => vec![],
        })
        .collect();
    // 0 = unvisited, 1 = in progress, 2 = done.
    let mut state = vec![0u8; n];
    let mut order = Vec::with_capacity(n);
    fn visit(
        i: usize,
        deps: &[Vec<usize>],
        state: &mut [u8],
        order: &mut Vec<usize>,
    ) -> Result<(), usize> {
        match state[i] {
            2 => return Ok(()),
            1 => return Err(i),
            _ => {}
        }
        state[i] = 1;
        for &j in &deps[i] {
            visit(j, deps, state, order)?;
        }
        state[i] = 2;
        order.push(i);
        Ok(())
    }
    for i in 0..n {
        visit(i, &deps, &mut state, &mut order).map_err(|j| responses[j].name.clone())?;
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
preset = "base.toml"
seeds = [1, 2]

[design]
kind = "full-factorial"

[[factors]]
name = "a"
key = "x.a"
low = 1.0
high = 2.0

[[responses]]
name = "y"
path = "tyres.0.p2p_n"

[[responses]]
name = "j"
expr = "y / 2"
goal = "minimize"
"#;

    #[test]
    fn parses_a_good_file() {
        let s = Study::parse(GOOD, Path::new("/tmp/s/study.toml")).unwrap();
        assert_eq!(s.preset, Path::new("/tmp/s/base.toml"));
        assert_eq!(s.seeds, vec![Some(1), Some(2)]);
        assert_eq!(s.eval_order, vec![0, 1]);
        assert_eq!(s.hash.len(), 64);
        // A comment, blank lines or another layout leave the hash; a value does not.
        let commented = format!("# a note\n\n{}", GOOD.replace(" = ", "   =   "));
        assert_eq!(study_hash(&commented), s.hash);
        assert_ne!(study_hash(&GOOD.replace("1.0", "1.5")), s.hash);
    }

    #[test]
    fn unknown_key_has_line_and_column() {
        let bad = GOOD.replace("low = 1.0", "lowe = 1.0");
        let e = Study::parse(&bad, Path::new("study.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("study.toml:11:1: error: unknown field `lowe`"),
            "{msg}"
        );
    }

    #[test]
    fn reports_every_problem() {
        let bad = GOOD
            .replace("high = 2.0", "high = 0.5")
            .replace("y / 2", "z / 2");
        let e = Study::parse(&bad, Path::new("study.toml")).unwrap_err();
        assert_eq!(e.diagnostics.len(), 2, "{e}");
        assert!(e.to_string().contains("need low < high"));
        assert!(e.to_string().contains("`z`, which is not a response"));
    }

    /// Two factors on one key, and a desirability grid past its cap, are
    /// refused with the factor's or the table's line.
    #[test]
    fn shared_factor_keys_and_oversized_grids_are_errors() {
        let two = GOOD.replace(
            "[[responses]]\nname = \"y\"",
            "[[factors]]\nname = \"b\"\nkey = \"x.a\"\nlow = 3.0\nhigh = 4.0\n\n[[responses]]\nname = \"y\"",
        );
        let e = Study::parse(&two, Path::new("study.toml")).unwrap_err();
        assert!(
            e.to_string()
                .contains("factor `b`: key `x.a` is already factor `a`'s"),
            "{e}"
        );
        let grid = format!("{GOOD}\n[desirability]\ngrid = 1001\n");
        assert!(
            Study::parse(&grid, Path::new("study.toml")).is_ok(),
            "one factor: 1001 points"
        );
        let many = (0..3).fold(GOOD.to_string(), |s, i| {
            s.replace(
                "[[responses]]\nname = \"y\"",
                &format!("[[factors]]\nname = \"f{i}\"\nkey = \"x.f{i}\"\nlow = 0.0\nhigh = 1.0\n\n[[responses]]\nname = \"y\""),
            )
        });
        let e = Study::parse(
            &format!("{many}\n[desirability]\ngrid = 300\n"),
            Path::new("study.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("`grid = 300` with 4 factors"), "{e}");
        assert!(e.to_string().contains("grid = 47 or less"), "{e}");
    }

    #[test]
    fn cycle_is_an_error() {
        let bad = GOOD.replace("path = \"tyres.0.p2p_n\"", "expr = \"j * 2\"");
        let e = Study::parse(&bad, Path::new("study.toml")).unwrap_err();
        assert!(e.to_string().contains("cycle"), "{e}");
    }

    #[test]
    fn dotted_key_reads_preset_value() {
        let doc: toml_edit::DocumentMut = "[vehicle.springs.suspension]\nstiffness_npm = 19000\n"
            .parse()
            .unwrap();
        assert_eq!(
            read_dotted(&doc, "vehicle.springs.suspension.stiffness_npm"),
            Some(19000.0)
        );
        assert_eq!(read_dotted(&doc, "vehicle.springs.x"), None);
    }
}
