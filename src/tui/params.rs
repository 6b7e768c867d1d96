//! The preset's numeric parameters as a flat list grouped by table (the
//! parameter tree), read from the TOML a model was made of
//! (`Preset::effective_toml`: the file with its load case and overrides
//! applied), so keys and order match the file and values are the ones
//! simulated.

use toml_edit::{DocumentMut, Item};

/// Where a parameter's value comes from when it is not edited.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// The key's own line in the file.
    File,
    /// The file's `[load_cases.NAME]` entry for the key, which the chosen
    /// load case applies over the key's own line.
    LoadCase(String),
    /// A start-up `--set` that is not an edit (a key the file does not have).
    Set,
}

/// One numeric leaf of the preset file.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Dotted key path, as `--set` takes it: `vehicle.dampers.cabin.coefficient_nspm`.
    pub key: String,
    /// The table it sits in (`vehicle.dampers.cabin`), shown as a tree node.
    pub group: String,
    /// The leaf name (`coefficient_nspm`).
    pub leaf: String,
    /// The value the model runs with when the key is not edited: the
    /// file's, its load case's, or a start-up `--set`'s (see `origin`).
    pub base_value: f64,
    pub origin: Origin,
    /// TOML integer in the file (seed, counts): edits stay integers.
    pub is_int: bool,
    /// Written as an integer in the file (`mass_kg = 650`): a whole edit is
    /// saved as one too, so the file's style does not change.
    pub written_int: bool,
    pub unit: &'static str,
    /// The typical size of the file's values in this unit (the median of
    /// their magnitudes, zeros left out): what a step from 0 is a share of.
    pub typical_size: Option<f64>,
    /// A choice, not a number (an ISO road's `class`, A…H): the value is
    /// the index of the choice, the arrows cycle through them, and runs and
    /// saves get the choice as a TOML string.
    pub choices: &'static [&'static str],
}

impl Param {
    /// `value` stepped by `fraction` (0.01 fine, 0.1 coarse) of itself:
    /// away from 0 multiplied by `1 + |fraction|`, towards it divided by
    /// it, so that a step up and a step down come back (2750 → 3025 →
    /// 2750); rounded to 4 significant digits so repeated steps give
    /// readable numbers. From 0, a share of itself would stay 0 (or crawl
    /// 0 → 0.01 → 0.011): the step is that share of the file's typical
    /// value in the same unit instead (a tyre's damping of 0 N s/m steps by
    /// 1 % of the dampers' coefficients), or of 1 when the file has none.
    pub fn step(&self, value: f64, fraction: f64) -> f64 {
        if !self.choices.is_empty() {
            // The next or the previous choice, round: H → A.
            let n = self.choices.len() as f64;
            return (value + fraction.signum()).rem_euclid(n);
        }
        if self.is_int {
            let delta = (value.abs() * fraction.abs()).round().max(1.0);
            return value + delta * fraction.signum();
        }
        if value == 0.0 {
            return round_sig(self.typical_size.unwrap_or(1.0) * fraction, 4);
        }
        let factor = 1.0 + fraction.abs();
        let away_from_zero = (value > 0.0) == (fraction > 0.0);
        // A step from 0 is undone too: back from where it went, to 0.
        let from_zero = round_sig(self.typical_size.unwrap_or(1.0) * fraction.abs(), 4);
        if !away_from_zero && (value.abs() - from_zero).abs() <= 1e-9 * from_zero {
            return 0.0;
        }
        round_sig(
            if away_from_zero {
                value * factor
            } else {
                value / factor
            },
            4,
        )
    }

    /// The value with the parameter's unit, as the TUI shows numbers:
    /// `19090 kg`, `0.5 ms`, class `C`.
    pub fn show(&self, value: f64) -> String {
        let (v, unit) = self.shown_parts(value);
        if unit.is_empty() {
            v
        } else {
            format!("{v} {unit}")
        }
    }

    /// The value and its unit as the list shows them: small times and
    /// lengths in ms and mm (`0.5 ms`, as the Road & run panel writes the
    /// step), a choice by its name.
    pub fn shown_parts(&self, value: f64) -> (String, &'static str) {
        if !self.choices.is_empty() {
            return (self.choice_name(value).to_string(), "");
        }
        let milli = match self.unit {
            "s" => Some("ms"),
            "m" => Some("mm"),
            _ => None,
        };
        match milli {
            Some(u) if value != 0.0 && value.abs() < 0.1 => (display_value(value * 1e3), u),
            _ => (display_value(value), self.unit),
        }
    }

