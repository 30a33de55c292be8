//! The pipeline from a spec file to its explicit law, each stage a plain value.

use std::borrow::Cow;
use std::path::Path;

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, SolveError};
use crate::explore::{self, ExploreOptions, ProgressFn};
use crate::ir::{self, ExplicitLaw, Provenance};
use crate::model::{self, DiscreteModel, ModelError};
use crate::mpqp::{self, Mpqp};
use crate::partition::{AffineLaw, CriticalRegion, Partition, SolveStats};
use crate::spec::{self, ControllerKind, FloatKind, Formulation, MpcSpec, Spec, Terminal};
use crate::tree::{TreeBudget, TreeStop};

/// Solver options of `build`, `eval`, `verify` and `regen`.
pub type SolveOptions = ExploreOptions;

/// What can be solved, with the data its solution needs.
#[derive(Debug, Clone)]
pub enum Solvable {
    /// Explicit MPC: the discrete model and the condensed mpQP over the
    /// region box.
    Mpc {
        /// The discrete model.
        model: DiscreteModel,
        /// The terminal weight P it was condensed with
        /// ([`terminal_weight`]).
        terminal_weight: DMatrix<f64>,
        /// The condensed mpQP.
        mpqp: Mpqp,
    },
    /// DLQR: the discrete model and its infinite-horizon LQR, whose law is
    /// one region over the box (no mpQP).
    Dlqr {
        /// The discrete model.
        model: DiscreteModel,
        /// The gain and the Riccati solution.
        lqr: model::Lqr,
    },
    /// A raw mpQP spec's mpQP.
    Mpqp(Mpqp),
}

/// A validated spec and what it asks to solve.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The validated spec.
    pub spec: Spec,
    /// What its law is the solution of.
    pub solvable: Solvable,
}

impl Problem {
    /// Whether this is a DLQR spec (one region, no mpQP to solve).
    pub fn is_dlqr(&self) -> bool {
        matches!(self.solvable, Solvable::Dlqr { .. })
    }

    /// The mpQP to solve (none for a DLQR spec).
    pub fn mpqp(&self) -> Option<&Mpqp> {
        match &self.solvable {
            Solvable::Mpc { mpqp, .. } | Solvable::Mpqp(mpqp) => Some(mpqp),
            Solvable::Dlqr { .. } => None,
        }
    }

    /// The discrete model (none for a raw mpQP spec).
    pub fn model(&self) -> Option<&DiscreteModel> {
        match &self.solvable {
            Solvable::Mpc { model, .. } | Solvable::Dlqr { model, .. } => Some(model),
            Solvable::Mpqp(_) => None,
        }
    }

    /// The LQR of a DLQR spec.
    pub fn lqr(&self) -> Option<&model::Lqr> {
        match &self.solvable {
            Solvable::Dlqr { lqr, .. } => Some(lqr),
            _ => None,
        }
    }

