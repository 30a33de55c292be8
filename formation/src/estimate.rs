//! Pose measurement and estimation: a camera-like measurement model and an
//! extended Kalman filter on the unicycle model driven by the applied inputs.
//!
//! # The measurement model ([`MeasurementModel`], [`Camera`])
//!
//! The paper's robots are localised by vision. A [`Camera`] takes a frame of
//! every robot's true pose every [`MeasurementModel::frame_period`] seconds
//! (rounded to whole sampling steps; at most one frame per step) and
//! delivers it [`MeasurementModel::latency`] seconds later (rounded to whole
//! steps, so a frame taken at step k arrives at step k + m). Each measured
//! pose is the true one plus independent Gaussian noise of σ
//! [`MeasurementModel::position`] in x and y and [`MeasurementModel::heading`]
//! in θ. With probability [`MeasurementModel::outlier_probability`] a robot's
//! measurement in a frame is instead an outlier (a mismatched marker): the
//! true pose displaced uniformly within ±[`MeasurementModel::outlier_size`]
//! in x and y and ±π in θ. The frame at step 0 arrives without delay: the
//! robots stand still before the start, so a delayed frame of that instant
//! shows the same poses.
//!
//! # The estimator ([`PoseEstimator`])
//!
//! Each robot estimates its own pose s = (x, y, θ) with an extended Kalman
//! filter ([`Ekf`]): between frames it predicts with the twist it applied
//! over the step (the exact unicycle arc of [`crate::robot::integrate`]),
//! and with its Jacobian F = [[1, 0, −Δy], [0, 1, Δx], [0, 0, 1]] (the arc's
//! displacement (Δx, Δy) turns with θ), adding the process noise
//! [`ProcessNoise`] per step (wheel slip and everything else the model
//! does not know); a frame z corrects it with the gain K = P (P + R)⁻¹, R
//! the measurement model's covariance, the heading innovation wrapped to
//! (−π, π]. A measurement whose innovation has a squared Mahalanobis
//! distance above [`OUTLIER_GATE`] is rejected (counted in
//! [`EstimatorStats::rejected`]). A frame that arrives m steps late corrects
//! the estimate of the step it was taken at, kept in a short history, and
//! the correction is carried forward by predicting again with the twists
//! applied since ([`PoseEstimator::step`]).
//!
//! With [`EstimatorKind::Raw`] the robot uses the latest measurement as it
//! is (held between frames, as old as the latency makes it).

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::robot::{integrate, wrap_angle, Pose, Twist};

/// Squared Mahalanobis distance of the innovation above which a measurement
/// is rejected as an outlier: the 99.9 % quantile of the χ² distribution
/// with 3 degrees of freedom (16.27), so one good measurement in a thousand
/// is lost while a marker mismatch of decimetres is always caught.
pub const OUTLIER_GATE: f64 = 16.27;

/// Smallest measurement σ the filter assumes, m or rad: a noise-free model
/// (σ = 0) would make R singular and the filter trust the measurement
/// infinitely; 0.1 mm / 0.1 mrad is below anything a camera resolves.
pub const MIN_MEASUREMENT_SIGMA: f64 = 1e-4;

/// Default half-width of an outlier's position error, m: half a metre, a
/// marker confused with a neighbour's (1 m away) or with clutter nearby.
pub const DEFAULT_OUTLIER_SIZE: f64 = 0.5;

/// The camera-like pose measurement of every robot (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasurementModel {
    /// σ of the measured x and y, m.
    pub position: f64,
    /// σ of the measured heading, rad.
    pub heading: f64,
    /// Time between frames, s; 0 (or anything up to one sampling step): a
    /// frame every step.
    pub frame_period: f64,
    /// Time from a frame being taken to its arrival, s (0: at once).
    pub latency: f64,
    /// Probability that one robot's measurement in a frame is an outlier.
    pub outlier_probability: f64,
    /// Half-width of an outlier's position error, m.
    pub outlier_size: f64,
}

