//! Hostile values in every numeric key of a scenario and of a robot asset:
//! each case ends within 10 s, either with an error that names the file and
//! the key in plain words, or with a run whose summary is finite. Nothing
//! hangs, panics or passes silently.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use garcia_twin::model::registry::{self, PARAMS};
use garcia_twin::sim::scenario::Scenario;
use garcia_twin::sim::{self, PlantKind, RunOptions, Trace};
use toml::Value;

/// One step of a key's path in a TOML tree.
#[derive(Debug, Clone)]
enum Seg {
    Key(String),
    Index(usize),
}

fn key_text(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if s.is_empty() => s.push_str(k),
            Seg::Key(k) => {
                s.push('.');
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Every numeric leaf (the first and last rows of a list, every column of a row).
fn leaves(v: &Value, path: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                if k == "provenance" {
                    continue;
                }
                path.push(Seg::Key(k.clone()));
                leaves(x, path, out);
                path.pop();
            }
        }
        Value::Array(items) => {
            // Tables (obstacles) each; lists of numbers or rows first and last.
            let mut idx: Vec<usize> = vec![0];
            if items.iter().all(Value::is_table) {
                idx = (0..items.len()).collect();
            } else if items.len() > 1 {
                idx.push(items.len() - 1);
            }
            for i in idx.into_iter().filter(|&i| i < items.len()) {
                path.push(Seg::Index(i));
                leaves(&items[i], path, out);
                path.pop();
            }
        }
        Value::Float(_) | Value::Integer(_) => out.push(path.clone()),
        _ => {}
    }
}

fn set(root: &mut Value, path: &[Seg], new: Value) {
    let mut v = root;
    for seg in path {
        v = match (seg, v) {
            (Seg::Key(k), Value::Table(t)) => t.get_mut(k).unwrap(),
            (Seg::Index(i), Value::Array(a)) => &mut a[*i],
            _ => unreachable!("the path came from this tree"),
        };
    }
    *v = new;
}

fn hostile() -> Vec<(&'static str, Value)> {
    vec![
        ("0", Value::Float(0.0)),
        ("-0", Value::Float(-0.0)),
        ("tiny", Value::Float(1e-300)),
        ("-tiny", Value::Float(-1e-300)),
        ("huge", Value::Float(1e308)),
        ("-huge", Value::Float(-1e308)),
        ("nan", Value::Float(f64::NAN)),
        ("inf", Value::Float(f64::INFINITY)),
        ("-inf", Value::Float(f64::NEG_INFINITY)),
        ("-1", Value::Integer(-1)),
        ("i64::MAX", Value::Integer(i64::MAX)),
        ("text", Value::String("abc".into())),
        ("bool", Value::Boolean(true)),
        ("list", Value::Array(vec![])),
    ]
}

/// Words that are Rust's, not a roboticist's.
fn rust_words(msg: &str) -> Vec<String> {
    const BAD: &[&str] = &[
        "u8", "u16", "u32", "u64", "u128", "usize", "i8", "i16", "i32", "i64", "i128", "isize",
        "f32", "f64", "struct", "enum", "Option", "Vec", "String", "str",
    ];
    let mut found: Vec<String> = msg
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| BAD.contains(w))
        .map(str::to_string)
        .collect();
    for phrase in ["invalid type", "invalid value", "unreachable", "panicked"] {
        if msg.contains(phrase) {
            found.push(phrase.to_string());
        }
    }
    // A number printed with hundreds of digits, or an invisible character.
    let longest_digits = msg
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    if longest_digits > 20 {
        found.push(format!("a {longest_digits}-digit number"));
    }
    if msg.chars().any(|c| c == '\u{feff}' || c == '\0') {
        found.push("an invisible character".into());
    }
    found
}

/// What one case ended with.
#[derive(Debug)]
enum Outcome {
    /// Refused: (file named, key named, message).
    Refused(PathBuf, String, String),
    /// Ran on both plants; the first non-finite summary value, if any.
    Ran(Option<String>),
    /// Ran into a simulation error.
    Stopped(String),
}

