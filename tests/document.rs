//! The scenario document (`garcia_twin::sim::document`): typed get and set of
//! registry keys on a scenario and its asset, compiled without a text round
//! trip, against loading files.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use garcia_twin::sim::controller::{ControllerKind, LawConfig, kanayama, pure_pursuit, samson};
use garcia_twin::sim::document::ScenarioDocument;
use garcia_twin::sim::scenario::Scenario;

fn shipped_scenarios() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "toml")
                && !std::fs::read_to_string(&p)
                    .unwrap()
                    .contains("\n[[robots]]")
            {
                // A fleet file compiles as a fleet (tests/fleet.rs), not as one robot.
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root().join("scenarios"), &mut out);
    out.sort();
    assert!(out.len() >= 20, "{} scenarios", out.len());
    out
}

/// Everything a run reads from a compiled scenario, as text.
fn compiled(sc: &Scenario) -> String {
    let mut robot = sc.robot.clone();
    robot.source = PathBuf::new();
    format!(
        "{} {} {} {:?} {:?} {:?} {:?} {:?} {:?} {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
        sc.name,
        sc.duration,
        sc.seed,
        sc.path_spec,
        sc.initial_pose,
        sc.initial_state,
        sc.law,
        sc.speed,
        sc.control_rate,
        sc.controller_wheel_radius,
        sc.controller_wheel_separation,
        robot,
        sc.nominal_geometry,
        sc.sensor,
        sc.env,
        sc.expect,
        sc.monte_carlo,
        sc.tags,
        sc.commands,
        sc.log,
    )
}

/// The law a scenario table selects, read by hand: `kind` and that
/// law's table, the parameters it leaves out at their defaults.
fn law_of_table(t: &toml::Table) -> Option<LawConfig> {
    let ctl = t.get("controller")?.as_table()?;
    let num = |table: &str, key: &str, default: f64| {
        ctl.get(table)
            .and_then(|x| x.get(key))
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            .unwrap_or(default)
    };
    let kind = ctl
        .get("kind")
        .and_then(|k| k.as_str())
        .unwrap_or("maneuvering");
    Some(match ControllerKind::parse(kind).unwrap() {
        ControllerKind::Maneuvering => {
            LawConfig::Maneuvering(garcia_twin::sim::controller::Gains {
                gamma: num("gains", "gamma", f64::NAN),
                k1: num("gains", "k1", f64::NAN),
                k2: num("gains", "k2", f64::NAN),
                k3: num("gains", "k3", f64::NAN),
            })
        }
        ControllerKind::Kanayama => {
            let d = kanayama::Gains::DEFAULT;
            LawConfig::Kanayama(kanayama::Gains {
                k_x: num("kanayama", "k_x", d.k_x),
                k_y: num("kanayama", "k_y", d.k_y),
                k_psi: num("kanayama", "k_psi", d.k_psi),
            })
        }
        ControllerKind::PurePursuit => {
            let d = pure_pursuit::Params::DEFAULT;
            LawConfig::PurePursuit(pure_pursuit::Params {
                lookahead: num("pure_pursuit", "lookahead", d.lookahead),
                regulate: ctl
                    .get("pure_pursuit")
                    .and_then(|x| x.get("regulate"))
                    .and_then(|v| v.as_bool())
                    .unwrap_or(d.regulate),
                min_radius: num("pure_pursuit", "min_radius", d.min_radius),
                min_speed: num("pure_pursuit", "min_speed", d.min_speed),
            })
        }
        ControllerKind::Samson => {
            let d = samson::Gains::DEFAULT;
            LawConfig::Samson(samson::Gains {
                k_d: num("samson", "k_d", d.k_d),
                k_psi: num("samson", "k_psi", d.k_psi),
            })
        }
    })
}

/// Every shipped scenario compiles the same through a document as from its
/// file, and its `LawConfig` is the variant of its `kind` carrying that
/// law's table as written (the defaults where the table is silent), for
/// every `kind` the document is set to.
#[test]
fn every_shipped_scenario_compiles_from_its_document_as_from_its_file() {
    for path in shipped_scenarios() {
        let sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let doc = ScenarioDocument::load(&path).unwrap();
        let from_doc = doc.compile().unwrap();
        assert_eq!(compiled(&from_doc), compiled(&sc), "{}", path.display());
        // Written out and read back, the document is the same scenario.
        let again = ScenarioDocument::from_toml(&path, &doc.to_toml())
            .unwrap()
            .compile()
            .unwrap();
        assert_eq!(compiled(&again), compiled(&sc), "{}", path.display());
        let Some(law) = law_of_table(doc.table()) else {
            // Open loop: the paper's law, never run.
            assert_eq!(
                sc.law,
                LawConfig::with_defaults(ControllerKind::Maneuvering)
            );
            continue;
        };
        assert_eq!(sc.law, law, "{}", path.display());
        // Each kind takes its own table, nothing of the others'.
        for kind in ControllerKind::ALL {
            let mut d = doc.clone();
            d.set("controller.kind", kind.name()).unwrap();
            let has_gains = d.get("controller.gains").is_some();
            match d.compile() {
                Ok(sc) => {
                    assert_eq!(sc.law.kind(), kind);
                    assert_eq!(
                        Some(sc.law),
                        law_of_table(d.table()),
                        "{}: {kind}",
                        path.display()
                    );
                }
                // Only the maneuvering law needs a table of its own.
                Err(e) => assert!(
                    kind == ControllerKind::Maneuvering && !has_gains,
                    "{}: {kind}: {e}",
                    path.display()
                ),
            }
        }
    }
}

