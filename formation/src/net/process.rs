//! Each robot its own process: `formation agent` runs one robot (its plant
//! simulation, camera, Kalman filter, controller and UDP socket on
//! 127.0.0.1) in wall-clock time; `formation launch` starts one agent
//! process per robot, waits for them and merges their logs into the metrics
//! of `formation run`.
//!
//! # Timing
//!
//! The launcher writes a [`ProcessConfig`]: the platoon's command-line
//! arguments, one port per robot, and a start time on the system clock.
//! Agent K sends its hello one sampling period before the start and then
//! runs step k at start + k·dt/speedup: it reads whatever its socket holds,
//! takes the camera frame of its own robot that arrives, updates its
//! estimate, decides its twist ([`super::agent::Agent::step`]), sends its
//! message to its neighbours, logs the step and moves its own robot. There
//! is no lock-step: the network's timing is the operating system's.
//!
//! # A killed agent
//!
//! A robot whose agent process dies stops where it is (its wheels get no
//! more commands); its neighbours hear nothing and degrade as under any
//! silence (the follower brakes to a stop, the robot in front drops it as
//! its back neighbour). An agent started again with `--resume` reads its
//! own log, takes up the robot at its last logged pose at the step the
//! clock says, and its neighbours rejoin as soon as its messages return.
//! The merged log holds a dead agent's robot standing at its last pose.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use clap::{Args, Parser};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cli::{OutputArgs, PlatoonArgs};
use crate::controller::{CommandSource, GeneratedController};
use crate::error::FormationError;
use crate::estimate::{Camera, PoseEstimator};
use crate::log::{MessageStats, RobotSample, RunLog, RunMeta};
use crate::robot::{integrate, Pose, Twist};
use crate::sim::{PlatoonObserver, SimConfig};

use super::agent::{Agent, AgentParams, Role};
use super::transport::RECV_BUFFER_LEN;
use super::wire::RobotId;

/// Time from launch to the start of step 0, s: every process must have
/// started and bound its socket by then (a process starts in a few ms; two
/// shared cores may delay it by a few hundred).
const START_DELAY: f64 = 1.5;
/// Largest platoon `formation launch` starts: one process per robot.
pub const MAX_PROCESSES: usize = 50;
/// Seed offset of agent K's camera: each robot's noise is its own.
const CAMERA_SEED_STRIDE: u64 = 0x9E37_79B9_7F4A_7C15;

/// What every agent process of a launch shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessConfig {
    /// The platoon's arguments, as for `formation simulate`.
    pub platoon_args: Vec<String>,
    /// The UDP port of each robot's socket on 127.0.0.1, leader first.
    pub ports: Vec<u16>,
    /// Start of step 0, ms since the Unix epoch.
    pub start_unix_ms: u64,
    /// Wall-clock speed-up: step k starts at start + k·dt/speedup.
    pub speedup: f64,
}

/// `formation agent`.
#[derive(Debug, Clone, Args)]
pub struct AgentArgs {
    /// This robot's index (0: the leader).
    #[arg(long)]
    pub id: usize,
    /// The launch's configuration file (JSON, written by `formation launch`).
    #[arg(long)]
    pub config: PathBuf,
    /// This agent's log file (CSV, one line per step).
    #[arg(long)]
    pub log: PathBuf,
    /// Take up the robot where the log left it, at the step the clock says.
    #[arg(long)]
    pub resume: bool,
}

#[derive(Debug, Parser)]
#[command(no_binary_name = true)]
struct PlatoonOnly {
    #[command(flatten)]
    platoon: PlatoonArgs,
}

fn parse_platoon(args: &[String]) -> Result<PlatoonArgs, FormationError> {
    PlatoonOnly::try_parse_from(args)
        .map(|p| p.platoon)
        .map_err(|e| FormationError::Config(format!("platoon arguments: {e}")))
}

fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn sleep_until_ms(due: f64) {
    let now = now_ms() as f64;
    if due > now {
        std::thread::sleep(Duration::from_secs_f64((due - now) / 1000.0));
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FormationError + '_ {
    move |source| FormationError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn net(op: &str) -> impl FnOnce(std::io::Error) -> FormationError + '_ {
    move |e| FormationError::Network(format!("{op}: {e}"))
}

/// One logged step of one agent.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LoggedStep {
    step: u64,
    sample: RobotSample,
}

