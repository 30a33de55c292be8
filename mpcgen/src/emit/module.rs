//! The text of one emitted module `NAME.rs`.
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
//! * `GRID[c]` (when a grid pays, see `emit::grid`): the code where the walk
//!   of a state in cell `c` starts (the tree pruned to the cell, or the
//!   deepest node that every state of the cell reaches; `region()` walks
//!   from `ROOT`), shifted left by one when the law has guards, the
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
//! walk loop ends because every child code is above its node's (the tree
//! and grid number children after their node; the module asserts it at
//! compile time), and floats see only `+ - *`,
//! comparisons, `to_bits` (the cell index, after the box test, so never
//! of a NaN; and the f32 filter's truncation) and `from_bits`, so the
//! module has no panic path and needs nothing of `std`.
//!
//! In an `f64` module the bare-metal walk tests each plane first in f32
//! ([`f32_filter`]), with the f64 test's decision wherever it decides.
//!
//! The module is a list of [`Piece`]s (runs of code, and tables), each
//! built and formatted on its own, in parallel; their texts are joined in
//! order (`prettyplease` formats each item on its own, so the join is the
//! text of the whole file).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};
use syn::{Expr, Item};

use super::layout::{self, Run, Shape};
use super::literal::{array, float, index, index_expr, Memo};
use super::EmitPlan;
use crate::error::Error;
use crate::ir::{ExplicitLaw, FloatKind};
use crate::tree::{Child, FacetRef, Leaf};

/// The formatted text of the module's items (without the header comment),
/// laid out by `plan` (the law's [`ExplicitLaw::emit_plan`]).
pub fn module_text(law: &ExplicitLaw, plan: &EmitPlan) -> Result<String, Error> {
    let ctx = Ctx::new(law, plan);
    let texts = run_all(&pieces(&ctx), |piece| {
        let file = piece(&ctx)?;
        Ok(prettyplease::unparse(&file))
    })?;
    Ok(texts.concat())
}

/// `job` of every piece, in order of the pieces. This thread and a helper
/// task per rayon worker take the heaviest piece not yet taken until none
/// is left: the work starts at once here, the first worker to wake joins
/// in (an idle core can take a millisecond to wake, most of a small
/// module's time; a worker that wakes late finds nothing left), and no
/// large piece is left for last.
fn run_all(
    pieces: &[(Piece, usize)],
    job: impl Fn(Piece) -> Result<String, Error> + Sync,
) -> Result<Vec<String>, Error> {
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(pieces[i].1));
    let next = AtomicUsize::new(0);
    let done: Mutex<Vec<Option<Result<String, Error>>>> =
        Mutex::new(pieces.iter().map(|_| None).collect());
    let work = || {
        while let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
            let text = job(pieces[i].0);
            // A poisoned lock only means another piece panicked; its slot
            // stays empty and is reported below.
            let mut slots = done.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some(slot) = slots.get_mut(i) {
                *slot = Some(text);
            }
        }
    };
    rayon::in_place_scope(|scope| {
        for _ in 0..rayon::current_num_threads() {
            scope.spawn(|_| work());
        }
        work();
    });
    let slots = done.into_inner().unwrap_or_else(PoisonError::into_inner);
    slots
        .into_iter()
        .map(|slot| slot.unwrap_or_else(|| Err(Error::Emit("a module piece was not built".into()))))
        .collect()
}

/// One run of the module's items: code written as tokens and parsed, or a
/// table built as syntax directly (see [`super::literal`]).
type Piece = fn(&Ctx) -> Result<syn::File, Error>;

/// The rough cost of a run of code, in table entries: parsing and
/// formatting a run of items costs several hundred times building one
/// table literal. The weight only orders the pieces for the workers, so a
/// rough ratio is enough.
const CODE_WEIGHT: usize = 600;

/// The module's pieces in order ([`layout::runs`]), each with its rough
/// cost (table entries).
fn pieces(c: &Ctx) -> Vec<(Piece, usize)> {
    let (law, plan) = (c.law, c.plan);
    let shape = Shape::of(
        law,
        plan.nodes.len(),
        plan.layout.extra.len(),
        plan.grid.as_ref().map(|g| g.len()),
    );
    let code = CODE_WEIGHT;
    layout::runs(&shape)
        .into_iter()
        .map(|(run, table)| {
            let entries = table.map_or(0, |(_, len)| len);
            let piece: (Piece, usize) = match run {
                Run::Header => (header, code),
                Run::NodeA => (node_a, entries),
                Run::NodeB => (node_b, entries),
                Run::PlaneA => (plane_a, entries),
                Run::PlaneB => (plane_b, entries),
                Run::Guards => (guards, entries),
                Run::LawF => (law_f, entries),
                Run::LawG => (law_g, entries),
                Run::SharedFns => (shared_fns, code),
                Run::ScanConst => (scan_const, 0),
                Run::RegionLaw => (region_law, entries),
                Run::LatticeFns => (lattice_fns, code),
                Run::Lattices => (lattices, entries),
                Run::LatticeLaws => (lattice_laws, entries),
                Run::LatticeTerms => (lattice_terms, entries),
                Run::SingleLeafFns => (single_leaf_fns, code),
                Run::LeavesConst => (leaves_const, 0),
                Run::NodeNext => (node_next, entries),
                Run::Leaves => (leaves, entries),
                Run::StepFns => (step_fns, code),
                Run::WalkFns => (walk_fns, code),
                Run::GridConsts => (grid_consts, code / 4),
                Run::Grid => (self::grid, entries),
                Run::GridLocate => (grid_locate, code),
                Run::RootLocate => (root_locate, code / 2),
                Run::SlackConsts => (slack_consts, 0),
                Run::LeafRegions => (leaf_regions, entries),
                Run::RegionFacets => (region_facets, entries),
                Run::Facets => (facets, entries),
                Run::SlackRegionFns => (slack_region_fns, code),
                Run::SingleRegionFn => (single_region_fn, code / 4),
                Run::LeafRegionsConst => (leaf_regions_const, 0),
                Run::UniqueRegionFn => (unique_region_fn, code / 2),
            };
            piece
        })
        .collect()
}

/// A leaf's law code in `LEAVES`: its law, `N_LAWS` outside the feasible
/// set, `N_LAWS + 1` (`SCAN_LEAF`) for a scan leaf.
fn law_code(leaf: &Leaf, law: &ExplicitLaw, lattice: usize) -> usize {
    match (&leaf.lattice, leaf.scan, leaf.law) {
        (Some(_), _, _) => law.laws.len() + 2 + lattice,
        (None, true, _) => law.laws.len() + 1,
        (None, false, Some(l)) => l,
        (None, false, None) => law.laws.len(),
    }
}

