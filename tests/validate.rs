//! `validate`: the fast subset, failing expectations, the mismatch hand
//! calculations and thread-independent Monte Carlo.

mod common;

use common::*;
use garcia_twin::sim::scenario::Scenario;
use garcia_twin::studies::validate::{
    ScenarioReport, ValidateOptions, monte_carlo, validate_all, validation_set,
};

/// What `validate [--fast] --settle-tol 0.02 [--seeds N] SCENARIOS…` runs,
/// on the current rayon pool.
fn validation(
    scenarios: Vec<std::path::PathBuf>,
    fast: bool,
    seeds: Option<u32>,
) -> anyhow::Result<Vec<ScenarioReport>> {
    let set = validation_set(&scenarios, fast, &mut |_| {})?;
    let opts = ValidateOptions {
        seeds,
        keep_traces: false,
        settle_tol: 0.02,
        stop: None,
    };
    validate_all(&set, &opts, &|_| {})
}

/// The fast subset, validated once for all the tests of this file.
fn fast_reports() -> &'static [ScenarioReport] {
    static FAST: std::sync::OnceLock<Vec<ScenarioReport>> = std::sync::OnceLock::new();
    FAST.get_or_init(|| validation(vec![], true, None).unwrap())
}

#[test]
fn the_fast_subset_passes() {
    let reports = fast_reports();
    assert!(reports.iter().all(|r| {
        Scenario::load(&r.file)
            .unwrap()
            .tags
            .contains(&"fast".to_string())
    }));
    assert!(reports.len() >= 4, "fast subset: {}", reports.len());
    for r in reports {
        assert!(r.failures.is_empty(), "{}: {:?}", r.scenario, r.failures);
        assert!(!r.explanation.is_empty());
    }
}

/// Track mismatch, by hand. The controller computes wheel speeds with
/// B_c = 0.1778 m; the robot's wheels are B = 0.182 m apart, so it turns at
/// ω B_c / B. On a circle of radius R at speed v the robot must turn at v/R, so
/// in steady state the law must ask for Δω = (v/R)(B/B_c − 1) more. With
/// x_e → 0 and ψ_e → 0 the law's extra turn rate is y_e v_r (γ + k₂) (eq. 27
/// linearised: γ y_e v_r + k₂ φ), hence
///   y_e = (B/B_c − 1) / (R (γ + k₂)) = 0.023622 / 51.55 = +0.458 mm,
/// positive: the reference is on the robot's left, the robot runs outside the
/// circle (it under-turns). The kinematic plant has y_e = 0.
#[test]
fn track_mismatch_deviation_matches_the_hand_calculation() {
    let rep = fast_reports()
        .iter()
        .find(|r| r.scenario == "track_mismatch")
        .unwrap();
    let predicted = (0.182 / 0.1778 - 1.0) / (1.0 * (50.0 + 1.55));
    let y_e = rep.twin.y_e_final;
    assert!(
        y_e > 0.0,
        "the robot must run outside the circle, y_e = {y_e}"
    );
    assert!(
        (y_e / predicted - 1.0).abs() < 0.25,
        "y_e = {y_e}, predicted {predicted}"
    );
    assert!(rep.kinematic.y_e_final.abs() < 1e-9);
    // The plants end that far apart, radially.
    let dev = (rep.twin.final_reference_error_m - rep.kinematic.final_reference_error_m).abs();
    assert!((dev / predicted - 1.0).abs() < 0.3, "deviation {dev}");
}

/// Radius mismatch, by hand. The wheels are 2 % smaller than the controller
/// assumes, so every command moves the robot at 0.98 v. To move at v_r the law
/// must ask Δv = v_r (1/0.98 − 1) more, and (eq. 26, with ψ_e, y_e → 0) only
/// k₁ x_e supplies it:
///   x_e = v_r (1/0.98 − 1) / k₁ = 0.25 · 0.020408 / 1.22 = +4.18 mm,
/// positive: the robot trails its reference point along the path.
#[test]
fn radius_mismatch_deviation_matches_the_hand_calculation() {
    let rep = fast_reports()
        .iter()
        .find(|r| r.scenario == "radius_mismatch")
        .unwrap();
    let predicted = 0.25 * (0.0508 / 0.049784 - 1.0) / 1.22;
    let x_e = rep.twin.x_e_final;
    assert!(x_e > 0.0, "the robot must trail the reference, x_e = {x_e}");
    assert!(
        (x_e / predicted - 1.0).abs() < 0.2,
        "x_e = {x_e}, predicted {predicted}"
    );
    assert!(rep.kinematic.x_e_final.abs() < 1e-9);
    // It still moves along the path at v_d: the speed assignment is unaffected.
    assert!((rep.twin.mean_path_speed_m_s.unwrap() - 0.25).abs() < 0.0025);
}

