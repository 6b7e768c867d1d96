//! `roadrig tui [PRESET]`: the terminal UI.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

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
    pub stream: TuiStreamArgs,
}

/// Like `run`'s streaming options, but `--connect` takes its address only
/// with `=`, so `tui --connect PRESET` opens PRESET and streams to the
/// default viewer address.
#[derive(Args, Debug, Clone)]
pub struct TuiStreamArgs {
    /// Stream every re-run to a running Rerun viewer (start one with `rerun`).
    /// `--connect` alone uses rerun+http://127.0.0.1:9876/proxy; give another
    /// address with `=`: `--connect=rerun+http://HOST:PORT/proxy` or `--connect=HOST:PORT`.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        require_equals = true,
        default_missing_value = "",
        conflicts_with = "serve"
    )]
    pub connect: Option<String>,
    /// Host Rerun's web viewer and stream every re-run to it; the URL to open
    /// is in the status line and the `?` help. After quitting, the viewer keeps
    /// serving until Ctrl-C.
    #[arg(long)]
    pub serve: bool,
    /// Web viewer port for --serve.
    #[arg(long, default_value_t = 9090)]
    pub web_port: u16,
    /// gRPC port for --serve.
    #[arg(long, default_value_t = 9876)]
    pub grpc_port: u16,
}

impl Default for TuiStreamArgs {
    fn default() -> Self {
        TuiStreamArgs {
            connect: None,
            serve: false,
            web_port: 9090,
            grpc_port: 9876,
        }
    }
}

impl TuiStreamArgs {
    pub fn target(&self) -> Option<Target> {
        if self.serve {
            Some(Target::Serve {
                web_port: self.web_port,
                grpc_port: self.grpc_port,
            })
        } else {
            self.connect
                .as_ref()
                .map(|a| Target::Connect((!a.is_empty()).then(|| a.clone())))
        }
    }
}

impl TuiArgs {
    pub fn for_preset(preset: PathBuf) -> Self {
        TuiArgs {
            preset,
            set: Vec::new(),
            stream: TuiStreamArgs::default(),
        }
    }
}

pub fn run(args: TuiArgs) -> anyhow::Result<()> {
    // Before anything else (a stream would be opened for nothing).
    if !std::io::stdout().is_terminal() {
        anyhow::bail!("{}", crate::tui::not_a_terminal_message());
    }
    if !args.preset.is_file() {
        anyhow::bail!("cannot open preset {}: no such file", args.preset.display());
    }
    // Open the stream before the terminal switches screens: an unreachable
    // viewer or a busy port is a plain error here.
    let sink = match args.stream.target() {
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
        eprintln!("{}", sink.farewell(runs));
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
        assert_eq!(a.stream.target(), Some(Target::Connect(None)));
        let a = parse(&["presets/car-quarter.toml", "--connect"]).unwrap();
        assert_eq!(a.preset, PathBuf::from("presets/car-quarter.toml"));
        assert_eq!(a.stream.target(), Some(Target::Connect(None)));
        let a = parse(&["--connect=127.0.0.1:9877", "presets/car-quarter.toml"]).unwrap();
        assert_eq!(
            a.stream.target(),
            Some(Target::Connect(Some("127.0.0.1:9877".into())))
        );
        assert_eq!(a.preset, PathBuf::from("presets/car-quarter.toml"));
        let a = parse(&[]).unwrap();
        assert_eq!(a.preset, PathBuf::from(DEFAULT_PRESET));
        assert_eq!(a.stream.target(), None);
        assert!(parse(&["--connect", "--serve"]).is_err());
        let a = parse(&["--serve", "--web-port", "0"]).unwrap();
        assert_eq!(
            a.stream.target(),
            Some(Target::Serve {
                web_port: 0,
                grpc_port: 9876
            })
        );
    }
}
