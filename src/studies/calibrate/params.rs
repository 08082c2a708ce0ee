//! The parameters `calibrate` can fit: numeric asset keys and two scenario
//! keys (the sensor latency and the floor friction), each read from and
//! written to a [`ReplaySpec`] (what the twin is built from, never its state).
//!
//! The keys are the parameter registry's ([`crate::model::registry`]): the unit, the
//! doc line, the file a key lives in and its hard range are the registry's.
//! What is calibration's own is kept here: how a key moves in the
//! optimiser's coordinates ([`Scale`]) and where it sits in the model.

use crate::model::registry::{self, Home};
use crate::studies::replay::ReplaySpec;

/// How a parameter moves in the optimiser's coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// p = p₀ · exp(0.1 z), bounded to [p₀ / 4, 4 p₀] (positive quantities).
    Log,
    /// p = p₀ + step · z, bounded to [lo, hi].
    Linear { step: f64, lo: f64, hi: f64 },
}

/// One fittable key.
#[derive(Debug, Clone, Copy)]
pub struct Param {
    /// The registry's key, as in the asset (`motor.resistance`) or the
    /// scenario (`sensor.latency`).
    pub key: &'static str,
    /// How it moves in the optimiser's coordinates.
    pub scale: Scale,
    get: fn(&ReplaySpec) -> Option<f64>,
    set: fn(&mut ReplaySpec, f64),
}

macro_rules! asset_key {
    ($key:literal, $($field:ident).+) => {
        Param {
            key: $key,
            scale: Scale::Log,
            get: |m| Some(m.robot.$($field).+),
            set: |m, v| m.robot.$($field).+ = v,
        }
    };
}

/// Every key a calibration can fit.
pub const PARAMS: &[Param] = &[
    Param {
        key: "geometry.wheel_radius",
        scale: Scale::Log,
        get: |m| Some(m.robot.geometry.wheel_radius),
        // Both wheels: per-wheel radii, if set, scale with it.
        set: |m, v| {
            let g = &mut m.robot.geometry;
            let k = v / g.wheel_radius;
            g.wheel_radius = v;
            for r in [&mut g.wheel_radius_left, &mut g.wheel_radius_right]
                .into_iter()
                .flatten()
            {
                *r *= k;
            }
        },
    },
    Param {
        key: "geometry.wheel_radius_left",
        scale: Scale::Log,
        get: |m| Some(m.robot.wheel_radii()[0]),
        set: |m, v| m.robot.geometry.wheel_radius_left = Some(v),
    },
    Param {
        key: "geometry.wheel_radius_right",
        scale: Scale::Log,
        get: |m| Some(m.robot.wheel_radii()[1]),
        set: |m, v| m.robot.geometry.wheel_radius_right = Some(v),
    },
    asset_key!("geometry.wheel_separation", geometry.wheel_separation),
    asset_key!("motor.resistance", motor.resistance),
    asset_key!("motor.torque_constant", motor.torque_constant),
    asset_key!("motor.gear_efficiency", motor.gear_efficiency),
    Param {
        key: "motor.current_limit",
        scale: Scale::Log,
        get: |m| m.robot.motor.current_limit,
        set: |m, v| m.robot.motor.current_limit = Some(v),
    },
    asset_key!("inertia.mass", inertia.mass),
    asset_key!("inertia.yaw_inertia", inertia.yaw_inertia),
    Param {
        key: "wheels.caster_rolling_resistance",
        scale: Scale::Linear {
            step: 0.005,
            lo: 0.0,
            hi: 0.5,
        },
        get: |m| Some(m.robot.wheels.caster_rolling_resistance),
        set: |m, v| m.robot.wheels.caster_rolling_resistance = v,
    },
    asset_key!("wheel_speed_loop.kp", wheel_speed_loop.kp),
    asset_key!("wheel_speed_loop.ki", wheel_speed_loop.ki),
    Param {
        key: "sensor.latency",
        // A negative lower bound keeps a start at zero latency off the bound,
        // where the optimisers would see a one-sided cost (so this box goes
        // past the registry's hard range, which starts at 0 s).
        scale: Scale::Linear {
            step: 0.01,
            lo: -0.1,
            hi: 0.5,
        },
        get: |m| Some(m.latency),
        set: |m, v| m.latency = v,
    },
    Param {
        key: "physics.friction",
        scale: Scale::Log,
        get: |m| Some(m.env.friction),
        set: |m, v| m.env.friction = v,
    },
];

