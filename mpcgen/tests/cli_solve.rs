//! The solving commands end to end: limits stop with exit 3 and write
//! nothing; `eval` prints the INTERFACES.md format and agrees with an
//! online QP solve; `verify` passes on a shipped spec.

use std::path::{Path, PathBuf};
use std::process::Command;

use mpcgen::pipeline;
use mpcgen::verify::OnlineSolver;

fn spec(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.json"))
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mpcgen-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn region_limit_stops_with_exit_3_and_writes_nothing() {
    let out = tmp_dir("limit");
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["build", "--quiet", "--max-regions", "10", "--out-dir"])
        .arg(&out)
        .arg(spec("unicycle_paper"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(3), "{err}");
    assert!(err.contains("region limit reached"), "{err}");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_flag_value_is_exit_2() {
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["solve", "--time-limit=0"])
        .arg(spec("double_integrator"))
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&res.stderr).contains("--time-limit"));
}

#[test]
fn threads_above_the_maximum_are_exit_2() {
    // 100000 threads were spawned until the kernel killed the process.
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["solve", "--quiet", "--threads", "257"])
        .arg(spec("double_integrator"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{err}");
    assert!(err.contains("--threads: 257 is more than the 256"), "{err}");
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["solve", "--quiet", "--threads", "256"])
        .arg(spec("double_integrator"))
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(0));
}

