//! Every numerical tolerance of the solver, named, with the reason for its value.
//!
//! The problems are scaled so that halfspace normals have unit length and the
//! region box is O(1)-O(10); absolute tolerances below are in those units.

/// A point is inside a region when every slack is at least `-POINT_IN_REGION`:
/// regions are closed and neighbours share facets computed from different
/// KKT systems, so a point on a facet may be off by round-off (~1e-12) on
/// both sides; 1e-9 absorbs that while staying far below any region size
/// that the full-dimensionality test accepts.
pub const POINT_IN_REGION: f64 = 1e-9;
