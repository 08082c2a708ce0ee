//! Is the MRCLAM Creates' remaining prediction error a command delay?
//!
//! Dead reckoning with fitted scales, as `fidelity mrclam` runs it (leave one
//! robot out: scales fitted on the first 60 s of the other robots' first
//! halves, scored on the held-out robot's second half), with every command
//! acting `d` seconds after its stamp, for d from 0 to 0.5 s. The delay that
//! minimises the held-out error is the latency the data implies.
//!
//! ```sh
//! cargo run --release --example mrclam_command_delay -- MRCLAM_Dataset6
//! ```

use std::path::{Path, PathBuf};

use anyhow::Result;
use garcia_twin::io::run_log::Log;
use garcia_twin::io::run_log::mrclam::{self, Window};
use garcia_twin::model::commands::CommandConversion;
use garcia_twin::studies::fidelity::dead_reckoning::{self, Scales};
use garcia_twin::studies::replay::{Prepared, windows};

const FIT_SECONDS: f64 = 60.0;
const SEGMENT: f64 = 3.0;
const HORIZONS: [f64; 3] = [1.0, 5.0, 10.0];
/// The Create's nominal wheel base [m] (half of it weighs the heading residual).
const WHEEL_BASE: f64 = 0.258;

/// A robot's fit data and held-out half, its commands acting `delay` late.
fn halves(log: &Log, delay: f64) -> (Log, Log) {
    let mut l = log.clone();
    if let Some(tw) = &mut l.twist {
        tw.iter_mut().for_each(|c| c.t += delay);
    }
    let (t0, t1) = (l.start(), l.end());
    let mid = 0.5 * (t0 + t1);
    (l.window(t0, (t0 + FIT_SECONDS).min(mid)), l.window(mid, t1))
}

/// Sum of squared position errors and windows of dead reckoning at `h` on `test`.
fn score(test: &Prepared<'_>, s: Scales, h: f64) -> (f64, usize) {
    let mut sum = 0.0;
    let w = windows(test, h);
    for &(t0, i) in &w {
        let p = dead_reckoning::predict(test, t0, &[test.times[i]], s)[0];
        let m = test.log.poses[i].value;
        sum += (m.x - p.x).powi(2) + (m.y - p.y).powi(2);
    }
    (sum, w.len())
}

/// Pooled held-out RMS errors at [`HORIZONS`] [m] and the mean fitted scales, for `delay`.
fn study(logs: &[Log], delay: f64) -> Result<([f64; 3], Scales)> {
    let conv = CommandConversion {
        wheel_radius: 0.036,
        wheel_separation: WHEEL_BASE,
    };
    let cut: Vec<(Log, Log)> = logs.iter().map(|l| halves(l, delay)).collect();
    let (mut sums, mut n) = ([0.0; 3], [0usize; 3]);
    let mut mean = Scales {
        speed: 0.0,
        turn: 0.0,
    };
    for k in 0..cut.len() {
        let train: Vec<Prepared<'_>> = (0..cut.len())
            .filter(|&j| j != k)
            .map(|j| Prepared::new(&cut[j].0, conv))
            .collect();
        let s = dead_reckoning::fit_scales(&train, SEGMENT, 0.5 * WHEEL_BASE)?;
        mean.speed += s.speed / cut.len() as f64;
        mean.turn += s.turn / cut.len() as f64;
        let test = Prepared::new(&cut[k].1, conv);
        for (j, &h) in HORIZONS.iter().enumerate() {
            let (e, m) = score(&test, s, h);
            sums[j] += e;
            n[j] += m;
        }
    }
    Ok((
        std::array::from_fn(|j| (sums[j] / n[j] as f64).sqrt()),
        mean,
    ))
}

fn main() -> Result<()> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new("MRCLAM_Dataset6").to_path_buf());
    let logs = (1..=5)
        .map(|r| Ok(mrclam::import(&dir, r, Window::default())?.log))
        .collect::<Result<Vec<_>>>()?;
    println!(
        "| command delay [s] | 1 s [mm] | 5 s [mm] | 10 s [mm] | mean speed scale | mean turn scale |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for i in 0..=25 {
        let d = 0.02 * i as f64;
        let (e, s) = study(&logs, d)?;
        println!(
            "| {d:.2} | {:.1} | {:.1} | {:.1} | {:.4} | {:.4} |",
            e[0] * 1e3,
            e[1] * 1e3,
            e[2] * 1e3,
            s.speed,
            s.turn
        );
    }
    Ok(())
}
