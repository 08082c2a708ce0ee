//! The rapier2d physics twin of a (2,0) robot (the Garcia, or any robot asset).
//!
//! The chassis is one dynamic rapier body seen from above (gravity zero in
//! rapier; the wheel normal loads come from m g and the centre of mass). Each
//! physics step:
//!
//! 1. the wheel-speed loop fires at its own rate ([`Ticker`]): it reads the
//!    encoders, updates the odometry and sets the motor voltages (held);
//! 2. each motor's free spin step (implicit in the back-EMF) picks the piece
//!    of its torque graph, τ_m = τ₀ − s ω, at the held voltage;
//! 3. the caster's rolling resistance acts at its contact point;
//! 4. the wheel contacts are solved at velocity level, both wheels together
//!    and exactly (`coulomb`), each wheel coupled to its motor: it enters
//!    the solve with the inertia J + Δt (s + b), so that its end speed ω′
//!    solves J (ω′ − ω) = Δt (τ₀ − (s + b) ω′) − r P_t with the contact's
//!    impulse P_t (back-EMF at the coupled wheel's speed, not at the speed of
//!    the wheel spun alone); a gripping wheel's slip vanishes with its
//!    impulse within the friction circle μ N Δt; a sliding wheel's impulse
//!    lies on the circle against its post-impulse slip (Coulomb's maximal
//!    dissipation). [`ContactKind::SlipTyre`] instead makes the force grow
//!    linearly with the post-impulse slip up to μ N, then slide the same way;
//! 5. the impulses are applied to the rapier body (their sum at the centre of
//!    mass with `apply_impulse`, their moment with `apply_torque_impulse`: the
//!    velocity changes at once), and rapier integrates that velocity and
//!    resolves chassis–arena contacts.
//!
//! The chassis pose and velocity are never set from the commands: only
//! rapier's integration of the impulses moves it.

mod contact;
mod coulomb;
mod energy;
mod loads;
mod member;
mod motor;
mod steady;
mod wheel_loop;
mod world;

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use rapier2d_f64::math::{Pose as RapierPose, Vector};
use rapier2d_f64::prelude::{IntegrationParameters, RigidBody};
use serde::Deserialize;

use self::motor::{SpinUpdate, TorqueBranch};
pub use loads::{LoadModel, NormalLoads, normal_loads};
pub use member::TwinMember;
pub use motor::DcMotor;
pub use world::{Chassis, RapierWorld, TwinStepper, WorldTemplate};

use self::contact::{
    BodyVel, ContactSolution, FrictionLaw, WheelContact, caster_force, solve_wheels,
};
use self::energy::{EnergyLedger, impulse_work};
use self::steady::SteadyMotion;
use self::wheel_loop::{Encoder, Odometry, SpeedPi};
use self::world::CHASSIS_TAG;
use crate::error::Checker;
use crate::model::arena::Arena;
use crate::model::clock::{Clock, Ticker};
use crate::model::geometry::Pose;
use crate::model::robot::{Geometry, Robot};
use crate::sim::plant::{DynamicSummary, Plant, PlantCommand};
use crate::sim::trace::{Collision, Contact, Event, EventDetail, WheelSignals};

/// The choice of wheel–floor contact law (the scenario key
/// `physics.contact_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactKind {
    /// Velocity-level rigid Coulomb contact: no slip within the friction
    /// circle, maximal dissipation on it (default).
    #[default]
    Constraint,
    /// A smooth slip-based tyre model: force linear in the slip velocity up to
    /// μ N, reached at a slip of 5 cm/s, then Coulomb sliding (against the slip).
    SlipTyre,
}

/// The world the twin lives in: everything that is not the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinEnv {
    /// Physics step \[s\] (rapier's `dt`), default 1 ms.
    pub physics_dt: f64,
    /// Wheel–floor friction coefficient μ.
    pub friction: f64,
    /// Gravity, acting out of the plane [m/s²].
    pub gravity: f64,
    pub contact_model: ContactKind,
    pub arena: Arena,
}

impl Default for TwinEnv {
    /// 1 ms steps, μ = 0.8 (rubber on a lab floor, the scenario default),
    /// g = 9.81, no obstacles.
    fn default() -> Self {
        Self {
            physics_dt: crate::model::registry::defaults::PHYSICS_DT,
            friction: crate::model::registry::defaults::FRICTION,
            gravity: crate::model::registry::defaults::GRAVITY,
            contact_model: ContactKind::Constraint,
            arena: Arena::default(),
        }
    }
}

/// A wheel's motor stage in a step: coupled to its contact on a branch of
/// the torque graph, or stopped by the motor alone (its update).
#[derive(Debug, Clone, Copy)]
enum SpinStage {
    Coupled(TorqueBranch),
    Stopped(SpinUpdate),
}

pub use self::coulomb::MAX_ITERATIONS as MAX_CONTACT_ITERATIONS;
/// Caster rolling resistance fades linearly below this contact speed [m/s].
const CASTER_V_EPS: f64 = 5e-3;
/// Slip velocity at which the slip-tyre force reaches μ N [m/s].
const TYRE_SLIP_SATURATION: f64 = 0.05;
/// A chassis–arena contact point closer than this counts as touching [m]
/// (rapier also reports speculative contacts up to its prediction distance).
const TOUCH_DISTANCE: f64 = 5e-4;
/// A contact must be broken this long before a new touch is a new collision [s].
const CONTACT_RELEASE_S: f64 = 0.05;
/// A wheel must grip this long before a new slide is a new slip onset [s].
const SLIP_RELEASE_S: f64 = 0.1;

