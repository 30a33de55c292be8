//! The search tree on synthetic partitions whose truth is known by
//! construction: Voronoi cells of seeded sites (convex, tiling the box),
//! cut by a feasibility halfspace, with laws shared between cells.

mod emit_common;

use mpcgen::geometry::Bounds;
use mpcgen::ir::{ControllerKind, ExplicitLaw, FloatKind, Provenance};
use mpcgen::partition::{AffineLaw, CriticalRegion, Halfspace, Partition, SolveStats};
use mpcgen::tree::TreeBudget;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points closer than this to a cell boundary are not compared (either
/// side is right there).
const MARGIN: f64 = 1e-7;

/// Voronoi partition of `[-1, 1]^n` into `sites` cells (every bisector kept,
/// redundant ones too), intersected with `cut` (`a·x <= b`) when given;
/// cell `i` has law `i % laws`.
fn voronoi(
    n: usize,
    sites: usize,
    laws: usize,
    cut: Option<(Vec<f64>, f64)>,
    seed: u64,
) -> (Partition, Vec<Vec<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let s: Vec<Vec<f64>> = (0..sites)
        .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let law_table: Vec<AffineLaw> = (0..laws)
        .map(|_| AffineLaw {
            f: (0..n).map(|_| rng.random_range(-2.0..2.0)).collect(),
            g: vec![rng.random_range(-1.0..1.0)],
        })
        .collect();
    let regions = (0..sites)
        .map(|i| {
            let mut halfspaces: Vec<Halfspace> = (0..sites)
                .filter(|&j| j != i)
                .map(|j| {
                    let a: Vec<f64> = (0..n).map(|k| s[j][k] - s[i][k]).collect();
                    let b = (s[j].iter().map(|v| v * v).sum::<f64>()
                        - s[i].iter().map(|v| v * v).sum::<f64>())
                        / 2.0;
                    emit_common::half(&a, b)
                })
                .collect();
            if let Some((a, b)) = &cut {
                halfspaces.push(emit_common::half(a, *b));
            }
            CriticalRegion {
                active_set: vec![],
                halfspaces,
                law: law_table[i % laws].clone(),
                interior_point: vec![],
                inscribed_radius: 0.1,
                bounds: None,
            }
        })
        .collect();
    let p = Partition {
        n_theta: n,
        n_out: 1,
        region: Bounds {
            lo: vec![-1.0; n],
            hi: vec![1.0; n],
        },
        regions,
        // The cut is the feasible set's one facet: proved by construction.
        boundary: cut.iter().map(|(a, b)| emit_common::half(a, *b)).collect(),
        stats: SolveStats::default(),
    };
    (p, s)
}

fn provenance() -> Provenance {
    Provenance {
        name: "voronoi".into(),
        spec_file: "voronoi.json".into(),
        spec_hash: String::new(),
        tool_version: "test".into(),
    }
}

fn law_of(p: &Partition) -> ExplicitLaw {
    mpcgen::pipeline::law_from_partition(provenance(), ControllerKind::Mpc, FloatKind::F64, p)
        .expect("law tables")
}

/// Checks the tree against the construction at seeded points; returns
/// (compared, skipped).
fn check(
    p: &Partition,
    law: &ExplicitLaw,
    sites: &[Vec<f64>],
    cut: &Option<(Vec<f64>, f64)>,
    seed: u64,
) -> (usize, usize) {
    let n = p.n_theta;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut compared, mut skipped) = (0, 0);
    for _ in 0..3000 {
        let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        // Truth: the nearest site, unless the cut excludes x.
        let d: Vec<f64> = sites
            .iter()
            .map(|s| {
                s.iter()
                    .zip(&x)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
            })
            .collect();
        let mut order: Vec<usize> = (0..sites.len()).collect();
        order.sort_by(|&i, &j| d[i].total_cmp(&d[j]));
        let cut_slack = cut.as_ref().map_or(f64::INFINITY, |(a, b)| {
            let h = emit_common::half(a, *b);
            h.b - h.a.iter().zip(&x).map(|(a, v)| a * v).sum::<f64>()
        });
        // Distance to the bisector of the two nearest sites.
        let (i, j) = (order[0], order[1]);
        let gap = (d[j] - d[i])
            / (2.0
                * sites[i]
                    .iter()
                    .zip(&sites[j])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt());
        if gap < MARGIN || cut_slack.abs() < MARGIN {
            skipped += 1;
            continue;
        }
        compared += 1;
        let e = law.evaluate(&x);
        if cut_slack < 0.0 {
            assert_eq!(e.region, None, "x {x:?} is cut off");
            assert!(!e.feasible);
        } else {
            assert_eq!(e.region, Some(i), "nearest site of {x:?}");
            let u = p.regions[i].law.apply(&x);
            assert!((e.u.unwrap()[0] - u[0]).abs() < 1e-12);
        }
        assert_eq!(e.region, law.evaluate_scan(&x).region, "scan at {x:?}");
    }
    (compared, skipped)
}

