//! The emitted module's runs in module order, code and `static` tables,
//! with each table's length: the one list that the emitter walks (one
//! piece per run, `emit::module`) and from which the plan's table sizes
//! are summed (`emit::plan`), so the two cannot disagree.

use crate::ir::ExplicitLaw;
use crate::tree::Child;

/// One run of the emitted module.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Run {
    /// The header comment, attributes and constants.
    Header,
    /// `NODE_A`: node hyperplane normals.
    NodeA,
    /// `NODE_B`: node hyperplane offsets.
    NodeB,
    /// `PLANE_A`: normals of the planes no node tests.
    PlaneA,
    /// `PLANE_B`: their offsets.
    PlaneB,
    /// `GUARDS`: the leaves' guard facets.
    Guards,
    /// `LAW_F`: the laws' gains.
    LawF,
    /// `LAW_G`: the laws' offsets.
    LawG,
    /// Functions every module has.
    SharedFns,
    /// `SCAN_LEAF` (modules with scan leaves).
    ScanConst,
    /// `REGION_LAW`: each region's law (modules with scan leaves).
    RegionLaw,
    /// The lattice leaves' constants and `lattice()`.
    LatticeFns,
    /// `LATTICES`: per lattice leaf, the ends of its slices.
    Lattices,
    /// `LATTICE_LAWS`: the lattice leaves' laws.
    LatticeLaws,
    /// `LATTICE_TERMS`: their terms (bit masks).
    LatticeTerms,
    /// The walk of a tree that is one leaf.
    SingleLeafFns,
    /// `N_LEAVES` and the leaf codes' constants.
    LeavesConst,
    /// `NODE_NEXT`: two children per node.
    NodeNext,
    /// `LEAVES`: per leaf, its law and the ends of its slices.
    Leaves,
    /// The node test.
    StepFns,
    /// The walk from a node to its leaf.
    WalkFns,
    /// The grid's constants.
    GridConsts,
    /// `GRID`: each cell's start.
    Grid,
    /// The cell of a state and the walk from it.
    GridLocate,
    /// The walk from the root.
    RootLocate,
    /// The slack test's constants.
    SlackConsts,
    /// `LEAF_REGIONS`: the leaves' region lists.
    LeafRegions,
    /// `REGION_FACETS`: per region, the end of its slice of `FACETS`.
    RegionFacets,
    /// `FACETS`: every region's facets.
    Facets,
    /// `region()` by the largest smallest slack.
    SlackRegionFns,
    /// `region()` of a tree that is one leaf of one region.
    SingleRegionFn,
    /// The constants of a leaf's single region.
    LeafRegionsConst,
    /// `region()` of leaves of one region each.
    UniqueRegionFn,
}

/// What a table's entries are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Entry {
    /// A `Real`.
    Real,
    /// A table index (`u8`, `u16` or `u32`).
    Index,
    /// A grid cell's start.
    Cell,
    /// A lattice term's bit mask (`u8`).
    Mask,
}

/// The counts that the module's runs depend on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    /// State dimension.
    pub n: usize,
    /// Emitted nodes.
    pub nodes: usize,
    /// Planes that no node tests.
    pub extra_planes: usize,
    /// Unique laws times inputs.
    pub law_rows: usize,
    /// Inputs.
    pub inputs: usize,
    /// Regions.
    pub regions: usize,
    /// Leaves.
    pub leaves: usize,
    /// Entries of the leaves' region lists.
    pub leaf_regions: usize,
    /// Entries of the leaves' guard lists.
    pub guards: usize,
    /// Region facets.
    pub facets: usize,
    /// Grid cells (None: no grid).
    pub grid_cells: Option<usize>,
    /// Some leaf is a scan leaf.
    pub scan: bool,
    /// Lattice leaves, their laws and their terms (all inputs).
    pub lattices: usize,
    pub lattice_laws: usize,
    pub lattice_terms: usize,
    /// The tree is one leaf.
    pub single_leaf: bool,
    /// Some leaf holds several regions (`region()` compares slacks).
    pub needs_slack: bool,
}

