//! An exact dual active-set solver for the least-distance problem
//!
//! ```text
//! minimise ½|v|²   subject to   M v ≤ b,
//! ```
//!
//! the method of DAQP (Arnström, Bemporad and Axehill, "A dual active-set
//! solver for embedded quadratic programming using recursive LDLᵀ
//! updates", IEEE TAC 2022), written here for small dense problems.
//!
//! The dual is `min ½ λᵀ(M_W M_Wᵀ)λ + b_Wᵀλ` over λ ≥ 0. The method keeps a
//! working set W of linearly independent rows with λ_W ≥ 0 and the primal
//! point v = −M_Wᵀλ_W. When the stationary point λ* = −(M_W M_Wᵀ)⁻¹ b_W of
//! W is non-negative, v* = −M_Wᵀλ* is optimal for the rows of W; the most
//! violated other row then joins W, or v* is optimal for all rows. When λ*
//! has negative entries, λ moves towards λ* until the first entry reaches
//! zero, and that row leaves W. When a joining row j depends on W
//! (M_j = Σ α_i M_i), λ_j grows while λ_W decreases along −α, keeping v
//! fixed, until an entry of λ_W reaches zero and leaves; if no α_i is
//! positive the growth is unbounded, a Farkas certificate y ≥ 0 with
//! yᵀM = 0 and yᵀb < 0: the constraints are infeasible.
//!
//! The answer is exact up to round-off: the optimal W is found
//! combinatorially and v, λ come from one Cholesky solve on it, so rows that
//! are never active (bounds of 1e7 beside O(1) data) never enter and cannot
//! spoil the accuracy, unlike an interior-point method whose tolerances are
//! relative to |b|.

use nalgebra::{Cholesky, DMatrix, DVector};

/// A row is violated when `M_j v − b_j` exceeds this times `max(1, |b_j|)`
/// (unit rows): far above the round-off of an exact solve on the working
/// set (~1e-15 relative), far below any violation that matters.
pub const PRIMAL_TOL: f64 = 1e-10;

/// A stationary multiplier is taken as non-negative when it exceeds
/// `-DUAL_TOL · max(1, |λ*|_max)`: the QR solve of a working set whose
/// rows pass `DEPENDENT_RESIDUAL` is accurate far beyond this where the
/// multipliers are O(1), and relative to their size where they are large.
pub const DUAL_TOL: f64 = 1e-11;

/// A coefficient of a dependent row's expansion takes part in the ratio
/// test when it exceeds this (unit rows; the expansion is exact to ~1e-14).
const DEPENDENCY_COEF: f64 = 1e-9;

/// A row depends on the rows before it in the working set when its
/// distance from their span (the diagonal of the QR factor of `M_Wᵀ`, unit
/// rows) is at most this: exact dependencies (duplicated or combined rows)
/// leave round-off ~1e-15. Nearly dependent rows above it join: the QR
/// factor keeps its accuracy where the Gram matrix would square the
/// condition number, and the answer is checked before it is returned.
const DEPENDENT_RESIDUAL: f64 = 1e-11;

/// At an optimum the working set's rows hold with equality to this times
/// `max(1, |b_i|)` (unit rows), and a Farkas certificate has
/// `|yᵀM| ≤ this · Σ y_i` (exact dependencies leave ~1e-15, the nearly
/// dependent ones accepted by [`DEPENDENT_RESIDUAL`] ~1e-11).
const COMPLEMENTARITY_TOL: f64 = 1e-9;

/// A Farkas certificate proves infeasibility when `yᵀb < −this · Σ y_i |b_i|`:
/// the round-off of that sum is ~1e-16 of its terms, so this is a margin
/// of four orders, and it holds for points a relative 1e-12 beyond the
/// feasible set, however large the right-hand sides.
const CERTIFICATE_GAP: f64 = 1e-12;

/// Rows shorter than this (relative to the longest) involve no variable:
/// the constraint is `0 ≤ b_j`.
const ZERO_ROW_REL: f64 = 1e-12;

