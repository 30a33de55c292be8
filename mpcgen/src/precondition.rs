//! Scaling of an mpQP before it is solved, and of its partition back.
//!
//! The parameter box becomes the unit box, `θ = c + D t` with `c` its
//! centre and `D = diag(half-widths)`, `t ∈ [-1, 1]ⁿ`; the decision
//! variables are scaled so that H has a unit diagonal, `z = Z y` with
//! `Z = diag(1/√H_ii)`; every constraint row is scaled to unit length in y
//! (rows without a decision variable: in t). In the scaled problem
//!
//! ```text
//! minimise ½ yᵀ(ZHZ)y + (Z F D t + Z(c + F c_θ))ᵀ y
//! subject to  (G Z) y ≤ (w + S c_θ) + (S D) t,     t ∈ [-1, 1]ⁿ,
//! ```
//!
//! every tolerance of the solver is relative to a box of diameter 2√n and
//! to unit rows, whatever units the user wrote the problem in. Row order is
//! kept, so active sets mean the same rows.
//!
//! Rows that are positive multiples of another row (same constraint
//! written twice, the commonest degeneracy of published mpQP sets) are
//! dropped: with both, every region of the constraint would appear twice,
//! once per copy, with the same law. The kept row's index stands for both.
//!
//! The partition of the scaled problem maps back exactly: a halfspace
//! `α·t ≤ β` is `(D⁻¹α)·θ ≤ β + (D⁻¹α)·c`, and a law `y = F_t t + g_t`
//! gives `u = Z_out(F_t D⁻¹ θ + g_t − F_t D⁻¹ c)`.

use nalgebra::{DMatrix, DVector};

use crate::geometry::{Bounds, BoxMap};
use crate::mpqp::Mpqp;
use crate::partition::{AffineLaw, CriticalRegion, Halfspace, Partition, RegionBounds};

/// The change of variables of one mpQP.
#[derive(Debug, Clone, PartialEq)]
pub struct Scaling {
    /// The parameter box onto the unit box: centre c_θ, half-widths (the
    /// diagonal of D), positive.
    pub map: BoxMap,
    /// The diagonal of Z for the outputs (the first `n_out` variables).
    pub z_out: Vec<f64>,
    /// The original index of each row of the scaled problem.
    pub rows: Vec<usize>,
}

/// Two scaled rows (unit length in y, offsets and θ parts scaled alike)
/// are one constraint when every entry agrees to this, relative to the
/// row's largest entry (at least 1): a row written again at another scale
/// and exported with 12 significant digits (a common precision of files
/// written by other tools) agrees with the first to ~1e-12 relative, and
/// two constraints that differ by less than 1e-10 of their size are one
/// to every tolerance below (`LAW_TOL_REL` is 1e-6). Kept apart, such a
/// pair leaves a wedge between its two regions (both copies active) too
/// thin to be found.
pub const DUPLICATE_ROW_TOL: f64 = 1e-10;

/// Rows are hashed by their entries, relative to the row's largest entry,
/// times this, rounded: a grid of 1e-6, so near-copies (1e-10 apart at
/// most) share a bucket unless an entry sits that close to a grid line
/// (then the copy is merely kept, as without merging).
const DUPLICATE_HASH_SCALE: f64 = 1e6;

/// Half-widths below this (absolute) are treated as this: a box side of
/// zero width would make D singular; a spec's box is validated to be
/// ordered, and a zero width only means that parameter is fixed.
const MIN_HALF_WIDTH: f64 = 1e-300;

