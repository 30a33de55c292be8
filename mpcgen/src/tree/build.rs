//! Tree construction: pieces, feasible-set facets, and the tree written
//! from the chosen splits (see [`super::search`] for the choice).

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::classify;
use super::planes::{box_scale, FacetRef, PlaneTable};
use super::search::{ceil_log2, Found, Piece, Search, RANK_ALL_PLANES};
use super::store::PolyStore;
use super::{
    Child, Leaf, Node, SearchTree, TreeBudget, TreeMethod, TreeStats, TreeStop, MAX_DEPTH,
};
use crate::geometry::{Bounds, Polytope, Side, SIDE_TOL};
use crate::partition::{AffineLaw, Halfspace};

/// One region's halfspaces `a_i·x <= b_i` (unit rows, box excluded).
#[derive(Debug, Clone, Copy)]
pub struct RegionInput<'a> {
    /// `rows × n`, row-major.
    pub a: &'a [f64],
    /// `rows`.
    pub b: &'a [f64],
    /// The region's law (index into the deduplicated law table).
    pub law: usize,
    /// A point inside the region (empty: unknown, then computed).
    pub interior: &'a [f64],
    /// The radius of a ball about `interior` inside the region.
    pub radius: f64,
    /// Its bounding box, when known.
    pub bounds: Option<&'a crate::partition::RegionBounds>,
}

/// The vertex-polytope tree (exact clipping, deep search for shallow
/// trees) is used up to this dimension: its polytopes have at most a few
/// dozen vertices there; above, vertex counts grow combinatorially and the
/// LP-classified tree (module `classify`) takes over.
pub const VERTEX_TREE_MAX_DIM: usize = 4;

/// ... and up to this many regions: the shipped four-dimensional partitions
/// have a few hundred, an unstable four-state cart-pendulum a few
/// thousand; beyond this the exact clipping's pieces take more time and
/// memory than the classification needs.
pub const VERTEX_TREE_MAX_REGIONS: usize = 10_000;

/// ... and within this many side tests (a polytope against a plane, the
/// unit of its work, ~0.1-0.5 µs), when the tool chooses it: random
/// four-dimensional partitions whose facets cut through many regions pass
/// 20 million (tens of seconds) where the classified tree builds in under
/// a second. A spec that asks for the vertex tree (`codegen.tree`) is not
/// held to it: spring_tracking's needs 8-16 million (~4 s).
pub const VERTEX_TREE_MAX_SIDE_TESTS: usize = 2_000_000;

/// Regions with an inscribed radius below this (times the vertex tree's
/// tolerance scale, the box's largest coordinate and at least 1) make the
/// partition go to the LP-classified tree: ten times the vertex clipping's
/// side tolerance ([`SIDE_TOL`]), below which a thin region's pieces are
/// lost between its neighbours'.
pub const VERTEX_TREE_MIN_RADIUS: f64 = 10.0 * SIDE_TOL;

/// The deep search's budget, over all depths tried, as a multiple of the
/// greedy tree's work (pieces ranked and split): the search then costs a
/// small multiple of the greedy tree on any partition. It applies while
/// the tree is deeper than the depth goal; the tests' 40-region Voronoi
/// partition needs about a third of it to reach its shallowest tree, and
/// the rest leaves room for partitions that need more.
const DEEP_EFFORT: usize = 16;

/// The tree depth the deep search aims at: `⌈log2 R⌉ +` this for `R`
/// regions (the emitted code's depth goal). The search runs only while the
/// tree is deeper: near the goal a level more costs one test per call, the
/// grid in front of the tree hides most of it, and the search for it
/// costs several greedy trees' work.
const DEPTH_GOAL_SLACK: usize = 3;

/// Candidates searched per deep-search node (see [`super::search`]): the
/// search's cost grows as this to the power of the depth searched, and the
/// best two candidates by greedy depth already hold the shallowest trees
/// known for the shipped specs.
const DEEP_WIDTH: usize = 2;

