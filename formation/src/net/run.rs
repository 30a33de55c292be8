//! Orchestration of a networked run: one thread per agent, each with its own
//! transport endpoint (a UDP socket on 127.0.0.1, or an in-process mailbox)
//! behind a [`FaultLayer`], and a plant thread that simulates the motion.
//!
//! # Lock-step
//!
//! The plant advances in ticks of the sampling time, faster than real time.
//! Before tick 0 every agent sends a hello (its pose at t = 0). At tick k the
//! plant hands agent j the measurement of its own pose and the number of
//! datagrams each neighbour transmitted to it in the previous send phase;
//! the agent reads its socket until it has those (or [`RunConfig::recv_deadline`]
//! passes: then the missing ones count as dropped), decides its twist from
//! what it holds, sends its state message through the fault layer, and
//! reports the twist and its own transmission counts back to the plant.
//!
//! The counts make the run reproducible over real sockets: they only tell
//! an agent when the network has finished delivering a tick's datagrams (as
//! if every datagram took under one sampling period), they carry no data.
//! Loss, delay, duplication and reordering are injected by the seeded fault
//! layer, so the same seed gives the same run, and a datagram that arrives
//! early (a neighbour already in its next send phase) is kept for the next
//! tick. Anything that does not come from a neighbour's socket is read and
//! refused as it arrives, whenever that is: garbage cannot change the run.
//!
//! # Free running
//!
//! With [`Pace::RealTime`] the plant starts tick k at k·dt (scaled) of
//! wall-clock time and the agents wait for nothing: each uses what its socket
//! holds when its tick starts. This is the network as it is, timing included,
//! and so not reproducible from run to run.

use std::collections::BTreeMap;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::str::FromStr;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use crate::controller::LocalController;
use crate::error::FormationError;
use crate::estimate::{Measurement, PoseEstimator};
use crate::log::{MessageStats, RunLog, RunMeta};
use crate::robot::{Pose, Twist};
use crate::sim::SimConfig;

use super::agent::{Agent, AgentParams, AgentStats, Mode, Role};
use super::fault::{FaultConfig, FaultConfigError, FaultLayer, FaultStats};
use super::flood::Garbage;
use super::plant::{Actuation, Plant};
use super::transport::{
    InprocInjector, InprocTransport, NetError, Transport, UdpTransport, RECV_BUFFER_LEN,
};
use super::wire::RobotId;

/// Largest platoon for a networked run: one thread per robot on a 2-core
/// machine; beyond this the run is a test of the scheduler.
pub const MAX_NET_ROBOTS: usize = 200;

/// How long the plant waits for one agent's report before giving up: far
/// above a step's work, so it only fires when an agent is stuck.
const AGENT_REPORT_DEADLINE: Duration = Duration::from_secs(30);

/// Datagrams read after an agent has what it waited for, per tick: enough to
/// empty the socket of a flood between two ticks, bounded so a tick ends.
const EXTRA_READS_PER_TICK: usize = 512;

/// Which transport the agents use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransportKind {
    /// One UDP socket per agent on 127.0.0.1.
    Udp,
    /// In-process mailboxes.
    Inproc,
}

impl FromStr for TransportKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "udp" => Ok(TransportKind::Udp),
            "inproc" => Ok(TransportKind::Inproc),
            _ => Err(format!("unknown transport '{s}' (expected udp or inproc)")),
        }
    }
}

/// A robot that sends nothing for a while.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Silence {
    /// The silent robot.
    pub robot: RobotId,
    /// First silent step.
    pub from_step: u64,
    /// First step after the silence.
    pub to_step: u64,
}

/// Garbage aimed at one agent's endpoint during the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flood {
    /// The agent under fire.
    pub target: RobotId,
    /// Garbage datagrams per step.
    pub per_step: u32,
    /// Seed of the garbage.
    pub seed: u64,
}

