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
use std::path::{Path, PathBuf};

use anyhow::bail;
use serde_json::json;

use crate::analysis::frf::{FrfInput, FrfModel, FrfOutput, log_grid};
use crate::analysis::modes::{LinearOptions, Linearisation, linearise_model};
use crate::analysis::oat::{OatSettings, OatTable, oat_table};
use crate::analysis::psd_predict::{compare_psd, iso_road};
use crate::cli::output::{self, print, write_text};
use crate::cli::run::PresetArgs;

#[derive(Debug, clap::Args)]
pub struct FrfArgs {
    #[command(flatten)]
    pub preset: PresetArgs,
    /// Output: tyre:NAME, accel:BODY, accel:BODY.pitch, seat:BODY@X[,Y] (Y = 0 if left out),
    /// travel:SPRING, pavement:BODY, disp:DOF (required unless --oat, which
    /// defaults to the first tyre's force).
    #[arg(long, value_name = "OUTPUT")]
    pub to: Option<String>,
    /// Input: a tyre or axle name (only that road input is driven), or
    /// `all` (default: every tyre on one track with the wheelbase delay).
    #[arg(long, value_name = "INPUT")]
    pub from: Option<String>,
    /// Lowest frequency, Hz.
    #[arg(long, default_value_t = 0.1, allow_hyphen_values = true, value_parser = parse_frequency)]
    pub fmin: f64,
    /// Highest frequency, Hz (above --fmin).
    #[arg(long, default_value_t = 100.0, allow_hyphen_values = true, value_parser = parse_frequency)]
    pub fmax: f64,
    /// Number of log-spaced frequencies, 2 to 100000.
    #[arg(long, default_value_t = 200, value_parser = parse_points)]
    pub points: usize,
    /// Write JSON to FILE, or `-` for stdout (instead of the table).
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<PathBuf>,
    /// Write the FRF as CSV to FILE, or `-` for stdout (instead of the
    /// table): frequency_hz, magnitude_UNIT, magnitude_db_re_1_UNIT,
    /// phase_deg; UNIT the FRF's unit, e.g. n_per_m for N/m. Not with --oat
    /// or --psd (their results are in --json).
    #[arg(long, value_name = "FILE|-")]
    pub csv: Option<PathBuf>,
    /// One-at-a-time table: every mass, stiffness and damping × 0.5 and × 2,
    /// change of the gain (dB) per band and of the predicted RMS on the road.
    #[arg(long)]
    pub oat: bool,
    /// Simulate the preset and compare the Welch PSD of OUTPUT with the
    /// linear prediction per octave band (ISO 8608 roads only): |H|² S_u on
    /// one track, combining a full car's left and right tracks as the road's
    /// right track (same, shift, independent, coherent) relates them.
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

/// `--fmin`, `--fmax`: a positive frequency in Hz (a usage error otherwise).
fn parse_frequency(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive frequency in Hz")
}

/// `--points N`: 2 to 100 000 frequencies (a usage error otherwise).
fn parse_points(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n < 2 => Err(format!("{n} frequency points: give at least 2")),
        Ok(n) if n > 100_000 => Err(format!("{n} frequency points: at most 100000")),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

fn oat_text(t: &OatTable) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "One-at-a-time effects on {} ({}); gain change in dB per band; RMS change: {}",
        t.output, t.frf_unit, t.rms_method
    );
    let mut head = format!("  {:<34} {:>7}", "parameter", "factor");
    for (a, b) in &t.bands_hz {
        head.push_str(&format!(" {:>11}", format!("{a}–{b} Hz")));
    }
    head.push_str(&format!(" {:>9}", "RMS (%)"));
    let _ = writeln!(o, "{head}");
    let mut base = format!(
        "  {:<34} {:>7}",
        format!("baseline gain (dB re 1 {})", t.frf_unit),
        "1"
    );
    for g in &t.base_gain_db {
        base.push_str(&format!(" {g:>11.2}"));
    }
    base.push_str(&format!(" {:>9}", "–"));
    let _ = writeln!(o, "{base}");
    if let Some(r) = t.base_rms {
        let _ = writeln!(
            o,
            "  {:<34} {r:.4e} {} (the RMS (%) column is relative to it)",
            format!("baseline RMS ({}):", t.rms_unit),
            t.rms_unit
        );
    }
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

/// A unit made safe for a CSV column name: `N/m` → `n_per_m`,
/// `(m/s²)/m` → `m_per_s2_per_m`.
pub fn unit_in_name(unit: &str) -> String {
    let mut s = String::new();
    for c in unit.to_lowercase().chars() {
        match c {
            '/' => s.push_str("_per_"),
            '²' => s.push('2'),
            '³' => s.push('3'),
            c if c.is_ascii_alphanumeric() => s.push(c),
            _ => s.push('_'),
        }
    }
    let mut out = String::new();
    for part in s.split('_').filter(|p| !p.is_empty()) {
        if !out.is_empty() {
            out.push('_');
        }
        out.push_str(part);
    }
    out
}

/// The `--csv` header line for an FRF in `unit`.
pub fn csv_header(unit: &str) -> String {
    let u = unit_in_name(unit);
    format!("frequency_hz,magnitude_{u},magnitude_db_re_1_{u},phase_deg\n")
}

/// The options given that only a simulation (`--psd`) would use, or a road
/// (`--psd`, `--oat`).
fn without_effect(args: &FrfArgs) -> Vec<&'static str> {
    let a = &args.preset;
    [
        ("--road", a.road.is_some() && !args.psd && !args.oat),
        ("--duration", a.duration.is_some() && !args.psd),
        ("--distance", a.distance.is_some() && !args.psd),
        ("--dt", a.dt.is_some() && !args.psd),
        ("--integrator", a.integrator.is_some() && !args.psd),
        ("--window", a.window.is_some() && !args.psd),
    ]
    .into_iter()
    .filter_map(|(flag, used_for_nothing)| used_for_nothing.then_some(flag))
    .collect()
}

