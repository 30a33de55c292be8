//! One robot's agent: it keeps what its neighbours last said, computes the
//! neighbour-referenced errors (eq. 18-27, [`crate::platoon`]) and its inputs,
//! and writes the message it sends every step.
//!
//! Stale or missing data, in order of age `a` of the front neighbour's latest
//! message (its timestamp to now):
//!
//! 1. A message with a sequence number not above the latest one held is
//!    dropped (counted as stale): duplicates and overtaken datagrams.
//! 2. `a ≤ hold_age`: the latest message is used, the neighbour predicted
//!    forward by `a` from its reported input ([`crate::robot::integrate`]; exact
//!    while the neighbour holds that input, as it does over one step). Up to
//!    `fresh_age` this is [`Mode::Fresh`], beyond it [`Mode::Coasting`].
//! 3. `a > hold_age` or never heard: [`Mode::Lost`]. The message is no longer
//!    trusted; the robot keeps the curvature of its last command and its
//!    speed cap falls at `decel` to zero: it slows down and stops on its arc.
//!    It sets [`FLAG_FRONT_LOST`] so that the robot in front stops using it
//!    as its back neighbour (it would otherwise be pulled back, eq. 18).
//! 4. When fresh messages return, the cap rises again at `accel`: the robot
//!    rejoins without a jump in speed.
//!
//! The robot behind is used only while its data is within `hold_age` and it
//! does not report [`FLAG_FRONT_LOST`]; otherwise this robot takes the last
//! robot's error (eq. 19, 22-23), which needs no one behind.

use crate::controller::{CommandSource, LocalController};
use crate::platoon::{NeighbourErrors, NeighbourState, PlatoonParams, Referencing};
use crate::robot::{integrate, Pose, RobotParams, Twist};
use crate::tracking::ErrorState;

use super::wire::{
    decode, encode, Expect, NeighbourMessage, RejectCounts, RejectReason, RobotId, FLAG_FRONT_LOST,
    FLAG_STOPPING, MESSAGE_LEN,
};

/// Microseconds per second, for the wire timestamps.
const US_PER_S: f64 = 1e6;

/// How the leader drives: its commanded twist at a time.
pub trait LeaderDrive: Send {
    /// Commanded twist at time `t` (s).
    fn twist(&mut self, t: f64) -> Twist;
}

impl LeaderDrive for crate::scenario::Scenario {
    fn twist(&mut self, t: f64) -> Twist {
        self.leader_twist(t)
    }
}

/// Limits of the stale-data handling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentParams {
    /// Sampling time, s.
    pub ts: f64,
    /// Age up to which data counts as fresh, s.
    pub fresh_age: f64,
    /// Age up to which the latest message is held and predicted forward, s.
    pub hold_age: f64,
    /// Deceleration of the speed cap while degraded, m/s².
    pub decel: f64,
    /// Acceleration of the speed cap while recovering, m/s².
    pub accel: f64,
    /// Nominal speed cap, m/s.
    pub v_max: f64,
}

impl AgentParams {
    /// Defaults for sampling time `ts`: fresh up to 2.5 steps (one step is the
    /// normal latency of the lock-step exchange), held for 1.5 s (0.45 m of
    /// travel at cruise speed: with the 0.09 m of braking the follower of a
    /// robot that stopped dead when it fell silent still keeps 0.46 m of the
    /// 1 m spacing), braking at 0.5 m/s² (0.09 m
    /// to stop from 0.3 m/s) and a cap of 0.75 m/s (the wheels' top speed of
    /// [`RobotParams::default`]).
    pub fn for_sampling_time(ts: f64) -> Self {
        AgentParams {
            ts,
            fresh_age: 2.5 * ts,
            hold_age: 1.5,
            decel: 0.5,
            accel: 0.5,
            v_max: 0.75,
        }
    }
}

