//! The twin's wheel step response against the rigid robot, by hand.
//!
//! Both wheels step from rest to the same set-point, so the robot rolls
//! straight: no yaw, no slip, and each wheel drives half the chassis. Per
//! wheel, with ω the wheel speed, the chassis speed v = r ω and a = r ω̇:
//!
//!   J ω̇ = τ_m − b ω − r F,                       (the wheel's spin)
//!   2 F − c N_c = m a,                            (the chassis, both wheels)
//!   N_c = m (g c_x − a h) / x_c                   (statics, `loads.rs`)
//!
//! with J = J_w + N² J_r (the rotor's inertia through the gears), the
//! gearbox motoring τ_m = η k i, i = (V − k ω)/R, k = k_t N. Eliminating F:
//!
//!   J_e ω̇ = η k V / R − (η k² / R + b) ω − r c m g c_x / (2 x_c),
//!   J_e = J + m r² / 2 + r² c m h / (2 (−x_c))     (h: the load shift to the caster)
//!
//! which is linear with constant coefficients while V is held, so over one
//! loop period T it is exact: ω(t) = ω_∞ + (ω₀ − ω_∞) e^{−t/τ},
//! τ = J_e / (η k²/R + b), ω_∞ = (η k V/R − r c m g c_x/(2 x_c)) / (η k²/R + b).
//! The loop (the asset's `wheel_speed_loop`, ideal encoders) samples ω at
//! t_n = n T, e = ω* − ω(t_n), ∫e += e T, V = k ω* + k_p e + k_i ∫e (clamped
//! to the battery), and holds V until t_{n+1}. The current stays below the
//! driver's limit here (checked), and the wheel is motoring throughout.
//! Not modelled by hand: the caster's force fading below 5 mm/s (the twin
//! has it for a millisecond at the start).

use garcia_twin::model::geometry::Pose;
use garcia_twin::model::robot::Robot;
use garcia_twin::sim::plant::twin::{Twin, TwinEnv};
use garcia_twin::sim::plant::{Plant, PlantCommand};

const GRAVITY: f64 = 9.81;

fn ideal_encoders() -> Robot {
    let mut r = Robot::garcia();
    r.wheel_speed_loop.encoder_ticks_per_rev = None;
    r
}

/// What the loop measures: the true speed at the sample, or the angle
/// travelled since the last sample over the period (what an encoder gives,
/// however fine).
#[derive(Clone, Copy, PartialEq)]
enum Measure {
    Instant,
    Differenced,
}

/// The rigid robot's wheel speed at each of `times` [s] after a step from
/// rest to `set` [rad/s] (see the module docs).
fn rigid_wheel_speed(robot: &Robot, set: f64, measure: Measure, times: &[f64]) -> Vec<f64> {
    let (m, mo, w, l) = (
        &robot.inertia,
        &robot.motor,
        &robot.wheels,
        &robot.wheel_speed_loop,
    );
    let r = robot.geometry.wheel_radius;
    let k = mo.torque_constant * mo.gear_ratio;
    let j = w.wheel_inertia + mo.gear_ratio.powi(2) * mo.rotor_inertia;
    let xc = -w.caster_x;
    let c = w.caster_rolling_resistance;
    let j_e = j + m.mass * r * r / 2.0 + r * r * c * m.mass * m.com_z / (2.0 * xc);
    let damping = mo.gear_efficiency * k * k / mo.resistance + mo.viscous_friction;
    let caster = r * c * m.mass * GRAVITY * (-m.com_x) / (2.0 * xc);
    let tau = j_e / damping;
    let period = 1.0 / l.rate_hz;
    // The state at the start of each period: speed, angle, the angle at
    // the last sample, the integrator; the voltage held over the period.
    let (mut omega, mut angle, mut last, mut integral) = (0.0, 0.0, 0.0, 0.0);
    let mut out = Vec::new();
    let mut n = 0u32;
    for &t in times {
        assert!(t > 0.0 && t < 1.0);
        loop {
            let t0 = f64::from(n) * period;
            let measured = match measure {
                Measure::Instant => omega,
                Measure::Differenced => (angle - last) / period,
            };
            let e = set - measured;
            let trial = integral + e * period;
            let v =
                (k * set + l.kp * e + l.ki * trial).clamp(-mo.battery_voltage, mo.battery_voltage);
            let i0 = (v - k * omega) / mo.resistance;
            assert!(
                i0 > 0.0 && i0 < mo.current_limit.unwrap_or(f64::INFINITY),
                "{i0} A"
            );
            let inf = (mo.gear_efficiency * k * v / mo.resistance - caster) / damping;
            let speed = |s: f64| inf + (omega - inf) * (-s / tau).exp();
            let travel = |s: f64| inf * s + (omega - inf) * tau * (1.0 - (-s / tau).exp());
            if t < t0 + period - 1e-12 {
                out.push(speed(t - t0));
                break;
            }
            integral = trial;
            last = angle;
            angle += travel(period);
            omega = speed(period);
            n += 1;
        }
    }
    out
}

