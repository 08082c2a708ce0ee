//! The links of a fleet as messages: every robot sends (θ_j, θ̇_j) to each
//! neighbour at the links' rate; a message arrives τ after it was sent,
//! unless it is dropped (independently, with the links' probability, from a
//! seeded ChaCha8 stream) or due while the links are in an outage (then it is
//! lost). A receiver holds the last message it received from each neighbour.
//!
//! Time is integer nanoseconds, so a message sent at t_s is delivered at
//! exactly t_s + τ when the caller steps on a grid holding that instant. Each
//! robot also keeps its own samples as sent, for the placement that delays
//! both values (its own θ(t − τ), never dropped: it is local memory).

use std::collections::VecDeque;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use crate::model::coordination::{CommGraph, LinkSpec};

/// One message: the sender's path parameter and its rate at the time it was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Message {
    /// The sending robot.
    pub sender: usize,
    /// When it was sent \[ns\].
    pub sent_ns: i64,
    /// θ_j at `sent_ns`.
    pub theta: f64,
    /// θ̇_j at `sent_ns`.
    pub theta_dot: f64,
}

/// A message on its way.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    deliver_ns: i64,
    receiver: usize,
    slot: usize,
    msg: Message,
}

/// What happened to the messages so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Messages sent (one per directed link per send instant).
    pub sent: u64,
    /// Dropped by the drop probability.
    pub dropped: u64,
    /// Due during an outage, and lost.
    pub lost_in_outage: u64,
    /// Delivered to their receiver.
    pub delivered: u64,
}

/// The links' state: messages in flight, what each robot holds, the drops' stream.
#[derive(Debug, Clone)]
pub struct Links {
    graph: CommGraph,
    spec: LinkSpec,
    period_ns: i64,
    delay_ns: i64,
    next_send_ns: i64,
    in_flight: VecDeque<InFlight>,
    held: Vec<Vec<Option<Message>>>,
    own: Vec<VecDeque<Message>>,
    own_delayed: Vec<Option<Message>>,
    rng: ChaCha8Rng,
    counts: LinkCounts,
}

/// Seconds to whole nanoseconds.
fn to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

impl Links {
    /// Links over `graph` with `spec` (checked beforehand by
    /// [`LinkSpec::validate`]); the first messages are sent at t = 0.
    pub fn new(graph: &CommGraph, spec: &LinkSpec) -> Self {
        let n = graph.len();
        Self {
            graph: graph.clone(),
            spec: spec.clone(),
            period_ns: to_ns(1.0 / spec.rate_hz).max(1),
            delay_ns: to_ns(spec.delay_s),
            next_send_ns: 0,
            in_flight: VecDeque::new(),
            held: (0..n).map(|i| vec![None; graph.degree(i)]).collect(),
            own: vec![VecDeque::new(); n],
            own_delayed: vec![None; n],
            rng: ChaCha8Rng::seed_from_u64(spec.seed),
            counts: LinkCounts::default(),
        }
    }

    /// Advance to `t_ns`: send at every send instant up to it (the robots'
    /// `states` (θ, θ̇) now, stamped with the instant), then deliver every
    /// message due by `t_ns`. Call with non-decreasing times.
    pub fn step(&mut self, t_ns: i64, states: &[(f64, f64)]) {
        self.send_due(t_ns, states);
        self.deliver(t_ns);
    }

    /// Send at every send instant up to `t_ns`, with the robots' `states`
    /// (θ, θ̇) now.
    pub fn send_due(&mut self, t_ns: i64, states: &[(f64, f64)]) {
        while self.next_send_ns <= t_ns {
            self.send(self.next_send_ns, states);
            self.next_send_ns += self.period_ns;
        }
    }

    /// Deliver every message due by `t_ns` (or lose it in an outage), and
    /// move each robot's own delayed sample up to t − τ.
    pub fn deliver(&mut self, t_ns: i64) {
        while let Some(m) = self.in_flight.front().copied() {
            if m.deliver_ns > t_ns {
                break;
            }
            self.in_flight.pop_front();
            if self.spec.in_outage(m.deliver_ns as f64 * 1e-9) {
                self.counts.lost_in_outage += 1;
            } else {
                self.held[m.receiver][m.slot] = Some(m.msg);
                self.counts.delivered += 1;
            }
        }
        for (q, d) in self.own.iter_mut().zip(&mut self.own_delayed) {
            while q.front().is_some_and(|m| m.sent_ns + self.delay_ns <= t_ns) {
                *d = q.pop_front();
            }
        }
    }

