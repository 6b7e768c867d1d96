//! roadrig: parse arguments, call a command, one error exit.

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use roadrig::cli;
use roadrig::cli::output::eprint_line;

#[derive(Parser)]
#[command(name = "roadrig", version, about = "A virtual test rig for vehicle–road interaction: tyre forces, wheel hop, road damage, comfort and energy", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Drive a vehicle preset over its road and report tyre forces, motions and energy.
    Run(cli::run::RunArgs),
    /// Generate, analyse and rate road profiles (ISO 8608, PSD, IRI).
    #[command(subcommand)]
    Road(cli::road::RoadCommand),
    /// Run a parameter study (sweeps, DOE, optimisation) from a study file.
    Study(cli::study::StudyArgs),
    /// Damped modes of the linearised vehicle and the road-friendliness check (EU 96/53/EC).
    #[command(
        after_help = "The vehicle is linearised at rest on a flat road: no road, speed or time steps (`roadrig run` and `roadrig frf --psd` simulate)."
    )]
    Modes(cli::modes::ModesArgs),
    /// Frequency response from road to an output; --oat parameter table, --psd predicted vs simulated PSD.
    Frf(cli::frf::FrfArgs),
    /// Tune a preset live in the terminal: edit parameters, watch the curves.
    Tui(cli::tui::TuiArgs),
}

fn main() -> ExitCode {
    roadrig::tune_memory();
    let cli = Cli::parse();
    if !cli.talks_to_a_network() {
        end_quietly_on_a_closed_pipe();
    }
    // Ctrl-C, SIGTERM and SIGHUP remove the output files being written
    // before they end the process (`run` and `study` stop instead).
    cli::interrupt::install();
    let result = match cli.command {
        Some(Command::Run(a)) => cli::run::run(a),
        Some(Command::Road(c)) => cli::road::run(c),
        Some(Command::Study(a)) => cli::study::run_cli(a),
        Some(Command::Modes(a)) => cli::modes::run(a),
        Some(Command::Frf(a)) => cli::frf::run(a),
        Some(Command::Tui(a)) => cli::tui::run(a),
        None => no_command(),
    };
    match result {
        Ok(()) if roadrig::solve::interrupt::requested() => {
            // Ctrl-C came after the run had finished: its outputs are
            // whole, but a script's loop should still stop here.
            eprint_line(format_args!(
                "interrupted ({}) after the run had finished: its outputs are complete",
                roadrig::solve::interrupt::cause()
            ));
            ExitCode::from(cli::interrupt::exit_status())
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if closed_pipe(&e) => {
            // A reader that stopped early (`| head`): end quietly, with the
            // status a process ended by SIGPIPE has, as other tools do.
            ExitCode::from(141)
        }
        Err(e) if cli::is_usage(&e) => {
            // The command line alone is wrong (an option's value out of its
            // range, options that conflict): clap's status for usage errors.
            eprint_line(format_args!("error: {}", chain_text(&e)));
            ExitCode::from(2)
        }
        Err(e) if roadrig::solve::interrupt::requested() => {
            // Ctrl-C (SIGTERM, SIGHUP) stopped a run, whose outputs are
            // written: the status of a process that signal ended, as shells
            // expect.
            eprint_line(chain_text(&e));
            ExitCode::from(cli::interrupt::exit_status())
        }
        Err(e) => {
            // A preset's and a study file's problems carry their own
            // `file:line:column: error:`.
            let diagnostics = e.chain().count() == 1
                && (e
                    .downcast_ref::<roadrig::preset::diag::PresetError>()
                    .is_some()
                    || e.downcast_ref::<roadrig::study::StudyFileError>().is_some());
            if diagnostics {
                eprint_line(e);
            } else {
                eprint_line(format_args!("error: {}", chain_text(&e)));
            }
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, `: `-joined as `{:#}` does, without a cause
/// that the message before it already says (a library's error that
/// prints its source, then the source again).
fn chain_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain().map(|c| c.to_string()) {
        if text.is_empty() {
            text = cause;
        } else if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}

impl Cli {
    /// The TUI and Rerun streams write to sockets, which must see a closed
    /// peer as an error, not end the process.
    fn talks_to_a_network(&self) -> bool {
        match &self.command {
            Some(Command::Run(a)) => a.stream.connect.is_some() || a.stream.serve,
            Some(Command::Tui(_)) | None => true,
            _ => false,
        }
    }
}

/// Standard output's reader going away (`roadrig road gen | head`) ends the
/// process quietly, as it ends other command-line tools (Rust ignores
/// SIGPIPE, so every print would fail or panic instead).
fn end_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring a signal's default action, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Whether the error is standard output's reader having gone.
fn closed_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn no_command() -> anyhow::Result<()> {
    if std::io::stdout().is_terminal() {
        return cli::tui::run(cli::tui::TuiArgs::for_preset(
            cli::tui::DEFAULT_PRESET.into(),
        ));
    }
    eprint_line("roadrig: stdout is not a terminal, so the terminal UI does not start.");
    eprint_line(format_args!(
        "Headless commands: `roadrig run PRESET [--json -]`, `roadrig road ...`, `roadrig study FILE`; see `roadrig --help`."
    ));
    Ok(())
}
