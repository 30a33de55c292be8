//! The closed-loop certificate of an explicit law (`mpcgen verify
//! --closed-loop`): is the law's feasible set invariant under the closed
//! loop, and does the MPC value function decrease along it?
//!
//! The closed loop is `θ⁺ = M θ + N u(θ)` with `(M, N)` from
//! [`Problem::closed_loop_map`] and `u(θ) = F θ + g` the law of the
//! critical region that holds `θ`. Nothing here reads the model's `A` and
//! `B` directly: when the law's parameters grow (the previous input, a
//! reference), the map grows with them and this module is unchanged.
//!
//! **Invariance.** The law's feasible set is
//! `K = {θ in the region box : ∃ z, G z ≤ w + S θ}` (the region box itself
//! for a DLQR law, which has no constraints). It is convex: the projection
//! of a polyhedron, cut by the box. On a region `R` the closed loop is one
//! affine map, so the image of `R` is the convex hull of the images of
//! `R`'s vertices, and since `K` is convex the image lies in `K` exactly
//! when every vertex image does. The vertices come from the double
//! description method ([`crate::geometry::vertices_of`]; a region beyond
//! its budget, or a box of more than 12 dimensions, is
//! [`CertifyError::VertexLimit`], and a region thinner than the vertex
//! tolerance is [`CertifyError::ThinRegion`], never a region left out), and each distinct vertex image is tested twice:
//! against the box (arithmetic) and for mpQP feasibility by one LP in
//! `(z, t)`,
//!
//! ```text
//! minimise t  subject to  (G_i z − w_i − S_i θ⁺) / |(G_i, S_i)| ≤ t  for every row i,  t ≥ −cap,
//! ```
//!
//! whose optimum `t*` is the image's violation of the constraints (the
//! smallest uniform relaxation of the unit-scaled rows that makes the
//! image feasible; negative inside `K`). The LP runs for images past the
//! box too, so that the report tells exits of the law's box apart from
//! states where the MPC problem itself has no solution (it is not
//! recursively feasible). `K` is invariant when no vertex image passes
//! the box or has `t*` above their tolerances ([`BOX_TOL_REL`],
//! [`FEASIBILITY_TOL_REL`]); otherwise the worst box exit and the worst
//! infeasible image are the counterexamples, with the box side or the row
//! they violate.
//!
//! **Decrease.** At every distinct region vertex and at seeded points of
//! the box that a region holds, `V(θ⁺) ≤ V(θ) − ℓ(θ, u(θ))` is checked,
//! with `V(θ) = mpc_cost(θ, z*(θ))` from the online solve
//! ([`OnlineSolver::solve_full`]; `V` is the MPC problem's value, defined
//! wherever it is feasible, inside the box or not) and `ℓ` the stage cost
//! ([`Problem::stage_cost`]). It holds by construction only where
//! [`decrease_is_provable`] says so; otherwise the report says at how
//! many points it was checked, and a failure there is reported, not
//! judged ([`ClosedLoopReport::passed`]).
//!
//! The certificate is deterministic (regions in order, one seeded sample,
//! nothing kept between runs) and single-threaded.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

use crate::error::SolveError;
use crate::geometry::{vertices_of, Bounds, Polytope, VertexFailure};
use crate::ir::ExplicitLaw;
use crate::mpqp::Mpqp;
use crate::partition::{AffineLaw, Partition};
use crate::pipeline::Problem;
use crate::qp::active_set::{self, QpActiveSet};
use crate::qp::{QpBackend, QpStatus};
use crate::spec::Formulation;
use crate::verify::{check_deadline, Deadline, OnlineSolver, BOUNDARY_MARGIN};

/// An image coordinate may pass a side of the region box by this much,
/// relative to the problem's scale `max(1, largest |box coordinate|)`,
/// and still count as inside. Vertex coordinates carry the round-off of a
/// few double description cuts (~1e-13 relative) and the law's
/// coefficients that of their KKT solve (~1e-12): a closed loop that runs
/// along a state bound which is also a box side (the double integrator's)
/// lands a rounding step past it, which is not an excursion. Far below
/// any excursion that matters physically.
pub const BOX_TOL_REL: f64 = 1e-9;

/// An image is mpQP-feasible when the feasibility LP's violation `t*` is
/// at most this, relative to the problem's scale `max(1, largest |box
/// coordinate|)` (the region box fixes the units of θ, and the rows are
/// unit-scaled). Clarabel solves the LP to 1e-9
/// ([`crate::qp::clarabel::CLARABEL_EPS`]); images that land on the
/// boundary of `K` (a saturated law that drives a state onto its bound)
/// have `t* = 0` up to that, so two orders of margin separate them from a
/// real violation.
pub const FEASIBILITY_TOL_REL: f64 = 1e-7;

/// The feasibility LP bounds `t` below by `−DEPTH_CAP_REL · scale`, so
/// that the LP is bounded when the constraints leave `z` room in every
/// direction; an image deeper inside `K` than that reports the cap. Any
/// depth above the tolerance would do: the problem's own scale keeps the
/// LP well conditioned.
pub const DEPTH_CAP_REL: f64 = 1.0;

/// Two vertex images (or two vertices, for the decrease check) are one
/// point when their coordinates agree on a grid of this spacing (relative
/// to the scale): neighbouring regions share vertices, computed by
/// different cuts to ~1e-13, and a continuous law maps them to one image.
/// Testing one of two images this close changes a violation by far less
/// than its tolerance.
pub const SAME_POINT_REL: f64 = 1e-10;

/// The decrease `V(θ⁺) ≤ V(θ) − ℓ(θ, u)` holds at a point when the excess
/// `V(θ⁺) − V(θ) + ℓ` is at most this, relative to `max(1, V(θ))`: the
/// online solve's minimiser is accurate to ~1e-9 relative
/// ([`crate::verify::LAW_TOL_REL`] is judged with it), the law to 1e-6 of
/// the input range, and `V` is quadratic in both.
pub const DECREASE_TOL_REL: f64 = 1e-6;

/// Seeded sample points of `K` for the decrease check by default (besides
/// the region vertices): two online solves each, a fraction of a second
/// for the shipped specs.
pub const DEFAULT_DECREASE_SAMPLES: usize = 1000;

/// At most this many box points are drawn per wanted sample of `K`, so
/// that a feasible set that is a small part of its box cannot make the
/// sampling run without end (the report says how many points were found).
pub const MAX_DRAWS_PER_SAMPLE: usize = 20;

