//! Logs of a robot's run: measured poses and the commands it was sent, read
//! from a CSV file ([`csv`]) or a ROS 2 bag in MCAP ([`bag`], decoded by
//! [`cdr`]). Replay and calibration work on a [`Log`], whatever its format.
//!
//! Times are seconds on the log's own clock (CSV: the `t` column, counted from
//! its first whole second on an epoch clock; bags: since the first pose's
//! stamp), less [`Log::time_origin`]. Poses and commands are separate streams,
//! each at its own rate: a command holds from its time to the next (zero-order
//! hold, as a robot's firmware holds its last set-point), the last one for at
//! most the largest gap allowed. Poses the commands do not cover (before the
//! first command, or past the last one's hold) are dropped and counted in
//! [`Log::warnings`]: the command in force there is not in the log, and no
//! reader invents one; streams that do not overlap at all are an error, never
//! a silent merge. Every reader checks what it reads: finite values
//! within the [`Bound`]s of a plausible robot and arena, strictly increasing
//! time per series, no gap above a limit; a bad log is a [`LogError`] naming
//! the file, the row or message, the field and the reason. What a reader
//! corrects rather than refuses (a bag's non-unit quaternions) is said once
//! per log in [`Log::warnings`].

pub mod bag;
pub mod bag_write;
pub mod cdr;
pub mod cdr_encode;
pub mod csv;
pub mod mrclam;

use std::path::{Path, PathBuf};

pub use crate::model::commands::{CommandConversion, Timed};
use crate::model::geometry::Pose;
pub use crate::model::run_log_spec::{DEFAULT_MAX_GAP, LogSpec, LogStart, MAX_MAX_GAP};
use crate::sim::controller::wheel_speeds;
use crate::sim::plant::PlantCommand;

/// A number as a person reads it in a message (`1e300`, not 301 digits).
pub use crate::error::fmt_value as show;

/// A number to `decimals` decimals, `{:e}` past 1e6 in magnitude.
pub fn show_fixed(v: f64, decimals: usize) -> String {
    if v.abs() < 1e6 || !v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        format!("{v:e}")
    }
}

fn show_s(v: f64) -> String {
    show_fixed(v, 3)
}

/// A log time \[s\] as a person reads it: to the nanosecond at most, without
/// trailing zeros (`0.242`, not the `0.24200000000000002` of a difference of
/// stamps), `{:e}` outside 1e-4 … 1e6.
pub fn show_time(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-4..1e6).contains(&a) {
        let t = format!("{v:.9}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        if t == "-0" { "0".into() } else { t.to_string() }
    } else {
        show(v)
    }
}

/// How far a logged quantity may go before the log is refused: well past any
/// wheeled robot and any arena (these catch corrupt values, 1e300 or a wrong
/// unit by a factor of 1e6, not a fast robot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Largest magnitude accepted.
    pub limit: f64,
    pub unit: &'static str,
    /// What a value past the limit would be, for the message.
    pub what: &'static str,
}

/// Positions x, y (and a bag's z) \[m\]: a 20 km square arena.
pub const POSITION: Bound = Bound {
    limit: crate::model::registry::POS,
    unit: "m",
    what: "beyond any plausible arena",
};
/// A CSV log's heading ψ \[rad\] (unwrapped headings are fine: 1e6 rad is
/// 160 000 turns, where f64 still resolves 1e-10 rad).
pub const HEADING: Bound = Bound {
    limit: 1e6,
    unit: "rad",
    what: "more turns than any run",
};
/// A CSV log's time column \[s\]: Unix time in seconds (1.7e9) fits, nanoseconds do not.
pub const TIME: Bound = Bound {
    limit: 1e10,
    unit: "s",
    what: "over 300 years (is the column in seconds?)",
};
/// Wheel-speed set-points [rad/s]: the registry's bound on a schedule's
/// (`commands.wheels`), so that `run --log` never writes a log this refuses.
pub const WHEEL_SPEED: Bound = Bound {
    limit: crate::model::registry::WHEEL_SPEED,
    unit: "rad/s",
    what: "faster than any robot's wheel",
};
/// Forward speed commands v [m/s].
pub const SPEED: Bound = Bound {
    limit: crate::model::registry::SPEED,
    unit: "m/s",
    what: "faster than any wheeled robot",
};
/// Yaw-rate commands ω [rad/s].
pub const YAW_RATE: Bound = Bound {
    limit: crate::model::registry::YAW_RATE,
    unit: "rad/s",
    what: "faster than any robot turns",
};

