//! The `mpcgen` command line (`INTERFACES.md`): `build`, `eval`, `verify`,
//! `regen`, `inspect`, `plot`. One top-level error report, exit codes 0
//! success, 1 verification disagreement, 2 bad input, 3 solver stopped.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use crate::error::Error;
use crate::fsio::{print_stdout, stdout_error};
use crate::ir::ExplicitLaw;
use crate::pipeline::{self, SolveOptions};
use crate::progress::Progress;

/// Most exploration threads `--threads` may ask for: far more than any
/// machine's cores (the waves gain nothing past them), and few enough that
/// their stacks and allocator arenas stay a fraction of a gigabyte (an
/// unbounded count lets a typo spawn threads until the kernel kills the
/// process).
pub const MAX_THREADS: usize = 256;

/// Exact explicit MPC: spec → critical regions → no_std Rust.
#[derive(Debug, Parser)]
#[command(name = "mpcgen", version, about)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Arguments of `mpcgen inspect`.
#[derive(Debug, Clone, Args)]
pub struct InspectArgs {
    /// The law file (`NAME.law.json`).
    pub law: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also report the closed-loop certificate of the law (as `verify
    /// --closed-loop` computes it, from the law's tables) against this
    /// spec, the one the law was built from. A report: exit 0 whatever it
    /// finds (`verify --closed-loop` judges).
    #[arg(long, value_name = "SPEC")]
    pub closed_loop: Option<PathBuf>,
    /// Instead of the report, write FILE: a state on every walk of the
    /// law's tree from the root (a JSON array of states, as `eval --points`
    /// reads), rounded to the law's float type, for measuring every leaf's
    /// cost; prints how many walks and leaves it reaches.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["closed_loop", "json"])]
    pub leaf_points: Option<PathBuf>,
    /// With `--leaf-points`: stop with exit code 3 (nothing written) after
    /// this many seconds (one to a few LPs a walk: the slowest law of the
    /// seeded corpus takes ~30 s).
    #[arg(long, default_value_t = 3600.0, requires = "leaf_points")]
    pub time_limit: f64,
}

/// Solver limits shared by every command that solves.
#[derive(Debug, Clone, Args)]
pub struct SolveArgs {
    /// Stop with exit code 3 beyond this many critical regions.
    #[arg(long, default_value_t = 200_000)]
    pub max_regions: usize,
    /// Stop with exit code 3 after this many seconds of the command's work
    /// (the terminal set, solve, search tree, check, grid and emission; for
    /// `verify` the sampling too).
    #[arg(long, default_value_t = 3600.0)]
    pub time_limit: f64,
    /// Skip the seeded coverage pass after exploration.
    #[arg(long)]
    pub no_repair: bool,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
    /// Worker threads for the exploration (0: one per core; at most 256).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `--time-limit`: a positive number of seconds (NaN and 0 refused).
fn check_time_limit(seconds: f64) -> Result<(), Error> {
    if seconds.is_nan() || seconds <= 0.0 {
        return Err(Error::input(
            "--time-limit",
            "must be a positive number of seconds",
        ));
    }
    Ok(())
}

impl SolveArgs {
    /// The solver options these flags mean.
    pub fn options(&self) -> Result<SolveOptions, Error> {
        check_time_limit(self.time_limit)?;
        if self.max_regions == 0 {
            return Err(Error::input("--max-regions", "must be at least 1"));
        }
        if self.threads > MAX_THREADS {
            return Err(Error::input(
                "--threads",
                format!(
                    "{} is more than the {MAX_THREADS} threads allowed (0: one per core)",
                    self.threads
                ),
            ));
        }
        Ok(SolveOptions {
            max_regions: self.max_regions,
            time_limit: self.time_limit,
            repair: !self.no_repair,
            threads: self.threads,
            ..SolveOptions::default()
        })
    }
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Solve specs and write DIR/NAME.rs and DIR/NAME.law.json.
    Build {
        /// Spec files.
        #[arg(required = true)]
        specs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "generated/src")]
        out_dir: PathBuf,
        /// Also write DIR/NAME.h: the C declaration of the module's
        /// `extern "C"` entry point (defined by the `firmware` crate's
        /// static library).
        #[arg(long)]
        c_header: bool,
        /// Solver limits.
        #[command(flatten)]
        solve: SolveArgs,
    },
    /// Evaluate the explicit law at the points of a JSON file.
    Eval {
        /// Spec file (solved unless --law is given).
        spec: PathBuf,
        /// Points file: a JSON array of parameter vectors.
        #[arg(long)]
        points: PathBuf,
        /// Use this law file instead of solving.
        #[arg(long)]
        law: Option<PathBuf>,
        /// Solver limits.
        #[command(flatten)]
        solve: SolveArgs,
    },
    /// Compare the explicit law with an online QP solve at seeded points.
    Verify {
        /// Spec file.
        spec: PathBuf,
        /// Number of random points.
        #[arg(long, default_value_t = 10_000)]
        samples: usize,
        /// Seed of the points.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Use this law file instead of solving.
        #[arg(long)]
        law: Option<PathBuf>,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
        /// Check the partition only (no tree, no emitted code): for
        /// problems whose tree is too costly to build, e.g. large six-state ones.
        #[arg(long, conflicts_with = "law")]
        partition_only: bool,
        /// After the comparison, run the closed-loop certificate: is the
        /// law's feasible set invariant under x⁺ = A x + B u(x), and does
        /// the value function decrease along it (`--samples 0` skips the
        /// comparison). Exit code 4 when the set is not invariant.
        #[arg(long)]
        closed_loop: bool,
        /// Seeded points of the feasible set at which the certificate checks
        /// the decrease of the value function, besides every region vertex.
        #[arg(long, default_value_t = crate::certify::DEFAULT_DECREASE_SAMPLES, requires = "closed_loop")]
        closed_loop_samples: usize,
        /// Solver limits.
        #[command(flatten)]
        solve: SolveArgs,
    },
    /// Rebuild every specs/*.json into generated/ (or check it is current).
    Regen {
        /// Write nothing; exit non-zero if a committed file differs.
        #[arg(long)]
        check: bool,
        /// Spec directory.
        #[arg(long, default_value = "specs")]
        specs: PathBuf,
        /// Generated crate source directory.
        #[arg(long, default_value = "generated/src")]
        out_dir: PathBuf,
        /// Solver limits.
        #[command(flatten)]
        solve: SolveArgs,
    },
    /// Solve a spec's mpQP only (no tree, no emission) and print the solver's
    /// statistics as JSON: the solver benchmark's command.
    Solve {
        /// Spec file.
        spec: PathBuf,
        /// Solver limits.
        #[command(flatten)]
        solve: SolveArgs,
    },
    /// Print the condensed mpQP of a spec as JSON (h, f, c, g, w, s, box),
    /// for other solvers (the PPOPT benchmark reads it); a DLQR spec has
    /// none.
    ExportMpqp {
        /// Spec file.
        spec: PathBuf,
    },
    /// Statistics of a law file.
    Inspect(InspectArgs),
    /// SVG of a 2-D slice of a law's partition.
    Plot(crate::plot::PlotArgs),
}

