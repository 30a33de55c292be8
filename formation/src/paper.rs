//! The published results of the paper, simulation (Tables 1-6) and
//! experiment (Tables 7-9: the real robots with the explicit MPC,
//! neighbour-referenced), each for a leader and two pursuers at d = 1 m,
//! and their comparison with a run of ours.
//!
//! The paper's tables all carry the header "Longitudinal error (m)"; the
//! captions say which error each one holds (Tables 1-3: DLQR longitudinal,
//! transversal, orientation; Tables 4-6: explicit MPC, the same order), and
//! orientation is in radians.

use std::fmt::Write as _;

use crate::controller::LocalControllerKind;
use crate::estimate::{EstimatorKind, MeasurementModel};
use crate::metrics::{ErrorStats, Metrics, PursuerMetrics};
use crate::scenario::Scenario;
use crate::sim::{PlacementError, SimConfig};

/// One published table: (average, maximum absolute, mean square) for the
/// first and the second pursuer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperTable {
    /// Table number in the paper.
    pub number: u8,
    /// Which error.
    pub quantity: Quantity,
    /// First pursuer: average, maximum absolute, mean square.
    pub first: [f64; 3],
    /// Second pursuer: average, maximum absolute, mean square.
    pub second: [f64; 3],
}

/// The three errors of the tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Longitudinal error, m.
    Longitudinal,
    /// Transversal error, m.
    Transversal,
    /// Orientation error, rad.
    Orientation,
}

impl Quantity {
    /// Name and unit.
    pub fn label(self) -> (&'static str, &'static str) {
        match self {
            Quantity::Longitudinal => ("Longitudinal", "m"),
            Quantity::Transversal => ("Transversal", "m"),
            Quantity::Orientation => ("Orientation", "rad"),
        }
    }

    /// Our statistics of this error.
    pub fn of(self, p: &PursuerMetrics) -> ErrorStats {
        match self {
            Quantity::Longitudinal => p.longitudinal,
            Quantity::Transversal => p.transversal,
            Quantity::Orientation => p.orientation,
        }
    }
}

/// Tables 1-3 (DLQR, eq. 28-29).
pub const DLQR_TABLES: [PaperTable; 3] = [
    PaperTable {
        number: 1,
        quantity: Quantity::Longitudinal,
        first: [-0.0011, 0.2760, 0.0016],
        second: [-0.0319, 0.0534, 0.0015],
    },
    PaperTable {
        number: 2,
        quantity: Quantity::Transversal,
        first: [-0.0337, 0.2346, 0.0056],
        second: [-0.0414, 0.1580, 0.0056],
    },
    PaperTable {
        number: 3,
        quantity: Quantity::Orientation,
        first: [0.1657, 0.5658, 0.0819],
        second: [0.1685, 0.3690, 0.0656],
    },
];

/// Tables 4-6 (explicit MPC, eq. 30-31).
pub const EMPC_TABLES: [PaperTable; 3] = [
    PaperTable {
        number: 4,
        quantity: Quantity::Longitudinal,
        first: [0.0494, 0.2048, 0.0031],
        second: [0.0393, 0.0928, 0.0017],
    },
    PaperTable {
        number: 5,
        quantity: Quantity::Transversal,
        first: [0.0262, 0.3604, 0.0095],
        second: [0.0026, 0.3583, 0.0061],
    },
    PaperTable {
        number: 6,
        quantity: Quantity::Orientation,
        first: [0.1615, 0.7427, 0.0908],
        second: [0.1819, 0.3914, 0.0793],
    },
];

