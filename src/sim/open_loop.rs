//! Open-loop driving: a plant moved by a schedule of commands instead of the
//! controller. Two users:
//!
//! - a scenario's `[commands]` table ([`CommandSchedule`], a model type):
//!   excitation runs for
//!   calibration, run like any scenario ([`run_scenario`]), recorded and logged;
//! - replay and calibration ([`simulate`]): a plant started at a pose and driven
//!   by a log's commands at their timestamps, held in between, sampled at the
//!   log's pose times.

use std::path::Path;

use crate::model::clock::Clock;
use crate::model::commands::{CommandConversion, CommandSchedule, Timed};
use crate::model::geometry::{Pose, wrap_angle};
use crate::sim::closed_loop::{CommandSource, RunEnd, RunOptions, SimError, Update, run_driven};
use crate::sim::plant::{Plant, PlantCommand};
use crate::sim::scenario::Scenario;
use crate::sim::trace::{ControlSignals, Observer};

// The schedule is a scenario's data (`model::commands`); the command it
// sends is the plant's input type, so that conversion lives here, with the
// plant it drives.
impl CommandSchedule {
    /// The command sent at `t`; `conv` turns (v, ω) into wheel speeds and back.
    pub fn command_at(&self, t: f64, conv: CommandConversion) -> PlantCommand {
        let (_, wheels) = self.points();
        let [a, b] = self.value_at(t);
        let (r, sep) = (conv.wheel_radius, conv.wheel_separation);
        if wheels {
            let [v, omega] = crate::sim::controller::unicycle_speeds([a, b], r, sep);
            PlantCommand {
                v,
                omega,
                wheel_speeds: [a, b],
            }
        } else {
            PlantCommand {
                v: a,
                omega: b,
                wheel_speeds: crate::sim::controller::wheel_speeds(a, b, r, sep),
            }
        }
    }
}

/// The conversion a scenario's robot driver uses: the asset's nominal r and B.
pub fn scenario_conversion(sc: &Scenario) -> CommandConversion {
    CommandConversion {
        wheel_radius: sc.controller_wheel_radius,
        wheel_separation: sc.controller_wheel_separation,
    }
}

/// The open-loop source of the sampled loop: the schedule's command at each update.
struct Scheduled<'a> {
    schedule: &'a CommandSchedule,
    conv: CommandConversion,
}

impl CommandSource for Scheduled<'_> {
    fn update(&mut self, t: f64, _measured: Pose, truth: Pose) -> Result<Update, SimError> {
        let cmd = self.schedule.command_at(t, self.conv);
        Ok(Update {
            command: cmd,
            // No path: the reference is the robot itself, the errors zero.
            control: ControlSignals {
                v: cmd.v,
                omega: cmd.omega,
                reference: truth,
                ..ControlSignals::default()
            },
            warning: None,
        })
    }

    fn start_note(&self) -> &'static str {
        "open loop ([commands]) "
    }

    fn rows_hint(&self, steps: u64, dt: f64) -> Option<usize> {
        Some((steps as f64 * self.schedule.rate_hz * dt) as usize + 1)
    }
}

/// Run an open-loop scenario: the schedule sent at its rate, the sensor on
/// its own, one [`Sample`](crate::sim::trace::Sample) per command update (the closed loop's
/// [`run_driven`], with the schedule in the controller's place).
pub fn run_scenario(
    scenario: &Scenario,
    schedule: &CommandSchedule,
    plant: &mut dyn Plant,
    plant_name: &str,
    opts: RunOptions<'_>,
    obs: &mut dyn Observer,
) -> Result<RunEnd, SimError> {
    let mut source = Scheduled {
        schedule,
        conv: scenario_conversion(scenario),
    };
    run_driven(
        scenario,
        plant,
        plant_name,
        schedule.rate_hz,
        &mut source,
        opts,
        obs,
    )
}

/// Physics step of a time `t` after `t_start`, and the fraction past it (0 on a step).
fn step_of(t: f64, t_start: f64, dt: f64) -> (u64, f64) {
    let s = ((t - t_start) / dt).max(0.0);
    let k = s.round();
    // Times on the physics grid (up to print round-off) are exact steps.
    if (s - k).abs() < 1e-6 {
        (k as u64, 0.0)
    } else {
        (s.floor() as u64, s - s.floor())
    }
}

/// Blend two poses (heading along the shorter arc).
fn lerp(a: Pose, b: Pose, s: f64) -> Pose {
    Pose::new(
        a.x + s * (b.x - a.x),
        a.y + s * (b.y - a.y),
        wrap_angle(a.psi + s * wrap_angle(b.psi - a.psi)),
    )
}

