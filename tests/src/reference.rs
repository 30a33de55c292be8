//! The reference controller: an online solve of the problem a spec means,
//! written independently of `mpcgen`'s condensing and online solver.
//!
//! * MPC specs: the *uncondensed* problem (`docs/spec-format.md`, "The
//!   problem that a spec means" and "Formulations beyond version 1") in
//!   z = (u_0 … u_{N−1}, x_1 … x_N, ε), with the model and the held inputs
//!   (u_k = u_{N_c−1}, k ≥ N_c) as equality rows, and the input, rate,
//!   state, mixed and soft rows as inequalities, solved by Clarabel; P from
//!   [`crate::riccati::dare`] with state weight CᵀQC for `"terminal":
//!   "lqr"`. The parameter θ = (x_0, u_{−1}, r) is read in `mpcgen`'s
//!   layout ([`mpcgen::spec::Parameters`]).
//! * DLQR specs: u = −K x with K from [`crate::riccati::dare`].
//! * Raw mpQP specs: the mpQP itself, solved by Clarabel.
//!
//! Only the discrete model (A, B), the parsed spec and the parameter layout
//! come from `mpcgen`.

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
// One value per spec: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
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
    /// Control horizon N_c: u_k = u_{N_c−1} for k ≥ N_c.
    pub control_horizon: usize,
    /// The weighted output's C (p×n); I without `output`.
    pub c: DMatrix<f64>,
    /// The terminal cost weighs x_N (`"terminal": "lqr"`), not C x_N − r.
    pub terminal_on_state: bool,
    /// The Δu weight R_Δ.
    pub r_delta: Option<DMatrix<f64>>,
    /// Rate bounds on Δu_k, k = 0 … N−1.
    pub du_min: Vec<Option<f64>>,
    /// Upper rate bounds.
    pub du_max: Vec<Option<f64>>,
    /// Mixed rows, k = 0 … N−1.
    pub mixed: Option<spec::Mixed>,
    /// Which rows are soft, and the slack's penalty.
    pub soft: Option<spec::Soft>,
    /// Terminal set `H x_N ≤ h` (hard): for `"lqr_admissible"`, the
    /// maximal admissible set of the LQR loop, computed here
    /// ([`crate::admissible`]).
    pub terminal_set: Option<(DMatrix<f64>, DVector<f64>)>,
    /// The layout of θ.
    pub layout: spec::Parameters,
}

/// The `"lqr_admissible"` terminal set of an MPC spec, independently: the
/// LQR gain of (A, B, CᵀQC, R) from [`riccati::dare`], and the admissible
/// set of x⁺ = (A − BK)x under the state bounds, the input bounds at
/// u = −Kx and the mixed rows at u = −Kx.
fn terminal_set(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    m: &spec::MpcSpec,
) -> Result<(DMatrix<f64>, DVector<f64>), String> {
    let (_, k) = riccati::dare(a, b, &(c.transpose() * &m.q * c), &m.r)
        .ok_or("the Riccati iteration did not converge")?;
    let n = a.nrows();
    let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut both = |row: Vec<f64>, lo: Option<f64>, hi: Option<f64>| {
        if let Some(h) = hi {
            rows.push((row.clone(), h));
        }
        if let Some(l) = lo {
            rows.push((row.iter().map(|v| -v).collect(), -l));
        }
    };
    for i in 0..n {
        let mut e = vec![0.0; n];
        e[i] = 1.0;
        both(e, m.x_min[i], m.x_max[i]);
    }
    for i in 0..b.ncols() {
        both(
            k.row(i).iter().map(|v| -v).collect(),
            m.u_min[i],
            m.u_max[i],
        );
    }
    if let Some(mx) = &m.mixed {
        let ax = &mx.a_x - &mx.a_u * &k;
        for r in 0..ax.nrows() {
            both(ax.row(r).iter().copied().collect(), mx.min[r], mx.max[r]);
        }
    }
    let h = DMatrix::from_row_iterator(rows.len(), n, rows.iter().flat_map(|r| r.0.clone()));
    let hb = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.1));
    crate::admissible::maximal_admissible(&(a - b * &k), &h, &hb)
        .ok_or_else(|| "the admissible set is not determined within its steps".to_string())
}