/// Everything that defines a networked run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// The platoon, scenario, noise and placement, as for `simulate`.
    pub sim: SimConfig,
    /// The transport.
    pub transport: TransportKind,
    /// What the network does wrong.
    pub faults: FaultConfig,
    /// Stale-data limits of the agents.
    pub agent: AgentParams,
    /// Robots that go silent.
    pub silences: Vec<Silence>,
    /// A garbage flood, if any.
    pub flood: Option<Flood>,
    /// How long an agent waits for the datagrams of a tick.
    pub recv_deadline: Duration,
    /// How the plant paces the ticks.
    pub pace: Pace,
}

/// How the plant paces the ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// As fast as the agents go; each agent waits for the datagrams its
    /// neighbours transmitted (reproducible, see the module docs).
    LockStep,
    /// Free running: tick k starts at k·dt / `speedup` of wall-clock time,
    /// and each agent uses whatever has arrived by then (not reproducible:
    /// what arrives in time depends on the scheduler).
    RealTime {
        /// Simulated seconds per wall-clock second.
        speedup: f64,
    },
}

impl RunConfig {
    /// A fault-free run of `sim` over `transport` with default agent limits.
    pub fn new(sim: SimConfig, transport: TransportKind) -> Self {
        let agent = AgentParams::for_sampling_time(sim.dt);
        RunConfig {
            sim,
            transport,
            faults: FaultConfig::default(),
            agent,
            silences: Vec::new(),
            flood: None,
            recv_deadline: Duration::from_secs(2),
            pace: Pace::LockStep,
        }
    }
}