    /// The closed loop in the law's parameters: `θ⁺ = M θ + N u`, with `u`
    /// the law's output at `θ` (`(M, N)`, `n_θ × n_θ` and `n_θ × n_u`):
    /// `x⁺ = A x + B u`, the previous input becomes `u`, the reference
    /// stays. None for a raw mpQP, which has no dynamics.
    pub fn closed_loop_map(&self) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        let model = self.model()?;
        let (n, m) = (model.a.nrows(), model.b.ncols());
        let layout = self.spec.parameters();
        let nt = layout.len();
        let mut mm = DMatrix::zeros(nt, nt);
        let mut nn = DMatrix::zeros(nt, m);
        mm.view_mut((0, 0), (n, n)).copy_from(&model.a);
        nn.view_mut((0, 0), (n, m)).copy_from(&model.b);
        for (i, j) in layout.previous_input_range().enumerate() {
            nn[(j, i)] = 1.0;
        }
        for j in layout.reference_range() {
            mm[(j, j)] = 1.0;
        }
        Some((mm, nn))
    }

    /// An explicit-MPC spec's data, its discrete model and its terminal
    /// weight (none for a raw mpQP or a DLQR spec).
    pub fn mpc(&self) -> Option<(&MpcSpec, &DiscreteModel, &DMatrix<f64>)> {
        match (&self.solvable, &self.spec.formulation) {
            (
                Solvable::Mpc {
                    model,
                    terminal_weight,
                    ..
                },
                Formulation::Mpc(m),
            ) => Some((m, model, terminal_weight)),
            _ => None,
        }
    }

    /// The MPC objective of the decision vector `z` at parameter `theta`,
    /// with the terms in `theta` alone that the mpQP leaves out
    /// (`docs/spec-format.md`, "The problem that a spec means" and its
    /// extensions): the value function at the optimum. None for a raw
    /// mpQP or a DLQR spec.
    pub fn mpc_cost(&self, theta: &[f64], z: &[f64]) -> Option<f64> {
        let (m, model, p) = self.mpc()?;
        let (n, nu) = (model.a.nrows(), model.b.ncols());
        let costs = Costs::new(m, &self.spec.parameters(), theta);
        let mut x = DVector::from_column_slice(&theta[..n]);
        let mut prev = costs.previous.clone();
        let mut cost = 0.0;
        for k in 0..m.horizon {
            let j = k.min(m.control_horizon - 1);
            let u = DVector::from_column_slice(&z[j * nu..(j + 1) * nu]);
            cost += costs.stage(&x, &u, prev.as_ref());
            prev = prev.map(|_| u.clone());
            x = &model.a * &x + &model.b * &u;
        }
        let end = if m.terminal == Terminal::Lqr {
            x.clone()
        } else {
            costs.error(&x)
        };
        cost += end.dot(&(p * &end));
        if let Some(s) = &m.soft {
            let eps = z.get(m.control_horizon * nu).copied().unwrap_or(0.0);
            cost += s.linear * eps + s.quadratic * eps * eps;
        }
        Some(cost)
    }

    /// The stage cost `ℓ(θ, u)` of the first step (`eᵀQe + uᵀRu + Δuᵀ
    /// R_Δ Δu`), by which the value function decreases at least along the
    /// closed loop when a terminal set and the LQR terminal weight make
    /// that provable. None for a raw mpQP or a DLQR spec.
    pub fn stage_cost(&self, theta: &[f64], u: &[f64]) -> Option<f64> {
        let (m, model, _) = self.mpc()?;
        let n = model.a.nrows();
        let costs = Costs::new(m, &self.spec.parameters(), theta);
        let x = DVector::from_column_slice(&theta[..n]);
        let u = DVector::from_column_slice(u);
        Some(costs.stage(&x, &u, costs.previous.as_ref()))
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

/// The stage terms of an MPC spec's cost at one parameter.
struct Costs<'a> {
    mpc: &'a MpcSpec,
    /// The reference r (none: the cost weighs C x, or x).
    reference: Option<DVector<f64>>,
    /// The previous input u_{−1}, where it is a parameter.
    previous: Option<DVector<f64>>,
}

impl<'a> Costs<'a> {
    fn new(mpc: &'a MpcSpec, layout: &spec::Parameters, theta: &[f64]) -> Self {
        let part = |r: std::ops::Range<usize>| {
            (!r.is_empty()).then(|| DVector::from_column_slice(&theta[r]))
        };
        Costs {
            mpc,
            reference: part(layout.reference_range()),
            previous: part(layout.previous_input_range()),
        }
    }

    /// The tracking error `C x − r` (x without an output).
    fn error(&self, x: &DVector<f64>) -> DVector<f64> {
        let y = match &self.mpc.output {
            Some(o) => &o.c * x,
            None => x.clone(),
        };
        match &self.reference {
            Some(r) => y - r,
            None => y,
        }
    }

