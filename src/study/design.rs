//! Designs of experiments: one-at-a-time scaling, full factorials,
//! two-level fractional factorials with generators (defining relation,
//! resolution, alias structure) and seeded Latin hypercubes.
//!
//! Factors are lettered `A, B, C, ...` in study-file order (skipping `I`, which
//! denotes the identity in defining relations). Points are in standard
//! (Yates) order: the first factor changes fastest.

use rand::Rng;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::file::{DesignSpec, Factor};

/// Letters naming factors in words such as `ABC`.
pub const LETTERS: &[u8] = b"ABCDEFGHJKLMNOPQRSTUVWXYZ";

/// Kind of design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DesignKind {
    OneAtATime,
    FullFactorial,
    FractionalFactorial,
    LatinHypercube,
}

impl DesignKind {
    pub fn label(self) -> &'static str {
        match self {
            DesignKind::OneAtATime => "one-at-a-time",
            DesignKind::FullFactorial => "full factorial",
            DesignKind::FractionalFactorial => "fractional factorial",
            DesignKind::LatinHypercube => "Latin hypercube",
        }
    }
}

/// A model term: a set of factors as a bit mask (bit i = factor i);
/// `{A}` is a main effect, `{A, B}` a two-factor interaction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Term(pub u32);

impl Term {
    /// Number of factors in the term.
    pub fn order(self) -> u32 {
        self.0.count_ones()
    }
    /// Indices of the factors in the term, ascending (without allocating:
    /// the desirability optimiser evaluates fitted models on grids of ~10⁵
    /// points).
    pub fn factors(self) -> impl Iterator<Item = usize> {
        let mut bits = self.0;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let i = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                i
            })
        })
    }
    /// Letters, e.g. `AB`.
    pub fn letters(self) -> String {
        self.factors().map(letter).collect()
    }
    /// Factor names joined by `*`, e.g. `k_s*c_s`.
    pub fn names(self, factors: &[String]) -> String {
        self.factors()
            .map(|i| factors.get(i).map(String::as_str).unwrap_or("?"))
            .collect::<Vec<_>>()
            .join("*")
    }
    /// Whether `self` ⊂ `other` strictly.
    pub fn is_contained_in(self, other: Term) -> bool {
        self != other && self.0 & other.0 == self.0
    }
    /// Value of the term's column for a coded point (product of coded values).
    pub fn column(self, coded: &[f64]) -> f64 {
        self.factors().map(|i| coded[i]).product()
    }
}

/// Letter of factor `i`.
pub fn letter(i: usize) -> char {
    LETTERS.get(i).map(|&b| b as char).unwrap_or('?')
}

fn letter_index(c: char) -> Option<usize> {
    LETTERS
        .iter()
        .position(|&b| b as char == c.to_ascii_uppercase())
}

/// A generator `D = ABC` (or `D = -ABC`) of a fractional factorial.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Generator {
    /// The generated factor.
    pub factor: usize,
    /// The product of base factors it equals.
    pub word: Term,
    /// -1 for `D = -ABC`.
    pub sign: i8,
}

impl Generator {
    /// Parses `D = ABC` for a study of `k` factors.
    pub fn parse(text: &str, k: usize) -> Result<Generator, String> {
        let bad = |why: &str| format!("generator `{text}`: {why} (expected e.g. \"D = ABC\")");
        let (lhs, rhs) = text.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let lhs = lhs.trim();
        let mut rhs = rhs.trim();
        let mut sign = 1;
        if let Some(r) = rhs.strip_prefix('-') {
            sign = -1;
            rhs = r.trim();
        } else if let Some(r) = rhs.strip_prefix('+') {
            rhs = r.trim();
        }
        let mut chars = lhs.chars();
        let factor = match (chars.next(), chars.next()) {
            (Some(c), None) => {
                letter_index(c).ok_or_else(|| bad("left side must be one factor letter"))?
            }
            _ => return Err(bad("left side must be one factor letter")),
        };
        let mut word = 0u32;
        for c in rhs.chars().filter(|c| !c.is_whitespace()) {
            let i = letter_index(c).ok_or_else(|| bad(&format!("`{c}` is not a factor letter")))?;
            if i >= k {
                return Err(bad(&format!(
                    "`{c}` is factor {} but the study has {}",
                    i + 1,
                    factor_count(k)
                )));
            }
            if word >> i & 1 == 1 {
                return Err(bad(&format!("`{c}` appears twice")));
            }
            word |= 1 << i;
        }
        if factor >= k {
            return Err(bad(&format!(
                "`{}` is factor {} but the study has {}",
                letter(factor),
                factor + 1,
                factor_count(k)
            )));
        }
        if word.count_ones() < 2 {
            return Err(bad("the word needs at least two factors"));
        }
        if word >> factor & 1 == 1 {
            return Err(bad("the generated factor appears in its own word"));
        }
        Ok(Generator {
            factor,
            word: Term(word),
            sign,
        })
    }

