//! The one validator of a law's tables ([`ExplicitLaw::validate`]): a law
//! read from a file may be anything, and after this check every command
//! (`inspect`, `plot`, `eval --law`, `verify --law`, the emitter) can walk
//! and index it without a panic, an unbounded loop or an absurd allocation.
//!
//! What it checks, in order: the format; the dimensions (at least 1, at
//! most [`MAX_LAW_STATES`] and [`MAX_LAW_OUTPUTS`]); the box (finite,
//! ordered, within [`MAX_BOX_MAGNITUDE`], no side narrower than
//! [`MIN_BOX_WIDTH_REL`]); every table's length (products
//! computed with `checked_mul`), index and float (finite); and that the
//! search tree is a tree: every node reached exactly once from the root (no
//! cycle, no shared node, none left over), no path longer than
//! [`crate::tree::MAX_DEPTH`], and `depth` equal to the longest path.
//! Leaves may be shared (the construction deduplicates them).

use thiserror::Error;

use super::{box_side_ok, ExplicitLaw, LAW_FORMAT, MAX_BOX_MAGNITUDE, MIN_BOX_WIDTH_REL};
use crate::tree::{Child, FacetRef, MAX_DEPTH};

/// Most states of a law: the most a spec may have ([`crate::spec::MAX_STATES`]).
pub const MAX_LAW_STATES: usize = crate::spec::MAX_STATES;

/// Most outputs of a law: a raw mpQP may return all its variables, so the
/// most a spec may have ([`crate::spec::MAX_MPQP_VARIABLES`], above
/// [`crate::spec::MAX_INPUTS`]).
pub const MAX_LAW_OUTPUTS: usize = crate::spec::MAX_MPQP_VARIABLES;

/// The first inconsistency of a law: the JSON path of the key and what is
/// wrong with it.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{path}: {problem}")]
pub struct LawError {
    /// JSON path in the law file (`tree.nodes[3].below`, `x_min[0]`).
    pub path: String,
    /// What is wrong.
    pub problem: LawProblem,
}

/// What is wrong with one key of a law.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LawProblem {
    /// Not the supported [`LAW_FORMAT`].
    #[error("{found} is not the supported law format {LAW_FORMAT}")]
    Format {
        /// The format found.
        found: u32,
    },
    /// A dimension outside `1..=max`.
    #[error("{found} is out of range (1 to {max})")]
    Dimension {
        /// The dimension found.
        found: usize,
        /// The largest allowed.
        max: usize,
    },
    /// A table of the wrong length.
    #[error("has {found} entries, expected {expected}")]
    Length {
        /// Entries found.
        found: usize,
        /// Entries expected.
        expected: usize,
    },
    /// A table whose expected length does not fit a `usize`.
    #[error("its expected length overflows")]
    LengthOverflow,
    /// A NaN or infinite float.
    #[error("not finite")]
    NonFinite,
    /// A box corner beyond [`MAX_BOX_MAGNITUDE`].
    #[error("{found:e} is beyond the largest box coordinate {MAX_BOX_MAGNITUDE:e}")]
    Magnitude {
        /// The value found.
        found: f64,
    },
    /// A box side that is empty.
    #[error("{lo} is not below x_max ({hi})")]
    Unordered {
        /// Lower corner.
        lo: f64,
        /// Upper corner.
        hi: f64,
    },
    /// A box side narrower than [`MIN_BOX_WIDTH_REL`] of its magnitude.
    #[error("the box side [{lo}, {hi}] is narrower than {MIN_BOX_WIDTH_REL:e} of its magnitude")]
    Narrow {
        /// Lower corner.
        lo: f64,
        /// Upper corner.
        hi: f64,
    },
    /// An index past the end of the table it points into.
    #[error("index {index} is out of range ({len} {table})")]
    Index {
        /// The index.
        index: usize,
        /// The table's length.
        len: usize,
        /// What the table holds ("laws", "nodes", ...).
        table: &'static str,
    },
    /// A node reached a second time from the root: a cycle or a shared node.
    #[error("reached twice from the root (the tree has a cycle or a shared node)")]
    ReachedTwice,
    /// A node not reached from the root.
    #[error("not reached from the root")]
    Unreached,
    /// A child node numbered before its parent (the emitted walk, which
    /// has no step count, ends because every child comes after its node).
    #[error("node {child} is numbered before its parent (children come after their node)")]
    ChildFirst {
        /// The child's index.
        child: usize,
    },
    /// A path longer than the construction ever builds.
    #[error("lies deeper than {MAX_DEPTH} tests, the most the tree construction builds")]
    TooDeep,
    /// `depth` differs from the longest root-to-leaf path.
    #[error("is {stated}, the longest root-to-leaf path has {actual} tests")]
    Depth {
        /// The stated depth.
        stated: usize,
        /// The longest path.
        actual: usize,
    },
    /// A scan leaf states a law (its law is that of x's region).
    #[error("a scan leaf takes the law of x's region and states none")]
    ScanLaw,
    /// A lattice leaf that is not a scan leaf, or whose lattice is not of
    /// the module's shape.
    #[error("a lattice leaf must be a scan leaf of {max} laws at most, with one list of non-empty terms per input, each of increasing positions in its laws")]
    LatticeShape {
        /// [`crate::tree::LATTICE_MAX_LAWS`].
        max: usize,
    },
    /// A leaf lists a region whose law is not the leaf's.
    #[error("region {region} has law {region_law}, the leaf has {leaf_law:?}")]
    LeafRegion {
        /// The region.
        region: usize,
        /// Its law.
        region_law: usize,
        /// The leaf's law.
        leaf_law: Option<usize>,
    },
    /// Solver seconds that are negative.
    #[error("{0} is negative")]
    Negative(f64),
    /// A sampling time that is not positive.
    #[error("{0} is not positive")]
    NotPositive(f64),
}

