//! Tree construction: pieces, feasible-set facets, balanced splits.

use std::collections::{BTreeMap, HashMap};
use std::rc::Rc;

use super::planes::{FacetRef, PlaneTable};
use super::polytope::{Polytope, Side, SIDE_TOL};
use super::store::{PolyId, PolyStore};
use super::{Child, Leaf, Node, SearchTree, TreeStats, MAX_DEPTH};

/// One region's halfspaces `a_i·x <= b_i` (unit rows, box excluded).
#[derive(Debug, Clone, Copy)]
pub struct RegionInput<'a> {
    /// `rows × n`, row-major.
    pub a: &'a [f64],
    /// `rows`.
    pub b: &'a [f64],
    /// The region's law (index into the deduplicated law table).
    pub law: usize,
}

/// A region clipped to a cell.
#[derive(Debug, Clone, Copy)]
struct Piece {
    /// The region's law.
    label: usize,
    /// The region (lower index wins an overlap).
    region: usize,
    /// The clipped polytope.
    poly: PolyId,
}

/// What the builders of all criteria share: the polytopes and the answers
/// that depend only on a set of pieces (each piece set is named by its
/// sorted polytope ids: a polytope belongs to one region).
struct Search {
    store: PolyStore,
    n_labels: usize,
    /// Region-facet planes in `Labels` rank order, per piece set.
    ranked: HashMap<Vec<PolyId>, Rc<[u32]>>,
    /// Depth of the greedy `Labels` subtree, per piece set.
    estimates: HashMap<Vec<PolyId>, usize>,
}

struct Builder<'s> {
    search: &'s mut Search,
    criterion: Criterion,
    /// Facets of the feasible set `K` (the region's side as in a facet).
    feasible_facets: &'s [FacetRef],
    nodes: Vec<Node>,
    leaves: BTreeMap<Leaf, usize>,
    depth: usize,
    stats: TreeStats,
}

/// A finished tree of one criterion.
struct Built {
    nodes: Vec<Node>,
    leaves: BTreeMap<Leaf, usize>,
    root: Child,
    depth: usize,
    stats: TreeStats,
}

/// Builds the search tree of a partition of the box `x_min <= x <= x_max`
/// into `regions`, whose laws index a table of `n_laws` unique laws.
pub fn build_tree(
    x_min: &[f64],
    x_max: &[f64],
    regions: &[RegionInput<'_>],
    n_laws: usize,
) -> SearchTree {
    let n = x_min.len();
    let scale = x_min
        .iter()
        .chain(x_max)
        .fold(1.0_f64, |m, v| m.max(v.abs()));
    let tol = SIDE_TOL * scale;
    let mut planes = PlaneTable::new(n, scale);
    let region_facets: Vec<Vec<FacetRef>> = regions
        .iter()
        .map(|r| {
            r.b.iter()
                .enumerate()
                .map(|(i, b)| planes.intern(&r.a[i * n..(i + 1) * n], *b))
                .collect()
        })
        .collect();
    let n_facet_planes = planes.len();
    let mut lower = Vec::with_capacity(n);
    let mut upper = Vec::with_capacity(n);
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        upper.push(planes.intern(&e, x_max[j]).plane);
        e[j] = -1.0;
        lower.push(planes.intern(&e, -x_min[j]).plane);
    }
    let boxed = Polytope::from_box(x_min, x_max, &lower, &upper);
    let mut stats = TreeStats::default();

    let mut search = Search {
        store: PolyStore::new(planes, n_facet_planes, tol),
        n_labels: n_laws.max(1),
        ranked: HashMap::new(),
        estimates: HashMap::new(),
    };
    let mut pieces = Vec::new();
    for (r, (input, facets)) in regions.iter().zip(&region_facets).enumerate() {
        let mut poly = Some(boxed.clone());
        for f in facets {
            poly = poly.and_then(|p| p.clip(&search.store.planes, f.plane, f.flip, tol));
        }
        match poly {
            Some(poly) => pieces.push(Piece {
                label: input.law,
                region: r,
                poly: search.store.insert(poly),
            }),
            None => stats.empty_regions += 1,
        }
    }

    // Facets of K: oriented planes that no region uses the other way round.
    let mut orientations = vec![[false; 2]; n_facet_planes];
    for f in region_facets.iter().flatten() {
        orientations[f.plane][usize::from(f.flip)] = true;
    }
    let feasible_facets: Vec<FacetRef> = orientations
        .iter()
        .enumerate()
        .filter_map(|(plane, o)| match o {
            [true, false] => Some(FacetRef { plane, flip: false }),
            [false, true] => Some(FacetRef { plane, flip: true }),
            _ => None,
        })
        .collect();
    stats.feasible_set_facets = feasible_facets.len();

    // Greedy splitting is a heuristic: build with each split criterion and
    // keep the shallowest tree (then the smallest, then the first in
    // CRITERIA order), as the goals are on depth.
    let mut best: Option<Built> = None;
    for criterion in CRITERIA {
        let mut b = Builder {
            search: &mut search,
            criterion,
            feasible_facets: &feasible_facets,
            nodes: Vec::new(),
            leaves: BTreeMap::new(),
            depth: 0,
            stats: stats.clone(),
        };
        let root = b.build(pieces.clone(), Some(boxed.clone()), 0);
        let built = Built {
            nodes: b.nodes,
            leaves: b.leaves,
            root,
            depth: b.depth,
            stats: b.stats,
        };
        let size = |b: &Built| (b.depth, b.nodes.len() + b.leaves.len());
        if best.as_ref().is_none_or(|b| size(&built) < size(b)) {
            best = Some(built);
        }
    }
    let b = best.expect("CRITERIA is not empty");
    let mut leaves: Vec<(usize, Leaf)> = b.leaves.into_iter().map(|(l, i)| (i, l)).collect();
    leaves.sort_by_key(|(i, _)| *i);
    let planes = &search.store.planes;
    SearchTree {
        plane_a: planes.a[..n_facet_planes * n].to_vec(),
        plane_b: planes.b[..n_facet_planes].to_vec(),
        region_facets,
        nodes: b.nodes,
        leaves: leaves.into_iter().map(|(_, l)| l).collect(),
        root: b.root,
        depth: b.depth,
        stats: b.stats,
    }
}

