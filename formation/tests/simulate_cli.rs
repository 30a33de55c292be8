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
