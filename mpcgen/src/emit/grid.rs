//! A uniform grid over the region box in front of the search tree.
//!
//! Each cell stores where the emitted walk of its states starts: the tree
//! pruned to the cell (every node whose test is decided on the whole cell
//! replaced by the child the cell goes to, every leaf by the one leaf that
//! stands for its answer on the cell, a node whose two sides then reach the
//! same leaf by that leaf), or, when the bytes for new nodes run out, the
//! deepest tree node that the whole cell reaches. A leaf's answer on a cell
//! (`emit::answer`) is what `control()` returns there when the cell's box
//! decides it: nothing, or per input a bound or one law's value. Leaves of
//! one answer give every state of the cell the same output, so a cell
//! where one answer holds throughout (an input saturated on all of it, for
//! one) starts at a leaf: no test at all. Pruned subtrees are
//! hash-consed together with the tree's own nodes, so equal ones are stored
//! once. A cell also records whether a state in it may fail a guard of its
//! leaf (if not, the guards are skipped: they hold on the whole cell).
//!
//! # Size and choice
//!
//! The grid and its new nodes take at most the bytes that the law's table
//! budget leaves over the tree's tables: the spec's `codegen.table_bytes`,
//! by default the region table's bytes (the size bound of issue 3). The cells per
//! axis are chosen by coordinate descent on the expected cost of a state
//! (walk height plus one for a guarded cell, from a fixed sample of cells,
//! cells outside the feasible set weighted 0) plus a small penalty per
//! doubling of the grid; a candidate's sampling stops once it provably
//! cannot beat the best grid known (costs are non-negative, so the partial
//! sum bounds the mean), and a sampled cell's pruned subtree is measured
//! without being stored. Two splits of the budget between cells and new
//! nodes are built in full and the cheapest kept.
//!
//! # Exactness
//!
//! The emitted module finds a state's cell on axis `j` by rounding
//! `t_j = (x_j - lo_j) * s_j` (in its float type, `lo_j`, `s_j` rounded to
//! it, `s_j = (cells_j - 1) / (hi_j - lo_j)`) to an integer: it adds
//! `1.5 · 2^p` (`p` the mantissa bits) and reads the low bits of the sum.
//! Every step is monotone, so the floats of cell `k` form an interval
//! `[L_k, U_k]`, found here by bisection over the floats with the same
//! arithmetic ([`axis_cells`], which also checks that the box's ends land
//! in the end cells, so no clamp is needed). A node's test `a·x <= b` is
//! decided for a cell when the whole box `[L, U]` lies on one side with a
//! margin larger than the test's round-off (`Ctx::side`): then every state
//! of the cell takes that branch in the emitted arithmetic, so the walk
//! from the cell's start reaches the leaf that the walk from the root
//! reaches, or the leaf that stands for its answer on the cell, and the
//! module's inputs are those of the root walk (`ir::walk`) bit for bit.
//! The same margin decides that a guard holds on the whole cell, and a
//! like one that a law's value is past a bound (`emit::answer`).
//! `region()` walks from the root: a standing leaf has the input of x's
//! leaf, not its regions.

use std::collections::HashMap;
use std::time::Instant;

use rayon::prelude::*;

use super::answer::{Answer, AnswerCtx, CellBox};
use crate::deadline::Latch;
use crate::ir::walk::Real;
use crate::ir::ExplicitLaw;
use crate::tree::{Child, FacetRef, Leaf, Node, SearchTree};

/// Cells between two reads of the clock while a grid is built: a cell
/// costs microseconds, so the deadline is read every few milliseconds at
/// most, and the clock (tens of nanoseconds) stays out of the profile.
const CELLS_PER_CLOCK_READ: usize = 256;

/// The grid search passed its deadline (the build's time limit): no grid
/// is chosen, the caller stops for time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridLate;

/// Largest number of cells per axis the search considers (a finer axis
/// would cost more bytes than any law here can spare).
const MAX_CELLS_PER_AXIS: usize = 1 << 12;

/// Most cells a grid may have, whatever the byte budget: a grid's full
/// build walks a pruned subtree per cell, so this bounds the emission
/// plan's work, and a larger grid is more table than a microcontroller
/// spares for it (2^16 entries of 2-4 bytes: 128-256 KB) to shorten a walk
/// by a few tests.
const MAX_GRID_CELLS: usize = 1 << 16;

/// The grid of an emitted module.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Cells per axis.
    pub cells: Vec<usize>,
    /// Per axis, `s_j = (cells_j - 1) / (hi_j - lo_j)` rounded to the
    /// emitted type.
    pub scale: Vec<f64>,
    /// The nodes the cells' walks use: the tree's own and the subtrees
    /// pruned to cells that are not among them (module docs), each stored
    /// once, every child numbered after its node.
    pub nodes: Vec<Node>,
    /// Per cell (axis 0 varies fastest): where the walk starts (a node of
    /// `nodes` or a leaf of the tree).
    pub start: Vec<Child>,
    /// Per cell: whether the leaf's guards must be tested (some state of
    /// the cell may violate one).
    pub guarded: Vec<bool>,
    /// Longest path from any cell's start to a leaf (tests).
    pub height: usize,
    /// The tree's root among `nodes`: `region()` walks from it, since a
    /// cell's start may lead to another leaf of the same input
    /// (`emit::answer`).
    pub root: Child,
}

/// A child as one number (nodes even, leaves odd), for hashing.
fn child_key(c: Child) -> usize {
    match c {
        Child::Node(i) => 2 * i,
        Child::Leaf(l) => 2 * l + 1,
    }
}

/// The pruned subtrees of a grid under construction, hash-consed.
#[derive(Default)]
struct Forest {
    nodes: Vec<Node>,
    height: Vec<usize>,
    /// Node by (plane, child keys); the Fx hasher: SipHash on these small
    /// integer keys showed in profiles of the grid search.
    known: rustc_hash::FxHashMap<(usize, usize, usize), usize>,
}

impl Forest {
    fn height_of(&self, c: Child) -> usize {
        match c {
            Child::Leaf(_) => 0,
            Child::Node(i) => self.height.get(i).copied().unwrap_or(0),
        }
    }

    /// The node testing `plane` with these children (stored once).
    fn node(&mut self, plane: usize, below: Child, above: Child) -> Child {
        if below == above {
            return below;
        }
        let key = (plane, child_key(below), child_key(above));
        if let Some(&i) = self.known.get(&key) {
            return Child::Node(i);
        }
        let h = 1 + self.height_of(below).max(self.height_of(above));
        self.nodes.push(Node {
            plane,
            below,
            above,
        });
        self.height.push(h);
        let i = self.nodes.len() - 1;
        self.known.insert(key, i);
        Child::Node(i)
    }

    /// Drops the nodes from `len` on (a rejected addition).
    fn truncate(&mut self, len: usize) {
        for n in self.nodes.drain(len..) {
            self.known
                .remove(&(n.plane, child_key(n.below), child_key(n.above)));
        }
        self.height.truncate(len);
    }

