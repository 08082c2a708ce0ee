//! Coordination in the simulation: the links that carry the robots' path
//! parameters ([`links`]), the synchronisation term each robot computes from
//! what it holds ([`sync_term`]), and the reduced θ-loop of robots already on
//! their paths ([`theta_loop`]), the first-order model the delay margins are
//! checked on.
//!
//! The term corrects the path parameter's speed, θ̇_i = v_s − ω_s + u_c with
//! u_c = −k_c Σ_j a_ij (θ_i(·) − θ̂_j), where θ_i(·) and θ̂_j depend on the
//! [`DelayPlacement`]. Its derivative u̇_c, which the maneuvering law needs
//! for v̇_r (docs/controllers.md, "Coordination"), is taken in the links'
//! continuous idealisation: the received θ_j(t − τ) changes at the
//! communicated θ̇_j(t − τ).

pub mod links;
pub mod theta_loop;

use crate::model::coordination::DelayPlacement;
use links::Links;

/// The synchronisation term of one robot at one instant, before its own θ̇
/// is known: u_c, and what u̇_c needs besides θ̇_i.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SyncTerm {
    /// u_c = −k_c Σ (own − neighbour) over the neighbours heard from.
    pub u: f64,
    /// k_c.
    k_c: f64,
    /// Neighbours heard from whose own value is the current θ_i.
    current_own: usize,
    /// Σ of the rates of the own values that are delayed samples (θ̇_i(t − τ)).
    delayed_own_rate: f64,
    /// Σ of the neighbours' values' rates (their communicated θ̇_j).
    neighbour_rate: f64,
}

impl SyncTerm {
    /// u̇_c, given the robot's own current θ̇_i (which carries u_c itself).
    pub fn u_dot(&self, theta_dot_i: f64) -> f64 {
        -self.k_c
            * (self.current_own as f64 * theta_dot_i + self.delayed_own_rate - self.neighbour_rate)
    }
}

/// Robot `i`'s term at `t_ns` from what the links hold, with gain `k_c`,
/// its current θ_i and the placement. A neighbour not heard from yet adds
/// nothing (nor does one, with both delayed, while the robot's own sample of
/// τ ago does not exist yet).
pub fn sync_term(
    links: &Links,
    i: usize,
    t_ns: i64,
    theta_i: f64,
    k_c: f64,
    placement: DelayPlacement,
) -> SyncTerm {
    let mut term = SyncTerm {
        k_c,
        ..SyncTerm::default()
    };
    let own_delayed = links.own_delayed(i);
    let mut sum = 0.0;
    for m in links.held(i).iter().flatten() {
        let age = (t_ns - m.sent_ns) as f64 * 1e-9;
        let neighbour = match placement {
            DelayPlacement::Predicted => m.theta + age * m.theta_dot,
            _ => m.theta,
        };
        let own = match placement {
            DelayPlacement::BothDelayed => match own_delayed {
                Some(o) => {
                    term.delayed_own_rate += o.theta_dot;
                    o.theta
                }
                None => continue,
            },
            _ => {
                term.current_own += 1;
                theta_i
            }
        };
        term.neighbour_rate += m.theta_dot;
        sum += own - neighbour;
    }
    term.u = -k_c * sum;
    term
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::coordination::{CommGraph, GraphSpec, LinkSpec, code_checker};

    /// Between arrivals the predicted neighbour moves at its communicated θ̇,
    /// so u̇_c is the exact derivative of u_c there: check it by differences.
    #[test]
    fn u_dot_is_the_derivative_of_u_between_arrivals() {
        let g = CommGraph::build(&GraphSpec::Line, 3, &code_checker(), "g").unwrap();
        let mut links = Links::new(&g, &LinkSpec::ideal(10.0, 0.25));
        let state = |t: f64| {
            [
                (0.0 + 0.3 * t, 0.3),
                (1.0 + 0.5 * t, 0.5),
                (2.0 + 0.2 * t, 0.2),
            ]
        };
        for k in 0..=10 {
            let t_ns = k * 100_000_000;
            links.step(t_ns, &state(t_ns as f64 * 1e-9));
        }
        // At 1.0 s robot 1 holds messages of 0.7 s; the next arrive at 1.05 s.
        let (k_c, t0, h) = (0.8, 1_000_000_000, 10_000_000);
        let u = |t_ns: i64| {
            sync_term(
                &links,
                1,
                t_ns,
                state(t_ns as f64 * 1e-9)[1].0,
                k_c,
                DelayPlacement::Predicted,
            )
        };
        let fd = (u(t0 + h).u - u(t0).u) / (h as f64 * 1e-9);
        assert!(
            (u(t0).u_dot(0.5) - fd).abs() < 1e-9,
            "{} vs {fd}",
            u(t0).u_dot(0.5)
        );
        // Exact prediction at constant speeds: u_c = −k_c Σ (θ_1 − θ_j)(t).
        let [a, b, c] = state(1.0);
        assert!((u(t0).u + k_c * ((b.0 - a.0) + (b.0 - c.0))).abs() < 1e-12);
        // Neighbours delayed: u_c uses θ_j(0.7 s), a lag of v τ' each.
        let held = sync_term(&links, 1, t0, b.0, k_c, DelayPlacement::NeighboursDelayed);
        let lag = state(0.7);
        assert!((held.u + k_c * ((b.0 - lag[0].0) + (b.0 - lag[2].0))).abs() < 1e-12);
    }
}
