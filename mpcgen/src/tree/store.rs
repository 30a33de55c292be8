//! Interned piece polytopes with their sides and clips cached.
//!
//! The split search asks the same questions many times: which side of plane
//! `k` a piece lies on, and what the two halves of a straddling piece are.
//! Every polytope made by the construction is stored once and named by a
//! [`PolyId`], with its side with respect to each region-facet plane (a
//! row of [`SideCode`]s, filled when asked) and each of its clips computed
//! at most once. A half inherits its parent's row except where the parent
//! straddles: a subset of a polytope lies on every side that the polytope
//! lies on.

use super::planes::PlaneTable;
use super::{TreeBudget, TreeStop};
use crate::geometry::{Polytope, Side};

/// Index of a polytope in a [`PolyStore`].
pub(crate) type PolyId = u32;

/// A side as two bits: bit 0 set when the polytope meets the closed half
/// below the plane beyond the tolerance band's far edge, bit 1 likewise
/// above; so below is 1, above 2, straddling 3, and a set of pieces meets a
/// half iff the OR of their codes has that half's bit. 0 is not yet known.
pub(crate) type SideCode = u8;

/// The [`SideCode`] of a side not yet computed.
const UNKNOWN: SideCode = 0;

/// Code of a side (see [`SideCode`]).
pub(crate) fn encode(side: Side) -> SideCode {
    match side {
        Side::Below => 1,
        Side::Above => 2,
        Side::Straddle => 3,
    }
}

fn decode(code: SideCode) -> Side {
    match code {
        1 => Side::Below,
        2 => Side::Above,
        _ => Side::Straddle,
    }
}

/// A hash map with the Fx hasher (`rustc-hash`) for the construction's
/// maps: keys are our own integers, so no flooding defence is needed, and
/// hashing the piece-set keys with SipHash showed in profiles. Deterministic;
/// never iterated here.
pub(crate) type IdMap<K, V> = rustc_hash::FxHashMap<K, V>;

/// The polytopes of the construction and what is known about them.
pub(crate) struct PolyStore {
    /// The hyperplane table (region facets first, then box facets).
    pub planes: PlaneTable,
    /// Region-facet planes are `0..n_facet`: the only split candidates.
    n_facet: usize,
    /// Side tolerance (absolute, [`super::SIDE_TOL`] times the box scale).
    tol: f64,
    polys: Vec<Polytope>,
    /// Side codes packed four to a byte (plane `k` in bits `2 (k % 4)` of
    /// byte `k / 4`), `stride` bytes per polytope.
    sides: Vec<u8>,
    stride: usize,
    /// `(polytope, plane)` to its parts below and above the plane.
    clips: IdMap<(PolyId, u32), [Option<PolyId>; 2]>,
    /// Polytopes by the sorted planes active at their vertices: a half that
    /// equals a stored polytope (the same cuts made in another order) takes
    /// its id, so that the piece sets of different paths coincide.
    by_planes: IdMap<Vec<u32>, Vec<PolyId>>,
    /// What the construction may use, what it has used, and why it stopped.
    budget: TreeBudget,
    bytes: usize,
    stop: Option<TreeStop>,
    /// Side tests computed since the clock was last read, and in all.
    since_clock: usize,
    side_tests: usize,
}

/// Polytopes stored between two looks at the clock.
const CLOCK_EVERY: usize = 256;

/// Side tests computed between two looks at the clock: each costs a pass
/// over a polytope's vertices (microseconds on large pieces), so the clock
/// is read every few milliseconds even when the ranking stores nothing.
const CLOCK_EVERY_SIDES: usize = 1024;

impl PolyStore {
    /// An empty store over `planes`, whose first `n_facet` rows are region
    /// facets.
    pub fn new(planes: PlaneTable, n_facet: usize, tol: f64, budget: TreeBudget) -> Self {
        PolyStore {
            budget,
            bytes: 0,
            stop: None,
            since_clock: 0,
            side_tests: 0,
            planes,
            n_facet,
            stride: n_facet.div_ceil(4),
            tol,
            polys: Vec::new(),
            sides: Vec::new(),
            clips: IdMap::default(),
            by_planes: IdMap::default(),
        }
    }

    /// The side tolerance.
    pub fn tol(&self) -> f64 {
        self.tol
    }

    /// Number of region-facet planes (the length of a side row).
    pub fn n_facet(&self) -> usize {
        self.n_facet
    }

    /// Stores `poly` with no side known yet.
    pub fn insert(&mut self, poly: Polytope) -> PolyId {
        let start = self.sides.len();
        self.sides.resize(start + self.stride, UNKNOWN);
        // The pad after the last plane reads as below (never unknown, and
        // no candidate: nothing lies above it).
        for k in self.n_facet..4 * self.stride {
            self.sides[start + k / 4] |= 1 << (2 * (k % 4));
        }
        self.push(poly)
    }

    /// The packed side codes of `p` for every region-facet plane (see
    /// [`PolyStore::sides`]), after computing those not known yet.
    pub fn full_row(&mut self, p: PolyId) -> &[u8] {
        let at = p as usize * self.stride;
        let poly = &self.polys[p as usize];
        let mut computed = 0;
        for (q, byte) in self.sides[at..at + self.stride].iter_mut().enumerate() {
            // A pair with neither bit set is unknown.
            let mut unknown = !(*byte | *byte >> 1) & 0x55;
            while unknown != 0 {
                let j = unknown.trailing_zeros() as usize;
                let side = poly.side(&self.planes, 4 * q + j / 2, self.tol);
                *byte |= encode(side) << j;
                unknown &= unknown - 1;
                computed += 1;
            }
        }
        self.count_side_tests(computed);
        &self.sides[at..at + self.stride]
    }

