//! Command-line front end: one module per subcommand.
pub mod frf;
pub mod interrupt;
pub mod modes;
pub mod output;
pub mod record;
pub mod road;
pub mod run;
pub mod study;
pub mod tui;

/// `v` rounded to `decimals` for printing, with a negative zero made
/// positive (a rounding error below zero shows as 0, not -0).
pub(crate) fn rounded(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale + 0.0
}

/// A command line that is wrong whatever the files say: an option's value
/// out of its range, options that conflict or that need another. `main`
/// ends on it with status 2, as on clap's own usage errors (the values a
/// preset or a profile has to judge are errors of status 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// A [`UsageError`] as an error of the commands.
pub(crate) fn usage(message: impl Into<String>) -> anyhow::Error {
    UsageError(message.into()).into()
}

/// Whether `e` is (or was caused by) a [`UsageError`].
pub fn is_usage(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<UsageError>())
}

/// An option's value that must be a positive, finite number: `what` says
/// what it is, with its unit (`a positive time in s`). For clap's value
/// parsers, so that a value out of range is a usage error.
pub(crate) fn positive(s: &str, what: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err(format!("must be {what}")),
        Err(e) => Err(e.to_string()),
    }
}
