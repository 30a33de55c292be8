//! Named degenerate mpQPs: LICQ violation, dual degeneracy, lower-dimensional
//! critical regions, weakly active constraints, and a partition that is not
//! facet-to-facet. Each is solved, the degeneracy is shown to be present in
//! the solve, and the law is verified against an online Clarabel solve at
//! 10,000 seeded points (error, feasibility, no holes).

use mpcgen::ir::ExplicitLaw;
use mpcgen::partition::Partition;
use mpcgen::pipeline::{self, SolveOptions};
use mpcgen::{spec, verify};
use rand::{Rng, SeedableRng};

/// Seeded points per problem.
const SAMPLES: usize = 10_000;

/// Endpoints of two facet segments agree to this (2-D clipping round-off).
const SEGMENT_TOL: f64 = 1e-7;

fn solve(name: &str, json: &str) -> (pipeline::Problem, ExplicitLaw, Partition) {
    let spec = spec::parse(name, json.as_bytes()).expect("valid spec");
    let problem = pipeline::problem_of(spec).expect("condenses");
    let partition = pipeline::solve(&problem, &SolveOptions::default(), None).expect("solves");
    let law = mpcgen::pipeline::law_from_partition(
        pipeline::provenance(&problem.spec),
        problem.spec.controller,
        problem.spec.float,
        &partition,
    )
    .expect("law tables");
    (problem, law, partition)
}

fn assert_verified(name: &str, problem: &pipeline::Problem, law: &ExplicitLaw) {
    let rep = verify::verify(problem, law, SAMPLES, 11).expect("online solves");
    assert!(
        rep.feasible > SAMPLES / 10,
        "{name}: too few feasible samples"
    );
    for (layer, l) in [("partition", &rep.partition), ("tree", &rep.tree)] {
        assert!(
            l.max_error <= verify::LAW_TOL_REL,
            "{name} {layer}: error {}",
            l.max_error
        );
        assert_eq!(l.feasibility_disagreements, 0, "{name} {layer}");
        assert_eq!(l.points_in_no_region, 0, "{name} {layer}: hole");
    }
}

/// The segment of a 2-D region's facet `k`: the line a·θ = b clipped by the
/// other halfspaces and the box.
fn facet_segment(p: &Partition, r: usize, k: usize) -> Option<([f64; 2], [f64; 2])> {
    let reg = &p.regions[r];
    let h = &reg.halfspaces[k];
    // Parametrise the line: θ = θ0 + t·d, d ⟂ a.
    let (a, b) = ([h.a[0], h.a[1]], h.b);
    let d = [-a[1], a[0]];
    let t0 = [a[0] * b, a[1] * b];
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut rows: Vec<([f64; 2], f64)> = reg
        .halfspaces
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != k)
        .map(|(_, h)| ([h.a[0], h.a[1]], h.b))
        .collect();
    for j in 0..2 {
        let mut e = [0.0; 2];
        e[j] = 1.0;
        rows.push((e, p.region.hi[j]));
        e[j] = -1.0;
        rows.push((e, -p.region.lo[j]));
    }
    for (c, e) in rows {
        let rate = c[0] * d[0] + c[1] * d[1];
        let slack = e - (c[0] * t0[0] + c[1] * t0[1]);
        if rate.abs() < 1e-14 {
            if slack < -1e-12 {
                return None;
            }
        } else if rate > 0.0 {
            hi = hi.min(slack / rate);
        } else {
            lo = lo.max(slack / rate);
        }
    }
    (hi > lo + SEGMENT_TOL).then(|| {
        (
            [t0[0] + lo * d[0], t0[1] + lo * d[1]],
            [t0[0] + hi * d[0], t0[1] + hi * d[1]],
        )
    })
}

