//! A scenario document: the parsed TOML of a scenario and of its robot
//! asset, edited key by key and compiled into a [`Scenario`] without writing
//! text and parsing it again.
//!
//! Every value has one dotted key, the parameter registry's
//! ([`crate::model::registry`]): `physics.friction`, `controller.gains.k1`,
//! `arena.obstacles[0].radius` (an element of an array of tables by its
//! index). Keys of the tables `geometry`, `inertia`, `wheels`, `motor` and
//! `wheel_speed_loop` are the robot asset's (`geometry.wheel_radius`,
//! `motor.resistance`); every other key is the scenario's. The scenario's
//! `[robot]` table overrides some of the asset's values for this scenario
//! only (`robot.mass` over `inertia.mass`, `robot.wheel_radius` over
//! `geometry.wheel_radius`, `robot.payload` adds a point mass): setting the
//! asset key changes what the override starts from, not the override.
//!
//! The document owns a copy of both tables: [`ScenarioDocument::set`] never
//! writes a file. [`ScenarioDocument::to_toml`] and
//! [`ScenarioDocument::asset_to_toml`] give the edited texts.
//!
//! ```
//! use garcia_twin::sim::document::ScenarioDocument;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper_table1.toml");
//! let mut doc = ScenarioDocument::load(path)?;
//! doc.set("physics.friction", 0.5)?;
//! doc.set("motor.resistance", 11.0)?; // the asset's table
//! assert_eq!(doc.get_f64("physics.friction"), Some(0.5));
//!
//! // A misspelt key names the real one; a value no robot has is refused in words.
//! let e = doc.set("physics.fricton", 0.5).unwrap_err();
//! assert!(e.reason.contains("did you mean `physics.friction`?"), "{e}");
//! let e = doc.set("physics.friction", 20.0).unwrap_err();
//! assert_eq!(e.key, "physics.friction");
//! assert!(e.reason.starts_with("must be ≤ 10"), "{e}");
//!
//! let scenario = doc.compile()?;
//! assert_eq!(scenario.env.friction, 0.5);
//! assert_eq!(scenario.robot.motor.resistance, 11.0);
//! # Ok::<(), garcia_twin::error::ConfigError>(())
//! ```

use std::path::{Path, PathBuf};

use crate::error::{Checker, ConfigError, parse_toml};
use crate::model::registry::{self, Home};
use crate::sim::scenario::{Scenario, Source};

/// The tables of a robot asset: a key under one of them is the asset's.
pub const ASSET_TABLES: &[&str] = &[
    "geometry",
    "inertia",
    "wheels",
    "motor",
    "wheel_speed_loop",
    "firmware",
];

/// An asset's keys that are not numbers (so not in the registry).
pub const OTHER_ASSET_KEYS: &[&str] = &["wheel_speed_loop.feedforward"];

/// Keys a document may set beyond the registry's numbers and
/// [`registry::OTHER_SCENARIO_KEYS`]: whole lists and the keys of their
/// elements.
const OTHER_DOCUMENT_KEYS: &[&str] = &[
    "arena.obstacles",
    "arena.obstacles.shape",
    "commands.twist",
    "expect",
    "expect.metric",
    "expect.min",
    "expect.max",
];

/// Registry keys of one column of a schedule (`controller.speed = [[t, v], …]`):
/// they name a value's position in an error, and are not set on their own.
const COLUMNS: &[&str] = &[
    "controller.speed.t",
    "commands.t",
    "commands.twist.v",
    "commands.twist.omega",
];

/// One step of a dot path: a table key, or an index into an array.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeyPart {
    /// A table's key.
    Key(String),
    /// An array's element.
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

/// Which file a key belongs to: the asset's tables ([`ASSET_TABLES`]), else
/// the scenario.
pub fn home_of(key: &str) -> Home {
    let first = key.split(['.', '[']).next().unwrap_or_default();
    if ASSET_TABLES.contains(&first) {
        Home::Asset
    } else {
        Home::Scenario
    }
}

/// Every key a document can get and set, without array indices: the
/// registry's numbers (but not a schedule's columns) and the keys that are
/// not numbers, scenario keys first.
pub fn known_keys() -> Vec<&'static str> {
    let numbers = registry::PARAMS
        .iter()
        .map(|p| p.key)
        .filter(|k| !COLUMNS.contains(k));
    let scenario: Vec<&str> = numbers
        .clone()
        .filter(|k| home_of(k) == Home::Scenario)
        .chain(registry::OTHER_SCENARIO_KEYS.iter().copied())
        .chain(OTHER_DOCUMENT_KEYS.iter().copied())
        .collect();
    scenario
        .into_iter()
        .chain(numbers.filter(|k| home_of(k) == Home::Asset))
        .chain(OTHER_ASSET_KEYS.iter().copied())
        .collect()
}