/// Why the certificate could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CertifyError {
    /// A raw mpQP spec has no closed loop ([`Problem::closed_loop_map`] is
    /// none): its parameters do not evolve.
    #[error(
        "a raw mpQP has no dynamics: the closed-loop certificate needs a model \
         (θ⁺ = M θ + N u)"
    )]
    NoDynamics,
    /// The closed-loop map, the region box and the law do not have
    /// matching dimensions.
    #[error("dimensions do not match: {0}")]
    Dimensions(String),
    /// A region has more vertices (or planes) than the vertex enumeration
    /// keeps ([`crate::geometry::VERTEX_MAX`]).
    #[error(
        "region {region} has more than {} vertices: its image cannot be checked vertex by vertex",
        crate::geometry::VERTEX_MAX
    )]
    VertexLimit {
        /// The region.
        region: usize,
    },
    /// A region is thinner than the vertex tolerance across one of its
    /// facets ([`crate::geometry::SIDE_TOL`]): its vertices are not
    /// resolved.
    #[error(
        "region {region} is thinner than {} across a facet: its vertices are not resolved",
        crate::geometry::SIDE_TOL
    )]
    ThinRegion {
        /// The region.
        region: usize,
    },
    /// An LP or online solve failed, or the time limit passed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// A critical region as the certificate reads it: `{θ : a·θ ≤ b}` over
/// its halfspaces, inside the region box, and its affine law.
#[derive(Debug, Clone)]
pub struct Region<'a> {
    /// Halfspaces `(a, b)`, unit normals, box facets left out.
    pub halfspaces: Vec<(&'a [f64], f64)>,
    /// The law `u = F θ + g` on the region.
    pub law: &'a AffineLaw,
}

/// The regions of a partition.
pub fn regions_of_partition(partition: &Partition) -> Vec<Region<'_>> {
    partition
        .regions
        .iter()
        .map(|r| Region {
            halfspaces: r.halfspaces.iter().map(|h| (h.a.as_slice(), h.b)).collect(),
            law: &r.law,
        })
        .collect()
}

/// The regions of a law's tables (a law file: `verify --law`). A region
/// whose law index or row count does not fit the tables is
/// [`CertifyError::Dimensions`] (a law file read by
/// [`crate::inspect::read_law`] has been checked for both).
pub fn regions_of_law(law: &ExplicitLaw) -> Result<Vec<Region<'_>>, CertifyError> {
    let n = law.n_x;
    law.regions
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let bad = || CertifyError::Dimensions(format!("region {i} of the law tables"));
            let l = law.laws.get(r.law).ok_or_else(bad)?;
            if n == 0 || r.a.len() != n * r.b.len() {
                return Err(bad());
            }
            Ok(Region {
                halfspaces: r.a.chunks(n).zip(r.b.iter().copied()).collect(),
                law: l,
            })
        })
        .collect()
}

/// What the certificate samples and how long it may take.
#[derive(Debug, Clone, Copy)]
pub struct CertifyOptions {
    /// Seeded points of `K` for the decrease check (besides the vertices).
    pub samples: usize,
    /// Their seed.
    pub seed: u64,
    /// Stop with [`SolveError::TimeLimit`] once this passes (read at every
    /// region and every point).
    pub deadline: Deadline,
}

impl Default for CertifyOptions {
    fn default() -> Self {
        CertifyOptions {
            samples: DEFAULT_DECREASE_SAMPLES,
            seed: 1,
            deadline: None,
        }
    }
}

/// Whether the decrease `V(θ⁺) ≤ V(θ) − ℓ(θ, u(θ))` holds by construction
/// on the whole feasible set. It does when the terminal weight is the
/// LQR's Riccati solution and the terminal state is constrained to the
/// LQR admissible set (`terminal_set`), which is positively invariant
/// under the LQR law and inside the constraints: the optimal sequence from
/// θ, shifted by one step and closed by the LQR input, is then feasible at
/// θ⁺ and costs `V(θ) − ℓ(θ, u)`. The shifted sequence must be one the
/// problem allows, so every input is free (no control horizon shorter
/// than N) and the constraints are hard (no soft rows, whose slack the
/// shift does not bound).
pub fn decrease_is_provable(problem: &Problem) -> bool {
    match &problem.spec.formulation {
        Formulation::Mpc(m) => {
            m.terminal == crate::spec::Terminal::Lqr
                && m.terminal_set == Some(crate::spec::TerminalSet::LqrAdmissible)
                && m.control_horizon == m.horizon
                && m.soft.is_none()
                && !problem.is_dlqr()
        }
        Formulation::Mpqp(_) => false,
    }
}

/// The whole certificate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoopReport {
    /// Invariance of the feasible set.
    pub invariance: InvarianceReport,
    /// Decrease of the value function; none for a law without an MPC
    /// value function (DLQR).
    pub decrease: Option<DecreaseReport>,
    /// Wall-clock seconds of the certificate.
    pub seconds: f64,
    /// Of which the invariance part.
    pub invariance_seconds: f64,
}

impl ClosedLoopReport {
    /// Whether the certificate holds: the feasible set is invariant, and
    /// no checked point contradicts a decrease that is provable
    /// ([`decrease_is_provable`]). A decrease that is not provable and
    /// fails at a sampled point is reported, not judged: without a
    /// terminal set it is not expected on all of `K`.
    pub fn passed(&self) -> bool {
        self.failure().is_none()
    }

    /// Why the certificate fails, in a sentence (none when it holds).
    pub fn failure(&self) -> Option<String> {
        let inv = &self.invariance;
        if !inv.invariant {
            return Some(format!(
                "the law's feasible set is not invariant under the closed loop ({} of {} \
                 regions map partly outside it)",
                inv.violating_regions, inv.regions
            ));
        }
        match &self.decrease {
            Some(d) if d.provable && d.violations > 0 => Some(format!(
                "the value function does not decrease by the stage cost at {} of {} points, \
                 although the terminal set makes it provable",
                d.violations, d.points
            )),
            _ => None,
        }
    }
}

/// Which set the images are checked against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FeasibleSet {
    /// The region box (a DLQR law has no constraints).
    RegionBox,
    /// The points of the region box where the mpQP is feasible.
    MpqpFeasible,
}

