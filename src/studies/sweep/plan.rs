//! The expansion of a sweep: variants (design points) as scenario documents,
//! times models, times noise seeds, every variant validated before any run.
//!
//! A plan never holds its variants: variant `v`'s values are computed from
//! `v` (grid position, or the design's generator at draw `v`), so a plan of
//! 10⁶ runs takes the memory of one of 10³. Its size is computed first, from
//! the axes' lengths, and a plan larger than [`Limits::max_runs`] is refused
//! before anything is computed.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::design::{self, LatinHypercube, Range};
use super::spec::{Axis, Design, KeyPart, Spec, Values, count_str, parse_key};
use super::{SweepError, nearest, parse_unknown};
use crate::error::{ConfigError, ConfigWarning};
use crate::model::posterior::Posterior;
use crate::model::registry::Home;
use crate::sim::PlantKind;
use crate::sim::document::{ScenarioDocument, home_of};
use crate::sim::scenario::Scenario;

/// An axis value as a variant's description prints it: as TOML writes it
/// (`0.4`, `1.0`, `"a.toml"`), except a float past 1e6 or below 1e-4, which
/// TOML writes with every digit (1e308 in 309), printed short by
/// [`fmt_value`](crate::error::fmt_value) (`1e308`). Descriptions of
/// everyday values are unchanged.
pub(crate) fn short_value(x: &toml::Value) -> String {
    /// Does `x` hold a float that `fmt_value` prints in `{:e}`?
    fn long(x: &toml::Value) -> bool {
        match x {
            toml::Value::Float(f) => crate::error::fmt_value(*f).contains('e'),
            toml::Value::Array(items) => items.iter().any(long),
            _ => false,
        }
    }
    match x {
        toml::Value::Float(f) if long(x) => crate::error::fmt_value(*f),
        toml::Value::Array(items) if long(x) => {
            let items: Vec<String> = items.iter().map(short_value).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// A scenario document a variant starts from.
#[derive(Debug, Clone)]
struct Base {
    /// The value of the `scenario` axis that chose it (empty for `base`).
    label: String,
    /// The scenario and its robot asset, parsed once.
    doc: ScenarioDocument,
    /// The text of the scenario and of its robot asset, for the spec hash.
    fingerprint: String,
}

#[derive(Debug, Clone)]
enum Points {
    /// A grid: the axes of each group, each group's length and stride, the
    /// group of each axis.
    Grid {
        groups: Vec<Vec<usize>>,
        lens: Vec<usize>,
        strides: Vec<usize>,
        group_of: Vec<usize>,
        count: usize,
    },
    /// `samples` points uniform in `ranges`.
    Random {
        ranges: Vec<Range>,
        samples: usize,
        seed: u64,
    },
    LatinHypercube(LatinHypercube),
    /// `samples` draws from a posterior, draw v on ChaCha8 stream v of `seed`.
    Posterior {
        posterior: Posterior,
        samples: usize,
        seed: u64,
    },
    /// One row of values per variant, given explicitly ([`Plan::from_points`]).
    List(Vec<Vec<toml::Value>>),
}

/// One design point: its index and one value per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub index: usize,
    pub values: Vec<toml::Value>,
}

/// Which variant, plant and noise seed a run index stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunId {
    pub run: u64,
    pub variant: usize,
    pub model: PlantKind,
    /// The run's noise seed is the scenario's seed plus this.
    pub seed_offset: u32,
}

/// How large a plan may be, and how much of it is checked before it is returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// The most runs (variants × models × seeds) a plan may have: a larger
    /// sweep is refused, naming its size, before anything is expanded
    /// ([`Size::of`] tells a caller beforehand, to say how to raise it).
    pub max_runs: u64,
    /// Which variants go through the scenario checks.
    pub check: Check,
}

impl Limits {
    /// The default of [`Limits::max_runs`]: 10⁶ runs, about a day of twin
    /// runs on a 64-core node, a results file of a few hundred MB.
    pub const DEFAULT_MAX_RUNS: u64 = 1_000_000;
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_runs: Self::DEFAULT_MAX_RUNS,
            check: Check::Every,
        }
    }
}

/// Which variants [`Plan::expand_with`] validates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    /// Every variant (what a sweep does before its first run).
    Every,
    /// The probes only ([`Plan::probes`]): the first variant, every listed
    /// value of each axis and the ends of each `linspace`, `logspace` and
    /// `range`, the other axes at the first variant's values. A dry run of a
    /// large sweep.
    Probes,
}

impl Check {
    /// A dry run of up to this many variants checks every one of them (about a
    /// second); a larger one checks the probes ([`Plan::probes`]).
    pub const DRY_RUN_EVERY: u128 = 10_000;

