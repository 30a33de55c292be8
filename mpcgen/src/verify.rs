//! Comparison of an explicit law with the online QP solve of the same problem.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::SolveError;
use crate::ir::{Evaluation, ExplicitLaw};
use crate::mpqp::Mpqp;
use crate::partition::Partition;
use crate::pipeline::{Problem, Solvable};
use crate::qp::active_set::{self, QpActiveSet};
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

/// The online MPC: one QP solve per parameter, by Clarabel (an interior
/// point method, independent of the explorer's exact active-set seeds),
/// polished on its active set. Where Clarabel stops short, reports
/// infeasibility, or its polish fails, the exact active-set solve of the
/// same QP decides, its optimum accepted only if this module's own KKT
/// check (primal and dual feasibility of the exact point of its active
/// set) passes.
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
        let n_out = self.mp.n_out;
        Ok(self
            .solve_full_tightened(theta, margin)?
            .map(|z| z[..n_out].to_vec()))
    }

    /// The first `n_out` entries of z*(θ), infeasibility, or
    /// [`Decision::Undecided`] where neither Clarabel (polished) nor the
    /// exact active-set solve gives a point that passes this module's KKT
    /// check and the exact solve does not prove infeasibility (vertices of
    /// multipliers ~1e7, where both stop short). [`OnlineSolver::solve`]
    /// reports such a point as infeasible; `verify` counts it apart.
    pub fn solve_decided(&mut self, theta: &[f64]) -> Result<Decision, SolveError> {
        let n_out = self.mp.n_out;
        Ok(match self.decide(theta, 0.0)? {
            Decision::Optimal(z) => Decision::Optimal(z[..n_out].to_vec()),
            other => other,
        })
    }

    /// The whole minimiser z*(θ) (every decision variable, not only the
    /// law's outputs), or None when infeasible: what the value function
    /// needs ([`crate::pipeline::Problem::mpc_cost`]).
    pub fn solve_full(&mut self, theta: &[f64]) -> Result<Option<Vec<f64>>, SolveError> {
        self.solve_full_tightened(theta, 0.0)
    }

    /// As [`OnlineSolver::solve_full`], with every constraint tightened by
    /// `margin` (negative: relaxed).
    pub fn solve_full_tightened(
        &mut self,
        theta: &[f64],
        margin: f64,
    ) -> Result<Option<Vec<f64>>, SolveError> {
        Ok(match self.decide(theta, margin)? {
            Decision::Optimal(z) => Some(z),
            Decision::Infeasible | Decision::Undecided => None,
        })
    }

    /// The whole minimiser, with every constraint tightened by `margin`.
    fn decide(&mut self, theta: &[f64], margin: f64) -> Result<Decision, SolveError> {
        let (lin, mut rhs) = self.mp.qp_at(theta);
        for (i, r) in rhs.iter_mut().enumerate() {
            *r -= margin * self.mp.g.row(i).norm();
        }
        let mp = self.mp;
        // The exact active-set solve, its optimum certified by this file's
        // own KKT check: Some(Some(z)) an optimum, Some(None) infeasible,
        // None undecided.
        let exact = || -> Option<Option<Vec<f64>>> {
            match active_set::solve_qp(&mp.h, &lin, &mp.g, &rhs)? {
                QpActiveSet::Optimal { active, .. } => kkt_point(mp, &lin, &rhs, &active).map(Some),
                QpActiveSet::Infeasible => Some(None),
            }
        };
        let decided = |e: Option<Option<Vec<f64>>>| match e {
            Some(Some(z)) => Decision::Optimal(z),
            Some(None) => Decision::Infeasible,
            None => Decision::Undecided,
        };
        let sol = match self.backend.solve(Some(&mp.h), &lin, &mp.g, &rhs) {
            Ok(sol) => sol,
            // Clarabel stopped short (InsufficientProgress on badly scaled
            // data): the exact solve decides instead.
            Err(e) => return exact().map(|e| decided(Some(e))).ok_or(e),
        };
        if sol.status != QpStatus::Optimal {
            // Clarabel's infeasibility is judged relative to |b|, which
            // bounds of 1e7 make coarse: a certified optimum overrules it,
            // a certified infeasibility confirms it.
            return Ok(decided(exact()));
        }
        let z = polish(mp, &lin, &rhs, &sol.x, &sol.duals)
            .or_else(|| exact().flatten())
            .unwrap_or(sol.x);
        Ok(Decision::Optimal(z))
    }
}

