//! Halfspace polytopes inside the region box: interior points (chord
//! centring, or the Chebyshev LP) and redundant facets (rays, vertices,
//! LPs last), with cheap algebraic pre-checks before any LP.
//!
//! Rows are `a · θ ≤ b` with `|a| = 1`; the box `lo ≤ θ ≤ hi` is always
//! implied and never stored as rows.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

mod polytope;

pub use polytope::{
    box_corners_fit, vertices_of, Halfspaces, Hyperplanes, Polytope, Side, VertexFailure, SIDE_TOL,
    VERTEX_MAX,
};

use crate::error::SolveError;
use crate::qp::{QpBackend, QpStatus};

/// A row whose normal is shorter than this (before normalising) does not
/// depend on θ: it is either always true or always false. KKT-derived rows
/// are O(1) when they matter; 1e-10 is far above their round-off (~1e-14).
pub const ZERO_NORMAL: f64 = 1e-10;

/// A row is redundant against the box alone when its largest value over the
/// box is at most `b + BOX_REDUNDANT`: it then cuts off nothing wider than
/// round-off of the box computation.
pub const BOX_REDUNDANT: f64 = 1e-10;

/// A row excludes the whole box (the region is empty) when its smallest value
/// over the box exceeds `b + BOX_EMPTY`.
pub const BOX_EMPTY: f64 = 1e-9;

/// Two rows are the same hyperplane when normals and offsets agree to this:
/// equal facets computed from different KKT systems agree to ~1e-13.
pub const SAME_ROW: f64 = 1e-9;

/// A region is full-dimensional when its Chebyshev radius exceeds
/// `FULL_DIM_REL` times the box diameter. The solver works in the unit box
/// (`precondition`), and the radius that decides is exact to round-off
/// (the LP optimum polished on its active rows, [`chebyshev`]):
/// lower-dimensional regions have radius ~1e-16 there, while genuine
/// regions between nearly dependent constraints can be as thin as 1e-8;
/// 1e-11 separates the two with three orders of margin on each side.
pub const FULL_DIM_REL: f64 = 1e-11;

/// Above this radius (relative to the box diameter) the interior-point LP
/// radius decides alone: its error (~1e-9, Clarabel's tolerance) cannot
/// move it across [`FULL_DIM_REL`]. Below it the LP optimum is polished.
pub const POLISH_BELOW_REL: f64 = 1e-6;

/// Rows whose slack at the interior-point LP optimum is below this (the
/// LP tolerance with margin) are taken as active for the polish.
const POLISH_ACTIVE: f64 = 1e-7;

/// The polished optimum must satisfy every row to this (unit rows): exact
/// solves on the active rows leave round-off ~1e-15.
const POLISH_FEAS: f64 = 1e-12;

/// A row is a facet (not redundant) when the LP maximum of `a · θ` over the
/// other rows exceeds `b + REDUNDANT_LP_TOL`: above the LP tolerance, and
/// smaller than any facet a full-dimensional neighbour could have.
pub const REDUNDANT_LP_TOL: f64 = 1e-8;

/// Ray shooting certifies a facet only when the first hit is ahead of the
/// second by this relative margin, so round-off cannot swap them.
pub const RAY_MARGIN: f64 = 1e-6;

/// Why a row is there: a multiplier, a constraint, or a parameter-only row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Label {
    /// `λ_i ≥ 0` of active constraint i.
    Dual(usize),
    /// Inactive constraint j stays satisfied.
    Primal(usize),
    /// Constraint j involves no decision variable: `0 ≤ w_j + S_j θ`.
    Param(usize),
}

/// One row with the reasons (several when hyperplanes coincide).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Unit normal.
    pub a: Vec<f64>,
    /// Offset.
    pub b: f64,
    /// Labels of every original row on this hyperplane.
    pub labels: Vec<Label>,
}

