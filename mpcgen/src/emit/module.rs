//! The tokens of one emitted module `NAME.rs`.
//!
//! Tables (all `static`, row-major, indices of type `Idx`):
//!
//! * `NODE_A[i]`, `NODE_B[i]`, `NODE_NEXT[i] = [below, above]`: node `i`
//!   tests `a·x <= b` (its hyperplane is stored inline: the walk's only
//!   dependent load per level); a child code `c < N_NODES` is a node,
//!   otherwise leaf `c - N_NODES`; `ROOT` is the root's code.
//! * `PLANE_A[k]`, `PLANE_B[k]`: region facets that no node tests. A facet
//!   code is `slot << 1 | flip` (flip: the region is on `a·x >= b`), with
//!   `slot < N_NODES` a node's hyperplane and `N_NODES + k` row `k` here.
//! * `LEAVES[l] = [law, region_end, guard_end]`: the leaf's law (`N_LAWS`
//!   means outside the feasible set), and the ends of its slices of
//!   `LEAF_REGIONS` and `GUARDS` (each slice starts where leaf `l - 1`'s
//!   ends). Guards are the feasible set's facets that cut the leaf's cell:
//!   x is feasible iff none has negative slack.
//! * `REGION_FACETS[r]`: the end of region `r`'s slice of `FACETS`.
//! * `LAW_F[l][i]`, `LAW_G[l][i]`: `u_i = g_i + f_i·x`.
//! * `GRID[c]` (when a grid pays, see `ir::grid`): the code where the walk
//!   of a state in cell `c` starts (the deepest node that every state of
//!   the cell reaches), shifted left by one when the law has guards, the
//!   low bit then saying whether the leaf's guards must be tested (clear:
//!   they hold on the whole cell). Cell `c = Σ_j k_j · stride_j`, with
//!   `k_j` the nearest integer to `(x_j - X_MIN_j) * GRID_SCALE_j` (read
//!   off the bits of that plus `GRID_ROUND`).
//!
//! Tables that a module does not need are left out: a tree that is a single
//! leaf has no node or leaf table (its law and region are constants), and
//! when no leaf meets more than one region `region()` needs no facets.
//!
//! Every dot product is the pairwise sum [`pairwise_dot`] of its products
//! (`(a0 x0 + a1 x1) + (a2 x2 + a3 x3)` for n = 4), with constant indices.
//!
//! The routine reads tables only with `.get()` (a miss returns `None`), the
//! walk loop runs at most `DEPTH` times, and floats see only `+ - *`,
//! comparisons and `to_bits` (the cell index, after the box test, so never
//! of a NaN), so the module has no panic path and needs nothing of `std`.

use proc_macro2::{Span, TokenStream};
use quote::{format_ident, quote};
use syn::{Expr, Item};

use super::literal::{array, float, index, index_expr};
use crate::error::Error;
use crate::ir::{EmitPlan, ExplicitLaw, FloatKind};
use crate::tree::Child;

