//! The search tree by LP classification: no vertex-described polytopes, so
//! memory stays at the regions and the pending nodes' items, in any
//! dimension and for regions of any thinness.
//!
//! A node is a cell (the box cut by the tests on its path) and the regions
//! that meet it, each with a point in region ∩ cell. A split plane is chosen
//! among the facets of a sample of those regions by an estimate (the side of
//! each region's point, or both sides when the plane crosses the region's
//! inscribed ball; the side of its own facets, and of planes the path
//! already classified it against, exactly), and then each region is
//! classified exactly: by its box or its vertices (the solver's, when it
//! enumerated them) when those lie on one side, else by the small LP
//! ([`super::lp`]) that maximises (or minimises) the plane's normal over
//! region ∩ cell from the region's point; a region reaches a side when it
//! passes the plane by more than [`CLASSIFY_TOL`] there, and the LP's
//! optimum is its point in that child.
//! What a classification proves is kept with the region for its
//! descendants (a side it does not reach, points of it that spare later
//! LPs), since a child's cell lies in its parent's.
//!
//! A node whose regions carry one law is a leaf; its guards are the proved
//! inequalities of the feasible set that the cell crosses and that the
//! others do not make redundant there (LPs over the cell decide, parents'
//! answers are inherited), and a cell that no region meets is outside the
//! feasible set (a leaf without law). Above [`SCAN_LEAF_MIN_DIM`]
//! dimensions a node of a few laws is a lattice leaf (their max-min,
//! proved on the cell: [`super::lattice`]) or, when its regions have fewer
//! facets than it has laws, a scan leaf. A node that no candidate splits,
//! or past [`MAX_DEPTH`], or beyond the work budget, is a scan leaf: exact
//! whatever its regions.
//!
//! Then the worst path is refined: while the dearest leaf (its walk and
//! its leaf in instructions of an in-order core, [`super::cost`]) is a
//! lattice leaf, its node is grown again without the lattice there, and
//! the subtree is kept when its own dearest path is cheaper (looking a few
//! levels down where a split first leaves all the laws on one side),
//! within a share of the work budget and of the tree's nodes. A lattice of
//! eight laws costs about as much as sixteen tree levels there (each term
//! entry is a comparison, a select and a bit search), so deep lattice
//! leaves set the worst case, and splitting them lowers it.
//!
//! Nodes are built largest first, in waves (the largest pending node and
//! those at least half its size) whose nodes are built in parallel, with
//! the work budget shared out at a wave's start, so that where it binds it
//! runs out at the smallest nodes and the tree is the same on any number
//! of threads. The deadline is read at every node and by every region's
//! classification, and a large node's regions are classified in parallel
//! too.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use rayon::prelude::*;

use super::cost;
use super::lattice::{self, Lattice, Part, LATTICE_MAX_LAWS};
use super::lp::{dot, reach, Rows};
use super::planes::{FacetRef, PlaneTable};
use super::{Child, Leaf, Node, TreeBudget, TreeStats, TreeStop, MAX_DEPTH};
use crate::deadline::Latch;
use crate::geometry::{Bounds, Hyperplanes};
use crate::partition::AffineLaw;

/// A region passes a plane (reaches its other side) when region ∩ cell
/// holds a point beyond the plane by more than this, relative to the box's
/// largest coordinate. Facets shared by two regions are computed from two
/// KKT systems and agree to round-off (~1e-13 of that); a region part
/// thinner than this is left to the neighbour's leaf, whose law differs
/// from the region's by at most the law's slope times this width.
pub const CLASSIFY_TOL: f64 = 1e-9;

/// Two planes of the table count as one hyperplane for a region's side when
/// they agree to this (relative to the box scale, as the table's own
/// tolerance): a facet shared by two regions is computed from two KKT
/// systems, and where those are ill-conditioned the copies differ by more
/// than the table's 1e-8, so that each region would seem to cross the
/// other's copy; the region is then taken to lie on its own side, which
/// misplaces at most a sliver of this width.
pub const SAME_HYPERPLANE: f64 = 1e-6;

/// A region is placed on its side of a plane by a copy of one of its
/// facets (to [`SAME_HYPERPLANE`]) only when its inscribed radius is at
/// least this many times that width, so that what is misplaced is a
/// sliver of it; a thinner region (whose law may be steep across it) is
/// classified exactly.
const THICK_FOR_CLUSTER: f64 = 100.0;

/// The work budget of one tree: this many reach problems per region of
/// the partition (plus [`REACHES_BASE`]). A count rather than a clock, so
/// that the tree is the same on any machine. A node is split only while
/// the budget left pays for an exact split of its regions; once it does
/// not, the nodes still to be built become scan leaves (exact, slower to
/// evaluate), so the construction's work is bounded whatever the
/// partition. Where it binds (thousands of regions in many dimensions) the
/// construction's time is proportional to it and the point location's
/// cost falls slowly with it: the value trades the two (BENCHMARKS.md).
/// The lattice leaves' proofs count too: three_masses (779 regions, six
/// dimensions) needs 226,000 for a tree without scan leaves.
pub const REACHES_PER_REGION: usize = 200;

/// Reach problems every tree may spend, however few its regions.
pub const REACHES_BASE: usize = 100_000;

/// Reach problems no tree spends more of, however many its regions: about
/// five seconds of construction on two cores for six-dimensional
/// partitions (a reach problem and its share of the estimates cost ~10 µs
/// there), so that the tree of a partition that solves in seconds is
/// built in seconds too (issue 12). Past it the nodes still to be built
/// are scan leaves (exact, slower to evaluate); the shipped specs' trees
/// stay well within it.
pub const REACHES_MAX: usize = 400_000;

/// The work budget of a tree of `regions` regions: [`REACHES_PER_REGION`]
/// each plus [`REACHES_BASE`], at most [`REACHES_MAX`].
pub fn default_reaches(regions: usize) -> usize {
    REACHES_PER_REGION
        .saturating_mul(regions)
        .saturating_add(REACHES_BASE)
        .min(REACHES_MAX)
}

/// Regions whose facets are proposed as split candidates at a node: a
/// sample spread over the node's regions (all of them below this count).
const CANDIDATE_REGIONS: usize = 24;

/// The split estimate reads at most this many regions of a node (a stride
/// through them): enough to rank candidates by balance, cheap at the root
/// of a partition of tens of thousands of regions.
const ESTIMATE_SAMPLE: usize = 4096;

/// Region classifications spent per node on comparing candidates exactly
/// (the estimate's best first): a few milliseconds of LPs, which buys
/// trees far shallower than the estimate alone picks in high dimension,
/// where a facet of one region cuts through most others.
const EXACT_BUDGET: usize = 512;

/// Candidates compared exactly at a node, however many regions it has.
const EXACT_MIN: usize = 2;

/// At most this many candidates are compared exactly at a small node: past
/// the estimate's best dozen the exact split rarely improves, while small
/// nodes are most of a tree's nodes.
const EXACT_MAX: usize = 6;

