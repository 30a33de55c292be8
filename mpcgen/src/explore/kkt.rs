//! The mpQP in least-distance form and the critical region of an active set.
//!
//! With H = L Lᵀ and v = Lᵀz + L⁻¹(Fθ + c), the mpQP becomes
//!
//! ```text
//! minimise ½|v|²   subject to   M v ≤ d + D θ,
//! M = G L⁻ᵀ,  d = w + M L⁻¹ c,  D = S + M L⁻¹ F,
//! ```
//!
//! (rows scaled to |M_i| = 1). For an active set A whose rows of M are
//! linearly independent (LICQ), the KKT conditions give
//! λ_A(θ) = −(M_A M_Aᵀ)⁻¹(d_A + D_A θ) and v(θ) = −M_Aᵀ λ_A(θ); the critical
//! region is {λ_A(θ) ≥ 0, M_j v(θ) ≤ d_j + D_j θ for j ∉ A} and the law is
//! z(θ) = L⁻ᵀ v(θ) − H⁻¹(Fθ + c).

use nalgebra::{Cholesky, DMatrix, DVector};

use crate::error::SolveError;
use crate::geometry::Label;
use crate::mpqp::Mpqp;
use crate::partition::AffineLaw;

/// LICQ holds for an active set when every pivot² of the Cholesky factor of
/// the Gram matrix M_A M_Aᵀ (unit diagonal) is at least this. Dependent rows
/// give pivots at round-off level (~1e-16); 1e-10 rejects near-dependence
/// whose multipliers would carry an error amplification above 1e5.
pub const LICQ_PIVOT: f64 = 1e-10;

/// A dependency M_j = Σ α_i M_i is exact when its residual is below this
/// (unit rows; LICQ failure leaves round-off ~1e-14), and a coefficient
/// α_i above it takes part in the ratio test.
pub const DEPENDENCY_TOL: f64 = 1e-9;

/// Ratios within this (relative) of the minimum tie in the ratio test: the
/// multipliers at a facet point carry the facet computation's round-off.
pub const RATIO_TIE_TOL: f64 = 1e-7;

/// A region row `(M_j V − D_j)θ ≤ d_j − M_j v₀` whose normal is below this
/// times `|M_j V| + |D_j|` is round-off of two nearly equal parts (the
/// constraint holds with equality on the whole region): double precision
/// leaves ~1e-16 of the parts, and this keeps three orders of margin
/// while any genuine facet, even of a region as thin as the solver keeps,
/// is far larger relative to its parts.
pub const CANCELLATION_REL: f64 = 1e-13;

/// A constraint row of G shorter than this (relative to the largest row)
/// has no decision variable in it and becomes a parameter-only row.
pub const ZERO_ROW_REL: f64 = 1e-12;

/// The Cholesky factor of the Gram matrix of unit rows `rows` when they are
/// linearly independent (LICQ): no more rows than columns, and every
/// pivot² at least [`LICQ_PIVOT`].
pub fn licq_factor(rows: &DMatrix<f64>) -> Option<Cholesky<f64, nalgebra::Dyn>> {
    if rows.nrows() > rows.ncols() {
        return None;
    }
    let chol = Cholesky::new(rows * rows.transpose())?;
    let l = chol.l_dirty();
    (0..rows.nrows())
        .all(|i| l[(i, i)] * l[(i, i)] >= LICQ_PIVOT)
        .then_some(chol)
}

/// The mpQP in least-distance form.
#[derive(Debug, Clone)]
pub struct LeastDistance {
    /// M (m×n_z), unit rows (zero rows kept as zero).
    pub m: DMatrix<f64>,
    /// d (m).
    pub d: DVector<f64>,
    /// D (m×n_θ).
    pub dm: DMatrix<f64>,
    /// Whether row j has no decision variable (a parameter-only constraint).
    pub param_only: Vec<bool>,
    /// First n_out rows of L⁻ᵀ.
    t_out: DMatrix<f64>,
    /// First n_out rows of H⁻¹F.
    hinv_f_out: DMatrix<f64>,
    /// First n_out entries of H⁻¹c.
    hinv_c_out: DVector<f64>,
}

/// The raw rows and the law of one LICQ active set.
pub struct RegionData {
    /// Rows `a·θ ≤ b` with labels, not yet normalised.
    pub rows: Vec<(Vec<f64>, f64, Label)>,
    /// The law of the outputs.
    pub law: AffineLaw,
}