/// Tables 7-9 (the experiment of section 6.3: the explicit MPC on the real
/// robots, neighbour-referenced).
pub const EXPERIMENT_TABLES: [PaperTable; 3] = [
    PaperTable {
        number: 7,
        quantity: Quantity::Longitudinal,
        first: [-0.0087, 0.1212, 4.3913e-4],
        second: [0.0059, 0.1227, 9.3130e-4],
    },
    PaperTable {
        number: 8,
        quantity: Quantity::Transversal,
        first: [-0.0011, 0.0737, 2.9314e-4],
        second: [0.0055, 0.1107, 7.6481e-4],
    },
    PaperTable {
        number: 9,
        quantity: Quantity::Orientation,
        first: [-0.1069, 0.3308, 0.0172],
        second: [-0.2507, 0.4220, 0.0655],
    },
];

/// The paths the experiment is rebuilt on (the paper does not say which it
/// drove): every scenario but stop-and-go.
pub const EXPERIMENT_SCENARIOS: [Scenario; 4] = [
    Scenario::Straight,
    Scenario::Circle,
    Scenario::FigureEight,
    Scenario::Sinusoid,
];

/// σ of the experiment's measured positions, m: 1 cm, a ceiling camera's
/// marker localisation over a few metres.
pub const EXPERIMENT_POSITION_NOISE: f64 = 0.01;
/// σ of the experiment's measured headings, rad (the CLI's default
/// [`crate::cli::DEFAULT_HEADING_NOISE`]).
pub const EXPERIMENT_HEADING_NOISE: f64 = crate::cli::DEFAULT_HEADING_NOISE;
/// The experiment camera's frame period, s: 10 Hz, one frame per control
/// step (the controllers' 0.1 s sampling time).
pub const EXPERIMENT_FRAME_PERIOD: f64 = 0.1;
/// The experiment camera's latency, s: one frame (exposure, transfer and
/// marker detection of a 10 Hz camera).
pub const EXPERIMENT_LATENCY: f64 = 0.1;
/// Share of the experiment's measurements that are outliers: 1 %, a marker
/// misread now and then.
pub const EXPERIMENT_OUTLIER_PROBABILITY: f64 = 0.01;
/// Half-width of the experiment's outliers' position error, m (the
/// camera model's default, [`crate::estimate::DEFAULT_OUTLIER_SIZE`]).
pub const EXPERIMENT_OUTLIER_SIZE: f64 = crate::estimate::DEFAULT_OUTLIER_SIZE;
/// Half-width of the experiment's initial placement errors: robots placed
/// by hand on marks 1 m apart, within ±3 cm and ±0.03 rad (1.7°). The
/// paper does not give them; its experiment's largest errors (7-12 cm,
/// 0.33-0.42 rad) bound them: the explicit MPC turns hard to remove a
/// lateral offset, and placement errors of ±5 cm already turn the first
/// pursuer as far as the paper's largest heading error.
pub const EXPERIMENT_PLACEMENT: PlacementError = PlacementError {
    position: 0.03,
    heading: 0.03,
    gap: None,
};

/// The experiment as this crate reads it (README, "Against the paper's
/// Tables 7-9"): leader and two pursuers, d = 1 m, the explicit MPC,
/// neighbour-referenced, the camera of [`EXPERIMENT_POSITION_NOISE`] …
/// [`EXPERIMENT_OUTLIER_SIZE`], each robot's Kalman filter, the placement
/// [`EXPERIMENT_PLACEMENT`] drawn with `seed` (which also seeds the noise).
pub fn experiment_config(scenario: Scenario, seed: u64) -> SimConfig {
    SimConfig {
        noise: MeasurementModel {
            position: EXPERIMENT_POSITION_NOISE,
            heading: EXPERIMENT_HEADING_NOISE,
            frame_period: EXPERIMENT_FRAME_PERIOD,
            latency: EXPERIMENT_LATENCY,
            outlier_probability: EXPERIMENT_OUTLIER_PROBABILITY,
            outlier_size: EXPERIMENT_OUTLIER_SIZE,
        },
        placement: EXPERIMENT_PLACEMENT,
        seed,
        estimator: EstimatorKind::Kalman,
        ..SimConfig::tuned(LocalControllerKind::Mpc, 3, scenario)
    }
}