impl Bound {
    /// `None` if `v` is a finite number within the bound, else why not, naming `field`.
    pub fn check(&self, field: &str, v: f64) -> Option<String> {
        if !v.is_finite() {
            return Some(format!("{field} is not a finite number ({v})"));
        }
        (v.abs() > self.limit).then(|| {
            format!(
                "{field} = {} {} is {}: the limit is ±{} {}",
                show(v),
                self.unit,
                self.what,
                show(self.limit),
                self.unit
            )
        })
    }
}

/// A bad log: which file, where in it, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {at}: {reason}", file.display())]
pub struct LogError {
    pub file: PathBuf,
    /// `line 12`, `message 40 on /mocap`, `column omega`, `topic /cmd_vel`, …
    pub at: String,
    pub reason: String,
    /// Set when a bag has several topics that fit this role and none was
    /// named: the caller says how to name one (the reason ends "choose one").
    pub choose_topic: Option<TopicRole>,
}

impl LogError {
    pub fn new(file: &Path, at: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            at: at.into(),
            reason: reason.into(),
            choose_topic: None,
        }
    }
}

/// Which of a bag's topics: the poses' or the commands'.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicRole {
    /// The measured poses ([`LogSpec::pose_topic`]).
    Poses,
    /// The commands ([`LogSpec::command_topic`]).
    Commands,
}

impl TopicRole {
    /// What the topic carries, in messages ("poses").
    pub fn what(self) -> &'static str {
        match self {
            Self::Poses => "poses",
            Self::Commands => "commands",
        }
    }
}

/// A run of a robot, as logged.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// The file (or bag directory) it was read from.
    pub source: PathBuf,
    /// Measured poses of P (motion capture, or odometry).
    pub poses: Vec<Timed<Pose>>,
    /// Wheel-speed set-points `[left, right]` [rad/s], if logged.
    pub wheels: Option<Vec<Timed<[f64; 2]>>>,
    /// Unicycle commands `[v, ω]` [m/s, rad/s], if logged.
    pub twist: Option<Vec<Timed<[f64; 2]>>>,
    /// Encoder counts `[left, right]`, if logged.
    pub ticks: Option<Vec<Timed<[i64; 2]>>>,
    /// How the robot was moving at the first pose.
    pub start: LogStart,
    /// The time on the file's own clock of log time 0 \[s\]: what was
    /// subtracted from its stamps as they were read (a CSV log's first whole
    /// second on an epoch clock, a bag's first pose stamp; 0 if nothing).
    pub time_origin: f64,
    /// What the reader corrected rather than refused, one line per kind (not
    /// per sample), for a person: the command line prints them as warnings.
    pub warnings: Vec<String>,
}

impl Log {
    /// Read a log: a `.csv` file, or a ROS 2 bag (its directory or its `.mcap` file).
    pub fn read(path: &Path, spec: &LogSpec) -> Result<Log, LogError> {
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        Self::check_max_gap(path, spec)?;
        let mut log = if is_csv {
            csv::read(path, spec.max_gap())
        } else {
            bag::read(path, spec)
        }?;
        if let Some(s) = spec.start {
            log.start = s;
        }
        Ok(log)
    }

