//! Fleets (issue 25, sections 2 and 3): several robots compiled from one
//! scenario file's `[[robots]]`, run in lockstep on the kinematic plant, their
//! path parameters synchronised over a communication graph.
//!
//! Oracles: the one-robot run of each robot's own scenario (k_c = 0 must
//! reproduce it bit for bit), the reduced first-order θ-loop of
//! `sim::coordination::theta_loop` (robots started on their paths follow it)
//! and its delay margin τ* = π / (2 k_c λ_max) (Olfati-Saber and Murray 2004;
//! the table of docs/validation.md, "Coordination: the θ-loop against
//! theory"), and hand-written bad files with the message each must give.

mod common;

use std::path::PathBuf;

use common::*;
use garcia_twin::model::coordination::{DelayPlacement, delay_margin};
use garcia_twin::sim::coordination::theta_loop::ThetaLoop;
use garcia_twin::sim::fleet::metrics::{coordination_error, summarize};
use garcia_twin::sim::fleet::run::run_fleet;
use garcia_twin::sim::fleet::{Fleet, footprint, overlap};
use garcia_twin::sim::{self, PlantKind, RunOptions, Trace};

/// Where the test files claim to live (errors name it; nothing is read there).
fn file() -> PathBuf {
    PathBuf::from("/tmp/fleet_test.toml")
}

/// A fleet file: the shared sections with `[coordination]` `coord`, then `robots`.
fn fleet_text(coord: &str, robots: &str) -> String {
    format!(
        r#"
name = "fleet_test"
duration = 12.0
[path]
kind = "line"
heading = 0.0
[controller]
rate_hz = 100.0
speed = 0.2
gains = {{ gamma = 50.0, k1 = 1.22, k2 = 1.55, k3 = 1.1 }}
[robot]
asset = {asset}
[sensor]
rate_hz = 100.0
{coord}
{robots}
"#,
        asset = garcia_asset_toml()
    )
}

fn compile(coord: &str, robots: &str) -> Result<Fleet, String> {
    Fleet::from_toml(&file(), &fleet_text(coord, robots)).map_err(|e| e.to_string())
}

/// Three robots on parallel lines 0.5 m apart, off their references.
const THREE: &str = r#"
[[robots]]
slot = { offset = -0.5 }
initial = { x = 0.3, y = -0.45, psi = 0.0, theta = 0.3 }
[[robots]]
initial = { x = 0.0, y = 0.05, psi = 0.1, theta = 0.0 }
[[robots]]
slot = { offset = 0.5 }
initial = { x = -0.2, y = 0.55, psi = -0.1, theta = -0.2 }
controller = { kind = "pure_pursuit" }
"#;

fn run(fleet: &Fleet) -> Vec<Trace> {
    let mut traces = vec![Trace::default(); fleet.len()];
    run_fleet(
        fleet,
        PlantKind::Kinematic,
        RunOptions::default(),
        &mut traces,
    )
    .unwrap();
    traces
}

/// Every row's every value, bit for bit (Debug prints f64 exactly, NaN too).
fn rows(t: &Trace) -> Vec<String> {
    t.samples.iter().map(|s| format!("{s:?}")).collect()
}

/// With k_c = 0 each robot of the fleet, a pure-pursuit one among them, is
/// the robot alone: its own compiled scenario run by the one-robot loop
/// gives the same rows bit for bit. Each robot settles within 2 cm by 6 s,
/// and each maneuvering one passes the one-robot Lyapunov check (Ẇ ≤ 0 and
/// W never rising from row to row, `common::assert_w_non_increasing`) with
/// W falling below 1e-6 of its start.
#[test]
fn with_no_coupling_every_robot_is_the_robot_alone() {
    let fleet = compile("", THREE).unwrap();
    assert_eq!(fleet.k_c, 0.0, "no [coordination]: no coupling");
    let traces = run(&fleet);
    for (r, tr) in fleet.robots.iter().zip(&traces) {
        let mut alone = Trace::default();
        sim::run(
            &r.scenario,
            PlantKind::Kinematic,
            RunOptions::default(),
            &mut alone,
        )
        .unwrap();
        assert_eq!(rows(tr), rows(&alone), "robot {}", r.name);
        assert_eq!(tr.samples.len(), 1201);
        let s = garcia_twin::sim::metrics::settling_time(&tr.samples, 0.02);
        assert!(s.is_some_and(|t| t < 6.0), "{}: settled at {s:?}", r.name);
    }
    for (r, tr) in fleet.robots.iter().zip(&traces).take(2) {
        assert_w_non_increasing(&tr.samples, &r.name);
        let w0 = tr.samples[0].control.w;
        let w_end = tr.samples.last().unwrap().control.w;
        assert!(w_end < 1e-6 * w0, "{}: W {w0} → {w_end}", r.name);
    }
}

