//! A 2-D slice of a polyhedral partition: filled convex polygons inside the
//! (sliced) region box.

use plotters::prelude::*;

use crate::chart::{self, Axes, HEIGHT, WIDTH};
use crate::error::{draw_err, PlotError};
use crate::palette::colour;

/// One region's slice: a convex polygon filled with palette colour `colour`
/// (the caller's law index, so regions sharing a law share a colour).
#[derive(Debug, Clone, PartialEq)]
pub struct FilledPolygon {
    /// Vertices in order.
    pub vertices: Vec<(f64, f64)>,
    /// Palette index.
    pub colour: usize,
}

/// Relative margin between the region box and the chart frame, so the box
/// outline is visible.
const BOX_MARGIN: f64 = 0.03;
/// Colour of region edges (dark grey, thinner than the box outline).
const EDGE: RGBColor = RGBColor(60, 60, 60);
/// Stroke width of the region-box outline, pixels.
const BOX_WIDTH: u32 = 2;

/// The partition slice as SVG text: each polygon filled (one `<polygon>`
/// element each, drawn in order) with a thin outline, and the region box —
/// `axes.x_range × axes.y_range` — outlined in black.
pub fn partition_svg(axes: &Axes, polygons: &[FilledPolygon]) -> Result<String, PlotError> {
    chart::check_range("x", axes.x_range)?;
    chart::check_range("y", axes.y_range)?;
    for (k, p) in polygons.iter().enumerate() {
        if p.vertices
            .iter()
            .any(|(x, y)| !(x.is_finite() && y.is_finite()))
        {
            return Err(PlotError::NonFinite {
                what: format!("polygon {k}"),
                index: k,
            });
        }
    }
    let widen = |(lo, hi): (f64, f64)| {
        let m = BOX_MARGIN * (hi - lo);
        (lo - m, hi + m)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = chart::build(&root, &axes.title, widen(axes.x_range), widen(axes.y_range))?;
        chart::draw_mesh(&mut chart, &axes.x_label, &axes.y_label)?;
        for p in polygons.iter().filter(|p| p.vertices.len() >= 3) {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    p.vertices.clone(),
                    colour(p.colour).filled(),
                )))
                .map_err(draw_err)?;
            let mut ring = p.vertices.clone();
            ring.push(p.vertices[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    ring,
                    EDGE.stroke_width(1),
                )))
                .map_err(draw_err)?;
        }
        let (x, y) = (axes.x_range, axes.y_range);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x.0, y.0), (x.1, y.1)],
                BLACK.stroke_width(BOX_WIDTH),
            )))
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polygon::rectangle;

    fn axes() -> Axes {
        Axes {
            title: "slice".into(),
            x_label: "x0".into(),
            y_label: "x1".into(),
            x_range: (-1.0, 1.0),
            y_range: (-1.0, 1.0),
        }
    }

    #[test]
    fn one_polygon_element_per_region_in_its_colour() {
        let polys = vec![
            FilledPolygon {
                vertices: rectangle((-1.0, 0.0), (-1.0, 1.0)),
                colour: 0,
            },
            FilledPolygon {
                vertices: rectangle((0.0, 1.0), (-1.0, 1.0)),
                colour: 3,
            },
        ];
        let svg = partition_svg(&axes(), &polys).unwrap();
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert!(svg.contains(&format!("fill=\"{}\"", crate::colour_hex(0))));
        assert!(svg.contains(&format!("fill=\"{}\"", crate::colour_hex(3))));
        assert!(crate::has_text(&svg, "slice"));
    }

    #[test]
    fn rejects_bad_input() {
        let mut a = axes();
        a.x_range = (1.0, -1.0);
        assert!(matches!(
            partition_svg(&a, &[]),
            Err(PlotError::BadRange { axis: "x", .. })
        ));
        let bad = FilledPolygon {
            vertices: vec![(0.0, 0.0), (f64::INFINITY, 0.0), (0.0, 1.0)],
            colour: 0,
        };
        assert!(matches!(
            partition_svg(&axes(), &[bad]),
            Err(PlotError::NonFinite { .. })
        ));
    }
}