fn source_name(s: CommandSource) -> &'static str {
    match s {
        CommandSource::Law => "law",
        CommandSource::Fallback => "fallback",
        CommandSource::Stop => "stop",
    }
}

fn format_step(k: u64, s: &RobotSample) -> String {
    let mut line = format!(
        "{k},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        s.pose.x,
        s.pose.y,
        s.pose.theta,
        s.command.v,
        s.command.omega,
        s.u[0],
        s.u[1],
        u8::from(s.saturated),
        source_name(s.source),
        s.estimate.x,
        s.estimate.y,
        s.estimate.theta,
        s.seen.x,
        s.seen.y,
        s.seen.theta
    );
    if let Some(m) = s.measured {
        let _ = write!(line, ",{},{},{}", m.x, m.y, m.theta);
    }
    line
}

fn parse_step(line: &str) -> Option<LoggedStep> {
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != 16 && f.len() != 19 {
        return None;
    }
    let n = |i: usize| f[i].parse::<f64>().ok();
    let source = match f[9] {
        "law" => CommandSource::Law,
        "fallback" => CommandSource::Fallback,
        "stop" => CommandSource::Stop,
        _ => return None,
    };
    let measured = if f.len() == 19 {
        Some(Pose::new(n(16)?, n(17)?, n(18)?))
    } else {
        None
    };
    Some(LoggedStep {
        step: f[0].parse().ok()?,
        sample: RobotSample {
            pose: Pose::new(n(1)?, n(2)?, n(3)?),
            command: Twist {
                v: n(4)?,
                omega: n(5)?,
            },
            u: [n(6)?, n(7)?],
            saturated: f[8] == "1",
            source,
            estimate: Pose::new(n(10)?, n(11)?, n(12)?),
            seen: crate::tracking::ErrorState {
                x: n(13)?,
                y: n(14)?,
                theta: n(15)?,
            },
            measured,
            error: Default::default(),
            spacing_error: 0.0,
        },
    })
}

/// Prefix of the counters line an agent writes when it ends normally.
const STATS_PREFIX: &str = "#stats,";

impl AgentArgs {
    /// Runs the robot until the last step, logging every step.
    pub fn execute(&self) -> Result<(), FormationError> {
        let text = fs::read_to_string(&self.config).map_err(io(&self.config))?;
        let cfg: ProcessConfig = serde_json::from_str(&text)
            .map_err(|e| FormationError::Config(format!("{}: {e}", self.config.display())))?;
        run_agent(self.id, &cfg, &self.log, self.resume)
    }
}

