//! Convex polytopes held by their vertices, each tagged with the hyperplanes
//! active at it, and clipped by a hyperplane exactly (no LP).
//!
//! Clipping `P ∩ {a·x <= b}` keeps the vertices below the plane and adds,
//! for every edge that crosses it, the crossing point. Two vertices span an
//! edge when the hyperplanes active at both have rank `n - 1` (they then
//! pin a face of dimension ≤ 1 that contains both, i.e. the edge between
//! them). Regions here have at most a few dimensions and a few dozen
//! vertices, so the quadratic edge search is cheap, and the vertex sets
//! classify a polytope against any hyperplane exactly: it lies below iff
//! every vertex does.

use super::planes::PlaneTable;

/// A vertex lies on a hyperplane when `|a·v - b| <= SIDE_TOL · scale`; a
/// polytope straddles a hyperplane only when vertices lie beyond it on both
/// sides. Vertices come from a few interpolations of exact corners, with
/// round-off ~1e-14; 1e-9 is far above that and far below any region width
/// that the solver's full-dimensionality test (Chebyshev radius) accepts.
pub const SIDE_TOL: f64 = 1e-9;

/// Normals are linearly dependent when elimination leaves a pivot below
/// this (they are unit vectors, so this is an angle of ~1e-9 rad).
const RANK_TOL: f64 = 1e-9;

/// A vertex and the sorted ids of the hyperplanes active at it.
#[derive(Debug, Clone)]
pub(crate) struct Vertex {
    pub x: Vec<f64>,
    pub active: Vec<usize>,
}

/// Where a polytope lies with respect to a hyperplane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Side {
    Below,
    Above,
    Straddle,
}

/// A convex polytope given by its vertices.
#[derive(Debug, Clone)]
pub(crate) struct Polytope {
    pub vertices: Vec<Vertex>,
}

impl Polytope {
    /// The box `lo <= x <= hi`; `planes` must hold its facets, `x_j <= hi_j`
    /// at id `upper[j]` and `x_j >= lo_j` at id `lower[j]`.
    pub fn from_box(lo: &[f64], hi: &[f64], lower: &[usize], upper: &[usize]) -> Self {
        let n = lo.len();
        let mut vertices = Vec::with_capacity(1 << n);
        for mask in 0..(1usize << n) {
            let mut x = Vec::with_capacity(n);
            let mut active = Vec::with_capacity(n);
            for j in 0..n {
                if mask & (1 << j) != 0 {
                    x.push(hi[j]);
                    active.push(upper[j]);
                } else {
                    x.push(lo[j]);
                    active.push(lower[j]);
                }
            }
            active.sort_unstable();
            vertices.push(Vertex { x, active });
        }
        Polytope { vertices }
    }

    /// Side of hyperplane `k`: below when no vertex is above it by more than
    /// `tol`, above likewise, else straddling.
    pub fn side(&self, planes: &PlaneTable, k: usize, tol: f64) -> Side {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in &self.vertices {
            let s = planes.value(k, &v.x);
            lo = lo.min(s);
            hi = hi.max(s);
        }
        if hi <= tol {
            Side::Below
        } else if lo >= -tol {
            Side::Above
        } else {
            Side::Straddle
        }
    }

    /// `self ∩ {a_k·x <= b_k}` (or `>=` when `above`), `None` when that is
    /// empty or thinner than `tol`.
    pub fn clip(&self, planes: &PlaneTable, k: usize, above: bool, tol: f64) -> Option<Polytope> {
        let n = planes.n;
        let sign = if above { -1.0 } else { 1.0 };
        let s: Vec<f64> = self
            .vertices
            .iter()
            .map(|v| sign * planes.value(k, &v.x))
            .collect();
        // Thin or empty on the kept side.
        if s.iter().all(|v| *v >= -tol) {
            return None;
        }
        let mut out: Vec<Vertex> = Vec::new();
        for (v, sv) in self.vertices.iter().zip(&s) {
            if *sv <= tol {
                let mut v = v.clone();
                if sv.abs() <= tol {
                    insert_sorted(&mut v.active, k);
                }
                push_unique(&mut out, v, tol);
            }
        }
        // Edges from a vertex strictly below to one strictly above.
        for (i, (u, su)) in self.vertices.iter().zip(&s).enumerate() {
            if *su >= -tol {
                continue;
            }
            for (j, (v, sv)) in self.vertices.iter().zip(&s).enumerate() {
                if j == i || *sv <= tol {
                    continue;
                }
                let common = intersect(&u.active, &v.active);
                if common.len() + 1 < n || rank(planes, &common) + 1 < n {
                    continue;
                }
                let t = su / (su - sv);
                let x: Vec<f64> = u.x.iter().zip(&v.x).map(|(p, q)| p + t * (q - p)).collect();
                let mut active = common;
                insert_sorted(&mut active, k);
                push_unique(&mut out, Vertex { x, active }, tol);
            }
        }
        if out.len() < n + 1 {
            return None;
        }
        Some(Polytope { vertices: out })
    }
}

fn insert_sorted(v: &mut Vec<usize>, k: usize) {
    if let Err(pos) = v.binary_search(&k) {
        v.insert(pos, k);
    }
}

fn intersect(p: &[usize], q: &[usize]) -> Vec<usize> {
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::new();
    while i < p.len() && j < q.len() {
        match p[i].cmp(&q[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(p[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out
}

/// Adds `v`, merging it with an existing vertex within `tol` (a degenerate
/// vertex reached from several edges).
fn push_unique(out: &mut Vec<Vertex>, v: Vertex, tol: f64) {
    for w in out.iter_mut() {
        if w.x.iter().zip(&v.x).all(|(p, q)| (p - q).abs() <= tol) {
            for k in v.active {
                insert_sorted(&mut w.active, k);
            }
            return;
        }
    }
    out.push(v);
}

/// Rank of the normals of `ids` (Gaussian elimination with partial pivoting).
fn rank(planes: &PlaneTable, ids: &[usize]) -> usize {
    let n = planes.n;
    let mut m: Vec<Vec<f64>> = ids.iter().map(|&k| planes.normal(k).to_vec()).collect();
    let mut r = 0;
    for col in 0..n {
        let Some(p) = (r..m.len()).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))
        else {
            break;
        };
        if m[p][col].abs() <= RANK_TOL {
            continue;
        }
        m.swap(r, p);
        let (top, rest) = m.split_at_mut(r + 1);
        let pivot = &top[r];
        for row in rest {
            let f = row[col] / pivot[col];
            for (v, p) in row.iter_mut().zip(pivot).skip(col) {
                *v -= f * p;
            }
        }
        r += 1;
        if r == m.len() {
            break;
        }
    }
    r
}
