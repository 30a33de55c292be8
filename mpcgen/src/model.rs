//! Models: exact zero-order-hold discretisation, the unicycle error model, and
//! the discrete algebraic Riccati equation (terminal weight and DLQR).
//!
//! Every matrix function here checks what it is given and what it returns:
//! a non-finite or overflowing result is a [`ModelError`], never a NaN
//! passed on, and the iterative decompositions (Schur, SVD) are capped
//! ([`crate::spec::eig_max_iter`]), so a hostile model cannot make nalgebra
//! panic or iterate forever.

use nalgebra::{Complex, DMatrix, DVector, Schur, SVD};
use thiserror::Error;

use crate::spec::{eig_max_iter, ModelSpec, MAX_MAGNITUDE};

/// The DARE iteration stops when successive iterates differ by less than
/// `DARE_TOL · max(1, |P|_max)`: the doubling algorithm converges
/// quadratically, so this is reached within a few steps past round-off.
pub const DARE_TOL: f64 = 1e-13;

/// Doubling steps before giving up: each step squares the convergence
/// factor, so 200 steps cover any closed-loop spectral radius not within
/// 1e-300 of the unit circle.
pub const DARE_MAX_ITER: usize = 200;

/// An eigenvalue with `|λ| >= 1 - UNSTABLE_TOL` is treated as not
/// asymptotically stable in the stabilisability (PBH) test, so marginally
/// stable modes (integrators, λ = 1) must be controllable.
pub const UNSTABLE_TOL: f64 = 1e-9;

/// In the PBH test, `[A - λI, B]` has full row rank when its smallest singular
/// value exceeds `PBH_RANK_TOL · max(1, |[A, B]|_max)`.
pub const PBH_RANK_TOL: f64 = 1e-9;

/// Why a model could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// (A, B) is not stabilisable: an unstable mode cannot be moved.
    #[error(
        "(A, B) is not stabilisable: the mode at eigenvalue {re:.6}{im:+.6}i cannot be controlled"
    )]
    NotStabilisable {
        /// Real part of the offending eigenvalue.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// The Riccati iteration did not converge to a stabilising solution.
    #[error("the Riccati equation has no stabilising solution (iteration did not converge)")]
    NoStabilisingSolution,
    /// The zero-order hold `exp([A B; 0 0]·ts)` overflows or has an entry
    /// above [`MAX_MAGNITUDE`].
    #[error(
        "the discretised model exp([A B; 0 0]·ts) has an entry of magnitude {largest:e} \
         (at most {MAX_MAGNITUDE:e}): the sampling time is too long for these dynamics"
    )]
    Discretisation {
        /// The largest magnitude found (infinite or NaN when it overflowed).
        largest: f64,
    },
    /// A matrix computed on the way (`what`) is not finite.
    #[error("{what} is not finite: the model's numbers are too large")]
    NonFinite {
        /// What was computed.
        what: &'static str,
    },
    /// An iterative decomposition did not converge within its cap.
    #[error("{what} did not converge in {iterations} iterations")]
    NoConvergence {
        /// The decomposition.
        what: &'static str,
        /// The cap.
        iterations: usize,
    },
}

fn finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// The eigenvalues of `a` from its real Schur form, the iteration capped by
/// [`eig_max_iter`]; `what` names the matrix in the error.
pub fn eigenvalues(
    a: &DMatrix<f64>,
    what: &'static str,
) -> Result<DVector<Complex<f64>>, ModelError> {
    if !finite(a) {
        return Err(ModelError::NonFinite { what });
    }
    let iterations = eig_max_iter(a.nrows());
    let eig = Schur::try_new(a.clone(), f64::EPSILON, iterations)
        .map(|s| s.complex_eigenvalues())
        .ok_or(ModelError::NoConvergence { what, iterations })?;
    if eig.iter().all(|l| l.re.is_finite() && l.im.is_finite()) {
        Ok(eig)
    } else {
        Err(ModelError::NonFinite { what })
    }
}

