//! States that reach every leaf of a law's search tree.
//!
//! A leaf's cell is the region box cut by the tests on the way to it (`a·x
//! <= b` below a node, `a·x >= b` above). For every leaf this finds a state
//! of its cell, rounded to the law's float type, that the emitted walk from
//! the root takes to that leaf ([`ExplicitLaw::emitted_leaf`]): for a leaf
//! with regions a state of one of them (so that `control()` does the whole
//! call: guards, law or lattice, clamp); for a scan leaf one state per
//! region (the scan's cost depends on which region x is in); for a leaf
//! outside the feasible set a state of the cell. The centre of the largest
//! ball in the cell (and the region) is taken: the state farthest from
//! every test, so that rounding it keeps it on its path.
//!
//! A leaf may be reached on several walks (the tree shares leaves): each
//! walk gets its states. A walk whose cell is flat (its largest ball, with
//! each of its leaf's regions, below [`flat_below`]: thinner than the
//! tables know their planes) is taken by no state but for round-off, and
//! is counted, not covered.
//!
//! A cost measurement over these states (`scripts/firmware-check.sh` runs
//! them on the Cortex-M4F) has then run every leaf's own code on every walk
//! from the root that a state can take. A module with a grid starts a
//! state's walk at its cell's subtree instead: a subset of the root walk's
//! tests, in the same order, to the same leaf or to one that stands for it
//! on the cell (the same input: `emit::answer`); the walks from every cell
//! are not enumerated here (most of them are flat with their leaf's
//! regions: 61,194 walks from coupled_masses' 2,310 cells, 7,867 with a
//! state).

use crate::error::SolveError;
use crate::geometry::{chebyshev, Row};
use crate::ir::ExplicitLaw;
use crate::spec::FloatKind;
use crate::tree::planes::{box_scale, HYPERPLANE_DEDUP_TOL};
use crate::tree::Child;

/// Where an `f32` module's cells blur, relative to the box scale: its
/// planes and states are rounded to `f32` (unit round-off 6e-8), and a dot
/// product of a few terms adds a few such errors; 1e-6 is above that for
/// up to about ten states.
pub const F32_CELL_BLUR: f64 = 1e-6;

/// The largest ball below which a cell is flat for `law`: the plane table
/// knows a region's facet within [`HYPERPLANE_DEDUP_TOL`] of the box scale
/// ([`box_scale`]), so a thinner cell may lie outside the regions it is
/// meant to cut; an `f32` module blurs its cells by [`F32_CELL_BLUR`] of
/// that scale.
pub fn flat_below(law: &ExplicitLaw) -> f64 {
    let scale = box_scale(&law.region());
    let tol = match law.float {
        FloatKind::F32 => HYPERPLANE_DEDUP_TOL.max(F32_CELL_BLUR),
        FloatKind::F64 => HYPERPLANE_DEDUP_TOL,
    };
    tol * scale
}

/// The states of [`leaf_points`] and what they cover.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LeafPoints {
    /// The states, walk by walk in depth-first order from the root (below
    /// before above), each exactly representable in the law's float type.
    pub points: Vec<Vec<f64>>,
    /// For each state, the leaf it reaches.
    pub leaf_of: Vec<usize>,
    /// Walks from the root to a leaf (root-to-leaf paths of the tree).
    pub walks: usize,
    /// Walks whose cell is flat (module docs), by their leaf.
    pub flat: Vec<usize>,
    /// Walks with a full-dimensional cell but no state: none of the ball
    /// centres, rounded to the float type, takes the walk. By their leaf.
    pub missed: Vec<usize>,
    /// Chebyshev LPs solved.
    pub lps: usize,
}

impl LeafPoints {
    /// Walks with at least one state.
    pub fn covered(&self) -> usize {
        self.walks - self.flat.len() - self.missed.len()
    }

    /// Distinct leaves with at least one state.
    pub fn leaves(&self) -> usize {
        let mut leaves = self.leaf_of.clone();
        leaves.sort_unstable();
        leaves.dedup();
        leaves.len()
    }
}

/// A state in every leaf of `law`'s tree (module docs): the LPs run on
/// Clarabel; an LP failure is returned.
pub fn leaf_points(law: &ExplicitLaw) -> Result<LeafPoints, SolveError> {
    leaf_points_within(law, None)
}