/// The invariance part of the certificate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InvarianceReport {
    /// The set `K` checked.
    pub feasible_set: FeasibleSet,
    /// Whether every region's image lies in `K` (to the tolerances).
    pub invariant: bool,
    /// Regions checked.
    pub regions: usize,
    /// Region vertices checked (a vertex shared by regions counts once per
    /// region).
    pub vertices: usize,
    /// Distinct vertex images tested ([`SAME_POINT_REL`]).
    pub distinct_images: usize,
    /// Feasibility LPs solved (one per distinct image, none for DLQR).
    pub lps: usize,
    /// Regions with a vertex image outside `K`.
    pub violating_regions: usize,
    /// Region vertices whose image is outside `K`.
    pub violating_vertices: usize,
    /// Of those, vertices whose image passes the region box.
    pub box_exits: usize,
    /// Of those, vertices whose image is infeasible for the MPC problem
    /// (the mpQP has no `z` there, inside the box or not): where the MPC
    /// problem itself is not recursively feasible. A vertex may count
    /// here and in [`InvarianceReport::box_exits`].
    pub infeasible_images: usize,
    /// The largest violation over all vertex images, in the units of θ:
    /// the larger of how far past the box the image is and the
    /// feasibility LP's `t*`. Negative when every image lies inside, by
    /// at least that much.
    pub worst_violation: f64,
    /// The largest box violation (how far past a side; negative: inside).
    pub worst_box_violation: f64,
    /// The largest feasibility LP violation `t*` (none for DLQR).
    pub worst_constraint_violation: Option<f64>,
    /// The box tolerance in the units of θ ([`BOX_TOL_REL`]).
    pub box_tolerance: f64,
    /// The feasibility tolerance in the units of θ ([`FEASIBILITY_TOL_REL`]).
    pub feasibility_tolerance: f64,
    /// Vertices whose image is outside `K`, worst first: the worst box
    /// exit and the worst infeasible image, each when there is one. The
    /// first is the certificate's counterexample.
    pub counterexamples: Vec<Counterexample>,
}

impl InvarianceReport {
    /// The counterexample: the vertex whose image is farthest outside `K`.
    pub fn counterexample(&self) -> Option<&Counterexample> {
        self.counterexamples.first()
    }
}

/// A state whose successor leaves the feasible set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Counterexample {
    /// The region that holds the state (its vertex).
    pub region: usize,
    /// The state θ.
    pub state: Vec<f64>,
    /// The law's output u(θ).
    pub input: Vec<f64>,
    /// The successor θ⁺ = M θ + N u(θ).
    pub image: Vec<f64>,
    /// How far θ⁺ is outside `K` (as [`InvarianceReport::worst_violation`]).
    pub violation: f64,
    /// What θ⁺ violates.
    pub violated: Violated,
}

/// Which side of the box is passed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// `θ_j ≥ lo_j`.
    Lower,
    /// `θ_j ≤ hi_j`.
    Upper,
}

/// What a successor violates.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violated {
    /// A side of the region box.
    RegionBox {
        /// The coordinate of θ.
        coordinate: usize,
        /// Which side.
        side: Side,
        /// The side's bound.
        bound: f64,
    },
    /// The mpQP constraints: no `z` satisfies `G z ≤ w + S θ⁺`.
    Constraint {
        /// The row of `G z ≤ w + S θ` with the largest scaled residual at
        /// the feasibility LP's optimum.
        row: usize,
        /// What the row is, in the spec's terms where it can tell.
        description: String,
        /// Whether the exact active-set QP solve (independent of the LP)
        /// also finds the successor's QP infeasible, by a Farkas
        /// certificate.
        exact_solve_infeasible: bool,
    },
}

/// The decrease part of the certificate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecreaseReport {
    /// Whether decrease holds by construction ([`decrease_is_provable`]).
    pub provable: bool,
    /// Points checked (distinct vertices plus samples).
    pub points: usize,
    /// Of which region vertices.
    pub vertices: usize,
    /// Of which seeded samples of `K`.
    pub samples: usize,
    /// Points where the online solve found θ infeasible (on the boundary of
    /// `K` to round-off) and that were left out.
    pub skipped: usize,
    /// Points whose successor is infeasible for the online solve (even
    /// with its constraints relaxed by [`BOUNDARY_MARGIN`]): `V(θ⁺)` is
    /// infinite there, an invariance failure rather than a decrease one.
    pub successors_outside: usize,
    /// Points where the excess is above the tolerance.
    pub violations: usize,
    /// The largest excess `(V(θ⁺) − V(θ) + ℓ) / max(1, V(θ))` over the
    /// points with a feasible successor (negative: V decreases by more
    /// than ℓ everywhere).
    pub worst_excess: f64,
    /// [`DECREASE_TOL_REL`].
    pub tolerance: f64,
    /// The point of the worst excess, when above the tolerance.
    pub counterexample: Option<DecreaseCounterexample>,
}

/// A state where the value function does not decrease by the stage cost.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecreaseCounterexample {
    /// The state θ.
    pub state: Vec<f64>,
    /// The law's output u(θ).
    pub input: Vec<f64>,
    /// The successor θ⁺.
    pub image: Vec<f64>,
    /// V(θ).
    pub value: f64,
    /// V(θ⁺).
    pub successor_value: f64,
    /// ℓ(θ, u).
    pub stage_cost: f64,
    /// The relative excess (as [`DecreaseReport::worst_excess`]).
    pub excess: f64,
}

/// The closed loop and the set it is checked against.
struct Loop<'a> {
    m: DMatrix<f64>,
    n: DMatrix<f64>,
    /// The region box.
    region: &'a Bounds,
    /// `max(1, largest |box coordinate|)`.
    scale: f64,
}

impl Loop<'_> {
    fn successor(&self, theta: &[f64], u: &[f64]) -> Vec<f64> {
        let x =
            &self.m * DVector::from_column_slice(theta) + &self.n * DVector::from_column_slice(u);
        x.iter().copied().collect()
    }

    fn key(&self, p: &[f64]) -> Vec<i64> {
        let q = SAME_POINT_REL * self.scale;
        // `as` saturates (and maps NaN to 0): no panic on any value.
        p.iter().map(|x| (x / q).round() as i64).collect()
    }

    /// The largest box violation of `p` (how far past a side; negative
    /// inside) and that side.
    fn box_violation(&self, p: &[f64]) -> (f64, Violated) {
        let mut worst = (
            f64::NEG_INFINITY,
            Violated::RegionBox {
                coordinate: 0,
                side: Side::Upper,
                bound: self.region.hi.first().copied().unwrap_or(0.0),
            },
        );
        for (j, &x) in p.iter().enumerate() {
            for (v, side, bound) in [
                (x - self.region.hi[j], Side::Upper, self.region.hi[j]),
                (self.region.lo[j] - x, Side::Lower, self.region.lo[j]),
            ] {
                let v = if v.is_nan() { f64::INFINITY } else { v };
                if v > worst.0 {
                    worst = (
                        v,
                        Violated::RegionBox {
                            coordinate: j,
                            side,
                            bound,
                        },
                    );
                }
            }
        }
        worst
    }
}

