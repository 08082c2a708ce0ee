//! Scenario files: a TOML description of one experiment (path, initial
//! conditions, gains, speed profile, rates, robot, floor, arena, sensor and
//! the expectations `validate` checks). See docs/scenarios.md for every key.
//!
//! Loading is a compiler with three passes:
//!
//! 1. **Parse.** serde reads the table into one struct per section
//!    (`[initial]`, `[controller]`, `[physics]`, `[robot]`, `[sensor]`,
//!    `[arena]`, …); a key no section has is refused by name.
//! 2. **Check.** Every number of the file goes through the parameter
//!    registry's hard range first ([`crate::model::registry`], the one validator
//!    of ranges), so a value no robot has is named by its own key before
//!    anything is derived from it. Then each section validates itself in
//!    the terms a range cannot state: [`Gains::validate`] and its siblings
//!    beside their laws, [`SensorConfig::validate`] against the physics
//!    clock, [`SpeedProfile::validate`], the arena's obstacles, the robot's
//!    overrides re-checked as a robot ([`Robot::validate`]), …
//! 3. **Assemble** the compiled [`Scenario`].
//!
//! The same compiler reads a file ([`Scenario::load`], [`Scenario::from_toml`])
//! and an edited document ([`crate::sim::document::ScenarioDocument::compile`]).

use std::path::{Path as FsPath, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::error::{Checker, ConfigError, ConfigWarning, from_table, parse_toml};
use crate::model::arena::ArenaTable;
use crate::model::clock::{Clock, Ticker};
use crate::model::commands::CommandSchedule;
use crate::model::geometry::Pose;
use crate::model::reference_path::{Path, PathSpec};
use crate::model::registry::defaults;
use crate::model::robot::Robot;
use crate::model::run_log_spec::LogSpec;
use crate::model::speed_profile::SpeedProfile;
use crate::sim::controller::{
    ControllerKind, ControllerState, Gains, Law, LawConfig, kanayama, pure_pursuit, samson,
};
use crate::sim::plant::twin::{ContactKind, TwinEnv};
use crate::sim::sensor::SensorConfig;

/// The file as written: one struct per section.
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
    initial: InitialSection,
    /// Required unless the scenario is open loop (`[commands]`).
    controller: Option<ControllerSection>,
    robot: RobotSection,
    /// An open-loop command schedule instead of the controller.
    #[serde(default)]
    commands: Option<CommandSchedule>,
    /// How a log's topics and commands map to the model (replay, calibrate).
    #[serde(default)]
    log: Option<LogSpec>,
    #[serde(default)]
    sensor: SensorConfig,
    #[serde(default)]
    physics: PhysicsSection,
    #[serde(default)]
    arena: ArenaTable,
    #[serde(default)]
    expect: Vec<Expectation>,
    #[serde(default)]
    monte_carlo: Option<MonteCarlo>,
    #[serde(default)]
    tags: Vec<String>,
}

/// `[initial]`: the pose of P and the controller's states at t = 0.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct InitialSection {
    x: f64,
    y: f64,
    psi: f64,
    #[serde(default)]
    theta: f64,
    #[serde(default)]
    omega_s: f64,
}

impl InitialSection {
    /// The registry's ranges (positions inside the arena's ±10 km, angles
    /// within ±100 rad, …); the pose and the controller's states.
    fn validate(&self, c: &Checker<'_>) -> Result<(Pose, ControllerState), ConfigError> {
        for (k, v) in [
            ("initial.x", self.x),
            ("initial.y", self.y),
            ("initial.psi", self.psi),
            ("initial.theta", self.theta),
            ("initial.omega_s", self.omega_s),
        ] {
            c.param(k, v)?;
        }
        Ok((
            Pose::new(self.x, self.y, self.psi),
            ControllerState {
                theta: self.theta,
                omega_s: self.omega_s,
            },
        ))
    }
}

/// Controller rate: a number of Hz, or "continuous" (kinematic plant only).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged, expecting = "expected a rate in Hz or \"continuous\"")]
pub enum RateSpec {
    /// Sampled at this rate \[Hz\].
    Hz(f64),
    /// `"continuous"`.
    Named(ContinuousWord),
}

