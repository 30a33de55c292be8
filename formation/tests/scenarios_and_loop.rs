//! The leader's paths against their closed forms, and the bookkeeping of
//! the simulated loop (exact steps, errors from the true poses).

use std::f64::consts::PI;

use formation::robot::integrate;
use formation::scenario::{
    CIRCLE_RADIUS, CRUISE_SPEED, EIGHT_RADIUS, SINE_HEADING_AMPLITUDE, SINE_PERIOD,
};
use formation::{
    simulate, simulate_with, LinearFeedback, LocalControllerKind, MeasurementModel,
    PlatoonObserver, RunLog, Scenario, SimConfig, Twist,
};

/// Round-off of the exact arc steps accumulated over a run (~10³ steps).
const ROUND_OFF: f64 = 1e-9;

fn leader_run(scenario: Scenario) -> RunLog {
    let config = SimConfig {
        robots: 2,
        scenario,
        ..SimConfig::default()
    };
    simulate(&config, "linear", |_| LinearFeedback {
        gain: [[1.0, 0.0, 0.0], [0.0, 3.0, 2.0]],
        limit: [0.3, 1.0],
    })
    .unwrap()
}

#[test]
fn circle_and_figure_eight_lie_on_their_circles() {
    let log = leader_run(Scenario::Circle);
    for s in log.robot(0) {
        let r = s.pose.x.hypot(s.pose.y - CIRCLE_RADIUS);
        assert!(
            (r - CIRCLE_RADIUS).abs() < ROUND_OFF,
            "off the circle by {}",
            r - CIRCLE_RADIUS
        );
    }
    let log = leader_run(Scenario::FigureEight);
    let lobe = 2.0 * PI * EIGHT_RADIUS / CRUISE_SPEED;
    // First lobe: left around (0, R). The switch to the right lobe falls
    // inside a step (ω is held over it), so the second circle's centre is the
    // one of the first pose after the switch: R to its right.
    let mut centre = None;
    for (&t, s) in log.times().iter().zip(log.robot(0)) {
        if t < lobe {
            let r = s.pose.x.hypot(s.pose.y - EIGHT_RADIUS);
            assert!((r - EIGHT_RADIUS).abs() < ROUND_OFF, "t = {t}: radius {r}");
            continue;
        }
        let (sin, cos) = s.pose.theta.sin_cos();
        let c =
            *centre.get_or_insert((s.pose.x + EIGHT_RADIUS * sin, s.pose.y - EIGHT_RADIUS * cos));
        let r = (s.pose.x - c.0).hypot(s.pose.y - c.1);
        assert!(
            (r - EIGHT_RADIUS).abs() < ROUND_OFF,
            "t = {t}: radius {r} around {c:?}"
        );
        // That centre is the mirror of the first one within one step's arc.
        assert!(
            c.0.abs() < 2.0 * CRUISE_SPEED * 0.1
                && (c.1 + EIGHT_RADIUS).abs() < 2.0 * CRUISE_SPEED * 0.1
        );
    }
    assert!(centre.is_some(), "the run covers both lobes");
}

#[test]
fn sinusoid_heading_and_stop_and_go_distance() {
    let log = leader_run(Scenario::Sinusoid);
    let w = 2.0 * PI / SINE_PERIOD;
    // ω is held over each step, so θ_k lags A sin(w t_k) by at most one step of ω.
    let tol = SINE_HEADING_AMPLITUDE * w * 0.1;
    for (&t, s) in log.times().iter().zip(log.robot(0)) {
        let want = SINE_HEADING_AMPLITUDE * (w * t).sin();
        assert!(
            (s.pose.theta - want).abs() <= tol,
            "t = {t}: {} vs {want}",
            s.pose.theta
        );
    }
    // Stop and go: per 22 s cycle 0.3·10 + 2·(0.3·4/2) = 4.2 m; the speed is
    // sampled at the step starts, which misses less than one step of travel
    // (0.3 m/s · 0.1 s) per ramp, two ramps per cycle.
    let log = leader_run(Scenario::StopAndGo);
    let last = log.robot(0).last().unwrap();
    let end = integrate(last.pose, last.command, 0.1);
    let want = 3.0 * 4.2;
    assert!(
        (end.x - want).abs() < 3.0 * 2.0 * CRUISE_SPEED * 0.1,
        "{} vs {want}",
        end.x
    );
    assert!(end.y.abs() < ROUND_OFF);
}

#[test]
fn the_log_holds_exact_steps_and_errors_from_the_true_poses() {
    let kind = LocalControllerKind::Mpc;
    let config = SimConfig {
        noise: MeasurementModel {
            position: 0.01,
            heading: 0.01,
            ..Default::default()
        },
        steps: Some(300),
        ..SimConfig::tuned(kind, 5, Scenario::Sinusoid)
    };
    let log = simulate_with(&config, kind).unwrap();
    let mut observer = PlatoonObserver::new(5);
    let mut last: Vec<Twist> = vec![Scenario::Sinusoid.leader_twist(0.0); 5];
    for k in 0..log.steps() {
        let row = log.step(k);
        let poses: Vec<_> = row.iter().map(|s| s.pose).collect();
        let truth = observer.update(&poses, &last, config.dt, &config.platoon);
        for (j, s) in row.iter().enumerate().skip(1) {
            // The controller saw noisy poses; the log must hold the true errors.
            assert_eq!(s.error, truth[j].error, "step {k}, robot {j}");
            assert_eq!(s.spacing_error, truth[j].front.x);
        }
        if k + 1 < log.steps() {
            for (j, s) in row.iter().enumerate() {
                let next = integrate(s.pose, s.command, config.dt);
                assert_eq!(next, log.step(k + 1)[j].pose, "step {k}, robot {j}");
            }
        }
        last = row.iter().map(|s| s.command).collect();
    }
}