impl Param {
    /// The key's registry entry: unit, doc line, file and hard range.
    pub fn registry(&self) -> &'static registry::Param {
        registry::find(self.key).expect("every calibratable key is a registry key (tested)")
    }

    /// SI unit, the registry's ("" for a pure number).
    pub fn unit(&self) -> &'static str {
        self.registry().unit
    }

    /// What it is, the registry's doc line.
    pub fn doc(&self) -> &'static str {
        self.registry().doc
    }

    /// True for asset keys (written to the calibrated asset), false for scenario keys.
    pub fn in_asset(&self) -> bool {
        self.registry().home == Home::Asset
    }

    /// The value in `m` (`None`: the asset leaves it unset, e.g. no current limit).
    pub fn get(&self, m: &ReplaySpec) -> Option<f64> {
        (self.get)(m)
    }

    pub fn set(&self, m: &mut ReplaySpec, v: f64) {
        (self.set)(m, v)
    }

    /// The last part of the key (`resistance`), also accepted by [`parse_keys`] when unambiguous.
    pub fn short(&self) -> &'static str {
        self.key.rsplit('.').next().unwrap_or(self.key)
    }

    /// Bounds around the starting value `p0`: a factor of 4 either way,
    /// inside the registry's hard range, for a [`Scale::Log`] key; the
    /// scale's own box for a [`Scale::Linear`] one.
    pub fn bounds(&self, p0: f64) -> (f64, f64) {
        match self.scale {
            Scale::Log => {
                let r = self.registry();
                ((p0 / 4.0).max(r.min.value), (p0 * 4.0).min(r.max.value))
            }
            Scale::Linear { lo, hi, .. } => (lo, hi),
        }
    }

    /// Optimiser coordinate z to value, unclamped.
    pub fn from_z(&self, p0: f64, z: f64) -> f64 {
        match self.scale {
            Scale::Log => p0 * (0.1 * z).exp(),
            Scale::Linear { step, .. } => p0 + step * z,
        }
    }

    /// The step of the finite-difference Jacobian at value `p`: large enough to
    /// average over the encoder's and the clock's quantisation.
    pub fn fd_step(&self, p: f64) -> f64 {
        match self.scale {
            Scale::Log => 0.01 * p,
            Scale::Linear { step, .. } => 0.2 * step,
        }
    }
}

/// Parse the keys to fit: comma-separated keys, dotted or their unambiguous last part.
pub fn parse_keys(list: &[String]) -> Result<Vec<Param>, String> {
    let mut out: Vec<Param> = Vec::new();
    for raw in list.iter().flat_map(|s| s.split(',')) {
        let k = raw.trim();
        if k.is_empty() {
            continue;
        }
        let hits: Vec<&Param> = PARAMS
            .iter()
            .filter(|p| p.key == k || p.short() == k)
            .collect();
        let p = match hits.as_slice() {
            [p] => **p,
            [] => {
                let known: Vec<&str> = PARAMS.iter().map(|p| p.key).collect();
                return Err(format!(
                    "`{k}` is not a parameter calibrate can fit; known: {}",
                    known.join(", ")
                ));
            }
            _ => return Err(format!("`{k}` is ambiguous: give the dotted key")),
        };
        if out.iter().any(|q| q.key == p.key) {
            return Err(format!("`{}` is given twice", p.key));
        }
        out.push(p);
    }
    if out.is_empty() {
        return Err("no parameter to fit".into());
    }
    Ok(out)
}

