//! Target tracking for a differential-drive robot (the paper's eq. 6-11).
//!
//! The pursuer p follows a target t (a leader, or a virtual point of the
//! formation). The law's state is the target's pose in the pursuer's frame,
//! eq. 9-11:
//!
//! ```text
//! x_e = (x_t − x_p) cos θ_p + (y_t − y_p) sin θ_p
//! y_e = (y_t − y_p) cos θ_p − (x_t − x_p) sin θ_p
//! θ_e = θ_t − θ_p            (wrapped to [−π, π])
//! ```
//!
//! and its input u = (u_v, u_ω) is that of the unicycle error model
//! (`SPEC-FORMAT.md`): u_v = v_t cos θ_e − v_p, u_ω = ω_t − ω_p. So the
//! pursuer applies the feedforward of the target's velocities minus the
//! law's input,
//!
//! ```text
//! v_p = v_t cos θ_e − u_v,     ω_p = ω_t − u_ω,
//! ```
//!
//! saturated to the robot's limits on (v_p, ω_p).

use crate::angle::{sin_cos, wrap_angle};
use crate::controller::{all_finite, Controller, Fallback, Source};
use crate::law::ControlLaw;
use crate::saturation::InputBounds;
use crate::scalar::Scalar;

/// A planar pose in the global frame: position (m) and heading (rad).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pose<R> {
    /// x (m).
    pub x: R,
    /// y (m).
    pub y: R,
    /// Heading θ (rad), counter-clockwise from the x axis.
    pub theta: R,
}

/// Unicycle velocities: linear v (m/s) along the heading, angular ω (rad/s).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Velocity<R> {
    /// Linear velocity v (m/s).
    pub v: R,
    /// Angular velocity ω (rad/s).
    pub omega: R,
}

/// The tracking error e = (x_e, y_e, θ_e) of eq. 9-11: the target's pose in
/// the pursuer's frame, θ_e wrapped to [−π, π]. Non-finite poses give
/// non-finite entries (which every law rejects).
pub fn tracking_error<R: Scalar>(target: &Pose<R>, pursuer: &Pose<R>) -> [R; 3] {
    let dx = target.x - pursuer.x;
    let dy = target.y - pursuer.y;
    let (s, c) = sin_cos(pursuer.theta);
    [
        dx * c + dy * s,
        dy * c - dx * s,
        wrap_angle(target.theta - pursuer.theta),
    ]
}

/// One step's result of a [`UnicycleController`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnicycleOutput<R> {
    /// The velocities the pursuer applies (within the robot's limits).
    pub command: Velocity<R>,
    /// The tracking error e = (x_e, y_e, θ_e) the law was evaluated at.
    pub error: [R; 3],
    /// The error-model input u = (u_v, u_ω) after input saturation.
    pub u: [R; 2],
    /// Which rule produced u ([`Source::Stop`] when the command could not
    /// be computed: a non-finite pose or target velocity).
    pub source: Source,
    /// Whether the input limits or the robot's limits changed the command.
    pub saturated: bool,
}

/// A pursuer's controller: tracking error, explicit law on the unicycle
/// error model, feedforward and the robot's velocity limits (module docs).
#[derive(Clone, Debug)]
pub struct UnicycleController<L>
where
    L: ControlLaw<3, 2>,
{
    inner: Controller<L, 3, 2>,
    robot: InputBounds<L::Real, 2>,
}

impl<L, R> UnicycleController<L>
where
    L: ControlLaw<3, 2, Real = R>,
    R: Scalar,
{
    /// A controller applying `law` with its input u clamped to `input`
    /// (normally the spec's `u_min`/`u_max`, or [`InputBounds::unbounded`]),
    /// `fallback` outside the law's feasible set, and the pursuer's command
    /// (v_p, ω_p) clamped to `robot` (entry 0: v in m/s, entry 1: ω in rad/s).
    pub fn new(
        law: L,
        input: InputBounds<R, 2>,
        fallback: Fallback<R, 3, 2>,
        robot: InputBounds<R, 2>,
    ) -> Self {
        UnicycleController {
            inner: Controller::new(law, input, fallback),
            robot,
        }
    }

    /// The command that makes `pursuer` track `target`, which moves with
    /// `target_velocity`.
    pub fn step(
        &mut self,
        target: &Pose<R>,
        target_velocity: &Velocity<R>,
        pursuer: &Pose<R>,
    ) -> UnicycleOutput<R> {
        self.step_error(&tracking_error(target, pursuer), target_velocity)
    }

    /// The command for a tracking error `error` already computed by the
    /// caller (e.g. a formation's virtual target), with the target's
    /// velocities as feedforward.
    pub fn step_error(
        &mut self,
        error: &[R; 3],
        target_velocity: &Velocity<R>,
    ) -> UnicycleOutput<R> {
        let out = self.inner.step(error);
        let (_, cos_e) = sin_cos(error[2]);
        let mut command = [
            target_velocity.v * cos_e - out.u[0],
            target_velocity.omega - out.u[1],
        ];
        let mut source = out.source;
        if !all_finite(&command) {
            command = [R::ZERO; 2];
            source = Source::Stop;
        }
        let clipped = self.robot.clamp(&mut command);
        UnicycleOutput {
            command: Velocity {
                v: command[0],
                omega: command[1],
            },
            error: *error,
            u: out.u,
            source,
            saturated: out.saturated || clipped,
        }
    }

    /// Forgets the last applied input (see [`Controller::reset`]).
    pub fn reset(&mut self) {
        self.inner.reset();
    }

    /// The generic controller inside (law, input limits, fallback).
    pub fn controller(&self) -> &Controller<L, 3, 2> {
        &self.inner
    }

    /// The robot's limits on (v_p, ω_p).
    pub fn robot_limits(&self) -> &InputBounds<R, 2> {
        &self.robot
    }
}