impl MeasurementModel {
    /// Whether the measurement differs from the true pose at every step
    /// (noise, a frame rate below the control rate, latency or outliers):
    /// then an estimator is worth running.
    pub fn is_imperfect(&self, dt: f64) -> bool {
        self.position > 0.0
            || self.heading > 0.0
            || self.period_steps(dt) > 1
            || self.latency_steps(dt) > 0
            || self.outlier_probability > 0.0
    }

    /// Steps between frames (at least 1).
    pub fn period_steps(&self, dt: f64) -> usize {
        ((self.frame_period / dt).round() as usize).max(1)
    }

    /// Steps from a frame being taken to its arrival.
    pub fn latency_steps(&self, dt: f64) -> usize {
        (self.latency / dt).round() as usize
    }

    /// The measurement covariance R the filter assumes, diag(σ_p², σ_p², σ_θ²)
    /// with σ at least [`MIN_MEASUREMENT_SIGMA`].
    pub fn covariance(&self) -> Matrix3<f64> {
        let p = self.position.max(MIN_MEASUREMENT_SIGMA).powi(2);
        let h = self.heading.max(MIN_MEASUREMENT_SIGMA).powi(2);
        Matrix3::from_diagonal(&Vector3::new(p, p, h))
    }

    /// Checks every field; the message names the offending one.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("noise.position", self.position),
            ("noise.heading", self.heading),
            ("noise.frame_period", self.frame_period),
            ("noise.latency", self.latency),
            ("noise.outlier_size", self.outlier_size),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name}: must be finite and non-negative, got {v}"));
            }
        }
        let p = self.outlier_probability;
        if !(0.0..=1.0).contains(&p) {
            return Err(format!(
                "noise.outlier_probability: must lie in [0, 1], got {p}"
            ));
        }
        Ok(())
    }
}

/// One measured pose as it arrives: the pose and the step it was taken at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The measured pose.
    pub pose: Pose,
    /// The sampling step the frame was taken at.
    pub taken: u64,
}

/// The camera of [`MeasurementModel`]: frames in flight and their delivery.
#[derive(Debug, Clone)]
pub struct Camera {
    model: MeasurementModel,
    period: u64,
    latency: u64,
    in_flight: VecDeque<(u64, Vec<Pose>)>,
}

impl Camera {
    /// A camera of `model` at sampling time `dt`.
    pub fn new(model: MeasurementModel, dt: f64) -> Self {
        Self {
            model,
            period: model.period_steps(dt) as u64,
            latency: model.latency_steps(dt) as u64,
            in_flight: VecDeque::new(),
        }
    }

    /// Step `k` with the true poses `truth`: takes a frame if one is due and
    /// returns the frame that arrives now, if any (one measurement per
    /// robot). The noise is drawn from `rng` at the moment the frame is
    /// taken, robot by robot (x, y, θ, then the outlier draws when outliers
    /// are on).
    pub fn step(
        &mut self,
        k: u64,
        truth: &[Pose],
        rng: &mut ChaCha8Rng,
    ) -> Option<Vec<Measurement>> {
        if k.is_multiple_of(self.period) {
            let frame: Vec<Pose> = truth.iter().map(|p| self.measure(*p, rng)).collect();
            // The frame of the standing start arrives at once (module docs).
            let due = if k == 0 { 0 } else { k + self.latency };
            self.in_flight.push_back((due, frame));
        }
        let mut arrived = None;
        while self.in_flight.front().is_some_and(|(due, _)| *due <= k) {
            arrived = self.in_flight.pop_front();
        }
        arrived.map(|(due, frame)| {
            let taken = if due == 0 { 0 } else { due - self.latency };
            frame
                .into_iter()
                .map(|pose| Measurement { pose, taken })
                .collect()
        })
    }

