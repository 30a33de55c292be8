//! Convex polytopes held by their vertices, each tagged with the hyperplanes
//! active at it, and clipped by a hyperplane exactly (no LP): the double
//! description method (Motzkin et al. 1953; Fukuda and Prodon 1996) from
//! the 2ⁿ corners of a box.
//!
//! Clipping `P ∩ {a·x <= b}` keeps the vertices below the plane and adds,
//! for every edge that crosses it, the crossing point. Two vertices span an
//! edge when the hyperplanes active at both have rank `n - 1` (they then
//! pin a face of dimension ≤ 1 that contains both, i.e. the edge between
//! them), which stays exact under degeneracy (more than n planes through a
//! vertex), the normal case in mpQP. The vertex sets classify a polytope
//! against any hyperplane exactly: it lies below iff every vertex does, and
//! the largest `a·x` over it is attained at a vertex (an LP optimum without
//! an LP). [`Polytope::split`] makes both halves in one pass (the crossing
//! points are shared).
//!
//! Planes are ids into a [`Hyperplanes`] table that the caller keeps: the
//! search tree's deduplicated table, or a plain [`Halfspaces`] list.
//! Storage is flat (coordinates row-major, active sets in one list) so that
//! a clip allocates a handful of vectors, not two per vertex.

use super::Bounds;

/// A vertex lies on a hyperplane when `|a·v - b| <= SIDE_TOL · scale`; a
/// polytope straddles a hyperplane only when vertices lie beyond it on both
/// sides. Normals are unit vectors and vertices come from a few
/// interpolations of exact corners, with round-off ~1e-14; 1e-9 is far
/// above that and far below any region width that the solver's
/// full-dimensionality test (Chebyshev radius) accepts in the unit box.
pub const SIDE_TOL: f64 = 1e-9;

/// Callers that have a cheaper fallback (an LP) give a vertex set up above
/// this many vertices: a clip is quadratic in the vertex count, and an LP is
/// cheaper than clipping a polytope of many thousand vertices. It also caps
/// the box dimension at 12 (2¹² corners).
pub const VERTEX_MAX: usize = 4096;

/// The bounding-ball side test ([`Polytope::side`]) decides only when the
/// ball clears the tolerance band by this much (relative to the box scale):
/// the centre and radius carry round-off of ~1e-15, so anything it decides
/// is what the vertex test would decide.
const BALL_MARGIN: f64 = 1e-12;

/// Normals are linearly dependent when elimination leaves a pivot below
/// this (they are unit vectors, so this is an angle of ~1e-9 rad).
const RANK_TOL: f64 = 1e-9;

/// A table of oriented hyperplanes `a_k·x = b_k` (unit normals) that
/// polytopes refer to by id.
pub trait Hyperplanes {
    /// Dimension of `x`.
    fn dim(&self) -> usize;
    /// Normal `a_k`.
    fn normal(&self, k: usize) -> &[f64];
    /// Offset `b_k`.
    fn offset(&self, k: usize) -> f64;
    /// Scale of the box (max |bound|, at least 1) that tolerances are
    /// relative to.
    fn scale(&self) -> f64;
    /// Id of the plane `a·x = b`, added when new.
    fn add(&mut self, a: &[f64], b: f64) -> usize;
    /// `a_k · x - b_k` (positive above the plane).
    fn value(&self, k: usize, x: &[f64]) -> f64 {
        self.normal(k)
            .iter()
            .zip(x)
            .map(|(a, v)| a * v)
            .sum::<f64>()
            - self.offset(k)
    }
}

/// A plain list of hyperplanes, ids in the order added (no deduplication).
#[derive(Debug, Clone)]
pub struct Halfspaces {
    n: usize,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl Halfspaces {
    /// An empty list in dimension `n`.
    pub fn new(n: usize) -> Self {
        Halfspaces {
            n,
            a: Vec::new(),
            b: Vec::new(),
        }
    }
}

impl Hyperplanes for Halfspaces {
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
        1.0
    }
    fn add(&mut self, a: &[f64], b: f64) -> usize {
        self.a.extend_from_slice(a);
        self.b.push(b);
        self.b.len() - 1
    }
}

/// Why [`vertices_of`] has no vertex set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VertexFailure {
    /// The box has more than [`VERTEX_MAX`] corners, or a cut made more
    /// vertices than that.
    TooMany,
    /// The polytope is empty or thinner than [`SIDE_TOL`] across a cut.
    Thin,
}

