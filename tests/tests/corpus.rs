//! The seeded corpus (`conformance::corpus`): 100 random mpQPs of the kind
//! published sets hold, two unstable plants and 18 random MPC problems, built as `mpcgen build`
//! builds them (the law checked against its partition before it is
//! returned) and verified against the online QP at 500 seeded points.
//!
//! The trust property is asserted for every problem: a law that builds
//! agrees with the online solve (and, up to [`MAX_COVER_LPS`], has a state
//! on every walk of its tree, `conformance::cover`; under a larger table
//! budget its grid's walks give the root walk's inputs bit for bit,
//! [`check_grid_budget`]), a problem built infeasible everywhere is
//! refused as such (a spec error, exit 2), and nothing else ends without a
//! typed error. How many build is asserted too, at the count measured when
//! the corpus was last changed (BENCHMARKS.md, "Foreign problems"), so that
//! a regression shows.

use conformance::corpus::{random_corpus, random_mpc_corpus, unstable_plants, CorpusProblem, Kind};
use conformance::cover;
use mpcgen::error::Error;
use mpcgen::pipeline::{self, SolveOptions};
use mpcgen::verify;

/// Seeded points of the verification, per problem (the 500).
const SAMPLES: usize = 500;

/// Seconds a build may take here (half the corpus's 20 s promise, as the
/// test build is less optimised than the release build and CI has a
/// budget): slower builds count as refused, and [`MIN_BUILT`] allows for
/// them.
const TIME_LIMIT: f64 = 10.0;

/// Problems that must build and verify, of the 102: of the others, 7 are
/// refused (infeasible for every parameter, or without interior) and the
/// rest are trees in five to eight dimensions past the time limit (86 built
/// on this machine's release-profile tests; BENCHMARKS.md, "Foreign
/// problems"); the margin absorbs a slower machine's time limits.
const MIN_BUILT: usize = 76;

/// Laws whose states on every walk (`mpcgen::coverage::leaf_points`) take
/// at most this many LPs (`conformance::cover::lps`: one a walk, one per
/// region of a scan leaf) also get them, checked by `conformance::cover`:
/// about 65 of the corpus's laws, ~30,000 LPs, ten seconds or so (all of
/// them would be 1.5 million).
const MAX_COVER_LPS: usize = 2_000;

/// Laws whose leaf states must be checked, of those built: 65 were within
/// [`MAX_COVER_LPS`] when it was set; the margin absorbs laws that a slower
/// machine refuses at the time limit.
const MIN_COVERED: usize = 55;

/// What happened to one problem.
#[derive(Debug)]
enum Outcome {
    /// Built and verified; `covered`: its leaf states were checked;
    /// `gridded`: it has a grid under the larger table budget, checked.
    Verified {
        regions: usize,
        covered: bool,
        gridded: bool,
    },
    Infeasible,
    NoInterior,
    Refused(String),
}

fn run(p: &CorpusProblem) -> Outcome {
    run_within(p, TIME_LIMIT)
}

/// The problem of a generated spec (named `name`); a refusal panics.
fn problem_of(name: &str, spec: &serde_json::Value) -> pipeline::Problem {
    let text = serde_json::to_vec(spec).expect("spec serialises");
    let spec = match mpcgen::spec::parse(name, &text) {
        Ok(s) => s,
        Err(e) => panic!("{name}: generated spec refused: {e}"),
    };
    match pipeline::problem_of(spec) {
        Ok(pr) => pr,
        Err(e) => panic!("{name}: {e}"),
    }
}

