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
//! any path the platoon has an exact equilibrium with every error zero (the
//! leader's path is followed, no inward or outward drift from robot to robot):
//!
//! * **Where "d behind" is (eq. 19, 23, 26, 27).** The spacing d is measured
//!   along the path of the robot in front: robot j keeps a [`PathHistory`] of
//!   the poses it measured of robot j−1, with their arc length integrated from
//!   the speeds j−1 reported, and its *front target* is the point of that path
//!   d metres behind robot j−1, with the path's heading and curvature there
//!   taken from chords of [`PATH_CHORD`]. On a straight line this is
//!   (x_{j−1} − d, y_{j−1}, θ_{j−1}). (With a time headway h the distance is
//!   d + h·(v_{j−1} − v_ref), [`PlatoonParams::desired_gap`].) The front error e_f is the
//!   tracking error (eq. 9-11) of this target in robot j's frame, so its x is
//!   the keep-distance error of eq. 19 (the gap along the path minus d) and its
//!   y and θ are eq. 26 and 27, with the lateral and heading offsets
//!   [`PlatoonParams::lateral_offset`], [`PlatoonParams::heading_offset`] in
//!   place of the paper's "d" there (zero for a platoon: in eq. 26-27 the
//!   symbol can only be an offset of the formation shape, as the text says
//!   "equal to a predefined constant").
//!
//!   Two simpler readings fail in 2-D, which is why the path is recorded: a
//!   target d behind j−1 along j−1's *current heading* lies outside a circle,
//!   so on a circle of radius R every robot drifts outwards (radius
//!   √(R² + j d²) for robot j) and carries a steady heading error ≈ d/R; and
//!   extrapolating j−1's current arc (curvature ω/v) over d turns j−1's
//!   corrective turns into target jumps d/v times larger, which grow from
//!   robot to robot (the simulator shows both).
//! * **Signs.** All errors use the sign of eq. 9-11 (target minus pursuer, in
//!   the pursuer's frame), which is the sign the local controllers are
//!   designed for (eq. 8). The paper's eq. 19 and 26-27 are written with the
//!   opposite sign, and eq. 23 with the sign of eq. 9: a typographical
//!   inconsistency, not a different law.
//! * **Keep in the middle (eq. 18).** The gap behind is the arc length from
//!   robot j+1 to robot j along a path of the curvature at robot j's target
//!   (the path j+1 follows too), from the two positions only
//!   ([`gap_behind`]), and x_b = d − (gap behind): on a straight line
//!   x_b = d − (x_j − x_{j+1}). The offset from the midpoint of the
//!   neighbours is then (x_f + x_b)/2 = ((x_{j−1} − x_j) − (x_j − x_{j+1}))/2:
//!   eq. 18 halved.
//! * **Weighting (eq. 20-21).** x_e = K1·(x_f + x_b)/2 + K2·x_f with
//!   K2 = 1 − K1; the last robot uses x_e = x_f (eq. 19, 22-23). The halving of
//!   eq. 18 makes x_e a convex combination of the two targets' x, so that with
//!   the feedforward below ẋ_e = v_t − v_p at zero error: exactly the error
//!   model of eq. 8 that the local controller was designed for. Without it the
//!   loop gain in x would be (1 + K1) times the designed one.
//! * **Feedforward (section 5).** v_t = (1 − K1/2)·v_{j−1} + (K1/2)·v_{j+1}:
//!   the average of the adjacent robots' speeds, as the paper says, at K1 = 1,
//!   and the speed of the robot in front at K1 = 0 or for the last robot; in
//!   general the same weights as x_e ([`SpeedFeedforward::Neighbours`];
//!   [`SpeedFeedforward::Front`] uses v_{j−1} whatever K1). ω_t = κ·v_t with κ the path's
//!   curvature at the target: the angular velocity robot j−1 had there,
//!   rescaled to the speed the target moves at now (equal to ω_{j−1} on any
//!   path of constant curvature).

pub use crate::path::{path_curvature, shift_along_arc, PathHistory, PathPoint, PATH_CHORD};
use crate::robot::{wrap_angle, Pose, Twist};
use crate::tracking::{tracking_error, ErrorState};

/// Default K1 of eq. 20: 0, keep distance to the robot in front only (eq.
/// 19 for every pursuer). Per-controller choices, with the reasons for
/// them, are in [`crate::LocalControllerKind::platoon_params`].
pub const DEFAULT_K1: f64 = 0.0;

