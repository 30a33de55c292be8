//! `mpcgen plot`: a 2-D slice through the state space of an explicit law.
//!
//! The slice through the point `p` along coordinates `i, j` is
//! `{p + s e_i + t e_j}`. On it a region `{x : A x <= b}` (inside the box)
//! becomes the convex polygon
//!
//! ```text
//! { (s, t) in [x_min_i, x_max_i] × [x_min_j, x_max_j] :
//!   a_ri s + a_rj t <= b_r − Σ_{k ≠ i, j} a_rk p_k   for every row r }
//! ```
//!
//! computed by clipping the sliced box by each halfplane (Sutherland–Hodgman,
//! [`plotting::polygon`]). Regions whose slice has no area (they miss the
//! slice or only touch it along an edge) are left out.

use std::path::PathBuf;

use crate::error::Error;
use crate::ir::ExplicitLaw;

/// Arguments of `mpcgen plot`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlotArgs {
    /// The law file (`NAME.law.json`).
    pub law: PathBuf,
    /// The two state coordinates spanning the slice, `I,J` (from 0).
    #[arg(long, value_name = "I,J")]
    pub dims: String,
    /// Value of another coordinate on the slice, `K=V` (repeatable); the
    /// coordinates not given are 0.
    #[arg(long = "at", value_name = "K=V")]
    pub at: Vec<String>,
    /// Instead of the regions, a heat map of input `uK` (for example `u0`).
    #[arg(long, value_name = "uK")]
    pub value: Option<String>,
    /// Zoom: draw only `XMIN,XMAX,YMIN,YMAX` of the slice (inside the
    /// region box; default the whole box).
    #[arg(long, value_name = "XMIN,XMAX,YMIN,YMAX", allow_hyphen_values = true)]
    pub window: Option<String>,
    /// Names of the state coordinates for the axes, comma-separated, one
    /// per state (default `x0,x1,...`).
    #[arg(long, value_name = "NAMES")]
    pub labels: Option<String>,
    /// Cells per axis of the heat map grid.
    #[arg(long, default_value_t = DEFAULT_RESOLUTION)]
    pub resolution: usize,
    /// The SVG file to write.
    #[arg(short = 'o', long = "output", value_name = "FILE.svg")]
    pub output: PathBuf,
}

/// Default heat-map grid: 200 × 200 cells resolve region boundaries to half
/// a percent of the box's side, and the SVG stays below a megabyte after
/// run merging.
pub const DEFAULT_RESOLUTION: usize = 200;
/// Largest heat-map grid per axis (the law is evaluated once per cell).
pub const MAX_RESOLUTION: usize = 2000;

/// A region's slice with less area than this fraction of the sliced box is
/// dropped: clipping a polygon along a facet that only touches the slice
/// leaves a sliver of round-off width (~1e-12 relative), while any region
/// that truly meets the slice covers far more than 1e-9 of it.
pub const SLICE_AREA_TOL: f64 = 1e-9;

/// A 2-D slice of the state space: coordinates `dims` vary over `window`,
/// the others are fixed at their entries of `point` (the `dims` entries of
/// `point` are ignored).
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    /// The two varying coordinates `(i, j)`, `i != j`.
    pub dims: (usize, usize),
    /// A point on the slice (length `n_x`).
    pub point: Vec<f64>,
    /// The drawn part, `((x_i lo, hi), (x_j lo, hi))`, inside the region box.
    pub window: ((f64, f64), (f64, f64)),
}

/// One region's intersection with a slice.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionSlice {
    /// Index of the region in [`ExplicitLaw::regions`].
    pub region: usize,
    /// Index of its law in [`ExplicitLaw::laws`].
    pub law: usize,
    /// The polygon's vertices `(x_i, x_j)`, in order.
    pub vertices: Vec<(f64, f64)>,
}

