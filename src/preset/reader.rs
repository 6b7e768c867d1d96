//! Reading TOML tables with positions.
//!
//! A [`TableReader`] hands out typed values of one table and remembers which
//! keys were read; [`TableReader::finish`] reports every key that nobody read
//! as unknown (so a typo like `stifness` is an error, never ignored). Type and
//! range errors are reported, not returned, so one pass collects them all.

use std::ops::Range;

use toml_edit::{Item, TableLike, Value};

use super::diag::Diagnostics;

/// What a number must satisfy.
#[derive(Debug, Clone, Copy)]
pub enum Rule {
    Any,
    Positive,
    NonNegative,
    /// Inclusive range.
    Range(f64, f64),
}

impl Rule {
    fn check(self, v: f64) -> Option<String> {
        if !v.is_finite() {
            return Some("must be a finite number".into());
        }
        match self {
            Rule::Any => None,
            Rule::Positive if v <= 0.0 => Some("must be positive (> 0)".into()),
            Rule::NonNegative if v < 0.0 => Some("must not be negative (>= 0)".into()),
            Rule::Range(lo, hi) if v < lo || v > hi => {
                Some(format!("must be between {lo} and {hi}"))
            }
            _ => None,
        }
    }
}

pub struct TableReader<'a> {
    table: &'a dyn TableLike,
    /// Dotted path of this table, for messages (`bodies.sprung`).
    pub path: String,
    span: Option<Range<usize>>,
    used: Vec<String>,
}

impl<'a> TableReader<'a> {
    pub fn new(
        table: &'a dyn TableLike,
        path: impl Into<String>,
        span: Option<Range<usize>>,
    ) -> Self {
        TableReader {
            table,
            path: path.into(),
            span,
            used: Vec::new(),
        }
    }