/// [`run`] under a time limit of `time_limit` seconds.
fn run_within(p: &CorpusProblem, time_limit: f64) -> Outcome {
    let problem = problem_of(&p.name, &p.spec);
    let opts = SolveOptions {
        time_limit,
        ..SolveOptions::default()
    };
    match pipeline::law_of(&problem, &opts, None) {
        Ok(law) => {
            let rep = verify::verify(&problem, &law, SAMPLES, 7)
                .unwrap_or_else(|e| panic!("{}: online solve: {e}", p.name));
            assert!(rep.passed(), "{}: a built law disagrees: {rep:?}", p.name);
            let covered = cover::lps(&law) <= MAX_COVER_LPS;
            if covered {
                let points = mpcgen::coverage::leaf_points(&law)
                    .unwrap_or_else(|e| panic!("{}: leaf points: {e}", p.name));
                if let Err(e) = cover::check(&law, &points) {
                    panic!("{}: leaf points: {e}", p.name);
                }
            }
            let gridded = check_grid_budget(&p.name, &law);
            Outcome::Verified {
                regions: law.regions.len(),
                covered,
                gridded,
            }
        }
        Err(Error::Spec(e)) if e.message.contains("infeasible for every") => Outcome::Infeasible,
        Err(Error::Spec(e)) if e.message.contains("without interior") => Outcome::NoInterior,
        Err(e @ (Error::Solve { .. } | Error::Verification(_))) => Outcome::Refused(e.to_string()),
        Err(e) => panic!("{}: unexpected error {e}", p.name),
    }
}

/// The table budget of the grid check ([`check_grid_budget`]): this many
/// times the region table's bytes, so that most laws get a finer grid
/// than by default.
const GRID_BUDGET_FACTOR: usize = 3;

/// Laws that must get a grid under that budget, of those built: 83 of 95
/// did when it was set; the margin absorbs laws that a slower machine
/// refuses at the time limit.
const MIN_GRIDDED: usize = 70;

/// Seeded states per law at which the grid's input is compared with the
/// root walk's, besides the states at its cells' edges.
const GRID_STATES: usize = 1000;

/// A cell edge of each axis is probed at this many consecutive floats on
/// each side of it (the cell index is decided by rounding there).
const EDGE_ULPS: i32 = 2;

/// The law under `codegen.table_bytes` = [`GRID_BUDGET_FACTOR`] times its
/// region table: its tables stay within the budget (or are the tree's
/// alone, which the budget does not cut), and where it has a grid, the
/// emitted walk from a state's cell gives the input of the walk from the
/// root bit for bit (it may end at a leaf that stands for the root walk's
/// on the cell), at seeded states and at the floats around every cell edge of
/// every axis (the grid's exactness argument, `mpcgen::emit::grid`).
fn check_grid_budget(name: &str, law: &mpcgen::ir::ExplicitLaw) -> bool {
    use rand::{Rng, SeedableRng};
    let mut law = law.clone();
    law.table_budget = Some(0);
    let tree_only = law.emit_plan();
    assert!(tree_only.grid.is_none(), "{name}: a grid in no bytes");
    let budget = GRID_BUDGET_FACTOR * tree_only.stats.region_table_bytes;
    law.table_budget = Some(budget);
    let plan = law.emit_plan();
    let bytes = plan.stats.table_bytes;
    assert!(
        bytes <= budget.max(tree_only.stats.table_bytes),
        "{name}: {bytes} table bytes, budget {budget}"
    );
    let Some(grid) = plan.grid else {
        return false;
    };
    let n = law.n_x;
    let f32_law = law.float == mpcgen::ir::FloatKind::F32;
    // The float `k` steps from v in the law's float type.
    let step = |v: f64, k: i32| -> f64 {
        let mut v = if f32_law { f64::from(v as f32) } else { v };
        for _ in 0..k.unsigned_abs() {
            v = match (f32_law, k > 0) {
                (true, true) => f64::from((v as f32).next_up()),
                (true, false) => f64::from((v as f32).next_down()),
                (false, true) => v.next_up(),
                (false, false) => v.next_down(),
            };
        }
        v
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x6a1d);
    let random = |rng: &mut rand_chacha::ChaCha8Rng| -> Vec<f64> {
        (0..n)
            .map(|j| rng.random_range(law.x_min[j]..=law.x_max[j]))
            .collect()
    };
    let mut states: Vec<Vec<f64>> = (0..GRID_STATES).map(|_| random(&mut rng)).collect();
    for j in 0..n {
        // Cell k of axis j holds the t = (x - lo) s that round to k: its
        // edges lie at t = k + 1/2.
        for k in 0..grid.cells[j].saturating_sub(1) {
            let edge = law.x_min[j] + (k as f64 + 0.5) / grid.scale[j];
            for d in -EDGE_ULPS..=EDGE_ULPS {
                let mut x = random(&mut rng);
                x[j] = step(edge, d);
                states.push(x);
            }
        }
    }
    for x in &states {
        assert_eq!(
            law.emitted_grid_input(&grid, x),
            law.evaluate_emitted(x).u,
            "{name}: grid {:?}, budget {budget}, at {x:?}",
            grid.cells
        );
    }
    true
}