/// The feasibility LP of [`Loop`]'s mpQP (module docs).
struct FeasibilityLp<'a> {
    mp: &'a Mpqp,
    /// The LP's rows over `(z, t)`: each mpQP row scaled by `1/|(G_i, S_i)|`
    /// with `−1` on `t`, then `−t ≤ cap`.
    a: DMatrix<f64>,
    /// The mpQP rows kept (those with a non-zero `(G_i, S_i)`) and their
    /// norms.
    rows: Vec<(usize, f64)>,
    cap: f64,
    backend: crate::qp::clarabel::ClarabelBackend,
    lps: usize,
}

impl<'a> FeasibilityLp<'a> {
    fn new(mp: &'a Mpqp, scale: f64) -> Self {
        let nz = mp.n_z();
        let rows: Vec<(usize, f64)> = (0..mp.n_constraints())
            .filter_map(|i| {
                let norm = (mp.g.row(i).norm_squared() + mp.s.row(i).norm_squared()).sqrt();
                (norm > 0.0 && norm.is_finite()).then_some((i, norm))
            })
            .collect();
        let mut a = DMatrix::zeros(rows.len() + 1, nz + 1);
        for (k, &(i, norm)) in rows.iter().enumerate() {
            for j in 0..nz {
                a[(k, j)] = mp.g[(i, j)] / norm;
            }
            a[(k, nz)] = -1.0;
        }
        a[(rows.len(), nz)] = -1.0;
        FeasibilityLp {
            mp,
            a,
            rows,
            cap: DEPTH_CAP_REL * scale,
            backend: crate::qp::default_backend(),
            lps: 0,
        }
    }

    /// The violation `t*` at `theta` and the row with the largest scaled
    /// residual at the LP's optimum.
    fn violation(&mut self, theta: &[f64]) -> Result<(f64, usize), SolveError> {
        let nz = self.mp.n_z();
        let (_, rhs) = self.mp.qp_at(theta);
        let mut b: Vec<f64> = self.rows.iter().map(|&(i, norm)| rhs[i] / norm).collect();
        b.push(self.cap);
        let mut q = vec![0.0; nz + 1];
        q[nz] = 1.0;
        self.lps += 1;
        let sol = self.backend.solve(None, &q, &self.a, &b)?;
        if sol.status != QpStatus::Optimal {
            return Err(SolveError::Numerical(format!(
                "the closed-loop feasibility LP is {:?} (it is feasible and bounded by construction)",
                sol.status
            )));
        }
        let z = DVector::from_column_slice(&sol.x[..nz]);
        let gz = &self.mp.g * &z;
        let row = self
            .rows
            .iter()
            .map(|&(i, norm)| (i, (gz[i] - rhs[i]) / norm))
            .fold((0, f64::NEG_INFINITY), |best, (i, r)| {
                if r > best.1 {
                    (i, r)
                } else {
                    best
                }
            })
            .0;
        Ok((sol.x[nz], row))
    }
}

/// What row `i` of the mpQP is, in the spec's terms where the row alone
/// tells: a bound on one decision variable that does not depend on θ is
/// an input bound of an MPC spec (`u_k[j]`).
fn describe_row(problem: &Problem, mp: &Mpqp, i: usize) -> String {
    let g = mp.g.row(i);
    let theta_free = mp.s.row(i).iter().all(|v| *v == 0.0);
    let nonzero: Vec<usize> = (0..g.len()).filter(|&j| g[j] != 0.0).collect();
    match (theta_free, nonzero.as_slice()) {
        (true, &[c]) => {
            let bound = mp.w[i] / g[c];
            let op = if g[c] > 0.0 { "<=" } else { ">=" };
            match &problem.spec.formulation {
                Formulation::Mpc(m) if c < m.control_horizon * m.n_u() => {
                    let nu = m.n_u().max(1);
                    format!(
                        "bound z[{c}] {op} {bound} (the input u_{}[{}] of z = (u_0, …, u_Nc-1))",
                        c / nu,
                        c % nu
                    )
                }
                Formulation::Mpc(_) => {
                    format!("bound z[{c}] {op} {bound} (the soft constraints' slack ε)")
                }
                Formulation::Mpqp(_) => format!("bound z[{c}] {op} {bound}"),
            }
        }
        (true, _) => format!("row {i} of G z <= w (independent of θ)"),
        (false, _) => format!(
            "row {i} of G z <= w + S θ (depends on θ: a state bound of the prediction \
             or a mixed constraint)"
        ),
    }
}

/// The verdict on one distinct image.
#[derive(Clone)]
struct Verdict {
    /// How far past the box (negative inside) and the side.
    box_violation: (f64, Violated),
    /// The feasibility LP's `t*` and its worst row (none without an mpQP).
    infeasibility: Option<(f64, usize)>,
}

