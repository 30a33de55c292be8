//! Command-line arguments shared by `formation simulate` and `formation run`
//! (the binary in `main.rs` only dispatches).

use std::path::PathBuf;

use clap::Args;

use crate::controller::LocalControllerKind;
use crate::error::FormationError;
use crate::estimate::{EstimatorKind, MeasurementModel, ProcessNoise};
use crate::log::RunLog;
use crate::platoon::{PlatoonParams, SpeedFeedforward};
use crate::report::{format_tables, write_outputs};
use crate::robot::RobotParams;
use crate::scenario::Scenario;
use crate::sim::{simulate_with, PlacementError, SimConfig};

/// σ of the measured heading, rad, when `--noise` is on and
/// `--heading-noise` is not given: 0.02 rad (1.1°), what a ceiling camera
/// resolves of a marker's orientation when it resolves its position to 1 cm.
pub const DEFAULT_HEADING_NOISE: f64 = 0.02;

/// The platoon, its controller and its scenario (shared by every run command).
#[derive(Debug, Clone, Args)]
pub struct PlatoonArgs {
    /// Local controller of every pursuer: empc (eq. 30-31) or dlqr (eq. 28-29).
    #[arg(long, value_parser = parse_controller, default_value = "empc")]
    pub controller: LocalControllerKind,
    /// Robots in the platoon, leader included (2 or more).
    #[arg(long, default_value_t = 3)]
    pub robots: usize,
    /// Leader scenario: straight, circle, figure-eight, sinusoid, stop-and-go
    /// (figure_eight and stop_and_go also accepted).
    #[arg(long, value_parser = parse_scenario, default_value = "straight")]
    pub scenario: Scenario,
    /// Spacing d between robots, m.
    #[arg(long, default_value_t = 1.0)]
    pub spacing: f64,
    /// K1 of eq. 20, the weight of the keep-in-the-middle term (K2 = 1 − K1)
    /// (default: the controller's, see LocalControllerKind::platoon_params).
    #[arg(long)]
    pub k1: Option<f64>,
    /// Time constant of the filter on the neighbours' speeds, s (default:
    /// the controller's).
    #[arg(long)]
    pub speed_filter: Option<f64>,
    /// Time headway of the spacing policy, s (default: the controller's).
    #[arg(long)]
    pub time_headway: Option<f64>,
    /// Speed feedforward: neighbours (the paper's average) or front
    /// (default: the controller's).
    #[arg(long, value_parser = parse_feedforward)]
    pub feedforward: Option<SpeedFeedforward>,
    /// Sampling time, s.
    #[arg(long, default_value_t = 0.1)]
    pub dt: f64,
    /// Number of steps (default: the scenario's full manoeuvre).
    #[arg(long)]
    pub steps: Option<usize>,
    /// σ of the measured positions, m (pose-measurement noise; with any
    /// imperfect measurement the robots run a Kalman filter, see
    /// --raw-measurements).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// σ of the measured headings, rad [default: 0.02 when --noise is above
    /// 0, else 0].
    #[arg(long)]
    pub heading_noise: Option<f64>,
    /// Camera frame rate, Hz (at most one frame per sampling step is used)
    /// [default: one frame per step].
    #[arg(long)]
    pub camera_rate: Option<f64>,
    /// Camera latency, s: a frame arrives this long after it was taken
    /// (rounded to whole steps).
    #[arg(long, default_value_t = 0.0)]
    pub camera_latency: f64,
    /// Probability that one robot's measurement in a frame is an outlier
    /// (a position error up to --outlier-size, any heading).
    #[arg(long, default_value_t = 0.0)]
    pub outliers: f64,
    /// Half-width of an outlier's position error, m.
    #[arg(long, default_value_t = crate::estimate::DEFAULT_OUTLIER_SIZE)]
    pub outlier_size: f64,
    /// Use the raw measurements instead of the Kalman filter's estimate.
    #[arg(long)]
    pub raw_measurements: bool,
    /// The Kalman filter's process noise: σ of the position change per
    /// step that its model does not predict, m.
    #[arg(long, default_value_t = ProcessNoise::DEFAULT.position)]
    pub process_noise: f64,
    /// The Kalman filter's process noise: σ of the heading change per step
    /// that its model does not predict, rad.
    #[arg(long, default_value_t = ProcessNoise::DEFAULT.heading)]
    pub process_heading_noise: f64,
    /// σ of each wheel's relative speed error, drawn every step (the
    /// robots' slip, which their Kalman filters do not know).
    #[arg(long, default_value_t = 0.0)]
    pub wheel_slip: f64,
    /// Half-width of the initial position errors of the pursuers, m.
    #[arg(long, default_value_t = PlacementError::default().position)]
    pub placement: f64,
    /// Half-width of the initial heading errors of the pursuers, rad.
    #[arg(long, default_value_t = PlacementError::default().heading)]
    pub placement_heading: f64,
    /// Initial spacing of the robots, m (default: --spacing).
    #[arg(long)]
    pub initial_gap: Option<f64>,
    /// Seed of the placement errors and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl PlatoonArgs {
    /// The platoon parameters: the controller's tuning
    /// ([`LocalControllerKind::platoon_params`]) with the flags given on top.
    pub fn platoon_params(&self) -> PlatoonParams {
        let tuned = self.controller.platoon_params(self.spacing);
        PlatoonParams {
            k1: self.k1.unwrap_or(tuned.k1),
            speed_filter: self.speed_filter.unwrap_or(tuned.speed_filter),
            speed_feedforward: self.feedforward.unwrap_or(tuned.speed_feedforward),
            time_headway: self.time_headway.unwrap_or(tuned.time_headway),
            ..tuned
        }
    }