/// Runs agent `id` of the launch `cfg`, logging to `log_path`.
pub fn run_agent(
    id: usize,
    cfg: &ProcessConfig,
    log_path: &Path,
    resume: bool,
) -> Result<(), FormationError> {
    let platoon = parse_platoon(&cfg.platoon_args)?;
    let sim: SimConfig = platoon.sim_config()?;
    let n = sim.robots;
    if id >= n || cfg.ports.len() != n {
        return Err(FormationError::Config(format!(
            "--id: robot {id} of a {n}-robot platoon with {} ports",
            cfg.ports.len()
        )));
    }
    if !(cfg.speedup.is_finite() && cfg.speedup > 0.0) {
        return Err(FormationError::Config(format!(
            "speedup: must be finite and positive, got {}",
            cfg.speedup
        )));
    }
    let dt = sim.dt;
    let period_ms = dt * 1000.0 / cfg.speedup;
    let steps = sim.step_count() as u64;
    let start = cfg.start_unix_ms as f64;

    let socket = UdpSocket::bind((Ipv4Addr::LOCALHOST, cfg.ports[id])).map_err(net("bind"))?;
    socket
        .set_nonblocking(true)
        .map_err(net("set_nonblocking"))?;
    let addr = |j: usize| SocketAddr::from((Ipv4Addr::LOCALHOST, cfg.ports[j]));
    let robot_of = |a: SocketAddr| {
        cfg.ports
            .iter()
            .position(|&p| p == a.port() && a.ip().is_loopback())
            .map(|j| j as RobotId)
    };

    let role = if id == 0 {
        Role::Leader(Box::new(sim.scenario))
    } else {
        Role::Pursuer(Box::new(GeneratedController::new(
            platoon.controller,
            &sim.robot,
        )?))
    };
    let mut agent = Agent::new(
        id as RobotId,
        n as u16,
        role,
        AgentParams::for_sampling_time(dt),
        sim.platoon,
        sim.robot,
    );
    let neighbours = agent.neighbours();
    let mut placement = ChaCha8Rng::seed_from_u64(sim.seed);
    let mut pose = sim.initial_poses(&mut placement)[id];
    let mut rng = ChaCha8Rng::seed_from_u64(
        sim.seed
            .wrapping_add(CAMERA_SEED_STRIDE.wrapping_mul(id as u64 + 1)),
    );
    let imperfect = sim.noise.is_imperfect(dt);
    let mut camera = Camera::new(sim.noise, dt);
    let mut estimator =
        imperfect.then(|| PoseEstimator::new(sim.estimator, &sim.noise, sim.process_noise, dt));

    let mut first = 0u64;
    if resume {
        let old = fs::read_to_string(log_path).map_err(io(log_path))?;
        if let Some(last) = old.lines().rev().find_map(parse_step) {
            // The last logged command was applied over its step; the robot
            // has stood since.
            let (twist, _) = sim.robot.saturate(last.sample.command);
            pose = integrate(last.sample.pose, twist, dt);
        }
        first = (((now_ms() as f64 - start) / period_ms).ceil().max(0.0)) as u64;
        // The robot stands: a frame of it now is a frame of it at once.
        if let Some(e) = &mut estimator {
            let frame = camera.step(0, &[pose], &mut rng).map(|f| f[0]);
            let _ = e.step(first, Twist::default(), frame);
        }
    }
    let mut log = fs::OpenOptions::new()
        .create(true)
        .append(resume)
        .write(true)
        .truncate(!resume)
        .open(log_path)
        .map_err(io(log_path))?;

    let start_twist = sim.scenario.leader_twist(0.0);
    let mut applied = if resume {
        Twist::default()
    } else {
        start_twist
    };
    let mut used = pose;
    let send = |agent: &mut Agent, message: &[u8]| {
        for &j in &neighbours {
            // Best effort, as UDP is: a neighbour that is not there loses it.
            let _ = socket.send_to(message, addr(usize::from(j)));
        }
        agent.count_sent(neighbours.len() as u64);
    };
    if !resume {
        sleep_until_ms(start - period_ms);
        let m = agent.hello(pose, start_twist);
        send(&mut agent, &m);
    }
    let mut buf = [0u8; RECV_BUFFER_LEN];
    for k in first..steps {
        sleep_until_ms(start + k as f64 * period_ms);
        loop {
            match socket.recv_from(&mut buf) {
                Ok((len, from)) => {
                    let _ = agent.receive(robot_of(from), &buf[..len]);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // A refused earlier send (ICMP) shows here: nothing to read.
                Err(_) => break,
            }
        }
        let frame = if imperfect {
            camera.step(k, &[pose], &mut rng).map(|f| f[0])
        } else {
            Some(crate::estimate::Measurement { pose, taken: k })
        };
        let seen = match &mut estimator {
            Some(e) => e.step(k, applied, frame),
            None => frame.map(|m| m.pose),
        };
        if let Some(p) = seen {
            used = p;
        }
        let out = agent.step(k, used);
        send(&mut agent, &out.message);
        let sample = RobotSample {
            pose,
            estimate: used,
            measured: frame.map(|m| m.pose),
            command: out.twist,
            u: out.u,
            error: Default::default(),
            seen: out.errors.map(|e| e.error).unwrap_or_default(),
            spacing_error: 0.0,
            saturated: out.saturated,
            source: out.source,
        };
        writeln!(log, "{}", format_step(k, &sample)).map_err(io(log_path))?;
        let (twist, _) = sim.robot.saturate(out.twist);
        let driven = crate::sim::slipped(&sim.robot, twist, sim.wheel_slip, &mut rng);
        pose = integrate(pose, driven, dt);
        applied = twist;
    }
    let s = agent.stats();
    writeln!(
        log,
        "{STATS_PREFIX}{},{},{},{}",
        s.sent,
        s.received,
        s.rejected.total(),
        s.stale
    )
    .map_err(io(log_path))?;
    Ok(())
}

/// A kill (and optional restart) of one agent process during a launch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kill {
    /// The robot whose process is killed.
    pub robot: usize,
    /// The step at which it is killed.
    pub at_step: u64,
    /// Steps after which it is started again with `--resume` (None: never).
    pub restart_after: Option<u64>,
}

