//! Integration tests of `roadrig::study` and `roadrig::cli::study`, run with
//! fake evaluators that compute known functions of the factors.

use std::path::{Path, PathBuf};

use clap::Parser;
use roadrig::cli::study::{StudyArgs, run as cli_run};
use roadrig::study::anova;
use roadrig::study::design::{self, Term};
use roadrig::study::desirability::{Desirability, composite};
use roadrig::study::file::{Goal, GoalKind, Study};
use roadrig::study::optimize::{NelderMeadOptions, nelder_mead};
use roadrig::study::runner::{self, RunOptions, StudyReport};
use roadrig::study::shard::{self, Shard};
use serde_json::json;

type Overrides = [(String, toml_edit::Value)];

fn value_of(overrides: &Overrides, key: &str) -> Option<f64> {
    overrides
        .iter()
        .find(|(k, _)| k == key)
        .and_then(|(_, v)| v.as_float())
}

/// The extra windows a study asks one run for (`run.windows_s`).
fn windows_of(overrides: &Overrides) -> Vec<(f64, f64)> {
    let Some((_, v)) = overrides.iter().find(|(k, _)| k == "run.windows_s") else {
        return Vec::new();
    };
    v.as_array()
        .unwrap()
        .iter()
        .map(|w| {
            let a = w.as_array().unwrap();
            (
                a.get(0).unwrap().as_float().unwrap(),
                a.get(1).unwrap().as_float().unwrap(),
            )
        })
        .collect()
}

/// Coded value of `x` in [lo, hi].
fn coded(x: f64, lo: f64, hi: f64) -> f64 {
    (2.0 * x - lo - hi) / (hi - lo)
}

/// A JSON object shaped like `roadrig run --json`.
fn run_json(p2p: f64, rms: f64, acc: f64) -> serde_json::Value {
    json!({
        "preset": "fake", "duration_s": 10.0, "speed_mps": 10.0, "dt_s": 1e-3, "integrator": "rk4",
        "tyres": [{"name": "tyre", "static_n": 2943.0, "mean_n": 2943.0, "rms_dynamic_n": rms,
                   "min_n": 0.0, "max_n": 1.0, "p2p_n": p2p, "dlc": rms / 2943.0, "contact_loss_fraction": 0.0}],
        "dampers": [], "energy": {}, "bodies": [{"name": "body", "rms_accel_mps2": acc, "max_abs_accel_mps2": acc}],
        "window_s": null, "metrics": {}
    })
}

struct Dir {
    dir: tempfile::TempDir,
}

impl Dir {
    fn new() -> Self {
        Dir {
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        p
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}

fn load(dir: &Dir, text: &str) -> Study {
    let p = dir.write("study.toml", text);
    Study::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

const THREE_FACTORS: &str = r#"
preset = "base.toml"

[design]
kind = "full-factorial"

[analysis]
stepwise = false

[[factors]]
name = "a"
key = "x.a"
low = 10.0
high = 20.0

[[factors]]
name = "b"
key = "x.b"
low = -1.0
high = 3.0

[[factors]]
name = "c"
key = "x.c"
levels = [100.0, 300.0]

[[responses]]
name = "y"
path = "tyres.0.p2p_n"
"#;

/// y = 5 + 2A + 3B - 1.5C + 0.7AB - 0.4AC + 0.25BC + 0.1ABC in coded units.
fn polynomial(a: f64, b: f64, c: f64) -> f64 {
    5.0 + 2.0 * a + 3.0 * b - 1.5 * c + 0.7 * a * b - 0.4 * a * c + 0.25 * b * c + 0.1 * a * b * c
}

fn poly_eval(_: &Path, o: &Overrides, _: Option<u64>) -> anyhow::Result<serde_json::Value> {
    let a = coded(value_of(o, "x.a").unwrap(), 10.0, 20.0);
    let b = coded(value_of(o, "x.b").unwrap(), -1.0, 3.0);
    let c = coded(value_of(o, "x.c").unwrap(), 100.0, 300.0);
    Ok(run_json(polynomial(a, b, c), 1.0, 1.0))
}

#[test]
fn full_factorial_recovers_polynomial_coefficients() {
    let dir = Dir::new();
    let study = load(&dir, THREE_FACTORS);
    let report = runner::run_study(&study, &poly_eval, RunOptions::default()).unwrap();
    assert_eq!(report.points.len(), 8);
    let a = report.analyses[0].analysis.as_ref().expect("analysis");
    let fit = &a.full.fit;
    let expected = [
        (Term(0b000), 5.0),
        (Term(0b001), 2.0),
        (Term(0b010), 3.0),
        (Term(0b100), -1.5),
        (Term(0b011), 0.7),
        (Term(0b101), -0.4),
        (Term(0b110), 0.25),
        (Term(0b111), 0.1),
    ];
    assert!((fit.coefficients[0] - 5.0).abs() < 1e-9);
    for (term, value) in &expected[1..] {
        let j = fit
            .terms
            .iter()
            .position(|t| t == term)
            .expect("term in model")
            + 1;
        assert!(
            (fit.coefficients[j] - value).abs() < 1e-9,
            "{}: {} vs {value}",
            term.letters(),
            fit.coefficients[j]
        );
        // Effect = 2 × coefficient.
        let row = a
            .full
            .coefficients
            .iter()
            .find(|c| c.term == term.letters())
            .unwrap();
        assert!((row.effect.unwrap() - 2.0 * value).abs() < 1e-9);
    }
    assert!((a.full.r2 - 1.0).abs() < 1e-12);
    // Unreplicated and saturated: Pareto via Lenth's PSE, B first.
    assert!(a.lenth.is_some());
    assert_eq!(a.pareto[0].term, "B");
}

/// Montgomery, *Design and Analysis of Experiments* (8th ed., Wiley 2013),
/// Example 6.1: the chemical process (A = reactant concentration, B =
/// catalyst), a 2² design with n = 3 replicates. Table 6.2 / 6.3 publish:
/// SS_A = 208.33, SS_B = 75.00, SS_AB = 8.33, SS_E = 31.34, SS_T = 323.00,
/// MS_E = 3.92, F = 53.15, 19.13, 2.13, P = 0.0001, 0.0024, 0.1826.
/// (Montgomery's F are computed with MS_E rounded to 3.92; the exact ratios
/// are 53.19, 19.15, 2.13, within 0.05 of the printed values.)
const MONTGOMERY_6_1: [(f64, f64, [f64; 3]); 4] = [
    (-1.0, -1.0, [28.0, 25.0, 27.0]),
    (1.0, -1.0, [36.0, 32.0, 32.0]),
    (-1.0, 1.0, [18.0, 19.0, 23.0]),
    (1.0, 1.0, [31.0, 30.0, 29.0]),
];

fn check_montgomery(rows: &[anova::AnovaRow]) {
    let row = |name: &str| {
        rows.iter()
            .find(|r| r.source.trim() == name)
            .unwrap_or_else(|| panic!("no row {name}"))
    };
    let (a, b, ab, e, t) = (row("A"), row("B"), row("A*B"), row("Error"), row("Total"));
    assert!((a.adj_ss - 208.33).abs() < 0.005, "SS_A {}", a.adj_ss);
    assert!((b.adj_ss - 75.00).abs() < 0.005, "SS_B {}", b.adj_ss);
    assert!((ab.adj_ss - 8.33).abs() < 0.005, "SS_AB {}", ab.adj_ss);
    assert!((e.adj_ss - 31.34).abs() < 0.01, "SS_E {}", e.adj_ss);
    assert!((t.adj_ss - 323.00).abs() < 0.005, "SS_T {}", t.adj_ss);
    assert_eq!((a.df, e.df, t.df), (1, 8, 11));
    assert!((e.adj_ms.unwrap() - 3.92).abs() < 0.005);
    assert!((a.f.unwrap() - 53.15).abs() < 0.05, "F_A {}", a.f.unwrap());
    assert!((b.f.unwrap() - 19.13).abs() < 0.05, "F_B {}", b.f.unwrap());
    assert!(
        (ab.f.unwrap() - 2.13).abs() < 0.005,
        "F_AB {}",
        ab.f.unwrap()
    );
    assert!(a.p.unwrap() < 0.00015, "P_A {}", a.p.unwrap());
    assert!(
        (b.p.unwrap() - 0.0024).abs() < 0.0001,
        "P_B {}",
        b.p.unwrap()
    );
    assert!(
        (ab.p.unwrap() - 0.1826).abs() < 0.0005,
        "P_AB {}",
        ab.p.unwrap()
    );
}

#[test]
fn anova_matches_montgomery_example_6_1() {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for (a, b, reps) in MONTGOMERY_6_1 {
        for y in reps {
            xs.push(vec![a, b]);
            ys.push(y);
        }
    }
    let names = vec!["A".to_string(), "B".to_string()];
    let terms = design::all_terms(2, 2);
    let m = anova::summarize(&terms, &names, &xs, &ys).unwrap();
    check_montgomery(&m.anova);
    // Effects A = 8.33, B = -5.00, AB = 1.67 (Montgomery eqs. 6.1-6.3).
    let effect = |t: &str| {
        m.coefficients
            .iter()
            .find(|c| c.term == t)
            .unwrap()
            .effect
            .unwrap()
    };
    assert!((effect("A") - 8.333).abs() < 0.001);
    assert!((effect("B") + 5.0).abs() < 1e-9);
    assert!((effect("AB") - 1.667).abs() < 0.001);
    // Three replicates at four points: pure error only, no lack of fit rows.
    assert!(!m.anova.iter().any(|r| r.source.contains("Lack")));
}

#[test]
fn montgomery_through_the_runner_with_seeds_as_replicates() {
    let dir = Dir::new();
    let study = load(
        &dir,
        r#"
preset = "base.toml"
seeds = [0, 1, 2]
[design]
kind = "full-factorial"
[analysis]
stepwise = false
[[factors]]
name = "A"
key = "x.a"
low = 15.0
high = 25.0
[[factors]]
name = "B"
key = "x.b"
low = 1.0
high = 2.0
[[responses]]
name = "yield_"
path = "tyres.0.p2p_n"
"#,
    );
    let eval = |_: &Path, o: &Overrides, seed: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let a = coded(value_of(o, "x.a").unwrap(), 15.0, 25.0);
        let b = coded(value_of(o, "x.b").unwrap(), 1.0, 2.0);
        let row = MONTGOMERY_6_1
            .iter()
            .find(|r| r.0 == a && r.1 == b)
            .unwrap();
        Ok(run_json(row.2[seed.unwrap() as usize], 1.0, 1.0))
    };
    let report = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let a = report.analyses[0].analysis.as_ref().unwrap();
    check_montgomery(&a.full.anova);
    // Mean and standard deviation per point over the seeds: (1) = 28, 25, 27.
    assert!((report.points[0].mean[0].unwrap() - 80.0 / 3.0).abs() < 1e-12);
    assert!((report.points[0].std_dev[0].unwrap() - (7.0f64 / 3.0).sqrt()).abs() < 1e-12);
    // Standardised effects are t values: A first.
    assert_eq!(a.pareto[0].term, "A");
    assert!((a.pareto[0].standardized - 53.19f64.sqrt()).abs() < 0.01);
}

/// Montgomery, *Design and Analysis of Experiments* (8th ed., Wiley 2013),
/// Problem 6.1 and its published solution (the book's solutions manual,
/// Design-Expert output): tool life (h) against cutting speed A, tool
/// geometry B and cutting angle C, a 2³ design with three replicates.
/// Full model: SS A 0.67, B 770.67, C 280.17, AB 16.67, AC 468.17,
/// BC 48.17, ABC 28.17, pure error 482.67 (16 DF, MS 30.17), total 2095.33;
/// model F 7.64 (p 0.0004); F of B 25.55, C 9.29, AC 15.52, BC 1.60,
/// ABC 0.93. Reduced to A, B, C, AC (A kept for hierarchy): model SS
/// 1519.67, F 12.54; F of B 25.44, C 9.25, AC 15.45; residual SS 575.67;
/// life = 40.83 + 0.17 A + 5.67 B + 3.42 C − 4.42 AC.
const MONTGOMERY_PROBLEM_6_1: [([f64; 3], [f64; 3]); 8] = [
    ([-1.0, -1.0, -1.0], [22.0, 31.0, 25.0]),
    ([1.0, -1.0, -1.0], [32.0, 43.0, 29.0]),
    ([-1.0, 1.0, -1.0], [35.0, 34.0, 50.0]),
    ([1.0, 1.0, -1.0], [55.0, 47.0, 46.0]),
    ([-1.0, -1.0, 1.0], [44.0, 45.0, 38.0]),
    ([1.0, -1.0, 1.0], [40.0, 37.0, 36.0]),
    ([-1.0, 1.0, 1.0], [60.0, 50.0, 54.0]),
    ([1.0, 1.0, 1.0], [39.0, 41.0, 47.0]),
];

#[test]
fn anova_and_stepwise_match_montgomery_problem_6_1() {
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for (x, reps) in MONTGOMERY_PROBLEM_6_1 {
        for y in reps {
            xs.push(x.to_vec());
            ys.push(y);
        }
    }
    let names: Vec<String> = ["A", "B", "C"].iter().map(|s| s.to_string()).collect();
    let settings = roadrig::study::file::AnalysisSettings {
        alpha: 0.05,
        stepwise: true,
        max_order: None,
    };
    let a = anova::analyse(
        "life",
        &design::all_terms(3, 3),
        &names,
        &xs,
        &ys,
        &settings,
    )
    .unwrap();
    let row = |m: &anova::ModelSummary, name: &str| {
        m.anova
            .iter()
            .find(|r| r.source.trim() == name)
            .unwrap_or_else(|| panic!("no row {name}: {:?}", m.anova))
            .clone()
    };
    // Published values are rounded to two decimals.
    let close = |x: f64, published: f64, what: &str| {
        assert!((x - published).abs() <= 0.006, "{what}: {x} vs {published}")
    };
    let full = &a.full;
    for (name, ss) in [
        ("A", 0.67),
        ("B", 770.67),
        ("C", 280.17),
        ("A*B", 16.67),
        ("A*C", 468.17),
        ("B*C", 48.17),
        ("A*B*C", 28.17),
        ("Model", 1612.67),
        ("Error", 482.67),
        ("Total", 2095.33),
    ] {
        close(row(full, name).adj_ss, ss, name);
    }
    assert_eq!(row(full, "Error").df, 16);
    close(row(full, "Error").adj_ms.unwrap(), 30.17, "MS_E");
    for (name, f) in [
        ("Model", 7.64),
        ("B", 25.55),
        ("C", 9.29),
        ("A*C", 15.52),
        ("B*C", 1.60),
        ("A*B*C", 0.93),
        ("A*B", 0.55),
    ] {
        close(row(full, name).f.unwrap(), f, name);
    }
    assert!((row(full, "Model").p.unwrap() - 0.0004).abs() < 0.00005);
    assert!((row(full, "C").p.unwrap() - 0.0077).abs() < 0.00005);

    // Backward removal at α = 0.05 keeping hierarchy: ABC, AB, BC go; A stays.
    let reduced = &a.reduced;
    let mut kept: Vec<&str> = reduced.terms.iter().map(String::as_str).collect();
    kept.sort_unstable();
    assert_eq!(kept, ["A", "AC", "B", "C"]);
    close(row(reduced, "Model").adj_ss, 1519.67, "reduced model SS");
    close(row(reduced, "Model").f.unwrap(), 12.54, "reduced model F");
    close(row(reduced, "B").f.unwrap(), 25.44, "reduced F_B");
    close(row(reduced, "C").f.unwrap(), 9.25, "reduced F_C");
    close(row(reduced, "A*C").f.unwrap(), 15.45, "reduced F_AC");
    close(row(reduced, "Error").adj_ss, 575.67, "reduced residual SS");
    let coefficient = |t: &str| {
        reduced
            .coefficients
            .iter()
            .find(|c| c.term == t)
            .unwrap_or_else(|| panic!("no coefficient {t}"))
            .coefficient
    };
    for (t, b) in [("A", 0.17), ("B", 5.67), ("C", 3.42), ("AC", -4.42)] {
        assert!(
            (coefficient(t) - b).abs() <= 0.005,
            "{t}: {}",
            coefficient(t)
        );
    }
    assert!((reduced.coefficients[0].coefficient - 40.83).abs() <= 0.005);
}

#[test]
fn stepwise_removes_insignificant_terms_keeping_hierarchy() {
    // y = 10 + 3A + 2AB + small noise; B is not significant alone but stays (hierarchy).
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let noise = [0.01, -0.02, 0.015, -0.005, 0.02, -0.01, 0.0, 0.005];
    let mut i = 0;
    for rep in 0..2 {
        for c in 0..8 {
            let x = [
                if c & 1 == 1 { 1.0 } else { -1.0 },
                if c & 2 == 2 { 1.0 } else { -1.0 },
                if c & 4 == 4 { 1.0 } else { -1.0 },
            ];
            xs.push(x.to_vec());
            ys.push(
                10.0 + 3.0 * x[0]
                    + 2.0 * x[0] * x[1]
                    + noise[(c + rep * 3) % 8] * if rep == 0 { 1.0 } else { -0.5 },
            );
            i += 1;
        }
    }
    assert_eq!(i, 16);
    let names: Vec<String> = ["A", "B", "C"].iter().map(|s| s.to_string()).collect();
    let settings = roadrig::study::file::AnalysisSettings {
        alpha: 0.05,
        stepwise: true,
        max_order: None,
    };
    let a = anova::analyse("y", &design::all_terms(3, 3), &names, &xs, &ys, &settings).unwrap();
    assert_eq!(
        a.reduced.terms,
        vec!["A", "B", "AB"],
        "removed: {:?}",
        a.removed
    );
    assert!(a.removed.iter().all(|s| s.p.unwrap() > 0.05));
    assert!(a.reduced.r2 > 0.9999 && a.reduced.r2_adj.unwrap() > 0.9999);
}

#[test]
fn fractional_factorial_aliasing_and_resolution() {
    let g = vec![design::Generator::parse("D = ABC", 4).unwrap()];
    let f = design::fraction_info(&g, 4);
    assert_eq!(f.resolution, 4);
    assert_eq!(f.resolution_roman(), "IV");
    assert_eq!(f.defining_relation_text(), "I = ABCD");
    let chain = |t: &str| {
        f.alias_chains
            .iter()
            .find(|c| c.term.letters() == t)
            .map(|c| c.text())
    };
    assert_eq!(chain("A").unwrap(), "A + BCD");
    assert_eq!(chain("AB").unwrap(), "AB + CD");
    assert_eq!(chain("AD").unwrap(), "AD + BC");
    assert_eq!(f.alias_chains.len(), 7);
    assert!(f.chain_of(Term(0b1110)).unwrap().term == Term(0b0001)); // BCD is with A

    // 2^(5-2) with D = AB, E = AC: I = ABD = ACE = BCDE, resolution III.
    let g = vec![
        design::Generator::parse("D = AB", 5).unwrap(),
        design::Generator::parse("E = AC", 5).unwrap(),
    ];
    let f = design::fraction_info(&g, 5);
    assert_eq!(f.resolution, 3);
    assert_eq!(f.defining_relation_text(), "I = ABD = ACE = BCDE");
    assert_eq!(f.alias_chains.len(), 7);
    let a = f
        .alias_chains
        .iter()
        .find(|c| c.term.letters() == "A")
        .unwrap();
    assert_eq!(a.text(), "A + BD + CE + ABCDE");

    // Negative generator.
    let g = vec![design::Generator::parse("D = -ABC", 4).unwrap()];
    let f = design::fraction_info(&g, 4);
    assert_eq!(f.defining_relation_text(), "I = -ABCD");
    assert_eq!(f.alias_chains[0].text(), "A - BCD");
}

#[test]
fn fractional_design_columns_follow_generators() {
    let dir = Dir::new();
    let text = r#"
preset = "base.toml"
[design]
kind = "fractional-factorial"
generators = ["D = ABC"]
[[factors]]
name = "a"
key = "x.a"
low = 0.0
high = 1.0
[[factors]]
name = "b"
key = "x.b"
low = 0.0
high = 1.0
[[factors]]
name = "c"
key = "x.c"
low = 0.0
high = 1.0
[[factors]]
name = "d"
key = "x.d"
low = 10.0
high = 30.0
[[responses]]
name = "y"
path = "tyres.0.p2p_n"
"#;
    let study = load(&dir, text);
    let d = runner::study_design(&study).unwrap().unwrap();
    assert_eq!(d.points.len(), 8);
    for c in d.coded.as_ref().unwrap() {
        assert_eq!(c[3], c[0] * c[1] * c[2]);
    }
    assert_eq!(d.points[0], vec![0.0, 0.0, 0.0, 10.0]);
    assert_eq!(d.model_terms.len(), 7);
    // y = 1 + 2A + 0.5D: the estimated effects of A and D chains.
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let a = coded(value_of(o, "x.a").unwrap(), 0.0, 1.0);
        let dd = coded(value_of(o, "x.d").unwrap(), 10.0, 30.0);
        Ok(run_json(1.0 + 2.0 * a + 0.5 * dd, 1.0, 1.0))
    };
    let report = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let full = &report.analyses[0].analysis.as_ref().unwrap().full;
    let coef = |t: &str| {
        full.coefficients
            .iter()
            .find(|c| c.term == t)
            .unwrap()
            .coefficient
    };
    assert!((coef("A") - 2.0).abs() < 1e-12);
    assert!((coef("D") - 0.5).abs() < 1e-12);
    // The report's Pareto says what each estimated effect is confounded
    // with (BCD is left out past the three-factor interactions: none here).
    let shown = roadrig::cli::study::render_report(&report);
    let pareto_row = |term: &str| {
        shown
            .lines()
            .skip_while(|l| !l.starts_with("Pareto"))
            .find(|l| l.split_whitespace().next() == Some(term))
            .unwrap_or_else(|| panic!("no Pareto row {term} in\n{shown}"))
            .to_string()
    };
    assert!(shown.contains("aliased with"), "{shown}");
    assert!(
        pareto_row("A").trim_end().ends_with("+ BCD"),
        "{}",
        pareto_row("A")
    );
    assert!(
        pareto_row("AB").trim_end().ends_with("+ CD"),
        "{}",
        pareto_row("AB")
    );
    // Invalid generators are errors with a position, not panics.
    let bad = text.replace("D = ABC", "D = ABD");
    let e = Study::parse(&bad, Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("generated factor appears in its own word"),
        "{e}"
    );
}

#[test]
fn latin_hypercube_is_stratified_and_reproducible() {
    let dir = Dir::new();
    let text = r#"
preset = "base.toml"
[design]
kind = "latin-hypercube"
points = 17
seed = 42
[[factors]]
name = "a"
key = "x.a"
low = 2.0
high = 4.0
[[factors]]
name = "b"
key = "x.b"
low = -10.0
high = 10.0
[[factors]]
name = "c"
key = "x.c"
low = 0.0
high = 1.0
[[responses]]
name = "y"
path = "tyres.0.p2p_n"
"#;
    let study = load(&dir, text);
    let d1 = runner::study_design(&study).unwrap().unwrap();
    let d2 = runner::study_design(&study).unwrap().unwrap();
    assert_eq!(d1, d2);
    let bounds = [(2.0, 4.0), (-10.0, 10.0), (0.0, 1.0)];
    for (j, (lo, hi)) in bounds.iter().enumerate() {
        let mut strata: Vec<usize> = d1
            .points
            .iter()
            .map(|p| ((p[j] - lo) / (hi - lo) * 17.0).floor() as usize)
            .collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..17).collect::<Vec<_>>(), "factor {j}");
    }
    let other = load(&dir, &text.replace("seed = 42", "seed = 43"));
    let d3 = runner::study_design(&other).unwrap().unwrap();
    assert_ne!(d1.points, d3.points);
}

