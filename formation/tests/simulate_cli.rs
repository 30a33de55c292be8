//! `formation simulate` and `formation paper` as a user runs them.

use std::fs;
use std::process::Command;

fn formation() -> Command {
    Command::new(env!("CARGO_BIN_EXE_formation"))
}

#[test]
fn simulate_prints_tables_and_writes_every_output() {
    let dir = std::env::temp_dir().join(format!("formation-cli-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    let json = dir.join("m.json");
    fs::create_dir_all(&dir).unwrap();
    let out = formation()
        .args([
            "simulate",
            "--controller",
            "empc",
            "--robots",
            "3",
            "--scenario",
            "circle",
        ])
        .args(["--steps", "100", "--noise", "0.005", "--out"])
        .arg(&dir)
        .arg("--metrics-json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "Longitudinal error",
        "Transversal error",
        "Orientation error",
        "Average error",
        "min distance",
    ] {
        assert!(text.contains(needle), "tables lack '{needle}':\n{text}");
    }
    let m: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        (
            m["controller"].as_str(),
            m["robots"].as_u64(),
            m["steps"].as_u64()
        ),
        (Some("empc"), Some(3), Some(100))
    );
    for f in [
        "log.csv",
        "metrics.json",
        "trajectories.svg",
        "orientation_error.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_exits_2_and_names_the_flag() {
    for (args, needle) in [
        (vec!["simulate", "--scenario", "spiral"], "spiral"),
        (vec!["simulate", "--controller", "pid"], "pid"),
        (vec!["simulate", "--robots", "1"], "robots"),
        (vec!["simulate", "--noise=-1"], "noise"),
        (vec!["simulate", "--k1", "2"], "k1"),
        (vec!["simulate", "--dt", "0"], "dt"),
        (vec!["simulate", "--camera-rate", "0"], "camera-rate"),
        (vec!["simulate", "--camera-latency=-0.1"], "latency"),
        (vec!["simulate", "--outliers", "1.5"], "outlier"),
        (vec!["paper", "--raw-measurements"], "experiment"),
        (vec!["launch", "--robots", "3", "--kill", "9@1"], "kill"),
        (vec!["launch", "--kill", "2"], "kill"),
        (vec!["launch", "--speedup", "0"], "speedup"),
    ] {
        let out = formation().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(needle),
            "{args:?}: '{err}' does not name {needle}"
        );
    }
}

#[test]
fn paper_compares_with_tables_1_to_6() {
    let out = formation()
        .args(["paper", "--scenario", "straight"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for t in 1..=6 {
        assert!(text.contains(&format!("Table {t}")), "Table {t} missing");
    }
}

/// The metrics JSON of `formation simulate ARGS` (a short run).
fn metrics_of(args: &[&str]) -> serde_json::Value {
    let json = std::env::temp_dir().join(format!(
        "formation-cli-m-{}-{}.json",
        std::process::id(),
        args.join("_").replace(['-', '.', '/'], "")
    ));
    let out = formation()
        .args(["simulate", "--steps", "200"])
        .args(args)
        .arg("--metrics-json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    fs::remove_file(&json).unwrap();
    m
}

#[test]
fn scenario_names_in_kebab_case_and_snake_case_are_the_same_scenario() {
    for (kebab, snake) in [
        ("figure-eight", "figure_eight"),
        ("stop-and-go", "stop_and_go"),
    ] {
        let a = metrics_of(&["--scenario", kebab]);
        let b = metrics_of(&["--scenario", snake]);
        assert_eq!(a["scenario"].as_str(), Some(kebab));
        assert_eq!(a, b, "{kebab} and {snake} differ");
    }
}

#[test]
fn noise_alone_is_the_filtered_run_with_0_02_rad_heading_noise() {
    let alone = metrics_of(&["--noise", "0.01"]);
    let explicit = metrics_of(&["--noise", "0.01", "--heading-noise", "0.02"]);
    let raw = metrics_of(&["--noise", "0.01", "--raw-measurements"]);
    let other_heading = metrics_of(&["--noise", "0.01", "--heading-noise", "0.01"]);
    assert_eq!(alone, explicit);
    assert_ne!(alone, raw);
    assert_ne!(alone, other_heading);
    // The filter's estimate is closer to the truth than the raw measurement.
    for (f, r) in alone["pursuers"]
        .as_array()
        .unwrap()
        .iter()
        .zip(raw["pursuers"].as_array().unwrap())
    {
        let pos = |v: &serde_json::Value| v["estimate_position_rms"].as_f64().unwrap();
        assert!(pos(f) < pos(r), "{} vs {}", pos(f), pos(r));
    }
    let help = formation().args(["simulate", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("0.02 when --noise"),
        "--help does not state the heading-noise default:\n{help}"
    );
}

#[test]
fn paper_experiment_compares_with_tables_7_to_9() {
    let out = formation()
        .args(["paper", "--experiment", "--scenario", "circle"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for t in 7..=9 {
        assert!(text.contains(&format!("Table {t}")), "Table {t} missing");
    }
    assert!(text.contains("18 of 18 figures beat Tables 7-9"), "{text}");
}
