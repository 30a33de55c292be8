//! Networked runs end to end: agents on their own threads and sockets, a
//! plant thread, faults injected on the way.

use formation::net::agent::Mode;
use formation::net::fault::{FaultConfig, GilbertElliott};
use formation::net::run::{
    run_networked, Flood, Pace, RunConfig, RunReport, Silence, TransportKind,
};
use formation::{
    simulate, GeneratedController, LocalController, LocalControllerKind, Metrics, RobotParams,
    RunLog, Scenario, SimConfig,
};

/// Closest approach that still counts as no collision, m: two robots of
/// half axle 7.5 cm (`RobotParams::default`) with their wheels touch at
/// about 0.2 m centre to centre.
const COLLISION_DISTANCE: f64 = 0.2;
/// The paper's bounds for its own simulation (section 6): average error
/// under 5 cm, largest under 40 cm, longitudinal and transversal.
const MEAN_BOUND: f64 = 0.05;
const MAX_BOUND: f64 = 0.40;
/// Tolerance of an observed drop share against the set loss: a 10-robot run
/// offers 18 datagrams a step for 600-1260 steps (over 10 000 draws), where
/// the standard deviation of a 20 % share is under 0.4 %; 3 % also covers
/// the hello and start-up.
const SHARE_TOL: f64 = 0.03;
/// The same for the 400-step free-running run (7 200 draws, σ ≈ 0.5 %).
const SHARE_TOL_SHORT: f64 = 0.04;
/// Datagrams that may still be in flight when a run ends: the last step's
/// (6 for 4 robots), up to 2 steps of jitter (12) and a held-back one each
/// (6), rounded up.
const IN_FLIGHT_AT_END: u64 = 30;
/// "Back in place" after a rejoin: 2 cm in x and y, under half the 5 cm
/// average bound.
const REJOINED: f64 = 0.02;
/// Garbage datagrams the flooded agent must have read: the flood sends 20 a
/// step for 400 steps (8 000); a quarter of them is plenty to show it acted.
const MIN_GARBAGE_READ: u64 = 2000;

fn controller(kind: LocalControllerKind) -> GeneratedController {
    GeneratedController::new(kind, &RobotParams::default()).expect("generated controller")
}

/// The platoon tuned for `kind` (as `formation simulate` runs it).
fn sim(kind: LocalControllerKind, robots: usize, scenario: Scenario, steps: usize) -> SimConfig {
    SimConfig {
        steps: Some(steps),
        ..SimConfig::tuned(kind, robots, scenario)
    }
}

fn run(kind: LocalControllerKind, config: &RunConfig) -> RunReport {
    run_networked(config, kind.name(), |_| {
        Box::new(controller(kind)) as Box<dyn LocalController + Send>
    })
    .expect("run failed")
}

/// Both generated controllers on every scenario.
fn every_case() -> impl Iterator<Item = (LocalControllerKind, Scenario)> {
    LocalControllerKind::ALL
        .into_iter()
        .flat_map(|k| Scenario::ALL.into_iter().map(move |s| (k, s)))
}

fn full(scenario: Scenario) -> usize {
    (scenario.default_duration() / 0.1).round() as usize
}

/// Bitwise equality of two logs' poses and commands.
fn same_motion(a: &RunLog, b: &RunLog) -> bool {
    a.steps() == b.steps()
        && (0..a.steps()).all(|k| {
            a.step(k)
                .iter()
                .zip(b.step(k))
                .all(|(x, y)| x.pose == y.pose && x.command == y.command && x.error == y.error)
        })
}

fn assert_within_paper_bounds(m: &Metrics, what: &str) {
    assert!(
        m.min_distance > COLLISION_DISTANCE,
        "{what}: collision, min distance {}",
        m.min_distance
    );
    for p in &m.pursuers {
        for (name, s) in [
            ("longitudinal", p.longitudinal),
            ("transversal", p.transversal),
        ] {
            assert!(
                s.mean.abs() < MEAN_BOUND,
                "{what}: robot {} {name} mean {}",
                p.robot,
                s.mean
            );
            assert!(
                s.max_abs < MAX_BOUND,
                "{what}: robot {} {name} max {}",
                p.robot,
                s.max_abs
            );
        }
    }
}

