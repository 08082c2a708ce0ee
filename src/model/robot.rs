//! The robot asset: geometry, inertia, wheels, motors and the wheel-speed
//! inner loop of a (2,0) robot, read from a TOML file in `assets/`.
//!
//! Every numeric parameter may carry a provenance string in the section's
//! `provenance` table (`measured`, `sourced: …` or `estimated: …`), so that a
//! user can see which numbers to replace with measurements of their own robot.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Checker, ConfigError, ConfigWarning, parse_toml};

/// Geometry of the chassis and drive axle, body frame (REP 103): x forward
/// from the axle midpoint P, y left.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Wheel radius r \[m\] (ros2_controllers `wheel_radius`), of both wheels
    /// unless `wheel_radius_left` / `wheel_radius_right` say otherwise.
    pub wheel_radius: f64,
    /// Radius of the left wheel \[m\], if it differs from `wheel_radius`
    /// (unequal wheels: UMBmark's diameter ratio E_d = r_R / r_L).
    #[serde(default)]
    pub wheel_radius_left: Option<f64>,
    /// Radius of the right wheel \[m\], if it differs from `wheel_radius`.
    #[serde(default)]
    pub wheel_radius_right: Option<f64>,
    /// Distance B between the wheel contact points \[m\] (ros2_controllers `wheel_separation`).
    pub wheel_separation: f64,
    /// Footprint length, nose to tail \[m\].
    pub length: f64,
    /// Footprint width, wheels included \[m\].
    pub width: f64,
    /// Distance from the axle forward to the nose \[m\].
    pub axle_to_nose: f64,
    /// Chassis height \[m\] (display only).
    #[serde(default = "default_height")]
    pub height: f64,
    #[serde(default)]
    pub provenance: BTreeMap<String, String>,
}

fn default_height() -> f64 {
    crate::model::registry::defaults::GEOMETRY_HEIGHT
}

impl Geometry {
    /// `[left, right]` wheel radii \[m\]: each wheel's own key, else `wheel_radius`.
    pub fn wheel_radii(&self) -> [f64; 2] {
        [
            self.wheel_radius_left.unwrap_or(self.wheel_radius),
            self.wheel_radius_right.unwrap_or(self.wheel_radius),
        ]
    }
}

/// Mass properties of the whole robot.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Inertia {
    /// Total mass \[kg\].
    pub mass: f64,
    /// Yaw moment of inertia about the centre of mass [kg m²].
    pub yaw_inertia: f64,
    /// Centre of mass in the body frame, x forward of the axle \[m\] (negative: behind).
    pub com_x: f64,
    /// Centre of mass in the body frame, y left of the centre line \[m\].
    #[serde(default)]
    pub com_y: f64,
    /// Height of the centre of mass above the floor \[m\]; 0 keeps the wheel
    /// loads at their static values whatever the acceleration.
    #[serde(default)]
    pub com_z: f64,
    #[serde(default)]
    pub provenance: BTreeMap<String, String>,
}

/// The driven wheels and the passive caster/skid.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Wheels {
    /// Spin inertia of one wheel about its axle, without the motor [kg m²].
    pub wheel_inertia: f64,
    /// Caster/skid contact, body-frame x \[m\] (negative: behind the axle).
    pub caster_x: f64,
    /// Rolling-resistance coefficient of the caster (force = c · normal load).
    pub caster_rolling_resistance: f64,
    /// Per-wheel speed limit at the rim [m/s]; set-points are clamped to it.
    pub max_wheel_speed: f64,
    #[serde(default)]
    pub provenance: BTreeMap<String, String>,
}

