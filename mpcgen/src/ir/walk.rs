//! A host interpreter of the emitted tables: the same walk, the same
//! arithmetic in the same order, in `f64` or `f32`.
//!
//! The emitted code computes every dot product as the pairwise sum of its
//! products (no fused multiply-add: Rust never contracts), tests a node as
//! `a·x <= b`, applies a law as `g + f·x` clamped to the spec's input
//! bounds (when the law carries them), and picks a leaf's region by the
//! largest smallest slack `b - a·x` (`a·x - b` for flipped facets), first
//! region on ties (a scan leaf applies that region's law); a leaf's guards
//! (facets of the feasible set) pass when their slack is not negative.
//! Running this with `R = f32` on tables rounded to `f32` reproduces the
//! emitted `f32` module bit for bit.
//!
//! This walk starts at the root. An emitted module with a grid starts
//! `control()` at its cell's pruned subtree instead and reaches the same
//! leaf or one that gives the same input on the whole cell (`emit::grid`
//! proves the skipped tests decided, `emit::answer` the inputs equal; the
//! compiled-module tests compare the two), so this is the independent
//! reference for the grid too.

use std::ops::{Add, Mul, Sub};

use super::{Evaluation, ExplicitLaw};
use crate::tree::{Child, FacetRef, Lattice, Leaf, Node};

/// The scalar of an interpretation: `f32` or `f64`.
pub(crate) trait Real:
    Copy + PartialOrd + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    const ZERO: Self;
    const MAX: Self;
    /// Unit round-off `ε`.
    const UNIT: f64;
    /// `1.5 · 2^(mantissa bits)`: adding it rounds a small non-negative
    /// value to an integer held in the low bits.
    const ROUND: f64;
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    /// A key that orders the floats as their values (`-0.0` just below
    /// `0.0`), consecutive floats having consecutive keys.
    fn to_key(self) -> i64;
    /// The float of a key.
    fn from_key(k: i64) -> Self;
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const MAX: Self = f32::MAX;
    const UNIT: f64 = f32::EPSILON as f64 / 2.0;
    const ROUND: f64 = 12582912.0;
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn to_key(self) -> i64 {
        let b = self.to_bits() as i32;
        i64::from(if b < 0 { b ^ i32::MAX } else { b })
    }
    fn from_key(k: i64) -> Self {
        let k = k.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
        f32::from_bits((if k < 0 { k ^ i32::MAX } else { k }) as u32)
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const MAX: Self = f64::MAX;
    const UNIT: f64 = f64::EPSILON / 2.0;
    const ROUND: f64 = 6755399441055744.0;
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn to_key(self) -> i64 {
        let b = self.to_bits() as i64;
        if b < 0 {
            b ^ i64::MAX
        } else {
            b
        }
    }
    fn from_key(k: i64) -> Self {
        f64::from_bits((if k < 0 { k ^ i64::MAX } else { k }) as u64)
    }
}

/// `a·x` as the emitted `dot`: the pairwise sum of the products, first
/// half (rounded down) plus second half.
#[inline]
pub(crate) fn dot<R: Real>(a: &[f64], x: &[R]) -> R {
    let n = a.len().min(x.len());
    let p = |i: usize| R::from_f64(a[i]) * x[i];
    // The short sums spelled out (the same order as the halving below):
    // most tables have a few columns, and this runs per facet.
    match n {
        0 => R::ZERO,
        1 => p(0),
        2 => p(0) + p(1),
        3 => p(0) + (p(1) + p(2)),
        4 => (p(0) + p(1)) + (p(2) + p(3)),
        _ => {
            let mid = n / 2;
            dot(&a[..mid], &x[..mid]) + dot(&a[mid..n], &x[mid..n])
        }
    }
}

const NONE: Evaluation = Evaluation {
    feasible: false,
    u: None,
    region: None,
};

