//! The twin fleet: several robots in one rapier world (issue 25, section 2).
//!
//! Oracles: the lone robot's run (a one-robot fleet, and robots far apart
//! with k_c = 0, must give its rows bit for bit), the momentum balance of an
//! impact (the robots' momentum changes only by the floor's impulses,
//! bounded by μ N Δt at the wheels and c N Δt at the caster), rapier's
//! allowed linear error as the deepest overlap, and statics of a pushed robot
//! and of a robot against a wall.

mod common;

use common::*;
use garcia_twin::model::arena::{Arena, Obstacle};
use garcia_twin::model::geometry::Pose;
use garcia_twin::model::robot::Robot;
use garcia_twin::sim::fleet::Fleet;
use garcia_twin::sim::fleet::run::run_fleet;
use garcia_twin::sim::plant::PlantCommand;
use garcia_twin::sim::plant::twin::{
    CompileOptions, RapierWorld, TwinEnv, TwinModel, TwinRobot, TwinStart, TwinStepper, WorldRobots,
};
use garcia_twin::sim::{self, PlantKind, RunOptions, Trace};

/// Every row's every value, bit for bit.
fn rows(t: &Trace) -> Vec<String> {
    t.samples.iter().map(|s| format!("{s:?}")).collect()
}

/// A fleet file of `robots` (`[[robots]]` elements) on a shared line.
fn fleet(coord: &str, robots: &str) -> Fleet {
    let text = format!(
        "name = \"twin_fleet_test\"\nduration = 6.0\n[path]\nkind = \"line\"\nheading = 0.0\n\
         [controller]\nrate_hz = 100.0\nspeed = 0.2\ngains = {{ gamma = 50.0, k1 = 1.22, k2 = 1.55, k3 = 1.1 }}\n\
         [robot]\nasset = {}\n[sensor]\nrate_hz = 100.0\nnoise_xy = 0.002\nnoise_psi = 0.005\n{coord}\n{robots}\n",
        garcia_asset_toml()
    );
    Fleet::from_toml(std::path::Path::new("/tmp/twin_fleet_test.toml"), &text).unwrap()
}

/// Each robot of `fleet` on the twin fleet against its scenario run alone.
fn assert_each_is_alone(fleet: &Fleet) {
    let mut traces = vec![Trace::default(); fleet.len()];
    run_fleet(fleet, PlantKind::Twin, RunOptions::default(), &mut traces).unwrap();
    for (r, tr) in fleet.robots.iter().zip(&traces) {
        let mut alone = Trace::default();
        sim::run(
            &r.scenario,
            PlantKind::Twin,
            RunOptions::default(),
            &mut alone,
        )
        .unwrap();
        assert_eq!(tr.samples.len(), 601);
        assert_eq!(rows(tr), rows(&alone), "robot {}", r.name);
        assert_eq!(tr.events.len(), alone.events.len(), "robot {}", r.name);
    }
}

/// A one-robot fleet on the twin is the robot alone, bit for bit: the same
/// world (one chassis, laid out as the lone twin's), the same steps.
#[test]
fn a_one_robot_twin_fleet_is_the_robot_alone_bit_for_bit() {
    let one = fleet(
        "",
        "[[robots]]\ninitial = { x = 0.0, y = 0.1, psi = 0.2, theta = 0.0 }\n",
    );
    assert_each_is_alone(&one);
}

/// With k_c = 0 and robots 3 m apart (never in contact), each robot of the
/// shared world is the robot alone, bit for bit: rapier integrates each
/// body and solves each contact pair on its own, so a second island changes
/// nothing of the first.
#[test]
fn robots_far_apart_without_coupling_are_each_alone_bit_for_bit() {
    let three = fleet(
        "",
        "[[robots]]\nslot = { offset = -3.0 }\ninitial = { x = 0.3, y = -2.95, psi = 0.0, theta = 0.3 }\n\
         [[robots]]\ninitial = { x = 0.0, y = 0.05, psi = 0.1, theta = 0.0 }\n\
         [[robots]]\nslot = { offset = 3.0 }\ninitial = { x = -0.2, y = 3.05, psi = -0.1, theta = -0.2 }\n",
    );
    assert_eq!(three.k_c, 0.0);
    assert_each_is_alone(&three);
}

/// Robots of one rapier world driven by wheel set-points (no controller).
struct Robots {
    models: Vec<TwinModel>,
    states: Vec<TwinRobot>,
}