impl Row {
    /// `b - a·θ`.
    pub fn slack(&self, theta: &[f64]) -> f64 {
        self.b - dot(&self.a, theta)
    }
}

/// Dot product.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The region box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Lower corner.
    pub lo: Vec<f64>,
    /// Upper corner.
    pub hi: Vec<f64>,
}

impl Bounds {
    /// Euclidean diameter.
    pub fn diameter(&self) -> f64 {
        self.lo
            .iter()
            .zip(&self.hi)
            .map(|(l, h)| (h - l) * (h - l))
            .sum::<f64>()
            .sqrt()
    }
    /// Whether θ lies in the box.
    pub fn contains(&self, theta: &[f64]) -> bool {
        theta
            .iter()
            .zip(self.lo.iter().zip(&self.hi))
            .all(|(t, (l, h))| *t >= *l && *t <= *h)
    }
    fn range(&self, a: &[f64]) -> (f64, f64) {
        let (mut mn, mut mx) = (0.0, 0.0);
        for ((x, l), h) in a.iter().zip(&self.lo).zip(&self.hi) {
            let (p, q) = (x * l, x * h);
            mn += p.min(q);
            mx += p.max(q);
        }
        (mn, mx)
    }
}

/// The affine map of a box onto the unit box, `t = (θ − c) / h` with centre
/// c and half-widths h: the solver's scaling ([`crate::precondition`]) and
/// the frame of a badly proportioned tree ([`crate::tree::frame`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxMap {
    /// The box centre c.
    pub center: Vec<f64>,
    /// The half-widths h (positive).
    pub half: Vec<f64>,
}

impl BoxMap {
    /// The map of `region`, each half-width at least `min_half`.
    pub fn of(region: &Bounds, min_half: f64) -> BoxMap {
        let sides = || region.lo.iter().zip(&region.hi);
        BoxMap {
            center: sides().map(|(l, h)| 0.5 * (l + h)).collect(),
            half: sides()
                .map(|(l, h)| (0.5 * (h - l)).max(min_half))
                .collect(),
        }
    }

    /// The unit box `[-1, 1]ⁿ`.
    pub fn unit_box(&self) -> Bounds {
        Bounds {
            lo: vec![-1.0; self.half.len()],
            hi: vec![1.0; self.half.len()],
        }
    }

    /// θ of a point t.
    pub fn theta(&self, t: &[f64]) -> Vec<f64> {
        t.iter()
            .zip(self.center.iter().zip(&self.half))
            .map(|(t, (c, d))| c + d * t)
            .collect()
    }

    /// t of a point θ.
    pub fn t(&self, theta: &[f64]) -> Vec<f64> {
        theta
            .iter()
            .zip(self.center.iter().zip(&self.half))
            .map(|(x, (c, d))| (x - c) / d)
            .collect()
    }

    /// `a·θ ≤ b` in t: `(a∘h)·t ≤ b − a·c`, unit normal (a zero row as it
    /// is).
    pub fn row_to_t(&self, a: &[f64], b: f64) -> (Vec<f64>, f64) {
        let at: Vec<f64> = a.iter().zip(&self.half).map(|(a, d)| a * d).collect();
        let bt = b - a.iter().zip(&self.center).map(|(a, c)| a * c).sum::<f64>();
        unit_normal(at, bt)
    }

    /// `α·t ≤ β` in θ: `(α/h)·θ ≤ β + (α/h)·c`, unit normal (a zero row as
    /// it is).
    pub fn row_to_theta(&self, alpha: &[f64], beta: f64) -> (Vec<f64>, f64) {
        let a: Vec<f64> = alpha.iter().zip(&self.half).map(|(a, d)| a / d).collect();
        let b = beta + a.iter().zip(&self.center).map(|(a, c)| a * c).sum::<f64>();
        unit_normal(a, b)
    }
}

