//! The pipeline from a spec file to its explicit law, each stage a plain value.

use std::path::Path;

use nalgebra::DMatrix;

use crate::error::{Error, SolveError};
use crate::explore::{self, ExploreOptions, ProgressFn};
use crate::ir::{ControllerKind, ExplicitLaw, Provenance};
use crate::model::{self, DiscreteModel, ModelError};
use crate::mpqp::{self, MpcData, Mpqp};
use crate::partition::{AffineLaw, CriticalRegion, Partition, SolveStats};
use crate::spec::{self, Problem as SpecProblem, Spec, Terminal};

/// Solver options of `build`, `eval`, `verify` and `regen`.
pub type SolveOptions = ExploreOptions;

/// A spec with its model and its condensed mpQP.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The validated spec.
    pub spec: Spec,
    /// The discrete model (None for a raw mpQP spec).
    pub model: Option<DiscreteModel>,
    /// State weight Q (model specs).
    pub q: Option<DMatrix<f64>>,
    /// Input weight R (model specs).
    pub r: Option<DMatrix<f64>>,
    /// Terminal weight P (model specs).
    pub p: Option<DMatrix<f64>>,
    /// The DLQR gain (DLQR specs).
    pub lqr: Option<model::Lqr>,
    /// The condensed mpQP (for a DLQR spec: empty, see [`Problem::is_dlqr`]).
    pub mpqp: Mpqp,
}

impl Problem {
    /// Whether this is a DLQR spec (one region, no mpQP to solve).
    pub fn is_dlqr(&self) -> bool {
        self.spec.controller == ControllerKind::Dlqr
    }
}

fn model_error(spec: &Spec, e: ModelError) -> Error {
    let path = match e {
        ModelError::NotStabilisable { .. } if spec.controller == ControllerKind::Mpc => {
            "weights.terminal"
        }
        _ => "model",
    };
    Error::Spec(spec.error(path, e.to_string()))
}

/// The JSON path that a failed discretisation blames: the sampling time of
/// a continuous model (the dynamics themselves are bounded by the spec's
/// validation), or the model.
fn discretisation_path(model: &spec::ModelSpec) -> &'static str {
    match model {
        spec::ModelSpec::Discrete { .. } => "model",
        _ => "model.ts",
    }
}

/// The first non-finite matrix of a condensed problem (the model's powers
/// `Aᵏ`, k up to the horizon, can overflow although `A` is bounded).
fn non_finite_part(mp: &Mpqp) -> Option<&'static str> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    [
        ("H", mp.h.as_slice()),
        ("F", mp.f.as_slice()),
        ("c", mp.c.as_slice()),
        ("G", mp.g.as_slice()),
        ("w", mp.w.as_slice()),
        ("S", mp.s.as_slice()),
    ]
    .into_iter()
    .find(|(_, v)| !finite(v))
    .map(|(name, _)| name)
}

/// Reads, validates and condenses the spec at `path`.
pub fn load_problem(path: &Path) -> Result<Problem, Error> {
    let spec = spec::load(path)?;
    problem_of(spec)
}