#[test]
fn every_corpus_problem_builds_and_verifies_or_is_refused() {
    let problems: Vec<CorpusProblem> = random_corpus(100)
        .into_iter()
        .chain(unstable_plants())
        .collect();
    let mut built = 0;
    let mut covered_laws = 0;
    let mut gridded_laws = 0;
    let mut regions_built = 0;
    let mut refused = Vec::new();
    for p in &problems {
        let outcome = run(p);
        eprintln!("{}: {outcome:?}", p.name);
        match (p.kind, &outcome) {
            (Kind::Infeasible, Outcome::Infeasible) => {}
            (Kind::Infeasible, other) => panic!("{}: built infeasible, got {other:?}", p.name),
            (
                _,
                Outcome::Verified {
                    regions,
                    covered,
                    gridded,
                },
            ) => {
                built += 1;
                covered_laws += usize::from(*covered);
                gridded_laws += usize::from(*gridded);
                regions_built += regions;
            }
            // A feasible centre was built in, but all of it may be one
            // point (rows tight at the centre).
            (_, Outcome::NoInterior) => {}
            (_, Outcome::Infeasible) => panic!("{}: feasible at its centre", p.name),
            (_, Outcome::Refused(why)) => refused.push(format!("{}: {why}", p.name)),
        }
    }
    eprintln!(
        "{built} of {} built and verified ({covered_laws} with a state on every walk checked, \
         {gridded_laws} with a grid under {GRID_BUDGET_FACTOR}x the region table's bytes); \
         refused: {refused:#?}",
        problems.len()
    );
    assert!(
        built >= MIN_BUILT,
        "only {built} built; refused: {refused:#?}"
    );
    assert!(
        gridded_laws >= MIN_GRIDDED,
        "only {gridded_laws} laws with a grid under {GRID_BUDGET_FACTOR}x their region table"
    );
    assert!(
        covered_laws >= MIN_COVERED,
        "only {covered_laws} laws within {MAX_COVER_LPS} leaf-state LPs"
    );
}

/// Random MPC problems built (`conformance::corpus::random_mpc`, seeds
/// `0..MPC_COUNT`): two to six states, 7 to 3,497 regions; each built in
/// at most 4.2 s in release here (BENCHMARKS.md, "Random MPC problems").
const MPC_COUNT: u64 = 18;

/// Of those, in f64 and in f32, this many must build within
/// [`TIME_LIMIT`] (all 36 do here); the margin absorbs a slower machine's
/// time limits on the largest.
const MIN_MPC_BUILT: usize = 32;

