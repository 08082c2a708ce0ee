//! Running a fleet: every robot's sampled loop, exactly as one robot's
//! ([`crate::sim::run_driven`]'s steps), in lockstep on the shared clock,
//! with the coordination term computed at each common update from what the
//! links hold ([`crate::sim::coordination::sync_term`]).
//!
//! At an update at t: the links deliver what is due by t; each robot forms
//! u_c from its current η_i = θ_i / ℓ_i and its neighbours' last messages,
//! and u̇_c from its own η̇_i = (v_s − ω_s)/ℓ_i + u_c and their communicated
//! η̇_j; the law gets (ℓ_i u_c, ℓ_i u̇_c) through
//! [`crate::sim::controller::maneuvering::evaluate_corrected`]; then each
//! robot's (η_i, η̇_i) is sent. With k_c = 0 no correction is formed, no
//! message is sent, and each robot runs the one-robot loop bit for bit.

use crate::sim::closed_loop::{
    AnyPlant, CommandShaper, LoopState, PlantKind, RunOptions, SimError, control_error,
    control_input,
};
use crate::sim::controller::maneuvering::SpeedCorrection;
use crate::sim::controller::{ControlOutput, Controller, LawRunner};
use crate::sim::coordination::links::{LinkCounts, Links};
use crate::sim::coordination::sync_term;
use crate::sim::fleet::twin::SharedWorld;
use crate::sim::fleet::{Fleet, FleetRobot};
use crate::sim::plant::DynamicSummary;
use crate::sim::trace::{Event, EventKind, Observer, Trace};

/// One robot's state in a fleet: its plant, its loop, its law.
#[derive(Debug, Clone)]
pub struct RobotState<'f> {
    /// Its plant.
    pub plant: AnyPlant,
    /// Its sampled loop (sensor, clock, rows).
    pub lp: LoopState,
    /// Its law and the law's state.
    pub law: LawRunner<'f>,
    shaper: CommandShaper,
}

/// A fleet's whole state: every robot's and the links'. `Clone` is a
/// snapshot (the model, [`Fleet`], is borrowed, never copied).
#[derive(Debug, Clone)]
pub struct FleetState<'f> {
    /// The robots, in the fleet's order.
    pub robots: Vec<RobotState<'f>>,
    /// The links between them.
    pub links: Links,
    /// The twin fleet's one rapier world (`None` on the kinematic plant,
    /// where each robot's plant steps alone).
    world: Option<SharedWorld>,
}

/// How a fleet run ended: each robot's dynamic summary and the links' counts.
#[derive(Debug, Clone, Default)]
pub struct FleetEnd {
    /// Each robot's dynamic summary (a physical plant only).
    pub dynamic: Vec<Option<DynamicSummary>>,
    /// What happened to the messages.
    pub links: LinkCounts,
}

impl<'f> FleetState<'f> {
    /// The fleet at t = 0 on the plant `kind` (the twin: every robot in one
    /// rapier world, [`SharedWorld`]; the kinematic plant: each robot's
    /// unicycle), each sensor seeded with its robot's seed (or `seed` for
    /// every robot).
    pub fn start(fleet: &'f Fleet, kind: PlantKind, seed: Option<u64>) -> Result<Self, SimError> {
        let (world, plants) = match kind {
            PlantKind::Twin => {
                let (w, plants) = SharedWorld::start(fleet)?;
                (Some(w), plants)
            }
            PlantKind::Kinematic => {
                let plants = fleet
                    .robots
                    .iter()
                    .map(|r| AnyPlant::new(&r.scenario, kind));
                (None, plants.collect::<Result<_, _>>()?)
            }
        };
        let robots = fleet
            .robots
            .iter()
            .zip(plants)
            .map(|(r, plant)| {
                let sc = &r.scenario;
                let mut lp = LoopState::start(sc, fleet.control_hz, seed.unwrap_or(sc.seed), None)?;
                lp.measure(plant.as_plant())?;
                Ok(RobotState {
                    plant,
                    lp,
                    law: sc.law_runner(),
                    shaper: CommandShaper::new(sc),
                })
            })
            .collect::<Result<_, SimError>>()?;
        Ok(Self {
            robots,
            links: Links::new(&fleet.graph, &fleet.links),
            world,
        })
    }

    /// From one common update to the next: the update (if the loops stand
    /// at one), then every robot's plant stepped, its command held, up to
    /// the next; `false` once the run's last step is reached. `stop` ends
    /// the run with [`SimError::Interrupted`].
    pub fn advance(
        &mut self,
        fleet: &Fleet,
        stop: Option<&std::sync::atomic::AtomicBool>,
        traces: &mut [Trace],
    ) -> Result<bool, SimError> {
        self.advance_with(fleet, stop, traces, &mut |_, _| {})
    }

    /// [`FleetState::advance`] with `adjust(i, out)` given robot i's law
    /// output at the update, to change before it is shaped and applied (a
    /// Python environment's actions); the law's state and the links are
    /// the law's own, whatever `adjust` does.
    pub fn advance_with(
        &mut self,
        fleet: &Fleet,
        stop: Option<&std::sync::atomic::AtomicBool>,
        traces: &mut [Trace],
        adjust: &mut dyn FnMut(usize, &mut ControlOutput),
    ) -> Result<bool, SimError> {
        if self.robots[0].lp.at_update() {
            self.update(fleet, traces, adjust)?;
        }
        if self.world.is_some() {
            return self.advance_together(stop, traces);
        }
        let mut more = false;
        for (r, obs) in self.robots.iter_mut().zip(traces.iter_mut()) {
            let law = &mut r.law;
            let mut hold = |dt| law.hold(dt);
            more |= r.lp.advance(r.plant.as_plant_mut(), &mut hold, stop, obs)?;
        }
        Ok(more)
    }