    /// The leaves below `c`.
    fn leaves(&self, c: Child, out: &mut Vec<usize>) {
        match c {
            Child::Leaf(l) => out.push(l),
            Child::Node(i) => {
                if let Some(n) = self.nodes.get(i) {
                    self.leaves(n.below, out);
                    self.leaves(n.above, out);
                }
            }
        }
    }
}

impl Grid {
    /// Total number of cells.
    pub fn len(&self) -> usize {
        self.start.len()
    }

    /// Whether the grid has no cell (never the case for a built grid).
    pub fn is_empty(&self) -> bool {
        self.start.is_empty()
    }

    /// The leaf that the emitted module's walk from `x`'s cell reaches, in
    /// `R` (`x` already rounded to it and inside the box), and whether its
    /// guards are tested.
    fn walk_leaf<R: Real>(&self, law: &ExplicitLaw, x: &[R]) -> Option<(usize, bool)> {
        let cell = self.cell_of(&law.x_min, x)?;
        let start = *self.start.get(cell)?;
        let leaf = crate::ir::walk::descend(law, &self.nodes, start, self.height, x)?;
        Some((leaf, *self.guarded.get(cell)?))
    }

    /// The input that the emitted `control()` computes at `x` through the
    /// grid, in `R` (`x` already rounded to it and inside the box).
    fn walk_input<R: Real>(&self, law: &ExplicitLaw, x: &[R]) -> Option<Vec<f64>> {
        let (leaf, guarded) = self.walk_leaf(law, x)?;
        crate::ir::walk::leaf_input(law, leaf, x, guarded)
    }

    /// The cell of `x` (already in the emitted type and inside the box) as
    /// the emitted module computes it.
    pub(crate) fn cell_of<R: Real>(&self, lo: &[f64], x: &[R]) -> Option<usize> {
        let mut cell = 0;
        let mut stride = 1;
        for (j, v) in x.iter().enumerate() {
            let s = R::from_f64(*self.scale.get(j)?);
            let k = axis_index(*v, R::from_f64(*lo.get(j)?), s);
            let c = *self.cells.get(j)?;
            cell += k * stride;
            stride *= c;
        }
        Some(cell)
    }

    /// Share of cells whose guards are tested.
    pub fn guarded_share(&self) -> f64 {
        let g = self.guarded.iter().filter(|g| **g).count();
        g as f64 / self.len().max(1) as f64
    }
}

/// The cell of `v` on an axis as the emitted code computes it:
/// `t = (v - lo) * s` rounded to an integer by adding `R::ROUND` (1.5 ·
/// 2^23 for f32, 1.5 · 2^52 for f64: the sum's unit in the last place is
/// 1, so its low bits are the rounded t), read off the bits. Monotone in v.
fn axis_index<R: Real>(v: R, lo: R, s: R) -> usize {
    let k = ((v - lo) * s + R::from_f64(R::ROUND)).to_key() - R::from_f64(R::ROUND).to_key();
    usize::try_from(k).unwrap_or(usize::MAX)
}

/// Per axis: the float interval `[L_k, U_k]` of every cell (as `f64`), with
/// the rounded scale. `None` when the axis cannot be cut that finely (a
/// cell without a float).
fn axis_cells<R: Real>(lo: f64, hi: f64, cells: usize) -> Option<(f64, Vec<(f64, f64)>)> {
    let (lo_r, hi_r) = (R::from_f64(lo), R::from_f64(hi));
    // t runs over [0, cells - 1]: rounding makes the end cells half wide.
    let s = R::from_f64((cells - 1) as f64 / (hi_r.to_f64() - lo_r.to_f64()));
    let index = |v: R| axis_index(v, lo_r, s);
    // The emitted code does not clamp: the box's ends must land in the end
    // cells (they do unless the axis is a few floats wide).
    if index(lo_r) != 0 || index(hi_r) != cells - 1 {
        return None;
    }
    // First float of [lo, hi] whose index is at least k (bisection over
    // the ordered float keys; the index is monotone in v).
    let first = |k: usize| -> R {
        let (mut a, mut b) = (lo_r.to_key(), hi_r.to_key());
        if index(R::from_key(b)) < k {
            return R::from_key(b + 1);
        }
        while a < b {
            // Keys span more than half the i64 range for a box around 0.
            let m = ((i128::from(a) + i128::from(b)) >> 1) as i64;
            if index(R::from_key(m)) >= k {
                b = m;
            } else {
                a = m + 1;
            }
        }
        R::from_key(a)
    };
    let mut out = Vec::with_capacity(cells);
    let mut start = lo_r;
    for k in 0..cells {
        let end = if k + 1 == cells {
            hi_r
        } else {
            R::from_key(first(k + 1).to_key() - 1)
        };
        if end.to_key() < start.to_key() {
            return None;
        }
        out.push((start.to_f64(), end.to_f64()));
        start = R::from_key(end.to_key() + 1);
    }
    Some((s.to_f64(), out))
}

/// What the search needs of a law, precomputed: planes rounded to the
/// emitted type, subtree heights, and the guards below every node.
struct Ctx<'a> {
    law: &'a ExplicitLaw,
    /// Per plane: `a` then `b`, rounded to `R` (as `f64`).
    rows: Vec<f64>,
    /// Unit round-off of `R`.
    unit: f64,
    /// Per node: its subtree's height.
    height: Vec<usize>,
    /// Per node: the guards of the leaves below it (sorted, unique).
    node_guards: Vec<Vec<FacetRef>>,
    /// What stands in for a leaf on a cell (see [`Answer`]).
    answers: AnswerCtx,
    /// The instant the search must stop by, if any, read by every thread.
    deadline: Latch,
}

impl<'a> Ctx<'a> {
    fn new<R: Real>(law: &'a ExplicitLaw, deadline: Option<Instant>) -> Self {
        let tree = &law.tree;
        let n = law.n_x;
        let mut rows = Vec::with_capacity(tree.plane_count() * (n + 1));
        for k in 0..tree.plane_count() {
            let a = tree.plane_a.get(k * n..(k + 1) * n).unwrap_or(&[]);
            rows.extend(a.iter().map(|v| R::from_f64(*v).to_f64()));
            rows.push(R::from_f64(tree.plane_b.get(k).copied().unwrap_or(0.0)).to_f64());
        }
        // Post-order over the nodes (iterative): heights and guard unions
        // once both children are known.
        let nodes = &tree.nodes;
        let mut height = vec![usize::MAX; nodes.len()];
        let mut node_guards: Vec<Vec<FacetRef>> = vec![Vec::new(); nodes.len()];
        let mut stack: Vec<usize> = (0..nodes.len()).collect();
        while let Some(k) = stack.pop() {
            if height[k] != usize::MAX {
                continue;
            }
            let pending: Vec<usize> = [nodes[k].below, nodes[k].above]
                .iter()
                .filter_map(|c| match c {
                    Child::Node(i) if height.get(*i) == Some(&usize::MAX) => Some(*i),
                    _ => None,
                })
                .collect();
            if !pending.is_empty() {
                stack.push(k);
                stack.extend(pending);
                continue;
            }
            let mut h = 0;
            let mut g = Vec::new();
            for c in [nodes[k].below, nodes[k].above] {
                match c {
                    Child::Leaf(l) => {
                        g.extend(tree.leaves.get(l).map_or(&[][..], |l| &l.guards[..]));
                    }
                    Child::Node(i) => {
                        h = h.max(height.get(i).copied().unwrap_or(0));
                        g.extend(node_guards.get(i).map_or(&[][..], |v| &v[..]));
                    }
                }
            }
            g.sort_unstable();
            g.dedup();
            height[k] = h + 1;
            node_guards[k] = g;
        }
        Ctx {
            law,
            rows,
            unit: R::UNIT,
            height,
            node_guards,
            answers: AnswerCtx::new::<R>(law),
            deadline: Latch::new(deadline),
        }
    }

