//! The closed loop of a simulated platoon.
//!
//! Each sampling step k (period `dt`):
//! 1. with a perfect measurement every robot's true pose is used; otherwise
//!    the camera of [`MeasurementModel`] may deliver a frame (noise, frame
//!    rate, latency, outliers: [`crate::estimate`]), and each robot's
//!    [`PoseEstimator`] (the Kalman filter, unless
//!    [`SimConfig::estimator`] is [`EstimatorKind::Raw`]) turns it and the
//!    twist the robot applied over the last step into its pose estimate;
//!    every robot sees the same estimate of a given robot;
//! 2. the leader takes its scenario twist; each pursuer j computes its
//!    neighbour-referenced errors (eq. 18-27) from the measured poses of
//!    j−1, j, j+1 and the twists j−1 and j+1 sent at step k−1 (the
//!    communicated inputs are one step old, as over a network), and its
//!    local controller gives the command;
//! 3. the wheel limits are applied and every robot moves by the exact
//!    unicycle solution over `dt` ([`crate::robot::integrate`]), with its
//!    wheels' optional random slip ([`SimConfig::wheel_slip`]); the robot
//!    reports (and its filter predicts with) the twist it commanded.
//!
//! The log holds the true poses and the errors computed from them, and
//! what each robot's controller used (the estimate, the arrived measurement).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::controller::{CommandSource, GeneratedController, LocalController, LocalControllerKind};
use crate::error::FormationError;
pub use crate::estimate::MeasurementModel;
use crate::estimate::{Camera, EstimatorKind, PoseEstimator, ProcessNoise};
use crate::log::{RobotSample, RunLog, RunMeta};
use crate::platoon::{NeighbourErrors, NeighbourState, PlatoonParams, Referencing};
use crate::robot::{integrate, Pose, RobotParams, Twist};
use crate::scenario::Scenario;

/// Largest platoon accepted (memory of the log grows with robots × steps).
pub const MAX_ROBOTS: usize = 1000;

/// The initial placement: pursuer j starts `gap`·j behind the leader on the
/// leader's initial line (`gap` = d unless given), displaced uniformly within
/// ±`position` (m, in x and y) and ±`heading` (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementError {
    /// Half-width of the position error, m.
    pub position: f64,
    /// Half-width of the heading error, rad.
    pub heading: f64,
    /// Initial spacing between robots, m; `None`: the platoon's d.
    pub gap: Option<f64>,
}

impl Default for PlacementError {
    /// ±10 cm and ±0.1 rad at spacing d.
    fn default() -> Self {
        Self {
            position: 0.1,
            heading: 0.1,
            gap: None,
        }
    }
}

/// Everything that defines a simulated run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Robots, leader included (2 ..= [`MAX_ROBOTS`]).
    pub robots: usize,
    /// The leader's scenario.
    pub scenario: Scenario,
    /// Sampling time, s (the controllers were designed for 0.1 s).
    pub dt: f64,
    /// Number of steps; `None`: the scenario's default duration.
    pub steps: Option<usize>,
    /// Platoon geometry and weights.
    pub platoon: PlatoonParams,
    /// Robot geometry and limits.
    pub robot: RobotParams,
    /// The pose measurement (noise, frame rate, latency, outliers).
    pub noise: MeasurementModel,
    /// Initial placement errors.
    pub placement: PlacementError,
    /// Seed of the placement and noise generator.
    pub seed: u64,
    /// What each robot makes of an imperfect measurement
    /// ([`MeasurementModel::is_imperfect`]): the Kalman filter (default) or
    /// the raw measurement. A perfect measurement is used as it is.
    pub estimator: EstimatorKind,
    /// The Kalman filter's process noise.
    pub process_noise: ProcessNoise,
    /// σ of the relative error of each wheel's actual speed against its
    /// command, drawn anew every step ([`slipped`]); 0: the robots move
    /// exactly as commanded.
    pub wheel_slip: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            robots: 3,
            scenario: Scenario::Straight,
            dt: 0.1,
            steps: None,
            platoon: PlatoonParams::default(),
            robot: RobotParams::default(),
            noise: MeasurementModel::default(),
            placement: PlacementError::default(),
            seed: 1,
            estimator: EstimatorKind::Kalman,
            process_noise: ProcessNoise::DEFAULT,
            wheel_slip: 0.0,
        }
    }
}

impl SimConfig {
    /// The default run of `robots` robots on `scenario` with the platoon
    /// parameters tuned for `kind` ([`LocalControllerKind::platoon_params`], d = 1 m).
    pub fn tuned(kind: LocalControllerKind, robots: usize, scenario: Scenario) -> Self {
        Self {
            robots,
            scenario,
            platoon: kind.platoon_params(1.0),
            ..Self::default()
        }
    }

