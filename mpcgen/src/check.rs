//! The check that every built law passes before anything is written: the
//! search tree and the emitted arithmetic against the partition they were
//! built from.
//!
//! At the interior point of every region, and at a seeded sample of the
//! box, the law's tree walk ([`ExplicitLaw::evaluate`], the firmware's
//! path in `f64`) and the emitted arithmetic in the law's float type
//! ([`ExplicitLaw::evaluate_emitted`]) must give the partition's answer:
//!
//! * where a region holds the point, that region's law (to the
//!   verification tolerance, plus the emitted round-off bound for the
//!   emitted layer), and not "infeasible" (except, for the emitted layer,
//!   within its round-off distance of the feasible set's boundary, where
//!   the rounded state may lie outside), or the law of a neighbour when
//!   the point lies within [`crate::tree::sliver_width`] of both regions:
//!   a tree leaves a part of a region thinner than that to its neighbour
//!   (a region may be thinner still: the solver keeps regions down to
//!   [`crate::geometry::FULL_DIM_REL`] of the box, and steep laws across
//!   such a sliver may differ by more than the tolerance), and the
//!   neighbour's law is the optimum of a state within that width;
//! * where no region holds it, "infeasible", unless the point is feasible
//!   after all (an exact QP decides: the tree may cover a sliver that the
//!   regions leave between them, with the neighbour's law) or lies within
//!   the verification margin of the feasible set.
//!
//! The first disagreement names the point and the region, and the build
//! stops with exit code 1 and nothing written. The sample is small
//! ([`CHECK_SAMPLES`]): the check costs a fraction of the build, and the
//! thorough comparison with the online solve is `mpcgen verify`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::{Error, SolveError};
use crate::explore::kkt::LeastDistance;
use crate::ir::{Evaluation, ExplicitLaw};
use crate::partition::Partition;
use crate::pipeline::Problem;
use crate::qp::active_set::{Ldp, LeastDistanceRows};
use crate::verify::{self, BOUNDARY_MARGIN, LAW_TOL_REL};

/// Seeded points of the box compared besides every region's interior
/// point: enough to meet every leaf of a law of a few hundred leaves many
/// times, few enough that the check stays a small part of the build (the
/// thorough sampling is `mpcgen verify`).
pub const CHECK_SAMPLES: usize = 1000;

/// Seed of the check's sample (fixed: the same law always gets the same
/// check).
const CHECK_SEED: u64 = 0x0063_6865_636b;

/// What the check compared.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CheckReport {
    /// Region interior points compared.
    pub interior_points: usize,
    /// Sample points compared.
    pub samples: usize,
    /// Sample points that no region holds and an exact QP found feasible
    /// (covered by the tree with a neighbour's law).
    pub covered_gaps: usize,
    /// Comparisons where the tree gave, within
    /// [`crate::tree::sliver_width`] of a region's boundary, the law of a
    /// neighbour that holds x to that width (a sliver the tree leaves to
    /// the neighbour).
    pub slivers: usize,
}

/// Compares the law with its partition (module docs). `Err` is an
/// [`Error::Verification`] naming the first disagreement.
pub fn check_law(
    problem: &Problem,
    partition: &Partition,
    law: &ExplicitLaw,
) -> Result<CheckReport, Error> {
    check_law_within(problem, partition, law, None)
}

