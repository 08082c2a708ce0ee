//! Coverage of calibrate's standard deviations, by simulation.
//!
//! `cargo run --release --example calibration_coverage [-- OPTIONS]`
//!
//! Makes synthetic robots with the twin itself: the shipped Garcia with its
//! wheel radii, wheel separation and winding resistance drawn from a seeded
//! RNG, plus one difference that no fitted key can absorb (`--difference`),
//! each driven through a shipped calibration schedule with 1 mm position
//! noise. Each log is calibrated from the nominal asset (the fit's model has
//! constraint contacts, the nominal centre of mass and gearbox), and the
//! program counts how often the reported 95 % interval, fitted ± 1.96 std,
//! holds the robot's true value, per key, for `std` (the jackknife) and for
//! `std_noise_only`. It prints a Markdown table.
//!
//! Options: `--robots N` (50), `--schedule NAME` (umbmark_ccw, a file of
//! scenarios/calibration/), `--duration S` (17.25: half the square),
//! `--difference gear_efficiency|com_z|slip_tyre|none` (gear_efficiency),
//! `--seed S` (1), and the fit's `--horizon S` (1.5), `--max-iters N` (0),
//! `--gauss-newton-iters N` (4) and `--consider KEY=STD,…|none|auto|asset`
//! (asset: also every key with the σ its provenance states, as calibrate
//! does by default; auto: with `--difference gear_efficiency`, the gearbox efficiency with
//! the RMS error of the asset's value over the robots, η₀ √E[(1 − k)²] for
//! the factor k uniform on [0.75, 0.9], 0.126 for the asset's 0.7; none
//! otherwise).
//!
//! It also times the jackknife alone on a Jacobian the size of a 60 s log's
//! (the bench case: 21,600 residuals, 4 parameters, 20 segments).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use garcia_twin::io::run_log::{Log, run_rows};
use garcia_twin::sim::plant::twin::ContactKind;
use garcia_twin::sim::scenario::Scenario;
use garcia_twin::sim::{self, PlantKind, RunOptions, Trace};
use garcia_twin::studies::calibrate::{self, Options, parse_consider, parse_keys};
use garcia_twin::studies::replay::ReplaySpec;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, Normal, Uniform};

/// The gearbox efficiency of a robot over the asset's, drawn uniformly.
const GEAR_FACTOR: (f64, f64) = (0.75, 0.9);

/// The keys fitted, in the report's order.
const KEYS: [&str; 4] = [
    "geometry.wheel_radius_left",
    "geometry.wheel_radius_right",
    "geometry.wheel_separation",
    "motor.resistance",
];

struct Args {
    robots: usize,
    schedule: String,
    difference: String,
    seed: u64,
    opts: Options,
    duration: Option<f64>,
    consider: String,
}

impl Args {
    /// The study's settings.
    fn study() -> Self {
        Self {
            robots: 50,
            schedule: "umbmark_ccw".into(),
            difference: "gear_efficiency".into(),
            seed: 1,
            // Gauss–Newton alone from the nominal asset: the robots differ from it
            // by a few per cent, where it converges in a few steps, at a third of
            // the default fit's cost; the first half of the square (two sides,
            // two turns) cut into 1.5 s segments, so that 50 fits take about
            // 4 min of one core.
            opts: Options {
                horizon: 1.5,
                max_iters: 0,
                gauss_newton_iters: 4,
                ..Options::default()
            },
            duration: Some(17.25),
            consider: "auto".into(),
        }
    }

    /// Set option `flag` to `value`.
    fn set(&mut self, flag: &str, value: String) -> Result<()> {
        match flag {
            "--robots" => {
                self.robots = value
                    .parse()
                    .ok()
                    .filter(|&n| n >= 1)
                    .with_context(|| format!("--robots: a whole number ≥ 1, got {value}"))?
            }
            "--schedule" => self.schedule = value,
            "--consider" => self.consider = value,
            "--difference" => self.difference = value,
            "--seed" => {
                self.seed = value
                    .parse()
                    .with_context(|| format!("--seed: a whole number ≥ 0, got {value}"))?
            }
            "--max-iters" => {
                self.opts.max_iters = value
                    .parse()
                    .with_context(|| format!("--max-iters: a whole number ≥ 0, got {value}"))?
            }
            "--gauss-newton-iters" => {
                self.opts.gauss_newton_iters = value.parse().with_context(|| {
                    format!("--gauss-newton-iters: a whole number ≥ 0, got {value}")
                })?
            }
            "--horizon" => {
                self.opts.horizon = value
                    .parse()
                    .ok()
                    .filter(|h: &f64| *h > 0.0)
                    .with_context(|| format!("--horizon: a positive number, got {value}"))?
            }
            "--duration" => {
                self.duration = Some(
                    value
                        .parse()
                        .ok()
                        .filter(|d: &f64| *d > 0.0)
                        .with_context(|| format!("--duration: a positive number, got {value}"))?,
                )
            }
            _ => bail!(
                "unknown option `{flag}` (--robots, --schedule, --difference, --seed, \
                 --max-iters, --gauss-newton-iters, --horizon, --duration, --consider)"
            ),
        }
        Ok(())
    }
}