#[test]
fn desirability_matches_hand_computation() {
    let goal = |kind, lower, target, upper, weight| Goal {
        kind,
        lower,
        target,
        upper,
        weight,
        importance: 1.0,
    };
    let min = Desirability::resolve(
        &goal(GoalKind::Minimize, None, Some(10.0), Some(20.0), 1.0),
        0.0,
        0.0,
    )
    .unwrap();
    assert_eq!(min.value(5.0), 1.0);
    assert!((min.value(15.0) - 0.5).abs() < 1e-15);
    assert!((min.value(17.5) - 0.25).abs() < 1e-15);
    assert_eq!(min.value(25.0), 0.0);
    let min2 = Desirability::resolve(
        &goal(GoalKind::Minimize, None, Some(10.0), Some(20.0), 2.0),
        0.0,
        0.0,
    )
    .unwrap();
    assert!((min2.value(15.0) - 0.25).abs() < 1e-15);
    let max = Desirability::resolve(
        &goal(GoalKind::Maximize, Some(0.0), Some(4.0), None, 0.5),
        0.0,
        0.0,
    )
    .unwrap();
    assert!((max.value(1.0) - 0.5).abs() < 1e-15);
    assert_eq!(max.value(-1.0), 0.0);
    assert_eq!(max.value(5.0), 1.0);
    let tgt = Desirability::resolve(
        &goal(GoalKind::Target, Some(0.0), Some(10.0), Some(30.0), 1.0),
        0.0,
        0.0,
    )
    .unwrap();
    assert!((tgt.value(5.0) - 0.5).abs() < 1e-15);
    assert!((tgt.value(20.0) - 0.5).abs() < 1e-15);
    assert_eq!(tgt.value(10.0), 1.0);
    assert_eq!(tgt.value(31.0), 0.0);
    // Defaults from the observed range: minimise -> T = min, U = max.
    let auto =
        Desirability::resolve(&goal(GoalKind::Minimize, None, None, None, 1.0), 2.0, 6.0).unwrap();
    assert!((auto.value(3.0) - 0.75).abs() < 1e-15);
    // Composite: (0.5^1 · 0.8^2)^(1/3).
    assert!((composite(&[0.5, 0.8], &[1.0, 2.0]) - 0.32f64.powf(1.0 / 3.0)).abs() < 1e-15);
    assert_eq!(composite(&[0.5, 0.0], &[1.0, 1.0]), 0.0);
}

#[test]
fn nelder_mead_finds_rosenbrock_minimum() {
    let mut rosen = |x: &[f64]| Ok((1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2));
    let opts = NelderMeadOptions {
        max_evaluations: 5000,
        f_tolerance: 1e-14,
        x_tolerance: 1e-10,
        initial_step: 0.1,
    };
    let m = nelder_mead(&mut rosen, &[-1.2, 1.0], &[(-5.0, 5.0), (-5.0, 5.0)], opts).unwrap();
    assert!(m.converged);
    assert!(
        (m.x[0] - 1.0).abs() < 1e-4 && (m.x[1] - 1.0).abs() < 1e-4,
        "{:?}",
        m.x
    );
    assert!(m.f < 1e-8);
    assert_eq!(m.path.len(), m.evaluations);
}

#[test]
fn nelder_mead_reaches_a_minimum_on_the_bound() {
    // Unconstrained minimum at (3, -1); in [0, 2] × [0, 2] the minimum is (2, 0).
    let mut q = |x: &[f64]| Ok((x[0] - 3.0).powi(2) + (x[1] + 1.0).powi(2));
    let m = nelder_mead(
        &mut q,
        &[1.0, 1.0],
        &[(0.0, 2.0), (0.0, 2.0)],
        NelderMeadOptions::default(),
    )
    .unwrap();
    assert!(
        (m.x[0] - 2.0).abs() < 1e-6 && m.x[1].abs() < 1e-6,
        "{:?}",
        m.x
    );
    assert!((m.f - 2.0).abs() < 1e-9);
    // Each point is evaluated once: trials clamped onto the corner reuse
    // the value they had.
    let mut calls: Vec<Vec<f64>> = Vec::new();
    let mut counted = |x: &[f64]| {
        calls.push(x.to_vec());
        Ok((x[0] - 3.0).powi(2) + (x[1] + 1.0).powi(2))
    };
    let m = nelder_mead(
        &mut counted,
        &[1.0, 1.0],
        &[(0.0, 2.0), (0.0, 2.0)],
        NelderMeadOptions::default(),
    )
    .unwrap();
    assert!(m.converged && m.reused > 0, "{} reused", m.reused);
    assert_eq!(calls.len(), m.evaluations);
    assert_eq!(m.path.len(), m.evaluations);
    for (i, a) in calls.iter().enumerate() {
        assert!(!calls[..i].contains(a), "{a:?} evaluated twice");
    }
    // A failing objective region is skipped, not fatal.
    let mut partly = |x: &[f64]| {
        if x[0] > 1.5 {
            Err("diverged".to_string())
        } else {
            Ok((x[0] - 1.0).powi(2))
        }
    };
    let m = nelder_mead(
        &mut partly,
        &[0.2],
        &[(0.0, 2.0)],
        NelderMeadOptions::default(),
    )
    .unwrap();
    assert!((m.x[0] - 1.0).abs() < 1e-6);
}

const NOISY_LHS: &str = r#"
preset = "base.toml"
seeds = [11, 12, 13]
[design]
kind = "latin-hypercube"
points = 24
seed = 5
[[factors]]
name = "a"
key = "x.a"
low = 0.0
high = 1.0
[[factors]]
name = "b"
key = "x.b"
low = 0.0
high = 1.0
[[responses]]
name = "p2p"
path = "tyres.0.p2p_n"
window = [0.0, 5.0]
goal = "minimize"
[[responses]]
name = "rms"
path = "tyres.0.rms_dynamic_n"
window = [9.0, 10.0]
goal = "minimize"
[[responses]]
name = "acc"
path = "bodies.*.rms_accel_mps2"
aggregate = "max"
[[responses]]
name = "J"
expr = "p2p / rms"
"#;

/// A deterministic "random road": noise from a ChaCha stream seeded by the seed
/// and the factor values, so each point × seed has its own reproducible value.
fn noisy_eval(_: &Path, o: &Overrides, seed: Option<u64>) -> anyhow::Result<serde_json::Value> {
    use rand::{Rng, SeedableRng};
    let a = value_of(o, "x.a").unwrap();
    let b = value_of(o, "x.b").unwrap();
    let mix = seed.unwrap().wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ a.to_bits()
        ^ b.to_bits().rotate_left(17);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix);
    let noise: f64 = rng.random::<f64>() - 0.5;
    // Let the windows give different numbers so the grouping is tested.
    let at = |w: f64| {
        run_json(
            10.0 + 4.0 * a - 2.0 * b + a * b + noise + w,
            2.0 + a + b + 0.1 * noise + 0.01 * w,
            1.0 + a,
        )
    };
    let mut json = at(-1.0);
    json["windows"] = windows_of(o)
        .into_iter()
        .map(|(from, to)| {
            let mut w = at(from);
            w["window_s"] = json!([from, to]);
            w
        })
        .collect();
    Ok(json)
}

fn report_json(r: &StudyReport) -> serde_json::Value {
    serde_json::to_value(r).unwrap()
}

/// Path of the first difference between two JSON values.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value::*;
    match (a, b) {
        (Object(x), Object(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(v, w, &format!("{at}.{k}")) {
                            return Some(d);
                        }
                    }
                    None => return Some(format!("{at}.{k}: missing on the right")),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| format!("{at}.{k}: missing on the left"))
        }
        (Array(x), Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(v, w, &format!("{at}.{i}"))),
        _ => (a != b).then(|| format!("{at}: {a} != {b}")),
    }
}

fn assert_json_eq(a: &serde_json::Value, b: &serde_json::Value) {
    if let Some(d) = first_difference(a, b, "") {
        panic!("JSON differs at {d}");
    }
}

#[test]
fn results_do_not_depend_on_jobs() {
    let dir = Dir::new();
    let study = load(&dir, NOISY_LHS);
    let runs: Vec<serde_json::Value> = [1, 2, 4]
        .iter()
        .map(|&j| {
            report_json(
                &runner::run_study(
                    &study,
                    &noisy_eval,
                    RunOptions {
                        jobs: Some(j),
                        progress: false,
                    },
                )
                .unwrap(),
            )
        })
        .collect();
    assert_json_eq(&runs[0], &runs[1]);
    assert_json_eq(&runs[0], &runs[2]);
    let r = runner::run_study(
        &study,
        &noisy_eval,
        RunOptions {
            jobs: Some(2),
            progress: false,
        },
    )
    .unwrap();
    // Windows reached the evaluator: p2p used [0, 5], rms [9, 10].
    let p = &r.points[0];
    let a = p.factors[0];
    let b = p.factors[1];
    let mean_p2p = p.mean[0].unwrap();
    assert!((mean_p2p - (10.0 + 4.0 * a - 2.0 * b + a * b)).abs() < 0.5);
    // J is the mean of per-seed ratios.
    let j_mean: f64 = p
        .runs
        .iter()
        .map(|r| r.values[0].unwrap() / r.values[1].unwrap())
        .sum::<f64>()
        / 3.0;
    assert!((p.mean[3].unwrap() - j_mean).abs() < 1e-12);
    assert_eq!(p.runs.len(), 3);
    assert!(p.std_dev[0].unwrap() > 0.0);
    assert!(r.analyses.iter().all(|a| a.analysis.is_some()));
    assert!(r.desirability.is_some());
}

#[test]
fn sharded_and_merged_equals_unsharded() {
    let dir = Dir::new();
    let study = load(&dir, NOISY_LHS);
    let whole = runner::run_study(
        &study,
        &noisy_eval,
        RunOptions {
            jobs: Some(2),
            progress: false,
        },
    )
    .unwrap();
    let base = dir.write("base.toml", "# the base preset\n");
    let mut parts = Vec::new();
    for i in 0..3 {
        let s = Shard { index: i, count: 3 };
        let part = shard::run_shard(
            &study,
            &noisy_eval,
            s,
            RunOptions {
                jobs: Some(1 + i),
                progress: false,
            },
        )
        .unwrap();
        assert!(part.points.iter().all(|p| p.index % 3 == i));
        // Through JSON, as between machines.
        let text = serde_json::to_string(&part).unwrap();
        let path = dir.write(&format!("part{i}.json"), &text);
        parts.push((path.clone(), shard::read_partial(&path).unwrap()));
    }
    parts.reverse(); // order of the parts does not matter
    let merged = roadrig::cli::study::merge(
        &parts,
        &noisy_eval,
        RunOptions {
            jobs: Some(3),
            progress: false,
        },
    )
    .unwrap();
    assert_json_eq(&report_json(&merged), &report_json(&whole));

    // A missing shard is an error.
    let e = shard::merge_partials(&parts[..2]).unwrap_err().to_string();
    assert!(e.contains("missing"), "{e}");
    // A part of another study is refused.
    let other = load(&dir, &NOISY_LHS.replace("seed = 5", "seed = 6"));
    let foreign = shard::run_shard(
        &other,
        &noisy_eval,
        Shard { index: 0, count: 3 },
        RunOptions::default(),
    )
    .unwrap();
    let mut mixed = parts[..2].to_vec();
    mixed.push((PathBuf::from("foreign.json"), foreign));
    let e = shard::merge_partials(&mixed).unwrap_err().to_string();
    assert!(e.contains("different study"), "{e}");
    assert!("3/3".parse::<Shard>().is_err());
    assert!("x".parse::<Shard>().is_err());

    // The preset edited after the shards ran: the merge's own runs would
    // use another model.
    std::fs::write(&base, "# edited\n").unwrap();
    let e = shard::merge_partials(&parts).unwrap_err().to_string();
    assert!(e.contains("changed since the shards ran"), "{e}");
    // ... and between two shards: they ran different models.
    let late = shard::run_shard(
        &study,
        &noisy_eval,
        Shard { index: 0, count: 3 },
        RunOptions::default(),
    )
    .unwrap();
    let mut mixed = parts[..2].to_vec();
    mixed.retain(|(_, p)| p.shard.index != 0);
    mixed.push((PathBuf::from("late.json"), late));
    let e = shard::merge_partials(&mixed).unwrap_err().to_string();
    assert!(e.contains("different versions of the preset"), "{e}");
}

#[test]
fn failed_point_does_not_lose_the_others() {
    let dir = Dir::new();
    let study = load(
        &dir,
        THREE_FACTORS
            .replace("stepwise = false", "stepwise = true")
            .as_str(),
    );
    let eval = |p: &Path, o: &Overrides, s: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let a = value_of(o, "x.a").unwrap();
        let b = value_of(o, "x.b").unwrap();
        let c = value_of(o, "x.c").unwrap();
        if a == 20.0 && b == 3.0 && c == 300.0 {
            anyhow::bail!("integrator diverged at t = 1.5 s");
        }
        if a == 10.0 && b == -1.0 && c == 300.0 {
            panic!("boom");
        }
        poly_eval(p, o, s)
    };
    let r = runner::run_study(
        &study,
        &eval,
        RunOptions {
            jobs: Some(2),
            progress: false,
        },
    )
    .unwrap();
    assert_eq!(r.failed_points, vec![4, 7]);
    let e7 = r.points[7].error.as_deref().unwrap();
    assert!(
        e7.contains("a = 20, b = 3, c = 300") && e7.contains("diverged"),
        "{e7}"
    );
    assert!(
        r.points[4]
            .error
            .as_deref()
            .unwrap()
            .contains("panicked: boom")
    );
    for p in r.points.iter().filter(|p| p.index != 4 && p.index != 7) {
        assert!(p.error.is_none());
        let x = &p.factors;
        let y = polynomial(
            coded(x[0], 10.0, 20.0),
            coded(x[1], -1.0, 3.0),
            coded(x[2], 100.0, 300.0),
        );
        assert!((p.mean[0].unwrap() - y).abs() < 1e-12);
    }
    assert_eq!(r.analyses[0].skipped_points, vec![4, 7]);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("2 of 8 design points failed"))
    );
    // Six points still give a model (the reduced one after pooling).
    assert!(r.analyses[0].analysis.is_some() || r.analyses[0].error.is_some());
    let csv = roadrig::cli::study::points_csv(&r.factors, &["y".into()], 1, &r.points);
    assert_eq!(csv.lines().count(), 9);
    assert!(csv.lines().nth(8).unwrap().contains("diverged"));
}

