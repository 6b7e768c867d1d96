//! Rerun recordings of a run: time series, a 3D rig, metrics, parameters and
//! a default layout, written to an `.rrd` file, streamed to a running viewer
//! or served with Rerun's bundled web viewer.
//!
//! All full-rate time series share one time axis, so they are one entity,
//! `/series`, with one component: a struct per row, nested by quantity
//! (`.tyres.force.tyre_total`), sent column-wise (`send_columns`) in blocks
//! of [`BLOCK_ROWS`] rows. Every entity row costs about 19 bytes after LZ4
//! (row id, both time stamps, list offset) against 8 bytes per value, so one
//! entity instead of one per quantity makes the file about 40 % smaller. The
//! default layout plots each series with a `SeriesLines` visualizer whose
//! `Scalars:scalars` input is mapped to its struct field by a selector
//! ("plot any scalar", Rerun ≥ 0.30), with its legend name and colour.
//! The entity tree is documented in `docs/recording.md`.
//!
//! Timelines: `sim_time` (duration, s) and `distance_mm` (sequence, integer
//! millimetres travelled by the leading axle: Rerun timelines are integers).

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use crate::record::file::Staged;
use anyhow::{Context as _, Result, anyhow, bail};
use re_sdk::blueprint::{
    Blueprint, ContainerLike, DataframeView, Horizontal, Spatial3DView, Tabs, TextDocumentView,
    TimePanel, TimeSeriesView, Vertical,
};
use re_sdk::external::arrow::array::{
    ArrayRef, Float32Array, Float64Array, StringArray, StructArray,
};
use re_sdk::external::arrow::datatypes::Field;
use re_sdk::log::{LogMsg, TimeColumn};
use re_sdk::sink::{LogSink, SinkFlushError};
use re_sdk::{EntityPath, EntityPathPart, RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{
    Arrows3D, Boxes3D, LineStrips3D, Scalars, SeriesLines, TextDocument, Transform3D,
    ViewCoordinates,
};
use re_sdk_types::blueprint::datatypes::VisualizerComponentMapping;
use re_sdk_types::components::{Color, FillMode, InterpolationMode, RotationQuat};
use re_sdk_types::datatypes::Quaternion;
use re_sdk_types::{
    AsComponents as _, ComponentIdentifier, DynamicArchetype, VisualizableArchetype as _,
    Visualizer,
};

use crate::model::{Attach, DofKind, Model};
use crate::road::{Road, Side};
use crate::solve::output::RunOutput;

/// Application id of every recording (blueprints are per application id).
pub const APPLICATION_ID: &str = "roadrig";
/// Simulated-time timeline (duration, seconds).
pub const TIMELINE_TIME: &str = "sim_time";
/// Distance timeline (sequence, millimetres travelled by the leading axle:
/// the unit is in the name, as the viewer shows only integers).
pub const TIMELINE_DISTANCE: &str = "distance_mm";
/// Rows per `send_columns` call (one chunk).
pub const BLOCK_ROWS: usize = 16_384;
/// `flush_blocking` after this many blocks, to bound memory.
const FLUSH_EVERY_BLOCKS: usize = 4;
/// Longest wait for a flush (a viewer that stopped reading).
const FLUSH_TIMEOUT: Duration = Duration::from_secs(120);

/// Where the recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// An `.rrd` file (every run of this recorder goes into the same file).
    /// A symbolic link is followed (the file it names is replaced, the link
    /// stays); a path that is there and is not a regular file (a FIFO, a
    /// device, a folder) is refused.
    File(PathBuf),
    /// Standard output (`--rrd -`), when it is not a terminal.
    Stdout,
    /// A running viewer's gRPC proxy, e.g. `rerun+http://127.0.0.1:9876/proxy`
    /// (`None`: Rerun's default, [`re_sdk::DEFAULT_CONNECT_URL`]).
    Connect(Option<String>),
    /// Host a gRPC server and the bundled web viewer on 127.0.0.1 (port 0: any free port).
    Serve { web_port: u16, grpc_port: u16 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RerunOptions {
    /// 3D scene frames per simulated second.
    pub scene_fps: f64,
    /// Log the scalars of every n-th sample (1 = all).
    pub decimate: usize,
    /// Store the time series as 32-bit floats (7 significant digits, plenty
    /// to plot; 40 % smaller files) rather than the solver's 64-bit values.
    pub f32: bool,
}

impl Default for RerunOptions {
    fn default() -> Self {
        RerunOptions {
            scene_fps: 60.0,
            decimate: 1,
            f32: true,
        }
    }
}

/// What describes the run, besides the model and the output.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingInfo {
    pub preset: String,
    /// What sets this run apart from the preset, compactly, shown in
    /// brackets after the preset's name (`dampers.front.coefficient_nspm =
    /// 3000`, a study's `#3 k_s = 22000`); empty for the preset as it is.
    pub label: String,
    /// Every change given to the preset, as given (`--set KEY=VALUE`,
    /// `--road SPEC`, `--speed V`, …): listed in `/run/info`.
    pub overrides: Vec<String>,
    pub road: String,
    pub speed_mps: f64,
    pub dt_s: f64,
    pub integrator: String,
    /// Markdown.
    pub metrics_text: String,
    /// The `run --json` object; its numeric leaves are logged as static scalars.
    pub metrics: serde_json::Value,
    pub parameters_toml: String,
}

impl RecordingInfo {
    /// `preset [label], road, speed km/h` (no brackets without a label).
    pub fn recording_name(&self) -> String {
        format!(
            "{}, {}, {:.0} km/h",
            self.title(),
            self.road,
            self.speed_mps * 3.6
        )
    }

    /// `preset [label]`.
    pub fn title(&self) -> String {
        if self.label.is_empty() {
            self.preset.clone()
        } else {
            format!("{} [{}]", self.preset, self.label)
        }
    }
}

/// A sink shared by several recordings (one file or one server for all runs).
struct SharedSink(Arc<dyn LogSink>);

impl LogSink for SharedSink {
    fn send(&self, msg: LogMsg) {
        self.0.send(msg)
    }
    fn send_all(&self, messages: Vec<LogMsg>) {
        self.0.send_all(messages)
    }
    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        self.0.flush_blocking(timeout)
    }
    fn default_batcher_config(&self) -> re_sdk::log::ChunkBatcherConfig {
        self.0.default_batcher_config()
    }
    fn defers_finalization_to_shutdown(&self) -> bool {
        self.0.defers_finalization_to_shutdown()
    }
}

enum Sink {
    Shared(Arc<dyn LogSink>),
    Connect(String),
}

/// The address of a viewer to stream to, as a URL: `addr` as given
/// (`rerun+http://HOST:PORT/proxy`, or `HOST:PORT`), or Rerun's default;
/// refused when it is no Rerun address (`--connect` checks it so, as the
/// command line is read).
pub fn connect_url(addr: Option<&str>) -> Result<String> {
    let url = addr.map_or_else(|| re_sdk::DEFAULT_CONNECT_URL.to_string(), str::to_string);
    let url = if url.contains("://") {
        url
    } else {
        format!("rerun+http://{url}/proxy")
    };
    let _: re_sdk::external::re_uri::RedapUri = url
        .parse()
        .map_err(|e| anyhow!("bad Rerun address {url:?}: {e}"))?;
    Ok(url)
}

/// Writes runs to Rerun. See the module docs.
pub struct Recorder {
    sink: Sink,
    name: String,
    url: Option<String>,
    path: Option<PathBuf>,
    /// A file's `FILE.rrd.partial` (beside the final target of `path`'s
    /// links), where it is written until [`Recorder::finish`] renames it:
    /// an existing `FILE.rrd` stays whole until then, and a signal that ends
    /// the process, or a recorder dropped unfinished, removes the partial
    /// file. (Declared after `sink`, so dropped after the sink's writer.)
    staged: Option<Staged>,
    /// Runs logged so far (runs of a study are logged from its threads at
    /// once: each is a stream of its own into the shared sink).
    runs: std::sync::atomic::AtomicUsize,
    /// Keeps the web viewer's HTTP server alive (Serve); in a mutex, so
    /// that the recorder is shared between threads whatever it holds.
    #[allow(dead_code)]
    keep_alive: std::sync::Mutex<Option<Box<dyn std::any::Any + Send>>>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("name", &self.name)
            .field("url", &self.url)
            .field("path", &self.path)
            .finish()
    }
}

