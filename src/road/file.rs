//! Measured profiles from delimited text files.
//!
//! Format:
//! - one row per point: distance, height, and optionally the right track's
//!   height; fields separated by commas, tabs, semicolons or runs of
//!   whitespace (the separator is detected from the first non-comment line and
//!   then used for the whole file);
//! - blank lines and lines starting with `#` are ignored; a UTF-8 BOM is
//!   ignored;
//! - an optional header: the first non-comment line is a header when none of
//!   its fields is a number. Named columns map by name (`distance_m`,
//!   `distance`, `x`, `x_m`, `s_m`; `height_m`, `height`, `height_left_m`,
//!   `left`, `z`, `z_m`, …; `height_right_m`, `right`, `z_right`, …, also with
//!   `_mm`); unknown names fall back to the order distance, height, right;
//! - at most three columns (a fourth field is an error), and a right-track
//!   column needs a left one (a header naming only `height_right_m` is an
//!   error, not a left track);
//! - a unit in a column's name, as a suffix or in brackets (`distance_km`,
//!   `Height [mm]`): the distance in m unless its column names another unit
//!   of length (km, mm, ft, …: converted), strictly increasing; heights in m
//!   or mm ([`HeightUnit`], declared in the preset; a header whose height
//!   column names m or mm declares it too, a contradiction is an error, and
//!   a height column in another unit (cm, in, …) is an error);
//! - irregular spacing is resampled linearly at the smallest spacing in the
//!   file; a regular file (spacings equal within 1e-6 relative) is kept as is;
//! - distances are kept as in the file (`Profile::x0_m` = first distance).
//!
//! Every problem is a [`RoadError::File`] with the 1-based line and column
//! (in characters) of the offending field.

use std::path::Path;

use super::Profile;
use super::spec::RoadError;

/// Unit of the height columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeightUnit {
    M,
    Mm,
}

impl HeightUnit {
    pub fn from_name(s: &str) -> Option<HeightUnit> {
        match s.trim() {
            "m" => Some(HeightUnit::M),
            "mm" => Some(HeightUnit::Mm),
            _ => None,
        }
    }

    pub fn to_m(self) -> f64 {
        match self {
            HeightUnit::M => 1.0,
            HeightUnit::Mm => 1e-3,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            HeightUnit::M => "m",
            HeightUnit::Mm => "mm",
        }
    }
}

/// A measured road: left track and, when the file has a third column, right.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    pub left: Profile,
    pub right: Option<Profile>,
}

/// Read a `distance_m,height_m` file with heights in m (header optional).
pub fn read_profile(path: &Path) -> Result<Profile, RoadError> {
    Ok(read_tracks(path, Some(HeightUnit::M))?.left)
}

/// Read a file; `height_unit` None = from the header's column names, else m.
pub fn read_tracks(path: &Path, height_unit: Option<HeightUnit>) -> Result<Measured, RoadError> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| RoadError::Io {
        path: shown.clone(),
        error: e,
    })?;
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
            let col = String::from_utf8_lossy(upto)
                .rsplit('\n')
                .next()
                .map(|l| l.chars().count())
                .unwrap_or(0)
                + 1;
            return Err(RoadError::File {
                path: shown,
                line,
                column: col,
                message: "file is not valid UTF-8 text".into(),
            });
        }
    };
    parse_tracks(&text, &shown, height_unit)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Sep {
    Char(char),
    Whitespace,
}

/// Fields of a line with their 1-based character columns.
fn split(line: &str, sep: Sep) -> Vec<(&str, usize)> {
    let col_of = |byte: usize| line[..byte].chars().count() + 1;
    let mut out = Vec::new();
    match sep {
        Sep::Whitespace => {
            let mut start: Option<usize> = None;
            for (i, c) in line.char_indices() {
                if c.is_whitespace() {
                    if let Some(s) = start.take() {
                        out.push((&line[s..i], col_of(s)));
                    }
                } else if start.is_none() {
                    start = Some(i);
                }
            }
            if let Some(s) = start {
                out.push((&line[s..], col_of(s)));
            }
        }
        Sep::Char(ch) => {
            let mut s = 0;
            for piece in line.split(ch) {
                let lead = piece.len() - piece.trim_start().len();
                let trimmed = piece.trim();
                out.push((trimmed, col_of(s + lead)));
                s += piece.len() + ch.len_utf8();
            }
            // a trailing separator gives no field
            if out.len() > 1 && out.last().is_some_and(|f| f.0.is_empty()) {
                out.pop();
            }
        }
    }
    out
}