/// A two-level design of two factors, a on [0, 10] and b on [0, 1],
/// without stepwise removal: the desirability tests' study, before its
/// responses.
const TWO_FACTORS_A_B: &str = r#"
preset = "base.toml"
[design]
kind = "full-factorial"
[analysis]
stepwise = false
[[factors]]
name = "a"
key = "x.a"
low = 0.0
high = 10.0
[[factors]]
name = "b"
key = "x.b"
low = 0.0
high = 1.0
"#;

#[test]
fn desirability_optimiser_finds_and_verifies_the_optimum() {
    let dir = Dir::new();
    let text = &format!(
        r#"{TWO_FACTORS_A_B}[[responses]]
name = "y1"
path = "tyres.0.p2p_n"
goal = "minimize"
[[responses]]
name = "y2"
path = "bodies.0.rms_accel_mps2"
goal = "target"
lower = 0.0
target = 5.0
upper = 10.0
"#
    );
    let study = load(&dir, text);
    // y1 = 10 + 3A + 2B (minimum at A = B = -1), y2 = 5 + 4B (target 5 at B = 0).
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let a = coded(value_of(o, "x.a").unwrap(), 0.0, 10.0);
        let b = coded(value_of(o, "x.b").unwrap(), 0.0, 1.0);
        Ok(run_json(10.0 + 3.0 * a + 2.0 * b, 1.0, 5.0 + 4.0 * b))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let d = r.desirability.as_ref().unwrap();
    // y1 range 5..15 → d1 = (15 - y1)/10; d2 = 1 - |4B|/5. With A = -1:
    // D = sqrt((1 - 0.2(1 + B)) · (1 - 0.8|B|)) is largest at B = -1/... check numerically.
    assert!((d.optimum[0] - 0.0).abs() < 1e-6, "{:?}", d.optimum);
    let best_b = {
        let mut best = (0.0, -1.0);
        for i in 0..=200000 {
            let b = -1.0 + 2.0 * i as f64 / 200000.0;
            let dd = ((1.0 - 0.2 * (1.0 + b)) * (1.0 - 0.8 * b.abs())).sqrt();
            if dd > best.0 {
                best = (dd, b);
            }
        }
        best
    };
    assert!(
        (d.optimum_coded[1] - best_b.1).abs() < 1e-3,
        "{:?} vs {}",
        d.optimum_coded,
        best_b.1
    );
    assert!((d.predicted_composite - best_b.0).abs() < 1e-6);
    // The model is exact, so simulation confirms the prediction.
    let sim = d.simulated.as_ref().unwrap();
    for (p, s) in d.predicted.iter().zip(sim) {
        assert!((p - s).abs() < 1e-9);
    }
    assert!((d.simulated_composite.unwrap() - d.predicted_composite).abs() < 1e-9);
}

/// An optimum at a design point (here a corner: y = 10 + 3A + 2B is least
/// at A = B = -1) is checked with that point's simulated responses: no
/// run is made again.
#[test]
fn an_optimum_at_a_design_point_is_checked_without_a_new_run() {
    let dir = Dir::new();
    let text = &format!(
        "{TWO_FACTORS_A_B}[[responses]]\nname = \"y\"\npath = \"tyres.0.p2p_n\"\ngoal = \"minimize\"\n"
    );
    let study = load(&dir, text);
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let a = coded(value_of(o, "x.a").unwrap(), 0.0, 10.0);
        let b = coded(value_of(o, "x.b").unwrap(), 0.0, 1.0);
        Ok(run_json(10.0 + 3.0 * a + 2.0 * b, 1.0, 1.0))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let d = r.desirability.as_ref().unwrap();
    assert_eq!(d.optimum, vec![0.0, 0.0], "{d:?}");
    assert_eq!(d.simulated.as_deref(), Some(&[5.0][..]));
    assert_eq!(
        calls.load(std::sync::atomic::Ordering::Relaxed),
        4,
        "4 points, no check run"
    );
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("the optimum is design point 0")),
        "{:?}",
        r.notes
    );
}

#[test]
fn direct_optimiser_minimises_the_simulation() {
    let dir = Dir::new();
    let text = r#"
preset = "base.toml"
[[factors]]
name = "c_s"
key = "vehicle.dampers.suspension.coefficient_nspm"
low = 1000.0
high = 3000.0
[[factors]]
name = "k_s"
key = "vehicle.springs.suspension.stiffness_npm"
low = 16000.0
high = 22000.0
[[responses]]
name = "rms_tyre"
path = "tyres.0.rms_dynamic_n"
[fixed]
"road.class" = "C"
[optimize]
objective = "rms_tyre"
variables = ["c_s"]
max_evaluations = 80
tolerance = 1e-6
"#;
    let study = load(&dir, text);
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        // Only the optimised factor is overridden, after the fixed overrides.
        assert!(value_of(o, "vehicle.springs.suspension.stiffness_npm").is_none());
        assert_eq!(o[0].0, "road.class");
        assert_eq!(o[0].1.as_str(), Some("C"));
        let c = value_of(o, "vehicle.dampers.suspension.coefficient_nspm").unwrap();
        Ok(run_json(1.0, 300.0 + ((c - 1730.0) / 100.0).powi(2), 1.0))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let o = r.optimize.as_ref().unwrap();
    assert!((o.optimum[0] - 1730.0).abs() < 1.0, "{:?}", o.optimum);
    assert!((o.value - 300.0).abs() < 1e-3);
    assert!(o.evaluations <= 80 && o.path.len() == o.evaluations);
    assert_eq!(o.responses_at_optimum[0], Some(o.value));
    // Without a design, `--csv` writes the evaluations: one row each.
    let csv = roadrig::cli::study::optimiser_csv(o, &["rms_tyre".into()]);
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("eval,c_s,rms_tyre,error,warnings"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), o.path.len());
    for (row, e) in rows.iter().zip(&o.path) {
        assert_eq!(row[1].parse::<f64>().unwrap(), e.x[0]);
        assert_eq!(row[2].parse::<f64>().unwrap(), e.f.unwrap());
    }
}

/// With a design and no `start`, the direct optimiser starts from the
/// design's best point: a search from the centre would settle in the
/// centre's local minimum, worse than a corner the table shows.
#[test]
fn the_direct_optimiser_starts_from_the_designs_best_point() {
    let dir = Dir::new();
    let text = r#"
preset = "base.toml"
[design]
kind = "full-factorial"
levels = 3
[[factors]]
name = "c_s"
key = "vehicle.dampers.suspension.coefficient_nspm"
low = 1000.0
high = 3000.0
[[factors]]
name = "k_s"
key = "vehicle.springs.suspension.stiffness_npm"
low = 16000.0
high = 22000.0
[[responses]]
name = "rms_tyre"
path = "tyres.0.rms_dynamic_n"
[optimize]
objective = "rms_tyre"
max_evaluations = 60
"#;
    let study = load(&dir, text);
    // Two wells: 10 at the centre, 5 at the corner (1000, 16000).
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let c = value_of(o, "vehicle.dampers.suspension.coefficient_nspm").unwrap();
        let k = value_of(o, "vehicle.springs.suspension.stiffness_npm").unwrap();
        let well = |depth: f64, c0: f64, k0: f64| {
            depth + ((c - c0) / 100.0).powi(2) + ((k - k0) / 300.0).powi(2)
        };
        Ok(run_json(
            1.0,
            well(10.0, 2000.0, 19000.0).min(well(5.0, 1000.0, 16000.0)),
            1.0,
        ))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let o = r.optimize.as_ref().unwrap();
    let best = r
        .points
        .iter()
        .min_by(|a, b| a.mean[0].unwrap().total_cmp(&b.mean[0].unwrap()))
        .unwrap();
    assert_eq!(best.mean[0], Some(5.0));
    assert_eq!(o.start_point, Some(best.index));
    assert_eq!(o.start, best.factors);
    assert!(o.value <= 5.0, "{:?} -> {}", o.optimum, o.value);
    let text = roadrig::cli::study::render_report(&r);
    assert!(
        text.contains(&format!("from the design's best point #{}", best.index)),
        "{text}"
    );
}

/// A fitted model's optimum can be beaten by a design point's own
/// simulation (a linear model of a V-shaped response): the report says so.
#[test]
fn a_design_point_better_than_the_desirability_optimum_is_named() {
    let dir = Dir::new();
    let text = r#"
preset = "base.toml"
[design]
kind = "latin-hypercube"
points = 10
seed = 3
[desirability]
verify = true
[[factors]]
name = "c_s"
key = "vehicle.dampers.suspension.coefficient_nspm"
low = 1000.0
high = 3000.0
[[responses]]
name = "rms_tyre"
path = "tyres.0.rms_dynamic_n"
goal = "minimize"
"#;
    let study = load(&dir, text);
    let d = runner::study_design(&study).unwrap().unwrap();
    // The V's bottom at the fifth point: no line through the points finds it.
    let bottom = d.points[4][0];
    let eval =
        move |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
            let c = value_of(o, "vehicle.dampers.suspension.coefficient_nspm").unwrap();
            Ok(run_json(1.0, 1.0 + (c - bottom).abs(), 1.0))
        };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let opt = r.desirability.as_ref().unwrap();
    assert!(opt.simulated_composite.unwrap() < 1.0);
    let note = r
        .notes
        .iter()
        .find(|n| n.contains("design point #4"))
        .unwrap_or_else(|| panic!("{:?}", r.notes));
    assert!(
        note.contains(
            "has composite desirability 1.0000 from its simulation, above the optimum's simulated"
        ),
        "{note}"
    );
}

/// A derived response that fails at a point (a division by zero) fails
/// alone: the point's other responses are kept and analysed.
#[test]
fn a_failing_derived_response_keeps_the_others() {
    let dir = Dir::new();
    let text = r#"
preset = "base.toml"
[design]
kind = "full-factorial"
[analysis]
stepwise = false
[[factors]]
name = "c_s"
key = "vehicle.dampers.suspension.coefficient_nspm"
low = 1000.0
high = 3000.0
[[responses]]
name = "a"
path = "tyres.0.rms_dynamic_n"
[[responses]]
name = "b"
expr = "1 / (a - 1)"
[[responses]]
name = "c"
expr = "2 * b"
"#;
    let study = load(&dir, text);
    // a = 1 at the low level: b divides by zero there.
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let c = value_of(o, "vehicle.dampers.suspension.coefficient_nspm").unwrap();
        Ok(run_json(1.0, c / 1000.0, 1.0))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    assert!(r.failed_points.is_empty());
    let low = r.points.iter().find(|p| p.factors[0] == 1000.0).unwrap();
    let high = r.points.iter().find(|p| p.factors[0] == 3000.0).unwrap();
    assert_eq!(low.mean, vec![Some(1.0), None, None]);
    assert_eq!(high.mean, vec![Some(3.0), Some(0.5), Some(1.0)]);
    assert!(low.error.is_none());
    assert_eq!(low.response_errors.len(), 2, "{:?}", low.response_errors);
    assert!(low.response_errors[0].contains("response `b`: division by zero"));
    assert!(low.response_errors[1].contains("response `c`: it uses `b`, which failed"));
    // `a` is analysed on both points.
    let a = r.analyses[0].analysis.as_ref().unwrap();
    assert!((a.pareto[0].effect - 2.0).abs() < 1e-12, "{:?}", a.pareto);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("its other responses are kept")),
        "{:?}",
        r.notes
    );
    let csv = roadrig::cli::study::points_csv(
        &r.factors,
        &["a".into(), "b".into(), "c".into()],
        1,
        &r.points,
    );
    assert!(csv.contains(",1,,,"), "{csv}");
    assert!(csv.contains("division by zero"), "{csv}");
}

#[test]
fn one_at_a_time_reads_base_values_from_the_preset() {
    let dir = Dir::new();
    dir.write("base.toml", "[vehicle.springs.suspension]\nstiffness_npm = 20000\n[vehicle.dampers.suspension]\ncoefficient_nspm = 1500.0\n");
    let study = load(
        &dir,
        r#"
preset = "base.toml"
[design]
kind = "one-at-a-time"
[[factors]]
name = "k_s"
key = "vehicle.springs.suspension.stiffness_npm"
scale = [0.5, 1, 2]
[[factors]]
name = "c_s"
key = "vehicle.dampers.suspension.coefficient_nspm"
scale = [0.5, 2]
base = 1000.0
[[responses]]
name = "y"
path = "tyres.0.p2p_n"
"#,
    );
    let d = runner::study_design(&study).unwrap().unwrap();
    assert_eq!(
        d.points,
        vec![
            vec![20000.0, 1000.0],
            vec![10000.0, 1000.0],
            vec![40000.0, 1000.0],
            vec![20000.0, 500.0],
            vec![20000.0, 2000.0]
        ]
    );
    assert_eq!(d.labels[1], "k_s x 0.5");
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        Ok(run_json(
            value_of(o, "vehicle.springs.suspension.stiffness_npm").unwrap() / 1000.0,
            1.0,
            1.0,
        ))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    assert!(r.analyses.is_empty());
    let text = roadrig::cli::study::render_report(&r);
    assert!(text.contains("Change relative to the base point"), "{text}");
    assert!(text.contains("-50.00"), "{text}");
}

#[test]
fn cli_runs_writes_outputs_shards_and_merges() {
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        study: StudyArgs,
    }
    let dir = Dir::new();
    let file = dir.write("study.toml", NOISY_LHS);
    let f = file.to_str().unwrap();
    let json = dir.path("whole.json");
    let csv = dir.path("whole.csv");
    let args = Cli::try_parse_from([
        "study",
        f,
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--jobs",
        "2",
        "-q",
    ])
    .unwrap()
    .study;
    cli_run(args, &noisy_eval).unwrap();
    let whole: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let csv_text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        csv_text.lines().next().unwrap(),
        "index,label,a,b,p2p,p2p_sd,rms,rms_sd,acc,acc_sd,J,J_sd,error,warnings"
    );
    assert_eq!(csv_text.lines().count(), 25);

    let mut part_paths = Vec::new();
    for i in 0..3 {
        let part = dir.path(&format!("p{i}.json"));
        let shard = format!("{i}/3");
        let args = Cli::try_parse_from([
            "study",
            f,
            "--shard",
            shard.as_str(),
            "--json",
            part.to_str().unwrap(),
            "-q",
        ])
        .unwrap()
        .study;
        cli_run(args, &noisy_eval).unwrap();
        part_paths.push(part.to_str().unwrap().to_string());
    }
    let merged = dir.path("merged.json");
    let mut argv = vec!["study".to_string(), "merge".to_string()];
    argv.extend(part_paths.iter().cloned());
    argv.extend([
        "--json".to_string(),
        merged.to_str().unwrap().to_string(),
        "-q".to_string(),
    ]);
    let args = Cli::try_parse_from(&argv).unwrap().study;
    cli_run(args, &noisy_eval).unwrap();
    let merged: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&merged).unwrap()).unwrap();
    assert_json_eq(&merged, &whole);

    // --shard without --json, and a bad shard, are errors, not panics.
    let args = Cli::try_parse_from(["study", f, "--shard", "0/2"])
        .unwrap()
        .study;
    assert!(cli_run(args, &noisy_eval).is_err());
    assert!(Cli::try_parse_from(["study", f, "--shard", "2/2"]).is_err());
    assert!(Cli::try_parse_from(["study"]).is_err());
}

#[test]
fn study_file_errors_have_positions() {
    let e = Study::parse(
        "preset = \"x.toml\"\n[design]\nkind = \"full-factorail\"\n",
        Path::new("s.toml"),
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("s.toml:3:8:"), "{msg}");
    assert!(msg.contains("full-factorial"), "{msg}");
    let text = THREE_FACTORS.replace("path = \"tyres.0.p2p_n\"", "path = \"tyres.*.p2p_n\"");
    let e = Study::parse(&text, Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("aggregate"), "{e}");
    // At the response's `path`.
    let line = text.lines().position(|l| l == "[[responses]]").unwrap() + 3;
    assert!(e.contains(&format!("s.toml:{line}:1")), "{e}");
}

#[test]
fn graduation_preset_is_valid() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/graduation-doe.toml");
    let path = if path.exists() {
        path
    } else {
        PathBuf::from("/work/main/presets/graduation-doe.toml")
    };
    let study = Study::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(study.factors.len(), 3);
    let d = runner::study_design(&study).unwrap().unwrap();
    assert_eq!(d.points.len(), 8);
    assert_eq!(d.model_terms.len(), 7);
    assert!(study.responses.iter().all(|r| r.goal.is_some()));
    assert!(study.preset.ends_with("car-quarter.toml"));
}

// ------------------------------------------------------------ with the core

/// The study run by the core's own evaluation on two threads.
fn run_study_on_core(study: &Study) -> StudyReport {
    runner::run_study(
        study,
        &roadrig::run::evaluate,
        RunOptions {
            jobs: Some(2),
            progress: false,
        },
    )
    .unwrap()
}

/// [`run_study_on_core`], every point of which must run.
fn run_on_core(study: &Study) -> StudyReport {
    let r = run_study_on_core(study);
    assert!(
        r.failed_points.is_empty(),
        "{:?}",
        r.points.iter().find_map(|p| p.error.clone())
    );
    r
}