fn parse_kill(s: &str) -> Result<Kill, String> {
    let bad = || format!("--kill: expected ROBOT@STEP or ROBOT@STEP+RESTART, got '{s}'");
    let (robot, rest) = s.split_once('@').ok_or_else(bad)?;
    let (at, restart) = match rest.split_once('+') {
        Some((a, r)) => (a, Some(r.parse().map_err(|_| bad())?)),
        None => (rest, None),
    };
    Ok(Kill {
        robot: robot.parse().map_err(|_| bad())?,
        at_step: at.parse().map_err(|_| bad())?,
        restart_after: restart,
    })
}

/// `formation launch`.
#[derive(Debug, Clone, Args)]
pub struct LaunchArgs {
    /// The platoon (as for `formation simulate`).
    #[command(flatten)]
    pub platoon: PlatoonArgs,
    /// The outputs.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Wall-clock speed-up: the agents run step k at k·dt/SPEEDUP.
    #[arg(long, default_value_t = 1.0)]
    pub speedup: f64,
    /// Kill robot R's process at step S (`R@S`), and start it again with
    /// --resume T steps later (`R@S+T`). Repeatable.
    #[arg(long, value_parser = parse_kill)]
    pub kill: Vec<Kill>,
    /// Directory for the configuration and the agents' logs (default: a
    /// new directory under the system's temporary directory).
    #[arg(long)]
    pub work_dir: Option<PathBuf>,
}

/// What became of one agent process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentExit {
    /// The robot.
    pub robot: usize,
    /// Whether its last instance ended normally (exit code 0).
    pub success: bool,
    /// How it ended, as the operating system says.
    pub status: String,
    /// Steps of the run for which it logged nothing.
    pub missing_steps: u64,
    /// What the launcher did to it: "killed at step S", "restarted at step S".
    pub events: Vec<String>,
}

/// A merged launch.
#[derive(Debug, Clone)]
pub struct LaunchReport {
    /// The merged log with the true errors.
    pub log: RunLog,
    /// Every agent's end.
    pub exits: Vec<AgentExit>,
}

impl LaunchArgs {
    /// Launches, waits, merges and writes the outputs.
    pub fn execute(&self) -> Result<(), FormationError> {
        let report = self.launch()?;
        for e in &report.exits {
            if !e.success || e.missing_steps > 0 || !e.events.is_empty() {
                let mut what = e.events.clone();
                what.push(format!("last process: {}", e.status));
                println!(
                    "agent {}: {}; {} steps without a log (robot standing)",
                    e.robot,
                    what.join(", "),
                    e.missing_steps
                );
            }
        }
        self.output.emit(&report.log)?;
        let m = &report.log.messages;
        println!(
            "agents: {} processes, messages sent {}, received {}",
            report.exits.len(),
            m.sent,
            m.received
        );
        Ok(())
    }

