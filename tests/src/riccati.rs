//! An independent DARE solution: plain value iteration of the Riccati
//! difference equation (not `mpcgen`'s doubling algorithm),
//!
//! P_{k+1} = Q + AᵀP_kA − AᵀP_kB (R + BᵀP_kB)⁻¹ BᵀP_kA,   P_0 = Q,
//!
//! which converges to the stabilising solution S∞ for stabilisable (A, B)
//! and detectable (A, Q^½); K = (BᵀS∞B + R)⁻¹BᵀS∞A (eq. 15 of the paper).

use nalgebra::DMatrix;

use crate::tol::RICCATI_TOL;

/// Iterations before giving up (each is a few small matrix products).
const MAX_ITER: usize = 1_000_000;

/// The stabilising P and the gain K, or `None` if the iteration did not
/// converge.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let mut p = q.clone();
    for _ in 0..MAX_ITER {
        let k = gain(a, b, r, &p)?;
        let next = q + a.transpose() * &p * a - a.transpose() * &p * b * &k;
        let next = (&next + next.transpose()) * 0.5;
        let delta = (&next - &p).amax();
        p = next;
        if delta <= RICCATI_TOL * p.amax().max(1.0) {
            let k = gain(a, b, r, &p)?;
            return Some((p, k));
        }
    }
    None
}

/// K = (R + BᵀPB)⁻¹ BᵀPA.
pub fn gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let s = r + b.transpose() * p * b;
    let chol = s.cholesky()?;
    Some(chol.solve(&(b.transpose() * p * a)))
}