/// The closed-loop certificate of the law given by `regions` (module
/// docs): invariance of its feasible set and, for an MPC law, the
/// decrease of the value function.
pub fn certify(
    problem: &Problem,
    regions: &[Region<'_>],
    opts: &CertifyOptions,
) -> Result<ClosedLoopReport, CertifyError> {
    let start = std::time::Instant::now();
    let (m, n) = problem.closed_loop_map().ok_or(CertifyError::NoDynamics)?;
    let region = &problem.spec.region;
    let dim = region.lo.len();
    let n_u = n.ncols();
    if m.shape() != (dim, dim) || n.nrows() != dim {
        return Err(CertifyError::Dimensions(format!(
            "the closed loop is {}×{} and {}×{}, the region box has {dim} coordinates",
            m.nrows(),
            m.ncols(),
            n.nrows(),
            n.ncols()
        )));
    }
    if let Some(mp) = problem.mpqp() {
        if mp.n_theta() != dim || mp.s.ncols() != dim {
            return Err(CertifyError::Dimensions(format!(
                "the mpQP has {} parameters, the region box {dim}",
                mp.n_theta()
            )));
        }
    }
    for (i, r) in regions.iter().enumerate() {
        if r.law.g.len() != n_u
            || r.law.f.len() != n_u * dim
            || r.halfspaces.iter().any(|(a, _)| a.len() != dim)
        {
            return Err(CertifyError::Dimensions(format!(
                "region {i} does not have {dim} parameters and {n_u} outputs"
            )));
        }
    }
    let scale = region
        .lo
        .iter()
        .chain(&region.hi)
        .map(|v| v.abs())
        .fold(1.0, f64::max);
    let lp_loop = Loop {
        m,
        n,
        region,
        scale,
    };
    let (invariance, vertices) = invariance(problem, &lp_loop, regions, opts.deadline)?;
    let invariance_seconds = start.elapsed().as_secs_f64();
    let decrease = decrease(problem, &lp_loop, regions, vertices, opts)?;
    Ok(ClosedLoopReport {
        invariance,
        decrease,
        seconds: start.elapsed().as_secs_f64(),
        invariance_seconds,
    })
}

/// The vertices of region `r` inside the box.
fn region_vertices(cl: &Loop<'_>, r: &Region<'_>, index: usize) -> Result<Polytope, CertifyError> {
    vertices_of(cl.region, r.halfspaces.iter().copied()).map_err(|e| match e {
        VertexFailure::TooMany => CertifyError::VertexLimit { region: index },
        VertexFailure::Thin => CertifyError::ThinRegion { region: index },
    })
}

/// A point of `K` and the region that holds it.
type Held = (Vec<f64>, usize);

/// The invariance part, and the distinct region vertices (each with the
/// first region that has it) for the decrease check.
fn invariance(
    problem: &Problem,
    cl: &Loop<'_>,
    regions: &[Region<'_>],
    deadline: Deadline,
) -> Result<(InvarianceReport, Vec<Held>), CertifyError> {
    let mut vertex_points: Vec<Held> = Vec::new();
    let mut seen_vertices = std::collections::HashSet::new();
    let mut lp = problem.mpqp().map(|mp| FeasibilityLp::new(mp, cl.scale));
    let feasibility_tolerance = FEASIBILITY_TOL_REL * cl.scale;
    let box_tolerance = BOX_TOL_REL * cl.scale;
    let mut seen: HashMap<Vec<i64>, Verdict> = HashMap::new();
    let mut rep = InvarianceReport {
        feasible_set: if lp.is_some() {
            FeasibleSet::MpqpFeasible
        } else {
            FeasibleSet::RegionBox
        },
        invariant: true,
        regions: regions.len(),
        vertices: 0,
        distinct_images: 0,
        lps: 0,
        violating_regions: 0,
        violating_vertices: 0,
        box_exits: 0,
        infeasible_images: 0,
        worst_violation: f64::NEG_INFINITY,
        worst_box_violation: f64::NEG_INFINITY,
        worst_constraint_violation: None,
        box_tolerance,
        feasibility_tolerance,
        counterexamples: Vec::new(),
    };
    // The worst box exit and the worst infeasible image (the first of
    // equals: deterministic).
    let mut worst_box: Option<Counterexample> = None;
    let mut worst_infeasible: Option<Counterexample> = None;
    for (ri, r) in regions.iter().enumerate() {
        check_deadline(deadline, regions.len())?;
        let verts = region_vertices(cl, r, ri)?;
        let mut region_violates = false;
        for vi in 0..verts.len() {
            let theta = verts.vertex(vi);
            if seen_vertices.insert(cl.key(theta)) {
                vertex_points.push((theta.to_vec(), ri));
            }
            let u = r.law.apply(theta);
            let image = cl.successor(theta, &u);
            rep.vertices += 1;
            let key = cl.key(&image);
            let verdict = match seen.get(&key) {
                Some(v) => v.clone(),
                None => {
                    let v = Verdict {
                        box_violation: cl.box_violation(&image),
                        // Every image gets the LP, inside the box or not,
                        // so that the report tells the MPC problem's own
                        // recursive feasibility from exits of the box.
                        infeasibility: match lp.as_mut() {
                            Some(lp) => Some(lp.violation(&image)?),
                            None => None,
                        },
                    };
                    seen.insert(key, v.clone());
                    v
                }
            };
            let example = |violation: f64, violated: Violated| Counterexample {
                region: ri,
                state: theta.to_vec(),
                input: u.clone(),
                image: image.clone(),
                violation,
                violated,
            };
            let (bv, side) = &verdict.box_violation;
            rep.worst_box_violation = rep.worst_box_violation.max(*bv);
            rep.worst_violation = rep.worst_violation.max(*bv);
            let exits = *bv > box_tolerance;
            if exits {
                rep.box_exits += 1;
                if worse(&worst_box, *bv) {
                    worst_box = Some(example(*bv, side.clone()));
                }
            }
            let mut infeasible = false;
            if let Some((t, row)) = verdict.infeasibility {
                rep.worst_constraint_violation =
                    Some(rep.worst_constraint_violation.map_or(t, |w: f64| w.max(t)));
                rep.worst_violation = rep.worst_violation.max(t);
                infeasible = t > feasibility_tolerance;
                if infeasible {
                    rep.infeasible_images += 1;
                    if worse(&worst_infeasible, t) {
                        let violated = Violated::Constraint {
                            row,
                            description: String::new(),
                            exact_solve_infeasible: false,
                        };
                        worst_infeasible = Some(example(t, violated));
                    }
                }
            }
            if exits || infeasible {
                rep.violating_vertices += 1;
                region_violates = true;
            }
        }
        if region_violates {
            rep.violating_regions += 1;
        }
    }
    rep.invariant = rep.violating_vertices == 0;
    rep.distinct_images = seen.len();
    rep.lps = lp.as_ref().map_or(0, |lp| lp.lps);
    // No vertex at all (no region, or only empty ones): nothing violates.
    if !rep.worst_violation.is_finite() && rep.vertices == 0 {
        rep.worst_violation = 0.0;
        rep.worst_box_violation = 0.0;
    }
    // Name the violated row, and ask the exact active-set solve (a Farkas
    // certificate, independent of the LP) whether it agrees.
    if let (Some(cx), Some(mp)) = (worst_infeasible.as_mut(), problem.mpqp()) {
        if let Violated::Constraint {
            row,
            description,
            exact_solve_infeasible,
        } = &mut cx.violated
        {
            *description = describe_row(problem, mp, *row);
            let (lin, rhs) = mp.qp_at(&cx.image);
            *exact_solve_infeasible = matches!(
                active_set::solve_qp(&mp.h, &lin, &mp.g, &rhs),
                Some(QpActiveSet::Infeasible)
            );
        }
    }
    rep.counterexamples = worst_box.into_iter().chain(worst_infeasible).collect();
    // Worst first; a stable sort keeps the box exit first on a tie.
    rep.counterexamples
        .sort_by(|a, b| b.violation.total_cmp(&a.violation));
    Ok((rep, vertex_points))
}

/// Whether a violation of `v` is worse than the counterexample kept so
/// far (none kept: yes).
fn worse(kept: &Option<Counterexample>, v: f64) -> bool {
    kept.as_ref().is_none_or(|c| v > c.violation)
}

/// The online minimiser at θ, or with the constraints relaxed by
/// [`BOUNDARY_MARGIN`] when θ is on the boundary of `K` to round-off.
fn solve_near(
    online: &mut OnlineSolver<'_>,
    theta: &[f64],
) -> Result<Option<Vec<f64>>, SolveError> {
    match online.solve_full(theta)? {
        Some(z) => Ok(Some(z)),
        None => online.solve_full_tightened(theta, -BOUNDARY_MARGIN),
    }
}

/// The decrease part at the distinct region vertices `vertices` and at the
/// seeded samples of `K`; none without an MPC value function.
fn decrease(
    problem: &Problem,
    cl: &Loop<'_>,
    regions: &[Region<'_>],
    vertices: Vec<Held>,
    opts: &CertifyOptions,
) -> Result<Option<DecreaseReport>, CertifyError> {
    let Some(mp) = problem.mpqp() else {
        return Ok(None);
    };
    // The stage cost exists exactly where the value function does (an MPC
    // spec; not DLQR, not a raw mpQP).
    if problem
        .stage_cost(&vec![0.0; cl.region.lo.len()], &vec![0.0; cl.n.ncols()])
        .is_none()
    {
        return Ok(None);
    }
    let mut check = DecreaseCheck {
        problem,
        cl,
        online: OnlineSolver::new(mp),
        rep: DecreaseReport {
            provable: decrease_is_provable(problem),
            points: 0,
            vertices: vertices.len(),
            samples: 0,
            skipped: 0,
            successors_outside: 0,
            violations: 0,
            worst_excess: f64::NEG_INFINITY,
            tolerance: DECREASE_TOL_REL,
            counterexample: None,
        },
    };
    for (theta, ri) in &vertices {
        check_deadline(opts.deadline, regions.len())?;
        check.point(theta, regions[*ri].law)?;
    }
    // The samples are drawn and checked one at a time (none kept), the
    // clock read at every draw: a huge `samples` ends at the time limit.
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    for _ in 0..opts.samples.saturating_mul(MAX_DRAWS_PER_SAMPLE) {
        if check.rep.samples == opts.samples {
            break;
        }
        check_deadline(opts.deadline, regions.len())?;
        let x: Vec<f64> = cl
            .region
            .lo
            .iter()
            .zip(&cl.region.hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        let holder = regions.iter().find(|r| {
            r.halfspaces
                .iter()
                .all(|(a, b)| b - crate::geometry::dot(a, &x) >= -crate::tol::POINT_IN_REGION)
        });
        if let Some(r) = holder {
            check.rep.samples += 1;
            check.point(&x, r.law)?;
        }
    }
    let mut rep = check.rep;
    if !rep.worst_excess.is_finite() {
        rep.worst_excess = 0.0;
    }
    Ok(Some(rep))
}

/// The decrease check as it goes: the online solver and the report.
struct DecreaseCheck<'a> {
    problem: &'a Problem,
    cl: &'a Loop<'a>,
    online: OnlineSolver<'a>,
    rep: DecreaseReport,
}

impl DecreaseCheck<'_> {
    /// Checks the decrease at `theta`, where `law` is the law.
    fn point(&mut self, theta: &[f64], law: &AffineLaw) -> Result<(), SolveError> {
        let rep = &mut self.rep;
        rep.points += 1;
        let Some(z) = solve_near(&mut self.online, theta)? else {
            rep.skipped += 1;
            return Ok(());
        };
        let u = law.apply(theta);
        let image = self.cl.successor(theta, &u);
        let Some(z_next) = solve_near(&mut self.online, &image)? else {
            rep.successors_outside += 1;
            return Ok(());
        };
        let (Some(v), Some(v_next), Some(l)) = (
            self.problem.mpc_cost(theta, &z),
            self.problem.mpc_cost(&image, &z_next),
            self.problem.stage_cost(theta, &u),
        ) else {
            rep.skipped += 1;
            return Ok(());
        };
        let excess = (v_next - v + l) / v.max(1.0);
        if excess > DECREASE_TOL_REL {
            rep.violations += 1;
        }
        if excess > rep.worst_excess {
            rep.worst_excess = excess;
            rep.counterexample = (excess > DECREASE_TOL_REL).then(|| DecreaseCounterexample {
                state: theta.to_vec(),
                input: u,
                image,
                value: v,
                successor_value: v_next,
                stage_cost: l,
                excess,
            });
        }
        Ok(())
    }
}

/// The key column of `mpcgen inspect`'s table (its longest key,
/// "control() worst case").
const INSPECT_KEY_WIDTH: usize = 20;

/// Vectors as the report prints them: four decimals.
fn fmt_vec(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
    format!("[{}]", items.join(", "))
}

/// The certificate of law `name` as an aligned two-column table, in the
/// style of `mpcgen inspect`.
pub fn render_table(name: &str, r: &ClosedLoopReport) -> String {
    let inv = &r.invariance;
    let mut rows: Vec<(&str, String)> = vec![
        ("closed loop", format!("{name}: θ⁺ = M θ + N u(θ)")),
        (
            "feasible set K",
            match inv.feasible_set {
                FeasibleSet::RegionBox => "the region box (the law has no constraints)".into(),
                FeasibleSet::MpqpFeasible => {
                    "the points of the region box where the MPC problem is feasible".into()
                }
            },
        ),
        (
            "invariance",
            if inv.invariant {
                "K is invariant: every region's image lies in K".into()
            } else {
                format!(
                    "NOT invariant: {} of {} regions map partly outside K ({} of {} vertices)",
                    inv.violating_regions, inv.regions, inv.violating_vertices, inv.vertices
                )
            },
        ),
        (
            "checked",
            format!(
                "{} regions, {} vertices, {} distinct images, {} LPs",
                inv.regions, inv.vertices, inv.distinct_images, inv.lps
            ),
        ),
        (
            "worst violation",
            format!(
                "{:.3e} (tolerances: box {:.0e}, constraints {:.0e}; negative: inside)",
                inv.worst_violation, inv.box_tolerance, inv.feasibility_tolerance
            ),
        ),
    ];
    rows.push((
        "breakdown",
        match inv.worst_constraint_violation {
            Some(c) => format!(
                "{} vertex images pass the box (worst {:.3e}), {} are infeasible for the MPC \
                 problem (worst t* {:.3e})",
                inv.box_exits, inv.worst_box_violation, inv.infeasible_images, c
            ),
            None => format!(
                "{} vertex images pass the box (worst {:.3e})",
                inv.box_exits, inv.worst_box_violation
            ),
        },
    ));
    for cx in &inv.counterexamples {
        let what = match &cx.violated {
            Violated::RegionBox {
                coordinate,
                side,
                bound,
            } => format!(
                "passes the region box: θ[{coordinate}] {} {bound}",
                match side {
                    Side::Lower => ">=",
                    Side::Upper => "<=",
                }
            ),
            Violated::Constraint {
                description,
                exact_solve_infeasible,
                ..
            } => format!(
                "is infeasible for the MPC problem (worst: {description}; exact solve {})",
                if *exact_solve_infeasible {
                    "agrees: infeasible"
                } else {
                    "does not confirm"
                }
            ),
        };
        rows.push((
            "counterexample",
            format!(
                "θ = {} (vertex of region {}), u = {}, θ⁺ = {} {what} (violation {:.3e})",
                fmt_vec(&cx.state),
                cx.region,
                fmt_vec(&cx.input),
                fmt_vec(&cx.image),
                cx.violation
            ),
        ));
    }
    match &r.decrease {
        None => rows.push((
            "cost decrease",
            "not checked: the law has no MPC value function (DLQR)".into(),
        )),
        Some(d) => {
            let how = if d.provable {
                "guaranteed by construction (LQR terminal weight and terminal set)"
            } else {
                "not guaranteed (no terminal set): checked"
            };
            rows.push((
                "cost decrease",
                format!(
                    "{how} at {} points ({} vertices, {} samples of K)",
                    d.points, d.vertices, d.samples
                ),
            ));
            rows.push((
                "V(θ⁺) - V(θ) + ℓ",
                format!(
                    "{} at {} points, worst {:.3e} of max(1, V) (tolerance {:.0e}); {} \
                     successors infeasible online, {} points skipped",
                    if d.violations == 0 {
                        "<= tolerance"
                    } else {
                        "above tolerance"
                    },
                    if d.violations == 0 {
                        d.points.saturating_sub(d.skipped + d.successors_outside)
                    } else {
                        d.violations
                    },
                    d.worst_excess,
                    d.tolerance,
                    d.successors_outside,
                    d.skipped
                ),
            ));
            if let Some(cx) = &d.counterexample {
                rows.push((
                    "counterexample",
                    format!(
                        "θ = {}, u = {}, θ⁺ = {}: V(θ) = {:.6e}, V(θ⁺) = {:.6e}, ℓ = {:.6e}",
                        fmt_vec(&cx.state),
                        fmt_vec(&cx.input),
                        fmt_vec(&cx.image),
                        cx.value,
                        cx.successor_value,
                        cx.stage_cost
                    ),
                ));
            }
        }
    }
    rows.push((
        "result",
        if r.passed() {
            "passed".into()
        } else {
            "FAILED".into()
        },
    ));
    rows.push((
        "time",
        format!(
            "{:.2} s ({:.2} s invariance, {:.2} s decrease)",
            r.seconds,
            r.invariance_seconds,
            r.seconds - r.invariance_seconds
        ),
    ));
    // At least as wide as `mpcgen inspect`'s key column, so that the two
    // tables line up when `inspect --closed-loop` prints both.
    let width = rows
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0)
        .max(INSPECT_KEY_WIDTH);
    rows.iter()
        .map(|(k, v)| {
            let pad = width - k.chars().count();
            format!("{k}{}  {v}\n", " ".repeat(pad))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{self, SolveOptions};

    /// The golden ratio φ = (1 + √5)/2: with a = 2, b = 1, Q = R = 1 the
    /// Riccati solution is P = 2 + √5 (P² − 4P − 1 = 0), and the LQR input
    /// of the one-step problem is u = −2P/(1 + P) x = −φ x.
    fn phi() -> f64 {
        (1.0 + 5f64.sqrt()) / 2.0
    }

    /// x⁺ = 2x + u, |u| ≤ 1, |x_1| ≤ `x_bound`, horizon 1, Q = R = 1, the
    /// LQR terminal weight, over the box `[-half_box, half_box]`.
    fn scalar(x_bound: f64, half_box: f64) -> Problem {
        let text = format!(
            r#"{{"format": 1, "name": "scalar_unstable",
              "model": {{"discrete": {{"a": [[2.0]], "b": [[1.0]]}}}},
              "horizon": 1,
              "weights": {{"q": [1.0], "r": [1.0], "terminal": "lqr"}},
              "constraints": {{"u_min": [-1.0], "u_max": [1.0],
                              "x_min": [-{x_bound}], "x_max": [{x_bound}]}},
              "region": {{"x_min": [-{half_box}], "x_max": [{half_box}]}},
              "codegen": {{"float": "f64"}}}}"#
        );
        let spec = crate::spec::parse("scalar.json", text.as_bytes()).expect("spec");
        pipeline::problem_of(spec).expect("problem")
    }

    fn certificate(problem: &Problem, samples: usize) -> ClosedLoopReport {
        let partition = pipeline::solve(problem, &SolveOptions::default(), None).expect("solves");
        let opts = CertifyOptions {
            samples,
            ..CertifyOptions::default()
        };
        certify(problem, &regions_of_partition(&partition), &opts).expect("certifies")
    }

    /// |x_1| ≤ 3 over the box [-5, 5]. By hand: K = {x : ∃|u| ≤ 1,
    /// |2x + u| ≤ 3} = [-2, 2]. The law is u = −φx for |x| ≤ 1/φ and
    /// u = ∓1 beyond (the state bound is inactive there: 2·2 − 1 = 3), so
    /// three regions with the vertices ±2, ±1/φ (each inner one twice).
    /// For x > 1.5 the successor 2x − 1 leaves K; the worst vertex is
    /// x = ±2 with x⁺ = ±3. There the feasibility LP over (u, t) with the
    /// rows u − 1, −u − 1, (u + 3)/√5, (−u − 9)/√5 ≤ t (the state rows
    /// scaled by |(1, −2)| = √5) balances −u − 1 = (u + 3)/√5 at u = −φ:
    /// t* = φ − 1.
    #[test]
    fn unstable_scalar_with_a_loose_state_bound_is_not_invariant() {
        let p = scalar(3.0, 5.0);
        let rep = certificate(&p, 50);
        let inv = &rep.invariance;
        assert_eq!(inv.feasible_set, FeasibleSet::MpqpFeasible);
        assert!(!inv.invariant);
        assert_eq!(inv.regions, 3, "{inv:?}");
        assert_eq!(inv.vertices, 6, "{inv:?}");
        assert_eq!(inv.violating_vertices, 2, "{inv:?}");
        assert_eq!(inv.violating_regions, 2, "{inv:?}");
        assert_eq!(inv.box_exits, 0);
        assert_eq!(inv.infeasible_images, 2);
        // The images stay inside the box: the farthest, ±3, is 2 from its side.
        assert!((inv.worst_box_violation + 2.0).abs() < 1e-9, "{inv:?}");
        let cx = inv.counterexample().expect("a counterexample");
        assert!((cx.state[0].abs() - 2.0).abs() < 1e-9, "{cx:?}");
        assert!((cx.input[0] + cx.state[0].signum()).abs() < 1e-9, "{cx:?}");
        assert!((cx.image[0].abs() - 3.0).abs() < 1e-9, "{cx:?}");
        assert!((cx.violation - (phi() - 1.0)).abs() < 1e-6, "{cx:?}");
        assert!((inv.worst_violation - (phi() - 1.0)).abs() < 1e-6);
        match &cx.violated {
            Violated::Constraint {
                exact_solve_infeasible,
                description,
                ..
            } => {
                assert!(exact_solve_infeasible, "{cx:?}");
                assert!(description.contains("depends on θ"), "{description}");
            }
            other => panic!("expected a constraint, got {other:?}"),
        }
        assert!(!rep.passed());
    }

    /// |x_1| ≤ 1 over the box [-2, 2]: K = {x : ∃|u| ≤ 1, |2x + u| ≤ 1} =
    /// [-1, 1], and every successor satisfies |x⁺| ≤ 1 by the state bound
    /// itself, so K is invariant. The vertices ±1 map onto themselves
    /// (u = ∓1: 2 − 1 = 1), on the boundary of K, where the feasibility LP
    /// finds t* = 0.
    ///
    /// Decrease: on |x| ≤ 1/φ the law is the LQR law and V(x) = P x², so
    /// V(x⁺) − V(x) + ℓ = 0 there; at the fixed point x = 1 (u = −1),
    /// V(1) = 1 + 1 + P = 4 + √5 and the excess is ℓ = 2, relative
    /// 2/(4 + √5), the largest over K (the excess V(x⁺) − P x⁺² grows with
    /// x⁺ from 0 at x⁺ = 1/φ to 2 at x⁺ = 1, faster than V grows).
    #[test]
    fn unstable_scalar_with_a_tight_state_bound_is_invariant() {
        let p = scalar(1.0, 2.0);
        let rep = certificate(&p, 200);
        let inv = &rep.invariance;
        assert!(inv.invariant, "{inv:?}");
        assert_eq!(inv.regions, 3, "{inv:?}");
        assert_eq!(inv.vertices, 6, "{inv:?}");
        assert_eq!(inv.violating_vertices, 0);
        assert!(inv.counterexamples.is_empty());
        let worst = inv.worst_constraint_violation.expect("an mpQP");
        assert!(worst.abs() < 1e-8, "t* at x = ±1: {worst}");
        // The successors ±1 are 1 from the box sides ±2.
        assert!((inv.worst_box_violation + 1.0).abs() < 1e-9, "{inv:?}");
        assert!(rep.passed());

        let d = rep.decrease.as_ref().expect("an MPC value function");
        assert!(!d.provable);
        // The distinct vertices ±1, ±1/φ and the samples.
        assert_eq!(d.vertices, 4, "{d:?}");
        assert_eq!(d.samples, 200, "{d:?}");
        assert_eq!(d.successors_outside, 0, "{d:?}");
        let cx = d
            .counterexample
            .as_ref()
            .expect("decrease fails near x = ±1");
        let expected = 2.0 / (4.0 + 5f64.sqrt());
        assert!((cx.state[0].abs() - 1.0).abs() < 1e-9, "{cx:?}");
        assert!((cx.excess - expected).abs() < 1e-6, "{cx:?}");
        assert!((cx.value - (4.0 + 5f64.sqrt())).abs() < 1e-6, "{cx:?}");
        assert!((cx.stage_cost - 2.0).abs() < 1e-9, "{cx:?}");
        assert!((d.worst_excess - expected).abs() < 1e-6);
        // Where |x| ≤ 1/φ and |x⁺| ≤ 1/φ the decrease is an equality, so
        // some points meet it.
        assert!(d.violations < d.points, "{d:?}");
    }

    /// A raw mpQP has no closed loop: a typed error, no panic.
    #[test]
    fn raw_mpqp_has_no_dynamics() {
        let text = r#"{"format": 1, "name": "raw",
            "mpqp": {"h": [[1.0]], "f": [[1.0]], "g": [[1.0], [-1.0]],
                     "w": [1.0, 1.0], "s": [[0.0], [0.0]]},
            "region": {"x_min": [-1.0], "x_max": [1.0]}}"#;
        let spec = crate::spec::parse("raw.json", text.as_bytes()).expect("spec");
        let p = pipeline::problem_of(spec).expect("problem");
        let partition = pipeline::solve(&p, &SolveOptions::default(), None).expect("solves");
        let err = certify(
            &p,
            &regions_of_partition(&partition),
            &CertifyOptions::default(),
        )
        .expect_err("no dynamics");
        assert_eq!(err, CertifyError::NoDynamics);
        assert!(err.to_string().contains("no dynamics"));
    }

    /// The law file's tables give the same certificate as the partition
    /// they were built from.
    #[test]
    fn law_tables_certify_as_their_partition() {
        let p = scalar(3.0, 5.0);
        let partition = pipeline::solve(&p, &SolveOptions::default(), None).expect("solves");
        let law = pipeline::law_of(&p, &SolveOptions::default(), None).expect("law");
        let opts = CertifyOptions {
            samples: 20,
            ..CertifyOptions::default()
        };
        let a = certify(&p, &regions_of_partition(&partition), &opts).expect("partition");
        let b = certify(&p, &regions_of_law(&law).expect("tables"), &opts).expect("law");
        assert_eq!(a.invariance.counterexamples, b.invariance.counterexamples);
        assert_eq!(a.invariance.vertices, b.invariance.vertices);
        assert_eq!(
            a.decrease.as_ref().map(|d| d.violations),
            b.decrease.as_ref().map(|d| d.violations)
        );
    }

    #[test]
    fn decrease_is_not_provable_without_a_terminal_set() {
        assert!(!decrease_is_provable(&scalar(3.0, 5.0)));
    }
}
