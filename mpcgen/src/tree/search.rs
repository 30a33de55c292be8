//! The choice of split planes: a greedy ranking, the depth of the greedy
//! subtree it builds, and a bounded search for a shallower tree.
//!
//! Everything here is a function of a set of pieces (regions clipped to a
//! cell), so answers are remembered per set, named by its polytope ids in
//! (label, region) order (a set holds one piece per region, and the store
//! gives equal polytopes one id, so the sets that different split orders
//! reach coincide).
//!
//! * **Ranking** (`Labels`): a candidate is a region-facet plane that puts
//!   some piece strictly on each side and is either a facet of one of the
//!   pieces or leaves fewer labels on each side than the node has (any
//!   plane, as in TJB, gains coupled_masses a level over facets only; the
//!   label condition keeps planes that only nick a piece from making
//!   paths long);
//!   candidates are ranked by (max labels per side, labels on both sides,
//!   max pieces per side, plane id), lower first.
//! * **Greedy**: split on the best-ranked candidate; its subtree's depth is
//!   the set's *estimate*.
//! * **Deep search** ([`Search::solve`]): an AND-OR search for a tree of
//!   depth at most `d`. At a node it splits on the [`DEEP_SCAN`] best
//!   candidates (those whose sides can still hold their labels in a
//!   subtree of depth `d - 1`); a candidate whose two greedy subtrees fit
//!   ends the search there, else the `width` most promising (by the
//!   children's estimates) are searched recursively, the harder child
//!   first. Proven bounds (`⌈log2 labels⌉` below, the best tree found
//!   above) and width-limited failures are remembered, and a budget (a
//!   multiple of the greedy tree's work, in pieces split) bounds the whole
//!   search.

use std::rc::Rc;

use super::store::{IdMap, PolyId, PolyStore};
use super::MAX_DEPTH;
use crate::geometry::Side;

/// Candidates split and estimated per deep-search node. With the pieces'
/// facets as the only candidates, 4 (width 2) found coupled_masses'
/// depth-10 tree in 22 trial splits, 8 only with width 3 and 30x the
/// trials (each trial costs two greedy subtrees).
pub(super) const DEEP_SCAN: usize = 4;

/// Above this many region-facet planes a node ranks only its pieces' own
/// facets (see [`Search::rank`]): every plane's side for every piece costs
/// planes × vertices per piece, which on a six-state partition (3658
/// planes, 85 vertices a piece) made the greedy tree alone take 17 s (5.6 s
/// with own facets). The shipped specs have at most 256 planes.
pub(super) const RANK_ALL_PLANES: usize = 1024;

/// A region clipped to a cell.
#[derive(Debug, Clone, Copy)]
pub(super) struct Piece {
    /// The region's law.
    pub label: usize,
    /// The region (lower index wins an overlap).
    pub region: usize,
    /// The clipped polytope.
    pub poly: PolyId,
}

/// A ranked candidate: the plane and the most labels on one side.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    plane: u32,
    labels: u32,
}

/// The greedy subtree of a piece set.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Greedy {
    /// Its depth.
    pub depth: usize,
    /// Its work: the pieces ranked and split, summed over its nodes (the
    /// unit of the deep search's budget).
    pub work: usize,
}

/// What is known about one piece set.
#[derive(Debug, Clone, Default)]
struct SetInfo {
    /// The [`DEEP_SCAN`] best candidates.
    ranked: Option<Rc<[Candidate]>>,
    /// Depth of the greedy subtree and its work (see [`Greedy`]).
    estimate: Option<Greedy>,
    /// No tree shallower than this exists (the label count's bound).
    lo: usize,
    /// The shallowest tree found by the deep search and its first plane
    /// (`None` until the search improves on the greedy tree).
    found: Option<(usize, usize)>,
    /// (depth, width) of a width-limited search that found no tree.
    failed: (usize, usize),
}

/// Outcome of a bounded deep search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Found {
    /// A tree within the depth exists (and its planes are remembered).
    Yes,
    /// None exists among the candidates the width allows.
    No,
    /// The budget ran out first.
    Unknown,
}