/// Condenses a validated spec.
pub fn problem_of(spec: Spec) -> Result<Problem, Error> {
    let (lo, hi) = (spec.region_min.clone(), spec.region_max.clone());
    match &spec.problem {
        SpecProblem::Mpqp(raw) => {
            let mpqp = Mpqp {
                h: raw.h.clone(),
                f: raw.f.clone(),
                c: raw.c.clone(),
                g: raw.g.clone(),
                w: raw.w.clone(),
                s: raw.s.clone(),
                n_out: raw.outputs,
                theta_min: lo,
                theta_max: hi,
            };
            Ok(Problem {
                spec,
                model: None,
                q: None,
                r: None,
                p: None,
                lqr: None,
                mpqp,
            })
        }
        SpecProblem::Mpc(m) => {
            let dm = model::discretise(&m.model).map_err(|e| {
                Error::Spec(spec.error(discretisation_path(&m.model), e.to_string()))
            })?;
            let (lqr, p) = match (&spec.controller, &m.terminal) {
                (ControllerKind::Dlqr, _) | (_, Terminal::Lqr) => {
                    let l =
                        model::dlqr(&dm.a, &dm.b, &m.q, &m.r).map_err(|e| model_error(&spec, e))?;
                    let p = l.p.clone();
                    (Some(l), p)
                }
                (_, Terminal::Q) => (None, m.q.clone()),
                (_, Terminal::Matrix(p)) => (None, p.clone()),
            };
            let mpqp = if spec.controller == ControllerKind::Dlqr {
                // A one-step problem whose law is never solved for; kept so
                // that `Problem.mpqp` always has the right dimensions.
                Mpqp {
                    h: DMatrix::identity(dm.b.ncols(), dm.b.ncols()),
                    f: DMatrix::zeros(dm.b.ncols(), dm.a.nrows()),
                    c: nalgebra::DVector::zeros(dm.b.ncols()),
                    g: DMatrix::zeros(0, dm.b.ncols()),
                    w: nalgebra::DVector::zeros(0),
                    s: DMatrix::zeros(0, dm.a.nrows()),
                    n_out: dm.b.ncols(),
                    theta_min: lo,
                    theta_max: hi,
                }
            } else {
                mpqp::condense(
                    &MpcData {
                        model: &dm,
                        horizon: m.horizon,
                        q: &m.q,
                        r: &m.r,
                        p: &p,
                        u_min: &m.u_min,
                        u_max: &m.u_max,
                        x_min: &m.x_min,
                        x_max: &m.x_max,
                    },
                    lo,
                    hi,
                )
            };
            if let Some(part) = non_finite_part(&mpqp) {
                return Err(Error::Spec(spec.error(
                    "horizon",
                    format!(
                        "the condensed problem's {part} overflows: the model's powers A^k \
                         up to the horizon grow beyond floating point (shorten the horizon \
                         or rescale the model)"
                    ),
                )));
            }
            Ok(Problem {
                q: Some(m.q.clone()),
                r: Some(m.r.clone()),
                p: Some(p),
                spec: spec.clone(),
                model: Some(dm),
                lqr,
                mpqp,
            })
        }
    }
}

/// The one-region partition of a DLQR law `u = -K x` over the box.
pub fn dlqr_partition(problem: &Problem, lqr: &model::Lqr) -> Partition {
    let (m, n) = lqr.k.shape();
    let lo = &problem.spec.region_min;
    let hi = &problem.spec.region_max;
    let center: Vec<f64> = lo.iter().zip(hi).map(|(l, h)| 0.5 * (l + h)).collect();
    let radius = lo
        .iter()
        .zip(hi)
        .map(|(l, h)| 0.5 * (h - l))
        .fold(f64::INFINITY, f64::min);
    Partition {
        n_theta: n,
        n_out: m,
        theta_min: lo.clone(),
        theta_max: hi.clone(),
        regions: vec![CriticalRegion {
            active_set: vec![],
            halfspaces: vec![],
            law: AffineLaw {
                f: (0..m)
                    .flat_map(|i| (0..n).map(move |j| (i, j)))
                    .map(|(i, j)| -lqr.k[(i, j)])
                    .collect(),
                g: vec![0.0; m],
            },
            interior_point: center,
            inscribed_radius: radius,
            bounds: None,
        }],
        boundary: Vec::new(),
        stats: SolveStats::default(),
    }
}