    /// The robots of one world to the next common update, physics step by
    /// physics step: each robot's loop before the step
    /// ([`LoopState::begin_step`]), the world's one step, each loop after
    /// it, as [`LoopState::advance`] does for a robot alone.
    fn advance_together(
        &mut self,
        stop: Option<&std::sync::atomic::AtomicBool>,
        traces: &mut [Trace],
    ) -> Result<bool, SimError> {
        let Some(world) = self.world.as_mut() else {
            unreachable!("called for a fleet in one world");
        };
        // Bounded: each pass is one physics step, and every loop ends at
        // the same last step.
        loop {
            let mut more = true;
            for (r, obs) in self.robots.iter_mut().zip(traces.iter_mut()) {
                let law = &mut r.law;
                let mut hold = |dt| law.hold(dt);
                more &=
                    r.lp.begin_step(r.plant.as_plant_mut(), &mut hold, stop, obs)?;
            }
            if !more {
                return Ok(false);
            }
            world.step(&mut self.robots);
            let mut update = false;
            for r in &mut self.robots {
                update |= r.lp.end_step(r.plant.as_plant())?;
            }
            if update {
                return Ok(true);
            }
        }
    }

    /// One common update: coordination terms, each robot's law, its row.
    fn update(
        &mut self,
        fleet: &Fleet,
        obs: &mut [Trace],
        adjust: &mut dyn FnMut(usize, &mut ControlOutput),
    ) -> Result<(), SimError> {
        let coordinated = fleet.k_c > 0.0;
        let k = self.robots[0].lp.step_index();
        let t_ns = fleet.robots[0].scenario.clock().t_ns(k);
        if coordinated {
            self.links.deliver(t_ns);
        }
        let mut states = Vec::with_capacity(self.robots.len());
        for (i, (r, m)) in self.robots.iter_mut().zip(&fleet.robots).enumerate() {
            let sc = &m.scenario;
            let (t, measured) = r.lp.update_point()?;
            if coordinated {
                r.law.correction = correction(fleet, m, i, &self.links, &r.law, t_ns, t);
            }
            let mut out = r
                .law
                .update(&control_input(sc, t, measured))
                .map_err(|e| control_error(t, e))?;
            adjust(i, &mut out);
            let u = r.shaper.shape(sc, t, measured, out)?;
            r.lp.apply(r.plant.as_plant_mut(), &u, &mut obs[i]);
            let theta_dot = r.law.held().map_or(0.0, |o| o.theta_dot);
            states.push((r.law.state.theta / m.theta_scale, theta_dot / m.theta_scale));
        }
        if coordinated {
            self.links.send_due(t_ns, &states);
        }
        Ok(())
    }
}

/// Robot `i`'s correction at `t_ns` (t \[s\]) in its own θ's units:
/// (ℓ u_c, ℓ u̇_c) with u_c on the normalised η.
fn correction(
    fleet: &Fleet,
    m: &FleetRobot,
    i: usize,
    links: &Links,
    law: &LawRunner<'_>,
    t_ns: i64,
    t: f64,
) -> SpeedCorrection {
    let l = m.theta_scale;
    let st = law.state;
    let term = sync_term(links, i, t_ns, st.theta / l, fleet.k_c, fleet.placement);
    let (v_d, _) = m.scenario.speed.at(t);
    // θ̇ = v_s − ω_s + ℓ u_c with v_s = v_d / s (eq. 10): what the law will
    // compute, needed first because u̇_c holds the robot's own η̇.
    let s = m.scenario.path.eval(st.theta).s();
    let eta_dot = (v_d / s - st.omega_s) / l + term.u;
    SpeedCorrection {
        u: l * term.u,
        u_dot: l * term.u_dot(eta_dot),
    }
}

/// Run `fleet` on the plant `kind`, one trace per robot in `traces` (one
/// per robot, in order). Stops at `opts.stop` like a one-robot run.
pub fn run_fleet(
    fleet: &Fleet,
    kind: PlantKind,
    opts: RunOptions<'_>,
    traces: &mut [Trace],
) -> Result<FleetEnd, SimError> {
    assert_eq!(traces.len(), fleet.len(), "one trace per robot");
    let mut st = FleetState::start(fleet, kind, opts.seed)?;
    start_events(fleet, kind, traces);
    // Bounded: every robot's loop ends at the same last step.
    while st.advance(fleet, opts.stop, traces)? {}
    Ok(FleetEnd {
        dynamic: st
            .robots
            .iter()
            .map(|r| r.plant.as_plant().dynamic_summary())
            .collect(),
        links: st.links.counts(),
    })
}

/// Each robot's first event.
pub fn start_events(fleet: &Fleet, kind: PlantKind, traces: &mut [Trace]) {
    for (r, obs) in fleet.robots.iter().zip(traces.iter_mut()) {
        obs.event(&Event::note(
            0,
            EventKind::Start,
            format!(
                "start: fleet {} robot {} on the {} plant, {} s",
                fleet.name,
                r.name,
                kind.name(),
                fleet.duration()
            ),
        ));
    }
}
