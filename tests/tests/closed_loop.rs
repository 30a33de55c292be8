//! Closed loops x⁺ = A x + B u through the runtime controller, for every
//! generated module with a model: constraints never violated, the state
//! converges, and the explicit MPC's closed-loop cost equals the online
//! MPC's; DLQR laws meet the Riccati cost identity. Plus the nonlinear
//! unicycle (eq. 6-8) tracking a moving target through `UnicycleController`.

use conformance::closed_loop::{explicit, online, Plant};
use conformance::reference::Reference;
use conformance::sample;
use conformance::tol::{CONSTRAINT_TOL, CONVERGED_FRACTION, F32_COST_TOL, F64_COST_TOL};
use conformance::{load, riccati};
use nalgebra::DVector;
use runtime::{ControlLaw, Scalar};

/// Initial states drawn per module.
const INITIAL_STATES: usize = 40;

/// Reference trajectories must stay this fraction of the box width inside
/// every face, so the explicit loop (whose f32 inputs differ by up to
/// `F32_LAW_TOL` of the range) cannot leave the box where the reference
/// stays in.
const BOX_MARGIN: f64 = 1e-3;

/// Simulated steps of an MPC loop (each step of the online loop is a QP).
const MPC_STEPS: usize = 150;

/// Simulated steps of a DLQR loop (R = 2000 at ts = 0.1 s is slow; no QP
/// per step, so long runs are cheap).
const DLQR_STEPS: usize = 600;

fn x_quad(p: &nalgebra::DMatrix<f64>, x: &[f64]) -> f64 {
    let x = DVector::from_column_slice(x);
    (x.transpose() * p * &x)[0]
}

fn check<L, R, const NX: usize, const NU: usize>(make: impl Fn() -> L, name: &str)
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let problem = load(name);
    let Some(plant) = Plant::of(&problem) else {
        eprintln!("{name}: raw mpQP spec, no model to close the loop on");
        return;
    };
    if !problem.spec.parameters().is_state_only() {
        // θ holds a previous input or a reference: the regulation loop
        // below does not apply; `runtime_tracking.rs` and `formulations.rs`
        // close the loop on these laws.
        eprintln!("{name}: θ = (x, u_prev, r), closed in runtime_tracking.rs");
        return;
    }
    let reference = Reference::of(&problem).unwrap_or_else(|e| panic!("{name}: {e}"));
    let f64_law = core::mem::size_of::<R>() == 8;
    let (lo, hi) = (&problem.spec.region.lo, &problem.spec.region.hi);
    let half_width = lo
        .iter()
        .zip(hi)
        .map(|(l, h)| 0.5 * (h - l))
        .fold(f64::INFINITY, f64::min);
    let p_lqr = riccati::dare(&plant.a, &plant.b, &plant.q, &plant.r)
        .expect("riccati")
        .0;
    // Starts in the central half of the box, kept when the reference closed
    // loop stays feasible and inside the box (the explicit law's domain:
    // outside it the runtime's fallback acts, which `runtime_fallback.rs`
    // tests).
    let (clo, chi): (Vec<f64>, Vec<f64>) = lo
        .iter()
        .zip(hi)
        .map(|(l, h)| {
            let (c, r) = (0.5 * (l + h), 0.25 * (h - l));
            (c - r, c + r)
        })
        .unzip();
    let candidates = sample::random(&clo, &chi, INITIAL_STATES, sample::SEED ^ 0xc1);
    let steps = if problem.is_dlqr() {
        DLQR_STEPS
    } else {
        MPC_STEPS
    };
    let tol = if f64_law { F64_COST_TOL } else { F32_COST_TOL };
    let (mut kept, mut worst_cost, mut worst_identity, mut worst_final) =
        (0, 0.0_f64, 0.0_f64, 0.0_f64);
    for x0 in &candidates {
        let x0: Vec<f64> = x0.iter().map(|v| R::from_f64(*v).to_f64()).collect();
        let Some(onl) = online(&reference, &plant, &x0, steps).expect("online") else {
            continue; // not recursively feasible online: not a question about the law
        };
        if !onl.inside(lo, hi, BOX_MARGIN) {
            continue;
        }
        kept += 1;
        let exp = explicit(make(), &plant, &x0, steps);
        assert_eq!(exp.fallback_steps, 0, "{name}: fallback used from {x0:?}");
        for u in &exp.inputs {
            assert!(
                plant.input_violation(u) <= CONSTRAINT_TOL,
                "{name}: u = {u:?} from {x0:?}"
            );
        }
        for x in &exp.states[1..] {
            assert!(
                plant.state_violation(x) <= CONSTRAINT_TOL,
                "{name}: x = {x:?} from {x0:?}"
            );
        }
        let fin = exp.final_norm() / half_width;
        worst_final = worst_final.max(fin);
        assert!(
            fin <= CONVERGED_FRACTION,
            "{name}: |x_T| = {fin:e} of the box from {x0:?}"
        );
        let rel = (exp.cost - onl.cost).abs() / onl.cost.max(1.0);
        worst_cost = worst_cost.max(rel);
        assert!(
            rel <= tol,
            "{name}: closed-loop cost differs by {rel:e} (relative) from {x0:?}"
        );
        if problem.is_dlqr() {
            // Σ_{k<T}(xᵀQx + uᵀRu) + x_TᵀPx_T = x_0ᵀPx_0 + Σ (u + Kx)ᵀ(R + BᵀPB)(u + Kx):
            // the law's deviation from −Kx enters quadratically.
            let tail = x_quad(&p_lqr, exp.states.last().expect("states"));
            let j0 = x_quad(&p_lqr, &x0);
            let identity = (exp.cost + tail - j0).abs() / j0.max(1.0);
            worst_identity = worst_identity.max(identity);
            assert!(
                identity <= tol,
                "{name}: Riccati cost identity off by {identity:e}"
            );
        }
    }
    eprintln!(
        "{name}: {kept}/{} initial states kept, worst relative cost difference {worst_cost:.3e}, \
         Riccati identity {worst_identity:.3e}, worst final |x|/half-width {worst_final:.3e}",
        candidates.len()
    );
    assert!(
        kept * 2 >= candidates.len(),
        "{name}: only {kept} recursively feasible starts"
    );
}

