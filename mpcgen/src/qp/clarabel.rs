//! [`QpBackend`] on Clarabel (interior point, conic). The only Clarabel import.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

use super::{QpBackend, QpSolution, QpStatus};
use crate::error::SolveError;

/// Clarabel's absolute and relative feasibility/gap tolerance. Its default
/// (1e-8) leaves the active-set identification and the 1e-6 verification
/// tolerance two orders of margin; tighter only costs iterations.
pub const CLARABEL_EPS: f64 = 1e-9;

/// Clarabel with fixed, quiet settings.
#[derive(Debug, Clone)]
pub struct ClarabelBackend {
    settings: DefaultSettings<f64>,
}

/// Tolerance of the online reference solve (`verify`): as tight as
/// Clarabel reliably reaches in double precision, so that the reference is
/// two orders more accurate than the 1e-6 it judges.
pub const CLARABEL_REFERENCE_EPS: f64 = 1e-11;

impl Default for ClarabelBackend {
    fn default() -> Self {
        Self::with_tolerance(CLARABEL_EPS)
    }
}

impl ClarabelBackend {
    /// A backend with gap and feasibility tolerances `eps`.
    pub fn with_tolerance(eps: f64) -> Self {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(eps)
            .tol_gap_rel(eps)
            .tol_feas(eps)
            .presolve_enable(false)
            .build()
            .unwrap_or_default();
        ClarabelBackend { settings }
    }
}

/// Dense (column-major) to CSC, optionally keeping only the upper triangle.
fn csc(m: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..cols {
        for i in 0..rows {
            if upper && i > j {
                break;
            }
            let v = m[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// Tolerance of the retry when Clarabel stops short at its own tolerance
/// (InsufficientProgress, iteration or step limits on badly conditioned
/// data): two orders looser, still far below anything the solver decides
/// with it (facets and radii are polished or certified independently).
pub const CLARABEL_RETRY_EPS: f64 = 1e-7;

/// Iterations of the retry: Clarabel's default is 200; a stalled solve that
/// recovers does so within a few hundred more.
const RETRY_MAX_ITER: u32 = 600;

impl ClarabelBackend {
    /// One solve with `settings`: the status, or the unsolved status.
    fn attempt(
        settings: &DefaultSettings<f64>,
        pm: &CscMatrix<f64>,
        q: &[f64],
        am: &CscMatrix<f64>,
        b: &[f64],
    ) -> Result<Result<QpSolution, SolverStatus>, SolveError> {
        let cones = [SupportedConeT::NonnegativeConeT(b.len())];
        let mut solver = DefaultSolver::new(pm, q, am, b, &cones, settings.clone())
            .map_err(|e| SolveError::Numerical(format!("clarabel setup: {e}")))?;
        solver.solve();
        let s = &solver.solution;
        let status = match s.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Optimal,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                QpStatus::Unbounded
            }
            other => return Ok(Err(other)),
        };
        Ok(Ok(QpSolution {
            status,
            x: s.x.clone(),
            duals: s.z.clone(),
            objective: s.obj_val,
        }))
    }
}

impl QpBackend for ClarabelBackend {
    /// Solves with the backend's settings; when Clarabel stops short, once
    /// more with [`CLARABEL_RETRY_EPS`], more iterations and presolve on.
    fn solve(
        &mut self,
        p: Option<&DMatrix<f64>>,
        q: &[f64],
        a: &DMatrix<f64>,
        b: &[f64],
    ) -> Result<QpSolution, SolveError> {
        let n = q.len();
        let pm = match p {
            Some(p) => csc(p, true),
            None => CscMatrix::new(n, n, vec![0; n + 1], vec![], vec![]),
        };
        let am = csc(a, false);
        if let Ok(sol) = Self::attempt(&self.settings, &pm, q, &am, b)? {
            return Ok(sol);
        }
        let mut retry = self.settings.clone();
        retry.tol_gap_abs = CLARABEL_RETRY_EPS;
        retry.tol_gap_rel = CLARABEL_RETRY_EPS;
        retry.tol_feas = CLARABEL_RETRY_EPS;
        retry.max_iter = RETRY_MAX_ITER;
        retry.presolve_enable = true;
        match Self::attempt(&retry, &pm, q, &am, b)? {
            Ok(sol) => Ok(sol),
            Err(status) => Err(SolveError::Numerical(format!(
                "clarabel stopped with status {status:?} (also after a retry at tolerance {CLARABEL_RETRY_EPS:e})"
            ))),
        }
    }
}
