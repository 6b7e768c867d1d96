//! The preset's numeric parameters as a flat list grouped by table (the
//! parameter tree), read from the file's text so keys and order match it.

use toml_edit::{DocumentMut, Item};

/// One numeric leaf of the preset file.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Dotted key path, as `--set` takes it: `vehicle.dampers.cabin.coefficient_nspm`.
    pub key: String,
    /// The table it sits in (`vehicle.dampers.cabin`), shown as a tree node.
    pub group: String,
    /// The leaf name (`coefficient_nspm`).
    pub leaf: String,
    /// The value in the file.
    pub file_value: f64,
    /// TOML integer in the file (seed, counts): edits stay integers.
    pub is_int: bool,
    /// Written as an integer in the file (`mass_kg = 650`): a whole edit is
    /// saved as one too, so the file's style does not change.
    pub written_int: bool,
    pub unit: &'static str,
    /// The typical size of the file's values in this unit (the median of
    /// their magnitudes, zeros left out): what a step from 0 is a share of.
    pub typical_size: Option<f64>,
}

impl Param {
    /// `value` stepped by `fraction` (0.01 fine, 0.1 coarse) of itself,
    /// rounded to 4 significant digits so repeated steps give readable
    /// numbers. From 0, a share of itself would stay 0 (or crawl 0 → 0.01
    /// → 0.011): the step is that share of the file's typical value in the
    /// same unit instead (a tyre's damping of 0 N s/m steps by 1 % of the
    /// dampers' coefficients), or of 1 when the file has none.
    pub fn step(&self, value: f64, fraction: f64) -> f64 {
        if self.is_int {
            let delta = (value.abs() * fraction.abs()).round().max(1.0);
            return value + delta * fraction.signum();
        }
        let base = if value == 0.0 {
            self.typical_size.unwrap_or(1.0)
        } else {
            value.abs()
        };
        round_sig(value + base * fraction, 4)
    }

    /// The value with the parameter's unit, as the TUI shows numbers: `19090 kg`.
    pub fn show(&self, value: f64) -> String {
        let v = display_value(value);
        if self.unit.is_empty() {
            v
        } else {
            format!("{v} {}", self.unit)
        }
    }
}

/// Tables whose numbers are worth tuning live; `preset` and `load_cases` are not.
const ROOTS: &[&str] = &["vehicle", "run", "road"];

/// Collect the numeric parameters of a preset text in file order.
pub fn collect(text: &str) -> Result<Vec<Param>, String> {
    let doc: DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| e.message().to_string())?;
    let mut out = Vec::new();
    for root in ROOTS {
        if let Some(item) = doc.get(root) {
            walk(item, root, &mut out);
        }
    }
    let typical: Vec<Option<f64>> = out.iter().map(|p| typical_size(&out, p.unit)).collect();
    for (p, t) in out.iter_mut().zip(typical) {
        p.typical_size = t;
    }
    Ok(out)
}

/// The median magnitude of the non-zero values in `unit`, if any.
fn typical_size(params: &[Param], unit: &str) -> Option<f64> {
    let mut sizes: Vec<f64> = params
        .iter()
        .filter(|p| p.unit == unit && p.file_value != 0.0)
        .map(|p| p.file_value.abs())
        .collect();
    sizes.sort_by(f64::total_cmp);
    sizes.get(sizes.len() / 2).copied()
}

fn walk(item: &Item, path: &str, out: &mut Vec<Param>) {
    if let Some(table) = item.as_table_like() {
        // Values of this table first, then sub-tables, so a group's leaves stay together.
        let mut subs = Vec::new();
        for (k, v) in table.iter() {
            let key = format!("{path}.{k}");
            if v.is_table_like() {
                subs.push((key, v));
                continue;
            }
            let unit = unit_for(k);
            // A physical quantity written as `650` is still continuous; only
            // unit-less integers (seeds, counts) are stepped as integers.
            let number = v
                .as_integer()
                .map(|i| (i as f64, unit.is_empty()))
                .or_else(|| v.as_float().map(|f| (f, false)));
            if let Some((value, is_int)) = number {
                out.push(Param {
                    key,
                    group: path.to_string(),
                    leaf: k.to_string(),
                    file_value: value,
                    is_int,
                    written_int: v.as_integer().is_some(),
                    unit,
                    typical_size: None, // set once every value is known
                });
            }
        }
        for (key, v) in subs {
            walk(v, &key, out);
        }
    }
}

