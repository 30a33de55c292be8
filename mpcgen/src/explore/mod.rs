//! Exploration of the critical regions by adjacency moves.
//!
//! Start from the optimal active set at a deep feasible point (one QP), then
//! cross every facet of every region found: a facet `λ_i = 0` removes i, a
//! facet where constraint j becomes tight adds j, coinciding facets
//! (weakly active constraints) combine their moves, and a move that breaks
//! LICQ is repaired by dropping one constraint of the enlarged set (the
//! combinatorial adjacency of Ahmadi-Moshkenani, Johansen and Chesi 2018).
//! Each candidate costs one KKT solve. A candidate that survives the
//! algebraic pre-checks is proved full-dimensional without an LP by a ball
//! about a point centred on the chord across the facet it came from; only
//! when that fails (thin or lower-dimensional candidates, seeds) does the
//! Chebyshev LP decide. Facets are certified by rays from that point and
//! redundant rows by the vertices of the facets found so far (double
//! description), so an LP is needed only beyond the vertex budget.
//!
//! Exploration runs in waves, so that it parallelises (rayon) and stays
//! deterministic: every region of the current wave proposes its candidates,
//! the new ones are sorted and their regions built in parallel (one LP
//! backend per thread), then inserted in that sorted order. The partition is
//! the same, in the same order, for any number of threads.
//!
//! A step just across each facet's witness point checks that a candidate
//! region really covers the other side; where none does (a partition that is
//! not facet-to-facet, or a degenerate neighbour more than one move away), a
//! QP at that point gives the optimal active set there. A final seeded
//! sampling pass repeats that check over the box, so the partition has no
//! holes at any point the exploration could have missed.

mod index;
pub mod kkt;

use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::SolveError;
use crate::geometry::{self, Bounds, Label, Precheck, Row};
use crate::mpqp::Mpqp;
use crate::partition::{CriticalRegion, Halfspace, Partition, RegionBounds, SolveStats};
use crate::precondition::precondition;
use crate::qp::active_set::{Ldp, LeastDistanceRows};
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
/// coverage check, which already steps across every facet; each sample in
/// the infeasible part of the box costs one QP, so the count stays modest.
pub const REPAIR_SAMPLES_PER_DIM: usize = 100;

/// A point is beyond a proved supporting hyperplane of the feasible set
/// when it exceeds it by this: well above round-off of the facet rows
/// (~1e-12), far below the coverage step (1e-5 of the box diameter).
pub const OUTER_MARGIN: f64 = 1e-9;

/// A Farkas certificate's hyperplane is the facet's own when normals and
/// offsets (unit normals, unit box) agree to this: both are exact up to the
/// round-off of their KKT and certificate solves (~1e-12).
pub const CERTIFICATE_MATCH: f64 = 1e-8;

/// Dense floating-point operations per second assumed when estimating the
/// least-distance transformation's time (Cholesky, inverse and products of
/// n_z-sized matrices): a conservative single core, so that the estimate
/// errs towards trying.
pub const DENSE_FLOPS_PER_SECOND: f64 = 2e9;

/// Cutting planes tried for the deep point before its fallback LP: each
/// cut is a facet-like inequality of K near the optimum, and K has at most
/// a few dozen there in the problems explicit MPC is used for.
const DEEP_POINT_CUTS: usize = 200;

/// The cutting-plane LP's depth below which K is empty: every cut is valid
/// for K, so a negative depth proves emptiness; this margin (unit box) is
/// far above the LP's round-off (~1e-9) and far below any feasible set
/// worth a law.
const DEEP_POINT_EMPTY: f64 = 1e-7;

/// Facets with more coinciding labels than this try only single moves and
/// the full combined move, not every subset (2^k candidates).
pub const MAX_COMBINED_LABELS: usize = 6;

/// A seed's region must contain the seed point up to this: the point came
/// from a QP solved to ~1e-9, so its slacks in its own region are at least
/// that negative; 1e-7 leaves margin and is still far below any region size.
pub const SEED_CONTAINS: f64 = 1e-7;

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
    /// Worker threads (0: rayon's default, one per core).
    pub threads: usize,
}

impl Default for ExploreOptions {
    fn default() -> Self {
        ExploreOptions {
            max_regions: 200_000,
            time_limit: 3600.0,
            seed: 0x6d70_6367_656e,
            repair: true,
            threads: 0,
        }
    }
}

/// Callback for progress reports (regions found, queue length).
pub type ProgressFn<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Makes one LP/QP backend (one per worker thread).
pub type BackendFactory<'a> = &'a (dyn Fn() -> Box<dyn QpBackend + Send> + Sync);

