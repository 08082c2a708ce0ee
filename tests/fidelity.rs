//! `fidelity mrclam`: the real-robot study on synthetic MRCLAM data. Five
//! robots in the dataset's layout, each a unicycle integrated in closed form
//! (arcs of radius v/ω) whose real speed is 0.93 × the commanded one and whose
//! turn rate is 1.02 × (the MRCLAM Creates move about 7 % slower than
//! commanded), with ±0.5 mm of Vicon noise. The oracle is the generator's own
//! scales: dead reckoning must recover them, and the calibrated twin must
//! predict the held-out robots better than the nominal one.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::mrclam::{HEAD, stamp, wrapped};
use common::{arc, bin, fails_with, root, scratch};
use garcia_twin::io::run_log::mrclam;
use garcia_twin::studies::calibrate;
use garcia_twin::studies::fidelity::{
    self, Options, Predictor, Study, Training, fidelity_mrclam, report,
};
use garcia_twin::studies::replay::{self, ReplaySpec};

/// The generator's real-over-commanded speed and turn rate.
const SPEED: f64 = 0.93;
const TURN: f64 = 1.02;
/// Seconds of each synthetic robot's log.
const SECONDS: i64 = 40;

/// The command in force at `ms`: a new one every 2 s, MRCLAM's ranges.
fn command_at(ms: i64, seed: i64) -> [f64; 2] {
    common::mrclam::command_at(ms, seed, [0.086, 0.05, 0.02, 0.086, 0.07])
}

