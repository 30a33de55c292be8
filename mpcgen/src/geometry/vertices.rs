//! Vertices of a bounded polyhedron `{θ : a_k·θ ≤ b_k} ∩ box` by the double
//! description method (Motzkin et al. 1953; Fukuda and Prodon 1996): start
//! from the 2ⁿ box corners and cut by one halfspace at a time. Cutting keeps
//! the vertices inside, drops those outside, and adds one vertex on every
//! edge from an inside to an outside vertex. Two vertices span an edge when
//! the planes active at both (at least n − 1 of them) are active at no other
//! vertex (the combinatorial adjacency test), which is exact under
//! degeneracy (more than n planes through a vertex), the normal case here.
//!
//! The vertex set replaces the redundancy LPs of [`super::facets`]: the
//! largest `a·θ` over the polytope is attained at a vertex, so the vertex
//! maximiser is an LP optimum.

use super::{dot, Bounds};

/// A vertex lies on a plane when its slack is within `±VERTEX_TOL`, inside
/// when the slack is larger and outside when smaller. Rows are unit-norm and
/// vertex coordinates carry the round-off of a few edge interpolations
/// (~1e-13 relative), so 1e-9 separates the three reliably.
pub const VERTEX_TOL: f64 = 1e-9;

/// Above this many vertices the set gives up (the caller falls back to
/// LPs): cutting is quadratic in the vertex count, and an LP is cheaper than
/// cutting a polytope of many thousand vertices.
pub const VERTEX_MAX: usize = 4096;

/// Planes are tracked in a 128-bit mask: the 2n box faces and the facets
/// added so far. A polytope with more planes falls back to LPs.
const MAX_PLANES: usize = 128;

/// The vertices of (added halfspaces) ∩ box, with the planes active at each.
#[derive(Debug, Clone)]
pub struct Vertices {
    n: usize,
    planes: usize,
    /// Coordinates, `n` per vertex.
    xs: Vec<f64>,
    /// Active planes per vertex: bit 2j is `θ_j ≤ hi_j`, bit 2j+1 is
    /// `θ_j ≥ lo_j`, bit 2n + k the k-th added halfspace.
    active: Vec<u128>,
}

impl Vertices {
    /// The box's corners, or None when the box has more than [`VERTEX_MAX`]
    /// corners or too many faces.
    pub fn of_box(bx: &Bounds) -> Option<Self> {
        let n = bx.lo.len();
        if n == 0 || 2 * n > MAX_PLANES || n >= usize::BITS as usize || (1usize << n) > VERTEX_MAX {
            return None;
        }
        let count = 1usize << n;
        let mut xs = Vec::with_capacity(count * n);
        let mut active = Vec::with_capacity(count);
        for corner in 0..count {
            let mut mask = 0u128;
            for j in 0..n {
                if corner >> j & 1 == 1 {
                    xs.push(bx.hi[j]);
                    mask |= 1 << (2 * j);
                } else {
                    xs.push(bx.lo[j]);
                    mask |= 1 << (2 * j + 1);
                }
            }
            active.push(mask);
        }
        Some(Self {
            n,
            planes: 2 * n,
            xs,
            active,
        })
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.active.len()
    }

    /// Whether there is no vertex (the polytope is empty).
    pub fn is_empty(&self) -> bool {
        self.active.is_empty()
    }

    /// Vertex `v`.
    pub fn vertex(&self, v: usize) -> &[f64] {
        &self.xs[v * self.n..(v + 1) * self.n]
    }

    /// The smallest box containing every vertex.
    pub fn bounding_box(&self) -> Bounds {
        let mut lo = vec![f64::INFINITY; self.n];
        let mut hi = vec![f64::NEG_INFINITY; self.n];
        for v in 0..self.len() {
            for (j, x) in self.vertex(v).iter().enumerate() {
                lo[j] = lo[j].min(*x);
                hi[j] = hi[j].max(*x);
            }
        }
        Bounds { lo, hi }
    }

    /// The vertex maximising `a·θ` and that maximum (None when empty).
    pub fn argmax(&self, a: &[f64]) -> Option<(&[f64], f64)> {
        (0..self.len())
            .map(|v| (self.vertex(v), dot(a, self.vertex(v))))
            .fold(None, |best, (v, t)| match best {
                Some((_, bt)) if bt >= t => best,
                _ => Some((v, t)),
            })
    }