/// `a·x ≤ b` scaled to a unit normal; a zero row as it is.
fn unit_normal(a: Vec<f64>, b: f64) -> (Vec<f64>, f64) {
    let norm = dot(&a, &a).sqrt();
    if norm > 0.0 {
        (a.iter().map(|x| x / norm).collect(), b / norm)
    } else {
        (a, b)
    }
}

/// Outcome of normalising and pre-checking raw rows.
pub enum Precheck {
    /// Some row excludes the whole box.
    Empty,
    /// The rows that may matter, deduplicated.
    Rows(Vec<Row>),
}

/// Normalises raw rows, drops rows redundant against the box, merges equal
/// hyperplanes, and detects a row that empties the box. No LP.
pub fn precheck(raw: Vec<(Vec<f64>, f64, Label)>, region: &Bounds) -> Precheck {
    let mut rows: Vec<Row> = Vec::with_capacity(raw.len());
    for (a, b, label) in raw {
        let norm = dot(&a, &a).sqrt();
        if norm < ZERO_NORMAL {
            if b < -BOX_EMPTY {
                return Precheck::Empty;
            }
            continue;
        }
        let a: Vec<f64> = a.iter().map(|x| x / norm).collect();
        let b = b / norm;
        let (mn, mx) = region.range(&a);
        if mn > b + BOX_EMPTY {
            return Precheck::Empty;
        }
        if mx <= b + BOX_REDUNDANT {
            continue;
        }
        match rows.iter_mut().find(|r| {
            (r.b - b).abs() <= SAME_ROW
                && r.a.iter().zip(&a).all(|(x, y)| (x - y).abs() <= SAME_ROW)
        }) {
            Some(r) => r.labels.push(label),
            None => rows.push(Row {
                a,
                b,
                labels: vec![label],
            }),
        }
    }
    Precheck::Rows(rows)
}

/// LP data `A x ≤ b` for rows (optionally skipping one) plus the box, with an
/// extra column of `extra[i]` coefficients (the Chebyshev radius) if given.
fn lp_rows(
    rows: &[Row],
    skip: Option<usize>,
    region: &Bounds,
    radius: bool,
) -> (DMatrix<f64>, Vec<f64>) {
    let n = region.lo.len();
    let cols = n + usize::from(radius);
    let kept: Vec<&Row> = rows
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != skip)
        .map(|(_, r)| r)
        .collect();
    let m = kept.len() + 2 * n + usize::from(radius);
    let mut a = DMatrix::zeros(m, cols);
    let mut b = Vec::with_capacity(m);
    for (i, r) in kept.iter().enumerate() {
        for j in 0..n {
            a[(i, j)] = r.a[j];
        }
        if radius {
            a[(i, n)] = 1.0;
        }
        b.push(r.b);
    }
    let base = kept.len();
    for j in 0..n {
        a[(base + 2 * j, j)] = 1.0;
        b.push(region.hi[j]);
        a[(base + 2 * j + 1, j)] = -1.0;
        b.push(-region.lo[j]);
        if radius {
            a[(base + 2 * j, n)] = 1.0;
            a[(base + 2 * j + 1, n)] = 1.0;
        }
    }
    if radius {
        // r ≤ diameter keeps the LP bounded even with no rows.
        a[(m - 1, n)] = 1.0;
        b.push(region.diameter());
    }
    (a, b)
}

