//! Design points: where in parameter space a sweep runs. Pure math, no I/O.
//!
//! Every point is computed from its index alone, so that a sweep never holds
//! its design in memory (a sweep of 10⁶ runs costs what one of 10³ does):
//!
//! - a grid is the Cartesian product of *groups*; a group is one axis, or
//!   several axes of equal length zipped together. The last group varies
//!   fastest, like nested loops written in file order;
//! - a random design draws each coordinate uniformly (log-uniformly with
//!   `log`) in its range;
//! - a Latin hypercube of n samples cuts every range into n equal strata (equal
//!   in log space with `log`) and puts exactly one sample in each stratum of
//!   each axis (McKay, Beckman and Conover 1979): a random permutation of the
//!   strata per axis, a uniform offset within each stratum. The permutation is
//!   a keyed Feistel network on the next power of 4 above n, cycle-walked into
//!   0..n (Black and Rogaway 2002, "Ciphers with arbitrary finite domains"): a
//!   bijection evaluated at one index, instead of a shuffled list of n strata.
//!
//! Both random designs draw from ChaCha8 seeded by the sweep's `seed`, so the
//! same seed gives the same design on any machine. ChaCha is a counter-mode
//! generator: [`ChaCha8Rng::set_word_pos`] jumps to the draw of any index.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Value `k` of `n` evenly spaced values from `start` to `stop`, both included
/// (`start` if n = 1). The caller checks that `stop - start` is finite.
pub fn linspace_at(start: f64, stop: f64, n: usize, k: usize) -> f64 {
    if n <= 1 || k == 0 {
        start
    } else if k >= n - 1 {
        stop
    } else {
        start + (stop - start) * k as f64 / (n - 1) as f64
    }
}

/// Value `k` of `n` values from `start` to `stop` (both > 0) in geometric
/// progression, both included: numpy's `geomspace`, i.e. `logspace` of the
/// logarithms, with the ends exactly as written.
pub fn logspace_at(start: f64, stop: f64, n: usize, k: usize) -> f64 {
    if n <= 1 || k == 0 {
        start
    } else if k >= n - 1 {
        stop
    } else {
        linspace_at(start.ln(), stop.ln(), n, k).exp()
    }
}

/// A continuous range of a random design.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// Uniform in log space (lo > 0).
    pub log: bool,
}

impl Range {
    /// The point at fraction `u` ∈ [0, 1] of the range (of its logarithm with `log`).
    pub fn at(&self, u: f64) -> f64 {
        if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    /// The fraction of the range at which `x` lies (inverse of [`Range::at`]).
    pub fn fraction(&self, x: f64) -> f64 {
        if self.log {
            (x.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (x - self.lo) / (self.hi - self.lo)
        }
    }

    /// Which of `n` equal strata `x` falls in.
    pub fn stratum(&self, x: f64, n: usize) -> usize {
        ((self.fraction(x) * n as f64).floor().max(0.0) as usize).min(n - 1)
    }
}

/// Number of points of a grid whose groups have these lengths (`None` on overflow).
pub fn grid_size(lens: &[usize]) -> Option<usize> {
    lens.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n))
}

/// The stride of each group of a grid (mixed radix, last group fastest):
/// group `g` of point `v` is at position `(v / strides[g]) % lens[g]`.
/// Saturates instead of overflowing (the caller refuses such grids by their size).
pub fn grid_strides(lens: &[usize]) -> Vec<usize> {
    let mut strides = vec![1usize; lens.len()];
    for g in (0..lens.len().saturating_sub(1)).rev() {
        strides[g] = strides[g + 1].saturating_mul(lens[g + 1]);
    }
    strides
}

/// Per-group positions of grid point `v` (mixed radix, last group fastest).
pub fn grid_point(lens: &[usize], v: usize) -> Vec<usize> {
    grid_strides(lens)
        .iter()
        .zip(lens)
        .map(|(s, n)| (v / s) % n)
        .collect()
}

/// A uniform number in [0, 1) from 53 random bits.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The generator of a design seeded by `seed`, on `stream`, at its `draw`-th
/// 64-bit draw (two 32-bit words each).
fn rng_at(seed: u64, stream: u64, draw: u128) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng.set_word_pos(2 * draw);
    rng
}

/// Coordinate `axis` of point `v` of a random design in the box `ranges`:
/// the `(v × axes + axis)`-th draw of the seed's stream 0, i.e. the points
/// drawn one after the other, axis by axis.
pub fn random_at(ranges: &[Range], seed: u64, v: usize, axis: usize) -> f64 {
    let draw = v as u128 * ranges.len() as u128 + axis as u128;
    ranges[axis].at(unit(&mut rng_at(seed, 0, draw)))
}

/// A Latin hypercube of `samples` points, evaluated point by point.
#[derive(Debug, Clone, PartialEq)]
pub struct LatinHypercube {
    /// One range per axis.
    pub ranges: Vec<Range>,
    /// Points, and strata per axis.
    pub samples: usize,
    /// Fixes the permutations and the offsets.
    pub seed: u64,
    /// Round keys of each axis's permutation of the strata.
    keys: Vec<[u64; FEISTEL_ROUNDS]>,
    /// Bits of each half of the Feistel domain (the domain is 4^half_bits ≥ samples).
    half_bits: u32,
}

/// Four rounds make a Feistel network a pseudo-random permutation (Luby and Rackoff 1988).
const FEISTEL_ROUNDS: usize = 4;