#[test]
fn fault_free_runs_reproduce_the_simulation_exactly() {
    // Without noise the one-step-old message, predicted forward by its own
    // input, is exactly the pose `simulate` measures: the same platoon.
    for (kind, scenario) in every_case() {
        let cfg = sim(kind, 5, scenario, 300);
        let reference = simulate(&cfg, kind.name(), |_| controller(kind)).unwrap();
        for transport in [TransportKind::Inproc, TransportKind::Udp] {
            let r = run(kind, &RunConfig::new(cfg.clone(), transport));
            assert!(
                same_motion(&r.log, &reference),
                "{kind} {scenario}, {transport:?}: differs from simulate"
            );
            let m = r.log.messages;
            // 4 links each way, 301 send phases (hello + 300 steps).
            assert_eq!(m.sent, 8 * 301);
            // The last step's messages are never read: in flight at the end.
            assert_eq!(m.received, 8 * 300);
            assert_eq!(m.in_flight, 8);
            assert_eq!(m.sent, m.received + m.in_flight);
            assert_eq!((m.dropped, m.rejected, m.stale), (0, 0, 0));
            assert_eq!(m.max_age, Some(0.1));
        }
    }
}

#[test]
fn same_seed_same_run_under_every_fault() {
    let kind = LocalControllerKind::Mpc;
    let mut cfg = RunConfig::new(sim(kind, 4, Scenario::Circle, 200), TransportKind::Udp);
    cfg.faults = FaultConfig {
        loss: 0.2,
        jitter_ticks: 2,
        duplicate: 0.1,
        reorder: 0.1,
        seed: 9,
        ..FaultConfig::default()
    };
    let a = run(kind, &cfg);
    let b = run(kind, &cfg);
    assert!(same_motion(&a.log, &b.log));
    assert_eq!(a.log.messages, b.log.messages);
    let m = a.log.messages;
    assert!(m.dropped > 0 && m.stale > 0, "faults did not act: {m:?}");
    // Everything sent was received, dropped, stale or still in flight at the end.
    let accounted = m.received + m.dropped + m.stale;
    let extra = a.faults.duplicated;
    assert!(
        accounted <= m.sent + extra && accounted + IN_FLIGHT_AT_END >= m.sent + extra,
        "{m:?} {:?}",
        a.faults
    );
}

#[test]
fn ten_robots_over_udp_with_20_percent_loss() {
    for (kind, scenario) in every_case() {
        let mut cfg = RunConfig::new(sim(kind, 10, scenario, full(scenario)), TransportKind::Udp);
        cfg.faults = FaultConfig {
            loss: 0.2,
            seed: 1,
            ..FaultConfig::default()
        };
        let r = run(kind, &cfg);
        let m = Metrics::from_log(&r.log);
        let share = r.log.messages.dropped as f64 / r.log.messages.sent as f64;
        assert!(
            (share - 0.2).abs() < SHARE_TOL,
            "{kind} {scenario}: dropped share {share}"
        );
        assert_within_paper_bounds(&m, &format!("{kind} {scenario}, 20 % loss"));
    }
}

#[test]
fn ten_robots_over_udp_with_burst_loss() {
    // Bursts of mean length 1/p_bad_to_good = 3 datagrams (0.3 s), the bad
    // state taking p_gb / (p_gb + p_bg) = 15 % of the time, plus 1 % loss in
    // the good state: 16 % loss in all.
    let burst = GilbertElliott {
        p_good_to_bad: 0.0588,
        p_bad_to_good: 1.0 / 3.0,
        loss_bad: 1.0,
    };
    for (kind, scenario) in every_case() {
        let mut cfg = RunConfig::new(sim(kind, 10, scenario, full(scenario)), TransportKind::Udp);
        cfg.faults = FaultConfig {
            loss: 0.01,
            burst: Some(burst),
            seed: 2,
            ..FaultConfig::default()
        };
        let r = run(kind, &cfg);
        let m = Metrics::from_log(&r.log);
        let coasting: u64 = r.agents.iter().map(|a| a.coasting_steps).sum();
        assert!(
            coasting > 0,
            "{kind} {scenario}: bursts never outlasted the fresh age"
        );
        assert_within_paper_bounds(&m, &format!("{kind} {scenario}, bursts"));
    }
}

