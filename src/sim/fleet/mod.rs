//! A fleet: several robots on one floor, their path parameters synchronised
//! over a communication graph (issue 25, sections 2 and 3).
//!
//! [`Fleet`] is the model, compiled once from a scenario file with
//! `[[robots]]` ([`spec`]) and immutable: each robot's whole one-robot
//! [`Scenario`], the graph, the links and k_c. [`run::FleetState`] is the
//! state (every robot's plant, loop and law state, and the links), cheap to
//! clone. [`run::run_fleet`] steps it; [`run::FleetReport`] holds the
//! per-robot traces and the fleet's metrics.
//!
//! θ normalised: robot i exchanges η_i = θ_i / ℓ_i, with ℓ_i the period of
//! a closed path (one lap is 1) and ℓ_i = 1 on an open path (θ is then arc
//! length in metres: a line, a spline). The term u_c = −k_c Σ a_ij (η_i − η_j)
//! corrects η̇, so the law's θ̇ gets ℓ_i u_c; robots on closed paths of
//! different length then stay abreast lap for lap. A fleet mixes no open
//! and closed paths (their η would not compare).

pub mod metrics;
pub mod run;
pub mod spec;
pub mod twin;

use std::path::{Path as FsPath, PathBuf};

use crate::error::{Checker, ConfigError, parse_toml};
use crate::model::coordination::{CommGraph, DelayPlacement, LinkSpec};
use crate::model::geometry::Pose;
use crate::model::reference_path::Domain;
use crate::sim::controller::ControllerKind;
use crate::sim::scenario::{ControlRate, Scenario, Source};

/// One robot of a fleet.
#[derive(Debug, Clone)]
pub struct FleetRobot {
    /// Its name (`name`, else `robot<i>`).
    pub name: String,
    /// Its whole one-robot scenario (path, law, robot, sensor, seed).
    pub scenario: Scenario,
    /// ℓ_i: θ_i / ℓ_i is the normalised path parameter it exchanges.
    pub theta_scale: f64,
}

/// A fleet scenario, compiled and checked.
#[derive(Debug, Clone)]
pub struct Fleet {
    /// The file's `name`, else its stem.
    pub name: String,
    /// The file.
    pub source: PathBuf,
    /// The robots, in the order of `[[robots]]` (graph indices).
    pub robots: Vec<FleetRobot>,
    /// The communication graph.
    pub graph: CommGraph,
    /// k_c \[1/s\].
    pub k_c: f64,
    /// Where the delay sits.
    pub placement: DelayPlacement,
    /// The links.
    pub links: LinkSpec,
    /// The controllers' common rate \[Hz\].
    pub control_hz: f64,
}

impl Fleet {
    /// Read and compile a fleet file.
    pub fn load(path: &FsPath) -> Result<Self, ConfigError> {
        let text = crate::sim::scenario::read_scenario_file(path)?;
        Self::from_toml(path, &text)
    }

    /// Compile fleet text; `path` names the file in errors and anchors the
    /// robots' relative asset paths.
    pub fn from_toml(path: &FsPath, text: &str) -> Result<Self, ConfigError> {
        let table: toml::Table = parse_toml(path, text)?;
        let c = Checker::new(path);
        let entries = spec::robot_entries(&c, &table)?;
        let coord = spec::coordination(&c, &table)?;
        let mut robots: Vec<FleetRobot> = Vec::with_capacity(entries.len());
        for (i, entry) in entries.iter().enumerate() {
            let name = spec::robot_name(&c, i, entry)?;
            if let Some(j) = robots.iter().position(|r| r.name == name) {
                return Err(c.err(
                    &format!("robots[{i}].name"),
                    format!("robot {j} is already called \"{name}\""),
                ));
            }
            let own = spec::robot_table(&c, &table, i, entry)?;
            let src = Source {
                path,
                table: &own,
                text: None,
            };
            let scenario = Scenario::compile(src, None).map_err(|e| in_robot(e, path, i, entry))?;
            let theta_scale = match scenario.path.domain() {
                Domain::Periodic { period } => period,
                Domain::Open { .. } => 1.0,
            };
            robots.push(FleetRobot {
                name,
                scenario,
                theta_scale,
            });
        }
        let graph = CommGraph::build(&coord.graph, robots.len(), &c, "coordination.graph")?;
        let control_hz = check_robots(&c, &robots, coord.k_c)?;
        check_placement(&c, &robots)?;
        Ok(Fleet {
            name: robots[0].scenario.name.clone(),
            source: path.to_path_buf(),
            robots,
            graph,
            k_c: coord.k_c,
            placement: coord.placement,
            links: coord.links,
            control_hz,
        })
    }

    /// The number of robots.
    pub fn len(&self) -> usize {
        self.robots.len()
    }

    /// Whether the fleet has no robot (never true of a compiled fleet).
    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// The simulated time \[s\] (the file's `duration`, shared).
    pub fn duration(&self) -> f64 {
        self.robots[0].scenario.duration
    }
}