/// [`leaf_points`] held to a deadline: [`SolveError::TimeLimit`] once it has
/// passed, read at every walk (one to a few LPs: milliseconds at most).
pub fn leaf_points_within(
    law: &ExplicitLaw,
    deadline: crate::verify::Deadline,
) -> Result<LeafPoints, SolveError> {
    let n = law.n_x;
    let tree = &law.tree;
    let region = law.region();
    let flat = flat_below(law);
    let mut backend = crate::qp::default_backend();
    let mut out = LeafPoints::default();
    // Depth first, below pushed last so that it is taken first.
    let mut stack: Vec<(Child, Vec<Row>)> = vec![(tree.root, Vec::new())];
    while let Some((child, path)) = stack.pop() {
        crate::verify::check_deadline(deadline, law.regions.len())?;
        let leaf_index = match child {
            Child::Node(k) => {
                let Some(node) = tree.nodes.get(k) else {
                    continue;
                };
                let a = plane(law, node.plane);
                let b = tree.plane_b.get(node.plane).copied().unwrap_or(0.0);
                let mut above = path.clone();
                above.push(unit_row(a.iter().map(|v| -v).collect(), -b));
                let mut below = path;
                below.push(unit_row(a.to_vec(), b));
                stack.push((node.above, above));
                stack.push((node.below, below));
                continue;
            }
            Child::Leaf(l) => l,
        };
        let Some(leaf) = tree.leaves.get(leaf_index) else {
            continue;
        };
        out.walks += 1;
        // The leaf's targets: every region of a scan leaf, else the first
        // region whose ball reaches the leaf, else (no regions) the cell.
        let targets: Vec<Option<usize>> = if leaf.regions.is_empty() {
            vec![None]
        } else {
            leaf.regions.iter().map(|r| Some(*r)).collect()
        };
        let mut found = false;
        let mut widest = 0.0_f64;
        for target in targets {
            let mut rows = path.clone();
            if let Some(r) = target.and_then(|r| law.regions.get(r)) {
                for (i, b) in r.b.iter().enumerate() {
                    rows.push(unit_row(r.a[i * n..(i + 1) * n].to_vec(), *b));
                }
            }
            let Some((centre, radius)) = chebyshev(&mut backend, &rows, &region, &mut out.lps)?
            else {
                continue;
            };
            widest = widest.max(radius);
            // The walk below decides: a flat cell's centre may still reach it.
            let x = rounded(law.float, &centre);
            if law.emitted_leaf(&x) != Some(leaf_index) {
                continue;
            }
            if let Some(r) = target {
                // In the region as the emitted module sees it: feasible, and
                // for a scan leaf the region whose law it applies.
                let e = law.evaluate_emitted(&x);
                if !e.feasible || (leaf.scans() && e.region != Some(r)) {
                    continue;
                }
            }
            out.points.push(x);
            out.leaf_of.push(leaf_index);
            found = true;
            if !leaf.scans() {
                break;
            }
        }
        if !found {
            if widest < flat {
                out.flat.push(leaf_index);
            } else {
                out.missed.push(leaf_index);
            }
        }
    }
    Ok(out)
}

/// Row `p` of the law's plane table (empty for a bad index: the law file
/// check rejects those).
fn plane(law: &ExplicitLaw, p: usize) -> &[f64] {
    let n = law.n_x;
    law.tree.plane_a.get(p * n..(p + 1) * n).unwrap_or(&[])
}

/// `a·x <= b` with `a` scaled to unit length (the Chebyshev LP's radius is
/// a distance only for unit normals).
fn unit_row(a: Vec<f64>, b: f64) -> Row {
    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    let s = if norm > 0.0 { 1.0 / norm } else { 1.0 };
    Row {
        a: a.iter().map(|v| v * s).collect(),
        b: b * s,
        labels: Vec::new(),
    }
}

/// `x` rounded to the float type, as the module's caller rounds it.
fn rounded(float: FloatKind, x: &[f64]) -> Vec<f64> {
    match float {
        FloatKind::F32 => x.iter().map(|v| f64::from(*v as f32)).collect(),
        FloatKind::F64 => x.to_vec(),
    }
}
