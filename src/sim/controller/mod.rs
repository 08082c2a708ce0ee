//! Path-following laws behind one small interface, and what they share.
//!
//! `[controller] kind` selects the law:
//!
//! | kind | module | task | its θ |
//! |---|---|---|---|
//! | `maneuvering` (default) | [`maneuvering`] | the paper's maneuvering law | the virtual reference's path parameter (a controller state, θ̇ = v_s − ω_s) |
//! | `kanayama` | [`kanayama`] | trajectory tracking (Kanayama et al., 1990) | the reference moving at v_d (θ̇_ref = v_d / s) |
//! | `pure_pursuit` | [`pure_pursuit`] | pure pursuit (Coulter, 1992), optionally Nav2's regulated variant | the closest point of the path |
//! | `samson` | [`samson`] | Frenet-frame path following (Samson, 1995) | the closest point of the path |
//!
//! The interface: the measured pose, the time (through v_d(t), v̇_d(t)) and
//! the law's own continuous state ([`ControllerState`]: θ and, for the
//! maneuvering law only, ω_s) go in; [`LawOutput`] comes out: (v, ω), the
//! derivatives of the state (integrated with the plant by RK4 in the
//! continuous loop, by forward Euler over each hold in the sampled loop) and
//! the signals to record. For the closest-point laws θ is also where the
//! search for the closest point starts; the law returns the point it found
//! and the loops carry it forward.
//!
//! Every law sees the same measured pose at the same rate and commands the
//! wheels through the same eq. 39 ([`wheel_speeds`], with the controller's
//! r and B) and the same clamp: the plant's per-wheel speed limit
//! (`max_wheel_speed`, applied by the twin to every set-point).
//!
//! One meaning of the recorded signals for every law: θ is the law's θ above,
//! `reference` is Y_r(θ) with heading ψ_r(θ), (x_e, y_e, ψ_e) are the errors
//! of eq. 17 against it, W and Ẇ are the law's Lyapunov function and its
//! closed-form derivative (NaN for pure pursuit, which has none); ω_s and ζ
//! exist only for the maneuvering law (NaN otherwise).

/// What the gains of a baseline law (`kanayama`, `samson`) share: `Default`
/// is the law's fair tuning `DEFAULT`, and `validate` checks each gain
/// against the registry's range of its key `controller.<table>.<gain>`.
macro_rules! baseline_gains {
    ($gains:ty, $table:literal, [$($gain:ident),+ $(,)?]) => {
        impl Default for $gains {
            fn default() -> Self {
                Self::DEFAULT
            }
        }

        impl $gains {
            #[doc = concat!(
                "Each gain against the registry's ranges (`controller.",
                $table,
                ".*`)."
            )]
            pub fn validate(
                &self,
                c: &$crate::error::Checker<'_>,
            ) -> Result<(), $crate::error::ConfigError> {
                $(c.param(
                    concat!("controller.", $table, ".", stringify!($gain)),
                    self.$gain,
                )?;)+
                Ok(())
            }
        }
    };
}

pub mod closest;
pub mod kanayama;
pub mod maneuvering;
pub mod pure_pursuit;
pub mod samson;

use std::fmt;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

pub use maneuvering::Gains;

use crate::error::{Checker, ConfigError};
use crate::model::geometry::{Pose, wrap_angle};
use crate::model::reference_path::{Domain, Path, PathPoint};
use crate::model::speed_profile::SpeedProfile;
use crate::sim::plant::PlantCommand;
use crate::sim::trace::ControlSignals;

