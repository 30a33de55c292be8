//! The table of unique hyperplanes: every region facet and every box facet,
//! deduplicated up to orientation, so that neighbouring regions that share a
//! facet refer to one hyperplane (one table row, one tree test).

use serde::{Deserialize, Serialize};

use crate::geometry::{Bounds, Hyperplanes};

/// The scale of `region` that the plane table (and the vertex tree's side
/// tolerance) measures offsets in: the box's largest coordinate magnitude,
/// at least 1.
pub fn box_scale(region: &Bounds) -> f64 {
    region
        .lo
        .iter()
        .chain(&region.hi)
        .fold(1.0_f64, |m, v| m.max(v.abs()))
}

/// Two unit-norm hyperplanes `a·x = b` are the same when every component of
/// `a` and `b` agrees within this (absolute, after scaling `b` by the box
/// scale): the solver computes a shared facet once from each side's KKT
/// system, so the two copies differ by round-off (~1e-12); distinct facets
/// of a well-scaled partition differ by far more.
pub const HYPERPLANE_DEDUP_TOL: f64 = 1e-8;

/// A region facet as a reference into the hyperplane table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct FacetRef {
    /// Row of [`super::SearchTree::plane_a`] / `plane_b`.
    pub plane: usize,
    /// When true the region lies on `a·x >= b` (the table row is the
    /// neighbour's orientation); otherwise on `a·x <= b`.
    pub flip: bool,
}

/// The side of the cells that hash near-equal hyperplanes together: far
/// above [`HYPERPLANE_DEDUP_TOL`], so two copies of one plane fall in
/// different cells only when a coordinate sits within the tolerance of a
/// cell boundary; a second grid shifted by half a cell catches those.
const HASH_CELL: f64 = 1e-6;

/// Growing table of unique oriented hyperplanes.
#[derive(Debug, Clone)]
pub(crate) struct PlaneTable {
    pub n: usize,
    /// Row-major normals.
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    /// Scale used to compare offsets (max |box bound|, at least 1).
    scale: f64,
    /// Planes by their cell in each of the two hash grids (normal and
    /// offset/scale, quantised), oriented with their first non-zero
    /// coordinate positive so a plane and its negation share a cell.
    cells: [rustc_hash::FxHashMap<Vec<i64>, Vec<usize>>; 2],
    /// Two planes are one when they agree to this ([`HYPERPLANE_DEDUP_TOL`]
    /// unless made otherwise).
    tol: f64,
    /// The hash cell: 100 times the tolerance.
    cell: f64,
}

/// The hash cell of a plane in grid `g` (0 plain, 1 shifted by half).
fn cell_key(a: &[f64], b: f64, scale: f64, tol: f64, cell: f64, g: usize) -> Vec<i64> {
    let sign = a.iter().find(|v| v.abs() > tol).map_or(1.0, |v| v.signum());
    let shift = 0.5 * g as f64;
    a.iter()
        .copied()
        .chain(std::iter::once(b / scale))
        .map(|v| (sign * v / cell + shift).floor() as i64)
        .collect()
}

impl PlaneTable {
    pub fn new(n: usize, scale: f64) -> Self {
        PlaneTable {
            n,
            a: Vec::new(),
            b: Vec::new(),
            scale,
            cells: Default::default(),
            tol: HYPERPLANE_DEDUP_TOL,
            cell: HASH_CELL,
        }
    }

    /// A table whose planes are one when they agree to `tol`.
    pub fn with_tolerance(n: usize, scale: f64, tol: f64) -> Self {
        PlaneTable {
            tol,
            cell: 100.0 * tol,
            ..Self::new(n, scale)
        }
    }

    pub fn len(&self) -> usize {
        self.b.len()
    }

    /// Index of `a·x <= b` in the table (inserting it if new), and whether the
    /// stored row has the opposite orientation.
    pub fn intern(&mut self, a: &[f64], b: f64) -> FacetRef {
        let tol = self.tol;
        let keys = [0, 1].map(|g| cell_key(a, b, self.scale, tol, self.cell, g));
        for (g, key) in keys.iter().enumerate() {
            let Some(list) = self.cells[g].get(key) else {
                continue;
            };
            for &k in list {
                let ak = self.normal(k);
                let same = ak.iter().zip(a).all(|(p, q)| (p - q).abs() <= tol)
                    && (self.b[k] - b).abs() <= tol * self.scale;
                if same {
                    return FacetRef {
                        plane: k,
                        flip: false,
                    };
                }
                let opposite = ak.iter().zip(a).all(|(p, q)| (p + q).abs() <= tol)
                    && (self.b[k] + b).abs() <= tol * self.scale;
                if opposite {
                    return FacetRef {
                        plane: k,
                        flip: true,
                    };
                }
            }
        }
        // Stored as given, with -0.0 normalised so emitted literals are stable.
        self.a
            .extend(a.iter().map(|v| if *v == 0.0 { 0.0 } else { *v }));
        self.b.push(if b == 0.0 { 0.0 } else { b });
        let k = self.len() - 1;
        for (g, key) in keys.into_iter().enumerate() {
            self.cells[g].entry(key).or_default().push(k);
        }
        FacetRef {
            plane: k,
            flip: false,
        }
    }
}

impl Hyperplanes for PlaneTable {
    fn dim(&self) -> usize {
        self.n
    }
    fn normal(&self, k: usize) -> &[f64] {
        &self.a[k * self.n..(k + 1) * self.n]
    }
    fn offset(&self, k: usize) -> f64 {
        self.b[k]
    }
    fn scale(&self) -> f64 {
        self.scale
    }
    /// The table row of `a·x = b` in either orientation (inserted if new).
    fn add(&mut self, a: &[f64], b: f64) -> usize {
        self.intern(a, b).plane
    }
}
