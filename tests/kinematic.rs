//! The controller on the kinematic plant: the paper's claims, the Lyapunov
//! oracle of the spec, speed profiles and bad input.

mod common;

use common::*;
use garcia_twin::model::speed_profile::SpeedProfile;
use garcia_twin::sim::PlantKind;
use garcia_twin::sim::metrics;
use garcia_twin::sim::scenario::ControlRate;

#[test]
fn lyapunov_oracle_along_the_continuous_paper_run() {
    let mut sc = paper();
    sc.control_rate = ControlRate::Continuous;
    sc.duration = 20.0;
    let tr = run(&sc, PlantKind::Kinematic);
    let s = &tr.samples;
    // Numerical dW/dt (central differences of W along the RK4 solution) against
    // the closed-form Ẇ of the spec, away from any wrap of ψ_e.
    let worst = worst_derivative_error(s);
    assert!(
        worst < 1e-4,
        "dW/dt differs from the closed form by {worst:e} (relative)"
    );
    // Ẇ ≤ 0 whenever |ζ| < π/2, and W does not increase once |ζ| < π/2 holds.
    let first = s
        .iter()
        .position(|r| r.control.zeta.abs() < std::f64::consts::FRAC_PI_2)
        .expect("ζ enters (−π/2, π/2)");
    assert!(
        s[first..]
            .iter()
            .all(|r| r.control.zeta.abs() < std::f64::consts::FRAC_PI_2)
    );
    assert_w_non_increasing(&s[first..], "maneuvering");
    assert!(s.last().unwrap().control.w < 1e-3 * s[0].control.w);
}

fn check_paper_claims(sc: &garcia_twin::sim::scenario::Scenario) {
    let tr = run(sc, PlantKind::Kinematic);
    let m = summary_of(sc, "kinematic", &tr, None);
    let ts = m.settling_time_s.expect("settles");
    assert!(ts < 10.0, "settling time {ts} s");
    assert!(
        m.final_reference_error_m < 1e-3,
        "final error {} m",
        m.final_reference_error_m
    );
    let v = m.mean_path_speed_m_s.unwrap();
    assert!((v - 0.25).abs() < 0.0025, "path speed {v} m/s");
    assert!(m.max_cross_track_m.unwrap() < 0.02);
}

#[test]
fn paper_scenario_continuous_settles_and_tracks_the_speed() {
    let mut sc = paper();
    sc.control_rate = ControlRate::Continuous;
    check_paper_claims(&sc);
}

#[test]
fn paper_scenario_sampled_at_120_hz_settles_and_tracks_the_speed() {
    let mut sc = paper();
    sc.control_rate = ControlRate::Hz(120.0);
    check_paper_claims(&sc);
}

#[test]
fn zero_speed_stops_the_robot_on_the_path() {
    let mut sc = paper();
    sc.speed = SpeedProfile::Schedule(vec![[0.0, 0.25], [15.0, 0.25], [17.0, 0.0]]);
    sc.duration = 30.0;
    let tr = run(&sc, PlantKind::Kinematic);
    let end = tr.samples.last().unwrap();
    assert!(end.speed() < 1e-3, "still moving at {} m/s", end.speed());
    let ct = metrics::cross_track(sc.path.as_ref(), &tr.samples, 25.0);
    assert!(
        ct.iter().all(|&d| d < 5e-3),
        "off the path by {:?}",
        ct.iter().cloned().reduce(f64::max)
    );
    // θ has stopped too.
    let at25 = tr.samples.iter().find(|s| s.t() >= 25.0).unwrap();
    assert!((end.control.theta - at25.control.theta).abs() < 1e-3);
    assert!(metrics::reference_error(end) < 5e-3);
}

#[test]
fn negative_speed_follows_the_path_backwards() {
    let mut sc = paper();
    sc.speed = SpeedProfile::Constant(-0.25);
    sc.duration = 30.0;
    let tr = run(&sc, PlantKind::Kinematic);
    let m = summary_of(&sc, "kinematic", &tr, None);
    assert!(m.settling_time_s.is_some());
    assert!(m.final_reference_error_m < 1e-3);
    let s = &tr.samples;
    let later = &s[s.len() / 2..];
    assert!(
        later
            .windows(2)
            .all(|w| w[1].control.theta < w[0].control.theta),
        "θ must decrease"
    );
    assert!((m.mean_path_speed_m_s.unwrap() - 0.25).abs() < 0.0025);
}