fn args() -> Result<Args> {
    let mut a = Args::study();
    let mut it = std::env::args().skip(1);
    // Each option takes one value: the loop ends with the arguments.
    while let Some(flag) = it.next() {
        let value = it
            .next()
            .with_context(|| format!("`{flag}` needs a value"))?;
        a.set(&flag, value)?;
    }
    if !["slip_tyre", "com_z", "gear_efficiency", "none"].contains(&a.difference.as_str()) {
        bail!(
            "--difference: one of slip_tyre, com_z, gear_efficiency, none; got {}",
            a.difference
        );
    }
    Ok(a)
}

/// One key's result on one robot: (fitted − truth, std, std_noise_only,
/// the jackknife's part of std alone).
type Row = (f64, Option<f64>, Option<f64>, Option<f64>);

/// The jackknife's part of a fitted parameter's std: std without the
/// considered keys' share.
fn jackknife_only(p: &calibrate::Fitted) -> Option<f64> {
    let s = p.std?;
    Some(
        p.std_consider
            .map_or(s, |c| (s * s - c * c).max(0.0).sqrt()),
    )
}

/// One robot's result: per key (fitted − truth, std, std_noise_only), and
/// the same for the effective resistance R η₀/η (the gearbox difference).
struct Fit {
    rows: Vec<Row>,
    effective: Option<Row>,
    model_error_dominates: bool,
    after_over_floor: f64,
}

/// The `--consider` value the fits use: `auto` resolved (with the gearbox
/// difference, the efficiency with the RMS error of the asset's value over
/// the robots; none otherwise).
fn consider_setting(a: &Args, nominal: &Scenario) -> String {
    match (a.consider.as_str(), a.difference.as_str()) {
        ("auto", "gear_efficiency") => {
            // E[(1 − k)²] = (E[1 − k])² + Var k for k ~ U(lo, hi).
            let (lo, hi) = GEAR_FACTOR;
            let mean = 1.0 - 0.5 * (lo + hi);
            let rms = (mean * mean + (hi - lo).powi(2) / 12.0).sqrt();
            format!(
                "motor.gear_efficiency={:.3}",
                nominal.robot.motor.gear_efficiency * rms
            )
        }
        ("auto", _) => "none".to_string(),
        (c, _) => c.to_string(),
    }
}

/// Time the estimate's own cost: no replay, linear algebra on a Jacobian
/// the size of the bench case's.
fn time_jackknife() {
    let (m, n, g) = (21_600, 4, 20);
    let jac = nalgebra::DMatrix::from_fn(m, n, |i, j| {
        ((i * 31 + j * 17) % 101) as f64 - 50.0 + (i as f64).sin()
    });
    let r: Vec<f64> = (0..m).map(|i| (i as f64 * 0.37).cos()).collect();
    let clusters: Vec<_> = (0..g).map(|c| c * m / g..(c + 1) * m / g).collect();
    let t = Instant::now();
    let v = calibrate::uncertainty::jackknife(&jac, &r, &clusters);
    eprintln!(
        "jackknife of {m} residuals × {n} parameters over {g} segments: {:.2} ms ({})",
        t.elapsed().as_secs_f64() * 1e3,
        if v.is_some() { "formed" } else { "singular" }
    );
}

