//! `mpcgen inspect`: what a law file holds, in the figures a control engineer
//! asks for (the MPT3 report): regions, unique laws, hyperplanes, the search
//! tree, table sizes, the worst-case cost of one `control()` call, the build
//! time and the spec hash.

use std::path::Path;

use serde::Serialize;

use crate::error::Error;
use crate::ir::ExplicitLaw;
use crate::partition::SolveStats;
use crate::spec::{ControllerKind, FloatKind};
use crate::tree::Child;

/// The figures of one law.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LawReport {
    /// Spec name.
    pub name: String,
    /// Spec file the law was built from.
    pub spec_file: String,
    /// SHA-256 of the spec file.
    pub spec_hash: String,
    /// Tool version that built the law.
    pub tool_version: String,
    /// Controller kind.
    pub controller: ControllerKind,
    /// Scalar type of the emitted tables.
    pub float: FloatKind,
    /// State dimension.
    pub n_x: usize,
    /// Input dimension.
    pub n_u: usize,
    /// Critical regions.
    pub regions: usize,
    /// Unique affine laws.
    pub unique_laws: usize,
    /// Halfspace rows over all regions (box facets not counted).
    pub halfspaces: usize,
    /// Unique hyperplanes of the emitted table (a facet shared by two
    /// neighbours counts once).
    pub hyperplanes: usize,
    /// The search tree.
    pub tree: TreeFigures,
    /// Bytes of the emitted `static` tables in each scalar type.
    pub table_bytes: TableBytes,
    /// Worst case of one `control()` call of the emitted module.
    pub control_worst_case: OpCount,
    /// The emitted `WORST_CASE_OPS`: a bound on the floating-point
    /// operations that the emitted code executes in one `control()` call,
    /// its two-level walk's extra child tests and the input clamp included
    /// ([`crate::emit::TableStats::worst_case_ops`]).
    pub worst_case_ops: usize,
    /// The emitted `WORST_CASE_OPS` on bare-metal targets (one test per
    /// level: [`crate::emit::TableStats::worst_case_ops_bare_metal`]).
    pub worst_case_ops_bare_metal: usize,
    /// Wall-clock seconds of the solve; `None` when the file records none
    /// (`mpcgen build` and `mpcgen regen` write 0 so that the same spec
    /// gives the same bytes; `build` prints the time instead).
    pub build_seconds: Option<f64>,
    /// Solver counters.
    pub solve: SolveStats,
}

/// Shape of the search tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TreeFigures {
    /// Longest root-to-leaf path (hyperplane tests), the emitted `DEPTH`.
    pub depth: usize,
    /// Internal nodes.
    pub nodes: usize,
    /// Leaves (deduplicated).
    pub leaves: usize,
    /// Hyperplanes tested by some node.
    pub planes_in_tree: usize,
    /// The construction: `"vertex"` (regions clipped as vertex polytopes)
    /// or `"classified"` (by LPs), as `codegen.tree` names them.
    pub construction: &'static str,
    /// Cells of the emitted grid in front of the tree (0: none).
    pub grid_cells: usize,
    /// Nodes the emitted module stores: the tree's and the pruned
    /// subtrees that grid cells start in.
    pub emitted_nodes: usize,
    /// Longest walk from a grid cell's start (tests; the depth without a
    /// grid).
    pub walk_height: usize,
}

/// Table sizes in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TableBytes {
    /// With `Real = f32`.
    pub f32: usize,
    /// With `Real = f64`.
    pub f64: usize,
    /// With the law's own scalar type (what `NAME.rs` holds).
    pub emitted: usize,
    /// The region table's bytes (every region's halfspaces, the laws and
    /// a law index a region): the grid's budget by default.
    pub region_table: usize,
    /// The spec's `codegen.table_bytes`, the grid's budget when set.
    pub spec_budget: Option<usize>,
}

/// Floating-point work of one call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct OpCount {
    /// Float comparisons.
    pub comparisons: usize,
    /// Multiply-adds (`acc += a * x`).
    pub multiply_adds: usize,
    /// Other additions and subtractions (guard slacks `b − a·x`, the
    /// law's offset `g + …`).
    pub additions: usize,
}