fn fail<T>(path: impl Into<String>, problem: LawProblem) -> Result<T, LawError> {
    Err(LawError {
        path: path.into(),
        problem,
    })
}

fn length(path: impl Into<String>, found: usize, expected: Option<usize>) -> Result<(), LawError> {
    match expected {
        None => fail(path, LawProblem::LengthOverflow),
        Some(e) if e != found => fail(path, LawProblem::Length { found, expected: e }),
        Some(_) => Ok(()),
    }
}

fn finite(path: &str, v: &[f64]) -> Result<(), LawError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(k) => fail(format!("{path}[{k}]"), LawProblem::NonFinite),
        None => Ok(()),
    }
}

fn index(
    path: impl Into<String>,
    index: usize,
    len: usize,
    table: &'static str,
) -> Result<(), LawError> {
    if index < len {
        Ok(())
    } else {
        fail(path, LawProblem::Index { index, len, table })
    }
}

fn dimension(path: &str, found: usize, max: usize) -> Result<(), LawError> {
    if (1..=max).contains(&found) {
        Ok(())
    } else {
        fail(path, LawProblem::Dimension { found, max })
    }
}

/// Checks every table of `law` (see the module documentation).
pub(super) fn validate(law: &ExplicitLaw) -> Result<(), LawError> {
    if law.format != LAW_FORMAT {
        return fail("format", LawProblem::Format { found: law.format });
    }
    let (n, m) = (law.n_x, law.n_u);
    dimension("n_x", n, MAX_LAW_STATES)?;
    dimension("n_u", m, MAX_LAW_OUTPUTS)?;
    for (key, v) in [("x_min", &law.x_min), ("x_max", &law.x_max)] {
        length(key, v.len(), Some(n))?;
        finite(key, v)?;
        if let Some(k) = v.iter().position(|x| x.abs() > MAX_BOX_MAGNITUDE) {
            return fail(format!("{key}[{k}]"), LawProblem::Magnitude { found: v[k] });
        }
    }
    if let Some(k) = (0..n).find(|&k| law.x_min[k] >= law.x_max[k]) {
        let (lo, hi) = (law.x_min[k], law.x_max[k]);
        return fail(format!("x_min[{k}]"), LawProblem::Unordered { lo, hi });
    }
    if let Some(k) = (0..n).find(|&k| !box_side_ok(law.x_min[k], law.x_max[k])) {
        let (lo, hi) = (law.x_min[k], law.x_max[k]);
        return fail(format!("x_min[{k}]"), LawProblem::Narrow { lo, hi });
    }
    for (r, region) in law.regions.iter().enumerate() {
        let p = format!("regions[{r}]");
        length(
            format!("{p}.a"),
            region.a.len(),
            region.b.len().checked_mul(n),
        )?;
        finite(&format!("{p}.a"), &region.a)?;
        finite(&format!("{p}.b"), &region.b)?;
        index(format!("{p}.law"), region.law, law.laws.len(), "laws")?;
        // The solver's interior point and box (optional in a law file).
        if !region.interior.is_empty() {
            length(format!("{p}.interior"), region.interior.len(), Some(n))?;
            finite(&format!("{p}.interior"), &region.interior)?;
        }
        finite(&format!("{p}.radius"), &[region.radius])?;
        if region.radius < 0.0 {
            return fail(format!("{p}.radius"), LawProblem::Negative(region.radius));
        }
        if let Some(b) = &region.bounds {
            length(format!("{p}.bounds.lo"), b.lo.len(), Some(n))?;
            length(format!("{p}.bounds.hi"), b.hi.len(), Some(n))?;
            finite(&format!("{p}.bounds.lo"), &b.lo)?;
            finite(&format!("{p}.bounds.hi"), &b.hi)?;
        }
    }
    for (k, h) in law.boundary.iter().enumerate() {
        let p = format!("boundary[{k}]");
        length(format!("{p}.a"), h.a.len(), Some(n))?;
        finite(&format!("{p}.a"), &h.a)?;
        finite(&format!("{p}.b"), &[h.b])?;
    }
    for (l, aff) in law.laws.iter().enumerate() {
        let p = format!("laws[{l}]");
        length(format!("{p}.f"), aff.f.len(), m.checked_mul(n))?;
        length(format!("{p}.g"), aff.g.len(), Some(m))?;
        finite(&format!("{p}.f"), &aff.f)?;
        finite(&format!("{p}.g"), &aff.g)?;
    }
    let s = &law.solve.seconds;
    if !s.is_finite() {
        return fail("solve.seconds", LawProblem::NonFinite);
    }
    if *s < 0.0 {
        return fail("solve.seconds", LawProblem::Negative(*s));
    }
    if let Some(facts) = &law.spec_facts {
        facts.validate(n, m)?;
    }
    validate_tree(law)
}

