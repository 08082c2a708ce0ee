//! A scenario file as a TOML document, edited by registry key and compiled.

use std::path::{Path, PathBuf};

use garcia_twin::error::ConfigError;
use garcia_twin::model::registry::{self, Home};
use garcia_twin::sim::scenario::Scenario;

/// The parsed file and where it came from (its robot asset is found from it).
#[derive(Debug, Clone)]
pub struct Document {
    pub path: PathBuf,
    table: toml::Table,
}

impl Document {
    /// Read and parse `path` (not yet checked: [`Document::compile`] does).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, "", format!("cannot be read: {e}")))?;
        let text = garcia_twin::error::checked_text(path, &text)?;
        let table = garcia_twin::error::parse_toml(path, text)?;
        Ok(Self {
            path: path.to_path_buf(),
            table,
        })
    }

    /// The scenario this document describes, checked as `garcia-twin run` checks it.
    pub fn compile(&self) -> Result<Scenario, ConfigError> {
        Scenario::from_toml(&self.path, &self.to_toml())
    }

    /// The document as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.table).expect("a parsed table serialises")
    }

    /// Every key `get` and `set` take.
    pub fn keys(&self) -> Vec<String> {
        registry::PARAMS
            .iter()
            .filter(|p| p.home == Home::Scenario)
            .map(|p| p.key.to_string())
            .chain(registry::OTHER_SCENARIO_KEYS.iter().map(|k| k.to_string()))
            .collect()
    }

    /// `Err(message)` for a key no scenario has.
    pub fn check_key(&self, key: &str) -> Result<(), String> {
        let bare = registry::strip_indices(key);
        if registry::find(key).is_some() || registry::OTHER_SCENARIO_KEYS.contains(&bare.as_str()) {
            Ok(())
        } else {
            Err(crate::scenario::unknown_key_message(key))
        }
    }

    /// The file's value at `key`, if it sets one.
    pub fn get(&self, key: &str, _compiled: &Scenario) -> Option<toml::Value> {
        let mut cur: Option<&toml::Value> = None;
        for (i, part) in parts(key).ok()?.iter().enumerate() {
            cur = match (i, part, cur) {
                (0, Part::Key(k), _) => self.table.get(k),
                (_, Part::Key(k), Some(toml::Value::Table(t))) => t.get(k),
                (_, Part::Index(n), Some(toml::Value::Array(a))) => a.get(*n),
                _ => None,
            };
            cur?;
        }
        cur.cloned()
    }

    /// Write `value` at `key`, creating the tables on the way.
    pub fn set(&mut self, key: &str, value: toml::Value) -> Result<(), ConfigError> {
        if registry::find(key).is_some_and(|p| p.home == Home::Asset) {
            return Err(ConfigError::new(
                &self.path,
                key,
                "is a key of the robot asset; set it in the asset file",
            ));
        }
        let ps = parts(key).map_err(|r| ConfigError::new(&self.path, key, r))?;
        let err = |r: String| ConfigError::new(&self.path, key, r);
        let Part::Key(first) = &ps[0] else {
            return Err(err("a key starts with a name".into()));
        };
        if ps.len() == 1 {
            self.table.insert(first.clone(), value);
            return Ok(());
        }
        let mut cur = self
            .table
            .entry(first.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        for (i, part) in ps[1..].iter().enumerate() {
            let last = i + 2 == ps.len();
            cur = match (part, cur) {
                (Part::Key(k), toml::Value::Table(t)) => {
                    if last {
                        t.insert(k.clone(), value);
                        return Ok(());
                    }
                    t.entry(k.clone())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                }
                (Part::Index(n), toml::Value::Array(a)) => {
                    let len = a.len();
                    let Some(slot) = a.get_mut(*n) else {
                        return Err(err(format!(
                            "has {len} element(s); index {n} is out of range"
                        )));
                    };
                    if last {
                        *slot = value;
                        return Ok(());
                    }
                    slot
                }
                _ => return Err(err("does not lead to a value in this scenario".into())),
            };
        }
        unreachable!("the loop returns at the last part")
    }
}

enum Part {
    Key(String),
    Index(usize),
}

/// `arena.obstacles[1].radius` → `arena`, `obstacles`, 1, `radius`.
fn parts(key: &str) -> Result<Vec<Part>, String> {
    let mut out = Vec::new();
    for seg in key.split('.') {
        let (name, mut rest) = match seg.find('[') {
            Some(i) => (&seg[..i], &seg[i..]),
            None => (seg, ""),
        };
        if name.is_empty() {
            return Err("is not a dotted key".into());
        }
        out.push(Part::Key(name.to_string()));
        while let Some(r) = rest.strip_prefix('[') {
            let (n, tail) = r.split_once(']').ok_or("has an unclosed `[`")?;
            out.push(Part::Index(
                n.parse().map_err(|_| format!("`[{n}]` is not an index"))?,
            ));
            rest = tail;
        }
    }
    Ok(out)
}
