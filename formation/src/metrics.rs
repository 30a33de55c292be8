//! Metrics of a run in the paper's table form (Tables 1-9) plus the checks
//! the paper does not tabulate: the closest approach of any two robots, the
//! share of saturated steps, and string stability.

use serde::{Deserialize, Serialize};

use crate::controller::CommandSource;
use crate::log::{MessageStats, RunLog};

/// Average, maximum absolute and mean square of one error signal (one cell
/// column of Tables 1-9).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Average (signed) error.
    pub mean: f64,
    /// Largest |error|.
    pub max_abs: f64,
    /// Mean of error².
    pub mse: f64,
}

impl ErrorStats {
    /// Statistics of `values` (all zero for an empty sequence).
    pub fn of(values: impl Iterator<Item = f64>) -> Self {
        let (mut n, mut sum, mut sq, mut peak) = (0usize, 0.0, 0.0, 0.0_f64);
        for v in values {
            n += 1;
            sum += v;
            sq += v * v;
            peak = peak.max(v.abs());
        }
        if n == 0 {
            return Self::default();
        }
        Self {
            mean: sum / n as f64,
            max_abs: peak,
            mse: sq / n as f64,
        }
    }

    /// Root mean square, √mse.
    pub fn rms(&self) -> f64 {
        self.mse.sqrt()
    }
}

/// One pursuer's errors (one column of the paper's tables).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PursuerMetrics {
    /// Robot index (the leader is 0).
    pub robot: usize,
    /// Longitudinal error x_e (eq. 20; eq. 19 for the last robot), m.
    pub longitudinal: ErrorStats,
    /// Transversal error y_e (eq. 26), m.
    pub transversal: ErrorStats,
    /// Orientation error θ_e (eq. 27), rad.
    pub orientation: ErrorStats,
    /// Keep-distance error (eq. 19: gap along the path minus d), m; equal
    /// to the longitudinal error when K1 = 0.
    pub spacing: ErrorStats,
    /// Share of this pursuer's steps with the input at a bound or a limit
    /// changing the command.
    #[serde(default)]
    pub saturated_share: f64,
    /// Sign changes of the orientation error θ_e over the run.
    #[serde(default)]
    pub heading_zero_crossings: usize,
    /// Crossings of the orientation error from below −[`HEADING_CROSSING_BAND`]
    /// to above +[`HEADING_CROSSING_BAND`] or back: swings larger than the
    /// camera's heading noise (a chattering heading gives one every few
    /// steps, a smooth one a handful per manoeuvre).
    #[serde(default)]
    pub heading_crossings: usize,
    /// RMS of the orientation error θ_e after the first [`START_UP`]
    /// seconds (the whole run if it is shorter), rad: the heading's wobble
    /// once the placement errors are gone, to compare with the camera's σ.
    #[serde(default)]
    pub orientation_steady_rms: f64,
    /// RMS distance of the pose the robot used (its estimate, or the
    /// measurement) from its true position, m.
    #[serde(default)]
    pub estimate_position_rms: f64,
    /// RMS of the heading the robot used minus its true heading, rad.
    #[serde(default)]
    pub estimate_heading_rms: f64,
}

/// Half-width of the hysteresis band of
/// [`PursuerMetrics::heading_crossings`], rad: twice the camera's heading
/// σ of 0.02 rad (the CLI's default). Measurement noise alone leaves a
/// Gaussian value outside ±2σ on under 5 % of the samples, so a crossing
/// of the whole band is a swing beyond the noise.
pub const HEADING_CROSSING_BAND: f64 = 0.04;

/// Start-up excluded from [`PursuerMetrics::orientation_steady_rms`], s:
/// the explicit MPC removes the initial placement errors within about 5 s
/// (README); 10 s leaves margin.
pub const START_UP: f64 = 10.0;

/// Sign changes of `values` (a zero keeps the previous sign).
pub fn zero_crossings(values: impl Iterator<Item = f64>) -> usize {
    band_crossings(values, 0.0)
}

/// Crossings of `values` from below −`band` to above +`band` or back (a
/// value inside the band keeps the side last left); `band` = 0 counts
/// sign changes.
pub fn band_crossings(values: impl Iterator<Item = f64>, band: f64) -> usize {
    let mut side = 0i8;
    let mut count = 0;
    for v in values {
        let now = if v > band {
            1
        } else if v < -band {
            -1
        } else {
            continue;
        };
        if side != 0 && now != side {
            count += 1;
        }
        side = now;
    }
    count
}

/// Does the error grow from robot to robot along the platoon?
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StringStability {
    /// Per pursuer (robot 1 first): RMS of the position error
    /// √(spacing² + y_e²) (spacing error of eq. 19, transversal y_e), m.
    pub rms_position: Vec<f64>,
    /// Per pursuer: largest position error √(spacing² + y_e²), m.
    pub peak_position: Vec<f64>,
    /// Largest ratio of one pursuer's peak position error to the peak of the
    /// pursuer in front (1 if there is a single pursuer).
    pub max_peak_growth: f64,
    /// Peak position error of the last pursuer over that of the first.
    pub last_over_first: f64,
}