/// How the agent is using its front neighbour's data this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The leader: no front neighbour.
    Leader,
    /// Front data within `fresh_age`.
    Fresh,
    /// Front data older than `fresh_age`, predicted forward.
    Coasting,
    /// No usable front data: slowing down or stopped.
    Lost,
}

impl Mode {
    /// Name used in the CSV log.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Leader => "leader",
            Mode::Fresh => "fresh",
            Mode::Coasting => "coasting",
            Mode::Lost => "lost",
        }
    }
}

/// What the agent remembers of one neighbour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// The newest message accepted from it.
    pub latest: NeighbourMessage,
}

/// Counters of one agent.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AgentStats {
    /// Messages sent (one per neighbour per step, before any network fault).
    pub sent: u64,
    /// Datagrams accepted as new neighbour data.
    pub received: u64,
    /// Datagrams refused, by reason.
    pub rejected: RejectCounts,
    /// Well-formed messages dropped for an old or repeated sequence number.
    pub stale: u64,
    /// Steps per [`Mode`] (fresh, coasting, lost).
    pub fresh_steps: u64,
    /// Steps coasting on predicted data.
    pub coasting_steps: u64,
    /// Steps degraded for lack of front data.
    pub lost_steps: u64,
    /// Sum of the ages of the front data used, s.
    pub age_sum: f64,
    /// Number of steps that used front data.
    pub age_count: u64,
    /// Largest age of front data used, s.
    pub age_max: f64,
}

impl AgentStats {
    /// Add another agent's counters.
    pub fn merge(&mut self, o: &AgentStats) {
        self.sent += o.sent;
        self.received += o.received;
        self.rejected.merge(&o.rejected);
        self.stale += o.stale;
        self.fresh_steps += o.fresh_steps;
        self.coasting_steps += o.coasting_steps;
        self.lost_steps += o.lost_steps;
        self.age_sum += o.age_sum;
        self.age_count += o.age_count;
        self.age_max = self.age_max.max(o.age_max);
    }
}

/// The agent's decision for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Twist to apply over the step (within the wheel limits).
    pub twist: Twist,
    /// Whether a controller, wheel or speed-cap limit changed the command.
    pub saturated: bool,
    /// The error-model input u = (u_v, u_ω) of the controller (zero when
    /// the controller did not run).
    pub u: [f64; 2],
    /// Which rule produced the command ([`CommandSource::Stop`] while degraded).
    pub source: CommandSource,
    /// How the front data was used.
    pub mode: Mode,
    /// Neighbour-referenced errors, when front data was used.
    pub errors: Option<NeighbourErrors>,
    /// Age of the front data used, s.
    pub age: Option<f64>,
    /// The message to send to the neighbours.
    pub message: [u8; MESSAGE_LEN],
}

/// What drives the agent's robot.
pub enum Role {
    /// The leader follows its scenario open loop.
    Leader(Box<dyn LeaderDrive>),
    /// A pursuer runs its local controller on the neighbour-referenced errors.
    Pursuer(Box<dyn LocalController + Send>),
}

/// One robot's agent.
pub struct Agent {
    id: RobotId,
    robots: u16,
    params: AgentParams,
    platoon: PlatoonParams,
    robot: RobotParams,
    role: Role,
    front: Option<Track>,
    back: Option<Track>,
    /// The recorded path of the robot in front, and the step of its last record.
    referencing: Referencing,
    referenced_at: Option<u64>,
    /// Speed cap, m/s: lowered while degraded, raised on recovery.
    cap: f64,
    last: Twist,
    seq: u32,
    stats: AgentStats,
}

impl Agent {
    /// The agent of robot `id` in a platoon of `robots`.
    pub fn new(
        id: RobotId,
        robots: u16,
        role: Role,
        params: AgentParams,
        platoon: PlatoonParams,
        robot: RobotParams,
    ) -> Self {
        Agent {
            id,
            robots,
            params,
            platoon,
            robot,
            role,
            front: None,
            back: None,
            referencing: Referencing::new(),
            referenced_at: None,
            cap: params.v_max,
            last: Twist::default(),
            seq: 0,
            stats: AgentStats::default(),
        }
    }

