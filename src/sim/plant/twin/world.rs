//! The rapier world: the chassis as one dynamic body, the arena as static colliders.

use anyhow::{Context, Result, bail};
use rapier2d_f64::math::Vector;
use rapier2d_f64::prelude::{
    BroadPhaseBvh, CCDSolver, ColliderBuilder, ColliderHandle, ColliderSet, ImpulseJointSet,
    IntegrationParameters, IslandManager, MassProperties, MultibodyJointSet, NarrowPhase,
    PhysicsPipeline, PhysicsWorld, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle,
    RigidBodySet, SoftBodySet,
};

use super::TwinEnv;
use crate::model::arena::Obstacle;
use crate::model::geometry::Pose;
use crate::model::robot::Robot;

/// Marks the chassis collider in `user_data`; obstacles carry their index.
pub const CHASSIS_TAG: u128 = u128::MAX;

/// The rapier side of a twin's state, pure data: rapier's sets (bodies,
/// colliders, islands, broad and narrow phase, joints; what rapier's
/// snapshots hold) and the handles of the chassis. A clone is a snapshot.
/// The constants (gravity zero, the integration parameters) are the model's
/// ([`WorldTemplate::params`]); the workspace that steps it is the
/// stepper's ([`TwinStepper`]).
#[derive(Clone)]
pub struct RapierWorld {
    pub islands: IslandManager,
    pub broad_phase: BroadPhaseBvh,
    pub narrow_phase: NarrowPhase,
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    pub impulse_joints: ImpulseJointSet,
    pub multibody_joints: MultibodyJointSet,
    pub soft_bodies: SoftBodySet,
    /// Each robot's chassis, in the order laid out (one for a lone twin).
    pub chassis: Vec<Chassis>,
}

/// One robot's chassis in a [`RapierWorld`]: its body and its collider.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chassis {
    /// The chassis' body.
    pub body: RigidBodyHandle,
    /// The chassis' collider (its footprint).
    pub collider: ColliderHandle,
}

/// What steps a [`RapierWorld`]: rapier's physics pipeline and CCD solver,
/// both working memory only (rapier: the pipeline "only contains temporary
/// working memory (workspace buffers)", the CCD solver is "workspace only:
/// not part of a snapshot"), owned by whoever steps and kept across its
/// steps, resets and states so that their buffers keep their capacity.
///
/// Any stepper steps any twin world the same, bit for bit (tests
/// `a_clone_with_a_used_stepper_has_the_same_future` and
/// `a_reset_state_has_the_future_of_a_fresh_one_bit_for_bit`): a pipeline
/// keeps no state of a world between steps but its joint selection, and every
/// twin world is empty of joints, as is the selection every pipeline here
/// last made (see [`primed_pipeline`]); the CCD solver's one cache, the fixed
/// colliders, is dropped by rapier at every step in which a body was touched
/// through its API, as the twin touches the chassis every step.
pub struct TwinStepper {
    pipeline: PhysicsPipeline,
    ccd: CCDSolver,
}

impl TwinStepper {
    /// A stepper for worlds of these integration parameters, its pipeline
    /// primed ([`primed_pipeline`], about 0.1 to 0.3 ms).
    pub fn new(params: &IntegrationParameters) -> Self {
        Self {
            pipeline: primed_pipeline(*params),
            ccd: CCDSolver::new(),
        }
    }

