//! The scenario document the Python `Scenario` edits: the library's
//! [`ScenarioDocument`], with the key check that makes an unknown key a
//! `KeyError` before anything is set.

use std::path::{Path, PathBuf};

use garcia_twin::error::ConfigError;
use garcia_twin::model::registry;
use garcia_twin::sim::document::{self, ScenarioDocument};
use garcia_twin::sim::scenario::Scenario;

/// A scenario file and its robot asset, as parsed tables.
#[derive(Debug, Clone)]
pub struct Document {
    /// The scenario file (relative paths in it are relative to its folder).
    pub path: PathBuf,
    doc: ScenarioDocument,
}

impl Document {
    /// Read and parse `path` and its asset (checked by [`Document::compile`]).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Ok(Self {
            path: path.to_path_buf(),
            doc: ScenarioDocument::load(path)?,
        })
    }

    /// The scenario, checked as `garcia-twin run` checks it.
    pub fn compile(&self) -> Result<Scenario, ConfigError> {
        self.doc.compile()
    }

    /// The scenario file's text with every edit.
    pub fn to_toml(&self) -> String {
        self.doc.to_toml()
    }

    /// The robot asset's text with every edit of its keys.
    pub fn asset_to_toml(&self) -> Option<String> {
        self.doc.asset_to_toml()
    }

    /// Every key `get` and `set` take.
    pub fn keys(&self) -> Vec<String> {
        self.doc.keys()
    }

    /// `Err(message)` for a key no scenario or asset has.
    pub fn check_key(&self, key: &str) -> Result<(), String> {
        let bare = registry::strip_indices(key);
        if registry::find(key).is_some() || document::known_keys().contains(&bare.as_str()) {
            Ok(())
        } else {
            Err(unknown_key_message(key))
        }
    }

    /// The value at `key` as written, else the registry's default.
    pub fn get(&self, key: &str) -> Option<toml::Value> {
        self.doc
            .get(key)
            .or_else(|| self.doc.get_f64(key).map(toml::Value::Float))
    }

    /// Write a drawn number at registry key `key` as a sweep writes a
    /// variant ([`ScenarioDocument::set_drawn`]), checked when compiled.
    pub fn set_drawn(&mut self, key: &str, value: f64) -> Result<(), String> {
        let parts = document::parse_key(key)?;
        self.doc.set_drawn(key, &parts, toml::Value::Float(value))
    }

    /// Write `value` at `key` (the asset's table for an asset key).
    pub fn set(&mut self, key: &str, value: toml::Value) -> Result<(), ConfigError> {
        self.doc.set(key, value)
    }
}

/// "unknown key `x`; did you mean `y`?" over every key of a scenario or an
/// asset, each once (the document's keys include the registry's).
pub(crate) fn unknown_key_message(key: &str) -> String {
    let mut all: Vec<&str> = registry::PARAMS.iter().map(|p| p.key).collect();
    all.extend(document::known_keys());
    all.sort_unstable();
    all.dedup();
    let near = garcia_twin::text::close_to(&registry::strip_indices(key), &all);
    match garcia_twin::text::did_you_mean(&near) {
        None => format!("unknown key `{key}` (scenario.keys() lists them)"),
        Some(hint) => format!("unknown key `{key}`; {hint}"),
    }
}
