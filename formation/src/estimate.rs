//! Smoothing of noisy pose measurements with the robot's known motion.
//!
//! The paper's robots measure poses by vision. A [`PoseFilter`] predicts a
//! robot's pose with the twist it applied (the exact unicycle step of
//! [`crate::robot::integrate`]) and corrects the prediction towards each
//! measurement z by a gain α: x̂ ← x̂⁻ + α (z − x̂⁻) (the heading difference
//! wrapped). With an exact motion model the estimate error obeys
//! e⁺ = (1 − α) e + α n, so white measurement noise of variance σ² leaves a
//! variance α/(2 − α) σ² (0.18 σ² at α = 0.3); a larger α follows
//! unmodelled motion (wheel slip) faster.

use crate::robot::{integrate, wrap_angle, Pose, Twist};

/// A first-order predictor-corrector of one robot's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFilter {
    gain: f64,
    estimate: Option<Pose>,
}

impl PoseFilter {
    /// A filter with correction gain `gain` in (0, 1] (1: use each
    /// measurement as it is); `None` if the gain is outside that range.
    pub fn new(gain: f64) -> Option<Self> {
        (gain > 0.0 && gain <= 1.0).then_some(Self {
            gain,
            estimate: None,
        })
    }

    /// The estimate after the robot applied `twist` for `dt` seconds and was
    /// then measured at `measured` (the first call returns the measurement).
    pub fn update(&mut self, measured: Pose, twist: Twist, dt: f64) -> Pose {
        let next = match self.estimate {
            None => measured,
            Some(prev) => {
                let p = integrate(prev, twist, dt);
                Pose {
                    x: p.x + self.gain * (measured.x - p.x),
                    y: p.y + self.gain * (measured.y - p.y),
                    theta: p.theta + self.gain * wrap_angle(measured.theta - p.theta),
                }
            }
        };
        self.estimate = Some(next);
        next
    }

    /// The current estimate, if any measurement came in.
    pub fn estimate(&self) -> Option<Pose> {
        self.estimate
    }
}
