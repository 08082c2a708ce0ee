//! `run --bag`: a scenario run written as a ROS 2 bag in MCAP, read back by
//! garcia-twin's own bag reader and by `replay`.

mod common;

use common::*;
use garcia_twin::io::run_log::{Log, LogSpec};

fn spec(pose: &str) -> LogSpec {
    LogSpec {
        pose_topic: Some(pose.to_owned()),
        command_topic: Some("/cmd_vel".to_owned()),
        ..LogSpec::default()
    }
}

/// The bag's measured poses and commands are the CSV log's of the same run
/// (`run --log`: a second, text, path to the same numbers), and its ground
/// truth and odometry topics read as poses too.
#[test]
fn run_bag_holds_the_run_logs_series() {
    let dir = scratch("run-bag");
    let (bag, csv) = (dir.join("run.mcap"), dir.join("run.csv"));
    output_ok(
        bin()
            .args(["run", "--no-record", "--duration", "10", "--bag"])
            .arg(&bag)
            .arg("--log")
            .arg(&csv),
    );
    assert_eq!(temporaries(&dir), Vec::<String>::new());
    let b = Log::read(&bag, &spec("/mocap/pose")).unwrap();
    let c = Log::read(&csv, &LogSpec::default()).unwrap();
    assert_eq!(b.poses.len(), c.poses.len());
    assert_eq!(b.poses.len(), 1201, "10 s at 120 Hz, both ends");
    for (x, y) in b.poses.iter().zip(&c.poses) {
        assert!((x.t - y.t).abs() < 1e-9, "{} vs {}", x.t, y.t);
        assert_eq!((x.value.x, x.value.y), (y.value.x, y.value.y));
        // The bag holds a quaternion: its yaw comes back within rounding.
        assert!((x.value.psi - y.value.psi).abs() < 1e-12);
    }
    let (bt, ct) = (b.twist.unwrap(), c.twist.unwrap());
    assert_eq!(bt.len(), ct.len());
    for (x, y) in bt.iter().zip(&ct) {
        assert!((x.t - y.t).abs() < 1e-9);
        assert_eq!(x.value, y.value);
    }
    // Ground truth and encoder odometry: the robot moved (the path starts
    // 0.5 m off), and odom starts at its own origin (REP 105).
    let gt = Log::read(&bag, &spec("/ground_truth/pose")).unwrap();
    let od = Log::read(&bag, &spec("/odom")).unwrap();
    let p0 = od.poses[0].value;
    assert_eq!((p0.x, p0.y, p0.psi), (0.0, 0.0, 0.0));
    let (g, o) = (
        gt.poses.last().unwrap().value,
        od.poses.last().unwrap().value,
    );
    let moved = |p: garcia_twin::model::geometry::Pose| p.x.hypot(p.y);
    assert!(
        moved(o) > 1.0 && (moved(g) - moved(o)).abs() < 2.5,
        "{g:?} {o:?}"
    );
}

/// `replay` of the twin's own bag, with no flag but the pose topic: the bag
/// says the run started at rest (its metadata record, as `run --log`'s
/// `# start = rest`), so the whole log replays to within a micrometre, and
/// 1 s windows within 0.1 mm rms; and `replay` of the CSV log of the same
/// run gives the same windows.
#[test]
fn replay_of_the_twins_own_bag_is_exact() {
    let dir = scratch("run-bag-replay");
    let (bag, csv) = (dir.join("run.mcap"), dir.join("run.csv"));
    output_ok(
        bin()
            .args(["run", "--no-record", "--duration", "20", "--bag"])
            .arg(&bag)
            .arg("--log")
            .arg(&csv),
    );
    let replay = |log: &std::path::Path, extra: &[&str]| {
        json_of(bin().arg("replay").arg(log).args(extra).args([
            "--no-record",
            "--json",
            "--horizons",
            "1,5",
        ]))
    };
    let start = Log::read(&bag, &spec("/mocap/pose")).unwrap().start;
    assert_eq!(start, garcia_twin::io::run_log::LogStart::Rest);
    let v = replay(&bag, &["--pose-topic", "/mocap/pose"]);
    let twin = &v["twin"];
    let max = twin["max_position_m"].as_f64().unwrap();
    assert!(max < 1e-6, "whole-log max position error {max} m: {v}");
    let h = twin["horizons"][0]["rms_position_m"].as_f64().unwrap();
    assert!(h < 1e-4, "1 s windows: rms {h} m");
    let c = replay(&csv, &[]);
    for i in 0..2 {
        let (b, c) = (&v["twin"]["horizons"][i], &c["twin"]["horizons"][i]);
        assert_eq!(b["windows"], c["windows"]);
        for k in ["rms_position_m", "max_position_m", "rms_heading_rad"] {
            let (x, y) = (b[k].as_f64().unwrap(), c[k].as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 + 1e-6 * y.abs(),
                "{k} at horizon {i}: bag {x}, CSV {y}"
            );
        }
    }
}

