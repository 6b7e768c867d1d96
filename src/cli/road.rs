//! `roadrig road ...`: generate ISO 8608 roads, analyse profiles.
//!
//! ```text
//! roadrig road gen --class C --length 3000 --spacing 0.05 --seed 7 --csv road.csv
//! roadrig road gen --gd-n0 3e-4 --waviness 2.2 --two-track coherent --csv two.csv
//! roadrig road psd road.csv [--csv psd.csv] [--json [FILE|-]]
//! roadrig road iri road.csv [--segment 100] [--json [FILE|-]]
//! ```
//!
//! Conventions: distance in m, height in m (files: `--height-unit`), spatial
//! frequency n in cycles/m, displacement PSD one-sided in m³ (m² per cycle/m),
//! IRI in m/km.

use std::path::{Path, PathBuf};

use anyhow::bail;

use crate::analysis::welch::{self, Psd};
use crate::cli::output;
use crate::road::Profile;
use crate::road::file::{self, HeightUnit, Measured};
use crate::road::iri;
use crate::road::iso8608::{self, IsoClass, IsoRoughness, N0_CPM};
use crate::road::tracks::{self, RightTrack};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TwoTrackArg {
    /// Right track uses an independent random stream.
    Independent,
    /// Right track coherent with the left (Chrono/Ammon model, see `road::tracks`).
    Coherent,
}

/// Which track of a profile file `road psd` analyses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrackArg {
    /// The second column.
    Left,
    /// The third column (a two-track file's).
    Right,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum HeightUnitArg {
    M,
    Mm,
}

impl From<HeightUnitArg> for HeightUnit {
    fn from(u: HeightUnitArg) -> Self {
        match u {
            HeightUnitArg::M => HeightUnit::M,
            HeightUnitArg::Mm => HeightUnit::Mm,
        }
    }
}

#[derive(Debug, Clone, PartialEq, clap::Subcommand)]
pub enum RoadCommand {
    /// Generate an ISO 8608 random road profile as CSV (distance_m,height_m[,height_right_m]).
    Gen {
        /// ISO 8608 class A…H (class mean Gd(n0)); or give --gd-n0.
        #[arg(long, conflicts_with = "gd_n0", value_parser = parse_class)]
        class: Option<IsoClass>,
        /// Gd(n0) in m³ at n0 = 0.1 cycles/m (one-sided displacement PSD).
        #[arg(long = "gd-n0", value_name = "M3", allow_hyphen_values = true, value_parser = parse_gd_n0)]
        gd_n0: Option<f64>,
        /// Waviness w: Gd(n) = Gd(n0) (n/n0)^-w, 0 to 6.
        #[arg(long, default_value_t = iso8608::DEFAULT_WAVINESS, allow_hyphen_values = true, value_parser = parse_waviness)]
        waviness: f64,
        /// Road length L, m: the profile runs from 0 m to the first sample at
        /// or past L (samples at i·spacing; --length 1 --spacing 0.3 ends at
        /// 1.2 m, --length 1 --spacing 2 at 2 m).
        #[arg(long, default_value_t = 1000.0, value_name = "M", allow_hyphen_values = true, value_parser = parse_length)]
        length: f64,
        /// Sample spacing, m.
        #[arg(long, default_value_t = iso8608::DEFAULT_SPACING_M, value_name = "M", allow_hyphen_values = true, value_parser = parse_length)]
        spacing: f64,
        /// Random seed (same seed = same road on every machine).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Lower band limit, cycles/m.
        #[arg(long = "n-min", default_value_t = iso8608::DEFAULT_N_MIN_CPM, value_name = "CPM", allow_hyphen_values = true, value_parser = parse_spatial_frequency)]
        n_min: f64,
        /// Upper band limit, cycles/m (above --n-min; clipped below Nyquist).
        #[arg(long = "n-max", default_value_t = iso8608::DEFAULT_N_MAX_CPM, value_name = "CPM", allow_hyphen_values = true, value_parser = parse_spatial_frequency)]
        n_max: f64,
        /// Also write a right track.
        #[arg(long = "two-track", value_enum)]
        two_track: Option<TwoTrackArg>,
        /// Track width for the coherence model, m.
        #[arg(long = "track-width", default_value_t = tracks::DEFAULT_TRACK_WIDTH_M, value_name = "M", allow_hyphen_values = true, value_parser = parse_length)]
        track_width: f64,
        /// Output CSV file, or `-` for standard output (the default).
        #[arg(long, value_name = "FILE|-")]
        csv: Option<PathBuf>,
    },
    /// Welch PSD of a profile file against the ISO 8608 class lines, in octave bands.
    Psd {
        /// Profile file (distance, height[, right height]).
        file: PathBuf,
        /// Write the full Welch estimate as CSV (n_cpm,psd_m3) to FILE, or
        /// `-` for standard output (instead of the table).
        #[arg(long, value_name = "FILE|-")]
        csv: Option<PathBuf>,
        /// Write JSON instead of the table: to standard output (`--json` or
        /// `--json -`) or to FILE (`--json FILE`; give the profile file
        /// first, or it is taken for FILE).
        #[arg(long, value_name = "FILE|-", num_args = 0..=1, default_missing_value = "-")]
        json: Option<PathBuf>,
        /// Welch segment length, m, at most the profile's length (default: the
        /// largest power-of-two number of samples not above a quarter of the
        /// profile, so 1/8 to 1/4 of it: 51.2 m of 300 m at 0.1 m, 409.6 m of
        /// 3000 m at 0.05 m; at least 64 samples).
        #[arg(long, value_name = "M", value_parser = parse_length)]
        segment: Option<f64>,
        /// The track to analyse: left (the second column) or right (a
        /// two-track file's third).
        #[arg(long, value_enum, default_value_t = TrackArg::Left)]
        track: TrackArg,
        /// Height unit of the file (default: from the header, else m).
        #[arg(long = "height-unit", value_enum)]
        height_unit: Option<HeightUnitArg>,
    },
    /// International Roughness Index (ASTM E1926) of a profile file.
    Iri {
        /// Profile file (distance, height[, right height]).
        file: PathBuf,
        /// Reporting segment length, m (at least 0.25 m, the moving-average
        /// base, and the sample spacing; at most the profile's length).
        /// Default: 100 m, or the whole profile when it is shorter. The
        /// profile must be at least the 11 m lead-in long.
        #[arg(long, value_name = "M", value_parser = parse_length)]
        segment: Option<f64>,
        /// Write JSON instead of the table: to standard output (`--json` or
        /// `--json -`) or to FILE (`--json FILE`; give the profile file
        /// first, or it is taken for FILE).
        #[arg(long, value_name = "FILE|-", num_args = 0..=1, default_missing_value = "-")]
        json: Option<PathBuf>,
        /// Height unit of the file (default: from the header, else m).
        #[arg(long = "height-unit", value_enum)]
        height_unit: Option<HeightUnitArg>,
    },
}

