//! `maneuvering`: the paper's law (Reyes-Báez, Rodríguez-Cortés, Velasco-Villa,
//! "Nonlinear Maneuvering Control Design for a Wheeled Mobile Robot of the type
//! (2,0)"), exactly as derived in docs/controllers.md (with its errata):
//! a backstepping law for (v, ω) (eqs. 26–27 / 36–37), the speed-assignment law
//! for ω̇_s (eq. 29) and the path parameter dynamics θ̇ = v_s − ω_s
//! (Definition 3). The wheel speeds of eq. 39 are shared by every law
//! ([`super::wheel_speeds`]).
//!
//! Assumptions: the unicycle of eq. 3, a regular C² path, |ζ| < π/2 for Ẇ ≤ 0.
//!
//! Gains (`[controller.gains]`, all > 0, required when `kind = "maneuvering"`):
//!
//! | key | unit (from the law's terms) | paper (Table I) | role |
//! |---|---|---|---|
//! | `gamma` | 1/m² (γ y_e v_r adds to ω) | 50 | weight of the position errors against ζ |
//! | `k1` | 1/s | 1.22 | along-track error x_e (printed "k") |
//! | `k2` | 1/s | 1.55 | backstepping variable ζ |
//! | `k3` | 1/s | 1.1 | damping of the speed-assignment state ω_s |
//!
//! (The paper's φ(z) = atan(v_r y_e) and W mix units; the table gives the units
//! each gain has in the term of v, ω or ω̇_s it multiplies.)

use serde::Deserialize;

use super::{ControllerState, LawOutput, PostureError, sinc};
use crate::error::{Checker, ConfigError};
use crate::model::geometry::Pose;
use crate::model::reference_path::Path;

/// Gains γ, k₁, k₂, k₃ (all > 0). The paper's Table I prints k₁ as "k".
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub gamma: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
}

impl Gains {
    /// The paper's Table I.
    pub const PAPER: Gains = Gains {
        gamma: 50.0,
        k1: 1.22,
        k2: 1.55,
        k3: 1.1,
    };
}

impl Gains {
    /// γ, k₁, k₂, k₃ against the registry's ranges (`controller.gains.*`).
    pub fn validate(&self, c: &Checker<'_>) -> Result<(), ConfigError> {
        c.param("controller.gains.gamma", self.gamma)?;
        c.param("controller.gains.k1", self.k1)?;
        c.param("controller.gains.k2", self.k2)?;
        c.param("controller.gains.k3", self.k3)?;
        Ok(())
    }
}

/// An external correction of the path parameter's speed, θ̇ = v_s − ω_s + u_c,
/// and its derivative u̇_c (e.g. the coordination term of
/// [`crate::sim::coordination`]). The backstepping sees it through
/// v_r = θ̇ s and v̇_r (docs/controllers.md, "Coordination: a correction of
/// the along-path speed").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedCorrection {
    /// u_c \[1/s\].
    pub u: f64,
    /// u̇_c \[1/s²\].
    pub u_dot: f64,
}

impl SpeedCorrection {
    /// No correction: the single-robot law, bit for bit.
    pub const NONE: SpeedCorrection = SpeedCorrection { u: 0.0, u_dot: 0.0 };
}

/// Evaluate the law at `pose` with controller states `st` and desired speed
/// (v_d, v̇_d). Pure: no state is changed.
pub fn evaluate(
    path: &dyn Path,
    gains: &Gains,
    st: ControllerState,
    pose: Pose,
    v_d: f64,
    v_d_dot: f64,
) -> LawOutput {
    evaluate_corrected(path, gains, st, pose, [v_d, v_d_dot], SpeedCorrection::NONE)
}