#[test]
fn silent_front_robot_makes_follower_stop_and_rejoin() {
    // DLQR with K1 = 0.5, so that robot 4 would be pulled back by its
    // stopped follower if it did not drop it as a back neighbour.
    silent_front(LocalControllerKind::Dlqr, Some(0.5));
    // The explicit MPC with its own tuning (K1 = 0: with K1 = 0.5 its
    // platoon settles slowly, still 2.2 cm off 45 s after the silence).
    silent_front(LocalControllerKind::Mpc, None);
}

/// Robot 4 of 8 sends nothing from 10 s to 25 s; robot 5 loses it.
fn silent_front(kind: LocalControllerKind, k1: Option<f64>) {
    const FROM: u64 = 100;
    const TO: u64 = 250;
    const STEPS: usize = 700;
    let mut platoon = sim(kind, 8, Scenario::Straight, STEPS);
    if let Some(k1) = k1 {
        platoon.platoon.k1 = k1;
    }
    let mut cfg = RunConfig::new(platoon, TransportKind::Udp);
    cfg.silences = vec![Silence {
        robot: 4,
        from_step: FROM,
        to_step: TO,
    }];
    let r = run(kind, &cfg);
    let m = Metrics::from_log(&r.log);
    assert!(
        m.min_distance > COLLISION_DISTANCE,
        "{kind}: collision: {}",
        m.min_distance
    );
    let follower = 5;
    let lost: Vec<usize> = (0..STEPS)
        .filter(|&k| r.mode(k, follower) == Mode::Lost)
        .collect();
    assert!(!lost.is_empty(), "{kind}: follower never degraded");
    let first = lost[0] as u64;
    let last = *lost.last().unwrap() as u64;
    // The last message is step FROM − 1's; it is too old once its age passes
    // the hold age: at step FROM − 1 + hold/dt + 1.
    let hold_steps = (cfg.agent.hold_age / 0.1).round() as u64;
    assert_eq!(first, FROM + hold_steps, "{kind}: degraded at step {first}");
    assert!(last < TO + 2, "{kind}: still degraded at step {last}");
    // It stopped: zero speed within the degraded stretch.
    let speeds: Vec<f64> = r.log.robot(follower).map(|s| s.command.v).collect();
    assert!(
        lost.iter().any(|&k| speeds[k] == 0.0),
        "{kind}: never stopped"
    );
    // While silent, robot 4 kept going (it still hears robot 3) and was not
    // pulled back by its stopped follower (which flags FRONT_LOST): on this
    // straight line it stays d behind robot 3. (Its logged x_e, eq. 20,
    // includes the keep-in-the-middle term with robot 5, so the gap is
    // checked directly. Once robot 5 hears it again, eq. 20 does pull robot 4
    // back towards the middle while robot 5 catches up: the paper's law.)
    let gap_error = (FROM as usize..TO as usize)
        .map(|k| {
            let row = r.log.step(k);
            (row[3].pose.distance(&row[4].pose) - 1.0).abs()
        })
        .fold(0.0, f64::max);
    assert!(
        gap_error < MAX_BOUND,
        "{kind}: robot 4 pulled off its place: {gap_error}"
    );
    // Rejoined: by the end every pursuer is back near its place.
    let end = r.log.step(STEPS - 1);
    for (j, s) in end.iter().enumerate().skip(1) {
        assert!(
            s.error.x.abs() < REJOINED && s.error.y.abs() < REJOINED,
            "{kind}: robot {j} at the end: {:?}",
            s.error
        );
    }
    assert_eq!(r.mode(STEPS - 1, follower), Mode::Fresh);
}

#[test]
fn garbage_flood_changes_nothing() {
    let kind = LocalControllerKind::Dlqr;
    let mut cfg = RunConfig::new(sim(kind, 6, Scenario::FigureEight, 400), TransportKind::Udp);
    cfg.faults = FaultConfig {
        loss: 0.2,
        reorder: 0.05,
        seed: 4,
        ..FaultConfig::default()
    };
    let quiet = run(kind, &cfg);
    cfg.flood = Some(Flood {
        target: 3,
        per_step: 20,
        seed: 77,
    });
    let flooded = run(kind, &cfg);
    assert!(
        same_motion(&quiet.log, &flooded.log),
        "the flood changed the run (late: {} quiet, {} flooded)",
        quiet.late,
        flooded.late
    );
    let rejected = flooded.agents[3].rejected.total();
    assert!(
        rejected > MIN_GARBAGE_READ,
        "only {rejected} garbage datagrams read"
    );
    assert_eq!(quiet.agents[3].received, flooded.agents[3].received);
    assert_eq!(quiet.agents[3].stale, flooded.agents[3].stale);
    // The same over the in-process transport.
    cfg.transport = TransportKind::Inproc;
    let inproc = run(kind, &cfg);
    assert!(same_motion(&quiet.log, &inproc.log));
}