/// Two distinct ports that were free a moment ago (both listeners are held
/// while the second is chosen).
///
/// The gRPC server binds its port in a thread of its own, after roadrig has
/// checked it and let it go; a port the kernel handed out in between (to a
/// `bind` to port 0 or to an outgoing connection's local end, in this
/// process or another) would make that bind fail, and roadrig would then
/// stream to whoever holds the port. So the ports are drawn at random from
/// outside the kernel's ephemeral range, which it never hands out by
/// itself (below it, else above it); from the range itself only where
/// nothing is left outside it.
#[cfg(feature = "web")]
fn free_ports() -> Result<(u16, u16)> {
    use rand::Rng as _;
    /// Ports below this are left to the system's services.
    const LOWEST: u16 = 10_000;
    let outside = match ephemeral_range() {
        None => None,
        Some((low, _)) if low > LOWEST + 1000 => Some(LOWEST..low),
        Some((_, high)) if high < u16::MAX - 1000 => Some(high + 1..u16::MAX),
        Some(_) => None,
    };
    let mut rng = rand::rng();
    let mut bind = || {
        if let Some(ports) = &outside {
            for _ in 0..64 {
                let port = rng.random_range(ports.clone());
                if let Ok(l) = std::net::TcpListener::bind(("127.0.0.1", port)) {
                    return Ok(l);
                }
            }
        }
        std::net::TcpListener::bind("127.0.0.1:0").context("looking for a free port")
    };
    let (a, b) = (bind()?, bind()?);
    Ok((a.local_addr()?.port(), b.local_addr()?.port()))
}

/// The kernel's ephemeral port range (Linux), the ports it gives a `bind` to
/// port 0 or an outgoing connection.
#[cfg(feature = "web")]
fn ephemeral_range() -> Option<(u16, u16)> {
    let text = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range").ok()?;
    let mut it = text.split_whitespace().map(|w| w.parse::<u16>().ok());
    Some((it.next()??, it.next()??))
}

