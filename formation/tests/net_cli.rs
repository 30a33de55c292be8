//! `formation run` from the command line: outputs and bad input.

use std::process::Command;

/// Tolerance of the drop share of a short run: 1 206 datagrams, σ of a 20 %
/// share ≈ 1.2 %, so 6 % is five deviations.
const SHARE_TOL: f64 = 0.06;

fn formation() -> Command {
    Command::new(env!("CARGO_BIN_EXE_formation"))
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("formation-net-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn run_writes_the_simulate_outputs_and_message_counters() {
    let dir = scratch("out");
    let json = dir.join("m.json");
    let out = formation()
        .args([
            "run",
            "--transport",
            "udp",
            "--robots",
            "4",
            "--scenario",
            "circle",
        ])
        .args([
            "--steps",
            "200",
            "--loss",
            "0.2",
            "--duplicate",
            "0.05",
            "--reference-law",
        ])
        .arg("--out")
        .arg(&dir)
        .arg("--metrics-json")
        .arg(&json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("Longitudinal error (m)"), "{stdout}");
    assert!(stdout.contains("age of neighbour data used"), "{stdout}");
    for f in [
        "log.csv",
        "metrics.json",
        "trajectories.svg",
        "longitudinal_error.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(m["robots"], 4);
    assert_eq!(m["steps"], 200);
    assert_eq!(m["pursuers"].as_array().unwrap().len(), 3);
    let msg = &m["messages"];
    // 3 links both ways, a hello and 200 steps.
    assert_eq!(msg["sent"], 6 * 201);
    let get = |k: &str| msg[k].as_u64().unwrap();
    let dropped_share = get("dropped") as f64 / get("sent") as f64;
    assert!(
        (dropped_share - 0.2).abs() < SHARE_TOL,
        "dropped share {dropped_share}"
    );
    assert!(get("stale") > 0, "duplicates should arrive as stale");
    assert_eq!(get("rejected"), 0);
    assert!(
        msg["max_age"].as_f64().unwrap() >= 0.2,
        "a lost message makes data older"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_network_options_exit_2_naming_the_option() {
    for (args, needle) in [
        (vec!["--loss", "1.5"], "--loss"),
        (vec!["--burst", "0.1"], "--burst"),
        (vec!["--reorder=-0.1"], "--reorder"),
        (vec!["--silence", "1:5"], "--silence"),
        (vec!["--transport", "tcp"], "tcp"),
        (vec!["--delay-ms", "1e9"], "--delay-ms"),
        (vec!["--flood", "2"], "--flood"),
        (vec!["--flood", "9:10"], "flood: no robot 9"),
    ] {
        let out = formation()
            .args(["run", "--robots", "3", "--steps", "5", "--reference-law"])
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
