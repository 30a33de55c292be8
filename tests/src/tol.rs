//! Every tolerance of the conformance suite, named, with the reason for its value.

/// f64 laws against the online QP, as a fraction of each input's scale
/// (its range where bounded): the suite's required 1e-6. The explicit law
/// is exact up to round-off and the reference is polished to its active
/// set's KKT solution (`reference::polish`), so both errors are round-off,
/// orders of magnitude below this.
pub const F64_LAW_TOL: f64 = 1e-6;

/// f32 laws against the online QP, as a fraction of each input's scale.
/// The law's tables and arithmetic are f32 (ε = 1.2e-7): an affine piece
/// u = F x + g evaluated with n ≤ 4 terms errs by a few ε·(Σ|F_ij x_j| + |g_i|),
/// and near a facet the tree may pick the neighbouring piece, which the
/// law's continuity bounds by the same order. The state is rounded to f32
/// before the reference solve, so input quantisation is not counted.
/// 1e-5 ≈ 80 ε leaves room for gains up to ~20× the input scale.
pub const F32_LAW_TOL: f64 = 1e-5;

/// Clarabel's gap and feasibility tolerances for the reference solves:
/// 100× tighter than its defaults, so the reference's own error is far
/// below [`F64_LAW_TOL`].
pub const CLARABEL_TOL: f64 = 1e-10;

/// A feasibility disagreement (law feasible, reference infeasible, or the
/// reverse) counts as a failure unless the reference flips when every
/// constraint is loosened (resp. tightened) by this much: such a point lies
/// within 1e-6 of the feasible set's boundary, where the law's region facets
/// and the solver's feasibility test may legitimately differ by round-off.
pub const BOUNDARY_MARGIN: f64 = 1e-6;

/// Constraint satisfaction along closed loops: the law's input is within
/// the spec's bounds up to its own rounding (f32 tables: ~1e-7 relative),
/// and a state constraint is met up to the reference solver's tolerance
/// propagated through one step.
pub const CONSTRAINT_TOL: f64 = 1e-5;

/// Closed-loop cost of the explicit MPC against the online MPC (f64
/// modules), relative to max(1, cost): the suite's required 1e-6.
pub const F64_COST_TOL: f64 = 1e-6;

/// Closed-loop cost, f32 modules, relative: each input differs from the
/// online one by at most [`F32_LAW_TOL`] of its range, and the loop is
/// contracting, so the accumulated cost moves by the same order (less for
/// DLQR, where the input is the unconstrained optimum and its deviation
/// enters the cost quadratically).
pub const F32_COST_TOL: f64 = 1e-5;

/// A closed loop has converged when max |x_i| at the final step is below
/// this fraction of the region box's half-width.
pub const CONVERGED_FRACTION: f64 = 1e-4;

/// The Riccati iteration in [`crate::riccati`] stops when successive P
/// differ by less than this, relative to max(1, |P|): plain value iteration
/// converges linearly with the closed-loop spectral radius squared, so this
/// costs a few thousand cheap iterations at most.
pub const RICCATI_TOL: f64 = 1e-13;

/// DLQR gain of `mpcgen` against the independent iteration, relative to
/// max(1, |K|): both are converged to ~1e-13 and K is a well-conditioned
/// function of P for these problems.
pub const GAIN_TOL: f64 = 1e-9;
