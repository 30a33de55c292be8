//! Checks of `mpcgen::coverage::leaf_points` against computations of its
//! own: the walks of a tree counted here, each state tested on its walk's
//! planes in `f64`, and its answer from the `f64` reference evaluation.

use std::collections::{HashMap, HashSet};

use mpcgen::coverage::LeafPoints;
use mpcgen::ir::{ExplicitLaw, FloatKind};
use mpcgen::tree::Child;

/// A state's side of a plane in `f64` against the emitted walk's in the
/// law's float type: an `f32` dot product of a few O(1) terms rounds by
/// ~1e-6 at most.
pub const WALK_TOL: f64 = 1e-5;

/// Every walk of `law`'s tree from the root: its leaf and its tests
/// (plane, whether the walk goes below it).
pub fn walks(law: &ExplicitLaw) -> Vec<(usize, Vec<(usize, bool)>)> {
    let mut out = Vec::new();
    let mut stack = vec![(law.tree.root, Vec::new())];
    while let Some((child, path)) = stack.pop() {
        match child {
            Child::Leaf(l) => out.push((l, path)),
            Child::Node(k) => {
                let node = &law.tree.nodes[k];
                let mut above = path.clone();
                above.push((node.plane, false));
                let mut below = path;
                below.push((node.plane, true));
                stack.push((node.above, above));
                stack.push((node.below, below));
            }
        }
    }
    out
}

/// The Chebyshev LPs `leaf_points` solves for `law` when each first try
/// succeeds: one a walk, one per region of a scan leaf's walk.
pub fn lps(law: &ExplicitLaw) -> usize {
    walks(law)
        .iter()
        .map(|(l, _)| {
            let leaf = &law.tree.leaves[*l];
            if leaf.scans() {
                leaf.regions.len()
            } else {
                1
            }
        })
        .sum()
}

/// Whether `x` is a value of the float type.
fn representable(float: FloatKind, x: &[f64]) -> bool {
    x.iter().all(|v| match float {
        FloatKind::F32 => f64::from(*v as f32) == *v,
        FloatKind::F64 => true,
    })
}

/// What must hold of `cover` for `law`: the walks are this module's count,
/// none is missed, each is covered or flat, and every state is a value of
/// the float type, reaches its leaf (the emitted walk, and here in `f64`
/// within [`WALK_TOL`]) and is feasible in one of the leaf's regions (for
/// an `f32` law: feasible, and within [`WALK_TOL`] of one of them), or
/// infeasible for a leaf outside the feasible set. The first violation.
pub fn check(law: &ExplicitLaw, cover: &LeafPoints) -> Result<(), String> {
    let all = walks(law);
    if cover.walks != all.len() {
        return Err(format!("{} walks, counted {}", cover.walks, all.len()));
    }
    if !cover.missed.is_empty() {
        return Err(format!("walks without a state: {:?}", cover.missed));
    }
    if cover.covered() + cover.flat.len() != all.len() || cover.points.len() != cover.leaf_of.len()
    {
        return Err(format!("inconsistent counts: {cover:?}"));
    }
    let n = law.n_x;
    let mut walks_to: HashMap<usize, Vec<&[(usize, bool)]>> = HashMap::new();
    for (leaf, path) in &all {
        walks_to.entry(*leaf).or_default().push(path);
    }
    for (x, &leaf) in cover.points.iter().zip(&cover.leaf_of) {
        if !representable(law.float, x) {
            return Err(format!("{x:?} is not a {:?} value", law.float));
        }
        if law.emitted_leaf(x) != Some(leaf) {
            return Err(format!("{x:?} does not reach leaf {leaf}"));
        }
        let on_walk = walks_to.get(&leaf).is_some_and(|paths| {
            paths.iter().any(|path| {
                path.iter().all(|&(p, below)| {
                    let a = &law.tree.plane_a[p * n..(p + 1) * n];
                    let d: f64 = a.iter().zip(x).map(|(a, x)| a * x).sum();
                    let b = law.tree.plane_b[p];
                    if below {
                        d <= b + WALK_TOL
                    } else {
                        d >= b - WALK_TOL
                    }
                })
            })
        });
        if !on_walk {
            return Err(format!("{x:?} is on no walk to leaf {leaf} in f64"));
        }
        let regions = &law.tree.leaves[leaf].regions;
        let e = law.evaluate(x);
        // Within WALK_TOL of region r in f64 (each row's slack over its
        // normal's length).
        let near = |r: usize| {
            law.regions.get(r).is_some_and(|reg| {
                reg.b.iter().enumerate().all(|(i, b)| {
                    let a = &reg.a[i * n..(i + 1) * n];
                    let d: f64 = a.iter().zip(x).map(|(a, x)| a * x).sum();
                    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
                    b - d >= -WALK_TOL * norm
                })
            })
        };
        match (regions.is_empty(), e.feasible, e.region) {
            (true, false, _) => {}
            (false, true, Some(r)) if regions.contains(&r) => {}
            // An f32 state is the leaf's region's state rounded to f32: the
            // f64 walk may take it to a neighbour within the round-off.
            (false, true, _) if law.float == FloatKind::F32 && regions.iter().any(|&r| near(r)) => {
            }
            _ => return Err(format!("{x:?} of leaf {leaf} (regions {regions:?}): {e:?}")),
        }
    }
    let covered: HashSet<usize> = cover.leaf_of.iter().chain(&cover.flat).copied().collect();
    for (leaf, _) in &all {
        if !covered.contains(leaf) {
            return Err(format!("leaf {leaf} has no state and no flat walk"));
        }
    }
    Ok(())
}
