//! `sweep` on a fleet (issue 25, section 5): a grid over k_c × τ × drop
//! rate of the both-delayed three-robot line (scenarios/fleet/delay_margin.toml).
//! Oracle: the delay margin τ* = π / (2 k_c λ_max) with λ_max = 3 for a
//! line of three (Olfati-Saber and Murray 2004), computed here by hand:
//! below 0.9 τ* the coordination error decays, above 1.15 τ* it grows past
//! its start. And the rows must not depend on threads or shards.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::*;

/// A sweep file in `dir` over the shipped base with these axes.
fn sweep_file(dir: &Path, axes: &str) -> std::path::PathBuf {
    let base = root().join("scenarios/fleet/delay_margin.toml");
    let f = dir.join("s.toml");
    let text = format!(
        "base = {:?}\nmodels = [\"kinematic\"]\n{axes}",
        base.display().to_string()
    );
    std::fs::write(&f, text).unwrap();
    f
}

const AXES: &str = r#"
[[axis]]
key = "coordination.k_c"
values = [0.5, 1.0]
[[axis]]
key = "coordination.links.delay"
values = [0.0, 0.4, 0.9, 1.25, 0.45, 0.62]
[[axis]]
key = "coordination.links.drop_probability"
values = [0.0, 0.3]
"#;

/// run → its CSV line, and the header.
fn rows(path: &Path) -> (String, BTreeMap<u64, String>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().to_owned();
    let rows = lines
        .map(|l| (l.split(',').next().unwrap().parse().unwrap(), l.to_owned()))
        .collect();
    (head, rows)
}

#[test]
fn the_fleet_sweep_shows_the_delay_margin_on_any_threads_and_shards() {
    let dir = scratch("fleet-sweep");
    let f = sweep_file(&dir, AXES);
    let run = |out: &str, extra: &[&str]| {
        output_ok(
            bin()
                .arg("sweep")
                .arg(&f)
                .arg("--out")
                .arg(dir.join(out))
                .args(extra),
        );
    };
    run("one", &["--threads", "1"]);
    run("two", &["--threads", "2"]);
    run("sh", &["--shard", "0/2", "--threads", "2"]);
    run("sh", &["--shard", "1/2", "--threads", "1"]);
    let (head, one) = rows(&dir.join("one/results.csv"));
    let two = std::fs::read_to_string(dir.join("two/results.csv")).unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.join("one/results.csv")).unwrap(),
        two
    );
    let (_, a) = rows(&dir.join("sh/shard-0000-of-0002.csv"));
    let (_, b) = rows(&dir.join("sh/shard-0001-of-0002.csv"));
    assert_eq!((a.len(), b.len()), (12, 12));
    let merged: BTreeMap<u64, String> = a.into_iter().chain(b).collect();
    assert_eq!(merged, one, "two shards hold the whole sweep's rows");
    let svg = std::fs::read_to_string(dir.join("one/heatmap.svg")).unwrap();
    assert!(svg.contains("coordination.links.drop_probability = 0.3"));
    assert!(
        !dir.join("sh/heatmap.svg").exists(),
        "a shard draws no figure"
    );

    let col = |n: &str| head.split(',').position(|h| h == n).unwrap();
    let (kc, tau, drop) = (
        col("coordination.k_c"),
        col("coordination.links.delay"),
        col("coordination.links.drop_probability"),
    );
    let (e0, e1) = (
        col("coordination_error_initial"),
        col("coordination_error_final"),
    );
    let (mut below, mut above) = (0, 0);
    for line in one.values() {
        let v: Vec<&str> = line.split(',').collect();
        let num = |i: usize| v[i].parse::<f64>().unwrap();
        assert_eq!(v[col("status")], "ok", "{line}");
        let margin = std::f64::consts::PI / (2.0 * num(kc) * 3.0);
        assert!((num(col("delay_margin_s")) - margin).abs() < 1e-9);
        let r = num(tau) / margin;
        if r < 0.9 {
            let bound = if num(drop) == 0.0 { 1e-3 } else { 0.02 };
            assert!(num(e1) < bound, "τ/τ* = {r}: {line}");
            below += 1;
        } else if r > 1.15 {
            assert!(num(e1) > num(e0), "τ/τ* = {r}: {line}");
            above += 1;
        }
    }
    assert!(
        below >= 10 && above >= 6,
        "{below} stable, {above} unstable points"
    );
}

#[test]
fn a_fleet_sweep_refuses_keys_and_values_it_cannot_run() {
    let dir = scratch("fleet-sweep-bad");
    let f = sweep_file(
        &dir,
        "[[axis]]\nkey = \"controller.speed\"\nvalues = [0.1]\n",
    );
    let err = fails_with(bin().arg("sweep").arg(&f), "axis `controller.speed`");
    assert!(
        err.contains("s.toml") && err.contains("coordination.k_c"),
        "{err}"
    );
    let f = sweep_file(
        &dir,
        "[[axis]]\nkey = \"coordination.links.delay\"\nvalues = [0.1, -0.5]\n",
    );
    let err = fails_with(
        bin().arg("sweep").arg(&f),
        "coordination.links.delay = -0.5",
    );
    assert!(
        err.contains("delay_margin.toml") && err.contains("point 1"),
        "{err}"
    );
    let f = sweep_file(
        &dir,
        "[[axis]]\nkey = \"coordination.links.drop_probability\"\nvalues = [1.5]\n",
    );
    fails_with(bin().arg("sweep").arg(&f), "drop_probability");
    let f = sweep_file(
        &dir,
        "[[axis]]\nkey = \"coordination.k_c\"\nvalues = [\"fast\"]\n",
    );
    fails_with(bin().arg("sweep").arg(&f), "must be a number");
}
