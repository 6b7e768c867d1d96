//! `roadrig tui [PRESET]`: the terminal UI.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use crate::cli::output;
use crate::cli::record::StreamArgs;
use crate::tui::stream::Target;

pub const DEFAULT_PRESET: &str = "presets/truck-quarter-cabin.toml";

#[derive(Args, Debug, Clone)]
pub struct TuiArgs {
    /// Preset file to open.
    #[arg(default_value = DEFAULT_PRESET)]
    pub preset: PathBuf,
    /// Start with these edits (`path.to.key=value`), as `run --set`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Streaming every re-run to Rerun (`--connect[=ADDR]`, `--serve`).
    #[command(flatten)]
    pub stream: StreamArgs,
}

/// Where the TUI streams every re-run (`--serve`, `--connect`), if anywhere.
pub fn stream_target(args: &StreamArgs) -> Option<Target> {
    if args.serve {
        Some(Target::Serve {
            web_port: args.web_port,
            grpc_port: args.grpc_port,
        })
    } else {
        args.connect
            .as_ref()
            .map(|a| Target::Connect((!a.is_empty()).then(|| a.clone())))
    }
}

impl TuiArgs {
    pub fn for_preset(preset: PathBuf) -> Self {
        TuiArgs {
            preset,
            set: Vec::new(),
            stream: StreamArgs::default(),
        }
    }
}

pub fn run(args: TuiArgs) -> anyhow::Result<()> {
    // Before anything else (a stream would be opened for nothing).
    if !std::io::stdout().is_terminal() {
        anyhow::bail!("{}", crate::tui::not_a_terminal_message());
    }
    if !args.preset.is_file() {
        // The default is relative to the repository's folder.
        let default = if args.preset == std::path::Path::new(DEFAULT_PRESET) {
            " (the preset the TUI opens when none is given: run roadrig from the repository's folder, or give one: `roadrig tui PRESET`)"
        } else {
            ""
        };
        anyhow::bail!(
            "cannot open preset {}: no such file{default}",
            args.preset.display()
        );
    }
    // Open the stream before the terminal switches screens: an unreachable
    // viewer or a busy port is a plain error here.
    let sink = match stream_target(&args.stream) {
        Some(target) => {
            let preset = crate::preset::load(
                &args.preset,
                &crate::preset::Overrides {
                    set: args.set.clone(),
                    ..Default::default()
                },
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
            Some(crate::tui::stream::open_rerun(&target, &preset.name)?)
        }
        None => None,
    };
    if let Some((sink, runs)) = crate::tui::run_terminal(&args.preset, &args.set, sink)? {
        output::eprint_line(sink.farewell(runs));
        sink.finish()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        tui: TuiArgs,
    }

    fn parse(args: &[&str]) -> Result<TuiArgs, clap::Error> {
        Cli::try_parse_from(std::iter::once("tui").chain(args.iter().copied())).map(|c| c.tui)
    }

    #[test]
    fn connect_does_not_swallow_the_preset() {
        let a = parse(&["--connect", "presets/car-quarter.toml"]).unwrap();
        assert_eq!(a.preset, PathBuf::from("presets/car-quarter.toml"));
        assert_eq!(stream_target(&a.stream), Some(Target::Connect(None)));
        let a = parse(&["presets/car-quarter.toml", "--connect"]).unwrap();
        assert_eq!(a.preset, PathBuf::from("presets/car-quarter.toml"));
        assert_eq!(stream_target(&a.stream), Some(Target::Connect(None)));
        let a = parse(&["--connect=127.0.0.1:9877", "presets/car-quarter.toml"]).unwrap();
        assert_eq!(
            stream_target(&a.stream),
            Some(Target::Connect(Some("127.0.0.1:9877".into())))
        );
        assert_eq!(a.preset, PathBuf::from("presets/car-quarter.toml"));
        let a = parse(&[]).unwrap();
        assert_eq!(a.preset, PathBuf::from(DEFAULT_PRESET));
        assert_eq!(stream_target(&a.stream), None);
        assert!(parse(&["--connect", "--serve"]).is_err());
        let a = parse(&["--serve", "--web-port", "0"]).unwrap();
        assert_eq!(
            stream_target(&a.stream),
            Some(Target::Serve {
                web_port: 0,
                grpc_port: 9876
            })
        );
    }
}