/// Number of (region, facet) pairs whose facet is not exactly the facet of
/// one neighbour (a T-junction). 0 for a facet-to-facet partition.
fn non_facet_to_facet(p: &Partition) -> usize {
    let same = |x: [f64; 2], y: [f64; 2]| (x[0] - y[0]).abs() < 1e-6 && (x[1] - y[1]).abs() < 1e-6;
    let mut count = 0;
    for r in 0..p.regions.len() {
        for k in 0..p.regions[r].halfspaces.len() {
            let Some((s0, s1)) = facet_segment(p, r, k) else {
                continue;
            };
            let h = &p.regions[r].halfspaces[k];
            // Neighbours carry the same hyperplane with the opposite orientation.
            let mut neighbours = Vec::new();
            for (q, reg) in p.regions.iter().enumerate() {
                for (j, g) in reg.halfspaces.iter().enumerate() {
                    if q != r
                        && (g.b + h.b).abs() < 1e-6
                        && (g.a[0] + h.a[0]).abs() < 1e-6
                        && (g.a[1] + h.a[1]).abs() < 1e-6
                    {
                        if let Some(seg) = facet_segment(p, q, j) {
                            neighbours.push(seg);
                        }
                    }
                }
            }
            if neighbours.is_empty() {
                continue; // boundary of the feasible set
            }
            let matched = neighbours.iter().any(|(n0, n1)| {
                (same(*n0, s0) && same(*n1, s1)) || (same(*n0, s1) && same(*n1, s0))
            });
            if !matched {
                count += 1;
            }
        }
    }
    count
}

/// Tøndel, Johansen and Bemporad (2003)-style corner: three constraints
/// through z = (1, 1) in two variables, so LICQ fails where all three are
/// active; the active set {z1 + z2 ≤ 2} alone has a critical region on the
/// line θ1 = θ2 only (lower-dimensional), and the saturated region has
/// several optimal dual solutions (dual degeneracy).
const LICQ_CORNER: &str = r#"{
  "format": 1, "name": "licq_corner",
  "mpqp": {
    "h": [[1, 0], [0, 1]], "f": [[-1, 0], [0, -1]],
    "g": [[1, 0], [0, 1], [1, 1], [-1, 0], [0, -1]],
    "w": [1, 1, 2, 1, 1],
    "s": [[0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]
  },
  "region": { "x_min": [-3, -3], "x_max": [3, 3] },
  "codegen": { "float": "f64" }
}"#;

#[test]
fn licq_violation_dual_degeneracy_and_lower_dimensional_regions() {
    let (problem, law, part) = solve("licq_corner", LICQ_CORNER);
    assert!(
        part.stats.licq_rejected > 0,
        "LICQ never violated: {:?}",
        part.stats
    );
    assert!(
        part.stats.lower_dimensional > 0,
        "no lower-dimensional candidate"
    );
    // z* = clip to the square (z1 + z2 ≤ 2 is implied): 9 distinct laws, the
    // 3×3 grid. Dual degeneracy: at the corner z = (1, 1) the multipliers are
    // not unique, and each of the three LICQ bases {0,1}, {0,2}, {1,2} has a
    // full-dimensional region; all three carry the one corner law.
    assert_eq!(law.laws.len(), 9);
    let corner: Vec<usize> = part
        .regions
        .iter()
        .enumerate()
        .filter(|(_, r)| [vec![0, 1], vec![0, 2], vec![1, 2]].contains(&r.active_set))
        .map(|(i, _)| law.regions[i].law)
        .collect();
    assert_eq!(corner.len(), 3);
    assert!(corner.iter().all(|l| *l == corner[0]));
    assert_verified("licq_corner", &problem, &law);
}

/// The same corner with the constraint z1 ≤ 1 written twice (once scaled
/// by 3): every active set holding both copies would violate LICQ, and
/// each region of the constraint would appear once per copy.
const DUPLICATE_ROWS: &str = r#"{
  "format": 1, "name": "duplicate_rows",
  "mpqp": {
    "h": [[2, 0.5], [0.5, 1]], "f": [[-1, 0.2], [0, -1]],
    "g": [[1, 0], [3, 0], [0, 1], [-1, 0], [0, -1]],
    "w": [1, 3, 1, 1, 1],
    "s": [[0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]
  },
  "region": { "x_min": [-4, -4], "x_max": [4, 4] },
  "codegen": { "float": "f64" }
}"#;

/// The corner written once.
const SINGLE_ROWS: &str = r#"{
  "format": 1, "name": "single_rows",
  "mpqp": {
    "h": [[2, 0.5], [0.5, 1]], "f": [[-1, 0.2], [0, -1]],
    "g": [[1, 0], [0, 1], [-1, 0], [0, -1]],
    "w": [1, 1, 1, 1],
    "s": [[0, 0], [0, 0], [0, 0], [0, 0]]
  },
  "region": { "x_min": [-4, -4], "x_max": [4, 4] },
  "codegen": { "float": "f64" }
}"#;