#[test]
fn eval_prints_interface_format_and_matches_online_solve() {
    let dir = tmp_dir("eval");
    let pts = dir.join("points.json");
    // Inside and feasible, infeasible (x2 = 4.9 overshoots), outside the box.
    let points: Vec<Vec<f64>> = vec![
        vec![0.5, -0.3],
        vec![-1.2, 0.8],
        vec![4.9, 4.9],
        vec![6.0, 0.0],
    ];
    std::fs::write(&pts, serde_json::to_string(&points).unwrap()).unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["eval", "--quiet"])
        .arg(spec("double_integrator"))
        .arg("--points")
        .arg(&pts)
        .output()
        .unwrap();
    assert_eq!(
        res.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let out: Vec<serde_json::Value> = serde_json::from_slice(&res.stdout).unwrap();
    assert_eq!(out.len(), points.len());
    let problem = pipeline::load_problem(&spec("double_integrator")).unwrap();
    let mut online = OnlineSolver::new(problem.mpqp().expect("an MPC spec"));
    for (p, o) in points.iter().zip(&out) {
        let inside = p.iter().all(|v| v.abs() <= 5.0);
        let reference = if inside {
            online.solve(p).unwrap()
        } else {
            None
        };
        assert_eq!(
            o["feasible"].as_bool().unwrap(),
            reference.is_some(),
            "{p:?}: {o}"
        );
        match reference {
            Some(u) => {
                let got = o["u"][0].as_f64().unwrap();
                assert!((got - u[0]).abs() < 1e-6, "{p:?}: {got} vs {}", u[0]);
                assert!(o["region"].is_u64());
            }
            None => {
                assert!(o["u"].is_null() && o["region"].is_null());
            }
        }
        // Why there is no value; an f64 law has no separate f32 answer.
        let reason = match (inside, o["feasible"].as_bool().unwrap()) {
            (_, true) => serde_json::Value::Null,
            (true, false) => "infeasible".into(),
            (false, false) => "outside_box".into(),
        };
        assert_eq!(o["reason"], reason, "{p:?}: {o}");
        assert!(o.get("f32").is_none(), "{o}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_of_an_f32_law_also_prints_the_f32_module_answer() {
    let dir = tmp_dir("eval32");
    let pts = dir.join("points.json");
    let law_file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/src/unicycle_paper.law.json");
    let law = mpcgen::inspect::read_law(&law_file).unwrap();
    // Inside, outside the box, and one coordinate just outside the box in
    // f64 that rounds onto its edge in f32.
    let edge = law.x_max[0] + 1e-12;
    let points = vec![
        vec![0.1, -0.2, 0.3],
        vec![2.0, 0.0, 0.0],
        vec![edge, 0.0, 0.0],
    ];
    std::fs::write(&pts, serde_json::to_string(&points).unwrap()).unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["eval", "--quiet"])
        .arg(spec("unicycle_paper"))
        .arg("--points")
        .arg(&pts)
        .arg("--law")
        .arg(&law_file)
        .output()
        .unwrap();
    assert_eq!(
        res.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let out: Vec<serde_json::Value> = serde_json::from_slice(&res.stdout).unwrap();
    for (p, o) in points.iter().zip(&out) {
        let e = law.evaluate_emitted(p);
        let f = &o["f32"];
        assert_eq!(f["feasible"].as_bool(), Some(e.feasible), "{p:?}: {o}");
        assert_eq!(f["region"].as_u64().map(|r| r as usize), e.region, "{o}");
        let u: Option<Vec<f64>> = serde_json::from_value(f["u"].clone()).unwrap();
        assert_eq!(u, e.u, "{o}");
    }
    assert_eq!(out[1]["reason"], "outside_box");
    assert_eq!(out[1]["f32"]["reason"], "outside_box");
    // The f64 reference refuses the point beyond the edge; the f32 module
    // sees it on the edge.
    assert_eq!(out[2]["reason"], "outside_box");
    assert_eq!(out[2]["f32"]["feasible"], true, "{}", out[2]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn build_writes_the_committed_bytes_and_prints_the_timings() {
    // The README's claim: a build reproduces the committed files byte for
    // byte (the law's wall-clock time and LP count are printed, not written).
    let out = tmp_dir("repro");
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["build", "--quiet", "--out-dir"])
        .arg(&out)
        .arg(spec("double_integrator"))
        .arg(spec("unicycle_dlqr"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert_eq!(
        res.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    assert!(
        stdout.starts_with("double_integrator: ") && stdout.contains(" s ("),
        "{stdout}"
    );
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/src");
    for name in ["double_integrator", "unicycle_dlqr"] {
        for ext in ["rs", "law.json"] {
            let file = format!("{name}.{ext}");
            assert!(
                std::fs::read(out.join(&file)).unwrap()
                    == std::fs::read(committed.join(&file)).unwrap(),
                "{file} differs from the committed one"
            );
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn verify_command_passes_on_coupled_masses() {
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["verify", "--quiet", "--samples", "2000", "--json"])
        .arg(spec("coupled_masses"))
        .output()
        .unwrap();
    assert_eq!(
        res.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&res.stdout)
    );
    let rep: serde_json::Value = serde_json::from_slice(&res.stdout).unwrap();
    assert_eq!(rep["samples"], 2000);
    assert!(rep["partition"]["max_error"].as_f64().unwrap() <= 1e-6);
}

/// Writes the spec `text` to `path` and runs `mpcgen build --time-limit 1`
/// on it into `dir`: its output and wall-clock seconds.
fn build_within_one_second(
    dir: &std::path::Path,
    path: &std::path::Path,
    text: &str,
) -> (std::process::Output, f64) {
    std::fs::write(path, text).unwrap();
    let start = std::time::Instant::now();
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["build", "--quiet", "--time-limit", "1", "--out-dir"])
        .arg(dir)
        .arg(path)
        .output()
        .unwrap();
    (res, start.elapsed().as_secs_f64())
}

/// A condensed problem too large to factor within the time limit (50
/// inputs over a horizon of 40: 2000 variables, some 4 s of factoring
/// against a limit of 1 s) is refused at once with exit 3 and the
/// estimate, instead of running past the limit.
#[test]
fn a_problem_too_large_for_the_time_limit_is_refused_at_once() {
    let dir = tmp_dir("too-large");
    let b = |v: f64| format!("[{}]", vec![v.to_string(); 50].join(","));
    let text = format!(
        r#"{{"format":1,"name":"too_large","model":{{"discrete":{{"a":[[1,0.1],[0,1]],"b":[{},{}]}}}},
        "horizon":40,"weights":{{"q":[1,1],"r":{},"terminal":"q"}},
        "region":{{"x_min":[-1,-1],"x_max":[1,1]}},"codegen":{{"float":"f64"}}}}"#,
        b(0.005),
        b(0.1),
        b(1.0)
    );
    let path = dir.join("too_large.json");
    let (res, seconds) = build_within_one_second(&dir, &path, &text);
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(3), "{err}");
    assert!(err.contains("2000 decision variables"), "{err}");
    assert!(seconds < 30.0, "took {seconds} s");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The LQR admissible set of a loop with a double pole at 0.9995 needs more
/// than the 1000-step cap of Gilbert and Tan's iteration (tens of seconds
/// of LPs): under `--time-limit 1` it stops with exit 3 within the limit,
/// held to it like the solve, and writes nothing.
#[test]
fn the_terminal_set_is_held_to_the_time_limit() {
    let dir = tmp_dir("slow-terminal");
    let text = r#"{"format":1,"name":"slow_terminal",
        "model":{"discrete":{"a":[[0.9995,1],[0,0.9995]],"b":[[0],[0.0001]]}},
        "horizon":3,"weights":{"q":[1,1],"r":[1e6],"terminal":"lqr"},
        "constraints":{"u_min":[-1],"u_max":[1],"x_min":[-10,-10],"x_max":[10,10]},
        "terminal_set":"lqr_admissible",
        "region":{"x_min":[-1,-1],"x_max":[1,1]},"codegen":{"float":"f64"}}"#;
    let path = dir.join("slow_terminal.json");
    let (res, seconds) = build_within_one_second(&dir, &path, text);
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(3), "{err}");
    assert!(err.contains("time limit reached"), "{err}");
    // Generous: one step of the iteration past the deadline on a loaded machine.
    assert!(seconds < 30.0, "took {seconds} s");
    let written: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path() != path)
        .collect();
    assert!(written.is_empty(), "{written:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `codegen.tree` picks the tree construction and `codegen.table_bytes`
/// the tables' budget, on an unstable three-state plant and on the
/// double integrator: each construction's law agrees with the online QP,
/// both agree with each other everywhere sampled, the budget is kept in
/// the law and bounds its emitted tables.
#[test]
fn codegen_tree_and_table_bytes_take_effect() {
    let dir = tmp_dir("codegen");
    let unstable = r#"{"format": 1, "name": "unstable3",
        "model": {"discrete": {"a": [[1.2, 0.3, 0.0], [0.0, 0.9, 0.4], [0.1, 0.0, 1.1]],
                               "b": [[0.0], [0.5], [1.0]]}},
        "horizon": 4, "weights": {"q": [1.0, 2.0, 1.0], "r": [0.5], "terminal": "lqr"},
        "constraints": {"u_min": [-1.0], "u_max": [1.0],
                        "x_min": [-2.0, -2.0, -2.0], "x_max": [2.0, 2.0, 2.0]},
        "region": {"x_min": [-2.0, -2.0, -2.0], "x_max": [2.0, 2.0, 2.0]},
        "codegen": CODEGEN}"#
        .to_string();
    let integrator = std::fs::read_to_string(spec("double_integrator")).unwrap();
    let integrator = integrator.replace(r#"{ "float": "f64" }"#, "CODEGEN");
    assert!(integrator.contains("CODEGEN"));
    for (name, text) in [("unstable3", unstable), ("double_integrator", integrator)] {
        let law_with = |codegen: &str| {
            let path = dir.join(format!("{name}.json"));
            std::fs::write(&path, text.replace("CODEGEN", codegen)).unwrap();
            pipeline::build_law(&path, &pipeline::SolveOptions::default()).expect("builds")
        };
        let vertex = law_with(r#"{"tree": "vertex"}"#);
        let classified = law_with(r#"{"tree": "classified", "table_bytes": 0}"#);
        assert!(!vertex.tree.stats.classified, "{name}");
        assert!(classified.tree.stats.classified, "{name}");
        // `inspect` names the construction and the budget.
        let (rv, rc) = (
            mpcgen::inspect::report(&vertex),
            mpcgen::inspect::report(&classified),
        );
        assert_eq!(
            (rv.tree.construction, rc.tree.construction),
            ("vertex", "classified")
        );
        assert_eq!(
            (rv.table_bytes.spec_budget, rc.table_bytes.spec_budget),
            (None, Some(0))
        );
        assert!(mpcgen::inspect::render_table(&rc).contains("search tree           classified,"));
        assert_eq!(vertex.table_budget, None);
        assert_eq!(classified.table_budget, Some(0));
        assert!(classified.grid().is_none(), "{name}: no bytes for a grid");
        let wide = vertex.table_stats().region_table_bytes * 4;
        let budgeted = law_with(&format!(r#"{{"table_bytes": {wide}}}"#));
        assert_eq!(budgeted.table_budget, Some(wide));
        assert!(budgeted.table_stats().table_bytes <= wide, "{name}");

        let problem = pipeline::load_problem(&dir.join(format!("{name}.json"))).unwrap();
        let mut online = OnlineSolver::new(problem.mpqp().expect("an MPC spec"));
        let n = vertex.n_x;
        let mut seed = 0x9e37_79b9_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut feasible = 0;
        for _ in 0..300 {
            let x: Vec<f64> = (0..n)
                .map(|j| vertex.x_min[j] + (vertex.x_max[j] - vertex.x_min[j]) * next())
                .collect();
            let (a, b) = (vertex.evaluate(&x), classified.evaluate(&x));
            assert_eq!(a.feasible, b.feasible, "{name} at {x:?}");
            let reference = online.solve(&x).unwrap();
            assert_eq!(a.feasible, reference.is_some(), "{name} at {x:?}");
            if let Some(u) = reference {
                feasible += 1;
                let (ua, ub) = (a.u.unwrap(), b.u.unwrap());
                for k in 0..u.len() {
                    assert!((ua[k] - u[k]).abs() < 1e-6, "{name} at {x:?}: {ua:?} {u:?}");
                    assert!((ub[k] - u[k]).abs() < 1e-6, "{name} at {x:?}: {ub:?} {u:?}");
                }
            }
        }
        assert!(feasible > 100, "{name}: {feasible} feasible states");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
