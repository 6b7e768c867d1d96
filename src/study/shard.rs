//! Scale-out: shard `I/N` runs only the design points whose index `i`
//! satisfies `i % N == I` and writes a [`PartialResult`]; [`merge_partials`]
//! checks the parts belong to the same study (same SHA-256 of the study file,
//! which each part embeds) and ran on the same base preset (which the merge
//! reads again, from the path the shards used), covers every point exactly
//! once, and returns the study and the points in design order, from which
//! `runner::finish` produces the same report as an unsharded run.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::Evaluate;
use super::file::Study;
use super::runner::{PointResult, RunOptions, run_points, study_design};

/// Shard `index` of `count` (0-based: `0/3`, `1/3`, `2/3`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not a shard: expected I/N with 0 <= I < N, e.g. 0/3");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether design point `i` belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index
    }
}

/// Tag identifying a partial result file.
pub const PARTIAL_FORMAT: &str = "roadrig-study-partial-v1";

/// The points one shard computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartialResult {
    /// Always [`PARTIAL_FORMAT`].
    pub format: String,
    /// SHA-256 of the study file.
    pub study_hash: String,
    /// The study file's absolute path when the shard ran: relative paths
    /// in the study (its `preset`) resolve against its folder.
    pub study_file: String,
    /// The study file's text as it was read: the merge parses this, so it
    /// needs no study file of its own. It does need the base preset, at
    /// the path the shards used (it runs the optimisers' checks on it, and
    /// refuses a preset that changed since the shards ran).
    pub study_source: String,
    /// SHA-256 of the base preset's text when the shard ran: shards of a
    /// preset edited in between do not merge.
    #[serde(default)]
    pub preset_hash: String,
    pub shard: Shard,
    pub total_points: usize,
    pub points: Vec<PointResult>,
}

/// Runs one shard of a study's design.
pub fn run_shard(
    study: &Study,
    eval: &Evaluate,
    shard: Shard,
    options: RunOptions,
) -> anyhow::Result<PartialResult> {
    let design = study_design(study)
        .map_err(anyhow::Error::msg)?
        .ok_or_else(|| anyhow::anyhow!("the study has no [design]: nothing to shard"))?;
    let indices: Vec<usize> = (0..design.points.len())
        .filter(|&i| shard.contains(i))
        .collect();
    let preset_hash = preset_hash(study);
    let points = run_points(study, &design, &indices, eval, options)?;
    Ok(PartialResult {
        format: PARTIAL_FORMAT.into(),
        study_hash: study.hash.clone(),
        study_file: study.origin.display().to_string(),
        study_source: study.source.clone(),
        preset_hash,
        shard,
        total_points: design.points.len(),
        points,
    })
}

/// SHA-256 of the study's base preset as it is on disk now (empty when it
/// cannot be read: the runs themselves report that).
pub fn preset_hash(study: &Study) -> String {
    std::fs::read_to_string(&study.preset)
        .map(|text| super::file::hash_text(&text))
        .unwrap_or_default()
}

/// Reads a partial result file.
pub fn read_partial(path: &Path) -> anyhow::Result<PartialResult> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let part: PartialResult = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a partial study result: {e}", path.display()))?;
    if part.format != PARTIAL_FORMAT {
        anyhow::bail!(
            "{}: format `{}`, expected `{PARTIAL_FORMAT}`",
            path.display(),
            part.format
        );
    }
    Ok(part)
}

/// Combines parts: same study, every point exactly once. Returns the study
/// (parsed from the embedded source, resolved against the recorded study
/// path) and the points in design order.
pub fn merge_partials(
    parts: &[(PathBuf, PartialResult)],
) -> anyhow::Result<(Study, Vec<PointResult>)> {
    let (first_path, first) = parts
        .first()
        .ok_or_else(|| anyhow::anyhow!("no partial results to merge"))?;
    for (path, p) in &parts[1..] {
        if p.study_hash != first.study_hash {
            anyhow::bail!(
                "{} is from a different study than {} (study hashes {} and {}): refusing to merge",
                path.display(),
                first_path.display(),
                &p.study_hash[..p.study_hash.len().min(12)],
                &first.study_hash[..first.study_hash.len().min(12)]
            );
        }
        if p.preset_hash != first.preset_hash {
            anyhow::bail!(
                "{} and {} ran on different versions of the preset (edited between the shards?): refusing to merge",
                path.display(),
                first_path.display()
            );
        }
        // Parts of two shardings overlap (and leave points out): say so,
        // not only which point the overlap shows first.
        if p.shard.count != first.shard.count {
            anyhow::bail!(
                "the parts come from different shardings: {} is shard {}/{} of a {}-shard run, {} is shard {}/{} of a {}-shard run; merge the parts of one sharding (every `--shard I/N` with the same N)",
                path.display(),
                p.shard.index,
                p.shard.count,
                p.shard.count,
                first_path.display(),
                first.shard.index,
                first.shard.count,
                first.shard.count,
            );
        }
        if p.total_points != first.total_points {
            anyhow::bail!(
                "{} has {} design points, {} has {}",
                path.display(),
                p.total_points,
                first_path.display(),
                first.total_points
            );
        }
    }
    for (j, (path, p)) in parts.iter().enumerate() {
        if let Some((other, _)) = parts[..j].iter().find(|(_, q)| q.shard == p.shard) {
            anyhow::bail!(
                "{} and {} are both shard {}/{} (one part given twice?)",
                other.display(),
                path.display(),
                p.shard.index,
                p.shard.count
            );
        }
    }
    // (Parts written before the hash was of the parsed content have the
    // text's own.)
    let source = &first.study_source;
    if super::file::study_hash(source) != first.study_hash
        && super::file::hash_text(source) != first.study_hash
    {
        anyhow::bail!(
            "{}: the embedded study does not match its hash (file edited?)",
            first_path.display()
        );
    }
    let study = Study::parse(&first.study_source, Path::new(&first.study_file))?;
    // The merge's own runs (the optimum's check) use the preset on disk.
    if !first.preset_hash.is_empty() {
        let text = std::fs::read_to_string(&study.preset).map_err(|e| {
            anyhow::anyhow!(
                "cannot read the preset {}: {e}; the merge reads the preset the shards ran on from the path they used: run it where that path holds the preset",
                study.preset.display()
            )
        })?;
        if super::file::hash_text(&text) != first.preset_hash {
            anyhow::bail!(
                "the preset {} changed since the shards ran: run them again",
                study.preset.display()
            );
        }
    }
    let n = first.total_points;
    let mut slots: Vec<Option<(PointResult, &Path)>> = (0..n).map(|_| None).collect();
    for (path, p) in parts {
        for point in &p.points {
            if point.index >= n {
                anyhow::bail!(
                    "{}: point {} is outside the design of {n} points",
                    path.display(),
                    point.index
                );
            }
            if let Some((_, other)) = &slots[point.index] {
                anyhow::bail!(
                    "point {} is in both {} and {}",
                    point.index,
                    other.display(),
                    path.display()
                );
            }
            slots[point.index] = Some((point.clone(), path.as_path()));
        }
    }
    let missing: Vec<usize> = (0..n).filter(|&i| slots[i].is_none()).collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(20).map(|i| i.to_string()).collect();
        anyhow::bail!(
            "{} of {n} design points are missing (a shard not given?): {}{}",
            missing.len(),
            shown.join(", "),
            if missing.len() > 20 { ", ..." } else { "" }
        );
    }
    let points = slots
        .into_iter()
        .map(|s| s.map(|(p, _)| p).expect("checked"))
        .collect();
    Ok((study, points))
}