#[test]
fn a_broken_expectation_fails_validate_with_scenario_metric_threshold_and_value() {
    let dir = scratch("validate-broken");
    let text = shipped_text("scenarios/validation/circle.toml")
        .replace("name = \"circle\"", "name = \"circle_broken\"")
        + "\n[[expect]]\nmetric = \"twin.settling_time_s\"\nmax = 0.1\n";
    let file = dir.join("circle_broken.toml");
    std::fs::write(&file, text).unwrap();
    let out = bin()
        .args(["validate", "--seeds", "1"])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("expectation failed: circle_broken: twin.settling_time_s = 2."),
        "{err}"
    );
    assert!(err.contains("expected <= 0.1"), "{err}");
}

#[test]
fn an_unknown_metric_names_the_file_and_key() {
    let dir = scratch("validate-unknown");
    let text = shipped_text("scenarios/validation/line.toml")
        + "\n[[expect]]\nmetric = \"twin.settling_tme_s\"\nmax = 1.0\n";
    let file = dir.join("typo.toml");
    std::fs::write(&file, text).unwrap();
    let e = format!("{:#}", validation(vec![file], false, Some(1)).unwrap_err());
    assert!(e.contains("typo.toml"), "{e}");
    assert!(e.contains("expect[3].metric"), "{e}");
    assert!(e.contains("unknown metric `settling_tme_s`"), "{e}");
}

#[test]
fn monte_carlo_does_not_depend_on_the_number_of_threads() {
    let mut sc = Scenario::load(&root().join("scenarios/validation/cpme.toml")).unwrap();
    sc.duration = 12.0;
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| monte_carlo(&sc, 4, 0.02).unwrap())
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one, two);
    let p95 = one.twin_p95_m.unwrap();
    // The tube is of the order of the noise's effect, and the seeds differ.
    assert!(p95 > 1e-4 && p95 < 0.02, "p95 = {p95}");
    assert!(one.twin_p95_spread_m.unwrap() > 0.0);
}

/// The validation table of docs/validation.md is generated: it must be what
/// `validate` prints for the current code (regenerate with
/// `validate --readme docs/validation.md`).
#[test]
fn the_docs_table_is_the_current_validation() {
    let reports = validation(vec![], false, None).unwrap();
    for r in &reports {
        assert!(r.failures.is_empty(), "{}: {:?}", r.scenario, r.failures);
    }
    let doc = std::fs::read_to_string(root().join("docs/validation.md")).unwrap();
    let table = garcia_twin::studies::validate::table(&reports);
    assert_eq!(
        garcia_twin::studies::validate::current_table(&doc).unwrap(),
        table.trim(),
        "docs/validation.md's table is stale: run `cargo run --release -- validate --readme docs/validation.md`"
    );
}

#[test]
fn validate_report_writes_json_markdown_and_one_overlay_per_scenario() {
    let dir = scratch("validate-report");
    output_ok(bin().args(["validate", "--fast", "--report"]).arg(&dir));
    let json = read_json(&dir.join("report.json"));
    let reports = json.as_array().unwrap();
    assert!(reports.len() >= 4);
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for r in reports {
        let name = r["scenario"].as_str().unwrap();
        assert!(r["deviation"]["max_position_m"].as_f64().unwrap() > 0.0);
        assert!(
            md.contains(&format!("| {name} |")),
            "{name} missing from report.md"
        );
        let rec = garcia_twin::io::rrd::read_back(&dir.join(format!("{name}.rrd"))).unwrap();
        assert!(rec.has_footer);
        for e in [
            "world/kinematic/robot",
            "world/twin/robot",
            "plots/deviation/position",
        ] {
            assert!(rec.has_entity(e), "{name}: missing {e}");
        }
    }
    assert!(md.contains("## Why they differ"));
}

/// SIGTERM once the report's recordings are being written: as during the
/// runs, no report (no report.json, report.md, overlay or temporary) and
/// exit status 130, as the README says. The signal goes once the first
/// overlay's temporary exists and no second one does, so at least three
/// more overlays are still to be written when it lands. (Before, the flag
/// was not looked at after the runs: exit 0 and the whole report.)
#[test]
fn sigterm_while_recording_the_report_writes_no_report() {
    let dir = scratch("validate-sigterm-recording");
    let rrd_temps = || {
        temporaries(&dir)
            .into_iter()
            .filter(|n| n.contains(".rrd.partial-"))
            .count()
    };
    let (status, err) = signal_when(
        bin().args(["validate", "--fast", "--report"]).arg(&dir),
        "TERM",
        |_| rrd_temps() == 1,
    );
    let err = err.join("\n");
    assert_eq!(status.code(), Some(130), "{status:?}: {err}");
    assert!(err.contains("interrupted: no report written"), "{err}");
    assert_eq!(file_names(&dir), Vec::<String>::new(), "{err}");
}