    fn push(&mut self, poly: Polytope) -> PolyId {
        // The polytope, its side row, and its key in `by_planes` (about
        // the same size as its plane list).
        self.bytes += poly.heap_bytes() + self.stride + 4 * poly.plane_ids().len();
        if self.bytes > self.budget.max_bytes {
            self.stop.get_or_insert(TreeStop::Memory(self.bytes));
        }
        if self.polys.len().is_multiple_of(CLOCK_EVERY)
            && self
                .budget
                .deadline
                .is_some_and(|d| std::time::Instant::now() > d)
        {
            self.stop.get_or_insert(TreeStop::Time);
        }
        self.polys.push(poly);
        (self.polys.len() - 1) as PolyId
    }

    /// Why the construction must stop, once its budget is spent: then the
    /// searches return at once and the tree is discarded.
    pub fn stopped(&self) -> Option<TreeStop> {
        self.stop
    }

    /// The sorted ids of the planes (region facets and box facets) active
    /// at some vertex of `p`.
    pub fn plane_ids(&self, p: PolyId) -> &[u32] {
        self.polys[p as usize].plane_ids()
    }

    /// The side code of `p` for region-facet plane `k` (computed when
    /// first asked).
    #[inline]
    pub fn code(&mut self, p: PolyId, k: usize) -> SideCode {
        let (at, shift) = (p as usize * self.stride + k / 4, 2 * (k % 4));
        let code = self.sides[at] >> shift & 3;
        if code != UNKNOWN {
            return code;
        }
        let code = encode(self.polys[p as usize].side(&self.planes, k, self.tol));
        self.sides[at] |= code << shift;
        self.count_side_tests(1);
        code
    }

    /// Counts `k` side tests just computed against the work budget, and
    /// reads the clock every [`CLOCK_EVERY_SIDES`].
    fn count_side_tests(&mut self, k: usize) {
        self.since_clock += k;
        self.side_tests += k;
        if self
            .budget
            .max_side_tests
            .is_some_and(|cap| self.side_tests > cap)
        {
            self.stop.get_or_insert(TreeStop::Work(self.side_tests));
        }
        if self.since_clock >= CLOCK_EVERY_SIDES {
            self.since_clock = 0;
            if self
                .budget
                .deadline
                .is_some_and(|d| std::time::Instant::now() > d)
            {
                self.stop.get_or_insert(TreeStop::Time);
            }
        }
    }

    /// Side of `p` with respect to region-facet plane `k`.
    pub fn side(&mut self, p: PolyId, k: usize) -> Side {
        decode(self.code(p, k))
    }

    /// The parts of `p` below and above region-facet plane `k` (`None` when
    /// empty or thinner than the tolerance).
    pub fn clip(&mut self, p: PolyId, k: usize) -> [Option<PolyId>; 2] {
        if let Some(parts) = self.clips.get(&(p, k as u32)) {
            return *parts;
        }
        let halves = self.polys[p as usize].split(&self.planes, k, self.tol);
        let mut parts = [None, None];
        for ((slot, half), code) in parts.iter_mut().zip(halves).zip([1, 2]) {
            let Some(poly) = half else { continue };
            let bucket = self.by_planes.entry(poly.plane_ids().to_vec()).or_default();
            let same = bucket
                .iter()
                .copied()
                .find(|&q| self.polys[q as usize].same_vertices(&poly, self.tol));
            if let Some(q) = same {
                *slot = Some(q);
                continue;
            }
            bucket.push(self.polys.len() as PolyId);
            // The parent's row with its straddles (both bits set) unknown,
            // and the cut's side.
            let parent = p as usize * self.stride;
            for j in parent..parent + self.stride {
                let byte = self.sides[j];
                let both = byte & (byte >> 1) & 0x55;
                self.sides.push(byte & !(both | both << 1));
            }
            let at = self.sides.len() - self.stride + k / 4;
            self.sides[at] = self.sides[at] & !(3 << (2 * (k % 4))) | code << (2 * (k % 4));
            *slot = Some(self.push(poly));
        }
        self.clips.insert((p, k as u32), parts);
        parts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_pieces_from_different_cut_orders_share_an_id() {
        // The square [0, 2]^2 cut by x <= 1 then y <= 1, and in the other
        // order: the same unit square, one polytope.
        let mut planes = PlaneTable::new(2, 2.0);
        let kx = planes.intern(&[1.0, 0.0], 1.0).plane;
        let ky = planes.intern(&[0.0, 1.0], 1.0).plane;
        let square = Polytope::from_box(&mut planes, &[0.0; 2], &[2.0; 2]);
        let mut store = PolyStore::new(planes, 2, 1e-9, TreeBudget::default());
        let p = store.insert(square);
        let parts = store.clip(p, kx);
        let [px, _] = parts;
        let [pxy, _] = store.clip(px.expect("x half"), ky);
        let [py, _] = store.clip(p, ky);
        let [pyx, _] = store.clip(py.expect("y half"), kx);
        assert_eq!(pxy.expect("quarter"), pyx.expect("quarter"));
        assert_ne!(px, py);
        // The quarter lies below both cuts, as inherited and as computed.
        let q = pxy.expect("quarter");
        assert_eq!(store.side(q, kx), Side::Below);
        assert_eq!(store.side(q, ky), Side::Below);
        // A cached clip returns the same parts.
        assert_eq!(store.clip(p, kx), parts);
    }
}