/// A discrete linear model `x⁺ = A x + B u`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteModel {
    /// A (n×n).
    pub a: DMatrix<f64>,
    /// B (n×m).
    pub b: DMatrix<f64>,
}

/// Exact zero-order hold: `[Ad Bd; 0 I] = exp([A B; 0 0] · ts)`. The
/// result's entries must be finite and at most [`MAX_MAGNITUDE`], the bound
/// a discrete spec's model has.
pub fn zero_order_hold(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    ts: f64,
) -> Result<DiscreteModel, ModelError> {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = DMatrix::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    blk.view_mut((0, n), (n, m)).copy_from(&(b * ts));
    // nalgebra's scaling and squaring takes log2 of the exponent's norm
    // squarings: a non-finite exponent would make that count unbounded.
    if !finite(&blk) {
        return Err(ModelError::Discretisation {
            largest: f64::INFINITY,
        });
    }
    let e = blk.exp();
    let largest = e.iter().fold(0.0f64, |m, x| {
        if x.is_finite() {
            m.max(x.abs())
        } else {
            f64::INFINITY
        }
    });
    // (A NaN entry counts as infinite, so `largest` is never NaN.)
    if largest > MAX_MAGNITUDE {
        return Err(ModelError::Discretisation { largest });
    }
    Ok(DiscreteModel {
        a: e.view((0, 0), (n, n)).into_owned(),
        b: e.view((0, n), (n, m)).into_owned(),
    })
}

/// The continuous unicycle error model (`SPEC-FORMAT.md`), state
/// e = (x_e, y_e, θ_e), input (u_v, u_ω), linearised at zero error.
pub fn unicycle_error_continuous(v_ref: f64, w_ref: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(3, 3, &[0.0, w_ref, 0.0, -w_ref, 0.0, v_ref, 0.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    (a, b)
}

/// The discrete model of a spec's `model` key.
pub fn discretise(model: &ModelSpec) -> Result<DiscreteModel, ModelError> {
    match model {
        ModelSpec::Discrete { a, b } => Ok(DiscreteModel {
            a: a.clone(),
            b: b.clone(),
        }),
        ModelSpec::Continuous { a, b, ts } => zero_order_hold(a, b, *ts),
        ModelSpec::UnicycleError { v_ref, w_ref, ts } => {
            let (a, b) = unicycle_error_continuous(*v_ref, *w_ref);
            zero_order_hold(&a, &b, *ts)
        }
    }
}

/// Sweeps of the balancing iteration ([`balancing`]) at most: it
/// converges in a few sweeps (each brings every row and column pair within
/// a factor of two), and the cap bounds it on any input.
pub const BALANCE_MAX_SWEEPS: usize = 100;

/// The diagonal `d` (powers of two) of a state scaling x = D x̃ under which
/// `D⁻¹ A D` has each row's and column's off-diagonal 1-norms within a
/// factor of about two of each other (Osborne's balancing, as LAPACK's
/// `gebal` without permutations). Powers of two make the scaling exact, and
/// a similarity keeps A's eigenvalues and (A, B)'s stabilisability, while
/// a state in millimetres beside one in kilometres no longer decides the
/// rank tests.
pub fn balancing(a: &DMatrix<f64>) -> DVector<f64> {
    let n = a.nrows();
    let mut d = DVector::from_element(n, 1.0);
    let mut m = a.clone();
    for _ in 0..BALANCE_MAX_SWEEPS {
        let mut changed = false;
        for i in 0..n {
            let off = |v: nalgebra::DVectorView<'_, f64>| -> f64 {
                v.iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, x)| x.abs())
                    .sum()
            };
            let c = off(m.column(i));
            let r = off(m.row(i).transpose().as_view());
            if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
                continue;
            }
            let (mut cs, mut rs, mut f) = (c, r, 1.0_f64);
            while cs < rs / 2.0 && f < 1e150 {
                cs *= 2.0;
                rs /= 2.0;
                f *= 2.0;
            }
            while cs >= rs * 2.0 && f > 1e-150 {
                cs /= 2.0;
                rs *= 2.0;
                f /= 2.0;
            }
            if cs + rs < 0.95 * (c + r) {
                // Column i times f, row i divided by f: D⁻¹ A D with d_i·f.
                d[i] *= f;
                m.column_mut(i).scale_mut(f);
                m.row_mut(i).scale_mut(1.0 / f);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// PBH test: every eigenvalue λ of A with |λ| >= 1 has rank [A - λI, B] = n,
/// decided in the balanced coordinates of [`balancing`] (with B's columns
/// at unit scale), where the rank tolerance means the same for every state
/// whatever its units.
pub fn check_stabilisable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), ModelError> {
    let n = a.nrows();
    if !finite(b) {
        return Err(ModelError::NonFinite { what: "B" });
    }
    if !finite(a) {
        return Err(ModelError::NonFinite { what: "A" });
    }
    let d = balancing(a);
    let a = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    let mut b = DMatrix::from_fn(n, b.ncols(), |i, j| b[(i, j)] / d[i]);
    for mut col in b.column_iter_mut() {
        let norm = col.amax();
        if norm > 0.0 {
            col /= norm;
        }
    }
    let (a, b) = (&a, &b);
    let scale = a.amax().max(b.amax()).max(1.0);
    for lam in eigenvalues(a, "the eigenvalues of A")?.iter() {
        if lam.norm() < 1.0 - UNSTABLE_TOL {
            continue;
        }
        let mut m = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = Complex::new(a[(i, j)], 0.0);
            }
            m[(i, i)] -= lam;
            for j in 0..b.ncols() {
                m[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
            }
        }
        // Rank of an n×(n+m) matrix: its n singular values of m·mᴴ's square roots.
        let gram = &m * m.adjoint();
        let what = "the singular values of [A - λI, B]";
        if !gram.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
            return Err(ModelError::NonFinite { what });
        }
        let iterations = eig_max_iter(n);
        let sv = SVD::try_new_unordered(gram, false, false, f64::EPSILON, iterations)
            .ok_or(ModelError::NoConvergence { what, iterations })?
            .singular_values;
        if !sv.iter().all(|s| s.is_finite()) {
            return Err(ModelError::NonFinite { what });
        }
        let smallest = sv.iter().cloned().fold(f64::INFINITY, f64::min).sqrt();
        if smallest <= PBH_RANK_TOL * scale {
            return Err(ModelError::NotStabilisable {
                re: lam.re,
                im: lam.im,
            });
        }
    }
    Ok(())
}

