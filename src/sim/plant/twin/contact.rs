//! Wheel–floor contact: the chassis' velocity copy, the two wheel contacts of
//! a step (solved exactly by [`coulomb`]) and the caster's rolling resistance.

use rapier2d_f64::math::Vector;

use super::coulomb;

/// A working copy of the chassis velocity for the contact iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyVel {
    pub inv_mass: f64,
    pub inv_inertia: f64,
    /// World centre of mass [m].
    pub com: Vector,
    /// Velocity of the centre of mass [m/s].
    pub linvel: Vector,
    /// Yaw rate [rad/s].
    pub angvel: f64,
}

impl BodyVel {
    pub fn velocity_at(&self, p: Vector) -> Vector {
        self.linvel + (p - self.com).perp() * self.angvel
    }

    pub fn apply_impulse(&mut self, j: Vector, p: Vector) {
        self.linvel += j * self.inv_mass;
        self.angvel += (p - self.com).perp_dot(j) * self.inv_inertia;
    }
}

/// One wheel's contact for this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelContact {
    /// Contact point, world [m].
    pub point: Vector,
    /// Rolling direction (the heading) and the lateral direction.
    pub t: Vector,
    pub n: Vector,
    /// Friction-circle radius for this step: μ N Δt [N s].
    pub limit: f64,
}

/// How a wheel's friction grows with its slip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionLaw {
    /// Rigid Coulomb contact: no slip while the impulse stays within μ N Δt.
    Rigid,
    /// The slip tyre: force −(μ N / s_sat) s, up to μ N.
    Tyre { slip_saturation: f64 },
}

/// The solve's result per wheel, `[left, right]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactSolution {
    /// Impulse on the chassis (rolling, lateral) [N s].
    pub impulse: [[f64; 2]; 2],
    /// Slip before and after the impulses (longitudinal, lateral) [m/s].
    pub slip_before: [[f64; 2]; 2],
    pub slip: [[f64; 2]; 2],
    /// The wheel slid: its impulse is on the friction circle and its slip did not vanish.
    pub sliding: [bool; 2],
    /// Newton iterations of the solve (0 for a closed-form case), and whether it converged.
    pub iterations: u32,
    pub converged: bool,
}

/// Slip below this is rolling [m/s].
const SLIP_EPS: f64 = 1e-6;

/// Solve the two wheel contacts of this step exactly ([`coulomb::solve`]):
/// maximal dissipation on each friction circle μ N_i Δt, both wheels
/// together. Updates `body` and the wheel speeds `omega` (ΔL = −r_i J_t,
/// each wheel with its own radius and its own spin inertia: the wheel's J, or
/// the motor-coupled J_c of [`super::motor::DcMotor::coupled_spin`]) and
/// returns the impulses to apply to the chassis.
pub fn solve_wheels(
    body: &mut BodyVel,
    omega: &mut [f64; 2],
    contacts: &[WheelContact; 2],
    radii: [f64; 2],
    spin_inertia: [f64; 2],
    law: FrictionLaw,
) -> ContactSolution {
    let slip_of =
        |body: &BodyVel, omega: &[f64; 2], i: usize| slip_at(body, omega, contacts, radii, i);
    let (t, n) = (contacts[0].t, contacts[0].n);
    let axle = (contacts[0].point + contacts[1].point) * 0.5;
    // Reduced unknowns (J_tL, J_tR, J_n at the axle); see `coulomb`.
    let pts = [contacts[0].point, contacts[1].point, axle];
    let dirs = [t, t, n];
    // K = inv_mass dᵀd + inv_inertia (r × d)(r × d)ᵀ, symmetric.
    let arm = [0, 1, 2].map(|a| (pts[a] - body.com).perp_dot(dirs[a]));
    let mut k = [[0.0f64; 3]; 3];
    for a in 0..3 {
        for b in a..3 {
            let e = body.inv_mass * dirs[a].dot(dirs[b]) + arm[a] * arm[b] * body.inv_inertia;
            k[a][b] = e;
            k[b][a] = e;
        }
    }
    k[0][0] += radii[0] * radii[0] / spin_inertia[0];
    k[1][1] += radii[1] * radii[1] / spin_inertia[1];
    let slip_before = [slip_of(body, omega, 0), slip_of(body, omega, 1)];
    let limit = [contacts[0].limit, contacts[1].limit];
    let nu_min = match law {
        FrictionLaw::Rigid => [0.0; 2],
        FrictionLaw::Tyre { slip_saturation } => limit.map(|c| {
            if c > 0.0 {
                slip_saturation / c
            } else {
                f64::INFINITY
            }
        }),
    };
    let problem = coulomb::Problem {
        k,
        slip: [
            slip_before[0][0],
            slip_before[1][0],
            body.velocity_at(axle).dot(n),
        ],
        limit,
        nu_min,
    };
    let sol = coulomb::solve(&problem);
    for (i, c) in contacts.iter().enumerate() {
        let j = sol.impulse[i];
        body.apply_impulse(t * j[0] + n * j[1], c.point);
        omega[i] -= radii[i] * j[0] / spin_inertia[i];
    }
    let slip = [slip_of(body, omega, 0), slip_of(body, omega, 1)];
    let sliding = std::array::from_fn(|i| {
        sol.saturated(&problem, i) && slip[i][0].hypot(slip[i][1]) > SLIP_EPS
    });
    ContactSolution {
        impulse: sol.impulse,
        slip_before,
        slip,
        sliding,
        iterations: sol.iterations,
        converged: sol.converged,
    }
}