/// Iterations allowed per row and variable: each iteration adds or removes
/// one row and the dual objective strictly increases, so a finite method
/// needs far fewer; the cap only stops a cycle under heavy degeneracy.
const ITERATIONS_PER_ROW: usize = 20;

/// The outcome of a least-distance problem.
#[derive(Debug, Clone, PartialEq)]
pub enum Ldp {
    /// The minimiser, its active working set (sorted, linearly independent
    /// rows) and their multipliers (in the order of `active`).
    Optimal {
        /// v*.
        v: Vec<f64>,
        /// The working set at the optimum, sorted.
        active: Vec<usize>,
        /// λ of each row of `active` (non-negative).
        lambda: Vec<f64>,
    },
    /// No v satisfies the rows: `y ≥ 0` (one entry per row) with `yᵀM = 0`
    /// and `yᵀb < 0`.
    Infeasible {
        /// The Farkas certificate.
        certificate: Vec<f64>,
    },
    /// The iteration cap was reached (a degenerate cycle).
    Stalled,
}

/// The least-distance data, rows scaled to unit length once.
#[derive(Debug, Clone)]
pub struct LeastDistanceRows {
    /// Columns (variables).
    nz: usize,
    /// The rows scaled to unit length (zero rows left zero), row-major.
    unit: Vec<f64>,
    norms: Vec<f64>,
    zero: Vec<bool>,
}

impl LeastDistanceRows {
    /// Takes `M` (any row lengths; zero rows allowed).
    pub fn new(m: DMatrix<f64>) -> Self {
        // The column-major storage of Mᵀ is M row by row.
        Self::from_rows(m.ncols(), m.transpose().as_slice())
    }

    /// Takes `M` as rows of `nz` entries, row-major (any row lengths; zero
    /// rows allowed).
    pub fn from_rows(nz: usize, m: &[f64]) -> Self {
        let n_rows = m.len().checked_div(nz).unwrap_or(0);
        let row = |i: usize| &m[i * nz..(i + 1) * nz];
        let norms: Vec<f64> = (0..n_rows)
            .map(|i| row(i).iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect();
        let longest = norms.iter().cloned().fold(0.0, f64::max);
        let zero: Vec<bool> = norms
            .iter()
            .map(|n| *n <= ZERO_ROW_REL * longest || *n == 0.0)
            .collect();
        let mut unit = Vec::with_capacity(n_rows * nz);
        for i in 0..n_rows {
            let s = if zero[i] { 0.0 } else { 1.0 / norms[i] };
            unit.extend(row(i).iter().map(|v| v * s));
        }
        LeastDistanceRows {
            nz,
            unit,
            norms,
            zero,
        }
    }

    /// Solves `min ½|v|² s.t. M v ≤ b`, starting from the working set
    /// `warm` (rows that are dependent or have negative multipliers are
    /// dropped on the way).
    pub fn solve(&self, b: &[f64], warm: &[usize]) -> Ldp {
        Solver::new(self, b).run(warm)
    }
}

struct Solver<'r> {
    rows: &'r LeastDistanceRows,
    /// b scaled like the rows.
    b: Vec<f64>,
    /// Working set and its multipliers (same order).
    w: Vec<usize>,
    lambda: Vec<f64>,
    /// Per row: whether it is in the working set.
    in_w: Vec<bool>,
    /// The QR factor of the last set factored.
    f: Factor,
    /// Scratch of the stationary solve: b_W, t, λ*.
    bw: Vec<f64>,
    t: Vec<f64>,
    star: Vec<f64>,
}

/// The thin QR factor `M_Sᵀ = Q R` of a set S of at most `nz` unit rows:
/// `q` holds the columns of Q (column c at `c·nz`), `r` the upper
/// triangle of R (`R_ij` at `i·nz + j`), `k` the set's size. Buffers of
/// `nz²` entries, reused by every factorisation of a solve.
struct Factor {
    nz: usize,
    k: usize,
    q: Vec<f64>,
    r: Vec<f64>,
}