    /// Whether the deadline has passed (then every later call says so too,
    /// and the search unwinds without a grid).
    fn out_of_time(&self) -> bool {
        self.deadline.passed()
    }

    fn height_of(&self, c: Child) -> usize {
        match c {
            Child::Leaf(_) => 0,
            Child::Node(i) => self.height.get(i).copied().unwrap_or(0),
        }
    }

    fn guards_below(&self, c: Child) -> &[FacetRef] {
        let tree = &self.law.tree;
        match c {
            Child::Leaf(l) => tree.leaves.get(l).map_or(&[], |l| &l.guards[..]),
            Child::Node(i) => self.node_guards.get(i).map_or(&[], |v| &v[..]),
        }
    }

    /// Which side of plane `k`'s `a·x <= b` (tables rounded to `R`) the
    /// whole box `cell` is on in the emitted arithmetic: `Some(true)`
    /// below, `Some(false)` above, `None` when it may straddle.
    fn side(&self, k: usize, cell: &mut Cell) -> Option<bool> {
        match cell.sides.get(k) {
            Some(1) => return Some(true),
            Some(2) => return Some(false),
            Some(3) => return None,
            _ => {}
        }
        let side = self.side_of_box(k, cell);
        if let Some(code) = cell.sides.get_mut(k) {
            *code = match side {
                Some(true) => 1,
                Some(false) => 2,
                None => 3,
            };
            cell.touched.push(k);
        }
        side
    }

    /// [`Ctx::side`] computed on the box of `cell` ([`CellBox::span`]: the
    /// interval of `a·x` on it and the round-off margin of both).
    fn side_of_box(&self, k: usize, cell: &Cell) -> Option<bool> {
        let n = self.law.n_x;
        let row = self.rows.get(k * (n + 1)..(k + 1) * (n + 1))?;
        let (a, b) = row.split_at(n);
        let b = *b.first()?;
        let s = cell.as_box().span(a, 0.0, self.unit);
        if s.hi + s.margin <= b {
            Some(true)
        } else if s.lo - s.margin > b {
            Some(false)
        } else {
            None
        }
    }

    /// The deepest tree node every state of the box `cell` reaches; whether
    /// some guard below it may fail on the cell; and whether the cell is
    /// certainly outside the feasible set (a guard fails on all of it, or
    /// the start is a leaf without law), so its states cost nothing that
    /// matters.
    fn locate(&self, cell: &mut Cell) -> Option<(Child, bool, bool)> {
        let tree = &self.law.tree;
        let c = self.deepest(cell)?;
        let (guarded, mut outside) = self.guard_status(self.guards_below(c), cell);
        if let Child::Leaf(l) = c {
            outside |= tree.leaves.get(l).is_some_and(|l| l.is_outside());
        }
        Some((c, guarded, outside))
    }

    /// The deepest tree node every state of the box `cell` reaches.
    fn deepest(&self, cell: &mut Cell) -> Option<Child> {
        let tree = &self.law.tree;
        let mut c = tree.root;
        while let Child::Node(i) = c {
            let node = tree.nodes.get(i)?;
            match self.side(node.plane, cell) {
                Some(true) => c = node.below,
                Some(false) => c = node.above,
                None => break,
            }
        }
        Some(c)
    }

    /// The leaf that stands for leaf `l` on `cell`: one leaf of each
    /// answer ([`Answer`]) that `l`'s states all get on the whole cell,
    /// preferring a leaf without guards that the law names; `l` itself
    /// when its states may differ.
    fn standing(&self, l: usize, cell: &mut Cell) -> usize {
        if let Some(&(stamp, s)) = cell.standing.get(l) {
            if stamp == cell.loads {
                return s;
            }
        }
        let s = self.find_standing(l, cell);
        if let Some(e) = cell.standing.get_mut(l) {
            *e = (cell.loads, s);
        }
        s
    }

    /// [`Ctx::standing`], not yet known on this cell.
    fn find_standing(&self, l: usize, cell: &mut Cell) -> usize {
        let Some(leaf) = self.law.tree.leaves.get(l) else {
            return l;
        };
        let guards = self.guard_status(&leaf.guards, cell);
        let b = cell.as_box();
        let Some(answer) = self.answers.leaf_answer(leaf, guards, &b) else {
            return l;
        };
        if let Some(s) = self.answers.standing(&answer, &b) {
            return s;
        }
        if let Some((_, s)) = cell.answered.iter().find(|(a, _)| *a == answer) {
            return *s;
        }
        cell.answered.push((answer, l));
        l
    }

    /// The subtree at `c` of `forest` pruned to `cell`, added to `forest`:
    /// every node whose test is decided on the whole cell replaced by the
    /// child the cell goes to, every leaf by its standing leaf
    /// ([`Ctx::standing`]), and a node whose two sides are then equal by
    /// that side.
    fn prune(&self, c: Child, cell: &mut Cell, forest: &mut Forest) -> Option<Child> {
        let i = match c {
            Child::Leaf(l) => return Some(Child::Leaf(self.standing(l, cell))),
            Child::Node(i) => i,
        };
        let node = *forest.nodes.get(i)?;
        match self.side(node.plane, cell) {
            Some(true) => self.prune(node.below, cell, forest),
            Some(false) => self.prune(node.above, cell, forest),
            None => {
                let below = self.prune(node.below, cell, forest)?;
                let above = self.prune(node.above, cell, forest)?;
                Some(forest.node(node.plane, below, above))
            }
        }
    }

    /// Whether some guard of the `leaves` may fail on `cell`, and whether
    /// the cell is certainly outside the feasible set (a guard fails on
    /// all of it, or every leaf is without law).
    fn guard_flags(&self, leaves: &[usize], cell: &mut Cell) -> (bool, bool) {
        let mut flags = LeafFlags::default();
        for leaf in leaves.iter().filter_map(|l| self.law.tree.leaves.get(*l)) {
            flags.add(self, leaf, cell);
        }
        flags.result()
    }

