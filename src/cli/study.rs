//! `roadrig study FILE` and `roadrig study merge PARTS...`: parameter studies.
//!
//! ```text
//! roadrig study presets/graduation-doe.toml                 # tables on stdout
//! roadrig study doe.toml --json result.json --csv points.csv --jobs 4
//! roadrig study doe.toml --shard 0/3 --json part0.json      # points i % 3 == 0
//! roadrig study merge part0.json part1.json part2.json --json result.json
//! ```
//!
//! `--shard I/N` runs only the design points whose index `i` (standard order,
//! 0-based, as listed in the points table) satisfies `i % N == I`, and writes a
//! partial result (it embeds the study file and its SHA-256) to `--json`.
//! `merge` refuses parts of different studies or of different shardings
//! (`--shard I/3` with `--shard J/2`), checks every point is present
//! exactly once, then analyses: the result equals an unsharded run's.
//! Results never depend on `--jobs`.
//!
//! The binary checks what every run needs once, before the first
//! ([`crate::study::preflight`]), and that every output file (`--json`,
//! `--csv`, `--rrd`) can be written. A point whose runs warn (the
//! `warnings` of `run --json`: a step above the integrator's stability
//! limit, say) keeps its results and its place in the analysis; its
//! warnings are in its JSON record, counted in the tables, given in the
//! CSV's `warnings` column, and listed on stderr. A run or merge in which every design
//! point failed writes none of its outputs (files from before stay as they
//! were) and ends with an error naming each failure; a shard in which every
//! point failed writes its partial result (the merge needs its failures)
//! and ends with an error.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::RwLock;

use anyhow::Context;

use crate::cli::output;
use crate::study::Evaluate;
use crate::study::design::DesignKind;
use crate::study::file::Study;
use crate::study::runner::{self, FactorInfo, PointResult, RunOptions, StudyReport};
use crate::study::shard::{self, Shard};

/// Arguments of `roadrig study`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub command: Option<StudyCommand>,
    /// Study file (TOML): base preset, factors, responses, design.
    #[arg(required = true, value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// Run only the design points with index % N == I and write a partial
    /// result to --json, for `roadrig study merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Write every design point's run into one .rrd, one recording per point
    /// (named by the preset and the point's overrides).
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    #[command(flatten)]
    pub recording: crate::cli::record::RecordingArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Output and execution options shared by a run and a merge.
