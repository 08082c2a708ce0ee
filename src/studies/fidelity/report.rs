//! The study's report: every robot's windows pooled, the verdict against
//! the target, and the Markdown tables of docs/validation.md.

use std::path::Path;

use super::{
    Options, Predictor, RobotResult, Row, Score, Study, TARGET_RATIO, Training, TurnBin,
    VERDICT_HORIZON,
};
use crate::io::run_log::show;

/// Marker lines around the generated table in `docs/validation.md`.
pub const TABLE_BEGIN: &str =
    "<!-- fidelity-table:begin (generated: garcia_twin::studies::fidelity::report::markdown) -->";
/// See [`TABLE_BEGIN`].
pub const TABLE_END: &str = "<!-- fidelity-table:end -->";

/// Whether the calibrated twin meets the target on the held-out robots.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Verdict {
    pub horizon_s: f64,
    /// Pooled RMS position errors at the horizon \[m\].
    pub nominal_twin_m: f64,
    /// The twin calibrated on the other robots.
    pub calibrated_twin_m: f64,
    /// Dead reckoning with scales fitted on the other robots.
    pub dead_reckoning_m: f64,
    pub ratio_to_nominal: f64,
    pub ratio_to_dead_reckoning: f64,
    pub target_ratio: f64,
    /// Ratio ≤ target and no worse than dead reckoning.
    pub met: bool,
    /// Each held-out robot's calibrated-over-nominal ratio.
    pub per_robot: Vec<(u32, f64)>,
}

/// √(Σ n·rms² / Σ n) over `parts` of (windows, rms).
fn pool_rms(parts: impl Iterator<Item = (usize, Option<f64>)>) -> Option<f64> {
    let (s, n) = parts.fold((0.0, 0usize), |(s, n), (k, r)| match r {
        Some(r) => (s + k as f64 * r * r, n + k),
        None => (s, n),
    });
    (n > 0).then(|| (s / n as f64).sqrt())
}

fn pool_scores(scores: &[&Score]) -> Score {
    let f = |g: fn(&Score) -> Option<f64>| pool_rms(scores.iter().map(|s| (s.windows, g(s))));
    let bins = scores[0].by_turn_rate.len();
    Score {
        horizon_s: scores[0].horizon_s,
        windows: scores.iter().map(|s| s.windows).sum(),
        rms_position_m: f(|s| s.rms_position_m),
        rms_heading_rad: f(|s| s.rms_heading_rad),
        rms_along_m: f(|s| s.rms_along_m),
        rms_across_m: f(|s| s.rms_across_m),
        by_turn_rate: (0..bins)
            .map(|b| {
                let of = |s: &&Score| s.by_turn_rate[b].clone();
                TurnBin {
                    below_rad_s: of(&scores[0]).below_rad_s,
                    windows: scores.iter().map(|s| of(s).windows).sum(),
                    rms_position_m: pool_rms(
                        scores.iter().map(|s| (of(s).windows, of(s).rms_position_m)),
                    ),
                }
            })
            .collect(),
    }
}

/// Every robot's rows pooled, row by row (all robots have the same rows).
fn pool(robots: &[RobotResult]) -> Vec<Row> {
    let Some(first) = robots.first() else {
        return Vec::new();
    };
    (0..first.rows.len())
        .map(|i| Row {
            predictor: first.rows[i].predictor,
            training: first.rows[i].training,
            scores: (0..first.rows[i].scores.len())
                .map(|h| {
                    pool_scores(
                        &robots
                            .iter()
                            .map(|r| &r.rows[i].scores[h])
                            .collect::<Vec<_>>(),
                    )
                })
                .collect(),
        })
        .collect()
}

/// The score of `predictor` trained on `training` at the horizon `h` in `rows`.
pub fn find(rows: &[Row], predictor: Predictor, training: Training, h: f64) -> Option<&Score> {
    rows.iter()
        .find(|r| r.predictor == predictor && r.training == training)?
        .scores
        .iter()
        .find(|s| s.horizon_s == h)
}

/// The horizon studied nearest to [`VERDICT_HORIZON`].
fn verdict_horizon(horizons: &[f64]) -> Option<f64> {
    horizons.iter().copied().min_by(|a, b| {
        (a - VERDICT_HORIZON)
            .abs()
            .total_cmp(&(b - VERDICT_HORIZON).abs())
    })
}