/// Whether a box of dimension `n` has at least one and at most
/// [`VERTEX_MAX`] corners.
pub fn box_corners_fit(n: usize) -> bool {
    n > 0 && n < usize::BITS as usize && (1usize << n) <= VERTEX_MAX
}

/// The vertices of `{x : a_k·x ≤ b_k} ∩ box` (unit normals), from the box
/// corners cut by one halfspace at a time.
pub fn vertices_of<'a>(
    bx: &Bounds,
    halfspaces: impl IntoIterator<Item = (&'a [f64], f64)>,
) -> Result<Polytope, VertexFailure> {
    let n = bx.lo.len();
    if !box_corners_fit(n) {
        return Err(VertexFailure::TooMany);
    }
    let mut planes = Halfspaces::new(n);
    let mut poly = Polytope::from_box(&mut planes, &bx.lo, &bx.hi);
    for (a, b) in halfspaces {
        let k = planes.add(a, b);
        poly = poly
            .clip(&planes, k, false, SIDE_TOL)
            .ok_or(VertexFailure::Thin)?;
        if poly.len() > VERTEX_MAX {
            return Err(VertexFailure::TooMany);
        }
    }
    Ok(poly)
}

/// Where a polytope lies with respect to a hyperplane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Every vertex on or below the plane (within the tolerance).
    Below,
    /// Every vertex on or above it.
    Above,
    /// Vertices beyond the tolerance on both sides.
    Straddle,
}

/// A convex polytope given by its vertices.
#[derive(Debug, Clone)]
pub struct Polytope {
    n: usize,
    /// Vertex coordinates, `vertices × n`, row-major.
    x: Vec<f64>,
    /// Active plane ids of all vertices; vertex `i`'s sorted set is
    /// `active[span[i].0..span[i].1]` (a merged vertex's old set stays
    /// behind unused).
    active: Vec<u32>,
    span: Vec<(u32, u32)>,
    /// Mean of the vertices and the largest distance from it to a vertex:
    /// a ball that holds the polytope.
    center: Vec<f64>,
    radius: f64,
    /// The sorted ids of the planes active at some vertex.
    plane_ids: Vec<u32>,
}