/// What a robot knows about one neighbour.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NeighbourState {
    /// The neighbour's pose as measured (global frame).
    pub pose: Pose,
    /// The twist (v, ω) the neighbour last reported (applied over the last step).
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
    /// Time constant τ (s) of the first-order filter on the neighbours'
    /// reported speeds before they are used as feedforward; 0 for none.
    ///
    /// The reported speeds are one step old (they arrive over the network).
    /// With a one-step-old speed feedforward the transfer from the front
    /// robot's speed to the follower's, G(z) = (L(z)(z−1)/z + a)/(z − 1 + a)
    /// with a = K_x·T the loop gain of the x error and L the filter, exceeds
    /// 1 at some frequency for every τ, so some speed ripple grows along the
    /// platoon. Its peak over frequency is 2.98 for the explicit MPC's near
    /// deadbeat a ≈ 0.995 unfiltered and 1.09 with τ = 1 s, while for the
    /// DLQR's a ≈ 0.095 it is 1.10 unfiltered and only grows with τ. The
    /// time headway ([`PlatoonParams::time_headway`]) removes the growth
    /// instead, so the tuned parameters
    /// ([`crate::LocalControllerKind::platoon_params`]) use no filter.
    pub speed_filter: f64,
    /// Which neighbours' speeds make the speed feedforward.
    pub speed_feedforward: SpeedFeedforward,
    /// Time headway h (s) of the spacing policy: the front target lies
    /// d + h·(v_{j−1} − v_ref) behind the robot in front along its path
    /// ([`PlatoonParams::desired_gap`]), so the spacing is exactly d at the
    /// reference speed and h·v_ref closer at standstill; 0 for constant d.
    ///
    /// The neighbours' speeds arrive one step old. Feeding them forward makes
    /// the speed transfer G(z) from a robot to the one behind exceed 1 at
    /// some frequency (|G| peaks at 2.98 per robot for the explicit MPC, 1.10
    /// for the DLQR at h = 0), so speed changes grow along the platoon. A
    /// headway h adds −K_x h z⁻¹ to the numerator: at K_x·h = 1 (h = one
    /// sampling period for the explicit MPC's near-deadbeat K_x ≈ 10 1/s)
    /// the delayed feedforward cancels and G = a/(z − 1 + a), |G| ≤ 1.
    pub time_headway: f64,
    /// The reference speed v_ref of the headway policy, m/s (the speed the
    /// controllers' error model is linearised at).
    pub reference_speed: f64,
}

/// The speed feedforward v_t of a pursuer that has a robot behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SpeedFeedforward {
    /// The paper's: v_t = (1 − K1/2)·v_{j−1} + (K1/2)·v_{j+1}, the average of
    /// the adjacent robots' speeds at K1 = 1, in general the weights of x_e
    /// (so ẋ_e = v_t − v_p at zero error, the model of eq. 8).
    Neighbours,
    /// The robot in front's speed only, whatever K1. The back robot's speed
    /// arrives one step late like the front one's and closes a second
    /// delayed loop through it; dropping it measurably damps the platoon
    /// with K1 > 0 (see [`crate::LocalControllerKind::platoon_params`]).
    Front,
}

impl Default for PlatoonParams {
    /// d = 1 m as in the paper, K1 = 0 (see [`DEFAULT_K1`]), no lateral or
    /// heading offsets, no speed filter, the paper's speed feedforward,
    /// constant spacing (no headway).
    fn default() -> Self {
        Self {
            spacing: 1.0,
            k1: DEFAULT_K1,
            lateral_offset: 0.0,
            heading_offset: 0.0,
            speed_filter: 0.0,
            speed_feedforward: SpeedFeedforward::Neighbours,
            time_headway: 0.0,
            reference_speed: crate::scenario::CRUISE_SPEED,
        }
    }
}

impl PlatoonParams {
    /// The gap along the path to keep behind a robot in front that moves at
    /// `front_speed`: d + h·(v − v_ref) ([`PlatoonParams::time_headway`]),
    /// never below half of d.
    pub fn desired_gap(&self, front_speed: f64) -> f64 {
        let d = self.spacing + self.time_headway * (front_speed - self.reference_speed);
        if d.is_finite() {
            d.max(0.5 * self.spacing)
        } else {
            self.spacing
        }
    }

