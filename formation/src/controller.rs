//! Local controllers: from a pursuer's error state and feedforward to the
//! twist it commands.
//!
//! The controllers work on the unicycle error model (`SPEC-FORMAT.md`,
//! paper eq. 8): input u = (u_v, u_ω), applied as v_p = v_t cos θ_e − u_v,
//! ω_p = ω_t − u_ω. The real controllers are the generated explicit MPC
//! (eq. 30-31) and DLQR (eq. 28-29) behind the `runtime` crate's
//! [`runtime::UnicycleController`] ([`RuntimeController`]);
//! [`LinearFeedback`] is a plain f64 u = −K e used as a reference in tests.

use std::fmt;
use std::str::FromStr;

use crate::platoon::PlatoonParams;
use crate::robot::{RobotParams, Twist};
use crate::tracking::ErrorState;

/// Which rule produced a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandSource {
    /// The control law (the explicit law, or the linear gain).
    Law,
    /// A fallback of the runtime (the state was outside the law's feasible set).
    Fallback,
    /// The command could not be computed (non-finite input): stop.
    Stop,
}

/// One step's result of a local controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// The twist (v_p, ω_p) commanded to the robot, within the controller's limits.
    pub command: Twist,
    /// The error-model input u = (u_v, u_ω) that was applied.
    pub u: [f64; 2],
    /// Whether the input was at or clipped by an input limit, or a velocity
    /// limit changed the command.
    pub saturated: bool,
    /// Which rule produced the command.
    pub source: CommandSource,
}

/// A pursuer's local controller.
pub trait LocalController {
    /// The command for error state `error` (eq. 9-11 / 18-27) with the
    /// neighbours' feedforward `feedforward` (v_t, ω_t).
    fn control(&mut self, error: &ErrorState, feedforward: Twist) -> ControlOutput;
}

/// The twist v_p = v_t cos θ_e − u_v, ω_p = ω_t − u_ω of the error model.
pub fn apply_error_input(error: &ErrorState, feedforward: Twist, u: [f64; 2]) -> Twist {
    Twist {
        v: feedforward.v * error.theta.cos() - u[0],
        omega: feedforward.omega - u[1],
    }
}

/// Time headway of the tuned platoons, s: one sampling period of the
/// shipped controllers (the generated module's `TS`, the spec's `ts`).
pub const TUNED_TIME_HEADWAY: f64 = generated::unicycle_paper::TS;

// Both shipped controllers sample at the same period.
const _: () = assert!(generated::unicycle_paper::TS == generated::unicycle_dlqr::TS);

/// The local controllers that the generated modules provide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LocalControllerKind {
    /// Explicit MPC (`empc`), `generated::unicycle_paper` (eq. 30-31).
    Mpc,
    /// DLQR as a one-region explicit law, `generated::unicycle_dlqr` (eq. 28-29).
    Dlqr,
}

impl LocalControllerKind {
    /// Both kinds, in report order.
    pub const ALL: [LocalControllerKind; 2] = [LocalControllerKind::Mpc, LocalControllerKind::Dlqr];

    /// The platoon parameters tuned for this controller at spacing `d`:
    /// for both, K1 = 0 (keep distance to the robot in front, eq. 19, for
    /// every pursuer), a time headway of one sampling period, h = 0.1 s
    /// ([`PlatoonParams::time_headway`]: the spacing is d at 0.3 m/s and 3 cm
    /// less at standstill), and no speed filter.
    ///
    /// Why (README, "Tuning" and "String stability", has the figures):
    ///
    /// * The neighbours' speeds arrive one step late, and feeding a
    ///   one-step-old speed forward makes the speed transfer from robot to
    ///   robot exceed 1 at some frequency, so speed changes grow along the
    ///   platoon (for the explicit MPC, whose x loop is nearly deadbeat, to
    ///   collisions without a speed filter). The headway h = 0.1 s cancels
    ///   the delayed feedforward for the explicit MPC (K_x·h ≈ 1 keeps the
    ///   transfer at most 1) and removes the growth for the DLQR.
    /// * K1 > 0 adds the robot behind to each pursuer's error, which enlarges
    ///   the peak errors (for the explicit MPC with many commands clipped);
    ///   at K1 = 1 only the last robot holds d and x_e cannot see a uniform
    ///   spacing error, so the spacing drifts while x_e stays small.
    pub fn platoon_params(self, spacing: f64) -> PlatoonParams {
        PlatoonParams {
            spacing,
            k1: 0.0,
            time_headway: TUNED_TIME_HEADWAY,
            ..PlatoonParams::default()
        }
    }

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            LocalControllerKind::Mpc => "empc",
            LocalControllerKind::Dlqr => "dlqr",
        }
    }
}

