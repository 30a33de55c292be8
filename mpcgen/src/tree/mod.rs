//! The binary search tree that locates a state in the partition (Tøndel,
//! Johansen and Bemporad, "Evaluation of piecewise affine control via binary
//! search tree", Automatica 2003), with a feasibility-exact twist.
//!
//! Two constructions share the output format: up to
//! [`VERTEX_TREE_MAX_DIM`] dimensions and [`VERTEX_TREE_MAX_REGIONS`]
//! regions, the one described below (exact clipping of vertex polytopes,
//! a deep search for shallow trees); beyond, or when its clipping cannot
//! separate two thin regions, the LP-classified tree of module `classify`
//! (regions classified against each split by exact least-distance
//! problems, no polytopes stored), whose nodes of a few laws above four
//! dimensions are lattice leaves (module `lattice`: the max-min of the
//! leaf's laws, proved equal to the law on the cell).
//!
//! # Design (vertex tree)
//!
//! * **Hyperplanes**: every region facet, deduplicated up to orientation
//!   ([`planes::HYPERPLANE_DEDUP_TOL`]), so neighbours that share a facet
//!   share one table row. A node tests `a·x <= b` (go `below`) else `above`.
//! * **Pieces**: each region is clipped out of the box as a vertex-described
//!   polytope ([`crate::geometry::Polytope`], the same clipper the solver's
//!   facet test uses); a node's pieces are its regions clipped to its cell,
//!   exactly, so a child holds exactly the regions that meet it.
//! * **Feasibility guards**: `K` is convex (an mpQP's feasible set is a
//!   projection of a polyhedron), and the solver proves valid inequalities
//!   of it (Farkas certificates, parameter-only constraints:
//!   [`crate::partition::Partition::boundary`]). Those, and only those,
//!   are the guards: each leaf keeps the ones that cut its cell and that
//!   the others do not make redundant there, so `control()` tests only
//!   those, typically none or a few, and returns `None` outside `K`; a
//!   one-law cell cut by more than a few is split by the region facet that
//!   shares them out best (`build::LEAF_GUARDS`). (A facet that no other region shares is not a
//!   proof: in a partition that is not facet-to-facet it may lie inside
//!   `K`.)
//! * **Labels**: a piece's label is its (deduplicated) law. A node whose
//!   pieces carry one label is a leaf; its region list (the regions whose
//!   pieces reach it) lets `region()` pick the region by the largest
//!   smallest slack, with no tolerance. A cell that no piece meets is
//!   outside `K`: a leaf without law.
//! * **Splits**: candidates are the region-facet hyperplanes that leave
//!   some piece strictly on each side and are a facet of one of the node's
//!   pieces or leave fewer labels on each side than the node has, ranked by
//!   the balance of labels (max labels per side, then labels on both sides,
//!   then pieces).
//!   The greedy tree splits on the best one; then, while the tree is deeper
//!   than the depth goal `⌈log2 R⌉ + 3`, a bounded AND-OR search (module
//!   `search`) looks for ever shallower trees, trying at each node the few
//!   best candidates ordered by the depth of their children's greedy
//!   subtrees, and the shallowest tree found is built. Above 1024 planes a
//!   node ranks only its pieces' own facets. The ranking is by labels, not
//!   by TJB's piece balance: the tree's job is to separate laws, and a
//!   leaf may hold any number of regions of one law. Pieces that straddle
//!   are clipped exactly into both children.
//! * **Caching** (module `store`): every polytope is stored once (equal
//!   polytopes reached by different cut orders share one id), with its side
//!   of each plane and its clips computed at most once; rankings, greedy
//!   depths and search bounds are remembered per piece set.
//! * **Termination**: a hyperplane once used leaves every piece below it on
//!   one side, so it is never chosen again on that path; a path has at most
//!   as many nodes as hyperplanes. Overlapping pieces (a solver defect, e.g.
//!   two regions sharing volume) cannot be separated; if a node with several
//!   labels has no splitting hyperplane, or the path reaches [`MAX_DEPTH`],
//!   the leaf takes the label of the lowest-numbered region (the linear
//!   scan's rule: first region wins) and the
//!   event is counted in [`TreeStats::resolved_overlaps`].

mod build;
mod classify;
mod cost;
pub mod frame;
pub mod lattice;
mod lp;
pub mod planes;
mod search;
mod store;

use serde::{Deserialize, Serialize};

pub use crate::geometry::SIDE_TOL;
pub use build::{
    build_tree, RegionInput, VERTEX_TREE_MAX_DIM, VERTEX_TREE_MAX_REGIONS, VERTEX_TREE_MIN_RADIUS,
};
pub use classify::{
    default_reaches, CLASSIFY_TOL, REACHES_BASE, REACHES_MAX, REACHES_PER_REGION, SCAN_LEAF_MIN_DIM,
};
pub use lattice::{Lattice, LATTICE_MAX_LAWS, LATTICE_TOL};
pub use planes::{FacetRef, HYPERPLANE_DEDUP_TOL};

