//! `garcia-twin import mrclam`: the UTIAS MRCLAM dataset's two streams per
//! robot (Vicon ground truth at ~60 Hz, commands at ~100 Hz, Unix-epoch
//! stamps) into one CSV log, checked row by row.
//!
//! The files here are made by a unicycle integrated in closed form (arcs of
//! radius v/ω) in the dataset's layout, so the oracle is exact: the kinematic
//! plant replays the imported log at round-off.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::mrclam::{EPOCH_MS, HEAD, stamp, wrapped};
use common::{arc, bin, scratch};
use garcia_twin::io::run_log::mrclam::{self, Window};

/// The command in force at `ms` (changing every 2 s, at a ground-truth
/// stamp): v in [0, 0.086] m/s, ω in [−0.5, 0.5] rad/s, as MRCLAM's.
fn command_at(ms: i64, seed: i64) -> [f64; 2] {
    common::mrclam::command_at(ms, seed, [0.086, 0.05, 0.0, 0.086, 0.07])
}

/// A robot's two files in `dir`: `seconds` of ground truth every 16 ms (one
/// gap of 0.3 s after 10.1 s), commands every 10 ms from 1 s on (`seed` picks the
/// sequence). Returns the true poses at the ground-truth stamps.
fn write_robot(dir: &Path, robot: u32, seconds: i64, seed: i64) -> Vec<(i64, [f64; 3])> {
    let mut gt = format!(
        "{HEAD}# Robot Groundtruth Data Fomat:\n# Time [s]    x [m]    y [m]    orientation [rad] \n"
    );
    let mut od = format!(
        "{HEAD}# Odometry Data Fomat:\n# Time [s]    forward velocity [m/s]    angular velocity[rad/s] \n"
    );
    let mut p = [1.4, -3.9, 3.0];
    let mut truth = Vec::new();
    let mut ms = 0;
    // Bounded: ms grows by 1 to seconds · 1000.
    while ms <= seconds * 1000 {
        if ms % 16 == 0 && !(10_100..10_400).contains(&ms) {
            writeln!(
                gt,
                "{} \t {:.8} \t {:.8} \t {:.8} ",
                stamp(ms),
                p[0],
                p[1],
                wrapped(p[2])
            )
            .unwrap();
            truth.push((ms, [p[0], p[1], wrapped(p[2])]));
        }
        if ms >= 1000 && ms % 10 == 0 {
            let [v, w] = command_at(ms, seed);
            writeln!(od, "{} \t  {v:.3} \t {w:.3} ", stamp(ms)).unwrap();
        }
        // Before the first command the robot stands still.
        let c = if ms >= 1000 {
            command_at(ms, seed)
        } else {
            [0.0, 0.0]
        };
        p = arc(p, c, 1e-3);
        ms += 1;
    }
    let [g, o] = mrclam::stream_files(dir, robot);
    std::fs::write(g, gt).unwrap();
    std::fs::write(o, od).unwrap();
    truth
}

fn dataset(name: &str, seconds: i64) -> PathBuf {
    let dir = scratch(name).join("MRCLAM_Dataset6");
    std::fs::create_dir_all(&dir).unwrap();
    write_robot(&dir, 1, seconds, 0);
    dir
}