/// Runs the command line and returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    // The command runs on a worker of rayon's pool, so the solver's waves
    // and the grid search's batches start on the thread that is already
    // running instead of handing each batch over and sleeping till it ends.
    match rayon::scope(|_| run(&cli.command)) {
        Ok(code) => code,
        Err(e) => {
            // Not eprintln!, which panics when standard error is a closed pipe.
            let _ = writeln!(std::io::stderr(), "mpcgen: {e}");
            e.exit_code()
        }
    }
}

pub use crate::fsio::write_atomic;
pub use crate::inspect::{read_law, read_law_for};

fn solve_with_progress(
    problem: &pipeline::Problem,
    args: &SolveArgs,
) -> Result<ExplicitLaw, Error> {
    let mut law = with_progress(args, |opts, report| {
        pipeline::law_of(problem, opts, Some(report))
    })?;
    // The spec's input bounds, model and gain, which `regen` records too.
    law.spec_facts = Some(crate::ir::SpecFacts::of(problem));
    Ok(law)
}

/// The partition alone, with the progress display.
fn solve_partition_with_progress(
    problem: &pipeline::Problem,
    args: &SolveArgs,
) -> Result<crate::partition::Partition, Error> {
    with_progress(args, |opts, report| {
        pipeline::solve(problem, opts, Some(report))
    })
}

