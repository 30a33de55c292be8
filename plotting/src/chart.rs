//! The layout every plot shares: canvas size, caption, label areas, and the
//! axis-range arithmetic (validation, padding, equal aspect).

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{draw_err, PlotError};

/// Canvas width in pixels.
pub(crate) const WIDTH: u32 = 800;
/// Canvas height in pixels.
pub(crate) const HEIGHT: u32 = 600;
/// Blank border around the chart, pixels.
const MARGIN: u32 = 15;
/// Caption font size, pixels.
const CAPTION_SIZE: u32 = 26;
/// Axis-description font size, pixels.
pub(crate) const LABEL_SIZE: u32 = 20;
/// Tick-label font size, pixels.
pub(crate) const TICK_SIZE: u32 = 16;
/// Height of the area below the x axis (tick labels and description), pixels.
const X_LABEL_AREA: u32 = 45;
/// Width of the area left of the y axis (tick labels and description), pixels.
const Y_LABEL_AREA: u32 = 70;

/// Relative padding added around the data of a line chart, so that extreme
/// points do not sit on the frame.
const DATA_PADDING: f64 = 0.05;
/// Half-width given to a data range of zero extent (all values equal), in
/// data units relative to the value's magnitude, at least [`MIN_HALF_WIDTH`].
const DEGENERATE_HALF_WIDTH: f64 = 0.1;
/// Smallest half-width of a degenerate range (a constant 0 signal).
const MIN_HALF_WIDTH: f64 = 1.0;

/// Title, axis descriptions and the data window of a 2-D plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Axes {
    /// Caption above the plot.
    pub title: String,
    /// Description of the horizontal axis.
    pub x_label: String,
    /// Description of the vertical axis.
    pub y_label: String,
    /// Data window along x, `(lo, hi)`.
    pub x_range: (f64, f64),
    /// Data window along y, `(lo, hi)`.
    pub y_range: (f64, f64),
}

/// Checks that a range is finite and not empty.
pub(crate) fn check_range(axis: &'static str, (lo, hi): (f64, f64)) -> Result<(), PlotError> {
    if lo.is_finite() && hi.is_finite() && lo < hi {
        Ok(())
    } else {
        Err(PlotError::BadRange { axis, lo, hi })
    }
}

/// The range `[min, max]` of `values` padded by [`DATA_PADDING`]; a
/// zero-width range is widened so the chart has an extent.
pub(crate) fn padded_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    if hi > lo {
        let pad = DATA_PADDING * (hi - lo);
        Some((lo - pad, hi + pad))
    } else {
        let half = (DEGENERATE_HALF_WIDTH * lo.abs()).max(MIN_HALF_WIDTH);
        Some((lo - half, hi + half))
    }
}

/// Widens one of the two ranges so that one data unit spans the same number
/// of pixels along x and y on a plotting area of `pixels` (width, height).
pub(crate) fn equal_aspect(
    x: (f64, f64),
    y: (f64, f64),
    pixels: (u32, u32),
) -> ((f64, f64), (f64, f64)) {
    let (pw, ph) = (pixels.0.max(1) as f64, pixels.1.max(1) as f64);
    let units_per_pixel = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
    let widen = |(lo, hi): (f64, f64), p: f64| {
        let mid = 0.5 * (lo + hi);
        let half = 0.5 * units_per_pixel * p;
        (mid - half, mid + half)
    };
    (widen(x, pw), widen(y, ph))
}

/// The chart layout on `area`, with caption and label areas, over the ranges.
pub(crate) fn build<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    title: &str,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>, PlotError>
{
    ChartBuilder::on(area)
        .caption(title, ("sans-serif", CAPTION_SIZE))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(draw_err)
}

/// Pixel size of the plotting area that [`build`] leaves on a canvas of
/// `size` with caption `title` (laid out on a throw-away canvas).
pub(crate) fn plotting_pixels(size: (u32, u32), title: &str) -> Result<(u32, u32), PlotError> {
    let mut scratch = String::new();
    let root = SVGBackend::with_string(&mut scratch, size).into_drawing_area();
    let chart = build(&root, title, (0.0, 1.0), (0.0, 1.0))?;
    Ok(chart.plotting_area().dim_in_pixel())
}

/// Tick labels for an axis spanning `range`: as many decimals as the
/// plotters tick step (about a tenth of the span) needs, and no `-0`.
pub(crate) fn tick_formatter((lo, hi): (f64, f64)) -> impl Fn(&f64) -> String {
    let step = (hi - lo).abs() / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10()).ceil().clamp(0.0, 12.0) as usize
    } else {
        1
    };
    move |v: &f64| {
        let text = format!("{v:.decimals$}");
        match text.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => text,
        }
    }
}

/// Draws the mesh (grid, ticks, axis descriptions).
pub(crate) fn draw_mesh(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x_label: &str,
    y_label: &str,
) -> Result<(), PlotError> {
    let (x, y) = {
        let (x, y) = (chart.x_range(), chart.y_range());
        ((x.start, x.end), (y.start, y.end))
    };
    let (fx, fy) = (tick_formatter(x), tick_formatter(y));
    chart
        .configure_mesh()
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(x_label)
        .y_desc(y_label)
        .axis_desc_style(("sans-serif", LABEL_SIZE))
        .label_style(("sans-serif", TICK_SIZE))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_gives_equal_units_per_pixel() {
        let (x, y) = equal_aspect((0.0, 10.0), (0.0, 1.0), (400, 300));
        let ux = (x.1 - x.0) / 400.0;
        let uy = (y.1 - y.0) / 300.0;
        assert!((ux - uy).abs() < 1e-12);
        // The wider range is kept, the other widened around its centre.
        assert_eq!(x, (0.0, 10.0));
        assert!((0.5 * (y.0 + y.1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn degenerate_range_is_widened() {
        assert_eq!(padded_range([3.0, 3.0].into_iter()), Some((2.0, 4.0)));
        assert_eq!(padded_range(std::iter::empty()), None);
        let (lo, hi) = padded_range([0.0, 10.0].into_iter()).unwrap();
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
    }

    #[test]
    fn tick_labels_have_no_negative_zero() {
        let f = tick_formatter((-1.0, 1.0));
        assert_eq!(f(&-0.0), "0.0");
        assert_eq!(f(&-1e-17), "0.0");
        assert_eq!(f(&-0.2), "-0.2");
        let f = tick_formatter((-0.3, 0.3));
        assert_eq!(f(&0.05), "0.05");
        assert_eq!(tick_formatter((0.0, 600.0))(&100.0), "100");
    }

    #[test]
    fn bad_ranges_are_rejected() {
        assert!(check_range("x", (1.0, 1.0)).is_err());
        assert!(check_range("x", (f64::NAN, 1.0)).is_err());
        assert!(check_range("x", (0.0, 1.0)).is_ok());
    }
}