/// Chebyshev ball of rows ∩ box: `Some((centre, radius))` when non-empty.
/// A small radius (below [`POLISH_BELOW_REL`] of the diameter) is polished:
/// the LP's active rows are solved as equalities, so that the radius is
/// exact to round-off and [`FULL_DIM_REL`] can tell thin from empty. Where
/// the polish fails, the radius is the ball the centre really has
/// ([`ball_radius`], at most the LP's): the interior-point optimum is
/// accurate to ~1e-9 only, so near-parallel rows of a sliver that thin
/// can leave its centre outside one of them, and the LP's radius would
/// call an empty polytope full-dimensional.
pub fn chebyshev(
    backend: &mut dyn QpBackend,
    rows: &[Row],
    region: &Bounds,
    lps: &mut usize,
) -> Result<Option<(Vec<f64>, f64)>, SolveError> {
    let n = region.lo.len();
    let (a, b) = lp_rows(rows, None, region, true);
    let mut q = vec![0.0; n + 1];
    q[n] = -1.0;
    *lps += 1;
    let sol = backend.solve(None, &q, &a, &b)?;
    match sol.status {
        QpStatus::Optimal => {
            let (x, r) = (sol.x[..n].to_vec(), sol.x[n]);
            if r < POLISH_BELOW_REL * region.diameter() {
                if let Some(p) = polish_vertex(&a, &b, &sol.x) {
                    return Ok(Some((p[..n].to_vec(), p[n])));
                }
                let held = ball_radius(rows, region, &x);
                return Ok(Some((x, r.min(held))));
            }
            Ok(Some((x, r)))
        }
        QpStatus::Infeasible => Ok(None),
        QpStatus::Unbounded => Err(SolveError::Numerical(
            "Chebyshev LP unbounded despite the radius cap".into(),
        )),
    }
}

/// The exact optimum of `max r` over `a (x, r) ≤ b` near the interior-point
/// optimum `y`: the active rows solved as equalities (least squares with
/// minimum norm correction from `y`). At an optimum the objective is in
/// the span of the active rows, so r is the same at every solution of
/// them; None when the result violates a row (the guess of active rows was
/// wrong).
fn polish_vertex(a: &DMatrix<f64>, b: &[f64], y: &[f64]) -> Option<Vec<f64>> {
    let k = y.len();
    let yv = nalgebra::DVector::from_column_slice(y);
    let ay = a * &yv;
    let active: Vec<usize> = (0..b.len())
        .filter(|&i| b[i] - ay[i] <= POLISH_ACTIVE * b[i].abs().max(1.0))
        .collect();
    if active.is_empty() {
        return None;
    }
    let aa = a.select_rows(&active);
    let res = nalgebra::DVector::from_iterator(active.len(), active.iter().map(|&i| b[i] - ay[i]));
    // y + δ with aa δ = residual and δ of least norm.
    let svd = aa.svd(true, true);
    let delta = svd.solve(&res, 1e-12).ok()?;
    let p = yv + delta;
    let ap = a * &p;
    let ok = (0..b.len()).all(|i| ap[i] <= b[i] + POLISH_FEAS * b[i].abs().max(1.0));
    let exact = active
        .iter()
        .all(|&i| (ap[i] - b[i]).abs() <= POLISH_FEAS * b[i].abs().max(1.0));
    (ok && exact && p.iter().all(|v| v.is_finite()) && p[k - 1] >= 0.0)
        .then(|| p.iter().cloned().collect())
}

/// The part `[t_lo, t_hi]` of the line `p + t d` inside rows ∩ box, or None
/// when the line misses it.
fn chord(rows: &[Row], region: &Bounds, p: &[f64], d: &[f64]) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut clip = |slack: f64, rate: f64| {
        if rate > 0.0 {
            hi = hi.min(slack / rate);
        } else if rate < 0.0 {
            lo = lo.max(slack / rate);
        } else if slack < 0.0 {
            hi = f64::NEG_INFINITY;
        }
    };
    for r in rows {
        clip(r.slack(p), dot(&r.a, d));
    }
    for j in 0..p.len() {
        clip(region.hi[j] - p[j], d[j]);
        clip(p[j] - region.lo[j], -d[j]);
    }
    (lo < hi && lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

/// An interior point of rows ∩ box without an LP: the midpoint of the chord
/// through `p` along `d`, then of the chords through it along each
/// coordinate axis in turn (a cheap centring), and the radius of the ball
/// about it that the rows and box leave (its smallest slack: rows have unit
/// normals). None when a chord misses the polytope. The ball is a lower
/// bound of the Chebyshev ball, so a radius above the full-dimensionality
/// tolerance proves the polytope full-dimensional.
pub fn centred_point(
    rows: &[Row],
    region: &Bounds,
    p: &[f64],
    d: &[f64],
) -> Option<(Vec<f64>, f64)> {
    let n = p.len();
    let (lo, hi) = chord(rows, region, p, d)?;
    let mut x: Vec<f64> = p
        .iter()
        .zip(d)
        .map(|(p, d)| p + 0.5 * (lo + hi) * d)
        .collect();
    let mut e = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        let (lo, hi) = chord(rows, region, &x, &e)?;
        x[j] += 0.5 * (lo + hi);
        e[j] = 0.0;
    }
    let radius = ball_radius(rows, region, &x);
    Some((x, radius))
}

