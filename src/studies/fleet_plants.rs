//! The twin fleet against the kinematic fleet on the same scenarios (issue
//! 25, section 4, "a second table"): each shipped fleet file run on both
//! plants with its own seeds, the fleet metrics side by side
//! (`sim::fleet::metrics`, docs/validation.md "Fleet metrics").

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::sim::fleet::Fleet;
use crate::sim::fleet::metrics::{FleetSummary, summarize};
use crate::sim::fleet::run::run_fleet;
use crate::sim::metrics::DEFAULT_SETTLE_TOL;
use crate::sim::{PlantKind, RunOptions, Trace};

/// The opening marker of the generated table in docs/validation.md.
pub const FLEET_PLANT_TABLE_BEGIN: &str = "<!-- fleet-plant-table:begin (generated: GARCIA_TWIN_UPDATE_DOCS=1 cargo test --release --test twin_fleet the_twin_against_kinematic_table) -->";
/// The closing marker of the generated table.
pub const FLEET_PLANT_TABLE_END: &str = "<!-- fleet-plant-table:end -->";

/// One fleet file on one plant.
#[derive(Debug, Clone)]
pub struct PlantRow {
    /// The fleet's name.
    pub scenario: String,
    /// The plant it ran on.
    pub plant: PlantKind,
    /// Its fleet metrics (settling tolerance [`DEFAULT_SETTLE_TOL`]).
    pub summary: FleetSummary,
}

/// The shipped fleet files: `scenarios/fleet/*.toml` under `root`, sorted.
pub fn shipped(root: &Path) -> Result<Vec<PathBuf>> {
    let dir = root.join("scenarios/fleet");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("{}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    Ok(files)
}

/// Each fleet file of `paths` on the twin, then on the kinematic plant.
pub fn rows(paths: &[PathBuf]) -> Result<Vec<PlantRow>> {
    let mut out = Vec::with_capacity(2 * paths.len());
    for path in paths {
        let fleet = Fleet::load(path)?;
        for plant in [PlantKind::Twin, PlantKind::Kinematic] {
            let mut traces = vec![Trace::default(); fleet.len()];
            let end = run_fleet(&fleet, plant, RunOptions::default(), &mut traces)
                .with_context(|| format!("{} on the {} plant", path.display(), plant.name()))?;
            let summary = summarize(&fleet, plant.name(), &traces, &end, DEFAULT_SETTLE_TOL);
            out.push(PlantRow {
                scenario: fleet.name.clone(),
                plant,
                summary,
            });
        }
    }
    Ok(out)
}

/// The markdown table of `rows` (between the markers, without them).
pub fn table(rows: &[PlantRow]) -> String {
    let opt =
        |x: Option<f64>, digits: usize| x.map_or("never".to_string(), |v| format!("{v:.digits$}"));
    let mut t = String::from(
        "\n| scenario | plant | e final | e max after settling | e rms after settling | settling [s] | min distance [m] | footprint overlaps |\n\
         |---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let s = &r.summary;
        t += &format!(
            "| {} | {} | {:.4} | {} | {} | {} | {} | {} |\n",
            r.scenario,
            r.plant.name(),
            s.coordination_error_final,
            opt(s.coordination_error_max_after_settling, 4),
            opt(s.coordination_error_rms_after_settling, 4),
            opt(s.fleet_settling_time_s, 2),
            opt(s.min_inter_robot_distance_m, 3),
            s.footprint_overlap_updates,
        );
    }
    t + "\n"
}