    /// Whether some of `guards` may fail on `cell`, and whether one fails
    /// on all of it.
    fn guard_status(&self, guards: &[FacetRef], cell: &mut Cell) -> (bool, bool) {
        let (mut may_fail, mut fails) = (false, false);
        for g in guards {
            match self.side(g.plane, cell) {
                Some(below) if below != g.flip => {}
                Some(_) => {
                    may_fail = true;
                    fails = true;
                }
                None => may_fail = true,
            }
        }
        (may_fail, fails)
    }

    /// Expected cost of a state in `cell`: the start's subtree height plus
    /// one for a guarded cell (its leaf's guards, typically one or two,
    /// cost about a test); and the weight of the cell (0 outside the
    /// feasible set, where the answer is None and speed matters little).
    /// The height and leaves are those of the subtree pruned to the cell
    /// ([`Ctx::prune`]), computed without storing it (see [`Ctx::pruned`]).
    fn cell_cost(&self, cell: &mut Cell) -> Option<(f64, f64)> {
        let c = self.deepest(cell)?;
        let mut flags = LeafFlags::default();
        let (height, _) = self.pruned(c, cell, &mut flags)?;
        let (guarded, outside) = flags.result();
        let cost = height as f64 + f64::from(u8::from(guarded));
        Some((cost, if outside { 0.0 } else { 1.0 }))
    }

    /// The height of the tree's subtree at `c` pruned to `cell` and a
    /// signature of the pruned subtree's structure, with the guard flags of
    /// its leaves (as [`Ctx::guard_flags`]) folded into `flags`. Pruning
    /// merges a node whose two pruned children are equal; here equal
    /// signatures stand for equal subtrees (a 64-bit mix: distinct subtrees
    /// collide with probability ~2^-64, and a collision would only misjudge
    /// one sampled cell's cost, never a built grid, which [`build`] prunes
    /// into a hash-consed [`Forest`]).
    fn pruned(&self, c: Child, cell: &mut Cell, flags: &mut LeafFlags) -> Option<(usize, u64)> {
        let i = match c {
            Child::Leaf(l) => {
                let l = self.standing(l, cell);
                if cell.first_visit(l) {
                    flags.add(self, self.law.tree.leaves.get(l)?, cell);
                }
                return Some((0, mix(child_key(Child::Leaf(l)) as u64)));
            }
            Child::Node(i) => i,
        };
        let node = *self.law.tree.nodes.get(i)?;
        match self.side(node.plane, cell) {
            Some(true) => self.pruned(node.below, cell, flags),
            Some(false) => self.pruned(node.above, cell, flags),
            None => {
                let (hb, sb) = self.pruned(node.below, cell, flags)?;
                let (ha, sa) = self.pruned(node.above, cell, flags)?;
                if sb == sa {
                    return Some((hb, sb));
                }
                let sig = mix(mix(node.plane as u64 ^ sb.rotate_left(21)) ^ sa);
                Some((1 + hb.max(ha), sig))
            }
        }
    }
}

/// Guard flags of the leaves a cell's pruned subtree reaches (see
/// [`Ctx::guard_flags`]).
struct LeafFlags {
    /// Some guard of a leaf may fail on the cell.
    guarded: bool,
    /// Some guard fails on all of the cell.
    violated: bool,
    /// Every leaf is without law.
    outside: bool,
}

impl Default for LeafFlags {
    /// The flags of no leaf.
    fn default() -> Self {
        LeafFlags {
            guarded: false,
            violated: false,
            outside: true,
        }
    }
}

impl LeafFlags {
    /// Folds in one more leaf reached on `cell`.
    fn add(&mut self, ctx: &Ctx<'_>, leaf: &Leaf, cell: &mut Cell) {
        self.outside &= leaf.is_outside();
        let (g, v) = ctx.guard_status(&leaf.guards, cell);
        self.guarded |= g;
        self.violated |= v;
    }

    /// Whether a guard may fail on the cell, and whether the cell is
    /// certainly outside the feasible set.
    fn result(&self) -> (bool, bool) {
        (self.guarded, self.outside || self.violated)
    }
}

/// A 64-bit mixer (SplitMix64's finaliser): spreads structure signatures.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The float intervals of one axis's cells.
type Axis = Vec<(f64, f64)>;

/// One cell's box, with the sides of the planes already decided on it (a
/// cell's walk, pruning and guard checks test the same planes many times:
/// the guards are the feasible set's few facets, shared by most leaves).
struct Cell {
    /// Per axis: the cell's float interval `[l, u]` as its centre `c`,
    /// half-width `r`, and largest magnitude `max(|l|, |u|)` (for
    /// [`Ctx::side_of_box`]).
    centre: Vec<f64>,
    half: Vec<f64>,
    reach: Vec<f64>,
    /// Per plane: 0 not yet computed, 1 below, 2 above, 3 straddling.
    sides: Vec<u8>,
    /// Planes whose side is stored (reset when the cell changes).
    touched: Vec<usize>,
    /// Per leaf: the number of the cell that last reached it, plus one.
    leaf_seen: Vec<usize>,
    /// Per leaf: the number of the cell its standing leaf is known for,
    /// and that leaf ([`Ctx::standing`]).
    standing: Vec<(usize, usize)>,
    /// The answers met on this cell that no leaf without guards gives,
    /// each with the first leaf reached that gives it.
    answered: Vec<(Answer, usize)>,
    /// The number of loads so far (names the current cell).
    loads: usize,
}

impl Cell {
    fn new(planes: usize, leaves: usize) -> Self {
        Cell {
            centre: Vec::new(),
            half: Vec::new(),
            reach: Vec::new(),
            sides: vec![0; planes],
            touched: Vec::new(),
            leaf_seen: vec![0; leaves],
            standing: vec![(0, 0); leaves],
            answered: Vec::new(),
            loads: 0,
        }
    }

    /// The cell's box, as [`emit::answer`](super::answer) reads boxes.
    fn as_box(&self) -> CellBox<'_> {
        CellBox {
            centre: &self.centre,
            half: &self.half,
            reach: &self.reach,
        }
    }

    /// Whether leaf `l` is reached for the first time in this cell.
    fn first_visit(&mut self, l: usize) -> bool {
        match self.leaf_seen.get_mut(l) {
            Some(seen) if *seen == self.loads => false,
            Some(seen) => {
                *seen = self.loads;
                true
            }
            None => true,
        }
    }

    /// Becomes cell number `i` (axis 0 fastest) of the grid with `axes`.
    fn load<A: AsRef<[(f64, f64)]>>(&mut self, i: usize, axes: &[A]) {
        self.loads += 1;
        self.answered.clear();
        for k in self.touched.drain(..) {
            if let Some(s) = self.sides.get_mut(k) {
                *s = 0;
            }
        }
        self.centre.clear();
        self.half.clear();
        self.reach.clear();
        let mut c = i;
        for a in axes {
            let a = a.as_ref();
            let len = a.len().max(1);
            let (l, u) = a.get(c % len).copied().unwrap_or((0.0, 0.0));
            c /= len;
            self.centre.push(0.5 * (l + u));
            self.half.push(0.5 * (u - l));
            self.reach.push(l.abs().max(u.abs()));
        }
    }
}

