//! Behaviour of the rapier physics twin: kinematics while friction holds,
//! sliding when it does not, the motor limit, collisions and bad input.

use std::path::Path;
use std::sync::Arc;

use garcia_twin::model::arena::{Arena, Obstacle};
use garcia_twin::model::geometry::Pose;
use garcia_twin::model::robot::{Geometry, Robot};
use garcia_twin::sim::plant::twin::{
    CompileOptions, ContactKind, Twin, TwinEnv, TwinModel, TwinStart, normal_loads,
};
use garcia_twin::sim::plant::{Plant, PlantCommand};
use garcia_twin::sim::trace::EventKind;

const GARCIA_TOML: &str = include_str!("../assets/garcia.toml");

fn cmd(left: f64, right: f64) -> PlantCommand {
    PlantCommand {
        wheel_speeds: [left, right],
        ..PlantCommand::default()
    }
}

fn twin(robot: &Robot, env: &TwinEnv) -> Twin {
    Twin::new(robot, env, Pose::default()).expect("valid twin")
}

fn run(t: &mut Twin, c: PlantCommand, seconds: f64) {
    t.set_command(&c);
    for _ in 0..(seconds * 1000.0).round() as u64 {
        t.step();
    }
}

fn ideal_encoders() -> Robot {
    let mut r = Robot::garcia();
    r.wheel_speed_loop.encoder_ticks_per_rev = None;
    r
}

/// Circumcircle radius of three points.
fn circumradius(a: Pose, b: Pose, c: Pose) -> f64 {
    let (ab, bc, ca) = (
        (a.x - b.x).hypot(a.y - b.y),
        (b.x - c.x).hypot(b.y - c.y),
        (c.x - a.x).hypot(c.y - a.y),
    );
    let area2 = ((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)).abs();
    ab * bc * ca / (2.0 * area2)
}

#[test]
fn equal_commands_drive_straight_at_r_omega() {
    for robot in [ideal_encoders(), Robot::garcia()] {
        let r = robot.geometry.wheel_radius;
        let mut t = twin(&robot, &TwinEnv::default());
        let w = 8.0;
        run(&mut t, cmd(w, w), 2.0);
        let p0 = t.pose();
        run(&mut t, cmd(w, w), 1.0);
        let p1 = t.pose();
        let speed = (p1.x - p0.x) / 1.0;
        assert!(
            (speed - r * w).abs() < 0.005 * r * w,
            "speed {speed} vs r ω = {}",
            r * w
        );
        let quantised = robot.wheel_speed_loop.encoder_ticks_per_rev.is_some();
        // Ideal encoders: exactly straight. Quantised encoders: the two loops
        // see ticks at slightly different times; the drift stays sub-millimetre.
        let (tol_y, tol_psi) = if quantised {
            (1e-3, 2e-3)
        } else {
            (1e-9, 1e-9)
        };
        assert!(p1.y.abs() < tol_y, "lateral drift {} m", p1.y);
        assert!(p1.psi.abs() < tol_psi, "heading drift {} rad", p1.psi);
        let wheels = t.wheels().unwrap();
        for i in 0..2 {
            assert!(wheels.slip_lateral[i].abs() < 1e-9);
        }
        let s = t.dynamic_summary().unwrap();
        assert!(s.collisions.is_empty());
        assert!(s.max_lateral_slip_m_s < 1e-6, "{s:?}");
    }
}

#[test]
fn opposite_commands_turn_on_the_spot() {
    let robot = ideal_encoders();
    let (r, b) = (robot.geometry.wheel_radius, robot.geometry.wheel_separation);
    let mut t = twin(&robot, &TwinEnv::default());
    let w = 6.0;
    run(&mut t, cmd(-w, w), 1.0);
    // The spin-up moves P a little (the centre of mass behind the axle needs
    // a centripetal push from the wheels); then P stays put but for rapier's
    // O(dt²) wobble (it integrates the centre of mass along the tangent).
    let p0 = t.pose();
    assert!(p0.x.hypot(p0.y) < 5e-3, "P moved to ({}, {})", p0.x, p0.y);
    run(&mut t, cmd(-w, w), 1.0);
    let expected = r * 2.0 * w / b;
    let yaw = t.state().yaw_rate();
    assert!(
        (yaw - expected).abs() < 0.005 * expected,
        "yaw {yaw} vs {expected}"
    );
    let p = t.pose();
    assert!(
        (p.x - p0.x).hypot(p.y - p0.y) < 3e-4,
        "P moved from {p0:?} to {p:?}"
    );
    // After rapier's step P carries one step of the centre of mass's
    // centripetal acceleration (ω² d dt ≈ 0.35 mm/s), removed by the next solve.
    let v = t.velocity();
    assert!(v[0].hypot(v[1]) < 1e-3, "v_P = {v:?}");
}

