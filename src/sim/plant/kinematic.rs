//! The ideal unicycle of eq. 3: ẋ = v cos ψ, ẏ = v sin ψ, ψ̇ = ω.
//!
//! [`Unicycle`] is the sampled plant: commands are held between controller
//! samples and the unicycle is integrated exactly over each hold (a circular
//! arc). The continuous mode, with the controller inside the right-hand side,
//! lives in [`crate::sim`] because it integrates the controller's states too.

use crate::model::geometry::{Pose, wrap_angle};
use crate::sim::plant::{Plant, PlantCommand};

/// Exact solution of eq. 3 over `dt` with constant (v, ω).
pub fn unicycle_exact(p: Pose, v: f64, omega: f64, dt: f64) -> Pose {
    let dpsi = omega * dt;
    // Chord form: the arc's displacement is v·dt·sinc(ωdt/2) along ψ + ωdt/2.
    let half = 0.5 * dpsi;
    let sinc = if half.abs() < 1e-6 {
        1.0 - half * half / 6.0
    } else {
        half.sin() / half
    };
    let d = v * dt * sinc;
    let mid = p.psi + half;
    Pose {
        x: p.x + d * mid.cos(),
        y: p.y + d * mid.sin(),
        psi: wrap_angle(p.psi + dpsi),
    }
}

/// Right-hand side of eq. 3.
pub fn unicycle_rhs(psi: f64, v: f64, omega: f64) -> [f64; 3] {
    [v * psi.cos(), v * psi.sin(), omega]
}

/// The sampled kinematic plant: the unicycle executes (v, ω) exactly.
#[derive(Debug, Clone)]
pub struct Unicycle {
    pose: Pose,
    cmd: PlantCommand,
    dt: f64,
}

impl Unicycle {
    pub fn new(initial: Pose, dt: f64) -> Self {
        Self {
            pose: initial,
            cmd: PlantCommand::default(),
            dt,
        }
    }
}

impl Plant for Unicycle {
    fn set_command(&mut self, cmd: &PlantCommand) {
        self.cmd = *cmd;
    }

    fn step(&mut self) {
        self.pose = unicycle_exact(self.pose, self.cmd.v, self.cmd.omega, self.dt);
    }

    fn pose(&self) -> Pose {
        self.pose
    }

    fn velocity(&self) -> [f64; 2] {
        let (s, c) = self.pose.psi.sin_cos();
        [self.cmd.v * c, self.cmd.v * s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_step_composes() {
        // Ten steps of dt equal one step of 10 dt: the arc solution is exact.
        let p0 = Pose::new(0.3, -0.2, 1.0);
        let mut p = p0;
        for _ in 0..10 {
            p = unicycle_exact(p, 0.4, 0.9, 0.01);
        }
        let q = unicycle_exact(p0, 0.4, 0.9, 0.1);
        assert!((p.x - q.x).abs() < 1e-14 && (p.y - q.y).abs() < 1e-14);
        assert!((p.psi - q.psi).abs() < 1e-14);
        // And the arc has the right radius: distance from the centre v/ω is preserved.
        let r = 0.4 / 0.9;
        let centre = (p0.x - r * p0.psi.sin(), p0.y + r * p0.psi.cos());
        let d = ((q.x - centre.0).powi(2) + (q.y - centre.1).powi(2)).sqrt();
        assert!((d - r).abs() < 1e-14);
    }

    #[test]
    fn straight_line_when_omega_is_zero() {
        let p = unicycle_exact(Pose::new(0.0, 0.0, 0.0), 0.5, 0.0, 2.0);
        assert_eq!((p.x, p.y, p.psi), (1.0, 0.0, 0.0));
    }
}
