//! The formulations beyond version 1 (`docs/spec-format.md`, "Formulations
//! beyond version 1") against the independent uncondensed reference
//! (`conformance::reference`), on seeded random problems written here as
//! spec files: tracking (output and reference), the Δu weight (with R = 0),
//! rate bounds, the control horizon, mixed rows (a pure-state row, active
//! at k = 0 where x_0 is the parameter, and a row mixing x and u), soft
//! state and mixed rows, each alone and together.
//!
//! Each spec is loaded and condensed by `mpcgen` (`pipeline::load_problem`)
//! and solved into its partition (`pipeline::solve`); the partition's law
//! (`Partition::locate`, `AffineLaw::apply`) and the built law's tree walk
//! (`pipeline::law_of`, `ExplicitLaw::evaluate`) are compared with the
//! reference at seeded points of the whole parameter box θ = (x_0, u_{−1},
//! r): the same feasibility away from the feasible set's boundary (the
//! margin test of `conformance::online`) and the same u_0 within
//! [`F64_LAW_TOL`] of the input range. Each feature's rows are checked to
//! be active at a share of the points (else its comparison would be
//! vacuous). Nothing is compared with numbers taken from `mpcgen`'s output.
//!
//! Then the soft constraints' promises (a law on the whole box; the exact
//! penalty equal to the hard law) and a tracking closed loop under
//! setpoint steps, explicit law against the online reference loop.

use std::path::PathBuf;

use conformance::reference::{MpcProblem, MpcSolution, Reference};
use conformance::sample;
use conformance::tol::{BOUNDARY_MARGIN, F64_LAW_TOL};
use mpcgen::partition::Partition;
use mpcgen::pipeline::{self, Problem, SolveOptions};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

/// Seeded points of the parameter box per problem.
const POINTS: usize = 300;

/// A comparison is not vacuous: at least this share of the points is
/// feasible for the reference (every problem is built feasible, with room,
/// around θ = 0).
const MIN_FEASIBLE_SHARE: f64 = 0.2;

/// At most this share of the points may disagree on feasibility within
/// [`BOUNDARY_MARGIN`] of the feasible set's boundary: uniform points fall
/// in a band 1e-6 wide about once in a million, so more than a few in a
/// hundred would mean the law's feasible set is off by more than
/// round-off (none have been seen).
const MAX_NEAR_BOUNDARY_SHARE: f64 = 0.02;

/// Point location in the partition: `mpcgen`'s own region-membership
/// tolerance (regions are closed, neighbours share facets up to round-off).
const LOCATE_TOL: f64 = mpcgen::tol::POINT_IN_REGION;

/// Where to write the generated spec file of `name`: the system's
/// temporary directory, a name unique to this test run.
fn spec_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "conformance-formulations-{}-{name}.json",
        std::process::id()
    ))
}

/// Writes `spec` to a file, loads and condenses it as `mpcgen build` does
/// (the file removed again).
fn load_spec(spec: &Value) -> Problem {
    let name = spec["name"].as_str().expect("a spec name");
    let path = spec_path(name);
    let text = serde_json::to_string_pretty(spec).expect("spec serialises");
    std::fs::write(&path, &text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let problem = pipeline::load_problem(&path);
    // Best effort: the file is in the system's temporary directory.
    let _ = std::fs::remove_file(&path);
    problem.unwrap_or_else(|e| panic!("{name}: {e}\n{text}"))
}

/// Solver options: one thread (the suite shares the cores).
fn options() -> SolveOptions {
    SolveOptions {
        threads: 1,
        ..SolveOptions::default()
    }
}

/// The explicit solution.
fn partition_of(problem: &Problem, spec: &Value) -> Partition {
    pipeline::solve(problem, &options(), None).unwrap_or_else(|e| {
        panic!(
            "{}: {e}\n{}",
            problem.spec.name,
            serde_json::to_string_pretty(spec).unwrap_or_default()
        )
    })
}

/// The partition's law at θ (`None`: θ in no region).
fn law_at(partition: &Partition, theta: &[f64]) -> Option<Vec<f64>> {
    let i = partition.locate(theta, LOCATE_TOL)?;
    Some(partition.regions[i].law.apply(theta))
}

// ---------------------------------------------------------------------------
// Seeded random problems.

/// Which formulations a generated problem uses.
#[derive(Debug, Clone, Copy, Default)]
struct Features {
    /// `output.c` (p rows, random).
    output: bool,
    /// `output.reference` (needs `output`).
    reference: bool,
    /// `weights.r_delta`, with R = 0 (for two inputs, sometimes R
    /// singular but not zero); the terminal weight then "q" or a matrix.
    r_delta_only: bool,
    /// `weights.r_delta` on top of R > 0.
    r_delta: bool,
    /// `constraints.du_min`/`du_max`.
    rates: bool,
    /// `control_horizon` (None: absent, N_c = N).
    control_horizon: Option<usize>,
    /// `constraints.mixed`: a pure-state row and a row mixing x and u.
    mixed: bool,
    /// `constraints.soft.states`.
    soft_states: bool,
    /// `constraints.soft.mixed`.
    soft_mixed: bool,
    /// `"terminal_set": "lqr_admissible"` (no mixed rows: their row 1 is
    /// one-sided, which the admissible set refuses).
    terminal_set: bool,
}

/// Sizes of a generated problem.
#[derive(Debug, Clone, Copy)]
struct Dims {
    /// States.
    n: usize,
    /// Inputs.
    m: usize,
    /// Outputs (with `output`).
    p: usize,
    /// Horizon.
    horizon: usize,
}

/// Rounds to 4 decimals: short spec files that read well in a report (the
/// reference reads the parsed spec, so nothing depends on the rounding).
fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn round_all(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| round(*x)).collect()
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| round_all(&m.row(i).iter().copied().collect::<Vec<_>>()))
        .collect()
}

/// A random matrix with entries uniform in [−1, 1].
fn uniform(rng: &mut ChaCha8Rng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0))
}