    /// `eᵀQe + uᵀRu + Δuᵀ R_Δ Δu`, Δu = u − `prev`.
    fn stage(&self, x: &DVector<f64>, u: &DVector<f64>, prev: Option<&DVector<f64>>) -> f64 {
        let e = self.error(x);
        let mut cost = e.dot(&(&self.mpc.q * &e)) + u.dot(&(&self.mpc.r * u));
        if let (Some(rd), Some(prev)) = (&self.mpc.r_delta, prev) {
            let du = u - prev;
            cost += du.dot(&(rd * &du));
        }
        cost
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
    load_problem_within(path, None)
}

/// [`load_problem`] held to a deadline and its limit in seconds (`--time-limit`):
/// the terminal set's computation stops with [`SolveError::TimeLimit`] when
/// the deadline passes.
pub fn load_problem_within(path: &Path, within: crate::verify::Deadline) -> Result<Problem, Error> {
    let spec = spec::load(path)?;
    problem_of_within(spec, within)
}

/// The terminal weight P that an MPC spec's `weights.terminal` names, for
/// its discrete model: the stabilising Riccati solution of A, B, the state
/// weight ([`MpcSpec::state_weight`]) and R, weighing x_N; or Q, or the
/// given matrix, weighing the terminal tracking error (x_N, or C x_N − r
/// with an output).
pub fn terminal_weight<'a>(
    mpc: &'a MpcSpec,
    model: &DiscreteModel,
) -> Result<Cow<'a, DMatrix<f64>>, ModelError> {
    Ok(match &mpc.terminal {
        Terminal::Lqr => {
            Cow::Owned(model::dlqr(&model.a, &model.b, &mpc.state_weight(), &mpc.r)?.p)
        }
        Terminal::Q => Cow::Borrowed(&mpc.q),
        Terminal::Matrix(p) => Cow::Borrowed(p),
    })
}

/// The terminal constraint that an MPC spec's `terminal_set` names:
/// for `"lqr_admissible"`, the maximal output-admissible set of the LQR
/// closed loop `x⁺ = (A − BK) x` (gain of A, B, the state weight and R)
/// under the state bounds, the input bounds (u = −Kx) and the mixed rows.
///
/// The computation stops with [`SolveError::TimeLimit`] when the deadline of
/// `within` (a deadline and its limit in seconds) passes.
pub fn terminal_constraint(
    spec: &Spec,
    mpc: &MpcSpec,
    model: &DiscreteModel,
    within: crate::verify::Deadline,
) -> Result<Option<mpqp::TerminalConstraint>, Error> {
    let Some(spec::TerminalSet::LqrAdmissible) = mpc.terminal_set else {
        return Ok(None);
    };
    let fail = |message: String| Error::Spec(spec.error("terminal_set", message));
    let lqr = model::dlqr(&model.a, &model.b, &mpc.state_weight(), &mpc.r)
        .map_err(|e| fail(format!("the LQR gain: {e}")))?;
    let (n, m) = (model.a.nrows(), model.b.ncols());
    let a_cl = &model.a - &model.b * &lqr.k;
    // Output rows y = C_y x with both-sided bounds, named for errors.
    let mut rows: Vec<(Vec<f64>, f64, String)> = Vec::new();
    // `key` is the bound's spec key with `{}` for `min`/`max`.
    let mut bounded = |c: Vec<f64>, lo: Option<f64>, hi: Option<f64>, key: String| {
        if let Some(h) = hi {
            rows.push((c.clone(), h, key.replace("{}", "max")));
        }
        if let Some(l) = lo {
            rows.push((c.iter().map(|v| -v).collect(), -l, key.replace("{}", "min")));
        }
    };
    for i in 0..n {
        let mut e = vec![0.0; n];
        e[i] = 1.0;
        bounded(
            e,
            mpc.x_min[i],
            mpc.x_max[i],
            format!("constraints.x_{{}}[{i}]"),
        );
    }
    for i in 0..m {
        let minus_k: Vec<f64> = lqr.k.row(i).iter().map(|v| -v).collect();
        bounded(
            minus_k,
            mpc.u_min[i],
            mpc.u_max[i],
            format!("constraints.u_{{}}[{i}]"),
        );
    }
    if let Some(mx) = &mpc.mixed {
        let rows_x = &mx.a_x - &mx.a_u * &lqr.k;
        for r in 0..rows_x.nrows() {
            let c: Vec<f64> = rows_x.row(r).iter().cloned().collect();
            bounded(
                c,
                mx.min[r],
                mx.max[r],
                format!("constraints.mixed row {r}: "),
            );
        }
    }
    if rows.is_empty() {
        return Ok(None);
    }
    let h = DMatrix::from_row_iterator(rows.len(), n, rows.iter().flat_map(|r| r.0.clone()));
    let b = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.1));
    let name = |row: usize| {
        rows.get(row)
            .map_or("a constraint".to_string(), |r| r.2.clone())
    };
    let deadline = within.map(|(d, _)| d);
    let set = crate::admissible::maximal_admissible_within(&a_cl, &h, &b, deadline).map_err(
        |e| match e {
            crate::admissible::AdmissibleError::TimeLimit { .. } => Error::Solve {
                file: spec.file.clone(),
                source: SolveError::TimeLimit {
                    seconds: within.map_or(0.0, |(_, limit)| limit),
                    regions: 0,
                },
            },
            crate::admissible::AdmissibleError::OutputUnbounded { row } => fail(format!(
                "{} bounds its quantity on one side only: the LQR admissible set needs both \
             bounds of every constrained state, input and mixed row",
                name(row)
            )),
            crate::admissible::AdmissibleError::OriginNotInterior { row, .. } => fail(format!(
                "the origin must lie strictly inside the constraints ({} excludes it)",
                name(row)
            )),
            other => fail(other.to_string()),
        },
    )?;
    Ok((set.h.nrows() > 0).then_some(mpqp::TerminalConstraint { h: set.h, b: set.b }))
}