/// The cell boxes of every axis of the grid with `cells` per axis, and the
/// scales; `None` when an axis cannot be cut that finely.
fn axes<R: Real>(law: &ExplicitLaw, cells: &[usize]) -> Option<(Vec<f64>, Vec<Axis>)> {
    let mut scale = Vec::with_capacity(cells.len());
    let mut out = Vec::with_capacity(cells.len());
    for (j, c) in cells.iter().enumerate() {
        let (s, a) = axis_cells::<R>(*law.x_min.get(j)?, *law.x_max.get(j)?, *c)?;
        scale.push(s);
        out.push(a);
    }
    Some((scale, out))
}

/// A forest holding the tree's own nodes (post-order, so children come
/// first) and, per tree node, its child in the forest; `None` for a tree
/// whose child indices are out of range.
fn seed_forest(tree: &SearchTree) -> Option<(Forest, Vec<Option<Child>>)> {
    let mut forest = Forest::default();
    let mut map = vec![None; tree.nodes.len()];
    let mut stack: Vec<usize> = (0..tree.nodes.len()).collect();
    while let Some(k) = stack.pop() {
        if map[k].is_some() {
            continue;
        }
        let node = tree.nodes.get(k)?;
        let mapped = |c: Child, map: &[Option<Child>]| match c {
            Child::Leaf(_) => Some(c),
            Child::Node(i) => map.get(i).copied().flatten(),
        };
        match (mapped(node.below, &map), mapped(node.above, &map)) {
            (Some(b), Some(a)) => map[k] = Some(forest.node(node.plane, b, a)),
            _ => {
                stack.push(k);
                for c in [node.below, node.above] {
                    if let Child::Node(i) = c {
                        if map.get(i) == Some(&None) {
                            stack.push(i);
                        }
                    }
                }
            }
        }
    }
    Some((forest, map))
}

/// Builds the grid with `cells` per axis, in float type `R`, and its mean
/// weighted cost.
fn build<R: Real>(ctx: &Ctx<'_>, cells: &[usize], budget: &GridBudget) -> Option<(Grid, f64)> {
    let (scale, axes) = axes::<R>(ctx.law, cells)?;
    let total: usize = cells.iter().product();
    // The forest starts as the tree itself, so a pruned subtree equal to a
    // tree subtree costs nothing.
    let (mut forest, map) = seed_forest(&ctx.law.tree)?;
    let seeded = forest.nodes.len();
    // Every cell starts at the deepest tree node it reaches; then cells
    // switch to their pruned subtree, most tests saved first, while the
    // new nodes fit the budget.
    let mut start = Vec::with_capacity(total);
    let mut guarded = Vec::with_capacity(total);
    let mut weight = Vec::with_capacity(total);
    let mut gains: Vec<(f64, usize)> = Vec::new();
    let mut cell = Cell::new(ctx.law.tree.plane_count(), ctx.law.tree.leaves.len());
    let mut leaves = Vec::new();
    for i in 0..total {
        if i % CELLS_PER_CLOCK_READ == 0 && ctx.out_of_time() {
            return None;
        }
        cell.load(i, &axes);
        let (c, g, outside) = ctx.locate(&mut cell)?;
        let c = match c {
            Child::Node(k) => map.get(k).copied().flatten()?,
            leaf => leaf,
        };
        // The cost from the start, and from the subtree pruned to the cell
        // (the start's subtree in the forest is the tree's own).
        let cost_a = forest.height_of(c) as f64 + f64::from(u8::from(g));
        let (cost_p, _) = ctx.cell_cost(&mut cell)?;
        let w = if outside { 0.0 } else { 1.0 };
        if cost_p < cost_a && w > 0.0 {
            gains.push((cost_a - cost_p, i));
        }
        start.push(c);
        guarded.push(g);
        weight.push(w);
    }
    gains.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for (k, (_, i)) in gains.into_iter().enumerate() {
        if k % CELLS_PER_CLOCK_READ == 0 && ctx.out_of_time() {
            return None;
        }
        cell.load(i, &axes);
        let before = forest.nodes.len();
        let pruned = ctx.prune(start[i], &mut cell, &mut forest)?;
        let added = forest.nodes.len() - seeded;
        if forest.nodes.len() > budget.max_nodes
            || added * budget.node_bytes > budget.node_bytes_left
        {
            forest.truncate(before);
            continue;
        }
        leaves.clear();
        forest.leaves(pruned, &mut leaves);
        leaves.sort_unstable();
        leaves.dedup();
        start[i] = pruned;
        guarded[i] = ctx.guard_flags(&leaves, &mut cell).0;
    }
    let height = start
        .iter()
        .map(|c| forest.height_of(*c))
        .max()
        .unwrap_or(0);
    let (mut sum, mut wsum) = (0.0, 0.0);
    for ((c, g), w) in start.iter().zip(&guarded).zip(&weight) {
        sum += w * (forest.height_of(*c) as f64 + f64::from(u8::from(*g)));
        wsum += w;
    }
    let root = match ctx.law.tree.root {
        Child::Node(k) => map.get(k).copied().flatten()?,
        leaf => leaf,
    };
    // The root is renumbered with the cells' starts.
    start.push(root);
    let nodes = parents_first(forest.nodes, &mut start);
    let root = start.pop()?;
    let grid = Grid {
        cells: cells.to_vec(),
        scale,
        nodes,
        start,
        guarded,
        height,
        root,
    };
    Some((grid, sum / f64::max(wsum, 1.0)))
}

/// The forest's nodes numbered last to first, and the cells' starts to
/// match: the forest stores every node after its children (it is built
/// bottom up), the emitted walk needs every child after its node, so that
/// the walk ends by itself (the module asserts the order at compile time).
fn parents_first(nodes: Vec<Node>, start: &mut [Child]) -> Vec<Node> {
    let last = nodes.len().saturating_sub(1);
    let flip = |c: Child| match c {
        Child::Node(i) => Child::Node(last - i),
        leaf => leaf,
    };
    for s in start.iter_mut() {
        *s = flip(*s);
    }
    nodes
        .into_iter()
        .rev()
        .map(|n| Node {
            plane: n.plane,
            below: flip(n.below),
            above: flip(n.above),
        })
        .collect()
}

/// What a grid may cost.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GridBudget {
    /// Bytes for the grid and the nodes it adds to the tree's.
    pub bytes: usize,
    /// Bytes of one grid entry.
    pub entry_bytes: usize,
    /// Bytes of one node (its plane inline and two child codes).
    pub node_bytes: usize,
    /// Most nodes the index and entry types can address.
    pub max_nodes: usize,
    /// Bytes left for added nodes (set per candidate grid).
    pub node_bytes_left: usize,
}

