//! The shipped fleet scenarios (issue 25, section 5), each run on the
//! kinematic plant and held to the claim its file makes. Oracles: the
//! geometry the files state (radii, a translated figure eight, slots an
//! eighth of a lap apart), the robots' own rim speed limit, and, for the
//! ring, the same eight robots on a line graph, which must keep the offset
//! the ring does not (Münz et al. 2010: an offset in proportion to the
//! degrees' spread, none on a regular graph).

mod common;

use common::*;
use garcia_twin::sim::fleet::Fleet;
use garcia_twin::sim::fleet::metrics::{FleetSummary, coordination_error, summarize};
use garcia_twin::sim::fleet::run::run_fleet;
use garcia_twin::sim::{PlantKind, RunOptions, Trace};

/// Run `fleet` on the kinematic plant: its traces, e(t) and its summary.
fn run(fleet: &Fleet) -> (Vec<Trace>, Vec<(f64, f64)>, FleetSummary) {
    let mut traces = vec![Trace::default(); fleet.len()];
    let end = run_fleet(
        fleet,
        PlantKind::Kinematic,
        RunOptions::default(),
        &mut traces,
    )
    .unwrap();
    let e = coordination_error(fleet, &traces);
    let s = summarize(fleet, "kinematic", &traces, &end, 0.01);
    (traces, e, s)
}

fn load(name: &str) -> Fleet {
    Fleet::load(&root().join("scenarios/fleet").join(name)).unwrap()
}

/// max e(t) over a ≤ t < b.
fn max_in(e: &[(f64, f64)], a: f64, b: f64) -> f64 {
    e.iter()
        .filter(|(t, _)| (a..b).contains(t))
        .map(|x| x.1)
        .fold(f64::MIN, f64::max)
}

/// No footprint overlap, robots at least `least` m apart, and every command
/// within the rim speed limit: |v| + |ω| B / 2 ≤ max_wheel_speed.
fn physically_sound(fleet: &Fleet, traces: &[Trace], s: &FleetSummary, least: f64) {
    assert_eq!(s.footprint_overlap_updates, 0, "{}", fleet.name);
    let d = s.min_inter_robot_distance_m.unwrap();
    assert!(d > least, "{}: robots {d} m apart", fleet.name);
    for (r, tr) in fleet.robots.iter().zip(traces) {
        let robot = &r.scenario.robot;
        let half = robot.geometry.wheel_separation / 2.0;
        let worst = tr
            .samples
            .iter()
            .map(|x| x.control.v.abs() + x.control.omega.abs() * half)
            .fold(0.0, f64::max);
        assert!(
            worst <= robot.wheels.max_wheel_speed,
            "{} {}: a wheel asked for {worst} m/s",
            fleet.name,
            r.name
        );
        assert!(r.scenario.duration > 0.0 && tr.samples.len() > 100);
    }
}

#[test]
fn concentric_circles_keep_the_robots_abreast_on_a_ray() {
    let fleet = load("concentric_circles.toml");
    let (traces, e, s) = run(&fleet);
    physically_sound(&fleet, &traces, &s, 0.45);
    // They start 0.3 rad (0.048 laps) apart each; abreast within 0.003 laps
    // (about 1°) from 10 s on.
    assert!(e[0].1 > 0.09, "{}", e[0].1);
    let late = max_in(&e, 10.0, 41.0);
    assert!(late < 0.003, "e after 10 s: {late}");
    // Abreast on a ray: the polar angles of P agree, and the inner robots
    // are slower in proportion to their radius (1.5 : 1.0 : 0.5).
    let n = traces[0].samples.len();
    let mut mean_v = [0.0; 3];
    let mut spread = 0.0f64;
    for k in (0..n).filter(|&k| traces[0].samples[k].t() >= 10.0) {
        let ang: Vec<f64> = traces
            .iter()
            .map(|t| t.samples[k].pose.y.atan2(t.samples[k].pose.x))
            .collect();
        if ang.iter().all(|a| a.abs() < 3.0) {
            let hi = ang.iter().cloned().fold(f64::MIN, f64::max);
            let lo = ang.iter().cloned().fold(f64::MAX, f64::min);
            spread = spread.max(hi - lo);
        }
        for (m, t) in mean_v.iter_mut().zip(&traces) {
            *m += t.samples[k].control.v;
        }
    }
    assert!(spread < 0.02, "polar angles {spread} rad apart");
    let ratio = [mean_v[0] / mean_v[1], mean_v[0] / mean_v[2]];
    assert!((ratio[0] - 1.5).abs() < 0.015, "{ratio:?}");
    assert!((ratio[1] - 3.0).abs() < 0.03, "{ratio:?}");
}

#[test]
fn the_figure_eight_outage_grows_the_error_and_it_recovers() {
    let fleet = load("figure_eight_outage.toml");
    assert_eq!(fleet.links.outages.len(), 1);
    let (traces, e, s) = run(&fleet);
    physically_sound(&fleet, &traces, &s, 0.45);
    assert!(s.messages_lost_in_outage > 0 && s.messages_dropped == 0);
    let before = max_in(&e, 13.0, 15.0);
    let during = max_in(&e, 15.0, 18.5);
    let after = max_in(&e, 25.0, 41.0);
    assert!(before < 0.002, "before the outage {before}");
    assert!(during > 5.0 * before, "during {during} vs before {before}");
    assert!(after < 0.3 * during, "after {after} vs during {during}");
    // Abreast robots sit 0.6 m apart (the eights are translated copies).
    let gap = |k: usize| {
        let (a, b) = (traces[0].samples[k].pose, traces[1].samples[k].pose);
        (a.x - b.x).hypot(a.y - b.y)
    };
    let last = traces[0].samples.len() - 1;
    assert!((gap(last) - 0.6).abs() < 0.02, "{}", gap(last));
}

#[test]
fn a_ring_keeps_no_offset_where_a_line_graph_does() {
    let path = root().join("scenarios/fleet/ring_of_eight.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let ring = Fleet::from_toml(&path, &text).unwrap();
    let line_text = text.replace("graph = \"ring\"", "graph = \"line\"");
    assert_ne!(line_text, text);
    let line = Fleet::from_toml(&path, &line_text).unwrap();
    let (traces, e_ring, s) = run(&ring);
    physically_sound(&ring, &traces, &s, 0.8);
    let (_, e_line, _) = run(&line);
    let (r, l) = (max_in(&e_ring, 25.0, 41.0), max_in(&e_line, 25.0, 41.0));
    assert!(r < 1e-3, "ring after 25 s: {r}");
    assert!(l > 5.0 * r && l > 0.005, "line {l} vs ring {r}");
    // Evenly spaced: neighbours on the circle an eighth of a lap apart,
    // 2 R sin(π/8) = 1.531 m.
    let last = traces[0].samples.len() - 1;
    for i in 0..8 {
        let (a, b) = (
            traces[i].samples[last].pose,
            traces[(i + 1) % 8].samples[last].pose,
        );
        let d = (a.x - b.x).hypot(a.y - b.y);
        assert!((d - 1.531).abs() < 0.02, "r{i}–r{}: {d}", (i + 1) % 8);
    }
}