    /// What a dry run of `spec` checks: every variant of a sweep of up to
    /// [`Check::DRY_RUN_EVERY`] variants, the probes of a larger one.
    pub fn for_dry_run(spec: &Spec) -> Self {
        if Size::of(spec).variants > Self::DRY_RUN_EVERY {
            Check::Probes
        } else {
            Check::Every
        }
    }
}

/// The size of a sweep, computed from its axes without expanding them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    /// Design points.
    pub variants: u128,
    /// variants × models × seeds.
    pub runs: u128,
}

impl Size {
    /// variants × models × seeds, saturating (9 axes of 10¹⁸ values have a size, too).
    pub fn of(spec: &Spec) -> Self {
        let variants = match &spec.design {
            Design::Grid => spec
                .zip_groups()
                .iter()
                .map(|g| spec.axes[g.1[0]].len() as u128)
                .fold(1u128, u128::saturating_mul),
            Design::Random { samples, .. }
            | Design::LatinHypercube { samples, .. }
            | Design::Posterior { samples, .. } => *samples as u128,
        };
        let runs = variants
            .saturating_mul(spec.models.len() as u128)
            .saturating_mul(spec.seeds as u128);
        Self { variants, runs }
    }
}

/// A point that `Plan::validate` checks: a variant, or (random designs) the
/// first variant with one axis at an end of its range.
#[derive(Debug, Clone, PartialEq)]
pub enum Probe {
    /// Variant `v` of the plan.
    Variant(usize),
    /// The first variant with axis `axis` at the `end` ("low" or "high") of its range.
    Edge {
        /// The axis at an end.
        axis: usize,
        /// One value per axis.
        values: Vec<toml::Value>,
        /// "low" or "high".
        end: &'static str,
    },
}

/// An expanded, validated sweep.
#[derive(Debug, Clone)]
pub struct Plan {
    pub spec: Spec,
    bases: Vec<Base>,
    points: Points,
    scenario_axis: Option<usize>,
    parsed_keys: Vec<Vec<KeyPart>>,
    /// What [`Plan::validate`] checked: every variant, or these probes.
    checked: Option<Vec<Probe>>,
    /// Checked points whose sensor has no noise, and the first of them (its
    /// ordinal among the checked): their noise seeds all give the same run.
    noiseless: (usize, Option<usize>),
    /// Plausibility warnings of the checked points ([`Scenario::warnings`]) by key.
    implausible: BTreeMap<String, Implausible>,
}

/// One key's plausibility warning over the checked points.
#[derive(Debug, Clone)]
struct Implausible {
    /// How many checked points have it.
    variants: usize,
    /// The first of them (lowest ordinal), and its reason.
    first: usize,
    reason: String,
}

impl Plan {
    /// Expand `spec` into its variants and validate every one of them, with
    /// the default [`Limits`] (at most 10⁶ runs).
    pub fn expand(spec: Spec) -> Result<Self, SweepError> {
        Self::expand_with(spec, Limits::default())
    }

    /// Expand `spec`, refusing more than `limits.max_runs` runs, and validate
    /// the variants `limits.check` names.
    pub fn expand_with(spec: Spec, limits: Limits) -> Result<Self, SweepError> {
        spec.check()?;
        let size = Size::of(&spec);
        if size.runs > limits.max_runs as u128 {
            return Err(SweepError::new(
                &spec.source,
                format!(
                    "the sweep has {} runs ({} variant(s) × {} model(s) × {} seed(s)), more than the limit of {} runs; \
                     make it smaller (fewer values, models or seeds), or raise the limit",
                    count_str(size.runs),
                    count_str(size.variants),
                    spec.models.len(),
                    count_str(spec.seeds as u128),
                    count_str(limits.max_runs as u128)
                ),
            ));
        }
        // Below max_runs ≤ u64::MAX: the counts fit a usize (64-bit targets).
        let variants = usize::try_from(size.variants).map_err(|_| {
            SweepError::new(
                &spec.source,
                format!(
                    "the sweep has {} variants, more than this machine can count",
                    count_str(size.variants)
                ),
            )
        })?;
        let ranges = || -> Vec<Range> {
            spec.axes
                .iter()
                .map(|a| match a.values {
                    Values::Range { lo, hi, log } => Range { lo, hi, log },
                    _ => unreachable!("checked: random designs take ranges"),
                })
                .collect()
        };
        let points = match &spec.design {
            Design::Grid => {
                let groups: Vec<Vec<usize>> = spec.zip_groups().into_iter().map(|g| g.1).collect();
                let lens: Vec<usize> = groups.iter().map(|g| spec.axes[g[0]].len()).collect();
                let mut group_of = vec![0; spec.axes.len()];
                for (g, members) in groups.iter().enumerate() {
                    for &a in members {
                        group_of[a] = g;
                    }
                }
                Points::Grid {
                    strides: design::grid_strides(&lens),
                    groups,
                    lens,
                    group_of,
                    count: variants,
                }
            }
            Design::Random { samples, seed } => Points::Random {
                ranges: ranges(),
                samples: *samples,
                seed: *seed,
            },
            Design::LatinHypercube { samples, seed } => {
                Points::LatinHypercube(LatinHypercube::new(&ranges(), *samples, *seed))
            }
            Design::Posterior { .. } => posterior_points(&spec)?,
        };
        Self::build(spec, points, limits.check)
    }