/// Random plants, weights and bounds through the MPC path (condensing,
/// the LQR terminal weight, state and input bounds), each in f64 (as
/// generated) and in f32: every law that builds agrees with the online QP
/// at the seeded points (`run` asserts it, within the f32 round-off bound
/// for f32, with the leaf-state and grid checks), the only refusal
/// allowed is the time limit, and nearly all build.
#[test]
fn every_random_mpc_problem_builds_and_verifies() {
    let mut built = 0;
    let mut refused = Vec::new();
    let problems = random_mpc_corpus(MPC_COUNT).into_iter().flat_map(|p| {
        let mut single = p.clone();
        single.spec["codegen"]["float"] = serde_json::json!("f32");
        single.name = format!("{}_f32", p.name);
        single.spec["name"] = serde_json::json!(single.name);
        [p, single]
    });
    for p in problems {
        match run(&p) {
            Outcome::Verified { regions, .. } => {
                eprintln!("{}: {regions} regions, verified", p.name);
                built += 1;
            }
            Outcome::Refused(why) if why.contains("time limit") => {
                refused.push(format!("{}: {why}", p.name));
            }
            other => panic!("{}: feasible at x = 0, got {other:?}", p.name),
        }
    }
    assert!(
        built >= MIN_MPC_BUILT,
        "only {built} of {} built; refused: {refused:#?}",
        2 * MPC_COUNT
    );
}

/// `codegen.tree_effort` buys a cheaper call where the classified tree's
/// budget binds: rand_mpc_16 (five states, 1,955 regions) at three times
/// the budget has a worst case of fewer multiply-adds (fewer and smaller
/// scan leaves) than at the default, and both laws pass the build's check
/// and agree with the online QP.
#[test]
fn tree_effort_buys_a_cheaper_worst_case() {
    let p = conformance::corpus::random_mpc(16);
    let worst = |effort: u64| -> usize {
        let mut spec = p.spec.clone();
        spec["codegen"]["tree_effort"] = serde_json::json!(effort);
        let problem = problem_of(&p.name, &spec);
        let law = pipeline::law_of(&problem, &SolveOptions::default(), None)
            .unwrap_or_else(|e| panic!("effort {effort}: {e}"));
        let rep = verify::verify(&problem, &law, SAMPLES, 11).expect("online solve");
        assert!(rep.passed(), "effort {effort}: {rep:?}");
        mpcgen::inspect::control_worst_case(&law).multiply_adds
    };
    let (default, more) = (worst(1), worst(3));
    assert!(
        more < default,
        "effort 3: {more} multiply-adds, default {default}"
    );
}

/// Seeds past the corpus's that a wider campaign (seeds 0-149, each in
/// f64 and f32, `mpcgen build` and `verify`) found the build refusing,
/// cheap enough to build here: seed 47 in f32 (six states, 4,823 regions),
/// where a 6.7e-9-thin region's interior point, rounded to f32, lay
/// outside the feasible set. Its law builds and agrees with the online QP
/// (`run`: within the f32 round-off bound, with the leaf-state and grid
/// checks).
#[test]
fn the_campaign_seeds_build_and_verify() {
    // Its build takes 9 s in release here: room for a slower machine.
    const CAMPAIGN_TIME_LIMIT: f64 = 120.0;
    let mut p = conformance::corpus::random_mpc(47);
    p.spec["codegen"]["float"] = serde_json::json!("f32");
    match run_within(&p, CAMPAIGN_TIME_LIMIT) {
        Outcome::Verified { regions, .. } => assert!(regions > 4000, "{regions} regions"),
        other => panic!("{}: {other:?}", p.name),
    }
}

/// Seeds of the badly scaled random MPC problems built.
const SCALED_COUNT: u64 = 12;

/// The random MPC problems in badly chosen units
/// (`conformance::corpus::badly_scaled_mpc`: each state rescaled by up to
/// 10^±4, the box's sides differing by up to 10^8) all build and agree
/// with the online QP (`run`). Rank tests and tree tolerances that were
/// not scale-invariant refused such plants as not stabilisable, or built
/// trees that the build's check refused.
#[test]
fn every_badly_scaled_random_mpc_problem_builds_and_verifies() {
    for seed in 0..SCALED_COUNT {
        let p = conformance::corpus::badly_scaled_mpc(seed);
        match run_within(&p, 120.0) {
            Outcome::Verified { regions, .. } => eprintln!("{}: {regions} regions", p.name),
            other => panic!("{}: {other:?}", p.name),
        }
    }
}

