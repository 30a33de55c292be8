//! Unit tests against a hand-written law with the generated modules' shape.

use crate::{
    linear_gain, tracking_error, Controller, Fallback, InputBounds, Pose, Source,
    UnicycleController, Velocity,
};

/// A hand-written module with exactly the items `INTERFACES.md` promises
/// (what `mpcgen` emits), so the macro is exercised independently of the
/// generated modules: u = −K x on the box |x_i| ≤ 1, saturated to
/// |u_i| ≤ 0.5 by the "partition" (two regions per input are not modelled:
/// region 0 only).
#[allow(dead_code)]
pub(crate) mod fake {
    pub type Real = f32;
    pub const N_X: usize = 3;
    pub const N_U: usize = 2;
    pub const N_REGIONS: usize = 1;
    pub const DEPTH: usize = 0;
    pub const X_MIN: [Real; N_X] = [-1.0, -1.0, -1.0];
    pub const X_MAX: [Real; N_X] = [1.0, 1.0, 1.0];
    pub const U_MIN: [Real; N_U] = [Real::NEG_INFINITY; N_U];
    pub const U_MAX: [Real; N_U] = [Real::INFINITY; N_U];
    pub const K: [[Real; N_X]; N_U] = [[2.0, 0.0, 0.0], [0.0, 3.0, 0.5]];
    pub struct Law;
    fn inside(x: &[Real; N_X]) -> bool {
        x.iter()
            .zip(X_MIN.iter().zip(X_MAX.iter()))
            .all(|(v, (lo, hi))| lo <= v && v <= hi)
    }
    pub fn control(x: &[Real; N_X]) -> Option<[Real; N_U]> {
        if !inside(x) {
            return None;
        }
        let mut u = [0.0; N_U];
        for (ui, row) in u.iter_mut().zip(K.iter()) {
            *ui = -row.iter().zip(x.iter()).map(|(k, v)| k * v).sum::<Real>();
        }
        Some(u)
    }
    pub fn region(x: &[Real; N_X]) -> Option<usize> {
        inside(x).then_some(0)
    }
}

crate::impl_control_law!(fake);

// The form for a module of another crate, over the same module: a module
// of its items with a `Law` of its own.
crate::impl_control_law!(mod wrapped = crate::tests::fake);

use fake::Law;

fn controller(fallback: Fallback<f32, 3, 2>) -> Controller<Law, 3, 2> {
    Controller::new(Law, InputBounds::symmetric([0.5, 2.0]).unwrap(), fallback)
}

#[test]
fn law_output_inside_the_box_and_saturation_flag() {
    let mut c = controller(Fallback::Zero);
    let out = c.step(&[0.1, 0.2, 0.0]);
    assert_eq!(out.source, Source::Law);
    assert_eq!(out.u, [-0.2, -0.6]);
    assert!(!out.saturated);
    let out = c.step(&[0.5, 0.9, 1.0]);
    assert_eq!(out.source, Source::Law);
    // −2·0.5 = −1 → −0.5; −(2.7 + 0.5) = −3.2 → −2.
    assert_eq!(out.u, [-0.5, -2.0]);
    assert!(out.saturated);
}

#[test]
fn fallback_zero_outside_the_box() {
    let mut c = controller(Fallback::Zero);
    c.step(&[0.1, 0.2, 0.0]);
    let out = c.step(&[1.5, 0.0, 0.0]);
    assert_eq!(
        (out.u, out.source, out.saturated),
        ([0.0, 0.0], Source::Zero, false)
    );
}

#[test]
fn fallback_hold_last_repeats_the_applied_input() {
    let mut c = controller(Fallback::HoldLast);
    // Before any input: zero, reported as such.
    let out = c.step(&[5.0, 0.0, 0.0]);
    assert_eq!((out.u, out.source), ([0.0, 0.0], Source::Zero));
    let applied = c.step(&[0.5, 0.9, 1.0]).u;
    let out = c.step(&[5.0, 0.0, 0.0]);
    assert_eq!((out.u, out.source), (applied, Source::HoldLast));
    // Still held on the next infeasible step, and for a NaN state.
    let out = c.step(&[f32::NAN, 0.0, 0.0]);
    assert_eq!((out.u, out.source), (applied, Source::HoldLast));
    c.reset();
    assert_eq!(c.step(&[5.0, 0.0, 0.0]).source, Source::Zero);
}

#[test]
fn fallback_linear_is_saturated_and_guards_nan() {
    let gain = [[0.1, 0.0, 0.0], [0.0, 1.0, 1.0]];
    let mut c = controller(Fallback::Linear { gain });
    let out = c.step(&[2.0, 1.5, 0.0]);
    assert_eq!(out.source, Source::Linear);
    // −0.1·2 = −0.2 (inside), −1.5 (inside |u| ≤ 2).
    assert_eq!(out.u, [-0.2, -1.5]);
    assert!(!out.saturated);
    let out = c.step(&[-10.0, 3.0, 3.0]);
    assert_eq!(
        (out.u, out.source, out.saturated),
        ([0.5, -2.0], Source::Linear, true)
    );
    let out = c.step(&[f32::INFINITY, 0.0, 0.0]);
    assert_eq!((out.u, out.source), ([0.0, 0.0], Source::Zero));
}

