//! The reference controller: an online solve of the problem a spec means,
//! written independently of `mpcgen`'s condensing and online solver.
//!
//! * MPC specs: the *uncondensed* problem (`SPEC-FORMAT.md`, "The problem
//!   that a spec means") in z = (u_0 … u_{N−1}, x_1 … x_N), with the model
//!   as equality constraints and the bounds as box rows, solved by
//!   Clarabel; P from [`crate::riccati::dare`] for `"terminal": "lqr"`.
//! * DLQR specs: u = −K x with K from [`crate::riccati::dare`].
//! * Raw mpQP specs: the mpQP itself, solved by Clarabel.
//!
//! Only the discrete model (A, B) and the parsed spec come from `mpcgen`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use mpcgen::pipeline::Problem;
use mpcgen::spec::{self, Terminal};
use nalgebra::{DMatrix, DVector};

use crate::riccati;
use crate::tol::CLARABEL_TOL;

/// The online controller a spec means.
#[derive(Debug, Clone)]
pub enum Reference {
    /// Finite-horizon MPC, solved uncondensed.
    Mpc(MpcProblem),
    /// Infinite-horizon DLQR, u = −K x.
    Dlqr {
        /// K (m×n).
        k: DMatrix<f64>,
    },
    /// A raw mpQP.
    Mpqp(mpcgen::mpqp::Mpqp),
}

/// The data of an MPC spec, with an independently computed terminal weight.
#[derive(Debug, Clone)]
pub struct MpcProblem {
    /// A (n×n).
    pub a: DMatrix<f64>,
    /// B (n×m).
    pub b: DMatrix<f64>,
    /// Q.
    pub q: DMatrix<f64>,
    /// R.
    pub r: DMatrix<f64>,
    /// Terminal weight P.
    pub p: DMatrix<f64>,
    /// Horizon N.
    pub horizon: usize,
    /// Input bounds (None: unbounded), k = 0 … N−1.
    pub u_min: Vec<Option<f64>>,
    /// Upper input bounds.
    pub u_max: Vec<Option<f64>>,
    /// State bounds, k = 1 … N.
    pub x_min: Vec<Option<f64>>,
    /// Upper state bounds.
    pub x_max: Vec<Option<f64>>,
}

impl Reference {
    /// The reference of a loaded spec.
    pub fn of(problem: &Problem) -> Result<Self, String> {
        match &problem.spec.problem {
            spec::Problem::Mpqp(raw) => Ok(Reference::Mpqp(raw.clone())),
            spec::Problem::Mpc(m) => {
                let model = problem
                    .model()
                    .ok_or("an MPC spec without a discrete model")?;
                let (a, b) = (model.a.clone(), model.b.clone());
                let lqr = || {
                    riccati::dare(&a, &b, &m.q, &m.r)
                        .ok_or_else(|| "the Riccati iteration did not converge".to_string())
                };
                if problem.is_dlqr() {
                    return Ok(Reference::Dlqr { k: lqr()?.1 });
                }
                let p = match &m.terminal {
                    Terminal::Lqr => lqr()?.0,
                    Terminal::Q => m.q.clone(),
                    Terminal::Matrix(p) => p.clone(),
                };
                Ok(Reference::Mpc(MpcProblem {
                    a,
                    b,
                    q: m.q.clone(),
                    r: m.r.clone(),
                    p,
                    horizon: m.horizon,
                    u_min: m.u_min.clone(),
                    u_max: m.u_max.clone(),
                    x_min: m.x_min.clone(),
                    x_max: m.x_max.clone(),
                }))
            }
        }
    }

    /// The first input at `x`, `None` where infeasible; every inequality
    /// loosened by `margin` (tightened when negative).
    pub fn solve(&self, x: &[f64], margin: f64) -> Result<Option<Vec<f64>>, String> {
        match self {
            Reference::Dlqr { k } => Ok(Some(
                (-(k * DVector::from_column_slice(x)))
                    .iter()
                    .copied()
                    .collect(),
            )),
            Reference::Mpc(m) => m.solve(x, margin),
            Reference::Mpqp(raw) => solve_mpqp(raw, x, margin),
        }
    }

    /// The input bounds (None when unbounded or not an MPC spec).
    pub fn input_bounds(&self, i: usize) -> (Option<f64>, Option<f64>) {
        match self {
            Reference::Mpc(m) => (m.u_min[i], m.u_max[i]),
            _ => (None, None),
        }
    }
}

