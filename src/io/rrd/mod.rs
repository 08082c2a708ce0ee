//! Rerun recordings of a run: the 2D scene, the paper's signals as time series
//! and the event log, with a blueprint so that a file opens ready to read.
//!
//! # Layout of a recording
//!
//! Application id [`APPLICATION_ID`]; recording name `{scenario}-{model}`, recording id
//! `{scenario}-{model}-{unique}`, so that two runs of the same scenario open side by side.
//! Timelines [`SIM_TIME`] (a duration, from the integer `Sample::t_ns`) and [`STEP`].
//!
//! | entity | content | rows |
//! |---|---|---|
//! | `world` | static half turn about x: the 2D view draws y down, the turn shows y up (REP 103) | static |
//! | `world/path`, `world/arena` | line strips of the path and of the obstacle outlines | static |
//! | `world/robot` | true pose as a transform; children `footprint`, `heading`, `wheels` (static) | pose rate |
//! | `world/reference` | reference pose as a transform; children `marker`, `heading` (static) | pose rate |
//! | `world/trail` | strip of P so far (≤ [`TRAIL_MAX_POINTS`] vertices) | [`TRAIL_RATE_HZ`] |
//! | `world/measured`, `world/odometry` | points (odometry only when present) | pose rate |
//! | `plots/{errors,speed_assignment,control,path_speed,lyapunov}/…` | scalars | one per sample |
//! | `plots/wheels/{left,right}/{command,speed,torque,voltage}`, `plots/slip/{left,right}/{longitudinal,lateral}` | scalars | one per sample with wheels |
//! | `log` | text log of events | one per event |
//!
//! A shadow's recording ([`Recorder::create_shadow`]) has only `plots/control/{v,omega}` and
//! `plots/path_speed/speed` of the plots above, and [`DIVERGENCE_POSITION`] and
//! [`DIVERGENCE_HEADING`], one row per window.
//!
//! The overlay of [`write_overlay`] holds `world/{kinematic,twin}/{robot,reference,trail}`,
//! the plots under `plots/kinematic/…` and `plots/twin/…` (same relative paths as above)
//! and `plots/deviation/position`.

use self::sdk as rerun;
mod blueprint;
pub mod fleet;
mod read_back;
pub mod sdk;
mod series;
mod writer;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context as _, anyhow, bail};
use rerun::archetypes::{LineStrips2D, Scalars, SeriesLines, TextLog, Transform3D};
use rerun::sink::{FileSink, GrpcSink, LogSink};
use rerun::{Color, RecordingStream, RecordingStreamBuilder, TimeColumn};

pub use read_back::{RecordingSummary, has_valid_footer, read_back, read_scalars};
pub use writer::{SIM_TIME, STEP, TRAIL_MAX_POINTS, TRAIL_RATE_HZ};

use crate::model::arena::Arena;
use crate::model::robot::Geometry;
use crate::sim::trace::{Event, EventKind, Sample};
use writer::{PlantStyle, PlantWriter};

/// Application id of every recording.
pub const APPLICATION_ID: &str = "garcia-twin";
/// A shadow's position divergence at each window's horizon \[m\].
pub const DIVERGENCE_POSITION: &str = "plots/divergence/position";
/// A shadow's heading divergence (measured − twin) at each window's horizon \[rad\].
pub const DIVERGENCE_HEADING: &str = "plots/divergence/heading";
/// Default display rate of poses \[Hz\].
pub const DEFAULT_POSE_RATE_HZ: f64 = 60.0;
/// Samples buffered before a column-wise flush.
pub const BATCH_ROWS: usize = 4096;
/// A live viewer is fed at least this often (wall clock).
const FLUSH_INTERVAL: Duration = Duration::from_millis(250);
/// How long `create` tries to reach a viewer.
const VIEWER_PROBE_TIMEOUT: Duration = Duration::from_secs(2);
/// How long `finish` waits for a live viewer to take the data.
const CONNECT_FLUSH_TIMEOUT: Duration = Duration::from_secs(10);

/// What a recording needs to know about the run, besides its samples.
#[derive(Debug, Clone)]
pub struct RecordMeta {
    pub scenario_name: String,
    /// `"kinematic"` or `"dynamic"`.
    pub model: String,
    pub path_points: Vec<[f64; 2]>,
    pub arena: Arena,
    pub geometry: Geometry,
    /// Display rate of poses \[Hz\], default [`DEFAULT_POSE_RATE_HZ`].
    pub pose_rate_hz: f64,
}