impl WorldRobots for Robots {
    fn count(&self) -> usize {
        self.states.len()
    }
    fn robot(&mut self, i: usize) -> (&TwinModel, &mut TwinRobot) {
        (&self.models[i], &mut self.states[i])
    }
}

struct World {
    robots: Robots,
    rw: RapierWorld,
    stepper: TwinStepper,
}

/// Garcias at `robots`' poses, each moving at and commanded to its forward
/// speed v [m/s] (wheel set-points v / r), in `env`.
fn world(env: &TwinEnv, robots: &[(Pose, f64)]) -> World {
    let robot = Robot::garcia();
    let models: Vec<TwinModel> = robots
        .iter()
        .map(|_| TwinModel::compile(&robot, env, &CompileOptions::default()).unwrap())
        .collect();
    let layout: Vec<_> = models
        .iter()
        .zip(robots)
        .map(|(m, r)| (m.world(), r.0))
        .collect();
    let (mut rw, stepper) = models[0].world().build_fleet(&layout).unwrap();
    let r = robot.wheel_radii();
    let mut states = Vec::new();
    for (i, (m, &(pose, v))) in models.iter().zip(robots).enumerate() {
        let start = TwinStart::Moving {
            pose,
            v,
            omega: 0.0,
        };
        let chassis = rw.chassis[i];
        let mut s = TwinRobot::start(m, &mut rw, chassis, start).unwrap();
        let cmd = PlantCommand {
            wheel_speeds: [v / r[0], v / r[1]],
            ..PlantCommand::default()
        };
        s.set_command(m, &cmd);
        states.push(s);
    }
    World {
        robots: Robots { models, states },
        rw,
        stepper,
    }
}

impl World {
    fn step(&mut self) {
        let params = *self.robots.models[0].world().params();
        self.stepper
            .step_robots(&params, &mut self.rw, &mut self.robots);
    }

    /// Centre-of-mass velocity [m/s] and mass [kg] of robot `i`.
    fn body(&self, i: usize) -> ([f64; 2], f64) {
        let rb = &self.rw.bodies[self.rw.chassis[i].body];
        ([rb.linvel().x, rb.linvel().y], rb.mass())
    }

    /// Momentum along x of all robots [N s].
    fn momentum_x(&self) -> f64 {
        (0..self.robots.states.len())
            .map(|i| self.body(i).1 * self.body(i).0[0])
            .sum()
    }

    /// The deepest overlap of chassis `a` and `b` now [m] (0: apart), and
    /// whether rapier's contact between them pushed in the last step.
    fn overlap(&self, a: usize, b: usize) -> (f64, bool) {
        let (ca, cb) = (self.rw.chassis[a].collider, self.rw.chassis[b].collider);
        let Some(pair) = self.rw.narrow_phase.contact_pair(ca, cb) else {
            return (0.0, false);
        };
        let deepest = pair
            .manifolds()
            .iter()
            .flat_map(|m| m.points.iter().map(|p| p.dist))
            .fold(f64::INFINITY, f64::min);
        ((-deepest).max(0.0), pair.total_impulse_magnitude() > 0.0)
    }

    /// The largest impulse the floor can give robot `i` in a step \[N s\]:
    /// μ (N_l + N_r) Δt at the wheels plus c N_c Δt at the caster.
    fn floor_bound(&self, i: usize, env: &TwinEnv) -> f64 {
        let loads = self.robots.states[i].normal_loads();
        let c = Robot::garcia().wheels.caster_rolling_resistance;
        (env.friction * (loads.wheel[0] + loads.wheel[1]) + c * loads.caster) * env.physics_dt
    }
}