/// SplitMix64's finaliser (Steele, Lea and Flood 2014): a 64-bit mixing function.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl LatinHypercube {
    /// The design of `samples` points in `ranges` drawn with `seed` (nothing is drawn yet).
    pub fn new(ranges: &[Range], samples: usize, seed: u64) -> Self {
        // The axis's keys from its own stream (odd streams; offsets use the even ones).
        let keys = (0..ranges.len())
            .map(|a| {
                let mut rng = rng_at(seed, 2 * a as u64 + 1, 0);
                std::array::from_fn(|_| rng.next_u64())
            })
            .collect();
        let bits = usize::BITS - samples.saturating_sub(1).leading_zeros();
        Self {
            ranges: ranges.to_vec(),
            samples,
            seed,
            keys,
            half_bits: bits.div_ceil(2).max(1),
        }
    }

    /// The stratum (0..samples) of point `v` on axis `axis`: a bijection of 0..samples.
    pub fn stratum(&self, v: usize, axis: usize) -> usize {
        let h = self.half_bits;
        let mask = (1u64 << h) - 1;
        let keys = &self.keys[axis];
        let permute = |x: u64| {
            let (mut l, mut r) = (x >> h, x & mask);
            for k in keys {
                (l, r) = (r, l ^ (mix(r ^ k) & mask));
            }
            (l << h) | r
        };
        // Cycle walking: apply the permutation of the 4^h domain until the
        // value lands in 0..samples. It does: the cycle through v (< samples)
        // comes back to v. A quarter at least of the domain is in range, so
        // this takes 4 steps on average; the domain size bounds it.
        let mut x = v as u64;
        for _ in 0..(1u128 << (2 * h)) {
            x = permute(x);
            if x < self.samples as u64 {
                return x as usize;
            }
        }
        unreachable!("a permutation's cycle returns to its start")
    }

    /// Coordinate `axis` of point `v`: a uniform offset within its stratum.
    pub fn at(&self, v: usize, axis: usize) -> f64 {
        let r = &self.ranges[axis];
        let n = self.samples as f64;
        let s = self.stratum(v, axis) as f64;
        let u = unit(&mut rng_at(self.seed, 2 * axis as u64 + 2, v as u128));
        let x = r.at((s + u) / n);
        // Rounding must not push a value across its stratum's edge.
        let lo = r.at(s / n);
        let hi = r.at((s + 1.0) / n);
        // (max/min, not clamp: clamp panics on NaN bounds.)
        x.min(hi.next_down()).max(lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spaces_include_their_ends() {
        let lin: Vec<f64> = (0..5).map(|k| linspace_at(0.0, 1.0, 5, k)).collect();
        assert_eq!(lin, [0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(linspace_at(0.3, 0.7, 1, 0), 0.3);
        let g: Vec<f64> = (0..3).map(|k| logspace_at(0.01, 1.0, 3, k)).collect();
        assert_eq!((g[0], g[2]), (0.01, 1.0));
        assert!((g[1] - 0.1).abs() < 1e-15);
        // A billion values cost nothing: value k is computed, not stored.
        assert_eq!(linspace_at(0.0, 1.0, 1_000_000_001, 500_000_000), 0.5);
    }

    #[test]
    fn grid_points_are_mixed_radix_last_fastest() {
        let lens = [2, 3];
        assert_eq!(grid_size(&lens), Some(6));
        let pts: Vec<_> = (0..6).map(|v| grid_point(&lens, v)).collect();
        assert_eq!(pts[0], [0, 0]);
        assert_eq!(pts[1], [0, 1]);
        assert_eq!(pts[3], [1, 0]);
        assert_eq!(pts[5], [1, 2]);
        assert_eq!(grid_size(&[usize::MAX, 2]), None);
        assert_eq!(grid_strides(&[usize::MAX, usize::MAX, 2])[0], usize::MAX);
    }

    fn box2() -> [Range; 2] {
        [
            Range {
                lo: 1.0,
                hi: 2.0,
                log: false,
            },
            Range {
                lo: 1e-3,
                hi: 1.0,
                log: true,
            },
        ]
    }

    #[test]
    fn random_points_stay_in_their_box_and_depend_on_the_seed() {
        let r = box2();
        let pts = |seed| -> Vec<[f64; 2]> {
            (0..200)
                .map(|v| [random_at(&r, seed, v, 0), random_at(&r, seed, v, 1)])
                .collect()
        };
        let a = pts(7);
        assert_eq!(a, pts(7));
        assert_ne!(a, pts(8));
        assert!(a.iter().all(|p| (1.0..2.0).contains(&p[0])));
        assert!(a.iter().all(|p| (1e-3..1.0).contains(&p[1])));
        // Log-uniform: about half the samples below the geometric mean 10^-1.5.
        let below = a.iter().filter(|p| p[1] < 10f64.powf(-1.5)).count();
        assert!((70..130).contains(&below), "{below}");
        // By index = drawn in sequence: the oracle is one generator read in order.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for p in &a[..5] {
            assert_eq!(p[0], r[0].at(unit(&mut rng)));
            assert_eq!(p[1], r[1].at(unit(&mut rng)));
        }
    }

    #[test]
    fn latin_hypercube_strata_are_a_permutation_for_any_size() {
        for n in [1, 2, 3, 4, 5, 17, 64, 65, 1000] {
            let lhs = LatinHypercube::new(&box2(), n, 11);
            for a in 0..2 {
                let mut hit = vec![false; n];
                for v in 0..n {
                    let s = lhs.stratum(v, a);
                    assert!(!hit[s], "n = {n}, axis {a}: stratum {s} twice");
                    hit[s] = true;
                    assert_eq!(box2()[a].stratum(lhs.at(v, a), n), s, "n = {n}");
                }
            }
        }
        // A huge design is as cheap to build as a small one.
        let big = LatinHypercube::new(&box2(), usize::MAX / 2, 3);
        assert!(big.stratum(12345, 1) < usize::MAX / 2);
    }
}