    fn measure(&self, p: Pose, rng: &mut ChaCha8Rng) -> Pose {
        let m = self.model;
        let mut z = p;
        if m.position > 0.0 || m.heading > 0.0 {
            z.x += m.position * crate::sim::standard_normal(rng);
            z.y += m.position * crate::sim::standard_normal(rng);
            z.theta += m.heading * crate::sim::standard_normal(rng);
        }
        if m.outlier_probability > 0.0 && rng.random::<f64>() < m.outlier_probability {
            let h = m.outlier_size;
            z.x = p.x + rng.random_range(-1.0..=1.0) * h;
            z.y = p.y + rng.random_range(-1.0..=1.0) * h;
            z.theta = wrap_angle(p.theta + rng.random_range(-1.0..=1.0) * std::f64::consts::PI);
        }
        z
    }
}

/// Process noise of the filter per sampling step: independent Gaussian
/// increments of σ `position` in x and y and `heading` in θ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    /// σ of the position increment per step, m.
    pub position: f64,
    /// σ of the heading increment per step, rad.
    pub heading: f64,
}

impl ProcessNoise {
    /// The filter's default: 0.1 mm and 0.2 mrad per 0.1 s step. At the
    /// cruise speed (3 cm per step) that is a slip of 0.3 % of the distance
    /// and a heading random walk of 0.6 mrad/√s: wheel speeds tracked
    /// closed loop from encoders, as on the paper's robots, on a hard floor
    /// (the simulated plant has no slip at all; a plant that slips more
    /// needs a larger value, `--process-noise`, `--process-heading-noise`).
    /// It is the knob between smoothing and following: a larger value passes
    /// more of the camera's noise on to the explicit MPC, whose high gain
    /// turns it into saturated inputs and heading wobble; this value keeps
    /// both near those of a run on the true poses (README, "Pose
    /// measurement and the Kalman filter", has the figures).
    pub const DEFAULT: ProcessNoise = ProcessNoise {
        position: 1e-4,
        heading: 2e-4,
    };

    /// The covariance Q per step.
    pub fn covariance(&self) -> Matrix3<f64> {
        let p = self.position.powi(2);
        Matrix3::from_diagonal(&Vector3::new(p, p, self.heading.powi(2)))
    }
}

impl Default for ProcessNoise {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// An extended Kalman filter of one robot's pose on the unicycle model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ekf {
    /// The estimate (x, y, θ).
    pub state: Vector3<f64>,
    /// Its covariance.
    pub covariance: Matrix3<f64>,
}

impl Ekf {
    /// A filter started at the measurement `z` with covariance `r` (that of
    /// the measurement).
    pub fn new(z: Pose, r: Matrix3<f64>) -> Self {
        Self {
            state: Vector3::new(z.x, z.y, z.theta),
            covariance: r,
        }
    }

    /// The estimate as a pose.
    pub fn pose(&self) -> Pose {
        Pose::new(self.state[0], self.state[1], self.state[2])
    }

    /// Predicts over `dt` seconds of `twist` (the exact arc) with process
    /// noise `q`.
    pub fn predict(&mut self, twist: Twist, dt: f64, q: &Matrix3<f64>) {
        let p0 = self.pose();
        let p1 = integrate(p0, twist, dt);
        let (dx, dy) = (p1.x - p0.x, p1.y - p0.y);
        let f = Matrix3::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0);
        self.state = Vector3::new(p1.x, p1.y, p1.theta);
        self.covariance = f * self.covariance * f.transpose() + q;
    }

    /// Corrects with measurement `z` of covariance `r`, unless its squared
    /// Mahalanobis distance exceeds `gate`; returns whether it was used.
    pub fn correct(&mut self, z: Pose, r: &Matrix3<f64>, gate: f64) -> bool {
        let nu = Vector3::new(
            z.x - self.state[0],
            z.y - self.state[1],
            wrap_angle(z.theta - self.state[2]),
        );
        let s = self.covariance + r;
        let Some(s_inv) = s.try_inverse() else {
            return false;
        };
        if (nu.transpose() * s_inv * nu)[0] > gate {
            return false;
        }
        let k = self.covariance * s_inv;
        self.state += k * nu;
        self.state[2] = wrap_angle(self.state[2]);
        // Joseph form: stays symmetric and positive definite in rounding.
        let i_k = Matrix3::identity() - k;
        self.covariance = i_k * self.covariance * i_k.transpose() + k * r * k.transpose();
        true
    }
}