/// The worst case of one `control()` call of the emitted module
/// (`emit/module.rs`):
///
/// * the box test, `lo <= v && v <= hi`: 2 comparisons per coordinate;
/// * with a grid, the cell index `(v - lo) * s` per coordinate, counted as
///   1 subtraction and 1 multiply-add (its walk is the root path pruned to
///   the cell, so the tree's paths bound its tests);
/// * one test per tree node on the path, `a·x <= b`: `n_x` multiply-adds
///   and 1 comparison;
/// * at the leaf, each feasibility guard, `b − a·x < 0`: `n_x`
///   multiply-adds, 1 subtraction and 1 comparison;
/// * at a leaf with a law, `u_i = g_i + f_i·x`: `n_u · n_x` multiply-adds
///   and `n_u` additions.
///
/// Each count is the maximum over all leaves, found by walking the tree, so
/// the worst comparisons and the worst multiply-adds may come from
/// different leaves.
pub fn control_worst_case(law: &ExplicitLaw) -> OpCount {
    control_worst_case_with(law, &law.table_stats())
}

/// [`control_worst_case`] with the law's table sizes already computed
/// (its [`crate::emit::EmitPlan`]'s: the plan runs the grid search).
pub fn control_worst_case_with(law: &ExplicitLaw, stats: &crate::emit::TableStats) -> OpCount {
    let tree = &law.tree;
    let (n, m) = (law.n_x, law.n_u);
    let mut worst = OpCount {
        comparisons: 2 * n,
        multiply_adds: 0,
        additions: 0,
    };
    // (child, tests on the path to it); iterative to bound stack use.
    let mut stack = vec![(tree.root, 0usize)];
    let grid = if stats.grid_cells > 0 { n } else { 0 };
    while let Some((child, tests)) = stack.pop() {
        match child {
            Child::Node(k) => {
                if let Some(node) = tree.nodes.get(k) {
                    stack.push((node.below, tests + 1));
                    stack.push((node.above, tests + 1));
                }
            }
            Child::Leaf(l) => {
                let Some(leaf) = tree.leaves.get(l) else {
                    continue;
                };
                // A scan leaf also tests its regions' facets.
                let guards = leaf.guards.len() + tree.scanned_facets(leaf);
                // A lattice leaf applies each of its laws, then compares
                // each term's laws and the terms.
                let (macs, adds, picks) = match (&leaf.lattice, leaf.law.is_some() || leaf.scan) {
                    (Some(lat), _) => (
                        m * n * lat.laws.len(),
                        m * lat.laws.len(),
                        lat.term_entries(),
                    ),
                    (None, true) => (m * n, m, 0),
                    (None, false) => (0, 0, 0),
                };
                worst.comparisons = worst.comparisons.max(2 * n + tests + guards + picks);
                worst.multiply_adds = worst.multiply_adds.max((tests + guards) * n + macs + grid);
                worst.additions = worst.additions.max(guards + adds + grid);
            }
        }
    }
    worst
}

/// Table bytes of `law` emitted with scalar type `float` (`own`: the
/// law's sizes in its own type, so only the other type is planned anew).
fn table_bytes_as(law: &ExplicitLaw, float: FloatKind, own: &crate::emit::TableStats) -> usize {
    if law.float == float {
        return own.table_bytes;
    }
    let mut other = law.clone();
    other.float = float;
    other.table_stats().table_bytes
}

/// Reads and checks a law file: a regular file of at most
/// [`crate::input::MAX_LAW_BYTES`], JSON of [`ExplicitLaw`] (unknown and
/// repeated keys refused), passing [`ExplicitLaw::validate`].
pub fn read_law(path: &Path) -> Result<ExplicitLaw, Error> {
    let file = path.display().to_string();
    let bytes = crate::input::read_regular(path, crate::input::MAX_LAW_BYTES, "a law file")
        .map_err(|e| Error::input(&file, e.to_string()))?;
    parse_law(&file, &bytes)
}

/// Parses and checks the bytes of a law file; `file` names it in errors.
pub fn parse_law(file: &str, bytes: &[u8]) -> Result<ExplicitLaw, Error> {
    let law: ExplicitLaw = serde_json::from_slice(bytes)
        .map_err(|e| Error::input(file, format!("not a law file: {e}")))?;
    law.validate()
        .map_err(|e| Error::input(file, e.to_string()))?;
    Ok(law)
}

