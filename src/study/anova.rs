//! Regression analysis of designs in coded units: effects, standardised
//! effects (Pareto), ANOVA with adjusted sums of squares, Lenth's pseudo
//! standard error for unreplicated designs, backward stepwise removal that
//! keeps the model hierarchical, coefficients, R² and adjusted R².
//!
//! The model is `y = b0 + Σ b_t Π_{i∈t} x_i` over the terms `t`, fitted by
//! least squares (SVD, so unbalanced data from failed points still work). For
//! ±1 coding the effect of a term is `2 b_t`. A one-degree-of-freedom term's
//! adjusted (type III) sum of squares is `b_t² / [(XᵀX)⁻¹]_tt`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor, StudentsT};

use super::design::Term;
use super::file::AnalysisSettings;

/// A least-squares fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    pub terms: Vec<Term>,
    /// Intercept first, then one per term.
    pub coefficients: Vec<f64>,
    /// Standard errors of the coefficients (None without error degrees of freedom).
    pub std_errors: Vec<Option<f64>>,
    /// Adjusted sum of squares of each term.
    pub adj_ss: Vec<f64>,
    pub n: usize,
    pub sse: f64,
    pub sst: f64,
    pub df_error: usize,
}

impl Fit {
    /// Mean square error (None without error degrees of freedom).
    pub fn mse(&self) -> Option<f64> {
        (self.df_error > 0).then(|| self.sse / self.df_error as f64)
    }
    /// R², in [0, 1]. A model of the constant alone explains nothing: 0
    /// exactly (its SSE is the total SS, up to rounding, which would make
    /// it −2e-16).
    pub fn r2(&self) -> f64 {
        if self.terms.is_empty() && self.sst > 0.0 {
            0.0
        } else if self.sst > 0.0 {
            (1.0 - self.sse / self.sst).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }
    /// Adjusted R² (negative for a model that explains less than its
    /// terms cost; 0 for the constant alone).
    pub fn r2_adj(&self) -> Option<f64> {
        let mse = self.mse()?;
        if self.n < 2 || self.sst <= 0.0 {
            return None;
        }
        if self.terms.is_empty() {
            return Some(0.0);
        }
        Some(1.0 - mse / (self.sst / (self.n - 1) as f64))
    }
    /// Prediction at a coded point.
    pub fn predict(&self, coded: &[f64]) -> f64 {
        self.coefficients[0]
            + self
                .terms
                .iter()
                .zip(&self.coefficients[1..])
                .map(|(t, b)| b * t.column(coded))
                .sum::<f64>()
    }
}

/// Least-squares fit of `terms` to observations (`coded[i]`, `ys[i]`).
pub fn fit(terms: &[Term], coded: &[Vec<f64>], ys: &[f64]) -> Result<Fit, String> {
    let n = ys.len();
    let p = terms.len() + 1;
    if n < p {
        return Err(format!("{n} observations for {p} coefficients"));
    }
    let x = DMatrix::from_fn(n, p, |i, j| {
        if j == 0 {
            1.0
        } else {
            terms[j - 1].column(&coded[i])
        }
    });
    let y = DVector::from_column_slice(ys);
    let svd = x.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let eps = smax * 1e-10 * (n.max(p) as f64);
    if let Some(j) = svd.singular_values.iter().position(|&s| s <= eps) {
        let _ = j;
        return Err(format!(
            "the model is not estimable: its columns are linearly dependent (aliased terms or too few distinct points; rank {} < {p})",
            svd.rank(eps)
        ));
    }
    let beta = svd
        .solve(&y, eps)
        .map_err(|e| format!("least squares failed: {e}"))?;
    let residual = &y - &x * &beta;
    // An exact fit leaves only rounding noise (~1e-32 y²): call it zero, so
    // F is infinite rather than a meaningless 1e30.
    let raw_sse = residual.norm_squared();
    let sse = if raw_sse <= 1e-24 * y.norm_squared() {
        0.0
    } else {
        raw_sse
    };
    let mean = y.mean();
    let sst = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>();
    // (XᵀX)⁻¹ = V Σ⁻² Vᵀ.
    let v_t = svd.v_t.as_ref().ok_or("SVD without V")?;
    let inv_diag: Vec<f64> = (0..p)
        .map(|j| {
            (0..p)
                .map(|r| {
                    v_t[(r, j)] * v_t[(r, j)] / (svd.singular_values[r] * svd.singular_values[r])
                })
                .sum()
        })
        .collect();
    let df_error = n - p;
    let mse = (df_error > 0).then(|| sse / df_error as f64);
    let std_errors = inv_diag
        .iter()
        .map(|c| mse.map(|m| (m * c).sqrt()))
        .collect();
    let adj_ss = (1..p).map(|j| beta[j] * beta[j] / inv_diag[j]).collect();
    Ok(Fit {
        terms: terms.to_vec(),
        coefficients: beta.iter().copied().collect(),
        std_errors,
        adj_ss,
        n,
        sse: sse.max(0.0),
        sst,
        df_error,
    })
}

/// One row of an ANOVA table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnovaRow {
    pub source: String,
    pub df: usize,
    pub adj_ss: f64,
    pub adj_ms: Option<f64>,
    pub f: Option<f64>,
    pub p: Option<f64>,
}

