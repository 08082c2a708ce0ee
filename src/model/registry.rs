//! The parameter registry: every numeric input of a robot asset and of a
//! scenario under one dotted key, with its unit, its hard range (outside it
//! the value is an error: no robot has a 1e308 m wheel) and its plausible
//! range (outside it a warning: valid, but most likely a typo or the wrong
//! unit), and a doc line.
//!
//! Keys are the files' own: `geometry.wheel_radius` in an asset,
//! `physics.friction` in a scenario. A key inside an array of tables is
//! written without its index (`arena.obstacles.radius`), and the elements of a
//! list share their list's key (`path.center`, `path.waypoints`).
//!
//! The hard ranges are physical, not tight: they are there so that every
//! value the twin accepts is one its solvers finish on. The plausible ranges
//! are those of a small laboratory robot.

use crate::error::{Checker, ConfigError, ConfigWarning, fmt_value};

/// Which file a key lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Home {
    /// A robot asset (`assets/*.toml`).
    Asset,
    /// A scenario (`scenarios/*.toml`).
    Scenario,
}

/// One end of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct End {
    /// The value of the end.
    pub value: f64,
    /// Whether the end itself belongs to the range.
    pub inclusive: bool,
}

/// A numeric input: its key, unit, ranges and meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    /// Dotted key as written in its file.
    pub key: &'static str,
    /// The file it lives in.
    pub home: Home,
    /// SI unit ("" for a pure number).
    pub unit: &'static str,
    /// Lower end of the hard range.
    pub min: End,
    /// Upper end of the hard range.
    pub max: End,
    /// Warn outside `[lo, hi]`, with the words saying why.
    pub plausible: Option<(f64, f64, &'static str)>,
    /// A whole number (a count).
    pub integer: bool,
    /// Values strictly between 0 and this are refused (0 itself is a
    /// meaningful value, a frictionless floor, but 1e-300 is round-off).
    pub zero_or_at_least: Option<f64>,
    /// What it is.
    pub doc: &'static str,
    /// The value the key takes when its file leaves it out (`None`: the key
    /// is required, optional without a default, or a list). The one
    /// definition: the files' parsers and `TwinEnv::default` read
    /// [`defaults`].
    pub default: Option<f64>,
}

/// The values keys take when their file leaves them out, each defined once:
/// the scenario's and the asset's parsers, `TwinEnv::default` and the
/// registry's entries ([`Param::default`]) all read these.
pub mod defaults {
    /// `physics.dt` \[s\]: 1 ms.
    pub const PHYSICS_DT: f64 = 1e-3;
    /// `physics.friction`: rubber on a lab floor.
    pub const FRICTION: f64 = 0.8;
    /// `physics.gravity` \[m/s²\].
    pub const GRAVITY: f64 = 9.81;
    /// `controller.rate_hz` \[Hz\]: the paper's OptiTrack rate.
    pub const CONTROLLER_RATE_HZ: f64 = 120.0;
    /// `sensor.rate_hz` \[Hz\] (OptiTrack Flex 13).
    pub const SENSOR_RATE_HZ: f64 = 120.0;
    /// `commands.rate_hz` \[Hz\].
    pub const COMMANDS_RATE_HZ: f64 = 100.0;
    /// `wheel_speed_loop.rate_hz` \[Hz\].
    pub const WHEEL_SPEED_LOOP_RATE_HZ: f64 = 200.0;
    /// `geometry.height` \[m\].
    pub const GEOMETRY_HEIGHT: f64 = 0.10;
}

const fn open(value: f64) -> End {
    End {
        value,
        inclusive: false,
    }
}

const fn closed(value: f64) -> End {
    End {
        value,
        inclusive: true,
    }
}

const fn p(
    key: &'static str,
    home: Home,
    unit: &'static str,
    min: End,
    max: End,
    doc: &'static str,
) -> Param {
    Param {
        key,
        home,
        unit,
        min,
        max,
        plausible: None,
        integer: false,
        zero_or_at_least: None,
        doc,
        default: None,
    }
}

impl Param {
    const fn warn_outside(mut self, lo: f64, hi: f64, why: &'static str) -> Self {
        self.plausible = Some((lo, hi, why));
        self
    }

