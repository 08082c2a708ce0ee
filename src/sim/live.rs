//! A plant driven live: commands arrive as they come (from a ROS 2 `cmd_vel`,
//! a socket, a test), each held until the next, and stopped when none has
//! come for a timeout, as `diff_drive_controller`'s `cmd_vel_timeout` does.
//! The plant moves only through its command, exactly as the open-loop replay
//! drives it ([`crate::sim::open_loop::simulate`]): (v, ω) and the wheel
//! set-points of eq. 39 from the scenario's nominal r and B; the physics turns
//! them into motor torques and contact forces.
//!
//! No transport here: the ROS 2 bridge (`io::ros2`) and its runner
//! (`studies::ros2_sim`) feed [`LiveTwin::command`] and read [`LiveTwin::state`].

use crate::model::commands::CommandConversion;
use crate::model::geometry::{Pose, relative_to};
use crate::sim::closed_loop::{AnyPlant, PlantKind, SimError};
use crate::sim::controller::{unicycle_speeds, wheel_speeds};
use crate::sim::open_loop::scenario_conversion;
use crate::sim::plant::PlantCommand;
use crate::sim::scenario::Scenario;

/// `diff_drive_controller`'s default `cmd_vel_timeout` \[s\].
pub const CMD_VEL_TIMEOUT_S: f64 = 0.5;

/// Why a command was not taken.
#[derive(Debug, Clone, PartialEq)]
pub enum BadCommand {
    /// A component is NaN or infinite.
    NotFinite { v: f64, omega: f64 },
}

impl std::fmt::Display for BadCommand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BadCommand::NotFinite { v, omega } => write!(
                f,
                "a velocity command with a value that is not a finite number \
                 (linear.x = {v}, angular.z = {omega}) was ignored"
            ),
        }
    }
}

/// What the robot reports at one instant: the true pose, the wheel-encoder
/// odometry and the body twist the encoders measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveState {
    /// Simulated time since the start \[s\].
    pub t: f64,
    /// True pose of P in the world (the scenario's frame).
    pub truth: Pose,
    /// Encoder dead reckoning, in the frame of the start pose (REP 105's
    /// `odom`: the robot starts at its origin).
    pub odom: Pose,
    /// Forward speed from the wheel encoders, r (ω_l + ω_r) / 2 \[m/s\].
    pub v: f64,
    /// Yaw rate from the wheel encoders, r (ω_r − ω_l) / B \[rad/s\].
    pub omega: f64,
    /// `[left, right]` wheel angles, integrated spin \[rad\].
    pub wheel_angle: [f64; 2],
    /// `[left, right]` wheel spin speeds \[rad/s\].
    pub wheel_speed: [f64; 2],
    /// Is a command in force (false before the first and after a timeout)?
    pub commanded: bool,
}

/// The scenario's plant, its time, and the command in force.
pub struct LiveTwin {
    plant: AnyPlant,
    conv: CommandConversion,
    dt: f64,
    steps: u64,
    start: Pose,
    /// The command in force and the time it arrived (None: stopped).
    held: Option<(f64, PlantCommand)>,
    timeout: f64,
    wheel_angle: [f64; 2],
    timeouts: u64,
}

impl LiveTwin {
    /// The scenario's plant (`kind`) at its initial pose, at rest; its
    /// controller is not used.
    pub fn new(scenario: &Scenario, kind: PlantKind) -> Result<Self, SimError> {
        Ok(Self {
            plant: AnyPlant::new(scenario, kind)?,
            conv: scenario_conversion(scenario),
            dt: scenario.clock().dt(),
            steps: 0,
            start: scenario.initial_pose,
            held: None,
            timeout: CMD_VEL_TIMEOUT_S,
            wheel_angle: [0.0; 2],
            timeouts: 0,
        })
    }