/// Cells per axis that the search tries: roughly geometric, ×1.3.
fn axis_sizes(max: usize) -> Vec<usize> {
    let mut out = vec![1usize];
    while let Some(&last) = out.last() {
        let next = (last + 1).max(last * 13 / 10);
        if next > max.min(MAX_CELLS_PER_AXIS) {
            break;
        }
        out.push(next);
    }
    out
}

/// Tests per call that doubling the grid must save to be worth it (the
/// search minimises cost + this × log2(cells)): a larger table costs cache
/// space and bytes, and past a few thousand cells the saving is small.
const SIZE_PENALTY: f64 = 0.05;

/// The size penalty of a grid of `cells` cells (see [`SIZE_PENALTY`]).
fn size_penalty(cells: usize) -> f64 {
    SIZE_PENALTY * (cells as f64).log2()
}

/// Rounds of the coordinate descent over the axis sizes.
const DESCENT_PASSES: usize = 3;

/// Cells sampled to estimate a candidate grid's cost during the descent
/// (the chosen grids are then built in full).
const COST_SAMPLES: usize = 200;

/// A candidate grid's sampled mean cost, as far as the search needed it.
#[derive(Debug, Clone, Copy)]
enum Sampled {
    /// The mean over the whole sample.
    Mean(f64),
    /// At least this: the sampling stopped once the mean could no longer
    /// beat the running best (see [`sampled_cost`]).
    AtLeast(f64),
    /// An axis cannot be cut that finely.
    Invalid,
}

/// The sampled mean cost of the grid with `cells` per axis, from an evenly
/// spread fixed sample of its cells (every cell when there are few); or a
/// lower bound once that reaches `limit`. Costs are >= 0, so after `k` of
/// `s` samples with weighted sum `S` and weight `W` the mean is at least
/// `S / max(W + s - k, 1)` (the rest adding weight at cost 0). Once that
/// exceeds `limit` the grid cannot be the best (it costs more than a grid
/// already known), so the search picks the same grid as with full means,
/// with less sampling of the many candidates that lose.
fn sampled_cost(ctx: &Ctx<'_>, cells: &[usize], limit: f64, cache: &AxisCache) -> Sampled {
    let axes: Option<Vec<&Axis>> = cells
        .iter()
        .enumerate()
        .map(|(j, c)| cache.get(&(j, *c)).and_then(|a| a.as_ref()))
        .collect();
    let Some(axes) = axes else {
        return Sampled::Invalid;
    };
    if ctx.out_of_time() {
        return Sampled::Invalid;
    }
    let total: usize = cells.iter().product();
    let samples = total.min(COST_SAMPLES);
    let (mut sum, mut weight) = (0.0, 0.0);
    let mut cell = Cell::new(ctx.law.tree.plane_count(), ctx.law.tree.leaves.len());
    for i in 0..samples {
        // A fixed odd stride through the cells: deterministic, spread out.
        cell.load(i * total / samples, &axes);
        let Some((c, w)) = ctx.cell_cost(&mut cell) else {
            return Sampled::Invalid;
        };
        sum += c * w;
        weight += w;
        let bound = sum / f64::max(weight + (samples - i - 1) as f64, 1.0);
        if bound > limit {
            return Sampled::AtLeast(bound);
        }
    }
    Sampled::Mean(sum / f64::max(weight, 1.0))
}

impl ExplicitLaw {
    /// The input that the emitted `control()` computes at `x` through
    /// `grid` (a grid of this law's plan): the box test, `x` rounded to
    /// the law's float type, its cell, the walk from the cell's start and
    /// the leaf it reaches (its guards tested when the cell says so);
    /// `None` outside the box or the feasible set. By construction (module
    /// docs, "Exactness") the input of [`ExplicitLaw::evaluate_emitted`],
    /// the walk from the root, bit for bit.
    pub fn emitted_grid_input(&self, grid: &Grid, x: &[f64]) -> Option<Vec<f64>> {
        use crate::ir::walk::rounded_in_box;
        match self.float {
            crate::ir::FloatKind::F32 => grid.walk_input(self, &rounded_in_box::<f32>(self, x)?),
            crate::ir::FloatKind::F64 => grid.walk_input(self, &rounded_in_box::<f64>(self, x)?),
        }
    }
}

impl ExplicitLaw {
    /// The grid of the emitted module in float type `R` within `budget`;
    /// `None` when the tree is a single leaf or no grid lowers the expected
    /// cost, [`GridLate`] when `deadline` passes first.
    pub(crate) fn grid_within<R: Real>(
        &self,
        budget: GridBudget,
        deadline: Option<Instant>,
    ) -> Result<Option<Grid>, GridLate> {
        if matches!(self.tree.root, Child::Leaf(_)) || budget.entry_bytes == 0 {
            return Ok(None);
        }
        let ctx = Ctx::new::<R>(self, deadline);
        let tree_cost = ctx.height_of(self.tree.root) as f64 + 1.0;
        // The grid's share of the budget (the rest pays for pruned
        // subtrees): the better of two splits.
        // Sampled costs by cells per axis, shared by the shares' descents.
        let mut memo = Memo::default();
        let mut axis_cache = AxisCache::default();
        let mut plans = Vec::new();
        for share in GRID_SHARES {
            let max_cells =
                ((budget.bytes as f64 * share) as usize / budget.entry_bytes).min(MAX_GRID_CELLS);
            let Some(cells) = self.grid_cells::<R>(&ctx, max_cells, &mut memo, &mut axis_cache)
            else {
                continue;
            };
            let total: usize = cells.iter().product();
            let left = budget.bytes.saturating_sub(total * budget.entry_bytes);
            let b = GridBudget {
                node_bytes_left: left,
                ..budget
            };
            plans.push((cells, b));
        }
        // The candidate grids are independent: built in parallel, chosen in
        // share order (deterministic).
        let built: Vec<Option<(Grid, f64)>> = plans
            .par_iter()
            .map(|(cells, b)| build::<R>(&ctx, cells, b))
            .collect();
        let mut best: Option<(f64, Grid)> = None;
        for (grid, cost) in built.into_iter().flatten() {
            let value = cost + size_penalty(grid.len());
            if value < tree_cost && best.as_ref().is_none_or(|(v, _)| value < *v) {
                best = Some((value, grid));
            }
        }
        // A search cut short by the clock may have missed the best grid:
        // no grid at all rather than one that depends on the machine.
        if ctx.out_of_time() {
            return Err(GridLate);
        }
        Ok(best.map(|(_, g)| g))
    }

