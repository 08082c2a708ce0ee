//! DC gearmotor, quasi-static in current (no inductance):
//! i = (V − k ω)/R, clamped to ±current_limit, and the torque at the wheel
//!
//!   τ = τ_m − b ω,   τ_m = η k i   when k i ω ≥ 0 (motoring),
//!                    τ_m = k i / η when k i ω < 0 (generating),
//!
//! with k = k_t N = k_e N seen at the wheel. The gearbox loses the fraction
//! 1 − η of the power flowing through it, whichever way it flows: motoring,
//! the motor's k i ω reaches the wheel as η k i ω; generating (back-driven, as
//! when braking), the wheel's power −τ_m ω > 0 flows into the motor, whose
//! shaft takes −k i ω = η (−τ_m ω) of it, so τ_m = k i / η. Either way the electrical power minus the
//! power at the wheel, V i − τ_m ω = R i² + k i ω − τ_m ω, is at least the
//! copper loss R i²: the motor and gearbox never create energy. (η k i in both
//! quadrants would give R i² + (1 − η) k i ω < R i² when generating.)
//!
//! The torque graph jumps at ω = 0 (between η k i and k i / η) but is
//! decreasing in ω, so the implicit spin step has exactly one solution:
//! [`DcMotor::advance_spin`].

use crate::model::robot::Robot;

/// One DC gearmotor seen at the wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcMotor {
    /// Battery voltage, the limit of the terminal voltage \[V\].
    pub v_max: f64,
    /// Winding resistance \[Ω\].
    pub resistance: f64,
    /// k N: torque constant through the gears [N m/A] = back-EMF constant at the wheel [V s/rad].
    pub k: f64,
    /// Gearbox efficiency η.
    pub eta: f64,
    /// Viscous friction at the wheel [N m s/rad].
    pub viscous: f64,
    /// Winding current limit \[A\], if any.
    pub current_limit: Option<f64>,
}

/// The result of advancing one wheel's spin under its motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpinUpdate {
    /// Wheel speed after the step [rad/s].
    pub omega: f64,
    /// The gearbox's torque at the wheel over the step, before the viscous
    /// drag [N m]: η k i motoring, k i / η generating, in between when the
    /// wheel stops in the step.
    pub motor_torque: f64,
    /// Torque at the wheel over the step, net of the viscous drag [N m].
    pub torque: f64,
    /// Winding current over the step [A].
    pub current: f64,
    /// The winding current hit its limit.
    pub current_limited: bool,
}

/// One linear piece of a motor's torque graph at the wheel: τ_m = τ₀ − s ω
/// ([`DcMotor::branch_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueBranch {
    /// τ₀ [N m].
    pub tau0: f64,
    /// s [N m s/rad].
    pub slope: f64,
    /// The gearbox factor: η motoring, 1/η generating.
    pub factor: f64,
    /// The winding current when it is at the driver's limit [A].
    pub limited_current: Option<f64>,
}

impl TorqueBranch {
    /// The same piece of the graph: the same regime and limit state.
    pub fn same_piece(&self, other: &TorqueBranch) -> bool {
        self.factor == other.factor
            && self.limited_current.map(f64::signum) == other.limited_current.map(f64::signum)
    }
}

impl DcMotor {
    pub fn from_robot(robot: &Robot) -> Self {
        let m = &robot.motor;
        Self {
            v_max: m.battery_voltage,
            resistance: m.resistance,
            k: m.torque_constant * m.gear_ratio,
            eta: m.gear_efficiency,
            viscous: m.viscous_friction,
            current_limit: m.current_limit,
        }
    }

    /// Clamp a terminal voltage to the battery; true when it was clamped.
    pub fn clamp_voltage(&self, v: f64) -> (f64, bool) {
        let c = v.clamp(-self.v_max, self.v_max);
        (c, c != v)
    }

    /// Winding current at voltage `v` and wheel speed `omega`, and whether it was limited.
    pub fn current(&self, v: f64, omega: f64) -> (f64, bool) {
        let i = (v - self.k * omega) / self.resistance;
        match self.current_limit {
            Some(lim) if i.abs() > lim => (lim.copysign(i), true),
            _ => (i, false),
        }
    }

    /// The gearbox factor at the wheel for current `i` at wheel speed
    /// `omega`: η motoring (k i ω ≥ 0, power flows from the motor to the
    /// wheel), 1/η generating (k i ω < 0, power flows from the wheel into the
    /// motor): the torque before the viscous drag is this times k i.
    pub fn gear_factor(&self, i: f64, omega: f64) -> f64 {
        self.factor_for_power(self.k * i * omega)
    }