/// [`check_law`] held to a deadline: `Some((instant, limit))` stops with
/// [`SolveError::TimeLimit`] (`limit` seconds, for the message) once the
/// instant has passed, read at every point.
pub fn check_law_within(
    problem: &Problem,
    partition: &Partition,
    law: &ExplicitLaw,
    deadline: crate::verify::Deadline,
) -> Result<CheckReport, Error> {
    let out_of_time = || -> Result<(), Error> {
        match deadline {
            Some((at, limit)) if std::time::Instant::now() > at => Err(Error::Solve {
                file: problem.spec.file.clone(),
                source: SolveError::TimeLimit {
                    seconds: limit,
                    regions: partition.regions.len(),
                },
            }),
            _ => Ok(()),
        }
    };
    let name = &law.provenance.name;
    let scale = verify::input_scale(problem);
    let bound = law.roundoff_bound();
    // Per output, at a reference value: the verification tolerance, plus
    // the emitted round-off bound for the emitted layer.
    let exact_tol = |i: usize, u: f64| LAW_TOL_REL * scale.at(i, u);
    let emitted_tol = |i: usize, u: f64| exact_tol(i, u) + bound.output[i];
    let fail = |x: &[f64], what: String| {
        Error::Verification(format!(
            "{name}: the built law disagrees with its partition at x = {x:?}: {what}; nothing was written"
        ))
    };
    let mut rep = CheckReport::default();
    let oracle = Oracle::new(problem);
    let near_boundary = |x: &[f64]| -> bool { oracle.near_boundary(x) };

    // Where the tree left a sliver of region k to the neighbour whose law
    // it gave (module docs): counted, not refused.
    let slivers = AtomicUsize::new(0);
    // Measured where the tree was built (`tree::frame`).
    let frame = crate::tree::frame::Frame::of(&partition.region);
    let width = frame.as_ref().map_or_else(
        || crate::tree::sliver_width(&partition.region),
        |f| crate::tree::sliver_width(&f.unit_box()),
    );
    let left_to_neighbour = |x: &[f64], k: usize, e: &Evaluation| -> bool {
        let given = e.region.and_then(|g| partition.regions.get(g));
        let depth = |r| depth(r, x, frame.as_ref());
        let near = given.is_some_and(|g| depth(g) >= -width)
            && partition.regions.get(k).is_some_and(|r| depth(r) <= width);
        if near {
            slivers.fetch_add(1, Ordering::Relaxed);
        }
        near
    };

    type Tol<'t> = &'t dyn Fn(usize, f64) -> f64;
    let compare =
        |x: &[f64], k: usize, expected: &[f64], e: &Evaluation, tol: Tol<'_>, layer: &str| {
            match &e.u {
                None => Err(format!(
                    "the {layer} says infeasible, the partition gives u = {expected:?}"
                )),
                Some(u) => {
                    let worst = u
                        .iter()
                        .zip(expected)
                        .enumerate()
                        .map(|(i, (a, b))| (a - b).abs() / tol(i, *b))
                        .fold(0.0, f64::max);
                    if worst <= 1.0 || left_to_neighbour(x, k, e) {
                        Ok(())
                    } else {
                        Err(format!(
                        "the {layer} gives u = {u:?} (region {:?}), the partition u = {expected:?}",
                        e.region
                    ))
                    }
                }
            }
            .map_err(|m| fail(x, m))
        };

    // The interior points are independent: compared in parallel, the
    // first failure in region order reported (the same on any machine).
    let interior: Vec<Result<bool, Error>> = partition
        .regions
        .par_iter()
        .enumerate()
        .map(|(k, r)| {
            out_of_time()?;
            let x = &r.interior_point;
            if !partition.in_box(x) {
                return Ok(false);
            }
            let expected = r.law.apply(x);
            compare(x, k, &expected, &law.evaluate(x), &exact_tol, "tree")
                .map_err(|e| with_region(e, k))?;
            // A thin region's interior point may lie within the round-off
            // distance of the feasible set's boundary, as the samples below
            // may: there the emitted type may call x infeasible.
            let emitted = law.evaluate_emitted(x);
            if emitted.u.is_some() || !oracle.within(x, bound.location) {
                compare(x, k, &expected, &emitted, &emitted_tol, "emitted code")
                    .map_err(|e| with_region(e, k))?;
            }
            Ok(true)
        })
        .collect();
    for compared in interior {
        rep.interior_points += usize::from(compared?);
    }

    let mut rng = ChaCha8Rng::seed_from_u64(CHECK_SEED);
    for _ in 0..CHECK_SAMPLES {
        out_of_time()?;
        let x: Vec<f64> = partition
            .region
            .lo
            .iter()
            .zip(&partition.region.hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        rep.samples += 1;
        let tree = law.evaluate(&x);
        let emitted = law.evaluate_emitted(&x);
        match partition.locate(&x, crate::tol::POINT_IN_REGION) {
            Some(k) => {
                let expected = partition.regions[k].law.apply(&x);
                if tree.u.is_none() && near_boundary(&x) {
                    continue;
                }
                compare(&x, k, &expected, &tree, &exact_tol, "tree")
                    .map_err(|e| with_region(e, k))?;
                if emitted.u.is_none() && oracle.within(&x, bound.location) {
                    continue;
                }
                compare(&x, k, &expected, &emitted, &emitted_tol, "emitted code")
                    .map_err(|e| with_region(e, k))?;
            }
            None => {
                if tree.u.is_none() && emitted.u.is_none() {
                    continue;
                }
                match oracle.feasible(&x) {
                    Some(true) => rep.covered_gaps += 1,
                    Some(false) if near_boundary(&x) => {}
                    Some(false) => {
                        return Err(fail(
                            &x,
                            format!(
                                "the point is infeasible (exact QP) and in no region, but the tree gives {:?} and the emitted code {:?}",
                                tree.u, emitted.u
                            ),
                        ))
                    }
                    // DLQR: no QP; its one region covers the box.
                    None => {}
                }
            }
        }
    }
    rep.slivers = slivers.into_inner();
    Ok(rep)
}

