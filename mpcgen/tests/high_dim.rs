//! A 6-state, 2-input MPC problem (seeded, written by
//! `bench/random_spec.py 6 2 3 1 OUT 4`): the partition alone (the tree of a
//! 6-D partition is not built here) against an online Clarabel solve at
//! 10,000 seeded points — law error, feasibility away from the boundary,
//! and no feasible point outside every region. In six dimensions redundant
//! facets are decided by the vertices of the known facets (double
//! description) and full dimension by a chord-centred interior point, so
//! this checks those paths where the 2-4-D specs exercise them least.

use std::path::{Path, PathBuf};
use std::process::Command;

use mpcgen::pipeline::{self, SolveOptions};
use mpcgen::verify;

/// Seeded points, as for the shipped specs.
const SAMPLES: usize = 10_000;

fn spec() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/high_dim/random_6x2_n3_s1.json")
}

#[test]
fn six_state_partition_matches_the_online_solve() {
    let problem = pipeline::load_problem(&spec()).expect("spec loads");
    let part = pipeline::solve(&problem, &SolveOptions::default(), None).expect("solves");
    assert!(part.regions.len() > 500, "{} regions", part.regions.len());
    let rep = verify::verify_partition(&problem, &part, SAMPLES, 3).expect("online solves");
    eprintln!("{} regions: {rep:?}", part.regions.len());
    assert!(rep.partition_only && rep.passed(), "{rep:?}");
    assert!(
        rep.feasible > SAMPLES / 20,
        "only {} feasible",
        rep.feasible
    );
    assert!(rep.partition.max_error <= verify::LAW_TOL_REL);
    assert_eq!(rep.partition.feasibility_disagreements, 0);
    assert_eq!(rep.partition.points_in_no_region, 0);
}

/// `mpcgen verify --partition-only` reports the partition layer and says
/// the others were not checked.
#[test]
fn cli_verifies_the_partition_only() {
    let out = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["verify", "--partition-only", "--quiet", "--samples", "500"])
        .arg(spec())
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("points in no region 0"), "{text}");
    assert!(
        text.contains("tree      not checked (--partition-only)"),
        "{text}"
    );
}