    /// Intersects with `a·θ ≤ b`. Returns false (and leaves the set unusable)
    /// when the result would exceed [`VERTEX_MAX`] vertices or the plane
    /// mask is full; the caller must then drop the set.
    pub fn cut(&mut self, a: &[f64], b: f64) -> bool {
        if self.planes >= MAX_PLANES {
            return false;
        }
        let bit = 1u128 << self.planes;
        self.planes += 1;
        let n = self.n;
        let slack: Vec<f64> = (0..self.len())
            .map(|v| b - dot(a, self.vertex(v)))
            .collect();
        let outside: Vec<usize> = (0..self.len())
            .filter(|&v| slack[v] < -VERTEX_TOL)
            .collect();
        if outside.is_empty() {
            for (mask, s) in self.active.iter_mut().zip(&slack) {
                if *s <= VERTEX_TOL {
                    *mask |= bit;
                }
            }
            return true;
        }
        let inside: Vec<usize> = (0..self.len()).filter(|&v| slack[v] > VERTEX_TOL).collect();
        let mut new_xs = Vec::new();
        let mut new_active = Vec::new();
        for &u in &inside {
            for &w in &outside {
                let common = self.active[u] & self.active[w];
                if (common.count_ones() as usize) + 1 < n {
                    continue;
                }
                // Adjacent iff no third vertex has every common plane active.
                // Two simple vertices (n planes each) sharing n - 1 are the
                // two ends of that line's segment: adjacent, no scan needed.
                let simple = self.active[u].count_ones() as usize == n
                    && self.active[w].count_ones() as usize == n;
                let shared = !simple
                    && self
                        .active
                        .iter()
                        .enumerate()
                        .any(|(z, &m)| z != u && z != w && m & common == common);
                if shared {
                    continue;
                }
                // The edge crosses the plane at slack 0 (eq. of the segment).
                let t = slack[u] / (slack[u] - slack[w]);
                let (xu, xw) = (self.vertex(u), self.vertex(w));
                new_xs.extend(xu.iter().zip(xw).map(|(p, q)| p + t * (q - p)));
                new_active.push(common | bit);
                if self.len() - outside.len() + new_active.len() > VERTEX_MAX {
                    return false;
                }
            }
        }
        let mut xs = Vec::with_capacity(self.xs.len());
        let mut active = Vec::with_capacity(self.len());
        for (v, &s) in slack.iter().enumerate() {
            if s >= -VERTEX_TOL {
                xs.extend_from_slice(self.vertex(v));
                active.push(if s <= VERTEX_TOL {
                    self.active[v] | bit
                } else {
                    self.active[v]
                });
            }
        }
        xs.extend(new_xs);
        active.extend(new_active);
        self.xs = xs;
        self.active = active;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force vertices: every n-subset of planes, solved by Cramer's
    /// rule (n = 2, 3) or elimination, kept when feasible.
    fn brute(planes: &[(Vec<f64>, f64)], n: usize) -> Vec<Vec<f64>> {
        let m = planes.len();
        let mut out: Vec<Vec<f64>> = Vec::new();
        let mut idx: Vec<usize> = (0..n).collect();
        loop {
            let a = nalgebra::DMatrix::from_fn(n, n, |r, c| planes[idx[r]].0[c]);
            let b = nalgebra::DVector::from_fn(n, |r, _| planes[idx[r]].1);
            if a.determinant().abs() > 1e-9 {
                if let Some(x) = a.lu().solve(&b) {
                    let v: Vec<f64> = x.iter().cloned().collect();
                    if planes.iter().all(|(pa, pb)| pb - dot(pa, &v) >= -1e-9)
                        && !out
                            .iter()
                            .any(|o| o.iter().zip(&v).all(|(p, q)| (p - q).abs() < 1e-7))
                    {
                        out.push(v);
                    }
                }
            }
            let mut k = n;
            while k > 0 && idx[k - 1] == m - n + k - 1 {
                k -= 1;
            }
            if k == 0 {
                break;
            }
            idx[k - 1] += 1;
            for j in k..n {
                idx[j] = idx[j - 1] + 1;
            }
        }
        out
    }

    /// Deterministic pseudo-random numbers in [-1, 1) (xorshift).
    fn rng(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn same_set(a: &Vertices, b: &[Vec<f64>]) -> bool {
        a.len() == b.len()
            && b.iter().all(|v| {
                (0..a.len()).any(|k| a.vertex(k).iter().zip(v).all(|(p, q)| (p - q).abs() < 1e-7))
            })
    }

    /// Random polytopes in 2-4 dimensions, including planes through
    /// existing vertices (degenerate vertices): the double description
    /// equals brute-force enumeration.
    #[test]
    fn equals_brute_force_enumeration() {
        let mut s = 0x9e3779b97f4a7c15u64;
        for n in 2..=4 {
            for _ in 0..40 {
                let bx = Bounds {
                    lo: vec![-1.0; n],
                    hi: vec![1.0; n],
                };
                let mut vs = Vertices::of_box(&bx).unwrap();
                let mut planes: Vec<(Vec<f64>, f64)> = Vec::new();
                for j in 0..n {
                    let mut e = vec![0.0; n];
                    e[j] = 1.0;
                    planes.push((e.clone(), 1.0));
                    e[j] = -1.0;
                    planes.push((e, 1.0));
                }
                for k in 0..8 {
                    let a: Vec<f64> = (0..n).map(|_| rng(&mut s)).collect();
                    let norm = dot(&a, &a).sqrt();
                    let a: Vec<f64> = a.iter().map(|x| x / norm).collect();
                    // Every third plane passes through a current vertex.
                    let b = if k % 3 == 2 && !vs.is_empty() {
                        dot(&a, vs.vertex(0))
                    } else {
                        0.3 + 0.5 * rng(&mut s).abs()
                    };
                    assert!(vs.cut(&a, b));
                    planes.push((a, b));
                }
                let want = brute(&planes, n);
                assert!(
                    same_set(&vs, &want),
                    "n = {n}: {} vs {}",
                    vs.len(),
                    want.len()
                );
            }
        }
    }

    /// Hand case: the square [-1, 1]² cut by x + y ≤ 1 loses the corner
    /// (1, 1) and gains (1, 0) and (0, 1).
    #[test]
    fn square_cut_by_diagonal() {
        let bx = Bounds {
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
        };
        let mut vs = Vertices::of_box(&bx).unwrap();
        let r = 1.0 / 2f64.sqrt();
        assert!(vs.cut(&[r, r], r));
        let want = vec![
            vec![-1.0, -1.0],
            vec![1.0, -1.0],
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![-1.0, 1.0],
        ];
        assert!(same_set(&vs, &want));
        assert_eq!(
            vs.argmax(&[1.0, 1.0]).map(|(_, t)| (t * 1e12).round()),
            Some(1e12)
        );
    }
}