/// The width below which a search tree may leave part of a region to a
/// neighbour's leaf: the larger of the two constructions' tolerances
/// ([`CLASSIFY_TOL`], and [`SIDE_TOL`] of the vertex clipping), both
/// relative to the box's largest coordinate (at least 1). There the tree
/// gives the neighbour's law, exact for a state that close.
pub fn sliver_width(region: &crate::geometry::Bounds) -> f64 {
    CLASSIFY_TOL.max(SIDE_TOL) * planes::box_scale(region)
}

/// Memory the vertex tree's stored polytopes may take before it stops
/// (the LP-classified tree, which stores none, is built instead) rather
/// than running the machine out of memory: the shipped specs need a few
/// MB; vertex polytopes of large four-dimensional partitions need GBs.
pub const TREE_MAX_BYTES: usize = 6 << 30;

/// What the tree construction may use: memory for its polytopes and a
/// deadline.
#[derive(Debug, Clone, Copy)]
pub struct TreeBudget {
    /// Bytes of stored polytopes (and their side rows) at most.
    pub max_bytes: usize,
    /// Stop when this instant has passed (read at every node of the
    /// classified tree, and every 256 polytopes or 1024 side tests of the
    /// vertex tree: every few milliseconds).
    pub deadline: Option<std::time::Instant>,
    /// Which construction to use.
    pub method: TreeMethod,
    /// Side tests (polytope against plane) the vertex tree may compute;
    /// `None`: no limit. A count rather than a clock, so that the tree
    /// chosen is the same on any machine.
    pub max_side_tests: Option<usize>,
    /// Reach problems the classified tree may solve; `None`: the default,
    /// [`default_reaches`] ([`REACHES_PER_REGION`] per region plus
    /// [`REACHES_BASE`], at most [`REACHES_MAX`]).
    pub max_reaches: Option<usize>,
    /// Whether the classified tree refines its worst path (splits the
    /// lattice leaves on it while that makes the path cheaper: module
    /// `classify`); on by default, off to keep every lattice leaf (tests of
    /// the lattice leaves' code).
    pub refine: bool,
}

/// The tree construction to use.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TreeMethod {
    /// The vertex tree where it applies ([`VERTEX_TREE_MAX_DIM`],
    /// [`VERTEX_TREE_MAX_REGIONS`], [`VERTEX_TREE_MIN_RADIUS`]), else the
    /// LP-classified one.
    #[default]
    Auto,
    /// The vertex tree (up to [`VERTEX_TREE_MAX_DIM`] dimensions), whatever
    /// the regions' widths.
    Vertex,
    /// The LP-classified tree.
    Classified,
}

impl Default for TreeBudget {
    fn default() -> Self {
        TreeBudget {
            max_bytes: TREE_MAX_BYTES,
            deadline: None,
            method: TreeMethod::Auto,
            max_side_tests: None,
            max_reaches: None,
            refine: true,
        }
    }
}

/// Why the tree construction stopped early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TreeStop {
    /// Its polytopes reached [`TreeBudget::max_bytes`] (this many bytes).
    Memory(usize),
    /// The deadline passed.
    Time,
    /// The vertex tree computed [`TreeBudget::max_side_tests`] side tests
    /// (this many).
    Work(usize),
}

/// Longest path the construction will build before resolving a leaf by
/// priority. Balanced trees of the specs here are ~10-15 deep; 64 only
/// stops a runaway on a defective (overlapping) partition.
pub const MAX_DEPTH: usize = 64;

/// A child of a node: another node or a leaf.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Child {
    /// Index into [`SearchTree::nodes`].
    Node(usize),
    /// Index into [`SearchTree::leaves`].
    Leaf(usize),
}

/// An internal node: `a·x <= b` of plane `plane` sends x `below`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Node {
    /// Row of the hyperplane table.
    pub plane: usize,
    /// Child for `a·x <= b`.
    pub below: Child,
    /// Child for `a·x > b`.
    pub above: Child,
}

/// A leaf: one law (or outside the feasible set), the regions that meet its
/// cell, and the feasible-set facets that cut the cell. A scan leaf holds
/// regions of several laws: x takes the law of its region there (the
/// leaf's region with the largest smallest slack at x, as `region()`
/// picks it).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Leaf {
    /// Index into the law table; `None` outside the feasible set, and for a
    /// scan leaf.
    pub law: Option<usize>,
    /// Regions whose pieces meet the cell, sorted: all of the leaf's law,
    /// or of several laws in a scan leaf.
    pub regions: Vec<usize>,
    /// Facets of the feasible set `K` that cut the cell: x reaching the leaf
    /// is feasible iff it satisfies all of them.
    pub guards: Vec<FacetRef>,
    /// A scan leaf: the law is that of x's region among `regions`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub scan: bool,
    /// A lattice leaf (a scan leaf whose input is the max-min of its
    /// laws, proved equal to its regions' laws on the cell: module
    /// `lattice`); `region()` still scans its regions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lattice: Option<Lattice>,
}

impl Leaf {
    /// Whether x reaching this leaf is outside the feasible set (once its
    /// guards hold): a leaf with neither a law nor regions to scan.
    pub fn is_outside(&self) -> bool {
        self.law.is_none() && !self.scan
    }

