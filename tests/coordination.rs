//! Coordination of path parameters checked against theory (issue 25,
//! section 4), on the reduced θ-loop of robots on their paths: the
//! simulation is the independent check of the literature's formulas.

mod common;

use common::root;
use garcia_twin::model::coordination::{DelayPlacement::*, GraphSpec, delay_margin};
use garcia_twin::sim::coordination::theta_loop::{offset_from_mean, spread};
use garcia_twin::studies::coordination::*;

/// The issue's reference numbers for the 3-robot line, k_c = 1, v_s = 1.
#[test]
fn the_line_of_three_reproduces_the_issues_numbers() {
    let line = graph(GraphSpec::Line, 3);
    assert!(
        (delay_margin(1.0, line.lambda_max()) - 0.524).abs() < 1e-3,
        "the issue's 0.524"
    );
    // Both delayed: stable at 0.5, unstable at 0.55 (τ* = 0.524).
    assert!(is_stable(&line, 1.0, BothDelayed, 0.5));
    let above = theta_loop(&line, 1.0, BothDelayed, 0.55).simulate();
    assert!(growth_ratio(&above) > 1.0, "grows at 0.55");
    // Own undelayed: stable up to 2.6, offsets (from the mean) 0.067 and 0.13,
    // and the spread is the closed form v_s τ / (3 + 4 k_c τ).
    for (tau, from_mean) in [(0.5, 0.067), (2.6, 0.13)] {
        let run = theta_loop(&line, 1.0, NeighboursDelayed, tau).simulate();
        assert!(growth_ratio(&run) < 1.0, "stable at {tau}");
        let off = offset_from_mean(&run.theta);
        assert!((off - from_mean).abs() < 0.001, "offset {off} at τ = {tau}");
        let closed = line3_offset(1.0, 1.0, tau);
        let sp = spread(&run.theta);
        // Still settling at 150 s for τ = 2.6 (the slowest mode): 1e-4 of 0.19.
        assert!(
            (sp - closed).abs() < 1e-4,
            "spread {sp} vs {closed} at {tau}"
        );
        // The middle robot (degree 2) trails the ends.
        assert!(run.theta[1] < run.theta[0] && run.theta[1] < run.theta[2]);
    }
    // Predicted: no offset at 0.5, unstable at 1.0.
    let run = theta_loop(&line, 1.0, Predicted, 0.5).simulate();
    assert!(growth_ratio(&run) < 1.0 && spread(&run.theta) < 1e-6);
    assert!(!is_stable(&line, 1.0, Predicted, 1.0));
}

/// The measured margins are within 10 % of π / (2 k_c λ_max) for two graphs
/// and two gains, the own-undelayed loop is stable at 5 τ* with no offset
/// on the ring (regular) and some on the line, the predicted loop has a
/// margin of its own beyond τ*, and docs/validation.md holds this table
/// (regenerate with `garcia-twin coordination --readme docs/validation.md`).
#[test]
fn the_margin_table_holds_and_is_the_docs_table() {
    let s = study();
    assert_eq!(s.margins.len(), 4);
    for r in &s.margins {
        let rel = r.both_delayed / r.formula - 1.0;
        assert!(
            rel.abs() < 0.10,
            "{} k_c {}: {} vs {}",
            r.graph,
            r.k_c,
            r.both_delayed,
            r.formula
        );
        let (stable, off) = r.own_undelayed_at_5;
        assert!(stable, "{} own undelayed at 5 τ*", r.graph);
        if r.graph.starts_with("ring") {
            // Regular: no offset (what is left at 150 s is the transient).
            assert!(off < 1e-4, "ring offset {off}");
        } else {
            assert!(off > 0.1, "line offset {off}");
        }
        let p = r.predicted.expect("the predicted loop has a margin");
        assert!(p > r.formula && p < 2.0 * r.formula, "predicted margin {p}");
    }
    for r in &s.offsets {
        assert!(r.stable, "{r:?}");
    }
    let doc = std::fs::read_to_string(root().join("docs/validation.md")).unwrap();
    assert_eq!(
        current_table(&doc).unwrap(),
        table(&s).trim(),
        "docs/validation.md's θ-loop table is stale: run `cargo run --release -- coordination --readme docs/validation.md`"
    );
}

/// The criterion tells decay from growth on either side of the margin, for
/// every graph of the table (so a wrong criterion fails).
#[test]
fn the_criterion_separates_decay_from_growth() {
    for (name, g, k_c) in margin_cases() {
        let tau = delay_margin(k_c, g.lambda_max());
        let below = theta_loop(&g, k_c, BothDelayed, 0.9 * tau).simulate();
        let over = theta_loop(&g, k_c, BothDelayed, 1.1 * tau).simulate();
        assert!(growth_ratio(&below) < 0.5, "{name} {k_c}: decays below");
        assert!(growth_ratio(&over) > 2.0, "{name} {k_c}: grows above");
        assert!(*below.error.last().unwrap() < 1e-3 * below.error[0]);
    }
}