/// The lattice tables: per lattice leaf (in leaf order) the end of its
/// slice of `LATTICE_LAWS` and, per input, of `LATTICE_TERMS`; the laws;
/// the terms as bit masks over the leaf's laws.
#[derive(Default)]
struct LatticeTables {
    ends: Vec<Vec<usize>>,
    laws: Vec<usize>,
    terms: Vec<u8>,
}

impl LatticeTables {
    /// Appends `lat`; its index among the lattices.
    fn push(&mut self, lat: &crate::tree::Lattice) -> usize {
        self.laws.extend(&lat.laws);
        let mut ends = vec![self.laws.len()];
        for terms in &lat.terms {
            // Positions below LATTICE_MAX_LAWS (8, the law file's check).
            self.terms.extend(
                terms
                    .iter()
                    .map(|t| t.iter().fold(0u8, |m, &j| m | 1u8 << (j & 7))),
            );
            ends.push(self.terms.len());
        }
        self.ends.push(ends);
        self.ends.len() - 1
    }
}

/// What the pieces read: the law, its plan, and the index tables.
struct Ctx<'a> {
    /// The law.
    law: &'a ExplicitLaw,
    /// Its layout.
    plan: &'a EmitPlan,
    /// `LEAVES`: per leaf, its law and the ends of its slices of
    /// `LEAF_REGIONS` and `GUARDS`.
    leaves: Vec<[usize; 3]>,
    /// `LEAF_REGIONS`.
    leaf_regions: Vec<usize>,
    /// `GUARDS` (facet codes).
    guards: Vec<usize>,
    /// `REGION_FACETS`: per region, the end of its slice of `FACETS`.
    region_facets: Vec<usize>,
    /// `FACETS` (facet codes).
    facets: Vec<usize>,
    /// `LATTICES`, `LATTICE_LAWS` and `LATTICE_TERMS`.
    lattices: LatticeTables,
}

impl<'a> Ctx<'a> {
    /// The index tables of `law` laid out by `plan`.
    fn new(law: &'a ExplicitLaw, plan: &'a EmitPlan) -> Self {
        let tree = &law.tree;
        let facet_code = |f: &FacetRef| plan.layout.slot[f.plane] << 1 | usize::from(f.flip);
        let (mut leaves, mut leaf_regions, mut guards) = (Vec::new(), Vec::new(), Vec::new());
        let mut lattices = LatticeTables::default();
        for leaf in &tree.leaves {
            leaf_regions.extend(leaf.regions.iter().copied());
            guards.extend(leaf.guards.iter().map(facet_code));
            let lattice = leaf.lattice.as_ref().map_or(0, |lat| lattices.push(lat));
            leaves.push([
                law_code(leaf, law, lattice),
                leaf_regions.len(),
                guards.len(),
            ]);
        }
        let (mut region_facets, mut facets) = (Vec::new(), Vec::new());
        for rf in &tree.region_facets {
            facets.extend(rf.iter().map(facet_code));
            region_facets.push(facets.len());
        }
        Ctx {
            law,
            plan,
            leaves,
            leaf_regions,
            guards,
            region_facets,
            facets,
            lattices,
        }
    }

    /// The code of child `c`: a node's index, or `N_NODES` plus a leaf's.
    fn code(&self, c: Child) -> usize {
        match c {
            Child::Node(i) => i,
            Child::Leaf(l) => self.plan.nodes.len() + l,
        }
    }

    /// The literals of `values` in the emitted float type.
    fn floats(&self, values: &[f64], what: &str) -> Result<Vec<Expr>, Error> {
        values
            .iter()
            .map(|v| float(*v, self.law.float, what))
            .collect()
    }

    /// Hyperplane `k`'s normal, as an array literal.
    fn normal(&self, k: usize) -> Result<Expr, Error> {
        let n = self.law.n_x;
        let a = &self.law.tree.plane_a[k * n..(k + 1) * n];
        Ok(array(self.floats(a, "hyperplane normal")?))
    }

    /// Hyperplane `k`'s offset.
    fn offset(&self, k: usize) -> Result<Expr, Error> {
        float(
            self.law.tree.plane_b[k],
            self.law.float,
            "hyperplane offset",
        )
    }

    /// The items (and inner attributes) that `tokens` spell.
    fn code_file(&self, tokens: TokenStream) -> Result<syn::File, Error> {
        syn::parse2(tokens).map_err(|e| {
            Error::Emit(format!(
                "{}: emitted tokens do not parse: {e}",
                self.law.provenance.name
            ))
        })
    }

    /// `static NAME: TY = [elems];`.
    fn table(
        &self,
        name: &str,
        ty: TokenStream,
        elems: impl IntoIterator<Item = Expr>,
    ) -> Result<syn::File, Error> {
        let ty: syn::Type = syn::parse2(ty).map_err(|e| {
            Error::Emit(format!(
                "{}: emitted type of {name} does not parse: {e}",
                self.law.provenance.name
            ))
        })?;
        let item = Item::Static(syn::ItemStatic {
            attrs: Vec::new(),
            vis: syn::Visibility::Inherited,
            static_token: Default::default(),
            mutability: syn::StaticMutability::None,
            ident: Ident::new(name, Span::call_site()),
            colon_token: Default::default(),
            ty: Box::new(ty),
            eq_token: Default::default(),
            expr: Box::new(array(elems)),
            semi_token: Default::default(),
        });
        Ok(syn::File {
            shebang: None,
            attrs: Vec::new(),
            items: vec![item],
        })
    }

    /// The grid; an error when the plan has none (a bug of [`pieces`]).
    fn grid(&self) -> Result<&'a super::Grid, Error> {
        self.plan
            .grid
            .as_ref()
            .ok_or_else(|| Error::Emit(format!("{}: no grid", self.law.provenance.name)))
    }
}

/// The unsigned type of `bytes` bytes.
fn unsigned(bytes: usize) -> Ident {
    match bytes {
        1 => format_ident!("u8"),
        2 => format_ident!("u16"),
        _ => format_ident!("u32"),
    }
}

/// Every coordinate inside its bounds (false for NaN), one branch.
fn box_test() -> TokenStream {
    quote! {
        // Every coordinate inside its bounds (false for NaN), one branch.
        let mut inside = true;
        for ((v, lo), hi) in x.iter().zip(X_MIN.iter()).zip(X_MAX.iter()) {
            inside &= (*lo <= *v) & (*v <= *hi);
        }
        if !inside {
            return None;
        }
    }
}