/// Three robots started on their lines (errors 0, ω_s = 0) with θ spread,
/// both values delayed by τ, k_c = 0.5 1/s on the line graph (λ_max = 3,
/// τ* = π/3 s).
fn on_path(placement: DelayPlacement, tau: f64) -> Fleet {
    let coord = format!(
        "[coordination]\ngraph = \"line\"\nk_c = 0.5\nplacement = \"{}\"\n[coordination.links]\nrate = 100.0\ndelay = {tau}\n",
        placement.name()
    );
    let robots = r#"
[[robots]]
slot = { offset = -0.5 }
initial = { x = 0.3, y = -0.5, psi = 0.0, theta = 0.3 }
[[robots]]
initial = { x = 0.0, y = 0.0, psi = 0.0, theta = 0.0 }
[[robots]]
slot = { offset = 0.5 }
initial = { x = -0.2, y = 0.5, psi = 0.0, theta = -0.2 }
"#;
    let mut f = compile(&coord, robots).unwrap();
    for r in &mut f.robots {
        r.scenario.duration = 60.0;
    }
    f
}

/// Below the delay margin the fleet's coordination error decays, above it
/// it grows; with the robot's own θ undelayed it stays bounded at about
/// three times the margin (Münz et al. 2010: stable for any constant delay), on
/// the offset robots of different degree keep. In every case the fleet's
/// e(t) is the first-order θ-loop's (the model the margins table of
/// docs/validation.md is measured on) to within 1e-9 of its largest value.
#[test]
fn the_delay_margin_separates_decay_from_growth() {
    let both = DelayPlacement::BothDelayed;
    let lambda = on_path(both, 0.0).graph.lambda_max();
    let margin = delay_margin(0.5, lambda);
    assert!((margin - std::f64::consts::FRAC_PI_3).abs() < 1e-12);
    let own = DelayPlacement::NeighboursDelayed;
    for (placement, tau) in [(both, 0.84), (both, 1.31), (own, 3.1)] {
        let fleet = on_path(placement, tau);
        let e = coordination_error(&fleet, &run(&fleet));
        let n = e.len();
        let peak = |a: usize, b: usize| e[a..b].iter().map(|x| x.1).fold(0.0, f64::max);
        let (early, late) = (peak(n / 4, n / 2), peak(3 * n / 4, n));
        match (placement, tau < margin) {
            (DelayPlacement::BothDelayed, true) => {
                assert!(late < 0.05 * early, "τ = {tau} < τ*: {early} → {late}")
            }
            (DelayPlacement::BothDelayed, false) => {
                assert!(late > 2.0 * early, "τ = {tau} > τ*: {early} → {late}")
            }
            _ => {
                let swing = e[3 * n / 4..]
                    .iter()
                    .map(|x| x.1)
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    late <= early && late - swing < 0.05 * late,
                    "own undelayed: {early} → {late}, swing {swing}"
                );
                // The middle robot trails the ends by v_s τ / (3 + 4 k_c τ)
                // (the closed form of docs/validation.md).
                let offset = 0.2 * tau / (3.0 + 4.0 * 0.5 * tau);
                let last = e[n - 1].1;
                assert!(
                    (last - offset).abs() < 0.02 * offset,
                    "offset {last} vs {offset}"
                );
            }
        }
        // The reduced loop on the same grid: Euler at the control period.
        let theory = ThetaLoop {
            graph: fleet.graph.clone(),
            k_c: 0.5,
            v_s: 0.2,
            placement,
            delay_s: tau,
            dt: 0.01,
            duration: 60.0,
            initial: vec![0.3, 0.0, -0.2],
        }
        .simulate();
        assert_eq!(theory.error.len(), n);
        let worst = theory
            .error
            .iter()
            .zip(&e)
            .map(|(a, b)| (a - b.1).abs())
            .fold(0.0, f64::max);
        let scale = theory.error.iter().copied().fold(0.0, f64::max);
        assert!(
            worst < 1e-9 * scale,
            "τ = {tau}: fleet vs θ-loop {worst} of {scale}"
        );
    }
}

