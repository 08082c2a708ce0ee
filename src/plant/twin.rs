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

/// Placeholder until the twin lands (issue 3).
#[derive(Debug)]
pub struct Twin(crate::plant::kinematic::Unicycle);

impl Twin {
    pub fn new(
        _robot: &crate::robot::Robot,
        _env: &TwinEnv,
        _initial: crate::geometry::Pose,
    ) -> anyhow::Result<Self> {
        anyhow::bail!("the physics twin is not built yet")
    }
}

impl crate::plant::Plant for Twin {
    fn set_command(&mut self, cmd: &crate::plant::PlantCommand) {
        self.0.set_command(cmd)
    }
    fn step(&mut self) {
        self.0.step()
    }
    fn pose(&self) -> crate::geometry::Pose {
        self.0.pose()
    }
    fn velocity(&self) -> [f64; 2] {
        self.0.velocity()
    }
}
