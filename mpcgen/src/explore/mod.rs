//! Exploration of the critical regions by adjacency moves.
//!
//! Start from the optimal active set at a deep feasible point (one QP), then
//! cross every facet of every region found: a facet `λ_i = 0` removes i, a
//! facet where constraint j becomes tight adds j, coinciding facets
//! (weakly active constraints) combine their moves, and a move that breaks
//! LICQ is repaired by dropping one constraint of the enlarged set (the
//! combinatorial adjacency of Ahmadi-Moshkenani, Johansen and Chesi 2018).
//! Each candidate costs one KKT solve; only candidates that survive the
//! algebraic pre-checks cost an LP (the Chebyshev ball), and facets cost an
//! LP only when a ray from the centre cannot certify them.
//!
//! A step just across each facet's witness point checks that a candidate
//! region really covers the other side; where none does (a partition that is
//! not facet-to-facet, or a degenerate neighbour more than one move away), a
//! QP at that point gives the optimal active set there. A final seeded
//! sampling pass repeats that check over the box, so the partition has no
//! holes at any point the exploration could have missed.

pub mod kkt;

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::SolveError;
use crate::geometry::{self, Bounds, Label, Precheck, Row};
use crate::mpqp::Mpqp;
use crate::partition::{CriticalRegion, Halfspace, Partition, SolveStats};
use crate::qp::{QpBackend, QpStatus};
use kkt::LeastDistance;

/// A constraint is active in a QP solution when its slack is below this
/// (relative to max(1, |w|)): Clarabel solves to 1e-9, so active slacks are
/// ~1e-9 and inactive ones are far larger at a generic point.
pub const ACTIVE_SLACK: f64 = 1e-6;

/// The step across a facet, relative to the box diameter, for the coverage
/// check: large against the point-in-region tolerance (1e-9), small against
/// any region the full-dimensionality test accepts.
pub const FACET_STEP_REL: f64 = 1e-5;

/// Seeded points sampled over the box in the final coverage pass, per
/// parameter dimension. The pass is a safety net behind the per-facet
/// coverage check (it has found no hole in any test here); each sample in
/// the infeasible part of the box costs one QP, so the count stays modest.
pub const REPAIR_SAMPLES_PER_DIM: usize = 100;

/// Facets with more coinciding labels than this try only single moves and
/// the full combined move, not every subset (2^k candidates).
pub const MAX_COMBINED_LABELS: usize = 6;

/// Limits and switches of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct ExploreOptions {
    /// Stop with [`SolveError::RegionLimit`] beyond this many regions.
    pub max_regions: usize,
    /// Stop with [`SolveError::TimeLimit`] after this many seconds.
    pub time_limit: f64,
    /// Seed of the coverage pass.
    pub seed: u64,
    /// Run the seeded coverage pass.
    pub repair: bool,
}

impl Default for ExploreOptions {
    fn default() -> Self {
        ExploreOptions {
            max_regions: 200_000,
            time_limit: 3600.0,
            seed: 0x6d70_6367_656e,
            repair: true,
        }
    }
}

/// Callback for progress reports (regions found, queue length).
pub type ProgressFn<'a> = &'a dyn Fn(usize, usize);

struct Explorer<'a> {
    mp: &'a Mpqp,
    ld: LeastDistance,
    bx: Bounds,
    backend: &'a mut dyn QpBackend,
    regions: Vec<CriticalRegion>,
    /// Active set → region index (None: not a full-dimensional LICQ region).
    seen: HashMap<Vec<usize>, Option<usize>>,
    queue: VecDeque<usize>,
    /// Facet rows (with labels) of each region, for crossing.
    facet_rows: Vec<Vec<(Row, Vec<f64>)>>,
    stats: SolveStats,
    opts: &'a ExploreOptions,
    start: Instant,
}

