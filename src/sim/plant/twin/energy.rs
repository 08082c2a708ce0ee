//! The twin's energy books, kept every physics step.
//!
//! A step changes the kinetic energy of the chassis (translation and yaw)
//! and of the two wheel spins in stages, each accounted exactly for the
//! discrete scheme, so that
//!
//!   motor work − friction loss − caster loss − viscous loss = ΔKE
//!
//! closes to round-off while rapier's step leaves the velocities alone (no
//! arena contact); a collision's loss shows up as the residual.
//!
//! - Motor stage (implicit in ω): J(ω₁ − ω₀) = Δt (τ_m − b ω₁) with τ_m the
//!   gearbox's torque at the wheel in the step's regime (η k i motoring,
//!   k i/η generating, in between when the wheel stops: `DcMotor`), so
//!   ½J(ω₁² − ω₀²) = Δt τ_m (ω₀+ω₁)/2 − Δt b ω₁ (ω₀+ω₁)/2: the motor's work
//!   at the wheel before the drag, ∫ τ_m ω dt, and the viscous loss.
//! - An impulse P at a point of a rigid system whose velocity goes from v⁻
//!   to v⁺ changes its kinetic energy by exactly P·(v⁻ + v⁺)/2; for the
//!   wheel contacts the velocity is the slip (the rim moves too), so the
//!   friction loss is −J·(s⁻ + s⁺)/2 summed over the wheels.
//! - The battery delivers V i Δt per step and motor (negative when
//!   regenerating). It is not in the balance above: V i − τ_m ω is what the
//!   winding and the gearbox turn into heat, never less than R i² (the
//!   motor creates no energy in either regime).

use super::motor::{DcMotor, SpinUpdate};

/// Running totals [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyLedger {
    /// ∫ Σ τ_m ω dt: the motors' work on the wheels, before the viscous drag
    /// (τ_m = η k i motoring, k i/η generating).
    pub motor_work: f64,
    /// Σ −J·(s⁻ + s⁺)/2 over the wheel–floor impulses.
    pub friction_loss: f64,
    /// Σ −P·(v⁻ + v⁺)/2 over the caster's rolling-resistance impulses.
    pub caster_loss: f64,
    /// ∫ Σ b ω² dt.
    pub viscous_loss: f64,
    /// ∫ Σ V i dt: drawn from the battery.
    pub electrical: f64,
}

impl EnergyLedger {
    /// One motor's stage of `dt`: at `voltage`, its wheel went from `w0` to
    /// `u.omega` with winding current `u.current` and gearbox torque
    /// `u.motor_torque` (before the drag).
    pub fn motor(&mut self, dt: f64, motor: &DcMotor, voltage: f64, w0: f64, u: &SpinUpdate) {
        let mean = 0.5 * (w0 + u.omega);
        self.motor_work += dt * u.motor_torque * mean;
        self.viscous_loss += dt * motor.viscous * u.omega * mean;
        self.electrical += dt * voltage * u.current;
    }
}

/// Kinetic-energy change of a rigid system from impulse `p` at a point whose
/// velocity (or slip) goes from `before` to `after`: p·(before + after)/2.
pub fn impulse_work(p: [f64; 2], before: [f64; 2], after: [f64; 2]) -> f64 {
    0.5 * (p[0] * (before[0] + after[0]) + p[1] * (before[1] + after[1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impulse_work_is_the_kinetic_energy_change_of_a_rigid_body() {
        // A 2 kg disc, I = 0.03, hit off-centre: ΔKE equals P·(v⁻ + v⁺)/2 at the point.
        let (m, i) = (2.0, 0.03);
        let (v0, w0) = ([0.3, -0.2], 1.5);
        let r = [0.1, 0.05];
        let p = [0.4, 0.7];
        let at = |v: [f64; 2], w: f64| [v[0] - w * r[1], v[1] + w * r[0]];
        let v1 = [v0[0] + p[0] / m, v0[1] + p[1] / m];
        let w1 = w0 + (r[0] * p[1] - r[1] * p[0]) / i;
        let ke = |v: [f64; 2], w: f64| 0.5 * m * (v[0] * v[0] + v[1] * v[1]) + 0.5 * i * w * w;
        let de = ke(v1, w1) - ke(v0, w0);
        assert!((impulse_work(p, at(v0, w0), at(v1, w1)) - de).abs() < 1e-14);
    }
}