/// The compiled model of a twin (MuJoCo's mjModel, Drake's System): every
/// constant of the robot and its world, validated once and never changed by a
/// run. Compile one with [`TwinModel::compile`], then start any number of
/// [`TwinState`]s on it ([`TwinState::new`]) and advance them with a
/// [`TwinStepper`] ([`TwinStepper::step`], the one way a twin moves).
/// `Send + Sync`: threads share one model (e.g. in an `Arc`).
///
/// ```
/// use garcia_twin::model::{geometry::Pose, robot::Robot};
/// use garcia_twin::sim::plant::PlantCommand;
/// use garcia_twin::sim::plant::twin::{
///     CompileOptions, TwinEnv, TwinModel, TwinStart, TwinState, TwinStepper,
/// };
///
/// let model = TwinModel::compile(&Robot::garcia(), &TwinEnv::default(), &CompileOptions::default())?;
/// let mut state = TwinState::new(&model, TwinStart::AtRest(Pose::default()))?;
/// // rapier's working memory, kept by whoever steps: here one for both states.
/// let mut stepper = TwinStepper::for_model(&model);
/// let cmd = PlantCommand { wheel_speeds: [8.0, 9.0], ..PlantCommand::default() };
/// state.set_command(&model, &cmd);
/// for _ in 0..500 {
///     stepper.step(&model, &mut state);
/// }
/// // A clone is a snapshot: the same state, the same future, bit for bit.
/// let mut snapshot = state.clone();
/// for _ in 0..500 {
///     stepper.step(&model, &mut state);
///     stepper.step(&model, &mut snapshot);
/// }
/// assert_eq!(snapshot.pose(), state.pose());
/// assert!(state.pose().x > 0.1);
/// # Ok::<(), anyhow::Error>(())
/// ```
pub struct TwinModel {
    clock: Clock,
    loop_ticker: Ticker,
    dt: f64,
    /// `[left, right]` true wheel radii [m].
    radii: [f64; 2],
    separation: f64,
    spin_inertia: f64,
    /// `[left, right]` set-point limits [rad/s].
    max_wheel_speed: [f64; 2],
    /// Rapier's inverse mass and yaw inertia of the chassis (what its impulses use).
    inv_mass: f64,
    inv_inertia: f64,
    /// Centre of mass in the body frame [m].
    com: [f64; 2],
    caster_x: f64,
    /// Caster rolling-resistance coefficient (force = c N_caster).
    caster_coefficient: f64,
    motor: DcMotor,
    load_model: LoadModel,
    friction: f64,
    contact_model: ContactKind,
    encoder: Encoder,
    /// The speed loops' gains.
    pi: SpeedPi,
    /// The wheel radii and separation the odometry integrates with (the
    /// robot's believed geometry; the true one unless compiled otherwise).
    odometry: Odometry,
    /// Steps a slide or a lift must be over before a new one is a new event.
    release_steps: u64,
    /// Steps a contact must be broken before a new touch is a new collision.
    contact_release_steps: u64,
    /// Obstacles in the arena.
    obstacles: usize,
    world: WorldTemplate,
}

// A model is shared between threads: it must stay `Send + Sync`.
const _: fn() = || {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<TwinModel>();
};

impl std::fmt::Debug for TwinModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TwinModel")
            .field("dt", &self.dt)
            .field("radii", &self.radii)
            .field("separation", &self.separation)
            .field("friction", &self.friction)
            .field("contact_model", &self.contact_model)
            .field("obstacles", &self.obstacles)
            .finish_non_exhaustive()
    }
}

/// What [`TwinModel::compile`] may be told besides the robot and its world.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CompileOptions {
    /// Let the odometry integrate the encoders with the wheel radii and the
    /// separation of this geometry (the robot's nominal one, e.g. the asset
    /// before a scenario's `[robot]` overrides) instead of the true ones. The
    /// contacts keep the true radii. `None`: the true geometry.
    pub odometry_geometry: Option<Geometry>,
}

impl TwinModel {
    /// Compile `robot` in `env`: validate both, derive the motor, the loads,
    /// the speed loop and the rapier world's recipe, once.
    pub fn compile(robot: &Robot, env: &TwinEnv, opts: &CompileOptions) -> Result<TwinModel> {
        robot.validate()?;
        let clock = Clock::from_seconds(env.physics_dt)
            .map_err(|e| anyhow::anyhow!("twin `physics_dt`: {e}"))?;
        // What the physics needs, not the registry's range: a scenario is held
        // to the registry when it compiles, and a twin built in code (a test
        // idealising the robot) may go past it.
        if !(env.friction.is_finite() && env.friction >= 0.0) {
            bail!(
                "twin `friction`: μ must be a finite number >= 0, got {}",
                env.friction
            );
        }
        if !(env.gravity.is_finite() && env.gravity > 0.0) {
            bail!(
                "twin `gravity`: must be a finite number > 0, got {}",
                env.gravity
            );
        }
        let loop_ticker = Ticker::new(clock, robot.wheel_speed_loop.rate_hz)
            .map_err(|e| anyhow::anyhow!("`wheel_speed_loop.rate_hz`: {e}"))?;
        env.arena
            .validate(&Checker::new(Path::new("<twin arena>")))
            .context("twin arena")?;
        let load_model = LoadModel::from_robot(robot, env.gravity)?;
        let world = WorldTemplate::new(robot, env)?;
        // Rapier's own inverse mass and inertia (pose-independent in the
        // plane), read off a world laid out once.
        let (inv_mass, inv_inertia) = {
            let (rw, _) = world.build(Pose::default())?;
            let mp = rw.bodies[rw.chassis[0].body].mass_properties();
            (mp.effective_inv_mass.x, mp.effective_world_inv_inertia)
        };
        let motor = DcMotor::from_robot(robot);
        let pi = SpeedPi::from_robot(robot, &motor);
        let (r, b) = match &opts.odometry_geometry {
            None => (robot.wheel_radii(), robot.geometry.wheel_separation),
            Some(believed) => {
                let c = Checker::new(Path::new("<odometry geometry>"));
                let radii = believed.wheel_radii();
                for (k, r) in ["wheel_radius_left", "wheel_radius_right"]
                    .iter()
                    .zip(radii)
                {
                    c.positive(k, r)?;
                }
                c.positive("wheel_separation", believed.wheel_separation)?;
                (radii, believed.wheel_separation)
            }
        };
        Ok(TwinModel {
            clock,
            loop_ticker,
            dt: clock.dt(),
            radii: robot.wheel_radii(),
            separation: robot.geometry.wheel_separation,
            spin_inertia: robot.wheel_spin_inertia(),
            max_wheel_speed: robot.max_wheel_angular_speeds(),
            inv_mass,
            inv_inertia,
            com: [robot.inertia.com_x, robot.inertia.com_y],
            caster_x: robot.wheels.caster_x,
            caster_coefficient: robot.wheels.caster_rolling_resistance,
            motor,
            load_model,
            friction: env.friction,
            contact_model: env.contact_model,
            encoder: Encoder::from_robot(robot),
            pi,
            odometry: Odometry { r, b },
            release_steps: clock.steps_in(SLIP_RELEASE_S).max(1),
            contact_release_steps: clock.steps_in(CONTACT_RELEASE_S).max(1),
            obstacles: env.arena.obstacles.len(),
            world,
        })
    }

    /// The physics clock (rapier's `dt`).
    pub fn clock(&self) -> Clock {
        self.clock
    }

    /// The static normal loads of the wheels and the caster \[N\].
    pub fn static_loads(&self) -> NormalLoads {
        self.load_model.static_loads()
    }

    /// The recipe of the rapier world (its integration parameters: what a
    /// bare rapier step of the same world needs).
    pub fn world(&self) -> &WorldTemplate {
        &self.world
    }
}