/// The word `continuous` of [`RateSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContinuousWord {
    /// Inside the plant's right-hand side.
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

/// `[controller]`: the law, every law's table, v_d(t), the rate and the
/// geometry the controller assumes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerSection {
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
    RateSpec::Hz(defaults::CONTROLLER_RATE_HZ)
}

impl ControllerSection {
    /// An open-loop scenario's: the paper's law at rest, never run.
    fn open_loop() -> Self {
        Self {
            kind: ControllerKind::default(),
            gains: Some(Gains::PAPER),
            kanayama: Default::default(),
            pure_pursuit: Default::default(),
            samson: Default::default(),
            speed: SpeedProfile::Constant(0.0),
            rate_hz: default_rate(),
            wheel_radius: None,
            wheel_separation: None,
        }
    }

    /// The selected law with its parameters. Every law's table is checked,
    /// whichever `kind` is selected (their defaults too, pure pursuit's
    /// look-ahead against this path), so that a `controller.kind` axis of a
    /// sweep or a comparison never meets a bad table late.
    fn law(&self, c: &Checker<'_>, path: &dyn Path) -> Result<LawConfig, ConfigError> {
        let gains = match self.gains {
            Some(g) => {
                g.validate(c)?;
                g
            }
            None if self.kind == ControllerKind::Maneuvering => {
                return Err(c.err(
                    "controller.gains",
                    "missing: the maneuvering law needs `[controller.gains]` (gamma, k1, k2, k3)",
                ));
            }
            None => Gains::PAPER,
        };
        self.kanayama.validate(c)?;
        self.samson.validate(c)?;
        self.pure_pursuit.validate(c, path)?;
        Ok(match self.kind {
            ControllerKind::Maneuvering => LawConfig::Maneuvering(gains),
            ControllerKind::Kanayama => LawConfig::Kanayama(self.kanayama),
            ControllerKind::PurePursuit => LawConfig::PurePursuit(self.pure_pursuit),
            ControllerKind::Samson => LawConfig::Samson(self.samson),
        })
    }

    /// The rate against the physics clock.
    fn rate(&self, c: &Checker<'_>, clock: Clock) -> Result<ControlRate, ConfigError> {
        Ok(match self.rate_hz {
            RateSpec::Named(ContinuousWord::Continuous) => ControlRate::Continuous,
            RateSpec::Hz(hz) => {
                Ticker::new(clock, hz).map_err(|r| c.err("controller.rate_hz", r))?;
                ControlRate::Hz(hz)
            }
        })
    }

    /// The r and B of eq. 39: the section's, else the asset's nominal ones
    /// (its `[firmware]`'s when it has one: the robot converts the commands).
    fn geometry(&self, c: &Checker<'_>, nominal: &Robot) -> Result<(f64, f64), ConfigError> {
        let (r0, b0) = nominal.command_geometry();
        let r = match self.wheel_radius {
            Some(r) => c.param("controller.wheel_radius", r)?,
            None => r0,
        };
        let b = match self.wheel_separation {
            Some(b) => c.param("controller.wheel_separation", b)?,
            None => b0,
        };
        Ok((r, b))
    }
}

/// `[robot]`: the asset and the scenario's overrides of it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotSection {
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

impl RobotSection {
    /// The physical robot: `nominal` (the asset) with the overrides, re-checked
    /// in the robot's own terms and reported against the scenario `file`.
    fn apply(&self, c: &Checker<'_>, nominal: &Robot, file: &FsPath) -> Result<Robot, ConfigError> {
        let mut robot = nominal.clone();
        // `wheel_radius` sets both wheels; the per-wheel keys then set one each.
        let geo = &mut robot.geometry;
        if let Some(r) = self.wheel_radius {
            geo.wheel_radius = c.param("robot.wheel_radius", r)?;
            geo.wheel_radius_left = None;
            geo.wheel_radius_right = None;
        }
        if let Some(r) = self.wheel_radius_left {
            geo.wheel_radius_left = Some(c.param("robot.wheel_radius_left", r)?);
        }
        if let Some(r) = self.wheel_radius_right {
            geo.wheel_radius_right = Some(c.param("robot.wheel_radius_right", r)?);
        }
        if let Some(b) = self.wheel_separation {
            robot.geometry.wheel_separation = c.param("robot.wheel_separation", b)?;
        }
        if let Some(m) = self.mass {
            robot.inertia.mass = c.param("robot.mass", m)?;
        }
        c.param("robot.payload", self.payload)?;
        c.param("robot.payload_x", self.payload_x)?;
        if let Some(z) = self.payload_z {
            c.param("robot.payload_z", z)?;
        }
        if self.payload > 0.0 {
            let z = self.payload_z.unwrap_or(robot.inertia.com_z);
            add_point_mass(&mut robot, self.payload, self.payload_x, z);
        }
        robot.source = file.to_path_buf();
        robot
            .validate()
            .map_err(|e| c.err(&format!("robot ({})", e.key), e.reason))?;
        Ok(robot)
    }

