//! The twin fleet: every robot in one rapier world (issue 25, section 2).
//!
//! One [`RapierWorld`] holds every robot's chassis and the arena once; each
//! robot keeps its own motors, wheel loops, odometry and books
//! ([`TwinRobot`], in its [`TwinMember`] plant) with its own compiled
//! [`TwinModel`]. A physics step is [`TwinStepper::step_robots`], the lone
//! twin's stepping path: every robot's wheel, caster and motor forces on its
//! own chassis, then one rapier step that integrates them all and resolves
//! the contacts, chassis against chassis and against the arena, by impulses.
//! No pose or velocity is ever set.
//!
//! The robots share the world's constants: the physics step and the arena
//! come from robot 0 and every other robot must have the same (an error
//! otherwise). The laid-out world is robot 0's template's layout with every
//! chassis in it, in the fleet's order, so a one-robot fleet's world is the
//! lone twin's, bit for bit.

use std::sync::Arc;

use rapier2d_f64::prelude::IntegrationParameters;

use crate::sim::closed_loop::{AnyPlant, SimError};
use crate::sim::fleet::Fleet;
use crate::sim::fleet::run::RobotState;
use crate::sim::plant::twin::{
    RapierWorld, TwinMember, TwinModel, TwinRobot, TwinStart, TwinStepper, WorldRobots,
};

/// The rapier world a twin fleet shares (the state: rapier's sets) and the
/// stepper that steps it (working memory: a clone brings none and primes
/// its own at its first step, as a lone twin's clone does).
pub struct SharedWorld {
    rw: RapierWorld,
    params: IntegrationParameters,
    stepper: Option<TwinStepper>,
}

impl Clone for SharedWorld {
    fn clone(&self) -> Self {
        SharedWorld {
            rw: self.rw.clone(),
            params: self.params,
            stepper: None,
        }
    }
}

impl std::fmt::Debug for SharedWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedWorld")
            .field("robots", &self.rw.chassis.len())
            .finish_non_exhaustive()
    }
}

/// The fleet's members, as the stepper walks them.
struct Members<'a, 'f>(&'a mut [RobotState<'f>]);

impl WorldRobots for Members<'_, '_> {
    fn count(&self) -> usize {
        self.0.len()
    }

    fn robot(&mut self, i: usize) -> (&TwinModel, &mut TwinRobot) {
        match &mut self.0[i].plant {
            AnyPlant::Member(m) => (&m.model, &mut m.robot),
            _ => unreachable!("every robot of a twin fleet is a member of its world"),
        }
    }
}

impl SharedWorld {
    /// The fleet's world at t = 0, every robot at its initial pose, at
    /// rest, and each robot's plant in it (in the fleet's order).
    pub fn start(fleet: &Fleet) -> Result<(SharedWorld, Vec<AnyPlant>), SimError> {
        let models = compile(fleet)?;
        let lead = models[0].clone();
        let layout: Vec<_> = models
            .iter()
            .zip(&fleet.robots)
            .map(|(m, r)| (m.world(), r.scenario.initial_pose))
            .collect();
        let (mut rw, stepper) = lead
            .world()
            .build_fleet(&layout)
            .map_err(|e| SimError::Setup(format!("{e:#}")))?;
        let mut plants = Vec::with_capacity(models.len());
        for (i, (model, r)) in models.into_iter().zip(&fleet.robots).enumerate() {
            let chassis = rw.chassis[i];
            let start = TwinStart::AtRest(r.scenario.initial_pose);
            let robot = TwinRobot::start(&model, &mut rw, chassis, start)
                .map_err(|e| SimError::Setup(format!("robot {i} ({}): {e:#}", r.name)))?;
            plants.push(AnyPlant::Member(Box::new(TwinMember { model, robot })));
        }
        let world = SharedWorld {
            rw,
            params: *lead.world().params(),
            stepper: Some(stepper),
        };
        Ok((world, plants))
    }

    /// One physics step of every robot of `robots` (this world's members,
    /// in its order), together: [`TwinStepper::step_robots`].
    pub fn step(&mut self, robots: &mut [RobotState<'_>]) {
        let params = &self.params;
        self.stepper
            .get_or_insert_with(|| TwinStepper::new(params))
            .step_robots(params, &mut self.rw, &mut Members(robots));
    }
}

/// Each robot's twin model; the robots must share the world's physics step
/// and arena (robot 0's), and run without a `[firmware]` (a firmware drive
/// wraps a plant that steps alone).
fn compile(fleet: &Fleet) -> Result<Vec<Arc<TwinModel>>, SimError> {
    let first = &fleet.robots[0].scenario.env;
    let mut models = Vec::with_capacity(fleet.len());
    for (i, r) in fleet.robots.iter().enumerate() {
        let sc = &r.scenario;
        let refuse = |what: String| {
            SimError::Setup(format!(
                "{}: robot {i} ({}): {what}",
                fleet.source.display(),
                r.name
            ))
        };
        if sc.env.physics_dt != first.physics_dt {
            return Err(refuse(format!(
                "physics.dt is {} s but robot 0's is {} s: the robots of one rapier world share its step",
                sc.env.physics_dt, first.physics_dt
            )));
        }
        if sc.env.arena != first.arena {
            return Err(refuse(
                "its arena differs from robot 0's: the robots of one rapier world share one arena"
                    .into(),
            ));
        }
        if crate::sim::plant::firmware::FirmwareModel::of(&sc.robot).is_some() {
            return Err(refuse(
                "its robot has a [firmware] drive, which the twin fleet does not run yet: use --plant kinematic or drop [firmware]".into(),
            ));
        }
        let model = AnyPlant::twin_model(sc).map_err(|e| refuse(format!("{e:#}")))?;
        models.push(Arc::new(model));
    }
    Ok(models)
}