#[test]
fn ten_robots_over_udp_with_delay_jitter_duplicates_and_reordering() {
    // 100 ms more latency, or up to 100 ms of jitter (not both: the
    // near-deadbeat explicit MPC then exceeds the 5 cm mean on stop-and-go,
    // see formation/docs/networked-run.md), with 5 % each of loss,
    // duplicates and held-back datagrams.
    for (delay_ticks, jitter_ticks) in [(1, 0), (0, 1)] {
        for (kind, scenario) in every_case() {
            let mut cfg =
                RunConfig::new(sim(kind, 10, scenario, full(scenario)), TransportKind::Udp);
            cfg.faults = FaultConfig {
                loss: 0.05,
                delay_ticks,
                jitter_ticks,
                duplicate: 0.05,
                reorder: 0.05,
                seed: 3,
                ..FaultConfig::default()
            };
            let r = run(kind, &cfg);
            let m = r.log.messages;
            assert!(
                m.stale > 0,
                "{kind} {scenario}: no duplicate or overtaken datagram seen"
            );
            assert!(
                // One step of latency is 0.1 s; the extra delay or jitter adds
                // 0.1 s or 0.05 s on average.
                m.mean_age.unwrap() > 0.14,
                "{kind} {scenario}: delay not felt: {m:?}"
            );
            assert_within_paper_bounds(
                &Metrics::from_log(&r.log),
                &format!("{kind} {scenario}, delayed"),
            );
        }
    }
}

#[test]
fn free_running_over_udp_with_20_percent_loss() {
    // No lock-step: the plant ticks every 5 ms of wall-clock time (20 times
    // real time) and each agent uses what has arrived by its tick.
    let kind = LocalControllerKind::Mpc;
    let mut cfg = RunConfig::new(sim(kind, 10, Scenario::Sinusoid, 400), TransportKind::Udp);
    cfg.pace = Pace::RealTime { speedup: 20.0 };
    cfg.faults = FaultConfig {
        loss: 0.2,
        seed: 5,
        ..FaultConfig::default()
    };
    let started = std::time::Instant::now();
    let r = run(kind, &cfg);
    // Tick 399 starts 399 × 5 ms = 1.995 s after the first: the pacing acted.
    assert!(started.elapsed() >= std::time::Duration::from_millis(1995));
    let m = r.log.messages;
    let share = m.dropped as f64 / m.sent as f64;
    assert!(
        (share - 0.2).abs() < SHARE_TOL_SHORT,
        "dropped share {share}"
    );
    assert_within_paper_bounds(&Metrics::from_log(&r.log), "free running, 20 % loss");
}

#[test]
fn five_robots_over_udp_with_camera_noise_and_latency() {
    // Each agent runs its own Kalman filter on the frames the plant's camera
    // hands it (1 cm / 0.02 rad, 0.1 s late) and sends its estimate.
    let kind = LocalControllerKind::Mpc;
    let scenario = Scenario::Sinusoid;
    let mut cfg = sim(kind, 5, scenario, full(scenario));
    cfg.noise = formation::MeasurementModel {
        position: 0.01,
        heading: 0.02,
        latency: 0.1,
        ..Default::default()
    };
    let r = run(kind, &RunConfig::new(cfg, TransportKind::Udp));
    let m = Metrics::from_log(&r.log);
    assert_within_paper_bounds(&m, "udp, camera noise");
    // The limit on the saturated share.
    const SATURATED_LIMIT: f64 = 0.2;
    assert!(m.saturated_share < SATURATED_LIMIT, "{}", m.saturated_share);
    // The agents used their estimates, not the true poses, and the
    // estimates are better than the camera's 1 cm.
    const CAMERA_SIGMA: f64 = 0.01;
    let p1 = &m.pursuers[0];
    assert!(p1.estimate_position_rms > 0.0 && p1.estimate_position_rms < CAMERA_SIGMA);
    let msg = r.log.messages;
    assert_eq!(msg.sent, msg.received + msg.in_flight);
}