/// A verification passes only with at most one undecided point in this
/// many samples: the campaigns met one in thousands (vertices of
/// multipliers ~1e7), and a reference that cannot decide more often says
/// too little about the law.
pub const MAX_UNDECIDED_DIVISOR: usize = 100;

/// What the online reference says at a parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// The optimum (the law's outputs, or every variable internally).
    Optimal(Vec<f64>),
    /// Infeasible (Clarabel and the exact solve, or the exact solve's
    /// certificate).
    Infeasible,
    /// Neither solve gives a checked answer.
    Undecided,
}

/// Polishing accepts the exact KKT point of the identified active set only
/// when it is primal feasible and dual feasible to this: the interior-point
/// solution itself is accurate to ~1e-8, so a polished point that is worse
/// than that is a misidentified active set and is discarded.
pub const POLISH_TOL: f64 = 1e-9;

/// The exact minimiser for the active set of an interior-point solution
/// (constraints whose multiplier exceeds their slack): solve
/// `[H Gᵀ_A; G_A 0] [z; λ] = [−q; b_A]` and keep it when feasible with
/// `λ ≥ 0`. None when the system is singular (LICQ fails) or the check fails.
fn polish(mp: &Mpqp, q: &[f64], b: &[f64], x: &[f64], duals: &[f64]) -> Option<Vec<f64>> {
    let gx = &mp.g * DVector::from_column_slice(x);
    let by_dual: Vec<usize> = (0..b.len())
        .filter(|&i| duals[i] > (b[i] - gx[i]).max(0.0))
        .collect();
    // Where the interior point is too inexact for the multipliers to name
    // the set (ill-conditioned problems), the constraints it holds tight
    // are the second guess. Either set is accepted only if its exact KKT
    // point passes the checks, which certify the optimum (H > 0).
    let by_slack: Vec<usize> = (0..b.len())
        .filter(|&i| b[i] - gx[i] <= POLISH_SLACK * b[i].abs().max(1.0))
        .collect();
    kkt_point(mp, q, b, &by_dual).or_else(|| kkt_point(mp, q, b, &by_slack))
}

/// A constraint is the polish's second guess of "active" when the interior
/// point's slack is below this (relative to max(1, |b|)): above Clarabel's
/// 1e-11 reference tolerance on active rows, far below inactive slacks.
const POLISH_SLACK: f64 = 1e-7;

