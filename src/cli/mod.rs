//! Command-line front end: one module per subcommand.
pub mod study;
pub mod record;
pub mod run;