    /// Checks every parameter; the message names the offending one.
    pub fn validate(&self) -> Result<(), FormationError> {
        let bad = |m: String| Err(FormationError::Config(m));
        if !(2..=MAX_ROBOTS).contains(&self.robots) {
            return bad(format!(
                "robots: must lie in 2..={MAX_ROBOTS}, got {}",
                self.robots
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad(format!("dt: must be finite and positive, got {}", self.dt));
        }
        if self.steps == Some(0) {
            return bad("steps: must be at least 1".into());
        }
        self.noise.validate().map_err(FormationError::Config)?;
        for (name, v) in [
            ("process_noise.position", self.process_noise.position),
            ("process_noise.heading", self.process_noise.heading),
            ("wheel_slip", self.wheel_slip),
            ("placement.position", self.placement.position),
            ("placement.heading", self.placement.heading),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name}: must be finite and non-negative, got {v}"));
            }
        }
        if let Some(g) = self.placement.gap {
            if !(g.is_finite() && g > 0.0) {
                return bad(format!(
                    "placement.gap: must be finite and positive, got {g}"
                ));
            }
        }
        self.platoon.validate().map_err(FormationError::Config)?;
        self.robot.validate().map_err(FormationError::Config)?;
        Ok(())
    }

    /// The number of steps the run takes.
    pub fn step_count(&self) -> usize {
        self.steps
            .unwrap_or_else(|| (self.scenario.default_duration() / self.dt).round() as usize)
            .max(1)
    }

    /// The initial poses, leader first: robot j at (−j·gap, 0) heading +x,
    /// pursuers displaced by seeded uniform placement errors.
    pub fn initial_poses(&self, rng: &mut ChaCha8Rng) -> Vec<Pose> {
        let d = self.placement.gap.unwrap_or(self.platoon.spacing);
        let p = self.placement;
        (0..self.robots)
            .map(|j| {
                let mut pose = Pose::new(-(j as f64) * d, 0.0, 0.0);
                if j > 0 {
                    pose.x += uniform(rng, p.position);
                    pose.y += uniform(rng, p.position);
                    pose.theta += uniform(rng, p.heading);
                }
                pose
            })
            .collect()
    }
}

/// A uniform sample in [−h, h] (0 when h = 0, without drawing).
fn uniform(rng: &mut ChaCha8Rng, h: f64) -> f64 {
    if h > 0.0 {
        rng.random_range(-h..=h)
    } else {
        0.0
    }
}

/// The twist a robot actually drives when it commands `twist` with wheel
/// slip σ `slip`: each wheel's speed times (1 + σ·n), n standard normal,
/// drawn from `rng` (left, then right; nothing drawn when `slip` is 0).
pub fn slipped(robot: &RobotParams, twist: Twist, slip: f64, rng: &mut ChaCha8Rng) -> Twist {
    if slip == 0.0 {
        return twist;
    }
    let mut w = robot.wheel_speeds(twist);
    w.left *= 1.0 + slip * standard_normal(rng);
    w.right *= 1.0 + slip * standard_normal(rng);
    robot.twist(w)
}

/// A standard normal sample (Box-Muller; the rand crate alone has no normal
/// distribution). Shared with the networked plant, which must draw the same
/// noise as the simulator.
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]: ln is finite
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The neighbour-referenced errors of a whole platoon from poses that a
/// single observer sees (the true poses, for the log): one [`Referencing`]
/// per pursuer.
#[derive(Debug, Clone, Default)]
pub struct PlatoonObserver {
    refs: Vec<Referencing>,
}

impl PlatoonObserver {
    /// An observer of `robots` robots (leader included).
    pub fn new(robots: usize) -> Self {
        Self {
            refs: vec![Referencing::new(); robots.saturating_sub(1)],
        }
    }

    /// The errors of every robot (index 0, the leader, all zero) at `poses`,
    /// given the twists each robot reported over the last `dt` seconds.
    /// Extra poses or twists beyond the observer's size are ignored.
    pub fn update(
        &mut self,
        poses: &[Pose],
        twists: &[Twist],
        dt: f64,
        params: &PlatoonParams,
    ) -> Vec<NeighbourErrors> {
        let n = poses.len().min(twists.len()).min(self.refs.len() + 1);
        let state = |i: usize| NeighbourState {
            pose: poses[i],
            twist: twists[i],
        };
        let mut out = vec![NeighbourErrors::default(); n];
        for j in 1..n {
            let back = (j + 1 < n).then(|| state(j + 1));
            out[j] = self.refs[j - 1].update(&poses[j], &state(j - 1), back.as_ref(), dt, params);
        }
        out
    }
}