/// A random plant `(A, B)`: eigenvalues of modulus up to `radius` (a
/// rotation block scaled by `radius`, and for n = 3 a real mode), in random
/// well-conditioned coordinates; B random with (A, B) controllable.
fn plant(rng: &mut ChaCha8Rng, n: usize, m: usize, radius: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    loop {
        let phi: f64 = rng.random_range(0.05..0.6);
        let mut core = DMatrix::zeros(n, n);
        core[(0, 0)] = radius * phi.cos();
        core[(0, 1)] = -radius * phi.sin();
        core[(1, 0)] = radius * phi.sin();
        core[(1, 1)] = radius * phi.cos();
        if n == 3 {
            core[(2, 2)] = rng.random_range(0.3..0.9) * radius.min(1.0);
        }
        let t = DMatrix::identity(n, n) + uniform(rng, n, n) * 0.3;
        let Some(ti) = t.clone().try_inverse() else {
            continue;
        };
        let a = (&t * core * ti).map(round);
        let b = uniform(rng, n, m).map(round);
        // Controllability: the smallest singular value of [B AB … A^{n−1}B].
        let mut ctrb = DMatrix::zeros(n, n * m);
        let mut blk = b.clone();
        for k in 0..n {
            ctrb.view_mut((0, k * m), (n, m)).copy_from(&blk);
            blk = &a * blk;
        }
        let smallest = ctrb.svd(false, false).singular_values.min();
        if smallest > 0.1 {
            return (a, b);
        }
    }
}

/// A diagonal weight with entries uniform in `[lo, hi)`.
fn diag(rng: &mut ChaCha8Rng, k: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..k).map(|_| round(rng.random_range(lo..hi))).collect()
}

/// A weight as the spec writes it: a diagonal vector (entries in
/// `[lo, hi)`), or for k > 1 one time in three a full symmetric positive
/// definite matrix L Lᵀ + lo·I of the same scale.
fn weight(rng: &mut ChaCha8Rng, k: usize, lo: f64, hi: f64) -> Value {
    if k > 1 && rng.random_range(0..3) == 0 {
        let l = uniform(rng, k, k) * (hi - lo).sqrt();
        let w = (&l * l.transpose() + DMatrix::identity(k, k) * lo).map(round);
        json!(rows(&w))
    } else {
        json!(diag(rng, k, lo, hi))
    }
}