fn verdict(pooled: &[Row], robots: &[RobotResult], horizons: &[f64]) -> Option<Verdict> {
    let h = verdict_horizon(horizons)?;
    let at = |rows: &[Row], p, t| find(rows, p, t, h).and_then(|s| s.rms_position_m);
    let nominal = at(pooled, Predictor::Twin, Training::Nominal)?;
    let calibrated = at(pooled, Predictor::Twin, Training::OtherRobots)?;
    let dr = at(pooled, Predictor::DeadReckoning, Training::OtherRobots)?;
    let per_robot = robots
        .iter()
        .filter_map(|r| {
            let n = at(&r.rows, Predictor::Twin, Training::Nominal)?;
            Some((
                r.robot,
                at(&r.rows, Predictor::Twin, Training::OtherRobots)? / n,
            ))
        })
        .collect();
    let (rn, rd) = (calibrated / nominal, calibrated / dr);
    Some(Verdict {
        horizon_s: h,
        nominal_twin_m: nominal,
        calibrated_twin_m: calibrated,
        dead_reckoning_m: dr,
        ratio_to_nominal: rn,
        ratio_to_dead_reckoning: rd,
        target_ratio: TARGET_RATIO,
        met: rn <= TARGET_RATIO && rd <= 1.0,
        per_robot,
    })
}

/// The study from its robots' results.
pub fn assemble(dir: &Path, o: &Options, robots: Vec<RobotResult>, wall_time_s: f64) -> Study {
    let pooled = pool(&robots);
    let floors: Vec<f64> = robots.iter().filter_map(|r| r.noise_floor_m).collect();
    let pooled_noise_floor_m = (!floors.is_empty())
        .then(|| (floors.iter().map(|f| f * f).sum::<f64>() / floors.len() as f64).sqrt());
    Study {
        dataset: dir.display().to_string(),
        horizons_s: o.horizons.clone(),
        fit_seconds: o.fit_seconds,
        fit_keys: o.fit.iter().map(|p| p.key.to_string()).collect(),
        calibration_horizon_s: o.calibration.horizon,
        verdict: verdict(&pooled, &robots, &o.horizons),
        robots,
        pooled,
        pooled_noise_floor_m,
        wall_time_s,
    }
}

/// A row's name in the tables.
pub fn label(p: Predictor, t: Training) -> &'static str {
    match (p, t) {
        (Predictor::Twin, Training::Nominal) => "twin",
        (Predictor::Kinematic, Training::Nominal) => "kinematic plant",
        (Predictor::DeadReckoning, Training::Nominal) => "dead reckoning, scales 1",
        (Predictor::Twin, _) => "twin, calibrated",
        (Predictor::Kinematic, _) => "kinematic plant, calibrated",
        (Predictor::DeadReckoning, _) => "dead reckoning, fitted scales",
    }
}

/// What a row was fitted on, in the tables.
pub fn training_label(t: Training) -> &'static str {
    match t {
        Training::Nominal => "nominal",
        Training::OwnFirstHalf => "own first half",
        Training::OtherRobots => "other robots",
    }
}

/// The noise floor row's name.
pub const NOISE_FLOOR: &str = "Vicon noise floor";

/// The header (two lines) of the table of errors for `horizons`.
pub fn table_header(horizons: &[f64]) -> String {
    let mut head = String::from("| robot | predictor | fitted on |");
    let mut rule = String::from("|---|---|---|");
    for h in horizons {
        head += &format!(" {} s [mm] |", show(*h));
        rule += "---:|";
    }
    for h in horizons {
        head += &format!(" ψ {} s [mrad] |", show(*h));
        rule += "---:|";
    }
    format!("{head}\n{rule}\n")
}

fn cell(v: Option<f64>, scale: f64, decimals: usize) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{:.*}", decimals, v * scale))
}

fn table_rows(who: &str, rows: &[Row], floor: Option<f64>, n: usize) -> String {
    let mut s = String::new();
    for r in rows {
        s += &format!(
            "| {who} | {} | {} |",
            label(r.predictor, r.training),
            training_label(r.training)
        );
        for x in &r.scores {
            s += &format!(" {} |", cell(x.rms_position_m, 1e3, 1));
        }
        for x in &r.scores {
            s += &format!(" {} |", cell(x.rms_heading_rad, 1e3, 1));
        }
        s += "\n";
    }
    s += &format!("| {who} | {NOISE_FLOOR} | – |");
    s += &format!(" {} |", cell(floor, 1e3, 2)).repeat(n);
    s += &" – |".repeat(n);
    s + "\n"
}

/// The table of errors: all robots pooled, then robot by robot.
pub fn markdown(study: &Study) -> String {
    let n = study.horizons_s.len();
    let mut s = table_header(&study.horizons_s);
    s += &table_rows("all", &study.pooled, study.pooled_noise_floor_m, n);
    for r in &study.robots {
        s += &table_rows(&r.robot.to_string(), &r.rows, r.noise_floor_m, n);
    }
    s
}