    /// `D = ABC` with sign.
    pub fn text(&self) -> String {
        format!(
            "{} = {}{}",
            letter(self.factor),
            if self.sign < 0 { "-" } else { "" },
            self.word.letters()
        )
    }
}

/// Checks that generators define a fraction of `k` factors in which no two
/// main effects are aliased (resolution III or more); on a problem, the
/// index of the generator at fault and what is wrong.
pub fn check_generators(generators: &[Generator], k: usize) -> Result<(), (usize, String)> {
    let generated: Vec<usize> = generators.iter().map(|g| g.factor).collect();
    for (i, g) in generators.iter().enumerate() {
        if generated[..i].contains(&g.factor) {
            return Err((i, format!("factor {} is generated twice", letter(g.factor))));
        }
        for f in g.word.factors() {
            if generated.contains(&f) {
                return Err((
                    i,
                    format!(
                        "generator `{}` uses the generated factor {}: words may use only base factors",
                        g.text(),
                        letter(f)
                    ),
                ));
            }
        }
    }
    if generators.len() >= k {
        return Err((
            generators.len().saturating_sub(1),
            format!(
                "{} generators for {k} factors: need fewer generators than factors",
                generators.len()
            ),
        ));
    }
    // Words of two or more base factors, each with its own generated
    // factor: a product of generators is at least as long as the number
    // of generators in it, so the only words shorter than three are those
    // of two generators with the same word (I = CD).
    let base: String = (0..k)
        .filter(|i| !generated.contains(i))
        .map(letter)
        .collect();
    let b = base.len() as u32;
    for (i, g) in generators.iter().enumerate() {
        let Some(h) = generators[..i].iter().find(|h| h.word == g.word) else {
            continue;
        };
        let pair = Term(1 << h.factor | 1 << g.factor);
        let sign = if h.sign * g.sign < 0 { "-" } else { "" };
        // Words of at least two of the b base factors: 2^b - 1 - b.
        let most = (1usize << b) - 1 - b as usize;
        let fewer = if generators.len() > most {
            format!(
                "; with {b} base factors ({} runs) at most {most} generator{} can, so use fewer generators",
                1usize << b,
                if most == 1 { "" } else { "s" }
            )
        } else {
            String::new()
        };
        let mut letters = pair.factors().map(letter);
        let (x, y) = (letters.next().unwrap_or('?'), letters.next().unwrap_or('?'));
        let base_list: Vec<String> = base.chars().map(String::from).collect();
        return Err((
            i,
            format!(
                "generators `{}` and `{}` give resolution II: the main effects {x} and {y} would be aliased (I = {sign}{}) and could not be told apart. Generators must give resolution III or more: give each generated factor a different word of the base factors {}{fewer}",
                h.text(),
                g.text(),
                pair.letters(),
                base_list.join(", ")
            ),
        ));
    }
    Ok(())
}

/// A word of the defining relation, with its sign: `I = ABCD`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Word {
    pub term: Term,
    pub sign: i8,
}

/// One alias chain: the estimated term and everything confounded with it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AliasChain {
    /// The term the model estimates (lowest order member of the chain).
    pub term: Term,
    /// The other members, with the sign relating them to `term`.
    pub aliases: Vec<Word>,
}

impl AliasChain {
    /// `A + BCD` style text.
    pub fn text(&self) -> String {
        let mut s = self.term.letters();
        for a in &self.aliases {
            s.push_str(if a.sign < 0 { " - " } else { " + " });
            s.push_str(&a.term.letters());
        }
        s
    }
}

