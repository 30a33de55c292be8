//! Neighbour-referenced errors (eq. 18-27) and the feedforward against
//! hand-derived cases, and the 2-D reading on a circle.

use formation::platoon::{PathHistory, Referencing, PATH_CHORD};
use formation::robot::integrate;
use formation::{NeighbourState, PlatoonParams, Pose, SpeedFeedforward, Twist};

/// Round-off allowance for the straight-line cases (sums of a few O(1) terms).
const EXACT: f64 = 1e-12;
/// Linear interpolation between records 3 cm apart: round-off of a few
/// operations on O(1) values, plus the decimal 0.03·k of the test's input.
const INTERP_TOL: f64 = 1e-9;
/// Relative error of the chord curvature (eq. of [`PATH_CHORD`]) from the
/// linearly interpolated record: the sagitta relative to the chord, ~1e-4.
const CHORD_CURVATURE_TOL: f64 = 1e-3;
/// Sagitta of one 3 cm record step on a 4 m circle, 0.03²/(8·4) ≈ 3e-5 m:
/// the error of interpolating the recorded path linearly between records.
const CHORD_TOL: f64 = 1e-4;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// A Referencing whose history holds the front robot driving straight along
/// +x at `v` for 5 s (0.1 s records) up to `end`.
fn straight_history(end: Pose, v: f64) -> Referencing {
    let mut r = Referencing::new();
    let params = PlatoonParams::default();
    let twist = Twist { v, omega: 0.0 };
    let me = Pose::new(end.x - 1.0, 0.0, 0.0);
    for k in (0..=50).rev() {
        let p = integrate(end, twist, -0.1 * k as f64);
        let front = NeighbourState { pose: p, twist };
        r.update(&me, &front, None, 0.1, &params);
    }
    r
}

#[test]
fn straight_platoon_with_known_offsets() {
    // Front robot j−1 at (5, 0), robot j at (3.9, 0.05), robot j+1 at (3.1, 0.05),
    // all heading +x; d = 1, K1 = 0.5 (K2 = 0.5), the paper's speed feedforward.
    let front = NeighbourState {
        pose: Pose::new(5.0, 0.0, 0.0),
        twist: Twist { v: 0.3, omega: 0.0 },
    };
    let back = NeighbourState {
        pose: Pose::new(3.1, 0.05, 0.0),
        twist: Twist { v: 0.2, omega: 0.0 },
    };
    let me = Pose::new(3.9, 0.05, 0.0);
    let params = PlatoonParams {
        k1: 0.5,
        speed_feedforward: SpeedFeedforward::Neighbours,
        ..PlatoonParams::default()
    };
    let mut r = straight_history(front.pose, 0.3);
    let e = r.update(&me, &front, Some(&back), 0.0, &params);
    // eq. 19 (sign of eq. 9): (x_{j−1} − x_j) − d = 1.1 − 1 = 0.1.
    assert!(close(e.front.x, 0.1, EXACT), "{e:?}");
    // eq. 18 halved: ((x_{j−1} − x_j) − (x_j − x_{j+1}))/2 = (1.1 − 0.8)/2 = 0.15,
    // eq. 20: x_e = 0.5·0.15 + 0.5·0.1 = 0.125.
    assert!(close(e.error.x, 0.125, EXACT), "{e:?}");
    assert!(close(e.back_x.unwrap(), 0.2, EXACT));
    // eq. 26: y_{j−1} − y_j = −0.05; eq. 27: θ_{j−1} − θ_j = 0.
    assert!(close(e.error.y, -0.05, EXACT) && close(e.error.theta, 0.0, EXACT));
    // Feedforward: v_t = 0.75·0.3 + 0.25·0.2 = 0.275, ω_t = 0.
    assert!(close(e.feedforward.v, 0.275, EXACT) && close(e.feedforward.omega, 0.0, EXACT));

    // K1 = 1: pure keep-in-the-middle, and the paper's average speed.
    let k1 = PlatoonParams { k1: 1.0, ..params };
    let e = r.update(&me, &front, Some(&back), 0.0, &k1);
    assert!(close(e.error.x, 0.15, EXACT) && close(e.feedforward.v, 0.25, EXACT));

    // The front robot's speed only as feedforward.
    let front_only = PlatoonParams {
        speed_feedforward: SpeedFeedforward::Front,
        ..params
    };
    let e = r.update(&me, &front, Some(&back), 0.0, &front_only);
    assert!(close(e.error.x, 0.125, EXACT) && close(e.feedforward.v, 0.3, EXACT));

    // The last robot (no one behind): eq. 19/23, x_e = x_f, v_t = v_{j−1}.
    let e = r.update(&me, &front, None, 0.0, &params);
    assert!(close(e.error.x, 0.1, EXACT) && close(e.feedforward.v, 0.3, EXACT));

    // The gap behind is an arc length along the path: a robot behind that is
    // offset sideways by 0.3 m at 0.4 m along x is 0.5 m behind.
    let aside = NeighbourState {
        pose: Pose::new(3.5, 0.35, 0.0),
        ..back
    };
    let e = r.update(&me, &front, Some(&aside), 0.0, &params);
    assert!(close(e.back_x.unwrap(), 0.5, EXACT), "{e:?}");
}

