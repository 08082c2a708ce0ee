//! The `garcia-twin` binary: outputs, flags and bad input.

mod common;

use common::*;

#[test]
fn run_json_prints_one_object_with_the_summary_keys() {
    let out = output_ok(bin().args([
        "run",
        "--model",
        "kinematic",
        "--json",
        "--duration",
        "12",
        "--no-record",
    ]));
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        stdout.trim().lines().count(),
        1,
        "one JSON object: {stdout}"
    );
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for key in [
        "settling_time_s",
        "final_reference_error_m",
        "rms_cross_track_m",
        "max_cross_track_m",
        "mean_path_speed_m_s",
        "speed_error_rms_m_s",
        "theta_final",
        "omega_s_final",
        "max_abs_v_m_s",
        "max_abs_omega_rad_s",
        "duration_s",
        "model",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["model"], "kinematic");
    assert_eq!(v["duration_s"], 12.0);
    assert!(v["settling_time_s"].as_f64().unwrap() < 10.0);
}

#[test]
fn csv_has_the_header_and_one_row_per_update() {
    let dir = scratch("csv");
    let csv = dir.join("run.csv");
    output_ok(
        bin()
            .args([
                "run",
                "--no-record",
                "--model",
                "kinematic",
                "--duration",
                "2",
                "--control-rate",
                "50",
                "--csv",
            ])
            .arg(&csv),
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,x,y,psi,theta,omega_s,v,omega,x_e,y_e,psi_e,zeta,W"
    );
    let rows: Vec<&str> = lines.collect();
    // 50 Hz for 2 s, both ends included.
    assert_eq!(rows.len(), 101);
    assert!(rows[100].starts_with("2,"), "{}", rows[100]);
    // Continuous mode: one row per 1 ms integration step.
    output_ok(
        bin()
            .args([
                "run",
                "--no-record",
                "--model",
                "kinematic",
                "--duration",
                "0.5",
                "--control-rate",
                "continuous",
                "--csv",
            ])
            .arg(&csv),
    );
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 501
    );
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let dir = scratch("cli-bad");
    let bad = dir.join("bad_gain.toml");
    std::fs::write(&bad, paper_text().replace("k1 = 1.22", "k1 = -1.0")).unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["run".into(), bad.display().to_string()],
            "controller.gains.k1",
        ),
        (
            vec!["run".into(), "/nonexistent/scenario.toml".into()],
            "cannot read scenario",
        ),
        (
            vec!["run".into(), "--duration".into(), "-3".into()],
            "--duration",
        ),
        (
            vec!["run".into(), "--control-rate".into(), "fast".into()],
            "--control-rate",
        ),
        (
            vec!["run".into(), "--settle-tol".into(), "0".into()],
            "--settle-tol",
        ),
        (
            vec![
                "run".into(),
                "--model".into(),
                "dynamic".into(),
                "--control-rate".into(),
                "continuous".into(),
            ],
            "continuous",
        ),
    ];
    for (args, needle) in cases {
        fails_with(bin().args(&args), needle);
    }
}

#[test]
fn a_fault_mid_run_stops_with_an_error_naming_the_time() {
    fails_with(
        bin().args([
            "run",
            "--no-record",
            "--model",
            "kinematic",
            "--duration",
            "5",
            "--fault-at",
            "2.5",
        ]),
        "non-finite measured pose at t = 2.5",
    );
}

#[test]
fn a_continuous_rate_from_the_file_is_blamed_on_the_file_and_warnings_go_to_stderr() {
    let dir = scratch("cli-rate-file");
    let file = dir.join("continuous.toml");
    std::fs::write(
        &file,
        paper_text().replace(
            "[controller]\nrate_hz = 120.0",
            "[controller]\nrate_hz = \"continuous\"",
        ),
    )
    .unwrap();
    let err = fails_with(
        bin()
            .args(["run", "--no-record", "--model", "dynamic"])
            .arg(&file),
        "controller.rate_hz",
    );
    assert!(
        err.contains("continuous.toml") && err.contains("controller.rate_hz"),
        "{err}"
    );
    assert!(!err.contains("--control-rate`"), "{err}");
    // An implausible but valid value: a warning naming the key, and the run goes on.
    let file = dir.join("grippy.toml");
    std::fs::write(
        &file,
        paper_text().replace("friction = 0.8", "friction = 2.5"),
    )
    .unwrap();
    let out = output_ok(
        bin()
            .args(["run", "--no-record", "--duration", "0.5"])
            .arg(&file),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning:") && err.contains("physics.friction"),
        "{err}"
    );
}

