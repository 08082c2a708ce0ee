//! The path-following task of a fleet, one agent per robot (the PettingZoo
//! environment of `garcia_twin.multiagent`): each robot's action,
//! observation, reward and termination are the one-robot task's
//! ([`crate::sim::gym_task`]) on its own path, stepped in lockstep by
//! [`FleetState::advance_with`], the coordination term computed as in a
//! fleet run.
//!
//! **Action** of robot i, `a ∈ [−1, 1]²`, scaled as the one-robot task's
//! ([`ActionLimits::command`], twist or wheels). By default it *is* the
//! command, as in the one-robot environment, and the robot's law only keeps
//! its path parameter θ_i (and so what it tells its neighbours). With
//! `residual` the scaled action is *added* to the command of the robot's
//! coordinated law: a = 0 is then the fleet run, row for row.
//!
//! **Observation** of robot i: the one-robot task's ([`PathFollow::observe`])
//! followed by δ_i = η_i − mean_j η_j, its normalised path parameter
//! (η = θ / ℓ) less the fleet's mean: how far ahead of the others it is.

use crate::sim::SimError;
use crate::sim::controller::{self, Command, ControlOutput};
use crate::sim::fleet::Fleet;
use crate::sim::fleet::run::FleetState;
use crate::sim::gym_task::{Outcome, PathFollow, StepSignals, TaskConfig};
use crate::sim::trace::{EventKind, Trace};

/// The task over an episode: each robot's one-robot task state.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetTask {
    robots: Vec<PathFollow>,
    residual: bool,
    /// Each robot's last command as wheel speeds \[rad/s\] (eq. 39), the
    /// observation's wheel speeds on a plant without wheels.
    sent: Vec<[f64; 2]>,
}

impl FleetTask {
    /// The task at the start of an episode of `fleet`: `residual` says
    /// whether an action is added to the law's command (else it is the command).
    pub fn new(fleet: &Fleet, config: &TaskConfig, residual: bool) -> Self {
        let period = 1.0 / fleet.control_hz;
        Self {
            robots: fleet
                .robots
                .iter()
                .map(|r| PathFollow::new(&r.scenario, config.clone(), period))
                .collect(),
            residual,
            sent: vec![[0.0; 2]; fleet.len()],
        }
    }

    /// Length of one robot's observation: the one-robot task's and δ_i.
    pub fn obs_len(&self) -> usize {
        self.robots[0].config().obs_len() + 1
    }

    /// Write every robot's observation at the current update into `out`
    /// (robot i at `out[i * obs_len..]`).
    pub fn observe(&mut self, fleet: &Fleet, st: &FleetState<'_>, out: &mut [f64]) {
        let m = self.obs_len();
        let etas: Vec<f64> = st
            .robots
            .iter()
            .zip(&fleet.robots)
            .map(|(r, f)| r.law.state.theta / f.theta_scale)
            .collect();
        let mean = etas.iter().sum::<f64>() / etas.len() as f64;
        for (i, (task, r)) in self.robots.iter_mut().zip(&st.robots).enumerate() {
            let sc = &fleet.robots[i].scenario;
            let wheels = match r.plant.as_plant().wheels() {
                Some(w) => w.speed,
                None => self.sent[i],
            };
            let o = &mut out[i * m..(i + 1) * m];
            task.observe(sc, r.lp.measured(), wheels, &mut o[..m - 1]);
            o[m - 1] = etas[i] - mean;
        }
    }

