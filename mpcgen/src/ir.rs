//! The explicit law: the flat intermediate representation between the solver
//! and everything after it (emitter, `eval`, `verify`, `inspect`, `plot`).
//!
//! It is what `NAME.law.json` holds. Plain `Vec<f64>` tables, row-major, no
//! nalgebra or clarabel types, so the emitter can be tested and changed alone
//! and `evaluate` runs the very tables the firmware runs.

use serde::{Deserialize, Serialize};

use crate::partition::{AffineLaw, Halfspace, Partition, SolveStats};
use crate::tree::{RegionInput, SearchTree};
use walk::Real;

mod bound;
mod check;
mod facts;
pub(crate) mod walk;

pub use bound::RoundoffBound;
pub use check::{LawError, LawProblem, MAX_LAW_OUTPUTS, MAX_LAW_STATES};
pub use facts::SpecFacts;
// The controller and scalar kinds are a spec's choices, defined in `spec`;
// a law records them, so its module names them too.
pub use crate::spec::{ControllerKind, FloatKind};

/// Version of the law JSON layout.
pub const LAW_FORMAT: u32 = 1;

/// Largest magnitude of a region box coordinate, in a spec's `region` and
/// in a law file. The solver's absolute tolerances ([`crate::tol`]) assume
/// a box of O(1)-O(10), so a coordinate beyond 1e9 is a unit mistake; the
/// bound also keeps every product of a coordinate with a unit normal or a
/// law gain far from overflow, and the plot's axis ranges within what
/// `plotters` can lay out (it loops on ranges near ±1e308).
pub const MAX_BOX_MAGNITUDE: f64 = 1e9;

/// Narrowest side of a region box, relative to `max(1, |x_min|, |x_max|)`
/// of that side: `f32` resolves 1.2e-7 of a magnitude, so a side this wide
/// keeps several floats between its ends in either scalar type (a side that
/// rounds to nothing, or to a subnormal, would make the emitted grid's
/// scale `cells / width` infinite), and the solver's absolute tolerances
/// (1e-9, [`crate::tol`]) stay small against it.
pub const MIN_BOX_WIDTH_REL: f64 = 1e-6;

/// Whether the box side `[lo, hi]` is wide enough ([`MIN_BOX_WIDTH_REL`]).
pub fn box_side_ok(lo: f64, hi: f64) -> bool {
    hi - lo >= MIN_BOX_WIDTH_REL * lo.abs().max(hi.abs()).max(1.0)
}

/// Where a law came from: enough to name it in an emitted header.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The spec's `name`.
    pub name: String,
    /// The spec file as given on the command line.
    pub spec_file: String,
    /// SHA-256 of the spec file bytes, lowercase hex.
    pub spec_hash: String,
    /// `mpcgen` version that produced the law.
    pub tool_version: String,
}

/// One critical region in the law tables: `{x : A x <= b}` inside the box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionEntry {
    /// `A`, `rows × n_x`, row-major (unit-norm rows).
    pub a: Vec<f64>,
    /// `b`, `rows`.
    pub b: Vec<f64>,
    /// Index into [`ExplicitLaw::laws`].
    pub law: usize,
    /// A point inside the region (the solver's inscribed-ball centre).
    #[serde(default)]
    pub interior: Vec<f64>,
    /// The radius of a ball about `interior` inside the region.
    #[serde(default)]
    pub radius: f64,
    /// The region's bounding box, when the solver knew it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<crate::partition::RegionBounds>,
}

/// The result of evaluating the law at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// False outside the box, outside the feasible set, or for non-finite input.
    pub feasible: bool,
    /// `u_0*(x)` when feasible.
    pub u: Option<Vec<f64>>,
    /// Index of the critical region when feasible.
    pub region: Option<usize>,
}

/// Why a point has no control value (`mpcgen eval`'s `"reason"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Infeasibility {
    /// The point lies outside the region box (or has the wrong length).
    OutsideBox,
    /// Inside the box, but the MPC problem has no solution there.
    Infeasible,
    /// The point has a NaN or infinite coordinate.
    NonFinite,
}