/// ANOVA table and model summary of one fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSummary {
    pub terms: Vec<String>,
    pub term_names: Vec<String>,
    pub fit: Fit,
    pub anova: Vec<AnovaRow>,
    /// Coefficient table: term, coefficient, SE, t, p (intercept first).
    pub coefficients: Vec<CoefficientRow>,
    /// sqrt(MSE).
    pub s: Option<f64>,
    pub r2: f64,
    pub r2_adj: Option<f64>,
}

/// One coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoefficientRow {
    pub term: String,
    pub name: String,
    /// Effect = 2 × coefficient (None for the intercept).
    pub effect: Option<f64>,
    pub coefficient: f64,
    pub std_error: Option<f64>,
    pub t: Option<f64>,
    pub p: Option<f64>,
}

/// A standardised effect in the Pareto chart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoRow {
    pub term: String,
    pub name: String,
    pub effect: f64,
    /// Effect divided by its standard error (or by Lenth's PSE); NaN (null
    /// in JSON) when there is no PSE to divide by.
    pub standardized: f64,
    pub p: Option<f64>,
}

/// Lenth's method for unreplicated designs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lenth {
    /// Pseudo standard error of the effects.
    pub pse: f64,
    /// Degrees of freedom (m / 3).
    pub df: f64,
    /// Margin of error `t(0.975, m/3) · PSE`.
    pub margin_of_error: f64,
    /// Simultaneous margin of error `t((1 + 0.95^(1/m))/2, m/3) · PSE`.
    pub simultaneous_margin_of_error: f64,
}

/// A step of the backward removal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemovalStep {
    pub term: String,
    pub name: String,
    /// p-value at removal (None when pooled from a saturated model).
    pub p: Option<f64>,
    pub reason: String,
}

/// Analysis of one response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseAnalysis {
    pub response: String,
    pub observations: usize,
    /// The full model.
    pub full: ModelSummary,
    /// Standardised effects of the full model, largest first.
    pub pareto: Vec<ParetoRow>,
    /// Reference value of the Pareto chart (|standardised effect| beyond it is significant).
    pub pareto_reference: Option<f64>,
    /// How the effects were standardised.
    pub pareto_method: String,
    pub lenth: Option<Lenth>,
    /// Backward removal steps (empty without stepwise).
    pub removed: Vec<RemovalStep>,
    /// The model after stepwise removal (= the full model without stepwise).
    pub reduced: ModelSummary,
}

fn t_two_sided_p(t: f64, df: f64) -> Option<f64> {
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    Some((2.0 * dist.sf(t.abs())).min(1.0))
}

fn t_quantile(prob: f64, df: f64) -> Option<f64> {
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    Some(dist.inverse_cdf(prob))
}