impl LeastDistance {
    /// Transforms an mpQP.
    pub fn new(p: &Mpqp) -> Result<Self, SolveError> {
        let nz = p.n_z();
        let chol = Cholesky::new(p.h.clone())
            .ok_or_else(|| SolveError::Numerical("H is not positive definite".into()))?;
        let l = chol.l();
        let l_inv = l
            .clone()
            .try_inverse()
            .ok_or_else(|| SolveError::Numerical("Cholesky factor of H is singular".into()))?;
        let m_raw = &p.g * l_inv.transpose();
        let linv_f = &l_inv * &p.f;
        let linv_c = &l_inv * &p.c;
        let scale = (0..m_raw.nrows())
            .map(|i| m_raw.row(i).norm())
            .fold(0.0, f64::max)
            .max(1.0);
        let mut m = m_raw.clone();
        let mut d = &p.w + &m_raw * &linv_c;
        let mut dm = &p.s + &m_raw * &linv_f;
        let mut param_only = vec![false; m.nrows()];
        for i in 0..m.nrows() {
            let norm = m_raw.row(i).norm();
            if norm <= ZERO_ROW_REL * scale {
                param_only[i] = true;
                m.row_mut(i).fill(0.0);
            } else {
                m.row_mut(i).scale_mut(1.0 / norm);
                d[i] /= norm;
                dm.row_mut(i).scale_mut(1.0 / norm);
            }
        }
        let n_out = p.n_out;
        let lt_inv = l_inv.transpose();
        let hinv = &lt_inv * &l_inv;
        debug_assert_eq!(lt_inv.ncols(), nz);
        Ok(LeastDistance {
            m,
            d,
            dm,
            param_only,
            t_out: lt_inv.rows(0, n_out).into_owned(),
            hinv_f_out: (&hinv * &p.f).rows(0, n_out).into_owned(),
            hinv_c_out: (&hinv * &p.c).rows(0, n_out).into_owned(),
        })
    }

    /// The right-hand side `d + Dθ` of the rows at θ.
    pub fn rhs(&self, theta: &[f64]) -> Vec<f64> {
        (0..self.m.nrows())
            .map(|i| {
                self.d[i]
                    + (0..theta.len())
                        .map(|j| self.dm[(i, j)] * theta[j])
                        .sum::<f64>()
            })
            .collect()
    }

    /// Number of constraints.
    pub fn n_constraints(&self) -> usize {
        self.m.nrows()
    }

    /// Whether the rows of M in `set` are linearly independent.
    pub fn licq(&self, set: &[usize]) -> bool {
        self.gram_factor(set).is_some()
    }

    fn gram_factor(&self, set: &[usize]) -> Option<Cholesky<f64, nalgebra::Dyn>> {
        if set.iter().any(|&j| self.param_only[j]) {
            return None;
        }
        licq_factor(&self.m.select_rows(set))
    }

    /// The exchange when constraint `j` becomes active on a facet of the
    /// region of `set` but `set ∪ {j}` violates LICQ: with the dependency
    /// M_j = Σ α_i M_i (i ∈ set), adding j with multiplier t keeps v fixed
    /// when λ_set becomes λ(θ) − t α, so dual feasibility allows t up to
    /// min over α_i > 0 of λ_i(θ)/α_i, and the constraints attaining that
    /// minimum are the ones that leave (the dual simplex ratio test). At the
    /// facet point θ this returns the leaving constraints (ties included),
    /// an empty list when no α_i is positive (t is unbounded: a dual ray, so
    /// the parameters beyond the facet are infeasible), or None when M_j is
    /// not in the span of the set's rows (then the dependency is not exact
    /// and the caller falls back to trying every exchange).
    pub fn leaving(&self, set: &[usize], j: usize, theta: &[f64]) -> Option<Vec<usize>> {
        let chol = self.gram_factor(set)?;
        let ma = self.m.select_rows(set);
        let mj = self.m.row(j).transpose();
        let alpha = chol.solve(&(&ma * &mj));
        let residual = (ma.transpose() * &alpha - &mj).norm();
        if residual > DEPENDENCY_TOL {
            return None;
        }
        let th = DVector::from_column_slice(theta);
        let da = self.dm.select_rows(set);
        let dv = DVector::from_iterator(set.len(), set.iter().map(|&i| self.d[i]));
        let lambda = -chol.solve(&(dv + da * th));
        let ratios: Vec<(usize, f64)> = (0..set.len())
            .filter(|&i| alpha[i] > DEPENDENCY_TOL)
            .map(|i| (set[i], lambda[i].max(0.0) / alpha[i]))
            .collect();
        let Some(min) = ratios.iter().map(|r| r.1).reduce(f64::min) else {
            return Some(Vec::new());
        };
        Some(
            ratios
                .into_iter()
                .filter(|r| r.1 <= min + RATIO_TIE_TOL * (1.0 + min))
                .map(|r| r.0)
                .collect(),
        )
    }

