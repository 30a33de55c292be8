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
use crate::geometry::Bounds;
use crate::ir::RegionEntry;
use crate::partition::{AffineLaw, Halfspace, RegionBounds};

/// A box gets the unit-box frame when its largest coordinate exceeds this
/// many times its narrowest half-width: below it, the tolerances are
/// within 1e-7 of every side (1e-9 times at most 100), and building in θ
/// keeps the planes exactly as the solver wrote them (no rounding through
/// the map); the shipped specs' boxes are within 2.5.
pub const UNIT_BOX_RATIO: f64 = 100.0;

/// The map `t = (θ − c) / h` of a badly proportioned box.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The box centre c.
    pub center: Vec<f64>,
    /// The box half-widths h (positive).
    pub half: Vec<f64>,
}

impl Frame {
    /// The unit-box frame of `region` when it needs one ([`UNIT_BOX_RATIO`]).
    pub fn of(region: &Bounds) -> Option<Frame> {
        let half: Vec<f64> = region
            .lo
            .iter()
            .zip(&region.hi)
            .map(|(l, h)| 0.5 * (h - l))
            .collect();
        let narrowest = half.iter().cloned().fold(f64::INFINITY, f64::min);
        let largest = region
            .lo
            .iter()
            .chain(&region.hi)
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        (narrowest > 0.0 && largest > UNIT_BOX_RATIO * narrowest).then(|| Frame {
            center: region
                .lo
                .iter()
                .zip(&region.hi)
                .map(|(l, h)| 0.5 * (l + h))
                .collect(),
            half,
        })
    }

    /// The unit box `[-1, 1]ⁿ`.
    pub fn unit_box(&self) -> Bounds {
        Bounds {
            lo: vec![-1.0; self.half.len()],
            hi: vec![1.0; self.half.len()],
        }
    }

    /// `t` of a point θ.
    pub fn t(&self, theta: &[f64]) -> Vec<f64> {
        theta
            .iter()
            .zip(self.center.iter().zip(&self.half))
            .map(|(x, (c, h))| (x - c) / h)
            .collect()
    }

    /// `a·θ ≤ b` as a unit-normal row in t: `(a∘h)·t ≤ b − a·c`, scaled
    /// (None for a zero row).
    pub fn row_to_t(&self, a: &[f64], b: f64) -> Option<(Vec<f64>, f64)> {
        let at: Vec<f64> = a.iter().zip(&self.half).map(|(a, h)| a * h).collect();
        let bt = b - a.iter().zip(&self.center).map(|(a, c)| a * c).sum::<f64>();
        unit(at, bt)
    }

    /// `α·t ≤ β` as a unit-normal row in θ: `(α/h)·θ ≤ β + (α/h)·c`,
    /// scaled (None for a zero row).
    pub fn row_to_theta(&self, alpha: &[f64], beta: f64) -> Option<(Vec<f64>, f64)> {
        let a: Vec<f64> = alpha.iter().zip(&self.half).map(|(a, h)| a / h).collect();
        let b = beta + a.iter().zip(&self.center).map(|(a, c)| a * c).sum::<f64>();
        unit(a, b)
    }
}

impl Frame {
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
                    let (at, bt) = self.row_to_t(row, *off).unwrap_or((row.to_vec(), *off));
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
                let (a, b) = self.row_to_t(&h.a, h.b).unwrap_or((h.a.clone(), h.b));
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
            let (ar, br) = self
                .row_to_theta(alpha, *beta)
                .unwrap_or((alpha.to_vec(), *beta));
            a.extend(ar);
            // Stored as emitted: no -0.0 (stable literals).
            b.push(if br == 0.0 { 0.0 } else { br });
        }
        for v in a.iter_mut() {
            if *v == 0.0 {
                *v = 0.0;
            }
        }
        tree.plane_a = a;
        tree.plane_b = b;
        tree
    }
}

fn unit(a: Vec<f64>, b: f64) -> Option<(Vec<f64>, f64)> {
    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    (norm > 0.0 && norm.is_finite()).then(|| (a.iter().map(|v| v / norm).collect(), b / norm))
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
        let (at, bt) = f.row_to_t(&a, b).expect("row");
        let (back, bb) = f.row_to_theta(&at, bt).expect("row");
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