/// The twin's mean wheel speed at each of `times` after the same step.
fn twin_wheel_speed(robot: &Robot, dt: f64, set: f64, times: &[f64]) -> Vec<f64> {
    let env = TwinEnv {
        physics_dt: dt,
        ..TwinEnv::default()
    };
    let mut t = Twin::new(robot, &env, Pose::default()).unwrap();
    t.set_command(&PlantCommand {
        wheel_speeds: [set, set],
        ..PlantCommand::default()
    });
    let mut k = 0u64;
    times
        .iter()
        .map(|&s| {
            while (k as f64) * dt < s - 0.5 * dt {
                t.step();
                k += 1;
            }
            let w = t.wheels().unwrap().speed;
            0.5 * (w[0] + w[1])
        })
        .collect()
}

const TIMES: [f64; 5] = [0.005, 0.010, 0.020, 0.040, 0.080];

fn worst_relative(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x / y - 1.0).abs())
        .fold(0.0, f64::max)
}

/// The twin at its default 1 ms step follows the rigid robot's closed form
/// within 1 % at 5, 10, 20, 40 and 80 ms (before the motor was coupled to
/// the contact it was 8.8 % slow at 5 ms, 6.9 % at 20 ms), and converges to
/// it with the step: 0.3 % at 0.1 ms.
#[test]
fn the_twin_wheel_step_follows_the_rigid_robot() {
    let robot = ideal_encoders();
    let rigid = rigid_wheel_speed(&robot, 2.0, Measure::Instant, &TIMES);
    let coarse = twin_wheel_speed(&robot, 1e-3, 2.0, &TIMES);
    let fine = twin_wheel_speed(&robot, 1e-4, 2.0, &TIMES);
    eprintln!("rigid {rigid:?}\ntwin 1 ms {coarse:?}\ntwin 0.1 ms {fine:?}");
    let (e1, e01) = (
        worst_relative(&coarse, &rigid),
        worst_relative(&fine, &rigid),
    );
    assert!(e1 < 0.01, "twin at 1 ms off the rigid robot by {e1}");
    assert!(e01 < 0.003, "twin at 0.1 ms off the rigid robot by {e01}");
}

/// The 3–4 % that the twin kept at 0.1 ms against MuJoCo's wheel step is no
/// physics: the twin's ideal encoder hands the loop the true speed, while
/// MuJoCo's script (and the hand integration it was checked against)
/// differences angles over the loop period, a speed that lags by half a
/// period, so its loop pushes harder. The rigid robot with a differenced
/// measurement is 1.1414 rad/s at 20 ms (MuJoCo's 1.1410); the twin with an
/// encoder fine enough to be exact (1e9 ticks, differenced like every real
/// encoder) follows that one instead: within 1.5 % at 1 ms, 0.3 % at 0.1 ms.
#[test]
fn a_differencing_encoder_explains_the_gap_to_mujoco() {
    let robot = ideal_encoders();
    let instant = rigid_wheel_speed(&robot, 2.0, Measure::Instant, &TIMES);
    let differenced = rigid_wheel_speed(&robot, 2.0, Measure::Differenced, &TIMES);
    assert!((differenced[2] - 1.1414).abs() < 5e-4, "{differenced:?}");
    assert!(
        differenced[2] / instant[2] > 1.03,
        "{differenced:?} {instant:?}"
    );
    let mut fine = Robot::garcia();
    fine.wheel_speed_loop.encoder_ticks_per_rev = Some(1_000_000_000);
    for (dt, tol) in [(1e-3, 0.015), (1e-4, 0.003)] {
        let twin = twin_wheel_speed(&fine, dt, 2.0, &TIMES);
        eprintln!("differenced {differenced:?}\ntwin, 1e9 ticks, {dt} s {twin:?}");
        let e = worst_relative(&twin, &differenced);
        assert!(
            e < tol,
            "twin at {dt} s with a fine encoder off the differenced rigid robot by {e}"
        );
    }
}