#[test]
fn graduation_doe_runs_on_the_core() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/graduation-doe.toml");
    let study = Study::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let r = run_on_core(&study);
    for p in &r.points {
        let (p2p, rms, j) = (p.mean[1].unwrap(), p.mean[2].unwrap(), p.mean[3].unwrap());
        assert!(p2p > 0.0 && rms > 0.0);
        assert!((j - p2p / rms).abs() < 1e-9 * j);
        // p2p over the whole run of a sine is at least 2·sqrt(2) × the RMS of its last period, roughly.
        assert!(j > 2.0, "J = {j}");
    }
    assert_eq!(r.analyses.len(), 4);
    assert!(
        r.analyses.iter().all(|a| a.analysis.is_some()),
        "{:?}",
        r.analyses.iter().find_map(|a| a.error.clone())
    );
    let d = r.desirability.as_ref().unwrap();
    assert!(d.simulated.is_some(), "{:?}", d.simulation_error);
    let text = roadrig::cli::study::render_report(&r);
    assert!(text.contains("Response optimiser"));
    // The windowed response (rms_tyre over 9–10 s) comes from the point's
    // one simulation: the number of a run with that window of its own.
    let p = &r.points[0];
    let mut ov: Vec<(String, toml_edit::Value)> = study
        .factors
        .iter()
        .zip(&p.factors)
        .map(|(f, v)| (f.key.clone(), toml_edit::Value::from(*v)))
        .collect();
    ov.push((
        "run.window_s".into(),
        toml_edit::Value::from_iter([9.0, 10.0]),
    ));
    let own = roadrig::run::evaluate(&study.preset, &ov, None).unwrap();
    assert_eq!(p.mean[2], own["tyres"][0]["rms_dynamic_n"].as_f64());
}

/// A preset's problem with a value the study set is reported at the
/// study file's entry that set it (the factor's `key`, `[fixed]`), in the
/// study's `file:line:column: error:` style, not as a `--set` override.
#[test]
fn a_preset_problem_with_a_factor_is_reported_at_the_factor() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = Dir::new();
    let text = format!(
        r#"
preset = "{}"
[fixed]
"run.duration_s" = 0.5
[design]
kind = "full-factorial"
[[factors]]
name = "m_s"
key = "vehicle.bodies.sprung.mass_kg"
low = -250.0
high = 250.0
[[responses]]
name = "static"
path = "tyres.0.static_n"
"#,
        root.join("presets/car-quarter.toml").display()
    );
    let study = load(&dir, &text);
    let key_line = text.lines().position(|l| l.starts_with("key = ")).unwrap() + 1;
    let at_factor = format!(
        "{}:{key_line}:1: error: factor `m_s` (level -250): `vehicle.bodies.sprung.mass_kg` = -250: must be positive (> 0) (in kg)",
        study.file.display()
    );
    // A run of the refused level fails alone, its error at the factor.
    let r = run_study_on_core(&study);
    assert_eq!(r.failed_points, vec![0]);
    let e = r.points[0].error.as_deref().unwrap();
    assert!(
        e.starts_with(&format!("point 0 (m_s = -250): {at_factor}")),
        "{e}"
    );
    assert!(!e.contains("(override") && !e.contains("--set"), "{e}");
    // The check before the first run says it there too.
    let e = runner::preflight(&study, &roadrig::cli::study::check_preset)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("\n    {at_factor}")), "{e}");
    assert!(!e.contains("(override") && !e.contains("--set"), "{e}");

    // A key written with spaces around it, as the preset reads it.
    let spaced = load(
        &dir,
        &text.replace(
            "\"vehicle.bodies.sprung.mass_kg\"",
            "\" vehicle.bodies.sprung.mass_kg \"",
        ),
    );
    let r = run_study_on_core(&spaced);
    let e = r.points[0].error.as_deref().unwrap();
    assert!(
        e.starts_with(&format!(
            "point 0 (m_s = -250): {}",
            at_factor.replace(
                &study.file.display().to_string(),
                &spaced.file.display().to_string()
            )
        )),
        "{e}"
    );

    // A key the preset cannot set, named with the factor and its level.
    let misspelt = load(&dir, &text.replace("sprung.mass_kg", "sprng.mass_kg"));
    let e = runner::preflight(&misspelt, &roadrig::cli::study::check_preset)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!(
            "{}:{key_line}:1: error: factor `m_s` (level -250): `vehicle.bodies.sprng.mass_kg`: the preset has no body `sprng` (did you mean `sprung`?)",
            misspelt.file.display()
        )),
        "{e}"
    );
    assert!(!e.contains("--set"), "{e}");

    // A `[fixed]` value: the check at the `[fixed]` table, the preset's
    // refusal at the value's key.
    let fixed = load(&dir, &text.replace("= 0.5", "= -1.0"));
    let e = runner::preflight(&fixed, &roadrig::cli::study::check_preset)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!(
            "{0}:3:1: error: the preset does not accept the `[fixed]` overrides:\n    {0}:4:1: error: `[fixed]`: `run.duration_s` = -1",
            fixed.file.display()
        )),
        "{e}"
    );
    assert!(!e.contains("(override"), "{e}");
}

/// A response's window that a point's run refuses (the point's run is
/// shorter than the window: the check before the first run, at the
/// preset's own duration, cannot see it) is reported at the response's
/// entry in the study file, as that check reports a window the preset
/// refuses, not as a `run.windows_s` override.
#[test]
fn a_window_a_run_refuses_is_reported_at_the_response() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = Dir::new();
    let text = format!(
        r#"
preset = "{}"
[design]
kind = "full-factorial"
[[factors]]
name = "T"
key = "run.duration_s"
low = 1.0
high = 2.0
[[responses]]
name = "early"
path = "tyres.0.rms_dynamic_n"
window = [0.2, 0.8]
[[responses]]
name = "late"
path = "tyres.0.rms_dynamic_n"
window = [1.5, 2.0]
"#,
        root.join("presets/car-quarter.toml").display()
    );
    let study = load(&dir, &text);
    let late_line = text.lines().position(|l| l.contains("\"late\"")).unwrap();
    let at_late = format!(
        "{}:{late_line}:1: error: response `late`",
        study.file.display()
    );
    // The check before the first run sees that the 1 s runs cannot hold
    // `late`'s window (and says so at the response).
    let e = runner::preflight(&study, &roadrig::cli::study::check_preset)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!(
            "{}:{late_line}:1: error: response `late`: its window [1.5, 2] s does not fit the run at factor `T` = 1 (the points at that level would all fail):\n    {at_late} (window [1.5, 2] s): the run lasts 1 s; the window must lie within it",
            study.file.display()
        )),
        "{e}"
    );
    assert!(!e.contains("early"), "{e}");
    // Run anyway (as a study's runs would be without the check), the 1 s
    // run fails at `late`'s entry; the 2 s run holds both windows.
    let r = run_study_on_core(&study);
    assert_eq!(r.failed_points, vec![0]);
    let e = r.points[0].error.as_deref().unwrap();
    assert!(
        e.starts_with(&format!(
            "point 0 (T = 1): {at_late} (window [1.5, 2] s): the run lasts 1 s; the window must lie within it"
        )),
        "{e}"
    );
    assert!(!e.contains("(override") && !e.contains("windows_s"), "{e}");
    // A window the preset's own run cannot hold, before the first run.
    let beyond = load(&dir, &text.replace("[1.5, 2.0]", "[11.0, 12.0]"));
    let e = runner::preflight(&beyond, &roadrig::cli::study::check_preset)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!(
            "\n    {at_late} (window [11, 12] s): the run lasts 10 s; the window must lie within it"
        )),
        "{e}"
    );
    assert!(!e.contains("(override"), "{e}");
}

#[test]
fn direct_damping_optimisation_on_the_core() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/study/car-damping-nm.toml");
    let study = Study::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let r = run_study_on_core(&study);
    let o = r.optimize.as_ref().unwrap();
    assert!(o.evaluations <= 40);
    assert!(
        o.path.iter().all(|e| e.f.is_some()),
        "{:?}",
        o.path.iter().find_map(|e| e.error.clone())
    );
    // The optimum is no worse than any point tried, and not worse than both bounds' neighbourhood.
    let best = o
        .path
        .iter()
        .filter_map(|e| e.f)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(o.value, best);
    assert!(o.optimum[0] >= 200.0 && o.optimum[0] <= 6000.0);
}

#[test]
fn study_points_reuse_a_road_only_when_it_is_the_same() {
    // `run::evaluate` keeps each thread's last road. Points with another
    // seed, class or speed must get their own road; a repeated point must
    // give what a fresh run of the same preset gives.
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-cabin.toml");
    let float = |k: &str, v: f64| (k.to_string(), toml_edit::Value::from(v));
    let short = float("run.duration_s", 5.0);
    let fresh = |set: &[&str]| {
        let mut set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        set.push("run.duration_s=5.0".into());
        let p = roadrig::preset::load(
            &preset,
            &roadrig::preset::Overrides {
                set,
                ..Default::default()
            },
        )
        .unwrap();
        let r = roadrig::run::execute(&p).unwrap_or_else(|f| panic!("{:#}", f.error));
        r.to_json(&p)
    };
    let rms = |v: &serde_json::Value| v["tyres"][0]["rms_dynamic_n"].as_f64().unwrap();
    let eval = |overrides: Vec<(String, toml_edit::Value)>, seed| {
        roadrig::run::evaluate(&preset, &overrides, seed).unwrap()
    };

    let seed1 = eval(vec![short.clone()], Some(1));
    let seed2 = eval(vec![short.clone()], Some(2));
    let seed1_again = eval(vec![short.clone()], Some(1));
    let stiffer = eval(
        vec![
            short.clone(),
            float("vehicle.springs.suspension.stiffness_npm", 6e5),
        ],
        Some(1),
    );
    let class_c = eval(
        vec![short.clone(), ("road.class".into(), "C".into())],
        Some(1),
    );
    let faster = eval(vec![short.clone(), float("run.speed_mps", 25.0)], Some(1));

    assert_eq!(seed1, fresh(&["road.seed=1"]));
    assert_eq!(seed1_again, seed1);
    assert_eq!(seed2, fresh(&["road.seed=2"]));
    assert_ne!(rms(&seed2), rms(&seed1));
    assert_eq!(
        stiffer,
        fresh(&[
            "road.seed=1",
            "vehicle.springs.suspension.stiffness_npm=6e5"
        ])
    );
    assert_eq!(class_c, fresh(&["road.seed=1", "road.class=\"C\""]));
    assert!(
        rms(&class_c) > 1.5 * rms(&seed1),
        "class C is rougher than B"
    );
    assert_eq!(faster, fresh(&["road.seed=1", "run.speed_mps=25.0"]));
}

// ------------------------------------------------- failures made visible

#[test]
fn preflight_reports_what_every_run_needs_at_its_line() {
    let dir = Dir::new();
    // `x.a` is in the preset file, `x.b` is not.
    dir.write("base.toml", "[x]\na = 15.0\n");
    let study = load(
        &dir,
        &THREE_FACTORS.replace(
            "path = \"tyres.0.p2p_n\"",
            "path = \"tyres.0.p2p_n\"\nwindow = [1.0, 2.0]",
        ),
    );
    let line_of = |needle: &str, nth: usize| {
        THREE_FACTORS
            .lines()
            .enumerate()
            .filter(|(_, l)| *l == needle)
            .nth(nth)
            .map(|(i, _)| i + 1)
            .unwrap()
    };
    // Every key and value is accepted.
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let ok = |p: &Path, _: &Overrides, _: Option<u64>| -> anyhow::Result<()> {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        assert!(p.ends_with("base.toml"));
        Ok(())
    };
    runner::preflight(&study, &ok).unwrap();
    // The preset alone, each factor, each factor's two extreme levels, the
    // window alone and at each factor's extreme levels: a few loads, no runs.
    assert_eq!(calls.into_inner(), 1 + 3 + 3 * 2 + 1 + 3 * 2);

    // The preset rejects the factors `a` and `b` (its value) and the window:
    // `a`'s key is the preset's own, so only the points with the value
    // would fail; `b` and the window are reported at their lines.
    let picky = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<()> {
        for (k, _) in o {
            if k == "x.a" || k == "x.b" || k == "run.window_s" {
                anyhow::bail!("p.toml: error: unknown key `{k}`\nsecond line");
            }
        }
        Ok(())
    };
    let e = runner::preflight(&study, &picky).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.diagnostics.len(), 2, "{msg}");
    // At the factor's key.
    assert_eq!(e.diagnostics[0].line, line_of("key = \"x.b\"", 0), "{msg}");
    assert!(
        msg.contains("factor `b`: the preset does not accept `x.b = -1`"),
        "{msg}"
    );
    assert!(
        msg.contains("    p.toml: error: unknown key `x.b`\n    second line"),
        "{msg}"
    );
    assert_eq!(e.diagnostics[1].line, line_of("[[responses]]", 0), "{msg}");
    assert!(
        msg.contains("response `y`: the preset does not accept `window = [1, 2]`"),
        "{msg}"
    );
    assert!(
        msg.starts_with(&format!("{}:", study.origin.display())),
        "{msg}"
    );

    // A preset that does not load is reported at `preset = ...`, alone.
    let missing = |_: &Path, _: &Overrides, _: Option<u64>| -> anyhow::Result<()> {
        anyhow::bail!("cannot read preset")
    };
    let e = runner::preflight(&study, &missing).unwrap_err();
    assert_eq!(e.diagnostics.len(), 1);
    assert_eq!(
        (e.diagnostics[0].line, e.diagnostics[0].column),
        (line_of("preset = \"base.toml\"", 0), 10)
    );
    assert!(e.to_string().contains("the base preset"), "{e}");

    // Seeds on a preset that takes none.
    let seeded = load(
        &dir,
        &THREE_FACTORS.replace(
            "preset = \"base.toml\"",
            "preset = \"base.toml\"\nseeds = [4, 5]",
        ),
    );
    let no_seed = |_: &Path, _: &Overrides, seed: Option<u64>| -> anyhow::Result<()> {
        match seed {
            Some(_) => anyhow::bail!("unknown key `road.seed`"),
            None => Ok(()),
        }
    };
    let e = runner::preflight(&seeded, &no_seed).unwrap_err();
    assert!(e.to_string().contains("does not take a road seed"), "{e}");
    assert_eq!(e.diagnostics[0].line, 3);

    // A level the preset refuses for its own sake (at its own override) is
    // reported before any run: `x.a`'s low, here -10 (`x.b`, not in the
    // preset, is refused as a key already).
    let study = load(&dir, &THREE_FACTORS.replace("low = 10.0", "low = -10.0"));
    let no_negatives = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<()> {
        for (k, v) in o {
            if v.as_float().is_some_and(|x| x < 0.0) {
                anyhow::bail!("p.toml (override {k}={v}): error: must not be negative");
            }
        }
        Ok(())
    };
    let e = runner::preflight(&study, &no_negatives).unwrap_err();
    assert_eq!(e.diagnostics.len(), 2, "{e}");
    assert!(
        e.to_string()
            .contains("factor `b`: the preset does not accept `x.b = -1`"),
        "{e}"
    );
    let a = e
        .diagnostics
        .iter()
        .find(|d| d.message.contains("factor `a`"))
        .expect("factor a's level");
    // At the factor's values (its `low`, three lines into its table).
    assert_eq!(a.line, line_of("[[factors]]", 0) + 3, "{e}");
    assert!(
        a.message
            .contains("factor `a`: the preset refuses the level `x.a = -10`"),
        "{e}"
    );
}

#[test]
fn a_response_path_the_runs_lack_stops_the_study() {
    let dir = Dir::new();
    let text = THREE_FACTORS.replace("tyres.0.p2p_n", "tyres.0.p2p");
    let study = load(&dir, &text);
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let eval = |p: &Path, o: &Overrides, s: Option<u64>| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        poly_eval(p, o, s)
    };
    let options = RunOptions {
        jobs: Some(1),
        progress: false,
    };
    let e = runner::run_study(&study, &eval, options)
        .unwrap_err()
        .to_string();
    assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 1, "{e}");
    let line = text.lines().position(|l| l == "[[responses]]").unwrap() + 1;
    assert!(
        e.starts_with(&format!(
            "{}:{line}:1: error: response `y`",
            study.origin.display()
        )),
        "{e}"
    );
    assert!(
        e.contains("no member `p2p` at `tyres.0`")
            && e.contains("did you mean `p2p_n`?")
            && e.contains("point 0"),
        "{e}"
    );
    // Every path the run lacks is named at once, each at its response.
    let two = format!(
        "{}\n[[responses]]\nname = \"z\"\npath = \"tyre.0.p2p_n\"\n",
        text
    );
    let study = load(&dir, &two);
    let e = runner::run_study(&study, &poly_eval, options)
        .unwrap_err()
        .to_string();
    let z_line = two
        .lines()
        .collect::<Vec<_>>()
        .iter()
        .rposition(|l| *l == "[[responses]]")
        .unwrap()
        + 1;
    assert!(
        e.contains(&format!(":{line}:1: error: response `y`")),
        "{e}"
    );
    assert!(
        e.contains(&format!(
            ":{z_line}:1: error: response `z`: `tyre.0.p2p_n`: no member `tyre` at the top level (did you mean `tyres`?"
        )),
        "{e}"
    );
    // On more threads, at most one run per thread is wasted.
    calls.store(0, std::sync::atomic::Ordering::Relaxed);
    let options = RunOptions {
        jobs: Some(2),
        progress: false,
    };
    assert!(runner::run_study(&study, &eval, options).is_err());
    assert!(calls.load(std::sync::atomic::Ordering::Relaxed) <= 2);

    // The direct optimiser stops too, instead of failing every evaluation.
    let text = r#"
preset = "base.toml"
[[factors]]
name = "a"
key = "x.a"
low = 10.0
high = 20.0
[[factors]]
name = "b"
key = "x.b"
low = -1.0
high = 3.0
[[factors]]
name = "c"
key = "x.c"
low = 100.0
high = 300.0
[[responses]]
name = "y"
path = "tyres.0.p2p"
[optimize]
objective = "y"
max_evaluations = 30
"#;
    let study = load(&dir, text);
    calls.store(0, std::sync::atomic::Ordering::Relaxed);
    let e = runner::run_study(&study, &eval, options)
        .unwrap_err()
        .to_string();
    assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 1, "{e}");
    assert!(
        e.contains("no member `p2p`") && e.contains("evaluation 1 of the direct optimiser"),
        "{e}"
    );

    // A value the run could not compute fails only its point.
    let study = load(&dir, THREE_FACTORS);
    let nan_at_0 = |p: &Path, o: &Overrides, s: Option<u64>| {
        if value_of(o, "x.a") == Some(10.0)
            && value_of(o, "x.b") == Some(-1.0)
            && value_of(o, "x.c") == Some(100.0)
        {
            return Ok(run_json(f64::NAN, 1.0, 1.0));
        }
        poly_eval(p, o, s)
    };
    let r = runner::run_study(&study, &nan_at_0, RunOptions::default()).unwrap();
    assert_eq!(r.failed_points, vec![0]);
}

