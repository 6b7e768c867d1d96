//! Parameter studies: designs, analysis, optimisation.
//!
//! A study file ([`file`]) names a base preset, factors (preset keys in dotted
//! form), responses (paths into the JSON object of `roadrig run --json`) and a
//! design ([`design`]). The runner ([`runner`]) evaluates every design point
//! through an [`Evaluate`] function — the one seam with the simulation core —
//! in parallel and in a deterministic order, optionally only one shard of the
//! points ([`shard`]). Two-level designs (and Latin hypercubes) are analysed
//! in coded units ([`anova`]): effects, Pareto of standardised effects, ANOVA,
//! stepwise removal, coefficients and R². The desirability optimiser
//! ([`desirability`]) searches the fitted models; the direct optimiser
//! ([`optimize`]) runs a bounded Nelder–Mead on the simulation itself.
//!
//! This module knows nothing of the terminal or of the vehicle core: the CLI
//! front end is `cli::study`, and the core enters only through [`Evaluate`].

pub mod anova;
pub mod design;
pub mod desirability;
pub mod expr;
pub mod file;
pub mod optimize;
pub mod response;
pub mod runner;
pub mod shard;

use std::path::Path;

/// Runs one design point: the base preset with `overrides` applied (preset keys
/// in dotted form, e.g. ("vehicle.dampers.suspension.coefficient_nspm", 1500.0)),
/// `seed` for random roads (None = preset's own), and returns the JSON object that
/// `roadrig run --json` prints for that run. A numeric factor's value is a
/// float (the preset takes a whole float at a whole-number key, `road.seed`).
///
/// Responses with time windows add the override key [`WINDOWS_KEY`] with
/// the distinct windows, `[[from_s, to_s], …]`; the JSON's `windows` holds
/// each window's `tyres`, `dampers`, `bodies`, `metrics` and `window_s`, in
/// that order.
pub type Evaluate<'a> = dyn Fn(&Path, &[(String, toml_edit::Value)], Option<u64>) -> anyhow::Result<serde_json::Value>
    + Sync
    + 'a;

/// Loads the base preset with `overrides` and `seed` as an [`Evaluate`]
/// function would, without simulating: the checks a study makes once, before
/// any run ([`runner::preflight`]).
pub type CheckPreset<'a> =
    dyn Fn(&Path, &[(String, toml_edit::Value)], Option<u64>) -> anyhow::Result<()> + Sync + 'a;

/// Override key of a run's own metric window (the check before a study
/// tries each response's window with it).
pub const WINDOW_KEY: &str = "run.window_s";

/// Override key through which the responses' time windows reach the core:
/// one simulation reports them all.
pub const WINDOWS_KEY: &str = "run.windows_s";

/// The members of a run's JSON that a window recomputes: the parts of
/// each entry of its `windows`, which replace the whole run's for a
/// response with a `window`. Every other member (`energy`, `duration_s`,
/// …) is the whole run's.
pub const WINDOWED_MEMBERS: [&str; 5] = ["tyres", "dampers", "bodies", "metrics", "window_s"];

/// The preset key of the random road's seed, which `seeds` and `repeats`
/// set for every run (after `[fixed]` and the factors).
pub const SEED_KEY: &str = "road.seed";

pub use design::{Design, DesignKind};
pub use file::{Study, StudyFileError};
pub use runner::{RunOptions, StudyReport, check_paths, preflight, run_study};
pub use shard::{PartialResult, Shard, merge_partials};