/// What is fixed during a solve (shared by the workers).
struct Context<'a> {
    mp: &'a Mpqp,
    ld: LeastDistance,
    /// The rows of `ld` for the exact active-set QP of a seed.
    ldp: LeastDistanceRows,
    /// The region box (the mpQP's).
    region: Bounds,
}

/// A built region with the rows of its facets and their witness points.
struct Built {
    region: CriticalRegion,
    facets: Vec<(Row, Vec<f64>)>,
    /// The region's bounding box (the region box when not computed).
    hull: Bounds,
}

/// Counters of one worker task, summed into [`SolveStats`].
#[derive(Default)]
struct Counts {
    lps: usize,
    lower_dimensional: usize,
    licq_rejected: usize,
}

impl Counts {
    fn add_to(&self, s: &mut SolveStats) {
        s.lps += self.lps;
        s.lower_dimensional += self.lower_dimensional;
        s.licq_rejected += self.licq_rejected;
    }
}

struct Explorer<'a> {
    cx: Context<'a>,
    make_backend: BackendFactory<'a>,
    backend: Box<dyn QpBackend + Send>,
    regions: Vec<CriticalRegion>,
    /// Active set → region index (None: not a full-dimensional LICQ region).
    seen: HashMap<Vec<usize>, Option<usize>>,
    /// Regions found but not yet crossed.
    frontier: Vec<usize>,
    /// Facet rows (with labels) and witness points of each region.
    facet_rows: Vec<Vec<(Row, Vec<f64>)>>,
    /// Regions by the slabs their bounding boxes meet, for `locate`.
    index: index::HullIndex,
    stats: SolveStats,
    opts: &'a ExploreOptions,
    start: Instant,
    /// Whether the last [`Explorer::seed_at`] found the QP infeasible.
    last_seed_infeasible: bool,
    /// The valid inequality of K that the last infeasible seed's Farkas
    /// certificate gives (None when it gave none).
    last_certificate: Option<Outer>,
    /// Valid inequalities `a·θ ≤ b` of the feasible set K, each proved by
    /// a Farkas certificate: of a facet's dependency ([`Across::Infeasible`]),
    /// of an infeasible QP ([`Explorer::seed_at`]), or a parameter-only
    /// constraint; points beyond one are infeasible.
    outer: Vec<Outer>,
}

/// A proved valid inequality `a·θ ≤ b` of the feasible set K (unit normal).
#[derive(Debug, Clone)]
struct Outer {
    a: Vec<f64>,
    b: f64,
    /// How it was proved (read by the tests, which check each kind).
    #[cfg_attr(not(test), allow(dead_code))]
    proof: OuterProof,
}

/// How a valid inequality of K was proved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OuterProof {
    /// A Farkas certificate from the facet's dependency ([`Across::Infeasible`]).
    Farkas,
    /// The Farkas certificate `y` of an infeasible QP at a point just beyond
    /// a facet: `yᵀM = 0`, `y ≥ 0`, so every feasible θ has
    /// `yᵀ(d + Dθ) ≥ 0`.
    Qp,
    /// A constraint without decision variables, `0 ≤ d_j + D_j θ`.
    Param,
}

/// Solves the mpQP into a partition of its feasible part of the box: the
/// problem is scaled to the unit box first ([`precondition`]) and the
/// partition mapped back.
pub fn explore(
    mp: &Mpqp,
    make_backend: BackendFactory<'_>,
    opts: &ExploreOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<Partition, SolveError> {
    // The dense transformation costs about n_z²(n_z + m) operations and
    // cannot be interrupted: refuse up front what would overrun the limit.
    let (nz, m) = (mp.n_z() as f64, mp.n_constraints() as f64);
    let seconds = nz * nz * (nz + m) / DENSE_FLOPS_PER_SECOND;
    if seconds > opts.time_limit {
        return Err(SolveError::TooLarge {
            variables: mp.n_z(),
            constraints: mp.n_constraints(),
            seconds,
        });
    }
    let (scaled, scaling) = precondition(mp);
    let part = if opts.threads == 0 {
        explore_in_pool(&scaled, make_backend, opts, progress)?
    } else {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opts.threads)
            .build()
            .map_err(|e| SolveError::Numerical(format!("thread pool: {e}")))?;
        pool.install(|| explore_in_pool(&scaled, make_backend, opts, progress))?
    };
    Ok(scaling.partition(part, &mp.region))
}

