//! Each robot its own process: `formation launch` starts five `formation
//! agent` processes over UDP on 127.0.0.1, in wall-clock time (sped up).

use std::fs;
use std::process::Command;

/// The paper's bounds for its simulation (section 6): average error under
/// 5 cm, largest under 40 cm, longitudinal and transversal.
const MEAN_BOUND: f64 = 0.05;
const MAX_BOUND: f64 = 0.40;
/// Closest approach that still counts as no collision, m (two robots of
/// half axle 7.5 cm touch at about 0.2 m).
const COLLISION_DISTANCE: f64 = 0.2;
/// Wall-clock speed-up of the test runs: 20 ms per 0.1 s step, far above
/// the microseconds a step takes, so a busy machine still keeps the pace.
const SPEEDUP: &str = "5";
/// "Stopped": a follower of a dead robot below this speed, m/s.
const STOPPED: f64 = 0.02;
/// "Back in place" after the rejoin: spacing and lateral error under 2 cm.
const REJOINED: f64 = 0.02;

fn work_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("formation-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn launch(dir: &std::path::Path, extra: &[&str]) -> (serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_formation"))
        .args(["launch", "--robots", "5", "--speedup", SPEEDUP])
        .args(extra)
        .arg("--work-dir")
        .arg(dir.join("work"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = fs::read_to_string(dir.join("out").join("metrics.json")).unwrap();
    (serde_json::from_str(&m).unwrap(), stdout)
}

fn assert_within_paper_bounds(m: &serde_json::Value) {
    assert!(m["min_distance"].as_f64().unwrap() > COLLISION_DISTANCE);
    for p in m["pursuers"].as_array().unwrap() {
        for q in ["longitudinal", "transversal"] {
            let mean = p[q]["mean"].as_f64().unwrap();
            let max = p[q]["max_abs"].as_f64().unwrap();
            assert!(
                mean.abs() < MEAN_BOUND,
                "robot {}: {q} mean {mean}",
                p["robot"]
            );
            assert!(max < MAX_BOUND, "robot {}: {q} max {max}", p["robot"]);
        }
    }
}

#[test]
fn five_agent_processes_with_camera_noise_hold_the_paper_bounds() {
    let dir = work_dir("launch5");
    let (m, _) = launch(
        &dir,
        &[
            "--scenario",
            "sinusoid",
            "--steps",
            "400",
            "--noise",
            "0.01",
        ],
    );
    assert_eq!(m["robots"].as_u64(), Some(5));
    assert_eq!(m["steps"].as_u64(), Some(400));
    assert_within_paper_bounds(&m);
    // Every agent sent one message per neighbour per step (and a hello):
    // 8 links × 401.
    assert_eq!(m["messages"]["sent"].as_u64(), Some(8 * 401));
    let msg = &m["messages"];
    let total = ["received", "stale", "rejected", "in_flight"]
        .iter()
        .map(|k| msg[*k].as_u64().unwrap())
        .sum::<u64>();
    assert_eq!(total, msg["sent"].as_u64().unwrap());
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_agent_stops_its_follower_and_rejoins_when_restarted() {
    let dir = work_dir("kill");
    // Robot 2's process dies at step 60 and is started again at 100,
    // leaving 300 steps (twice what the rejoin takes) to get back in place.
    let (m, stdout) = launch(
        &dir,
        &[
            "--scenario",
            "straight",
            "--steps",
            "400",
            "--kill",
            "2@60+40",
        ],
    );
    assert!(
        stdout.contains("agent 2: killed at step 60, restarted at step 100"),
        "{stdout}"
    );
    assert!(m["min_distance"].as_f64().unwrap() > COLLISION_DISTANCE);
    let log = fs::read_to_string(dir.join("out").join("log.csv")).unwrap();
    let rows: Vec<Vec<&str>> = log
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // Columns: step, t, robot, x, y, theta, v, ..., y_e (11), ..., spacing_error (13).
    let at = |k: usize, j: usize| &rows[k * 5 + j];
    let num = |r: &Vec<&str>, c: usize| r[c].parse::<f64>().unwrap();
    // The dead robot stands, and so does its follower once it has coasted
    // for the hold age (15 steps) and braked (6 steps).
    assert_eq!(num(at(90, 2), 6), 0.0);
    let follower = num(at(99, 3), 6);
    assert!(follower.abs() < STOPPED, "follower at {follower}");
    // At the end every pursuer is back in place.
    for j in 1..5 {
        let r = at(399, j);
        assert!(
            num(r, 13).abs() < REJOINED && num(r, 11).abs() < REJOINED,
            "robot {j} at the end: spacing {} lateral {}",
            num(r, 13),
            num(r, 11)
        );
    }
    fs::remove_dir_all(&dir).unwrap();
}