/// Robot `i`: the nominal scenario with its radii, separation and winding
/// resistance drawn, and the unmodelled difference; with the effective
/// resistance R η₀/η when the difference is the gearbox.
fn hidden_robot(a: &Args, nominal: &Scenario, i: usize) -> (Scenario, Option<f64>) {
    let g = &nominal.robot.geometry;
    // Each robot its own stream: robot i is the same whatever --robots is.
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed.wrapping_mul(1_000_003).wrapping_add(i as u64));
    let rel =
        |sd: f64, rng: &mut ChaCha8Rng| 1.0 + Normal::new(0.0, sd).expect("sd > 0").sample(rng);
    let mut hidden = nominal.clone();
    let r = &mut hidden.robot;
    r.geometry.wheel_radius_left = Some(g.wheel_radius * rel(0.01, &mut rng));
    r.geometry.wheel_radius_right = Some(g.wheel_radius * rel(0.01, &mut rng));
    r.geometry.wheel_separation = g.wheel_separation * rel(0.02, &mut rng);
    r.motor.resistance = nominal.robot.motor.resistance * rel(0.15, &mut rng);
    // The wheel torque is η K (V − K ω)/R: a gearbox η instead of the
    // asset's η₀ drives like a winding resistance R η₀/η, which is what
    // the fit can see.
    let mut effective_r = None;
    match a.difference.as_str() {
        "slip_tyre" => hidden.env.contact_model = ContactKind::SlipTyre,
        // The centre of mass 1 to 4 cm higher than the asset's.
        "com_z" => r.inertia.com_z += Uniform::new(0.01, 0.04).expect("range").sample(&mut rng),
        // A gearbox 10 to 25 % less efficient than the asset's.
        "gear_efficiency" => {
            let k = Uniform::new(GEAR_FACTOR.0, GEAR_FACTOR.1)
                .expect("range")
                .sample(&mut rng);
            r.motor.gear_efficiency *= k;
            effective_r = Some(r.motor.resistance / k);
        }
        _ => {}
    }
    hidden.sensor.noise_xy = 0.001;
    if let Some(d) = a.duration {
        hidden.duration = d;
    }
    (hidden, effective_r)
}

/// What one robot's study needs besides the robot: the settings, the
/// schedule's file, the nominal model and the keys to fit.
struct Study<'a> {
    a: &'a Args,
    file: &'a std::path::Path,
    start: &'a ReplaySpec,
    keys: &'a [calibrate::Param],
    fit_opts: &'a Options,
}

/// Log robot `i` (`hidden`, its effective resistance `effective_r`) on the
/// twin, calibrate it from the nominal asset and compare with its truth.
fn fit_robot(st: &Study<'_>, i: usize, hidden: &Scenario, effective_r: Option<f64>) -> Result<Fit> {
    let truth: Vec<f64> = {
        let m = ReplaySpec::from_scenario(hidden);
        st.keys
            .iter()
            .map(|k| k.get(&m).expect("every fitted key is set"))
            .collect()
    };
    let mut tr = Trace::default();
    let opts = RunOptions {
        seed: Some(st.a.seed.wrapping_add(100 + i as u64)),
        ..RunOptions::default()
    };
    sim::run(hidden, PlantKind::Twin, opts, &mut tr)
        .map_err(|e| anyhow::anyhow!("robot {i}: {e}"))?;
    let log = Log::from_rows(st.file, &run_rows(hidden, &tr.samples));
    let (cal, _) = calibrate::calibrate(
        std::slice::from_ref(&log),
        st.start,
        st.keys,
        st.fit_opts.clone(),
    )?;
    let rows = cal
        .parameters
        .iter()
        .zip(&truth)
        .map(|(p, t)| (p.fitted - t, p.std, p.std_noise_only, jackknife_only(p)))
        .collect();
    let effective = effective_r.map(|t| {
        let p = &cal.parameters[3];
        (p.fitted - t, p.std, p.std_noise_only, jackknife_only(p))
    });
    let after_over_floor = cal
        .noise_floor_m
        .map_or(f64::NAN, |f| cal.after.rms_position_m / f);
    let z: Vec<String> = cal
        .parameters
        .iter()
        .zip(&truth)
        .map(|(p, t)| {
            format!(
                "{:+.2}% ±{:.2}% [{:.3}%]",
                100.0 * (p.fitted / t - 1.0),
                100.0 * p.std.unwrap_or(f64::NAN) / t,
                100.0 * p.std_noise_only.unwrap_or(f64::NAN) / t
            )
        })
        .collect();
    eprintln!(
        "robot {i:>3}: after/floor {after_over_floor:.2}, {}, {} evaluations, {:.1} s: {}",
        cal.std_method,
        cal.evaluations,
        cal.wall_time_s,
        z.join("; ")
    );
    Ok(Fit {
        rows,
        effective,
        model_error_dominates: cal.model_error_dominates,
        after_over_floor,
    })
}