    /// A plan over explicit variants: `points[v][a]` is the value of axis `a`
    /// in variant `v` (the axes' own values and the design are ignored).
    pub fn from_points(spec: Spec, points: Vec<Vec<toml::Value>>) -> Result<Self, SweepError> {
        if points.is_empty() {
            return Err(SweepError::new(&spec.source, "no variants"));
        }
        if let Some((v, p)) = points
            .iter()
            .enumerate()
            .find(|(_, p)| p.len() != spec.axes.len())
        {
            return Err(SweepError::new(
                &spec.source,
                format!(
                    "variant {v} has {} values for {} axes",
                    p.len(),
                    spec.axes.len()
                ),
            ));
        }
        Self::build(spec, Points::List(points), Check::Every)
    }

    fn build(spec: Spec, points: Points, check: Check) -> Result<Self, SweepError> {
        let parsed_keys = spec
            .axes
            .iter()
            .map(|a| parse_key(&a.key).map_err(|r| SweepError::new(&spec.source, r).axis(&a.key)))
            .collect::<Result<Vec<_>, _>>()?;
        let scenario_axis = spec.axes.iter().position(|a| a.key == Axis::SCENARIO);
        let dir = spec.source.parent().unwrap_or(Path::new("")).to_path_buf();
        let mut plan = Self {
            bases: Vec::new(),
            points,
            scenario_axis,
            parsed_keys,
            spec,
            checked: None,
            noiseless: (0, None),
            implausible: BTreeMap::new(),
        };
        // The documents every variant starts from: the distinct values of the
        // scenario axis (a list in the file, or the explicit points).
        let labels: Vec<String> = match scenario_axis {
            None => vec![String::new()],
            Some(a) => {
                let all: Vec<toml::Value> = match (&plan.points, &plan.spec.axes[a].values) {
                    (Points::List(p), _) => p.iter().map(|row| row[a].clone()).collect(),
                    (_, Values::List(v)) => v.clone(),
                    _ => Vec::new(),
                };
                let mut seen: Vec<String> = Vec::new();
                for v in all {
                    let label = v.as_str().unwrap_or_default().to_string();
                    if !seen.contains(&label) {
                        seen.push(label);
                    }
                }
                seen
            }
        };
        for label in labels {
            let path = match &plan.spec.base {
                Some(b) if label.is_empty() => b.clone(),
                _ => dir.join(&label),
            };
            let base =
                load_base(&plan.spec.source, &label, &path).map_err(|e| match scenario_axis {
                    Some(a) => e.axis(&plan.spec.axes[a].key),
                    None => e,
                })?;
            plan.bases.push(base);
        }
        if check == Check::Probes {
            plan.checked = Some(plan.probes());
        }
        plan.validate()?;
        Ok(plan)
    }

    /// The points a dry run checks: the first variant; every listed value of
    /// each axis (or zip group) and the two ends of each `linspace` and
    /// `logspace`, the other groups at their first value; and for a random
    /// design, the first variant with each axis at each end of its range.
    /// Bounded by the length of the sweep file, whatever the sweep's size.
    pub fn probes(&self) -> Vec<Probe> {
        match &self.points {
            Points::Grid {
                groups,
                lens,
                strides,
                ..
            } => {
                let mut set = BTreeSet::from([0usize]);
                for ((members, &len), &stride) in groups.iter().zip(lens).zip(strides) {
                    let listed = members
                        .iter()
                        .any(|&a| matches!(self.spec.axes[a].values, Values::List(_)));
                    if listed {
                        set.extend((0..len).map(|k| k * stride));
                    } else {
                        set.extend([0, (len - 1) * stride]);
                    }
                }
                set.into_iter().map(Probe::Variant).collect()
            }
            Points::Random { ranges, .. }
            | Points::LatinHypercube(LatinHypercube { ranges, .. }) => {
                let first = self.variant(0).values;
                let mut out = vec![Probe::Variant(0)];
                for (a, r) in ranges.iter().enumerate() {
                    // The ends a draw can reach: lo, and the number below hi.
                    for (end, x) in [("low", r.lo), ("high", r.hi.next_down())] {
                        let mut values = first.clone();
                        values[a] = toml::Value::Float(x);
                        out.push(Probe::Edge {
                            axis: a,
                            values,
                            end,
                        });
                    }
                }
                out
            }
            // Every draw is inside the hard ranges; a dry run checks the first.
            Points::Posterior { .. } => vec![Probe::Variant(0)],
            Points::List(p) => (0..p.len()).map(Probe::Variant).collect(),
        }
    }

