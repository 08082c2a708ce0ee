//! Dead reckoning from the commands alone, with a speed scale and a
//! turn-rate scale: the baseline a twin has to beat.
//!
//! The pose is the unicycle's exact arc (radius v/ω) under each command
//! held until the next, with v × `speed` and ω × `turn`; no firmware, no
//! latency, no dynamics. The two scales are fitted by Gauss–Newton on the same
//! residuals as [`crate::studies::calibrate`]'s (x and y errors and the heading
//! error weighted by half the wheel separation, at every pose of windows of
//! the calibration's segment length, each started from the log's anchor fit).

use anyhow::{Result, bail};
use nalgebra::{Matrix2, Vector2};

use crate::model::commands::Timed;
use crate::model::geometry::{Pose, wrap_angle};
use crate::sim::plant::PlantCommand;
use crate::sim::plant::kinematic::unicycle_exact;
use crate::studies::replay::{Prepared, anchor, windows};

/// Most Gauss–Newton iterations of a scale fit (it converges in 3–5: the
/// residuals are linear in the speed scale and nearly so in the turn scale).
pub const MAX_ITERATIONS: usize = 50;

/// The speed and turn-rate scales of dead reckoning.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scales {
    /// Real forward speed over commanded.
    pub speed: f64,
    /// Real yaw rate over commanded.
    pub turn: f64,
}

impl Scales {
    /// The commands as given: both scales 1.
    pub const UNIT: Self = Self {
        speed: 1.0,
        turn: 1.0,
    };
}

/// Dead-reckoned poses at the times `query` (increasing, after `t0`) from
/// `start` at `t0`: each command held until the next (none before the first:
/// standing still), scaled by `s`.
pub fn dead_reckon(
    commands: &[Timed<PlantCommand>],
    start: Pose,
    t0: f64,
    query: &[f64],
    s: Scales,
) -> Vec<Pose> {
    let mut next = commands.partition_point(|c| c.t <= t0);
    let held = |i: usize| match i.checked_sub(1) {
        Some(k) => (
            commands[k].value.v * s.speed,
            commands[k].value.omega * s.turn,
        ),
        None => (0.0, 0.0),
    };
    let (mut pose, mut t, mut vw) = (start, t0, held(next));
    let mut out = Vec::with_capacity(query.len());
    for &q in query {
        // Bounded: `next` only grows, up to the number of commands.
        while next < commands.len() && commands[next].t < q {
            pose = unicycle_exact(pose, vw.0, vw.1, commands[next].t - t);
            t = commands[next].t;
            next += 1;
            vw = held(next);
        }
        pose = unicycle_exact(pose, vw.0, vw.1, q - t);
        t = q;
        out.push(pose);
    }
    out
}

/// Dead reckoning of one window of a log from the anchor fit at `t0` (the
/// pose every plant's restart is laid onto) to the log times `query`.
pub fn predict(prepared: &Prepared<'_>, t0: f64, query: &[f64], s: Scales) -> Vec<Pose> {
    let (start, _, _) = anchor(prepared.log, t0);
    dead_reckon(&prepared.commands, start, t0, query, s)
}

/// The windows of a scale fit: `horizon` long, end to end over each log, with
/// the log times and measured poses of every pose in them.
struct Window<'a> {
    prepared: &'a Prepared<'a>,
    t0: f64,
    query: Vec<f64>,
    measured: Vec<Pose>,
}

fn fit_windows<'a>(logs: &'a [Prepared<'a>], horizon: f64) -> Vec<Window<'a>> {
    let mut out = Vec::new();
    for p in logs {
        for (t0, end) in windows(p, horizon) {
            let first = p.index_at(t0) + 1;
            if first > end {
                continue;
            }
            out.push(Window {
                prepared: p,
                t0,
                query: p.times[first..=end].to_vec(),
                measured: p.log.poses[first..=end].iter().map(|s| s.value).collect(),
            });
        }
    }
    out
}

/// Residuals of every window under scales `s`: x, y and `heading_weight` × ψ errors.
fn residuals(ws: &[Window<'_>], s: Scales, heading_weight: f64) -> Vec<f64> {
    let mut r = Vec::new();
    for w in ws {
        for (m, p) in w
            .measured
            .iter()
            .zip(predict(w.prepared, w.t0, &w.query, s))
        {
            r.extend([
                m.x - p.x,
                m.y - p.y,
                heading_weight * wrap_angle(m.psi - p.psi),
            ]);
        }
    }
    r
}

/// The scales that make dead reckoning fit `logs` best in the least-squares
/// sense (windows of `horizon` seconds; the heading residual weighted by
/// `heading_weight` metres per radian): Gauss–Newton from 1 and 1 with a
/// central-difference Jacobian.
pub fn fit_scales(logs: &[Prepared<'_>], horizon: f64, heading_weight: f64) -> Result<Scales> {
    let ws = fit_windows(logs, horizon);
    if ws.is_empty() {
        bail!("no window of {horizon} s in the logs to fit dead reckoning's scales on");
    }
    let mut x = Vector2::new(1.0, 1.0);
    let at = |x: &Vector2<f64>| Scales {
        speed: x[0],
        turn: x[1],
    };
    const H: f64 = 1e-6;
    for _ in 0..MAX_ITERATIONS {
        let r0 = residuals(&ws, at(&x), heading_weight);
        let cols: Vec<Vec<f64>> = (0..2)
            .map(|j| {
                let (mut a, mut b) = (x, x);
                a[j] += H;
                b[j] -= H;
                let (ra, rb) = (
                    residuals(&ws, at(&a), heading_weight),
                    residuals(&ws, at(&b), heading_weight),
                );
                // The residuals are measured − predicted: their Jacobian is −J of the model.
                ra.iter()
                    .zip(&rb)
                    .map(|(p, m)| (p - m) / (2.0 * H))
                    .collect()
            })
            .collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let jtj = Matrix2::new(
            dot(&cols[0], &cols[0]),
            dot(&cols[0], &cols[1]),
            dot(&cols[1], &cols[0]),
            dot(&cols[1], &cols[1]),
        );
        let jtr = Vector2::new(dot(&cols[0], &r0), dot(&cols[1], &r0));
        let Some(step) = jtj.lu().solve(&jtr) else {
            bail!("dead reckoning's scales are not determined by the logs (no motion?)");
        };
        x -= step;
        if !(x[0].is_finite() && x[1].is_finite()) {
            bail!("dead reckoning's scale fit diverged");
        }
        if step.amax() < 1e-12 {
            break;
        }
    }
    Ok(at(&x))
}