/// [`evaluate`] with the path parameter's speed corrected by `corr`:
/// θ̇ = v_s − ω_s + u_c, so v_r = v_d + (u_c − ω_s) s and
/// v̇_r = v̇_d + (u̇_c − ω̇_s) s + (u_c − ω_s) s' θ̇. Pure.
pub fn evaluate_corrected(
    path: &dyn Path,
    gains: &Gains,
    st: ControllerState,
    pose: Pose,
    [v_d, v_d_dot]: [f64; 2],
    corr: SpeedCorrection,
) -> LawOutput {
    let Gains { gamma, k1, k2, k3 } = *gains;
    let pp = path.eval(st.theta);
    let s = pp.s();
    let psi_r = pp.psi_r();

    let (theta_dot, v_r, omega_r, v_r_dot0) =
        reference_speeds(&pp, st.omega_s, [v_d, v_d_dot], corr);

    // Errors in the robot frame (eq. 17). ψ_e comes from its sine and cosine
    // (angle difference of the unit vectors), which wraps it into (−π, π].
    let PostureError {
        x_e,
        y_e,
        sin_psi_e,
        cos_psi_e,
        psi_e,
    } = PostureError::at(&pp, s, pose);

    // Backstepping variable (eq. 20) with φ = atan (eq. 35c);
    // cos φ = 1/√(1+z²), sin φ = z/√(1+z²), φ' = 1/(1+z²).
    let z = v_r * y_e;
    let phi = z.atan();
    let dphi = 1.0 / (1.0 + z * z);
    let cos_phi = dphi.sqrt();
    let sin_phi = z * cos_phi;
    let zeta = psi_e + phi;
    let sinc_zeta = sinc(zeta);

    // ω of eq. 27 / 36.
    let omega = omega_r
        + dphi * (v_r_dot0 * y_e + v_r * v_r * sin_psi_e)
        + gamma * y_e * v_r * sinc_zeta * cos_phi
        + k2 * zeta;
    // v of eq. 26 / 37 (uses ω).
    let v = v_r * cos_psi_e - zeta * omega * v_r * dphi / gamma + k1 * x_e;
    // ω̇_s of eq. 29 with ∂v_r/∂ω_s = −s (errata of eq. 38).
    let omega_s_dot = -k3 * st.omega_s + zeta * dphi * s * y_e / gamma;

    // Lyapunov function (eq. 23) and its derivative along the continuous loop.
    let errors = [x_e, y_e, zeta];
    let (w, w_dot) = lyapunov(gains, st.omega_s, errors, [v_r, sin_phi], omega_s_dot);

    LawOutput {
        v,
        omega,
        theta: st.theta,
        theta_dot,
        omega_s_dot,
        x_e,
        y_e,
        psi_e,
        zeta,
        omega_s: st.omega_s,
        w,
        w_dot,
        v_d,
        reference: Pose::new(pp.p.x, pp.p.y, psi_r),
        warning: None,
    }
}

/// The virtual reference's θ̇, v_r, ω_r and v̇_r⁰ (the part of v̇_r without
/// ω̇_s) at `pp`, with the speed correction `corr`.
fn reference_speeds(
    pp: &crate::model::reference_path::PathPoint,
    omega_s: f64,
    [v_d, v_d_dot]: [f64; 2],
    corr: SpeedCorrection,
) -> (f64, f64, f64, f64) {
    let (s, s_prime, c) = (pp.s(), pp.s_prime(), pp.c());
    // Speed assignment: v_s = v_d / s (eq. 10), θ̇ = v_s − ω_s (Definition 3).
    let v_s = v_d / s;
    let mut theta_dot = v_s - omega_s;
    // The correction enters only when present, so that without one every
    // operation (and every bit) is the single-robot law's.
    let corrected = corr != SpeedCorrection::NONE;
    if corrected {
        theta_dot += corr.u;
    }
    // Reference control (eqs. 15–16 with ψ_r by atan2): v_r = θ̇ s = v_d − ω_s s, ω_r = θ̇ c.
    let v_r = theta_dot * s;
    let omega_r = theta_dot * c;
    // v̇_r without its ω̇_s part: v̇_r = v̇_d − ω̇_s s − ω_s s' θ̇ (replaces eqs. 35d–35f).
    let mut v_r_dot0 = v_d_dot - omega_s * s_prime * theta_dot;
    if corrected {
        // + u̇_c s + u_c s' θ̇: the correction's share of v̇_r (docs/controllers.md).
        v_r_dot0 += corr.u_dot * s + corr.u * s_prime * theta_dot;
    }
    (theta_dot, v_r, omega_r, v_r_dot0)
}