/// An infinite-horizon LQR solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    /// Gain K = (BᵀPB + R)⁻¹BᵀPA (eq. 14 of the paper), u = -K x.
    pub k: DMatrix<f64>,
    /// Stabilising DARE solution P (S∞ of eq. 15).
    pub p: DMatrix<f64>,
}

/// Solves the DARE `P = AᵀPA − AᵀPB(BᵀPB + R)⁻¹BᵀPA + Q` for its stabilising
/// solution with the structured doubling algorithm, and returns the DLQR gain.
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Lqr, ModelError> {
    check_stabilisable(a, b)?;
    let n = a.nrows();
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or(ModelError::NoStabilisingSolution)?;
    // SDA (Chu, Fan, Lin 2005): A_0 = A, G_0 = B R⁻¹ Bᵀ, H_0 = Q.
    let mut ak = a.clone();
    let mut gk = b * &r_inv * b.transpose();
    let mut hk = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut converged = false;
    for _ in 0..DARE_MAX_ITER {
        let w = &eye + &gk * &hk;
        let w_inv = w.try_inverse().ok_or(ModelError::NoStabilisingSolution)?;
        let v1 = &w_inv * &ak; // (I + G H)⁻¹ A
        let v2 = &gk * w_inv.transpose(); // G (I + H G)⁻¹
        let a_next = &ak * &v1;
        let g_next = &gk + &ak * &v2 * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &v1;
        let delta = (&h_next - &hk).amax();
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !hk.iter().all(|x| x.is_finite()) {
            return Err(ModelError::NoStabilisingSolution);
        }
        if delta <= DARE_TOL * hk.amax().max(1.0) {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(ModelError::NoStabilisingSolution);
    }
    let p = (&hk + hk.transpose()) * 0.5;
    let btpb = b.transpose() * &p * b + r;
    let k = btpb
        .try_inverse()
        .ok_or(ModelError::NoStabilisingSolution)?
        * b.transpose()
        * &p
        * a;
    // The solution must stabilise: spectral radius of A - BK below one.
    let closed = a - b * &k;
    if !finite(&k) {
        return Err(ModelError::NoStabilisingSolution);
    }
    let rho = eigenvalues(&closed, "the eigenvalues of A - BK")?
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    if rho >= 1.0 {
        return Err(ModelError::NoStabilisingSolution);
    }
    Ok(Lqr { k, p })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A coupled plant with an unstable mode controlled through the
    /// coupling, in units 10^10 apart (x' = diag(1e-5, 1e5) x): the same
    /// plant, stabilisable (the unbalanced rank test called it not), and
    /// the LQR gain is the unscaled one's in the new units. With the
    /// coupling cut, the unstable mode is refused in either units.
    #[test]
    fn stabilisability_does_not_depend_on_the_units() {
        let a = DMatrix::from_row_slice(2, 2, &[1.2, 0.3, 0.4, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let t = [1e-5, 1e5];
        let scaled = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
            (
                DMatrix::from_fn(2, 2, |i, j| a[(i, j)] * t[i] / t[j]),
                DMatrix::from_fn(2, 1, |i, j| b[(i, j)] * t[i]),
            )
        };
        let (sa, sb) = scaled(&a, &b);
        check_stabilisable(&a, &b).expect("stabilisable");
        check_stabilisable(&sa, &sb).expect("the same plant");
        let d = balancing(&sa);
        assert!(d.iter().all(|v| v.log2().fract() == 0.0), "{d:?}");
        let q = DMatrix::identity(2, 2);
        let sq = DMatrix::from_fn(2, 2, |i, j| q[(i, j)] / (t[i] * t[j]));
        let r = DMatrix::from_element(1, 1, 0.5);
        let k = dlqr(&a, &b, &q, &r).expect("lqr").k;
        let sk = dlqr(&sa, &sb, &sq, &r).expect("lqr in the new units").k;
        for j in 0..2 {
            let rel = (sk[(0, j)] * t[j] - k[(0, j)]).abs() / k[(0, j)].abs();
            assert!(
                rel < 1e-6,
                "gain {j}: {} against {}",
                sk[(0, j)] * t[j],
                k[(0, j)]
            );
        }
        let cut = DMatrix::from_row_slice(2, 2, &[1.2, 0.0, 0.4, 0.5]);
        let (sc, sb) = scaled(&cut, &b);
        assert!(matches!(
            check_stabilisable(&cut, &b),
            Err(ModelError::NotStabilisable { .. })
        ));
        assert!(matches!(
            check_stabilisable(&sc, &sb),
            Err(ModelError::NotStabilisable { .. })
        ));
    }

    #[test]
    fn zoh_of_double_integrator_matches_hand_derivation() {
        // ẋ1 = x2, ẋ2 = u: Ad = [[1, T], [0, 1]], Bd = [[T²/2], [T]].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let t = 0.3;
        let d = zero_order_hold(&a, &b, t).unwrap();
        let ad = DMatrix::from_row_slice(2, 2, &[1.0, t, 0.0, 1.0]);
        let bd = DMatrix::from_row_slice(2, 1, &[t * t / 2.0, t]);
        assert!((d.a - ad).amax() < 1e-14);
        assert!((d.b - bd).amax() < 1e-14);
    }

    #[test]
    fn zoh_of_scalar_decay_matches_closed_form() {
        // ẋ = -2x + u: Ad = e^{-2T}, Bd = (1 - e^{-2T})/2.
        let a = DMatrix::from_element(1, 1, -2.0);
        let b = DMatrix::from_element(1, 1, 1.0);
        let d = zero_order_hold(&a, &b, 0.5).unwrap();
        let e = (-1.0f64).exp();
        assert!((d.a[(0, 0)] - e).abs() < 1e-14);
        assert!((d.b[(0, 0)] - (1.0 - e) / 2.0).abs() < 1e-14);
    }

    #[test]
    fn unicycle_error_discretisation_matches_hand_derivation() {
        // w = 0: ẏ = v θ, θ̇ = u_ω ⇒ over T: y += v T θ + v T²/2 u_ω.
        let (v, t) = (0.3, 0.1);
        let (a, b) = unicycle_error_continuous(v, 0.0);
        let d = zero_order_hold(&a, &b, t).unwrap();
        let ad = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, v * t, 0.0, 0.0, 1.0]);
        let bd = DMatrix::from_row_slice(3, 2, &[t, 0.0, 0.0, v * t * t / 2.0, 0.0, t]);
        assert!((d.a - ad).amax() < 1e-14);
        assert!((d.b - bd).amax() < 1e-14);
    }

    #[test]
    fn scalar_dlqr_matches_closed_form() {
        // a = b = q = r = 1: P² - P - 1 = 0 ⇒ P = (1+√5)/2, K = P/(1+P).
        let one = DMatrix::from_element(1, 1, 1.0);
        let l = dlqr(&one, &one, &one, &one).unwrap();
        let p = (1.0 + 5f64.sqrt()) / 2.0;
        assert!((l.p[(0, 0)] - p).abs() < 1e-12);
        assert!((l.k[(0, 0)] - p / (1.0 + p)).abs() < 1e-12);
    }

    #[test]
    fn an_overflowing_zero_order_hold_is_an_error() {
        // exp(1000) overflows; exp(40) ≈ 2e17 is above the bound.
        let one = DMatrix::from_element(1, 1, 1.0);
        for ts in [1000.0, 40.0] {
            assert!(
                matches!(
                    zero_order_hold(&one, &one, ts),
                    Err(ModelError::Discretisation { .. })
                ),
                "ts = {ts}"
            );
        }
        let nan = DMatrix::from_element(1, 1, f64::NAN);
        assert!(zero_order_hold(&nan, &one, 1.0).is_err());
        // A 2×2 block takes nalgebra's Padé path (not the scalar shortcut).
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1e12, -1e12, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        assert!(zero_order_hold(&a, &b, 1e12).is_err());
    }

    #[test]
    fn non_finite_models_are_refused_without_a_decomposition() {
        // Unchecked, a NaN makes nalgebra's Schur iteration run forever, and
        // an overflowing Gram matrix makes its SVD panic ("Singular value was
        // NaN").
        let b = DMatrix::from_element(2, 1, 1.0);
        for bad in [f64::NAN, f64::INFINITY] {
            let a = DMatrix::from_row_slice(2, 2, &[1.0, bad, 0.0, 1.0]);
            assert!(matches!(
                check_stabilisable(&a, &b),
                Err(ModelError::NonFinite { .. })
            ));
        }
        let a = DMatrix::from_row_slice(2, 2, &[1e300, 1e300, 0.0, 1.0]);
        assert!(matches!(
            check_stabilisable(&a, &b),
            Err(ModelError::NonFinite { .. })
        ));
    }

    #[test]
    fn large_finite_models_end_with_an_answer() {
        // Entries at the spec's bound: an answer (either way), no panic.
        let a = DMatrix::from_row_slice(2, 2, &[1e12, -1e12, 1e12, 1e12]);
        let b = DMatrix::from_row_slice(2, 1, &[1e12, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1e-12);
        let _ = dlqr(&a, &b, &q, &r);
        assert!(eigenvalues(&a, "A").is_ok());
    }

    #[test]
    fn unstabilisable_pair_is_refused() {
        // The second state is unstable (2) and not reached by u.
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 2.0]);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(matches!(
            dlqr(&a, &b, &q, &r),
            Err(ModelError::NotStabilisable { .. })
        ));
    }
}
