//! Why a plot could not be drawn.

use thiserror::Error;

/// Why a plot could not be drawn.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlotError {
    /// Nothing to draw (no series, or only empty ones).
    #[error("nothing to plot: {0}")]
    NoData(String),
    /// A coordinate or value is NaN or infinite.
    #[error("{what}: non-finite value at index {index}")]
    NonFinite {
        /// Which series, polygon or grid holds it.
        what: String,
        /// Index of the offending point or cell.
        index: usize,
    },
    /// An axis range that is empty, reversed or not finite.
    #[error("bad {axis} range [{lo}, {hi}]: must be finite with lo < hi")]
    BadRange {
        /// `x` or `y`.
        axis: &'static str,
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// A grid whose value count does not match its shape.
    #[error("grid of {nx} x {ny} cells has {len} values")]
    GridShape {
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// Values given.
        len: usize,
    },
    /// The drawing backend failed.
    #[error("drawing failed: {0}")]
    Draw(String),
}

/// Maps any plotters drawing error into [`PlotError::Draw`].
pub(crate) fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}
