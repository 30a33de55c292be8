//! Whether a polytope reaches across a hyperplane, decided exactly: the
//! tree's question "does this region, inside this cell, pass that plane by
//! more than the tolerance?", asked thousands of times on a few dozen rows
//! in a few dimensions.
//!
//! From a point p of the polytope `{x : a_i·x ≤ b_i}`, the part beyond
//! `h·x ≥ β` is non-empty iff the least-distance problem
//! `min ½|v|² s.t. a_i·v ≤ b_i − a_i·p, −h·v ≤ h·p − β` is feasible, and
//! then p + v* is a point of it. The exact active-set solver
//! ([`crate::qp::active_set`]) answers with that point or with a checked
//! Farkas certificate of emptiness, so degenerate and nearly dependent rows
//! (thin regions) cost no accuracy; when it stalls, Clarabel's LP maximum of
//! h·x decides.

use nalgebra::DMatrix;

use crate::qp::active_set::{Ldp, LeastDistanceRows};
use crate::qp::{QpBackend, QpStatus};

/// The rows `a_i·x ≤ b_i` of one polytope: `n` columns, row-major.
#[derive(Debug, Clone, Default)]
pub(crate) struct Rows {
    pub n: usize,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
}

impl Rows {
    /// No rows yet, room for `rows` of them.
    pub fn with_capacity(n: usize, rows: usize) -> Self {
        Rows {
            n,
            a: Vec::with_capacity(rows * n),
            b: Vec::with_capacity(rows),
        }
    }

    pub fn len(&self) -> usize {
        self.b.len()
    }

    /// Adds `a·x ≤ b`.
    pub fn push(&mut self, a: &[f64], b: f64) {
        self.a.extend_from_slice(a);
        self.b.push(b);
    }

    /// Adds `-a·x ≤ -b` (the other side of a hyperplane).
    pub fn push_neg(&mut self, a: &[f64], b: f64) {
        self.a.extend(a.iter().map(|v| -v));
        self.b.push(-b);
    }

    /// Adds the faces of the box `lo ≤ x ≤ hi`.
    pub fn push_box(&mut self, lo: &[f64], hi: &[f64]) {
        let n = self.n;
        for j in 0..n {
            for (sign, bound) in [(1.0, hi[j]), (-1.0, -lo[j])] {
                self.a
                    .extend((0..n).map(|k| if k == j { sign } else { 0.0 }));
                self.b.push(bound);
            }
        }
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Whether the polytope reaches `h·x ≥ beta`: `Ok(Some(x))` with such a
/// point x of it, `Ok(None)` when it does not (a checked certificate, or
/// Clarabel's maximum below the level), `Err(())` when neither solver
/// could tell. `p` is any point and `scale` the size of the polytope's
/// box: the problem is posed in `u = (x − p)/scale`, so that the solver's
/// tolerances (relative to O(1) data) are that small relative to the box.
pub(crate) fn reach(
    rows: &Rows,
    p: &[f64],
    h: &[f64],
    beta: f64,
    scale: f64,
) -> Result<Option<Vec<f64>>, ()> {
    let n = rows.n;
    let m = rows.len();
    let mut mat = Vec::with_capacity((m + 1) * n);
    let mut rhs = Vec::with_capacity(m + 1);
    for i in 0..m {
        mat.extend_from_slice(rows.row(i));
        rhs.push((rows.b[i] - dot(rows.row(i), p)) / scale);
    }
    mat.extend(h.iter().map(|v| -v));
    rhs.push((dot(h, p) - beta) / scale);
    match LeastDistanceRows::from_rows(n, &mat).solve(&rhs, &[]) {
        Ldp::Optimal { v, .. } => Ok(Some(p.iter().zip(&v).map(|(p, v)| p + scale * v).collect())),
        Ldp::Infeasible { .. } => Ok(None),
        Ldp::Stalled => {
            // Clarabel's maximiser of h·x over the polytope.
            let a = DMatrix::from_row_slice(m, n, &rows.a);
            let q: Vec<f64> = h.iter().map(|v| -v).collect();
            let sol = crate::qp::default_backend()
                .solve(None, &q, &a, &rows.b)
                .map_err(|_| ())?;
            match sol.status {
                QpStatus::Optimal if dot(h, &sol.x) >= beta => Ok(Some(sol.x)),
                QpStatus::Optimal => Ok(None),
                _ => Err(()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::clarabel::ClarabelBackend;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random polytopes about a known point in 1-8 dimensions (with
    /// duplicated rows): `reach` finds a point beyond exactly when
    /// Clarabel's maximum passes the level by a clear margin, and never
    /// when it falls short by one; its points are in the polytope.
    #[test]
    fn agrees_with_the_lp_maximum() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut clarabel = ClarabelBackend::default();
        let mut both = [0usize; 2];
        for trial in 0..400 {
            let n = rng.random_range(1..=8usize);
            let mut rows = Rows::with_capacity(n, 0);
            let p: Vec<f64> = (0..n).map(|_| rng.random_range(-0.5..0.5)).collect();
            for _ in 0..rng.random_range(0..30) {
                let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let norm = dot(&a, &a).sqrt();
                let a: Vec<f64> = a.iter().map(|v| v / norm).collect();
                let b = dot(&a, &p) + rng.random_range(0.0..0.5);
                rows.push(&a, b);
                if rng.random_range(0..5) == 0 {
                    rows.push(&a, b);
                }
            }
            rows.push_box(&vec![-1.0; n], &vec![1.0; n]);
            let h: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let a = DMatrix::from_row_slice(rows.len(), n, &rows.a);
            let q: Vec<f64> = h.iter().map(|v| -v).collect();
            let sol = clarabel.solve(None, &q, &a, &rows.b).expect("clarabel");
            assert_eq!(sol.status, QpStatus::Optimal);
            let top = dot(&h, &sol.x);
            for (k, beta) in [top - 1e-6, top + 1e-6].into_iter().enumerate() {
                let found = reach(&rows, &p, &h, beta, 1.0).expect("decided");
                assert_eq!(found.is_some(), k == 0, "trial {trial}, level {k}");
                if let Some(x) = found {
                    assert!(dot(&h, &x) >= beta - 1e-9);
                    for i in 0..rows.len() {
                        assert!(dot(rows.row(i), &x) <= rows.b[i] + 1e-9, "trial {trial}");
                    }
                }
                both[k] += 1;
            }
        }
        assert_eq!(both, [400, 400]);
    }
}
