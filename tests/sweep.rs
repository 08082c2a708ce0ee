//! Sweeps: expansion, validation, running, Parquet results, shards, merge,
//! interruption and resume, plots, and a real Slurm cluster.

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use common::*;
use garcia_twin::sim::PlantKind;
use garcia_twin::studies::fleet_sweep::{self, FleetSweep};
use garcia_twin::studies::sweep::{self, Plan, Row, RunSettings, Spec, Status, SweepError};

/// The paper scenario, absolute, for sweep files written anywhere.
fn paper_path() -> String {
    root()
        .join("scenarios/paper_table1.toml")
        .display()
        .to_string()
}

/// Write a sweep file whose `base` is the paper scenario.
fn sweep_file(dir: &Path, name: &str, body: &str) -> PathBuf {
    let f = dir.join(format!("{name}.toml"));
    std::fs::write(&f, format!("base = {:?}\n{body}", paper_path())).unwrap();
    f
}

fn plan_of(name: &str, body: &str) -> Result<Plan, SweepError> {
    let dir = scratch(name);
    Plan::expand(Spec::load(&sweep_file(&dir, name, body))?)
}

fn value_f(v: &toml::Value) -> f64 {
    v.as_float()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .unwrap()
}

fn run_all(plan: &Plan, threads: usize) -> Vec<Row> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut rows = Vec::new();
    let stats = pool
        .install(|| {
            sweep::run(
                plan,
                0..plan.run_count(),
                &RunSettings {
                    batch: 5,
                    ..Default::default()
                },
                &mut |b| {
                    rows.extend(b);
                    Ok(())
                },
            )
        })
        .unwrap();
    assert!(!stats.interrupted);
    assert_eq!(stats.rows, plan.run_count());
    rows
}

/// Rows without their timings.
fn untimed(rows: &[Row]) -> Vec<Row> {
    rows.iter()
        .cloned()
        .map(|mut r| {
            r.wall_s = 0.0;
            r.real_time_factor = None;
            r
        })
        .collect()
}

// ---------------------------------------------------------------- expansion

#[test]
fn grid_is_the_product_of_groups_and_zip_groups_vary_together() {
    let plan = plan_of(
        "grid",
        r#"
models = ["kinematic", "dynamic"]
seeds = 3
[[axis]]
key = "controller.gains.k1"
values = [0.5, 1.0, 2.0]
[[axis]]
key = "initial.x"
values = [0.1, 0.2]
zip = "start"
[[axis]]
key = "physics.friction"
linspace = [0.2, 0.8, 4]
[[axis]]
key = "initial.y"
values = [1.1, 1.2]
zip = "start"
"#,
    )
    .unwrap();
    // Groups: k1 (3), start = (x, y) zipped (2), friction (4).
    assert_eq!(plan.variant_count(), 3 * 2 * 4);
    assert_eq!(plan.run_count(), 24 * 2 * 3);
    let mut seen = std::collections::BTreeSet::new();
    for v in 0..plan.variant_count() {
        let vals: Vec<f64> = plan.variant(v).values.iter().map(value_f).collect();
        let (k1, x, mu, y) = (vals[0], vals[1], vals[2], vals[3]);
        // Zipped: x and y come from the same position of their lists.
        assert!((x == 0.1 && y == 1.1) || (x == 0.2 && y == 1.2), "{vals:?}");
        // The last group (friction) varies fastest, the first (k1) slowest.
        assert_eq!(k1, [0.5, 1.0, 2.0][v / 8]);
        assert!((mu - [0.2, 0.4, 0.6, 0.8][v % 4]).abs() < 1e-15);
        assert!(seen.insert(format!("{k1} {x} {mu}")));
        // The variant's scenario carries the values.
        let sc = plan.scenario(v).unwrap();
        assert_eq!(sc.law.maneuvering_gains().unwrap().k1, k1);
        assert_eq!(sc.initial_pose.x, x);
        assert_eq!(sc.initial_pose.y, y);
        assert_eq!(sc.env.friction, mu);
    }
    // Run index = ((variant × models) + model) × seeds + seed offset.
    let id = plan.run_id(2 * 6 + 3 + 2);
    assert_eq!(
        (id.variant, id.model, id.seed_offset),
        (2, PlantKind::Twin, 2)
    );
}

#[test]
fn latin_hypercube_hits_every_stratum_of_every_axis_once_and_the_seed_fixes_it() {
    let body = |seed: u64| {
        format!(
            r#"
design = "latin_hypercube"
samples = 50
seed = {seed}
[[axis]]
key = "physics.friction"
range = [0.1, 0.9]
[[axis]]
key = "sensor.latency"
range = [0.001, 0.1]
log = true
"#
        )
    };
    let plan = plan_of("lhs", &body(3)).unwrap();
    assert_eq!(plan.variant_count(), 50);
    let ranges = [(0.1, 0.9, false), (0.001, 0.1, true)];
    for (a, &(lo, hi, log)) in ranges.iter().enumerate() {
        let mut hits = vec![0; 50];
        for v in 0..50 {
            let x = value_f(&plan.variant(v).values[a]);
            assert!((lo..hi).contains(&x), "{x}");
            // The stratum, computed here from the definition.
            let u = if log {
                (x.ln() - f64::ln(lo)) / (f64::ln(hi) - f64::ln(lo))
            } else {
                (x - lo) / (hi - lo)
            };
            hits[(u * 50.0).floor() as usize] += 1;
        }
        assert!(hits.iter().all(|&h| h == 1), "axis {a}: {hits:?}");
    }
    let design = |p: &Plan| -> Vec<Vec<f64>> {
        (0..p.variant_count())
            .map(|v| p.variant(v).values.iter().map(value_f).collect())
            .collect()
    };
    assert_eq!(design(&plan), design(&plan_of("lhs2", &body(3)).unwrap()));
    assert_ne!(design(&plan), design(&plan_of("lhs3", &body(4)).unwrap()));
    // A random design, too, is fixed by its seed.
    let random = |seed: u64| {
        plan_of(
            &format!("random{seed}"),
            &format!(
                "design = \"random\"\nsamples = 20\nseed = {seed}\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.1, 0.9]\n"
            ),
        )
        .unwrap()
    };
    assert_eq!(design(&random(9)), design(&random(9)));
    assert_ne!(design(&random(9)), design(&random(10)));
}

#[test]
fn a_scenario_axis_sweeps_across_scenario_files() {
    let dir = scratch("scenario-axis");
    let f = dir.join("s.toml");
    std::fs::write(
        &f,
        format!(
            "[[axis]]\nkey = \"scenario\"\nvalues = [{:?}, {:?}]\n[[axis]]\nkey = \"duration\"\nvalues = [1.0, 2.0]\n",
            paper_path(),
            root()
                .join("scenarios/validation/circle.toml")
                .display()
                .to_string()
        ),
    )
    .unwrap();
    let plan = Plan::expand(Spec::load(&f).unwrap()).unwrap();
    assert_eq!(plan.variant_count(), 4);
    let names: Vec<(String, f64)> = (0..4)
        .map(|v| {
            let sc = plan.scenario(v).unwrap();
            (sc.name, sc.duration)
        })
        .collect();
    assert_eq!(names[0], ("paper_table1".into(), 1.0));
    assert_eq!(names[3], ("circle".into(), 2.0));
}

// ------------------------------------------------------------ bad sweep files

fn bad(name: &str, body: &str) -> String {
    let e = plan_of(name, body).unwrap_err().to_string();
    eprintln!("{e}");
    e
}

