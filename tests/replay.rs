//! Logs in (CSV, ROS 2 bags), `run --log`, `[commands]` and `replay`.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use garcia_twin::log::{Log, LogSpec};
use garcia_twin::replay::{self, ReplayModel};
use garcia_twin::scenario::Scenario;

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures").join(name)
}

fn spec(pose: Option<&str>, cmd: Option<&str>) -> LogSpec {
    LogSpec {
        pose_topic: pose.map(str::to_owned),
        command_topic: cmd.map(str::to_owned),
        ..LogSpec::default()
    }
}

/// The series of a bag against the CSV that `make_bags.py` wrote from the same data.
fn assert_same_series(bag: &Log, csv: &Log) {
    assert_eq!(bag.poses.len(), csv.poses.len());
    for (a, b) in bag.poses.iter().zip(&csv.poses) {
        assert!((a.t - b.t).abs() < 1e-12, "t {} vs {}", a.t, b.t);
        assert_eq!((a.value.x, a.value.y), (b.value.x, b.value.y));
        assert!((a.value.psi - b.value.psi).abs() < 1e-12);
    }
    let pairs = |l: &Log| l.wheels.clone().or(l.twist.clone()).unwrap();
    let (ca, cb) = (pairs(bag), pairs(csv));
    assert_eq!(ca.len(), cb.len());
    assert_eq!(bag.wheels.is_some(), csv.wheels.is_some());
    for (a, b) in ca.iter().zip(&cb) {
        assert!((a.t - b.t).abs() < 1e-12);
        assert_eq!(a.value, b.value);
    }
}

#[test]
fn mcap_reader_gives_the_csv_series_of_the_same_data() {
    // PoseStamped stamped 3 ms before it was received, Twist without a header.
    let bag = Log::read(&fixture("mocap_twist"), &spec(Some("/mocap"), None)).unwrap();
    let csv = Log::read(&fixture("mocap_twist.csv"), &LogSpec::default()).unwrap();
    assert_same_series(&bag, &csv);
    // The .mcap file itself reads the same as its bag directory.
    let file = Log::read(
        &fixture("mocap_twist/mocap_twist.mcap"),
        &spec(Some("/mocap"), Some("/cmd_vel")),
    )
    .unwrap();
    assert_eq!(file.poses, bag.poses);
    // Odometry and Float64MultiArray wheel set-points, topics found alone.
    let bag = Log::read(&fixture("odom_wheels"), &LogSpec::default()).unwrap();
    let csv = Log::read(&fixture("odom_wheels.csv"), &LogSpec::default()).unwrap();
    assert_same_series(&bag, &csv);
}

#[test]
fn header_stamps_are_used_over_receive_times() {
    let stamped = Log::read(&fixture("mocap_twist"), &spec(Some("/mocap"), None)).unwrap();
    let received = Log::read(
        &fixture("mocap_twist"),
        &LogSpec {
            receive_time: true,
            ..spec(Some("/mocap"), None)
        },
    )
    .unwrap();
    // Relative to the first pose, receive times shift the commands by the 3 ms delay.
    let c = |l: &Log| l.twist.as_ref().unwrap()[10].t;
    assert!((c(&stamped) - c(&received) - 0.003).abs() < 1e-9);
}