/// The box of `law` restricted to coordinates `(i, j)`, `(x range, y range)`.
pub fn box_window(law: &ExplicitLaw, (i, j): (usize, usize)) -> ((f64, f64), (f64, f64)) {
    ((law.x_min[i], law.x_max[i]), (law.x_min[j], law.x_max[j]))
}

/// The polygon of every region that meets the slice with positive area, in
/// region order. Empty when a fixed coordinate lies outside the box.
pub fn slice_polygons(law: &ExplicitLaw, slice: &Slice) -> Vec<RegionSlice> {
    let (i, j) = slice.dims;
    let n = law.n_x;
    let fixed_in_box = (0..n)
        .filter(|&k| k != i && k != j)
        .all(|k| slice.point[k] >= law.x_min[k] && slice.point[k] <= law.x_max[k]);
    if !fixed_in_box {
        return Vec::new();
    }
    let (wx, wy) = slice.window;
    let start = plotting::polygon::rectangle(wx, wy);
    let min_area = SLICE_AREA_TOL * plotting::polygon::area(&start);
    let mut out = Vec::new();
    for (r, entry) in law.regions.iter().enumerate() {
        let mut poly = start.clone();
        for (row, b) in entry.a.chunks_exact(n).zip(&entry.b) {
            let fixed: f64 = (0..n)
                .filter(|&k| k != i && k != j)
                .map(|k| row[k] * slice.point[k])
                .sum();
            poly = plotting::polygon::clip_halfplane(&poly, (row[i], row[j]), b - fixed);
            if poly.len() < 3 {
                break;
            }
        }
        if plotting::polygon::area(&poly) > min_area {
            out.push(RegionSlice {
                region: r,
                law: entry.law,
                vertices: poly,
            });
        }
    }
    out
}

/// The default state names `x0, x1, ...`.
pub fn default_names(n_x: usize) -> Vec<String> {
    (0..n_x).map(|k| format!("x{k}")).collect()
}

/// Parses `--labels a,b,c`: exactly one non-empty name per state.
pub fn parse_labels(text: &str, n_x: usize) -> Result<Vec<String>, Error> {
    let names: Vec<String> = text.split(',').map(|s| s.trim().to_string()).collect();
    if names.len() != n_x || names.iter().any(String::is_empty) {
        return Err(Error::input(
            "--labels",
            format!("'{text}': expected {n_x} non-empty comma-separated names"),
        ));
    }
    Ok(names)
}

/// Axis descriptions and title of a slice plot.
fn axes(law: &ExplicitLaw, slice: &Slice, names: &[String], what: &str) -> plotting::Axes {
    let (i, j) = slice.dims;
    let fixed: Vec<String> = (0..law.n_x)
        .filter(|&k| k != i && k != j)
        .map(|k| {
            // "θ_e [rad]" reads "θ_e = 0 rad" in a title.
            match names[k].split_once(" [") {
                Some((name, unit)) => {
                    format!("{name} = {} {}", slice.point[k], unit.trim_end_matches(']'))
                }
                None => format!("{} = {}", names[k], slice.point[k]),
            }
        })
        .collect();
    let title = if fixed.is_empty() {
        format!("{}: {what}", law.provenance.name)
    } else {
        format!("{}, {}: {what}", law.provenance.name, fixed.join(", "))
    };
    let (x_range, y_range) = slice.window;
    plotting::Axes {
        title,
        x_label: names[i].clone(),
        y_label: names[j].clone(),
        x_range,
        y_range,
    }
}

