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

use crate::geometry::Bounds;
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
    /// The region box of θ.
    pub region: Bounds,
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

/// A polyhedron `{ x : h x ≤ b }` of states, the terminal constraint on
/// x_N.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalConstraint {
    /// Rows (r×n).
    pub h: DMatrix<f64>,
    /// Right-hand sides (r).
    pub b: DVector<f64>,
}

/// The rows of G, w and S, built one constraint at a time.
struct Rows {
    g: Vec<Vec<f64>>,
    w: Vec<f64>,
    s: Vec<Vec<f64>>,
}

impl Rows {
    /// Keeps the quantity `g·z + s·θ` within `[lo, hi]`: for each bounded
    /// side (upper first) the row `sign·g z ≤ sign·bound − sign·s θ`.
    fn bounded(&mut self, g: &[f64], s: &[f64], lo: Option<f64>, hi: Option<f64>) {
        for (bound, sign) in [(hi, 1.0), (lo, -1.0)] {
            if let Some(v) = bound {
                self.g.push(g.iter().map(|x| sign * x).collect());
                self.w.push(sign * v);
                self.s.push(s.iter().map(|x| -sign * x).collect());
            }
        }
    }

    /// Keeps the decision variable `col` within `[lo, hi]`: `±z_col ≤ ±bound`.
    fn variable(&mut self, col: usize, nz: usize, nt: usize, lo: Option<f64>, hi: Option<f64>) {
        for (bound, sign) in [(hi, 1.0), (lo, -1.0)] {
            if let Some(v) = bound {
                let mut row = vec![0.0; nz];
                row[col] = sign;
                self.g.push(row);
                self.w.push(sign * v);
                self.s.push(vec![0.0; nt]);
            }
        }
    }
}

