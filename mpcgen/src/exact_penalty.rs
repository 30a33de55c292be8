//! Whether a soft spec's penalty is exact: where the hard problem (the
//! same spec with every constraint hard) is feasible, the soft law equals
//! the hard law exactly when the linear weight ρ₁ is at least the sum of
//! the hard problem's multipliers of the softened rows (`docs/spec-format.md`,
//! "Soft constraints"): at ε = 0 the slack's stationarity condition reads
//! ρ₁ − Σ λ_i = μ ≥ 0, with μ the multiplier of ε ≥ 0.
//!
//! The sum is measured at seeded samples of the region box by an online
//! solve of the hard problem; the report states the largest found, so the
//! statement is about the samples, not a proof over the whole box.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::SolveError;
use crate::mpqp::Mpqp;
use crate::pipeline::Problem;
use crate::qp::clarabel::{ClarabelBackend, CLARABEL_REFERENCE_EPS};
use crate::qp::{QpBackend, QpStatus};

/// The measured multiplier sums of a soft spec's hard problem.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExactPenaltyReport {
    /// The spec's linear penalty weight ρ₁.
    pub linear: f64,
    /// Points sampled.
    pub samples: usize,
    /// Of which the hard problem is feasible.
    pub hard_feasible: usize,
    /// The largest sum of the softened rows' multipliers found.
    pub largest_sum: f64,
    /// The parameter where it was found (none without a feasible sample).
    pub at: Option<Vec<f64>>,
}

impl ExactPenaltyReport {
    /// Whether ρ₁ exceeds every sum found: at every hard-feasible sample,
    /// the soft law is the hard law.
    pub fn exact_at_samples(&self) -> bool {
        self.largest_sum < self.linear
    }
}

/// The hard problem of a soft condensed mpQP and its softened rows: the
/// slack is the last decision variable and `ε ≥ 0` the last row
/// (`mpqp::condense`), and a softened row is one with −1 in the slack's
/// column.
fn hard_problem(mp: &Mpqp) -> Option<(Mpqp, Vec<usize>)> {
    let nz = mp.n_z().checked_sub(1)?;
    let rows = mp.n_constraints().checked_sub(1)?;
    let softened: Vec<usize> = (0..rows).filter(|&r| mp.g[(r, nz)] == -1.0).collect();
    let hard = Mpqp {
        h: mp.h.view((0, 0), (nz, nz)).into_owned(),
        f: mp.f.rows(0, nz).into_owned(),
        c: mp.c.rows(0, nz).into_owned(),
        g: mp.g.view((0, 0), (rows, nz)).into_owned(),
        w: mp.w.rows(0, rows).into_owned(),
        s: mp.s.rows(0, rows).into_owned(),
        n_out: mp.n_out,
        region: mp.region.clone(),
    };
    Some((hard, softened))
}

