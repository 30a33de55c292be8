//! The files a run writes: CSV log, metrics JSON (the form of
//! INTERFACES.md), SVG plots; and the metrics against a hand computation.

use std::fs;

use formation::{
    simulate, write_outputs, ErrorStats, LinearFeedback, Metrics, PlacementError, Scenario,
    SimConfig,
};

/// Round-off of sums over a few hundred terms.
const SUM_TOL: f64 = 1e-12;

fn small_run() -> formation::RunLog {
    let config = SimConfig {
        robots: 3,
        scenario: Scenario::Circle,
        steps: Some(50),
        placement: PlacementError {
            position: 0.05,
            heading: 0.05,
            gap: None,
        },
        ..SimConfig::default()
    };
    // A plain linear law (no generated code needed to test the outputs).
    simulate(&config, "linear", |_| LinearFeedback {
        gain: [[1.0, 0.0, 0.0], [0.0, 3.0, 2.0]],
        limit: [0.3, 1.0],
    })
    .unwrap()
}

#[test]
fn error_stats_match_a_hand_computation() {
    let s = ErrorStats::of([0.1, -0.3, 0.2].into_iter());
    assert!((s.mean - 0.0).abs() < SUM_TOL);
    assert!((s.max_abs - 0.3).abs() < SUM_TOL);
    assert!((s.mse - (0.01 + 0.09 + 0.04) / 3.0).abs() < SUM_TOL);
}

#[test]
fn metrics_recompute_from_the_log() {
    let log = small_run();
    let m = Metrics::from_log(&log);
    assert_eq!((m.robots, m.steps, m.pursuers.len()), (3, 50, 2));
    for p in &m.pursuers {
        let xs: Vec<f64> = log.robot(p.robot).map(|s| s.error.x).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let peak = xs.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        assert!((p.longitudinal.mean - mean).abs() < SUM_TOL);
        assert!((p.longitudinal.max_abs - peak).abs() < SUM_TOL);
    }
    let mut closest = f64::INFINITY;
    for k in 0..log.steps() {
        let row = log.step(k);
        for a in 0..row.len() {
            for b in a + 1..row.len() {
                closest = closest.min(row[a].pose.distance(&row[b].pose));
            }
        }
    }
    assert!((m.min_distance - closest).abs() < SUM_TOL);
}

#[test]
fn write_outputs_writes_csv_json_and_svgs() {
    let dir = std::env::temp_dir().join(format!("formation-outputs-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    let json_path = dir.join("extra-metrics.json");
    let log = small_run();
    fs::create_dir_all(&dir).unwrap();
    let written = write_outputs(&log, Some(&dir), Some(&json_path)).unwrap();

    let csv = fs::read_to_string(dir.join("log.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[..3], ["step", "t", "robot"]);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 50 * 3, "one line per robot per step");
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));

    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&json_path).unwrap()).unwrap();
    for key in [
        "controller",
        "scenario",
        "robots",
        "steps",
        "pursuers",
        "min_distance",
        "saturated_share",
        "messages",
    ] {
        assert!(json.get(key).is_some(), "metrics JSON lacks '{key}'");
    }
    assert_eq!(json["controller"], "linear");
    assert_eq!(json["scenario"], "circle");
    assert_eq!(json["robots"], 3);
    let p = &json["pursuers"][0];
    assert_eq!(p["robot"], 1);
    for q in ["longitudinal", "transversal", "orientation"] {
        for stat in ["mean", "max_abs", "mse"] {
            assert!(p[q][stat].is_number(), "pursuers[0].{q}.{stat}");
        }
    }
    for c in ["sent", "received", "dropped", "rejected", "stale"] {
        assert_eq!(json["messages"][c], 0);
    }
    assert_eq!(
        json["pursuers"][1]["transversal"]["max_abs"]
            .as_f64()
            .unwrap(),
        written.metrics.pursuers[1].transversal.max_abs
    );

    for svg in [
        "trajectories.svg",
        "longitudinal_error.svg",
        "transversal_error.svg",
        "orientation_error.svg",
    ] {
        let text = fs::read_to_string(dir.join(svg)).unwrap();
        assert!(text.starts_with("<svg") || text.contains("<svg"), "{svg}");
        assert!(text.contains("pursuer 1"), "{svg} has a legend");
    }
    // No temporary files left behind.
    assert!(fs::read_dir(&dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp")));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_robot_is_in_a_plot_or_named_as_left_out() {
    let config = SimConfig {
        robots: 10,
        steps: Some(20),
        ..SimConfig::default()
    };
    let log = simulate(&config, "linear", |_| LinearFeedback {
        gain: [[1.0, 0.0, 0.0], [0.0, 3.0, 2.0]],
        limit: [0.3, 1.0],
    })
    .unwrap();
    for (name, svg) in formation::plots::all_plots(&log).unwrap() {
        let first = usize::from(name != "trajectories.svg");
        let left: Vec<usize> = svg
            .split_once("not shown: ")
            .map(|(_, rest)| {
                rest.split(')')
                    .next()
                    .unwrap()
                    .split(", ")
                    .map(|j| j.parse().unwrap())
                    .collect()
            })
            .unwrap_or_default();
        for j in first..10 {
            // A legend entry is a text element of its own.
            let legend = if j == 0 {
                ">\nleader\n<".to_string()
            } else {
                format!(">\npursuer {j}\n<")
            };
            assert!(
                svg.contains(&legend) != left.contains(&j),
                "{name}: robot {j} is {} and {}",
                if svg.contains(&legend) {
                    "drawn"
                } else {
                    "not drawn"
                },
                if left.contains(&j) {
                    "named as left out"
                } else {
                    "not named"
                }
            );
        }
        assert!(left.len() <= 10 - first - formation::plots::MAX_CURVES + 1);
    }
}

#[test]
fn heading_crossings_count_swings_through_the_whole_band() {
    use formation::metrics::{band_crossings, zero_crossings};
    // By hand: +0.05 (above), −0.05 (below: 1), +0.05 (2), −0.06 (3); the
    // values inside ±0.04 keep the side last left.
    let swings = [0.0, 0.05, 0.01, -0.03, -0.05, 0.03, 0.05, -0.06];
    assert_eq!(band_crossings(swings.into_iter(), 0.04), 3);
    // A wobble inside the band crosses zero twice and the band never.
    let wobble = [0.01, -0.01, 0.01];
    assert_eq!(band_crossings(wobble.into_iter(), 0.04), 0);
    assert_eq!(zero_crossings(wobble.into_iter()), 2);
}