impl RecordMeta {
    /// Metadata with the default pose rate.
    pub fn new(
        scenario_name: impl Into<String>,
        model: impl Into<String>,
        path_points: Vec<[f64; 2]>,
        arena: Arena,
        geometry: Geometry,
    ) -> Self {
        Self {
            scenario_name: scenario_name.into(),
            model: model.into(),
            path_points,
            arena,
            geometry,
            pose_rate_hz: DEFAULT_POSE_RATE_HZ,
        }
    }

    /// `{scenario}-{model}`.
    pub fn recording_name(&self) -> String {
        format!("{}-{}", self.scenario_name, self.model)
    }
}

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// An `.rrd` file (parent directories are created).
    File(PathBuf),
    /// A viewer's gRPC proxy, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
}

/// Records one run; see the module documentation for the layout.
pub struct Recorder {
    rec: Option<RecordingStream>,
    writer: PlantWriter,
    events: Vec<(i64, i64, String, &'static str)>,
    last_step: u64,
    last_flush: Instant,
}

/// A sink for an `.rrd` file, created (and truncated) right away.
fn file_sink(path: &Path) -> anyhow::Result<FileSink> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| {
            format!(
                "cannot create the directory {} for the recording {}",
                parent.display(),
                path.display()
            )
        })?;
    }
    FileSink::new(path).map_err(|e| anyhow!("cannot write the recording {}: {e}", path.display()))
}

pub(crate) fn open_stream(
    name: &str,
    sinks: &[Sink],
    blueprint: rerun::blueprint::Blueprint,
) -> anyhow::Result<RecordingStream> {
    if sinks.is_empty() {
        bail!("a recording needs at least one sink (a file or a viewer)");
    }
    // Viewers are probed before any file is created (or truncated).
    let mut viewers = Vec::new();
    for sink in sinks {
        if let Sink::Connect(url) = sink {
            let uri: rerun::external::re_uri::ProxyUri = url
                .parse()
                .map_err(|e| anyhow!("invalid viewer url {url:?}: {e}"))?;
            probe_viewer(url, &uri)?;
            viewers.push(uri);
        }
    }
    // Files first: on shutdown their footers get written before a gRPC sink may wait.
    let mut boxed: Vec<Box<dyn LogSink>> = Vec::new();
    for sink in sinks {
        if let Sink::File(path) = sink {
            boxed.push(Box::new(file_sink(path)?));
        }
    }
    for uri in viewers {
        boxed.push(Box::new(GrpcSink::new(uri)));
    }
    let unique = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let rec = RecordingStreamBuilder::new(APPLICATION_ID)
        .enabled(true)
        .recording_id(format!("{name}-{unique:x}-{}", std::process::id()))
        .send_properties(true)
        .recording_name(name)
        .with_blueprint(blueprint)
        .set_sinks(boxed)
        .with_context(|| format!("cannot start the recording {name}"))?;
    Ok(rec)
}

/// Is anything listening at the viewer's address? The SDK's gRPC sink retries
/// connecting forever and, once its queue is full, blocks the recording (and
/// thus the simulation) until a viewer appears: refuse up front instead.
fn probe_viewer(url: &str, uri: &rerun::external::re_uri::ProxyUri) -> anyhow::Result<()> {
    use std::net::{TcpStream, ToSocketAddrs as _};
    let addr = format!("{}:{}", uri.origin.host, uri.origin.port);
    let addrs = addr
        .to_socket_addrs()
        .with_context(|| format!("cannot resolve the viewer address {addr} of {url}"))?;
    for a in addrs {
        if TcpStream::connect_timeout(&a, VIEWER_PROBE_TIMEOUT).is_ok() {
            return Ok(());
        }
    }
    bail!("no Rerun viewer is listening at {url}: start one (`rerun`) or record to a file")
}

/// Static scene: the y-up half turn, the path and the arena.
pub(crate) fn log_scene(rec: &RecordingStream, meta: &RecordMeta) -> anyhow::Result<()> {
    log_y_up(rec)?;
    log_path(rec, "world/path", &meta.path_points)?;
    log_arena(rec, &meta.arena)
}