    /// How many points `Plan::validate` checked, and whether they are all the variants.
    pub fn checked(&self) -> (usize, bool) {
        match &self.checked {
            None => (self.variant_count(), true),
            Some(p) => (p.len(), false),
        }
    }

    fn probe(&self, i: usize) -> Probe {
        match &self.checked {
            None => Probe::Variant(i),
            Some(p) => p[i].clone(),
        }
    }

    /// `variant 3 (k1 = 2)`, or `variant 0 with k1 at the high end of its range (k1 = 2.9…)`.
    fn describe_probe(&self, p: &Probe) -> String {
        match p {
            Probe::Variant(v) => self.describe(*v),
            Probe::Edge { axis, values, end } => {
                let key = &self.spec.axes[*axis].key;
                format!(
                    "variant 0 with `{key}` at the {end} end of its range ({})",
                    self.describe_values(values)
                )
            }
        }
    }

    fn probe_scenario(&self, p: &Probe) -> Result<Scenario, SweepError> {
        match p {
            Probe::Variant(v) => self.scenario(*v),
            Probe::Edge { values, .. } => {
                let desc = self.describe_probe(p);
                let doc = self.document_of(values, &desc)?;
                self.validated(&doc, &desc)
            }
        }
    }

    /// The checked points through the scenario checks; the first failure
    /// (lowest ordinal) is reported. Records how many have a noiseless sensor
    /// and the first of them, and their plausibility warnings by key.
    fn validate(&mut self) -> Result<(), SweepError> {
        use std::sync::Mutex;
        let count = AtomicUsize::new(0);
        let first = AtomicUsize::new(usize::MAX);
        // The lowest ordinal wins, whatever order the threads see them in.
        let warned: Mutex<BTreeMap<String, Implausible>> = Mutex::new(BTreeMap::new());
        let failed = (0..self.checked().0)
            .into_par_iter()
            .map(|i| {
                self.probe_scenario(&self.probe(i)).map(|sc| {
                    if !sc.sensor.is_noisy() {
                        count.fetch_add(1, Ordering::Relaxed);
                        first.fetch_min(i, Ordering::Relaxed);
                    }
                    if !sc.warnings().is_empty() {
                        let mut w = warned.lock().expect("no panics while held");
                        for cw in sc.warnings() {
                            let e = w.entry(cw.key.clone()).or_insert_with(|| Implausible {
                                variants: 0,
                                first: i,
                                reason: cw.reason.clone(),
                            });
                            e.variants += 1;
                            if i < e.first {
                                (e.first, e.reason) = (i, cw.reason.clone());
                            }
                        }
                    }
                })
            })
            .find_first(Result::is_err);
        match failed {
            Some(Err(e)) => Err(e),
            _ => {
                let first = first.into_inner();
                self.noiseless = (count.into_inner(), (first != usize::MAX).then_some(first));
                self.implausible = warned.into_inner().expect("no panics while held");
                Ok(())
            }
        }
    }

    /// "the 3 variants", or "the 12 variants checked (of 1e9)".
    fn checked_words(&self) -> String {
        match self.checked() {
            (n, true) => format!("the {n} variants"),
            (n, false) => format!(
                "the {n} variants checked (of {})",
                count_str(self.variant_count() as u128)
            ),
        }
    }