/// The bad files each name the file, the field and the reason.
#[test]
fn bad_fleets_name_the_file_the_field_and_the_reason() {
    let robot =
        |x: f64, y: f64| format!("[[robots]]\ninitial = {{ x = {x}, y = {y}, psi = 0.0 }}\n");
    let two = format!("{}{}", robot(0.0, 0.0), robot(0.1, 0.05));
    let e = compile("", &two).unwrap_err();
    assert_eq!(
        e,
        "/tmp/fleet_test.toml: `robots[1].initial`: robot 1 (robot1) at (0.1, 0.05) overlaps robot 0 (robot0) at (0, 0): their footprints intersect at the start"
    );
    let three = format!("{}{}{}", robot(0.0, 0.0), robot(0.0, 1.0), robot(0.0, 2.0));
    let coord = |body: &str| format!("[coordination]\nk_c = 0.5\n{body}");
    let e = compile(&coord("graph = [[1], [0, 5], [1]]"), &three).unwrap_err();
    assert_eq!(
        e,
        "/tmp/fleet_test.toml: `coordination.graph`: robot 1 names robot 5, which does not exist: the fleet has 3 robots, 0 to 2"
    );
    let e = compile(&coord("[coordination.links]\ndelay = -0.1"), &three).unwrap_err();
    assert!(
        e.starts_with("/tmp/fleet_test.toml: `coordination.links.delay`: ") && e.contains("-0.1"),
        "{e}"
    );
    let e = compile(
        &coord("[coordination.links]\ndrop_probability = 1.5"),
        &three,
    )
    .unwrap_err();
    assert!(
        e.starts_with("/tmp/fleet_test.toml: `coordination.links.drop_probability`: ")
            && e.contains("1.5"),
        "{e}"
    );
    let many: String = (0..10_000).map(|i| robot(i as f64, 0.0)).collect();
    let e = compile("", &many).unwrap_err();
    assert_eq!(
        e,
        "/tmp/fleet_test.toml: `robots`: at most 512 robots in one world, got 10000"
    );
    let pp = three.replacen(
        "[[robots]]\n",
        "[[robots]]\ncontroller = { kind = \"samson\" }\n",
        1,
    );
    let e = compile(&coord(""), &pp).unwrap_err();
    assert!(
        e.starts_with("/tmp/fleet_test.toml: `robots[0].controller.kind`: coordination (k_c = 0.5) corrects the maneuvering law's path-parameter speed; robot 0 runs \"samson\""),
        "{e}"
    );
    let e = compile(
        "",
        &three.replacen("[[robots]]\n", "[[robots]]\nspeed = 1.0\n", 1),
    )
    .unwrap_err();
    assert!(
        e.contains("`robots[0].speed`: unknown key: a robot takes name, asset"),
        "{e}"
    );
    let e = compile(
        "",
        &three.replacen("initial = { x = 0", "initial = { x = 1e308", 1),
    )
    .unwrap_err();
    assert!(
        e.starts_with("/tmp/fleet_test.toml: `robots[0].initial.x`: "),
        "{e}"
    );
    let e = compile("[coordination]\ngraph = \"star\"", &three).unwrap_err();
    assert!(
        e.contains("`coordination.graph`: \"line\", \"ring\", \"complete\", or an adjacency list"),
        "{e}"
    );
    let e = compile("", "").unwrap_err();
    assert!(e.contains("`robots`"), "{e}");
}

/// A one-robot loader given a fleet file says so, by the file's key.
#[test]
fn a_one_robot_command_refuses_a_fleet_in_words() {
    let text = fleet_text("", THREE);
    let e = garcia_twin::sim::scenario::Scenario::from_toml(&file(), &text)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "/tmp/fleet_test.toml: `robots`: a fleet scenario ([[robots]]): `garcia-twin run` runs it; this command takes one robot"
    );
}

