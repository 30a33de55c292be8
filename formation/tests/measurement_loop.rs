//! The closed loop under the camera model: no chatter with the Kalman
//! filter, the chatter it removes on raw measurements, and the paper's
//! experiment (Tables 7-9) beaten in the conditions of
//! `formation::paper::experiment_config`.

use formation::paper::{
    count_beaten_in, experiment_config, EXPERIMENT_SCENARIOS, EXPERIMENT_TABLES,
};
use formation::{
    simulate_with, EstimatorKind, LocalControllerKind, MeasurementModel, Metrics, Scenario,
    SimConfig,
};

/// Round-off of a mean over a few pursuers' shares.
const SUM_TOL: f64 = 1e-12;
/// The limit on the share of steps with the input saturated.
const SATURATED_LIMIT: f64 = 0.2;
/// The camera's heading σ, rad (the CLI's default with `--noise`).
const HEADING_SIGMA: f64 = formation::cli::DEFAULT_HEADING_NOISE;
/// Raw measurements leave the explicit MPC at an input bound on 78-83 % of
/// the steps (README); half is far below that and far above the filtered
/// 1-3 %.
const RAW_SATURATED_AT_LEAST: f64 = 0.5;
/// The filtered run's crossings of the ±2σ heading band are at most this
/// share of the raw run's (measured: 11-18 against 81-231, about a sixth to
/// a twelfth).
const CROSSINGS_RATIO: f64 = 0.3;

fn camera() -> MeasurementModel {
    MeasurementModel {
        position: 0.01,
        heading: HEADING_SIGMA,
        ..Default::default()
    }
}

fn metrics(config: &SimConfig) -> Metrics {
    Metrics::from_log(&simulate_with(config, LocalControllerKind::Mpc).unwrap())
}

#[test]
fn filtered_runs_do_not_chatter_in_any_scenario() {
    let kind = LocalControllerKind::Mpc;
    for scenario in Scenario::ALL {
        let clean = metrics(&SimConfig::tuned(kind, 3, scenario));
        let noisy_cfg = SimConfig {
            noise: camera(),
            ..SimConfig::tuned(kind, 3, scenario)
        };
        let filtered = metrics(&noisy_cfg);
        let raw = metrics(&SimConfig {
            estimator: EstimatorKind::Raw,
            ..noisy_cfg
        });
        assert!(
            filtered.saturated_share < SATURATED_LIMIT,
            "{scenario}: saturated on {:.1} % of the steps",
            100.0 * filtered.saturated_share
        );
        assert!(
            raw.saturated_share > RAW_SATURATED_AT_LEAST,
            "{scenario}: raw measurements saturate only {:.1} %",
            100.0 * raw.saturated_share
        );
        for ((f, r), c) in filtered
            .pursuers
            .iter()
            .zip(&raw.pursuers)
            .zip(&clean.pursuers)
        {
            // What the noise adds to the heading's wobble after the
            // start-up (independent contributions add in variance) stays
            // within the camera's heading σ.
            let added = (f.orientation_steady_rms.powi(2) - c.orientation_steady_rms.powi(2))
                .max(0.0)
                .sqrt();
            assert!(
                added < HEADING_SIGMA,
                "{scenario}, robot {}: noise adds {added:.4} rad RMS to the heading",
                f.robot
            );
            assert!(
                (f.heading_crossings as f64) < CROSSINGS_RATIO * r.heading_crossings as f64,
                "{scenario}, robot {}: {} heading crossings filtered, {} raw",
                f.robot,
                f.heading_crossings,
                r.heading_crossings
            );
        }
        // The per-pursuer shares average to the platoon's.
        let mean = filtered
            .pursuers
            .iter()
            .map(|p| p.saturated_share)
            .sum::<f64>()
            / filtered.pursuers.len() as f64;
        assert!((mean - filtered.saturated_share).abs() < SUM_TOL);
    }
}

#[test]
fn ten_filtered_robots_stay_under_the_saturation_limit() {
    let kind = LocalControllerKind::Mpc;
    let m = metrics(&SimConfig {
        noise: camera(),
        ..SimConfig::tuned(kind, 10, Scenario::FigureEight)
    });
    assert!(m.saturated_share < SATURATED_LIMIT, "{}", m.saturated_share);
}

#[test]
fn the_experiment_beats_all_72_figures_of_tables_7_to_9() {
    let (mut won, mut total) = (0, 0);
    for scenario in EXPERIMENT_SCENARIOS {
        let config = experiment_config(scenario, 1);
        assert!(config.noise.is_imperfect(config.dt));
        assert_eq!(config.estimator, EstimatorKind::Kalman);
        let m = metrics(&config);
        assert!(m.saturated_share < SATURATED_LIMIT, "{scenario}");
        let (w, t) = count_beaten_in(&EXPERIMENT_TABLES, &m).unwrap();
        won += w;
        total += t;
    }
    assert_eq!((won, total), (72, 72));
}

#[test]
fn with_wheel_slip_a_matched_process_noise_keeps_the_saturation_low() {
    // 1 % wheel slip per step: per step about 0.2 mm of position and
    // √2·1 %·3 cm / 15 cm ≈ 2.8 mrad of heading the filter cannot predict;
    // its process noise raised to match (0.3 mm, 3 mrad).
    const SLIP: f64 = 0.01;
    const MATCHED: formation::ProcessNoise = formation::ProcessNoise {
        position: 3e-4,
        heading: 3e-3,
    };
    // The paper's bound for its simulation's average errors, m.
    const MEAN_BOUND: f64 = 0.05;
    for scenario in EXPERIMENT_SCENARIOS {
        let m = metrics(&SimConfig {
            wheel_slip: SLIP,
            process_noise: MATCHED,
            ..experiment_config(scenario, 1)
        });
        assert!(
            m.saturated_share < SATURATED_LIMIT,
            "{scenario}: {}",
            m.saturated_share
        );
        for p in &m.pursuers {
            assert!(
                p.longitudinal.mean.abs() < MEAN_BOUND && p.transversal.mean.abs() < MEAN_BOUND
            );
        }
    }
}
