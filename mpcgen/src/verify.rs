//! Comparison of an explicit law with the online QP solve of the same problem.

use nalgebra::{DVector, RowDVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::SolveError;
use crate::ir::{Evaluation, ExplicitLaw};
use crate::mpqp::Mpqp;
use crate::pipeline::Problem;
use crate::qp::{QpBackend, QpStatus};

/// Largest allowed error of the law, absolute, as a fraction of the input
/// range (or of 1 for unbounded inputs): the online solve itself is
/// accurate to ~1e-8, the law to round-off.
pub const LAW_TOL_REL: f64 = 1e-6;

/// Points whose online solve is feasible but lies within this distance of
/// infeasibility (the largest constraint violation of a QP with every
/// constraint tightened by this much) are "near the boundary" and feasibility
/// disagreements there are not counted.
pub const BOUNDARY_MARGIN: f64 = 1e-6;

/// The online MPC: one QP solve per parameter.
pub struct OnlineSolver<'a> {
    mp: &'a Mpqp,
    backend: crate::qp::clarabel::ClarabelBackend,
}

impl<'a> OnlineSolver<'a> {
    /// An online solver for this mpQP.
    pub fn new(mp: &'a Mpqp) -> Self {
        OnlineSolver {
            mp,
            backend: crate::qp::clarabel::ClarabelBackend::with_tolerance(
                crate::qp::clarabel::CLARABEL_REFERENCE_EPS,
            ),
        }
    }

    /// The first `n_out` entries of z*(θ), or None when infeasible.
    pub fn solve(&mut self, theta: &[f64]) -> Result<Option<Vec<f64>>, SolveError> {
        self.solve_tightened(theta, 0.0)
    }

    /// As [`OnlineSolver::solve`], with every constraint tightened by `margin`.
    pub fn solve_tightened(
        &mut self,
        theta: &[f64],
        margin: f64,
    ) -> Result<Option<Vec<f64>>, SolveError> {
        let th = DVector::from_column_slice(theta);
        let lin: Vec<f64> = (&self.mp.f * &th + &self.mp.c).iter().cloned().collect();
        let thr = RowDVector::from_row_slice(theta);
        let rhs: Vec<f64> = (0..self.mp.n_constraints())
            .map(|i| self.mp.w[i] + self.mp.s.row(i).dot(&thr) - margin * self.mp.g.row(i).norm())
            .collect();
        let sol = self
            .backend
            .solve(Some(&self.mp.h), &lin, &self.mp.g, &rhs)?;
        Ok(match sol.status {
            QpStatus::Optimal => Some(sol.x[..self.mp.n_out].to_vec()),
            _ => None,
        })
    }
}

/// Results of one layer of verification.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LayerReport {
    /// Largest |u_law − u_online|, scaled by the input range.
    pub max_error: f64,
    /// Points where exactly one of law and online solve is feasible, away
    /// from the boundary.
    pub feasibility_disagreements: usize,
    /// Feasible points (online) away from the boundary that the law puts in
    /// no region.
    pub points_in_no_region: usize,
}

/// The full verification report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct VerifyReport {
    /// Points sampled.
    pub samples: usize,
    /// Of which feasible online.
    pub feasible: usize,
    /// The partition layer (linear scan of the regions).
    pub partition: LayerReport,
    /// The tree layer (the law's reference `evaluate`, as the firmware walks).
    pub tree: LayerReport,
    /// The emitted layer (the emitted arithmetic in the law's float type).
    pub emitted: LayerReport,
    /// Tolerance used for `max_error` of f64 layers.
    pub tolerance: f64,
    /// Tolerance used for the emitted layer (larger for f32).
    pub emitted_tolerance: f64,
}

