//! The closed-loop certificate (`verify --closed-loop`) on every shipped
//! spec, against a brute-force closed-loop simulation from seeded points
//! with the online solver, and its command line: exit codes 0, 4 and 2.

use std::path::{Path, PathBuf};
use std::process::Command;

use mpcgen::certify::{self, CertifyOptions, ClosedLoopReport, Violated};
use mpcgen::pipeline::{self, Problem, SolveOptions};
use mpcgen::verify::{OnlineSolver, BOUNDARY_MARGIN};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn spec(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.json"))
}

/// Seeded states of the box simulated one step per spec.
const SIMULATED: usize = 2000;

/// A simulated successor counts as outside the box only beyond this (the
/// online input is accurate to ~1e-9; the certificate's own box tolerance
/// is far below it, so a point it calls inside cannot be outside here).
const SIM_BOX_TOL: f64 = 1e-7;

/// The closed loop x⁺ = M x + N u as the test computes it.
fn step(m: &DMatrix<f64>, n: &DMatrix<f64>, x: &[f64], u: &[f64]) -> Vec<f64> {
    let v = m * DVector::from_column_slice(x) + n * DVector::from_column_slice(u);
    v.iter().copied().collect()
}

/// The online solve's input at x (the DLQR gain for a DLQR spec), or None
/// outside K (infeasible, even relaxed by `relax`).
fn online_input(
    problem: &Problem,
    online: &mut Option<OnlineSolver<'_>>,
    x: &[f64],
    relax: f64,
) -> Option<Vec<f64>> {
    match online {
        Some(s) => s.solve_tightened(x, -relax).expect("online solve"),
        None => {
            let k = &problem.lqr().expect("DLQR").k;
            let u = -(k * DVector::from_column_slice(x));
            Some(u.iter().copied().collect())
        }
    }
}

fn in_box(problem: &Problem, x: &[f64], tol: f64) -> bool {
    let lo = &problem.spec.region.lo;
    let hi = &problem.spec.region.hi;
    x.iter()
        .zip(lo.iter().zip(hi))
        .all(|(v, (l, h))| *v >= l - tol && *v <= h + tol)
}

/// The MPC objective of `z` at `x0`, simulated here with the model, Q, R
/// and the terminal weight (independent of `Problem::mpc_cost`).
fn objective(problem: &Problem, x0: &[f64], z: &[f64]) -> f64 {
    let mpcgen::spec::Formulation::Mpc(m) = &problem.spec.formulation else {
        panic!("an MPC spec")
    };
    let model = problem.model().expect("a model");
    let p = pipeline::terminal_weight(m, model).expect("terminal weight");
    let nu = model.b.ncols();
    let mut x = DVector::from_column_slice(x0);
    let mut cost = 0.0;
    for k in 0..m.horizon {
        let u = DVector::from_column_slice(&z[k * nu..(k + 1) * nu]);
        cost += (x.transpose() * &m.q * &x)[0] + (u.transpose() * &m.r * &u)[0];
        x = &model.a * &x + &model.b * &u;
    }
    cost + (x.transpose() * p.as_ref() * &x)[0]
}

