//! The emitted controllers in three layers, at 10,000 seeded points per
//! generated module (issue 3):
//!
//! 1. tree against partition: the law's tree walk (`evaluate`) finds the
//!    same region as a linear scan of the region table (`evaluate_scan`),
//!    away from region boundaries, and no point of the feasible set is in no
//!    region (no holes);
//! 2. emitted code against the law JSON: `generated::NAME::control/region`
//!    (compiled, as the firmware would) equal the host interpreter
//!    `evaluate_emitted` bit for bit, and, for f32 modules, the exact `f64`
//!    evaluation within the a priori round-off bound;
//! 3. emitted code against an online Clarabel solve of the same QP (for a
//!    DLQR module, against `u = -K x`): within
//!    [`ONLINE_TOL`] for f64 modules and `ONLINE_TOL` + the derived bound
//!    (`ExplicitLaw::roundoff_bound`, relative to the input range) for f32,
//!    with feasibility disagreements only next to the feasible set's boundary.
//!
//! Every module of `generated` is tested (through `for_each_module!`); the
//! law JSON and spec of module NAME are `generated/src/NAME.law.json` and
//! `specs/NAME.json`.

use std::path::PathBuf;

use mpcgen::ir::{ControllerKind, ExplicitLaw, FloatKind};
use mpcgen::tree::FacetRef;
use mpcgen::verify::OnlineSolver;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points per module.
const SAMPLES: usize = 10_000;

/// Absolute agreement with the online solve for f64 modules: the reference
/// Clarabel solve is accurate to ~1e-9, the law to round-off of its KKT
/// solve; 1e-6 is the tolerance.
const ONLINE_TOL: f64 = 1e-6;

/// Points within this distance of a region facet or of the feasible set's
/// boundary are "on a boundary": there the scan (first region within 1e-9)
/// and the tree (largest smallest slack) may legitimately pick either side,
/// and an online solve may call the point either feasible or not.
const MARGIN: f64 = 1e-7;

/// Share of points allowed to fall within [`MARGIN`] of a boundary (and so
/// skip the region comparison): far above the measure of a 1e-7 band.
const MAX_SKIPPED_SHARE: f64 = 0.01;

