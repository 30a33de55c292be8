//! Neighbour-referenced errors of a platoon (paper eq. 18-27) and the
//! feedforward from neighbours (section 5).
//!
//! Robot 0 is the leader; pursuer j (1 ≤ j < n) knows only robot j−1 (in
//! front) and robot j+1 (behind, absent for the last robot): their measured
//! poses and the twists (v, ω) they last sent.
//!
//! # The 2-D reading of eq. 18-27
//!
//! The paper writes the errors as scalar differences of coordinates, which
//! are only meaningful on a straight line along x. We read them as follows,
//! so that on a straight line they are exactly the paper's expressions and on
//! any path of constant curvature the platoon has an exact equilibrium with
//! every error zero (the leader's path is followed, no inward or outward drift
//! from robot to robot):
//!
//! * **Where "d behind" is (eq. 19, 23, 26, 27).** The spacing d is measured
//!   along the neighbour's current path: the *front target* of robot j is the
//!   pose robot j−1 had d metres earlier on the arc of its current curvature
//!   κ = ω/v ([`shift_along_path`] with −d). On a straight line this is
//!   (x_{j−1} − d, y_{j−1}, θ_{j−1}). The front error e_f is the tracking error
//!   (eq. 9-11) of this target in robot j's frame, so its x component is the
//!   keep-distance error of eq. 19 (the gap minus d) and its y and θ
//!   components are eq. 26 and 27 with the lateral and heading offsets
//!   [`PlatoonParams::lateral_offset`], [`PlatoonParams::heading_offset`] in
//!   place of the paper's "d" there (zero for a platoon: in eq. 26-27 the
//!   symbol can only be an offset of the formation shape, as the text says
//!   "equal to a predefined constant").
//! * **Signs.** All errors use the sign of eq. 9-11 (target minus pursuer, in
//!   the pursuer's frame), which is the sign the local controllers are
//!   designed for (eq. 8). The paper's eq. 19 and 26-27 are written with the
//!   opposite sign, and eq. 23 with the sign of eq. 9: a typographical
//!   inconsistency, not a different law.
//! * **Keep in the middle (eq. 18).** The *back target* is the pose robot j+1
//!   will have d metres ahead on its current arc; its x in robot j's frame is
//!   x_b = d − (gap behind) on a straight line. The offset from the midpoint of
//!   the neighbours is then (x_f + x_b)/2 = ((x_{j−1} − x_j) − (x_j − x_{j+1}))/2:
//!   eq. 18 halved.
//! * **Weighting (eq. 20-21).** x_e = K1·(x_f + x_b)/2 + K2·x_f with
//!   K2 = 1 − K1; the last robot uses x_e = x_f (eq. 19, 22-23). The halving of
//!   eq. 18 makes x_e a convex combination of the two targets' x, so that with
//!   the feedforward below ẋ_e = v_t − v_p at zero error: exactly the error
//!   model of eq. 8 that the local controller was designed for. Without it the
//!   loop gain in x would be (1 + K1) times the designed one.
//! * **Feedforward (section 5).** ω_t = ω_{j−1} (the angular velocity of the
//!   robot in front), and v_t = (1 − K1/2)·v_{j−1} + (K1/2)·v_{j+1}: the average
//!   of the adjacent robots' speeds, as the paper says, at K1 = 1, and the
//!   speed of the robot in front at K1 = 0 or for the last robot; in general
//!   the same weights as x_e.

use crate::robot::{integrate, Pose, Twist};
use crate::tracking::{tracking_error, ErrorState};

/// Speed scale of the regularised curvature κ = ω v / (v² + v₀²), m/s: for
/// |v| ≫ v₀ it is ω/v, and it goes smoothly to 0 when a neighbour stops (its
/// path has no defined curvature then). 5 cm/s is a sixth of the paper's
/// 0.3 m/s reference speed, so cruising curvature is barely changed
/// (relative change v₀²/v² ≈ 3 %).
const CURVATURE_SPEED_SCALE: f64 = 0.05;

/// Largest |κ| used to place a target, 1/m. A neighbour's arc is only
/// extrapolated over d, and beyond a turn radius of 0.5 m (a turn of 2 rad
/// over d = 1 m) the arc no longer describes where the neighbour was.
const MAX_CURVATURE: f64 = 2.0;

/// What a robot knows about one neighbour.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NeighbourState {
    /// The neighbour's pose as measured (global frame).
    pub pose: Pose,
    /// The twist (v, ω) the neighbour last reported.
    pub twist: Twist,
}

