//! Interned piece polytopes with their sides and clips cached.
//!
//! The split search asks the same questions many times: which side of plane
//! `k` a piece lies on, and what the two halves of a straddling piece are.
//! Every polytope made by the construction is stored once and named by a
//! [`PolyId`]; its side with respect to each region-facet plane is computed
//! at most once (and inherited from the polytope it was clipped from where
//! the answer cannot change), and each clip is computed at most once.

use std::collections::HashMap;

use super::planes::PlaneTable;
use super::polytope::{Polytope, Side};

/// Index of a polytope in a [`PolyStore`].
pub(crate) type PolyId = u32;

/// Side codes in [`PolyStore::sides`]; `UNKNOWN` is not yet computed.
const UNKNOWN: u8 = 0;
const BELOW: u8 = 1;
const ABOVE: u8 = 2;
const STRADDLE: u8 = 3;

fn encode(side: Side) -> u8 {
    match side {
        Side::Below => BELOW,
        Side::Above => ABOVE,
        Side::Straddle => STRADDLE,
    }
}

fn decode(code: u8) -> Side {
    match code {
        BELOW => Side::Below,
        ABOVE => Side::Above,
        _ => Side::Straddle,
    }
}

/// The polytopes of the construction and what is known about them.
pub(crate) struct PolyStore {
    /// The hyperplane table (region facets first, then box facets).
    pub planes: PlaneTable,
    /// Region-facet planes are `0..n_facet`: the only split candidates.
    n_facet: usize,
    /// Side tolerance (absolute, [`super::SIDE_TOL`] times the box scale).
    tol: f64,
    polys: Vec<Polytope>,
    /// `polys × n_facet` side codes.
    sides: Vec<u8>,
    /// Per polytope, the sorted region-facet planes active at a vertex.
    active: Vec<Vec<u32>>,
    /// `(polytope, plane)` to its parts below and above the plane.
    clips: HashMap<(PolyId, u32), [Option<PolyId>; 2]>,
}

impl PolyStore {
    /// An empty store over `planes`, whose first `n_facet` rows are region
    /// facets.
    pub fn new(planes: PlaneTable, n_facet: usize, tol: f64) -> Self {
        PolyStore {
            planes,
            n_facet,
            tol,
            polys: Vec::new(),
            sides: Vec::new(),
            active: Vec::new(),
            clips: HashMap::new(),
        }
    }

    /// The side tolerance.
    pub fn tol(&self) -> f64 {
        self.tol
    }

    /// Stores `poly` with nothing known about its sides.
    pub fn insert(&mut self, poly: Polytope) -> PolyId {
        let id = self.push(poly);
        self.sides.resize(self.sides.len() + self.n_facet, UNKNOWN);
        id
    }

    fn push(&mut self, poly: Polytope) -> PolyId {
        let n_facet = self.n_facet as u32;
        let mut active: Vec<u32> = (0..poly.len())
            .flat_map(|i| poly.active(i).iter().copied())
            .filter(|k| *k < n_facet)
            .collect();
        active.sort_unstable();
        active.dedup();
        self.active.push(active);
        self.polys.push(poly);
        (self.polys.len() - 1) as PolyId
    }

    /// The region-facet planes active at some vertex of `p`, sorted.
    pub fn active(&self, p: PolyId) -> &[u32] {
        &self.active[p as usize]
    }

    /// Side of `p` with respect to region-facet plane `k`.
    pub fn side(&mut self, p: PolyId, k: usize) -> Side {
        let at = p as usize * self.n_facet + k;
        if self.sides[at] == UNKNOWN {
            self.sides[at] = encode(self.polys[p as usize].side(&self.planes, k, self.tol));
        }
        decode(self.sides[at])
    }

    /// The parts of `p` below and above region-facet plane `k` (`None` when
    /// empty or thinner than the tolerance).
    pub fn clip(&mut self, p: PolyId, k: usize) -> [Option<PolyId>; 2] {
        if let Some(parts) = self.clips.get(&(p, k as u32)) {
            return *parts;
        }
        let halves = self.polys[p as usize].split(&self.planes, k, self.tol);
        let mut parts = [None, None];
        for ((slot, half), code) in parts.iter_mut().zip(halves).zip([BELOW, ABOVE]) {
            let Some(poly) = half else { continue };
            let id = self.push(poly);
            // A part is a subset of `p`: where `p` lies on one side, so does
            // the part (its vertices are convex combinations of p's).
            let row = p as usize * self.n_facet;
            for j in 0..self.n_facet {
                let code = self.sides[row + j];
                self.sides
                    .push(if code == STRADDLE { UNKNOWN } else { code });
            }
            self.sides[id as usize * self.n_facet + k] = code;
            *slot = Some(id);
        }
        self.clips.insert((p, k as u32), parts);
        parts
    }
}