/// Which law closes the loop (`[controller] kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The paper's maneuvering law.
    #[default]
    Maneuvering,
    /// Kanayama et al. (1990): tracking of a reference moving at v_d.
    Kanayama,
    /// Coulter (1992): pure pursuit of a goal point at the look-ahead.
    PurePursuit,
    /// Samson (1995): path following in the Frenet frame.
    Samson,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::Maneuvering,
        ControllerKind::Kanayama,
        ControllerKind::PurePursuit,
        ControllerKind::Samson,
    ];

    /// The name used in scenario files, tables and entity paths.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::Maneuvering => "maneuvering",
            ControllerKind::Kanayama => "kanayama",
            ControllerKind::PurePursuit => "pure_pursuit",
            ControllerKind::Samson => "samson",
        }
    }

    /// Parse a name as written in scenario files.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                format!(
                    "unknown controller `{name}` (known: {})",
                    Self::ALL.map(|k| k.name()).join(", ")
                )
            })
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The law a scenario selects, with that law's parameters only
/// (`[controller] kind` and its table: `[controller.gains]`,
/// `[controller.kanayama]`, `[controller.pure_pursuit]` or
/// `[controller.samson]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LawConfig {
    /// The paper's maneuvering law: γ, k₁, k₂, k₃ (`[controller.gains]`).
    Maneuvering(Gains),
    /// Kanayama's tracking law: K_x, K_y, K_ψ (`[controller.kanayama]`).
    Kanayama(kanayama::Gains),
    /// Pure pursuit: the look-ahead and Nav2's regulation (`[controller.pure_pursuit]`).
    PurePursuit(pure_pursuit::Params),
    /// Samson's Frenet-frame law: k_d, k_ψ (`[controller.samson]`).
    Samson(samson::Gains),
}

impl LawConfig {
    /// The maneuvering law with these gains.
    pub fn maneuvering(gains: Gains) -> Self {
        Self::Maneuvering(gains)
    }

    /// Law `kind` with its default parameters: the paper's Table I for the
    /// maneuvering law, the fair tuning of docs/controllers.md for the others.
    pub fn with_defaults(kind: ControllerKind) -> Self {
        match kind {
            ControllerKind::Maneuvering => Self::Maneuvering(Gains::PAPER),
            ControllerKind::Kanayama => Self::Kanayama(kanayama::Gains::DEFAULT),
            ControllerKind::PurePursuit => Self::PurePursuit(pure_pursuit::Params::DEFAULT),
            ControllerKind::Samson => Self::Samson(samson::Gains::DEFAULT),
        }
    }

    /// Which law it is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::Maneuvering(_) => ControllerKind::Maneuvering,
            Self::Kanayama(_) => ControllerKind::Kanayama,
            Self::PurePursuit(_) => ControllerKind::PurePursuit,
            Self::Samson(_) => ControllerKind::Samson,
        }
    }

    /// The maneuvering law's gains, if it is that law.
    pub fn maneuvering_gains(&self) -> Option<&Gains> {
        match self {
            Self::Maneuvering(g) => Some(g),
            _ => None,
        }
    }

    /// Kanayama's gains, if it is that law.
    pub fn kanayama_gains(&self) -> Option<&kanayama::Gains> {
        match self {
            Self::Kanayama(g) => Some(g),
            _ => None,
        }
    }

    /// Pure pursuit's parameters, if it is that law.
    pub fn pure_pursuit_params(&self) -> Option<&pure_pursuit::Params> {
        match self {
            Self::PurePursuit(p) => Some(p),
            _ => None,
        }
    }

    /// Pure pursuit's parameters to edit, if it is that law.
    pub fn pure_pursuit_params_mut(&mut self) -> Option<&mut pure_pursuit::Params> {
        match self {
            Self::PurePursuit(p) => Some(p),
            _ => None,
        }
    }

    /// Samson's gains, if it is that law.
    pub fn samson_gains(&self) -> Option<&samson::Gains> {
        match self {
            Self::Samson(g) => Some(g),
            _ => None,
        }
    }

    /// The parameters against the registry's ranges (keys
    /// `controller.gains.*`, `controller.kanayama.*`, …), and pure pursuit's
    /// look-ahead against the size of `path`.
    pub fn validate(&self, c: &Checker<'_>, path: &dyn Path) -> Result<(), ConfigError> {
        match self {
            Self::Maneuvering(g) => g.validate(c),
            Self::Kanayama(g) => g.validate(c),
            Self::PurePursuit(p) => p.validate(c, path),
            Self::Samson(g) => g.validate(c),
        }
    }
}

/// The law's continuous states: θ (its meaning depends on the law, see the
/// module documentation) and ω_s (eq. 22; the maneuvering law only, 0 for
/// the others).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerState {
    pub theta: f64,
    pub omega_s: f64,
}