/// Drive `plant` (at time `t_start` now) by `commands` (in time order; each
/// applies from the physics step nearest its time and holds until the next;
/// the last one at or before `t_start` applies from the start) and return its
/// true pose at each of the increasing `query` times (linear interpolation
/// between physics steps; `query` times before `t_start` give the start pose).
/// Stops early, with the poses so far, if the plant's pose turns non-finite.
///
/// Not [`run_driven`]: a log has no sensor to simulate and no command rate;
/// its commands apply at their own timestamps and the plant is read between
/// physics steps.
pub fn simulate(
    plant: &mut dyn Plant,
    clock: Clock,
    t_start: f64,
    commands: &[Timed<PlantCommand>],
    query: &[f64],
) -> Vec<Pose> {
    let dt = clock.dt();
    let mut out = Vec::with_capacity(query.len());
    let Some(&last) = query.last() else {
        return out;
    };
    let (last_step, frac) = step_of(last, t_start, dt);
    let n = last_step + u64::from(frac > 0.0);
    // Each command applies from the physics step nearest its time (those before
    // the start from step 0, the last of them winning).
    let apply_step = |t: f64| ((t - t_start) / dt).round().max(0.0) as u64;
    let mut ci = 0;
    let mut qi = 0;
    let mut prev = plant.pose();
    for k in 0..=n {
        let pose = plant.pose();
        if !pose.is_finite() {
            return out;
        }
        // Queries between step k-1 and k, then on step k.
        while qi < query.len() {
            let (qk, s) = step_of(query[qi], t_start, dt);
            if s > 0.0 && qk + 1 == k {
                out.push(lerp(prev, pose, s));
            } else if s == 0.0 && qk == k {
                out.push(pose);
            } else {
                break;
            }
            qi += 1;
        }
        if k == n {
            break;
        }
        while ci < commands.len() && apply_step(commands[ci].t) <= k {
            plant.set_command(&commands[ci].value);
            ci += 1;
        }
        prev = pose;
        plant.step();
    }
    out
}

/// A named scenario file of `scenarios/calibration/`, for tests and docs.
pub fn calibration_scenario(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios/calibration")
        .join(format!("{name}.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Checker;
    use crate::sim::plant::kinematic::{Unicycle, unicycle_exact};

    fn sched(points: Vec<[f64; 3]>) -> CommandSchedule {
        CommandSchedule {
            rate_hz: 100.0,
            wheels: None,
            twist: Some(points),
        }
    }

    #[test]
    fn schedule_is_piecewise_linear_with_steps() {
        let s = sched(vec![
            [0.0, 0.0, 1.0],
            [1.0, 0.2, 1.0],
            [1.0, 0.5, 0.0],
            [2.0, 0.5, 0.0],
        ]);
        assert_eq!(s.value_at(-1.0), [0.0, 1.0]);
        assert!((s.value_at(0.5)[0] - 0.1).abs() < 1e-15);
        assert_eq!(s.value_at(1.0), [0.5, 0.0]);
        assert_eq!(s.value_at(9.0), [0.5, 0.0]);
        let c = Checker::new(Path::new("s.toml"));
        let clock = Clock::from_seconds(1e-3).unwrap();
        assert!(s.validate(&c, clock).is_ok());
        let bad = sched(vec![[1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]);
        let e = bad.validate(&c, clock).unwrap_err();
        assert_eq!(e.key, "commands.twist[1]");
        let both = CommandSchedule {
            wheels: Some(vec![[0.0, 1.0, 1.0]]),
            ..s.clone()
        };
        assert!(
            both.validate(&c, clock)
                .unwrap_err()
                .reason
                .contains("not both")
        );
        let nan = sched(vec![[0.0, f64::NAN, 0.0]]);
        assert!(
            nan.validate(&c, clock)
                .unwrap_err()
                .reason
                .contains("not finite")
        );
        let fast = CommandSchedule {
            rate_hz: 5000.0,
            ..s
        };
        assert_eq!(
            fast.validate(&c, clock).unwrap_err().key,
            "commands.rate_hz"
        );
    }

    #[test]
    fn simulate_holds_commands_and_samples_between_steps() {
        // The unicycle under held (v, ω): exact arcs give an independent oracle.
        let clock = Clock::from_seconds(1e-3).unwrap();
        let cmd = |v, omega| PlantCommand {
            v,
            omega,
            wheel_speeds: [0.0; 2],
        };
        let commands = vec![
            Timed {
                t: -0.5,
                value: cmd(0.3, 0.0),
            },
            Timed {
                t: 0.2,
                value: cmd(0.3, 1.0),
            },
        ];
        let p0 = Pose::new(1.0, -1.0, 0.3);
        let mut plant = Unicycle::new(p0, clock.dt());
        let q = [0.0, 0.1, 0.2, 0.35, 0.5];
        let got = simulate(&mut plant, clock, 0.0, &commands, &q);
        assert_eq!(got.len(), q.len());
        let a = unicycle_exact(p0, 0.3, 0.0, 0.2);
        for (i, &t) in q.iter().enumerate() {
            let want = if t <= 0.2 {
                unicycle_exact(p0, 0.3, 0.0, t)
            } else {
                unicycle_exact(a, 0.3, 1.0, t - 0.2)
            };
            let e = (got[i].x - want.x).hypot(got[i].y - want.y);
            assert!(
                e < 1e-12 && (got[i].psi - want.psi).abs() < 1e-12,
                "t = {t}: {e}"
            );
        }
        // Between steps: linear interpolation of the straight part is exact.
        let mut plant = Unicycle::new(p0, clock.dt());
        let got = simulate(&mut plant, clock, 0.0, &commands, &[0.0105]);
        let want = unicycle_exact(p0, 0.3, 0.0, 0.0105);
        assert!((got[0].x - want.x).abs() < 1e-14 && (got[0].y - want.y).abs() < 1e-14);
    }
}