#[test]
fn duplicated_constraints_violate_licq_and_still_verify() {
    let (problem, law, part) = solve("duplicate_rows", DUPLICATE_ROWS);
    let (_, _, single) = solve("single_rows", SINGLE_ROWS);
    // The copy (row 1) is one constraint with row 0: never active on its
    // own, and the partition is that of the problem written once.
    assert!(part.regions.iter().all(|r| !r.active_set.contains(&1)));
    assert_eq!(part.regions.len(), single.regions.len());
    assert_verified("duplicate_rows", &problem, &law);
}

/// Weakly active constraints: the parameter-dependent bound z1 ≤ θ2 is
/// tight with zero multiplier on the whole line θ1 = θ2 (the unconstrained
/// optimum z1 = θ1 touches it there), so a dual facet and a primal facet
/// coincide and the crossing combines the moves.
const WEAKLY_ACTIVE: &str = r#"{
  "format": 1, "name": "weakly_active",
  "mpqp": {
    "h": [[1, 0], [0, 1]], "f": [[-1, 0], [0, -1]],
    "g": [[1, 0], [1, 0], [0, 1], [0, -1]],
    "w": [0, 1, 1, 1],
    "s": [[0, 1], [0, 0], [0, 0], [0, 0]]
  },
  "region": { "x_min": [-2, -2], "x_max": [2, 2] },
  "codegen": { "float": "f64" }
}"#;

#[test]
fn weakly_active_constraints_verify() {
    let (problem, law, _part) = solve("weakly_active", WEAKLY_ACTIVE);
    assert_verified("weakly_active", &problem, &law);
}

/// A random mpQP (seeded search over 2-variable, 5-constraint, 2-parameter
/// problems; seed 0 of `random_mpqp`) whose partition has a T-junction: one
/// region's facet meets two regions on the other side.
fn random_mpqp(seed: u64) -> String {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (nz, m) = (2, 5);
    let mut r = || rng.random::<f64>() * 2.0 - 1.0;
    let l: Vec<Vec<f64>> = (0..nz).map(|_| (0..nz).map(|_| r()).collect()).collect();
    let h: Vec<Vec<f64>> = (0..nz)
        .map(|i| {
            (0..nz)
                .map(|j| {
                    (0..nz).map(|k| l[i][k] * l[j][k]).sum::<f64>() + if i == j { 0.3 } else { 0.0 }
                })
                .collect()
        })
        .collect();
    let f: Vec<Vec<f64>> = (0..nz).map(|_| (0..2).map(|_| r()).collect()).collect();
    let g: Vec<Vec<f64>> = (0..m).map(|_| (0..nz).map(|_| r()).collect()).collect();
    let w: Vec<f64> = (0..m).map(|_| r().abs() + 0.2).collect();
    let s: Vec<Vec<f64>> = (0..m).map(|_| (0..2).map(|_| r()).collect()).collect();
    serde_json::json!({
        "format": 1, "name": "random_mpqp",
        "mpqp": {"h": h, "f": f, "g": g, "w": w, "s": s},
        "region": {"x_min": [-2, -2], "x_max": [2, 2]},
        "codegen": {"float": "f64"}
    })
    .to_string()
}

#[test]
fn partition_that_is_not_facet_to_facet_verifies() {
    let (problem, law, part) = solve("random_mpqp_0", &random_mpqp(0));
    let t = non_facet_to_facet(&part);
    assert!(t > 0, "expected a non-facet-to-facet partition");
    assert_verified("random_mpqp_0", &problem, &law);
}

#[test]
fn random_mpqps_verify() {
    for seed in 1..16 {
        let json = random_mpqp(seed);
        let (problem, law, _) = solve("random", &json);
        let rep = verify::verify(&problem, &law, 2000, seed).expect("online solves");
        assert!(
            rep.partition.max_error <= verify::LAW_TOL_REL,
            "seed {seed}: {rep:?}"
        );
        assert_eq!(rep.partition.feasibility_disagreements, 0, "seed {seed}");
        assert_eq!(rep.partition.points_in_no_region, 0, "seed {seed}");
    }
}