/// Solves the mpQP into a partition of its feasible part of the box.
pub fn explore(
    mp: &Mpqp,
    backend: &mut dyn QpBackend,
    opts: &ExploreOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<Partition, SolveError> {
    let start = Instant::now();
    let mut ex = Explorer {
        mp,
        ld: LeastDistance::new(mp)?,
        bx: Bounds {
            lo: mp.theta_min.clone(),
            hi: mp.theta_max.clone(),
        },
        backend,
        regions: Vec::new(),
        seen: HashMap::new(),
        queue: VecDeque::new(),
        facet_rows: Vec::new(),
        stats: SolveStats::default(),
        opts,
        start,
    };
    let theta0 = ex.deep_point()?;
    ex.seed_at(&theta0)?;
    if ex.regions.is_empty() {
        // θ0 sat on a boundary of every candidate: try seeded points.
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        for _ in 0..64 {
            let p = ex.random_point(&mut rng);
            ex.seed_at(&p)?;
            if !ex.regions.is_empty() {
                break;
            }
        }
    }
    if ex.regions.is_empty() {
        return Err(SolveError::Numerical(
            "no full-dimensional critical region found from 65 seed points".into(),
        ));
    }
    ex.drain(progress)?;
    if opts.repair {
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5eed);
        let samples = REPAIR_SAMPLES_PER_DIM * mp.n_theta();
        for _ in 0..samples {
            let p = ex.random_point(&mut rng);
            if ex.locate(&p).is_none() {
                ex.seed_at(&p)?;
                ex.drain(progress)?;
            }
        }
    }
    ex.stats.seconds = start.elapsed().as_secs_f64();
    Ok(Partition {
        n_theta: mp.n_theta(),
        n_out: mp.n_out,
        theta_min: mp.theta_min.clone(),
        theta_max: mp.theta_max.clone(),
        regions: ex.regions,
        stats: ex.stats,
    })
}

