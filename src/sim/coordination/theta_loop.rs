//! The reduced θ-loop: robots already on their paths (ω_s and the path
//! errors at zero), so that each path parameter obeys the first-order
//! θ̇_i = v_s + u_c,i = v_s − k_c Σ_j a_ij (θ_i(·) − θ̂_j), with θ_i(·) and θ̂_j
//! as the [`DelayPlacement`] says and θ̂_j what the [`Links`] deliver.
//! Forward Euler on a fixed step dt; the links send every step (rate 1/dt),
//! so a delay of a whole number of steps is exact. This is the loop the
//! delay margins of Olfati-Saber and Murray (2004) and Münz et al. (2010)
//! are stated for; the kinematic and rapier fleets close it through the
//! maneuvering law (issue 25, section 2).

use super::links::Links;
use super::sync_term;
use crate::model::coordination::{CommGraph, DelayPlacement, LinkSpec};

/// One θ-loop experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct ThetaLoop {
    /// The communication graph.
    pub graph: CommGraph,
    /// The coordination gain k_c \[1/s\].
    pub k_c: f64,
    /// The common path speed v_s \[1/s\].
    pub v_s: f64,
    /// Where the delay sits.
    pub placement: DelayPlacement,
    /// The links' delay τ \[s\] (rounded to whole steps).
    pub delay_s: f64,
    /// The Euler step \[s\].
    pub dt: f64,
    /// How long to run \[s\].
    pub duration: f64,
    /// θ_i(0), one per robot; before the first message arrives each robot
    /// runs at v_s.
    pub initial: Vec<f64>,
}

/// A run's coordination error over time and where it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct ThetaRun {
    /// Time between the records \[s\].
    pub record_dt: f64,
    /// The coordination error e = max_ij |θ_i − θ_j| at each record.
    pub error: Vec<f64>,
    /// θ_i at the end.
    pub theta: Vec<f64>,
    /// θ̇_i at the end.
    pub theta_dot: Vec<f64>,
    /// Stopped early: e exceeded [`DIVERGED`].
    pub diverged: bool,
}

/// A coordination error above this ends a run as diverged.
pub const DIVERGED: f64 = 1e6;

/// Records per second of a [`ThetaRun`].
const RECORDS_PER_S: f64 = 100.0;

/// max_ij |θ_i − θ_j| = max θ − min θ.
pub fn spread(theta: &[f64]) -> f64 {
    let max = theta.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = theta.iter().copied().fold(f64::INFINITY, f64::min);
    max - min
}

/// max_i |θ_i − θ̄|, the largest offset from the fleet's mean.
pub fn offset_from_mean(theta: &[f64]) -> f64 {
    let mean = theta.iter().sum::<f64>() / theta.len() as f64;
    theta.iter().map(|t| (t - mean).abs()).fold(0.0, f64::max)
}

impl ThetaLoop {
    /// The delay as the whole number of steps the run uses \[s\].
    pub fn step_delay(&self) -> f64 {
        (self.delay_s / self.dt).round() * self.dt
    }

    /// Run it.
    pub fn simulate(&self) -> ThetaRun {
        let n = self.graph.len();
        let dt_ns = (self.dt * 1e9).round() as i64;
        let spec = LinkSpec::ideal(1.0 / self.dt, self.step_delay());
        let mut links = Links::new(&self.graph, &spec);
        let mut theta = self.initial.clone();
        let mut theta_dot = vec![self.v_s; n];
        let steps = (self.duration / self.dt).round() as u64;
        let every = ((1.0 / (RECORDS_PER_S * self.dt)).round() as u64).max(1);
        let mut run = ThetaRun {
            record_dt: every as f64 * self.dt,
            error: Vec::with_capacity((steps / every + 1) as usize),
            theta: Vec::new(),
            theta_dot: Vec::new(),
            diverged: false,
        };
        let mut states = vec![(0.0, 0.0); n];
        for k in 0..=steps {
            let t_ns = k as i64 * dt_ns;
            // Deliver what is due, evaluate θ̇(t), then send (θ(t), θ̇(t)).
            links.deliver(t_ns);
            for i in 0..n {
                let term = sync_term(&links, i, t_ns, theta[i], self.k_c, self.placement);
                theta_dot[i] = self.v_s + term.u;
                states[i] = (theta[i], theta_dot[i]);
            }
            links.send_due(t_ns, &states);
            if k % every == 0 {
                let e = spread(&theta);
                run.error.push(e);
                if e.is_nan() || e > DIVERGED {
                    run.diverged = true;
                    break;
                }
            }
            for i in 0..n {
                theta[i] += self.dt * theta_dot[i];
            }
        }
        run.theta = theta;
        run.theta_dot = theta_dot;
        run
    }
}