    /// What is valid but probably not what was meant: values implausible for
    /// a small robot ([`Scenario::warnings`]), once per key with how many
    /// variants have them; and `seeds = N > 1` over
    /// variants whose sensor has no noise (`sensor.noise_xy` and
    /// `sensor.noise_psi` both 0), where the noise seed is the only thing
    /// the seeds change, so each of them repeats the same run. Printed by
    /// `garcia-twin sweep`; the sweep goes on.
    pub fn warnings(&self) -> Vec<ConfigWarning> {
        // Each implausible key once, however many variants share it.
        let of = self.checked_words();
        let mut out: Vec<ConfigWarning> = self
            .implausible
            .iter()
            .map(|(key, w)| ConfigWarning {
                file: self.spec.source.clone(),
                key: key.clone(),
                reason: format!(
                    "{} ({} of {of}; the first: {})",
                    w.reason,
                    w.variants,
                    self.describe_probe(&self.probe(w.first))
                ),
            })
            .collect();
        let (noiseless, first) = self.noiseless;
        let seeds = self.spec.seeds;
        if seeds <= 1 || noiseless == 0 {
            return out;
        }
        let what = match &self.spec.base {
            Some(b) => format!("the base scenario {}", b.display()),
            None => "the scenario files".to_string(),
        };
        let reason = if noiseless == self.checked().0 {
            let none = if self.checked().1 {
                "no variant has".to_string()
            } else {
                format!("none of {of} has")
            };
            format!(
                "{seeds} noise seeds, but {none} sensor noise ({what} and the axes \
                 leave `sensor.noise_xy` and `sensor.noise_psi` at 0), so the {seeds} seeds of a \
                 variant are {seeds} identical runs; give the sensor noise (in the scenario or \
                 with a `sensor.noise_xy` axis) or drop `seeds`"
            )
        } else {
            format!(
                "{seeds} noise seeds, but {noiseless} of {of} have no sensor noise \
                 (the first: {}), so their {seeds} seeds are {seeds} identical runs",
                self.describe_probe(&self.probe(first.expect("counted")))
            )
        };
        out.push(ConfigWarning {
            file: self.spec.source.clone(),
            key: "seeds".into(),
            reason,
        });
        out
    }

    pub fn variant_count(&self) -> usize {
        match &self.points {
            Points::Grid { count, .. } => *count,
            Points::Random { samples, .. } => *samples,
            Points::LatinHypercube(l) => l.samples,
            Points::Posterior { samples, .. } => *samples,
            Points::List(p) => p.len(),
        }
    }

    /// variants × models × seeds.
    pub fn run_count(&self) -> u64 {
        self.variant_count() as u64 * self.spec.models.len() as u64 * self.spec.seeds as u64
    }

    /// The axis keys, which name the results' axis columns.
    pub fn axis_keys(&self) -> Vec<&str> {
        self.spec.axes.iter().map(|a| a.key.as_str()).collect()
    }

    /// Run `run` is `((variant × models) + model) × seeds + seed offset`.
    pub fn run_id(&self, run: u64) -> RunId {
        let s = self.spec.seeds as u64;
        let m = self.spec.models.len() as u64;
        RunId {
            run,
            variant: (run / (s * m)) as usize,
            model: self.spec.models[((run / s) % m) as usize],
            seed_offset: (run % s) as u32,
        }
    }

    /// The value of axis `axis` in variant `v`, computed from `v`.
    fn value(&self, v: usize, axis: usize) -> toml::Value {
        match &self.points {
            Points::Grid {
                lens,
                strides,
                group_of,
                ..
            } => {
                let g = group_of[axis];
                self.spec.axes[axis].grid_value((v / strides[g]) % lens[g])
            }
            Points::Random { ranges, seed, .. } => {
                toml::Value::Float(design::random_at(ranges, *seed, v, axis))
            }
            Points::LatinHypercube(l) => toml::Value::Float(l.at(v, axis)),
            Points::Posterior {
                posterior, seed, ..
            } => toml::Value::Float(Self::draw(posterior, *seed, v)[axis]),
            Points::List(p) => p[v][axis].clone(),
        }
    }

    /// Values that decide the type of axis `a`'s results column: a listed
    /// axis's values (or the explicit points'); a computed axis (`linspace`,
    /// `logspace`, `range`) takes numbers only, and its first value stands
    /// for all of them.
    pub fn axis_type_values(&self, a: usize) -> Vec<toml::Value> {
        match (&self.points, &self.spec.axes[a].values) {
            (Points::List(p), _) => p.iter().map(|row| row[a].clone()).collect(),
            (_, Values::List(v)) => v.clone(),
            _ => vec![self.value(0, a)],
        }
    }

    /// Variant `v`: its values, one per axis.
    pub fn variant(&self, v: usize) -> Variant {
        let values = match &self.points {
            // One draw gives every axis: drawing per axis would repeat it.
            Points::Posterior {
                posterior, seed, ..
            } => Self::draw(posterior, *seed, v)
                .into_iter()
                .map(toml::Value::Float)
                .collect(),
            _ => (0..self.spec.axes.len())
                .map(|a| self.value(v, a))
                .collect(),
        };
        Variant { index: v, values }
    }