/// The mpQP of a corpus problem.
fn mpqp_of(p: &CorpusProblem) -> mpcgen::mpqp::Mpqp {
    let problem = problem_of(&p.name, &p.spec);
    problem.mpqp().expect("an mpQP").clone()
}

/// The online reference where its interior-point solve is poor: random
/// mpQPs past the corpus's seeds whose optimum is a vertex with
/// multipliers of 1e6-1e7. At seed 214's point, Clarabel's multipliers
/// named four rows for three variables, the singular KKT solve gave a
/// feasible point 3.7e-3 from the optimum with multipliers of any sign,
/// and the relative multiplier test accepted it. At seed 267's, Clarabel
/// stopped short and the exact active-set optimum's own round-off
/// (1.8e-8 in an active row) failed the primal check, so the point was
/// called infeasible. Both now equal the exact active-set solve (an
/// independent method: the dual active-set iteration) to the verification
/// tolerance (the two differ by 1e-7 at seed 267, where the multipliers'
/// size puts their round-off).
#[test]
fn the_online_reference_holds_at_vertices_of_large_multipliers() {
    let cases: [(u64, &[f64]); 2] = [
        (
            214,
            &[
                -0.10392746134728076,
                0.07494053674948131,
                -0.16674645436788416,
                0.25981959657405695,
                0.21284585193976346,
                0.29275256916047776,
                -0.3379665366185648,
                -0.026707057321090022,
            ],
        ),
        (
            267,
            &[
                0.01556085847251248,
                -0.007419160660939592,
                0.017153759787327878,
                -0.006452869926502534,
            ],
        ),
    ];
    for (seed, x) in cases {
        let mp = mpqp_of(&conformance::corpus::random_mpqp(seed));
        let (lin, rhs) = mp.qp_at(x);
        let exact = match mpcgen::qp::active_set::solve_qp(&mp.h, &lin, &mp.g, &rhs) {
            Some(mpcgen::qp::active_set::QpActiveSet::Optimal { x, .. }) => x,
            other => panic!("seed {seed}: exact solve {other:?}"),
        };
        let online = mpcgen::verify::OnlineSolver::new(&mp)
            .solve(x)
            .expect("online solve")
            .unwrap_or_else(|| panic!("seed {seed}: called infeasible"));
        for (i, (a, b)) in online.iter().zip(&exact).enumerate() {
            assert!(
                (a - b).abs() <= verify::LAW_TOL_REL * b.abs().max(1.0),
                "seed {seed}, output {i}: {a} against {b}"
            );
        }
    }
}

/// Where the online reference cannot decide, it says so: at this point of
/// rand_mpqp_285 the optimum is the KKT point of active set {2, 3, 4, 8, 9}
/// (multipliers up to 1.4e7; computed at 40 digits with mpmath, every row
/// held and every multiplier positive), u = (1.80579802791, 2.68433906673).
/// Clarabel calls the point infeasible and the exact active-set solve
/// stops 7.9e-4 outside row 3, so `verify` counted a disagreement that was
/// the reference's. The reference must not call it infeasible, and an
/// optimum it gives must be that one.
#[test]
fn the_online_reference_does_not_call_an_undecided_point_infeasible() {
    use mpcgen::verify::Decision;
    let mp = mpqp_of(&conformance::corpus::random_mpqp(285));
    let x = [
        0.007106831912695111,
        -0.008902314584759347,
        -0.0034935583169846875,
        0.009158943521664912,
        -0.0008487166836568458,
        0.006524143162612229,
    ];
    let optimum = [1.80579802791, 2.68433906673];
    match mpcgen::verify::OnlineSolver::new(&mp)
        .solve_decided(&x)
        .expect("online solve")
    {
        Decision::Infeasible => panic!("a feasible point called infeasible"),
        Decision::Undecided => {}
        Decision::Optimal(u) => {
            for (a, b) in u.iter().zip(optimum) {
                assert!((a - b).abs() <= 1e-6 * b.abs(), "{u:?} against {optimum:?}");
            }
        }
    }
}
