//! The heatmap of a fleet sweep ([`super::fleet_sweep`]): a metric over two
//! axes (x and y), one panel per value of a third (if any), log10 colour in
//! viridis, and on each row the both-delayed delay margin
//! τ* = π / (2 k_c λ_max) marked where it falls on a delay axis.

use std::path::Path;

use anyhow::{Context as _, bail};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::fleet_sweep::{FleetRow, FleetSweep, metric};
use super::sweep::plot::{draw_colour_bar, viridis};

/// What to draw.
#[derive(Debug, Clone)]
pub struct HeatOptions {
    /// The axis along x (default: `coordination.links.delay`).
    pub x: String,
    /// The axis along y (default: `coordination.k_c`).
    pub y: String,
    /// The metric (default: `coordination_error_final`).
    pub metric: String,
}

impl Default for HeatOptions {
    fn default() -> Self {
        Self {
            x: "coordination.links.delay".into(),
            y: "coordination.k_c".into(),
            metric: "coordination_error_final".into(),
        }
    }
}

/// Distinct values of axis `a` over `rows`, in order.
fn levels(rows: &[FleetRow], a: usize) -> Vec<f64> {
    let mut v: Vec<f64> = rows.iter().map(|r| r.values[a]).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Write the heatmap of `rows` as SVG to `path` (atomically).
pub fn write_heatmap(
    path: &Path,
    sweep: &FleetSweep,
    rows: &[FleetRow],
    o: &HeatOptions,
) -> anyhow::Result<()> {
    let axis = |k: &str| {
        sweep.keys.iter().position(|x| x == k).with_context(|| {
            format!(
                "{}: the heatmap's axis `{k}` is not an axis of the sweep (axes: {})",
                sweep.source.display(),
                sweep.keys.join(", ")
            )
        })
    };
    let (xa, ya) = (axis(&o.x)?, axis(&o.y)?);
    if !super::fleet_sweep::METRICS.contains(&o.metric.as_str()) {
        bail!(
            "the heatmap's metric `{}` is not one of {}",
            o.metric,
            super::fleet_sweep::METRICS.join(", ")
        );
    }
    let panel = (0..sweep.keys.len()).find(|&a| a != xa && a != ya);
    let panels = panel.map_or(vec![f64::NAN], |p| levels(rows, p));
    let logs: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.outcome.as_ref().ok())
        .filter_map(|s| metric(s, &o.metric))
        .filter(|x| *x > 0.0 && x.is_finite())
        .map(f64::log10)
        .collect();
    let lo = logs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-6.0, 0.0)
    };
    crate::io::figure::ensure_font();
    let (w, h) = (380 * panels.len() as u32 + 120, 420);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        let e = draw_err;
        root.fill(&WHITE).map_err(e)?;
        let (plots, bar) = root.split_horizontally(w - 120);
        let cells = plots.split_evenly((1, panels.len()));
        for (area, pv) in cells.iter().zip(&panels) {
            let mine: Vec<&FleetRow> = rows
                .iter()
                .filter(|r| panel.is_none_or(|p| r.values[p] == *pv))
                .collect();
            let title = match panel {
                Some(p) => format!("{} = {pv}", sweep.keys[p]),
                None => o.metric.clone(),
            };
            draw_panel(area, &title, &mine, rows, (xa, ya), o, (lo, hi))?;
        }
        draw_colour_bar(&bar, lo, hi)?;
        bar.draw_text(
            &format!("log10 {}", o.metric),
            &("sans-serif", 12).into_text_style(&bar),
            (0, 20),
        )
        .map_err(e)?;
        root.present().map_err(e)?;
    }
    crate::io::atomic_file::write(path, svg)
}

/// One panel: a cell per (x, y), ✕ where the run failed or the metric is
/// null, and τ* marked on each row when x is the delay.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    mine: &[&FleetRow],
    all: &[FleetRow],
    (xa, ya): (usize, usize),
    o: &HeatOptions,
    (lo, hi): (f64, f64),
) -> anyhow::Result<()> {
    let e = draw_err;
    let (xs, ys) = (levels(all, xa), levels(all, ya));
    let (nx, ny) = (xs.len() as f64, ys.len() as f64);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5..nx - 0.5, -0.5..ny - 0.5)
        .map_err(e)?;
    let fx = |v: &f64| {
        xs.get(v.round() as usize)
            .map_or(String::new(), |x| format!("{x}"))
    };
    let fy = |v: &f64| {
        ys.get(v.round() as usize)
            .map_or(String::new(), |y| format!("{y}"))
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(xs.len())
        .y_labels(ys.len())
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(o.x.as_str())
        .y_desc(o.y.as_str())
        .draw()
        .map_err(e)?;
    let at = |v: f64, of: &[f64]| of.iter().position(|x| *x == v).unwrap_or(0) as f64;
    for r in mine {
        let (i, j) = (at(r.values[xa], &xs), at(r.values[ya], &ys));
        let value = r.outcome.as_ref().ok().and_then(|s| metric(s, &o.metric));
        let cell = [(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)];
        match value.filter(|x| x.is_finite()) {
            Some(x) => {
                let t = (x.max(1e-300).log10() - lo) / (hi - lo);
                chart
                    .draw_series([Rectangle::new(cell, viridis(t).filled())])
                    .map_err(e)?;
            }
            None => {
                chart
                    .draw_series([Rectangle::new(cell, WHITE.filled())])
                    .map_err(e)?;
                chart
                    .draw_series([Text::new("✕", (i - 0.1, j), ("sans-serif", 14))])
                    .map_err(e)?;
            }
        }
    }
    if o.x == "coordination.links.delay" && o.y == "coordination.k_c" {
        mark_margins(&mut chart, mine, ya, &xs, &ys)?;
    }
    Ok(())
}

/// A drawing error in words.
fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("cannot draw: {e:?}")
}

/// τ* of each row (k_c) marked in red across its row, at its place between
/// the delay levels `xs` (cells' index space, linear in between).
fn mark_margins<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    mine: &[&FleetRow],
    ya: usize,
    xs: &[f64],
    ys: &[f64],
) -> anyhow::Result<()> {
    let e = draw_err;
    // τ* in the cells' index space: linear between the delay levels.
    for (j, _) in ys.iter().enumerate() {
        let margin = mine
            .iter()
            .filter(|r| r.values[ya] == ys[j])
            .find_map(|r| r.outcome.as_ref().ok().and_then(|s| s.delay_margin_s));
        let Some(m) = margin else { continue };
        let k = xs.partition_point(|x| *x < m);
        if k == 0 || k >= xs.len() {
            continue;
        }
        let pos = (k - 1) as f64 + (m - xs[k - 1]) / (xs[k] - xs[k - 1]);
        let line = [(pos, j as f64 - 0.5), (pos, j as f64 + 0.5)];
        chart
            .draw_series([PathElement::new(line, RED.stroke_width(3))])
            .map_err(e)?;
    }
    Ok(())
}