/// Every pose message of a bag: (topic, log time, header stamp \[ns\], [x, y, ψ]).
fn read_bag_messages(path: &std::path::Path) -> Vec<(String, u64, i64, [f64; 3])> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic.ends_with("/pose"))
        .map(|m| {
            let p = garcia_twin::io::run_log::cdr::pose_stamped(&m.data).unwrap();
            let q = [p.pose.x, p.pose.y, p.pose.psi];
            (m.channel.topic.clone(), m.log_time, p.stamp_ns, q)
        })
        .collect()
}

/// A sensor 25 ms late (3 periods of the 120 Hz sensor and controller):
/// each `/mocap/pose` is logged when the controller used it and stamped
/// when it was taken, 25 ms earlier, and it is the true pose of that
/// instant (the sensor is noise-free: the oracle is `/ground_truth/pose`,
/// logged at every update). `replay` of the bag (its stamps at the sample
/// instants, no latency to add) and of the CSV log (rows at the updates,
/// with the scenario's latency) give the same windows.
#[test]
fn run_bag_stamps_mocap_at_capture() {
    let dir = scratch("run-bag-latency");
    let text = paper_text().replace(
        "[sensor]\nrate_hz = 120.0",
        "[sensor]\nrate_hz = 120.0\nlatency = 0.025",
    );
    assert!(text.contains("latency = 0.025"));
    let sc = dir.join("late.toml");
    std::fs::write(&sc, text).unwrap();
    let (bag, csv) = (dir.join("late.mcap"), dir.join("late.csv"));
    output_ok(
        bin()
            .arg("run")
            .arg(&sc)
            .args(["--no-record", "--duration", "10", "--bag"])
            .arg(&bag)
            .arg("--log")
            .arg(&csv),
    );
    let msgs = read_bag_messages(&bag);
    let truth: std::collections::BTreeMap<i64, [f64; 3]> = msgs
        .iter()
        .filter(|m| m.0 == "/ground_truth/pose")
        .map(|m| (m.2, m.3))
        .collect();
    let mocap: Vec<_> = msgs.iter().filter(|m| m.0 == "/mocap/pose").collect();
    // The first 25 ms report the rest pose of t = 0 once: 1201 updates, 3 fewer measurements.
    assert_eq!((truth.len(), mocap.len()), (1201, 1198));
    for (_, log_ns, stamp_ns, pose) in mocap.iter().skip(1) {
        assert_eq!(
            *log_ns as i64 - stamp_ns,
            25_000_000,
            "log {log_ns}, stamp {stamp_ns}"
        );
        let t = truth[stamp_ns];
        assert!(
            (0..3).all(|i| (pose[i] - t[i]).abs() < 1e-12),
            "{pose:?} vs truth {t:?}"
        );
    }
    let replay = |log: &std::path::Path, extra: &[&str]| {
        json_of(bin().arg("replay").arg(log).args(extra).args([
            "--no-record",
            "--json",
            "--horizons",
            "1",
        ]))
    };
    let b = replay(&bag, &["--pose-topic", "/mocap/pose"]);
    let sc_s = sc.display().to_string();
    let c = replay(&csv, &["--scenario", &sc_s]);
    let (hb, hc) = (&b["twin"]["horizons"][0], &c["twin"]["horizons"][0]);
    let (x, y) = (
        hb["rms_position_m"].as_f64().unwrap(),
        hc["rms_position_m"].as_f64().unwrap(),
    );
    // Both far below the 1 s windows of the kinematic plant (5 mm). They are
    // not the same windows (the bag's log is 25 ms shorter: 9 windows, the
    // CSV's 10), and since the coupled motor step the encoders' ±1-tick limit
    // cycle is less damped: measured 0.026 and 0.050 mm (were 0.034 and 0.030).
    assert!(
        x < 1e-4 && y < 1e-4 && (x - y).abs() < 5e-5,
        "1 s windows rms: bag {x} m, CSV {y} m\n{b}\n{c}"
    );
}