/// Condenses a validated spec.
pub fn problem_of(spec: Spec) -> Result<Problem, Error> {
    problem_of_within(spec, None)
}

/// [`problem_of`] held to a deadline and its limit in seconds
/// ([`load_problem_within`]).
pub fn problem_of_within(spec: Spec, within: crate::verify::Deadline) -> Result<Problem, Error> {
    let solvable = match &spec.formulation {
        Formulation::Mpqp(mpqp) => Solvable::Mpqp(mpqp.clone()),
        Formulation::Mpc(m) => {
            let model = model::discretise(&m.model).map_err(|e| {
                Error::Spec(spec.error(discretisation_path(&m.model), e.to_string()))
            })?;
            if spec.controller == ControllerKind::Dlqr {
                let lqr = model::dlqr(&model.a, &model.b, &m.q, &m.r)
                    .map_err(|e| model_error(&spec, e))?;
                Solvable::Dlqr { model, lqr }
            } else {
                let p = terminal_weight(m, &model).map_err(|e| model_error(&spec, e))?;
                let terminal = terminal_constraint(&spec, m, &model, within)?;
                let mpqp = mpqp::condense(m, &model, &p, terminal.as_ref(), spec.region.clone());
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
                Solvable::Mpc {
                    model,
                    terminal_weight: p.into_owned(),
                    mpqp,
                }
            }
        }
    };
    Ok(Problem { spec, solvable })
}