/// Setting keys on a document and compiling equals editing the files by
/// hand and loading them.
#[test]
fn document_set_and_compile_equals_loading_the_edited_files() {
    let dir = scratch("document-edit");
    let read = |rel: &str| std::fs::read_to_string(root().join(rel)).unwrap();
    let paper = read("scenarios/paper_table1.toml");
    let asset = read("assets/garcia.toml");
    assert!(paper.contains("k1 = 1.22") && paper.contains("friction = 0.8"));
    assert!(paper.contains("asset = \"../assets/garcia.toml\""));
    assert_eq!(asset.matches("\nresistance = 4.0\n").count(), 1);
    // By hand: the scenario's gain and friction, a new sensor latency, an
    // obstacle's radius, and the asset's winding resistance.
    let asset_edited = asset.replace("\nresistance = 4.0\n", "\nresistance = 9.5\n");
    std::fs::write(dir.join("robot.toml"), &asset_edited).unwrap();
    let scenario_edited = paper
        .replace("k1 = 1.22", "k1 = 2.5")
        .replace("friction = 0.8", "friction = 0.4")
        .replace("[sensor]\n", "[sensor]\nlatency = 0.02\n")
        .replace(
            "\"../assets/garcia.toml\"",
            &format!("{:?}", dir.join("robot.toml").display().to_string()),
        );
    assert_ne!(scenario_edited, paper);
    std::fs::write(dir.join("edited.toml"), &scenario_edited).unwrap();
    let by_hand = Scenario::load(&dir.join("edited.toml")).unwrap();

    let mut doc = ScenarioDocument::load(root().join("scenarios/paper_table1.toml")).unwrap();
    doc.set("controller.gains.k1", 2.5).unwrap();
    doc.set("physics.friction", 0.4).unwrap();
    doc.set("sensor.latency", 0.02).unwrap();
    doc.set("motor.resistance", 9.5).unwrap();
    assert_eq!(doc.get_f64("controller.gains.k1"), Some(2.5));
    assert_eq!(doc.get_f64("motor.resistance"), Some(9.5));
    let from_doc = doc.compile().unwrap();
    assert_eq!(compiled(&from_doc), compiled(&by_hand));
    // The files themselves are untouched.
    assert_eq!(read("scenarios/paper_table1.toml"), paper);
    assert_eq!(read("assets/garcia.toml"), asset);
    assert_eq!(
        Scenario::load(&root().join("scenarios/paper_table1.toml"))
            .unwrap()
            .robot
            .motor
            .resistance,
        paper_robot_resistance(&asset)
    );
    // The edited texts load to the same scenario.
    std::fs::write(dir.join("robot2.toml"), doc.asset_to_toml().unwrap()).unwrap();
    let mut text_doc = ScenarioDocument::from_toml(dir.join("s2.toml"), &doc.to_toml()).unwrap();
    text_doc.set("robot.asset", "robot2.toml").unwrap();
    assert_eq!(
        compiled(&text_doc.compile().unwrap()),
        compiled(&by_hand),
        "to_toml and asset_to_toml"
    );
}

fn paper_robot_resistance(asset: &str) -> f64 {
    let t: toml::Table = toml::from_str(asset).unwrap();
    t["motor"]["resistance"].as_float().unwrap()
}

#[test]
fn an_unknown_key_names_the_nearest_real_keys() {
    let mut doc = ScenarioDocument::load(root().join("scenarios/paper_table1.toml")).unwrap();
    for (typo, real) in [
        ("physics.fricton", "physics.friction"),
        ("Physics.Friction", "physics.friction"),
        ("controller.gains.k11", "controller.gains.k1"),
        ("geometry.wheel_radus", "geometry.wheel_radius"),
        ("sensor.latncy", "sensor.latency"),
    ] {
        let e = doc.set(typo, 0.5).unwrap_err();
        assert_eq!(e.key, typo);
        assert!(e.reason.starts_with("unknown key"), "{e}");
        assert!(e.reason.contains(&format!("`{real}`")), "{typo}: {e}");
    }
    let e = doc.set("no.such.thing", 1.0).unwrap_err();
    assert!(
        e.reason.starts_with("unknown key: not a key of a scenario"),
        "{e}"
    );
    // Nothing was written.
    assert!(doc.get("physics.fricton").is_none());
    assert_eq!(doc.compile().map(|_| ()), Ok(()));
}