    /// Read a log given as two CSV files, one of poses and one of commands,
    /// each at its own rate on one clock (see [`csv::read_pair`]).
    pub fn read_pair(poses: &Path, commands: &Path, spec: &LogSpec) -> Result<Log, LogError> {
        for p in [poses, commands] {
            if !p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
                return Err(LogError::new(
                    p,
                    "<file>",
                    "a log given as a pair of files is two CSV files (a bag has its streams \
                     already): this is not a .csv file",
                ));
            }
        }
        Self::check_max_gap(poses, spec)?;
        let mut log = csv::read_pair(poses, commands, spec.max_gap())?;
        if let Some(s) = spec.start {
            log.start = s;
        }
        Ok(log)
    }

    /// Check a spec's `max_gap` (a library caller's, not validated as a scenario's).
    fn check_max_gap(path: &Path, spec: &LogSpec) -> Result<f64, LogError> {
        let g = spec.max_gap();
        if !(g > 0.0 && g <= MAX_MAX_GAP) {
            return Err(LogError::new(
                path,
                "max_gap",
                format!(
                    "the largest gap allowed must be a number of seconds above 0 and at most {}, got {}",
                    show(MAX_MAX_GAP),
                    show(g)
                ),
            ));
        }
        Ok(g)
    }

    /// Time of the first measured pose: the replay starts there.
    pub fn start(&self) -> f64 {
        self.poses.first().map_or(0.0, |p| p.t)
    }

    /// Time of the last measured pose.
    pub fn end(&self) -> f64 {
        self.poses.last().map_or(0.0, |p| p.t)
    }

    /// Measured duration \[s\].
    pub fn duration(&self) -> f64 {
        self.end() - self.start()
    }

    /// The commands as the plants take them, in time order. Wheel set-points
    /// drive the twin as logged; (v, ω) are turned into set-points with `conv`
    /// (the robot's driver's own r and B). The kinematic plant takes (v, ω): as
    /// logged, or from the wheel set-points with `conv`.
    pub fn plant_commands(&self, conv: CommandConversion) -> Vec<Timed<PlantCommand>> {
        let CommandConversion {
            wheel_radius: r,
            wheel_separation: b,
        } = conv;
        match (&self.wheels, &self.twist) {
            (Some(w), tw) => w
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    // Same rows when both are logged (CSV): take the logged (v, ω).
                    let [v, omega] = match tw {
                        Some(tw) if tw.len() == w.len() => tw[i].value,
                        _ => crate::sim::controller::unicycle_speeds(s.value, r, b),
                    };
                    Timed {
                        t: s.t,
                        value: PlantCommand {
                            v,
                            omega,
                            wheel_speeds: s.value,
                        },
                    }
                })
                .collect(),
            (None, Some(tw)) => tw
                .iter()
                .map(|s| {
                    let [v, omega] = s.value;
                    Timed {
                        t: s.t,
                        value: PlantCommand {
                            v,
                            omega,
                            wheel_speeds: wheel_speeds(v, omega, r, b),
                        },
                    }
                })
                .collect(),
            (None, None) => Vec::new(),
        }
    }

    /// The part of the log between `t0` and `t1` (poses and commands; the
    /// command in force at `t0` is kept).
    pub fn window(&self, t0: f64, t1: f64) -> Log {
        Log {
            source: self.source.clone(),
            poses: cut(&self.poses, t0, t1, false),
            wheels: self.wheels.as_ref().map(|w| cut(w, t0, t1, true)),
            twist: self.twist.as_ref().map(|w| cut(w, t0, t1, true)),
            ticks: self.ticks.as_ref().map(|w| cut(w, t0, t1, false)),
            // A window that starts later starts wherever the robot was.
            start: if t0 <= self.start() {
                self.start
            } else {
                LogStart::Auto
            },
            time_origin: self.time_origin,
            warnings: self.warnings.clone(),
        }
    }
}