fn detect_sep(line: &str) -> Sep {
    if line.contains('\t') {
        Sep::Char('\t')
    } else if line.contains(',') {
        Sep::Char(',')
    } else if line.contains(';') {
        Sep::Char(';')
    } else {
        Sep::Whitespace
    }
}

const DIST_NAMES: &[&str] = &[
    "distance_m",
    "distance",
    "dist",
    "dist_m",
    "x",
    "x_m",
    "s",
    "s_m",
    "station",
    "station_m",
    "chainage",
    "chainage_m",
];
const LEFT_NAMES: &[&str] = &[
    "height_m",
    "height",
    "height_mm",
    "height_left_m",
    "height_left_mm",
    "height_left",
    "left",
    "left_m",
    "left_mm",
    "z",
    "z_m",
    "z_mm",
    "z_left",
    "z_left_m",
    "z_left_mm",
    "h",
    "h_m",
    "h_mm",
    "elevation",
    "elevation_m",
    "elevation_mm",
];
const RIGHT_NAMES: &[&str] = &[
    "height_right_m",
    "height_right_mm",
    "height_right",
    "right",
    "right_m",
    "right_mm",
    "z_right",
    "z_right_m",
    "z_right_mm",
    "h_right",
    "h_right_m",
    "h_right_mm",
];

/// Units of length a column's name may end in, with their size in m.
const LENGTH_UNITS: &[(&str, f64)] = &[
    ("m", 1.0),
    ("mm", 1e-3),
    ("cm", 1e-2),
    ("km", 1e3),
    ("um", 1e-6),
    ("in", 0.0254),
    ("ft", 0.3048),
    ("yd", 0.9144),
    ("mi", 1609.344),
];

/// Units of time a column's name may end in: a profile is read by
/// distance, and a time column would be read as metres.
const TIME_UNITS: &[&str] = &["s", "ms", "min", "h", "sec", "second", "seconds"];

/// Written-out names of the units of [`LENGTH_UNITS`].
const UNIT_WORDS: &[(&str, &str)] = &[
    ("meter", "m"),
    ("meters", "m"),
    ("metre", "m"),
    ("metres", "m"),
    ("millimeter", "mm"),
    ("millimeters", "mm"),
    ("millimetre", "mm"),
    ("millimetres", "mm"),
    ("centimeter", "cm"),
    ("centimeters", "cm"),
    ("centimetre", "cm"),
    ("centimetres", "cm"),
    ("kilometer", "km"),
    ("kilometers", "km"),
    ("kilometre", "km"),
    ("kilometres", "km"),
    ("µm", "um"),
    ("μm", "um"),
    ("micron", "um"),
    ("microns", "um"),
    ("inch", "in"),
    ("inches", "in"),
    ("foot", "ft"),
    ("feet", "ft"),
    ("yard", "yd"),
    ("yards", "yd"),
    ("mile", "mi"),
    ("miles", "mi"),
];

/// A header field as the name lists spell it: lower case, and a unit in
/// brackets written as a suffix (`Height [mm]`, `height (Millimetre)` →
/// `height_mm`); a bracketed unit roadrig does not know is an error (it
/// would be read as metres).
fn column_name(field: &str) -> Result<String, String> {
    let name = field
        .trim()
        .trim_matches(|c| c == '"' || c == '\'')
        .trim()
        .to_lowercase();
    let short = |unit: &str| -> String {
        UNIT_WORDS
            .iter()
            .find(|(word, _)| *word == unit)
            .map_or(unit, |(_, short)| short)
            .to_string()
    };
    // `base [unit]`, `base (unit)` or `base/unit` (quantity/unit).
    let split = [('[', ']'), ('(', ')')]
        .into_iter()
        .find_map(|(open, close)| name.strip_suffix(close)?.rsplit_once(open))
        .or_else(|| name.rsplit_once('/'));
    if let Some((base, unit)) = split {
        let base = base.trim().replace(' ', "_");
        let unit = short(unit.trim());
        if is_unit(&unit) {
            return Ok(format!("{base}_{unit}"));
        }
        // Not a unit but a part of the name: `Height (left)`.
        let joined = format!("{base}_{unit}");
        if [DIST_NAMES, LEFT_NAMES, RIGHT_NAMES]
            .iter()
            .any(|list| list.contains(&joined.as_str()))
        {
            return Ok(joined);
        }
        return Err(format!(
            "column `{}`: `{unit}` is not a unit roadrig reads (distances in m, km, cm, mm, ft, …; heights in m or mm)",
            field.trim()
        ));
    }
    let name = name.replace(' ', "_");
    // A unit written out as the last part: `height_millimetre`.
    Ok(match name.rsplit_once('_') {
        Some((base, last)) if UNIT_WORDS.iter().any(|(w, _)| *w == last) => {
            format!("{base}_{}", short(last))
        }
        _ => name,
    })
}