/// The spec of one random problem: `name`, its seed, its features and
/// sizes; a stable plant for even seeds, an unstable one for odd (the
/// stream seeded by both the name and the seed).
fn random_spec(name: &str, seed: u64, f: Features, d: Dims) -> Value {
    // The stream depends on the name too, so feature sets do not share
    // their plants.
    let tag = name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    let mut rng =
        ChaCha8Rng::seed_from_u64(sample::SEED ^ tag ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let (n, m) = (d.n, d.m);
    let radius = if seed.is_multiple_of(2) {
        rng.random_range(0.6..0.95)
    } else {
        rng.random_range(1.03..1.2)
    };
    let (a, b) = plant(&mut rng, n, m, radius);
    let p = if f.output { d.p } else { n };
    let q = weight(&mut rng, p, 0.5, 3.0);
    let r = if f.r_delta_only {
        // R = 0, or for two inputs sometimes singular but not zero.
        if m == 2 && rng.random::<bool>() {
            let v = [round(rng.random_range(-1.0..1.0)), 0.5];
            json!([[v[0] * v[0], v[0] * v[1]], [v[0] * v[1], v[1] * v[1]]])
        } else {
            json!(vec![0.0; m])
        }
    } else {
        weight(&mut rng, m, 0.1, 1.0)
    };
    let mut weights = json!({ "q": q, "r": r });
    if f.r_delta_only || f.r_delta {
        weights["r_delta"] = weight(&mut rng, m, 0.1, 1.0);
    }
    // Seeds 0 and 1 (a stable and an unstable plant): "lqr" where allowed
    // (R > 0, no reference), else "q"; seed 2: "q"; seed 3 a p×p matrix
    // on the terminal error.
    weights["terminal"] = match seed % 4 {
        0 | 1 if !f.r_delta_only && !f.reference => json!("lqr"),
        3 => {
            let l = uniform(&mut rng, p, p);
            let pm = (&l * l.transpose() + DMatrix::identity(p, p) * 0.5).map(round);
            json!(rows(&pm))
        }
        _ => json!("q"),
    };

    let ub: Vec<f64> = diag(&mut rng, m, 0.5, 1.5);
    // The box of x_0, and state bounds inside it (60-95 %), so that the
    // state rows act at k = 1 from a fair part of the box.
    let xbox: Vec<f64> = diag(&mut rng, n, 1.5, 3.0);
    let xb: Vec<f64> = xbox
        .iter()
        .map(|b| round(b * rng.random_range(0.6..0.95)))
        .collect();
    // The first state bounded, the others at random.
    let bounded: Vec<bool> = (0..n).map(|i| i == 0 || rng.random::<bool>()).collect();
    let x_max: Vec<Value> = (0..n)
        .map(|i| {
            if bounded[i] {
                json!(xb[i])
            } else {
                Value::Null
            }
        })
        .collect();
    let x_min: Vec<Value> = (0..n)
        .map(|i| {
            if bounded[i] {
                json!(-xb[i])
            } else {
                Value::Null
            }
        })
        .collect();
    let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<_>>();
    let mut constraints = json!({
        "u_min": neg(&ub), "u_max": ub,
        "x_min": x_min, "x_max": x_max,
    });
    if f.rates {
        // Per input and side: a bound (20-80 % of the input bound), one
        // time in eight 0 (the input may only rise, or only fall), one time
        // in eight none (never both sides of one input).
        let (mut dmin, mut dmax) = (vec![], vec![]);
        for u in &ub {
            let side = |rng: &mut ChaCha8Rng, sign: f64| match rng.random_range(0..8) {
                0 => json!(0.0),
                1 => Value::Null,
                _ => json!(sign * round(u * rng.random_range(0.2..0.8))),
            };
            let lo = side(&mut rng, -1.0);
            let hi = if lo.is_null() {
                json!(round(u * rng.random_range(0.2..0.8)))
            } else {
                side(&mut rng, 1.0)
            };
            dmin.push(lo);
            dmax.push(hi);
        }
        constraints["du_min"] = json!(dmin);
        constraints["du_max"] = json!(dmax);
    }
    if f.mixed {
        // Row 0 on the state alone (A_u = 0): at k = 0 it is a condition on
        // θ; its bounds cut 10-40 % off the largest |A_x x| on the box.
        // Row 1 mixes x and u, mostly u (a state-dependent input limit,
        // |A_u| ~ 1, |A_x| ≤ 0.5): one-sided, at 30-70 % of what the input
        // bounds reach, so it acts wherever the inputs work hard.
        let mut ax = uniform(&mut rng, 2, n);
        let mut au = uniform(&mut rng, 2, m);
        au.row_mut(0).fill(0.0);
        ax.row_mut(1).scale_mut(0.5);
        for j in 0..m {
            au[(1, j)] = au[(1, j)].signum() * (0.5 + 0.5 * au[(1, j)].abs());
        }
        let (ax, au) = (ax.map(round), au.map(round));
        let reach0: f64 = (0..n).map(|j| ax[(0, j)].abs() * xbox[j]).sum();
        let reach1: f64 = (0..m).map(|j| au[(1, j)].abs() * ub[j]).sum();
        let c0 = round(reach0 * rng.random_range(0.6..0.9));
        let c1 = round(reach1 * rng.random_range(0.3..0.7));
        constraints["mixed"] = json!({
            "a_x": rows(&ax), "a_u": rows(&au),
            "min": [-c0, null], "max": [c0, c1],
        });
    }
    if f.soft_states || f.soft_mixed {
        constraints["soft"] = json!({
            "states": f.soft_states, "mixed": f.soft_mixed,
            "linear": round(rng.random_range(0.0..50.0)),
            "quadratic": round(rng.random_range(1.0..50.0)),
        });
    }
    let mut region = json!({ "x_min": neg(&xbox), "x_max": xbox });
    let mut spec = json!({
        "format": 1,
        "name": name,
        "model": { "discrete": { "a": rows(&a), "b": rows(&b) } },
        "horizon": d.horizon,
        "weights": weights,
        "constraints": constraints,
        "codegen": { "float": "f64" },
    });
    if let Some(nc) = f.control_horizon {
        spec["control_horizon"] = json!(nc);
    }
    if f.terminal_set {
        spec["terminal_set"] = json!("lqr_admissible");
    }
    if f.output {
        let c = uniform(&mut rng, d.p, n).map(round);
        spec["output"] = json!({ "c": rows(&c), "reference": f.reference });
        if f.reference {
            region["r_min"] = json!(vec![-1.0; d.p]);
            region["r_max"] = json!(vec![1.0; d.p]);
        }
    }
    if f.rates || f.r_delta || f.r_delta_only {
        // Up to 30 % wider than the input bounds: with rate bounds, a
        // previous input far outside them leaves no feasible u_0.
        let wide: Vec<f64> = ub
            .iter()
            .map(|u| round(u * rng.random_range(1.0..1.3)))
            .collect();
        region["u_prev_min"] = json!(neg(&wide));
        region["u_prev_max"] = json!(wide);
    }
    spec["region"] = region;
    spec
}

// ---------------------------------------------------------------------------
// The comparison.

/// What comparing a law with the reference found.
#[derive(Debug, Default)]
struct Comparison {
    points: usize,
    /// Points where the reference is feasible.
    feasible: usize,
    /// Points where the law answers.
    answered: usize,
    /// Feasibility disagreements within [`BOUNDARY_MARGIN`] of the boundary.
    near_boundary: usize,
    /// Feasibility disagreements away from it: (θ, law answers).
    disagreements: Vec<(Vec<f64>, bool)>,
    /// Largest |u_law − u_ref| / input scale, and where.
    worst: (f64, Vec<f64>),
    /// The rows active at the reference's minimisers.
    activity: Activity,
}

/// A row counts as active at the reference's minimiser when it holds with
/// equality to this, relative to max(1, |bound|): the minimiser is polished
/// to its active set's KKT solution (round-off ~1e-12), and inactive rows
/// of these random problems are far from their bounds almost surely.
const ACTIVE_TOL: f64 = 1e-7;

/// At how many feasible points the reference's minimiser has each kind of
/// row active (or the slack positive): the checks are not vacuous only
/// where the feature's rows act.
#[derive(Debug, Default, Clone, Copy)]
struct Activity {
    /// Feasible points looked at.
    points: usize,
    /// An input bound active.
    inputs: usize,
    /// A rate bound active.
    rates: usize,
    /// A state bound active (or, when soft, at its relaxed value).
    states: usize,
    /// A mixed row active at k ≥ 1 (at its relaxed value when soft).
    mixed: usize,
    /// The slack positive.
    slack: usize,
    /// The pure-state mixed row (row 0) violated by x_0 itself: hard, the
    /// point is infeasible; soft, the slack pays for it.
    state_row_at_zero: usize,
    /// A row of the terminal set active at x_N.
    terminal: usize,
}

impl std::ops::AddAssign for Activity {
    fn add_assign(&mut self, o: Activity) {
        self.points += o.points;
        self.inputs += o.inputs;
        self.rates += o.rates;
        self.states += o.states;
        self.mixed += o.mixed;
        self.slack += o.slack;
        self.state_row_at_zero += o.state_row_at_zero;
        self.terminal += o.terminal;
    }
}

/// Whether `v` is at `lo` or `hi` (shifted by `relax` outward) to [`ACTIVE_TOL`].
fn at_bound(v: f64, lo: Option<f64>, hi: Option<f64>, relax: f64) -> bool {
    let near = |b: f64| (v - b).abs() <= ACTIVE_TOL * b.abs().max(1.0);
    lo.is_some_and(|l| near(l - relax)) || hi.is_some_and(|h| near(h + relax))
}

/// The rows active at the reference's minimiser `s` at θ (x_0 its first
/// entries).
fn activity_at(m: &MpcProblem, theta: &[f64], s: &MpcSolution) -> Activity {
    let (n, nu) = (m.n_x(), m.n_u());
    let eps = s.slack.unwrap_or(0.0);
    let soft_states = m.soft.as_ref().is_some_and(|s| s.states);
    let soft_mixed = m.soft.as_ref().is_some_and(|s| s.mixed);
    let prev: Vec<f64> = theta[m.layout.previous_input_range()].to_vec();
    let mut a = Activity {
        points: 1,
        ..Activity::default()
    };
    let flag = |hit: bool, count: &mut usize| *count = (*count).max(usize::from(hit));
    for k in 0..m.horizon {
        let u = &s.inputs[k];
        for (i, &ui) in u.iter().enumerate() {
            flag(at_bound(ui, m.u_min[i], m.u_max[i], 0.0), &mut a.inputs);
            let before = if k == 0 {
                prev.get(i).copied()
            } else {
                Some(s.inputs[k - 1][i])
            };
            if let Some(b) = before {
                flag(
                    at_bound(ui - b, m.du_min[i], m.du_max[i], 0.0),
                    &mut a.rates,
                );
            }
        }
        let relax = if soft_states { eps } else { 0.0 };
        for i in 0..n {
            let x = s.states[k][i];
            flag(at_bound(x, m.x_min[i], m.x_max[i], relax), &mut a.states);
        }
        if let (Some(mx), true) = (&m.mixed, k >= 1) {
            let relax = if soft_mixed { eps } else { 0.0 };
            let x = &s.states[k - 1];
            for row in 0..mx.a_x.nrows() {
                let v: f64 = (0..n).map(|j| mx.a_x[(row, j)] * x[j]).sum::<f64>()
                    + (0..nu).map(|j| mx.a_u[(row, j)] * u[j]).sum::<f64>();
                flag(at_bound(v, mx.min[row], mx.max[row], relax), &mut a.mixed);
            }
        }
    }
    flag(eps > ACTIVE_TOL, &mut a.slack);
    if let (Some((th, tb)), Some(x_n)) = (&m.terminal_set, s.states.last()) {
        for r in 0..th.nrows() {
            let v: f64 = (0..n).map(|j| th[(r, j)] * x_n[j]).sum();
            flag(at_bound(v, None, Some(tb[r]), 0.0), &mut a.terminal);
        }
    }
    a
}

/// Whether x_0 = θ[..n] violates the pure-state mixed row (row 0).
fn state_row_violated(m: &MpcProblem, theta: &[f64]) -> bool {
    let Some(mx) = &m.mixed else {
        return false;
    };
    let v: f64 = (0..m.n_x()).map(|j| mx.a_x[(0, j)] * theta[j]).sum();
    mx.min[0].is_some_and(|l| v < l) || mx.max[0].is_some_and(|h| v > h)
}

/// The input scale of output `i`: its range where bounded (every generated
/// problem bounds its inputs).
fn input_scale(reference: &Reference, i: usize) -> f64 {
    match reference.input_bounds(i) {
        (Some(l), Some(h)) if h > l => h - l,
        _ => 1.0,
    }
}

/// The reference's minimiser at each point (`None`: infeasible).
fn solve_all(reference: &Reference, points: &[Vec<f64>]) -> Vec<Option<MpcSolution>> {
    let Reference::Mpc(mpc) = reference else {
        panic!("not an MPC spec");
    };
    points
        .iter()
        .map(|theta| {
            mpc.solve_full(theta, 0.0)
                .unwrap_or_else(|e| panic!("reference at {theta:?}: {e}"))
        })
        .collect()
}

/// The law `law` against the reference at `points`, whose minimisers
/// ([`solve_all`]) are `solutions`.
fn compare(
    law: impl Fn(&[f64]) -> Option<Vec<f64>>,
    reference: &Reference,
    points: &[Vec<f64>],
    solutions: &[Option<MpcSolution>],
) -> Comparison {
    let Reference::Mpc(mpc) = reference else {
        panic!("not an MPC spec");
    };
    let mut c = Comparison::default();
    for (theta, full) in points.iter().zip(solutions) {
        c.points += 1;
        let u_law = law(theta);
        if state_row_violated(mpc, theta) {
            c.activity.state_row_at_zero += 1;
        }
        if let Some(s) = full {
            c.activity += activity_at(mpc, theta, s);
        }
        let u_ref = full.as_ref().map(|s| &s.inputs[0]);
        c.feasible += usize::from(u_ref.is_some());
        c.answered += usize::from(u_law.is_some());
        match (&u_law, u_ref) {
            (Some(ul), Some(ur)) => {
                for (i, (a, b)) in ul.iter().zip(ur).enumerate() {
                    let e = (a - b).abs() / input_scale(reference, i);
                    if e > c.worst.0 {
                        c.worst = (e, theta.clone());
                    }
                }
            }
            (None, None) => {}
            (Some(_), None) | (None, Some(_)) => {
                // Flips when loosened (law feasible) or tightened (law
                // infeasible) by the margin: on the boundary.
                let law_feasible = u_law.is_some();
                let margin = if law_feasible {
                    BOUNDARY_MARGIN
                } else {
                    -BOUNDARY_MARGIN
                };
                let flipped = reference
                    .solve(theta, margin)
                    .unwrap_or_else(|e| panic!("reference at {theta:?}: {e}"))
                    .is_some()
                    == law_feasible;
                if flipped {
                    c.near_boundary += 1;
                } else {
                    c.disagreements.push((theta.clone(), law_feasible));
                }
            }
        }
    }
    c
}

/// Asserts what [`check_spec`] promises of one comparison (`layer` names
/// the law evaluated).
fn assert_agrees(name: &str, layer: &str, c: &Comparison, text: &str) {
    assert!(
        c.disagreements.is_empty(),
        "{name} ({layer}): {} feasibility disagreements away from the boundary, first (θ, law \
         answers) {:?}\n{text}",
        c.disagreements.len(),
        c.disagreements.first()
    );
    assert!(
        c.worst.0 <= F64_LAW_TOL,
        "{name} ({layer}): |u_law − u_ref| = {:e} of the input range at θ = {:?}\n{text}",
        c.worst.0,
        c.worst.1
    );
    assert!(
        c.near_boundary as f64 <= MAX_NEAR_BOUNDARY_SHARE * c.points as f64,
        "{name} ({layer}): {} of {} points on the feasible set's boundary\n{text}",
        c.near_boundary,
        c.points
    );
}

/// Solves `spec` explicitly and checks its law against the reference at
/// [`POINTS`] seeded points of its parameter box, both the partition
/// (`Partition::locate`) and the built law's tree walk (`pipeline::law_of`,
/// `ExplicitLaw::evaluate`, what the emitted code computes); returns the
/// partition's comparison and the region count.
fn check_spec(spec: &Value, seed: u64) -> (Comparison, usize) {
    let problem = load_spec(spec);
    let name = problem.spec.name.clone();
    let text = serde_json::to_string_pretty(spec).unwrap_or_default();
    let start = std::time::Instant::now();
    let partition = partition_of(&problem, spec);
    let solve_time = start.elapsed().as_secs_f64();
    let law = pipeline::law_of(&problem, &options(), None)
        .unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
    let reference = Reference::of(&problem).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (lo, hi) = (&problem.spec.region.lo, &problem.spec.region.hi);
    assert_eq!(
        lo.len(),
        problem.spec.parameters().len(),
        "{name}: θ layout"
    );
    let points = sample::random(lo, hi, POINTS, sample::SEED ^ seed);
    let solutions = solve_all(&reference, &points);
    let c = compare(|t| law_at(&partition, t), &reference, &points, &solutions);
    let tree = compare(|t| law.evaluate(t).u, &reference, &points, &solutions);
    eprintln!(
        "{name}: n_θ = {}, terminal {}, {} regions in {solve_time:.2} s; {} points, {} feasible, \
         {} answered, {} near the boundary, worst error {:.2e} (tree {:.2e}); {:?}",
        lo.len(),
        spec["weights"]["terminal"],
        partition.regions.len(),
        c.points,
        c.feasible,
        c.answered,
        c.near_boundary,
        c.worst.0,
        tree.worst.0,
        c.activity
    );
    assert_agrees(&name, "partition", &c, &text);
    assert_agrees(&name, "tree", &tree, &text);
    assert!(
        c.feasible as f64 >= MIN_FEASIBLE_SHARE * c.points as f64,
        "{name}: only {} of {} points feasible: a vacuous comparison\n{text}",
        c.feasible,
        c.points
    );
    (c, partition.regions.len())
}

/// Problems per feature set: seeds `0..SEEDS` (even: stable plant, odd:
/// unstable).
const SEEDS: u64 = 4;

/// Checks `SEEDS` random problems with features `f`; the sizes drawn per
/// seed by `dims`.
fn check_feature(tag: &str, f: Features, dims: impl Fn(&mut ChaCha8Rng) -> Dims) -> Activity {
    let mut total = Activity::default();
    for seed in 0..SEEDS {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xd1_75);
        let d = dims(&mut rng);
        let spec = random_spec(&format!("{tag}_{seed}"), seed, f, d);
        total += check_spec(&spec, seed).0.activity;
    }
    eprintln!("{tag}: {total:?}");
    total
}