    /// The choice a value stands for (the first one if it is out of range).
    pub fn choice_name(&self, value: f64) -> &'static str {
        let i = value.round().max(0.0) as usize;
        self.choices
            .get(i)
            .or(self.choices.first())
            .copied()
            .unwrap_or("")
    }

    /// The value as the edit box starts with it: exact for a number
    /// ([`edit_text`]), the name for a choice.
    pub fn edit_text(&self, value: f64) -> String {
        if self.choices.is_empty() {
            edit_text(value)
        } else {
            self.choice_name(value).to_string()
        }
    }

    /// A typed value: see [`parse_typed_in`]; a choice by its name (`d`, `D`).
    pub fn parse(&self, text: &str) -> Option<f64> {
        if self.choices.is_empty() {
            return parse_typed_in(text, self.unit);
        }
        let t = text.trim();
        self.choices
            .iter()
            .position(|c| c.eq_ignore_ascii_case(t))
            .map(|i| i as f64)
    }

    /// What a value typed for it may be, for the message of a refused one.
    pub fn accepted(&self) -> String {
        if !self.choices.is_empty() {
            return format!("one of {}", self.choices.join(" "));
        }
        if speed_factor(self.unit).is_some() {
            return "a number (or a speed in km/h, m/s or mph)".into();
        }
        format!("a number (or one in {})", self.unit)
    }

    /// Where the base value comes from, as the status line names it:
    /// `file`, `load case laden`, `--set`.
    pub fn origin_name(&self) -> String {
        match &self.origin {
            Origin::File => "file".into(),
            Origin::LoadCase(case) => format!("load case {case}"),
            Origin::Set => "--set".into(),
        }
    }

    /// Whose the base value is, for messages: `the file's`, `load case laden's`.
    pub fn whose(&self) -> String {
        match &self.origin {
            Origin::File => "the file's".into(),
            Origin::LoadCase(case) => format!("load case {case}'s"),
            Origin::Set => "the start-up --set's".into(),
        }
    }
}

/// Tables whose numbers are worth tuning live; `preset` and `load_cases` are not.
const ROOTS: &[&str] = &["vehicle", "run", "road"];

/// Collect the numeric parameters of a preset text in file order. `text`
/// is best a model's effective TOML: its `[preset] load_case` names the
/// load case applied, whose keys get [`Origin::LoadCase`]; the keys of
/// `start_set` (the start-up `--set`s that are not edits) get [`Origin::Set`].
pub fn collect(text: &str, start_set: &[String]) -> Result<Vec<Param>, String> {
    let doc: DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| e.message().to_string())?;
    let mut out = Vec::new();
    for root in ROOTS {
        if let Some(item) = doc.get(root) {
            walk(item, root, &mut out);
        }
    }
    let case = doc
        .get("preset")
        .and_then(|p| p.get("load_case"))
        .and_then(|c| c.as_str());
    let case_keys: Vec<String> = case
        .and_then(|c| doc.get("load_cases")?.get(c)?.as_table_like())
        .map(|t| t.iter().map(|(k, _)| normal_key(k)).collect())
        .unwrap_or_default();
    let set_keys: Vec<String> = start_set.iter().map(|s| override_key(s)).collect();
    let typical: Vec<Option<f64>> = out.iter().map(|p| typical_size(&out, p.unit)).collect();
    for (p, t) in out.iter_mut().zip(typical) {
        p.typical_size = t;
        // `--set` is applied after the load case: it wins.
        p.origin = if set_keys.contains(&p.key) {
            Origin::Set
        } else if let Some(c) = case.filter(|_| case_keys.contains(&p.key)) {
            Origin::LoadCase(c.to_string())
        } else {
            Origin::File
        };
    }
    Ok(out)
}

/// A dotted key as the list writes it: `vehicle . a.b` → `vehicle.a.b`
/// (the preset trims each part of `--set` and load case keys).
pub fn normal_key(key: &str) -> String {
    key.split('.').map(str::trim).collect::<Vec<_>>().join(".")
}

/// The key of a `key=value` override, as the list writes it.
pub fn override_key(set: &str) -> String {
    normal_key(set.split_once('=').map_or(set, |(k, _)| k))
}

