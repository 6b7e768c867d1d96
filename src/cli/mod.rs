//! Command-line front end: one module per subcommand.
pub mod study;
pub mod record;
pub mod run;
pub mod road;
pub mod tui;
pub mod modes;
pub mod frf;