/// A feature's rows count as exercised when they are active at at least
/// this share of the feasible points of its problems (a few dozen of the
/// ~1000 points): a wrong row then shows in the comparison.
const MIN_ACTIVE_SHARE: f64 = 0.02;

/// Asserts that each named count of `total` reaches [`MIN_ACTIVE_SHARE`]
/// of its points.
fn assert_active(tag: &str, total: &Activity, counts: &[(&str, usize)]) {
    for (what, count) in counts {
        assert!(
            *count as f64 >= MIN_ACTIVE_SHARE * total.points as f64,
            "{tag}: the {what} act at only {count} of {} feasible points: the check is vacuous",
            total.points
        );
    }
}

/// n ∈ {2, 3}, m ∈ {1, 2} (n + m ≤ 4), p ∈ 1..=min(2, n), N ∈ 3..=6.
fn small(rng: &mut ChaCha8Rng) -> Dims {
    let n = rng.random_range(2..=3usize);
    let m = if n == 3 {
        1
    } else {
        rng.random_range(1..=2usize)
    };
    Dims {
        n,
        m,
        p: rng.random_range(1..=n.min(2)),
        horizon: rng.random_range(3..=6usize),
    }
}

/// As [`small`], with one output, two inputs only with two states, and
/// N ∈ 3..=5: for feature sets whose parameter vector is long (state,
/// previous input, reference).
fn compact(rng: &mut ChaCha8Rng) -> Dims {
    let n = rng.random_range(2..=3usize);
    Dims {
        n,
        m: if n == 2 {
            rng.random_range(1..=2usize)
        } else {
            1
        },
        p: 1,
        horizon: rng.random_range(3..=5usize),
    }
}