/// The radius of the largest ball about `x` inside rows ∩ box: its
/// smallest slack (rows have unit normals), negative when `x` is outside.
/// Exact to the round-off of the slacks (~1e-16 in the unit box), so a
/// positive value proves full dimension whatever solver produced `x`.
pub fn ball_radius(rows: &[Row], region: &Bounds, x: &[f64]) -> f64 {
    let box_slack = (0..x.len()).map(|j| (region.hi[j] - x[j]).min(x[j] - region.lo[j]));
    rows.iter()
        .map(|r| r.slack(x))
        .chain(box_slack)
        .fold(f64::INFINITY, f64::min)
}

/// The facets of a polytope and, when its vertices were enumerated, their
/// bounding box.
#[derive(Debug, Clone, PartialEq)]
pub struct Facets {
    /// The non-redundant rows.
    pub facets: Vec<Facet>,
    /// Smallest box around the polytope (None when the vertices exceeded
    /// their budget).
    pub hull: Option<Bounds>,
    /// The polytope's vertices, `count × n` row-major, when `hull` is known
    /// (empty otherwise).
    pub vertices: Vec<f64>,
}

/// A facet: its row index and a point on it (relative interior when the ray
/// test certified it).
#[derive(Debug, Clone, PartialEq)]
pub struct Facet {
    /// Index into the rows.
    pub row: usize,
    /// A point on the facet.
    pub witness: Vec<f64>,
}

/// First hyperplane hit by the ray `c + t d`, t > 0, among rows and the box:
/// `(t, the row or box face, whether it is ahead of the next by RAY_MARGIN)`.
fn first_hit(
    rows: &[Row],
    active: &[bool],
    region: &Bounds,
    c: &[f64],
    d: &[f64],
) -> (f64, Blocker, bool) {
    let mut best = (f64::INFINITY, Blocker::None);
    let mut second = f64::INFINITY;
    let mut consider = |t: f64, who: Blocker| {
        if t < best.0 {
            second = best.0;
            best = (t, who);
        } else if t < second {
            second = t;
        }
    };
    for (i, r) in rows.iter().enumerate() {
        if !active[i] {
            continue;
        }
        let rate = dot(&r.a, d);
        if rate > 0.0 {
            consider(r.slack(c) / rate, Blocker::Row(i));
        }
    }
    for j in 0..c.len() {
        if d[j] > 0.0 {
            consider((region.hi[j] - c[j]) / d[j], Blocker::Box(j));
        } else if d[j] < 0.0 {
            consider((region.lo[j] - c[j]) / d[j], Blocker::Box(j));
        }
    }
    let unique = second > best.0 * (1.0 + RAY_MARGIN) + RAY_MARGIN * 1e-3;
    (best.0, best.1, unique)
}

