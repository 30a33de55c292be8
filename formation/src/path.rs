//! The recorded path of the robot in front (see [`crate::platoon`] for why
//! the spacing d is measured along it): measured poses with the arc length
//! integrated from the reported speeds, and the point d behind the newest
//! one with the path's heading and curvature from chords.

use std::collections::VecDeque;

use crate::robot::{integrate, wrap_angle, Pose, Twist};

/// Speed below which the curvature ω/v is replaced by ω·v/v₀² (m/s): equal
/// at |v| = v₀, going linearly to 0 when a robot stands (its path has no
/// defined curvature then, and ω/v would blow up). 5 cm/s is a sixth of the
/// paper's 0.3 m/s reference speed, so cruising curvature is exact.
const CURVATURE_SPEED_SCALE: f64 = 0.05;

/// Largest |κ| used, 1/m: a turn radius of 0.5 m, tighter than any scenario
/// path (the tightest, the figure-eight, has 3 m), so only the spikes of a
/// nearly standing robot are cut.
const MAX_CURVATURE: f64 = 2.0;

/// Arc-length increments below this (m) update the newest entry of a
/// [`PathHistory`] instead of adding one, so a standing robot does not fill
/// the buffer. 1 mm is a thirtieth of one step at cruise speed.
const MIN_ARC_STEP: f64 = 1e-3;

/// Chord length L (m) over which [`PathHistory::point_behind`] takes the
/// path's heading and curvature: the heading at s is the mean direction of
/// the chords P(s−L)→P(s) and P(s)→P(s+L), the curvature their angle over
/// L. On a circle both are exact (the mean chord direction is the tangent at
/// P(s)); turns of the robot in front shorter than L (its corrections, and
/// measurement noise) are averaged out instead of being copied (copied,
/// they grow from robot to robot with the high-gain explicit MPC). 0.5 m
/// attenuates the sinusoid scenario's 6 m wavelength by about 1 %.
pub const PATH_CHORD: f64 = 0.5;

/// Extra arc length (m) kept in a [`PathHistory`] beyond the spacing: the
/// chord behind the target point, plus a record step.
const HISTORY_MARGIN: f64 = PATH_CHORD + 0.1;

/// Chords shorter than this fraction of [`PATH_CHORD`] (at the newest end of
/// the record, or where the robot reversed) give no usable direction.
const MIN_CHORD_FRACTION: f64 = 0.25;

/// The curvature of a path traversed with twist `t`: κ = ω/v, replaced by
/// ω v/v₀² below v₀ = 5 cm/s, clamped to ±2 1/m (a 0.5 m turn radius).
pub fn path_curvature(t: Twist) -> f64 {
    let v0 = CURVATURE_SPEED_SCALE;
    let k = if t.v.abs() >= v0 {
        t.omega / t.v
    } else {
        t.omega * t.v / (v0 * v0)
    };
    if k.is_finite() {
        k.clamp(-MAX_CURVATURE, MAX_CURVATURE)
    } else {
        0.0
    }
}

/// The pose `s` metres further along the arc of curvature `kappa` through
/// `pose` (backwards for s < 0), with the arc's tangent as heading.
pub fn shift_along_arc(pose: &Pose, kappa: f64, s: f64) -> Pose {
    integrate(
        *pose,
        Twist {
            v: 1.0,
            omega: kappa,
        },
        s,
    )
}

/// One point of a neighbour's path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Arc length from the start of the record, m.
    pub s: f64,
    /// The pose: measured position; heading as measured (records) or of the
    /// path ([`PathHistory::point_behind`]).
    pub pose: Pose,
    /// The twist reported with it (interpolated between records).
    pub twist: Twist,
    /// Curvature of the path there, 1/m ([`path_curvature`] of the twist for
    /// records; from chords for [`PathHistory::point_behind`]).
    pub curvature: f64,
}

/// The recent path of the robot in front: measured poses with the arc length
/// integrated from the speeds it reported (odometry, not the noisy
/// positions), covering at least the spacing d.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathHistory {
    points: VecDeque<PathPoint>,
}

