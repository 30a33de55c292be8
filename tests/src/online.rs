//! A generated law against the reference controller at sample points.

use mpcgen::pipeline::Problem;
use runtime::{ControlLaw, Scalar};

use crate::reference::Reference;
use crate::sample;
use crate::tol::BOUNDARY_MARGIN;

/// What the comparison found.
#[derive(Debug, Clone, Default)]
pub struct OnlineReport {
    /// Points compared.
    pub points: usize,
    /// Points where the reference is feasible.
    pub feasible: usize,
    /// Feasibility disagreements within [`BOUNDARY_MARGIN`] of the boundary.
    pub near_boundary: usize,
    /// Feasibility disagreements away from the boundary: (point, law says feasible).
    pub disagreements: Vec<(Vec<f64>, bool)>,
    /// Points where `region()` and `control()` disagree on feasibility.
    pub region_mismatches: usize,
    /// Largest |u_law − u_ref| per output.
    pub max_abs_error: Vec<f64>,
    /// Point of the largest scaled error.
    pub worst_point: Vec<f64>,
    /// Largest |u_ref| per output.
    pub max_abs_input: Vec<f64>,
    /// Per-output scale: the input range if bounded, else max(1, max |u_ref|).
    pub scale: Vec<f64>,
    /// max over outputs of max_abs_error / scale.
    pub max_scaled_error: f64,
}

/// The law and reference at the grid and [`sample::RANDOM_POINTS`] random
/// points of the box. The state is rounded to the law's float type first
/// and the reference solved at the rounded state.
pub fn compare<L, R, const NX: usize, const NU: usize>(
    law: &L,
    problem: &Problem,
    reference: &Reference,
) -> Result<OnlineReport, String>
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let lo = &problem.spec.region.lo;
    let hi = &problem.spec.region.hi;
    if lo.len() != NX || problem.spec.n_u() != NU {
        return Err(format!(
            "module dimensions ({NX}, {NU}) differ from the spec's ({}, {})",
            lo.len(),
            problem.spec.n_u()
        ));
    }
    let mut points = sample::grid(lo, hi);
    points.extend(sample::random(lo, hi, sample::RANDOM_POINTS, sample::SEED));
    let mut rep = OnlineReport {
        max_abs_error: vec![0.0; NU],
        max_abs_input: vec![0.0; NU],
        ..Default::default()
    };
    let mut worst = (0.0_f64, vec![]);
    let mut errors = vec![];
    for p in &points {
        let mut x = [R::ZERO; NX];
        for (xi, pi) in x.iter_mut().zip(p) {
            *xi = R::from_f64(*pi);
        }
        let xf: Vec<f64> = x.iter().map(|v| v.to_f64()).collect();
        let u_law = law.control(&x);
        if law.region(&x).is_some() != u_law.is_some() {
            rep.region_mismatches += 1;
        }
        let u_ref = reference.solve(&xf, 0.0)?;
        rep.points += 1;
        match (&u_law, &u_ref) {
            (Some(ul), Some(ur)) => {
                rep.feasible += 1;
                let e: Vec<f64> = ul
                    .iter()
                    .zip(ur)
                    .map(|(a, b)| (a.to_f64() - b).abs())
                    .collect();
                for i in 0..NU {
                    rep.max_abs_error[i] = rep.max_abs_error[i].max(e[i]);
                    rep.max_abs_input[i] = rep.max_abs_input[i].max(ur[i].abs());
                }
                errors.push((xf, e));
            }
            (None, None) => {}
            (Some(_), None) => {
                if reference.solve(&xf, BOUNDARY_MARGIN)?.is_some() {
                    rep.near_boundary += 1;
                } else {
                    rep.disagreements.push((xf, true));
                }
            }
            (None, Some(_)) => {
                rep.feasible += 1;
                if reference.solve(&xf, -BOUNDARY_MARGIN)?.is_none() {
                    rep.near_boundary += 1;
                } else {
                    rep.disagreements.push((xf, false));
                }
            }
        }
    }
    rep.scale = (0..NU)
        .map(|i| match reference.input_bounds(i) {
            (Some(l), Some(h)) if h > l => h - l,
            _ => rep.max_abs_input[i].max(1.0),
        })
        .collect();
    for (xf, e) in errors {
        let s = e
            .iter()
            .zip(&rep.scale)
            .map(|(e, s)| e / s)
            .fold(0.0, f64::max);
        if s > worst.0 {
            worst = (s, xf);
        }
    }
    rep.max_scaled_error = worst.0;
    rep.worst_point = worst.1;
    Ok(rep)
}