/// Up to this dimension a node of several laws is always split (a scan
/// leaf only where no candidate splits, past [`MAX_DEPTH`] or the budget):
/// there a facet cuts few neighbours, so the single-law tree stays small
/// (spring_tracking, four dimensions: 164 KB of tables against 136 KB with
/// scan leaves, for a worst case of 234 operations against 2,484 and a
/// mean of 11 dot products against 181; BENCHMARKS.md). Above it, a node
/// of at most [`LATTICE_MAX_LAWS`] laws is a lattice leaf where its max-min
/// is proved ([`super::lattice`]), and a scan leaf where its regions have
/// no more facets than the lattice would evaluate laws: in many dimensions
/// a facet of one region cuts through its neighbours, so that the subtree
/// below a handful of laws has hundreds of nodes.
pub const SCAN_LEAF_MIN_DIM: usize = 4;

/// The refinement of the worst path ([`Builder::refine`]) may spend this
/// fraction (one part in it) of the tree's work budget on top, and add as
/// many of the tree's nodes (plus [`REFINE_MIN_NODES`]): it halves the
/// worst path of most six- to eight-dimensional corpus trees, but left to
/// itself it doubles their tables, while the first quarter of the nodes
/// buys most of the gain (BENCHMARKS.md).
const REFINE_SHARE: usize = 4;

/// Nodes the refinement may add to any tree, however small (a few
/// kilobytes of tables).
const REFINE_MIN_NODES: usize = 256;

/// Levels below a refined node at which its subtree's costliest leaf is
/// refined in turn before the subtree is judged: a split often leaves one
/// child with all of the node's laws (a test dearer), and its split then
/// takes some away.
const REFINE_LOOKAHEAD: usize = 3;

/// Nodes built at once in a wave, at most: enough for two cores to share
/// small nodes, few enough that the budget is shared out often.
const WAVE_NODES: usize = 64;

/// Points of region ∩ cell an item keeps besides its own (the latest
/// reach optima): each spares the LP of a later side it lies beyond, at
/// the cost of a dot product per side asked.
const WITNESSES: usize = 8;

/// Classifications at a node (items times candidates) from which its items
/// are classified in parallel: below this the rayon
/// hand-over costs more than the LPs.
const PARALLEL_ITEMS: usize = 64;

/// Region sides estimated per node (candidates times sampled regions)
/// from which the estimate runs in parallel: below, a few microseconds
/// of work, less than the hand-over to rayon.
const PARALLEL_ESTIMATES: usize = 4096;

/// One region of the tree's input, with a point strictly inside it.
pub(crate) struct Region<'a> {
    /// `rows × n`, row-major, unit rows.
    pub a: &'a [f64],
    pub b: &'a [f64],
    pub law: usize,
    /// Its facets in the plane table.
    pub facets: &'a [FacetRef],
    /// A point inside it and the radius of a ball about it inside it.
    pub centre: Vec<f64>,
    pub radius: f64,
    /// A box around it (the region box when no tighter one is known).
    pub bb_lo: Vec<f64>,
    pub bb_hi: Vec<f64>,
    /// Its vertices within the region box, `count × n` row-major (empty
    /// when they were not enumerated: too many, or too thin to clip).
    pub vertices: Vec<f64>,
}

impl Region<'_> {
    /// Whether the region box was all that is known of its extent.
    fn bounded_by(&self, region: &Bounds) -> bool {
        self.bb_lo != region.lo || self.bb_hi != region.hi
    }
}

/// A region at a node: its point in region ∩ cell, and what the path's
/// classifications proved of region ∩ cell. Both carry to the children:
/// a child's cell lies in its parent's, so a side that region ∩ cell does
/// not reach stays unreached, and a point of it that the split plane
/// leaves in the child stays a point of it there.
#[derive(Clone)]
struct Item {
    region: usize,
    point: Vec<f64>,
    /// Further points of region ∩ cell (reach optima), at most
    /// [`WITNESSES`], the latest last.
    witnesses: Vec<Vec<f64>>,
    /// Sorted `(plane, above)`: region ∩ cell does not pass that side of
    /// the plane by more than the tolerance.
    unreached: Vec<(usize, bool)>,
}

impl Item {
    fn new(region: usize, point: Vec<f64>) -> Self {
        Item {
            region,
            point,
            witnesses: Vec::new(),
            unreached: Vec::new(),
        }
    }
}

/// A test on the path to a node: the cell lies on `below` of `plane`.
#[derive(Clone, Copy)]
struct Cut {
    plane: usize,
    below: bool,
}

struct Builder<'a> {
    planes: &'a PlaneTable,
    regions: &'a [Region<'a>],
    /// The law table (the regions' `law` index it).
    laws: &'a [AffineLaw],
    /// The region box.
    region: &'a Bounds,
    tol: f64,
    /// The box's largest coordinate: the unit of the reach problems.
    scale: f64,
    /// The deadline, read at every node and by every item's
    /// classification (so that a node of thousands of regions stops within
    /// milliseconds too).
    deadline: Latch,
    stopped: bool,
    nodes: Vec<Node>,
    leaves: BTreeMap<Leaf, usize>,
    depth: usize,
    stats: TreeStats,
    /// Per plane: whether regions of different laws have it as a facet (a
    /// law boundary); planes between regions of one law split nothing.
    boundary: Vec<bool>,
    /// Per plane: its hyperplane to [`SAME_HYPERPLANE`] (an index and the
    /// orientation relative to it).
    cluster: Vec<FacetRef>,
    /// Per region, the sides of its own facets ([`own_sides`]).
    own: Vec<OwnSides>,
    /// Reach problems solved so far (classification runs in parallel).
    reaches: AtomicUsize,
    /// Reach problems the whole tree may spend.
    work: usize,
    /// Nodes the refinement may grow the tree to.
    max_nodes: usize,
}

/// A node still to be built: its items, the tests on its path, the guards
/// live in its parent, its depth and where it hangs (None: the root; else
/// its parent and whether it is the child below).
struct Pending {
    items: Vec<Item>,
    path: Vec<Cut>,
    guards: Vec<FacetRef>,
    depth: usize,
    slot: Option<(usize, bool)>,
    /// Whether the node may be a lattice leaf (not when it is refined:
    /// [`Builder::refine`]).
    lattice: bool,
}

/// A leaf as made by [`Builder::grow`]: its path's cost (the walk to it and
/// the leaf in the refinement's cost model, [`super::cost`]), and for a
/// lattice leaf its node, to be split instead if that lowers the tree's
/// worst path.
struct LeafMade {
    cost: usize,
    node: Option<Pending>,
}

/// The regions a node's split estimate reads, laid out for the estimate:
/// per sampled item its law (numbered densely within the sample), its box as centre and half-widths, and (when
/// its box is the region box) its inscribed ball's centre with its point;
/// and every side known exactly, as `(key, clustered, item, above)` sorted
/// (the key a cluster's plane for a clustered region's own facet, else a
/// plane of the table).
#[derive(Default)]
struct Sample {
    law: Vec<usize>,
    laws: usize,
    mid: Vec<f64>,
    half: Vec<f64>,
    bounded: Vec<bool>,
    guess: Vec<f64>,
    radius: Vec<f64>,
    known: Vec<(usize, bool, u32, bool)>,
}