// Values out of their range are usage errors (status 2), found as the
// command line is read. (Negative values reach these parsers, which say
// what is allowed, instead of being taken for flags.)

/// `--segment M`, `--length`, `--spacing`, `--track-width`: a positive
/// length in m.
fn parse_length(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive length in m")
}

/// `--class A…H` (either case).
fn parse_class(s: &str) -> Result<IsoClass, String> {
    IsoClass::from_name(s).ok_or_else(|| "expected an ISO 8608 class A…H".to_string())
}

/// `--gd-n0`: a positive PSD level in m³.
fn parse_gd_n0(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive displacement PSD level in m³")
}

/// `--waviness`: 0 to 6, as ISO 8608 roads are made.
fn parse_waviness(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(w) if (0.0..=6.0).contains(&w) => Ok(w),
        Ok(_) => Err("must be between 0 and 6".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// `--n-min`, `--n-max`: a positive spatial frequency in cycles/m.
fn parse_spatial_frequency(s: &str) -> Result<f64, String> {
    super::positive(s, "a positive spatial frequency in cycles/m")
}

pub fn run(cmd: RoadCommand) -> anyhow::Result<()> {
    match cmd {
        RoadCommand::Gen {
            class,
            gd_n0,
            waviness,
            length,
            spacing,
            seed,
            n_min,
            n_max,
            two_track,
            track_width,
            csv,
        } => {
            let (gd, class) = match (class, gd_n0) {
                (Some(k), _) => (k.gd_n0_m3(), Some(k)),
                (None, Some(g)) => (g, None),
                (None, None) => return Err(super::usage("give --class A…H or --gd-n0 M3")),
            };
            if let Some(p) = &csv {
                output::check_outputs(&[], &[("--csv", p)])?;
            }
            let r = IsoRoughness {
                gd_n0_m3: gd,
                waviness,
                n_min_cpm: n_min,
                n_max_cpm: n_max,
            };
            let right = match two_track {
                None => RightTrack::Same,
                Some(TwoTrackArg::Independent) => RightTrack::Independent,
                Some(TwoTrackArg::Coherent) => RightTrack::Coherent {
                    track_width_m: track_width,
                },
            };
            // Every value comes from the command line: what the synthesis
            // refuses (--n-min above --n-max, a band empty at the spacing,
            // too many samples) is a usage error.
            let (left, right_p) = tracks::iso_pair(&r, spacing, length, seed, &right)
                .map_err(|e| super::usage(e.to_string()))?;
            let mut left = left;
            let n = gen_sample_count(length, spacing).min(left.heights_m.len());
            left.heights_m.truncate(n);
            let right_p = right_p.map(|mut p| {
                p.heights_m.truncate(n);
                p
            });
            let rms = (left.heights_m.iter().map(|h| h * h).sum::<f64>()
                / left.heights_m.len() as f64)
                .sqrt();
            let what = match class {
                Some(k) => format!("ISO 8608 class {k}"),
                None => format!(
                    "ISO 8608 Gd(n0) = {gd:e} m³ (class {})",
                    IsoClass::containing(gd)
                ),
            };
            match csv.as_deref().filter(|p| !output::is_stdout(p)) {
                Some(path) => {
                    output::write_file(path, |w| file::write_csv(w, &left, right_p.as_ref()))?;
                    output::eprint_line(format_args!(
                        "{what} (seed {seed}), w = {waviness}: {} samples, 0–{} m at {spacing} m, rms {:.2} mm{} -> {}",
                        left.heights_m.len(),
                        file::distance_text(&left, left.heights_m.len() - 1),
                        rms * 1e3,
                        if right_p.is_some() {
                            ", two tracks"
                        } else {
                            ""
                        },
                        path.display()
                    ));
                }
                None => {
                    output::write_stdout(|w| file::write_csv(w, &left, right_p.as_ref()))?;
                }
            }
            Ok(())
        }
        RoadCommand::Psd {
            file,
            csv,
            json,
            segment,
            track,
            height_unit,
        } => {
            let outputs: Vec<(&str, &Path)> = [("--csv", &csv), ("--json", &json)]
                .into_iter()
                .filter_map(|(flag, p)| p.as_deref().map(|p| (flag, p)))
                .collect();
            output::check_outputs(&[("the profile file".into(), file.as_path())], &outputs)?;
            let m = read(&file, height_unit)?;
            let (profile, side) = match (track, &m.right) {
                (TrackArg::Left, _) => (&m.left, "left"),
                (TrackArg::Right, Some(r)) => (r, "right"),
                (TrackArg::Right, None) => bail!(
                    "{}: --track right needs a right track (a third column); the file has one track",
                    file.display()
                ),
            };
            let mut a = psd_analysis(profile, segment)
                .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
            a.track = side;
            // The table goes to stdout unless an output does.
            let table = json.is_none() && !csv.as_deref().is_some_and(output::is_stdout);
            if table && track == TrackArg::Left && m.right.is_some() {
                output::eprint_line(
                    "note: the file has a right track too: --track right analyses it",
                );
            }
            // The CSV and the JSON are replaced together.
            let mut batch = output::Batch::new();
            if let Some(out) = &csv {
                batch.write(out, |w| {
                    writeln!(w, "n_cpm,psd_m3")?;
                    for (n, p) in a.psd.freq.iter().zip(&a.psd.psd) {
                        writeln!(w, "{n},{p:e}")?;
                    }
                    Ok(())
                })?;
            }
            if let Some(target) = &json {
                batch.text(target, serde_json::to_string_pretty(&a.to_json(&file))?)?;
            }
            batch.commit()?;
            if table {
                output::print(&a.table(&file))?;
            }
            Ok(())
        }
        RoadCommand::Iri {
            file,
            segment,
            json,
            height_unit,
        } => {
            if let Some(s) = segment
                && !(s.is_finite() && s > 0.0)
            {
                bail!("--segment {s}: must be a positive length in m");
            }
            if let Some(j) = &json {
                output::check_outputs(
                    &[("the profile file".into(), file.as_path())],
                    &[("--json", j)],
                )?;
            }
            let m = read(&file, height_unit)?;
            let segment = segment.unwrap_or_else(|| iri::DEFAULT_SEGMENT_M.min(m.left.length_m()));
            iri::check(m.left.length_m(), m.left.dx_m, segment).map_err(|e| {
                let e = match e.strip_prefix("segment ") {
                    Some(rest) => format!("--segment {rest}"),
                    None => e,
                };
                anyhow::anyhow!("{}: {e}", file.display())
            })?;
            if m.left.dx_m > iri::MAX_SPACING_M {
                output::eprint_line(format_args!(
                    "warning: {}: samples every {} m; ASTM E1926 asks for {} m or finer (the roughness between samples is missed, the IRI comes out low)",
                    file.display(),
                    m.left.dx_m,
                    iri::MAX_SPACING_M
                ));
            }
            let left = iri::iri(&m.left, Some(segment));
            let right = m.right.as_ref().map(|p| iri::iri(p, Some(segment)));
            if let Some(target) = &json {
                let mut v = serde_json::to_value(&left)?;
                if let Some(r) = &right {
                    v["right"] = serde_json::to_value(r)?;
                }
                output::write_text(target, &serde_json::to_string_pretty(&v)?)?;
            } else {
                let mut s = format!(
                    "IRI of {} (ASTM E1926 golden car, 80 km/h, 250 mm moving average, 11 m lead-in), m/km\n\n",
                    file.display()
                );
                s.push_str(&format!(
                    "whole profile ({:.1} m): {:.3} m/km",
                    m.left.length_m(),
                    left.iri_m_per_km
                ));
                if let Some(r) = &right {
                    s.push_str(&format!("   right track: {:.3} m/km", r.iri_m_per_km));
                }
                s.push_str("\n\n");
                s.push_str(&format!(
                    "{:>10} {:>10} {:>14}{}\n",
                    "from_m",
                    "to_m",
                    "iri_m_per_km",
                    if right.is_some() {
                        "  right_m_per_km"
                    } else {
                        ""
                    }
                ));
                for (i, g) in left.segments.iter().enumerate() {
                    s.push_str(&format!(
                        "{:>10.1} {:>10.1} {:>14.3}",
                        g.from_m, g.to_m, g.iri_m_per_km
                    ));
                    if let Some(r) = right.as_ref().and_then(|r| r.segments.get(i)) {
                        s.push_str(&format!("  {:>14.3}", r.iri_m_per_km));
                    }
                    s.push('\n');
                }
                output::print(&s)?;
            }
            Ok(())
        }
    }
}

/// Samples of a generated road `length_m` long at `spacing_m`: from 0 to the
/// first sample at or past the length (a length within 1e-9 of a whole
/// number of spacings ends exactly there).
pub fn gen_sample_count(length_m: f64, spacing_m: f64) -> usize {
    let r = length_m / spacing_m;
    let whole = r.round();
    let k = if (r - whole).abs() <= 1e-9 * whole.max(1.0) {
        whole
    } else {
        r.ceil()
    };
    k.max(0.0) as usize + 1
}

fn read(path: &Path, unit: Option<HeightUnitArg>) -> anyhow::Result<Measured> {
    Ok(file::read_tracks(path, unit.map(HeightUnit::from))?)
}

/// One octave band of a road PSD.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Band {
    pub n_lo_cpm: f64,
    pub n_centre_cpm: f64,
    pub n_hi_cpm: f64,
    /// Mean of the Welch estimate over the band's bins, m³.
    pub gd_m3: f64,
    /// Gd(n0) that a w = 2 line through this band would have, m³.
    pub gd_n0_m3: f64,
    pub bins: usize,
}

/// Welch PSD of a profile and its comparison with the ISO 8608 classes.
#[derive(Debug, Clone, PartialEq)]
pub struct PsdAnalysis {
    /// The track analysed, `left` or `right`.
    pub track: &'static str,
    pub psd: Psd,
    pub spacing_m: f64,
    pub segment_m: f64,
    pub bands: Vec<Band>,
    /// Geometric mean over the bands of the equivalent Gd(n0) (w = 2), m³.
    pub gd_n0_m3: f64,
    pub class: IsoClass,
}

/// Bands need at least this many Welch bins to be used.
const MIN_BINS: usize = 2;

/// Shortest Welch segment accepted, samples.
const MIN_SEGMENT_SAMPLES: usize = 16;

/// Welch bins of a `seg`-sample segment at spacing `dx` in `[lo, hi)`
/// (the frequencies [`welch::welch`] uses, without the mean bin).
fn band_bins(seg: usize, dx: f64, lo: f64, hi: f64) -> usize {
    let fs = 1.0 / dx;
    // only the bins near the band (k ≈ n · seg · dx), tested exactly
    let span = seg as f64 * dx;
    let first = ((lo * span).floor() as usize).saturating_sub(1).max(1);
    let last = ((hi * span).ceil() as usize + 1).min(seg / 2);
    (first..=last)
        .map(|k| k as f64 * fs / seg as f64)
        .filter(|f| *f >= lo && *f < hi)
        .count()
}

/// Shortest segment (samples, at most `n`) with which the band `[lo, hi)`
/// gets [`MIN_BINS`] bins.
fn min_segment_for(lo: f64, hi: f64, dx: f64, n: usize) -> Option<usize> {
    (MIN_SEGMENT_SAMPLES..=n).find(|&m| band_bins(m, dx, lo, hi) >= MIN_BINS)
}

/// Whether a segment as long as the profile resolves some octave band.
fn resolves_any(n: usize, dx: f64) -> bool {
    iso8608::octave_bands()
        .iter()
        .any(|&(lo, _, hi)| band_bins(n, dx, lo, hi) >= MIN_BINS)
}

/// What segment the lowest octave band needs (or, when the profile is too
/// short for it, the lowest band the profile can resolve), in words.
fn lowest_band_needs(dx: f64, n: usize) -> String {
    let bands = iso8608::octave_bands();
    let (lo, _, hi) = bands[0];
    if let Some(m) = min_segment_for(lo, hi, dx, n) {
        return format!(
            "the lowest band ({lo:.4}–{hi:.4} cycles/m) needs a segment of at least {:.1} m",
            m as f64 * dx
        );
    }
    for &(lo2, _, hi2) in &bands[1..] {
        if let Some(m) = min_segment_for(lo2, hi2, dx, n) {
            return format!(
                "the lowest band ({lo:.4}–{hi:.4} cycles/m) needs a longer profile; the lowest this profile resolves ({lo2:.4}–{hi2:.4} cycles/m) needs a segment of at least {:.1} m",
                m as f64 * dx
            );
        }
    }
    "the profile is too short for any band".into()
}

/// Welch PSD (Hann, 50 % overlap, fs = 1/dx cycles/m) of a road profile and
/// its ISO 8608 classification over the octave bands the estimate resolves.
pub fn psd_analysis(p: &Profile, segment_m: Option<f64>) -> anyhow::Result<PsdAnalysis> {
    let n = p.heights_m.len();
    if n < 64 {
        bail!("profile has {n} samples; a PSD needs at least 64");
    }
    let dx = p.dx_m;
    let seg = match segment_m {
        Some(s) => {
            if !(s.is_finite() && s > 0.0) {
                bail!("--segment {s}: must be a positive length in m");
            }
            if s > p.length_m() + 0.5 * dx {
                bail!(
                    "--segment {s} m is longer than the profile ({:.1} m at {dx} m); give at most {:.1} m",
                    p.length_m(),
                    p.length_m()
                );
            }
            let k = (s / dx).round() as usize;
            if k < MIN_SEGMENT_SAMPLES {
                bail!(
                    "--segment {s} m is too short: {k} samples at {dx} m, a Welch segment needs at least {MIN_SEGMENT_SAMPLES} ({} m); {}",
                    MIN_SEGMENT_SAMPLES as f64 * dx,
                    lowest_band_needs(dx, n)
                );
            }
            k.min(n)
        }
        None => {
            let quarter = (n / 4).max(64);
            let mut s = 1usize << (usize::BITS - 1 - quarter.leading_zeros());
            if s > n {
                s = n;
            }
            s
        }
    };
    let psd = welch::welch(&p.heights_m, 1.0 / dx, seg, 0.5);
    let mut bands = Vec::new();
    for (lo, c, hi) in iso8608::octave_bands() {
        let idx: Vec<usize> = (1..psd.freq.len())
            .filter(|&k| psd.freq[k] >= lo && psd.freq[k] < hi)
            .collect();
        if idx.len() < MIN_BINS {
            continue;
        }
        let gd = idx.iter().map(|&k| psd.psd[k]).sum::<f64>() / idx.len() as f64;
        let unit = idx
            .iter()
            .map(|&k| (psd.freq[k] / N0_CPM).powi(-2))
            .sum::<f64>()
            / idx.len() as f64;
        bands.push(Band {
            n_lo_cpm: lo,
            n_centre_cpm: c,
            n_hi_cpm: hi,
            gd_m3: gd,
            gd_n0_m3: gd / unit,
            bins: idx.len(),
        });
    }
    if bands.is_empty() {
        if segment_m.is_some() && seg < n && resolves_any(n, dx) {
            bail!(
                "--segment {} m is too short: its {:.1} m Welch segments resolve none of the ISO 8608 octave bands 0.011–2.83 cycles/m (a band needs {MIN_BINS} frequency bins); {}",
                segment_m.unwrap_or_default(),
                seg as f64 * dx,
                lowest_band_needs(dx, n)
            );
        }
        bail!(
            "the profile ({:.1} m at {dx} m) resolves none of the ISO 8608 octave bands 0.011–2.83 cycles/m",
            p.length_m()
        );
    }
    let usable: Vec<f64> = bands
        .iter()
        .map(|b| b.gd_n0_m3)
        .filter(|g| *g > 0.0)
        .collect();
    let gd_n0 = if usable.is_empty() {
        0.0
    } else {
        (usable.iter().map(|g| g.ln()).sum::<f64>() / usable.len() as f64).exp()
    };
    Ok(PsdAnalysis {
        track: "left",
        psd,
        spacing_m: dx,
        segment_m: seg as f64 * dx,
        bands,
        gd_n0_m3: gd_n0,
        class: IsoClass::containing(gd_n0),
    })
}

impl PsdAnalysis {
    fn conventions(&self) -> String {
        format!(
            "one-sided displacement PSD Gd(n) in m³ (m² per cycle/m), spatial frequency n in cycles/m; Welch, Hann window, {:.1} m segments, 50 % overlap, mean removed; ISO 8608 class lines Gd(n0) (n/n0)^-2, n0 = 0.1 cycles/m",
            self.segment_m
        )
    }

    pub fn table(&self, file: &Path) -> String {
        let mut s = format!(
            "PSD of {} ({} track)\n{}\n\n",
            file.display(),
            self.track,
            self.conventions()
        );
        s.push_str(&format!(
            "{:>9} {:>15} {:>11}",
            "n_cpm", "band_cpm", "measured"
        ));
        for k in IsoClass::ALL {
            s.push_str(&format!(" {:>9}", format!("class {k}")));
        }
        s.push_str("  falls in\n");
        for b in &self.bands {
            s.push_str(&format!(
                "{:>9.4} {:>15} {:>11.3e}",
                b.n_centre_cpm,
                format!("{:.4}-{:.4}", b.n_lo_cpm, b.n_hi_cpm),
                b.gd_m3
            ));
            for k in IsoClass::ALL {
                let line = k.gd_n0_m3() * (b.n_centre_cpm / N0_CPM).powi(-2);
                s.push_str(&format!(" {:>9.2e}", line));
            }
            s.push_str(&format!("  {}\n", IsoClass::containing(b.gd_n0_m3)));
        }
        let (lo, hi) = self.class.limits_m3();
        s.push_str(&format!(
            "\nequivalent Gd(n0) = {:.3e} m³ (geometric mean over the bands, w = 2): class {} ({} <= Gd(n0) < {} m³)\n",
            self.gd_n0_m3,
            self.class,
            fmt_lim(lo),
            fmt_lim(hi)
        ));
        s
    }

    pub fn to_json(&self, file: &Path) -> serde_json::Value {
        let bands: Vec<serde_json::Value> = self
            .bands
            .iter()
            .map(|b| {
                let lines: serde_json::Map<String, serde_json::Value> = IsoClass::ALL
                    .iter()
                    .map(|k| {
                        (
                            k.to_string(),
                            serde_json::json!(k.gd_n0_m3() * (b.n_centre_cpm / N0_CPM).powi(-2)),
                        )
                    })
                    .collect();
                serde_json::json!({
                    "n_lo_cpm": b.n_lo_cpm, "n_centre_cpm": b.n_centre_cpm, "n_hi_cpm": b.n_hi_cpm,
                    "gd_m3": b.gd_m3, "gd_n0_m3": b.gd_n0_m3, "bins": b.bins,
                    "class": IsoClass::containing(b.gd_n0_m3).to_string(),
                    "class_lines_m3": lines,
                })
            })
            .collect();
        serde_json::json!({
            "file": file.display().to_string(),
            "track": self.track,
            "conventions": self.conventions(),
            "spacing_m": self.spacing_m,
            "segment_m": self.segment_m,
            "gd_n0_m3": self.gd_n0_m3,
            "class": self.class.to_string(),
            "bands": bands,
            "n_cpm": self.psd.freq,
            "psd_m3": self.psd.psd,
        })
    }
}

fn fmt_lim(v: f64) -> String {
    if v.is_infinite() {
        "inf".into()
    } else if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.3e}")
    }
}
