//! Lattice leaves: a leaf of a few laws evaluated as a max-min of them
//! rather than by finding x's region among the leaf's (the scan's facet
//! tests), proved exact on the leaf's cell by small LPs.
//!
//! An optimal mpQP input is continuous and piecewise affine, and on a
//! convex domain such a function is the max-min of its pieces (Tarela and
//! Martínez 1999; Ovchinnikov 2002): for convex regions `R_p` of laws
//! `ℓ_{l(p)}` that cover it, with `S_p = {j : ℓ_j ≥ ℓ_{l(p)} on R_p}`,
//! `u = max_p min_{j ∈ S_p} ℓ_j` (per region, not per law: the regions of
//! one law, a saturated input for one, need not be connected). Per output,
//! the construction computes each `S_p` over the regions' parts in the
//! cell, keeps each distinct set once and drops those that contain
//! another (a larger set's minimum is the smaller), and then proves the
//! formula on every part instead of relying on the theorem: on a part of
//! law `l` every kept term is at most `ℓ_l` (a law of it is below `ℓ_l` on
//! the whole part, or no point of the part has all of them above), and
//! the part's own term is `ℓ_l`, so the maximum is `ℓ_l`. Each inequality
//! over a part (region ∩ cell) is decided by the region's vertices when
//! they all satisfy it, else by a reach problem (the tree's least-distance
//! test, `lp::reach`); any undecided one makes the node split instead.
//! Where the law is not continuous the proof fails, so a lattice leaf is
//! never wrong, only absent.

use super::lp::{dot, Rows};
use crate::partition::AffineLaw;

/// Laws a lattice leaf may combine: its terms are bit masks over the
/// leaf's laws (a `u8` each in the emitted tables), and the max-min of
/// eight laws costs about as much as three more tree levels in six
/// dimensions, while a node of eight laws would need several.
pub const LATTICE_MAX_LAWS: usize = 8;

/// The proof's inequalities `ℓ_a ≥ ℓ_b` hold to this, relative to the
/// largest value a leaf's law takes on the region box: laws that meet at a
/// shared facet are computed from two KKT systems and agree there to
/// round-off (~1e-13 of that scale), and a lattice leaf's output differs
/// from its region's law by at most this, far below the verification
/// tolerance ([`crate::verify::LAW_TOL_REL`]) and below `f32` resolution.
pub const LATTICE_TOL: f64 = 1e-9;

/// The proof's tolerance is also at most this, relative to the output's
/// size on the leaf (the largest `|ℓ_l(point)|` of its parts' own laws at
/// their points, at least 1): a hundredth of the verification tolerance
/// ([`crate::verify::LAW_TOL_REL`]), whatever the laws' slopes. Laws with
/// gains of ~1e4 (thin regions near the feasible set's boundary) take
/// values of ~1e5 on the region box, so that [`LATTICE_TOL`] of that alone
/// would let a lattice leaf's output be off by 1e-4 (the build's check
/// refused such a tree: BENCHMARKS.md, "Random MPC problems").
pub const LATTICE_MAX_ERR: f64 = 1e-8;

/// A leaf's lattice: `u_i = max_{t} min_{j ∈ terms[i][t]} ℓ_{laws[j]}(x)_i`.
#[derive(
    Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct Lattice {
    /// The leaf's laws (indices into the law table), sorted, at most
    /// [`LATTICE_MAX_LAWS`].
    pub laws: Vec<usize>,
    /// Per output, its terms, each a sorted list of positions in `laws`.
    pub terms: Vec<Vec<Vec<usize>>>,
}

impl Lattice {
    /// Terms of every output together (each a min over its laws).
    pub fn term_count(&self) -> usize {
        self.terms.iter().map(Vec::len).sum()
    }

    /// Law values a term reads, over every output's terms.
    pub fn term_entries(&self) -> usize {
        self.terms.iter().flatten().map(Vec::len).sum()
    }
}

/// One part of a leaf: a region's law and its part in the cell (rows,
/// a point of it, and the region's vertices, which hold the part).
pub(crate) struct Part<'a> {
    pub law: usize,
    pub rows: &'a Rows,
    pub point: &'a [f64],
    /// The whole region's vertices, `count × n` (empty: unknown).
    pub vertices: &'a [f64],
}

/// Whether `h·x ≥ beta` somewhere in the polytope `rows` (which `point`,
/// the second argument, need not lie in): `Ok(true)` when so, `Ok(false)`
/// when not, `Err(())` undecided (the tree's reach problem, counted
/// against its budget).
pub(crate) type Reach<'r> = dyn Fn(&Rows, &[f64], &[f64], f64) -> Result<bool, ()> + Sync + 'r;