#[test]
fn constant_difference_turns_at_the_kinematic_radius() {
    for robot in [ideal_encoders(), Robot::garcia()] {
        let b = robot.geometry.wheel_separation;
        let (wl, wr) = (6.0, 10.0);
        let kinematic = b / 2.0 * (wr + wl) / (wr - wl);
        let mut t = twin(&robot, &TwinEnv::default());
        run(&mut t, cmd(wl, wr), 1.5);
        let a = t.pose();
        run(&mut t, cmd(wl, wr), 0.3);
        let m = t.pose();
        run(&mut t, cmd(wl, wr), 0.3);
        let c = t.pose();
        let radius = circumradius(a, m, c);
        assert!(
            (radius - kinematic).abs() < 0.01 * kinematic,
            "radius {radius} vs kinematic {kinematic}"
        );
        // At one instant, through the quantised encoders' ±1-tick limit
        // cycle (its current changes sign every few loop updates, and the
        // braking half of it has the gearbox's k i/η), v/ω is within 2 %.
        let v = t.velocity();
        let inst = v[0].hypot(v[1]) / t.state().yaw_rate();
        let tol = if robot.wheel_speed_loop.encoder_ticks_per_rev.is_some() {
            0.02
        } else {
            0.01
        };
        assert!((inst - kinematic).abs() < tol * kinematic, "v/ω {inst}");
    }
}

#[test]
fn only_wheel_speeds_move_the_twin() {
    let mut t = twin(&Robot::garcia(), &TwinEnv::default());
    t.set_command(&PlantCommand {
        v: 0.5,
        omega: 1.0,
        wheel_speeds: [0.0, 0.0],
    });
    for _ in 0..500 {
        t.step();
    }
    assert_eq!(t.pose(), Pose::default());
    // Set-points are clamped to the wheel speed limit; non-finite ones stop the wheel.
    let robot = Robot::garcia();
    t.set_command(&cmd(1e6, f64::NAN));
    let w = t.wheels().unwrap();
    assert_eq!(w.command, [robot.max_wheel_angular_speed(), 0.0]);
}

#[test]
fn frictionless_floor_moves_nothing() {
    let env = TwinEnv {
        friction: 0.0,
        ..TwinEnv::default()
    };
    let mut t = twin(&Robot::garcia(), &env);
    run(&mut t, cmd(10.0, 12.0), 1.0);
    assert_eq!(t.pose(), Pose::default());
    assert_eq!(t.velocity(), [0.0, 0.0]);
    let w = t.wheels().unwrap();
    assert!(
        w.speed[0] > 5.0 && w.speed[1] > 5.0,
        "wheels spin: {:?}",
        w.speed
    );
    // The encoders believe the robot drove away: odometry is not the truth.
    let odo = t.odometry().unwrap();
    assert!(odo.x > 0.2, "odometry {odo:?}");
    let s = t.dynamic_summary().unwrap();
    assert!(s.slip_time_fraction > 0.99, "{s:?}");
}

#[test]
fn low_friction_aggressive_turn_slides_sideways() {
    let env = TwinEnv {
        friction: 0.05,
        ..TwinEnv::default()
    };
    let mut t = twin(&Robot::garcia(), &env);
    run(&mut t, cmd(-10.0, 19.0), 2.0);
    let s = t.dynamic_summary().unwrap();
    assert!(s.slip_time_fraction > 0.5, "{s:?}");
    assert!(s.max_lateral_slip_m_s > 0.02, "{s:?}");
    let events = t.drain_events();
    let onsets = events
        .iter()
        .filter(|e| e.kind() == EventKind::SlipOnset)
        .count();
    assert!((1..=4).contains(&onsets), "slip onsets: {events:?}");
    // The same command on a grippy floor does not slide sideways.
    let mut t = twin(&Robot::garcia(), &TwinEnv::default());
    run(&mut t, cmd(-10.0, 19.0), 2.0);
    let s = t.dynamic_summary().unwrap();
    assert!(s.max_lateral_slip_m_s < 1e-3, "{s:?}");
}

#[test]
fn full_voltage_reaches_the_no_load_speed() {
    let mut robot = Robot::garcia();
    robot.wheels.max_wheel_speed = 5.0;
    let r = robot.geometry.wheel_radius;
    let top = robot.no_load_wheel_speed() * r;
    let mut t = twin(&robot, &TwinEnv::default());
    run(&mut t, cmd(1e3, 1e3), 3.0);
    let p0 = t.pose();
    run(&mut t, cmd(1e3, 1e3), 1.0);
    let speed = t.pose().x - p0.x;
    assert!(
        (speed - top).abs() < 0.01 * top,
        "top speed {speed} vs no-load {top}"
    );
    let w = t.wheels().unwrap();
    assert_eq!(w.voltage, [robot.motor.battery_voltage; 2]);
    assert_eq!(w.command, [robot.max_wheel_angular_speed(); 2]);
    let s = t.dynamic_summary().unwrap();
    assert!(s.wheel_saturation_fraction > 0.99, "{s:?}");
    let events = t.drain_events();
    assert_eq!(
        events
            .iter()
            .filter(|e| e.kind() == EventKind::Saturation)
            .count(),
        1,
        "{events:?}"
    );
}