/// The unit of time a column's name ends in, if any.
fn time_unit(name: &str) -> Option<&str> {
    let (_, unit) = name.rsplit_once('_')?;
    TIME_UNITS.contains(&unit).then_some(unit)
}

/// `name` without a unit suffix (`distance_km` → `distance`).
fn without_unit(name: &str) -> &str {
    match name.rsplit_once('_') {
        Some((base, unit)) if is_unit(unit) => base,
        _ => name,
    }
}

/// Whether `u` is a unit of length or of time a column's name may end in.
fn is_unit(u: &str) -> bool {
    LENGTH_UNITS.iter().any(|(l, _)| *l == u) || TIME_UNITS.contains(&u)
}

/// The unit of length a column's name ends in (`distance_km` → `km`).
fn length_unit(name: &str) -> Option<(&'static str, f64)> {
    let (_, unit) = name.rsplit_once('_')?;
    LENGTH_UNITS.iter().copied().find(|(u, _)| *u == unit)
}

/// The height unit a height column's name declares: m or mm, or an error
/// for another unit of length (heights in cm or inches are not read).
fn height_unit_of(name: &str, shown: &str) -> Result<Option<HeightUnit>, String> {
    match length_unit(name) {
        None => Ok(None),
        Some((u, _)) => HeightUnit::from_name(u).map(Some).ok_or_else(|| {
            format!(
                "column `{shown}` gives heights in {u}; roadrig reads heights in m or mm (convert the column, or give it in m or mm)"
            )
        }),
    }
}

/// The size in m of the distance column's unit: m when its name gives
/// none, else the unit it names (`distance_km`, `chainage [ft]`); a time
/// (`time_s`) is an error: a profile is read by distance.
fn distance_scale(name: &str, shown: &str) -> Result<f64, String> {
    if let Some(unit) = time_unit(name) {
        return Err(format!(
            "column `{shown}` is a time in {unit}: a profile is read by distance (distance_m, height_m[, height_right_m])"
        ));
    }
    Ok(length_unit(name).map_or(1.0, |(_, size)| size))
}

/// A file has at most this many columns: distance, left height, right height.
const MAX_COLUMNS: usize = 3;

fn too_many(found: usize) -> String {
    format!(
        "too many columns: found {found}; at most {MAX_COLUMNS} are read (distance, left height, right height)"
    )
}