    /// Draw `v` of a posterior design (every draw was made once by
    /// `posterior_points`, so none fails here).
    fn draw(posterior: &Posterior, seed: u64, v: usize) -> Vec<f64> {
        posterior
            .draw_at(seed, v as u64)
            .expect("posterior_points made every draw once")
    }

    /// `variant 3 (physics.friction = 0.4, sensor.latency = 0.02)`.
    pub fn describe(&self, v: usize) -> String {
        if self.spec.axes.is_empty() {
            format!("variant {v}")
        } else {
            format!(
                "variant {v} ({})",
                self.describe_values(&self.variant(v).values)
            )
        }
    }

    /// `physics.friction = 0.4, sensor.latency = 0.02`.
    fn describe_values(&self, values: &[toml::Value]) -> String {
        let vals: Vec<String> = self
            .spec
            .axes
            .iter()
            .zip(values)
            .map(|(ax, x)| format!("{} = {}", ax.key, short_value(x)))
            .collect();
        vals.join(", ")
    }

    fn base_of(&self, values: &[toml::Value]) -> &Base {
        match self.scenario_axis {
            None => &self.bases[0],
            Some(a) => {
                let label = values[a].as_str().unwrap_or_default();
                self.bases
                    .iter()
                    .find(|b| b.label == label)
                    .expect("every label has a base")
            }
        }
    }

    /// The scenario document of the axis values `values` (described by
    /// `desc` in errors): the base's, each axis written at its dot path.
    fn document_of(
        &self,
        values: &[toml::Value],
        desc: &str,
    ) -> Result<ScenarioDocument, SweepError> {
        let base = self.base_of(values);
        let mut doc = base.doc.clone();
        for (a, axis) in self.spec.axes.iter().enumerate() {
            if Some(a) == self.scenario_axis {
                continue;
            }
            // An asset key (`motor.resistance`) edits this run's copy of the
            // robot asset; every other key, the scenario's table.
            let written = doc.set_drawn(&axis.key, &self.parsed_keys[a], values[a].clone());
            written.map_err(|r| {
                let mut e = SweepError::new(&self.spec.source, r).axis(&axis.key);
                e.variant = Some(desc.to_string());
                e
            })?;
        }
        Ok(doc)
    }

    /// A scenario document through the scenario checks (compiled from its
    /// table, no text written).
    fn validated(&self, doc: &ScenarioDocument, desc: &str) -> Result<Scenario, SweepError> {
        doc.compile().map_err(|e| self.variant_error(desc, e))
    }

    /// The scenario document of variant `v`, and the file its relative paths
    /// are anchored to.
    pub fn document(&self, v: usize) -> Result<(PathBuf, toml::Table), SweepError> {
        let doc = self.document_of(&self.variant(v).values, &self.describe(v))?;
        Ok((doc.path().to_path_buf(), doc.table().clone()))
    }

    /// Variant `v` as a scenario document (its robot asset included).
    pub fn scenario_document(&self, v: usize) -> Result<ScenarioDocument, SweepError> {
        self.document_of(&self.variant(v).values, &self.describe(v))
    }

    /// The validated scenario of variant `v`.
    pub fn scenario(&self, v: usize) -> Result<Scenario, SweepError> {
        let values = self.variant(v).values;
        // The description only when an error needs it (this runs once per run).
        let doc = self.document_of(&values, "").map_err(|e| SweepError {
            variant: Some(self.describe(v)),
            ..e
        })?;
        doc.compile()
            .map_err(|e| self.variant_error(&self.describe(v), e))
    }

    /// Variant `v` as a scenario file that `garcia-twin run` reads from
    /// anywhere (robot asset made absolute), with the noise seed `seed`.
    /// A variant that edits the robot asset has no such file: its asset is
    /// not on disk, and a scenario file cannot carry one.
    pub fn standalone_toml(&self, v: usize, seed: Option<u64>) -> Result<String, SweepError> {
        if let Some(axis) = self.asset_axis() {
            return Err(SweepError::new(
                &self.spec.source,
                format!(
                    "{} edits the robot asset (axis `{}`), which a scenario file cannot \
                     carry: run the sweep, or write the asset with that value and \
                     point the scenario's `[robot] asset` at it",
                    self.describe(v),
                    axis.key
                ),
            ));
        }
        let (path, mut doc) = self.document(v)?;
        if let Some(toml::Value::Table(robot)) = doc.get_mut("robot")
            && let Some(toml::Value::String(asset)) = robot.get_mut("asset")
        {
            let abs = path.parent().unwrap_or(Path::new("")).join(&*asset);
            *asset = std::path::absolute(&abs)
                .unwrap_or(abs)
                .to_string_lossy()
                .into_owned();
        }
        if let Some(s) = seed {
            doc.insert("seed".into(), toml::Value::Integer(s as i64));
        }
        let head = format!(
            "# {} of {} ({})\n",
            self.describe(v),
            self.spec.source.display(),
            path.display()
        );
        toml::to_string(&doc).map(|t| head + &t).map_err(|e| {
            SweepError::new(&self.spec.source, format!("cannot write the variant: {e}"))
        })
    }

