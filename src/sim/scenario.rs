//! Scenario files: a TOML description of one experiment (path, initial
//! conditions, gains, speed profile, rates, robot, floor, arena, sensor and
//! the expectations `validate` checks). See docs/scenarios.md for every key.

use std::path::{Path as FsPath, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::error::{Checker, ConfigError, ConfigWarning, parse_toml};
use crate::model::arena::ArenaTable;
use crate::model::clock::{Clock, Ticker};
use crate::model::commands::CommandSchedule;
use crate::model::geometry::Pose;
use crate::model::reference_path::{Path, PathSpec};
use crate::model::robot::Robot;
use crate::model::run_log_spec::LogSpec;
use crate::model::speed_profile::SpeedProfile;
use crate::sim::controller::{
    ControllerKind, ControllerState, Gains, Law, LawConfig, kanayama, pure_pursuit, samson,
};
use crate::sim::plant::twin::{ContactModel, TwinEnv};
use crate::sim::sensor::SensorConfig;

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: Option<String>,
    #[serde(default)]
    description: String,
    duration: f64,
    #[serde(default)]
    seed: u64,
    /// Required unless the scenario is open loop (`[commands]`); then display only.
    path: Option<PathSpec>,
    initial: Initial,
    /// Required unless the scenario is open loop (`[commands]`).
    controller: Option<ControllerFile>,
    robot: RobotFile,
    /// An open-loop command schedule instead of the controller.
    #[serde(default)]
    commands: Option<CommandSchedule>,
    /// How a log's topics and commands map to the model (replay, calibrate).
    #[serde(default)]
    log: Option<LogSpec>,
    #[serde(default)]
    sensor: SensorConfig,
    #[serde(default)]
    physics: PhysicsFile,
    #[serde(default)]
    arena: ArenaTable,
    #[serde(default)]
    expect: Vec<Expectation>,
    #[serde(default)]
    monte_carlo: Option<MonteCarlo>,
    #[serde(default)]
    tags: Vec<String>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct Initial {
    x: f64,
    y: f64,
    psi: f64,
    #[serde(default)]
    theta: f64,
    #[serde(default)]
    omega_s: f64,
}

/// Controller rate: a number of Hz, or "continuous" (kinematic plant only).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged, expecting = "expected a rate in Hz or \"continuous\"")]
pub enum RateSpec {
    Hz(f64),
    Named(ContinuousWord),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContinuousWord {
    Continuous,
}

/// How the controller runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlRate {
    /// Inside the plant's right-hand side (kinematic plant, RK4).
    Continuous,
    /// Sampled at this rate \[Hz\], commands held in between.
    Hz(f64),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerFile {
    #[serde(default)]
    kind: ControllerKind,
    gains: Option<Gains>,
    #[serde(default)]
    kanayama: kanayama::Gains,
    #[serde(default)]
    pure_pursuit: pure_pursuit::Params,
    #[serde(default)]
    samson: samson::Gains,
    speed: SpeedProfile,
    #[serde(default = "default_rate")]
    rate_hz: RateSpec,
    wheel_radius: Option<f64>,
    wheel_separation: Option<f64>,
}

fn default_rate() -> RateSpec {
    RateSpec::Hz(120.0)
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    asset: PathBuf,
    #[serde(default)]
    payload: f64,
    #[serde(default)]
    payload_x: f64,
    payload_z: Option<f64>,
    wheel_radius: Option<f64>,
    wheel_radius_left: Option<f64>,
    wheel_radius_right: Option<f64>,
    wheel_separation: Option<f64>,
    mass: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PhysicsFile {
    #[serde(default = "default_dt")]
    dt: f64,
    #[serde(default = "default_friction")]
    friction: f64,
    #[serde(default = "default_gravity")]
    gravity: f64,
    #[serde(default)]
    contact_model: ContactModel,
}

fn default_dt() -> f64 {
    0.001
}
fn default_friction() -> f64 {
    0.8
}
fn default_gravity() -> f64 {
    9.81
}

impl Default for PhysicsFile {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            friction: default_friction(),
            gravity: default_gravity(),
            contact_model: ContactModel::default(),
        }
    }
}

/// A threshold `validate` checks: `metric` within `[min, max]`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// Dotted metric name, e.g. `twin.settling_time_s` or `deviation.max_position_m`.
    pub metric: String,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

/// Monte Carlo settings of a noisy scenario.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarlo {
    /// Default number of seeds (`validate --seeds` overrides).
    pub seeds: u32,
}

