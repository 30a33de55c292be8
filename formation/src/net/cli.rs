//! `formation run`: the platoon as networked agents (one thread and one
//! socket per robot, a plant thread), with the outputs of `formation
//! simulate` plus the message counters.

use clap::Args;

use crate::cli::{OutputArgs, PlatoonArgs};
use crate::controller::{
    GeneratedController, LinearFeedback, LocalController, LocalControllerKind,
};
use crate::error::FormationError;
use crate::log::MessageStats;
use crate::report::write_atomic;
use crate::robot::RobotParams;

use super::agent::AgentStats;
use super::fault::{FaultConfig, GilbertElliott};
use super::run::{run_networked, Flood, Pace, RunConfig, RunError, Silence, TransportKind};
use super::wire::RejectReason;

/// Gain of the reference law `--reference-law`: u = −K e with
/// K = [[1, 0, 0], [0, 3, 2]] (u_v from x_e; u_ω from y_e and θ_e), the
/// plain f64 law the crate's tests use independently of the generated code.
const REFERENCE_GAIN: [[f64; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 3.0, 2.0]];
/// Input limits of the reference law: |u_v| ≤ 0.3 m/s, |u_ω| ≤ 1 rad/s, the
/// limits of `specs/unicycle_paper.json`.
const REFERENCE_LIMIT: [f64; 2] = [0.3, 1.0];

/// `formation run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// The platoon.
    #[command(flatten)]
    pub platoon: PlatoonArgs,
    /// The outputs.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Transport between agents: udp (one socket per robot on 127.0.0.1) or inproc.
    #[arg(long, value_parser = parse_transport, default_value = "udp")]
    pub transport: TransportKind,
    /// Probability that a datagram is lost (in the good state when --burst is given).
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
    /// Bursty loss (Gilbert-Elliott): `P_GOOD_TO_BAD,P_BAD_TO_GOOD` or
    /// `P_GOOD_TO_BAD,P_BAD_TO_GOOD,LOSS_IN_BAD` (loss in the bad state defaults to 1).
    #[arg(long, value_parser = parse_burst)]
    pub burst: Option<GilbertElliott>,
    /// Delay of every datagram, ms (rounded up to whole sampling periods).
    #[arg(long, default_value_t = 0.0)]
    pub delay_ms: f64,
    /// Extra random delay, uniform in [0, JITTER] ms (rounded up to periods).
    #[arg(long, default_value_t = 0.0)]
    pub jitter_ms: f64,
    /// Probability that a datagram is sent twice.
    #[arg(long, default_value_t = 0.0)]
    pub duplicate: f64,
    /// Probability that a datagram is held back behind the next one.
    #[arg(long, default_value_t = 0.0)]
    pub reorder: f64,
    /// Seed of the network faults (default: --seed).
    #[arg(long)]
    pub fault_seed: Option<u64>,
    /// A robot that sends nothing for a while: ROBOT:FROM_S:TO_S (repeatable).
    #[arg(long, value_parser = parse_silence)]
    pub silence: Vec<SilenceArg>,
    /// Garbage aimed at one agent's socket: ROBOT:PER_STEP datagrams a step.
    #[arg(long, value_parser = parse_flood)]
    pub flood: Option<(u16, u32)>,
    /// Age up to which an agent uses (and predicts) a neighbour's last message, s.
    #[arg(long)]
    pub hold_age: Option<f64>,
    /// Free running at SPEEDUP times real time (1 = real time): agents use
    /// what has arrived when their tick starts, instead of the reproducible
    /// lock-step.
    #[arg(long, value_name = "SPEEDUP")]
    pub realtime: Option<f64>,
    /// Use the plain linear reference law (u = −K e, K = `[[1,0,0],[0,3,2]]`)
    /// instead of --controller.
    #[arg(long)]
    pub reference_law: bool,
}

/// A `--silence` value: robot and times in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilenceArg {
    /// The silent robot.
    pub robot: u16,
    /// Start of the silence, s.
    pub from: f64,
    /// End of the silence, s.
    pub to: f64,
}