/// Condenses the MPC problem of a spec over the region box `region` into
/// an [`Mpqp`]: its horizon, weights and constraints from `d`, with `model`
/// the discretisation of `d.model`, `p` the terminal weight that
/// `d.terminal` names and `terminal` the terminal constraint that
/// `d.terminal_set` names.
///
/// Decision variables z = (v_0 … v_{N_c−1}, ε): the free inputs, and the
/// slack when constraints are soft. Parameters θ = (x_0, u_{−1}, r)
/// ([`crate::spec::Parameters`]). With U = T v the held inputs (u_k =
/// v_{min(k, N_c−1)}), X = Φ x_0 + Γ T v, the tracking errors e_k = C x_k
/// − r (k = 1 … N; e_N = x_N under the `"lqr"` terminal weight) and Δu_k =
/// u_k − u_{k−1}, the cost Σ eᵀQ̄e + UᵀR̄U + ΔUᵀR̄_ΔΔU + ρ₁ε + ρ₂ε² is a
/// quadratic in (z, θ) whose z-parts are H/2 and Fθ + c.
pub fn condense(
    d: &MpcSpec,
    model: &DiscreteModel,
    p: &DMatrix<f64>,
    terminal: Option<&TerminalConstraint>,
    region: Bounds,
) -> Mpqp {
    let n = model.a.nrows();
    let m = model.b.ncols();
    let (nn, nc) = (d.horizon, d.control_horizon);
    let layout = d.parameters();
    let nt = layout.len();
    let nv = nc * m;
    let slack = d.soft.as_ref();
    let nz = nv + usize::from(slack.is_some());
    let (phi, gamma) = prediction(model, nn);
    // Γ T: the inputs held after N_c add their columns to the last free one.
    let gamma_v = if nc == nn {
        gamma
    } else {
        let mut gv = DMatrix::zeros(n * nn, nv);
        for k in 0..nn {
            let j = k.min(nc - 1);
            let mut col = gv.columns_mut(j * m, m);
            col += gamma.columns(k * m, m);
        }
        gv
    };
    // Φ E_x: the states' part of θ.
    let phi_t = widen(&phi, nt);

    // Tracking errors e_k = C_k x_k − r_k for k = 1 … N, stacked.
    let c = d.output.as_ref().map(|o| &o.c);
    let on_x_at_end = d.terminal == crate::spec::Terminal::Lqr;
    let (e_v, e_t, qbar) = match c {
        None => {
            let mut qbar = DMatrix::zeros(n * nn, n * nn);
            for k in 0..nn {
                let w = if k + 1 == nn { p } else { &d.q };
                qbar.view_mut((k * n, k * n), (n, n)).copy_from(w);
            }
            (gamma_v.clone(), phi_t.clone(), qbar)
        }
        Some(c) => {
            let py = c.nrows();
            let end = if on_x_at_end { n } else { py };
            let rows = py * (nn - 1) + end;
            let (mut e_v, mut e_t) = (DMatrix::zeros(rows, nv), DMatrix::zeros(rows, nt));
            let mut qbar = DMatrix::zeros(rows, rows);
            let reference = layout.reference_range();
            for k in 0..nn {
                let last = k + 1 == nn;
                let (at, len) = (k * py, if last { end } else { py });
                let xv = gamma_v.rows(k * n, n);
                let xt = phi_t.rows(k * n, n);
                if last && on_x_at_end {
                    e_v.rows_mut(at, len).copy_from(&xv);
                    e_t.rows_mut(at, len).copy_from(&xt);
                } else {
                    e_v.rows_mut(at, len).copy_from(&(c * xv));
                    let mut et = c * xt;
                    for (i, j) in reference.clone().enumerate() {
                        et[(i, j)] -= 1.0;
                    }
                    e_t.rows_mut(at, len).copy_from(&et);
                }
                let w = if last { p } else { &d.q };
                qbar.view_mut((at, at), (len, len)).copy_from(w);
            }
            (e_v, e_t, qbar)
        }
    };
    let mut rbar = DMatrix::zeros(nv, nv);
    for k in 0..nn {
        // u_k = v_j: R lands on v_j's block once per step it is applied.
        let j = k.min(nc - 1);
        let mut blk = rbar.view_mut((j * m, j * m), (m, m));
        blk += &d.r;
    }
    let gt_q = e_v.transpose() * &qbar;
    let mut hv = &gt_q * &e_v + &rbar;
    let mut fv = &gt_q * &e_t;
    if let Some(rd) = &d.r_delta {
        // Δu_0 = v_0 − u_{−1}, Δu_k = v_k − v_{k−1} (k < N_c), 0 after.
        let (mut dv, mut dt) = (DMatrix::zeros(nv, nv), DMatrix::zeros(nv, nt));
        let prev = layout.previous_input_range();
        for k in 0..nc {
            for i in 0..m {
                dv[(k * m + i, k * m + i)] = 1.0;
                if k == 0 {
                    dt[(i, prev.start + i)] = -1.0;
                } else {
                    dv[(k * m + i, (k - 1) * m + i)] = -1.0;
                }
            }
        }
        let mut rdbar = DMatrix::zeros(nv, nv);
        for k in 0..nc {
            rdbar.view_mut((k * m, k * m), (m, m)).copy_from(rd);
        }
        let dt_r = dv.transpose() * &rdbar;
        hv += &dt_r * &dv;
        fv += &dt_r * &dt;
    }
    let hv = hv * 2.0;
    let hv = (&hv + hv.transpose()) * 0.5;
    let fv = fv * 2.0;
    let mut h = DMatrix::zeros(nz, nz);
    h.view_mut((0, 0), (nv, nv)).copy_from(&hv);
    let mut f = DMatrix::zeros(nz, nt);
    f.view_mut((0, 0), (nv, nt)).copy_from(&fv);
    let mut cvec = DVector::zeros(nz);
    if let Some(s) = slack {
        h[(nv, nv)] = 2.0 * s.quadratic;
        cvec[nv] = s.linear;
    }

    let mut rows = Rows {
        g: Vec::new(),
        w: Vec::new(),
        s: Vec::new(),
    };
    // Inputs at k < N_c (the held ones repeat u_{N_c−1}'s rows).
    for k in 0..nc {
        for i in 0..m {
            rows.variable(k * m + i, nz, nt, d.u_min[i], d.u_max[i]);
        }
    }
    // States at k = 1 … N: x_k = Φ_k θ + (Γ T)_k v ≤ x̄ (+ ε when soft).
    let soft_states = slack.is_some_and(|s| s.states);
    for k in 0..nn {
        for i in 0..n {
            let r = k * n + i;
            let g = padded(gamma_v.row(r).iter(), nz);
            let s: Vec<f64> = phi_t.row(r).iter().cloned().collect();
            rows.bounded_soft(&g, &s, d.x_min[i], d.x_max[i], soft_states.then_some(nv));
        }
    }
    // Rates at k < N_c: Δu_0 = v_0 − u_{−1}, Δu_k = v_k − v_{k−1}.
    let prev = layout.previous_input_range();
    for k in 0..nc {
        for i in 0..m {
            let mut g = vec![0.0; nz];
            let mut s = vec![0.0; nt];
            g[k * m + i] = 1.0;
            if k == 0 {
                // Δu_0 = v_0 − u_{−1}.
                if let Some(j) = prev.clone().nth(i) {
                    s[j] = -1.0;
                }
            } else {
                g[(k - 1) * m + i] = -1.0;
            }
            rows.bounded(&g, &s, d.du_min[i], d.du_max[i]);
        }
    }
    // Mixed rows at k = 0 … N−1: A_x x_k + A_u u_k (+ ε when soft).
    if let Some(mx) = &d.mixed {
        let soft_mixed = slack.is_some_and(|s| s.mixed).then_some(nv);
        for k in 0..nn {
            let j = k.min(nc - 1);
            for row in 0..mx.a_x.nrows() {
                let ax = mx.a_x.row(row);
                // x_0 = E_x θ; x_k = Φ_{k−1 block} θ + (Γ T)_{k−1 block} v.
                let (xv, xt): (Vec<f64>, Vec<f64>) = if k == 0 {
                    let mut xt = vec![0.0; nt];
                    for (t, v) in xt.iter_mut().zip(ax.iter()) {
                        *t = *v;
                    }
                    (vec![0.0; nv], xt)
                } else {
                    (
                        (ax * gamma_v.rows((k - 1) * n, n))
                            .iter()
                            .cloned()
                            .collect(),
                        (ax * phi_t.rows((k - 1) * n, n)).iter().cloned().collect(),
                    )
                };
                let mut gv = xv;
                for i in 0..m {
                    gv[j * m + i] += mx.a_u[(row, i)];
                }
                let g = padded(gv.iter(), nz);
                rows.bounded_soft(&g, &xt, mx.min[row], mx.max[row], soft_mixed);
            }
        }
    }
    // The terminal set: H_O x_N ≤ h_O, hard.
    if let Some(t) = terminal {
        let (xv, xt) = (gamma_v.rows((nn - 1) * n, n), phi_t.rows((nn - 1) * n, n));
        let (hv, ht) = (&t.h * xv, &t.h * xt);
        for r in 0..t.h.nrows() {
            let g = padded(hv.row(r).iter(), nz);
            let s: Vec<f64> = ht.row(r).iter().cloned().collect();
            rows.bounded(&g, &s, None, Some(t.b[r]));
        }
    }
    // ε ≥ 0.
    if slack.is_some() {
        rows.variable(nv, nz, nt, Some(0.0), None);
    }
    let count = rows.g.len();
    let g = DMatrix::from_row_iterator(count, nz, rows.g.into_iter().flatten());
    let s = DMatrix::from_row_iterator(count, nt, rows.s.into_iter().flatten());
    Mpqp {
        h,
        f,
        c: cvec,
        g,
        w: DVector::from_vec(rows.w),
        s,
        n_out: m,
        region,
    }
}