/// How a [`TwinState`] starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TwinStart {
    /// P at `pose`, at rest, the motors off and the loops empty.
    AtRest(Pose),
    /// P at `pose`, already moving: the chassis with forward speed `v` [m/s]
    /// and yaw rate `omega` [rad/s] (body frame), each wheel spinning at its
    /// rolling speed (v ∓ ω B/2)/r_i, and the encoders as if they had turned at
    /// those speeds for one loop period before t = 0 (so the first loop update
    /// measures the speed instead of a step from rest). An initial condition,
    /// as for a restart from a measured state.
    ///
    /// The motors start where they hold that motion: each wheel's speed loop
    /// holds the voltage that drives its wheel, at its rolling speed, with the
    /// force the wheel must push with (the caster's rolling resistance and the
    /// steady turn's inertial load, shared by the statics of `steady`) plus
    /// the back-EMF and the viscous drag ([`DcMotor::holding_voltage`]); its
    /// integrator is filled to match. A loop asked for the rolling speeds then
    /// keeps the motion without the transient of integrators that start empty.
    Moving { pose: Pose, v: f64, omega: f64 },
}

/// Everything of a twin that changes while it runs (MuJoCo's mjData, Drake's
/// Context), pure data: its rapier world ([`RapierWorld`]) and its robot's
/// state ([`TwinRobot`], which it dereferences to for the robot's
/// accessors). No constant (those are the [`TwinModel`]'s) and no workspace
/// (that is the [`TwinStepper`]'s). A clone is a snapshot: the same state on
/// the same model has the same future, bit for bit, whichever stepper steps it.
#[derive(Clone)]
pub struct TwinState {
    rw: RapierWorld,
    robot: TwinRobot,
}

impl std::ops::Deref for TwinState {
    type Target = TwinRobot;
    fn deref(&self) -> &TwinRobot {
        &self.robot
    }
}

impl std::ops::DerefMut for TwinState {
    fn deref_mut(&mut self) -> &mut TwinRobot {
        &mut self.robot
    }
}

/// What a robot's accessors read of its chassis body, as rapier left it
/// after the last step (so that a robot in a shared world answers without
/// the world).
#[derive(Debug, Clone, Copy)]
struct ChassisNow {
    position: RapierPose,
    linvel: Vector,
    angvel: f64,
    /// Velocity of P, world frame.
    velocity_p: Vector,
}

impl ChassisNow {
    fn of(rb: &RigidBody) -> Self {
        ChassisNow {
            position: *rb.position(),
            linvel: rb.linvel(),
            angvel: rb.angvel(),
            velocity_p: rb.velocity_at_point(rb.position().translation),
        }
    }
}

/// One robot's state in a rapier world (alone in its own, [`TwinState`], or
/// one of a fleet's in a shared one), pure data: its chassis' handles, the
/// wheel spins, the speed loops' integrators, the odometry's pose, the event
/// trackers, the events not yet drained and the run statistics. Stepped with
/// its world by [`TwinStepper::step_robots`].
#[derive(Clone)]
pub struct TwinRobot {
    chassis: Chassis,
    body: ChassisNow,
    /// The centre of mass' velocity before this step's forces, and which
    /// wheels slide (from the forces to the books, across rapier's step).
    pending: (Vector, [bool; 2]),
    /// Physics steps taken.
    k: u64,
    /// The next step on which the wheel-speed loop fires (step 0 always does).
    next_loop_step: u64,
    /// The loads of the last step, and which contacts were lifted.
    loads: NormalLoads,
    lifted: [bool; 3],
    /// Acceleration of the centre of mass over the last step, world frame [m/s²].
    accel: Vector,
    // Wheel state, [left, right].
    /// The speed loops' integrators ∫e dt [rad].
    integral: [f64; 2],
    omega: [f64; 2],
    angle: [f64; 2],
    set: [f64; 2],
    voltage: [f64; 2],
    torque: [f64; 2],
    slip: [[f64; 2]; 2],
    last_contact_iterations: u32,
    max_contact_iterations: u32,
    /// Steps whose contact solve used all [`MAX_CONTACT_ITERATIONS`] (must stay 0).
    contact_cap_hits: u64,
    // Encoder memory of the last loop update.
    last_read: [f64; 2],
    last_loop_step: Option<u64>,
    /// The encoders' dead-reckoning estimate of P.
    odometry: Pose,
    ledger: EnergyLedger,
    /// Kinetic energy at the start [J].
    initial_kinetic: f64,
    // Event state.
    motor_saturated: bool,
    /// Per contact `[left, right, caster]`: in a lift episode, and steps loaded since.
    lift_episode: [bool; 3],
    loaded_steps: [u64; 3],
    sliding: [bool; 2],
    gripping_steps: [u64; 2],
    /// Per obstacle: in a contact episode, and steps since it was last touched.
    touching: Vec<bool>,
    apart_steps: Vec<u64>,
    events: Vec<Event>,
    collisions: Vec<Collision>,
    // Run statistics.
    loop_updates: u64,
    loop_saturated: u64,
    slip_steps: u64,
    max_lateral_slip: f64,
    min_wheel_load: f64,
}

// A state moves to the thread that runs it.
const _: fn() = || {
    fn send<T: Send + Clone>() {}
    send::<TwinState>();
    send::<TwinRobot>();
};

/// The robots of one rapier world, each with its model, as
/// [`TwinStepper::step_robots`] steps them: a lone twin's one, or a fleet's.
pub trait WorldRobots {
    /// How many robots.
    fn count(&self) -> usize;
    /// Robot `i`'s model and state.
    fn robot(&mut self, i: usize) -> (&TwinModel, &mut TwinRobot);
}

impl WorldRobots for (&TwinModel, &mut TwinRobot) {
    fn count(&self) -> usize {
        1
    }
    fn robot(&mut self, _: usize) -> (&TwinModel, &mut TwinRobot) {
        (self.0, &mut *self.1)
    }
}

impl std::fmt::Debug for TwinState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.robot.fmt(f)
    }
}

impl std::fmt::Debug for TwinRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TwinRobot")
            .field("step", &self.k)
            .field("pose", &self.pose())
            .field("omega", &self.omega)
            .finish_non_exhaustive()
    }
}

impl TwinStepper {
    /// A stepper for the states of `model` (and of any other twin model:
    /// rapier's workspace depends on no world), its pipeline primed.
    pub fn for_model(model: &TwinModel) -> TwinStepper {
        TwinStepper::new(model.world.params())
    }

    /// Advance `state` by one physics step of `model` (the command it holds:
    /// [`TwinState::set_command`]): the one way a twin moves. The twin's
    /// forces first (loop, loads, spins, caster, wheel contacts), then rapier
    /// integrates them and resolves the arena's contacts, then the step's
    /// books (acceleration, wheel angles, collisions, slips).
    pub fn step(&mut self, model: &TwinModel, state: &mut TwinState) {
        let params = model.world.params();
        self.step_robots(params, &mut state.rw, &mut (model, &mut state.robot));
    }