/// Writes the tree of the chosen splits.
struct Builder<'s> {
    search: &'s mut Search,
    /// Facets of the feasible set `K` (the region's side as in a facet).
    feasible_facets: &'s [FacetRef],
    /// Planes of the table that are region facets (the split candidates
    /// of a leaf's guards).
    facet_planes: usize,
    nodes: Vec<Node>,
    leaves: BTreeMap<Leaf, usize>,
    depth: usize,
    stats: TreeStats,
}

/// Whether a polytope reaches beyond the feasible side of a facet `f` of
/// `K` (the region's side as in a facet), to the side tolerance `tol`.
fn cuts(planes: &PlaneTable, tol: f64, p: &Polytope, f: &FacetRef) -> bool {
    let inside = if f.flip { Side::Above } else { Side::Below };
    p.side(planes, f.plane, tol) != inside
}

/// A one-law leaf of the vertex tree keeps at most this many guards when a
/// split can share them out ([`Builder::guard_split`]): a call tests every
/// guard of its leaf after the walk, so a leaf cut by many facets of the
/// feasible set sets the worst case (coupled_masses: 14 guards, five times
/// the median call on a Cortex-M4F), while a few cost less than the test
/// that would remove them.
const LEAF_GUARDS: usize = 3;

/// The most greedy-tree work (pieces ranked and split) for which the deep
/// search runs at all: each of its trial splits estimates both halves by a
/// greedy subtree, so past this its cost is many greedy trees (on a
/// six-state partition, greedy work 292k, every trial took seconds). The
/// shipped specs need at most 5.5k, the tests 2.8k.
const DEEP_SEARCH_MAX_GREEDY_WORK: usize = 50_000;