impl Polytope {
    /// Bytes the polytope takes (its heap buffers and itself).
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + 8 * (self.x.capacity() + self.center.capacity() + self.span.capacity())
            + 4 * (self.active.capacity() + self.plane_ids.capacity())
    }

    fn empty(n: usize) -> Self {
        Polytope {
            n,
            x: Vec::new(),
            active: Vec::new(),
            span: Vec::new(),
            center: Vec::new(),
            radius: 0.0,
            plane_ids: Vec::new(),
        }
    }

    /// Computes the bounding ball and the plane list once the vertices are
    /// final.
    fn finish(self) -> Self {
        let mut ids: Vec<u32> = (0..self.len())
            .flat_map(|i| self.active(i).iter().copied())
            .collect();
        ids.sort_unstable();
        ids.dedup();
        self.finish_with(ids)
    }

    /// [`Self::finish`] with the plane list already known.
    fn finish_with(mut self, ids: Vec<u32>) -> Self {
        let n = self.n;
        self.plane_ids = ids;
        let count = self.len().max(1) as f64;
        let mut c = vec![0.0; n];
        for v in self.x.chunks_exact(n) {
            for (c, x) in c.iter_mut().zip(v) {
                *c += x;
            }
        }
        c.iter_mut().for_each(|c| *c /= count);
        self.radius = self
            .x
            .chunks_exact(n)
            .map(|v| {
                v.iter()
                    .zip(&c)
                    .map(|(x, c)| (x - c) * (x - c))
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
            .sqrt();
        self.center = c;
        self
    }

    /// The box `lo <= x <= hi`, its facets `x_j <= hi_j` and `x_j >= lo_j`
    /// interned into `planes` (in that order per axis).
    pub fn from_box(planes: &mut impl Hyperplanes, lo: &[f64], hi: &[f64]) -> Self {
        let n = lo.len();
        let (mut lower, mut upper) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            upper.push(planes.add(&e, hi[j]));
            e[j] = -1.0;
            lower.push(planes.add(&e, -lo[j]));
        }
        let mut p = Polytope::empty(n);
        let mut active = Vec::with_capacity(n);
        for mask in 0..(1usize << n) {
            active.clear();
            for j in 0..n {
                if mask & (1 << j) != 0 {
                    p.x.push(hi[j]);
                    active.push(upper[j] as u32);
                } else {
                    p.x.push(lo[j]);
                    active.push(lower[j] as u32);
                }
            }
            active.sort_unstable();
            let start = p.active.len() as u32;
            p.active.extend_from_slice(&active);
            p.span.push((start, p.active.len() as u32));
        }
        p.finish()
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.span.len()
    }

    /// Whether `other` has the same vertices as `self`, each within `tol`
    /// (max-norm): then they are the same polytope.
    pub fn same_vertices(&self, other: &Polytope, tol: f64) -> bool {
        let close = |p: &[f64], q: &[f64]| p.iter().zip(q).all(|(a, b)| (a - b).abs() <= tol);
        self.len() == other.len()
            && self
                .x
                .chunks_exact(self.n)
                .all(|v| other.x.chunks_exact(self.n).any(|w| close(v, w)))
    }

    /// The sorted ids of the planes active at some vertex.
    pub fn plane_ids(&self) -> &[u32] {
        &self.plane_ids
    }

    /// Every vertex's coordinates, `len() × n`, row-major.
    pub fn into_coordinates(mut self) -> Vec<f64> {
        self.x.truncate(self.len() * self.n);
        self.x
    }

    /// Coordinates of vertex `i`.
    pub fn vertex(&self, i: usize) -> &[f64] {
        &self.x[i * self.n..(i + 1) * self.n]
    }

    /// Whether there is no vertex.
    pub fn is_empty(&self) -> bool {
        self.span.is_empty()
    }

    /// The first vertex maximising `a·x`, and that maximum (None when
    /// empty).
    pub fn argmax(&self, a: &[f64]) -> Option<(&[f64], f64)> {
        (0..self.len())
            .map(|v| (self.vertex(v), super::dot(a, self.vertex(v))))
            .fold(None, |best, (v, t)| match best {
                Some((_, bt)) if bt >= t => best,
                _ => Some((v, t)),
            })
    }

    /// The smallest box containing every vertex.
    pub fn bounding_box(&self) -> Bounds {
        let mut lo = vec![f64::INFINITY; self.n];
        let mut hi = vec![f64::NEG_INFINITY; self.n];
        for v in self.x.chunks_exact(self.n) {
            for (j, x) in v.iter().enumerate() {
                lo[j] = lo[j].min(*x);
                hi[j] = hi[j].max(*x);
            }
        }
        Bounds { lo, hi }
    }

    /// Sorted ids of the planes active at vertex `i`.
    pub fn active(&self, i: usize) -> &[u32] {
        let (a, b) = self.span[i];
        &self.active[a as usize..b as usize]
    }

    /// Side of hyperplane `k`: below when no vertex is above it by more than
    /// `tol`, above likewise, else straddling. The bounding ball settles
    /// most planes without visiting the vertices (`a` has unit norm, so the
    /// plane value varies by at most the radius over the ball).
    pub fn side(&self, planes: &impl Hyperplanes, k: usize, tol: f64) -> Side {
        // The centre is the mean of the vertices, so some vertex lies at
        // least as high as it, and some at least as low.
        let c = planes.value(k, &self.center);
        let margin = BALL_MARGIN * planes.scale();
        let reach = self.radius + margin;
        if c + reach <= tol {
            return Side::Below;
        }
        if c - margin > tol && c - reach >= -tol {
            return Side::Above;
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (a, b) = (planes.normal(k), planes.offset(k));
        for v in self.x.chunks_exact(self.n) {
            let s = a.iter().zip(v).map(|(a, v)| a * v).sum::<f64>() - b;
            lo = lo.min(s);
            hi = hi.max(s);
            if lo < -tol && hi > tol {
                return Side::Straddle;
            }
        }
        if hi <= tol {
            Side::Below
        } else if lo >= -tol {
            Side::Above
        } else {
            Side::Straddle
        }
    }

    /// `self ∩ {a_k·x <= b_k}` (or `>=` when `above`), `None` when that is
    /// empty or thinner than `tol`.
    pub fn clip(
        &self,
        planes: &impl Hyperplanes,
        k: usize,
        above: bool,
        tol: f64,
    ) -> Option<Polytope> {
        let [below, over] = self.cut(planes, k, tol, [!above, above]);
        if above {
            over
        } else {
            below
        }
    }

    /// Both halves of `self` cut by hyperplane `k`: `[below, above]`, each
    /// `None` when empty or thinner than `tol`.
    pub fn split(&self, planes: &impl Hyperplanes, k: usize, tol: f64) -> [Option<Polytope>; 2] {
        self.cut(planes, k, tol, [true, true])
    }

    /// The halves of `self` below and above plane `k` that `want` asks for.
    fn cut(
        &self,
        planes: &impl Hyperplanes,
        k: usize,
        tol: f64,
        want: [bool; 2],
    ) -> [Option<Polytope>; 2] {
        let n = self.n;
        let s: Vec<f64> = self.x.chunks_exact(n).map(|v| planes.value(k, v)).collect();
        // A half is thin or empty when no vertex lies strictly inside it.
        let want = [
            want[0] && s.iter().any(|v| *v < -tol),
            want[1] && s.iter().any(|v| *v > tol),
        ];
        if !want[0] && !want[1] {
            return [None, None];
        }
        let k32 = k as u32;
        let mut out = [Polytope::empty(n), Polytope::empty(n)];
        for (part, _) in out.iter_mut().zip(want).filter(|(_, w)| *w) {
            // Room for every vertex and a crossing point per vertex, which
            // holds for all but degenerate cuts.
            let room = 2 * self.len();
            part.x.reserve(room * n);
            part.active.reserve(room * (n + 1));
            part.span.reserve(room);
        }
        // The vertices of each half that lie on the plane: the only ones a
        // crossing point can coincide with (the kept vertices are distinct).
        let mut on_plane: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
        // With bit masks, the planes each half uses (the cut aside), so
        // that its plane list needs no sort.
        let masks = self.masks();
        let mut used = [0u128; 2];
        for (i, si) in s.iter().enumerate() {
            let on = si.abs() <= tol;
            for (half, part) in out.iter_mut().enumerate() {
                let kept = if half == 0 { *si <= tol } else { *si >= -tol };
                if want[half] && kept {
                    if on {
                        on_plane[half].push(part.len());
                    }
                    if let Some(m) = &masks {
                        used[half] |= m[i];
                    }
                    part.push_new(self.vertex(i), self.active(i), on.then_some(k32));
                }
            }
        }
        // Edges from a vertex strictly below to one strictly above. With at
        // most 128 planes on the polytope, active sets are bit masks over
        // them and the common count is a popcount.
        let mut common: Vec<u32> = Vec::new();
        let mut scratch: Vec<f64> = Vec::new();
        let mut point = vec![0.0; n];
        let strictly_above: Vec<usize> = (0..s.len()).filter(|&j| s[j] > tol).collect();
        for (i, su) in s.iter().enumerate() {
            if *su >= -tol {
                continue;
            }
            let au = self.active(i);
            let mi = masks.as_ref().map(|m| m[i]);
            for &j in &strictly_above {
                let adjacent = match (mi, &masks) {
                    (Some(mi), Some(m)) => (mi & m[j]).count_ones() as usize + 1 >= n,
                    _ => count_common(au, self.active(j)) + 1 >= n,
                };
                if !adjacent {
                    continue;
                }
                let (sv, av) = (&s[j], self.active(j));
                common.clear();
                intersect_into(au, av, &mut common);
                // Every vertex's active set has rank n (box corners do, and a
                // crossing point adds the cut, which the edge crosses, to a
                // rank n-1 set), so any n-1 of a simple vertex's n planes are
                // independent: only degenerate pairs need the rank.
                let simple = au.len() == n || av.len() == n;
                if !simple && rank(planes, &common, &mut scratch) + 1 < n {
                    continue;
                }
                let t = su / (su - sv);
                for ((x, p), q) in point.iter_mut().zip(self.vertex(i)).zip(self.vertex(j)) {
                    *x = p + t * (q - p);
                }
                for (half, part) in out.iter_mut().enumerate() {
                    if want[half] {
                        part.push_on_plane(&point, &common, k32, &mut on_plane[half], tol);
                        if let Some(m) = &masks {
                            used[half] |= m[i] & m[j];
                        }
                    }
                }
            }
        }
        let [below, above] = out;
        let keep = |p: Polytope, half: usize| {
            if !(want[half] && p.len() > n) {
                return None;
            }
            // Every vertex of a half lies on the cut or keeps its parent
            // planes, and the cut is on the half (it crosses the parent).
            Some(match &masks {
                Some(_) => {
                    let mut ids: Vec<u32> = (0..self.plane_ids.len())
                        .filter(|&b| used[half] >> b & 1 == 1)
                        .map(|b| self.plane_ids[b])
                        .collect();
                    if let Err(pos) = ids.binary_search(&k32) {
                        ids.insert(pos, k32);
                    }
                    p.finish_with(ids)
                }
                None => p.finish(),
            })
        };
        [keep(below, 0), keep(above, 1)]
    }

    /// Each vertex's active set as a mask over the polytope's planes, when
    /// there are at most 128 of them.
    fn masks(&self) -> Option<Vec<u128>> {
        let planes = &self.plane_ids;
        if planes.len() > 128 {
            return None;
        }
        let masks = (0..self.len())
            .map(|i| {
                self.active(i).iter().fold(0u128, |m, k| {
                    let bit = planes.binary_search(k).unwrap_or_default();
                    m | (1u128 << bit)
                })
            })
            .collect();
        Some(masks)
    }

    /// Adds a vertex known to be distinct from the others.
    fn push_new(&mut self, x: &[f64], active: &[u32], extra: Option<u32>) {
        let start = self.active.len();
        self.x.extend_from_slice(x);
        union_into(&mut self.active, start..start, active, extra);
        self.span.push((start as u32, self.active.len() as u32));
    }

    /// Adds the crossing point `x` (active set `active` plus the cut `k`),
    /// merging it with a vertex of `on_plane` within `tol` (a degenerate
    /// vertex reached from several edges).
    fn push_on_plane(
        &mut self,
        x: &[f64],
        active: &[u32],
        k: u32,
        on_plane: &mut Vec<usize>,
        tol: f64,
    ) {
        let n = self.n;
        let found = on_plane.iter().copied().find(|&i| {
            self.x[i * n..(i + 1) * n]
                .iter()
                .zip(x)
                .all(|(p, q)| (p - q).abs() <= tol)
        });
        match found {
            Some(i) => {
                let start = self.active.len();
                let (a, b) = self.span[i];
                union_into(&mut self.active, a as usize..b as usize, active, Some(k));
                self.span[i] = (start as u32, self.active.len() as u32);
            }
            None => {
                on_plane.push(self.len());
                self.push_new(x, active, Some(k));
            }
        }
    }
}

/// Appends to `buf` the sorted union of `buf[old]`, `other` and `extra`.
fn union_into(buf: &mut Vec<u32>, old: std::ops::Range<usize>, other: &[u32], extra: Option<u32>) {
    let start = buf.len();
    let (mut i, mut j) = (old.start, 0);
    while i < old.end && j < other.len() {
        let (a, b) = (buf[i], other[j]);
        buf.push(a.min(b));
        i += usize::from(a <= b);
        j += usize::from(b <= a);
    }
    while i < old.end {
        buf.push(buf[i]);
        i += 1;
    }
    buf.extend_from_slice(&other[j..]);
    if let Some(e) = extra {
        if let Err(pos) = buf[start..].binary_search(&e) {
            buf.insert(start + pos, e);
        }
    }
}

/// Size of the intersection of two sorted sets.
fn count_common(p: &[u32], q: &[u32]) -> usize {
    let (mut i, mut j, mut c) = (0, 0, 0);
    while i < p.len() && j < q.len() {
        match p[i].cmp(&q[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                c += 1;
                i += 1;
                j += 1;
            }
        }
    }
    c
}

/// Appends the intersection of two sorted sets to `out`.
fn intersect_into(p: &[u32], q: &[u32], out: &mut Vec<u32>) {
    let (mut i, mut j) = (0, 0);
    while i < p.len() && j < q.len() {
        match p[i].cmp(&q[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(p[i]);
                i += 1;
                j += 1;
            }
        }
    }
}

/// Rank of the normals of `ids` (Gaussian elimination with partial
/// pivoting, in `scratch`).
fn rank(planes: &impl Hyperplanes, ids: &[u32], scratch: &mut Vec<f64>) -> usize {
    let n = planes.dim();
    let rows = ids.len();
    scratch.clear();
    for &k in ids {
        scratch.extend_from_slice(planes.normal(k as usize));
    }
    let m = scratch;
    let mut r = 0;
    for col in 0..n {
        if r == rows {
            break;
        }
        let p = (r..rows)
            .max_by(|&i, &j| m[i * n + col].abs().total_cmp(&m[j * n + col].abs()))
            .unwrap_or(r);
        if m[p * n + col].abs() <= RANK_TOL {
            continue;
        }
        if p != r {
            for c in 0..n {
                m.swap(r * n + c, p * n + c);
            }
        }
        let (top, rest) = m.split_at_mut((r + 1) * n);
        let pivot = &top[r * n..];
        for row in rest.chunks_exact_mut(n) {
            let f = row[col] / pivot[col];
            for (v, p) in row.iter_mut().zip(pivot).skip(col) {
                *v -= f * p;
            }
        }
        r += 1;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::dot;
    use crate::tree::planes::PlaneTable;

    /// The unit cube `[0, 1]^3` and its plane table (box facets 0..6).
    fn cube() -> (PlaneTable, Polytope) {
        let mut planes = PlaneTable::new(3, 1.0);
        let p = Polytope::from_box(&mut planes, &[0.0; 3], &[1.0; 3]);
        (planes, p)
    }

    /// The side by visiting every vertex (the definition).
    fn side_by_vertices(p: &Polytope, planes: &impl Hyperplanes, k: usize, tol: f64) -> Side {
        let s: Vec<f64> = (0..p.len()).map(|i| planes.value(k, p.vertex(i))).collect();
        if s.iter().all(|v| *v <= tol) {
            Side::Below
        } else if s.iter().all(|v| *v >= -tol) {
            Side::Above
        } else {
            Side::Straddle
        }
    }

    #[test]
    fn a_diagonal_cut_of_the_cube_has_the_expected_halves() {
        // x + y + z <= 1.5 cuts the cube through six edges: each half has
        // its four corners on that side and the six crossing points (a
        // hexagon), with the cut active at exactly those six.
        let (mut planes, cube) = cube();
        let s = 3f64.sqrt();
        let k = planes.intern(&[1.0 / s, 1.0 / s, 1.0 / s], 1.5 / s).plane;
        let [below, above] = cube.split(&planes, k, SIDE_TOL);
        let (below, above) = (below.expect("below"), above.expect("above"));
        for half in [&below, &above] {
            assert_eq!(half.len(), 10);
            let on_cut = (0..half.len())
                .filter(|&i| half.active(i).contains(&(k as u32)))
                .count();
            assert_eq!(on_cut, 6);
            assert!(half.plane_ids().contains(&(k as u32)));
        }
        assert_eq!(below.side(&planes, k, SIDE_TOL), Side::Below);
        assert_eq!(above.side(&planes, k, SIDE_TOL), Side::Above);
        // Cutting the below half again by the same plane keeps it whole.
        assert!(below.clip(&planes, k, true, SIDE_TOL).is_none());
    }

    #[test]
    fn the_bounding_ball_never_changes_a_side() {
        // Planes at every angle and offset, near and far from a clipped
        // cube: the shortcut must agree with the vertex definition.
        let (mut planes, cube) = cube();
        let s = 3f64.sqrt();
        let k = planes.intern(&[1.0 / s, 1.0 / s, 1.0 / s], 1.2 / s).plane;
        let piece = cube
            .clip(&planes, k, false, SIDE_TOL)
            .expect("corner piece");
        let mut checked = 0;
        for i in 0..24 {
            let (t, u) = (i as f64 * 0.37, i as f64 * 0.91);
            let a = [t.cos() * u.sin(), t.sin() * u.sin(), u.cos()];
            for j in 0..40 {
                let b = -1.5 + j as f64 * 0.075;
                let k = planes.intern(&a, b).plane;
                let want = side_by_vertices(&piece, &planes, k, SIDE_TOL);
                assert_eq!(piece.side(&planes, k, SIDE_TOL), want, "plane {a:?}, {b}");
                checked += 1;
            }
        }
        assert_eq!(checked, 960);
    }

    /// Brute-force vertices: every n-subset of planes, solved by Cramer's
    /// rule (n = 2, 3) or elimination, kept when feasible.
    fn brute(planes: &[(Vec<f64>, f64)], n: usize) -> Vec<Vec<f64>> {
        let m = planes.len();
        let mut out: Vec<Vec<f64>> = Vec::new();
        let mut idx: Vec<usize> = (0..n).collect();
        loop {
            let a = nalgebra::DMatrix::from_fn(n, n, |r, c| planes[idx[r]].0[c]);
            let b = nalgebra::DVector::from_fn(n, |r, _| planes[idx[r]].1);
            if a.determinant().abs() > 1e-9 {
                if let Some(x) = a.lu().solve(&b) {
                    let v: Vec<f64> = x.iter().cloned().collect();
                    if planes.iter().all(|(pa, pb)| pb - dot(pa, &v) >= -1e-9)
                        && !out
                            .iter()
                            .any(|o| o.iter().zip(&v).all(|(p, q)| (p - q).abs() < 1e-7))
                    {
                        out.push(v);
                    }
                }
            }
            let mut k = n;
            while k > 0 && idx[k - 1] == m - n + k - 1 {
                k -= 1;
            }
            if k == 0 {
                break;
            }
            idx[k - 1] += 1;
            for j in k..n {
                idx[j] = idx[j - 1] + 1;
            }
        }
        out
    }

    /// Deterministic pseudo-random numbers in [-1, 1) (xorshift).
    fn rng(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn same_set(a: &Polytope, b: &[Vec<f64>]) -> bool {
        a.len() == b.len()
            && b.iter().all(|v| {
                (0..a.len()).any(|k| a.vertex(k).iter().zip(v).all(|(p, q)| (p - q).abs() < 1e-7))
            })
    }

    /// Random polytopes in 2-4 dimensions, including planes through
    /// existing vertices (degenerate vertices): the double description
    /// equals brute-force enumeration.
    #[test]
    fn equals_brute_force_enumeration() {
        let mut s = 0x9e3779b97f4a7c15u64;
        let mut through_vertex = 0;
        for n in 2..=4 {
            for _ in 0..40 {
                let mut hs = Halfspaces::new(n);
                let mut vs = Polytope::from_box(&mut hs, &vec![-1.0; n], &vec![1.0; n]);
                let mut planes: Vec<(Vec<f64>, f64)> = Vec::new();
                for j in 0..n {
                    let mut e = vec![0.0; n];
                    e[j] = 1.0;
                    planes.push((e.clone(), 1.0));
                    e[j] = -1.0;
                    planes.push((e, 1.0));
                }
                for k in 0..8 {
                    let a: Vec<f64> = (0..n).map(|_| rng(&mut s)).collect();
                    let norm = dot(&a, &a).sqrt();
                    let mut a: Vec<f64> = a.iter().map(|x| x / norm).collect();
                    // Every third plane passes through a current vertex,
                    // oriented so that the origin stays inside: then every
                    // cut leaves a full-dimensional polytope.
                    let b = if k % 3 == 2 {
                        if dot(&a, vs.vertex(0)) < 0.0 {
                            a.iter_mut().for_each(|x| *x = -*x);
                        }
                        dot(&a, vs.vertex(0))
                    } else {
                        0.3 + 0.5 * rng(&mut s).abs()
                    };
                    let id = hs.add(&a, b);
                    vs = vs
                        .clip(&hs, id, false, SIDE_TOL)
                        .expect("the origin is inside");
                    through_vertex += usize::from(k % 3 == 2);
                    planes.push((a, b));
                }
                let want = brute(&planes, n);
                assert!(
                    same_set(&vs, &want),
                    "n = {n}: {} vs {}",
                    vs.len(),
                    want.len()
                );
            }
        }
        assert!(through_vertex > 100, "{through_vertex} degenerate cuts");
    }

    /// Hand case: the square [-1, 1]² cut by x + y ≤ 1 loses the corner
    /// (1, 1) and gains (1, 0) and (0, 1).
    #[test]
    fn square_cut_by_diagonal() {
        let bx = Bounds {
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
        };
        let r = 1.0 / 2f64.sqrt();
        let vs = vertices_of(&bx, [(&[r, r][..], r)]).expect("a pentagon");
        let want = vec![
            vec![-1.0, -1.0],
            vec![1.0, -1.0],
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![-1.0, 1.0],
        ];
        assert!(same_set(&vs, &want));
        assert_eq!(
            vs.argmax(&[1.0, 1.0]).map(|(_, t)| (t * 1e12).round()),
            Some(1e12)
        );
    }
}
