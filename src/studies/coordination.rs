//! The θ-loop checked against theory (issue 25, section 4): delay margins
//! measured by bisection on the reduced first-order loop
//! ([`crate::sim::coordination::theta_loop`]) against τ* = π / (2 k_c λ_max)
//! (Olfati-Saber and Murray 2004), stability of the own-undelayed placement
//! for any constant delay (Münz, Papachristodoulou and Allgöwer 2010) with
//! the offset robots of different degree keep, and the predicted
//! placement's own margin. The table of docs/validation.md is generated here.
//!
//! Stability criterion: the swing (max − min) of the coordination error
//! e(t) = max_ij |θ_i − θ_j| over the last quarter of the run
//! ([3T/4, T]) against its swing over the second ([T/4, T/2]); the loop is
//! stable when it shrank, unstable when it grew or e passed 10⁶. A constant
//! offset has no swing, so a loop that settles on an offset counts as stable.

use crate::model::coordination::{
    CommGraph, DelayPlacement, GraphSpec, code_checker, delay_margin,
};
use crate::sim::coordination::theta_loop::{ThetaLoop, ThetaRun, offset_from_mean, spread};

/// The Euler step of every run \[s\] (also the margins' resolution).
pub const DT: f64 = 1e-3;
/// The length of every run \[s\].
pub const DURATION: f64 = 150.0;
/// The common path speed v_s \[1/s\].
pub const V_S: f64 = 1.0;

/// A swing below this is settled (round-off, not motion).
const SETTLED: f64 = 1e-10;

/// The graph `spec` over `n` robots (the study's own, always valid).
pub fn graph(spec: GraphSpec, n: usize) -> CommGraph {
    CommGraph::build(&spec, n, &code_checker(), "graph").expect("a valid study graph")
}

/// The study's θ-loop: θ_i(0) spread over ±0.4 so that every mode is excited.
pub fn theta_loop(
    graph: &CommGraph,
    k_c: f64,
    placement: DelayPlacement,
    delay_s: f64,
) -> ThetaLoop {
    ThetaLoop {
        graph: graph.clone(),
        k_c,
        v_s: V_S,
        placement,
        delay_s,
        dt: DT,
        duration: DURATION,
        initial: (0..graph.len())
            .map(|i| 0.4 * (1.7 * i as f64 + 0.5).sin())
            .collect(),
    }
}

/// The swing of e over records `a..b`.
fn swing(e: &[f64]) -> f64 {
    spread(e)
}

/// The growth ratio: the swing of e over [3T/4, T] over its swing over
/// [T/4, T/2]; infinite for a run that diverged, 0 for one that settled.
pub fn growth_ratio(run: &ThetaRun) -> f64 {
    if run.diverged {
        return f64::INFINITY;
    }
    let n = run.error.len();
    let late = swing(&run.error[3 * n / 4..]);
    if late < SETTLED {
        return 0.0;
    }
    late / swing(&run.error[n / 4..n / 2]).max(f64::MIN_POSITIVE)
}

/// Whether the loop is stable at delay `tau` (the growth ratio below 1).
pub fn is_stable(graph: &CommGraph, k_c: f64, placement: DelayPlacement, tau: f64) -> bool {
    growth_ratio(&theta_loop(graph, k_c, placement, tau).simulate()) < 1.0
}