/// What [`Builder::node`] makes of a node.
enum Made {
    /// The deadline passed before the node was built.
    Stopped,
    /// A leaf of the items' one law (none: outside the feasible set), with
    /// its guards.
    Leaf(Vec<Item>, Vec<FacetRef>),
    /// A scan leaf; `true` when the work budget made it one.
    Scan(Vec<Item>, Vec<FacetRef>, bool),
    /// A lattice leaf of the items' laws, with its guards.
    Lattice(Vec<Item>, Vec<FacetRef>, Lattice),
    Split {
        plane: usize,
        below: Vec<Item>,
        above: Vec<Item>,
        guards: Vec<FacetRef>,
    },
}

/// The built tree's parts: nodes, leaves, root, depth and counters.
pub(crate) struct Built {
    pub nodes: Vec<Node>,
    pub leaves: Vec<Leaf>,
    pub root: Child,
    pub depth: usize,
    pub stats: TreeStats,
}

/// A candidate split: its score, plane, and each item's sides of it.
type Split = ([usize; 3], usize, Vec<Sides>);

/// The items of a split's two children, below and above.
type Children = (Vec<Item>, Vec<Item>);

/// A region's points below and above a plane (None: it does not reach).
type Sides = (Option<Vec<f64>>, Option<Vec<f64>>);

/// Builds the tree (see the module docs). `guards` are the proved
/// inequalities of the feasible set as planes of `planes`; `laws` the law
/// table.
pub(crate) fn build(
    planes: &PlaneTable,
    regions: &[Region<'_>],
    laws: &[AffineLaw],
    guards: &[FacetRef],
    region: &Bounds,
    budget: &TreeBudget,
) -> Result<Built, TreeStop> {
    let scale = box_scale(region);
    let cluster = clusters(planes);
    let own = regions
        .iter()
        .map(|r| own_sides(r, &cluster, scale))
        .collect();
    let mut b = Builder {
        planes,
        regions,
        laws,
        region,
        tol: CLASSIFY_TOL * scale,
        scale,
        deadline: Latch::new(budget.deadline),
        stopped: false,
        nodes: Vec::new(),
        leaves: BTreeMap::new(),
        depth: 0,
        stats: TreeStats {
            feasible_set_facets: guards.len(),
            classified: true,
            ..TreeStats::default()
        },
        boundary: law_boundaries(planes.len(), regions),
        own,
        cluster,
        reaches: AtomicUsize::new(0),
        work: budget
            .max_reaches
            .unwrap_or_else(|| default_reaches(regions.len())),
        max_nodes: usize::MAX,
    };
    let items: Vec<Item> = regions
        .iter()
        .enumerate()
        .map(|(r, reg)| Item::new(r, reg.centre.clone()))
        .collect();
    let mut made = Vec::new();
    let root = Pending {
        items,
        path: Vec::new(),
        guards: guards.to_vec(),
        depth: 0,
        slot: None,
        lattice: true,
    };
    let mut root = b.grow(root, &mut made);
    if !b.stopped && budget.refine {
        b.work = b.work.saturating_add(b.work / REFINE_SHARE);
        b.max_nodes = b.nodes.len() + b.nodes.len() / REFINE_SHARE + REFINE_MIN_NODES;
        root = b.refine(root, made);
    }
    if b.stopped {
        return Err(TreeStop::Time);
    }
    b.stats.reaches = b.reaches.load(Ordering::Relaxed);
    let mut leaves: Vec<(usize, Leaf)> = b.leaves.into_iter().map(|(l, i)| (i, l)).collect();
    leaves.sort_by_key(|(i, _)| *i);
    let leaves: Vec<Leaf> = leaves.into_iter().map(|(_, l)| l).collect();
    let (nodes, leaves, root) = reachable_leaves(b.nodes, leaves, root);
    let mut stats = b.stats;
    stats.lattice_leaves = leaves.iter().filter(|l| l.lattice.is_some()).count();
    stats.scan_leaves = leaves.iter().filter(|l| l.scans()).count();
    Ok(Built {
        nodes,
        leaves,
        root,
        depth: b.depth,
        stats,
    })
}

/// The tree with only the leaves that its nodes reach (a refined lattice
/// leaf is no longer reached), renumbered in their order.
fn reachable_leaves(
    mut nodes: Vec<Node>,
    leaves: Vec<Leaf>,
    root: Child,
) -> (Vec<Node>, Vec<Leaf>, Child) {
    let mut used = vec![false; leaves.len()];
    let mark = |c: Child, used: &mut Vec<bool>| {
        if let Child::Leaf(l) = c {
            used[l] = true;
        }
    };
    mark(root, &mut used);
    for n in &nodes {
        mark(n.below, &mut used);
        mark(n.above, &mut used);
    }
    let mut number = vec![0; leaves.len()];
    let mut kept = Vec::with_capacity(leaves.len());
    for (l, (leaf, used)) in leaves.into_iter().zip(&used).enumerate() {
        if *used {
            number[l] = kept.len();
            kept.push(leaf);
        }
    }
    let renumber = |c: Child| match c {
        Child::Leaf(l) => Child::Leaf(number[l]),
        node => node,
    };
    for n in &mut nodes {
        n.below = renumber(n.below);
        n.above = renumber(n.above);
    }
    (nodes, kept, renumber(root))
}

/// The score of a split from the laws of the regions on each side (with
/// repeats, any order): max regions on a side, max distinct laws on a
/// side, distinct laws on both sides together; lower is better. Regions
/// first (Tøndel, Johansen and Bemporad's balance): in five and six
/// dimensions a split by the balance of laws leaves one side with most
/// regions again and again, so that trees grow deep (three_masses: depth
/// 41 against 29 for the same exact tree; BENCHMARKS.md).
fn score(below: &mut Vec<usize>, above: &mut Vec<usize>) -> [usize; 3] {
    let items = below.len().max(above.len());
    below.sort_unstable();
    below.dedup();
    above.sort_unstable();
    above.dedup();
    [
        items,
        below.len().max(above.len()),
        below.len() + above.len(),
    ]
}

/// The box's largest coordinate magnitude (positive).
fn box_scale(region: &Bounds) -> f64 {
    region
        .lo
        .iter()
        .chain(&region.hi)
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE)
}

/// Each plane's hyperplane up to [`SAME_HYPERPLANE`].
fn clusters(planes: &PlaneTable) -> Vec<FacetRef> {
    let mut table = PlaneTable::with_tolerance(planes.n, planes.scale(), SAME_HYPERPLANE);
    (0..planes.len())
        .map(|k| table.intern(planes.normal(k), planes.b[k]))
        .collect()
}

/// A region's own facets as sides: whether they are matched by cluster
/// (the region is thick enough, [`THICK_FOR_CLUSTER`]), and sorted by key
/// (the cluster's plane, else the facet's own plane) whether the region
/// lies above the key's plane (the first facet of each key, in facet
/// order).
type OwnSides = (bool, Vec<(usize, bool)>);