/// The partition slice as SVG: one filled polygon per region meeting the
/// slice, coloured by law; `names` label the state coordinates (one each).
///
/// Colours are numbered over the laws present on the slice (in law order),
/// so a slice with up to [`plotting::PALETTE_LEN`] laws shows each law in a
/// colour of its own even when the whole law has more.
pub fn partition_slice_svg(
    law: &ExplicitLaw,
    slice: &Slice,
    names: &[String],
) -> Result<String, plotting::PlotError> {
    let pieces = slice_polygons(law, slice);
    let mut present: Vec<usize> = pieces.iter().map(|p| p.law).collect();
    present.sort_unstable();
    present.dedup();
    let polygons: Vec<plotting::FilledPolygon> = pieces
        .into_iter()
        .map(|p| plotting::FilledPolygon {
            colour: present.binary_search(&p.law).unwrap_or(p.law),
            vertices: p.vertices,
        })
        .collect();
    let what = format!(
        "{} regions, {} of {} laws",
        polygons.len(),
        present.len(),
        law.laws.len()
    );
    plotting::partition_svg(&axes(law, slice, names, &what), &polygons)
}

/// The law's `output`-th input on an `resolution × resolution` grid of cell
/// centres over the sliced box (`None` where infeasible).
pub fn value_grid(
    law: &ExplicitLaw,
    slice: &Slice,
    output: usize,
    resolution: usize,
) -> plotting::Grid {
    let (i, j) = slice.dims;
    let ((x0, x1), (y0, y1)) = slice.window;
    let (dx, dy) = ((x1 - x0) / resolution as f64, (y1 - y0) / resolution as f64);
    let mut x = slice.point.clone();
    let mut values = Vec::with_capacity(resolution * resolution);
    for r in 0..resolution {
        x[j] = y0 + (r as f64 + 0.5) * dy;
        for c in 0..resolution {
            x[i] = x0 + (c as f64 + 0.5) * dx;
            values.push(law.evaluate(&x).u.map(|u| u[output]));
        }
    }
    plotting::Grid {
        nx: resolution,
        ny: resolution,
        values,
    }
}

/// A heat map of input `output` over the slice as SVG, region outlines on
/// top; `names` label the state coordinates (one each).
pub fn value_slice_svg(
    law: &ExplicitLaw,
    slice: &Slice,
    names: &[String],
    output: usize,
    resolution: usize,
) -> Result<String, plotting::PlotError> {
    let grid = value_grid(law, slice, output, resolution);
    let outlines: Vec<Vec<(f64, f64)>> = slice_polygons(law, slice)
        .into_iter()
        .map(|p| p.vertices)
        .collect();
    let value = format!("u{output}");
    let what = format!("{value} (grey: infeasible)");
    plotting::heat_map_svg(&axes(law, slice, names, &what), &grid, &value, &outlines)
}

/// Parses `--dims I,J` against the state dimension.
pub fn parse_dims(text: &str, n_x: usize) -> Result<(usize, usize), Error> {
    let bad = |why: String| Error::input("--dims", format!("'{text}': {why}"));
    let (a, b) = text
        .split_once(',')
        .ok_or_else(|| bad("expected two indices I,J".into()))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| bad(format!("'{}' is not a state index", s.trim())))
    };
    let (i, j) = (parse(a)?, parse(b)?);
    if i >= n_x || j >= n_x {
        return Err(bad(format!(
            "the state has {n_x} coordinates (0..{})",
            n_x.saturating_sub(1)
        )));
    }
    if i == j {
        return Err(bad("the two coordinates must differ".into()));
    }
    Ok((i, j))
}