fn f_p(f: f64, df1: f64, df2: f64) -> Option<f64> {
    if !f.is_finite() {
        return Some(0.0);
    }
    let dist = FisherSnedecor::new(df1, df2).ok()?;
    Some(dist.sf(f))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        return 0.0;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Lenth's pseudo standard error of `effects`.
pub fn lenth(effects: &[f64]) -> Option<Lenth> {
    let m = effects.len();
    if m < 2 {
        return None;
    }
    let mut abs: Vec<f64> = effects.iter().map(|e| e.abs()).collect();
    let s0 = 1.5 * median(&mut abs);
    let mut trimmed: Vec<f64> = effects
        .iter()
        .map(|e| e.abs())
        .filter(|&a| a < 2.5 * s0)
        .collect();
    let pse = 1.5 * median(&mut trimmed);
    let df = m as f64 / 3.0;
    let me = t_quantile(0.975, df)? * pse;
    let gamma = (1.0 + 0.95f64.powf(1.0 / m as f64)) / 2.0;
    let sme = t_quantile(gamma, df)? * pse;
    Some(Lenth {
        pse,
        df,
        margin_of_error: me,
        simultaneous_margin_of_error: sme,
    })
}

/// Sum of squares of pure error: replicated points (identical coded rows).
fn pure_error(coded: &[Vec<f64>], ys: &[f64]) -> (f64, usize) {
    let mut groups: Vec<(Vec<u64>, Vec<f64>)> = Vec::new();
    for (c, &y) in coded.iter().zip(ys) {
        let key: Vec<u64> = c.iter().map(|x| x.to_bits()).collect();
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => g.1.push(y),
            None => groups.push((key, vec![y])),
        }
    }
    let mut ss = 0.0;
    for (_, g) in &groups {
        let m = g.iter().sum::<f64>() / g.len() as f64;
        ss += g.iter().map(|y| (y - m) * (y - m)).sum::<f64>();
    }
    (ss, ys.len() - groups.len())
}

