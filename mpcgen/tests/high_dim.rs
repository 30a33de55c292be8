//! A 6-state, 2-input MPC problem (seeded, written by
//! `bench/random_spec.py 6 2 3 1 OUT 4`): the partition alone (no tree: the
//! tree of a 6-D partition is not built here) against an online Clarabel
//! solve at 10,000 seeded points — law error, feasibility away from the
//! boundary, and no feasible point outside every region. In six dimensions
//! redundant facets are decided by the vertices of the known facets (double
//! description) and full dimension by a chord-centred interior point, so
//! this checks those paths where the 2-4-D specs exercise them least.

use std::path::Path;

use mpcgen::pipeline::{self, SolveOptions};
use mpcgen::{tol, verify};
use rand::{Rng, SeedableRng};

/// Seeded points, as for the shipped specs.
const SAMPLES: usize = 10_000;

#[test]
fn six_state_partition_matches_the_online_solve() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/high_dim/random_6x2_n3_s1.json");
    let problem = pipeline::load_problem(&path).expect("spec loads");
    let part = pipeline::solve(&problem, &SolveOptions::default(), None).expect("solves");
    assert!(part.regions.len() > 500, "{} regions", part.regions.len());
    let mut online = verify::OnlineSolver::new(&problem.mpqp);
    let scale = verify::input_scale(&problem);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut feasible, mut worst) = (0, 0.0f64);
    for _ in 0..SAMPLES {
        let x: Vec<f64> = part
            .theta_min
            .iter()
            .zip(&part.theta_max)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        let u = online.solve(&x).expect("online solve");
        let region = part.locate(&x, tol::POINT_IN_REGION);
        match (&u, region) {
            (Some(u), Some(r)) => {
                feasible += 1;
                let v = part.regions[r].law.apply(&x);
                for ((a, b), s) in u.iter().zip(&v).zip(&scale) {
                    worst = worst.max((a - b).abs() / s);
                }
            }
            (Some(_), None) => {
                // A hole unless x is feasible only within the margin.
                let tight = online
                    .solve_tightened(&x, verify::BOUNDARY_MARGIN)
                    .expect("solve");
                assert!(tight.is_none(), "feasible point in no region: {x:?}");
            }
            (None, Some(_)) => {
                let relaxed = online
                    .solve_tightened(&x, -verify::BOUNDARY_MARGIN)
                    .expect("solve");
                assert!(relaxed.is_some(), "infeasible point in region: {x:?}");
            }
            (None, None) => {}
        }
    }
    assert!(feasible > SAMPLES / 20, "only {feasible} feasible samples");
    assert!(worst <= verify::LAW_TOL_REL, "law error {worst}");
    eprintln!(
        "{} regions, {feasible} feasible samples, error {worst:e}",
        part.regions.len()
    );
}