    /// Starts one `formation agent` process per robot and merges their logs.
    pub fn launch(&self) -> Result<LaunchReport, FormationError> {
        let sim = self.platoon.sim_config()?;
        let n = sim.robots;
        if n > MAX_PROCESSES {
            return Err(FormationError::Config(format!(
                "--robots: launch starts at most {MAX_PROCESSES} processes, got {n}"
            )));
        }
        if !(self.speedup.is_finite() && self.speedup > 0.0) {
            return Err(FormationError::Config(format!(
                "--speedup: must be finite and positive, got {}",
                self.speedup
            )));
        }
        for k in &self.kill {
            if k.robot >= n {
                return Err(FormationError::Config(format!(
                    "--kill: no robot {}",
                    k.robot
                )));
            }
        }
        let dir = match &self.work_dir {
            Some(d) => d.clone(),
            None => std::env::temp_dir().join(format!("formation-launch-{}", std::process::id())),
        };
        fs::create_dir_all(&dir).map_err(io(&dir))?;
        // Free ports: bound by the system, released for the agents.
        let mut ports = Vec::with_capacity(n);
        {
            let mut held = Vec::with_capacity(n);
            for _ in 0..n {
                let s = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).map_err(net("bind"))?;
                ports.push(s.local_addr().map_err(net("local_addr"))?.port());
                held.push(s);
            }
        }
        let cfg = ProcessConfig {
            platoon_args: self.platoon.to_args(),
            ports,
            start_unix_ms: now_ms() + (START_DELAY * 1000.0) as u64,
            speedup: self.speedup,
        };
        let cfg_path = dir.join("launch.json");
        let json = serde_json::to_string_pretty(&cfg).map_err(|source| FormationError::Json {
            path: cfg_path.clone(),
            source,
        })?;
        fs::write(&cfg_path, json).map_err(io(&cfg_path))?;
        let exe = std::env::current_exe().map_err(io(Path::new("formation")))?;
        let log_of = |j: usize| dir.join(format!("agent-{j}.csv"));
        let spawn = |j: usize, resume: bool| -> Result<Child, FormationError> {
            let mut c = Command::new(&exe);
            c.arg("agent")
                .arg("--id")
                .arg(j.to_string())
                .arg("--config")
                .arg(&cfg_path)
                .arg("--log")
                .arg(log_of(j));
            if resume {
                c.arg("--resume");
            }
            c.spawn().map_err(io(&exe))
        };
        let mut children: Vec<Child> = (0..n).map(|j| spawn(j, false)).collect::<Result<_, _>>()?;
        let period_ms = sim.dt * 1000.0 / self.speedup;
        // Kills and restarts in time order.
        let mut events: Vec<(u64, usize, bool)> = Vec::new();
        for k in &self.kill {
            events.push((k.at_step, k.robot, false));
            if let Some(r) = k.restart_after {
                events.push((k.at_step + r, k.robot, true));
            }
        }
        events.sort();
        let mut history: Vec<Vec<String>> = vec![Vec::new(); n];
        for (step, robot, restart) in events {
            sleep_until_ms(cfg.start_unix_ms as f64 + step as f64 * period_ms);
            if restart {
                let _ = children[robot].wait();
                children[robot] = spawn(robot, true)?;
                history[robot].push(format!("restarted at step {step}"));
            } else {
                // An agent that already ended cannot be killed: nothing to do.
                let _ = children[robot].kill();
                history[robot].push(format!("killed at step {step}"));
            }
        }
        let mut statuses = Vec::with_capacity(n);
        for c in &mut children {
            statuses.push(c.wait().map_err(io(&exe))?);
        }
        let mut logs = Vec::with_capacity(n);
        for j in 0..n {
            logs.push(fs::read_to_string(log_of(j)).unwrap_or_default());
        }
        let (log, missing) = merge_logs(&sim, self.platoon.controller.name(), &logs)?;
        let exits = statuses
            .iter()
            .enumerate()
            .map(|(j, s)| AgentExit {
                robot: j,
                success: s.success(),
                status: s.to_string(),
                missing_steps: missing[j],
                events: std::mem::take(&mut history[j]),
            })
            .collect();
        Ok(LaunchReport { log, exits })
    }
}

