//! Seeded sample points of a region box: a regular grid (corners, faces and
//! interior) and uniform random points from a ChaCha8 stream.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Seed of every random sample in the suite (fixed: failures reproduce).
pub const SEED: u64 = 0x6d70_6367_656e; // "mpcgen"

/// Random points per spec (the suite's required 10,000).
pub const RANDOM_POINTS: usize = 10_000;

/// Grid points per spec, at most: the per-axis count is the largest k ≥ 3
/// with kⁿ ≤ this.
pub const GRID_POINTS: usize = 2_000;

/// A regular grid with `k` points per axis (k ≥ 3, kⁿ ≤ [`GRID_POINTS`]).
pub fn grid(lo: &[f64], hi: &[f64]) -> Vec<Vec<f64>> {
    let n = lo.len();
    let mut k = 3usize;
    while (k + 1).pow(n as u32) <= GRID_POINTS {
        k += 1;
    }
    let total = k.pow(n as u32);
    (0..total)
        .map(|mut idx| {
            (0..n)
                .map(|d| {
                    let i = idx % k;
                    idx /= k;
                    lo[d] + (hi[d] - lo[d]) * i as f64 / (k - 1) as f64
                })
                .collect()
        })
        .collect()
}

/// `count` uniform points of the box from the stream seeded with `seed`.
pub fn random(lo: &[f64], hi: &[f64], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            lo.iter()
                .zip(hi)
                .map(|(l, h)| l + (h - l) * rng.random::<f64>())
                .collect()
        })
        .collect()
}