/// A validated scenario, ready to run.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub source: PathBuf,
    pub duration: f64,
    pub seed: u64,
    pub path_spec: PathSpec,
    pub path: Arc<dyn Path>,
    pub initial_pose: Pose,
    pub initial_state: ControllerState,
    /// The maneuvering law's gains (the paper's Table I when the file gives
    /// none, which it may only for another `kind`).
    pub gains: Gains,
    /// The law `[controller] kind` selects, with every law's parameters.
    pub law: LawConfig,
    pub speed: SpeedProfile,
    pub control_rate: ControlRate,
    /// The r and B the controller uses in eq. 39.
    pub controller_wheel_radius: f64,
    pub controller_wheel_separation: f64,
    /// The physical robot (asset plus the scenario's overrides).
    pub robot: Robot,
    /// The asset's geometry, what the robot believes: its odometry integrates
    /// the encoders with these wheel radii and this separation.
    pub nominal_geometry: crate::model::robot::Geometry,
    pub sensor: SensorConfig,
    pub env: TwinEnv,
    pub expect: Vec<Expectation>,
    pub monte_carlo: Option<MonteCarlo>,
    /// Free-form labels; `fast` marks the subset `validate --fast` (and `cargo test`) runs.
    pub tags: Vec<String>,
    /// Valid but implausible values of the scenario and its robot asset.
    plausibility: Vec<ConfigWarning>,
    /// Open loop: the commands sent instead of the controller's (`[commands]`).
    pub commands: Option<CommandSchedule>,
    /// `[log]`: how replay and calibration read a log with this scenario.
    pub log: LogSpec,
}