/// Share of points sampled from a box 10% larger than the region box, so
/// that out-of-box rejection is exercised too.
const OUTSIDE_SHARE: f64 = 0.05;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn load_law(name: &str) -> ExplicitLaw {
    let path = root().join(format!("generated/src/{name}.law.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let law: ExplicitLaw =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    law.validate()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    law
}

/// Slack `b - a·x` of a facet (positive inside).
fn slack(law: &ExplicitLaw, f: &FacetRef, x: &[f64]) -> f64 {
    let n = law.n_x;
    let a = &law.tree.plane_a[f.plane * n..(f.plane + 1) * n];
    let s = law.tree.plane_b[f.plane] - a.iter().zip(x).map(|(a, x)| a * x).sum::<f64>();
    if f.flip {
        -s
    } else {
        s
    }
}

/// Facets of the feasible set: oriented planes no other region uses the
/// other way round (computed here from the region table, by definition).
fn feasible_set_facets(law: &ExplicitLaw) -> Vec<FacetRef> {
    let mut seen = vec![[false; 2]; law.tree.plane_count()];
    for f in law.tree.region_facets.iter().flatten() {
        seen[f.plane][usize::from(f.flip)] = true;
    }
    seen.iter()
        .enumerate()
        .filter_map(|(plane, s)| match s {
            [true, false] => Some(FacetRef { plane, flip: false }),
            [false, true] => Some(FacetRef { plane, flip: true }),
            _ => None,
        })
        .collect()
}

/// What the compiled module returns at a point given in f64.
type Emitted<'a> = &'a dyn Fn(&[f64]) -> (Option<Vec<f64>>, Option<usize>);

fn seed_of(name: &str) -> u64 {
    // FNV-1a: a fixed seed per module, independent of module order.
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn three_layers(name: &str, emitted: Emitted<'_>) {
    let law = load_law(name);
    let problem = mpcgen::pipeline::load_problem(&root().join(format!("specs/{name}.json")))
        .unwrap_or_else(|e| panic!("{e}"));
    // A DLQR spec has no mpQP: its reference is its gain.
    let mut online = problem.mpqp().map(OnlineSolver::new);
    let bound = law.roundoff_bound();
    let k_facets = feasible_set_facets(&law);
    let round = |v: f64| match law.float {
        FloatKind::F32 => f64::from(v as f32),
        FloatKind::F64 => v,
    };
    let n = law.n_x;
    let mut rng = ChaCha8Rng::seed_from_u64(seed_of(name));
    let (mut skipped, mut compared_online, mut infeasible, mut outside) = (0, 0, 0, 0);
    let (mut worst_online, mut worst_f64) = (0.0_f64, 0.0_f64);
    for _ in 0..SAMPLES {
        let widen = if rng.random_bool(OUTSIDE_SHARE) {
            0.1
        } else {
            0.0
        };
        let x: Vec<f64> = (0..n)
            .map(|j| {
                let (lo, hi) = (law.x_min[j], law.x_max[j]);
                let pad = widen * (hi - lo);
                round(rng.random_range(lo - pad..=hi + pad))
            })
            .collect();
        let in_box = law.in_box(&x);
        let tree = law.evaluate(&x);
        let scan = law.evaluate_scan(&x);
        let host = law.evaluate_emitted(&x);
        let (u, region) = emitted(&x);
        if !in_box {
            outside += 1;
            assert!(
                u.is_none() && region.is_none(),
                "{name}: out-of-box {x:?} gave {u:?}"
            );
            assert!(
                !tree.feasible && !scan.feasible && !host.feasible,
                "{name}: {x:?}"
            );
            continue;
        }

        // Layer 2: the compiled module is the interpreter, bit for bit.
        assert_eq!(u, host.u, "{name}: control vs evaluate_emitted at {x:?}");
        assert_eq!(
            region, host.region,
            "{name}: region vs evaluate_emitted at {x:?}"
        );

        // Layer 1: tree against the region scan, away from boundaries.
        let best = law
            .tree
            .region_facets
            .iter()
            .map(|fs| {
                fs.iter()
                    .map(|f| slack(&law, f, &x))
                    .fold(f64::INFINITY, f64::min)
            })
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let k_slack = k_facets
            .iter()
            .map(|f| slack(&law, f, &x))
            .fold(f64::INFINITY, f64::min);
        let near_k = k_slack.abs() < MARGIN.max(bound.location);
        match best {
            Some((r, s)) if s >= MARGIN => {
                assert_eq!(scan.region, Some(r), "{name}: scan at {x:?}");
                assert_eq!(tree.region, Some(r), "{name}: tree vs partition at {x:?}");
            }
            Some((_, s)) if s <= -MARGIN && k_slack <= -MARGIN => {
                assert_eq!(scan.region, None, "{name}: scan at {x:?}");
                assert_eq!(tree.region, None, "{name}: tree outside K at {x:?}");
            }
            Some((_, s)) if s <= -MARGIN => {
                panic!("{name}: {x:?} is inside the feasible set but in no region (a hole)")
            }
            _ => skipped += 1,
        }

        // Layer 2 (f32): the emitted rounding stays within the derived bound.
        if let (Some(ue), Some(ut)) = (&u, &tree.u) {
            for i in 0..law.n_u {
                let e = (ue[i] - ut[i]).abs();
                worst_f64 = worst_f64.max(e);
                assert!(
                    e <= bound.output[i],
                    "{name}: output {i} off the exact law by {e:e} > bound {:e} at {x:?}",
                    bound.output[i]
                );
            }
        } else if u.is_some() != tree.u.is_some() {
            assert!(
                near_k,
                "{name}: f32 feasibility differs away from the boundary at {x:?}"
            );
        }

        // Layer 3: against the online QP (for a DLQR law: u = -K x with the
        // spec's Riccati gain; `tests/dlqr.rs` checks that gain itself).
        let reference = match (problem.lqr(), online.as_mut()) {
            (Some(lqr), _) if law.controller == ControllerKind::Dlqr => Some(
                (0..law.n_u)
                    .map(|i| -(0..n).map(|j| lqr.k[(i, j)] * x[j]).sum::<f64>())
                    .collect::<Vec<f64>>(),
            ),
            (_, Some(online)) => online
                .solve(&x)
                .unwrap_or_else(|e| panic!("{name}: online {e}")),
            (_, None) => panic!("{name}: neither a DLQR gain nor an mpQP"),
        };
        match (&u, &reference) {
            (Some(ue), Some(uo)) => {
                compared_online += 1;
                for i in 0..law.n_u {
                    let e = (ue[i] - uo[i]).abs();
                    worst_online = worst_online.max(e);
                    let tol = match law.float {
                        FloatKind::F64 => ONLINE_TOL,
                        FloatKind::F32 => ONLINE_TOL + bound.output[i],
                    };
                    assert!(e <= tol, "{name}: output {i} off the online solve by {e:e} > {tol:e} at {x:?}");
                }
            }
            (None, None) => infeasible += 1,
            _ => assert!(
                near_k,
                "{name}: emitted {u:?} vs online {reference:?} at {x:?} (feasible-set slack {k_slack:e})"
            ),
        }
    }
    println!(
        "{name}: {SAMPLES} points, {compared_online} compared online (max error {worst_online:.2e}), \
         {infeasible} infeasible, {outside} outside the box, {skipped} on a boundary; \
         emitted vs exact law max {worst_f64:.2e}, bound {:.2e} (location {:.2e} = {:.2e} R)",
        bound.output.iter().copied().fold(0.0, f64::max),
        bound.location,
        bound.location / bound.input_range
    );
    assert!(
        (skipped as f64) <= MAX_SKIPPED_SHARE * SAMPLES as f64,
        "{name}: {skipped} of {SAMPLES} points on a boundary"
    );
    assert!(
        compared_online > SAMPLES / 10,
        "{name}: too few feasible points compared"
    );
}

/// Non-finite and out-of-box states give `None`.
fn rejects_bad_input(name: &str, emitted: Emitted<'_>) {
    let law = load_law(name);
    let center: Vec<f64> = law
        .x_min
        .iter()
        .zip(&law.x_max)
        .map(|(a, b)| 0.5 * (a + b))
        .collect();
    for j in 0..law.n_x {
        let step = 1e-3 * (law.x_max[j] - law.x_min[j]);
        for bad in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            law.x_max[j] + step,
            law.x_min[j] - step,
        ] {
            let mut x = center.clone();
            x[j] = bad;
            assert_eq!(emitted(&x), (None, None), "{name}: x[{j}] = {bad}");
        }
    }
}

macro_rules! module_tests {
    ($name:ident) => {
        mod $name {
            use generated::$name as m;

            fn emitted(x: &[f64]) -> (Option<Vec<f64>>, Option<usize>) {
                let x: [m::Real; m::N_X] = core::array::from_fn(|j| x[j] as m::Real);
                (
                    m::control(&x).map(|u| u.iter().map(|v| f64::from(*v)).collect()),
                    m::region(&x),
                )
            }

            #[test]
            fn three_layers() {
                super::three_layers(stringify!($name), &emitted);
            }

            #[test]
            fn rejects_bad_input() {
                super::rejects_bad_input(stringify!($name), &emitted);
            }

            #[test]
            fn constants_match_the_law() {
                let law = super::load_law(stringify!($name));
                assert_eq!((m::N_X, m::N_U), (law.n_x, law.n_u));
                assert_eq!(m::N_REGIONS, law.regions.len());
                assert_eq!(m::DEPTH, law.tree.depth);
            }
        }
    };
}

generated::for_each_module!(module_tests);

/// Seeded states per f64 module for the f32 filter test, and the pairs of
/// them whose segment is bisected onto a plane.
const FILTER_STATES: usize = 2_000;

/// An f64 module's `filter_and_test`: at node `c` and state `x`, the f32
/// filter's decision (if any) and the f64 test's.
type FilterAndTest<const N: usize> = dyn Fn(usize, &[f64; N]) -> Option<(Option<bool>, bool)>;

/// The f32 sign filter that the bare-metal walk of an f64 module runs
/// before each f64 test (`filter_and_test`, the emitted code compiled on
/// the host): at seeded states of the box, and at states bisected onto the
/// node planes (where the filter must give way to f64) with their float
/// neighbours, it decides nothing that the f64 test decides otherwise; and
/// it decides most tests at the seeded states (it is not a filter that
/// never decides).
fn filter_agrees<const N: usize>(name: &str, test: &FilterAndTest<N>, law: &ExplicitLaw) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed_of(name) ^ 0xf32);
    let state = |rng: &mut ChaCha8Rng| -> [f64; N] {
        core::array::from_fn(|j| rng.random_range(law.x_min[j]..=law.x_max[j]))
    };
    let nodes = (0..).take_while(|c| test(*c, &[0.0; N]).is_some()).count();
    assert!(nodes > 0, "{name}: no node");
    let (mut decided, mut total, mut near) = (0usize, 0usize, 0usize);
    let check = |c: usize, x: &[f64; N], decided: &mut usize| {
        let (filter, exact) = test(c, x).expect("node in range");
        if let Some(below) = filter {
            assert_eq!(below, exact, "{name}: node {c} at {x:?}");
            *decided += 1;
        }
    };
    for _ in 0..FILTER_STATES {
        let x = state(&mut rng);
        let c = rng.random_range(0..nodes);
        check(c, &x, &mut decided);
        total += 1;
        // Onto node c's plane: bisect the segment to a state of the other
        // side, in f64, then every float neighbour of the last states.
        let y = state(&mut rng);
        let side = |z: &[f64; N]| test(c, z).expect("node in range").1;
        if side(&x) == side(&y) {
            continue;
        }
        let (mut lo, mut hi) = (x, y);
        for _ in 0..80 {
            let mid: [f64; N] = core::array::from_fn(|j| 0.5 * (lo[j] + hi[j]));
            if side(&mid) == side(&x) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        for base in [lo, hi] {
            let mut undecided = 0;
            for j in 0..N {
                for z in [base[j].next_down(), base[j], base[j].next_up()] {
                    let mut p = base;
                    p[j] = z;
                    let mut d = 0;
                    check(c, &p, &mut d);
                    undecided += 1 - d;
                }
            }
            near += usize::from(undecided > 0);
        }
    }
    assert!(
        10 * decided >= 9 * total,
        "{name}: the filter decided {decided} of {total} tests"
    );
    assert!(
        near > 0,
        "{name}: no bisected state left the filter undecided"
    );
}

macro_rules! filter_tests {
    ($($name:ident),*) => {
        mod f32_filter {
            $(
                #[test]
                fn $name() {
                    use generated::$name as m;
                    let law = super::load_law(stringify!($name));
                    assert_eq!(law.float, super::FloatKind::F64);
                    super::filter_agrees::<{ m::N_X }>(stringify!($name), &m::filter_and_test, &law);
                }
            )*

            /// Every f64 module of `generated` is listed above.
            #[test]
            fn every_f64_module_is_tested() {
                let listed = [$(stringify!($name)),*];
                let mut f64_modules = Vec::new();
                macro_rules! note {
                    ($m:ident) => {
                        if core::mem::size_of::<generated::$m::Real>() == 8 {
                            f64_modules.push(stringify!($m));
                        }
                    };
                }
                generated::for_each_module!(note);
                assert_eq!(f64_modules, listed);
            }
        }
    };
}

filter_tests!(coupled_masses, double_integrator, spring_tracking);
