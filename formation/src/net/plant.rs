//! The plant: the robots' true motion, simulated apart from the agents.
//!
//! It holds the true poses, hands each agent the measurement of its own pose
//! that arrives at a step (the camera of [`crate::estimate::MeasurementModel`],
//! drawing the same noise as [`crate::simulate`]), applies the twists
//! the agents command by the exact unicycle solution
//! ([`crate::robot::integrate`]) and logs every step in the form of
//! [`crate::simulate`]: true poses and the neighbour-referenced errors
//! computed from them ([`PlatoonObserver`]), so that the metrics judge what
//! the platoon did, not what the agents believed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::controller::CommandSource;
use crate::estimate::{Camera, Measurement};
use crate::log::RobotSample;
use crate::robot::{integrate, Pose, Twist};
use crate::sim::{PlatoonObserver, SimConfig};

/// One agent's command for a step, as the plant receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuation {
    /// Twist to apply over the step.
    pub twist: Twist,
    /// Error-model input u of the agent's controller.
    pub u: [f64; 2],
    /// Whether a limit changed the command.
    pub saturated: bool,
    /// Which rule produced it.
    pub source: CommandSource,
    /// The pose the agent used (its estimate, or the measurement).
    pub estimate: Pose,
    /// The error the agent's controller saw (zero without front data).
    pub seen: crate::tracking::ErrorState,
}

/// True state of the platoon.
#[derive(Debug, Clone)]
pub struct Plant {
    config: SimConfig,
    rng: ChaCha8Rng,
    poses: Vec<Pose>,
    /// The twists applied over the previous step (the leader's initial twist
    /// before the first), as in [`crate::simulate`].
    last: Vec<Twist>,
    /// The errors from the true poses, as `simulate` logs them.
    observer: PlatoonObserver,
    camera: Camera,
    /// The frame that arrived at the current step, per robot.
    arrived: Vec<Option<Pose>>,
}

impl Plant {
    /// The platoon of `config` at its seeded initial placement, the same
    /// placement [`crate::simulate`] starts from.
    pub fn new(config: &SimConfig) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let poses = config.initial_poses(&mut rng);
        let start = config.scenario.leader_twist(0.0);
        Plant {
            config: config.clone(),
            rng,
            last: vec![start; poses.len()],
            observer: PlatoonObserver::new(poses.len()),
            camera: Camera::new(config.noise, config.dt),
            arrived: vec![None; poses.len()],
            poses,
        }
    }

    /// True poses now.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Twists applied over the previous step.
    pub fn last_twists(&self) -> &[Twist] {
        &self.last
    }

    /// Whether the measurement is imperfect
    /// ([`crate::estimate::MeasurementModel::is_imperfect`]): then the agents
    /// estimate their poses.
    pub fn imperfect(&self) -> bool {
        self.config.noise.is_imperfect(self.config.dt)
    }

    /// Each robot's measurement of its own pose that arrives at step `k`
    /// (call once per step, in order): the true pose if the measurement is
    /// perfect, else the camera's frame if one arrives.
    pub fn measure(&mut self, k: u64) -> Vec<Option<Measurement>> {
        let out: Vec<Option<Measurement>> = if self.imperfect() {
            match self.camera.step(k, &self.poses, &mut self.rng) {
                Some(frame) => frame.into_iter().map(Some).collect(),
                None => vec![None; self.poses.len()],
            }
        } else {
            self.poses
                .iter()
                .map(|&pose| Some(Measurement { pose, taken: k }))
                .collect()
        };
        self.arrived = out.iter().map(|m| m.map(|m| m.pose)).collect();
        out
    }

    /// The log row for this step with the agents' `commands` (leader
    /// first); call once per step, before [`Plant::advance`].
    pub fn samples(&mut self, commands: &[Actuation]) -> Vec<RobotSample> {
        let errors = self.observer.update(
            &self.poses,
            &self.last,
            self.config.dt,
            &self.config.platoon,
        );
        self.poses
            .iter()
            .zip(commands)
            .zip(errors)
            .enumerate()
            .map(|(j, ((pose, a), e))| RobotSample {
                pose: *pose,
                estimate: a.estimate,
                measured: self.arrived.get(j).copied().flatten(),
                command: a.twist,
                u: a.u,
                error: if j == 0 { Default::default() } else { e.error },
                seen: a.seen,
                spacing_error: if j == 0 { 0.0 } else { e.front.x },
                saturated: a.saturated,
                source: a.source,
            })
            .collect()
    }

    /// Move every robot over one step with its commanded twist, within the
    /// wheel limits.
    pub fn advance(&mut self, commands: &[Actuation]) {
        for ((pose, last), a) in self.poses.iter_mut().zip(&mut self.last).zip(commands) {
            let (twist, _) = self.config.robot.saturate(a.twist);
            let driven = crate::sim::slipped(
                &self.config.robot,
                twist,
                self.config.wheel_slip,
                &mut self.rng,
            );
            *pose = integrate(*pose, driven, self.config.dt);
            *last = twist;
        }
    }
}