/// A state a few rounding steps outside the box gets the law at its
/// projection onto the box; one beyond the edge tolerance, a non-finite
/// one, or any state with the projection switched off gets the fallback.
#[test]
fn states_just_outside_the_box_are_projected_onto_it() {
    let mut c = controller(Fallback::Zero);
    // Four f32 rounding steps above the box's upper side 1 on axis 0 and
    // below its lower side -1 on axis 2.
    let above = f32::from_bits(1.0f32.to_bits() + 4);
    let below = -above;
    let x = [above, 0.25, below];
    assert_eq!(fake::control(&x), None, "the law itself has no input there");
    let inside = controller(Fallback::Zero).step(&[1.0, 0.25, -1.0]);
    assert_eq!(inside.source, Source::Law);
    let out = c.step(&x);
    assert_eq!((out.u, out.source), (inside.u, Source::Projected));
    // Beyond the tolerance (1e-5 of the width 2 on axis 0): the fallback.
    let far = 1.0 + 3.0 * (crate::EDGE_TOLERANCE as f32) * 2.0;
    assert_eq!(c.step(&[far, 0.25, 0.0]).source, Source::Zero);
    assert_eq!(c.step(&[f32::NAN, 0.25, 0.0]).source, Source::Zero);
    let mut off = controller(Fallback::Zero).with_edge_tolerance(0.0);
    assert_eq!(off.step(&x).source, Source::Zero);
}

#[test]
fn linear_gain_reads_back_the_law() {
    let k = linear_gain(&Law).unwrap();
    assert_eq!(k, fake::K);
}

#[test]
fn tracking_error_matches_eq_9_to_11() {
    let pursuer = Pose {
        x: 1.0_f64,
        y: 2.0,
        theta: 0.7,
    };
    let target = Pose {
        x: 1.5,
        y: 2.8,
        theta: 0.7 + 0.3 + 2.0 * core::f64::consts::PI,
    };
    let e = tracking_error(&target, &pursuer);
    let (dx, dy, th) = (0.5_f64, 0.8_f64, 0.7_f64);
    assert!((e[0] - (dx * th.cos() + dy * th.sin())).abs() < 1e-15);
    assert!((e[1] - (dy * th.cos() - dx * th.sin())).abs() < 1e-15);
    assert!((e[2] - 0.3).abs() < 1e-14);
    // Target straight ahead at distance d: e = (d, 0, 0).
    let ahead = Pose {
        x: 1.0 + 2.0 * th.cos(),
        y: 2.0 + 2.0 * th.sin(),
        theta: 0.7,
    };
    let e = tracking_error(&ahead, &pursuer);
    assert!((e[0] - 2.0).abs() < 1e-15 && e[1].abs() < 1e-15 && e[2] == 0.0);
}

#[test]
fn unicycle_feedforward_signs_and_robot_limits() {
    let robot = InputBounds::new([0.0, -1.0], [0.5, 1.0]).unwrap();
    let mut c = UnicycleController::new(Law, InputBounds::unbounded(), Fallback::Zero, robot);
    let vt = Velocity {
        v: 0.3_f32,
        omega: 0.1,
    };
    // e = (0.1, 0, 0.2): u = (−0.2, −0.1); v_p = 0.3 cos 0.2 + 0.2, ω_p = 0.1 + 0.1.
    let out = c.step_error(&[0.1, 0.0, 0.2], &vt);
    assert_eq!(out.source, Source::Law);
    assert!((out.command.v - (0.3 * 0.2_f32.cos() + 0.2)).abs() < 1e-6);
    assert!((out.command.omega - 0.2).abs() < 1e-6);
    assert!(!out.saturated);
    // A target far ahead and to the left: the law is infeasible; zero
    // fallback leaves the pure feedforward, clamped to ω ≤ 1.
    let fast = Velocity { v: 0.3, omega: 1.5 };
    let out = c.step_error(&[3.0, 0.0, 0.0], &fast);
    assert_eq!(out.source, Source::Zero);
    assert_eq!((out.command.v, out.command.omega), (0.3, 1.0));
    assert!(out.saturated);
    // Non-finite feedforward: stop (inside the limits).
    let out = c.step_error(
        &[0.1, 0.0, 0.0],
        &Velocity {
            v: f32::NAN,
            omega: 0.0,
        },
    );
    assert_eq!(out.source, Source::Stop);
    assert_eq!((out.command.v, out.command.omega), (0.0, 0.0));
}

/// A tiny deterministic generator (no dependency): 64-bit LCG, top bits.
struct Lcg(u64);
impl Lcg {
    fn next_f32(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        // Any bit pattern, so NaN, ±∞, subnormals and huge values all occur.
        f32::from_bits((self.0 >> 32) as u32)
    }
}

