//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod bag;
pub mod mrclam;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output};

use garcia_twin::sim::metrics::{Summary, summarize};
use garcia_twin::sim::plant::DynamicSummary;
use garcia_twin::sim::scenario::Scenario;
use garcia_twin::sim::trace::Sample;
use garcia_twin::sim::{self, PlantKind, RunOptions, Trace};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Garcia asset's path as a TOML string (quoted).
pub fn garcia_asset_toml() -> String {
    format!(
        "{:?}",
        root().join("assets/garcia.toml").display().to_string()
    )
}

/// A shipped scenario's text (`rel` to the crate) with its robot asset made
/// absolute, so that the text can be written anywhere.
pub fn shipped_text(rel: &str) -> String {
    let asset = garcia_asset_toml();
    std::fs::read_to_string(root().join(rel))
        .unwrap()
        .replace("\"../../assets/garcia.toml\"", &asset)
        .replace("\"../assets/garcia.toml\"", &asset)
}

/// The paper scenario's text with the robot asset made absolute.
pub fn paper_text() -> String {
    shipped_text("scenarios/paper_table1.toml")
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

pub fn run(sc: &Scenario, model: PlantKind) -> Trace {
    let mut tr = Trace::default();
    sim::run(sc, model, RunOptions::default(), &mut tr).unwrap();
    tr
}

/// A run's summary with a 0.02 m settling tolerance.
pub fn summary_of(
    sc: &Scenario,
    model: &str,
    tr: &Trace,
    dynamic: Option<DynamicSummary>,
) -> Summary {
    summarize(
        model,
        sc.path.as_ref(),
        &sc.speed,
        &tr.samples,
        0.02,
        dynamic,
    )
}

/// The largest relative difference between dW/dt by central differences of
/// the rows' W and their closed-form Ẇ, skipping rows where ψ_e wraps.
pub fn worst_derivative_error(s: &[Sample]) -> f64 {
    let dt = s[1].t() - s[0].t();
    let mut worst: f64 = 0.0;
    for k in 1..s.len() - 1 {
        if (s[k + 1].control.psi_e - s[k - 1].control.psi_e).abs() > 1.0 {
            continue;
        }
        let fd = (s[k + 1].control.w - s[k - 1].control.w) / (2.0 * dt);
        let err = (fd - s[k].control.w_dot).abs() / (1.0 + s[k].control.w_dot.abs());
        worst = worst.max(err);
    }
    worst
}

/// Ẇ ≤ 0 and W never increasing from row to row (`name`'s W).
pub fn assert_w_non_increasing(s: &[Sample], name: &str) {
    for k in 0..s.len() - 1 {
        assert!(
            s[k].control.w_dot <= 1e-15,
            "{name}: Ẇ = {} > 0 at t = {}",
            s[k].control.w_dot,
            s[k].t()
        );
        assert!(
            s[k + 1].control.w <= s[k].control.w + 1e-12,
            "{name}: W increased at t = {}: {} -> {}",
            s[k].t(),
            s[k].control.w,
            s[k + 1].control.w
        );
    }
}

/// The `garcia-twin` binary built for these tests.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_garcia-twin"))
}

/// Run `cmd` and assert that it succeeded (else show its output).
pub fn output_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// [`output_ok`]'s stdout.
pub fn stdout_of(cmd: &mut Command) -> String {
    String::from_utf8(output_ok(cmd).stdout).unwrap()
}

/// [`output_ok`]'s stdout, one JSON value.
pub fn json_of(cmd: &mut Command) -> serde_json::Value {
    let text = stdout_of(cmd);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

/// A JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Run `cmd` and assert that it failed with exit code 1, a message on stderr
/// containing `needle` and no panic; returns stderr.
pub fn fails_with(cmd: &mut Command, needle: &str) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{cmd:?}: {err}");
    assert!(err.contains(needle), "{cmd:?}: `{err}` lacks `{needle}`");
    assert!(!err.contains("panicked"), "{cmd:?} panicked: {err}");
    err
}

