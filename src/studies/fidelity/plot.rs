//! The figure of the study: RMS position error against horizon, every
//! robot's held-out windows pooled, one line per predictor, and the Vicon
//! noise floor.

use anyhow::anyhow;
use plotters::prelude::*;

use super::report::{NOISE_FLOOR, label, training_label};
use super::{Predictor, Study, Training};

/// Width of the legend panel right of the plot [px].
const LEGEND_W: u32 = 330;

/// A row's colour and dash (nominal solid, own half short dashes, other robots long).
fn style(p: Predictor, t: Training) -> (RGBColor, u32) {
    let c = match p {
        Predictor::Twin => RGBColor(31, 119, 180),
        Predictor::Kinematic => RGBColor(255, 127, 14),
        Predictor::DeadReckoning => RGBColor(44, 160, 44),
    };
    let dash = match t {
        Training::Nominal => 0,
        Training::OwnFirstHalf => 4,
        Training::OtherRobots => 10,
    };
    (c, dash)
}

/// The figure as SVG text.
pub fn svg(study: &Study, title: &str) -> anyhow::Result<String> {
    crate::io::figure::ensure_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (960 + LEGEND_W, 600)).into_drawing_area();
        draw(&root, study, title)?;
        root.present()
            .map_err(|e| anyhow!("cannot draw the figure: {e}"))?;
    }
    Ok(out)
}

type Lines = Vec<(String, RGBColor, u32, Vec<(f64, f64)>)>;

/// The lines of the figure: (label, colour, dash, points in s and mm).
fn lines(study: &Study) -> Lines {
    let mut out: Lines = study
        .pooled
        .iter()
        .map(|r| {
            let (c, d) = style(r.predictor, r.training);
            let pts = r
                .scores
                .iter()
                .filter_map(|s| Some((s.horizon_s, s.rms_position_m? * 1e3)))
                .collect();
            let name = format!(
                "{} ({})",
                label(r.predictor, r.training),
                training_label(r.training)
            );
            (name, c, d, pts)
        })
        .collect();
    if let Some(f) = study.pooled_noise_floor_m {
        let pts = study.horizons_s.iter().map(|&h| (h, f * 1e3)).collect();
        out.push((NOISE_FLOOR.into(), RGBColor(120, 120, 120), 2, pts));
    }
    out
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    study: &Study,
    title: &str,
) -> anyhow::Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow!("cannot draw the figure: {e}");
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (w, _) = root.dim_in_pixel();
    let (plot, legend) = root.split_horizontally(w - LEGEND_W);
    let lines = lines(study);
    let x1 = study.horizons_s.iter().copied().fold(1.0, f64::max) * 1.05;
    let y1 = lines
        .iter()
        .flat_map(|l| l.3.iter().map(|p| p.1))
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x1, 0.0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("horizon [s]")
        .y_desc("RMS position error [mm]")
        .label_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(&e))?;
    let font = ("sans-serif", 14).into_font();
    for (i, (name, c, dash, pts)) in lines.iter().enumerate() {
        let st = c.stroke_width(2);
        if *dash == 0 {
            chart
                .draw_series(LineSeries::new(pts.clone(), st))
                .map_err(|e| err(&e))?;
        } else {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), *dash, *dash / 2 + 2, st))
                .map_err(|e| err(&e))?;
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| err(&e))?;
        let y = 50 + 22 * i as i32;
        legend
            .draw(&PathElement::new(vec![(6, y), (36, y)], st))
            .map_err(|e| err(&e))?;
        legend
            .draw(&Text::new(name.as_str(), (44, y - 7), font.clone()))
            .map_err(|e| err(&e))?;
    }
    Ok(())
}