impl Reference {
    /// The reference of a loaded spec.
    pub fn of(problem: &Problem) -> Result<Self, String> {
        match &problem.spec.formulation {
            spec::Formulation::Mpqp(raw) => Ok(Reference::Mpqp(raw.clone())),
            spec::Formulation::Mpc(m) => {
                let model = problem
                    .model()
                    .ok_or("an MPC spec without a discrete model")?;
                let (a, b) = (model.a.clone(), model.b.clone());
                if problem.is_dlqr() {
                    let (_, k) = riccati::dare(&a, &b, &m.q, &m.r)
                        .ok_or("the Riccati iteration did not converge")?;
                    return Ok(Reference::Dlqr { k });
                }
                let c = match &m.output {
                    Some(o) => o.c.clone(),
                    None => DMatrix::identity(a.nrows(), a.nrows()),
                };
                let p = match &m.terminal {
                    // The Riccati solution for the state weight CᵀQC.
                    Terminal::Lqr => {
                        riccati::dare(&a, &b, &(c.transpose() * &m.q * &c), &m.r)
                            .ok_or("the Riccati iteration did not converge")?
                            .0
                    }
                    Terminal::Q => m.q.clone(),
                    Terminal::Matrix(p) => p.clone(),
                };
                let terminal_set = match m.terminal_set {
                    None => None,
                    Some(_) => Some(terminal_set(&a, &b, &c, m)?),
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
                    control_horizon: m.control_horizon,
                    c,
                    terminal_on_state: m.terminal == Terminal::Lqr,
                    r_delta: m.r_delta.clone(),
                    du_min: m.du_min.clone(),
                    du_max: m.du_max.clone(),
                    mixed: m.mixed.clone(),
                    soft: m.soft.clone(),
                    terminal_set,
                    layout: m.parameters(),
                }))
            }
        }
    }

    /// The first input at the law's parameter `x` (θ = (x_0, u_{−1}, r)
    /// for an MPC spec, the parts it has), `None` where infeasible; every
    /// inequality loosened by `margin` (tightened when negative).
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

/// A constraint row is a linear combination of the rows taken before it
/// when its component orthogonal to them is below this, relative to its
/// norm: the rows that repeat others here (held inputs at their bound,
/// duplicated rows) repeat them exactly and leave round-off (~1e-15),
/// many orders below the residual of the independent rows of these
/// problems.
const DEPENDENT_ROW_TOL: f64 = 1e-9;

/// An orthonormal basis of the constraint rows taken so far (modified
/// Gram–Schmidt), to leave out the dependent rows of a degenerate active set.
struct Basis {
    dim: usize,
    vectors: Vec<DVector<f64>>,
}

impl Basis {
    fn new(dim: usize) -> Self {
        Basis {
            dim,
            vectors: vec![],
        }
    }

    /// Takes the sparse row `coeffs` if it is independent of the rows
    /// taken (its residual above [`DEPENDENT_ROW_TOL`] of its norm).
    fn insert(&mut self, coeffs: &[(usize, f64)]) -> bool {
        let mut v = DVector::zeros(self.dim);
        for &(j, c) in coeffs {
            v[j] += c;
        }
        let norm = v.norm();
        if norm == 0.0 {
            return false;
        }
        for b in &self.vectors {
            let d = b.dot(&v);
            v.axpy(-d, b, 1.0);
        }
        let residual = v.norm();
        if residual <= DEPENDENT_ROW_TOL * norm {
            return false;
        }
        self.vectors.push(v / residual);
        true
    }
}

/// Active-set corrections the polish may make after its first guess
/// before it gives up (keeping the IPM solution): one per row whose
/// activity the IPM's final iterate left ambiguous (a row within ~1e-5 of
/// its bound), of which there are at most a few.
const POLISH_STEPS: usize = 20;