/// Key suffixes and the units they stand for (the presets' naming convention).
const SUFFIXES: &[(&str, &str)] = &[
    ("_kgm2", "kg m²"),
    ("_kg", "kg"),
    ("_nspm", "N s/m"),
    ("_npm", "N/m"),
    ("_nm", "N m"),
    ("_n", "N"),
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_kmh", "km/h"),
    ("_hz", "Hz"),
    ("_rad", "rad"),
    ("_deg", "°"),
    ("_m3", "m³"),
    ("_m", "m"),
    ("_s", "s"),
    ("_w", "W"),
    ("_j", "J"),
    ("_pa", "Pa"),
];

/// The unit from the key's suffix.
pub fn unit_for(key: &str) -> &'static str {
    SUFFIXES
        .iter()
        .find(|(s, _)| key.ends_with(s))
        .map(|(_, u)| *u)
        .unwrap_or("")
}

/// The key without its unit suffix, for display next to the unit
/// (`coefficient_nspm` → `coefficient`); unchanged if it has none.
pub fn strip_unit_suffix(key: &str) -> &str {
    SUFFIXES
        .iter()
        .find_map(|(s, _)| key.strip_suffix(s))
        .filter(|k| !k.is_empty())
        .unwrap_or(key)
}

pub fn round_sig(v: f64, digits: i32) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(digits - 1 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// An edit of `p` as TOML text: an integer where the parameter is one, or
/// where the file writes it as one and the value is whole.
pub fn edit_value(p: &Param, v: f64) -> String {
    let whole = v.fract() == 0.0 && v.abs() < 1e15;
    format_value(v, p.is_int || (p.written_int && whole))
}

/// A value as TOML text for `--set` and for saving.
pub fn format_value(v: f64, is_int: bool) -> String {
    if is_int {
        format!("{}", v.round() as i64)
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        // Keep floats floats (`7500.0`) so the file's type does not change.
        format!("{v:.1}")
    } else {
        // Shortest round trip; large and small ones with an exponent
        // (`1e30`, which TOML reads as a float: `{v}` would write 31 digits,
        // an integer too large for TOML).
        format!("{v:?}")
    }
}

/// A value as the edit box starts with it: exact (the shortest text that
/// reads back as the same number), not rounded for display.
pub fn edit_text(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A typed value: a number, with `_` allowed between digits as in TOML
/// (`3_000`).
pub fn parse_typed(text: &str) -> Option<f64> {
    let t = text.trim().replace('_', "");
    t.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// A value for display: compact, at most ~8 characters.
pub fn display_value(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e7).contains(&a) {
        format!("{v:.3e}")
    } else if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{:.6}", round_sig(v, 5));
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// From 0, a step is a share of the file's typical value in the unit
    /// (the median of its non-zero ones), or of 1 if it has none.
    #[test]
    fn steps_from_zero_use_the_typical_value_of_the_unit() {
        let text = "[vehicle.dampers.a]\ncoefficient_nspm = 2000\n\
                    [vehicle.dampers.b]\ncoefficient_nspm = 3000\n\
                    [vehicle.dampers.c]\ncoefficient_nspm = 100000\n\
                    [vehicle.tyres.t]\ndamping_nspm = 0\nshift_s = 0.0\n";
        let list = collect(text).unwrap();
        let p = |key: &str| list.iter().find(|p| p.leaf == key).unwrap().clone();
        let damping = p("damping_nspm");
        assert_eq!(damping.typical_size, Some(3000.0));
        assert_eq!(damping.step(0.0, 0.01), 30.0);
        assert_eq!(damping.step(0.0, -0.1), -300.0);
        // Away from 0 a step is a share of the value itself.
        assert_eq!(damping.step(30.0, 0.01), 30.3);
        let shift = p("shift_s");
        assert_eq!(shift.typical_size, None);
        assert_eq!(shift.step(0.0, 0.01), 0.01);
    }
}