#[derive(clap::Args, Debug, Clone, PartialEq, Default)]
pub struct OutputArgs {
    /// Write the full result as JSON to FILE (`-` = stdout, then no tables).
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<PathBuf>,
    /// Write one CSV row per design point (factors, then responses); a
    /// study with only `[optimize]`, one row per optimiser evaluation.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Worker threads, at least 1 (default: one per core). Results do not
    /// depend on it.
    #[arg(long, short = 'j', value_name = "N", value_parser = parse_jobs)]
    pub jobs: Option<usize>,
    /// Print no tables on stdout.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// `--jobs N`: a positive number of threads.
fn parse_jobs(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => {
            Err("0 worker threads: give at least 1 (leave --jobs out for one per core)".into())
        }
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// Subcommands of `roadrig study`.
#[derive(clap::Subcommand, Debug, Clone, PartialEq)]
pub enum StudyCommand {
    /// Merge the partial results of `--shard` runs and analyse them.
    Merge {
        /// Partial result files written by `roadrig study FILE --shard I/N --json PART`.
        #[arg(required = true, value_name = "PARTS")]
        parts: Vec<PathBuf>,
        #[command(flatten)]
        output: OutputArgs,
    },
}

/// Runs `roadrig study` with `eval` simulating one design point.
pub fn run(args: StudyArgs, eval: &Evaluate) -> anyhow::Result<()> {
    run_recorded(args, eval, &RwLock::new(None))
}

/// A study's recording (`--rrd`), which its runs log into side by side
/// (read locks) until its outputs are committed and it is taken out.
type RecordingSlot = RwLock<Option<crate::cli::record::Recording>>;

/// [`run`], with the recording that `eval` logs into, which is closed and
/// renamed with the other outputs ([`commit`]).
fn run_recorded(args: StudyArgs, eval: &Evaluate, recording: &RecordingSlot) -> anyhow::Result<()> {
    let progress = std::io::stderr().is_terminal();
    match args.command {
        Some(StudyCommand::Merge { parts, output }) => {
            // Before the merge's runs, not after them.
            let mut inputs: Vec<(String, PathBuf)> = parts
                .iter()
                .map(|p| ("a partial result being merged".to_string(), p.clone()))
                .collect();
            check_outputs(&output, None, &inputs)?;
            let options = RunOptions {
                jobs: output.jobs,
                progress,
            };
            let mut read = Vec::new();
            for p in &parts {
                read.push((p.clone(), shard::read_partial(p)?));
            }
            let (study, points) = shard::merge_partials(&read)?;
            // (The optimisers run the preset: its road files are inputs too.)
            inputs.extend(study_inputs(&study).into_iter().skip(1));
            check_outputs(&output, None, &inputs)?;
            let design = runner::study_design(&study).map_err(anyhow::Error::msg)?;
            let report = runner::finish(&study, design, points, eval, options)?;
            keep_outputs_if_every_point_failed(&report.points, &output, None)?;
            write_outputs(&report, &output, None, recording)
        }
        None => {
            let file = args.file.context("no study file given")?;
            let study = Study::load(&file)?;
            // Before the first run, not after the last.
            check_outputs(&args.output, args.rrd.as_deref(), &study_inputs(&study))?;
            let options = RunOptions {
                jobs: args.output.jobs,
                progress,
            };
            match args.shard {
                Some(s) => {
                    let Some(json) = &args.output.json else {
                        return Err(super::usage(format!(
                            "--shard {}/{} needs --json FILE for the partial result",
                            s.index, s.count
                        )));
                    };
                    let part = shard::run_shard(&study, eval, s, options)?;
                    let mut batch = output::Batch::new();
                    add_text(&mut batch, json, serde_json::to_string_pretty(&part)?)?;
                    if let Some(csv) = &args.output.csv {
                        let factors = runner::factor_infos(&study);
                        let response_names: Vec<String> =
                            study.responses.iter().map(|r| r.name.clone()).collect();
                        add_text(
                            &mut batch,
                            csv,
                            points_csv(&factors, &response_names, study.seeds.len(), &part.points),
                        )?;
                    }
                    commit(batch, recording)?;
                    let failed = part.points.iter().filter(|p| p.failed()).count();
                    let unfinished = part.points.iter().filter(|p| p.interrupted).count();
                    let doubtful = part.points.iter().filter(|p| p.doubtful()).count();
                    let stopped = if unfinished > 0 {
                        format!(
                            ", {unfinished} did not finish ({})",
                            crate::solve::interrupt::cause()
                        )
                    } else {
                        String::new()
                    };
                    let warned = if doubtful > 0 {
                        format!(", {doubtful} with warnings")
                    } else {
                        String::new()
                    };
                    let msg = format!(
                        "shard {}/{}: {} of {} design points run, {failed} failed{warned}{stopped}; partial result in {}",
                        s.index,
                        s.count,
                        part.points.len(),
                        part.total_points,
                        json.display()
                    );
                    if on_stdout(&args.output, args.rrd.as_deref()) {
                        output::eprint_line(msg);
                    } else if !args.output.quiet {
                        output::print(&format!("{msg}\n"))?;
                    }
                    say_failures(&part.points);
                    say_doubtful(
                        &part.points,
                        &format!(
                            "the {} design points of shard {}/{}",
                            part.points.len(),
                            s.index,
                            s.count
                        ),
                    );
                    some_point_of_the_shard_succeeded(&part.points, s)
                }
                None => {
                    let report = runner::run_study(&study, eval, options)?;
                    keep_outputs_if_every_point_failed(
                        &report.points,
                        &args.output,
                        args.rrd.as_deref(),
                    )?;
                    write_outputs(&report, &args.output, args.rrd.as_deref(), recording)
                }
            }
        }
    }
}

/// Merges partial results and analyses them (the same report as an unsharded run).
pub fn merge(
    parts: &[(PathBuf, shard::PartialResult)],
    eval: &Evaluate,
    options: RunOptions,
) -> anyhow::Result<StudyReport> {
    let (study, points) = shard::merge_partials(parts)?;
    let design = runner::study_design(&study).map_err(anyhow::Error::msg)?;
    runner::finish(&study, design, points, eval, options)
}

/// The files a study reads, which no output may overwrite: the study
/// file, its base preset and the road profiles its runs read (the
/// preset's with the `[fixed]` overrides, and with each value of a factor
/// that can change the road: a `road.` key or a load case).
fn study_inputs(study: &Study) -> Vec<(String, PathBuf)> {
    let mut inputs = vec![
        ("the study file".to_string(), study.file.clone()),
        ("the preset".to_string(), study.preset.clone()),
    ];
    let mut variants = vec![study.fixed.clone()];
    for f in study
        .factors
        .iter()
        .filter(|f| f.key.starts_with("road.") || f.key.starts_with("preset."))
    {
        for v in f.values().unwrap_or_default() {
            let mut set = study.fixed.clone();
            set.push((f.key.clone(), f.preset_value(v)));
            variants.push(set);
        }
    }
    for set in variants {
        let overrides = crate::preset::Overrides {
            set: crate::run::point_settings(&set, None),
            ..Default::default()
        };
        // (A preset that does not load is reported by the preflight.)
        let Ok(preset) = crate::preset::load(&study.preset, &overrides) else {
            continue;
        };
        for f in output::road_files(&preset.road) {
            if !inputs.iter().any(|(_, p)| p == f) {
                inputs.push(("the road profile".to_string(), f.to_path_buf()));
            }
        }
    }
    inputs
}

/// Fails, as `roadrig run` does, before anything runs: on more than one
/// output on standard output (`-`), on an output file (`--json`,
/// `--csv`, `--rrd`) that is also one of `inputs` or another output
/// (`--csv FILE is also the study file: choose another file`), and on one
/// that cannot be written (`cannot write PATH: why`). A file that was not
/// there is not left.
fn check_outputs(
    output: &OutputArgs,
    rrd: Option<&Path>,
    inputs: &[(String, PathBuf)],
) -> anyhow::Result<()> {
    let inputs: Vec<(String, &Path)> = inputs
        .iter()
        .map(|(what, p)| (what.clone(), p.as_path()))
        .collect();
    output::check_outputs(&inputs, &study_outputs(output, rrd))
}

/// The outputs asked for, by option.
fn study_outputs<'a>(
    output: &'a OutputArgs,
    rrd: Option<&'a Path>,
) -> Vec<(&'static str, &'a Path)> {
    [
        ("--json", output.json.as_deref()),
        ("--csv", output.csv.as_deref()),
        ("--rrd", rrd),
    ]
    .into_iter()
    .filter_map(|(flag, p)| p.map(|p| (flag, p)))
    .collect()
}

/// Whether an output goes to standard output, which then carries no
/// tables (as in `roadrig run`).
fn on_stdout(output: &OutputArgs, rrd: Option<&Path>) -> bool {
    study_outputs(output, rrd)
        .iter()
        .any(|(_, p)| output::is_stdout(p))
}

/// Adds an output's text to the batch: a file as it is, standard output
/// (`-`) with a line end after it.
fn add_text(batch: &mut output::Batch<'_>, path: &Path, mut text: String) -> anyhow::Result<()> {
    if output::is_stdout(path) && !text.ends_with('\n') {
        text.push('\n');
    }
    batch.write(path, move |w| w.write_all(text.as_bytes()))
}

/// Replaces a study's outputs together: the recording, if there is one,
/// is closed into the batch, then every file renamed.
fn commit(mut batch: output::Batch<'_>, recording: &RecordingSlot) -> anyhow::Result<()> {
    let rec = recording
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .take();
    if let Some(rec) = rec
        && let Some(staged) = rec.close()?
    {
        batch.add(staged);
    }
    batch.commit()
}

/// An error when a shard's design points were run and every one failed
/// (called after its partial result is written, which the merge needs).
fn some_point_of_the_shard_succeeded(points: &[PointResult], s: Shard) -> anyhow::Result<()> {
    let Some(first) = points.iter().find_map(|p| p.error.as_deref()) else {
        return Ok(());
    };
    if points.iter().any(|p| p.error.is_none()) {
        return Ok(());
    }
    let all = match points.len() {
        _ if points.iter().all(|p| p.interrupted) => format!(
            "shard {}/{}: {} came before any of its design points had finished",
            s.index,
            s.count,
            crate::solve::interrupt::cause()
        ),
        1 => format!(
            "shard {}/{}: its only design point failed",
            s.index, s.count
        ),
        n => format!(
            "shard {}/{}: all {n} of its design points failed",
            s.index, s.count
        ),
    };
    anyhow::bail!("{all}; first error: {}", one_line(first))
}

/// Each failed point's error on stderr, a line each (those Ctrl-C left
/// without a result are counted by the callers, not listed).
fn say_failures(points: &[PointResult]) {
    for p in points.iter().filter(|p| p.failed()) {
        output::eprint_line(format_args!(
            "failed: {}",
            one_line(p.error.as_deref().unwrap_or(""))
        ));
    }
}

/// Most distinct warnings [`say_doubtful`] lists.
const WARNINGS_LISTED: usize = 10;

/// The points that ran with warnings on stderr: how many, which, and each
/// distinct warning once with the points that gave it (`points 1, 3:
/// warning: …`); `of` names all the points (`4 design points`).
fn say_doubtful(points: &[PointResult], of: &str) {
    let doubtful: Vec<&PointResult> = points.iter().filter(|p| p.doubtful()).collect();
    if doubtful.is_empty() {
        return;
    }
    let indices: Vec<usize> = doubtful.iter().map(|p| p.index).collect();
    output::eprint_line(format_args!(
        "warning: {} of {of} ran with warnings, so their results are doubtful (they are kept, and analysed): {} {}",
        doubtful.len(),
        if doubtful.len() == 1 {
            "point"
        } else {
            "points"
        },
        index_ranges(&indices)
    ));
    let mut groups: Vec<(&str, Vec<usize>)> = Vec::new();
    for p in &doubtful {
        for w in &p.warnings {
            match groups.iter_mut().find(|g| g.0 == w) {
                Some(g) => g.1.push(p.index),
                None => groups.push((w, vec![p.index])),
            }
        }
    }
    for (w, at) in groups.iter().take(WARNINGS_LISTED) {
        let which = match at.len() {
            1 => "point",
            _ => "points",
        };
        output::eprint_line(format_args!(
            "  {which} {}: {}",
            index_ranges(at),
            one_line(w)
        ));
    }
    if groups.len() > WARNINGS_LISTED {
        output::eprint_line(format_args!(
            "  … and {} more (each point's `warnings` in --json, the `warnings` column of --csv)",
            groups.len() - WARNINGS_LISTED
        ));
    }
}

/// A study or merge whose every design point failed: nothing was written.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct EveryPointFailed(String);

/// [`EveryPointFailed`] when design points were run and every one failed,
/// before any output is written: a report of failures only would replace
/// the files of an earlier study. Each failure on a line of its own.
fn keep_outputs_if_every_point_failed(
    points: &[PointResult],
    output: &OutputArgs,
    rrd: Option<&Path>,
) -> Result<(), EveryPointFailed> {
    if points.is_empty() || points.iter().any(|p| p.error.is_none()) {
        return Ok(());
    }
    let all = if crate::solve::interrupt::requested() {
        format!(
            "{} came before any design point had finished",
            crate::solve::interrupt::cause()
        )
    } else {
        match points.len() {
            1 => "the only design point failed".to_string(),
            n => format!("all {n} design points failed"),
        }
    };
    // The files from before that stay; those that were not there stay away.
    let files: Vec<String> = [output.json.as_deref(), output.csv.as_deref(), rrd]
        .into_iter()
        .flatten()
        .filter(|p| p.as_os_str() != "-" && p.exists())
        .map(|p| p.display().to_string())
        .collect();
    let mut msg = match files.len() {
        0 => format!("{all}, so no output was written:"),
        _ => format!(
            "{all}, so no output was written ({} left as before):",
            files.join(", ")
        ),
    };
    for line in failures_in_brief(points) {
        msg.push_str("\n  ");
        msg.push_str(&line);
    }
    Err(EveryPointFailed(msg))
}

/// The points' failures, one a line: a failure several points share once,
/// with their indices (`points 2–63: not run: …`), else the point's error
/// (`point 0 (k_s = 16000): …`).
fn failures_in_brief(points: &[PointResult]) -> Vec<String> {
    // (the failure without its point, the points, the first point's error)
    let mut groups: Vec<(&str, Vec<usize>, &str)> = Vec::new();
    for p in points {
        let Some(e) = p.error.as_deref() else {
            continue;
        };
        // `point 3 (k_s = 16000): why`
        let why = e.split_once("): ").map_or(e, |(_, why)| why);
        match groups.iter_mut().find(|g| g.0 == why) {
            Some(g) => g.1.push(p.index),
            None => groups.push((why, vec![p.index], e)),
        }
    }
    groups
        .into_iter()
        .map(|(why, indices, first)| match indices.len() {
            1 => one_line(first),
            _ => format!("points {}: {}", index_ranges(&indices), one_line(why)),
        })
        .collect()
}

/// `0–3, 5, 7–9` of increasing indices.
fn index_ranges(indices: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        out.push(match j - i {
            0 => indices[i].to_string(),
            1 => format!("{}, {}", indices[i], indices[j]),
            _ => format!("{}–{}", indices[i], indices[j]),
        });
        i = j + 1;
    }
    out.join(", ")
}