/// Runs a solve with the options of `args` and the progress display.
fn with_progress<T>(
    args: &SolveArgs,
    run: impl FnOnce(&SolveOptions, crate::explore::ProgressFn<'_>) -> Result<T, Error>,
) -> Result<T, Error> {
    let opts = args.options()?;
    let progress = Progress::new(args.quiet);
    let report = |regions: usize, queue: usize| progress.update(regions, queue);
    let out = run(&opts, &report);
    progress.finish();
    out
}

/// One summary line of a built law with table sizes `t` (its
/// [`ExplicitLaw::table_stats`]).
pub fn summary(law: &ExplicitLaw, t: &crate::emit::TableStats) -> String {
    let regions = law.regions.len().max(1);
    format!(
        "{}: {} regions, {} unique laws, tree depth {}, {} table bytes, {:.3} s ({} LPs, {:.3} LPs/region, {} QPs)",
        law.provenance.name,
        law.regions.len(),
        law.laws.len(),
        t.depth,
        t.table_bytes,
        law.solve.seconds,
        law.solve.lps,
        law.solve.lps as f64 / regions as f64,
        law.solve.qps,
    )
}

/// One point of `mpcgen eval`'s output: the evaluation (`INTERFACES.md`),
/// why it has no value, and for an `f32` law what the emitted `f32`
/// module returns there.
#[derive(serde::Serialize)]
struct EvalPoint {
    #[serde(flatten)]
    eval: crate::ir::Evaluation,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<crate::ir::Infeasibility>,
    #[serde(skip_serializing_if = "Option::is_none")]
    f32: Option<Box<EvalPoint>>,
}

/// Prints the evaluations of `law` at `points` as one JSON array, point by
/// point (no copy of the whole output in memory).
fn print_evaluations(law: &ExplicitLaw, points: &[Vec<f64>]) -> Result<(), Error> {
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    out.write_all(b"[").map_err(stdout_error)?;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            out.write_all(b",").map_err(stdout_error)?;
        }
        let emitted = (law.float == crate::ir::FloatKind::F32).then(|| {
            Box::new(EvalPoint {
                eval: law.evaluate_emitted(p),
                reason: law.infeasibility(p, true),
                f32: None,
            })
        });
        let point = EvalPoint {
            eval: law.evaluate(p),
            reason: law.infeasibility(p, false),
            f32: emitted,
        };
        serde_json::to_writer(&mut out, &point).map_err(|e| match e.io_error_kind() {
            Some(_) => Error::input("(standard output)", e.to_string()),
            None => Error::Emit(e.to_string()),
        })?;
    }
    out.write_all(b"]\n").map_err(stdout_error)?;
    out.flush().map_err(stdout_error)
}

/// The output files of one built law: `(DIR/NAME.rs, DIR/NAME.law.json)`.
fn output_paths(out_dir: &Path, name: &str) -> [PathBuf; 2] {
    [
        out_dir.join(format!("{name}.rs")),
        out_dir.join(format!("{name}.law.json")),
    ]
}

