//! `formation`: simulate (or, with `run`, operate over the network) a
//! neighbour-referenced platoon; see `formation --help`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use formation::cli::{PaperArgs, SimulateArgs};
use formation::FormationError;

/// Neighbour-referenced platoon of differential-drive robots.
#[derive(Debug, Parser)]
#[command(name = "formation", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate the platoon's closed loop; print the error tables and write
    /// the CSV log, SVG plots and metrics JSON.
    Simulate(Box<SimulateArgs>),
    /// The paper's layout (leader + 2 pursuers, d = 1 m) with both
    /// controllers, as Markdown tables next to the paper's Tables 1-6.
    Paper(PaperArgs),
    /// Run the platoon as networked agents (one thread and UDP socket per
    /// robot on 127.0.0.1, a plant thread), with injected network faults;
    /// print and write what `simulate` does, plus message counters.
    Run(Box<formation::net::cli::RunArgs>),
    /// Run one robot as its own process (plant, camera, Kalman filter,
    /// controller, UDP socket) in wall-clock time, as `formation launch`
    /// starts it.
    Agent(formation::net::process::AgentArgs),
    /// Start one `formation agent` process per robot on 127.0.0.1, wait for
    /// them and merge their logs into the outputs of `formation run`.
    Launch(Box<formation::net::process::LaunchArgs>),
}

/// Exit code for bad input (a flag, a value), as for `mpcgen`.
const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for a failure while running or writing outputs.
const EXIT_FAILURE: u8 = 1;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Simulate(args) => args.execute(),
        Command::Paper(args) => args.execute(),
        Command::Run(args) => args.execute(),
        Command::Agent(args) => args.execute(),
        Command::Launch(args) => args.execute(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("formation: {e}");
            ExitCode::from(match e {
                FormationError::Config(_) => EXIT_BAD_INPUT,
                _ => EXIT_FAILURE,
            })
        }
    }
}
