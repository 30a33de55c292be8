//! The runtime's fallbacks, each forced with the real generated modules:
//! states outside the region box, inside the box but outside the feasible
//! set, and non-finite states.

use conformance::closed_loop::Plant;
use conformance::{load, riccati};
use runtime::{
    linear_gain, ControlLaw, Controller, Fallback, InputBounds, Scalar, Source, UnicycleController,
    Velocity,
};

/// A point outside the region box: one past the upper corner on every axis.
fn outside<L, R, const NX: usize, const NU: usize>() -> [R; NX]
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let mut x = L::X_MAX;
    for (xi, lo) in x.iter_mut().zip(L::X_MIN.iter()) {
        *xi = *xi + (*xi - *lo);
    }
    x
}

/// A point where the law is feasible: the origin (every shipped spec
/// regulates to 0, so 0 is inside the box and feasible).
fn origin<R: Scalar, const NX: usize>() -> [R; NX] {
    [R::ZERO; NX]
}

/// Each fallback forced outside the box of module `name`.
fn check<L, R, const NX: usize, const NU: usize>(make: impl Fn() -> L, name: &str)
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let far = outside::<L, R, NX, NU>();
    assert!(
        make().control(&far).is_none(),
        "{name}: law feasible outside its box"
    );
    // A feasible point near the origin with a non-zero input.
    let mut near = origin::<R, NX>();
    near[0] = L::X_MAX[0] * R::from_f64(0.25);
    let u_near = make()
        .control(&near)
        .unwrap_or_else(|| panic!("{name}: infeasible near 0"));
    let unbounded = InputBounds::<R, NU>::unbounded();

    // Zero.
    let mut c = Controller::new(make(), unbounded, Fallback::Zero);
    assert_eq!(c.step(&near).source, Source::Law);
    let out = c.step(&far);
    assert_eq!((out.u, out.source), ([R::ZERO; NU], Source::Zero), "{name}");

    // Hold last: the input applied at `near`, also for a NaN state.
    let mut c = Controller::new(make(), unbounded, Fallback::HoldLast);
    let first = c.step(&far);
    assert_eq!(first.source, Source::Zero, "{name}: nothing to hold yet");
    assert_eq!(c.step(&near).u, u_near);
    let out = c.step(&far);
    assert_eq!((out.u, out.source), (u_near, Source::HoldLast), "{name}");
    let mut nan = near;
    nan[NX - 1] = R::NAN;
    assert_eq!(c.step(&nan).source, Source::HoldLast, "{name}");

    // Saturated linear law: u = sat(−K x) with K = I-like unit gains on
    // the first min(NX, NU) states, limits at ±0.5·|X_MAX|.
    let mut gain = [[R::ZERO; NX]; NU];
    for (i, row) in gain.iter_mut().enumerate() {
        row[i % NX] = R::ONE;
    }
    let mut limit = [R::ONE; NU];
    for (i, l) in limit.iter_mut().enumerate() {
        *l = R::from_f64(0.5 * L::X_MAX[i % NX].to_f64().abs());
    }
    let bounds = InputBounds::symmetric(limit).expect("limits");
    let mut c = Controller::new(make(), bounds, Fallback::Linear { gain });
    let out = c.step(&far);
    assert_eq!(out.source, Source::Linear, "{name}");
    for (i, (u, l)) in out.u.iter().zip(limit.iter()).enumerate() {
        // far_i = 2·X_MAX − X_MIN > X_MAX ≥ 0.5·|X_MAX|: saturates at −limit.
        assert_eq!(*u, -*l, "{name}: entry {i}");
    }
    assert!(out.saturated);
    assert_eq!(
        c.step(&nan).source,
        Source::Zero,
        "{name}: linear law at NaN"
    );
}

macro_rules! fallback_test {
    ($name:ident) => {
        #[test]
        fn $name() {
            check::<_, _, { generated::$name::N_X }, { generated::$name::N_U }>(
                || conformance::laws::$name::Law,
                stringify!($name),
            );
        }
    };
}

generated::for_each_module!(fallback_test);

