//! Recordings of real runs, read back in Rust.

mod common;

use common::*;
use garcia_twin::io::rrd::read_back;

const WORLD: [&str; 7] = [
    "world/path",
    "world/robot",
    "world/reference",
    "world/trail",
    "world/measured",
    "world/odometry",
    "log",
];

#[test]
fn a_twin_run_records_every_entity_with_one_row_per_update() {
    let dir = scratch("rec-dyn");
    let file = dir.join("paper.rrd");
    let summary = json_of(
        bin()
            .args([
                "run",
                "--model",
                "dynamic",
                "--duration",
                "10",
                "--json",
                "--out",
            ])
            .arg(&file),
    );
    assert_eq!(summary["recording"], file.display().to_string());
    let rec = read_back(&file).unwrap();
    assert!(rec.has_footer, "the file must be closed properly");
    assert!(rec.has_blueprint);
    assert!(
        rec.recording_id.contains("paper_table1-dynamic"),
        "{}",
        rec.recording_id
    );
    for e in WORLD {
        assert!(rec.has_entity(e), "missing {e}: {:?}", rec.entity_paths);
    }
    // 120 Hz for 10 s, both ends: 1201 controller updates.
    let updates = summary["samples"].as_u64().unwrap() as usize;
    assert_eq!(updates, 1201);
    let series = CONTROL_SERIES
        .iter()
        .map(|s| s.to_string())
        .chain(wheel_series());
    for e in series.map(|s| format!("plots/{s}")) {
        assert_eq!(rec.rows_of(&e), updates, "{e}");
    }
    let x_e = rec.last_scalar["plots/errors/x_e"];
    assert_eq!(x_e, summary["x_e_final"].as_f64().unwrap());
    assert_eq!(rec.last_sim_time_ns["plots/errors/x_e"], 10_000_000_000);
}

#[test]
fn a_kinematic_run_records_no_wheels() {
    let dir = scratch("rec-kin");
    let file = dir.join("kin.rrd");
    output_ok(
        bin()
            .args(["run", "--model", "kinematic", "--duration", "3", "--out"])
            .arg(&file),
    );
    let rec = read_back(&file).unwrap();
    assert!(rec.has_footer);
    assert_eq!(rec.rows_of("plots/lyapunov/W"), 361);
    assert!(!rec.has_entity("plots/wheels/left/speed"));
}

#[test]
fn a_run_that_fails_mid_way_leaves_a_readable_recording() {
    let dir = scratch("rec-fault");
    let file = dir.join("fault.rrd");
    let out = bin()
        .args([
            "run",
            "--model",
            "dynamic",
            "--duration",
            "6",
            "--fault-at",
            "2.0",
            "--out",
        ])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("non-finite"), "{err}");
    let rec = read_back(&file).unwrap();
    assert!(rec.has_footer, "a failed run still closes its recording");
    // Rows up to the fault (t = 0 … 2 s at 120 Hz; the faulty update is not recorded).
    let rows = rec.rows_of("plots/errors/x_e");
    assert_eq!(rows, 240, "rows before the fault");
    assert!(rec.has_entity("log"));
}

#[test]
fn an_unwritable_out_path_fails_before_the_simulation() {
    let dir = scratch("rec-bad");
    let blocker = dir.join("a_file");
    std::fs::write(&blocker, "not a directory").unwrap();
    let out = bin()
        .args(["run", "--model", "dynamic", "--out"])
        .arg(blocker.join("x.rrd"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot record to"), "{err}");
    // Nothing was simulated: no summary on stdout.
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn ctrl_c_stops_the_run_and_closes_the_recording() {
    let dir = scratch("rec-sigint");
    let file = dir.join("interrupted.rrd");
    // Let it get going (the recording file appears at start-up), then interrupt.
    let t0 = std::time::Instant::now();
    let mut created = None;
    let (status, err) = signal_when(
        bin()
            .args(["run", "--model", "dynamic", "--duration", "3000", "--out"])
            .arg(&file),
        "INT",
        |_| {
            if created.is_none() && (file.exists() || t0.elapsed().as_secs() >= 20) {
                created = Some(std::time::Instant::now());
            }
            created.is_some_and(|t| t.elapsed() >= std::time::Duration::from_millis(300))
        },
    );
    let err = err.join("\n");
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let rec = read_back(&file).unwrap();
    assert!(
        rec.has_footer,
        "an interrupted run still closes its recording"
    );
    assert!(rec.rows_of("plots/errors/x_e") > 0);
}

/// A shadow's recording: each window's divergence is a plotted series (one
/// row per window, the values given back), and the path-following
/// controller's series, which a shadow does not have, are not written (they
/// would be zeros that read as a perfect tracker).
#[test]
fn a_shadow_recording_plots_the_divergence_and_no_controller_errors() {
    use garcia_twin::io::rrd::{DIVERGENCE_HEADING, DIVERGENCE_POSITION, Recorder, Sink};
    use garcia_twin::sim::trace::{ControlSignals, Sample};
    let dir = scratch("rec-shadow");
    let file = dir.join("shadow.rrd");
    let sc = paper();
    let meta = garcia_twin::io::rrd::scenario_meta(&sc, garcia_twin::sim::PlantKind::Twin);
    let mut r = Recorder::create_shadow(&meta, &[Sink::File(file.clone())]).unwrap();
    let windows = [(0.004, 0.01), (0.021, -0.07), (0.0125, 0.033)];
    for k in 0..300u64 {
        let pose = garcia_twin::model::geometry::Pose::new(0.001 * k as f64, 0.0, 0.0);
        r.push(&Sample {
            step: k,
            t_ns: k as i64 * 10_000_000,
            pose,
            velocity: [0.1, 0.0],
            measured: pose,
            odometry: None,
            control: ControlSignals {
                v: 0.1,
                omega: 0.0,
                ..ControlSignals::default()
            },
            wheels: None,
        });
        if k % 100 == 99 {
            let (p, h) = windows[(k / 100) as usize];
            r.divergence(k as i64 * 10_000_000, p, h);
        }
    }
    r.finish().unwrap();
    let rec = read_back(&file).unwrap();
    assert!(rec.has_footer && rec.has_blueprint);
    assert_eq!(rec.rows_of(DIVERGENCE_POSITION), 3);
    assert_eq!(rec.rows_of(DIVERGENCE_HEADING), 3);
    assert_eq!(rec.last_scalar[DIVERGENCE_POSITION], 0.0125);
    assert_eq!(rec.last_scalar[DIVERGENCE_HEADING], 0.033);
    assert_eq!(rec.last_sim_time_ns[DIVERGENCE_POSITION], 2_990_000_000);
    assert_eq!(rec.rows_of("plots/control/v"), 300);
    for gone in [
        "plots/errors/x_e",
        "plots/errors/psi_e",
        "plots/lyapunov/W",
        "plots/speed_assignment/theta",
    ] {
        assert!(!rec.has_entity(gone), "{gone} in {:?}", rec.entity_paths);
    }
}