/// Fits `terms` and builds the ANOVA table and coefficient table.
pub fn summarize(
    terms: &[Term],
    factor_names: &[String],
    coded: &[Vec<f64>],
    ys: &[f64],
) -> Result<ModelSummary, String> {
    let fit = fit(terms, coded, ys)?;
    let mse = fit.mse();
    let df_e = fit.df_error as f64;
    let row = |source: String, df: usize, ss: f64| {
        let ms = (df > 0).then(|| ss / df as f64);
        let f = match (ms, mse) {
            (Some(ms), Some(mse)) if mse > 0.0 => Some(ms / mse),
            (Some(ms), Some(_)) if ms > 0.0 => Some(f64::INFINITY),
            _ => None,
        };
        let p = f.and_then(|f| f_p(f, df as f64, df_e));
        AnovaRow {
            source,
            df,
            adj_ss: ss,
            adj_ms: ms,
            f,
            p,
        }
    };
    let mut anova = Vec::new();
    let model_ss = (fit.sst - fit.sse).max(0.0);
    anova.push(row("Model".into(), terms.len(), model_ss));
    // Groups by order (Linear, 2-way, ...): extra sum of squares of dropping the group.
    let max_order = terms.iter().map(|t| t.order()).max().unwrap_or(0);
    for order in 1..=max_order {
        let group: Vec<Term> = terms
            .iter()
            .copied()
            .filter(|t| t.order() == order)
            .collect();
        if group.is_empty() {
            continue;
        }
        let rest: Vec<Term> = terms
            .iter()
            .copied()
            .filter(|t| t.order() != order)
            .collect();
        let ss = if group.len() == 1 {
            let j = terms.iter().position(|t| *t == group[0]).unwrap_or(0);
            fit.adj_ss[j]
        } else {
            match self::fit(&rest, coded, ys) {
                Ok(f) => (f.sse - fit.sse).max(0.0),
                Err(_) => f64::NAN,
            }
        };
        let label = match order {
            1 => "  Linear".to_string(),
            o => format!("  {o}-Way Interactions"),
        };
        anova.push(row(label, group.len(), ss));
        for t in group {
            let j = terms.iter().position(|u| *u == t).unwrap_or(0);
            anova.push(row(
                format!("    {}", t.names(factor_names)),
                1,
                fit.adj_ss[j],
            ));
        }
    }
    let mut error = row("Error".into(), fit.df_error, fit.sse);
    error.f = None;
    error.p = None;
    anova.push(error);
    let (ss_pe, df_pe) = pure_error(coded, ys);
    if df_pe > 0 && fit.df_error > df_pe {
        let df_lof = fit.df_error - df_pe;
        let ss_lof = (fit.sse - ss_pe).max(0.0);
        let ms_lof = ss_lof / df_lof as f64;
        let ms_pe = ss_pe / df_pe as f64;
        let f = if ms_pe > 0.0 {
            Some(ms_lof / ms_pe)
        } else {
            None
        };
        let p = f.and_then(|f| f_p(f, df_lof as f64, df_pe as f64));
        anova.push(AnovaRow {
            source: "  Lack-of-Fit".into(),
            df: df_lof,
            adj_ss: ss_lof,
            adj_ms: Some(ms_lof),
            f,
            p,
        });
        anova.push(AnovaRow {
            source: "  Pure Error".into(),
            df: df_pe,
            adj_ss: ss_pe,
            adj_ms: Some(ms_pe),
            f: None,
            p: None,
        });
    }
    anova.push(AnovaRow {
        source: "Total".into(),
        df: fit.n - 1,
        adj_ss: fit.sst,
        adj_ms: None,
        f: None,
        p: None,
    });

    let coef_scale = fit.coefficients.iter().fold(0.0f64, |m, b| m.max(b.abs()));
    let mut coefficients = Vec::new();
    for j in 0..=terms.len() {
        let (term, name, effect) = if j == 0 {
            ("Constant".to_string(), "Constant".to_string(), None)
        } else {
            let t = terms[j - 1];
            (
                t.letters(),
                t.names(factor_names),
                Some(2.0 * fit.coefficients[j]),
            )
        };
        let se = fit.std_errors[j];
        let b = fit.coefficients[j];
        // An exact fit (SE = 0): a coefficient at rounding level is zero (p = 1),
        // any other is infinitely significant (p = 0).
        let (t, p) = match se {
            Some(se) if se > 0.0 => {
                let t = b / se;
                (Some(t), t_two_sided_p(t, df_e))
            }
            Some(_) if b.abs() <= 1e-10 * coef_scale => (Some(0.0), Some(1.0)),
            Some(_) => (Some(f64::INFINITY * b.signum()), Some(0.0)),
            None => (None, None),
        };
        coefficients.push(CoefficientRow {
            term,
            name,
            effect,
            coefficient: fit.coefficients[j],
            std_error: se,
            t,
            p,
        });
    }
    Ok(ModelSummary {
        terms: terms.iter().map(|t| t.letters()).collect(),
        term_names: terms.iter().map(|t| t.names(factor_names)).collect(),
        s: mse.map(f64::sqrt),
        r2: fit.r2(),
        r2_adj: fit.r2_adj(),
        anova,
        coefficients,
        fit,
    })
}

