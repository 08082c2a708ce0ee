//! Closing the loop: the controller on a plant, for the length of a scenario.
//!
//! Two schedulers:
//! - [`run_continuous`]: the controller inside the unicycle's right-hand side,
//!   fixed-step RK4 over the plant and the controller states together; the
//!   ground truth of the paper's theory.
//! - [`run_sampled`]: any [`Plant`] stepped on the physics clock; the pose
//!   sensor and the controller fire on their own rates (integer-count
//!   scheduling), the controller sees only the measured pose and its command
//!   is held between updates. The loop itself is [`run_driven`], whose
//!   [`CommandSource`] is the controller here and an open-loop schedule in
//!   `crate::sim::open_loop`.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::model::clock::{Clock, Ticker};
use crate::model::geometry::Pose;
use crate::sim::controller::{
    self, Command, ControlError, ControlInput, ControlOutput, Controller, ControllerState,
    LawOutput, LawWarning,
};
use crate::sim::plant::firmware::{FirmwareDrive, FirmwareModel};
use crate::sim::plant::kinematic::{Unicycle, unicycle_rhs};
use crate::sim::plant::{DynamicSummary, Plant, PlantCommand};
use crate::sim::scenario::{ControlRate, Scenario};
use crate::sim::sensor::PoseSensor;
use crate::sim::trace::{ControlSignals, Event, EventKind, Observer, Sample};

/// Which plant a run closes the loop on: the choice, as a scenario's user
/// makes it (the plants themselves are [`AnyPlant`]'s variants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The ideal unicycle of eq. 3.
    Kinematic,
    /// The rapier physics twin (written `dynamic` in outputs, see [`PlantKind::name`]).
    #[serde(rename = "dynamic")]
    Twin,
}

impl PlantKind {
    /// The word outputs write for the plant: summaries, recording file
    /// names, sweep result columns, reports. The twin's word stays `dynamic`,
    /// as before the choice was named for the twin, so that earlier results
    /// and recordings still merge and compare with new ones.
    pub fn name(&self) -> &'static str {
        match self {
            PlantKind::Kinematic => "kinematic",
            PlantKind::Twin => "dynamic",
        }
    }

    /// The plant a name chooses: `twin` (or its older name `dynamic`) or
    /// `kinematic`; `None` for any other word.
    pub fn parse(name: &str) -> Option<PlantKind> {
        match name {
            "twin" | "dynamic" => Some(PlantKind::Twin),
            "kinematic" => Some(PlantKind::Kinematic),
            _ => None,
        }
    }

    /// The names [`PlantKind::parse`] accepts, the preferred first.
    pub const NAMES: [&'static str; 3] = ["twin", "kinematic", "dynamic"];
}

/// Why a run stopped before its end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("non-finite {what} at t = {t:.3} s: the run was stopped")]
    NonFinite { t: f64, what: String },
    #[error("interrupted at t = {t:.3} s")]
    Interrupted { t: f64 },
    /// A [`Controller`] gave up: its own words.
    #[error("the controller failed at t = {t:.3} s: {message}")]
    Controller { t: f64, message: String },
    #[error("{0}")]
    Setup(String),
}

/// Knobs that are not part of a scenario.
#[derive(Debug, Default, Clone, Copy)]
pub struct RunOptions<'a> {
    /// Checked every step; set it (e.g. from a Ctrl-C handler) to stop the run.
    pub stop: Option<&'a AtomicBool>,
    /// Test hook: from this time on the measured pose is NaN.
    pub fault_at: Option<f64>,
    /// Override of the scenario's seed.
    pub seed: Option<u64>,
}

impl RunOptions<'_> {
    fn stopped(&self) -> bool {
        self.stop.is_some_and(|s| s.load(Ordering::Relaxed))
    }
}

/// What a completed run leaves besides its rows.
#[derive(Debug, Clone, Default)]
pub struct RunEnd {
    pub dynamic: Option<DynamicSummary>,
}