impl Factor {
    fn new(nz: usize) -> Self {
        Factor {
            nz,
            k: 0,
            q: vec![0.0; nz * nz],
            r: vec![0.0; nz * nz],
        }
    }

    fn r(&self, i: usize, j: usize) -> f64 {
        self.r[i * self.nz + j]
    }

    fn q_col(&self, c: usize) -> &[f64] {
        &self.q[c * self.nz..(c + 1) * self.nz]
    }

    /// Factors the rows `set` of `rows` (at most `nz` of them) by modified
    /// Gram-Schmidt with one reorthogonalisation ("twice is enough":
    /// orthogonal to round-off like Householder QR): `R_cc` is the
    /// distance of row c from the span of those before it.
    fn factor(&mut self, rows: &LeastDistanceRows, set: &[usize]) {
        let nz = self.nz;
        self.k = set.len();
        self.r[..].fill(0.0);
        for (c, &i) in set.iter().enumerate() {
            let (done, rest) = self.q.split_at_mut(c * nz);
            let v = &mut rest[..nz];
            v.copy_from_slice(&rows.unit[i * nz..(i + 1) * nz]);
            for _ in 0..2 {
                for j in 0..c {
                    let qj = &done[j * nz..(j + 1) * nz];
                    let d: f64 = qj.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
                    self.r[j * nz + c] += d;
                    for (x, y) in v.iter_mut().zip(qj) {
                        *x -= d * y;
                    }
                }
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            self.r[c * nz + c] = norm;
            let s = if norm > 0.0 { 1.0 / norm } else { 0.0 };
            v.iter_mut().for_each(|x| *x *= s);
        }
    }

    /// t with `Rᵀ t = b` (forward substitution) into `t`; false on a zero
    /// diagonal.
    fn tr_solve(&self, b: &[f64], t: &mut Vec<f64>) -> bool {
        t.clear();
        for (i, bi) in b.iter().enumerate().take(self.k) {
            let d = self.r(i, i);
            if d == 0.0 {
                return false;
            }
            let s: f64 = (0..i).map(|j| self.r(j, i) * t[j]).sum();
            t.push((bi - s) / d);
        }
        true
    }

    /// x with `R x = t` (back substitution) into `x`; false on a zero
    /// diagonal.
    fn solve(&self, t: &[f64], x: &mut Vec<f64>) -> bool {
        x.clear();
        x.resize(self.k, 0.0);
        for i in (0..self.k).rev() {
            let d = self.r(i, i);
            if d == 0.0 {
                return false;
            }
            let s: f64 = (i + 1..self.k).map(|j| self.r(i, j) * x[j]).sum();
            x[i] = (t[i] - s) / d;
        }
        true
    }

    /// `Q t`.
    fn q_times(&self, t: &[f64]) -> Vec<f64> {
        let mut v = vec![0.0; self.nz];
        for (c, tc) in t.iter().enumerate() {
            for (x, q) in v.iter_mut().zip(self.q_col(c)) {
                *x += tc * q;
            }
        }
        v
    }

    /// Whether no row of the factored set depends on those before it
    /// ([`DEPENDENT_RESIDUAL`]).
    fn independent(&self) -> bool {
        (0..self.k).all(|i| self.r(i, i).abs() > DEPENDENT_RESIDUAL)
    }

    /// `Qᵀ m`.
    fn qt_times(&self, m: &[f64]) -> Vec<f64> {
        (0..self.k)
            .map(|c| self.q_col(c).iter().zip(m).map(|(a, b)| a * b).sum())
            .collect()
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

impl<'r> Solver<'r> {
    fn new(rows: &'r LeastDistanceRows, b: &[f64]) -> Self {
        let b: Vec<f64> = b
            .iter()
            .zip(&rows.norms)
            .zip(&rows.zero)
            .map(|((b, n), z)| if *z { *b } else { b / n })
            .collect();
        Solver {
            rows,
            in_w: vec![false; b.len()],
            b,
            w: Vec::new(),
            lambda: Vec::new(),
            f: Factor::new(rows.nz),
            bw: Vec::with_capacity(rows.nz),
            t: Vec::with_capacity(rows.nz),
            star: Vec::with_capacity(rows.nz),
        }
    }

    /// Row i of M, unit length.
    fn row(&self, i: usize) -> &[f64] {
        &self.rows.unit[i * self.rows.nz..(i + 1) * self.rows.nz]
    }

    /// Row i of M (unit length) dotted with v.
    fn dot(&self, i: usize, v: &[f64]) -> f64 {
        self.row(i).iter().zip(v.iter()).map(|(a, b)| a * b).sum()
    }

    /// Factors the working set into `self.f` (so that `M_W M_Wᵀ = RᵀR`);
    /// false when some row depends on those before it
    /// ([`DEPENDENT_RESIDUAL`]) or W has more rows than columns.
    fn factor_w(&mut self) -> bool {
        if self.w.len() > self.rows.nz {
            return false;
        }
        self.f.factor(self.rows, &self.w);
        self.f.independent()
    }

    fn push(&mut self, j: usize) {
        self.w.push(j);
        self.lambda.push(0.0);
        self.in_w[j] = true;
    }

    fn remove(&mut self, k: usize) {
        let j = self.w.remove(k);
        self.lambda.remove(k);
        self.in_w[j] = false;
    }

    fn run(mut self, warm: &[usize]) -> Ldp {
        // Zero rows are `0 ≤ b_j`: infeasible at once when b_j < 0.
        for j in 0..self.b.len() {
            if self.rows.zero[j] && self.b[j] < -PRIMAL_TOL * self.b[j].abs().max(1.0) {
                let mut y = vec![0.0; self.b.len()];
                y[j] = 1.0;
                return Ldp::Infeasible { certificate: y };
            }
        }
        // A warm start: the largest independent prefix of `warm`, λ = 0
        // (dual feasible; the first stationary solve moves it).
        for &j in warm {
            if j < self.b.len() && !self.rows.zero[j] && !self.in_w[j] {
                self.push(j);
                if !self.factor_w() {
                    self.remove(self.w.len() - 1);
                }
            }
        }
        let nz = self.rows.nz;
        let cap = ITERATIONS_PER_ROW * (self.b.len() + nz + 1);
        for _ in 0..cap {
            if !self.factor_w() {
                // The last row added depends on the others (the rest of
                // the working set was independent when it joined).
                let alpha = self.last_expansion();
                match alpha.as_ref().and_then(|a| self.exchange_dependent(a)) {
                    Some(()) => continue,
                    None => return self.infeasible(alpha.as_deref()),
                }
            }
            // Stationarity on W (v = −M_Wᵀλ, M_W v = b_W): λ* = −R⁻¹ t
            // with Rᵀ t = b_W, and v* = Q t, which holds M_W v* = Rᵀ t = b_W
            // to the accuracy of Q rather than of the Gram matrix.
            self.bw.clear();
            self.bw.extend(self.w.iter().map(|&i| self.b[i]));
            if !self.f.tr_solve(&self.bw, &mut self.t) || !self.f.solve(&self.t, &mut self.star) {
                return Ldp::Stalled;
            }
            self.star.iter_mut().for_each(|l| *l = -*l);
            let star = &self.star;
            let scale = max_abs(star).max(1.0);
            if star.iter().all(|l| *l >= -DUAL_TOL * scale) {
                self.lambda.clear();
                self.lambda.extend(star.iter().map(|l| l.max(0.0)));
                let v = self.f.q_times(&self.t);
                match self.most_violated(&v) {
                    None => return self.optimal(v),
                    Some(j) => self.push(j),
                }
            } else {
                // Move towards λ* until the first entry that turns
                // negative reaches zero; that row leaves.
                let mut step = 1.0;
                let mut leave = None;
                for (k, (&l, &s)) in self.lambda.iter().zip(star.iter()).enumerate() {
                    if s < 0.0 && l - s > 0.0 {
                        let t = l / (l - s);
                        if t < step {
                            step = t;
                            leave = Some(k);
                        }
                    }
                }
                let leave = leave.unwrap_or_else(|| {
                    // λ already at zero where λ* is negative: drop the most
                    // negative entry.
                    (0..star.len())
                        .min_by(|&a, &b| star[a].total_cmp(&star[b]))
                        .unwrap_or(0)
                });
                for (l, s) in self.lambda.iter_mut().zip(star.iter()) {
                    *l += step * (s - *l);
                }
                self.remove(leave);
            }
        }
        Ldp::Stalled
    }

    /// The row j (last in W) depends on the others: M_j = Σ α_i M_i. Grow
    /// λ_j by t and lower λ_i by t α_i (v unchanged) until a λ_i with
    /// α_i > 0 reaches zero; that row leaves. None when no α_i is positive
    /// (the growth is unbounded: infeasible). `alpha` is the row's
    /// expansion ([`Solver::last_expansion`]).
    fn exchange_dependent(&mut self, alpha: &[f64]) -> Option<()> {
        let mut best: Option<(f64, usize)> = None;
        for (k, a) in alpha.iter().enumerate() {
            if *a > DEPENDENCY_COEF {
                let t = self.lambda[k].max(0.0) / a;
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, k));
                }
            }
        }
        let (t, leave) = best?;
        let last = self.lambda.len() - 1;
        for (k, a) in alpha.iter().enumerate() {
            self.lambda[k] = (self.lambda[k] - t * a).max(0.0);
        }
        self.lambda[last] += t;
        self.remove(leave);
        Some(())
    }