    const fn zero_or_at_least(mut self, v: f64) -> Self {
        self.zero_or_at_least = Some(v);
        self
    }

    const fn whole(mut self) -> Self {
        self.integer = true;
        self
    }

    const fn or(mut self, default: f64) -> Self {
        self.default = Some(default);
        self
    }

    /// The table and the leaf of the key: `("sensor", "latency")`, `("", "duration")`.
    pub fn table_and_leaf(&self) -> (&'static str, &'static str) {
        self.key.rsplit_once('.').unwrap_or(("", self.key))
    }

    /// Where a fitted or chosen value `v` of a scenario key goes, in words:
    /// "set `[sensor] latency = 0.0123` in your scenario (not an asset key)";
    /// `None` for an asset key (it goes into the asset).
    pub fn scenario_setting(&self, v: f64) -> Option<String> {
        if self.home != Home::Scenario {
            return None;
        }
        Some(match self.table_and_leaf() {
            ("", leaf) => format!("set `{leaf} = {v:.4}` in your scenario (not an asset key)"),
            (table, leaf) => {
                format!("set `[{table}] {leaf} = {v:.4}` in your scenario (not an asset key)")
            }
        })
    }

    /// Why `v` is outside the hard range, or `None` when it is inside.
    pub fn refuse(&self, v: f64) -> Option<String> {
        let u = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        if !v.is_finite() {
            return Some(format!("must be a finite number, got {}", fmt_value(v)));
        }
        if self.integer && v.fract() != 0.0 {
            return Some(format!("must be a whole number, got {}", fmt_value(v)));
        }
        let below = if self.min.inclusive {
            v < self.min.value
        } else {
            v <= self.min.value
        };
        if below {
            // The wording the checks of `error::Checker` use for a sign.
            let op = match (self.min.inclusive, self.min.value == 0.0) {
                (false, true) => ">",
                (true, true) => ">=",
                (false, false) => ">",
                (true, false) => "≥",
            };
            let lo = if self.min.value == 0.0 {
                "0".to_string()
            } else {
                format!("{}{u}", fmt_value(self.min.value))
            };
            // A sign error reads as one, with the bound after it.
            if v <= 0.0 && self.min.value > 0.0 {
                return Some(format!("must be > 0 ({op} {lo}), got {}", fmt_value(v)));
            }
            return Some(format!("must be {op} {lo}, got {}", fmt_value(v)));
        }
        if let Some(z) = self.zero_or_at_least
            && v > 0.0
            && v < z
        {
            return Some(format!(
                "must be 0 or ≥ {}{u}, got {}",
                fmt_value(z),
                fmt_value(v)
            ));
        }
        let above = if self.max.inclusive {
            v > self.max.value
        } else {
            v >= self.max.value
        };
        if above {
            let op = if self.max.inclusive { "≤" } else { "<" };
            return Some(format!(
                "must be {op} {}{u} (the largest value the twin takes), got {}",
                fmt_value(self.max.value),
                fmt_value(v)
            ));
        }
        None
    }

    /// The hard range as the docs print it, e.g. `(0, 5] m`.
    pub fn range_text(&self) -> String {
        format!(
            "{}{}, {}{}",
            if self.min.inclusive { "[" } else { "(" },
            fmt_value(self.min.value),
            fmt_value(self.max.value),
            if self.max.inclusive { "]" } else { ")" },
        )
    }
}

use Home::{Asset, Scenario as Scen};

/// Positions in the plane \[m\]: an arena of 20 km across (a log's poses too).
pub const POS: f64 = 1e4;
/// Angles given in radians: a hundred radians is sixteen turns.
const ANGLE: f64 = 100.0;
/// A body dimension [m].
const BODY: f64 = 50.0;
/// A time in a schedule or a run [s]: one day.
const DAY: f64 = 86_400.0;
/// A speed \[m/s\] (a schedule's v, v_d, a log's v).
pub const SPEED: f64 = 100.0;
/// A wheel set-point \[rad/s\] (a schedule's, a log's).
pub const WHEEL_SPEED: f64 = 1e4;
/// A yaw rate \[rad/s\] (a schedule's ω, a log's).
pub const YAW_RATE: f64 = 1e3;
/// The longest gap allowed in a log's series \[s\]: a replay runs the plants
/// through every gap, and a robot unobserved for over a minute is not a log
/// to replay.
pub const MAX_GAP: f64 = 60.0;