#[test]
fn version_1_regulator() {
    let t = check_feature("v1", Features::default(), small);
    assert_active(
        "v1",
        &t,
        &[("input bounds", t.inputs), ("state bounds", t.states)],
    );
}

#[test]
fn tracking_with_reference() {
    let f = Features {
        output: true,
        reference: true,
        ..Features::default()
    };
    let t = check_feature("tracking", f, small);
    assert_active(
        "tracking",
        &t,
        &[("input bounds", t.inputs), ("state bounds", t.states)],
    );
}

#[test]
fn output_weight_without_reference() {
    // "lqr" is then the Riccati solution for CᵀQC, on x_N.
    let f = Features {
        output: true,
        ..Features::default()
    };
    let t = check_feature("output", f, small);
    assert_active(
        "output",
        &t,
        &[("input bounds", t.inputs), ("state bounds", t.states)],
    );
}

#[test]
fn delta_u_weight_with_r_zero() {
    let f = Features {
        r_delta_only: true,
        ..Features::default()
    };
    let t = check_feature("du_weight", f, compact);
    assert_active("du_weight", &t, &[("input bounds", t.inputs)]);
}

#[test]
fn delta_u_weight_with_r() {
    let f = Features {
        r_delta: true,
        ..Features::default()
    };
    let t = check_feature("du_weight_r", f, compact);
    assert_active("du_weight_r", &t, &[("input bounds", t.inputs)]);
}

#[test]
fn rate_bounds() {
    let f = Features {
        rates: true,
        ..Features::default()
    };
    let t = check_feature("rates", f, compact);
    assert_active("rates", &t, &[("rate bounds", t.rates)]);
}

#[test]
fn control_horizon_one() {
    let f = Features {
        control_horizon: Some(1),
        ..Features::default()
    };
    let t = check_feature("nc1", f, small);
    assert_active("nc1", &t, &[("state bounds", t.states)]);
}

#[test]
fn control_horizon_two() {
    let f = Features {
        control_horizon: Some(2),
        ..Features::default()
    };
    let t = check_feature("nc2", f, small);
    assert_active(
        "nc2",
        &t,
        &[("input bounds", t.inputs), ("state bounds", t.states)],
    );
}

#[test]
fn control_horizon_equal_to_horizon() {
    // Given explicitly as N: the same problem as without the key.
    let mut t = Activity::default();
    for seed in 0..SEEDS {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xd1_75);
        let d = small(&mut rng);
        let f = Features {
            control_horizon: Some(d.horizon),
            ..Features::default()
        };
        t += check_spec(&random_spec(&format!("ncn_{seed}"), seed, f, d), seed)
            .0
            .activity;
    }
    assert_active("ncn", &t, &[("input bounds", t.inputs)]);
}

#[test]
fn control_horizon_with_rates_and_delta_u() {
    // The held inputs have Δu = 0 after N_c: the rate rows and the Δu
    // weight at k ≥ N_c must not act on them.
    let f = Features {
        control_horizon: Some(2),
        rates: true,
        r_delta_only: true,
        ..Features::default()
    };
    let t = check_feature("nc2_rates", f, compact);
    assert_active("nc2_rates", &t, &[("rate bounds", t.rates)]);
}

#[test]
fn lqr_admissible_terminal_set() {
    let f = Features {
        terminal_set: true,
        ..Features::default()
    };
    let t = check_feature("terminal", f, small);
    assert_active("terminal", &t, &[("terminal set rows", t.terminal)]);
}

#[test]
fn mixed_rows() {
    let f = Features {
        mixed: true,
        ..Features::default()
    };
    let t = check_feature("mixed", f, small);
    assert_active(
        "mixed",
        &t,
        &[
            ("mixed rows at k ≥ 1", t.mixed),
            ("pure-state row at k = 0", t.state_row_at_zero),
        ],
    );
}

#[test]
fn soft_states() {
    let f = Features {
        soft_states: true,
        ..Features::default()
    };
    let t = check_feature("soft_states", f, small);
    assert_active("soft_states", &t, &[("slack", t.slack)]);
}