/// Parameters of the neighbour-referenced platoon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatoonParams {
    /// Spacing d between consecutive robots along the path, m.
    pub spacing: f64,
    /// K1 of eq. 20: weight of the keep-in-the-middle term; K2 = 1 − K1.
    pub k1: f64,
    /// Lateral offset of each robot from the one in front (eq. 26), m; 0 for a platoon.
    pub lateral_offset: f64,
    /// Heading offset from the robot in front (eq. 27), rad; 0 for a platoon.
    pub heading_offset: f64,
}

impl Default for PlatoonParams {
    /// d = 1 m as in the paper, K1 = 0.5, and no lateral or heading offsets.
    fn default() -> Self {
        Self {
            spacing: 1.0,
            k1: 0.5,
            lateral_offset: 0.0,
            heading_offset: 0.0,
        }
    }
}

impl PlatoonParams {
    /// Checks d > 0, 0 ≤ K1 ≤ 1 (so that K2 = 1 − K1 ≥ 0, eq. 21) and finite offsets.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(format!(
                "platoon.spacing: must be finite and positive, got {}",
                self.spacing
            ));
        }
        if !(0.0..=1.0).contains(&self.k1) {
            return Err(format!("platoon.k1: must lie in [0, 1], got {}", self.k1));
        }
        if !(self.lateral_offset.is_finite() && self.heading_offset.is_finite()) {
            return Err("platoon offsets: must be finite".into());
        }
        Ok(())
    }
}

/// The errors and feedforward of one pursuer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NeighbourErrors {
    /// The state fed to the local controller: (x_e, y_e, θ_e) of eq. 20/26/27.
    pub error: ErrorState,
    /// Tracking error of the front target (eq. 19 in x, before offsets).
    pub front: ErrorState,
    /// x of the back target in this robot's frame (eq. 18's second half), if
    /// there is a robot behind.
    pub back_x: Option<f64>,
    /// Feedforward (v_t, ω_t) from the neighbours.
    pub feedforward: Twist,
}

/// The curvature of a neighbour's current path, κ ≈ ω/v, regularised near
/// v = 0 ([`CURVATURE_SPEED_SCALE`]) and clamped to ±[`MAX_CURVATURE`].
pub fn path_curvature(t: Twist) -> f64 {
    let k = t.omega * t.v / (t.v * t.v + CURVATURE_SPEED_SCALE * CURVATURE_SPEED_SCALE);
    k.clamp(-MAX_CURVATURE, MAX_CURVATURE)
}

/// The pose `s` metres further along the arc of curvature
/// [`path_curvature`]`(twist)` through `pose` (backwards for s < 0), with
/// the arc's tangent as heading.
pub fn shift_along_path(pose: &Pose, twist: Twist, s: f64) -> Pose {
    let kappa = path_curvature(twist);
    integrate(*pose, Twist { v: 1.0, omega: kappa }, s)
}

/// The neighbour-referenced errors of the robot at `me` (its measured pose),
/// with the robot in front `front` and the robot behind `back` (None for the
/// last robot); see the module docs for the reading of eq. 18-27.
pub fn neighbour_errors(
    me: &Pose,
    front: &NeighbourState,
    back: Option<&NeighbourState>,
    params: &PlatoonParams,
) -> NeighbourErrors {
    let d = params.spacing;
    let front_target = shift_along_path(&front.pose, front.twist, -d);
    let e_f = tracking_error(&front_target, me);
    let (x_e, back_x, v_t) = match back {
        Some(b) => {
            let back_target = shift_along_path(&b.pose, b.twist, d);
            let x_b = tracking_error(&back_target, me).x;
            let k1 = params.k1;
            let k2 = 1.0 - k1;
            let x_e = k1 * 0.5 * (e_f.x + x_b) + k2 * e_f.x;
            let v_t = (1.0 - 0.5 * k1) * front.twist.v + 0.5 * k1 * b.twist.v;
            (x_e, Some(x_b), v_t)
        }
        None => (e_f.x, None, front.twist.v),
    };
    NeighbourErrors {
        error: ErrorState {
            x: x_e,
            y: e_f.y - params.lateral_offset,
            theta: e_f.theta - params.heading_offset,
        },
        front: e_f,
        back_x,
        feedforward: Twist {
            v: v_t,
            omega: front.twist.omega,
        },
    }
}