#[test]
fn slip_tyre_model_rolls_with_small_slip_and_slides_on_ice() {
    let robot = ideal_encoders();
    let r = robot.geometry.wheel_radius;
    let env = TwinEnv {
        contact_model: ContactKind::SlipTyre,
        ..TwinEnv::default()
    };
    let mut t = twin(&robot, &env);
    run(&mut t, cmd(8.0, 8.0), 2.0);
    let p0 = t.pose();
    run(&mut t, cmd(8.0, 8.0), 1.0);
    let p1 = t.pose();
    let speed = p1.x - p0.x;
    assert!((speed - 8.0 * r).abs() < 0.01 * 8.0 * r, "speed {speed}");
    assert!(p1.y.abs() < 1e-9 && p1.psi.abs() < 1e-9, "{p1:?}");
    // A turn needs lateral force, so it has a lateral slip, small on a grippy floor.
    run(&mut t, cmd(6.0, 10.0), 2.0);
    let s = t.dynamic_summary().unwrap();
    assert!(
        s.max_lateral_slip_m_s > 1e-5 && s.max_lateral_slip_m_s < 0.01,
        "{s:?}"
    );
    let ice = TwinEnv {
        friction: 0.05,
        ..env.clone()
    };
    let mut t = twin(&robot, &ice);
    run(&mut t, cmd(-10.0, 19.0), 2.0);
    let s = t.dynamic_summary().unwrap();
    assert!(
        s.slip_time_fraction > 0.5 && s.max_lateral_slip_m_s > 0.02,
        "{s:?}"
    );
    let frictionless = TwinEnv {
        friction: 0.0,
        ..env
    };
    let mut t = twin(&robot, &frictionless);
    run(&mut t, cmd(10.0, 10.0), 0.5);
    assert_eq!(t.pose(), Pose::default());
}

#[test]
fn off_centre_mass_yaws_at_the_start_then_holds_its_heading() {
    let mut robot = ideal_encoders();
    robot.inertia.com_y = 0.015;
    let mut t = twin(&robot, &TwinEnv::default());
    let loads = t.state().normal_loads();
    assert!(loads.wheel[0] > loads.wheel[1] * 1.1, "{loads:?}");
    // Both motors start current-limited, so equal wheel forces act about a
    // centre of mass left of the centre line: the robot yaws left a little.
    run(&mut t, cmd(8.0, 8.0), 2.0);
    let p0 = t.pose();
    assert!(p0.psi > 1e-3, "{p0:?}");
    // Then the loops hold both wheels at the set-point: a straight line.
    run(&mut t, cmd(8.0, 8.0), 1.0);
    let p1 = t.pose();
    assert!((p1.psi - p0.psi).abs() < 1e-6, "{p0:?} {p1:?}");
    let w = t.wheels().unwrap();
    assert!(w.slip_lateral[0].abs() < 1e-9 && w.slip_lateral[1].abs() < 1e-9);
}

#[test]
fn garcia_wheels_respond_in_tens_of_milliseconds_with_a_plausible_top_speed() {
    let robot = Robot::garcia();
    let top = robot.no_load_wheel_speed() * robot.geometry.wheel_radius;
    assert!((0.6..=1.0).contains(&top), "no-load top speed {top} m/s");
    // A step to 6 rad/s (0.3 m/s) from rest, on the floor: 63 % rise time.
    let mut t = twin(&robot, &TwinEnv::default());
    t.set_command(&cmd(6.0, 6.0));
    let mut rise_ms = None;
    for k in 1..=500 {
        t.step();
        if rise_ms.is_none() && t.wheels().unwrap().speed[0] >= 0.632 * 6.0 {
            rise_ms = Some(k);
        }
    }
    let rise_ms = rise_ms.expect("the wheel reaches 63 % of its set-point");
    assert!((30..=110).contains(&rise_ms), "63 % rise in {rise_ms} ms");
    // No wheelspin on a lab floor for such a step.
    assert_eq!(t.dynamic_summary().unwrap().slip_time_fraction, 0.0);
}

#[test]
fn identical_runs_are_bit_identical() {
    let go = || {
        let mut t = twin(&Robot::garcia(), &TwinEnv::default());
        for k in 0..3000u64 {
            if k % 10 == 0 {
                let s = (k as f64 * 1e-3).sin();
                t.set_command(&cmd(8.0 + 6.0 * s, 8.0 - 6.0 * s));
            }
            t.step();
        }
        (t.pose(), t.odometry().unwrap(), t.wheels().unwrap())
    };
    let (a, b) = (go(), go());
    assert_eq!(a.0.x.to_bits(), b.0.x.to_bits());
    assert_eq!(a.0.y.to_bits(), b.0.y.to_bits());
    assert_eq!(a.0.psi.to_bits(), b.0.psi.to_bits());
    assert_eq!(a, b);
    assert!(a.0.x.hypot(a.0.y) > 0.2, "it moved: {:?}", a.0);
}