/// `None` unless every facet in `list` has non-negative slack at x; with
/// `filtered` (an `f64` module's walk, [`f32_filter`]), on bare-metal
/// targets each facet goes through the f32 filter first.
fn guard_test(list: TokenStream, filtered: bool) -> TokenStream {
    if !filtered {
        return quote! {
            for g in #list.iter() {
                if facet_slack(*g, x)? < 0.0 {
                    return None;
                }
            }
        };
    }
    quote! {
        #[cfg(target_os = "none")]
        let x32 = state_f32(x);
        for g in #list.iter() {
            #[cfg(target_os = "none")]
            let fails = guard_fails(*g, x, &x32)?;
            #[cfg(not(target_os = "none"))]
            let fails = facet_slack(*g, x)? < 0.0;
            if fails {
                return None;
            }
        }
    }
}

/// The inner attributes and the constants, types and sizes.
fn header(c: &Ctx) -> Result<syn::File, Error> {
    let (law, plan) = (c.law, c.plan);
    let stats = plan.stats;
    let real = match law.float {
        FloatKind::F32 => format_ident!("f32"),
        FloatKind::F64 => format_ident!("f64"),
    };
    let idx = unsigned(plan.index_bytes);
    let x_min = c.floats(&law.x_min, "region.x_min")?;
    let x_max = c.floats(&law.x_max, "region.x_max")?;
    let n_x = index(law.n_x);
    let n_u = index(law.n_u);
    let n_regions = index(law.regions.len());
    let depth = index(law.tree.depth);
    let n_planes = index(plan.layout.extra.len());
    let n_nodes = index(plan.nodes.len());
    let n_guards = index(stats.guards);
    let n_laws = index(stats.laws);
    let ops_literal = |ops: usize| {
        u32::try_from(ops)
            .map(proc_macro2::Literal::u32_unsuffixed)
            .map_err(|_| {
                Error::Emit(format!(
                    "{}: worst-case operations overflow u32",
                    law.provenance.name
                ))
            })
    };
    let worst_case_ops = ops_literal(stats.worst_case_ops)?;
    let worst_case_ops_bare = ops_literal(stats.worst_case_ops_bare_metal)?;
    let bare_ops_doc: &[&str] = if law.f32_filter() {
        &[
            " [`WORST_CASE_OPS`] on bare-metal targets, whose walk tests one",
            " plane per level, each test and guard first in f32 (a sign",
            " filter, then the f64 test where the filter cannot decide).",
        ]
    } else {
        &[
            " [`WORST_CASE_OPS`] on bare-metal targets, whose walk tests one",
            " plane per level.",
        ]
    };
    let module_doc = format!(
        " Explicit controller `{}`: {} regions, {} unique laws, tree depth {}, {} table bytes.",
        law.provenance.name,
        law.regions.len(),
        law.laws.len(),
        law.tree.depth,
        stats.table_bytes
    );
    let facts = spec_facts(c)?;
    c.code_file(quote! {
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

        /// A static bound on the floating-point operations (multiplies,
        /// adds, subtracts, comparisons) of one `control()` call: box test,
        /// grid cell, and the dearest walk with its leaf's guards, law and
        /// clamp (`mpcgen inspect` shows the terms). On hosted targets the
        /// walk tests three planes per two levels.
        #[cfg(not(target_os = "none"))]
        pub const WORST_CASE_OPS: u32 = #worst_case_ops;
        #(#[doc = #bare_ops_doc])*
        #[cfg(target_os = "none")]
        pub const WORST_CASE_OPS: u32 = #worst_case_ops_bare;
        #facts

        /// This module as a value, for trait implementations (`runtime`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub struct Law;

        type Idx = #idx;
        const N_PLANES: usize = #n_planes;
        const N_NODES: usize = #n_nodes;
        const N_GUARDS: usize = #n_guards;
        const N_LAWS: usize = #n_laws;
    })
}