    /// One physics step of rapier alone: what `PhysicsWorld::step` does,
    /// with no hooks and no event handler, gravity zero (the twin's is out of
    /// the plane).
    pub fn step_world(&mut self, params: &IntegrationParameters, w: &mut RapierWorld) {
        self.pipeline.step(
            Vector::ZERO,
            params,
            &mut w.islands,
            &mut w.broad_phase,
            &mut w.narrow_phase,
            &mut w.bodies,
            &mut w.colliders,
            &mut w.impulse_joints,
            &mut w.multibody_joints,
            &mut w.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

/// The recipe of a twin's rapier world, compiled once per model: the chassis
/// body (its mass properties) and collider, the arena's colliders (their
/// shapes checked here) and the integration parameters (the step).
/// [`WorldTemplate::build`] lays a world out from it with the chassis at a pose.
#[derive(Clone)]
pub struct WorldTemplate {
    params: IntegrationParameters,
    body: RigidBodyBuilder,
    collider: ColliderBuilder,
    obstacles: Vec<ColliderBuilder>,
}

impl WorldTemplate {
    /// The chassis of `robot` and the arena of `env` (an obstacle rapier
    /// refuses is an error naming it).
    pub fn new(robot: &Robot, env: &TwinEnv) -> Result<Self> {
        let g = &robot.geometry;
        let m = &robot.inertia;
        // Body origin = P, the axle midpoint; the mass properties are set
        // explicitly and the collider has zero density so it adds nothing.
        let body = RigidBodyBuilder::dynamic()
            .linear_damping(0.0)
            .angular_damping(0.0)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                Vector::new(m.com_x, m.com_y),
                m.mass,
                m.yaw_inertia,
            ));
        let centre_x = g.axle_to_nose - 0.5 * g.length;
        let collider = ColliderBuilder::cuboid(0.5 * g.length, 0.5 * g.width)
            .translation(Vector::new(centre_x, 0.0))
            .density(0.0)
            .user_data(CHASSIS_TAG);
        let obstacles = env
            .arena
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                Ok(obstacle_collider(o)
                    .with_context(|| format!("arena.obstacles[{i}]"))?
                    .user_data(i as u128))
            })
            .collect::<Result<_>>()?;
        let params = IntegrationParameters {
            dt: env.physics_dt,
            // Recycled contact pairs keep stale points (up to 5 cm off); the
            // collision report needs the current distances.
            contact_recycling: false,
            ..IntegrationParameters::default()
        };
        Ok(Self {
            params,
            body,
            collider,
            obstacles,
        })
    }

    /// rapier's integration parameters of every step (`dt` from `env.physics_dt`).
    pub fn params(&self) -> &IntegrationParameters {
        &self.params
    }

    /// A new world with the chassis at `initial`, at rest, and the stepper
    /// that laid it out (its pipeline primed by the layout, so that a new
    /// twin needs no second priming).
    pub fn build(&self, initial: Pose) -> Result<(RapierWorld, TwinStepper)> {
        self.lay_out(&[(self, initial)], true)
    }

    /// A new world of several robots: each chassis of `robots` (its
    /// template's body and collider) at its pose, in that order, then this
    /// template's arena once; this template's integration parameters. With
    /// one robot, the world [`WorldTemplate::build`] lays out, bit for bit.
    pub fn build_fleet(
        &self,
        robots: &[(&WorldTemplate, Pose)],
    ) -> Result<(RapierWorld, TwinStepper)> {
        self.lay_out(robots, true)
    }

    /// The same world without [`prime_joint_buffers`] (for the test that the
    /// priming changes nothing).
    #[cfg(test)]
    pub fn unprimed(&self, initial: Pose) -> Result<(RapierWorld, TwinStepper)> {
        self.lay_out(&[(self, initial)], false)
    }

    /// The layout in a `PhysicsWorld`, rapier's bundle of sets and
    /// workspace, then taken apart: its sets are the state, its pipeline and
    /// CCD solver the stepper.
    fn lay_out(
        &self,
        robots: &[(&WorldTemplate, Pose)],
        prime: bool,
    ) -> Result<(RapierWorld, TwinStepper)> {
        if let Some((_, initial)) = robots.iter().find(|(_, p)| !p.is_finite()) {
            bail!("initial pose must be finite, got {initial:?}");
        }
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters = self.params;
        if prime {
            prime_joint_buffers(&mut world);
        }
        let chassis = robots
            .iter()
            .map(|(t, initial)| {
                let body = t
                    .body
                    .clone()
                    .translation(Vector::new(initial.x, initial.y))
                    .rotation(initial.psi);
                let (body, collider) = world.insert(body, t.collider.clone());
                Chassis { body, collider }
            })
            .collect();
        for c in &self.obstacles {
            world.insert_collider(c.clone(), None);
        }
        // A zero-dt step only applies the user changes (mass properties, poses).
        world.integration_parameters.dt = 0.0;
        world.step();
        let PhysicsWorld {
            physics_pipeline,
            ccd_solver,
            islands,
            broad_phase,
            narrow_phase,
            bodies,
            colliders,
            impulse_joints,
            multibody_joints,
            soft_bodies,
            ..
        } = world;
        let rw = RapierWorld {
            islands,
            broad_phase,
            narrow_phase,
            bodies,
            colliders,
            impulse_joints,
            multibody_joints,
            soft_bodies,
            chassis,
        };
        let stepper = TwinStepper {
            pipeline: physics_pipeline,
            ccd: ccd_solver,
        };
        Ok((rw, stepper))
    }
}