/// Two robots driven head-on along x, A at 0.3 m/s, B at 0.1 m/s towards it:
/// through the impact (from the first step their contact pushes until they
/// stop closing) their momentum
/// along the line of centres changes by no more than the floor's impulses
/// allow, which is far less than A's own change (the contact's forces act
/// and react); at its end both move at the common velocity of a plastic
/// impact within the same bound; and over 2 s, their motors pushing on, they
/// never overlap deeper than rapier's allowed linear error.
#[test]
fn a_head_on_impact_conserves_momentum_along_the_line_of_centres() {
    let env = TwinEnv::default();
    let g = Robot::garcia().geometry;
    let gap = 2.0 * g.axle_to_nose + 0.03;
    let mut w = world(
        &env,
        &[
            (Pose::new(0.0, 0.0, 0.0), 0.3),
            (Pose::new(gap, 0.0, std::f64::consts::PI), 0.1),
        ],
    );
    let allowed = w.robots.models[0].world().params().allowed_linear_error();
    let (mass, p_start) = (w.body(0).1 + w.body(1).1, w.momentum_x());
    let (mut before, mut bound, mut after) = (None, 0.0, None);
    let mut deepest: f64 = 0.0;
    for _ in 0..2000 {
        let (p0, v0) = (w.momentum_x(), w.body(0).0[0]);
        let b = w.floor_bound(0, &env) + w.floor_bound(1, &env);
        w.step();
        let (depth, touching) = w.overlap(0, 1);
        deepest = deepest.max(depth);
        if after.is_none() && (touching || before.is_some()) {
            before.get_or_insert((p0, v0));
            bound += b;
            if w.body(0).0[0] - w.body(1).0[0] <= 1e-9 {
                after = Some((w.momentum_x(), [w.body(0).0[0], w.body(1).0[0]]));
            }
        }
    }
    let (p_before, v_a_before) = before.expect("the robots met");
    let (p_after, v_after) = after.expect("the impact ended");
    assert!(
        (p_before - p_start).abs() < 0.05 * p_start.abs(),
        "{p_before} vs {p_start}"
    );
    assert!(
        (p_after - p_before).abs() <= bound,
        "Δp = {} N s beyond the floor's {bound} N s",
        p_after - p_before
    );
    let lost_by_a = w.body(0).1 * (v_a_before - v_after[0]);
    assert!(
        lost_by_a > 10.0 * bound,
        "A lost {lost_by_a} N s, bound {bound} N s"
    );
    eprintln!(
        "impact: Δp {} N s, floor bound {bound} N s, A lost {lost_by_a} N s, deepest overlap {deepest} m (allowed {allowed} m)",
        p_after - p_before
    );
    let common = p_before / mass;
    for (i, v) in v_after.iter().enumerate() {
        assert!(
            (v - common).abs() * w.body(i).1 <= bound,
            "robot {i} at {v} m/s, a plastic impact's common velocity {common} m/s"
        );
    }
    assert!(
        deepest <= allowed,
        "overlap {deepest} m beyond rapier's {allowed} m"
    );
}

/// A robot driving at 0.1 m/s into the back of a stopped one (set-points 0)
/// pushes it: the stopped one moves forward more than 2 cm in 3 s, only by
/// the contact (it is never commanded), and the pusher is slower than its
/// set-point while it pushes.
#[test]
fn a_robot_pushing_a_stopped_one_moves_it() {
    let env = TwinEnv::default();
    let g = Robot::garcia().geometry;
    let gap = g.axle_to_nose + (g.length - g.axle_to_nose) + 0.01;
    let mut w = world(
        &env,
        &[
            (Pose::new(0.0, 0.0, 0.0), 0.1),
            (Pose::new(gap, 0.0, 0.0), 0.0),
        ],
    );
    let x0 = w.robots.states[1].pose().x;
    for _ in 0..3000 {
        w.step();
    }
    let moved = w.robots.states[1].pose().x - x0;
    assert!(moved > 0.02, "the stopped robot moved {moved} m");
    let v_pusher = w.robots.states[0].velocity()[0];
    assert!(v_pusher < 0.095, "pusher at {v_pusher} m/s");
}

/// Two robots driving at 0.2 m/s into a wall (a rectangle of the arena,
/// its face at x = 0.5 m) stop by contact: each nose ends within rapier's
/// allowed linear error of the face, each robot's speed below 1 cm/s while
/// its wheels are commanded on, and each records one collision.
#[test]
fn robots_against_the_arena_wall_stop_by_contact() {
    let env = TwinEnv {
        arena: Arena {
            obstacles: vec![Obstacle::Rectangle {
                center: [0.6, 0.0],
                size: [0.2, 4.0],
                angle: 0.0,
            }],
        },
        ..TwinEnv::default()
    };
    let g = Robot::garcia().geometry;
    let mut w = world(
        &env,
        &[
            (Pose::new(0.0, -0.5, 0.0), 0.2),
            (Pose::new(-0.2, 0.5, 0.0), 0.2),
        ],
    );
    let allowed = w.robots.models[0].world().params().allowed_linear_error();
    for _ in 0..5000 {
        w.step();
    }
    for (i, (s, m)) in w.robots.states.iter().zip(&w.robots.models).enumerate() {
        let nose = s.pose().x + g.axle_to_nose;
        assert!((nose - 0.5).abs() <= allowed, "robot {i}: nose at {nose} m");
        let v = s.velocity();
        assert!(v[0].hypot(v[1]) < 0.01, "robot {i} at {v:?} m/s");
        assert!(s.wheels().command[0] > 1.0, "robot {i} still commanded");
        assert_eq!(s.dynamic_summary(m).collisions.len(), 1, "robot {i}");
    }
}