/// Full analysis of one response: full model, Pareto, stepwise, reduced model.
pub fn analyse(
    response: &str,
    terms: &[Term],
    factor_names: &[String],
    coded: &[Vec<f64>],
    ys: &[f64],
    settings: &AnalysisSettings,
) -> Result<ResponseAnalysis, String> {
    // Effects of round-off would get p-values and an R² of 100 %.
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| {
            (lo.min(y), hi.max(y))
        });
    if ys.len() > 1 && hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        return Err(format!(
            "the response is constant ({lo:?} at every point): no factor changes it"
        ));
    }
    let full = summarize(terms, factor_names, coded, ys)?;
    let effects: Vec<f64> = full.fit.coefficients[1..].iter().map(|b| 2.0 * b).collect();
    let (pareto_unsorted, reference, method, lenth_info) = if full.fit.df_error > 0 {
        let df = full.fit.df_error as f64;
        let rows: Vec<ParetoRow> = full.coefficients[1..]
            .iter()
            .map(|c| ParetoRow {
                term: c.term.clone(),
                name: c.name.clone(),
                effect: c.effect.unwrap_or(0.0),
                standardized: c.t.unwrap_or(if c.coefficient == 0.0 {
                    0.0
                } else {
                    f64::INFINITY * c.coefficient.signum()
                }),
                p: c.p,
            })
            .collect();
        let reference = t_quantile(1.0 - settings.alpha / 2.0, df);
        (
            rows,
            reference,
            format!("t = effect / SE(effect), {} error DF", full.fit.df_error),
            None,
        )
    } else {
        let l = lenth(&effects);
        let rows: Vec<ParetoRow> = full.coefficients[1..]
            .iter()
            .map(|c| {
                let e = c.effect.unwrap_or(0.0);
                let (st, p) = match &l {
                    Some(l) if l.pse > 0.0 => (e / l.pse, t_two_sided_p(e / l.pse, l.df)),
                    // No PSE (too few effects, or all but one zero): no
                    // standard to measure by; shown as `-`, null in JSON.
                    _ => (f64::NAN, None),
                };
                ParetoRow {
                    term: c.term.clone(),
                    name: c.name.clone(),
                    effect: e,
                    standardized: st,
                    p,
                }
            })
            .collect();
        let reference = l
            .as_ref()
            .and_then(|l| (l.pse > 0.0).then(|| l.margin_of_error / l.pse));
        (
            rows,
            reference,
            "effect / Lenth's PSE (unreplicated, no error DF)".to_string(),
            l,
        )
    };
    let mut pareto = pareto_unsorted;
    // Largest first; without standardised values, by the effects' size.
    let size = |r: &ParetoRow| {
        if r.standardized.is_nan() {
            r.effect.abs()
        } else {
            r.standardized.abs()
        }
    };
    pareto.sort_by(|a, b| size(b).total_cmp(&size(a)).then(a.term.cmp(&b.term)));

    let mut removed = Vec::new();
    let mut model: Vec<Term> = terms.to_vec();
    let reduced = if settings.stepwise {
        let removable = |model: &[Term], t: Term| !model.iter().any(|u| t.is_contained_in(*u));
        // A saturated model has no error: pool the smallest removable effect first.
        let mut current = full.clone();
        while current.fit.df_error == 0 && !model.is_empty() {
            let (j, _) = model
                .iter()
                .enumerate()
                .filter(|(_, t)| removable(&model, **t))
                .map(|(j, _)| (j, current.fit.coefficients[j + 1].abs()))
                .min_by(|a, b| {
                    a.1.total_cmp(&b.1)
                        .then(model[b.0].order().cmp(&model[a.0].order()))
                })
                .ok_or("no removable term")?;
            let t = model.remove(j);
            removed.push(RemovalStep {
                term: t.letters(),
                name: t.names(factor_names),
                p: None,
                reason: "saturated model: the smallest effect not inside a remaining interaction pooled into error".into(),
            });
            current = summarize(&model, factor_names, coded, ys)?;
        }
        loop {
            let candidate = model
                .iter()
                .enumerate()
                .filter(|(_, t)| removable(&model, **t))
                .filter_map(|(j, _)| current.coefficients[j + 1].p.map(|p| (j, p)))
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
            match candidate {
                Some((j, p)) if p > settings.alpha => {
                    let t = model.remove(j);
                    removed.push(RemovalStep {
                        term: t.letters(),
                        name: t.names(factor_names),
                        p: Some(p),
                        reason: format!("p = {p:.4} > alpha = {}", settings.alpha),
                    });
                    current = summarize(&model, factor_names, coded, ys)?;
                }
                _ => break,
            }
        }
        current
    } else {
        full.clone()
    };
    Ok(ResponseAnalysis {
        response: response.to_string(),
        observations: ys.len(),
        full,
        pareto,
        pareto_reference: reference,
        pareto_method: method,
        lenth: lenth_info,
        removed,
        reduced,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lenth_pse_textbook() {
        // Lenth (1989): s0 = 1.5 median|c|, PSE = 1.5 median{|c| < 2.5 s0}.
        let effects = [10.0, -1.0, 0.5, 2.0, -0.25, 0.75, 1.5];
        let l = lenth(&effects).unwrap();
        // median |c| = 0.75 -> s0 = 1.125; keep |c| < 2.8125: 1, .5, 2, .25, .75, 1.5 -> median 0.875.
        assert!((l.pse - 1.5 * 0.875).abs() < 1e-12);
        assert!((l.df - 7.0 / 3.0).abs() < 1e-12);
    }
}
