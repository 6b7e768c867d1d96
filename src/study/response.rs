//! Responses: numbers taken from the JSON result of one run, by dotted path
//! (`tyres.0.rms_dynamic_n`, `tyres.*.dlc` with an aggregate), or derived from
//! other responses by an expression.

use serde::{Deserialize, Serialize};

use super::expr::Expr;

/// One step of a response path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PathSegment {
    /// An object member.
    Key(String),
    /// An array element.
    Index(usize),
    /// Every element of an array (or every member of an object).
    All,
}

/// Why a response path gave no number.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct PathError {
    pub message: String,
    /// The run's JSON has nothing usable at the path (no such member or
    /// element, or not a number there): the same in every run, a mistake in
    /// the study file rather than in one run.
    pub missing: bool,
}

impl PathError {
    fn missing(message: String) -> Self {
        PathError {
            message,
            missing: true,
        }
    }

    fn value(message: String) -> Self {
        PathError {
            message,
            missing: false,
        }
    }
}

/// How several numbers selected with `*` become one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    Max,
    Min,
    Mean,
    Sum,
}

/// A parsed dotted path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResponsePath {
    pub text: String,
    pub segments: Vec<PathSegment>,
}

impl ResponsePath {
    /// Parses `a.0.b`, `tyres.*.dlc`; a leading `/` (JSON pointer style,
    /// `/tyres/0/p2p_n`) is also accepted.
    pub fn parse(text: &str) -> Result<Self, String> {
        let trimmed = text.trim();
        let parts: Vec<&str> = if let Some(rest) = trimmed.strip_prefix('/') {
            rest.split('/').collect()
        } else {
            trimmed.split('.').collect()
        };
        if trimmed.is_empty() || parts.iter().any(|p| p.is_empty()) {
            return Err(format!(
                "`{text}` is not a valid path (expected e.g. `tyres.0.rms_dynamic_n`)"
            ));
        }
        let segments = parts
            .iter()
            .map(|p| {
                if *p == "*" {
                    PathSegment::All
                } else if let Ok(i) = p.parse::<usize>() {
                    PathSegment::Index(i)
                } else {
                    PathSegment::Key((*p).to_string())
                }
            })
            .collect();
        Ok(Self {
            text: text.to_string(),
            segments,
        })
    }

    /// Whether the path selects several values.
    pub fn has_wildcard(&self) -> bool {
        self.segments.contains(&PathSegment::All)
    }

    /// Numbers selected by the path in `value`.
    pub fn select(&self, value: &serde_json::Value) -> Result<Vec<f64>, PathError> {
        let mut current: Vec<(&serde_json::Value, String)> = vec![(value, String::new())];
        for seg in &self.segments {
            let mut next = Vec::new();
            for (v, at) in current {
                match seg {
                    PathSegment::Key(k) => match v.get(k.as_str()) {
                        Some(child) => next.push((child, join(&at, k))),
                        None => {
                            let known = match v.as_object() {
                                Some(o) => {
                                    let mut keys: Vec<&str> =
                                        o.keys().map(|s| s.as_str()).collect();
                                    keys.sort_unstable();
                                    let hint = crate::suggest::closest(k, &keys)
                                        .map(|c| format!("did you mean `{c}`? "))
                                        .unwrap_or_default();
                                    format!(" ({hint}members: {})", keys.join(", "))
                                }
                                None => String::new(),
                            };
                            let place = if at.is_empty() {
                                "at the top level".to_string()
                            } else {
                                format!("at `{at}`")
                            };
                            return Err(PathError::missing(format!(
                                "`{}`: no member `{k}` {place}{known}",
                                self.text
                            )));
                        }
                    },
                    PathSegment::Index(i) => {
                        if let Some(child) = v.as_array().and_then(|a| a.get(*i)) {
                            next.push((child, join(&at, &i.to_string())));
                        } else if let Some(child) = v.get(i.to_string().as_str()) {
                            next.push((child, join(&at, &i.to_string())));
                        } else {
                            let len = v.as_array().map(|a| a.len()).unwrap_or(0);
                            return Err(PathError::missing(format!(
                                "`{}`: no element {i} at `{at}` (array of {len})",
                                self.text
                            )));
                        }
                    }
                    PathSegment::All => match v {
                        serde_json::Value::Array(a) => {
                            for (i, child) in a.iter().enumerate() {
                                next.push((child, join(&at, &i.to_string())));
                            }
                        }
                        serde_json::Value::Object(o) => {
                            let mut keys: Vec<&String> = o.keys().collect();
                            keys.sort();
                            for k in keys {
                                next.push((&o[k], join(&at, k)));
                            }
                        }
                        _ => {
                            return Err(PathError::missing(format!(
                                "`{}`: `*` at `{at}` is not an array",
                                self.text
                            )));
                        }
                    },
                }
            }
            current = next;
        }
        current
            .into_iter()
            .map(|(v, at)| {
                v.as_f64().ok_or_else(|| {
                    let message = format!("`{}`: value at `{at}` is not a number ({v})", self.text);
                    // A null is a number the run could not compute (NaN).
                    if v.is_null() {
                        PathError::value(message)
                    } else {
                        PathError::missing(message)
                    }
                })
            })
            .collect()
    }
}