    /// Advance every robot of the world `rw` by one physics step of
    /// `params`, together: each robot's forces first, on its own chassis
    /// (loop, loads, spins, caster, wheel contacts), then one rapier step
    /// integrates them all and resolves every contact (chassis against
    /// chassis and against the arena), then each robot's books. The one
    /// stepping path, of a lone twin ([`TwinStepper::step`]) and of a fleet.
    pub fn step_robots(
        &mut self,
        params: &IntegrationParameters,
        rw: &mut RapierWorld,
        robots: &mut impl WorldRobots,
    ) {
        for i in 0..robots.count() {
            let (m, r) = robots.robot(i);
            r.apply_forces(m, rw);
        }
        self.step_world(params, rw);
        for i in 0..robots.count() {
            let (m, r) = robots.robot(i);
            r.after_rapier(m, rw);
        }
    }
}

impl TwinState {
    /// A state of `model` started as `start` says (a reset: its future is
    /// that of every other new state so started, bit for bit). The stepper
    /// that laid its world out is dropped; [`TwinState::with_stepper`] keeps it.
    pub fn new(model: &TwinModel, start: TwinStart) -> Result<TwinState> {
        Ok(Self::with_stepper(model, start)?.0)
    }

    /// A state of `model` started as `start` says, and the stepper that laid
    /// its world out (primed by that layout: a new twin primes one pipeline,
    /// not two).
    pub fn with_stepper(model: &TwinModel, start: TwinStart) -> Result<(TwinState, TwinStepper)> {
        let (TwinStart::AtRest(pose) | TwinStart::Moving { pose, .. }) = start;
        let (mut rw, stepper) = model.world.build(pose)?;
        let chassis = rw.chassis[0];
        let robot = TwinRobot::start(model, &mut rw, chassis, start)?;
        Ok((TwinState { rw, robot }, stepper))
    }
}

impl TwinRobot {
    /// Robot `chassis` of the world `rw` (laid out by a [`WorldTemplate`]
    /// with P at `initial`), started as `start` says: at rest, or moving
    /// (its chassis' velocity set in `rw`, an initial condition).
    pub fn start(
        m: &TwinModel,
        rw: &mut RapierWorld,
        chassis: Chassis,
        start: TwinStart,
    ) -> Result<TwinRobot> {
        match start {
            TwinStart::AtRest(pose) => Ok(Self::at_rest(m, rw, chassis, pose)),
            TwinStart::Moving { pose, v, omega } => {
                if !(v.is_finite() && omega.is_finite()) {
                    bail!("initial velocity must be finite, got v = {v} m/s, ω = {omega} rad/s");
                }
                let mut r = Self::at_rest(m, rw, chassis, pose);
                r.start_moving(m, rw, v, omega);
                Ok(r)
            }
        }
    }

    fn at_rest(m: &TwinModel, rw: &RapierWorld, chassis: Chassis, initial: Pose) -> TwinRobot {
        let loads = m.load_model.static_loads();
        let n = m.obstacles;
        TwinRobot {
            chassis,
            body: ChassisNow::of(&rw.bodies[chassis.body]),
            pending: (Vector::ZERO, [false; 2]),
            k: 0,
            next_loop_step: 0,
            loads,
            lifted: [false; 3],
            accel: Vector::ZERO,
            integral: [0.0; 2],
            omega: [0.0; 2],
            angle: [0.0; 2],
            set: [0.0; 2],
            voltage: [0.0; 2],
            torque: [0.0; 2],
            slip: [[0.0; 2]; 2],
            last_contact_iterations: 0,
            max_contact_iterations: 0,
            contact_cap_hits: 0,
            last_read: [0.0; 2],
            last_loop_step: None,
            odometry: initial,
            ledger: EnergyLedger::default(),
            initial_kinetic: 0.0,
            motor_saturated: false,
            lift_episode: [false; 3],
            loaded_steps: [0; 3],
            sliding: [false; 2],
            gripping_steps: [0; 2],
            touching: vec![false; n],
            apart_steps: vec![0; n],
            events: Vec::new(),
            collisions: Vec::new(),
            loop_updates: 0,
            loop_saturated: 0,
            slip_steps: 0,
            max_lateral_slip: 0.0,
            min_wheel_load: loads.wheel[0].min(loads.wheel[1]),
        }
    }

    /// The chassis, wheels, encoders and loops of [`TwinStart::Moving`].
    fn start_moving(&mut self, m: &TwinModel, rw: &mut RapierWorld, v: f64, omega: f64) {
        let rb = &mut rw.bodies[self.chassis.body];
        let pos = *rb.position();
        let heading = pos.rotation.transform_vector(Vector::X);
        // v_com = v_P + ω × (com − P).
        let linvel = heading * v + (rb.center_of_mass() - pos.translation).perp() * omega;
        rb.set_linvel(linvel, true);
        rb.set_angvel(omega, true);
        self.body = ChassisNow::of(rb);
        // Steady motion: the centre of mass accelerates centripetally, ω × v.
        self.accel = linvel.perp() * omega;
        let half = 0.5 * m.separation;
        let period = m.loop_ticker.period();
        for (i, side) in [-1.0, 1.0].into_iter().enumerate() {
            self.omega[i] = (v + side * omega * half) / m.radii[i];
            self.last_read[i] = m.encoder.read(self.angle[i] - self.omega[i] * period);
        }
        (self.loads, self.lifted) = m.load_model.loads(self.body_accel());
        self.min_wheel_load = self.loads.wheel[0].min(self.loads.wheel[1]);
        self.hold_steady_motion(m, v, omega);
        self.initial_kinetic = self.kinetic_energy(m);
    }

    /// Start the motors and their loops at the voltages that hold the steady
    /// motion (v, ω) with the wheels at their current (rolling) speeds.
    fn hold_steady_motion(&mut self, m: &TwinModel, v: f64, omega: f64) {
        let motion = SteadyMotion {
            v,
            omega,
            mass: 1.0 / m.inv_mass,
            com: m.com,
            separation: m.separation,
        };
        let vc = motion.velocity_at([m.caster_x, 0.0]);
        let caster = caster_force(
            m.caster_coefficient * self.loads.caster,
            Vector::new(vc[0], vc[1]),
            CASTER_V_EPS,
        );
        let (push, _) = motion.wheel_forces([caster.x, caster.y], m.caster_x);
        for (i, &force) in push.iter().enumerate() {
            // The floor pushes the chassis with F_i and the rim back with
            // τ_i = r_i F_i. The motor and the contact are solved together
            // (`solve_coupled`), implicit in the end speed: the torque is
            // made at the wheel's rolling speed.
            let tau = m.radii[i] * force;
            let (volts, _) = m.motor.holding_voltage(self.omega[i], tau);
            m.pi.hold(&mut self.integral[i], self.omega[i], volts);
            self.voltage[i] = volts;
            self.torque[i] = m.motor.torque(volts, self.omega[i]);
        }
    }