#[test]
fn errors_are_expressed_in_the_pursuers_frame() {
    // Robot j exactly 1 m behind but turned by +0.1 rad: the target (4, 0, 0)
    // is at x_e = 0, y_e = 0 and θ_e = −0.1 (eq. 9-11); turned robot j at
    // (3.8, 0.1) sees target offset (0.2, −0.1) rotated by −0.1.
    let front = NeighbourState {
        pose: Pose::new(5.0, 0.0, 0.0),
        twist: Twist { v: 0.3, omega: 0.0 },
    };
    let params = PlatoonParams::default();
    let mut r = straight_history(front.pose, 0.3);
    let th: f64 = 0.1;
    let e = r.update(&Pose::new(3.8, 0.1, th), &front, None, 0.0, &params);
    let (s, c) = th.sin_cos();
    assert!(close(e.error.x, 0.2 * c - 0.1 * s, EXACT), "{e:?}");
    assert!(close(e.error.y, -0.1 * c - 0.2 * s, EXACT), "{e:?}");
    assert!(close(e.error.theta, -th, EXACT));
}

#[test]
fn lateral_and_heading_offsets_shift_eq_26_27() {
    let front = NeighbourState {
        pose: Pose::new(5.0, 0.0, 0.0),
        twist: Twist { v: 0.3, omega: 0.0 },
    };
    let params = PlatoonParams {
        lateral_offset: 0.5,
        heading_offset: 0.2,
        ..PlatoonParams::default()
    };
    let mut r = straight_history(front.pose, 0.3);
    // 0.5 m to the right of the target, heading −0.2: the heading error
    // vanishes; the lateral offset is subtracted in the pursuer's frame (eq. 26).
    let e = r.update(&Pose::new(4.0, -0.5, -0.2), &front, None, 0.0, &params);
    let (s, c) = (-0.2_f64).sin_cos();
    // Target (4, 0) from (4, −0.5) heading −0.2: offset (0, 0.5) rotated by +0.2.
    assert!(close(e.error.y, 0.5 * c - 0.5, EXACT), "{e:?}");
    assert!(close(e.front.x, 0.5 * s, EXACT));
    assert!(close(e.error.theta, 0.0, EXACT));
}

#[test]
fn a_platoon_on_a_circle_has_zero_error_and_exact_feedforward() {
    // Three robots on a circle of radius 4 m, 1 m of arc apart, each having
    // driven the circle: every error vanishes (no drift inwards or outwards)
    // and the feedforward is (v, v/R).
    let (radius, v, dt) = (4.0, 0.3, 0.1);
    let twist = Twist {
        v,
        omega: v / radius,
    };
    let start = Pose::new(0.0, 0.0, 0.0);
    // Robot j is at arc position s_j = 30 − j (time (30 − j)/v).
    let at = |arc: f64| integrate(start, twist, arc / v);
    let params = PlatoonParams::default();
    let mut r = Referencing::new();
    let steps = (30.0 / v / dt) as usize;
    let mut last = None;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let front = NeighbourState {
            pose: integrate(start, twist, t),
            twist,
        };
        let me = at(t * v - 1.0);
        let back = NeighbourState {
            pose: at(t * v - 2.0),
            twist,
        };
        last = Some(r.update(&me, &front, Some(&back), dt, &params));
    }
    let e = last.unwrap();
    assert!(e.error.x.abs() < CHORD_TOL, "{e:?}");
    assert!(e.error.y.abs() < CHORD_TOL, "{e:?}");
    assert!(e.error.theta.abs() < CHORD_TOL, "{e:?}");
    assert!(close(e.feedforward.v, v, EXACT));
    assert!(close(
        e.feedforward.omega,
        v / radius,
        v / radius * CHORD_CURVATURE_TOL
    ));
    // The straight-heading reading would have put the target outside the
    // circle: its lateral offset ≈ d²/(2R) = 12.5 cm, which this one avoids.
}

#[test]
fn history_interpolates_and_does_not_grow_while_standing() {
    let mut h = PathHistory::new();
    let twist = Twist { v: 0.3, omega: 0.0 };
    for k in 0..100 {
        h.push(Pose::new(0.03 * k as f64, 0.0, 0.0), twist, 0.1, 1.0);
    }
    // Newest at x = 2.97; 1 m behind: 1.97, between records.
    let p = h.point_behind(1.0).unwrap();
    assert!(close(p.pose.x, 1.97, INTERP_TOL), "{p:?}");
    let len = h.len();
    // d + chord + margin behind the newest point, 3 cm per record, plus ends.
    let bound = ((1.0 + PATH_CHORD + 0.1) / 0.03).ceil() as usize + 3;
    assert!(
        len <= bound,
        "history keeps (d + chord + margin)/step points, got {len} > {bound}"
    );
    let stand = Twist { v: 0.0, omega: 0.0 };
    for _ in 0..1000 {
        h.push(Pose::new(2.97, 0.0, 0.0), stand, 0.1, 1.0);
    }
    assert!(h.len() <= len + 1);
    assert!(close(h.point_behind(1.0).unwrap().pose.x, 1.97, INTERP_TOL));
    // Before the record covers d, the path is extended straight back.
    let mut short = PathHistory::new();
    short.push(
        Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
        twist,
        0.1,
        1.0,
    );
    let p = short.point_behind(1.0).unwrap();
    assert!(close(p.pose.x, 1.0, EXACT) && close(p.pose.y, 1.0, EXACT));
}
