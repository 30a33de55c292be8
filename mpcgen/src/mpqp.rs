//! The multiparametric QP and the condensing of an MPC problem into it.
//!
//! ```text
//! minimise ½ zᵀ H z + (F θ + c)ᵀ z   subject to   G z ≤ w + S θ
//! ```
//!
//! Condensing (z = (u_0, …, u_{N-1}), θ = x_0): with x_k = A^k x_0 +
//! Σ_{j<k} A^{k-1-j} B u_j, stacked as X = Φ x_0 + Γ z over k = 1 … N,
//! the cost Σ_{k<N} (x_kᵀQx_k + u_kᵀRu_k) + x_NᵀPx_N equals
//! zᵀ(ΓᵀQ̄Γ + R̄)z + 2 x_0ᵀΦᵀQ̄Γ z + const (Q̄ = diag(Q, …, Q, P), R̄ =
//! diag(R, …)), so H = 2(ΓᵀQ̄Γ + R̄), F = 2ΓᵀQ̄Φ, c = 0. Input bounds give
//! ±I rows of G; a state bound x_k,i ≤ x̄_i gives Γ_{k,i} z ≤ x̄_i − Φ_{k,i} x_0.

use nalgebra::{DMatrix, DVector};

use crate::model::DiscreteModel;
use crate::spec::MpcSpec;

/// A multiparametric QP over the region box.
#[derive(Debug, Clone, PartialEq)]
pub struct Mpqp {
    /// H (n_z×n_z), symmetric positive definite.
    pub h: DMatrix<f64>,
    /// F (n_z×n_θ).
    pub f: DMatrix<f64>,
    /// c (n_z).
    pub c: DVector<f64>,
    /// G (m×n_z).
    pub g: DMatrix<f64>,
    /// w (m).
    pub w: DVector<f64>,
    /// S (m×n_θ).
    pub s: DMatrix<f64>,
    /// How many leading entries of z the law returns.
    pub n_out: usize,
    /// Region box lower corner.
    pub theta_min: Vec<f64>,
    /// Region box upper corner.
    pub theta_max: Vec<f64>,
}

impl Mpqp {
    /// Decision variables.
    pub fn n_z(&self) -> usize {
        self.h.nrows()
    }
    /// Parameters.
    pub fn n_theta(&self) -> usize {
        self.f.ncols()
    }
    /// Constraints.
    pub fn n_constraints(&self) -> usize {
        self.g.nrows()
    }

    /// The QP at one parameter: the linear term `Fθ + c` and the right-hand
    /// side `w + Sθ` of `min ½ zᵀHz + (Fθ + c)ᵀz s.t. Gz ≤ w + Sθ`.
    pub fn qp_at(&self, theta: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let th = DVector::from_column_slice(theta);
        let lin = (&self.f * &th + &self.c).iter().cloned().collect();
        let thr = th.transpose();
        let rhs = (0..self.n_constraints())
            .map(|i| self.w[i] + self.s.row(i).dot(&thr))
            .collect();
        (lin, rhs)
    }
}

/// Prediction matrices: X = Φ x_0 + Γ z, X = (x_1, …, x_N).
pub fn prediction(model: &DiscreteModel, horizon: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let (a, b) = (&model.a, &model.b);
    let (n, m) = (a.nrows(), b.ncols());
    let mut phi = DMatrix::zeros(n * horizon, n);
    let mut gamma = DMatrix::zeros(n * horizon, m * horizon);
    let mut ak = DMatrix::identity(n, n); // A^k
    let mut powers = Vec::with_capacity(horizon); // A^0 … A^{N-1}
    for k in 0..horizon {
        powers.push(ak.clone());
        ak = a * &ak;
        phi.view_mut((k * n, 0), (n, n)).copy_from(&ak);
    }
    for k in 0..horizon {
        for j in 0..=k {
            // x_{k+1} depends on u_j through A^{k-j} B.
            let blk = &powers[k - j] * b;
            gamma.view_mut((k * n, j * m), (n, m)).copy_from(&blk);
        }
    }
    (phi, gamma)
}