#[test]
fn odometry_tracks_the_truth_while_friction_holds() {
    let mut t = twin(&Robot::garcia(), &TwinEnv::default());
    run(&mut t, cmd(6.0, 9.0), 3.0);
    let (p, o) = (t.pose(), t.odometry().unwrap());
    assert!(
        (p.x - o.x).hypot(p.y - o.y) < 0.01,
        "truth {p:?} odometry {o:?}"
    );
    assert!((p.psi - o.psi).abs() < 0.02);
    assert_ne!(p, o);
}

#[test]
fn driving_into_an_obstacle_collides_and_stops() {
    let face = 1.0;
    let obstacles = [
        Obstacle::Rectangle {
            center: [face + 0.05, 0.0],
            size: [0.1, 2.0],
            angle: 0.0,
        },
        Obstacle::Circle {
            center: [face + 0.2, 0.0],
            radius: 0.2,
        },
        Obstacle::Polygon {
            points: vec![
                [face, -1.0],
                [face + 0.1, -1.0],
                [face + 0.1, 1.0],
                [face, 1.0],
            ],
        },
    ];
    let robot = Robot::garcia();
    let nose = robot.geometry.axle_to_nose;
    for o in obstacles {
        let env = TwinEnv {
            arena: Arena {
                obstacles: vec![o.clone()],
            },
            ..TwinEnv::default()
        };
        let mut t = twin(&robot, &env);
        t.set_command(&cmd(12.0, 12.0));
        let mut max_x: f64 = 0.0;
        for _ in 0..4000 {
            t.step();
            max_x = max_x.max(t.pose().x);
        }
        let s = t.dynamic_summary().unwrap();
        // Pushing against the obstacle is one contact episode: one collision.
        assert_eq!(s.collisions.len(), 1, "{o:?}: {:?}", s.collisions);
        let c = s.collisions[0];
        assert!((c.x - face).abs() < 0.01, "{o:?}: contact at {c:?}");
        assert!(c.y.abs() <= robot.geometry.width / 2.0 + 1e-6);
        assert!(c.t_s > 1.0 && c.t_s < 3.0, "{c:?}");
        assert!(
            max_x + nose < face + 0.01,
            "{o:?}: nose reached {}",
            max_x + nose
        );
        let events = t.drain_events();
        let hits = events.iter().filter(|e| e.kind() == EventKind::Collision);
        assert_eq!(hits.count(), 1, "{events:?}");
    }
}

fn err_of(robot: &Robot, env: &TwinEnv) -> String {
    format!("{:#}", Twin::new(robot, env, Pose::default()).unwrap_err())
}

#[test]
fn bad_input_is_a_clear_error() {
    let robot = Robot::garcia();
    let env = TwinEnv::default();
    let e = err_of(
        &robot,
        &TwinEnv {
            friction: -0.1,
            ..env.clone()
        },
    );
    assert!(e.contains("friction"), "{e}");
    let e = err_of(
        &robot,
        &TwinEnv {
            friction: f64::NAN,
            ..env.clone()
        },
    );
    assert!(e.contains("friction"), "{e}");
    let e = err_of(
        &robot,
        &TwinEnv {
            gravity: 0.0,
            ..env.clone()
        },
    );
    assert!(e.contains("gravity"), "{e}");
    let e = err_of(
        &robot,
        &TwinEnv {
            physics_dt: 1.5e-9,
            ..env.clone()
        },
    );
    assert!(e.contains("physics_dt") && e.contains("nanoseconds"), "{e}");
    let mut fast = robot.clone();
    fast.wheel_speed_loop.rate_hz = 2000.0;
    let e = err_of(&fast, &env);
    assert!(
        e.contains("wheel_speed_loop.rate_hz") && e.contains("above the physics rate"),
        "{e}"
    );

    let path = Path::new("garcia-modified.toml");
    let text = GARCIA_TOML.replace("wheel_radius = 0.0508", "wheel_radius = 0.0");
    let e = Robot::from_toml(path, &text).unwrap_err();
    assert_eq!(e.key, "geometry.wheel_radius", "{e}");
    let text = GARCIA_TOML.replace("mass = 1.3", "mass = -1.3");
    let e = Robot::from_toml(path, &text).unwrap_err();
    assert_eq!(e.key, "inertia.mass", "{e}");
    // A robot edited after loading is validated again by the twin.
    let mut bad = robot.clone();
    bad.inertia.mass = -1.0;
    let e = err_of(&bad, &env);
    assert!(e.contains("inertia.mass"), "{e}");
}

/// The twin of `robot` whose odometry believes `geometry`, at rest at the origin.
fn believing(robot: &Robot, geometry: &Geometry) -> anyhow::Result<Twin> {
    let opts = CompileOptions {
        odometry_geometry: Some(geometry.clone()),
    };
    let model = TwinModel::compile(robot, &TwinEnv::default(), &opts)?;
    Twin::from_model(Arc::new(model), TwinStart::AtRest(Pose::default()))
}

