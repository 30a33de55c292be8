//! SVG plots of a run through the shared `plotting` crate: the robots'
//! trajectories in the plane and each error over time.

use plotting::{line_chart_svg, Series};

use crate::error::FormationError;
use crate::log::{RobotSample, RunLog};

/// Most curves drawn in one chart; larger platoons show robots spread evenly
/// along the platoon (first and last always included), so the legend stays legible.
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
    Ok(vec![
        plot(
            "trajectories.svg",
            format!("Trajectories, {title}"),
            "x (m)",
            "y (m)",
            &trajectories,
            true,
        )?,
        plot(
            "longitudinal_error.svg",
            format!("Longitudinal error, {title}"),
            "t (s)",
            "x_e (m)",
            &errors(|s| s.error.x),
            false,
        )?,
        plot(
            "transversal_error.svg",
            format!("Transversal error, {title}"),
            "t (s)",
            "y_e (m)",
            &errors(|s| s.error.y),
            false,
        )?,
        plot(
            "orientation_error.svg",
            format!("Orientation error, {title}"),
            "t (s)",
            "θ_e (rad)",
            &errors(|s| s.error.theta),
            false,
        )?,
    ])
}