/// A key left out of the fit whose value is uncertain: a "consider"
/// parameter (Tapley, Schutz & Born, *Statistical Orbit Determination*,
/// 2004, §6.3). The fit assumes the value the model holds; if the truth is
/// off by δ, the fitted parameters move by S δ, S the fit's sensitivity to
/// it, and their covariance gains S σ² Sᵀ ([`super::uncertainty::consider`]).
///
/// Any numeric asset key can be considered (it is set on the model's robot,
/// [`Robot::set_value`](crate::model::robot::Robot::set_value)), and the
/// scenario keys [`PARAMS`] fits (`sensor.latency`, `physics.friction`);
/// not a count (`encoder_ticks_per_rev`: its effect is a quantisation, not a slope).
#[derive(Debug, Clone, Copy)]
pub struct Consider {
    /// The registry's key.
    pub key: &'static str,
    /// 1σ of the key's value, in its unit.
    pub std: f64,
    /// σ is the one the asset's provenance states (`± σ unit`), not `--consider`'s.
    pub from_asset: bool,
}

impl Consider {
    /// The key's registry entry.
    pub fn registry(&self) -> &'static registry::Param {
        registry::find(self.key).expect("a considered key is a registry key")
    }

    /// SI unit, the registry's.
    pub fn unit(&self) -> &'static str {
        self.registry().unit
    }

    /// The scenario key's fittable entry (`None` for an asset key).
    fn scenario_param(&self) -> Option<&'static Param> {
        (self.registry().home == Home::Scenario)
            .then(|| PARAMS.iter().find(|p| p.key == self.key))
            .flatten()
    }

    /// The value in `m` (`None`: unset in the asset).
    pub fn get(&self, m: &ReplaySpec) -> Option<f64> {
        match self.scenario_param() {
            Some(p) => p.get(m),
            None => m.robot.value(self.key),
        }
    }

    /// `m` with the key at `v`, if the model takes it (inside the key's hard
    /// range, and an asset that still validates: a robot that tips over at
    /// rest is no model to replay).
    pub fn moved(&self, m: &ReplaySpec, v: f64) -> Option<ReplaySpec> {
        if self.registry().refuse(v).is_some() {
            return None;
        }
        let mut out = m.clone();
        match self.scenario_param() {
            Some(p) => p.set(&mut out, v),
            None => {
                if !out.robot.set_value(self.key, v) || out.robot.validate().is_err() {
                    return None;
                }
            }
        }
        Some(out)
    }
}

/// Numeric asset keys and the fittable scenario keys; not counts.
fn considerable(p: &registry::Param) -> bool {
    !p.integer && (p.home == Home::Asset || PARAMS.iter().any(|q| q.key == p.key))
}

/// A considered key as given: dotted, or the unambiguous last part of a key
/// [`parse_keys`] takes, else of any considerable key.
fn consider_key(k: &str) -> Result<&'static str, String> {
    let all: Vec<&'static registry::Param> = registry::PARAMS
        .iter()
        .filter(|p| considerable(p))
        .collect();
    if let Some(p) = all.iter().find(|p| p.key == k) {
        return Ok(p.key);
    }
    let fit: Vec<&Param> = PARAMS.iter().filter(|p| p.short() == k).collect();
    if let [p] = fit.as_slice() {
        return Ok(p.key);
    }
    let hits: Vec<&str> = all
        .iter()
        .filter(|p| p.key.rsplit('.').next() == Some(k))
        .map(|p| p.key)
        .collect();
    match hits.as_slice() {
        [key] => Ok(key),
        [] => Err(format!(
            "`{k}` is not a key calibrate can consider (a number of the asset, \
             `sensor.latency` or `physics.friction`)"
        )),
        _ => Err(format!(
            "`{k}` is ambiguous ({}): give the dotted key",
            hits.join(", ")
        )),
    }
}

/// What `--consider` asks for.
#[derive(Debug, Clone, Default)]
pub struct ConsiderList {
    /// `none` was given: no key is considered with the asset's σ.
    pub none: bool,
    /// `KEY=STD` given, each replacing the asset's σ of its key (0: not considered).
    pub keys: Vec<Consider>,
}