#[test]
fn any_input_gives_a_finite_command_within_the_limits() {
    let robot = InputBounds::new([-0.5, -1.0], [0.5, 1.0]).unwrap();
    let gain = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.5]];
    let mut rng = Lcg(7);
    for fallback in [
        Fallback::HoldLast,
        Fallback::Zero,
        Fallback::Linear { gain },
    ] {
        let mut c = UnicycleController::new(
            Law,
            InputBounds::symmetric([0.3, 1.0]).unwrap(),
            fallback,
            robot,
        );
        for _ in 0..20_000 {
            let mut v = [0.0_f32; 8];
            for (k, x) in v.iter_mut().enumerate() {
                // Half the draws small (inside the box), half arbitrary bits.
                let r = rng.next_f32();
                *x = if k % 2 == 0 && r.is_finite() {
                    r.clamp(-1.0, 1.0)
                } else {
                    r
                };
            }
            let out = c.step(
                &Pose {
                    x: v[0],
                    y: v[1],
                    theta: v[2],
                },
                &Velocity {
                    v: v[3],
                    omega: v[4],
                },
                &Pose {
                    x: v[5],
                    y: v[6],
                    theta: v[7],
                },
            );
            let cmd = [out.command.v, out.command.omega];
            assert!(cmd.iter().all(|x| x.is_finite()), "{v:?} -> {out:?}");
            assert!(robot.contains(&cmd), "{v:?} -> {out:?}");
            assert!(out.u.iter().all(|x| x.is_finite()), "{v:?} -> {out:?}");
        }
    }
}

#[test]
fn a_module_of_another_crate_gets_a_law_of_its_own() {
    use crate::ControlLaw;
    let x = [0.1, 0.2, 0.0];
    assert_eq!(wrapped::Law.control(&x), Law.control(&x));
    assert_eq!(wrapped::Law.region(&[2.0, 0.0, 0.0]), None);
    assert_eq!(<wrapped::Law as ControlLaw<3, 2>>::X_MAX, wrapped::X_MAX);
    assert_eq!(wrapped::K, fake::K);
}

/// θ = (x, u₋₁) of the fake law (1 state, 2 previous inputs): u0 = −2 x,
/// u1 = −3 u₋₁,0 − 0.5 u₋₁,1; each step's applied input, saturated,
/// becomes the next u₋₁.
#[test]
fn tracking_controller_carries_the_applied_input() {
    use crate::TrackingController;
    let mut c = TrackingController::<Law, 3, 2, 1, 0>::new(
        controller(Fallback::Zero),
        Some([0.2, 0.4]),
        [],
    )
    .expect("1 + 2 + 0 = 3");
    let out = c.step(&[0.1]);
    assert_eq!(out.source, Source::Law);
    assert!((out.u[0] + 0.2).abs() < 1e-6 && (out.u[1] + 0.8).abs() < 1e-6);
    assert_eq!(c.previous_input(), Some(&out.u));
    let out = c.step(&[0.1]);
    // u1 = −3(−0.2) − 0.5(−0.8) = 1.0.
    assert!((out.u[1] - 1.0).abs() < 1e-6);
    // Saturation (|u0| ≤ 0.5) acts before the input is carried.
    let out = c.step(&[0.9]);
    assert!(out.saturated && out.u[0] == -0.5);
    assert_eq!(c.previous_input().map(|u| u[0]), Some(-0.5));
}

/// θ = (x, r): the reference is the law's last two parameters.
#[test]
fn tracking_controller_places_the_reference_after_the_state() {
    use crate::TrackingController;
    let mut c =
        TrackingController::<Law, 3, 2, 1, 2>::new(controller(Fallback::Zero), None, [0.2, 0.4])
            .expect("1 + 0 + 2 = 3");
    assert_eq!(c.previous_input(), None);
    let out = c.step(&[0.1]);
    assert!(
        (out.u[1] + 0.8).abs() < 1e-6,
        "u1 = −3 r0 − 0.5 r1: {:?}",
        out.u
    );
    c.set_reference([0.0, 0.0]);
    assert!(c.step(&[0.1]).u[1].abs() < 1e-6);
    // A reference outside the law's box: the fallback acts.
    c.set_reference([5.0, 0.0]);
    assert_eq!(c.step(&[0.1]).source, Source::Zero);
}

#[test]
fn tracking_controller_refuses_parts_that_do_not_add_up() {
    use crate::{LayoutError, TrackingController};
    let err =
        TrackingController::<Law, 3, 2, 2, 0>::new(controller(Fallback::Zero), Some([0.0; 2]), [])
            .err();
    let expected = LayoutError {
        states: 2,
        previous_input: 2,
        reference: 0,
        parameters: 3,
    };
    assert_eq!(err, Some(expected));
    assert!(
        TrackingController::<Law, 3, 2, 3, 0>::new(controller(Fallback::Zero), None, []).is_ok()
    );
}