    /// η where the motor's power `p` (k i ω, or anything of its sign) is
    /// delivered to the wheel (p ≥ 0), 1/η where the wheel drives the motor.
    fn factor_for_power(&self, p: f64) -> f64 {
        if p >= 0.0 { self.eta } else { 1.0 / self.eta }
    }

    /// Torque at the wheel [N m] at voltage `v` and wheel speed `omega`, net
    /// of the viscous drag: c k i − b ω with c = [`DcMotor::gear_factor`].
    pub fn torque(&self, v: f64, omega: f64) -> f64 {
        let (i, _) = self.current(v, omega);
        self.gear_factor(i, omega) * self.k * i - self.viscous * omega
    }

    /// The terminal voltage that makes the torque at the wheel, net of the
    /// viscous drag, `torque` [N m] at wheel speed `omega` (the inverse of
    /// [`DcMotor::torque`]), within the current limit and the battery; the
    /// second value says whether a limit kept it from `torque`.
    pub fn holding_voltage(&self, omega: f64, torque: f64) -> (f64, bool) {
        // The gearbox torque τ_m = τ + b ω has the sign of k i, so its
        // regime is that of τ_m ω: motoring i = τ_m/(η k), generating η τ_m/k.
        let tau_m = torque + self.viscous * omega;
        let mut i = tau_m / (self.factor_for_power(tau_m * omega) * self.k);
        let limited = self.current_limit.is_some_and(|lim| i.abs() > lim);
        if let Some(lim) = self.current_limit.filter(|_| limited) {
            i = lim.copysign(i);
        }
        let (v, clamped) = self.clamp_voltage(self.k * omega + self.resistance * i);
        (v, limited || clamped)
    }

    /// Advance a wheel of spin inertia `j` over `dt` under this motor alone, implicit in
    /// ω for the back-EMF and viscous terms (stable for any `dt`): the motor's own
    /// electrical time constant J R/(η k²) is only ~10 ms for the Garcia's free wheel.
    ///
    /// The step solves J (ω' − ω)/dt ∈ T(ω') − b ω' with T the gearbox torque
    /// at ω' (see the module docs). T is decreasing in ω' (the current falls
    /// with ω', c k i rises with i in either regime, and at ω' = 0 T jumps
    /// down from k i/η to η k i for i > 0, from η k i to k i/η for i < 0) while
    /// the left side increases, so there is one solution: the step with the
    /// motoring factor η if its end is motoring, else with 1/η if its end is
    /// generating, else the wheel stops, ω' = 0, with the T in between,
    /// −J ω/dt, that stops it.
    pub fn advance_spin(&self, v: f64, omega: f64, j: f64, dt: f64) -> SpinUpdate {
        for (c, motoring) in [(self.eta, true), (1.0 / self.eta, false)] {
            let (w, i, limited) = self.spin_at_factor(c, v, omega, j, dt);
            let p = self.k * i * w;
            if (motoring && p >= 0.0) || (!motoring && p < 0.0) {
                let tau_m = c * self.k * i;
                return SpinUpdate {
                    omega: w,
                    motor_torque: tau_m,
                    torque: tau_m - self.viscous * w,
                    current: i,
                    current_limited: limited,
                };
            }
        }
        // Neither regime's end is its own: ω' = 0, J (0 − ω)/dt = τ_m − b·0,
        // and τ_m lies between η k i and k i/η at i = i(V, 0) (monotone graph).
        let (i, limited) = self.current(v, 0.0);
        let tau_m = -j * omega / dt;
        SpinUpdate {
            omega: 0.0,
            motor_torque: tau_m,
            torque: tau_m,
            current: i,
            current_limited: limited,
        }
    }

    /// The linear piece of the gearbox torque graph at voltage `v` and wheel
    /// speed `omega`: τ_m = τ₀ − s ω with τ₀ = c k V/R, s = c k²/R while the
    /// current is free, τ₀ = c k i_lim, s = 0 while it is limited (c the
    /// gearbox factor of the regime at `omega`, [`DcMotor::gear_factor`]).
    pub fn branch_at(&self, v: f64, omega: f64) -> TorqueBranch {
        let (i, limited) = self.current(v, omega);
        let c = self.gear_factor(i, omega);
        if limited {
            TorqueBranch {
                tau0: c * self.k * i,
                slope: 0.0,
                factor: c,
                limited_current: Some(i),
            }
        } else {
            TorqueBranch {
                tau0: c * self.k * v / self.resistance,
                slope: c * self.k * self.k / self.resistance,
                factor: c,
                limited_current: None,
            }
        }
    }