/// Merges the agents' logs (leader first) into one run log with the errors
/// from the true poses, as `formation run` logs them; a step an agent did
/// not log holds its robot standing at its last pose. Returns the log and
/// the steps each agent did not log.
pub fn merge_logs(
    sim: &SimConfig,
    controller: &str,
    logs: &[String],
) -> Result<(RunLog, Vec<u64>), FormationError> {
    let n = sim.robots;
    let steps = sim.step_count();
    let mut by_robot: Vec<BTreeMap<u64, RobotSample>> = vec![BTreeMap::new(); n];
    let mut messages = MessageStats::default();
    for (j, text) in logs.iter().enumerate().take(n) {
        for line in text.lines() {
            if let Some(rest) = line.strip_prefix(STATS_PREFIX) {
                let v: Vec<u64> = rest.split(',').filter_map(|x| x.parse().ok()).collect();
                if let [sent, received, rejected, stale] = v[..] {
                    messages.sent += sent;
                    messages.received += received;
                    messages.rejected += rejected;
                    messages.stale += stale;
                }
            } else if let Some(s) = parse_step(line) {
                by_robot[j].insert(s.step, s.sample);
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(sim.seed);
    let initial = sim.initial_poses(&mut rng);
    let mut log = RunLog::new(RunMeta {
        controller: controller.to_string(),
        scenario: sim.scenario.name().to_string(),
        robots: n,
        dt: sim.dt,
        spacing: sim.platoon.spacing,
    })?;
    let mut observer = PlatoonObserver::new(n);
    let mut last: Vec<Twist> = vec![sim.scenario.leader_twist(0.0); n];
    let mut standing: Vec<Pose> = initial;
    let mut missing = vec![0u64; n];
    for k in 0..steps as u64 {
        let mut row: Vec<RobotSample> = (0..n)
            .map(|j| match by_robot[j].get(&k) {
                Some(s) => *s,
                None => {
                    missing[j] += 1;
                    RobotSample {
                        pose: standing[j],
                        estimate: standing[j],
                        measured: None,
                        command: Twist::default(),
                        u: [0.0; 2],
                        error: Default::default(),
                        seen: Default::default(),
                        spacing_error: 0.0,
                        saturated: false,
                        source: CommandSource::Stop,
                    }
                }
            })
            .collect();
        let poses: Vec<Pose> = row.iter().map(|s| s.pose).collect();
        let errors = observer.update(&poses, &last, sim.dt, &sim.platoon);
        for (s, e) in row.iter_mut().zip(errors).skip(1) {
            s.error = e.error;
            s.spacing_error = e.front.x;
        }
        log.push_step(k as f64 * sim.dt, &row)?;
        for (j, s) in row.iter().enumerate() {
            let (twist, _) = sim.robot.saturate(s.command);
            standing[j] = integrate(s.pose, twist, sim.dt);
            last[j] = twist;
        }
    }
    // Not read by an agent before it ended: the last steps' datagrams, and
    // what went to a dead agent or was lost.
    messages.in_flight = messages
        .sent
        .saturating_sub(messages.received + messages.stale + messages.rejected);
    log.messages = messages;
    Ok((log, missing))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_logged_step_reads_back_as_written() {
        let s = RobotSample {
            pose: Pose::new(1.25, -0.5, 0.1),
            estimate: Pose::new(1.2, -0.49, 0.11),
            measured: Some(Pose::new(1.3, -0.52, 0.09)),
            command: Twist {
                v: 0.3,
                omega: -0.2,
            },
            u: [0.01, -0.7],
            error: Default::default(),
            seen: crate::tracking::ErrorState {
                x: 0.02,
                y: -0.01,
                theta: 0.005,
            },
            spacing_error: 0.0,
            saturated: true,
            source: CommandSource::Fallback,
        };
        let back = parse_step(&format_step(17, &s)).unwrap();
        assert_eq!((back.step, back.sample), (17, s));
        let none = RobotSample {
            measured: None,
            ..s
        };
        assert_eq!(parse_step(&format_step(3, &none)).unwrap().sample, none);
        assert!(parse_step("#stats,1,2,3,4").is_none());
    }

    #[test]
    fn kills_parse_with_and_without_restart() {
        assert_eq!(
            parse_kill("2@100+50"),
            Ok(Kill {
                robot: 2,
                at_step: 100,
                restart_after: Some(50)
            })
        );
        assert_eq!(parse_kill("1@7").unwrap().restart_after, None);
        assert!(parse_kill("2").is_err() && parse_kill("a@1").is_err());
    }
}