const LARGE_WHEEL: &str = "a large wheel for a small robot";
const HEAVY: &str = "heavy for a small robot";

/// Every numeric input of an asset and a scenario.
pub static PARAMS: &[Param] = &[
    // --- the robot asset ---
    p(
        "geometry.wheel_radius",
        Asset,
        "m",
        open(0.0),
        closed(5.0),
        "wheel radius r (ros2_controllers `wheel_radius`)",
    )
    .warn_outside(0.0, 0.5, LARGE_WHEEL),
    p(
        "geometry.wheel_radius_left",
        Asset,
        "m",
        open(0.0),
        closed(5.0),
        "the left wheel's own radius",
    )
    .warn_outside(0.0, 0.5, LARGE_WHEEL),
    p(
        "geometry.wheel_radius_right",
        Asset,
        "m",
        open(0.0),
        closed(5.0),
        "the right wheel's own radius",
    )
    .warn_outside(0.0, 0.5, LARGE_WHEEL),
    p(
        "geometry.wheel_separation",
        Asset,
        "m",
        open(0.0),
        closed(20.0),
        "distance B between the wheel contacts (`wheel_separation`)",
    )
    .warn_outside(0.0, 2.0, "wide for a small robot"),
    p(
        "geometry.length",
        Asset,
        "m",
        closed(1e-3),
        closed(BODY),
        "footprint length, nose to tail",
    ),
    p(
        "geometry.width",
        Asset,
        "m",
        closed(1e-3),
        closed(BODY),
        "footprint width, wheels included",
    ),
    p(
        "geometry.axle_to_nose",
        Asset,
        "m",
        closed(0.0),
        closed(BODY),
        "distance from the axle forward to the nose",
    ),
    p(
        "geometry.height",
        Asset,
        "m",
        closed(1e-3),
        closed(BODY),
        "chassis height (display only)",
    )
    .or(defaults::GEOMETRY_HEIGHT),
    p(
        "inertia.mass",
        Asset,
        "kg",
        open(0.0),
        closed(1e5),
        "mass of the whole robot",
    )
    .warn_outside(0.0, 100.0, HEAVY),
    p(
        "inertia.yaw_inertia",
        Asset,
        "kg m²",
        closed(1e-7),
        closed(1e6),
        "yaw moment of inertia about the centre of mass",
    ),
    p(
        "inertia.com_x",
        Asset,
        "m",
        closed(-BODY),
        closed(BODY),
        "centre of mass, body x (forward of the axle)",
    ),
    p(
        "inertia.com_y",
        Asset,
        "m",
        closed(-BODY),
        closed(BODY),
        "centre of mass, body y (left of the centre line)",
    )
    .or(0.0),
    p(
        "inertia.com_z",
        Asset,
        "m",
        closed(0.0),
        closed(BODY),
        "height of the centre of mass above the floor",
    )
    .or(0.0)
    .warn_outside(0.0, 1.0, "high for a small robot's centre of mass"),
    p(
        "wheels.wheel_inertia",
        Asset,
        "kg m²",
        closed(1e-9),
        closed(1e3),
        "spin inertia of one wheel",
    ),
    p(
        "wheels.caster_x",
        Asset,
        "m",
        closed(-BODY),
        closed(BODY),
        "caster position, body x",
    ),
    p(
        "wheels.caster_rolling_resistance",
        Asset,
        "",
        closed(0.0),
        closed(2.0),
        "the caster's rolling-resistance coefficient",
    ),
    p(
        "wheels.max_wheel_speed",
        Asset,
        "m/s",
        open(0.0),
        closed(SPEED),
        "per-wheel speed limit at the rim",
    )
    .warn_outside(0.0, 10.0, "fast for a small robot's wheels"),
    p(
        "motor.battery_voltage",
        Asset,
        "V",
        open(0.0),
        closed(1e4),
        "battery voltage, the limit of the commanded voltage",
    )
    .warn_outside(0.0, 60.0, "a high voltage for a small robot's battery"),
    p(
        "motor.resistance",
        Asset,
        "Ω",
        closed(1e-6),
        closed(1e6),
        "winding resistance",
    ),
    p(
        "motor.torque_constant",
        Asset,
        "N m/A",
        closed(1e-6),
        closed(100.0),
        "torque constant k_t (= back-EMF constant k_e in SI)",
    ),
    p(
        "motor.gear_ratio",
        Asset,
        "",
        closed(1e-2),
        closed(1e5),
        "gear ratio N, motor turns per wheel turn",
    ),
    p(
        "motor.gear_efficiency",
        Asset,
        "",
        closed(0.01),
        closed(1.0),
        "gearbox efficiency η (below 1 % a gearbox is locked: its 1/η backdrive factor no longer models it)",
    ),
    p(
        "motor.rotor_inertia",
        Asset,
        "kg m²",
        closed(0.0),
        closed(1e3),
        "rotor inertia, motor side",
    ),
    p(
        "motor.current_limit",
        Asset,
        "A",
        open(0.0),
        closed(1e5),
        "winding current limit",
    ),
    p(
        "motor.viscous_friction",
        Asset,
        "N m s/rad",
        closed(0.0),
        closed(1e3),
        "viscous drag at the wheel",
    )
    .or(0.0),
    p(
        "wheel_speed_loop.rate_hz",
        Asset,
        "Hz",
        closed(crate::model::clock::MIN_RATE_HZ),
        closed(1e6),
        "rate of the wheel-speed PI loop",
    )
    .or(defaults::WHEEL_SPEED_LOOP_RATE_HZ),
    p(
        "wheel_speed_loop.kp",
        Asset,
        "V/(rad/s)",
        closed(0.0),
        closed(1e6),
        "proportional gain of the wheel-speed loop",
    ),
    p(
        "wheel_speed_loop.ki",
        Asset,
        "V/rad",
        closed(0.0),
        closed(1e6),
        "integral gain of the wheel-speed loop",
    ),
    p(
        "wheel_speed_loop.encoder_ticks_per_rev",
        Asset,
        "",
        closed(1.0),
        closed(1e9),
        "encoder ticks per wheel revolution",
    )
    .whole(),
    p(
        "firmware.wheel_radius",
        Asset,
        "m",
        open(0.0),
        closed(5.0),
        "the nominal r the robot's firmware turns rim speeds into wheel set-points with",
    )
    .warn_outside(0.005, 0.5, LARGE_WHEEL),
    p(
        "firmware.wheel_separation",
        Asset,
        "m",
        open(0.0),
        closed(20.0),
        "the nominal B the robot's firmware splits a (v, ω) command with",
    )
    .warn_outside(0.02, 2.0, "a wide axle for a small robot"),
    p(
        "firmware.max_wheel_speed",
        Asset,
        "m/s",
        open(0.0),
        closed(SPEED),
        "the firmware's per-wheel rim-speed limit (each set-point clamped on its own)",
    )
    .warn_outside(0.0, 10.0, "fast for a small robot's wheels"),
    p(
        "firmware.max_acceleration",
        Asset,
        "m/s²",
        open(0.0),
        closed(1e4),
        "the firmware's rim acceleration limit of each wheel set-point",
    )
    .warn_outside(0.0, 100.0, "harder than a small robot's wheels can grip"),
    // --- the scenario ---
    p(
        "duration",
        Scen,
        "s",
        open(0.0),
        closed(DAY),
        "simulated time",
    ),
    p(
        "initial.x",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "initial x of P",
    ),
    p(
        "initial.y",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "initial y of P",
    ),
    p(
        "initial.psi",
        Scen,
        "rad",
        closed(-ANGLE),
        closed(ANGLE),
        "initial heading",
    ),
    p(
        "initial.theta",
        Scen,
        "",
        closed(-1e6),
        closed(1e6),
        "initial path parameter θ",
    )
    .or(0.0),
    p(
        "initial.omega_s",
        Scen,
        "1/s",
        closed(-1e3),
        closed(1e3),
        "initial ω_s of the speed assignment",
    )
    .or(0.0),
    p(
        "path.a",
        Scen,
        "m",
        closed(1e-3),
        closed(POS),
        "figure-eight or ellipse size a",
    ),
    p(
        "path.b",
        Scen,
        "m",
        closed(1e-3),
        closed(POS),
        "figure-eight or ellipse size b",
    ),
    p(
        "path.radius",
        Scen,
        "m",
        closed(1e-3),
        closed(POS),
        "circle radius",
    ),
    p(
        "path.center",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "centre of the path",
    ),
    p(
        "path.rotation",
        Scen,
        "rad",
        closed(-ANGLE),
        closed(ANGLE),
        "rotation of the ellipse",
    )
    .or(0.0),
    p(
        "path.start",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "start of the line",
    ),
    p(
        "path.heading",
        Scen,
        "rad",
        closed(-ANGLE),
        closed(ANGLE),
        "heading of the line",
    )
    .or(0.0),
    p(
        "path.waypoints",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "spline waypoints",
    ),
    p(
        "controller.gains.gamma",
        Scen,
        "1/m²",
        closed(1e-6),
        closed(1e6),
        "the maneuvering law's γ",
    ),
    p(
        "controller.gains.k1",
        Scen,
        "1/s",
        open(0.0),
        closed(1e4),
        "the maneuvering law's k₁",
    ),
    p(
        "controller.gains.k2",
        Scen,
        "1/s",
        open(0.0),
        closed(1e4),
        "the maneuvering law's k₂",
    ),
    p(
        "controller.gains.k3",
        Scen,
        "1/s",
        open(0.0),
        closed(1e4),
        "the maneuvering law's k₃",
    ),
    p(
        "controller.kanayama.k_x",
        Scen,
        "1/s",
        open(0.0),
        closed(1e4),
        "Kanayama's K_x",
    ),
    p(
        "controller.kanayama.k_y",
        Scen,
        "1/m²",
        open(0.0),
        closed(1e6),
        "Kanayama's K_y",
    ),
    p(
        "controller.kanayama.k_psi",
        Scen,
        "1/m",
        open(0.0),
        closed(1e4),
        "Kanayama's K_θ",
    ),
    p(
        "controller.pure_pursuit.lookahead",
        Scen,
        "m",
        open(0.0),
        closed(POS),
        "pure pursuit's look-ahead L",
    ),
    p(
        "controller.pure_pursuit.min_radius",
        Scen,
        "m",
        open(0.0),
        closed(POS),
        "Nav2's regulated_linear_scaling_min_radius",
    ),
    p(
        "controller.pure_pursuit.min_speed",
        Scen,
        "m/s",
        closed(0.0),
        closed(SPEED),
        "Nav2's regulated_linear_scaling_min_speed",
    ),
    p(
        "controller.samson.k_d",
        Scen,
        "1/m²",
        open(0.0),
        closed(1e6),
        "Samson's lateral gain",
    ),
    p(
        "controller.samson.k_psi",
        Scen,
        "1/m",
        open(0.0),
        closed(1e4),
        "Samson's heading gain",
    ),
    p(
        "controller.speed",
        Scen,
        "m/s",
        closed(-SPEED),
        closed(SPEED),
        "desired speed v_d along the path",
    )
    .warn_outside(-10.0, 10.0, "fast for a small robot"),
    p(
        "controller.speed.t",
        Scen,
        "s",
        closed(-DAY),
        closed(DAY),
        "time of a v_d point",
    ),
    p(
        "controller.rate_hz",
        Scen,
        "Hz",
        closed(crate::model::clock::MIN_RATE_HZ),
        closed(1e6),
        "controller rate",
    )
    .or(defaults::CONTROLLER_RATE_HZ),
    p(
        "controller.wheel_radius",
        Scen,
        "m",
        open(0.0),
        closed(5.0),
        "the r the controller assumes in eq. 39",
    ),
    p(
        "controller.wheel_separation",
        Scen,
        "m",
        open(0.0),
        closed(20.0),
        "the B the controller assumes in eq. 39",
    ),
    p(
        "robot.wheel_radius",
        Scen,
        "m",
        open(0.0),
        closed(5.0),
        "override of the physical wheels' radius",
    )
    .warn_outside(0.0, 0.5, LARGE_WHEEL),
    p(
        "robot.wheel_radius_left",
        Scen,
        "m",
        open(0.0),
        closed(5.0),
        "override of the left wheel's radius",
    )
    .warn_outside(0.0, 0.5, LARGE_WHEEL),
    p(
        "robot.wheel_radius_right",
        Scen,
        "m",
        open(0.0),
        closed(5.0),
        "override of the right wheel's radius",
    )
    .warn_outside(0.0, 0.5, LARGE_WHEEL),
    p(
        "robot.wheel_separation",
        Scen,
        "m",
        open(0.0),
        closed(20.0),
        "override of the physical wheel separation",
    ),
    p(
        "robot.mass",
        Scen,
        "kg",
        open(0.0),
        closed(1e5),
        "override of the robot's mass",
    )
    .warn_outside(0.0, 100.0, HEAVY),
    p(
        "robot.payload",
        Scen,
        "kg",
        closed(0.0),
        closed(1e5),
        "a point mass carried on the centre line",
    )
    .or(0.0)
    .warn_outside(0.0, 100.0, HEAVY),
    p(
        "robot.payload_x",
        Scen,
        "m",
        closed(-BODY),
        closed(BODY),
        "the payload's body x",
    )
    .or(0.0),
    p(
        "robot.payload_z",
        Scen,
        "m",
        closed(0.0),
        closed(BODY),
        "the payload's height",
    ),
    p(
        "sensor.rate_hz",
        Scen,
        "Hz",
        closed(crate::model::clock::MIN_RATE_HZ),
        closed(1e6),
        "pose sensor frame rate",
    )
    .or(defaults::SENSOR_RATE_HZ),
    p(
        "sensor.latency",
        Scen,
        "s",
        closed(0.0),
        closed(1.0),
        "delay of the measurement",
    )
    .or(0.0),
    p(
        "sensor.noise_xy",
        Scen,
        "m",
        closed(0.0),
        closed(100.0),
        "standard deviation of the position noise",
    )
    .or(0.0)
    .warn_outside(
        0.0,
        1.0,
        "a lot of position noise for a motion-capture system",
    ),
    p(
        "sensor.noise_psi",
        Scen,
        "rad",
        closed(0.0),
        closed(10.0),
        "standard deviation of the heading noise",
    )
    .or(0.0),
    p(
        "physics.dt",
        Scen,
        "s",
        closed(1e-5),
        closed(0.01),
        "physics step",
    )
    .or(defaults::PHYSICS_DT),
    p(
        "physics.friction",
        Scen,
        "",
        closed(0.0),
        closed(10.0),
        "wheel–floor friction coefficient μ",
    )
    .or(defaults::FRICTION)
    .zero_or_at_least(1e-4)
    .warn_outside(0.0, 2.0, "more grip than rubber on any floor"),
    p(
        "physics.gravity",
        Scen,
        "m/s²",
        closed(0.1),
        closed(1e3),
        "gravity",
    )
    .or(defaults::GRAVITY)
    .warn_outside(1.0, 30.0, "far from Earth's 9.81 m/s²"),
    p(
        "arena.obstacles.center",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "centre of an obstacle",
    ),
    p(
        "arena.obstacles.size",
        Scen,
        "m",
        open(0.0),
        closed(1e3),
        "size of a rectangular obstacle",
    ),
    p(
        "arena.obstacles.angle",
        Scen,
        "rad",
        closed(-ANGLE),
        closed(ANGLE),
        "rotation of a rectangular obstacle",
    )
    .or(0.0),
    p(
        "arena.obstacles.radius",
        Scen,
        "m",
        open(0.0),
        closed(1e3),
        "radius of a round obstacle",
    ),
    p(
        "arena.obstacles.points",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "vertices of a polygonal obstacle",
    ),
    p(
        "monte_carlo.seeds",
        Scen,
        "",
        closed(1.0),
        closed(1e6),
        "seeds of a noisy scenario in validate and compare",
    )
    .whole(),
    p(
        "commands.rate_hz",
        Scen,
        "Hz",
        closed(crate::model::clock::MIN_RATE_HZ),
        closed(1e6),
        "how often an open-loop schedule is sent",
    )
    .or(defaults::COMMANDS_RATE_HZ),
    p(
        "commands.t",
        Scen,
        "s",
        closed(-DAY),
        closed(DAY),
        "time of a schedule point",
    ),
    p(
        "commands.wheels",
        Scen,
        "rad/s",
        closed(-WHEEL_SPEED),
        closed(WHEEL_SPEED),
        "a wheel set-point of the schedule",
    ),
    p(
        "commands.twist.v",
        Scen,
        "m/s",
        closed(-SPEED),
        closed(SPEED),
        "a v of the schedule",
    ),
    p(
        "commands.twist.omega",
        Scen,
        "rad/s",
        closed(-YAW_RATE),
        closed(YAW_RATE),
        "an ω of the schedule",
    ),
    p(
        "log.max_gap",
        Scen,
        "s",
        open(0.0),
        closed(MAX_GAP),
        "the longest gap allowed in a log's series",
    ),
    // --- a fleet's coordination (`[coordination]`, `[[robots]]`) ---
    p(
        "coordination.k_c",
        Scen,
        "1/s",
        closed(0.0),
        closed(1e3),
        "gain k_c of the synchronisation term u_c = −k_c Σ a_ij (θ_i − θ_j) on the normalised path parameter (0: no coordination)",
    )
    .warn_outside(0.0, 10.0, "a stiff coupling for a robot's path speed"),
    p(
        "coordination.links.rate",
        Scen,
        "Hz",
        open(0.0),
        closed(1e6),
        "messages per second each robot sends each neighbour",
    ),
    p(
        "coordination.links.delay",
        Scen,
        "s",
        closed(0.0),
        closed(DAY),
        "delay τ from a message's sending to its delivery",
    )
    .warn_outside(0.0, 10.0, "a long delay for a radio link"),
    p(
        "coordination.links.drop_probability",
        Scen,
        "",
        closed(0.0),
        closed(1.0),
        "probability that a message is lost, each independently (seeded by coordination.links.seed)",
    ),
    p(
        "coordination.links.outages",
        Scen,
        "s",
        closed(0.0),
        closed(DAY),
        "windows [start, end) during which every link delivers nothing",
    ),
    p(
        "robots.slot.offset",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "a formation slot's lateral offset from the shared path, positive to its left",
    ),
    p(
        "robots.slot.shift",
        Scen,
        "m",
        closed(-POS),
        closed(POS),
        "a formation slot's shift along the shared path, positive ahead",
    ),
    p(
        "log.command_wheel_radius",
        Scen,
        "m",
        open(0.0),
        closed(5.0),
        "the r the robot's driver converts commands with",
    ),
    p(
        "log.command_wheel_separation",
        Scen,
        "m",
        open(0.0),
        closed(20.0),
        "the B the robot's driver converts commands with",
    ),
];

