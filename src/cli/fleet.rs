//! `garcia-twin run` on a fleet scenario (a file with `[[robots]]`): every
//! robot's summary and the fleet's coordination metrics.

use std::process::ExitCode;

use anyhow::{Context, bail};

use super::output::{errln, outln};
use super::run::RunArgs;
use super::{CLI_FILE, check_writable, flags};
use crate::io::trace_csv;
use crate::sim::fleet::metrics::{FleetSummary, summarize, summary_json};
use crate::sim::fleet::{Fleet, run::run_fleet};
use crate::sim::{RunOptions, SimError, Trace};
use std::path::PathBuf;

/// Run the fleet file `path` as `a` asks.
pub(super) fn cmd_run_fleet(a: &RunArgs, path: &std::path::Path) -> anyhow::Result<ExitCode> {
    let tol = a.settle.checked()?;
    for (flag, given) in [
        ("--log", a.log.is_some()),
        ("--bag", a.bag.is_some()),
        ("--control-rate", a.control_rate.is_some()),
        ("--connect", a.connect.is_some()),
        ("--fault-at", a.fault_at.is_some()),
    ] {
        if given {
            bail!("{CLI_FILE}: `{flag}`: not available for a fleet scenario yet (one robot only)");
        }
    }
    let mut fleet = Fleet::load(path)?;
    if let Some(d) = a.duration {
        let d = flags().param_as("--duration", "duration", d)?;
        for r in &mut fleet.robots {
            r.scenario.duration = d;
        }
    }
    flags().positive("--pose-rate", a.pose_rate)?;
    let out_file = (!a.no_record).then(|| {
        a.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("out/{}-{}.rrd", fleet.name, a.plant.name())))
    });
    // Unwritable outputs fail before the simulation.
    for (flag, file) in [("--out", &out_file), ("--csv", &a.csv)] {
        if let Some(f) = file {
            check_writable(f).with_context(|| format!("`{flag}` {}", f.display()))?;
        }
    }
    let stop = crate::interrupt::install();
    let opts = RunOptions {
        stop: Some(stop),
        fault_at: None,
        seed: a.seed,
    };
    let mut traces = vec![Trace::default(); fleet.len()];
    let res = run_fleet(&fleet, a.plant, opts, &mut traces);
    let end = match res {
        Ok(end) => end,
        Err(SimError::Interrupted { t }) => {
            errln!("interrupted at t = {t:.3} s: no recording or CSV written");
            return Ok(ExitCode::from(crate::interrupt::EXIT_INTERRUPTED));
        }
        Err(e) => {
            return Err(anyhow::Error::new(e).context(format!("scenario {}", path.display())));
        }
    };
    write_files(a, &fleet, &traces, out_file.as_deref())?;
    let s = summarize(&fleet, a.plant.name(), &traces, &end, tol);
    if a.json {
        let v = summary_json(&fleet, a.plant.name(), &s, out_file.as_deref());
        outln!("{}", serde_json::to_string(&v)?);
    } else {
        print_human(&fleet, &s);
        if let Some(f) = &out_file {
            outln!(
                "  recording: {} (open with `rerun {}`)",
                f.display(),
                f.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The fleet's recording (`--out`, unless `--no-record`) and `--csv`: one
/// file, a `robot` column first and `eta` last ([`trace_csv::FLEET_HEADER`]).
fn write_files(
    a: &RunArgs,
    fleet: &Fleet,
    traces: &[Trace],
    out: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    if let Some(f) = out {
        crate::io::rrd::fleet::write_fleet(f, fleet, a.plant, traces, a.pose_rate)
            .with_context(|| format!("cannot record to {}", f.display()))?;
    }
    if let Some(csv) = &a.csv {
        let rows: Vec<trace_csv::FleetRows<'_>> = fleet
            .robots
            .iter()
            .zip(traces)
            .map(|(r, t)| trace_csv::FleetRows {
                name: &r.name,
                theta_scale: r.theta_scale,
                samples: &t.samples,
            })
            .collect();
        trace_csv::write_fleet(csv, &rows)?;
    }
    Ok(())
}

/// The fleet's summary in words.
fn print_human(fleet: &Fleet, s: &FleetSummary) {
    let opt = |v: Option<f64>, unit: &str| v.map_or("never".into(), |x| format!("{x:.4} {unit}"));
    outln!(
        "fleet {} ({}), {} robots, k_c = {} 1/s, {} (λ_max {:.3}, both-delayed margin {})",
        fleet.name,
        fleet.source.display(),
        fleet.len(),
        s.k_c,
        s.placement,
        s.lambda_max,
        opt(s.delay_margin_s, "s")
    );
    for r in &s.robots {
        outln!(
            "  {}: settled {}, rms cross-track {}, final |Y_r − P| {:.4} m",
            r.name,
            opt(r.summary.settling_time_s, "s"),
            opt(r.summary.rms_cross_track_m, "m"),
            r.summary.final_reference_error_m
        );
    }
    outln!(
        "  coordination error max_ij |η_i − η_j|: {:.4} at start, {:.4} at the end, max {} after the fleet settled ({})",
        s.coordination_error_initial,
        s.coordination_error_final,
        s.coordination_error_max_after_settling
            .map_or("-".into(), |x| format!("{x:.4}")),
        opt(s.fleet_settling_time_s, "s")
    );
    outln!(
        "  least distance between robots {}, footprints overlapping at {} updates; messages {} sent, {} dropped, {} lost in outages",
        opt(s.min_inter_robot_distance_m, "m"),
        s.footprint_overlap_updates,
        s.messages_sent,
        s.messages_dropped,
        s.messages_lost_in_outage
    );
}
