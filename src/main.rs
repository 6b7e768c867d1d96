//! roadrig: parse arguments, call a command, one error exit.

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use roadrig::cli;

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
    Modes(cli::modes::ModesArgs),
    /// Frequency response from road to an output; --oat parameter table, --psd predicted vs simulated PSD.
    Frf(cli::frf::FrfArgs),
    /// Tune a preset live in the terminal: edit parameters, watch the curves.
    Tui(cli::tui::TuiArgs),
}

fn main() -> ExitCode {
    roadrig::tune_memory();
    let cli = Cli::parse();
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
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A preset's problems carry their own `file:line:column: error:`.
            let diagnostics = e.chain().count() == 1
                && e.downcast_ref::<roadrig::preset::diag::PresetError>()
                    .is_some();
            if diagnostics {
                eprintln!("{e}");
            } else {
                eprintln!("error: {e:#}");
            }
            ExitCode::FAILURE
        }
    }
}

fn no_command() -> anyhow::Result<()> {
    if std::io::stdout().is_terminal() {
        return cli::tui::run(cli::tui::TuiArgs::for_preset(
            cli::tui::DEFAULT_PRESET.into(),
        ));
    }
    eprintln!("roadrig: stdout is not a terminal, so the terminal UI does not start.");
    eprintln!(
        "Headless commands: `roadrig run PRESET [--json -]`, `roadrig road ...`, `roadrig study FILE`; see `roadrig --help`."
    );
    Ok(())
}
