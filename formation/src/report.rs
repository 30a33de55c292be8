//! Outputs of a run: the paper-style tables (text), the CSV log, the
//! metrics JSON (`INTERFACES.md`) and the SVG plots, written by
//! [`write_outputs`] for simulated and networked runs alike.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use crate::error::FormationError;
use crate::log::RunLog;
use crate::metrics::{ErrorStats, Metrics, PursuerMetrics};
use crate::plots;

/// File name of the CSV log inside the output directory.
pub const CSV_NAME: &str = "log.csv";
/// File name of the metrics JSON inside the output directory.
pub const METRICS_NAME: &str = "metrics.json";

/// Writes `contents` to `path` through a temporary file in the same
/// directory and a rename, so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), FormationError> {
    let io = |source| FormationError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{file_name}.tmp{}", std::process::id()));
    fs::write(&tmp, contents).map_err(io)?;
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io(e)
    })
}

/// Picks one error signal's statistics from a pursuer's metrics.
type PickStats = fn(&PursuerMetrics) -> ErrorStats;
/// Picks one statistic.
type PickValue = fn(&ErrorStats) -> f64;
/// Formats one per-pursuer figure.
type FormatFigure = fn(&PursuerMetrics) -> String;

/// The three tables of the paper (longitudinal, transversal, orientation
/// error; rows average, maximum absolute, mean square; one column per
/// pursuer), followed by the collision, saturation and string-stability lines.
pub fn format_tables(m: &Metrics) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "controller {}, scenario {}, {} robots, {} steps of {} s, d = {} m",
        m.controller, m.scenario, m.robots, m.steps, m.dt, m.spacing
    );
    let tables: [(&str, &str, PickStats); 4] = [
        ("Longitudinal error", "m", |p| p.longitudinal),
        ("Transversal error", "m", |p| p.transversal),
        ("Orientation error", "rad", |p| p.orientation),
        ("Spacing error (eq. 19)", "m", |p| p.spacing),
    ];
    for (title, unit, pick) in tables {
        let _ = writeln!(out, "\n{title} ({unit})");
        let _ = write!(out, "{:<24}", "");
        for p in &m.pursuers {
            let _ = write!(out, "{:>12}", format!("pursuer {}", p.robot));
        }
        let _ = writeln!(out);
        let rows: [(&str, PickValue); 3] = [
            ("Average error", |s| s.mean),
            ("Maximum absolute error", |s| s.max_abs),
            ("Mean square error", |s| s.mse),
        ];
        for (name, value) in rows {
            let _ = write!(out, "{name:<24}");
            for p in &m.pursuers {
                let _ = write!(out, "{:>12.4e}", value(&pick(p)));
            }
            let _ = writeln!(out);
        }
    }
    let _ = writeln!(out, "\nPer pursuer (chatter and estimate)");
    let band = format!(
        "θ_e crossings ±{} rad",
        crate::metrics::HEADING_CROSSING_BAND
    );
    let steady = format!("θ_e RMS after {} s", crate::metrics::START_UP);
    let per: [(&str, FormatFigure); 6] = [
        ("saturated share", |p| format!("{:.4}", p.saturated_share)),
        ("θ_e zero crossings", |p| {
            p.heading_zero_crossings.to_string()
        }),
        (&band, |p| p.heading_crossings.to_string()),
        (&steady, |p| format!("{:.4}", p.orientation_steady_rms)),
        ("estimate RMS, m", |p| {
            format!("{:.4}", p.estimate_position_rms)
        }),
        ("estimate RMS, rad", |p| {
            format!("{:.4}", p.estimate_heading_rms)
        }),
    ];
    for (name, value) in per {
        let _ = write!(out, "{name:<24}");
        for p in &m.pursuers {
            let _ = write!(out, "{:>12}", value(p));
        }
        let _ = writeln!(out);
    }
    let s = &m.string_stability;
    let _ = writeln!(
        out,
        "\nmin distance {:.4} m, saturated share {:.4}, fallback share {:.4}",
        m.min_distance, m.saturated_share, m.fallback_share
    );
    let _ = writeln!(
        out,
        "string stability: peak position error growth {:.3} (max robot-to-robot), last/first {:.3}",
        s.max_peak_growth, s.last_over_first
    );
    let msg = &m.messages;
    if msg.sent > 0 || msg.received > 0 {
        let _ = writeln!(
            out,
            "messages: sent {}, received {}, dropped {}, rejected {}, stale {}, \
             in flight at the end {}",
            msg.sent, msg.received, msg.dropped, msg.rejected, msg.stale, msg.in_flight
        );
    }
    out
}