#[test]
fn unequal_wheels_curve_while_the_odometry_believes_the_nominal_radii() {
    let nominal = ideal_encoders();
    let (r, b) = (
        nominal.geometry.wheel_radius,
        nominal.geometry.wheel_separation,
    );
    let mut robot = nominal.clone();
    robot.geometry.wheel_radius_right = Some(1.02 * r);
    assert_eq!(robot.wheel_radii(), [r, 1.02 * r]);
    let mut t = believing(&robot, &nominal.geometry).unwrap();
    let w = 8.0;
    run(&mut t, cmd(w, w), 2.0);
    // Each wheel rolls at its own r ω: the robot turns at (r_R − r_L) ω / B.
    let expected = (1.02 * r - r) * w / b;
    let yaw = t.state().yaw_rate();
    assert!(
        (yaw - expected).abs() < 0.01 * expected,
        "yaw {yaw} vs {expected}"
    );
    let v = t.velocity();
    let speed = v[0].hypot(v[1]);
    assert!(
        (speed - 1.01 * r * w).abs() < 0.005 * r * w,
        "speed {speed}"
    );
    // Once both loops hold ω, the odometry integrates equal angles with equal
    // (believed) radii: it goes straight while the truth turns.
    let (o0, p0) = (t.odometry().unwrap(), t.pose());
    run(&mut t, cmd(w, w), 1.0);
    let (o1, p1) = (t.odometry().unwrap(), t.pose());
    assert!((o1.psi - o0.psi).abs() < 1e-6, "odometry {o0:?} → {o1:?}");
    let turned = p1.psi - p0.psi;
    assert!(
        (turned - expected).abs() < 0.01 * expected,
        "truth turned {turned}"
    );
    // Without a belief the odometry uses the true radii and follows the truth.
    let mut t = twin(&robot, &TwinEnv::default());
    run(&mut t, cmd(w, w), 2.0);
    let (p, o) = (t.pose(), t.odometry().unwrap());
    assert!((p.psi - o.psi).abs() < 1e-3, "truth {p:?} odometry {o:?}");
    // A belief must be a valid geometry.
    let mut bad = nominal.geometry.clone();
    bad.wheel_radius_left = Some(-0.05);
    let e = believing(&robot, &bad).unwrap_err();
    assert!(format!("{e:#}").contains("wheel_radius_left"), "{e:#}");
}

#[test]
fn per_wheel_radii_are_asset_keys_with_provenance() {
    let path = Path::new("garcia-wheels.toml");
    let text = GARCIA_TOML.replace(
        "wheel_radius = 0.0508\n",
        "wheel_radius = 0.0508\nwheel_radius_left = 0.0500\nwheel_radius_right = 0.0510\n",
    );
    let text = text.replace(
        "[geometry.provenance]\n",
        "[geometry.provenance]\nwheel_radius_left = \"measured\"\nwheel_radius_right = \"estimated: UMBmark\"\n",
    );
    let robot = Robot::from_toml(path, &text).unwrap();
    assert_eq!(robot.wheel_radii(), [0.0500, 0.0510]);
    let lim = robot.max_wheel_angular_speeds();
    assert_eq!(lim, [1.0 / 0.0500, 1.0 / 0.0510]);
    let e = Robot::from_toml(path, &text.replace("= 0.0510", "= 0.0")).unwrap_err();
    assert_eq!(e.key, "geometry.wheel_radius_right", "{e}");
    let e = Robot::from_toml(path, &text.replace("= 0.0500", "= nan")).unwrap_err();
    assert_eq!(e.key, "geometry.wheel_radius_left", "{e}");
    // Absent, both wheels have `wheel_radius`.
    assert_eq!(Robot::garcia().wheel_radii(), [0.0508; 2]);
}