    /// Checks d > 0, 0 ≤ K1 ≤ 1 (so that K2 = 1 − K1 ≥ 0, eq. 21), finite
    /// offsets and a finite non-negative speed filter.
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
        if !(self.time_headway.is_finite() && self.time_headway >= 0.0) {
            return Err(format!(
                "platoon.time_headway: must be finite and non-negative, got {}",
                self.time_headway
            ));
        }
        if !self.reference_speed.is_finite() {
            return Err("platoon.reference_speed: must be finite".into());
        }
        if !(self.speed_filter.is_finite() && self.speed_filter >= 0.0) {
            return Err(format!(
                "platoon.speed_filter: must be finite and non-negative, got {}",
                self.speed_filter
            ));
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
    /// there is a robot behind and K1 > 0 (the term is unused at K1 = 0).
    pub back_x: Option<f64>,
    /// Feedforward (v_t, ω_t) from the neighbours.
    pub feedforward: Twist,
}

/// The arc length from the robot behind (at `back`) to the robot at `me`
/// along a path of curvature `kappa` through both: the chord c between the
/// positions turned into the arc 2·asin(cκ/2)/κ (exact on a circle, c on a
/// line), negative when the robot behind is ahead of `me` in `me`'s frame.
/// Only positions are used, so the heading swings of the robot behind (its
/// corrections, its measurement noise) do not enter.
pub fn gap_behind(me: &Pose, back: &Pose, kappa: f64) -> f64 {
    let chord = me.distance(back);
    let half = 0.5 * chord * kappa.abs();
    // Below this half-angle asin(h)/h = 1 to f64 precision (h²/6 < 2e-13).
    const STRAIGHT_HALF_ANGLE: f64 = 1e-6;
    let arc = if half < STRAIGHT_HALF_ANGLE {
        chord
    } else if half < 1.0 {
        2.0 * half.asin() / kappa.abs()
    } else {
        // Chord longer than the circle's diameter: not on one arc.
        chord
    };
    let ahead = tracking_error(back, me).x > 0.0;
    if ahead {
        -arc
    } else {
        arc
    }
}

/// The neighbour-referenced errors of the robot at `me` (its measured pose)
/// given its front target `target` (from [`PathHistory::point_behind`]), the
/// robot in front `front` as last heard and the robot behind `back` (None
/// for the last robot); see the module docs for the reading of eq. 18-27.
pub fn neighbour_errors(
    me: &Pose,
    target: &PathPoint,
    front: &NeighbourState,
    back: Option<&NeighbourState>,
    params: &PlatoonParams,
) -> NeighbourErrors {
    let d = params.spacing;
    let kappa = target.curvature;
    let e_f = tracking_error(&target.pose, me);
    let (x_e, back_x, v_t) = match back.filter(|_| params.k1 > 0.0) {
        Some(b) => {
            let x_b = d - gap_behind(me, &b.pose, kappa);
            let k1 = params.k1;
            let k2 = 1.0 - k1;
            let x_e = k1 * 0.5 * (e_f.x + x_b) + k2 * e_f.x;
            let w = match params.speed_feedforward {
                SpeedFeedforward::Neighbours => 0.5 * k1,
                SpeedFeedforward::Front => 0.0,
            };
            let v_t = (1.0 - w) * front.twist.v + w * b.twist.v;
            (x_e, Some(x_b), v_t)
        }
        None => (e_f.x, None, front.twist.v),
    };
    NeighbourErrors {
        error: ErrorState {
            x: x_e,
            y: e_f.y - params.lateral_offset,
            theta: wrap_angle(e_f.theta - params.heading_offset),
        },
        front: e_f,
        back_x,
        feedforward: Twist {
            v: v_t,
            omega: kappa * v_t,
        },
    }
}

/// What a pursuer keeps between steps to compute its errors: the recorded
/// path of the robot in front.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Referencing {
    history: PathHistory,
    /// Low-pass filtered speeds of the robot in front and behind.
    front_v: Option<f64>,
    back_v: Option<f64>,
}

impl Referencing {
    /// A pursuer that has not heard from its neighbours yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records the front robot's state heard `dt` seconds after the previous
    /// one, and returns the errors of the robot at `me`.
    pub fn update(
        &mut self,
        me: &Pose,
        front: &NeighbourState,
        back: Option<&NeighbourState>,
        dt: f64,
        params: &PlatoonParams,
    ) -> NeighbourErrors {
        self.history
            .push(front.pose, front.twist, dt, params.spacing);
        let tau = params.speed_filter;
        let alpha = if tau > 0.0 { dt / (tau + dt) } else { 1.0 };
        let filter = |state: &mut Option<f64>, v: f64| -> f64 {
            let f = match *state {
                Some(prev) if v.is_finite() => prev + alpha * (v - prev),
                _ => v,
            };
            *state = Some(f);
            f
        };
        let gap = params.desired_gap(front.twist.v);
        let mut front = *front;
        front.twist.v = filter(&mut self.front_v, front.twist.v);
        let back = back.map(|b| {
            let mut b = *b;
            b.twist.v = filter(&mut self.back_v, b.twist.v);
            b
        });
        let (front, back) = (&front, back.as_ref());
        let target = self.history.point_behind(gap).unwrap_or(PathPoint {
            s: 0.0,
            pose: shift_along_arc(&front.pose, 0.0, -gap),
            twist: front.twist,
            curvature: 0.0,
        });
        neighbour_errors(me, &target, front, back, params)
    }

    /// The recorded path of the robot in front.
    pub fn history(&self) -> &PathHistory {
        &self.history
    }
}