/// Spawn `cmd`, wait until `ready` holds (checked every 20 ms, with the
/// stderr lines so far), send it `signal` (`TERM`, `INT`, …), and return the
/// exit status and stderr.
pub fn signal_when(
    cmd: &mut Command,
    signal: &str,
    mut ready: impl FnMut(&[String]) -> bool,
) -> (ExitStatus, Vec<String>) {
    use std::io::BufRead;
    let mut child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let reader = {
        let lines = lines.clone();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(err).lines() {
                lines.lock().unwrap().push(l.unwrap());
            }
        })
    };
    let t0 = std::time::Instant::now();
    while !ready(&lines.lock().unwrap()) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before it could be stopped: {:?}",
            lines.lock().unwrap()
        );
        assert!(t0.elapsed().as_secs() < 120, "never became ready");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    reader.join().unwrap();
    let lines = lines.lock().unwrap().clone();
    (status, lines)
}

/// The controller's series of every run (spec list, not the crate's table),
/// below the recording's `plots/`.
pub const CONTROL_SERIES: [&str; 10] = [
    "errors/x_e",
    "errors/y_e",
    "errors/psi_e",
    "speed_assignment/omega_s",
    "speed_assignment/theta",
    "control/v",
    "control/omega",
    "path_speed/speed",
    "path_speed/v_d",
    "lyapunov/W",
];

/// The twin's wheel series, below the recording's `plots/`.
pub fn wheel_series() -> Vec<String> {
    let mut v = Vec::new();
    for side in ["left", "right"] {
        for s in ["command", "speed", "torque", "voltage"] {
            v.push(format!("wheels/{side}/{s}"));
        }
        for s in ["longitudinal", "lateral"] {
            v.push(format!("slip/{side}/{s}"));
        }
        v.push(format!("loads/{side}"));
    }
    v.push("loads/caster".into());
    v
}

/// The names in `dir`, sorted (none if it is missing).
pub fn file_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The temporaries of atomic writes (`.NAME.partial-PID`) in `dir`.
pub fn temporaries(dir: &Path) -> Vec<String> {
    file_names(dir)
        .into_iter()
        .filter(|n| garcia_twin::io::atomic_file::parse_temp_name(n).is_some())
        .collect()
}

/// The Rust type names and serde phrases in a message meant for a person
/// (`u32`, `f64`, `usize`, `struct`, "invalid type", …): none should be there.
pub fn rust_type_names(msg: &str) -> Vec<String> {
    const TYPES: [&str; 17] = [
        "u8", "u16", "u32", "u64", "u128", "usize", "i8", "i16", "i32", "i64", "i128", "isize",
        "f32", "f64", "struct", "enum", "bool",
    ];
    const PHRASES: [&str; 6] = [
        "invalid type",
        "expected struct",
        "expected a sequence",
        "invalid float literal",
        "invalid digit",
        "target type",
    ];
    let mut found: Vec<String> = msg
        .split(|c: char| !c.is_ascii_alphanumeric() && c != '_')
        .filter(|w| TYPES.contains(w))
        .map(str::to_owned)
        .collect();
    let lower = msg.to_lowercase();
    found.extend(
        PHRASES
            .iter()
            .filter(|p| lower.contains(*p))
            .map(|p| p.to_string()),
    );
    found
}

/// Every `.rs` file under `dir`, sorted.
pub fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    // Bounded by the tree: every directory is pushed once.
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The pose `[x, y, ψ]` after `dt` of (v, ω) from `p`: the unicycle's exact
/// arc (radius v/ω), an oracle independent of the plants' integrators.
pub fn arc(p: [f64; 3], [v, w]: [f64; 2], dt: f64) -> [f64; 3] {
    if w == 0.0 {
        return [p[0] + v * dt * p[2].cos(), p[1] + v * dt * p[2].sin(), p[2]];
    }
    let psi = p[2] + w * dt;
    let r = v / w;
    [
        p[0] + r * (psi.sin() - p[2].sin()),
        p[1] - r * (psi.cos() - p[2].cos()),
        psi,
    ]
}