macro_rules! closed_loop_test {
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

generated::for_each_module!(closed_loop_test);

mod unicycle {
    //! The nonlinear kinematics of eq. 6-7, both robots integrated exactly
    //! over each sampling period, the pursuer driven by the runtime's
    //! `UnicycleController` (eq. 9-11 error, feedforward, limits).

    use super::*;
    use runtime::{Fallback, InputBounds, Pose, Source, UnicycleController, Velocity};

    /// Steps of 0.1 s (the specs' ts): 40 s of driving.
    const STEPS: usize = 400;
    /// Tracking error (m, rad) accepted at the end: the loop is
    /// exponentially stable, so the error is at round-off long before.
    const FINAL_ERROR: f64 = 1e-4;

    /// Exact unicycle motion over `dt` at constant (v, ω).
    fn drive(p: &Pose<f64>, v: f64, w: f64, dt: f64) -> Pose<f64> {
        let th = p.theta + w * dt;
        if w.abs() < 1e-12 {
            Pose {
                x: p.x + v * dt * p.theta.cos(),
                y: p.y + v * dt * p.theta.sin(),
                theta: th,
            }
        } else {
            Pose {
                x: p.x + v / w * (th.sin() - p.theta.sin()),
                y: p.y - v / w * (th.cos() - p.theta.cos()),
                theta: th,
            }
        }
    }

    fn track<L>(law: L, name: &str, omega_t: f64, start: Pose<f64>)
    where
        L: ControlLaw<3, 2, Real = f32>,
    {
        let problem = load(name);
        let ts = match &problem.spec.formulation {
            mpcgen::spec::Formulation::Mpc(m) => match &m.model {
                mpcgen::spec::ModelSpec::UnicycleError { ts, .. } => *ts,
                other => panic!("{name}: not a unicycle model: {other:?}"),
            },
            _ => panic!("{name}: not an MPC spec"),
        };
        let plant = Plant::of(&problem).expect("model");
        let input = conformance::closed_loop::runtime_bounds::<f32, 2>(&plant);
        let robot = InputBounds::new([-0.8, -2.0], [0.8, 2.0]).expect("limits");
        let mut ctl = UnicycleController::new(law, input, Fallback::Zero, robot);
        let v_t = 0.3; // the specs' v_ref
        let mut target = Pose {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        };
        let mut pursuer = start;
        let mut last = f64::INFINITY;
        for k in 0..STEPS {
            let t32 = Pose {
                x: target.x as f32,
                y: target.y as f32,
                theta: target.theta as f32,
            };
            let p32 = Pose {
                x: pursuer.x as f32,
                y: pursuer.y as f32,
                theta: pursuer.theta as f32,
            };
            let out = ctl.step(
                &t32,
                &Velocity {
                    v: v_t as f32,
                    omega: omega_t as f32,
                },
                &p32,
            );
            assert_eq!(
                out.source,
                Source::Law,
                "{name}: step {k}, error {:?}",
                out.error
            );
            assert!(ctl
                .robot_limits()
                .contains(&[out.command.v, out.command.omega]));
            pursuer = drive(&pursuer, out.command.v as f64, out.command.omega as f64, ts);
            target = drive(&target, v_t, omega_t, ts);
            last = out
                .error
                .iter()
                .fold(0.0_f64, |m, e| m.max((*e as f64).abs()));
        }
        eprintln!("{name}: ω_t = {omega_t}: final tracking error {last:.3e}");
        assert!(
            last <= FINAL_ERROR,
            "{name}: ω_t = {omega_t}: error {last:e} after {STEPS} steps"
        );
    }

    const START: Pose<f64> = Pose {
        x: -0.4,
        y: 0.3,
        theta: -0.5,
    };

    #[test]
    fn explicit_mpc_tracks_a_straight_target() {
        track(
            conformance::laws::unicycle_paper::Law,
            "unicycle_paper",
            0.0,
            START,
        );
    }

    #[test]
    fn explicit_mpc_tracks_a_turning_target() {
        track(
            conformance::laws::unicycle_paper::Law,
            "unicycle_paper",
            0.2,
            START,
        );
    }

    #[test]
    fn dlqr_tracks_a_turning_target() {
        track(
            conformance::laws::unicycle_dlqr::Law,
            "unicycle_dlqr",
            0.2,
            START,
        );
    }
}

mod plant {
    //! The discrete model the loops (and the reference) run on, against an
    //! independent discretisation.

    use conformance::{load, spec_names, zoh};
    use mpcgen::spec::{Formulation, ModelSpec};
    use nalgebra::DMatrix;

    /// ZOH of `mpcgen` (nalgebra's Padé `exp`) against the Taylor
    /// scaling-and-squaring here, relative to max(1, |entry|): both are
    /// accurate to a few ulp of the exponential's norm.
    const ZOH_TOL: f64 = 1e-12;

    #[test]
    fn discrete_models_match_an_independent_zero_order_hold() {
        let mut checked = 0;
        for name in spec_names() {
            let problem = load(&name);
            let Formulation::Mpc(m) = &problem.spec.formulation else {
                continue;
            };
            let model = problem.model().expect("model");
            let (a, b, ts) = match &m.model {
                ModelSpec::Discrete { a, b } => (a.clone(), b.clone(), None),
                ModelSpec::Continuous { a, b, ts } => (a.clone(), b.clone(), Some(*ts)),
                ModelSpec::UnicycleError { v_ref, w_ref, ts } => {
                    // SPEC-FORMAT.md: A = [[0, w, 0], [−w, 0, v], [0, 0, 0]],
                    // B = [[1, 0], [0, 0], [0, 1]].
                    let a = DMatrix::from_row_slice(
                        3,
                        3,
                        &[0.0, *w_ref, 0.0, -w_ref, 0.0, *v_ref, 0.0, 0.0, 0.0],
                    );
                    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
                    (a, b, Some(*ts))
                }
            };
            let (ad, bd) = match ts {
                Some(ts) => zoh::zoh(&a, &b, ts),
                None => (a, b),
            };
            let err = (&ad - &model.a).amax().max((&bd - &model.b).amax());
            assert!(
                err <= ZOH_TOL * ad.amax().max(1.0),
                "{name}: model differs by {err:e}"
            );
            checked += 1;
        }
        assert!(checked > 0);
    }

    #[test]
    fn unicycle_model_at_w_zero_matches_the_closed_form() {
        // w = 0: A_c² = 0, so A = I + T A_c, B = T B_c + T²/2 A_c B_c:
        // A = [[1, 0, 0], [0, 1, vT], [0, 0, 1]], B = [[T, 0], [0, vT²/2], [0, T]].
        let problem = load("unicycle_paper");
        let model = problem.model().expect("model");
        let Formulation::Mpc(m) = &problem.spec.formulation else {
            panic!("not an MPC spec")
        };
        let ModelSpec::UnicycleError {
            v_ref: v,
            w_ref,
            ts: t,
        } = m.model
        else {
            panic!("not a unicycle model")
        };
        assert_eq!(w_ref, 0.0, "the closed form below is for w = 0");
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, v * t, 0.0, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(3, 2, &[t, 0.0, 0.0, v * t * t / 2.0, 0.0, t]);
        assert!((&a - &model.a).amax() < 1e-15, "A = {}", model.a);
        assert!((&b - &model.b).amax() < 1e-15, "B = {}", model.b);
    }
}