#[test]
fn runs_are_deterministic() {
    let sc = paper();
    let a = run(&sc, PlantKind::Kinematic);
    let b = run(&sc, PlantKind::Kinematic);
    assert_eq!(a.samples, b.samples);
}

#[test]
fn bad_scenarios_name_the_file_key_and_reason() {
    let base = paper_text();
    let cases: &[(&str, String, &str, &str)] = &[
        (
            "unknown_key",
            base.replace("seed = 0", "seed = 0\nsede = 1"),
            "sede",
            "unknown field",
        ),
        (
            "wrong_type",
            base.replace("duration = 40.0", "duration = \"long\""),
            "duration",
            "must be a number, got \"long\"",
        ),
        (
            "zero_gain",
            base.replace("k2 = 1.55", "k2 = 0.0"),
            "controller.gains.k2",
            "> 0",
        ),
        (
            "negative_gain",
            base.replace("gamma = 50.0", "gamma = -5.0"),
            "controller.gains.gamma",
            "> 0",
        ),
        (
            "nan",
            base.replace("x = 0.4946", "x = nan"),
            "initial.x",
            "finite",
        ),
        (
            "inf_gain",
            base.replace("k3 = 1.1", "k3 = inf"),
            "controller.gains.k3",
            "finite",
        ),
        (
            "missing_robot",
            base.replace("garcia.toml\"", "nonexistent.toml\""),
            "robot.asset",
            "does not exist",
        ),
        (
            "bad_path",
            base.replace("a = 1.0", "a = 0.0"),
            "path.a",
            "must be > 0",
        ),
        (
            "rate_too_high",
            base.replace("rate_hz = 120.0\nspeed", "rate_hz = 5000.0\nspeed"),
            "controller.rate_hz",
            "above the physics rate",
        ),
        (
            "neg_friction",
            base.replace("friction = 0.8", "friction = -0.1"),
            "physics.friction",
            ">= 0",
        ),
        (
            "bad_schedule",
            base.replace("speed = 0.25", "speed = [[1.0, 0.2], [0.5, 0.1]]"),
            "controller.speed",
            "increase",
        ),
    ];
    for (name, text, key, reason) in cases {
        let e = load_text(name, text).expect_err(name);
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("{name}.toml")),
            "{name}: no file in `{msg}`"
        );
        assert_eq!(&e.key, key, "{name}: `{msg}`");
        assert!(msg.contains(reason), "{name}: `{msg}` lacks `{reason}`");
    }
}

#[test]
fn bad_robot_assets_name_the_key() {
    use garcia_twin::model::robot::Robot;
    let text = std::fs::read_to_string(root().join("assets/garcia.toml")).unwrap();
    let p = std::path::Path::new("bad.toml");
    let e = Robot::from_toml(p, &text.replace("mass = 1.3", "mass = -1.3")).unwrap_err();
    assert_eq!(e.key, "inertia.mass");
    let e = Robot::from_toml(
        p,
        &text.replace("wheel_radius = 0.0508", "wheel_radius = 0.0"),
    )
    .unwrap_err();
    assert_eq!(e.key, "geometry.wheel_radius");
    let e =
        Robot::from_toml(p, &text.replace("mass = \"estimated", "mass = \"guessed")).unwrap_err();
    assert_eq!(e.key, "inertia.provenance.mass");
}

