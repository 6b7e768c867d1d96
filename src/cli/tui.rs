//! `roadrig tui [PRESET]`: the terminal UI.

use std::path::PathBuf;

use clap::Args;

pub const DEFAULT_PRESET: &str = "presets/truck-quarter-cabin.toml";

#[derive(Args, Debug, Clone)]
pub struct TuiArgs {
    /// Preset file to open.
    #[arg(default_value = DEFAULT_PRESET)]
    pub preset: PathBuf,
    /// Start with these edits (`path.to.key=value`), as `run --set`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Streaming every re-run to Rerun (`--connect`, `--serve`).
    #[command(flatten)]
    pub stream: crate::cli::record::StreamArgs,
}

impl TuiArgs {
    pub fn for_preset(preset: PathBuf) -> Self {
        TuiArgs {
            preset,
            set: Vec::new(),
            stream: crate::cli::record::StreamArgs::default(),
        }
    }
}

pub fn run(args: TuiArgs) -> anyhow::Result<()> {
    // Open the stream before the terminal switches screens: it may print the viewer URL.
    let stream = if args.stream.serve || args.stream.connect.is_some() {
        let preset = crate::preset::load(
            &args.preset,
            &crate::preset::Overrides {
                set: args.set.clone(),
                ..Default::default()
            },
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        crate::cli::record::open(None, &args.stream, &preset)?
    } else {
        None
    };
    let stream = crate::tui::run_terminal(&args.preset, &args.set, stream)?;
    if let Some(rec) = stream {
        rec.finish()?;
    }
    Ok(())
}
