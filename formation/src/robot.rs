//! Kinematics of a differential-drive robot (paper eq. 1-7).
//!
//! Wheel angular speeds Ω_l, Ω_r give wheel rim speeds v = rΩ (eq. 1-2), the
//! robot's linear speed v_m = r/2 (Ω_r + Ω_l) (eq. 3) and angular speed
//! θ̇_m = r/(2b) (Ω_r − Ω_l) (eq. 4). With s = 0 (the centre of mass on the
//! motor axis, as the paper assumes) the lateral speed of eq. 5 is zero, so
//! the pose follows the unicycle of eq. 6-7, which [`integrate`] solves
//! exactly for inputs held over a sampling step.

use std::f64::consts::PI;

/// Below this |ω·dt| (rad) the arc of [`integrate`] is evaluated by its
/// Taylor series instead of (sin θ₁ − sin θ₀)/ω, which cancels
/// catastrophically as ω → 0. The series to the third order has error
/// O((ω dt)⁴ · v dt), under 1e-13 m for the steps used here.
const STRAIGHT_ARC_LIMIT: f64 = 1e-4;

/// A planar pose in the global frame W: position in metres, heading in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x coordinate, m.
    pub x: f64,
    /// y coordinate, m.
    pub y: f64,
    /// Heading θ, rad, measured from the x axis.
    pub theta: f64,
}

impl Pose {
    /// A pose from its coordinates.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// Euclidean distance between the positions of two poses, m.
    pub fn distance(&self, other: &Pose) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// Linear and angular speed of a robot (v in m/s, ω in rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear speed v along the heading, m/s.
    pub v: f64,
    /// Angular speed ω, rad/s.
    pub omega: f64,
}

/// Angular speeds of the two wheels, rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSpeeds {
    /// Left wheel Ω_l, rad/s.
    pub left: f64,
    /// Right wheel Ω_r, rad/s.
    pub right: f64,
}

/// Geometry and actuator limits of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Wheel radius r, m.
    pub wheel_radius: f64,
    /// Half axle b: distance from the centre of the drive to each wheel, m.
    pub half_axle: f64,
    /// Largest wheel angular speed |Ω|, rad/s.
    pub max_wheel_speed: f64,
}

impl Default for RobotParams {
    /// A small indoor robot: r = 3 cm, b = 7.5 cm, |Ω| ≤ 25 rad/s, so the top
    /// speed is 0.75 m/s (2.5 times the paper's 0.3 m/s reference speed).
    fn default() -> Self {
        Self {
            wheel_radius: 0.03,
            half_axle: 0.075,
            max_wheel_speed: 25.0,
        }
    }
}

impl RobotParams {
    /// Checks that the parameters are finite and positive.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("wheel_radius", self.wheel_radius),
            ("half_axle", self.half_axle),
            ("max_wheel_speed", self.max_wheel_speed),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "robot.{name}: must be finite and positive, got {v}"
                ));
            }
        }
        Ok(())
    }

    /// Robot twist from wheel speeds (eq. 3-4, s = 0).
    pub fn twist(&self, w: WheelSpeeds) -> Twist {
        let r = self.wheel_radius;
        Twist {
            v: r / 2.0 * (w.right + w.left),
            omega: r / (2.0 * self.half_axle) * (w.right - w.left),
        }
    }

    /// Wheel speeds that realise a twist: the inverse of eq. 3-4.
    pub fn wheel_speeds(&self, t: Twist) -> WheelSpeeds {
        let r = self.wheel_radius;
        let b = self.half_axle;
        WheelSpeeds {
            left: (t.v - b * t.omega) / r,
            right: (t.v + b * t.omega) / r,
        }
    }

    /// The twist the motors can deliver for a commanded twist, and whether
    /// a wheel limit acted.
    ///
    /// When a wheel would exceed |Ω| ≤ `max_wheel_speed`, both wheel speeds
    /// are scaled down by the same factor: the robot keeps the commanded
    /// curvature ω/v (it stays on the intended arc) and only moves slower.
    pub fn saturate(&self, t: Twist) -> (Twist, bool) {
        let w = self.wheel_speeds(t);
        let peak = w.left.abs().max(w.right.abs());
        if peak <= self.max_wheel_speed {
            return (t, false);
        }
        let k = self.max_wheel_speed / peak;
        (
            Twist {
                v: t.v * k,
                omega: t.omega * k,
            },
            true,
        )
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// The pose after holding `twist` for `dt` seconds from `pose`: the exact
/// solution of the unicycle (eq. 6-7) for constant v and ω, an arc of
/// radius v/ω (a straight segment when ω = 0). The heading is not wrapped,
/// so it stays continuous along a run. `dt` may be negative (the pose
/// `|dt|` seconds earlier on the same arc).
pub fn integrate(pose: Pose, twist: Twist, dt: f64) -> Pose {
    let dtheta = twist.omega * dt;
    let ds = twist.v * dt;
    let (s0, c0) = pose.theta.sin_cos();
    // Displacement along and across the initial heading:
    // along = sin(Δθ)/Δθ·ds, across = (1 − cos Δθ)/Δθ·ds.
    let (along, across) = if dtheta.abs() < STRAIGHT_ARC_LIMIT {
        let d2 = dtheta * dtheta;
        (ds * (1.0 - d2 / 6.0), ds * dtheta * (0.5 - d2 / 24.0))
    } else {
        (
            ds * dtheta.sin() / dtheta,
            ds * (1.0 - dtheta.cos()) / dtheta,
        )
    };
    Pose {
        x: pose.x + along * c0 - across * s0,
        y: pose.y + along * s0 + across * c0,
        theta: pose.theta + dtheta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Agreement of the exact arc with fine Euler steps of eq. 6.
    const EULER_AGREEMENT: f64 = 1e-5;

    #[test]
    fn exact_arc_matches_fine_euler() {
        let start = Pose::new(0.3, -1.2, 0.7);
        for omega in [0.0, 1e-6, 0.4, -2.0] {
            let tw = Twist { v: 0.5, omega };
            let exact = integrate(start, tw, 0.8);
            let mut p = start;
            let n = 200_000;
            let h = 0.8 / n as f64;
            for _ in 0..n {
                p.x += tw.v * p.theta.cos() * h;
                p.y += tw.v * p.theta.sin() * h;
                p.theta += tw.omega * h;
            }
            assert!((exact.x - p.x).abs() < EULER_AGREEMENT, "ω={omega}");
            assert!((exact.y - p.y).abs() < EULER_AGREEMENT, "ω={omega}");
            assert!((exact.theta - p.theta).abs() < EULER_AGREEMENT);
        }
    }
}
