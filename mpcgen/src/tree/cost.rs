//! The cost model that the classified tree's refinement minimises on its
//! worst path ([`super::classify`]): the instructions of one `control()`
//! call on an in-order core, per part of the call, from the Cortex-M4F
//! disassembly of the emitted module (`f32`, six states; BENCHMARKS.md).
//! A dot product of `n` terms is `2n` (a load and a multiply-add each);
//! what surrounds it is counted apart, since in a lattice leaf's max-min
//! each term entry costs a comparison, a select and a bit search, half a
//! tree level, where [`super::Leaf::ops`] (the static bound, in float
//! operations) counts one comparison.

use super::Leaf;

/// A tree level beyond its dot product: the offset's load, the
/// comparison and its flags, the child's selection and load, and the
/// loop's test (13 of 25 instructions in six dimensions).
const LEVEL_EXTRA: usize = 13;

/// A law's evaluation beyond its dot product: its index, bounds check and
/// row addresses, the offset's load and add, and the value's store (12
/// of 24).
const LAW_EXTRA: usize = 12;

/// A lattice term entry: the next law's bit found and cleared, its value
/// loaded, compared and selected (12).
const TERM_ENTRY: usize = 12;

/// A lattice term: its mask's load and test, and the comparison and
/// select of its minimum with the maximum (8).
const TERM: usize = 8;

/// A slack (a guard or a scanned facet) beyond its dot product: the
/// facet's index and flip, the offset, the comparison (10).
const SLACK_EXTRA: usize = 10;

/// A scan's comparison of a region's smallest slack with the best (4).
const SCAN_COMPARE: usize = 4;

/// The walk of `depth` levels in `n` dimensions.
pub(crate) fn walk(depth: usize, n: usize) -> usize {
    depth * (2 * n + LEVEL_EXTRA)
}

/// The leaf's part of the call, for `n` states and `n_u` inputs;
/// `scanned` is the region facets a scan leaf tests.
pub(crate) fn leaf(leaf: &Leaf, n: usize, n_u: usize, scanned: usize) -> usize {
    let law = 2 * n + LAW_EXTRA;
    let apply = match &leaf.lattice {
        Some(lat) => {
            n_u * lat.laws.len() * law + lat.term_entries() * TERM_ENTRY + lat.term_count() * TERM
        }
        None => n_u * law,
    };
    let compared = if leaf.scans() {
        leaf.regions.len() * SCAN_COMPARE
    } else {
        0
    };
    (leaf.guards.len() + scanned) * (2 * n + SLACK_EXTRA) + compared + apply
}