/// The Lyapunov function W (eq. 23) and its derivative Ẇ along the
/// continuous loop, at the errors `[x_e, y_e, ζ]`, ω_s, `[v_r, sin φ]` and ω̇_s.
fn lyapunov(
    gains: &Gains,
    omega_s: f64,
    [x_e, y_e, zeta]: [f64; 3],
    [v_r, sin_phi]: [f64; 2],
    omega_s_dot: f64,
) -> (f64, f64) {
    let Gains { gamma, k1, k2, k3 } = *gains;
    let cos_zeta = zeta.cos();
    let w = 0.5 * x_e * x_e
        + 0.5 * y_e * y_e
        + zeta * zeta / (2.0 * gamma)
        + 0.5 * k3 * omega_s * omega_s;
    let w_dot = -k1 * x_e * x_e
        - y_e * v_r * cos_zeta * sin_phi
        - k2 / gamma * zeta * zeta
        - omega_s_dot * omega_s_dot;
    (w, w_dot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::controller::test_support::{paper_eight, w_dot_by_differences};

    #[test]
    fn gains_validate_against_the_registry() {
        let c = crate::error::Checker::new(std::path::Path::new("s.toml"));
        assert!(Gains::PAPER.validate(&c).is_ok());
        let bad = Gains {
            k2: -1.0,
            ..Gains::PAPER
        };
        assert_eq!(
            bad.validate(&c).unwrap_err().to_string(),
            "s.toml: `controller.gains.k2`: must be > 0, got -1"
        );
        let tiny = Gains {
            gamma: 1e-9,
            ..Gains::PAPER
        };
        let e = tiny.validate(&c).unwrap_err();
        assert_eq!(e.key, "controller.gains.gamma");
        assert!(e.reason.contains("≥ 1e-6 1/m²"), "{e}");
    }

    /// ζ̇ and every other derivative the law relies on, checked against finite
    /// differences of the errors along the closed loop: the closed-form Ẇ must
    /// equal dW/dt computed by differencing W along an exact short motion.
    #[test]
    fn closed_form_w_dot_matches_finite_difference_of_w() {
        let path = paper_eight();
        let gains = Gains::PAPER;
        let cases = [
            (
                Pose::new(0.4946, 1.2820, -2.8705),
                ControllerState {
                    theta: 0.0,
                    omega_s: 0.1,
                },
                0.25,
                0.0,
            ),
            (
                Pose::new(0.9, 0.3, 1.2),
                ControllerState {
                    theta: 0.4,
                    omega_s: -0.05,
                },
                0.3,
                0.05,
            ),
            (
                Pose::new(-0.5, -0.7, 2.9),
                ControllerState {
                    theta: 2.1,
                    omega_s: 0.2,
                },
                -0.2,
                -0.1,
            ),
        ];
        for (pose, st, v_d0, v_d_dot) in cases {
            // v_d(τ) = v_d0 + τ v̇_d along the short motion.
            let eval = |tau: f64, st, pose| {
                evaluate(
                    path.as_ref(),
                    &gains,
                    st,
                    pose,
                    v_d0 + tau * v_d_dot,
                    v_d_dot,
                )
            };
            let fd = w_dot_by_differences(&eval, st, pose);
            let o = evaluate(path.as_ref(), &gains, st, pose, v_d0, v_d_dot);
            assert!(
                (fd - o.w_dot).abs() < 1e-6 * (1.0 + o.w_dot.abs()),
                "dW/dt by differences {fd} vs closed form {} at {pose:?}",
                o.w_dot
            );
        }
    }
}
