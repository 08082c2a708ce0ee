//! The documentation: README.md is a front page, docs/ holds the chapters, and
//! every relative link and figure path resolves from where its file is.

mod common;

use std::path::{Path, PathBuf};

use common::{root, rust_files};

/// README.md and every Markdown file under docs/ (sorted, relative to the root).
fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    let mut chapters: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .map(|p| Path::new("docs").join(p.file_name().unwrap()))
        .collect();
    chapters.sort();
    files.extend(chapters);
    files
}

/// The lines of `text` outside fenced code blocks.
fn prose(text: &str) -> Vec<&str> {
    let mut in_block = false;
    text.lines()
        .filter(|l| {
            if l.starts_with("```") {
                in_block = !in_block;
                return false;
            }
            !in_block
        })
        .collect()
}

/// The targets of the Markdown links and images `[text](target)` of `text`,
/// outside code blocks.
fn link_targets(text: &str) -> Vec<String> {
    let mut targets = Vec::new();
    for line in prose(text) {
        let mut rest = line;
        // Each link is bounded by its line, so this ends.
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            targets.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    targets
}

/// GitHub's anchor of a heading: lower case, punctuation dropped (`-` and `_`
/// kept), spaces turned into hyphens.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of every heading of a Markdown text.
fn anchors(text: &str) -> Vec<String> {
    prose(text)
        .into_iter()
        .filter(|l| l.starts_with('#'))
        .map(|l| anchor(l.trim_start_matches('#')))
        .collect()
}

#[test]
fn anchors_follow_githubs_rule() {
    assert_eq!(
        anchor(" Summary keys (`run --json`)"),
        "summary-keys-run---json"
    );
    assert_eq!(
        anchor(" The controller and the paper's errata"),
        "the-controller-and-the-papers-errata"
    );
    assert_eq!(
        anchor(" Clusters: Slurm and Kubernetes"),
        "clusters-slurm-and-kubernetes"
    );
    assert_eq!(anchor(" `replay`"), "replay");
}

/// Every relative link and image of README.md and docs/*.md names a file
/// that exists, seen from the file's own directory, and every `#anchor` a
/// heading of the file it points into.
#[test]
fn every_relative_link_of_the_docs_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in markdown_files() {
        let text = std::fs::read_to_string(root().join(&file)).unwrap();
        let dir = file.parent().unwrap();
        for target in link_targets(&text) {
            if target.starts_with("http://") || target.starts_with("https://") {
                continue;
            }
            checked += 1;
            let (path, fragment) = match target.split_once('#') {
                Some((p, f)) => (p, Some(f)),
                None => (target.as_str(), None),
            };
            let resolved = if path.is_empty() {
                file.clone()
            } else {
                dir.join(path)
            };
            let full = root().join(&resolved);
            if !full.exists() {
                broken.push(format!(
                    "{}: `{target}`: no {}",
                    file.display(),
                    resolved.display()
                ));
                continue;
            }
            if let Some(fragment) = fragment {
                let target_text = std::fs::read_to_string(&full).unwrap();
                if !anchors(&target_text).iter().any(|a| a == fragment) {
                    broken.push(format!(
                        "{}: `{target}`: no heading of {} has the anchor `#{fragment}`",
                        file.display(),
                        resolved.display()
                    ));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    assert!(
        checked > 50,
        "only {checked} links found: the parser is broken"
    );
}

/// The docs and the sources send the reader to nothing outside the
/// repository: the controller's derivation lives in docs/controllers.md, not
/// in a `shared/` folder beside one developer's checkout.
#[test]
fn nothing_points_outside_the_repository() {
    let mut files = markdown_files();
    files.push(PathBuf::from("src/sim/controller/maneuvering.rs"));
    let mut found = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(root().join(file)).unwrap();
        for (i, line) in text.lines().enumerate() {
            if line.contains("shared/spec") || line.contains("shared/paper") {
                found.push(format!("{}:{}: {line}", file.display(), i + 1));
            }
        }
    }
    assert!(
        found.is_empty(),
        "references outside the repository:\n{}",
        found.join("\n")
    );
    let controllers = std::fs::read_to_string(root().join("docs/controllers.md")).unwrap();
    for step in [
        "## Plant",
        "## The law",
        "## The Lyapunov function",
        "## Wheel speeds (eq. 39)",
    ] {
        assert!(
            controllers.contains(step),
            "docs/controllers.md has no section `{step}`"
        );
    }
}

/// README.md is a front page (at most 15 kB) that leads to the manual, and
/// the manual's index leads to every chapter.
#[test]
fn the_readme_is_a_front_page_and_the_index_names_every_chapter() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        readme.len() <= 15_000,
        "README.md has {} bytes; the manual's text belongs in docs/",
        readme.len()
    );
    for setup in ["cargo run --release", "cargo test --release"] {
        assert!(
            readme.contains(&format!("\n{setup} ")),
            "README.md lost `{setup}`"
        );
    }
    assert!(link_targets(&readme).iter().any(|t| t == "docs/README.md"));
    let index = std::fs::read_to_string(root().join("docs/README.md")).unwrap();
    let linked = link_targets(&index);
    for chapter in markdown_files().into_iter().skip(1) {
        let name = chapter.file_name().unwrap().to_str().unwrap();
        if name == "README.md" {
            continue;
        }
        assert!(
            linked.iter().any(|t| t == name),
            "docs/README.md does not link the chapter {name}"
        );
    }
}

/// The modules of `src/`, one per file (`sim/plant/twin/motor.rs` →
/// `sim::plant::twin::motor`, `sim/mod.rs` → `sim`), the crate root and the
/// binary left out.
fn src_modules() -> Vec<String> {
    let src = root().join("src");
    let mut out = Vec::new();
    for p in rust_files(&src) {
        let rel = p.strip_prefix(&src).unwrap().with_extension("");
        let mut parts: Vec<String> = rel
            .iter()
            .map(|c| c.to_string_lossy().into_owned())
            .collect();
        if parts.last().is_some_and(|l| l == "mod") {
            parts.pop();
        }
        if parts != ["lib"] && parts != ["main"] {
            out.push(parts.join("::"));
        }
    }
    out.sort();
    out
}

/// The rows of docs/library.md's "every module" table: the modules of the
/// first column (in backticks) and the whole row.
fn module_table(text: &str) -> Vec<(Vec<String>, String)> {
    let start = text
        .find("Every module, with its submodules")
        .expect("docs/library.md: no \"Every module\" table");
    text[start..]
        .lines()
        .skip_while(|l| !l.starts_with("| module"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let first = l.split('|').nth(1).unwrap_or("");
            let names = first
                .split('`')
                .skip(1)
                .step_by(2)
                .map(str::to_string)
                .collect();
            (names, l.to_string())
        })
        .collect()
}

/// docs/library.md's table of every module is `src/`'s: each module of a
/// layer (a top-level file, or a file or folder directly inside `model`,
/// `sim`, `io` or `studies`) has a row of its own, each deeper module is
/// named (`leaf` or its full path) in the row of its nearest listed
/// ancestor, and every module the table names exists.
#[test]
fn the_library_chapter_lists_every_module() {
    const LAYER_FOLDERS: &[&str] = &["model", "sim", "io", "studies"];
    let text = std::fs::read_to_string(root().join("docs/library.md")).unwrap();
    let rows = module_table(&text);
    assert!(rows.len() > 20, "only {} rows read", rows.len());
    let modules = src_modules();
    let listed: Vec<&String> = rows.iter().flat_map(|(names, _)| names).collect();
    let mut missing = Vec::new();
    for name in &listed {
        if !modules.contains(name) {
            missing.push(format!("`{name}` is listed, but src/ has no such module"));
        }
    }
    for m in &modules {
        if listed.contains(&m) {
            continue;
        }
        let parts: Vec<&str> = m.split("::").collect();
        let own_row = match parts.as_slice() {
            [top] => !LAYER_FOLDERS.contains(top),
            [top, _] => LAYER_FOLDERS.contains(top),
            _ => false,
        };
        if own_row {
            missing.push(format!("`{m}` has no row"));
            continue;
        }
        // A layer folder's own mod.rs (`io`) needs no row.
        let Some(ancestor) = (1..parts.len())
            .rev()
            .map(|k| parts[..k].join("::"))
            .find(|a| listed.contains(&a))
        else {
            continue;
        };
        let row = &rows.iter().find(|(n, _)| n.contains(&ancestor)).unwrap().1;
        let leaf = parts.last().unwrap();
        if !row.contains(&format!("`{leaf}`")) && !row.contains(&format!("`{m}`")) {
            missing.push(format!("`{m}` is not named in the row of `{ancestor}`"));
        }
    }
    assert!(
        missing.is_empty(),
        "docs/library.md, the table of every module:\n{}",
        missing.join("\n")
    );
}

/// The table of ranges in docs/scenarios.md is the parameter registry's; with
/// `GARCIA_TWIN_UPDATE_DOCS=1` the test rewrites it instead.
#[test]
fn the_scenarios_table_of_ranges_is_the_registry() {
    use garcia_twin::io::markdown::{REGISTRY_TABLE_BEGIN, REGISTRY_TABLE_END, registry_table};
    use garcia_twin::io::{atomic_file, markdown};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scenarios.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let table = registry_table();
    if std::env::var_os("GARCIA_TWIN_UPDATE_DOCS").is_some() {
        let new =
            markdown::replace_between(&text, REGISTRY_TABLE_BEGIN, REGISTRY_TABLE_END, &table)
                .unwrap();
        atomic_file::write(&path, new.as_bytes()).unwrap();
        return;
    }
    let current = markdown::between(&text, REGISTRY_TABLE_BEGIN, REGISTRY_TABLE_END).unwrap();
    assert_eq!(
        current,
        table.trim(),
        "docs/scenarios.md: the table of ranges is stale; \
         GARCIA_TWIN_UPDATE_DOCS=1 cargo test --release --test docs rewrites it"
    );
}

/// The table of the shipped assets' values and uncertainties in
/// docs/scenarios.md is the assets'; with `GARCIA_TWIN_UPDATE_DOCS=1` the
/// test rewrites it instead.
#[test]
fn the_scenarios_table_of_asset_values_is_the_assets() {
    use garcia_twin::io::markdown::{ASSET_TABLE_BEGIN, ASSET_TABLE_END, asset_table};
    use garcia_twin::io::{atomic_file, markdown};
    use garcia_twin::model::robot::Robot;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robots: Vec<Robot> = ["garcia", "create", "turtlebot3_burger"]
        .iter()
        .map(|n| Robot::load(&root.join(format!("assets/{n}.toml"))).unwrap())
        .collect();
    let path = root.join("docs/scenarios.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let table = asset_table(&robots);
    // Every cell states a σ: no shipped value leaves its uncertainty out.
    assert!(!table.contains("± ?"), "{table}");
    if std::env::var_os("GARCIA_TWIN_UPDATE_DOCS").is_some() {
        let new =
            markdown::replace_between(&text, ASSET_TABLE_BEGIN, ASSET_TABLE_END, &table).unwrap();
        atomic_file::write(&path, new.as_bytes()).unwrap();
        return;
    }
    let current = markdown::between(&text, ASSET_TABLE_BEGIN, ASSET_TABLE_END).unwrap();
    assert_eq!(
        current,
        table.trim(),
        "docs/scenarios.md: the table of asset values is stale; \
         GARCIA_TWIN_UPDATE_DOCS=1 cargo test --release --test docs rewrites it"
    );
}

/// The release profile's lowered opt-levels (Cargo.toml, docs/speed.md#building)
/// name crates that are in the build, and never one that the simulation runs
/// per step: a renamed crate would silently stop being lowered, and a
/// simulation crate at a lower level would slow every run.
#[test]
fn the_release_profile_lowers_only_crates_off_the_simulations_path() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest: toml::Table = std::fs::read_to_string(dir.join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let lock: toml::Table = std::fs::read_to_string(dir.join("Cargo.lock"))
        .unwrap()
        .parse()
        .unwrap();
    let locked: Vec<&str> = lock["package"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    let release = manifest["profile"]["release"].as_table().unwrap();
    // The base level stays 3 (cargo's default when unset).
    assert!(
        release
            .get("opt-level")
            .is_none_or(|v| v.as_integer() == Some(3)),
        "Cargo.toml: [profile.release] opt-level must stay 3"
    );
    let packages = release["package"].as_table().unwrap();
    assert!(
        packages.get("*").and_then(|t| t.get("opt-level")).is_none(),
        "Cargo.toml: no opt-level for every dependency (\"*\"): list the crates"
    );
    // The crates whose code a physics step, a controller update, a replay or a
    // calibration runs (non-generic code compiled in their own crate).
    const SIMULATION: &[&str] = &[
        "garcia-twin",
        "garcia-twin-python",
        "rapier2d-f64",
        "parry2d-f64",
        "nalgebra",
        "simba",
        "wide",
        "num-traits",
        "libm",
        "serde",
        "serde_core",
        "serde_json",
        "toml",
        "rayon",
        "rayon-core",
        "crossbeam-deque",
        "crossbeam-epoch",
        "crossbeam-utils",
        "argmin",
        "argmin-math",
        "rand_chacha",
        "rand_core",
        "rand_distr",
        "mcap",
        "lz4_flex",
        "pyo3",
        "numpy",
    ];
    let mut lowered = 0;
    for (name, settings) in packages {
        let Some(level) = settings.get("opt-level") else {
            continue;
        };
        lowered += 1;
        assert!(
            locked.contains(&name.as_str()),
            "Cargo.toml: [profile.release.package.{name}] names no crate of Cargo.lock"
        );
        assert!(
            !SIMULATION.contains(&name.as_str()),
            "Cargo.toml: {name} runs in the simulation and must stay at opt-level 3, not {level}"
        );
    }
    assert!(lowered > 0, "Cargo.toml: no crate's opt-level is lowered");
}

/// docs/ros2.md's topic and frame tables are `ros2 sim`'s own
/// (`io::ros2::topics`, which the node creates its endpoints from); with
/// `GARCIA_TWIN_UPDATE_DOCS=1` the test rewrites them instead.
#[test]
fn the_ros2_topic_and_frame_tables_are_the_nodes() {
    use garcia_twin::io::ros2::topics::{
        FRAME_TABLE_BEGIN, FRAME_TABLE_END, TOPIC_TABLE_BEGIN, TOPIC_TABLE_END, frame_table,
        topic_table,
    };
    use garcia_twin::io::{atomic_file, markdown};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/ros2.md");
    let mut text = std::fs::read_to_string(&path).unwrap();
    let tables = [
        (TOPIC_TABLE_BEGIN, TOPIC_TABLE_END, topic_table()),
        (FRAME_TABLE_BEGIN, FRAME_TABLE_END, frame_table()),
    ];
    if std::env::var_os("GARCIA_TWIN_UPDATE_DOCS").is_some() {
        for (begin, end, table) in &tables {
            text = markdown::replace_between(&text, begin, end, table).unwrap();
        }
        atomic_file::write(&path, text.as_bytes()).unwrap();
        return;
    }
    for (begin, end, table) in &tables {
        let current = markdown::between(&text, begin, end).unwrap();
        assert_eq!(
            current,
            table.trim(),
            "docs/ros2.md: a table is stale; \
             GARCIA_TWIN_UPDATE_DOCS=1 cargo test --release --test docs rewrites it"
        );
    }
}
