//! One agent's handling of its neighbours' data, driven over the in-process
//! transport by hand-made neighbour messages: sequence numbers, prediction,
//! degrade to a stop, and recovery.

use std::time::Duration;

use formation::net::agent::{Agent, AgentParams, Mode, Role};
use formation::net::transport::{InprocTransport, Transport, RECV_BUFFER_LEN};
use formation::net::wire::{decode, encode, Expect, NeighbourMessage, FLAG_FRONT_LOST};
use formation::{integrate, LinearFeedback, PlatoonParams, Pose, RobotParams, Twist};

const DT: f64 = 0.1;
/// Agreement of quantities computed two ways in floating point.
const EXACT: f64 = 1e-12;
/// Closest approach allowed in the silence test, m: braking from 0.3 m/s at
/// 0.5 m/s² takes 0.09 m, and the front robot keeps moving, so the gap
/// should never fall far below the 1 m spacing; 0.8 m leaves room for the
/// initial placement error.
const MIN_GAP: f64 = 0.8;
/// "Back in place" after the rejoin: 1 cm, a fifth of the 5 cm average bound.
const REJOINED: f64 = 0.01;

fn law() -> LinearFeedback {
    LinearFeedback {
        gain: [[1.0, 0.0, 0.0], [0.0, 3.0, 2.0]],
        limit: [0.3, 1.0],
    }
}

fn agent(id: u16, robots: u16) -> Agent {
    agent_with(id, robots, PlatoonParams::default())
}

fn agent_with(id: u16, robots: u16, platoon: PlatoonParams) -> Agent {
    Agent::new(
        id,
        robots,
        Role::Pursuer(Box::new(law())),
        AgentParams::for_sampling_time(DT),
        platoon,
        RobotParams::default(),
    )
}

fn msg(robot: u16, robots: u16, seq: u32, t: f64, pose: Pose, tw: Twist) -> [u8; 88] {
    encode(&NeighbourMessage {
        robot,
        robots,
        flags: 0,
        seq,
        timestamp_us: (t * 1e6).round() as u64,
        pose: [pose.x, pose.y, pose.theta],
        error: [0.0; 3],
        v: tw.v,
        omega: tw.omega,
    })
}

/// Deliver everything waiting at `end` to `a`.
fn pump(end: &mut InprocTransport, a: &mut Agent) {
    let mut buf = [0u8; RECV_BUFFER_LEN];
    while let Some(r) = end.recv_timeout(&mut buf, Duration::ZERO).unwrap() {
        let _ = a.receive(r.from, &buf[..r.len]);
    }
}

#[test]
fn old_and_repeated_sequence_numbers_are_stale() {
    let (mut ends, _) = InprocTransport::platoon(3);
    let mut a = agent(2, 3);
    let p = Pose::new(0.0, 0.0, 0.0);
    let tw = Twist { v: 0.3, omega: 0.0 };
    for seq in [5u32, 5, 3, 6, 4] {
        ends[1]
            .send_to(2, &msg(1, 3, seq, f64::from(seq) * DT, p, tw))
            .unwrap();
    }
    pump(&mut ends[2], &mut a);
    assert_eq!(a.stats().received, 2, "5 and 6 are new");
    assert_eq!(a.stats().stale, 3, "the second 5, then 3 and 4");
    assert_eq!(a.tracks().0.unwrap().latest.seq, 6);
}

#[test]
fn front_is_predicted_forward_from_its_last_input() {
    // Robot 1 reported (0, 0, 0) at t = 0 moving at 0.3 m/s straight; by
    // t = 0.3 s it is at x = 0.09. Robot 2 (the last) at x = −0.91 is then
    // exactly d = 1 m behind: zero error with prediction, −0.09 without.
    let (mut ends, _) = InprocTransport::platoon(3);
    let mut a = agent(2, 3);
    let tw = Twist { v: 0.3, omega: 0.0 };
    ends[1]
        .send_to(2, &msg(1, 3, 0, 0.0, Pose::default(), tw))
        .unwrap();
    pump(&mut ends[2], &mut a);
    let out = a.step(3, Pose::new(-0.91, 0.0, 0.0));
    let e = out.errors.unwrap();
    assert!(e.error.x.abs() < EXACT, "x_e = {}", e.error.x);
    assert!(e.error.y.abs() < EXACT);
    assert_eq!(
        out.mode,
        Mode::Coasting,
        "0.3 s is beyond the fresh age of 0.25 s"
    );
    assert!((out.age.unwrap() - 0.3).abs() < EXACT);
    // On an arc: the predicted pose is the exact unicycle solution.
    let turn = Twist { v: 0.3, omega: 0.4 };
    let start = Pose::new(2.0, 1.0, 0.5);
    let mut b = agent(2, 3);
    ends[1].send_to(2, &msg(1, 3, 0, 0.0, start, turn)).unwrap();
    pump(&mut ends[2], &mut b);
    let ahead = integrate(start, turn, 0.2);
    // Place robot 2 on the front target: with a single record of robot 1's
    // path, the path is extended straight back from it (the robots start on
    // a line, `PathHistory::point_behind`).
    let target = formation::platoon::shift_along_arc(&ahead, 0.0, -1.0);
    let out = b.step(2, target);
    let e = out.errors.unwrap().error;
    assert!(
        e.x.abs() < EXACT && e.y.abs() < EXACT && e.theta.abs() < EXACT,
        "{e:?}"
    );
    assert_eq!(out.mode, Mode::Fresh);
}