/// The scaled problem and the scaling that maps its partition back.
pub fn precondition(mp: &Mpqp) -> (Mpqp, Scaling) {
    let nz = mp.n_z();
    let map = BoxMap::of(&mp.region, MIN_HALF_WIDTH);
    let (center, half) = (&map.center, &map.half);
    let z: Vec<f64> = (0..nz)
        .map(|i| {
            let d = mp.h[(i, i)];
            if d > 0.0 && d.is_finite() {
                1.0 / d.sqrt()
            } else {
                1.0
            }
        })
        .collect();
    let zd = DMatrix::from_diagonal(&DVector::from_column_slice(&z));
    let dd = DMatrix::from_diagonal(&DVector::from_column_slice(half));
    let ct = DVector::from_column_slice(center);
    let h = &zd * &mp.h * &zd;
    let h = (&h + h.transpose()) * 0.5;
    let f = &zd * &mp.f * &dd;
    let c = &zd * (&mp.c + &mp.f * &ct);
    let mut g = &mp.g * &zd;
    let mut s = &mp.s * &dd;
    let mut w = &mp.w + &mp.s * &ct;
    for i in 0..g.nrows() {
        let norm = g.row(i).norm();
        let norm = if norm > 0.0 { norm } else { s.row(i).norm() };
        if norm > 0.0 && norm.is_finite() {
            g.row_mut(i).scale_mut(1.0 / norm);
            s.row_mut(i).scale_mut(1.0 / norm);
            w[i] /= norm;
        }
    }
    // Drop rows that repeat an earlier one (after scaling, copies are
    // equal to round-off): hashed by their entries rounded to a grid far
    // coarser than that, compared within the bucket.
    let size: Vec<f64> = (0..g.nrows())
        .map(|i| {
            g.row(i)
                .iter()
                .chain(s.row(i).iter())
                .chain(std::iter::once(&w[i]))
                .fold(1.0_f64, |m, v| m.max(v.abs()))
        })
        .collect();
    let mut kept: Vec<usize> = Vec::new();
    let same = |i: usize, k: usize| {
        let tol = DUPLICATE_ROW_TOL * size[i].max(size[k]);
        (w[i] - w[k]).abs() <= tol
            && g.row(i)
                .iter()
                .zip(g.row(k).iter())
                .chain(s.row(i).iter().zip(s.row(k).iter()))
                .all(|(a, b)| (a - b).abs() <= tol)
    };
    let mut buckets: rustc_hash::FxHashMap<Vec<i64>, Vec<usize>> = Default::default();
    for i in 0..g.nrows() {
        let key: Vec<i64> = g
            .row(i)
            .iter()
            .chain(s.row(i).iter())
            .chain(std::iter::once(&w[i]))
            .map(|v| (v / size[i] * DUPLICATE_HASH_SCALE).round() as i64)
            .collect();
        let bucket = buckets.entry(key).or_default();
        if !bucket.iter().any(|&k| same(i, k)) {
            bucket.push(i);
            kept.push(i);
        }
    }
    let (g, s, w) = if kept.len() == g.nrows() {
        (g, s, w)
    } else {
        (
            g.select_rows(&kept),
            s.select_rows(&kept),
            DVector::from_iterator(kept.len(), kept.iter().map(|&i| w[i])),
        )
    };
    let scaled = Mpqp {
        h,
        f,
        c,
        g,
        w,
        s,
        n_out: mp.n_out,
        region: map.unit_box(),
    };
    let scaling = Scaling {
        map,
        z_out: z[..mp.n_out].to_vec(),
        rows: kept,
    };
    (scaled, scaling)
}

impl Scaling {
    /// θ of a scaled parameter t.
    pub fn theta(&self, t: &[f64]) -> Vec<f64> {
        self.map.theta(t)
    }

    /// The scaled parameter t of θ.
    pub fn t(&self, theta: &[f64]) -> Vec<f64> {
        self.map.t(theta)
    }

    /// A halfspace `α·t ≤ β` of the scaled problem in θ, unit normal.
    pub fn halfspace(&self, h: &Halfspace) -> Halfspace {
        let (a, b) = self.map.row_to_theta(&h.a, h.b);
        Halfspace { a, b }
    }

    /// A law of the scaled problem in θ and the original outputs.
    pub fn law(&self, law: &AffineLaw) -> AffineLaw {
        let (center, half) = (&self.map.center, &self.map.half);
        let n = half.len();
        let mut f = Vec::with_capacity(law.f.len());
        let mut g = Vec::with_capacity(law.g.len());
        for (i, zi) in self.z_out.iter().enumerate() {
            let row = &law.f[i * n..(i + 1) * n];
            let fi: Vec<f64> = row.iter().zip(half).map(|(f, d)| zi * f / d).collect();
            let shift: f64 = fi.iter().zip(center).map(|(f, c)| f * c).sum();
            g.push(zi * law.g[i] - shift);
            f.extend(fi);
        }
        AffineLaw { f, g }
    }

