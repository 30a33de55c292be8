//! Closed loop with the real generated controllers (explicit MPC and DLQR
//! through the runtime), every scenario, 3 and 10 robots: no collision, and
//! the paper's claim for its own simulation (average longitudinal and
//! transversal errors under 5 cm, maximum under 40 cm).

mod common;

use formation::{simulate_with, LocalControllerKind, Metrics, Scenario, SimConfig};

/// The paper's bound on the average longitudinal and transversal errors, m.
const AVERAGE_BOUND: f64 = 0.05;
/// The paper's bound on the maximum longitudinal and transversal errors, m.
const MAXIMUM_BOUND: f64 = 0.40;
/// Two robots collide when their centres come closer than two footprint
/// radii of 0.1 m (half axle 7.5 cm plus the wheel and body).
const COLLISION_DISTANCE: f64 = 0.2;
/// The law's input is f32 (relative rounding 6e-8); 1e-6 on |u| ≤ 1 covers it.
const F32_INPUT_TOL: f64 = 1e-6;

fn check(kind: LocalControllerKind, robots: usize, scenario: Scenario) -> Metrics {
    let config = SimConfig::tuned(kind, robots, scenario);
    let log = simulate_with(&config, kind).expect("simulation runs");
    let m = Metrics::from_log(&log);
    let tag = format!("{kind} / {scenario} / {robots} robots");
    // Inside the region box the generated law itself gives every input.
    assert_eq!(m.fallback_share, 0.0, "{tag}: the runtime's fallback acted");
    assert!(
        m.min_distance > COLLISION_DISTANCE,
        "{tag}: robots came within {:.3} m",
        m.min_distance
    );
    for p in &m.pursuers {
        for (name, s) in [
            ("longitudinal", p.longitudinal),
            ("transversal", p.transversal),
            ("spacing", p.spacing),
        ] {
            assert!(
                s.mean.abs() < AVERAGE_BOUND,
                "{tag}: pursuer {} {name} average {:.4} m",
                p.robot,
                s.mean
            );
            assert!(
                s.max_abs < MAXIMUM_BOUND,
                "{tag}: pursuer {} {name} maximum {:.4} m",
                p.robot,
                s.max_abs
            );
        }
    }
    m
}

#[test]
fn explicit_mpc_every_scenario_3_and_10_robots() {
    for scenario in Scenario::ALL {
        for robots in [3, 10] {
            check(LocalControllerKind::Mpc, robots, scenario);
        }
    }
}

#[test]
fn dlqr_every_scenario_3_and_10_robots() {
    for scenario in Scenario::ALL {
        for robots in [3, 10] {
            check(LocalControllerKind::Dlqr, robots, scenario);
        }
    }
}

#[test]
fn the_explicit_mpc_uses_its_input_limits() {
    // The explicit MPC works at its input bounds (|u_v| ≤ 0.3, |u_ω| ≤ 1, eq.
    // 30-31 with the spec's constraints) during the initial transient,
    // never beyond them.
    let config = SimConfig::tuned(LocalControllerKind::Mpc, 10, Scenario::Sinusoid);
    let log = simulate_with(&config, LocalControllerKind::Mpc).unwrap();
    let mut at_bound = 0;
    for j in 1..10 {
        for s in log.robot(j) {
            assert!(
                s.u[0].abs() <= 0.3 + F32_INPUT_TOL && s.u[1].abs() <= 1.0 + F32_INPUT_TOL,
                "{:?}",
                s.u
            );
            at_bound += usize::from(s.u[1].abs() > 1.0 - F32_INPUT_TOL);
        }
    }
    assert!(at_bound > 0, "the initial errors drive u_ω to its bound");
}

#[test]
fn outside_the_region_box_the_dlqr_fallback_brings_the_mpc_back() {
    // Robots start 2.5 m apart for d = 1 m: x_e = 1.5 m, outside the explicit
    // MPC's box (|x_e| ≤ 1), so the runtime's saturated DLQR fallback acts
    // until the gap closes, then the law takes over.
    let kind = LocalControllerKind::Mpc;
    let mut config = SimConfig::tuned(kind, 3, Scenario::Straight);
    config.placement.gap = Some(2.5);
    let log = simulate_with(&config, kind).unwrap();
    let m = Metrics::from_log(&log);
    assert!(m.fallback_share > 0.0, "the fallback never acted");
    assert!(m.min_distance > COLLISION_DISTANCE);
    for j in 1..3 {
        let first_law = log
            .robot(j)
            .position(|s| s.source == formation::CommandSource::Law)
            .expect("the law takes over");
        assert!(log
            .robot(j)
            .take(first_law)
            .all(|s| s.error.x > 1.0 - F32_INPUT_TOL));
        let tail: Vec<_> = log.robot(j).skip(log.steps() - 100).collect();
        assert!(tail
            .iter()
            .all(|s| s.source == formation::CommandSource::Law));
        assert!(tail
            .iter()
            .all(|s| s.error.x.abs() < AVERAGE_BOUND && s.error.y.abs() < AVERAGE_BOUND));
    }
}

#[test]
fn two_robots_follow_on_every_scenario() {
    for kind in LocalControllerKind::ALL {
        for scenario in Scenario::ALL {
            check(kind, 2, scenario);
        }
    }
}

#[test]
fn every_figure_of_the_papers_tables_1_to_6_is_beaten() {
    // The paper's layout (leader + 2 pursuers, d = 1 m), default placement
    // (seed 1): |average|, maximum absolute and mean square of each error of
    // each pursuer no larger than the published figure (README; other seeds
    // lose a few maxima set by the initial placement).
    for kind in LocalControllerKind::ALL {
        for scenario in Scenario::ALL {
            let m = check(kind, 3, scenario);
            let (won, total) = formation::paper::count_beaten(kind, &m).unwrap();
            assert_eq!((won, total), (18, 18), "{kind} / {scenario}");
        }
    }
}
