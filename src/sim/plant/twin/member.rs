//! A twin in a shared rapier world, as the sampled loop sees it.

use std::sync::Arc;

use super::{TwinModel, TwinRobot};
use crate::model::geometry::Pose;
use crate::sim::plant::{DynamicSummary, Plant, PlantCommand};
use crate::sim::trace::{Event, WheelSignals};

/// One robot of a twin fleet as the sampled loop sees it: its compiled
/// model (shared by its clones) and its state in the shared world. Its
/// accessors read what the last world step left; it is stepped only with
/// its world (`sim::fleet::twin::SharedWorld::step`).
#[derive(Debug, Clone)]
pub struct TwinMember {
    pub(crate) model: Arc<TwinModel>,
    pub(crate) robot: TwinRobot,
}

impl TwinMember {
    /// The compiled model.
    pub fn model(&self) -> &Arc<TwinModel> {
        &self.model
    }

    /// The robot's state in the shared world.
    pub fn robot(&self) -> &TwinRobot {
        &self.robot
    }
}

impl Plant for TwinMember {
    fn set_command(&mut self, cmd: &PlantCommand) {
        self.robot.set_command(&self.model, cmd);
    }

    /// A member moves only with its world: the fleet steps the world
    /// (`sim::fleet::twin::SharedWorld::step`) and never a member alone, which would step
    /// none of the other robots' forces and no contact.
    fn step(&mut self) {
        unreachable!("a robot of a shared rapier world is stepped with its world, never alone");
    }

    fn pose(&self) -> Pose {
        self.robot.pose()
    }

    fn velocity(&self) -> [f64; 2] {
        self.robot.velocity()
    }

    fn odometry(&self) -> Option<Pose> {
        Some(self.robot.odometry())
    }

    fn wheels(&self) -> Option<WheelSignals> {
        Some(self.robot.wheels())
    }

    fn drain_events(&mut self) -> Vec<Event> {
        self.robot.drain_events()
    }

    fn dynamic_summary(&self) -> Option<DynamicSummary> {
        Some(self.robot.dynamic_summary(&self.model))
    }
}