/// Clarabel with tightened tolerances, quiet.
fn run(
    h: &DMatrix<f64>,
    lin: &[f64],
    eq: &[(Vec<(usize, f64)>, f64)],
    ineq: &[(Vec<(usize, f64)>, f64)],
) -> Result<Option<Vec<f64>>, String> {
    let n = h.nrows();
    let (mut hi, mut hj, mut hv) = (vec![], vec![], vec![]);
    for j in 0..n {
        for i in 0..=j {
            if h[(i, j)] != 0.0 {
                hi.push(i);
                hj.push(j);
                hv.push(h[(i, j)]);
            }
        }
    }
    let hp = CscMatrix::new_from_triplets(n, n, hi, hj, hv);
    let (mut ai, mut aj, mut av, mut rhs) = (vec![], vec![], vec![], vec![]);
    for (row, (coeffs, b)) in eq.iter().chain(ineq.iter()).enumerate() {
        for &(j, v) in coeffs {
            ai.push(row);
            aj.push(j);
            av.push(v);
        }
        rhs.push(*b);
    }
    let a = CscMatrix::new_from_triplets(rhs.len(), n, ai, aj, av);
    let mut cones: Vec<SupportedConeT<f64>> = vec![];
    if !eq.is_empty() {
        cones.push(SupportedConeT::ZeroConeT(eq.len()));
    }
    if !ineq.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(ineq.len()));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(CLARABEL_TOL)
        .tol_gap_rel(CLARABEL_TOL)
        .tol_feas(CLARABEL_TOL)
        .build()
        .map_err(|e| format!("clarabel settings: {e}"))?;
    let mut solver = DefaultSolver::new(&hp, lin, &a, &rhs, &cones, settings)
        .map_err(|e| format!("clarabel setup: {e:?}"))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved => Ok(Some(
            polish(
                h,
                lin,
                eq,
                ineq,
                &solver.solution.s[eq.len()..],
                &solver.solution.z[eq.len()..],
            )
            .unwrap_or_else(|| solver.solution.x.clone()),
        )),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Ok(None),
        other => Err(format!("clarabel status {other:?}")),
    }
}

/// A polished solution may violate an inequality or have a multiplier of
/// the wrong sign by at most this (round-off of the KKT solve).
const POLISH_TOL: f64 = 1e-9;

/// The exact minimiser for the interior-point solution's active set: the
/// constraints whose multiplier exceeds their slack (strict complementarity
/// at the IPM's final iterate) are taken as equalities and the KKT system
///
/// ```text
/// [H  Cᵀ] [z]   [−lin]
/// [C  0 ] [ν] = [ d  ]
/// ```
///
/// solved by LU, removing the IPM's own tolerance (~1e-8 in u) from the
/// reference. `None` (keep the IPM solution) when the system is singular
/// (a degenerate active set) or the result is not feasible and dual
/// feasible to [`POLISH_TOL`].
fn polish(
    h: &DMatrix<f64>,
    lin: &[f64],
    eq: &[(Vec<(usize, f64)>, f64)],
    ineq: &[(Vec<(usize, f64)>, f64)],
    slack: &[f64],
    dual: &[f64],
) -> Option<Vec<f64>> {
    let n = h.nrows();
    let active: Vec<usize> = (0..ineq.len()).filter(|&i| dual[i] > slack[i]).collect();
    let rows: Vec<&(Vec<(usize, f64)>, f64)> =
        eq.iter().chain(active.iter().map(|&i| &ineq[i])).collect();
    let k = rows.len();
    let mut kkt = DMatrix::zeros(n + k, n + k);
    kkt.view_mut((0, 0), (n, n)).copy_from(h);
    let mut rhs = DVector::zeros(n + k);
    for (j, l) in lin.iter().enumerate() {
        rhs[j] = -l;
    }
    for (r, (coeffs, d)) in rows.iter().enumerate() {
        for &(j, v) in coeffs {
            kkt[(n + r, j)] = v;
            kkt[(j, n + r)] = v;
        }
        rhs[n + r] = *d;
    }
    let sol = kkt.lu().solve(&rhs)?;
    if !sol.iter().all(|v| v.is_finite()) {
        return None;
    }
    let z: Vec<f64> = sol.iter().take(n).copied().collect();
    let scale = z.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    let feasible = ineq.iter().all(|(coeffs, d)| {
        let lhs: f64 = coeffs.iter().map(|&(j, v)| v * z[j]).sum();
        lhs <= d + POLISH_TOL * scale.max(d.abs())
    });
    // Multipliers of the active inequalities: ν ≥ 0 (Lagrangian
    // ½zᵀHz + linᵀz + νᵀ(Cz − d)).
    let nu = &sol.as_slice()[n + eq.len()..];
    let nu_scale = nu.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    let dual_ok = nu.iter().all(|v| *v >= -POLISH_TOL * nu_scale);
    (feasible && dual_ok).then_some(z)
}