/// The multiplier sums of a soft spec's hard problem at `samples` seeded
/// points of the region box; `None` for a spec without soft constraints.
pub fn exact_penalty(
    problem: &Problem,
    samples: usize,
    seed: u64,
) -> Result<Option<ExactPenaltyReport>, SolveError> {
    let (Some((m, _, _)), Some(mpqp)) = (problem.mpc(), problem.mpqp()) else {
        return Ok(None);
    };
    let Some(soft) = &m.soft else {
        return Ok(None);
    };
    let Some((hard, softened)) = hard_problem(mpqp) else {
        return Ok(None);
    };
    let mut backend = ClarabelBackend::with_tolerance(CLARABEL_REFERENCE_EPS);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut report = ExactPenaltyReport {
        linear: soft.linear,
        samples,
        hard_feasible: 0,
        largest_sum: 0.0,
        at: None,
    };
    for _ in 0..samples {
        let theta: Vec<f64> = hard
            .region
            .lo
            .iter()
            .zip(&hard.region.hi)
            .map(|(lo, hi)| rng.random_range(*lo..=*hi))
            .collect();
        let (lin, rhs) = hard.qp_at(&theta);
        let sol = backend.solve(Some(&hard.h), &lin, &hard.g, &rhs)?;
        if sol.status != QpStatus::Optimal {
            continue;
        }
        report.hard_feasible += 1;
        let sum: f64 = softened.iter().map(|&r| sol.duals[r].max(0.0)).sum();
        if report.at.is_none() || sum > report.largest_sum {
            report.largest_sum = sum;
            report.at = Some(theta);
        }
    }
    Ok(Some(report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::OnlineSolver;

    /// A scalar plant x⁺ = 0.9 x + 0.5 u tracking a reference r ∈ [0.9, 1]
    /// beyond its state bound x ≤ 0.8 (softened, weights (ρ₁, 1)), so the
    /// hard optimum presses on the bound; |u| ≤ 1, N = 3, x₀ ∈ [−1, 0.8].
    fn soft_spec(linear: f64) -> Problem {
        let json = format!(
            r#"{{"format": 1, "name": "t",
                "model": {{"discrete": {{"a": [[0.9]], "b": [[0.5]]}}}},
                "horizon": 3,
                "output": {{"reference": true}},
                "weights": {{"q": [1.0], "r": [0.1], "terminal": "q"}},
                "constraints": {{"u_min": [-1.0], "u_max": [1.0], "x_max": [0.8],
                                 "soft": {{"states": true, "linear": {linear}, "quadratic": 1.0}}}},
                "region": {{"x_min": [-1.0], "x_max": [0.8], "r_min": [0.9], "r_max": [1.0]}}}}"#
        );
        let spec = crate::spec::parse("t.json", json.as_bytes()).expect("spec");
        crate::pipeline::problem_of(spec).expect("problem")
    }

    /// The soft and the hard online solutions at θ (the hard one `None`
    /// where it is infeasible).
    fn both(problem: &Problem, theta: &[f64]) -> (Vec<f64>, Option<Vec<f64>>) {
        let soft = problem.mpqp().expect("mpQP");
        let (hard, _) = hard_problem(soft).expect("a slack");
        let u_soft = OnlineSolver::new(soft)
            .solve(theta)
            .expect("solve")
            .expect("feasible");
        let u_hard = OnlineSolver::new(&hard).solve(theta).expect("solve");
        (u_soft, u_hard)
    }

    #[test]
    fn the_hard_problem_drops_the_slack_column_and_row() {
        let p = soft_spec(100.0);
        let soft = p.mpqp().expect("mpQP");
        let (hard, softened) = hard_problem(soft).expect("a slack");
        assert_eq!(hard.n_z() + 1, soft.n_z());
        assert_eq!(hard.n_constraints() + 1, soft.n_constraints());
        assert_eq!(soft.s.rows(0, hard.n_constraints()), hard.s);
        // Three steps of x ≤ 0.8 are soft; the six input rows are not.
        assert_eq!(softened.len(), 3);
    }

    #[test]
    fn a_large_linear_weight_is_exact_and_the_laws_agree() {
        let p = soft_spec(1e4);
        let rep = exact_penalty(&p, 300, 7).expect("solves").expect("soft");
        assert!(rep.hard_feasible > 100, "{rep:?}");
        assert!(rep.exact_at_samples(), "{rep:?}");
        // Independently: where the hard problem is feasible, the soft
        // optimum is the hard one.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut compared = 0;
        for _ in 0..200 {
            let theta = [rng.random_range(-1.0..=0.8), rng.random_range(0.9..=1.0)];
            if let (u_soft, Some(u_hard)) = both(&p, &theta) {
                assert!(
                    (u_soft[0] - u_hard[0]).abs() < 1e-6,
                    "{theta:?}: {u_soft:?} vs {u_hard:?}"
                );
                compared += 1;
            }
        }
        assert!(compared > 50);
    }

    #[test]
    fn a_small_linear_weight_is_reported_and_the_laws_differ_there() {
        let p = soft_spec(1e-3);
        let rep = exact_penalty(&p, 300, 7).expect("solves").expect("soft");
        assert!(!rep.exact_at_samples(), "{rep:?}");
        let at = rep.at.clone().expect("a feasible sample");
        let (u_soft, u_hard) = both(&p, &at);
        let u_hard = u_hard.expect("the hard problem is feasible there");
        assert!(
            (u_soft[0] - u_hard[0]).abs() > 1e-6,
            "{at:?}: {u_soft:?} vs {u_hard:?}"
        );
    }

    #[test]
    fn a_spec_without_soft_rows_has_no_report() {
        let spec = crate::spec::parse(
            "t.json",
            br#"{"format": 1, "name": "t", "model": {"discrete": {"a": [[1.5]], "b": [[1.0]]}},
                "horizon": 2, "weights": {"q": [1.0], "r": [1.0]},
                "constraints": {"u_min": [-1.0], "u_max": [1.0]},
                "region": {"x_min": [-1.0], "x_max": [1.0]}}"#,
        )
        .expect("spec");
        let p = crate::pipeline::problem_of(spec).expect("problem");
        assert_eq!(exact_penalty(&p, 10, 1).expect("solves"), None);
    }
}