fn explore_in_pool(
    mp: &Mpqp,
    make_backend: BackendFactory<'_>,
    opts: &ExploreOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<Partition, SolveError> {
    let mut ex = Explorer::new(mp, make_backend, opts)?;
    ex.run(progress)?;
    Ok(ex.into_partition())
}

impl<'a> Explorer<'a> {
    /// An explorer with no region yet.
    fn new(
        mp: &'a Mpqp,
        make_backend: BackendFactory<'a>,
        opts: &'a ExploreOptions,
    ) -> Result<Self, SolveError> {
        let region = mp.region.clone();
        Ok(Explorer {
            index: index::HullIndex::new(&region),
            cx: {
                let ld = LeastDistance::new(mp)?;
                Context {
                    mp,
                    ldp: LeastDistanceRows::new(ld.m.clone()),
                    ld,
                    region,
                }
            },
            make_backend,
            backend: make_backend(),
            regions: Vec::new(),
            seen: HashMap::new(),
            frontier: Vec::new(),
            facet_rows: Vec::new(),
            stats: SolveStats::default(),
            opts,
            start: Instant::now(),
            last_seed_infeasible: false,
            last_certificate: None,
            outer: Vec::new(),
        })
    }

    /// The whole solve: the first region, exploration, the coverage pass.
    fn run(&mut self, progress: Option<ProgressFn<'_>>) -> Result<(), SolveError> {
        let mp = self.cx.mp;
        let opts = self.opts;
        let (theta0, depth) = self.deep_point()?;
        self.seed_at(&theta0)?;
        if self.regions.is_empty() {
            // θ0 sat on a boundary of every candidate: try seeded points.
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            for _ in 0..64 {
                let p = self.random_point(&mut rng);
                self.seed_at(&p)?;
                if !self.regions.is_empty() {
                    break;
                }
            }
        }
        if self.regions.is_empty() {
            return Err(
                if depth <= geometry::FULL_DIM_REL * self.cx.region.diameter() {
                    SolveError::NoInterior
                } else {
                    SolveError::Numerical(
                        "no full-dimensional critical region found from 65 seed points".into(),
                    )
                },
            );
        }
        self.drain(progress)?;
        if opts.repair {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5eed);
            let samples = REPAIR_SAMPLES_PER_DIM * mp.n_theta();
            for _ in 0..samples {
                let p = self.random_point(&mut rng);
                if !self.beyond_outer(&p) && self.locate(&p).is_none() {
                    self.seed_at(&p)?;
                    self.drain(progress)?;
                }
            }
        }
        self.stats.seconds = self.start.elapsed().as_secs_f64();
        Ok(())
    }

    /// The partition found, with the proved inequalities of K deduplicated.
    fn into_partition(self) -> Partition {
        let mp = self.cx.mp;
        let mut boundary: Vec<Halfspace> = Vec::new();
        for o in &self.outer {
            let same = |h: &Halfspace| {
                (h.b - o.b).abs() <= geometry::SAME_ROW
                    && h.a
                        .iter()
                        .zip(&o.a)
                        .all(|(x, y)| (x - y).abs() <= geometry::SAME_ROW)
            };
            if !boundary.iter().any(same) {
                boundary.push(Halfspace {
                    a: o.a.clone(),
                    b: o.b,
                });
            }
        }
        Partition {
            n_theta: mp.n_theta(),
            n_out: mp.n_out,
            region: mp.region.clone(),
            regions: self.regions,
            boundary,
            stats: self.stats,
        }
    }
}

/// The region of one active set (pure: safe to run on any worker).
fn build_region(
    cx: &Context<'_>,
    backend: &mut dyn QpBackend,
    set: &[usize],
    probe: Option<&Probe>,
    counts: &mut Counts,
) -> Result<Option<Built>, SolveError> {
    let Some(data) = cx.ld.region(set) else {
        counts.licq_rejected += 1;
        return Ok(None);
    };
    let rows = match geometry::precheck(data.rows, &cx.region) {
        Precheck::Empty => {
            counts.lower_dimensional += 1;
            return Ok(None);
        }
        Precheck::Rows(r) => r,
    };
    let full_dim = geometry::FULL_DIM_REL * cx.region.diameter();
    // A ball found without an LP, about a point centred on the chord that
    // crosses the facet the candidate came from, proves full dimension;
    // otherwise (thin, or not across that facet) the Chebyshev LP decides.
    let ball = probe
        .and_then(|p| geometry::centred_point(&rows, &cx.region, &p.witness, &p.normal))
        .filter(|(_, r)| *r > full_dim);
    let ball = match ball {
        Some(b) => Some(b),
        None => geometry::chebyshev(backend, &rows, &cx.region, &mut counts.lps)?,
    };
    let Some((center, radius)) = ball else {
        counts.lower_dimensional += 1;
        return Ok(None);
    };
    if radius <= full_dim {
        counts.lower_dimensional += 1;
        return Ok(None);
    }
    let mut found = geometry::facets(backend, &rows, &cx.region, &center, &mut counts.lps)?;
    let vertices = std::mem::take(&mut found.vertices);
    let bounds = found.hull.as_ref().map(|h| RegionBounds {
        lo: h.lo.clone(),
        hi: h.hi.clone(),
        vertices,
    });
    let hull = found.hull.unwrap_or_else(|| cx.region.clone());
    let kept: Vec<(Row, Vec<f64>)> = found
        .facets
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
        interior_point: center,
        inscribed_radius: radius,
        bounds,
    };
    Ok(Some(Built {
        region,
        facets: kept,
        hull,
    }))
}

