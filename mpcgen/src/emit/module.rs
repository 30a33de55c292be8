//! The tokens of one emitted module `NAME.rs`.
//!
//! Tables (all `static`, row-major, indices of type `Idx`):
//!
//! * `PLANES[k] = [b, a_0, …, a_{n-1}]`: unique hyperplanes `a·x <= b`.
//! * `NODES[i] = [plane, below, above]`: a child code `c < N_NODES` is a node,
//!   otherwise leaf `c - N_NODES`; `ROOT` is the root's code.
//! * `LEAVES[l] = [law, first, end, guard_first, guard_end]`: the leaf's law
//!   (`N_LAWS` means outside the feasible set), its slice of `LEAF_REGIONS`
//!   and its slice of `GUARDS` (facet codes of the feasible set that cut the
//!   leaf's cell: x is feasible iff no guard has negative slack).
//! * `REGION_FACETS[r] = [first, end]`: a slice of `FACETS`, whose entries are
//!   `plane << 1 | flip` (flip: the region is on `a·x >= b`).
//! * `LAWS[l][i] = [g_i, f_i0, …, f_i(n-1)]`: `u_i = g_i + f_i·x`.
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

    let mut planes = Vec::with_capacity(tree.plane_count());
    for k in 0..tree.plane_count() {
        let mut row = vec![float(tree.plane_b[k], kind, "hyperplane offset")?];
        for v in &tree.plane_a[k * n..(k + 1) * n] {
            row.push(float(*v, kind, "hyperplane normal")?);
        }
        planes.push(quote! { [#(#row),*] });
    }
    let nodes: Vec<TokenStream> = tree
        .nodes
        .iter()
        .map(|node| {
            let (p, b, a) = (index(node.plane), code(node.below), code(node.above));
            quote! { [#p, #b, #a] }
        })
        .collect();
    let root = code(tree.root);
    let facet_code = |f: &crate::tree::FacetRef| index(f.plane << 1 | usize::from(f.flip));
    let mut leaves = Vec::new();
    let mut leaf_regions = Vec::new();
    let mut guards = Vec::new();
    for leaf in &tree.leaves {
        let l = index(leaf.law.unwrap_or(law.laws.len()));
        let first = index(leaf_regions.len());
        leaf_regions.extend(leaf.regions.iter().map(|r| index(*r)));
        let end = index(leaf_regions.len());
        let guard_first = index(guards.len());
        guards.extend(leaf.guards.iter().map(facet_code));
        let guard_end = index(guards.len());
        leaves.push(quote! { [#l, #first, #end, #guard_first, #guard_end] });
    }
    let mut region_facets = Vec::new();
    let mut facets = Vec::new();
    for rf in &tree.region_facets {
        let first = index(facets.len());
        facets.extend(rf.iter().map(facet_code));
        let end = index(facets.len());
        region_facets.push(quote! { [#first, #end] });
    }
    let mut laws = Vec::new();
    for affine in &law.laws {
        let mut rows = Vec::new();
        for (i, g) in affine.g.iter().enumerate() {
            let mut row = vec![float(*g, kind, "law offset")?];
            for v in &affine.f[i * n..(i + 1) * n] {
                row.push(float(*v, kind, "law gain")?);
            }
            rows.push(quote! { [#(#row),*] });
        }
        laws.push(quote! { [#(#rows),*] });
    }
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
    let n_planes = index(stats.planes);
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

        static PLANES: [[Real; N_X + 1]; N_PLANES] = [#(#planes),*];
        static NODES: [[Idx; 3]; N_NODES] = [#(#nodes),*];
        static LEAVES: [[Idx; 5]; N_LEAVES] = [#(#leaves),*];
        static GUARDS: [Idx; N_GUARDS] = [#(#guards),*];
        static LEAF_REGIONS: [Idx; N_LEAF_REGIONS] = [#(#leaf_regions),*];
        static REGION_FACETS: [[Idx; 2]; N_REGIONS] = [#(#region_facets),*];
        static FACETS: [Idx; N_FACETS] = [#(#facets),*];
        static LAWS: [[[Real; N_X + 1]; N_U]; N_LAWS] = [#(#laws),*];

        /// First optimal input u_0*(x); None outside the feasible set,
        /// outside the region box, or when x has a non-finite entry.
        pub fn control(x: &[Real; N_X]) -> Option<[Real; N_U]> {
            let [law, _, _, _, _] = leaf(x)?;
            let law = LAWS.get(law as usize)?;
            let mut u: [Real; N_U] = [0.0; N_U];
            for (ui, row) in u.iter_mut().zip(law.iter()) {
                let (g, f) = row.split_first()?;
                *ui = *g + dot(f, x);
            }
            Some(u)
        }

        /// Index of the critical region that contains x, under the same
        /// rules: of the regions that meet x's leaf, the one whose smallest
        /// slack at x is largest.
        pub fn region(x: &[Real; N_X]) -> Option<usize> {
            let [_, first, end, _, _] = leaf(x)?;
            let candidates = LEAF_REGIONS.get(first as usize..end as usize)?;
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

        /// `a·x`, summed in index order.
        fn dot(a: &[Real], x: &[Real; N_X]) -> Real {
            let mut acc: Real = 0.0;
            for (ai, xi) in a.iter().zip(x.iter()) {
                acc += *ai * *xi;
            }
            acc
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
            let mut child = ROOT;
            for _ in 0..DEPTH {
                let Some([plane, below, above]) = NODES.get(child as usize).copied() else {
                    break;
                };
                let (b, a) = PLANES.get(plane as usize)?.split_first()?;
                child = if dot(a, x) <= *b { below } else { above };
            }
            (child as usize).checked_sub(N_NODES)
        }

        /// The leaf of a feasible x: its cell's guards all hold.
        fn leaf(x: &[Real; N_X]) -> Option<[Idx; 5]> {
            let leaf = *LEAVES.get(locate(x)?)?;
            let [_, _, _, first, end] = leaf;
            for g in GUARDS.get(first as usize..end as usize)?.iter() {
                if facet_slack(*g, x)? < 0.0 {
                    return None;
                }
            }
            Some(leaf)
        }

        /// Slack of x in the facet with code f: `b - a·x`, or `a·x - b`
        /// when the facet is flipped (low bit set).
        fn facet_slack(f: Idx, x: &[Real; N_X]) -> Option<Real> {
            let (b, a) = PLANES.get((f >> 1) as usize)?.split_first()?;
            let d = dot(a, x);
            Some(if f & 1 == 0 { *b - d } else { d - *b })
        }

        /// The smallest slack of x over region r's facets.
        fn region_slack(r: usize, x: &[Real; N_X]) -> Option<Real> {
            let [first, end] = *REGION_FACETS.get(r)?;
            let mut worst = Real::MAX;
            for f in FACETS.get(first as usize..end as usize)?.iter() {
                let s = facet_slack(*f, x)?;
                if s < worst {
                    worst = s;
                }
            }
            Some(worst)
        }
    })
}