/// The line of `verify` on a soft spec's penalty ([`crate::exact_penalty`]).
fn exact_penalty_line(e: &crate::exact_penalty::ExactPenaltyReport) -> String {
    let verdict = if e.hard_feasible == 0 {
        "not measured (the hard problem is infeasible at every sample)".to_string()
    } else if e.exact_at_samples() {
        format!(
            "exact at the samples: linear weight {:e} > the largest multiplier sum {:.4e} of the \
             hard problem",
            e.linear, e.largest_sum
        )
    } else {
        format!(
            "NOT exact: the hard problem's multipliers sum to {:.4e} at θ = {:?}, above the linear \
             weight {:e} (raise constraints.soft.linear above it for the soft law to equal the \
             hard law where that is feasible)",
            e.largest_sum,
            e.at.as_deref().unwrap_or(&[]),
            e.linear
        )
    };
    format!(
        "  soft      {verdict} ({} of {} samples hard-feasible)\n",
        e.hard_feasible, e.samples
    )
}

/// `mpcgen inspect LAW --closed-loop SPEC`: the law's report and its
/// closed-loop certificate against the spec it was built from (JSON:
/// `{"law": …, "closed_loop": …}`).
fn inspect_closed_loop(law: &Path, spec: &Path, json: bool) -> Result<(), Error> {
    let problem = pipeline::load_problem(spec)?;
    let certify_error = |source| Error::Certify {
        file: spec.display().to_string(),
        source,
    };
    if problem.closed_loop_map().is_none() {
        return Err(certify_error(crate::certify::CertifyError::NoDynamics));
    }
    let law = read_law_for(law, &problem.spec)?;
    let regions = crate::certify::regions_of_law(&law).map_err(certify_error)?;
    let cert = crate::certify::certify(
        &problem,
        &regions,
        &crate::certify::CertifyOptions::default(),
    )
    .map_err(certify_error)?;
    let report = crate::inspect::report(&law);
    let text = if json {
        let v = serde_json::json!({ "law": report, "closed_loop": cert });
        let mut t = serde_json::to_string_pretty(&v).map_err(|e| Error::Emit(e.to_string()))?;
        t.push('\n');
        t
    } else {
        crate::inspect::render_table(&report)
            + &crate::certify::render_table(&law.provenance.name, &cert)
    };
    print_stdout(&text)
}

/// What `verify` compared: the partition alone, or the law.
enum Solved {
    /// `--partition-only`.
    Partition(crate::partition::Partition),
    /// The law (solved, or read with `--law`).
    Law(Box<ExplicitLaw>),
}

