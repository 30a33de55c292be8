//! Tree construction: pieces, feasible-set facets, balanced splits.

use std::collections::BTreeMap;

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

/// A region clipped to a cell, or a piece of the outside of `K`.
#[derive(Debug, Clone)]
struct Piece {
    /// `None` outside the feasible set.
    label: Option<usize>,
    /// The region, or `None` for outside pieces.
    region: Option<usize>,
    poly: Polytope,
}

impl Piece {
    /// Lower sorts first: regions by index, outside last.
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
    let mut rest = Some(boxed);
    for (k, o) in orientations.iter().enumerate() {
        let flip = match o {
            [true, false] => false,
            [false, true] => true,
            _ => continue,
        };
        stats.feasible_set_facets += 1;
        let Some(q) = rest.take() else { break };
        // K lies on the `flip` side of plane k; its outside is the other one.
        if let Some(poly) = q.clip(&planes, k, !flip, tol) {
            stats.outside_pieces += 1;
            pieces.push(Piece {
                label: None,
                region: None,
                poly,
            });
        }
        rest = q.clip(&planes, k, flip, tol);
    }

    // Greedy splitting is a heuristic: build with each split criterion and
    // keep the shallowest tree (then the smallest), as the goals are on depth.
    let run = |criterion: Criterion| {
        let mut b = Builder {
            planes: planes.clone(),
            n_facet_planes,
            n_labels: n_laws + 1,
            tol,
            criterion,
            nodes: Vec::new(),
            leaves: BTreeMap::new(),
            depth: 0,
            stats: stats.clone(),
        };
        let root = b.build(pieces.clone(), 0);
        (b, root)
    };
    let size = |b: &Builder| (b.depth, b.nodes.len() + b.leaves.len());
    let (mut b, mut root) = run(CRITERIA[0]);
    for criterion in &CRITERIA[1..] {
        let (other, other_root) = run(*criterion);
        if size(&other) < size(&b) {
            (b, root) = (other, other_root);
        }
    }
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
const CRITERIA: [Criterion; 4] = [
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
}

impl Builder {
    fn label_index(&self, label: Option<usize>) -> usize {
        label.unwrap_or(self.n_labels - 1)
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

    fn build(&mut self, pieces: Vec<Piece>, depth: usize) -> Child {
        self.depth = self.depth.max(depth);
        if self.distinct_labels(&pieces) <= 1 {
            return self.leaf(&pieces, false);
        }
        if depth >= MAX_DEPTH {
            self.stats.resolved_overlaps += 1;
            return self.leaf(&pieces, true);
        }
        let Some(plane) = self.best_split(&pieces) else {
            self.stats.resolved_overlaps += 1;
            return self.leaf(&pieces, true);
        };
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
        let id = self.nodes.len();
        self.nodes.push(Node {
            plane,
            below: Child::Leaf(0),
            above: Child::Leaf(0),
        });
        let below = self.build(below, depth + 1);
        let above = self.build(above, depth + 1);
        self.nodes[id].below = below;
        self.nodes[id].above = above;
        Child::Node(id)
    }

    /// A leaf of the pieces' label; with `resolve`, the label of the
    /// highest-priority piece (the pieces carry several labels).
    fn leaf(&mut self, pieces: &[Piece], resolve: bool) -> Child {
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
        let leaf = Leaf {
            law: label,
            regions,
        };
        let next = self.leaves.len();
        Child::Leaf(*self.leaves.entry(leaf).or_insert(next))
    }

    /// The candidate plane that ranks best by the criterion, among the region facets
    /// active at some vertex of the pieces; `None` if every candidate leaves
    /// all pieces on one side.
    fn best_split(&self, pieces: &[Piece]) -> Option<usize> {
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
        let mut best: Option<[usize; 4]> = None;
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
            let score = match self.criterion {
                Criterion::Labels => [lb.max(la), lb + la, pb.max(pa), k],
                Criterion::Pieces => [pb.max(pa), pb + pa, lb.max(la), k],
                Criterion::LabelSum => [lb + la, lb.max(la), pb.max(pa), k],
                Criterion::LabelLog => [ceil_log2(lb.max(la)), lb + la, pb.max(pa), k],
            };
            if best.is_none_or(|b| score < b) {
                best = Some(score);
            }
        }
        best.map(|s| s[3])
    }
}

fn ceil_log2(v: usize) -> usize {
    v.next_power_of_two().trailing_zeros() as usize
}