#[test]
fn an_import_keeps_every_stamp_and_reports_the_gap() {
    let dir = scratch("mrclam-keeps").join("d");
    std::fs::create_dir_all(&dir).unwrap();
    let truth = write_robot(&dir, 1, 30, 0);
    let imp = mrclam::import(&dir, 1, Window::default()).unwrap();
    // Both streams have begun at 1 s: the poses before the first command are left out.
    let kept: Vec<_> = truth.iter().filter(|(ms, _)| *ms >= 1000).collect();
    assert_eq!(imp.log.poses.len(), kept.len());
    assert_eq!(imp.epoch_ns, EPOCH_MS * 1_000_000);
    for (p, (ms, q)) in imp.log.poses.iter().zip(&kept) {
        // Millisecond stamps 1.25e9 s from 1970 are kept to the digit.
        assert_eq!(p.t, *ms as f64 / 1000.0);
        assert!((p.value.x - q[0]).abs() < 1e-8 && (p.value.y - q[1]).abs() < 1e-8);
        // Unwrapped: equal to Vicon's heading modulo 2π, and continuous.
        assert!(
            (wrapped(p.value.psi) - q[2]).abs() < 1e-8,
            "{} {}",
            p.value.psi,
            q[2]
        );
    }
    let steps = imp
        .log
        .poses
        .windows(2)
        .map(|w| (w[1].value.psi - w[0].value.psi).abs());
    assert!(steps.fold(0.0, f64::max) < 0.05);
    let r = &imp.report;
    assert_eq!(r.gaps.len(), 1, "{r:?}");
    assert!((r.gaps[0].after - 10.096).abs() < 1e-9 && (r.gaps[0].length - 0.304).abs() < 1e-9);
    assert_eq!((r.outliers, r.repeated_command_stamps), (0, 0));
    assert!(r.yaw_rate_correlation.unwrap() > 0.95, "{r:?}");
    let cmds = imp.log.twist.as_ref().unwrap();
    assert_eq!(cmds.len(), 2901);
    assert_eq!(cmds[0].t, 1.0);
}

#[test]
fn the_written_log_keeps_both_streams_and_reads_back_exactly() {
    let dir = dataset("mrclam-streams", 12);
    let imp = mrclam::import(&dir, 1, Window::default()).unwrap();
    let out = dir.parent().unwrap().join("robot1.csv");
    mrclam::write_csv(&out, &imp).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    // A pose row (command cells empty) per Vicon pose, a command row (pose
    // cells empty) per command at its own stamp: 100 Hz, not the poses' 60.
    let pose_rows = text.lines().filter(|l| l.ends_with(",,")).count();
    let command_rows = text.lines().filter(|l| l.contains(",,,,")).count();
    let cmds = imp.log.twist.as_ref().unwrap();
    assert_eq!((pose_rows, command_rows), (imp.log.poses.len(), cmds.len()));
    assert!(
        command_rows > pose_rows * 3 / 2,
        "{command_rows} vs {pose_rows}"
    );
    let back = garcia_twin::io::run_log::Log::read(&out, &Default::default()).unwrap();
    assert!(back.warnings.is_empty(), "{:?}", back.warnings);
    assert_eq!(back.poses, imp.log.poses);
    assert_eq!(back.twist.as_ref(), Some(cmds));
}

#[test]
fn the_window_counts_from_the_first_ground_truth_stamp() {
    let dir = dataset("mrclam-window", 20);
    let w = Window {
        from: Some(5.0),
        to: Some(12.5),
    };
    let imp = mrclam::import(&dir, 1, w).unwrap();
    let p = &imp.log.poses;
    assert!(p[0].t >= 5.0 && p[0].t < 5.016, "{}", p[0].t);
    assert!(p[p.len() - 1].t <= 12.5 && p[p.len() - 1].t > 12.48);
    // The command in force at the window's start is kept.
    let c = imp.log.twist.as_ref().unwrap();
    assert!(c[0].t <= p[0].t);
}

/// Rewrite line `n` (1-based) of the file with `edit`.
fn edit_line(path: &Path, n: usize, edit: impl Fn(&str) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    let out: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == n { edit(l) } else { l.to_string() })
        .collect();
    std::fs::write(path, out.join("\n") + "\n").unwrap();
}

/// The error of importing robot 1 after `spoil` changed the dataset.
fn error_after(name: &str, spoil: impl Fn(&Path, &[PathBuf; 2])) -> String {
    let dir = dataset(name, 12);
    let files = mrclam::stream_files(&dir, 1);
    spoil(&dir, &files);
    match mrclam::import(&dir, 1, Window::default()) {
        Ok(_) => panic!("{name}: imported"),
        Err(e) => e.to_string(),
    }
}

/// A bad-row case: its name, how it spoils the two files, and the words the
/// error must contain.
type BadCase<'a> = (
    &'a str,
    Box<dyn Fn(&Path, &[PathBuf; 2]) + 'a>,
    &'a [&'a str],
);