/// A new physics pipeline primed as [`prime_joint_buffers`] primes a new
/// world's, on a throw-away world with the same integration parameters: its
/// joint buffers allocated, then one step of the emptied world so that its
/// joint selection is empty again (a world that has no joints, as the twin's,
/// may reuse the selection the pipeline holds: the pipeline invalidates the
/// joint set's memo only on its own first step, which was the throw-away's).
/// Workspace only: the future of the world it then steps does not depend on
/// it (test `a_clone_with_a_used_stepper_has_the_same_future`).
fn primed_pipeline(params: IntegrationParameters) -> PhysicsPipeline {
    let mut scratch = PhysicsWorld::new();
    scratch.gravity = Vector::ZERO;
    scratch.integration_parameters = params;
    prime_joint_buffers(&mut scratch);
    scratch.step();
    std::mem::take(&mut scratch.physics_pipeline)
}

/// Joints one colour must hold for rapier to lay it out in SIMD chunks
/// (`JOINT_BATCH · LAYOUT_REF_WORKERS / 2` in rapier 0.36's staged solver).
const PRIMING_JOINTS: usize = 64;

/// Give rapier's joint buffers an allocation before the robot exists: one
/// step of throw-away bodies pinned to a throw-away anchor, all removed again.
///
/// Why: rapier 0.36 lays its joints out anew on every step after a body was
/// touched through its API (the twin touches the chassis every step to apply
/// its impulses), joints or not, and clears four empty buffers with a
/// zero-length `write_bytes` at their dangling address (in page 0); on the
/// steps it keeps the layout it compares two empty joint lists, a zero-length
/// `memcmp` at such addresses. glibc's AVX-512/EVEX `memset` and `memcmp` do
/// a masked store or load there, and a masked-out access to an unmapped page
/// costs about 150 ns on the project's AMD EPYC (fault suppression, against
/// 1 ns at a mapped address): about 0.3 µs of a touched step, 0.13 µs of an
/// untouched one. Once allocated the buffers keep their capacity (rapier
/// clears, never frees them) and the same calls cost nothing. Without effect
/// on the physics: every priming body and joint is gone before the chassis is
/// inserted (test `priming_leaves_the_motion_bit_for_bit`).
fn prime_joint_buffers(world: &mut PhysicsWorld) {
    let anchor = world.insert_body(RigidBodyBuilder::fixed());
    let unit = MassProperties::new(Vector::ZERO, 1.0, 1.0);
    let bodies: Vec<RigidBodyHandle> = (0..PRIMING_JOINTS)
        .map(|i| {
            let b = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .translation(Vector::new(i as f64, 0.0))
                    .additional_mass_properties(unit),
            );
            // Each pin has its own body: one colour, SIMD chunks.
            world.insert_impulse_joint(anchor, b, RevoluteJointBuilder::new());
            b
        })
        .collect();
    // A second joint on one body takes another colour, too small for SIMD:
    // the scalar buffers.
    world.insert_impulse_joint(bodies[0], bodies[1], RevoluteJointBuilder::new());
    world.step();
    // Removing a body removes its joints.
    for b in bodies {
        world.remove_body(b);
    }
    world.remove_body(anchor);
}

fn obstacle_collider(o: &Obstacle) -> Result<ColliderBuilder> {
    Ok(match o {
        Obstacle::Rectangle {
            center,
            size,
            angle,
        } => ColliderBuilder::cuboid(0.5 * size[0], 0.5 * size[1])
            .translation(Vector::new(center[0], center[1]))
            .rotation(*angle),
        Obstacle::Circle { center, radius } => {
            ColliderBuilder::ball(*radius).translation(Vector::new(center[0], center[1]))
        }
        Obstacle::Polygon { points } => {
            let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p[0], p[1])).collect();
            ColliderBuilder::convex_polyline(pts)
                .context("not a valid convex polygon (counter-clockwise, non-degenerate)")?
        }
    })
}
