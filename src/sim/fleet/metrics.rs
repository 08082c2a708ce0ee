//! A fleet run's metrics (docs/validation.md, "Fleet metrics"): each robot's
//! one-robot summary, the coordination error e(t) = max_ij |η_i − η_j|
//! (η = θ / ℓ, normalised: laps on closed paths, metres on open ones) at each
//! common update, summarised after the fleet settled (the latest of the
//! robots' settling times), and the robots' nearness to each other.

use crate::sim::fleet::{Fleet, footprint, overlap};
use crate::sim::metrics::{self, Summary, rms};
use crate::sim::trace::Trace;

use super::run::FleetEnd;

/// One robot's summary, named.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotSummary {
    /// The robot's name.
    pub name: String,
    /// Its one-robot summary.
    #[serde(flatten)]
    pub summary: Summary,
}

/// The summary of a fleet run (the `--json` object of `run` on a fleet).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FleetSummary {
    /// Each robot's summary.
    pub robots: Vec<RobotSummary>,
    /// k_c \[1/s\] and the placement's name.
    pub k_c: f64,
    /// Where the delay sits.
    pub placement: &'static str,
    /// λ_max of the graph's Laplacian and the both-delayed margin π/(2 k_c λ_max) \[s\].
    pub lambda_max: f64,
    /// See [`FleetSummary::lambda_max`] (null without coupling).
    pub delay_margin_s: Option<f64>,
    /// The latest of the robots' settling times \[s\]; null if one never settled.
    pub fleet_settling_time_s: Option<f64>,
    /// e at t = 0 and at the end.
    pub coordination_error_initial: f64,
    /// See [`FleetSummary::coordination_error_initial`].
    pub coordination_error_final: f64,
    /// max and RMS of e after the fleet settled (null if it never did).
    pub coordination_error_max_after_settling: Option<f64>,
    /// See [`FleetSummary::coordination_error_max_after_settling`].
    pub coordination_error_rms_after_settling: Option<f64>,
    /// The least distance between two robots' P over the run \[m\] (null: one robot).
    pub min_inter_robot_distance_m: Option<f64>,
    /// Updates at which two robots' footprints overlapped (the kinematic
    /// plant lets robots pass through each other; this counts it).
    pub footprint_overlap_updates: u64,
    /// Messages sent, dropped, lost in outages, delivered.
    pub messages_sent: u64,
    /// See [`FleetSummary::messages_sent`].
    pub messages_dropped: u64,
    /// See [`FleetSummary::messages_sent`].
    pub messages_lost_in_outage: u64,
    /// See [`FleetSummary::messages_sent`].
    pub messages_delivered: u64,
}

/// e(t_k) = max_ij |η_i − η_j| at every common update k, with its time \[s\].
pub fn coordination_error(fleet: &Fleet, traces: &[Trace]) -> Vec<(f64, f64)> {
    let rows = traces.iter().map(|t| t.samples.len()).min().unwrap_or(0);
    (0..rows)
        .map(|k| {
            let (lo, hi) = fleet.robots.iter().zip(traces).fold(
                (f64::INFINITY, f64::NEG_INFINITY),
                |(lo, hi), (r, tr)| {
                    let eta = tr.samples[k].control.theta / r.theta_scale;
                    (lo.min(eta), hi.max(eta))
                },
            );
            (traces[0].samples[k].t(), hi - lo)
        })
        .collect()
}

/// The least distance between two robots' P and the updates at which two
/// footprints overlapped.
fn nearness(fleet: &Fleet, traces: &[Trace]) -> (f64, u64) {
    let rows = traces.iter().map(|t| t.samples.len()).min().unwrap_or(0);
    let reach = fleet
        .robots
        .iter()
        .map(|r| {
            r.scenario
                .robot
                .geometry
                .length
                .hypot(r.scenario.robot.geometry.width)
        })
        .fold(0.0, f64::max);
    let (mut least, mut overlaps) = (f64::INFINITY, 0);
    for k in 0..rows {
        let mut hit = false;
        for j in 1..traces.len() {
            for i in 0..j {
                let (a, b) = (traces[i].samples[k].pose, traces[j].samples[k].pose);
                let d = (a.x - b.x).hypot(a.y - b.y);
                least = least.min(d);
                if !hit && d < reach {
                    let (fa, fb) = (
                        footprint(&fleet.robots[i].scenario, a),
                        footprint(&fleet.robots[j].scenario, b),
                    );
                    hit = overlap(&fa, &fb);
                }
            }
        }
        overlaps += u64::from(hit);
    }
    (least, overlaps)
}

/// Summarise a fleet run on the plant `model` with settling tolerance `tol` \[m\].
pub fn summarize(
    fleet: &Fleet,
    model: &str,
    traces: &[Trace],
    end: &FleetEnd,
    tol: f64,
) -> FleetSummary {
    let robots: Vec<RobotSummary> = fleet
        .robots
        .iter()
        .zip(traces)
        .enumerate()
        .map(|(i, (r, tr))| RobotSummary {
            name: r.name.clone(),
            summary: metrics::summarize(
                model,
                r.scenario.path.as_ref(),
                &r.scenario.speed,
                &tr.samples,
                tol,
                end.dynamic.get(i).cloned().flatten(),
            ),
        })
        .collect();
    let settled = robots
        .iter()
        .map(|r| r.summary.settling_time_s)
        .try_fold(0.0f64, |a, t| t.map(|t| a.max(t)));
    let e = coordination_error(fleet, traces);
    let after: Vec<f64> = match settled {
        Some(ts) => e
            .iter()
            .filter(|(t, _)| *t >= ts)
            .map(|(_, x)| *x)
            .collect(),
        None => Vec::new(),
    };
    let (least, overlaps) = nearness(fleet, traces);
    let lambda_max = fleet.graph.lambda_max();
    let margin = crate::model::coordination::delay_margin(fleet.k_c, lambda_max);
    FleetSummary {
        robots,
        k_c: fleet.k_c,
        placement: fleet.placement.name(),
        lambda_max,
        delay_margin_s: margin.is_finite().then_some(margin),
        fleet_settling_time_s: settled,
        coordination_error_initial: e.first().map_or(0.0, |x| x.1),
        coordination_error_final: e.last().map_or(0.0, |x| x.1),
        coordination_error_max_after_settling: after.iter().copied().reduce(f64::max),
        coordination_error_rms_after_settling: (!after.is_empty()).then(|| rms(&after)),
        min_inter_robot_distance_m: least.is_finite().then_some(least),
        footprint_overlap_updates: overlaps,
        messages_sent: end.links.sent,
        messages_dropped: end.links.dropped,
        messages_lost_in_outage: end.links.lost_in_outage,
        messages_delivered: end.links.delivered,
    }
}

/// The fleet's `run --json` object, the same from the command line and from
/// Python: the summary's keys, `scenario`, `model` and `recording` (the file
/// written, or null).
pub fn summary_json(
    fleet: &Fleet,
    model: &str,
    s: &FleetSummary,
    recording: Option<&std::path::Path>,
) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap_or(serde_json::Value::Null);
    if let Some(o) = v.as_object_mut() {
        o.insert("scenario".into(), fleet.name.clone().into());
        o.insert("model".into(), model.into());
        let rec = recording.map(|f| f.display().to_string());
        o.insert("recording".into(), rec.into());
    }
    v
}
