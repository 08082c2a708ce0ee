//! A fleet's outputs (issue 25, section 2): `run FLEET` writes a Rerun
//! recording with every robot and the coordination plots, and `--csv` one
//! file with a `robot` column. Oracle: the CSV's own θ and η columns, from
//! which the test recomputes e(t) = max_ij |η_i − η_j| by hand, and the
//! `--json` summary's coordination metrics.

mod common;

use std::collections::BTreeMap;

use common::*;
use garcia_twin::io::rrd::{read_back, read_scalars};

const ROBOTS: [&str; 3] = ["right", "middle", "left"];

/// The CSV's rows per robot: (t, θ, η), in file order.
fn csv_rows(text: &str) -> BTreeMap<String, Vec<(f64, f64, f64)>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (t, theta, eta) = (col("t"), col("theta"), col("eta"));
    assert_eq!(header[0], "robot");
    let mut out: BTreeMap<String, Vec<(f64, f64, f64)>> = BTreeMap::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), header.len(), "{l}");
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        out.entry(f[0].to_owned())
            .or_default()
            .push((num(t), num(theta), num(eta)));
    }
    out
}

#[test]
fn a_fleet_run_records_every_robot_and_the_coordination_error() {
    let dir = scratch("fleet-rec");
    let (rrd, csv) = (dir.join("lines.rrd"), dir.join("lines.csv"));
    let s = json_of(
        bin()
            .args([
                "run",
                "scenarios/fleet/three_lines.toml",
                "--plant",
                "kinematic",
            ])
            .args(["--json", "--out"])
            .arg(&rrd)
            .arg("--csv")
            .arg(&csv)
            .current_dir(root()),
    );
    assert_eq!(s["recording"], rrd.display().to_string());
    let rec = read_back(&rrd).unwrap();
    assert!(rec.has_footer && rec.has_blueprint);
    assert!(rec.recording_id.contains("fleet_three_lines-kinematic"));
    let rows = csv_rows(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(rows.keys().count(), 3);
    // 100 Hz for 30 s, both ends.
    let n = 3001;
    for r in ROBOTS {
        for e in ["path", "robot", "reference", "trail"] {
            let e = format!("world/{r}/{e}");
            assert!(rec.has_entity(&e), "missing {e}: {:?}", rec.entity_paths);
        }
        assert_eq!(rec.rows_of(&format!("plots/{r}/errors/x_e")), n);
        let eta = read_scalars(&rrd, &format!("plots/coordination/eta/{r}")).unwrap();
        let own = &rows[r];
        assert_eq!((eta.len(), own.len()), (n, n), "{r}");
        for (k, ((t_ns, e), (t, theta, eta_csv))) in eta.iter().zip(own).enumerate() {
            assert_eq!(*t_ns, (t * 1e9).round() as i64, "{r} row {k}");
            // An open line: ℓ = 1, η is θ in metres.
            assert_eq!((*e, *eta_csv), (*theta, *theta), "{r} row {k}");
        }
    }
    // e(t) recomputed from the CSV's η columns.
    let err = read_scalars(&rrd, "plots/coordination/error").unwrap();
    assert_eq!(err.len(), n);
    for (k, (_, e)) in err.iter().enumerate() {
        let etas = ROBOTS.map(|r| rows[r][k].2);
        let hand = etas.iter().cloned().fold(f64::MIN, f64::max)
            - etas.iter().cloned().fold(f64::MAX, f64::min);
        assert!((e - hand).abs() <= 1e-15, "row {k}: {e} vs {hand}");
    }
    let num = |k: &str| s[k].as_f64().unwrap();
    assert_eq!(err[0].1, num("coordination_error_initial"));
    assert_eq!(err[n - 1].1, num("coordination_error_final"));
    let settled = (num("fleet_settling_time_s") * 1e9).round() as i64;
    let after = err
        .iter()
        .filter(|(t, _)| *t >= settled)
        .map(|x| x.1)
        .fold(f64::MIN, f64::max);
    assert_eq!(after, num("coordination_error_max_after_settling"));
    // The robots started 0.5 m apart along the lines and end abreast.
    assert_eq!(err[0].1, 0.5);
    assert!(err[n - 1].1 < 0.02, "{}", err[n - 1].1);
    assert!(rec.rows_of("log") >= 3, "each robot's start event");
}

#[test]
fn fleet_outputs_refuse_what_they_cannot_do_before_the_run() {
    let dir = scratch("fleet-refuse");
    let run = || {
        let mut c = bin();
        c.args([
            "run",
            "scenarios/fleet/three_lines.toml",
            "--plant",
            "kinematic",
        ])
        .current_dir(root());
        c
    };
    for (flag, value) in [("--log", "x.csv"), ("--bag", "x.mcap"), ("--fault-at", "1")] {
        let err = fails_with(run().args([flag, value]), flag);
        assert!(err.contains("not available for a fleet"), "{err}");
    }
    // An unwritable --out or --csv fails before the simulation, naming the flag.
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    let under = blocker.join("a.rrd");
    fails_with(run().arg("--out").arg(&under), "`--out`");
    fails_with(run().arg("--no-record").arg("--csv").arg(&under), "`--csv`");
    fails_with(run().args(["--pose-rate", "0"]), "--pose-rate");
}
