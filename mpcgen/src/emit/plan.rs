//! The emission plan: what the emitted module holds (the grid in front of
//! the tree, the hyperplane layout, the index widths) and the table sizes
//! that follow, decided once and passed to the emitter, `inspect`, `build`
//! and `regen`.

use serde::{Deserialize, Serialize};

use super::grid::{Grid, GridBudget, GridLate};
use super::layout::{self, Shape};
use crate::ir::{ExplicitLaw, FloatKind};
use crate::tree::{Child, Node};

/// Sizes of a law's emitted tables and tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TableStats {
    /// Critical regions.
    pub regions: usize,
    /// Unique laws.
    pub laws: usize,
    /// Unique hyperplanes (region facets, shared facets once).
    pub planes: usize,
    /// Hyperplanes that some tree node tests.
    pub planes_in_tree: usize,
    /// Internal tree nodes.
    pub nodes: usize,
    /// Nodes of the emitted module: the tree's, and with a grid the
    /// pruned subtrees that some cells start in.
    pub emitted_nodes: usize,
    /// Leaves (deduplicated).
    pub leaves: usize,
    /// Entries of the leaves' region lists.
    pub leaf_regions: usize,
    /// Region facets (entries of the facet table).
    pub facets: usize,
    /// Entries of the leaves' guard lists (feasible-set facets).
    pub guards: usize,
    /// Facets of the feasible set.
    pub feasible_set_facets: usize,
    /// Longest root-to-leaf path.
    pub depth: usize,
    /// Cells of the grid in front of the tree (0: no grid).
    pub grid_cells: usize,
    /// Longest walk from a grid cell's start to a leaf (hyperplane tests);
    /// `depth` without a grid.
    pub grid_height: usize,
    /// Bytes of one `Real`.
    pub real_bytes: usize,
    /// Bytes of one table index (`u8`, `u16` or `u32`).
    pub index_bytes: usize,
    /// Bytes of one grid entry (0: no grid).
    pub grid_entry_bytes: usize,
    /// Bytes of all emitted `static` tables (the grid included).
    pub table_bytes: usize,
    /// A static bound on the floating-point operations of one `control()`
    /// call (each multiply, add, subtract and comparison counts one): the
    /// box test (2 per axis), the grid cell (3 per axis), and the dearest
    /// path from the walk's start (the cell's or the root) through its
    /// leaf: the walk (steps of three hyperplane tests, each step two
    /// levels down, a test 2 per axis) and the leaf ([`crate::tree::Leaf::ops`]:
    /// its guards and scanned region facets, 2 per axis + 1 each, one
    /// comparison per scanned region, and the law with its clamp, 2 per
    /// axis + 2 per input; a lattice leaf's laws at 2 per axis + 1 each and
    /// input, one comparison per term entry, the clamp). Integer work
    /// (indices, loads) is not counted; on a target it scales with the same
    /// terms.
    pub worst_case_ops: usize,
    /// [`TableStats::worst_case_ops`] for bare-metal targets, whose walk
    /// tests one hyperplane per level (in an `f64` module each test is the
    /// f32 sign filter, `4n + 4` operations, and then the f64 test).
    pub worst_case_ops_bare_metal: usize,
    /// Bytes of the reference region table (the goal's upper bound): every
    /// region's halfspaces `[a, b]` stored once in `Real`, the unique law
    /// table, and a law index per region in the smallest unsigned type that
    /// holds it.
    pub region_table_bytes: usize,
}

