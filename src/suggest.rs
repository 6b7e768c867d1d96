//! "Did you mean …?" for misspelt names (preset keys, response paths,
//! expression names).

/// The candidate closest to a misspelt `name` (at most 3 edits away).
pub fn closest<'b>(name: &str, candidates: &[&'b str]) -> Option<&'b str> {
    candidates
        .iter()
        .map(|c| (strsim::levenshtein(name, c), *c))
        .filter(|(edits, _)| *edits <= 3)
        .min()
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_nearest_within_three_edits() {
        let keys = ["mass_kg", "stiffness_npm", "rms_dynamic_n"];
        assert_eq!(super::closest("mass_kgg", &keys), Some("mass_kg"));
        assert_eq!(super::closest("rms_dynamc_n", &keys), Some("rms_dynamic_n"));
        assert_eq!(super::closest("height", &keys), None);
    }
}

/// `word` after "a" or "an", as it is read aloud: `an iso`, `a sine`.
pub fn with_article(word: &str) -> String {
    let vowel = word
        .chars()
        .next()
        .is_some_and(|c| "aeiouAEIOU".contains(c));
    format!("{} {word}", if vowel { "an" } else { "a" })
}

#[cfg(test)]
mod article_tests {
    #[test]
    fn articles() {
        assert_eq!(super::with_article("iso"), "an iso");
        assert_eq!(super::with_article("sine"), "a sine");
    }
}