/// SIGTERM mid-run: the run stops at a step boundary and the bag of what
/// ran is complete (footer, readable), with no temporary left.
#[test]
fn sigterm_mid_run_leaves_a_complete_bag() {
    let dir = scratch("run-bag-sigterm");
    let bag = dir.join("cut.mcap");
    let t0 = std::time::Instant::now();
    let (status, err) = signal_when(
        bin()
            .args(["run", "--no-record", "--duration", "3000", "--bag"])
            .arg(&bag),
        "TERM",
        |_| t0.elapsed().as_millis() > 400,
    );
    assert_eq!(status.code(), Some(130), "{status:?}: {err:?}");
    let log = Log::read(&bag, &spec("/mocap/pose")).unwrap();
    let n = log.poses.len();
    assert!(n > 100 && n < 3000 * 120, "{n} poses");
    assert_eq!(file_names(&dir), vec!["cut.mcap".to_string()]);
}

/// A live session's bag (`ros2 shadow --bag`) as a SIGKILL leaves it: the
/// file under its final name as it stood after a flush, or cut anywhere in
/// the chunk being written. The reader takes every message of the whole
/// chunks, says the footer is missing, and refuses nothing; a finished one
/// has its footer and no such warning.
#[test]
fn a_streaming_bag_cut_by_a_kill_reads_to_its_last_whole_chunk() {
    use garcia_twin::io::run_log::bag_write::BagWriter;
    use garcia_twin::io::run_log::cdr::{POSE_STAMPED, TWIST};
    use garcia_twin::io::run_log::cdr_encode as enc;
    use garcia_twin::model::geometry::Pose;
    let dir = scratch("stream-bag");
    let path = dir.join("live.mcap");
    let mut bag = BagWriter::create_streaming(&path).unwrap();
    let mut flushed = Vec::new();
    // 3 s at 100 Hz, a chunk flushed every second (as the shadow does).
    for k in 0..300u64 {
        let ns = 1_000_000_000 + k * 10_000_000;
        let p = Pose::new(0.002 * k as f64, 0.0, 0.0);
        let pose = enc::pose_stamped(ns as i64, "world", p);
        bag.write("/mocap/pose", POSE_STAMPED, ns, &pose).unwrap();
        bag.write("/cmd_vel", TWIST, ns, &enc::twist(0.2, 0.0))
            .unwrap();
        if k % 100 == 99 {
            bag.flush().unwrap();
            flushed.push(std::fs::read(&path).unwrap());
        }
    }
    let spec = spec("/mocap/pose");
    let killed = dir.join("killed.mcap");
    for (i, bytes) in flushed.iter().enumerate() {
        // At the flush, and with half of the next chunk's bytes behind it.
        let next = flushed.get(i + 1).map_or(&bytes[..], |b| &b[..]);
        let torn = &next[..(bytes.len() + next.len()) / 2];
        for (cut, whole) in [(&bytes[..], true), (torn, i == 2)] {
            std::fs::write(&killed, cut).unwrap();
            let log = Log::read(&killed, &spec).unwrap();
            let n = log.poses.len();
            // The whole chunks, and of a torn one the whole messages in it.
            let most = if whole {
                100 * (i + 1)
            } else {
                100 * (i + 2) - 1
            };
            assert!(
                n >= 100 * (i + 1) && n <= most,
                "chunk {i}, {} bytes: {n}",
                cut.len()
            );
            for (k, p) in log.poses.iter().enumerate() {
                assert!(
                    (p.value.x - 0.002 * k as f64).abs() < 1e-12
                        && (p.t - 0.01 * k as f64).abs() < 1e-9
                );
            }
            let cmds = log.twist.as_ref().unwrap().len();
            assert!(cmds + 1 >= n && cmds <= n, "{cmds} commands, {n} poses");
            assert!(
                log.warnings
                    .iter()
                    .any(|w| w.contains("without its footer")),
                "{:?}",
                log.warnings
            );
        }
    }
    bag.finish().unwrap();
    let log = Log::read(&path, &spec).unwrap();
    assert_eq!(log.poses.len(), 300);
    assert!(
        !log.warnings.iter().any(|w| w.contains("footer")),
        "{:?}",
        log.warnings
    );
    assert_eq!(
        file_names(&dir),
        vec!["killed.mcap".to_string(), "live.mcap".to_string()]
    );
}