/// The explicit law of one spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitLaw {
    /// [`LAW_FORMAT`].
    pub format: u32,
    /// Spec name, file, hash and tool version.
    pub provenance: Provenance,
    /// Controller kind.
    pub controller: ControllerKind,
    /// Scalar type for emission.
    pub float: FloatKind,
    /// State (parameter) dimension.
    pub n_x: usize,
    /// Input (output) dimension.
    pub n_u: usize,
    /// Region box, lower corner.
    pub x_min: Vec<f64>,
    /// Region box, upper corner.
    pub x_max: Vec<f64>,
    /// Critical regions, in the solver's order.
    pub regions: Vec<RegionEntry>,
    /// Unique affine laws (regions with equal laws share one entry).
    pub laws: Vec<AffineLaw>,
    /// Proved valid inequalities of the feasible set (the partition's
    /// [`Partition::boundary`]), from which the tree's guards are taken.
    #[serde(default)]
    pub boundary: Vec<Halfspace>,
    /// Solver counters.
    pub solve: SolveStats,
    /// The point-location tree that the emitted code walks.
    pub tree: SearchTree,
    /// What the module carries from its spec (input bounds, sampling time,
    /// model, DLQR gain); absent for a law built from a partition alone.
    /// The outputs of [`ExplicitLaw::evaluate`] and
    /// [`ExplicitLaw::evaluate_emitted`] are clamped to its input bounds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec_facts: Option<SpecFacts>,
    /// Bytes the emitted tables may grow to with a grid in front of the
    /// tree (the spec's `codegen.table_bytes`); absent: the region table's
    /// bytes (`crate::emit::plan`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_budget: Option<usize>,
}

/// The regions as the tree construction reads them.
pub fn tree_inputs(regions: &[RegionEntry]) -> Vec<RegionInput<'_>> {
    regions
        .iter()
        .map(|r| RegionInput {
            a: &r.a,
            b: &r.b,
            law: r.law,
            interior: &r.interior,
            radius: r.radius,
            bounds: r.bounds.as_ref(),
        })
        .collect()
}

/// The region table of a partition and its unique laws: regions whose
/// laws are equal to [`LAW_DEDUP_TOL`] share one entry.
pub fn region_table(partition: &Partition) -> (Vec<RegionEntry>, Vec<AffineLaw>) {
    let never = crate::deadline::Latch::new(None);
    region_table_within(partition, &never).unwrap_or_default()
}

/// Regions between two reads of the deadline in [`region_table_within`]:
/// a region's law comparisons take about a microsecond on large
/// partitions, so the clock is read every few hundred microseconds.
pub const REGIONS_PER_DEADLINE_READ: usize = 256;

/// [`region_table`] held to `deadline`: None once it has passed (read every
/// [`REGIONS_PER_DEADLINE_READ`] regions).
pub fn region_table_within(
    partition: &Partition,
    deadline: &crate::deadline::Latch,
) -> Option<(Vec<RegionEntry>, Vec<AffineLaw>)> {
    let mut laws: Vec<AffineLaw> = Vec::new();
    let mut regions = Vec::with_capacity(partition.regions.len());
    let reach: Vec<f64> = partition
        .region
        .lo
        .iter()
        .zip(&partition.region.hi)
        .map(|(l, h)| l.abs().max(h.abs()))
        .collect();
    // The laws by their first offset: an equal law's lies within
    // `first_offset_window` of it, so only those are compared (the first
    // equal law by index wins, as in a scan of the table).
    let mut by_offset: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (k, r) in partition.regions.iter().enumerate() {
        if k % REGIONS_PER_DEADLINE_READ == 0 && deadline.passed() {
            return None;
        }
        let g0 = r.law.g.first().copied().unwrap_or(0.0);
        let w = first_offset_window(g0);
        let found = by_offset
            .range((g0 - w).to_key()..=(g0 + w).to_key())
            .flat_map(|(_, ids)| ids.iter().copied())
            .filter(|&i| laws_equal(&laws[i], &r.law, &reach))
            .min();
        let idx = match found {
            Some(i) => i,
            None => {
                laws.push(r.law.clone());
                by_offset
                    .entry(g0.to_key())
                    .or_default()
                    .push(laws.len() - 1);
                laws.len() - 1
            }
        };
        let mut a = Vec::new();
        let mut b = Vec::new();
        for h in &r.halfspaces {
            a.extend_from_slice(&h.a);
            b.push(h.b);
        }
        regions.push(RegionEntry {
            a,
            b,
            law: idx,
            interior: r.interior_point.clone(),
            radius: r.inscribed_radius,
            bounds: r.bounds.clone(),
        });
    }
    Some((regions, laws))
}

/// Two laws are the same law when, for every output, the largest
/// difference of their values over the region box
/// (`|Δg_i| + Σ_j |ΔF_ij| max(|x_min_j|, |x_max_j|)`) is at most this times
/// `max(1, |g_i|)`: the solver computes each region's law from its own KKT
/// system, so equal laws differ by round-off (~1e-12), and a merge moves
/// the output by at most this, far inside the verification tolerance
/// ([`crate::verify::LAW_TOL_REL`]) however steep the gains.
pub const LAW_DEDUP_TOL: f64 = 1e-9;