/// Tries to certify row i as a facet without an LP: a ray from `c` that
/// first leaves rows ∩ box through row i alone hits it in the relative
/// interior of its facet. Start along `a_i`; while another row (or a box
/// face) blocks first, bend the ray parallel to every blocker met so far
/// (Gram-Schmidt), at most `n - 1` times. Returns the hit point.
fn ray_certificate(
    rows: &[Row],
    alive: &[bool],
    region: &Bounds,
    c: &[f64],
    i: usize,
    attempts: usize,
) -> Option<Vec<f64>> {
    let n = c.len();
    let mut d = rows[i].a.clone();
    let mut blockers: Vec<Vec<f64>> = Vec::new();
    for _ in 0..attempts {
        if dot(&rows[i].a, &d) <= RAY_MARGIN {
            return None; // bent away from row i: it can no longer be hit
        }
        let (t, who, unique) = first_hit(rows, alive, region, c, &d);
        match who {
            Blocker::Row(k) if k == i => {
                return (unique && t.is_finite())
                    .then(|| c.iter().zip(&d).map(|(x, v)| x + t * v).collect());
            }
            Blocker::Row(k) => blockers.push(rows[k].a.clone()),
            Blocker::Box(j) => {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                blockers.push(e);
            }
            Blocker::None => return None,
        }
        // d ← a_i projected on the orthogonal complement of the blockers.
        let mut basis: Vec<Vec<f64>> = Vec::new();
        for b in &blockers {
            let mut v = b.clone();
            for q in &basis {
                let p = dot(&v, q);
                v.iter_mut().zip(q).for_each(|(x, y)| *x -= p * y);
            }
            let norm = dot(&v, &v).sqrt();
            if norm > ZERO_NORMAL {
                basis.push(v.iter().map(|x| x / norm).collect());
            }
        }
        d = rows[i].a.clone();
        for q in &basis {
            let p = dot(&d, q);
            d.iter_mut().zip(q).for_each(|(x, y)| *x -= p * y);
        }
    }
    None
}

/// What a ray meets first.
enum Blocker {
    /// A row (its index).
    Row(usize),
    /// The box face of this coordinate.
    Box(usize),
    /// Nothing (the ray direction is zero).
    None,
}