/// A plant the sampled loop can own: the ideal unicycle or the physics twin.
/// `Clone` is a snapshot of its whole state (the twin's model is shared);
/// `clone_from` onto a twin keeps that twin's stepper (its working memory).
#[derive(Debug)]
pub enum AnyPlant {
    /// The sampled unicycle of eq. 3.
    Kinematic(Unicycle),
    /// The rapier physics twin.
    Twin(Box<crate::sim::plant::twin::Twin>),
    /// The unicycle behind its robot's `[firmware]` (clamp and ramp).
    KinematicFirmware(FirmwareDrive<Unicycle>),
    /// The twin behind its robot's `[firmware]`.
    TwinFirmware(Box<FirmwareDrive<crate::sim::plant::twin::Twin>>),
    /// A twin in a fleet's shared rapier world: stepped with the world
    /// ([`crate::sim::fleet::twin::SharedWorld`]), never alone.
    Member(Box<crate::sim::plant::twin::TwinMember>),
}

impl Clone for AnyPlant {
    fn clone(&self) -> Self {
        match self {
            AnyPlant::Kinematic(p) => AnyPlant::Kinematic(p.clone()),
            AnyPlant::Twin(p) => AnyPlant::Twin(p.clone()),
            AnyPlant::KinematicFirmware(p) => AnyPlant::KinematicFirmware(p.clone()),
            AnyPlant::TwinFirmware(p) => AnyPlant::TwinFirmware(p.clone()),
            AnyPlant::Member(p) => AnyPlant::Member(p.clone()),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        match (self, source) {
            (AnyPlant::Twin(a), AnyPlant::Twin(b)) => a.as_mut().clone_from(b),
            (a, b) => *a = b.clone(),
        }
    }
}

impl AnyPlant {
    /// The plant `kind` names, at the scenario's initial pose and at rest:
    /// the one way to build a plant for a scenario. A robot with a
    /// `[firmware]` gets its plant behind it.
    pub fn new(scenario: &Scenario, kind: PlantKind) -> Result<Self, SimError> {
        let dt = scenario.clock().dt();
        let unicycle = || Unicycle::new(scenario.initial_pose, dt);
        let twin = || Self::twin(scenario).map_err(|e| SimError::Setup(format!("{e:#}")));
        let at_rest = [0.0, 0.0];
        Ok(match (kind, FirmwareModel::of(&scenario.robot)) {
            (PlantKind::Kinematic, None) => AnyPlant::Kinematic(unicycle()),
            (PlantKind::Twin, None) => AnyPlant::Twin(Box::new(twin()?)),
            (PlantKind::Kinematic, Some(f)) => {
                AnyPlant::KinematicFirmware(FirmwareDrive::new(unicycle(), f, dt, at_rest))
            }
            (PlantKind::Twin, Some(f)) => {
                AnyPlant::TwinFirmware(Box::new(FirmwareDrive::new(twin()?, f, dt, at_rest)))
            }
        })
    }

    /// The twin of a scenario: its robot in its world, the odometry with the
    /// asset's nominal geometry, P at the initial pose, at rest. (Here, above
    /// both the plant and the scenario, so that neither imports the other.)
    fn twin(sc: &Scenario) -> anyhow::Result<crate::sim::plant::twin::Twin> {
        use crate::sim::plant::twin::{Twin, TwinStart};
        Twin::from_model(
            std::sync::Arc::new(Self::twin_model(sc)?),
            TwinStart::AtRest(sc.initial_pose),
        )
    }

    /// The twin model of a scenario: its robot in its world, the odometry
    /// with the asset's nominal geometry.
    pub fn twin_model(sc: &Scenario) -> anyhow::Result<crate::sim::plant::twin::TwinModel> {
        use crate::sim::plant::twin::{CompileOptions, TwinModel};
        let opts = CompileOptions {
            odometry_geometry: Some(sc.nominal_geometry.clone()),
        };
        TwinModel::compile(&sc.robot, &sc.env, &opts)
    }

    /// The plant as the loop drives it.
    pub fn as_plant(&self) -> &dyn Plant {
        match self {
            AnyPlant::Kinematic(p) => p,
            AnyPlant::Twin(p) => p.as_ref(),
            AnyPlant::KinematicFirmware(p) => p,
            AnyPlant::TwinFirmware(p) => p.as_ref(),
            AnyPlant::Member(p) => p.as_ref(),
        }
    }

