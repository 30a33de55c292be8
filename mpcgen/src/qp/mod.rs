//! The LP/QP backend behind one small trait. [`clarabel`] is the only file
//! that imports Clarabel; the solver and `verify` see only this trait.

pub mod active_set;
pub mod clarabel;

use nalgebra::DMatrix;

use crate::error::SolveError;

/// Outcome of one LP or QP.
#[derive(Debug, Clone, PartialEq)]
pub enum QpStatus {
    /// Solved to the backend's tolerance.
    Optimal,
    /// No point satisfies the constraints.
    Infeasible,
    /// The objective is unbounded below.
    Unbounded,
}

/// Solution of `min ½ xᵀPx + qᵀx  s.t.  A x ≤ b`.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// Status.
    pub status: QpStatus,
    /// Primal solution (meaningful when optimal).
    pub x: Vec<f64>,
    /// Multipliers of `A x ≤ b` (non-negative; meaningful when optimal).
    pub duals: Vec<f64>,
    /// Objective value.
    pub objective: f64,
}

/// A solver for small dense LPs and convex QPs with inequality constraints.
pub trait QpBackend {
    /// Solves `min ½ xᵀPx + qᵀx  s.t.  A x ≤ b`; `p = None` is an LP.
    fn solve(
        &mut self,
        p: Option<&DMatrix<f64>>,
        q: &[f64],
        a: &DMatrix<f64>,
        b: &[f64],
    ) -> Result<QpSolution, SolveError>;
}

/// The default backend.
pub fn default_backend() -> clarabel::ClarabelBackend {
    clarabel::ClarabelBackend::default()
}