/// Runs the closed loop of `config` with one local controller per pursuer
/// made by `make_controller(j)` (j = 1 … n−1); `controller_name` goes into
/// the log. See the module docs for the order of events in a step.
pub fn simulate<C, F>(
    config: &SimConfig,
    controller_name: &str,
    mut make_controller: F,
) -> Result<RunLog, FormationError>
where
    C: LocalController,
    F: FnMut(usize) -> C,
{
    config.validate()?;
    let n = config.robots;
    let dt = config.dt;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut poses = config.initial_poses(&mut rng);
    let mut controllers: Vec<C> = (1..n).map(&mut make_controller).collect();
    let mut log = RunLog::new(RunMeta {
        controller: controller_name.to_string(),
        scenario: config.scenario.name().to_string(),
        robots: n,
        dt,
        spacing: config.platoon.spacing,
    })?;

    log.reserve(config.step_count());
    // Before the first step every robot reports the leader's initial twist.
    let start = config.scenario.leader_twist(0.0);
    let mut sent: Vec<Twist> = vec![start; n];
    let mut measured = poses.clone();
    let mut row: Vec<RobotSample> = Vec::with_capacity(n);
    let mut refs = vec![Referencing::new(); n - 1];
    let mut truth = PlatoonObserver::new(n);
    let noisy = config.noise.is_imperfect(dt);
    let mut camera = Camera::new(config.noise, dt);
    let mut estimators: Vec<PoseEstimator> = (0..n)
        .map(|_| PoseEstimator::new(config.estimator, &config.noise, config.process_noise, dt))
        .collect();
    let mut arrived: Vec<Option<Pose>> = vec![None; n];

    for k in 0..config.step_count() {
        let t = k as f64 * dt;
        if noisy {
            let frame = camera.step(k as u64, &poses, &mut rng);
            for j in 0..n {
                let m = frame.as_ref().map(|f| f[j]);
                arrived[j] = m.map(|m| m.pose);
                // The frame of step 0 always arrives at once ([`Camera`]),
                // so every estimator has an estimate from step 0 on.
                if let Some(e) = estimators[j].step(k as u64, sent[j], m) {
                    measured[j] = e;
                }
            }
        } else {
            measured.copy_from_slice(&poses);
            for (a, p) in arrived.iter_mut().zip(&poses) {
                *a = Some(*p);
            }
        }

        let true_errors = if noisy {
            truth.update(&poses, &sent, dt, &config.platoon)
        } else {
            Vec::new()
        };
        row.clear();
        let (lead, lead_sat) = config.robot.saturate(config.scenario.leader_twist(t));
        row.push(RobotSample {
            pose: poses[0],
            estimate: measured[0],
            measured: arrived[0],
            command: lead,
            u: [0.0; 2],
            error: Default::default(),
            seen: Default::default(),
            spacing_error: 0.0,
            saturated: lead_sat,
            source: CommandSource::Law,
        });
        for j in 1..n {
            let front = NeighbourState {
                pose: measured[j - 1],
                twist: sent[j - 1],
            };
            let back = (j + 1 < n).then(|| NeighbourState {
                pose: measured[j + 1],
                twist: sent[j + 1],
            });
            let seen = refs[j - 1].update(&measured[j], &front, back.as_ref(), dt, &config.platoon);
            let out = controllers[j - 1].control(&seen.error, seen.feedforward);
            let (command, wheel_sat) = config.robot.saturate(out.command);
            let truth = if noisy { true_errors[j] } else { seen };
            row.push(RobotSample {
                pose: poses[j],
                estimate: measured[j],
                measured: arrived[j],
                command,
                u: out.u,
                error: truth.error,
                seen: seen.error,
                spacing_error: truth.front.x,
                saturated: out.saturated || wheel_sat,
                source: out.source,
            });
        }
        log.push_step(t, &row)?;
        for (j, s) in row.iter().enumerate() {
            let driven = slipped(&config.robot, s.command, config.wheel_slip, &mut rng);
            poses[j] = integrate(poses[j], driven, dt);
            sent[j] = s.command;
        }
    }
    Ok(log)
}

/// [`simulate`] with the generated controller of `kind` for every pursuer
/// ([`GeneratedController`]).
pub fn simulate_with(
    config: &SimConfig,
    kind: LocalControllerKind,
) -> Result<RunLog, FormationError> {
    let proto = GeneratedController::new(kind, &config.robot)?;
    simulate(config, kind.name(), |_| proto.clone())
}