/// Parse the considered keys: comma-separated `KEY=STD`, each key dotted or
/// its unambiguous last part and not one of `fit`, each STD (1σ, in the
/// key's unit) a finite number ≥ 0 (0: not considered); `none` turns off
/// the asset's σ ([`super::Options::consider_asset`]).
pub fn parse_consider(list: &[String], fit: &[Param]) -> Result<ConsiderList, String> {
    let mut out = ConsiderList::default();
    for raw in list.iter().flat_map(|s| s.split(',')) {
        let item = raw.trim();
        if item.is_empty() {
            continue;
        }
        if item == "none" {
            out.none = true;
            continue;
        }
        let Some((k, v)) = item.split_once('=') else {
            return Err(format!(
                "`{item}`: give a key and its standard deviation, as `motor.gear_efficiency=0.1`, \
                 or `none`"
            ));
        };
        let key = consider_key(k.trim())?;
        let std: f64 = v.trim().parse().map_err(|_| {
            format!(
                "`{item}`: the standard deviation must be a number, got `{}`",
                v.trim()
            )
        })?;
        if !(std.is_finite() && std >= 0.0) {
            return Err(format!(
                "`{item}`: the standard deviation must be a finite number ≥ 0 (0: not \
                 considered), got {}",
                crate::error::fmt_value(std)
            ));
        }
        if fit.iter().any(|p| p.key == key) {
            return Err(format!(
                "`{key}` is fitted: a key is either fitted or considered, not both"
            ));
        }
        if out.keys.iter().any(|c| c.key == key) {
            return Err(format!("`{key}` is given twice"));
        }
        out.keys.push(Consider {
            key,
            std,
            from_asset: false,
        });
    }
    Ok(out)
}