/// A message on one line: its lines joined with "; " (a preset's problems
/// come one a line).
pub fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Writes a study's outputs, replaced together with its recording, then
/// the tables (unless `-q` or an output takes standard output) and the
/// notes on stderr.
fn write_outputs(
    report: &StudyReport,
    output: &OutputArgs,
    rrd: Option<&Path>,
    recording: &RecordingSlot,
) -> anyhow::Result<()> {
    let tables = !output.quiet && !on_stdout(output, rrd);
    let mut batch = output::Batch::new();
    if let Some(json) = &output.json {
        add_text(
            &mut batch,
            json,
            serde_json::to_string_pretty(&report.to_json())?,
        )?;
    }
    if let Some(csv) = &output.csv {
        let response_names: Vec<String> = report.responses.iter().map(|r| r.name.clone()).collect();
        let text = match (&report.design, &report.optimize) {
            // No design points: the optimiser's evaluations are the rows.
            (None, Some(o)) => optimiser_csv(o, &response_names),
            _ => points_csv(
                &report.factors,
                &response_names,
                report.seeds.len(),
                &report.points,
            ),
        };
        add_text(&mut batch, csv, text)?;
    }
    commit(batch, recording)?;
    if tables {
        output::print(&render_report(report))?;
    }
    say_failures(&report.points);
    say_doubtful(
        &report.points,
        &format!("{} design points", report.points.len()),
    );
    let unfinished = report.interrupted_points.len();
    if unfinished > 0 {
        output::eprint_line(format_args!(
            "{unfinished} of {} design points did not finish ({}): marked `not run`, left out of the analysis",
            report.points.len(),
            crate::solve::interrupt::cause()
        ));
    }
    // The tables' notes say how many failed; without them, say it here.
    let failed = report.failed_points.len();
    if !tables && failed > 0 && failed < report.points.len() {
        output::eprint_line(format_args!(
            "{failed} of {} design points failed and are left out of the analysis",
            report.points.len()
        ));
    }
    Ok(())
}