impl MpcProblem {
    /// States n.
    pub fn n_x(&self) -> usize {
        self.a.nrows()
    }

    /// Inputs m.
    pub fn n_u(&self) -> usize {
        self.b.ncols()
    }

    /// Index of u_k,i in z.
    fn iu(&self, k: usize, i: usize) -> usize {
        k * self.n_u() + i
    }

    /// Index of x_k,i in z, k = 1 … N.
    fn ix(&self, k: usize, i: usize) -> usize {
        self.horizon * self.n_u() + (k - 1) * self.n_x() + i
    }

    /// u_0* at x_0 (see [`Reference::solve`]).
    pub fn solve(&self, x0: &[f64], margin: f64) -> Result<Option<Vec<f64>>, String> {
        let (n, m, nh) = (self.n_x(), self.n_u(), self.horizon);
        let nz = nh * (n + m);
        // ½ zᵀHz with H = 2·diag(R…R, Q…Q, P): the spec's cost without 1/2.
        let mut h = DMatrix::zeros(nz, nz);
        for k in 0..nh {
            for i in 0..m {
                for j in 0..m {
                    h[(self.iu(k, i), self.iu(k, j))] = 2.0 * self.r[(i, j)];
                }
            }
            let w = if k + 1 == nh { &self.p } else { &self.q };
            for i in 0..n {
                for j in 0..n {
                    h[(self.ix(k + 1, i), self.ix(k + 1, j))] = 2.0 * w[(i, j)];
                }
            }
        }
        // x_{k+1} − A x_k − B u_k = 0, x_0 given.
        let mut eq = vec![];
        for k in 0..nh {
            for i in 0..n {
                let mut row = vec![(self.ix(k + 1, i), 1.0)];
                for j in 0..m {
                    row.push((self.iu(k, j), -self.b[(i, j)]));
                }
                let mut rhs = 0.0;
                for (j, x0j) in x0.iter().enumerate().take(n) {
                    if k == 0 {
                        rhs += self.a[(i, j)] * x0j;
                    } else {
                        row.push((self.ix(k, j), -self.a[(i, j)]));
                    }
                }
                eq.push((row, rhs));
            }
        }
        let mut ineq = vec![];
        let mut bound = |idx: usize, lo: Option<f64>, hi: Option<f64>| {
            if let Some(hi) = hi {
                ineq.push((vec![(idx, 1.0)], hi + margin));
            }
            if let Some(lo) = lo {
                ineq.push((vec![(idx, -1.0)], -lo + margin));
            }
        };
        for k in 0..nh {
            for i in 0..m {
                bound(self.iu(k, i), self.u_min[i], self.u_max[i]);
            }
            for i in 0..n {
                bound(self.ix(k + 1, i), self.x_min[i], self.x_max[i]);
            }
        }
        let z = run(&h, &vec![0.0; nz], &eq, &ineq)?;
        Ok(z.map(|z| z[..m].to_vec()))
    }
}

/// The raw mpQP at θ, rows loosened by `margin`·|G_i|.
fn solve_mpqp(
    raw: &mpcgen::mpqp::Mpqp,
    theta: &[f64],
    margin: f64,
) -> Result<Option<Vec<f64>>, String> {
    let th = DVector::from_column_slice(theta);
    let lin: Vec<f64> = (&raw.f * &th + &raw.c).iter().copied().collect();
    let ineq: Vec<_> = (0..raw.g.nrows())
        .map(|i| {
            let row: Vec<(usize, f64)> = (0..raw.g.ncols())
                .filter(|&j| raw.g[(i, j)] != 0.0)
                .map(|j| (j, raw.g[(i, j)]))
                .collect();
            let rhs = raw.w[i] + (raw.s.row(i) * &th)[0] + margin * raw.g.row(i).norm();
            (row, rhs)
        })
        .collect();
    let z = run(&raw.h, &lin, &[], &ineq)?;
    Ok(z.map(|z| z[..raw.n_out].to_vec()))
}