    /// Cells per axis of the grid of at most `max_cells` cells with the
    /// lowest sampled cost (plus the size penalty).
    fn grid_cells<R: Real>(
        &self,
        ctx: &Ctx<'_>,
        max_cells: usize,
        memo: &mut Memo,
        axis_cache: &mut AxisCache,
    ) -> Option<Vec<usize>> {
        if max_cells < 2 {
            return None;
        }
        let n = self.n_x;
        let sizes = axis_sizes(max_cells);
        let penalty = |cells: &[usize]| size_penalty(cells.iter().product());
        // The objective where known exactly; None for an invalid grid or
        // one known only to be no better than the best when it was costed.
        let objective = |cells: &[usize], memo: &Memo| match memo.get(cells) {
            Some(Sampled::Mean(c)) => Some(c + penalty(cells)),
            _ => None,
        };
        // Sampled costs of the grids not yet known well enough to compare
        // with `best` (the running best, which only falls), in parallel.
        let fill =
            |grids: &[Vec<usize>], memo: &mut Memo, axis_cache: &mut AxisCache, best: f64| {
                let missing: Vec<&Vec<usize>> = grids
                    .iter()
                    .filter(|c| match memo.get(*c) {
                        None => true,
                        Some(Sampled::AtLeast(lb)) => lb + penalty(c) <= best,
                        Some(_) => false,
                    })
                    .collect();
                // The cells of each axis size, computed once for all grids.
                let mut need: Vec<(usize, usize)> = missing
                    .iter()
                    .flat_map(|c| c.iter().copied().enumerate())
                    .filter(|key| !axis_cache.contains_key(key))
                    .collect();
                need.sort_unstable();
                need.dedup();
                let cut: Vec<Option<Axis>> = need
                    .par_iter()
                    .map(|&(j, c)| {
                        let (lo, hi) = (*self.x_min.get(j)?, *self.x_max.get(j)?);
                        axis_cells::<R>(lo, hi, c).map(|(_, a)| a)
                    })
                    .collect();
                axis_cache.extend(need.into_iter().zip(cut));
                let cache = &*axis_cache;
                let costs: Vec<Sampled> = missing
                    .par_iter()
                    .map(|c| sampled_cost(ctx, c, best - penalty(c), cache))
                    .collect();
                memo.extend(missing.into_iter().cloned().zip(costs));
            };
        // Coordinate descent from an even split of the budget: each axis in
        // turn takes the size that minimises the objective with the others
        // fixed (so an axis that does not help shrinks and frees cells for
        // the next one).
        let even = sizes
            .iter()
            .copied()
            .filter(|s| s.checked_pow(n as u32).is_some_and(|t| t <= max_cells))
            .max()
            .unwrap_or(1);
        let mut cells = vec![even; n];
        fill(
            std::slice::from_ref(&cells),
            memo,
            axis_cache,
            f64::INFINITY,
        );
        let mut value = objective(&cells, memo).unwrap_or(f64::INFINITY);
        for _ in 0..DESCENT_PASSES {
            // A pass that changes nothing would repeat itself: stop.
            let before = cells.clone();
            for j in 0..n {
                let others: usize = (0..n).filter(|&k| k != j).map(|k| cells[k]).product();
                // Every size of axis j from the same base (the others fixed),
                // costed in parallel, then taken in order: the first strict
                // improvement of the running best wins, as in a sequential scan.
                let tries: Vec<Vec<usize>> = sizes
                    .iter()
                    .filter(|&&s| s != cells[j] && s.saturating_mul(others) <= max_cells)
                    .filter(|&&s| s * others >= 2)
                    .map(|&s| {
                        let mut next = cells.clone();
                        next[j] = s;
                        next
                    })
                    .collect();
                fill(&tries, memo, axis_cache, value);
                for next in tries {
                    if let Some(v) = objective(&next, memo) {
                        if v < value {
                            value = v;
                            cells = next;
                        }
                    }
                }
            }
            if cells == before {
                break;
            }
        }
        (cells.iter().product::<usize>() >= 2).then_some(cells)
    }
}

/// Sampled costs by cells per axis (shared by the descents of all shares).
type Memo = HashMap<Vec<usize>, Sampled>;

/// The cells of an axis by (axis, cells on it); None when it cannot be cut
/// that finely (shared by all candidate grids).
type AxisCache = HashMap<(usize, usize), Option<Axis>>;