/// One row of the generated table: its cells.
fn cells(line: &str) -> Vec<String> {
    line.trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

/// The twin-against-kinematic table of docs/validation.md is current: the
/// kinematic rows exactly, the twin rows within a tolerance (the twin's wheel
/// dynamics may be refined: e within 0.01, settling within 0.5 s, distance
/// within 2 cm); with `GARCIA_TWIN_UPDATE_DOCS=1` the test rewrites it. And
/// the oracle the table shows: on each shipped fleet the twin comes abreast
/// as the kinematic fleet does (final e below 0.05 on both, settling within
/// 1 s of each other), and neither lets two footprints overlap.
#[test]
fn the_twin_against_kinematic_table() {
    use garcia_twin::io::{atomic_file, markdown};
    use garcia_twin::studies::fleet_plants::{
        FLEET_PLANT_TABLE_BEGIN, FLEET_PLANT_TABLE_END, rows, shipped, table,
    };
    let files = shipped(&root()).unwrap();
    assert!(!files.is_empty());
    let got = rows(&files).unwrap();
    for pair in got.chunks(2) {
        let (twin, kin) = (&pair[0].summary, &pair[1].summary);
        assert_eq!(pair[0].plant, PlantKind::Twin);
        assert!(twin.coordination_error_final < 0.05, "{twin:?}");
        assert!(kin.coordination_error_final < 0.05, "{kin:?}");
        let (ts, ks) = (
            twin.fleet_settling_time_s.unwrap(),
            kin.fleet_settling_time_s.unwrap(),
        );
        assert!(
            (ts - ks).abs() < 1.0,
            "settling: twin {ts} s, kinematic {ks} s"
        );
        assert_eq!(twin.footprint_overlap_updates, 0);
        assert_eq!(kin.footprint_overlap_updates, 0);
    }
    let fresh = table(&got);
    let path = root().join("docs/validation.md");
    let text = std::fs::read_to_string(&path).unwrap();
    if std::env::var_os("GARCIA_TWIN_UPDATE_DOCS").is_some() {
        let new = markdown::replace_between(
            &text,
            FLEET_PLANT_TABLE_BEGIN,
            FLEET_PLANT_TABLE_END,
            &fresh,
        )
        .unwrap();
        atomic_file::write(&path, new.as_bytes()).unwrap();
        return;
    }
    let current = markdown::between(&text, FLEET_PLANT_TABLE_BEGIN, FLEET_PLANT_TABLE_END).unwrap();
    let stale = "docs/validation.md: the twin-against-kinematic fleet table is stale; \
                 GARCIA_TWIN_UPDATE_DOCS=1 cargo test --release --test twin_fleet the_twin_against_kinematic_table rewrites it";
    let (doc, new): (Vec<_>, Vec<_>) = (
        current
            .lines()
            .filter(|l| l.starts_with("| "))
            .skip(1)
            .map(cells)
            .collect(),
        fresh
            .lines()
            .filter(|l| l.starts_with("| "))
            .skip(1)
            .map(cells)
            .collect(),
    );
    assert_eq!(doc.len(), new.len(), "{stale}");
    // Columns: scenario, plant, e final, e max, e rms, settling, distance, overlaps.
    let tolerance = [0.0, 0.0, 0.01, 0.05, 0.01, 0.5, 0.02, 0.0];
    for (d, n) in doc.iter().zip(&new) {
        assert_eq!(d[..2], n[..2], "{stale}");
        if n[1] == "kinematic" {
            assert_eq!(d, n, "{stale}");
            continue;
        }
        for k in 2..n.len() {
            let (a, b) = (d[k].parse::<f64>(), n[k].parse::<f64>());
            match (a, b) {
                (Ok(a), Ok(b)) => assert!((a - b).abs() <= tolerance[k], "{stale}: {d:?} vs {n:?}"),
                _ => assert_eq!(d[k], n[k], "{stale}"),
            }
        }
    }
}