    /// The overrides outside the registry's plausible ranges.
    fn plausibility(&self, c: &Checker<'_>, w: &mut Vec<ConfigWarning>) {
        c.plausible(w, "robot.payload", self.payload);
        for (k, v) in [
            ("robot.mass", self.mass),
            ("robot.wheel_radius", self.wheel_radius),
            ("robot.wheel_radius_left", self.wheel_radius_left),
            ("robot.wheel_radius_right", self.wheel_radius_right),
        ] {
            if let Some(v) = v {
                c.plausible(w, k, v);
            }
        }
    }
}

/// `[physics]`: the step, the floor and gravity, and the contact model.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PhysicsSection {
    #[serde(default = "default_dt")]
    dt: f64,
    #[serde(default = "default_friction")]
    friction: f64,
    #[serde(default = "default_gravity")]
    gravity: f64,
    #[serde(default)]
    contact_model: ContactKind,
}

fn default_dt() -> f64 {
    defaults::PHYSICS_DT
}
fn default_friction() -> f64 {
    defaults::FRICTION
}
fn default_gravity() -> f64 {
    defaults::GRAVITY
}

impl Default for PhysicsSection {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            friction: default_friction(),
            gravity: default_gravity(),
            contact_model: ContactKind::default(),
        }
    }
}

impl PhysicsSection {
    /// The physics clock (a whole number of nanoseconds per step; every rate
    /// is checked against it), and μ and g against the registry's ranges.
    fn validate(&self, c: &Checker<'_>) -> Result<Clock, ConfigError> {
        c.param("physics.dt", self.dt)?;
        let clock = Clock::from_seconds(self.dt).map_err(|r| c.err("physics.dt", r))?;
        c.param("physics.friction", self.friction)?;
        c.param("physics.gravity", self.gravity)?;
        Ok(clock)
    }

    /// μ and g outside the registry's plausible ranges.
    fn plausibility(&self, c: &Checker<'_>, w: &mut Vec<ConfigWarning>) {
        c.plausible(w, "physics.friction", self.friction);
        c.plausible(w, "physics.gravity", self.gravity);
    }
}

/// A threshold `validate` checks: `metric` within `[min, max]`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// Dotted metric name, e.g. `twin.settling_time_s` or `deviation.max_position_m`.
    pub metric: String,
    /// The least value allowed.
    pub min: Option<f64>,
    /// The largest value allowed.
    pub max: Option<f64>,
}

impl Expectation {
    /// At least one bound, each finite; `k` is its index in `[[expect]]`.
    pub fn validate(&self, c: &Checker<'_>, k: usize) -> Result<(), ConfigError> {
        if self.min.is_none() && self.max.is_none() {
            return Err(c.err(&format!("expect[{k}]"), "needs `min`, `max` or both"));
        }
        for (w, v) in [("min", self.min), ("max", self.max)] {
            if let Some(v) = v {
                c.finite(&format!("expect[{k}].{w}"), v)?;
            }
        }
        Ok(())
    }
}

/// Monte Carlo settings of a noisy scenario.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarlo {
    /// Default number of seeds (`validate --seeds` overrides).
    pub seeds: u32,
}

impl MonteCarlo {
    /// The registry's range of `monte_carlo.seeds` (at least one).
    pub fn validate(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        c.param("monte_carlo.seeds", self.seeds as f64).map(|_| ())
    }
}