    /// Whether `control()` scans this leaf's regions' facets: a scan leaf
    /// that is not a lattice leaf.
    pub fn scans(&self) -> bool {
        self.scan && self.lattice.is_none()
    }

    /// The float operations of `control()` at this leaf, the walk to it
    /// left out, for `n` states and `n_u` inputs; `scanned` is the region
    /// facets its scan tests ([`SearchTree::scanned_facets`]). Each guard
    /// and scanned facet is a slack (2n + 1), a scan compares its regions'
    /// smallest slacks (one each), and the law is 2n + 2 per input (dot
    /// product, offset, clamp), or for a lattice leaf 2n + 1 per input and
    /// law, one comparison per term entry and the clamp.
    pub fn ops(&self, n: usize, n_u: usize, scanned: usize) -> usize {
        let compared = if self.scans() { self.regions.len() } else { 0 };
        let apply = self.lattice.as_ref().map_or(n_u * (2 * n + 2), |lat| {
            n_u * (2 * n + 1) * lat.laws.len() + lat.term_entries() + 2 * n_u
        });
        (self.guards.len() + scanned) * (2 * n + 1) + compared + apply
    }
}

/// Counters of the construction.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TreeStats {
    /// Facets of the feasible set (unshared region facets).
    pub feasible_set_facets: usize,
    /// Regions whose clipped polytope was empty or thinner than the side
    /// tolerance (they cannot be reached by the tree).
    pub empty_regions: usize,
    /// Leaves whose label had to be resolved by priority (overlap).
    pub resolved_overlaps: usize,
    /// Built by LP classification (module `classify`) rather than by
    /// vertex clipping.
    #[serde(default)]
    pub classified: bool,
    /// Scan leaves built (see [`Leaf::scan`]; classified trees only),
    /// lattice leaves not counted.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub scan_leaves: usize,
    /// Lattice leaves built (see [`Leaf::lattice`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub lattice_leaves: usize,
    /// Reach problems (small LPs) solved by the classified construction;
    /// not recorded in law files.
    #[serde(skip)]
    pub reaches: usize,
    /// Nodes made scan leaves because the construction's work budget
    /// ([`REACHES_PER_REGION`]) was spent; not recorded in law
    /// files.
    #[serde(skip)]
    pub budget_leaves: usize,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// The point-location tree of one law: a flat arena, as emitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchTree {
    /// Unique hyperplanes: normals, `planes × n_x`, row-major (unit norm).
    pub plane_a: Vec<f64>,
    /// Unique hyperplanes: offsets.
    pub plane_b: Vec<f64>,
    /// Each region's facets as rows of the hyperplane table.
    pub region_facets: Vec<Vec<FacetRef>>,
    /// Internal nodes, root first when the root is a node.
    pub nodes: Vec<Node>,
    /// Leaves, deduplicated.
    pub leaves: Vec<Leaf>,
    /// The root.
    pub root: Child,
    /// Longest root-to-leaf path (number of hyperplane tests).
    pub depth: usize,
    /// Construction counters.
    pub stats: TreeStats,
}

impl SearchTree {
    /// Number of unique hyperplanes.
    pub fn plane_count(&self) -> usize {
        self.plane_b.len()
    }

    /// Hyperplanes used by at least one node.
    pub fn planes_in_tree(&self) -> usize {
        let mut used: Vec<usize> = self.nodes.iter().map(|n| n.plane).collect();
        used.sort_unstable();
        used.dedup();
        used.len()
    }

    /// Whether some leaf is a scan leaf ([`Leaf::scan`]).
    pub fn has_scan_leaves(&self) -> bool {
        self.leaves.iter().any(|l| l.scan)
    }

    /// The region facets a leaf's scan tests in `control()` (0 for a leaf
    /// that is not a scan leaf, or a lattice leaf).
    pub fn scanned_facets(&self, leaf: &Leaf) -> usize {
        if !leaf.scans() {
            return 0;
        }
        leaf.regions
            .iter()
            .filter_map(|r| self.region_facets.get(*r))
            .map(Vec::len)
            .sum()
    }

    /// The dearest root-to-leaf path of `control()` in the cost model that
    /// the classified tree's refinement lowers (instructions of an
    /// in-order core: module `cost`), for `n` states and `n_u` inputs; 0
    /// for a tree whose children are numbered before their node.
    pub fn worst_path_cost(&self, n: usize, n_u: usize) -> usize {
        let mut worst = 0;
        let mut stack = vec![(self.root, 0usize)];
        while let Some((c, depth)) = stack.pop() {
            match c {
                Child::Leaf(l) => {
                    if let Some(leaf) = self.leaves.get(l) {
                        let here = cost::leaf(leaf, n, n_u, self.scanned_facets(leaf));
                        worst = worst.max(cost::walk(depth, n) + here);
                    }
                }
                Child::Node(k) => {
                    // Children come after their node, so this ends.
                    if let Some(node) = self.nodes.get(k) {
                        for next in [node.below, node.above] {
                            match next {
                                Child::Node(j) if j <= k => return 0,
                                _ => stack.push((next, depth + 1)),
                            }
                        }
                    }
                }
            }
        }
        worst
    }
}
