//! Coordination of several robots' path parameters, as pure data and math:
//! the communication graph (line, ring, complete, or an adjacency list over
//! robot indices), its Laplacian L = D − A and largest eigenvalue λ_max(L),
//! the delay margin of the consensus loop, and the links' parameters.
//!
//! The synchronisation term after Ghabcheloo et al. (SIAM J. Control Optim.
//! 2009) is u_c,i = −k_c Σ_j a_ij (θ_i − θ_j(t − τ)). With both values delayed
//! by the same τ, the symmetric consensus θ̇_i = v_s − k_c Σ_j a_ij
//! (θ_i(t−τ) − θ_j(t−τ)) is stable exactly for τ < τ* = π / (2 k_c λ_max(L))
//! (Olfati-Saber and Murray, IEEE TAC 2004, Theorem 10): each disagreement
//! mode obeys ė = −k_c λ e(t − τ), stable iff k_c λ τ < π/2.
//!
//! Links are two-way (a_ij = a_ji = 1), so L is symmetric and its spectrum
//! real. Every check names its field and says why, in the words of a file's
//! reader ("robot 5 does not exist: the fleet has 3 robots, 0 to 2").

use std::path::Path;

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::{Checker, ConfigError, fmt_value};

/// The most robots a fleet may have: the Laplacian's eigenvalues cost n³,
/// and no laboratory floor holds more.
pub const MAX_ROBOTS: usize = 512;

/// The most messages one link may hold in flight (delay × rate): a bound on
/// the links' memory.
pub const MAX_IN_FLIGHT: f64 = 1e6;

/// A communication graph as a scenario names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GraphSpec {
    /// Robot i talks to i − 1 and i + 1.
    Line,
    /// A line whose ends are joined (at least 3 robots).
    Ring,
    /// Every robot talks to every other.
    Complete,
    /// Robot i's neighbours, by index (two-way: j in i's list iff i in j's).
    Adjacency(Vec<Vec<usize>>),
}

/// An undirected communication graph over robots 0..n, checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommGraph {
    neighbours: Vec<Vec<usize>>,
}

/// Robots `n` against the fleet's limits.
fn check_count(c: &Checker<'_>, key: &str, n: usize) -> Result<(), ConfigError> {
    if n == 0 {
        return Err(c.err(key, "a fleet needs at least one robot, got 0"));
    }
    if n > MAX_ROBOTS {
        return Err(c.err(
            key,
            format!("at most {MAX_ROBOTS} robots in one world, got {n}"),
        ));
    }
    Ok(())
}

impl CommGraph {
    /// The graph `spec` over `n` robots; errors name `key` (e.g.
    /// `coordination.graph`) in the file of `c`.
    pub fn build(
        spec: &GraphSpec,
        n: usize,
        c: &Checker<'_>,
        key: &str,
    ) -> Result<Self, ConfigError> {
        check_count(c, key, n)?;
        let neighbours = match spec {
            GraphSpec::Line => (0..n)
                .map(|i| {
                    [i.checked_sub(1), (i + 1 < n).then_some(i + 1)]
                        .into_iter()
                        .flatten()
                        .collect()
                })
                .collect(),
            GraphSpec::Ring => {
                if n < 3 {
                    return Err(c.err(key, format!("a ring needs at least 3 robots, got {n}")));
                }
                (0..n).map(|i| vec![(i + n - 1) % n, (i + 1) % n]).collect()
            }
            GraphSpec::Complete => (0..n)
                .map(|i| (0..n).filter(|&j| j != i).collect())
                .collect(),
            GraphSpec::Adjacency(lists) => return Self::from_lists(lists, n, c, key),
        };
        Ok(Self::sorted(neighbours))
    }

