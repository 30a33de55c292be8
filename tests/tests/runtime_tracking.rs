//! The shipped tracking controller (`specs/spring_tracking.json`: a damped
//! spring whose position follows a reference, with a Δu weight, R = 0,
//! rate bounds and soft velocity bounds) in closed loop through the
//! firmware API: `runtime::TrackingController` over the generated module,
//! the plant its own discretised model `A_D`, `B_D`.
//!
//! Independent checks: the steady state is offset-free (y = r, which with
//! R = 0 and an exact model the optimum reaches: the stage cost vanishes at
//! the equilibrium x = (r, 0), u = 2r, and only there); every applied Δu
//! stays within the rate bounds and every input within its bounds (the
//! spec's constraints, hard); the input is the law's at every step.

runtime::impl_control_law!(pub mod law = generated::spring_tracking);

use runtime::{input_bounds, Controller, Fallback, Source, TrackingController};

/// |y − r| at the end of a setpoint step: far below the law's 1e-6
/// tolerance, since the loop converges geometrically to the equilibrium.
const OFFSET_TOL: f64 = 1e-7;

/// Round-off allowed on a rate bound: Δu is a difference of two inputs of
/// magnitude ≤ 1, each exact to ~1e-15.
const RATE_TOL: f64 = 1e-12;

type Tracking =
    TrackingController<law::Law, { law::N_X }, { law::N_U }, { law::N_STATES }, { law::N_REF }>;

fn step_plant(x: &[f64; 2], u: f64) -> [f64; 2] {
    let (a, b) = (law::A_D, law::B_D);
    [
        a[0][0] * x[0] + a[0][1] * x[1] + b[0][0] * u,
        a[1][0] * x[0] + a[1][1] * x[1] + b[1][0] * u,
    ]
}

#[test]
fn layout_is_state_previous_input_reference() {
    assert_eq!((law::N_STATES, law::N_PREV, law::N_REF), (2, 1, 1));
    assert_eq!(law::N_X, law::N_STATES + law::N_PREV + law::N_REF);
    // control_parts assembles θ as control() reads it.
    let (x, u_prev, r) = ([0.1, -0.2], [0.3], [0.25]);
    assert_eq!(
        law::control_parts(&x, &u_prev, &r),
        law::control(&[0.1, -0.2, 0.3, 0.25])
    );
}

#[test]
fn setpoint_steps_are_tracked_without_offset_within_the_rate_bounds() {
    let bounds = input_bounds::<law::Law, { law::N_X }, { law::N_U }>().expect("finite bounds");
    let inner = Controller::new(law::Law, bounds, Fallback::HoldLast);
    let mut c = Tracking::new(inner, Some([0.0]), [0.3]).expect("parts add up");
    let (du_min, du_max) = (-0.2, 0.2);
    let mut x = [0.0, 0.0];
    let mut u_prev = 0.0;
    for (setpoint, steps) in [(0.3, 250), (-0.35, 250), (0.0, 250)] {
        c.set_reference([setpoint]);
        for k in 0..steps {
            let out = c.step(&x);
            assert_eq!(
                out.source,
                Source::Law,
                "r = {setpoint}, step {k}: x = {x:?}"
            );
            let u = out.u[0];
            assert!((law::U_MIN[0]..=law::U_MAX[0]).contains(&u));
            let du = u - u_prev;
            assert!(
                du >= du_min - RATE_TOL && du <= du_max + RATE_TOL,
                "r = {setpoint}, step {k}: Δu = {du}"
            );
            assert_eq!(c.previous_input(), Some(&[u]));
            u_prev = u;
            x = step_plant(&x, u);
        }
        assert!(
            (x[0] - setpoint).abs() < OFFSET_TOL && x[1].abs() < OFFSET_TOL,
            "r = {setpoint}: x = {x:?}"
        );
        // The equilibrium input of ẍ = −2x − 0.5ẋ + u at x = r.
        assert!((u_prev - 2.0 * setpoint).abs() < 1e-5, "u = {u_prev}");
    }
}
