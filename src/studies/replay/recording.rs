//! The overlay recording of a replay: the measured poses, the twin and the
//! kinematic plant in one 2D view, and their errors over time.
//!
//! | entity | content |
//! |---|---|
//! | `world/{measured,twin,kinematic}/trail` | the whole track (static) |
//! | `world/{measured,twin,kinematic}/pose` | the position and a heading arrow over time |
//! | `plots/position_error/{twin,kinematic}` | \|P_log − P_plant\| \[m\] |
//! | `plots/heading_error/{twin,kinematic}` | ψ_log − ψ_plant \[rad\] |

use crate::io::rrd::sdk as rerun;
use std::path::Path;

use rerun::archetypes::{Arrows2D, LineStrips2D, Points2D, Scalars, SeriesLines};
use rerun::blueprint::{Blueprint, Horizontal, Spatial2DView, TimePanel, TimeSeriesView, Vertical};
use rerun::{Color, RecordingStream, TimeColumn};

use super::Track;
use crate::io::rrd::{RecordMeta, SIM_TIME, STEP, log_scene};

const PLANTS: [(&str, [u8; 3]); 3] = [
    ("measured", [44, 160, 44]),
    ("twin", [31, 119, 180]),
    ("kinematic", [255, 127, 14]),
];

fn blueprint(title: &str) -> Blueprint {
    let plot = |name: &str, e: &str| {
        TimeSeriesView::new(name)
            .with_origin("/")
            .with_contents([format!("+ /plots/{e}/**")])
    };
    Blueprint::new(
        Horizontal::new([
            Spatial2DView::new(title)
                .with_origin("/")
                .with_contents(["+ /world/**"])
                .into(),
            Vertical::new([
                plot("Position error |P_log − P_plant| [m]", "position_error").into(),
                plot("Heading error ψ_log − ψ_plant [rad]", "heading_error").into(),
            ])
            .into(),
        ])
        .with_column_shares([0.55, 0.45]),
    )
    .with_time_panel(TimePanel::new().with_timeline(SIM_TIME))
}

/// Write the overlay of `track` to `path` (an `.rrd`); `meta` gives the arena and the footprint.
pub fn write(path: &Path, meta: &RecordMeta, track: &Track) -> anyhow::Result<()> {
    stage(path, meta, track)?.commit()
}

/// [`write()`] up to the rename (see [`crate::io::atomic_file::Staged`]).
pub fn stage(
    path: &Path,
    meta: &RecordMeta,
    track: &Track,
) -> anyhow::Result<crate::io::atomic_file::Staged> {
    let name = format!("{}-replay", meta.scenario_name);
    crate::io::rrd::stage_file(path, &name, blueprint(&name), |rec| {
        write_rows(rec, meta, track)
    })
}

fn write_rows(rec: &RecordingStream, meta: &RecordMeta, track: &Track) -> anyhow::Result<()> {
    log_scene(rec, meta)?;
    let t0 = track.t.first().copied().unwrap_or(0.0);
    let t_ns: Vec<i64> = track
        .t
        .iter()
        .map(|t| ((t - t0) * 1e9).round() as i64)
        .collect();
    let times = || {
        [
            TimeColumn::new_duration_nanos(SIM_TIME, t_ns.clone()),
            TimeColumn::new_sequence(STEP, (0..t_ns.len() as i64).collect::<Vec<_>>()),
        ]
    };
    let arrow = 0.5 * meta.geometry.length;
    for (plant, color) in PLANTS {
        let poses = match plant {
            "measured" => &track.measured,
            "twin" => &track.twin,
            _ => &track.kinematic,
        };
        let color = Color::from_rgb(color[0], color[1], color[2]);
        let strip: Vec<[f32; 2]> = poses.iter().map(|p| [p.x as f32, p.y as f32]).collect();
        rec.log_static(
            format!("world/{plant}/trail"),
            &LineStrips2D::new([strip.clone()])
                .with_colors([color])
                .with_radii([0.003]),
        )?;
        rec.log_static(
            format!("world/{plant}/pose"),
            &Points2D::update_fields()
                .with_colors([color])
                .with_radii([0.012]),
        )?;
        rec.send_columns(
            format!("world/{plant}/pose"),
            times(),
            Points2D::update_fields()
                .with_positions(strip.clone())
                .columns_of_unit_batches()?,
        )?;
        let vectors: Vec<[f32; 2]> = poses
            .iter()
            .map(|p| [(arrow * p.psi.cos()) as f32, (arrow * p.psi.sin()) as f32])
            .collect();
        rec.log_static(
            format!("world/{plant}/heading"),
            &Arrows2D::update_fields().with_colors([color]),
        )?;
        rec.send_columns(
            format!("world/{plant}/heading"),
            times(),
            Arrows2D::update_fields()
                .with_origins(strip)
                .with_vectors(vectors)
                .columns_of_unit_batches()?,
        )?;
        if plant == "measured" {
            continue;
        }
        let (pos, head) = track.errors(poses);
        for (plot, values) in [("position_error", pos), ("heading_error", head)] {
            let entity = format!("plots/{plot}/{plant}");
            rec.log_static(
                entity.as_str(),
                &SeriesLines::new()
                    .with_names([plant])
                    .with_colors([color])
                    .with_widths([1.5]),
            )?;
            rec.send_columns(
                entity.as_str(),
                times(),
                Scalars::new(values).columns_of_unit_batches()?,
            )?;
        }
    }
    Ok(())
}
