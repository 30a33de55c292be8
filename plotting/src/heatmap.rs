//! A heat map of a scalar over a regular grid, with a colour bar, and
//! optional polygon outlines drawn over it (region boundaries).

use plotters::prelude::*;

use crate::chart::{self, Axes, HEIGHT, LABEL_SIZE, TICK_SIZE, WIDTH};
use crate::error::{draw_err, PlotError};
use crate::palette::heat_colour;

/// Values on an `nx × ny` grid of equal cells covering the [`Axes`] window;
/// `values[j * nx + i]` belongs to the cell in column `i` (from the left) and
/// row `j` (from the bottom). `None` marks a cell without a value
/// (infeasible), drawn grey.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Row-major values, bottom row first.
    pub values: Vec<Option<f64>>,
}

/// Colours of the map: values are quantised to this many levels, so that
/// neighbouring cells of one level merge into one rectangle (saturated
/// inputs give large constant areas) and the SVG stays small; 64 levels are
/// more than the eye separates on a sequential map.
const LEVELS: usize = 64;
/// Fill of cells without a value.
const NO_VALUE: RGBColor = RGBColor(225, 225, 225);
/// Width of the colour-bar panel at the right, pixels.
const BAR_PANEL: u32 = 120;
/// Colour of the overlaid outlines.
const OUTLINE: RGBColor = RGBColor(255, 255, 255);