    /// The plant as the loop drives it, mutably.
    pub fn as_plant_mut(&mut self) -> &mut dyn Plant {
        match self {
            AnyPlant::Kinematic(p) => p,
            AnyPlant::Twin(p) => p.as_mut(),
            AnyPlant::KinematicFirmware(p) => p,
            AnyPlant::TwinFirmware(p) => p.as_mut(),
            AnyPlant::Member(p) => p.as_mut(),
        }
    }

    /// The name the start event gives the plant in the sampled loop.
    pub fn name(&self) -> &'static str {
        match self {
            AnyPlant::Kinematic(_) | AnyPlant::KinematicFirmware(_) => "kinematic (sampled)",
            AnyPlant::Twin(_) | AnyPlant::TwinFirmware(_) | AnyPlant::Member(_) => "dynamic",
        }
    }
}

fn check_finite(t: f64, out: &LawOutput, st: ControllerState) -> Result<(), SimError> {
    match controller::non_finite(out, st) {
        Some(what) => Err(non_finite_output(t, what)),
        None => Ok(()),
    }
}

/// The run's error for a controller's non-finite `what` (`v`, `θ`, …) at `t`.
fn non_finite_output(t: f64, what: &str) -> SimError {
    SimError::NonFinite {
        t,
        what: format!("controller output {what}"),
    }
}

/// The first event of a run; `note` goes before the plant's name (e.g. `open loop ([commands]) `).
fn start_event(obs: &mut dyn Observer, scenario: &Scenario, note: &str, plant: &str) {
    obs.event(&Event::note(
        0,
        EventKind::Start,
        format!(
            "start: scenario {} {note}on the {plant} plant, {} s",
            scenario.name, scenario.duration
        ),
    ));
}