#[test]
fn facet_to_facet_checker_accepts_a_grid() {
    // The LICQ corner's 3×3 grid is facet-to-facet: the checker must say so.
    let (_, _, part) = solve("licq_corner", LICQ_CORNER);
    assert_eq!(non_facet_to_facet(&part), 0);
}

/// Constraints with no decision variable that hold everywhere (`0·z ≤ 1`):
/// the problem is feasible on the whole box, and its law is the
/// unconstrained minimiser z = −H⁻¹Fθ = −θ.
const ZERO_ROWS: &str = r#"{
  "format": 1, "name": "zero_rows",
  "mpqp": { "h": [[1]], "f": [[1]], "g": [[0], [0]], "w": [1, 1], "s": [[0], [0]] },
  "region": { "x_min": [-1], "x_max": [1] },
  "codegen": { "float": "f64" }
}"#;

#[test]
fn constraints_without_variables_that_always_hold_leave_the_box_feasible() {
    let (_, law, part) = solve("zero_rows", ZERO_ROWS);
    assert_eq!(part.regions.len(), 1);
    for x in [-1.0, -0.3, 0.0, 0.7, 1.0] {
        let e = law.evaluate(&[x]);
        assert!(e.feasible, "infeasible at {x}");
        let u = e.u.expect("a value")[0];
        assert!((u + x).abs() < 1e-12, "u({x}) = {u}");
    }
}

/// `v` written with 12 significant digits, as a spec exported from
/// another tool often is.
fn twelve_digits(v: f64) -> f64 {
    format!("{v:.11e}").parse().expect("a number")
}

/// A seeded random mpQP with large S (up to 100 per unit row), and the same
/// problem with one row repeated at a positive scale, the copy written with
/// 12 significant digits: a near-copy, parallel to 1e-12 relative, not
/// equal. Merged, its two regions' facets coincide; kept, the constraint
/// written twice leaves a wedge between them whose region (both copies
/// active) is too thin to be found (seen on `rand_mpqp_9` of the corpus).
fn near_copy_pair(seed: u64) -> (String, String) {
    let mut spec: serde_json::Value = serde_json::from_str(&random_mpqp(seed)).expect("json");
    for row in spec["mpqp"]["s"].as_array_mut().expect("s") {
        for v in row.as_array_mut().expect("row") {
            *v = serde_json::json!(v.as_f64().expect("number") * 100.0);
        }
    }
    let single = spec.to_string();
    let mp = &mut spec["mpqp"];
    let k = (seed % 5) as usize;
    let scale = 2.016_893_880_719_867_3;
    let copy = |key: &str| -> serde_json::Value {
        let row = mp[key][k].as_array().expect("row");
        serde_json::json!(row
            .iter()
            .map(|v| twelve_digits(v.as_f64().expect("number") * scale))
            .collect::<Vec<_>>())
    };
    let (g, s) = (copy("g"), copy("s"));
    let w = twelve_digits(mp["w"][k].as_f64().expect("w") * scale);
    mp["g"].as_array_mut().expect("g").push(g);
    mp["s"].as_array_mut().expect("s").push(s);
    mp["w"]
        .as_array_mut()
        .expect("w")
        .push(serde_json::json!(w));
    (single, spec.to_string())
}

#[test]
fn a_row_repeated_to_twelve_digits_is_one_constraint() {
    let mut compared = 0;
    for seed in 1..13 {
        let (single, doubled) = near_copy_pair(seed);
        let (_, _, once) = solve("once", &single);
        let (problem, _, twice) = solve("twice", &doubled);
        if once.regions.len() < 3 {
            continue;
        }
        compared += 1;
        // The copy (the last row) never stands in an active set on its own.
        let copy = problem.mpqp().expect("a raw mpQP").g.nrows() - 1;
        assert!(
            twice.regions.iter().all(|r| !r.active_set.contains(&copy)),
            "seed {seed}: the copy is active"
        );
        assert_eq!(twice.regions.len(), once.regions.len(), "seed {seed}");
        let rep = verify::verify_partition(&problem, &twice, SAMPLES, seed).expect("online");
        assert_eq!(rep.partition.points_in_no_region, 0, "seed {seed}: hole");
        assert!(
            rep.partition.max_error <= verify::LAW_TOL_REL,
            "seed {seed}"
        );
    }
    assert!(
        compared >= 6,
        "only {compared} seeds with a partition to compare"
    );
}
