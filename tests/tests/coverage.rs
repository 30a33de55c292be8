//! `mpcgen::coverage::leaf_points`, what `scripts/firmware-check.sh`
//! measures each leaf with: a state on every walk of a tree. Against a
//! hand-made 1-D partition (the states are the midpoints of the cells'
//! intervals, computed here from the tree's planes), and on every
//! committed law checked by `conformance::cover` (the walks counted there,
//! the `f64` planes and the reference evaluation); the corpus test
//! (`corpus.rs`) checks the same on the random problems.

use conformance::cover;
use mpcgen::coverage::leaf_points;
use mpcgen::geometry::Bounds;
use mpcgen::ir::{ControllerKind, ExplicitLaw, FloatKind, Provenance};
use mpcgen::partition::{AffineLaw, CriticalRegion, Halfspace, Partition, SolveStats};
use mpcgen::pipeline;

/// The LP's centre of an interval against its midpoint: Clarabel's
/// interior-point tolerance (1e-8) on an O(1) box, with margin.
const CENTRE_TOL: f64 = 1e-6;

fn provenance(name: &str) -> Provenance {
    Provenance {
        name: name.into(),
        spec_file: format!("specs/{name}.json"),
        spec_hash: "cd".repeat(32),
        tool_version: "test".into(),
    }
}

fn region(halfspaces: Vec<Halfspace>, f: f64, g: f64, interior: f64) -> CriticalRegion {
    CriticalRegion {
        active_set: vec![],
        halfspaces,
        law: AffineLaw {
            f: vec![f],
            g: vec![g],
        },
        interior_point: vec![interior],
        inscribed_radius: 0.5,
        bounds: None,
    }
}

/// Box [-3, 3]: u = 1 on x <= -1, u = -x on [-1, 1], u = -1 on x >= 1
/// (the saturated negative feedback), the feasible set ending at 2.5.
fn saturated_line() -> ExplicitLaw {
    let h = |a: f64, b: f64| Halfspace { a: vec![a], b };
    let p = Partition {
        n_theta: 1,
        n_out: 1,
        region: Bounds {
            lo: vec![-3.0],
            hi: vec![3.0],
        },
        regions: vec![
            region(vec![h(1.0, -1.0)], 0.0, 1.0, -2.0),
            region(vec![h(-1.0, 1.0), h(1.0, 1.0)], -1.0, 0.0, 0.0),
            region(vec![h(-1.0, -1.0), h(1.0, 2.5)], 0.0, -1.0, 1.75),
        ],
        boundary: vec![h(1.0, 2.5)],
        stats: SolveStats {
            candidates: 3,
            lps: 0,
            qps: 0,
            licq_rejected: 0,
            lower_dimensional: 0,
            seconds: 0.0,
        },
    };
    pipeline::law_from_partition(
        provenance("saturated_line"),
        ControllerKind::Mpc,
        FloatKind::F64,
        &p,
    )
    .expect("law tables")
}

#[test]
fn one_dimensional_states_are_the_midpoints_of_the_cells() {
    let law = saturated_line();
    let cover = leaf_points(&law).expect("LPs solve");
    let all = cover::walks(&law);
    assert_eq!(cover.walks, all.len());
    assert!(
        cover.flat.is_empty() && cover.missed.is_empty(),
        "{cover:?}"
    );
    // A 1-D cell is an interval: the box cut by each test x <= b/a (below,
    // a > 0) or x >= b/a; with its leaf's region (also an interval) the
    // largest ball is centred at the midpoint.
    let mut expected = Vec::new();
    for (leaf, path) in &all {
        let (mut lo, mut hi) = (law.x_min[0], law.x_max[0]);
        for &(p, below) in path {
            let (a, b) = (law.tree.plane_a[p], law.tree.plane_b[p]);
            let at = b / a;
            if below == (a > 0.0) {
                hi = hi.min(at);
            } else {
                lo = lo.max(at);
            }
        }
        let regions = &law.tree.leaves[*leaf].regions;
        if let Some(&r) = regions.first() {
            for (i, b) in law.regions[r].b.iter().enumerate() {
                let a = law.regions[r].a[i];
                if a > 0.0 {
                    hi = hi.min(b / a);
                } else {
                    lo = lo.max(b / a);
                }
            }
        }
        expected.push((*leaf, 0.5 * (lo + hi)));
    }
    let got: Vec<(usize, f64)> = cover
        .leaf_of
        .iter()
        .zip(&cover.points)
        .map(|(l, x)| (*l, x[0]))
        .collect();
    assert_eq!(got.len(), expected.len(), "{got:?} vs {expected:?}");
    for ((gl, gx), (el, ex)) in got.iter().zip(&expected) {
        assert_eq!(gl, el);
        assert!((gx - ex).abs() <= CENTRE_TOL, "{got:?} vs {expected:?}");
    }
    // Each of the law's three pieces has a state: u = 1 at -2, u = -x at 0,
    // u = -1 at 1.75 (the guard x <= 2.5 of the feasible set is the
    // leaf's, so (2.5, 3] is no walk of its own).
    let inputs: Vec<f64> = cover
        .points
        .iter()
        .map(|x| law.evaluate(x).u.expect("feasible")[0])
        .collect();
    assert!(
        inputs.contains(&1.0) && inputs.contains(&-1.0),
        "{inputs:?}"
    );
    assert!(inputs.iter().any(|u| u.abs() <= CENTRE_TOL), "{inputs:?}");
}

#[test]
fn every_walk_of_the_committed_laws_has_a_state() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/src");
    let mut laws: Vec<std::path::PathBuf> = std::fs::read_dir(&dir)
        .expect("generated/src")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.to_string_lossy().ends_with(".law.json"))
        .collect();
    laws.sort();
    assert!(laws.len() >= 7, "{laws:?}");
    for path in laws {
        let law = mpcgen::inspect::read_law(&path).expect("law file");
        let cover = leaf_points(&law).expect("LPs solve");
        if let Err(e) = cover::check(&law, &cover) {
            panic!("{}: {e}", path.display());
        }
        // The committed trees are grown from full-dimensional pieces:
        // nearly every walk has a state.
        assert!(
            cover.flat.len() * 100 <= cover.walks,
            "{}: {} of {} walks flat",
            path.display(),
            cover.flat.len(),
            cover.walks
        );
    }
}