/// The non-redundant rows (facets) of rows ∩ box, given an interior point
/// `c`. Rays from `c` along each normal certify most facets without an LP.
/// The rest follow Clarkson's method: for an undecided row i, maximise
/// `a_i·θ` over the facets known so far ∩ box; if the maximiser violates
/// row i, the ray from `c` towards it first leaves the polytope through a
/// facet not yet known, which is added; row i is redundant when the maximum
/// stays below `b_i`. The maximum is read off the vertices of the known
/// facets ∩ box ([`Polytope`], updated by one cut per new facet); an LP
/// over the known facets (`|facets| + 2n` rows) is solved only when the
/// vertex set exceeds its budget, or over every row after an ambiguous ray.
pub fn facets(
    backend: &mut dyn QpBackend,
    rows: &[Row],
    region: &Bounds,
    c: &[f64],
    lps: &mut usize,
) -> Result<Facets, SolveError> {
    let n = region.lo.len();
    let alive = vec![true; rows.len()];
    let mut witness: Vec<Option<Vec<f64>>> = vec![None; rows.len()];
    let mut redundant = vec![false; rows.len()];
    // Vertices of (known facets) ∩ box, cut by each facet as it is found;
    // None once too large or thin (then LPs decide).
    let mut planes = Halfspaces::new(n);
    let mut vertices =
        box_corners_fit(n).then(|| Polytope::from_box(&mut planes, &region.lo, &region.hi));
    let mut cut = |v: Option<Polytope>, r: &Row| {
        let k = planes.add(&r.a, r.b);
        v.and_then(|v| v.clip(&planes, k, false, SIDE_TOL))
            .filter(|v| v.len() <= VERTEX_MAX)
    };
    // With vertices, a straight ray per row is enough: the rows it misses
    // are decided by the vertices (redundant) or found by the ray towards
    // the maximising vertex. Without, bent rays save LPs.
    let attempts = if vertices.is_some() { 1 } else { n };
    for (i, w) in witness.iter_mut().enumerate() {
        *w = ray_certificate(rows, &alive, region, c, i, attempts);
    }
    for (r, w) in rows.iter().zip(&witness) {
        if w.is_some() {
            vertices = cut(vertices, r);
        }
    }
    for i in 0..rows.len() {
        // Each pass either decides row i or adds one new facet, so at most
        // rows.len() passes; the bound only guards against round-off cycles.
        let mut passes = 0;
        while witness[i].is_none() && !redundant[i] {
            passes += 1;
            let r = &rows[i];
            let exhaustive = passes > rows.len();
            // The largest a_i·θ over (known facets) ∩ box: from its vertices
            // when they are known (an LP optimum is attained at a vertex),
            // else by an LP over the known facets only (Clarkson), or, after
            // an ambiguous ray, over every row not yet found redundant.
            let x: Vec<f64> = match vertices.as_ref().and_then(|v| v.argmax(&r.a)) {
                Some((v, top)) if !exhaustive => {
                    if top <= r.b + SIDE_TOL {
                        redundant[i] = true;
                        break;
                    }
                    v.to_vec()
                }
                _ => {
                    let cap = Row {
                        a: r.a.clone(),
                        b: r.b + 1.0,
                        labels: vec![],
                    };
                    let lp_set: Vec<Row> = rows
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| {
                            if exhaustive {
                                *k != i && !redundant[*k]
                            } else {
                                witness[*k].is_some()
                            }
                        })
                        .map(|(_, r)| r.clone())
                        .chain(std::iter::once(cap))
                        .collect();
                    let (a, b) = lp_rows(&lp_set, None, region, false);
                    let q: Vec<f64> = r.a.iter().map(|x| -x).collect();
                    *lps += 1;
                    let sol = backend.solve(None, &q, &a, &b)?;
                    if sol.status != QpStatus::Optimal {
                        // The rows ∩ box contain c: the LP is feasible and bounded.
                        return Err(SolveError::Numerical(format!(
                            "redundancy LP returned {:?}",
                            sol.status
                        )));
                    }
                    if dot(&r.a, &sol.x[..n]) <= r.b + REDUNDANT_LP_TOL {
                        redundant[i] = true;
                        break;
                    }
                    sol.x[..n].to_vec()
                }
            };
            // x violates row i. The ray from c to x stays inside the known
            // facets, so it leaves the region through a facet not yet known.
            let top = dot(&r.a, &x);
            let d: Vec<f64> = x.iter().zip(c).map(|(p, q)| p - q).collect();
            let live: Vec<bool> = (0..rows.len()).map(|k| !redundant[k]).collect();
            let (t, who, unique) = first_hit(rows, &live, region, c, &d);
            match who {
                Blocker::Row(j) if unique && t.is_finite() && witness[j].is_none() => {
                    witness[j] = Some(c.iter().zip(&d).map(|(p, q)| p + t * q).collect());
                    vertices = cut(vertices, &rows[j]);
                }
                _ if exhaustive => {
                    // The full LP exceeds b_i: row i is a facet; the segment
                    // from c to the maximiser crosses it on the facet.
                    let sc = r.slack(c);
                    let t = sc / (sc + (top - r.b));
                    witness[i] = Some(c.iter().zip(&x).map(|(p, q)| p + t * (q - p)).collect());
                    vertices = cut(vertices, r);
                }
                _ => {
                    // Ambiguous ray (ties): decide row i exhaustively next pass.
                    passes = rows.len();
                }
            }
        }
    }
    // All facets are known: the vertices are the polytope's own.
    let vertices = vertices.filter(|v| !v.is_empty());
    let hull = vertices.as_ref().map(|v| v.bounding_box());
    let vertices = vertices.map_or_else(Vec::new, Polytope::into_coordinates);
    Ok(Facets {
        facets: witness
            .into_iter()
            .enumerate()
            .filter_map(|(row, w)| w.map(|witness| Facet { row, witness }))
            .collect(),
        hull,
        vertices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::clarabel::ClarabelBackend;

    fn row(a: &[f64], b: f64) -> Row {
        let norm = dot(a, a).sqrt();
        Row {
            a: a.iter().map(|x| x / norm).collect(),
            b: b / norm,
            labels: vec![],
        }
    }

    /// Hand case: [-1, 1]² ∩ {x ≤ 0} from (-0.5, 0.9) along x: the chord
    /// midpoint is x = -0.5, the y chord centres y = 0; the ball of radius
    /// 0.5 is the Chebyshev ball.
    #[test]
    fn centred_point_of_a_half_square() {
        let region = Bounds {
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
        };
        let rows = [row(&[1.0, 0.0], 0.0)];
        let (x, r) = centred_point(&rows, &region, &[-0.5, 0.9], &[1.0, 0.0]).unwrap();
        assert!((x[0] + 0.5).abs() < 1e-15 && x[1].abs() < 1e-15, "{x:?}");
        assert!((r - 0.5).abs() < 1e-15);
        // A start whose chord misses the polytope gives nothing.
        let rows = [row(&[1.0, 0.0], 0.0), row(&[0.0, 1.0], 0.0)];
        assert!(centred_point(&rows, &region, &[0.5, 0.5], &[0.0, 1.0]).is_none());
    }

    /// The rows of a sliver met on a random MPC problem (`random_mpc`
    /// seed 23, six states; the scaled rows of active set {2, 5, 9, 13,
    /// 15, 19, 32, 43} in the unit box): multiplier rows parallel to 1e-7.
    /// The LP's optimum leaves its centre 3.6e-10 outside one of them while
    /// its radius said 1.7e-10 inside, and the polish fails: the region
    /// went into the partition with a wrong law. The ball returned must be
    /// one its centre has, and too small for a region.
    #[test]
    fn a_sliver_whose_lp_centre_is_outside_is_not_full_dimensional() {
        let raw: Vec<(Vec<f64>, f64)> =
            serde_json::from_str(include_str!("testdata/sliver_rows.json")).expect("fixture");
        let rows: Vec<Row> = raw
            .into_iter()
            .map(|(a, b)| Row {
                a,
                b,
                labels: vec![],
            })
            .collect();
        let region = Bounds {
            lo: vec![-1.0; 6],
            hi: vec![1.0; 6],
        };
        let mut lps = 0;
        let (c, r) = chebyshev(&mut ClarabelBackend::default(), &rows, &region, &mut lps)
            .expect("LP solves")
            .expect("the LP finds a point");
        assert!(r <= ball_radius(&rows, &region, &c), "radius {r} not held");
        assert!(r <= FULL_DIM_REL * region.diameter(), "radius {r}");
    }

    /// Random polytopes around the origin in 3-D: the chord-centred ball
    /// lies inside and is never larger than the Chebyshev ball (Clarabel).
    #[test]
    fn centred_ball_is_inside_and_below_the_chebyshev_ball() {
        let mut s = 0x2545f4914f6cdd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let region = Bounds {
            lo: vec![-1.0; 3],
            hi: vec![1.0; 3],
        };
        let mut backend = ClarabelBackend::default();
        for _ in 0..50 {
            let rows: Vec<Row> = (0..8)
                .map(|_| row(&[next(), next(), next()], 0.2 + 0.5 * next().abs()))
                .collect();
            let d = [next(), next(), next()];
            let (x, r) = centred_point(&rows, &region, &[0.0; 3], &d).unwrap();
            assert!(r > 0.0);
            assert!(rows.iter().all(|row| row.slack(&x) >= r - 1e-12));
            let mut lps = 0;
            let (_, cheb) = chebyshev(&mut backend, &rows, &region, &mut lps)
                .unwrap()
                .unwrap();
            assert!(r <= cheb + 1e-8, "{r} > {cheb}");
        }
    }
}