/// Structure of a fractional factorial 2^(k-p).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FractionInfo {
    pub k: usize,
    pub p: usize,
    pub generators: Vec<String>,
    /// All words of the defining relation (products of the generators).
    pub defining_relation: Vec<Word>,
    /// Length of the shortest word.
    pub resolution: u32,
    /// One chain per estimable effect, by order then letters.
    pub alias_chains: Vec<AliasChain>,
}

impl FractionInfo {
    /// `I = ABCD = ...`.
    pub fn defining_relation_text(&self) -> String {
        let mut s = String::from("I");
        for w in &self.defining_relation {
            s.push_str(" = ");
            if w.sign < 0 {
                s.push('-');
            }
            s.push_str(&w.term.letters());
        }
        s
    }

    /// Roman numeral of the resolution.
    pub fn resolution_roman(&self) -> String {
        roman(self.resolution)
    }

    /// The chain containing `term`, if any.
    pub fn chain_of(&self, term: Term) -> Option<&AliasChain> {
        self.alias_chains
            .iter()
            .find(|c| c.term == term || c.aliases.iter().any(|a| a.term == term))
    }
}

fn roman(n: u32) -> String {
    const TABLE: [(u32, &str); 9] = [
        (100, "C"),
        (90, "XC"),
        (50, "L"),
        (40, "XL"),
        (10, "X"),
        (9, "IX"),
        (5, "V"),
        (4, "IV"),
        (1, "I"),
    ];
    let mut n = n;
    let mut s = String::new();
    for (v, r) in TABLE {
        while n >= v {
            s.push_str(r);
            n -= v;
        }
    }
    s
}

/// Defining relation, resolution and alias chains of the fraction defined by
/// `generators` over `k` factors.
pub fn fraction_info(generators: &[Generator], k: usize) -> FractionInfo {
    let p = generators.len();
    // Each generator D = s·ABC gives the word I = s·ABCD.
    let gen_words: Vec<(u32, i8)> = generators
        .iter()
        .map(|g| (g.word.0 | 1 << g.factor, g.sign))
        .collect();
    let mut words = Vec::new();
    for subset in 1u32..(1 << p) {
        let mut w = 0u32;
        let mut s = 1i8;
        for (j, gw) in gen_words.iter().enumerate() {
            if subset >> j & 1 == 1 {
                w ^= gw.0;
                s *= gw.1;
            }
        }
        words.push(Word {
            term: Term(w),
            sign: s,
        });
    }
    words.sort_by_key(|w| (w.term.order(), w.term.letters()));
    let resolution = words
        .iter()
        .map(|w| w.term.order())
        .min()
        .unwrap_or(k as u32 + 1);
    // Alias chains: the coset of each effect under the words.
    let mut seen = vec![false; 1 << k];
    seen[0] = true;
    for w in &words {
        seen[w.term.0 as usize] = true;
    }
    let mut all: Vec<u32> = (1u32..(1 << k)).collect();
    all.sort_by_key(|&t| (t.count_ones(), Term(t).letters()));
    let mut chains = Vec::new();
    for t in all {
        if seen[t as usize] {
            continue;
        }
        let mut aliases: Vec<Word> = words
            .iter()
            .map(|w| Word {
                term: Term(t ^ w.term.0),
                sign: w.sign,
            })
            .collect();
        aliases.sort_by_key(|w| (w.term.order(), w.term.letters()));
        for a in &aliases {
            seen[a.term.0 as usize] = true;
        }
        seen[t as usize] = true;
        chains.push(AliasChain {
            term: Term(t),
            aliases,
        });
    }
    FractionInfo {
        k,
        p,
        generators: generators.iter().map(Generator::text).collect(),
        defining_relation: words,
        resolution,
        alias_chains: chains,
    }
}

