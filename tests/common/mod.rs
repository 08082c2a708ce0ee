//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

use garcia_twin::scenario::Scenario;
use garcia_twin::sim::{self, Model, RunOptions, Trace};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The paper scenario's text with the robot asset made absolute, so that the
/// text can be written anywhere.
pub fn paper_text() -> String {
    let text = std::fs::read_to_string(root().join("scenarios/paper_table1.toml")).unwrap();
    let asset = root().join("assets/garcia.toml");
    text.replace(
        "\"../assets/garcia.toml\"",
        &format!("{:?}", asset.display().to_string()),
    )
}

/// A unique scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("garcia-twin-tests-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Write `text` as a scenario file and load it.
pub fn load_text(name: &str, text: &str) -> Result<Scenario, garcia_twin::error::ConfigError> {
    let path = scratch(name).join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path)
}

pub fn paper() -> Scenario {
    Scenario::load(&root().join("scenarios/paper_table1.toml")).unwrap()
}

pub fn run(sc: &Scenario, model: Model) -> Trace {
    let mut tr = Trace::default();
    sim::run(sc, model, RunOptions::default(), &mut tr).unwrap();
    tr
}

/// The `garcia-twin` binary built for these tests.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_garcia-twin"))
}