/// The lattice of `parts` (regions of at most [`LATTICE_MAX_LAWS`] laws
/// of `laws`, with `outputs` outputs and `n` parameters) proved on every
/// part, or None (too many laws, or not proved). `box_scale` is the
/// region box's largest coordinate.
pub(crate) fn prove(
    parts: &[Part<'_>],
    laws: &[AffineLaw],
    n: usize,
    box_scale: f64,
    reach: &Reach<'_>,
) -> Option<Lattice> {
    let mut ids: Vec<usize> = parts.iter().map(|p| p.law).collect();
    ids.sort_unstable();
    ids.dedup();
    if ids.len() < 2 || ids.len() > LATTICE_MAX_LAWS {
        return None;
    }
    let leaf_laws: Vec<&AffineLaw> = ids.iter().map(|&l| laws.get(l)).collect::<Option<_>>()?;
    let outputs = leaf_laws[0].g.len();
    if leaf_laws
        .iter()
        .any(|l| l.g.len() != outputs || l.f.len() != outputs * n)
    {
        return None;
    }
    let local: Vec<usize> = parts
        .iter()
        .map(|p| ids.binary_search(&p.law).unwrap_or(0))
        .collect();
    let mut terms = Vec::with_capacity(outputs);
    for i in 0..outputs {
        let out = Output::new(&leaf_laws, i, n, box_scale, parts, &local);
        let k = ids.len();
        // ge[p][a * k + b]: ℓ_a ≥ ℓ_b − tol on part p (None: not asked yet).
        let mut ge: Vec<Vec<Option<bool>>> = vec![vec![None; k * k]; parts.len()];
        let mut holds = |p: usize, a: usize, b: usize| -> bool {
            if a == b {
                return true;
            }
            *ge[p][a * k + b].get_or_insert_with(|| out.at_least(&parts[p], a, b, reach))
        };
        // S_p per part p (a region: the theorem's pieces are convex, and
        // the regions of one law need not be connected).
        let mut sets: Vec<Vec<usize>> = (0..parts.len())
            .map(|p| (0..k).filter(|&j| holds(p, j, local[p])).collect())
            .collect();
        // A set that contains another's gives the smaller minimum: dropped
        // (of equal sets one stays).
        sets.sort();
        sets.dedup();
        let kept: Vec<Vec<usize>> = sets
            .iter()
            .filter(|s| {
                !sets
                    .iter()
                    .any(|o| o != *s && o.iter().all(|j| s.binary_search(j).is_ok()))
            })
            .cloned()
            .collect();
        // On each part (law l) every kept term is at most ℓ_l + tol; the
        // part's own term is at least ℓ_l − tol there (its set's
        // definition) and is kept or contains a kept one (whose minimum is
        // no smaller), so the maximum is ℓ_l to the tolerance.
        for (part, &l) in parts.iter().zip(&local) {
            for term in &kept {
                if !term.contains(&l) && !out.term_at_most(part, l, term, reach) {
                    return None;
                }
            }
        }
        terms.push(kept);
    }
    Some(Lattice { laws: ids, terms })
}

/// One output of a leaf's laws: `ℓ_j = f_j·x + g_j`, and the proof's
/// tolerance.
struct Output<'a> {
    f: Vec<&'a [f64]>,
    g: Vec<f64>,
    n: usize,
    tol: f64,
}

