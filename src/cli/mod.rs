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

/// `x` with four significant digits: plain between 1e-3 and 1e5 (`6.524`,
/// `0.7333`, `18.28`), in exponent form outside (`2.812e-5`), 0 as `0`.
pub(crate) fn readable(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        return format!("{}", x + 0.0);
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// `v` rounded to `decimals` for printing, with a negative zero made
/// positive (a rounding error below zero shows as 0, not -0).
pub(crate) fn rounded(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale + 0.0
}
