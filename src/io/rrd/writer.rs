//! Buffers the rows of one plant and sends them column-wise.
//!
//! Scalars keep every sample; poses (robot, reference, measured, odometry)
//! are decimated to the display rate and the trail to [`TRAIL_RATE_HZ`].
//! Decimation buckets are computed from the integer `t_ns`, so they never drift.

use super::sdk as rerun;
use rerun::archetypes::{
    Arrows2D, Boxes2D, LineStrips2D, Points2D, Scalars, SeriesLines, Transform3D,
};
use rerun::components::RotationQuat;
use rerun::{Color, RecordingStream, RecordingStreamResult, TimeColumn};

use super::series::{SERIES, WHEEL_SERIES};
use crate::model::geometry::Pose;
use crate::model::robot::Geometry;
use crate::sim::trace::Sample;

/// Timeline of the simulated time (a duration built from `Sample::t_ns`).
pub const SIM_TIME: &str = "sim_time";
/// Timeline of the controller update index (`Sample::step`).
pub const STEP: &str = "step";

/// Rate of the trail strip rows \[Hz\] (capped by the pose rate).
pub const TRAIL_RATE_HZ: f64 = 10.0;
/// The trail keeps at most this many vertices; beyond, it is thinned by 2.
pub const TRAIL_MAX_POINTS: usize = 1024;

/// Where one plant's entities live and how they look.
#[derive(Debug, Clone)]
pub(crate) struct PlantStyle {
    /// World prefix, e.g. `world` or `world/twin`.
    pub world: String,
    /// Plots prefix, e.g. `plots` or `plots/twin`.
    pub plots: String,
    /// Appended to every series name, e.g. ` (twin)`.
    pub name_suffix: String,
    /// Colour of the robot footprint and trail.
    pub robot_color: [u8; 3],
    /// Lighten the series colours (to tell two plants apart in one plot).
    pub lighten: bool,
    /// Draw every series in this colour instead (one colour per run in a
    /// comparison of several).
    pub series_color: Option<[u8; 3]>,
    /// Also write `measured` and `odometry`.
    pub measurements: bool,
    /// Write the path-following controller's series too, not only
    /// [`super::series::PLANT_SERIES`] (a shadow has no controller).
    pub controller: bool,
}

impl PlantStyle {
    /// Is the series at `path` (below the plots prefix) written?
    fn writes(&self, path: &str) -> bool {
        self.controller || super::series::PLANT_SERIES.contains(&path)
    }
}

#[derive(Default)]
struct Times {
    t_ns: Vec<i64>,
    step: Vec<i64>,
}

impl Times {
    fn push(&mut self, s: &Sample) {
        self.t_ns.push(s.t_ns);
        self.step.push(s.step as i64);
    }
    fn len(&self) -> usize {
        self.t_ns.len()
    }
    fn take(&mut self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_duration_nanos(SIM_TIME, std::mem::take(&mut self.t_ns)),
            TimeColumn::new_sequence(STEP, std::mem::take(&mut self.step)),
        ]
    }
}

/// Buffers and writes the rows of one plant.
pub(crate) struct PlantWriter {
    style: PlantStyle,
    pose_period_ns: i64,
    trail_period_ns: i64,

    scalar_times: Times,
    scalars: Vec<Vec<f64>>,
    wheel_times: Times,
    wheels: Vec<Vec<f64>>,
    wheels_styled: bool,

    last_pose_bucket: Option<i64>,
    last_trail_bucket: Option<i64>,
    last_sample: Option<Sample>,
    last_pose_written: bool,

    pose_times: Times,
    robot: Vec<Pose>,
    reference: Vec<Pose>,
    measured: Vec<[f32; 2]>,
    odometry_times: Times,
    odometry: Vec<[f32; 2]>,
    odometry_styled: bool,

    trail: Vec<[f32; 2]>,
    trail_stride: usize,
    trail_ticks: u64,
    last_trail_t_ns: Option<i64>,
    trail_times: Times,
    trail_rows: Vec<Vec<[f32; 2]>>,
}