/// The static half turn on `world`: Rerun's 2D view draws y down and ignores
/// a mirroring scale; a half turn about x maps y to −y as a proper rotation,
/// so the world shows y up (REP 103).
pub(crate) fn log_y_up(rec: &RecordingStream) -> anyhow::Result<()> {
    rec.log_static(
        "world",
        &Transform3D::from_rotation(rerun::RotationAxisAngle::new(
            (1.0, 0.0, 0.0),
            rerun::Angle::from_radians(std::f32::consts::PI),
        )),
    )?;
    Ok(())
}

/// A path as a static grey line strip at `entity`.
pub(crate) fn log_path(
    rec: &RecordingStream,
    entity: &str,
    points: &[[f64; 2]],
) -> anyhow::Result<()> {
    let path: Vec<[f32; 2]> = points.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
    rec.log_static(
        entity,
        &LineStrips2D::new([path])
            .with_colors([Color::from_rgb(120, 120, 120)])
            .with_radii([0.004]),
    )?;
    Ok(())
}

/// The obstacles' outlines as static line strips at `world/arena`.
pub(crate) fn log_arena(rec: &RecordingStream, arena: &Arena) -> anyhow::Result<()> {
    let outlines: Vec<Vec<[f32; 2]>> = arena
        .obstacles
        .iter()
        .map(|o| {
            let mut v: Vec<[f32; 2]> = o
                .outline(64)
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32])
                .collect();
            if let Some(&first) = v.first() {
                v.push(first);
            }
            v
        })
        .collect();
    rec.log_static(
        "world/arena",
        &LineStrips2D::new(outlines)
            .with_colors([Color::from_rgb(60, 60, 60)])
            .with_radii([0.006]),
    )?;
    Ok(())
}

fn validate(meta: &RecordMeta) -> anyhow::Result<()> {
    if !(meta.pose_rate_hz.is_finite() && meta.pose_rate_hz > 0.0) {
        bail!("pose_rate_hz must be positive, got {}", meta.pose_rate_hz);
    }
    Ok(())
}

impl Recorder {
    /// Opens every sink; fails with a clear error before the simulation if a
    /// file path is unwritable (missing directories are created).
    pub fn create(meta: &RecordMeta, sinks: &[Sink]) -> anyhow::Result<Recorder> {
        validate(meta)?;
        let name = meta.recording_name();
        let wheels = meta.model != "kinematic";
        Self::open(meta, sinks, blueprint::single_run(&name, wheels), true)
    }

    /// A live shadow's recording (`ros2 shadow`): the twin beside the
    /// measured poses, the robot's commands and the twin's speed (no
    /// path-following controller's series: a shadow has none), and each
    /// window's divergence ([`Recorder::divergence`]) under
    /// [`DIVERGENCE_POSITION`] and [`DIVERGENCE_HEADING`].
    pub fn create_shadow(meta: &RecordMeta, sinks: &[Sink]) -> anyhow::Result<Recorder> {
        validate(meta)?;
        let name = meta.recording_name();
        let r = Self::open(meta, sinks, blueprint::shadow(&name), false)?;
        if let Some(rec) = &r.rec {
            for (path, label, color) in [
                (DIVERGENCE_POSITION, "position error [m]", [214, 39, 40]),
                (DIVERGENCE_HEADING, "heading error [rad]", [148, 103, 189]),
            ] {
                rec.log_static(
                    path,
                    &SeriesLines::new()
                        .with_names([label])
                        .with_colors([Color::from_rgb(color[0], color[1], color[2])])
                        .with_widths([1.5]),
                )?;
            }
        }
        Ok(r)
    }

    /// One shadow window's divergence at its horizon, at sim time `t_ns`:
    /// the position error \[m\] and the heading error (measured − twin) \[rad\].
    pub fn divergence(&mut self, t_ns: i64, position: f64, heading: f64) {
        let Some(rec) = &self.rec else { return };
        let times = [
            TimeColumn::new_duration_nanos(SIM_TIME, [t_ns]),
            TimeColumn::new_sequence(STEP, [self.last_step as i64]),
        ];
        for (path, value) in [
            (DIVERGENCE_POSITION, position),
            (DIVERGENCE_HEADING, heading),
        ] {
            let mut v = vec![value];
            if let Err(e) = writer::send_scalars(rec, path, &times, &mut v) {
                rerun::external::re_log::warn_once!("recording: {e}");
            }
        }
    }