    /// One send instant: a message on every directed link, each dropped or
    /// not by one draw of the stream (drawn in link order, so the pattern
    /// depends on the seed only).
    fn send(&mut self, sent_ns: i64, states: &[(f64, f64)]) {
        let p = self.spec.drop_probability;
        for (j, &(theta, theta_dot)) in states.iter().enumerate().take(self.graph.len()) {
            let msg = Message {
                sender: j,
                sent_ns,
                theta,
                theta_dot,
            };
            self.own[j].push_back(msg);
            for &i in self.graph.neighbours(j) {
                self.counts.sent += 1;
                // A uniform draw in [0, 1) from the top 53 bits.
                let u = (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
                if u < p {
                    self.counts.dropped += 1;
                    continue;
                }
                let slot = self
                    .graph
                    .neighbours(i)
                    .binary_search(&j)
                    .expect("two-way links");
                let deliver_ns = sent_ns + self.delay_ns;
                self.in_flight.push_back(InFlight {
                    deliver_ns,
                    receiver: i,
                    slot,
                    msg,
                });
            }
        }
    }

    /// The last message robot `i` received from each neighbour (`None`
    /// before the first), in the order of `graph.neighbours(i)`.
    pub fn held(&self, i: usize) -> &[Option<Message>] {
        &self.held[i]
    }

    /// Robot `i`'s own sample of τ ago (the latest it sent at or before
    /// t − τ), for the placement that delays both values.
    pub fn own_delayed(&self, i: usize) -> Option<Message> {
        self.own_delayed[i]
    }

    /// The graph the links follow.
    pub fn graph(&self) -> &CommGraph {
        &self.graph
    }

    /// What happened to the messages so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::coordination::{GraphSpec, Outage, code_checker};

    fn line(n: usize) -> CommGraph {
        CommGraph::build(&GraphSpec::Line, n, &code_checker(), "g").unwrap()
    }

    /// Robot j's state at time t: θ = j + t, θ̇ = 1 (a known signal to read back).
    fn states(n: usize, t_ns: i64) -> Vec<(f64, f64)> {
        (0..n)
            .map(|j| (j as f64 + t_ns as f64 * 1e-9, 1.0))
            .collect()
    }

    fn run(
        links: &mut Links,
        n: usize,
        dt_ns: i64,
        until_ns: i64,
        mut each: impl FnMut(&Links, i64),
    ) {
        let mut t = 0;
        while t <= until_ns {
            links.step(t, &states(n, t));
            each(links, t);
            t += dt_ns;
        }
    }

    #[test]
    fn the_delay_is_exact_at_the_message_rate() {
        // 50 Hz, τ = 0.26 s (13 periods), stepped every 1 ms.
        let mut l = Links::new(&line(3), &LinkSpec::ideal(50.0, 0.26));
        let mut checked = 0;
        run(&mut l, 3, 1_000_000, 2_000_000_000, |l, t| {
            let held = l.held(1);
            if t < 260_000_000 {
                assert!(
                    held.iter().all(Option::is_none),
                    "nothing before τ, at {t} ns"
                );
                return;
            }
            // The newest message sent at or before t − τ on the 20 ms grid.
            let expect = (t - 260_000_000) / 20_000_000 * 20_000_000;
            for (m, j) in held.iter().zip([0, 2]) {
                let m = m.unwrap();
                assert_eq!((m.sender, m.sent_ns), (j, expect), "at {t} ns");
                assert_eq!(m.theta, j as f64 + expect as f64 * 1e-9);
            }
            assert_eq!(l.own_delayed(1).unwrap().sent_ns, expect);
            checked += 1;
        });
        assert_eq!(checked, 2000 - 260 + 1);
        let c = l.counts();
        assert_eq!(c.sent, 101 * 4);
        assert_eq!(
            c.delivered,
            (101 - 13) * 4,
            "13 sends still in flight at 2 s"
        );
    }

    #[test]
    fn the_drop_rate_is_binomial_and_the_pattern_follows_the_seed() {
        let p = 0.3;
        let spec = |seed| LinkSpec {
            drop_probability: p,
            seed,
            ..LinkSpec::ideal(100.0, 0.0)
        };
        let count = |seed| {
            let mut l = Links::new(&line(4), &spec(seed));
            let mut arrivals = Vec::new();
            run(&mut l, 4, 10_000_000, 100_000_000_000, |l, _| {
                arrivals.push(l.held(1)[0].map(|m| m.sent_ns));
            });
            (l.counts(), arrivals)
        };
        let (c, a) = count(7);
        let n = c.sent as f64;
        assert_eq!(c.sent, 10_001 * 6);
        // Binomial(n, p): within 4 standard deviations.
        let sd = (n * p * (1.0 - p)).sqrt();
        assert!(
            (c.dropped as f64 - n * p).abs() < 4.0 * sd,
            "{} dropped of {n}",
            c.dropped
        );
        assert_eq!(c.delivered + c.dropped, c.sent);
        assert_eq!(count(7), (c, a.clone()), "same seed, same drops");
        assert_ne!(count(8).1, a, "another seed, other drops");
        let none = LinkSpec {
            drop_probability: 1.0,
            ..spec(1)
        };
        let mut l = Links::new(&line(2), &none);
        run(&mut l, 2, 10_000_000, 1_000_000_000, |l, _| {
            assert!(l.held(0)[0].is_none())
        });
        assert_eq!(l.counts().delivered, 0);
    }

    #[test]
    fn an_outage_delivers_nothing_and_the_receiver_holds_the_last_message() {
        let spec = LinkSpec {
            outages: vec![Outage {
                start: 1.0,
                end: 2.5,
            }],
            ..LinkSpec::ideal(20.0, 0.1)
        };
        let mut l = Links::new(&line(2), &spec);
        let mut before = None;
        run(&mut l, 2, 5_000_000, 4_000_000_000, |l, t| {
            let m = l.held(0)[0];
            if t == 995_000_000 {
                before = m;
            }
            if (1_000_000_000..2_500_000_000).contains(&t) {
                assert_eq!(m, before, "held through the outage, at {t} ns");
            }
            if t >= 2_600_000_000 {
                assert!(
                    m.unwrap().sent_ns >= t - 150_000_000,
                    "fresh again at {t} ns"
                );
            }
        });
        assert_eq!(before.unwrap().sent_ns, 850_000_000);
        // Sends at 0.9 .. 2.35 s (30 instants) are due in [1, 2.5): 2 links each.
        assert_eq!(l.counts().lost_in_outage, 60);
    }
}
