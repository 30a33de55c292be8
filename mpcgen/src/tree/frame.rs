//! The coordinates a search tree is built in.
//!
//! The trees' tolerances ([`super::CLASSIFY_TOL`], [`super::SIDE_TOL`],
//! the plane table's) are distances relative to the region box's largest
//! coordinate. That is fine for a box of comparable sides; for one whose
//! sides differ by orders of magnitude (a state in millimetres beside one
//! in kilometres) it is coarse against the narrow sides: a box of sides
//! 1.8e4 and 6.4e-4 gets a tolerance of 1.8e-5, 3 % of the narrow one, and
//! the tree misplaces regions there. Such a box gets its tree built in
//! unit-box coordinates `t = (θ − c) / h` (centre c, half-widths h), where
//! every tolerance means the same on every axis, and the tree's planes
//! are mapped back to θ.

use super::SearchTree;
use crate::geometry::{Bounds, BoxMap};
use crate::ir::RegionEntry;
use crate::partition::{AffineLaw, Halfspace, RegionBounds};

/// A box gets the unit-box frame when its largest coordinate exceeds this
/// many times its narrowest half-width: below it, the tolerances are
/// within 1e-7 of every side (1e-9 times at most 100), and building in θ
/// keeps the planes exactly as the solver wrote them (no rounding through
/// the map); the shipped specs' boxes are within 2.5.
pub const UNIT_BOX_RATIO: f64 = 100.0;

/// The unit-box map of a badly proportioned box (it derefs to its
/// [`BoxMap`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// `t = (θ − c) / h`.
    pub map: BoxMap,
}

impl std::ops::Deref for Frame {
    type Target = BoxMap;
    fn deref(&self) -> &BoxMap {
        &self.map
    }
}

impl Frame {
    /// The unit-box frame of `region` when it needs one ([`UNIT_BOX_RATIO`]).
    pub fn of(region: &Bounds) -> Option<Frame> {
        let map = BoxMap::of(region, 0.0);
        let narrowest = map.half.iter().cloned().fold(f64::INFINITY, f64::min);
        let largest = region
            .lo
            .iter()
            .chain(&region.hi)
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        (narrowest > 0.0 && largest > UNIT_BOX_RATIO * narrowest).then_some(Frame { map })
    }

    /// A region table in t: facets as unit rows, the interior point, a
    /// radius of a ball in t about it (the θ ball's over the widest half
    /// width, inside the image ellipsoid) and the bounding box.
    pub fn regions_to_t(&self, regions: &[RegionEntry]) -> Vec<RegionEntry> {
        let n = self.half.len();
        let widest = self.half.iter().cloned().fold(0.0, f64::max);
        regions
            .iter()
            .map(|r| {
                let (mut a, mut b) = (Vec::with_capacity(r.a.len()), Vec::with_capacity(r.b.len()));
                for (row, off) in r.a.chunks_exact(n.max(1)).zip(&r.b) {
                    let (at, bt) = self.row_to_t(row, *off);
                    a.extend(at);
                    b.push(bt);
                }
                RegionEntry {
                    a,
                    b,
                    law: r.law,
                    interior: if r.interior.len() == n {
                        self.t(&r.interior)
                    } else {
                        Vec::new()
                    },
                    radius: r.radius / widest,
                    bounds: r.bounds.as_ref().map(|bd| RegionBounds {
                        lo: self.t(&bd.lo),
                        hi: self.t(&bd.hi),
                        vertices: bd
                            .vertices
                            .chunks_exact(n.max(1))
                            .flat_map(|v| self.t(v))
                            .collect(),
                    }),
                }
            })
            .collect()
    }

    /// Laws `u = Fθ + g` as laws of t: `F∘h` and `g + F c`.
    pub fn laws_to_t(&self, laws: &[AffineLaw]) -> Vec<AffineLaw> {
        let n = self.half.len();
        laws.iter()
            .map(|l| AffineLaw {
                f: l.f
                    .iter()
                    .enumerate()
                    .map(|(k, v)| v * self.half[k % n])
                    .collect(),
                g: l.g
                    .iter()
                    .enumerate()
                    .map(|(i, g)| g + (0..n).map(|j| l.f[i * n + j] * self.center[j]).sum::<f64>())
                    .collect(),
            })
            .collect()
    }

    /// Halfspaces `a·θ ≤ b` as unit rows in t.
    pub fn halfspaces_to_t(&self, hs: &[Halfspace]) -> Vec<Halfspace> {
        hs.iter()
            .map(|h| {
                let (a, b) = self.row_to_t(&h.a, h.b);
                Halfspace { a, b }
            })
            .collect()
    }

    /// A tree built in t, its planes mapped to unit rows in θ (everything
    /// else in it is indices).
    pub fn tree_to_theta(&self, mut tree: SearchTree) -> SearchTree {
        let n = self.half.len();
        let mut a = Vec::with_capacity(tree.plane_a.len());
        let mut b = Vec::with_capacity(tree.plane_b.len());
        for (alpha, beta) in tree.plane_a.chunks_exact(n.max(1)).zip(&tree.plane_b) {
            let (ar, br) = self.row_to_theta(alpha, *beta);
            a.extend(ar);
            b.push(br);
        }
        // No -0.0, as the plane table stores its planes.
        for v in a.iter_mut().chain(b.iter_mut()) {
            if *v == 0.0 {
                *v = 0.0;
            }
        }
        tree.plane_a = a;
        tree.plane_b = b;
        tree
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box of sides 2e4 and 1e-3 gets the frame, one of sides 10 and 4
    /// does not; a row maps to t and back to itself, and a point on it
    /// maps onto the mapped row.
    #[test]
    fn rows_map_to_the_unit_box_and_back() {
        let square = Bounds {
            lo: vec![-5.0, -2.0],
            hi: vec![5.0, 2.0],
        };
        assert!(Frame::of(&square).is_none());
        let f = Frame::of(&Bounds {
            lo: vec![-1e4, 0.0],
            hi: vec![1e4, 2e-3],
        })
        .expect("badly proportioned");
        assert_eq!(f.unit_box().hi, vec![1.0, 1.0]);
        let (a, b) = (vec![0.6, 0.8], 3.0);
        let (at, bt) = f.row_to_t(&a, b);
        let (back, bb) = f.row_to_theta(&at, bt);
        assert!(
            back.iter().zip(&a).all(|(x, y)| (x - y).abs() < 1e-15),
            "{back:?}"
        );
        assert!((bb - b).abs() < 1e-12, "{bb}");
        let on = [3.0 / 0.6 - 0.8 * 1e-3 / 0.6, 1e-3];
        let t = f.t(&on);
        let slack = bt - at.iter().zip(&t).map(|(p, q)| p * q).sum::<f64>();
        assert!(slack.abs() < 1e-12, "{slack}");
    }
}
