//! Sizes of the emitted tables and of the tree (`mpcgen inspect`, `build`).

use serde::{Deserialize, Serialize};

use super::{ExplicitLaw, FloatKind};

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
    /// Bytes of one `Real`.
    pub real_bytes: usize,
    /// Bytes of one table index (`u16` or `u32`).
    pub index_bytes: usize,
    /// Bytes of all emitted `static` tables.
    pub table_bytes: usize,
    /// Bytes of the reference region table (the goal's upper bound): every
    /// region's halfspaces `[a, b]` stored once in `Real`, the unique law
    /// table, and a law index per region.
    pub region_table_bytes: usize,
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

impl ExplicitLaw {
    /// The hyperplane layout of the emitted tables.
    pub fn plane_layout(&self) -> PlaneLayout {
        let tree = &self.tree;
        let mut slot = vec![usize::MAX; tree.plane_count()];
        for (i, node) in tree.nodes.iter().enumerate() {
            if let Some(s) = slot.get_mut(node.plane) {
                if *s == usize::MAX {
                    *s = i;
                }
            }
        }
        let mut extra = Vec::new();
        for (k, s) in slot.iter_mut().enumerate() {
            if *s == usize::MAX {
                *s = tree.nodes.len() + extra.len();
                extra.push(k);
            }
        }
        PlaneLayout { slot, extra }
    }

    /// Sizes of the tables that [`crate::emit::emit_module`] writes.
    pub fn table_stats(&self) -> TableStats {
        let tree = &self.tree;
        let n = self.n_x;
        let real_bytes = match self.float {
            FloatKind::F32 => 4,
            FloatKind::F64 => 8,
        };
        let planes = tree.plane_count();
        let nodes = tree.nodes.len();
        let leaves = tree.leaves.len();
        let leaf_regions: usize = tree.leaves.iter().map(|l| l.regions.len()).sum();
        let facets: usize = tree.region_facets.iter().map(Vec::len).sum();
        let guards: usize = tree.leaves.iter().map(|l| l.guards.len()).sum();
        let extra_planes = self.plane_layout().extra.len();
        let largest_index = [
            nodes + leaves,
            2 * (nodes + extra_planes) + 1,
            leaf_regions,
            facets,
            guards,
            self.regions.len(),
            self.laws.len(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0);
        let index_bytes = if largest_index <= usize::from(u16::MAX) {
            2
        } else {
            4
        };
        let law_bytes = real_bytes * self.laws.len() * self.n_u * (n + 1);
        // Node hyperplanes inline, the other planes once, the laws; indices:
        // two children per node, three per leaf, one end per region, and the
        // region, guard and facet lists.
        let table_bytes = real_bytes * (nodes + extra_planes) * (n + 1)
            + law_bytes
            + index_bytes
                * (2 * nodes + 3 * leaves + leaf_regions + guards + self.regions.len() + facets);
        // The reference: every region's halfspaces once, the same unique law
        // table, and one law index per region (what a scan needs to answer).
        let region_table_bytes =
            real_bytes * (n + 1) * self.regions.iter().map(|r| r.b.len()).sum::<usize>()
                + law_bytes
                + index_bytes * self.regions.len();
        TableStats {
            regions: self.regions.len(),
            laws: self.laws.len(),
            planes,
            planes_in_tree: tree.planes_in_tree(),
            nodes,
            leaves,
            leaf_regions,
            facets,
            guards,
            feasible_set_facets: tree.stats.feasible_set_facets,
            depth: tree.depth,
            real_bytes,
            index_bytes,
            table_bytes,
            region_table_bytes,
        }
    }
}
