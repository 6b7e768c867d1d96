//! `roadrig frf PRESET --to OUTPUT`: frequency response of the linearised
//! vehicle from road height to an output; `--oat` for the one-at-a-time
//! parameter table; `--psd` for the predicted vs simulated response PSD.
//!
//! OUTPUT names (see [`crate::analysis::frf`]): `tyre:NAME` (dynamic tyre
//! force, N/m; NAME a tyre or an axle), `accel:BODY` (heave acceleration,
//! (m/s²)/m), `accel:BODY.pitch` / `accel:BODY.roll` ((rad/s²)/m),
//! `seat:BODY@X,Y` (acceleration of a point on a rigid body, (m/s²)/m),
//! `travel:SPRING` (spring extension change, m/m), `pavement:BODY` (pavement
//! displacement, m/m), `disp:DOF` (any DOF displacement).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, bail};
use serde_json::json;

use crate::analysis::frf::{FrfInput, FrfModel, FrfOutput, log_grid};
use crate::analysis::modes::{LinearOptions, Linearisation, linearise_model};
use crate::analysis::oat::{OatSettings, OatTable, oat_table};
use crate::analysis::psd_predict::{compare_psd, iso_roughness};
use crate::cli::modes::{print_stdout, write_target};
use crate::cli::run::PresetArgs;

#[derive(Debug, clap::Args)]
pub struct FrfArgs {
    #[command(flatten)]
    pub preset: PresetArgs,
    /// Output: tyre:NAME, accel:BODY, accel:BODY.pitch, seat:BODY@X,Y,
    /// travel:SPRING, pavement:BODY, disp:DOF (required unless --oat, which
    /// defaults to the first tyre's force).
    #[arg(long, value_name = "OUTPUT")]
    pub to: Option<String>,
    /// Input: a tyre or axle name (only that road input is driven), or
    /// `all` (default: every tyre on one track with the wheelbase delay).
    #[arg(long, value_name = "INPUT")]
    pub from: Option<String>,
    /// Lowest frequency, Hz.
    #[arg(long, default_value_t = 0.1)]
    pub fmin: f64,
    /// Highest frequency, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub fmax: f64,
    /// Number of log-spaced frequencies.
    #[arg(long, default_value_t = 200)]
    pub points: usize,
    /// Write JSON to FILE, or `-` for stdout (instead of the table).
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Write the FRF as CSV (frequency_hz, magnitude, magnitude_db, phase_deg).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// One-at-a-time table: every mass, stiffness and damping × 0.5 and × 2,
    /// change of the gain (dB) per band and of the predicted RMS on the road.
    #[arg(long)]
    pub oat: bool,
    /// Simulate the preset and compare the Welch PSD of OUTPUT with the
    /// linear prediction |H|² S_u per octave band (ISO 8608 roads only).
    #[arg(long)]
    pub psd: bool,
    /// Damper coefficient for the damping matrix: mean, compression or extension.
    #[arg(
        long,
        value_name = "mean|compression|extension",
        default_value = "mean"
    )]
    pub linearisation: Linearisation,
}

fn oat_text(t: &OatTable) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "One-at-a-time effects on {} ({}); gain change in dB per band, RMS change by {}",
        t.output, t.frf_unit, t.rms_method
    );
    let mut head = format!("  {:<34} {:>7}", "parameter", "factor");
    for (a, b) in &t.bands_hz {
        head.push_str(&format!(" {:>11}", format!("{a}–{b} Hz")));
    }
    head.push_str(&format!(" {:>9}", "RMS (%)"));
    let _ = writeln!(o, "{head}");
    let mut base = format!("  {:<34} {:>7}", "baseline gain (dB re 1 unit/m)", "1");
    for g in &t.base_gain_db {
        base.push_str(&format!(" {g:>11.2}"));
    }
    match t.base_rms {
        Some(r) => base.push_str(&format!(" {r:>9.4e}")),
        None => base.push_str(&format!(" {:>9}", "–")),
    }
    let _ = writeln!(o, "{base}");
    for r in &t.rows {
        let mut line = format!("  {:<34} {:>7}", r.parameter, format!("×{}", r.factor));
        for g in &r.gain_change_db {
            line.push_str(&format!(" {g:>+11.2}"));
        }
        match r.rms_change_pct {
            Some(p) => line.push_str(&format!(" {p:>+9.1}")),
            None => line.push_str(&format!(" {:>9}", "–")),
        }
        let _ = writeln!(o, "{line}");
    }
    o
}

