//! Closed-loop simulation of x⁺ = A x + B u, through the runtime's
//! [`runtime::Controller`] (explicit law) or the reference (online MPC).

use mpcgen::pipeline::Problem;
use mpcgen::spec;
use nalgebra::{DMatrix, DVector};
use runtime::{ControlLaw, Controller, Fallback, InputBounds, Scalar, Source};

use crate::reference::Reference;

/// The plant and the stage cost of a model spec.
#[derive(Debug, Clone)]
pub struct Plant {
    /// A.
    pub a: DMatrix<f64>,
    /// B.
    pub b: DMatrix<f64>,
    /// Q.
    pub q: DMatrix<f64>,
    /// R.
    pub r: DMatrix<f64>,
    /// Input bounds (lower, upper; None: unbounded).
    pub u_bounds: Vec<(Option<f64>, Option<f64>)>,
    /// State bounds, k ≥ 1.
    pub x_bounds: Vec<(Option<f64>, Option<f64>)>,
}

impl Plant {
    /// The plant of a model spec; `None` for a raw mpQP spec.
    pub fn of(problem: &Problem) -> Option<Plant> {
        let spec::Formulation::Mpc(m) = &problem.spec.formulation else {
            return None;
        };
        let model = problem.model()?;
        let zip = |lo: &Vec<Option<f64>>, hi: &Vec<Option<f64>>| {
            lo.iter()
                .copied()
                .zip(hi.iter().copied())
                .collect::<Vec<_>>()
        };
        Some(Plant {
            a: model.a.clone(),
            b: model.b.clone(),
            q: m.q.clone(),
            r: m.r.clone(),
            u_bounds: zip(&m.u_min, &m.u_max),
            x_bounds: zip(&m.x_min, &m.x_max),
        })
    }

    /// A x + B u.
    pub fn next(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        let v = &self.a * DVector::from_column_slice(x) + &self.b * DVector::from_column_slice(u);
        v.iter().copied().collect()
    }

    /// xᵀQx + uᵀRu.
    pub fn stage_cost(&self, x: &[f64], u: &[f64]) -> f64 {
        let x = DVector::from_column_slice(x);
        let u = DVector::from_column_slice(u);
        (x.transpose() * &self.q * &x)[0] + (u.transpose() * &self.r * &u)[0]
    }

    /// Largest violation of the input bounds by `u` (0 when satisfied).
    pub fn input_violation(&self, u: &[f64]) -> f64 {
        violation(&self.u_bounds, u)
    }

    /// Largest violation of the state bounds by `x` (0 when satisfied).
    pub fn state_violation(&self, x: &[f64]) -> f64 {
        violation(&self.x_bounds, x)
    }
}

fn violation(bounds: &[(Option<f64>, Option<f64>)], v: &[f64]) -> f64 {
    bounds
        .iter()
        .zip(v)
        .map(|(&(lo, hi), &x)| {
            let below = lo.map_or(0.0, |l| l - x);
            let above = hi.map_or(0.0, |h| x - h);
            below.max(above).max(0.0)
        })
        .fold(0.0, f64::max)
}

/// One closed-loop run.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// x_0 … x_T.
    pub states: Vec<Vec<f64>>,
    /// u_0 … u_{T−1}.
    pub inputs: Vec<Vec<f64>>,
    /// Σ_{k<T} x_kᵀQx_k + u_kᵀRu_k.
    pub cost: f64,
    /// Steps where the runtime's input did not come from the law.
    pub fallback_steps: usize,
}

impl Trajectory {
    /// Whether every state stays inside the box shrunk by `margin` (a
    /// fraction of each side's width) on every face.
    pub fn inside(&self, lo: &[f64], hi: &[f64], margin: f64) -> bool {
        self.states.iter().all(|x| {
            x.iter().zip(lo.iter().zip(hi)).all(|(v, (l, h))| {
                let m = margin * (h - l);
                *v >= l + m && *v <= h - m
            })
        })
    }

    /// max_i |x_T,i|.
    pub fn final_norm(&self) -> f64 {
        self.states
            .last()
            .map_or(f64::INFINITY, |x| x.iter().fold(0.0, |m, v| m.max(v.abs())))
    }
}

/// The spec's input bounds as runtime [`InputBounds`] (unbounded entries ±∞).
pub fn runtime_bounds<R: Scalar, const NU: usize>(plant: &Plant) -> InputBounds<R, NU> {
    let inf = f64::INFINITY;
    let mut lo = [R::ZERO; NU];
    let mut hi = [R::ZERO; NU];
    for (i, &(l, h)) in plant.u_bounds.iter().enumerate().take(NU) {
        lo[i] = R::from_f64(l.unwrap_or(-inf));
        hi[i] = R::from_f64(h.unwrap_or(inf));
    }
    match InputBounds::new(lo, hi) {
        Ok(b) => b,
        Err(e) => panic!("spec input bounds: {e}"),
    }
}

/// `steps` steps from `x0` with the explicit law inside a runtime
/// controller (spec input bounds, zero fallback); the plant runs in f64.
pub fn explicit<L, R, const NX: usize, const NU: usize>(
    law: L,
    plant: &Plant,
    x0: &[f64],
    steps: usize,
) -> Trajectory
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let mut ctl = Controller::new(law, runtime_bounds(plant), Fallback::Zero);
    let mut x = x0.to_vec();
    let mut t = Trajectory {
        states: vec![x.clone()],
        inputs: vec![],
        cost: 0.0,
        fallback_steps: 0,
    };
    for _ in 0..steps {
        let mut xr = [R::ZERO; NX];
        for (a, b) in xr.iter_mut().zip(&x) {
            *a = R::from_f64(*b);
        }
        let out = ctl.step(&xr);
        if out.source != Source::Law {
            t.fallback_steps += 1;
        }
        let u: Vec<f64> = out.u.iter().map(|v| v.to_f64()).collect();
        t.cost += plant.stage_cost(&x, &u);
        x = plant.next(&x, &u);
        t.inputs.push(u);
        t.states.push(x.clone());
    }
    t
}

/// `steps` steps from `x0` with the online reference; `None` if the online
/// problem becomes infeasible along the way.
pub fn online(
    reference: &Reference,
    plant: &Plant,
    x0: &[f64],
    steps: usize,
) -> Result<Option<Trajectory>, String> {
    let mut x = x0.to_vec();
    let mut t = Trajectory {
        states: vec![x.clone()],
        inputs: vec![],
        cost: 0.0,
        fallback_steps: 0,
    };
    for _ in 0..steps {
        let Some(u) = reference.solve(&x, 0.0)? else {
            return Ok(None);
        };
        t.cost += plant.stage_cost(&x, &u);
        x = plant.next(&x, &u);
        t.inputs.push(u);
        t.states.push(x.clone());
    }
    Ok(Some(t))
}
