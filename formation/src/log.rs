//! The record of a platoon run: every robot's pose, command and errors at
//! every step. Produced by [`crate::simulate`] (and by the networked run),
//! consumed by [`crate::Metrics::from_log`] and [`crate::write_outputs`].

use serde::{Deserialize, Serialize};

use crate::controller::CommandSource;
use crate::error::FormationError;
use crate::robot::{Pose, Twist};
use crate::tracking::ErrorState;

/// One robot at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSample {
    /// True pose at the start of the step.
    pub pose: Pose,
    /// The pose the robot's controller and its neighbours used: the
    /// estimate, or the measurement (the true pose when it is perfect).
    pub estimate: Pose,
    /// The measurement that arrived at this step, if a frame did.
    pub measured: Option<Pose>,
    /// The twist applied over the step (after every limit).
    pub command: Twist,
    /// The error-model input u = (u_v, u_ω) (zero for the leader).
    pub u: [f64; 2],
    /// The neighbour-referenced error (eq. 18-27) from the true poses (zero
    /// for the leader).
    pub error: ErrorState,
    /// The error the robot's controller saw (from the estimates; equal to
    /// `error` with a perfect measurement; zero for the leader).
    pub seen: ErrorState,
    /// The keep-distance error (eq. 19: gap to the robot in front along its
    /// path, minus d) from the true poses, m; 0 for the leader. With K1 > 0
    /// the controller's x_e mixes it with the keep-in-the-middle term, so
    /// this is the physical spacing error to report besides x_e.
    pub spacing_error: f64,
    /// Whether the command was at or clipped by an input, velocity or
    /// wheel limit.
    pub saturated: bool,
    /// Which rule produced the command (the leader's is [`CommandSource::Law`]).
    pub source: CommandSource,
}

/// Message counters of a networked run (all zero in simulation).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MessageStats {
    /// Datagrams sent by all agents.
    pub sent: u64,
    /// Datagrams received and accepted.
    pub received: u64,
    /// Datagrams lost (by the fault layer or the network).
    pub dropped: u64,
    /// Datagrams rejected by the decoder (malformed).
    pub rejected: u64,
    /// Datagrams discarded as older than what the agent already had.
    pub stale: u64,
    /// Datagrams still in flight when the run ended: transmitted for a step
    /// that never came (the last step's, which no step follows to read) or
    /// still held back by the fault layer. Without faults, sent = received
    /// + in flight (one per link and direction).
    #[serde(default)]
    pub in_flight: u64,
    /// Mean age of the neighbour data the agents used, s (networked runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_age: Option<f64>,
    /// Largest age of the neighbour data the agents used, s (networked runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_age: Option<f64>,
}

/// What was run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMeta {
    /// Controller name (`empc`, `dlqr`, ...).
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Number of robots, leader included.
    pub robots: usize,
    /// Sampling time, s.
    pub dt: f64,
    /// Spacing d, m.
    pub spacing: f64,
}

/// The record of a run: `steps × robots` samples, row-major by step.
#[derive(Debug, Clone, PartialEq)]
pub struct RunLog {
    /// What was run.
    pub meta: RunMeta,
    /// Message counters (zero in simulation).
    pub messages: MessageStats,
    times: Vec<f64>,
    samples: Vec<RobotSample>,
}

impl RunLog {
    /// An empty log; fails if there are fewer than 2 robots or `dt` is not positive.
    pub fn new(meta: RunMeta) -> Result<Self, FormationError> {
        if meta.robots < 2 {
            return Err(FormationError::Config(format!(
                "robots: a platoon needs at least 2 robots, got {}",
                meta.robots
            )));
        }
        if !(meta.dt.is_finite() && meta.dt > 0.0) {
            return Err(FormationError::Config(format!(
                "dt: must be finite and positive, got {}",
                meta.dt
            )));
        }
        Ok(Self {
            meta,
            messages: MessageStats::default(),
            times: Vec::new(),
            samples: Vec::new(),
        })
    }

    /// Reserves room for `steps` more steps (avoids regrowing the log).
    pub fn reserve(&mut self, steps: usize) {
        self.times.reserve(steps);
        self.samples.reserve(steps.saturating_mul(self.meta.robots));
    }

    /// Appends one step at time `t`: exactly one sample per robot, leader first.
    pub fn push_step(&mut self, t: f64, robots: &[RobotSample]) -> Result<(), FormationError> {
        if robots.len() != self.meta.robots {
            return Err(FormationError::Config(format!(
                "run log: step at t = {t} has {} samples, expected {}",
                robots.len(),
                self.meta.robots
            )));
        }
        self.times.push(t);
        self.samples.extend_from_slice(robots);
        Ok(())
    }

    /// Number of logged steps.
    pub fn steps(&self) -> usize {
        self.times.len()
    }

    /// Time of each step, s.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// All robots at step `k` (leader first); empty if `k` is out of range.
    pub fn step(&self, k: usize) -> &[RobotSample] {
        let n = self.meta.robots;
        self.samples.get(k * n..(k + 1) * n).unwrap_or(&[])
    }

    /// Robot `j`'s samples over the run, in time order.
    pub fn robot(&self, j: usize) -> impl Iterator<Item = &RobotSample> + '_ {
        let n = self.meta.robots;
        let count = if j < n { self.steps() } else { 0 };
        self.samples.iter().skip(j).step_by(n.max(1)).take(count)
    }
}