/// The measured delay margin: from `start`, a bracket [stable, unstable]
/// found by halving or doubling (at most 8 times each), then bisection
/// down to one step. `None`: stable up to 2⁸ × `start`.
pub fn measured_margin(
    graph: &CommGraph,
    k_c: f64,
    placement: DelayPlacement,
    start: f64,
) -> Option<f64> {
    let stable = |tau: f64| is_stable(graph, k_c, placement, tau);
    let (mut lo, mut hi) = (start, start);
    if stable(start) {
        (0..8).find(|_| {
            lo = hi;
            hi *= 2.0;
            !stable(hi)
        })?;
    } else {
        (0..8).find(|_| {
            hi = lo;
            lo *= 0.5;
            stable(lo)
        })?;
    }
    for _ in 0..40 {
        if hi - lo <= DT {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if stable(mid) { lo = mid } else { hi = mid }
    }
    Some(0.5 * (lo + hi))
}

/// One row of the margin table.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginRow {
    /// The graph's name, e.g. "line of 3".
    pub graph: String,
    /// k_c \[1/s\].
    pub k_c: f64,
    /// λ_max(L).
    pub lambda_max: f64,
    /// τ* = π / (2 k_c λ_max) \[s\].
    pub formula: f64,
    /// The measured margin with both values delayed \[s\].
    pub both_delayed: f64,
    /// Own value undelayed: stable at 5 τ*, and the offset max_ij |θ_i − θ_j| it settles on.
    pub own_undelayed_at_5: (bool, f64),
    /// The measured margin with the neighbours predicted \[s\] (`None`: none found).
    pub predicted: Option<f64>,
}

/// The margin table's graphs: a line of 3 (λ_max = 3) and a ring of 5
/// (λ_max = 2 + 2 cos(π/5)), each at k_c = 1 and 0.5.
pub fn margin_cases() -> Vec<(String, CommGraph, f64)> {
    let mut out = Vec::new();
    for (name, g) in [
        ("line of 3", graph(GraphSpec::Line, 3)),
        ("ring of 5", graph(GraphSpec::Ring, 5)),
    ] {
        for k_c in [1.0, 0.5] {
            out.push((name.to_string(), g.clone(), k_c));
        }
    }
    out
}

/// Measure one row.
pub fn margin_row(name: &str, g: &CommGraph, k_c: f64) -> MarginRow {
    let lambda_max = g.lambda_max();
    let formula = delay_margin(k_c, lambda_max);
    let both =
        measured_margin(g, k_c, DelayPlacement::BothDelayed, formula).unwrap_or(f64::INFINITY);
    let run = theta_loop(g, k_c, DelayPlacement::NeighboursDelayed, 5.0 * formula).simulate();
    MarginRow {
        graph: name.to_string(),
        k_c,
        lambda_max,
        formula,
        both_delayed: both,
        own_undelayed_at_5: (growth_ratio(&run) < 1.0, spread(&run.theta)),
        predicted: measured_margin(g, k_c, DelayPlacement::Predicted, formula),
    }
}

/// One row of the offset table: a placement at a delay, where it settles.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetRow {
    /// The graph's name.
    pub graph: String,
    /// The placement.
    pub placement: DelayPlacement,
    /// τ \[s\].
    pub tau: f64,
    /// Stable by the criterion.
    pub stable: bool,
    /// max_ij |θ_i − θ_j| at the end.
    pub spread: f64,
    /// max_i |θ_i − θ̄| at the end.
    pub from_mean: f64,
}

/// The offset at the end of a run of `graph` (k_c = 1).
pub fn offset_row(name: &str, g: &CommGraph, placement: DelayPlacement, tau: f64) -> OffsetRow {
    let run = theta_loop(g, 1.0, placement, tau).simulate();
    OffsetRow {
        graph: name.to_string(),
        placement,
        tau,
        stable: growth_ratio(&run) < 1.0,
        spread: spread(&run.theta),
        from_mean: offset_from_mean(&run.theta),
    }
}

/// The offset table's cases: own undelayed on the line of 3 and the ring of
/// 5 at τ = 0.5 and 2.6 s, and predicted on both at 0.5 s.
pub fn offset_rows() -> Vec<OffsetRow> {
    let line = graph(GraphSpec::Line, 3);
    let ring = graph(GraphSpec::Ring, 5);
    let mut out = Vec::new();
    for (name, g) in [("line of 3", &line), ("ring of 5", &ring)] {
        for tau in [0.5, 2.6] {
            out.push(offset_row(name, g, DelayPlacement::NeighboursDelayed, tau));
        }
        out.push(offset_row(name, g, DelayPlacement::Predicted, 0.5));
    }
    out
}

