//! Figures as SVG text, drawn with `plotters`.
//!
//! plotters' text layout (the `ab_glyph` feature) needs a font it is given:
//! the crate embeds DejaVu Sans (`assets/fonts`, Bitstream Vera licence) and
//! registers it as `sans-serif` on first use, so a figure looks the same on
//! every machine.

use std::sync::Once;

use anyhow::anyhow;
use plotters::prelude::*;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Register the embedded font as `sans-serif` (once per process).
pub fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            // The bytes are a valid TrueType font (a test reads them); never reached.
            eprintln!("warning: the embedded font could not be registered");
        }
    });
}

/// One robot's trace in the plane.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub label: String,
    pub color: [u8; 3],
    /// (x, y) \[m\].
    pub points: Vec<(f64, f64)>,
}

/// Width of the legend panel right of the plot [px].
const LEGEND_W: u32 = 250;

/// The view and the pixel size of a paths figure.
struct View {
    x: (f64, f64),
    y: (f64, f64),
    size: (u32, u32),
}

fn view(path: &[(f64, f64)], start: (f64, f64)) -> View {
    let (x0, x1, y0, y1) = path.iter().chain([&start]).fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    let margin = 0.12 * (x1 - x0).max(y1 - y0).max(0.1);
    let (x, y) = ((x0 - margin, x1 + margin), (y0 - margin, y1 + margin));
    // Equal scales: the plotting area gets the data's aspect ratio.
    let plot_w = 560.0;
    let plot_h = (plot_w * (y.1 - y.0) / (x.1 - x.0)).clamp(200.0, 900.0);
    View {
        x,
        y,
        size: ((plot_w + 80.0) as u32 + LEGEND_W, (plot_h + 80.0) as u32),
    }
}

/// Every trajectory over the path, to scale (equal axes), from a common start,
/// as SVG text. The view is the path's bounding box (and the start) with a
/// margin; trajectories that leave it are clipped and their label says so ("leaves view").
pub fn paths_over_path(
    title: &str,
    path: &[(f64, f64)],
    runs: &[Trajectory],
    start: (f64, f64),
) -> anyhow::Result<String> {
    let v = view(path, start);
    let mut svg = String::new();
    draw_paths(
        SVGBackend::with_string(&mut svg, v.size).into_drawing_area(),
        &v,
        title,
        path,
        runs,
        start,
    )?;
    Ok(svg)
}

/// The same figure as a PNG image.
pub fn paths_over_path_png(
    title: &str,
    path: &[(f64, f64)],
    runs: &[Trajectory],
    start: (f64, f64),
) -> anyhow::Result<Vec<u8>> {
    let v = view(path, start);
    let (w, h) = v.size;
    let mut rgb = vec![0u8; 3 * (w * h) as usize];
    draw_paths(
        BitMapBackend::with_buffer(&mut rgb, v.size).into_drawing_area(),
        &v,
        title,
        path,
        runs,
        start,
    )?;
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header()?;
    writer.write_image_data(&rgb)?;
    writer.finish()?;
    Ok(out)
}

fn draw_paths<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    v: &View,
    title: &str,
    path: &[(f64, f64)],
    runs: &[Trajectory],
    start: (f64, f64),
) -> anyhow::Result<()> {
    ensure_font();
    let inside = |&(x, y): &(f64, f64)| x >= v.x.0 && x <= v.x.1 && y >= v.y.0 && y <= v.y.1;
    let err = |e: &dyn std::fmt::Display| anyhow!("cannot draw the figure {title}: {e}");
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (w, _) = root.dim_in_pixel();
    let (plot, legend) = root.split_horizontally(w - LEGEND_W);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 22))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(v.x.0..v.x.1, v.y.0..v.y.1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(&e))?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new(path.iter().copied(), grey.stroke_width(4)))
        .map_err(|e| err(&e))?;
    let mut entries = vec![("path".to_string(), grey, 4)];
    for r in runs {
        let c = RGBColor(r.color[0], r.color[1], r.color[2]);
        let step = (r.points.len() / 2000).max(1);
        let pts: Vec<(f64, f64)> = r.points.iter().step_by(step).copied().collect();
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(|e| err(&e))?;
        let label = if r.points.iter().all(inside) {
            r.label.clone()
        } else {
            format!("{} (leaves view)", r.label)
        };
        entries.push((label, c, 2));
    }
    chart
        .draw_series(std::iter::once(Circle::new(start, 4, BLACK.filled())))
        .map_err(|e| err(&e))?;
    // The legend, in its own panel so that it hides no part of the figure.
    let font = ("sans-serif", 15).into_font();
    for (i, (label, c, width)) in entries.iter().enumerate() {
        let y = 60 + 24 * i as i32;
        legend
            .draw(&PathElement::new(
                vec![(6, y), (30, y)],
                c.stroke_width(*width),
            ))
            .map_err(|e| err(&e))?;
        legend
            .draw(&Text::new(label.as_str(), (38, y - 8), font.clone()))
            .map_err(|e| err(&e))?;
    }
    let y = 60 + 24 * entries.len() as i32;
    legend
        .draw(&Circle::new((18, y), 4, BLACK.filled()))
        .map_err(|e| err(&e))?;
    legend
        .draw(&Text::new("start", (38, y - 8), font))
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_has_its_title_labels_and_one_line_per_run() {
        let path: Vec<(f64, f64)> = (0..=100)
            .map(|i| {
                let t = i as f64 / 100.0 * std::f64::consts::TAU;
                (t.cos(), t.sin())
            })
            .collect();
        let runs = vec![
            Trajectory {
                label: "a".into(),
                color: [255, 0, 0],
                points: vec![(0.0, 0.0), (0.5, 0.5)],
            },
            Trajectory {
                label: "b".into(),
                color: [0, 0, 255],
                points: vec![(0.0, 0.0), (9.0, 0.0)],
            },
        ];
        let svg = paths_over_path("circle", &path, &runs, (0.0, 0.0)).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..60]);
        for needle in [
            "circle",
            "x [m]",
            "y [m]",
            "\na\n",
            "b (leaves view)",
            "start",
        ] {
            assert!(svg.contains(needle), "missing {needle}");
        }
        // The path and the two runs are polylines.
        assert!(svg.matches("<polyline").count() >= 3);
        let png = paths_over_path_png("circle", &path, &runs, (0.0, 0.0)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