#[test]
fn every_bad_row_is_named_by_file_line_and_reason() {
    let gt = |f: &[PathBuf; 2]| f[0].clone();
    let od = |f: &[PathBuf; 2]| f[1].clone();
    let cases: Vec<BadCase> = vec![
        (
            "two-fields",
            Box::new(move |_, f| {
                edit_line(&gt(f), 9, |l| {
                    l.split_whitespace().take(2).collect::<Vec<_>>().join(" ")
                })
            }),
            &["Robot1_Groundtruth.dat: line 9: 2 fields, expected 4 (time, x, y, heading)"],
        ),
        (
            "five-fields",
            Box::new(move |_, f| edit_line(&od(f), 7, |l| format!("{l} 0.1 0.2"))),
            &[
                "Robot1_Odometry.dat: line 7: 5 fields, expected 3 (time, forward velocity, angular velocity)",
            ],
        ),
        (
            "nan",
            Box::new(move |_, f| {
                edit_line(&gt(f), 20, |l| {
                    let v: Vec<&str> = l.split_whitespace().collect();
                    format!("{} {} NaN {}", v[0], v[1], v[3])
                })
            }),
            &["line 20: y is not a finite number (`NaN"],
        ),
        (
            "huge-speed",
            Box::new(move |_, f| {
                edit_line(&od(f), 30, |l| {
                    let v: Vec<&str> = l.split_whitespace().collect();
                    format!("{} 1e308 {}", v[0], v[2])
                })
            }),
            &[
                "Robot1_Odometry.dat: line 30: forward velocity = 1e308 m/s is faster than any wheeled robot",
            ],
        ),
        (
            "backwards",
            Box::new(move |_, f| {
                edit_line(&gt(f), 40, |l| l.replacen("1248444175", "1248444170", 1))
            }),
            &["line 40: time 1248444170.", "time must not go backwards"],
        ),
        (
            "bad-time",
            Box::new(move |_, f| edit_line(&od(f), 8, |l| l.replacen(".", ",", 1))),
            &["line 8: time `1248444176,", "is not a time in seconds"],
        ),
        (
            "truncated",
            Box::new(move |_, f| {
                let text = std::fs::read_to_string(gt(f)).unwrap();
                let cut = text.trim_end().rfind('\t').unwrap();
                std::fs::write(gt(f), &text[..cut]).unwrap();
            }),
            &[
                "Robot1_Groundtruth.dat: line",
                "the file ends in the middle of a row: is it truncated?",
            ],
        ),
        (
            "missing",
            Box::new(move |_, f| std::fs::remove_file(od(f)).unwrap()),
            &["Robot1_Odometry.dat: <file>: cannot read it"],
        ),
        (
            "another-robot",
            Box::new(|dir, f| {
                // Robot 2's ground truth under robot 1's name.
                write_robot(dir, 2, 12, 1);
                std::fs::rename(mrclam::stream_files(dir, 2)[0].clone(), gt(f)).unwrap();
            }),
            &[
                "Robot1_Groundtruth.dat",
                "does not turn as the commands say",
                "another robot's file?",
            ],
        ),
        (
            "disjoint",
            Box::new(move |_, f| {
                let text = std::fs::read_to_string(od(f)).unwrap();
                std::fs::write(od(f), text.replace("1248444", "1248454")).unwrap();
            }),
            &["do not overlap in time"],
        ),
    ];
    for (name, spoil, needles) in cases {
        let msg = error_after(&format!("mrclam-bad-{name}"), spoil);
        for n in needles {
            assert!(msg.contains(n), "{name}: `{msg}` lacks `{n}`");
        }
        assert!(
            !msg.contains("f64") && !msg.contains("ParseFloat"),
            "{name}: {msg}"
        );
    }
}