/// The one-region partition of a DLQR law `u = -K x` over the box.
pub fn dlqr_partition(problem: &Problem, lqr: &model::Lqr) -> Partition {
    let (m, n) = lqr.k.shape();
    let (lo, hi) = (&problem.spec.region.lo, &problem.spec.region.hi);
    let center: Vec<f64> = lo.iter().zip(hi).map(|(l, h)| 0.5 * (l + h)).collect();
    let radius = lo
        .iter()
        .zip(hi)
        .map(|(l, h)| 0.5 * (h - l))
        .fold(f64::INFINITY, f64::min);
    Partition {
        n_theta: n,
        n_out: m,
        region: problem.spec.region.clone(),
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
    let mpqp = match &problem.solvable {
        Solvable::Dlqr { lqr, .. } => return Ok(dlqr_partition(problem, lqr)),
        Solvable::Mpc { mpqp, .. } | Solvable::Mpqp(mpqp) => mpqp,
    };
    let make =
        || -> Box<dyn crate::qp::QpBackend + Send> { Box::new(crate::qp::default_backend()) };
    explore::explore(mpqp, &make, opts, progress).map_err(|e| match e {
        SolveError::InfeasibleEverywhere => {
            let path = match problem.spec.formulation {
                Formulation::Mpqp(_) => "mpqp",
                Formulation::Mpc(_) => "constraints",
            };
            Error::Spec(problem.spec.error(
                path,
                "the problem is infeasible for every initial state in the region box",
            ))
        }
        SolveError::NoInterior => {
            let path = match problem.spec.formulation {
                Formulation::Mpqp(_) => "mpqp",
                Formulation::Mpc(_) => "constraints",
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

/// The explicit law of a partition with the default tree budget
/// ([`TreeBudget::default`]: memory only); see
/// [`law_from_partition_within`].
pub fn law_from_partition(
    provenance: Provenance,
    controller: ControllerKind,
    float: FloatKind,
    partition: &Partition,
) -> Result<ExplicitLaw, SolveError> {
    law_from_partition_within(
        provenance,
        controller,
        float,
        partition,
        &TreeBudget::default(),
    )
}

/// The explicit law of a partition: its region table with equal laws
/// shared ([`ir::region_table`]), the point-location tree over it built
/// within `budget` ([`crate::tree::build_tree`]; [`SolveError::TreeMemory`],
/// [`SolveError::TreeWork`] or [`SolveError::TimeLimit`] when it runs
/// out), both handed to the IR ([`ExplicitLaw::new`]).
pub fn law_from_partition_within(
    provenance: Provenance,
    controller: ControllerKind,
    float: FloatKind,
    partition: &Partition,
    budget: &TreeBudget,
) -> Result<ExplicitLaw, SolveError> {
    let start = std::time::Instant::now();
    let time_limit = || SolveError::TimeLimit {
        seconds: partition.stats.seconds + start.elapsed().as_secs_f64(),
        regions: partition.regions.len(),
    };
    let (regions, laws) =
        ir::region_table_within(partition, &crate::deadline::Latch::new(budget.deadline))
            .ok_or_else(time_limit)?;
    // A badly proportioned box gets its tree in unit-box coordinates
    // (`tree::frame`), its planes mapped back.
    let frame = crate::tree::frame::Frame::of(&partition.region);
    let built = match &frame {
        None => crate::tree::build_tree(
            &partition.region,
            &ir::tree_inputs(&regions),
            &partition.boundary,
            &laws,
            budget,
        ),
        Some(f) => crate::tree::build_tree(
            &f.unit_box(),
            &ir::tree_inputs(&f.regions_to_t(&regions)),
            &f.halfspaces_to_t(&partition.boundary),
            &f.laws_to_t(&laws),
            budget,
        )
        .map(|t| f.tree_to_theta(t)),
    };
    let tree = built.map_err(|stop| match stop {
        TreeStop::Memory(bytes) => SolveError::TreeMemory {
            bytes,
            regions: partition.regions.len(),
        },
        TreeStop::Work(tests) => SolveError::TreeWork {
            tests,
            regions: partition.regions.len(),
        },
        TreeStop::Time => time_limit(),
    })?;
    Ok(ExplicitLaw::new(
        provenance,
        controller,
        float,
        partition,
        (regions, laws),
        tree,
    ))
}

/// Spec file → explicit law.
pub fn build_law(path: &Path, opts: &SolveOptions) -> Result<ExplicitLaw, Error> {
    let within = deadline_after(opts.time_limit).map(|d| (d, opts.time_limit));
    let problem = load_problem_within(path, within)?;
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
    // The tree gets what is left of the time limit, its memory budget,
    // and `codegen.tree_effort` times the classified tree's work budget.
    let left = (opts.time_limit - partition.stats.seconds).max(0.0);
    let effort = problem.spec.tree_effort;
    let budget = crate::tree::TreeBudget {
        deadline: deadline_after(left),
        max_reaches: (effort > 1)
            .then(|| effort.saturating_mul(crate::tree::default_reaches(partition.regions.len()))),
        ..Default::default()
    };
    let build = |method| -> Result<ExplicitLaw, Error> {
        let mut law = law_from_partition_within(
            provenance(&problem.spec),
            problem.spec.controller,
            problem.spec.float,
            &partition,
            &crate::tree::TreeBudget { method, ..budget },
        )
        .map_err(|source| Error::Solve {
            file: problem.spec.file.clone(),
            source,
        })?;
        law.table_budget = problem.spec.table_bytes;
        Ok(law)
    };
    let asked = problem.spec.tree;
    let law = build(asked)?;
    // No law leaves here unchecked against the partition it came from.
    // Where thin regions defeat one tree construction the other may hold
    // them: a law the check refuses gets the other construction once,
    // unless the spec asked for this one (`codegen.tree`).
    let within = budget.deadline.map(|d| (d, opts.time_limit));
    let law = match crate::check::check_law_within(problem, &partition, &law, within) {
        Ok(_) => law,
        Err(first @ Error::Verification(_)) if asked == crate::tree::TreeMethod::Auto => {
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