    /// Simulated time \[s\].
    pub fn t(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// The physics step \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Physics steps taken since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The true pose now (what a pose sensor samples; cheaper than [`Self::state`]).
    pub fn truth(&self) -> Pose {
        self.plant.as_plant().pose()
    }

    /// Commands that timed out so far (each stop of the wheels for want of a new one).
    pub fn timeouts(&self) -> u64 {
        self.timeouts
    }

    /// Take (v, ω) from now on, as a `cmd_vel` Twist's linear.x and angular.z.
    pub fn command(&mut self, v: f64, omega: f64) -> Result<(), BadCommand> {
        if !(v.is_finite() && omega.is_finite()) {
            return Err(BadCommand::NotFinite { v, omega });
        }
        let (r, b) = (self.conv.wheel_radius, self.conv.wheel_separation);
        let cmd = PlantCommand {
            v,
            omega,
            wheel_speeds: wheel_speeds(v, omega, r, b),
        };
        self.plant.as_plant_mut().set_command(&cmd);
        self.held = Some((self.t(), cmd));
        Ok(())
    }

    /// Advance `n` physics steps, stopping the wheels (a zero command) once
    /// the command in force is older than the timeout.
    pub fn step(&mut self, n: u64) {
        for _ in 0..n {
            if let Some((t0, _)) = self.held
                && self.t() - t0 > self.timeout
            {
                self.plant
                    .as_plant_mut()
                    .set_command(&PlantCommand::default());
                self.held = None;
                self.timeouts += 1;
            }
            let plant = self.plant.as_plant_mut();
            plant.step();
            if let Some(w) = plant.wheels() {
                for (a, s) in self.wheel_angle.iter_mut().zip(w.speed) {
                    *a += s * self.dt;
                }
            }
            self.steps += 1;
        }
    }

    /// The robot now.
    pub fn state(&self) -> LiveState {
        let plant = self.plant.as_plant();
        let truth = plant.pose();
        let (r, b) = (self.conv.wheel_radius, self.conv.wheel_separation);
        let (wheel_speed, v, omega) = match plant.wheels() {
            Some(w) => {
                let [v, omega] = unicycle_speeds(w.speed, r, b);
                (w.speed, v, omega)
            }
            // A plant without wheels: its true body twist stands in for the encoders.
            None => {
                let [vx, vy] = plant.velocity();
                let v = vx * truth.psi.cos() + vy * truth.psi.sin();
                let omega = self.held.map_or(0.0, |(_, c)| c.omega);
                (wheel_speeds(v, omega, r, b), v, omega)
            }
        };
        LiveState {
            t: self.t(),
            truth,
            odom: relative_to(self.start, plant.odometry().unwrap_or(truth)),
            v,
            omega,
            wheel_angle: self.wheel_angle,
            wheel_speed,
            commanded: self.held.is_some(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::default_scenario_path;

    fn twin() -> LiveTwin {
        let sc = Scenario::load(&default_scenario_path()).unwrap();
        LiveTwin::new(&sc, PlantKind::Twin).unwrap()
    }

    #[test]
    fn held_command_drives_a_circle_of_radius_v_over_omega() {
        // Independent oracle: wheels at the set-points of (0.2, 0.5) roll a
        // circle of radius v/ω = 0.4 m; the encoders see it with nominal r, B.
        let mut lt = twin();
        let steps_per_s = (1.0 / lt.dt()).round() as u64;
        let mut pts = Vec::new();
        for _ in 0..8 {
            // Re-sent every 0.25 s, as a teleop node would, so no timeout.
            for _ in 0..4 {
                lt.command(0.2, 0.5).unwrap();
                lt.step(steps_per_s / 4);
            }
            pts.push(lt.state());
        }
        let s = lt.state();
        // ω is sampled inside the 2048-tick encoders' limit cycle, which
        // swings the yaw rate by up to 2.8 % (tests/twin.rs): 0.5053 rad/s
        // measured at 8 s with the motor coupled to its contact.
        assert!(
            (s.v - 0.2).abs() < 2e-3 && (s.omega - 0.5).abs() < 1.5e-2,
            "{s:?}"
        );
        // From 2 s on (past the wheels' spin-up) each odom point lies 0.4 m from the
        // circle's centre, which starts 0.4 m to the left of the start pose.
        for p in &pts[2..] {
            let r = p.odom.x.hypot(p.odom.y - 0.4);
            assert!((r - 0.4).abs() < 0.01, "{p:?}: r = {r}");
        }
        assert_eq!(lt.timeouts(), 0);
    }

    #[test]
    fn a_stale_command_stops_the_wheels_and_bad_ones_are_refused() {
        let mut lt = twin();
        let per_s = (1.0 / lt.dt()).round() as u64;
        lt.command(0.3, 0.0).unwrap();
        lt.step(per_s * 4 / 10);
        assert!(lt.state().commanded && lt.state().v > 0.1);
        // Past 0.5 s without a new command: stopped, counted, and the plant
        // brakes to rest by its motors within the next second.
        lt.step(per_s * 2 / 10);
        assert!(!lt.state().commanded);
        assert_eq!(lt.timeouts(), 1);
        lt.step(per_s);
        let s = lt.state();
        // Measured 1.8 mm/s, the wheels at 0.036 rad/s: a creep far below
        // one encoder tick per loop period (0.61 rad/s), which the loop
        // cannot see (it was below 1 mm/s while the motor step lost ~11 %
        // of its torque to the wheel spun alone).
        assert!(
            s.v.abs() < 5e-3 && s.wheel_speed.iter().all(|w| w.abs() < 0.1),
            "{s:?}"
        );
        let before = s.truth;
        lt.step(per_s / 2);
        let after = lt.state().truth;
        assert!((after.x - before.x).hypot(after.y - before.y) < 3e-3);
        for (v, w) in [
            (f64::NAN, 0.0),
            (0.1, f64::INFINITY),
            (f64::NEG_INFINITY, 0.0),
        ] {
            let e = lt.command(v, w).unwrap_err();
            assert!(e.to_string().contains("not a finite number"), "{e}");
        }
        assert!(!lt.state().commanded);
    }
}
