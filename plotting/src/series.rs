//! Line charts of time series and planar trajectories.

use plotters::prelude::*;

use crate::chart::{self, HEIGHT, WIDTH};
use crate::error::{draw_err, PlotError};
use crate::palette::colour;

/// One named curve: points `(x, y)` joined in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// Stroke width of the curves, pixels.
const LINE_WIDTH: u32 = 2;
/// Length of the legend's line sample, pixels.
const LEGEND_SAMPLE: i32 = 20;

/// A line chart of `series` as SVG text, one palette colour per series.
///
/// With `equal_aspect` one unit spans the same length on both axes (for
/// trajectories in the plane); otherwise each axis fits its data.
/// Empty series are drawn as legend entries only; at least one point overall
/// is required, and every coordinate must be finite.
pub fn line_chart_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    equal_aspect: bool,
) -> Result<String, PlotError> {
    for s in series {
        if let Some(i) = s
            .points
            .iter()
            .position(|(x, y)| !(x.is_finite() && y.is_finite()))
        {
            return Err(PlotError::NonFinite {
                what: format!("series '{}'", s.label),
                index: i,
            });
        }
    }
    let all = || series.iter().flat_map(|s| s.points.iter());
    let no_data = || PlotError::NoData(format!("'{title}': no series has a point"));
    let mut x = chart::padded_range(all().map(|p| p.0)).ok_or_else(no_data)?;
    let mut y = chart::padded_range(all().map(|p| p.1)).ok_or_else(no_data)?;
    if equal_aspect {
        let pixels = chart::plotting_pixels((WIDTH, HEIGHT), title)?;
        (x, y) = chart::equal_aspect(x, y, pixels);
    }

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = chart::build(&root, title, x, y)?;
        chart::draw_mesh(&mut chart, x_label, y_label)?;
        for (k, s) in series.iter().enumerate() {
            let style = colour(k).stroke_width(LINE_WIDTH);
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), style))
                .map_err(draw_err)?
                .label(s.label.as_str())
                .legend(move |(px, py)| {
                    PathElement::new(vec![(px, py), (px + LEGEND_SAMPLE, py)], style)
                });
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", chart::TICK_SIZE))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine() -> Series {
        Series {
            label: "sin".into(),
            points: (0..50)
                .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin()))
                .collect(),
        }
    }

    #[test]
    fn draws_one_polyline_per_series_with_its_label() {
        let cos = Series {
            label: "cos".into(),
            points: (0..50)
                .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).cos()))
                .collect(),
        };
        let svg = line_chart_svg("waves", "t [s]", "y", &[sine(), cos], false).unwrap();
        assert!(svg.starts_with("<svg"));
        for t in ["waves", "sin", "cos", "t [s]"] {
            assert!(crate::has_text(&svg, t), "{t}");
        }
        // Each series is one polyline in its own colour (legend samples add one more each).
        for k in 0..2 {
            let stroke = format!("stroke=\"{}\"", crate::colour_hex(k));
            assert_eq!(svg.matches(&stroke).count(), 2, "series {k}");
        }
    }

    #[test]
    fn rejects_non_finite_and_empty_input() {
        let bad = Series {
            label: "bad".into(),
            points: vec![(0.0, 1.0), (1.0, f64::NAN)],
        };
        assert_eq!(
            line_chart_svg("t", "x", "y", &[bad], false),
            Err(PlotError::NonFinite {
                what: "series 'bad'".into(),
                index: 1
            })
        );
        let empty = Series {
            label: "e".into(),
            points: vec![],
        };
        assert!(matches!(
            line_chart_svg("t", "x", "y", &[empty], false),
            Err(PlotError::NoData(_))
        ));
        assert!(matches!(
            line_chart_svg("t", "x", "y", &[], true),
            Err(PlotError::NoData(_))
        ));
    }

    #[test]
    fn equal_aspect_trajectory_draws() {
        let circle = Series {
            label: "robot 0".into(),
            points: (0..=64)
                .map(|i| {
                    let a = i as f64 / 64.0 * std::f64::consts::TAU;
                    (5.0 * a.cos(), 5.0 * a.sin())
                })
                .collect(),
        };
        let svg = line_chart_svg("path", "x [m]", "y [m]", &[circle], true).unwrap();
        assert!(crate::has_text(&svg, "robot 0"));
        // The circle's polyline (the first in the series colour) spans as
        // many pixels across as up and down.
        let tag = format!(
            "stroke=\"{}\" stroke-width=\"{LINE_WIDTH}\" points=\"",
            crate::colour_hex(0)
        );
        let start = svg.find(&tag).unwrap() + tag.len();
        let pts: Vec<(i32, i32)> = svg[start..svg[start..].find('"').unwrap() + start]
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        let span = |f: fn(&(i32, i32)) -> i32| {
            pts.iter().map(f).max().unwrap() - pts.iter().map(f).min().unwrap()
        };
        let (w, h) = (span(|p| p.0), span(|p| p.1));
        // Pixel rounding of both ends: at most 2 pixels apart.
        assert!((w - h).abs() <= 2 && w > 100, "{w} x {h}");
    }
}
