//! Diagnostics with positions: every problem in a preset is reported as
//! `file:line:column: error: message`, all of them in one pass.

use std::fmt;
use std::ops::Range;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    Error,
    Warning,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// Where: `file:line:column`, or `file (override key=value)` for a line
    /// an override made (a study puts those at its own entries:
    /// `study::runner::at_study_entries`).
    pub location: String,
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(f, "{}: {}: {}", self.location, sev, self.message)
    }
}

/// Maps byte offsets of the text that was parsed back to the user's file.
///
/// Command-line overrides are applied to the document before parsing, which
/// can change or insert lines. `line_origin[i]` is the 1-based line of the
/// original file for line `i` of the parsed text, or the override that
/// produced it.
#[derive(Debug, Clone)]
pub struct SourceMap {
    pub file: String,
    text: String,
    line_starts: Vec<usize>,
    line_origin: Vec<LineOrigin>,
}

#[derive(Debug, Clone)]
enum LineOrigin {
    File(usize),
    Override(String),
}

impl SourceMap {
    /// A map for text that is exactly the file's content.
    pub fn new(file: impl Into<String>, text: impl Into<String>) -> Self {
        let text = text.into();
        let line_starts = line_starts(&text);
        let line_origin = (1..=line_starts.len()).map(LineOrigin::File).collect();
        SourceMap {
            file: file.into(),
            text,
            line_starts,
            line_origin,
        }
    }

    /// A map for `edited`, which is `original` with some lines changed or
    /// inserted by the overrides `overrides` (`key=value` strings).
    pub fn with_overrides(
        file: impl Into<String>,
        original: &str,
        edited: String,
        overrides: &[String],
    ) -> Self {
        let orig_lines: Vec<&str> = original.lines().collect();
        let line_starts = line_starts(&edited);
        let mut line_origin = Vec::with_capacity(line_starts.len());
        // `--road` replaces the whole `[road]` table: its header, though
        // the same text as the file's, is the override's too.
        let road = overrides.iter().find(|o| o.starts_with("road="));
        let is_road_header = |l: &str| {
            let l = l.trim();
            l == "[road]" || l.starts_with("[road.") || l.starts_with("[[road.")
        };
        let mut j = 0;
        let mut taken: Vec<usize> = Vec::new();
        // Inside the `[road]` table `--road` wrote (its lines are the
        // override's, whatever their keys).
        let mut in_road = false;
        for line in edited.lines() {
            if line.trim_start().starts_with('[') {
                in_road = road.is_some() && is_road_header(line);
            }
            if j < orig_lines.len() && orig_lines[j] == line {
                j += 1;
                line_origin.push(match road {
                    Some(ov) if is_road_header(line) => LineOrigin::Override(ov.clone()),
                    _ => LineOrigin::File(j),
                });
                continue;
            }
            if let (true, Some(ov)) = (in_road, road) {
                if j < orig_lines.len()
                    && edited.lines().filter(|l| *l == orig_lines[j]).count() == 0
                {
                    j += 1;
                }
                line_origin.push(LineOrigin::Override(ov.clone()));
                continue;
            }
            // A changed or inserted line: name the override whose key it sets.
            let trimmed = line.trim_start();
            let sets_leaf = |o: &&String| {
                let key = o.split('=').next().unwrap_or("");
                let leaf = key.rsplit('.').next().unwrap_or(key).trim();
                trimmed.starts_with(leaf) || trimmed.starts_with(&format!("\"{leaf}\""))
            };
            // Two overrides of keys with the same last part (two springs'
            // `stiffness_npm`) take the lines in their order.
            let ov = overrides
                .iter()
                .enumerate()
                .filter(|(_, o)| sets_leaf(o))
                .find(|(i, _)| !taken.contains(i))
                .or_else(|| overrides.iter().enumerate().find(|(_, o)| sets_leaf(o)))
                .map(|(i, o)| {
                    taken.push(i);
                    o.clone()
                })
                .unwrap_or_else(|| overrides.join(" "));
            // A changed line replaces the original one.
            if j < orig_lines.len() && edited.lines().filter(|l| *l == orig_lines[j]).count() == 0 {
                j += 1;
            }
            line_origin.push(LineOrigin::Override(ov));
        }
        while line_origin.len() < line_starts.len() {
            line_origin.push(LineOrigin::File(j.max(1)));
        }
        SourceMap {
            file: file.into(),
            text: edited,
            line_starts,
            line_origin,
        }
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    /// `file:line:column` (1-based) of a byte offset, or `file (override
    /// key=value)` on a line an override made.
    pub fn locate(&self, offset: usize) -> String {
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let start = self.line_starts.get(line).copied().unwrap_or(0);
        let end = offset.min(self.text.len()).max(start);
        let column = self.text[start..end].chars().count() + 1;
        match self.line_origin.get(line) {
            Some(LineOrigin::File(l)) => format!("{}:{}:{}", self.file, l, column),
            Some(LineOrigin::Override(o)) => format!("{} (override {})", self.file, o),
            None => format!("{}:{}:{}", self.file, line + 1, column),
        }
    }
}

fn line_starts(text: &str) -> Vec<usize> {
    let mut v = vec![0];
    v.extend(text.match_indices('\n').map(|(i, _)| i + 1));
    if v.len() > 1 && *v.last().unwrap() == text.len() {
        v.pop();
    }
    v
}

/// The problems found in one preset.
#[derive(Debug, Clone)]
pub struct Diagnostics {
    pub map: SourceMap,
    pub items: Vec<Diagnostic>,
}

impl Diagnostics {
    pub fn new(map: SourceMap) -> Self {
        Diagnostics {
            map,
            items: Vec::new(),
        }
    }