impl<'a> Output<'a> {
    /// Output `i` of `laws` (`n` parameters), with [`LATTICE_TOL`] times
    /// the largest value one of them takes on the region box, at most
    /// [`LATTICE_MAX_ERR`] times the output's size at the parts' points
    /// (`local[p]`: part p's law, a position in `laws`).
    fn new(
        laws: &[&'a AffineLaw],
        i: usize,
        n: usize,
        box_scale: f64,
        parts: &[Part<'_>],
        local: &[usize],
    ) -> Self {
        let f: Vec<&[f64]> = laws.iter().map(|l| &l.f[i * n..(i + 1) * n]).collect();
        let g: Vec<f64> = laws.iter().map(|l| l.g[i]).collect();
        let scale = f
            .iter()
            .zip(&g)
            .map(|(f, g)| g.abs() + f.iter().map(|v| v.abs()).sum::<f64>() * box_scale)
            .fold(f64::MIN_POSITIVE, f64::max);
        let size = parts
            .iter()
            .zip(local)
            .map(|(p, &l)| (dot(f[l], p.point) + g[l]).abs())
            .fold(1.0, f64::max);
        Output {
            f,
            g,
            n,
            tol: (LATTICE_TOL * scale).min(LATTICE_MAX_ERR * size),
        }
    }

    /// `ℓ_b − ℓ_a` as `(h, c)`: `h·x + c`.
    fn excess(&self, a: usize, b: usize) -> (Vec<f64>, f64) {
        let h = self.f[b]
            .iter()
            .zip(self.f[a])
            .map(|(b, a)| b - a)
            .collect();
        (h, self.g[b] - self.g[a])
    }

    /// Whether an excess `h·x + c` ([`Output::excess`]) is below the
    /// tolerance at every vertex of the part's region (then on the part,
    /// which they hold).
    fn at_vertices(&self, part: &Part<'_>, (h, c): (&[f64], f64)) -> bool {
        !part.vertices.is_empty()
            && part
                .vertices
                .chunks_exact(self.n)
                .all(|v| dot(h, v) + c < self.tol)
    }

    /// Whether `ℓ_a ≥ ℓ_b − tol` on the part: refuted by its point, proved
    /// by its region's vertices, else by a reach problem for a point where
    /// `ℓ_b − ℓ_a ≥ tol` (undecided: false).
    fn at_least(&self, part: &Part<'_>, a: usize, b: usize, reach: &Reach<'_>) -> bool {
        let (h, c) = self.excess(a, b);
        if dot(&h, part.point) + c >= self.tol {
            return false;
        }
        if self.at_vertices(part, (&h, c)) {
            return true;
        }
        match unit(&h, self.tol - c) {
            None => c < self.tol,
            Some((h, beta)) => matches!(reach(part.rows, part.point, &h, beta), Ok(false)),
        }
    }

    /// Whether `min_{j ∈ term} ℓ_j ≤ ℓ_l + tol` on the part: some law of
    /// the term is below at all its region's vertices, or no point of the
    /// part has every law of the term above `ℓ_l + tol` (the part cut by
    /// all but the last, and a reach problem beyond the last; undecided:
    /// false).
    fn term_at_most(&self, part: &Part<'_>, l: usize, term: &[usize], reach: &Reach<'_>) -> bool {
        // (h, c) = ℓ_j − ℓ_l per law of the term.
        let excess: Vec<(Vec<f64>, f64)> = term.iter().map(|&j| self.excess(l, j)).collect();
        if excess.iter().any(|(h, c)| self.at_vertices(part, (h, *c))) {
            return true;
        }
        // Rows ℓ_j − ℓ_l ≥ tol, as −(h·x) ≤ c − tol.
        let mut rows = part.rows.clone();
        let mut last = None;
        for (h, c) in &excess {
            let c = *c;
            match unit(h, self.tol - c) {
                // Constant: ℓ_j − ℓ_l = c everywhere.
                None if c < self.tol => return true,
                None => {}
                Some((h, beta)) => {
                    if let Some((h0, b0)) = last.replace((h, beta)) {
                        rows.push_neg(&h0, b0);
                    }
                }
            }
        }
        let Some((h, beta)) = last else {
            // Every law of the term exceeds ℓ_l by a constant ≥ tol.
            return false;
        };
        matches!(reach(&rows, part.point, &h, beta), Ok(false))
    }
}

/// `h·x ≥ beta` with `h` scaled to unit length (None: `h` is zero).
fn unit(h: &[f64], beta: f64) -> Option<(Vec<f64>, f64)> {
    let norm = dot(h, h).sqrt();
    (norm > 0.0).then(|| (h.iter().map(|v| v / norm).collect(), beta / norm))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-dimensional part `lo ≤ x ≤ hi`.
    fn interval(lo: f64, hi: f64) -> Rows {
        let mut rows = Rows::with_capacity(1, 2);
        rows.push(&[1.0], hi);
        rows.push(&[-1.0], -lo);
        rows
    }

    /// The exact reach of a one-dimensional interval (its endpoints).
    fn reach_1d(rows: &Rows, _: &[f64], h: &[f64], beta: f64) -> Result<bool, ()> {
        // The interval is the first two rows; further rows a·x ≤ b cut it.
        let (mut lo, mut hi) = (-rows.b[1], rows.b[0]);
        for (a, b) in rows.a.iter().zip(&rows.b).skip(2) {
            if *a > 0.0 {
                hi = hi.min(b / a);
            } else if *a < 0.0 {
                lo = lo.max(b / a);
            } else if *b < 0.0 {
                return Ok(false);
            }
        }
        Ok(lo <= hi && (h[0] * hi >= beta || h[0] * lo >= beta))
    }

    /// Part `r` of law `r` for each interval, without vertices.
    fn parts_of<'a>(rows: &'a [Rows], points: &'a [[f64; 1]]) -> Vec<Part<'a>> {
        rows.iter()
            .zip(points)
            .enumerate()
            .map(|(r, (rows, point))| Part {
                law: r,
                rows,
                point,
                vertices: &[],
            })
            .collect()
    }

    fn law(f: f64, g: f64) -> AffineLaw {
        AffineLaw {
            f: vec![f],
            g: vec![g],
        }
    }

    fn value(lat: &Lattice, laws: &[AffineLaw], x: f64) -> f64 {
        lat.terms[0]
            .iter()
            .map(|t| {
                t.iter()
                    .map(|&j| laws[lat.laws[j]].apply(&[x])[0])
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// A saturated ramp, u = clamp(2x, -1, 1) on [-2, 2] in three regions
    /// (hand-derived: min(max(2x, -1), 1) is a max-min of its pieces): the
    /// lattice is proved, with or without vertices, and equals the law.
    #[test]
    fn a_saturated_ramp_is_its_max_min() {
        let laws = [law(0.0, -1.0), law(2.0, 0.0), law(0.0, 1.0)];
        let rows = [
            interval(-2.0, -0.5),
            interval(-0.5, 0.5),
            interval(0.5, 2.0),
        ];
        let points = [[-1.0], [0.0], [1.0]];
        let verts = [[-2.0, -0.5], [-0.5, 0.5], [0.5, 2.0]];
        for with_vertices in [false, true] {
            let parts: Vec<Part<'_>> = (0..3)
                .map(|r| Part {
                    law: r,
                    rows: &rows[r],
                    point: &points[r],
                    vertices: if with_vertices { &verts[r] } else { &[] },
                })
                .collect();
            let lat = prove(&parts, &laws, 1, 2.0, &reach_1d).expect("continuous: proved");
            for s in 0..=400 {
                let x = -2.0 + 0.01 * f64::from(s);
                let exact = (2.0 * x).clamp(-1.0, 1.0);
                assert!((value(&lat, &laws, x) - exact).abs() < 1e-12, "x = {x}");
            }
        }
    }

    /// A step (u = -1 left of 0, +1 right) is no max-min of its pieces on
    /// an interval that holds both: refused. Each half alone is one law
    /// (no lattice either).
    #[test]
    fn a_discontinuous_law_is_refused() {
        let laws = [law(0.0, -1.0), law(0.0, 1.0)];
        let rows = [interval(-1.0, 0.0), interval(0.0, 1.0)];
        let points = [[-0.5], [0.5]];
        let parts = parts_of(&rows, &points);
        assert!(prove(&parts, &laws, 1, 1.0, &reach_1d).is_none());
        assert!(prove(&parts[..1], &laws, 1, 1.0, &reach_1d).is_none());
    }

    /// A steep ramp (gain 1e5, as next to a feasible set's boundary) is
    /// proved; the same ramp with a jump of 1e-5 at its top is not, though
    /// the jump is below [`LATTICE_TOL`] of the laws' size on the box
    /// (1e-4 there): a lattice leaf is never off by more than
    /// [`LATTICE_MAX_ERR`] of the output's size.
    #[test]
    fn a_jump_on_a_steep_ramp_is_refused() {
        let k = 1e5;
        let edge = 1.0 / k;
        let rows = [
            interval(-1.0, -edge),
            interval(-edge, edge),
            interval(edge, 1.0),
        ];
        let points = [[-0.5], [0.0], [0.5]];
        for (jump, proved) in [(0.0, true), (1e-5, false)] {
            let laws = [law(0.0, -1.0), law(k, 0.0), law(0.0, 1.0 + jump)];
            let parts = parts_of(&rows, &points);
            let lat = prove(&parts, &laws, 1, 1.0, &reach_1d);
            assert_eq!(lat.is_some(), proved, "jump {jump}");
            if let Some(lat) = lat {
                for s in 0..=2000 {
                    let x = -1.0 + 0.001 * f64::from(s);
                    let exact = (k * x).clamp(-1.0, 1.0);
                    assert!((value(&lat, &laws, x) - exact).abs() <= LATTICE_MAX_ERR);
                }
            }
        }
    }

    /// An undecided reach problem makes the proof fail rather than pass.
    #[test]
    fn an_undecided_inequality_is_no_proof() {
        let laws = [law(1.0, 0.0), law(0.0, 0.0)];
        let rows = [interval(-1.0, 0.0), interval(0.0, 1.0)];
        let points = [[-0.5], [0.5]];
        let parts = parts_of(&rows, &points);
        let undecided = |_: &Rows, _: &[f64], _: &[f64], _: f64| Err(());
        assert!(prove(&parts, &laws, 1, 1.0, &undecided).is_none());
        let lat = prove(&parts, &laws, 1, 1.0, &reach_1d).expect("min(x, 0)");
        for x in [-1.0, -0.3, 0.0, 0.4, 1.0] {
            assert_eq!(value(&lat, &laws, x), f64::min(x, 0.0));
        }
    }
}