/// Condenses the MPC problem of a spec over the region box into an
/// [`Mpqp`]: its horizon, weights Q and R and bounds from `d`, with `model`
/// the discretisation of `d.model` and `p` the terminal weight that
/// `d.terminal` names.
pub fn condense(
    d: &MpcSpec,
    model: &DiscreteModel,
    p: &DMatrix<f64>,
    theta_min: Vec<f64>,
    theta_max: Vec<f64>,
) -> Mpqp {
    let n = model.a.nrows();
    let m = model.b.ncols();
    let nn = d.horizon;
    let (phi, gamma) = prediction(model, nn);
    let mut qbar = DMatrix::zeros(n * nn, n * nn);
    for k in 0..nn {
        let w = if k + 1 == nn { p } else { &d.q };
        qbar.view_mut((k * n, k * n), (n, n)).copy_from(w);
    }
    let mut rbar = DMatrix::zeros(m * nn, m * nn);
    for k in 0..nn {
        rbar.view_mut((k * m, k * m), (m, m)).copy_from(&d.r);
    }
    let gt_q = gamma.transpose() * &qbar;
    let h = (&gt_q * &gamma + &rbar) * 2.0;
    let h = (&h + h.transpose()) * 0.5;
    let f = &gt_q * &phi * 2.0;

    let mut g_rows: Vec<Vec<f64>> = Vec::new();
    let mut w_rows: Vec<f64> = Vec::new();
    let mut s_rows: Vec<Vec<f64>> = Vec::new();
    for k in 0..nn {
        for i in 0..m {
            let col = k * m + i;
            for (bound, sign) in [(d.u_max[i], 1.0), (d.u_min[i], -1.0)] {
                if let Some(v) = bound {
                    let mut row = vec![0.0; m * nn];
                    row[col] = sign;
                    g_rows.push(row);
                    w_rows.push(sign * v);
                    s_rows.push(vec![0.0; n]);
                }
            }
        }
    }
    for k in 0..nn {
        for i in 0..n {
            let r = k * n + i;
            for (bound, sign) in [(d.x_max[i], 1.0), (d.x_min[i], -1.0)] {
                if let Some(v) = bound {
                    g_rows.push(gamma.row(r).iter().map(|x| sign * x).collect());
                    w_rows.push(sign * v);
                    s_rows.push(phi.row(r).iter().map(|x| -sign * x).collect());
                }
            }
        }
    }
    let rows = g_rows.len();
    let g = DMatrix::from_row_iterator(rows, m * nn, g_rows.into_iter().flatten());
    let s = DMatrix::from_row_iterator(rows, n, s_rows.into_iter().flatten());
    Mpqp {
        h,
        f,
        c: DVector::zeros(m * nn),
        g,
        w: DVector::from_vec(w_rows),
        s,
        n_out: m,
        theta_min,
        theta_max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_horizon_two_matches_hand_condensing() {
        // x⁺ = a x + b u, N = 2, Q = q, R = r, P = p:
        // x1 = a x0 + b u0, x2 = a² x0 + a b u0 + b u1.
        // cost/2-scaled: H = 2[[r + q b² + p a² b², p a b²], [p a b², r + p b²]],
        // F = 2[[q a b + p a³ b], [p a² b]].
        let (a, b, q, r, p) = (1.2, 0.5, 2.0, 0.3, 5.0);
        let model = DiscreteModel {
            a: DMatrix::from_element(1, 1, a),
            b: DMatrix::from_element(1, 1, b),
        };
        let (qm, rm, pm) = (
            DMatrix::from_element(1, 1, q),
            DMatrix::from_element(1, 1, r),
            DMatrix::from_element(1, 1, p),
        );
        let spec = MpcSpec {
            model: crate::spec::ModelSpec::Discrete {
                a: model.a.clone(),
                b: model.b.clone(),
            },
            horizon: 2,
            q: qm,
            r: rm,
            terminal: crate::spec::Terminal::Matrix(pm.clone()),
            u_min: vec![Some(-2.0)],
            u_max: vec![Some(1.0)],
            x_min: vec![None],
            x_max: vec![Some(4.0)],
        };
        let mp = condense(&spec, &model, &pm, vec![-1.0], vec![1.0]);
        let h = DMatrix::from_row_slice(
            2,
            2,
            &[
                2.0 * (r + q * b * b + p * a * a * b * b),
                2.0 * p * a * b * b,
                2.0 * p * a * b * b,
                2.0 * (r + p * b * b),
            ],
        );
        let f = DMatrix::from_row_slice(
            2,
            1,
            &[2.0 * (q * a * b + p * a * a * a * b), 2.0 * p * a * a * b],
        );
        assert!((&mp.h - h).amax() < 1e-12);
        assert!((&mp.f - f).amax() < 1e-12);
        // Rows: u0 ≤ 1, -u0 ≤ 2, u1 ≤ 1, -u1 ≤ 2, x1 ≤ 4, x2 ≤ 4.
        assert_eq!(mp.g.nrows(), 6);
        assert_eq!(
            mp.g.row(4).iter().cloned().collect::<Vec<_>>(),
            vec![b, 0.0]
        );
        assert!((mp.s[(4, 0)] + a).abs() < 1e-15);
        assert_eq!(
            mp.g.row(5).iter().cloned().collect::<Vec<_>>(),
            vec![a * b, b]
        );
        assert!((mp.s[(5, 0)] + a * a).abs() < 1e-15);
        assert_eq!(mp.w.as_slice(), &[1.0, 2.0, 1.0, 2.0, 4.0, 4.0]);
    }
}