impl RunArgs {
    /// The run configuration these arguments describe.
    pub fn run_config(&self) -> Result<RunConfig, FormationError> {
        let sim = self.platoon.sim_config()?;
        let dt = sim.dt;
        let ticks = |name: &str, ms: f64| -> Result<u32, FormationError> {
            if !(ms.is_finite() && ms >= 0.0) {
                return Err(FormationError::Config(format!(
                    "{name}: must be finite and non-negative, got {ms}"
                )));
            }
            let t = (ms / 1000.0 / dt).ceil();
            if t > f64::from(super::fault::MAX_DELAY_TICKS) {
                return Err(FormationError::Config(format!(
                    "{name}: {ms} ms is {t} steps, at most {}",
                    super::fault::MAX_DELAY_TICKS
                )));
            }
            Ok(t as u32)
        };
        let faults = FaultConfig {
            loss: self.loss,
            burst: self.burst,
            delay_ticks: ticks("--delay-ms", self.delay_ms)?,
            jitter_ticks: ticks("--jitter-ms", self.jitter_ms)?,
            duplicate: self.duplicate,
            reorder: self.reorder,
            seed: self.fault_seed.unwrap_or(self.platoon.seed),
        };
        faults
            .validate()
            .map_err(|e| FormationError::Config(e.to_string()))?;
        let mut config = RunConfig::new(sim, self.transport);
        config.faults = faults;
        if let Some(speedup) = self.realtime {
            if !(speedup.is_finite() && speedup > 0.0) {
                return Err(FormationError::Config(format!(
                    "--realtime: must be finite and positive, got {speedup}"
                )));
            }
            config.pace = Pace::RealTime { speedup };
        }
        if let Some(h) = self.hold_age {
            if !(h.is_finite() && h > 0.0) {
                return Err(FormationError::Config(format!(
                    "--hold-age: must be finite and positive, got {h}"
                )));
            }
            config.agent.hold_age = h;
        }
        if let Some((target, per_step)) = self.flood {
            config.flood = Some(Flood {
                target,
                per_step,
                seed: faults.seed.wrapping_add(1),
            });
        }
        for s in &self.silence {
            let step = |t: f64| (t / dt).round() as u64;
            config.silences.push(Silence {
                robot: s.robot,
                from_step: step(s.from),
                to_step: step(s.to),
            });
        }
        Ok(config)
    }

    /// Runs the networked platoon, prints the tables and the message
    /// counters, and writes the outputs.
    pub fn execute(&self) -> Result<(), FormationError> {
        let config = self.run_config()?;
        let robot = config.sim.robot;
        let report = if self.reference_law {
            run_networked(&config, "linear", |_| reference_law())
        } else {
            let kind = self.platoon.controller;
            // Build one first, so a missing controller is reported once.
            generated_controller(kind, &robot)?;
            let mut failed = None;
            let r = run_networked(&config, kind.name(), |_| {
                generated_controller(kind, &robot).unwrap_or_else(|e| {
                    failed = Some(e);
                    reference_law()
                })
            });
            if let Some(e) = failed {
                return Err(e);
            }
            r
        }
        .map_err(into_formation_error)?;
        self.output.emit(&report.log)?;
        let age = format_messages(&report.log.messages);
        if !age.is_empty() {
            println!("{age}");
        }
        let table = format_agent_table(&report.agents);
        print!("\n{table}");
        if let Some(dir) = &self.output.out {
            let path = dir.join(AGENTS_CSV_NAME);
            write_atomic(&path, format_agent_csv(&report.agents).as_bytes())?;
            println!("wrote {}", path.display());
        }
        Ok(())
    }
}

/// File name of the per-agent message counters inside the output directory.
pub const AGENTS_CSV_NAME: &str = "messages.csv";

/// Columns of the per-agent counters, in the order of [`agent_row`].
const AGENT_COLUMNS: [&str; 10] = [
    "robot",
    "sent",
    "received",
    "rejected",
    "stale",
    "fresh_steps",
    "coasting_steps",
    "lost_steps",
    "mean_age_s",
    "max_age_s",
];

fn agent_row(j: usize, a: &AgentStats) -> [String; 10] {
    let (mean, max) = if a.age_count > 0 {
        (
            format!("{:.3}", a.age_sum / a.age_count as f64),
            format!("{:.3}", a.age_max),
        )
    } else {
        ("-".into(), "-".into())
    };
    [
        j.to_string(),
        a.sent.to_string(),
        a.received.to_string(),
        a.rejected.total().to_string(),
        a.stale.to_string(),
        a.fresh_steps.to_string(),
        a.coasting_steps.to_string(),
        a.lost_steps.to_string(),
        mean,
        max,
    ]
}

/// Per-agent message counters and how each used its front data, as a table.
pub fn format_agent_table(agents: &[AgentStats]) -> String {
    let mut out = String::from("Messages per agent\n");
    let line =
        |cells: &[String]| cells.iter().map(|c| format!("{c:>15}")).collect::<String>() + "\n";
    out += &line(&AGENT_COLUMNS.map(String::from));
    for (j, a) in agents.iter().enumerate() {
        out += &line(&agent_row(j, a));
    }
    out
}