fn check(name: &str) -> ClosedLoopReport {
    let problem = pipeline::load_problem(&spec(name)).expect("spec loads");
    let partition = pipeline::solve(&problem, &SolveOptions::default(), None).expect("solves");
    let opts = CertifyOptions {
        samples: 200,
        seed: 3,
        deadline: None,
    };
    let start = std::time::Instant::now();
    let rep = certify::certify(&problem, &certify::regions_of_partition(&partition), &opts)
        .expect("certificate");
    eprintln!(
        "{name}: {:.2} s\n{}",
        start.elapsed().as_secs_f64(),
        certify::render_table(name, &rep)
    );
    let (m, n) = problem.closed_loop_map().expect("dynamics");
    let mut online = problem.mpqp().map(OnlineSolver::new);

    // Brute force: one closed-loop step from seeded states of K, with the
    // online input; the successor must be in K when the certificate says
    // invariant.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (lo, hi) = (&problem.spec.region.lo, &problem.spec.region.hi);
    let mut escapes = 0;
    let mut first_escape = None;
    for _ in 0..SIMULATED {
        let x: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        let Some(u) = online_input(&problem, &mut online, &x, 0.0) else {
            continue;
        };
        let next = step(&m, &n, &x, &u);
        let inside = in_box(&problem, &next, SIM_BOX_TOL)
            && online_input(&problem, &mut online, &next, BOUNDARY_MARGIN).is_some();
        if !inside {
            escapes += 1;
            first_escape.get_or_insert((x, next));
        }
    }
    let inv = &rep.invariance;
    if inv.invariant {
        assert_eq!(
            escapes, 0,
            "{name}: certified invariant, but the simulation leaves K from {first_escape:?}"
        );
        assert!(inv.counterexamples.is_empty());
    } else {
        // The counterexample is a state of K whose successor under the
        // MPC (the online input there) is outside K.
        for cx in &inv.counterexamples {
            assert!(in_box(&problem, &cx.state, 1e-9), "{name}: {cx:?}");
            let u = online_input(&problem, &mut online, &cx.state, BOUNDARY_MARGIN)
                .unwrap_or_else(|| panic!("{name}: counterexample state outside K: {cx:?}"));
            for (a, b) in u.iter().zip(&cx.input) {
                assert!((a - b).abs() < 1e-5, "{name}: law {b} vs online {a}");
            }
            let next = step(&m, &n, &cx.state, &cx.input);
            for (a, b) in next.iter().zip(&cx.image) {
                assert!((a - b).abs() < 1e-9 * a.abs().max(1.0), "{name}: {cx:?}");
            }
            match &cx.violated {
                Violated::RegionBox { .. } => {
                    assert!(!in_box(&problem, &next, SIM_BOX_TOL), "{name}: {cx:?}")
                }
                Violated::Constraint { .. } => {
                    // Infeasible online, even with the constraints relaxed
                    // by a margin below the violation found.
                    let relax = (0.1 * cx.violation).min(BOUNDARY_MARGIN);
                    assert!(
                        online_input(&problem, &mut online, &next, relax).is_none(),
                        "{name}: the online solve finds the counterexample's image feasible: {cx:?}"
                    );
                }
            }
        }
        assert!(inv.counterexample().is_some());
    }
    // The decrease counterexample, recomputed by simulating the model.
    if let (Some(d), Some(s)) = (&rep.decrease, online.as_mut()) {
        assert!(!d.provable);
        if let Some(cx) = &d.counterexample {
            // Exactly, or relaxed by the margin where the point is on the
            // boundary of K to round-off (as the certificate solves).
            let mut minimiser = |x: &[f64]| {
                let exact = s.solve_full(x).expect("online solve");
                exact
                    .or_else(|| {
                        s.solve_full_tightened(x, -BOUNDARY_MARGIN)
                            .expect("online solve")
                    })
                    .expect("feasible")
            };
            let z = minimiser(&cx.state);
            let z_next = minimiser(&cx.image);
            let v = objective(&problem, &cx.state, &z);
            let v_next = objective(&problem, &cx.image, &z_next);
            let mpcgen::spec::Formulation::Mpc(mpc) = &problem.spec.formulation else {
                unreachable!()
            };
            let (x, u) = (
                DVector::from_column_slice(&cx.state),
                DVector::from_column_slice(&cx.input),
            );
            let l = (x.transpose() * &mpc.q * &x)[0] + (u.transpose() * &mpc.r * &u)[0];
            let excess = (v_next - v + l) / v.max(1.0);
            assert!(
                (excess - cx.excess).abs() < 1e-6,
                "{name}: {excess} vs {cx:?}"
            );
            assert!(excess > d.tolerance, "{name}: {excess}");
        }
    }
    rep
}