/// Reads the law file at `path` for `spec` (`eval --law`, `verify
/// --law`): besides [`read_law`]'s checks, the law must have the spec's
/// dimensions and have been built from this very spec (the SHA-256 of its
/// bytes), else an error names both files.
pub fn read_law_for(path: &Path, spec: &crate::spec::Spec) -> Result<ExplicitLaw, Error> {
    let law = read_law(path)?;
    let file = path.display().to_string();
    let (n, m) = (spec.n_x(), spec.n_u());
    if (law.n_x, law.n_u) != (n, m) {
        return Err(Error::input(
            file,
            format!(
                "has n_x = {}, n_u = {}, but {} has n_x = {n}, n_u = {m}: not a law of this spec",
                law.n_x, law.n_u, spec.file
            ),
        ));
    }
    if law.provenance.spec_hash != spec.hash {
        return Err(Error::input(
            file,
            format!(
                "was built from {} (sha256 {}), not from {} (sha256 {}): rebuild it with \
                 `mpcgen build {}`",
                law.provenance.spec_file, law.provenance.spec_hash, spec.file, spec.hash, spec.file
            ),
        ));
    }
    Ok(law)
}

/// The figures of `law`.
pub fn report(law: &ExplicitLaw) -> LawReport {
    // One plan (one grid search) for every figure of the law's own type.
    let stats = law.table_stats();
    LawReport {
        name: law.provenance.name.clone(),
        spec_file: law.provenance.spec_file.clone(),
        spec_hash: law.provenance.spec_hash.clone(),
        tool_version: law.provenance.tool_version.clone(),
        controller: law.controller,
        float: law.float,
        n_x: law.n_x,
        n_u: law.n_u,
        regions: law.regions.len(),
        unique_laws: law.laws.len(),
        halfspaces: law.regions.iter().map(|r| r.b.len()).sum(),
        hyperplanes: law.tree.plane_count(),
        tree: TreeFigures {
            depth: law.tree.depth,
            nodes: law.tree.nodes.len(),
            leaves: law.tree.leaves.len(),
            planes_in_tree: law.tree.planes_in_tree(),
            construction: if law.tree.stats.classified {
                "classified"
            } else {
                "vertex"
            },
            grid_cells: stats.grid_cells,
            emitted_nodes: stats.emitted_nodes,
            walk_height: stats.grid_height,
        },
        table_bytes: TableBytes {
            f32: table_bytes_as(law, FloatKind::F32, &stats),
            f64: table_bytes_as(law, FloatKind::F64, &stats),
            emitted: stats.table_bytes,
            region_table: stats.region_table_bytes,
            spec_budget: law.table_budget,
        },
        control_worst_case: control_worst_case_with(law, &stats),
        worst_case_ops: stats.worst_case_ops,
        worst_case_ops_bare_metal: stats.worst_case_ops_bare_metal,
        // `mpcgen regen` writes 0 for byte-reproducible files, and a DLQR
        // law has no solve: neither is a measured time.
        build_seconds: (law.solve.seconds > 0.0).then_some(law.solve.seconds),
        solve: law.solve.clone(),
    }
}