/// The [`OwnSides`] of a region: a region not much wider than the
/// clusters' width could lie wholly beyond a copy of its facet, so there
/// only the facet itself counts.
fn own_sides(reg: &Region<'_>, cluster: &[FacetRef], scale: f64) -> OwnSides {
    let clustered = reg.radius >= THICK_FOR_CLUSTER * SAME_HYPERPLANE * scale;
    let mut sides: Vec<(usize, bool)> = reg
        .facets
        .iter()
        .map(|f| {
            if clustered {
                // The region lies on its facet's `flip` side of the
                // facet's plane, so on `flip ^ g.flip` of the cluster's.
                let g = cluster[f.plane];
                (g.plane, f.flip ^ g.flip)
            } else {
                (f.plane, f.flip)
            }
        })
        .collect();
    // Stable: the first facet of each key stays first.
    sides.sort_by_key(|s| s.0);
    sides.dedup_by_key(|s| s.0);
    (clustered, sides)
}

/// Per plane of the table, whether it is a facet of regions of at least
/// two laws.
fn law_boundaries(planes: usize, regions: &[Region<'_>]) -> Vec<bool> {
    let mut first: Vec<Option<usize>> = vec![None; planes];
    let mut boundary = vec![false; planes];
    for r in regions {
        for f in r.facets {
            match first[f.plane] {
                None => first[f.plane] = Some(r.law),
                Some(l) if l != r.law => boundary[f.plane] = true,
                Some(_) => {}
            }
        }
    }
    boundary
}

/// Where a region lies with respect to a plane (estimated or exact).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    Below,
    Above,
    Both,
}

