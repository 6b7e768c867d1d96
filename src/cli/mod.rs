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