impl ControllerState {
    /// Advance the states over one hold of `dt` \[s\] by forward Euler from
    /// the derivatives of `out`, as a discrete implementation of the law does
    /// (the sampled loop, once per physics step).
    pub fn advance(&mut self, out: &LawOutput, dt: f64) {
        self.theta += out.theta_dot * dt;
        self.omega_s += out.omega_s_dot * dt;
    }
}

/// A law outside its domain at one update; the loops report its onset as a
/// warning event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LawWarning {
    /// The tracked closest point vanished (1 − κd reached 0) and was
    /// re-acquired over the whole path.
    Reacquired { from: f64, to: f64 },
    /// 1 − κd ≤ [`samson::MIN_ONE_MINUS_KD`] even at the re-acquired closest
    /// point: the feed-forward term was dropped.
    Singular { theta: f64, one_minus_kd: f64 },
}

impl fmt::Display for LawWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LawWarning::Reacquired { from, to } => write!(
                f,
                "samson: 1 − κd reached 0 at the tracked closest point (θ = {from:.4}): the robot crossed the path's centre of curvature; closest point re-acquired at θ = {to:.4}"
            ),
            LawWarning::Singular {
                theta,
                one_minus_kd,
            } => write!(
                f,
                "samson: 1 − κd = {one_minus_kd:.2e} at the closest point θ = {theta:.4} (the robot at its centre of curvature): the law is undefined there, curvature feed-forward dropped"
            ),
        }
    }
}

/// Everything a law computes at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// Commanded v [m/s] and ω [rad/s].
    pub v: f64,
    pub omega: f64,
    /// The law's θ at this update (the closest-point laws: the point found).
    pub theta: f64,
    /// Derivatives of the continuous states.
    pub theta_dot: f64,
    pub omega_s_dot: f64,
    /// Errors of eq. 17 against `reference`.
    pub x_e: f64,
    pub y_e: f64,
    pub psi_e: f64,
    /// The maneuvering law's ζ and ω_s (NaN for the others).
    pub zeta: f64,
    pub omega_s: f64,
    /// The law's Lyapunov function and its closed-form derivative (NaN if none).
    pub w: f64,
    pub w_dot: f64,
    /// The desired path speed the law was evaluated with.
    pub v_d: f64,
    /// Y_r(θ) with heading ψ_r(θ).
    pub reference: Pose,
    pub warning: Option<LawWarning>,
}

impl LawOutput {
    /// An output whose errors are those of eq. 17 against Y_r(θ), ψ_r(θ).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn against_reference(
        path: &dyn Path,
        theta: f64,
        pose: Pose,
        v: f64,
        omega: f64,
        theta_dot: f64,
        w: f64,
        w_dot: f64,
        v_d: f64,
        warning: Option<LawWarning>,
    ) -> Self {
        let pp = path.eval(theta);
        let [x_e, y_e] = robot_frame(pose, pp.p);
        let psi_r = pp.psi_r();
        Self {
            v,
            omega,
            theta,
            theta_dot,
            omega_s_dot: 0.0,
            x_e,
            y_e,
            psi_e: wrap_angle(psi_r - pose.psi),
            zeta: f64::NAN,
            omega_s: f64::NAN,
            w,
            w_dot,
            v_d,
            reference: Pose::new(pp.p.x, pp.p.y, psi_r),
            warning,
        }
    }
}

/// A law ready to run on a path: its configuration and the extents its
/// searches need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law {
    pub config: LawConfig,
    /// How far in θ a pure-pursuit goal search may go (one period of a closed path).
    goal_span: f64,
    /// How far past an open path's ends a closest-point re-acquisition looks [m].
    reach: f64,
}

impl Law {
    /// `reach` \[m\]: how far the robot may get past an open path's ends
    /// (e.g. max |v_d| × duration).
    pub fn new(config: LawConfig, path: &dyn Path, reach: f64) -> Self {
        let goal_span = match path.domain() {
            Domain::Periodic { period } => period,
            Domain::Open { .. } => f64::INFINITY,
        };
        Self {
            config,
            goal_span,
            reach: reach.max(1.0),
        }
    }