    /// Hold this command until the next one: the wheel speeds of `cmd`, each
    /// clamped to its set-point limit (a non-finite one is 0).
    pub fn set_command(&mut self, m: &TwinModel, cmd: &PlantCommand) {
        self.set = std::array::from_fn(|i| {
            let (w, lim) = (cmd.wheel_speeds[i], m.max_wheel_speed[i]);
            if w.is_finite() {
                w.clamp(-lim, lim)
            } else {
                0.0
            }
        });
    }

    /// True pose of P.
    pub fn pose(&self) -> Pose {
        let p = &self.body.position;
        Pose::new(p.translation.x, p.translation.y, p.rotation.angle())
    }

    /// True velocity of P, world frame [m/s].
    pub fn velocity(&self) -> [f64; 2] {
        let v = self.body.velocity_p;
        [v.x, v.y]
    }

    /// The encoder dead-reckoning estimate of P.
    pub fn odometry(&self) -> Pose {
        self.odometry
    }

    /// The wheel signals of the last step.
    pub fn wheels(&self) -> WheelSignals {
        WheelSignals {
            command: self.set,
            speed: self.omega,
            torque: self.torque,
            voltage: self.voltage,
            slip_longitudinal: [self.slip[0][0], self.slip[1][0]],
            slip_lateral: [self.slip[0][1], self.slip[1][1]],
            normal_load: self.loads.wheel,
            caster_load: self.loads.caster,
        }
    }