impl Scenario {
    /// Read and validate a scenario file.
    pub fn load(path: &FsPath) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, "<file>", format!("cannot read scenario: {e}")))?;
        Self::from_toml(path, &text)
    }

    /// Parse and validate scenario text; `path` names the file in errors and
    /// anchors the relative robot asset path.
    pub fn from_toml(path: &FsPath, text: &str) -> Result<Self, ConfigError> {
        let f: File = parse_toml(path, text)?;
        // The same text as a tree, for the registry's hard ranges.
        let raw: toml::Table = parse_toml(path, text)?;
        let c = Checker::new(path);
        // Every number against the registry's hard range first: a value no
        // robot has is named by its own key before anything is derived from it.
        c.params_in("", &raw)?;
        let name = match &f.name {
            Some(n) if n.trim().is_empty() => return Err(c.err("name", "must not be empty")),
            Some(n) if n.contains(['/', '\\']) => {
                return Err(c.err("name", "must not contain path separators"));
            }
            Some(n) => n.clone(),
            None => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into()),
        };
        c.positive("duration", f.duration)?;

        let (path_spec, controller) = match (f.path, f.controller, &f.commands) {
            (Some(p), Some(ctl), None) => (p, ctl),
            (_, Some(_), Some(_)) => {
                return Err(c.err(
                    "controller",
                    "an open-loop scenario ([commands]) has no controller: remove [controller]",
                ));
            }
            (p, None, Some(_)) => (
                // Drawn only: a line along the initial heading.
                p.unwrap_or(PathSpec::Line {
                    start: [f.initial.x, f.initial.y],
                    heading: f.initial.psi,
                }),
                ControllerFile {
                    kind: ControllerKind::default(),
                    gains: Some(Gains::PAPER),
                    kanayama: Default::default(),
                    pure_pursuit: Default::default(),
                    samson: Default::default(),
                    speed: SpeedProfile::Constant(0.0),
                    rate_hz: default_rate(),
                    wheel_radius: None,
                    wheel_separation: None,
                },
            ),
            (None, _, None) => {
                return Err(c.err(
                    "path",
                    "missing: a scenario needs [path] and [controller], or [commands] (open loop)",
                ));
            }
            (Some(_), None, None) => {
                return Err(c.err(
                    "controller",
                    "missing: a scenario needs [path] and [controller], or [commands] (open loop)",
                ));
            }
        };
        let built = path_spec.build().map_err(|e| match e.field {
            "" => c.err("path", e.reason),
            f => c.err(&format!("path.{f}"), e.reason),
        })?;
        let path_arc: Arc<dyn Path> = Arc::from(built);

        let i = f.initial;
        for (k, v) in [
            ("x", i.x),
            ("y", i.y),
            ("psi", i.psi),
            ("theta", i.theta),
            ("omega_s", i.omega_s),
        ] {
            c.finite(&format!("initial.{k}"), v)?;
        }

        let ctl = &controller;
        let g = match ctl.gains {
            Some(g) => {
                c.positive("controller.gains.gamma", g.gamma)?;
                c.positive("controller.gains.k1", g.k1)?;
                c.positive("controller.gains.k2", g.k2)?;
                c.positive("controller.gains.k3", g.k3)?;
                g
            }
            None if ctl.kind == ControllerKind::Maneuvering => {
                return Err(c.err(
                    "controller.gains",
                    "missing: the maneuvering law needs `[controller.gains]` (gamma, k1, k2, k3)",
                ));
            }
            None => Gains::PAPER,
        };
        let law = LawConfig {
            kind: ctl.kind,
            maneuvering: g,
            kanayama: ctl.kanayama,
            pure_pursuit: ctl.pure_pursuit,
            samson: ctl.samson,
        };
        check_law(&c, &law, path_arc.as_ref())?;
        controller
            .speed
            .validate()
            .map_err(|r| c.err("controller.speed", r))?;

        // Physics clock first: every rate is checked against it.
        let clock = Clock::from_seconds(f.physics.dt).map_err(|r| c.err("physics.dt", r))?;
        if f.physics.dt > 0.01 {
            return Err(c.err(
                "physics.dt",
                format!("{} s is too coarse for the twin (≤ 0.01 s)", f.physics.dt),
            ));
        }
        let control_rate = match controller.rate_hz {
            RateSpec::Named(ContinuousWord::Continuous) => ControlRate::Continuous,
            RateSpec::Hz(hz) => {
                Ticker::new(clock, hz).map_err(|r| c.err("controller.rate_hz", r))?;
                ControlRate::Hz(hz)
            }
        };
        c.non_negative("physics.friction", f.physics.friction)?;
        c.positive("physics.gravity", f.physics.gravity)?;
        let arena = f.arena.build(&c)?;

        let s = &f.sensor;
        Ticker::new(clock, s.rate_hz).map_err(|r| c.err("sensor.rate_hz", r))?;
        c.non_negative("sensor.latency", s.latency)?;
        if s.latency > 1.0 {
            return Err(c.err(
                "sensor.latency",
                format!("{} s is more than a second", s.latency),
            ));
        }
        c.non_negative("sensor.noise_xy", s.noise_xy)?;
        c.non_negative("sensor.noise_psi", s.noise_psi)?;

        // The robot: the asset, relative to the scenario file, then overrides.
        let base = path.parent().unwrap_or(FsPath::new("."));
        let asset_path = base.join(&f.robot.asset);
        if !asset_path.is_file() {
            return Err(c.err(
                "robot.asset",
                format!("robot file {} does not exist", asset_path.display()),
            ));
        }
        let nominal = Robot::load(&asset_path)?;
        let mut robot = nominal.clone();
        let rf = &f.robot;
        // `wheel_radius` sets both wheels; the per-wheel keys then set one each.
        let geo = &mut robot.geometry;
        if let Some(r) = rf.wheel_radius {
            geo.wheel_radius = c.positive("robot.wheel_radius", r)?;
            geo.wheel_radius_left = None;
            geo.wheel_radius_right = None;
        }
        if let Some(r) = rf.wheel_radius_left {
            geo.wheel_radius_left = Some(c.positive("robot.wheel_radius_left", r)?);
        }
        if let Some(r) = rf.wheel_radius_right {
            geo.wheel_radius_right = Some(c.positive("robot.wheel_radius_right", r)?);
        }
        if let Some(b) = rf.wheel_separation {
            robot.geometry.wheel_separation = c.positive("robot.wheel_separation", b)?;
        }
        if let Some(m) = rf.mass {
            robot.inertia.mass = c.positive("robot.mass", m)?;
        }
        c.non_negative("robot.payload", rf.payload)?;
        c.finite("robot.payload_x", rf.payload_x)?;
        if let Some(z) = rf.payload_z {
            c.non_negative("robot.payload_z", z)?;
        }
        if rf.payload > 0.0 {
            let z = rf.payload_z.unwrap_or(robot.inertia.com_z);
            add_point_mass(&mut robot, rf.payload, rf.payload_x, z);
        }
        // Overrides are re-checked in the robot's own terms, reported against the scenario.
        robot.source = path.to_path_buf();
        robot
            .validate()
            .map_err(|e| c.err(&format!("robot ({})", e.key), e.reason))?;

        let controller_wheel_radius = match controller.wheel_radius {
            Some(r) => c.positive("controller.wheel_radius", r)?,
            None => nominal.geometry.wheel_radius,
        };
        let controller_wheel_separation = match controller.wheel_separation {
            Some(b) => c.positive("controller.wheel_separation", b)?,
            None => nominal.geometry.wheel_separation,
        };
        Ticker::new(clock, robot.wheel_speed_loop.rate_hz)
            .map_err(|r| ConfigError::new(&asset_path, "wheel_speed_loop.rate_hz", r))?;

        for (k, e) in f.expect.iter().enumerate() {
            if e.min.is_none() && e.max.is_none() {
                return Err(c.err(&format!("expect[{k}]"), "needs `min`, `max` or both"));
            }
            for (w, v) in [("min", e.min), ("max", e.max)] {
                if let Some(v) = v {
                    c.finite(&format!("expect[{k}].{w}"), v)?;
                }
            }
        }
        if f.monte_carlo.is_some_and(|mc| mc.seeds == 0) {
            return Err(c.err("monte_carlo.seeds", "must be ≥ 1"));
        }
        let control_rate = match &f.commands {
            Some(cmds) => {
                cmds.validate(&c, clock)?;
                ControlRate::Hz(cmds.rate_hz)
            }
            None => control_rate,
        };
        let log = f.log.unwrap_or_default();
        log.validate(&c)?;

        // Plausibility: the asset's values against the asset, the scenario's
        // against it (the registry's plausible ranges).
        let mut plausibility = nominal.warnings();
        let w = &mut plausibility;
        c.plausible(w, "physics.friction", f.physics.friction);
        c.plausible(w, "physics.gravity", f.physics.gravity);
        c.plausible(w, "robot.payload", rf.payload);
        for (k, v) in [
            ("robot.mass", rf.mass),
            ("robot.wheel_radius", rf.wheel_radius),
            ("robot.wheel_radius_left", rf.wheel_radius_left),
            ("robot.wheel_radius_right", rf.wheel_radius_right),
        ] {
            if let Some(v) = v {
                c.plausible(w, k, v);
            }
        }
        c.plausible(w, "controller.speed", controller.speed.max_abs());
        c.plausible(w, "sensor.noise_xy", f.sensor.noise_xy);

        Ok(Scenario {
            plausibility,
            name,
            description: f.description,
            source: path.to_path_buf(),
            duration: f.duration,
            seed: f.seed,
            path_spec,
            path: path_arc,
            initial_pose: Pose::new(i.x, i.y, i.psi),
            initial_state: ControllerState {
                theta: i.theta,
                omega_s: i.omega_s,
            },
            gains: g,
            law,
            speed: controller.speed,
            control_rate,
            controller_wheel_radius,
            controller_wheel_separation,
            robot,
            nominal_geometry: nominal.geometry,
            sensor: f.sensor,
            env: TwinEnv {
                physics_dt: f.physics.dt,
                friction: f.physics.friction,
                gravity: f.physics.gravity,
                contact_model: f.physics.contact_model,
                arena,
            },
            expect: f.expect,
            monte_carlo: f.monte_carlo,
            tags: f.tags,
            commands: f.commands,
            log,
        })
    }

    /// The law `[controller] kind` selects, ready to run on this scenario's path.
    pub fn law(&self) -> Law {
        Law::new(
            self.law,
            self.path.as_ref(),
            self.speed.max_abs() * self.duration,
        )
    }

    /// Values that are valid but implausible for a small robot (a mass above
    /// 100 kg, a wheel radius above 0.5 m, a battery above 60 V, a friction
    /// coefficient above 2, …), each naming its file and key. The run goes on;
    /// the command line prints them to stderr.
    pub fn warnings(&self) -> &[ConfigWarning] {
        &self.plausibility
    }

    /// The physics clock.
    pub fn clock(&self) -> Clock {
        Clock::from_seconds(self.env.physics_dt).expect("validated on load")
    }
}