/// How deep x lies in region r: its smallest slack over the region's
/// facets, each scaled to a unit normal (a distance; negative outside), in
/// the tree's frame when it has one.
fn depth(
    r: &crate::partition::CriticalRegion,
    x: &[f64],
    frame: Option<&crate::tree::frame::Frame>,
) -> f64 {
    let in_frame = frame.map(|f| (f, f.t(x)));
    r.halfspaces
        .iter()
        .map(|h| match &in_frame {
            Some((f, t)) => {
                let (a, b) = f.row_to_t(&h.a, h.b);
                if a.iter().all(|v| *v == 0.0) {
                    f64::INFINITY
                } else {
                    b - crate::geometry::dot(&a, t)
                }
            }
            None => {
                let norm = h.a.iter().map(|v| v * v).sum::<f64>().sqrt();
                h.slack(x) / norm.max(f64::MIN_POSITIVE)
            }
        })
        .fold(f64::INFINITY, f64::min)
}

fn with_region(e: Error, k: usize) -> Error {
    match e {
        Error::Verification(m) => Error::Verification(format!("{m} (region {k})")),
        other => other,
    }
}

/// Feasibility of the mpQP at a parameter, exactly (active-set QP), and
/// whether a point lies within a distance of the feasible set's boundary.
struct Oracle {
    /// None for a DLQR law (no constraints).
    rows: Option<(LeastDistance, LeastDistanceRows)>,
    /// |D_i|: how far row i's right-hand side moves per unit of θ.
    sensitivity: Vec<f64>,
}

impl Oracle {
    fn new(problem: &Problem) -> Self {
        let Some(mpqp) = problem.mpqp() else {
            return Oracle {
                rows: None,
                sensitivity: Vec::new(),
            };
        };
        let rows = LeastDistance::new(mpqp).ok().map(|ld| {
            let r = LeastDistanceRows::new(ld.m.clone());
            (ld, r)
        });
        let sensitivity = rows
            .as_ref()
            .map(|(ld, _)| {
                (0..ld.n_constraints())
                    .map(|i| ld.dm.row(i).norm())
                    .collect()
            })
            .unwrap_or_default();
        Oracle { rows, sensitivity }
    }

    /// Whether the QP is feasible at x with every row tightened by what a
    /// move of `margin` in θ changes it by (so, for a positive margin, the
    /// ball of that radius about x is feasible with one z); None without
    /// constraints or when the solver stalls.
    fn feasible_with(&self, x: &[f64], margin: f64) -> Option<bool> {
        let (ld, rows) = self.rows.as_ref()?;
        let rhs: Vec<f64> = ld
            .rhs(x)
            .iter()
            .zip(&self.sensitivity)
            .map(|(r, d)| r - margin * d)
            .collect();
        match rows.solve(&rhs, &[]) {
            Ldp::Optimal { .. } => Some(true),
            Ldp::Infeasible { .. } => Some(false),
            Ldp::Stalled => None,
        }
    }

    fn feasible(&self, x: &[f64]) -> Option<bool> {
        self.feasible_with(x, 0.0)
    }

    /// Feasible with the rows relaxed by `margin` but not tightened by it:
    /// x is within about `margin` of ∂K.
    fn within(&self, x: &[f64], margin: f64) -> bool {
        match (
            self.feasible_with(x, margin),
            self.feasible_with(x, -margin),
        ) {
            (Some(tight), Some(relaxed)) => tight != relaxed,
            _ => true,
        }
    }