    fn open(
        meta: &RecordMeta,
        sinks: &[Sink],
        blueprint: rerun::blueprint::Blueprint,
        controller: bool,
    ) -> anyhow::Result<Recorder> {
        let rec = open_stream(&meta.recording_name(), sinks, blueprint)?;
        log_scene(&rec, meta)?;
        let style = PlantStyle {
            world: "world".into(),
            plots: "plots".into(),
            name_suffix: String::new(),
            robot_color: [31, 119, 180],
            lighten: false,
            series_color: None,
            measurements: true,
            controller,
        };
        let writer = PlantWriter::new(&rec, style, &meta.geometry, meta.pose_rate_hz)?;
        Ok(Recorder {
            rec: Some(rec),
            writer,
            events: Vec::new(),
            last_step: 0,
            last_flush: Instant::now(),
        })
    }

    /// Buffer one controller update; flushes column-wise every [`BATCH_ROWS`] samples
    /// (or every 250 ms of wall time, for a live viewer).
    pub fn push(&mut self, s: &Sample) {
        let Some(rec) = &self.rec else { return };
        self.last_step = s.step;
        if let Err(e) = self.writer.push(rec, s) {
            rerun::external::re_log::warn_once!("recording: {e}");
        }
        if self.writer.buffered() >= BATCH_ROWS || self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush();
        }
    }

    /// A text log entry at `log` (warnings as WARN, everything else INFO).
    pub fn event(&mut self, e: &Event) {
        let level = match e.kind() {
            EventKind::Warning => rerun::TextLogLevel::WARN,
            _ => rerun::TextLogLevel::INFO,
        };
        let kind = serde_json::to_value(e.kind())
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        self.events.push((
            e.t_ns,
            self.last_step as i64,
            format!("[{kind}] {}", e.detail),
            level,
        ));
    }

    fn flush(&mut self) {
        let Some(rec) = &self.rec else { return };
        self.last_flush = Instant::now();
        if let Err(e) = self.writer.flush(rec) {
            rerun::external::re_log::warn_once!("recording: {e}");
        }
        if !self.events.is_empty()
            && let Err(e) = send_events(rec, std::mem::take(&mut self.events))
        {
            rerun::external::re_log::warn_once!("recording: {e}");
        }
    }

    /// Flush the remaining rows, then close every sink (file footers written).
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.close()
    }

    fn close(&mut self) -> anyhow::Result<()> {
        let Some(rec) = self.rec.as_ref() else {
            return Ok(());
        };
        let result = self.writer.finish(rec);
        self.flush();
        let rec = self.rec.take().expect("checked above");
        close_stream(rec)?;
        result.context("cannot write the recording")
    }
}

impl Drop for Recorder {
    /// Not finished (an error or a panic mid-run): flush and close, so that files stay complete.
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            rerun::external::re_log::warn!("recording: {e:#}");
        }
    }
}