impl Rows {
    /// As [`Rows::bounded`], with `−ε` (column `slack`) on each side when
    /// the row is soft: `g z − ε ≤ b + s θ`.
    fn bounded_soft(
        &mut self,
        g: &[f64],
        s: &[f64],
        lo: Option<f64>,
        hi: Option<f64>,
        slack: Option<usize>,
    ) {
        let first = self.g.len();
        self.bounded(g, s, lo, hi);
        if let Some(col) = slack {
            for row in &mut self.g[first..] {
                row[col] = -1.0;
            }
        }
    }
}

/// The coefficients `gv` of the free inputs, padded with zeros to `nz`
/// (the slack's column).
fn padded<'a>(gv: impl Iterator<Item = &'a f64>, nz: usize) -> Vec<f64> {
    let mut g: Vec<f64> = gv.cloned().collect();
    g.resize(nz, 0.0);
    g
}

/// `m` with zero columns appended up to `cols`.
fn widen(m: &DMatrix<f64>, cols: usize) -> DMatrix<f64> {
    if m.ncols() == cols {
        return m.clone();
    }
    let mut out = DMatrix::zeros(m.nrows(), cols);
    out.view_mut((0, 0), m.shape()).copy_from(m);
    out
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
            control_horizon: 2,
            output: None,
            r_delta: None,
            du_min: vec![None],
            du_max: vec![None],
            mixed: None,
            soft: None,
            terminal_set: None,
        };
        let region = Bounds {
            lo: vec![-1.0],
            hi: vec![1.0],
        };
        let mp = condense(&spec, &model, &pm, None, region);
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

    /// The condensed mpQP of a scalar spec `x⁺ = 1.2 x + 0.5 u`, N = 2,
    /// with `extra` top-level keys, `weights` and `constraints` as given
    /// and `region` the box (JSON text).
    fn scalar(extra: &str, weights: &str, constraints: &str, region: &str) -> Mpqp {
        let json = format!(
            r#"{{"format": 1, "name": "t",
                "model": {{"discrete": {{"a": [[1.2]], "b": [[0.5]]}}}},
                "horizon": 2, {extra}
                "weights": {weights}, "constraints": {constraints},
                "region": {region}}}"#
        );
        let spec = crate::spec::parse("t.json", json.as_bytes()).expect("spec");
        let problem = crate::pipeline::problem_of(spec).expect("problem");
        problem.mpqp().expect("an mpQP").clone()
    }

    const A: f64 = 1.2;
    const B: f64 = 0.5;
    const X_BOX: &str = r#""x_min": [-1.0], "x_max": [1.0]"#;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn control_horizon_one_holds_the_input() {
        // u_0 = u_1 = v: x1 = a x0 + b v, x2 = a² x0 + (a b + b) v;
        // cost q x1² + 2 r v² + p x2².
        let (q, r, p) = (2.0, 0.3, 5.0);
        let mp = scalar(
            r#""control_horizon": 1,"#,
            r#"{"q": [2.0], "r": [0.3], "terminal": [[5.0]]}"#,
            r#"{"u_min": [-2.0], "u_max": [1.0], "x_max": [4.0]}"#,
            &format!("{{{X_BOX}}}"),
        );
        let g2 = A * B + B;
        assert_eq!(mp.n_z(), 1);
        assert!(close(
            mp.h[(0, 0)],
            2.0 * (q * B * B + p * g2 * g2 + 2.0 * r)
        ));
        assert!(close(mp.f[(0, 0)], 2.0 * (q * A * B + p * A * A * g2)));
        // Rows: v ≤ 1, −v ≤ 2 (once), x1 ≤ 4, x2 ≤ 4.
        assert_eq!(mp.g.nrows(), 4);
        assert!(close(mp.g[(3, 0)], g2) && close(mp.s[(3, 0)], -A * A));
    }

    #[test]
    fn delta_u_weight_and_rate_bounds_use_the_previous_input() {
        // θ = (x0, u₋₁). Δu_0 = u0 − u₋₁, Δu_1 = u1 − u0: ρ_Δ((u0 − u₋₁)² +
        // (u1 − u0)²) adds 2ρ_Δ[[2, −1], [−1, 1]] to H and −2ρ_Δ to F[0, u₋₁].
        let (q, rd, p) = (2.0, 0.7, 5.0);
        let mp = scalar(
            "",
            r#"{"q": [2.0], "r": [0.0], "r_delta": [0.7], "terminal": [[5.0]]}"#,
            r#"{"du_min": [-0.25], "du_max": [0.5]}"#,
            &format!(r#"{{{X_BOX}, "u_prev_min": [-1.0], "u_prev_max": [1.0]}}"#),
        );
        assert_eq!((mp.n_z(), mp.n_theta()), (2, 2));
        let h00 = 2.0 * (q * B * B + p * A * A * B * B + 2.0 * rd);
        let h01 = 2.0 * (p * A * B * B - rd);
        let h11 = 2.0 * (p * B * B + rd);
        assert!(close(mp.h[(0, 0)], h00) && close(mp.h[(0, 1)], h01));
        assert!(close(mp.h[(1, 0)], h01) && close(mp.h[(1, 1)], h11));
        assert!(close(mp.f[(0, 1)], -2.0 * rd) && close(mp.f[(1, 1)], 0.0));
        assert!(close(mp.f[(0, 0)], 2.0 * (q * A * B + p * A * A * A * B)));
        // Rows: u0 − u₋₁ ≤ 0.5, −(u0 − u₋₁) ≤ 0.25, u1 − u0 ≤ 0.5, …
        assert_eq!(mp.g.nrows(), 4);
        let row = |i: usize| (mp.g[(i, 0)], mp.g[(i, 1)], mp.w[i], mp.s[(i, 1)]);
        assert_eq!(row(0), (1.0, 0.0, 0.5, 1.0));
        assert_eq!(row(1), (-1.0, 0.0, 0.25, -1.0));
        assert_eq!(row(2), (-1.0, 1.0, 0.5, 0.0));
        assert_eq!(row(3), (1.0, -1.0, 0.25, 0.0));
    }

    #[test]
    fn tracking_cost_is_on_the_output_error() {
        // θ = (x0, r), e_k = c x_k − r, terminal Q: cost q(e1² + e2²) + r_u(u0² + u1²).
        // ∂e1/∂u0 = c b, ∂e2/∂u0 = c a b, ∂e2/∂u1 = c b; ∂e/∂r = −1.
        let (c, q, ru) = (3.0, 2.0, 0.3);
        let mp = scalar(
            r#""output": {"c": [[3.0]], "reference": true},"#,
            r#"{"q": [2.0], "r": [0.3], "terminal": "q"}"#,
            r#"{"u_min": [-1.0]}"#,
            &format!(r#"{{{X_BOX}, "r_min": [-1.0], "r_max": [1.0]}}"#),
        );
        assert_eq!((mp.n_z(), mp.n_theta()), (2, 2));
        let (d10, d20, d21) = (c * B, c * A * B, c * B);
        assert!(close(
            mp.h[(0, 0)],
            2.0 * (q * (d10 * d10 + d20 * d20) + ru)
        ));
        assert!(close(mp.h[(0, 1)], 2.0 * q * d20 * d21));
        assert!(close(mp.f[(0, 1)], -2.0 * q * (d10 + d20)));
        assert!(close(mp.f[(1, 1)], -2.0 * q * d21));
        // ∂e1/∂x0 = c a, ∂e2/∂x0 = c a².
        assert!(close(
            mp.f[(0, 0)],
            2.0 * q * (d10 * c * A + d20 * c * A * A)
        ));
    }

    #[test]
    fn soft_state_bounds_share_one_penalised_slack() {
        let mp = scalar(
            "",
            r#"{"q": [1.0], "r": [1.0], "terminal": "q"}"#,
            r#"{"u_min": [-1.0], "u_max": [1.0], "x_min": [-0.5],
                "soft": {"states": true, "linear": 100.0, "quadratic": 3.0}}"#,
            &format!("{{{X_BOX}}}"),
        );
        // z = (u0, u1, ε); rows: 4 input rows, −x1 − ε ≤ 0.5, −x2 − ε ≤ 0.5, −ε ≤ 0.
        assert_eq!(mp.n_z(), 3);
        assert!(close(mp.h[(2, 2)], 6.0) && close(mp.c[2], 100.0));
        assert!(close(mp.h[(0, 2)], 0.0) && close(mp.f[(2, 0)], 0.0));
        assert_eq!(mp.g.nrows(), 7);
        let g: Vec<f64> = mp.g.row(4).iter().cloned().collect();
        assert_eq!(g, vec![-B, 0.0, -1.0]);
        assert!(close(mp.s[(4, 0)], A) && close(mp.w[4], 0.5));
        let g: Vec<f64> = mp.g.row(6).iter().cloned().collect();
        assert_eq!((g, mp.w[6]), (vec![0.0, 0.0, -1.0], 0.0));
    }

    #[test]
    fn mixed_rows_hold_from_the_first_step() {
        // 2 x_k + 3 u_k ≤ 1 at k = 0, 1: k = 0: 3 u0 ≤ 1 − 2 x0; k = 1:
        // 2(a x0 + b u0) + 3 u1 ≤ 1.
        let mp = scalar(
            "",
            r#"{"q": [1.0], "r": [1.0], "terminal": "q"}"#,
            r#"{"mixed": {"a_x": [[2.0]], "a_u": [[3.0]], "max": [1.0]}}"#,
            &format!("{{{X_BOX}}}"),
        );
        assert_eq!(mp.g.nrows(), 2);
        let row = |i: usize| (mp.g[(i, 0)], mp.g[(i, 1)], mp.s[(i, 0)], mp.w[i]);
        assert_eq!(row(0), (3.0, 0.0, -2.0, 1.0));
        let (g0, g1, s0, w) = row(1);
        assert!(close(g0, 2.0 * B) && g1 == 3.0 && close(s0, -2.0 * A) && w == 1.0);
    }

    #[test]
    fn the_new_keys_are_checked_with_their_path() {
        let bad = |extra: &str, weights: &str, constraints: &str, region: &str| {
            let json = format!(
                r#"{{"format": 1, "name": "t",
                    "model": {{"discrete": {{"a": [[1.2]], "b": [[0.5]]}}}},
                    "horizon": 3, {extra}
                    "weights": {weights}, "constraints": {constraints},
                    "region": {region}}}"#
            );
            crate::spec::parse("t.json", json.as_bytes())
                .expect_err("must be refused")
                .path
        };
        let w = r#"{"q": [1.0], "r": [1.0]}"#;
        let x = format!("{{{X_BOX}}}");
        let c = "{}";
        assert_eq!(bad(r#""control_horizon": 4,"#, w, c, &x), "control_horizon");
        assert_eq!(bad(r#""control_horizon": 0,"#, w, c, &x), "control_horizon");
        assert_eq!(
            bad(r#""output": {"c": [[1.0, 2.0]]},"#, w, c, &x),
            "output.c"
        );
        assert_eq!(
            bad(r#""output": {"reference": 1},"#, w, c, &x),
            "output.reference"
        );
        // A reference needs its box, and a terminal weight on y_N − r.
        let wq = r#"{"q": [1.0], "r": [1.0], "terminal": "q"}"#;
        assert_eq!(
            bad(r#""output": {"reference": true},"#, wq, c, &x),
            "region.r_min"
        );
        let rx = format!(r#"{{{X_BOX}, "r_min": [0.0], "r_max": [1.0]}}"#);
        assert_eq!(
            bad(r#""output": {"reference": true},"#, w, c, &rx),
            "weights.terminal"
        );
        // A box for a parameter the law does not have.
        assert_eq!(bad("", w, c, &rx), "region.r_max");
        // R = 0 needs a positive definite Δu weight, and "lqr" needs R > 0.
        let w0 = r#"{"q": [1.0], "r": [0.0], "terminal": "q"}"#;
        assert_eq!(bad("", w0, c, &x), "weights.r");
        let w0d = r#"{"q": [1.0], "r": [0.0], "r_delta": [1.0]}"#;
        let ux = format!(r#"{{{X_BOX}, "u_prev_min": [-1.0], "u_prev_max": [1.0]}}"#);
        assert_eq!(bad("", w0d, c, &ux), "weights.terminal");
        assert_eq!(
            bad("", r#"{"q": [1.0], "r": [1.0], "r_delta": [1.0]}"#, c, &x),
            "region.u_prev_min"
        );
        assert_eq!(
            bad("", w, r#"{"du_min": [0.1]}"#, &ux),
            "constraints.du_min[0]"
        );
        assert_eq!(
            bad("", w, r#"{"du_max": [-0.1]}"#, &ux),
            "constraints.du_max[0]"
        );
        let mixed = |m: &str| format!(r#"{{"mixed": {m}}}"#);
        assert_eq!(
            bad("", w, &mixed(r#"{"a_x": [[1.0]], "a_u": [[1.0]]}"#), &x),
            "constraints.mixed"
        );
        assert_eq!(
            bad(
                "",
                w,
                &mixed(r#"{"a_x": [[1.0, 1.0]], "a_u": [[1.0]], "max": [1.0]}"#),
                &x
            ),
            "constraints.mixed.a_x"
        );
        assert_eq!(
            bad(
                "",
                w,
                &mixed(r#"{"a_x": [[1.0]], "a_u": [[1.0]], "min": [2.0], "max": [1.0]}"#),
                &x
            ),
            "constraints.mixed.min[0]"
        );
        let soft = |s: &str| format!(r#"{{"x_max": [1.0], "soft": {s}}}"#);
        assert_eq!(
            bad("", w, &soft(r#"{"states": true, "quadratic": 1.0}"#), &x),
            "constraints.soft.linear"
        );
        assert_eq!(
            bad(
                "",
                w,
                &soft(r#"{"states": true, "linear": 1.0, "quadratic": 0.0}"#),
                &x
            ),
            "constraints.soft.quadratic"
        );
        assert_eq!(
            bad(
                "",
                w,
                &soft(r#"{"mixed": true, "linear": 1.0, "quadratic": 1.0}"#),
                &x
            ),
            "constraints.soft.mixed"
        );
        assert_eq!(
            bad("", w, &soft(r#"{"linear": 1.0, "quadratic": 1.0}"#), &x),
            "constraints.soft"
        );
        assert_eq!(bad(r#""terminal_set": "lqr","#, w, c, &x), "terminal_set");
        assert_eq!(
            bad(
                r#""terminal_set": "lqr_admissible","#,
                r#"{"q": [1.0], "r": [1.0], "r_delta": [1.0]}"#,
                c,
                &ux
            ),
            "terminal_set"
        );
    }

    #[test]
    fn the_lqr_admissible_set_constrains_the_last_state() {
        // Scalar x⁺ = a x + b u, q = r = 1, |u| ≤ 1, |x| ≤ 2: the LQR loop
        // a − b k is stable and scalar, so O∞ = {|x| ≤ min(2, 1/|k|)}, and
        // the condensed problem ends with ±x_N ≤ that bound.
        let mut p = 1.0f64;
        for _ in 0..10_000 {
            p = A * A * p - (A * B * p).powi(2) / (B * B * p + 1.0) + 1.0;
        }
        let k = A * B * p / (B * B * p + 1.0);
        let bound = 2.0f64.min(1.0 / k.abs());
        let with = |set: &str| {
            scalar(
                set,
                r#"{"q": [1.0], "r": [1.0]}"#,
                r#"{"u_min": [-1.0], "u_max": [1.0], "x_min": [-2.0], "x_max": [2.0]}"#,
                r#"{"x_min": [-3.0], "x_max": [3.0]}"#,
            )
        };
        let plain = with("");
        let mp = with(r#""terminal_set": "lqr_admissible","#);
        let rows = plain.n_constraints();
        assert_eq!(mp.n_constraints(), rows + 2);
        // x_N = a² x0 + a b u0 + b u1 (the last state row of the plain problem).
        let last_x = (0..rows)
            .find(|&r| plain.w[r] == 2.0 && plain.g[(r, 1)] == B && r >= 4)
            .map(|r| plain.g.row(r).into_owned())
            .expect("x_2 ≤ 2");
        let mut seen = [false, false];
        for r in rows..rows + 2 {
            let sign = mp.g[(r, 1)].signum();
            let g = mp.g.row(r) * sign;
            assert!((g - &last_x).amax() < 1e-12, "row {r}");
            assert!(close(mp.w[r], bound), "{} vs {bound}", mp.w[r]);
            assert!(close(mp.s[(r, 0)], -sign * A * A));
            seen[usize::from(sign > 0.0)] = true;
        }
        assert_eq!(seen, [true, true]);
    }

    #[test]
    fn a_terminal_set_needs_both_bounds_and_the_origin_inside() {
        let fail = |constraints: &str| {
            let json = format!(
                r#"{{"format": 1, "name": "t",
                    "model": {{"discrete": {{"a": [[1.2]], "b": [[0.5]]}}}},
                    "horizon": 2, "terminal_set": "lqr_admissible",
                    "weights": {{"q": [1.0], "r": [1.0]}}, "constraints": {constraints},
                    "region": {{"x_min": [-3.0], "x_max": [3.0]}}}}"#
            );
            let spec = crate::spec::parse("t.json", json.as_bytes()).expect("spec");
            match crate::pipeline::problem_of(spec) {
                Err(crate::error::Error::Spec(e)) => (e.path, e.message),
                other => panic!("expected a spec error, got {other:?}"),
            }
        };
        // u = −k x ≤ 1 alone leaves x unbounded on one side.
        let (path, message) = fail(r#"{"u_max": [1.0]}"#);
        assert_eq!(path, "terminal_set");
        assert!(message.contains("constraints.u_max[0]"), "{message}");
        let (_, message) = fail(r#"{"u_max": [1.0], "u_min": [0.5]}"#);
        assert!(message.contains("constraints.u_min[0]"), "{message}");
    }
}