/// The continuous kinematic loop: RK4 over (x, y, ψ) and the law's states
/// (θ, ω_s), one row per step.
pub fn run_continuous(
    scenario: &Scenario,
    clock: Clock,
    opts: RunOptions<'_>,
    obs: &mut dyn Observer,
) -> Result<RunEnd, SimError> {
    let path = scenario.path.as_ref();
    let law = scenario.build_law();
    let dt = clock.dt();
    let eval = |t: f64, y: &[f64; 5]| {
        let (v_d, v_d_dot) = scenario.speed.at(t);
        law.evaluate(
            path,
            ControllerState {
                theta: y[3],
                omega_s: y[4],
            },
            Pose::new(y[0], y[1], y[2]),
            v_d,
            v_d_dot,
        )
    };
    let rhs = |t: f64, y: &[f64; 5]| {
        let o = eval(t, y);
        let [dx, dy, dpsi] = unicycle_rhs(y[2], o.v, o.omega);
        [dx, dy, dpsi, o.theta_dot, o.omega_s_dot]
    };
    let p0 = scenario.initial_pose;
    let st0 = law.initial_state(path, p0, scenario.initial_state);
    let mut y = [p0.x, p0.y, p0.psi, st0.theta, st0.omega_s];
    let n = clock.steps_in(scenario.duration);
    obs.reserve(n as usize + 1);
    start_event(obs, scenario, "", "kinematic (continuous)");
    let mut warned = false;
    for k in 0..=n {
        let t_ns = clock.t_ns(k);
        let t = t_ns as f64 * 1e-9;
        let out = eval(t, &y);
        // The closest-point laws move θ to the point found (a no-op for the others).
        y[3] = out.theta;
        let st = ControllerState {
            theta: y[3],
            omega_s: y[4],
        };
        check_finite(t, &out, st)?;
        warn_on_onset(obs, t_ns, out.warning, &mut warned);
        let pose = Pose::new(y[0], y[1], crate::model::geometry::wrap_angle(y[2]));
        let (s, c) = y[2].sin_cos();
        obs.sample(&Sample {
            step: k,
            t_ns,
            pose,
            velocity: [out.v * c, out.v * s],
            measured: pose,
            odometry: None,
            control: controller::signals(&out),
            wheels: None,
        });
        if k == n {
            break;
        }
        if opts.stopped() {
            return Err(SimError::Interrupted { t });
        }
        let add = |a: &[f64; 5], b: &[f64; 5], h: f64| {
            std::array::from_fn::<f64, 5, _>(|i| a[i] + h * b[i])
        };
        // k1 is the row's own evaluation of the law.
        let [dx, dy, dpsi] = unicycle_rhs(y[2], out.v, out.omega);
        let k1 = [dx, dy, dpsi, out.theta_dot, out.omega_s_dot];
        let k2 = rhs(t + dt / 2.0, &add(&y, &k1, dt / 2.0));
        let k3 = rhs(t + dt / 2.0, &add(&y, &k2, dt / 2.0));
        let k4 = rhs(t + dt, &add(&y, &k3, dt));
        y = std::array::from_fn(|i| y[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    Ok(RunEnd::default())
}

/// A warning event when a law leaves its domain (once per episode).
fn warn_on_onset(obs: &mut dyn Observer, t_ns: i64, w: Option<LawWarning>, warned: &mut bool) {
    if let Some(w) = w
        && !*warned
    {
        obs.event(&Event::note(t_ns, EventKind::Warning, w.to_string()));
    }
    *warned = w.is_some();
}

/// What sends the plant its commands in the sampled loop: the closed-loop
/// [`Controller`], or an open-loop schedule (`crate::sim::open_loop`).
pub trait CommandSource {
    /// At an update at time `t` \[s\]: the command from the measured pose (its
    /// non-finite values are caught before), with the signals to record
    /// (`truth`, the plant's true pose, only for the record).
    fn update(&mut self, t: f64, measured: Pose, truth: Pose) -> Result<Update, SimError>;
    /// One physics step of `dt` between updates, the command held.
    fn hold(&mut self, _dt: f64) {}
    /// Words the start event puts before the plant's name.
    fn start_note(&self) -> &'static str {
        ""
    }
    /// Rows to reserve in the observer for a run of `steps` physics steps of `dt`.
    fn rows_hint(&self, _steps: u64, _dt: f64) -> Option<usize> {
        None
    }
}

/// A command source's output at one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    pub command: PlantCommand,
    pub control: ControlSignals,
    /// A law outside its domain (its onset becomes a warning event).
    pub warning: Option<LawWarning>,
}

/// What turns a [`Controller`]'s output into the plant's command and the
/// row's signals: eq. 39 with the scenario's `controller.wheel_radius` and
/// `…_separation` (r, B), and, for a controller that records no signals, the
/// errors against the closest point of the path, tracked from update to
/// update. Its one changing value, θ of that closest point, is state: clone
/// it with the loop for a snapshot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandShaper {
    /// The r and B of eq. 39.
    wheel_radius: f64,
    wheel_separation: f64,
    /// θ of the closest point of the path, tracked for the signals of a
    /// controller that records none, and how far past an open path it looks.
    closest: f64,
    reach: f64,
}

impl CommandShaper {
    /// The shaper at the scenario's start.
    pub fn new(scenario: &Scenario) -> Self {
        let path = scenario.path.as_ref();
        let p0 = scenario.initial_pose;
        let reach = (scenario.speed.max_abs() * scenario.duration).max(1.0);
        Self {
            wheel_radius: scenario.controller_wheel_radius,
            wheel_separation: scenario.controller_wheel_separation,
            closest: controller::closest::global(
                path,
                nalgebra::Vector2::new(p0.x, p0.y),
                scenario.initial_state.theta,
                reach,
            ),
            reach,
        }
    }

