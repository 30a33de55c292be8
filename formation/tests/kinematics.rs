//! Kinematics (eq. 1-7) and the tracking error (eq. 8-11) against
//! hand-derived cases.

use std::f64::consts::{FRAC_PI_2, PI};

use formation::robot::wrap_angle;
use formation::tracking::error_rate;
use formation::{integrate, tracking_error, ErrorState, Pose, RobotParams, Twist, WheelSpeeds};

/// Round-off allowance for a few floating-point operations on O(1) values.
const EXACT: f64 = 1e-12;
/// Step of the central difference in the eq. 8 check, s.
const FD_STEP: f64 = 1e-5;
/// Central-difference error O(h²) plus rounding O(eps/h) at h = 1e-5.
const FD_TOL: f64 = 1e-7;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn wheel_speeds_to_twist_eq_3_4() {
    // r = 0.05, b = 0.2: Ω_r = 10, Ω_l = 6 → v = 0.025·16 = 0.4, ω = 0.125·4 = 0.5.
    let p = RobotParams {
        wheel_radius: 0.05,
        half_axle: 0.2,
        max_wheel_speed: 20.0,
    };
    let t = p.twist(WheelSpeeds {
        left: 6.0,
        right: 10.0,
    });
    assert!(
        close(t.v, 0.4, EXACT) && close(t.omega, 0.5, EXACT),
        "{t:?}"
    );
    let w = p.wheel_speeds(t);
    assert!(
        close(w.left, 6.0, EXACT) && close(w.right, 10.0, EXACT),
        "{w:?}"
    );
}

#[test]
fn wheel_limit_scales_both_wheels_and_keeps_curvature() {
    let p = RobotParams {
        wheel_radius: 0.05,
        half_axle: 0.2,
        max_wheel_speed: 5.0,
    };
    // Ω_r = (v + bω)/r = (0.4 + 0.1)/0.05 = 10 → scale 1/2.
    let (t, sat) = p.saturate(Twist { v: 0.4, omega: 0.5 });
    assert!(sat);
    assert!(
        close(t.v, 0.2, EXACT) && close(t.omega, 0.25, EXACT),
        "{t:?}"
    );
    let (t, sat) = p.saturate(Twist { v: 0.1, omega: 0.1 });
    assert!(!sat && t == Twist { v: 0.1, omega: 0.1 });
}

#[test]
fn exact_step_quarter_circle_and_straight_line() {
    // v = π/2 m/s, ω = π/2 rad/s for 1 s from the origin heading +x: a
    // quarter of the unit circle centred at (0, 1) → (1, 1, π/2).
    let p = integrate(
        Pose::new(0.0, 0.0, 0.0),
        Twist {
            v: FRAC_PI_2,
            omega: FRAC_PI_2,
        },
        1.0,
    );
    assert!(close(p.x, 1.0, EXACT) && close(p.y, 1.0, EXACT), "{p:?}");
    assert!(close(p.theta, FRAC_PI_2, EXACT));
    // Straight: heading 3π/4, 2 m.
    let p = integrate(
        Pose::new(1.0, 1.0, 0.75 * PI),
        Twist { v: 2.0, omega: 0.0 },
        1.0,
    );
    let h = 2.0_f64.sqrt();
    assert!(
        close(p.x, 1.0 - h, EXACT) && close(p.y, 1.0 + h, EXACT),
        "{p:?}"
    );
    // Backwards in time returns to the start.
    let tw = Twist {
        v: 0.3,
        omega: -0.7,
    };
    let start = Pose::new(0.2, -0.4, 1.0);
    let back = integrate(integrate(start, tw, 2.0), tw, -2.0);
    assert!(close(back.x, start.x, EXACT) && close(back.y, start.y, EXACT));
}

#[test]
fn tracking_error_eq_9_11_at_known_poses() {
    // Pursuer at (1, 1) heading +y: its x axis is world +y, its y axis world −x.
    let pursuer = Pose::new(1.0, 1.0, FRAC_PI_2);
    // Target 2 m straight ahead (world (1, 3)), heading +x (−π/2 relative).
    let e = tracking_error(&Pose::new(1.0, 3.0, 0.0), &pursuer);
    assert!(close(e.x, 2.0, EXACT) && close(e.y, 0.0, EXACT), "{e:?}");
    assert!(close(e.theta, -FRAC_PI_2, EXACT));
    // Target at world (0, 1): 1 m to the pursuer's left.
    let e = tracking_error(&Pose::new(0.0, 1.0, FRAC_PI_2), &pursuer);
    assert!(close(e.x, 0.0, EXACT) && close(e.y, 1.0, EXACT) && close(e.theta, 0.0, EXACT));
    // Heading difference wraps: 3.0 − (−3.0) = 6.0 → 6 − 2π.
    let e = tracking_error(&Pose::new(0.0, 0.0, 3.0), &Pose::new(0.0, 0.0, -3.0));
    assert!(close(e.theta, 6.0 - 2.0 * PI, EXACT));
    assert!(close(wrap_angle(-PI), PI, EXACT));
}

#[test]
fn error_rate_eq_8_matches_the_motion() {
    let target0 = Pose::new(2.0, 1.0, 0.4);
    let pursuer0 = Pose::new(0.5, -0.3, -0.2);
    let tt = Twist { v: 0.3, omega: 0.2 };
    let tp = Twist {
        v: 0.5,
        omega: -0.6,
    };
    let at = |t: f64| -> ErrorState {
        tracking_error(&integrate(target0, tt, t), &integrate(pursuer0, tp, t))
    };
    let (a, b) = (at(-FD_STEP), at(FD_STEP));
    let fd = ErrorState {
        x: (b.x - a.x) / (2.0 * FD_STEP),
        y: (b.y - a.y) / (2.0 * FD_STEP),
        theta: (b.theta - a.theta) / (2.0 * FD_STEP),
    };
    let rate = error_rate(&at(0.0), tt, tp);
    for (r, f) in [(rate.x, fd.x), (rate.y, fd.y), (rate.theta, fd.theta)] {
        assert!(close(r, f, FD_TOL), "eq. 8 {rate:?} vs difference {fd:?}");
    }
}