fn join(at: &str, k: &str) -> String {
    if at.is_empty() {
        k.to_string()
    } else {
        format!("{at}.{k}")
    }
}

impl Aggregate {
    /// Applies the aggregate (errors on an empty selection).
    pub fn apply(self, values: &[f64]) -> Result<f64, String> {
        if values.is_empty() {
            return Err("the path selected no values".into());
        }
        Ok(match self {
            Aggregate::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Aggregate::Min => values.iter().copied().fold(f64::INFINITY, f64::min),
            Aggregate::Mean => values.iter().sum::<f64>() / values.len() as f64,
            Aggregate::Sum => values.iter().sum(),
        })
    }
}

/// Where a response's value comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ResponseSource {
    /// A number (or an aggregate of numbers) from the run's JSON.
    Path {
        path: ResponsePath,
        aggregate: Option<Aggregate>,
        /// Time window `[from_s, to_s]` the run's metrics are computed over.
        window: Option<[f64; 2]>,
    },
    /// An expression over other responses.
    Expr(Expr),
}

/// Extracts one path response from a run's JSON.
pub fn extract(
    path: &ResponsePath,
    aggregate: Option<Aggregate>,
    json: &serde_json::Value,
) -> Result<f64, PathError> {
    let values = path.select(json)?;
    let value = match aggregate {
        Some(a) => a.apply(&values).map_err(PathError::value)?,
        None => {
            if values.len() != 1 {
                return Err(PathError::missing(format!(
                    "`{}` selects {} values: give `aggregate = \"max\"|\"min\"|\"mean\"|\"sum\"`",
                    path.text,
                    values.len()
                )));
            }
            values[0]
        }
    };
    if !value.is_finite() {
        return Err(PathError::value(format!(
            "`{}` is not finite ({value})",
            path.text
        )));
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_and_aggregates() {
        let j = serde_json::json!({
            "tyres": [{"name": "fl", "dlc": 0.1, "p2p_n": 5.0}, {"name": "fr", "dlc": 0.3, "p2p_n": 7.0}],
            "metrics": {"comfort": {"sprung": {"weighted_rms_mps2": 0.42}}}
        });
        let p = ResponsePath::parse("tyres.1.p2p_n").unwrap();
        assert_eq!(extract(&p, None, &j).unwrap(), 7.0);
        let p = ResponsePath::parse("/tyres/0/p2p_n").unwrap();
        assert_eq!(extract(&p, None, &j).unwrap(), 5.0);
        let p = ResponsePath::parse("tyres.*.dlc").unwrap();
        assert!(extract(&p, None, &j).is_err());
        assert!((extract(&p, Some(Aggregate::Mean), &j).unwrap() - 0.2).abs() < 1e-15);
        assert_eq!(extract(&p, Some(Aggregate::Max), &j).unwrap(), 0.3);
        let p = ResponsePath::parse("metrics.comfort.sprung.weighted_rms_mps2").unwrap();
        assert_eq!(extract(&p, None, &j).unwrap(), 0.42);
        let p = ResponsePath::parse("tyres.0.name").unwrap();
        let e = extract(&p, None, &j).unwrap_err();
        assert!(e.message.contains("not a number") && e.missing, "{e:?}");
        let p = ResponsePath::parse("tyres.5.dlc").unwrap();
        let e = extract(&p, None, &j).unwrap_err();
        assert!(e.message.contains("no element 5") && e.missing, "{e:?}");
        let p = ResponsePath::parse("tyres.0.p2p").unwrap();
        assert!(extract(&p, None, &j).unwrap_err().missing);
        // A value the run could not compute is not a mistake in the path.
        let nan = serde_json::json!({"tyres": [{"p2p_n": null}]});
        let p = ResponsePath::parse("tyres.0.p2p_n").unwrap();
        assert!(!extract(&p, None, &nan).unwrap_err().missing);
        assert!(ResponsePath::parse("a..b").is_err());
    }
}