#[test]
fn every_bad_bag_gives_its_error() {
    let cases: [(&str, LogSpec, &str, &str); 8] = [
        (
            "mocap_twist",
            spec(None, None),
            "<bag>",
            "several topics of poses: /mocap, /odom",
        ),
        (
            "mocap_twist",
            spec(Some("/nope"), None),
            "topic /nope",
            "no such topic",
        ),
        (
            "mocap_twist",
            spec(Some("/chatter"), None),
            "topic /chatter",
            "has type std_msgs/msg/String, but poses must be",
        ),
        (
            "mocap_twist",
            spec(Some("/mocap"), Some("/mocap")),
            "topic /mocap",
            "but commands must be",
        ),
        (
            "bad_nan",
            spec(None, None),
            "message 6 on /mocap",
            "x is not a finite number",
        ),
        (
            "bad_backwards",
            spec(None, None),
            "message 8 on /mocap",
            "time must increase",
        ),
        (
            "bad_gap",
            spec(None, None),
            "message 11 on /mocap",
            "gap of 3.050 s",
        ),
        (
            "nonexistent_dir_or_file",
            spec(None, None),
            "<file>",
            "cannot read",
        ),
    ];
    for (name, spec, at, reason) in cases {
        let e = Log::read(&fixture(name), &spec).unwrap_err();
        assert_eq!(e.at, at, "{name}: {e}");
        assert!(e.reason.contains(reason), "{name}: {e}");
        assert!(e.to_string().contains(name), "names the file: {e}");
    }
    // Not an MCAP file at all.
    let dir = scratch("bad-bag");
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not a bag").unwrap();
    let e = Log::read(&junk, &LogSpec::default()).unwrap_err();
    assert!(e.reason.contains("MCAP"), "{e}");
    // A bag directory without its .mcap.
    let empty = dir.join("empty_bag");
    std::fs::create_dir_all(&empty).unwrap();
    let e = Log::read(&empty, &LogSpec::default()).unwrap_err();
    assert!(e.reason.contains("no .mcap file"), "{e}");
}