/// Builds the search tree of a partition of the region box `region` into
/// `regions`, whose laws index the table `laws` of unique laws, within
/// `budget` (else why it stopped). `boundary` holds proved valid
/// inequalities of the feasible set (the partition's
/// [`crate::partition::Partition::boundary`]): the leaves' feasibility
/// guards are taken from them and from nothing else.
pub fn build_tree(
    region: &Bounds,
    regions: &[RegionInput<'_>],
    boundary: &[Halfspace],
    laws: &[AffineLaw],
    budget: &TreeBudget,
) -> Result<SearchTree, TreeStop> {
    let n_laws = laws.len();
    let n = region.lo.len();
    // The vertex tree's side tolerance is SIDE_TOL times this scale: a
    // region not ten times wider cannot be told from its neighbours there.
    let scale = box_scale(region);
    let thin = regions
        .iter()
        .any(|r| r.interior.len() == n && r.radius < VERTEX_TREE_MIN_RADIUS * scale);
    let vertex = match budget.method {
        TreeMethod::Auto => {
            n <= VERTEX_TREE_MAX_DIM && regions.len() <= VERTEX_TREE_MAX_REGIONS && !thin
        }
        TreeMethod::Vertex => n <= VERTEX_TREE_MAX_DIM,
        TreeMethod::Classified => false,
    };
    if vertex {
        // Chosen, not asked for: held to a work budget, past which the
        // classified tree (far cheaper to build) takes over.
        let capped = TreeBudget {
            max_side_tests: match budget.method {
                TreeMethod::Auto => Some(VERTEX_TREE_MAX_SIDE_TESTS),
                _ => budget.max_side_tests,
            },
            ..*budget
        };
        match build_tree_ranked(region, regions, boundary, n_laws, None, &capped) {
            // Pieces that could not be separated, or a region thinner than
            // the clipping's tolerance: classification resolves both.
            Ok(t) if t.stats.resolved_overlaps == 0 && t.stats.empty_regions == 0 => return Ok(t),
            Ok(_) | Err(TreeStop::Memory(_)) | Err(TreeStop::Work(_)) => {}
            Err(stop) => return Err(stop),
        }
    }
    build_tree_classified(region, regions, boundary, laws, budget)
}

/// The tree by LP classification ([`super::classify`]).
pub(crate) fn build_tree_classified(
    region: &Bounds,
    regions: &[RegionInput<'_>],
    boundary: &[Halfspace],
    laws: &[AffineLaw],
    budget: &TreeBudget,
) -> Result<SearchTree, TreeStop> {
    let n = region.lo.len();
    let scale = box_scale(region);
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
    let mut guards: Vec<FacetRef> = boundary
        .iter()
        .filter(|h| h.a.len() == n)
        .map(|h| planes.intern(&h.a, h.b))
        .collect();
    guards.sort_by_key(|r| (r.plane, r.flip));
    guards.dedup();
    let inputs: Vec<classify::Region<'_>> = regions
        .iter()
        .zip(&region_facets)
        .map(|(r, facets)| {
            let (centre, radius) = if r.interior.len() == n {
                (r.interior.to_vec(), r.radius)
            } else {
                inscribed_ball(r, region)
            };
            let (bb_lo, bb_hi) = match r.bounds {
                Some(b) if b.lo.len() == n && b.hi.len() == n => (b.lo.clone(), b.hi.clone()),
                _ => (region.lo.clone(), region.hi.clone()),
            };
            classify::Region {
                a: r.a,
                b: r.b,
                law: r.law,
                facets,
                centre,
                radius,
                bb_lo,
                bb_hi,
                vertices: Vec::new(),
            }
        })
        .collect();
    // The solver's vertices where it kept them, else enumerated here.
    let mut inputs = inputs;
    inputs.par_iter_mut().zip(regions).for_each(|(input, r)| {
        input.vertices = match r.bounds {
            Some(b) if !b.vertices.is_empty() && b.vertices.len() % n == 0 => b.vertices.clone(),
            _ => region_vertices(r, region),
        };
    });
    let built = classify::build(&planes, &inputs, laws, &guards, region, budget)?;
    Ok(SearchTree {
        plane_a: planes.a.clone(),
        plane_b: planes.b.clone(),
        region_facets,
        nodes: built.nodes,
        leaves: built.leaves,
        root: built.root,
        depth: built.depth,
        stats: built.stats,
    })
}

/// A region's vertices within the region box, flat (`count × n`), for the
/// classified tree's exact side tests without an LP; empty when the clip
/// fails (more than [`crate::geometry::VERTEX_MAX`], or too thin).
fn region_vertices(r: &RegionInput<'_>, region: &Bounds) -> Vec<f64> {
    let n = region.lo.len();
    let rows =
        r.b.iter()
            .enumerate()
            .map(|(i, b)| (&r.a[i * n..(i + 1) * n], *b));
    match crate::geometry::vertices_of(region, rows) {
        Ok(poly) => poly.into_coordinates(),
        Err(_) => Vec::new(),
    }
}

/// The Chebyshev ball of a region within the region box (for law files
/// written without interior points); the box centre when the LP fails.
fn inscribed_ball(r: &RegionInput<'_>, region: &Bounds) -> (Vec<f64>, f64) {
    let n = region.lo.len();
    let rows: Vec<crate::geometry::Row> =
        r.b.iter()
            .enumerate()
            .map(|(i, b)| crate::geometry::Row {
                a: r.a[i * n..(i + 1) * n].to_vec(),
                b: *b,
                labels: Vec::new(),
            })
            .collect();
    let mut backend = crate::qp::default_backend();
    let mut lps = 0;
    match crate::geometry::chebyshev(&mut backend, &rows, region, &mut lps) {
        Ok(Some(ball)) => ball,
        _ => (
            region
                .lo
                .iter()
                .zip(&region.hi)
                .map(|(l, h)| 0.5 * (l + h))
                .collect(),
            0.0,
        ),
    }
}

/// [`build_tree`], ranking only the pieces' own facets when `own_facets`
/// says so (by default: above [`RANK_ALL_PLANES`] region-facet planes).
pub(crate) fn build_tree_ranked(
    region: &Bounds,
    regions: &[RegionInput<'_>],
    boundary: &[Halfspace],
    n_laws: usize,
    own_facets: Option<bool>,
    budget: &TreeBudget,
) -> Result<SearchTree, TreeStop> {
    let n = region.lo.len();
    let scale = box_scale(region);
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
    // The guards: the proved inequalities of K, as (oriented) planes of
    // the same table (they are region facets, so most are there already).
    let feasible_facets: Vec<FacetRef> = {
        let mut f: Vec<FacetRef> = boundary
            .iter()
            .filter(|h| h.a.len() == n)
            .map(|h| planes.intern(&h.a, h.b))
            .collect();
        f.sort_by_key(|r| (r.plane, r.flip));
        f.dedup();
        f
    };
    let n_facet_planes = planes.len();
    let boxed = Polytope::from_box(&mut planes, &region.lo, &region.hi);
    let mut stats = TreeStats::default();

    let mut store = PolyStore::new(planes, n_facet_planes, tol, *budget);
    // Each region's polytope (the box clipped by its facets) on its own,
    // in parallel; stored in region order, so ids do not depend on threads.
    let polys: Vec<Option<Polytope>> = region_facets
        .par_iter()
        .map(|facets| {
            let mut poly = Some(boxed.clone());
            for f in facets {
                poly = poly.and_then(|p| p.clip(&store.planes, f.plane, f.flip, tol));
            }
            poly
        })
        .collect();
    let mut pieces = Vec::new();
    for (r, (input, poly)) in regions.iter().zip(polys).enumerate() {
        match poly {
            Some(poly) => pieces.push(Piece {
                label: input.law,
                region: r,
                poly: store.insert(poly),
            }),
            None => stats.empty_regions += 1,
        }
    }
    // Sets stay sorted by label through splits (they keep the order), so
    // the pieces of a label are adjacent wherever they are counted.
    pieces.sort_by_key(|p| (p.label, p.region));

    stats.feasible_set_facets = feasible_facets.len();

    // The greedy tree's depth, then ever shallower trees while the tree is
    // deeper than the goal and the deep search finds one within its budget.
    let own_facets = own_facets.unwrap_or(n_facet_planes > RANK_ALL_PLANES);
    let mut search = Search::new(store, n_laws, own_facets);
    let greedy = search.greedy(&pieces);
    let mut depth = greedy.depth;
    let goal = ceil_log2(regions.len()) + DEPTH_GOAL_SLACK;
    let mut budget = if greedy.work > DEEP_SEARCH_MAX_GREEDY_WORK {
        0
    } else {
        DEEP_EFFORT * greedy.work
    };
    while depth > goal {
        if search.solve(&pieces, depth - 1, DEEP_WIDTH, &mut budget) != Found::Yes {
            break;
        }
        depth -= 1;
    }
    let mut b = Builder {
        search: &mut search,
        feasible_facets: &feasible_facets,
        facet_planes: n_facet_planes,
        nodes: Vec::new(),
        leaves: BTreeMap::new(),
        depth: 0,
        stats,
    };
    let root = b.build(pieces, Some(boxed), 0);
    if let Some(stop) = b.search.store.stopped() {
        return Err(stop);
    }
    let (nodes, depth, stats) = (b.nodes, b.depth, b.stats);
    let mut leaves: Vec<(usize, Leaf)> = b.leaves.into_iter().map(|(l, i)| (i, l)).collect();
    leaves.sort_by_key(|(i, _)| *i);
    let planes = &search.store.planes;
    Ok(SearchTree {
        plane_a: planes.a[..n_facet_planes * n].to_vec(),
        plane_b: planes.b[..n_facet_planes].to_vec(),
        region_facets,
        nodes,
        leaves: leaves.into_iter().map(|(_, l)| l).collect(),
        root,
        depth,
        stats,
    })
}

impl Builder<'_> {
    /// The subtree of a cell (`None` when thinner than the tolerance) and the
    /// pieces that meet it.
    fn build(&mut self, pieces: Vec<Piece>, cell: Option<Polytope>, depth: usize) -> Child {
        self.depth = self.depth.max(depth);
        // Past the budget any leaf will do: the tree is discarded.
        let plane = if self.search.store.stopped().is_some() {
            return self.leaf(&pieces, cell.as_ref(), false);
        } else if self.search.distinct_labels(&pieces) <= 1 {
            // One law: a leaf, unless the feasible set's facets cut its
            // cell so many times that a split sharing them out is cheaper.
            match cell
                .as_ref()
                .filter(|_| depth < MAX_DEPTH && !pieces.is_empty())
            {
                Some(c) => {
                    let guards = self.cell_guards(c);
                    match self.guard_split(c, &guards) {
                        Some(plane) => plane,
                        None => return self.leaf_guarded(&pieces, false, guards),
                    }
                }
                None => return self.leaf(&pieces, cell.as_ref(), false),
            }
        } else if depth >= MAX_DEPTH {
            self.stats.resolved_overlaps += 1;
            return self.leaf(&pieces, cell.as_ref(), true);
        } else if let Some(plane) = self.search.plane(&pieces) {
            plane
        } else {
            self.stats.resolved_overlaps += 1;
            return self.leaf(&pieces, cell.as_ref(), true);
        };
        let (below, above) = self.search.split(&pieces, plane);
        let (cell_below, cell_above) = match &cell {
            Some(c) => {
                let (planes, tol) = (&self.search.store.planes, self.search.store.tol());
                let [b, a] = c.split(planes, plane, tol);
                (b, a)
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

    /// The guards of a cell: the facets of `K` that cut it and that the
    /// others do not make redundant there (the cell cut by the others lies
    /// beyond the facet somewhere), so that x in the cell is in `K` iff it
    /// satisfies them.
    fn cell_guards(&self, cell: &Polytope) -> Vec<FacetRef> {
        let (planes, tol) = (&self.search.store.planes, self.search.store.tol());
        let mut guards: Vec<FacetRef> = self
            .feasible_facets
            .iter()
            .filter(|f| cuts(planes, tol, cell, f))
            .copied()
            .collect();
        let mut k = 0;
        while k < guards.len() {
            let mut rest = Some(cell.clone());
            for (j, g) in guards.iter().enumerate() {
                if j != k {
                    rest = rest.and_then(|p| p.clip(planes, g.plane, g.flip, tol));
                }
            }
            // Nothing of the cell within the others beyond this one (or
            // nothing left at all: the cell is outside K but for slivers).
            let redundant = rest.is_none_or(|p| !cuts(planes, tol, &p, &guards[k]));
            if redundant {
                guards.remove(k);
            } else {
                k += 1;
            }
        }
        guards
    }

    /// A plane that shares out the guards of a one-law cell cut by more
    /// than [`LEAF_GUARDS`] of them: the region facet whose two sides of
    /// the cell are cut by the fewest guards at most (then in all), when
    /// that is fewer than the cell's. A call then tests one plane and the
    /// guards of its side instead of all of them (the walk a test longer,
    /// the worst case shorter).
    fn guard_split(&self, cell: &Polytope, guards: &[FacetRef]) -> Option<usize> {
        if guards.len() <= LEAF_GUARDS {
            return None;
        }
        let (planes, tol) = (&self.search.store.planes, self.search.store.tol());
        let crossing = |c: &Polytope| guards.iter().filter(|f| cuts(planes, tol, c, f)).count();
        let best = (0..self.facet_planes)
            .into_par_iter()
            .filter_map(|k| match cell.split(planes, k, tol) {
                [Some(b), Some(a)] => {
                    let (gb, ga) = (crossing(&b), crossing(&a));
                    Some(((gb.max(ga), gb + ga), k))
                }
                _ => None,
            })
            .min()?;
        (best.0 .0 < guards.len()).then_some(best.1)
    }

    /// A leaf of the pieces' label; with `resolve`, the label of the
    /// highest-priority piece (the pieces carry several labels). Its guards
    /// are the facets of `K` that the cell does not lie inside of; a cell
    /// that no piece meets is outside `K` (no law).
    fn leaf(&mut self, pieces: &[Piece], cell: Option<&Polytope>, resolve: bool) -> Child {
        let guards = match (pieces.is_empty(), cell) {
            (false, Some(cell)) => self.cell_guards(cell),
            (false, None) => self.feasible_facets.to_vec(),
            (true, _) => Vec::new(),
        };
        self.leaf_guarded(pieces, resolve, guards)
    }

    /// [`Self::leaf`] with the guards of its cell known (ignored when no
    /// piece meets the cell: outside `K`).
    fn leaf_guarded(&mut self, pieces: &[Piece], resolve: bool, guards: Vec<FacetRef>) -> Child {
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
        let guards = if label.is_some() { guards } else { Vec::new() };
        let leaf = Leaf {
            law: label,
            regions,
            guards,
            scan: false,
            lattice: None,
        };
        let next = self.leaves.len();
        Child::Leaf(*self.leaves.entry(leaf).or_insert(next))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::ExplicitLaw;
    use rand::{Rng, SeedableRng};

    /// The tree ranked by the pieces' own facets only (what partitions of
    /// more than `RANK_ALL_PLANES` planes get) answers as the region scan
    /// on a shipped 4-D law, at seeded points.
    #[test]
    fn own_facet_ranking_gives_a_tree_that_agrees_with_the_region_scan() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../generated/src/coupled_masses.law.json"
        );
        let text = std::fs::read_to_string(path).expect("shipped law");
        let mut law: ExplicitLaw = serde_json::from_str(&text).expect("law json");
        let inputs = crate::ir::tree_inputs(&law.regions);
        let tree = build_tree_ranked(
            &law.region(),
            &inputs,
            &law.boundary,
            law.laws.len(),
            Some(true),
            &TreeBudget::default(),
        )
        .expect("within the default budget");
        drop(inputs);
        law.tree = tree;
        law.validate().expect("consistent tables");
        assert_answers_as_scan(&law, 3);
    }

    /// A work budget below what the vertex tree needs (coupled_masses:
    /// ~42,000 side tests) stops it with the count, deterministically, and
    /// `build_tree` then builds the classified tree; the default cap leaves
    /// the shipped tree as it is.
    #[test]
    fn the_work_budget_gives_way_to_the_classified_tree() {
        let law = coupled();
        let inputs = crate::ir::tree_inputs(&law.regions);
        let (region, bd, nl) = (&law.region(), &law.boundary, law.laws.len());
        let capped = TreeBudget {
            method: TreeMethod::Vertex,
            max_side_tests: Some(1000),
            ..TreeBudget::default()
        };
        let stops: Vec<_> = (0..2)
            .map(|_| build_tree_ranked(region, &inputs, bd, nl, None, &capped).err())
            .collect();
        match stops[0] {
            Some(TreeStop::Work(tests)) => assert!(tests > 1000),
            other => panic!("expected a work stop, got {other:?}"),
        }
        assert_eq!(stops[0], stops[1]);
        let fallback = build_tree(region, &inputs, bd, &law.laws, &capped).expect("classified");
        assert!(fallback.stats.classified);
        let tree =
            build_tree(region, &inputs, bd, &law.laws, &TreeBudget::default()).expect("auto");
        assert!(!tree.stats.classified);
        assert_eq!(tree, law.tree);
    }

    /// A reach budget far below what the classified tree spends on the
    /// shipped coupled_masses law turns the nodes still to be built into
    /// scan leaves, deterministically, and the tree still answers as the
    /// region scan at every sampled point; the default budget is not
    /// binding there.
    #[test]
    fn a_spent_reach_budget_leaves_an_exact_tree() {
        let mut law = coupled();
        let inputs = crate::ir::tree_inputs(&law.regions);
        let (region, bd) = (&law.region(), &law.boundary);
        let full = TreeBudget {
            method: TreeMethod::Classified,
            ..TreeBudget::default()
        };
        let free = build_tree(region, &inputs, bd, &law.laws, &full).expect("classified");
        assert_eq!(free.stats.budget_leaves, 0);
        assert!(free.stats.reaches > 100, "{} reaches", free.stats.reaches);
        let tight = TreeBudget {
            max_reaches: Some(free.stats.reaches / 10),
            ..full
        };
        let cut: Vec<_> = (0..2)
            .map(|_| build_tree(region, &inputs, bd, &law.laws, &tight).expect("budgeted"))
            .collect();
        assert_eq!(cut[0], cut[1]);
        assert!(cut[0].stats.budget_leaves > 0);
        assert_ne!(cut[0], free);
        drop(inputs);
        law.tree = cut[0].clone();
        law.validate().expect("consistent tables");
        assert_answers_as_scan(&law, 5);
    }

    /// The classified tree does not depend on the threads that build it
    /// (its waves' nodes and large nodes' regions are classified in
    /// parallel; the budget is shared out before each wave), with a tight
    /// budget as without one; and it answers as the region scan.
    #[test]
    fn the_classified_tree_is_the_same_on_any_number_of_threads() {
        let mut law = coupled();
        let inputs = crate::ir::tree_inputs(&law.regions);
        let (region, bd) = (&law.region(), &law.boundary);
        let mut trees: Vec<SearchTree> = Vec::new();
        for tight in [false, true] {
            let budget = TreeBudget {
                method: TreeMethod::Classified,
                max_reaches: trees.first().map(|t| t.stats.reaches / 3).filter(|_| tight),
                ..TreeBudget::default()
            };
            let built: Vec<SearchTree> = [1, 2, 3]
                .iter()
                .map(|&threads| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .expect("pool")
                        .install(|| build_tree(region, &inputs, bd, &law.laws, &budget))
                        .expect("classified")
                })
                .collect();
            assert!(
                tight || built[0].nodes.len() > 4,
                "{} nodes",
                built[0].nodes.len()
            );
            assert_eq!(built[0], built[1]);
            assert_eq!(built[0], built[2]);
            trees.push(built[0].clone());
        }
        assert!(trees[1].stats.budget_leaves > 0);
        drop(inputs);
        for tree in trees {
            law.tree = tree;
            law.validate().expect("consistent tables");
            assert_answers_as_scan(&law, 11);
        }
    }

    /// The law's tree answers as its region scan (feasibility, and u to
    /// 1e-9) at 5,000 seeded points of the box, over 1,000 of them feasible.
    fn assert_answers_as_scan(law: &ExplicitLaw, seed: u64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut feasible = 0;
        for _ in 0..5000 {
            let x: Vec<f64> = law
                .x_min
                .iter()
                .zip(&law.x_max)
                .map(|(lo, hi)| rng.random_range(*lo..*hi))
                .collect();
            let (tree, scan) = (law.evaluate(&x), law.evaluate_scan(&x));
            assert_eq!(tree.feasible, scan.feasible, "at {x:?}");
            if let (Some(u), Some(v)) = (&tree.u, &scan.u) {
                feasible += 1;
                for (a, b) in u.iter().zip(v) {
                    assert!((a - b).abs() < 1e-9, "at {x:?}: {u:?} vs {v:?}");
                }
            }
        }
        assert!(feasible > 1000, "only {feasible} feasible points");
    }

    /// The shipped coupled_masses law and its regions as tree input.
    fn coupled() -> ExplicitLaw {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../generated/src/coupled_masses.law.json"
        );
        let text = std::fs::read_to_string(path).expect("shipped law");
        serde_json::from_str(&text).expect("law json")
    }

    /// A memory budget below what the vertex tree needs stops its
    /// construction with the bytes stored, and `build_tree` then builds the
    /// LP-classified tree instead (it stores no polytopes), which answers as
    /// the region scan; a passed deadline stops both for time; the default
    /// budget builds the committed tree.
    #[test]
    fn the_tree_budget_stops_the_construction() {
        let mut law = coupled();
        let inputs = crate::ir::tree_inputs(&law.regions);
        let small = TreeBudget {
            max_bytes: 100_000,
            ..TreeBudget::default()
        };
        let (region, bd, nl) = (&law.region(), &law.boundary, law.laws.len());
        match build_tree_ranked(region, &inputs, bd, nl, None, &small) {
            Err(TreeStop::Memory(bytes)) => assert!(bytes > 100_000),
            other => panic!("expected a memory stop, got {:?}", other.map(|t| t.depth)),
        }
        let classified =
            build_tree(region, &inputs, bd, &law.laws, &small).expect("classified tree");
        let late = TreeBudget {
            max_bytes: usize::MAX,
            deadline: Some(std::time::Instant::now()),
            ..TreeBudget::default()
        };
        assert_eq!(
            build_tree(region, &inputs, bd, &law.laws, &late).err(),
            Some(TreeStop::Time)
        );
        let tree =
            build_tree(region, &inputs, bd, &law.laws, &TreeBudget::default()).expect("default");
        assert_eq!(tree, law.tree);
        drop(inputs);
        law.tree = classified;
        law.validate().expect("consistent tables");
        assert_answers_as_scan(&law, 9);
    }
}

#[cfg(test)]
mod high_dim_tests {
    use super::*;

    /// A thirty-dimensional box split by one hyperplane into two regions of
    /// two laws: the vertex tree would need 2^30 box corners; the
    /// classified tree builds at once, a scan leaf of both regions (two
    /// facets: cheaper than any test), without guards.
    #[test]
    fn a_thirty_dimensional_partition_builds_without_vertices() {
        let n = 30;
        let region = Bounds {
            lo: vec![-1.0; n],
            hi: vec![1.0; n],
        };
        let a: Vec<f64> = (0..n).map(|j| if j == 0 { 1.0 } else { 0.0 }).collect();
        let neg: Vec<f64> = a.iter().map(|v| -v).collect();
        let (left, right) = (vec![-0.5; n], vec![0.5; n]);
        let regions = [
            RegionInput {
                a: &a,
                b: &[0.0],
                law: 0,
                interior: &left,
                radius: 0.5,
                bounds: None,
            },
            RegionInput {
                a: &neg,
                b: &[0.0],
                law: 1,
                interior: &right,
                radius: 0.5,
                bounds: None,
            },
        ];
        // Constant laws -1 and 1: a step, so no lattice either.
        let laws = [-1.0, 1.0].map(|g| AffineLaw {
            f: vec![0.0; n],
            g: vec![g],
        });
        let tree =
            build_tree(&region, &regions, &[], &laws, &TreeBudget::default()).expect("builds");
        assert!(tree.stats.classified);
        assert_eq!(
            (tree.depth, tree.nodes.len(), tree.stats.scan_leaves),
            (0, 0, 1)
        );
        let Child::Leaf(root) = tree.root else {
            panic!("a node at the root")
        };
        let leaf = &tree.leaves[root];
        assert!(leaf.scan && leaf.law.is_none() && leaf.guards.is_empty());
        assert_eq!(leaf.regions, [0, 1]);
    }
}