/// The median magnitude of the non-zero values in `unit`, if any.
fn typical_size(params: &[Param], unit: &str) -> Option<f64> {
    let mut sizes: Vec<f64> = params
        .iter()
        .filter(|p| p.unit == unit && p.base_value != 0.0 && p.choices.is_empty())
        .map(|p| p.base_value.abs())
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
                    base_value: value,
                    origin: Origin::File, // set by `collect`
                    is_int,
                    written_int: v.as_integer().is_some(),
                    unit,
                    typical_size: None, // set once every value is known
                    choices: &[],
                });
            } else if let Some(i) = road_class(path, k, v) {
                out.push(Param {
                    key,
                    group: path.to_string(),
                    leaf: k.to_string(),
                    base_value: i as f64,
                    origin: Origin::File,
                    is_int: true,
                    written_int: false,
                    unit: "",
                    typical_size: None,
                    choices: ROAD_CLASSES,
                });
            }
        }
        for (key, v) in subs {
            walk(v, &key, out);
        }
    }
}

/// The ISO 8608 road classes, smoothest first.
pub const ROAD_CLASSES: &[&str] = &["A", "B", "C", "D", "E", "F", "G", "H"];

/// The index of an ISO road's class (`class = "C"` in `[road]` or one of
/// its sub-tables), if `k = v` is one.
fn road_class(path: &str, k: &str, v: &Item) -> Option<usize> {
    if k != "class" || !(path == "road" || path.starts_with("road.")) {
        return None;
    }
    let c = v.as_str()?.trim();
    ROAD_CLASSES.iter().position(|x| x.eq_ignore_ascii_case(c))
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
/// where the file writes it as one and the value is whole; a choice as a
/// string (`"D"`).
pub fn edit_value(p: &Param, v: f64) -> String {
    if !p.choices.is_empty() {
        return format!("\"{}\"", p.choice_name(v));
    }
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

/// Speeds the CLI's `--speed` takes (`preset::parse_speed`), and m/s per unit.
const SPEEDS: &[(&str, f64)] = &[
    ("km/h", 1.0 / 3.6),
    ("kmh", 1.0 / 3.6),
    ("kph", 1.0 / 3.6),
    ("m/s", 1.0),
    ("mps", 1.0),
    ("mph", 0.44704),
];

/// m/s per `unit`, if `unit` is a speed.
fn speed_factor(unit: &str) -> Option<f64> {
    let u: String = unit.chars().filter(|c| !c.is_whitespace()).collect();
    SPEEDS.iter().find(|(s, _)| *s == u).map(|(_, f)| *f)
}

/// Spaces and the dots of a product (`N·s/m`, `N⋅s/m`) are left out when
/// units are compared: `N s/m`, `Ns/m` and `N·s/m` are one unit.
fn bare_unit(text: &str) -> String {
    text.chars()
        .filter(|c| !c.is_whitespace() && !matches!(c, '·' | '⋅'))
        .collect()
}

/// A value typed for a parameter in `unit`: a number, or a number with that
/// unit (`20 m/s`), a multiple of it (`300 kN/m`, `9 t`, `50 mm`) or, for
/// a speed in m/s or km/h, any speed the CLI's `--speed` takes (`72km/h`,
/// `20 m/s`, `45mph`) — converted to `unit`. A converted value is rounded
/// to 12 significant digits (`80 km/h` → 22.2222222222 m/s), so that it is
/// saved as a short number.
pub fn parse_typed_in(text: &str, unit: &str) -> Option<f64> {
    if let Some(v) = parse_typed(text) {
        return Some(v);
    }
    let typed = bare_unit(text).replace('_', "");
    let unit = bare_unit(unit);
    if unit.is_empty() {
        return None;
    }
    let units: Vec<(String, f64)> = match speed_factor(&unit) {
        // Any speed, in the key's unit.
        Some(per_unit) => SPEEDS
            .iter()
            .map(|(u, f)| (u.to_string(), f / per_unit))
            .collect(),
        None => {
            let mut units = vec![
                (unit.clone(), 1.0),
                (format!("k{unit}"), 1e3),
                (format!("M{unit}"), 1e6),
            ];
            match unit.as_str() {
                "kg" => units.push(("t".into(), 1e3)),
                "m" => units.extend([("mm".into(), 1e-3), ("cm".into(), 1e-2)]),
                "s" => units.push(("ms".into(), 1e-3)),
                _ => {}
            }
            units
        }
    };
    // Speeds are spelt in any case, as `--speed` takes them (`72 KM/H`).
    let typed = if speed_factor(&unit).is_some() {
        typed.to_ascii_lowercase()
    } else {
        typed
    };
    units.iter().find_map(|(u, factor)| {
        let number = typed.strip_suffix(u.as_str())?;
        let v = parse_typed(number)?;
        let v = if *factor == 1.0 {
            v
        } else {
            round_sig(v * factor, 12)
        };
        v.is_finite().then_some(v)
    })
}

/// Whether a value typed for a parameter in `unit` was in another unit
/// (`80 km/h` for m/s, `9 t` for kg), not in its own or none (`650 kg`, `650`).
pub fn is_converted(text: &str, unit: &str) -> bool {
    if !has_typed_unit(text) {
        return false;
    }
    let typed = bare_unit(text).replace('_', "");
    let own = bare_unit(unit);
    let same = !own.is_empty()
        && typed
            .strip_suffix(own.as_str())
            .is_some_and(|n| parse_typed(n).is_some());
    !same
}

/// Whether a typed value has a unit of its own (`5 kN s/m`, `72km/h`), so
/// that the edit box need not show the parameter's.
pub fn has_typed_unit(text: &str) -> bool {
    parse_typed(text).is_none()
        && text
            .chars()
            .any(|c| c.is_alphabetic() && !matches!(c, 'e' | 'E'))
}

/// A value for display: compact, at most ~8 characters.
pub fn display_value(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e7).contains(&a) {
        // `5e-4`, `1.25e7`: the mantissa without trailing zeros.
        let s = format!("{v:.3e}");
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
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

    #[test]
    fn typed_values_take_their_unit_and_its_multiples() {
        assert_eq!(parse_typed_in("650", "kg"), Some(650.0));
        assert_eq!(parse_typed_in("650 kg", "kg"), Some(650.0));
        assert_eq!(parse_typed_in("9 t", "kg"), Some(9000.0));
        assert_eq!(parse_typed_in("300kN/m", "N/m"), Some(300_000.0));
        assert_eq!(parse_typed_in("1.5 MN/m", "N/m"), Some(1.5e6));
        assert_eq!(parse_typed_in("2 kN s/m", "N s/m"), Some(2000.0));
        assert_eq!(parse_typed_in("50 mm", "m"), Some(0.05));
        assert_eq!(parse_typed_in("0.5 ms", "s"), Some(5e-4));
        assert!((parse_typed_in("72km/h", "m/s").unwrap() - 20.0).abs() < 1e-12);
        assert_eq!(parse_typed_in("1e3 kg", "kg"), Some(1000.0));
        // Another unit, or none that fits, is not taken.
        assert_eq!(parse_typed_in("9 t", "N/m"), None);
        assert_eq!(parse_typed_in("5 kg", "m"), None);
        assert_eq!(parse_typed_in("abc", "kg"), None);
        assert_eq!(parse_typed_in("3 x", ""), None);
    }

    /// Either speed key takes every speed `--speed` takes, converted to
    /// its unit and rounded to 12 significant digits; `N·s/m` is `N s/m`.
    #[test]
    fn speeds_take_every_unit_of_the_cli_and_products_a_middle_dot() {
        assert_eq!(parse_typed_in("20 m/s", "km/h"), Some(72.0));
        assert_eq!(parse_typed_in("13.9m/s", "km/h"), Some(50.04));
        assert_eq!(parse_typed_in("30mph", "km/h"), Some(48.28032));
        assert_eq!(parse_typed_in("40 KM/H", "km/h"), Some(40.0));
        assert_eq!(parse_typed_in("90km/h", "m/s"), Some(25.0));
        assert_eq!(parse_typed_in("80 km/h", "m/s"), Some(22.2222222222));
        assert_eq!(parse_typed_in("45 mph", "m/s"), Some(20.1168));
        assert_eq!(parse_typed_in("20 kg", "km/h"), None);
        assert_eq!(parse_typed_in("2 kN·s/m", "N s/m"), Some(2000.0));
        assert_eq!(parse_typed_in("2 N⋅s/m", "N s/m"), Some(2.0));
        assert_eq!(parse_typed_in("2Ns/m", "N s/m"), Some(2.0));
        assert!(has_typed_unit("5 kN s/m"));
        assert!(has_typed_unit("72km/h"));
        assert!(!has_typed_unit("1e3"));
        assert!(!has_typed_unit("650"));
        assert!(is_converted("80 km/h", "m/s"));
        assert!(is_converted("9 t", "kg"));
        assert!(is_converted("5 kN/m", "N/m"));
        assert!(!is_converted("650 kg", "kg"));
        assert!(!is_converted("20 m/s", "m/s"));
        assert!(!is_converted("650", "kg"));
    }

    #[test]
    fn small_times_and_lengths_show_in_milli_and_road_classes_cycle() {
        let list = collect(
            "[run]\ndt_s = 0.0005\nduration_s = 60.0\n[road]\nkind = \"iso\"\nclass = \"C\"\n\
             [vehicle.tyres.t]\nradius_m = 0.48\nshift_m = 0.05\n",
            &[],
        )
        .unwrap();
        let p = |leaf: &str| list.iter().find(|p| p.leaf == leaf).unwrap().clone();
        assert_eq!(p("dt_s").show(5e-4), "0.5 ms");
        assert_eq!(p("duration_s").show(60.0), "60 s");
        assert_eq!(p("radius_m").show(0.48), "0.48 m");
        assert_eq!(p("shift_m").show(0.05), "50 mm");
        assert_eq!(display_value(5e-4), "5e-4");
        let class = p("class");
        assert_eq!(class.key, "road.class");
        assert_eq!(class.base_value, 2.0);
        assert_eq!(class.show(2.0), "C");
        assert_eq!(class.step(2.0, 0.01), 3.0);
        assert_eq!(class.step(0.0, -0.1), 7.0);
        assert_eq!(class.step(7.0, 0.01), 0.0);
        assert_eq!(class.parse("e"), Some(4.0));
        assert_eq!(class.parse("Z"), None);
        assert_eq!(edit_value(&class, 3.0), "\"D\"");
    }

    /// From 0, a step is a share of the file's typical value in the unit
    /// (the median of its non-zero ones), or of 1 if it has none.
    #[test]
    fn steps_from_zero_use_the_typical_value_of_the_unit() {
        let text = "[vehicle.dampers.a]\ncoefficient_nspm = 2000\n\
                    [vehicle.dampers.b]\ncoefficient_nspm = 3000\n\
                    [vehicle.dampers.c]\ncoefficient_nspm = 100000\n\
                    [vehicle.tyres.t]\ndamping_nspm = 0\nshift_s = 0.0\n";
        let list = collect(text, &[]).unwrap();
        let p = |key: &str| list.iter().find(|p| p.leaf == key).unwrap().clone();
        let damping = p("damping_nspm");
        assert_eq!(damping.typical_size, Some(3000.0));
        assert_eq!(damping.step(0.0, 0.01), 30.0);
        assert_eq!(damping.step(0.0, -0.1), -300.0);
        // … and a step back returns to 0.
        assert_eq!(damping.step(30.0, -0.01), 0.0);
        assert_eq!(damping.step(-300.0, 0.1), 0.0);
        // A small value of its own steps as any other.
        assert_eq!(damping.step(25.0, -0.01), 24.75);
        // Away from 0 a step is a share of the value itself, and a step
        // down undoes a step up.
        assert_eq!(damping.step(30.0, 0.01), 30.3);
        assert_eq!(damping.step(30.3, -0.01), 30.0);
        assert_eq!(damping.step(2750.0, 0.1), 3025.0);
        assert_eq!(damping.step(3025.0, -0.1), 2750.0);
        assert_eq!(damping.step(-2750.0, -0.1), -3025.0);
        assert_eq!(damping.step(-3025.0, 0.1), -2750.0);
        let shift = p("shift_s");
        assert_eq!(shift.typical_size, None);
        assert_eq!(shift.step(0.0, 0.01), 0.01);
    }

    /// A value is the load case's where the chosen case sets its key
    /// (whose spelling may have spaces around the dots), a start-up
    /// `--set`'s where one does (applied after the case), else the file's.
    #[test]
    fn origins_follow_the_load_case_and_the_start_up_set() {
        let text = "[preset]\nload_case = \"laden\"\n\
                    [load_cases.laden]\n\"vehicle.bodies.a.mass_kg\" = 900\n\
                    \"vehicle . bodies.b.mass_kg\" = 90\n\
                    [load_cases.empty]\n\"vehicle.bodies.c.mass_kg\" = 1\n\
                    [vehicle.bodies.a]\nmass_kg = 900\n\
                    [vehicle.bodies.b]\nmass_kg = 90\n\
                    [vehicle.bodies.c]\nmass_kg = 9\n";
        let list = collect(text, &["vehicle.bodies.b.mass_kg=90".into()]).unwrap();
        let origins: Vec<(&str, &Origin)> =
            list.iter().map(|p| (p.key.as_str(), &p.origin)).collect();
        let laden = Origin::LoadCase("laden".into());
        assert_eq!(
            origins,
            [
                ("vehicle.bodies.a.mass_kg", &laden),
                ("vehicle.bodies.b.mass_kg", &Origin::Set),
                ("vehicle.bodies.c.mass_kg", &Origin::File),
            ]
        );
        assert_eq!(list[0].whose(), "load case laden's");
        assert_eq!(list[0].origin_name(), "load case laden");
    }
}