    /// The events since the last call (collisions, slip onsets, saturation, warnings).
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The normal loads of the wheels and the caster in the last step (at
    /// the start: those of the initial motion) \[N\].
    pub fn normal_loads(&self) -> NormalLoads {
        self.loads
    }

    /// Acceleration of the centre of mass over the last step, body frame
    /// (x forward, y left) [m/s²]: what the next step's loads use.
    pub fn body_accel(&self) -> [f64; 2] {
        let t = self.body.position.rotation.transform_vector(Vector::X);
        [self.accel.dot(t), self.accel.dot(t.perp())]
    }

    /// Kinetic energy of the chassis (translation and yaw) and the wheel spins \[J\].
    pub fn kinetic_energy(&self, m: &TwinModel) -> f64 {
        let (v, w) = (self.body.linvel, self.body.angvel);
        0.5 * v.length_squared() / m.inv_mass
            + 0.5 * w * w / m.inv_inertia
            + 0.5 * m.spin_inertia * (self.omega[0] * self.omega[0] + self.omega[1] * self.omega[1])
    }

    /// Physics steps taken so far.
    pub fn steps(&self) -> u64 {
        self.k
    }

    /// Newton iterations the last contact solve took (0: a closed-form case).
    pub fn last_contact_iterations(&self) -> u32 {
        self.last_contact_iterations
    }

    /// Yaw rate of the chassis [rad/s].
    pub fn yaw_rate(&self) -> f64 {
        self.body.angvel
    }

    /// Whole-run statistics so far.
    pub fn dynamic_summary(&self, m: &TwinModel) -> DynamicSummary {
        let frac = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let e = &self.ledger;
        let dke = self.kinetic_energy(m) - self.initial_kinetic;
        DynamicSummary {
            max_lateral_slip_m_s: self.max_lateral_slip,
            slip_time_fraction: frac(self.slip_steps, self.k),
            wheel_saturation_fraction: frac(self.loop_saturated, self.loop_updates),
            max_contact_iterations: self.max_contact_iterations,
            contact_iteration_cap_hits: self.contact_cap_hits,
            min_wheel_load_n: self.min_wheel_load,
            motor_work_j: e.motor_work,
            friction_loss_j: e.friction_loss,
            caster_loss_j: e.caster_loss,
            viscous_loss_j: e.viscous_loss,
            kinetic_energy_change_j: dke,
            energy_j: e.electrical,
            energy_residual_j: e.motor_work
                - e.friction_loss
                - e.caster_loss
                - e.viscous_loss
                - dke,
            collisions: self.collisions.clone(),
        }
    }

    /// The first part of a step ([`TwinStepper::step`]): the wheel-speed
    /// loop if it fires, the normal loads, the spins, the caster and the
    /// wheel contacts, their impulses applied to the chassis. Returns the
    /// centre of mass' velocity before them and which wheels slide.
    fn apply_forces(&mut self, m: &TwinModel, rw: &mut RapierWorld) {
        if self.k == self.next_loop_step {
            self.loop_update(m);
            self.next_loop_step = m.loop_ticker.next_after(self.k);
        }
        // Normal loads from the statics under the last step's acceleration.
        let (loads, lifted) = m.load_model.loads(self.body_accel());
        self.loads = loads;
        self.record_lift(m, lifted);
        let spins = self.spin_stage(m);
        let rb = &rw.bodies[self.chassis.body];
        let pos = *rb.position();
        let v_start = rb.linvel();
        let mut body = BodyVel {
            inv_mass: m.inv_mass,
            inv_inertia: m.inv_inertia,
            com: rb.center_of_mass(),
            linvel: v_start,
            angvel: rb.angvel(),
        };
        let t = pos.rotation.transform_vector(Vector::X);
        let n = t.perp();
        // Caster rolling resistance, from the velocity before the wheel solve.
        let caster_point = pos * Vector::new(m.caster_x, 0.0);
        let vc0 = body.velocity_at(caster_point);
        let caster_impulse =
            caster_force(m.caster_coefficient * loads.caster, vc0, CASTER_V_EPS) * m.dt;
        body.apply_impulse(caster_impulse, caster_point);
        let vc1 = body.velocity_at(caster_point);
        self.ledger.caster_loss -= impulse_work(
            [caster_impulse.x, caster_impulse.y],
            [vc0.x, vc0.y],
            [vc1.x, vc1.y],
        );
        let half = 0.5 * m.separation;
        let contacts: [WheelContact; 2] = std::array::from_fn(|i| WheelContact {
            point: pos * Vector::new(0.0, if i == 0 { half } else { -half }),
            t,
            n,
            limit: m.friction * loads.wheel[i] * m.dt,
        });
        let sol = self.solve_coupled(m, &mut body, &contacts, spins);
        // The step's impulses as one impulse at the centre of mass and one
        // angular impulse: rapier's `apply_impulse_at_point` three times, summed
        // (the body never sleeps: nothing to wake).
        let mut linear = caster_impulse;
        let mut angular = (caster_point - body.com).perp_dot(caster_impulse);
        for (c, j) in contacts.iter().zip(sol.impulse) {
            let p = t * j[0] + n * j[1];
            linear += p;
            angular += (c.point - body.com).perp_dot(p);
        }
        let rb = &mut rw.bodies[self.chassis.body];
        rb.apply_impulse(linear, false);
        rb.apply_torque_impulse(angular, false);
        self.pending = (v_start, sol.sliding);
    }

    /// The last part of a step, after rapier's: the acceleration, the wheel
    /// angles, the arena contacts, the slips, the step count.
    fn after_rapier(&mut self, m: &TwinModel, rw: &RapierWorld) {
        let (v_start, sliding) = self.pending;
        self.body = ChassisNow::of(&rw.bodies[self.chassis.body]);
        self.accel = (self.body.linvel - v_start) / m.dt;
        for i in 0..2 {
            self.angle[i] += self.omega[i] * m.dt;
        }
        self.detect_collisions(m, rw);
        self.record_slip(m, sliding);
        self.k += 1;
    }

    /// The motors' stage of a step: each wheel's free implicit spin step at
    /// the held voltage ([`DcMotor::advance_spin`]) picks the branch of its
    /// torque graph; a wheel that stops in it is spun alone (its update).
    fn spin_stage(&self, m: &TwinModel) -> [SpinStage; 2] {
        std::array::from_fn(|i| {
            let (v, w0) = (self.voltage[i], self.omega[i]);
            let u = m.motor.advance_spin(v, w0, m.spin_inertia, m.dt);
            if u.omega == 0.0 {
                SpinStage::Stopped(u)
            } else {
                SpinStage::Coupled(m.motor.branch_at(v, u.omega))
            }
        })
    }

    /// The motors and the wheel contacts of a step, solved together: each
    /// driven wheel enters the contact solve at its free end speed with the
    /// inertia J_c = J + Δt (s + b) of [`DcMotor::coupled_spin`], so that
    /// its end speed ω′ solves J (ω′ − ω) = Δt (τ₀ − (s + b) ω′) − r P_t
    /// with the contact's impulse P_t: the torque and back-EMF are those of
    /// the contact-coupled wheel. If ω′ lands on another branch of the torque
    /// graph (the current limit, motoring/generating), the solve is redone
    /// once on the branch at ω′. The books and signals are kept at ω′.
    fn solve_coupled(
        &mut self,
        m: &TwinModel,
        body: &mut BodyVel,
        contacts: &[WheelContact; 2],
        mut spins: [SpinStage; 2],
    ) -> ContactSolution {
        let (w0, body0) = (self.omega, *body);
        let mut free = [0.0; 2];
        let mut sol = ContactSolution::default();
        for attempt in 0..2 {
            *body = body0;
            let mut inertia = [m.spin_inertia; 2];
            for i in 0..2 {
                (free[i], inertia[i]) = match &spins[i] {
                    SpinStage::Coupled(b) => m.motor.coupled_spin(b, w0[i], m.spin_inertia, m.dt),
                    SpinStage::Stopped(u) => (u.omega, m.spin_inertia),
                };
            }
            self.omega = free;
            sol = self.solve_contacts(m, body, contacts, inertia);
            if attempt == 1 {
                break;
            }
            let mut moved = false;
            for (i, spin) in spins.iter_mut().enumerate() {
                if let SpinStage::Coupled(b) = *spin {
                    let at_end = m.motor.branch_at(self.voltage[i], self.omega[i]);
                    if self.omega[i] != 0.0 && !b.same_piece(&at_end) {
                        *spin = SpinStage::Coupled(at_end);
                        moved = true;
                    }
                }
            }
            if !moved {
                break;
            }
        }
        for i in 0..2 {
            let (u, start) = match &spins[i] {
                SpinStage::Coupled(b) => {
                    (m.motor.on_branch(b, self.voltage[i], self.omega[i]), w0[i])
                }
                SpinStage::Stopped(u) => (*u, u.omega),
            };
            // Friction's work is taken from the slip at the spin the motor's
            // books end at: ω for a coupled wheel, 0 for one stopped alone.
            sol.slip_before[i][0] += m.radii[i] * (free[i] - start);
            self.torque[i] = u.torque;
            self.ledger
                .motor(m.dt, &m.motor, self.voltage[i], w0[i], &u);
        }
        self.record_contacts(m, &sol);
        sol
    }

    /// The wheel–floor friction of the step on `body` and the spins (of
    /// inertias `inertia`), by the model's contact law.
    fn solve_contacts(
        &mut self,
        m: &TwinModel,
        body: &mut BodyVel,
        contacts: &[WheelContact; 2],
        inertia: [f64; 2],
    ) -> ContactSolution {
        let law = match m.contact_model {
            ContactKind::Constraint => FrictionLaw::Rigid,
            ContactKind::SlipTyre => FrictionLaw::Tyre {
                slip_saturation: TYRE_SLIP_SATURATION,
            },
        };
        solve_wheels(body, &mut self.omega, contacts, m.radii, inertia, law)
    }

    /// A contact solve's losses, iterations and slips recorded.
    fn record_contacts(&mut self, m: &TwinModel, sol: &ContactSolution) {
        for i in 0..2 {
            self.ledger.friction_loss -=
                impulse_work(sol.impulse[i], sol.slip_before[i], sol.slip[i]);
        }
        self.max_contact_iterations = self.max_contact_iterations.max(sol.iterations);
        if !sol.converged {
            self.contact_cap_hit(m, sol.iterations);
        }
        self.slip = sol.slip;
        self.last_contact_iterations = sol.iterations;
    }

    /// Wheel-speed loop update: read the encoders, dead-reckon, set the voltages.
    fn loop_update(&mut self, m: &TwinModel) {
        let k = self.k;
        let read = [m.encoder.read(self.angle[0]), m.encoder.read(self.angle[1])];
        let (period, d) = match self.last_loop_step {
            Some(k0) => (
                (k - k0) as f64 * m.dt,
                [read[0] - self.last_read[0], read[1] - self.last_read[1]],
            ),
            // The first update: `last_read` is the reading one period before
            // t = 0 (zero at rest; see `start_moving`).
            None => (
                m.loop_ticker.period(),
                [read[0] - self.last_read[0], read[1] - self.last_read[1]],
            ),
        };
        if self.last_loop_step.is_some() {
            self.odometry = m.odometry.update(self.odometry, d[0], d[1]);
        }
        let mut saturated = [false; 2];
        for i in 0..2 {
            let measured = match m.encoder.rad_per_tick {
                Some(_) => d[i] / period,
                None => self.omega[i],
            };
            let out = m.pi.update(
                &mut self.integral[i],
                self.set[i],
                measured,
                period,
                &m.motor,
                self.omega[i],
            );
            self.voltage[i] = out.voltage;
            saturated[i] = out.saturated;
        }
        self.last_read = read;
        self.last_loop_step = Some(k);
        self.loop_updates += 1;
        let any = saturated[0] || saturated[1];
        if any {
            self.loop_saturated += 1;
            if !self.motor_saturated {
                self.events.push(Event {
                    t_ns: m.clock.t_ns(k),
                    detail: EventDetail::Saturation {
                        motors: saturated,
                        voltage: self.voltage,
                    },
                });
            }
        }
        self.motor_saturated = any;
    }

    /// Chassis–arena contacts after the rapier step; records contact starts
    /// (a contact broken for less than [`CONTACT_RELEASE_S`] continues its episode).
    fn detect_collisions(&mut self, m: &TwinModel, w: &RapierWorld) {
        if self.touching.is_empty() {
            return;
        }
        // Assume apart; a touch found below resets the count.
        for (apart, &on) in self.apart_steps.iter_mut().zip(&self.touching) {
            if on {
                *apart += 1;
            }
        }
        let t_ns = m.clock.t_ns(self.k + 1);
        let own = self.chassis.collider;
        for pair in w.narrow_phase.contact_pairs_with(own) {
            let other = if pair.collider1 == own {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(oc) = w.colliders.get(other) else {
                continue;
            };
            if oc.user_data == CHASSIS_TAG {
                continue;
            }
            let idx = oc.user_data as usize;
            let mut deepest: Option<(f64, Vector)> = None;
            for m in pair.manifolds() {
                for p in &m.points {
                    if p.dist <= TOUCH_DISTANCE && deepest.is_none_or(|(d, _)| p.dist < d) {
                        let c1 = &w.colliders[pair.collider1];
                        deepest = Some((p.dist, c1.position() * p.local_p1));
                    }
                }
            }
            if let Some((_, point)) = deepest {
                self.apart_steps[idx] = 0;
                if !self.touching[idx] {
                    self.touching[idx] = true;
                    let t_s = t_ns as f64 * 1e-9;
                    self.collisions.push(Collision {
                        t_s,
                        x: point.x,
                        y: point.y,
                    });
                    self.events.push(Event {
                        t_ns,
                        detail: EventDetail::Collision {
                            obstacle: idx,
                            point: [point.x, point.y],
                        },
                    });
                }
            }
        }
        for (on, &apart) in self.touching.iter_mut().zip(&self.apart_steps) {
            if apart >= m.contact_release_steps {
                *on = false;
            }
        }
    }

    /// A contact solve that stopped at its iteration cap: counted, and loud
    /// on the first (the step is inexact; never seen on a shipped scenario).
    /// Out of line, off the step's hot path.
    #[cold]
    #[inline(never)]
    fn contact_cap_hit(&mut self, m: &TwinModel, iterations: u32) {
        if self.contact_cap_hits == 0 {
            self.events.push(Event {
                t_ns: m.clock.t_ns(self.k),
                detail: EventDetail::ContactCap { iterations },
            });
        }
        self.contact_cap_hits += 1;
    }

    /// Load statistics and lift-off events (with the slip events' hysteresis).
    fn record_lift(&mut self, m: &TwinModel, lifted: [bool; 3]) {
        self.lifted = lifted;
        self.min_wheel_load = self
            .min_wheel_load
            .min(self.loads.wheel[0].min(self.loads.wheel[1]));
        for (i, contact) in Contact::ALL.into_iter().enumerate() {
            if lifted[i] {
                if !self.lift_episode[i] {
                    self.lift_episode[i] = true;
                    self.events.push(Event {
                        t_ns: m.clock.t_ns(self.k),
                        detail: EventDetail::Lift {
                            contact,
                            accel: self.body_accel(),
                        },
                    });
                }
                self.loaded_steps[i] = 0;
            } else if self.lift_episode[i] {
                self.loaded_steps[i] += 1;
                if self.loaded_steps[i] >= m.release_steps {
                    self.lift_episode[i] = false;
                }
            }
        }
    }

    /// Slip statistics and slip-onset events (with hysteresis) for this step.
    fn record_slip(&mut self, m: &TwinModel, sliding: [bool; 2]) {
        if sliding[0] || sliding[1] {
            self.slip_steps += 1;
        }
        for (i, wheel) in [Contact::LeftWheel, Contact::RightWheel]
            .into_iter()
            .enumerate()
        {
            self.max_lateral_slip = self.max_lateral_slip.max(self.slip[i][1].abs());
            if sliding[i] {
                if !self.sliding[i] {
                    self.sliding[i] = true;
                    self.events.push(Event {
                        t_ns: m.clock.t_ns(self.k),
                        detail: EventDetail::SlipOnset {
                            wheel,
                            slip: self.slip[i],
                        },
                    });
                }
                self.gripping_steps[i] = 0;
            } else if self.sliding[i] {
                self.gripping_steps[i] += 1;
                if self.gripping_steps[i] >= m.release_steps {
                    self.sliding[i] = false;
                }
            }
        }
    }
}

/// The physics twin as a [`Plant`] for the sampled loop: a shared compiled
/// [`TwinModel`], its own [`TwinState`] and the [`TwinStepper`] that steps
/// it. A clone is a snapshot: it shares the model and copies the state, and
/// brings no stepper (working memory, not state): it primes its own at its
/// first step. `clone_from` keeps the target's stepper (a reset from a start
/// copy costs the state's copy alone).
pub struct Twin {
    model: Arc<TwinModel>,
    state: TwinState,
    stepper: Option<TwinStepper>,
}

impl Clone for Twin {
    fn clone(&self) -> Self {
        Twin {
            model: self.model.clone(),
            state: self.state.clone(),
            stepper: None,
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.model.clone_from(&source.model);
        self.state.clone_from(&source.state);
    }
}

impl std::fmt::Debug for Twin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Twin")
            .field("step", &self.state.k)
            .field("pose", &self.state.pose())
            .field("omega", &self.state.omega)
            .finish_non_exhaustive()
    }
}

impl Twin {
    /// Compile `robot` in `env` and start P at `initial`, at rest.
    pub fn new(robot: &Robot, env: &TwinEnv, initial: Pose) -> Result<Twin> {
        let model = TwinModel::compile(robot, env, &CompileOptions::default())?;
        Twin::from_model(Arc::new(model), TwinStart::AtRest(initial))
    }