/// The exact minimiser for the interior-point solution's active set: the
/// constraints whose multiplier exceeds their slack (strict complementarity
/// at the IPM's final iterate) are taken as equalities and the KKT system
///
/// ```text
/// [H  Cᵀ] [z]   [−lin]
/// [C  0 ] [ν] = [ d  ]
/// ```
///
/// solved by LU, removing the IPM's own tolerance (~1e-8 in u, more next
/// to a row that is nearly but not active) from the reference. Active rows
/// that are linear combinations of rows already taken (a degenerate active
/// set: with held inputs, u_k ≤ ū for every k ≥ N_c repeats u_{N_c−1} ≤ ū)
/// are left out: they hold with equality at the minimiser anyway, and
/// define the same affine set. Where the guess is wrong (a multiplier
/// below zero, or a row violated), the most negative multiplier's row
/// leaves the set, else the most violated row joins it, and the system is
/// solved again, at most [`POLISH_STEPS`] times: a point returned is
/// feasible and dual feasible to [`POLISH_TOL`], so it is the minimiser
/// (the KKT conditions of a convex QP). `None` (keep the IPM solution) when
/// the system is singular or no step is left.
fn polish(
    h: &DMatrix<f64>,
    lin: &[f64],
    eq: &[(Vec<(usize, f64)>, f64)],
    ineq: &[(Vec<(usize, f64)>, f64)],
    slack: &[f64],
    dual: &[f64],
) -> Option<Vec<f64>> {
    let mut active: Vec<usize> = (0..ineq.len()).filter(|&i| dual[i] > slack[i]).collect();
    // Largest multipliers first, so that of dependent rows the one kept is
    // the one the IPM leans on.
    active.sort_by(|&a, &b| dual[b].total_cmp(&dual[a]));
    for _ in 0..=POLISH_STEPS {
        let (z, taken, nu) = kkt_solve(h, lin, eq, ineq, &active)?;
        let scale = z.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
        // The most violated row, by its violation beyond the tolerance.
        let violated = ineq
            .iter()
            .enumerate()
            .map(|(i, (coeffs, d))| {
                let lhs: f64 = coeffs.iter().map(|&(j, v)| v * z[j]).sum();
                (i, lhs - d - POLISH_TOL * scale.max(d.abs()))
            })
            .filter(|&(_, excess)| excess > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        // Multipliers of the active inequalities: ν ≥ 0 (Lagrangian
        // ½zᵀHz + linᵀz + νᵀ(Cz − d)); the most negative one.
        let nu_scale = nu.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
        let negative = taken
            .iter()
            .zip(&nu)
            .filter(|&(_, v)| *v < -POLISH_TOL * nu_scale)
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(&i, _)| i);
        match (negative, violated) {
            (None, None) => return Some(z),
            (Some(i), _) => active.retain(|&a| a != i),
            (None, Some((i, _))) => active.push(i),
        }
    }
    None
}

/// The KKT solution with the equality rows and the inequality rows
/// `active` (in that order of preference) held with equality, rows
/// dependent on those before them left out: (z, the inequality rows kept,
/// their multipliers). `None` when the system is singular.
fn kkt_solve(
    h: &DMatrix<f64>,
    lin: &[f64],
    eq: &[(Vec<(usize, f64)>, f64)],
    ineq: &[(Vec<(usize, f64)>, f64)],
    active: &[usize],
) -> Option<(Vec<f64>, Vec<usize>, Vec<f64>)> {
    let n = h.nrows();
    let mut basis = Basis::new(n);
    let mut rows: Vec<&(Vec<(usize, f64)>, f64)> =
        eq.iter().filter(|row| basis.insert(&row.0)).collect();
    let n_eq = rows.len();
    let taken: Vec<usize> = active
        .iter()
        .copied()
        .filter(|&i| basis.insert(&ineq[i].0))
        .collect();
    rows.extend(taken.iter().map(|&i| &ineq[i]));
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
    let z = sol.iter().take(n).copied().collect();
    let nu = sol.iter().skip(n + n_eq).copied().collect();
    Some((z, taken, nu))
}

