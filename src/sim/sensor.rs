//! The absolute pose sensor of the paper's experiment (OptiTrack Flex 13):
//! samples the true pose at its own rate, optionally late and noisy.

use std::collections::VecDeque;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::Deserialize;

use crate::error::{Checker, ConfigError};
use crate::model::clock::{Clock, Ticker};
use crate::model::geometry::{Pose, wrap_angle};

/// `[sensor]` in a scenario.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Frame rate \[Hz\] (OptiTrack Flex 13: 120).
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Latency between the pose and its measurement reaching the controller \[s\].
    #[serde(default)]
    pub latency: f64,
    /// Standard deviation of the position noise on x and on y \[m\] (the paper's CPME).
    #[serde(default)]
    pub noise_xy: f64,
    /// Standard deviation of the heading noise \[rad\].
    #[serde(default)]
    pub noise_psi: f64,
}

fn default_rate() -> f64 {
    crate::model::registry::defaults::SENSOR_RATE_HZ
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            rate_hz: default_rate(),
            latency: 0.0,
            noise_xy: 0.0,
            noise_psi: 0.0,
        }
    }
}

impl SensorConfig {
    /// The section's values against the registry's ranges, and its rate
    /// against the physics clock (a whole number of physics steps between
    /// frames).
    pub fn validate(&self, c: &Checker<'_>, clock: Clock) -> Result<(), ConfigError> {
        Ticker::new(clock, self.rate_hz).map_err(|r| c.err("sensor.rate_hz", r))?;
        c.param("sensor.latency", self.latency)?;
        c.param("sensor.noise_xy", self.noise_xy)?;
        c.param("sensor.noise_psi", self.noise_psi)?;
        Ok(())
    }

    /// Whether either standard deviation is above zero.
    pub fn is_noisy(&self) -> bool {
        self.noise_xy > 0.0 || self.noise_psi > 0.0
    }
}

/// The sensor's model, compiled once from its `[sensor]` table and the
/// physics clock and never changed: when it fires, how late, how noisy.
#[derive(Debug, Clone, Copy)]
pub struct SensorModel {
    ticker: Ticker,
    /// Latency in whole physics steps.
    delay: usize,
    noise_xy: Option<Normal<f64>>,
    noise_psi: Option<Normal<f64>>,
}

impl SensorModel {
    /// `cfg` must have been validated (rate ≤ physics rate, σ ≥ 0, latency ≥ 0).
    pub fn new(cfg: &SensorConfig, clock: Clock) -> Result<Self, String> {
        let ticker = Ticker::new(clock, cfg.rate_hz)?;
        let delay = (cfg.latency / clock.dt()).round() as usize;
        let normal = |s: f64| (s > 0.0).then(|| Normal::new(0.0, s).expect("σ > 0 is finite"));
        Ok(Self {
            ticker,
            delay,
            noise_xy: normal(cfg.noise_xy),
            noise_psi: normal(cfg.noise_psi),
        })
    }

    /// Latency in whole physics steps.
    pub fn delay_steps(&self) -> usize {
        self.delay
    }
}

/// What a sensor changes as it runs: the true poses it has yet to report
/// and its noise stream. Cheap to clone (a snapshot) and to make anew (a reset).
#[derive(Debug, Clone)]
pub struct SensorState {
    /// True poses of the last `delay + 1` steps, newest last.
    history: VecDeque<Pose>,
    rng: ChaCha8Rng,
}