/// A parsed file: its table, and its text while the table is the file as read.
#[derive(Debug, Clone, PartialEq)]
struct Parsed {
    path: PathBuf,
    table: toml::Table,
    /// The file's text until the first edit: it places a type error on its
    /// line, as loading the file does.
    text: Option<String>,
}

impl Parsed {
    fn source(&self) -> Source<'_> {
        Source {
            path: &self.path,
            table: &self.table,
            text: self.text.as_deref(),
        }
    }
}

/// A scenario and its robot asset as parsed TOML tables, edited by dotted
/// key and compiled into a [`Scenario`] (see the [module documentation](self)).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioDocument {
    scenario: Parsed,
    /// The asset `[robot] asset` named when the document was read (`None`
    /// if it could not be read: compiling then reports why, as loading the
    /// file does).
    asset: Option<Parsed>,
}

impl ScenarioDocument {
    /// Read a scenario file and the robot asset it names.
    ///
    /// Errors: the file cannot be read, or is not TOML. A missing or broken
    /// asset is reported by [`ScenarioDocument::compile`], in its turn among
    /// the scenario's checks.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = crate::sim::scenario::read_scenario_file(path)?;
        Self::from_toml(path, &text)
    }

    /// A scenario from its text; `path` names it in errors and anchors the
    /// relative asset path (the asset is read from disk).
    pub fn from_toml(path: impl AsRef<Path>, text: &str) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let table: toml::Table = parse_toml(path, text)?;
        let text = crate::error::checked_text(path, text)?;
        let mut doc = Self::from_table(path, table);
        doc.scenario.text = Some(text.to_string());
        Ok(doc)
    }

    /// A scenario from a parsed table (as if read from `path`), with the
    /// asset its `[robot] asset` names read from disk if it can be.
    pub fn from_table(path: impl AsRef<Path>, table: toml::Table) -> Self {
        let scenario = Parsed {
            path: path.as_ref().to_path_buf(),
            table,
            text: None,
        };
        let mut doc = Self {
            scenario,
            asset: None,
        };
        doc.reload_asset();
        doc
    }

    /// The scenario file: it names the document in errors and anchors the
    /// relative asset path.
    pub fn path(&self) -> &Path {
        &self.scenario.path
    }

    /// The scenario's table, as edited.
    pub fn table(&self) -> &toml::Table {
        &self.scenario.table
    }

    /// The robot asset's file, if it was read.
    pub fn asset_path(&self) -> Option<&Path> {
        self.asset.as_ref().map(|a| a.path.as_path())
    }

    /// The robot asset's table, as edited, if it was read.
    pub fn asset_table(&self) -> Option<&toml::Table> {
        self.asset.as_ref().map(|a| &a.table)
    }

    /// The asset file the table's `[robot] asset` names, relative to the
    /// scenario file (as [`Scenario::load`] resolves it).
    fn named_asset(&self) -> Option<PathBuf> {
        let rel = self.scenario.table.get("robot")?.get("asset")?.as_str()?;
        let base = self.scenario.path.parent().unwrap_or(Path::new("."));
        Some(base.join(rel))
    }

    /// Read the asset the table names (none if it cannot be read or parsed).
    fn reload_asset(&mut self) {
        self.asset = self.named_asset().and_then(|path| {
            let text = std::fs::read_to_string(&path).ok()?;
            let table: toml::Table = parse_toml(&path, &text).ok()?;
            let text = crate::error::checked_text(&path, &text).ok()?.to_string();
            Some(Parsed {
                path,
                table,
                text: Some(text),
            })
        });
    }

    /// The value at `key` as written (a scenario key in the scenario, an
    /// asset key in the asset), `None` if the file leaves it out.
    pub fn get(&self, key: &str) -> Option<toml::Value> {
        let parts = parse_key(key).ok()?;
        let table = match home_of(key) {
            Home::Scenario => &self.scenario.table,
            Home::Asset => &self.asset.as_ref()?.table,
        };
        get_path(table, &parts).cloned()
    }

    /// The number at `key`: as written, else the registry's default
    /// ([`registry::Param::default`]); `None` for a key that is not a
    /// number or has no default.
    pub fn get_f64(&self, key: &str) -> Option<f64> {
        match self.get(key) {
            Some(toml::Value::Float(x)) => Some(x),
            Some(toml::Value::Integer(i)) => Some(i as f64),
            Some(_) => None,
            None => registry::find(key).and_then(|p| p.default),
        }
    }

    /// Set `key` to `value`, in the scenario's table or the asset's.
    ///
    /// Refused, with a [`ConfigError`] naming the file and the key:
    /// - a key that is no key of a scenario or an asset, with the nearest
    ///   real keys ("unknown key; did you mean `physics.friction`?");
    /// - a registry key given something other than a number (or a list of
    ///   numbers), or a number outside its hard range, in the registry's
    ///   words ("must be ≤ 10 (the largest value the twin takes), got 20");
    ///   text is left to the compiler for a key whose file also takes a word
    ///   ([`WORD_KEYS`]: `controller.rate_hz = "continuous"`), as a sweep's
    ///   axis value is;
    /// - an element of an array that has no such element;
    /// - an asset key when the asset could not be read.
    ///
    /// Everything else (a value of the wrong shape, a check across keys) is
    /// reported by [`ScenarioDocument::compile`]. Setting `robot.asset`
    /// reads the asset it names.
    pub fn set(&mut self, key: &str, value: impl Into<toml::Value>) -> Result<(), ConfigError> {
        let value = value.into();
        let home = home_of(key);
        let file = match (home, &self.asset) {
            (Home::Asset, Some(a)) => a.path.clone(),
            (Home::Asset, None) => {
                return Err(ConfigError::new(
                    &self.scenario.path,
                    key,
                    "an asset key, but the robot asset `[robot] asset` names could not be read",
                ));
            }
            (Home::Scenario, _) => self.scenario.path.clone(),
        };
        let err = |reason: String| ConfigError::new(&file, key, reason);
        parse_key(key).map_err(err)?;
        let plain = registry::strip_indices(key);
        let known = known_keys();
        if !known.contains(&plain.as_str()) {
            let hint = crate::text::did_you_mean(&crate::text::close_to(&plain, &known))
                .map_or(String::new(), |h| format!("; {h}"));
            let what = match home {
                Home::Scenario => "a scenario",
                Home::Asset => "a robot asset",
            };
            return Err(err(format!("unknown key: not a key of {what}{hint}")));
        }
        let word = value.is_str() && WORD_KEYS.contains(&plain.as_str());
        if registry::find(key).is_some() && !word {
            if !holds_numbers(&value) {
                return Err(err(format!("must be a number, got {value}")));
            }
            Checker::new(&file).params_in_value(key, &value)?;
        }
        self.set_unchecked(key, value).map_err(err)?;
        if key == "robot.asset" {
            self.reload_asset();
        }
        Ok(())
    }

    /// Write `value` at `key` without checking the key or the value (they
    /// are checked when the document is compiled, as a file's are), creating
    /// missing tables; an asset key goes into the asset's table. Errors: the
    /// key is not a dot path, or a step of it is not a table or an array
    /// with that element. What a sweep uses: an unknown key is then reported
    /// by the compiler's own words.
    pub fn set_unchecked(&mut self, key: &str, value: toml::Value) -> Result<(), String> {
        let parts = parse_key(key)?;
        let parsed = match home_of(key) {
            Home::Scenario => &mut self.scenario,
            Home::Asset => self
                .asset
                .as_mut()
                .ok_or("an asset key, but the robot asset could not be read")?,
        };
        // On a copy: a refused path leaves no table it created behind.
        let mut table = parsed.table.clone();
        set_path(&mut table, &parts, value)?;
        parsed.table = table;
        parsed.text = None;
        Ok(())
    }

    /// Write a drawn `value` at registry key `key` (`parts`, its
    /// [`parse_key`]) unchecked until compiled: an asset key into this
    /// document's copy of the robot asset, any other into the scenario's
    /// table. The one way a sweep writes a variant's axis and the Python
    /// environments a posterior's draw.
    pub fn set_drawn(
        &mut self,
        key: &str,
        parts: &[KeyPart],
        value: toml::Value,
    ) -> Result<(), String> {
        match home_of(key) {
            Home::Asset => self.set_unchecked(key, value),
            Home::Scenario => self.set_in_scenario(parts, value),
        }
    }

    /// Write `value` at the dot path `parts` of the scenario's table,
    /// whatever the key's home (a sweep's axis: an asset key there is
    /// reported by the compiler as a key the scenario does not have).
    pub(crate) fn set_in_scenario(
        &mut self,
        parts: &[KeyPart],
        value: toml::Value,
    ) -> Result<(), String> {
        set_path(&mut self.scenario.table, parts, value)?;
        self.scenario.text = None;
        Ok(())
    }

    /// The keys this document can get and set: every key of
    /// [`known_keys`], with the keys inside an array of tables
    /// (`arena.obstacles`, `expect`) given for each element this document
    /// has (`arena.obstacles[0].radius`).
    pub fn keys(&self) -> Vec<String> {
        let mut out = Vec::new();
        for k in known_keys() {
            let array = ["arena.obstacles.", "expect."]
                .into_iter()
                .find(|a| k.starts_with(a));
            match array {
                None => out.push(k.to_string()),
                Some(a) => {
                    let list = a.trim_end_matches('.');
                    let leaf = &k[a.len()..];
                    let parts = parse_key(list).expect("a dot path");
                    let n = get_path(&self.scenario.table, &parts)
                        .and_then(|v| v.as_array())
                        .map_or(0, Vec::len);
                    out.extend((0..n).map(|i| format!("{list}[{i}].{leaf}")));
                }
            }
        }
        out
    }

    /// Compile the document into a validated [`Scenario`], with the checks
    /// and the error messages of [`Scenario::load`] on the same text.
    pub fn compile(&self) -> Result<Scenario, ConfigError> {
        Scenario::compile(
            self.scenario.source(),
            self.asset.as_ref().map(Parsed::source),
        )
    }

    /// The scenario's table as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.scenario.table).expect("a TOML table writes as TOML")
    }

    /// The asset's table as TOML text, if the asset was read.
    pub fn asset_to_toml(&self) -> Option<String> {
        self.asset
            .as_ref()
            .map(|a| toml::to_string(&a.table).expect("a TOML table writes as TOML"))
    }
}

