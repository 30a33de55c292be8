//! The regions' bounding boxes, stored flat, and a uniform grid over the
//! region box that lists, per cell, the regions whose bounding box meets
//! the cell, so that "does any region contain θ?" tests a few bounding
//! boxes instead of every region's facets (the coverage checks ask it once
//! per uncovered facet). In high dimension most boxes meet many cells; they
//! go to one list whose boxes are tested for every query, which is still
//! far cheaper than testing facets.

use crate::geometry::Bounds;

/// Total grid cells at most: `k` cells per axis with `kⁿ ≤ MAX_CELLS`
/// (64² in 2-D, 16³ in 3-D, 4⁶ in 6-D): small enough to allocate for any
/// problem here, fine enough that a cell meets few regions.
const MAX_CELLS: usize = 4096;

/// A region whose bounding box meets more cells than this is kept in one
/// list tested for every query instead (registering it everywhere would
/// cost more than testing it).
const MAX_CELLS_PER_REGION: usize = 64;

/// Regions by grid cell.
#[derive(Debug, Clone)]
pub struct HullIndex {
    lo: Vec<f64>,
    width: Vec<f64>,
    per_axis: usize,
    cells: Vec<Vec<usize>>,
    wide: Vec<usize>,
    /// Bounding boxes, `2n` per region: lower corner then upper corner.
    hulls: Vec<f64>,
}

impl HullIndex {
    /// An empty index over the box.
    pub fn new(bx: &Bounds) -> Self {
        let n = bx.lo.len().max(1);
        let mut per_axis = 1usize;
        while (per_axis + 1)
            .checked_pow(n as u32)
            .is_some_and(|c| c <= MAX_CELLS)
        {
            per_axis += 1;
        }
        let width = bx
            .lo
            .iter()
            .zip(&bx.hi)
            .map(|(l, h)| (h - l) / per_axis as f64)
            .collect();
        HullIndex {
            lo: bx.lo.clone(),
            width,
            per_axis,
            cells: vec![Vec::new(); per_axis.pow(bx.lo.len() as u32)],
            wide: Vec::new(),
            hulls: Vec::new(),
        }
    }

    /// The cell range `[first, last]` of coordinate `v` on axis `j`, clamped.
    fn axis_cell(&self, j: usize, v: f64) -> usize {
        let t = ((v - self.lo[j]) / self.width[j]).floor();
        if t.is_nan() || t < 0.0 {
            0
        } else {
            (t as usize).min(self.per_axis - 1)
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
        let ranges: Vec<(usize, usize)> = (0..self.lo.len())
            .map(|j| (self.axis_cell(j, hull.lo[j]), self.axis_cell(j, hull.hi[j])))
            .collect();
        let count = ranges.iter().map(|(a, b)| b - a + 1).product::<usize>();
        if count > MAX_CELLS_PER_REGION {
            self.wide.push(id);
            return;
        }
        let mut at: Vec<usize> = ranges.iter().map(|(a, _)| *a).collect();
        loop {
            let cell = at.iter().fold(0, |acc, i| acc * self.per_axis + i);
            self.cells[cell].push(id);
            // Next cell of the range (odometer).
            let mut j = at.len();
            loop {
                if j == 0 {
                    return;
                }
                j -= 1;
                if at[j] < ranges[j].1 {
                    at[j] += 1;
                    break;
                }
                at[j] = ranges[j].0;
            }
        }
    }

    /// The regions whose bounding box contains θ: among those registered
    /// in θ's cell, then the wide ones.
    pub fn candidates<'a>(&'a self, theta: &'a [f64]) -> impl Iterator<Item = usize> + 'a {
        let n = self.lo.len();
        let cell = (0..n).fold(0, |acc, j| {
            acc * self.per_axis + self.axis_cell(j, theta[j])
        });
        self.cells[cell]
            .iter()
            .chain(&self.wide)
            .copied()
            .filter(move |&id| {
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
        assert!(!index.wide.is_empty());
        for _ in 0..2000 {
            let p: Vec<f64> = (0..3)
                .map(|j| bx.lo[j] + (bx.hi[j] - bx.lo[j]) * next())
                .collect();
            let cands: Vec<usize> = index.candidates(&p).collect();
            let want: Vec<usize> = (0..boxes.len())
                .filter(|&id| boxes[id].contains(&p))
                .collect();
            let mut got = cands.clone();
            got.sort_unstable();
            assert_eq!(got, want, "at {p:?}");
        }
    }
}