    pub fn error(&mut self, span: Option<Range<usize>>, message: impl Into<String>) {
        self.push(Severity::Error, span, message.into());
    }

    pub fn warning(&mut self, span: Option<Range<usize>>, message: impl Into<String>) {
        self.push(Severity::Warning, span, message.into());
    }

    fn push(&mut self, severity: Severity, span: Option<Range<usize>>, message: String) {
        let location = match span {
            Some(s) => self.map.locate(s.start),
            None => self.map.file.clone(),
        };
        self.items.push(Diagnostic {
            severity,
            location,
            message,
        });
    }

    pub fn has_errors(&self) -> bool {
        self.items.iter().any(|d| d.severity == Severity::Error)
    }

    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.items.iter().filter(|d| d.severity == Severity::Error)
    }

    pub fn warnings(&self) -> impl Iterator<Item = &Diagnostic> {
        self.items
            .iter()
            .filter(|d| d.severity == Severity::Warning)
    }
}

/// A preset that could not be loaded: every diagnostic, errors first.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}", render(.0))]
pub struct PresetError(pub Vec<Diagnostic>);

fn render(items: &[Diagnostic]) -> String {
    let mut sorted: Vec<&Diagnostic> = items.iter().collect();
    sorted.sort_by_key(|d| d.severity);
    let n = items
        .iter()
        .filter(|d| d.severity == Severity::Error)
        .count();
    let mut s = sorted
        .iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join("\n");
    s.push_str(&format!(
        "\n{n} error{} in preset",
        if n == 1 { "" } else { "s" }
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_lines_and_columns() {
        let m = SourceMap::new("a.toml", "x = 1\ny = 2\n  z = 3\n");
        assert_eq!(m.locate(0), "a.toml:1:1");
        assert_eq!(m.locate(10), "a.toml:2:5");
        assert_eq!(m.locate(14), "a.toml:3:3");
    }

    #[test]
    fn overrides_keep_file_lines() {
        let orig = "a = 1\nb = 2\nc = 3\n";
        let edited = "a = 1\nb = 5\nc = 3\nd = 4\n".to_string();
        let m = SourceMap::with_overrides("p.toml", orig, edited, &["b=5".into(), "d=4".into()]);
        assert_eq!(m.locate(0), "p.toml:1:1");
        assert_eq!(m.locate(6), "p.toml (override b=5)");
        assert_eq!(m.locate(12), "p.toml:3:1");
        assert_eq!(m.locate(18), "p.toml (override d=4)");
    }

    #[test]
    fn overrides_of_the_same_leaf_take_their_own_lines() {
        let orig = "[s.a]\nk = 1\n[s.b]\nk = 2\n";
        let edited = "[s.a]\nk = 7\n[s.b]\nk = 8\n".to_string();
        let m = SourceMap::with_overrides(
            "p.toml",
            orig,
            edited,
            &["s.a.k=7".into(), "s.b.k=8".into()],
        );
        assert_eq!(m.locate(6), "p.toml (override s.a.k=7)");
        assert_eq!(m.locate(18), "p.toml (override s.b.k=8)");
    }

    #[test]
    fn a_replaced_road_table_is_the_override_header_and_all() {
        let orig = "[run]\nx = 1\n[road]\nkind = \"sine\"\n[outputs]\ncsv = \"a\"\n";
        let edited = "[run]\nx = 1\n[road]\nkind = \"iso\"\n[outputs]\ncsv = \"a\"\n".to_string();
        let m = SourceMap::with_overrides("p.toml", orig, edited.clone(), &["road=iso".into()]);
        let at = |s: &str| edited.find(s).unwrap();
        assert_eq!(m.locate(at("[road]")), "p.toml (override road=iso)");
        assert_eq!(m.locate(at("kind")), "p.toml (override road=iso)");
        assert_eq!(m.locate(at("[outputs]")), "p.toml:5:1");
        assert_eq!(m.locate(at("csv")), "p.toml:6:1");
        assert_eq!(m.locate(at("x = 1")), "p.toml:2:1");
        // With other overrides too, the road table's lines are the road's
        // alone (its keys are none of theirs), the others' lines theirs.
        let orig = "[run]\nx = 1\n[road]\nkind = \"sine\"\n";
        let edited = "[run]\nx = 2\n[road]\nkind = \"iso\"\nclass = \"Z\"\n".to_string();
        let m = SourceMap::with_overrides(
            "p.toml",
            orig,
            edited.clone(),
            &["road=iso:class=Z".into(), "run.x=2".into()],
        );
        let at = |s: &str| edited.find(s).unwrap();
        assert_eq!(m.locate(at("class")), "p.toml (override road=iso:class=Z)");
        assert_eq!(m.locate(at("kind")), "p.toml (override road=iso:class=Z)");
        assert_eq!(m.locate(at("x = 2")), "p.toml (override run.x=2)");
    }
}
