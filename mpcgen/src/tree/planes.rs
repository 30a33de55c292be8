//! The table of unique hyperplanes: every region facet and every box facet,
//! deduplicated up to orientation, so that neighbouring regions that share a
//! facet refer to one hyperplane (one table row, one tree test).

use serde::{Deserialize, Serialize};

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

/// Growing table of unique oriented hyperplanes.
#[derive(Debug, Clone)]
pub(crate) struct PlaneTable {
    pub n: usize,
    /// Row-major normals.
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    /// Scale used to compare offsets (max |box bound|, at least 1).
    scale: f64,
}

impl PlaneTable {
    pub fn new(n: usize, scale: f64) -> Self {
        PlaneTable {
            n,
            a: Vec::new(),
            b: Vec::new(),
            scale,
        }
    }

    /// Scale of the box (max |bound|, at least 1).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    pub fn len(&self) -> usize {
        self.b.len()
    }

    pub fn normal(&self, k: usize) -> &[f64] {
        &self.a[k * self.n..(k + 1) * self.n]
    }

    /// `a_k · x - b_k` (positive above the plane).
    pub fn value(&self, k: usize, x: &[f64]) -> f64 {
        self.normal(k)
            .iter()
            .zip(x)
            .map(|(a, v)| a * v)
            .sum::<f64>()
            - self.b[k]
    }

    /// Index of `a·x <= b` in the table (inserting it if new), and whether the
    /// stored row has the opposite orientation.
    pub fn intern(&mut self, a: &[f64], b: f64) -> FacetRef {
        let tol = HYPERPLANE_DEDUP_TOL;
        for k in 0..self.len() {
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
        // Stored as given, with -0.0 normalised so emitted literals are stable.
        self.a
            .extend(a.iter().map(|v| if *v == 0.0 { 0.0 } else { *v }));
        self.b.push(if b == 0.0 { 0.0 } else { b });
        FacetRef {
            plane: self.len() - 1,
            flip: false,
        }
    }
}