/// The report as an aligned two-column table.
pub fn render_table(r: &LawReport) -> String {
    let controller = match r.controller {
        ControllerKind::Mpc => "explicit MPC",
        ControllerKind::Dlqr => "DLQR",
    };
    let float = match r.float {
        FloatKind::F32 => "f32",
        FloatKind::F64 => "f64",
    };
    let rows = [
        ("law", format!("{} ({})", r.name, r.spec_file)),
        ("spec hash", r.spec_hash.clone()),
        ("tool", r.tool_version.clone()),
        ("controller", format!("{controller}, {float} tables")),
        ("states, inputs", format!("{}, {}", r.n_x, r.n_u)),
        ("regions", r.regions.to_string()),
        ("unique laws", r.unique_laws.to_string()),
        (
            "hyperplanes",
            format!("{} unique ({} region rows)", r.hyperplanes, r.halfspaces),
        ),
        (
            "search tree",
            format!(
                "{}, depth {}, {} nodes, {} leaves, {} planes tested",
                r.tree.construction,
                r.tree.depth,
                r.tree.nodes,
                r.tree.leaves,
                r.tree.planes_in_tree
            ),
        ),
        (
            "grid",
            if r.tree.grid_cells == 0 {
                "none".to_string()
            } else {
                format!(
                    "{} cells, {} nodes stored, walk at most {} tests",
                    r.tree.grid_cells, r.tree.emitted_nodes, r.tree.walk_height
                )
            },
        ),
        (
            "table bytes",
            format!(
                "{} as f32, {} as f64 ({float} emitted); region table {}{}",
                r.table_bytes.f32,
                r.table_bytes.f64,
                r.table_bytes.region_table,
                match r.table_bytes.spec_budget {
                    Some(b) => format!(", grid budget {b} (codegen.table_bytes)"),
                    None => String::new(),
                }
            ),
        ),
        (
            "control() worst case",
            format!(
                "{} comparisons, {} multiply-adds, {} other additions",
                r.control_worst_case.comparisons,
                r.control_worst_case.multiply_adds,
                r.control_worst_case.additions
            ),
        ),
        (
            "WORST_CASE_OPS",
            format!(
                "{} float operations as emitted (box, grid cell, two-level walk, \
                 guards, law and clamp); {} on bare-metal targets (one test a level; f64: each test and guard an f32 filter, then the f64 test)",
                r.worst_case_ops, r.worst_case_ops_bare_metal
            ),
        ),
        (
            "build time",
            format!(
                "{} ({} candidates, {} LPs, {} QPs)",
                r.build_seconds
                    .map_or("not recorded".to_string(), |s| format!("{s:.2} s")),
                r.solve.candidates,
                r.solve.lps,
                r.solve.qps
            ),
        ),
    ];
    let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    rows.iter()
        .map(|(k, v)| format!("{k:<width$}  {v}\n"))
        .collect()
}

/// Runs `mpcgen inspect` on the law file `path`: its report on standard
/// output, as JSON or as a table.
pub fn run(path: &Path, json: bool) -> Result<(), Error> {
    let law = read_law(path)?;
    let r = report(&law);
    if json {
        let text = serde_json::to_string_pretty(&r)
            .map_err(|e| Error::input(path.display().to_string(), e.to_string()))?;
        crate::fsio::print_stdout(&format!("{text}\n"))?;
    } else {
        crate::fsio::print_stdout(&render_table(&r))?;
    }
    Ok(())
}

/// Runs `mpcgen inspect --leaf-points FILE` on the law file `path`: writes
/// [`crate::coverage::leaf_points`]' states to `file` (a JSON array, written
/// whole or not at all) and prints how many walks and leaves they reach,
/// and the walks that no state takes.
pub fn write_leaf_points(path: &Path, file: &Path, time_limit: f64) -> Result<(), Error> {
    let deadline = crate::pipeline::deadline_after(time_limit).map(|at| (at, time_limit));
    let law = read_law(path)?;
    let cover =
        crate::coverage::leaf_points_within(&law, deadline).map_err(|source| Error::Solve {
            file: path.display().to_string(),
            source,
        })?;
    let text = serde_json::to_string(&cover.points)
        .map_err(|e| Error::input(file.display().to_string(), e.to_string()))?;
    crate::fsio::write_atomic(file, format!("{text}\n").as_bytes())?;
    let mut line = format!(
        "{}: {} states on {} of {} walks from the root ({} of the tree's {} leaves, {} LPs)\n",
        file.display(),
        cover.points.len(),
        cover.covered(),
        cover.walks,
        cover.leaves(),
        law.tree.leaves.len(),
        cover.lps
    );
    if !cover.flat.is_empty() {
        line.push_str(&format!(
            "walks with a flat cell (no state takes them but for round-off), by leaf: {:?}\n",
            cover.flat
        ));
    }
    if !cover.missed.is_empty() {
        line.push_str(&format!(
            "walks without a state, by leaf: {:?}\n",
            cover.missed
        ));
    }
    crate::fsio::print_stdout(&line)
}
