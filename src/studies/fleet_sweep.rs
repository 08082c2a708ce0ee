//! A sweep of a fleet (`sweep FILE` whose `base` has `[[robots]]`): a grid
//! over `coordination.*` keys (k_c, the links' delay, rate and drop
//! probability), one fleet run per point on the kinematic plant, its fleet
//! metrics ([`FleetSummary`]) as one CSV row, and a heatmap of a metric over
//! two axes, one panel per value of a third.
//!
//! Every point is a pure function of the base file and its values (the
//! links' drops are seeded by `coordination.links.seed`, the sensors by each
//! robot's seed), the rows are collected in index order, and a shard (`run %
//! N == I`) writes its own rows: the same numbers on any number of threads
//! and shards.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use rayon::prelude::*;

use super::sweep::Limits;
use super::sweep::shard::Shard;
use super::sweep::spec::{Axis, Design, Spec, Values};
use crate::sim::fleet::Fleet;
use crate::sim::fleet::metrics::{FleetSummary, summarize};
use crate::sim::fleet::run::run_fleet;
use crate::sim::{PlantKind, RunOptions, Trace};

/// The keys a fleet sweep may vary.
pub const FLEET_KEYS: [&str; 4] = [
    "coordination.k_c",
    "coordination.links.delay",
    "coordination.links.rate",
    "coordination.links.drop_probability",
];

/// The metrics of each row, in column order (keys of [`FleetSummary`]).
pub const METRICS: [&str; 8] = [
    "coordination_error_initial",
    "coordination_error_final",
    "coordination_error_max_after_settling",
    "coordination_error_rms_after_settling",
    "fleet_settling_time_s",
    "min_inter_robot_distance_m",
    "footprint_overlap_updates",
    "delay_margin_s",
];

/// A checked fleet sweep: the base fleet file, its text, the axes' keys and
/// every grid point's values.
#[derive(Debug, Clone)]
pub struct FleetSweep {
    /// The sweep file.
    pub source: PathBuf,
    /// The sweep's name.
    pub name: String,
    /// The base fleet file.
    pub base: PathBuf,
    base_table: toml::Table,
    /// The plant (the first of `models`).
    pub plant: PlantKind,
    /// The axes' keys, in file order.
    pub keys: Vec<String>,
    /// Every point, axis values in key order; run i is point i.
    pub points: Vec<Vec<f64>>,
    /// Settling tolerance \[m\].
    pub settle_tol: f64,
}

/// One point's outcome.
#[derive(Debug, Clone)]
pub struct FleetRow {
    /// The run index.
    pub run: u64,
    /// The axis values.
    pub values: Vec<f64>,
    /// The summary, or the error in words.
    pub outcome: Result<FleetSummary, String>,
}

/// Whether `spec`'s base is a fleet file.
pub fn is_fleet_sweep(spec: &Spec) -> bool {
    spec.base
        .as_deref()
        .is_some_and(crate::sim::fleet::spec::file_is_fleet)
}

impl FleetSweep {
    /// Check `spec` as a fleet sweep within the default limit of
    /// [`Limits::DEFAULT_MAX_RUNS`] points ([`FleetSweep::of_with`]).
    pub fn of(spec: &Spec) -> anyhow::Result<Self> {
        Self::of_with(spec, Limits::DEFAULT_MAX_RUNS)
    }

    /// Check `spec` as a fleet sweep: a grid over [`FLEET_KEYS`] of numbers,
    /// one model, one seed, at most `max_runs` points (sized before any is
    /// made); every point's fleet compiles. An error names the file and key.
    pub fn of_with(spec: &Spec, max_runs: u64) -> anyhow::Result<Self> {
        let file = spec.source.display();
        let Some(base) = spec.base.clone() else {
            bail!("{file}: `base`: a fleet sweep needs a fleet scenario ([[robots]]) as its base");
        };
        if spec.design != Design::Grid {
            bail!("{file}: `design`: a fleet sweep is a grid (the Cartesian product of its axes)");
        }
        if spec.models.len() != 1 || spec.seeds != 1 {
            bail!(
                "{file}: `models`, `seeds`: a fleet sweep runs one plant once per point (give one model and seeds = 1)"
            );
        }
        check_axes(spec)?;
        let n = point_count(spec);
        if n > u128::from(max_runs) {
            bail!(
                "{file}: `axis`: the sweep has {n} runs, more than the limit of {max_runs} runs; \
                 make it smaller (fewer values), or raise the limit"
            );
        }
        let axes = spec
            .axes
            .iter()
            .map(|a| axis_values(spec, a))
            .collect::<anyhow::Result<Vec<Vec<f64>>>>()?;
        let text = std::fs::read_to_string(&base)
            .with_context(|| format!("{file}: `base`: cannot read {}", base.display()))?;
        let base_table = crate::error::parse_toml(&base, &text)?;
        let sweep = FleetSweep {
            source: spec.source.clone(),
            name: spec.name.clone(),
            base,
            base_table,
            plant: spec.models[0],
            keys: spec.axes.iter().map(|a| a.key.clone()).collect(),
            points: grid(&axes),
            settle_tol: spec.settle_tol,
        };
        for i in 0..sweep.points.len() {
            sweep.fleet(i)?;
        }
        Ok(sweep)
    }

    /// Point `i`'s fleet: the base with each key set to its value, compiled
    /// (an error names the base file, the key and the point).
    pub fn fleet(&self, i: usize) -> anyhow::Result<Fleet> {
        let mut t = self.base_table.clone();
        for (k, v) in self.keys.iter().zip(&self.points[i]) {
            set(&mut t, k, *v);
        }
        let text = toml::to_string(&t).context("a TOML table is TOML")?;
        Fleet::from_toml(&self.base, &text).with_context(|| {
            format!(
                "{}: point {i} ({})",
                self.source.display(),
                self.describe(i)
            )
        })
    }