fn send_events(
    rec: &RecordingStream,
    events: Vec<(i64, i64, String, &'static str)>,
) -> rerun::RecordingStreamResult<()> {
    let times = [
        TimeColumn::new_duration_nanos(SIM_TIME, events.iter().map(|e| e.0)),
        TimeColumn::new_sequence(STEP, events.iter().map(|e| e.1)),
    ];
    let levels: Vec<&str> = events.iter().map(|e| e.3).collect();
    rec.send_columns(
        "log",
        times,
        TextLog::update_fields()
            .with_many_text(events.into_iter().map(|e| e.2))
            .with_many_level(levels)
            .columns_of_unit_batches()?,
    )
}

/// Write file footers first, then give a live viewer a bounded time to take
/// the data, then shut the pipeline down.
pub(crate) fn close_stream(rec: RecordingStream) -> anyhow::Result<()> {
    rec.finalize_deferred_sinks();
    let flushed = rec.flush_with_timeout(CONNECT_FLUSH_TIMEOUT);
    drop(rec);
    flushed.map_err(|e| anyhow!("cannot flush the recording to the viewer: {e}"))
}

/// Write a whole recording made from data in memory (an overlay, a replay)
/// under a temporary name beside `path` ([`crate::io::atomic_file::Staged`]):
/// once its footer is written the returned file syncs it and renames it over
/// `path` on commit, so that a process killed half way never leaves a
/// truncated `.rrd` under the final name, and a report's files land together.
/// On an error, or dropped without a commit, the temporary is removed.
pub(crate) fn stage_file(
    path: &Path,
    name: &str,
    blueprint: rerun::blueprint::Blueprint,
    rows: impl FnOnce(&RecordingStream) -> anyhow::Result<()>,
) -> anyhow::Result<crate::io::atomic_file::Staged> {
    // Dropped on an error: the temporary is removed.
    let staged = crate::io::atomic_file::Staged::new(path)?;
    let rec = open_stream(
        name,
        &[Sink::File(staged.temp_path().to_path_buf())],
        blueprint,
    )?;
    rows(&rec).and_then(|()| close_stream(rec))?;
    Ok(staged)
}

/// One recording of two runs of the same scenario, the kinematic plant and the
/// twin: `world/{kinematic,twin}/{robot,reference,trail}`, the usual plots under
/// `plots/kinematic/…` and `plots/twin/…`, and `plots/deviation/position`
/// = |P_kin − P_twin| at the controller update times both traces share.
pub fn write_overlay(
    path: &Path,
    meta: &RecordMeta,
    kinematic: &[Sample],
    twin: &[Sample],
) -> anyhow::Result<()> {
    stage_overlay(path, meta, kinematic, twin)?.commit()
}

/// [`write_overlay`] up to the rename (see [`crate::io::atomic_file::Staged`]).
pub fn stage_overlay(
    path: &Path,
    meta: &RecordMeta,
    kinematic: &[Sample],
    twin: &[Sample],
) -> anyhow::Result<crate::io::atomic_file::Staged> {
    validate(meta)?;
    let name = format!("{}-overlay", meta.scenario_name);
    stage_file(path, &name, blueprint::overlay(&name), |rec| {
        write_overlay_rows(rec, meta, kinematic, twin)
    })
}

fn write_overlay_rows(
    rec: &RecordingStream,
    meta: &RecordMeta,
    kinematic: &[Sample],
    twin: &[Sample],
) -> anyhow::Result<()> {
    log_scene(rec, meta)?;
    for (plant, samples, color, lighten) in [
        ("kinematic", kinematic, [255, 127, 14], true),
        ("twin", twin, [31, 119, 180], false),
    ] {
        let style = PlantStyle {
            world: format!("world/{plant}"),
            plots: format!("plots/{plant}"),
            name_suffix: format!(" ({plant})"),
            robot_color: color,
            lighten,
            series_color: None,
            measurements: false,
            controller: true,
        };
        write_plant(rec, meta, style, samples)?;
    }

    // Merge-join on the integer time: both traces share the controller update times.
    let (mut i, mut j) = (0, 0);
    let (mut t_ns, mut step, mut dev) = (Vec::new(), Vec::new(), Vec::new());
    while i < kinematic.len() && j < twin.len() {
        let (a, b) = (&kinematic[i], &twin[j]);
        match a.t_ns.cmp(&b.t_ns) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                t_ns.push(a.t_ns);
                step.push(b.step as i64);
                dev.push((a.pose.x - b.pose.x).hypot(a.pose.y - b.pose.y));
                i += 1;
                j += 1;
            }
        }
    }
    rec.log_static(
        "plots/deviation/position",
        &SeriesLines::new()
            .with_names(["|P_kin − P_twin| [m]"])
            .with_colors([Color::from_rgb(214, 39, 40)])
            .with_widths([1.5]),
    )?;
    if !dev.is_empty() {
        rec.send_columns(
            "plots/deviation/position",
            [
                TimeColumn::new_duration_nanos(SIM_TIME, t_ns),
                TimeColumn::new_sequence(STEP, step),
            ],
            Scalars::new(dev).columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}

/// All rows of one plant, buffered and flushed in batches.
fn write_plant(
    rec: &RecordingStream,
    meta: &RecordMeta,
    style: PlantStyle,
    samples: &[Sample],
) -> anyhow::Result<()> {
    let mut writer = PlantWriter::new(rec, style, &meta.geometry, meta.pose_rate_hz)?;
    for s in samples {
        writer.push(rec, s)?;
        if writer.buffered() >= BATCH_ROWS {
            writer.flush(rec)?;
        }
    }
    writer.finish(rec)?;
    Ok(())
}

/// One run of a comparison overlay.
#[derive(Debug, Clone, Copy)]
pub struct OverlayRun<'a> {
    /// Entity name: `world/<name>/…`, `plots/<name>/…`.
    pub name: &'a str,
    pub color: [u8; 3],
    pub samples: &'a [Sample],
}