/// The exact KKT point of active set `active`, if its rows are linearly
/// independent (the solver's LICQ test, [`crate::explore::kkt::LICQ_PIVOT`]
/// on their unit rows) and it is feasible with `λ ≥ 0` (to
/// [`POLISH_TOL`]). Dependent rows (more rows than variables among them)
/// make the system singular: its solve returns multipliers of any size and
/// sign, so that a tolerance relative to the largest admits negative ones,
/// and a point that may be feasible but not optimal (a random mpQP's
/// reference was 3.7e-3 off so).
fn kkt_point(mp: &Mpqp, q: &[f64], b: &[f64], active: &[usize]) -> Option<Vec<f64>> {
    let nz = mp.n_z();
    let na = active.len();
    if !independent_rows(&mp.g, active) {
        return None;
    }
    let mut k = nalgebra::DMatrix::zeros(nz + na, nz + na);
    k.view_mut((0, 0), (nz, nz)).copy_from(&mp.h);
    let mut rhs = DVector::zeros(nz + na);
    for j in 0..nz {
        rhs[j] = -q[j];
    }
    for (r, &i) in active.iter().enumerate() {
        for j in 0..nz {
            k[(nz + r, j)] = mp.g[(i, j)];
            k[(j, nz + r)] = mp.g[(i, j)];
        }
        rhs[nz + r] = b[i];
    }
    // The solve's own round-off: a backward-stable solve leaves residuals
    // of ~ε·(size)·|K|·|[z; λ]|, which multipliers of 1e7 (vertices of
    // nearly parallel rows near the feasible set's boundary) make 1e-8 in
    // the active rows themselves.
    let k_max = k.amax();
    let sol = k.lu().solve(&rhs)?;
    let solve_err = f64::EPSILON * (nz + na) as f64 * k_max * sol.amax();
    let z: Vec<f64> = sol.rows(0, nz).iter().cloned().collect();
    // Relative to the sizes involved: multipliers to the largest one, each
    // row to its right-hand side and to |G_i|·|z| (the round-off of G_i z),
    // plus the solve's round-off.
    let lambda_scale = (0..na).map(|r| sol[nz + r].abs()).fold(1.0, f64::max);
    let lambda_ok = (0..na).all(|r| sol[nz + r] >= -POLISH_TOL * lambda_scale);
    let zv = DVector::from_column_slice(&z);
    let gz = &mp.g * &zv;
    let z_norm = zv.norm();
    let primal_ok = (0..b.len()).all(|i| {
        let scale = b[i].abs().max(1.0).max(mp.g.row(i).norm() * z_norm);
        gz[i] <= b[i] + POLISH_TOL * scale + solve_err
    });
    (lambda_ok && primal_ok && z.iter().all(|v| v.is_finite())).then_some(z)
}

/// Whether rows `set` of `g` are linearly independent: the solver's LICQ
/// test ([`crate::explore::kkt::licq_factor`]) on them scaled to unit
/// length (a zero row never is).
fn independent_rows(g: &DMatrix<f64>, set: &[usize]) -> bool {
    let mut rows = g.select_rows(set);
    for mut r in rows.row_iter_mut() {
        let norm = r.norm();
        if norm == 0.0 || !norm.is_finite() {
            return false;
        }
        r /= norm;
    }
    crate::explore::kkt::licq_factor(&rows).is_some()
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
    /// Points where the online reference could not decide
    /// ([`Decision::Undecided`]): not compared, and counted here.
    pub undecided: usize,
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
    /// Only the partition was checked (`verify --partition-only`): the
    /// tree and emitted layers are left at zero and not judged.
    pub partition_only: bool,
    /// For a spec with soft constraints: whether its penalty is exact at
    /// the samples ([`crate::exact_penalty`]); a report, not judged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exact_penalty: Option<crate::exact_penalty::ExactPenaltyReport>,
}

impl VerifyReport {
    /// Whether every layer is within its tolerance.
    pub fn passed(&self) -> bool {
        let ok = |l: &LayerReport, tol: f64| {
            l.max_error <= tol && l.feasibility_disagreements == 0 && l.points_in_no_region == 0
        };
        self.undecided <= self.samples / MAX_UNDECIDED_DIVISOR
            && ok(&self.partition, self.tolerance)
            && (self.partition_only
                || (ok(&self.tree, self.tolerance) && ok(&self.emitted, self.emitted_tolerance)))
    }
}

/// What an output's error is measured against: its input range where the
/// spec bounds it, else the reference value's magnitude (at least 1), so
/// that an unbounded output of 1e5 is held to 1e-6 relative, not absolute.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorScale(pub Vec<Option<f64>>);

impl ErrorScale {
    /// The scale of output `i` at a reference value.
    pub fn at(&self, i: usize, reference: f64) -> f64 {
        self.0
            .get(i)
            .copied()
            .flatten()
            .unwrap_or_else(|| reference.abs().max(1.0))
    }