    /// The spin step of a wheel of inertia `j` from `omega` over `dt` on
    /// `branch`, implicit in its end speed ω′ with the rim impulse −r P_t of
    /// the contact still to come:
    ///
    ///   J (ω′ − ω) = Δt (τ₀ − (s + b) ω′) − r P_t
    ///   ⇔ ω′ = ω_free − r P_t / J_c,   J_c = J + Δt (s + b),
    ///   ω_free = (J ω + Δt τ₀) / J_c.
    ///
    /// Returns (ω_free, J_c): the contact solve spins the wheel with the
    /// inertia J_c, so the motor's torque and back-EMF are those of the end
    /// speed of the contact-coupled wheel, not of the wheel spun alone.
    pub fn coupled_spin(&self, branch: &TorqueBranch, omega: f64, j: f64, dt: f64) -> (f64, f64) {
        let j_c = j + dt * (branch.slope + self.viscous);
        ((j * omega + dt * branch.tau0) / j_c, j_c)
    }

    /// The step that ended at `omega` on `branch` at voltage `v`: the
    /// gearbox torque τ₀ − s ω, the current and the net torque.
    pub fn on_branch(&self, branch: &TorqueBranch, v: f64, omega: f64) -> SpinUpdate {
        let tau_m = branch.tau0 - branch.slope * omega;
        let current = branch
            .limited_current
            .unwrap_or((v - self.k * omega) / self.resistance);
        SpinUpdate {
            omega,
            motor_torque: tau_m,
            torque: tau_m - self.viscous * omega,
            current,
            current_limited: branch.limited_current.is_some(),
        }
    }