    /// α with M_j ≈ Σ α_i M_i for the last row j of W over the others
    /// (least squares by a QR factor of their rows, so that an
    /// ill-conditioned set keeps its accuracy). None when W is empty or the
    /// solve is not finite.
    fn last_expansion(&mut self) -> Option<Vec<f64>> {
        let (&j, others) = self.w.split_last()?;
        if others.len() > self.rows.nz {
            return None;
        }
        let rows = self.rows;
        self.f.factor(rows, others);
        let mj = &rows.unit[j * rows.nz..(j + 1) * rows.nz];
        let mut alpha = Vec::new();
        if !self.f.solve(&self.f.qt_times(mj), &mut alpha) {
            return None;
        }
        alpha.iter().all(|a| a.is_finite()).then_some(alpha)
    }

    /// The Farkas certificate of a dependent row j with no positive
    /// coefficient: y_j = 1, y_i = −α_i ≥ 0 on the others (`alpha`, its
    /// expansion); checked ([`COMPLEMENTARITY_TOL`]) before it is
    /// returned, else stalled.
    fn infeasible(&self, alpha: Option<&[f64]>) -> Ldp {
        let n_rows = self.b.len();
        let mut y = vec![0.0; n_rows];
        let Some((&j, others)) = self.w.split_last() else {
            return Ldp::Stalled;
        };
        if let Some(alpha) = alpha {
            for (&i, a) in others.iter().zip(alpha.iter()) {
                y[i] = (-a).max(0.0);
            }
        }
        y[j] = 1.0;
        // Check on the unit rows: yᵀM̃ = 0 and yᵀb̃ < 0.
        let mut ym = vec![0.0; self.rows.nz];
        let (mut yb, mut weight, mut b_weight) = (0.0, 0.0, 0.0);
        for (i, yi) in y.iter().enumerate() {
            if *yi > 0.0 {
                for (m, a) in ym.iter_mut().zip(self.row(i)) {
                    *m += a * yi;
                }
                yb += yi * self.b[i];
                weight += yi;
                b_weight += yi * self.b[i].abs();
            }
        }
        let ym_norm = ym.iter().map(|v| v * v).sum::<f64>().sqrt();
        if ym_norm > COMPLEMENTARITY_TOL * weight || yb >= -CERTIFICATE_GAP * b_weight {
            return Ldp::Stalled;
        }
        // Back to the caller's row scale: ỹ_i M̃_i = (ỹ_i / |M_i|) M_i.
        for (yi, n) in y.iter_mut().zip(&self.rows.norms) {
            if *yi > 0.0 {
                *yi /= n;
            }
        }
        Ldp::Infeasible { certificate: y }
    }