    /// The partition of the scaled problem in the original variables, over
    /// the original region box `region`.
    pub fn partition(&self, p: Partition, region: &Bounds) -> Partition {
        let shortest = self.map.half.iter().cloned().fold(f64::INFINITY, f64::min);
        let regions = p
            .regions
            .into_iter()
            .map(|r| CriticalRegion {
                active_set: r.active_set.iter().map(|&i| self.rows[i]).collect(),
                halfspaces: r.halfspaces.iter().map(|h| self.halfspace(h)).collect(),
                law: self.law(&r.law),
                interior_point: self.theta(&r.interior_point),
                // The ball of radius ρ in t is an ellipsoid in θ that holds
                // the ball of radius ρ·min(D).
                inscribed_radius: r.inscribed_radius * shortest,
                bounds: r.bounds.map(|b| RegionBounds {
                    lo: self.theta(&b.lo),
                    hi: self.theta(&b.hi),
                    // θ(t) is affine and diagonal: vertices map to vertices.
                    vertices: b
                        .vertices
                        .chunks_exact(self.map.half.len().max(1))
                        .flat_map(|v| self.theta(v))
                        .collect(),
                }),
            })
            .collect();
        Partition {
            n_theta: p.n_theta,
            n_out: p.n_out,
            region: region.clone(),
            regions,
            boundary: p.boundary.iter().map(|h| self.halfspace(h)).collect(),
            stats: p.stats,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scaled problem's law and halfspace, mapped back, give at every θ
    /// what the scaled ones give at t(θ).
    #[test]
    fn laws_and_halfspaces_map_back_pointwise() {
        let mp = Mpqp {
            h: DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 9.0]),
            f: DMatrix::from_row_slice(2, 2, &[1.0, 2.0, -3.0, 0.5]),
            c: DVector::from_vec(vec![0.3, -0.1]),
            g: DMatrix::from_row_slice(1, 2, &[2.0, -1.0]),
            w: DVector::from_vec(vec![1.0]),
            s: DMatrix::from_row_slice(1, 2, &[0.5, 1.0]),
            n_out: 1,
            region: Bounds {
                lo: vec![-3.0, 10.0],
                hi: vec![1.0, 10.5],
            },
        };
        let (scaled, sc) = precondition(&mp);
        assert!((scaled.h[(0, 0)] - 1.0).abs() < 1e-15 && (scaled.h[(1, 1)] - 1.0).abs() < 1e-15);
        // The unconstrained minimiser's first entry: scaled and original.
        let law_t = {
            let hinv = scaled.h.clone().try_inverse().unwrap();
            let f = -(&hinv * &scaled.f);
            let g = -(&hinv * &scaled.c);
            AffineLaw {
                f: vec![f[(0, 0)], f[(0, 1)]],
                g: vec![g[0]],
            }
        };
        let law = sc.law(&law_t);
        let hinv = mp.h.clone().try_inverse().unwrap();
        for theta in [[-3.0, 10.0], [0.2, 10.3], [1.0, 10.5]] {
            let th = DVector::from_column_slice(&theta);
            let z = -(&hinv * (&mp.f * &th + &mp.c));
            assert!((law.apply(&theta)[0] - z[0]).abs() < 1e-12);
            let t = sc.t(&theta);
            let row = Halfspace {
                a: scaled.s.row(0).iter().map(|v| -v).collect(),
                b: scaled.w[0],
            };
            // −S t ≤ w in t is −S θ ≤ w in θ (the same set).
            let back = sc.halfspace(&row);
            let norm = mp.s.row(0).norm();
            let direct = (mp.w[0] + mp.s.row(0).dot(&th.transpose())) / norm;
            assert!((back.slack(&theta) - direct).abs() < 1e-12);
            assert!(row.slack(&t) * direct >= 0.0);
        }
    }
}
