//! Command-line front end: one module per subcommand.
pub mod frf;
pub mod interrupt;
pub mod modes;
pub mod record;
pub mod road;
pub mod run;
pub mod study;
pub mod tui;