fn finite_summary(s: &garcia_twin::sim::metrics::Summary) -> Option<String> {
    // serde_json writes NaN and ±inf as null: check the struct's own numbers.
    let mut fields = vec![
        ("duration_s", Some(s.duration_s)),
        ("settling_time_s", s.settling_time_s),
        ("final_reference_error_m", Some(s.final_reference_error_m)),
        ("rms_cross_track_m", s.rms_cross_track_m),
        ("max_cross_track_m", s.max_cross_track_m),
        ("p95_cross_track_m", s.p95_cross_track_m),
        ("mean_path_speed_m_s", s.mean_path_speed_m_s),
        ("speed_error_rms_m_s", s.speed_error_rms_m_s),
        ("max_abs_v_m_s", Some(s.max_abs_v_m_s)),
        ("max_abs_omega_rad_s", Some(s.max_abs_omega_rad_s)),
    ];
    if let Some(d) = &s.dynamic {
        fields.extend([
            ("max_lateral_slip_m_s", Some(d.max_lateral_slip_m_s)),
            ("min_wheel_load_n", Some(d.min_wheel_load_n)),
            ("motor_work_j", Some(d.motor_work_j)),
            ("energy_j", Some(d.energy_j)),
            ("energy_residual_j", Some(d.energy_residual_j)),
        ]);
    }
    fields
        .into_iter()
        .find(|(_, x)| x.is_some_and(|x| !x.is_finite()))
        .map(|(k, x)| format!("{k} = {x:?}"))
}

/// Load `scenario` (beside `asset`) and, if it loads, run it on both plants.
fn attempt(dir: &Path, scenario: &Value, asset: Option<&Value>) -> Outcome {
    let sc_path = dir.join("case.toml");
    std::fs::write(&sc_path, toml::to_string(scenario).unwrap()).unwrap();
    if let Some(a) = asset {
        std::fs::write(dir.join("garcia.toml"), toml::to_string(a).unwrap()).unwrap();
    }
    let sc = match Scenario::load(&sc_path) {
        Ok(sc) => sc,
        Err(e) => return Outcome::Refused(e.file.clone(), e.key.clone(), e.to_string()),
    };
    let mut bad = None;
    for model in [PlantKind::Kinematic, PlantKind::Twin] {
        let mut tr = Trace::default();
        match sim::run(&sc, model, RunOptions::default(), &mut tr) {
            Ok(end) => {
                let s = garcia_twin::sim::metrics::summarize(
                    model.name(),
                    sc.path.as_ref(),
                    &sc.speed,
                    &tr.samples,
                    0.02,
                    end.dynamic,
                );
                bad = bad.or(finite_summary(&s).map(|b| format!("{}: {b}", model.name())));
            }
            Err(e) => return Outcome::Stopped(format!("{}: {e}", model.name())),
        }
    }
    Outcome::Ran(bad)
}

/// Runs `f` on a worker thread: its outcome, or a failure after 10 s.
fn within_10_s<T: Send + 'static>(name: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(v) => {
            handle.join().unwrap();
            v
        }
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("{name}: still running after 10 s"),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("{name}: panicked"),
    }
}

fn parse(text: &str) -> Value {
    Value::Table(toml::from_str(text).unwrap())
}