#[test]
fn bad_csv_logs_fail_on_the_command_line_with_file_line_and_reason() {
    let dir = scratch("bad-csv-cli");
    let cases = [
        ("t,x,y,psi,v\n0,0,0,0,0\n", "line 1", "come together"),
        (
            "t,x,y,psi,v,omega\n0,0,0,0,0,0\n0.1,0,0,0,nan,0\n",
            "line 3",
            "NaN",
        ),
        (
            "t,x,y,psi,v,omega\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n0.1,0,0,0,0,0\n",
            "line 4",
            "time must increase",
        ),
        (
            "t,x,y,psi,v,omega\n0,0,0,0,0,0\n0.1,0,0,0,0,0\n3.0,0,0,0,0,0\n",
            "line 4",
            "gap",
        ),
        ("t,x,y,psi\n0,0,0,0\n", "line 1", "missing commands"),
    ];
    for (i, (text, at, reason)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{i}.csv"));
        std::fs::write(&f, text).unwrap();
        for cmd in ["replay", "calibrate"] {
            let mut c = bin();
            c.arg(cmd).arg(&f);
            if cmd == "calibrate" {
                c.args(["--fit", "wheel_separation", "--out"]);
                c.arg(dir.join("never.toml"));
            } else {
                c.arg("--no-record");
            }
            let c = c.output().unwrap();
            assert_eq!(c.status.code(), Some(1), "{cmd} {text:?}");
            let err = String::from_utf8_lossy(&c.stderr);
            assert!(
                err.contains(&format!("bad{i}.csv: {at}: ")) && err.contains(reason),
                "{cmd} {text:?}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
    assert!(!dir.join("never.toml").exists());
}

/// A scenario of scenarios/calibration/ with its asset path made absolute and
/// text edits applied, loaded from a scratch directory.
pub fn calibration_scenario(name: &str, edits: &[(&str, &str)]) -> (Scenario, PathBuf) {
    let mut text = shipped_text(&format!("scenarios/calibration/{name}.toml"));
    for (a, b) in edits {
        assert!(text.contains(a), "{a}");
        text = text.replacen(a, b, 1);
    }
    let file = scratch(&format!("cal-{name}")).join(format!("{name}.toml"));
    std::fs::write(&file, &text).unwrap();
    (Scenario::load(&file).unwrap(), file)
}

fn run_log(scenario: &Path, log: &Path) {
    output_ok(
        bin()
            .args(["run", "--no-record", "--log"])
            .arg(log)
            .arg(scenario),
    );
}

#[test]
fn round_trip_run_log_then_replay_is_at_round_off() {
    // The twin without noise, its log replayed on the same asset and world.
    for name in ["steps", "umbmark_cw"] {
        let (sc, file) = calibration_scenario(name, &[]);
        let log_path = file.with_extension("csv");
        run_log(&file, &log_path);
        let log = Log::read(&log_path, &sc.log).unwrap();
        // run --log writes that the run starts at rest, the header of the CSV
        // log format and one row per command.
        let text = std::fs::read_to_string(&log_path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), "# start = rest");
        assert_eq!(lines.next().unwrap(), garcia_twin::log::csv::HEADER);
        assert_eq!(log.start, garcia_twin::log::LogStart::Rest);
        assert!((log.duration() - sc.duration).abs() < 0.01);
        let (rep, track) = replay::replay(&ReplayModel::from_scenario(&sc), &log, &[1.0]).unwrap();
        assert!(
            rep.twin.max_position_m < 1e-12 && rep.twin.max_heading_rad < 1e-12,
            "{name}: {rep:?}"
        );
        // The robot moved, and the kinematic plant (no dynamics) does not match it.
        let moved = track
            .measured
            .iter()
            .map(|p| p.x.hypot(p.y))
            .fold(0.0, f64::max);
        assert!(moved > 0.3, "{name}: moved {moved}");
        assert!(rep.kinematic.max_position_m > 1e-4, "{name}: {rep:?}");
    }
}

#[test]
fn round_trip_of_a_closed_loop_run_that_accelerates_at_once_is_at_round_off() {
    // The paper's run: the law commands full speed at t = 0, so a fit to the
    // first poses sees a robot already moving; the log's `# start = rest` says
    // it was not, and the replay starts the twin as the run did.
    let dir = scratch("closed-loop-round-trip");
    let log_path = dir.join("paper.csv");
    output_ok(
        bin()
            .args(["run", "--no-record", "--duration", "8", "--log"])
            .arg(&log_path)
            .arg(root().join("scenarios/paper_table1.toml")),
    );
    let sc = Scenario::load(&root().join("scenarios/paper_table1.toml")).unwrap();
    let model = ReplayModel::from_scenario(&sc);
    let log = Log::read(&log_path, &sc.log).unwrap();
    let (rep, _) = replay::replay(&model, &log, &[1.0]).unwrap();
    assert!(
        rep.twin.max_position_m < 1e-9 && rep.twin.max_heading_rad < 1e-9,
        "{rep:?}"
    );
    // Told otherwise, the replay starts at the fitted speeds and is off by millimetres.
    let moving = Log::read(
        &log_path,
        &LogSpec {
            start: Some(garcia_twin::log::LogStart::Moving),
            ..sc.log.clone()
        },
    )
    .unwrap();
    let (off, _) = replay::replay(&model, &moving, &[]).unwrap();
    assert!(off.twin.max_position_m > 1e-4, "{off:?}");
    // Restarts inside the log (the 1 s windows) burn in on the logged commands
    // and are re-anchored: tens of micrometres on the twin's own log (1.3 mm
    // RMS restarted cold; what is left is the phase of the speed loop's
    // ±1-tick limit cycle, which a restart cannot know).
    let h = &rep.twin.horizons[0];
    assert_eq!(h.windows, 8);
    assert!(h.max_position_m.unwrap() < 1e-4, "{h:?}");
}

#[test]
fn replay_cli_writes_json_csv_and_a_recording_with_three_tracks() {
    let (_, file) = calibration_scenario("umbmark_ccw", &[("duration = 34.483", "duration = 8.0")]);
    let dir = file.parent().unwrap().to_path_buf();
    let log = dir.join("square.csv");
    run_log(&file, &log);
    let rrd = dir.join("square.rrd");
    let csv = dir.join("track.csv");
    let v = json_of(
        bin()
            .arg("replay")
            .arg(&log)
            .arg("--scenario")
            .arg(&file)
            .args(["--json", "--horizons", "1,5,10", "--out"])
            .arg(&rrd)
            .arg("--csv")
            .arg(&csv),
    );
    assert!(v["twin"]["rms_position_m"].as_f64().unwrap() < 1e-12, "{v}");
    let h = &v["twin"]["horizons"];
    assert_eq!(h[0]["horizon_s"], 1.0);
    assert_eq!(h[0]["windows"], 8);
    assert_eq!(h[1]["windows"], 1);
    // A 10 s horizon does not fit in 8 s.
    assert_eq!(h[2]["windows"], 0);
    assert!(h[2]["rms_position_m"].is_null());
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("t,x,y,psi,twin_x"));
    assert_eq!(
        text.lines().count(),
        1 + v["poses"].as_u64().unwrap() as usize
    );
    let rec = garcia_twin::record::read_back(&rrd).unwrap();
    assert!(rec.has_footer && rec.has_blueprint);
    // Written under a temporary name and renamed: nothing else is left beside it.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    for e in [
        "world/measured/pose",
        "world/twin/pose",
        "world/kinematic/pose",
        "plots/position_error/twin",
        "plots/heading_error/kinematic",
    ] {
        assert_eq!(rec.rows_of(e), v["poses"].as_u64().unwrap() as usize, "{e}");
    }
}