/// `U_MIN`, `U_MAX` (always: infinite where the spec bounds no input) and,
/// where the spec has them, `TS`, `A_D`, `B_D` and `GAIN`.
fn spec_facts(c: &Ctx) -> Result<TokenStream, Error> {
    let law = c.law;
    let (n, m) = (law.n_x, law.n_u);
    let bound = |v: f64, what: &str| -> Result<TokenStream, Error> {
        Ok(if v == f64::INFINITY {
            quote! { Real::INFINITY }
        } else if v == f64::NEG_INFINITY {
            quote! { Real::NEG_INFINITY }
        } else {
            let e = float(v, law.float, what)?;
            quote! { #e }
        })
    };
    let (mut lo, mut hi) = (Vec::with_capacity(m), Vec::with_capacity(m));
    for i in 0..m {
        let (l, h) = match &law.spec_facts {
            Some(f) => f.input_bounds(i),
            None => (f64::NEG_INFINITY, f64::INFINITY),
        };
        lo.push(bound(l, "constraints.u_min")?);
        hi.push(bound(h, "constraints.u_max")?);
    }
    let mut out = quote! {
        /// Lower input bounds of the spec (`-INFINITY`: unbounded); `control()`
        /// never returns less (its arithmetic is clamped to them).
        pub const U_MIN: [Real; N_U] = [#(#lo),*];
        /// Upper input bounds of the spec (`INFINITY`: unbounded); `control()`
        /// never returns more.
        pub const U_MAX: [Real; N_U] = [#(#hi),*];
    };
    let Some(facts) = &law.spec_facts else {
        return Ok(out);
    };
    let matrix = |v: &[f64], cols: usize, what: &str| -> Result<Expr, Error> {
        let rows = v
            .chunks(cols.max(1))
            .map(|row| Ok(array(c.floats(row, what)?)))
            .collect::<Result<Vec<_>, Error>>()?;
        Ok(array(rows))
    };
    if let Some(ts) = facts.ts {
        let ts = float(ts, FloatKind::F64, "model.ts")?;
        out.extend(quote! {
            /// Sampling time of the spec's model in seconds (`f64` whatever
            /// `Real` is: the spec's value exactly).
            pub const TS: f64 = #ts;
        });
    }
    // The states' dimension: N_X itself where θ is the state.
    let n_states = match facts.parameters {
        None => quote! { N_X },
        Some(p) => {
            let (states, prev, reference) =
                (index(p.states), index(p.previous_input), index(p.reference));
            let (args, parts) = parameter_args(p);
            out.extend(quote! {
                /// States x at the start of θ.
                pub const N_STATES: usize = #states;
                /// Entries of the previous input u₋₁ in θ (0 or `N_U`).
                pub const N_PREV: usize = #prev;
                /// Entries of the reference r in θ, after u₋₁.
                pub const N_REF: usize = #reference;

                /// `control()` of θ = (x, u₋₁, r), from the parts it has.
                pub fn control_parts(#args) -> Option<[Real; N_U]> {
                    let mut theta = [0.0; N_X];
                    for (t, v) in theta.iter_mut().zip(#parts) {
                        *t = *v;
                    }
                    control(&theta)
                }
            });
            quote! { N_STATES }
        }
    };
    let states = facts.states(n);
    if let (Some(a), Some(b)) = (&facts.a_d, &facts.b_d) {
        let (a, b) = (matrix(a, states, "model A_d")?, matrix(b, m, "model B_d")?);
        out.extend(quote! {
            /// The spec's discretised model `x⁺ = A_D x + B_D u` (rounded
            /// to `Real`): the dynamics the law was computed for.
            pub const A_D: [[Real; #n_states]; #n_states] = #a;
            /// Input matrix of the discretised model (see `A_D`).
            pub const B_D: [[Real; N_U]; #n_states] = #b;
        });
    }
    if let Some(k) = &facts.gain {
        let k = matrix(k, n, "DLQR gain")?;
        out.extend(quote! {
            /// The DLQR gain K of `u = -K x` (rounded to `Real`).
            pub const GAIN: [[Real; N_X]; N_U] = #k;
        });
    }
    Ok(out)
}

/// The arguments of `control_parts` (x, then u₋₁ and r where θ has them)
/// and the chained iterator over them in θ's order.
fn parameter_args(p: crate::spec::Parameters) -> (TokenStream, TokenStream) {
    let mut args = vec![quote! { x: &[Real; N_STATES] }];
    let mut parts = quote! { x.iter() };
    if p.previous_input > 0 {
        args.push(quote! { u_prev: &[Real; N_PREV] });
        parts = quote! { #parts.chain(u_prev.iter()) };
    }
    if p.reference > 0 {
        args.push(quote! { r: &[Real; N_REF] });
        parts = quote! { #parts.chain(r.iter()) };
    }
    (quote! { #(#args),* }, parts)
}

// Hyperplane storage: each node holds its hyperplane inline (one load less
// per level); a facet refers to a plane by slot: the first node that tests
// it, else a row of PLANE_A/PLANE_B after the nodes.

/// `NODE_A`: the nodes' hyperplane normals.
fn node_a(c: &Ctx) -> Result<syn::File, Error> {
    let mut made = Memo::default();
    let rows = c.plan.nodes.iter();
    let rows = rows.map(|node| made.get(node.plane, || c.normal(node.plane)));
    let rows = rows.collect::<Result<Vec<_>, _>>()?;
    c.table("NODE_A", quote! { [[Real; N_X]; N_NODES] }, rows)
}

/// `NODE_B`: the nodes' hyperplane offsets.
fn node_b(c: &Ctx) -> Result<syn::File, Error> {
    let mut made = Memo::default();
    let rows = c.plan.nodes.iter();
    let rows = rows.map(|node| made.get(node.plane, || c.offset(node.plane)));
    let rows = rows.collect::<Result<Vec<_>, _>>()?;
    c.table("NODE_B", quote! { [Real; N_NODES] }, rows)
}

/// `PLANE_A`: the normals of the facets that no node tests.
fn plane_a(c: &Ctx) -> Result<syn::File, Error> {
    let rows = c.plan.layout.extra.iter().map(|k| c.normal(*k));
    let rows = rows.collect::<Result<Vec<_>, _>>()?;
    c.table("PLANE_A", quote! { [[Real; N_X]; N_PLANES] }, rows)
}

/// `PLANE_B`: the offsets of the facets that no node tests.
fn plane_b(c: &Ctx) -> Result<syn::File, Error> {
    let rows = c.plan.layout.extra.iter().map(|k| c.offset(*k));
    let rows = rows.collect::<Result<Vec<_>, _>>()?;
    c.table("PLANE_B", quote! { [Real; N_PLANES] }, rows)
}

/// `GUARDS`: the leaves' guard facet codes.
fn guards(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows = c.guards.iter().map(|v| ints.index(*v));
    c.table("GUARDS", quote! { [Idx; N_GUARDS] }, rows)
}

/// `LAW_F`: the laws' gains, one row per input.
fn law_f(c: &Ctx) -> Result<syn::File, Error> {
    let n = c.law.n_x;
    let mut laws = Vec::with_capacity(c.law.laws.len());
    for affine in &c.law.laws {
        let rows = (0..c.law.n_u).map(|i| {
            let row = c.floats(&affine.f[i * n..(i + 1) * n], "law gain")?;
            Ok(array(row))
        });
        laws.push(array(rows.collect::<Result<Vec<_>, Error>>()?));
    }
    c.table("LAW_F", quote! { [[[Real; N_X]; N_U]; N_LAWS] }, laws)
}

/// `LAW_G`: the laws' offsets.
fn law_g(c: &Ctx) -> Result<syn::File, Error> {
    let rows = c
        .law
        .laws
        .iter()
        .map(|affine| Ok(array(c.floats(&affine.g, "law offset")?)));
    let rows = rows.collect::<Result<Vec<_>, Error>>()?;
    c.table("LAW_G", quote! { [[Real; N_U]; N_LAWS] }, rows)
}

/// `control()`, `dot()` and `facet_slack()`.
fn shared_fns(c: &Ctx) -> Result<syn::File, Error> {
    let dot_expr = pairwise_dot(0, c.law.n_x);
    let lattice = if c.lattices.ends.is_empty() {
        quote! {}
    } else {
        quote! {
            if let Some(k) = law.checked_sub(LATTICE_LEAF) {
                return lattice(k, x);
            }
        }
    };
    let law_of_leaf = if c.law.tree.has_scan_leaves() {
        quote! {
            let (mut law, l) = leaf(x)?;
            #lattice
            if law == SCAN_LEAF {
                law = *REGION_LAW.get(leaf_region(l, x)?)? as usize;
            }
        }
    } else {
        quote! { let (law, _) = leaf(x)?; }
    };
    c.code_file(quote! {
        /// First optimal input u_0*(x), within `[U_MIN, U_MAX]`; None
        /// outside the feasible set, outside the region box, or when x
        /// has a non-finite entry.
        pub fn control(x: &[Real; N_X]) -> Option<[Real; N_U]> {
            #law_of_leaf
            let f = LAW_F.get(law)?;
            let mut u = *LAW_G.get(law)?;
            let bounds = U_MIN.iter().zip(U_MAX.iter());
            for ((ui, fi), (lo, hi)) in u.iter_mut().zip(f.iter()).zip(bounds) {
                // A law at a bound can pass it by a rounding step: clamped.
                let v = *ui + dot(fi, x);
                *ui = if v < *lo {
                    *lo
                } else if v > *hi {
                    *hi
                } else {
                    v
                };
            }
            Some(u)
        }

        /// `a·x`, summed pairwise (halves first: a shorter dependency chain).
        #[inline(always)]
        fn dot(a: &[Real; N_X], x: &[Real; N_X]) -> Real {
            #dot_expr
        }

        /// The plane `(a, b)` of the facet with code f: a node's, or a
        /// row of the planes no node tests.
        #[inline(always)]
        fn facet_plane(f: Idx) -> Option<(&'static [Real; N_X], Real)> {
            let slot = (f >> 1) as usize;
            match slot.checked_sub(N_NODES) {
                None => Some((NODE_A.get(slot)?, *NODE_B.get(slot)?)),
                Some(k) => Some((PLANE_A.get(k)?, *PLANE_B.get(k)?)),
            }
        }

        /// Slack of x in the facet with code f: `b - a·x`, or `a·x - b`
        /// when the facet is flipped (low bit set).
        fn facet_slack(f: Idx, x: &[Real; N_X]) -> Option<Real> {
            let (a, b) = facet_plane(f)?;
            let d = dot(a, x);
            Some(if f & 1 == 0 { b - d } else { d - b })
        }
    })
}

/// `SCAN_LEAF`: the law code of a scan leaf.
fn scan_const(c: &Ctx) -> Result<syn::File, Error> {
    c.code_file(quote! {
        /// The law code of a scan leaf: x takes the law of its region
        /// among the leaf's regions.
        const SCAN_LEAF: usize = N_LAWS + 1;
    })
}

/// `REGION_LAW`: each region's law (a scan leaf's law is that of x's
/// region).
fn region_law(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows = c.law.regions.iter().map(|r| ints.index(r.law));
    c.table("REGION_LAW", quote! { [Idx; N_REGIONS] }, rows)
}

/// `LATTICE_LEAF`, `LATTICE_MAX_LAWS` and `lattice()`.
fn lattice_fns(c: &Ctx) -> Result<syn::File, Error> {
    let max_laws = index(crate::tree::LATTICE_MAX_LAWS);
    let t = &c.lattices;
    let (n_lattices, n_laws, n_terms) = (
        index(t.ends.len()),
        index(t.laws.len()),
        index(t.terms.len()),
    );
    c.code_file(quote! {
        const N_LATTICES: usize = #n_lattices;
        const N_LATTICE_LAWS: usize = #n_laws;
        const N_LATTICE_TERMS: usize = #n_terms;
        /// The law code of the first lattice leaf; lattice `k` has code
        /// `LATTICE_LEAF + k`.
        const LATTICE_LEAF: usize = N_LAWS + 2;
        /// Laws of a lattice leaf, at most.
        const LATTICE_MAX_LAWS: usize = #max_laws;

        /// The input of lattice leaf `k`, per input the largest of its
        /// terms' smallest law values (a term is a bit mask over the
        /// leaf's laws), within `[U_MIN, U_MAX]`: proved equal to the law
        /// of x's region on the leaf's cell (`mpcgen` module `lattice`).
        fn lattice(k: usize, x: &[Real; N_X]) -> Option<[Real; N_U]> {
            let (first_law, mut term) = match k.checked_sub(1) {
                Some(p) => {
                    let e = LATTICES.get(p)?;
                    (e[0] as usize, e[N_U] as usize)
                }
                None => (0, 0),
            };
            let ends = LATTICES.get(k)?;
            let laws = LATTICE_LAWS.get(first_law..ends[0] as usize)?;
            let mut u: [Real; N_U] = [0.0; N_U];
            for (i, ui) in u.iter_mut().enumerate() {
                let mut v: [Real; LATTICE_MAX_LAWS] = [0.0; LATTICE_MAX_LAWS];
                for (vj, &l) in v.iter_mut().zip(laws) {
                    let l = l as usize;
                    *vj = *LAW_G.get(l)?.get(i)? + dot(LAW_F.get(l)?.get(i)?, x);
                }
                let end = *ends.get(i + 1)? as usize;
                let mut best = Real::MIN;
                for &mask in LATTICE_TERMS.get(term..end)? {
                    let mut m = mask;
                    let mut low = Real::MAX;
                    while m != 0 {
                        let vj = *v.get(m.trailing_zeros() as usize)?;
                        m &= m - 1;
                        if vj < low {
                            low = vj;
                        }
                    }
                    if low > best {
                        best = low;
                    }
                }
                term = end;
                let (lo, hi) = (*U_MIN.get(i)?, *U_MAX.get(i)?);
                *ui = if best < lo {
                    lo
                } else if best > hi {
                    hi
                } else {
                    best
                };
            }
            Some(u)
        }
    })
}

/// `LATTICES`: per lattice leaf, the ends of its laws' and (per input)
/// its terms' slices.
fn lattices(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows = c
        .lattices
        .ends
        .iter()
        .map(|e| array(e.iter().map(|v| ints.index(*v)).collect::<Vec<_>>()));
    c.table("LATTICES", quote! { [[Idx; N_U + 1]; N_LATTICES] }, rows)
}

/// `LATTICE_LAWS`: the lattice leaves' laws.
fn lattice_laws(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows = c.lattices.laws.iter().map(|v| ints.index(*v));
    c.table("LATTICE_LAWS", quote! { [Idx; N_LATTICE_LAWS] }, rows)
}

/// `LATTICE_TERMS`: the terms, bit masks over their leaf's laws.
fn lattice_terms(c: &Ctx) -> Result<syn::File, Error> {
    let rows = c.lattices.terms.iter().map(|m| index_expr(usize::from(*m)));
    c.table("LATTICE_TERMS", quote! { [u8; N_LATTICE_TERMS] }, rows)
}

/// One leaf: the box test, its guards, its law.
fn single_leaf_fns(c: &Ctx) -> Result<syn::File, Error> {
    let leaf_law = index(c.leaves.first().map_or(c.law.laws.len(), |l| l[0]));
    let box_test = box_test();
    let single_guards = guard_test(quote! { GUARDS }, c.law.f32_filter());
    c.code_file(quote! {
        /// The law of the tree's only leaf (`N_LAWS`: none).
        const LEAF_LAW: usize = #leaf_law;

        /// The law and leaf of a feasible x: the box test, then the
        /// single leaf's guards.
        fn leaf(x: &[Real; N_X]) -> Option<(usize, usize)> {
            #box_test
            #single_guards
            Some((LEAF_LAW, 0))
        }
    })
}

/// `N_LEAVES`.
fn leaves_const(c: &Ctx) -> Result<syn::File, Error> {
    let n_leaves = index(c.plan.stats.leaves);
    c.code_file(quote! {
        const N_LEAVES: usize = #n_leaves;
    })
}

/// `NODE_NEXT`: the nodes' child codes, from the constant
/// `NODE_CHILDREN` that the compile-time order assertion reads (a
/// constant has no storage of its own: the table is stored once).
fn node_next(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows: Vec<Expr> = c
        .plan
        .nodes
        .iter()
        .map(|node| {
            let (below, above) = (c.code(node.below), c.code(node.above));
            array([ints.index(below), ints.index(above)])
        })
        .collect();
    let children = array(rows);
    c.code_file(quote! {
        /// The nodes' child codes (below, above). Read only by the
        /// static below and the compile-time assertion, so never copied.
        #[allow(clippy::large_const_arrays)]
        const NODE_CHILDREN: [[Idx; 2]; N_NODES] = #children;
        static NODE_NEXT: [[Idx; 2]; N_NODES] = NODE_CHILDREN;
        /// Every child code is above its node's index, so each test takes
        /// the walk to a higher code and a walk ends within N_NODES tests
        /// whatever x is; checked when the module compiles.
        const _: () = {
            let mut k = 0;
            while k < N_NODES {
                let [below, above] = NODE_CHILDREN[k];
                assert!(below as usize > k && above as usize > k);
                k += 1;
            }
        };
    })
}

/// `LEAVES`.
fn leaves(c: &Ctx) -> Result<syn::File, Error> {
    // The law repeats; the slice ends grow.
    let mut laws = Memo::default();
    let rows = c.leaves.iter().map(|&[law, regions_end, guards_end]| {
        array([
            laws.index(law),
            index_expr(regions_end),
            index_expr(guards_end),
        ])
    });
    c.table("LEAVES", quote! { [[Idx; 3]; N_LEAVES] }, rows)
}

/// The tree walk's steps: `test()` and `step()`, and in `f64` modules the
/// f32 sign filter of the bare-metal walk ([`f32_filter`]).
fn step_fns(c: &Ctx) -> Result<syn::File, Error> {
    let filter = if c.law.f32_filter() {
        f32_filter()?
    } else {
        TokenStream::new()
    };
    c.code_file(quote! {
        /// Whether x is on the `below` side of node c's hyperplane.
        #[inline(always)]
        fn test(c: usize, x: &[Real; N_X]) -> Option<bool> {
            Some(dot(NODE_A.get(c)?, x) <= *NODE_B.get(c)?)
        }

        /// The child that code c sends x to: its own child when c is a
        /// node, c itself when c is a leaf. Branch-free: the loads use
        /// a clamped index and the answer is selected.
        #[cfg(not(target_os = "none"))]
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

        #filter
    })
}

/// Threshold of the f32 sign filter per unit of `|a|·|x| + |b|` (in f32
/// arithmetic), as a multiple of `(n + 5) · f32::EPSILON` (`ε`). The
/// filter's `s = a·x - b` is off the exact value by at most
/// `(n/2 + 2.6) ε` of that magnitude: `a`, `b` and `x` truncated to f32
/// (each below `ε` relative, so a product below `2ε + ε²`), the f32
/// products and sums rounded (`γ_{n+1}`, `ε/2` a step), and the f64
/// test's own sum (`n · 2^-53`, negligible). `(n + 5) ε` is about twice
/// that; the factor 2 doubles it again, for the rounding of the magnitude
/// and of the threshold themselves (a few `ε/2`) with room to spare.
const FILTER_REL_SAFETY: f64 = 2.0;

/// Absolute part of the filter's threshold: f32 products and sums that
/// underflow (below 2^-126, flushed to zero on cores that flush) are off
/// by at most 2^-126 each, `2n + 2` of them; 1e-30 covers that for any
/// dimension here and is below every slack that a normal-range `a·x - b`
/// can have that matters.
const FILTER_ABS: f64 = 1e-30;

/// The f32 sign filter of `f64` modules (walked on bare-metal targets):
/// cores without a double-precision FPU (the Cortex-M4F) run every f64
/// operation as a soft-float call, so a test first computes `a·x - b`
/// and `|a|·|x| + |b|` in f32 (hardware there), with `a`, `b`, `x`
/// truncated to f32 by bit operations, and decides when the value is
/// clear of the threshold; only a state that close to the plane runs the
/// f64 test. The decision is the f64 test's wherever the filter decides
/// ([`FILTER_REL_SAFETY`]), so the module's answers are the same bit for
/// bit; the static bound counts the filter and the f64 test per level.
fn f32_filter() -> Result<TokenStream, Error> {
    let eps = f64::from(f32::EPSILON);
    let unit = float(FILTER_REL_SAFETY * eps, FloatKind::F32, "filter threshold")?;
    let abs = float(FILTER_ABS, FloatKind::F32, "filter threshold")?;
    Ok(quote! {
        /// Per unit of `|a|·|x| + |b|`, how far the f32 filter's
        /// `a·x - b` must be from zero to decide a test: about four
        /// times its worst round-off (truncation to f32, f32 sums, the
        /// f64 sum).
        const FILTER_REL: f32 = (N_X as f32 + 5.0) * #unit;
        /// The filter's threshold for f32 products and sums that
        /// underflow.
        const FILTER_ABS: f32 = #abs;

        /// `v` cut to f32 by dropping mantissa bits (toward zero: off by
        /// less than `f32::EPSILON` relative); `None` outside f32's
        /// normal range, zero excepted.
        #[inline(always)]
        fn truncated_f32(v: f64) -> Option<f32> {
            let bits = v.to_bits();
            let mag = bits & 0x7fff_ffff_ffff_ffff;
            if mag == 0 {
                return Some(0.0);
            }
            let exp = (mag >> 52) as i32 - 1023 + 127;
            if exp <= 0 || exp >= 255 {
                return None;
            }
            let sign = ((bits >> 63) as u32) << 31;
            let mantissa = (mag >> 29) as u32 & 0x007f_ffff;
            Some(f32::from_bits(sign | (exp as u32) << 23 | mantissa))
        }

        /// x cut to f32 ([`truncated_f32`]); NaN where an entry is out of
        /// range, so that every filter falls through to the f64 test.
        #[inline(always)]
        fn state_f32(x: &[Real; N_X]) -> [f32; N_X] {
            let mut out = [f32::NAN; N_X];
            for (o, v) in out.iter_mut().zip(x.iter()) {
                if let Some(t) = truncated_f32(*v) {
                    *o = t;
                }
            }
            out
        }

        /// Node c's test decided in f32: `Some(below)` when `a·x - b` is
        /// past the threshold, `None` when it is not (or is not finite).
        #[inline(always)]
        fn filtered_sign(c: usize, x32: &[f32; N_X]) -> Option<bool> {
            filtered_side(NODE_A.get(c)?, *NODE_B.get(c)?, x32)
        }

        /// Whether `a·x <= b`, decided in f32 ([`filtered_sign`]).
        #[inline(always)]
        fn filtered_side(a: &[Real; N_X], b: Real, x32: &[f32; N_X]) -> Option<bool> {
            let b = truncated_f32(b)?;
            let (mut s, mut m) = (-b, if b < 0.0 { -b } else { b });
            for (ai, xi) in a.iter().zip(x32.iter()) {
                let p = truncated_f32(*ai)? * *xi;
                s += p;
                m += if p < 0.0 { -p } else { p };
            }
            let t = FILTER_REL * m + FILTER_ABS;
            if s > t {
                Some(false)
            } else if s < -t {
                Some(true)
            } else {
                None
            }
        }

        /// [`test`] on bare-metal targets: the f32 filter, then the f64
        /// test where the filter cannot decide.
        #[cfg(target_os = "none")]
        #[inline(always)]
        fn filtered_test(c: usize, x: &[Real; N_X], x32: &[f32; N_X]) -> Option<bool> {
            match filtered_sign(c, x32) {
                Some(below) => Some(below),
                None => test(c, x),
            }
        }

        /// Whether x fails the guard with facet code f (its slack is
        /// negative) on bare-metal targets: the f32 filter on the
        /// facet's plane, then the f64 slack where it cannot decide.
        /// Where the filter decides, `a·x` is not `b`, so `a·x > b`
        /// (and, flipped, `a·x < b`) is its side exactly.
        #[cfg(target_os = "none")]
        #[inline(always)]
        fn guard_fails(f: Idx, x: &[Real; N_X], x32: &[f32; N_X]) -> Option<bool> {
            let (a, b) = facet_plane(f)?;
            Some(match filtered_side(a, b, x32) {
                Some(below) => below == (f & 1 != 0),
                None => facet_slack(f, x)? < 0.0,
            })
        }

        /// The f32 filter's decision at node c and the f64 test's, for
        /// tests of the filter on the host (the walk does not call it).
        #[doc(hidden)]
        pub fn filter_and_test(c: usize, x: &[Real; N_X]) -> Option<(Option<bool>, bool)> {
            Some((filtered_sign(c, &state_f32(x)), test(c, x)?))
        }
    })
}

/// The tree walk: `descend()` and `leaf()`.
fn walk_fns(c: &Ctx) -> Result<syn::File, Error> {
    let leaf_guards = guard_test(
        quote! { GUARDS.get(first..end as usize)? },
        c.law.f32_filter(),
    );
    // On bare metal one test a level; an f64 module's tests go through
    // the f32 filter, x converted once per walk.
    let (filter_doc, x32, bare_test) = if c.law.f32_filter() {
        (
            vec![
                " the hosted walk's speculative level) the fewest operations,",
                " each test filtered in f32 first (`filtered_test`: no",
                " double-precision FPU on most). Each test moves to a higher",
                " code (NODE_CHILDREN's order), so the loop ends.",
            ],
            quote! { let x32 = state_f32(x); },
            quote! { filtered_test(child, x, &x32) },
        )
    } else {
        (
            vec![
                " the hosted walk's speculative level) the fewest operations.",
                " Each test moves to a higher code (NODE_CHILDREN's order), so",
                " the loop ends.",
            ],
            TokenStream::new(),
            quote! { test(child, x) },
        )
    };
    let bare_descend = quote! {
        /// From code `child` down to a leaf, one test at a time: on
        /// bare-metal targets (in-order cores, which gain nothing from
        #(#[doc = #filter_doc])*
        #[cfg(target_os = "none")]
        #[inline(always)]
        fn descend(mut child: usize, x: &[Real; N_X]) -> Option<usize> {
            #x32
            while let Some(&[below, above]) = NODE_NEXT.get(child) {
                child = if #bare_test? { below } else { above } as usize;
            }
            child.checked_sub(N_NODES)
        }
    };
    c.code_file(quote! {
        #bare_descend

        /// From code `child` down to a leaf, two levels a step: both
        /// children's tests run while the node's own is computed,
        /// halving the dependent chain (on hosted targets, whose
        /// out-of-order cores run them at once). Each step moves to a
        /// higher code (NODE_CHILDREN's order), so the loop ends.
        #[cfg(not(target_os = "none"))]
        #[inline(always)]
        fn descend(mut child: usize, x: &[Real; N_X]) -> Option<usize> {
            while let Some(next) = NODE_NEXT.get(child) {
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
            guarded_leaf(locate(x)?, x)
        }

        /// The law of leaf l and l, when x passes the leaf's guards
        /// (tested only when `guarded`: else they hold on x's cell).
        #[inline(always)]
        fn guarded_leaf((l, guarded): (usize, bool), x: &[Real; N_X]) -> Option<(usize, usize)> {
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
    })
}

/// Without a grid: `ROOT` and `locate()` from it.
fn root_locate(c: &Ctx) -> Result<syn::File, Error> {
    let root = index(c.code(c.law.tree.root));
    let box_test = box_test();
    c.code_file(quote! {
        const ROOT: usize = #root;

        /// The leaf of x: the box test, then at most DEPTH
        /// hyperplane tests from the root; the guards are tested.
        #[inline(always)]
        fn locate(x: &[Real; N_X]) -> Option<(usize, bool)> {
            #box_test
            Some((descend(ROOT, x)?, true))
        }
    })
}

/// The grid's constants.
fn grid_consts(c: &Ctx) -> Result<syn::File, Error> {
    let grid = c.grid()?;
    let kind = c.law.float;
    let n_cells = index(grid.len());
    let axis_cells = grid.cells.iter().map(|c| index(*c));
    let scale = c.floats(&grid.scale, "grid scale")?;
    let round = match kind {
        FloatKind::F32 => float(12582912.0, kind, "grid rounding")?,
        FloatKind::F64 => float(6755399441055744.0, kind, "grid rounding")?,
    };
    c.code_file(quote! {
        /// Grid cells per axis.
        const GRID_CELLS: [usize; N_X] = [#(#axis_cells),*];
        /// Per axis, `(cells - 1) / (X_MAX - X_MIN)`.
        const GRID_SCALE: [Real; N_X] = [#(#scale),*];
        /// 1.5 · 2^(mantissa bits): `t + GRID_ROUND` holds t
        /// rounded to an integer in its low bits.
        const GRID_ROUND: Real = #round;
        const N_CELLS: usize = #n_cells;
    })
}

/// `GRID`: per cell, the start code (and the guard bit).
fn grid(c: &Ctx) -> Result<syn::File, Error> {
    let grid = c.grid()?;
    let plan = c.plan;
    let cell_ty = unsigned(plan.grid_entry_bytes);
    let flag = usize::from(plan.guard_flag);
    let mut ints = Memo::default();
    let cells = grid
        .start
        .iter()
        .zip(&grid.guarded)
        .map(|(s, g)| ints.index(c.code(*s) << flag | usize::from(*g && plan.guard_flag)));
    c.table("GRID", quote! { [#cell_ty; N_CELLS] }, cells)
}

/// With a grid: `locate()` from the cell's start.
fn grid_locate(c: &Ctx) -> Result<syn::File, Error> {
    let box_test = box_test();
    let (start, guarded) = if c.plan.guard_flag {
        (quote! { entry >> 1 }, quote! { entry & 1 != 0 })
    } else {
        (quote! { entry }, quote! { false })
    };
    let height = format!(" {} tests from the cell's start.", c.grid()?.height);
    let root = index(c.code(c.grid()?.root));
    c.code_file(quote! {
        /// The tree's root: `region()` walks from it.
        const ROOT: usize = #root;

        /// The leaf of x whose regions `region()` scans: the box test,
        /// at most DEPTH tests from the root, the guards tested. (A
        /// cell's start may lead `control()` to another leaf that gives
        /// every state of the cell the same input: `emit::answer`.)
        #[inline(always)]
        fn region_leaf(x: &[Real; N_X]) -> Option<(usize, usize)> {
            #box_test
            guarded_leaf((descend(ROOT, x)?, true), x)
        }

        /// The leaf of x and whether its guards must be tested:
        /// the box test, the grid cell of x, then at most
        #[doc = #height]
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
            let leaf = descend(#start, x)?;
            Some((leaf, #guarded))
        }
    })
}

/// `N_LEAF_REGIONS` and `N_FACETS`.
fn slack_consts(c: &Ctx) -> Result<syn::File, Error> {
    let n_leaf_regions = index(c.plan.stats.leaf_regions);
    let n_facets = index(c.plan.stats.facets);
    c.code_file(quote! {
        const N_LEAF_REGIONS: usize = #n_leaf_regions;
        const N_FACETS: usize = #n_facets;
    })
}

/// `LEAF_REGIONS`: the regions that meet each leaf.
fn leaf_regions(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows = c.leaf_regions.iter().map(|v| ints.index(*v));
    c.table("LEAF_REGIONS", quote! { [Idx; N_LEAF_REGIONS] }, rows)
}

/// `REGION_FACETS`.
fn region_facets(c: &Ctx) -> Result<syn::File, Error> {
    let rows = c.region_facets.iter().map(|v| index_expr(*v));
    c.table("REGION_FACETS", quote! { [Idx; N_REGIONS] }, rows)
}

/// `FACETS`: the regions' facet codes.
fn facets(c: &Ctx) -> Result<syn::File, Error> {
    let mut ints = Memo::default();
    let rows = c.facets.iter().map(|v| ints.index(*v));
    c.table("FACETS", quote! { [Idx; N_FACETS] }, rows)
}

/// `region()`, `leaf_region()` and `region_slack()`, for leaves that meet
/// several regions.
fn slack_region_fns(c: &Ctx) -> Result<syn::File, Error> {
    let region_leaf = region_leaf_fn(c);
    let leaf_range = if c.plan.single_leaf {
        quote! {
            let _ = l;
            let (first, end) = (0, N_LEAF_REGIONS);
        }
    } else {
        quote! {
            let first = match l.checked_sub(1) {
                Some(p) => LEAVES.get(p)?[1] as usize,
                None => 0,
            };
            let end = LEAVES.get(l)?[1] as usize;
        }
    };
    c.code_file(quote! {
        /// Index of the critical region that contains x, under the same
        /// rules: of the regions that meet x's leaf, the one whose
        /// smallest slack at x is largest.
        pub fn region(x: &[Real; N_X]) -> Option<usize> {
            let (_, l) = #region_leaf(x)?;
            leaf_region(l, x)
        }

        /// Of the regions that meet leaf l, the one whose smallest slack
        /// at x is largest (the first on ties).
        fn leaf_region(l: usize, x: &[Real; N_X]) -> Option<usize> {
            #leaf_range
            let candidates = LEAF_REGIONS.get(first..end)?;
            let mut best: Option<(usize, Real)> = None;
            for r in candidates.iter() {
                let r = *r as usize;
                let slack = region_slack(r, x, best.map(|(_, s)| s))?;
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

        /// The smallest slack of x over region r's facets, or a partial
        /// minimum once it is at most `floor` (the best region's so far:
        /// r cannot win then, and the rest of its facets are skipped).
        fn region_slack(r: usize, x: &[Real; N_X], floor: Option<Real>) -> Option<Real> {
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
                    if let Some(b) = floor {
                        if worst <= b {
                            break;
                        }
                    }
                }
            }
            Some(worst)
        }
    })
}

/// The function that finds the leaf whose regions `region()` reads: with
/// a grid the walk from the root (`region_leaf`), else `control()`'s own.
fn region_leaf_fn(c: &Ctx) -> Ident {
    if c.plan.grid.is_some() {
        format_ident!("region_leaf")
    } else {
        format_ident!("leaf")
    }
}

/// `region()` of a single leaf that meets at most one region.
fn single_region_fn(c: &Ctx) -> Result<syn::File, Error> {
    let region = match c.law.tree.leaves.first().and_then(|l| l.regions.first()) {
        Some(r) => {
            let r = index(*r);
            quote! { Some(#r) }
        }
        None => quote! { None },
    };
    c.code_file(quote! {
        /// Index of the critical region that contains x: the tree's
        /// only leaf meets at most one region.
        pub fn region(x: &[Real; N_X]) -> Option<usize> {
            leaf(x)?;
            #region
        }
    })
}

/// `N_LEAF_REGIONS`, when no leaf meets several regions.
fn leaf_regions_const(c: &Ctx) -> Result<syn::File, Error> {
    let n_leaf_regions = index(c.plan.stats.leaf_regions);
    c.code_file(quote! {
        const N_LEAF_REGIONS: usize = #n_leaf_regions;
    })
}

/// `region()` when every leaf meets at most one region.
fn unique_region_fn(c: &Ctx) -> Result<syn::File, Error> {
    let region_leaf = region_leaf_fn(c);
    c.code_file(quote! {
        /// Index of the critical region that contains x: every leaf
        /// meets at most one region.
        pub fn region(x: &[Real; N_X]) -> Option<usize> {
            let (_, l) = #region_leaf(x)?;
            let first = match l.checked_sub(1) {
                Some(p) => LEAVES.get(p)?[1] as usize,
                None => 0,
            };
            let end = LEAVES.get(l)?[1] as usize;
            LEAF_REGIONS.get(first..end)?.first().map(|r| *r as usize)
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
