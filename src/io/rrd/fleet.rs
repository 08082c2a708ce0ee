//! The recording of a fleet run (`run FLEET`), written once the run is over
//! from the robots' traces, under a temporary name renamed into place
//! ([`super::stage_file`]).
//!
//! | entity | content |
//! |---|---|
//! | `world`, `world/arena` | as in a one-robot recording |
//! | `world/<robot>/path` | the robot's own path (static) |
//! | `world/<robot>/{robot,reference,trail}` | its pose, its reference point Y_r(θ), its trail |
//! | `plots/<robot>/…` | its signals, as in a one-robot recording, in its colour |
//! | `plots/coordination/eta/<robot>` | η_i = θ_i / ℓ_i at every common update |
//! | `plots/coordination/error` | e(t) = max_ij \|η_i − η_j\| at every common update |
//! | `log` | every robot's events, prefixed with its name |
//!
//! `<robot>` is the robot's name with every character other than a letter,
//! a digit, `_` or `-` replaced by `_` (and `_<i>` appended should two names
//! then coincide): [`entity_names`].

use super::sdk as rerun;
use rerun::archetypes::{Scalars, SeriesLines};
use rerun::{Color, RecordingStream, TimeColumn};

use super::writer::{PlantStyle, SIM_TIME, STEP};
use crate::io::atomic_file::Staged;
use crate::sim::PlantKind;
use crate::sim::fleet::Fleet;
use crate::sim::fleet::metrics::coordination_error;
use crate::sim::trace::{Sample, Trace};

/// The robots' colours, in fleet order (matplotlib's tab10, repeated).
pub const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// Each robot's entity name (see the module documentation).
pub fn entity_names(fleet: &Fleet) -> Vec<String> {
    let clean = |s: &str| -> String {
        s.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    };
    let base: Vec<String> = fleet.robots.iter().map(|r| clean(&r.name)).collect();
    base.iter()
        .enumerate()
        .map(|(i, b)| {
            if base.iter().filter(|o| *o == b).count() > 1 {
                format!("{b}_{i}")
            } else {
                b.clone()
            }
        })
        .collect()
}

/// Write the recording of `fleet`'s run on `kind` (one trace per robot) to
/// `path`, poses at `pose_rate_hz`.
pub fn write_fleet(
    path: &std::path::Path,
    fleet: &Fleet,
    kind: PlantKind,
    traces: &[Trace],
    pose_rate_hz: f64,
) -> anyhow::Result<()> {
    stage_fleet(path, fleet, kind, traces, pose_rate_hz)?.commit()
}

/// [`write_fleet`] up to the rename (see [`Staged`]).
pub fn stage_fleet(
    path: &std::path::Path,
    fleet: &Fleet,
    kind: PlantKind,
    traces: &[Trace],
    pose_rate_hz: f64,
) -> anyhow::Result<Staged> {
    anyhow::ensure!(
        traces.len() == fleet.len(),
        "a fleet recording needs one trace per robot"
    );
    if !(pose_rate_hz.is_finite() && pose_rate_hz > 0.0) {
        anyhow::bail!("the pose rate must be a positive number of Hz, got {pose_rate_hz}");
    }
    let name = format!("{}-{}", fleet.name, kind.name());
    let ents = entity_names(fleet);
    let refs: Vec<&str> = ents.iter().map(String::as_str).collect();
    let wheels = traces
        .iter()
        .any(|t| t.samples.iter().any(|s| s.wheels.is_some()));
    let blueprint = super::blueprint::fleet(&name, &refs, wheels);
    super::stage_file(path, &name, blueprint, |rec| {
        super::log_y_up(rec)?;
        super::log_arena(rec, &fleet.robots[0].scenario.env.arena)?;
        for (i, (r, tr)) in fleet.robots.iter().zip(traces).enumerate() {
            let mut meta = super::scenario_meta(&r.scenario, kind);
            meta.pose_rate_hz = pose_rate_hz;
            let e = &ents[i];
            super::log_path(rec, &format!("world/{e}/path"), &meta.path_points)?;
            let color = PALETTE[i % PALETTE.len()];
            let style = PlantStyle {
                world: format!("world/{e}"),
                plots: format!("plots/{e}"),
                name_suffix: format!(" ({})", r.name),
                robot_color: color,
                lighten: false,
                series_color: Some(color),
                measurements: false,
                controller: true,
            };
            super::write_plant(rec, &meta, style, &tr.samples)?;
            let eta: Vec<f64> = tr
                .samples
                .iter()
                .map(|s| s.control.theta / r.theta_scale)
                .collect();
            let label = format!("η {}", r.name);
            series(
                rec,
                &format!("plots/coordination/eta/{e}"),
                &label,
                color,
                &tr.samples,
                eta,
            )?;
        }
        let err = coordination_error(fleet, traces);
        let rows = &traces[0].samples[..err.len()];
        let values = err.into_iter().map(|(_, x)| x).collect();
        series(
            rec,
            "plots/coordination/error",
            "e = max_ij |η_i − η_j|",
            [0, 0, 0],
            rows,
            values,
        )?;
        log_events(rec, fleet, traces)
    })
}

/// A scalar series at `entity`, one row per sample of `rows`.
fn series(
    rec: &RecordingStream,
    entity: &str,
    label: &str,
    color: [u8; 3],
    rows: &[Sample],
    values: Vec<f64>,
) -> anyhow::Result<()> {
    rec.log_static(
        entity,
        &SeriesLines::new()
            .with_names([label])
            .with_colors([Color::from_rgb(color[0], color[1], color[2])])
            .with_widths([1.5]),
    )?;
    if values.is_empty() {
        return Ok(());
    }
    rec.send_columns(
        entity,
        [
            TimeColumn::new_duration_nanos(SIM_TIME, rows.iter().map(|s| s.t_ns)),
            TimeColumn::new_sequence(STEP, rows.iter().map(|s| s.step as i64)),
        ],
        Scalars::new(values).columns_of_unit_batches()?,
    )?;
    Ok(())
}

/// Every robot's events at `log`, "<robot>: [kind] detail", in time order.
fn log_events(rec: &RecordingStream, fleet: &Fleet, traces: &[Trace]) -> anyhow::Result<()> {
    let mut events = Vec::new();
    for (r, tr) in fleet.robots.iter().zip(traces) {
        for e in &tr.events {
            let k = tr.samples.partition_point(|s| s.t_ns <= e.t_ns);
            let step = k.checked_sub(1).map_or(0, |k| tr.samples[k].step as i64);
            let kind = serde_json::to_value(e.kind())
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default();
            let level = match e.kind() {
                crate::sim::trace::EventKind::Warning => rerun::TextLogLevel::WARN,
                _ => rerun::TextLogLevel::INFO,
            };
            events.push((
                e.t_ns,
                step,
                format!("{}: [{kind}] {}", r.name, e.detail),
                level,
            ));
        }
    }
    events.sort_by_key(|e| e.0);
    if !events.is_empty() {
        super::send_events(rec, events)?;
    }
    Ok(())
}