impl VerifyReport {
    /// Whether every layer is within its tolerance.
    pub fn passed(&self) -> bool {
        let ok = |l: &LayerReport, tol: f64| {
            l.max_error <= tol && l.feasibility_disagreements == 0 && l.points_in_no_region == 0
        };
        ok(&self.partition, self.tolerance)
            && ok(&self.tree, self.tolerance)
            && ok(&self.emitted, self.emitted_tolerance)
    }
}

/// Input scale per output: the input range where bounded, else 1.
pub fn input_scale(problem: &Problem) -> Vec<f64> {
    let n = problem.mpqp.n_out;
    match &problem.spec.problem {
        crate::spec::Problem::Mpc(m) => (0..n)
            .map(|i| match (m.u_min[i], m.u_max[i]) {
                (Some(l), Some(h)) if h > l => h - l,
                _ => 1.0,
            })
            .collect(),
        crate::spec::Problem::Mpqp(_) => vec![1.0; n],
    }
}

fn update(
    layer: &mut LayerReport,
    eval: &Evaluation,
    online: &Option<Vec<f64>>,
    near: bool,
    scale: &[f64],
) {
    match (online, &eval.u) {
        (Some(u), Some(v)) => {
            let e = u
                .iter()
                .zip(v)
                .zip(scale)
                .map(|((a, b), s)| (a - b).abs() / s)
                .fold(0.0, f64::max);
            layer.max_error = layer.max_error.max(e);
        }
        (Some(_), None) if !near => {
            layer.points_in_no_region += 1;
            layer.feasibility_disagreements += 1;
        }
        (None, Some(_)) if !near => layer.feasibility_disagreements += 1,
        _ => {}
    }
}

/// The f32 tolerance of the emitted layer, relative to the input range.
/// See `emit` for its derivation; kept here as the verification bound.
pub const F32_TOL_REL: f64 = 1e-4;

/// Compares the law with the online solve at `samples` seeded points of the box.
pub fn verify(
    problem: &Problem,
    law: &ExplicitLaw,
    samples: usize,
    seed: u64,
) -> Result<VerifyReport, SolveError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut online = OnlineSolver::new(&problem.mpqp);
    let scale = input_scale(problem);
    let lo = &problem.spec.region_min;
    let hi = &problem.spec.region_max;
    let mut rep = VerifyReport {
        samples,
        tolerance: LAW_TOL_REL,
        emitted_tolerance: match law.float {
            crate::ir::FloatKind::F64 => LAW_TOL_REL,
            crate::ir::FloatKind::F32 => F32_TOL_REL,
        },
        ..Default::default()
    };
    for _ in 0..samples {
        let x: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        let u = if let (true, Some(lqr)) = (problem.is_dlqr(), &problem.lqr) {
            // DLQR has no QP: the reference is u = -K x from the Riccati gain.
            Some(
                (0..lqr.k.nrows())
                    .map(|i| -(0..x.len()).map(|j| lqr.k[(i, j)] * x[j]).sum::<f64>())
                    .collect(),
            )
        } else {
            online.solve(&x)?
        };
        if u.is_some() {
            rep.feasible += 1;
        }
        let evals = [
            law.evaluate_scan(&x),
            law.evaluate(&x),
            law.evaluate_emitted(&x),
        ];
        // Near the boundary: feasible, but not with a tightened margin (or
        // infeasible, but feasible with a relaxed one). Solved only where a
        // layer disagrees on feasibility.
        let disagree = evals.iter().any(|e| e.u.is_some() != u.is_some());
        let near = if problem.is_dlqr() || !disagree {
            false
        } else if u.is_some() {
            online.solve_tightened(&x, BOUNDARY_MARGIN)?.is_none()
        } else {
            online.solve_tightened(&x, -BOUNDARY_MARGIN)?.is_some()
        };
        let [scan, tree, emitted] = evals;
        update(&mut rep.partition, &scan, &u, near, &scale);
        update(&mut rep.tree, &tree, &u, near, &scale);
        update(&mut rep.emitted, &emitted, &u, near, &scale);
    }
    Ok(rep)
}