/// The line-of-3 offset of the own-undelayed placement in closed form, for
/// k_c and v_s: in steady state all move at v = v_s / (1 + 4 k_c τ / 3) and
/// the middle robot trails the ends by v_s τ / (3 + 4 k_c τ) (from
/// L c = (v_s − v)/k_c 1 − v τ d, d = (1, 2, 1)).
pub fn line3_offset(k_c: f64, v_s: f64, tau: f64) -> f64 {
    v_s * tau / (3.0 + 4.0 * k_c * tau)
}

/// Everything the docs' table shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The margins, one row per graph and gain.
    pub margins: Vec<MarginRow>,
    /// The offsets.
    pub offsets: Vec<OffsetRow>,
}

/// Run the whole study (rows in parallel on the current rayon pool; the
/// result does not depend on the number of threads).
pub fn study() -> Study {
    use rayon::prelude::*;
    let cases = margin_cases();
    let margins = cases
        .par_iter()
        .map(|(n, g, k)| margin_row(n, g, *k))
        .collect();
    Study {
        margins,
        offsets: offset_rows(),
    }
}

/// Marker lines around the generated tables in docs/validation.md.
pub const TABLE_BEGIN: &str = "<!-- theta-loop-table:begin (generated by `garcia-twin coordination --readme docs/validation.md`) -->";
/// See [`TABLE_BEGIN`].
pub const TABLE_END: &str = "<!-- theta-loop-table:end -->";

/// A number of seconds, or "none up to …".
fn secs(v: Option<f64>) -> String {
    v.map_or("none found".into(), |v| format!("{v:.3}"))
}

/// The two tables as Markdown.
pub fn table(s: &Study) -> String {
    let mut out = String::from(
        "| graph | k_c [1/s] | λ_max | τ* = π/(2 k_c λ_max) [s] | both delayed: measured [s] | vs τ* | own undelayed at 5 τ* | predicted: measured [s] |\n|---|---:|---:|---:|---:|---:|---|---:|\n",
    );
    for r in &s.margins {
        let (ok, off) = r.own_undelayed_at_5;
        out += &format!(
            "| {} | {} | {:.4} | {:.3} | {:.3} | {:+.1} % | {} (offset {:.3}) | {} |\n",
            r.graph,
            r.k_c,
            r.lambda_max,
            r.formula,
            r.both_delayed,
            100.0 * (r.both_delayed / r.formula - 1.0),
            if ok { "stable" } else { "unstable" },
            off,
            secs(r.predicted)
        );
    }
    out += "\n| graph (k_c = 1, v_s = 1) | placement | τ [s] | stable | max_ij \\|θ_i − θ_j\\| | max_i \\|θ_i − θ̄\\| | closed form (line of 3) |\n|---|---|---:|---|---:|---:|---:|\n";
    for r in &s.offsets {
        let closed = match (r.graph.as_str(), r.placement) {
            ("line of 3", DelayPlacement::NeighboursDelayed) => {
                format!("{:.4}", line3_offset(1.0, V_S, r.tau))
            }
            (_, DelayPlacement::NeighboursDelayed) => "0 (regular)".into(),
            _ => "0".into(),
        };
        out += &format!(
            "| {} | {} | {} | {} | {:.4} | {:.4} | {closed} |\n",
            r.graph,
            r.placement.name(),
            r.tau,
            if r.stable { "yes" } else { "no" },
            r.spread,
            r.from_mean
        );
    }
    out
}

/// What lies between the markers of `text`.
pub fn current_table(text: &str) -> anyhow::Result<&str> {
    crate::io::markdown::between(text, TABLE_BEGIN, TABLE_END)
}

/// `text` with the tables between the markers replaced by `table`.
pub fn replace_table(text: &str, table: &str) -> anyhow::Result<String> {
    crate::io::markdown::replace_between(text, TABLE_BEGIN, TABLE_END, table)
}
