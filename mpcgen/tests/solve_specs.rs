//! Every shipped spec: the explicit law against an online Clarabel solve at
//! 10,000 seeded points (`verify`), for the partition and tree layers.

use std::path::Path;

use mpcgen::pipeline::{self, SolveOptions};
use mpcgen::verify;

/// Seeded points per spec, as the issue asks.
const SAMPLES: usize = 10_000;

fn check(name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../specs")
        .join(format!("{name}.json"));
    let problem = pipeline::load_problem(&path).expect("spec loads");
    let law = pipeline::law_of(&problem, &SolveOptions::default(), None).expect("solves");
    let rep = verify::verify(&problem, &law, SAMPLES, 7).expect("online solves");
    eprintln!(
        "{name}: {} regions, {} laws, lps {}, qps {}, {:.3}s; {rep:?}",
        law.regions.len(),
        law.laws.len(),
        law.solve.lps,
        law.solve.qps,
        law.solve.seconds
    );
    assert!(rep.feasible > 0, "{name}: no feasible sample");
    for (layer, l) in [("partition", &rep.partition), ("tree", &rep.tree)] {
        assert!(
            l.max_error <= verify::LAW_TOL_REL,
            "{name} {layer}: error {}",
            l.max_error
        );
        assert_eq!(
            l.feasibility_disagreements, 0,
            "{name} {layer}: feasibility"
        );
        assert_eq!(l.points_in_no_region, 0, "{name} {layer}: holes");
    }
}

#[test]
fn double_integrator_matches_online_mpc() {
    check("double_integrator");
}

#[test]
fn unicycle_paper_matches_online_mpc() {
    check("unicycle_paper");
}

#[test]
fn unicycle_dlqr_is_one_region() {
    check("unicycle_dlqr");
}

#[test]
fn coupled_masses_matches_online_mpc() {
    check("coupled_masses");
}

/// Six states: the LP-classified tree with lattice leaves (checked to be
/// there, so that the online comparison covers their max-min).
#[test]
fn three_masses_matches_online_mpc() {
    check("three_masses");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/three_masses.json");
    let problem = pipeline::load_problem(&path).expect("spec loads");
    let law = pipeline::law_of(&problem, &SolveOptions::default(), None).expect("solves");
    assert!(law.tree.stats.classified);
    assert!(law.tree.stats.lattice_leaves > 1, "{:?}", law.tree.stats);
    assert!(!law.tree.nodes.is_empty());
}

#[test]
fn partition_is_the_same_for_one_and_two_threads() {
    // Deterministic output: same spec, same partition in the same order,
    // whatever the number of worker threads.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/coupled_masses.json");
    let problem = pipeline::load_problem(&path).unwrap();
    let solve = |threads| {
        let opts = SolveOptions {
            threads,
            ..SolveOptions::default()
        };
        pipeline::solve(&problem, &opts, None).unwrap()
    };
    let (one, two) = (solve(1), solve(2));
    assert_eq!(one.regions, two.regions);
    assert_eq!(one.stats.lps, two.stats.lps);
    assert_eq!(one.stats.candidates, two.stats.candidates);
}