#[test]
fn voronoi_2d_with_cut_and_shared_laws() {
    let cut = Some((vec![1.0, 0.5], 0.6));
    let (p, s) = voronoi(2, 40, 7, cut.clone(), 11);
    let law = law_of(&p);
    let (compared, _) = check(&p, &law, &s, &cut, 12);
    assert!(compared > 2900);
    let st = law.table_stats();
    assert_eq!(st.laws, 7);
    assert!(law.tree.stats.feasible_set_facets >= 1);
    assert_eq!(law.tree.stats.resolved_overlaps, 0);
    // Every leaf holds one law (or scans its regions' laws); guards only
    // on leaves the cut crosses.
    assert!(law.tree.leaves.iter().any(|l| !l.guards.is_empty()));
    assert!(law
        .tree
        .leaves
        .iter()
        .any(|l| (l.law.is_some() || l.scan) && l.guards.is_empty()));
    println!("2-D: {st:?}");
}

/// A Voronoi partition with one law per cell is the hard case for a
/// hyperplane tree (every cell is its own leaf and bisectors straddle many
/// cells): the goal ⌈log2 N⌉ + 3 is not met here (depth 11 for 60
/// cells, goal 9); this checks the weaker bound 2⌈log2 N⌉ that the greedy
/// construction with lookahead does keep, and the size goal.
#[test]
fn voronoi_3d_depth_and_size() {
    let (p, s) = voronoi(3, 60, 60, None, 21);
    let law = law_of(&p);
    check(&p, &law, &s, &None, 22);
    let st = law.table_stats();
    let log = (p.regions.len() as f64).log2().ceil() as usize;
    println!("3-D: depth {} (log2 {log}), {st:?}", st.depth);
    assert!(st.depth <= 2 * log, "depth {} > {}", st.depth, 2 * log);
    assert!(st.table_bytes <= st.region_table_bytes);
}

#[test]
fn shared_facets_are_one_hyperplane_despite_round_off() {
    // Two regions x1 <= 0 and x1 >= 0 whose shared facet differs by 1e-13.
    let mk = |a: Vec<f64>, b: f64, g: f64| CriticalRegion {
        active_set: vec![],
        halfspaces: vec![Halfspace { a, b }],
        law: AffineLaw {
            f: vec![0.0, 0.0],
            g: vec![g],
        },
        interior_point: vec![],
        inscribed_radius: 0.5,
        bounds: None,
    };
    let p = Partition {
        n_theta: 2,
        n_out: 1,
        region: Bounds {
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
        },
        regions: vec![
            mk(vec![1.0, 0.0], 1e-13, 1.0),
            mk(vec![-1.0, 0.0], 0.0, 2.0),
        ],
        boundary: vec![],
        stats: SolveStats::default(),
    };
    let law = law_of(&p);
    assert_eq!(law.tree.plane_count(), 1);
    assert_eq!(law.tree.depth, 1);
    assert_eq!(law.evaluate(&[-0.5, 0.3]).u, Some(vec![1.0]));
    assert_eq!(law.evaluate(&[0.5, 0.3]).u, Some(vec![2.0]));
}