/// Parse the text of a profile file (`shown_path` is used in messages).
pub fn parse_tracks(
    text: &str,
    shown_path: &str,
    height_unit: Option<HeightUnit>,
) -> Result<Measured, RoadError> {
    let err = |line: usize, column: usize, message: String| RoadError::File {
        path: shown_path.to_string(),
        line,
        column,
        message,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);

    let mut sep: Option<Sep> = None;
    // column indices (0-based) of distance, left height, right height
    let mut cols: Option<(usize, usize, Option<usize>)> = None;
    // number of columns (and what set it: the header or the first data row)
    let mut width: Option<(usize, &str)> = None;
    let mut unit = height_unit;
    // The distance column's unit (its size in m), from the header.
    let (mut dist_scale, mut dist_unit) = (1.0, "m");
    let mut xs: Vec<f64> = Vec::new();
    let mut hl: Vec<f64> = Vec::new();
    let mut hr: Vec<f64> = Vec::new();
    let mut last_line = 0;
    let mut seen_first = false;

    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        last_line = line_no;
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let sp = *sep.get_or_insert_with(|| detect_sep(line));
        let fields = split(line, sp);
        if !seen_first {
            seen_first = true;
            let is_header = fields.iter().all(|(f, _)| f.parse::<f64>().is_err());
            if is_header {
                // Whitespace-separated, `Height [mm]` (or `Height [ mm ]`)
                // is several fields: the unit joins its name.
                let mut fields: Vec<(String, usize)> =
                    fields.iter().map(|(f, c)| (f.to_string(), *c)).collect();
                if sp == Sep::Whitespace {
                    let unclosed =
                        |f: &str| f.matches(['[', '(']).count() > f.matches([']', ')']).count();
                    let mut joined: Vec<(String, usize)> = Vec::new();
                    for (f, c) in fields {
                        match joined.last_mut() {
                            Some((prev, _))
                                if f.starts_with('[') || f.starts_with('(') || unclosed(prev) =>
                            {
                                prev.push(' ');
                                prev.push_str(&f);
                            }
                            _ => joined.push((f, c)),
                        }
                    }
                    fields = joined;
                }
                let mut names: Vec<String> = Vec::with_capacity(fields.len());
                for (f, c) in &fields {
                    names.push(column_name(f).map_err(|m| err(line_no, *c, m))?);
                }
                // By name, whatever the unit (`distance_km` is a distance).
                let find = |list: &[&str]| {
                    names
                        .iter()
                        .position(|n| list.iter().any(|l| without_unit(l) == without_unit(n)))
                };
                let d = find(DIST_NAMES);
                let l = find(LEFT_NAMES);
                let r = find(RIGHT_NAMES);
                let (d, l, r) = match (d, l) {
                    (Some(d), Some(l)) => (d, l, r),
                    _ => (0, 1, if names.len() >= 3 { r.or(Some(2)) } else { r }),
                };
                if names.len() < 2 {
                    return Err(err(
                        line_no,
                        line.chars().count() + 1,
                        "header has fewer than two columns (expected distance_m, height_m[, height_right_m])".into(),
                    ));
                }
                if let Some((_, c)) = fields.get(MAX_COLUMNS) {
                    return Err(err(line_no, *c, too_many(fields.len())));
                }
                // a right-track column must not stand in for the left track
                // (or the distance)
                if let Some(ri) = r
                    && (ri == l || ri == d)
                {
                    let what = if ri == l {
                        "the left height: a right track needs a left one (give distance_m, height_m, height_right_m)"
                    } else {
                        "the distance (expected distance_m, height_m[, height_right_m])"
                    };
                    return Err(err(
                        line_no,
                        fields[ri].1,
                        format!(
                            "column `{}` names a right-track height but would be read as {what}",
                            fields[ri].0.trim()
                        ),
                    ));
                }
                // units declared by the header's columns
                if let Some(name) = names.get(d) {
                    dist_scale = distance_scale(name, fields[d].0.trim())
                        .map_err(|m| err(line_no, fields[d].1, m))?;
                    dist_unit = length_unit(name).map_or("m", |(u, _)| u);
                }
                for idx in [Some(l), r].into_iter().flatten() {
                    if let Some(unit) = names.get(idx).and_then(|n| time_unit(n)) {
                        return Err(err(
                            line_no,
                            fields[idx].1,
                            format!(
                                "column `{}` is a time in {unit}: a profile gives heights by distance (distance_m, height_m[, height_right_m])",
                                fields[idx].0.trim()
                            ),
                        ));
                    }
                    let declared = names
                        .get(idx)
                        .map(|name| height_unit_of(name, fields[idx].0.trim()))
                        .transpose()
                        .map_err(|m| err(line_no, fields[idx].1, m))?
                        .flatten();
                    if let Some(u) = declared {
                        let name = fields[idx].0.trim();
                        match unit {
                            None => unit = Some(u),
                            Some(have) if have != u => {
                                return Err(err(
                                    line_no,
                                    fields[idx].1,
                                    format!(
                                        "column `{name}` is in {} but the height unit is declared as {}",
                                        u.name(),
                                        have.name()
                                    ),
                                ));
                            }
                            _ => {}
                        }
                    }
                }
                cols = Some((d, l, r));
                width = Some((names.len(), "the header"));
                continue;
            }
        }
        if let Some((_, c)) = fields.get(MAX_COLUMNS) {
            return Err(err(line_no, *c, too_many(fields.len())));
        }
        let (cd, cl, cr) =
            *cols.get_or_insert((0, 1, if fields.len() >= 3 { Some(2) } else { None }));
        let (w, by) = *width.get_or_insert((fields.len(), "the first row"));
        if let Some((_, c)) = fields.get(w) {
            return Err(err(
                line_no,
                *c,
                format!(
                    "extra field: found {} fields but {by} has {w} columns",
                    fields.len()
                ),
            ));
        }
        let need = 1 + cd.max(cl).max(cr.unwrap_or(0));
        if fields.len() < need {
            let what = if cr.is_some() {
                "distance, height and right height"
            } else {
                "distance and height"
            };
            return Err(err(
                line_no,
                line.trim_end().chars().count() + 1,
                format!(
                    "too few columns: found {}, expected {need} ({what})",
                    fields.len()
                ),
            ));
        }
        let num = |k: usize| -> Result<f64, RoadError> {
            let (f, c) = fields[k];
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(v) => Err(err(
                    line_no,
                    c,
                    format!("`{f}` is not a finite number ({v})"),
                )),
                Err(_) if f.is_empty() => Err(err(
                    line_no,
                    c,
                    "empty field where a number was expected".into(),
                )),
                Err(_) => Err(err(line_no, c, format!("`{f}` is not a number"))),
            }
        };
        let x = num(cd)?;
        let h = num(cl)?;
        let r = match cr {
            Some(k) => Some(num(k)?),
            None => None,
        };
        if let Some(&prev) = xs.last()
            && x <= prev
        {
            return Err(err(
                line_no,
                fields[cd].1,
                format!(
                    "distance {x} {dist_unit} does not increase (previous row: {prev} {dist_unit})"
                ),
            ));
        }
        xs.push(x);
        hl.push(h);
        if let Some(r) = r {
            hr.push(r);
        }
    }
    if xs.is_empty() {
        return Err(err(
            last_line.max(1),
            1,
            "no data rows (expected distance, height per line)".into(),
        ));
    }
    if xs.len() < 2 {
        return Err(err(
            last_line.max(1),
            1,
            "only one data row: a profile needs at least two".into(),
        ));
    }
    if dist_scale != 1.0 {
        for x in &mut xs {
            *x *= dist_scale;
        }
    }
    let scale = unit.unwrap_or(HeightUnit::M).to_m();
    let mk = |h: &[f64]| -> Result<Profile, RoadError> {
        let h: Vec<f64> = h.iter().map(|v| v * scale).collect();
        resample_to_grid(&xs, &h).map_err(|m| err(1, 1, m))
    };
    let left = mk(&hl)?;
    let right = if hr.len() == xs.len() {
        Some(mk(&hr)?)
    } else {
        None
    };
    Ok(Measured { left, right })
}