    /// One control period: robot i's action `actions[i]` (or zero where
    /// `active[i]` is false: a robot whose agent is gone), then each robot's
    /// judgement. `Ok(None)` once the run's end was already reached; a
    /// non-finite action is an error naming the robot.
    pub fn step(
        &mut self,
        fleet: &Fleet,
        st: &mut FleetState<'_>,
        actions: &[[f64; 2]],
        active: &[bool],
        traces: &mut [Trace],
    ) -> Result<Option<(Vec<Outcome>, bool)>, FleetStepError> {
        if st.robots[0].lp.finished() {
            return Ok(None);
        }
        let mut cmds = Vec::with_capacity(actions.len());
        for (i, (task, &a)) in self.robots.iter().zip(actions).enumerate() {
            let a = if active[i] { a } else { [0.0; 2] };
            let (cmd, _) = task
                .limits()
                .command(task.config().action, a)
                .map_err(|e| FleetStepError::Action(format!("robot {i}: {e}")))?;
            cmds.push(cmd);
        }
        let t0 = st.robots[0].lp.t();
        let marks: Vec<usize> = traces.iter().map(|t| t.events.len()).collect();
        let (residual, sent) = (self.residual, &mut self.sent);
        let mut adjust = |i: usize, out: &mut ControlOutput| {
            apply(fleet, residual, cmds[i], &mut sent[i], i, out);
        };
        let mut more = st
            .advance_with(fleet, None, traces, &mut adjust)
            .map_err(FleetStepError::Sim)?;
        if more && st.robots[0].lp.finished() {
            // The update at the end (t = duration): its row, as a fleet
            // run writes it, with the zero action; no period follows.
            let zero = |i: usize| {
                self.robots[i]
                    .limits()
                    .command(self.robots[i].config().action, [0.0; 2])
            };
            let zeros: Vec<Command> = (0..cmds.len())
                .map(|i| zero(i).expect("zero is finite").0)
                .collect();
            let sent = &mut self.sent;
            let mut adjust = |i: usize, out: &mut ControlOutput| {
                apply(fleet, residual, zeros[i], &mut sent[i], i, out);
            };
            more = st
                .advance_with(fleet, None, traces, &mut adjust)
                .map_err(FleetStepError::Sim)?;
        }
        let outcomes = self.judge(fleet, st, t0, &marks, traces);
        Ok(Some((outcomes, !more)))
    }

    /// Each robot's reward and termination for the step that began at `t0`
    /// \[s\], its events from `marks` on.
    fn judge(
        &mut self,
        fleet: &Fleet,
        st: &FleetState<'_>,
        t0: f64,
        marks: &[usize],
        traces: &[Trace],
    ) -> Vec<Outcome> {
        self.robots
            .iter_mut()
            .zip(&st.robots)
            .enumerate()
            .map(|(i, (task, r))| {
                let sc = &fleet.robots[i].scenario;
                let plant = r.plant.as_plant();
                let sig = StepSignals {
                    truth: plant.pose(),
                    collided: traces[i].events[marks[i]..]
                        .iter()
                        .any(|e| e.kind() == EventKind::Collision),
                    loads: plant
                        .wheels()
                        .map(|w| [w.normal_load[0], w.normal_load[1], w.caster_load]),
                    v_d: sc.speed.at(t0).0,
                };
                task.judge(sc, &sig)
            })
            .collect()
    }
}

/// Robot i's command at an update: `cmd` instead of the law's `out`, or
/// added to it (`residual`); `sent` gets it as wheel speeds (eq. 39).
fn apply(
    fleet: &Fleet,
    residual: bool,
    cmd: Command,
    sent: &mut [f64; 2],
    i: usize,
    out: &mut ControlOutput,
) {
    let sc = &fleet.robots[i].scenario;
    let (r, b) = (sc.controller_wheel_radius, sc.controller_wheel_separation);
    out.command = if residual {
        add(out.command, cmd, r, b)
    } else {
        cmd
    };
    *sent = match out.command {
        Command::Twist { v, omega } => controller::wheel_speeds(v, omega, r, b),
        Command::Wheels { left, right } => [left, right],
    };
}

/// Why a fleet step could not be taken.
#[derive(Debug, Clone)]
pub enum FleetStepError {
    /// An action that is no number in range (the robot and the reason).
    Action(String),
    /// The run stopped (a non-finite pose, a law that gave up).
    Sim(SimError),
}

/// `base + delta`, in `base`'s kind (a twist delta becomes wheel speeds by
/// eq. 39 with the controller's r and B when the law commands wheels, and
/// the reverse).
fn add(base: Command, delta: Command, r: f64, b: f64) -> Command {
    match (base, delta) {
        (Command::Twist { v, omega }, Command::Twist { v: dv, omega: dw }) => Command::Twist {
            v: v + dv,
            omega: omega + dw,
        },
        (Command::Twist { v, omega }, Command::Wheels { left, right }) => {
            let [l, rt] = controller::wheel_speeds(v, omega, r, b);
            Command::Wheels {
                left: l + left,
                right: rt + right,
            }
        }
        (Command::Wheels { left, right }, d) => {
            let [dl, dr] = match d {
                Command::Twist { v, omega } => controller::wheel_speeds(v, omega, r, b),
                Command::Wheels { left, right } => [left, right],
            };
            Command::Wheels {
                left: left + dl,
                right: right + dr,
            }
        }
    }
}