/// DLQR gain K read back from the f32 module against the independent
/// Riccati iteration, relative to max |K|: the module's table entries are
/// K rounded to f32 (ε = 6e-8 relative) and the read-back divides an f32
/// difference by the probe step, so a few ε.
const READ_BACK_TOL: f64 = 1e-6;

#[test]
fn dlqr_module_gain_reads_back_as_the_riccati_gain() {
    let problem = load("unicycle_dlqr");
    let plant = Plant::of(&problem).expect("model");
    let (_, k) = riccati::dare(&plant.a, &plant.b, &plant.q, &plant.r).expect("riccati");
    let read = linear_gain(&conformance::laws::unicycle_dlqr::Law).expect("one-region linear law");
    let scale = k.amax();
    for i in 0..2 {
        for j in 0..3 {
            let d = (read[i][j] as f64 - k[(i, j)]).abs();
            assert!(
                d <= READ_BACK_TOL * scale,
                "K[{i}][{j}] = {} vs {}",
                read[i][j],
                k[(i, j)]
            );
        }
    }
    // Not a one-region law: refused.
    assert!(linear_gain(&conformance::laws::unicycle_paper::Law).is_none());
}

#[test]
fn explicit_mpc_falls_back_to_saturated_dlqr_outside_its_box() {
    let gain = linear_gain(&conformance::laws::unicycle_dlqr::Law).expect("dlqr gain");
    let problem = load("unicycle_paper");
    let plant = Plant::of(&problem).expect("model");
    let input = conformance::closed_loop::runtime_bounds::<f32, 2>(&plant);
    let mut c = Controller::new(
        conformance::laws::unicycle_paper::Law,
        input,
        Fallback::Linear { gain },
    );
    // 3 m ahead: outside the ±1 m box.
    let e = [3.0_f32, 0.2, 0.1];
    let out = c.step(&e);
    assert_eq!(out.source, Source::Linear);
    for (i, row) in gain.iter().enumerate() {
        let kx: f32 = row.iter().zip(&e).map(|(k, x)| k * x).sum();
        let want = (-kx).clamp(input.min()[i], input.max()[i]);
        assert_eq!(out.u[i], want, "entry {i}");
    }
}

#[test]
fn state_constrained_module_falls_back_inside_its_box() {
    // double_integrator: |x_i| ≤ 5 at k ≥ 1, |u| ≤ 1, box ±5. At x = (5, 5)
    // the position grows past 5 whatever u does: infeasible inside the box.
    let x = [5.0, 5.0];
    assert!(generated::double_integrator::control(&x).is_none());
    let mut c = Controller::new(
        conformance::laws::double_integrator::Law,
        InputBounds::symmetric([1.0]).expect("limits"),
        Fallback::HoldLast,
    );
    let applied = c.step(&[1.0, 0.0]);
    assert_eq!(applied.source, Source::Law);
    let out = c.step(&x);
    assert_eq!((out.u, out.source), (applied.u, Source::HoldLast));
}

#[test]
fn unicycle_controller_stops_on_non_finite_feedforward() {
    let robot = InputBounds::new([-0.5, -1.0], [0.5, 1.0]).expect("limits");
    let mut c = UnicycleController::new(
        conformance::laws::unicycle_paper::Law,
        InputBounds::unbounded(),
        Fallback::Zero,
        robot,
    );
    let out = c.step_error(
        &[0.1, 0.0, 0.0],
        &Velocity {
            v: 0.3,
            omega: f32::NAN,
        },
    );
    assert_eq!(out.source, Source::Stop);
    assert_eq!((out.command.v, out.command.omega), (0.0, 0.0));
    // Outside the box with zero fallback: pure feedforward v_t cos θ_e.
    let out = c.step_error(&[2.0, 0.0, 0.5], &Velocity { v: 0.3, omega: 0.1 });
    assert_eq!(out.source, Source::Zero);
    assert!((out.command.v - 0.3 * 0.5_f32.cos()).abs() < 1e-6);
    assert_eq!(out.command.omega, 0.1);
}