/// The bases: scenarios that together hold every scenario key of the
/// registry, 1 s long, beside a Garcia asset that holds every asset key.
fn bases() -> (Vec<(&'static str, Value)>, Value) {
    let asset_text =
        std::fs::read_to_string(common::root().join("assets/garcia.toml")).unwrap() + ""; // the optional keys are added below
    let mut asset = parse(&asset_text);
    if let Value::Table(t) = &mut asset {
        let g = t.get_mut("geometry").unwrap().as_table_mut().unwrap();
        g.insert("wheel_radius_left".into(), Value::Float(0.0508));
        g.insert("wheel_radius_right".into(), Value::Float(0.0509));
        // The optional firmware, converting as the geometry says (a no-op for the runs).
        let fw = [
            ("wheel_radius", 0.0508),
            ("wheel_separation", 0.1778),
            ("max_wheel_speed", 1.0),
            ("max_acceleration", 5.0),
        ];
        let fw = fw.map(|(k, v)| (k.to_string(), Value::Float(v)));
        t.insert("firmware".into(), Value::Table(fw.into_iter().collect()));
    }
    let closed = r#"
name = "fuzz"
duration = 0.5
seed = 3
[path]
kind = "figure_eight"
a = 1.0
b = 2.0
center = [0.0, 0.0]
[initial]
x = 0.4946
y = 1.2820
psi = -2.8705
theta = 0.0
omega_s = 0.1
[controller]
rate_hz = 120.0
speed = [[0.0, 0.25], [0.5, 0.3]]
wheel_radius = 0.0508
wheel_separation = 0.1778
[controller.gains]
gamma = 50.0
k1 = 1.22
k2 = 1.55
k3 = 1.1
[controller.kanayama]
k_x = 1.0
k_y = 4.0
k_psi = 8.0
[controller.pure_pursuit]
lookahead = 0.16
min_radius = 0.9
min_speed = 0.25
[controller.samson]
k_d = 4.0
k_psi = 3.0
[robot]
asset = "garcia.toml"
wheel_radius = 0.0508
wheel_radius_left = 0.0508
wheel_radius_right = 0.0509
wheel_separation = 0.1778
mass = 1.3
payload = 0.1
payload_x = 0.0
payload_z = 0.05
[sensor]
rate_hz = 120.0
latency = 0.01
noise_xy = 0.001
noise_psi = 0.001
[physics]
dt = 0.001
friction = 0.8
gravity = 9.81
[monte_carlo]
seeds = 2
[log]
max_gap = 1.0
command_wheel_radius = 0.0508
command_wheel_separation = 0.1778
[[arena.obstacles]]
shape = "circle"
center = [5.0, 5.0]
radius = 0.1
[[arena.obstacles]]
shape = "rectangle"
center = [-5.0, 5.0]
size = [0.2, 1.0]
angle = 0.3
[[arena.obstacles]]
shape = "polygon"
points = [[5.0, -5.0], [6.0, -5.0], [5.5, -4.0]]
"#;
    let with_path = |path: &str| {
        let mut v = parse(closed);
        let p: Value = parse(path);
        if let Value::Table(t) = &mut v {
            t.insert("path".into(), p);
        }
        v
    };
    let open = r#"
name = "fuzz_open"
duration = 0.5
[initial]
x = 0.0
y = 0.0
psi = 0.0
[robot]
asset = "garcia.toml"
[commands]
rate_hz = 100.0
wheels = [[0.0, 0.0, 0.0], [0.2, 5.0, 6.0], [0.8, -2.0, 3.0]]
"#;
    let twist = r#"
name = "fuzz_twist"
duration = 0.5
[initial]
x = 0.0
y = 0.0
psi = 0.0
[robot]
asset = "garcia.toml"
[commands]
twist = [[0.0, 0.0, 0.0], [0.3, 0.2, 0.5]]
"#;
    let bases = vec![
        ("figure_eight", parse(closed)),
        (
            "circle",
            with_path("kind = \"circle\"\nradius = 1.0\ncenter = [0.5, 0.5]"),
        ),
        (
            "ellipse",
            with_path("kind = \"ellipse\"\na = 1.0\nb = 0.5\ncenter = [0.0, 1.0]\nrotation = 0.2"),
        ),
        (
            "line",
            with_path("kind = \"line\"\nstart = [0.0, 1.0]\nheading = 0.1"),
        ),
        (
            "spline",
            with_path("kind = \"spline\"\nwaypoints = [[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]"),
        ),
        ("open_loop", parse(open)),
        ("twist", parse(twist)),
    ];
    (bases, asset)
}

fn dir(name: &str) -> PathBuf {
    common::scratch(&format!("fuzz-{name}"))
}

/// Checks one outcome; a description of what is wrong with it, if anything.
fn judge(case: &str, key: &str, expect_file: &Path, out: &Outcome) -> Option<String> {
    match out {
        Outcome::Refused(file, named, msg) => {
            let words = rust_words(msg);
            if !words.is_empty() {
                return Some(format!("{case}: message has {words:?}: {msg}"));
            }
            if file != expect_file {
                return Some(format!(
                    "{case}: names {} not the file: {msg}",
                    file.display()
                ));
            }
            // The key named is the one changed, or the table or list it is in
            // (an asset's key re-checked from a scenario reads `robot (key)`).
            // A relation between two keys (`axle_to_nose` within `length`)
            // may be named by the other one if its words name this one.
            let last = registry::strip_indices(key)
                .rsplit('.')
                .next()
                .unwrap_or("")
                .to_string();
            let related = named == key
                || (key.starts_with(named.as_str()) && !named.is_empty())
                || named == &format!("robot ({key})")
                || msg.contains(&last)
                || msg.contains(&last.replace('_', " "));
            if !related {
                return Some(format!("{case}: names `{named}`, not `{key}`: {msg}"));
            }
            None
        }
        Outcome::Ran(Some(bad)) => Some(format!("{case}: accepted, and the summary has {bad}")),
        Outcome::Ran(None) => None,
        Outcome::Stopped(e) => Some(format!("{case}: accepted, then the run stopped: {e}")),
    }
}

/// Every hostile value at `path` of the scenario, or of `asset` beside it
/// when given: one line for each case that is not refused by name or run
/// to a finite summary.
fn hostile_cases(
    label: &str,
    d: &Path,
    scenario: &Value,
    asset: Option<&Value>,
    path: &[Seg],
) -> Vec<String> {
    let key = key_text(path);
    let file = d.join(if asset.is_some() {
        "garcia.toml"
    } else {
        "case.toml"
    });
    hostile()
        .into_iter()
        .filter_map(|(vname, value)| {
            let (mut sc, mut a) = (scenario.clone(), asset.cloned());
            set(a.as_mut().unwrap_or(&mut sc), path, value);
            let case = format!("{label}: `{key}` = {vname}");
            let d2 = d.to_path_buf();
            let out = within_10_s(&case, move || attempt(&d2, &sc, a.as_ref()));
            judge(&case, &key, &file, &out)
        })
        .collect()
}

#[test]
fn every_scenario_key_under_hostile_values_is_refused_by_name_or_runs_finite() {
    let (bases, asset) = bases();
    let d = dir("scenario");
    std::fs::write(d.join("garcia.toml"), toml::to_string(&asset).unwrap()).unwrap();
    let mut seen = BTreeSet::new();
    let mut problems = Vec::new();
    let mut cases = 0;
    for (base_name, base) in &bases {
        let mut paths = Vec::new();
        leaves(base, &mut Vec::new(), &mut paths);
        // The figure eight holds every key; the other bases add their own.
        let own = |k: &str| match *base_name {
            "figure_eight" => true,
            "open_loop" | "twist" => k.starts_with("commands") || k.starts_with("initial"),
            _ => k.starts_with("path"),
        };
        for path in paths {
            let key = key_text(&path);
            if !own(&key) {
                continue;
            }
            seen.insert(registry::strip_indices(&key));
            cases += hostile().len();
            problems.extend(hostile_cases(base_name, &d, base, None, &path));
        }
    }
    // The bases reach every scenario key of the registry.
    let missing: Vec<_> = PARAMS
        .iter()
        .filter(|p| p.home == registry::Home::Scenario)
        // A fleet's keys live only in a fleet file (tests/fleet.rs refuses their bad values).
        .filter(|p| !p.key.starts_with("coordination.") && !p.key.starts_with("robots."))
        .map(|p| {
            // Schedule columns are keys of their list's elements.
            match p.key {
                "controller.speed.t" => "controller.speed",
                "commands.t" | "commands.twist.v" | "commands.twist.omega" => "commands.twist",
                k => k,
            }
        })
        .filter(|k| !seen.contains(*k))
        .collect();
    assert!(missing.is_empty(), "no base holds {missing:?}");
    assert!(
        problems.is_empty(),
        "{} of {cases} cases:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn every_asset_key_under_hostile_values_is_refused_by_name_or_runs_finite() {
    let (bases, asset) = bases();
    let base = bases[0].1.clone();
    let d = dir("asset");
    let mut paths = Vec::new();
    leaves(&asset, &mut Vec::new(), &mut paths);
    let mut seen = BTreeSet::new();
    let mut problems = Vec::new();
    let mut cases = 0;
    for path in paths {
        let key = key_text(&path);
        seen.insert(key.clone());
        cases += hostile().len();
        problems.extend(hostile_cases("asset", &d, &base, Some(&asset), &path));
    }
    let missing: Vec<_> = PARAMS
        .iter()
        .filter(|p| p.home == registry::Home::Asset && !seen.contains(p.key))
        .map(|p| p.key)
        .collect();
    assert!(missing.is_empty(), "the asset base holds no {missing:?}");
    assert!(
        problems.is_empty(),
        "{} of {cases} cases:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

/// The five values a user found to hang the twin (issue 16) are refused, each by its key.
#[test]
fn the_absurd_values_that_hung_the_twin_are_refused_by_key() {
    let (bases, asset) = bases();
    let base = &bases[0].1;
    let d = dir("hangs");
    let cases: [(&str, Value, bool); 5] = [
        ("geometry.wheel_radius", Value::Float(1e308), true),
        (
            "wheels.caster_rolling_resistance",
            Value::Float(1e308),
            true,
        ),
        ("inertia.yaw_inertia", Value::Float(1e-308), true),
        ("initial.x", Value::Float(1e308), false),
        ("arena.obstacles.radius", Value::Float(1e308), false),
    ];
    for (key, value, in_asset) in cases {
        let (mut sc, mut a) = (base.clone(), asset.clone());
        let path: Vec<Seg> = match key {
            "arena.obstacles.radius" => vec![
                Seg::Key("arena".into()),
                Seg::Key("obstacles".into()),
                Seg::Index(0),
                Seg::Key("radius".into()),
            ],
            k => k.split('.').map(|s| Seg::Key(s.into())).collect(),
        };
        set(if in_asset { &mut a } else { &mut sc }, &path, value);
        let d2 = d.clone();
        let out = within_10_s(key, move || attempt(&d2, &sc, Some(&a)));
        match out {
            Outcome::Refused(file, named, msg) => {
                let want = if in_asset { "garcia.toml" } else { "case.toml" };
                assert!(file.ends_with(want), "{key}: {msg}");
                assert_eq!(named, key_text(&path), "{msg}");
                assert!(
                    msg.contains("(the largest value") || msg.contains("≥"),
                    "{msg}"
                );
                assert!(rust_words(&msg).is_empty(), "{msg}");
            }
            other => panic!("{key}: not refused: {other:?}"),
        }
    }
}

/// At each end of its hard range every key is refused cleanly or runs to a
/// finite summary within 10 s: the ranges are ones the solvers finish on.
#[test]
fn every_key_at_the_ends_of_its_hard_range_finishes() {
    let (bases, asset) = bases();
    let d = dir("edges");
    let mut problems = Vec::new();
    for base_is_asset in [false, true] {
        let targets: Vec<(String, Value, Vec<Seg>)> = if base_is_asset {
            let mut paths = Vec::new();
            leaves(&asset, &mut Vec::new(), &mut paths);
            paths
                .into_iter()
                .map(|p| (key_text(&p), bases[0].1.clone(), p))
                .collect()
        } else {
            bases
                .iter()
                .flat_map(|(name, b)| {
                    let mut paths = Vec::new();
                    leaves(b, &mut Vec::new(), &mut paths);
                    let name = *name;
                    paths
                        .into_iter()
                        .map(|p| (key_text(&p), b.clone(), p))
                        .filter(move |(k, _, _)| {
                            name == "figure_eight"
                                || k.starts_with("path")
                                || k.starts_with("commands")
                        })
                })
                .collect()
        };
        for (key, base, path) in targets {
            // A day-long run is bounded but far longer than 10 s.
            if key == "duration" {
                continue;
            }
            let Some(param) = registry::find(&key).or_else(|| {
                // Schedule columns.
                let plain = registry::strip_indices(&key);
                let col = match (plain.as_str(), path.last()) {
                    ("controller.speed", Some(Seg::Index(0))) => "controller.speed.t",
                    ("commands.wheels" | "commands.twist", Some(Seg::Index(0))) => "commands.t",
                    ("commands.twist", Some(Seg::Index(1))) => "commands.twist.v",
                    ("commands.twist", Some(Seg::Index(2))) => "commands.twist.omega",
                    _ => return None,
                };
                registry::find(col)
            }) else {
                continue;
            };
            for end in [param.min, param.max].into_iter().filter(|e| e.inclusive) {
                let value = if param.integer {
                    Value::Integer(end.value as i64)
                } else {
                    Value::Float(end.value)
                };
                let (mut sc, mut a) = (base.clone(), asset.clone());
                set(if base_is_asset { &mut a } else { &mut sc }, &path, value);
                let case = format!("`{key}` = {}", end.value);
                let d2 = d.clone();
                let out = within_10_s(&case, move || attempt(&d2, &sc, Some(&a)));
                match out {
                    Outcome::Refused(_, _, msg) if rust_words(&msg).is_empty() => {}
                    Outcome::Ran(None) => {}
                    Outcome::Stopped(e) if rust_words(&e).is_empty() => {}
                    other => problems.push(format!("{case}: {other:?}")),
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn a_byte_order_mark_is_read_through_and_a_nul_byte_is_named_by_its_line() {
    let text = common::paper_text();
    let d = dir("bom");
    let p = d.join("bom.toml");
    std::fs::write(&p, format!("\u{feff}{text}")).unwrap();
    Scenario::load(&p).expect("a leading BOM is not part of the file's text");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[3].push('\0');
    std::fs::write(&p, lines.join("\n")).unwrap();
    let e = Scenario::load(&p).unwrap_err().to_string();
    assert!(e.contains("line 4 contains a NUL byte"), "{e}");
    assert!(rust_words(&e).is_empty(), "{e}");
}

#[test]
fn type_errors_read_as_words() {
    let d = dir("types");
    let text = common::paper_text();
    for (from, to, want) in [
        (
            "seed = 0",
            "seed = -1",
            "`seed`: must be a whole number ≥ 0, got -1",
        ),
        (
            "seed = 0",
            "seed = 1.5",
            "`seed`: must be a whole number ≥ 0, got 1.5",
        ),
        (
            "seed = 0",
            "seed = 1e300",
            "`seed`: must be a whole number ≥ 0, got 1e300",
        ),
        (
            "duration = 40.0",
            "duration = \"long\"",
            "`duration`: must be a number, got \"long\"",
        ),
        (
            "duration = 40.0",
            "duration = true",
            "`duration`: must be a number, got true",
        ),
        (
            "dt = 0.001",
            "dt = [0.001]",
            "`physics.dt`: must be a number, got a list",
        ),
    ] {
        let p = d.join("t.toml");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let e = Scenario::load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "{to}: {e}");
        assert!(rust_words(&e).is_empty(), "{e}");
    }
}