/// An axis over a robot asset's key edits each run's copy of the asset, not
/// the file: run 1 is the run of the paper scenario on an asset written by
/// hand with that value (the oracle), bit for bit, and the kinematic plant,
/// which has no motor, does not see it.
#[test]
fn an_asset_key_axis_edits_each_runs_copy_of_the_asset() {
    let asset = root().join("assets/garcia.toml");
    let asset_text = std::fs::read_to_string(&asset).unwrap();
    let body = "models = [\"twin\", \"kinematic\"]\n\
                [[axis]]\nkey = \"duration\"\nvalues = [6.0]\n\
                [[axis]]\nkey = \"motor.resistance\"\nvalues = [4.0, 8.0]\n\
                [[axis]]\nkey = \"wheel_speed_loop.rate_hz\"\nvalues = [50.0]\n";
    let plan = plan_of("asset-axis", body).unwrap();
    let rows = run_all(&plan, 2);
    assert_eq!(std::fs::read_to_string(&asset).unwrap(), asset_text);
    let summary = |variant: usize, model: PlantKind| {
        let r = rows
            .iter()
            .find(|r| r.variant == variant && r.model == model)
            .unwrap();
        r.summary.clone().unwrap()
    };
    // The oracle: the same robot written as a file.
    let dir = scratch("asset-axis-oracle");
    let edited = asset_text
        .replacen("resistance = 4.0\n", "resistance = 8.0\n", 1)
        .replacen("rate_hz = 200.0\n", "rate_hz = 50.0\n", 1);
    assert_ne!(edited, asset_text);
    std::fs::write(dir.join("robot.toml"), edited).unwrap();
    let scenario = std::fs::read_to_string(root().join("scenarios/paper_table1.toml"))
        .unwrap()
        .replacen("duration = 40.0", "duration = 6.0", 1)
        .replacen("../assets/garcia.toml", "robot.toml", 1);
    std::fs::write(dir.join("paper.toml"), scenario).unwrap();
    let o = bin()
        .args(["run", s(&dir.join("paper.toml")), "--json", "--no-record"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let twin = summary(1, PlantKind::Twin);
    for (k, got) in [
        ("final_reference_error_m", twin.final_reference_error_m),
        ("theta_final", twin.theta_final),
        ("max_abs_v_m_s", twin.max_abs_v_m_s),
    ] {
        assert_eq!(json[k].as_f64().unwrap().to_bits(), got.to_bits(), "{k}");
    }
    // A motor twice as resistive is another run; the kinematic plant the same.
    assert_ne!(summary(0, PlantKind::Twin).theta_final, twin.theta_final);
    assert_eq!(
        summary(0, PlantKind::Kinematic),
        summary(1, PlantKind::Kinematic)
    );
    // No scenario file carries an edited asset: `--show-run` says so.
    let e = plan.run_toml(0).unwrap_err().to_string();
    assert!(
        e.contains("edits the robot asset (axis `motor.resistance`)"),
        "{e}"
    );
    // A misspelt asset key is placed in the asset and named.
    let e = bad(
        "asset-axis-typo",
        "[[axis]]\nkey = \"motor.resistanse\"\nvalues = [5.0]\n",
    );
    assert!(
        e.contains("unknown key `motor.resistanse` in the robot asset")
            && e.contains("did you mean `motor.resistance`?"),
        "{e}"
    );
}

/// A posterior design: one axis per key of the posterior file, each variant
/// a draw; over 2000 variants the values have the posterior's means and
/// covariance (4 standard errors), and each lands in the variant's robot.
#[test]
fn a_posterior_design_draws_variants_with_the_posteriors_mean_and_covariance() {
    let dir = scratch("posterior-design");
    let (m, s, r) = ([4.0, 0.1778], [0.2, 0.002], 0.5);
    let c01 = r * s[0] * s[1];
    std::fs::write(
        dir.join("p.posterior.toml"),
        format!(
            "keys = [\"motor.resistance\", \"geometry.wheel_separation\"]\n\
             mean = [{}, {}]\ncovariance = [[{}, {c01}], [{c01}, {}]]\n",
            m[0],
            m[1],
            s[0] * s[0],
            s[1] * s[1]
        ),
    )
    .unwrap();
    let n = 2000;
    let body = format!(
        "design = \"posterior\"\nposterior = \"p.posterior.toml\"\nsamples = {n}\nseed = 5\n"
    );
    let plan = Plan::expand(Spec::load(&sweep_file(&dir, "post", &body)).unwrap()).unwrap();
    assert_eq!(plan.variant_count(), n);
    assert_eq!(
        plan.axis_keys(),
        ["motor.resistance", "geometry.wheel_separation"]
    );
    let x: Vec<Vec<f64>> = (0..n)
        .map(|v| plan.variant(v).values.iter().map(value_f).collect())
        .collect();
    let mean = |i: usize| x.iter().map(|p| p[i]).sum::<f64>() / n as f64;
    let (m0, m1) = (mean(0), mean(1));
    let nf = n as f64;
    assert!((m0 - m[0]).abs() < 4.0 * s[0] / nf.sqrt(), "{m0}");
    assert!((m1 - m[1]).abs() < 4.0 * s[1] / nf.sqrt(), "{m1}");
    let cov = x.iter().map(|p| (p[0] - m0) * (p[1] - m1)).sum::<f64>() / (nf - 1.0);
    let se = ((s[0] * s[0] * s[1] * s[1] + c01 * c01) / nf).sqrt();
    assert!((cov - c01).abs() < 4.0 * se, "{cov} vs {c01}");
    for v in [0, 1, n - 1] {
        let sc = plan.scenario(v).unwrap();
        assert_eq!(sc.robot.motor.resistance, x[v][0]);
        assert_eq!(sc.robot.geometry.wheel_separation, x[v][1]);
    }
    // The same seed, the same variants.
    let again = Plan::expand(Spec::load(&dir.join("post.toml")).unwrap()).unwrap();
    assert_eq!(again.variant(7), plan.variant(7));
    assert_eq!(again.hash(), plan.hash());
    // Bad posterior sweeps: each error names what is wrong.
    for (body, want) in [
        (
            format!("{body}[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5]\n"),
            "takes no [[axis]]",
        ),
        (
            "design = \"posterior\"\nsamples = 3\n".to_string(),
            "needs `posterior = \"FILE\"`",
        ),
        (
            "design = \"random\"\nsamples = 3\nposterior = \"p.posterior.toml\"\n".into(),
            "only design = \"posterior\" takes `posterior`",
        ),
        (
            body.replace("p.posterior.toml", "missing.toml"),
            "cannot read",
        ),
    ] {
        let e = Spec::load(&sweep_file(&dir, "post-bad", &body))
            .and_then(Plan::expand)
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
    std::fs::write(
        dir.join("q.posterior.toml"),
        "keys = [\"motor.resistance\"]\nmean = [4.0]\ncovariance = [[-1.0]]\n",
    )
    .unwrap();
    let e = Spec::load(&sweep_file(
        &dir,
        "post-neg",
        &body.replace("p.posterior.toml", "q.posterior.toml"),
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("q.posterior.toml") && e.contains("covariance") && e.contains("must be > 0"),
        "{e}"
    );
}

/// A sweep's `models` names the twin `twin`, or `dynamic` as older files do;
/// both are the one plant, and a results row writes it `dynamic`.
#[test]
fn models_take_twin_and_its_older_name_dynamic() {
    let axis = "[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5]\n";
    let new = plan_of(
        "models-twin",
        &format!("models = [\"twin\", \"kinematic\"]\n{axis}"),
    )
    .unwrap();
    let old = plan_of(
        "models-dynamic",
        &format!("models = [\"dynamic\", \"kinematic\"]\n{axis}"),
    )
    .unwrap();
    assert_eq!(new.spec.models, [PlantKind::Twin, PlantKind::Kinematic]);
    assert_eq!(new.spec.models, old.spec.models);
    assert_eq!(PlantKind::Twin.name(), "dynamic");
    let e = bad("models-physics", &format!("models = [\"physics\"]\n{axis}"));
    assert!(
        e.contains("unknown model \"physics\" (one of \"twin\", \"kinematic\", \"dynamic\")"),
        "{e}"
    );
}

#[test]
fn bad_sweep_files_get_clear_errors() {
    // An unknown key names the axis and the nearest valid keys.
    let e = bad(
        "unknown",
        "[[axis]]\nkey = \"physics.fricton\"\nvalues = [0.5]\n",
    );
    assert!(e.contains("unknown.toml: axis `physics.fricton`"), "{e}");
    assert!(e.contains("did you mean `physics.friction`?"), "{e}");
    let e = bad(
        "unknown-table",
        "[[axis]]\nkey = \"phyics.friction\"\nvalues = [0.5]\n",
    );
    assert!(e.contains("did you mean `physics.friction`?"), "{e}");
    // Case does not count, and only real keys are suggested (not `physics.Friction`).
    let e = bad(
        "unknown-case",
        "[[axis]]\nkey = \"Physics.Friction\"\nvalues = [0.5]\n",
    );
    assert!(e.ends_with("did you mean `physics.friction`?"), "{e}");
    let e = bad(
        "unknown-gain",
        "[[axis]]\nkey = \"controller.gains.k4\"\nvalues = [0.5]\n",
    );
    assert!(e.contains("axis `controller.gains.k4`"), "{e}");
    assert!(e.contains("`controller.gains.k1`"), "{e}");
    // An unknown key of the sweep file itself.
    let e = bad("unknown-top", "setle_tol = 0.1\n");
    assert!(e.contains("did you mean `settle_tol`?"), "{e}");
    // An empty axis.
    let e = bad(
        "empty",
        "[[axis]]\nkey = \"physics.friction\"\nvalues = []\n",
    );
    assert!(
        e.contains("axis `physics.friction`: `values` is empty"),
        "{e}"
    );
    // A range with lo ≥ hi.
    let e = bad(
        "range",
        "design = \"random\"\nsamples = 4\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.9, 0.1]\n",
    );
    assert!(
        e.contains("axis `physics.friction`: `range`: needs lo < hi, got [0.9, 0.1]"),
        "{e}"
    );
    // Zip groups of different lengths.
    let e = bad(
        "zip",
        "[[axis]]\nkey = \"initial.x\"\nvalues = [0.1, 0.2, 0.3]\nzip = \"p\"\n[[axis]]\nkey = \"initial.y\"\nvalues = [1.0, 1.1]\nzip = \"p\"\n",
    );
    assert!(e.contains("zip group `p`"), "{e}");
    assert!(e.contains("`initial.x` has 3, `initial.y` has 2"), "{e}");
    // A bad value names the axis, the variant and the scenario's reason.
    let e = bad(
        "value",
        "[[axis]]\nkey = \"controller.gains.k1\"\nvalues = [1.0, -1.0]\n[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5]\n",
    );
    assert!(
        e.contains(
            "axis `controller.gains.k1`, variant 1 (controller.gains.k1 = -1.0, physics.friction = 0.5)"
        ),
        "{e}"
    );
    assert!(
        e.contains("`controller.gains.k1`: must be > 0, got -1"),
        "{e}"
    );
    // A value of the wrong type.
    let e = bad(
        "type",
        "[[axis]]\nkey = \"physics.contact_model\"\nvalues = [\"slip_tyre\", \"slick\"]\n",
    );
    assert!(
        e.contains("variant 1") && e.contains("slick") && e.contains("slip_tyre"),
        "{e}"
    );
    // A key below a number.
    let e = bad(
        "below",
        "[[axis]]\nkey = \"physics.friction.x\"\nvalues = [1.0]\n",
    );
    assert!(e.contains("`physics.friction` is a number"), "{e}");
    // The noise seed is `seeds`, not an axis.
    let e = bad("seed", "[[axis]]\nkey = \"seed\"\nvalues = [1, 2]\n");
    assert!(e.contains("seeds = N"), "{e}");
}

/// The warnings of a sweep file over the paper scenario (which has no sensor noise).
fn warnings_of(name: &str, body: &str) -> Vec<String> {
    let plan = plan_of(name, body).unwrap_or_else(|e| panic!("{e}"));
    plan.warnings().iter().map(ToString::to_string).collect()
}

#[test]
fn implausible_variants_are_warned_about_once_per_key() {
    // Two of three payloads are heavy for a small robot: one warning, counted,
    // naming the first such variant and its value.
    let w = warnings_of(
        "heavy",
        "[[axis]]\nkey = \"robot.payload\"\nvalues = [0.0, 150.0, 200.0]\n",
    );
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("heavy.toml: `robot.payload`"), "{w:?}");
    assert!(
        w[0].contains("150 kg")
            && w[0].contains("2 of the 3 variants")
            && w[0].contains("variant 1 (robot.payload = 150"),
        "{w:?}"
    );
    // Plausible values: nothing to say.
    assert!(
        warnings_of(
            "light",
            "[[axis]]\nkey = \"robot.payload\"\nvalues = [0.0, 1.0]\n"
        )
        .is_empty()
    );
}

#[test]
fn noise_seeds_over_a_noiseless_sensor_are_warned_about() {
    // Every variant noiseless: the seeds repeat one run.
    let w = warnings_of(
        "seeds-quiet",
        "seeds = 4\n[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5, 0.8]\n",
    );
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("seeds-quiet.toml: `seeds`"), "{w:?}");
    assert!(
        w[0].contains("no variant has sensor noise")
            && w[0].contains("paper_table1.toml")
            && w[0].contains("4 identical runs"),
        "{w:?}"
    );
    // Some variants noiseless: they are counted and the first is named.
    let w = warnings_of(
        "seeds-some",
        "seeds = 2\n[[axis]]\nkey = \"sensor.noise_xy\"\nvalues = [0.0, 0.01]\n[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5, 0.8]\n",
    );
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("2 of the 4 variants have no sensor noise")
            && w[0].contains("variant 0 (sensor.noise_xy = 0.0, physics.friction = 0.5)"),
        "{w:?}"
    );
    // Heading noise is a noise source too.
    assert!(
        warnings_of(
            "seeds-psi",
            "seeds = 3\n[[axis]]\nkey = \"sensor.noise_psi\"\nvalues = [0.01]\n"
        )
        .is_empty()
    );
    // Noise on every variant, or a single seed: nothing to say.
    assert!(
        warnings_of(
            "seeds-noisy",
            "seeds = 3\n[[axis]]\nkey = \"sensor.noise_xy\"\nvalues = [0.005, 0.01]\n"
        )
        .is_empty()
    );
    assert!(
        warnings_of(
            "seeds-one",
            "[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5]\n"
        )
        .is_empty()
    );
    // The command line prints it, and the sweep is still valid.
    let dir = scratch("seeds-cli");
    let f = sweep_file(&dir, "quiet", "seeds = 2\n");
    let o = output_ok(bin().args(["sweep", s(&f), "--dry-run"]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: ") && err.contains("quiet.toml: `seeds`"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("valid; columns:"));
}

// ------------------------------------------------------------------ running

#[test]
fn rows_do_not_depend_on_the_number_of_threads() {
    let plan = plan_of(
        "threads",
        r#"
models = ["kinematic", "dynamic"]
seeds = 2
[[axis]]
key = "duration"
values = [1.5]
[[axis]]
key = "sensor.noise_xy"
values = [0.0, 0.01]
[[axis]]
key = "controller.gains.k1"
values = [0.8, 1.6]
"#,
    )
    .unwrap();
    let one = run_all(&plan, 1);
    let two = run_all(&plan, 2);
    assert_eq!(untimed(&one), untimed(&two));
    assert_eq!(
        one.iter().map(|r| r.run).collect::<Vec<_>>(),
        (0..plan.run_count()).collect::<Vec<_>>()
    );
    // Seeds: the scenario's seed (0) plus the offset; they change noisy runs only.
    let by = |run: u64| &one[run as usize];
    assert_eq!((by(0).seed, by(1).seed), (0, 1));
    assert_eq!(by(0).summary, by(1).summary, "no noise: seeds agree");
    let noisy = plan.run_count() / 2; // variant 2: noise 0.01, k1 0.8, kinematic
    assert_eq!(plan.run_id(noisy).variant, 2);
    assert_ne!(
        by(noisy).summary,
        by(noisy + 1).summary,
        "noise: seeds differ"
    );
}

#[test]
fn a_failing_run_is_recorded_as_an_error_and_the_others_complete() {
    // The twin rejects continuous control; the kinematic plant runs it.
    let plan = plan_of(
        "failing",
        r#"
models = ["kinematic", "dynamic"]
[[axis]]
key = "duration"
values = [1.0]
[[axis]]
key = "controller.rate_hz"
values = [120.0, "continuous"]
"#,
    )
    .unwrap();
    let rows = run_all(&plan, 2);
    assert_eq!(rows.len(), 4);
    let failed: Vec<&Row> = rows.iter().filter(|r| r.status == Status::Error).collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(
        (failed[0].model, failed[0].values[1].as_str()),
        (PlantKind::Twin, Some("continuous"))
    );
    assert!(
        failed[0].error.as_deref().unwrap().contains("continuous"),
        "{:?}",
        failed[0].error
    );
    assert!(failed[0].summary.is_none());
    for r in rows.iter().filter(|r| r.status != Status::Error) {
        let s = r.summary.as_ref().unwrap();
        assert_eq!(s.duration_s, 1.0);
        assert!(r.error.is_none());
        // Not settled in 1 s from the paper's start.
        assert_eq!(r.status, Status::NotSettled);
    }
}

#[test]
fn the_stop_flag_ends_the_sweep_keeping_the_finished_rows() {
    let plan = plan_of(
        "stop",
        "models = [\"kinematic\"]\nseeds = 40\n[[axis]]\nkey = \"duration\"\nvalues = [2.0]\n",
    )
    .unwrap();
    let stop = AtomicBool::new(false);
    let done = AtomicUsize::new(0);
    let progress = |_: &Row| {
        if done.fetch_add(1, Ordering::SeqCst) + 1 == 7 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    let mut rows = Vec::new();
    let stats = sweep::run(
        &plan,
        0..plan.run_count(),
        &RunSettings {
            stop: Some(&stop),
            batch: 4,
            progress: Some(&progress),
            ..Default::default()
        },
        &mut |b| {
            rows.extend(b);
            Ok(())
        },
    )
    .unwrap();
    assert!(stats.interrupted);
    assert!(rows.len() >= 7 && rows.len() < 40, "{}", rows.len());
    assert_eq!(stats.rows as usize, rows.len());
    // Every delivered row is a finished run.
    assert!(
        rows.iter()
            .all(|r| r.summary.as_ref().unwrap().duration_s == 2.0)
    );
}

// ------------------------------------------------------- results on disk

use garcia_twin::studies::sweep::results::{Cell, Record, Schema, TIMING_COLUMNS, meta, read_all};

/// `garcia-twin sweep ARGS…`, asserting success; returns stdout.
fn sweep_cli(args: &[&str]) -> String {
    stdout_of(bin().arg("sweep").args(args))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The rows of a results file with the timing columns blanked.
fn rows_untimed(path: &Path) -> (Schema, Vec<Record>) {
    let (schema, mut rows) = read_all(path).unwrap();
    let timing: Vec<usize> = TIMING_COLUMNS
        .iter()
        .filter_map(|c| schema.index(c))
        .collect();
    for r in &mut rows {
        for &i in &timing {
            r[i] = Cell::Null;
        }
    }
    (schema, rows)
}

fn assert_same_bits(a: &[Record], b: &[Record], names: &[&str]) {
    assert_eq!(a.len(), b.len(), "row counts");
    for (ra, rb) in a.iter().zip(b) {
        for (k, (x, y)) in ra.iter().zip(rb).enumerate() {
            assert!(x.same_bits(y), "run {}: `{}`: {x} vs {y}", ra[0], names[k]);
        }
    }
}

/// A small mixed sweep: both plants, noise seeds, a few gains.
const MIXED: &str = r#"
models = ["kinematic", "dynamic"]
seeds = 2
[[axis]]
key = "duration"
values = [2.0]
[[axis]]
key = "sensor.noise_xy"
values = [0.0, 0.01]
[[axis]]
key = "controller.gains.k2"
values = [1.0, 2.0, 3.0]
"#;

#[test]
fn a_variants_parquet_row_equals_run_json_of_the_same_scenario() {
    let dir = scratch("readback");
    let f = sweep_file(
        &dir,
        "readback",
        r#"
models = ["kinematic", "dynamic"]
seeds = 2
[[axis]]
key = "duration"
values = [9.0]
[[axis]]
key = "physics.friction"
values = [0.3]
[[axis]]
key = "sensor.noise_xy"
values = [0.005]
"#,
    );
    let out = dir.join("out");
    sweep_cli(&[s(&f), "--out", s(&out)]);
    let (schema, rows) = read_all(&out.join("results.parquet")).unwrap();
    assert_eq!(rows.len(), 4);
    let names = schema.names();
    for rec in &rows {
        let run = rec[0].to_string();
        let toml = sweep_cli(&[s(&f), "--show-run", &run]);
        let model = rec[schema.index("model").unwrap()].to_string();
        let sc = dir.join(format!("run{run}.toml"));
        std::fs::write(&sc, &toml).unwrap();
        let o = bin()
            .args(["run", s(&sc), "--model", &model, "--json", "--no-record"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let mut numeric = 0;
        for (k, v) in json.as_object().unwrap() {
            if !(v.is_number() || (v.is_null() && k != "recording")) {
                continue;
            }
            numeric += 1;
            // Every numeric key of run --json is a column…
            let i = schema
                .index(k)
                .unwrap_or_else(|| panic!("`{k}` of run --json is not a column: {names:?}"));
            if TIMING_COLUMNS.contains(&k.as_str()) {
                continue;
            }
            // …and holds the same number, bit for bit.
            match (v.as_f64(), rec[i].as_f64()) {
                (Some(a), Some(b)) => assert_eq!(a.to_bits(), b.to_bits(), "run {run} `{k}`"),
                (None, None) => {}
                (a, b) => panic!("run {run} `{k}`: run --json {a:?}, parquet {b:?}"),
            }
        }
        assert!(numeric >= 18, "{numeric} numeric keys");
        // The twin's keys are there, null for the kinematic plant.
        let slip = rec[schema.index("slip_time_fraction").unwrap()].as_f64();
        assert_eq!(slip.is_some(), model == "dynamic");
        assert_eq!(
            rec[schema.index("seed").unwrap()],
            Cell::U64(json_seed(&toml))
        );
    }
}

fn json_seed(toml: &str) -> u64 {
    let t: toml::Table = toml::from_str(toml).unwrap();
    t["seed"].as_integer().unwrap() as u64
}

#[test]
fn the_union_of_shards_equals_the_unsharded_sweep_bit_for_bit() {
    let dir = scratch("shards");
    let f = sweep_file(&dir, "mixed", MIXED);
    let whole = dir.join("whole");
    let sharded = dir.join("sharded");
    sweep_cli(&[s(&f), "--out", s(&whole), "--threads", "2"]);
    for i in 0..3 {
        sweep_cli(&[
            s(&f),
            "--out",
            s(&sharded),
            "--shard",
            &format!("{i}/3"),
            "--threads",
            "1",
        ]);
        let (_, rows) = read_all(&sharded.join(format!("shard-{i:04}-of-0003.parquet"))).unwrap();
        assert!(
            rows.iter()
                .all(|r| garcia_twin::studies::sweep::results::run_of(r) % 3 == i)
        );
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(sharded.join(format!("shard-{i:04}-of-0003.manifest.json")))
                .unwrap(),
        )
        .unwrap();
        assert_eq!(m["status"], "complete");
        assert_eq!(m["shard"]["index"], i);
    }
    assert!(sweep_cli(&["merge", s(&sharded)]).contains("merged 3 shard(s), 24 runs"));
    let (sa, a) = rows_untimed(&whole.join("results.parquet"));
    let (sb, b) = rows_untimed(&sharded.join("results.parquet"));
    assert_eq!(sa, sb);
    assert_same_bits(&a, &b, &sa.names());
    // The merged manifest and file describe the whole sweep.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sharded.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["total_runs"], 24);
    assert_eq!(m["rows"], 24);
    let r =
        garcia_twin::studies::sweep::results::ResultsReader::open(&sharded.join("results.parquet"))
            .unwrap();
    assert_eq!(r.meta[meta::SHARD], "0/1");
    assert_eq!(r.meta[meta::SPEC_HASH], m["spec_hash"].as_str().unwrap());
}

fn merge_err(dir: &Path) -> String {
    let out = bin().args(["sweep", "merge", s(dir)]).output().unwrap();
    assert!(!out.status.success());
    assert!(!dir.join("results.parquet").exists());
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn merge_detects_a_missing_shard_a_duplicated_run_and_a_spec_mismatch() {
    let dir = scratch("merge");
    let f = sweep_file(&dir, "mixed", MIXED);
    let out = dir.join("out");
    for i in [0, 1, 3] {
        sweep_cli(&[s(&f), "--out", s(&out), "--shard", &format!("{i}/4")]);
    }
    // Shard 2 of 4 is missing: runs 2, 6, 10, …
    let e = merge_err(&out);
    assert!(e.contains("6 of 24 runs are missing (runs 2, 6, 10"), "{e}");
    assert!(e.contains("missing shards of 4: 2"), "{e}");
    assert!(
        e.contains("sbatch --array=2 deploy/slurm/sweep.sbatch") && e.contains("--shards 4"),
        "{e}"
    );
    // A duplicated run: a shard of a 2-way split beside the 4-way one.
    let dup = dir.join("dup");
    std::fs::create_dir_all(&dup).unwrap();
    for i in 0..4 {
        sweep_cli(&[s(&f), "--out", s(&dup), "--shard", &format!("{i}/4")]);
    }
    sweep_cli(&[s(&f), "--out", s(&dup), "--shard", "1/2"]);
    let e = merge_err(&dup);
    assert!(e.contains("run 1 appears twice"), "{e}");
    assert!(
        e.contains("shard-0001-of-0004.parquet") && e.contains("shard-0001-of-0002.parquet"),
        "{e}"
    );
    // A spec mismatch: shard 2 of an edited sweep.
    let edited = sweep_file(&dir, "mixed2", &MIXED.replace("3.0]", "3.5]"));
    sweep_cli(&[s(&edited), "--out", s(&out), "--shard", "2/4"]);
    let e = merge_err(&out);
    assert!(e.contains("spec mismatch"), "{e}");
    assert!(e.contains("cannot be merged"), "{e}");
}

/// Rewrite the footer of a results file as if another version of
/// garcia-twin had written it (same rows, same columns).
fn stamp_version(path: &Path, version: &str) {
    let r = garcia_twin::studies::sweep::results::ResultsReader::open(path).unwrap();
    let kv: Vec<(String, String)> = r
        .meta
        .iter()
        .filter(|(k, _)| k.as_str() != meta::COMPLETE)
        .map(|(k, v)| {
            let v = if k == meta::VERSION { version } else { v };
            (k.clone(), v.to_string())
        })
        .collect();
    let complete = r.meta[meta::COMPLETE].clone();
    let (schema, rows) = read_all(path).unwrap();
    let kv: Vec<(&str, String)> = kv.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let mut w = garcia_twin::studies::sweep::results::ResultsWriter::create(
        path,
        schema,
        &kv,
        rows.len() as u64,
    )
    .unwrap();
    for rec in rows {
        w.push(rec).unwrap();
    }
    w.finish(&[(meta::COMPLETE, complete)]).unwrap();
    let back = garcia_twin::studies::sweep::results::ResultsReader::open(path).unwrap();
    assert_eq!(back.meta[meta::VERSION], version);
}

#[test]
fn merge_and_resume_refuse_results_written_by_another_version() {
    let dir = scratch("version");
    let f = sweep_file(
        &dir,
        "v",
        "models = [\"kinematic\"]\n[[axis]]\nkey = \"duration\"\nvalues = [1.0, 2.0, 3.0]\n",
    );
    let ours = env!("CARGO_PKG_VERSION");
    // Shards of one sweep, one of them from another version: no merge.
    let out = dir.join("shards");
    for i in 0..2 {
        sweep_cli(&[s(&f), "--out", s(&out), "--shard", &format!("{i}/2")]);
    }
    let shard1 = out.join("shard-0001-of-0002.parquet");
    stamp_version(&shard1, "0.0.1-old");
    let e = merge_err(&out);
    assert!(e.contains("version mismatch"), "{e}");
    assert!(
        e.contains("shard-0001-of-0002.parquet was written by garcia-twin 0.0.1-old")
            && e.contains(&format!("this is garcia-twin {ours}")),
        "{e}"
    );
    // Stamped back with this version, the same shards merge.
    stamp_version(&shard1, ours);
    assert!(sweep_cli(&["merge", s(&out)]).contains("merged 2 shard(s), 3 runs"));

    // Results of another version are not resumed: neither a finished file
    // nor an interrupted one.
    let whole = dir.join("whole");
    sweep_cli(&[s(&f), "--out", s(&whole)]);
    let results = whole.join("results.parquet");
    stamp_version(&results, "0.0.1-old");
    let e = fails_with(
        bin().args(["sweep", s(&f), "--out", s(&whole), "--resume"]),
        "was written by garcia-twin 0.0.1-old",
    );
    assert!(e.contains("run without --resume"), "{e}");
    let partial = whole.join("results.partial.parquet");
    std::fs::rename(&results, &partial).unwrap();
    fails_with(
        bin().args(["sweep", s(&f), "--out", s(&whole), "--resume"]),
        "results.partial.parquet was written by garcia-twin 0.0.1-old",
    );
    assert!(partial.exists(), "a refused resume leaves the file alone");
    // Without --resume the sweep replaces them.
    sweep_cli(&[s(&f), "--out", s(&whole)]);
    let r = garcia_twin::studies::sweep::results::ResultsReader::open(&results).unwrap();
    assert_eq!(r.meta[meta::VERSION], ours);
    assert!(!partial.exists());
}

#[test]
fn a_bad_sweep_runs_nothing_and_writes_nothing() {
    let dir = scratch("bad-cli");
    let f = sweep_file(
        &dir,
        "bad",
        "[[axis]]\nkey = \"controller.gains.k1\"\nvalues = [1.0, 0.0]\n",
    );
    let out = dir.join("out");
    let o = bin()
        .args(["sweep", s(&f), "--out", s(&out)])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("axis `controller.gains.k1`, variant 1") && e.contains("must be > 0"),
        "{e}"
    );
    assert!(
        !out.exists(),
        "nothing is written before the sweep is valid"
    );
}

// ------------------------------------------------- SIGTERM, resume, records

#[test]
fn sigterm_to_run_leaves_a_recording_with_a_valid_footer_and_a_non_zero_exit() {
    let dir = scratch("sigterm-run");
    let rrd = dir.join("long.rrd");
    let (status, err) = signal_when(
        bin().args(["run", "--duration", "3000", "--out", s(&rrd)]),
        "TERM",
        |_| std::fs::metadata(&rrd).is_ok_and(|m| m.len() > 1_000_000),
    );
    assert_eq!(status.code(), Some(130), "{err:?}");
    // Stopped well into the run (the recording had passed 1 MB), long before its end.
    let t: f64 = err
        .iter()
        .find_map(|l| l.strip_prefix("interrupted at t = "))
        .and_then(|t| t.trim_end_matches(" s").parse().ok())
        .unwrap_or_else(|| panic!("{err:?}"));
    assert!(t > 5.0 && t < 3000.0, "t = {t}");
    let bytes = std::fs::read(&rrd).unwrap();
    assert!(
        garcia_twin::io::rrd::has_valid_footer(&bytes),
        "{} bytes without a valid footer",
        bytes.len()
    );
}

#[test]
fn sigterm_keeps_a_readable_parquet_and_resume_gives_the_uninterrupted_results() {
    let dir = scratch("sigterm-sweep");
    let f = sweep_file(
        &dir,
        "long",
        r#"
seeds = 6
[[axis]]
key = "duration"
values = [15.0]
[[axis]]
key = "sensor.noise_xy"
values = [0.0, 0.005]
[[axis]]
key = "controller.gains.k1"
values = [0.8, 1.2, 1.6, 2.0, 2.4]
"#,
    );
    let out = dir.join("out");
    let (status, err) = signal_when(
        bin().args([
            "sweep",
            s(&f),
            "--out",
            s(&out),
            "--threads",
            "2",
            "--progress-every",
            "0.05",
        ]),
        "TERM",
        |lines| {
            lines
                .iter()
                .any(|l| l.contains(" runs (") && !l.contains(": 0/") && !l.contains(": 1/"))
        },
    );
    // A plain progress line, since stderr is not a terminal.
    assert!(
        err.iter()
            .any(|l| l.starts_with("sweep long: ") && l.contains("runs/s, ETA")),
        "{err:?}"
    );
    assert_eq!(status.code(), Some(130), "{err:?}");
    assert!(
        !out.join("results.parquet").exists(),
        "nothing looks finished"
    );
    let partial = out.join("results.partial.parquet");
    let (_, kept) = read_all(&partial).unwrap();
    assert!(
        !kept.is_empty() && kept.len() < 60,
        "{} rows kept",
        kept.len()
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "interrupted");
    assert_eq!(m["rows"], kept.len());
    // Resume, and compare with a sweep that was never stopped.
    let resumed = sweep_cli(&[s(&f), "--out", s(&out), "--resume"]);
    assert!(
        resumed.contains(&format!("resumed: {} run(s) already done", kept.len())),
        "{resumed}"
    );
    assert!(!partial.exists());
    let clean = dir.join("clean");
    sweep_cli(&[s(&f), "--out", s(&clean)]);
    let (sa, a) = rows_untimed(&out.join("results.parquet"));
    let (sb, b) = rows_untimed(&clean.join("results.parquet"));
    assert_eq!(sa, sb);
    assert_same_bits(&a, &b, &sa.names());
    // A resume of a finished sweep runs nothing.
    let again = sweep_cli(&[s(&f), "--out", s(&out), "--resume"]);
    assert!(again.contains("0 run(s) in"), "{again}");
    // A resume of another sweep into the same directory is refused.
    let other = sweep_file(
        &dir,
        "other",
        "[[axis]]\nkey = \"duration\"\nvalues = [1.0]\n",
    );
    let o = bin()
        .args(["sweep", s(&other), "--out", s(&out), "--resume"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("holds results of a different sweep"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A PID that no process has: a child that has exited and been reaped.
fn dead_pid() -> u32 {
    let mut c = std::process::Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    assert!(!garcia_twin::io::atomic_file::process_alive(pid));
    pid
}

/// A sweep killed with SIGKILL (Slurm's after its grace period, the OOM
/// killer) cannot clean up: its results' temporary stays. `--resume` removes
/// it, and every temporary of the shard's files whose writer is gone, but
/// not one whose writer is alive, nor another shard's.
#[test]
fn resume_removes_the_temporaries_of_a_killed_sweep_but_not_live_ones() {
    let dir = scratch("sigkill-sweep");
    let f = sweep_file(
        &dir,
        "killed",
        r#"
seeds = 4
[[axis]]
key = "duration"
values = [15.0]
[[axis]]
key = "controller.gains.k1"
values = [0.8, 1.2, 1.6, 2.0]
"#,
    );
    let out = dir.join("out");
    let results_temp = |_: &[String]| {
        temporaries(&out)
            .iter()
            .any(|n| n.starts_with(".results.partial.parquet.partial-"))
    };
    let (status, err) = signal_when(
        bin().args(["sweep", s(&f), "--out", s(&out), "--threads", "1"]),
        "KILL",
        results_temp,
    );
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(9), "{err:?}");
    let left = temporaries(&out);
    assert!(
        left.iter()
            .any(|n| n.starts_with(".results.partial.parquet.partial-")),
        "{left:?}"
    );
    // Beside it: a temporary of a writer that is alive (this test process),
    // one of a dead writer in the recordings, and another shard's.
    let live = out.join(format!(
        ".results.partial.parquet.partial-{}",
        std::process::id()
    ));
    std::fs::write(&live, "").unwrap();
    let dead = dead_pid();
    let rec_dir = out.join("recordings");
    std::fs::create_dir_all(&rec_dir).unwrap();
    let dead_recording = rec_dir.join(format!(".run-000003-dynamic.rrd.partial-{dead}"));
    std::fs::write(&dead_recording, "").unwrap();
    let other_shard = out.join(format!(".shard-0001-of-0002.parquet.partial-{dead}"));
    std::fs::write(&other_shard, "").unwrap();

    let o = output_ok(bin().args(["sweep", s(&f), "--out", s(&out), "--resume"]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(out.join("results.parquet").is_file());
    assert_eq!(rows_untimed(&out.join("results.parquet")).1.len(), 16);
    let mut expected = vec![
        live.file_name().unwrap().to_string_lossy().into_owned(),
        other_shard
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned(),
    ];
    expected.sort();
    assert_eq!(temporaries(&out), expected, "{err}");
    assert!(temporaries(&rec_dir).is_empty());
    for l in &left {
        assert!(
            err.contains(&format!("removed {}", out.join(l).display())),
            "{l}: {err}"
        );
    }
}

/// `sbatch deploy/slurm/sweep.sbatch …` as the docs say it: the task finds
/// `garcia-twin` as $GARCIA_TWIN, on PATH, or as the checkout's release build
/// under $SLURM_SUBMIT_DIR, and without any of them fails at once with one
/// line saying how to get the binary. Runs the script without Slurm, with a
/// fake environment and a fake binary that records its arguments.
#[test]
fn the_sbatch_script_finds_the_binary_or_says_how_to_build_it() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("sbatch-bin");
    let bash = ["/bin/bash", "/usr/bin/bash"]
        .into_iter()
        .find(|b| Path::new(b).exists())
        .expect("bash");
    let script = root().join("deploy/slurm/sweep.sbatch");
    // A fake garcia-twin that writes its arguments, one a line, to $ARGS_FILE.
    let fake = |path: &Path| {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(
            path,
            "#!/bin/sh\nfor a in \"$0\" \"$@\"; do printf '%s\\n' \"$a\"; done > \"$ARGS_FILE\"\n",
        )
        .unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
    };
    // An empty PATH: only the shell's builtins (and no garcia-twin).
    let empty = dir.join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    let args_file = dir.join("args.txt");
    let task = |submit: &Path, env: &[(&str, &Path)]| {
        let _ = std::fs::remove_file(&args_file);
        let mut c = std::process::Command::new(bash);
        c.env_clear()
            .env("PATH", &empty)
            .env("SLURM_SUBMIT_DIR", submit)
            .env("SLURM_CPUS_PER_TASK", "3")
            .env("ARGS_FILE", &args_file)
            .current_dir(&dir)
            .arg(&script)
            .args(["sweeps/x.toml", "out/x", "--shards", "4"]);
        for (k, v) in env {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        let args = std::fs::read_to_string(&args_file).ok();
        (o, args)
    };
    let expected_args = |bin: &Path| {
        format!(
            "{}\nsweep\nsweeps/x.toml\n--out\nout/x\n--shard\nauto\n--threads\n3\n--resume\n--shards\n4\n",
            bin.display()
        )
    };

    // Nothing anywhere: one line on stderr naming both ways to get the binary.
    let bare = dir.join("bare-checkout");
    std::fs::create_dir_all(&bare).unwrap();
    let (o, args) = task(&bare, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(127), "{err}");
    assert!(args.is_none(), "nothing ran");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for needle in [
        "cargo install --path .",
        "cargo build --release",
        "GARCIA_TWIN",
        &bare
            .join("target/release/garcia-twin")
            .display()
            .to_string(),
    ] {
        assert!(err.contains(needle), "`{needle}` missing: {err}");
    }
    assert!(!err.contains("not found"), "{err}");

    // The checkout's release build, found through SLURM_SUBMIT_DIR.
    let checkout = dir.join("checkout");
    let built = checkout.join("target/release/garcia-twin");
    fake(&built);
    let (o, args) = task(&checkout, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(args.as_deref(), Some(expected_args(&built).as_str()));

    // One on PATH comes before the checkout's; GARCIA_TWIN before both.
    let bin_dir = dir.join("bin");
    let on_path = bin_dir.join("garcia-twin");
    fake(&on_path);
    let (o, args) = task(&checkout, &[("PATH", &bin_dir)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(args.as_deref(), Some(expected_args(&on_path).as_str()));
    let chosen = dir.join("chosen/garcia-twin");
    fake(&chosen);
    let (o, args) = task(&checkout, &[("PATH", &bin_dir), ("GARCIA_TWIN", &chosen)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(args.as_deref(), Some(expected_args(&chosen).as_str()));
    // A GARCIA_TWIN that is not there fails at once too, naming it.
    let missing = dir.join("missing/garcia-twin");
    let (o, args) = task(&checkout, &[("GARCIA_TWIN", &missing)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(127), "{err}");
    assert!(args.is_none());
    assert!(
        err.contains(&format!("GARCIA_TWIN={}", missing.display())),
        "{err}"
    );
}

#[test]
fn record_failed_writes_recordings_of_exactly_the_runs_that_did_not_settle() {
    let dir = scratch("record");
    let f = sweep_file(
        &dir,
        "rec",
        "models = [\"kinematic\"]\nseeds = 2\n[[axis]]\nkey = \"duration\"\nvalues = [3.0, 9.0]\n",
    );
    let out = dir.join("out");
    sweep_cli(&[s(&f), "--out", s(&out), "--record", "failed"]);
    let (schema, rows) = read_all(&out.join("results.parquet")).unwrap();
    let st = schema.index("status").unwrap();
    let failed: Vec<u64> = rows
        .iter()
        .filter(|r| r[st].as_str() != Some("ok"))
        .map(garcia_twin::studies::sweep::results::run_of)
        .collect();
    // 3 s is too short to settle from the paper's start, 9 s is not.
    assert_eq!(failed, [0, 1]);
    let mut files: Vec<String> = std::fs::read_dir(out.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        ["run-000000-kinematic.rrd", "run-000001-kinematic.rrd"]
    );
    for name in &files {
        let p = out.join("recordings").join(name);
        assert!(garcia_twin::io::rrd::has_valid_footer(
            &std::fs::read(&p).unwrap()
        ));
        let rb = garcia_twin::io::rrd::read_back(&p).unwrap();
        // Every controller update of the 3 s run is in the recording.
        assert_eq!(rb.last_sim_time(), Some(3_000_000_000), "{name}");
    }
    // A new sweep into the same directory leaves no recording of the old one.
    let f2 = sweep_file(
        &dir,
        "rec",
        "models = [\"kinematic\"]\nseeds = 2\n[[axis]]\nkey = \"duration\"\nvalues = [9.0, 3.0]\n",
    );
    sweep_cli(&[s(&f2), "--out", s(&out), "--record", "failed"]);
    let mut files: Vec<String> = std::fs::read_dir(out.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        ["run-000002-kinematic.rrd", "run-000003-kinematic.rrd"]
    );
}

// ------------------------------------------------------------------ plots

#[test]
fn plots_mark_cells_without_a_settled_run_and_draw_text_in_png() {
    let dir = scratch("plot");
    let f = sweep_file(
        &dir,
        "plot",
        r#"
models = ["kinematic", "dynamic"]
[[axis]]
key = "controller.gains.k1"
values = [0.8, 1.6, 2.4]
[[axis]]
key = "duration"
values = [4.0, 9.0]
"#,
    );
    let out = dir.join("out");
    sweep_cli(&[s(&f), "--out", s(&out)]);
    let results = out.join("results.parquet");
    // The oracle: cells (k1, duration) of the kinematic model without an `ok` run.
    let (schema, rows) = read_all(&results).unwrap();
    let col = |n: &str| schema.index(n).unwrap();
    let mut cells = std::collections::BTreeMap::<String, bool>::new();
    for r in rows
        .iter()
        .filter(|r| r[col("model")].as_str() == Some("kinematic"))
    {
        let key = format!("{} {}", r[col("controller.gains.k1")], r[col("duration")]);
        *cells.entry(key).or_default() |= r[col("status")].as_str() == Some("ok");
    }
    let unsettled = cells.values().filter(|ok| !**ok).count();
    assert!(unsettled > 0 && unsettled < cells.len(), "{cells:?}");

    let svg = dir.join("heat.svg");
    let stdout = sweep_cli(&[
        "plot",
        s(&results),
        "--x",
        "controller.gains.k1",
        "--y",
        "duration",
        "--metric",
        "settling_time_s",
        "--model",
        "kinematic",
        "--out",
        s(&svg),
    ]);
    assert!(stdout.contains("figure written"), "{stdout}");
    let text = std::fs::read_to_string(&svg).unwrap();
    // One grey cell per cell without a settled run, none painted as a number.
    assert_eq!(text.matches("fill=\"#CDCDCD\"").count(), unsettled);
    for label in [
        "settling_time_s",
        "controller.gains.k1",
        "duration",
        "no run settled",
    ] {
        assert!(text.contains(label), "{label} missing from the SVG");
    }

    // One axis, PNG: a line per model, text set in the bundled font.
    let png_file = dir.join("line.png");
    sweep_cli(&[
        "plot",
        s(&results),
        "--x",
        "controller.gains.k1",
        "--metric",
        "settled_fraction",
        "--out",
        s(&png_file),
    ]);
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png_file).unwrap(),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (960, 640));
    let px = |x: u32, y: u32| {
        let i = ((y * info.width + x) * 3) as usize;
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    // The title is text: dark pixels in the top band, centred.
    let dark = (300..660)
        .flat_map(|x| (4..40).map(move |y| (x, y)))
        .filter(|&(x, y)| px(x, y).iter().all(|&c| c < 80))
        .count();
    assert!(dark > 100, "no title text in the PNG ({dark} dark pixels)");

    // No axis: a histogram per model, from the settled runs.
    let hist = dir.join("hist.svg");
    sweep_cli(&[
        "plot",
        s(&results),
        "--metric",
        "settling_time_s",
        "--out",
        s(&hist),
    ]);
    let text = std::fs::read_to_string(&hist).unwrap();
    let settled = |m: &str| {
        rows.iter()
            .filter(|r| {
                r[col("model")].as_str() == Some(m) && r[col("status")].as_str() == Some("ok")
            })
            .count()
    };
    for m in ["kinematic", "dynamic"] {
        let label = format!("{m}: {} of {} settled", settled(m), rows.len() / 2);
        assert!(text.contains(&label), "{label} missing from the histogram");
    }

    // A metric or an axis that is not a column is a clear error naming the
    // file, the flag and the column, with the nearest columns.
    let e = fails_with(
        bin().args([
            "sweep",
            "plot",
            s(&results),
            "--x",
            "duration",
            "--metric",
            "setling_time_s",
        ]),
        "did you mean `settling_time_s`?",
    );
    assert!(
        e.contains(&format!(
            "{}: `--metric`: no column `setling_time_s`",
            results.display()
        )),
        "{e}"
    );
    let e = fails_with(
        bin().args([
            "sweep",
            "plot",
            s(&results),
            "--x",
            "controller.gains.k",
            "--metric",
            "settling_time_s",
        ]),
        "`--x`: no column `controller.gains.k` in the results; did you mean `controller.gains.k1`?",
    );
    assert!(!e.contains("panicked"), "{e}");
    assert!(
        !out.join("settling_time_s-controller.gains.k.svg").exists(),
        "no figure for a bad column"
    );
}

// ------------------------------------------------------------------ Slurm

/// Set by .ci/run: a Slurm cluster that cannot start fails the test instead of skipping it.
const REQUIRE_SLURM: &str = "GARCIA_TWIN_REQUIRE_SLURM";

#[test]
fn a_slurm_job_array_of_four_shards_merges_to_the_unsharded_results() {
    let required = std::env::var(REQUIRE_SLURM).is_ok_and(|v| v == "1");
    let skip = |why: String| {
        assert!(!required, "{REQUIRE_SLURM}=1 but {why}");
        // Straight to the process's stderr: the test harness captures
        // `eprintln!` of a passing test, which would make the skip silent.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED a_slurm_job_array_of_four_shards_merges_to_the_unsharded_results: {why}. \
             .ci/run installs and starts a single-node cluster (deploy/slurm/local-cluster.sh start) \
             and sets {REQUIRE_SLURM}=1, which makes this a failure instead."
        );
    };
    let has_sbatch = std::process::Command::new("sbatch")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_sbatch && !required {
        return skip("Slurm is not installed (no `sbatch` on PATH)".into());
    }
    let start = std::process::Command::new(root().join("deploy/slurm/local-cluster.sh"))
        .arg("start")
        .output()
        .unwrap();
    if !start.status.success() {
        return skip(format!(
            "deploy/slurm/local-cluster.sh start failed: {}",
            String::from_utf8_lossy(&start.stderr).trim()
        ));
    }

    let dir = scratch("slurm");
    let f = sweep_file(&dir, "mixed", MIXED);
    let whole = dir.join("whole");
    sweep_cli(&[s(&f), "--out", s(&whole)]);
    let out = dir.join("cluster");
    std::fs::create_dir_all(&out).unwrap();
    let submit = std::process::Command::new("timeout")
        .args([
            "600",
            "sbatch",
            "--wait",
            "--array=0-3",
            "--cpus-per-task=1",
        ])
        .arg(format!("--output={}/slurm-%A_%a.out", s(&out)))
        .arg(root().join("deploy/slurm/sweep.sbatch"))
        .args([s(&f), s(&out)])
        .env("GARCIA_TWIN", env!("CARGO_BIN_EXE_garcia-twin"))
        .output()
        .unwrap();
    let logs: String = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    assert!(
        submit.status.success(),
        "sbatch --wait: {}{}\n{logs}",
        String::from_utf8_lossy(&submit.stdout),
        String::from_utf8_lossy(&submit.stderr)
    );
    // Each shard ran as its own task of the array.
    for i in 0..4 {
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("shard-{i:04}-of-0004.manifest.json")))
                .unwrap(),
        )
        .unwrap();
        assert_eq!(m["status"], "complete");
        assert_eq!(m["scheduler"]["SLURM_ARRAY_TASK_ID"], i.to_string(), "{m}");
        assert_eq!(m["threads"], 1);
    }
    sweep_cli(&["merge", s(&out)]);
    let (sa, a) = rows_untimed(&whole.join("results.parquet"));
    let (sb, b) = rows_untimed(&out.join("results.parquet"));
    assert_eq!(sa, sb);
    assert_same_bits(&a, &b, &sa.names());
}

#[test]
fn the_shipped_sweeps_are_valid_and_have_their_documented_sizes() {
    let sizes = [
        ("gains", 64),
        ("robustness", 224),
        ("region_of_attraction", 324),
        ("cpme_monte_carlo", 2000),
        ("paper_settling", 72),
    ];
    for (name, runs) in sizes {
        let plan = Plan::expand(Spec::load(&root().join(format!("sweeps/{name}.toml"))).unwrap())
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(plan.run_count(), runs, "{name}");
        assert_eq!(plan.spec.name, name);
        // A shipped Monte Carlo has a noise source for its seeds to vary.
        assert!(plan.warnings().is_empty(), "{name}: {:?}", plan.warnings());
    }
    // Fleet sweeps (a base with [[robots]]), planned as the command plans
    // them: one fleet run per point of the full grid of their axes.
    let fleet_sizes = [("fleet_coordination", 54)];
    for (name, runs) in fleet_sizes {
        let spec = Spec::load(&root().join(format!("sweeps/{name}.toml"))).unwrap();
        assert!(fleet_sweep::is_fleet_sweep(&spec), "{name}");
        assert_eq!(fleet_sweep::point_count(&spec), runs as u128, "{name}");
        let sweep = FleetSweep::of(&spec).unwrap_or_else(|e| panic!("{e:#}"));
        assert_eq!(sweep.points.len(), runs, "{name}");
        assert_eq!(sweep.name, name);
        // Every point is a distinct combination of the axes' values.
        let mut seen: Vec<String> = (0..runs).map(|i| sweep.describe(i)).collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), runs, "{name}: repeated points");
    }
    let n = std::fs::read_dir(root().join("sweeps")).unwrap().count();
    assert_eq!(
        n,
        sizes.len() + fleet_sizes.len(),
        "a sweep in sweeps/ that this test does not know"
    );
}

// ------------------------------------------- sizes, limits and hostile input

use garcia_twin::studies::sweep::{Check, Limits};

/// Run `cmd`, killing it and failing if it has not ended after `secs` (a hang
/// guard, far above what the command needs).
fn output_within(cmd: &mut std::process::Command, secs: u64) -> std::process::Output {
    use std::process::Stdio;
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() >= secs {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{cmd:?} did not end within {secs} s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// A plan of `body` (over the paper scenario) with these limits.
fn plan_with(name: &str, body: &str, max_runs: u64, check: Check) -> Result<Plan, SweepError> {
    let dir = scratch(name);
    Plan::expand_with(
        Spec::load(&sweep_file(&dir, name, body))?,
        Limits { max_runs, check },
    )
}

/// Nine axes of ten values: 10⁹ variants.
fn billion_body() -> String {
    let keys = [
        "controller.gains.k1",
        "controller.gains.k2",
        "physics.friction",
        "initial.x",
        "initial.y",
        "initial.psi",
        "sensor.latency",
        "sensor.noise_xy",
        "duration",
    ];
    keys.iter()
        .map(|k| format!("[[axis]]\nkey = \"{k}\"\nlinspace = [0.5, 0.9, 10]\n"))
        .collect()
}

#[test]
fn a_dry_run_of_a_billion_runs_is_sized_without_expanding_it() {
    let dir = scratch("billion");
    let f = sweep_file(&dir, "billion", &billion_body());
    // Past the default limit: refused at once, with the size and the flag.
    let o = output_within(bin().args(["sweep", s(&f), "--dry-run"]), 60);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("billion.toml")
            && e.contains("1e9 runs (1e9 variant(s) × 1 model(s) × 1 seed(s))")
            && e.contains("limit of 1000000 runs")
            && e.contains("--max-runs"),
        "{e}"
    );
    // With the limit raised, the dry run sizes it and checks its probes.
    let o = output_within(
        bin().args(["sweep", s(&f), "--dry-run", "--max-runs", "1000000000"]),
        60,
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains("= 1e9 runs"), "{out}");
    // The first variant and both ends of each of the 9 linspaces.
    assert!(out.contains("checked: 10 of 1e9 variants"), "{out}");
    // In the library: the last variant is computed, not stored.
    let plan = plan_with("billion-lib", &billion_body(), 1_000_000_000, Check::Probes).unwrap();
    assert_eq!(plan.run_count(), 1_000_000_000);
    assert_eq!(plan.checked(), (10, false));
    let last = plan.variant(999_999_999).values;
    assert!(last.iter().all(|v| value_f(v) == 0.9), "{last:?}");
}

#[test]
fn huge_designs_are_refused_by_their_size_and_never_allocated() {
    let random = |design: &str, samples: &str| {
        format!(
            "design = \"{design}\"\nsamples = {samples}\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.1, 0.9]\n"
        )
    };
    for design in ["random", "latin_hypercube"] {
        // Was: a panic in raw_vec (capacity overflow).
        let e = plan_of(
            &format!("huge-{design}"),
            &random(design, "9223372036854775807"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("9.223372036854775807e18 runs") && e.contains("or raise the limit"),
            "{e}"
        );
        // Was: "memory allocation of 8000000000 bytes failed" (an abort).
        let e = plan_of(&format!("giga-{design}"), &random(design, "1000000000"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("1e9 runs"), "{e}");
        // Allowed, it costs what a small one does: points are computed by index.
        let plan = plan_with(
            &format!("huge-ok-{design}"),
            &random(design, "9223372036854775807"),
            u64::MAX,
            Check::Probes,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(plan.variant_count(), i64::MAX as usize);
        for v in [0, 12345, i64::MAX as usize - 1] {
            let x = value_f(&plan.variant(v).values[0]);
            assert!((0.1..0.9).contains(&x), "{design} variant {v}: {x}");
        }
    }
    let lin = "[[axis]]\nkey = \"physics.friction\"\nlinspace = [0.1, 0.5, 1000000000]\n";
    let e = plan_of("giga-linspace", lin).unwrap_err().to_string();
    assert!(
        e.contains("1e9 runs") && e.contains("limit of 1000000 runs"),
        "{e}"
    );
    let plan = plan_with("giga-linspace-ok", lin, 1_000_000_000, Check::Probes).unwrap();
    assert_eq!(value_f(&plan.variant(999_999_999).values[0]), 0.5);
    assert!((value_f(&plan.variant(499_999_999).values[0]) - 0.3).abs() < 1e-9);
}

#[test]
fn max_runs_refuses_a_sweep_past_it_and_is_documented_in_help() {
    let dir = scratch("max-runs");
    let f = sweep_file(
        &dir,
        "twelve",
        "seeds = 4\n[[axis]]\nkey = \"sensor.noise_xy\"\nvalues = [0.001, 0.002, 0.003]\n",
    );
    let out = dir.join("out");
    let o = output_within(
        bin().args(["sweep", s(&f), "--max-runs", "11", "--out", s(&out)]),
        60,
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("twelve.toml: the sweep has 12 runs (3 variant(s) × 1 model(s) × 4 seed(s)), more than the limit of 11 runs"),
        "{e}"
    );
    assert!(!out.exists(), "nothing is written");
    let o = output_ok(bin().args(["sweep", s(&f), "--max-runs", "12", "--dry-run"]));
    let so = String::from_utf8_lossy(&o.stdout);
    assert!(
        so.contains("= 12 runs") && so.contains("checked: all 3 variant(s)"),
        "{so}"
    );
    let o = output_within(
        bin().args(["sweep", s(&f), "--max-runs", "0", "--dry-run"]),
        60,
    );
    assert_eq!(o.status.code(), Some(2), "clap refuses 0");
    let help = stdout_of(bin().args(["sweep", "--help"]));
    assert!(
        help.contains("--max-runs <N>") && help.contains("1000000"),
        "{help}"
    );
}

#[test]
fn spaces_and_ranges_take_exactly_their_numbers() {
    let e = bad(
        "four",
        "[[axis]]\nkey = \"physics.friction\"\nlinspace = [0.1, 0.5, 3, 4]\n",
    );
    assert!(
        e.contains("four.toml: axis `physics.friction`: `linspace` must be a list of 3 numbers [start, stop, count], got [0.1, 0.5, 3, 4]"),
        "{e}"
    );
    let e = bad(
        "three",
        "design = \"random\"\nsamples = 4\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.1, 0.3, 0.5]\n",
    );
    assert!(
        e.contains("three.toml: axis `physics.friction`: `range` must be a list of 2 numbers [lo, hi], got [0.1, 0.3, 0.5]"),
        "{e}"
    );
    let e = bad(
        "two",
        "[[axis]]\nkey = \"physics.friction\"\nlogspace = [0.1, 0.5]\n",
    );
    assert!(e.contains("`logspace` must be a list of 3 numbers"), "{e}");
    let e = bad(
        "frac",
        "[[axis]]\nkey = \"physics.friction\"\nlinspace = [0.1, 0.5, 2.5]\n",
    );
    assert!(
        e.contains("`linspace`: the count (its third number) must be a whole number ≥ 1, got 2.5"),
        "{e}"
    );
}

#[test]
fn a_sweep_name_is_one_folder_name() {
    for name in [
        "..",
        ".",
        "",
        " ",
        "a/b",
        "../x",
        "a\\\\b",
        "a\\u0000b",
        "a\\nb",
    ] {
        let e = bad("named", &format!("name = \"{name}\"\n"));
        assert!(
            e.contains("named.toml: `name` must be one folder name"),
            "{name}: {e}"
        );
    }
    // Through the command line: refused, and nothing written beside out/sweeps.
    let dir = scratch("dotdot");
    let f = sweep_file(&dir, "dotdot", "name = \"..\"\n");
    let o = output_within(bin().current_dir(&dir).args(["sweep", s(&f)]), 60);
    assert_eq!(o.status.code(), Some(1));
    assert!(!dir.join("out/results.parquet").exists());
    assert!(!dir.join("out").exists());
    assert!(plan_of("fine-name", "name = \"gains v2\"\n").is_ok());
}

#[test]
fn wrong_types_in_a_sweep_file_read_in_plain_words() {
    let cases = [
        ("seeds = -1\n", "`seeds` must be a whole number ≥ 1, got -1"),
        ("seeds = 0\n", "`seeds` must be a whole number ≥ 1, got 0"),
        (
            "seeds = 2.5\n",
            "`seeds` must be a whole number ≥ 1, got 2.5",
        ),
        (
            "seeds = \"4\"\n",
            "`seeds` must be a whole number ≥ 1, got \"4\"",
        ),
        (
            "seeds = 9223372036854775807\n",
            "`seeds` must be a whole number ≥ 1, at most 4.294967295e9, got 9.223372036854775807e18",
        ),
        (
            "design = \"random\"\nsamples = -1\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.1, 0.9]\n",
            "`samples` must be a whole number ≥ 1, got -1",
        ),
        (
            "design = \"random\"\nsamples = 4\nseed = -1\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.1, 0.9]\n",
            "`seed` must be a whole number ≥ 0, got -1",
        ),
        (
            "settle_tol = \"a\"\n",
            "`settle_tol` must be a number > 0 [m], got \"a\"",
        ),
        (
            "settle_tol = nan\n",
            "`settle_tol` must be a number > 0 [m], got nan",
        ),
        (
            "models = \"dynamic\"\n",
            "`models` must be a list of model names",
        ),
        ("models = [1]\n", "`models`: unknown model 1"),
        (
            "design = 3\n",
            "`design` must be one of \"grid\", \"random\", \"latin_hypercube\", \"posterior\", got 3",
        ),
        (
            "description = 1e308\n",
            "`description` must be text in quotes, got 1e308",
        ),
        (
            "axis = 5\n",
            "`axis` must be a list of [[axis]] tables, got 5",
        ),
        (
            "[[axis]]\nkey = 1\nvalues = [1]\n",
            "`axis[0].key` must be a dot path",
        ),
        (
            "[[axis]]\nkey = \"physics.friction\"\nvalues = 0.5\n",
            "axis `physics.friction`: `values` must be a list of values",
        ),
        (
            "design = \"random\"\nsamples = 4\n[[axis]]\nkey = \"physics.friction\"\nrange = [0.1, 0.9]\nlog = 1\n",
            "`log` must be true or false, got 1",
        ),
        (
            "[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5]\nzpi = \"a\"\n",
            "did you mean `zip`?",
        ),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let e = bad(&format!("types{i}"), body);
        assert!(
            e.contains(&format!("types{i}.toml")) && e.contains(want),
            "{body}: {e}"
        );
        assert_eq!(rust_type_words(&e), Vec::<&str>::new(), "{e}");
    }
}

#[test]
fn absurd_axis_values_are_refused_before_anything_runs() {
    // The scenario's own checks, on every listed value (a dry run of any size).
    let e = bad(
        "nan-value",
        "[[axis]]\nkey = \"physics.friction\"\nvalues = [0.5, nan]\n",
    );
    assert!(
        e.contains("axis `physics.friction`, variant 1") && e.contains("nan"),
        "{e}"
    );
    // A span past the largest number: its middle values would be NaN.
    let e = bad(
        "span",
        "[[axis]]\nkey = \"initial.x\"\nlinspace = [-1e308, 1e308, 3]\n",
    );
    assert!(
        e.contains("axis `initial.x`: `linspace`: the span from -1e308 to 1e308 is too large"),
        "{e}"
    );
    let e = bad(
        "span-range",
        "design = \"random\"\nsamples = 3\n[[axis]]\nkey = \"initial.x\"\nrange = [-1e308, 1e308]\n",
    );
    assert!(e.contains("`range`: the span"), "{e}");
    let e = bad(
        "inf",
        "[[axis]]\nkey = \"initial.x\"\nlinspace = [0, inf, 3]\n",
    );
    assert!(e.contains("`linspace`: inf is not a finite number"), "{e}");
    // A large sweep's dry run checks the far end of a linspace (k1 ends at -1).
    let body = "[[axis]]\nkey = \"controller.gains.k1\"\nlinspace = [1.0, -1.0, 2000001]\n";
    let e = plan_with("far-end", body, 10_000_000, Check::Probes)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("axis `controller.gains.k1`, variant 2000000 (controller.gains.k1 = -1")
            && e.contains("must be > 0"),
        "{e}"
    );
    // And a random design's ends of range.
    let body = "design = \"random\"\nsamples = 100\n[[axis]]\nkey = \"controller.gains.k1\"\nrange = [-1.0, 2.0]\n";
    let e = plan_with("range-end", body, 1000, Check::Probes)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("axis `controller.gains.k1`") && e.contains("must be > 0"),
        "{e}"
    );
}

/// Rust type names as whole words in a message (none belongs in one).
fn rust_type_words(msg: &str) -> Vec<&'static str> {
    const WORDS: &[&str] = &[
        "u8", "u16", "u32", "u64", "usize", "i32", "i64", "i128", "f32", "f64", "struct", "enum",
        "Option", "Vec",
    ];
    let words: Vec<&str> = msg
        .split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .collect();
    let mut found: Vec<&'static str> = WORDS
        .iter()
        .copied()
        .filter(|w| words.contains(w))
        .collect();
    if msg.contains("invalid type") {
        found.push("invalid type");
    }
    found
}

/// What a fuzz case ended with.
enum Outcome {
    Refused(String),
    Accepted(u64),
}

/// Parse, validate and size `text` as the sweep file `path` (a dry run: the
/// probes are checked, or a fleet sweep's points compiled, nothing is run) in a thread of its own, within `secs`.
fn dry_run_within(path: &Path, text: String, secs: u64) -> Result<Outcome, String> {
    let path = path.to_path_buf();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(|| {
            let limits = Limits {
                check: Check::Probes,
                ..Limits::default()
            };
            let spec = match Spec::from_toml(&path, &text) {
                Ok(s) => s,
                Err(e) => return Outcome::Refused(e.to_string()),
            };
            // As `garcia-twin sweep` routes it: a fleet base to the fleet sweep.
            if fleet_sweep::is_fleet_sweep(&spec) {
                return match FleetSweep::of_with(&spec, limits.max_runs) {
                    Ok(f) => Outcome::Accepted(f.points.len() as u64),
                    Err(e) => Outcome::Refused(format!("{e:#}")),
                };
            }
            match Plan::expand_with(spec, limits) {
                Ok(p) => Outcome::Accepted(p.run_count()),
                Err(e) => Outcome::Refused(e.to_string()),
            }
        });
        let _ = tx.send(r.map_err(|p| {
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        }));
    });
    match rx.recv_timeout(std::time::Duration::from_secs(secs)) {
        Ok(Ok(o)) => Ok(o),
        Ok(Err(panic)) => Err(format!("panicked: {panic}")),
        Err(_) => Err(format!("did not end within {secs} s")),
    }
}

#[test]
fn fuzz_every_key_of_the_shipped_sweeps_with_hostile_values() {
    use toml::Value as V;
    let hostile: Vec<V> = vec![
        V::Integer(0),
        V::Float(-0.0),
        V::Float(1e-300),
        V::Float(-1e-300),
        V::Float(1e308),
        V::Float(-1e308),
        V::Float(f64::NAN),
        V::Float(f64::INFINITY),
        V::Float(f64::NEG_INFINITY),
        V::String("a string".into()),
        V::Boolean(true),
        V::Array(Vec::new()),
        V::Integer(i64::MAX),
        V::Integer(-1),
    ];
    // Every key a sweep file or an [[axis]] may have, present in the file or not.
    const TOP: &[&str] = &[
        "name",
        "description",
        "base",
        "models",
        "design",
        "samples",
        "seed",
        "seeds",
        "settle_tol",
        "axis",
    ];
    const AXIS: &[&str] = &[
        "key", "values", "linspace", "logspace", "range", "log", "zip",
    ];
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("sweeps"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 4);
    let (mut cases, mut accepted, mut fleet_cases) = (0, 0, 0);
    let mut failures = Vec::new();
    for file in &files {
        let fleet = fleet_sweep::is_fleet_sweep(&Spec::load(file).unwrap());
        let doc: toml::Table = toml::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
        let axes = doc
            .get("axis")
            .and_then(|a| a.as_array())
            .map_or(0, Vec::len);
        // (where, the key a message must name)
        let mut keys: Vec<(Option<usize>, &str)> = TOP.iter().map(|k| (None, *k)).collect();
        for i in 0..axes {
            keys.extend(AXIS.iter().map(|k| (Some(i), *k)));
        }
        for (at, key) in keys {
            for x in &hostile {
                let mut d = doc.clone();
                match at {
                    None => {
                        d.insert(key.into(), x.clone());
                    }
                    Some(i) => {
                        let t = d["axis"].as_array_mut().unwrap()[i].as_table_mut().unwrap();
                        t.insert(key.into(), x.clone());
                    }
                }
                let text = toml::to_string(&d).unwrap();
                let case = format!(
                    "{}: {}{key} = {x}",
                    file.display(),
                    at.map_or(String::new(), |i| format!("axis[{i}]."))
                );
                cases += 1;
                fleet_cases += usize::from(fleet);
                match dry_run_within(file, text, 10) {
                    Err(why) => failures.push(format!("{case}: {why}")),
                    Ok(Outcome::Accepted(runs)) => {
                        accepted += 1;
                        if !(1..=Limits::DEFAULT_MAX_RUNS).contains(&runs) {
                            failures.push(format!("{case}: accepted with {runs} runs"));
                        }
                    }
                    Ok(Outcome::Refused(e)) => {
                        let names_file = e.contains(&file.display().to_string());
                        let names_key = e.contains(&format!("`{key}`"))
                            || e.contains(&format!(".{key}`"))
                            || e.contains(&format!("`{key} "));
                        if !(names_file && names_key) {
                            failures.push(format!(
                                "{case}: the error does not name the file and `{key}`: {e}"
                            ));
                        }
                        let words = rust_type_words(&e);
                        if !words.is_empty() {
                            failures.push(format!("{case}: Rust type names {words:?} in: {e}"));
                        }
                    }
                }
            }
        }
    }
    eprintln!("{cases} cases ({fleet_cases} of a fleet sweep), {accepted} accepted");
    assert!(cases > 1000, "{cases}");
    // fleet_coordination.toml: its 10 top keys and 7 keys of each of its 3 axes.
    assert!(fleet_cases >= 31 * hostile.len(), "{fleet_cases}");
    assert!(
        failures.is_empty(),
        "{} of {cases} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ------------------------------------------------- messages (issue 22)

#[test]
fn too_many_runs_name_the_size_the_limit_and_what_to_do() {
    let body = "seeds = 4\n[[axis]]\nkey = \"sensor.noise_xy\"\nvalues = [0.001, 0.002, 0.003]\n";
    // In the library: the data (the limit) and plain words, no flag, no Rust name.
    let e = plan_with("too-many", body, 11, Check::Every).unwrap_err();
    let text = e.to_string();
    assert!(
        text.ends_with(
            "too-many.toml: the sweep has 12 runs (3 variant(s) × 1 model(s) × 4 seed(s)), \
             more than the limit of 11 runs; make it smaller (fewer values, models or seeds), \
             or raise the limit"
        ),
        "{text}"
    );
    assert!(!text.contains("--") && !text.contains("Limits"), "{text}");
    // On the command line: the flag that raises it.
    let dir = scratch("too-many-cli");
    let f = sweep_file(&dir, "too-many", body);
    let o = output_within(bin().args(["sweep", s(&f), "--max-runs", "11"]), 60);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("more than the limit of 11 runs; make it smaller (fewer values, models or seeds), or raise the limit with --max-runs N"),
        "{e}"
    );
    assert!(!e.contains("Limits::"), "{e}");
}

#[test]
fn sweeping_a_results_column_says_what_sweeps_it() {
    let refused = |key: &str| {
        let body = format!("[[axis]]\nkey = \"{key}\"\nvalues = [\"x\"]\n");
        bad(&format!("reserved-{key}"), &body)
    };
    let e = refused("model");
    assert!(
        e.ends_with(
            "axis `model`: `model` is a column of the results; \
             the plants are chosen by `models = [\"dynamic\", \"kinematic\"]`"
        ),
        "{e}"
    );
    let e = refused("status");
    assert!(
        e.ends_with(
            "axis `status`: `status` is a column of the results; \
             it is an outcome of each run, not an input to vary"
        ),
        "{e}"
    );
    for key in ["model", "status", "run", "error", "wall_s"] {
        let e = refused(key);
        assert!(e.contains("is a column of the results"), "{e}");
        assert!(!e.contains("noise seed"), "{key}: {e}");
    }
    assert!(refused("seed").ends_with("the noise seed is swept by `seeds = N`"));
}

#[test]
fn huge_axis_values_are_printed_short_in_variant_descriptions() {
    // 1e308 as TOML writes it has 309 digits.
    let e = bad(
        "huge-value",
        "[[axis]]\nkey = \"controller.gains.k1\"\nvalues = [-1e308]\n",
    );
    assert!(
        e.contains("variant 0 (controller.gains.k1 = -1e308)"),
        "{e}"
    );
    assert!(!e.contains("0000000000"), "{e}");
    // A logspace to 1e300, in the description of a variant and of a probe.
    let body = "[[axis]]\nkey = \"controller.gains.k1\"\nlogspace = [1.0, 1e300, 3]\n";
    let plan = plan_with("huge-logspace", body, 1000, Check::Probes);
    let text = match &plan {
        Ok(p) => p.describe(2),
        Err(e) => e.to_string(),
    };
    assert!(text.contains("controller.gains.k1 = 1e300"), "{text}");
    assert!(!text.contains("0000000000"), "{text}");
    // Everyday values print as TOML writes them, as before.
    let plan = plan_of(
        "everyday",
        "[[axis]]\nkey = \"physics.friction\"\nvalues = [0.4, 1.0]\n[[axis]]\nkey = \"sensor.latency\"\nvalues = [0.02]\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        plan.describe(1),
        "variant 1 (physics.friction = 1.0, sensor.latency = 0.02)"
    );
}

#[test]
fn scenario_paths_are_printed_without_dot_dot() {
    // As sweeps/*.toml name their base: `sweeps/../scenarios/…`.
    let dir = scratch("dotdot");
    let base = root().join("sweeps/../scenarios/paper_table1.toml");
    let f = dir.join("dotdot.toml");
    let shown = root().join("scenarios/paper_table1.toml");
    let write = |axis: &str| {
        std::fs::write(
            &f,
            format!("base = {:?}\n{axis}", base.display().to_string()),
        )
        .unwrap();
        Plan::expand(Spec::load(&f).unwrap())
            .unwrap_err()
            .to_string()
    };
    let e = write("[[axis]]\nkey = \"physics.fricton\"\nvalues = [0.5]\n");
    assert!(
        e.contains(&format!(
            "unknown key `physics.fricton` in the scenario {};",
            shown.display()
        )),
        "{e}"
    );
    let e = write("[[axis]]\nkey = \"controller.gains.k1\"\nvalues = [-1.0]\n");
    assert!(
        e.contains(&format!(
            "variant 0 (controller.gains.k1 = -1.0): {}: `controller.gains.k1`: must be > 0",
            shown.display()
        )),
        "{e}"
    );
    assert!(!e.contains("/../"), "{e}");
}