    pub fn kind(&self) -> ControllerKind {
        self.config.kind()
    }

    /// The law's state at the start: the scenario's θ(0) and ω_s(0) for the
    /// maneuvering law, θ_ref(0) = θ(0) for `kanayama`, and the closest point
    /// of the path (the branch nearest θ(0)) for `pure_pursuit` and `samson`.
    pub fn initial_state(
        &self,
        path: &dyn Path,
        pose: Pose,
        initial: ControllerState,
    ) -> ControllerState {
        match self.config {
            LawConfig::Maneuvering(_) => initial,
            LawConfig::Kanayama(_) => ControllerState {
                theta: initial.theta,
                omega_s: 0.0,
            },
            LawConfig::PurePursuit(_) | LawConfig::Samson(_) => ControllerState {
                theta: closest::global(
                    path,
                    Vector2::new(pose.x, pose.y),
                    initial.theta,
                    self.reach,
                ),
                omega_s: 0.0,
            },
        }
    }

    /// Evaluate the law at `pose` with state `st` and desired speed (v_d, v̇_d). Pure.
    pub fn evaluate(
        &self,
        path: &dyn Path,
        st: ControllerState,
        pose: Pose,
        v_d: f64,
        v_d_dot: f64,
    ) -> LawOutput {
        match &self.config {
            LawConfig::Maneuvering(g) => maneuvering::evaluate(path, g, st, pose, v_d, v_d_dot),
            LawConfig::Kanayama(g) => kanayama::evaluate(path, g, st, pose, v_d),
            LawConfig::PurePursuit(p) => {
                pure_pursuit::evaluate(path, p, st, pose, v_d, self.goal_span, self.reach)
            }
            LawConfig::Samson(g) => samson::evaluate(path, g, st, pose, v_d, self.reach),
        }
    }
}

/// `point` in the frame of the robot at `pose` (x ahead, y to its left): the
/// position errors of eq. 17 when `point` is the reference.
pub(crate) fn robot_frame(pose: Pose, point: Vector2<f64>) -> [f64; 2] {
    let (sin_psi, cos_psi) = pose.psi.sin_cos();
    let (dx, dy) = (point.x - pose.x, point.y - pose.y);
    [cos_psi * dx + sin_psi * dy, -sin_psi * dx + cos_psi * dy]
}

/// The errors of eq. 17 against the path point `pp` (with s = |Y_r'|), for the
/// laws that track Y_r(θ) itself (`maneuvering`, `kanayama`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PostureError {
    pub x_e: f64,
    pub y_e: f64,
    /// sin ψ_e and cos ψ_e from the unit tangent and the heading (no angle
    /// is differenced).
    pub sin_psi_e: f64,
    pub cos_psi_e: f64,
    /// ψ_e = ψ_r − ψ from its sine and cosine, which wraps it into (−π, π].
    pub psi_e: f64,
}

impl PostureError {
    pub(crate) fn at(pp: &PathPoint, s: f64, pose: Pose) -> Self {
        let [x_e, y_e] = robot_frame(pose, pp.p);
        let (sin_psi, cos_psi) = pose.psi.sin_cos();
        let (sin_psi_r, cos_psi_r) = (pp.d1.y / s, pp.d1.x / s);
        let sin_psi_e = sin_psi_r * cos_psi - cos_psi_r * sin_psi;
        let cos_psi_e = cos_psi_r * cos_psi + sin_psi_r * sin_psi;
        Self {
            x_e,
            y_e,
            sin_psi_e,
            cos_psi_e,
            psi_e: wrap_angle(sin_psi_e.atan2(cos_psi_e)),
        }
    }
}

/// sin x / x, by its series near 0.
pub(crate) fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-6 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Wheel speeds of eq. 39, `[left, right]` [rad/s], with the half-track B/2
/// (errata: the paper's "m" is B/2, not the full track). Shared by every law.
pub fn wheel_speeds(v: f64, omega: f64, wheel_radius: f64, wheel_separation: f64) -> [f64; 2] {
    let half = 0.5 * wheel_separation;
    [
        (v - half * omega) / wheel_radius,
        (v + half * omega) / wheel_radius,
    ]
}