/// One RK4 run of the maneuvering law on the continuous unicycle with the
/// path parameter's speed corrected by u_c(t) = A sin(Ω t) (a smooth stand-in
/// for the coordination term), v_d = 0.25 m/s, from the paper's start. The law
/// is given u̇_c when `with_derivative`, else 0. Rows: (t, W, Ẇ closed form, ζ).
fn corrected_run(with_derivative: bool) -> Vec<[f64; 4]> {
    use garcia_twin::model::geometry::Pose;
    use garcia_twin::sim::controller::ControllerState;
    use garcia_twin::sim::controller::maneuvering::{Gains, SpeedCorrection, evaluate_corrected};
    let sc = paper();
    let (amp, freq) = (0.1, 60.0);
    let law = |t: f64, x: [f64; 5]| {
        let corr = SpeedCorrection {
            u: amp * (freq * t).sin(),
            u_dot: if with_derivative {
                amp * freq * (freq * t).cos()
            } else {
                0.0
            },
        };
        let st = ControllerState {
            theta: x[3],
            omega_s: x[4],
        };
        let pose = Pose::new(x[0], x[1], x[2]);
        evaluate_corrected(sc.path.as_ref(), &Gains::PAPER, st, pose, [0.25, 0.0], corr)
    };
    let rhs = |t: f64, x: [f64; 5]| {
        let o = law(t, x);
        [
            o.v * x[2].cos(),
            o.v * x[2].sin(),
            o.omega,
            o.theta_dot,
            o.omega_s_dot,
        ]
    };
    let p = sc.initial_pose;
    let mut x = [
        p.x,
        p.y,
        p.psi,
        sc.initial_state.theta,
        sc.initial_state.omega_s,
    ];
    let dt = 2.5e-4;
    let mut rows = Vec::new();
    for k in 0..80_000 {
        let t = k as f64 * dt;
        let o = law(t, x);
        rows.push([t, o.w, o.w_dot, o.zeta]);
        let add = |x: [f64; 5], d: [f64; 5], h: f64| std::array::from_fn(|i| x[i] + h * d[i]);
        let k1 = rhs(t, x);
        let k2 = rhs(t + dt / 2.0, add(x, k1, dt / 2.0));
        let k3 = rhs(t + dt / 2.0, add(x, k2, dt / 2.0));
        let k4 = rhs(t + dt, add(x, k3, dt));
        x = std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    rows
}

/// The largest |dW/dt − Ẇ| / (1 + |Ẇ|) (central differences; away from a
/// wrap of ζ) and the largest dW/dt once |ζ| < π/2, of `corrected_run`.
fn lyapunov_checks(rows: &[[f64; 4]]) -> (f64, f64) {
    let first = rows
        .iter()
        .position(|r| r[3].abs() < std::f64::consts::FRAC_PI_2)
        .expect("ζ enters (−π/2, π/2)");
    let (mut worst, mut rise) = (0.0f64, f64::NEG_INFINITY);
    for k in 1..rows.len() - 1 {
        if (rows[k + 1][3] - rows[k - 1][3]).abs() > 1.0 {
            continue;
        }
        let fd = (rows[k + 1][1] - rows[k - 1][1]) / (rows[k + 1][0] - rows[k - 1][0]);
        worst = worst.max((fd - rows[k][2]).abs() / (1.0 + rows[k][2].abs()));
        if k > first {
            rise = rise.max(fd);
        }
    }
    (worst, rise)
}

/// With a smooth correction u_c(t) of θ̇ and its derivative in v̇_r, the
/// Lyapunov oracle holds as for the single robot: dW/dt is the closed form
/// and W never increases once |ζ| < π/2. Without the derivative term it
/// fails both: the closed form is wrong and W rises.
#[test]
fn lyapunov_oracle_holds_with_a_speed_correction_and_fails_without_its_derivative() {
    let rows = corrected_run(true);
    let (worst, rise) = lyapunov_checks(&rows);
    assert!(
        worst < 1e-4,
        "dW/dt differs from the closed form by {worst:e}"
    );
    assert!(rise <= 1e-9, "W rose at {rise:e}/s");
    assert!(rows.last().unwrap()[1] < 1e-3 * rows[0][1]);
    let (worst, rise) = lyapunov_checks(&corrected_run(false));
    println!("without u̇_c: closed form off by {worst:e}, W rises at up to {rise:e}/s");
    assert!(
        worst > 1e-2,
        "the closed form should fail without u̇_c: {worst:e}"
    );
    assert!(rise > 1e-6, "W should rise without u̇_c: {rise:e}");
}
