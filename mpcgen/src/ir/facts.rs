//! What a law carries from its spec besides the partition: the input
//! bounds that the law's outputs are clamped to, the sampling time, the
//! discretised model and the DLQR gain. The emitter writes them into the
//! module (`U_MIN`, `U_MAX`, `TS`, `A_D`, `B_D`, `GAIN`) so that firmware
//! reads them from the module instead of copying the spec by hand.

use serde::{Deserialize, Serialize};

use super::check::{LawError, LawProblem};
use crate::pipeline::Problem;
use crate::spec::{Formulation, ModelSpec, Parameters};

/// The spec's facts that the emitted module carries (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFacts {
    /// Per input, the spec's lower bound (`None`: unbounded); empty when the
    /// spec bounds no input (a raw mpQP, a DLQR law).
    pub u_min: Vec<Option<f64>>,
    /// Per input, the spec's upper bound, as `u_min`.
    pub u_max: Vec<Option<f64>>,
    /// Sampling time in seconds (a continuous or unicycle model's `ts`;
    /// `None` for a discrete model, which has none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ts: Option<f64>,
    /// The discretised model's A (`n_x × n_x`, row-major), for a model spec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_d: Option<Vec<f64>>,
    /// The discretised model's B (`n_x × n_u`, row-major), for a model spec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b_d: Option<Vec<f64>>,
    /// The DLQR gain K of `u = -K x` (`n_u × n_x`, row-major), for a DLQR spec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<Vec<f64>>,
    /// The parts of the law's parameter vector, where it holds more than
    /// the state (a previous input, a reference); `None`: θ = x.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parameters: Option<Parameters>,
}

impl SpecFacts {
    /// The facts of a condensed problem's spec.
    pub fn of(problem: &Problem) -> Self {
        let row_major = |m: &nalgebra::DMatrix<f64>| -> Vec<f64> {
            (0..m.nrows())
                .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
                .collect()
        };
        let (u_min, u_max, ts) = match &problem.spec.formulation {
            Formulation::Mpc(m) => {
                let ts = match &m.model {
                    ModelSpec::Discrete { .. } => None,
                    ModelSpec::Continuous { ts, .. } | ModelSpec::UnicycleError { ts, .. } => {
                        Some(*ts)
                    }
                };
                let bounded = m.u_min.iter().chain(&m.u_max).any(Option::is_some);
                if bounded {
                    (m.u_min.clone(), m.u_max.clone(), ts)
                } else {
                    (Vec::new(), Vec::new(), ts)
                }
            }
            Formulation::Mpqp(_) => (Vec::new(), Vec::new(), None),
        };
        let gain = problem.lqr().map(|lqr| row_major(&lqr.k));
        let layout = problem.spec.parameters();
        SpecFacts {
            parameters: (!layout.is_state_only()).then_some(layout),
            u_min,
            u_max,
            ts,
            a_d: problem.model().map(|d| row_major(&d.a)),
            b_d: problem.model().map(|d| row_major(&d.b)),
            gain,
        }
    }