/// A lattice leaf's lattice: of a scan leaf, its laws in the law table
/// (at most [`crate::tree::LATTICE_MAX_LAWS`]), one term list per input,
/// each term non-empty and of increasing positions in the laws.
fn lattice_ok(
    p: &str,
    lat: &crate::tree::Lattice,
    scan: bool,
    law: &ExplicitLaw,
) -> Result<(), LawError> {
    let max = crate::tree::LATTICE_MAX_LAWS;
    let shaped = scan
        && (1..=max).contains(&lat.laws.len())
        && lat.terms.len() == law.n_u
        && lat.terms.iter().flatten().all(|t| {
            !t.is_empty()
                && t.windows(2).all(|w| w[0] < w[1])
                && t.iter().all(|&j| j < lat.laws.len())
        })
        && lat.terms.iter().all(|ts| !ts.is_empty());
    if !shaped {
        return fail(p.to_string(), LawProblem::LatticeShape { max });
    }
    for (i, &l) in lat.laws.iter().enumerate() {
        index(format!("{p}.laws[{i}]"), l, law.laws.len(), "laws")?;
    }
    Ok(())
}

/// The tree's tables and shape.
fn validate_tree(law: &ExplicitLaw) -> Result<(), LawError> {
    let t = &law.tree;
    let n = law.n_x;
    let planes = t.plane_count();
    length("tree.plane_a", t.plane_a.len(), planes.checked_mul(n))?;
    finite("tree.plane_a", &t.plane_a)?;
    finite("tree.plane_b", &t.plane_b)?;
    length(
        "tree.region_facets",
        t.region_facets.len(),
        Some(law.regions.len()),
    )?;
    let facets_ok = |path: &str, facets: &[FacetRef]| -> Result<(), LawError> {
        for (k, f) in facets.iter().enumerate() {
            index(format!("{path}[{k}].plane"), f.plane, planes, "planes")?;
        }
        Ok(())
    };
    for (r, facets) in t.region_facets.iter().enumerate() {
        facets_ok(&format!("tree.region_facets[{r}]"), facets)?;
    }
    let child_ok = |path: String, c: &Child| match c {
        Child::Node(i) => index(path, *i, t.nodes.len(), "nodes"),
        Child::Leaf(i) => index(path, *i, t.leaves.len(), "leaves"),
    };
    child_ok("tree.root".into(), &t.root)?;
    for (k, node) in t.nodes.iter().enumerate() {
        index(
            format!("tree.nodes[{k}].plane"),
            node.plane,
            planes,
            "planes",
        )?;
        child_ok(format!("tree.nodes[{k}].below"), &node.below)?;
        child_ok(format!("tree.nodes[{k}].above"), &node.above)?;
    }
    for (k, leaf) in t.leaves.iter().enumerate() {
        let p = format!("tree.leaves[{k}]");
        if let Some(l) = leaf.law {
            index(format!("{p}.law"), l, law.laws.len(), "laws")?;
            if leaf.scan {
                return fail(format!("{p}.law"), LawProblem::ScanLaw);
            }
        }
        if let Some(lat) = &leaf.lattice {
            lattice_ok(&format!("{p}.lattice"), lat, leaf.scan, law)?;
        }
        for (i, &r) in leaf.regions.iter().enumerate() {
            let rp = format!("{p}.regions[{i}]");
            index(rp.clone(), r, law.regions.len(), "regions")?;
            let region_law = law.regions[r].law;
            if !leaf.scan && Some(region_law) != leaf.law {
                return fail(
                    rp,
                    LawProblem::LeafRegion {
                        region: r,
                        region_law,
                        leaf_law: leaf.law,
                    },
                );
            }
        }
        facets_ok(&format!("{p}.guards"), &leaf.guards)?;
    }
    // Every node once from the root: a visited mark per node stops at the
    // first second visit, so the walk is linear even for a hostile file.
    let mut seen = vec![false; t.nodes.len()];
    let mut longest = 0;
    let mut stack = vec![(t.root, 0usize)];
    while let Some((child, tests)) = stack.pop() {
        match child {
            Child::Leaf(_) => longest = longest.max(tests),
            Child::Node(k) => {
                if seen[k] {
                    return fail(format!("tree.nodes[{k}]"), LawProblem::ReachedTwice);
                }
                seen[k] = true;
                if tests >= MAX_DEPTH {
                    return fail(format!("tree.nodes[{k}]"), LawProblem::TooDeep);
                }
                let node = &t.nodes[k];
                stack.push((node.above, tests + 1));
                stack.push((node.below, tests + 1));
            }
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return fail(format!("tree.nodes[{k}]"), LawProblem::Unreached);
    }
    for (k, node) in t.nodes.iter().enumerate() {
        for (side, c) in [("below", node.below), ("above", node.above)] {
            if let Child::Node(i) = c {
                if i <= k {
                    return fail(
                        format!("tree.nodes[{k}].{side}"),
                        LawProblem::ChildFirst { child: i },
                    );
                }
            }
        }
    }
    if t.depth != longest {
        return fail(
            "tree.depth",
            LawProblem::Depth {
                stated: t.depth,
                actual: longest,
            },
        );
    }
    Ok(())
}