pub fn run(args: FrfArgs) -> anyhow::Result<()> {
    // What the command line alone gets wrong: usage errors (status 2).
    let unused = without_effect(&args);
    if !unused.is_empty() {
        return Err(super::usage(format!(
            "{} would have no effect: without --psd, `roadrig frf` computes the linear frequency response (the speed sets the axles' delay; --oat also reads the road's roughness); add --psd to simulate and compare",
            unused.join(", ")
        )));
    }
    if args.csv.is_some() && (args.oat || args.psd) {
        return Err(super::usage(format!(
            "--csv writes the frequency response, which --{} does not compute: its results are in --json",
            if args.oat { "oat" } else { "psd" }
        )));
    }
    if args.fmax <= args.fmin {
        return Err(super::usage(format!(
            "--fmin {} Hz and --fmax {} Hz: the highest frequency must be above the lowest",
            args.fmin, args.fmax
        )));
    }
    let preset = args.preset.load()?;
    for w in &preset.warnings {
        output::eprint_line(w);
    }
    // An output never overwrites an input or another output.
    let outputs: Vec<(&str, &Path)> = [("--json", &args.json), ("--csv", &args.csv)]
        .into_iter()
        .filter_map(|(flag, p)| p.as_deref().map(|p| (flag, p)))
        .collect();
    output::check_outputs(&output::preset_inputs(&preset), &outputs)?;
    let opts = LinearOptions {
        linearisation: args.linearisation,
        damper_speed_mps: preset.linearisation_speed_mps,
    };
    let speed = preset.settings.speed_mps;

    if args.oat {
        let road = iso_road(&preset.road);
        let mut s = OatSettings::new(speed, road.as_ref().map(|r| (r.roughness, r.spacing_m)));
        s.options = opts;
        if let Some(road) = road {
            s.right = road.right;
        }
        s.output = args.to.clone();
        s.road_label = Some(format!("the preset's road, {}", preset.road.label()));
        let t = oat_table(&preset.model, &s)?;
        return match &args.json {
            Some(target) => write_text(
                target,
                &serde_json::to_string_pretty(&json!({"preset": preset.name, "oat": t}))?,
            ),
            None => print(&oat_text(&t)),
        };
    }

    let Some(to) = &args.to else {
        // A missing option (a usage error), with the outputs to choose from.
        let l = linearise_model(&preset.model, &opts)?;
        return Err(super::usage(format!(
            "give an output with --to; this model offers: {}",
            FrfOutput::names(&l.model).join(", ")
        )));
    };

    if args.psd {
        let Some(road) = iso_road(&preset.road) else {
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
        let c = compare_psd(
            &res.sim,
            &res.output,
            &out,
            &road,
            skip,
            seg,
            preset.linearisation_speed_mps,
        )?;
        return match &args.json {
            Some(target) => write_text(
                target,
                &serde_json::to_string_pretty(&json!({"preset": preset.name, "psd": c}))?,
            ),
            None => {
                let mut o = String::new();
                let _ = writeln!(
                    o,
                    "{}: PSD of {} ({}) on {}, simulated (Welch) vs linear prediction S_y = {}; band powers in {}",
                    preset.name,
                    c.output,
                    c.unit,
                    res.road.label,
                    c.prediction,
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
                print(&o)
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
    // The CSV and the JSON are replaced together.
    let mut batch = output::Batch::new();
    if let Some(p) = &args.csv {
        let mut s = csv_header(&frf.unit);
        for pt in frf.points() {
            let _ = writeln!(
                s,
                "{},{},{},{}",
                pt.frequency_hz, pt.magnitude, pt.magnitude_db, pt.phase_deg
            );
        }
        batch.write(p, move |w| w.write_all(s.as_bytes()))?;
    }
    // The table goes to stdout unless an output does.
    let csv_on_stdout = args.csv.as_deref().is_some_and(output::is_stdout);
    match &args.json {
        None if csv_on_stdout => batch.commit(),
        Some(target) => {
            batch.text(
                target,
                serde_json::to_string_pretty(&json!({
                "preset": preset.name,
                "input": frf.input,
                "output": frf.output,
                "unit": frf.unit,
                "speed_mps": speed,
                "linearisation": args.linearisation.name(),
                "points": frf.points(),
                }))?,
            )?;
            batch.commit()
        }
        None => {
            batch.commit()?;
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
            print(&o)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::oat::{OatSettings, oat_table};
    use crate::model::test_models::quarter_car;
    use crate::road::iso8608::{IsoClass, IsoRoughness};

    #[test]
    fn csv_header_names_the_unit() {
        assert_eq!(
            csv_header("N/m"),
            "frequency_hz,magnitude_n_per_m,magnitude_db_re_1_n_per_m,phase_deg\n"
        );
        assert_eq!(unit_in_name("(m/s²)/m"), "m_per_s2_per_m");
        assert_eq!(unit_in_name("(rad/s²)/m"), "rad_per_s2_per_m");
        assert_eq!(unit_in_name("m/m"), "m_per_m");
    }

    #[test]
    fn oat_text_labels_the_baseline_rms_and_names_the_road() {
        let m = quarter_car(3400.0, 350.0, 3e5, 11_000.0, 1e6, 500.0);
        let mut s = OatSettings::new(20.0, Some((IsoRoughness::class(IsoClass::B), 0.05)));
        s.points_per_band = 8;
        let t = oat_table(&m, &s).unwrap();
        assert_eq!(t.rms_unit, "N");
        let text = oat_text(&t);
        let base = text.lines().find(|l| l.contains("baseline gain")).unwrap();
        assert!(
            base.contains("dB re 1 N/m") && base.trim_end().ends_with('–'),
            "{base}"
        );
        let rms = text.lines().find(|l| l.contains("baseline RMS")).unwrap();
        assert!(rms.contains("(N)") && rms.contains(" N "), "{rms}");
        assert!(text.contains("Gd(n0) = 6.4000e-5 m³"), "{text}");
        // a sine road: no RMS, and the text says which road it is
        let mut s = OatSettings::new(20.0, None);
        s.points_per_band = 8;
        s.road_label = Some("the preset's road, sine 20 mm, 1 Hz".into());
        let text = oat_text(&oat_table(&m, &s).unwrap());
        assert!(!text.contains("preset's ISO 8608 road"), "{text}");
        assert!(
            text.contains(
                "not computed: the preset's road, sine 20 mm, 1 Hz is not an ISO 8608 road"
            ),
            "{text}"
        );
        assert!(!text.contains("baseline RMS"), "{text}");
    }
}
