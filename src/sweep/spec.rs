//! The sweep file (`sweeps/*.toml`): a base scenario, the axes to vary, the
//! design, the models and the noise seeds. See docs/sweeps.md for every key.

use std::path::{Path, PathBuf};

use clap::ValueEnum;
use serde::{Deserialize, Serialize};

use super::SweepError;
use crate::metrics::DEFAULT_SETTLE_TOL;
use crate::sim::Model;

/// The file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: Option<String>,
    #[serde(default)]
    description: String,
    base: Option<PathBuf>,
    models: Option<Vec<String>>,
    #[serde(default)]
    design: DesignKind,
    samples: Option<usize>,
    seed: Option<u64>,
    seeds: Option<u32>,
    settle_tol: Option<f64>,
    #[serde(default, rename = "axis")]
    axes: Vec<AxisFile>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum DesignKind {
    #[default]
    Grid,
    Random,
    LatinHypercube,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    key: String,
    values: Option<Vec<toml::Value>>,
    linspace: Option<[f64; 3]>,
    logspace: Option<[f64; 3]>,
    range: Option<[f64; 2]>,
    #[serde(default)]
    log: bool,
    zip: Option<String>,
}

/// How the design points are chosen.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Design {
    /// The Cartesian product of the axes (zip groups vary together).
    Grid,
    /// `samples` points drawn uniformly in the axes' ranges.
    Random { samples: usize, seed: u64 },
    /// `samples` points, one in every stratum of every axis.
    LatinHypercube { samples: usize, seed: u64 },
}

/// The values of one axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Values {
    /// Any TOML values (numbers, strings, booleans, arrays).
    List(Vec<toml::Value>),
    /// `n` evenly spaced numbers, ends included.
    Linspace { start: f64, stop: f64, n: usize },
    /// `n` numbers in geometric progression from `start` to `stop` (both > 0), ends included.
    Logspace { start: f64, stop: f64, n: usize },
    /// A continuous range of a random or Latin-hypercube design.
    Range { lo: f64, hi: f64, log: bool },
}

/// One axis: a dot path of the scenario document and its values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// A dot path such as `physics.friction`, `controller.gains.k1`,
    /// `arena.obstacles[0].radius`, or `scenario` (values: scenario files
    /// relative to the directory of [`Spec::source`]).
    pub key: String,
    pub values: Values,
    /// Axes with the same zip name vary together (grid designs).
    pub zip: Option<String>,
}

impl Axis {
    /// An axis over a list of values.
    pub fn list<V: Into<toml::Value>>(key: &str, values: impl IntoIterator<Item = V>) -> Self {
        Self {
            key: key.into(),
            values: Values::List(values.into_iter().map(Into::into).collect()),
            zip: None,
        }
    }

    /// The key of the axis that selects the scenario file.
    pub const SCENARIO: &'static str = "scenario";
}

/// A resolved sweep: the file with its defaults filled in and its paths made
/// relative to the working directory. Build one with [`Spec::load`], or in
/// code with [`Spec::new`] and public fields, then check it with [`Spec::check`]
/// (which [`Plan::expand`](super::Plan::expand) calls).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spec {
    /// The sweep file, or a label for a sweep built in code; named in errors.
    pub source: PathBuf,
    pub name: String,
    pub description: String,
    /// The scenario every variant starts from (absent when a `scenario` axis chooses it).
    pub base: Option<PathBuf>,
    pub models: Vec<Model>,
    pub design: Design,
    pub axes: Vec<Axis>,
    /// Noise seeds per variant and model: the scenario's seed, seed + 1, …
    pub seeds: u32,
    /// Settling tolerance of the summaries \[m\].
    pub settle_tol: f64,
}

impl Spec {
    /// A grid sweep of `base` on the twin with no axes yet.
    pub fn new(name: &str, base: Option<PathBuf>) -> Self {
        Self {
            source: PathBuf::from(format!("<sweep {name}>")),
            name: name.into(),
            description: String::new(),
            base,
            models: vec![Model::Dynamic],
            design: Design::Grid,
            axes: Vec::new(),
            seeds: 1,
            settle_tol: DEFAULT_SETTLE_TOL,
        }
    }