impl Builder<'_> {
    /// The side of a plane region `r` lies on when the plane is (to
    /// [`SAME_HYPERPLANE`]) one of its own facets.
    fn own_side(&self, r: usize, plane: usize) -> Option<Side> {
        let c = self.cluster[plane];
        let (clustered, sides) = &self.own[r];
        let key = if *clustered { c.plane } else { plane };
        let k = sides.binary_search_by_key(&key, |s| s.0).ok()?;
        // Relative to `plane` through their shared hyperplane.
        let above = sides[k].1 ^ (*clustered && c.flip);
        Some(if above { Side::Above } else { Side::Below })
    }

    /// The side of a plane the region's box lies on (beyond the tolerance),
    /// if it lies on one.
    fn box_side(&self, reg: &Region<'_>, plane: usize) -> Option<Side> {
        let a = self.planes.normal(plane);
        let (mut lo, mut hi) = (-self.planes.b[plane], -self.planes.b[plane]);
        for ((a, l), h) in a.iter().zip(&reg.bb_lo).zip(&reg.bb_hi) {
            let (p, q) = (a * l, a * h);
            lo += p.min(q);
            hi += p.max(q);
        }
        if hi <= self.tol {
            Some(Side::Below)
        } else if lo >= -self.tol {
            Some(Side::Above)
        } else {
            None
        }
    }

    /// The side of a plane the region's vertices lie on (none beyond the
    /// tolerance on the other side), if they lie on one: then so does
    /// region ∩ cell, a subset of the region, and no LP is needed.
    fn vertex_side(&self, reg: &Region<'_>, plane: usize) -> Option<Side> {
        let n = self.planes.n;
        if reg.vertices.is_empty() {
            return None;
        }
        let (mut up, mut down) = (false, false);
        for v in reg.vertices.chunks_exact(n) {
            let d = self.planes.value(plane, v);
            up |= d > self.tol;
            down |= d < -self.tol;
            if up && down {
                return None;
            }
        }
        Some(if up { Side::Above } else { Side::Below })
    }

    /// A point of the polytope `rows` (which holds `p`) beyond `plane` by
    /// more than the tolerance, above it or below it: [`reach`] in the
    /// box's unit, counted against the work budget.
    fn reach_beyond(
        &self,
        rows: &Rows,
        p: &[f64],
        plane: usize,
        above: bool,
    ) -> Result<Option<Vec<f64>>, ()> {
        self.reaches.fetch_add(1, Ordering::Relaxed);
        let (a, b) = (self.planes.normal(plane), self.planes.b[plane]);
        // Above: a·x ≥ b + tol; below: −a·x ≥ −(b − tol).
        if above {
            reach(rows, p, a, b + self.tol, self.scale)
        } else {
            let neg: Vec<f64> = a.iter().map(|x| -x).collect();
            reach(rows, p, &neg, -(b - self.tol), self.scale)
        }
    }

    fn out_of_time(&mut self) -> bool {
        self.stopped |= self.deadline.passed();
        self.stopped
    }

    /// Reach problems solved so far.
    fn spent(&self) -> usize {
        self.reaches.load(Ordering::Relaxed)
    }

    /// Builds the tree from the root, largest pending node first (most
    /// regions, then the earliest made), in waves: the largest pending node
    /// and those at least half its size (at most [`WAVE_NODES`]) are built
    /// at once, in parallel, with the work budget shared out at the wave's
    /// start, so that where it binds it runs out at the smallest nodes and
    /// the tree does not depend on the threads.
    fn grow(&mut self, root: Pending, leaves_made: &mut Vec<LeafMade>) -> Child {
        let mut pending: Vec<Option<Pending>> = Vec::new();
        let mut queue: BinaryHeap<(usize, Reverse<usize>)> = BinaryHeap::new();
        let enqueue = |pending: &mut Vec<Option<Pending>>,
                       queue: &mut BinaryHeap<(usize, Reverse<usize>)>,
                       node: Pending| {
            queue.push((node.items.len(), Reverse(pending.len())));
            pending.push(Some(node));
        };
        enqueue(&mut pending, &mut queue, root);
        let mut root = Child::Leaf(0);
        while let Some((top, Reverse(first))) = queue.pop() {
            if self.out_of_time() {
                break;
            }
            let mut wave: Vec<Pending> = pending[first].take().into_iter().collect();
            while let Some(&(size, Reverse(k))) = queue.peek() {
                if wave.len() >= WAVE_NODES || 2 * size < top {
                    break;
                }
                queue.pop();
                wave.extend(pending[k].take());
            }
            // A node may split while the budget left at the wave's start
            // pays two reach problems per region of it and of every larger
            // node of the wave.
            let left = self.work.saturating_sub(self.spent());
            let mut reserved = 0usize;
            let affordable: Vec<bool> = wave
                .iter()
                .map(|p| {
                    reserved = reserved.saturating_add(2 * p.items.len());
                    reserved <= left
                })
                .collect();
            let made_nodes: Vec<Made> = {
                let this = &*self;
                let work = |(p, afford): (&mut Pending, &bool)| {
                    this.node(
                        std::mem::take(&mut p.items),
                        &p.path,
                        std::mem::take(&mut p.guards),
                        (p.depth, p.lattice),
                        *afford,
                    )
                };
                if wave.len() > 1 {
                    wave.par_iter_mut().zip(&affordable).map(work).collect()
                } else {
                    wave.iter_mut().zip(&affordable).map(work).collect()
                }
            };
            for (node, made_node) in wave.into_iter().zip(made_nodes) {
                self.depth = self.depth.max(node.depth);
                let walk = cost::walk(node.depth, self.planes.n);
                // A leaf's child, its cost and (a lattice leaf) its node.
                let (child, made) = match made_node {
                    Made::Stopped => {
                        self.stopped = true;
                        (Child::Leaf(0), None)
                    }
                    Made::Leaf(items, guards) => {
                        let (child, cost) = self.leaf(&items, guards);
                        (child, Some((cost, None)))
                    }
                    Made::Scan(items, guards, budget) => {
                        self.stats.budget_leaves += usize::from(budget);
                        let (child, cost) = self.scan_leaf(&items, guards, None);
                        (child, Some((cost, None)))
                    }
                    Made::Lattice(mut items, guards, lattice) => {
                        let (child, cost) = self.scan_leaf(&items, guards.clone(), Some(lattice));
                        // Kept to be split instead: the points stay, the
                        // witnesses (a cache) go.
                        for it in &mut items {
                            it.witnesses = Vec::new();
                        }
                        let again = Pending {
                            items,
                            path: node.path.clone(),
                            guards,
                            depth: node.depth,
                            slot: node.slot,
                            lattice: false,
                        };
                        (child, Some((cost, Some(again))))
                    }
                    Made::Split {
                        plane,
                        below,
                        above,
                        guards,
                    } => {
                        let id = self.nodes.len();
                        self.nodes.push(Node {
                            plane,
                            below: Child::Leaf(0),
                            above: Child::Leaf(0),
                        });
                        for (items, is_below) in [(below, true), (above, false)] {
                            let mut path = node.path.clone();
                            path.push(Cut {
                                plane,
                                below: is_below,
                            });
                            enqueue(
                                &mut pending,
                                &mut queue,
                                Pending {
                                    items,
                                    path,
                                    guards: guards.clone(),
                                    depth: node.depth + 1,
                                    slot: Some((id, is_below)),
                                    lattice: true,
                                },
                            );
                        }
                        (Child::Node(id), None)
                    }
                };
                if let Some((cost, again)) = made {
                    leaves_made.push(LeafMade {
                        cost: walk + cost,
                        node: again,
                    });
                }
                self.hang(&mut root, node.slot, child);
            }
            if self.stopped {
                break;
            }
        }
        root
    }

    /// Lowers the tree's worst path (its cost, [`LeafMade::cost`]) by
    /// splitting the lattice leaves on it: while the costliest leaf is a
    /// lattice leaf, its node is grown again without the lattice there
    /// (its children may be lattice leaves of fewer laws), and the subtree
    /// replaces the leaf when its own costliest path is cheaper. It stops
    /// at the first costliest leaf that this does not make cheaper (that
    /// leaf then sets the worst path), at a leaf no dearer than one that
    /// cannot be split, or once the budget or the deadline is spent.
    fn refine(&mut self, mut root: Child, made: Vec<LeafMade>) -> Child {
        // The lattice leaves' nodes by cost (the costliest first, then the
        // earliest made), and the costliest of the other leaves.
        struct Candidates {
            nodes: Vec<Option<Pending>>,
            queue: BinaryHeap<(usize, Reverse<usize>)>,
            floor: usize,
        }
        impl Candidates {
            fn add(&mut self, made: Vec<LeafMade>) {
                for m in made {
                    match m.node {
                        Some(p) => {
                            self.queue.push((m.cost, Reverse(self.nodes.len())));
                            self.nodes.push(Some(p));
                        }
                        None => self.floor = self.floor.max(m.cost),
                    }
                }
            }
        }
        let mut c = Candidates {
            nodes: Vec::new(),
            queue: BinaryHeap::new(),
            floor: 0,
        };
        c.add(made);
        while let Some((cost, Reverse(k))) = c.queue.pop() {
            if cost <= c.floor
                || self.out_of_time()
                || self.spent() >= self.work
                || self.nodes.len() >= self.max_nodes
            {
                break;
            }
            let Some(mut node) = c.nodes[k].take() else {
                break;
            };
            // Grown as a root (its slot is set here, once it is kept).
            let slot = node.slot.take();
            let Some((child, sub)) = self.improve(node, cost, REFINE_LOOKAHEAD) else {
                break;
            };
            self.hang(&mut root, slot, child);
            c.add(sub);
        }
        root
    }

    /// The subtree of a lattice leaf's node grown without the lattice at
    /// its root (as a root: `node.slot` is None), whose costliest path is
    /// cheaper than `limit`; the costliest leaf of the subtree is improved
    /// the same way, at most `lookahead` levels down, while it is not. None
    /// (and nothing added to the tree) when that fails, or once the
    /// deadline has passed.
    fn improve(
        &mut self,
        node: Pending,
        limit: usize,
        lookahead: usize,
    ) -> Option<(Child, Vec<LeafMade>)> {
        let (n_nodes, n_leaves, depth, stats) = (
            self.nodes.len(),
            self.leaves.len(),
            self.depth,
            self.stats.clone(),
        );
        let mut sub = Vec::new();
        let mut child = self.grow(node, &mut sub);
        loop {
            if self.stopped {
                return None;
            }
            if self.nodes.len() > self.max_nodes {
                break;
            }
            let worst = (0..sub.len()).max_by_key(|&i| (sub[i].cost, Reverse(i)));
            let Some(w) = worst else { break };
            if sub[w].cost < limit {
                return Some((child, sub));
            }
            let mut node = match sub[w].node.take() {
                Some(node) if lookahead > 0 && self.spent() < self.work => node,
                _ => break,
            };
            let slot = node.slot.take();
            let Some((below, more)) = self.improve(node, limit, lookahead - 1) else {
                break;
            };
            self.hang(&mut child, slot, below);
            sub.swap_remove(w);
            sub.extend(more);
        }
        self.nodes.truncate(n_nodes);
        self.leaves.retain(|_, id| *id < n_leaves);
        self.depth = depth;
        self.stats = stats;
        None
    }

    /// What the node is: a leaf of one law (or none), a scan leaf, or its
    /// split (the children's items and the live guards they inherit);
    /// `affordable`: the work budget pays for a split.
    fn node(
        &self,
        items: Vec<Item>,
        path: &[Cut],
        guards: Vec<FacetRef>,
        (depth, lattice_ok): (usize, bool),
        affordable: bool,
    ) -> Made {
        if self.deadline.passed() {
            return Made::Stopped;
        }
        let guards = self.live_guards(&items, path, guards);
        let labels = self.labels(&items);
        if labels <= 1 {
            return Made::Leaf(items, guards);
        }
        // Each item's rows of region ∩ cell, built once for the lattice
        // proof and all split candidates.
        let cached: Vec<OnceLock<Rows>> = items.iter().map(|_| OnceLock::new()).collect();
        if lattice_ok && self.planes.n > SCAN_LEAF_MIN_DIM && labels <= LATTICE_MAX_LAWS {
            let facets: usize = items
                .iter()
                .map(|i| self.regions[i.region].facets.len())
                .sum();
            if facets <= self.outputs() * labels {
                return Made::Scan(items, guards, false);
            }
            if affordable {
                if let Some(lattice) = self.lattice(&items, &cached, path) {
                    return Made::Lattice(items, guards, lattice);
                }
            }
        }
        // A path this long, or a node that no candidate splits (regions
        // that overlap within the tolerance): the scan decides exactly.
        if depth >= MAX_DEPTH {
            return Made::Scan(items, guards, false);
        }
        // Too little of the budget left for an exact split of these regions
        // (two reach problems each at most): a scan leaf.
        if !affordable {
            return Made::Scan(items, guards, true);
        }
        // The best of the estimate's first candidates by the score of
        // their exact split; a split must leave some region out of a child.
        let mut items = items;
        let mut split: Option<Split> = None;
        let exact = (EXACT_BUDGET / items.len().max(1)).clamp(EXACT_MIN, EXACT_MAX);
        let stride = items.len().div_ceil(CANDIDATE_REGIONS).max(1);
        let candidates = self.candidates(&items, path, stride);
        // Each item is classified against the first `exact` candidates in
        // turn, so that what one classification proves saves the next its
        // LP; items in parallel (the answers and their count do not depend
        // on the order).
        let first = exact.min(candidates.len());
        let per_item = self.for_items(&mut items, &cached, first, |it, rows| {
            if self.deadline.passed() {
                return Vec::new();
            }
            candidates[..first]
                .iter()
                .map(|&plane| self.classify(it, rows, path, plane))
                .collect::<Vec<Sides>>()
        });
        if self.deadline.passed() {
            return Made::Stopped;
        }
        let mut columns: Vec<Vec<Sides>> = (0..first)
            .map(|_| Vec::with_capacity(per_item.len()))
            .collect();
        for row in per_item {
            for (column, sides) in columns.iter_mut().zip(row) {
                column.push(sides);
            }
        }
        for (&plane, sides) in candidates.iter().zip(columns) {
            self.consider(&mut split, &items, plane, sides);
        }
        // Past the first ones, the next is classified only while no split
        // has been found; when none of the sampled regions' facets splits,
        // every region's.
        self.until_split(&mut split, &mut items, &cached, path, &candidates[first..]);
        if split.is_none() && stride > 1 {
            let mut every = self.candidates(&items, path, 1);
            every.retain(|p| !candidates.contains(p));
            self.until_split(&mut split, &mut items, &cached, path, &every);
        }
        if self.deadline.passed() {
            return Made::Stopped;
        }
        let Some((_, plane, sides)) = split else {
            return Made::Scan(items, guards, false);
        };
        let (below, above) = self.children(&items, sides, plane);
        Made::Split {
            plane,
            below,
            above,
            guards,
        }
    }

    /// The proved lattice of the items' laws on the cell, if any
    /// ([`lattice::prove`]; its reach problems count against the budget,
    /// and once the deadline has passed each is undecided, so that the
    /// proof fails at once and the node stops).
    fn lattice(&self, items: &[Item], rows: &[OnceLock<Rows>], path: &[Cut]) -> Option<Lattice> {
        let parts: Vec<Part<'_>> = items
            .iter()
            .zip(rows)
            .map(|(it, rows)| {
                let reg = &self.regions[it.region];
                Part {
                    law: reg.law,
                    rows: rows.get_or_init(|| self.rows(Some(it.region), path)),
                    point: &it.point,
                    vertices: &reg.vertices,
                }
            })
            .collect();
        let reach_in = |rows: &Rows, p: &[f64], h: &[f64], beta: f64| {
            if self.deadline.passed() {
                return Err(());
            }
            self.reaches.fetch_add(1, Ordering::Relaxed);
            reach(rows, p, h, beta, self.scale).map(|p| p.is_some())
        };
        lattice::prove(&parts, self.laws, self.planes.n, self.scale, &reach_in)
    }

    fn labels(&self, items: &[Item]) -> usize {
        let mut laws: Vec<usize> = items.iter().map(|i| self.regions[i.region].law).collect();
        laws.sort_unstable();
        laws.dedup();
        laws.len()
    }

    /// The rows of region ∩ cell (`region` None: the cell alone): the
    /// region's own rows, then the path's tests except those on the
    /// region's own facet planes (the same hyperplane twice makes a
    /// degenerate problem).
    fn rows(&self, region: Option<usize>, path: &[Cut]) -> Rows {
        let n = self.planes.n;
        let own_rows = region.map_or(0, |r| self.regions[r].b.len());
        let mut rows = Rows::with_capacity(n, own_rows + path.len() + 2 * n + 1);
        let own: &[FacetRef] = match region {
            Some(r) => {
                let reg = &self.regions[r];
                for (i, b) in reg.b.iter().enumerate() {
                    rows.push(&reg.a[i * n..(i + 1) * n], *b);
                }
                reg.facets
            }
            None => &[],
        };
        for c in path {
            if own.iter().any(|f| f.plane == c.plane) {
                continue;
            }
            let (a, b) = (self.planes.normal(c.plane), self.planes.b[c.plane]);
            if c.below {
                rows.push(a, b);
            } else {
                rows.push_neg(a, b);
            }
        }
        rows.push_box(&self.region.lo, &self.region.hi);
        rows
    }

    /// Candidate planes, best estimated balance first: facets of every
    /// `stride`-th region of the node, not on the path.
    fn candidates(&self, items: &[Item], path: &[Cut], stride: usize) -> Vec<usize> {
        let gather = |law_boundaries_only: bool| -> Vec<usize> {
            let mut c: Vec<usize> = items
                .iter()
                .step_by(stride)
                .flat_map(|i| self.regions[i.region].facets.iter().map(|f| f.plane))
                .filter(|p| !law_boundaries_only || self.boundary[*p])
                .filter(|p| !path.iter().any(|c| c.plane == *p))
                .collect();
            c.sort_unstable();
            c.dedup();
            c
        };
        let mut cands = gather(true);
        if cands.is_empty() {
            cands = gather(false);
        }
        let sample_stride = items.len().div_ceil(ESTIMATE_SAMPLE).max(1);
        let sample = self.sample(items.iter().step_by(sample_stride));
        let estimate = |p: usize| (self.estimate(&sample, p), p);
        let mut scored: Vec<([usize; 3], usize)> =
            if cands.len() * sample.law.len() >= PARALLEL_ESTIMATES {
                cands.into_par_iter().map(estimate).collect()
            } else {
                cands.into_iter().map(estimate).collect()
            };
        scored.sort_unstable();
        scored.into_iter().map(|(_, p)| p).collect()
    }

    /// The [`Sample`] of `items`.
    fn sample<'i>(&self, items: impl Iterator<Item = &'i Item>) -> Sample {
        let n = self.planes.n;
        let mut sample = Sample::default();
        for (j, it) in items.enumerate() {
            let reg = &self.regions[it.region];
            sample.law.push(reg.law);
            for (l, h) in reg.bb_lo.iter().zip(&reg.bb_hi) {
                sample.mid.push(0.5 * (l + h));
                sample.half.push(0.5 * (h - l));
            }
            let bounded = reg.bounded_by(self.region);
            sample.bounded.push(bounded);
            if bounded {
                sample.guess.extend(std::iter::repeat_n(0.0, 2 * n));
                sample.radius.push(0.0);
            } else {
                sample.guess.extend_from_slice(&reg.centre);
                sample.guess.extend_from_slice(&it.point);
                sample.radius.push(reg.radius);
            }
            let j = j as u32;
            let (clustered, own) = &self.own[it.region];
            sample
                .known
                .extend(own.iter().map(|&(key, above)| (key, *clustered, j, above)));
            // Unreached above: below, and the other way round.
            sample.known.extend(
                it.unreached
                    .iter()
                    .map(|&(plane, above)| (plane, false, j, !above)),
            );
        }
        sample.known.sort_unstable();
        let mut laws = sample.law.clone();
        laws.sort_unstable();
        laws.dedup();
        for law in &mut sample.law {
            *law = laws.partition_point(|l| l < law);
        }
        sample.laws = laws.len();
        sample
    }

    /// The estimated [`score`] of a plane (lower is better): each sampled
    /// region's side from its own facets or the path's classifications,
    /// its box, or (when only the region box is known of it) its inscribed
    /// ball and point; a plane that leaves every sampled region on one side
    /// scores worst.
    fn estimate(&self, sample: &Sample, plane: usize) -> [usize; 3] {
        let n = self.planes.n;
        let a = self.planes.normal(plane);
        let b = self.planes.b[plane];
        let c = self.cluster[plane];
        // The exactly known sides, by sample index: the cluster's plane for
        // clustered regions' facets (relative to it), the plane itself for
        // the rest.
        let range = |key: (usize, bool)| {
            let from = sample.known.partition_point(|k| (k.0, k.1) < key);
            let to = sample.known.partition_point(|k| (k.0, k.1) <= key);
            &sample.known[from..to]
        };
        let mut known: Vec<(u32, bool)> = range((c.plane, true))
            .iter()
            .map(|k| (k.2, k.3 ^ c.flip))
            .chain(range((plane, false)).iter().map(|k| (k.2, k.3)))
            .collect();
        known.sort_unstable_by_key(|k| k.0);
        let mut known = known.into_iter().peekable();
        // The laws on each side as bit sets over the sample's laws.
        let words = sample.laws.div_ceil(64);
        let mut below = vec![0u64; words];
        let mut above = vec![0u64; words];
        let (mut n_below, mut n_above) = (0usize, 0usize);
        for (j, &law) in sample.law.iter().enumerate() {
            let mut exact = None;
            while let Some(&(k, up)) = known.peek() {
                if k as usize > j {
                    break;
                }
                exact.get_or_insert(up);
                known.next();
            }
            let side = match exact {
                Some(true) => Side::Above,
                Some(false) => Side::Below,
                None => {
                    let (mid, half) = (&sample.mid[j * n..][..n], &sample.half[j * n..][..n]);
                    let v = dot(a, mid) - b;
                    let spread: f64 = a.iter().zip(half).map(|(a, h)| a.abs() * h).sum();
                    if v + spread <= self.tol {
                        Side::Below
                    } else if v - spread >= -self.tol {
                        Side::Above
                    } else if sample.bounded[j] {
                        Side::Both
                    } else {
                        // Only the region box is known: the inscribed ball
                        // and the region's point guess.
                        let guess = &sample.guess[2 * j * n..][..2 * n];
                        if (dot(a, &guess[..n]) - b).abs() < sample.radius[j] {
                            Side::Both
                        } else if dot(a, &guess[n..]) - b <= 0.0 {
                            Side::Below
                        } else {
                            Side::Above
                        }
                    }
                }
            };
            let bit = 1u64 << (law % 64);
            if side != Side::Above {
                below[law / 64] |= bit;
                n_below += 1;
            }
            if side != Side::Below {
                above[law / 64] |= bit;
                n_above += 1;
            }
        }
        if n_below == 0 || n_above == 0 {
            return [usize::MAX; 3];
        }
        let count = |set: &[u64]| set.iter().map(|w| w.count_ones() as usize).sum::<usize>();
        let (l_below, l_above) = (count(&below), count(&above));
        // As `score`: max regions on a side, max laws, laws on both sides.
        [
            n_below.max(n_above),
            l_below.max(l_above),
            l_below + l_above,
        ]
    }

    /// `f` of every item with its rows, in parallel when the node has
    /// enough items for the `per_item` classifications each to pay the
    /// hand-over.
    fn for_items<T: Send>(
        &self,
        items: &mut [Item],
        rows: &[OnceLock<Rows>],
        per_item: usize,
        f: impl Fn(&mut Item, &OnceLock<Rows>) -> T + Sync,
    ) -> Vec<T> {
        if items.len() * per_item >= PARALLEL_ITEMS {
            items
                .par_iter_mut()
                .zip(rows)
                .map(|(i, r)| f(i, r))
                .collect()
        } else {
            items.iter_mut().zip(rows).map(|(i, r)| f(i, r)).collect()
        }
    }

    /// Classifies the items against `planes` one at a time until some
    /// split is found.
    fn until_split(
        &self,
        split: &mut Option<Split>,
        items: &mut [Item],
        rows: &[OnceLock<Rows>],
        path: &[Cut],
        planes: &[usize],
    ) {
        for &plane in planes {
            if split.is_some() || self.deadline.passed() {
                return;
            }
            let sides = self.for_items(items, rows, 1, |it, rows| {
                self.classify(it, rows, path, plane)
            });
            self.consider(split, items, plane, sides);
        }
    }

    /// Keeps the split on `plane` when it scores better than `best` (the
    /// first of equal scores stays).
    fn consider(&self, best: &mut Option<Split>, items: &[Item], plane: usize, sides: Vec<Sides>) {
        if let Some(sc) = self.score_sides(items, &sides) {
            if best.as_ref().is_none_or(|s| sc < s.0) {
                *best = Some((sc, plane, sides));
            }
        }
    }

    /// The [`score`] of a split from each item's sides of it; None when
    /// some child would get no item.
    fn score_sides(&self, items: &[Item], sides: &[Sides]) -> Option<[usize; 3]> {
        let mut below = Vec::new();
        let mut above = Vec::new();
        for (it, (b, a)) in items.iter().zip(sides) {
            let law = self.regions[it.region].law;
            if b.is_some() {
                below.push(law);
            }
            if a.is_some() {
                above.push(law);
            }
        }
        if below.is_empty() || above.is_empty() {
            return None;
        }
        Some(score(&mut below, &mut above))
    }

    /// The items of each child of a split on `plane`: a region goes below
    /// (above) when region ∩ cell passes below (above) the plane by more
    /// than the tolerance, with its point there, the witnesses that the
    /// plane leaves on that side, and the unreached sides.
    fn children(&self, items: &[Item], sides: Vec<Sides>, plane: usize) -> Children {
        let mut below = Vec::new();
        let mut above = Vec::new();
        for (it, (b, a)) in items.iter().zip(sides) {
            for (point, side, up) in [(b, &mut below, false), (a, &mut above, true)] {
                let Some(point) = point else { continue };
                let keep = |w: &&Vec<f64>| {
                    let v = self.planes.value(plane, w);
                    (if up { v >= 0.0 } else { v <= 0.0 }) && **w != point
                };
                let mut witnesses: Vec<Vec<f64>> = std::iter::once(&it.point)
                    .chain(&it.witnesses)
                    .filter(keep)
                    .cloned()
                    .collect();
                if witnesses.len() > WITNESSES {
                    witnesses.drain(..witnesses.len() - WITNESSES);
                }
                side.push(Item {
                    region: it.region,
                    point,
                    witnesses,
                    unreached: it.unreached.clone(),
                });
            }
        }
        (below, above)
    }

    /// A region's points below and above a plane within the cell (None on
    /// a side it does not reach by more than the tolerance). The region's
    /// own facets and box decide without an LP where they can; then each
    /// side is decided by [`Builder::reach_side`]. `rows` holds (or
    /// receives) the rows of region ∩ cell.
    fn classify(&self, it: &mut Item, rows: &OnceLock<Rows>, path: &[Cut], plane: usize) -> Sides {
        let reg = &self.regions[it.region];
        match self.own_side(it.region, plane) {
            Some(Side::Above) => return (None, Some(it.point.clone())),
            Some(_) => return (Some(it.point.clone()), None),
            None => {}
        }
        match self
            .box_side(reg, plane)
            .or_else(|| self.vertex_side(reg, plane))
        {
            Some(Side::Below) => return (Some(it.point.clone()), None),
            Some(Side::Above) => return (None, Some(it.point.clone())),
            _ => {}
        }
        // Neither side: region ∩ cell lies within the tolerance of the
        // plane (a sliver without volume at this width), and no child gets
        // it.
        (
            self.reach_side(it, rows, path, plane, false),
            self.reach_side(it, rows, path, plane, true),
        )
    }

    /// A point of region ∩ cell beyond the plane by more than the
    /// tolerance (above it or below it), or None when there is none: the
    /// item's point or a witness when one is beyond, a side the path
    /// proved unreached, else the reach LP (whose answer the item keeps).
    /// Undecided (both solvers failed): the item's point, so that the
    /// region is kept on that side.
    fn reach_side(
        &self,
        it: &mut Item,
        rows: &OnceLock<Rows>,
        path: &[Cut],
        plane: usize,
        above: bool,
    ) -> Option<Vec<f64>> {
        let tol = self.tol;
        let beyond = |x: &[f64]| {
            let v = self.planes.value(plane, x);
            if above {
                v > tol
            } else {
                v < -tol
            }
        };
        if beyond(&it.point) {
            return Some(it.point.clone());
        }
        let key = (plane, above);
        let Err(slot) = it.unreached.binary_search(&key) else {
            return None;
        };
        if let Some(w) = it.witnesses.iter().find(|w| beyond(w)) {
            return Some(w.clone());
        }
        let region = it.region;
        let rows = rows.get_or_init(|| self.rows(Some(region), path));
        match self.reach_beyond(rows, &it.point, plane, above) {
            Ok(Some(x)) => {
                if it.witnesses.len() >= WITNESSES {
                    it.witnesses.remove(0);
                }
                it.witnesses.push(x.clone());
                Some(x)
            }
            Ok(None) => {
                it.unreached.insert(slot, key);
                None
            }
            Err(()) => Some(it.point.clone()),
        }
    }

    /// The guards the cell passes beyond (an LP over the cell from any
    /// item's point, which is in the cell), less those that the others make
    /// redundant there (dropped one at a time: the cell cut by the others
    /// does not pass beyond it), so that x in the cell is in `K` iff it
    /// satisfies those kept. The children start from the guards kept: a guard redundant in
    /// a cell given the others stays so in a part of it.
    fn live_guards(&self, items: &[Item], path: &[Cut], guards: Vec<FacetRef>) -> Vec<FacetRef> {
        let Some(start) = items.first().map(|i| i.point.clone()) else {
            return Vec::new();
        };
        let rows = self.rows(None, path);
        let mut live: Vec<FacetRef> = guards
            .into_iter()
            .filter(|g| self.passes_guard(&rows, &start, g))
            .collect();
        let mut k = 0;
        while live.len() > 1 && k < live.len() {
            let mut within = rows.clone();
            for (j, g) in live.iter().enumerate() {
                if j != k {
                    let (a, b) = (self.planes.normal(g.plane), self.planes.b[g.plane]);
                    if g.flip {
                        within.push_neg(a, b);
                    } else {
                        within.push(a, b);
                    }
                }
            }
            if self.passes_guard(&within, &start, &live[k]) {
                k += 1;
            } else {
                live.remove(k);
            }
        }
        live
    }

    /// Whether the polytope `rows` (holding `start`) passes beyond the
    /// guard by more than the tolerance. The guard's feasible side is
    /// a·x ≤ b (a·x ≥ b if flipped). Undecided: yes (a guard too many only
    /// costs a test).
    fn passes_guard(&self, rows: &Rows, start: &[f64], g: &FacetRef) -> bool {
        self.reach_beyond(rows, start, g.plane, !g.flip)
            .map_or(true, |x| x.is_some())
    }

    /// A leaf of the items' law (they carry one). No items: outside the
    /// feasible set.
    fn leaf(&mut self, items: &[Item], guards: Vec<FacetRef>) -> (Child, usize) {
        let label = items.first().map(|i| self.regions[i.region].law);
        let mut regions: Vec<usize> = items.iter().map(|i| i.region).collect();
        regions.sort_unstable();
        regions.dedup();
        let leaf = Leaf {
            law: label,
            regions,
            guards: if label.is_some() { guards } else { Vec::new() },
            scan: false,
            lattice: None,
        };
        let cost = self.leaf_cost(&leaf);
        (Child::Leaf(self.intern(leaf)), cost)
    }

    /// The cost of a leaf of this tree ([`super::cost::leaf`]).
    fn leaf_cost(&self, leaf: &Leaf) -> usize {
        let scanned = if leaf.scans() {
            leaf.regions
                .iter()
                .map(|r| self.regions[*r].facets.len())
                .sum()
        } else {
            0
        };
        cost::leaf(leaf, self.planes.n, self.outputs(), scanned)
    }

    /// The inputs each law gives.
    fn outputs(&self) -> usize {
        self.laws.first().map_or(1, |l| l.g.len())
    }

    /// Hangs `child` where `slot` says (a node's side, or the root).
    fn hang(&mut self, root: &mut Child, slot: Option<(usize, bool)>, child: Child) {
        match slot {
            None => *root = child,
            Some((id, true)) => self.nodes[id].below = child,
            Some((id, false)) => self.nodes[id].above = child,
        }
    }

    /// The index of `leaf` among the built leaves (equal leaves share
    /// one).
    fn intern(&mut self, leaf: Leaf) -> usize {
        let next = self.leaves.len();
        *self.leaves.entry(leaf).or_insert(next)
    }

    /// A scan leaf of the items' regions (of several laws), a lattice
    /// leaf when `lattice` is given.
    fn scan_leaf(
        &mut self,
        items: &[Item],
        guards: Vec<FacetRef>,
        lattice: Option<Lattice>,
    ) -> (Child, usize) {
        let mut regions: Vec<usize> = items.iter().map(|i| i.region).collect();
        regions.sort_unstable();
        regions.dedup();
        let leaf = Leaf {
            law: None,
            regions,
            guards,
            scan: true,
            lattice,
        };
        let cost = self.leaf_cost(&leaf);
        (Child::Leaf(self.intern(leaf)), cost)
    }
}