    /// Compile `robot` in `env` and start P at `initial`, already moving
    /// ([`TwinStart::Moving`]).
    pub fn with_velocity(
        robot: &Robot,
        env: &TwinEnv,
        initial: Pose,
        v: f64,
        omega: f64,
    ) -> Result<Twin> {
        if !(v.is_finite() && omega.is_finite()) {
            bail!("initial velocity must be finite, got v = {v} m/s, ω = {omega} rad/s");
        }
        let model = TwinModel::compile(robot, env, &CompileOptions::default())?;
        Twin::from_model(
            Arc::new(model),
            TwinStart::Moving {
                pose: initial,
                v,
                omega,
            },
        )
    }

    /// A twin of a compiled model, started as `start` says.
    pub fn from_model(model: Arc<TwinModel>, start: TwinStart) -> Result<Twin> {
        let (state, stepper) = TwinState::with_stepper(&model, start)?;
        Ok(Twin {
            model,
            state,
            stepper: Some(stepper),
        })
    }

    /// Start anew from `start` on the same model: afterwards the twin is, and
    /// its future is, that of `Twin::from_model(model, start)`, bit for bit.
    pub fn reset(&mut self, start: TwinStart) -> Result<()> {
        let (state, stepper) = TwinState::with_stepper(&self.model, start)?;
        self.state = state;
        self.stepper = Some(stepper);
        Ok(())
    }