    /// This agent's robot id.
    pub fn id(&self) -> RobotId {
        self.id
    }

    /// The neighbours this agent listens to and sends to.
    pub fn neighbours(&self) -> Vec<RobotId> {
        let mut n = Vec::with_capacity(2);
        if self.id > 0 {
            n.push(self.id - 1);
        }
        if self.id + 1 < self.robots {
            n.push(self.id + 1);
        }
        n
    }

    /// What the agent holds of its front and back neighbours.
    pub fn tracks(&self) -> (Option<Track>, Option<Track>) {
        (self.front, self.back)
    }

    /// Counters so far.
    pub fn stats(&self) -> &AgentStats {
        &self.stats
    }

    /// Count `n` messages handed to the network.
    pub fn count_sent(&mut self, n: u64) {
        self.stats.sent += n;
    }

    /// Take one datagram that arrived from `from` (None: an unknown address).
    /// Refusals are counted and leave every other state unchanged.
    pub fn receive(&mut self, from: Option<RobotId>, bytes: &[u8]) -> Result<(), RejectReason> {
        let r = self.accept(from, bytes);
        match r {
            Err(reason) => self.stats.rejected.record(reason),
            Ok(true) => self.stats.received += 1,
            Ok(false) => self.stats.stale += 1,
        }
        r.map(|_| ())
    }

    /// Ok(true): new data; Ok(false): stale.
    fn accept(&mut self, from: Option<RobotId>, bytes: &[u8]) -> Result<bool, RejectReason> {
        let msg = decode(
            bytes,
            &Expect {
                robots: self.robots,
            },
        )?;
        let slot = if msg.robot + 1 == self.id {
            &mut self.front
        } else if msg.robot == self.id + 1 {
            &mut self.back
        } else {
            return Err(RejectReason::RobotId);
        };
        if from != Some(msg.robot) {
            return Err(RejectReason::Source);
        }
        match slot {
            Some(t) if msg.seq <= t.latest.seq => Ok(false),
            _ => {
                *slot = Some(Track { latest: msg });
                Ok(true)
            }
        }
    }

    /// The neighbour predicted to `now_us`, with the age of its data, if the
    /// data is within `hold_age`.
    fn predicted(&self, track: Option<&Track>, now_us: u64) -> Option<(NeighbourState, f64)> {
        let m = track?.latest;
        let age = now_us.saturating_sub(m.timestamp_us) as f64 / US_PER_S;
        if age > self.params.hold_age {
            return None;
        }
        let twist = Twist {
            v: m.v,
            omega: m.omega,
        };
        let pose = Pose::new(m.pose[0], m.pose[1], m.pose[2]);
        Some((
            NeighbourState {
                pose: integrate(pose, twist, age),
                twist,
            },
            age,
        ))
    }

    /// The message announcing the initial state before the first step: pose
    /// `me` at time 0 and the twist `start` it is taken to hold (the leader's
    /// initial twist, as [`crate::simulate`] assumes).
    pub fn hello(&mut self, me: Pose, start: Twist) -> [u8; MESSAGE_LEN] {
        self.last = start;
        self.message(0, 0, me, ErrorState::default(), start)
    }

    fn message(
        &mut self,
        now_us: u64,
        flags: u8,
        me: Pose,
        e: ErrorState,
        twist: Twist,
    ) -> [u8; MESSAGE_LEN] {
        let m = encode(&NeighbourMessage {
            robot: self.id,
            robots: self.robots,
            flags,
            seq: self.seq,
            timestamp_us: now_us,
            pose: [me.x, me.y, me.theta],
            error: [e.x, e.y, e.theta],
            v: twist.v,
            omega: twist.omega,
        });
        self.seq = self.seq.wrapping_add(1);
        m
    }

