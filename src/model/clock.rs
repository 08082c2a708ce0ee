//! Drift-free multi-rate scheduling on a fixed physics step.
//!
//! Time is an integer count of physics steps of `dt_ns` nanoseconds. A task at
//! `rate_hz` fires on step k exactly when ⌊k·dt·rate⌋ increments, evaluated in
//! integer arithmetic (the rate is held in micro-hertz), so 120 Hz on 1 ms steps
//! gives exactly 120 updates in every second, never 125, and nothing
//! accumulates floating-point error.

/// Nanoseconds per second.
pub const NS_PER_S: i64 = 1_000_000_000;

/// A fixed physics step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Clock {
    pub dt_ns: i64,
}

impl Clock {
    /// A clock of `dt` seconds, which must be a positive whole number of nanoseconds.
    pub fn from_seconds(dt: f64) -> Result<Self, String> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(format!("must be a positive time step in seconds, got {dt}"));
        }
        let ns = (dt * 1e9).round();
        // Within a picosecond of a whole number of nanoseconds (rounding of dt·1e9 only).
        if ns < 1.0 || (ns - dt * 1e9).abs() > 1e-3 {
            return Err(format!("{dt} s is not a whole number of nanoseconds"));
        }
        Ok(Self { dt_ns: ns as i64 })
    }

    pub fn dt(&self) -> f64 {
        self.dt_ns as f64 * 1e-9
    }

    /// Physics rate \[Hz\].
    pub fn rate_hz(&self) -> f64 {
        NS_PER_S as f64 / self.dt_ns as f64
    }

    /// Time of step k \[ns\].
    pub fn t_ns(&self, k: u64) -> i64 {
        k as i64 * self.dt_ns
    }

    /// Number of whole steps in `duration` seconds (rounded to the nearest step).
    pub fn steps_in(&self, duration: f64) -> u64 {
        (duration * 1e9 / self.dt_ns as f64).round().max(0.0) as u64
    }
}

/// A task that fires at its own rate on a [`Clock`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ticker {
    rate_uhz: u128,
    dt_ns: u128,
}

/// The slowest rate a [`Ticker`] takes \[Hz\]: one firing in 1000 s.
pub const MIN_RATE_HZ: f64 = 1e-3;

impl Ticker {
    /// A task at `rate_hz` on `clock`. The rate must be positive and not above the clock's.
    pub fn new(clock: Clock, rate_hz: f64) -> Result<Self, String> {
        let v = crate::error::fmt_value;
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(format!("must be a positive rate in Hz, got {}", v(rate_hz)));
        }
        // The rate is kept in µHz: below a mHz the count would round to no
        // firing at all (and divide by zero).
        if rate_hz < MIN_RATE_HZ {
            return Err(format!(
                "{} Hz is below the slowest rate the scheduler takes ({MIN_RATE_HZ} Hz)",
                v(rate_hz)
            ));
        }
        let physics = clock.rate_hz();
        if rate_hz > physics * (1.0 + 1e-12) {
            return Err(format!(
                "{} Hz is above the physics rate of {physics} Hz (physics_dt = {} s)",
                v(rate_hz),
                clock.dt()
            ));
        }
        Ok(Self {
            rate_uhz: (rate_hz * 1e6).round() as u128,
            dt_ns: clock.dt_ns as u128,
        })
    }

    /// Number of firings in steps 0..=k, with a firing at step 0.
    fn count(&self, k: u64) -> u128 {
        (k as u128 * self.dt_ns * self.rate_uhz) / (NS_PER_S as u128 * 1_000_000)
    }

    /// Does the task fire on step k? Step 0 always fires.
    pub fn fires(&self, k: u64) -> bool {
        k == 0 || self.count(k) != self.count(k - 1)
    }

    /// The first step after `k` on which the task fires (the same integer
    /// arithmetic as [`Ticker::fires`], once per firing instead of every step).
    pub fn next_after(&self, k: u64) -> u64 {
        let per = NS_PER_S as u128 * 1_000_000;
        let rate = self.dt_ns * self.rate_uhz;
        // Smallest k' with k'·rate ≥ (count(k) + 1)·per.
        let next = ((self.count(k) + 1) * per).div_ceil(rate);
        next as u64
    }

    /// The task's nominal period \[s\].
    pub fn period(&self) -> f64 {
        1e6 / self.rate_uhz as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hundred_twenty_hz_on_one_ms_is_exact() {
        let clock = Clock::from_seconds(0.001).unwrap();
        let t = Ticker::new(clock, 120.0).unwrap();
        // Steps 1..=1000 cover the first second after step 0.
        for second in 0..5u64 {
            let n = (second * 1000 + 1..=(second + 1) * 1000)
                .filter(|&k| t.fires(k))
                .count();
            assert_eq!(n, 120, "second {second}");
        }
        assert!(t.fires(0));
    }

    #[test]
    fn next_after_is_the_next_firing() {
        let clock = Clock::from_seconds(0.001).unwrap();
        for hz in [120.0, 200.0, 333.0, 1000.0, 0.7] {
            let t = Ticker::new(clock, hz).unwrap();
            let mut k = 0;
            for _ in 0..300 {
                let next = t.next_after(k);
                assert!(t.fires(next), "{hz} Hz: {next}");
                assert!((k + 1..next).all(|j| !t.fires(j)), "{hz} Hz: {k} → {next}");
                k = next;
            }
        }
    }

    #[test]
    fn rate_above_physics_is_rejected() {
        let clock = Clock::from_seconds(0.001).unwrap();
        assert!(Ticker::new(clock, 2000.0).is_err());
        assert!(Ticker::new(clock, 1000.0).is_ok());
        assert!(Ticker::new(clock, 0.0).is_err());
        assert!(Ticker::new(clock, f64::NAN).is_err());
    }

    #[test]
    fn clock_rejects_bad_steps() {
        assert!(Clock::from_seconds(0.0).is_err());
        assert!(Clock::from_seconds(-1e-3).is_err());
        assert!(Clock::from_seconds(f64::INFINITY).is_err());
        assert_eq!(Clock::from_seconds(0.001).unwrap().dt_ns, 1_000_000);
        assert_eq!(Clock::from_seconds(62.5e-6).unwrap().dt_ns, 62_500);
        assert!(Clock::from_seconds(1e-3 + 1e-11).is_err());
        assert!(Clock::from_seconds(1.5e-9).is_err());
        assert_eq!(Clock::from_seconds(0.001).unwrap().steps_in(40.0), 40_000);
    }
}