/// The heat map as SVG text, `value_label` naming the colour bar; each of
/// `outlines` (closed polygons) is drawn over the map as a thin white line.
pub fn heat_map_svg(
    axes: &Axes,
    grid: &Grid,
    value_label: &str,
    outlines: &[Vec<(f64, f64)>],
) -> Result<String, PlotError> {
    chart::check_range("x", axes.x_range)?;
    chart::check_range("y", axes.y_range)?;
    if grid.nx == 0 || grid.ny == 0 || grid.values.len() != grid.nx * grid.ny {
        return Err(PlotError::GridShape {
            nx: grid.nx,
            ny: grid.ny,
            len: grid.values.len(),
        });
    }
    if let Some(i) = grid
        .values
        .iter()
        .position(|v| v.is_some_and(|v| !v.is_finite()))
    {
        return Err(PlotError::NonFinite {
            what: "heat-map grid".into(),
            index: i,
        });
    }
    let (vmin, vmax) = chart::padded_range(grid.values.iter().flatten().copied())
        .map(|_| {
            let it = || grid.values.iter().flatten().copied();
            (
                it().fold(f64::INFINITY, f64::min),
                it().fold(f64::NEG_INFINITY, f64::max),
            )
        })
        .ok_or_else(|| PlotError::NoData(format!("'{}': no cell has a value", axes.title)))?;
    // A constant map still needs a colour-bar extent.
    let (bar_lo, bar_hi) = if vmax > vmin {
        (vmin, vmax)
    } else {
        chart::padded_range([vmin].into_iter()).unwrap_or((vmin - 1.0, vmin + 1.0))
    };
    let level = |v: f64| -> usize {
        let t = (v - bar_lo) / (bar_hi - bar_lo);
        ((t * LEVELS as f64) as usize).min(LEVELS - 1)
    };
    let level_colour = |l: usize| heat_colour((l as f64 + 0.5) / LEVELS as f64);

    let (x, y) = (axes.x_range, axes.y_range);
    let (dx, dy) = ((x.1 - x.0) / grid.nx as f64, (y.1 - y.0) / grid.ny as f64);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (main, bar) = root.split_horizontally(WIDTH - BAR_PANEL);
        let mut chart = chart::build(&main, &axes.title, x, y)?;
        chart::draw_mesh(&mut chart, &axes.x_label, &axes.y_label)?;

        // Runs of equal level along each row become one rectangle.
        let mut cells = Vec::new();
        for j in 0..grid.ny {
            let row = &grid.values[j * grid.nx..(j + 1) * grid.nx];
            let mut i = 0;
            while i < grid.nx {
                let key = row[i].map(level);
                let mut end = i + 1;
                while end < grid.nx && row[end].map(level) == key {
                    end += 1;
                }
                let fill = key.map_or(NO_VALUE, level_colour);
                cells.push(Rectangle::new(
                    [
                        (x.0 + i as f64 * dx, y.0 + j as f64 * dy),
                        (x.0 + end as f64 * dx, y.0 + (j + 1) as f64 * dy),
                    ],
                    fill.filled(),
                ));
                i = end;
            }
        }
        chart.draw_series(cells).map_err(draw_err)?;
        for ring in outlines.iter().filter(|r| r.len() >= 2) {
            let mut closed = ring.clone();
            closed.push(ring[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    closed,
                    OUTLINE.stroke_width(1),
                )))
                .map_err(draw_err)?;
        }

        let mut bar_chart = ChartBuilder::on(&bar)
            .margin_top(15 + 22 + 10)
            .margin_bottom(15 + 45)
            .margin_right(10)
            .right_y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, bar_lo..bar_hi)
            .map_err(draw_err)?;
        let bar_ticks = chart::tick_formatter((bar_lo, bar_hi));
        bar_chart
            .configure_mesh()
            .y_label_formatter(&bar_ticks)
            .disable_x_mesh()
            .disable_x_axis()
            .disable_y_mesh()
            .y_desc(value_label)
            .axis_desc_style(("sans-serif", LABEL_SIZE))
            .label_style(("sans-serif", TICK_SIZE))
            .draw()
            .map_err(draw_err)?;
        let step = (bar_hi - bar_lo) / LEVELS as f64;
        bar_chart
            .draw_series((0..LEVELS).map(|l| {
                let lo = bar_lo + l as f64 * step;
                Rectangle::new([(0.0, lo), (1.0, lo + step)], level_colour(l).filled())
            }))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> Axes {
        Axes {
            title: "u0".into(),
            x_label: "x0".into(),
            y_label: "x1".into(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
        }
    }

    #[test]
    fn runs_merge_and_extremes_get_end_colours() {
        // Two rows of four: a constant row (one rectangle) and a ramp from
        // the minimum to the maximum with a missing cell.
        let grid = Grid {
            nx: 4,
            ny: 2,
            values: vec![
                Some(5.0),
                Some(5.0),
                Some(5.0),
                Some(5.0),
                Some(0.0),
                None,
                Some(9.0),
                Some(10.0),
            ],
        };
        let svg = heat_map_svg(&axes(), &grid, "u", &[]).unwrap();
        let lowest = crate::heat_colour_hex(0.5 / LEVELS as f64);
        let highest = crate::heat_colour_hex((LEVELS as f64 - 0.5) / LEVELS as f64);
        let grey = "#E1E1E1";
        // Map cell + colour-bar swatch for both extremes; grey once.
        assert_eq!(svg.matches(&format!("fill=\"{lowest}\"")).count(), 2);
        assert_eq!(svg.matches(&format!("fill=\"{highest}\"")).count(), 2);
        assert_eq!(svg.matches(&format!("fill=\"{grey}\"")).count(), 1);
    }

    #[test]
    fn rejects_bad_grids() {
        let short = Grid {
            nx: 2,
            ny: 2,
            values: vec![Some(1.0)],
        };
        assert!(matches!(
            heat_map_svg(&axes(), &short, "u", &[]),
            Err(PlotError::GridShape { len: 1, .. })
        ));
        let empty = Grid {
            nx: 1,
            ny: 1,
            values: vec![None],
        };
        assert!(matches!(
            heat_map_svg(&axes(), &empty, "u", &[]),
            Err(PlotError::NoData(_))
        ));
        let nan = Grid {
            nx: 1,
            ny: 1,
            values: vec![Some(f64::NAN)],
        };
        assert!(matches!(
            heat_map_svg(&axes(), &nan, "u", &[]),
            Err(PlotError::NonFinite { index: 0, .. })
        ));
    }
}
