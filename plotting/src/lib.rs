//! SVG plots shared by `mpcgen` and `formation`.
//!
//! Every function returns the SVG document as a `String` (no files, no system
//! libraries: the `plotters` SVG backend writes `<text>` elements and leaves
//! fonts to the viewer). Callers write the string where they like.
//!
//! * [`line_chart_svg`]: time series and trajectories ([`Series`]).
//! * [`partition_svg`]: a 2-D slice of a polyhedral partition, one filled
//!   convex polygon per region ([`FilledPolygon`]), coloured by law.
//! * [`heat_map_svg`]: a scalar over a regular grid ([`Grid`]), with a colour bar.
//! * [`polygon`]: the 2-D convex-polygon geometry behind the slice plots.

mod chart;
mod error;
mod heatmap;
mod palette;
mod partition;
pub mod polygon;
mod series;

pub use chart::Axes;
pub use error::PlotError;
pub use heatmap::{heat_map_svg, Grid};
pub use palette::{colour_hex, heat_colour_hex, PALETTE_LEN};
pub use partition::{partition_svg, FilledPolygon};
pub use series::{line_chart_svg, Series};

/// Whether the SVG has a `<text>` element reading exactly `text` (the
/// plotters SVG backend writes the text on a line of its own).
#[cfg(test)]
pub(crate) fn has_text(svg: &str, text: &str) -> bool {
    svg.contains(&format!(">\n{text}\n</text>"))
}