#[test]
fn soft_mixed_rows() {
    let f = Features {
        mixed: true,
        soft_mixed: true,
        ..Features::default()
    };
    let t = check_feature("soft_mixed", f, small);
    assert_active(
        "soft_mixed",
        &t,
        &[
            ("slack", t.slack),
            ("mixed rows at k ≥ 1", t.mixed),
            ("pure-state row at k = 0", t.state_row_at_zero),
        ],
    );
}

#[test]
fn soft_states_and_mixed_rows() {
    let f = Features {
        mixed: true,
        soft_states: true,
        soft_mixed: true,
        ..Features::default()
    };
    let t = check_feature("soft_both", f, small);
    assert_active(
        "soft_both",
        &t,
        &[
            ("slack", t.slack),
            ("state bounds", t.states),
            ("mixed rows at k ≥ 1", t.mixed),
        ],
    );
}

#[test]
fn tracking_with_delta_u_rates_and_control_horizon() {
    let f = Features {
        output: true,
        reference: true,
        r_delta_only: true,
        rates: true,
        control_horizon: Some(2),
        ..Features::default()
    };
    let t = check_feature("tracking_du", f, compact);
    assert_active(
        "tracking_du",
        &t,
        &[("rate bounds", t.rates), ("state bounds", t.states)],
    );
}

#[test]
fn all_together() {
    let f = Features {
        output: true,
        reference: true,
        r_delta_only: true,
        rates: true,
        control_horizon: Some(2),
        mixed: true,
        soft_states: true,
        soft_mixed: true,
        ..Features::default()
    };
    let t = check_feature("all", f, |rng| Dims {
        n: 2,
        m: 1,
        p: 1,
        horizon: rng.random_range(3..=4usize),
    });
    assert_active(
        "all",
        &t,
        &[
            ("input bounds", t.inputs),
            ("rate bounds", t.rates),
            ("state bounds", t.states),
            ("mixed rows at k ≥ 1", t.mixed),
            ("pure-state row at k = 0", t.state_row_at_zero),
            ("slack", t.slack),
        ],
    );
}

#[test]
fn horizon_one_with_everything() {
    // N = 1: one input, no stage after k = 0, the terminal weight on x_1,
    // the mixed rows at k = 0 only (x_0 the parameter), Δu_0 alone.
    let f = Features {
        output: true,
        reference: true,
        r_delta_only: true,
        rates: true,
        mixed: true,
        soft_states: true,
        ..Features::default()
    };
    let t = check_feature("n1", f, |rng| Dims {
        horizon: 1,
        ..compact(rng)
    });
    assert_active(
        "n1",
        &t,
        &[
            ("rate bounds", t.rates),
            ("pure-state row at k = 0", t.state_row_at_zero),
        ],
    );
}

/// The reference's rows for a terminal set `H x_N ≤ h` (for
/// `terminal_set`, which `mpcgen` does not build yet, so only the
/// reference is tested): a set that the state bounds at k = N already
/// imply changes nothing, and a small box around the origin holds x_N in
/// it, changing the minimiser or making the point infeasible.
#[test]
fn reference_terminal_set_rows() {
    /// Equal minimisers: both polished to round-off.
    const SAME_TOL: f64 = 1e-9;
    /// Half-width of the small terminal box.
    const SMALL: f64 = 0.05;
    let d = Dims {
        n: 2,
        m: 1,
        p: 1,
        horizon: 4,
    };
    let spec = random_spec("terminal_rows", 1, Features::default(), d);
    let problem = load_spec(&spec);
    let Reference::Mpc(base) = Reference::of(&problem).unwrap_or_else(|e| panic!("{e}")) else {
        panic!("not an MPC spec");
    };
    let n = base.n_x();
    let (mut rows, mut rhs) = (vec![], vec![]);
    for i in 0..n {
        for (sign, bound) in [(1.0, base.x_max[i]), (-1.0, base.x_min[i].map(|v| -v))] {
            if let Some(b) = bound {
                let mut row = vec![0.0; n];
                row[i] = sign;
                rows.push(row);
                rhs.push(b);
            }
        }
    }
    let implied = MpcProblem {
        terminal_set: Some((
            DMatrix::from_fn(rows.len(), n, |r, c| rows[r][c]),
            DVector::from_vec(rhs),
        )),
        ..base.clone()
    };
    let boxed = DMatrix::from_fn(2 * n, n, |r, c| match (r < n, r % n == c) {
        (_, false) => 0.0,
        (true, true) => 1.0,
        (false, true) => -1.0,
    });
    let small = MpcProblem {
        terminal_set: Some((boxed, DVector::from_element(2 * n, SMALL))),
        ..base.clone()
    };
    let (lo, hi) = (&problem.spec.region.lo, &problem.spec.region.hi);
    let mut changed = 0;
    for theta in sample::random(lo, hi, POINTS, sample::SEED ^ 0x7e) {
        let solve = |m: &MpcProblem| {
            m.solve_full(&theta, 0.0)
                .unwrap_or_else(|e| panic!("reference at {theta:?}: {e}"))
        };
        let (a, b, c) = (solve(&base), solve(&implied), solve(&small));
        match (&a, &b) {
            (Some(a), Some(b)) => {
                let d = (a.inputs[0][0] - b.inputs[0][0]).abs();
                assert!(d <= SAME_TOL, "an implied terminal set moves u_0 by {d:e}");
            }
            (None, None) => {}
            _ => panic!("an implied terminal set changes feasibility at {theta:?}"),
        }
        if let Some(c) = &c {
            let x_n = c.states.last().expect("x_N");
            assert!(
                x_n.iter().all(|v| v.abs() <= SMALL + SAME_TOL),
                "x_N = {x_n:?} outside the terminal box"
            );
        }
        changed += usize::from(match (&a, &c) {
            (Some(a), Some(c)) => (a.inputs[0][0] - c.inputs[0][0]).abs() > SAME_TOL,
            (Some(_), None) => true,
            _ => false,
        });
    }
    assert!(changed > 0, "the small terminal box never acts");
}

// ---------------------------------------------------------------------------
// What soft constraints promise.

/// `spec` without `constraints.soft`: the hard problem.
fn hardened(spec: &Value, name: &str) -> Value {
    let mut hard = spec.clone();
    hard["name"] = json!(name);
    if let Some(c) = hard["constraints"].as_object_mut() {
        c.remove("soft");
    }
    hard
}