#[test]
fn a_twin_started_moving_keeps_its_motion() {
    use garcia_twin::sim::plant::kinematic::unicycle_exact;
    for robot in [Robot::garcia(), ideal_encoders()] {
        let (v, w) = (0.3, 1.2);
        let b = robot.geometry.wheel_separation;
        let [rl, rr] = robot.wheel_radii();
        let start = Pose::new(0.5, -0.2, 0.7);
        let mut t = Twin::with_velocity(&robot, &TwinEnv::default(), start, v, w).unwrap();
        // The initial condition is exact.
        let vp = t.velocity();
        assert!(
            (vp[0] - v * 0.7f64.cos()).abs() < 1e-12 && (vp[1] - v * 0.7f64.sin()).abs() < 1e-12
        );
        assert_eq!(t.state().yaw_rate(), w);
        let wheels = [(v - w * b / 2.0) / rl, (v + w * b / 2.0) / rr];
        assert_eq!(t.wheels().unwrap().speed, wheels);
        // The loops are asked for the same wheel speeds: the motion goes on.
        // The motors start at the voltages that hold it (their integrators
        // full), so no transient takes up the drag; what is left is the
        // lateral contact's one-step lag at t = 0 (the velocity starts along
        // the heading; in steady stepping it trails it by ω Δt) and, with
        // quantised encoders, their ±1-tick limit cycle. (Integrators started
        // empty gave 7.0e-3 v, 1.6e-2 ω and 2.2 mm with ideal encoders,
        // 1.2e-2 v, 2.4e-2 ω and 2.2 mm with the Garcia's.)
        t.set_command(&cmd(wheels[0], wheels[1]));
        let seeded = t.wheels().unwrap().voltage;
        let (mut max_dv, mut max_dw): (f64, f64) = (0.0, 0.0);
        let mut settled = [0.0; 2];
        for k in 0..2000 {
            t.step();
            let vp = t.velocity();
            max_dv = max_dv.max((vp[0].hypot(vp[1]) - v).abs());
            max_dw = max_dw.max((t.state().yaw_rate() - w).abs());
            if k >= 1000 {
                let u = t.wheels().unwrap().voltage;
                settled = [settled[0] + u[0] / 1000.0, settled[1] + u[1] / 1000.0];
            }
        }
        let quantised = robot.wheel_speed_loop.encoder_ticks_per_rev.is_some();
        // The quantised encoders' limit cycle swings the current through
        // zero; its braking half has the gearbox's k i/η (1/η² = 2 times η k i
        // on the Garcia), so the speed dithers by up to 1.6 % of v and the
        // yaw rate by 2.8 % of ω. (1.3 % and 2.3 % before the motor was coupled to
        // the contact: its step lost ~11 % of the torque to a back-EMF taken
        // at the speed of the wheel spun alone, which damped the cycle.)
        let (tol_v, tol_w) = if quantised {
            (1.8e-2, 3.2e-2)
        } else {
            (5e-4, 2e-3)
        };
        assert!(max_dv < tol_v * v, "speed transient {max_dv} m/s");
        assert!(max_dw < tol_w * w, "yaw-rate transient {max_dw} rad/s");
        if !quantised {
            assert!(
                (t.state().yaw_rate() - w).abs() < 1e-8 * w,
                "yaw {}",
                t.state().yaw_rate()
            );
        }
        // After 2 s it is where the arc of (v, ω) ends, to half a millimetre.
        let arc = unicycle_exact(start, v, w, 2.0);
        let p = t.pose();
        let miss = (p.x - arc.x).hypot(p.y - arc.y);
        assert!(miss < 5e-4, "{p:?} vs the arc's end {arc:?}: {miss} m");
        // The motors held the motion from the start: the voltages they start
        // at are those the loops settle at (on average, through the encoders'
        // limit cycle, whose braking half brakes harder than its motoring half
        // drives, k i/η against η k i: the mean current, hence voltage, it
        // takes to hold the drag is 1.4 % above the steady one on wheel 0).
        for i in 0..2 {
            let tol = if quantised { 2e-2 } else { 1e-4 };
            assert!(
                (seeded[i] - settled[i]).abs() < tol * settled[i].abs(),
                "wheel {i}: {} V at the start, {} V settled",
                seeded[i],
                settled[i]
            );
        }
        assert_eq!(t.dynamic_summary().unwrap().slip_time_fraction, 0.0);
    }
    assert!(
        Twin::with_velocity(
            &Robot::garcia(),
            &TwinEnv::default(),
            Pose::default(),
            f64::NAN,
            0.0
        )
        .is_err()
    );
}

/// Hand statics of the three contacts with the inertial load −m a at the
/// centre of mass (moments about the axle and the centre line, then vertical
/// balance): `[left, right, caster]` [N].
fn hand_statics(robot: &Robot, g: f64, a: [f64; 2]) -> [f64; 3] {
    let (m, i) = (robot.inertia.mass, &robot.inertia);
    let (xc, b2) = (robot.wheels.caster_x, robot.geometry.wheel_separation / 2.0);
    let nc = m * (g * i.com_x - a[0] * i.com_z) / xc;
    let diff = m * (g * i.com_y - a[1] * i.com_z) / b2;
    let sum = m * g - nc;
    [(sum + diff) / 2.0, (sum - diff) / 2.0, nc]
}

fn loads_of(t: &Twin) -> [f64; 3] {
    let l = t.state().normal_loads();
    [l.wheel[0], l.wheel[1], l.caster]
}

#[test]
fn loads_under_forward_acceleration_are_the_hand_statics() {
    let robot = ideal_encoders();
    assert!(robot.inertia.com_z > 0.0);
    let w = robot.inertia.mass * 9.81;
    let mut t = twin(&robot, &TwinEnv::default());
    t.set_command(&cmd(8.0, 8.0));
    // The current limit holds the torque: a near-constant acceleration.
    for _ in 0..30 {
        t.step();
    }
    let v0 = t.velocity();
    t.step();
    let v1 = t.velocity();
    let a = t.state().body_accel();
    // The twin's acceleration is the velocity change of the step (straight ahead).
    let measured = (v1[0] - v0[0]) / 1e-3;
    assert!(a[0] > 1.0, "a = {a:?}");
    assert!((a[0] - measured).abs() < 1e-9 * a[0], "{a:?} vs {measured}");
    assert!(a[1].abs() < 1e-9, "{a:?}");
    // The next step's loads are the statics under that acceleration.
    t.step();
    let hand = hand_statics(&robot, 9.81, a);
    let got = loads_of(&t);
    for k in 0..3 {
        assert!((got[k] - hand[k]).abs() < 1e-12 * w, "{got:?} vs {hand:?}");
    }
    // Accelerating loads the trailing caster.
    let st = normal_loads(&robot, 9.81).unwrap();
    assert!(got[2] > st.caster + 0.05, "{got:?} vs static {st:?}");
}