fn period_ns(rate_hz: f64) -> i64 {
    ((1e9 / rate_hz).round() as i64).max(1)
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

fn lighten(c: [u8; 3]) -> [u8; 3] {
    c.map(|v| v + (255 - v) / 2)
}

fn xy(p: &Pose) -> [f32; 2] {
    [p.x as f32, p.y as f32]
}

/// Log the robot's static body under `world`: its footprint, heading arrow
/// and wheels, in `body` colour.
fn log_robot_body(
    rec: &RecordingStream,
    w: &str,
    g: &Geometry,
    body: Color,
) -> RecordingStreamResult<()> {
    rec.log_static(
        format!("{w}/robot/footprint"),
        &Boxes2D::from_centers_and_sizes(
            [((g.axle_to_nose - g.length / 2.0) as f32, 0.0)],
            [(g.length as f32, g.width as f32)],
        )
        .with_colors([body])
        .with_radii([0.003]),
    )?;
    rec.log_static(
        format!("{w}/robot/heading"),
        &Arrows2D::from_vectors([(g.axle_to_nose as f32 * 1.5, 0.0)])
            .with_origins([(0.0, 0.0)])
            .with_colors([body])
            .with_radii([0.004]),
    )?;
    let half_b = (g.wheel_separation / 2.0) as f32;
    let wheel_width = (g.width - g.wheel_separation).max(0.01) as f32;
    let wheel_len = (2.0 * g.wheel_radius) as f32;
    rec.log_static(
        format!("{w}/robot/wheels"),
        &Boxes2D::from_centers_and_sizes(
            [(0.0, half_b), (0.0, -half_b)],
            [(wheel_len, wheel_width), (wheel_len, wheel_width)],
        )
        .with_colors([Color::from_rgb(40, 40, 40)])
        .with_radii([0.003]),
    )?;
    Ok(())
}

/// Log the reference robot's marker under `world`, drawn to the robot's
/// scale `length` (for the Garcia's 0.272 m: a 12 mm dot and a 0.12 m arrow).
fn log_reference_marker(rec: &RecordingStream, w: &str, length: f64) -> RecordingStreamResult<()> {
    let reference = Color::from_rgb(214, 39, 40);
    let scale = length as f32;
    rec.log_static(
        format!("{w}/reference/marker"),
        &Points2D::new([(0.0, 0.0)])
            .with_radii([0.045 * scale])
            .with_colors([reference]),
    )?;
    rec.log_static(
        format!("{w}/reference/heading"),
        &Arrows2D::from_vectors([(0.45 * scale, 0.0)])
            .with_origins([(0.0, 0.0)])
            .with_colors([reference])
            .with_radii([0.003]),
    )?;
    Ok(())
}

impl PlantWriter {
    /// Log the static parts (robot body, reference marker, series styles) and start buffering.
    pub fn new(
        rec: &RecordingStream,
        style: PlantStyle,
        geometry: &Geometry,
        pose_rate_hz: f64,
    ) -> RecordingStreamResult<Self> {
        let w = &style.world;
        let body = rgb(style.robot_color);
        log_robot_body(rec, w, geometry, body)?;
        log_reference_marker(rec, w, geometry.length)?;
        rec.log_static(
            format!("{w}/trail"),
            &LineStrips2D::update_fields()
                .with_colors([body])
                .with_radii([0.003]),
        )?;
        if style.measurements {
            rec.log_static(
                format!("{w}/measured"),
                &Points2D::update_fields()
                    .with_colors([Color::from_rgb(44, 160, 44)])
                    .with_radii([0.008]),
            )?;
        }
        for s in SERIES.iter().filter(|s| style.writes(s.path)) {
            log_series_style(rec, &style, s.path, s.name, s.color)?;
        }
        Ok(Self::empty(style, pose_rate_hz))
    }

    /// A writer with nothing buffered yet, poses at `pose_rate_hz`.
    fn empty(style: PlantStyle, pose_rate_hz: f64) -> Self {
        let pose_period_ns = period_ns(pose_rate_hz);
        Self {
            pose_period_ns,
            trail_period_ns: period_ns(TRAIL_RATE_HZ).max(pose_period_ns),
            scalar_times: Times::default(),
            scalars: vec![Vec::new(); SERIES.len()],
            wheel_times: Times::default(),
            wheels: vec![Vec::new(); WHEEL_SERIES.len()],
            wheels_styled: false,
            last_pose_bucket: None,
            last_trail_bucket: None,
            last_sample: None,
            last_pose_written: false,
            pose_times: Times::default(),
            robot: Vec::new(),
            reference: Vec::new(),
            measured: Vec::new(),
            odometry_times: Times::default(),
            odometry: Vec::new(),
            odometry_styled: false,
            trail: Vec::new(),
            trail_stride: 1,
            trail_ticks: 0,
            last_trail_t_ns: None,
            trail_times: Times::default(),
            trail_rows: Vec::new(),
            style,
        }
    }

    /// Number of samples buffered since the last flush.
    pub fn buffered(&self) -> usize {
        self.scalar_times.len()
    }

    /// Buffer one sample.
    pub fn push(&mut self, rec: &RecordingStream, s: &Sample) -> RecordingStreamResult<()> {
        self.scalar_times.push(s);
        for (buf, series) in self.scalars.iter_mut().zip(SERIES) {
            buf.push((series.value)(s));
        }
        if let Some(w) = &s.wheels {
            if !self.wheels_styled {
                for ws in WHEEL_SERIES {
                    log_series_style(rec, &self.style, ws.path, ws.name, ws.color)?;
                }
                self.wheels_styled = true;
            }
            self.wheel_times.push(s);
            for (buf, series) in self.wheels.iter_mut().zip(WHEEL_SERIES) {
                buf.push((series.value)(w));
            }
        }

        let pose_bucket = s.t_ns.div_euclid(self.pose_period_ns);
        self.last_pose_written = self.last_pose_bucket != Some(pose_bucket);
        if self.last_pose_written {
            self.last_pose_bucket = Some(pose_bucket);
            self.push_pose(rec, s)?;
        }
        let trail_bucket = s.t_ns.div_euclid(self.trail_period_ns);
        if self.last_trail_bucket != Some(trail_bucket) {
            self.last_trail_bucket = Some(trail_bucket);
            self.push_trail(s, true);
        }
        self.last_sample = Some(*s);
        Ok(())
    }

    fn push_pose(&mut self, rec: &RecordingStream, s: &Sample) -> RecordingStreamResult<()> {
        self.pose_times.push(s);
        self.robot.push(s.pose);
        self.reference.push(s.control.reference);
        if self.style.measurements {
            self.measured.push(xy(&s.measured));
            if let Some(o) = &s.odometry {
                if !self.odometry_styled {
                    rec.log_static(
                        format!("{}/odometry", self.style.world),
                        &Points2D::update_fields()
                            .with_colors([Color::from_rgb(148, 103, 189)])
                            .with_radii([0.008]),
                    )?;
                    self.odometry_styled = true;
                }
                self.odometry_times.push(s);
                self.odometry.push(xy(o));
            }
        }
        Ok(())
    }

    /// Emit a trail row ending at the sample's position; on a trail `tick`,
    /// also keep the position as a trail vertex (every `trail_stride`-th tick).
    fn push_trail(&mut self, s: &Sample, tick: bool) {
        let p = xy(&s.pose);
        if tick {
            if self.trail_ticks.is_multiple_of(self.trail_stride as u64) {
                self.trail.push(p);
                if self.trail.len() > TRAIL_MAX_POINTS {
                    self.trail = self.trail.iter().copied().step_by(2).collect();
                    self.trail_stride *= 2;
                }
            }
            self.trail_ticks += 1;
        }
        let mut row = Vec::with_capacity(self.trail.len() + 1);
        row.extend_from_slice(&self.trail);
        if row.last() != Some(&p) {
            row.push(p);
        }
        self.trail_times.push(s);
        self.trail_rows.push(row);
        self.last_trail_t_ns = Some(s.t_ns);
    }

    /// Make sure the last sample has its pose and trail rows (called before the final flush).
    pub fn finish(&mut self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        if let Some(s) = self.last_sample.take() {
            if !self.last_pose_written {
                self.push_pose(rec, &s)?;
                self.last_pose_written = true;
            }
            if self.last_trail_t_ns != Some(s.t_ns) {
                self.push_trail(&s, false);
            }
        }
        self.flush(rec)
    }

    /// Send every buffered row, one chunk per entity.
    pub fn flush(&mut self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        let plots = &self.style.plots;
        let world = &self.style.world;
        if self.scalar_times.len() > 0 {
            let times = self.scalar_times.take();
            for (buf, series) in self.scalars.iter_mut().zip(SERIES) {
                if self.style.writes(series.path) {
                    send_scalars(rec, &format!("{plots}/{}", series.path), &times, buf)?;
                } else {
                    buf.clear();
                }
            }
        }
        if self.wheel_times.len() > 0 {
            let times = self.wheel_times.take();
            for (buf, series) in self.wheels.iter_mut().zip(WHEEL_SERIES) {
                send_scalars(rec, &format!("{plots}/{}", series.path), &times, buf)?;
            }
        }
        if self.pose_times.len() > 0 {
            let times = self.pose_times.take();
            send_transforms(rec, &format!("{world}/robot"), &times, &mut self.robot)?;
            send_transforms(
                rec,
                &format!("{world}/reference"),
                &times,
                &mut self.reference,
            )?;
            if !self.measured.is_empty() {
                rec.send_columns(
                    format!("{world}/measured"),
                    times.clone(),
                    Points2D::update_fields()
                        .with_positions(std::mem::take(&mut self.measured))
                        .columns_of_unit_batches()?,
                )?;
            }
        }
        if self.odometry_times.len() > 0 {
            rec.send_columns(
                format!("{world}/odometry"),
                self.odometry_times.take(),
                Points2D::update_fields()
                    .with_positions(std::mem::take(&mut self.odometry))
                    .columns_of_unit_batches()?,
            )?;
        }
        if self.trail_times.len() > 0 {
            rec.send_columns(
                format!("{world}/trail"),
                self.trail_times.take(),
                LineStrips2D::new(std::mem::take(&mut self.trail_rows))
                    .columns_of_unit_batches()?,
            )?;
        }
        Ok(())
    }
}

fn log_series_style(
    rec: &RecordingStream,
    style: &PlantStyle,
    path: &str,
    name: &str,
    color: [u8; 3],
) -> RecordingStreamResult<()> {
    let color = match style.series_color {
        Some(c) => c,
        None if style.lighten => lighten(color),
        None => color,
    };
    rec.log_static(
        format!("{}/{path}", style.plots),
        &SeriesLines::new()
            .with_names([format!("{name}{}", style.name_suffix)])
            .with_colors([rgb(color)])
            .with_widths([1.5]),
    )
}

pub(crate) fn send_scalars(
    rec: &RecordingStream,
    path: &str,
    times: &[TimeColumn; 2],
    values: &mut Vec<f64>,
) -> RecordingStreamResult<()> {
    rec.send_columns(
        path,
        times.clone(),
        Scalars::new(std::mem::take(values)).columns_of_unit_batches()?,
    )
}

fn send_transforms(
    rec: &RecordingStream,
    path: &str,
    times: &[TimeColumn; 2],
    poses: &mut Vec<Pose>,
) -> RecordingStreamResult<()> {
    let poses = std::mem::take(poses);
    let translations = poses.iter().map(|p| [p.x as f32, p.y as f32, 0.0]);
    let rotations = poses.iter().map(|p| {
        let (s, c) = (p.psi / 2.0).sin_cos();
        RotationQuat(rerun::Quaternion::from_xyzw([0.0, 0.0, s as f32, c as f32]))
    });
    rec.send_columns(
        path,
        times.clone(),
        Transform3D::update_fields()
            .with_many_translation(translations)
            .with_many_quaternion(rotations)
            .columns_of_unit_batches()?,
    )
}