/// Solves a problem into its partition.
pub fn solve(
    problem: &Problem,
    opts: &SolveOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<Partition, Error> {
    if let (true, Some(lqr)) = (problem.is_dlqr(), &problem.lqr) {
        return Ok(dlqr_partition(problem, lqr));
    }
    let make =
        || -> Box<dyn crate::qp::QpBackend + Send> { Box::new(crate::qp::default_backend()) };
    explore::explore(&problem.mpqp, &make, opts, progress).map_err(|e| match e {
        SolveError::InfeasibleEverywhere => {
            let path = match problem.spec.problem {
                SpecProblem::Mpqp(_) => "mpqp",
                SpecProblem::Mpc(_) => "constraints",
            };
            Error::Spec(problem.spec.error(
                path,
                "the problem is infeasible for every initial state in the region box",
            ))
        }
        SolveError::NoInterior => {
            let path = match problem.spec.problem {
                SpecProblem::Mpqp(_) => "mpqp",
                SpecProblem::Mpc(_) => "constraints",
            };
            Error::Spec(problem.spec.error(
                path,
                "the problem is feasible only on a set without interior in the region box \
                 (lower-dimensional: e.g. constraints that hold with equality), so no \
                 critical region is full-dimensional",
            ))
        }
        other => Error::Solve {
            file: problem.spec.file.clone(),
            source: other,
        },
    })
}

/// The provenance record of a spec.
pub fn provenance(spec: &Spec) -> Provenance {
    Provenance {
        name: spec.name.clone(),
        spec_file: spec.file.clone(),
        spec_hash: spec.hash.clone(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
    }
}

/// Spec file → explicit law.
pub fn build_law(path: &Path, opts: &SolveOptions) -> Result<ExplicitLaw, Error> {
    let problem = load_problem(path)?;
    law_of(&problem, opts, None)
}

/// Problem → explicit law, checked against its partition
/// ([`crate::check::check_law`]) before it is returned.
pub fn law_of(
    problem: &Problem,
    opts: &SolveOptions,
    progress: Option<ProgressFn<'_>>,
) -> Result<ExplicitLaw, Error> {
    let partition = solve(problem, opts, progress)?;
    // The tree gets what is left of the time limit, and its memory budget.
    let left = (opts.time_limit - partition.stats.seconds).max(0.0);
    let budget = crate::tree::TreeBudget {
        deadline: deadline_after(left),
        ..Default::default()
    };
    let build = |method| {
        ExplicitLaw::from_partition_within(
            provenance(&problem.spec),
            problem.spec.controller,
            problem.spec.float,
            &partition,
            &crate::tree::TreeBudget { method, ..budget },
        )
        .map_err(|source| Error::Solve {
            file: problem.spec.file.clone(),
            source,
        })
    };
    let law = build(crate::tree::TreeMethod::Auto)?;
    // No law leaves here unchecked against the partition it came from.
    // Where thin regions defeat one tree construction the other may hold
    // them: a law the check refuses gets the other construction once.
    let within = budget.deadline.map(|d| (d, opts.time_limit));
    let law = match crate::check::check_law_within(problem, &partition, &law, within) {
        Ok(_) => law,
        Err(first @ Error::Verification(_)) => {
            let other = if law.tree.stats.classified {
                crate::tree::TreeMethod::Vertex
            } else {
                crate::tree::TreeMethod::Classified
            };
            if other == crate::tree::TreeMethod::Vertex
                && law.n_x > crate::tree::VERTEX_TREE_MAX_DIM
            {
                return Err(first);
            }
            let retry = build(other)?;
            match crate::check::check_law_within(problem, &partition, &retry, within) {
                Ok(_) => {}
                Err(stop @ Error::Solve { .. }) => return Err(stop),
                Err(_) => return Err(first),
            }
            retry
        }
        Err(e) => return Err(e),
    };
    Ok(law)
}

/// The instant by which a build that starts now must end under a time
/// limit of `limit` seconds (`None` when it does not fit an instant: no
/// deadline in effect).
pub fn deadline_after(limit: f64) -> Option<std::time::Instant> {
    std::time::Duration::try_from_secs_f64(limit.max(0.0))
        .ok()
        .and_then(|d| std::time::Instant::now().checked_add(d))
}

/// The emission plan and the module of `law`, held to the build's
/// `deadline` (from [`deadline_after`] of `limit` seconds): the grid search
/// reads the clock as it goes, the emission is read after it, and a passed
/// deadline is [`SolveError::TimeLimit`] with nothing emitted.
pub fn emit_within(
    problem: &Problem,
    law: &ExplicitLaw,
    deadline: Option<std::time::Instant>,
    limit: f64,
) -> Result<(crate::emit::EmitPlan, String), Error> {
    let late = || Error::Solve {
        file: problem.spec.file.clone(),
        source: SolveError::TimeLimit {
            seconds: limit,
            regions: law.regions.len(),
        },
    };
    let plan = law.emit_plan_within(deadline).map_err(|_| late())?;
    let module = crate::emit::emit_module_with(law, &plan)?;
    if deadline.is_some_and(|d| std::time::Instant::now() > d) {
        return Err(late());
    }
    Ok((plan, module))
}