    /// Read, resolve and check a sweep file.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SweepError::new(path, format!("cannot read the sweep file: {e}")))?;
        Self::from_toml(path, &text)
    }

    /// Parse sweep text; `path` names the file and anchors relative paths.
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, SweepError> {
        let f: File = crate::error::parse_toml(path, text).map_err(|e| {
            let mut err = SweepError::new(path, format!("`{}`: {}", e.key, e.reason));
            if let Some((unknown, expected)) = super::parse_unknown(&e.reason) {
                let exp: Vec<&str> = expected.iter().map(String::as_str).collect();
                err.suggestions = super::nearest(&unknown, &exp)
                    .into_iter()
                    .map(str::to_string)
                    .collect();
            }
            err
        })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let name = f.name.unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        });
        let models = match f.models {
            None => vec![Model::Dynamic],
            Some(list) => list
                .iter()
                .map(|m| {
                    Model::from_str(m, false).map_err(|_| {
                        let names: Vec<String> = Model::value_variants()
                            .iter()
                            .filter_map(|v| v.to_possible_value())
                            .map(|p| format!("`{}`", p.get_name()))
                            .collect();
                        SweepError::new(
                            path,
                            format!(
                                "`models`: unknown model `{m}` (one of {})",
                                names.join(", ")
                            ),
                        )
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        let need_samples = |what: &str| {
            f.samples.ok_or_else(|| {
                SweepError::new(
                    path,
                    format!("`samples`: design = \"{what}\" needs `samples`"),
                )
            })
        };
        let design = match f.design {
            DesignKind::Grid => {
                for (k, v) in [("samples", f.samples.is_some()), ("seed", f.seed.is_some())] {
                    if v {
                        return Err(SweepError::new(
                            path,
                            format!(
                                "`{k}`: only random and latin_hypercube designs take `{k}` (the noise seeds are `seeds`)"
                            ),
                        ));
                    }
                }
                Design::Grid
            }
            DesignKind::Random => Design::Random {
                samples: need_samples("random")?,
                seed: f.seed.unwrap_or(0),
            },
            DesignKind::LatinHypercube => Design::LatinHypercube {
                samples: need_samples("latin_hypercube")?,
                seed: f.seed.unwrap_or(0),
            },
        };
        let mut axes = Vec::new();
        for a in f.axes {
            let given: Vec<&str> = [
                ("values", a.values.is_some()),
                ("linspace", a.linspace.is_some()),
                ("logspace", a.logspace.is_some()),
                ("range", a.range.is_some()),
            ]
            .into_iter()
            .filter_map(|(k, v)| v.then_some(k))
            .collect();
            let err = |r: String| SweepError::new(path, r).axis(&a.key);
            if given.len() != 1 {
                return Err(err(format!(
                    "give exactly one of `values`, `linspace`, `logspace`, `range` (got {})",
                    if given.is_empty() {
                        "none".to_string()
                    } else {
                        given.join(", ")
                    }
                )));
            }
            if a.log && a.range.is_none() {
                return Err(err("`log` applies to a `range`".into()));
            }
            let count = |x: f64, what: &str| {
                if x >= 1.0 && x.fract() == 0.0 && x <= 1e9 {
                    Ok(x as usize)
                } else {
                    Err(err(format!(
                        "`{what}`: the number of values must be a whole number ≥ 1, got {x}"
                    )))
                }
            };
            let values = if let Some(v) = a.values {
                Values::List(v)
            } else if let Some([start, stop, n]) = a.linspace {
                Values::Linspace {
                    start,
                    stop,
                    n: count(n, "linspace")?,
                }
            } else if let Some([start, stop, n]) = a.logspace {
                Values::Logspace {
                    start,
                    stop,
                    n: count(n, "logspace")?,
                }
            } else {
                let [lo, hi] = a.range.expect("one of four");
                Values::Range { lo, hi, log: a.log }
            };
            axes.push(Axis {
                key: a.key,
                values,
                zip: a.zip,
            });
        }
        let spec = Spec {
            source: path.to_path_buf(),
            name,
            description: f.description,
            base: f.base.map(|b| dir.join(b)),
            models,
            design,
            axes,
            seeds: f.seeds.unwrap_or(1),
            settle_tol: f.settle_tol.unwrap_or(DEFAULT_SETTLE_TOL),
        };
        spec.check()?;
        Ok(spec)
    }

    /// Check everything that does not need the scenario: names, counts, ranges, zip groups.
    pub fn check(&self) -> Result<(), SweepError> {
        let file = self.source.as_path();
        let err = |r: String| SweepError::new(file, r);
        if self.name.trim().is_empty() || self.name.contains(['/', '\\']) {
            return Err(err(format!(
                "`name`: `{}` must be non-empty, without path separators",
                self.name
            )));
        }
        if self.models.is_empty() {
            return Err(err("`models`: needs at least one model".into()));
        }
        if let Some((_, m)) = self
            .models
            .iter()
            .enumerate()
            .find(|(i, m)| self.models[..*i].contains(m))
        {
            return Err(err(format!("`models`: `{}` is listed twice", m.name())));
        }
        if self.seeds == 0 {
            return Err(err("`seeds`: must be ≥ 1".into()));
        }
        if !(self.settle_tol.is_finite() && self.settle_tol > 0.0) {
            return Err(err(format!(
                "`settle_tol`: must be > 0, got {}",
                self.settle_tol
            )));
        }
        let has_scenario_axis = self.axes.iter().any(|a| a.key == Axis::SCENARIO);
        match (&self.base, has_scenario_axis) {
            (None, false) => {
                return Err(err(
                    "`base`: a sweep needs a base scenario (or a `scenario` axis)".into(),
                ));
            }
            (Some(_), true) => {
                return Err(err(
                    "`base`: give a base scenario or a `scenario` axis, not both".into(),
                ));
            }
            _ => {}
        }
        let random = match self.design {
            Design::Grid => false,
            Design::Random { samples, .. } | Design::LatinHypercube { samples, .. } => {
                if samples == 0 {
                    return Err(err("`samples`: must be ≥ 1".into()));
                }
                true
            }
        };
        let mut keys = std::collections::HashSet::new();
        for a in &self.axes {
            let aerr = |r: String| SweepError::new(file, r).axis(&a.key);
            parse_key(&a.key).map_err(&aerr)?;
            if !keys.insert(a.key.as_str()) {
                return Err(aerr("the key appears in two axes".into()));
            }
            if RESERVED.contains(&a.key.as_str()) {
                return Err(aerr(format!(
                    "`{}` is a column of the results; the noise seed is swept by `seeds = N`",
                    a.key
                )));
            }
            let finite = |what: &str, xs: &[f64]| match xs.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(aerr(format!("`{what}`: {x} is not a finite number"))),
                None => Ok(()),
            };
            match &a.values {
                Values::List(v) => {
                    if v.is_empty() {
                        return Err(aerr("`values` is empty".into()));
                    }
                    if a.key == Axis::SCENARIO
                        && let Some(x) = v.iter().find(|x| !x.is_str())
                    {
                        return Err(aerr(format!(
                            "`values`: scenario files are strings, got {x}"
                        )));
                    }
                }
                Values::Linspace { start, stop, n } => {
                    finite("linspace", &[*start, *stop])?;
                    if *n == 0 {
                        return Err(aerr("`linspace`: n must be ≥ 1".into()));
                    }
                }
                Values::Logspace { start, stop, n } => {
                    finite("logspace", &[*start, *stop])?;
                    if *start <= 0.0 || *stop <= 0.0 {
                        return Err(aerr(format!(
                            "`logspace`: start and stop are the first and last values and must be > 0, got [{start}, {stop}]"
                        )));
                    }
                    if *n == 0 {
                        return Err(aerr("`logspace`: n must be ≥ 1".into()));
                    }
                }
                Values::Range { lo, hi, log } => {
                    finite("range", &[*lo, *hi])?;
                    if lo >= hi {
                        return Err(aerr(format!("`range`: needs lo < hi, got [{lo}, {hi}]")));
                    }
                    if *log && *lo <= 0.0 {
                        return Err(aerr(format!(
                            "`range` with `log = true`: needs lo > 0, got {lo}"
                        )));
                    }
                }
            }
            let is_range = matches!(a.values, Values::Range { .. });
            if random && !is_range {
                return Err(aerr(
                    "random and latin_hypercube designs draw every axis from a `range = [lo, hi]`"
                        .into(),
                ));
            }
            if !random && is_range {
                return Err(aerr(
                    "`range` needs design = \"random\" or \"latin_hypercube\"; a grid takes `values`, `linspace` or `logspace`"
                        .into(),
                ));
            }
            if random && a.zip.is_some() {
                return Err(aerr("`zip` applies to grid designs".into()));
            }
        }
        // Zip groups: every axis of a group has the same number of values.
        for (name, members) in self.zip_groups() {
            let Some(name) = name else { continue };
            let lens: Vec<(usize, &str)> = members
                .iter()
                .map(|&i| (self.axes[i].len(), self.axes[i].key.as_str()))
                .collect();
            if lens.iter().any(|l| l.0 != lens[0].0) {
                let list: Vec<String> =
                    lens.iter().map(|(n, k)| format!("`{k}` has {n}")).collect();
                return Err(SweepError::new(
                    file,
                    format!(
                        "zip group `{name}`: its axes must have the same number of values ({})",
                        list.join(", ")
                    ),
                )
                .axis(lens[1..].iter().find(|l| l.0 != lens[0].0).expect("some").1));
            }
        }
        Ok(())
    }

    /// The grid's groups in order of first appearance: (zip name, axis indices).
    pub fn zip_groups(&self) -> Vec<(Option<&str>, Vec<usize>)> {
        let mut groups: Vec<(Option<&str>, Vec<usize>)> = Vec::new();
        for (i, a) in self.axes.iter().enumerate() {
            match a.zip.as_deref() {
                Some(z) => match groups.iter_mut().find(|g| g.0 == Some(z)) {
                    Some(g) => g.1.push(i),
                    None => groups.push((Some(z), vec![i])),
                },
                None => groups.push((None, vec![i])),
            }
        }
        groups
    }
}

impl Axis {
    /// Number of values of a grid axis (1 for a range).
    pub fn len(&self) -> usize {
        match &self.values {
            Values::List(v) => v.len(),
            Values::Linspace { n, .. } | Values::Logspace { n, .. } => *n,
            Values::Range { .. } => 1,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of a grid axis.
    pub fn grid_values(&self) -> Vec<toml::Value> {
        let floats = |v: Vec<f64>| v.into_iter().map(toml::Value::Float).collect();
        match &self.values {
            Values::List(v) => v.clone(),
            Values::Linspace { start, stop, n } => {
                floats(super::design::linspace(*start, *stop, *n))
            }
            Values::Logspace { start, stop, n } => {
                floats(super::design::logspace(*start, *stop, *n))
            }
            Values::Range { .. } => Vec::new(),
        }
    }
}

/// Column names of the results that an axis may not take.
pub const RESERVED: &[&str] = &["run", "model", "seed", "status", "error", "wall_s"];

/// One step of a dot path: a table key, or an index into an array.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeyPart {
    Key(String),
    Index(usize),
}

/// `a.b[2].c` → `[Key(a), Key(b), Index(2), Key(c)]`.
pub fn parse_key(key: &str) -> Result<Vec<KeyPart>, String> {
    let bad = || {
        format!(
            "`{key}` is not a dot path of the scenario (like `physics.friction` or `arena.obstacles[0].radius`)"
        )
    };
    let mut parts = Vec::new();
    for seg in key.split('.') {
        let (name, mut rest) = seg.split_at(seg.find('[').unwrap_or(seg.len()));
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad());
        }
        parts.push(KeyPart::Key(name.into()));
        while !rest.is_empty() {
            let inner = rest.strip_prefix('[').ok_or_else(bad)?;
            let (idx, after) = inner.split_once(']').ok_or_else(bad)?;
            parts.push(KeyPart::Index(idx.parse().map_err(|_| bad())?));
            rest = after;
        }
    }
    Ok(parts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_paths_with_indices() {
        assert_eq!(
            parse_key("arena.obstacles[1].radius").unwrap(),
            [
                KeyPart::Key("arena".into()),
                KeyPart::Key("obstacles".into()),
                KeyPart::Index(1),
                KeyPart::Key("radius".into())
            ]
        );
        for bad in ["", "a..b", "a[x]", "a[1", "a b", ".a"] {
            assert!(parse_key(bad).is_err(), "{bad}");
        }
    }
}