/// The keys a fit of `fit` on `robot` considers: `given`'s (σ > 0), then,
/// with `asset`, every other numeric asset key that is not fitted, not a
/// count, and whose provenance states a σ > 0, in the asset's order.
pub fn considered_keys(
    robot: &crate::model::robot::Robot,
    fit: &[Param],
    given: &[Consider],
    asset: bool,
) -> Vec<Consider> {
    let mut out: Vec<Consider> = given.iter().filter(|c| c.std > 0.0).copied().collect();
    if !asset {
        return out;
    }
    for (key, _) in robot.values() {
        let skip = fit.iter().any(|p| p.key == key)
            || given.iter().any(|c| c.key == key)
            || registry::find(key).is_none_or(|p| !considerable(p));
        if let (false, Some(std)) = (skip, robot.uncertainty(key))
            && std > 0.0
        {
            out.push(Consider {
                key,
                std,
                from_asset: true,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn considered_keys_parse_and_bad_ones_are_named() {
        let fit = parse_keys(&["motor.resistance".into()]).unwrap();
        let c = parse_consider(
            &["gear_efficiency=0.1, inertia.mass = 0.05,com_z=0,none".into()],
            &fit,
        )
        .unwrap();
        assert!(c.none);
        let got: Vec<(&str, f64)> = c.keys.iter().map(|c| (c.key, c.std)).collect();
        assert_eq!(
            got,
            [
                ("motor.gear_efficiency", 0.1),
                ("inertia.mass", 0.05),
                ("inertia.com_z", 0.0)
            ]
        );
        assert!(!parse_consider(&["mass=1".into()], &fit).unwrap().none);
        for (bad, says) in [
            ("gear_efficiency", "give a key and its standard deviation"),
            ("gear_efficiency=abc", "must be a number"),
            ("gear_efficiency=-0.1", "finite number ≥ 0"),
            ("gear_efficiency=NaN", "finite number ≥ 0"),
            ("gear_efficiency=1e309", "finite number ≥ 0"),
            ("resistance=0.1", "either fitted or considered"),
            ("mass=1,mass=2", "twice"),
            ("nope=1", "`nope` is not a key calibrate can consider"),
            (
                "encoder_ticks_per_rev=1",
                "not a key calibrate can consider",
            ),
            ("max_wheel_speed=0.1", "ambiguous"),
        ] {
            let e = parse_consider(&[bad.into()], &fit).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn the_asset_default_considers_every_unfitted_key_with_a_stated_sigma() {
        let robot = crate::model::robot::Robot::garcia();
        let fit = parse_keys(&["wheel_separation,motor.resistance".into()]).unwrap();
        let given = parse_consider(&["gear_efficiency=0.3,mass=0".into()], &fit)
            .unwrap()
            .keys;
        let c = considered_keys(&robot, &fit, &given, true);
        let keys: Vec<&str> = c.iter().map(|c| c.key).collect();
        // The override first, with its σ; the fitted keys, the dropped mass
        // and the count never; every other key the asset states a σ > 0 for.
        assert_eq!(
            (c[0].key, c[0].std, c[0].from_asset),
            ("motor.gear_efficiency", 0.3, false)
        );
        for k in [
            "geometry.wheel_separation",
            "motor.resistance",
            "inertia.mass",
            "wheel_speed_loop.encoder_ticks_per_rev",
        ] {
            assert!(!keys.contains(&k), "{k} considered: {keys:?}");
        }
        for (key, _) in robot.values().into_iter().filter(|(k, _)| *k != c[0].key) {
            let sigma = robot.uncertainty(key).unwrap_or(0.0);
            let expected = sigma > 0.0
                && ![
                    "geometry.wheel_separation",
                    "motor.resistance",
                    "inertia.mass",
                    "wheel_speed_loop.encoder_ticks_per_rev",
                ]
                .contains(&key);
            let found = c.iter().find(|c| c.key == key);
            assert_eq!(found.is_some(), expected, "{key}");
            if let Some(f) = found {
                assert_eq!((f.std, f.from_asset), (sigma, true), "{key}");
            }
        }
        assert!(c.len() > 15, "{keys:?}");
        // `none`: only the given keys.
        let only = considered_keys(&robot, &fit, &given, false);
        assert_eq!(only.len(), 1);
    }

    #[test]
    fn keys_parse_dotted_or_short_and_bad_ones_are_named() {
        let p =
            parse_keys(&["wheel_separation,motor.resistance".into(), "latency".into()]).unwrap();
        let keys: Vec<&str> = p.iter().map(|p| p.key).collect();
        assert_eq!(
            keys,
            [
                "geometry.wheel_separation",
                "motor.resistance",
                "sensor.latency"
            ]
        );
        assert!(
            parse_keys(&["wheel_sep".into()])
                .unwrap_err()
                .contains("`wheel_sep`")
        );
        assert!(
            parse_keys(&["mass,inertia.mass".into()])
                .unwrap_err()
                .contains("twice")
        );
        assert!(parse_keys(&[String::new()]).is_err());
    }

    /// One key space: every key [`parse_keys`] takes is the registry's, in the file
    /// the registry says, and the model field it fits is the one the key
    /// sets in a scenario document (set through the document, compiled,
    /// read back from the model).
    #[test]
    fn every_calibratable_key_is_the_registrys_and_fits_what_the_key_sets() {
        use crate::sim::document::{ScenarioDocument, home_of};
        let path = crate::sim::scenario::default_scenario_path();
        for p in PARAMS {
            let r =
                registry::find(p.key).unwrap_or_else(|| panic!("{}: not in the registry", p.key));
            assert_eq!(p.unit(), r.unit, "{}", p.key);
            assert_eq!(p.in_asset(), home_of(p.key) == Home::Asset, "{}", p.key);
            let mut doc = ScenarioDocument::load(&path).unwrap();
            let m0 = ReplaySpec::from_scenario(&doc.compile().unwrap());
            // A value inside the hard range and the optimiser's box, off the current one.
            let v = match p.get(&m0) {
                Some(x) if x > 0.0 => 1.01 * x,
                _ => 0.02,
            };
            let (lo, hi) = p.bounds(p.get(&m0).unwrap_or(v));
            assert!(lo <= v && v <= hi, "{}: {v} outside [{lo}, {hi}]", p.key);
            doc.set(p.key, v).unwrap_or_else(|e| panic!("{e}"));
            let m = ReplaySpec::from_scenario(&doc.compile().unwrap());
            assert_eq!(p.get(&m), Some(v), "{}", p.key);
        }
    }

    #[test]
    fn every_key_reads_back_what_it_writes() {
        let sc = crate::studies::replay::default_scenario(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/garcia.toml"
        )))
        .unwrap();
        let mut m = ReplaySpec::from_scenario(&sc);
        for (i, p) in PARAMS.iter().enumerate() {
            let v = 0.123 + i as f64 * 1e-3;
            p.set(&mut m, v);
            assert_eq!(p.get(&m), Some(v), "{}", p.key);
        }
        // Distinct fields: nothing was overwritten by a later key.
        for (i, p) in PARAMS.iter().enumerate() {
            assert_eq!(p.get(&m), Some(0.123 + i as f64 * 1e-3), "{}", p.key);
        }
    }
}
