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
//!
//! Every dot product is the pairwise sum [`pairwise_dot`] of its products
//! (`(a0 x0 + a1 x1) + (a2 x2 + a3 x3)` for n = 4), with constant indices.
//!
//! The routine reads tables only with `.get()` (a miss returns `None`), the
//! walk loop runs at most `DEPTH` times, and floats see only `+ - *` and
//! comparisons, so the module has no panic path and needs nothing of `std`.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::literal::{float, index};
use crate::error::Error;
use crate::ir::{ExplicitLaw, FloatKind};
use crate::tree::Child;

/// The module's items (without the header comment).
pub fn module_tokens(law: &ExplicitLaw) -> Result<TokenStream, Error> {
    let kind = law.float;
    let stats = law.table_stats();
    let n = law.n_x;
    let real = match kind {
        FloatKind::F32 => format_ident!("f32"),
        FloatKind::F64 => format_ident!("f64"),
    };
    let idx = match stats.index_bytes {
        2 => format_ident!("u16"),
        _ => format_ident!("u32"),
    };
    let tree = &law.tree;
    let n_nodes = tree.nodes.len();
    let code = |c: Child| match c {
        Child::Node(i) => index(i),
        Child::Leaf(l) => index(n_nodes + l),
    };

    // Hyperplane storage: each node holds its hyperplane inline (one load
    // less per level); a facet refers to a plane by slot: the first node
    // that tests it, else a row of PLANE_A/PLANE_B after the nodes.
    let layout = law.plane_layout();
    let row_of = |k: usize| -> Result<(TokenStream, TokenStream), Error> {
        let b = float(tree.plane_b[k], kind, "hyperplane offset")?;
        let a = tree.plane_a[k * n..(k + 1) * n]
            .iter()
            .map(|v| float(*v, kind, "hyperplane normal"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((quote! { [#(#a),*] }, b))
    };
    let (mut node_a, mut node_b, mut node_next) = (Vec::new(), Vec::new(), Vec::new());
    for node in &tree.nodes {
        let (a, b) = row_of(node.plane)?;
        node_a.push(a);
        node_b.push(b);
        let (below, above) = (code(node.below), code(node.above));
        node_next.push(quote! { [#below, #above] });
    }
    let (mut plane_a, mut plane_b) = (Vec::new(), Vec::new());
    for &k in &layout.extra {
        let (a, b) = row_of(k)?;
        plane_a.push(a);
        plane_b.push(b);
    }
    let root = code(tree.root);
    let facet_code =
        |f: &crate::tree::FacetRef| index(layout.slot[f.plane] << 1 | usize::from(f.flip));
    let mut leaves = Vec::new();
    let mut leaf_regions = Vec::new();
    let mut guards = Vec::new();
    for leaf in &tree.leaves {
        let l = index(leaf.law.unwrap_or(law.laws.len()));
        leaf_regions.extend(leaf.regions.iter().map(|r| index(*r)));
        let end = index(leaf_regions.len());
        guards.extend(leaf.guards.iter().map(facet_code));
        let guard_end = index(guards.len());
        leaves.push(quote! { [#l, #end, #guard_end] });
    }
    let mut region_facets = Vec::new();
    let mut facets = Vec::new();
    for rf in &tree.region_facets {
        facets.extend(rf.iter().map(facet_code));
        region_facets.push(index(facets.len()));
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
            rows.push(quote! { [#(#row),*] });
        }
        law_f.push(quote! { [#(#rows),*] });
        let g = affine
            .g
            .iter()
            .map(|v| float(*v, kind, "law offset"))
            .collect::<Result<Vec<_>, _>>()?;
        law_g.push(quote! { [#(#g),*] });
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

    // A one-leaf tree has DEPTH = 0: the walk loop is then empty, by design.
    let lint = if tree.depth == 0 {
        quote! { #[allow(clippy::reversed_empty_ranges)] }
    } else {
        quote! {}
    };

    Ok(quote! {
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
        const N_LEAVES: usize = #n_leaves;
        const N_LEAF_REGIONS: usize = #n_leaf_regions;
        const N_FACETS: usize = #n_facets;
        const N_GUARDS: usize = #n_guards;
        const N_LAWS: usize = #n_laws;
        const ROOT: Idx = #root;

        static NODE_A: [[Real; N_X]; N_NODES] = [#(#node_a),*];
        static NODE_B: [Real; N_NODES] = [#(#node_b),*];
        static NODE_NEXT: [[Idx; 2]; N_NODES] = [#(#node_next),*];
        static PLANE_A: [[Real; N_X]; N_PLANES] = [#(#plane_a),*];
        static PLANE_B: [Real; N_PLANES] = [#(#plane_b),*];
        static LEAVES: [[Idx; 3]; N_LEAVES] = [#(#leaves),*];
        static GUARDS: [Idx; N_GUARDS] = [#(#guards),*];
        static LEAF_REGIONS: [Idx; N_LEAF_REGIONS] = [#(#leaf_regions),*];
        static REGION_FACETS: [Idx; N_REGIONS] = [#(#region_facets),*];
        static FACETS: [Idx; N_FACETS] = [#(#facets),*];
        static LAW_F: [[[Real; N_X]; N_U]; N_LAWS] = [#(#law_f),*];
        static LAW_G: [[Real; N_U]; N_LAWS] = [#(#law_g),*];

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

        /// Index of the critical region that contains x, under the same
        /// rules: of the regions that meet x's leaf, the one whose smallest
        /// slack at x is largest.
        pub fn region(x: &[Real; N_X]) -> Option<usize> {
            let (_, l) = leaf(x)?;
            let first = match l.checked_sub(1) {
                Some(p) => LEAVES.get(p)?[1] as usize,
                None => 0,
            };
            let end = LEAVES.get(l)?[1] as usize;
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

        /// `a·x`, summed pairwise (halves first: a shorter dependency chain).
        #[inline(always)]
        fn dot(a: &[Real; N_X], x: &[Real; N_X]) -> Real {
            #dot_expr
        }

        /// The leaf of x: the box test (false for NaN), then at most DEPTH
        /// hyperplane tests from the root.
        #lint
        fn locate(x: &[Real; N_X]) -> Option<usize> {
            for ((v, lo), hi) in x.iter().zip(X_MIN.iter()).zip(X_MAX.iter()) {
                let inside = *lo <= *v && *v <= *hi;
                if !inside {
                    return None;
                }
            }
            // Two levels per step: both children's tests run while the
            // node's own is computed, halving the dependent chain. Each step
            // descends two levels (or stops at a leaf), so (DEPTH + 1) / 2
            // steps reach every leaf.
            let mut child = ROOT as usize;
            for _ in 0..DEPTH.div_ceil(2) {
                let Some(next) = NODE_NEXT.get(child) else {
                    break;
                };
                let [below, above] = [next[0] as usize, next[1] as usize];
                let via_below = step(below, x).unwrap_or(below);
                let via_above = step(above, x).unwrap_or(above);
                child = if test(child, x)? { via_below } else { via_above };
            }
            child.checked_sub(N_NODES)
        }

        /// Whether x is on the `below` side of node c's hyperplane.
        #[inline(always)]
        fn test(c: usize, x: &[Real; N_X]) -> Option<bool> {
            Some(dot(NODE_A.get(c)?, x) <= *NODE_B.get(c)?)
        }

        /// The child that node c sends x to (None when c is a leaf).
        #[inline(always)]
        fn step(c: usize, x: &[Real; N_X]) -> Option<usize> {
            let next = NODE_NEXT.get(c)?;
            let [below, above] = [next[0] as usize, next[1] as usize];
            Some(if test(c, x)? { below } else { above })
        }

        /// The law and leaf of a feasible x: its cell's guards all hold.
        fn leaf(x: &[Real; N_X]) -> Option<(usize, usize)> {
            let l = locate(x)?;
            let [law, _, end] = *LEAVES.get(l)?;
            let first = match l.checked_sub(1) {
                Some(p) => LEAVES.get(p)?[2] as usize,
                None => 0,
            };
            for g in GUARDS.get(first..end as usize)?.iter() {
                if facet_slack(*g, x)? < 0.0 {
                    return None;
                }
            }
            Some((law as usize, l))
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
    })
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
