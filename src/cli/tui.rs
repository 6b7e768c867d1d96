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
    /// Stream every re-run to a running Rerun viewer (default address if none given).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
    pub connect: Option<String>,
    /// Host Rerun's web viewer and stream every re-run to it.
    #[arg(long)]
    pub serve: bool,
    /// Web viewer port for --serve.
    #[arg(long, default_value_t = 9090)]
    pub web_port: u16,
    /// gRPC port for --serve.
    #[arg(long, default_value_t = 9876)]
    pub grpc_port: u16,
}

impl TuiArgs {
    pub fn for_preset(preset: PathBuf) -> Self {
        TuiArgs { preset, set: Vec::new(), connect: None, serve: false, web_port: 9090, grpc_port: 9876 }
    }
}

pub fn run(args: TuiArgs) -> anyhow::Result<()> {
    // Open the stream before the terminal switches screens: it may print the viewer URL.
    let stream = if args.serve || args.connect.is_some() {
        let preset = crate::preset::load(&args.preset, &crate::preset::Overrides { set: args.set.clone(), ..Default::default() })
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        crate::cli::record::open(None, args.connect.as_deref(), args.serve, args.web_port, args.grpc_port, &preset)?
    } else {
        None
    };
    let stream = crate::tui::run_terminal(&args.preset, &args.set, stream)?;
    if let Some(rec) = stream {
        rec.finish()?;
    }
    Ok(())
}