/// Uniform noise in ±`amp` from a 64-bit LCG (Knuth's MMIX constants).
fn noise(state: &mut u64, amp: f64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    amp * (2.0 * ((*state >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
}

/// Robot `robot`'s two files in `dir`: ground truth every 16 ms, commands
/// every 10 ms from 1 s on; the robot moves at `scales` × the commands.
fn write_robot(dir: &Path, robot: u32, scales: [f64; 2]) {
    let mut gt = format!("{HEAD}# Time [s]    x [m]    y [m]    orientation [rad] \n");
    let mut od =
        format!("{HEAD}# Time [s]    forward velocity [m/s]    angular velocity[rad/s] \n");
    let seed = robot as i64;
    let mut p = [0.5 * robot as f64, -1.0, 0.3 * robot as f64];
    let mut rng = 0x9e37_79b9_u64 + robot as u64;
    for ms in 0..=SECONDS * 1000 {
        if ms % 16 == 0 {
            let (x, y) = (p[0] + noise(&mut rng, 5e-4), p[1] + noise(&mut rng, 5e-4));
            let psi = wrapped(p[2] + noise(&mut rng, 2e-3));
            writeln!(gt, "{} \t {x:.8} \t {y:.8} \t {psi:.8} ", stamp(ms)).unwrap();
        }
        if ms >= 1000 && ms % 10 == 0 {
            let [v, w] = command_at(ms, seed);
            writeln!(od, "{} \t  {v:.3} \t {w:.3} ", stamp(ms)).unwrap();
        }
        let c = if ms >= 1000 {
            command_at(ms, seed)
        } else {
            [0.0, 0.0]
        };
        p = arc(p, [scales[0] * c[0], scales[1] * c[1]], 1e-3);
    }
    let [g, o] = mrclam::stream_files(dir, robot);
    std::fs::write(g, gt).unwrap();
    std::fs::write(o, od).unwrap();
}

/// A dataset of five robots; `odd` (robot, scales) moves differently.
fn dataset(name: &str, odd: Option<(u32, [f64; 2])>) -> PathBuf {
    let dir = scratch(name).join("MRCLAM_Dataset6");
    std::fs::create_dir_all(&dir).unwrap();
    for r in 1..=5 {
        let s = match odd {
            Some((o, s)) if o == r => s,
            _ => [SPEED, TURN],
        };
        write_robot(&dir, r, s);
    }
    dir
}

fn create() -> ReplaySpec {
    let sc = replay::default_scenario(&root().join("assets/create.toml")).unwrap();
    ReplaySpec::from_scenario(&sc)
}

/// Small fits: 8 s of each robot, few iterations, horizons 1, 3 and 6 s.
fn options(robots: &[u32]) -> Options {
    Options {
        robots: robots.to_vec(),
        horizons: vec![1.0, 3.0, 6.0],
        fit_seconds: 8.0,
        calibration: calibrate::Options {
            max_iters: 6,
            gauss_newton_iters: 3,
            consider_asset: false,
            ..calibrate::Options::default()
        },
        overlay_robot: None,
        ..Options::default()
    }
}

fn run(dir: &Path, o: &Options) -> Study {
    fidelity_mrclam(dir, &create(), o, &mut |_| {})
        .unwrap()
        .study
}

/// The report without its wall times (which differ from run to run).
fn timeless(s: &Study) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("wall_time_s");
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v = serde_json::to_value(s).unwrap();
    strip(&mut v);
    v
}

fn rms(rows: &[fidelity::Row], p: Predictor, t: Training, h: f64) -> f64 {
    report::find(rows, p, t, h).unwrap().rms_position_m.unwrap()
}

#[test]
fn the_study_recovers_the_scales_and_the_calibrated_twin_beats_the_nominal_one() {
    let dir = dataset("fidelity-main", None);
    let s = run(&dir, &options(&[1, 2, 3, 4, 5]));
    assert_eq!(s.robots.len(), 5);
    for r in &s.robots {
        for f in &r.fits {
            let d = f.dead_reckoning;
            assert!(
                (d.speed - SPEED).abs() < 0.005 && (d.turn - TURN).abs() < 0.005,
                "{d:?}"
            );
            // Leave-one-out: the held-out robot is never among the training robots.
            match f.training {
                Training::OtherRobots => {
                    assert!(!f.robots.contains(&r.robot) && f.robots.len() == 4)
                }
                _ => assert_eq!(f.robots, vec![r.robot]),
            }
        }
        // Vicon's ±0.5 mm uniform noise: σ = 0.29 mm per axis, 0.41 mm in 2D.
        let floor = r.noise_floor_m.unwrap();
        assert!((floor - 0.41e-3).abs() < 0.05e-3, "{floor}");
        // Nominal, the 7 % speed error grows with the horizon; with the true
        // scales dead reckoning stays at the anchors' sub-millimetre errors.
        for p in [
            Predictor::Twin,
            Predictor::Kinematic,
            Predictor::DeadReckoning,
        ] {
            let e: Vec<f64> = s
                .horizons_s
                .iter()
                .map(|&h| rms(&r.rows, p, Training::Nominal, h))
                .collect();
            assert!(e[0] < e[1] && e[1] < e[2], "robot {} {p:?}: {e:?}", r.robot);
            assert!(e[2] > 2.0 * e[0], "robot {} {p:?}: {e:?}", r.robot);
        }
        let dr = rms(
            &r.rows,
            Predictor::DeadReckoning,
            Training::OtherRobots,
            6.0,
        );
        assert!(dr < 1e-3, "robot {}: {dr}", r.robot);
        for &h in &s.horizons_s {
            let nominal = rms(&r.rows, Predictor::Twin, Training::Nominal, h);
            let held_out = rms(&r.rows, Predictor::Twin, Training::OtherRobots, h);
            assert!(
                held_out < 0.8 * nominal,
                "robot {} at {h} s: {held_out} vs {nominal}",
                r.robot
            );
        }
    }
    // Dead reckoning with the true scales is the generator: at 6 s it is
    // within a few anchor errors (mm), far below the nominal plants' 7 % of the path.
    let dr = rms(
        &s.pooled,
        Predictor::DeadReckoning,
        Training::OtherRobots,
        6.0,
    );
    let nominal = rms(&s.pooled, Predictor::Kinematic, Training::Nominal, 6.0);
    assert!(dr < 0.2 * nominal, "{dr} {nominal}");
    let v = s.verdict.as_ref().unwrap();
    assert_eq!(v.horizon_s, 6.0);
    assert!(v.ratio_to_nominal < 0.8, "{v:?}");
    // The table: a header, then ten rows per robot and for all robots pooled.
    let md = report::markdown(&s);
    assert!(md.starts_with(&report::table_header(&s.horizons_s)));
    assert_eq!(md.lines().count(), 2 + 6 * 10);
    let svg = fidelity::plot::svg(&s, "test").unwrap();
    assert!(svg.contains(report::NOISE_FLOOR) && svg.contains("twin, calibrated (other robots)"));
}

#[test]
fn leave_one_out_never_trains_on_the_held_out_robot() {
    // Robot 3 alone moves at other scales: its own fits change, and so does every
    // leave-one-out fit that includes it, but not the one that leaves it out.
    let robots = [1, 2, 3];
    let clean = run(&dataset("fidelity-clean", None), &options(&robots));
    let odd = run(
        &dataset("fidelity-odd", Some((3, [0.8, 1.1]))),
        &options(&robots),
    );
    let loo = |s: &Study, r: usize| serde_json::to_value(&s.robots[r].fits[1].parameters).unwrap();
    let scales = |s: &Study, r: usize| s.robots[r].fits[1].dead_reckoning;
    assert_eq!(loo(&clean, 2), loo(&odd, 2));
    assert_eq!(scales(&clean, 2), scales(&odd, 2));
    assert_ne!(loo(&clean, 0), loo(&odd, 0));
    assert_ne!(scales(&clean, 0), scales(&odd, 0));
    // Robots 1 and 2 are untouched: their own-half fits are the same.
    for r in 0..2 {
        assert_eq!(
            clean.robots[r].fits[0].dead_reckoning,
            odd.robots[r].fits[0].dead_reckoning
        );
    }
    let d = odd.robots[2].fits[0].dead_reckoning;
    assert!(
        (d.speed - 0.8).abs() < 0.01 && (d.turn - 1.1).abs() < 0.01,
        "{d:?}"
    );
}

#[test]
fn the_study_is_the_same_on_one_and_two_threads() {
    let dir = dataset("fidelity-threads", None);
    let o = options(&[1, 2]);
    let on = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        pool.install(|| timeless(&run(&dir, &o)))
    };
    let one = on(1);
    assert_eq!(one, on(2));
}

fn study_error(dir: &Path, o: &Options) -> String {
    match fidelity_mrclam(dir, &create(), o, &mut |_| {}) {
        Ok(_) => panic!("the study ran"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn bad_input_is_an_error_that_names_the_thing() {
    let dir = dataset("fidelity-bad", None);
    let o = options(&[1, 2, 3, 4, 5]);
    for f in [0.0, f64::NAN, -3.0, 1e308] {
        let e = study_error(
            &dir,
            &Options {
                fit_seconds: f,
                ..o.clone()
            },
        );
        assert!(e.contains("fit seconds"), "{e}");
    }
    let e = study_error(
        &dir,
        &Options {
            horizons: vec![1.0, 25.0],
            ..o.clone()
        },
    );
    assert!(
        e.contains("25 s is longer than robot 1's held-out half"),
        "{e}"
    );
    let e = study_error(
        &dir,
        &Options {
            robots: vec![3],
            ..o.clone()
        },
    );
    assert!(e.contains("at least two robots"), "{e}");
    std::fs::remove_file(mrclam::stream_files(&dir, 4)[1].clone()).unwrap();
    let e = study_error(&dir, &o);
    assert!(e.contains("Robot4_Odometry.dat"), "{e}");
    // The command line names its flags.
    let d = dir.to_str().unwrap();
    for v in ["0", "NaN"] {
        fails_with(
            bin().args(["fidelity", "mrclam", d, "--fit-seconds", v]),
            "--fit-seconds",
        );
    }
    fails_with(
        bin().args(["fidelity", "mrclam", d, "--robots", "1,7"]),
        "--robots",
    );
}

/// docs/validation.md's table is the writer's: its header is the one
/// `report::table_header` writes for the default horizons, and every row
/// names a predictor the writer has.
#[test]
fn the_docs_table_has_the_writers_columns() {
    let text = std::fs::read_to_string(root().join("docs/validation.md")).unwrap();
    let table =
        garcia_twin::io::markdown::between(&text, report::TABLE_BEGIN, report::TABLE_END).unwrap();
    let header = report::table_header(&replay::DEFAULT_HORIZONS);
    assert!(table.starts_with(header.trim_end()), "{table}");
    let mut labels = vec![report::NOISE_FLOOR];
    for p in [
        Predictor::Twin,
        Predictor::Kinematic,
        Predictor::DeadReckoning,
    ] {
        for t in [
            Training::Nominal,
            Training::OwnFirstHalf,
            Training::OtherRobots,
        ] {
            labels.push(report::label(p, t));
        }
    }
    let rows: Vec<&str> = table.lines().skip(2).collect();
    assert_eq!(rows.len(), 6 * 10, "{table}");
    for row in rows {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert!(labels.contains(&cells[2]), "{row}");
        assert_eq!(
            cells.len(),
            header.lines().next().unwrap().split('|').count(),
            "{row}"
        );
    }
}

#[test]
fn the_command_writes_the_report_the_figure_the_overlay_and_the_table() {
    let dir = dataset("fidelity-cli", None);
    let out = scratch("fidelity-cli-out");
    let md = out.join("validation.md");
    std::fs::create_dir_all(&out).unwrap();
    let doc = format!(
        "# V\n\n{}\nold\n{}\n\nrest\n",
        report::TABLE_BEGIN,
        report::TABLE_END
    );
    std::fs::write(&md, doc).unwrap();
    let args = [
        "fidelity",
        "mrclam",
        dir.to_str().unwrap(),
        "--robots",
        "1,2",
        "--horizons",
        "1,3",
        "--fit-seconds",
        "8",
        "--max-iters",
        "2",
        "--gauss-newton-iters",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--readme",
        md.to_str().unwrap(),
    ];
    let text = common::stdout_of(bin().args(args));
    assert!(text.contains("held-out robots at 3 s"), "{text}");
    let v = common::read_json(&out.join("report.json"));
    assert_eq!(v["robots"].as_array().unwrap().len(), 2);
    assert_eq!(v["horizons_s"], serde_json::json!([1.0, 3.0]));
    // The overlay defaults to the last robot studied.
    assert!(out.join("robot2-overlay.rrd").is_file());
    let svg = std::fs::read_to_string(out.join("error_vs_horizon.svg")).unwrap();
    assert!(svg.contains(report::NOISE_FLOOR));
    let doc = std::fs::read_to_string(&md).unwrap();
    let table =
        garcia_twin::io::markdown::between(&doc, report::TABLE_BEGIN, report::TABLE_END).unwrap();
    assert!(
        table.starts_with(report::table_header(&[1.0, 3.0]).trim_end()),
        "{doc}"
    );
    assert!(!doc.contains("old") && doc.ends_with("rest\n"), "{doc}");
    assert_eq!(table.lines().count(), 2 + 3 * 10);
}