/// The unicycle command `[v, ω]` of wheel speeds `[left, right]` [rad/s]:
/// the inverse of [`wheel_speeds`], v = r (ω_l + ω_r)/2, ω = r (ω_r − ω_l)/B.
pub fn unicycle_speeds(wheels: [f64; 2], wheel_radius: f64, wheel_separation: f64) -> [f64; 2] {
    let [l, r] = wheels;
    [
        0.5 * wheel_radius * (l + r),
        wheel_radius * (r - l) / wheel_separation,
    ]
}

/// What a [`Controller`] sees at one update of the sampled loop.
#[derive(Clone, Copy)]
pub struct ControlInput<'a> {
    /// Time of the update \[s\].
    pub t: f64,
    /// The measured pose of P: the scenario's sensor, with its rate, latency
    /// and noise (never the plant's true pose).
    pub measured: Pose,
    /// The path to follow.
    pub path: &'a dyn Path,
    /// Desired speed along the path v_d(t) [m/s] and its rate v̇_d(t) [m/s²].
    pub v_d: f64,
    /// v̇_d(t) [m/s²].
    pub v_d_dot: f64,
}

/// What a [`Controller`] commands: a unicycle twist, turned into wheel speeds
/// by eq. 39 with the scenario's `controller.wheel_radius` and
/// `controller.wheel_separation`, or the wheel speeds themselves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Forward speed v [m/s] and yaw rate ω [rad/s].
    Twist {
        /// v [m/s].
        v: f64,
        /// ω [rad/s].
        omega: f64,
    },
    /// Wheel speeds [rad/s].
    Wheels {
        /// Left wheel [rad/s].
        left: f64,
        /// Right wheel [rad/s].
        right: f64,
    },
}

/// A [`Controller`]'s answer at one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// The command, held until the next update.
    pub command: Command,
    /// The signals to record (θ, the errors of eq. 17, W, …). `None`: the
    /// loop records the errors against the closest point of the path, as it
    /// does for pure pursuit.
    pub signals: Option<ControlSignals>,
    /// A law outside its domain (its onset becomes a warning event).
    pub warning: Option<LawWarning>,
}

impl ControlOutput {
    /// A twist command with nothing else to record.
    pub fn twist(v: f64, omega: f64) -> Self {
        Self {
            command: Command::Twist { v, omega },
            signals: None,
            warning: None,
        }
    }

    /// A wheel-speed command [rad/s] with nothing else to record.
    pub fn wheels(left: f64, right: f64) -> Self {
        Self {
            command: Command::Wheels { left, right },
            signals: None,
            warning: None,
        }
    }
}

/// Why a [`Controller`] could not answer; the run stops with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// One of its values is NaN or infinite (`what` names it: `v`, `θ`, …).
    #[error("non-finite controller output {what}")]
    NonFinite {
        /// The value.
        what: String,
    },
    /// Anything else, in the controller's words.
    #[error("{0}")]
    Failed(String),
}