/// Slip of wheel i: (chassis point speed along the wheel − r_i ω_i, speed across it).
pub fn slip_at(
    body: &BodyVel,
    omega: &[f64; 2],
    contacts: &[WheelContact; 2],
    radii: [f64; 2],
    i: usize,
) -> [f64; 2] {
    let c = &contacts[i];
    let v = body.velocity_at(c.point);
    [v.dot(c.t) - radii[i] * omega[i], v.dot(c.n)]
}

/// Caster rolling resistance: c N opposing the velocity `v` of its contact point,
/// regularised linearly below `v_eps` so that it fades smoothly at rest [N].
pub fn caster_force(c_rr_n: f64, v: Vector, v_eps: f64) -> Vector {
    let s = v.length();
    if s == 0.0 {
        return Vector::ZERO;
    }
    -v * (c_rr_n / s.max(v_eps))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    use crate::sim::plant::twin::test_rng::Rng;

    /// A random chassis, pose, velocity, wheel spins and loads.
    struct Case {
        body: BodyVel,
        omega: [f64; 2],
        contacts: [WheelContact; 2],
        radii: [f64; 2],
        spin: f64,
        mass: f64,
        inertia: f64,
    }

    fn random_case(rng: &mut Rng) -> Case {
        let psi = rng.range(-3.2, 3.2);
        let p = Vector::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0));
        let t = Vector::new(psi.cos(), psi.sin());
        let n = t.perp();
        let (cx, cy) = (rng.range(-0.12, 0.06), rng.range(-0.04, 0.04));
        let (mass, inertia) = (rng.range(0.3, 8.0), rng.range(1e-3, 0.08));
        let half = rng.range(0.04, 0.25);
        let radii = [rng.range(0.02, 0.12), rng.range(0.02, 0.12)];
        let spin = rng.range(1e-5, 5e-3);
        let body = BodyVel {
            inv_mass: 1.0 / mass,
            inv_inertia: 1.0 / inertia,
            com: p + t * cx + n * cy,
            linvel: Vector::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
            angvel: rng.range(-6.0, 6.0),
        };
        let points = [p + n * half, p - n * half];
        // Some cases start near rolling at both wheels or at one, so that
        // wheels also grip, alone or together.
        let mode = rng.unit();
        let near = mode < 0.6;
        let gentle = [!(0.3..0.45).contains(&mode), mode < 0.45];
        let omega = std::array::from_fn(|i| {
            let rim = body.velocity_at(points[i]).dot(t);
            let slip = if near && gentle[i] {
                rng.range(-0.003, 0.003)
            } else {
                rng.range(-1.0, 1.0)
            };
            (rim - slip) / radii[i]
        });
        let g = 9.81 * mass * rng.range(0.2, 0.5) * 1e-3;
        let contacts = std::array::from_fn(|i| WheelContact {
            point: points[i],
            t,
            n,
            limit: g * rng.range(0.05, 1.2),
        });
        if near {
            // Gentle lateral motion too.
            let body_n = body.velocity_at((points[0] + points[1]) * 0.5).dot(n);
            let mut b = body;
            b.linvel -= n * (body_n * rng.range(0.98, 1.0));
            return Case {
                body: b,
                omega,
                contacts,
                radii,
                spin,
                mass,
                inertia,
            };
        }
        Case {
            body,
            omega,
            contacts,
            radii,
            spin,
            mass,
            inertia,
        }
    }

    fn solve_case(c: &Case, law: FrictionLaw) -> ContactSolution {
        let (mut body, mut omega) = (c.body, c.omega);
        solve_wheels(
            &mut body,
            &mut omega,
            &c.contacts,
            c.radii,
            [c.spin; 2],
            law,
        )
    }

    /// The state after applying `impulse` to a fresh copy of the case: the
    /// oracle for the solver's claims (body velocity, wheel spins, slips).
    fn after(c: &Case, impulse: &[[f64; 2]; 2]) -> (BodyVel, [f64; 2], [[f64; 2]; 2]) {
        let mut body = c.body;
        let mut omega = c.omega;
        for i in 0..2 {
            let k = &c.contacts[i];
            body.apply_impulse(k.t * impulse[i][0] + k.n * impulse[i][1], k.point);
            omega[i] -= c.radii[i] * impulse[i][0] / c.spin;
        }
        let slip = [0, 1].map(|i| slip_at(&body, &omega, &c.contacts, c.radii, i));
        (body, omega, slip)
    }

    fn kinetic_energy(c: &Case, body: &BodyVel, omega: &[f64; 2]) -> f64 {
        0.5 * c.mass * body.linvel.length_squared()
            + 0.5 * c.inertia * body.angvel * body.angvel
            + 0.5 * c.spin * (omega[0] * omega[0] + omega[1] * omega[1])
    }

    fn angle(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] * b[1] - a[1] * b[0])
            .atan2(a[0] * b[0] + a[1] * b[1])
            .abs()
    }

    /// Coulomb's law per contact on random states, velocities and wheel spins:
    /// a sliding wheel's impulse has magnitude μ N Δt to 1e-12 relative and
    /// points against its post-impulse slip to 1e-9 rad; a gripping wheel's
    /// post-impulse slip is below 1e-10 m/s; and (maximal dissipation) no
    /// other impulse within both friction discs leaves less kinetic energy.
    #[test]
    fn coulomb_friction_holds_on_random_states() {
        let mut rng = Rng(7);
        let mut n = Counts::default();
        let mut max_it = 0;
        // Cases by outcome: both grip, one grips, both slide.
        let mut outcomes = [0; 3];
        for case in 0..20_000 {
            let c = random_case(&mut rng);
            let sol = solve_case(&c, FrictionLaw::Rigid);
            assert!(sol.converged, "case {case}: {sol:?}");
            max_it = max_it.max(sol.iterations);
            let (_, _, post) = after(&c, &sol.impulse);
            outcomes[sol.sliding.iter().filter(|&&b| b).count()] += 1;
            for i in 0..2 {
                check_coulomb(case, i, &c, &sol, &post, &mut n);
            }
            // The solver's own slips are the oracle's.
            for i in 0..2 {
                for k in 0..2 {
                    assert!((sol.slip[i][k] - post[i][k]).abs() <= 1e-12);
                }
            }
            check_maximal_dissipation(case, &c, &sol, &mut rng);
        }
        let Counts {
            slid,
            gripped,
            sliding_cases,
        } = n;
        assert!(
            slid > 5_000 && gripped > 5_000,
            "slid {slid}, gripped {gripped}"
        );
        assert!(sliding_cases > 5_000, "{sliding_cases}");
        assert!(outcomes.iter().all(|&n| n > 1_000), "outcomes {outcomes:?}");
        assert!(max_it < coulomb::MAX_ITERATIONS, "{max_it} iterations");
    }

    /// Wheels by what Coulomb's law was checked for: slid, gripped, and slid
    /// faster than the twin's sliding threshold.
    #[derive(Default)]
    struct Counts {
        slid: usize,
        gripped: usize,
        sliding_cases: usize,
    }

    /// Coulomb's law at wheel `i` of case `case`: |J| within the disc; a
    /// sliding wheel's |J| on it and J against the post slip `post`.
    fn check_coulomb(
        case: usize,
        i: usize,
        c: &Case,
        sol: &ContactSolution,
        post: &[[f64; 2]; 2],
        n: &mut Counts,
    ) {
        let j = sol.impulse[i];
        let lim = c.contacts[i].limit;
        let mag = j[0].hypot(j[1]);
        let s = post[i][0].hypot(post[i][1]);
        assert!(
            mag <= lim * (1.0 + 1e-12),
            "case {case} wheel {i}: |J| {mag} > {lim}"
        );
        if s <= 1e-10 {
            n.gripped += 1;
            return;
        }
        n.slid += 1;
        assert!(
            ((mag - lim) / lim).abs() <= 1e-12,
            "case {case} wheel {i}: sliding |J| = {mag}, μNΔt = {lim}, slip {s}"
        );
        if s > SLIP_EPS {
            n.sliding_cases += 1;
        }
        // The oracle's post slip carries round-off of ~1e-15 m/s (the
        // contact points move at up to ~3 m/s): below the twin's sliding
        // threshold of 1e-6 m/s the angle is only known to ~4e-15 / |v⁺|.
        let a = angle(j, [-post[i][0], -post[i][1]]);
        let tol = if s > SLIP_EPS { 1e-9 } else { 4e-15 / s };
        assert!(
            a <= tol,
            "case {case} wheel {i}: J is {a} rad off −v⁺ ({s} m/s)"
        );
    }

    /// Maximal dissipation: random admissible impulses never do better than
    /// the solution (half of them near it, where a wrong direction shows).
    fn check_maximal_dissipation(case: usize, c: &Case, sol: &ContactSolution, rng: &mut Rng) {
        let (body_star, omega_star, _) = after(c, &sol.impulse);
        let e_star = kinetic_energy(c, &body_star, &omega_star);
        for _ in 0..4 {
            let other: [[f64; 2]; 2] = std::array::from_fn(|i| {
                let lim = c.contacts[i].limit;
                let (r, a) = (lim * rng.unit().sqrt(), rng.range(-3.2, 3.2));
                // Half of them near the solution, where a wrong direction shows.
                if rng.unit() < 0.5 {
                    let j = sol.impulse[i];
                    let d = [j[0] + 0.01 * r * a.cos(), j[1] + 0.01 * r * a.sin()];
                    let m = d[0].hypot(d[1]);
                    if m > lim {
                        [d[0] * lim / m, d[1] * lim / m]
                    } else {
                        d
                    }
                } else {
                    [r * a.cos(), r * a.sin()]
                }
            });
            let (b, o, _) = after(c, &other);
            let e = kinetic_energy(c, &b, &o);
            assert!(
                e >= e_star - 1e-12 * e_star.max(1e-9),
                "case {case}: an admissible impulse dissipates more ({e} < {e_star})"
            );
        }
    }

    /// The slip tyre on random states: below the friction circle the force is
    /// linear in the post-impulse slip, J = −(μNΔt/s_sat) v⁺; on it, Coulomb.
    #[test]
    fn slip_tyre_is_linear_then_coulomb_on_random_states() {
        let mut rng = Rng(11);
        let s_sat = 0.05;
        let (mut linear, mut saturated) = (0, 0);
        for case in 0..20_000 {
            let c = random_case(&mut rng);
            let sol = solve_case(
                &c,
                FrictionLaw::Tyre {
                    slip_saturation: s_sat,
                },
            );
            assert!(sol.converged, "case {case}: {sol:?}");
            let (_, _, post) = after(&c, &sol.impulse);
            for i in 0..2 {
                let j = sol.impulse[i];
                let lim = c.contacts[i].limit;
                let g = lim / s_sat;
                let mag = j[0].hypot(j[1]);
                let s = post[i][0].hypot(post[i][1]);
                assert!(mag <= lim * (1.0 + 1e-12), "case {case}: |J| {mag} > {lim}");
                if g * s < lim * (1.0 - 1e-9) {
                    linear += 1;
                    for k in 0..2 {
                        assert!(
                            (j[k] + g * post[i][k]).abs() <= 1e-12 * lim,
                            "case {case} wheel {i}: J {j:?} vs −g v⁺ {:?}",
                            [-g * post[i][0], -g * post[i][1]]
                        );
                    }
                } else {
                    saturated += 1;
                    assert!(
                        ((mag - lim) / lim).abs() <= 1e-12,
                        "case {case}: |J| {mag} vs {lim}"
                    );
                    let a = angle(j, [-post[i][0], -post[i][1]]);
                    assert!(a <= 1e-9, "case {case} wheel {i}: {a} rad off −v⁺");
                }
            }
        }
        assert!(
            linear > 5_000 && saturated > 5_000,
            "linear {linear}, saturated {saturated}"
        );
    }

    #[test]
    fn caster_force_is_regularised() {
        let f = caster_force(1.0, Vector::new(1e-4, 0.0), 1e-3);
        assert!((f.x + 0.1).abs() < 1e-12);
        let f = caster_force(1.0, Vector::new(0.0, 2.0), 1e-3);
        assert!((f.y + 1.0).abs() < 1e-12);
        assert_eq!(caster_force(1.0, Vector::ZERO, 1e-3), Vector::ZERO);
    }
}