/// A scenario's keys that are not numbers (so not in [`PARAMS`]), which a
/// sweep may still set.
pub const OTHER_SCENARIO_KEYS: &[&str] = &[
    "name",
    "description",
    "seed",
    "tags",
    "path.kind",
    "path.closed",
    "controller.kind",
    "controller.pure_pursuit.regulate",
    "physics.contact_model",
    "robot.asset",
    "log.pose_topic",
    "log.command_topic",
    "log.receive_time",
    "log.start",
    "coordination.graph",
    "coordination.placement",
    "coordination.links.seed",
    "robots.name",
    "robots.asset",
];

/// Every key a scenario file may hold (schedule columns and array-element
/// keys as the registry writes them).
pub fn scenario_keys() -> Vec<&'static str> {
    PARAMS
        .iter()
        .filter(|p| p.home == Home::Scenario)
        .map(|p| p.key)
        .chain(OTHER_SCENARIO_KEYS.iter().copied())
        .collect()
}

/// The registry entry of `key` (array indices dropped: `arena.obstacles[2].radius`
/// is `arena.obstacles.radius`).
pub fn find(key: &str) -> Option<&'static Param> {
    let plain = strip_indices(key);
    PARAMS.iter().find(|p| p.key == plain)
}

/// `a.b[3].c[0]` → `a.b.c`.
pub fn strip_indices(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut depth = 0usize;
    for ch in key.chars() {
        match ch {
            '[' => depth += 1,
            ']' => depth = depth.saturating_sub(1),
            _ if depth == 0 => out.push(ch),
            _ => {}
        }
    }
    out
}