/// The module's syntax tree (without the header comment), laid out by
/// `plan` (the law's [`ExplicitLaw::emit_plan`]). The code is written as
/// tokens and parsed; the tables, the bulk of the module, are built as
/// syntax directly (see [`super::literal`]).
pub fn module_file(law: &ExplicitLaw, plan: &EmitPlan) -> Result<syn::File, Error> {
    let kind = law.float;
    let stats = plan.stats;
    let n = law.n_x;
    let real = match kind {
        FloatKind::F32 => format_ident!("f32"),
        FloatKind::F64 => format_ident!("f64"),
    };
    let unsigned = |bytes: usize| match bytes {
        1 => format_ident!("u8"),
        2 => format_ident!("u16"),
        _ => format_ident!("u32"),
    };
    let idx = unsigned(plan.index_bytes);
    let tree = &law.tree;
    let nodes = &plan.nodes;
    let n_nodes = nodes.len();
    let code = |c: Child| match c {
        Child::Node(i) => i,
        Child::Leaf(l) => n_nodes + l,
    };

    // Hyperplane storage: each node holds its hyperplane inline (one load
    // less per level); a facet refers to a plane by slot: the first node
    // that tests it, else a row of PLANE_A/PLANE_B after the nodes.
    let layout = &plan.layout;
    let row_of = |k: usize| -> Result<(Expr, Expr), Error> {
        let b = float(tree.plane_b[k], kind, "hyperplane offset")?;
        let a = tree.plane_a[k * n..(k + 1) * n]
            .iter()
            .map(|v| float(*v, kind, "hyperplane normal"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((array(a), b))
    };
    let (mut node_a, mut node_b, mut node_next) = (Vec::new(), Vec::new(), Vec::new());
    for node in nodes {
        let (a, b) = row_of(node.plane)?;
        node_a.push(a);
        node_b.push(b);
        let (below, above) = (code(node.below), code(node.above));
        node_next.push(array([index_expr(below), index_expr(above)]));
    }
    let (mut plane_a, mut plane_b) = (Vec::new(), Vec::new());
    for &k in &layout.extra {
        let (a, b) = row_of(k)?;
        plane_a.push(a);
        plane_b.push(b);
    }
    let facet_code =
        |f: &crate::tree::FacetRef| index_expr(layout.slot[f.plane] << 1 | usize::from(f.flip));
    let mut leaves = Vec::new();
    let mut leaf_regions = Vec::new();
    let mut guards = Vec::new();
    for leaf in &tree.leaves {
        let l = index_expr(leaf.law.unwrap_or(law.laws.len()));
        leaf_regions.extend(leaf.regions.iter().map(|r| index_expr(*r)));
        let end = index_expr(leaf_regions.len());
        guards.extend(leaf.guards.iter().map(facet_code));
        let guard_end = index_expr(guards.len());
        leaves.push(array([l, end, guard_end]));
    }
    let mut region_facets = Vec::new();
    let mut facets = Vec::new();
    for rf in &tree.region_facets {
        facets.extend(rf.iter().map(facet_code));
        region_facets.push(index_expr(facets.len()));
    }
    let mut law_f = Vec::new();
    let mut law_g = Vec::new();
    for affine in &law.laws {
        let mut rows = Vec::new();
        for i in 0..law.n_u {
            let row = affine.f[i * n..(i + 1) * n]
                .iter()
                .map(|v| float(*v, kind, "law gain"))
                .collect::<Result<Vec<_>, _>>()?;
            rows.push(array(row));
        }
        law_f.push(array(rows));
        let g = affine
            .g
            .iter()
            .map(|v| float(*v, kind, "law offset"))
            .collect::<Result<Vec<_>, _>>()?;
        law_g.push(array(g));
    }
    let dot_expr = pairwise_dot(0, n);
    let x_min = law
        .x_min
        .iter()
        .map(|v| float(*v, kind, "region.x_min"))
        .collect::<Result<Vec<_>, _>>()?;
    let x_max = law
        .x_max
        .iter()
        .map(|v| float(*v, kind, "region.x_max"))
        .collect::<Result<Vec<_>, _>>()?;

    let n_x = index(n);
    let n_u = index(law.n_u);
    let n_regions = index(law.regions.len());
    let depth = index(tree.depth);
    let n_planes = index(layout.extra.len());
    let n_nodes_lit = index(n_nodes);
    let n_leaves = index(stats.leaves);
    let n_leaf_regions = index(stats.leaf_regions);
    let n_facets = index(stats.facets);
    let n_guards = index(stats.guards);
    let n_laws = index(stats.laws);
    let module_doc = format!(
        " Explicit controller `{}`: {} regions, {} unique laws, tree depth {}, {} table bytes.",
        law.provenance.name,
        law.regions.len(),
        law.laws.len(),
        tree.depth,
        stats.table_bytes
    );

    let box_test = quote! {
        // Every coordinate inside its bounds (false for NaN), one branch.
        let mut inside = true;
        for ((v, lo), hi) in x.iter().zip(X_MIN.iter()).zip(X_MAX.iter()) {
            inside &= (*lo <= *v) & (*v <= *hi);
        }
        if !inside {
            return None;
        }
    };
    let guard_test = |list: TokenStream| {
        quote! {
            for g in #list.iter() {
                if facet_slack(*g, x)? < 0.0 {
                    return None;
                }
            }
        }
    };

    // The shared items: constants, planes, guards, laws and `control()`.
    let mut items = Items::new(&law.provenance.name);
    items.code(quote! {
        #![doc = #module_doc]
        #![allow(clippy::approx_constant, clippy::excessive_precision, clippy::unreadable_literal)]

        /// Scalar type of the tables, states and inputs.
        pub type Real = #real;
        /// State (parameter) dimension.
        pub const N_X: usize = #n_x;
        /// Input (output) dimension.
        pub const N_U: usize = #n_u;
        /// Critical regions in the partition.
        pub const N_REGIONS: usize = #n_regions;
        /// Longest root-to-leaf path of the tree (hyperplane tests).
        pub const DEPTH: usize = #depth;
        /// Lower corner of the region box.
        pub const X_MIN: [Real; N_X] = [#(#x_min),*];
        /// Upper corner of the region box.
        pub const X_MAX: [Real; N_X] = [#(#x_max),*];

        /// This module as a value, for trait implementations (`runtime`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub struct Law;

        type Idx = #idx;
        const N_PLANES: usize = #n_planes;
        const N_NODES: usize = #n_nodes_lit;
        const N_GUARDS: usize = #n_guards;
        const N_LAWS: usize = #n_laws;
    })?;
    items.table("NODE_A", quote! { [[Real; N_X]; N_NODES] }, node_a)?;
    items.table("NODE_B", quote! { [Real; N_NODES] }, node_b)?;
    items.table("PLANE_A", quote! { [[Real; N_X]; N_PLANES] }, plane_a)?;
    items.table("PLANE_B", quote! { [Real; N_PLANES] }, plane_b)?;
    items.table("GUARDS", quote! { [Idx; N_GUARDS] }, guards)?;
    items.table("LAW_F", quote! { [[[Real; N_X]; N_U]; N_LAWS] }, law_f)?;
    items.table("LAW_G", quote! { [[Real; N_U]; N_LAWS] }, law_g)?;
    items.code(quote! {
        /// First optimal input u_0*(x); None outside the feasible set,
        /// outside the region box, or when x has a non-finite entry.
        pub fn control(x: &[Real; N_X]) -> Option<[Real; N_U]> {
            let (law, _) = leaf(x)?;
            let f = LAW_F.get(law)?;
            let mut u = *LAW_G.get(law)?;
            for (ui, fi) in u.iter_mut().zip(f.iter()) {
                *ui += dot(fi, x);
            }
            Some(u)
        }

        /// `a·x`, summed pairwise (halves first: a shorter dependency chain).
        #[inline(always)]
        fn dot(a: &[Real; N_X], x: &[Real; N_X]) -> Real {
            #dot_expr
        }

        /// Slack of x in the facet with code f: `b - a·x`, or `a·x - b`
        /// when the facet is flipped (low bit set).
        fn facet_slack(f: Idx, x: &[Real; N_X]) -> Option<Real> {
            let slot = (f >> 1) as usize;
            let (a, b) = match slot.checked_sub(N_NODES) {
                None => (NODE_A.get(slot)?, NODE_B.get(slot)?),
                Some(k) => (PLANE_A.get(k)?, PLANE_B.get(k)?),
            };
            let d = dot(a, x);
            Some(if f & 1 == 0 { *b - d } else { d - *b })
        }
    })?;

    if plan.single_leaf {
        // One leaf: the box test, its guards, its law.
        let leaf0 = tree.leaves.first();
        let leaf_law = index(leaf0.and_then(|l| l.law).unwrap_or(law.laws.len()));
        let single_guards = guard_test(quote! { GUARDS });
        items.code(quote! {
            /// The law of the tree's only leaf (`N_LAWS`: none).
            const LEAF_LAW: usize = #leaf_law;

            /// The law and leaf of a feasible x: the box test, then the
            /// single leaf's guards.
            fn leaf(x: &[Real; N_X]) -> Option<(usize, usize)> {
                #box_test
                #single_guards
                Some((LEAF_LAW, 0))
            }
        })?;
    } else {
        let root = index(code(tree.root));
        let leaf_guards = guard_test(quote! { GUARDS.get(first..end as usize)? });
        items.code(quote! {
            const N_LEAVES: usize = #n_leaves;
        })?;
        items.table("NODE_NEXT", quote! { [[Idx; 2]; N_NODES] }, node_next)?;
        items.table("LEAVES", quote! { [[Idx; 3]; N_LEAVES] }, leaves)?;
        items.code(quote! {

            /// Whether x is on the `below` side of node c's hyperplane.
            #[inline(always)]
            fn test(c: usize, x: &[Real; N_X]) -> Option<bool> {
                Some(dot(NODE_A.get(c)?, x) <= *NODE_B.get(c)?)
            }

            /// The child that code c sends x to: its own child when c is a
            /// node, c itself when c is a leaf. Branch-free: the loads use
            /// a clamped index and the answer is selected.
            #[inline(always)]
            fn step(c: usize, x: &[Real; N_X]) -> usize {
                let k = if c < N_NODES { c } else { N_NODES - 1 };
                let (Some(next), Some(a), Some(b)) = (NODE_NEXT.get(k), NODE_A.get(k), NODE_B.get(k))
                else {
                    return c;
                };
                let below = dot(a, x) <= *b;
                let n = next[usize::from(!below)] as usize;
                if c < N_NODES { n } else { c }
            }

            /// From code `child`, at most `2 * steps` tests down to a leaf.
            /// Two levels per step: both children's tests run while the
            /// node's own is computed, halving the dependent chain.
            #[inline(always)]
            fn descend(mut child: usize, steps: usize, x: &[Real; N_X]) -> Option<usize> {
                for _ in 0..steps {
                    let Some(next) = NODE_NEXT.get(child) else {
                        break;
                    };
                    let [below, above] = [next[0] as usize, next[1] as usize];
                    let via_below = step(below, x);
                    let via_above = step(above, x);
                    child = if test(child, x)? { via_below } else { via_above };
                }
                child.checked_sub(N_NODES)
            }

            /// The law and leaf of a feasible x: its cell's guards all hold.
            #[inline(always)]
            fn leaf(x: &[Real; N_X]) -> Option<(usize, usize)> {
                let (l, guarded) = locate(x)?;
                let [law, _, end] = *LEAVES.get(l)?;
                if guarded {
                    let first = match l.checked_sub(1) {
                        Some(p) => LEAVES.get(p)?[2] as usize,
                        None => 0,
                    };
                    #leaf_guards
                }
                Some((law as usize, l))
            }
        })?;
        match &plan.grid {
            None => items.code(quote! {
                const ROOT: usize = #root;

                /// The leaf of x: the box test, then at most DEPTH
                /// hyperplane tests from the root; the guards are tested.
                #[inline(always)]
                fn locate(x: &[Real; N_X]) -> Option<(usize, bool)> {
                    #box_test
                    // Each step descends two levels (or stops at a leaf),
                    // so (DEPTH + 1) / 2 steps reach every leaf.
                    Some((descend(ROOT, DEPTH.div_ceil(2), x)?, true))
                }
            })?,
            Some(grid) => {
                let cell_ty = unsigned(plan.grid_entry_bytes);
                let flag = usize::from(plan.guard_flag);
                let cells = grid
                    .start
                    .iter()
                    .zip(&grid.guarded)
                    .map(|(c, g)| index_expr(code(*c) << flag | usize::from(*g && plan.guard_flag)))
                    .collect();
                let n_cells = index(grid.len());
                let height = index(grid.height);
                let axis_cells = grid.cells.iter().map(|c| index(*c));
                let scale = grid
                    .scale
                    .iter()
                    .map(|v| float(*v, kind, "grid scale"))
                    .collect::<Result<Vec<_>, _>>()?;
                let round = match kind {
                    FloatKind::F32 => float(12582912.0, kind, "grid rounding")?,
                    FloatKind::F64 => float(6755399441055744.0, kind, "grid rounding")?,
                };
                let (start, guarded) = if plan.guard_flag {
                    (quote! { entry >> 1 }, quote! { entry & 1 != 0 })
                } else {
                    (quote! { entry }, quote! { false })
                };
                items.code(quote! {
                    /// Grid cells per axis.
                    const GRID_CELLS: [usize; N_X] = [#(#axis_cells),*];
                    /// Per axis, `(cells - 1) / (X_MAX - X_MIN)`.
                    const GRID_SCALE: [Real; N_X] = [#(#scale),*];
                    /// 1.5 · 2^(mantissa bits): `t + GRID_ROUND` holds t
                    /// rounded to an integer in its low bits.
                    const GRID_ROUND: Real = #round;
                    const N_CELLS: usize = #n_cells;
                    /// Longest walk from a cell's start (hyperplane tests).
                    const GRID_HEIGHT: usize = #height;
                })?;
                items.table("GRID", quote! { [#cell_ty; N_CELLS] }, cells)?;
                items.code(quote! {

                    /// The leaf of x and whether its guards must be tested:
                    /// the box test, the grid cell of x, then at most
                    /// GRID_HEIGHT tests from the cell's start.
                    #[inline(always)]
                    fn locate(x: &[Real; N_X]) -> Option<(usize, bool)> {
                        #box_test
                        // Per axis t = (x - lo) * s lies in [0, cells - 1]
                        // (x is in the box); adding GRID_ROUND rounds it to
                        // an integer in the low bits of the sum.
                        let mut cell = 0;
                        let mut stride = 1;
                        for (((v, lo), s), c) in x
                            .iter()
                            .zip(X_MIN.iter())
                            .zip(GRID_SCALE.iter())
                            .zip(GRID_CELLS.iter())
                        {
                            let t = (*v - *lo) * *s + GRID_ROUND;
                            let k = t.to_bits().wrapping_sub(GRID_ROUND.to_bits()) as usize;
                            cell += k * stride;
                            stride *= *c;
                        }
                        let entry = *GRID.get(cell)? as usize;
                        let leaf = descend(#start, GRID_HEIGHT.div_ceil(2), x)?;
                        Some((leaf, #guarded))
                    }
                })?;
            }
        }
    }

    // `region()`: the leaf's regions, the one with the largest smallest
    // slack when a leaf meets several.
    if plan.needs_slack {
        let leaf_range = if plan.single_leaf {
            quote! {
                leaf(x)?;
                let (first, end) = (0, N_LEAF_REGIONS);
            }
        } else {
            quote! {
                let (_, l) = leaf(x)?;
                let first = match l.checked_sub(1) {
                    Some(p) => LEAVES.get(p)?[1] as usize,
                    None => 0,
                };
                let end = LEAVES.get(l)?[1] as usize;
            }
        };
        items.code(quote! {
            const N_LEAF_REGIONS: usize = #n_leaf_regions;
            const N_FACETS: usize = #n_facets;
        })?;
        items.table(
            "LEAF_REGIONS",
            quote! { [Idx; N_LEAF_REGIONS] },
            leaf_regions,
        )?;
        items.table("REGION_FACETS", quote! { [Idx; N_REGIONS] }, region_facets)?;
        items.table("FACETS", quote! { [Idx; N_FACETS] }, facets)?;
        items.code(quote! {

            /// Index of the critical region that contains x, under the same
            /// rules: of the regions that meet x's leaf, the one whose
            /// smallest slack at x is largest.
            pub fn region(x: &[Real; N_X]) -> Option<usize> {
                #leaf_range
                let candidates = LEAF_REGIONS.get(first..end)?;
                let mut best: Option<(usize, Real)> = None;
                for r in candidates.iter() {
                    let r = *r as usize;
                    let slack = region_slack(r, x)?;
                    let better = match best {
                        Some((_, s)) => s < slack,
                        None => true,
                    };
                    if better {
                        best = Some((r, slack));
                    }
                }
                best.map(|(r, _)| r)
            }

            /// The smallest slack of x over region r's facets.
            fn region_slack(r: usize, x: &[Real; N_X]) -> Option<Real> {
                let first = match r.checked_sub(1) {
                    Some(p) => *REGION_FACETS.get(p)? as usize,
                    None => 0,
                };
                let end = *REGION_FACETS.get(r)? as usize;
                let mut worst = Real::MAX;
                for f in FACETS.get(first..end)?.iter() {
                    let s = facet_slack(*f, x)?;
                    if s < worst {
                        worst = s;
                    }
                }
                Some(worst)
            }
        })?;
    } else if plan.single_leaf {
        let region = match tree.leaves.first().and_then(|l| l.regions.first()) {
            Some(r) => {
                let r = index(*r);
                quote! { Some(#r) }
            }
            None => quote! { None },
        };
        items.code(quote! {
            /// Index of the critical region that contains x: the tree's
            /// only leaf meets at most one region.
            pub fn region(x: &[Real; N_X]) -> Option<usize> {
                leaf(x)?;
                #region
            }
        })?;
    } else {
        items.code(quote! {
            const N_LEAF_REGIONS: usize = #n_leaf_regions;
        })?;
        items.table(
            "LEAF_REGIONS",
            quote! { [Idx; N_LEAF_REGIONS] },
            leaf_regions,
        )?;
        items.code(quote! {

            /// Index of the critical region that contains x: every leaf
            /// meets at most one region.
            pub fn region(x: &[Real; N_X]) -> Option<usize> {
                let (_, l) = leaf(x)?;
                let first = match l.checked_sub(1) {
                    Some(p) => LEAVES.get(p)?[1] as usize,
                    None => 0,
                };
                let end = LEAVES.get(l)?[1] as usize;
                LEAF_REGIONS.get(first..end)?.first().map(|r| *r as usize)
            }
        })?;
    }
    Ok(items.file)
}

/// The module's items in order: code parsed from tokens, tables built as
/// syntax.
struct Items<'a> {
    /// The law's name, for errors.
    name: &'a str,
    /// The items so far.
    file: syn::File,
}

impl<'a> Items<'a> {
    /// No items yet.
    fn new(name: &'a str) -> Self {
        let file = syn::File {
            shebang: None,
            attrs: Vec::new(),
            items: Vec::new(),
        };
        Items { name, file }
    }

    /// Appends the items (and inner attributes) that `tokens` spell.
    fn code(&mut self, tokens: TokenStream) -> Result<(), Error> {
        let file: syn::File = syn::parse2(tokens).map_err(|e| self.unparsable(e))?;
        self.file.attrs.extend(file.attrs);
        self.file.items.extend(file.items);
        Ok(())
    }

    /// Appends `static NAME: TY = [elems];`.
    fn table(&mut self, name: &str, ty: TokenStream, elems: Vec<Expr>) -> Result<(), Error> {
        let ty: syn::Type = syn::parse2(ty).map_err(|e| self.unparsable(e))?;
        self.file.items.push(Item::Static(syn::ItemStatic {
            attrs: Vec::new(),
            vis: syn::Visibility::Inherited,
            static_token: Default::default(),
            mutability: syn::StaticMutability::None,
            ident: syn::Ident::new(name, Span::call_site()),
            colon_token: Default::default(),
            ty: Box::new(ty),
            eq_token: Default::default(),
            expr: Box::new(array(elems)),
            semi_token: Default::default(),
        }));
        Ok(())
    }

    /// The error for tokens that do not parse (a bug of this module).
    fn unparsable(&self, e: syn::Error) -> Error {
        Error::Emit(format!("{}: emitted tokens do not parse: {e}", self.name))
    }
}

/// The pairwise sum of `a[j] * x[j]` for `j` in `lo..hi` (`hi > lo`): the
/// first half (rounded down) plus the second, as
/// [`crate::ir::ExplicitLaw::evaluate_emitted`] sums it.
fn pairwise_dot(lo: usize, hi: usize) -> TokenStream {
    if hi - lo <= 1 {
        let j = index(lo);
        return quote! { a[#j] * x[#j] };
    }
    let mid = lo + (hi - lo) / 2;
    let (p, q) = (pairwise_dot(lo, mid), pairwise_dot(mid, hi));
    quote! { (#p) + (#q) }
}