/// The paper's simulation tables for a controller.
pub fn tables(kind: LocalControllerKind) -> &'static [PaperTable; 3] {
    match kind {
        LocalControllerKind::Dlqr => &DLQR_TABLES,
        LocalControllerKind::Mpc => &EMPC_TABLES,
    }
}

/// Whether our statistic beats the paper's: |average| and maximum absolute
/// and mean square each no larger.
pub fn beats(ours: f64, paper: f64, row: usize) -> bool {
    if row == 0 {
        ours.abs() <= paper.abs()
    } else {
        ours <= paper
    }
}

/// Figures of the paper's simulation tables for `kind` that a 3-robot run
/// beats, out of the 18 (3 tables × 3 rows × 2 pursuers); `None` if the run
/// is not 3 robots.
pub fn count_beaten(kind: LocalControllerKind, m: &Metrics) -> Option<(usize, usize)> {
    count_beaten_in(tables(kind), m)
}

/// Figures of `published` that a 3-robot run beats, out of the 18; `None`
/// if the run is not 3 robots.
pub fn count_beaten_in(published: &[PaperTable; 3], m: &Metrics) -> Option<(usize, usize)> {
    if m.pursuers.len() != 2 {
        return None;
    }
    let mut won = 0;
    let mut total = 0;
    for t in published {
        for (p, published) in m.pursuers.iter().zip([t.first, t.second]) {
            let s = t.quantity.of(p);
            for (row, (ours, paper)) in [s.mean, s.max_abs, s.mse]
                .into_iter()
                .zip(published)
                .enumerate()
            {
                total += 1;
                won += usize::from(beats(ours, paper, row));
            }
        }
    }
    Some((won, total))
}

/// A figure as the paper prints it (4 decimals), or with 3 significant
/// digits in scientific form below 10⁻³, where 4 decimals would show 0.
fn figure(v: f64) -> String {
    /// Below this magnitude four decimals would print 0.0000 or 0.000x.
    const SMALL: f64 = 1e-3;
    if v != 0.0 && v.abs() < SMALL {
        format!("{v:.2e}")
    } else {
        format!("{v:.4}")
    }
}

/// Markdown tables of a 3-robot run next to the paper's simulation tables
/// for `kind` (ours | paper per pursuer; a figure of ours that beats the
/// paper's is marked ✓).
pub fn comparison_markdown(kind: LocalControllerKind, m: &Metrics) -> String {
    comparison_markdown_in(tables(kind), kind, m)
}

/// [`comparison_markdown`] against the tables `published`.
pub fn comparison_markdown_in(
    published: &[PaperTable; 3],
    kind: LocalControllerKind,
    m: &Metrics,
) -> String {
    let mut out = String::new();
    for t in published {
        let (name, unit) = t.quantity.label();
        let _ = writeln!(
            out,
            "\n{name} error ({unit}), {} / {}: ours vs the paper's Table {}\n",
            kind.name(),
            m.scenario,
            t.number
        );
        let _ = writeln!(
            out,
            "| | pursuer 1 (ours) | pursuer 1 (paper) | pursuer 2 (ours) | pursuer 2 (paper) |"
        );
        let _ = writeln!(out, "| --- | ---: | ---: | ---: | ---: |");
        for (row, label) in [
            "Average error",
            "Maximum absolute error",
            "Mean square error",
        ]
        .into_iter()
        .enumerate()
        {
            let _ = write!(out, "| {label} |");
            for (p, published) in m.pursuers.iter().zip([t.first, t.second]) {
                let s = t.quantity.of(p);
                let ours = [s.mean, s.max_abs, s.mse][row];
                let mark = if beats(ours, published[row], row) {
                    " ✓"
                } else {
                    ""
                };
                let _ = write!(
                    out,
                    " {}{mark} | {} |",
                    figure(ours),
                    figure(published[row])
                );
            }
            let _ = writeln!(out);
        }
    }
    out
}