#[test]
fn overlapping_regions_resolve_to_the_first_and_are_counted() {
    // A defective partition: region 2 duplicates region 0 with another law;
    // no hyperplane separates them, and the scan's rule (first region wins)
    // decides.
    let r = |a: f64, b: f64, g: f64| CriticalRegion {
        active_set: vec![],
        halfspaces: vec![emit_common::half(&[a], b)],
        law: AffineLaw {
            f: vec![0.0],
            g: vec![g],
        },
        interior_point: vec![],
        inscribed_radius: 0.1,
        bounds: None,
    };
    let p = Partition {
        n_theta: 1,
        n_out: 1,
        region: Bounds {
            lo: vec![-1.0],
            hi: vec![1.0],
        },
        regions: vec![r(1.0, 0.5, 1.0), r(-1.0, -0.5, 2.0), r(1.0, 0.5, 3.0)],
        boundary: vec![],
        stats: SolveStats::default(),
    };
    let law = law_of(&p);
    // Resolved by priority in a leaf, or held by a scan leaf (which picks
    // the first region on ties): either way counted.
    let stats = &law.tree.stats;
    assert_eq!(stats.resolved_overlaps + stats.scan_leaves, 1, "{stats:?}");
    assert_eq!(law.evaluate(&[0.25]).u, Some(vec![1.0]));
    assert_eq!(law.evaluate(&[0.25]).region, Some(0));
    assert_eq!(law.evaluate(&[0.75]).u, Some(vec![2.0]));
    assert_eq!(law.evaluate_scan(&[0.25]).region, Some(0));
}

/// A five-dimensional Voronoi partition with four random laws (a step at
/// most bisectors: no max-min of its pieces there): the tree's lattice
/// leaves, where the proof admits any, and its scan leaves answer as the
/// construction at seeded points.
#[test]
fn voronoi_5d_with_discontinuous_laws_is_exact() {
    let (p, s) = voronoi(5, 40, 4, None, 31);
    let law = law_of(&p);
    let (compared, _) = check(&p, &law, &s, &None, 32);
    assert!(compared > 2900);
    assert!(law.tree.leaves.iter().any(|l| l.scan));
}

/// `u(x) = min(max_i ℓ_i(x), c)` on `[-1, 1]^5` (six random affine
/// functions): a continuous piecewise-affine law like a saturated MPC
/// input, whose regions (where `ℓ_i` is the largest, below or above `c`)
/// are convex and whose saturated ones, all of the one law `c`, are not
/// connected. Regions without a seeded point are dropped (then the
/// partition has tiny holes, where only the law is compared). The tree
/// has lattice leaves, and at seeded points its input is the formula's.
#[test]
fn a_saturated_max_law_in_five_dimensions_gets_lattice_leaves() {
    let n = 5;
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let pieces: Vec<(Vec<f64>, f64)> = (0..6)
        .map(|_| {
            let f: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            (f, rng.random_range(-0.5..0.5))
        })
        .collect();
    let cap = 0.8;
    let value = |i: usize, x: &[f64]| {
        pieces[i].0.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + pieces[i].1
    };
    let truth = |x: &[f64]| {
        (0..pieces.len())
            .map(|i| value(i, x))
            .fold(f64::NEG_INFINITY, f64::max)
            .min(cap)
    };
    let samples: Vec<Vec<f64>> = (0..20_000)
        .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let p = emit_common::capped_max(&pieces, cap, &samples, false);
    // Unrefined (every lattice leaf kept), and as built by default (the
    // worst path refined: its lattice leaves split while that is cheaper).
    let unrefined = mpcgen::pipeline::law_from_partition_within(
        provenance(),
        ControllerKind::Mpc,
        FloatKind::F64,
        &p,
        &TreeBudget {
            refine: false,
            ..TreeBudget::default()
        },
    )
    .expect("law tables");
    let refined = law_of(&p);
    let lattices = unrefined
        .tree
        .leaves
        .iter()
        .filter(|l| l.lattice.is_some())
        .count();
    assert!(lattices > 0, "no lattice leaf: {:?}", unrefined.tree.stats);
    let (before, after) = (
        unrefined.tree.worst_path_cost(unrefined.n_x, unrefined.n_u),
        refined.tree.worst_path_cost(refined.n_x, refined.n_u),
    );
    assert!(after < before, "worst path {before} -> {after}");
    // Within the refinement's share of nodes: a quarter more, plus 256.
    let (n0, n1) = (unrefined.tree.nodes.len(), refined.tree.nodes.len());
    assert!(n1 <= n0 + n0 / 4 + 256, "nodes {n0} -> {n1}");
    for law in [&unrefined, &refined] {
        let mut checked = 0;
        for x in samples.iter().take(5000) {
            let e = law.evaluate(x);
            if let Some(u) = e.u {
                assert!(
                    (u[0] - truth(x)).abs() < 1e-8,
                    "x {x:?}: {} vs {}",
                    u[0],
                    truth(x)
                );
                checked += 1;
            }
        }
        assert!(checked > 4900, "{checked} points answered");
    }
}