/// The emitted module's box test of `x` rounded to `R`: the right length,
/// and `lo <= v && v <= hi` per coordinate (false for NaN).
pub(crate) fn in_box<R: Real>(law: &ExplicitLaw, x: &[f64]) -> bool {
    x.len() == law.n_x
        && x.iter()
            .zip(&law.x_min)
            .zip(&law.x_max)
            .all(|((v, lo), hi)| {
                let v = R::from_f64(*v);
                R::from_f64(*lo) <= v && v <= R::from_f64(*hi)
            })
}

/// `x` rounded to `R` as a caller of the module rounds it, when it passes
/// the module's box test ([`in_box`]); `None` outside the box.
pub(crate) fn rounded_in_box<R: Real>(law: &ExplicitLaw, x: &[f64]) -> Option<Vec<R>> {
    in_box::<R>(law, x).then(|| x.iter().map(|v| R::from_f64(*v)).collect())
}

/// The leaf that the emitted walk with `Real = R` takes `x` to, after the
/// box test; `None` outside the box.
pub(crate) fn leaf<R: Real>(law: &ExplicitLaw, x: &[f64]) -> Option<usize> {
    locate(law, &rounded_in_box::<R>(law, x)?)
}

/// Evaluates `law` at `x` exactly as the emitted module with `Real = R` does
/// (x is first rounded to `R`, as a caller of the module would).
pub(crate) fn evaluate<R: Real>(law: &ExplicitLaw, x: &[f64]) -> Evaluation {
    let Some(x) = rounded_in_box::<R>(law, x) else {
        return NONE;
    };
    let Some(l) = locate(law, &x) else {
        return NONE;
    };
    let region = law
        .tree
        .leaves
        .get(l)
        .and_then(|leaf| leaf_region(law, leaf, &x));
    match (leaf_input(law, l, &x, true), region) {
        (Some(u), Some(r)) => Evaluation {
            feasible: true,
            u: Some(u),
            region: Some(r),
        },
        _ => NONE,
    }
}

/// The input that the emitted `control()` computes at `x` (rounded to `R`,
/// inside the box) once its walk reaches leaf `l`: `None` when a guard
/// fails (tested only when `guards`; a grid cell may vouch for them) or
/// the leaf is outside the feasible set; else the lattice's max-min, or
/// the law (a scan leaf's: that of x's region), clamped.
pub(crate) fn leaf_input<R: Real>(
    law: &ExplicitLaw,
    l: usize,
    x: &[R],
    guards: bool,
) -> Option<Vec<f64>> {
    let leaf = law.tree.leaves.get(l)?;
    if guards {
        for g in &leaf.guards {
            if facet_slack(law, g, x)? < R::ZERO {
                return None;
            }
        }
    }
    if let Some(lattice) = &leaf.lattice {
        return lattice_value(law, lattice, x);
    }
    // A scan leaf applies the law of x's region.
    let law_index = if leaf.scan {
        law.regions.get(leaf_region(law, leaf, x)?)?.law
    } else {
        leaf.law?
    };
    let affine = law.laws.get(law_index)?;
    let n = law.n_x;
    affine
        .g
        .iter()
        .enumerate()
        .map(|(i, g)| {
            let f = affine.f.get(i * n..(i + 1) * n)?;
            let v = R::from_f64(*g) + dot(f, x);
            Some(clamp_input(law, i, v).to_f64())
        })
        .collect()
}

/// x's region among the leaf's: the largest smallest slack, the first on
/// ties (`None` for a leaf without regions or a bad index).
fn leaf_region<R: Real>(law: &ExplicitLaw, leaf: &Leaf, x: &[R]) -> Option<usize> {
    let mut best: Option<(usize, R)> = None;
    for &r in &leaf.regions {
        let slack = region_slack(law, r, x, best.map(|(_, s)| s))?;
        if best.is_none_or(|(_, s)| s < slack) {
            best = Some((r, slack));
        }
    }
    best.map(|(r, _)| r)
}