/// One MPC solve of the reference: the whole minimiser, for tests that look
/// past u_0.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSolution {
    /// u_0 … u_{N−1}.
    pub inputs: Vec<Vec<f64>>,
    /// x_1 … x_N.
    pub states: Vec<Vec<f64>>,
    /// The slack ε of the soft rows (None without `constraints.soft`).
    pub slack: Option<f64>,
}

/// The rows of the uncondensed problem, built one constraint at a time:
/// `Σ coeff·z = rhs` and `Σ coeff·z ≤ rhs + margin`.
struct Rows {
    eq: Vec<(Vec<(usize, f64)>, f64)>,
    ineq: Vec<(Vec<(usize, f64)>, f64)>,
    margin: f64,
    /// A row without decision variables (a mixed row at k = 0 with A_u = 0,
    /// not softened) that θ violates: infeasible whatever z is.
    violated: bool,
}

impl Rows {
    /// `Σ coeff·z ≤ rhs`, loosened by the margin; zero coefficients dropped,
    /// and a row left without variables decided here.
    fn le(&mut self, coeffs: Vec<(usize, f64)>, rhs: f64) {
        let coeffs: Vec<(usize, f64)> = coeffs.into_iter().filter(|&(_, v)| v != 0.0).collect();
        if coeffs.is_empty() {
            if rhs + self.margin < 0.0 {
                self.violated = true;
            }
        } else {
            self.ineq.push((coeffs, rhs + self.margin));
        }
    }

    /// `lo ≤ Σ coeff·z + offset ≤ hi` (each side where bounded), with `−ε`
    /// (column `slack`) on both sides when the row is soft.
    fn range(
        &mut self,
        coeffs: &[(usize, f64)],
        offset: f64,
        lo: Option<f64>,
        hi: Option<f64>,
        slack: Option<usize>,
    ) {
        for (bound, sign) in [(hi, 1.0), (lo, -1.0)] {
            if let Some(b) = bound {
                let mut row: Vec<(usize, f64)> =
                    coeffs.iter().map(|&(j, v)| (j, sign * v)).collect();
                if let Some(e) = slack {
                    row.push((e, -1.0));
                }
                self.le(row, sign * (b - offset));
            }
        }
    }
}