/// Why a networked run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The platoon configuration.
    #[error(transparent)]
    Formation(#[from] FormationError),
    /// A fault setting.
    #[error("{0}")]
    Faults(#[from] FaultConfigError),
    /// A socket.
    #[error(transparent)]
    Net(#[from] NetError),
    /// An option of the run itself.
    #[error("{0}")]
    Config(String),
    /// An agent stopped answering.
    #[error("agent {0} did not report within {AGENT_REPORT_DEADLINE:?}")]
    AgentStalled(RobotId),
}

/// What a networked run produced.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The log, in the form of `simulate`, with the message counters set.
    pub log: RunLog,
    /// Each agent's counters, leader first.
    pub agents: Vec<AgentStats>,
    /// The fault layers' counters, summed.
    pub faults: FaultStats,
    /// Datagrams announced but never read before the deadline.
    pub late: u64,
    /// Each robot's [`Mode`] at each step, row-major by step.
    pub modes: Vec<Mode>,
}

impl RunReport {
    /// Robot `j`'s mode at step `k`.
    pub fn mode(&self, k: usize, j: usize) -> Mode {
        self.modes[k * self.log.meta.robots + j]
    }
}

enum ToAgent {
    Hello {
        pose: Pose,
        start: Twist,
    },
    Step {
        tick: u64,
        measurement: Option<Measurement>,
        expect: BTreeMap<RobotId, u32>,
    },
}

struct FromAgent {
    id: RobotId,
    actuation: Option<Actuation>,
    mode: Mode,
    sent: BTreeMap<RobotId, u32>,
    error: Option<NetError>,
}

struct AgentOutcome {
    stats: AgentStats,
    faults: FaultStats,
    late: u64,
    /// Datagrams held back in the fault layer at the end (never sent).
    unread: u64,
}

/// One agent with its endpoint.
struct Node {
    agent: Agent,
    link: FaultLayer<Box<dyn Transport>>,
    neighbours: Vec<RobotId>,
    silent: Vec<(u64, u64)>,
    early: Vec<(RobotId, Vec<u8>)>,
    late: u64,
    deadline: Duration,
    /// Free running: take neighbour datagrams as they come, wait for none.
    free: bool,
    /// The agent's pose estimator (`None`: the measurement is perfect and
    /// used as it is).
    estimator: Option<PoseEstimator>,
    /// The pose used at the last step (held when no measurement arrives).
    pose: Pose,
    /// The twist applied over the last step.
    applied: Twist,
}

impl Node {
    fn silent_at(&self, phase: u64) -> bool {
        // Send phase 0 is the hello, phase k + 1 the step k.
        self.silent.iter().any(|&(a, b)| phase > a && phase <= b)
    }

    /// Read until the announced datagrams are in (or the deadline passes).
    fn gather(&mut self, mut need: BTreeMap<RobotId, u32>) -> Result<(), NetError> {
        if self.free {
            need.clear();
        }
        let early = std::mem::take(&mut self.early);
        for (from, bytes) in early {
            self.take(from, bytes, &mut need);
        }
        let mut buf = [0u8; RECV_BUFFER_LEN];
        let until = Instant::now() + self.deadline;
        while need.values().any(|&c| c > 0) {
            let now = Instant::now();
            if now >= until {
                self.late += u64::from(need.values().sum::<u32>());
                break;
            }
            if let Some(r) = self.link.inner_mut().recv_timeout(&mut buf, until - now)? {
                self.sort(r.from, &buf[..r.len], &mut need);
            }
        }
        // Empty the socket of what else is there (garbage, early datagrams).
        for _ in 0..EXTRA_READS_PER_TICK {
            match self
                .link
                .inner_mut()
                .recv_timeout(&mut buf, Duration::ZERO)?
            {
                Some(r) => self.sort(r.from, &buf[..r.len], &mut need),
                None => break,
            }
        }
        Ok(())
    }

    fn sort(&mut self, from: Option<RobotId>, bytes: &[u8], need: &mut BTreeMap<RobotId, u32>) {
        match from {
            Some(s) if self.neighbours.contains(&s) => self.take(s, bytes.to_vec(), need),
            // Not from a neighbour's socket: refused now, whenever it came.
            other => {
                let _ = self.agent.receive(other, bytes);
            }
        }
    }

    fn take(&mut self, from: RobotId, bytes: Vec<u8>, need: &mut BTreeMap<RobotId, u32>) {
        if self.free {
            let _ = self.agent.receive(Some(from), &bytes);
            return;
        }
        match need.get_mut(&from) {
            Some(c) if *c > 0 => {
                *c -= 1;
                let _ = self.agent.receive(Some(from), &bytes);
            }
            _ => self.early.push((from, bytes)),
        }
    }

    fn send(&mut self, phase: u64, message: &[u8]) -> Result<BTreeMap<RobotId, u32>, NetError> {
        if self.silent_at(phase) {
            return Ok(BTreeMap::new());
        }
        for &n in &self.neighbours {
            self.link.offer(phase, n, message);
        }
        self.agent.count_sent(self.neighbours.len() as u64);
        self.link.flush(phase)
    }

    fn serve(mut self, rx: Receiver<ToAgent>, tx: Sender<FromAgent>) -> AgentOutcome {
        let id = self.agent.id();
        while let Ok(msg) = rx.recv() {
            let result = match msg {
                ToAgent::Hello { pose, start } => {
                    if let Some(e) = &mut self.estimator {
                        let _ = e.step(0, start, Some(Measurement { pose, taken: 0 }));
                    }
                    self.pose = pose;
                    self.applied = start;
                    let m = self.agent.hello(pose, start);
                    self.send(0, &m).map(|sent| (None, Mode::Fresh, sent))
                }
                ToAgent::Step {
                    tick,
                    measurement,
                    expect,
                } => self.gather(expect).and_then(|()| {
                    let seen = match &mut self.estimator {
                        Some(e) => e.step(tick, self.applied, measurement),
                        None => measurement.map(|m| m.pose),
                    };
                    if let Some(p) = seen {
                        self.pose = p;
                    }
                    let out = self.agent.step(tick, self.pose);
                    self.applied = out.twist;
                    let a = Actuation {
                        twist: out.twist,
                        u: out.u,
                        saturated: out.saturated,
                        source: out.source,
                        estimate: self.pose,
                        seen: out.errors.map(|e| e.error).unwrap_or_default(),
                    };
                    self.send(tick + 1, &out.message)
                        .map(|sent| (Some(a), out.mode, sent))
                }),
            };
            let reply = match result {
                Ok((actuation, mode, sent)) => FromAgent {
                    id,
                    actuation,
                    mode,
                    sent,
                    error: None,
                },
                Err(e) => FromAgent {
                    id,
                    actuation: None,
                    mode: Mode::Lost,
                    sent: BTreeMap::new(),
                    error: Some(e),
                },
            };
            if tx.send(reply).is_err() {
                break;
            }
        }
        AgentOutcome {
            stats: *self.agent.stats(),
            faults: self.link.stats(),
            late: self.late,
            // Early datagrams were announced for a later step: the plant
            // counts them among the unread.
            unread: self.link.pending() as u64,
        }
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn id(&self) -> RobotId {
        (**self).id()
    }
    fn send_to(&mut self, to: RobotId, datagram: &[u8]) -> Result<(), NetError> {
        (**self).send_to(to, datagram)
    }
    fn recv_timeout(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<Option<super::transport::Received>, NetError> {
        (**self).recv_timeout(buf, timeout)
    }
}

/// Where garbage goes.
enum FloodSink {
    Udp(UdpSocket, SocketAddr),
    Inproc(InprocInjector),
}

fn flood_loop(sink: FloodSink, flood: Flood, robots: u16, ticks: Receiver<()>, done: Sender<()>) {
    let mut garbage = Garbage::new(flood.seed, flood.target, robots);
    while ticks.recv().is_ok() {
        for _ in 0..flood.per_step {
            let g = garbage.next_datagram();
            // A flood is best effort: a refused send changes nothing.
            let _ = match &sink {
                FloodSink::Udp(s, to) => s.send_to(&g, to).map(|_| ()).map_err(|_| ()),
                FloodSink::Inproc(inj) => inj.inject(flood.target, &g).map_err(|_| ()),
            };
        }
        if done.send(()).is_err() {
            break;
        }
    }
}

/// Collect one report from every agent.
fn collect(rx: &Receiver<FromAgent>, n: usize) -> Result<Vec<Option<FromAgent>>, RunError> {
    let mut got: Vec<Option<FromAgent>> = (0..n).map(|_| None).collect();
    for _ in 0..n {
        match rx.recv_timeout(AGENT_REPORT_DEADLINE) {
            Ok(r) => {
                if let Some(e) = r.error {
                    return Err(RunError::Net(e));
                }
                let i = usize::from(r.id);
                got[i] = Some(r);
            }
            Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                let missing = got.iter().position(Option::is_none).unwrap_or(0);
                return Err(RunError::AgentStalled(missing as RobotId));
            }
        }
    }
    Ok(got)
}

/// Run the platoon of `config` as networked agents; pursuer j's controller
/// is `make_controller(j)`, and `controller_name` goes into the log.
pub fn run_networked<F>(
    config: &RunConfig,
    controller_name: &str,
    mut make_controller: F,
) -> Result<RunReport, RunError>
where
    F: FnMut(usize) -> Box<dyn LocalController + Send>,
{
    config.sim.validate()?;
    config.faults.validate()?;
    let n = config.sim.robots;
    if n > MAX_NET_ROBOTS {
        return Err(RunError::Config(format!(
            "--robots: a networked run takes at most {MAX_NET_ROBOTS} robots, got {n}"
        )));
    }
    for s in &config.silences {
        if usize::from(s.robot) >= n {
            return Err(RunError::Config(format!("silence: no robot {}", s.robot)));
        }
    }
    if let Some(f) = &config.flood {
        if usize::from(f.target) >= n {
            return Err(RunError::Config(format!("flood: no robot {}", f.target)));
        }
    }
    if let Pace::RealTime { speedup } = config.pace {
        if !(speedup.is_finite() && speedup > 0.0) {
            return Err(RunError::Config(format!(
                "--realtime: speed-up must be finite and positive, got {speedup}"
            )));
        }
    }
    let robots = n as u16;
    let (ends, sink): (Vec<Box<dyn Transport>>, Option<FloodSink>) = match config.transport {
        TransportKind::Udp => {
            let ends = UdpTransport::bind_platoon(robots)?;
            let sink = match &config.flood {
                Some(f) => {
                    let s = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0))
                        .map_err(|source| NetError::Io { op: "bind", source })?;
                    Some(FloodSink::Udp(s, ends[usize::from(f.target)].local_addr()))
                }
                None => None,
            };
            (
                ends.into_iter()
                    .map(|e| Box::new(e) as Box<dyn Transport>)
                    .collect(),
                sink,
            )
        }
        TransportKind::Inproc => {
            let (ends, inj) = InprocTransport::platoon(robots);
            let sink = config.flood.map(|_| FloodSink::Inproc(inj));
            (
                ends.into_iter()
                    .map(|e| Box::new(e) as Box<dyn Transport>)
                    .collect(),
                sink,
            )
        }
    };

    let mut nodes = Vec::with_capacity(n);
    for (j, end) in ends.into_iter().enumerate() {
        let role = if j == 0 {
            Role::Leader(Box::new(config.sim.scenario))
        } else {
            Role::Pursuer(make_controller(j))
        };
        let agent = Agent::new(
            j as RobotId,
            robots,
            role,
            config.agent,
            config.sim.platoon,
            config.sim.robot,
        );
        let silent = config
            .silences
            .iter()
            .filter(|s| usize::from(s.robot) == j)
            .map(|s| (s.from_step, s.to_step))
            .collect();
        nodes.push(Node {
            neighbours: agent.neighbours(),
            agent,
            link: FaultLayer::new(end, config.faults),
            silent,
            early: Vec::new(),
            late: 0,
            deadline: config.recv_deadline,
            free: matches!(config.pace, Pace::RealTime { .. }),
            estimator: config.sim.noise.is_imperfect(config.sim.dt).then(|| {
                PoseEstimator::new(
                    config.sim.estimator,
                    &config.sim.noise,
                    config.sim.process_noise,
                    config.sim.dt,
                )
            }),
            pose: Pose::default(),
            applied: Twist::default(),
        });
    }

    let mut log = RunLog::new(RunMeta {
        controller: controller_name.to_string(),
        scenario: config.sim.scenario.name().to_string(),
        robots: n,
        dt: config.sim.dt,
        spacing: config.sim.platoon.spacing,
    })?;
    let steps = config.sim.step_count();

    std::thread::scope(|scope| -> Result<RunReport, RunError> {
        let (report_tx, report_rx) = mpsc::channel::<FromAgent>();
        let mut to_agents = Vec::with_capacity(n);
        let mut handles = Vec::with_capacity(n);
        for (j, node) in nodes.into_iter().enumerate() {
            let (tx, rx) = mpsc::channel::<ToAgent>();
            let back = report_tx.clone();
            to_agents.push(tx);
            handles.push(
                std::thread::Builder::new()
                    .name(format!("agent-{j}"))
                    .spawn_scoped(scope, move || node.serve(rx, back))
                    .map_err(|e| RunError::Config(format!("cannot start agent thread: {e}")))?,
            );
        }
        drop(report_tx);
        let (flood_tx, flood_handle) = match (sink, config.flood) {
            (Some(sink), Some(f)) => {
                let (tx, rx) = mpsc::channel::<()>();
                let (done_tx, done_rx) = mpsc::channel::<()>();
                let h = std::thread::Builder::new()
                    .name("flood".into())
                    .spawn_scoped(scope, move || flood_loop(sink, f, robots, rx, done_tx))
                    .map_err(|e| RunError::Config(format!("cannot start flood thread: {e}")))?;
                (Some((tx, done_rx)), Some(h))
            }
            _ => (None, None),
        };

        let sim = config.sim.clone();
        let sim_pace = config.pace;
        let plant = std::thread::Builder::new()
            .name("plant".into())
            .spawn_scoped(
                scope,
                move || -> Result<(RunLog, Vec<Mode>, u64), RunError> {
                    let mut plant = Plant::new(&sim);
                    let mut modes = Vec::with_capacity(steps * n);
                    let mut expect: Vec<BTreeMap<RobotId, u32>> = vec![BTreeMap::new(); n];
                    let announce = |expect: &mut Vec<BTreeMap<RobotId, u32>>, r: &FromAgent| {
                        for (&to, &c) in &r.sent {
                            expect[usize::from(to)].insert(r.id, c);
                        }
                    };
                    // The frame of step 0 arrives at once; it makes the hello.
                    let first = plant.measure(0);
                    let start = sim.scenario.leader_twist(0.0);
                    for (tx, (m, pose)) in to_agents.iter().zip(first.iter().zip(plant.poses())) {
                        let pose = m.map_or(*pose, |m| m.pose);
                        let _ = tx.send(ToAgent::Hello { pose, start });
                    }
                    // An estimator has used the first frame in the hello; a
                    // perfect measurement is handed over again at step 0.
                    let mut measured = if plant.imperfect() {
                        vec![None; n]
                    } else {
                        first
                    };
                    for r in collect(&report_rx, n)?.into_iter().flatten() {
                        announce(&mut expect, &r);
                    }
                    let started = Instant::now();
                    for k in 0..steps {
                        if let Pace::RealTime { speedup } = sim_pace {
                            let due =
                                started + Duration::from_secs_f64(k as f64 * sim.dt / speedup);
                            let now = Instant::now();
                            if due > now {
                                std::thread::sleep(due - now);
                            }
                        }
                        if k > 0 {
                            measured = plant.measure(k as u64);
                        }
                        for (j, tx) in to_agents.iter().enumerate() {
                            let _ = tx.send(ToAgent::Step {
                                tick: k as u64,
                                measurement: measured[j],
                                expect: std::mem::take(&mut expect[j]),
                            });
                        }
                        let reports = collect(&report_rx, n)?;
                        let mut acts = Vec::with_capacity(n);
                        for (j, r) in reports.into_iter().enumerate() {
                            let r = r.ok_or(RunError::AgentStalled(j as RobotId))?;
                            announce(&mut expect, &r);
                            modes.push(r.mode);
                            acts.push(r.actuation.ok_or(RunError::AgentStalled(j as RobotId))?);
                        }
                        log.push_step(k as f64 * sim.dt, &plant.samples(&acts))?;
                        plant.advance(&acts);
                        // The flood of a step runs alongside the next step's traffic;
                        // waiting for the previous one keeps it paced at `per_step`
                        // per step, so it cannot overrun the socket's receive
                        // buffer (a flood that does makes the kernel drop
                        // datagrams: that is loss, counted as dropped).
                        if let Some((go, done)) = &flood_tx {
                            if k > 0 {
                                let _ = done.recv_timeout(AGENT_REPORT_DEADLINE);
                            }
                            let _ = go.send(());
                        }
                    }
                    // Announced for a step that never came: sent, never read.
                    let unread: u64 = expect
                        .iter()
                        .flat_map(|e| e.values())
                        .map(|&c| u64::from(c))
                        .sum();
                    Ok((log, modes, unread))
                },
            )
            .map_err(|e| RunError::Config(format!("cannot start plant thread: {e}")))?;

        // The plant owns the senders: when it ends, agents and flood end too.
        let planted = plant
            .join()
            .map_err(|_| RunError::Config("the plant thread panicked".into()))?;
        let mut agents = Vec::with_capacity(n);
        let mut faults = FaultStats::default();
        let mut late = 0;
        let mut held = 0;
        for (j, h) in handles.into_iter().enumerate() {
            let o = h.join().map_err(|_| RunError::AgentStalled(j as RobotId))?;
            faults.merge(&o.faults);
            late += o.late;
            held += o.unread;
            agents.push(o.stats);
        }
        if let Some(h) = flood_handle {
            let _ = h.join();
        }
        let (mut log, modes, unread) = planted?;
        log.messages = message_stats(&agents, &faults, late);
        log.messages.in_flight = unread + held;
        Ok(RunReport {
            log,
            agents,
            faults,
            late,
            modes,
        })
    })
}

/// The `messages` object of the metrics from the agents' and fault layers'
/// counters.
pub fn message_stats(agents: &[AgentStats], faults: &FaultStats, late: u64) -> MessageStats {
    let mut all = AgentStats::default();
    for a in agents {
        all.merge(a);
    }
    MessageStats {
        sent: all.sent,
        received: all.received,
        dropped: faults.dropped + late,
        rejected: all.rejected.total(),
        stale: all.stale,
        in_flight: 0,
        mean_age: (all.age_count > 0).then(|| all.age_sum / all.age_count as f64),
        max_age: (all.age_count > 0).then_some(all.age_max),
    }
}
