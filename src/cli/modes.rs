//! `roadrig modes PRESET`: damped modes of the linearised vehicle and the
//! road-friendliness check (EU Directive 96/53/EC Annex II).

use std::fmt::Write as _;
use std::path::PathBuf;

use serde_json::json;

use crate::analysis::modes::{
    AxleFriendliness, LinearOptions, Linearisation, Mode, modes_of, road_friendliness,
};
use crate::cli::output;
use crate::cli::rounded;
use crate::cli::run::VehicleArgs;

#[derive(Debug, clap::Args)]
pub struct ModesArgs {
    #[command(flatten)]
    pub preset: VehicleArgs,
    /// Write the modes as JSON to FILE, or `-` for stdout (instead of the table).
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<PathBuf>,
    /// Damper coefficient for the damping matrix: mean (of compression and
    /// extension), compression or extension.
    #[arg(
        long,
        value_name = "mean|compression|extension",
        default_value = "mean"
    )]
    pub linearisation: Linearisation,
}

/// The human table of modes.
pub fn modes_text(
    title: &str,
    modes: &[Mode],
    rf: &[AxleFriendliness],
    lin: Linearisation,
    table_speed_mps: Option<f64>,
) -> String {
    let mut o = String::new();
    // A tabulated damper has no coefficient: its secant slopes stand in.
    let tables = table_speed_mps.map_or_else(String::new, |v| {
        let slopes = match lin {
            Linearisation::Mean => format!("the mean of their secant slopes at ±{v} m/s"),
            Linearisation::Compression => format!("their secant slope at −{v} m/s"),
            Linearisation::Extension => format!("their secant slope at +{v} m/s"),
        };
        format!("; tabulated ones with {slopes} (run.linearisation_speed_mps)")
    });
    let _ = writeln!(
        o,
        "{title}: {} modes (dampers linearised with the {lin} coefficient{tables})",
        modes.len()
    );
    let _ = writeln!(
        o,
        "  {:<30} {:>9} {:>9} {:>7} {:>11} {:>12}  shape |φ|∠phase (entries ≥ 0.01)",
        "mode", "f_n (Hz)", "f_d (Hz)", "ζ (%)", "Re λ (1/s)", "Im λ (rad/s)"
    );
    for m in modes {
        let shape: Vec<String> = m
            .shape
            .iter()
            .filter(|s| s.magnitude >= 0.01)
            .map(|s| format!("{} {:.3}∠{:.0}°", s.dof, s.magnitude, s.phase_deg))
            .collect();
        let _ = writeln!(
            o,
            "  {:<30} {:>9.3} {:>9.3} {:>7.1} {:>11.3} {:>12.3}  {}",
            m.name,
            m.frequency_hz,
            m.damped_frequency_hz,
            // Rounded first: an undamped model's round-off shows as 0, not -0.
            rounded(100.0 * m.damping_ratio, 1),
            rounded(m.eigenvalue_re, 3),
            m.eigenvalue_im,
            shape.join(", ")
        );
    }
    let _ = writeln!(
        o,
        "\nRoad-friendly suspension (EU Directive 96/53/EC Annex II: bounce ≤ 2.0 Hz, damping ≥ 20 %, ≤ 50 % of it without dampers), per axle, on the body mode in which its suspension bounces most:"
    );
    let mode_width = rf.iter().map(|a| a.mode.chars().count()).max().unwrap_or(0);
    for a in rf {
        let z0 = a
            .damping_ratio_without_dampers
            // Rounded first, so that a rounding error below zero shows as 0.0.
            .map(|z| format!("{:.1} %", rounded(100.0 * z, 1)))
            .unwrap_or_else(|| "–".into());
        // The share of the mode's strain energy in this axle's springs.
        let share = a
            .bounce_energy_share
            .map(|s| {
                format!(
                    " ({:.0} % of the mode's strain energy in this axle's springs)",
                    100.0 * s
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "  axle {:<10} {:<mode_width$}{share}  f_d {:.2} Hz (f_n {:.2} Hz), ζ {:.1} %, without dampers {}: {}",
            a.axle,
            a.mode,
            a.damped_frequency_hz,
            a.natural_frequency_hz,
            100.0 * a.damping_ratio,
            z0,
            if a.pass {
                "PASS".to_string()
            } else {
                format!("FAIL ({})", a.reasons.join("; "))
            }
        );
    }
    o
}

pub fn run(args: ModesArgs) -> anyhow::Result<()> {
    let preset = args.preset.load()?;
    for w in &preset.warnings {
        output::eprint_line(w);
    }
    if let Some(j) = &args.json {
        output::check_outputs(&output::preset_inputs(&preset), &[("--json", j)])?;
    }
    let opts = LinearOptions {
        linearisation: args.linearisation,
        damper_speed_mps: preset.linearisation_speed_mps,
    };
    let (_, modes) = modes_of(&preset.model, &opts)?;
    let rf = road_friendliness(&preset.model, &opts)?;
    match &args.json {
        Some(target) => {
            let v = json!({
                "preset": preset.name,
                "preset_file": preset.path.display().to_string(),
                "linearisation": args.linearisation.name(),
                "linearisation_speed_mps": opts.damper_speed_mps,
                "modes": modes,
                "road_friendliness": rf,
            });
            output::write_text(target, &serde_json::to_string_pretty(&v)?)
        }
        None => {
            let tables = preset
                .model
                .dampers
                .iter()
                .any(|d| matches!(d.law, crate::model::DamperLaw::Table { .. }));
            let speed = tables.then_some(opts.damper_speed_mps);
            output::print(&modes_text(
                &preset.name,
                &modes,
                &rf,
                args.linearisation,
                speed,
            ))
        }
    }
}