    /// The bounds of input `i` (infinite where unbounded).
    pub fn input_bounds(&self, i: usize) -> (f64, f64) {
        let lo = self.u_min.get(i).copied().flatten();
        let hi = self.u_max.get(i).copied().flatten();
        (lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY))
    }

    /// The states among the law's `n_x` parameters.
    pub fn states(&self, n_x: usize) -> usize {
        self.parameters.map_or(n_x, |p| p.states)
    }

    /// Checks the lengths against `n_x` (θ) and `n_u`, that every number is
    /// finite, the bounds ordered and the sampling time positive (a law
    /// read from a file may hold anything).
    pub fn validate(&self, n_x: usize, n_u: usize) -> Result<(), LawError> {
        let fail = |path: String, problem| Err(LawError { path, problem });
        if let Some(p) = self.parameters {
            let parts_ok = p.states >= 1
                && (p.previous_input == 0 || p.previous_input == n_u)
                && p.states
                    .checked_add(p.previous_input)
                    .and_then(|s| s.checked_add(p.reference))
                    == Some(n_x);
            if !parts_ok {
                let problem = LawProblem::Length {
                    found: p
                        .states
                        .saturating_add(p.previous_input)
                        .saturating_add(p.reference),
                    expected: n_x,
                };
                return fail("spec_facts.parameters".into(), problem);
            }
        }
        let n_x = self.states(n_x);
        for (key, v) in [("u_min", &self.u_min), ("u_max", &self.u_max)] {
            if !v.is_empty() && v.len() != n_u {
                let problem = LawProblem::Length {
                    found: v.len(),
                    expected: n_u,
                };
                return fail(format!("spec_facts.{key}"), problem);
            }
            if let Some(k) = v.iter().position(|b| b.is_some_and(|b| !b.is_finite())) {
                return fail(format!("spec_facts.{key}[{k}]"), LawProblem::NonFinite);
            }
        }
        if self.u_min.len() != self.u_max.len() {
            let problem = LawProblem::Length {
                found: self.u_max.len(),
                expected: self.u_min.len(),
            };
            return fail("spec_facts.u_max".into(), problem);
        }
        for (k, (lo, hi)) in self.u_min.iter().zip(&self.u_max).enumerate() {
            if let (Some(lo), Some(hi)) = (lo, hi) {
                if lo > hi {
                    let problem = LawProblem::Unordered { lo: *lo, hi: *hi };
                    return fail(format!("spec_facts.u_min[{k}]"), problem);
                }
            }
        }
        if let Some(ts) = self.ts {
            if !ts.is_finite() {
                return fail("spec_facts.ts".into(), LawProblem::NonFinite);
            }
            if ts <= 0.0 {
                return fail("spec_facts.ts".into(), LawProblem::NotPositive(ts));
            }
        }
        for (key, v, len) in [
            ("a_d", &self.a_d, n_x.checked_mul(n_x)),
            ("b_d", &self.b_d, n_x.checked_mul(n_u)),
            ("gain", &self.gain, n_u.checked_mul(n_x)),
        ] {
            let Some(v) = v else { continue };
            match len {
                Some(l) if l == v.len() => {}
                Some(l) => {
                    let problem = LawProblem::Length {
                        found: v.len(),
                        expected: l,
                    };
                    return fail(format!("spec_facts.{key}"), problem);
                }
                None => return fail(format!("spec_facts.{key}"), LawProblem::LengthOverflow),
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return fail(format!("spec_facts.{key}[{k}]"), LawProblem::NonFinite);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts() -> SpecFacts {
        SpecFacts {
            u_min: vec![Some(-1.0), None],
            u_max: vec![Some(1.0), Some(2.0)],
            ts: Some(0.1),
            a_d: Some(vec![1.0, 0.0, 0.0, 1.0]),
            b_d: Some(vec![1.0, 0.0, 0.0, 1.0]),
            gain: None,
            parameters: None,
        }
    }

    /// The path of the first problem `validate` finds in `f` (2 states,
    /// 2 inputs).
    fn problem_path(f: &SpecFacts) -> Option<String> {
        f.validate(2, 2).err().map(|e| e.path)
    }

    #[test]
    fn consistent_facts_pass_and_each_inconsistency_is_named() {
        assert_eq!(problem_path(&facts()), None);
        let mut f = facts();
        f.u_min.pop();
        assert_eq!(problem_path(&f).as_deref(), Some("spec_facts.u_min"));
        let mut f = facts();
        f.u_max[0] = Some(-2.0);
        assert_eq!(problem_path(&f).as_deref(), Some("spec_facts.u_min[0]"));
        let mut f = facts();
        f.u_min[1] = Some(f64::NAN);
        assert_eq!(problem_path(&f).as_deref(), Some("spec_facts.u_min[1]"));
        let mut f = facts();
        f.ts = Some(0.0);
        assert_eq!(problem_path(&f).as_deref(), Some("spec_facts.ts"));
        let mut f = facts();
        f.a_d = Some(vec![1.0; 3]);
        assert_eq!(problem_path(&f).as_deref(), Some("spec_facts.a_d"));
        let mut f = facts();
        f.gain = Some(vec![1.0, f64::INFINITY, 0.0, 0.0]);
        assert_eq!(problem_path(&f).as_deref(), Some("spec_facts.gain[1]"));
    }

    #[test]
    fn unbounded_inputs_have_infinite_bounds() {
        let f = facts();
        assert_eq!(f.input_bounds(0), (-1.0, 1.0));
        assert_eq!(f.input_bounds(1), (f64::NEG_INFINITY, 2.0));
        let none = SpecFacts {
            u_min: Vec::new(),
            u_max: Vec::new(),
            ..facts()
        };
        assert_eq!(none.input_bounds(0), (f64::NEG_INFINITY, f64::INFINITY));
    }
}
