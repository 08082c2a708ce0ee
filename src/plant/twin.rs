//! The rapier2d physics twin of the Garcia. (Being written: see issue 3.)

use serde::Deserialize;

use crate::arena::Arena;

/// Wheel–floor contact model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// Velocity-level no-slip constraint clamped to the friction circle (default).
    #[default]
    Constraint,
    /// A smooth slip-based tyre model.
    SlipTyre,
}

/// The world the twin lives in: everything that is not the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinEnv {
    /// Physics step [s] (rapier's `dt`), default 1 ms.
    pub physics_dt: f64,
    /// Wheel–floor friction coefficient μ.
    pub friction: f64,
    /// Gravity, acting out of the plane [m/s²].
    pub gravity: f64,
    pub contact_model: ContactModel,
    pub arena: Arena,
}