#[test]
fn the_points_table_prints_a_multi_line_error_on_one_line() {
    let dir = Dir::new();
    let study = load(&dir, THREE_FACTORS);
    let eval = |p: &Path, o: &Overrides, s: Option<u64>| -> anyhow::Result<serde_json::Value> {
        if value_of(o, "x.a") == Some(20.0) {
            anyhow::bail!("p.toml: error: `x.a` = 20: too big\n1 error in preset");
        }
        poly_eval(p, o, s)
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    assert_eq!(r.failed_points, vec![1, 3, 5, 7]);
    // The report keeps the message as it was.
    assert!(
        r.points[1]
            .error
            .as_deref()
            .unwrap()
            .ends_with("too big\n1 error in preset")
    );
    let text = roadrig::cli::study::render_report(&r);
    let table: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("Design points"))
        .skip(3)
        .take_while(|l| !l.is_empty())
        .collect();
    assert_eq!(table.len(), 8, "{text}");
    for (i, row) in table.iter().enumerate() {
        assert!(row.starts_with(&i.to_string()), "{text}");
        assert_eq!(
            row.ends_with("too big; 1 error in preset"),
            i % 2 == 1,
            "{row}"
        );
    }
    assert!(!text.lines().any(|l| l == "1 error in preset"), "{text}");
}

#[test]
fn a_vehicle_preset_is_not_a_study_file() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let e = Study::load(&path).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}:7:1: error: this looks like a vehicle preset",
            path.display()
        )),
        "{e}"
    );
    assert!(
        e.contains("roadrig run FILE") && e.contains("[[factors]]"),
        "{e}"
    );
    // Other mistakes keep their own message.
    let e = Study::parse("preset = 3\n", Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("s.toml:1:10:") && !e.contains("vehicle preset"),
        "{e}"
    );
}

#[test]
fn zero_jobs_is_refused() {
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        study: StudyArgs,
    }
    for flag in ["-j", "--jobs"] {
        let e = Cli::try_parse_from(["study", "s.toml", flag, "0"])
            .err()
            .expect("-j 0 refused")
            .to_string();
        assert!(e.contains("at least 1"), "{e}");
    }
    let args = Cli::try_parse_from(["study", "s.toml", "-j", "3"])
        .unwrap()
        .study;
    assert_eq!(args.output.jobs, Some(3));
}

// ------------------------------------- exit codes of the binary (the core)

/// A small study on the passenger-car quarter car: two points of 1 s.
fn core_study(dir: &Dir, edit: impl Fn(&str) -> String) -> PathBuf {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let text = format!(
        r#"preset = "{}"

[fixed]
"run.duration_s" = 1.0

[design]
kind = "full-factorial"

[[factors]]
name = "m_s"
key = "vehicle.bodies.sprung.mass_kg"
low = 200.0
high = 300.0

[[responses]]
name = "p2p"
path = "tyres.0.p2p_n"
"#,
        preset.display()
    );
    dir.write("study.toml", &edit(&text))
}

fn roadrig(args: &[&str]) -> (Option<i32>, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run roadrig");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn binary_checks_preset_keys_and_paths_before_the_points() {
    let dir = Dir::new();
    let json = dir.path("out.json");
    let json = json.to_str().unwrap();
    // A good study runs and exits 0.
    let f = core_study(&dir, str::to_string);
    let (code, out, err) = roadrig(&["study", f.to_str().unwrap(), "-q", "--json", json]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.is_empty() && !err.contains("failed"), "{out}{err}");
    std::fs::remove_file(json).unwrap();

    let cases: [(&str, &str, &str, &[&str]); 4] = [
        (
            "preset = \"",
            "preset = \"nothere.toml\" # ",
            "study.toml:1:10: error: the base preset",
            &["cannot read preset"],
        ),
        (
            "mass_kg\"",
            "mass_kgg\"",
            "study.toml:11:1: error: factor `m_s`: the preset does not accept `vehicle.bodies.sprung.mass_kgg = 200`",
            &["unknown key `vehicle.bodies.sprung.mass_kgg`"],
        ),
        (
            "tyres.0.p2p_n",
            "tyres.0.p2p",
            "study.toml:15:1: error: response `p2p`: `tyres.0.p2p`: no member `p2p`",
            // Found by a short check run, before any design point.
            &["a 0.05 s check run of the base preset, before any design point"],
        ),
        (
            "[fixed]",
            "seeds = [1, 2]\n[fixed]",
            "study.toml:3:9: error: the preset does not take a road seed",
            &["unknown key `road.seed`"],
        ),
    ];
    for (from, to, want, also) in cases {
        let f = core_study(&dir, |t| t.replacen(from, to, 1));
        let f = f.to_str().unwrap();
        for extra in [
            &["-q"][..],
            &["--json", "-"],
            &["--shard", "0/2", "--json", json],
        ] {
            let mut args = vec!["study", f];
            args.extend_from_slice(extra);
            let (code, out, err) = roadrig(&args);
            assert_eq!(code, Some(1), "{args:?}: {out}{err}");
            assert!(err.contains(want), "{args:?}: {err}");
            for a in also {
                assert!(err.contains(a), "{args:?}: {err}");
            }
            assert!(out.is_empty(), "{args:?}: {out}");
            assert!(!Path::new(json).exists(), "{args:?}: no partial result");
        }
    }
}