/// Split criteria tried (see [`Search::scores`]).
const CRITERIA: [Criterion; 5] = [
    Criterion::Lookahead,
    Criterion::Labels,
    Criterion::Pieces,
    Criterion::LabelSum,
    Criterion::LabelLog,
];

/// How candidate splits are ranked (lexicographically, lower is better).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Criterion {
    /// (max labels per side, labels on both sides, max pieces per side):
    /// balance the leaves that matter.
    Labels,
    /// (max pieces per side, pieces on both sides): TJB's balance of regions.
    Pieces,
    /// (labels on both sides, max labels per side): fewest straddled labels.
    LabelSum,
    /// (⌈log2 max labels⌉, labels on both sides): the depth lower bound.
    LabelLog,
    /// Lookahead: of the best candidates by `Labels`, the one whose greedy
    /// subtrees are shallowest.
    Lookahead,
}

/// Lookahead is used on nodes with at most this many pieces: near the root
/// of a large partition each trial split costs a full candidate ranking
/// per child, and there the greedy ranking is already balanced.
const LOOKAHEAD_PIECES: usize = 150;

/// Nodes with at most this many pieces get a bounded exhaustive search for
/// a shallower subtree than the greedy one.
const SEARCH_PIECES: usize = 40;

/// Trial splits per search: bounds the search at well under a second.
const SEARCH_BUDGET: usize = 500;

/// Candidates tried by the lookahead: enough to escape the greedy choice's
/// common traps (a balanced split that straddles many labels), few enough to
/// keep the build at a few seconds.
const LOOKAHEAD_WIDTH: usize = 6;