    /// The same arguments as a command line (every value given, `Option`s
    /// only when set), for an agent process to parse them again.
    pub fn to_args(&self) -> Vec<String> {
        let mut a: Vec<String> = Vec::new();
        let mut put = |flag: &str, value: String| {
            a.push(format!("--{flag}"));
            a.push(value);
        };
        put("controller", self.controller.name().into());
        put("robots", self.robots.to_string());
        put("scenario", self.scenario.name().into());
        put("spacing", self.spacing.to_string());
        put("dt", self.dt.to_string());
        put("noise", self.noise.to_string());
        put("camera-latency", self.camera_latency.to_string());
        put("outliers", self.outliers.to_string());
        put("outlier-size", self.outlier_size.to_string());
        put("process-noise", self.process_noise.to_string());
        put(
            "process-heading-noise",
            self.process_heading_noise.to_string(),
        );
        put("wheel-slip", self.wheel_slip.to_string());
        put("placement", self.placement.to_string());
        put("placement-heading", self.placement_heading.to_string());
        put("seed", self.seed.to_string());
        let optional = [
            ("k1", self.k1),
            ("speed-filter", self.speed_filter),
            ("time-headway", self.time_headway),
            ("heading-noise", self.heading_noise),
            ("camera-rate", self.camera_rate),
            ("initial-gap", self.initial_gap),
        ];
        for (flag, v) in optional {
            if let Some(v) = v {
                put(flag, v.to_string());
            }
        }
        if let Some(s) = self.steps {
            put("steps", s.to_string());
        }
        if let Some(f) = self.feedforward {
            put(
                "feedforward",
                match f {
                    SpeedFeedforward::Neighbours => "neighbours",
                    SpeedFeedforward::Front => "front",
                }
                .into(),
            );
        }
        if self.raw_measurements {
            a.push("--raw-measurements".into());
        }
        a
    }

    /// The measurement model of `--noise`, `--heading-noise`,
    /// `--camera-rate`, `--camera-latency`, `--outliers`, `--outlier-size`.
    pub fn measurement_model(&self) -> Result<MeasurementModel, FormationError> {
        let heading = self.heading_noise.unwrap_or(if self.noise > 0.0 {
            DEFAULT_HEADING_NOISE
        } else {
            0.0
        });
        let frame_period = match self.camera_rate {
            None => 0.0,
            Some(r) if r.is_finite() && r > 0.0 => 1.0 / r,
            Some(r) => {
                return Err(FormationError::Config(format!(
                    "--camera-rate: must be finite and positive, got {r}"
                )))
            }
        };
        Ok(MeasurementModel {
            position: self.noise,
            heading,
            frame_period,
            latency: self.camera_latency,
            outlier_probability: self.outliers,
            outlier_size: self.outlier_size,
        })
    }

    /// The simulation configuration these arguments describe (validated).
    pub fn sim_config(&self) -> Result<SimConfig, FormationError> {
        let config = SimConfig {
            robots: self.robots,
            scenario: self.scenario,
            dt: self.dt,
            steps: self.steps,
            platoon: self.platoon_params(),
            robot: RobotParams::default(),
            noise: self.measurement_model()?,
            placement: PlacementError {
                position: self.placement,
                heading: self.placement_heading,
                gap: self.initial_gap,
            },
            seed: self.seed,
            estimator: if self.raw_measurements {
                EstimatorKind::Raw
            } else {
                EstimatorKind::Kalman
            },
            process_noise: ProcessNoise {
                position: self.process_noise,
                heading: self.process_heading_noise,
            },
            wheel_slip: self.wheel_slip,
        };
        config.validate()?;
        Ok(config)
    }
}

/// Where the outputs go (shared by every run command).
#[derive(Debug, Clone, Args)]
pub struct OutputArgs {
    /// Directory for the CSV log, the SVG plots and metrics.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// File for the metrics JSON (the form of INTERFACES.md).
    #[arg(long)]
    pub metrics_json: Option<PathBuf>,
}

impl OutputArgs {
    /// Prints the tables of `log` and writes the requested files.
    pub fn emit(&self, log: &RunLog) -> Result<(), FormationError> {
        let written = write_outputs(log, self.out.as_deref(), self.metrics_json.as_deref())?;
        print!("{}", format_tables(&written.metrics));
        for f in &written.files {
            println!("wrote {}", f.display());
        }
        Ok(())
    }
}