pub fn run(args: FrfArgs) -> anyhow::Result<()> {
    let preset = args.preset.load()?;
    for w in &preset.warnings {
        eprintln!("{w}");
    }
    let opts = LinearOptions {
        linearisation: args.linearisation,
        damper_speed_mps: preset.linearisation_speed_mps,
    };
    let speed = preset.settings.speed_mps;

    if args.oat {
        let mut s = OatSettings::new(speed, iso_roughness(&preset.road));
        s.options = opts;
        s.output = args.to.clone();
        let t = oat_table(&preset.model, &s)?;
        return match &args.json {
            Some(target) => write_target(
                target,
                &serde_json::to_string_pretty(&json!({"preset": preset.name, "oat": t}))?,
            ),
            None => print_stdout(&oat_text(&t)),
        };
    }

    let Some(to) = &args.to else {
        let l = linearise_model(&preset.model, &opts)?;
        bail!(
            "give an output with --to; this model offers: {}",
            FrfOutput::names(&l.model).join(", ")
        );
    };

    if args.psd {
        let Some((r, dx)) = iso_roughness(&preset.road) else {
            bail!("--psd needs an ISO 8608 road (e.g. --road iso:class=B,seed=1)");
        };
        let res = crate::run::execute(&preset).map_err(|p| p.error)?;
        let out = FrfOutput::parse(&res.sim.model, to)?;
        let skip = (0.1 * preset.settings.duration_s).min(5.0);
        let dt = res
            .output
            .time_s
            .get(1)
            .map(|t| t - res.output.time_s[0])
            .unwrap_or(preset.settings.dt_s);
        let seg = ((8.0 / dt).round() as usize)
            .next_power_of_two()
            .min(res.output.len() / 4)
            .max(16);
        let c = compare_psd(&res.sim, &res.output, &out, &r, dx, skip, seg)?;
        return match &args.json {
            Some(target) => write_target(
                target,
                &serde_json::to_string_pretty(&json!({"preset": preset.name, "psd": c}))?,
            ),
            None => {
                let mut o = String::new();
                let _ = writeln!(
                    o,
                    "{}: PSD of {} ({}) on {}, simulated (Welch) vs linear prediction |H|² S_u; band powers in {}",
                    preset.name,
                    c.output,
                    c.unit,
                    res.road.label,
                    c.unit.trim_end_matches("/Hz")
                );
                let _ = writeln!(
                    o,
                    "  {:>14} {:>14} {:>14} {:>9}",
                    "band (Hz)", "simulated", "predicted", "Δ (dB)"
                );
                for b in &c.bands {
                    let _ = writeln!(
                        o,
                        "  {:>14} {:>14.4e} {:>14.4e} {:>+9.2}",
                        format!("{}–{}", b.lo_hz, b.hi_hz),
                        b.simulated,
                        b.predicted,
                        b.difference_db
                    );
                }
                print_stdout(&o)
            }
        };
    }

    let l = linearise_model(&preset.model, &opts)?;
    let out = FrfOutput::parse(&l.model, to)?;
    let input = FrfInput::parse(&l.model, args.from.as_deref())?;
    let grid = log_grid(args.fmin, args.fmax, args.points)?;
    let frf = FrfModel {
        model: &l.model,
        lin: &l.lin,
        speed_mps: speed,
    }
    .frf(&input, &out, &grid)?;
    if let Some(p) = &args.csv {
        let mut s = String::from("frequency_hz,magnitude,magnitude_db,phase_deg\n");
        for pt in frf.points() {
            let _ = writeln!(
                s,
                "{},{},{},{}",
                pt.frequency_hz, pt.magnitude, pt.magnitude_db, pt.phase_deg
            );
        }
        std::fs::write(p, s).with_context(|| format!("writing {}", p.display()))?;
    }
    match &args.json {
        Some(target) => write_target(
            target,
            &serde_json::to_string_pretty(&json!({
                "preset": preset.name,
                "input": frf.input,
                "output": frf.output,
                "unit": frf.unit,
                "speed_mps": speed,
                "linearisation": args.linearisation.name(),
                "points": frf.points(),
            }))?,
        ),
        None => {
            let mut o = String::new();
            let _ = writeln!(
                o,
                "{}: H from {} to {} ({}; dB re 1 {}), at {} m/s",
                preset.name, frf.input, frf.output, frf.unit, frf.unit, speed
            );
            let _ = writeln!(
                o,
                "  {:>10} {:>14} {:>9} {:>11}",
                "f (Hz)", "|H|", "|H| (dB)", "phase (deg)"
            );
            for pt in frf.points() {
                let _ = writeln!(
                    o,
                    "  {:>10.4} {:>14.6e} {:>9.2} {:>11.1}",
                    pt.frequency_hz, pt.magnitude, pt.magnitude_db, pt.phase_deg
                );
            }
            print_stdout(&o)
        }
    }
}