/// A virtual robot 1 drives straight at 0.3 m/s and sends every step except
/// during [SILENT_FROM, SILENT_TO); robot 2 follows through the agent.
#[test]
fn silent_front_makes_the_follower_stop_and_it_rejoins() {
    const SILENT_FROM: u64 = 50;
    const SILENT_TO: u64 = 150;
    const STEPS: u64 = 450;
    let params = AgentParams::for_sampling_time(DT);
    let (mut ends, _) = InprocTransport::platoon(3);
    let mut a = agent(2, 3);
    let tw = Twist { v: 0.3, omega: 0.0 };
    let mut front = Pose::new(0.0, 0.0, 0.0);
    let mut me = Pose::new(-1.05, 0.03, 0.02);
    let mut last_v = 0.3;
    let mut stopped_at = None;
    let mut lost_at = None;
    let mut min_gap = f64::INFINITY;
    for k in 0..STEPS {
        let t = k as f64 * DT;
        if !(SILENT_FROM..SILENT_TO).contains(&k) {
            ends[1]
                .send_to(2, &msg(1, 3, k as u32, t, front, tw))
                .unwrap();
        }
        pump(&mut ends[2], &mut a);
        let out = a.step(k, me);
        let sent = decode(&out.message, &Expect { robots: 3 }).unwrap();
        let v = out.twist.v;
        match out.mode {
            Mode::Lost => {
                lost_at.get_or_insert(k);
                assert_ne!(sent.flags & FLAG_FRONT_LOST, 0, "step {k}: flag not set");
                assert!(v <= last_v + EXACT, "step {k}: speeds up while lost");
                assert!(
                    last_v - v <= params.decel * DT + EXACT,
                    "step {k}: brakes too hard"
                );
                if v == 0.0 {
                    stopped_at.get_or_insert(k);
                }
            }
            _ => {
                assert_eq!(sent.flags & FLAG_FRONT_LOST, 0);
                if k > SILENT_TO {
                    assert!(v - last_v <= params.accel * DT + EXACT, "step {k}: jumps");
                }
            }
        }
        min_gap = min_gap.min(front.distance(&me));
        last_v = v;
        me = integrate(me, out.twist, DT);
        front = integrate(front, tw, DT);
    }
    // Lost once the last message (step 49, t = 4.9 s) is older than 1 s.
    let lost_at = lost_at.expect("never degraded");
    assert_eq!(
        lost_at,
        SILENT_FROM - 1 + (params.hold_age / DT).round() as u64 + 1
    );
    let stopped_at = stopped_at.expect("never stopped");
    // From 0.3 m/s at 0.5 m/s² the stop takes 0.6 s: 6 steps after losing.
    assert!(stopped_at <= lost_at + 7, "stopped at {stopped_at}");
    assert_eq!(a.stats().lost_steps, SILENT_TO - lost_at);
    assert!(min_gap > MIN_GAP, "closest approach {min_gap} m");
    // Rejoined: back at d behind the front robot at the end.
    let out = a.step(STEPS, me);
    assert_eq!(out.mode, Mode::Fresh);
    let e = out.errors.unwrap().error;
    assert!(
        e.x.abs() < REJOINED && e.y.abs() < REJOINED,
        "final error {e:?}"
    );
}

#[test]
fn back_neighbour_that_lost_us_is_ignored() {
    let (mut ends, _) = InprocTransport::platoon(4);
    // K1 = 0.5: the keep-in-the-middle term of eq. 20 weighs the back robot.
    let mut a = agent_with(
        2,
        4,
        PlatoonParams {
            k1: 0.5,
            ..PlatoonParams::default()
        },
    );
    let tw = Twist { v: 0.3, omega: 0.0 };
    ends[1]
        .send_to(2, &msg(1, 4, 0, 0.0, Pose::new(0.0, 0.0, 0.0), tw))
        .unwrap();
    let mut lost = NeighbourMessage {
        robot: 3,
        robots: 4,
        flags: FLAG_FRONT_LOST,
        seq: 0,
        timestamp_us: 0,
        pose: [-2.5, 0.0, 0.0],
        error: [0.0; 3],
        v: 0.0,
        omega: 0.0,
    };
    ends[3].send_to(2, &encode(&lost)).unwrap();
    pump(&mut ends[2], &mut a);
    let out = a.step(1, Pose::new(-0.97, 0.0, 0.0));
    assert_eq!(
        out.errors.unwrap().back_x,
        None,
        "flagged back neighbour used"
    );
    // The same robot without the flag is used (eq. 20 with K1 = 0.5).
    lost.flags = 0;
    lost.seq = 1;
    ends[3].send_to(2, &encode(&lost)).unwrap();
    pump(&mut ends[2], &mut a);
    let out = a.step(1, Pose::new(-0.97, 0.0, 0.0));
    let e = out.errors.unwrap();
    // Front target at x = 0.03 − 1 = −0.97: x_f = 0; back target at −2.5 + 1:
    // x_b = −1.5 − (−0.97) = −0.53; x_e = 0.5 · (0 + x_b)/2 + 0.5 · 0.
    assert!((e.back_x.unwrap() + 0.53).abs() < 1e-9);
    assert!((e.error.x + 0.1325).abs() < 1e-9, "x_e = {}", e.error.x);
}