    /// The update a controller's output `out` at time `t` on the measured
    /// pose becomes; a non-finite command is an error naming the value.
    pub fn shape(
        &mut self,
        scenario: &Scenario,
        t: f64,
        measured: Pose,
        out: ControlOutput,
    ) -> Result<Update, SimError> {
        let (r, b) = (self.wheel_radius, self.wheel_separation);
        let (v, omega, wheel_speeds) = match out.command {
            Command::Twist { v, omega } => (v, omega, controller::wheel_speeds(v, omega, r, b)),
            // The unicycle the wheels make (eq. 39 inverted).
            Command::Wheels { left, right } => (
                r * (left + right) / 2.0,
                r * (right - left) / b,
                [left, right],
            ),
        };
        for (what, x) in [
            ("v", v),
            ("ω", omega),
            ("left wheel speed", wheel_speeds[0]),
            ("right wheel speed", wheel_speeds[1]),
        ] {
            if !x.is_finite() {
                return Err(non_finite_output(t, what));
            }
        }
        let control = match out.signals {
            Some(signals) => signals,
            None => {
                let path = scenario.path.as_ref();
                let (v_d, _) = scenario.speed.at(t);
                let p = nalgebra::Vector2::new(measured.x, measured.y);
                self.closest = controller::closest::track(path, p, self.closest, self.reach).0;
                controller::signals(&LawOutput::against_reference(
                    path,
                    self.closest,
                    measured,
                    v,
                    omega,
                    0.0,
                    f64::NAN,
                    f64::NAN,
                    v_d,
                    None,
                ))
            }
        };
        Ok(Update {
            command: crate::sim::plant::PlantCommand {
                v,
                omega,
                wheel_speeds,
            },
            control,
            warning: out.warning,
        })
    }
}

/// The input a controller sees at an update at time `t` on the measured pose.
pub fn control_input(scenario: &Scenario, t: f64, measured: Pose) -> ControlInput<'_> {
    let (v_d, v_d_dot) = scenario.speed.at(t);
    ControlInput {
        t,
        measured,
        path: scenario.path.as_ref(),
        v_d,
        v_d_dot,
    }
}

/// A controller's error as the run's.
pub fn control_error(t: f64, e: ControlError) -> SimError {
    match e {
        ControlError::NonFinite { what } => non_finite_output(t, &what),
        ControlError::Failed(message) => SimError::Controller { t, message },
    }
}

/// The closed loop's source: a [`Controller`] (a built-in law or one of the
/// user's), its commands shaped into the plant's.
struct ClosedLoop<'c, 'p> {
    ctrl: &'c mut dyn Controller,
    scenario: &'p Scenario,
    shaper: CommandShaper,
}

impl<'c, 'p> ClosedLoop<'c, 'p> {
    fn new(scenario: &'p Scenario, ctrl: &'c mut dyn Controller) -> Self {
        Self {
            ctrl,
            scenario,
            shaper: CommandShaper::new(scenario),
        }
    }
}

impl CommandSource for ClosedLoop<'_, '_> {
    fn update(&mut self, t: f64, measured: Pose, _truth: Pose) -> Result<Update, SimError> {
        let input = control_input(self.scenario, t, measured);
        let out = self.ctrl.update(&input).map_err(|e| control_error(t, e))?;
        self.shaper.shape(self.scenario, t, measured, out)
    }

    fn hold(&mut self, dt: f64) {
        self.ctrl.hold(dt);
    }
}

/// The sampled loop on any plant, closed by the scenario's controller at `control_hz`.
pub fn run_sampled(
    scenario: &Scenario,
    plant: &mut dyn Plant,
    plant_name: &str,
    control_hz: f64,
    opts: RunOptions<'_>,
    obs: &mut dyn Observer,
) -> Result<RunEnd, SimError> {
    let mut runner = scenario.law_runner();
    let mut source = ClosedLoop::new(scenario, &mut runner);
    run_driven(
        scenario,
        plant,
        plant_name,
        control_hz,
        &mut source,
        opts,
        obs,
    )
}