/// Everything reported about a run (the JSON of `INTERFACES.md`, extended).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Controller name.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Robots, leader included.
    pub robots: usize,
    /// Logged steps.
    pub steps: usize,
    /// Sampling time, s.
    pub dt: f64,
    /// Spacing d, m.
    pub spacing: f64,
    /// Per pursuer, robot 1 first.
    pub pursuers: Vec<PursuerMetrics>,
    /// Smallest distance between any two robots over the run, m.
    pub min_distance: f64,
    /// Share of pursuer steps with the input at a bound or a limit changing
    /// the command.
    pub saturated_share: f64,
    /// Share of pursuer steps in which the runtime's fallback (or a stop) acted.
    pub fallback_share: f64,
    /// Growth of the errors along the platoon.
    pub string_stability: StringStability,
    /// Message counters (zero in simulation).
    pub messages: MessageStats,
}

impl Metrics {
    /// The metrics of a logged run.
    pub fn from_log(log: &RunLog) -> Self {
        let n = log.meta.robots;
        let steps = log.steps();
        let pursuers: Vec<PursuerMetrics> = (1..n)
            .map(|j| PursuerMetrics {
                robot: j,
                longitudinal: ErrorStats::of(log.robot(j).map(|s| s.error.x)),
                transversal: ErrorStats::of(log.robot(j).map(|s| s.error.y)),
                orientation: ErrorStats::of(log.robot(j).map(|s| s.error.theta)),
                spacing: ErrorStats::of(log.robot(j).map(|s| s.spacing_error)),
                saturated_share: log.robot(j).filter(|s| s.saturated).count() as f64
                    / steps.max(1) as f64,
                heading_zero_crossings: zero_crossings(log.robot(j).map(|s| s.error.theta)),
                heading_crossings: band_crossings(
                    log.robot(j).map(|s| s.error.theta),
                    HEADING_CROSSING_BAND,
                ),
                orientation_steady_rms: {
                    let skip = (START_UP / log.meta.dt).round() as usize;
                    let skip = if skip < steps { skip } else { 0 };
                    ErrorStats::of(log.robot(j).skip(skip).map(|s| s.error.theta)).rms()
                },
                estimate_position_rms: ErrorStats::of(
                    log.robot(j).map(|s| s.estimate.distance(&s.pose)),
                )
                .rms(),
                estimate_heading_rms: ErrorStats::of(
                    log.robot(j)
                        .map(|s| crate::robot::wrap_angle(s.estimate.theta - s.pose.theta)),
                )
                .rms(),
            })
            .collect();

        let mut min_distance = f64::INFINITY;
        let (mut saturated, mut fallback) = (0usize, 0usize);
        for k in 0..steps {
            let row = log.step(k);
            for (a, sa) in row.iter().enumerate() {
                for sb in &row[a + 1..] {
                    min_distance = min_distance.min(sa.pose.distance(&sb.pose));
                }
                if a > 0 {
                    saturated += usize::from(sa.saturated);
                    fallback += usize::from(sa.source != CommandSource::Law);
                }
            }
        }
        let pursuer_steps = (steps * (n - 1)).max(1) as f64;

        let position =
            |j: usize| ErrorStats::of(log.robot(j).map(|s| s.spacing_error.hypot(s.error.y)));
        let pos: Vec<ErrorStats> = (1..n).map(position).collect();
        let peak: Vec<f64> = pos.iter().map(|s| s.max_abs).collect();
        let ratio = |a: f64, b: f64| {
            if b > 0.0 {
                a / b
            } else if a > 0.0 {
                f64::INFINITY
            } else {
                1.0
            }
        };
        let max_peak_growth = peak
            .windows(2)
            .map(|w| ratio(w[1], w[0]))
            .fold(1.0_f64, f64::max);
        let last_over_first = match (peak.first(), peak.last()) {
            (Some(&f), Some(&l)) => ratio(l, f),
            _ => 1.0,
        };

        Self {
            controller: log.meta.controller.clone(),
            scenario: log.meta.scenario.clone(),
            robots: n,
            steps,
            dt: log.meta.dt,
            spacing: log.meta.spacing,
            pursuers,
            min_distance,
            saturated_share: saturated as f64 / pursuer_steps,
            fallback_share: fallback as f64 / pursuer_steps,
            string_stability: StringStability {
                rms_position: pos.iter().map(ErrorStats::rms).collect(),
                peak_position: peak,
                max_peak_growth,
                last_over_first,
            },
            messages: log.messages,
        }
    }
}