/// The fitted values: each robot's two fits.
pub fn fits_markdown(study: &Study) -> String {
    let mut s = String::from("| robot | fitted on | robots | seconds |");
    let mut rule = String::from("|---|---|---|---:|");
    for k in &study.fit_keys {
        s += &format!(" `{k}` |");
        rule += "---:|";
    }
    s += " speed scale | turn scale | segments' RMS before → after [mm] |\n";
    s += &(rule + "---:|---:|---:|\n");
    for r in &study.robots {
        for f in &r.fits {
            let robots: Vec<String> = f.robots.iter().map(u32::to_string).collect();
            s += &format!(
                "| {} | {} | {} | {:.0} |",
                r.robot,
                training_label(f.training),
                robots.join(","),
                f.seconds
            );
            for p in &f.parameters {
                s += &format!(" {:.5} |", p.value);
            }
            s += &format!(
                " {:.4} | {:.4} | {:.1} → {:.1} |\n",
                f.dead_reckoning.speed,
                f.dead_reckoning.turn,
                f.before_rms_position_m * 1e3,
                f.after_rms_position_m * 1e3
            );
        }
    }
    s
}

/// What the error at the verdict's horizon is made of, pooled: along and
/// across the heading, and by the windows' mean commanded turn rate.
pub fn analysis_markdown(study: &Study) -> String {
    let Some(h) = verdict_horizon(&study.horizons_s) else {
        return String::new();
    };
    let Some(first) = study.pooled.first().and_then(|r| r.scores.first()) else {
        return String::new();
    };
    let mut s = format!(
        "| predictor ({} s) | fitted on | along [mm] | across [mm] |",
        show(h)
    );
    let mut rule = String::from("|---|---|---:|---:|");
    let mut lower = 0.0;
    for b in &first.by_turn_rate {
        s += &match b.below_rad_s {
            Some(u) => format!(" {} ≤ \\|ω\\| < {} [mm] (windows) |", show(lower), show(u)),
            None => format!(" \\|ω\\| ≥ {} [mm] (windows) |", show(lower)),
        };
        lower = b.below_rad_s.unwrap_or(lower);
        rule += "---:|";
    }
    s = format!("{s}\n{rule}\n");
    for r in &study.pooled {
        let Some(x) = r.scores.iter().find(|x| x.horizon_s == h) else {
            continue;
        };
        s += &format!(
            "| {} | {} | {} | {} |",
            label(r.predictor, r.training),
            training_label(r.training),
            cell(x.rms_along_m, 1e3, 1),
            cell(x.rms_across_m, 1e3, 1)
        );
        for b in &x.by_turn_rate {
            s += &format!(" {} ({}) |", cell(b.rms_position_m, 1e3, 1), b.windows);
        }
        s += "\n";
    }
    s
}

/// Growth of a row's error with horizon: the exponent p of e ∝ hᵖ between the
/// shortest and the longest horizon (1: a constant speed error; 2: a constant
/// turn-rate error; 0.5: a random walk).
pub fn growth_exponent(r: &Row) -> Option<f64> {
    let (a, b) = (r.scores.first()?, r.scores.last()?);
    let (ea, eb) = (a.rms_position_m?, b.rms_position_m?);
    (b.horizon_s > a.horizon_s && ea > 0.0)
        .then(|| (eb / ea).ln() / (b.horizon_s / a.horizon_s).ln())
}

/// The verdict and the growth of each pooled row, for a person.
pub fn human(study: &Study) -> String {
    let mut s = String::new();
    if let Some(v) = &study.verdict {
        s += &format!(
            "held-out robots at {} s: nominal twin {:.1} mm, twin calibrated on the other robots \
             {:.1} mm (× {:.3}; target ≤ {}), dead reckoning with fitted scales {:.1} mm \
             (calibrated twin / dead reckoning = {:.3}): {}\n",
            show(v.horizon_s),
            v.nominal_twin_m * 1e3,
            v.calibrated_twin_m * 1e3,
            v.ratio_to_nominal,
            v.target_ratio,
            v.dead_reckoning_m * 1e3,
            v.ratio_to_dead_reckoning,
            if v.met {
                "TARGET MET"
            } else {
                "TARGET NOT MET"
            }
        );
    }
    for r in &study.pooled {
        if let Some(p) = growth_exponent(r) {
            s += &format!(
                "  {} ({}): error ∝ horizon^{p:.2}\n",
                label(r.predictor, r.training),
                training_label(r.training)
            );
        }
    }
    s
}