impl Shape {
    /// The shape of `law`'s module with `nodes` emitted nodes,
    /// `extra_planes` planes outside them and `grid_cells` grid cells.
    pub fn of(
        law: &ExplicitLaw,
        nodes: usize,
        extra_planes: usize,
        grid_cells: Option<usize>,
    ) -> Self {
        let tree = &law.tree;
        Shape {
            n: law.n_x,
            nodes,
            extra_planes,
            law_rows: law.laws.len() * law.n_u,
            inputs: law.n_u,
            regions: law.regions.len(),
            leaves: tree.leaves.len(),
            leaf_regions: tree.leaves.iter().map(|l| l.regions.len()).sum(),
            guards: tree.leaves.iter().map(|l| l.guards.len()).sum(),
            facets: tree.region_facets.iter().map(Vec::len).sum(),
            grid_cells,
            scan: tree.has_scan_leaves(),
            lattices: tree.leaves.iter().filter(|l| l.lattice.is_some()).count(),
            lattice_laws: tree
                .leaves
                .iter()
                .filter_map(|l| l.lattice.as_ref())
                .map(|lat| lat.laws.len())
                .sum(),
            lattice_terms: tree
                .leaves
                .iter()
                .filter_map(|l| l.lattice.as_ref())
                .map(|lat| lat.term_count())
                .sum(),
            single_leaf: matches!(tree.root, Child::Leaf(_)),
            needs_slack: tree.leaves.iter().any(|l| l.regions.len() > 1),
        }
    }
}

/// The module's runs in order, each table with its entry type and length
/// (None for code).
pub(crate) fn runs(s: &Shape) -> Vec<(Run, Option<(Entry, usize)>)> {
    use Entry::{Cell, Index, Mask, Real};
    let table = |run, entry, len| (run, Some((entry, len)));
    let code = |run| (run, None);
    let mut r = vec![
        code(Run::Header),
        table(Run::NodeA, Real, s.nodes * s.n),
        table(Run::NodeB, Real, s.nodes),
        table(Run::PlaneA, Real, s.extra_planes * s.n),
        table(Run::PlaneB, Real, s.extra_planes),
        table(Run::Guards, Index, s.guards),
        table(Run::LawF, Real, s.law_rows * s.n),
        table(Run::LawG, Real, s.law_rows),
        code(Run::SharedFns),
    ];
    if s.scan {
        r.extend([
            code(Run::ScanConst),
            table(Run::RegionLaw, Index, s.regions),
        ]);
    }
    if s.lattices > 0 {
        r.extend([
            code(Run::LatticeFns),
            table(Run::Lattices, Index, s.lattices * (1 + s.inputs)),
            table(Run::LatticeLaws, Index, s.lattice_laws),
            table(Run::LatticeTerms, Mask, s.lattice_terms),
        ]);
    }
    if s.single_leaf {
        r.push(code(Run::SingleLeafFns));
    } else {
        r.extend([
            code(Run::LeavesConst),
            table(Run::NodeNext, Index, 2 * s.nodes),
            table(Run::Leaves, Index, 3 * s.leaves),
            code(Run::StepFns),
            code(Run::WalkFns),
        ]);
        match s.grid_cells {
            Some(cells) => r.extend([
                code(Run::GridConsts),
                table(Run::Grid, Cell, cells),
                code(Run::GridLocate),
            ]),
            None => r.push(code(Run::RootLocate)),
        }
    }
    if s.needs_slack {
        r.extend([
            code(Run::SlackConsts),
            table(Run::LeafRegions, Index, s.leaf_regions),
            table(Run::RegionFacets, Index, s.regions),
            table(Run::Facets, Index, s.facets),
            code(Run::SlackRegionFns),
        ]);
    } else if s.single_leaf {
        r.push(code(Run::SingleRegionFn));
    } else {
        r.extend([
            code(Run::LeafRegionsConst),
            table(Run::LeafRegions, Index, s.leaf_regions),
            code(Run::UniqueRegionFn),
        ]);
    }
    r
}

/// Bytes of every table of the module, given the bytes of each entry type.
pub(crate) fn table_bytes(s: &Shape, real: usize, index: usize, grid_entry: usize) -> usize {
    runs(s)
        .into_iter()
        .filter_map(|(_, t)| t)
        .map(|(entry, len)| {
            len * match entry {
                Entry::Real => real,
                Entry::Index => index,
                Entry::Cell => grid_entry,
                Entry::Mask => 1,
            }
        })
        .sum()
}