/// A robot's compile error: a key the robot's element set is named under
/// `robots[i]`; one of the file's shared sections or of an asset keeps its name.
fn in_robot(mut e: ConfigError, path: &FsPath, i: usize, entry: &toml::Table) -> ConfigError {
    let top = e.key.split(['.', '[']).next().unwrap_or("");
    let from_entry = entry.contains_key(top)
        || (top == "path" && entry.contains_key("slot"))
        || (top == "robot" && entry.contains_key("asset"));
    if e.file == path && from_entry {
        e.key = format!("robots[{i}].{}", e.key);
    } else if e.file == path {
        e.reason = format!("robot {i}: {}", e.reason);
    }
    e
}

/// The robots against each other: one control rate, closed loops only, the
/// maneuvering law wherever k_c > 0, paths all open or all closed. The rate.
fn check_robots(c: &Checker<'_>, robots: &[FleetRobot], k_c: f64) -> Result<f64, ConfigError> {
    let mut hz = None;
    for (i, r) in robots.iter().enumerate() {
        let sc = &r.scenario;
        if sc.commands.is_some() {
            return Err(c.err(
                &format!("robots[{i}]"),
                "a fleet's robots close their loops: [commands] (open loop) has no place here",
            ));
        }
        let ControlRate::Hz(f) = sc.control_rate else {
            return Err(c.err(
                "controller.rate_hz",
                "a fleet runs its controllers sampled: give a rate in Hz, not \"continuous\"",
            ));
        };
        match hz {
            None => hz = Some(f),
            Some(h) if h != f => {
                return Err(c.err(
                    &format!("robots[{i}].controller.rate_hz"),
                    format!("every robot of a fleet updates at the same rate: robot 0 at {h} Hz, robot {i} at {f} Hz"),
                ));
            }
            Some(_) => {}
        }
        let kind = sc.law.kind();
        if k_c > 0.0 && kind != ControllerKind::Maneuvering {
            return Err(c.err(
                &format!("robots[{i}].controller.kind"),
                format!("coordination (k_c = {k_c}) corrects the maneuvering law's path-parameter speed; robot {i} runs \"{}\", which has none: use kind = \"maneuvering\" or k_c = 0", kind.name()),
            ));
        }
        let closed = |r: &FleetRobot| matches!(r.scenario.path.domain(), Domain::Periodic { .. });
        if closed(r) != closed(&robots[0]) {
            return Err(c.err(
                &format!("robots[{i}].path"),
                "a fleet's paths are all closed or all open: their normalised path parameters (laps, or metres) would not compare",
            ));
        }
    }
    Ok(hz.expect("at least one robot"))
}

/// The footprint of a robot at `pose` (P the axle midpoint): its four
/// corners, counter-clockwise.
pub fn footprint(sc: &Scenario, pose: Pose) -> [[f64; 2]; 4] {
    let g = &sc.robot.geometry;
    let (front, back, half) = (g.axle_to_nose, g.axle_to_nose - g.length, 0.5 * g.width);
    let (s, co) = pose.psi.sin_cos();
    [[back, -half], [front, -half], [front, half], [back, half]]
        .map(|[x, y]| [pose.x + co * x - s * y, pose.y + s * x + co * y])
}

/// Whether two convex quadrilaterals overlap (separating axes: the edges'
/// normals of both).
pub fn overlap(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> bool {
    let separated_by = |poly: &[[f64; 2]; 4]| {
        (0..4).any(|k| {
            let (p, q) = (poly[k], poly[(k + 1) % 4]);
            let n = [q[1] - p[1], p[0] - q[0]];
            let proj = |v: &[[f64; 2]; 4]| {
                v.iter()
                    .map(|c| n[0] * c[0] + n[1] * c[1])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x), hi.max(x))
                    })
            };
            let ((a0, a1), (b0, b1)) = (proj(a), proj(b));
            a1 < b0 || b1 < a0
        })
    };
    !(separated_by(a) || separated_by(b))
}

/// No two robots placed overlapping at t = 0.
fn check_placement(c: &Checker<'_>, robots: &[FleetRobot]) -> Result<(), ConfigError> {
    let prints: Vec<_> = robots
        .iter()
        .map(|r| footprint(&r.scenario, r.scenario.initial_pose))
        .collect();
    for j in 1..robots.len() {
        for i in 0..j {
            if overlap(&prints[i], &prints[j]) {
                let (a, b) = (
                    robots[i].scenario.initial_pose,
                    robots[j].scenario.initial_pose,
                );
                return Err(c.err(
                    &format!("robots[{j}].initial"),
                    format!(
                        "robot {j} ({}) at ({}, {}) overlaps robot {i} ({}) at ({}, {}): their footprints intersect at the start",
                        robots[j].name, b.x, b.y, robots[i].name, a.x, a.y
                    ),
                ));
            }
        }
    }
    Ok(())
}