#[test]
fn commands_tables_are_validated_like_the_rest() {
    let base = shipped_text("scenarios/calibration/steps.toml");
    let cases = [
        (
            "[commands]\nrate_hz = 120.0",
            "[commands]\nrate_hz = 5000.0",
            "commands.rate_hz",
            "above the physics rate",
        ),
        (
            "wheels = [",
            "twist = [[0.0, 0.0, 0.0]]\nwheels = [",
            "commands",
            "not both",
        ),
        (
            "  [0.0, 0.0, 0.0],\n  [0.5, 0.0, 0.0],",
            "  [1.0, 0.0, 0.0],\n  [0.5, 0.0, 0.0],",
            "commands.wheels[1]",
            "must not decrease",
        ),
        (
            "tags = [\"calibration\"]",
            "tags = [\"calibration\"]\n[controller]\nspeed = 0.1\n[controller.gains]\ngamma = 1.0\nk1 = 1.0\nk2 = 1.0\nk3 = 1.0",
            "controller",
            "has no controller",
        ),
    ];
    for (a, b, key, reason) in cases {
        assert!(base.contains(a), "{a}");
        let e = load_text("cmds", &base.replacen(a, b, 1)).unwrap_err();
        assert_eq!(e.key, key, "{e}");
        assert!(e.reason.contains(reason), "{e}");
    }
    // A closed-loop scenario still needs its path and controller.
    let e = load_text(
        "nopath",
        &paper_text().replace("[path]\nkind = \"figure_eight\"\na = 1.0\nb = 2.0\n", ""),
    )
    .unwrap_err();
    assert_eq!(e.key, "path", "{e}");
}

/// SIGTERM while `replay` writes its recording: neither the recording nor
/// the CSV nor a temporary is left, stderr says so and the exit status is
/// 130. (Before, `replay` did not catch the signal: killed, status "signal
/// 15", its temporary left beside the final name.)
#[test]
fn sigterm_while_replay_writes_leaves_no_file() {
    let dir = scratch("replay-sigterm");
    let log = dir.join("long.csv");
    output_ok(
        bin()
            .args(["run", "--no-record", "--duration", "300", "--log"])
            .arg(&log),
    );
    let out = dir.join("out");
    let (status, err) = signal_when(
        bin()
            .arg("replay")
            .arg(&log)
            .arg("--out")
            .arg(out.join("long.rrd"))
            .arg("--csv")
            .arg(out.join("track.csv")),
        "TERM",
        |_| !temporaries(&out).is_empty(),
    );
    let err = err.join("\n");
    assert_eq!(status.code(), Some(130), "{status:?}: {err}");
    assert!(
        err.contains("interrupted: no recording or CSV written"),
        "{err}"
    );
    assert_eq!(file_names(&out), Vec::<String>::new(), "{err}");
}