#[test]
fn double_integrator_certificate_agrees_with_simulation() {
    let rep = check("double_integrator");
    // Its state bound is the box: no image passes the box, and the
    // counterexample is an MPC infeasibility (no terminal set).
    assert_eq!(rep.invariance.box_exits, 0);
}

#[test]
fn unicycle_paper_certificate_agrees_with_simulation() {
    check("unicycle_paper");
}

#[test]
fn unicycle_dlqr_certificate_agrees_with_simulation() {
    let rep = check("unicycle_dlqr");
    assert!(rep.decrease.is_none());
    assert_eq!(rep.invariance.lps, 0);
}

#[test]
fn coupled_masses_certificate_agrees_with_simulation() {
    check("coupled_masses");
}

#[test]
fn three_masses_certificate_agrees_with_simulation() {
    check("three_masses");
}

fn mpcgen(args: &[&str], spec: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(args)
        .arg(spec)
        .output()
        .unwrap()
}

fn write_spec(tag: &str, text: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mpcgen-cl-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(format!("{tag}.json"));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn cli_exit_4_when_not_invariant_with_a_counterexample() {
    let res = mpcgen(
        &[
            "verify",
            "-q",
            "--samples",
            "0",
            "--closed-loop",
            "--closed-loop-samples",
            "20",
        ],
        &spec("double_integrator"),
    );
    let out = String::from_utf8_lossy(&res.stdout);
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(4), "{out}{err}");
    assert!(out.contains("NOT invariant"), "{out}");
    assert!(out.contains("counterexample"), "{out}");
    assert!(err.contains("closed-loop certificate failed"), "{err}");

    let res = mpcgen(
        &[
            "verify",
            "-q",
            "--samples",
            "10",
            "--json",
            "--closed-loop",
            "--closed-loop-samples",
            "20",
        ],
        &spec("double_integrator"),
    );
    assert_eq!(res.status.code(), Some(4));
    let v: serde_json::Value = serde_json::from_slice(&res.stdout).expect("JSON");
    assert_eq!(v["verify"]["samples"], 10);
    let inv = &v["closed_loop"]["invariance"];
    assert_eq!(inv["invariant"], false);
    let cx = &inv["counterexamples"][0];
    assert_eq!(cx["violated"]["kind"], "constraint");
    assert_eq!(cx["state"].as_array().map(Vec::len), Some(2));
}

#[test]
fn cli_exit_0_when_invariant() {
    // x⁺ = 2x + u, |u| ≤ 1, |x_1| ≤ 1: K = [-1, 1] is invariant (by the
    // state bound itself; the library's unit test derives it by hand).
    let path = write_spec(
        "invariant",
        r#"{"format": 1, "name": "scalar_invariant",
            "model": {"discrete": {"a": [[2.0]], "b": [[1.0]]}}, "horizon": 1,
            "weights": {"q": [1.0], "r": [1.0], "terminal": "lqr"},
            "constraints": {"u_min": [-1.0], "u_max": [1.0], "x_min": [-1.0], "x_max": [1.0]},
            "region": {"x_min": [-2.0], "x_max": [2.0]}, "codegen": {"float": "f64"}}"#,
    );
    let res = mpcgen(
        &["verify", "-q", "--samples", "100", "--closed-loop"],
        &path,
    );
    let out = String::from_utf8_lossy(&res.stdout);
    assert_eq!(
        res.status.code(),
        Some(0),
        "{out}{}",
        String::from_utf8_lossy(&res.stderr)
    );
    assert!(out.contains("K is invariant"), "{out}");
    // Not provable, so the failed decrease at the fixed point x = ±1 is
    // reported, not judged.
    assert!(out.contains("not guaranteed (no terminal set)"), "{out}");
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