    /// The first axis whose key is the robot asset's, if any.
    fn asset_axis(&self) -> Option<&Axis> {
        self.spec
            .axes
            .iter()
            .enumerate()
            .find(|(a, axis)| Some(*a) != self.scenario_axis && home_of(&axis.key) == Home::Asset)
            .map(|(_, axis)| axis)
    }

    /// Run `i` as a scenario file that `garcia-twin run` reads from anywhere
    /// ([`Plan::standalone_toml`] with the run's noise seed), and its model.
    pub fn run_toml(&self, i: u64) -> Result<(PlantKind, String), SweepError> {
        let id = self.run_id(i);
        let sc = self.scenario(id.variant)?;
        let toml = self.standalone_toml(
            id.variant,
            Some(sc.seed.wrapping_add(id.seed_offset as u64)),
        )?;
        Ok((id.model, toml))
    }

    /// A scenario error of a variant (described by `desc`), blamed on the axis it concerns.
    fn variant_error(&self, desc: &str, mut e: ConfigError) -> SweepError {
        e.file = super::shown(&e.file);
        let axis = self.spec.axes.iter().find(|a| {
            a.key == e.key
                || a.key.starts_with(&format!("{}.", e.key))
                || a.key.starts_with(&format!("{}[", e.key))
                || e.key.starts_with(&format!("{}.", a.key))
        });
        if let Some((unknown, expected)) = parse_unknown(&e.reason)
            && e.reason.starts_with("unknown field")
            && let Some(axis) = axis
        {
            // The misspelt segment is the last of the error's key; keep what
            // follows it in the axis key.
            let parent = e.key.rsplit_once('.').map_or("", |p| p.0);
            let tail = axis.key.strip_prefix(&e.key).unwrap_or("");
            let exp: Vec<&str> = expected.iter().map(String::as_str).collect();
            // Real keys only: the whole axis key against every key a scenario
            // document has, the asset's among them (case-insensitively), else
            // the misspelt segment's neighbours that make a real key.
            let real = crate::sim::document::known_keys();
            let plain = crate::model::registry::strip_indices(&axis.key);
            let mut suggestions: Vec<String> = super::close_to(&plain, &real)
                .into_iter()
                .map(str::to_string)
                .collect();
            if suggestions.is_empty() {
                suggestions = nearest(&unknown, &exp)
                    .into_iter()
                    .map(|k| {
                        if parent.is_empty() {
                            format!("{k}{tail}")
                        } else {
                            format!("{parent}.{k}{tail}")
                        }
                    })
                    .filter(|k| real.contains(&crate::model::registry::strip_indices(k).as_str()))
                    .collect();
            }
            return SweepError {
                file: self.spec.source.clone(),
                axis: Some(axis.key.clone()),
                variant: None,
                reason: format!(
                    "unknown key `{}` in the {} {}",
                    e.key,
                    match home_of(&axis.key) {
                        Home::Asset => "robot asset",
                        Home::Scenario => "scenario",
                    },
                    e.file.display()
                ),
                suggestions,
            };
        }
        SweepError {
            file: self.spec.source.clone(),
            axis: axis.map(|a| a.key.clone()),
            variant: Some(desc.to_string()),
            reason: e.to_string(),
            suggestions: Vec::new(),
        }
    }