/// A validated scenario, ready to run.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The `name` key, else the file's stem.
    pub name: String,
    /// The `description` key.
    pub description: String,
    /// The file it was read from (or the document's path).
    pub source: PathBuf,
    /// Simulated time \[s\].
    pub duration: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// `[path]` as written.
    pub path_spec: PathSpec,
    /// The path, built.
    pub path: Arc<dyn Path>,
    /// P at t = 0.
    pub initial_pose: Pose,
    /// θ(0) and ω_s(0).
    pub initial_state: ControllerState,
    /// The law `[controller] kind` selects, with its parameters.
    pub law: LawConfig,
    /// v_d(t).
    pub speed: SpeedProfile,
    /// Continuous or sampled at a rate.
    pub control_rate: ControlRate,
    /// The r and B the controller uses in eq. 39.
    pub controller_wheel_radius: f64,
    /// See [`Scenario::controller_wheel_radius`].
    pub controller_wheel_separation: f64,
    /// The physical robot (asset plus the scenario's overrides).
    pub robot: Robot,
    /// The asset's geometry, what the robot believes: its odometry integrates
    /// the encoders with these wheel radii and this separation.
    pub nominal_geometry: crate::model::robot::Geometry,
    /// `[sensor]`.
    pub sensor: SensorConfig,
    /// Everything that is not the robot: step, floor, gravity, arena.
    pub env: TwinEnv,
    /// `[[expect]]`.
    pub expect: Vec<Expectation>,
    /// `[monte_carlo]`.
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

/// A parsed file for the compiler: its path (errors name it; a scenario's
/// anchors the relative asset path), its table, and its text while the
/// table is the file as read (a type error is then placed on its line).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Source<'a> {
    pub path: &'a FsPath,
    pub table: &'a toml::Table,
    pub text: Option<&'a str>,
}

/// The text of a scenario, fleet or document file, or the error that names
/// it (one reader for every scenario loader).
pub(crate) fn read_scenario_file(path: &FsPath) -> Result<String, ConfigError> {
    std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(path, "<file>", format!("cannot read scenario: {e}")))
}

impl Scenario {
    /// Read and validate a scenario file.
    pub fn load(path: &FsPath) -> Result<Self, ConfigError> {
        let text = crate::sim::scenario::read_scenario_file(path)?;
        Self::from_toml(path, &text)
    }

    /// Parse and validate scenario text; `path` names the file in errors and
    /// anchors the relative robot asset path.
    pub fn from_toml(path: &FsPath, text: &str) -> Result<Self, ConfigError> {
        let table: toml::Table = parse_toml(path, text)?;
        let text = crate::error::checked_text(path, text)?;
        Self::compile(
            Source {
                path,
                table: &table,
                text: Some(text),
            },
            None,
        )
    }