/// `formation simulate`.
#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    /// The platoon.
    #[command(flatten)]
    pub platoon: PlatoonArgs,
    /// The outputs.
    #[command(flatten)]
    pub output: OutputArgs,
}

impl SimulateArgs {
    /// Runs the simulation and writes its outputs.
    pub fn execute(&self) -> Result<(), FormationError> {
        let config = self.platoon.sim_config()?;
        let log = simulate_with(&config, self.platoon.controller)?;
        self.output.emit(&log)
    }
}

fn parse_controller(s: &str) -> Result<LocalControllerKind, String> {
    s.parse()
}

fn parse_feedforward(s: &str) -> Result<SpeedFeedforward, String> {
    match s {
        "neighbours" => Ok(SpeedFeedforward::Neighbours),
        "front" => Ok(SpeedFeedforward::Front),
        _ => Err(format!(
            "unknown feedforward '{s}' (expected neighbours or front)"
        )),
    }
}

fn parse_scenario(s: &str) -> Result<Scenario, String> {
    s.parse()
}

/// `formation paper`: the paper's layout (leader + 2 pursuers, d = 1 m) for
/// both controllers, as Markdown tables next to the paper's Tables 1-6; with
/// `--experiment`, the explicit MPC under the measurement model of
/// [`crate::paper::experiment_config`] next to Tables 7-9.
#[derive(Debug, Clone, Args)]
pub struct PaperArgs {
    /// Scenarios to run (repeatable; default: all, or with --experiment the
    /// experiment's paths: straight, circle, figure-eight, sinusoid).
    #[arg(long, value_parser = parse_scenario)]
    pub scenario: Vec<Scenario>,
    /// Seed of the placement errors (and of the measurement noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The experiment (section 6.3, Tables 7-9): explicit MPC, camera
    /// noise 1 cm / 0.02 rad at 10 Hz with 0.1 s latency and 1 % outliers,
    /// each robot's Kalman filter, hand placement within ±3 cm / ±0.03 rad.
    #[arg(long)]
    pub experiment: bool,
    /// With --experiment: use the raw measurements instead of the filter.
    #[arg(long, requires = "experiment")]
    pub raw_measurements: bool,
}

impl PaperArgs {
    /// Runs each controller on each scenario and prints the comparison.
    pub fn execute(&self) -> Result<(), FormationError> {
        if self.experiment {
            return self.experiment();
        }
        let scenarios = if self.scenario.is_empty() {
            Scenario::ALL.to_vec()
        } else {
            self.scenario.clone()
        };
        for kind in LocalControllerKind::ALL {
            for &scenario in &scenarios {
                let config = SimConfig {
                    seed: self.seed,
                    ..SimConfig::tuned(kind, 3, scenario)
                };
                let log = simulate_with(&config, kind)?;
                let m = crate::Metrics::from_log(&log);
                print!("{}", crate::paper::comparison_markdown(kind, &m));
                if let Some((won, total)) = crate::paper::count_beaten(kind, &m) {
                    println!(
                        "\n{}/{}: {won} of {total} figures beat the paper's.",
                        kind, scenario
                    );
                }
            }
        }
        Ok(())
    }

    fn experiment(&self) -> Result<(), FormationError> {
        use crate::paper::{comparison_markdown_in, count_beaten_in, EXPERIMENT_TABLES};
        let scenarios = if self.scenario.is_empty() {
            crate::paper::EXPERIMENT_SCENARIOS.to_vec()
        } else {
            self.scenario.clone()
        };
        let kind = LocalControllerKind::Mpc;
        let (mut won_all, mut total_all) = (0, 0);
        for &scenario in &scenarios {
            let mut config = crate::paper::experiment_config(scenario, self.seed);
            if self.raw_measurements {
                config.estimator = EstimatorKind::Raw;
            }
            let log = simulate_with(&config, kind)?;
            let m = crate::Metrics::from_log(&log);
            print!("{}", comparison_markdown_in(&EXPERIMENT_TABLES, kind, &m));
            let crossings: Vec<String> = m
                .pursuers
                .iter()
                .map(|p| p.heading_crossings.to_string())
                .collect();
            println!(
                "\nsaturated share {:.1} %, heading-error crossings of ±{} rad per pursuer: {}",
                100.0 * m.saturated_share,
                crate::metrics::HEADING_CROSSING_BAND,
                crossings.join(", ")
            );
            if let Some((won, total)) = count_beaten_in(&EXPERIMENT_TABLES, &m) {
                won_all += won;
                total_all += total;
                println!("{kind}/{scenario}: {won} of {total} figures beat Tables 7-9.");
            }
        }
        println!("\nall paths: {won_all} of {total_all} figures beat Tables 7-9.");
        Ok(())
    }
}