impl fmt::Display for LocalControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LocalControllerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "empc" => Ok(LocalControllerKind::Mpc),
            "dlqr" => Ok(LocalControllerKind::Dlqr),
            _ => Err(format!("unknown controller '{s}' (expected empc or dlqr)")),
        }
    }
}

/// The largest twist a robot can reach: (r Ω_max, r Ω_max / b), the corners
/// of the box that the runtime clamps (v_p, ω_p) to; the wheel limit itself
/// is applied by [`RobotParams::saturate`].
pub fn twist_limits(robot: &RobotParams) -> Twist {
    let v = robot.wheel_radius * robot.max_wheel_speed;
    Twist {
        v,
        omega: v / robot.half_axle,
    }
}

/// u = sat(−K e) in f64 with symmetric input limits: a reference controller
/// for tests of the platoon loop independent of the generated code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearFeedback {
    /// K, rows u_v and u_ω.
    pub gain: [[f64; 3]; 2],
    /// `|u_v| ≤ limit[0]`, `|u_ω| ≤ limit[1]`.
    pub limit: [f64; 2],
}

impl LocalController for LinearFeedback {
    fn control(&mut self, error: &ErrorState, feedforward: Twist) -> ControlOutput {
        let e = error.to_array();
        let mut saturated = false;
        let mut u = [0.0; 2];
        for ((ui, row), limit) in u.iter_mut().zip(&self.gain).zip(self.limit) {
            let raw = -(row[0] * e[0] + row[1] * e[1] + row[2] * e[2]);
            *ui = raw.clamp(-limit, limit);
            saturated |= *ui != raw;
        }
        let command = apply_error_input(error, feedforward, u);
        let source = if command.v.is_finite() && command.omega.is_finite() {
            CommandSource::Law
        } else {
            CommandSource::Stop
        };
        ControlOutput {
            command,
            u,
            saturated,
            source,
        }
    }
}

/// Input limits of the explicit MPC, |u_v| ≤ 0.3 m/s, |u_ω| ≤ 1 rad/s: the
/// generated module's `U_MAX` (the symmetric `constraints` of
/// `specs/unicycle_paper.json`). [`RuntimeController`] reads the bounds of
/// its law itself; this names them for reports and tests.
pub const EMPC_INPUT_LIMITS: [f32; 2] = generated::unicycle_paper::U_MAX;

/// A generated explicit law (MPC or DLQR) behind the runtime's
/// [`runtime::UnicycleController`]: the law evaluates in its own scalar type
/// (f32 for the shipped specs), with the runtime's input saturation, its
/// fallback outside the law's box, and the robot's velocity limits.
#[derive(Clone)]
pub struct RuntimeController<L>
where
    L: runtime::ControlLaw<3, 2, Real = f32>,
{
    inner: runtime::UnicycleController<L>,
    input: runtime::InputBounds<f32, 2>,
}

/// Relative distance to an input bound within which an input of the law
/// counts as at the bound (an explicit MPC's saturated regions give the
/// bound exactly, up to f32 rounding of its tables).
const AT_BOUND: f32 = 1e-5;