    /// The compiled model.
    pub fn model(&self) -> &Arc<TwinModel> {
        &self.model
    }

    /// The state (clone it for a snapshot; its accessors give the loads,
    /// the acceleration, the energy, the step count).
    pub fn state(&self) -> &TwinState {
        &self.state
    }

    /// Put a state back (e.g. a snapshot taken on this model).
    pub fn set_state(&mut self, state: TwinState) {
        self.state = state;
    }
}

impl Plant for Twin {
    fn set_command(&mut self, cmd: &PlantCommand) {
        self.state.set_command(&self.model, cmd);
    }

    fn step(&mut self) {
        let model = &self.model;
        self.stepper
            .get_or_insert_with(|| TwinStepper::for_model(model))
            .step(model, &mut self.state);
    }

    fn pose(&self) -> Pose {
        self.state.pose()
    }

    fn velocity(&self) -> [f64; 2] {
        self.state.velocity()
    }

    fn odometry(&self) -> Option<Pose> {
        Some(self.state.odometry())
    }

    fn wheels(&self) -> Option<WheelSignals> {
        Some(self.state.wheels())
    }

    fn drain_events(&mut self) -> Vec<Event> {
        self.state.drain_events()
    }

    fn dynamic_summary(&self) -> Option<DynamicSummary> {
        Some(self.state.dynamic_summary(&self.model))
    }
}

/// splitmix64: a tiny seeded generator for the twin's property tests.
#[cfg(test)]
pub(crate) mod test_rng {
    pub struct Rng(pub u64);

    impl Rng {
        pub fn unit(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) as f64 / u64::MAX as f64
        }
        pub fn range(&mut self, a: f64, b: f64) -> f64 {
            a + (b - a) * self.unit()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rapier_mass_properties_are_the_assets() {
        let robot = Robot::garcia();
        let twin = Twin::new(&robot, &TwinEnv::default(), Pose::new(1.0, 2.0, 0.5)).unwrap();
        let rb = &twin.state.rw.bodies[twin.state.rw.chassis[0].body];
        assert!((rb.mass() - robot.inertia.mass).abs() < 1e-12);
        let mp = rb.mass_properties();
        assert!((mp.effective_world_inv_inertia - 1.0 / robot.inertia.yaw_inertia).abs() < 1e-9);
        let com = rb.center_of_mass();
        let (s, c) = 0.5f64.sin_cos();
        let (cx, cy) = (robot.inertia.com_x, robot.inertia.com_y);
        assert!((com.x - (1.0 + c * cx - s * cy)).abs() < 1e-12);
        assert!((com.y - (2.0 + s * cx + c * cy)).abs() < 1e-12);
        let p = twin.pose();
        assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12);
        assert!((p.psi - 0.5).abs() < 1e-12);
    }

    #[test]
    fn twin_can_move_between_threads() {
        fn send<T: Send>() {}
        send::<Twin>();
        send::<RapierWorld>();
        send::<TwinStepper>();
    }

    /// The priming bodies and joints of the rapier world are gone before the
    /// chassis exists: a twin driving into each kind of obstacle (arena
    /// contacts included) moves exactly as one in an unprimed world.
    #[test]
    fn priming_leaves_the_motion_bit_for_bit() {
        use crate::model::arena::Obstacle;
        let robot = Robot::garcia();
        let obstacles = [
            Obstacle::Rectangle {
                center: [0.6, 0.1],
                size: [0.1, 2.0],
                angle: 0.3,
            },
            Obstacle::Circle {
                center: [0.7, 0.05],
                radius: 0.2,
            },
        ];
        for o in obstacles {
            let env = TwinEnv {
                arena: Arena {
                    obstacles: vec![o.clone()],
                },
                ..TwinEnv::default()
            };
            let start = Pose::new(0.1, -0.05, 0.2);
            let mut primed = Twin::with_velocity(&robot, &env, start, 0.2, 0.3).unwrap();
            let mut plain = Twin::with_velocity(&robot, &env, start, 0.2, 0.3).unwrap();
            let (rw, stepper) = WorldTemplate::new(&robot, &env)
                .unwrap()
                .unprimed(start)
                .unwrap();
            plain.state.rw = rw;
            plain.state.robot.chassis = plain.state.rw.chassis[0];
            plain.stepper = Some(stepper);
            {
                // The same initial motion in the unprimed world.
                let (a, b) = (
                    &primed.state.rw.bodies[primed.state.rw.chassis[0].body],
                    plain.state.rw.chassis[0].body,
                );
                let (v, w) = (a.linvel(), a.angvel());
                let rb = &mut plain.state.rw.bodies[b];
                rb.set_linvel(v, true);
                rb.set_angvel(w, true);
            }
            let cmd = PlantCommand {
                v: 0.0,
                omega: 0.0,
                wheel_speeds: [9.0, 11.0],
            };
            primed.set_command(&cmd);
            plain.set_command(&cmd);
            for k in 0..3000 {
                primed.step();
                plain.step();
                assert_eq!(primed.pose(), plain.pose(), "{o:?} step {k}");
                assert_eq!(primed.velocity(), plain.velocity(), "{o:?} step {k}");
            }
            let s = primed.dynamic_summary().unwrap();
            assert_eq!(s.collisions.len(), 1, "{o:?}: {:?}", s.collisions);
            assert_eq!(s, plain.dynamic_summary().unwrap());
        }
    }

    #[test]
    fn at_rest_stays_at_rest() {
        let robot = Robot::garcia();
        let mut twin = Twin::new(&robot, &TwinEnv::default(), Pose::default()).unwrap();
        for _ in 0..500 {
            twin.step();
        }
        assert_eq!(twin.pose(), Pose::default());
        assert_eq!(twin.velocity(), [0.0, 0.0]);
    }
}
