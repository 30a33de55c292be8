//! The target-tracking error (paper eq. 8-11).
//!
//! The error e = (x_e, y_e, θ_e) is the target's pose expressed in the
//! pursuer's mobile frame M (eq. 9-11):
//!
//! x_e = (x_t − x_p) cos θ_p + (y_t − y_p) sin θ_p
//! y_e = (y_t − y_p) cos θ_p − (x_t − x_p) sin θ_p
//! θ_e = θ_t − θ_p, wrapped to (−π, π].
//!
//! Its rate under the unicycle kinematics of both robots is eq. 8, the model
//! the local controllers are designed on (linearised at e = 0).

use crate::robot::{wrap_angle, Pose, Twist};

/// The tracking error state e = (x_e, y_e, θ_e): metres, metres, radians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorState {
    /// Longitudinal error x_e, m (positive: the target is ahead).
    pub x: f64,
    /// Transversal error y_e, m (positive: the target is to the left).
    pub y: f64,
    /// Orientation error θ_e, rad (positive: the target heads more to the left).
    pub theta: f64,
}

impl ErrorState {
    /// The error as the array `[x_e, y_e, θ_e]` that the controllers take.
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.theta]
    }
}

/// Eq. 9-11: the pose of `target` in the frame of `pursuer`.
pub fn tracking_error(target: &Pose, pursuer: &Pose) -> ErrorState {
    let dx = target.x - pursuer.x;
    let dy = target.y - pursuer.y;
    let (s, c) = pursuer.theta.sin_cos();
    ErrorState {
        x: dx * c + dy * s,
        y: dy * c - dx * s,
        theta: wrap_angle(target.theta - pursuer.theta),
    }
}

/// Eq. 8: the rate ė of the tracking error when the target moves with
/// `target` (v_t, ω_t) and the pursuer with `pursuer` (v_p, ω_p = θ̇_p).
pub fn error_rate(e: &ErrorState, target: Twist, pursuer: Twist) -> ErrorState {
    ErrorState {
        x: pursuer.omega * e.y - pursuer.v + target.v * e.theta.cos(),
        y: -pursuer.omega * e.x + target.v * e.theta.sin(),
        theta: target.omega - pursuer.omega,
    }
}