/// One row per evaluation of the direct optimiser: its number, the
/// variables, every response (`responses`, the study's; the objective is
/// one; empty where the run failed), the error and the warnings.
pub fn optimiser_csv(o: &crate::study::runner::DirectOutcome, responses: &[String]) -> String {
    let mut out = std::iter::once("eval".to_string())
        .chain(o.variables.iter().cloned())
        .chain(responses.iter().cloned())
        .chain(["error".into(), "warnings".into()])
        .map(|h| csv_field(&h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for (i, e) in o.path.iter().enumerate() {
        let row: Vec<String> = std::iter::once((i + 1).to_string())
            .chain(e.x.iter().map(|v| v.to_string()))
            .chain((0..responses.len()).map(|k| {
                e.responses
                    .get(k)
                    .copied()
                    .flatten()
                    .map(|v| v.to_string())
                    .unwrap_or_default()
            }))
            .chain([
                csv_field(e.error.as_deref().unwrap_or("")),
                csv_field(&warnings_text(&e.warnings)),
            ])
            .collect();
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// Warnings in one field: each on one line, joined by ` | `.
fn warnings_text(warnings: &[String]) -> String {
    warnings
        .iter()
        .map(|w| one_line(w))
        .collect::<Vec<_>>()
        .join(" | ")
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// CSV with one row per design point: index, label, factors, responses
/// (means; with several seeds also `<name>_sd`), error, warnings (the
/// point's, joined by ` | `: a point with any is doubtful).
pub fn points_csv(
    factors: &[FactorInfo],
    responses: &[String],
    seeds: usize,
    points: &[PointResult],
) -> String {
    let mut header: Vec<String> = vec!["index".into(), "label".into()];
    header.extend(factors.iter().map(|f| f.name.clone()));
    for r in responses {
        header.push(r.clone());
        if seeds > 1 {
            header.push(format!("{r}_sd"));
        }
    }
    header.push("error".into());
    header.push("warnings".into());
    let mut out = header
        .iter()
        .map(|h| csv_field(h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for p in points {
        let mut row = vec![
            p.index.to_string(),
            csv_field(p.label.as_deref().unwrap_or("")),
        ];
        row.extend(
            factors
                .iter()
                .zip(&p.factors)
                .map(|(f, v)| csv_field(&f.shown(*v, |v| v.to_string()))),
        );
        for k in 0..responses.len() {
            row.push(
                p.mean
                    .get(k)
                    .copied()
                    .flatten()
                    .map(|v| v.to_string())
                    .unwrap_or_default(),
            );
            if seeds > 1 {
                row.push(
                    p.std_dev
                        .get(k)
                        .copied()
                        .flatten()
                        .map(|v| v.to_string())
                        .unwrap_or_default(),
                );
            }
        }
        row.push(csv_field(p.problem().as_deref().unwrap_or("")));
        row.push(csv_field(&warnings_text(&p.warnings)));
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// A number with about five significant digits.
pub fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        return "-".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e7).contains(&a) {
        return format!("{x:.4e}");
    }
    let digits = (4 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// A percentage to two decimals (`+` before a positive one when `signed`),
/// never a negative zero: what rounds to zero is `0.00` (`+0.00`).
fn percent(x: f64, signed: bool) -> String {
    let text = if signed {
        format!("{x:+.2}")
    } else {
        format!("{x:.2}")
    };
    let digits = text.trim_start_matches(['-', '+']);
    if digits.chars().all(|c| c == '0' || c == '.') {
        return if signed {
            format!("+{digits}")
        } else {
            digits.to_string()
        };
    }
    text
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map(fmt_num).unwrap_or_else(|| "-".into())
}

fn fmt_p(p: Option<f64>) -> String {
    match p {
        Some(p) if p < 0.0001 => "<0.0001".into(),
        Some(p) => format!("{p:.4}"),
        None => "-".into(),
    }
}

/// A plain text table: first column left-aligned, the others right-aligned.
fn table(header: &[String], rows: &[Vec<String>]) -> String {
    let n = header.len();
    let mut width: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (j, c) in r.iter().enumerate().take(n) {
            width[j] = width[j].max(c.chars().count());
        }
    }
    let line = |cells: &[String]| -> String {
        let mut s = String::new();
        for (j, c) in cells.iter().enumerate().take(n) {
            if j > 0 {
                s.push_str("  ");
            }
            let pad = width[j] - c.chars().count();
            if j == 0 {
                s.push_str(c);
                s.push_str(&" ".repeat(pad));
            } else {
                s.push_str(&" ".repeat(pad));
                s.push_str(c);
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(header);
    out.push_str(
        &width
            .iter()
            .map(|w| "-".repeat(*w))
            .collect::<Vec<_>>()
            .join("  "),
    );
    out.push('\n');
    for r in rows {
        out.push_str(&line(r));
    }
    out
}

/// Readable tables of a report.
pub fn render_report(r: &StudyReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Study {}  (preset {})", r.study_file, r.preset);
    let seeds = if r.seeds == [None] {
        "preset's road".to_string()
    } else {
        format!("{} seeds per point", r.seeds.len())
    };
    if let Some(d) = &r.design {
        let _ = writeln!(
            s,
            "Design: {}, {} points, {seeds}",
            d.kind.label(),
            d.points.len()
        );
    }
    let _ = writeln!(s);
    let ftable: Vec<Vec<String>> = r
        .factors
        .iter()
        .map(|f| {
            vec![
                f.letter.to_string(),
                f.name.clone(),
                f.key.clone(),
                match (&f.categories, f.low) {
                    (Some(_), Some(lo)) => f.shown(lo, fmt_num),
                    _ => fmt_opt(f.low),
                },
                match (&f.categories, f.high) {
                    (Some(_), Some(hi)) => f.shown(hi, fmt_num),
                    _ => fmt_opt(f.high),
                },
                fmt_opt(f.base),
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "".into(),
            "factor".into(),
            "key".into(),
            "low".into(),
            "high".into(),
            "base".into(),
        ],
        &ftable,
    ));
    let _ = writeln!(s);
    if let Some(f) = r.design.as_ref().and_then(|d| d.fraction.as_ref()) {
        let _ = writeln!(
            s,
            "Fractional factorial 2^({}-{}), resolution {}; generators: {}",
            f.k,
            f.p,
            f.resolution_roman(),
            f.generators.join(", ")
        );
        let _ = writeln!(s, "Defining relation: {}", f.defining_relation_text());
        let _ = writeln!(s, "Alias structure:");
        for c in &f.alias_chains {
            let _ = writeln!(s, "  {}", c.text());
        }
        let _ = writeln!(s);
    }
    // Points.
    if !r.points.is_empty() {
        let multi = r.seeds.len() > 1;
        let has_labels = r.points.iter().any(|p| p.label.is_some());
        let mut header = vec!["#".to_string()];
        if has_labels {
            header.push("point".into());
        }
        header.extend(r.factors.iter().map(|f| f.name.clone()));
        for resp in &r.responses {
            header.push(resp.name.clone());
            if multi {
                header.push("sd".into());
            }
        }
        header.push("error".into());
        // How many warnings a point's runs gave (its results are doubtful).
        let warned = r.points.iter().any(|p| !p.warnings.is_empty());
        if warned {
            header.push("warnings".into());
        }
        let rows: Vec<Vec<String>> = r
            .points
            .iter()
            .map(|p| {
                let mut row = vec![p.index.to_string()];
                if has_labels {
                    row.push(p.label.clone().unwrap_or_default());
                }
                row.extend(
                    r.factors
                        .iter()
                        .zip(&p.factors)
                        .map(|(f, v)| f.shown(*v, fmt_num)),
                );
                for k in 0..r.responses.len() {
                    row.push(fmt_opt(p.mean[k]));
                    if multi {
                        row.push(fmt_opt(p.std_dev[k]));
                    }
                }
                row.push(p.problem().as_deref().map(one_line).unwrap_or_default());
                if warned {
                    row.push(match p.warnings.len() {
                        0 => String::new(),
                        n => n.to_string(),
                    });
                }
                row
            })
            .collect();
        let _ = writeln!(
            s,
            "Design points{}:",
            if multi {
                " (mean and standard deviation over the seeds)"
            } else {
                ""
            }
        );
        s.push_str(&table(&header, &rows));
        let _ = writeln!(s);
        let resp_text: Vec<String> = r
            .responses
            .iter()
            .map(|x| match x.window_s {
                Some([a, b]) => format!("{} = {} over [{a}, {b}] s", x.name, x.source),
                None => format!("{} = {}", x.name, x.source),
            })
            .collect();
        let _ = writeln!(s, "Responses: {}", resp_text.join("; "));
        let _ = writeln!(s);
    }
    // One-at-a-time: change relative to the base point.
    if r.design
        .as_ref()
        .is_some_and(|d| d.kind == DesignKind::OneAtATime)
        && let Some(base) = r.points.first().filter(|p| p.error.is_none())
    {
        let mut header = vec!["point".to_string()];
        header.extend(r.responses.iter().map(|x| format!("{} %", x.name)));
        let rows: Vec<Vec<String>> = r.points[1..]
            .iter()
            .map(|p| {
                let mut row = vec![p.label.clone().unwrap_or_default()];
                for k in 0..r.responses.len() {
                    row.push(match (p.mean[k], base.mean[k]) {
                        (Some(v), Some(b)) if b != 0.0 => percent(100.0 * (v - b) / b, true),
                        _ => "-".into(),
                    });
                }
                row
            })
            .collect();
        let _ = writeln!(s, "Change relative to the base point:");
        s.push_str(&table(&header, &rows));
        let _ = writeln!(s);
    }
    let fraction = r.design.as_ref().and_then(|d| d.fraction.as_ref());
    for a in &r.analyses {
        let _ = writeln!(s, "== Response {} ==", a.response);
        if !a.skipped_points.is_empty() {
            let _ = writeln!(s, "(failed points left out: {:?})", a.skipped_points);
        }
        if !a.doubtful_points.is_empty() {
            let _ = writeln!(
                s,
                "(points with warnings included: {:?})",
                a.doubtful_points
            );
        }
        let Some(an) = &a.analysis else {
            let _ = writeln!(s, "no analysis: {}\n", a.error.as_deref().unwrap_or("?"));
            continue;
        };
        let _ = writeln!(s, "Pareto of standardised effects ({}):", an.pareto_method);
        let rows: Vec<Vec<String>> = an
            .pareto
            .iter()
            .map(|p| {
                let mut row = vec![
                    p.term.clone(),
                    p.name.clone(),
                    fmt_num(p.effect),
                    fmt_num(p.standardized),
                    fmt_p(p.p),
                ];
                if let Some(f) = fraction {
                    row.push(aliased_with(f, &p.term));
                }
                row
            })
            .collect();
        let mut header: Vec<String> = ["term", "factors", "effect", "standardised", "p"]
            .map(String::from)
            .into();
        if fraction.is_some() {
            header.push("aliased with".into());
        }
        s.push_str(&table(&header, &rows));
        if let Some(reference) = an.pareto_reference {
            let _ = writeln!(s, "reference line: |standardised effect| = {reference:.3}");
        }
        if let Some(l) = &an.lenth {
            let _ = writeln!(
                s,
                "Lenth: PSE = {}, margin of error = {}, simultaneous margin of error = {}",
                fmt_num(l.pse),
                fmt_num(l.margin_of_error),
                fmt_num(l.simultaneous_margin_of_error)
            );
        }
        let _ = writeln!(s);
        if an.full.fit.df_error > 0 {
            let _ = writeln!(s, "Analysis of variance (full model):");
            s.push_str(&anova_table(&an.full));
            let _ = writeln!(s);
        }
        if !an.removed.is_empty() {
            let _ = writeln!(s, "Backward elimination (alpha, hierarchical):");
            for step in &an.removed {
                let _ = writeln!(
                    s,
                    "  removed {} ({}): {}",
                    step.term, step.name, step.reason
                );
            }
            let _ = writeln!(s);
            let _ = writeln!(s, "Analysis of variance (reduced model):");
            s.push_str(&anova_table(&an.reduced));
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "Coded coefficients ({} model):",
            if an.removed.is_empty() {
                "full"
            } else {
                "reduced"
            }
        );
        let rows: Vec<Vec<String>> = an
            .reduced
            .coefficients
            .iter()
            .map(|c| {
                vec![
                    c.name.clone(),
                    fmt_opt(c.effect),
                    fmt_num(c.coefficient),
                    fmt_opt(c.std_error),
                    fmt_opt(c.t),
                    fmt_p(c.p),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "term".into(),
                "effect".into(),
                "coef".into(),
                "SE coef".into(),
                "t".into(),
                "p".into(),
            ],
            &rows,
        ));
        let _ = writeln!(
            s,
            "S = {}   R-sq = {}%   R-sq(adj) = {}\n",
            fmt_opt(an.reduced.s),
            percent(100.0 * an.reduced.r2, false),
            an.reduced
                .r2_adj
                .map(|v| format!("{}%", percent(100.0 * v, false)))
                .unwrap_or_else(|| "-".into())
        );
    }
    if let Some(d) = &r.desirability {
        let _ = writeln!(
            s,
            "== Response optimiser (desirability, {} grid points + Nelder-Mead) ==",
            d.grid_points
        );
        let opt: Vec<String> = r
            .factors
            .iter()
            .zip(&d.optimum)
            .map(|(f, v)| format!("{} = {}", f.name, f.shown(*v, fmt_num)))
            .collect();
        let _ = writeln!(s, "optimum: {}", opt.join(", "));
        if !d.free_factors.is_empty() {
            let (names, verb) = match d.free_factors.len() {
                1 => (d.free_factors[0].clone(), "is"),
                _ => (d.free_factors.join(", "), "are"),
            };
            let _ = writeln!(
                s,
                "  ({names} {verb} in none of the reduced models: any value predicts the same, the one shown is a tie-break)"
            );
        }
        let mut rows = Vec::new();
        for (i, name) in d.responses.iter().enumerate() {
            let f = &d.functions[i];
            rows.push(vec![
                name.clone(),
                format!("{:?}", f.kind).to_lowercase(),
                if f.lower.is_finite() {
                    fmt_num(f.lower)
                } else {
                    "-".into()
                },
                fmt_num(f.target),
                if f.upper.is_finite() {
                    fmt_num(f.upper)
                } else {
                    "-".into()
                },
                fmt_num(d.predicted[i]),
                format!("{:.4}", d.predicted_desirability[i]),
                d.simulated
                    .as_ref()
                    .map(|v| fmt_num(v[i]))
                    .unwrap_or_else(|| "-".into()),
                d.simulated_desirability
                    .as_ref()
                    .map(|v| format!("{:.4}", v[i]))
                    .unwrap_or_else(|| "-".into()),
            ]);
        }
        s.push_str(&table(
            &[
                "response".into(),
                "goal".into(),
                "lower".into(),
                "target".into(),
                "upper".into(),
                "predicted".into(),
                "d".into(),
                "simulated".into(),
                "d(sim)".into(),
            ],
            &rows,
        ));
        let _ = writeln!(
            s,
            "composite desirability: predicted {:.4}, simulated {}",
            d.predicted_composite,
            d.simulated_composite
                .map(|v| format!("{v:.4}"))
                .unwrap_or_else(|| "-".into())
        );
        if let Some(e) = &d.simulation_error {
            let _ = writeln!(s, "verification failed: {e}");
        }
        let _ = writeln!(s);
    }
    if let Some(o) = &r.optimize {
        let _ = writeln!(
            s,
            "== Direct optimiser (bounded Nelder-Mead on the simulation): {} {} ==",
            format!("{:?}", o.goal).to_lowercase(),
            o.objective
        );
        // Every response (the objective is one), then why an evaluation
        // failed and how many warnings it gave, where any did.
        let mut header = vec!["eval".to_string()];
        header.extend(o.variables.iter().cloned());
        header.extend(r.responses.iter().map(|x| x.name.clone()));
        let failed = o.path.iter().any(|e| e.error.is_some());
        let warned = o.path.iter().any(|e| !e.warnings.is_empty());
        if failed {
            header.push("error".into());
        }
        if warned {
            header.push("warnings".into());
        }
        let rows: Vec<Vec<String>> = o
            .path
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let mut row = vec![(i + 1).to_string()];
                row.extend(e.x.iter().map(|v| fmt_num(*v)));
                for k in 0..r.responses.len() {
                    row.push(fmt_opt(e.responses.get(k).copied().flatten()));
                }
                if failed {
                    row.push(e.error.as_deref().map(one_line).unwrap_or_default());
                }
                if warned {
                    row.push(match e.warnings.len() {
                        0 => String::new(),
                        n => n.to_string(),
                    });
                }
                row
            })
            .collect();
        s.push_str(&table(&header, &rows));
        let opt: Vec<String> = o
            .variables
            .iter()
            .zip(&o.optimum)
            .map(|(n, v)| format!("{n} = {}", fmt_num(*v)))
            .collect();
        let _ = writeln!(
            s,
            "optimum: {} -> {} = {} ({} evaluations{}{}, {})",
            opt.join(", "),
            o.objective,
            fmt_num(o.value),
            o.evaluations,
            match o.start_point {
                Some(i) => format!(" from the design's best point #{i}"),
                None => String::new(),
            },
            match o.reused {
                0 => String::new(),
                n => format!("; {n} repeated trial point(s) reused"),
            },
            if o.converged {
                "converged"
            } else {
                "stopped at max_evaluations"
            }
        );
        if r.responses.len() > 1 {
            let at: Vec<String> = r
                .responses
                .iter()
                .zip(&o.responses_at_optimum)
                .map(|(x, v)| format!("{} = {}", x.name, fmt_opt(*v)))
                .collect();
            let _ = writeln!(s, "responses at the optimum: {}", at.join(", "));
        }
        let _ = writeln!(s);
    }
    for n in &r.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

/// The terms a fractional design confounds with `term` (its alias chain
/// without it), up to three-factor interactions: `+ CD - BE`, `…` for
/// the higher ones left out.
fn aliased_with(f: &crate::study::design::FractionInfo, term: &str) -> String {
    let Some(chain) = f.alias_chains.iter().find(|c| c.term.letters() == term) else {
        return String::new();
    };
    let mut parts: Vec<String> = chain
        .aliases
        .iter()
        .filter(|a| a.term.order() <= 3)
        .map(|a| {
            format!(
                "{} {}",
                if a.sign < 0 { "-" } else { "+" },
                a.term.letters()
            )
        })
        .collect();
    if chain.aliases.iter().any(|a| a.term.order() > 3) {
        parts.push("…".into());
    }
    parts.join(" ")
}

fn anova_table(m: &crate::study::anova::ModelSummary) -> String {
    let rows: Vec<Vec<String>> = m
        .anova
        .iter()
        .map(|a| {
            vec![
                a.source.clone(),
                a.df.to_string(),
                fmt_num(a.adj_ss),
                fmt_opt(a.adj_ms),
                fmt_opt(a.f),
                fmt_p(a.p),
            ]
        })
        .collect();
    table(
        &[
            "source".into(),
            "DF".into(),
            "Adj SS".into(),
            "Adj MS".into(),
            "F".into(),
            "p".into(),
        ],
        &rows,
    )
}

/// [`crate::study::CheckPreset`] on the core: loads the preset with the
/// overrides and the seed as `run::evaluate` does, without running it.
pub fn check_preset(
    preset: &Path,
    overrides: &[(String, toml_edit::Value)],
    seed: Option<u64>,
) -> anyhow::Result<()> {
    let overrides = crate::preset::Overrides {
        set: crate::run::point_settings(overrides, seed),
        ..Default::default()
    };
    match crate::preset::load(preset, &overrides) {
        Ok(_) => Ok(()),
        Err(e) => {
            let errors: Vec<String> =
                e.0.iter()
                    .filter(|d| d.severity == crate::preset::diag::Severity::Error)
                    .map(|d| d.to_string())
                    .collect();
            Err(anyhow::anyhow!(errors.join("\n")))
        }
    }
}

/// `roadrig study` as the binary runs it: the real simulation, and with
/// `--rrd` every design point recorded.
pub fn run_cli(args: StudyArgs) -> anyhow::Result<()> {
    // The command line's own errors first (usage errors, status 2).
    args.recording.check(args.rrd.is_some(), "--rrd FILE")?;
    if let (None, Some(s), None) = (&args.command, args.shard, &args.output.json) {
        return Err(super::usage(format!(
            "--shard {}/{} needs --json FILE for the partial result",
            s.index, s.count
        )));
    }
    // What every run needs is checked once, before any run (and before a
    // recording is created).
    if args.command.is_none()
        && let Some(file) = &args.file
    {
        let study = Study::load(file)?;
        // (No output goes to a file it cannot write, after the check's run,
        // nor over a file the study reads.)
        check_outputs(&args.output, args.rrd.as_deref(), &study_inputs(&study))?;
        crate::study::preflight(&study, &check_preset)?;
        // A short run (never recorded) for the response paths.
        crate::study::check_paths(&study, &crate::run::evaluate)?;
    }
    // Ctrl-C (SIGTERM, SIGHUP) from here: the runs in progress stop, the
    // others are not begun, and the outputs hold what ran.
    let _stop = super::interrupt::StopOnSignal::install();
    let Some(path) = args.rrd.clone() else {
        return interrupted_or(run(args, &crate::run::evaluate));
    };
    if !output::is_stdout(&path) {
        output::check_file(&path)?;
    }
    // Each run is logged from the thread that ran it, as a stream of its
    // own into the file's one sink (read locks: the threads log side by
    // side); the outputs' commit takes it out to close it.
    let mut rec = crate::cli::record::open_file(&path)?;
    args.recording.apply(&mut rec);
    let slot: RecordingSlot = RwLock::new(Some(rec));
    let record = |p: &crate::preset::Preset,
                  r: &crate::run::RunResult,
                  set: &[String]|
     -> anyhow::Result<()> {
        // Named by what the run is for (`#3 k_s = 16000, …`, `optimum check …`).
        let purpose = crate::study::runner::run_purpose();
        let label = if purpose.is_empty() {
            set.join(", ")
        } else {
            purpose
        };
        match slot
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .as_ref()
        {
            Some(rec) => rec.log_result_as(p, r, &label, set),
            None => Ok(()),
        }
    };
    let eval = |p: &Path, ov: &[(String, toml_edit::Value)], seed: Option<u64>| {
        crate::run::evaluate_with(p, ov, seed, &record)
    };
    let quiet = args.output.quiet;
    let result = run_recorded(args, &eval, &slot);
    // Not committed (every point failed, or an error): the recording goes,
    // and an earlier one stays.
    let left = slot
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(rec) = left {
        rec.discard()?;
    } else if result.is_ok() && !output::is_stdout(&path) && !quiet {
        output::eprint_line(format_args!("recording: {}", path.display()));
    }
    interrupted_or(result)
}

/// A study stopped by Ctrl-C (SIGTERM, SIGHUP) ends with an error (status
/// 128 + the signal's number) once its
/// outputs are written.
fn interrupted_or(result: anyhow::Result<()>) -> anyhow::Result<()> {
    if !crate::solve::interrupt::requested() {
        return result;
    }
    let cause = crate::solve::interrupt::cause();
    match result {
        Ok(()) => anyhow::bail!(
            "interrupted ({cause}): the outputs hold the design points that finished (any that did not are marked `not run`; the optimisers did not run)"
        ),
        Err(e) => Err(e.context(format!("interrupted ({cause})"))),
    }
}