/// The dearest walk and leaf of a call from any of `starts` (the grid's
/// cell starts, or the root), in float operations: hosted (a step tests
/// the node and both its children, `3 test` operations, and lands on a
/// grandchild or a leaf child) and bare metal (one test a level, of
/// `bare_test` operations, and the leaves' `leaf_ops_bare`). Computed
/// from the last node back, as every child is numbered after its node;
/// None when one is not.
fn path_ops(
    nodes: &[Node],
    (leaf_ops, leaf_ops_bare): (&[usize], &[usize]),
    starts: &[Child],
    test: usize,
    bare_test: usize,
) -> Option<(usize, usize)> {
    // The cost below child c: a leaf's own (`leaves`), a node's so far.
    let below = |c: Child, of: &[usize], leaves: &[usize]| match c {
        Child::Leaf(l) => leaves.get(l).copied().unwrap_or(0),
        Child::Node(j) => of.get(j).copied().unwrap_or(0),
    };
    let leaf = |l: usize| leaf_ops.get(l).copied().unwrap_or(0);
    let value = |c: Child, of: &[usize]| below(c, of, leaf_ops);
    let value_bare = |c: Child, of: &[usize]| below(c, of, leaf_ops_bare);
    let mut hosted = vec![0; nodes.len()];
    let mut bare = vec![0; nodes.len()];
    for (k, node) in nodes.iter().enumerate().rev() {
        let mut landing = 0;
        for c in [node.below, node.above] {
            match c {
                Child::Node(j) if j <= k => return None,
                Child::Node(j) => {
                    let child = nodes.get(j)?;
                    landing = landing
                        .max(value(child.below, &hosted))
                        .max(value(child.above, &hosted));
                }
                Child::Leaf(l) => landing = landing.max(leaf(l)),
            }
        }
        hosted[k] = 3 * test + landing;
        bare[k] = bare_test + value_bare(node.below, &bare).max(value_bare(node.above, &bare));
    }
    Some(starts.iter().fold((0, 0), |(h, b), s| {
        (h.max(value(*s, &hosted)), b.max(value_bare(*s, &bare)))
    }))
}

/// Where the emitted module stores each hyperplane (see `emit::module`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlaneLayout {
    /// Per plane: its slot, the first node that tests it, or `nodes + k`
    /// for row `k` of the extra plane table.
    pub slot: Vec<usize>,
    /// Planes that no node tests, in slot order.
    pub extra: Vec<usize>,
}

/// What the emitted module holds, decided once for the sizes and the
/// emitter alike.
#[derive(Debug, Clone, PartialEq)]
pub struct EmitPlan {
    /// The nodes the module stores (the tree's, or the grid's forest).
    pub nodes: Vec<Node>,
    /// Hyperplane storage.
    pub layout: PlaneLayout,
    /// Bytes of a table index (1, 2 or 4).
    pub index_bytes: usize,
    /// The tree is a single leaf: no walk, no leaf table (its law, and its
    /// region when it has one, are constants).
    pub single_leaf: bool,
    /// Some leaf meets several regions, so `region()` compares slacks and
    /// needs the region facet tables.
    pub needs_slack: bool,
    /// The grid in front of the tree, if one pays.
    pub grid: Option<Grid>,
    /// Grid entries carry a low "test the guards" bit (the law has guards).
    pub guard_flag: bool,
    /// Bytes of a grid entry (1, 2 or 4; 0 without a grid).
    pub grid_entry_bytes: usize,
    /// The sizes.
    pub stats: TableStats,
}

/// The sizes and the grid budget that a plan starts from.
struct PlanParts {
    /// The sizes of the tree alone.
    plain: TableStats,
    /// Bytes of the reference region table.
    region_table_bytes: usize,
    /// Grid entries carry a "test the guards" bit.
    guard_flag: bool,
    /// What a grid may cost.
    budget: GridBudget,
}

/// The smallest of 1, 2 and 4 bytes that holds `v`.
fn bytes_for(v: usize) -> usize {
    if v <= usize::from(u8::MAX) {
        1
    } else if v <= usize::from(u16::MAX) {
        2
    } else {
        4
    }
}

impl ExplicitLaw {
    /// Whether the emitted module's bare-metal walk tests each plane first
    /// in f32 (`emit::module`'s sign filter): an `f64` module with a tree
    /// to walk.
    pub(crate) fn f32_filter(&self) -> bool {
        self.float == FloatKind::F64 && !matches!(self.tree.root, Child::Leaf(_))
    }

    /// The hyperplane layout of the emitted tables. Runs the whole
    /// [`Self::emit_plan`] (the grid search): where the plan is at hand,
    /// read its `layout`.
    pub fn plane_layout(&self) -> PlaneLayout {
        self.emit_plan().layout
    }