/// Adds `(M v + d)ᵀ W (M v + d)` to `½ zᵀHz + linᵀz` (without its constant):
/// `H[cols, cols] += 2 MᵀWM`, `lin[cols] += 2 MᵀW d`, with v = z[cols].
fn add_weighted(
    h: &mut DMatrix<f64>,
    lin: &mut [f64],
    cols: &[usize],
    m: &DMatrix<f64>,
    d: &DVector<f64>,
    w: &DMatrix<f64>,
) {
    let mtw = m.transpose() * w;
    let hh = &mtw * m * 2.0;
    let ll = &mtw * d * 2.0;
    for (a, &i) in cols.iter().enumerate() {
        lin[i] += ll[a];
        for (b, &j) in cols.iter().enumerate() {
            h[(i, j)] += hh[(a, b)];
        }
    }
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

    /// Index of u_k,i in z, k = 0 … N−1.
    fn iu(&self, k: usize, i: usize) -> usize {
        k * self.n_u() + i
    }

    /// Index of x_k,i in z, k = 1 … N.
    fn ix(&self, k: usize, i: usize) -> usize {
        self.horizon * self.n_u() + (k - 1) * self.n_x() + i
    }

    /// Index of the slack ε in z (after the states), when there is one.
    fn slack_index(&self) -> Option<usize> {
        self.soft
            .as_ref()
            .map(|_| self.horizon * (self.n_u() + self.n_x()))
    }

    /// u_0* at θ (see [`Reference::solve`]).
    pub fn solve(&self, theta: &[f64], margin: f64) -> Result<Option<Vec<f64>>, String> {
        Ok(self.solve_full(theta, margin)?.map(|s| s.inputs[0].clone()))
    }

    /// The minimiser at θ = (x_0, u_{−1}, r) (the parts the spec has, in
    /// mpcgen's layout), every inequality but ε ≥ 0 loosened by `margin`;
    /// `None` where infeasible.
    pub fn solve_full(&self, theta: &[f64], margin: f64) -> Result<Option<MpcSolution>, String> {
        let (n, m, nh) = (self.n_x(), self.n_u(), self.horizon);
        if theta.len() != self.layout.len() {
            return Err(format!(
                "θ has {} entries, the layout {}",
                theta.len(),
                self.layout.len()
            ));
        }
        let x0 = &theta[..n];
        let prev = (!self.layout.previous_input_range().is_empty())
            .then(|| DVector::from_column_slice(&theta[self.layout.previous_input_range()]));
        let p_out = self.c.nrows();
        let reference = if self.layout.reference_range().is_empty() {
            DVector::zeros(p_out)
        } else {
            DVector::from_column_slice(&theta[self.layout.reference_range()])
        };
        let slack = self.slack_index();
        let nz = nh * (n + m) + usize::from(slack.is_some());
        let ucols = |k: usize| (0..m).map(|i| self.iu(k, i)).collect::<Vec<_>>();
        let xcols = |k: usize| (0..n).map(|i| self.ix(k, i)).collect::<Vec<_>>();

        // The cost, as ½ zᵀHz + linᵀz (the spec's cost without its 1/2
        // and without the terms in θ alone, e_0ᵀQe_0 among them).
        let mut h = DMatrix::zeros(nz, nz);
        let mut lin = vec![0.0; nz];
        let eye_m = DMatrix::identity(m, m);
        let zero_m = DVector::zeros(m);
        let minus_r = -&reference;
        for k in 0..nh {
            add_weighted(&mut h, &mut lin, &ucols(k), &eye_m, &zero_m, &self.r);
            if k >= 1 {
                // e_k = C x_k − r.
                add_weighted(&mut h, &mut lin, &xcols(k), &self.c, &minus_r, &self.q);
            }
        }
        if self.terminal_on_state {
            let eye_n = DMatrix::identity(n, n);
            let zero_n = DVector::zeros(n);
            add_weighted(&mut h, &mut lin, &xcols(nh), &eye_n, &zero_n, &self.p);
        } else {
            add_weighted(&mut h, &mut lin, &xcols(nh), &self.c, &minus_r, &self.p);
        }
        if let Some(rd) = &self.r_delta {
            let prev = prev
                .as_ref()
                .ok_or("a Δu weight without the previous input in θ")?;
            // Δu_0 = u_0 − u_{−1}.
            add_weighted(&mut h, &mut lin, &ucols(0), &eye_m, &(-prev), rd);
            // Δu_k = [I −I] (u_k, u_{k−1}).
            let mut diff = DMatrix::zeros(m, 2 * m);
            diff.view_mut((0, 0), (m, m)).fill_with_identity();
            diff.view_mut((0, m), (m, m)).copy_from(&(-&eye_m));
            for k in 1..nh {
                let mut cols = ucols(k);
                cols.extend(ucols(k - 1));
                add_weighted(&mut h, &mut lin, &cols, &diff, &zero_m, rd);
            }
        }
        if let (Some(e), Some(s)) = (slack, &self.soft) {
            h[(e, e)] += 2.0 * s.quadratic;
            lin[e] += s.linear;
        }

        let mut rows = Rows {
            eq: vec![],
            ineq: vec![],
            margin,
            violated: false,
        };
        // The model: x_{k+1} − A x_k − B u_k = 0, x_0 given.
        for k in 0..nh {
            for i in 0..n {
                let mut row = vec![(self.ix(k + 1, i), 1.0)];
                for j in 0..m {
                    row.push((self.iu(k, j), -self.b[(i, j)]));
                }
                let mut rhs = 0.0;
                for (j, x0j) in x0.iter().enumerate() {
                    if k == 0 {
                        rhs += self.a[(i, j)] * x0j;
                    } else {
                        row.push((self.ix(k, j), -self.a[(i, j)]));
                    }
                }
                rows.eq.push((row, rhs));
            }
        }
        // Held inputs: u_k − u_{N_c−1} = 0 for k ≥ N_c.
        let last = self.control_horizon - 1;
        for k in self.control_horizon..nh {
            for i in 0..m {
                rows.eq
                    .push((vec![(self.iu(k, i), 1.0), (self.iu(last, i), -1.0)], 0.0));
            }
        }
        let soft_states = self.soft.as_ref().is_some_and(|s| s.states);
        let soft_mixed = self.soft.as_ref().is_some_and(|s| s.mixed);
        let rated = self.du_min.iter().chain(&self.du_max).any(Option::is_some);
        if rated && prev.is_none() {
            return Err("rate bounds without the previous input in θ".into());
        }
        for k in 0..nh {
            for i in 0..m {
                rows.range(
                    &[(self.iu(k, i), 1.0)],
                    0.0,
                    self.u_min[i],
                    self.u_max[i],
                    None,
                );
                // Δu_k,i = u_k,i − u_{k−1},i (u_{−1} from θ).
                if rated {
                    let (coeffs, offset) = match (k, &prev) {
                        (0, Some(p)) => (vec![(self.iu(0, i), 1.0)], -p[i]),
                        _ => (vec![(self.iu(k, i), 1.0), (self.iu(k - 1, i), -1.0)], 0.0),
                    };
                    rows.range(&coeffs, offset, self.du_min[i], self.du_max[i], None);
                }
            }
            for i in 0..n {
                rows.range(
                    &[(self.ix(k + 1, i), 1.0)],
                    0.0,
                    self.x_min[i],
                    self.x_max[i],
                    slack.filter(|_| soft_states),
                );
            }
            // Mixed rows at k: A_x x_k + A_u u_k, with x_0 from θ.
            if let Some(mx) = &self.mixed {
                for row in 0..mx.a_x.nrows() {
                    let mut coeffs: Vec<(usize, f64)> =
                        (0..m).map(|i| (self.iu(k, i), mx.a_u[(row, i)])).collect();
                    let mut offset = 0.0;
                    for (j, x0j) in x0.iter().enumerate() {
                        if k == 0 {
                            offset += mx.a_x[(row, j)] * x0j;
                        } else {
                            coeffs.push((self.ix(k, j), mx.a_x[(row, j)]));
                        }
                    }
                    rows.range(
                        &coeffs,
                        offset,
                        mx.min[row],
                        mx.max[row],
                        slack.filter(|_| soft_mixed),
                    );
                }
            }
        }
        // The terminal set H x_N ≤ h, hard.
        if let Some((th, tb)) = &self.terminal_set {
            for r in 0..th.nrows() {
                let coeffs = (0..n).map(|j| (self.ix(nh, j), th[(r, j)])).collect();
                rows.le(coeffs, tb[r]);
            }
        }
        // ε ≥ 0: the slack's definition, not loosened (a negative ε would
        // tighten the soft rows instead).
        if let Some(e) = slack {
            rows.ineq.push((vec![(e, -1.0)], 0.0));
        }
        if rows.violated {
            return Ok(None);
        }
        let z = run(&h, &lin, &rows.eq, &rows.ineq)?;
        Ok(z.map(|z| MpcSolution {
            inputs: (0..nh)
                .map(|k| (0..m).map(|i| z[self.iu(k, i)]).collect())
                .collect(),
            states: (1..=nh)
                .map(|k| (0..n).map(|i| z[self.ix(k, i)]).collect())
                .collect(),
            slack: slack.map(|e| z[e]),
        }))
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