/// The polytopes and what is known about piece sets.
pub(super) struct Search {
    /// The polytopes of all pieces.
    pub store: PolyStore,
    /// Number of labels (laws): labels are `0..n_labels`.
    n_labels: usize,
    sets: IdMap<Vec<PolyId>, SetInfo>,
    /// Rank only the pieces' own facets ([`RANK_ALL_PLANES`]).
    own_facets: bool,
}

impl Search {
    /// An empty search over the polytopes of `store`; `own_facets` ranks
    /// only the pieces' own facet planes at every node.
    pub fn new(store: PolyStore, n_labels: usize, own_facets: bool) -> Self {
        Search {
            store,
            n_labels: n_labels.max(1),
            sets: IdMap::default(),
            own_facets,
        }
    }

    /// Number of distinct labels among `pieces`.
    pub fn distinct_labels(&self, pieces: &[Piece]) -> usize {
        let mut seen = vec![false; self.n_labels];
        let mut count = 0;
        for p in pieces {
            if !seen[p.label] {
                seen[p.label] = true;
                count += 1;
            }
        }
        count
    }

    /// The name of a piece set: its polytope ids in piece order. Sets are
    /// sorted by (label, region) and hold one piece per region (a cell meets
    /// a convex region in one convex piece), so equal sets have equal keys.
    fn key(pieces: &[Piece]) -> Vec<PolyId> {
        pieces.iter().map(|p| p.poly).collect()
    }

    fn info(&mut self, key: &[PolyId]) -> &mut SetInfo {
        if !self.sets.contains_key(key) {
            self.sets.insert(key.to_vec(), SetInfo::default());
        }
        self.sets.get_mut(key).expect("inserted above")
    }

    /// The pieces below and above `plane`, straddlers clipped into both
    /// (order kept, so sets stay sorted by label).
    pub fn split(&mut self, pieces: &[Piece], plane: usize) -> (Vec<Piece>, Vec<Piece>) {
        let mut below = Vec::new();
        let mut above = Vec::new();
        for p in pieces {
            match self.store.side(p.poly, plane) {
                Side::Below => below.push(*p),
                Side::Above => above.push(*p),
                Side::Straddle => {
                    let [b, a] = self.store.clip(p.poly, plane);
                    if let Some(poly) = b {
                        below.push(Piece { poly, ..*p });
                    }
                    if let Some(poly) = a {
                        above.push(Piece { poly, ..*p });
                    }
                }
            }
        }
        (below, above)
    }

    /// The [`DEEP_SCAN`] best candidates of `pieces` (sorted by label, as
    /// all sets are), best first.
    fn rank(&mut self, pieces: &[Piece]) -> Vec<Candidate> {
        if self.own_facets {
            return self.rank_own_facets(pieces);
        }
        let nf = self.store.n_facet();
        let stride = nf.div_ceil(4);
        // Per plane: pieces below and above, labels below and above,
        // counting a piece on each half it meets. Pieces come label by
        // label; a label meets a half when one of its pieces does (the OR
        // of their side codes, taken four planes to a byte).
        let (mut pb, mut pa) = (vec![0u32; 4 * stride], vec![0u32; 4 * stride]);
        let (mut lb, mut la) = (vec![0u32; 4 * stride], vec![0u32; 4 * stride]);
        let mut meets = vec![0u8; stride];
        let unpack = |bytes: &[u8], below: &mut [u32], above: &mut [u32]| {
            for ((byte, b), a) in bytes
                .iter()
                .zip(below.chunks_exact_mut(4))
                .zip(above.chunks_exact_mut(4))
            {
                for j in 0..4 {
                    let code = byte >> (2 * j) & 3;
                    b[j] += u32::from(code & 1);
                    a[j] += u32::from(code >> 1);
                }
            }
        };
        for (i, piece) in pieces.iter().enumerate() {
            // Past the budget (or the deadline) the tree is discarded: no
            // more side rows (at the root of a large partition they are
            // most of a tenth of a second).
            if self.store.stopped().is_some() {
                return Vec::new();
            }
            let row = self.store.full_row(piece.poly);
            for (m, byte) in meets.iter_mut().zip(row) {
                *m |= byte;
            }
            unpack(row, &mut pb, &mut pa);
            if pieces.get(i + 1).is_none_or(|q| q.label != piece.label) {
                unpack(&meets, &mut lb, &mut la);
                meets.fill(0);
            }
        }
        // A facet of a piece is always a candidate; any other plane only
        // when it leaves fewer labels on each side than the node has.
        let mut facet = vec![false; nf];
        for p in pieces {
            for &k in self.store.plane_ids(p.poly) {
                if let Some(f) = facet.get_mut(k as usize) {
                    *f = true;
                }
            }
        }
        let labels = self.distinct_labels(pieces) as u32;
        let scores: Vec<[u32; 4]> = (0..nf)
            .filter(|&k| pb[k] > 0 && pa[k] > 0)
            .filter(|&k| facet[k] || lb[k].max(la[k]) < labels)
            .map(|k| [lb[k].max(la[k]), lb[k] + la[k], pb[k].max(pa[k]), k as u32])
            .collect();
        best_candidates(scores)
    }