/// A slot moves the shared line sideways (to its left) and along it; on a
/// circle it changes the radius and turns the start by shift / R.
#[test]
fn formation_slots_place_the_paths() {
    let fleet = compile("", THREE).unwrap();
    let at = |i: usize, th: f64| fleet.robots[i].scenario.path.eval(th).p;
    assert_eq!((at(0, 2.0).x, at(0, 2.0).y), (2.0, -0.5));
    assert_eq!((at(1, 2.0).x, at(1, 2.0).y), (2.0, 0.0));
    assert_eq!((at(2, 2.0).x, at(2, 2.0).y), (2.0, 0.5));
    let circle = fleet_text("", "").replace(
        "kind = \"line\"\nheading = 0.0",
        "kind = \"circle\"\nradius = 2.0",
    );
    let robots = r#"
[[robots]]
slot = { offset = 0.5, shift = 1.0 }
initial = { x = 1.3, y = 0.8, psi = 2.0 }
[[robots]]
initial = { x = 2.0, y = 0.0, psi = 1.57 }
"#;
    let f = Fleet::from_toml(&file(), &format!("{circle}{robots}")).unwrap();
    let p = f.robots[0].scenario.path.eval(0.0).p;
    assert!((p.norm() - 1.5).abs() < 1e-12, "radius 2 − 0.5");
    assert!(
        (p.y.atan2(p.x) - 0.5).abs() < 1e-12,
        "turned by shift / R = 1/2"
    );
    assert_eq!(f.robots[0].theta_scale, std::f64::consts::TAU, "one lap");
    let bad = format!(
        "{}{}",
        circle, "[[robots]]\nslot = { offset = 2.5 }\ninitial = { x = 0.0, y = 0.0, psi = 0.0 }\n"
    );
    let e = Fleet::from_toml(&file(), &bad).unwrap_err().to_string();
    assert!(
        e.contains("`robots[0].slot.offset`: an offset of 2.5 m"),
        "{e}"
    );
}

/// The same fleet twice, and inside one- and two-thread pools: the same rows
/// bit for bit (the links' drops are seeded, nothing depends on threads).
#[test]
fn a_fleet_run_is_deterministic_on_one_and_two_threads() {
    let coord = "[coordination]\nk_c = 0.5\n[coordination.links]\nrate = 20.0\ndelay = 0.1\ndrop_probability = 0.3\nseed = 3\noutages = [[2.0, 4.0]]\n";
    let text = fleet_text(
        coord,
        &THREE.replace("controller = { kind = \"pure_pursuit\" }", ""),
    );
    let once = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let fleet = Fleet::from_toml(&file(), &text).unwrap();
            let traces = run(&fleet);
            traces.iter().map(rows).collect::<Vec<_>>()
        })
    };
    let a = once(1);
    assert_eq!(a, once(2));
    assert_eq!(a, once(1));
}

/// The shipped three-line fleet: the robots come abreast (coordination
/// error from 0.5 m to below 2 cm) and never closer than 0.4 m; messages
/// are dropped at about the file's 5 %.
#[test]
fn the_shipped_three_line_fleet_comes_abreast() {
    let path = root().join("scenarios/fleet/three_lines.toml");
    let fleet = Fleet::load(&path).unwrap();
    let traces = run(&fleet);
    let mut end = garcia_twin::sim::fleet::run::FleetEnd::default();
    let mut t2 = vec![Trace::default(); fleet.len()];
    end.links = run_fleet(&fleet, PlantKind::Kinematic, RunOptions::default(), &mut t2)
        .unwrap()
        .links;
    let s = summarize(&fleet, "kinematic", &traces, &end, 0.02);
    assert_eq!(s.coordination_error_initial, 0.5);
    assert!(s.coordination_error_final < 0.02, "{s:?}");
    assert!(s.min_inter_robot_distance_m.unwrap() > 0.4, "{s:?}");
    assert_eq!(s.footprint_overlap_updates, 0);
    let drop = s.messages_dropped as f64 / s.messages_sent as f64;
    assert!((drop - 0.05).abs() < 0.02, "{drop}");
    assert!(s.robots.iter().all(|r| r.summary.settling_time_s.is_some()));
}

