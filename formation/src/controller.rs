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

use crate::platoon::{PlatoonParams, SpeedFeedforward};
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
    /// Whether an input or velocity limit changed the command.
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

/// The local controllers that the generated modules provide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// Explicit MPC, `generated::unicycle_paper` (eq. 30-31).
    Empc,
    /// DLQR as a one-region explicit law, `generated::unicycle_dlqr` (eq. 28-29).
    Dlqr,
}

impl ControllerKind {
    /// Both kinds, in report order.
    pub const ALL: [ControllerKind; 2] = [ControllerKind::Empc, ControllerKind::Dlqr];

    /// The platoon parameters tuned for this controller at spacing `d`.
    ///
    /// Measured on 50 robots without placement errors (peak spacing error,
    /// eq. 19, of pursuer 1 → pursuer 49; stop-and-go, 230 s):
    ///
    /// * Explicit MPC: K1 = 0 and a neighbour-speed filter of τ = 2 s. Its x
    ///   loop is nearly deadbeat (K_x ≈ 10 1/s, from Q_x/R_v = 2·10⁴), so the
    ///   one-step-old speed feedforward, unfiltered, amplifies speed ripple
    ///   up to 2.98 times per robot ([`PlatoonParams::speed_filter`]):
    ///   τ = 0 gives collisions, τ = 1 s 0.9 → 23 cm, τ = 2 s 1.4 → 13 cm,
    ///   τ = 4 s 2.0 → 8.8 cm. K1 = 0.5 raises it to 37 cm, and K1 = 1 keeps
    ///   x_e small only by letting the spacing error drift (21 cm).
    /// * DLQR: K1 = 0.5 with the front robot's speed as feedforward:
    ///   1.6 → 2.6 cm (3.9 cm at most along the platoon), against
    ///   0.9 → 9.6 cm at K1 = 0, and 11 → 2 cm at K1 = 1 (x_e ≤ 2 cm there,
    ///   but the spacing drifts); with the paper's two-sided speed
    ///   feedforward at K1 = 1 the platoon oscillates (75 % saturated steps).
    pub fn platoon_params(self, spacing: f64) -> PlatoonParams {
        let base = PlatoonParams {
            spacing,
            ..PlatoonParams::default()
        };
        match self {
            ControllerKind::Empc => PlatoonParams {
                k1: 0.0,
                speed_filter: 2.0,
                ..base
            },
            ControllerKind::Dlqr => PlatoonParams {
                k1: 0.5,
                speed_filter: 0.0,
                speed_feedforward: SpeedFeedforward::Front,
                ..base
            },
        }
    }

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Empc => "empc",
            ControllerKind::Dlqr => "dlqr",
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "empc" => Ok(ControllerKind::Empc),
            "dlqr" => Ok(ControllerKind::Dlqr),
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
    /// |u_v| ≤ limit[0], |u_ω| ≤ limit[1].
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

/// Input limits |u_v| ≤ 0.3 m/s, |u_ω| ≤ 1 rad/s of the explicit MPC: the
/// `constraints` of `specs/unicycle_paper.json` (which the law already
/// respects; the runtime applies them to its fallback too).
pub const EMPC_INPUT_LIMITS: [f32; 2] = [0.3, 1.0];

/// A generated explicit law (MPC or DLQR) behind the runtime's
/// [`runtime::UnicycleController`]: the law evaluates in its own scalar type
/// (f32 for the shipped specs), with the runtime's input saturation, its
/// fallback outside the law's box, and the robot's velocity limits.
#[derive(Clone)]
pub struct RuntimeController<L>
where
    L: runtime::ExplicitLaw<3, 2, Real = f32>,
{
    inner: runtime::UnicycleController<L>,
}

impl<L> RuntimeController<L>
where
    L: runtime::ExplicitLaw<3, 2, Real = f32>,
{
    /// Wraps `law` with input limits `input` (|u_v| ≤ input[0], |u_ω| ≤
    /// input[1]; infinite for none), `fallback`, and the robot's twist limits.
    pub fn new(
        law: L,
        input: [f32; 2],
        fallback: runtime::Fallback<f32, 3, 2>,
        robot: &RobotParams,
    ) -> Result<Self, crate::FormationError> {
        let limits = twist_limits(robot);
        let bad = |e: runtime::BoundsError| {
            crate::FormationError::Config(format!("controller limits: {e}"))
        };
        let input = runtime::Bounds::symmetric(input).map_err(bad)?;
        let robot =
            runtime::Bounds::symmetric([limits.v as f32, limits.omega as f32]).map_err(bad)?;
        Ok(Self {
            inner: runtime::UnicycleController::new(law, input, fallback, robot),
        })
    }
}

impl<L> LocalController for RuntimeController<L>
where
    L: runtime::ExplicitLaw<3, 2, Real = f32>,
{
    fn control(&mut self, error: &ErrorState, feedforward: Twist) -> ControlOutput {
        let e = [error.x as f32, error.y as f32, error.theta as f32];
        let ff = runtime::Velocity {
            v: feedforward.v as f32,
            omega: feedforward.omega as f32,
        };
        let out = self.inner.step_error(&e, &ff);
        let source = match out.source {
            runtime::Source::Law => CommandSource::Law,
            runtime::Source::Stop => CommandSource::Stop,
            _ => CommandSource::Fallback,
        };
        ControlOutput {
            command: Twist {
                v: f64::from(out.command.v),
                omega: f64::from(out.command.omega),
            },
            u: [f64::from(out.u[0]), f64::from(out.u[1])],
            saturated: out.saturated,
            source,
        }
    }
}
/// The local controller of a [`ControllerKind`]: the generated module behind
/// the runtime, with the DLQR gain (eq. 15, read back from
/// `generated::unicycle_dlqr` by [`runtime::linear_gain`]) as the saturated
/// linear fallback outside the law's box.
#[derive(Clone)]
pub enum GeneratedController {
    /// `generated::unicycle_paper` (explicit MPC, eq. 30-31).
    Empc(RuntimeController<generated::unicycle_paper::Law>),
    /// `generated::unicycle_dlqr` (DLQR, eq. 28-29), unbounded input; the
    /// robot's limits still apply.
    Dlqr(RuntimeController<generated::unicycle_dlqr::Law>),
}

impl GeneratedController {
    /// The controller of `kind` for a robot with `robot`'s limits.
    pub fn new(kind: ControllerKind, robot: &RobotParams) -> Result<Self, crate::FormationError> {
        let gain = runtime::linear_gain(&generated::unicycle_dlqr::Law).ok_or_else(|| {
            crate::FormationError::Config(
                "generated::unicycle_dlqr is not a one-region linear law u = -K x".into(),
            )
        })?;
        let fallback = runtime::Fallback::Linear { gain };
        Ok(match kind {
            ControllerKind::Empc => GeneratedController::Empc(RuntimeController::new(
                generated::unicycle_paper::Law,
                EMPC_INPUT_LIMITS,
                fallback,
                robot,
            )?),
            ControllerKind::Dlqr => GeneratedController::Dlqr(RuntimeController::new(
                generated::unicycle_dlqr::Law,
                [f32::INFINITY; 2],
                fallback,
                robot,
            )?),
        })
    }
}

impl LocalController for GeneratedController {
    fn control(&mut self, error: &ErrorState, feedforward: Twist) -> ControlOutput {
        match self {
            GeneratedController::Empc(c) => c.control(error, feedforward),
            GeneratedController::Dlqr(c) => c.control(error, feedforward),
        }
    }
}