    /// The sweep's identity: FNV-1a (64 bit) of the resolved spec without its
    /// paths, the explicit points if any, and the text of every scenario
    /// document and robot asset it starts from. Shards of one sweep share it;
    /// editing the sweep, a scenario or the robot changes it.
    pub fn hash(&self) -> String {
        let mut spec = serde_json::to_value(&self.spec).expect("a spec serialises");
        if let Some(o) = spec.as_object_mut() {
            o.remove("source");
            o.remove("base");
        }
        let mut h = Fnv64::default();
        h.write(spec.to_string().as_bytes());
        match &self.points {
            // Explicit points are not in the spec.
            Points::List(p) => {
                for row in p {
                    h.write(toml::Value::Array(row.clone()).to_string().as_bytes());
                }
            }
            // The spec fixes the points; the algorithm that draws them, too.
            Points::Random { .. } => h.write(b"random: ChaCha8 draw v * axes + a"),
            Points::LatinHypercube(_) => {
                h.write(b"latin_hypercube: Feistel strata, ChaCha8 offsets")
            }
            Points::Posterior { .. } => {
                h.write(b"posterior: ChaCha8 stream v, Cholesky, rejection to the hard ranges")
            }
            Points::Grid { .. } => {}
        }
        for b in &self.bases {
            h.write(b.label.as_bytes());
            h.write(b.fingerprint.as_bytes());
        }
        format!("fnv1a64:{:016x}", h.0)
    }
}

/// The points of a posterior design: its posterior checked, and each of its
/// draws made once, so that a draw the hard ranges refuse (they hold almost
/// no mass) is an error here, naming the key, not in a run.
fn posterior_points(spec: &Spec) -> Result<Points, SweepError> {
    let Design::Posterior {
        samples,
        seed,
        file,
        keys,
        mean,
        covariance,
    } = &spec.design
    else {
        unreachable!("called for a posterior design")
    };
    let err =
        |e: crate::error::ConfigError| SweepError::new(&spec.source, format!("`posterior`: {e}"));
    let posterior = Posterior::new(file, "", keys, mean, covariance).map_err(err)?;
    for v in 0..*samples {
        posterior.draw_at(*seed, v as u64).map_err(err)?;
    }
    Ok(Points::Posterior {
        posterior,
        samples: *samples,
        seed: *seed,
    })
}

/// FNV-1a, 64 bit: a stable hash (std's `DefaultHasher` may change between Rust releases).
struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") differ.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
    }
}

fn load_base(sweep: &Path, label: &str, path: &Path) -> Result<Base, SweepError> {
    // A `scenario` axis's error names the axis (the caller adds it).
    let what = if label.is_empty() {
        "`base`: the base scenario"
    } else {
        "the scenario"
    };
    let shown = super::shown(path);
    let text = std::fs::read_to_string(path).map_err(|e| {
        SweepError::new(
            sweep,
            format!("{what} {} cannot be read: {e}", shown.display()),
        )
    })?;
    let table: toml::Table = crate::error::parse_toml(path, &text).map_err(|mut e| {
        e.file = shown.clone();
        SweepError::new(
            sweep,
            format!("{what} {} is not valid TOML: {e}", shown.display()),
        )
    })?;
    let mut fingerprint = text;
    if let Some(asset) = table
        .get("robot")
        .and_then(|r| r.get("asset"))
        .and_then(|a| a.as_str())
        && let Ok(t) = std::fs::read_to_string(path.parent().unwrap_or(Path::new("")).join(asset))
    {
        fingerprint += &t;
    }
    Ok(Base {
        label: label.to_string(),
        // From the table, as a variant is: an error is placed by the table
        // written out, whether or not an axis edited it.
        doc: ScenarioDocument::from_table(path, table),
        fingerprint,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_land_at_their_dot_paths() {
        let mut doc: toml::Table = toml::from_str(
            "[physics]\ndt = 0.001\n[[arena.obstacles]]\nshape = \"circle\"\nradius = 0.1\n",
        )
        .unwrap();
        let set = |doc: &mut toml::Table, k: &str, v: toml::Value| {
            crate::sim::document::set_path(doc, &parse_key(k).unwrap(), v)
        };
        set(&mut doc, "physics.friction", 0.3.into()).unwrap();
        set(&mut doc, "sensor.latency", 0.02.into()).unwrap();
        set(&mut doc, "arena.obstacles[0].radius", 0.2.into()).unwrap();
        set(&mut doc, "duration", 5.0.into()).unwrap();
        assert_eq!(doc["physics"]["friction"].as_float(), Some(0.3));
        assert_eq!(doc["physics"]["dt"].as_float(), Some(0.001));
        assert_eq!(doc["sensor"]["latency"].as_float(), Some(0.02));
        assert_eq!(doc["arena"]["obstacles"][0]["radius"].as_float(), Some(0.2));
        assert_eq!(doc["duration"].as_float(), Some(5.0));
        let e = set(&mut doc, "physics.dt.x", 1.0.into()).unwrap_err();
        assert!(e.contains("`physics.dt` is a number"), "{e}");
        let e = set(&mut doc, "arena.obstacles[3].radius", 1.0.into()).unwrap_err();
        assert!(e.contains("index 3 is out of range"), "{e}");
    }
}