    fn near_boundary(&self, x: &[f64]) -> bool {
        self.within(x, BOUNDARY_MARGIN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline;

    fn problem(name: &str) -> Problem {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../specs")
            .join(format!("{name}.json"));
        pipeline::load_problem(&path).expect("shipped spec")
    }

    /// A law whose tree gives one leaf another law, and one whose leaf
    /// drops its guards, are both refused, with the point named; the law
    /// as built passes.
    #[test]
    fn a_wrong_tree_is_refused_and_the_built_one_passes() {
        let p = problem("coupled_masses");
        let partition = pipeline::solve(&p, &Default::default(), None).expect("solves");
        let law = crate::pipeline::law_from_partition(
            pipeline::provenance(&p.spec),
            p.spec.controller,
            p.spec.float,
            &partition,
        )
        .expect("tree");
        let rep = check_law(&p, &partition, &law).expect("the built law passes");
        assert_eq!(rep.interior_points, partition.regions.len());
        assert_eq!(rep.samples, CHECK_SAMPLES);
        // A passed deadline stops the check for time (exit 3), not as a
        // disagreement.
        let past = Some((std::time::Instant::now(), 7.0));
        match check_law_within(&p, &partition, &law, past) {
            Err(Error::Solve {
                source: SolveError::TimeLimit { seconds, .. },
                ..
            }) => assert_eq!(seconds, 7.0),
            other => panic!("expected a time limit, got {other:?}"),
        }

        // Another law in the leaf that holds the most regions.
        let mut wrong = law.clone();
        let k = (0..wrong.tree.leaves.len())
            .filter(|&k| wrong.tree.leaves[k].law.is_some())
            .max_by_key(|&k| wrong.tree.leaves[k].regions.len())
            .expect("a leaf with a law");
        let l = wrong.tree.leaves[k].law.expect("law");
        wrong.tree.leaves[k].law = Some((l + 1) % wrong.laws.len());
        match check_law(&p, &partition, &wrong) {
            Err(Error::Verification(m)) => assert!(m.contains("disagrees"), "{m}"),
            other => panic!("expected a refusal, got {other:?}"),
        }

        // Every leaf without its guards: infeasible points get a law.
        let mut unguarded = law.clone();
        unguarded
            .tree
            .leaves
            .iter_mut()
            .for_each(|l| l.guards.clear());
        assert!(matches!(
            check_law(&p, &partition, &unguarded),
            Err(Error::Verification(_))
        ));
    }

    /// z*(θ) = clamp(K θ₁, 0, 1) on [-1, 1]²: the middle region is 1/K
    /// wide, its law rises by 1 across it.
    fn ramp(gain: f64) -> (Problem, Partition, ExplicitLaw) {
        let spec = format!(
            r#"{{"format": 1, "name": "ramp", "codegen": {{"float": "f64"}},
              "mpqp": {{"h": [[1.0]], "f": [[{}, 0.0]], "c": [0.0],
                        "g": [[1.0], [-1.0]], "w": [1.0, 0.0],
                        "s": [[0.0, 0.0], [0.0, 0.0]]}},
              "region": {{"x_min": [-1.0, -1.0], "x_max": [1.0, 1.0]}}}}"#,
            -gain
        );
        let spec = crate::spec::parse("ramp.json", spec.as_bytes()).expect("spec");
        let p = pipeline::problem_of(spec).expect("problem");
        let partition = pipeline::solve(&p, &Default::default(), None).expect("solves");
        assert_eq!(partition.regions.len(), 3, "three regions");
        let law = crate::pipeline::law_from_partition(
            pipeline::provenance(&p.spec),
            p.spec.controller,
            p.spec.float,
            &partition,
        )
        .expect("tree");
        (p, partition, law)
    }

    /// A region thinner than the trees' tolerance (5e-10 wide) is left to
    /// a neighbour's leaf: at its interior point the tree's law is 0.5 off,
    /// the optimum of a state 2.5e-10 away, and the check counts it. A
    /// region 5e-7 wide whose leaf is given a neighbour's law is refused.
    #[test]
    fn a_sliver_left_to_the_neighbour_is_counted_and_a_wider_one_refused() {
        let (p, partition, law) = ramp(2e9);
        let rep = check_law(&p, &partition, &law).expect("the sliver is the tree's to leave");
        assert!(rep.slivers >= 1, "{rep:?}");

        let (p, partition, law) = ramp(2e6);
        let rep = check_law(&p, &partition, &law).expect("the built law passes");
        assert_eq!(rep.slivers, 0, "{rep:?}");
        let middle = partition
            .regions
            .iter()
            .position(|r| r.law.f[0].abs() > 1.0)
            .expect("the steep region");
        let at = law.evaluate(&partition.regions[middle].interior_point);
        let leaf = law
            .tree
            .leaves
            .iter()
            .position(|l| l.regions.contains(&middle) && l.law.is_some())
            .expect("the steep region's leaf");
        let mut wrong = law.clone();
        let other = (0..wrong.laws.len())
            .find(|&l| Some(l) != wrong.tree.leaves[leaf].law)
            .expect("another law");
        wrong.tree.leaves[leaf].law = Some(other);
        assert!(at.u.is_some());
        match check_law(&p, &partition, &wrong) {
            Err(Error::Verification(m)) => assert!(m.contains("disagrees"), "{m}"),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }
}