#[test]
fn loads_in_a_steady_turn_are_the_hand_statics() {
    let robot = ideal_encoders();
    let (r, b) = (robot.geometry.wheel_radius, robot.geometry.wheel_separation);
    let (wl, wr) = (6.0, 14.0);
    let mut t = twin(&robot, &TwinEnv::default());
    run(&mut t, cmd(wl, wr), 3.0);
    // Kinematics of the steady circle: P at speed v on radius R, yaw rate
    // v/R; the centre of mass, at (c_x, 0), accelerates towards the centre
    // (0, R): a = ω² (−c_x, R) in the body frame.
    let v = r * (wl + wr) / 2.0;
    let radius = b / 2.0 * (wr + wl) / (wr - wl);
    let om = v / radius;
    let kin = [-om * om * robot.inertia.com_x, om * om * radius];
    let a = t.state().body_accel();
    for k in 0..2 {
        assert!((a[k] - kin[k]).abs() < 0.02 * kin[1], "{a:?} vs {kin:?}");
    }
    t.step();
    let w = robot.inertia.mass * 9.81;
    let hand = hand_statics(&robot, 9.81, kin);
    let got = loads_of(&t);
    for k in 0..3 {
        assert!((got[k] - hand[k]).abs() < 0.003 * w, "{got:?} vs {hand:?}");
    }
    // The outer (right) wheel carries more.
    assert!(got[1] > got[0] + 0.1, "{got:?}");
    let s = t.dynamic_summary().unwrap();
    assert!(
        s.min_wheel_load_n <= got[0] && s.min_wheel_load_n > 0.5 * got[0],
        "{s:?}"
    );
}

#[test]
fn without_height_the_loads_stay_static_bit_for_bit() {
    let mut robot = Robot::garcia();
    robot.inertia.com_z = 0.0;
    let st = normal_loads(&robot, 9.81).unwrap();
    let mut t = twin(&robot, &TwinEnv::default());
    for k in 0..3000u64 {
        if k % 10 == 0 {
            let s = (k as f64 * 3e-3).sin();
            t.set_command(&cmd(10.0 * s, 12.0 - 8.0 * s));
        }
        t.step();
        assert_eq!(t.state().normal_loads(), st, "step {k}");
    }
    assert!(t.pose().x.hypot(t.pose().y) > 0.1);
}

#[test]
fn loads_always_sum_to_the_weight() {
    // The nominal Garcia, a tall one whose friction-limited start would tip it
    // (its loads then alternate between the wheels and the caster: beyond the
    // planar twin, see docs/physics.md), and the tall one on ice.
    for (com_z, friction) in [(0.045, 0.8), (0.4, 0.8), (0.4, 0.1)] {
        let mut robot = Robot::garcia();
        robot.inertia.com_z = com_z;
        let w = robot.inertia.mass * 9.81;
        let env = TwinEnv {
            friction,
            ..TwinEnv::default()
        };
        let mut t = twin(&robot, &env);
        // Full speed ahead, hard reverse, a tight fast left turn.
        for (c, s) in [
            (cmd(19.0, 19.0), 1.0),
            (cmd(-19.0, -19.0), 0.5),
            (cmd(2.0, 19.0), 2.0),
        ] {
            t.set_command(&c);
            for _ in 0..(s * 1000.0) as u64 {
                t.step();
                let l = loads_of(&t);
                assert!(l.iter().all(|&n| n >= 0.0), "{l:?}");
                let sum: f64 = l.iter().sum();
                assert!(
                    (sum - w).abs() <= 1e-12 * w,
                    "{l:?} sums to {sum}, m g = {w}"
                );
            }
        }
        if com_z < 0.1 {
            // The nominal Garcia never lifts a wheel. Its caster lifts in the
            // hard reverse: the gearbox's braking (k i/η at the current
            // limit) locks the wheels, which skid at μ g ≈ 7.8 m/s², past
            // its pitch limit g |c_x|/h = 6.5 m/s².
            let events = t.drain_events();
            assert!(
                !lifts(&events, "left wheel") && !lifts(&events, "right wheel"),
                "{events:?}"
            );
            assert!(lifts(&events, "caster"), "{events:?}");
            assert!(t.dynamic_summary().unwrap().min_wheel_load_n > 3.0);
        }
    }
}

fn lifts(events: &[garcia_twin::sim::trace::Event], what: &str) -> bool {
    events.iter().any(|e| {
        e.kind() == EventKind::Warning && e.message().starts_with(&format!("{what} lifts"))
    })
}

