//! The published simulation results of the paper (Tables 1-6: a leader and
//! two pursuers, d = 1 m), and their comparison with a run of ours.
//!
//! The paper's tables all carry the header "Longitudinal error (m)"; the
//! captions say which error each one holds (Tables 1-3: DLQR longitudinal,
//! transversal, orientation; Tables 4-6: explicit MPC, the same order), and
//! orientation is in radians.

use std::fmt::Write as _;

use crate::controller::ControllerKind;
use crate::metrics::{ErrorStats, Metrics, PursuerMetrics};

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

/// The paper's tables for a controller.
pub fn tables(kind: ControllerKind) -> &'static [PaperTable; 3] {
    match kind {
        ControllerKind::Dlqr => &DLQR_TABLES,
        ControllerKind::Empc => &EMPC_TABLES,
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

/// Figures of the paper's tables that a 3-robot run beats, out of the 18
/// (3 tables × 3 rows × 2 pursuers); `None` if the run is not 3 robots.
pub fn count_beaten(kind: ControllerKind, m: &Metrics) -> Option<(usize, usize)> {
    if m.pursuers.len() != 2 {
        return None;
    }
    let mut won = 0;
    let mut total = 0;
    for t in tables(kind) {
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

/// Markdown tables of a 3-robot run next to the paper's (ours | paper per
/// pursuer; a figure of ours that beats the paper's is marked ✓).
pub fn comparison_markdown(kind: ControllerKind, m: &Metrics) -> String {
    let mut out = String::new();
    for t in tables(kind) {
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