    /// [`Search::rank`] over the pieces' own facet planes only (see
    /// [`RANK_ALL_PLANES`]): the sides of each piece for those planes, not
    /// for every plane of the partition.
    fn rank_own_facets(&mut self, pieces: &[Piece]) -> Vec<Candidate> {
        let nf = self.store.n_facet();
        let mut planes: Vec<u32> = pieces
            .iter()
            .flat_map(|p| self.store.plane_ids(p.poly).iter().copied())
            .filter(|&k| (k as usize) < nf)
            .collect();
        planes.sort_unstable();
        planes.dedup();
        let mut scores: Vec<[u32; 4]> = Vec::with_capacity(planes.len());
        for &k in &planes {
            // Pieces and labels below and above (a straddler on both), the
            // pieces coming label by label.
            let [mut pb, mut pa, mut lb, mut la] = [0u32; 4];
            let mut meets = 0u8;
            for (i, piece) in pieces.iter().enumerate() {
                let code = self.store.code(piece.poly, k as usize);
                pb += u32::from(code & 1);
                pa += u32::from(code >> 1);
                meets |= code;
                if pieces.get(i + 1).is_none_or(|q| q.label != piece.label) {
                    lb += u32::from(meets & 1);
                    la += u32::from(meets >> 1);
                    meets = 0;
                }
            }
            if pb > 0 && pa > 0 {
                scores.push([lb.max(la), lb + la, pb.max(pa), k]);
            }
        }
        best_candidates(scores)
    }

    /// The ranked candidates of `pieces` (remembered per set).
    fn ranked(&mut self, key: &[PolyId], pieces: &[Piece]) -> Rc<[Candidate]> {
        if let Some(r) = &self.info(key).ranked {
            return Rc::clone(r);
        }
        let r: Rc<[Candidate]> = self.rank(pieces).into();
        self.info(key).ranked = Some(Rc::clone(&r));
        r
    }

    /// Depth of the greedy subtree of `pieces`, without storing it
    /// (remembered per set). It terminates as the tree does: a plane once
    /// split on is no candidate below it; [`MAX_DEPTH`] only stops a
    /// runaway on a defective partition, as in the tree.
    pub fn estimate(&mut self, pieces: &[Piece]) -> usize {
        self.greedy(pieces).depth
    }

    /// The greedy subtree of `pieces` (see [`Self::estimate`]).
    pub fn greedy(&mut self, pieces: &[Piece]) -> Greedy {
        self.greedy_at(pieces, 0)
    }

    fn greedy_at(&mut self, pieces: &[Piece], depth: usize) -> Greedy {
        if self.distinct_labels(pieces) <= 1 || depth >= MAX_DEPTH || self.store.stopped().is_some()
        {
            return Greedy::default();
        }
        let key = Self::key(pieces);
        if let Some(g) = self.info(&key).estimate {
            return g;
        }
        let g = match self.ranked(&key, pieces).first() {
            None => Greedy::default(),
            Some(c) => {
                let (below, above) = self.split(pieces, c.plane as usize);
                let b = self.greedy_at(&below, depth + 1);
                let a = self.greedy_at(&above, depth + 1);
                Greedy {
                    depth: 1 + b.depth.max(a.depth),
                    work: pieces.len() + b.work + a.work,
                }
            }
        };
        self.info(&key).estimate = Some(g);
        g
    }