impl ExplicitLaw {
    /// The law of `partition` with its point-location `tree` (built over
    /// `regions` by [`crate::tree::build_tree`]), as the pipeline assembles
    /// it: `regions` and `laws` from [`region_table`].
    pub fn new(
        provenance: Provenance,
        controller: ControllerKind,
        float: FloatKind,
        partition: &Partition,
        (regions, laws): (Vec<RegionEntry>, Vec<AffineLaw>),
        tree: SearchTree,
    ) -> Self {
        ExplicitLaw {
            format: LAW_FORMAT,
            provenance,
            controller,
            float,
            n_x: partition.n_theta,
            n_u: partition.n_out,
            x_min: partition.region.lo.clone(),
            x_max: partition.region.hi.clone(),
            regions,
            laws,
            boundary: partition.boundary.clone(),
            solve: partition.stats.clone(),
            tree,
            spec_facts: None,
            table_budget: None,
        }
    }

    /// Checks the dimensions, every index and float of the tables and the
    /// shape of the tree (a law read from JSON may be anything), so that
    /// evaluation, inspection, plotting and emission cannot fail or loop;
    /// the first problem found, with its JSON path (module `check`).
    pub fn validate(&self) -> Result<(), LawError> {
        check::validate(self)
    }

    /// The region box, `x_min ≤ x ≤ x_max`.
    pub fn region(&self) -> crate::geometry::Bounds {
        crate::geometry::Bounds {
            lo: self.x_min.clone(),
            hi: self.x_max.clone(),
        }
    }

    /// Whether `x` is finite, of the right length and inside the box.
    pub fn in_box(&self, x: &[f64]) -> bool {
        x.len() == self.n_x
            && x.iter()
                .zip(self.x_min.iter().zip(&self.x_max))
                .all(|(v, (lo, hi))| v.is_finite() && *v >= *lo && *v <= *hi)
    }

    /// Reference evaluation of the law at `x`: the tree walk of the emitted
    /// code, in `f64` on the exact tables (what `mpcgen eval` prints).
    pub fn evaluate(&self, x: &[f64]) -> Evaluation {
        walk::evaluate::<f64>(self, x)
    }

    /// What the emitted module computes at `x`: the same walk with `x`, the
    /// tables and every operation rounded to the law's float type. For
    /// `f64` this equals [`ExplicitLaw::evaluate`].
    pub fn evaluate_emitted(&self, x: &[f64]) -> Evaluation {
        match self.float {
            FloatKind::F32 => walk::evaluate::<f32>(self, x),
            FloatKind::F64 => walk::evaluate::<f64>(self, x),
        }
    }

    /// The leaf of the tree that the emitted module's walk from the root
    /// takes `x` to (x and the planes rounded to the law's float type, as
    /// [`ExplicitLaw::evaluate_emitted`]); `None` outside the box.
    pub fn emitted_leaf(&self, x: &[f64]) -> Option<usize> {
        match self.float {
            FloatKind::F32 => walk::leaf::<f32>(self, x),
            FloatKind::F64 => walk::leaf::<f64>(self, x),
        }
    }

    /// Why [`ExplicitLaw::evaluate`] (with `emitted`,
    /// [`ExplicitLaw::evaluate_emitted`]) has no value at `x`; `None` when
    /// it has one. A non-finite coordinate of `x` comes first, then the
    /// box test in the evaluation's own arithmetic, then infeasibility.
    pub fn infeasibility(&self, x: &[f64], emitted: bool) -> Option<Infeasibility> {
        let (found, inside) = match (emitted, self.float) {
            (true, FloatKind::F32) => (
                walk::evaluate::<f32>(self, x).feasible,
                walk::in_box::<f32>(self, x),
            ),
            _ => (
                walk::evaluate::<f64>(self, x).feasible,
                walk::in_box::<f64>(self, x),
            ),
        };
        if found {
            None
        } else if x.iter().any(|v| !v.is_finite()) {
            Some(Infeasibility::NonFinite)
        } else if !inside {
            Some(Infeasibility::OutsideBox)
        } else {
            Some(Infeasibility::Infeasible)
        }
    }

    /// Evaluation by a linear scan of the region table (first region that
    /// contains `x` within [`crate::tol::POINT_IN_REGION`]): the partition
    /// layer, independent of the tree.
    pub fn evaluate_scan(&self, x: &[f64]) -> Evaluation {
        let none = Evaluation {
            feasible: false,
            u: None,
            region: None,
        };
        if !self.in_box(x) {
            return none;
        }
        let n = self.n_x;
        for (k, r) in self.regions.iter().enumerate() {
            let inside = r.b.iter().enumerate().all(|(i, b)| {
                let ax: f64 = (0..n).map(|j| r.a[i * n + j] * x[j]).sum();
                ax <= b + crate::tol::POINT_IN_REGION
            });
            if inside {
                return Evaluation {
                    feasible: true,
                    u: Some(self.laws[r.law].apply(x)),
                    region: Some(k),
                };
            }
        }
        none
    }
}