/// The same counters as CSV, with the refusals split by reason
/// (`rejected_length`, `rejected_magic`, ...).
pub fn format_agent_csv(agents: &[AgentStats]) -> String {
    let mut header: Vec<String> = AGENT_COLUMNS.iter().map(|c| c.to_string()).collect();
    header.extend(
        RejectReason::ALL
            .iter()
            .map(|r| format!("rejected_{}", r.name())),
    );
    let mut out = header.join(",") + "\n";
    for (j, a) in agents.iter().enumerate() {
        let mut row: Vec<String> = agent_row(j, a).to_vec();
        row.extend(
            RejectReason::ALL
                .iter()
                .map(|&r| a.rejected.get(r).to_string()),
        );
        out += &(row.join(",") + "\n");
    }
    out
}

/// The line on the age of the neighbour data used, which the tables (with
/// their message counters) leave out; empty when no data was used.
pub fn format_messages(m: &MessageStats) -> String {
    match (m.mean_age, m.max_age) {
        (Some(mean), Some(max)) => {
            format!("age of neighbour data used: mean {mean:.3} s, max {max:.3} s")
        }
        _ => String::new(),
    }
}

fn reference_law() -> Box<dyn LocalController + Send> {
    Box::new(LinearFeedback {
        gain: REFERENCE_GAIN,
        limit: REFERENCE_LIMIT,
    })
}

/// The generated controller of `kind` for one robot.
fn generated_controller(
    kind: LocalControllerKind,
    robot: &RobotParams,
) -> Result<Box<dyn LocalController + Send>, FormationError> {
    Ok(Box::new(GeneratedController::new(kind, robot)?))
}

fn into_formation_error(e: RunError) -> FormationError {
    match e {
        RunError::Formation(e) => e,
        RunError::Faults(e) => FormationError::Config(e.to_string()),
        RunError::Config(m) => FormationError::Config(m),
        other => FormationError::Network(other.to_string()),
    }
}

fn parse_transport(s: &str) -> Result<TransportKind, String> {
    s.parse()
}

fn parse_burst(s: &str) -> Result<GilbertElliott, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let num = |i: usize, name: &str| -> Result<f64, String> {
        parts[i]
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("--burst: {name} '{}' is not a number", parts[i]))
    };
    match parts.len() {
        2 | 3 => Ok(GilbertElliott {
            p_good_to_bad: num(0, "P_GOOD_TO_BAD")?,
            p_bad_to_good: num(1, "P_BAD_TO_GOOD")?,
            loss_bad: if parts.len() == 3 {
                num(2, "LOSS_IN_BAD")?
            } else {
                1.0
            },
        }),
        _ => Err(format!(
            "--burst: expected P_GOOD_TO_BAD,P_BAD_TO_GOOD[,LOSS_IN_BAD], got '{s}'"
        )),
    }
}

fn parse_silence(s: &str) -> Result<SilenceArg, String> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 {
        return Err(format!("--silence: expected ROBOT:FROM_S:TO_S, got '{s}'"));
    }
    let robot = parts[0]
        .parse::<u16>()
        .map_err(|_| format!("--silence: robot '{}' is not a robot number", parts[0]))?;
    let time = |p: &str| -> Result<f64, String> {
        let t = p
            .parse::<f64>()
            .map_err(|_| format!("--silence: '{p}' is not a time in seconds"))?;
        if t.is_finite() && t >= 0.0 {
            Ok(t)
        } else {
            Err(format!(
                "--silence: time {t} must be finite and non-negative"
            ))
        }
    };
    let (from, to) = (time(parts[1])?, time(parts[2])?);
    if to < from {
        return Err(format!(
            "--silence: ends ({to} s) before it starts ({from} s)"
        ));
    }
    Ok(SilenceArg { robot, from, to })
}

fn parse_flood(s: &str) -> Result<(u16, u32), String> {
    let (robot, rate) = s
        .split_once(':')
        .ok_or_else(|| format!("--flood: expected ROBOT:PER_STEP, got '{s}'"))?;
    let robot = robot
        .parse::<u16>()
        .map_err(|_| format!("--flood: robot '{robot}' is not a robot number"))?;
    let rate = rate
        .parse::<u32>()
        .map_err(|_| format!("--flood: '{rate}' is not a count of datagrams"))?;
    Ok((robot, rate))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Network failures surface as `FormationError::Network` naming the
    /// cause; configuration errors stay configuration errors.
    #[test]
    fn run_errors_map_to_their_kind() {
        match into_formation_error(RunError::AgentStalled(3)) {
            FormationError::Network(m) => assert!(m.contains("agent 3 did not report"), "{m}"),
            e => panic!("wrong kind: {e:?}"),
        }
        match into_formation_error(RunError::Config("steps".into())) {
            FormationError::Config(m) => assert_eq!(m, "steps"),
            e => panic!("wrong kind: {e:?}"),
        }
    }
}