/// A generated design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    pub kind: DesignKind,
    /// Factor values of each point in natural units.
    pub points: Vec<Vec<f64>>,
    /// The points in coded units (-1 = low, +1 = high), for analysis.
    pub coded: Option<Vec<Vec<f64>>>,
    /// Short description of each point (one-at-a-time: `k_s x 0.5`).
    pub labels: Vec<String>,
    /// Fractional factorial structure.
    pub fraction: Option<FractionInfo>,
    /// Terms of the full model the analysis fits (empty = no analysis).
    pub model_terms: Vec<Term>,
    /// Remarks on the design (why there is no analysis, ...).
    pub notes: Vec<String>,
}

/// Builds the design of `spec` for `factors`; `max_order` limits the model's
/// interaction order.
pub fn generate(
    spec: &DesignSpec,
    factors: &[Factor],
    max_order: Option<usize>,
) -> Result<Design, String> {
    let k = factors.len();
    let max_order = max_order.unwrap_or(k).min(k) as u32;
    let bounds = |f: &Factor| {
        f.bounds()
            .ok_or_else(|| format!("factor `{}` has no bounds", f.name))
    };
    let code = |points: &[Vec<f64>]| -> Result<Vec<Vec<f64>>, String> {
        let b: Vec<(f64, f64)> = factors.iter().map(bounds).collect::<Result<_, _>>()?;
        Ok(points
            .iter()
            .map(|p| {
                p.iter()
                    .zip(&b)
                    .map(|(x, (lo, hi))| (2.0 * x - lo - hi) / (hi - lo))
                    .collect()
            })
            .collect())
    };
    let mut notes = Vec::new();
    match spec.kind {
        DesignKind::OneAtATime => {
            let base: Vec<f64> = factors
                .iter()
                .map(|f| {
                    f.base
                        .ok_or_else(|| format!("factor `{}` has no base value", f.name))
                })
                .collect::<Result<_, _>>()?;
            let mut points = vec![base.clone()];
            let mut labels = vec!["base".to_string()];
            for (i, f) in factors.iter().enumerate() {
                let scales = f.scale.clone().unwrap_or_else(|| vec![0.5, 1.0, 2.0]);
                for s in scales {
                    if s == 1.0 {
                        continue;
                    }
                    let mut p = base.clone();
                    p[i] = base[i] * s;
                    points.push(p);
                    labels.push(format!("{} x {}", f.name, s));
                }
            }
            notes.push("one-at-a-time design: no ANOVA (effects are the changes relative to the base point)".into());
            Ok(Design {
                kind: spec.kind,
                points,
                coded: None,
                labels,
                fraction: None,
                model_terms: vec![],
                notes,
            })
        }
        DesignKind::FullFactorial => {
            let levels: Vec<Vec<f64>> = factors
                .iter()
                .map(|f| match (&f.levels, f.low, f.high) {
                    (Some(l), _, _) => Ok(l.clone()),
                    (None, Some(lo), Some(hi)) => {
                        let n = spec.levels;
                        Ok((0..n)
                            .map(|j| lo + (hi - lo) * j as f64 / (n - 1) as f64)
                            .collect())
                    }
                    _ => Err(format!("factor `{}` needs low/high or levels", f.name)),
                })
                .collect::<Result<_, _>>()?;
            let total: usize = levels.iter().map(Vec::len).product();
            let mut points = Vec::with_capacity(total);
            for mut j in 0..total {
                let mut p = Vec::with_capacity(k);
                for l in &levels {
                    p.push(l[j % l.len()]);
                    j /= l.len();
                }
                points.push(p);
            }
            let two_level = levels.iter().all(|l| l.len() == 2);
            let (coded, model_terms) = if two_level {
                let terms: Vec<Term> = all_terms(k, max_order);
                (Some(code(&points)?), terms)
            } else {
                notes.push("factors with more than two levels: no two-level analysis".into());
                (None, vec![])
            };
            Ok(Design {
                kind: spec.kind,
                points,
                coded,
                labels: vec![],
                fraction: None,
                model_terms,
                notes,
            })
        }
        DesignKind::FractionalFactorial => {
            check_generators(&spec.generators, k).map_err(|(_, e)| e)?;
            let info = fraction_info(&spec.generators, k);
            let generated: Vec<usize> = spec.generators.iter().map(|g| g.factor).collect();
            let base: Vec<usize> = (0..k).filter(|i| !generated.contains(i)).collect();
            let runs = 1usize << base.len();
            let b: Vec<(f64, f64)> = factors.iter().map(bounds).collect::<Result<_, _>>()?;
            let mut coded = Vec::with_capacity(runs);
            for j in 0..runs {
                let mut c = vec![0.0; k];
                for (bit, &f) in base.iter().enumerate() {
                    c[f] = if j >> bit & 1 == 1 { 1.0 } else { -1.0 };
                }
                for g in &spec.generators {
                    c[g.factor] = g.sign as f64 * g.word.column(&c);
                }
                coded.push(c);
            }
            let points = coded
                .iter()
                .map(|c| {
                    c.iter()
                        .zip(&b)
                        .map(|(x, (lo, hi))| 0.5 * (lo + hi) + 0.5 * x * (hi - lo))
                        .collect()
                })
                .collect();
            let model_terms: Vec<Term> = info
                .alias_chains
                .iter()
                .map(|c| c.term)
                .filter(|t| t.order() <= max_order)
                .collect();
            Ok(Design {
                kind: spec.kind,
                points,
                coded: Some(coded),
                labels: vec![],
                fraction: Some(info),
                model_terms,
                notes,
            })
        }
        DesignKind::LatinHypercube => {
            let n = spec.points;
            let points = latin_hypercube(factors, n, spec.seed)?;
            let coded = code(&points)?;
            // Fit main effects, plus two-factor interactions when the points allow.
            let with_2fi = all_terms(k, max_order.min(2));
            let mains = all_terms(k, 1);
            let model_terms = if n > with_2fi.len() + 1 {
                with_2fi
            } else if n > mains.len() + 1 {
                notes.push(format!("{n} points: the model has main effects only"));
                mains
            } else {
                notes.push(format!(
                    "{n} points are too few for a regression on {k} factors"
                ));
                vec![]
            };
            Ok(Design {
                kind: spec.kind,
                points,
                coded: Some(coded),
                labels: vec![],
                fraction: None,
                model_terms,
                notes,
            })
        }
    }
}

