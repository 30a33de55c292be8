//! The regions' bounding boxes, stored flat, and per axis a 1-D grid that
//! lists, per cell, the regions whose bounding box meets that slab, so that
//! "does any region contain θ?" tests the boxes of the shortest of θ's n
//! lists instead of every region's facets (the coverage checks ask it once
//! per uncovered facet). A full n-D grid would not do: in six dimensions
//! most regions' boxes meet most cells, but they are narrow along some axis.

use crate::geometry::Bounds;

/// Cells per axis: slabs fine enough that a region's box is narrow on some
/// axis relative to them, few enough that registering costs little.
const AXIS_CELLS: usize = 64;

/// Regions by slab of each axis.
#[derive(Debug, Clone)]
pub struct HullIndex {
    lo: Vec<f64>,
    width: Vec<f64>,
    /// `cells[j][c]`: regions whose box meets slab c of axis j.
    cells: Vec<Vec<Vec<usize>>>,
    /// Bounding boxes, `2n` per region: lower corner then upper corner.
    hulls: Vec<f64>,
}

impl HullIndex {
    /// An empty index over the region box.
    pub fn new(region: &Bounds) -> Self {
        let width = region
            .lo
            .iter()
            .zip(&region.hi)
            .map(|(l, h)| (h - l) / AXIS_CELLS as f64)
            .collect();
        HullIndex {
            lo: region.lo.clone(),
            width,
            cells: vec![vec![Vec::new(); AXIS_CELLS]; region.lo.len()],
            hulls: Vec::new(),
        }
    }

    /// The slab of coordinate `v` on axis `j`, clamped to the grid.
    fn axis_cell(&self, j: usize, v: f64) -> usize {
        let t = ((v - self.lo[j]) / self.width[j]).floor();
        if t.is_nan() || t < 0.0 {
            0
        } else {
            (t as usize).min(AXIS_CELLS - 1)
        }
    }

    /// Registers the next region (ids count from 0 in insertion order) with
    /// bounding box `hull` (already widened by any tolerance the queries
    /// use).
    pub fn insert(&mut self, hull: &Bounds) {
        let n = self.lo.len();
        let id = self.hulls.len() / (2 * n).max(1);
        self.hulls.extend_from_slice(&hull.lo);
        self.hulls.extend_from_slice(&hull.hi);
        for j in 0..n {
            let (a, b) = (self.axis_cell(j, hull.lo[j]), self.axis_cell(j, hull.hi[j]));
            for c in a..=b {
                self.cells[j][c].push(id);
            }
        }
    }

    /// The regions whose bounding box contains θ, in increasing id order:
    /// the shortest of θ's slab lists, filtered by the boxes.
    pub fn candidates<'a>(&'a self, theta: &'a [f64]) -> impl Iterator<Item = usize> + 'a {
        let n = self.lo.len();
        let list = (0..n)
            .map(|j| &self.cells[j][self.axis_cell(j, theta[j])])
            .min_by_key(|l| l.len())
            .map(|l| l.as_slice())
            .unwrap_or(&[]);
        list.iter().copied().filter(move |&id| {
            let h = &self.hulls[2 * n * id..2 * n * (id + 1)];
            (0..n).all(|j| theta[j] >= h[j] && theta[j] <= h[n + j])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point's candidates are exactly the boxes that contain it (checked
    /// against a scan, narrow and wide boxes).
    #[test]
    fn candidates_include_every_containing_box() {
        let bx = Bounds {
            lo: vec![-2.0, 0.0, -1.0],
            hi: vec![2.0, 1.0, 1.0],
        };
        let mut index = HullIndex::new(&bx);
        let mut boxes = Vec::new();
        let mut s = 7u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for id in 0..200 {
            let (lo, hi): (Vec<f64>, Vec<f64>) = (0..3)
                .map(|j| {
                    let span = bx.hi[j] - bx.lo[j];
                    let a = bx.lo[j] + span * next();
                    let w = span * if id % 10 == 0 { 0.9 } else { 0.1 } * next();
                    (a, (a + w).min(bx.hi[j]))
                })
                .unzip();
            let hull = Bounds { lo, hi };
            index.insert(&hull);
            boxes.push(hull);
        }
        for _ in 0..2000 {
            let p: Vec<f64> = (0..3)
                .map(|j| bx.lo[j] + (bx.hi[j] - bx.lo[j]) * next())
                .collect();
            let cands: Vec<usize> = index.candidates(&p).collect();
            let want: Vec<usize> = (0..boxes.len())
                .filter(|&id| boxes[id].contains(&p))
                .collect();
            assert_eq!(cands, want, "at {p:?}");
        }
    }
}