/// Run `scenario` on the plant `kind` names, closed by `controller` instead of the
/// scenario's own law: the sampled loop at `[controller] rate_hz`, with the
/// scenario's sensor (rate, latency, noise), path, v_d(t) and the r and B
/// of eq. 39. A controller that records no signals is measured against the
/// closest point of the path.
pub fn run_controller(
    scenario: &Scenario,
    kind: PlantKind,
    controller: &mut dyn Controller,
    opts: RunOptions<'_>,
    obs: &mut dyn Observer,
) -> Result<RunEnd, SimError> {
    if scenario.commands.is_some() {
        return Err(SimError::Setup(
            "an open-loop scenario ([commands]) has no place for a controller".into(),
        ));
    }
    let ControlRate::Hz(hz) = scenario.control_rate else {
        return Err(SimError::Setup(
            "a controller runs in the sampled loop: give [controller] rate_hz in Hz".into(),
        ));
    };
    let mut plant = AnyPlant::new(scenario, kind)?;
    let name = plant.name();
    let mut source = ClosedLoop::new(scenario, controller);
    run_driven(
        scenario,
        plant.as_plant_mut(),
        name,
        hz,
        &mut source,
        opts,
        obs,
    )
}

/// The sampled loop: `plant` stepped on the physics clock for the scenario's
/// duration, the pose sensor on its own rate, `source` updated at `rate_hz`
/// on the latest measured pose and its command held in between; one
/// [`Sample`] per update.
pub fn run_driven(
    scenario: &Scenario,
    plant: &mut dyn Plant,
    plant_name: &str,
    rate_hz: f64,
    source: &mut dyn CommandSource,
    opts: RunOptions<'_>,
    obs: &mut dyn Observer,
) -> Result<RunEnd, SimError> {
    let clock = scenario.clock();
    if let Some(rows) = source.rows_hint(clock.steps_in(scenario.duration), clock.dt()) {
        obs.reserve(rows);
    }
    let mut state = LoopState::start(
        scenario,
        rate_hz,
        opts.seed.unwrap_or(scenario.seed),
        opts.fault_at,
    )?;
    start_event(obs, scenario, source.start_note(), plant_name);
    state.measure(plant)?;
    loop {
        if state.at_update() {
            let (t, measured) = state.update_point()?;
            let u = source.update(t, measured, plant.pose())?;
            state.apply(plant, &u, obs);
        }
        let mut hold = |dt| source.hold(dt);
        if !state.advance(plant, &mut hold, opts.stop, obs)? {
            break;
        }
    }
    Ok(RunEnd {
        dynamic: plant.dynamic_summary(),
    })
}

/// Where the sampled loop stands: the physics step, the sensor and its
/// latest measurement, the controller's clock and the rows so far. Together
/// with the plant's own state this is the whole state of a run; the scenario
/// is its immutable model. `Clone` is a snapshot: the same state, stepped
/// with the same commands, has the same future bit for bit.
#[derive(Debug, Clone)]
pub struct LoopState {
    clock: Clock,
    ticker: Ticker,
    sensor: PoseSensor,
    /// The physics step the loop stands at, and the last one of the run.
    k: u64,
    n: u64,
    measured: Pose,
    /// A law's domain warning is on (its onset is an event).
    warned: bool,
    /// Rows emitted.
    row: u64,
    /// Test hook: from this time on the measured pose is NaN.
    fault_at: Option<f64>,
}

impl LoopState {
    /// The loop at step 0 of `scenario`, the sensor seeded with `seed`, the
    /// controller at `rate_hz`. Call [`LoopState::measure`] with the plant at
    /// its initial pose before the first update.
    pub fn start(
        scenario: &Scenario,
        rate_hz: f64,
        seed: u64,
        fault_at: Option<f64>,
    ) -> Result<Self, SimError> {
        let clock = scenario.clock();
        let ticker = Ticker::new(clock, rate_hz).map_err(SimError::Setup)?;
        let sensor = PoseSensor::new(&scenario.sensor, clock, seed).map_err(SimError::Setup)?;
        Ok(Self {
            clock,
            ticker,
            sensor,
            k: 0,
            n: clock.steps_in(scenario.duration),
            measured: scenario.initial_pose,
            warned: false,
            row: 0,
            fault_at,
        })
    }

    /// Time of the step the loop stands at \[s\].
    pub fn t(&self) -> f64 {
        self.clock.t_ns(self.k) as f64 * 1e-9
    }

    /// The physics step the loop stands at.
    pub fn step_index(&self) -> u64 {
        self.k
    }

