//! SVG plots of a run through the shared `plotting` crate: the robots'
//! trajectories in the plane, each error over time, and, when the
//! measurement is imperfect, pursuer 1's measured and estimated pose
//! against its true one.

use plotting::{line_chart_svg, Series};

use crate::error::FormationError;
use crate::log::{RobotSample, RunLog};

/// Most curves drawn in one chart; larger platoons show robots spread evenly
/// along the platoon (first and last always included), so the legend stays
/// legible, and the chart's title names the robots left out.
pub const MAX_CURVES: usize = 8;

/// Up to [`MAX_CURVES`] robot indices from `first..n`, evenly spread.
fn chosen_robots(first: usize, n: usize) -> Vec<usize> {
    let count = n.saturating_sub(first);
    if count <= MAX_CURVES {
        return (first..n).collect();
    }
    let mut v: Vec<usize> = (0..MAX_CURVES)
        .map(|i| first + i * (count - 1) / (MAX_CURVES - 1))
        .collect();
    v.dedup();
    v
}

/// The title's note on the robots of `first..n` a chart leaves out (empty
/// if it shows them all).
fn omitted_note(first: usize, n: usize) -> String {
    let shown = chosen_robots(first, n);
    let left: Vec<String> = (first..n)
        .filter(|j| !shown.contains(j))
        .map(|j| j.to_string())
        .collect();
    if left.is_empty() {
        String::new()
    } else {
        format!(
            " ({} of {} shown; not shown: {})",
            shown.len(),
            n - first,
            left.join(", ")
        )
    }
}

fn label(j: usize) -> String {
    if j == 0 {
        "leader".into()
    } else {
        format!("pursuer {j}")
    }
}

/// Every plot of a run as (file name, SVG text).
pub fn all_plots(log: &RunLog) -> Result<Vec<(String, String)>, FormationError> {
    let n = log.meta.robots;
    let title = format!(
        "{} / {} / {} robots",
        log.meta.controller, log.meta.scenario, n
    );
    let plot = |name: &str, caption: String, x: &str, y: &str, s: &[Series], eq: bool| {
        line_chart_svg(&caption, x, y, s, eq)
            .map(|svg| (name.to_string(), svg))
            .map_err(|source| FormationError::Plot {
                name: name.to_string(),
                source,
            })
    };
    let trajectories: Vec<Series> = chosen_robots(0, n)
        .into_iter()
        .map(|j| Series {
            label: label(j),
            points: log.robot(j).map(|s| (s.pose.x, s.pose.y)).collect(),
        })
        .collect();
    let errors = |pick: fn(&RobotSample) -> f64| -> Vec<Series> {
        chosen_robots(1, n)
            .into_iter()
            .map(|j| Series {
                label: label(j),
                points: log
                    .times()
                    .iter()
                    .zip(log.robot(j))
                    .map(|(&t, s)| (t, pick(s)))
                    .collect(),
            })
            .collect()
    };
    let all = omitted_note(0, n);
    let pursuers = omitted_note(1, n);
    let mut out = vec![
        plot(
            "trajectories.svg",
            format!("Trajectories, {title}{all}"),
            "x (m)",
            "y (m)",
            &trajectories,
            true,
        )?,
        plot(
            "longitudinal_error.svg",
            format!("Longitudinal error, {title}{pursuers}"),
            "t (s)",
            "x_e (m)",
            &errors(|s| s.error.x),
            false,
        )?,
        plot(
            "transversal_error.svg",
            format!("Transversal error, {title}{pursuers}"),
            "t (s)",
            "y_e (m)",
            &errors(|s| s.error.y),
            false,
        )?,
        plot(
            "orientation_error.svg",
            format!("Orientation error, {title}{pursuers}"),
            "t (s)",
            "θ_e (rad)",
            &errors(|s| s.error.theta),
            false,
        )?,
    ];
    // Pursuer 1's measured and estimated pose against the truth, when the
    // two differ from it.
    let imperfect = log
        .robot(1)
        .any(|s| s.estimate != s.pose || s.measured.is_some_and(|m| m != s.pose));
    if imperfect {
        let versus = |pick: fn(&RobotSample, crate::robot::Pose) -> f64| -> Vec<Series> {
            let measured = Series {
                label: "measured − true".into(),
                points: log
                    .times()
                    .iter()
                    .zip(log.robot(1))
                    .filter_map(|(&t, s)| s.measured.map(|m| (t, pick(s, m))))
                    .collect(),
            };
            let estimated = Series {
                label: "used (estimate) − true".into(),
                points: log
                    .times()
                    .iter()
                    .zip(log.robot(1))
                    .map(|(&t, s)| (t, pick(s, s.estimate)))
                    .collect(),
            };
            vec![measured, estimated]
        };
        // Lateral: across the robot's true heading.
        let lateral = |s: &RobotSample, p: crate::robot::Pose| {
            -(p.x - s.pose.x) * s.pose.theta.sin() + (p.y - s.pose.y) * s.pose.theta.cos()
        };
        let heading = |s: &RobotSample, p: crate::robot::Pose| {
            crate::robot::wrap_angle(p.theta - s.pose.theta)
        };
        out.push(plot(
            "estimate_lateral.svg",
            format!("Pursuer 1's lateral position, measured and used, {title}"),
            "t (s)",
            "lateral error (m)",
            &versus(lateral),
            false,
        )?);
        out.push(plot(
            "estimate_heading.svg",
            format!("Pursuer 1's heading, measured and used, {title}"),
            "t (s)",
            "heading error (rad)",
            &versus(heading),
            false,
        )?);
    }
    Ok(out)
}