    /// The hyperplane layout of tables whose nodes are `nodes`.
    fn plane_layout_of(&self, nodes: &[Node]) -> PlaneLayout {
        let tree = &self.tree;
        let mut slot = vec![usize::MAX; tree.plane_count()];
        for (i, node) in nodes.iter().enumerate() {
            if let Some(s) = slot.get_mut(node.plane) {
                if *s == usize::MAX {
                    *s = i;
                }
            }
        }
        let mut extra = Vec::new();
        for (k, s) in slot.iter_mut().enumerate() {
            if *s == usize::MAX {
                *s = nodes.len() + extra.len();
                extra.push(k);
            }
        }
        PlaneLayout { slot, extra }
    }

    /// Sizes of the tables that [`crate::emit::emit_module`] writes. Runs
    /// the whole [`Self::emit_plan`] (the grid search): where the plan is
    /// at hand, read its `stats`.
    pub fn table_stats(&self) -> TableStats {
        self.emit_plan().stats
    }

    /// The grid that the emitted module puts in front of its tree, if any.
    /// Runs the whole [`Self::emit_plan`]: where the plan is at hand, read
    /// its `grid`.
    pub fn grid(&self) -> Option<Grid> {
        self.emit_plan().grid
    }

    /// The layout of the emitted module and its sizes.
    pub fn emit_plan(&self) -> EmitPlan {
        match self.emit_plan_within(None) {
            Ok(plan) => plan,
            // Without a deadline the grid search is never late; the arm
            // keeps the function total.
            Err(GridLate) => self.plan_with_grid(None, &self.plan_parts()),
        }
    }

    /// [`Self::emit_plan`] held to a deadline (the build's time limit):
    /// [`GridLate`] once it passes during the grid search.
    pub fn emit_plan_within(
        &self,
        deadline: Option<std::time::Instant>,
    ) -> Result<EmitPlan, GridLate> {
        let parts = self.plan_parts();
        let grid = if matches!(self.tree.root, Child::Leaf(_)) {
            None
        } else {
            match self.float {
                FloatKind::F32 => self.grid_within::<f32>(parts.budget, deadline)?,
                FloatKind::F64 => self.grid_within::<f64>(parts.budget, deadline)?,
            }
        };
        let plan = self.plan_with_grid(grid, &parts);
        // The budget holds whatever the search estimated: a grid whose
        // tables pass it (an index type that grew) is dropped.
        let budget = self.table_budget.unwrap_or(parts.region_table_bytes);
        if plan.grid.is_some() && plan.stats.table_bytes > budget.max(parts.plain.table_bytes) {
            return Ok(self.plan_with_grid(None, &parts));
        }
        Ok(plan)
    }

    /// What the plan is made of before the grid is chosen.
    fn plan_parts(&self) -> PlanParts {
        let tree = &self.tree;
        let n = self.n_x;
        let real_bytes = match self.float {
            FloatKind::F32 => 4,
            FloatKind::F64 => 8,
        };
        let leaves = tree.leaves.len();
        let guards: usize = tree.leaves.iter().map(|l| l.guards.len()).sum();
        let law_bytes = real_bytes * self.laws.len() * self.n_u * (n + 1);
        // The reference: every region's halfspaces once, the same unique law
        // table, and one law index per region (what a scan needs to answer).
        let region_table_bytes =
            real_bytes * (n + 1) * self.regions.iter().map(|r| r.b.len()).sum::<usize>()
                + law_bytes
                + bytes_for(self.laws.len().saturating_sub(1)) * self.regions.len();
        let guard_flag = guards > 0;
        let flag = usize::from(guard_flag);
        // The tree alone, then a grid in front of it with what the table
        // budget leaves (`codegen.table_bytes`, by default the region
        // table's bytes: the size goal), keeping the index types.
        let plain = self.sizes(&tree.nodes, None, 0);
        let index_max = match plain.index_bytes {
            1 => usize::from(u8::MAX),
            2 => usize::from(u16::MAX),
            _ => u32::MAX as usize,
        };
        // Facet codes number the nodes and the planes no node tests
        // (`2 · (nodes + extra) + 1`): the grid's nodes include the
        // tree's, so its untested planes are at most the tree's.
        let extra_planes = self.plane_layout_of(&tree.nodes).extra.len();
        let entry_bytes = bytes_for(((tree.nodes.len() + leaves).saturating_sub(1) << flag) | flag);
        let entry_max = match entry_bytes {
            1 => usize::from(u8::MAX),
            2 => usize::from(u16::MAX),
            _ => u32::MAX as usize,
        };
        let budget = GridBudget {
            bytes: self
                .table_budget
                .unwrap_or(region_table_bytes)
                .saturating_sub(plain.table_bytes),
            entry_bytes,
            node_bytes: real_bytes * (n + 1) + 2 * plain.index_bytes,
            max_nodes: (index_max.saturating_sub(1) / 2)
                .saturating_sub(extra_planes)
                .min(index_max.saturating_sub(leaves))
                .min((entry_max >> flag).saturating_sub(leaves)),
            node_bytes_left: 0,
        };
        PlanParts {
            plain,
            region_table_bytes,
            guard_flag,
            budget,
        }
    }

