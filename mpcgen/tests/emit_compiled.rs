//! The golden modules compiled as the firmware would compile them, against
//! the hand-written law and against the host interpreter of the law IR.

mod emit_common;

#[allow(dead_code)]
#[rustfmt::skip]
#[path = "goldens/one_region.rs"]
mod one_region;
#[allow(dead_code)]
#[rustfmt::skip]
#[path = "goldens/saturated_f32.rs"]
mod saturated_f32;
#[allow(dead_code)]
#[rustfmt::skip]
#[path = "goldens/saturated_f64.rs"]
mod saturated_f64;

#[allow(dead_code)]
#[rustfmt::skip]
#[path = "goldens/lattice_f32.rs"]
mod lattice_f32;
#[allow(dead_code)]
#[rustfmt::skip]
#[path = "goldens/lattice_f64.rs"]
mod lattice_f64;

use mpcgen::ir::FloatKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points sampled from a box slightly larger than the region box, so that
/// out-of-box points are exercised too.
fn points(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| [rng.random_range(-1.2..1.2), rng.random_range(-1.2..1.2)])
        .collect()
}

/// Distance below which a point counts as on a region boundary (the two
/// sides' laws agree there up to the law's slope times this).
const BOUNDARY: f64 = 1e-6;

#[test]
fn saturated_f64_matches_the_hand_written_law() {
    let law = emit_common::saturated(FloatKind::F64, "saturated_f64");
    for x in points(5000, 1) {
        let got = saturated_f64::control(&x);
        let region = saturated_f64::region(&x);
        let s = x[0] + x[1];
        let near = (s.abs() - 0.5).abs() < BOUNDARY
            || x[1].abs() < BOUNDARY
            || (x[0] - 0.9).abs() < BOUNDARY;
        match emit_common::saturated_by_hand(x) {
            None => {
                if !near {
                    assert_eq!(got, None, "at {x:?}");
                    assert_eq!(region, None, "at {x:?}");
                }
            }
            Some((u, r)) => {
                if !near {
                    let got = got.unwrap_or_else(|| panic!("None at feasible {x:?}"));
                    assert!((got[0] - u).abs() <= 1e-12, "u {got:?} vs {u} at {x:?}");
                    assert_eq!(region, Some(r), "at {x:?}");
                }
            }
        }
        // The interpreter reproduces the compiled code exactly.
        let e = law.evaluate_emitted(&x);
        assert_eq!(e.u.map(|u| u[0]), got.map(|u| u[0]), "at {x:?}");
        assert_eq!(e.region, region, "at {x:?}");
    }
}

/// The five-dimensional two-input lattice law (its tree has lattice
/// leaves) compiled in f64 and f32: bit for bit the host interpreter at
/// 5,000 seeded points of a box 10 % larger than the region box, and the
/// law by hand wherever x lies in a region (f64 to 1e-12, f32 to 1e-5).
#[test]
fn lattice_modules_are_reproduced_bit_for_bit() {
    let p = emit_common::lattice();
    let (l64, l32) = (
        emit_common::lattice_law(FloatKind::F64, "lattice_f64"),
        emit_common::lattice_law(FloatKind::F32, "lattice_f32"),
    );
    for law in [&l64, &l32] {
        let lattices = law
            .tree
            .leaves
            .iter()
            .filter(|l| l.lattice.is_some())
            .count();
        assert!(
            lattices > 1 && !law.tree.nodes.is_empty(),
            "{:?}",
            law.tree.stats
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut compared = 0;
    for _ in 0..5000 {
        let x: [f64; 5] = std::array::from_fn(|_| rng.random_range(-1.1..1.1));
        let xf = x.map(|v| v as f32);
        let xr = xf.map(f64::from);
        let got64 = lattice_f64::control(&x);
        let got32 = lattice_f32::control(&xf);
        assert_eq!(
            l64.evaluate_emitted(&x).u,
            got64.map(|u| u.to_vec()),
            "f64 at {x:?}"
        );
        assert_eq!(
            l32.evaluate_emitted(&xr).u,
            got32.map(|u| u.map(f64::from).to_vec()),
            "f32 at {xf:?}"
        );
        let inside = x.iter().all(|v| v.abs() <= 1.0);
        if inside && emit_common::in_some_region(&p, &x) {
            let want = emit_common::lattice_by_hand(&x);
            let got = got64.unwrap_or_else(|| panic!("None at {x:?}"));
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() <= 1e-12, "f64 {got:?} vs {want:?} at {x:?}");
            }
            compared += 1;
        }
        if xr.iter().all(|v| v.abs() <= 1.0) && emit_common::in_some_region(&p, &xr) {
            let want = emit_common::lattice_by_hand(&xr);
            let got = got32.unwrap_or_else(|| panic!("None at {xf:?}"));
            for (g, w) in got.iter().zip(want) {
                assert!((f64::from(*g) - w).abs() <= 1e-5, "f32 {got:?} vs {want:?}");
            }
        }
    }
    assert!(compared > 2500, "{compared} points compared");
}

#[test]
fn saturated_f32_is_reproduced_bit_for_bit() {
    let law = emit_common::saturated(FloatKind::F32, "saturated_f32");
    for x in points(5000, 2) {
        let xf = [x[0] as f32, x[1] as f32];
        let got = saturated_f32::control(&xf);
        let e = law.evaluate_emitted(&[f64::from(xf[0]), f64::from(xf[1])]);
        assert_eq!(e.u.map(|u| u[0]), got.map(|u| f64::from(u[0])), "at {xf:?}");
        assert_eq!(e.region, saturated_f32::region(&xf), "at {xf:?}");
        if let (Some((u, _)), Some(got)) = (
            emit_common::saturated_by_hand([f64::from(xf[0]), f64::from(xf[1])]),
            got,
        ) {
            // f32: |x| <= 1, two products and a sum: a few ulp of 1.
            assert!((f64::from(got[0]) - u).abs() <= 1e-6, "u {got:?} vs {u}");
        }
    }
}

#[test]
fn one_region_law_everywhere_in_the_box() {
    for x in points(2000, 3) {
        let inside = (-1.0..=2.0).contains(&x[0]) && (-1.0..=1.0).contains(&x[1]);
        let got = one_region::control(&x);
        if inside {
            let u = got.unwrap()[0];
            assert!((u - (-0.5 * x[0] - x[1] + 0.25)).abs() <= 1e-15);
            assert_eq!(one_region::region(&x), Some(0));
        } else {
            assert_eq!(got, None);
            assert_eq!(one_region::region(&x), None);
        }
    }
    assert_eq!(one_region::DEPTH, 0);
}

#[test]
fn non_finite_and_out_of_box_inputs_are_none() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1.0 + 1e-9, -1.5] {
        for x in [[bad, 0.0], [0.0, bad]] {
            assert_eq!(saturated_f64::control(&x), None, "{x:?}");
            assert_eq!(saturated_f64::region(&x), None, "{x:?}");
            let xf = [x[0] as f32, x[1] as f32];
            if !(xf[0].abs() <= 1.0 && xf[1].abs() <= 1.0) {
                assert_eq!(saturated_f32::control(&xf), None, "{xf:?}");
            }
        }
    }
    // Infeasible but in the box (x1 > 0.9).
    assert_eq!(saturated_f64::control(&[0.95, -0.9]), None);
    assert_eq!(saturated_f32::control(&[0.95, -0.9]), None);
    assert_eq!(saturated_f64::region(&[0.95, -0.9]), None);
    assert_eq!(saturated_f64::N_REGIONS, 4);
}