/// Evenly spaced profile from increasing `xs`: as is when the spacing is
/// regular, else linear interpolation at the smallest spacing.
pub fn resample_to_grid(xs: &[f64], hs: &[f64]) -> Result<Profile, String> {
    let n_in = xs.len();
    let span = xs[n_in - 1] - xs[0];
    let mean = span / (n_in - 1) as f64;
    let (dmin, dmax) = xs
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold((f64::INFINITY, 0.0f64), |(a, b), d| (a.min(d), b.max(d)));
    if dmax - dmin <= 1e-6 * mean {
        return Ok(Profile::new(xs[0], mean, hs.to_vec()));
    }
    let n_f = (span / dmin).floor() + 1.0;
    if n_f > super::iso8608::MAX_SAMPLES as f64 {
        return Err(format!(
            "irregular spacing: resampling {span} m at the smallest spacing {dmin} m would need {n_f:.0} samples"
        ));
    }
    let n = n_f as usize;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for i in 0..n {
        let x = xs[0] + i as f64 * dmin;
        while j + 2 < n_in && xs[j + 1] < x {
            j += 1;
        }
        let t = ((x - xs[j]) / (xs[j + 1] - xs[j])).clamp(0.0, 1.0);
        out.push(hs[j] + t * (hs[j + 1] - hs[j]));
    }
    Ok(Profile::new(xs[0], dmin, out))
}

/// Decimal places of `x` in its shortest round-tripping form (`0.05` → 2).
fn decimals(x: f64) -> usize {
    let s = format!("{x}");
    s.split_once('.').map(|(_, f)| f.len()).unwrap_or(0)
}

/// Distance of sample `i` of `p` as written by [`write_csv`]: `x0 + i·dx`
/// with as many decimals as `x0` and `dx` have (at most 12), so without the
/// float noise of the product (`0.3`, not `0.30000000000000004`).
pub fn distance_text(p: &Profile, i: usize) -> String {
    let d = decimals(p.dx_m).max(decimals(p.x0_m)).min(12);
    format!("{:.d$}", p.x_at(i))
}