    /// The underlying table, for structures the typed getters don't cover
    /// (arrays of tables).
    pub fn raw(&self) -> &'a dyn TableLike {
        self.table
    }

    /// Span of the table header (or the first key), for messages about the table.
    pub fn span(&self) -> Option<Range<usize>> {
        self.span
            .clone()
            .or_else(|| self.table.iter().next().and_then(|(k, _)| self.key_span(k)))
    }

    fn full(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{}", self.path, key)
        }
    }

    pub fn has(&self, key: &str) -> bool {
        self.table.get(key).is_some()
    }

    /// Keys present in the table, in file order.
    pub fn keys(&self) -> Vec<String> {
        self.table.iter().map(|(k, _)| k.to_string()).collect()
    }

    pub fn key_span(&self, key: &str) -> Option<Range<usize>> {
        self.table.get_key_value(key).and_then(|(k, _)| k.span())
    }

    /// Span of a key's value (falls back to the key).
    /// Whether `key` holds a table (`[a.key]`, or an inline `{…}`).
    pub fn holds_table(&self, key: &str) -> bool {
        self.table.get(key).is_some_and(|i| i.is_table_like())
    }

    pub fn value_span(&self, key: &str) -> Option<Range<usize>> {
        let item = self.table.get(key)?;
        item.span()
            .or_else(|| item.as_value().and_then(|v| v.span()))
            .or_else(|| self.key_span(key))
    }

    fn take(&mut self, key: &str) -> Option<&'a Item> {
        let item = self.table.get(key)?;
        self.used.push(key.to_string());
        Some(item)
    }

    /// Mark a key as read without reading it.
    pub fn mark_used(&mut self, key: &str) {
        self.used.push(key.to_string());
    }

    fn number(
        &mut self,
        d: &mut Diagnostics,
        key: &str,
        unit: &str,
        rule: Rule,
    ) -> Option<Option<f64>> {
        let item = self.take(key)?;
        let span = self.value_span(key);
        let v = match item.as_value() {
            Some(Value::Float(f)) => *f.value(),
            Some(Value::Integer(i)) => *i.value() as f64,
            other => {
                let found = other.map_or_else(|| "a table".into(), shown);
                d.error(
                    span,
                    format!(
                        "`{}` = {found}: expected a number{}",
                        self.full(key),
                        unit_hint(unit)
                    ),
                );
                return Some(None);
            }
        };
        if let Some(why) = rule.check(v) {
            d.error(
                span,
                format!("`{}` = {v}: {why}{}", self.full(key), unit_hint(unit)),
            );
            return Some(None);
        }
        Some(Some(v))
    }

    /// A required number.
    pub fn f64(&mut self, d: &mut Diagnostics, key: &str, unit: &str, rule: Rule) -> Option<f64> {
        match self.number(d, key, unit, rule) {
            Some(v) => v,
            None => {
                d.error(
                    self.span(),
                    format!("[{}] is missing `{key}`{}", self.path, unit_hint(unit)),
                );
                None
            }
        }
    }

    /// An optional number (None when absent; an invalid value is reported and gives None).
    pub fn opt_f64(
        &mut self,
        d: &mut Diagnostics,
        key: &str,
        unit: &str,
        rule: Rule,
    ) -> Option<f64> {
        self.number(d, key, unit, rule).flatten()
    }

    pub fn opt_u64(&mut self, d: &mut Diagnostics, key: &str, rule: Rule) -> Option<u64> {
        let item = self.take(key)?;
        let span = self.value_span(key);
        // A whole number written as a float (`3.0`, as a study or a script
        // may write it) is the same whole number; up to 2^53 it is exact.
        let whole = item.as_integer().or_else(|| {
            item.as_float()
                .filter(|x| x.fract() == 0.0 && x.abs() <= 9.007_199_254_740_992e15)
                .map(|x| x as i64)
        });
        match whole {
            Some(i) if i >= 0 && rule.check(i as f64).is_none() => Some(i as u64),
            _ => {
                let found = item.as_value().map_or_else(|| "a table".into(), shown);
                let expected = match rule {
                    Rule::Positive => "a whole number > 0".to_string(),
                    Rule::Range(lo, hi) => format!("a whole number from {lo} to {hi}"),
                    Rule::Any | Rule::NonNegative => "a whole number >= 0".to_string(),
                };
                d.error(
                    span,
                    format!("`{}` = {found}: expected {expected}", self.full(key)),
                );
                None
            }
        }
    }

    pub fn opt_bool(&mut self, d: &mut Diagnostics, key: &str) -> Option<bool> {
        let item = self.take(key)?;
        let span = self.value_span(key);
        match item.as_bool() {
            Some(b) => Some(b),
            None => {
                let found = item.as_value().map_or_else(|| "a table".into(), shown);
                d.error(
                    span,
                    format!("`{}` = {found}: expected true or false", self.full(key)),
                );
                None
            }
        }
    }

    pub fn opt_str(&mut self, d: &mut Diagnostics, key: &str) -> Option<String> {
        let item = self.take(key)?;
        let span = self.value_span(key);
        match item.as_str() {
            Some(s) => Some(s.to_string()),
            None => {
                let found = item.as_value().map_or_else(|| "a table".into(), shown);
                d.error(
                    span,
                    format!("`{}` = {found}: expected a string", self.full(key)),
                );
                None
            }
        }
    }

    pub fn str(&mut self, d: &mut Diagnostics, key: &str) -> Option<String> {
        if !self.has(key) {
            d.error(self.span(), format!("[{}] is missing `{key}`", self.path));
            return None;
        }
        self.opt_str(d, key)
    }

    /// A string that must be one of `allowed`.
    pub fn opt_choice(
        &mut self,
        d: &mut Diagnostics,
        key: &str,
        allowed: &[&str],
    ) -> Option<String> {
        let span = self.value_span(key);
        let s = self.opt_str(d, key)?;
        if allowed.contains(&s.as_str()) {
            Some(s)
        } else {
            d.error(
                span,
                format!(
                    "`{}` = \"{s}\": expected one of {}",
                    self.full(key),
                    quote_list(allowed)
                ),
            );
            None
        }
    }

    /// An array of strings (wrong types are left to the caller's message).
    pub fn opt_str_array(&mut self, _d: &mut Diagnostics, key: &str) -> Option<Vec<String>> {
        let item = self.take(key)?;
        let arr = item.as_array()?;
        arr.iter().map(|v| v.as_str().map(str::to_string)).collect()
    }

    /// The value of a boolean key without marking it read (None if absent or not a bool).
    pub fn peek_bool(&self, key: &str) -> Option<bool> {
        self.table.get(key).and_then(|i| i.as_bool())
    }

    /// An array of numbers.
    pub fn opt_f64_array(
        &mut self,
        d: &mut Diagnostics,
        key: &str,
        unit: &str,
    ) -> Option<Vec<f64>> {
        let item = self.take(key)?;
        let span = self.value_span(key);
        let Some(arr) = item.as_array() else {
            d.error(
                span,
                format!(
                    "`{}`: expected an array of numbers{}",
                    self.full(key),
                    unit_hint(unit)
                ),
            );
            return None;
        };
        let mut out = Vec::new();
        for v in arr.iter() {
            match v {
                Value::Float(f) if f.value().is_finite() => out.push(*f.value()),
                Value::Integer(i) => out.push(*i.value() as f64),
                other => {
                    d.error(
                        other.span().or(span.clone()),
                        format!(
                            "`{}`: {} is not a finite number",
                            self.full(key),
                            other.to_string().trim()
                        ),
                    );
                    return None;
                }
            }
        }
        Some(out)
    }

    /// An array of `[a, b]` pairs (e.g. a damper's velocity–force table).
    pub fn opt_pairs(
        &mut self,
        d: &mut Diagnostics,
        key: &str,
        what: &str,
    ) -> Option<Vec<(f64, f64)>> {
        let item = self.take(key)?;
        let span = self.value_span(key);
        let Some(arr) = item.as_array() else {
            d.error(
                span,
                format!("`{}`: expected an array of [{what}] pairs", self.full(key)),
            );
            return None;
        };
        let mut out = Vec::new();
        for v in arr.iter() {
            let pair = v.as_array().and_then(|p| {
                if p.len() != 2 {
                    return None;
                }
                let num = |x: &Value| match x {
                    Value::Float(f) if f.value().is_finite() => Some(*f.value()),
                    Value::Integer(i) => Some(*i.value() as f64),
                    _ => None,
                };
                Some((num(p.get(0)?)?, num(p.get(1)?)?))
            });
            match pair {
                Some(p) => out.push(p),
                None => {
                    d.error(
                        v.span().or(span.clone()),
                        format!(
                            "`{}`: {} is not a [{what}] pair of numbers",
                            self.full(key),
                            v.to_string().trim()
                        ),
                    );
                    return None;
                }
            }
        }
        Some(out)
    }

    /// A sub-table (`[a.b]` or an inline table).
    pub fn opt_table(&mut self, d: &mut Diagnostics, key: &str) -> Option<TableReader<'a>> {
        let item = self.take(key)?;
        let path = self.full(key);
        match item.as_table_like() {
            Some(t) => Some(TableReader::new(
                t,
                path,
                item.span().or_else(|| self.key_span(key)),
            )),
            None => {
                d.error(self.value_span(key), format!("`{path}`: expected a table"));
                None
            }
        }
    }

    /// Every entry of a table of tables, in file order: `[bodies.sprung]`,
    /// `[bodies.wheel]` give ("sprung", ..), ("wheel", ..).
    pub fn named_tables(
        &mut self,
        d: &mut Diagnostics,
        key: &str,
    ) -> Vec<(String, TableReader<'a>)> {
        let Some(mut outer) = self.opt_table(d, key) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for name in outer.keys() {
            if let Some(t) = outer.opt_table(d, &name) {
                out.push((name, t));
            }
        }
        out
    }

    /// Every unread key is an error naming the allowed keys.
    pub fn finish(&self, d: &mut Diagnostics, allowed: &[&str]) {
        for (k, _) in self.table.iter() {
            if !self.used.iter().any(|u| u == k) {
                let hint = match crate::suggest::closest(k, allowed) {
                    Some(c) => format!(" (did you mean `{c}`?)"),
                    None => String::new(),
                };
                d.error(
                    self.key_span(k),
                    format!(
                        "unknown key `{}`{hint}; allowed here: {}",
                        self.full(k),
                        quote_list(allowed)
                    ),
                );
            }
        }
    }
}

fn unit_hint(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" (in {unit})")
    }
}

fn quote_list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A value as the file spells it, for messages.
fn shown(v: &Value) -> String {
    v.to_string().trim().to_string()
}