    /// An adjacency list, checked: one list per robot, indices of robots that
    /// exist, no robot its own neighbour, no repeats, every link two-way.
    fn from_lists(
        lists: &[Vec<usize>],
        n: usize,
        c: &Checker<'_>,
        key: &str,
    ) -> Result<Self, ConfigError> {
        if lists.len() != n {
            return Err(c.err(
                key,
                format!(
                    "needs one list of neighbours per robot: the fleet has {n}, the list has {}",
                    lists.len()
                ),
            ));
        }
        for (i, l) in lists.iter().enumerate() {
            for (k, &j) in l.iter().enumerate() {
                if j >= n {
                    return Err(c.err(
                        key,
                        format!("robot {i} names robot {j}, which does not exist: the fleet has {n} robots, 0 to {}", n - 1),
                    ));
                }
                if j == i {
                    return Err(c.err(key, format!("robot {i} names itself as its neighbour")));
                }
                if l[..k].contains(&j) {
                    return Err(c.err(key, format!("robot {i} names robot {j} twice")));
                }
                if !lists[j].contains(&i) {
                    return Err(c.err(
                        key,
                        format!("robot {i} names robot {j}, but robot {j} does not name robot {i} (links are two-way)"),
                    ));
                }
            }
        }
        Ok(Self::sorted(lists.to_vec()))
    }

    /// Each list ascending (what `laplacian`'s binary search needs).
    fn sorted(mut neighbours: Vec<Vec<usize>>) -> Self {
        for l in &mut neighbours {
            l.sort_unstable();
        }
        Self { neighbours }
    }

    /// The number of robots.
    pub fn len(&self) -> usize {
        self.neighbours.len()
    }

    /// Whether the graph has no robot (never true of a built graph).
    pub fn is_empty(&self) -> bool {
        self.neighbours.is_empty()
    }

    /// Robot i's neighbours, ascending.
    pub fn neighbours(&self, i: usize) -> &[usize] {
        &self.neighbours[i]
    }

    /// Robot i's degree d_i (its number of neighbours).
    pub fn degree(&self, i: usize) -> usize {
        self.neighbours[i].len()
    }

    /// The links as ordered pairs (i, j), i < j.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        (0..self.len())
            .flat_map(|i| {
                self.neighbours[i]
                    .iter()
                    .filter(move |&&j| j > i)
                    .map(move |&j| (i, j))
            })
            .collect()
    }

    /// The Laplacian L = D − A.
    pub fn laplacian(&self) -> DMatrix<f64> {
        let n = self.len();
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                self.degree(i) as f64
            } else if self.neighbours[i].binary_search(&j).is_ok() {
                -1.0
            } else {
                0.0
            }
        })
    }

    /// The Laplacian's eigenvalues, ascending (the first is 0).
    pub fn laplacian_spectrum(&self) -> Vec<f64> {
        let mut ev: Vec<f64> = SymmetricEigen::new(self.laplacian())
            .eigenvalues
            .iter()
            .copied()
            .collect();
        ev.sort_by(f64::total_cmp);
        ev
    }

    /// λ_max(L), the largest eigenvalue of the Laplacian.
    pub fn lambda_max(&self) -> f64 {
        self.laplacian_spectrum()
            .last()
            .copied()
            .unwrap_or(0.0)
            .max(0.0)
    }

    /// Whether every robot can reach every other (λ₂(L) > 0, Fiedler).
    pub fn is_connected(&self) -> bool {
        let mut seen = vec![false; self.len()];
        let mut stack = vec![0];
        seen[0] = true;
        while let Some(i) = stack.pop() {
            for &j in &self.neighbours[i] {
                if !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        seen.iter().all(|&s| s)
    }
}

/// The delay margin τ* = π / (2 k_c λ_max) of the consensus with both values
/// delayed by the same τ (Olfati-Saber and Murray 2004); infinite when
/// k_c λ_max = 0 (no coupling).
pub fn delay_margin(k_c: f64, lambda_max: f64) -> f64 {
    let kl = k_c * lambda_max;
    if kl > 0.0 {
        std::f64::consts::PI / (2.0 * kl)
    } else {
        f64::INFINITY
    }
}

/// Where the delay sits in the synchronisation term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DelayPlacement {
    /// θ_i(t) − θ_j(t − τ): the robot's own value current, its neighbours'
    /// as last received (stable for every constant τ: Münz,
    /// Papachristodoulou and Allgöwer 2010; robots of different degree keep
    /// an offset that grows with v_s τ).
    NeighboursDelayed,
    /// θ_i(t − τ) − θ_j(t − τ): both delayed by the link's τ (the consensus
    /// of Olfati-Saber and Murray 2004, stable for τ < τ*).
    BothDelayed,
    /// θ_i(t) − [θ_j(t_s) + (t − t_s) θ̇_j(t_s)]: the neighbour's received
    /// value predicted forward by its communicated θ̇ over the message's age
    /// t − t_s (τ at the instant of arrival).
    Predicted,
}