/// Check one series: its values (`check` returns why a value is refused,
/// naming its field), finite strictly increasing times, gaps ≤ `max_gap`.
/// `at(i)` names sample i (a line, a message) in errors.
pub(crate) fn check_series<T>(
    file: &Path,
    series: &[Timed<T>],
    check: impl Fn(&T) -> Option<String>,
    max_gap: f64,
    at: impl Fn(usize) -> String,
) -> Result<(), LogError> {
    for (i, s) in series.iter().enumerate() {
        if let Some(r) = TIME.check("time", s.t) {
            return Err(LogError::new(file, at(i), r));
        }
        if let Some(r) = check(&s.value) {
            return Err(LogError::new(file, at(i), r));
        }
        if i > 0 {
            let prev = series[i - 1].t;
            if s.t <= prev {
                return Err(LogError::new(
                    file,
                    at(i),
                    format!(
                        "time {} s does not come after the previous sample's {} s (time must increase)",
                        show_time(s.t),
                        show_time(prev)
                    ),
                ));
            }
            if s.t - prev > max_gap {
                return Err(LogError::new(
                    file,
                    at(i),
                    format!(
                        "gap of {} s after time {} s is longer than the limit of {} s (--max-gap)",
                        show_s(s.t - prev),
                        show_time(prev),
                        show(max_gap)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Why a command pair named `names` is refused, if it is: each entry within its bound.
pub(crate) fn pair_check(
    names: [&'static str; 2],
    bounds: [Bound; 2],
) -> impl Fn(&[f64; 2]) -> Option<String> {
    move |v| (0..2).find_map(|i| bounds[i].check(names[i], v[i]))
}

/// Checks shared by every format once the series are read: two poses and a
/// command at least, and the streams aligned ([`align_streams`]; the commands
/// were read from `commands_file`).
pub(crate) fn check_log(log: &mut Log, commands_file: &Path, max_gap: f64) -> Result<(), LogError> {
    let too_few = |log: &Log, why: &str| {
        LogError::new(
            &log.source,
            "poses",
            format!(
                "{} measured pose(s){why}: a log needs at least two",
                log.poses.len()
            ),
        )
    };
    if log.poses.len() < 2 {
        return Err(too_few(log, ""));
    }
    let n = log
        .wheels
        .as_ref()
        .or(log.twist.as_ref())
        .map_or(0, Vec::len);
    if n == 0 {
        return Err(LogError::new(
            commands_file,
            "commands",
            "no commands: a log needs wheel set-points or (v, ω) commands",
        ));
    }
    align_streams(log, commands_file, max_gap)?;
    if log.poses.len() < 2 {
        return Err(too_few(log, " where the commands are"));
    }
    Ok(())
}

/// Keep the poses the commands cover: from the first command to the last
/// one's hold of `max_gap` (a command holds until the next, as a robot's
/// firmware holds its set-point; no longer than the gap the log allows).
/// Those outside are dropped and counted in a warning; streams that do not
/// overlap are an error naming both. A log whose first poses were dropped no
/// longer starts where its `# start` line said: it starts `auto`.
fn align_streams(log: &mut Log, commands_file: &Path, max_gap: f64) -> Result<(), LogError> {
    let times: Vec<f64> = match (&log.wheels, &log.twist) {
        (Some(c), _) | (None, Some(c)) => c.iter().map(|s| s.t).collect(),
        (None, None) => return Ok(()),
    };
    let (c0, c1) = (times[0], times[times.len() - 1]);
    let (p0, p1) = (log.start(), log.end());
    let hold = c1 + max_gap;
    let src = log.source.display().to_string();
    if c0 > p1 || hold < p0 {
        return Err(LogError::new(
            commands_file,
            "commands",
            format!(
                "the commands (t = {} s to {} s, held {} s at most) and the poses of {src} \
                 (t = {} s to {} s) do not overlap in time: are they of one run, on one clock?",
                show_time(c0),
                show_time(c1),
                show(max_gap),
                show_time(p0),
                show_time(p1)
            ),
        ));
    }
    let before = log.poses.partition_point(|p| p.t < c0);
    let kept = log.poses.partition_point(|p| p.t <= hold);
    let after = log.poses.len() - kept;
    log.poses.truncate(kept);
    log.poses.drain(..before);
    if before > 0 {
        log.start = LogStart::Auto;
        log.warnings.push(format!(
            "{src}: {before} poses before the first command (t < {} s) dropped: the command in \
             force there is not in the log",
            show_time(c0)
        ));
    }
    if after > 0 {
        log.warnings.push(format!(
            "{src}: {after} poses after the last command's hold (t > {} s, {} s after it, \
             --max-gap) dropped: the command in force there is not in the log",
            show_time(hold),
            show(max_gap)
        ));
    }
    Ok(())
}

/// The log of a garcia-twin run: per row, the measured pose (the sensor's
/// output, with its latency and noise) and the command sent to the plant.
pub fn run_rows(
    sc: &crate::sim::scenario::Scenario,
    samples: &[crate::sim::trace::Sample],
) -> Vec<csv::Row> {
    let conv = crate::sim::open_loop::scenario_conversion(sc);
    samples
        .iter()
        .map(|s| {
            let cmd = match &sc.commands {
                // Open loop: the schedule is what was sent (the same function, the same t).
                Some(schedule) => schedule.command_at(s.t(), conv),
                // Closed loop: eq. 39 on the law's (v, ω), as the controller computed it.
                None => PlantCommand {
                    v: s.control.v,
                    omega: s.control.omega,
                    wheel_speeds: wheel_speeds(
                        s.control.v,
                        s.control.omega,
                        conv.wheel_radius,
                        conv.wheel_separation,
                    ),
                },
            };
            csv::Row {
                t: s.t(),
                pose: s.measured,
                wheels: cmd.wheel_speeds,
                twist: [cmd.v, cmd.omega],
            }
        })
        .collect()
}

impl Log {
    /// A log of garcia-twin rows (as `run --log` writes them), without a file.
    pub fn from_rows(source: &Path, rows: &[csv::Row]) -> Log {
        let at = |f: fn(&csv::Row) -> [f64; 2]| {
            Some(
                rows.iter()
                    .map(|r| Timed {
                        t: r.t,
                        value: f(r),
                    })
                    .collect(),
            )
        };
        Log {
            source: source.to_path_buf(),
            poses: rows
                .iter()
                .map(|r| Timed {
                    t: r.t,
                    value: r.pose,
                })
                .collect(),
            wheels: at(|r| r.wheels),
            twist: at(|r| r.twist),
            ticks: None,
            // A garcia-twin run starts at rest (`run --log` writes `# start = rest`).
            start: LogStart::Rest,
            time_origin: 0.0,
            warnings: Vec::new(),
        }
    }
}

/// The samples of a stream `v` (sorted by time) in [t0, t1]; with
/// `keep_before`, the one in force at t0 too (a command holds until the next).
pub(crate) fn cut<T: Copy>(v: &[Timed<T>], t0: f64, t1: f64, keep_before: bool) -> Vec<Timed<T>> {
    let mut lo = v.partition_point(|s| s.t < t0);
    if keep_before && lo > 0 && v.get(lo).is_none_or(|s| s.t > t0) {
        lo -= 1;
    }
    let hi = v.partition_point(|s| s.t <= t1);
    v[lo..hi.max(lo)].to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_messages_are_short_at_any_size() {
        for (v, want) in [
            (0.0, "0"),
            (0.5, "0.5"),
            (123456.25, "123456.25"),
            (1e6, "1e6"),
            (-1e300, "-1e300"),
            (1e-300, "1e-300"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(show(v), want);
        }
        assert_eq!(show_fixed(3.0501, 3), "3.050");
        assert_eq!(show_fixed(9.9999999998e8, 3), "9.9999999998e8");
        for (v, want) in [
            (0.24200000000000002, "0.242"),
            (0.999999999, "0.999999999"),
            (2.0, "2"),
            (-0.0, "0"),
            (3e-9, "3e-9"),
            (1.7e9, "1.7e9"),
        ] {
            assert_eq!(show_time(v), want);
        }
    }

    #[test]
    fn bounds_refuse_past_their_limit_and_non_finite_values() {
        assert_eq!(POSITION.check("x", 1e4), None);
        assert_eq!(POSITION.check("x", -1e4), None);
        assert_eq!(
            POSITION.check("x", 1e300).unwrap(),
            "x = 1e300 m is beyond any plausible arena: the limit is ±10000 m"
        );
        assert_eq!(
            SPEED.check("v", f64::NAN).unwrap(),
            "v is not a finite number (NaN)"
        );
        assert!(WHEEL_SPEED.check("w", 10000.5).is_some());
        assert!(TIME.check("t", 1.7e9).is_none(), "Unix time in seconds");
        assert!(
            TIME.check("t", 1.7e18).is_some(),
            "Unix time in nanoseconds"
        );
    }

    #[test]
    fn max_gap_is_bounded_in_a_scenario_and_for_a_library_caller() {
        let c = crate::error::Checker::new(Path::new("s.toml"));
        for (g, ok) in [
            (1.0, true),
            (60.0, true),
            (60.5, false),
            (0.0, false),
            (f64::NAN, false),
        ] {
            let spec = LogSpec {
                max_gap: Some(g),
                ..LogSpec::default()
            };
            let r = spec.validate(&c);
            assert_eq!(r.is_ok(), ok, "{g}: {r:?}");
            if let Err(e) = r {
                assert_eq!(e.key, "log.max_gap");
            }
            let e = Log::read(Path::new("no.csv"), &spec);
            if !ok {
                let e = e.unwrap_err();
                assert_eq!(e.at, "max_gap", "{e}");
            }
        }
    }
}