/// A path-following law: the interface of the four built-in laws
/// ([`LawRunner`]) and of a law of your own.
///
/// The sampled loop (`sim::run_controller`) calls [`Controller::update`] at
/// the scenario's control rate with the latest measured pose, holds its
/// command until the next update, and calls [`Controller::hold`] once per
/// physics step in between, where a law integrates its own states.
///
/// ```
/// use garcia_twin::sim::controller::{ControlError, ControlInput, ControlOutput, Controller};
///
/// /// Drive at v_d and steer onto the x axis (the path of this example, a
/// /// line along x): ω = −2 y − 0.5 ψ turns toward the line and along it.
/// struct Steer;
///
/// impl Controller for Steer {
///     fn update(&mut self, input: &ControlInput<'_>) -> Result<ControlOutput, ControlError> {
///         let p = input.measured;
///         Ok(ControlOutput::twist(input.v_d, -2.0 * p.y - 0.5 * p.psi))
///     }
/// }
/// // 0.25 m left of the line, heading 0.5 rad away from it: turn right.
/// let out = Steer.update(&ControlInput {
///     t: 0.0,
///     measured: garcia_twin::model::geometry::Pose::new(0.0, 0.25, 0.5),
///     path: garcia_twin::model::reference_path::PathSpec::Line { start: [0.0, 0.0], heading: 0.0 }
///         .build()
///         .unwrap()
///         .as_ref(),
///     v_d: 0.25,
///     v_d_dot: 0.0,
/// });
/// assert_eq!(out.unwrap(), ControlOutput::twist(0.25, -0.75));
/// ```
pub trait Controller {
    /// The command at an update, from the measured pose.
    fn update(&mut self, input: &ControlInput<'_>) -> Result<ControlOutput, ControlError>;
    /// One physics step of `dt` \[s\] between updates, the command held.
    fn hold(&mut self, _dt: f64) {}
}

/// A built-in law as it runs on a robot: law, state, speed profile and the
/// geometry it assumes for eq. 39. `Clone` is a snapshot of its state.
#[derive(Debug, Clone)]
pub struct LawRunner<'p> {
    /// The path.
    pub path: &'p dyn Path,
    /// The law and its configuration.
    pub law: Law,
    /// v_d(t).
    pub profile: SpeedProfile,
    /// θ and ω_s.
    pub state: ControllerState,
    /// The r the controller believes the robot has (eq. 39).
    pub wheel_radius: f64,
    /// The B the controller believes the robot has (eq. 39).
    pub wheel_separation: f64,
    /// A correction of the maneuvering law's path-parameter speed (a
    /// fleet's coordination term); [`maneuvering::SpeedCorrection::NONE`]
    /// for a robot alone, which then runs the one-robot law bit for bit.
    pub correction: maneuvering::SpeedCorrection,
    /// The last update's output, whose derivatives the holds integrate.
    held: Option<LawOutput>,
}

impl<'p> LawRunner<'p> {
    /// The law at its start: state `state`, nothing held yet.
    pub fn new(
        path: &'p dyn Path,
        law: Law,
        profile: SpeedProfile,
        state: ControllerState,
        wheel_radius: f64,
        wheel_separation: f64,
    ) -> Self {
        Self {
            path,
            law,
            profile,
            state,
            wheel_radius,
            wheel_separation,
            correction: maneuvering::SpeedCorrection::NONE,
            held: None,
        }
    }

    /// Evaluate the law at time `t` on the (measured) pose, with the
    /// correction when there is one (the maneuvering law only).
    pub fn evaluate(&self, t: f64, pose: Pose) -> LawOutput {
        let (v_d, v_d_dot) = self.profile.at(t);
        match &self.law.config {
            LawConfig::Maneuvering(g) if self.correction != maneuvering::SpeedCorrection::NONE => {
                maneuvering::evaluate_corrected(
                    self.path,
                    g,
                    self.state,
                    pose,
                    [v_d, v_d_dot],
                    self.correction,
                )
            }
            _ => self.law.evaluate(self.path, self.state, pose, v_d, v_d_dot),
        }
    }

    /// The last update's output (`None` before the first).
    pub fn held(&self) -> Option<&LawOutput> {
        self.held.as_ref()
    }

    /// Take the update's θ (the closest-point laws move it to the point found).
    pub fn commit(&mut self, out: &LawOutput) {
        self.state.theta = out.theta;
    }

    /// The command the law's output becomes.
    pub fn command(&self, out: &LawOutput) -> PlantCommand {
        PlantCommand {
            v: out.v,
            omega: out.omega,
            wheel_speeds: wheel_speeds(out.v, out.omega, self.wheel_radius, self.wheel_separation),
        }
    }

    /// Sampled update: advance the states over one hold of `dt` by forward
    /// Euler from this sample's derivatives, as a discrete implementation does.
    pub fn advance(&mut self, out: &LawOutput, dt: f64) {
        self.state.advance(out, dt);
    }
}