/// Which pose a robot's controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EstimatorKind {
    /// The [`Ekf`] estimate.
    #[default]
    Kalman,
    /// The latest measurement as it is.
    Raw,
}

/// Counters of a [`PoseEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimatorStats {
    /// Measurements used.
    pub used: u64,
    /// Measurements rejected by the outlier gate.
    pub rejected: u64,
}

/// One robot's pose estimator: the [`Ekf`] with the history that lets late
/// frames correct the step they were taken at, or the raw measurement.
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    kind: EstimatorKind,
    r: Matrix3<f64>,
    q: Matrix3<f64>,
    dt: f64,
    /// The filter now (`None` before the first measurement).
    now: Option<Ekf>,
    /// The step `now` belongs to.
    step: u64,
    /// (step i, filter at step i, twist applied from i to i + 1), oldest
    /// first, as far back as the latency reaches.
    history: VecDeque<(u64, Ekf, Twist)>,
    depth: usize,
    raw: Option<Pose>,
    stats: EstimatorStats,
}

impl PoseEstimator {
    /// An estimator of `kind` for measurements of `model` at sampling time
    /// `dt`, with process noise `process`.
    pub fn new(
        kind: EstimatorKind,
        model: &MeasurementModel,
        process: ProcessNoise,
        dt: f64,
    ) -> Self {
        let depth = model.latency_steps(dt) + 1;
        Self {
            kind,
            r: model.covariance(),
            q: process.covariance(),
            dt,
            now: None,
            step: 0,
            history: VecDeque::with_capacity(depth + 1),
            depth,
            raw: None,
            stats: EstimatorStats::default(),
        }
    }

    /// The estimate at step `k` after the robot applied `applied` over the
    /// step before and `measurement` arrived now (if a frame did). Before
    /// the first measurement there is no estimate.
    pub fn step(
        &mut self,
        k: u64,
        applied: Twist,
        measurement: Option<Measurement>,
    ) -> Option<Pose> {
        if self.kind == EstimatorKind::Raw {
            if let Some(m) = measurement {
                self.raw = Some(m.pose);
                self.stats.used += 1;
            }
            return self.raw;
        }
        if let Some(mut f) = self.now {
            for _ in self.step..k {
                self.history.push_back((self.step, f, applied));
                f.predict(applied, self.dt, &self.q);
                self.step += 1;
            }
            while self.history.len() > self.depth {
                self.history.pop_front();
            }
            self.now = Some(f);
        }
        if let Some(m) = measurement {
            self.correct(k, m);
        }
        self.now.map(|f| f.pose())
    }

    fn correct(&mut self, k: u64, m: Measurement) {
        let Some(now) = self.now else {
            self.now = Some(Ekf::new(m.pose, self.r));
            self.step = k;
            self.stats.used += 1;
            return;
        };
        if m.taken >= self.step {
            let mut f = now;
            self.count(f.correct(m.pose, &self.r, OUTLIER_GATE));
            self.now = Some(f);
            return;
        }
        // A late frame: correct the step it was taken at, then predict again.
        let Some(start) = self.history.iter().position(|(i, _, _)| *i == m.taken) else {
            return; // older than the history reaches: of no use any more
        };
        let mut f = self.history[start].1;
        self.count(f.correct(m.pose, &self.r, OUTLIER_GATE));
        for h in self.history.iter_mut().skip(start) {
            h.1 = f;
            f.predict(h.2, self.dt, &self.q);
        }
        self.now = Some(f);
    }

    fn count(&mut self, used: bool) {
        if used {
            self.stats.used += 1;
        } else {
            self.stats.rejected += 1;
        }
    }

    /// The filter's current state and covariance (`None` for the raw kind
    /// or before the first measurement).
    pub fn filter(&self) -> Option<&Ekf> {
        self.now.as_ref()
    }

    /// Measurements used and rejected so far.
    pub fn stats(&self) -> EstimatorStats {
        self.stats
    }
}