/// How far the first offset of a law equal to one with first offset `g0`
/// can lie ([`laws_equal`]: |Δg| ≤ tol·max(1, |g|, |g'|) gives
/// |Δg| ≤ tol·(1 + |g|)/(1 − tol)), with room to spare.
fn first_offset_window(g0: f64) -> f64 {
    2.0 * LAW_DEDUP_TOL * (1.0 + g0.abs())
}

fn laws_equal(p: &AffineLaw, q: &AffineLaw, reach: &[f64]) -> bool {
    let n = reach.len();
    p.f.len() == q.f.len()
        && p.g.len() == q.g.len()
        && p.f.len() == p.g.len() * n
        && (0..p.g.len()).all(|i| {
            let row = i * n..(i + 1) * n;
            let df: f64 = p.f[row.clone()]
                .iter()
                .zip(&q.f[row])
                .zip(reach)
                .map(|((a, b), r)| (a - b).abs() * r)
                .sum();
            let d = (p.g[i] - q.g[i]).abs() + df;
            d <= LAW_DEDUP_TOL * p.g[i].abs().max(q.g[i].abs()).max(1.0)
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Bounds;
    use crate::partition::CriticalRegion;
    use rand::{Rng, SeedableRng};

    /// The region table's law indices are those of a scan of the growing
    /// law table (the first equal law wins), on seeded laws of offsets from
    /// -1e6 to 1e6 (zero and its sign included), with near-copies within
    /// and just beyond the merge tolerance and laws that share an offset
    /// but not their gains.
    #[test]
    fn law_sharing_is_that_of_a_scan() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (n, n_out) = (3, 2);
        let region = Bounds {
            lo: vec![-2.0; n],
            hi: vec![1.0; n],
        };
        let mut laws: Vec<AffineLaw> = Vec::new();
        for _ in 0..600 {
            let law = match (laws.len(), rng.random_range(0..4)) {
                (0, _) | (_, 0) => {
                    let scale = 10f64.powi(rng.random_range(-3..=6));
                    let mut g: Vec<f64> = (0..n_out)
                        .map(|_| rng.random_range(-scale..scale))
                        .collect();
                    if rng.random_range(0..8) == 0 {
                        g[0] = if rng.random() { 0.0 } else { -0.0 };
                    }
                    AffineLaw {
                        f: (0..n * n_out)
                            .map(|_| rng.random_range(-5.0..5.0))
                            .collect(),
                        g,
                    }
                }
                (k, kind) => {
                    let mut law = laws[rng.random_range(0..k)].clone();
                    // 1: a near-copy within the tolerance; 2: beyond it; 3:
                    // the same offsets, other gains.
                    let rel = match kind {
                        1 => 1e-11,
                        2 => 1e-7,
                        _ => 0.0,
                    };
                    for g in &mut law.g {
                        *g += rel * g.abs().max(1.0) * rng.random_range(-1.0..1.0);
                    }
                    if kind == 3 {
                        law.f[0] += 1.0;
                    }
                    law
                }
            };
            laws.push(law);
        }
        let partition = Partition {
            n_theta: n,
            n_out,
            region: region.clone(),
            regions: laws
                .iter()
                .map(|law| CriticalRegion {
                    active_set: Vec::new(),
                    halfspaces: Vec::new(),
                    law: law.clone(),
                    interior_point: vec![0.0; n],
                    inscribed_radius: 0.1,
                    bounds: None,
                })
                .collect(),
            boundary: Vec::new(),
            stats: SolveStats::default(),
        };
        let (entries, table) = region_table(&partition);
        let reach = [2.0; 3];
        let mut scan: Vec<AffineLaw> = Vec::new();
        let mut merged = 0;
        for (entry, law) in entries.iter().zip(&laws) {
            let idx = match scan.iter().position(|l| laws_equal(l, law, &reach)) {
                Some(i) => {
                    merged += 1;
                    i
                }
                None => {
                    scan.push(law.clone());
                    scan.len() - 1
                }
            };
            assert_eq!(entry.law, idx);
        }
        assert_eq!(table, scan);
        assert!(
            merged > 50 && table.len() > 200,
            "{merged} merged, {} laws",
            table.len()
        );
    }
}
