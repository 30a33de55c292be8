//! Tree construction: pieces, feasible-set facets, balanced splits.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::planes::{FacetRef, PlaneTable};
use super::polytope::{Polytope, Side, SIDE_TOL};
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
#[derive(Debug, Clone)]
struct Piece {
    /// The region's law (always `Some`; `Option` to compare with leaves).
    label: Option<usize>,
    /// The region.
    region: Option<usize>,
    poly: Polytope,
}

impl Piece {
    /// Lower sorts first: regions by index.
    fn priority(&self) -> usize {
        self.region.unwrap_or(usize::MAX)
    }
}

struct Builder {
    planes: PlaneTable,
    /// Region-facet planes are `0..n_facet_planes`; box facets follow.
    n_facet_planes: usize,
    n_labels: usize,
    tol: f64,
    criterion: Criterion,
    /// Facets of the feasible set `K` (the region's side as in a facet).
    feasible_facets: Vec<FacetRef>,
    nodes: Vec<Node>,
    leaves: BTreeMap<Leaf, usize>,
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

    let mut pieces = Vec::new();
    for (r, (input, facets)) in regions.iter().zip(&region_facets).enumerate() {
        let mut poly = Some(boxed.clone());
        for f in facets {
            poly = poly.and_then(|p| p.clip(&planes, f.plane, f.flip, tol));
        }
        match poly {
            Some(poly) => pieces.push(Piece {
                label: Some(input.law),
                region: Some(r),
                poly,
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
    // keep the shallowest tree (then the smallest), as the goals are on depth.
    let run = |criterion: Criterion| {
        let mut b = Builder {
            planes: planes.clone(),
            n_facet_planes,
            n_labels: n_laws.max(1),
            tol,
            criterion,
            feasible_facets: feasible_facets.clone(),
            nodes: Vec::new(),
            leaves: BTreeMap::new(),
            depth: 0,
            stats: stats.clone(),
        };
        let root = b.build(pieces.clone(), Some(boxed.clone()), 0);
        (b, root)
    };
    let size = |b: &Builder| (b.depth, b.nodes.len() + b.leaves.len());
    // The criteria are independent: build them in parallel, then keep the
    // first smallest in CRITERIA order (the same choice as one by one).
    let built: Vec<(Builder, Child)> = CRITERIA.par_iter().map(|c| run(*c)).collect();
    let best = built
        .iter()
        .enumerate()
        .min_by_key(|(i, (b, _))| (size(b), *i))
        .map_or(0, |(i, _)| i);
    let (b, root) = built
        .into_iter()
        .nth(best)
        .unwrap_or_else(|| run(CRITERIA[0]));
    let mut leaves: Vec<(usize, Leaf)> = b.leaves.into_iter().map(|(l, i)| (i, l)).collect();
    leaves.sort_by_key(|(i, _)| *i);
    let n_planes = b.n_facet_planes;
    SearchTree {
        plane_a: b.planes.a[..n_planes * n].to_vec(),
        plane_b: b.planes.b[..n_planes].to_vec(),
        region_facets,
        nodes: b.nodes,
        leaves: leaves.into_iter().map(|(_, l)| l).collect(),
        root,
        depth: b.depth,
        stats: b.stats,
    }
}

/// Split criteria tried (see [`Builder::score`]).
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

impl Builder {
    fn label_index(&self, label: Option<usize>) -> usize {
        label.unwrap_or(0)
    }

    fn distinct_labels(&self, pieces: &[Piece]) -> usize {
        let mut seen = vec![false; self.n_labels];
        let mut count = 0;
        for p in pieces {
            let i = self.label_index(p.label);
            if !seen[i] {
                seen[i] = true;
                count += 1;
            }
        }
        count
    }

    /// The subtree of a cell (`None` when thinner than the tolerance) and the
    /// pieces that meet it.
    fn build(&mut self, pieces: Vec<Piece>, cell: Option<Polytope>, depth: usize) -> Child {
        self.depth = self.depth.max(depth);
        if self.distinct_labels(&pieces) <= 1 {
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
        let (below, above) = self.split(pieces, plane);
        let (cell_below, cell_above) = match &cell {
            Some(c) => (
                c.clip(&self.planes, plane, false, self.tol),
                c.clip(&self.planes, plane, true, self.tol),
            ),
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

    /// The pieces below and above `plane`, straddlers clipped into both.
    fn split(&self, pieces: Vec<Piece>, plane: usize) -> (Vec<Piece>, Vec<Piece>) {
        let mut below = Vec::new();
        let mut above = Vec::new();
        for p in pieces {
            match p.poly.side(&self.planes, plane, self.tol) {
                Side::Below => below.push(p),
                Side::Above => above.push(p),
                Side::Straddle => {
                    if let Some(poly) = p.poly.clip(&self.planes, plane, false, self.tol) {
                        below.push(Piece { poly, ..p.clone() });
                    }
                    if let Some(poly) = p.poly.clip(&self.planes, plane, true, self.tol) {
                        above.push(Piece { poly, ..p });
                    }
                }
            }
        }
        (below, above)
    }

    /// Depth of the greedy (`Labels`) subtree of `pieces`, without storing it.
    fn estimate(&self, pieces: Vec<Piece>, depth: usize) -> usize {
        if self.distinct_labels(&pieces) <= 1 || depth >= MAX_DEPTH {
            return 0;
        }
        let Some(score) = self.ranked(&pieces, Criterion::Labels).first().copied() else {
            return 0;
        };
        let (below, above) = self.split(pieces, score[3]);
        1 + self
            .estimate(below, depth + 1)
            .max(self.estimate(above, depth + 1))
    }

    /// Whether a tree of depth at most `d` exists for `pieces`, trying the
    /// candidates in `Labels` rank order; `budget` bounds the trial splits.
    /// Returns the first plane of such a tree (`Some(None)` for a leaf).
    fn feasible(&self, pieces: &[Piece], d: usize, budget: &mut usize) -> Option<Option<usize>> {
        let labels = self.distinct_labels(pieces);
        if labels <= 1 {
            return Some(None);
        }
        if d == 0 || (1usize << d.min(63)) < labels || *budget == 0 {
            return None;
        }
        for score in self.ranked(pieces, Criterion::Labels) {
            if *budget == 0 {
                return None;
            }
            *budget -= 1;
            let (below, above) = self.split(pieces.to_vec(), score[3]);
            if self.feasible(&below, d - 1, budget).is_some()
                && self.feasible(&above, d - 1, budget).is_some()
            {
                return Some(Some(score[3]));
            }
        }
        None
    }

    /// The split to make: the best-ranked candidate, or with
    /// [`Criterion::Lookahead`] (on nodes of at most [`LOOKAHEAD_PIECES`]
    /// pieces) the one of the [`LOOKAHEAD_WIDTH`] best by labels whose
    /// children have the shallowest greedy subtrees.
    fn best_split(&self, pieces: &[Piece]) -> Option<usize> {
        if self.criterion != Criterion::Lookahead || pieces.len() > LOOKAHEAD_PIECES {
            let criterion = match self.criterion {
                Criterion::Lookahead => Criterion::Labels,
                c => c,
            };
            return self.ranked(pieces, criterion).first().map(|s| s[3]);
        }
        if pieces.len() <= SEARCH_PIECES {
            // Small node: the shallowest tree that a bounded search finds.
            let mut d = self.estimate(pieces.to_vec(), 0);
            let mut plane = None;
            while d > 0 {
                let mut budget = SEARCH_BUDGET;
                match self.feasible(pieces, d - 1, &mut budget) {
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
        let ranked = self.ranked(pieces, Criterion::Labels);
        let mut best: Option<([usize; 3], usize)> = None;
        for (rank, score) in ranked.iter().take(LOOKAHEAD_WIDTH).enumerate() {
            let (below, above) = self.split(pieces.to_vec(), score[3]);
            let (eb, ea) = (self.estimate(below, 0), self.estimate(above, 0));
            let key = [eb.max(ea), eb + ea, rank];
            if best.is_none_or(|(b, _)| key < b) {
                best = Some((key, score[3]));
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
            pieces
                .iter()
                .min_by_key(|p| p.priority())
                .and_then(|p| p.label)
        } else {
            pieces.first().and_then(|p| p.label)
        };
        let mut regions: Vec<usize> = pieces
            .iter()
            .filter(|p| label.is_some() && p.label == label)
            .filter_map(|p| p.region)
            .collect();
        regions.sort_unstable();
        regions.dedup();
        let guards = match (label, cell) {
            (Some(_), Some(cell)) => self
                .feasible_facets
                .iter()
                .filter(|f| {
                    let inside = if f.flip { Side::Above } else { Side::Below };
                    cell.side(&self.planes, f.plane, self.tol) != inside
                })
                .copied()
                .collect(),
            (Some(_), None) => self.feasible_facets.clone(),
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

    /// Candidate planes (region facets active at some vertex of the pieces)
    /// that put some piece strictly on each side, best first by `criterion`;
    /// each entry's last element is the plane.
    fn ranked(&self, pieces: &[Piece], criterion: Criterion) -> Vec<[usize; 4]> {
        let mut candidates: Vec<usize> = pieces
            .iter()
            .flat_map(|p| {
                p.poly
                    .vertices
                    .iter()
                    .flat_map(|v| v.active.iter().copied())
            })
            .filter(|k| *k < self.n_facet_planes)
            .collect();
        candidates.sort_unstable();
        candidates.dedup();
        let mut stamp_below = vec![usize::MAX; self.n_labels];
        let mut stamp_above = vec![usize::MAX; self.n_labels];
        let mut ranked = Vec::new();
        for &k in &candidates {
            let (mut lb, mut la, mut pb, mut pa) = (0, 0, 0, 0);
            for p in pieces {
                let side = p.poly.side(&self.planes, k, self.tol);
                let l = self.label_index(p.label);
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
}

fn ceil_log2(v: usize) -> usize {
    v.next_power_of_two().trailing_zeros() as usize
}
