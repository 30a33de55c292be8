//! The DLQR gain (eq. 12-15 of the paper) of `mpcgen::model::dlqr` against
//! hand-derived scalar cases and an independent Riccati iteration.

use conformance::tol::GAIN_TOL;
use conformance::{load, riccati};
use mpcgen::model::dlqr;
use mpcgen::spec;
use nalgebra::DMatrix;

fn scalar(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

/// Scalar DARE checks: `mpcgen` and the test's iteration both give the
/// closed form.
fn check_scalar(a: f64, b: f64, q: f64, r: f64, p_exact: f64) {
    let k_exact = b * p_exact * a / (r + b * b * p_exact);
    let lqr = dlqr(&scalar(a), &scalar(b), &scalar(q), &scalar(r)).expect("dlqr");
    assert!(
        (lqr.p[(0, 0)] - p_exact).abs() < 1e-12,
        "P = {}",
        lqr.p[(0, 0)]
    );
    assert!(
        (lqr.k[(0, 0)] - k_exact).abs() < 1e-12,
        "K = {}",
        lqr.k[(0, 0)]
    );
    let (p, k) = riccati::dare(&scalar(a), &scalar(b), &scalar(q), &scalar(r)).expect("dare");
    assert!((p[(0, 0)] - p_exact).abs() < 1e-12);
    assert!((k[(0, 0)] - k_exact).abs() < 1e-12);
}

#[test]
fn scalar_integrator_golden_ratio() {
    // a = b = q = r = 1: P = 1 + P − P²/(1 + P) ⇒ P² − P − 1 = 0,
    // P = (1 + √5)/2, K = P/(1 + P).
    let p = (1.0 + 5.0_f64.sqrt()) / 2.0;
    check_scalar(1.0, 1.0, 1.0, 1.0, p);
    assert!((p / (1.0 + p) - 1.0 / p).abs() < 1e-15); // K = 1/φ as well
}

#[test]
fn scalar_unstable_plant() {
    // a = 2, b = q = r = 1: P = 1 + 4P − 4P²/(1 + P) ⇒ P² − 4P − 1 = 0,
    // P = 2 + √5, K = 2P/(1 + P), closed loop 2 − K = 2/(1 + P) < 1.
    check_scalar(2.0, 1.0, 1.0, 1.0, 2.0 + 5.0_f64.sqrt());
}

#[test]
fn scalar_with_input_gain_and_weights() {
    // a = 1/2, b = 2, q = 3, r = 4: P = 3 + P/4 − P²/(4 + 4P)
    // ⇒ (3P − 12)(1 + P) = −P² ⇒ 4P² − 9P − 12 = 0 ⇒ P = (9 + √273)/8.
    check_scalar(0.5, 2.0, 3.0, 4.0, (9.0 + 273.0_f64.sqrt()) / 8.0);
}

/// mpcgen's gain against the independent iteration for every model spec.
fn check_spec(name: &str) {
    let problem = load(name);
    let spec::Formulation::Mpc(m) = &problem.spec.formulation else {
        return;
    };
    if m.r.clone().cholesky().is_none() {
        // R = 0 with a Δu weight (a tracking spec): no LQR of (A, B, Q, R).
        eprintln!("{name}: R is singular, no LQR gain");
        return;
    }
    let model = problem.model().expect("model");
    // The state weight of an output cost is CᵀQC.
    let q = m.state_weight();
    let lqr = dlqr(&model.a, &model.b, &q, &m.r).expect("dlqr");
    let (p, k) = riccati::dare(&model.a, &model.b, &q, &m.r).expect("riccati iteration");
    let scale_k = k.amax().max(1.0);
    let scale_p = p.amax().max(1.0);
    assert!(
        (&lqr.k - &k).amax() <= GAIN_TOL * scale_k,
        "{name}: K differs by {:e}\nmpcgen {}\niteration {}",
        (&lqr.k - &k).amax(),
        lqr.k,
        k
    );
    assert!(
        (&lqr.p - &p).amax() <= GAIN_TOL * scale_p,
        "{name}: P differs"
    );
    // Eq. 15 from mpcgen's own P.
    let k15 = (model.b.transpose() * &lqr.p * &model.b + &m.r)
        .try_inverse()
        .expect("BᵀPB + R invertible")
        * model.b.transpose()
        * &lqr.p
        * &model.a;
    assert!(
        (&lqr.k - &k15).amax() <= GAIN_TOL * scale_k,
        "{name}: K is not eq. 15 of P"
    );
    // The spec's terminal weight "lqr" is this P.
    if let spec::Terminal::Lqr = &m.terminal {
        let pp = mpcgen::pipeline::terminal_weight(m, model).expect("terminal weight");
        assert!(
            (pp.as_ref() - &p).amax() <= GAIN_TOL * scale_p,
            "{name}: terminal P differs"
        );
    }
    eprintln!(
        "{name}: |K_mpcgen − K_iter| = {:e}, K = {}",
        (&lqr.k - &k).amax(),
        k
    );
}

#[test]
fn unicycle_dlqr_gain_matches_independent_iteration() {
    check_spec("unicycle_dlqr");
}

#[test]
fn every_model_spec_gain_and_terminal_weight_match() {
    let names = conformance::spec_names();
    assert!(!names.is_empty());
    for name in &names {
        check_spec(name);
    }
}