    /// The last physics step of the run (the scenario's duration).
    pub fn last_step(&self) -> u64 {
        self.n
    }

    /// The latest measured pose.
    pub fn measured(&self) -> Pose {
        self.measured
    }

    /// Rows emitted so far.
    pub fn rows(&self) -> u64 {
        self.row
    }

    /// The run has reached its last step.
    pub fn finished(&self) -> bool {
        self.k >= self.n
    }

    /// The controller updates at the step the loop stands at.
    pub fn at_update(&self) -> bool {
        self.ticker.fires(self.k)
    }

    /// The time and measured pose of this update; a non-finite measurement
    /// stops the run.
    pub fn update_point(&self) -> Result<(f64, Pose), SimError> {
        let t = self.t();
        if !self.measured.is_finite() {
            return Err(SimError::NonFinite {
                t,
                what: "measured pose".into(),
            });
        }
        Ok((t, self.measured))
    }

    /// Send the update's command to the plant and emit its row (and the
    /// onset of a law's domain warning).
    pub fn apply(&mut self, plant: &mut dyn Plant, u: &Update, obs: &mut dyn Observer) {
        let t_ns = self.clock.t_ns(self.k);
        warn_on_onset(obs, t_ns, u.warning, &mut self.warned);
        plant.set_command(&u.command);
        obs.sample(&Sample {
            step: self.row,
            t_ns,
            pose: plant.pose(),
            velocity: plant.velocity(),
            measured: self.measured,
            odometry: plant.odometry(),
            control: u.control,
            wheels: plant.wheels(),
        });
        self.row += 1;
    }

    /// Step the plant, the command held (`hold` sees each physics step's dt),
    /// up to the next controller update; `false` once the run's last step is
    /// reached (the plant then stands there, its events drained). `stop`
    /// ends the run with [`SimError::Interrupted`].
    pub fn advance(
        &mut self,
        plant: &mut dyn Plant,
        hold: &mut dyn FnMut(f64),
        stop: Option<&AtomicBool>,
        obs: &mut dyn Observer,
    ) -> Result<bool, SimError> {
        // Bounded: k rises by one per pass and the run ends at n.
        loop {
            if !self.begin_step(plant, hold, stop, obs)? {
                return Ok(false);
            }
            plant.step();
            if self.end_step(plant)? {
                return Ok(true);
            }
        }
    }

    /// Before a physics step: the plant's events out, then `false` if the
    /// run's last step is reached, else the command held over the step
    /// (`hold` sees its dt). `stop` ends the run with
    /// [`SimError::Interrupted`]. [`LoopState::advance`] is
    /// `begin_step`, the plant's step, [`LoopState::end_step`]; a fleet in one
    /// world calls the two around the world's step.
    pub fn begin_step(
        &mut self,
        plant: &mut dyn Plant,
        hold: &mut dyn FnMut(f64),
        stop: Option<&AtomicBool>,
        obs: &mut dyn Observer,
    ) -> Result<bool, SimError> {
        for e in plant.drain_events() {
            obs.event(&e);
        }
        if self.k >= self.n {
            return Ok(false);
        }
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(SimError::Interrupted { t: self.t() });
        }
        hold(self.clock.dt());
        Ok(true)
    }

    /// After the plant's physics step: the loop one step on, the pose
    /// measured; `true` if the controller updates at the new step.
    pub fn end_step(&mut self, plant: &dyn Plant) -> Result<bool, SimError> {
        self.k += 1;
        self.measure(plant)?;
        Ok(self.ticker.fires(self.k))
    }

    /// The plant's true pose at this step, checked, to the sensor.
    pub fn measure(&mut self, plant: &dyn Plant) -> Result<(), SimError> {
        let truth = plant.pose();
        let t = self.t();
        if !truth.is_finite() {
            return Err(SimError::NonFinite {
                t,
                what: "plant pose".into(),
            });
        }
        if let Some(m) = self.sensor.on_step(self.k, truth) {
            self.measured = m;
            if self.fault_at.is_some_and(|f| t >= f) {
                self.measured.x = f64::NAN;
            }
        }
        Ok(())
    }
}