impl DelayPlacement {
    /// All placements, in the order of the docs' tables.
    pub const ALL: [DelayPlacement; 3] =
        [Self::BothDelayed, Self::NeighboursDelayed, Self::Predicted];

    /// The name used in files and tables.
    pub fn name(&self) -> &'static str {
        match self {
            Self::NeighboursDelayed => "neighbours_delayed",
            Self::BothDelayed => "both_delayed",
            Self::Predicted => "predicted",
        }
    }
}

/// A window of time during which every link is down (nothing is delivered).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outage {
    /// Start \[s\] (inclusive).
    pub start: f64,
    /// End \[s\] (exclusive).
    pub end: f64,
}

/// The links' parameters: the same for every directed link of the graph.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkSpec {
    /// Messages per second each robot sends to each neighbour \[Hz\].
    pub rate_hz: f64,
    /// Delay τ from sending to delivery \[s\].
    pub delay_s: f64,
    /// Probability that a message is lost, each independently.
    pub drop_probability: f64,
    /// Windows with no delivery.
    pub outages: Vec<Outage>,
    /// Seed of the drops.
    pub seed: u64,
}

impl LinkSpec {
    /// Perfect links: `rate_hz`, delay `delay_s`, no drops, no outages.
    pub fn ideal(rate_hz: f64, delay_s: f64) -> Self {
        Self {
            rate_hz,
            delay_s,
            drop_probability: 0.0,
            outages: Vec::new(),
            seed: 0,
        }
    }

    /// Check every field; `key` is the table's dotted key (`coordination.links`).
    pub fn validate(&self, c: &Checker<'_>, key: &str) -> Result<(), ConfigError> {
        let rate = c.positive(&format!("{key}.rate"), self.rate_hz)?;
        if rate > 1e6 {
            return Err(c.err(
                format!("{key}.rate").as_str(),
                format!("at most 1e6 messages per second, got {}", fmt_value(rate)),
            ));
        }
        let delay_key = format!("{key}.delay");
        let delay = c.finite(&delay_key, self.delay_s)?;
        if delay < 0.0 {
            return Err(c.err(
                &delay_key,
                format!("a delay cannot be negative, got {} s", fmt_value(delay)),
            ));
        }
        if delay * rate > MAX_IN_FLIGHT {
            return Err(c.err(
                &delay_key,
                format!(
                    "{} s at {} messages per second keeps more than {} messages in flight on a link; lower the delay or the rate",
                    fmt_value(delay), fmt_value(rate), fmt_value(MAX_IN_FLIGHT)
                ),
            ));
        }
        let p_key = format!("{key}.drop_probability");
        let p = c.finite(&p_key, self.drop_probability)?;
        if !(0.0..=1.0).contains(&p) {
            return Err(c.err(
                &p_key,
                format!("a probability between 0 and 1, got {}", fmt_value(p)),
            ));
        }
        self.validate_outages(c, &format!("{key}.outages"))
    }