/// One DC gearmotor (both wheels use the same model).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Battery voltage, the limit of the commanded voltage \[V\].
    pub battery_voltage: f64,
    /// Winding resistance \[Ω\].
    pub resistance: f64,
    /// Torque constant k_t [N m/A]; the back-EMF constant k_e [V s/rad] equals it in SI.
    pub torque_constant: f64,
    /// Gear ratio N (motor turns per wheel turn).
    pub gear_ratio: f64,
    /// Gearbox efficiency η from 0.01 to 1.
    pub gear_efficiency: f64,
    /// Rotor inertia, motor side [kg m²]; reflected to the wheel as N² J.
    pub rotor_inertia: f64,
    /// Optional winding current limit \[A\].
    #[serde(default)]
    pub current_limit: Option<f64>,
    /// Viscous friction at the wheel [N m s/rad].
    #[serde(default)]
    pub viscous_friction: f64,
    #[serde(default)]
    pub provenance: BTreeMap<String, String>,
}

/// The wheel-speed inner loop on the motor module.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct WheelSpeedLoop {
    /// Loop rate \[Hz\].
    #[serde(default = "default_loop_rate")]
    pub rate_hz: f64,
    /// Proportional gain [V per rad/s].
    pub kp: f64,
    /// Integral gain [V per rad].
    pub ki: f64,
    /// Add the back-EMF voltage of the set-point as feed-forward.
    #[serde(default = "default_true")]
    pub feedforward: bool,
    /// Encoder ticks per wheel revolution; absent: an ideal encoder.
    #[serde(default)]
    pub encoder_ticks_per_rev: Option<u32>,
    #[serde(default)]
    pub provenance: BTreeMap<String, String>,
}

fn default_loop_rate() -> f64 {
    crate::model::registry::defaults::WHEEL_SPEED_LOOP_RATE_HZ
}
fn default_true() -> bool {
    true
}

/// A robot asset file.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    pub name: String,
    pub geometry: Geometry,
    pub inertia: Inertia,
    pub wheels: Wheels,
    pub motor: Motor,
    pub wheel_speed_loop: WheelSpeedLoop,
    /// `[firmware]`: the robot's own (v, ω) → set-point conversion with its
    /// nominal r and B, its limits and ramp; absent: the commands' wheel
    /// set-points reach the speed loop as they are (the Garcia).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub firmware: Option<crate::model::firmware::Firmware>,
    /// The file it was read from (not part of the TOML).
    #[serde(skip)]
    pub source: PathBuf,
}

/// The parameters of each asset table that a provenance entry may name.
const PROVENANCE_FIELDS: [(&str, &[&str]); 5] = [
    (
        "geometry",
        &[
            "wheel_radius",
            "wheel_radius_left",
            "wheel_radius_right",
            "wheel_separation",
            "length",
            "width",
            "axle_to_nose",
            "height",
        ],
    ),
    (
        "inertia",
        &["mass", "yaw_inertia", "com_x", "com_y", "com_z"],
    ),
    (
        "wheels",
        &[
            "wheel_inertia",
            "caster_x",
            "caster_rolling_resistance",
            "max_wheel_speed",
        ],
    ),
    (
        "motor",
        &[
            "battery_voltage",
            "resistance",
            "torque_constant",
            "gear_ratio",
            "gear_efficiency",
            "rotor_inertia",
            "current_limit",
            "viscous_friction",
        ],
    ),
    (
        "wheel_speed_loop",
        &[
            "rate_hz",
            "kp",
            "ki",
            "feedforward",
            "encoder_ticks_per_rev",
        ],
    ),
];