    /// `key = value, …` of point `i`.
    pub fn describe(&self, i: usize) -> String {
        let kv: Vec<String> = self
            .keys
            .iter()
            .zip(&self.points[i])
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        kv.join(", ")
    }

    /// Run this shard's points on the current rayon pool, in index order.
    pub fn run(&self, shard: Shard) -> Vec<FleetRow> {
        let runs: Vec<u64> = shard.runs(self.points.len() as u64).collect();
        runs.par_iter()
            .map(|&run| FleetRow {
                run,
                values: self.points[run as usize].clone(),
                outcome: self.run_point(run as usize),
            })
            .collect()
    }

    fn run_point(&self, i: usize) -> Result<FleetSummary, String> {
        let fleet = self.fleet(i).map_err(|e| format!("{e:#}"))?;
        let mut traces = vec![Trace::default(); fleet.len()];
        let end = run_fleet(&fleet, self.plant, RunOptions::default(), &mut traces)
            .map_err(|e| e.to_string())?;
        Ok(summarize(
            &fleet,
            self.plant.name(),
            &traces,
            &end,
            self.settle_tol,
        ))
    }
}

/// The Cartesian product, the last axis fastest.
fn grid(axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
    axes.iter().fold(vec![Vec::new()], |acc, vals| {
        acc.iter()
            .flat_map(|p| {
                vals.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push(*v);
                    q
                })
            })
            .collect()
    })
}

/// The number of points of `spec`'s grid (the product of its axes'
/// lengths; 0 without axes), in u128 so that no size overflows.
pub fn point_count(spec: &Spec) -> u128 {
    if spec.axes.is_empty() {
        return 0;
    }
    spec.axes
        .iter()
        .fold(1u128, |n, a| n.saturating_mul(a.len() as u128))
}

/// Each axis varies a key of [`FLEET_KEYS`] by `values`, `linspace` or
/// `logspace`, and there is at least one with values.
fn check_axes(spec: &Spec) -> anyhow::Result<()> {
    let file = spec.source.display();
    for a in &spec.axes {
        if !FLEET_KEYS.contains(&a.key.as_str()) {
            bail!(
                "{file}: axis `{}`: `key`: a fleet sweep varies only {}",
                a.key,
                FLEET_KEYS.join(", ")
            );
        }
        if a.zip.is_some() {
            bail!(
                "{file}: axis `{}`: `zip`: a fleet sweep is the full grid of its axes; remove `zip`",
                a.key
            );
        }
        if matches!(a.values, Values::Range { .. } | Values::Posterior { .. }) {
            bail!(
                "{file}: axis `{}`: `range`: a fleet sweep is a grid; give `values`, `linspace` or `logspace`",
                a.key
            );
        }
    }
    if spec.axes.is_empty() || spec.axes.iter().any(|a| a.is_empty()) {
        bail!("{file}: `axis`: a fleet sweep needs at least one axis with values");
    }
    Ok(())
}

/// The values of a checked, sized axis `a`, as numbers.
fn axis_values(spec: &Spec, a: &Axis) -> anyhow::Result<Vec<f64>> {
    let file = spec.source.display();
    (0..a.len())
        .map(|k| match a.grid_value(k) {
            toml::Value::Float(x) => Ok(x),
            toml::Value::Integer(i) => Ok(i as f64),
            v => bail!(
                "{file}: axis `{}`: `values`: value {k} must be a number, got {v}",
                a.key
            ),
        })
        .collect()
}

/// `t[a][b]… = v` for the dot path `key` (tables created where absent).
fn set(t: &mut toml::Table, key: &str, v: f64) {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().expect("a key has a part");
    let mut cur = t;
    for p in parts {
        let entry = cur
            .entry(p.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        cur = entry.as_table_mut().expect("made a table above");
    }
    cur.insert(last.to_owned(), toml::Value::Float(v));
}

/// A metric of a summary by its key ([`METRICS`]); `None` when null.
pub fn metric(s: &FleetSummary, key: &str) -> Option<f64> {
    let v = serde_json::to_value(s).ok()?;
    v.get(key)?.as_f64()
}

/// The results as CSV: `run`, the axes' keys, `status`, [`METRICS`],
/// `error`; written atomically.
pub fn write_csv(path: &Path, sweep: &FleetSweep, rows: &[FleetRow]) -> anyhow::Result<()> {
    let mut w = crate::io::atomic_file::AtomicFile::create(path)?;
    let mut head = vec!["run".to_owned()];
    head.extend(sweep.keys.iter().cloned());
    head.push("status".into());
    head.extend(METRICS.iter().map(|m| m.to_string()));
    head.push("error".into());
    writeln!(w, "{}", head.join(","))?;
    for r in rows {
        let mut f = vec![r.run.to_string()];
        f.extend(r.values.iter().map(f64::to_string));
        match &r.outcome {
            Ok(s) => {
                f.push("ok".into());
                f.extend(
                    METRICS
                        .iter()
                        .map(|m| metric(s, m).map_or(String::new(), |x| x.to_string())),
                );
                f.push(String::new());
            }
            Err(e) => {
                f.push("error".into());
                f.extend(METRICS.iter().map(|_| String::new()));
                f.push(format!("\"{}\"", e.replace('"', "\"\"")));
            }
        }
        writeln!(w, "{}", f.join(","))?;
    }
    w.commit()
}