#[test]
fn outliers_and_repeated_stamps_are_skipped_and_counted() {
    let dir = dataset("mrclam-outlier", 12);
    let [gt, od] = mrclam::stream_files(&dir, 1);
    // A Vicon frame 3 m off, and a command stamp repeated with a new value.
    edit_line(&gt, 300, |l| {
        let v: Vec<&str> = l.split_whitespace().collect();
        let x: f64 = v[1].parse().unwrap();
        format!("{} {} {} {}", v[0], x + 3.0, v[2], v[3])
    });
    let text = std::fs::read_to_string(&od).unwrap();
    let line = text.lines().nth(200).unwrap().to_string();
    let stamp = line.split_whitespace().next().unwrap();
    let text = text.replacen(
        &format!("{line}\n"),
        &format!("{line}\n{stamp} 0.0 0.0\n"),
        1,
    );
    std::fs::write(&od, text).unwrap();
    let imp = mrclam::import(&dir, 1, Window::default()).unwrap();
    assert_eq!(imp.report.outliers, 1);
    assert_eq!(imp.report.repeated_command_stamps, 1);
    // The later of two rows with one stamp is the command kept.
    let c = imp.log.twist.as_ref().unwrap();
    let t: f64 = mrclam::parse_stamp(stamp).unwrap() as f64 * 1e-9 - EPOCH_MS as f64 * 1e-3;
    let kept = c.iter().find(|s| (s.t - t).abs() < 1e-6).unwrap();
    assert_eq!(kept.value, [0.0, 0.0]);
    assert!(imp.log.poses.iter().all(|p| p.value.x < 2.5));
}

#[test]
fn the_command_line_imports_and_the_kinematic_plant_replays_it_at_round_off() {
    let dir = dataset("mrclam-cli", 20);
    let out = dir.parent().unwrap().join("robot1.csv");
    let o = bin()
        .args(["import", "mrclam"])
        .arg(&dir)
        .args(["--robot", "1", "--from", "2", "--to", "18", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("imported robot 1 of"), "{stdout}");
    assert!(
        stderr.contains("1 gaps in the ground truth longer than 0.1 s, not interpolated"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("Unix time 1248444175.103 s"),
        "{}",
        &text[..400]
    );
    assert!(text.contains("International Journal of Robotics Research 30(8)"));
    // The commands change at ground-truth stamps, each at its own stamp in
    // its own row, and the unicycle of eq. 3 retraces the arcs.
    let r = bin()
        .arg("replay")
        .arg(&out)
        .args(["--json", "--no-record", "--horizons", "1,5"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    // Over the whole log, from its first pose: the dataset's 8 printed
    // decimals (1e-8 m) are the floor.
    let k = v["kinematic"]["max_position_m"].as_f64().unwrap();
    assert!(k < 1e-7, "kinematic max {k} m: {v}");
    // Every 16 ms from 2 s to 18 s, less the 18 stamps of the gap.
    assert_eq!(v["poses"], 1001 - 18);
    // The twin is a physical robot: it lags the commands, but by millimetres.
    let tw = v["twin"]["max_position_m"].as_f64().unwrap();
    assert!(tw > 1e3 * k && tw < 0.02, "twin max {tw} m");
}

#[test]
fn bad_flags_are_refused_in_words() {
    let dir = dataset("mrclam-flags", 5);
    let out = dir.parent().unwrap().join("x.csv");
    for (args, needle) in [
        (
            vec!["--robot", "6"],
            "is not a robot of MRCLAM: a whole number from 1 to 5",
        ),
        (
            vec!["--robot", "1", "--from", "-3"],
            "`--from`: must be >= 0, got -3",
        ),
        (
            vec!["--robot", "1", "--from", "4", "--to", "2"],
            "`--to`: must come after --from (4 s), got 2 s",
        ),
    ] {
        let o = bin()
            .args(["import", "mrclam"])
            .arg(&dir)
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(needle), "{args:?}: {e}");
        assert!(!out.exists());
    }
}

/// The benchmark's robot (`garcia-twin bench`, "import mrclam") is a file
/// pair the importer takes whole: every row of 10 s at MRCLAM's rates
/// (ground truth every 16 ms, commands every 10 ms) is read, none skipped.
#[test]
fn the_benchmarks_synthetic_robot_imports_row_for_row() {
    let (t, rows) = garcia_twin::studies::bench::import_mrclam(10, 1).unwrap();
    assert_eq!(rows, [10_000 / 16 + 1, 10_000 / 10 + 1]);
    assert!(t > 0.0);
}