/// Registry keys whose files take a word besides a number: the controller's
/// rate is a number of Hz or `"continuous"` (`sim::scenario::RateSpec`).
pub const WORD_KEYS: &[&str] = &["controller.rate_hz"];

/// Numbers only: a number, or a list (of lists) of numbers.
fn holds_numbers(v: &toml::Value) -> bool {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => true,
        toml::Value::Array(a) => a.iter().all(holds_numbers),
        _ => false,
    }
}

/// The value at the dot path `parts` of `table`.
fn get_path<'t>(table: &'t toml::Table, parts: &[KeyPart]) -> Option<&'t toml::Value> {
    let KeyPart::Key(first) = parts.first()? else {
        return None;
    };
    let mut cur = table.get(first)?;
    for part in &parts[1..] {
        cur = match (part, cur) {
            (KeyPart::Key(k), toml::Value::Table(t)) => t.get(k)?,
            (KeyPart::Index(n), toml::Value::Array(a)) => a.get(*n)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// Write `value` at the dot path `parts` of `doc`, creating missing tables.
pub(crate) fn set_path(
    doc: &mut toml::Table,
    parts: &[KeyPart],
    value: toml::Value,
) -> Result<(), String> {
    let mut here = String::new();
    let mut cur: &mut toml::Value = {
        let KeyPart::Key(k) = &parts[0] else {
            unreachable!("a key starts with a name")
        };
        here.push_str(k);
        if parts.len() == 1 {
            doc.insert(k.clone(), value);
            return Ok(());
        }
        doc.entry(k.clone()).or_insert_with(|| empty_for(&parts[1]))
    };
    for (i, part) in parts[1..].iter().enumerate() {
        let last = i + 2 == parts.len();
        let next = parts.get(i + 2);
        cur = match (part, cur) {
            (KeyPart::Key(k), toml::Value::Table(t)) => {
                here += &format!(".{k}");
                if last {
                    t.insert(k.clone(), value);
                    return Ok(());
                }
                t.entry(k.clone())
                    .or_insert_with(|| empty_for(next.expect("not last")))
            }
            (KeyPart::Index(n), toml::Value::Array(a)) => {
                let len = a.len();
                let Some(slot) = a.get_mut(*n) else {
                    return Err(format!(
                        "`{here}` has {len} element(s); index {n} is out of range"
                    ));
                };
                here += &format!("[{n}]");
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            (KeyPart::Key(_), other) => {
                return Err(format!(
                    "`{here}` is {} in the scenario, not a table",
                    type_name(other)
                ));
            }
            (KeyPart::Index(_), other) => {
                return Err(format!(
                    "`{here}` is {} in the scenario, not an array",
                    type_name(other)
                ));
            }
        };
    }
    unreachable!("the loop returns at the last part")
}

fn empty_for(next: &KeyPart) -> toml::Value {
    match next {
        KeyPart::Key(_) => toml::Value::Table(toml::Table::new()),
        KeyPart::Index(_) => toml::Value::Array(Vec::new()),
    }
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}