/// All terms of order 1..=max_order over k factors, by order then letters.
pub fn all_terms(k: usize, max_order: u32) -> Vec<Term> {
    let mut t: Vec<Term> = (1u32..(1 << k))
        .map(Term)
        .filter(|t| t.order() <= max_order)
        .collect();
    t.sort_by_key(|t| (t.order(), t.letters()));
    t
}

/// A Latin hypercube of `n` points: each factor's range is cut into `n` equal
/// strata and each stratum holds exactly one point, at a uniform random place
/// inside it. Reproducible by `seed` (ChaCha8).
pub fn latin_hypercube(factors: &[Factor], n: usize, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut columns = Vec::with_capacity(factors.len());
    for f in factors {
        let (lo, hi) = f
            .bounds()
            .ok_or_else(|| format!("factor `{}` has no bounds", f.name))?;
        let mut strata: Vec<usize> = (0..n).collect();
        strata.shuffle(&mut rng);
        let col: Vec<f64> = strata
            .iter()
            .map(|&s| {
                let u: f64 = rng.random();
                lo + (hi - lo) * (s as f64 + u) / n as f64
            })
            .collect();
        columns.push(col);
    }
    Ok((0..n)
        .map(|i| columns.iter().map(|c| c[i]).collect())
        .collect())
}

/// `1 factor`, `3 factors`.
fn factor_count(k: usize) -> String {
    if k == 1 {
        "1 factor".into()
    } else {
        format!("{k} factors")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generator_parsing() {
        let g = Generator::parse("D = ABC", 4).unwrap();
        assert_eq!((g.factor, g.word, g.sign), (3, Term(0b111), 1));
        assert_eq!(Generator::parse("E=-AB", 5).unwrap().text(), "E = -AB");
        assert!(Generator::parse("D = ABD", 4).is_err());
        assert!(Generator::parse("D = ABE", 4).is_err());
        assert!(Generator::parse("D ABC", 4).is_err());
        assert!(Generator::parse("D = A", 4).is_err());
    }

    #[test]
    fn roman_numerals() {
        assert_eq!(roman(3), "III");
        assert_eq!(roman(4), "IV");
        assert_eq!(roman(5), "V");
    }
}