/// The 1σ uncertainty that the provenance string `text` of registry key
/// `key` states: its last `± σ unit` (`"sourced: datasheet, ± 0.0005 m"`,
/// as a calibrated asset writes it), σ one standard deviation in the
/// registry's unit of the key (none for a pure number). `Ok(None)` when the
/// string states none or `± unknown`; the reason in words when σ is not a
/// number, not finite, negative, larger than the key's whole hard range, or
/// in another unit.
pub fn stated_uncertainty(key: &str, text: &str) -> Result<Option<f64>, String> {
    let Some(at) = text.rfind('±') else {
        return Ok(None);
    };
    let rest = text[at + '±'.len_utf8()..].trim();
    if rest == "unknown" {
        return Ok(None);
    }
    let (number, unit) = rest.split_once(char::is_whitespace).unwrap_or((rest, ""));
    let (unit, param) = (unit.trim(), crate::model::registry::find(key));
    let want = param.map_or("", |p| p.unit);
    let example = if want.is_empty() {
        String::new()
    } else {
        format!(" {want}")
    };
    let sigma: f64 = number.parse().map_err(|_| {
        format!(
            "the uncertainty after `±` must be a number in the key's unit \
             (`± 0.01{example}`), got `± {rest}`"
        )
    })?;
    if !(sigma.is_finite() && sigma >= 0.0) {
        return Err(format!(
            "the uncertainty `± {rest}` must be a finite number ≥ 0 (one standard deviation)"
        ));
    }
    if unit != want {
        return Err(if want.is_empty() {
            format!("the uncertainty `± {rest}` of a pure number takes no unit")
        } else {
            format!("the uncertainty `± {rest}` must be in {want}, the registry's unit of the key")
        });
    }
    if let Some(p) = param
        && sigma > p.max.value - p.min.value
    {
        return Err(format!(
            "the uncertainty `± {rest}` is wider than every value the key can take ({}{example})",
            p.range_text()
        ));
    }
    Ok(Some(sigma))
}

/// One provenance entry `k = v` of `[section.provenance]`: it names a
/// parameter of the table and says where the value comes from.
fn check_provenance(
    c: &Checker<'_>,
    section: &str,
    fields: &[&str],
    k: &str,
    v: &str,
) -> Result<(), ConfigError> {
    let key = format!("{section}.provenance.{k}");
    if !fields.contains(&k) {
        return Err(c.err(&key, format!("`{k}` is not a parameter of [{section}]")));
    }
    // "measured" alone, or with its details and tolerance ("measured: caliper, ± 0.0002 m").
    let measured = v
        .strip_prefix("measured")
        .is_some_and(|rest| rest.is_empty() || rest.starts_with([':', ',']));
    let ok = measured
        || v.starts_with("sourced:")
        || v.starts_with("estimated:")
        || v.starts_with("calibrated:");
    if !ok {
        return Err(c.err(
            &key,
            "must be \"measured\", \"sourced: …\", \"estimated: …\" or \"calibrated: …\"",
        ));
    }
    stated_uncertainty(&format!("{section}.{k}"), v).map_err(|r| c.err(&key, r))?;
    Ok(())
}