/// Builds the slice from `--dims` and the `--at K=V` list: unnamed fixed
/// coordinates are 0; every fixed value must be finite and inside the box.
pub fn parse_slice(law: &ExplicitLaw, dims: &str, at: &[String]) -> Result<Slice, Error> {
    let dims = parse_dims(dims, law.n_x)?;
    let mut point = vec![0.0; law.n_x];
    let mut given = vec![false; law.n_x];
    for item in at {
        let bad = |why: String| Error::input("--at", format!("'{item}': {why}"));
        let (k, v) = item
            .split_once('=')
            .ok_or_else(|| bad("expected K=V".into()))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{}' is not a state index", k.trim())))?;
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{}' is not a number", v.trim())))?;
        if k >= law.n_x {
            return Err(bad(format!("the state has {} coordinates", law.n_x)));
        }
        if k == dims.0 || k == dims.1 {
            return Err(bad(format!("x{k} is a plotted coordinate (--dims)")));
        }
        if given[k] {
            return Err(bad(format!("x{k} given twice")));
        }
        if !v.is_finite() {
            return Err(bad("the value must be finite".into()));
        }
        point[k] = v;
        given[k] = true;
    }
    for k in (0..law.n_x).filter(|&k| k != dims.0 && k != dims.1) {
        if point[k] < law.x_min[k] || point[k] > law.x_max[k] {
            return Err(Error::input(
                "--at",
                format!(
                    "x{k} = {} lies outside the region box [{}, {}]",
                    point[k], law.x_min[k], law.x_max[k]
                ),
            ));
        }
    }
    Ok(Slice {
        dims,
        point,
        window: box_window(law, dims),
    })
}

/// Narrows `slice` to `--window XMIN,XMAX,YMIN,YMAX`, which must be finite,
/// non-empty and inside the region box.
pub fn parse_window(law: &ExplicitLaw, slice: &mut Slice, text: &str) -> Result<(), Error> {
    let bad = |why: String| Error::input("--window", format!("'{text}': {why}"));
    let v: Vec<f64> = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad(format!("'{}' is not a number", s.trim())))
        })
        .collect::<Result<_, _>>()?;
    let [x0, x1, y0, y1] = v[..] else {
        return Err(bad("expected four numbers XMIN,XMAX,YMIN,YMAX".into()));
    };
    let ((bx0, bx1), (by0, by1)) = box_window(law, slice.dims);
    let (i, j) = slice.dims;
    for (k, lo, hi, blo, bhi) in [(i, x0, x1, bx0, bx1), (j, y0, y1, by0, by1)] {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(bad(format!("x{k}: need finite values with min < max")));
        }
        if lo < blo || hi > bhi {
            return Err(bad(format!(
                "x{k}: [{lo}, {hi}] leaves the region box [{blo}, {bhi}]"
            )));
        }
    }
    slice.window = ((x0, x1), (y0, y1));
    Ok(())
}

/// Parses `--value uK` against the input dimension.
pub fn parse_output(text: &str, n_u: usize) -> Result<usize, Error> {
    let k = text
        .strip_prefix('u')
        .and_then(|k| k.parse::<usize>().ok())
        .ok_or_else(|| Error::input("--value", format!("'{text}': expected uK, for example u0")))?;
    if k >= n_u {
        return Err(Error::input(
            "--value",
            format!(
                "'{text}': the law has {n_u} inputs (u0..u{})",
                n_u.saturating_sub(1)
            ),
        ));
    }
    Ok(k)
}

/// Runs `mpcgen plot`.
pub fn run(args: &PlotArgs) -> Result<(), Error> {
    let law = crate::inspect::read_law(&args.law)?;
    let mut slice = parse_slice(&law, &args.dims, &args.at)?;
    if let Some(w) = &args.window {
        parse_window(&law, &mut slice, w)?;
    }
    let names = match &args.labels {
        Some(text) => parse_labels(text, law.n_x)?,
        None => default_names(law.n_x),
    };
    let plot_err =
        |e: plotting::PlotError| Error::input(args.law.display().to_string(), e.to_string());
    let svg = match &args.value {
        None => partition_slice_svg(&law, &slice, &names).map_err(plot_err)?,
        Some(v) => {
            let output = parse_output(v, law.n_u)?;
            if args.resolution == 0 || args.resolution > MAX_RESOLUTION {
                return Err(Error::input(
                    "--resolution",
                    format!(
                        "{}: must be between 1 and {MAX_RESOLUTION}",
                        args.resolution
                    ),
                ));
            }
            value_slice_svg(&law, &slice, &names, output, args.resolution).map_err(plot_err)?
        }
    };
    crate::fsio::write_atomic(&args.output, svg.as_bytes())
}