#[test]
fn cli_raw_mpqp_is_exit_2_no_dynamics() {
    let path = write_spec(
        "raw",
        r#"{"format": 1, "name": "raw",
            "mpqp": {"h": [[1.0]], "f": [[1.0]], "g": [[1.0], [-1.0]],
                     "w": [1.0, 1.0], "s": [[0.0], [0.0]]},
            "region": {"x_min": [-1.0], "x_max": [1.0]}}"#,
    );
    let res = mpcgen(&["verify", "-q", "--closed-loop"], &path);
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{err}");
    assert!(err.contains("no dynamics"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // Without --closed-loop the same spec verifies as before.
    let res = mpcgen(&["verify", "-q", "--samples", "50"], &path);
    assert_eq!(res.status.code(), Some(0));
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

#[test]
fn cli_closed_loop_samples_needs_closed_loop() {
    let res = mpcgen(
        &["verify", "-q", "--closed-loop-samples", "5"],
        &spec("double_integrator"),
    );
    assert_eq!(res.status.code(), Some(2));
}

#[test]
fn cli_inspect_reports_the_certificate_of_a_law_file() {
    let law =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/src/double_integrator.law.json");
    let spec_path = spec("double_integrator");
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .arg("inspect")
        .arg(&law)
        .arg("--closed-loop")
        .arg(&spec_path)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&res.stdout);
    // A report: exit 0 whatever it finds.
    assert_eq!(
        res.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    assert!(out.contains("regions               25"), "{out}");
    assert!(out.contains("NOT invariant"), "{out}");
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .arg("inspect")
        .arg(&law)
        .arg("--json")
        .arg("--closed-loop")
        .arg(&spec_path)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&res.stdout).expect("JSON");
    assert_eq!(v["law"]["regions"], 25);
    assert_eq!(v["closed_loop"]["invariance"]["invariant"], false);
    // A law of another spec is refused (exit 2), as for `verify --law`.
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .arg("inspect")
        .arg(&law)
        .arg("--closed-loop")
        .arg(spec("coupled_masses"))
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(2));
}

#[test]
fn cli_time_limit_ends_a_huge_decrease_sample_with_exit_3() {
    // 1e9 samples would take hours and, kept, gigabytes: the points are
    // drawn one at a time and the clock read at each.
    let start = std::time::Instant::now();
    let res = mpcgen(
        &[
            "verify",
            "-q",
            "--samples",
            "0",
            "--closed-loop",
            "--closed-loop-samples",
            "1000000000",
            "--time-limit",
            "1",
        ],
        &spec("double_integrator"),
    );
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(3), "{err}");
    assert!(err.contains("time limit"), "{err}");
    assert!(start.elapsed().as_secs_f64() < 30.0);
}

#[test]
fn cli_box_beyond_the_vertex_budget_is_exit_3() {
    // A 13-state DLQR law: its one region, the box, has 2^13 = 8192
    // corners, beyond the vertex enumeration's 4096.
    let n = 13;
    let rows = |d: f64| -> String {
        let r: Vec<String> = (0..n)
            .map(|i| {
                let row: Vec<&str> = (0..n).map(|j| if i == j { "D" } else { "0.0" }).collect();
                format!("[{}]", row.join(", ")).replace('D', &format!("{d:?}"))
            })
            .collect();
        format!("[{}]", r.join(", "))
    };
    let ones = |v: f64| format!("[{}]", vec![format!("{v:?}"); n].join(", "));
    let text = format!(
        r#"{{"format": 1, "name": "dlqr13", "controller": "dlqr",
            "model": {{"discrete": {{"a": {}, "b": {}}}}},
            "weights": {{"q": {}, "r": {}}},
            "region": {{"x_min": {}, "x_max": {}}}}}"#,
        rows(0.5),
        rows(1.0),
        ones(1.0),
        ones(1.0),
        ones(-1.0),
        ones(1.0)
    );
    let path = write_spec("dlqr13", &text);
    let res = mpcgen(&["verify", "-q", "--samples", "5", "--closed-loop"], &path);
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(3), "{err}");
    assert!(err.contains("more than 4096 vertices"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}