impl Explorer<'_> {
    fn check_limits(&self) -> Result<(), SolveError> {
        if self.regions.len() > self.opts.max_regions {
            return Err(SolveError::RegionLimit {
                limit: self.opts.max_regions,
            });
        }
        let t = self.start.elapsed().as_secs_f64();
        if t > self.opts.time_limit {
            return Err(SolveError::TimeLimit {
                seconds: t,
                regions: self.regions.len(),
            });
        }
        Ok(())
    }

    fn random_point(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        self.bx
            .lo
            .iter()
            .zip(&self.bx.hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect()
    }

    fn locate(&self, theta: &[f64]) -> Option<usize> {
        self.regions
            .iter()
            .position(|r| r.contains(theta, crate::tol::POINT_IN_REGION))
    }

    /// A parameter deep inside the feasible set: maximise the common slack
    /// t of all (normalised) constraints over (z, θ) in the box. Errors with
    /// [`SolveError::InfeasibleEverywhere`] when no θ of the box is feasible.
    fn deep_point(&mut self) -> Result<Vec<f64>, SolveError> {
        let (nz, nt, m) = (self.mp.n_z(), self.mp.n_theta(), self.mp.n_constraints());
        let cols = nz + nt + 1;
        let mut a = DMatrix::zeros(m + 2 * nt + 1, cols);
        let mut b = Vec::with_capacity(m + 2 * nt + 1);
        for i in 0..m {
            let norm = (self.mp.g.row(i).norm_squared() + self.mp.s.row(i).norm_squared())
                .sqrt()
                .max(f64::MIN_POSITIVE);
            for j in 0..nz {
                a[(i, j)] = self.mp.g[(i, j)] / norm;
            }
            for j in 0..nt {
                a[(i, nz + j)] = -self.mp.s[(i, j)] / norm;
            }
            a[(i, cols - 1)] = 1.0;
            b.push(self.mp.w[i] / norm);
        }
        for j in 0..nt {
            a[(m + 2 * j, nz + j)] = 1.0;
            b.push(self.bx.hi[j]);
            a[(m + 2 * j + 1, nz + j)] = -1.0;
            b.push(-self.bx.lo[j]);
        }
        a[(m + 2 * nt, cols - 1)] = 1.0;
        b.push(1.0);
        let mut q = vec![0.0; cols];
        q[cols - 1] = -1.0;
        self.stats.lps += 1;
        let sol = self.backend.solve(None, &q, &a, &b)?;
        match sol.status {
            QpStatus::Optimal if sol.x[cols - 1] >= -geometry::BOX_EMPTY => {
                Ok(sol.x[nz..nz + nt].to_vec())
            }
            _ => Err(SolveError::InfeasibleEverywhere),
        }
    }

    /// Solves the QP at θ and adds the region of its optimal active set
    /// (a linearly independent subset with non-negative multipliers).
    fn seed_at(&mut self, theta: &[f64]) -> Result<Option<usize>, SolveError> {
        let (nz, m) = (self.mp.n_z(), self.mp.n_constraints());
        let lin: Vec<f64> = (&self.mp.f * nalgebra::DVector::from_column_slice(theta) + &self.mp.c)
            .iter()
            .cloned()
            .collect();
        let rhs: Vec<f64> = (0..m)
            .map(|i| {
                self.mp.w[i]
                    + self
                        .mp
                        .s
                        .row(i)
                        .dot(&nalgebra::RowDVector::from_row_slice(theta))
            })
            .collect();
        self.stats.qps += 1;
        let sol = self
            .backend
            .solve(Some(&self.mp.h), &lin, &self.mp.g, &rhs)?;
        if sol.status != QpStatus::Optimal {
            return Ok(None);
        }
        let z = nalgebra::DVector::from_column_slice(&sol.x[..nz]);
        let gz = &self.mp.g * &z;
        let mut active: Vec<(usize, f64)> = (0..m)
            .filter(|&i| !self.ld.param_only[i])
            .filter(|&i| rhs[i] - gz[i] <= ACTIVE_SLACK * rhs[i].abs().max(1.0))
            .map(|i| (i, sol.duals[i]))
            .collect();
        // Largest multipliers first, so the basis keeps the strongly active.
        active.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let mut basis: Vec<usize> = Vec::new();
        for (i, _) in &active {
            let mut trial = basis.clone();
            trial.push(*i);
            trial.sort_unstable();
            if self.ld.licq(&trial) {
                basis = trial;
            }
        }
        // The basis, then the basis without each weakly active member.
        let mut tries = vec![basis.clone()];
        for k in 0..basis.len() {
            let mut t = basis.clone();
            t.remove(k);
            tries.push(t);
        }
        for set in tries {
            if let Some(idx) = self.try_set(set)? {
                if self.regions[idx].contains(theta, 1e-7) {
                    return Ok(Some(idx));
                }
            }
        }
        Ok(None)
    }

    /// Region of an active set, computed once; queued when new and full-dimensional.
    fn try_set(&mut self, set: Vec<usize>) -> Result<Option<usize>, SolveError> {
        if let Some(r) = self.seen.get(&set) {
            return Ok(*r);
        }
        self.stats.candidates += 1;
        let result = self.build_region(&set)?;
        self.seen.insert(set, result);
        if let Some(idx) = result {
            self.queue.push_back(idx);
            self.check_limits()?;
        }
        Ok(result)
    }

    fn build_region(&mut self, set: &[usize]) -> Result<Option<usize>, SolveError> {
        let Some(data) = self.ld.region(set) else {
            self.stats.licq_rejected += 1;
            return Ok(None);
        };
        let rows = match geometry::precheck(data.rows, &self.bx) {
            Precheck::Empty => {
                self.stats.lower_dimensional += 1;
                return Ok(None);
            }
            Precheck::Rows(r) => r,
        };
        let Some((center, radius)) =
            geometry::chebyshev(&mut *self.backend, &rows, &self.bx, &mut self.stats.lps)?
        else {
            self.stats.lower_dimensional += 1;
            return Ok(None);
        };
        if radius <= geometry::FULL_DIM_REL * self.bx.diameter() {
            self.stats.lower_dimensional += 1;
            return Ok(None);
        }
        let facets = geometry::facets(
            &mut *self.backend,
            &rows,
            &self.bx,
            &center,
            &mut self.stats.lps,
        )?;
        let kept: Vec<(Row, Vec<f64>)> = facets
            .into_iter()
            .map(|f| (rows[f.row].clone(), f.witness))
            .collect();
        let region = CriticalRegion {
            active_set: set.to_vec(),
            halfspaces: kept
                .iter()
                .map(|(r, _)| Halfspace {
                    a: r.a.clone(),
                    b: r.b,
                })
                .collect(),
            law: data.law,
            chebyshev_center: center,
            chebyshev_radius: radius,
        };
        self.regions.push(region);
        self.facet_rows.push(kept);
        Ok(Some(self.regions.len() - 1))
    }

    fn drain(&mut self, progress: Option<ProgressFn<'_>>) -> Result<(), SolveError> {
        while let Some(idx) = self.queue.pop_front() {
            self.check_limits()?;
            self.cross_facets(idx)?;
            if let Some(p) = progress {
                p(self.regions.len(), self.queue.len());
            }
        }
        Ok(())
    }

    /// Candidate neighbours across one facet with these labels.
    fn candidates(&mut self, set: &[usize], labels: &[Label]) -> Vec<Vec<usize>> {
        let moves: Vec<Label> = labels
            .iter()
            .copied()
            .filter(|l| !matches!(l, Label::Param(_)))
            .collect();
        let k = moves.len();
        let mut subsets: Vec<Vec<Label>> = Vec::new();
        if k <= MAX_COMBINED_LABELS {
            for mask in 1u32..(1 << k) {
                subsets.push(
                    (0..k)
                        .filter(|b| mask & (1 << b) != 0)
                        .map(|b| moves[b])
                        .collect(),
                );
            }
        } else {
            subsets.extend(moves.iter().map(|m| vec![*m]));
            subsets.push(moves.clone());
        }
        // Fewer changes first: the generic neighbour is a single move.
        subsets.sort_by_key(|s| s.len());
        let mut out: Vec<Vec<usize>> = Vec::new();
        for sub in subsets {
            let mut b: Vec<usize> = set.to_vec();
            for l in &sub {
                match l {
                    Label::Dual(i) => b.retain(|x| x != i),
                    Label::Primal(j) => b.push(*j),
                    Label::Param(_) => {}
                }
            }
            b.sort_unstable();
            b.dedup();
            if self.ld.licq(&b) {
                out.push(b);
            } else {
                self.stats.licq_rejected += 1;
                // Repair LICQ by dropping one member of the enlarged set.
                for drop in 0..b.len() {
                    let mut c = b.clone();
                    c.remove(drop);
                    if c.as_slice() != set && self.ld.licq(&c) {
                        out.push(c);
                    }
                }
            }
        }
        let mut seen = std::collections::HashSet::new();
        out.retain(|c| seen.insert(c.clone()));
        out
    }

    fn cross_facets(&mut self, idx: usize) -> Result<(), SolveError> {
        let set = self.regions[idx].active_set.clone();
        let facets = self.facet_rows[idx].clone();
        let step = FACET_STEP_REL * self.bx.diameter();
        for (row, witness) in facets {
            let beyond_infeasible = row.labels.iter().all(|l| matches!(l, Label::Param(_)));
            if beyond_infeasible {
                continue;
            }
            let mut found = Vec::new();
            for cand in self.candidates(&set, &row.labels) {
                if let Some(r) = self.try_set(cand)? {
                    found.push(r);
                }
            }
            // Coverage: the point just across the facet must lie in a region.
            let out: Vec<f64> = witness
                .iter()
                .zip(&row.a)
                .map(|(w, a)| w + step * a)
                .collect();
            if !self.bx.contains(&out) {
                continue;
            }
            let covered = found
                .iter()
                .any(|&r| self.regions[r].contains(&out, crate::tol::POINT_IN_REGION));
            if !covered && self.locate(&out).is_none() {
                self.seed_at(&out)?;
            }
        }
        Ok(())
    }
}