    /// The plane to split `pieces` on: the deep search's, where it found a
    /// tree shallower than the greedy one, else the greedy choice. `None`
    /// when no candidate separates the pieces.
    pub fn plane(&mut self, pieces: &[Piece]) -> Option<usize> {
        let key = Self::key(pieces);
        if let Some((_, plane)) = self.info(&key).found {
            return Some(plane);
        }
        self.ranked(&key, pieces).first().map(|c| c.plane as usize)
    }

    /// Whether a tree of depth at most `d` exists for `pieces`, searching
    /// `width` candidates per node (see the module doc); `budget` is what
    /// is left of the work allowed, charged the node's piece count per
    /// trial split.
    pub fn solve(&mut self, pieces: &[Piece], d: usize, width: usize, budget: &mut usize) -> Found {
        if self.store.stopped().is_some() {
            return Found::Unknown;
        }
        let labels = self.distinct_labels(pieces);
        if labels <= 1 {
            return Found::Yes;
        }
        let key = Self::key(pieces);
        let hi = match self.info(&key).found {
            Some((depth, _)) => depth,
            None => self.estimate(pieces),
        };
        let info = self.info(&key);
        info.lo = info.lo.max(ceil_log2(labels));
        if d >= hi {
            return Found::Yes;
        }
        if d < info.lo || (d <= info.failed.0 && width <= info.failed.1) {
            return Found::No;
        }
        let need = 1u32 << (d - 1).min(31);
        let mut trials = Vec::new();
        for (rank, c) in self.ranked(&key, pieces).iter().enumerate() {
            // Ranked by most labels per side first: the rest hold more.
            if c.labels > need {
                break;
            }
            if *budget < pieces.len() {
                return Found::Unknown;
            }
            *budget -= pieces.len();
            let (below, above) = self.split(pieces, c.plane as usize);
            let (eb, ea) = (self.estimate(&below), self.estimate(&above));
            if eb.max(ea) < d {
                // Both greedy subtrees already fit.
                self.info(&key).found = Some((d, c.plane as usize));
                return Found::Yes;
            }
            // The harder child first: it is the likelier to fail.
            let (first, second) = if ea > eb {
                (above, below)
            } else {
                (below, above)
            };
            trials.push(([eb.max(ea), eb + ea, rank], c.plane as usize, first, second));
        }
        trials.sort_by_key(|t| t.0);
        let mut complete = true;
        for (_, plane, first, second) in trials.into_iter().take(width) {
            let r1 = self.solve(&first, d - 1, width, budget);
            if r1 == Found::No {
                continue;
            }
            let r2 = self.solve(&second, d - 1, width, budget);
            if r1 == Found::Yes && r2 == Found::Yes {
                self.info(&key).found = Some((d, plane));
                return Found::Yes;
            }
            if r1 == Found::Unknown || r2 == Found::Unknown {
                complete = false;
            }
        }
        if !complete {
            return Found::Unknown;
        }
        self.info(&key).failed = (d, width);
        Found::No
    }
}

/// The [`DEEP_SCAN`] best of the scored planes `[max labels per side,
/// labels on both sides, max pieces per side, plane]`, best (least) first.
fn best_candidates(mut scores: Vec<[u32; 4]>) -> Vec<Candidate> {
    if scores.len() > DEEP_SCAN {
        scores.select_nth_unstable(DEEP_SCAN);
        scores.truncate(DEEP_SCAN);
    }
    scores.sort_unstable();
    scores
        .iter()
        .map(|s| Candidate {
            plane: s[3],
            labels: s[0],
        })
        .collect()
}

/// `⌈log2 v⌉`: the depth that `v` leaves need.
pub(super) fn ceil_log2(v: usize) -> usize {
    v.next_power_of_two().trailing_zeros() as usize
}