impl Checker<'_> {
    /// `v` checked against the hard range of `key`'s registry entry (the key
    /// as the error names it, indices included). A key the registry does not
    /// hold is a programming error, caught by the registry's tests.
    pub fn param(&self, key: &str, v: f64) -> Result<f64, ConfigError> {
        match find(key).and_then(|p| p.refuse(v)) {
            Some(reason) => Err(self.err(key, reason)),
            None => Ok(v),
        }
    }

    /// `v` checked against `registry_key`'s hard range, the error naming
    /// `shown` (a command-line flag such as `--duration`).
    pub fn param_as(&self, shown: &str, registry_key: &str, v: f64) -> Result<f64, ConfigError> {
        match find(registry_key).and_then(|p| p.refuse(v)) {
            Some(reason) => Err(self.err(shown, reason)),
            None => Ok(v),
        }
    }

    /// Push a warning when `v` is outside `key`'s plausible range.
    pub fn plausible(&self, out: &mut Vec<ConfigWarning>, key: &str, v: f64) {
        let Some(param) = find(key) else { return };
        let Some((lo, hi, why)) = param.plausible else {
            return;
        };
        let u = if param.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", param.unit)
        };
        let side = if v > hi {
            format!("above {}{u}", fmt_value(hi))
        } else if v < lo {
            format!("below {}{u}", fmt_value(lo))
        } else {
            return;
        };
        out.push(ConfigWarning {
            file: self.file.to_path_buf(),
            key: key.to_string(),
            reason: format!(
                "{}{u} is {why} ({side}); the run goes on with it",
                fmt_value(v)
            ),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_unique_and_its_ranges_are_ordered() {
        for (i, a) in PARAMS.iter().enumerate() {
            assert!(
                PARAMS[i + 1..].iter().all(|b| b.key != a.key),
                "{} twice",
                a.key
            );
            assert!(a.min.value < a.max.value, "{}", a.key);
            assert!(!a.doc.is_empty(), "{}", a.key);
            if let Some((lo, hi, _)) = a.plausible {
                assert!(lo < hi, "{}", a.key);
                assert!(
                    lo >= a.min.value && hi <= a.max.value,
                    "{}: plausible inside hard",
                    a.key
                );
            }
        }
    }

    #[test]
    fn every_default_is_a_value_its_key_takes() {
        let with: Vec<&Param> = PARAMS.iter().filter(|p| p.default.is_some()).collect();
        assert!(with.len() >= 20, "{} defaults", with.len());
        for p in with {
            let d = p.default.unwrap();
            assert_eq!(p.refuse(d), None, "{}: default {d}", p.key);
        }
        assert_eq!(
            find("physics.friction").unwrap().default,
            Some(defaults::FRICTION)
        );
    }

    #[test]
    fn a_scenario_key_says_where_it_goes_and_an_asset_key_does_not() {
        assert_eq!(
            find("sensor.latency").unwrap().scenario_setting(0.01234),
            Some("set `[sensor] latency = 0.0123` in your scenario (not an asset key)".into())
        );
        assert_eq!(
            find("duration").unwrap().scenario_setting(12.0),
            Some("set `duration = 12.0000` in your scenario (not an asset key)".into())
        );
        assert_eq!(
            find("motor.resistance").unwrap().scenario_setting(1.0),
            None
        );
    }

    #[test]
    fn refusals_name_the_bound_in_plain_numbers() {
        let r = find("geometry.wheel_radius").unwrap();
        assert_eq!(r.refuse(0.05), None);
        assert_eq!(r.refuse(5.0), None);
        assert_eq!(r.refuse(-1.0).unwrap(), "must be > 0, got -1");
        let big = r.refuse(1e308).unwrap();
        assert!(big.contains("≤ 5 m") && big.ends_with("got 1e308"), "{big}");
        assert!(r.refuse(f64::NAN).unwrap().contains("finite"));
        let tiny = find("inertia.yaw_inertia").unwrap().refuse(1e-308).unwrap();
        assert!(
            tiny.contains("≥ 1e-7 kg m²") && tiny.ends_with("got 1e-308"),
            "{tiny}"
        );
        let ticks = find("wheel_speed_loop.encoder_ticks_per_rev").unwrap();
        assert!(ticks.refuse(2.5).unwrap().contains("whole number"));
    }

    #[test]
    fn indices_are_dropped_to_find_a_key() {
        assert_eq!(
            strip_indices("arena.obstacles[12].center[1]"),
            "arena.obstacles.center"
        );
        assert!(find("arena.obstacles[3].radius").is_some());
        assert!(find("no.such.key").is_none());
    }
}