/// With only state (and mixed) rows soft and the input bounds hard, the
/// law answers on the whole box, also where the hard problem is infeasible
/// (unstable plants, whose hard problem is infeasible on part of the box),
/// and agrees with the soft reference there. (Rate bounds stay out: with
/// a previous input outside the input bounds they leave no u_0, soft rows
/// or not.)
#[test]
fn soft_law_answers_on_the_whole_box() {
    let cases = [
        (
            1,
            Features {
                soft_states: true,
                ..Features::default()
            },
        ),
        (
            3,
            Features {
                soft_states: true,
                r_delta: true,
                ..Features::default()
            },
        ),
        (
            5,
            Features {
                mixed: true,
                soft_states: true,
                soft_mixed: true,
                ..Features::default()
            },
        ),
        (
            7,
            Features {
                output: true,
                reference: true,
                r_delta_only: true,
                soft_states: true,
                ..Features::default()
            },
        ),
    ];
    let mut hard_infeasible = 0;
    for (seed, f) in cases {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x50f7);
        let spec = random_spec(&format!("whole_box_{seed}"), seed, f, compact(&mut rng));
        let (c, _) = check_spec(&spec, seed);
        assert_eq!(
            c.answered,
            c.points,
            "whole_box_{seed}: the soft law has no value at {} of {} points",
            c.points - c.answered,
            c.points
        );
        assert_eq!(
            c.feasible, c.points,
            "whole_box_{seed}: soft reference infeasible"
        );
        // Where the hard problem is infeasible (by the reference).
        let hard = load_spec(&hardened(&spec, &format!("whole_box_hard_{seed}")));
        let reference = Reference::of(&hard).unwrap_or_else(|e| panic!("{e}"));
        let (lo, hi) = (&hard.spec.region.lo, &hard.spec.region.hi);
        for theta in sample::random(lo, hi, POINTS, sample::SEED ^ seed) {
            let r = reference
                .solve(&theta, 0.0)
                .unwrap_or_else(|e| panic!("{e}"));
            hard_infeasible += usize::from(r.is_none());
        }
    }
    eprintln!("whole box: the hard problems are infeasible at {hard_infeasible} of the points");
    assert!(
        hard_infeasible as f64 >= MIN_ACTIVE_SHARE * (cases.len() * POINTS) as f64,
        "the hard problems are infeasible at only {hard_infeasible} points: vacuous"
    );
}

/// ρ₁ of the exact-penalty test: far above the multipliers of the softened
/// rows of these problems (weights, boxes and bounds O(1)); the test also
/// shows that ρ₁ = 0 is below the threshold, so that the value matters.
const EXACT_RHO1: f64 = 1e4;

/// With ρ₁ large, the soft law equals the hard problem's reference at
/// every point where the hard problem is feasible (the exact penalty,
/// `docs/spec-format.md`, "Soft constraints"), and the soft reference
/// everywhere (on the whole box when every state and mixed row is soft).
#[test]
fn exact_penalty_soft_law_equals_hard_law() {
    let cases = [
        (
            0,
            Features {
                soft_states: true,
                ..Features::default()
            },
        ),
        (
            1,
            Features {
                soft_states: true,
                ..Features::default()
            },
        ),
        (
            2,
            Features {
                mixed: true,
                soft_states: true,
                soft_mixed: true,
                ..Features::default()
            },
        ),
        (
            3,
            Features {
                mixed: true,
                soft_mixed: true,
                rates: true,
                ..Features::default()
            },
        ),
        (
            5,
            Features {
                output: true,
                reference: true,
                r_delta_only: true,
                soft_states: true,
                ..Features::default()
            },
        ),
    ];
    let (mut compared, mut softened, mut hard_active, mut differs) = (0, 0, 0, 0);
    for (seed, f) in cases {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xe7ac);
        let mut spec = random_spec(&format!("exact_{seed}"), seed, f, compact(&mut rng));
        spec["constraints"]["soft"]["linear"] = json!(EXACT_RHO1);
        let soft = load_spec(&spec);
        let partition = partition_of(&soft, &spec);
        let hard = load_spec(&hardened(&spec, &format!("exact_hard_{seed}")));
        let hard_ref = Reference::of(&hard).unwrap_or_else(|e| panic!("{e}"));
        let soft_ref = Reference::of(&soft).unwrap_or_else(|e| panic!("{e}"));
        let text = serde_json::to_string_pretty(&spec).unwrap_or_default();
        let (lo, hi) = (&soft.spec.region.lo, &soft.spec.region.hi);
        let points = sample::random(lo, hi, POINTS, sample::SEED ^ seed);
        // Where the hard problem is feasible: the soft law is the hard one.
        let c = compare(
            |t| law_at(&partition, t),
            &hard_ref,
            &points,
            &solve_all(&hard_ref, &points),
        );
        compared += c.feasible;
        // The softened rows act in the hard problem (else ρ₁ is not tested).
        hard_active += if f.soft_states { c.activity.states } else { 0 }
            + if f.soft_mixed { c.activity.mixed } else { 0 };
        assert!(
            c.worst.0 <= F64_LAW_TOL,
            "exact_{seed}: the soft law differs from the hard reference by {:e} at {:?}\n{text}",
            c.worst.0,
            c.worst.1
        );
        // Everywhere: the law is the soft reference's, and answers on the
        // whole box when every state and mixed row is soft.
        let cs = compare(
            |t| law_at(&partition, t),
            &soft_ref,
            &points,
            &solve_all(&soft_ref, &points),
        );
        softened += cs.activity.slack;
        if f.soft_states && (f.soft_mixed || !f.mixed) {
            assert_eq!(
                cs.answered, cs.points,
                "exact_{seed}: the soft law has holes\n{text}"
            );
        }
        assert!(
            cs.disagreements.is_empty() && cs.worst.0 <= F64_LAW_TOL,
            "exact_{seed}: against the soft reference {:e} at {:?}, {:?}\n{text}",
            cs.worst.0,
            cs.worst.1,
            cs.disagreements.first()
        );
        // Below the threshold (ρ₁ = 0) the penalty is not exact: the soft
        // law leaves the hard one wherever a softened row pushes back.
        let mut inexact = spec.clone();
        inexact["name"] = json!(format!("exact_rho0_{seed}"));
        inexact["constraints"]["soft"]["linear"] = json!(0.0);
        let loose = load_spec(&inexact);
        let loose_partition = partition_of(&loose, &inexact);
        let cl = compare(
            |t| law_at(&loose_partition, t),
            &hard_ref,
            &points,
            &solve_all(&hard_ref, &points),
        );
        differs += usize::from(cl.worst.0 > F64_LAW_TOL);
        eprintln!(
            "exact_{seed}: {} points, hard feasible at {}, slack positive at {}, \
             worst against the hard reference {:.2e} (with ρ₁ = 0: {:.2e})",
            c.points, c.feasible, cs.activity.slack, c.worst.0, cl.worst.0
        );
    }
    eprintln!(
        "exact penalty: {compared} hard-feasible points compared, softened rows active at \
         {hard_active} of them, slack positive at {softened} points"
    );
    assert!(
        compared > 0 && softened > 0 && hard_active as f64 >= MIN_ACTIVE_SHARE * compared as f64,
        "vacuous: {compared} compared, {hard_active} with softened rows active, {softened} softened"
    );
    assert!(
        differs * 2 >= cases.len(),
        "with ρ₁ = 0 the soft law equals the hard one in {} of {} problems: ρ₁ untested",
        cases.len() - differs,
        cases.len()
    );
}