    fn validate_outages(&self, c: &Checker<'_>, key: &str) -> Result<(), ConfigError> {
        for (k, o) in self.outages.iter().enumerate() {
            let (a, b) = (c.finite(key, o.start)?, c.finite(key, o.end)?);
            if a < 0.0 || b <= a {
                return Err(c.err(
                    key,
                    format!(
                        "outage {k}: needs 0 <= start < end in seconds, got {} to {}",
                        fmt_value(a),
                        fmt_value(b)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether the links are down at time `t`.
    pub fn in_outage(&self, t: f64) -> bool {
        self.outages.iter().any(|o| o.start <= t && t < o.end)
    }
}

/// A gain k_c checked: finite and >= 0 (0: no coordination).
pub fn check_gain(c: &Checker<'_>, key: &str, k_c: f64) -> Result<f64, ConfigError> {
    c.non_negative(key, k_c)
}

/// A checker for values that come from code, not a file.
pub fn code_checker() -> Checker<'static> {
    Checker::new(Path::new("<coordination>"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn graph(spec: GraphSpec, n: usize) -> CommGraph {
        CommGraph::build(&spec, n, &code_checker(), "coordination.graph").unwrap()
    }

    fn err(spec: GraphSpec, n: usize) -> String {
        CommGraph::build(
            &spec,
            n,
            &Checker::new(Path::new("f.toml")),
            "coordination.graph",
        )
        .unwrap_err()
        .to_string()
    }

    #[test]
    fn lambda_max_matches_the_closed_forms() {
        assert!((graph(GraphSpec::Line, 3).lambda_max() - 3.0).abs() < 1e-12);
        for n in 2..=12 {
            // Path graph P_n: eigenvalues 2 − 2 cos(πk/n), k = 0..n−1.
            let line = 2.0 - 2.0 * (PI * (n - 1) as f64 / n as f64).cos();
            assert!(
                (graph(GraphSpec::Line, n).lambda_max() - line).abs() < 1e-12,
                "line {n}"
            );
            // Complete graph K_n: n with multiplicity n − 1.
            assert!(
                (graph(GraphSpec::Complete, n).lambda_max() - n as f64).abs() < 1e-12,
                "complete {n}"
            );
            if n >= 3 {
                // Cycle C_n: 2 − 2 cos(2πk/n), largest at k = ⌊n/2⌋.
                let ring = 2.0 - 2.0 * (2.0 * PI * (n / 2) as f64 / n as f64).cos();
                assert!(
                    (graph(GraphSpec::Ring, n).lambda_max() - ring).abs() < 1e-12,
                    "ring {n}: {} vs {ring}",
                    graph(GraphSpec::Ring, n).lambda_max()
                );
                if n % 2 == 0 {
                    assert!((ring - 4.0).abs() < 1e-12);
                }
            }
        }
        // A star K_{1,4} as an adjacency list: n = 5.
        let star = GraphSpec::Adjacency(vec![vec![1, 2, 3, 4], vec![0], vec![0], vec![0], vec![0]]);
        assert!((graph(star, 5).lambda_max() - 5.0).abs() < 1e-12);
        assert_eq!(graph(GraphSpec::Line, 1).lambda_max(), 0.0);
    }

    #[test]
    fn the_laplacian_is_symmetric_with_zero_row_sums_and_the_degrees_on_its_diagonal() {
        let g = graph(
            GraphSpec::Adjacency(vec![vec![1, 2], vec![0], vec![0, 3], vec![2]]),
            4,
        );
        let l = g.laplacian();
        assert_eq!(l, l.transpose());
        for i in 0..4 {
            assert_eq!(l.row(i).sum(), 0.0);
            assert_eq!(l[(i, i)], g.degree(i) as f64);
        }
        assert_eq!(g.edges(), vec![(0, 1), (0, 2), (2, 3)]);
        let ev = g.laplacian_spectrum();
        assert!(
            ev[0].abs() < 1e-12 && ev[1] > 1e-6,
            "connected: λ₂ > 0, {ev:?}"
        );
        assert!(g.is_connected());
        let split = graph(
            GraphSpec::Adjacency(vec![vec![1], vec![0], vec![3], vec![2]]),
            4,
        );
        assert!(!split.is_connected());
        assert!(split.laplacian_spectrum()[1].abs() < 1e-12);
    }

    #[test]
    fn the_margin_of_a_line_of_three_at_unit_gain_is_pi_over_six() {
        let tau = delay_margin(1.0, graph(GraphSpec::Line, 3).lambda_max());
        assert!((tau - PI / 6.0).abs() < 1e-12);
        assert!((tau - 0.524).abs() < 1e-3, "the issue's 0.524");
        assert_eq!(delay_margin(0.0, 3.0), f64::INFINITY);
        assert!((delay_margin(0.5, 4.0) - PI / 4.0).abs() < 1e-15);
    }

    #[test]
    fn bad_graphs_name_the_field_and_the_reason() {
        let e = err(GraphSpec::Adjacency(vec![vec![1], vec![0, 5], vec![]]), 3);
        assert_eq!(
            e,
            "f.toml: `coordination.graph`: robot 1 names robot 5, which does not exist: the fleet has 3 robots, 0 to 2"
        );
        let e = err(GraphSpec::Adjacency(vec![vec![1], vec![], vec![]]), 3);
        assert!(
            e.contains("robot 1 does not name robot 0 (links are two-way)"),
            "{e}"
        );
        assert!(err(GraphSpec::Adjacency(vec![vec![0]]), 1).contains("names itself"));
        assert!(err(GraphSpec::Adjacency(vec![vec![1, 1], vec![0]]), 2).contains("twice"));
        assert!(
            err(GraphSpec::Adjacency(vec![vec![]]), 2).contains("one list of neighbours per robot")
        );
        assert!(err(GraphSpec::Ring, 2).contains("at least 3 robots, got 2"));
        assert_eq!(
            err(GraphSpec::Line, 10_000),
            "f.toml: `coordination.graph`: at most 512 robots in one world, got 10000"
        );
        assert!(err(GraphSpec::Complete, 0).contains("at least one robot"));
    }

    #[test]
    fn bad_links_name_the_field_and_the_reason() {
        let c = Checker::new(Path::new("f.toml"));
        let check = |l: LinkSpec| {
            l.validate(&c, "coordination.links")
                .unwrap_err()
                .to_string()
        };
        assert!(
            LinkSpec::ideal(50.0, 0.2)
                .validate(&c, "coordination.links")
                .is_ok()
        );
        assert_eq!(
            check(LinkSpec::ideal(50.0, -0.1)),
            "f.toml: `coordination.links.delay`: a delay cannot be negative, got -0.1 s"
        );
        let drop = LinkSpec {
            drop_probability: 1.5,
            ..LinkSpec::ideal(50.0, 0.1)
        };
        assert_eq!(
            check(drop),
            "f.toml: `coordination.links.drop_probability`: a probability between 0 and 1, got 1.5"
        );
        assert!(
            check(LinkSpec::ideal(0.0, 0.1)).contains("`coordination.links.rate`: must be > 0")
        );
        assert!(check(LinkSpec::ideal(50.0, f64::NAN)).contains("finite"));
        assert!(check(LinkSpec::ideal(1e3, 1e308)).contains("messages in flight"));
        let back = LinkSpec {
            outages: vec![Outage {
                start: 3.0,
                end: 1.0,
            }],
            ..LinkSpec::ideal(50.0, 0.1)
        };
        assert!(
            check(back).contains("`coordination.links.outages`: outage 0: needs 0 <= start < end")
        );
        let e = check_gain(&c, "coordination.k_c", -1.0)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "f.toml: `coordination.k_c`: must be >= 0, got -1");
    }
}