    /// The scale of output `i` without a reference value (1 if unbounded).
    pub fn range(&self, i: usize) -> f64 {
        self.0.get(i).copied().flatten().unwrap_or(1.0)
    }
}

/// The error scale of each output ([`ErrorScale`]).
pub fn input_scale(problem: &Problem) -> ErrorScale {
    let n = problem.spec.n_u();
    ErrorScale(match &problem.spec.formulation {
        crate::spec::Formulation::Mpc(m) => (0..n)
            .map(|i| match (m.u_min[i], m.u_max[i]) {
                (Some(l), Some(h)) if h > l => Some(h - l),
                _ => None,
            })
            .collect(),
        crate::spec::Formulation::Mpqp(_) => vec![None; n],
    })
}

fn update(
    layer: &mut LayerReport,
    eval: &Evaluation,
    online: &Option<Vec<f64>>,
    near: bool,
    scale: &ErrorScale,
) {
    match (online, &eval.u) {
        (Some(u), Some(v)) => {
            let e = u
                .iter()
                .zip(v)
                .enumerate()
                .map(|(i, (a, b))| (a - b).abs() / scale.at(i, *a))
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

/// Compares the law with the online solve at `samples` seeded points of the box.
pub fn verify(
    problem: &Problem,
    law: &ExplicitLaw,
    samples: usize,
    seed: u64,
) -> Result<VerifyReport, SolveError> {
    verify_within(problem, law, samples, seed, None)
}

/// A time limit on the sampling: the instant it ends, and the limit in
/// seconds (for the message of [`SolveError::TimeLimit`]).
pub type Deadline = Option<(std::time::Instant, f64)>;

/// [`verify`] held to `deadline`, read before every sample: once it has
/// passed, [`SolveError::TimeLimit`] and no report.
pub fn verify_within(
    problem: &Problem,
    law: &ExplicitLaw,
    samples: usize,
    seed: u64,
    deadline: Deadline,
) -> Result<VerifyReport, SolveError> {
    let scale = input_scale(problem);
    // The emitted layer may differ from the exact law by the a priori
    // round-off bound of its float type (`ir::bound`), on top of the law's
    // own tolerance.
    let emitted_tolerance = LAW_TOL_REL
        + law
            .roundoff_bound()
            .output
            .iter()
            .enumerate()
            .map(|(i, b)| b / scale.range(i))
            .fold(0.0, f64::max);
    let run = Run {
        samples,
        seed,
        emitted_tolerance,
        partition_only: false,
        deadline,
        regions: law.regions.len(),
    };
    sample(problem, &run, &scale, |x| {
        [
            law.evaluate_scan(x),
            law.evaluate(x),
            law.evaluate_emitted(x),
        ]
    })
}

/// Compares the partition alone (its regions scanned in order, first
/// region that holds wins, as `evaluate_scan`) with the online solve: for
/// problems whose tree is not wanted or too costly to build (high
/// dimension). The tree and emitted layers are reported as not checked.
pub fn verify_partition(
    problem: &Problem,
    partition: &Partition,
    samples: usize,
    seed: u64,
) -> Result<VerifyReport, SolveError> {
    verify_partition_within(problem, partition, samples, seed, None)
}

/// [`verify_partition`] held to `deadline` (as [`verify_within`]).
pub fn verify_partition_within(
    problem: &Problem,
    partition: &Partition,
    samples: usize,
    seed: u64,
    deadline: Deadline,
) -> Result<VerifyReport, SolveError> {
    let scale = input_scale(problem);
    let run = Run {
        samples,
        seed,
        emitted_tolerance: LAW_TOL_REL,
        partition_only: true,
        deadline,
        regions: partition.regions.len(),
    };
    sample(problem, &run, &scale, |x| {
        let region = partition.locate(x, crate::tol::POINT_IN_REGION);
        let e = Evaluation {
            feasible: region.is_some(),
            u: region.map(|r| partition.regions[r].law.apply(x)),
            region,
        };
        [e.clone(), e.clone(), e]
    })
}

/// What [`sample`] compares the layers with.
enum Reference<'a> {
    /// The online solve of the mpQP.
    Online(Box<OnlineSolver<'a>>),
    /// A DLQR gain K: u = -K x.
    Gain(&'a DMatrix<f64>),
}

/// What one comparison run samples and how.
struct Run {
    /// Seeded points.
    samples: usize,
    /// Their seed.
    seed: u64,
    /// The emitted layer's relative tolerance.
    emitted_tolerance: f64,
    /// Only the partition layer is compared.
    partition_only: bool,
    /// When the run must stop.
    deadline: Deadline,
    /// Regions of the law (for the time-limit message).
    regions: usize,
}

/// The seeded comparison behind [`verify`] and [`verify_partition`]:
/// `layers(x)` evaluates the partition, tree and emitted layers at x;
/// errors are scaled by `scale` ([`input_scale`]).
fn sample(
    problem: &Problem,
    run: &Run,
    scale: &ErrorScale,
    mut layers: impl FnMut(&[f64]) -> [Evaluation; 3],
) -> Result<VerifyReport, SolveError> {
    let &Run {
        samples,
        seed,
        emitted_tolerance,
        partition_only,
        deadline,
        regions,
    } = run;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // DLQR has no QP: its reference is u = -K x from the Riccati gain.
    let mut reference = match &problem.solvable {
        Solvable::Dlqr { lqr, .. } => Reference::Gain(&lqr.k),
        Solvable::Mpc { mpqp, .. } | Solvable::Mpqp(mpqp) => {
            Reference::Online(Box::new(OnlineSolver::new(mpqp)))
        }
    };
    let (lo, hi) = (&problem.spec.region.lo, &problem.spec.region.hi);
    let mut rep = VerifyReport {
        samples,
        tolerance: LAW_TOL_REL,
        emitted_tolerance,
        partition_only,
        ..Default::default()
    };
    for _ in 0..samples {
        check_deadline(deadline, regions)?;
        let x: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        let u = match &mut reference {
            Reference::Online(online) => match online.solve_decided(&x)? {
                Decision::Optimal(u) => Some(u),
                Decision::Infeasible => None,
                Decision::Undecided => {
                    rep.undecided += 1;
                    continue;
                }
            },
            Reference::Gain(k) => Some(
                (0..k.nrows())
                    .map(|i| -(0..x.len()).map(|j| k[(i, j)] * x[j]).sum::<f64>())
                    .collect(),
            ),
        };
        if u.is_some() {
            rep.feasible += 1;
        }
        let evals = layers(&x);
        // Near the boundary: feasible, but not with a tightened margin (or
        // infeasible, but feasible with a relaxed one). Solved only where a
        // layer disagrees on feasibility.
        let disagree = evals.iter().any(|e| e.u.is_some() != u.is_some());
        let near = match &mut reference {
            Reference::Online(online) if disagree => {
                if u.is_some() {
                    online.solve_tightened(&x, BOUNDARY_MARGIN)?.is_none()
                } else {
                    online.solve_tightened(&x, -BOUNDARY_MARGIN)?.is_some()
                }
            }
            _ => false,
        };
        let [scan, tree, emitted] = evals;
        update(&mut rep.partition, &scan, &u, near, scale);
        if !partition_only {
            update(&mut rep.tree, &tree, &u, near, scale);
            update(&mut rep.emitted, &emitted, &u, near, scale);
        }
    }
    rep.exact_penalty = crate::exact_penalty::exact_penalty(problem, samples, seed)?;
    Ok(rep)
}

/// [`SolveError::TimeLimit`] once `deadline` has passed (`regions`: how
/// many the law has, for the message).
pub(crate) fn check_deadline(deadline: Deadline, regions: usize) -> Result<(), SolveError> {
    match deadline {
        Some((at, seconds)) if std::time::Instant::now() > at => {
            Err(SolveError::TimeLimit { seconds, regions })
        }
        _ => Ok(()),
    }
}