/// A lattice leaf's input as the emitted `lattice()` computes it: per
/// output, the leaf's law values `g + f·x`, each term's minimum (from
/// `MAX`, any smaller value in order), the largest term (from `-MAX`, any
/// larger one), clamped.
fn lattice_value<R: Real>(law: &ExplicitLaw, lattice: &Lattice, x: &[R]) -> Option<Vec<f64>> {
    let n = law.n_x;
    let mut u = Vec::with_capacity(lattice.terms.len());
    for (i, terms) in lattice.terms.iter().enumerate() {
        let values: Vec<R> = lattice
            .laws
            .iter()
            .map(|&l| {
                let affine = law.laws.get(l)?;
                let f = affine.f.get(i * n..(i + 1) * n)?;
                Some(R::from_f64(*affine.g.get(i)?) + dot(f, x))
            })
            .collect::<Option<_>>()?;
        let mut best = R::ZERO - R::MAX;
        for term in terms {
            let mut low = R::MAX;
            for &j in term {
                let v = *values.get(j)?;
                if v < low {
                    low = v;
                }
            }
            if low > best {
                best = low;
            }
        }
        u.push(clamp_input(law, i, best).to_f64());
    }
    Some(u)
}

/// Input `i` clamped to the spec's bounds rounded to `R`, as the emitted
/// `control()` clamps it (`v < lo` gives lo, `v > hi` gives hi); unchanged
/// when the law carries no bounds.
fn clamp_input<R: Real>(law: &ExplicitLaw, i: usize, v: R) -> R {
    let Some(facts) = &law.spec_facts else {
        return v;
    };
    let (lo, hi) = facts.input_bounds(i);
    let (lo, hi) = (R::from_f64(lo), R::from_f64(hi));
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

/// The leaf reached from the root, in at most `depth` tests.
pub(crate) fn locate<R: Real>(law: &ExplicitLaw, x: &[R]) -> Option<usize> {
    let tree = &law.tree;
    descend(law, &tree.nodes, tree.root, tree.depth, x)
}

/// The leaf reached from `start` through `nodes` (the tree's, or a grid's,
/// testing planes of the law's table), in at most `tests` tests; `None`
/// for an index out of range or a walk longer than that.
pub(crate) fn descend<R: Real>(
    law: &ExplicitLaw,
    nodes: &[Node],
    start: Child,
    tests: usize,
    x: &[R],
) -> Option<usize> {
    let tree = &law.tree;
    let n = law.n_x;
    let mut child = start;
    for _ in 0..tests {
        let Child::Node(k) = child else { break };
        let node = nodes.get(k)?;
        let a = tree.plane_a.get(node.plane * n..(node.plane + 1) * n)?;
        let b = R::from_f64(*tree.plane_b.get(node.plane)?);
        child = if dot(a, x) <= b {
            node.below
        } else {
            node.above
        };
    }
    match child {
        Child::Leaf(l) => Some(l),
        Child::Node(_) => None,
    }
}

/// Slack of `x` in facet `f`: `b - a·x`, or `a·x - b` when flipped.
fn facet_slack<R: Real>(law: &ExplicitLaw, f: &FacetRef, x: &[R]) -> Option<R> {
    let tree = &law.tree;
    let n = law.n_x;
    let a = tree.plane_a.get(f.plane * n..(f.plane + 1) * n)?;
    let b = R::from_f64(*tree.plane_b.get(f.plane)?);
    let d = dot(a, x);
    Some(if f.flip { d - b } else { b - d })
}

/// Smallest slack of `x` over region `r`'s facets (`None` for a bad index;
/// a region without facets is the whole box: the largest value). Once it
/// is at most `floor` (the best region's so far) the region cannot win,
/// and that partial minimum is returned: the choice is the same as with
/// every facet read.
fn region_slack<R: Real>(law: &ExplicitLaw, r: usize, x: &[R], floor: Option<R>) -> Option<R> {
    let mut worst = R::MAX;
    for f in law.tree.region_facets.get(r)? {
        let s = facet_slack(law, f, x)?;
        if s < worst {
            worst = s;
            if floor.is_some_and(|b| worst <= b) {
                break;
            }
        }
    }
    Some(worst)
}