/// The first non-finite value of a law's output and state, by name.
pub fn non_finite(out: &LawOutput, st: ControllerState) -> Option<&'static str> {
    [
        ("v", out.v),
        ("ω", out.omega),
        ("θ", st.theta),
        ("ω_s", st.omega_s),
        ("θ̇", out.theta_dot),
        ("ω̇_s", out.omega_s_dot),
    ]
    .into_iter()
    .find(|(_, v)| !v.is_finite())
    .map(|(what, _)| what)
}

impl Controller for LawRunner<'_> {
    fn update(&mut self, input: &ControlInput<'_>) -> Result<ControlOutput, ControlError> {
        let out = self.evaluate(input.t, input.measured);
        self.commit(&out);
        if let Some(what) = non_finite(&out, self.state) {
            return Err(ControlError::NonFinite { what: what.into() });
        }
        self.held = Some(out);
        Ok(ControlOutput {
            command: Command::Twist {
                v: out.v,
                omega: out.omega,
            },
            signals: Some(signals(&out)),
            warning: out.warning,
        })
    }

    /// The controller's states integrate over the hold (forward Euler per physics step).
    fn hold(&mut self, dt: f64) {
        if let Some(out) = self.held {
            self.advance(&out, dt);
        }
    }
}

/// Trace row of the controller from its output.
pub fn signals(out: &LawOutput) -> ControlSignals {
    ControlSignals {
        theta: out.theta,
        omega_s: out.omega_s,
        v: out.v,
        omega: out.omega,
        x_e: out.x_e,
        y_e: out.y_e,
        psi_e: out.psi_e,
        zeta: out.zeta,
        w: out.w,
        w_dot: out.w_dot,
        v_d: out.v_d,
        reference: out.reference,
    }
}

/// What the laws' unit tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    pub(crate) use crate::model::reference_path::paper_eight;
    use crate::sim::plant::kinematic::unicycle_rhs;

    /// dW/dt at (st, pose) by central differences of W along the exact short
    /// motion of the closed loop (midpoint rule, the law re-evaluated), to
    /// check a law's closed-form Ẇ. `eval(τ, st, pose)`: the law a time τ
    /// after the instant checked (for a time-varying v_d).
    pub fn w_dot_by_differences(
        eval: &dyn Fn(f64, ControllerState, Pose) -> LawOutput,
        st: ControllerState,
        pose: Pose,
    ) -> f64 {
        let w_at = |h: f64| {
            let o0 = eval(0.0, st, pose);
            let f = unicycle_rhs(pose.psi, o0.v, o0.omega);
            let mid = Pose::new(
                pose.x + 0.5 * h * f[0],
                pose.y + 0.5 * h * f[1],
                pose.psi + 0.5 * h * f[2],
            );
            let mid_st = ControllerState {
                theta: st.theta + 0.5 * h * o0.theta_dot,
                omega_s: st.omega_s + 0.5 * h * o0.omega_s_dot,
            };
            let om = eval(0.5 * h, mid_st, mid);
            let fm = unicycle_rhs(mid.psi, om.v, om.omega);
            let p1 = Pose::new(pose.x + h * fm[0], pose.y + h * fm[1], pose.psi + h * fm[2]);
            let s1 = ControllerState {
                theta: st.theta + h * om.theta_dot,
                omega_s: st.omega_s + h * om.omega_s_dot,
            };
            eval(h, s1, p1).w
        };
        let h = 1e-5;
        (w_at(h) - w_at(-h)) / (2.0 * h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq39_uses_the_half_track() {
        let [l, r] = wheel_speeds(0.2, 1.0, 0.05, 0.18);
        // Back through the unicycle: v = r(ω_R + ω_L)/2, ω = r(ω_R − ω_L)/B.
        assert!((0.05 * (l + r) / 2.0 - 0.2).abs() < 1e-15);
        assert!((0.05 * (r - l) / 0.18 - 1.0).abs() < 1e-14);
    }

    #[test]
    fn kinds_round_trip_by_name() {
        for k in ControllerKind::ALL {
            assert_eq!(ControllerKind::parse(k.name()), Ok(k));
        }
        let e = ControllerKind::parse("lqr").unwrap_err();
        assert!(
            e.contains("unknown controller `lqr`") && e.contains("samson"),
            "{e}"
        );
    }
}