    /// The plan of the module with `grid` in front of the tree (or none).
    fn plan_with_grid(&self, grid: Option<Grid>, parts: &PlanParts) -> EmitPlan {
        let tree = &self.tree;
        let (nodes, mut stats) = match &grid {
            Some(g) => (
                g.nodes.clone(),
                self.sizes(&g.nodes, Some(g), parts.budget.entry_bytes),
            ),
            None => (tree.nodes.clone(), parts.plain),
        };
        stats.region_table_bytes = parts.region_table_bytes;
        EmitPlan {
            layout: self.plane_layout_of(&nodes),
            nodes,
            index_bytes: stats.index_bytes,
            single_leaf: matches!(tree.root, Child::Leaf(_)),
            needs_slack: tree.leaves.iter().any(|l| l.regions.len() > 1),
            grid_entry_bytes: stats.grid_entry_bytes,
            grid,
            guard_flag: parts.guard_flag,
            stats,
        }
    }

    /// The sizes of the module with `nodes` and `grid` (region table bytes
    /// left 0).
    fn sizes(&self, nodes: &[Node], grid: Option<&Grid>, entry_bytes: usize) -> TableStats {
        let tree = &self.tree;
        let n = self.n_x;
        let real_bytes = match self.float {
            FloatKind::F32 => 4,
            FloatKind::F64 => 8,
        };
        let layout = self.plane_layout_of(nodes);
        let shape = Shape::of(self, nodes.len(), layout.extra.len(), grid.map(Grid::len));
        let Shape {
            nodes: n_nodes,
            extra_planes,
            leaves,
            leaf_regions,
            facets,
            guards,
            scan,
            ..
        } = shape;
        let largest_index = [
            n_nodes + leaves,
            2 * (n_nodes + extra_planes) + 1,
            leaf_regions,
            facets,
            guards,
            self.regions.len(),
            self.laws.len() + usize::from(scan),
            // Lattice leaves' law codes and their slices' ends.
            self.laws.len() + 1 + shape.lattices,
            shape.lattice_laws,
            shape.lattice_terms,
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let index_bytes = bytes_for(largest_index);
        let grid_cells = grid.map_or(0, Grid::len);
        let grid_entry_bytes = if grid.is_some() { entry_bytes } else { 0 };
        let table_bytes = layout::table_bytes(&shape, real_bytes, index_bytes, grid_entry_bytes);
        let law_ops = self.n_u * (2 * n + 2);
        let leaf_ops: Vec<usize> = tree
            .leaves
            .iter()
            .map(|l| l.ops(n, self.n_u, tree.scanned_facets(l)))
            .collect();
        let starts: Vec<Child> = match grid {
            Some(g) => g.start.clone(),
            None => vec![tree.root],
        };
        let height = grid.map_or(tree.depth, |g| g.height);
        // A test: n multiplies, n - 1 adds and a comparison; on bare metal
        // an f64 module's test runs the f32 filter first (`emit::module`):
        // 2n multiplies and adds for the value, n comparisons and n adds
        // for the magnitude, a multiply and an add for the threshold and
        // two comparisons.
        let test_ops = 2 * n;
        let bare_test_ops = if self.f32_filter() {
            test_ops + 4 * n + 4
        } else {
            test_ops
        };
        // Each guard filtered in f32 first on bare metal, as each test.
        let leaf_ops_bare: Vec<usize> = tree
            .leaves
            .iter()
            .zip(&leaf_ops)
            .map(|(l, ops)| ops + l.guards.len() * (bare_test_ops - test_ops))
            .collect();
        let (walk_ops, walk_ops_bare) = match path_ops(
            nodes,
            (&leaf_ops, &leaf_ops_bare),
            &starts,
            test_ops,
            bare_test_ops,
        ) {
            Some(dearest) => dearest,
            // Children before their node (not a tree the construction
            // makes): the longest walk and the dearest leaf apart.
            None => {
                let leaf = leaf_ops.iter().copied().max().unwrap_or(law_ops);
                let leaf_bare = leaf_ops_bare.iter().copied().max().unwrap_or(law_ops);
                (
                    3 * height.div_ceil(2) * test_ops + leaf,
                    height * bare_test_ops + leaf_bare,
                )
            }
        };
        let rest = 2 * n + grid.map_or(0, |_| 3 * n);
        let (worst_case_ops, worst_case_ops_bare_metal) = (rest + walk_ops, rest + walk_ops_bare);
        TableStats {
            regions: self.regions.len(),
            laws: self.laws.len(),
            planes: tree.plane_count(),
            planes_in_tree: tree.planes_in_tree(),
            nodes: tree.nodes.len(),
            emitted_nodes: n_nodes,
            leaves,
            leaf_regions,
            facets,
            guards,
            feasible_set_facets: tree.stats.feasible_set_facets,
            depth: tree.depth,
            grid_cells,
            grid_height: grid.map_or(tree.depth, |g| g.height),
            real_bytes,
            index_bytes,
            grid_entry_bytes,
            table_bytes,
            worst_case_ops,
            worst_case_ops_bare_metal,
            region_table_bytes: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(plane: usize, below: Child, above: Child) -> Node {
        Node {
            plane,
            below,
            above,
        }
    }

    /// A hand tree: node 0 (a leaf of 5 operations below, node 1 above),
    /// node 1 (leaves of 7 and 100): bare metal, the dearest path is two
    /// tests (of 12 operations hosted, 40 bare: an f64 module's filtered
    /// test) and the 100 leaf; hosted, one step of three tests lands on
    /// either leaf of node 1.
    #[test]
    fn the_dearest_path_by_hand() {
        let nodes = [
            node(0, Child::Leaf(0), Child::Node(1)),
            node(1, Child::Leaf(1), Child::Leaf(2)),
        ];
        let ops = [5, 7, 100];
        assert_eq!(
            path_ops(&nodes, (&ops, &ops), &[Child::Node(0)], 12, 40),
            Some((3 * 12 + 100, 2 * 40 + 100))
        );
        // From node 1 (a grid cell's start), or a leaf start.
        assert_eq!(
            path_ops(
                &nodes,
                (&ops, &ops),
                &[Child::Node(1), Child::Leaf(0)],
                12,
                40
            ),
            Some((3 * 12 + 100, 40 + 100))
        );
        // The bare walk's leaves cost their own (guards filtered first).
        let bare = [5, 7, 300];
        assert_eq!(
            path_ops(&nodes, (&ops, &bare), &[Child::Node(0)], 12, 40),
            Some((3 * 12 + 100, 2 * 40 + 300))
        );
        // A child numbered before its node: no bound from this order.
        let backwards = [
            node(1, Child::Leaf(1), Child::Leaf(2)),
            node(0, Child::Leaf(0), Child::Node(0)),
        ];
        assert_eq!(
            path_ops(&backwards, (&ops, &ops), &[Child::Node(1)], 12, 40),
            None
        );
    }
}