/// The CSV log: one line per robot per step with pose, command, error-model
/// input, errors, saturation and the command's source.
pub fn format_csv(log: &RunLog) -> String {
    let mut out = String::from(
        "step,t,robot,x,y,theta,v,omega,u_v,u_omega,x_e,y_e,theta_e,spacing_error,saturated,source,\
         est_x,est_y,est_theta,meas_x,meas_y,meas_theta,seen_x_e,seen_y_e,seen_theta_e\n",
    );
    for k in 0..log.steps() {
        let t = log.times()[k];
        for (j, s) in log.step(k).iter().enumerate() {
            let _ = writeln!(
                out,
                "{k},{t},{j},{},{},{},{},{},{},{},{},{},{},{},{},{:?},{},{},{},{},{},{},{}",
                s.pose.x,
                s.pose.y,
                s.pose.theta,
                s.command.v,
                s.command.omega,
                s.u[0],
                s.u[1],
                s.error.x,
                s.error.y,
                s.error.theta,
                s.spacing_error,
                u8::from(s.saturated),
                s.source,
                s.estimate.x,
                s.estimate.y,
                s.estimate.theta,
                s.measured
                    .map(|m| format!("{},{},{}", m.x, m.y, m.theta))
                    .unwrap_or_else(|| ",,".into()),
                s.seen.x,
                s.seen.y,
                s.seen.theta,
            );
        }
    }
    out
}

/// The metrics as the JSON of `INTERFACES.md` (pretty-printed).
pub fn metrics_json(m: &Metrics) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(m)
}

/// What [`write_outputs`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenOutputs {
    /// The run's metrics.
    pub metrics: Metrics,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// Computes the metrics of `log` and writes the outputs: into `out_dir` (if
/// given; created if missing) the CSV log [`CSV_NAME`], [`METRICS_NAME`] and
/// the SVG plots of [`crate::plots`]; to `metrics_json` (if given) the
/// metrics JSON. The tables are returned inside the metrics, for the caller
/// to print with [`format_tables`].
pub fn write_outputs(
    log: &RunLog,
    out_dir: Option<&Path>,
    metrics_json_path: Option<&Path>,
) -> Result<WrittenOutputs, FormationError> {
    let metrics = Metrics::from_log(log);
    let mut files = Vec::new();
    let json = |path: &Path| {
        metrics_json(&metrics).map_err(|source| FormationError::Json {
            path: path.to_path_buf(),
            source,
        })
    };
    if let Some(dir) = out_dir {
        fs::create_dir_all(dir).map_err(|source| FormationError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let csv = dir.join(CSV_NAME);
        write_atomic(&csv, format_csv(log).as_bytes())?;
        files.push(csv);
        let mj = dir.join(METRICS_NAME);
        write_atomic(&mj, json(&mj)?.as_bytes())?;
        files.push(mj);
        for (name, svg) in plots::all_plots(log)? {
            let path = dir.join(name);
            write_atomic(&path, svg.as_bytes())?;
            files.push(path);
        }
    }
    if let Some(path) = metrics_json_path {
        write_atomic(path, json(path)?.as_bytes())?;
        files.push(path.to_path_buf());
    }
    Ok(WrittenOutputs { metrics, files })
}