/// Held while a server starts: no other server of this process chooses or
/// binds a port between one's check of its port and its bind.
#[cfg(feature = "web")]
static SERVER_START: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Recorder {
    /// Opens the sink. `File`: creates (truncates) the file now, failing if it
    /// can't be written. `Serve`: starts the gRPC server and the web viewer on
    /// 127.0.0.1; [`Recorder::url`] is the page to open. `Connect`: fails now
    /// if nothing listens at the address.
    /// `recording_name` names runs whose [`RecordingInfo::preset`] is empty.
    pub fn open(target: &RerunTarget, recording_name: &str) -> Result<Self> {
        // Rerun's own switch would turn every stream into an empty recording
        // (and its blueprints fail): a recording asked for can't be made.
        if !re_sdk::decide_logging_enabled(true) {
            bail!(
                "the environment variable RERUN={:?} turns Rerun logging off: unset it to write or stream a recording",
                std::env::var("RERUN").unwrap_or_default()
            );
        }
        let mut rec = Recorder {
            sink: Sink::Connect(String::new()),
            name: recording_name.to_string(),
            url: None,
            path: None,
            staged: None,
            runs: std::sync::atomic::AtomicUsize::new(0),
            keep_alive: std::sync::Mutex::new(None),
        };
        match target {
            RerunTarget::File(path) => {
                // The JSON's and CSV's way: written beside the final target
                // of the path's links, renamed onto it when complete.
                // Created (truncated) by the sink, which follows links: only
                // a regular file of that name (an earlier partial) is replaced.
                let staged = Staged::new(path)?;
                let sink = re_sdk::sink::FileSink::new(staged.partial().to_path_buf())
                    .with_context(|| {
                        format!("cannot write the Rerun recording {}", path.display())
                    })?;
                rec.sink = Sink::Shared(Arc::new(sink));
                rec.path = Some(path.clone());
                rec.staged = Some(staged);
            }
            RerunTarget::Stdout => {
                use std::io::IsTerminal as _;
                if std::io::stdout().is_terminal() {
                    bail!(
                        "a Rerun recording to standard output (`-`) needs it redirected, not a terminal: pipe it (`| rerun -`) or give a file name"
                    );
                }
                let sink = re_sdk::sink::FileSink::stdout()
                    .context("cannot write the Rerun recording to standard output")?;
                rec.sink = Sink::Shared(Arc::new(sink));
            }
            RerunTarget::Connect(addr) => {
                let url = connect_url(addr.as_deref())?;
                // Fail now (before simulating) if nothing listens there: the gRPC
                // sink would otherwise keep retrying and a flush would wait forever.
                let hostport = url
                    .split("://")
                    .nth(1)
                    .unwrap_or(&url)
                    .split('/')
                    .next()
                    .unwrap_or_default();
                let reachable = std::net::ToSocketAddrs::to_socket_addrs(hostport)
                    .map(|mut a| {
                        a.any(|a| {
                            std::net::TcpStream::connect_timeout(&a, Duration::from_secs(2)).is_ok()
                        })
                    })
                    .unwrap_or(false);
                if !reachable {
                    bail!(
                        "no Rerun viewer listening at {url} (start one with `rerun`, or use --serve; `roadrig run` can also write a file with --rrd)"
                    );
                }
                rec.url = Some(url.clone());
                rec.sink = Sink::Connect(url);
            }
            RerunTarget::Serve {
                web_port,
                grpc_port,
            } => rec.start_server(*web_port, *grpc_port)?,
        }
        Ok(rec)
    }

    #[cfg(feature = "web")]
    fn start_server(&mut self, web_port: u16, grpc_port: u16) -> Result<()> {
        let _starting = SERVER_START.lock().unwrap_or_else(|e| e.into_inner());
        // Ports asked as 0 are chosen here. Another server (in this process
        // or another) can take a chosen port before ours binds it: then
        // choose again.
        let mut attempt = 0;
        let (web_port, grpc_port) = loop {
            let (free_a, free_b) = free_ports()?;
            let grpc = if grpc_port == 0 { free_a } else { grpc_port };
            let web = if web_port == 0 { free_b } else { web_port };
            // The gRPC server binds in a background thread and only logs a
            // failure: check that the port is free first.
            match std::net::TcpListener::bind(("127.0.0.1", grpc)) {
                Ok(_) => break (web, grpc),
                Err(_) if grpc_port == 0 && attempt < 5 => attempt += 1,
                Err(e) => {
                    return Err(anyhow::Error::new(e)
                        .context(format!("cannot serve Rerun gRPC on 127.0.0.1:{grpc}")));
                }
            }
        };
        let options = re_sdk::ServerOptions {
            memory_limit: re_sdk::MemoryLimit::from_fraction_of_total(0.25),
            ..Default::default()
        };
        let grpc = re_sdk::grpc_server::GrpcServerSink::new("127.0.0.1", grpc_port, options)
            .map_err(|e| anyhow!("cannot serve Rerun gRPC: {e}"))?;
        // Wait until it listens (it binds in its own thread).
        let addr = std::net::SocketAddr::from(([127, 0, 0, 1], grpc_port));
        let t0 = std::time::Instant::now();
        while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
            if t0.elapsed() > Duration::from_secs(10) {
                bail!("the Rerun gRPC server did not start on {addr}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let grpc_url = format!("rerun+http://127.0.0.1:{grpc_port}/proxy");
        let web = re_sdk::web_viewer::WebViewerConfig {
            bind_ip: "127.0.0.1".to_string(),
            web_port: web_port.into(),
            connect_to: vec![grpc_url.clone()],
            open_browser: false,
            ..Default::default()
        }
        .host_web_viewer()
        .with_context(|| format!("cannot serve the Rerun web viewer on 127.0.0.1:{web_port}"))?;
        let enc: String = grpc_url
            .bytes()
            .map(|b| {
                if b.is_ascii_alphanumeric() || b == b'.' || b == b'-' || b == b'_' {
                    (b as char).to_string()
                } else {
                    format!("%{b:02X}")
                }
            })
            .collect();
        self.url = Some(format!("http://127.0.0.1:{web_port}/?url={enc}"));
        self.sink = Sink::Shared(Arc::new(grpc));
        self.keep_alive = std::sync::Mutex::new(Some(Box::new(web)));
        Ok(())
    }

    #[cfg(not(feature = "web"))]
    fn start_server(&mut self, _web_port: u16, _grpc_port: u16) -> Result<()> {
        bail!("this roadrig was built without the `web` feature: --serve is not available")
    }

    /// The URL to open: the web viewer page (`Serve`) or the gRPC address (`Connect`).
    pub fn url(&self) -> Option<String> {
        self.url.clone()
    }

    /// The `.rrd` path (`File`).
    pub fn path(&self) -> Option<&std::path::Path> {
        self.path.as_deref()
    }

    /// Number of runs logged so far.
    pub fn runs(&self) -> usize {
        self.runs.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Blocks until the process is stopped (Ctrl-C), keeping the servers up.
    pub fn serve_forever(&self) -> ! {
        loop {
            std::thread::park();
        }
    }

    /// Logs one run as a new recording (name: preset, road, speed; application id `roadrig`),
    /// with the default layout. Partial outputs (a failed run) are logged up to their shortest series.
    pub fn log_run(
        &self,
        model: &Model,
        road: &Road,
        out: &RunOutput,
        info: &RecordingInfo,
        opts: &RerunOptions,
    ) -> Result<()> {
        let name = if info.preset.is_empty() {
            self.name.clone()
        } else {
            info.recording_name()
        };
        let n = common_len(out);
        let groups = groups(model, out, n);
        let builder = RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_name(name)
            .with_blueprint(blueprint(out, &groups))
            .send_properties(true);
        let rec = match &self.sink {
            Sink::Shared(s) => {
                builder.set_sinks(vec![Box::new(SharedSink(s.clone())) as Box<dyn LogSink>])?
            }
            Sink::Connect(url) => builder.connect_grpc_opts(url.clone())?,
        };
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        // A run that failed to log (its flush part-way timed out, say) is
        // not flushed again: the error is reported at once.
        let res = log_all(&rec, model, road, out, info, opts, &groups).and_then(|()| {
            rec.flush_with_timeout(FLUSH_TIMEOUT)
                .map_err(|e| anyhow!("writing the Rerun recording: {e}"))
        });
        if res.is_ok() {
            drop(rec);
        } else {
            // A peer that stopped reading (or never spoke Rerun's protocol)
            // also blocks the stream's drop, which waits for its sender
            // thread: drop it on a thread of its own, so that the error is
            // reported now and the process can end.
            std::thread::spawn(move || drop(rec));
        }
        self.runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        match &self.sink {
            Sink::Connect(url) => res.with_context(|| {
                format!(
                    "streaming to {url} (is a Rerun viewer listening there, and still reading?)"
                )
            }),
            Sink::Shared(_) => res,
        }
    }

    /// Flushes and closes: when this returns the file is complete (footer written).
    /// For `Serve` this stops the servers; call [`Recorder::serve_forever`] first to keep them.
    pub fn finish(self) -> Result<()> {
        if let Some(staged) = self.close()? {
            let (partial, target) = (
                staged.partial().to_path_buf(),
                staged.target().to_path_buf(),
            );
            staged.commit().with_context(|| {
                format!(
                    "cannot rename the recording {} to {}",
                    partial.display(),
                    target.display()
                )
            })?;
        }
        Ok(())
    }

    /// [`Recorder::finish`] without the rename: a file's recording is
    /// complete in its partial file, which the caller renames with the
    /// command's other outputs (`cli::output::Batch`), or drops to remove.
    pub fn close(self) -> Result<Option<Staged>> {
        if let Sink::Shared(s) = &self.sink {
            s.flush_blocking(FLUSH_TIMEOUT)
                .map_err(|e| anyhow!("writing the Rerun recording: {e}"))?;
        }
        let Recorder {
            sink,
            keep_alive,
            staged,
            ..
        } = self;
        drop(sink); // FileSink: joins the writer thread, which writes the footer.
        drop(keep_alive);
        Ok(staged)
    }

    /// Closes without keeping what was logged: a file's `FILE.rrd.partial`
    /// is removed, and a `FILE.rrd` from before stays as it was.
    pub fn discard(self) -> Result<()> {
        let Recorder {
            sink,
            keep_alive,
            staged,
            ..
        } = self;
        drop(sink);
        drop(keep_alive);
        if let Some(staged) = staged {
            let partial = staged.partial().to_path_buf();
            drop(staged);
            if partial.exists() {
                bail!("cannot remove {}", partial.display());
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------
// Entities

/// Entity of all full-rate time series (one struct per row).
pub const SERIES_ENTITY: &str = "series";
/// Its component, `roadrig:series`: a struct nested like [`Group::path`], one
/// `Float64` leaf per series, plotted through component mappings with selectors.
pub const SERIES_COMPONENT: &str = "roadrig:series";
const SERIES_ARCHETYPE: &str = "roadrig";
const SERIES_FIELD: &str = "series";
/// `roadrig:name`: an element's name at its entity.
const NAME_FIELD: &str = "name";

/// Series of one quantity and unit, shown together (a panel or part of one).
struct Group<'a> {
    /// Nesting in the `/series` struct, e.g. `tyres/force`.
    path: &'static str,
    /// Legend names.
    names: Vec<String>,
    /// Struct field names (the names made selector-safe).
    fields: Vec<String>,
    series: Vec<Cow<'a, [f64]>>,
}

impl<'a> Group<'a> {
    /// Fields named after the legend names.
    fn new(path: &'static str, names: Vec<String>, series: Vec<Cow<'a, [f64]>>) -> Self {
        let bases = names.clone();
        Self::with_fields(path, names, &bases, series)
    }

    /// Fields named after `bases` (made selector-safe and unique).
    fn with_fields(
        path: &'static str,
        names: Vec<String>,
        bases: &[String],
        series: Vec<Cow<'a, [f64]>>,
    ) -> Self {
        let mut fields: Vec<String> = Vec::with_capacity(bases.len());
        for b in bases {
            let f = field_name(b, &fields);
            fields.push(f);
        }
        Group {
            path,
            names,
            fields,
            series,
        }
    }

    /// The viewer selector of series `k`, e.g. `.tyres.force.tyre_total`.
    fn selector(&self, k: usize) -> String {
        format!(".{}.{}", self.path.replace('/', "."), self.fields[k])
    }
}

fn part(s: &str) -> EntityPathPart {
    EntityPathPart::new(s)
}

/// A name as an entity-path part that Rerun shows as it is, without
/// escapes: lower-case, each run of characters other than letters, digits,
/// `-` and `.` made one `_`, none at the ends (`Front Left` → `front_left`,
/// `front-right (FR)` → `front-right_fr`); `_` for a name of none of them.
fn clean_part(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut gap = false;
    for c in name.chars() {
        if c.is_alphanumeric() || c == '-' || c == '.' {
            if gap && !out.is_empty() {
                out.push('_');
            }
            gap = false;
            out.extend(c.to_lowercase());
        } else {
            gap = true;
        }
    }
    if out.is_empty() {
        out.push('_');
    }
    out
}

/// The entity-path parts of a list of names (the elements of one kind, an
/// array's elements), all different: each name's [`clean_part`]. A name
/// that is its own part keeps it; the others, in order, take the first of
/// `part`, `part_2`, `part_3`, … that is not taken, so that the same list
/// always gives the same parts.
pub fn entity_parts<S: AsRef<str>>(names: &[S]) -> Vec<String> {
    let clean: Vec<String> = names.iter().map(|n| clean_part(n.as_ref())).collect();
    let mut taken: std::collections::HashSet<String> = names
        .iter()
        .zip(&clean)
        .filter(|(n, c)| n.as_ref() == c.as_str())
        .map(|(_, c)| c.clone())
        .collect();
    let mut kept = std::collections::HashSet::new();
    names
        .iter()
        .zip(clean)
        .map(|(n, c)| {
            // The first name that is its own part has it.
            if n.as_ref() == c && kept.insert(c.clone()) {
                return c;
            }
            let mut p = c.clone();
            let mut k = 2;
            while taken.contains(&p) {
                p = format!("{c}_{k}");
                k += 1;
            }
            taken.insert(p.clone());
            p
        })
        .collect()
}

/// An element's name as the preset gives it, at its entity whose path
/// has it as `part` ([`entity_parts`]) where that is not the name itself:
/// `roadrig:name`, shown in the viewer's selection panel. (Not where they
/// are the same: a static row costs about 1 kB.)
fn log_name(rec: &RecordingStream, path: EntityPath, part: &str, name: &str) -> Result<()> {
    if part == name {
        return Ok(());
    }
    let field = ComponentIdentifier::try_new(NAME_FIELD)
        .map_err(|e| anyhow!("component {NAME_FIELD}: {e}"))?;
    let names: ArrayRef = Arc::new(StringArray::from(vec![name]));
    rec.log_static(
        path,
        &DynamicArchetype::new(SERIES_ARCHETYPE).with_component_from_data(field, names),
    )?;
    Ok(())
}

fn path(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| part(p)).collect())
}

fn ent(p: &str) -> EntityPath {
    path(&p.trim_start_matches('/').split('/').collect::<Vec<_>>())
}

const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

fn color(i: usize) -> Color {
    let [r, g, b] = PALETTE[i % PALETTE.len()];
    Color::from_rgb(r, g, b)
}

/// The length every series is cut to: the shortest one (a failed run may be ragged).
fn common_len(out: &RunOutput) -> usize {
    let mut n = out.time_s.len();
    let mut m = |len: usize| n = n.min(len);
    m(out.distance_m.len());
    for d in &out.dofs {
        m(d.displacement.len());
        m(d.velocity.len());
        m(d.acceleration.len());
    }
    for t in &out.tyres {
        for s in [
            &t.force_n,
            &t.deflection_m,
            &t.road_m,
            &t.road_effective_m,
            &t.damping_power_w,
            &t.damping_energy_j,
            &t.road_work_j,
        ] {
            m(s.len());
        }
        m(t.in_contact.len());
    }
    for d in &out.dampers {
        for s in [&d.force_n, &d.velocity_mps, &d.power_w, &d.energy_j] {
            m(s.len());
        }
    }
    for s in &out.springs {
        m(s.force_n.len());
        m(s.travel_m.len());
    }
    let e = &out.energy;
    for s in [
        &e.kinetic_j,
        &e.potential_j,
        &e.dissipated_j,
        &e.work_j,
        &e.residual_j,
    ] {
        m(s.len());
    }
    n
}

/// All time-series groups of a run, in logging order: one struct field per
/// group (its `path`, with `/` as nesting), one leaf per series.
///
/// Series that would only repeat another one exactly are left out: the
/// effective road of a tyre without enveloping where it equals the road
/// height (always, without enveloping), and the road work of a single tyre
/// where it equals the ledger's `work` (always, with one tyre).
fn groups<'a>(model: &Model, out: &'a RunOutput, n: usize) -> Vec<Group<'a>> {
    let same = |a: &[f64], b: &[f64]| a.len() >= n && b.len() >= n && a[..n] == b[..n];
    let mut g = Vec::new();
    for kind in [DofKind::Heave, DofKind::Pitch, DofKind::Roll] {
        let dofs: Vec<_> = out
            .dofs
            .iter()
            .filter(|d| d.name.ends_with(&format!(".{}", kind.label())))
            .collect();
        if dofs.is_empty() {
            continue;
        }
        let names: Vec<String> = dofs.iter().map(|d| d.name.clone()).collect();
        // Fields by body: `.bodies.heave.displacement.sprung`.
        let suffix = format!(".{}", kind.label());
        let bodies: Vec<String> = names
            .iter()
            .map(|n| n.strip_suffix(&suffix).unwrap_or(n).to_string())
            .collect();
        let (pd, pv, pa) = match kind {
            DofKind::Heave => (
                "bodies/heave/displacement",
                "bodies/heave/velocity",
                "bodies/heave/acceleration",
            ),
            DofKind::Pitch => (
                "bodies/pitch/displacement",
                "bodies/pitch/velocity",
                "bodies/pitch/acceleration",
            ),
            DofKind::Roll => (
                "bodies/roll/displacement",
                "bodies/roll/velocity",
                "bodies/roll/acceleration",
            ),
        };
        g.push(Group::with_fields(
            pd,
            names.clone(),
            &bodies,
            dofs.iter()
                .map(|d| Cow::from(&d.displacement[..]))
                .collect(),
        ));
        g.push(Group::with_fields(
            pv,
            names.clone(),
            &bodies,
            dofs.iter().map(|d| Cow::from(&d.velocity[..])).collect(),
        ));
        g.push(Group::with_fields(
            pa,
            names,
            &bodies,
            dofs.iter()
                .map(|d| Cow::from(&d.acceleration[..]))
                .collect(),
        ));
    }
    if !out.tyres.is_empty() {
        g.push(Group::new(
            "tyres/force",
            out.tyres
                .iter()
                .flat_map(|t| [format!("{} total", t.name), format!("{} dynamic", t.name)])
                .collect(),
            out.tyres
                .iter()
                .flat_map(|t| {
                    [
                        Cow::from(&t.force_n[..]),
                        Cow::from(t.dynamic_n().take(n).collect::<Vec<f64>>()),
                    ]
                })
                .collect(),
        ));
        let mut names = Vec::new();
        let mut series = Vec::new();
        for t in &out.tyres {
            names.push(format!("{} deflection", t.name));
            series.push(Cow::from(&t.deflection_m[..]));
            names.push(format!("{} road", t.name));
            series.push(Cow::from(&t.road_m[..]));
            let envelopes = model
                .tyres
                .iter()
                .any(|m| m.name == t.name && m.envelope.is_some());
            if envelopes || !same(&t.road_effective_m, &t.road_m) {
                names.push(format!("{} effective road", t.name));
                series.push(Cow::from(&t.road_effective_m[..]));
            }
        }
        g.push(Group::new("tyres/vertical", names, series));
    }
    if !out.springs.is_empty() {
        g.push(Group::new(
            "suspension/travel",
            out.springs.iter().map(|s| s.name.clone()).collect(),
            out.springs
                .iter()
                .map(|s| Cow::from(&s.travel_m[..]))
                .collect(),
        ));
    }
    if !out.springs.is_empty() || !out.dampers.is_empty() {
        g.push(Group::new(
            "suspension/force",
            out.springs
                .iter()
                .map(|s| format!("{} spring", s.name))
                .chain(out.dampers.iter().map(|d| format!("{} damper", d.name)))
                .collect(),
            out.springs
                .iter()
                .map(|s| Cow::from(&s.force_n[..]))
                .chain(out.dampers.iter().map(|d| Cow::from(&d.force_n[..])))
                .collect(),
        ));
    }
    if !out.dampers.is_empty() {
        g.push(Group::new(
            "suspension/damper_velocity",
            out.dampers.iter().map(|d| d.name.clone()).collect(),
            out.dampers
                .iter()
                .map(|d| Cow::from(&d.velocity_mps[..]))
                .collect(),
        ));
    }
    if !out.dampers.is_empty() || !out.tyres.is_empty() {
        g.push(Group::new(
            "energy/power",
            out.dampers
                .iter()
                .map(|d| format!("{} damper", d.name))
                .chain(out.tyres.iter().map(|t| format!("{} tyre damping", t.name)))
                .collect(),
            out.dampers
                .iter()
                .map(|d| Cow::from(&d.power_w[..]))
                .chain(out.tyres.iter().map(|t| Cow::from(&t.damping_power_w[..])))
                .collect(),
        ));
    }
    let e = &out.energy;
    let mut names: Vec<String> = ["kinetic", "potential", "dissipated", "work", "residual"]
        .map(String::from)
        .to_vec();
    let mut series: Vec<Cow<'a, [f64]>> = [
        &e.kinetic_j,
        &e.potential_j,
        &e.dissipated_j,
        &e.work_j,
        &e.residual_j,
    ]
    .map(|s| Cow::from(&s[..]))
    .to_vec();
    for d in &out.dampers {
        names.push(format!("{} damper", d.name));
        series.push(Cow::from(&d.energy_j[..]));
    }
    for t in &out.tyres {
        names.push(format!("{} tyre damping", t.name));
        series.push(Cow::from(&t.damping_energy_j[..]));
        if out.tyres.len() > 1 || !same(&t.road_work_j, &e.work_j) {
            names.push(format!("{} road work", t.name));
            series.push(Cow::from(&t.road_work_j[..]));
        }
    }
    g.push(Group::new("energy/ledger", names, series));
    g
}

/// A struct field name the viewer's selectors accept (ASCII letters, digits,
/// `-`, `_`), unique among `taken`.
fn field_name(name: &str, taken: &[String]) -> String {
    let mut f: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if f.is_empty() {
        f.push('_');
    }
    let base = f.clone();
    let mut k = 2;
    while taken.contains(&f) {
        f = format!("{base}_{k}");
        k += 1;
    }
    f
}

/// The `/series` struct of a block of rows: nested by group path, one
/// `Float64` leaf per series.
fn series_struct(groups: &[Group], rows: &[usize], f32: bool) -> ArrayRef {
    enum Node {
        Leaf(ArrayRef),
        Branch(Vec<(String, Node)>),
    }
    fn insert(branch: &mut Vec<(String, Node)>, path: &[&str], leaf: ArrayRef) {
        let (head, rest) = (path[0], &path[1..]);
        if rest.is_empty() {
            branch.push((head.to_string(), Node::Leaf(leaf)));
            return;
        }
        let k = match branch.iter().position(|(n, _)| n == head) {
            Some(k) => k,
            None => {
                branch.push((head.to_string(), Node::Branch(Vec::new())));
                branch.len() - 1
            }
        };
        if let Node::Branch(b) = &mut branch[k].1 {
            insert(b, rest, leaf);
        }
    }
    fn build(node: Node) -> ArrayRef {
        match node {
            Node::Leaf(a) => a,
            Node::Branch(b) => Arc::new(StructArray::from(
                b.into_iter()
                    .map(|(name, n)| {
                        let a = build(n);
                        (Arc::new(Field::new(name, a.data_type().clone(), false)), a)
                    })
                    .collect::<Vec<_>>(),
            )),
        }
    }
    let mut root = Vec::new();
    for g in groups {
        let parts: Vec<&str> = g.path.split('/').collect();
        for (field, s) in g.fields.iter().zip(&g.series) {
            let mut p = parts.clone();
            p.push(field);
            let leaf: ArrayRef = if f32 {
                Arc::new(rows.iter().map(|&i| s[i] as f32).collect::<Float32Array>())
            } else {
                Arc::new(rows.iter().map(|&i| s[i]).collect::<Float64Array>())
            };
            insert(&mut root, &p, leaf);
        }
    }
    build(Node::Branch(root))
}

fn time_columns(out: &RunOutput, idx: &[usize]) -> [TimeColumn; 2] {
    [
        TimeColumn::new_duration_secs(TIMELINE_TIME, idx.iter().map(|&i| out.time_s[i])),
        TimeColumn::new_sequence(TIMELINE_DISTANCE, idx.iter().map(|&i| distance_mm(out, i))),
    ]
}

fn distance_mm(out: &RunOutput, i: usize) -> i64 {
    let d = out.distance_m[i];
    if d.is_finite() {
        (d * 1000.0).round() as i64
    } else {
        0
    }
}

fn log_all(
    rec: &RecordingStream,
    model: &Model,
    road: &Road,
    out: &RunOutput,
    info: &RecordingInfo,
    opts: &RerunOptions,
    groups: &[Group],
) -> Result<()> {
    log_documents(rec, model, out, info)?;
    let n = common_len(out);
    if n == 0 {
        return Ok(());
    }
    let field = ComponentIdentifier::try_new(SERIES_FIELD)
        .map_err(|e| anyhow!("component {SERIES_FIELD}: {e}"))?;
    let mut idx: Vec<usize> = (0..n).step_by(opts.decimate.max(1)).collect();
    // The last sample too, so that the plots reach the run's end.
    if idx.last() != Some(&(n - 1)) {
        idx.push(n - 1);
    }
    for (b, block) in idx.chunks(BLOCK_ROWS).enumerate() {
        if !groups.is_empty() {
            let columns = DynamicArchetype::new(SERIES_ARCHETYPE)
                .with_component_from_data(field, series_struct(groups, block, opts.f32))
                .as_serialized_batches()
                .into_iter()
                .map(|c| c.column_of_unit_batches())
                .collect::<Result<Vec<_>, _>>()?;
            rec.send_columns(ent(SERIES_ENTITY), time_columns(out, block), columns)?;
        }
        if b % FLUSH_EVERY_BLOCKS == FLUSH_EVERY_BLOCKS - 1 {
            rec.flush_with_timeout(FLUSH_TIMEOUT)
                .map_err(|e| anyhow!("writing the Rerun recording: {e}"))?;
        }
    }
    log_contact(rec, out, n)?;
    log_scene(rec, model, road, out, n, opts)?;
    Ok(())
}

/// Contact flags (1 = in contact) at the first and last sample and at every change.
fn log_contact(rec: &RecordingStream, out: &RunOutput, n: usize) -> Result<()> {
    if out.tyres.is_empty() {
        return Ok(());
    }
    let k = out.tyres.len();
    rec.log_static(
        ent("tyres/contact"),
        &SeriesLines::new()
            .with_names(out.tyres.iter().map(|t| t.name.as_str()))
            .with_colors((0..k).map(color))
            .with_many_interpolation_mode(std::iter::repeat_n(InterpolationMode::StepAfter, k)),
    )?;
    let idx: Vec<usize> = (0..n)
        .filter(|&i| {
            i == 0
                || i + 1 == n
                || out
                    .tyres
                    .iter()
                    .any(|t| t.in_contact[i] != t.in_contact[i - 1])
        })
        .collect();
    for block in idx.chunks(BLOCK_ROWS) {
        let flat: Vec<f64> = block
            .iter()
            .flat_map(|&i| {
                out.tyres
                    .iter()
                    .map(move |t| if t.in_contact[i] { 1.0 } else { 0.0 })
            })
            .collect();
        rec.send_columns(
            ent("tyres/contact"),
            time_columns(out, block),
            Scalars::new(flat).columns(std::iter::repeat_n(k, block.len()))?,
        )?;
    }
    Ok(())
}

/// Text documents and static metric scalars.
fn log_documents(
    rec: &RecordingStream,
    model: &Model,
    out: &RunOutput,
    info: &RecordingInfo,
) -> Result<()> {
    let n = common_len(out);
    let t_end = if n > 0 { out.time_s[n - 1] } else { 0.0 };
    let d_end = if n > 0 { out.distance_m[n - 1] } else { 0.0 };
    let mut md = format!(
        "# {}\n\n| | |\n|---|---|\n| preset | {} |\n| model | {} ({} DOF) |\n| road | {} |\n| speed | {:.2} m/s ({:.1} km/h) |\n| time step | {} s |\n| integrator | {} |\n| samples | {} |\n| simulated | {:.3} s, {:.1} m |\n",
        info.recording_name(),
        info.title(),
        model.name,
        model.n_dofs(),
        if info.road.is_empty() {
            "-"
        } else {
            &info.road
        },
        info.speed_mps,
        info.speed_mps * 3.6,
        info.dt_s,
        info.integrator,
        n,
        t_end,
        d_end,
    );
    if !info.overrides.is_empty() {
        md.push_str("\n## Overrides\n\n");
        for o in &info.overrides {
            md.push_str(&format!("- {}\n", code_span(o)));
        }
    }
    md.push_str("\n## Static loads\n\n| tyre | axle | static load (N) |\n|---|---|---|\n");
    for t in &out.tyres {
        md.push_str(&format!(
            "| {} | {} | {:.1} |\n",
            t.name, t.axle, t.static_n
        ));
    }
    rec.log_static(ent("run/info"), &TextDocument::from_markdown(md))?;
    let metrics = if info.metrics_text.is_empty() {
        "*(no metrics)*".to_string()
    } else {
        info.metrics_text.clone()
    };
    rec.log_static(ent("run/metrics"), &TextDocument::from_markdown(metrics))?;
    rec.log_static(
        ent("run/parameters"),
        &TextDocument::from_markdown(format!(
            "```toml\n{}\n```\n",
            info.parameters_toml.trim_end()
        )),
    )?;
    let mut leaves = Vec::new();
    let mut names = Vec::new();
    numeric_leaves(
        &metric_tree(&info.metrics),
        &mut vec![],
        &mut leaves,
        &mut names,
    );
    let metric_path = |parts: &[String]| {
        let mut p = vec![part("metrics")];
        p.extend(parts.iter().map(|s| part(s)));
        EntityPath::new(p)
    };
    for (parts, v) in leaves {
        rec.log_static(metric_path(&parts), &Scalars::new([v]))?;
    }
    for (parts, name) in names {
        let last = parts.last().map_or("", String::as_str);
        log_name(rec, metric_path(&parts), last, &name)?;
    }
    let tyre_parts = entity_parts(&out.tyres.iter().map(|t| &t.name).collect::<Vec<_>>());
    for (t, tp) in out.tyres.iter().zip(&tyre_parts) {
        let p = path(&["tyres", "static_load", tp]);
        rec.log_static(p.clone(), &Scalars::new([t.static_n]))?;
        log_name(rec, p, tp, &t.name)?;
    }
    Ok(())
}

/// Markdown inline code of `s`, whatever backticks it holds.
fn code_span(s: &str) -> String {
    let mut longest = 0;
    let mut run = 0;
    for c in s.chars() {
        run = if c == '`' { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    let fence = "`".repeat(longest + 1);
    if longest == 0 {
        format!("{fence}{s}{fence}")
    } else {
        format!("{fence} {s} {fence}")
    }
}

/// The `run --json` object as the tree under `/metrics`: the keys of a
/// `metrics` object move up into the object that holds it (the top level
/// and every window), so that `/metrics/metrics/comfort` is
/// `/metrics/comfort`. A key both have keeps the outer value under
/// [`outer_key`] (the top level's `energy`, the energy ledger's totals over
/// the whole run, is `energy_ledger`, beside the metrics' `energy`).
pub fn metric_tree(v: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match v {
        Value::Object(m) => {
            let inner = m.get("metrics").and_then(Value::as_object);
            let mut out = serde_json::Map::new();
            for (k, x) in m {
                match inner {
                    Some(_) if k == "metrics" => {}
                    Some(inner) if inner.contains_key(k) => {
                        out.insert(outer_key(k), metric_tree(x));
                    }
                    _ => {
                        out.insert(k.clone(), metric_tree(x));
                    }
                }
            }
            for (k, x) in inner.into_iter().flatten() {
                out.insert(k.clone(), metric_tree(x));
            }
            Value::Object(out)
        }
        Value::Array(a) => Value::Array(a.iter().map(metric_tree).collect()),
        x => x.clone(),
    }
}

/// The name of an outer key that a hoisted `metrics` object also has.
fn outer_key(k: &str) -> String {
    match k {
        "energy" => "energy_ledger".into(),
        _ => format!("{k}_run"),
    }
}

/// The keys that name an array's elements, in the order they are looked
/// for: an element's own `name`, the `axle` of an axle's damage, the
/// `wheel_path` of an aggregate force.
const ELEMENT_NAME_KEYS: [&str; 3] = ["name", "axle", "wheel_path"];

/// The names of an array's elements, if it is a list of objects that each
/// have a string under the same one of [`ELEMENT_NAME_KEYS`].
fn element_names(a: &[serde_json::Value]) -> Option<Vec<String>> {
    if a.is_empty() {
        return None;
    }
    ELEMENT_NAME_KEYS.iter().find_map(|key| {
        a.iter()
            .map(|x| {
                x.get(key)
                    .and_then(serde_json::Value::as_str)
                    .filter(|n| !n.is_empty())
                    .map(str::to_string)
            })
            .collect::<Option<Vec<_>>>()
    })
}

/// Numeric leaves of a JSON value with their key paths, and the named
/// elements' paths with their names: array elements by their names (see
/// [`element_names`]) made path parts by [`entity_parts`], else by index.
pub fn numeric_leaves(
    v: &serde_json::Value,
    prefix: &mut Vec<String>,
    out: &mut Vec<(Vec<String>, f64)>,
    names: &mut Vec<(Vec<String>, String)>,
) {
    match v {
        serde_json::Value::Number(x) => {
            if let Some(f) = x.as_f64() {
                out.push((prefix.clone(), f));
            }
        }
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                prefix.push(k.clone());
                numeric_leaves(x, prefix, out, names);
                prefix.pop();
            }
        }
        serde_json::Value::Array(a) => {
            let named = element_names(a);
            let parts = named.as_deref().map(entity_parts);
            for (k, x) in a.iter().enumerate() {
                prefix.push(match &parts {
                    Some(p) => p[k].clone(),
                    None => k.to_string(),
                });
                if let Some(n) = &named {
                    names.push((prefix.clone(), n[k].clone()));
                }
                numeric_leaves(x, prefix, out, names);
                prefix.pop();
            }
        }
        _ => {}
    }
}

// ---------------------------------------------------------------------------
// 3D scene

/// Quaternion (x, y, z, w) for pitch θ (nose up) then roll φ (left side up), small angles allowed any size.
fn body_quat(pitch: f64, roll: f64) -> [f32; 4] {
    // Nose up = rotation about +y by -θ; left side up = rotation about +x by +φ.
    let (sy, cy) = (-pitch / 2.0).sin_cos();
    let (sx, cx) = (roll / 2.0).sin_cos();
    // q = qy ⊗ qx, qy = (0, sy, 0, cy), qx = (sx, 0, 0, cx)
    let w = cy * cx;
    let x = cy * sx;
    let y = sy * cx;
    let z = -sy * sx;
    [x as f32, y as f32, z as f32, w as f32]
}

fn quat_y(angle: f64) -> [f32; 4] {
    let (s, c) = (angle / 2.0).sin_cos();
    [0.0, s as f32, 0.0, c as f32]
}

/// Sample indices of the scene frames: about `fps` per simulated second.
fn frame_indices(out: &RunOutput, n: usize, fps: f64) -> Vec<usize> {
    let fps = if fps.is_finite() && fps > 0.0 {
        fps
    } else {
        60.0
    };
    // Frame k is the first sample at or after t0 + k / fps.
    let mut idx = Vec::new();
    let t0 = out.time_s.first().copied().unwrap_or(0.0);
    let mut next = f64::NEG_INFINITY;
    for i in 0..n {
        let t = out.time_s[i];
        if t >= next - 1e-9 {
            idx.push(i);
            let k = ((t - t0) * fps + 1e-6).floor() + 1.0;
            next = if k.is_finite() {
                t0 + k / fps
            } else {
                f64::INFINITY
            };
        }
    }
    if let Some(&last) = idx.last()
        && last + 1 != n
    {
        idx.push(n - 1);
    }
    idx
}

/// Nominal height of an attachment point and whether it lies on a body.
fn attach_z(model: &Model, a: &Attach, other: &Attach) -> f64 {
    let center = |a: &Attach| a.body.map(|b| model.bodies[b].position_m[2]);
    match (center(a), center(other)) {
        (Some(z), Some(zo)) => {
            let h = model.bodies[a.body.unwrap_or_default()].size_m[2] / 2.0;
            if z >= zo { z - h } else { z + h }
        }
        (Some(z), None) => z, // the ground end decides
        (None, Some(zo)) => {
            let b = &model.bodies[other.body.unwrap_or_default()];
            zo - b.size_m[2] / 2.0 - 0.25
        }
        (None, None) => 0.0,
    }
}

fn element_strip(
    model: &Model,
    upper: &Attach,
    lower: &Attach,
    q: &[f64],
    dx: f64,
) -> Vec<[f32; 3]> {
    let end = |a: &Attach, o: &Attach| {
        let mut z = attach_z(model, a, o);
        if a.body.is_some() && o.body.is_none() {
            let b = &model.bodies[a.body.unwrap_or_default()];
            z -= b.size_m[2] / 2.0;
        }
        [(a.x_m + dx) as f32, a.y_m as f32, (z + a.value(q)) as f32]
    };
    vec![end(upper, lower), end(lower, upper)]
}

fn wheel_geometry(radius: f64) -> Vec<Vec<[f32; 3]>> {
    let r = radius as f32;
    let circle: Vec<[f32; 3]> = (0..=32)
        .map(|k| {
            let a = k as f32 / 32.0 * std::f32::consts::TAU;
            [r * a.cos(), 0.0, r * a.sin()]
        })
        .collect();
    vec![
        circle,
        vec![[-r, 0.0, 0.0], [r, 0.0, 0.0]],
        vec![[0.0, 0.0, -r], [0.0, 0.0, r]],
    ]
}

fn log_scene(
    rec: &RecordingStream,
    model: &Model,
    road: &Road,
    out: &RunOutput,
    n: usize,
    opts: &RerunOptions,
) -> Result<()> {
    // The data is x forward, y left, z up. Declaring x as "right" and y as
    // "forward" (RFU, the same right-handed axes) makes the viewer's default
    // camera look at the vehicle from its right side, wheels face-on, with
    // the direction of travel to the right.
    rec.log_static(ent("scene"), &ViewCoordinates::RFU())?;
    let frames = frame_indices(out, n, opts.scene_fps);
    if frames.is_empty() || out.dofs.len() != model.dofs.len() {
        return Ok(());
    }
    let times = time_columns(out, &frames);
    let q_at = |i: usize| -> Vec<f64> { out.dofs.iter().map(|d| d.displacement[i]).collect() };
    let qs: Vec<Vec<f64>> = frames.iter().map(|&i| q_at(i)).collect();

    // Leading axle position in the vehicle frame: wheel x + lag.
    let x_lead = model
        .tyres
        .iter()
        .map(|t| t.wheel.x_m + t.lag_m)
        .fold(f64::NEG_INFINITY, f64::max);
    let x_lead = if x_lead.is_finite() { x_lead } else { 0.0 };

    // Vehicle frame moves along the road.
    rec.send_columns(
        ent("scene/vehicle"),
        times.clone(),
        Transform3D::new()
            .with_many_translation(
                frames
                    .iter()
                    .map(|&i| [(out.distance_m[i] - x_lead) as f32, 0.0, 0.0]),
            )
            .columns_of_unit_batches()?,
    )?;

    // Bodies.
    let body_parts = entity_parts(&model.bodies.iter().map(|b| &b.name).collect::<Vec<_>>());
    for (b, bp) in model.bodies.iter().zip(&body_parts) {
        let p = path(&["scene", "vehicle", "bodies", bp]);
        log_name(rec, p.clone(), bp, &b.name)?;
        let [l, w, h] = b.size_m;
        let c = match b.role {
            crate::model::BodyRole::Cabin => [120, 160, 220],
            crate::model::BodyRole::Sprung => [70, 110, 190],
            crate::model::BodyRole::Unsprung => [90, 90, 90],
            crate::model::BodyRole::Pavement => [150, 120, 80],
        };
        rec.log_static(
            p.clone(),
            &Boxes3D::from_half_sizes([[(l / 2.0) as f32, (w / 2.0) as f32, (h / 2.0) as f32]])
                .with_colors([Color::from_unmultiplied_rgba(c[0], c[1], c[2], 200)])
                .with_fill_mode(FillMode::Solid)
                // Labels on the vehicle's own bodies only: wheel and pavement
                // labels would overlap them.
                .with_labels(
                    matches!(
                        b.role,
                        crate::model::BodyRole::Cabin | crate::model::BodyRole::Sprung
                    )
                    .then_some(b.name.as_str()),
                ),
        )?;
        let [x, y, z] = b.position_m;
        let mut transform = Transform3D::new().with_many_translation(
            qs.iter()
                .map(|q| [x as f32, y as f32, (z + q[b.heave]) as f32]),
        );
        // A body that neither pitches nor rolls keeps its orientation: no rotation per frame.
        if b.pitch.is_some() || b.roll.is_some() {
            transform = transform.with_many_quaternion(qs.iter().map(|q| {
                let th = b.pitch.map_or(0.0, |k| q[k]);
                let ph = b.roll.map_or(0.0, |k| q[k]);
                RotationQuat(Quaternion::from_xyzw(body_quat(th, ph)))
            }));
        }
        rec.send_columns(p, times.clone(), transform.columns_of_unit_batches()?)?;
    }

    // Springs and dampers as segments.
    if !model.springs.is_empty() {
        let strips: Vec<Vec<[f32; 3]>> = qs
            .iter()
            .flat_map(|q| {
                model
                    .springs
                    .iter()
                    .map(move |s| element_strip(model, &s.upper, &s.lower, q, 0.0))
            })
            .collect();
        rec.log_static(
            ent("scene/vehicle/springs"),
            &LineStrips3D::update_fields()
                .with_colors([Color::from_rgb(40, 170, 60)])
                .with_radii([0.02f32]),
        )?;
        rec.send_columns(
            ent("scene/vehicle/springs"),
            times.clone(),
            LineStrips3D::new(strips)
                .columns(std::iter::repeat_n(model.springs.len(), frames.len()))?,
        )?;
    }
    if !model.dampers.is_empty() {
        let strips: Vec<Vec<[f32; 3]>> = qs
            .iter()
            .flat_map(|q| {
                model
                    .dampers
                    .iter()
                    .map(move |d| element_strip(model, &d.upper, &d.lower, q, 0.08))
            })
            .collect();
        rec.log_static(
            ent("scene/vehicle/dampers"),
            &LineStrips3D::update_fields()
                .with_colors([Color::from_rgb(220, 120, 30)])
                .with_radii([0.03f32]),
        )?;
        rec.send_columns(
            ent("scene/vehicle/dampers"),
            times.clone(),
            LineStrips3D::new(strips)
                .columns(std::iter::repeat_n(model.dampers.len(), frames.len()))?,
        )?;
    }

    // Wheels (rolling) and tyre-force arrows (force on the road, 0.5 m per static load).
    let tyre_index: Vec<Option<usize>> = model
        .tyres
        .iter()
        .map(|t| out.tyres.iter().position(|s| s.name == t.name))
        .collect();
    let tyre_parts = entity_parts(&model.tyres.iter().map(|t| &t.name).collect::<Vec<_>>());
    for (t, tp) in model.tyres.iter().zip(&tyre_parts) {
        let p = path(&["scene", "vehicle", "wheels", tp]);
        log_name(rec, p.clone(), tp, &t.name)?;
        rec.log_static(
            p.clone(),
            &LineStrips3D::new(wheel_geometry(t.radius_m))
                .with_colors([Color::from_rgb(215, 215, 215)])
                .with_radii([0.02f32]),
        )?;
        let z0 = t
            .wheel
            .body
            .map_or(t.radius_m, |b| model.bodies[b].position_m[2]);
        rec.send_columns(
            p,
            times.clone(),
            Transform3D::new()
                .with_many_translation(qs.iter().map(|q| {
                    [
                        t.wheel.x_m as f32,
                        t.wheel.y_m as f32,
                        (z0 + t.wheel.value(q)) as f32,
                    ]
                }))
                .with_many_quaternion(frames.iter().map(|&i| {
                    RotationQuat(Quaternion::from_xyzw(quat_y(
                        (out.distance_m[i] - t.lag_m) / t.radius_m.max(0.05),
                    )))
                }))
                .columns_of_unit_batches()?,
        )?;
    }
    if !model.tyres.is_empty() {
        let mut origins = Vec::with_capacity(frames.len() * model.tyres.len());
        let mut vectors = Vec::with_capacity(frames.len() * model.tyres.len());
        for &i in &frames {
            for (k, t) in model.tyres.iter().enumerate() {
                let (f, st, zr) = match tyre_index[k] {
                    Some(j) => (
                        out.tyres[j].force_n[i],
                        out.tyres[j].static_n,
                        out.tyres[j].road_m[i],
                    ),
                    None => (0.0, 1.0, 0.0),
                };
                let scale = if st > 1.0 { 0.5 / st } else { 0.5 / 10_000.0 };
                // Beside the wheel on the camera's side, not hidden in its box.
                let y = t.wheel.y_m - TYRE_ARROW_OFFSET_M;
                origins.push([t.wheel.x_m as f32, y as f32, zr as f32]);
                // The road's force on the tyre: up from the contact point, 0.5 m = static load.
                vectors.push([0.0f32, 0.0, (f * scale) as f32]);
            }
        }
        rec.log_static(
            ent("scene/vehicle/tyre_forces"),
            &Arrows3D::update_fields()
                .with_colors([Color::from_rgb(214, 39, 40)])
                .with_radii([0.025f32]),
        )?;
        rec.send_columns(
            ent("scene/vehicle/tyre_forces"),
            times.clone(),
            Arrows3D::from_vectors(vectors)
                .with_origins(origins)
                .columns(std::iter::repeat_n(model.tyres.len(), frames.len()))?,
        )?;
    }

    log_road(rec, model, road, out, &frames, x_lead)?;
    Ok(())
}

/// Tyre-force arrows are drawn this far to the right of their wheel (towards
/// the default camera), m.
const TYRE_ARROW_OFFSET_M: f64 = 0.35;

/// Road line strips in the vehicle frame, one per scene frame: the road from
/// [`ROAD_MARGIN_M`] behind the rearmost part of the vehicle to as far ahead
/// of the front. The window stays put in the 3D view (a steady camera) and
/// the road runs under the vehicle (a sense of travel).
const ROAD_MARGIN_M: f64 = 1.5;
const ROAD_DX_M: f64 = 0.2;

fn log_road(
    rec: &RecordingStream,
    model: &Model,
    road: &Road,
    out: &RunOutput,
    frames: &[usize],
    x_lead: f64,
) -> Result<()> {
    let xs = model
        .tyres
        .iter()
        .map(|t| t.wheel.x_m)
        .chain(model.bodies.iter().flat_map(|b| {
            [
                b.position_m[0] - b.size_m[0] / 2.0,
                b.position_m[0] + b.size_m[0] / 2.0,
            ]
        }));
    let (x_min, x_max) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (x_min, x_max) = if x_min.is_finite() {
        (x_min - ROAD_MARGIN_M, x_max + ROAD_MARGIN_M)
    } else {
        (-2.0, 2.0)
    };
    let points = ((x_max - x_min) / ROAD_DX_M).ceil() as usize + 1;
    let mut tracks: Vec<(&str, Side, f64)> = Vec::new();
    let y_of = |side: Side| {
        let ys: Vec<f64> = model
            .tyres
            .iter()
            .filter(|t| t.side == side)
            .map(|t| t.wheel.y_m)
            .collect();
        (!ys.is_empty()).then(|| ys.iter().sum::<f64>() / ys.len() as f64)
    };
    if let Some(y) = y_of(Side::Left).or(if model.tyres.is_empty() {
        Some(0.0)
    } else {
        None
    }) {
        tracks.push(("left", Side::Left, y));
    }
    if let Some(y) = y_of(Side::Right) {
        tracks.push(("right", Side::Right, y));
    }
    let times = time_columns(out, frames);
    for (name, side, y) in tracks {
        let track = road.track(side);
        let strips: Vec<Vec<[f32; 3]>> = frames
            .iter()
            .map(|&i| {
                let d = out.distance_m[i];
                let d = if d.is_finite() { d } else { 0.0 };
                // Vehicle-frame x shows road position x + d − x_lead.
                (0..points)
                    .map(|k| {
                        let x = x_min + k as f64 * ROAD_DX_M;
                        [x as f32, y as f32, track.eval(x + d - x_lead).0 as f32]
                    })
                    .collect()
            })
            .collect();
        let p = path(&["scene", "vehicle", "road", name]);
        rec.log_static(
            p.clone(),
            &LineStrips3D::update_fields()
                .with_colors([Color::from_rgb(205, 185, 140)])
                .with_radii([0.025f32]),
        )?;
        rec.send_columns(
            p,
            times.clone(),
            LineStrips3D::new(strips).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Layout

/// A time-series view of some groups' series, each a `SeriesLines` visualizer
/// reading its leaf of `/series` (component mapping with a selector), with
/// its legend name and a colour of its own in the view.
fn ts(name: &str, groups: &[&Group]) -> Option<ContainerLike> {
    // Groups that share legend names in one panel (a DOF's rate and
    // acceleration) get their quantity appended: `body.pitch velocity`.
    let qualify = groups.len() > 1
        && groups
            .iter()
            .skip(1)
            .any(|g| g.names.iter().any(|n| groups[0].names.contains(n)));
    let visualizers: Vec<Visualizer> = groups
        .iter()
        .flat_map(|g| (0..g.names.len()).map(move |k| (*g, k)))
        .enumerate()
        .map(|(j, (g, k))| {
            let legend = if qualify {
                let quantity = g.path.rsplit('/').next().unwrap_or_default();
                format!("{} {quantity}", g.names[k])
            } else {
                g.names[k].clone()
            };
            SeriesLines::new()
                .with_names([legend.as_str()])
                .with_colors([color(j)])
                .visualizer()
                .with_mappings([
                    VisualizerComponentMapping::new_source_component_with_selector(
                        Scalars::descriptor_scalars().component,
                        SERIES_COMPONENT,
                        g.selector(k),
                    )
                    .into(),
                ])
        })
        .collect();
    if visualizers.is_empty() {
        return None;
    }
    Some(
        TimeSeriesView::new(name)
            .with_origin("/")
            .with_contents([format!("+ /{SERIES_ENTITY}")])
            .with_overrides(ent(SERIES_ENTITY), visualizers)
            .into(),
    )
}

/// The default layout: the 3D rig and documents on the left, time series
/// grouped by meaning on the right, time panel on `sim_time`.
fn blueprint(out: &RunOutput, groups: &[Group]) -> Blueprint {
    let g = |path: &str| groups.iter().filter(|g| g.path == path).collect::<Vec<_>>();
    let g2 = |a: &str, b: &str| {
        groups
            .iter()
            .filter(|g| g.path == a || g.path == b)
            .collect::<Vec<_>>()
    };
    let motions: Vec<ContainerLike> = [
        ts("Body heave (m)", &g("bodies/heave/displacement")),
        ts("Body heave velocity (m/s)", &g("bodies/heave/velocity")),
        ts(
            "Body heave acceleration (m/s²)",
            &g("bodies/heave/acceleration"),
        ),
        ts("Pitch (rad)", &g("bodies/pitch/displacement")),
        ts(
            "Pitch rate (rad/s) / acceleration (rad/s²)",
            &g2("bodies/pitch/velocity", "bodies/pitch/acceleration"),
        ),
        ts("Roll (rad)", &g("bodies/roll/displacement")),
        ts(
            "Roll rate (rad/s) / acceleration (rad/s²)",
            &g2("bodies/roll/velocity", "bodies/roll/acceleration"),
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    let contact: Option<ContainerLike> = (!out.tyres.is_empty()).then(|| {
        TimeSeriesView::new("Tyre contact (1 = on the road)")
            .with_origin("/")
            .with_contents(["+ /tyres/contact"])
            .into()
    });
    let tab_groups: Vec<Vec<ContainerLike>> = vec![
        [
            ts("Tyre forces (N)", &g("tyres/force")),
            contact,
            ts("Tyre deflection, road at wheels (m)", &g("tyres/vertical")),
        ]
        .into_iter()
        .flatten()
        .collect(),
        motions,
        [
            ts("Suspension travel (m)", &g("suspension/travel")),
            ts("Spring and damper forces (N)", &g("suspension/force")),
            ts("Damper velocities (m/s)", &g("suspension/damper_velocity")),
        ]
        .into_iter()
        .flatten()
        .collect(),
        [
            ts("Energy ledger (J)", &g("energy/ledger")),
            ts("Dissipated power (W)", &g("energy/power")),
        ]
        .into_iter()
        .flatten()
        .collect(),
    ];
    let left = Vertical::new([
        Spatial3DView::new("Rig")
            .with_origin("/scene/vehicle")
            .with_contents(["+ /scene/**"])
            .into(),
        Tabs::new([
            TextDocumentView::new("Metrics")
                .with_origin("/run/metrics")
                .into(),
            TextDocumentView::new("Run").with_origin("/run/info").into(),
            TextDocumentView::new("Parameters")
                .with_origin("/run/parameters")
                .into(),
            DataframeView::new("Metric values")
                .with_origin("/metrics")
                .into(),
        ])
        .into(),
    ])
    .with_row_shares([2.0, 1.0]);
    let right = Vertical::new(
        tab_groups
            .into_iter()
            .filter(|t| !t.is_empty())
            .map(|t| Tabs::new(t).into()),
    );
    // Half the width for the rig: the default camera needs room for a long vehicle.
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([1.0, 1.0]))
        .with_time_panel(TimePanel::new().with_timeline(TIMELINE_TIME))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternions_follow_sign_conventions() {
        // Pitch nose up: the +x axis tilts up.
        let [x, y, z, w] = body_quat(0.1, 0.0);
        let (x, y, z, w) = (x as f64, y as f64, z as f64, w as f64);
        // rotate (1,0,0): z component = 2(xz - wy)
        let zc = 2.0 * (x * z - w * y);
        assert!((zc - 0.1f64.sin()).abs() < 1e-6, "{zc}");
        // Roll left side up: +y axis tilts up: z component of rotated (0,1,0) = 2(yz + wx)
        let [x, y, z, w] = body_quat(0.0, 0.2);
        let zc = 2.0 * (y as f64 * z as f64 + w as f64 * x as f64);
        assert!((zc - 0.2f64.sin()).abs() < 1e-6, "{zc}");
    }

    #[test]
    fn numeric_leaves_walks_objects_and_arrays() {
        let v = serde_json::json!({"a": 1, "b": {"c": [2.5, "x", {"d": 3}]}, "e": true});
        let mut out = vec![];
        numeric_leaves(&v, &mut vec![], &mut out, &mut vec![]);
        let paths: Vec<String> = out.iter().map(|(p, _)| p.join("/")).collect();
        assert_eq!(paths, ["a", "b/c/0", "b/c/2/d"]);
    }

    #[test]
    fn array_elements_are_named_by_their_name() {
        let v = serde_json::json!({
            "tyres": [{"name": "front_left", "axle": "front", "dlc": 0.1}, {"name": "Rear Left", "dlc": 0.2}],
            "axles": [{"axle": "front", "dlc": 0.3}, {"axle": "rear/drive", "dlc": 0.4}],
            "paths": [{"wheel_path": "left", "p95_ratio": 1.5}],
            "twice": [{"name": "a", "x": 1}, {"name": "a", "x": 2}],
            "half": [{"name": "a", "x": 1}, {"x": 2}],
            "loads": [10.0, 20.0],
        });
        let (mut out, mut names) = (vec![], vec![]);
        numeric_leaves(&v, &mut vec![], &mut out, &mut names);
        let mut paths: Vec<String> = out.iter().map(|(p, _)| p.join("/")).collect();
        paths.sort();
        assert_eq!(
            paths,
            [
                "axles/front/dlc",
                "axles/rear_drive/dlc",
                "half/0/x",
                "half/1/x",
                "loads/0",
                "loads/1",
                "paths/left/p95_ratio",
                "twice/a/x",
                "twice/a_2/x",
                "tyres/front_left/dlc",
                "tyres/rear_left/dlc",
            ]
        );
        let names: Vec<(String, &str)> = names
            .iter()
            .map(|(p, n)| (p.join("/"), n.as_str()))
            .collect();
        assert!(names.contains(&("tyres/rear_left".into(), "Rear Left")));
        assert!(names.contains(&("axles/rear_drive".into(), "rear/drive")));
        assert!(names.contains(&("twice/a_2".into(), "a")));
        assert!(!names.iter().any(|(p, _)| p.starts_with("half")));
    }

    #[test]
    fn names_become_clean_unique_parts() {
        assert_eq!(clean_part("Front Left"), "front_left");
        assert_eq!(clean_part("front-right (FR)"), "front-right_fr");
        assert_eq!(clean_part("rear.right"), "rear.right");
        assert_eq!(
            clean_part("seat (body at x = 2.37 m, y = 0.6 m)"),
            "seat_body_at_x_2.37_m_y_0.6_m"
        );
        assert_eq!(clean_part("  Vorderachse, groß "), "vorderachse_groß");
        assert_eq!(clean_part("__a__b__"), "a_b");
        assert_eq!(clean_part("(*)"), "_");
        // A name that is its own part keeps it, whatever comes before it;
        // the others take the next free suffix, in order.
        assert_eq!(
            entity_parts(&[
                "Front Left",
                "front left",
                "front_left",
                "front_left_2",
                "x"
            ]),
            [
                "front_left_3",
                "front_left_4",
                "front_left",
                "front_left_2",
                "x"
            ]
        );
        assert_eq!(entity_parts(&["a", "a", "A"]), ["a", "a_2", "a_3"]);
        // Every part is printed by Rerun as it is: no escapes.
        for p in entity_parts(&["Front Left", "front-right (FR)", "rear/drive", "(*)"]) {
            assert_eq!(EntityPathPart::new(p.as_str()).escaped_string(), p);
        }
    }

    #[test]
    fn metrics_object_moves_up_one_level() {
        let v = serde_json::json!({
            "tyres": [{"name": "t", "dlc": 0.1}],
            "energy": {"dissipated_j": 2.0, "work_j": 3.0},
            "metrics": {"comfort": [{"name": "body", "rms_mps2": 0.5}], "energy": {"dissipated_j": 1.0}},
            "windows": [{"tyres": [], "metrics": {"comfort": [{"name": "body", "rms_mps2": 0.4}]}}],
        });
        let mut out = vec![];
        numeric_leaves(&metric_tree(&v), &mut vec![], &mut out, &mut vec![]);
        let mut got: Vec<(String, f64)> = out.into_iter().map(|(p, x)| (p.join("/"), x)).collect();
        got.sort_by(|a, b| a.0.cmp(&b.0));
        let want = [
            ("comfort/body/rms_mps2", 0.5),
            ("energy/dissipated_j", 1.0),
            ("energy_ledger/dissipated_j", 2.0),
            ("energy_ledger/work_j", 3.0),
            ("tyres/t/dlc", 0.1),
            ("windows/0/comfort/body/rms_mps2", 0.4),
        ];
        assert_eq!(
            got,
            want.map(|(p, x)| (p.to_string(), x)).to_vec(),
            "no `metrics/metrics`, nothing lost"
        );
    }

    #[test]
    fn code_spans_hold_backticks() {
        assert_eq!(code_span("--set a=1"), "`--set a=1`");
        assert_eq!(code_span("a`b"), "`` a`b ``");
    }
}