    /// The region rows and law of `set`, or None when LICQ fails.
    pub fn region(&self, set: &[usize]) -> Option<RegionData> {
        let nt = self.dm.ncols();
        let nz = self.m.ncols();
        let (v_lin, v_off, mut rows) = if set.is_empty() {
            (DMatrix::zeros(nz, nt), DVector::zeros(nz), Vec::new())
        } else {
            // M_Aᵀ = QR, so K = M_A M_Aᵀ = RᵀR, K⁻¹X = R⁻¹R⁻ᵀX and
            // M_AᵀK⁻¹X = QR⁻ᵀX: v(θ) comes through R once, with the
            // conditioning of M_A rather than of K (its square), and K is
            // never formed. LICQ: R's diagonal is the Cholesky factor's.
            self.gram_factor(set)?;
            let qr = self.m.select_rows(set).transpose().qr();
            let (q, r) = (qr.q(), qr.r());
            let rt = r.transpose();
            let da = self.dm.select_rows(set);
            let dv = DVector::from_iterator(set.len(), set.iter().map(|&j| self.d[j]));
            let y_dm = rt.solve_lower_triangular(&da)?;
            let y_d = rt.solve_lower_triangular(&dv)?;
            let kinv_dm = r.solve_upper_triangular(&y_dm)?;
            let kinv_d = r.solve_upper_triangular(&y_d)?;
            let mut rows = Vec::with_capacity(self.m.nrows());
            for (i, &j) in set.iter().enumerate() {
                // λ_i ≥ 0  ⇔  (K⁻¹D_A)_i θ ≤ −(K⁻¹d_A)_i
                rows.push((
                    kinv_dm.row(i).iter().cloned().collect(),
                    -kinv_d[i],
                    Label::Dual(j),
                ));
            }
            (&q * y_dm, &q * y_d, rows)
        };
        let in_set = |j: usize| set.binary_search(&j).is_ok();
        for j in 0..self.m.nrows() {
            if in_set(j) {
                continue;
            }
            if self.param_only[j] {
                // 0 ≤ d_j + D_j θ
                rows.push((
                    self.dm.row(j).iter().map(|x| -x).collect(),
                    self.d[j],
                    Label::Param(j),
                ));
                continue;
            }
            // M_j v(θ) ≤ d_j + D_j θ  ⇔  (M_j V − D_j) θ ≤ d_j − M_j v₀
            let mj = self.m.row(j);
            let mv: Vec<f64> = (0..nt)
                .map(|k| mj.dot(&v_lin.column(k).transpose()))
                .collect();
            let mut a: Vec<f64> = (0..nt).map(|k| mv[k] - self.dm[(j, k)]).collect();
            let mv0 = mj.dot(&v_off.transpose());
            let mut b = self.d[j] - mv0;
            // Both parts large and nearly equal: what is left is round-off
            // (the constraint is tight on the whole region, a weakly active
            // one), not a hyperplane: a constant row, zero where the
            // offset is round-off too.
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let size = norm(&mv) + self.dm.row(j).norm();
            if norm(&a) <= CANCELLATION_REL * size {
                a.iter_mut().for_each(|x| *x = 0.0);
                if b.abs() <= CANCELLATION_REL * (self.d[j].abs() + mv0.abs()) {
                    b = 0.0;
                }
            }
            rows.push((a, b, Label::Primal(j)));
        }
        let f = &self.t_out * &v_lin - &self.hinv_f_out;
        let g = &self.t_out * &v_off - &self.hinv_c_out;
        let law = AffineLaw {
            f: f.transpose().iter().cloned().collect(),
            g: g.iter().cloned().collect(),
        };
        Some(RegionData { rows, law })
    }
}