/// Shares of the byte budget tried for the grid itself (the rest pays for
/// the pruned subtrees' new nodes): a grid of all of it saves the most
/// tests where the tree is shallow, half leaves room for pruned subtrees
/// where the cells cut through many nodes. Smaller shares give grids too
/// coarse to save tests and cost a full grid build each.
const GRID_SHARES: [f64; 2] = [1.0, 0.5];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_cells_tile_the_floats_of_the_axis() {
        for cells in [1, 2, 3, 7, 10, 33] {
            let (s, a) =
                axis_cells::<f32>(-1.0, f64::from(std::f32::consts::FRAC_PI_2), cells).unwrap();
            assert_eq!(a.len(), cells);
            let lo = -1.0_f32;
            for (k, (l, u)) in a.iter().enumerate() {
                let (l, u) = (*l as f32, *u as f32);
                assert!(l <= u);
                // The emitted arithmetic, written out.
                let index = |v: f32| {
                    let t = (v - lo) * s as f32 + 12582912.0;
                    t.to_bits().wrapping_sub(12582912.0_f32.to_bits()) as usize
                };
                for v in [l, u] {
                    assert_eq!(index(v), k, "cells {cells}, v {v}");
                }
                if k > 0 {
                    let below = f32::from_key(l.to_key() - 1);
                    assert_eq!(index(below), k - 1, "cells {cells}, below {below}");
                }
            }
        }
    }

    /// Every cell start, walked as the module walks it, gives the input of
    /// the root walk bit for bit (or none where it gives none): at seeded
    /// points and at the first and last float of every cell on every axis
    /// (where the cell index rounds); and an unguarded cell's leaf has no
    /// failing guard. Returns how many points the grid sent to another
    /// leaf than the root walk's (one of the same answer, `emit::answer`).
    fn check_against_root_walk<R: Real>(law: &ExplicitLaw) -> usize {
        use rand::{Rng, SeedableRng};
        let g = law.grid().expect("a grid");
        let n = law.n_x;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (_, axes) = axes::<R>(law, &g.cells).unwrap();
        let mut points: Vec<Vec<R>> = (0..20_000)
            .map(|_| {
                (0..n)
                    .map(|j| R::from_f64(rng.random_range(law.x_min[j]..=law.x_max[j])))
                    .collect()
            })
            .collect();
        for (j, axis) in axes.iter().enumerate() {
            for (l, u) in axis {
                for v in [*l, *u] {
                    let mut x: Vec<R> = (0..n)
                        .map(|k| R::from_f64(rng.random_range(law.x_min[k]..=law.x_max[k])))
                        .collect();
                    x[j] = R::from_f64(v);
                    points.push(x);
                }
            }
        }
        let mut other_leaf = 0;
        for x in &points {
            let at = x.iter().map(|v| v.to_f64()).collect::<Vec<_>>();
            let root_leaf = crate::ir::walk::locate(law, x).unwrap();
            let root = crate::ir::walk::leaf_input(law, root_leaf, x, true);
            let (leaf, guarded) = g.walk_leaf(law, x).unwrap();
            assert_eq!(
                crate::ir::walk::leaf_input(law, leaf, x, guarded),
                root,
                "at {at:?}"
            );
            // The cell's guard flag skips only guards that hold.
            assert_eq!(
                crate::ir::walk::leaf_input(law, leaf, x, true),
                root,
                "unguarded cell fails a guard at {at:?}"
            );
            other_leaf += usize::from(leaf != root_leaf);
        }
        other_leaf
    }

    use super::super::shipped_law as shipped;

    /// The grids of the shipped laws give the root walk's inputs in both
    /// float types, and on each some states reach another leaf of the
    /// same answer (so the check covers leaves that stand for others).
    #[test]
    fn grid_walk_is_the_root_walk_on_the_shipped_laws() {
        for name in [
            "unicycle_paper",
            "coupled_masses",
            "double_integrator",
            "spring_tracking",
        ] {
            let mut law = shipped(name);
            for float in [crate::ir::FloatKind::F32, crate::ir::FloatKind::F64] {
                law.float = float;
                let other = match float {
                    crate::ir::FloatKind::F32 => check_against_root_walk::<f32>(&law),
                    crate::ir::FloatKind::F64 => check_against_root_walk::<f64>(&law),
                };
                assert!(
                    other > 0,
                    "{name} {float:?}: no state reached a standing leaf"
                );
            }
        }
    }

    /// The search's cost of a cell (pruned height and guard flags computed
    /// without storing the subtree) equals the cost read off the subtree
    /// pruned into a hash-consed forest, as a built grid stores it, on every
    /// cell of several grids of the shipped laws.
    #[test]
    fn sampled_cell_cost_is_the_cost_of_the_stored_pruned_subtree() {
        for name in ["unicycle_paper", "coupled_masses", "double_integrator"] {
            let law = shipped(name);
            let ctx = Ctx::new::<f64>(&law, None);
            let mut cell = Cell::new(law.tree.plane_count(), law.tree.leaves.len());
            for per_axis in [1, 2, 3, 5, 8] {
                let cells = vec![per_axis; law.n_x];
                let (_, axes) = axes::<f64>(&law, &cells).expect("axes");
                let total: usize = cells.iter().product();
                for i in 0..total {
                    cell.load(i, &axes);
                    let fast = ctx.cell_cost(&mut cell).expect("cost");
                    let start = ctx.deepest(&mut cell).expect("start");
                    let (mut forest, seeded) = seed_forest(&law.tree).expect("seeded");
                    let start = match start {
                        Child::Node(k) => seeded[k].expect("mapped"),
                        leaf => leaf,
                    };
                    let pruned = ctx.prune(start, &mut cell, &mut forest).expect("prune");
                    let mut leaves = Vec::new();
                    forest.leaves(pruned, &mut leaves);
                    leaves.sort_unstable();
                    leaves.dedup();
                    let (guarded, outside) = ctx.guard_flags(&leaves, &mut cell);
                    let cost = forest.height_of(pruned) as f64 + f64::from(u8::from(guarded));
                    let weight = if outside { 0.0 } else { 1.0 };
                    assert_eq!(fast, (cost, weight), "{name}, grid {cells:?}, cell {i}");
                }
            }
        }
    }

    /// The law's table budget (the spec's `codegen.table_bytes`) bounds
    /// the tables with their grid: none at 0 bytes, the tree's alone when
    /// the budget is below them; a larger budget than the region table's
    /// buys a finer grid that stays within it, whose walks are the root
    /// walk's.
    #[test]
    fn the_table_budget_bounds_the_grid() {
        let mut law = shipped("coupled_masses");
        let default = law.emit_plan();
        let default_grid = default.grid.expect("the shipped law has a grid");
        assert!(default.stats.table_bytes <= default.stats.region_table_bytes);
        law.table_budget = Some(0);
        let tree_bytes = law.emit_plan().stats.table_bytes;
        assert!(tree_bytes < default.stats.table_bytes);
        for budget in [0, tree_bytes - 1, tree_bytes] {
            law.table_budget = Some(budget);
            let plan = law.emit_plan();
            assert!(plan.grid.is_none(), "budget {budget}");
            assert_eq!(plan.stats.table_bytes, tree_bytes, "budget {budget}");
        }
        let budget = 4 * default.stats.region_table_bytes;
        law.table_budget = Some(budget);
        let plan = law.emit_plan();
        let grid = plan.grid.clone().expect("a grid");
        assert!(plan.stats.table_bytes > default.stats.table_bytes);
        assert!(
            plan.stats.table_bytes <= budget,
            "{}",
            plan.stats.table_bytes
        );
        assert!(
            grid.cells.iter().product::<usize>() > default_grid.cells.iter().product::<usize>(),
            "{:?} against {:?}",
            grid.cells,
            default_grid.cells
        );
        check_against_root_walk::<f32>(&law);
        check_against_root_walk::<f64>(&law);
    }

    /// With bytes to spare for millions of cells, the search on a deep
    /// tree (three_masses, depth 26, whose walk every finer grid shortens)
    /// stops at [`MAX_GRID_CELLS`], and comes near it.
    #[test]
    fn a_large_budget_stops_at_the_cell_cap() {
        let law = shipped("three_masses");
        let budget = GridBudget {
            bytes: 1 << 30,
            entry_bytes: 2,
            node_bytes: 16,
            max_nodes: 1 << 15,
            node_bytes_left: 0,
        };
        let grid = law
            .grid_within::<f32>(budget, None)
            .expect("no deadline")
            .expect("a grid");
        let cells = grid.cells.iter().product::<usize>();
        assert!(cells <= MAX_GRID_CELLS, "{:?}", grid.cells);
        assert!(cells > MAX_GRID_CELLS / 2, "{:?}", grid.cells);
    }

    /// A deadline that has passed stops the grid search with `GridLate`
    /// (no grid chosen by a search cut short); one far ahead, or none,
    /// gives the same plan as the plain search.
    #[test]
    fn the_grid_search_holds_its_deadline() {
        for name in ["unicycle_paper", "coupled_masses", "double_integrator"] {
            let law = shipped(name);
            let plain = law.emit_plan();
            assert!(plain.grid.is_some(), "{name}: the shipped law has a grid");
            let past = Instant::now();
            std::thread::sleep(std::time::Duration::from_millis(2));
            assert_eq!(law.emit_plan_within(Some(past)), Err(GridLate), "{name}");
            let ahead = Instant::now() + std::time::Duration::from_secs(3600);
            assert_eq!(law.emit_plan_within(Some(ahead)).ok(), Some(plain.clone()));
            assert_eq!(law.emit_plan_within(None).ok(), Some(plain));
        }
    }
}