    /// Decide the twist for step `tick` from the measured pose `me`.
    pub fn step(&mut self, tick: u64, me: Pose) -> StepOutput {
        let t = tick as f64 * self.params.ts;
        let now_us = (t * US_PER_S).round() as u64;
        let front = self.predicted(self.front.as_ref(), now_us);
        let back = self.predicted(self.back.as_ref(), now_us).filter(|_| {
            self.back
                .is_some_and(|b| b.latest.flags & FLAG_FRONT_LOST == 0)
        });
        let mut errors = None;
        let mut age = None;
        let mut u = [0.0; 2];
        let mut source = CommandSource::Law;
        let mut law_cut = false;
        let (wanted, mode) = match &mut self.role {
            Role::Leader(drive) => (drive.twist(t), Mode::Leader),
            Role::Pursuer(law) => match front {
                Some((f, a)) => {
                    // One path record per step at the present time (after a gap,
                    // the gap's length: the arc is integrated from v over it).
                    let since = self.referenced_at.map_or(1, |r| tick.saturating_sub(r)) as f64
                        * self.params.ts;
                    self.referenced_at = Some(tick);
                    let e = self.referencing.update(
                        &me,
                        &f,
                        back.as_ref().map(|b| &b.0),
                        since,
                        &self.platoon,
                    );
                    errors = Some(e);
                    age = Some(a);
                    let mode = if a <= self.params.fresh_age {
                        Mode::Fresh
                    } else {
                        Mode::Coasting
                    };
                    let out = law.control(&e.error, e.feedforward);
                    u = out.u;
                    source = out.source;
                    law_cut = out.saturated;
                    (out.command, mode)
                }
                None => {
                    // Keep the curvature of the last command while slowing down.
                    let v = self.last.v.max(0.0);
                    let kappa = if v > 0.0 { self.last.omega / v } else { 0.0 };
                    source = CommandSource::Stop;
                    (
                        Twist {
                            v,
                            omega: kappa * v,
                        },
                        Mode::Lost,
                    )
                }
            },
        };
        // The cap falls from the current speed while degraded, and rises
        // again at `accel` otherwise (from zero after a stop: no jump).
        self.cap = if mode == Mode::Lost {
            (self.cap.min(self.last.v.max(0.0)) - self.params.decel * self.params.ts).max(0.0)
        } else {
            (self.cap + self.params.accel * self.params.ts).min(self.params.v_max)
        };
        let mut cut = false;
        let mut cmd = wanted;
        if !(cmd.v.is_finite() && cmd.omega.is_finite()) {
            cmd = Twist::default();
            source = CommandSource::Stop;
        }
        // The cap acts only below its nominal value, so that a robot with fresh
        // data behaves exactly as in `crate::simulate` (wheel limits only).
        if self.cap < self.params.v_max && cmd.v > self.cap {
            // Scale ω with v to stay on the commanded arc.
            let k = if cmd.v > 0.0 { self.cap / cmd.v } else { 0.0 };
            cmd = Twist {
                v: self.cap,
                omega: cmd.omega * k,
            };
            cut = mode != Mode::Lost;
        }
        let (twist, wheel_cut) = self.robot.saturate(cmd);
        match mode {
            Mode::Fresh => self.stats.fresh_steps += 1,
            Mode::Coasting => self.stats.coasting_steps += 1,
            Mode::Lost => self.stats.lost_steps += 1,
            Mode::Leader => {}
        }
        if let Some(a) = age {
            self.stats.age_sum += a;
            self.stats.age_count += 1;
            self.stats.age_max = self.stats.age_max.max(a);
        }
        self.last = twist;
        let mut flags = 0;
        if mode == Mode::Lost {
            flags |= FLAG_FRONT_LOST;
        }
        if self.cap < self.params.v_max {
            flags |= FLAG_STOPPING;
        }
        let e = errors.map(|e| e.error).unwrap_or_default();
        let message = self.message(now_us, flags, me, e, twist);
        StepOutput {
            twist,
            saturated: law_cut || cut || wheel_cut,
            u,
            source,
            mode,
            errors,
            age,
            message,
        }
    }
}