/// A reader that has gone away (`garcia-twin run --json | head -c1`,
/// `garcia-twin compare | head -1`) is no error: each command runs to its end
/// and exits with its own code, without a panic, its files written; `bench`
/// ends quietly by SIGPIPE's default action.
#[test]
fn a_closed_stdout_ends_every_command_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let report = scratch("cli-epipe").join("report");
    let report_s = report.display().to_string();
    let cases: &[&[&str]] = &[
        &["run", "--json", "--no-record", "--duration", "2"],
        &["run", "--no-record", "--duration", "2"],
        &[
            "compare",
            "--model",
            "kinematic",
            "scenarios/compare/paper.toml",
        ],
        &[
            "validate",
            "scenarios/validation/line.toml",
            "--report",
            &report_s,
        ],
        &["replay", "tests/fixtures/mocap_twist.csv", "--no-record"],
        &["sweep", "sweeps/gains.toml", "--dry-run"],
        &["bench", "--repeat", "1"],
    ];
    for args in cases {
        // A pipe whose reader is closed before the command starts: its first
        // line to stdout meets EPIPE.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = bin()
            .current_dir(root())
            .args(*args)
            .stdout(writer)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        if args[0] == "bench" {
            assert_eq!(out.status.signal(), Some(13), "{args:?}: {err}");
        } else {
            assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        }
    }
    // The report was written although nobody read the table.
    assert!(report.join("report.json").is_file());
    assert!(report.join("report.md").is_file());
}

/// The `--flag`s an option line of `--help` defines (not the flags its
/// descriptions mention).
fn help_flags(help: &str) -> std::collections::BTreeSet<String> {
    help.lines()
        .filter_map(|l| {
            let l = l.trim_start();
            let l = l
                .strip_prefix("-h, ")
                .or(l.strip_prefix("-V, "))
                .unwrap_or(l);
            let name = l.strip_prefix("--")?;
            let end = name
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
                .unwrap_or(name.len());
            Some(format!("--{}", &name[..end]))
        })
        .filter(|f| f != "--help")
        .collect()
}

/// Every `--flag` word of `text`.
fn flags_in(text: &str) -> std::collections::BTreeSet<String> {
    text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
        .filter(|w| w.starts_with("--") && w[2..].starts_with(|c: char| c.is_ascii_lowercase()))
        .map(String::from)
        .collect()
}

/// Every subcommand, as the synopsis and the README's tour name them.
const COMMANDS: [&str; 16] = [
    "run",
    "replay",
    "calibrate",
    "validate",
    "bench",
    "bench sweep",
    "compare",
    "sweep",
    "sweep merge",
    "sweep plot",
    "import mrclam",
    "ros2 sim",
    "ros2 shadow",
    "ros2 control",
    "fidelity mrclam",
    "coordination",
];

/// The subcommand a line `garcia-twin CMD [SUB] …` runs (`sweep merge`,
/// `sweep plot`, `bench sweep`, `import mrclam`, `fidelity mrclam`,
/// `ros2 sim`, `ros2 shadow` and `ros2 control` are two words).
fn command_of(rest: &str) -> String {
    let mut words = rest.split_whitespace();
    let cmd = words.next().unwrap().to_string();
    match (cmd.as_str(), words.next()) {
        ("sweep", Some(sub @ ("merge" | "plot")))
        | ("bench", Some(sub @ "sweep"))
        | ("import" | "fidelity", Some(sub @ "mrclam"))
        | ("ros2", Some(sub @ ("sim" | "shadow" | "control"))) => {
            format!("{cmd} {sub}")
        }
        _ => cmd,
    }
}

/// The flags `garcia-twin CMD --help` defines.
fn defined_flags(cmd: &str) -> std::collections::BTreeSet<String> {
    let help = stdout_of(bin().args(cmd.split(' ')).arg("--help"));
    let defined = help_flags(&help);
    assert!(!defined.is_empty() || cmd == "sweep merge", "{cmd}: {help}");
    defined
}