/// The separating-axis test against hand-placed rectangles.
#[test]
fn footprints_overlap_exactly_when_they_intersect() {
    let fleet = compile("", THREE).unwrap();
    let sc = &fleet.robots[0].scenario;
    let g = &sc.robot.geometry;
    let at = |x: f64, y: f64, psi: f64| {
        footprint(sc, garcia_twin::model::geometry::Pose::new(x, y, psi))
    };
    let a = at(0.0, 0.0, 0.0);
    // Side by side: width apart plus or minus a millimetre.
    assert!(!overlap(&a, &at(0.0, g.width + 1e-3, 0.0)));
    assert!(overlap(&a, &at(0.0, g.width - 1e-3, 0.0)));
    // Nose to tail, the second turned by π: noses meet at 2 · axle_to_nose.
    assert!(!overlap(
        &a,
        &at(2.0 * g.axle_to_nose + 1e-3, 0.0, std::f64::consts::PI)
    ));
    assert!(overlap(
        &a,
        &at(2.0 * g.axle_to_nose - 1e-3, 0.0, std::f64::consts::PI)
    ));
    // Diagonal: a corner just clear of a rectangle turned by π/4.
    let d = 0.5 * (g.length.hypot(g.width)) + 0.5 * (g.length.hypot(g.width));
    assert!(!overlap(&at(0.0, 0.0, 0.0), &at(d, d, 0.0)));
}

/// The CLI: `run --json` on a fleet gives each robot's summary and the
/// coordination keys, on the kinematic plant and on the twin (default).
#[test]
fn run_json_on_a_fleet_has_every_robot_and_the_coordination_keys() {
    let path = root().join("scenarios/fleet/three_lines.toml");
    let v = json_of(bin().arg("run").arg(&path).args([
        "--plant",
        "kinematic",
        "--json",
        "--no-record",
        "--duration",
        "8",
    ]));
    let robots = v["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 3);
    assert_eq!(robots[1]["name"], "middle");
    assert!(robots[0]["settling_time_s"].as_f64().is_some());
    for k in [
        "coordination_error_initial",
        "coordination_error_final",
        "coordination_error_max_after_settling",
        "coordination_error_rms_after_settling",
        "min_inter_robot_distance_m",
        "footprint_overlap_updates",
    ] {
        assert!(v[k].is_number(), "{k}: {}", v[k]);
    }
    assert_eq!(v["duration_s"], serde_json::Value::Null);
    assert_eq!(robots[0]["duration_s"], 8.0);
    // The default plant, the twin: every robot in one rapier world.
    let twin =
        json_of(
            bin()
                .arg("run")
                .arg(&path)
                .args(["--json", "--no-record", "--duration", "8"]),
        );
    assert_eq!(twin["model"], "dynamic");
    assert_eq!(v["model"], "kinematic");
    let robots = twin["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 3);
    assert!(
        robots[2]["energy_j"].as_f64().is_some_and(|e| e > 0.0),
        "{}",
        robots[2]
    );
}

/// The fleet's state is a snapshot: cloned halfway through a coordinated
/// run with drops and an outage, both copies finish on the same rows, and
/// those are the rows of the run from the start (the model is only borrowed).
#[test]
fn a_fleet_state_cloned_mid_run_has_the_same_future() {
    use garcia_twin::sim::fleet::run::FleetState;
    let coord = "[coordination]\nk_c = 0.5\n[coordination.links]\nrate = 20.0\ndelay = 0.1\ndrop_probability = 0.3\nseed = 3\noutages = [[5.0, 7.0]]\n";
    let text = fleet_text(
        coord,
        &THREE.replace("controller = { kind = \"pure_pursuit\" }", ""),
    );
    let fleet = Fleet::from_toml(&file(), &text).unwrap();
    let mut st = FleetState::start(&fleet, PlantKind::Kinematic, None).unwrap();
    let mut tr = vec![Trace::default(); fleet.len()];
    for _ in 0..600 {
        assert!(st.advance(&fleet, None, &mut tr).unwrap());
    }
    let (mut st2, mut tr2) = (st.clone(), tr.clone());
    while st.advance(&fleet, None, &mut tr).unwrap() {}
    while st2.advance(&fleet, None, &mut tr2).unwrap() {}
    let whole: Vec<_> = run(&fleet).iter().map(rows).collect();
    assert_eq!(tr.iter().map(rows).collect::<Vec<_>>(), whole);
    assert_eq!(tr2.iter().map(rows).collect::<Vec<_>>(), whole);
    assert!(
        st.links.counts().lost_in_outage > 0,
        "the outage was crossed"
    );
}