/// Write `distance_m,height_m[,height_right_m]` CSV (heights in m; distances
/// by [`distance_text`]).
pub fn write_csv(
    w: &mut dyn std::io::Write,
    left: &Profile,
    right: Option<&Profile>,
) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::BufWriter::new(w);
    match right {
        Some(_) => writeln!(out, "distance_m,height_m,height_right_m")?,
        None => writeln!(out, "distance_m,height_m")?,
    }
    for (i, h) in left.heights_m.iter().enumerate() {
        let x = distance_text(left, i);
        match right {
            Some(r) => writeln!(
                out,
                "{x},{h:e},{:e}",
                r.heights_m.get(i).copied().unwrap_or(0.0)
            )?,
            None => writeln!(out, "{x},{h:e}")?,
        }
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pos(r: Result<Measured, RoadError>) -> (usize, usize, String) {
        match r {
            Err(RoadError::File {
                line,
                column,
                message,
                ..
            }) => (line, column, message),
            other => panic!("expected a file error, got {other:?}"),
        }
    }

    #[test]
    fn separators_header_units() {
        let m = parse_tracks("distance_m;height_mm\n0;1\n0.5;2\n1.0;3\n", "t", None).unwrap();
        assert_eq!(m.left.dx_m, 0.5);
        assert!((m.left.heights_m[2] - 0.003).abs() < 1e-15);
        let m = parse_tracks(
            "# comment\n0 0.0 0.1\n  1   0.5   0.2\n2 1.0 0.3\n",
            "t",
            None,
        )
        .unwrap();
        assert_eq!(m.right.as_ref().unwrap().heights_m, vec![0.1, 0.2, 0.3]);
        let m = parse_tracks(
            "height_right_m,distance_m,height_m\n9,0,1\n8,1,2\n",
            "t",
            None,
        )
        .unwrap();
        assert_eq!(m.left.heights_m, vec![1.0, 2.0]);
        assert_eq!(m.right.unwrap().heights_m, vec![9.0, 8.0]);
        assert!(parse_tracks("x\theight_mm\n0\t1\n1\t2\n", "t", Some(HeightUnit::M)).is_err());
    }

    #[test]
    fn header_units_of_distance_and_height() {
        // Distances in km, in feet, and units written in brackets.
        let m = parse_tracks("distance_km,height_m\n0,0\n0.001,1\n0.002,2\n", "t", None).unwrap();
        assert!((m.left.dx_m - 1.0).abs() < 1e-12, "{}", m.left.dx_m);
        assert!((m.left.length_m() - 2.0).abs() < 1e-12);
        let m = parse_tracks("x_ft,z_mm\n0,0\n1,10\n", "t", None).unwrap();
        assert!((m.left.dx_m - 0.3048).abs() < 1e-15);
        assert!((m.left.heights_m[1] - 0.010).abs() < 1e-15);
        let m = parse_tracks("Distance [km]; Height (mm)\n0;0\n0.5;4\n", "t", None).unwrap();
        assert_eq!(m.left.dx_m, 500.0);
        assert!((m.left.heights_m[1] - 0.004).abs() < 1e-15);
        // Heights in a unit roadrig does not read are an error at the column.
        let (l, c, msg) = pos(parse_tracks("distance_m,height_cm\n0,0\n1,1\n", "t", None));
        assert_eq!((l, c), (1, 12));
        assert!(
            msg.contains("column `height_cm` gives heights in cm"),
            "{msg}"
        );
        // Columns found by name whatever their unit; units written out and
        // whitespace-separated headers.
        let m = parse_tracks("height_mm,distance_km\n5,0\n6,0.001\n", "t", None).unwrap();
        assert_eq!((m.left.dx_m, m.left.heights_m[1]), (1.0, 0.006));
        let m = parse_tracks(
            "Distance (Meter),Height (Millimetre)\n0,0\n2,7\n",
            "t",
            None,
        )
        .unwrap();
        assert_eq!((m.left.dx_m, m.left.heights_m[1]), (2.0, 0.007));
        let m = parse_tracks("Distance [km]  Height [mm]\n0 0\n0.5 4\n", "t", None).unwrap();
        assert_eq!((m.left.dx_m, m.left.heights_m[1]), (500.0, 0.004));
        // A unit roadrig does not know, or a time, is an error at its column.
        let (l, c, msg) = pos(parse_tracks(
            "distance [m],height [furlong]\n0,0\n1,1\n",
            "t",
            None,
        ));
        assert_eq!((l, c), (1, 14));
        assert!(
            msg.contains("`furlong` is not a unit roadrig reads"),
            "{msg}"
        );
        let (_, c, msg) = pos(parse_tracks("time_s,height_m\n0,0\n1,1\n", "t", None));
        assert_eq!(c, 1);
        assert!(msg.contains("column `time_s` is a time in s"), "{msg}");
        // Messages quote the column as the file writes it.
        let (_, c, msg) = pos(parse_tracks("distance_m,Time (s)\n0,0\n1,1\n", "t", None));
        assert_eq!(c, 12);
        assert!(msg.contains("column `Time (s)` is a time in s"), "{msg}");
        let (_, _, msg) = pos(parse_tracks(
            "Distance [m],Height (cm)\n0,0\n1,1\n",
            "t",
            None,
        ));
        assert!(
            msg.contains("column `Height (cm)` gives heights in cm"),
            "{msg}"
        );
        // Units written out as a suffix; a side in brackets is a name.
        let m = parse_tracks("distance_feet,height_millimetres\n0,0\n1,10\n", "t", None).unwrap();
        assert!((m.left.dx_m - 0.3048).abs() < 1e-15 && (m.left.heights_m[1] - 0.01).abs() < 1e-15);
        let m = parse_tracks(
            "Distance,Height (left),Height (right)\n0,1,2\n1,3,4\n",
            "t",
            None,
        )
        .unwrap();
        assert_eq!(m.left.heights_m, vec![1.0, 3.0]);
        assert_eq!(m.right.unwrap().heights_m, vec![2.0, 4.0]);
        // quantity/unit, single quotes, and spaces inside a whitespace
        // header's brackets.
        let m = parse_tracks("x/km,Height/mm\n0,0\n0.5,4\n", "t", None).unwrap();
        assert_eq!((m.left.dx_m, m.left.heights_m[1]), (500.0, 0.004));
        let m = parse_tracks("'distance_km';'height_mm'\n0;0\n0.5;4\n", "t", None).unwrap();
        assert_eq!((m.left.dx_m, m.left.heights_m[1]), (500.0, 0.004));
        let m = parse_tracks("Distance [ km ]  Height ( mm )\n0 0\n0.5 4\n", "t", None).unwrap();
        assert_eq!((m.left.dx_m, m.left.heights_m[1]), (500.0, 0.004));
        let (_, c, msg) = pos(parse_tracks("x/m,height/ins\n0,0\n1,1\n", "t", None));
        assert_eq!(c, 5);
        assert!(msg.contains("`ins` is not a unit roadrig reads"), "{msg}");
        let (_, c, msg) = pos(parse_tracks("x/m,height/cm\n0,0\n1,1\n", "t", None));
        assert_eq!(c, 5);
        assert!(msg.contains("gives heights in cm"), "{msg}");
        // A decreasing distance is quoted in the file's unit.
        let (l, _, msg) = pos(parse_tracks(
            "distance_km,height_m\n0,0\n0.2,0\n0.1,0\n",
            "t",
            None,
        ));
        assert_eq!(l, 4);
        assert!(msg.contains("distance 0.1 km does not increase"), "{msg}");
    }

    #[test]
    fn irregular_is_resampled() {
        let m = parse_tracks("0,0\n0.5,1\n1.5,3\n", "t", None).unwrap();
        assert_eq!(m.left.dx_m, 0.5);
        assert_eq!(m.left.heights_m, vec![0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn error_positions() {
        let (l, c, _) = pos(parse_tracks("0,0\n1, abc\n", "t", None));
        assert_eq!((l, c), (2, 4));
        let (l, c, _) = pos(parse_tracks("0\t0\n1\tNaN\n", "t", None));
        assert_eq!((l, c), (2, 3));
        let (l, c, _) = pos(parse_tracks("0 0\n2 1\n1 2\n", "t", None));
        assert_eq!((l, c), (3, 1));
        let (l, c, _) = pos(parse_tracks("0,0\n1\n", "t", None));
        assert_eq!((l, c), (2, 2));
        let (l, _, m) = pos(parse_tracks("", "t", None));
        assert_eq!(l, 1);
        assert!(m.contains("no data"));
    }
}