    /// The implicit spin step with the gearbox factor `c` held: end speed,
    /// current and whether the current hit its limit.
    fn spin_at_factor(&self, c: f64, v: f64, omega: f64, j: f64, dt: f64) -> (f64, f64, bool) {
        let gain = c * self.k / self.resistance;
        // Unlimited current: J (ω' − ω)/dt = c k (V − k ω')/R − b ω'.
        let w = (j * omega + dt * gain * v) / (j + dt * (gain * self.k + self.viscous));
        let (i, limited) = self.current(v, w);
        if limited {
            // c k i(ω') falls with ω': past the limit at the unlimited
            // solution, the solution has the current at its limit too:
            // J (ω' − ω)/dt = c k i_lim − b ω'.
            let w = (j * omega + dt * c * self.k * i) / (j + dt * self.viscous);
            (w, i, true)
        } else {
            (w, i, false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::plant::twin::test_rng::Rng;

    #[test]
    fn free_wheel_settles_at_no_load_speed() {
        let robot = Robot::garcia();
        let m = DcMotor::from_robot(&robot);
        let j = robot.wheel_spin_inertia();
        let mut w = 0.0;
        for _ in 0..5000 {
            w = m.advance_spin(m.v_max, w, j, 1e-3).omega;
        }
        let w0 = robot.no_load_wheel_speed();
        assert!((w - w0).abs() < 1e-9 * w0, "{w} vs {w0}");
        // Large dt stays stable (implicit in ω).
        let w1 = m.advance_spin(m.v_max, 0.0, j, 10.0).omega;
        assert!(w1 > 0.0 && w1 <= w0 * (1.0 + 1e-12));
    }

    #[test]
    fn holding_voltage_inverts_the_torque() {
        let robot = Robot::garcia();
        let m = DcMotor::from_robot(&robot);
        for (omega, tau) in [(5.0, 0.02), (-3.0, 0.05), (8.0, -0.03), (0.0, 0.0)] {
            let (v, limited) = m.holding_voltage(omega, tau);
            assert!(!limited);
            assert!(
                (m.torque(v, omega) - tau).abs() < 1e-14,
                "{omega} {tau}: {v} V"
            );
        }
        // Past the battery: clamped, and said so.
        let (v, limited) = m.holding_voltage(1e3, 0.0);
        assert!(limited && v == m.v_max);
    }

    fn turtlebot3() -> Robot {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/turtlebot3_burger.toml");
        Robot::load(&path).unwrap()
    }

    /// Energy in one step of the motor alone: the battery's V i Δt minus the
    /// gearbox's work on the wheel τ_m (ω₀ + ω₁)/2 Δt (what the energy books
    /// count) is never below the copper loss R i² Δt: the motor and gearbox
    /// create no energy, motoring or generating, limited or not. Random
    /// voltages, speeds and step sizes on both assets, with and without a
    /// current limit. (With viscous drag the discrete step keeps this while
    /// b Δt/J ≤ 2(1 − η)/η: a motoring wheel slowed by the drag has
    /// ω₁ ≥ J ω₀/(J + b Δt) ≥ η (ω₀ + ω₁)/2. That is Δt ≤ 2.5 s on the Garcia.)
    #[test]
    fn no_spin_step_creates_energy_in_either_quadrant() {
        let mut rng = Rng(11);
        for robot in [Robot::garcia(), turtlebot3()] {
            let j = robot.wheel_spin_inertia();
            let w_nl = robot.no_load_wheel_speed();
            for limit in [robot.motor.current_limit, None, Some(0.2)] {
                let mut m = DcMotor::from_robot(&robot);
                m.current_limit = limit;
                let dt_max = if m.viscous > 0.0 {
                    (2.0 * (1.0 - m.eta) / m.eta * j / m.viscous).min(0.1)
                } else {
                    0.1
                };
                let (mut generating, mut motoring, mut stopped, mut limited) = (0, 0, 0, 0);
                for _ in 0..20_000 {
                    let v = rng.range(-m.v_max, m.v_max);
                    let w0 = rng.range(-1.5 * w_nl, 1.5 * w_nl);
                    let dt = rng.range(1e-5f64.ln(), dt_max.ln()).exp();
                    let u = m.advance_spin(v, w0, j, dt);
                    let electrical = v * u.current * dt;
                    let work = u.motor_torque * 0.5 * (w0 + u.omega) * dt;
                    let copper = m.resistance * u.current * u.current * dt;
                    let scale = electrical.abs() + work.abs() + copper;
                    assert!(
                        electrical - work >= copper - 1e-12 * scale,
                        "V {v} ω₀ {w0} dt {dt} limit {limit:?}: {u:?}: \
                         V i dt − τ_m ω̄ dt = {} < R i² dt = {copper}",
                        electrical - work
                    );
                    let p = m.k * u.current * u.omega;
                    if u.omega == 0.0 {
                        stopped += 1;
                    } else if p < 0.0 {
                        generating += 1;
                    } else {
                        motoring += 1;
                    }
                    limited += usize::from(u.current_limited);
                }
                // Every branch was exercised.
                assert!(
                    generating > 1000 && motoring > 1000,
                    "{generating} {motoring}"
                );
                assert!(stopped > 10, "{stopped}");
                assert_eq!(limited > 0, limit.is_some(), "{limited}");
            }
        }
    }

    /// Every step lands on the motor's torque graph and balances the spin:
    /// J (ω₁ − ω₀)/Δt = τ_m − b ω₁, the current i(V, ω₁) (limited), and τ_m
    /// = η k i where k i ω₁ > 0, k i/η where k i ω₁ < 0, between the two at
    /// a standstill.
    #[test]
    fn a_spin_step_solves_the_implicit_equation_on_the_torque_graph() {
        let mut rng = Rng(5);
        for robot in [Robot::garcia(), turtlebot3()] {
            let m = DcMotor::from_robot(&robot);
            let j = robot.wheel_spin_inertia();
            let w_nl = robot.no_load_wheel_speed();
            for _ in 0..20_000 {
                let v = rng.range(-m.v_max, m.v_max);
                let w0 = rng.range(-1.5 * w_nl, 1.5 * w_nl);
                let dt = rng.range(1e-5f64.ln(), 0.1f64.ln()).exp();
                let u = m.advance_spin(v, w0, j, dt);
                let tol = 1e-12 * (j * w0.abs() / dt + m.k * u.current.abs() / m.eta + 1e-3);
                let balance = j * (u.omega - w0) / dt - (u.motor_torque - m.viscous * u.omega);
                assert!(balance.abs() < tol, "{v} {w0} {dt}: {u:?} ({balance})");
                assert_eq!((u.current, u.current_limited), m.current(v, u.omega));
                let (a, b) = (m.eta * m.k * u.current, m.k * u.current / m.eta);
                let p = m.k * u.current * u.omega;
                if p > 0.0 {
                    assert!((u.motor_torque - a).abs() < tol, "{u:?}");
                } else if p < 0.0 {
                    assert!((u.motor_torque - b).abs() < tol, "{u:?}");
                } else {
                    assert!(u.motor_torque >= a.min(b) - tol && u.motor_torque <= a.max(b) + tol);
                }
                assert_eq!(u.torque, u.motor_torque - m.viscous * u.omega);
            }
        }
    }

    /// A wheel back-driven at steady speed by an external torque, the motor's
    /// terminals shorted (V = 0): the winding carries i = −k ω/R and the
    /// gearbox brakes the wheel with k²ω/(η R) (the motor's k i ω = −k²ω²/R
    /// is η of the power the wheel puts in), plus the viscous b ω. The
    /// external torque steps the wheel before each motor step, as the
    /// contacts do in the twin; at the steady state the motor step takes back
    /// exactly what the torque put in.
    #[test]
    fn a_shorted_back_driven_wheel_brakes_with_k_squared_omega_over_eta_r() {
        for robot in [Robot::garcia(), turtlebot3()] {
            let mut m = DcMotor::from_robot(&robot);
            m.current_limit = None;
            let j = robot.wheel_spin_inertia();
            let dt = 1e-3;
            for tau_ext in [0.02, -0.05] {
                let (mut w, mut u) = (0.0, m.advance_spin(0.0, 0.0, j, dt));
                for _ in 0..20_000 {
                    u = m.advance_spin(0.0, w + tau_ext * dt / j, j, dt);
                    w = u.omega;
                }
                let brake = m.k * m.k / (m.eta * m.resistance);
                let w_hand = tau_ext / (brake + m.viscous);
                assert!((w - w_hand).abs() < 1e-9 * w_hand.abs(), "{w} vs {w_hand}");
                let i_hand = -m.k * w_hand / m.resistance;
                assert!((u.current - i_hand).abs() < 1e-9 * i_hand.abs());
                assert!(
                    (u.motor_torque + brake * w_hand).abs() < 1e-9 * tau_ext.abs(),
                    "{} vs −{}",
                    u.motor_torque,
                    brake * w_hand
                );
                assert!((u.torque + tau_ext).abs() < 1e-9 * tau_ext.abs());
            }
        }
    }

    /// The spin step is continuous in the initial speed, also across a
    /// standstill where the regime changes: the implicit step of a monotone
    /// torque graph is non-expansive, |ω₁(a) − ω₁(b)| ≤ |a − b|. Swept over a
    /// band of initial speeds around 0 wide enough for the step to end at
    /// ω₁ = 0 and on either side.
    #[test]
    fn the_spin_step_is_continuous_across_a_standstill() {
        for robot in [Robot::garcia(), turtlebot3()] {
            let m = DcMotor::from_robot(&robot);
            let j = robot.wheel_spin_inertia();
            for (v, dt) in [(2.0, 1e-3), (-5.0, 1e-3), (0.5, 1e-2), (m.v_max, 2e-4)] {
                let (i0, _) = m.current(v, 0.0);
                // The band of ω₀ that stops in the step: J |ω₀|/Δt up to k |i|/η.
                let band = 2.0 * m.k * i0.abs() / m.eta * dt / j;
                let n = 4001;
                let mut prev: Option<(f64, f64)> = None;
                let mut stopped = 0;
                for s in 0..n {
                    let w0 = band * (2.0 * s as f64 / (n - 1) as f64 - 1.0);
                    let w1 = m.advance_spin(v, w0, j, dt).omega;
                    stopped += usize::from(w1 == 0.0);
                    if let Some((a, b)) = prev {
                        assert!(
                            (w1 - b).abs() <= (w0 - a).abs() * (1.0 + 1e-9),
                            "V {v} dt {dt}: ω₀ {a} → {b}, {w0} → {w1}"
                        );
                    }
                    prev = Some((w0, w1));
                }
                assert!(stopped > 10 && stopped < n - 10, "{stopped}");
                // Right at 0 from either side.
                let (l, r) = (
                    m.advance_spin(v, -1e-12, j, dt),
                    m.advance_spin(v, 1e-12, j, dt),
                );
                assert!((l.omega - r.omega).abs() <= 2e-12, "{l:?} {r:?}");
                assert!((l.motor_torque - r.motor_torque).abs() < 1e-9 * i0.abs() * m.k);
            }
        }
    }

    #[test]
    fn stall_current_is_limited() {
        let robot = Robot::garcia();
        let m = DcMotor::from_robot(&robot);
        let (i, lim) = m.current(m.v_max, 0.0);
        if let Some(l) = m.current_limit {
            assert!(lim == (m.v_max / m.resistance > l));
            assert!(i.abs() <= l);
        }
    }
}