    /// The compiler: `src` parsed into its sections, checked and assembled.
    /// `asset`, when it is the file `[robot] asset` names, is used instead
    /// of reading that file.
    pub(crate) fn compile(src: Source<'_>, asset: Option<Source<'_>>) -> Result<Self, ConfigError> {
        let path = src.path;
        let c = Checker::new(path);
        // A fleet (`sim::fleet`) compiles each robot through here, without `robots`.
        if src.table.contains_key("robots") {
            return Err(c.err(
                "robots",
                "a fleet scenario ([[robots]]): `garcia-twin run` runs it; this command takes one robot",
            ));
        }
        let mut f: File = from_table(path, src.table, src.text)?;
        // Every number against the registry's hard range first: a value no
        // robot has is named by its own key before anything is derived from it.
        c.params_in("", src.table)?;
        let name = scenario_name(&c, f.name.as_deref(), path)?;
        c.param("duration", f.duration)?;

        let (path_spec, controller) = path_and_controller(&c, &mut f)?;
        let path_arc = build_path(&c, &path_spec)?;

        let (initial_pose, initial_state) = f.initial.validate(&c)?;
        let law = controller.law(&c, path_arc.as_ref())?;
        controller
            .speed
            .validate()
            .map_err(|r| c.err("controller.speed", r))?;

        // Physics clock first: every rate is checked against it.
        let clock = f.physics.validate(&c)?;
        let control_rate = controller.rate(&c, clock)?;
        let arena = std::mem::take(&mut f.arena).build(&c)?;
        f.sensor.validate(&c, clock)?;

        // The robot: the asset, relative to the scenario file, then overrides.
        let (asset_path, nominal) = robot_asset(&c, path, &f.robot.asset, asset)?;
        let robot = f.robot.apply(&c, &nominal, path)?;
        let (controller_wheel_radius, controller_wheel_separation) =
            controller.geometry(&c, &nominal)?;
        Ticker::new(clock, robot.wheel_speed_loop.rate_hz)
            .map_err(|r| ConfigError::new(&asset_path, "wheel_speed_loop.rate_hz", r))?;

        let (control_rate, log) = check_the_rest(&c, &mut f, clock, control_rate)?;
        let plausibility = plausibility_warnings(&c, &f, &nominal, &controller);

        Ok(Scenario {
            plausibility,
            name,
            description: f.description,
            source: path.to_path_buf(),
            duration: f.duration,
            seed: f.seed,
            path_spec,
            path: path_arc,
            initial_pose,
            initial_state,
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

    /// The law `[controller] kind` selects (the configuration [`Scenario::law`]),
    /// built to run on this scenario's path.
    pub fn build_law(&self) -> Law {
        Law::new(
            self.law,
            self.path.as_ref(),
            self.speed.max_abs() * self.duration,
        )
    }

    /// The scenario's own law as the sampled loop runs it: the law at its
    /// initial state, v_d(t), and the r and B of eq. 39 it assumes.
    pub fn law_runner(&self) -> crate::sim::controller::LawRunner<'_> {
        let path = self.path.as_ref();
        let law = self.build_law();
        crate::sim::controller::LawRunner::new(
            path,
            law,
            self.speed.clone(),
            law.initial_state(path, self.initial_pose, self.initial_state),
            self.controller_wheel_radius,
            self.controller_wheel_separation,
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

/// The `name` key (one folder name: outputs are written under it), else the
/// file's stem.
fn scenario_name(
    c: &Checker<'_>,
    name: Option<&str>,
    path: &FsPath,
) -> Result<String, ConfigError> {
    match name {
        Some(n) if n.trim().is_empty() => Err(c.err("name", "must not be empty")),
        Some(n) if n.contains(['/', '\\']) => {
            Err(c.err("name", "must not contain path separators"))
        }
        Some(n) => Ok(n.to_string()),
        None => Ok(path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into())),
    }
}

/// The path and the controller section: both for a closed loop; for an open
/// loop (`[commands]`) no controller, and a path for drawing only (a line
/// along the initial heading unless `[path]` gives one). Takes both out of `f`.
fn path_and_controller(
    c: &Checker<'_>,
    f: &mut File,
) -> Result<(PathSpec, ControllerSection), ConfigError> {
    Ok(match (f.path.take(), f.controller.take(), &f.commands) {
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
            ControllerSection::open_loop(),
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
    })
}

/// The path `spec` describes; a bad one is named by its key under `path`.
fn build_path(c: &Checker<'_>, spec: &PathSpec) -> Result<Arc<dyn Path>, ConfigError> {
    let built = spec.build().map_err(|e| match e.field {
        "" => c.err("path", e.reason),
        f => c.err(&format!("path.{f}"), e.reason),
    })?;
    Ok(Arc::from(built))
}

/// The robot asset `[robot] asset` names, relative to the scenario file at
/// `path`, and its path: `asset` itself when it is that file, else read.
fn robot_asset(
    c: &Checker<'_>,
    path: &FsPath,
    name: &FsPath,
    asset: Option<Source<'_>>,
) -> Result<(PathBuf, Robot), ConfigError> {
    let base = path.parent().unwrap_or(FsPath::new("."));
    let asset_path = base.join(name);
    let nominal = match asset {
        Some(a) if a.path == asset_path => Robot::from_table(a.path, a.table, a.text)?,
        _ => {
            if !asset_path.is_file() {
                return Err(c.err(
                    "robot.asset",
                    format!("robot file {} does not exist", asset_path.display()),
                ));
            }
            Robot::load(&asset_path)?
        }
    };
    Ok((asset_path, nominal))
}

/// The sections checked after the robot: `[[expect]]`, `[monte_carlo]`,
/// `[commands]` (whose rate replaces the controller's `control_rate`) and
/// `[log]`; the control rate and the log spec.
fn check_the_rest(
    c: &Checker<'_>,
    f: &mut File,
    clock: Clock,
    control_rate: ControlRate,
) -> Result<(ControlRate, LogSpec), ConfigError> {
    for (k, e) in f.expect.iter().enumerate() {
        e.validate(c, k)?;
    }
    if let Some(mc) = &f.monte_carlo {
        mc.validate(c)?;
    }
    let control_rate = match &f.commands {
        Some(cmds) => {
            cmds.validate(c, clock)?;
            ControlRate::Hz(cmds.rate_hz)
        }
        None => control_rate,
    };
    let log = f.log.take().unwrap_or_default();
    log.validate(c)?;
    Ok((control_rate, log))
}

/// Plausibility: the asset's values against the asset, the scenario's
/// against it (the registry's plausible ranges).
fn plausibility_warnings(
    c: &Checker<'_>,
    f: &File,
    nominal: &Robot,
    controller: &ControllerSection,
) -> Vec<ConfigWarning> {
    let mut plausibility = nominal.warnings();
    let w = &mut plausibility;
    f.physics.plausibility(c, w);
    f.robot.plausibility(c, w);
    c.plausible(w, "controller.speed", controller.speed.max_abs());
    c.plausible(w, "sensor.noise_xy", f.sensor.noise_xy);
    plausibility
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

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Checker<'static> {
        Checker::new(FsPath::new("s.toml"))
    }

    fn section<T: serde::de::DeserializeOwned>(text: &str) -> T {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn physics_gives_the_clock_and_refuses_a_step_off_the_nanosecond_grid() {
        let c = checker();
        let p: PhysicsSection = section("");
        assert_eq!(p.validate(&c).unwrap().dt(), defaults::PHYSICS_DT);
        assert_eq!(p.friction, defaults::FRICTION);
        assert_eq!(p.gravity, defaults::GRAVITY);
        let p: PhysicsSection = section("dt = 1.0000005e-3");
        let e = p.validate(&c).unwrap_err();
        assert_eq!(e.key, "physics.dt");
        assert!(e.reason.contains("nanoseconds"), "{e}");
        let p: PhysicsSection = section("friction = 20.0");
        assert_eq!(
            p.validate(&c).unwrap_err().to_string(),
            "s.toml: `physics.friction`: must be ≤ 10 (the largest value the twin takes), got 20"
        );
    }

    #[test]
    fn initial_refuses_a_pose_outside_the_arena() {
        let c = checker();
        let i: InitialSection = section("x = 1.0\ny = 0.5\npsi = 0.1\ntheta = 2.0");
        let (pose, st) = i.validate(&c).unwrap();
        assert_eq!(
            (pose.x, pose.y, pose.psi, st.theta, st.omega_s),
            (1.0, 0.5, 0.1, 2.0, 0.0)
        );
        let i: InitialSection = section("x = 0.0\ny = 2e4\npsi = 0.0");
        assert_eq!(
            i.validate(&c).unwrap_err().to_string(),
            "s.toml: `initial.y`: must be ≤ 10000 m (the largest value the twin takes), got 20000"
        );
    }

    #[test]
    fn controller_needs_the_maneuvering_gains_and_keeps_only_the_selected_law() {
        let c = checker();
        let path = PathSpec::Circle {
            radius: 1.0,
            center: [0.0, 0.0],
        }
        .build()
        .unwrap();
        let ctl: ControllerSection = section("speed = 0.2");
        assert_eq!(
            ctl.law(&c, path.as_ref()).unwrap_err().to_string(),
            "s.toml: `controller.gains`: missing: the maneuvering law needs \
             `[controller.gains]` (gamma, k1, k2, k3)"
        );
        let ctl: ControllerSection =
            section("kind = \"kanayama\"\nspeed = 0.2\n[kanayama]\nk_x = 2.0\n");
        let law = ctl.law(&c, path.as_ref()).unwrap();
        assert_eq!(
            law,
            LawConfig::Kanayama(kanayama::Gains {
                k_x: 2.0,
                ..kanayama::Gains::DEFAULT
            })
        );
        // Another law's table is checked too, whichever is selected.
        let ctl: ControllerSection =
            section("kind = \"kanayama\"\nspeed = 0.2\n[samson]\nk_d = -1.0\n");
        assert_eq!(
            ctl.law(&c, path.as_ref()).unwrap_err().to_string(),
            "s.toml: `controller.samson.k_d`: must be > 0, got -1"
        );
        let ctl: ControllerSection = section("speed = 0.2\nrate_hz = 5000.0");
        let clock = Clock::from_seconds(1e-3).unwrap();
        assert_eq!(
            ctl.rate(&c, clock).unwrap_err().key,
            "controller.rate_hz",
            "a rate above the physics rate"
        );
    }

    #[test]
    fn robot_overrides_are_rechecked_as_a_robot() {
        let c = checker();
        let nominal = Robot::garcia();
        let r: RobotSection = section("asset = \"a.toml\"\nmass = 2.0\npayload = 0.5");
        let robot = r.apply(&c, &nominal, FsPath::new("s.toml")).unwrap();
        assert_eq!(robot.inertia.mass, 2.5);
        // Forward of the nose: the COM leaves the wheel–caster triangle.
        let r: RobotSection =
            section("asset = \"a.toml\"\npayload = 50.0\npayload_x = -40.0\npayload_z = 0.05");
        let e = r.apply(&c, &nominal, FsPath::new("s.toml")).unwrap_err();
        assert!(e.key.starts_with("robot (inertia."), "{e}");
        let r: RobotSection = section("asset = \"a.toml\"\nwheel_radius = -0.1");
        assert_eq!(
            r.apply(&c, &nominal, FsPath::new("s.toml"))
                .unwrap_err()
                .to_string(),
            "s.toml: `robot.wheel_radius`: must be > 0, got -0.1"
        );
    }

    #[test]
    fn expectations_and_monte_carlo_validate_themselves() {
        let c = checker();
        let e: Expectation = section("metric = \"twin.settling_time_s\"");
        assert_eq!(
            e.validate(&c, 2).unwrap_err().to_string(),
            "s.toml: `expect[2]`: needs `min`, `max` or both"
        );
        let e: Expectation = section("metric = \"twin.settling_time_s\"\nmax = inf");
        assert_eq!(
            e.validate(&c, 0).unwrap_err().to_string(),
            "s.toml: `expect[0].max`: must be a finite number, got inf"
        );
        let mc = MonteCarlo { seeds: 0 };
        assert_eq!(
            mc.validate(&c).unwrap_err().to_string(),
            "s.toml: `monte_carlo.seeds`: must be > 0 (≥ 1), got 0"
        );
    }

    #[test]
    fn a_scenario_without_physics_or_sensor_takes_the_registry_defaults() {
        let text = std::fs::read_to_string(default_scenario_path()).unwrap();
        let bare: String = text
            .lines()
            .filter(|l| !l.starts_with("dt") && !l.starts_with("friction"))
            .filter(|l| !l.starts_with("rate_hz") && !l.starts_with("gravity"))
            .collect::<Vec<_>>()
            .join("\n");
        let sc = Scenario::from_toml(&default_scenario_path(), &bare).unwrap();
        let def = |k: &str| crate::model::registry::find(k).unwrap().default.unwrap();
        assert_eq!(sc.env.friction, def("physics.friction"));
        assert_eq!(sc.env.gravity, def("physics.gravity"));
        assert_eq!(sc.env.physics_dt, def("physics.dt"));
        assert_eq!(sc.sensor.rate_hz, def("sensor.rate_hz"));
        assert_eq!(sc.control_rate, ControlRate::Hz(def("controller.rate_hz")));
        // The twin's own default world is the same.
        let env = TwinEnv::default();
        assert_eq!(
            (env.physics_dt, env.friction, env.gravity),
            (sc.env.physics_dt, sc.env.friction, sc.env.gravity)
        );
    }
}