/// One line of the table: how often ± 1.96 std holds the truth over the
/// robots' `row`, for each std, and the median |error|/std.
fn coverage_line(key: &str, row: &[Row], robots: usize) -> String {
    let (mut cov, mut cov0, mut cov_jk) = (0usize, 0usize, 0usize);
    let (mut z, mut z0) = (Vec::new(), Vec::new());
    for &(e, s, s0, sj) in row {
        if let Some(sj) = sj {
            cov_jk += usize::from(e.abs() <= 1.96 * sj);
        }
        if let Some(s) = s {
            cov += usize::from(e.abs() <= 1.96 * s);
            z.push(e.abs() / s);
        }
        if let Some(s0) = s0 {
            cov0 += usize::from(e.abs() <= 1.96 * s0);
            z0.push(e.abs() / s0);
        }
    }
    let n = robots as f64;
    format!(
        "| {key} | {} | {:.0} % | {:.0} % | {:.0} % | {:.2} | {:.2} |",
        robots,
        100.0 * cov as f64 / n,
        100.0 * cov_jk as f64 / n,
        100.0 * cov0 as f64 / n,
        median(&mut z),
        median(&mut z0)
    )
}

/// Print the study's settings, the coverage table and the replay errors.
fn print_table(a: &Args, consider: &str, fits: &[Fit], wall: f64) {
    println!(
        "{} robots, schedule `{}`{}, unmodelled difference `{}`, seed {}, 1 mm noise; \
         fitted: {}; considered: {}; horizon {} s, {} Nelder–Mead + {} Gauss–Newton iterations\n",
        a.robots,
        a.schedule,
        a.duration
            .map_or(String::new(), |d| format!(" (first {d} s)")),
        a.difference,
        a.seed,
        KEYS.join(", "),
        consider,
        a.opts.horizon,
        a.opts.max_iters,
        a.opts.gauss_newton_iters
    );
    println!(
        "| key | robots | coverage (std) | coverage (jackknife only) | coverage (std_noise_only) | median abs(error)/std | median abs(error)/std_noise_only |"
    );
    println!("|---|---|---|---|---|---|---|");
    let rows: Vec<(String, Vec<Row>)> = KEYS
        .iter()
        .enumerate()
        .map(|(j, k)| (k.to_string(), fits.iter().map(|f| f.rows[j]).collect()))
        .chain(
            fits.iter()
                .map(|f| f.effective)
                .collect::<Option<Vec<_>>>()
                .map(|e| ("motor.resistance vs R η₀/η".to_string(), e)),
        )
        .collect();
    for (key, row) in &rows {
        println!("{}", coverage_line(key, row, fits.len()));
    }
    let flagged = fits.iter().filter(|f| f.model_error_dominates).count();
    let mut ratio: Vec<f64> = fits.iter().map(|f| f.after_over_floor).collect();
    println!(
        "\nreplay error after the fit / noise floor: median {:.2}; model error above the noise \
         floor in {flagged} of {} fits; {wall:.0} s in all",
        median(&mut ratio),
        fits.len()
    );
}

fn main() -> Result<()> {
    let a = args()?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let file = root.join(format!("scenarios/calibration/{}.toml", a.schedule));
    let nominal = Scenario::load(&file).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    let start = ReplaySpec::from_scenario(&nominal);
    let keys = parse_keys(&[KEYS.join(",")]).map_err(anyhow::Error::msg)?;
    let mut fit_opts = a.opts.clone();
    let consider = consider_setting(&a, &nominal);
    // The study considers what `--consider` names; `asset` adds every key
    // with the σ its provenance states (calibrate's default).
    let items: Vec<String> = consider.split(',').map(str::to_string).collect();
    fit_opts.consider_asset = items.iter().any(|i| i.trim() == "asset");
    let given: Vec<String> = items.into_iter().filter(|i| i.trim() != "asset").collect();
    fit_opts.consider = parse_consider(&given, &keys)
        .map_err(|e| anyhow::anyhow!("--consider: {e}"))?
        .keys;
    time_jackknife();
    let t0 = Instant::now();
    let study = Study {
        a: &a,
        file: &file,
        start: &start,
        keys: &keys,
        fit_opts: &fit_opts,
    };
    let mut fits = Vec::with_capacity(a.robots);
    for i in 0..a.robots {
        let (hidden, effective_r) = hidden_robot(&a, &nominal, i);
        fits.push(fit_robot(&study, i, &hidden, effective_r)?);
    }
    let wall = t0.elapsed().as_secs_f64();
    print_table(&a, &consider, &fits, wall);
    Ok(())
}

/// The median (NaN if empty); sorts `v`.
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    }
}