/// Every baseline's parameters, whichever law is selected.
fn check_law(c: &Checker, law: &LawConfig, path: &dyn Path) -> Result<(), ConfigError> {
    let k = &law.kanayama;
    c.positive("controller.kanayama.k_x", k.k_x)?;
    c.positive("controller.kanayama.k_y", k.k_y)?;
    c.positive("controller.kanayama.k_psi", k.k_psi)?;
    let s = &law.samson;
    c.positive("controller.samson.k_d", s.k_d)?;
    c.positive("controller.samson.k_psi", s.k_psi)?;
    let pp = &law.pure_pursuit;
    c.positive("controller.pure_pursuit.lookahead", pp.lookahead)?;
    let extent = crate::model::reference_path::extent(path);
    if pp.lookahead >= extent {
        return Err(c.err(
            "controller.pure_pursuit.lookahead",
            format!(
                "{} m is larger than the path: no two of its points are farther apart than {extent:.3} m",
                pp.lookahead
            ),
        ));
    }
    c.positive("controller.pure_pursuit.min_radius", pp.min_radius)?;
    c.non_negative("controller.pure_pursuit.min_speed", pp.min_speed)?;
    Ok(())
}

/// Add a point mass on the centre line at body x and height z, moving the
/// COM and adding its parallel-axis yaw inertia.
fn add_point_mass(robot: &mut Robot, m: f64, x: f64, z: f64) {
    let i = &mut robot.inertia;
    let total = i.mass + m;
    let com_x = (i.mass * i.com_x + m * x) / total;
    let com_y = i.mass * i.com_y / total;
    i.com_z = (i.mass * i.com_z + m * z) / total;
    // Parallel axis: both masses about the new COM.
    i.yaw_inertia += i.mass * ((i.com_x - com_x).powi(2) + (i.com_y - com_y).powi(2))
        + m * ((x - com_x).powi(2) + com_y.powi(2));
    i.mass = total;
    i.com_x = com_x;
    i.com_y = com_y;
}

/// The paper scenario shipped with the crate.
pub fn default_scenario_path() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper_table1.toml"
    ))
}
