//! `garcia-twin sweep FILE` when the sweep's `base` is a fleet: a grid over
//! `coordination.*` keys into `results.csv` (a shard's `STEM.csv`) and,
//! for the whole sweep, `heatmap.svg` ([`crate::studies::fleet_sweep`]).

use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;

use super::output::{errln, outln};
use super::sweep::SweepRunArgs;
use crate::studies::fleet_heatmap::{HeatOptions, write_heatmap};
use crate::studies::fleet_sweep::{FleetSweep, point_count, write_csv};
use crate::studies::sweep::{Record, Shard, Spec};

/// Run the fleet sweep `spec` as `a` asks, on `pool`.
pub(super) fn cmd_sweep_fleet(
    a: &SweepRunArgs,
    spec: &Spec,
    shard: Shard,
    pool: &rayon::ThreadPool,
) -> anyhow::Result<ExitCode> {
    let file = spec.source.display();
    for (flag, given) in [
        ("--resume", a.resume),
        ("--record", Record::from(a.record) != Record::None),
        ("--show-run", a.show_run.is_some()),
    ] {
        if given {
            bail!("{file}: `{flag}`: not available for a fleet sweep yet");
        }
    }
    // Sized before any point is made (the library refuses it too, without the flag).
    let n = point_count(spec);
    if n > u128::from(a.max_runs) {
        bail!(
            "{file}: the sweep has {n} runs, over the limit of {}: raise it with --max-runs N",
            a.max_runs
        );
    }
    let sweep = FleetSweep::of_with(spec, a.max_runs)?;
    let n = sweep.points.len();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| std::path::Path::new("out/sweeps").join(&sweep.name));
    outln!(
        "fleet sweep {}: {n} runs ({}) on the {} plant, shard {}",
        sweep.name,
        sweep.keys.join(" × "),
        sweep.plant.name(),
        shard.stem()
    );
    if a.dry_run {
        return Ok(ExitCode::SUCCESS);
    }
    let t0 = Instant::now();
    let rows = pool.install(|| sweep.run(shard));
    let csv = out.join(format!("{}.csv", shard.stem()));
    write_csv(&csv, &sweep, &rows)?;
    let failed = rows.iter().filter(|r| r.outcome.is_err()).count();
    outln!(
        "{} runs in {:.1} s ({failed} failed) → {}",
        rows.len(),
        t0.elapsed().as_secs_f64(),
        csv.display()
    );
    if shard.is_whole() {
        let svg = out.join("heatmap.svg");
        match write_heatmap(&svg, &sweep, &rows, &HeatOptions::default()) {
            Ok(()) => outln!("heatmap → {}", svg.display()),
            Err(e) => errln!("note: no heatmap: {e:#}"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