// ---------------------------------------------------------------------------
// A tracking closed loop.

mod tracking_loop {
    //! The double integrator's position tracks a reference through the
    //! explicit law (its tree walk, as the emitted code runs it), with
    //! R = 0, R_Δ > 0 and rate bounds, under setpoint steps.

    use super::*;
    use conformance::closed_loop::Plant;

    /// |y − r| at the end of each setpoint: the loop is linear and
    /// asymptotically stable near the setpoint, so the offset is at
    /// round-off long before; R = 0 leaves no steady-state offset.
    const OFFSET_TOL: f64 = 1e-6;

    /// Rate, input and state bounds along the loop: the law is exact up to
    /// its KKT solve's round-off (~1e-12 here), and the model is the
    /// prediction model, so the predicted x_1 bound holds to the same.
    const BOUND_TOL: f64 = 1e-9;

    /// Steps per setpoint (each step of the online loop is a QP).
    const STEPS: usize = 150;

    /// The setpoints, held [`STEPS`] steps each, from x = 0 and u_{−1} = 0.
    const SETPOINTS: [f64; 3] = [0.8, -0.5, 0.3];

    /// Bounds of the spec below.
    const U_MAX: f64 = 1.0;
    const DU_MAX: f64 = 0.2;
    const V_MAX: f64 = 1.0;

    fn spec() -> Value {
        json!({
            "format": 1,
            "name": "di_tracking_loop",
            "model": { "discrete": { "a": [[1.0, 0.1], [0.0, 1.0]], "b": [[0.005], [0.1]] } },
            "horizon": 10,
            "control_horizon": 3,
            "output": { "c": [[1.0, 0.0]], "reference": true },
            "weights": { "q": [1.0], "r": [0.0], "r_delta": [0.1], "terminal": "q" },
            "constraints": {
                "u_min": [-U_MAX], "u_max": [U_MAX],
                "du_min": [-DU_MAX], "du_max": [DU_MAX],
                "x_min": [null, -V_MAX], "x_max": [null, V_MAX]
            },
            "region": { "x_min": [-2.0, -1.0], "x_max": [2.0, 1.0],
                        "u_prev_min": [-1.0], "u_prev_max": [1.0],
                        "r_min": [-1.0], "r_max": [1.0] },
            "codegen": { "float": "f64" }
        })
    }

    /// One loop: the inputs and outputs, each input from `control(θ)`.
    fn run(
        plant: &Plant,
        mut control: impl FnMut(&[f64]) -> Option<Vec<f64>>,
    ) -> (Vec<f64>, Vec<f64>, Vec<[f64; 2]>) {
        let (mut x, mut u_prev) = (vec![0.0, 0.0], 0.0);
        let (mut inputs, mut outputs, mut states) = (vec![], vec![], vec![]);
        for r in SETPOINTS {
            for _ in 0..STEPS {
                let theta = [x[0], x[1], u_prev, r];
                let u = control(&theta).unwrap_or_else(|| panic!("no input at θ = {theta:?}"))[0];
                x = plant.next(&x, &[u]);
                u_prev = u;
                inputs.push(u);
                outputs.push(x[0]);
                states.push([x[0], x[1]]);
            }
        }
        (inputs, outputs, states)
    }

    #[test]
    fn setpoint_steps_without_offset_within_the_rate_bounds() {
        let spec = spec();
        let problem = load_spec(&spec);
        let plant = Plant::of(&problem).expect("a model");
        let start = std::time::Instant::now();
        let law = pipeline::law_of(&problem, &options(), None).unwrap_or_else(|e| panic!("{e}"));
        eprintln!(
            "di_tracking_loop: {} regions, law built in {:.2} s",
            law.regions.len(),
            start.elapsed().as_secs_f64()
        );
        let reference = Reference::of(&problem).unwrap_or_else(|e| panic!("{e}"));
        let (u_exp, y_exp, x_exp) = run(&plant, |t| law.evaluate(t).u);
        let (u_onl, _, _) = run(&plant, |t| {
            reference.solve(t, 0.0).unwrap_or_else(|e| panic!("{e}"))
        });
        let mut u_prev = 0.0;
        let (mut worst_rate, mut worst_diff) = (0.0_f64, 0.0_f64);
        for (k, (&u, x)) in u_exp.iter().zip(&x_exp).enumerate() {
            let du = u - u_prev;
            worst_rate = worst_rate.max(du.abs());
            assert!(du.abs() <= DU_MAX + BOUND_TOL, "step {k}: Δu = {du}");
            assert!(u.abs() <= U_MAX + BOUND_TOL, "step {k}: u = {u}");
            assert!(
                x[1].abs() <= V_MAX + BOUND_TOL,
                "step {k}: velocity {}",
                x[1]
            );
            u_prev = u;
            // Step by step the online loop's input (the same law, so the
            // same trajectory up to round-off).
            let d = (u - u_onl[k]).abs() / (2.0 * U_MAX);
            worst_diff = worst_diff.max(d);
            assert!(
                d <= F64_LAW_TOL,
                "step {k}: explicit {u} vs online {} ({d:e} of the range)",
                u_onl[k]
            );
        }
        for (i, r) in SETPOINTS.iter().enumerate() {
            let y = y_exp[(i + 1) * STEPS - 1];
            assert!(
                (y - r).abs() < OFFSET_TOL,
                "setpoint {r}: y = {y} after {STEPS} steps"
            );
        }
        // Not vacuous: the rate bound acts (a 1.3-unit step asks for more).
        assert!(
            worst_rate >= DU_MAX - BOUND_TOL,
            "the rate bound never acts: max |Δu| = {worst_rate}"
        );
        eprintln!(
            "di_tracking_loop: max |Δu| = {worst_rate:.6}, explicit vs online {worst_diff:.2e}, \
             final offsets {:?}",
            SETPOINTS
                .iter()
                .enumerate()
                .map(|(i, r)| (y_exp[(i + 1) * STEPS - 1] - r).abs())
                .collect::<Vec<_>>()
        );
    }
}