    fn most_violated(&self, v: &[f64]) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for j in 0..self.b.len() {
            if self.rows.zero[j] || self.in_w[j] {
                continue;
            }
            let r = self.dot(j, v) - self.b[j];
            if r > PRIMAL_TOL * self.b[j].abs().max(1.0) && best.is_none_or(|(br, _)| r > br) {
                best = Some((r, j));
            }
        }
        best.map(|(_, j)| j)
    }

    fn optimal(self, v: Vec<f64>) -> Ldp {
        let tight = self.w.iter().all(|&i| {
            (self.dot(i, &v) - self.b[i]).abs() <= COMPLEMENTARITY_TOL * self.b[i].abs().max(1.0)
        });
        if !tight {
            return Ldp::Stalled;
        }
        let mut pairs: Vec<(usize, f64)> = self
            .w
            .iter()
            .zip(&self.lambda)
            .map(|(&i, &l)| (i, l / self.rows.norms[i]))
            .collect();
        pairs.sort_by_key(|p| p.0);
        Ldp::Optimal {
            v,
            active: pairs.iter().map(|p| p.0).collect(),
            lambda: pairs.iter().map(|p| p.1).collect(),
        }
    }
}

/// A strictly convex QP `min ½ xᵀHx + qᵀx s.t. A x ≤ b` solved through its
/// least-distance form (H = LLᵀ, v = Lᵀx + L⁻¹q): the minimiser, or None
/// when infeasible, stalled, or H is not positive definite.
pub fn solve_qp(h: &DMatrix<f64>, q: &[f64], a: &DMatrix<f64>, b: &[f64]) -> Option<QpActiveSet> {
    let chol = Cholesky::new(h.clone())?;
    let l = chol.l();
    let l_inv = l.try_inverse()?;
    let m = a * l_inv.transpose();
    let qv = DVector::from_column_slice(q);
    let linv_q = &l_inv * &qv;
    // A x = M v − M L⁻¹q, so A x ≤ b ⇔ M v ≤ b + M L⁻¹q.
    let shift = &m * &linv_q;
    let bv: Vec<f64> = b.iter().zip(shift.iter()).map(|(b, s)| b + s).collect();
    let rows = LeastDistanceRows::new(m);
    match rows.solve(&bv, &[]) {
        Ldp::Optimal { v, active, lambda } => {
            let v = DVector::from_vec(v);
            let x = l_inv.transpose() * (v - linv_q);
            Some(QpActiveSet::Optimal {
                x: x.iter().cloned().collect(),
                active,
                lambda,
            })
        }
        Ldp::Infeasible { .. } => Some(QpActiveSet::Infeasible),
        Ldp::Stalled => None,
    }
}