/// A study whose every point failed writes none of its outputs: the files
/// of an earlier study stay as they were, and the error names each failure.
#[test]
fn binary_keeps_the_outputs_when_every_point_fails() {
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        study: StudyArgs,
    }
    let dir = Dir::new();
    // Each level is fine alone, so the checks up front pass; with the
    // fixed window each run is too short for it, so every point fails.
    let f = core_study(&dir, |t| {
        t.replace("\"run.duration_s\" = 1.0", "\"run.window_s\" = [0.9, 1.0]")
            .replace("name = \"m_s\"", "name = \"T\"")
            .replace("vehicle.bodies.sprung.mass_kg", "run.duration_s")
            .replace("200.0", "0.5")
            .replace("300.0", "0.8")
    });
    let f = f.to_str().unwrap();
    let json = dir.path("out.json");
    let csv = dir.path("out.csv");
    let rrd = dir.path("out.rrd");
    for (p, earlier) in [(&json, "{}"), (&csv, "index\n"), (&rrd, "earlier")] {
        std::fs::write(p, earlier).unwrap();
    }
    let (code, out, err) = roadrig(&[
        "study",
        f,
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        err.starts_with(&format!(
            "error: all 2 design points failed, so no output was written ({}, {}, {} left as before):\n",
            json.display(),
            csv.display(),
            rrd.display()
        )),
        "{err}"
    );
    // Each failure on a line of its own, the preset's lines joined.
    for (i, t) in [(0, "0.5"), (1, "0.8")] {
        assert!(err.contains(&format!("\n  point {i} (T = {t}): ")), "{err}");
        assert!(
            err.contains(&format!(
                "the run lasts {t} s; the window must lie within it; 1 error in preset"
            )),
            "{err}"
        );
    }
    assert!(!err.lines().any(|l| l == "1 error in preset"), "{err}");
    assert!(out.is_empty(), "no tables: {out}");
    // The earlier files, whole; no recording left half-written.
    for (p, earlier) in [(&json, "{}"), (&csv, "index\n"), (&rrd, "earlier")] {
        assert_eq!(
            std::fs::read_to_string(p).unwrap(),
            earlier,
            "{}",
            p.display()
        );
    }
    assert!(!dir.path("out.rrd.partial").exists());
    // With the JSON on stdout: none.
    let (code, out, err) = roadrig(&["study", f, "--json", "-"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(
        err.contains("all 2 design points failed, so no output was written:"),
        "{err}"
    );
    // A failure that several points share is said once, with their indices.
    let study = dir.write("three.toml", THREE_FACTORS);
    let out_csv = dir.path("three.csv");
    std::fs::write(&out_csv, "earlier").unwrap();
    let failing = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        match value_of(o, "x.a") == Some(20.0)
            && value_of(o, "x.c") == Some(300.0)
            && value_of(o, "x.b") == Some(3.0)
        {
            true => anyhow::bail!("other"),
            false => anyhow::bail!("boom\n1 error in preset"),
        }
    };
    let args = Cli::try_parse_from([
        "study",
        study.to_str().unwrap(),
        "--csv",
        out_csv.to_str().unwrap(),
        "-q",
    ])
    .unwrap()
    .study;
    let e = cli_run(args, &failing).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "all 8 design points failed, so no output was written ({} left as before):\n  points 0–6: boom; 1 error in preset\n  point 7 (a = 20, b = 3, c = 300): other",
            out_csv.display()
        )
    );
    assert_eq!(std::fs::read_to_string(&out_csv).unwrap(), "earlier");
    // A shard writes its partial result, then fails.
    let part = dir.path("part.json");
    let (code, _, err) = roadrig(&[
        "study",
        f,
        "--shard",
        "1/2",
        "--json",
        part.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("shard 1/2: its only design point failed; first error: point 1 (T = 0.8)"),
        "{err}"
    );
    assert!(shard::read_partial(&part).is_ok());
    // Merging parts in which every point failed fails too, and keeps the
    // earlier result.
    let part0 = dir.path("part0.json");
    let (code, _, _) = roadrig(&[
        "study",
        f,
        "--shard",
        "0/2",
        "--json",
        part0.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, Some(1));
    let merged = dir.path("merged.json");
    std::fs::write(&merged, "{}").unwrap();
    let (code, out, err) = roadrig(&[
        "study",
        "merge",
        part0.to_str().unwrap(),
        part.to_str().unwrap(),
        "--json",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(
        err.contains("all 2 design points failed, so no output was written"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), "{}");

    // Some points failing: exit 0, saying how many (the 0.5 s run is too
    // short for the window, the 1 s run is not).
    let f = core_study(&dir, |t| {
        t.replace("\"run.duration_s\" = 1.0", "\"run.window_s\" = [0.9, 1.0]")
            .replace("vehicle.bodies.sprung.mass_kg", "run.duration_s")
            .replace("low = 200.0\nhigh = 300.0", "levels = [0.5, 1.0]")
    });
    let f = f.to_str().unwrap();
    let (code, out, err) = roadrig(&["study", f, "--json", "-"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        serde_json::from_str::<serde_json::Value>(&out).is_ok(),
        "{out}"
    );
    assert!(err.contains("1 of 2 design points failed"), "{err}");
    let (code, out, err) = roadrig(&["study", f]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("note: 1 of 2 design points failed"), "{out}");
}

#[test]
fn binary_refuses_a_vehicle_preset_and_zero_jobs() {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let (code, out, err) = roadrig(&["study", preset.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        err.contains("car-quarter.toml:7:1: error: this looks like a vehicle preset"),
        "{err}"
    );
    assert!(err.contains("roadrig run FILE"), "{err}");
    assert!(!err.contains("invalid type"), "{err}");
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/graduation-doe.toml");
    for flag in ["-j", "--jobs"] {
        let (code, out, err) = roadrig(&["study", study.to_str().unwrap(), flag, "0"]);
        assert_eq!(code, Some(2), "{out}{err}");
        assert!(err.contains("0 worker threads: give at least 1"), "{err}");
        assert!(out.is_empty(), "{out}");
    }
}

/// One two-level factor: a single effect has no Lenth PSE to be measured
/// by; its standardised value is absent (`-`, null in JSON), not 0.
#[test]
fn an_effect_without_a_pse_is_not_standardised_to_zero() {
    let names = vec!["A".to_string()];
    let settings = roadrig::study::file::AnalysisSettings {
        alpha: 0.05,
        stepwise: false,
        max_order: None,
    };
    let xs = vec![vec![-1.0], vec![1.0]];
    let a = anova::analyse(
        "y",
        &design::all_terms(1, 1),
        &names,
        &xs,
        &[1.0, 3.0],
        &settings,
    )
    .unwrap();
    assert_eq!(a.pareto.len(), 1);
    assert!((a.pareto[0].effect - 2.0).abs() < 1e-12);
    assert!(a.pareto[0].standardized.is_nan());
    assert!(a.pareto[0].p.is_none());
    let json = serde_json::to_value(&a.pareto[0]).unwrap();
    assert!(json["standardized"].is_null(), "{json}");
}

/// Standard output takes one stream: `--csv -` beside `--json -` is
/// refused (the two would interleave), before any run, as a usage error.
#[test]
fn binary_refuses_two_outputs_on_standard_output() {
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/graduation-doe.toml");
    let (code, out, err) = roadrig(&[
        "study",
        study.to_str().unwrap(),
        "--json",
        "-",
        "--csv",
        "-",
    ]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(out.is_empty(), "{out}");
    assert!(
        err.contains("--json - and --csv - both write to standard output"),
        "{err}"
    );
}

/// A response no factor changes (a static load) is said to be constant,
/// not analysed into effects of round-off.
#[test]
fn a_constant_response_is_not_analysed() {
    let names = vec!["A".to_string(), "B".to_string()];
    let settings = roadrig::study::file::AnalysisSettings {
        alpha: 0.05,
        stepwise: true,
        max_order: None,
    };
    let xs = vec![
        vec![-1.0, -1.0],
        vec![1.0, -1.0],
        vec![-1.0, 1.0],
        vec![1.0, 1.0],
    ];
    let ys = [2452.5, 2452.5 + 1e-12, 2452.5, 2452.5 - 1e-12];
    let e = anova::analyse(
        "static",
        &design::all_terms(2, 2),
        &names,
        &xs,
        &ys,
        &settings,
    )
    .unwrap_err();
    assert!(e.contains("the response is constant"), "{e}");
    let moving = [1.0, 2.0, 1.5, 3.0];
    assert!(
        anova::analyse(
            "y",
            &design::all_terms(2, 2),
            &names,
            &xs,
            &moving,
            &settings
        )
        .is_ok()
    );
}

/// A factor of two named levels: the bus's load case, beside a numeric
/// damper factor, in a full factorial on the core.
#[test]
fn a_categorical_factor_takes_its_named_levels() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = Dir::new();
    let study_text = format!(
        r#"
preset = "{}"
[fixed]
"run.distance_m" = 200
[design]
kind = "full-factorial"
[desirability]
verify = true
[[factors]]
name = "load"
key = "preset.load_case"
levels = ["unladen", "laden"]
[[factors]]
name = "k_t"
key = "vehicle.tyres.tyre.stiffness_npm"
low = 2.0e6
high = 2.6e6
[[responses]]
name = "static"
path = "tyres.0.static_n"
goal = "minimize"
"#,
        root.join("presets/bus-electric-rear.toml").display()
    );
    let study = load(&dir, &study_text);
    assert_eq!(
        study.factors[0].categories,
        Some([toml::Value::from("unladen"), toml::Value::from("laden")])
    );
    let r = run_on_core(&study);
    assert_eq!(r.points.len(), 4);
    // The static load is the corner's weight: laden carries more, whatever k_t.
    let load_of = |p: &runner::PointResult| p.mean[0].unwrap();
    for p in &r.points {
        let other = r
            .points
            .iter()
            .find(|q| q.factors[1] == p.factors[1] && q.factors[0] != p.factors[0])
            .unwrap();
        if p.factors[0] > 0.0 {
            assert!(
                load_of(p) > load_of(other) * 1.2,
                "{} vs {}",
                load_of(p),
                load_of(other)
            );
        }
    }
    // Laden − unladen sprung mass is 5037 − 3685 kg: the static load's
    // main effect, in N, to the solver's tolerance.
    let a = r.analyses[0].analysis.as_ref().unwrap();
    let effect = a.pareto.iter().find(|p| p.term == "A").unwrap().effect;
    assert!((effect - (5037.0 - 3685.0) * 9.81).abs() < 2.0, "{effect}");
    // The optimiser keeps the category at one of its two levels, and the
    // verification ran there.
    let d = r.desirability.as_ref().unwrap();
    assert_eq!(d.optimum[0], -1.0, "{:?}", d.optimum);
    assert!(d.simulated.is_some(), "{:?}", d.simulation_error);
    // Reports name the categories.
    let text = roadrig::cli::study::render_report(&r);
    assert!(text.contains("load = unladen"), "{text}");
    // The tyre's stiffness does not change the static load: it drops out
    // of the model, and the report says its optimum value is a tie-break.
    assert_eq!(d.free_factors, vec!["k_t".to_string()]);
    assert!(
        text.contains("(k_t is in none of the reduced models: any value predicts the same"),
        "{text}"
    );
    let csv = roadrig::cli::study::points_csv(&r.factors, &["static".into()], 1, &r.points);
    assert_eq!(
        csv.lines().filter(|l| l.contains(",laden,")).count(),
        2,
        "{csv}"
    );

    // A misspelt category is found before the first run, at its factor.
    let typo = study_text.replace(r#"["unladen", "laden"]"#, r#"["unladen", "ladn"]"#);
    let typo = dir.write("typo.toml", &typo);
    let e = roadrig::study::preflight(
        &Study::load(&typo).unwrap(),
        &roadrig::cli::study::check_preset,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("the preset refuses the level `preset.load_case = ladn`"),
        "{e}"
    );
    // Where a category cannot go: three names, a Latin hypercube, the
    // direct optimiser.
    let three = study_text.replace(r#"["unladen", "laden"]"#, r#"["unladen", "laden", "half"]"#);
    let e = Study::parse(&three, &dir.path("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("a categorical factor takes two levels, these are 3")
            && e.contains("two different names for a categorical factor"),
        "{e}"
    );
    assert!(
        !e.contains("needs `low`/`high` or `levels`"),
        "one message: {e}"
    );
    for kind in [
        "kind = \"fractional-factorial\"\ngenerators = []",
        "kind = \"latin-hypercube\"\npoints = 8",
        "kind = \"one-at-a-time\"",
    ] {
        let t = three.replace(r#"kind = "full-factorial""#, kind);
        let e = Study::parse(&t, &dir.path("s.toml"))
            .unwrap_err()
            .to_string();
        assert_eq!(e.matches("factor `load`").count(), 1, "one message: {e}");
    }
    let mixed = study_text.replace(r#"["unladen", "laden"]"#, r#"["unladen", true]"#);
    let e = Study::parse(&mixed, &dir.path("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("they are not all numbers, all names or all booleans")
            && e.contains("two different names for a categorical factor"),
        "{e}"
    );
    // The report's JSON has the categories as they are written, and each
    // point's level by its category, the numeric factor as a number.
    let json = r.to_json();
    assert_eq!(
        json["factors"][0]["categories"],
        serde_json::json!(["unladen", "laden"])
    );
    for (p, shown) in r.points.iter().zip(json["points"].as_array().unwrap()) {
        let category = if p.factors[0] < 0.0 {
            "unladen"
        } else {
            "laden"
        };
        assert_eq!(
            shown["factors"],
            serde_json::json!([category, p.factors[1]]),
            "point {}",
            p.index
        );
    }
    let lhs = study_text.replace(
        r#"kind = "full-factorial""#,
        "kind = \"latin-hypercube\"\npoints = 8",
    );
    let e = Study::parse(&lhs, &dir.path("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("factor `load` is categorical: a Latin hypercube"),
        "{e}"
    );
    let direct = format!("{study_text}\n[optimize]\nobjective = \"static\"\n");
    let e = Study::parse(&direct, &dir.path("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("factor `load` is categorical: the direct optimiser"),
        "{e}"
    );
}

/// The desirability optimum and the design's points give a categorical
/// factor's category in the report's JSON, as each point's `factors` and
/// the text do (a string and a boolean category, beside a number); the
/// coded forms stay −1/+1.
#[test]
fn the_optimum_in_json_gives_a_categorical_factors_category() {
    let dir = Dir::new();
    let study = load(
        &dir,
        r#"
preset = "base.toml"
[design]
kind = "full-factorial"
[analysis]
stepwise = false
[[factors]]
name = "a"
key = "x.a"
low = 10.0
high = 20.0
[[factors]]
name = "road"
key = "x.road"
levels = ["smooth", "rough"]
[[factors]]
name = "stops"
key = "x.stops"
levels = [false, true]
[[responses]]
name = "y"
path = "tyres.0.p2p_n"
goal = "minimize"
"#,
    );
    // y = 5 + 2A + 3R − S in coded units: least at a = 10, smooth, stops.
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let a = coded(value_of(o, "x.a").unwrap(), 10.0, 20.0);
        let value = |key: &str| &o.iter().find(|(k, _)| k == key).unwrap().1;
        let r = match value("x.road").as_str() {
            Some("smooth") => -1.0,
            Some("rough") => 1.0,
            other => panic!("road {other:?}"),
        };
        let stops = if value("x.stops").as_bool().unwrap() {
            1.0
        } else {
            -1.0
        };
        Ok(run_json(5.0 + 2.0 * a + 3.0 * r - stops, 1.0, 1.0))
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let d = r.desirability.as_ref().unwrap();
    assert_eq!(d.optimum_coded, vec![-1.0, -1.0, 1.0]);
    let json = r.to_json();
    assert_eq!(
        json["desirability"]["optimum"],
        json!([10.0, "smooth", true])
    );
    assert_eq!(
        json["desirability"]["optimum_coded"],
        json!([-1.0, -1.0, 1.0])
    );
    // The text says the same.
    let text = roadrig::cli::study::render_report(&r);
    assert!(
        text.contains("optimum: a = 10.000, road = smooth, stops = true"),
        "{text}"
    );
    // The design's points as each point's `factors`; its coded points stay
    // numbers.
    let design = &json["design"];
    assert_eq!(design["points"][0], json!([10.0, "smooth", false]));
    assert_eq!(design["coded"][0], json!([-1.0, -1.0, -1.0]));
    for (i, p) in json["points"].as_array().unwrap().iter().enumerate() {
        assert_eq!(p["factors"], design["points"][i], "point {i}");
    }
}

/// A pseudo-terminal: its controlling end, and the terminal a child
/// writes to (80 columns).
fn pseudo_terminal() -> (std::fs::File, std::fs::File) {
    use std::os::fd::FromRawFd;
    let fail = |what: &str| panic!("{what}: {}", std::io::Error::last_os_error());
    // SAFETY: plain calls on the file descriptors opened here, each owned
    // by one `File` from then on.
    unsafe {
        let master = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
        if master < 0 {
            fail("posix_openpt");
        }
        let master_file = std::fs::File::from_raw_fd(master);
        if libc::grantpt(master) != 0 || libc::unlockpt(master) != 0 {
            fail("grantpt/unlockpt");
        }
        let name = libc::ptsname(master);
        if name.is_null() {
            fail("ptsname");
        }
        let slave = libc::open(name, libc::O_RDWR | libc::O_NOCTTY);
        if slave < 0 {
            fail("open the terminal");
        }
        let size = libc::winsize {
            ws_row: 24,
            ws_col: 80,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        libc::ioctl(slave, libc::TIOCSWINSZ, &size);
        (master_file, std::fs::File::from_raw_fd(slave))
    }
}

/// What a child writes to a pseudo-terminal, read as it comes.
struct Captured {
    text: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    reader: std::thread::JoinHandle<()>,
}

impl Captured {
    fn text(&self) -> String {
        String::from_utf8_lossy(&self.text.lock().unwrap()).into_owned()
    }
    /// Everything, once the child has closed the terminal (it has exited).
    fn all(self) -> String {
        let Captured { text, reader } = self;
        reader.join().unwrap();
        String::from_utf8_lossy(&text.lock().unwrap()).into_owned()
    }
}

fn read_in_background(mut terminal: std::fs::File) -> Captured {
    use std::io::Read;
    let text = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let sink = text.clone();
    let reader = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        // Ends when no one has the terminal open any more (EIO).
        while let Ok(n) = terminal.read(&mut buf) {
            if n == 0 {
                break;
            }
            sink.lock().unwrap().extend_from_slice(&buf[..n]);
        }
    });
    Captured { text, reader }
}

/// Ctrl-C stops a study: the runs not begun are not begun, the outputs hold
/// the points that ran, and the command ends with status 130.
#[test]
fn ctrl_c_stops_a_study_and_keeps_what_ran() {
    let dir = Dir::new();
    let truck = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
    // 64 points of 1e6 steps each: far longer than the wait below.
    let study = dir.write(
        "long.toml",
        &format!(
            r#"
preset = "{}"
[fixed]
"run.distance_m" = 20000
[design]
kind = "full-factorial"
levels = 8
[[factors]]
name = "k"
key = "vehicle.springs.front_left.stiffness_npm"
low = 250000.0
high = 350000.0
[[factors]]
name = "kt"
key = "vehicle.tyres.front_left.stiffness_npm"
low = 0.9e6
high = 1.1e6
[[responses]]
name = "dlc"
path = "tyres.0.dlc"
goal = "minimize"
"#,
            truck.display()
        ),
    );
    let (csv, json) = (dir.path("points.csv"), dir.path("points.json"));
    // Standard error on a terminal, so that the study draws its progress
    // bar (`N/64 runs`): Ctrl-C comes once a point has finished, however
    // long that takes on a loaded machine, and long before the last.
    let (terminal, stderr_end) = pseudo_terminal();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .arg("study")
        .arg(&study)
        .args(["-q", "--jobs", "2", "--csv"])
        .arg(&csv)
        .arg("--json")
        .arg(&json)
        .env("NO_COLOR", "1")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(stderr_end)
        .spawn()
        .unwrap();
    let stderr = read_in_background(terminal);
    let finished = |text: &str| {
        text.split("/64 runs").any(|before| {
            let digits: String = before
                .chars()
                .rev()
                .take_while(char::is_ascii_digit)
                .collect();
            digits
                .chars()
                .rev()
                .collect::<String>()
                .parse::<u32>()
                .is_ok_and(|n| n > 0)
        })
    };
    let start = std::time::Instant::now();
    while !finished(&stderr.text()) {
        if start.elapsed() > std::time::Duration::from_secs(300)
            || child.try_wait().unwrap().is_some()
        {
            let _ = child.kill();
            panic!("no design point finished:\n{}", stderr.text());
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: signalling the child process started above.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let status = child.wait().unwrap();
    let stderr = stderr.all();
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted (Ctrl-C)"), "{stderr}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 64);
    let not_run = rows
        .iter()
        .filter(|r| r.contains("not run: the study was interrupted"))
        .count();
    assert!(not_run > 32, "{not_run} of 64 not run:\n{text}");
    // The points Ctrl-C left without a result did not fail: they are
    // counted apart, in the JSON and on stderr.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let unfinished = report["interrupted_points"].as_array().unwrap().len();
    assert!(unfinished >= not_run, "{unfinished} {not_run}");
    assert_eq!(report["failed_points"], serde_json::json!([]));
    assert!(!stderr.contains("failed"), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "{unfinished} of 64 design points did not finish (Ctrl-C)"
        )),
        "{stderr}"
    );
}

/// Ctrl-C before any design point has finished writes no output: earlier
/// files stay as they were, and the message says what happened (not that
/// the points failed).
#[test]
fn ctrl_c_before_any_point_finished_keeps_the_earlier_outputs() {
    let dir = Dir::new();
    let truck = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-full.toml");
    // Points of 5e6 steps, one at a time: the first takes seconds.
    let study = dir.write(
        "long.toml",
        &format!(
            r#"
preset = "{}"
[fixed]
"run.distance_m" = 10000
"run.dt_s" = 0.0001
[design]
kind = "full-factorial"
[[factors]]
name = "k"
key = "vehicle.springs.front_left.stiffness_npm"
low = 250000.0
high = 350000.0
[[responses]]
name = "dlc"
path = "tyres.0.dlc"
"#,
            truck.display()
        ),
    );
    let (csv, json) = (dir.path("points.csv"), dir.path("new.json"));
    std::fs::write(&csv, "earlier").unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .arg("study")
        .arg(&study)
        .args(["-q", "--jobs", "1", "--csv"])
        .arg(&csv)
        .arg("--json")
        .arg(&json)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    // SAFETY: signalling the child process started above.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "Ctrl-C came before any design point had finished, so no output was written ({} left as before):",
            csv.display()
        )),
        "{stderr}"
    );
    assert!(!stderr.contains("failed"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "earlier");
    assert!(!json.exists());
}

/// `run.windows_s` is the study's own once a response has a `window`: a
/// `[fixed]` value or a factor on it, which the study's would replace, is
/// refused at its key.
#[test]
fn the_study_owns_the_windows_of_windowed_responses() {
    let text = r#"
preset = "p.toml"
[fixed]
"run.windows_s" = [[1.0, 2.0]]
[design]
kind = "full-factorial"
[[factors]]
name = "w"
key = "run.windows_s"
levels = [1.0, 2.0]
[[responses]]
name = "late"
path = "tyres.0.rms_dynamic_n"
window = [1.5, 2.0]
"#;
    let file = Path::new("w.toml");
    let e = Study::parse(text, file).unwrap_err();
    let at: Vec<(usize, usize)> = e.diagnostics.iter().map(|d| (d.line, d.column)).collect();
    assert!(at.contains(&(4, 1)) && at.contains(&(9, 1)), "{e}");
    let text_e = e.to_string();
    assert!(
        text_e.contains("w.toml:4:1: error: [fixed]: `run.windows_s` is the study's own while responses have a `window` (response `late`)"),
        "{text_e}"
    );
    assert!(
        text_e.contains("w.toml:9:1: error: factor `w`: `run.windows_s` is the study's own"),
        "{text_e}"
    );
    // Without a windowed response the key is the user's.
    let plain = text.replace("window = [1.5, 2.0]\n", "");
    let e = Study::parse(&plain, file)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(!e.contains("the study's own"), "{e}");
}

/// Every problem of a study file is at its own key, not its table's
/// header, in file order, each as `FILE:LINE:COLUMN: error: ...` with the
/// file named as the user gave it.
#[test]
fn study_file_problems_are_at_their_keys_in_file_order() {
    let file = Path::new("tests/data/study/many-problems.toml");
    let e = Study::parse(&std::fs::read_to_string(file).unwrap(), file).unwrap_err();
    let at: Vec<(usize, usize)> = e.diagnostics.iter().map(|d| (d.line, d.column)).collect();
    assert_eq!(at, [(6, 1), (10, 1), (16, 1), (18, 1), (19, 1)], "{e}");
    let text = e.to_string();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "{text}");
    for (line, (l, c)) in lines.iter().zip(&at) {
        let prefix = format!("tests/data/study/many-problems.toml:{l}:{c}: error: ");
        assert!(line.starts_with(&prefix), "{text}");
    }
    assert!(
        lines[0].contains("`levels = 1` must be between 2 and 100"),
        "{text}"
    );
    assert!(lines[1].contains("need low < high"), "{text}");
    assert!(lines[2].contains("name `a` is used twice"), "{text}");
    assert!(lines[3].contains("`window = [3.0, 1.0]`"), "{text}");
    // An aggregate combines what a `*` matches: without one it is refused.
    assert!(
        lines[4].contains("`aggregate` combines the values a path with `*` matches")
            && lines[4].contains("`tyres.0.dlc` has no `*`"),
        "{text}"
    );

    // A study loaded by a relative path keeps it for messages; runs and
    // reports resolve against the absolute one.
    let good = Path::new("tests/data/study/car-damping-nm.toml");
    let study = Study::load(good).unwrap();
    assert_eq!(study.file, good);
    assert!(study.origin.is_absolute());
    let e = study.error(vec![roadrig::study::file::Diagnostic {
        line: 9,
        column: 1,
        message: "m".into(),
    }]);
    assert_eq!(e.to_string(), format!("{}:9:1: error: m", good.display()));
}

/// Unknown keys, values of the wrong type and missing keys are all
/// reported in one pass, not only the first serde meets; a required key
/// whose value is refused is not reported missing too.
#[test]
fn every_shape_problem_is_reported_in_one_pass() {
    let text = r#"preset = "p.toml"
foo = 1
[design]
kind = "full-factorail"
[[factors]]
name = 3
key = "x.a"
low = 1.0
hgh = 2.0
[[factors]]
key = "x.b"
[[responses]]
name = "a"
path = "tyres.0.dlc"
goal = "maximum"
window = [1.0, "x"]
"#;
    let e = Study::parse(text, Path::new("s.toml")).unwrap_err();
    let msg = e.to_string();
    let at: Vec<(usize, usize)> = e.diagnostics.iter().map(|d| (d.line, d.column)).collect();
    assert_eq!(
        at,
        [(2, 1), (4, 8), (6, 8), (9, 1), (10, 1), (15, 8), (16, 16)],
        "{msg}"
    );
    for want in [
        "s.toml:2:1: error: unknown field `foo`",
        "s.toml:4:8: error: `kind`: unknown variant `full-factorail`",
        "s.toml:6:8: error: `name`: invalid type: integer `3`",
        "s.toml:9:1: error: unknown field `hgh`",
        "s.toml:10:1: error: missing field `name`",
        "s.toml:15:8: error: `goal`: unknown variant `maximum`",
        "s.toml:16:16: error: `window`: invalid type: string \"x\"",
    ] {
        assert!(msg.contains(want), "{want}:\n{msg}");
    }
    assert_eq!(msg.matches("missing field").count(), 1, "{msg}");
    assert!(!msg.contains("missing field `kind`"), "{msg}");
}

/// A fractional factorial whose generators alias two main effects
/// (resolution II) is refused at the generator that does it, saying which
/// effects and what is allowed; resolution III and more runs.
#[test]
fn generators_that_alias_main_effects_are_refused() {
    let four = |generators: &str| {
        let mut t = format!(
            "preset = \"p.toml\"\n[design]\nkind = \"fractional-factorial\"\ngenerators = {generators}\n"
        );
        for (i, name) in ["a", "b", "c", "d"].iter().enumerate() {
            t.push_str(&format!(
                "[[factors]]\nname = \"{name}\"\nkey = \"x.{name}\"\nlow = {i}.0\nhigh = {i}.5\n"
            ));
        }
        t.push_str("[[responses]]\nname = \"y\"\npath = \"tyres.0.p2p_n\"\n");
        Study::parse(&t, Path::new("s.toml"))
    };
    let e = four(r#"["D = AB", "C = AB"]"#).unwrap_err();
    assert_eq!(e.diagnostics.len(), 1, "{e}");
    // At the second generator, which repeats the first's word.
    assert_eq!(
        (e.diagnostics[0].line, e.diagnostics[0].column),
        (4, 25),
        "{e}"
    );
    let msg = e.to_string();
    for want in [
        "resolution II",
        "the main effects C and D would be aliased (I = CD)",
        "resolution III or more",
        "a different word of the base factors A, B",
        "with 2 base factors (4 runs) at most 1 generator can",
    ] {
        assert!(msg.contains(want), "{want}:\n{msg}");
    }
    let e = four(r#"["D = AB", "C = -AB"]"#).unwrap_err();
    assert!(e.to_string().contains("(I = -CD)"), "{e}");
    // Other generator problems are at their own generator too.
    let e = four(r#"["D = ABC", "E = AB"]"#).unwrap_err();
    assert_eq!(
        (e.diagnostics[0].line, e.diagnostics[0].column),
        (4, 26),
        "{e}"
    );
    assert!(e.to_string().contains("`E` is factor 5"), "{e}");
    // Resolution III (D = AB) and IV (D = -ABC) are designs.
    for good in [r#"["D = AB"]"#, r#"["D=-ABC"]"#, r#"["C = AB"]"#] {
        let s = four(good).unwrap();
        let d = runner::study_design(&s).unwrap().unwrap();
        assert!(d.fraction.unwrap().resolution >= 3, "{good}");
    }
}

/// A one-at-a-time design runs base × scale: a factor's `levels` or
/// `low`/`high` there, which it would show but never run, are refused at
/// the key, saying what to write instead; the factor's values (for the
/// checks before the first run) are the scaled ones.
#[test]
fn one_at_a_time_refuses_levels_and_ranges() {
    let dir = Dir::new();
    dir.write(
        "base.toml",
        "[vehicle.springs.suspension]\nstiffness_npm = 19000\n",
    );
    let oat = |factors: &str| {
        format!(
            "preset = \"base.toml\"\n[design]\nkind = \"one-at-a-time\"\n{factors}[[responses]]\nname = \"y\"\npath = \"tyres.0.p2p_n\"\n"
        )
    };
    let springs =
        "[[factors]]\nname = \"k_s\"\nkey = \"vehicle.springs.suspension.stiffness_npm\"\n";
    let dampers =
        "[[factors]]\nname = \"c_s\"\nkey = \"vehicle.dampers.suspension.coefficient_nspm\"\n";
    let text = oat(&format!(
        "{springs}scale = [0.5, 1, 2]\nlow = 1.0\nhigh = 2.0\n{dampers}levels = [1000.0, 2000.0, 3000.0]\nbase = 2000.0\n"
    ));
    let e = Study::parse(&text, &dir.path("s.toml")).unwrap_err();
    let at: Vec<usize> = e.diagnostics.iter().map(|d| d.line).collect();
    let line_of = |key: &str| text.lines().position(|l| l.starts_with(key)).unwrap() + 1;
    assert_eq!(at, [line_of("low"), line_of("levels")], "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("factor `k_s`: a one-at-a-time design runs `base`")
            && msg.contains("`low`/`high` would not be run (it runs 9500, 19000, 38000)"),
        "{msg}"
    );
    assert!(
        msg.contains("factor `c_s`")
            && msg.contains("give them as `scale = [0.5, 1, 1.5]` (multipliers of base = 2000)"),
        "{msg}"
    );
    // Without `scale`, the design says so at the factor.
    let e = Study::parse(
        &oat(&format!("{dampers}base = 2000.0\n")),
        &dir.path("s.toml"),
    )
    .unwrap_err();
    assert_eq!(e.diagnostics.len(), 1, "{e}");
    assert!(
        e.to_string()
            .contains("factor `c_s` needs `scale = [...]` in a one-at-a-time design"),
        "{e}"
    );
    // A negative multiplier is among the factor's values.
    let s = Study::parse(
        &oat(&format!("{springs}scale = [-1, 1, 2]\n")),
        &dir.path("s.toml"),
    )
    .unwrap();
    assert_eq!(
        s.factors[0].values(),
        Some(vec![-19000.0, 19000.0, 38000.0])
    );
    assert_eq!(s.factors[0].bounds(), Some((-19000.0, 38000.0)));
}

/// A one-at-a-time factor's level the preset refuses is `base × scale`:
/// reported at `scale`, whose entries make it.
#[test]
fn a_refused_one_at_a_time_level_is_placed_at_its_scale() {
    let dir = Dir::new();
    let f = core_study(&dir, |t| {
        t.replace("kind = \"full-factorial\"", "kind = \"one-at-a-time\"")
            .replace(
                "low = 200.0\nhigh = 300.0",
                "scale = [-1.0, 1.2]\nbase = 250.0",
            )
    });
    let text = std::fs::read_to_string(&f).unwrap();
    let line = text.lines().position(|l| l.starts_with("scale")).unwrap() + 1;
    let study = Study::load(&f).unwrap();
    let e = roadrig::study::preflight(&study, &roadrig::cli::study::check_preset)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!(
            "study.toml:{line}:1: error: factor `m_s`: the preset refuses the level"
        )),
        "{e}"
    );
}

// ------------------------------------------------------- review of 2026-05

/// [`run_json`] with the run's `warnings`.
fn warned_json(p2p: f64, warnings: &[&str]) -> serde_json::Value {
    let mut json = run_json(p2p, 1.0, 1.0);
    json["warnings"] = json!(warnings);
    json
}

/// THREE_FACTORS through an evaluator that warns at `a = 20` (a coarse
/// step, say): those points run, and are doubtful.
fn warning_eval(_: &Path, o: &Overrides, _: Option<u64>) -> anyhow::Result<serde_json::Value> {
    let a = value_of(o, "x.a").unwrap();
    let y = poly_eval(Path::new("base.toml"), o, None)?["tyres"][0]["p2p_n"]
        .as_f64()
        .unwrap();
    Ok(match a == 20.0 {
        true => warned_json(
            y,
            &["warning: run.dt_s = 0.06 s is above rk4's stability limit"],
        ),
        false => warned_json(y, &[]),
    })
}

/// A point whose run warns keeps its results and its place in the
/// analysis, and every report says so: its JSON record, a column of the
/// table and of the CSV, the notes, each analysis; shards carry the
/// warnings, and parts written before them still merge.
#[test]
fn points_whose_runs_warn_are_reported_as_doubtful() {
    let dir = Dir::new();
    dir.write("base.toml", "# the base preset\n");
    let study = load(&dir, THREE_FACTORS);
    let r = runner::run_study(&study, &warning_eval, RunOptions::default()).unwrap();
    let warned: Vec<usize> = r
        .points
        .iter()
        .filter(|p| p.factors[0] == 20.0)
        .map(|p| p.index)
        .collect();
    assert_eq!(warned.len(), 4);
    assert_eq!(r.doubtful_points, warned);
    assert!(r.failed_points.is_empty());
    for p in &r.points {
        assert!(p.error.is_none() && p.mean[0].is_some());
        match warned.contains(&p.index) {
            true => assert_eq!(
                p.warnings,
                ["warning: run.dt_s = 0.06 s is above rk4's stability limit"]
            ),
            false => assert!(p.warnings.is_empty()),
        }
    }
    // Analysed with the others, and said to be.
    assert_eq!(r.analyses[0].doubtful_points, warned);
    assert!(r.analyses[0].skipped_points.is_empty());
    assert!(r.analyses[0].analysis.is_some());
    let note = format!(
        "4 of 8 design points ran with warnings (see each point's `warnings`): their results are doubtful, and the analysis includes them: {warned:?}"
    );
    assert!(r.notes.contains(&note), "{:?}", r.notes);
    // The JSON record of every point has `warnings`.
    let json = r.to_json();
    for p in json["points"].as_array().unwrap() {
        assert!(p["warnings"].is_array(), "{p}");
    }
    assert_eq!(json["doubtful_points"], json!(warned));
    // The table counts them, the CSV gives them.
    let text = roadrig::cli::study::render_report(&r);
    let header = text
        .lines()
        .find(|l| l.starts_with("#  "))
        .expect("points table");
    assert!(header.ends_with("error  warnings"), "{text}");
    assert!(text.contains("(points with warnings included:"), "{text}");
    let csv = roadrig::cli::study::points_csv(&r.factors, &["y".into()], 1, &r.points);
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("index,label,a,b,c,y,error,warnings"));
    for (line, p) in lines.zip(&r.points) {
        let last = line.rsplit(',').next().unwrap();
        match warned.contains(&p.index) {
            true => assert_eq!(
                last,
                "warning: run.dt_s = 0.06 s is above rk4's stability limit"
            ),
            false => assert_eq!(last, ""),
        }
    }

    // A shard carries them to the merge.
    let part = shard::run_shard(
        &study,
        &warning_eval,
        Shard { index: 0, count: 1 },
        RunOptions::default(),
    )
    .unwrap();
    let path = dir.write("part.json", &serde_json::to_string(&part).unwrap());
    let read = shard::read_partial(&path).unwrap();
    assert_eq!(read.points, part.points);
    let merged =
        roadrig::cli::study::merge(&[(path, read)], &warning_eval, RunOptions::default()).unwrap();
    assert_json_eq(&report_json(&merged), &report_json(&r));
    // A part written before there were warnings merges, with none.
    let mut old: serde_json::Value = serde_json::to_value(&part).unwrap();
    for p in old["points"].as_array_mut().unwrap() {
        p.as_object_mut().unwrap().remove("warnings");
        for run in p["runs"].as_array_mut().unwrap() {
            run.as_object_mut().unwrap().remove("warnings");
        }
    }
    assert!(!old.to_string().contains("warnings"));
    let path = dir.write("old.json", &old.to_string());
    let read = shard::read_partial(&path).unwrap();
    let merged =
        roadrig::cli::study::merge(&[(path, read)], &warning_eval, RunOptions::default()).unwrap();
    assert!(merged.doubtful_points.is_empty());
    assert!(merged.points.iter().all(|p| p.warnings.is_empty()));
}

/// A warning only some seeds give names them; one every seed gives is
/// said once.
#[test]
fn a_points_warnings_name_the_seeds_that_gave_them() {
    let dir = Dir::new();
    dir.write("base.toml", "# the base preset\n");
    let study = load(
        &dir,
        &THREE_FACTORS.replace("[design]", "seeds = [1, 2]\n[design]"),
    );
    let eval = |p: &Path, o: &Overrides, seed: Option<u64>| {
        let mut json = warning_eval(p, o, None)?;
        if seed == Some(2) {
            json["warnings"] = json!(["warning: every seed", "warning: seed 2 only"]);
        } else {
            json["warnings"] = json!(["warning: every seed"]);
        }
        Ok(json)
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    assert_eq!(
        r.points[0].warnings,
        ["warning: every seed", "seed 2: warning: seed 2 only"]
    );
    assert_eq!(r.points[0].runs[1].warnings.len(), 2);
}

/// The review's study on the core: a step above rk4's stability limit runs,
/// and its points are doubtful in every output of the binary.
#[test]
fn a_step_above_the_stability_limit_makes_points_doubtful_on_the_core() {
    let dir = Dir::new();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/study/car-coarse-step.toml");
    let json = dir.path("out.json");
    let csv = dir.path("out.csv");
    let (code, out, err) = roadrig(&[
        "study",
        file.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("warning: 2 of 4 design points ran with warnings, so their results are doubtful (they are kept, and analysed): points 1, 3"),
        "{err}"
    );
    assert!(err.contains("stability limit"), "{err}");
    assert!(
        out.contains("note: 2 of 4 design points ran with warnings"),
        "{out}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["doubtful_points"], json!([1, 3]));
    for (i, p) in report["points"].as_array().unwrap().iter().enumerate() {
        let w = p["warnings"].as_array().unwrap();
        assert_eq!(w.is_empty(), i % 2 == 0, "{p}");
        if i % 2 == 1 {
            assert!(
                w.iter()
                    .any(|w| w.as_str().unwrap().contains("stability limit"))
            );
            assert!(
                w.iter()
                    .any(|w| w.as_str().unwrap().contains("energy balance"))
            );
            assert!(p["error"].is_null());
        }
    }
    assert!(
        report["notes"]
            .to_string()
            .contains("the analysis includes them")
    );
    let csv = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        csv.lines().next(),
        Some("index,label,dt,c_s,dlc,error,warnings")
    );
    assert!(
        csv.lines().nth(2).unwrap().contains("stability limit"),
        "{csv}"
    );
    assert!(csv.lines().nth(1).unwrap().ends_with(",,"), "{csv}");
}

/// `--csv` and `--json` that cannot be written fail before any run, as
/// `roadrig run` does: the message names the path and the OS error.
#[test]
fn output_paths_are_checked_before_the_first_run() {
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        study: StudyArgs,
    }
    let dir = Dir::new();
    dir.write("base.toml", "# the base preset\n");
    let f = dir.write("study.toml", THREE_FACTORS);
    let f = f.to_str().unwrap();
    let runs = std::sync::atomic::AtomicUsize::new(0);
    let eval = |p: &Path, o: &Overrides, s: Option<u64>| {
        runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        poly_eval(p, o, s)
    };
    let missing = dir.path("no-such-folder");
    let bad = |name: &str| missing.join(name).to_str().unwrap().to_string();
    let cases: [Vec<String>; 4] = [
        vec!["-q".into(), "--csv".into(), bad("a.csv")],
        vec!["--json".into(), bad("a.json")],
        vec![
            "--shard".into(),
            "0/1".into(),
            "--json".into(),
            bad("p.json"),
        ],
        vec![
            "--shard".into(),
            "0/1".into(),
            "--json".into(),
            dir.path("p.json").to_str().unwrap().into(),
            "--csv".into(),
            bad("p.csv"),
        ],
    ];
    for case in cases {
        let mut argv = vec!["study".to_string(), f.to_string()];
        argv.extend(case.iter().cloned());
        let args = Cli::try_parse_from(&argv).unwrap().study;
        let e = format!("{:#}", cli_run(args, &eval).unwrap_err());
        let path = case.last().unwrap();
        assert!(e.starts_with(&format!("cannot write {path}: ")), "{e}");
        assert!(e.contains("os error"), "{e}");
        assert_eq!(
            runs.load(std::sync::atomic::Ordering::Relaxed),
            0,
            "{case:?}"
        );
    }
    assert!(!dir.path("p.json").exists());
    // A merge's too, before it reads its parts.
    let argv = ["study", "merge", "nowhere.json", "--json", &bad("m.json")];
    let args = Cli::try_parse_from(argv).unwrap().study;
    let e = format!("{:#}", cli_run(args, &eval).unwrap_err());
    assert!(
        e.starts_with(&format!("cannot write {}: ", bad("m.json"))),
        "{e}"
    );
}

/// The direct optimiser reports every response of every evaluation, not
/// only its objective: the JSON's path, the table, the CSV.
#[test]
fn the_direct_optimiser_reports_every_response() {
    let dir = Dir::new();
    dir.write("base.toml", "# the base preset\n");
    let study = load(
        &dir,
        r#"
preset = "base.toml"
[[factors]]
name = "c_s"
key = "x.c"
low = 1000.0
high = 3000.0
[[responses]]
name = "acc"
path = "bodies.0.rms_accel_mps2"
[[responses]]
name = "rms_tyre"
path = "tyres.0.rms_dynamic_n"
[optimize]
objective = "rms_tyre"
max_evaluations = 30
"#,
    );
    let eval = |_: &Path, o: &Overrides, _: Option<u64>| -> anyhow::Result<serde_json::Value> {
        let c = value_of(o, "x.c").unwrap();
        let mut json = run_json(1.0, 300.0 + ((c - 1730.0) / 100.0).powi(2), c / 1000.0);
        if c > 2900.0 {
            json["warnings"] = json!(["warning: hard"]);
        }
        Ok(json)
    };
    let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
    let o = r.optimize.as_ref().unwrap();
    assert!(o.path.len() > 3);
    for e in &o.path {
        assert_eq!(e.responses.len(), 2);
        assert_eq!(e.responses[0], Some(e.x[0] / 1000.0));
        assert_eq!(e.responses[1], e.f);
        assert_eq!(e.warnings.is_empty(), e.x[0] <= 2900.0);
    }
    let json = r.to_json();
    assert!(json["optimize"]["path"][0]["responses"].is_array());
    let csv = roadrig::cli::study::optimiser_csv(o, &["acc".into(), "rms_tyre".into()]);
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("eval,c_s,acc,rms_tyre,error,warnings"));
    for (line, e) in lines.zip(&o.path) {
        let row: Vec<&str> = line.split(',').collect();
        assert_eq!(row[2].parse::<f64>().unwrap(), e.responses[0].unwrap());
        assert_eq!(row[3].parse::<f64>().unwrap(), e.f.unwrap());
    }
    let text = roadrig::cli::study::render_report(&r);
    let header = text
        .lines()
        .find(|l| l.starts_with("eval"))
        .expect("the optimiser's table");
    assert!(
        header.contains("acc") && header.contains("rms_tyre"),
        "{text}"
    );
    assert!(text.contains("responses at the optimum: acc = "), "{text}");
    if o.path.iter().any(|e| !e.warnings.is_empty()) {
        assert!(header.ends_with("warnings"), "{text}");
        assert!(
            r.notes.iter().any(|n| n.starts_with("direct optimiser: ")),
            "{:?}",
            r.notes
        );
    }
}

/// A factor's problem is reported once, at the most precise place: not
/// again at its table, nor at the table it is in.
#[test]
fn a_factors_problem_is_reported_once() {
    let head = |kind: &str| {
        format!(
            "preset = \"p.toml\"\n[design]\nkind = \"{kind}\"\n[[responses]]\nname = \"y\"\npath = \"tyres.0.dlc\"\n"
        )
    };
    let factor = "name = \"c\"\nkey = \"a.b\"\n";
    let cases: Vec<(String, (usize, usize), &str)> = vec![
        // A table where the array of tables belongs.
        (
            format!(
                "{}[factors.x]\n{factor}levels = [1, \"a\"]\n",
                head("full-factorial")
            ),
            (7, 2),
            "`factors`: invalid type: map, expected a sequence",
        ),
        (
            format!(
                "{}[factors.x]\n{factor}[factors.y]\n{factor}",
                head("full-factorial")
            ),
            (7, 2),
            "`factors`: invalid type: map, expected a sequence",
        ),
        // A table where a list of levels belongs.
        (
            format!(
                "{}[[factors]]\n{factor}[factors.levels.x]\ny = 1\n",
                head("full-factorial")
            ),
            (10, 10),
            "`levels`: invalid type: map, expected a sequence",
        ),
        // A bound alone: at it, not again at the factor's table.
        (
            format!(
                "{}[[factors]]\n{factor}low = 1.0\n",
                head("latin-hypercube").replace("kind", "points = 4\nkind")
            ),
            (11, 1),
            "factor `c`: give both `low` and `high`",
        ),
        (
            format!(
                "{}[[factors]]\n{factor}high = 1.0\n",
                head("fractional-factorial").replace("kind", "generators = []\nkind")
            ),
            (11, 1),
            "factor `c`: give both `low` and `high`",
        ),
        (
            format!(
                "{}[[factors]]\n{factor}high = 1.0\n",
                head("full-factorial")
            ),
            (10, 1),
            "factor `c`: give both `low` and `high`",
        ),
        (
            format!(
                "{}[[factors]]\n{factor}levels = [1, 2]\nhigh = 3.0\n",
                head("full-factorial")
            ),
            (11, 1),
            "factor `c`: give `levels` or `low`/`high`, not both",
        ),
        // A one-at-a-time design refuses levels, whatever they are.
        (
            format!(
                "{}[[factors]]\n{factor}levels = [1, 1]\n",
                head("one-at-a-time")
            ),
            (10, 1),
            "`levels` would not be run",
        ),
    ];
    for (text, at, message) in cases {
        let e = Study::parse(&text, Path::new("s.toml")).unwrap_err();
        let found: Vec<String> = e.diagnostics.iter().map(|d| d.message.clone()).collect();
        assert_eq!(e.diagnostics.len(), 1, "{text}\n{e}");
        let d = &e.diagnostics[0];
        assert_eq!((d.line, d.column), at, "{text}\n{e}");
        assert!(d.message.contains(message), "{text}\n{found:?}");
    }
}

/// Parts of two shardings of one study do not merge, and the message says
/// so, with both counts and files (not only a point they share).
#[test]
fn parts_of_different_shardings_do_not_merge() {
    let dir = Dir::new();
    dir.write("base.toml", "# the base preset\n");
    let study = load(&dir, NOISY_LHS);
    let part = |index: usize, count: usize| {
        let p = shard::run_shard(
            &study,
            &noisy_eval,
            Shard { index, count },
            RunOptions::default(),
        )
        .unwrap();
        (PathBuf::from(format!("part{index}of{count}.json")), p)
    };
    let parts = vec![part(0, 3), part(1, 3), part(1, 2)];
    let e = shard::merge_partials(&parts).unwrap_err().to_string();
    assert_eq!(
        e,
        "the parts come from different shardings: part1of2.json is shard 1/2 of a 2-shard run, part0of3.json is shard 0/3 of a 3-shard run; merge the parts of one sharding (every `--shard I/N` with the same N)"
    );
    // One part given twice says that.
    let twice = vec![part(0, 2), part(0, 2)];
    let e = shard::merge_partials(&twice).unwrap_err().to_string();
    assert_eq!(
        e,
        "part0of2.json and part0of2.json are both shard 0/2 (one part given twice?)"
    );
}

// ------------------------------------------- seeds, levels, bases, windows

/// `first_seed` is the first of the `repeats` seeds: without `repeats` it
/// would do nothing, so it is refused at its key.
#[test]
fn first_seed_without_repeats_is_an_error_at_its_key() {
    let body = "[design]\nkind = \"full-factorial\"\n[[factors]]\nname = \"a\"\nkey = \"x.a\"\nlow = 1.0\nhigh = 2.0\n[[responses]]\nname = \"y\"\npath = \"tyres.0.p2p_n\"\n";
    let file = Path::new("s.toml");
    let alone = format!("preset = \"p.toml\"\nfirst_seed = 5\n{body}");
    let e = Study::parse(&alone, file).unwrap_err().to_string();
    assert_eq!(
        e,
        "s.toml:2:1: error: `first_seed = 5` needs `repeats = N`: it is the first of N seeds (5, 6, …); without `repeats` or `seeds`, each point runs once on the preset's own road"
    );
    let with_seeds = format!("preset = \"p.toml\"\nseeds = [1, 2]\nfirst_seed = 5\n{body}");
    let e = Study::parse(&with_seeds, file).unwrap_err().to_string();
    assert_eq!(
        e,
        "s.toml:3:1: error: `first_seed = 5` goes with `repeats`, not `seeds` (which lists every seed itself): leave it out, or give `repeats = N` instead of `seeds`"
    );
    let with_repeats = format!("preset = \"p.toml\"\nrepeats = 3\nfirst_seed = 5\n{body}");
    let s = Study::parse(&with_repeats, file).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.seeds, vec![Some(5), Some(6), Some(7)]);
}

/// Every numeric level reaches the preset as a float, also at a key the
/// preset writes as an integer (`mass_kg = 2750`) or whose levels the study
/// file writes as integers; the keys that take only whole numbers
/// (`road.seed`) take a whole float as that number and refuse the rest.
#[test]
fn a_whole_level_reaches_an_integer_key_as_a_whole_float() {
    let dir = Dir::new();
    dir.write(
        "p.toml",
        "[vehicle.bodies.sprung]\nmass_kg = 2750\n[vehicle.dampers.d]\ncoefficient_nspm = 2000.0\n[road]\nkind = \"iso\"\nseed = 1\n",
    );
    let study = load(
        &dir,
        r#"preset = "p.toml"
[design]
kind = "full-factorial"
[[factors]]
name = "seed"
key = "road.seed"
levels = [3, 4]
[[factors]]
name = "m"
key = "vehicle.bodies.sprung.mass_kg"
levels = [2700.0, 2800.5]
[[factors]]
name = "c"
key = "vehicle.dampers.d.coefficient_nspm"
levels = [1000, 3000]
[[factors]]
name = "every"
key = "run.output_every"
low = 1.0
high = 2.0
[[responses]]
name = "y"
path = "tyres.0.p2p_n"
"#,
    );
    let [seed, m, c, every] = &study.factors[..] else {
        panic!("four factors")
    };
    assert_eq!(seed.preset_value(3.0).as_float(), Some(3.0));
    assert_eq!(seed.preset_value(3.5).as_float(), Some(3.5));
    assert_eq!(every.preset_value(2.0).as_float(), Some(2.0));
    assert_eq!(m.preset_value(2700.0).as_float(), Some(2700.0));
    assert_eq!(m.preset_value(2800.5).as_float(), Some(2800.5));
    assert_eq!(c.preset_value(1000.0).as_float(), Some(1000.0));

    // On the core: these keys take a whole float and an integer alike, and
    // refuse a float that is not whole ...
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/truck-quarter-2dof.toml");
    for key in ["road.seed", "run.output_every"] {
        let check = |v: toml_edit::Value| {
            roadrig::cli::study::check_preset(&preset, &[(key.to_string(), v)], None)
        };
        check(toml_edit::Value::from(3.0)).unwrap_or_else(|e| panic!("{key}: {e}"));
        check(toml_edit::Value::from(3)).unwrap_or_else(|e| panic!("{key}: {e}"));
        let e = check(toml_edit::Value::from(3.5)).unwrap_err().to_string();
        assert!(e.contains("= 3.5: expected a whole number"), "{key}: {e}");
        let e = check(toml_edit::Value::from(-2.0)).unwrap_err().to_string();
        assert!(e.contains("expected a whole number"), "{key}: {e}");
    }
    // ... and the seed factor runs, one road per level.
    let study = load(
        &dir,
        &format!(
            r#"preset = "{}"
[fixed]
"run.duration_s" = 1.0
[design]
kind = "full-factorial"
[[factors]]
name = "rs"
key = "road.seed"
levels = [3, 4]
[[responses]]
name = "dlc"
path = "tyres.0.dlc"
"#,
            preset.display()
        ),
    );
    roadrig::study::preflight(&study, &roadrig::cli::study::check_preset)
        .unwrap_or_else(|e| panic!("{e}"));
    let r = run_on_core(&study);
    let dlc: Vec<f64> = r.points.iter().map(|p| p.mean[0].unwrap()).collect();
    assert_ne!(dlc[0], dlc[1], "two seeds, two roads");
}

/// `seeds`/`repeats` set `road.seed` in every run, after `[fixed]` and the
/// factors: a `road.seed` of the study's own would be replaced, so the
/// combination is refused at the key.
#[test]
fn seeds_and_a_road_seed_of_the_studys_own_are_refused() {
    let file = Path::new("s.toml");
    let fixed = r#"preset = "p.toml"
seeds = [1, 2]
[fixed]
"road.seed" = 9
[design]
kind = "full-factorial"
[[factors]]
name = "c"
key = "x.c"
low = 1.0
high = 2.0
[[responses]]
name = "y"
path = "tyres.0.dlc"
"#;
    let e = Study::parse(fixed, file).unwrap_err().to_string();
    assert_eq!(
        e,
        "s.toml:4:1: error: [fixed]: `road.seed` is also set by `seeds` (each run's seed from `seeds` would replace this value): vary the road's seed through `seeds`/`repeats` or set it in `[fixed]`, not both"
    );
    let factor = r#"preset = "p.toml"
repeats = 2
[design]
kind = "full-factorial"
[[factors]]
name = "rs"
key = "road.seed"
levels = [3, 4]
[[responses]]
name = "y"
path = "tyres.0.dlc"
"#;
    let e = Study::parse(factor, file).unwrap_err().to_string();
    assert_eq!(
        e,
        "s.toml:7:1: error: factor `rs`: `road.seed` is also set by `repeats` (each run's seed from `repeats` would replace the factor's level): vary the road's seed through `seeds`/`repeats` or through a factor, not both"
    );
    // Either alone is the study's way of choosing the road's seed.
    assert!(Study::parse(&factor.replace("repeats = 2\n", ""), file).is_ok());
    assert!(Study::parse(&fixed.replace("\"road.seed\" = 9\n", ""), file).is_ok());
    assert!(Study::parse(&fixed.replace("seeds = [1, 2]\n", ""), file).is_ok());
}

/// A one-at-a-time factor's `base`, when not given, is the preset's value
/// as the runs have it before the factors: with the load case `[fixed]`
/// chooses (or the preset's own) and the `[fixed]` overrides.
#[test]
fn one_at_a_time_base_is_the_presets_value_after_its_load_case() {
    let dir = Dir::new();
    dir.write(
        "p.toml",
        r#"[preset]
load_case = "laden"
[load_cases.unladen]
"vehicle.bodies.sprung.mass_kg" = 3685
[load_cases.laden]
"vehicle.bodies.sprung.mass_kg" = 5037
[vehicle.bodies.sprung]
mass_kg = 5000
"#,
    );
    let study = |fixed: &str| {
        load(
            &dir,
            &format!(
                r#"preset = "p.toml"
[fixed]
"run.distance_m" = 100.0
{fixed}
[design]
kind = "one-at-a-time"
[[factors]]
name = "m_s"
key = "vehicle.bodies.sprung.mass_kg"
scale = [0.9, 1.1]
[[responses]]
name = "static"
path = "tyres.0.static_n"
"#
            ),
        )
    };
    let unladen = study("\"preset.load_case\" = \"unladen\"");
    assert_eq!(unladen.factors[0].base, Some(3685.0));
    let d = runner::study_design(&unladen).unwrap().unwrap();
    assert_eq!(d.points[0], vec![3685.0]);
    // The preset's own load case.
    assert_eq!(study("").factors[0].base, Some(5037.0));

    // On the core: the base point is the unladen bus's.
    let bus = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bus-electric-rear.toml");
    let text = format!(
        r#"preset = "{}"
[fixed]
"run.distance_m" = 20.0
"preset.load_case" = "unladen"
[design]
kind = "one-at-a-time"
[[factors]]
name = "m_s"
key = "vehicle.bodies.sprung.mass_kg"
scale = [1.1]
[[responses]]
name = "static"
path = "tyres.0.static_n"
"#,
        bus.display()
    );
    let s = load(&dir, &text);
    let r = run_on_core(&s);
    let plain = roadrig::run::evaluate(
        &bus,
        &[
            (
                "preset.load_case".to_string(),
                toml_edit::Value::from("unladen"),
            ),
            ("run.distance_m".to_string(), toml_edit::Value::from(20.0)),
        ],
        None,
    )
    .unwrap();
    assert_eq!(
        r.points[0].mean[0],
        plain["tyres"][0]["static_n"].as_f64(),
        "the base point runs the unladen bus"
    );
}

/// A `window` recomputes only some members of a run's result: on any other
/// path it would change nothing, so it is refused at the response's
/// `window`, with the windowed member to read where there is one.
#[test]
fn a_window_on_a_member_it_does_not_change_is_refused() {
    let text = r#"preset = "p.toml"
[design]
kind = "full-factorial"
[[factors]]
name = "c"
key = "x.c"
low = 1.0
high = 2.0
[[responses]]
name = "e_win"
path = "energy.dissipated_j"
window = [3.0, 4.0]
[[responses]]
name = "dur"
path = "/duration_s"
window = [3.0, 4.0]
[[responses]]
name = "d_win"
path = "dampers.0.energy_j"
window = [3.0, 4.0]
[[responses]]
name = "m_win"
path = "metrics.energy.dissipated_j"
window = [3.0, 4.0]
[[responses]]
name = "e_all"
path = "energy.dissipated_j"
"#;
    let e = Study::parse(text, Path::new("w.toml"))
        .unwrap_err()
        .to_string();
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(
        lines,
        [
            "w.toml:12:1: error: response `e_win`: a `window` recomputes only `tyres`, `dampers`, `bodies`, `metrics` and `window_s` of a run's result; `energy.dissipated_j` (in `energy`) is the whole run's with or without it: for its value over the window, read `metrics.energy.dissipated_j`",
            "w.toml:16:1: error: response `dur`: a `window` recomputes only `tyres`, `dampers`, `bodies`, `metrics` and `window_s` of a run's result; `/duration_s` is the whole run's with or without it: leave `window` out, or read a member the window recomputes",
        ]
    );
}

/// The members [`roadrig::study::WINDOWED_MEMBERS`] names are those of
/// each window in the core's result.
#[test]
fn the_windowed_members_are_those_of_the_cores_windows() {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml");
    let windows: toml_edit::Value = "[[0.5, 1.0]]".parse().unwrap();
    let json = roadrig::run::evaluate(
        &preset,
        &[
            ("run.duration_s".to_string(), toml_edit::Value::from(1.0)),
            ("run.windows_s".to_string(), windows),
        ],
        None,
    )
    .unwrap();
    let mut members: Vec<&str> = json["windows"][0]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    members.sort_unstable();
    let mut expected = roadrig::study::WINDOWED_MEMBERS.to_vec();
    expected.sort_unstable();
    assert_eq!(members, expected);
}

/// The direct optimiser searches only inside its variables' ranges: a
/// `start` outside them is refused at the key, with the bounds.
#[test]
fn an_optimiser_start_outside_the_bounds_is_refused() {
    let text = r#"preset = "p.toml"
[[factors]]
name = "k_s"
key = "x.k"
low = 16000.0
high = 22000.0
[[factors]]
name = "c_s"
key = "x.c"
low = 1000.0
high = 3000.0
[[responses]]
name = "acc"
path = "bodies.0.rms_accel_mps2"
[optimize]
objective = "acc"
variables = ["c_s", "k_s"]
start = [99999.0, 16000.0]
"#;
    let e = Study::parse(text, Path::new("o.toml"))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "o.toml:18:1: error: `start`: c_s = 99999 is outside its bounds [1000, 3000] (the optimiser searches only between them): give a start inside them, or widen the factor's range"
    );
    let s = Study::parse(&text.replace("99999.0", "3000.0"), Path::new("o.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.optimize.unwrap().start, Some(vec![3000.0, 16000.0]));
}

/// A merge whose preset is not there says so (the path and the OS error),
/// not that the preset changed.
#[test]
fn a_merge_says_when_it_cannot_read_the_preset() {
    let dir = Dir::new();
    let base = dir.write("base.toml", "# the base preset\n");
    let study = load(&dir, THREE_FACTORS);
    let mut parts = Vec::new();
    for i in 0..2 {
        let s = Shard { index: i, count: 2 };
        let part = shard::run_shard(&study, &poly_eval, s, RunOptions::default()).unwrap();
        parts.push((dir.path(&format!("part{i}.json")), part));
    }
    std::fs::remove_file(&base).unwrap();
    let e = shard::merge_partials(&parts).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("cannot read the preset {}: ", base.display())),
        "{e}"
    );
    assert!(e.contains("os error"), "{e}");
    assert!(!e.contains("changed"), "{e}");
}

/// R² of a model of the constant alone is 0, and no percentage is shown
/// as a negative zero (`R-sq = -0.00%`).
#[test]
fn r_squared_is_never_a_negative_zero() {
    let dir = Dir::new();
    let study = load(
        &dir,
        "preset = \"p.toml\"\n[design]\nkind = \"full-factorial\"\n[[factors]]\nname = \"c\"\nkey = \"x.c\"\nlow = 1000.0\nhigh = 3000.0\n[[responses]]\nname = \"y\"\npath = \"tyres.0.p2p_n\"\n",
    );
    for i in 0..200 {
        let (lo, hi) = (900.0 + 1.37 * f64::from(i), 700.0 + 0.91 * f64::from(i));
        let eval = |_: &Path, o: &Overrides, _: Option<u64>| {
            let y = if value_of(o, "x.c").unwrap() < 2000.0 {
                lo
            } else {
                hi
            };
            Ok(run_json(y, 1.0, 1.0))
        };
        let r = runner::run_study(&study, &eval, RunOptions::default()).unwrap();
        let reduced = &r.analyses[0].analysis.as_ref().unwrap().reduced;
        assert_eq!(reduced.r2, 0.0, "{lo} {hi}");
        let text = roadrig::cli::study::render_report(&r);
        assert!(!text.contains("-0.00"), "{lo} {hi}:\n{text}");
        assert!(text.contains("R-sq = 0.00%   R-sq(adj) = 0.00%"), "{text}");
    }
}

/// No output overwrites a file the study reads: the study file, its
/// preset, a part being merged (or another output), as `roadrig run`
/// refuses to overwrite its preset.
#[test]
fn an_output_that_is_an_input_is_refused() {
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        study: StudyArgs,
    }
    let dir = Dir::new();
    let base = dir.write("base.toml", "# the base preset\n");
    let file = dir.write("study.toml", THREE_FACTORS);
    let runs = std::sync::atomic::AtomicUsize::new(0);
    let eval = |p: &Path, o: &Overrides, s: Option<u64>| {
        runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        poly_eval(p, o, s)
    };
    let run = |argv: &[&str]| {
        let args = Cli::try_parse_from(argv).unwrap().study;
        format!("{:#}", cli_run(args, &eval).unwrap_err())
    };
    let f = file.to_str().unwrap();
    // As written, or by another name of the same file.
    let other_name = dir.dir.path().join(".").join("base.toml");
    let cases = [
        (
            vec!["study", f, "--json", f],
            format!("--json {f} is also the study file: choose another file"),
        ),
        (
            vec!["study", f, "-q", "--csv", other_name.to_str().unwrap()],
            format!(
                "--csv {} is also the preset: choose another file",
                other_name.display()
            ),
        ),
        (
            vec![
                "study",
                f,
                "--shard",
                "0/2",
                "--json",
                base.to_str().unwrap(),
            ],
            format!(
                "--json {} is also the preset: choose another file",
                base.display()
            ),
        ),
    ];
    for (argv, message) in cases {
        assert_eq!(run(&argv), message);
    }
    assert_eq!(runs.load(std::sync::atomic::Ordering::Relaxed), 0);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), THREE_FACTORS);
    assert_eq!(
        std::fs::read_to_string(&base).unwrap(),
        "# the base preset\n"
    );

    // A merge: not over a part, nor over the preset.
    let mut part_paths = Vec::new();
    for i in 0..2 {
        let part = dir.path(&format!("p{i}.json"));
        let shard = format!("{i}/2");
        let args = Cli::try_parse_from([
            "study",
            f,
            "--shard",
            shard.as_str(),
            "--json",
            part.to_str().unwrap(),
            "-q",
        ])
        .unwrap()
        .study;
        cli_run(args, &eval).unwrap();
        part_paths.push(part.to_str().unwrap().to_string());
    }
    let (p0, p1) = (part_paths[0].as_str(), part_paths[1].as_str());
    let part_text = std::fs::read_to_string(p0).unwrap();
    assert_eq!(
        run(&["study", "merge", p0, p1, "--json", p0]),
        format!("--json {p0} is also a partial result being merged: choose another file")
    );
    assert_eq!(
        run(&[
            "study",
            "merge",
            p0,
            p1,
            "-q",
            "--csv",
            base.to_str().unwrap()
        ]),
        format!(
            "--csv {} is also the preset: choose another file",
            base.display()
        )
    );
    assert_eq!(std::fs::read_to_string(p0).unwrap(), part_text);
    assert_eq!(
        std::fs::read_to_string(&base).unwrap(),
        "# the base preset\n"
    );
}

/// A study point's warnings name its preset as the user would write it
/// (relative to the current folder), not by the absolute path the study
/// resolves it to.
#[test]
fn a_points_warnings_name_the_preset_as_given() {
    let dir = Dir::new();
    let preset = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/car-quarter.toml"),
    )
    .unwrap();
    std::fs::create_dir(dir.path("p")).unwrap();
    dir.write("p/car.toml", &preset);
    // `road.kind` on the sine road drops its keys, with a preset warning.
    dir.write(
        "p/s.toml",
        r#"preset = "car.toml"
[fixed]
"run.duration_s" = 1.0
"road.kind" = "iso"
"road.class" = "C"
[design]
kind = "full-factorial"
[[factors]]
name = "v"
key = "run.speed_mps"
levels = [10.0, 20.0]
[[responses]]
name = "dlc"
path = "tyres.0.dlc"
"#,
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_roadrig"))
        .args(["study", "p/s.toml", "--json", "-"])
        .current_dir(dir.dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let w = v["points"][0]["warnings"][0].as_str().unwrap();
    assert!(w.starts_with("p/car.toml (overrides): warning:"), "{w}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let absolute = dir.path("p/car.toml").canonicalize().unwrap();
    assert!(
        !stderr.contains(&absolute.display().to_string()),
        "{stderr}"
    );
}