impl Search {
    fn distinct_labels(&self, pieces: &[Piece]) -> usize {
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

    /// The name of a piece set: its sorted polytope ids.
    fn key(pieces: &[Piece]) -> Vec<PolyId> {
        let mut key: Vec<PolyId> = pieces.iter().map(|p| p.poly).collect();
        key.sort_unstable();
        key
    }

    /// The pieces below and above `plane`, straddlers clipped into both.
    fn split(&mut self, pieces: &[Piece], plane: usize) -> (Vec<Piece>, Vec<Piece>) {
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

    /// Candidate planes (region facets active at some vertex of the pieces)
    /// that put some piece strictly on each side, best first by `criterion`;
    /// each entry's last element is the plane.
    fn scores(&mut self, pieces: &[Piece], criterion: Criterion) -> Vec<[usize; 4]> {
        let mut candidates: Vec<u32> = pieces
            .iter()
            .flat_map(|p| self.store.active(p.poly).iter().copied())
            .collect();
        candidates.sort_unstable();
        candidates.dedup();
        let mut stamp_below = vec![usize::MAX; self.n_labels];
        let mut stamp_above = vec![usize::MAX; self.n_labels];
        let mut ranked = Vec::new();
        for k in candidates {
            let k = k as usize;
            let (mut lb, mut la, mut pb, mut pa) = (0, 0, 0, 0);
            for p in pieces {
                let side = self.store.side(p.poly, k);
                let l = p.label;
                if side != Side::Above {
                    pb += 1;
                    if stamp_below[l] != k {
                        stamp_below[l] = k;
                        lb += 1;
                    }
                }
                if side != Side::Below {
                    pa += 1;
                    if stamp_above[l] != k {
                        stamp_above[l] = k;
                        la += 1;
                    }
                }
            }
            if pb == 0 || pa == 0 {
                continue;
            }
            let score = match criterion {
                Criterion::Labels | Criterion::Lookahead => [lb.max(la), lb + la, pb.max(pa), k],
                Criterion::Pieces => [pb.max(pa), pb + pa, lb.max(la), k],
                Criterion::LabelSum => [lb + la, lb.max(la), pb.max(pa), k],
                Criterion::LabelLog => [ceil_log2(lb.max(la)), lb + la, pb.max(pa), k],
            };
            ranked.push(score);
        }
        ranked.sort_unstable();
        ranked
    }

    /// The candidate planes in `Labels` rank order (remembered per set).
    fn ranked(&mut self, pieces: &[Piece]) -> Rc<[u32]> {
        let key = Self::key(pieces);
        if let Some(r) = self.ranked.get(&key) {
            return Rc::clone(r);
        }
        let r: Rc<[u32]> = self
            .scores(pieces, Criterion::Labels)
            .iter()
            .map(|s| s[3] as u32)
            .collect();
        self.ranked.insert(key, Rc::clone(&r));
        r
    }

    /// Depth of the greedy (`Labels`) subtree of `pieces`, without storing
    /// it (remembered per set). It terminates as the tree does: a plane once
    /// split on is no candidate below it.
    fn estimate(&mut self, pieces: &[Piece]) -> usize {
        if self.distinct_labels(pieces) <= 1 {
            return 0;
        }
        let key = Self::key(pieces);
        if let Some(d) = self.estimates.get(&key) {
            return *d;
        }
        let d = match self.ranked(pieces).first() {
            None => 0,
            Some(&plane) => {
                let (below, above) = self.split(pieces, plane as usize);
                1 + self.estimate(&below).max(self.estimate(&above))
            }
        };
        self.estimates.insert(key, d);
        d
    }

    /// Whether a tree of depth at most `d` exists for `pieces`, trying the
    /// candidates in `Labels` rank order; `budget` bounds the trial splits.
    /// Returns the first plane of such a tree (`Some(None)` for a leaf).
    fn feasible(
        &mut self,
        pieces: &[Piece],
        d: usize,
        budget: &mut usize,
    ) -> Option<Option<usize>> {
        let labels = self.distinct_labels(pieces);
        if labels <= 1 {
            return Some(None);
        }
        if d == 0 || (1usize << d.min(63)) < labels || *budget == 0 {
            return None;
        }
        for &plane in self.ranked(pieces).iter() {
            if *budget == 0 {
                return None;
            }
            *budget -= 1;
            let (below, above) = self.split(pieces, plane as usize);
            if self.feasible(&below, d - 1, budget).is_some()
                && self.feasible(&above, d - 1, budget).is_some()
            {
                return Some(Some(plane as usize));
            }
        }
        None
    }
}

impl Builder<'_> {
    /// The subtree of a cell (`None` when thinner than the tolerance) and the
    /// pieces that meet it.
    fn build(&mut self, pieces: Vec<Piece>, cell: Option<Polytope>, depth: usize) -> Child {
        self.depth = self.depth.max(depth);
        if self.search.distinct_labels(&pieces) <= 1 {
            return self.leaf(&pieces, cell.as_ref(), false);
        }
        if depth >= MAX_DEPTH {
            self.stats.resolved_overlaps += 1;
            return self.leaf(&pieces, cell.as_ref(), true);
        }
        let Some(plane) = self.best_split(&pieces) else {
            self.stats.resolved_overlaps += 1;
            return self.leaf(&pieces, cell.as_ref(), true);
        };
        let (below, above) = self.search.split(&pieces, plane);
        let (cell_below, cell_above) = match &cell {
            Some(c) => {
                let (planes, tol) = (&self.search.store.planes, self.search.store.tol());
                (
                    c.clip(planes, plane, false, tol),
                    c.clip(planes, plane, true, tol),
                )
            }
            None => (None, None),
        };
        let id = self.nodes.len();
        self.nodes.push(Node {
            plane,
            below: Child::Leaf(0),
            above: Child::Leaf(0),
        });
        let below = self.build(below, cell_below, depth + 1);
        let above = self.build(above, cell_above, depth + 1);
        self.nodes[id].below = below;
        self.nodes[id].above = above;
        Child::Node(id)
    }

    /// The split to make: the best-ranked candidate, or with
    /// [`Criterion::Lookahead`] (on nodes of at most [`LOOKAHEAD_PIECES`]
    /// pieces) the one of the [`LOOKAHEAD_WIDTH`] best by labels whose
    /// children have the shallowest greedy subtrees.
    fn best_split(&mut self, pieces: &[Piece]) -> Option<usize> {
        let search = &mut *self.search;
        match self.criterion {
            Criterion::Lookahead if pieces.len() <= LOOKAHEAD_PIECES => {}
            Criterion::Lookahead | Criterion::Labels => {
                return search.ranked(pieces).first().map(|&k| k as usize)
            }
            c => return search.scores(pieces, c).first().map(|s| s[3]),
        }
        if pieces.len() <= SEARCH_PIECES {
            // Small node: the shallowest tree that a bounded search finds.
            let mut d = search.estimate(pieces);
            let mut plane = None;
            while d > 0 {
                let mut budget = SEARCH_BUDGET;
                match search.feasible(pieces, d - 1, &mut budget) {
                    Some(Some(p)) => {
                        plane = Some(p);
                        d -= 1;
                    }
                    _ => break,
                }
            }
            if plane.is_some() {
                return plane;
            }
        }
        let ranked = search.ranked(pieces);
        let mut best: Option<([usize; 3], usize)> = None;
        for (rank, &plane) in ranked.iter().take(LOOKAHEAD_WIDTH).enumerate() {
            let (below, above) = search.split(pieces, plane as usize);
            let (eb, ea) = (search.estimate(&below), search.estimate(&above));
            let key = [eb.max(ea), eb + ea, rank];
            if best.is_none_or(|(b, _)| key < b) {
                best = Some((key, plane as usize));
            }
        }
        best.map(|(_, plane)| plane)
    }

    /// A leaf of the pieces' label; with `resolve`, the label of the
    /// highest-priority piece (the pieces carry several labels). Its guards
    /// are the facets of `K` that the cell does not lie inside of; a cell
    /// that no piece meets is outside `K` (no law).
    fn leaf(&mut self, pieces: &[Piece], cell: Option<&Polytope>, resolve: bool) -> Child {
        let label = if resolve {
            pieces.iter().min_by_key(|p| p.region).map(|p| p.label)
        } else {
            pieces.first().map(|p| p.label)
        };
        let mut regions: Vec<usize> = pieces
            .iter()
            .filter(|p| Some(p.label) == label)
            .map(|p| p.region)
            .collect();
        regions.sort_unstable();
        regions.dedup();
        let (planes, tol) = (&self.search.store.planes, self.search.store.tol());
        let guards = match (label, cell) {
            (Some(_), Some(cell)) => self
                .feasible_facets
                .iter()
                .filter(|f| {
                    let inside = if f.flip { Side::Above } else { Side::Below };
                    cell.side(planes, f.plane, tol) != inside
                })
                .copied()
                .collect(),
            (Some(_), None) => self.feasible_facets.to_vec(),
            (None, _) => Vec::new(),
        };
        let leaf = Leaf {
            law: label,
            regions,
            guards,
        };
        let next = self.leaves.len();
        Child::Leaf(*self.leaves.entry(leaf).or_insert(next))
    }
}

fn ceil_log2(v: usize) -> usize {
    v.next_power_of_two().trailing_zeros() as usize
}
