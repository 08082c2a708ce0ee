//! The parameters `calibrate` can fit: numeric asset keys and two scenario
//! keys (the sensor latency and the floor friction), each read from and
//! written to a [`ReplayModel`] (the model, never the state).

use crate::studies::replay::ReplayModel;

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
    /// Dotted name as in the asset (`motor.resistance`) or the scenario (`sensor.latency`).
    pub key: &'static str,
    pub unit: &'static str,
    pub scale: Scale,
    /// True for asset keys (written to the calibrated asset), false for scenario keys.
    pub in_asset: bool,
    get: fn(&ReplayModel) -> Option<f64>,
    set: fn(&mut ReplayModel, f64),
}

macro_rules! asset_key {
    ($key:literal, $unit:literal, $($field:ident).+) => {
        Param {
            key: $key,
            unit: $unit,
            scale: Scale::Log,
            in_asset: true,
            get: |m| Some(m.robot.$($field).+),
            set: |m, v| m.robot.$($field).+ = v,
        }
    };
}

/// Every key `--fit` accepts.
pub const PARAMS: &[Param] = &[
    Param {
        key: "geometry.wheel_radius",
        unit: "m",
        scale: Scale::Log,
        in_asset: true,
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
        unit: "m",
        scale: Scale::Log,
        in_asset: true,
        get: |m| Some(m.robot.wheel_radii()[0]),
        set: |m, v| m.robot.geometry.wheel_radius_left = Some(v),
    },
    Param {
        key: "geometry.wheel_radius_right",
        unit: "m",
        scale: Scale::Log,
        in_asset: true,
        get: |m| Some(m.robot.wheel_radii()[1]),
        set: |m, v| m.robot.geometry.wheel_radius_right = Some(v),
    },
    asset_key!("geometry.wheel_separation", "m", geometry.wheel_separation),
    asset_key!("motor.resistance", "Ω", motor.resistance),
    asset_key!("motor.torque_constant", "N m/A", motor.torque_constant),
    Param {
        key: "motor.current_limit",
        unit: "A",
        scale: Scale::Log,
        in_asset: true,
        get: |m| m.robot.motor.current_limit,
        set: |m, v| m.robot.motor.current_limit = Some(v),
    },
    asset_key!("inertia.mass", "kg", inertia.mass),
    asset_key!("inertia.yaw_inertia", "kg m²", inertia.yaw_inertia),
    Param {
        key: "wheels.caster_rolling_resistance",
        unit: "",
        scale: Scale::Linear {
            step: 0.005,
            lo: 0.0,
            hi: 0.5,
        },
        in_asset: true,
        get: |m| Some(m.robot.wheels.caster_rolling_resistance),
        set: |m, v| m.robot.wheels.caster_rolling_resistance = v,
    },
    asset_key!("wheel_speed_loop.kp", "V s/rad", wheel_speed_loop.kp),
    asset_key!("wheel_speed_loop.ki", "V/rad", wheel_speed_loop.ki),
    Param {
        key: "sensor.latency",
        unit: "s",
        // A negative lower bound keeps a start at zero latency off the bound,
        // where the optimisers would see a one-sided cost.
        scale: Scale::Linear {
            step: 0.01,
            lo: -0.1,
            hi: 0.5,
        },
        in_asset: false,
        get: |m| Some(m.latency),
        set: |m, v| m.latency = v,
    },
    Param {
        key: "physics.friction",
        unit: "",
        scale: Scale::Log,
        in_asset: false,
        get: |m| Some(m.env.friction),
        set: |m, v| m.env.friction = v,
    },
];

impl Param {
    /// The value in `m` (`None`: the asset leaves it unset, e.g. no current limit).
    pub fn get(&self, m: &ReplayModel) -> Option<f64> {
        (self.get)(m)
    }

    pub fn set(&self, m: &mut ReplayModel, v: f64) {
        (self.set)(m, v)
    }

    /// The last part of the key (`resistance`), also accepted by `--fit` when unambiguous.
    pub fn short(&self) -> &'static str {
        self.key.rsplit('.').next().unwrap_or(self.key)
    }

    /// Bounds around the starting value `p0`.
    pub fn bounds(&self, p0: f64) -> (f64, f64) {
        match self.scale {
            Scale::Log => (p0 / 4.0, p0 * 4.0),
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

/// Parse `--fit`: comma-separated keys, dotted or their unambiguous last part.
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

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn every_key_reads_back_what_it_writes() {
        let sc = crate::studies::replay::default_scenario(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/garcia.toml"
        )))
        .unwrap();
        let mut m = ReplayModel::from_scenario(&sc);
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
