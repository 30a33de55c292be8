//! Every generated module's `control()` against the online solve of its
//! spec's problem (the uncondensed reference of `conformance::reference`),
//! on a seeded grid and 10,000 seeded random points of the region box.

use conformance::online::{compare, OnlineReport};
use conformance::reference::Reference;
use conformance::sample;
use conformance::tol::{F32_LAW_TOL, F64_LAW_TOL};
use conformance::{load, spec_names};
use mpcgen::verify::OnlineSolver;
use runtime::{ControlLaw, Scalar};

/// The law of module `name` against its spec's reference.
fn check<L, R, const NX: usize, const NU: usize>(law: &L, name: &str)
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let problem = load(name);
    let reference = Reference::of(&problem).unwrap_or_else(|e| panic!("{name}: {e}"));
    let rep: OnlineReport =
        compare(law, &problem, &reference).unwrap_or_else(|e| panic!("{name}: {e}"));
    let f64_law = core::mem::size_of::<R>() == 8;
    let tol = if f64_law { F64_LAW_TOL } else { F32_LAW_TOL };
    eprintln!(
        "{name}: {} points, {} feasible, {} near the boundary, max error {:.3e} of scale {:?} \
         (abs {:?}) at {:?}",
        rep.points,
        rep.feasible,
        rep.near_boundary,
        rep.max_scaled_error,
        rep.scale,
        rep.max_abs_error,
        rep.worst_point
    );
    assert!(
        rep.disagreements.is_empty(),
        "{name}: {} feasibility disagreements away from the boundary, first {:?}",
        rep.disagreements.len(),
        rep.disagreements.first()
    );
    assert_eq!(
        rep.region_mismatches, 0,
        "{name}: region() and control() disagree"
    );
    // Not vacuous: the bulk of the box is feasible for every shipped spec.
    assert!(
        rep.feasible * 2 > rep.points,
        "{name}: only {} of {} points feasible",
        rep.feasible,
        rep.points
    );
    assert!(
        rep.max_scaled_error <= tol,
        "{name}: error {:e} > {tol:e} (scaled) at {:?}",
        rep.max_scaled_error,
        rep.worst_point
    );
}

macro_rules! online_test {
    ($name:ident) => {
        #[test]
        fn $name() {
            check(&conformance::laws::$name::Law, stringify!($name));
        }
    };
}

generated::for_each_module!(online_test);

/// Largest difference between `mpcgen`'s condensed online solve and the
/// uncondensed reference, relative to max(1, |u|): both solve the same
/// strictly convex QP to gaps of ~1e-8 or better.
const CONDENSING_TOL: f64 = 1e-6;

/// `mpcgen`'s condensing and online solver against the uncondensed
/// reference, on the grid of every MPC spec (checks the condensed mpQP
/// that both the explicit law and `mpcgen verify` start from).
#[test]
fn condensed_online_solve_matches_uncondensed_reference() {
    for name in spec_names() {
        let problem = load(&name);
        if problem.is_dlqr() {
            continue;
        }
        let reference = Reference::of(&problem).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut online = OnlineSolver::new(problem.mpqp().expect("an MPC spec"));
        let (mut worst, mut feasible, mut points) = (0.0_f64, 0, 0);
        for x in sample::grid(&problem.spec.region.lo, &problem.spec.region.hi) {
            let a = online.solve(&x).unwrap_or_else(|e| panic!("{name}: {e}"));
            let b = reference
                .solve(&x, 0.0)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            points += 1;
            match (a, b) {
                (Some(a), Some(b)) => {
                    feasible += 1;
                    for (ai, bi) in a.iter().zip(&b) {
                        worst = worst.max((ai - bi).abs() / bi.abs().max(1.0));
                    }
                }
                (None, None) => {}
                (a, b) => {
                    // Tolerated only at the boundary of the feasible set.
                    let loose = reference.solve(&x, 1e-6).unwrap_or_else(|e| panic!("{e}"));
                    let tight = reference.solve(&x, -1e-6).unwrap_or_else(|e| panic!("{e}"));
                    assert!(
                        loose.is_some() && tight.is_none(),
                        "{name}: condensed {:?} vs reference {:?} at {x:?}",
                        a.is_some(),
                        b.is_some()
                    );
                }
            }
        }
        eprintln!("{name}: {points} grid points, {feasible} feasible, max diff {worst:.3e}");
        assert!(feasible > 0, "{name}: no feasible grid point");
        assert!(
            worst <= CONDENSING_TOL,
            "{name}: condensed vs uncondensed {worst:e}"
        );
    }
}