/// The outcome of [`solve_qp`].
#[derive(Debug, Clone, PartialEq)]
pub enum QpActiveSet {
    /// The minimiser, the optimal active set and its multipliers.
    Optimal {
        /// x*.
        x: Vec<f64>,
        /// Active rows, sorted.
        active: Vec<usize>,
        /// Their multipliers.
        lambda: Vec<f64>,
    },
    /// No x satisfies the constraints.
    Infeasible,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::{clarabel::ClarabelBackend, QpBackend, QpStatus};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Hand case: min ½|v|² s.t. v₁ ≥ 1 (−v₁ ≤ −1), v₁ + v₂ ≥ 3: the
    /// projection of 0 on v₁ + v₂ = 3 is (1.5, 1.5), which meets v₁ ≥ 1, so
    /// only the second row is active, with v = −M₁ᵀλ, λ = 1.5.
    #[test]
    fn projection_onto_two_halfplanes() {
        let m = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, -1.0, -1.0]);
        let rows = LeastDistanceRows::new(m);
        match rows.solve(&[-1.0, -3.0], &[]) {
            Ldp::Optimal { v, active, lambda } => {
                assert!((v[0] - 1.5).abs() < 1e-14 && (v[1] - 1.5).abs() < 1e-14);
                assert_eq!(active, vec![1]);
                // v = −M₁ᵀλ: (1.5, 1.5) = λ (1, 1).
                assert!((lambda[0] - 1.5).abs() < 1e-14);
            }
            other => panic!("{other:?}"),
        }
        // v₁ ≤ −1 and v₁ ≥ 1: infeasible, with a certificate.
        let m = DMatrix::from_row_slice(2, 1, &[1.0, -1.0]);
        match LeastDistanceRows::new(m).solve(&[-1.0, -1.0], &[]) {
            Ldp::Infeasible { certificate: y } => {
                assert!(y.iter().all(|v| *v >= 0.0));
                // yᵀM = y₀ − y₁ = 0 and yᵀb = −y₀ − y₁ < 0.
                assert!((y[0] - y[1]).abs() < 1e-14);
                assert!(-y[0] - y[1] < 0.0);
            }
            other => panic!("{other:?}"),
        }
    }

    /// Random strictly convex QPs with bounds of 1e7 appended (never
    /// active) and duplicated rows (degenerate): the active-set answer
    /// agrees with Clarabel's where Clarabel solves, and is infeasible
    /// exactly where Clarabel says so.
    #[test]
    fn agrees_with_clarabel_on_random_qps() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut clarabel = ClarabelBackend::default();
        let mut compared = 0;
        for trial in 0..300 {
            let n = rng.random_range(1..=8usize);
            let m = rng.random_range(1..=30usize);
            let q = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let h = &q * q.transpose() + DMatrix::identity(n, n) * 0.1;
            let lin: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
            let mut a = DMatrix::from_fn(m + 2 * n + 1, n, |_, _| rng.random_range(-1.0..1.0));
            let mut b: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..1.0)).collect();
            // Duplicate row 0 (degenerate), then ±1e7 bounds.
            let r0 = a.row(0).clone_owned();
            a.row_mut(m).copy_from(&r0);
            b.push(b[0]);
            for i in 0..n {
                for (k, s) in [1.0, -1.0].iter().enumerate() {
                    let row = m + 1 + 2 * i + k;
                    a.row_mut(row).fill(0.0);
                    a[(row, i)] = *s;
                    b.push(1e7);
                }
            }
            let ours = solve_qp(&h, &lin, &a, &b).expect("no stall");
            let theirs = clarabel.solve(Some(&h), &lin, &a, &b);
            let Ok(theirs) = theirs else { continue };
            match (&ours, theirs.status) {
                (QpActiveSet::Optimal { x, .. }, QpStatus::Optimal) => {
                    compared += 1;
                    for (u, v) in x.iter().zip(&theirs.x) {
                        assert!((u - v).abs() < 1e-5 * (1.0 + v.abs()), "trial {trial}");
                    }
                    let ax = &a * DVector::from_column_slice(x);
                    assert!((0..b.len()).all(|i| ax[i] <= b[i] + 1e-9 * b[i].abs().max(1.0)));
                }
                (QpActiveSet::Infeasible, QpStatus::Infeasible) => {}
                (o, t) => panic!("trial {trial}: ours {o:?}, clarabel {t:?}"),
            }
        }
        assert!(compared > 100, "only {compared} compared");
    }
}