#[test]
fn hard_braking_lifts_the_trailing_caster() {
    let mut robot = Robot::garcia();
    robot.inertia.com_z = 0.15;
    let mut t = twin(&robot, &TwinEnv::default());
    run(&mut t, cmd(19.0, 19.0), 1.0);
    let events = t.drain_events();
    assert!(
        !events.iter().any(|e| e.message().contains("lifts")),
        "{events:?}"
    );
    // Reversing: at the current limit the gearbox brakes each wheel with
    // k i/η = 0.37 N m, more than the floor's μ N r ≈ 0.26 N m: the wheels
    // lock and skid, braking at μ g ≈ 7.8 m/s²; then the robot accelerates
    // backwards at the current limit (≈ 4.7 m/s²) until the back-EMF lowers
    // the current. Both put the centre of pressure ahead of the axle,
    // −0.03 + 4.7 · 0.15 / 9.81 > 0, for the first 0.25 s.
    run(&mut t, cmd(-19.0, -19.0), 0.25);
    let events = t.drain_events();
    assert!(lifts(&events, "caster"), "{events:?}");
    assert!(!lifts(&events, "left wheel") && !lifts(&events, "right wheel"));
    assert_eq!(t.state().normal_loads().caster, 0.0);
}

#[test]
fn a_tight_fast_turn_lifts_the_inner_wheel() {
    let mut robot = Robot::garcia();
    robot.inertia.com_z = 0.15;
    robot.geometry.wheel_separation = 0.08;
    let mut t = twin(&robot, &TwinEnv::default());
    // A left turn with the outer wheel near its top speed: ~0.43 m/s at
    // ~8 rad/s, a_y ≈ 3.5 m/s², the centre of pressure 3.5 · 0.15 / 9.81 =
    // 0.054 m right of the centre line, beyond the right wheel at 0.04 m.
    run(&mut t, cmd(2.0, 19.0), 0.6);
    let events = t.drain_events();
    assert!(lifts(&events, "left wheel"), "{events:?}");
    assert!(
        !lifts(&events, "right wheel") && !lifts(&events, "caster"),
        "{events:?}"
    );
    assert_eq!(t.dynamic_summary().unwrap().min_wheel_load_n, 0.0);
}

/// Every parameter of a shipped asset says where it comes from.
#[test]
fn every_asset_number_is_sourced_measured_or_estimated() {
    for file in ["garcia.toml", "turtlebot3_burger.toml"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        Robot::from_toml(&path, &text).unwrap();
        let doc: toml::Table = toml::from_str(&text).unwrap();
        for (section, value) in &doc {
            let Some(table) = value.as_table() else {
                continue;
            };
            let prov = table
                .get("provenance")
                .and_then(|p| p.as_table())
                .unwrap_or_else(|| panic!("{file}: [{section}] has no provenance"));
            for key in table.keys().filter(|k| *k != "provenance") {
                let p = prov.get(key).and_then(|p| p.as_str());
                assert!(
                    p.is_some_and(|p| p == "measured"
                        || p.starts_with("sourced: ")
                        || p.starts_with("estimated: ")),
                    "{file}: {section}.{key} has no provenance"
                );
            }
        }
    }
}

/// The TurtleBot3 Burger's motor model reproduces the XL430-W250's published
/// stall torque (1.4 N m at 1.3 A) and no-load speed (57 rev/min) at 11.1 V,
/// and on the floor the twin reaches the no-load speed r ω₀ = 0.197 m/s.
#[test]
fn the_turtlebot3_asset_reproduces_its_specifications() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/turtlebot3_burger.toml");
    let mut robot = Robot::load(&path).unwrap();
    let m = &robot.motor;
    let k = m.torque_constant * m.gear_ratio;
    let stall_current = m.battery_voltage / m.resistance;
    let stall_torque = m.gear_efficiency * k * stall_current;
    assert!((stall_current - 1.3).abs() < 0.01, "{stall_current} A");
    assert!((stall_torque - 1.4).abs() < 0.01, "{stall_torque} N m");
    let rpm = robot.no_load_wheel_speed() * 60.0 / std::f64::consts::TAU;
    assert!((rpm - 57.0).abs() < 0.1, "{rpm} rev/min");
    assert_eq!(robot.wheel_radii(), [0.033; 2]);
    // Full voltage on the floor (set-points above the rim limit are clamped to it).
    robot.wheels.max_wheel_speed = 0.5;
    let top = robot.no_load_wheel_speed() * 0.033;
    let mut t = twin(&robot, &TwinEnv::default());
    run(&mut t, cmd(1e3, 1e3), 2.0);
    let p0 = t.pose();
    run(&mut t, cmd(1e3, 1e3), 1.0);
    let speed = t.pose().x - p0.x;
    // The ball caster's drag keeps it a little below the no-load speed.
    assert!(
        speed < top && speed > 0.97 * top,
        "{speed} m/s vs no-load {top} m/s"
    );
    // The PI (no feed-forward) holds the voltage at, or just under, the battery's.
    let w = t.wheels().unwrap();
    assert!(
        w.voltage.iter().all(|&v| v > 0.98 * 11.1 && v <= 11.1),
        "{:?}",
        w.voltage
    );
}