/// Where a candidate came from: a facet's witness point and the facet's
/// outward normal (the candidate should lie along it).
struct Probe {
    witness: Vec<f64>,
    normal: Vec<f64>,
}

/// What lies across one facet: the candidate neighbours, or a proof that
/// the far side is infeasible.
enum Across {
    /// Active sets to try (possibly none).
    Candidates(Vec<Vec<usize>>),
    /// The facet's row is a dependent combination of the active rows with
    /// no positive coefficient: a Farkas certificate that every parameter
    /// beyond the facet's hyperplane is infeasible (see
    /// [`LeastDistance::leaving`]), so the hyperplane supports K.
    Infeasible,
}

/// What lies across one facet with these labels (pure).
fn candidates(
    cx: &Context<'_>,
    set: &[usize],
    labels: &[Label],
    witness: &[f64],
    counts: &mut Counts,
) -> Across {
    // The generic degenerate move: one constraint j becomes active and
    // set ∪ {j} violates LICQ. The ratio test at the facet's witness names
    // the constraint that leaves, instead of trying every exchange.
    if let [Label::Primal(j)] = labels {
        let mut b = set.to_vec();
        b.push(*j);
        b.sort_unstable();
        if !cx.ld.licq(&b) {
            counts.licq_rejected += 1;
            match cx.ld.leaving(set, *j, witness) {
                // M_j = Σ α_i M_i with every α_i <= 0: y = (1 at j, -α on
                // the set) is >= 0 with yᵀM = 0, and the facet is exactly
                // yᵀ(d + Dθ) = 0, so beyond it yᵀ(d + Dθ) < 0 and no u
                // satisfies M u <= d + Dθ (Farkas' lemma).
                Some(leaving) if leaving.is_empty() => return Across::Infeasible,
                Some(leaving) => {
                    return Across::Candidates(
                        leaving
                            .into_iter()
                            .map(|k| {
                                let mut c = b.clone();
                                c.retain(|x| *x != k);
                                c
                            })
                            .filter(|c| cx.ld.licq(c))
                            .collect(),
                    );
                }
                None => {}
            }
        }
    }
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
        if cx.ld.licq(&b) {
            out.push(b);
        } else {
            counts.licq_rejected += 1;
            // Repair LICQ by dropping one member of the enlarged set.
            for drop in 0..b.len() {
                let mut c = b.clone();
                c.remove(drop);
                if c.as_slice() != set && cx.ld.licq(&c) {
                    out.push(c);
                }
            }
        }
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|c| seen.insert(c.clone()));
    Across::Candidates(out)
}