impl<L> RuntimeController<L>
where
    L: runtime::ControlLaw<3, 2, Real = f32>,
{
    /// Wraps `law` with its own input limits (the module's `U_MIN` and
    /// `U_MAX`: the spec's, infinite where it has none), `fallback`, and the
    /// robot's twist limits. A step counts as saturated when the runtime
    /// clamped the input or the command, or the law's input is at one of
    /// its bounds.
    pub fn new(
        law: L,
        fallback: runtime::Fallback<f32, 3, 2>,
        robot: &RobotParams,
    ) -> Result<Self, crate::FormationError> {
        let limits = twist_limits(robot);
        let bad = |e: runtime::InputBoundsError| {
            crate::FormationError::Config(format!("controller limits: {e}"))
        };
        let input = runtime::input_bounds::<L, 3, 2>().map_err(bad)?;
        let robot =
            runtime::InputBounds::symmetric([limits.v as f32, limits.omega as f32]).map_err(bad)?;
        Ok(Self {
            inner: runtime::UnicycleController::new(law, input, fallback, robot),
            input,
        })
    }
}

impl<L> LocalController for RuntimeController<L>
where
    L: runtime::ControlLaw<3, 2, Real = f32>,
{
    fn control(&mut self, error: &ErrorState, feedforward: Twist) -> ControlOutput {
        let e = [error.x as f32, error.y as f32, error.theta as f32];
        let ff = runtime::Velocity {
            v: feedforward.v as f32,
            omega: feedforward.omega as f32,
        };
        let out = self.inner.step_error(&e, &ff);
        let source = match out.source {
            // The law at the state projected onto its box (the state had
            // left the box by rounding): the law's own input.
            runtime::Source::Law | runtime::Source::Projected => CommandSource::Law,
            runtime::Source::Stop => CommandSource::Stop,
            _ => CommandSource::Fallback,
        };
        ControlOutput {
            command: Twist {
                v: f64::from(out.command.v),
                omega: f64::from(out.command.omega),
            },
            u: [f64::from(out.u[0]), f64::from(out.u[1])],
            // Clamped by the runtime, or the law itself at an input bound.
            saturated: out.saturated
                || out
                    .u
                    .iter()
                    .zip(self.input.min().iter().zip(self.input.max()))
                    .any(|(u, (lo, hi))| {
                        (lo.is_finite() && *u <= lo + AT_BOUND * lo.abs())
                            || (hi.is_finite() && *u >= hi - AT_BOUND * hi.abs())
                    }),
            source,
        }
    }
}
/// The local controller of a [`LocalControllerKind`]: the generated module behind
/// the runtime, with the DLQR gain (eq. 15, read back from
/// `generated::unicycle_dlqr` by [`runtime::linear_gain`]) as the saturated
/// linear fallback outside the law's box.
#[derive(Clone)]
pub enum GeneratedController {
    /// `generated::unicycle_paper` (explicit MPC, eq. 30-31).
    Mpc(RuntimeController<crate::laws::unicycle_paper::Law>),
    /// `generated::unicycle_dlqr` (DLQR, eq. 28-29), unbounded input; the
    /// robot's limits still apply.
    Dlqr(RuntimeController<crate::laws::unicycle_dlqr::Law>),
}

impl GeneratedController {
    /// The controller of `kind` for a robot with `robot`'s limits.
    pub fn new(
        kind: LocalControllerKind,
        robot: &RobotParams,
    ) -> Result<Self, crate::FormationError> {
        let gain = runtime::linear_gain(&crate::laws::unicycle_dlqr::Law).ok_or_else(|| {
            crate::FormationError::Config(
                "generated::unicycle_dlqr is not a one-region linear law u = -K x".into(),
            )
        })?;
        let fallback = runtime::Fallback::Linear { gain };
        Ok(match kind {
            LocalControllerKind::Mpc => GeneratedController::Mpc(RuntimeController::new(
                crate::laws::unicycle_paper::Law,
                fallback,
                robot,
            )?),
            LocalControllerKind::Dlqr => GeneratedController::Dlqr(RuntimeController::new(
                crate::laws::unicycle_dlqr::Law,
                fallback,
                robot,
            )?),
        })
    }
}

impl LocalController for GeneratedController {
    fn control(&mut self, error: &ErrorState, feedforward: Twist) -> ControlOutput {
        match self {
            GeneratedController::Mpc(c) => c.control(error, feedforward),
            GeneratedController::Dlqr(c) => c.control(error, feedforward),
        }
    }
}