/// The synopsis of the command line (docs/cli.md, the first code block: one
/// entry per subcommand, continuation lines indented, LOG FLAGS spelt out
/// below) names exactly the flags each subcommand's `--help` defines.
#[test]
fn the_cli_chapters_synopsis_names_exactly_the_flags_of_every_subcommand() {
    let doc = std::fs::read_to_string(root().join("docs/cli.md")).unwrap();
    let section = &doc[doc.find("# The command line").expect("the chapter's title")..];
    let block = &section[section.find("```\n").unwrap() + 4..];
    let (block, rest) = block.split_at(block.find("```").unwrap());
    let log_flags = rest
        .lines()
        .find(|l| l.starts_with("LOG FLAGS"))
        .map(|first| {
            let at = rest.find(first).unwrap();
            rest[at..].split("\n\n").next().unwrap().to_string()
        })
        .expect("the LOG FLAGS paragraph");
    let log_flags = flags_in(&log_flags);
    // Entries: "garcia-twin CMD [SUB] …" and their indented continuation lines.
    let mut entries: Vec<(String, String)> = Vec::new();
    for line in block.lines() {
        if let Some(rest) = line.strip_prefix("garcia-twin ") {
            entries.push((command_of(rest), line.to_string()));
        } else if line.starts_with(' ') {
            let last = entries.last_mut().expect("a continuation after an entry");
            last.1 += line;
        }
    }
    let listed: Vec<&str> = entries.iter().map(|e| e.0.as_str()).collect();
    assert_eq!(listed.len(), COMMANDS.len(), "{listed:?}");
    for cmd in COMMANDS {
        let (_, text) = entries
            .iter()
            .find(|e| e.0 == cmd)
            .unwrap_or_else(|| panic!("`garcia-twin {cmd}` is not in docs/cli.md's synopsis"));
        let mut documented = flags_in(text);
        if text.contains("LOG FLAGS") {
            documented.extend(log_flags.iter().cloned());
        }
        let defined = defined_flags(cmd);
        let missing: Vec<_> = defined.difference(&documented).collect();
        let unknown: Vec<_> = documented.difference(&defined).collect();
        assert!(
            missing.is_empty() && unknown.is_empty(),
            "garcia-twin {cmd}: flags missing from docs/cli.md: {missing:?}; docs/cli.md flags that do not exist: {unknown:?}"
        );
    }
}

/// The README's tour of the commands shows every subcommand, and each of its
/// examples uses only flags that subcommand has.
#[test]
fn the_readmes_tour_shows_every_subcommand_with_flags_it_has() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    // Command lines of the README's code blocks; a line ending in `\`
    // continues on the next; `#` starts a comment.
    let mut examples: Vec<(String, String)> = Vec::new();
    let mut in_block = false;
    let mut continued = false;
    for line in readme.lines() {
        if line.starts_with("```") {
            in_block = !in_block;
            continued = false;
            continue;
        }
        if !in_block {
            continue;
        }
        let code = line.split(" #").next().unwrap();
        if continued {
            examples.last_mut().unwrap().1 += code;
        } else if let Some(rest) = code.strip_prefix("garcia-twin ") {
            examples.push((command_of(rest), code.to_string()));
        }
        continued = code.trim_end().ends_with('\\');
    }
    for cmd in COMMANDS {
        assert!(
            examples.iter().any(|e| e.0 == cmd),
            "the README's tour has no example of `garcia-twin {cmd}`: {examples:?}"
        );
    }
    for (cmd, line) in &examples {
        let defined = defined_flags(cmd);
        let unknown: Vec<_> = flags_in(line)
            .into_iter()
            .filter(|f| !defined.contains(f))
            .collect();
        assert!(
            unknown.is_empty(),
            "the README's example `{line}` uses flags that `garcia-twin {cmd}` does not have: {unknown:?}"
        );
    }
}

#[test]
fn bench_names_a_run_that_fails_instead_of_panicking() {
    // The twin refuses continuous control; bench says which run, and why.
    let dir = scratch("bench-fails");
    let text = shipped_text("scenarios/paper_table1.toml").replacen(
        "rate_hz = 120.0\nspeed",
        "rate_hz = \"continuous\"\nspeed",
        1,
    );
    assert!(text.contains("\"continuous\""));
    let file = dir.join("continuous.toml");
    std::fs::write(&file, text).unwrap();
    let err = fails_with(
        bin().arg("bench").arg(&file).args(["--repeat", "1"]),
        "bench: the twin run of",
    );
    assert!(err.contains("continuous"), "{err}");
}

/// `--plant twin` is the default and the plant `--model dynamic` named: the
/// same summary (the outputs still write the twin as `dynamic`), and the
/// kinematic plant under either flag; another word is refused, listing the
/// plants by their names.
#[test]
fn the_plant_flag_takes_twin_and_the_older_model_dynamic() {
    let summary = |args: &[&str]| {
        let out = output_ok(
            bin()
                .args(["run", "--json", "--no-record", "--duration", "2"])
                .args(args),
        );
        let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v.as_object_mut().unwrap().remove("real_time_factor");
        v
    };
    let twin = summary(&["--plant", "twin"]);
    assert_eq!(twin["model"], "dynamic");
    assert_eq!(twin, summary(&["--model", "dynamic"]));
    assert_eq!(twin, summary(&["--model", "twin"]));
    assert_eq!(twin, summary(&[]));
    let kinematic = summary(&["--plant", "kinematic"]);
    assert_eq!(kinematic["model"], "kinematic");
    assert_eq!(kinematic, summary(&["--model", "kinematic"]));
    let out = bin()
        .args(["run", "--no-record", "--plant", "physics"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("twin, kinematic"), "{err}");
}