impl SensorState {
    /// A sensor of `model` that has seen nothing yet, its noise seeded by `seed`.
    pub fn new(model: &SensorModel, seed: u64) -> Self {
        Self {
            history: VecDeque::with_capacity(model.delay + 1),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

/// Feed the true pose of physics step k; returns a measurement if the sensor
/// fires on this step. Before `delay` steps of history exist the oldest pose
/// stands in (the robot has been at rest there).
pub fn on_step(model: &SensorModel, state: &mut SensorState, k: u64, truth: Pose) -> Option<Pose> {
    if state.history.len() == model.delay + 1 {
        state.history.pop_front();
    }
    state.history.push_back(truth);
    if !model.ticker.fires(k) {
        return None;
    }
    let p = state.history[0];
    let rng = &mut state.rng;
    let mut noise = |d: &Option<Normal<f64>>| d.map_or(0.0, |d| d.sample(rng));
    let (nx, ny, npsi) = (
        noise(&model.noise_xy),
        noise(&model.noise_xy),
        noise(&model.noise_psi),
    );
    Some(Pose::new(p.x + nx, p.y + ny, wrap_angle(p.psi + npsi)))
}

/// The sensor running on a physics clock: its model and its state together.
#[derive(Debug, Clone)]
pub struct PoseSensor {
    model: SensorModel,
    state: SensorState,
}

impl PoseSensor {
    /// `cfg` must have been validated (rate ≤ physics rate, σ ≥ 0, latency ≥ 0).
    pub fn new(cfg: &SensorConfig, clock: Clock, seed: u64) -> Result<Self, String> {
        Ok(Self::from_model(SensorModel::new(cfg, clock)?, seed))
    }

    /// A new state of `model`, its noise seeded by `seed`.
    pub fn from_model(model: SensorModel, seed: u64) -> Self {
        Self {
            state: SensorState::new(&model, seed),
            model,
        }
    }

    /// The model.
    pub fn model(&self) -> &SensorModel {
        &self.model
    }

    /// The state.
    pub fn state(&self) -> &SensorState {
        &self.state
    }

    /// Feed the true pose of physics step k ([`on_step`]).
    pub fn on_step(&mut self, k: u64, truth: Pose) -> Option<Pose> {
        on_step(&self.model, &mut self.state, k, truth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_section_validates_its_rate_against_the_clock_and_its_ranges() {
        let c = crate::error::Checker::new(std::path::Path::new("s.toml"));
        let ok = SensorConfig::default();
        assert!(ok.validate(&c, clock()).is_ok());
        let fast = SensorConfig {
            rate_hz: 2000.0,
            ..ok.clone()
        };
        assert_eq!(
            fast.validate(&c, clock()).unwrap_err().to_string(),
            "s.toml: `sensor.rate_hz`: 2000 Hz is above the physics rate of 1000 Hz (physics_dt = 0.001 s)"
        );
        let late = SensorConfig {
            latency: 2.0,
            ..ok.clone()
        };
        let e = late.validate(&c, clock()).unwrap_err();
        assert_eq!(e.key, "sensor.latency");
        assert!(e.reason.starts_with("must be ≤ 1 s"), "{e}");
        let noisy = SensorConfig {
            noise_psi: -0.1,
            ..ok
        };
        assert_eq!(
            noisy.validate(&c, clock()).unwrap_err().reason,
            "must be >= 0, got -0.1"
        );
    }

    fn clock() -> Clock {
        Clock::from_seconds(0.001).unwrap()
    }

    #[test]
    fn latency_delays_by_whole_steps() {
        let cfg = SensorConfig {
            rate_hz: 1000.0,
            latency: 0.030,
            ..Default::default()
        };
        let mut s = PoseSensor::new(&cfg, clock(), 1).unwrap();
        for k in 0..100u64 {
            let m = s.on_step(k, Pose::new(k as f64, 0.0, 0.0)).unwrap();
            assert_eq!(m.x, (k as f64 - 30.0).max(0.0));
        }
    }

    #[test]
    fn noise_has_the_requested_sigma_and_is_seeded() {
        let cfg = SensorConfig {
            rate_hz: 1000.0,
            noise_xy: 0.0175,
            ..Default::default()
        };
        let run = |seed| {
            let mut s = PoseSensor::new(&cfg, clock(), seed).unwrap();
            (0..20000u64)
                .map(|k| s.on_step(k, Pose::default()).unwrap().x)
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let var = a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64;
        assert!(
            (var.sqrt() - 0.0175).abs() < 0.0175 * 0.03,
            "σ = {}",
            var.sqrt()
        );
    }

    #[test]
    fn a_new_state_of_the_same_model_is_a_fresh_sensor() {
        // The model compiled once, states made anew for each run (a reset):
        // the same measurements as a sensor built from its table each time.
        let cfg = SensorConfig {
            rate_hz: 250.0,
            latency: 0.012,
            noise_xy: 0.002,
            noise_psi: 0.01,
        };
        let model = SensorModel::new(&cfg, clock()).unwrap();
        assert_eq!(model.delay_steps(), 12);
        let truth = |k: u64| Pose::new(1e-3 * k as f64, 0.5, 0.1);
        let mut used = SensorState::new(&model, 3);
        for k in 0..700 {
            on_step(&model, &mut used, k, truth(k));
        }
        for seed in [3, 4] {
            let mut fresh = PoseSensor::new(&cfg, clock(), seed).unwrap();
            let mut reset = SensorState::new(&model, seed);
            for k in 0..2000u64 {
                assert_eq!(
                    on_step(&model, &mut reset, k, truth(k)),
                    fresh.on_step(k, truth(k)),
                    "seed {seed}, step {k}"
                );
            }
        }
    }

    #[test]
    fn fires_at_its_own_rate() {
        let cfg = SensorConfig::default();
        let mut s = PoseSensor::new(&cfg, clock(), 0).unwrap();
        let n = (1..=1000u64)
            .filter(|&k| s.on_step(k, Pose::default()).is_some())
            .count();
        assert_eq!(n, 120);
    }
}