impl Robot {
    /// Read and validate a robot asset.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            ConfigError::new(path, "<file>", format!("cannot read robot asset: {e}"))
        })?;
        Self::from_toml(path, &text)
    }

    /// Parse and validate a robot asset from text; `path` names it in errors.
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, ConfigError> {
        let mut robot: Robot = parse_toml(path, text)?;
        robot.source = path.to_path_buf();
        robot.validate()?;
        Ok(robot)
    }

    /// Build and validate a robot asset from its parsed table (a scenario
    /// document's); `text`, the file as read while the table is unedited,
    /// places a type error on its line (see [`crate::error::from_table`]).
    pub fn from_table(
        path: &Path,
        table: &toml::Table,
        text: Option<&str>,
    ) -> Result<Self, ConfigError> {
        let mut robot: Robot = crate::error::from_table(path, table, text)?;
        robot.source = path.to_path_buf();
        robot.validate()?;
        Ok(robot)
    }

    /// The Garcia asset shipped with the crate (`assets/garcia.toml`).
    pub fn garcia() -> Self {
        let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/garcia.toml"));
        Self::from_toml(path, include_str!("../../assets/garcia.toml"))
            .expect("the shipped Garcia asset is valid")
    }

    /// Check every value; the first problem is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = Checker::new(&self.source);
        // The hard ranges of the registry first: no robot has a 1e308 m wheel,
        // and the solvers are only sure to finish inside them.
        for (key, v) in self.values() {
            c.param(key, v)?;
        }
        self.validate_geometry(&c)?;
        self.validate_mass_and_wheels(&c)?;
        self.validate_statics(&c)?;
        self.validate_motor(&c)?;
        self.validate_speed_loop(&c)?;
        if let Some(f) = &self.firmware {
            f.validate(&c)?;
        }
        self.validate_provenance(&c)
    }

    /// `[geometry]`: sizes positive, the nose on the footprint, the wheels
    /// inside its width.
    fn validate_geometry(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        let g = &self.geometry;
        c.positive("geometry.wheel_radius", g.wheel_radius)?;
        if let Some(r) = g.wheel_radius_left {
            c.positive("geometry.wheel_radius_left", r)?;
        }
        if let Some(r) = g.wheel_radius_right {
            c.positive("geometry.wheel_radius_right", r)?;
        }
        c.positive("geometry.wheel_separation", g.wheel_separation)?;
        c.positive("geometry.length", g.length)?;
        c.positive("geometry.width", g.width)?;
        c.positive("geometry.height", g.height)?;
        c.finite("geometry.axle_to_nose", g.axle_to_nose)?;
        if !(0.0..g.length).contains(&g.axle_to_nose) {
            return Err(c.err(
                "geometry.axle_to_nose",
                format!(
                    "must lie in [0, length = {}), got {}",
                    g.length, g.axle_to_nose
                ),
            ));
        }
        if g.wheel_separation > g.width {
            return Err(c.err(
                "geometry.wheel_separation",
                format!(
                    "{} is wider than the footprint width {}",
                    g.wheel_separation, g.width
                ),
            ));
        }
        Ok(())
    }

    /// `[inertia]` and `[wheels]`, each value on its own.
    fn validate_mass_and_wheels(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        let m = &self.inertia;
        c.positive("inertia.mass", m.mass)?;
        c.positive("inertia.yaw_inertia", m.yaw_inertia)?;
        c.finite("inertia.com_x", m.com_x)?;
        c.finite("inertia.com_y", m.com_y)?;
        c.non_negative("inertia.com_z", m.com_z)?;
        let w = &self.wheels;
        c.positive("wheels.wheel_inertia", w.wheel_inertia)?;
        c.finite("wheels.caster_x", w.caster_x)?;
        if w.caster_x.abs() < 1e-3 {
            return Err(c.err(
                "wheels.caster_x",
                "the caster must sit off the axle, or the weight split is undefined",
            ));
        }
        c.non_negative(
            "wheels.caster_rolling_resistance",
            w.caster_rolling_resistance,
        )?;
        c.positive("wheels.max_wheel_speed", w.max_wheel_speed)?;
        Ok(())
    }

    /// Statics of the tripod (wheels at x = 0, y = ±B/2, caster at x_c):
    /// the caster carries m g x/x_c and the wheels (m g − N_c)/2 ± m g y/B;
    /// a negative one means the robot tips over at rest.
    fn validate_statics(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        let (g, m, w) = (&self.geometry, &self.inertia, &self.wheels);
        let caster_share = m.com_x / w.caster_x;
        let half = (1.0 - caster_share) / 2.0;
        let side = m.com_y / g.wheel_separation;
        if caster_share < 0.0 || half - side.abs() < 0.0 {
            let key = if caster_share < 0.0 || half < 0.0 {
                "inertia.com_x"
            } else {
                "inertia.com_y"
            };
            return Err(c.err(
                key,
                format!(
                    "the centre of mass ({}, {}) lies outside the support triangle of the wheels \
                     (0, ±{}) and the caster ({}, 0): the robot would tip over at rest",
                    crate::error::fmt_value(m.com_x),
                    crate::error::fmt_value(m.com_y),
                    g.wheel_separation / 2.0,
                    w.caster_x
                ),
            ));
        }
        Ok(())
    }

    /// `[motor]`: the constants positive, the gear efficiency from 0.01 to 1.
    fn validate_motor(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        let mo = &self.motor;
        c.positive("motor.battery_voltage", mo.battery_voltage)?;
        c.positive("motor.resistance", mo.resistance)?;
        c.positive("motor.torque_constant", mo.torque_constant)?;
        c.positive("motor.gear_ratio", mo.gear_ratio)?;
        c.finite("motor.gear_efficiency", mo.gear_efficiency)?;
        // Below 1 % a gearbox is self-locking: the 1/η factor of the wheel
        // driving the motor then reaches 1e300 and the step is no longer
        // finite (a 1e-300 efficiency gave a NaN motor work).
        if !(mo.gear_efficiency >= 0.01 && mo.gear_efficiency <= 1.0) {
            return Err(c.err(
                "motor.gear_efficiency",
                format!(
                    "must be from 0.01 to 1 (a gearbox that passes less than 1 % is locked), got {}",
                    mo.gear_efficiency
                ),
            ));
        }
        c.non_negative("motor.rotor_inertia", mo.rotor_inertia)?;
        c.non_negative("motor.viscous_friction", mo.viscous_friction)?;
        if let Some(i) = mo.current_limit {
            c.positive("motor.current_limit", i)?;
        }
        Ok(())
    }

    /// `[wheel_speed_loop]`: a rate, gains not negative, something on, and
    /// an encoder with ticks if it has a count.
    fn validate_speed_loop(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        let l = &self.wheel_speed_loop;
        c.positive("wheel_speed_loop.rate_hz", l.rate_hz)?;
        c.non_negative("wheel_speed_loop.kp", l.kp)?;
        c.non_negative("wheel_speed_loop.ki", l.ki)?;
        if l.kp == 0.0 && l.ki == 0.0 && !l.feedforward {
            return Err(c.err("wheel_speed_loop", "kp, ki and feedforward are all off"));
        }
        if l.encoder_ticks_per_rev == Some(0) {
            return Err(c.err("wheel_speed_loop.encoder_ticks_per_rev", "must be > 0"));
        }
        Ok(())
    }

    /// Every numeric parameter under its registry key (`crate::model::registry`);
    /// optional ones only when given.
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let (g, m, w, mo, l) = (
            &self.geometry,
            &self.inertia,
            &self.wheels,
            &self.motor,
            &self.wheel_speed_loop,
        );
        let mut out = vec![
            ("geometry.wheel_radius", g.wheel_radius),
            ("geometry.wheel_separation", g.wheel_separation),
            ("geometry.length", g.length),
            ("geometry.width", g.width),
            ("geometry.axle_to_nose", g.axle_to_nose),
            ("geometry.height", g.height),
            ("inertia.mass", m.mass),
            ("inertia.yaw_inertia", m.yaw_inertia),
            ("inertia.com_x", m.com_x),
            ("inertia.com_y", m.com_y),
            ("inertia.com_z", m.com_z),
            ("wheels.wheel_inertia", w.wheel_inertia),
            ("wheels.caster_x", w.caster_x),
            (
                "wheels.caster_rolling_resistance",
                w.caster_rolling_resistance,
            ),
            ("wheels.max_wheel_speed", w.max_wheel_speed),
            ("motor.battery_voltage", mo.battery_voltage),
            ("motor.resistance", mo.resistance),
            ("motor.torque_constant", mo.torque_constant),
            ("motor.gear_ratio", mo.gear_ratio),
            ("motor.gear_efficiency", mo.gear_efficiency),
            ("motor.rotor_inertia", mo.rotor_inertia),
            ("motor.viscous_friction", mo.viscous_friction),
            ("wheel_speed_loop.rate_hz", l.rate_hz),
            ("wheel_speed_loop.kp", l.kp),
            ("wheel_speed_loop.ki", l.ki),
        ];
        let optional = [
            ("geometry.wheel_radius_left", g.wheel_radius_left),
            ("geometry.wheel_radius_right", g.wheel_radius_right),
            ("motor.current_limit", mo.current_limit),
            (
                "wheel_speed_loop.encoder_ticks_per_rev",
                l.encoder_ticks_per_rev.map(f64::from),
            ),
        ];
        out.extend(optional.into_iter().filter_map(|(k, v)| v.map(|v| (k, v))));
        out.extend(self.firmware.iter().flat_map(|f| f.values()));
        out
    }

    /// The provenance table of each asset table of [`PROVENANCE_FIELDS`], in its order.
    fn provenance_tables(&self) -> [&BTreeMap<String, String>; 5] {
        [
            &self.geometry.provenance,
            &self.inertia.provenance,
            &self.wheels.provenance,
            &self.motor.provenance,
            &self.wheel_speed_loop.provenance,
        ]
    }

    fn validate_provenance(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        let no_provenance = BTreeMap::new();
        let firmware = (
            "firmware",
            &crate::model::firmware::FIELDS[..],
            self.firmware
                .as_ref()
                .map_or(&no_provenance, |f| &f.provenance),
        );
        let tables = PROVENANCE_FIELDS
            .iter()
            .zip(self.provenance_tables())
            .map(|(&(section, fields), prov)| (section, fields, prov))
            .chain([firmware]);
        for (section, fields, prov) in tables {
            for (k, v) in prov {
                check_provenance(c, section, fields, k, v)?;
                let full = format!("{section}.{k}");
                if stated_uncertainty(&full, v).ok().flatten().is_none() {
                    continue;
                }
                // An optional value left unset (or unset by a scenario, as
                // an ideal encoder is) keeps its σ unused.
                if crate::model::registry::find(&full).is_none() {
                    let why = "states an uncertainty, but the parameter is not a number";
                    return Err(c.err(&format!("{section}.provenance.{k}"), why));
                }
            }
        }
        Ok(())
    }

    /// The provenance string of registry key `key` (`motor.resistance`), if the asset gives one.
    pub fn provenance(&self, key: &str) -> Option<&str> {
        let (section, leaf) = key.split_once('.')?;
        let table = match section {
            "firmware" => &self.firmware.as_ref()?.provenance,
            _ => {
                let i = PROVENANCE_FIELDS.iter().position(|(s, _)| *s == section)?;
                self.provenance_tables()[i]
            }
        };
        table.get(leaf).map(String::as_str)
    }

    /// The 1σ uncertainty of `key` that its provenance states (`± σ unit`,
    /// see [`stated_uncertainty`]); `None` when it states none.
    pub fn uncertainty(&self, key: &str) -> Option<f64> {
        stated_uncertainty(key, self.provenance(key)?)
            .ok()
            .flatten()
    }

    /// The value of registry key `key` ([`Robot::values`]); a wheel's own
    /// radius falls back to `wheel_radius`, as [`Geometry::wheel_radii`] does.
    pub fn value(&self, key: &str) -> Option<f64> {
        match key {
            "geometry.wheel_radius_left" => Some(self.wheel_radii()[0]),
            "geometry.wheel_radius_right" => Some(self.wheel_radii()[1]),
            _ => self
                .values()
                .into_iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| v),
        }
    }

    /// Set registry key `key` to `v`, unchecked (call [`Robot::validate`]);
    /// false for a key the asset does not hold as a number (a count, an
    /// unset optional value other than a wheel's own radius).
    pub fn set_value(&mut self, key: &str, v: f64) -> bool {
        match key {
            "geometry.wheel_radius_left" => self.geometry.wheel_radius_left = Some(v),
            "geometry.wheel_radius_right" => self.geometry.wheel_radius_right = Some(v),
            _ => match self.field_mut(key) {
                Some(f) => *f = v,
                None => return false,
            },
        }
        true
    }

    /// The field of a numeric key that is always (or, optional, now) set.
    fn field_mut(&mut self, key: &str) -> Option<&mut f64> {
        let (g, m, w, mo, l) = (
            &mut self.geometry,
            &mut self.inertia,
            &mut self.wheels,
            &mut self.motor,
            &mut self.wheel_speed_loop,
        );
        Some(match key.split_once('.')? {
            ("geometry", "wheel_radius") => &mut g.wheel_radius,
            ("geometry", "wheel_separation") => &mut g.wheel_separation,
            ("geometry", "length") => &mut g.length,
            ("geometry", "width") => &mut g.width,
            ("geometry", "axle_to_nose") => &mut g.axle_to_nose,
            ("geometry", "height") => &mut g.height,
            ("inertia", "mass") => &mut m.mass,
            ("inertia", "yaw_inertia") => &mut m.yaw_inertia,
            ("inertia", "com_x") => &mut m.com_x,
            ("inertia", "com_y") => &mut m.com_y,
            ("inertia", "com_z") => &mut m.com_z,
            ("wheels", "wheel_inertia") => &mut w.wheel_inertia,
            ("wheels", "caster_x") => &mut w.caster_x,
            ("wheels", "caster_rolling_resistance") => &mut w.caster_rolling_resistance,
            ("wheels", "max_wheel_speed") => &mut w.max_wheel_speed,
            ("motor", "battery_voltage") => &mut mo.battery_voltage,
            ("motor", "resistance") => &mut mo.resistance,
            ("motor", "torque_constant") => &mut mo.torque_constant,
            ("motor", "gear_ratio") => &mut mo.gear_ratio,
            ("motor", "gear_efficiency") => &mut mo.gear_efficiency,
            ("motor", "rotor_inertia") => &mut mo.rotor_inertia,
            ("motor", "viscous_friction") => &mut mo.viscous_friction,
            ("motor", "current_limit") => mo.current_limit.as_mut()?,
            ("wheel_speed_loop", "rate_hz") => &mut l.rate_hz,
            ("wheel_speed_loop", "kp") => &mut l.kp,
            ("wheel_speed_loop", "ki") => &mut l.ki,
            ("firmware", leaf) => self.firmware.as_mut()?.field_mut(leaf)?,
            _ => return None,
        })
    }

    /// Values that are valid but implausible for a small robot, each naming
    /// its key (the plausible ranges of `crate::model::registry`).
    pub fn warnings(&self) -> Vec<ConfigWarning> {
        let c = Checker::new(&self.source);
        let mut w = Vec::new();
        for (key, v) in self.values() {
            c.plausible(&mut w, key, v);
        }
        w
    }

    /// The r and B a (v, ω) command is turned into wheel set-points with:
    /// the `[firmware]`'s nominal ones, else the asset's `[geometry]` (the
    /// controller's own eq. 39).
    pub fn command_geometry(&self) -> (f64, f64) {
        match &self.firmware {
            Some(f) => (f.wheel_radius, f.wheel_separation),
            None => (self.geometry.wheel_radius, self.geometry.wheel_separation),
        }
    }

    /// Wheel spin inertia seen at the wheel: wheel plus rotor through the gears (N² J_m).
    pub fn wheel_spin_inertia(&self) -> f64 {
        self.wheels.wheel_inertia + self.motor.gear_ratio.powi(2) * self.motor.rotor_inertia
    }

    /// `[left, right]` wheel radii \[m\] (see [`Geometry::wheel_radii`]).
    pub fn wheel_radii(&self) -> [f64; 2] {
        self.geometry.wheel_radii()
    }

    /// Angular speed limit of a wheel of radius `wheel_radius` [rad/s].
    pub fn max_wheel_angular_speed(&self) -> f64 {
        self.wheels.max_wheel_speed / self.geometry.wheel_radius
    }

    /// `[left, right]` angular speed limits [rad/s]: the rim limit over each wheel's radius.
    pub fn max_wheel_angular_speeds(&self) -> [f64; 2] {
        self.wheel_radii().map(|r| self.wheels.max_wheel_speed / r)
    }

    /// No-load wheel speed at full battery voltage [rad/s]: V = k_e N ω (+ viscous losses).
    pub fn no_load_wheel_speed(&self) -> f64 {
        let m = &self.motor;
        let k = m.torque_constant * m.gear_ratio;
        // Steady state: η k (V − k ω)/R = b ω  →  ω = η k V / (η k² + b R).
        m.gear_efficiency * k * m.battery_voltage
            / (m.gear_efficiency * k * k + m.viscous_friction * m.resistance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Vec<Robot> {
        let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets"));
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                out.push(Robot::load(&p).unwrap_or_else(|e| panic!("{e}")));
            }
        }
        assert!(out.len() >= 3, "{} assets", out.len());
        out
    }

    #[test]
    fn every_value_of_every_shipped_asset_states_its_uncertainty() {
        for r in shipped() {
            for (key, v) in r.values() {
                let s = r.uncertainty(key);
                let s = s.unwrap_or_else(|| panic!("{}: {key} states no ± σ", r.source.display()));
                // An estimate is never exact.
                let estimated = r.provenance(key).unwrap().starts_with("estimated:");
                assert!(
                    !estimated || s > 0.0,
                    "{}: {key} = {v} is estimated, ± 0",
                    r.source.display()
                );
            }
        }
    }

    #[test]
    fn a_bad_uncertainty_names_the_file_the_field_and_the_reason() {
        let text = include_str!("../../assets/garcia.toml");
        let good = "small 6 V gearmotor class, ± 1.5 Ω\"";
        assert!(text.contains(good));
        let path = Path::new("assets/garcia.toml");
        for (bad, says) in [
            ("± -1.5 Ω", "finite number ≥ 0"),
            ("± NaN Ω", "finite number ≥ 0"),
            ("± inf Ω", "finite number ≥ 0"),
            ("± 1e308 Ω", "wider than every value the key can take"),
            ("± 1.5 mΩ", "must be in Ω"),
            ("± 1.5", "must be in Ω"),
            ("± abc Ω", "must be a number"),
        ] {
            let t = text.replace(good, &format!("small 6 V gearmotor class, {bad}\""));
            let e = Robot::from_toml(path, &t).unwrap_err().to_string();
            assert!(
                e.contains("assets/garcia.toml")
                    && e.contains("motor.provenance.resistance")
                    && e.contains(says),
                "{bad}: {e}"
            );
        }
        let eff = "estimated: spur gearbox, ± 0.1\"";
        let e = Robot::from_toml(
            path,
            &text.replace(eff, "estimated: spur gearbox, ± 0.1 V\""),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("motor.provenance.gear_efficiency") && e.contains("takes no unit"),
            "{e}"
        );
        let ff = "back-EMF feed-forward assumed on the motor module\"";
        let e = Robot::from_toml(path, &text.replace(ff, "back-EMF feed-forward, ± 1\""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("wheel_speed_loop.provenance.feedforward") && e.contains("not a number"),
            "{e}"
        );
        // A key the asset leaves unset keeps its σ unused, but checked.
        let prov = "[geometry.provenance]\nwheel_radius_left = \"measured: caliper, ± 0.0002 m\"\n";
        let t = text.replace("[geometry.provenance]\n", prov);
        assert!(Robot::from_toml(path, &t).is_ok());
        let t = text.replace("[geometry.provenance]\n", &prov.replace("0.0002 m", "-1 m"));
        assert!(Robot::from_toml(path, &t).is_err());
        // `± unknown` (a calibration without a std) states none.
        let t = text.replace(good, "small 6 V gearmotor class, ± unknown\"");
        assert_eq!(
            Robot::from_toml(path, &t)
                .unwrap()
                .uncertainty("motor.resistance"),
            None
        );
        assert_eq!(Robot::garcia().uncertainty("motor.resistance"), Some(1.5));
    }

    #[test]
    fn every_numeric_key_reads_back_what_set_value_writes() {
        for mut r in shipped() {
            let keys: Vec<&str> = r.values().into_iter().map(|(k, _)| k).collect();
            for (i, key) in keys.iter().enumerate() {
                let v = 0.5 + i as f64;
                if *key == "wheel_speed_loop.encoder_ticks_per_rev" {
                    assert!(!r.set_value(key, v), "a count is not set as a number");
                    continue;
                }
                assert!(r.set_value(key, v), "{key}");
                assert_eq!(r.value(key), Some(v), "{key}");
            }
            // Distinct fields: no later key overwrote an earlier one.
            for (i, key) in keys.iter().enumerate() {
                if *key != "wheel_speed_loop.encoder_ticks_per_rev" {
                    assert_eq!(r.value(key), Some(0.5 + i as f64), "{key}");
                }
            }
        }
    }
}