#[test]
fn a_value_outside_its_hard_range_is_refused_in_the_registrys_words() {
    let mut doc = ScenarioDocument::load(root().join("scenarios/paper_table1.toml")).unwrap();
    let e = doc.set("physics.friction", 20.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: `physics.friction`: must be ≤ 10 (the largest value the twin takes), got 20",
            root().join("scenarios/paper_table1.toml").display()
        )
    );
    // An asset key's error names the asset.
    let e = doc.set("geometry.wheel_radius", -0.05).unwrap_err();
    assert!(e.file.ends_with("assets/garcia.toml"), "{e}");
    assert_eq!(e.reason, "must be > 0, got -0.05");
    let e = doc.set("inertia.yaw_inertia", 1e-308).unwrap_err();
    assert!(
        e.reason.contains("≥ 1e-7 kg m²") && e.reason.ends_with("got 1e-308"),
        "{e}"
    );
    let e = doc.set("sensor.noise_xy", "a lot").unwrap_err();
    assert_eq!(e.reason, "must be a number, got \"a lot\"");
    // Every number of a list is checked, by its index.
    let e = doc.set("path.center", vec![0.0, 1e5]).unwrap_err();
    assert_eq!(e.key, "path.center[1]");
    // An element that does not exist.
    let e = doc.set("arena.obstacles[3].radius", 0.1).unwrap_err();
    assert!(
        e.reason.contains("out of range") || e.reason.contains("element"),
        "{e}"
    );
    // The document is unchanged by refused values.
    assert_eq!(doc.get_f64("physics.friction"), Some(0.8));
    assert_eq!(
        compiled(&doc.compile().unwrap()),
        compiled(&Scenario::load(&root().join("scenarios/paper_table1.toml")).unwrap())
    );
}

/// `controller.rate_hz` takes `"continuous"` in a file and on a sweep's axis,
/// so `set` takes it too; any other text is refused when compiled, in the
/// file's words.
#[test]
fn the_controller_rate_takes_the_word_continuous() {
    use garcia_twin::sim::scenario::ControlRate;
    let mut doc = ScenarioDocument::load(root().join("scenarios/paper_table1.toml")).unwrap();
    doc.set("controller.rate_hz", "continuous").unwrap();
    assert_eq!(
        doc.get("controller.rate_hz"),
        Some(toml::Value::String("continuous".into()))
    );
    assert_eq!(doc.compile().unwrap().control_rate, ControlRate::Continuous);
    doc.set("controller.rate_hz", "fast").unwrap();
    let e = doc.compile().unwrap_err();
    assert!(e.to_string().contains("controller.rate_hz"), "{e}");
    // Other registry keys still take numbers only.
    let e = doc.set("sensor.rate_hz", "continuous").unwrap_err();
    assert_eq!(e.reason, "must be a number, got \"continuous\"");
}

#[test]
fn keys_get_and_defaults() {
    let doc = ScenarioDocument::load(root().join("scenarios/paper_table1.toml")).unwrap();
    let keys = doc.keys();
    for k in [
        "physics.friction",
        "controller.gains.k1",
        "geometry.wheel_radius",
        "motor.resistance",
        "robot.mass",
        "controller.kind",
    ] {
        assert!(keys.iter().any(|x| x == k), "{k} missing from keys()");
    }
    // A schedule's columns are not keys of their own.
    assert!(!keys.iter().any(|x| x == "commands.t"));
    // Every key but the array elements gets what set wrote.
    let mut d = doc.clone();
    d.set("sensor.noise_psi", 0.001).unwrap();
    assert_eq!(d.get("sensor.noise_psi"), Some(toml::Value::Float(0.001)));
    // Left out: the registry's default.
    assert!(doc.get("sensor.latency").is_none());
    assert_eq!(doc.get_f64("sensor.latency"), Some(0.0));
    assert_eq!(doc.get_f64("physics.gravity"), Some(9.81));
    assert_eq!(doc.get_f64("controller.kind"), None);
    assert_eq!(
        doc.get("controller.kind").or(Some("maneuvering".into())),
        Some(toml::Value::String("maneuvering".into()))
    );
    // An obstacle scenario lists its obstacles' keys by index.
    let walls = shipped_scenarios()
        .into_iter()
        .find(|p| {
            std::fs::read_to_string(p)
                .unwrap()
                .contains("[[arena.obstacles]]")
        })
        .expect("a shipped scenario with obstacles");
    let doc = ScenarioDocument::load(&walls).unwrap();
    assert!(
        doc.keys()
            .iter()
            .any(|k| k.starts_with("arena.obstacles[0].")),
        "{:?}",
        doc.keys()
    );
}