fn run(cmd: &Command) -> Result<i32, Error> {
    match cmd {
        Command::Build {
            specs,
            out_dir,
            c_header,
            solve,
        } => {
            solve.options()?;
            crate::fsio::check_out_dir(out_dir)?;
            // Every spec is read and its name checked before any is solved,
            // and temporaries of killed earlier runs are cleared.
            let loaded = crate::spec::load_unique(specs)?;
            for spec in &loaded {
                let (rs, law) = (
                    format!("{}.rs", spec.name),
                    format!("{}.law.json", spec.name),
                );
                let h = format!("{}.h", spec.name);
                crate::fsio::remove_stale_temps(out_dir, &[&rs, &law, &h]);
            }
            // Solve and emit everything first, then write: a bad spec later
            // in the list leaves no file of an earlier one half-updated.
            let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
            let mut lines = Vec::new();
            let limit = solve.options()?.time_limit;
            for spec in loaded {
                // Each spec's build (condensing, solve, tree, check, grid,
                // emission) is held to the time limit.
                let deadline = pipeline::deadline_after(limit);
                let problem = pipeline::problem_of_within(spec, deadline.map(|d| (d, limit)))?;
                let mut law = solve_with_progress(&problem, solve)?;
                // As `regen` writes it, so that the files are the same
                // bytes wherever the build runs from; the timings go to
                // the summary line.
                law.provenance.spec_file =
                    crate::regen::canonical_spec_file(Path::new(&problem.spec.file));
                let (plan, module) = pipeline::emit_within(&problem, &law, deadline, limit)?;
                let json = crate::regen::committed_law_json(&law)?;
                lines.push(summary(&law, &plan.stats));
                let [rs, law_file] = output_paths(out_dir, &law.provenance.name);
                files.push((rs, module.into_bytes()));
                files.push((law_file, json.into_bytes()));
                if *c_header {
                    let header = crate::emit::emit_c_header(&law, &plan);
                    let path = out_dir.join(format!("{}.h", law.provenance.name));
                    files.push((path, header.into_bytes()));
                }
            }
            crate::fsio::create_out_dir(out_dir)?;
            let batch: Vec<(PathBuf, &[u8])> = files
                .iter()
                .map(|(p, b)| (p.clone(), b.as_slice()))
                .collect();
            crate::fsio::write_all_atomic(&batch)?;
            print_stdout(&lines.iter().map(|l| format!("{l}\n")).collect::<String>())?;
            Ok(0)
        }
        Command::Eval {
            spec,
            points,
            law,
            solve,
        } => {
            let limit = solve.options()?.time_limit;
            let pname = points.display().to_string();
            let text =
                crate::input::read_regular(points, crate::input::MAX_POINTS_BYTES, "a points file")
                    .map_err(|e| Error::input(&pname, e.to_string()))?;
            let pts: Vec<Vec<f64>> = serde_json::from_slice(&text).map_err(|e| {
                Error::input(
                    &pname,
                    format!("must be a JSON array of number arrays: {e}"),
                )
            })?;
            let law = match law {
                Some(l) => read_law_for(l, &crate::spec::load(spec)?)?,
                None => {
                    let within = pipeline::deadline_after(limit).map(|d| (d, limit));
                    solve_with_progress(&pipeline::load_problem_within(spec, within)?, solve)?
                }
            };
            for (i, p) in pts.iter().enumerate() {
                if p.len() != law.n_x {
                    return Err(Error::input(
                        &pname,
                        format!("point [{i}] has {} entries, expected {}", p.len(), law.n_x),
                    ));
                }
            }
            print_evaluations(&law, &pts)?;
            Ok(0)
        }
        Command::Verify {
            spec,
            samples,
            seed,
            law,
            json,
            partition_only,
            closed_loop,
            closed_loop_samples,
            solve,
        } => {
            // The whole command (solve, tree, sampling, certificate) is held
            // to the limit.
            let limit = solve.options()?.time_limit;
            let deadline = pipeline::deadline_after(limit).map(|d| (d, limit));
            let problem = pipeline::load_problem_within(spec, deadline)?;
            let certify_error = |source| Error::Certify {
                file: spec.display().to_string(),
                source,
            };
            // A spec without dynamics is refused before anything is solved.
            if *closed_loop && problem.closed_loop_map().is_none() {
                return Err(certify_error(crate::certify::CertifyError::NoDynamics));
            }
            let solve_error = |e| Error::Solve {
                file: spec.display().to_string(),
                source: e,
            };
            let (name, rep, solved) = if *partition_only {
                let partition = solve_partition_with_progress(&problem, solve)?;
                let rep = crate::verify::verify_partition_within(
                    &problem, &partition, *samples, *seed, deadline,
                )
                .map_err(solve_error)?;
                (problem.spec.name.clone(), rep, Solved::Partition(partition))
            } else {
                let law = match law {
                    Some(l) => read_law_for(l, &problem.spec)?,
                    None => solve_with_progress(&problem, solve)?,
                };
                let rep = crate::verify::verify_within(&problem, &law, *samples, *seed, deadline)
                    .map_err(solve_error)?;
                (law.provenance.name.clone(), rep, Solved::Law(Box::new(law)))
            };
            let cert = if *closed_loop {
                let regions = match &solved {
                    Solved::Partition(p) => crate::certify::regions_of_partition(p),
                    Solved::Law(l) => crate::certify::regions_of_law(l).map_err(certify_error)?,
                };
                let opts = crate::certify::CertifyOptions {
                    samples: *closed_loop_samples,
                    seed: *seed,
                    deadline,
                };
                Some(crate::certify::certify(&problem, &regions, &opts).map_err(certify_error)?)
            } else {
                None
            };
            let mut text = String::new();
            if *json {
                text = match &cert {
                    None => serde_json::to_string_pretty(&rep),
                    Some(c) => serde_json::to_string_pretty(&serde_json::json!({
                        "verify": rep,
                        "closed_loop": c,
                    })),
                }
                .map_err(|e| Error::Emit(e.to_string()))?;
                text.push('\n');
            } else {
                text += &format!(
                    "{name}: {} samples ({} feasible online{})\n",
                    rep.samples,
                    rep.feasible,
                    if rep.undecided > 0 {
                        format!(
                            ", {} where the online solve could not decide, not compared",
                            rep.undecided
                        )
                    } else {
                        String::new()
                    }
                );
                for (layer, l, tol) in [
                    ("partition", &rep.partition, rep.tolerance),
                    ("tree", &rep.tree, rep.tolerance),
                    ("emitted", &rep.emitted, rep.emitted_tolerance),
                ] {
                    if rep.partition_only && layer != "partition" {
                        text += &format!("  {layer:<9} not checked (--partition-only)\n");
                        continue;
                    }
                    text += &format!(
                        "  {layer:<9} largest error {:.3e} (tol {:.0e}), feasibility disagreements {}, points in no region {}\n",
                        l.max_error, tol, l.feasibility_disagreements, l.points_in_no_region
                    );
                }
                if let Some(e) = &rep.exact_penalty {
                    text += &exact_penalty_line(e);
                }
                if let Some(c) = &cert {
                    text += &crate::certify::render_table(&name, c);
                }
            }
            print_stdout(&text)?;
            if !rep.passed() {
                return Err(Error::Verification(format!(
                    "{name}: the explicit law disagrees with the online solve"
                )));
            }
            match cert.and_then(|c| c.failure()) {
                Some(why) => Err(Error::ClosedLoop(format!("{name}: {why}"))),
                None => Ok(0),
            }
        }
        Command::Regen {
            check,
            specs,
            out_dir,
            solve,
        } => {
            let opts = solve.options()?;
            let report = crate::regen::regen(specs, out_dir, *check, &opts)?;
            print_stdout(&format!("{report}\n"))?;
            Ok(0)
        }
        Command::Solve { spec, solve } => {
            let problem = pipeline::load_problem(spec)?;
            let part = solve_partition_with_progress(&problem, solve)?;
            let out = serde_json::json!({
                "name": problem.spec.name,
                "regions": part.regions.len(),
                "stats": part.stats,
            });
            print_stdout(&format!("{out}\n"))?;
            Ok(0)
        }
        Command::ExportMpqp { spec } => {
            let p = pipeline::load_problem(spec)?;
            let m = p.mpqp().ok_or_else(|| {
                Error::Spec(p.spec.error(
                    "controller",
                    "a DLQR spec has no mpQP to export: its law is u = -K x over the region box",
                ))
            })?;
            let rows = |x: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
                (0..x.nrows())
                    .map(|i| x.row(i).iter().cloned().collect())
                    .collect()
            };
            let out = serde_json::json!({
                "name": p.spec.name,
                "h": rows(&m.h), "f": rows(&m.f), "c": m.c.as_slice(),
                "g": rows(&m.g), "w": m.w.as_slice(), "s": rows(&m.s),
                "outputs": m.n_out,
                "theta_min": m.region.lo, "theta_max": m.region.hi,
            });
            print_stdout(&format!("{out}\n"))?;
            Ok(0)
        }
        Command::Inspect(args) => match (&args.closed_loop, &args.leaf_points) {
            (_, Some(file)) => {
                check_time_limit(args.time_limit)?;
                crate::inspect::write_leaf_points(&args.law, file, args.time_limit).map(|_| 0)
            }
            (None, None) => crate::inspect::run(&args.law, args.json).map(|_| 0),
            (Some(spec), None) => inspect_closed_loop(&args.law, spec, args.json).map(|_| 0),
        },
        Command::Plot(args) => crate::plot::run(args).map(|_| 0),
    }
}