impl PathHistory {
    /// An empty history.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records the neighbour's newest measured pose and reported twist;
    /// `dt` is the time since the previous record (the neighbour moved
    /// `twist.v · dt` along its path in between). Keeps `spacing` plus a
    /// margin of path behind the newest point.
    pub fn push(&mut self, pose: Pose, twist: Twist, dt: f64, spacing: f64) {
        let ds = if twist.v.is_finite() && dt.is_finite() {
            twist.v * dt
        } else {
            0.0
        };
        let Some(last) = self.points.back().copied() else {
            self.points.push_back(PathPoint {
                s: 0.0,
                pose,
                twist,
                curvature: path_curvature(twist),
            });
            return;
        };
        let s = last.s + ds;
        // Reversing retraces the path: forget the part driven back over.
        while self.points.len() > 1 && self.points.back().is_some_and(|p| p.s > s) {
            self.points.pop_back();
        }
        let newest = PathPoint {
            s,
            pose,
            twist,
            curvature: path_curvature(twist),
        };
        let several = self.points.len() > 1;
        match self.points.back_mut() {
            Some(b) if (s - b.s).abs() < MIN_ARC_STEP && several => {
                // Hardly moved: refresh the newest point, keep its arc length.
                *b = PathPoint { s: b.s, ..newest }
            }
            _ => self.points.push_back(newest),
        }
        let keep_from = s - spacing - HISTORY_MARGIN;
        while self.points.len() > 2 && self.points.get(1).is_some_and(|p| p.s <= keep_from) {
            self.points.pop_front();
        }
    }

    /// Number of recorded points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether nothing was recorded yet.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The newest point, if any.
    pub fn newest(&self) -> Option<&PathPoint> {
        self.points.back()
    }

    /// The index of the first record with arc length ≥ `s`, for
    /// `oldest < s < newest` (so 1 ≤ i < len): an interpolation guess (the
    /// records are nearly evenly spaced, one per step) corrected by walking,
    /// which is exact for any spacing.
    fn locate(&self, s: f64, oldest: f64, newest: f64) -> usize {
        let last = self.points.len() - 1;
        let guess = ((s - oldest) / (newest - oldest) * last as f64) as usize;
        let mut i = guess.clamp(1, last);
        while i < last && self.points[i].s < s {
            i += 1;
        }
        while i > 1 && self.points[i - 1].s >= s {
            i -= 1;
        }
        i
    }

    /// The record at arc length `s`: position, measured heading and reported
    /// twist interpolated between records (one search); outside the record
    /// the path goes straight on from its ends, with the end's twist.
    fn interpolate(&self, s: f64) -> Option<PathPoint> {
        let oldest = *self.points.front()?;
        let newest = *self.points.back()?;
        let straight_on = |p: &PathPoint| PathPoint {
            s,
            pose: shift_along_arc(&p.pose, 0.0, s - p.s),
            ..*p
        };
        if s <= oldest.s {
            return Some(straight_on(&oldest));
        }
        if s >= newest.s {
            return Some(straight_on(&newest));
        }
        let i = self.locate(s, oldest.s, newest.s);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let w = if b.s > a.s {
            (s - a.s) / (b.s - a.s)
        } else {
            1.0
        };
        let lerp = |x: f64, y: f64| x + w * (y - x);
        Some(PathPoint {
            s,
            pose: Pose {
                x: lerp(a.pose.x, b.pose.x),
                y: lerp(a.pose.y, b.pose.y),
                theta: a.pose.theta + w * wrap_angle(b.pose.theta - a.pose.theta),
            },
            twist: Twist {
                v: lerp(a.twist.v, b.twist.v),
                omega: lerp(a.twist.omega, b.twist.omega),
            },
            curvature: lerp(a.curvature, b.curvature),
        })
    }

    /// The point `d` metres behind the newest one along the recorded path:
    /// the position interpolated between records, the heading and curvature
    /// of the path from chords of length [`PATH_CHORD`] (falling back to the
    /// recorded heading and reported twist where a chord is too short).
    /// Before the record is that long, the path is extended straight back
    /// from its oldest pose (the robots start on a line).
    pub fn point_behind(&self, d: f64) -> Option<PathPoint> {
        let newest = *self.points.back()?;
        let s = newest.s - d;
        let here = self.interpolate(s)?;
        let (x, y) = (here.pose.x, here.pose.y);
        let l = PATH_CHORD;
        let back = self.interpolate(s - l)?.pose;
        let ahead_len = l.min(newest.s - s);
        let ahead = self.interpolate(s + ahead_len)?.pose;
        let chord = |from: &Pose, to: &Pose| {
            let (dx, dy) = (to.x - from.x, to.y - from.y);
            (dx.hypot(dy) >= MIN_CHORD_FRACTION * l).then(|| dy.atan2(dx))
        };
        let (theta, curvature) = match (chord(&back, &here.pose), chord(&here.pose, &ahead)) {
            (Some(t1), Some(t2)) => {
                let turn = wrap_angle(t2 - t1);
                (t1 + 0.5 * turn, turn / (0.5 * (l + ahead_len)))
            }
            (Some(t1), None) => (t1, path_curvature(here.twist)),
            _ => (here.pose.theta, path_curvature(here.twist)),
        };
        Some(PathPoint {
            s,
            pose: Pose { x, y, theta },
            twist: here.twist,
            curvature: curvature.clamp(-MAX_CURVATURE, MAX_CURVATURE),
        })
    }
}