impl Explorer<'_> {
    fn check_limits(&self) -> Result<(), SolveError> {
        if self.regions.len() > self.opts.max_regions {
            return Err(SolveError::RegionLimit {
                limit: self.opts.max_regions,
            });
        }
        if self.start.elapsed().as_secs_f64() > self.opts.time_limit {
            return Err(self.time_limit_reached());
        }
        Ok(())
    }

    /// The time limit's error, now.
    fn time_limit_reached(&self) -> SolveError {
        SolveError::TimeLimit {
            seconds: self.start.elapsed().as_secs_f64(),
            regions: self.regions.len(),
        }
    }

    fn random_point(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        self.cx
            .region
            .lo
            .iter()
            .zip(&self.cx.region.hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect()
    }

    fn locate(&self, theta: &[f64]) -> Option<usize> {
        let tol = crate::tol::POINT_IN_REGION;
        self.index
            .candidates(theta)
            .find(|&r| self.regions[r].contains(theta, tol))
    }

    /// A parameter deep inside the feasible set K and its depth: the
    /// largest s such that some v satisfies every row tightened by s times
    /// its θ-sensitivity (`M v ≤ d + Dθ − s|D_i|`, so that the ball of
    /// radius s about θ lies in K) with θ in the box shrunk by s. Kelley's
    /// cutting planes: an LP over (θ, s) and the cuts found so far gives a
    /// candidate; the exact least-distance QP at it is feasible (done) or
    /// returns a Farkas certificate y, which is the valid cut
    /// `−(yᵀD)θ + (yᵀ|D|)s ≤ yᵀd` of every feasible (θ, s). Errors with
    /// [`SolveError::InfeasibleEverywhere`] when the cuts leave no θ at
    /// s = 0: then K is empty, proved by the certificates.
    fn deep_point(&mut self) -> Result<(Vec<f64>, f64), SolveError> {
        let (m, nt) = (self.cx.ld.n_constraints(), self.cx.ld.dm.ncols());
        let sens: Vec<f64> = (0..m).map(|i| self.cx.ld.dm.row(i).norm()).collect();
        let bx = self.cx.region.clone();
        let cap = 0.5
            * bx.lo
                .iter()
                .zip(&bx.hi)
                .map(|(l, h)| h - l)
                .fold(f64::INFINITY, f64::min);
        let mut cuts: Vec<(Vec<f64>, f64)> = Vec::new();
        for _ in 0..DEEP_POINT_CUTS {
            // max s over the cuts and the shrunk box, s ≤ cap.
            let rows = cuts.len() + 2 * nt + 1;
            let mut a = DMatrix::zeros(rows, nt + 1);
            let mut b = Vec::with_capacity(rows);
            for (k, (row, rhs)) in cuts.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    a[(k, j)] = *v;
                }
                b.push(*rhs);
            }
            let base = cuts.len();
            for j in 0..nt {
                a[(base + 2 * j, j)] = 1.0;
                a[(base + 2 * j, nt)] = 1.0;
                b.push(bx.hi[j]);
                a[(base + 2 * j + 1, j)] = -1.0;
                a[(base + 2 * j + 1, nt)] = 1.0;
                b.push(-bx.lo[j]);
            }
            a[(rows - 1, nt)] = 1.0;
            b.push(cap);
            let mut q = vec![0.0; nt + 1];
            q[nt] = -1.0;
            self.stats.lps += 1;
            let sol = self.backend.solve(None, &q, &a, &b)?;
            if sol.status != QpStatus::Optimal {
                break;
            }
            let (theta, depth) = (sol.x[..nt].to_vec(), sol.x[nt]);
            if depth < -DEEP_POINT_EMPTY {
                return Err(SolveError::InfeasibleEverywhere);
            }
            let s = depth.max(0.0);
            let rhs: Vec<f64> = self
                .cx
                .ld
                .rhs(&theta)
                .iter()
                .zip(&sens)
                .map(|(r, d)| r - s * d)
                .collect();
            self.stats.qps += 1;
            match self.cx.ldp.solve(&rhs, &[]) {
                Ldp::Optimal { .. } => return Ok((theta, depth)),
                Ldp::Infeasible { certificate: y } => {
                    let ld = &self.cx.ld;
                    let mut row: Vec<f64> = (0..nt)
                        .map(|j| -(0..m).map(|i| y[i] * ld.dm[(i, j)]).sum::<f64>())
                        .collect();
                    row.push((0..m).map(|i| y[i] * sens[i]).sum());
                    let mut rhs: f64 = (0..m).map(|i| y[i] * ld.d[i]).sum();
                    let norm = geometry::dot(&row, &row).sqrt();
                    if norm <= 0.0 || !norm.is_finite() {
                        // No θ or s in it: y proves the rows infeasible
                        // for every θ (yᵀd < 0).
                        return Err(SolveError::InfeasibleEverywhere);
                    }
                    row.iter_mut().for_each(|v| *v /= norm);
                    rhs /= norm;
                    cuts.push((row, rhs));
                }
                Ldp::Stalled => break,
            }
        }
        self.deep_point_lp().map(|t| (t, 0.0))
    }

    /// [`Explorer::deep_point`] by one LP (Clarabel): the fallback when the
    /// active-set solver stalls.
    fn deep_point_lp(&mut self) -> Result<Vec<f64>, SolveError> {
        let mp = self.cx.mp;
        let bx = &self.cx.region;
        let (nz, nt, m) = (mp.n_z(), mp.n_theta(), mp.n_constraints());
        let cols = nz + nt + 1;
        let mut a = DMatrix::zeros(m + 2 * nt + 1, cols);
        let mut b = Vec::with_capacity(m + 2 * nt + 1);
        for i in 0..m {
            let norm = (mp.g.row(i).norm_squared() + mp.s.row(i).norm_squared())
                .sqrt()
                .max(f64::MIN_POSITIVE);
            for j in 0..nz {
                a[(i, j)] = mp.g[(i, j)] / norm;
            }
            for j in 0..nt {
                a[(i, nz + j)] = -mp.s[(i, j)] / norm;
            }
            a[(i, cols - 1)] = 1.0;
            b.push(mp.w[i] / norm);
        }
        for j in 0..nt {
            a[(m + 2 * j, nz + j)] = 1.0;
            b.push(bx.hi[j]);
            a[(m + 2 * j + 1, nz + j)] = -1.0;
            b.push(-bx.lo[j]);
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

    /// Solves the QP at θ (exactly, by the active-set solver; by Clarabel
    /// if that stalls) and adds the region of its optimal active set, or of
    /// that set without one weakly active member when the set's own region
    /// is lower-dimensional. An infeasible QP leaves its Farkas certificate
    /// in [`Explorer::last_certificate`].
    fn seed_at(&mut self, theta: &[f64]) -> Result<Option<usize>, SolveError> {
        self.stats.qps += 1;
        self.last_seed_infeasible = false;
        self.last_certificate = None;
        let rhs = self.cx.ld.rhs(theta);
        let basis = match self.cx.ldp.solve(&rhs, &[]) {
            Ldp::Optimal { active, lambda, .. } => {
                // Weakest multipliers first among the sets without one.
                let mut order: Vec<usize> = (0..active.len()).collect();
                order.sort_by(|&i, &j| lambda[i].total_cmp(&lambda[j]).then(i.cmp(&j)));
                let mut tries = vec![active.clone()];
                for k in order {
                    let mut t = active.clone();
                    t.remove(k);
                    tries.push(t);
                }
                // Rows the solver holds satisfied within its tolerance
                // (relative to |b|, so coarse beside bounds of 1e7) that the
                // set's own region says are violated at θ: the region
                // containing θ may have them active too.
                if let Some(data) = self.cx.ld.region(&active) {
                    for (a, b, label) in &data.rows {
                        let Label::Primal(j) = label else { continue };
                        if b - geometry::dot(a, theta) >= 0.0 {
                            continue;
                        }
                        let mut grown = active.clone();
                        grown.push(*j);
                        grown.sort_unstable();
                        for drop in std::iter::once(None).chain(active.iter().map(Some)) {
                            let mut t = grown.clone();
                            if let Some(i) = drop {
                                t.retain(|x| x != i);
                            }
                            if self.cx.ld.licq(&t) && !tries.contains(&t) {
                                tries.push(t);
                            }
                        }
                    }
                }
                tries
            }
            Ldp::Infeasible { certificate } => {
                self.last_seed_infeasible = true;
                self.last_certificate = self.certificate_inequality(&certificate);
                return Ok(None);
            }
            Ldp::Stalled => match self.clarabel_basis(theta)? {
                Some(tries) => tries,
                None => return Ok(None),
            },
        };
        for set in basis {
            if let Some(idx) = self.try_set(set)? {
                if self.regions[idx].contains(theta, SEED_CONTAINS) {
                    return Ok(Some(idx));
                }
            }
        }
        Ok(None)
    }

    /// The valid inequality `a·θ ≤ b` of K that a Farkas certificate y of
    /// the least-distance rows gives: `yᵀM = 0`, `y ≥ 0`, so a feasible θ
    /// has `yᵀ(d + Dθ) ≥ 0`. None when it does not depend on θ.
    fn certificate_inequality(&self, y: &[f64]) -> Option<Outer> {
        let ld = &self.cx.ld;
        let nt = ld.dm.ncols();
        let a: Vec<f64> = (0..nt)
            .map(|j| -(0..y.len()).map(|i| y[i] * ld.dm[(i, j)]).sum::<f64>())
            .collect();
        let b: f64 = (0..y.len()).map(|i| y[i] * ld.d[i]).sum();
        let norm = geometry::dot(&a, &a).sqrt();
        let scale = y.iter().cloned().fold(0.0, f64::max);
        (norm > geometry::ZERO_NORMAL * scale.max(f64::MIN_POSITIVE)).then(|| Outer {
            a: a.iter().map(|x| x / norm).collect(),
            b: b / norm,
            proof: OuterProof::Qp,
        })
    }

    /// Records the inequality of K proved by the last seed, if it was
    /// infeasible: the facet (r, k) itself when the certificate's
    /// hyperplane is the facet's, else the certificate's own inequality.
    fn record_certificate(&mut self, r: usize, k: usize) {
        if !self.last_seed_infeasible {
            return;
        }
        let Some(cert) = self.last_certificate.take() else {
            return;
        };
        let (row, _) = &self.facet_rows[r][k];
        let same = (row.b - cert.b).abs() <= CERTIFICATE_MATCH
            && row
                .a
                .iter()
                .zip(&cert.a)
                .all(|(x, y)| (x - y).abs() <= CERTIFICATE_MATCH);
        self.outer.push(if same {
            Outer {
                a: row.a.clone(),
                b: row.b,
                proof: OuterProof::Qp,
            }
        } else {
            cert
        });
    }

    /// The seed's candidate sets from a Clarabel solve: the constraints it
    /// holds tight, a linearly independent subset by decreasing multiplier,
    /// then that basis without each member. None when infeasible.
    fn clarabel_basis(&mut self, theta: &[f64]) -> Result<Option<Vec<Vec<usize>>>, SolveError> {
        let mp = self.cx.mp;
        let (nz, m) = (mp.n_z(), mp.n_constraints());
        let (lin, rhs) = mp.qp_at(theta);
        let sol = self.backend.solve(Some(&mp.h), &lin, &mp.g, &rhs)?;
        self.last_seed_infeasible = sol.status == QpStatus::Infeasible;
        if sol.status != QpStatus::Optimal {
            return Ok(None);
        }
        let z = nalgebra::DVector::from_column_slice(&sol.x[..nz]);
        let gz = &mp.g * &z;
        let mut active: Vec<(usize, f64)> = (0..m)
            .filter(|&i| !self.cx.ld.param_only[i])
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
            if self.cx.ld.licq(&trial) {
                basis = trial;
            }
        }
        let mut tries = vec![basis.clone()];
        for k in 0..basis.len() {
            let mut t = basis.clone();
            t.remove(k);
            tries.push(t);
        }
        Ok(Some(tries))
    }

    /// Whether θ lies strictly beyond a proved supporting hyperplane of K.
    fn beyond_outer(&self, theta: &[f64]) -> bool {
        self.outer
            .iter()
            .any(|o| geometry::dot(&o.a, theta) > o.b + OUTER_MARGIN)
    }

    /// Records the outcome of a candidate; queues a new full-dimensional region.
    fn insert(
        &mut self,
        set: Vec<usize>,
        built: Option<Built>,
    ) -> Result<Option<usize>, SolveError> {
        self.stats.candidates += 1;
        let result = built.map(|b| {
            self.regions.push(b.region);
            self.facet_rows.push(b.facets);
            let tol = crate::tol::POINT_IN_REGION;
            let wide = Bounds {
                lo: b.hull.lo.iter().map(|x| x - tol).collect(),
                hi: b.hull.hi.iter().map(|x| x + tol).collect(),
            };
            self.index.insert(&wide);
            self.regions.len() - 1
        });
        self.seen.insert(set, result);
        if let Some(idx) = result {
            self.frontier.push(idx);
            self.check_limits()?;
        }
        Ok(result)
    }

    /// Region of one active set, built here (sequential path of the seeds).
    fn try_set(&mut self, set: Vec<usize>) -> Result<Option<usize>, SolveError> {
        if let Some(r) = self.seen.get(&set) {
            return Ok(*r);
        }
        let mut counts = Counts::default();
        let built = build_region(&self.cx, &mut *self.backend, &set, None, &mut counts)?;
        counts.add_to(&mut self.stats);
        self.insert(set, built)
    }

    /// Crosses the facets of every region of the frontier, wave by wave,
    /// until no new region appears.
    fn drain(&mut self, progress: Option<ProgressFn<'_>>) -> Result<(), SolveError> {
        while !self.frontier.is_empty() {
            self.check_limits()?;
            let wave = std::mem::take(&mut self.frontier);
            // 1. Candidates of every facet of the wave (cheap, algebraic).
            let mut counts = Counts::default();
            let mut per_facet: Vec<(usize, usize, Vec<Vec<usize>>)> = Vec::new();
            for &r in &wave {
                let set = self.regions[r].active_set.clone();
                for (k, (row, witness)) in self.facet_rows[r].iter().enumerate() {
                    if row.labels.iter().all(|l| matches!(l, Label::Param(_))) {
                        // A constraint on θ alone: beyond is infeasible.
                        self.outer.push(Outer {
                            a: row.a.clone(),
                            b: row.b,
                            proof: OuterProof::Param,
                        });
                        continue;
                    }
                    match candidates(&self.cx, &set, &row.labels, witness, &mut counts) {
                        Across::Candidates(cands) => per_facet.push((r, k, cands)),
                        // Proved: no QP needed to learn the far side is empty.
                        Across::Infeasible => self.outer.push(Outer {
                            a: row.a.clone(),
                            b: row.b,
                            proof: OuterProof::Farkas,
                        }),
                    }
                }
            }
            counts.add_to(&mut self.stats);
            // 2. New candidates, sorted, built in parallel, inserted in order.
            // Each new set keeps the first facet (in wave order) proposing it.
            let mut fresh: BTreeMap<Vec<usize>, Probe> = BTreeMap::new();
            for (r, k, cands) in &per_facet {
                for c in cands {
                    if !self.seen.contains_key(c) && !fresh.contains_key(c) {
                        let (row, witness) = &self.facet_rows[*r][*k];
                        let probe = Probe {
                            witness: witness.clone(),
                            normal: row.a.clone(),
                        };
                        fresh.insert(c.clone(), probe);
                    }
                }
            }
            let fresh: Vec<(Vec<usize>, Probe)> = fresh.into_iter().collect();
            let cx = &self.cx;
            let make = self.make_backend;
            // A wave of thousands of candidates takes longer than the time
            // limit's slack: each candidate reads the deadline first.
            let deadline = crate::deadline::Latch::new(
                std::time::Duration::try_from_secs_f64(self.opts.time_limit)
                    .ok()
                    .and_then(|d| self.start.checked_add(d)),
            );
            let built: Vec<Result<(Option<Built>, Counts), SolveError>> = fresh
                .par_iter()
                .map_init(make, |backend, (set, probe)| {
                    let mut c = Counts::default();
                    if deadline.passed() {
                        return Ok((None, c));
                    }
                    build_region(cx, &mut **backend, set, Some(probe), &mut c).map(|b| (b, c))
                })
                .collect();
            if deadline.passed() {
                return Err(self.time_limit_reached());
            }
            for ((set, _), res) in fresh.into_iter().zip(built) {
                let (b, c) = res?;
                c.add_to(&mut self.stats);
                self.insert(set, b)?;
            }
            // 3. Coverage: the point just across each facet must lie in a region.
            let step = FACET_STEP_REL * self.cx.region.diameter();
            let mut uncovered = Vec::new();
            for (r, k, cands) in &per_facet {
                let (row, witness) = &self.facet_rows[*r][*k];
                let out: Vec<f64> = witness
                    .iter()
                    .zip(&row.a)
                    .map(|(w, a)| w + step * a)
                    .collect();
                if !self.cx.region.contains(&out) {
                    continue;
                }
                let covered = cands.iter().any(|c| {
                    matches!(self.seen.get(c), Some(Some(i))
                        if self.regions[*i].contains(&out, crate::tol::POINT_IN_REGION))
                });
                if !covered && !self.beyond_outer(&out) && self.locate(&out).is_none() {
                    uncovered.push((*r, *k, out));
                }
            }
            for (r, k, out) in uncovered {
                if self.beyond_outer(&out) || self.locate(&out).is_some() {
                    continue;
                }
                self.seed_at(&out)?;
                self.record_certificate(r, k);
            }
            if let Some(p) = progress {
                p(self.regions.len(), self.frontier.len());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every supporting hyperplane of K that a solve records, by Farkas
    /// certificate or by QP, has the online QP infeasible at every sampled
    /// point beyond it (the solve skips QPs there on that ground), and the
    /// certificates do occur on specs with a feasibility boundary.
    #[test]
    fn proved_supporting_hyperplanes_have_only_infeasible_points_beyond() {
        for name in ["double_integrator", "coupled_masses"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../specs")
                .join(format!("{name}.json"));
            let problem = crate::pipeline::load_problem(&path).expect("shipped spec");
            let make = || -> Box<dyn QpBackend + Send> { Box::new(crate::qp::default_backend()) };
            let opts = ExploreOptions::default();
            let mp = problem.mpqp().expect("an MPC spec");
            let mut ex = Explorer::new(mp, &make, &opts).expect("explorer");
            ex.run(None).expect("solve");
            let farkas = ex
                .outer
                .iter()
                .filter(|o| o.proof == OuterProof::Farkas)
                .count();
            assert!(farkas > 0, "{name}: no Farkas certificate recorded");
            let mut backend = crate::qp::default_backend();
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let mut beyond = 0;
            for _ in 0..3000 {
                let p = ex.random_point(&mut rng);
                if !ex.beyond_outer(&p) {
                    continue;
                }
                beyond += 1;
                let (lin, rhs) = mp.qp_at(&p);
                let sol = backend.solve(Some(&mp.h), &lin, &mp.g, &rhs).expect("qp");
                assert_ne!(sol.status, QpStatus::Optimal, "{name}: feasible at {p:?}");
            }
            assert!(beyond > 20, "{name}: only {beyond} points beyond");
        }
    }
}