/// One recording of several runs of the same scenario (e.g. one per
/// controller): `world/<name>/{robot,reference,trail}` and the usual plots
/// under `plots/<name>/…`, every series of a run in its colour, with a
/// blueprint that puts each signal of every run in one plot.
pub fn write_runs_overlay(
    path: &Path,
    meta: &RecordMeta,
    runs: &[OverlayRun],
) -> anyhow::Result<()> {
    stage_runs_overlay(path, meta, runs)?.commit()
}

/// [`write_runs_overlay`] up to the rename (see [`crate::io::atomic_file::Staged`]).
pub fn stage_runs_overlay(
    path: &Path,
    meta: &RecordMeta,
    runs: &[OverlayRun],
) -> anyhow::Result<crate::io::atomic_file::Staged> {
    validate(meta)?;
    let name = format!("{}-compare", meta.scenario_name);
    let names: Vec<&str> = runs.iter().map(|r| r.name).collect();
    let wheels = runs
        .iter()
        .any(|r| r.samples.iter().any(|s| s.wheels.is_some()));
    stage_file(
        path,
        &name,
        blueprint::runs_overlay(&name, &names, wheels),
        |rec| {
            log_scene(rec, meta)?;
            for r in runs {
                let style = PlantStyle {
                    world: format!("world/{}", r.name),
                    plots: format!("plots/{}", r.name),
                    name_suffix: format!(" ({})", r.name),
                    robot_color: r.color,
                    lighten: false,
                    series_color: Some(r.color),
                    measurements: false,
                    controller: true,
                };
                write_plant(rec, meta, style, r.samples)?;
            }
            Ok(())
        },
    )
}

impl crate::sim::Observer for Recorder {
    fn sample(&mut self, s: &Sample) {
        self.push(s);
    }
    fn event(&mut self, e: &Event) {
        Recorder::event(self, e);
    }
}

/// What the recorder needs to know about a scenario.
pub fn scenario_meta(
    sc: &crate::sim::scenario::Scenario,
    model: crate::sim::PlantKind,
) -> RecordMeta {
    let path = sc.path.as_ref();
    let (lo, hi) = match path.domain() {
        crate::model::reference_path::Domain::Periodic { period } => (0.0, period),
        crate::model::reference_path::Domain::Open { lo, hi } => {
            // An open path is drawn over its span and as far as v_d can take θ.
            let th0 = sc.initial_state.theta;
            let s0 = path.eval(th0).s();
            let reach = sc.speed.max_abs() * sc.duration / s0 + 1.0;
            (lo.min(th0 - reach), hi.max(th0 + reach))
        }
    };
    let points = crate::model::reference_path::sample(path, lo, hi, 2000)
        .into_iter()
        .map(|(_, p)| [p.x, p.y])
        .collect();
    RecordMeta::new(
        sc.name.clone(),
        model.name(),
        points,
        sc.env.arena.clone(),
        sc.robot.geometry.clone(),
    )
}

/// The settling time and the end of the run, as log entries.
pub fn log_outcome(
    rec: &mut Recorder,
    r: &crate::sim::experiment::RunReport,
    res: &Result<(), crate::sim::SimError>,
) {
    use crate::sim::trace::{Event, EventKind};
    let s = &r.summary;
    if let Some(t) = s.settling_time_s {
        rec.event(&Event::note(
            (t * 1e9).round() as i64,
            EventKind::Settled,
            format!("settled: |Y_r(θ) − P| ≤ {} m from here on", s.settle_tol_m),
        ));
    }
    let t_ns = r.trace.samples.last().map_or(0, |x| x.t_ns);
    let (kind, message) = match res {
        Ok(()) => (
            EventKind::End,
            format!(
                "end: final |Y_r(θ) − P| = {:.2e} m",
                s.final_reference_error_m
            ),
        ),
        Err(e) => (EventKind::Warning, format!("run stopped: {e}")),
    };
    rec.event(&Event::note(t_ns, kind, message));
}
