//! The solver's output: a polyhedral partition of the feasible parameter set
//! into critical regions, each with an affine law for the outputs.
//!
//! This is the contract between the mpQP solver (`explore`) and everything
//! after it (`tree`, `ir`, `emit`, `verify`). Every region is implicitly
//! intersected with the region box `region.lo <= theta <= region.hi`; box
//! facets are not repeated in `halfspaces`.

use serde::{Deserialize, Serialize};

use crate::geometry::Bounds;

/// One halfspace `a · θ <= b`, normalised so that `|a|₂ = 1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Halfspace {
    /// Outward normal (unit length).
    pub a: Vec<f64>,
    /// Offset.
    pub b: f64,
}

impl Halfspace {
    /// Signed slack `b - a·θ` (non-negative inside).
    pub fn slack(&self, theta: &[f64]) -> f64 {
        self.b - self.a.iter().zip(theta).map(|(a, t)| a * t).sum::<f64>()
    }
}

/// An affine law `u = F θ + g` over the first `n_out` outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffineLaw {
    /// `F`, `n_out × n_theta`, row-major.
    pub f: Vec<f64>,
    /// `g`, `n_out`.
    pub g: Vec<f64>,
}

impl AffineLaw {
    /// Evaluates `F θ + g`.
    pub fn apply(&self, theta: &[f64]) -> Vec<f64> {
        let n = theta.len();
        self.g
            .iter()
            .enumerate()
            .map(|(i, g)| g + (0..n).map(|j| self.f[i * n + j] * theta[j]).sum::<f64>())
            .collect()
    }
}

/// A full-dimensional critical region: the closure of the set of parameters
/// at which `active_set` is an optimal active set (with LICQ), and its law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriticalRegion {
    /// Indices (into the rows of `G`) of the constraints held active, sorted.
    pub active_set: Vec<usize>,
    /// Non-redundant halfspaces, box facets excluded.
    pub halfspaces: Vec<Halfspace>,
    /// The law of the first `n_out` optimisers in this region.
    pub law: AffineLaw,
    /// Centre of a ball inside the region (and the box): the Chebyshev
    /// ball when the LP decided full dimension, else the chord-centred
    /// point of `geometry::centred_point` (no LP).
    pub interior_point: Vec<f64>,
    /// Radius of that ball (> the full-dimensionality tolerance; at most
    /// the Chebyshev radius).
    pub inscribed_radius: f64,
    /// The region's bounding box within the region box, when the solver
    /// enumerated its vertices (small dimensions): the search tree decides
    /// most sides of the region with it, without an LP.
    #[serde(default)]
    pub bounds: Option<RegionBounds>,
}

/// An axis-aligned box `lo ≤ θ ≤ hi` around a region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionBounds {
    /// Lower corner.
    pub lo: Vec<f64>,
    /// Upper corner.
    pub hi: Vec<f64>,
    /// The region's vertices within the region box, `count × n` row-major,
    /// as the solver enumerated them (the search tree's exact side tests
    /// without an LP). Not stored in files: empty after a load.
    #[serde(skip)]
    pub vertices: Vec<f64>,
}

impl CriticalRegion {
    /// Whether `theta` satisfies every halfspace up to `tol` (box not tested).
    pub fn contains(&self, theta: &[f64], tol: f64) -> bool {
        self.halfspaces.iter().all(|h| h.slack(theta) >= -tol)
    }
}

/// Counters reported by the solver.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolveStats {
    /// Candidate active sets examined (each a KKT solve).
    pub candidates: usize,
    /// Linear programs solved (feasibility, Chebyshev balls, redundancy).
    pub lps: usize,
    /// Quadratic programs solved (first active set, gap repair).
    pub qps: usize,
    /// Candidates rejected for violating LICQ.
    pub licq_rejected: usize,
    /// Candidates whose region was empty or lower-dimensional.
    pub lower_dimensional: usize,
    /// Wall-clock seconds spent solving.
    pub seconds: f64,
}

/// The explicit solution of an mpQP: a partition of the feasible part of the
/// region box into full-dimensional critical regions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Partition {
    /// Parameter (state) dimension.
    pub n_theta: usize,
    /// Output (input) dimension.
    pub n_out: usize,
    /// The region box.
    pub region: Bounds,
    /// Critical regions, in deterministic discovery order.
    pub regions: Vec<CriticalRegion>,
    /// Proved valid inequalities `a·θ ≤ b` of the feasible set K (every
    /// feasible θ satisfies each; each is a Farkas certificate or a
    /// parameter-only constraint), deduplicated: the feasibility guards of
    /// the search tree. Together they cut the box down to K along every
    /// facet of K that the solver reached.
    #[serde(default)]
    pub boundary: Vec<Halfspace>,
    /// Solver counters.
    pub stats: SolveStats,
}

impl Partition {
    /// Whether `theta` lies in the region box (NaN is outside).
    pub fn in_box(&self, theta: &[f64]) -> bool {
        theta.len() == self.n_theta
            && theta
                .iter()
                .zip(self.region.lo.iter().zip(&self.region.hi))
                .all(|(t, (lo, hi))| *t >= *lo && *t <= *hi)
    }

    /// Index of the first region containing `theta` (linear scan), if any.
    pub fn locate(&self, theta: &[f64], tol: f64) -> Option<usize> {
        if !self.in_box(theta) {
            return None;
        }
        self.regions.iter().position(|r| r.contains(theta, tol))
    }
}
