//! `mpcgen inspect`: what a law file holds, in the figures a control engineer
//! asks for (the MPT3 report): regions, unique laws, hyperplanes, the search
//! tree, table sizes, the worst-case cost of one `control()` call, the build
//! time and the spec hash.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::Error;
use crate::ir::{ControllerKind, ExplicitLaw, FloatKind, LAW_FORMAT};
use crate::partition::SolveStats;

/// Arguments of `mpcgen inspect`.
#[derive(Debug, Clone, clap::Args)]
pub struct InspectArgs {
    /// The law file (`NAME.law.json`).
    pub law: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Two region facets are one hyperplane when their unit normals and offsets
/// agree within this after orienting both the same way: neighbours compute a
/// shared facet from their own KKT systems, so the copies differ by
/// round-off (~1e-12); distinct facets of a well-scaled law differ by far more.
pub const HYPERPLANE_TOL: f64 = 1e-8;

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
    /// Distinct hyperplanes among those rows (a facet shared by two
    /// neighbours counts once).
    pub hyperplanes: usize,
    /// Wall-clock seconds of the solve.
    pub build_seconds: f64,
    /// Solver counters.
    pub solve: SolveStats,
}

/// Reads and checks a law file: JSON of [`ExplicitLaw`], format
/// [`LAW_FORMAT`], tables consistent with the dimensions.
pub fn read_law(path: &Path) -> Result<ExplicitLaw, Error> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(&file, format!("cannot read: {e}")))?;
    let law: ExplicitLaw = serde_json::from_str(&text)
        .map_err(|e| Error::input(&file, format!("not a law file: {e}")))?;
    check_law(&law).map_err(|m| Error::input(&file, m))?;
    Ok(law)
}

/// The first inconsistency of a law's tables, as `key: what is wrong`.
pub fn check_law(law: &ExplicitLaw) -> Result<(), String> {
    if law.format != LAW_FORMAT {
        return Err(format!(
            "format: {} is not the supported law format {LAW_FORMAT}",
            law.format
        ));
    }
    let n = law.n_x;
    if n == 0 {
        return Err("n_x: must be at least 1".into());
    }
    for (key, v) in [("x_min", &law.x_min), ("x_max", &law.x_max)] {
        if v.len() != n {
            return Err(format!("{key}: {} entries for n_x = {n}", v.len()));
        }
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!("{key}[{k}]: not finite"));
        }
    }
    if let Some(k) = (0..n).find(|&k| law.x_min[k] >= law.x_max[k]) {
        return Err(format!("x_min[{k}]: not below x_max[{k}]"));
    }
    for (r, region) in law.regions.iter().enumerate() {
        if region.a.len() != region.b.len() * n {
            return Err(format!(
                "regions[{r}].a: {} entries for {} rows of {n}",
                region.a.len(),
                region.b.len()
            ));
        }
        if region.law >= law.laws.len() {
            return Err(format!(
                "regions[{r}].law: {} but there are {} laws",
                region.law,
                law.laws.len()
            ));
        }
        if region.a.iter().chain(&region.b).any(|v| !v.is_finite()) {
            return Err(format!("regions[{r}]: non-finite entry"));
        }
    }
    for (l, aff) in law.laws.iter().enumerate() {
        if aff.f.len() != law.n_u * n || aff.g.len() != law.n_u {
            return Err(format!(
                "laws[{l}]: f has {} and g {} entries for n_u = {}, n_x = {n}",
                aff.f.len(),
                aff.g.len(),
                law.n_u
            ));
        }
    }
    Ok(())
}

/// Counts the distinct hyperplanes among the region rows: each row `(a, b)`
/// is oriented so that its first non-zero normal component is positive,
/// rows are sorted by that component, and a row equal (within
/// [`HYPERPLANE_TOL`]) to an earlier one in its sorted neighbourhood is a
/// repeat.
pub fn count_hyperplanes(law: &ExplicitLaw) -> usize {
    let n = law.n_x;
    let mut rows: Vec<Vec<f64>> = law
        .regions
        .iter()
        .flat_map(|r| r.a.chunks_exact(n).zip(&r.b))
        .map(|(a, b)| {
            let lead = a
                .iter()
                .find(|v| v.abs() > HYPERPLANE_TOL)
                .copied()
                .unwrap_or(0.0);
            let s = if lead < 0.0 { -1.0 } else { 1.0 };
            a.iter().chain(std::iter::once(b)).map(|v| s * v).collect()
        })
        .collect();
    rows.sort_by(|p, q| p[0].total_cmp(&q[0]));
    let same = |p: &[f64], q: &[f64]| {
        p.iter()
            .zip(q)
            .all(|(x, y)| (x - y).abs() <= HYPERPLANE_TOL)
    };
    let mut distinct = 0;
    for k in 0..rows.len() {
        let repeat = rows[..k]
            .iter()
            .rev()
            .take_while(|p| rows[k][0] - p[0] <= HYPERPLANE_TOL)
            .any(|p| same(p, &rows[k]));
        if !repeat {
            distinct += 1;
        }
    }
    distinct
}

/// The figures of `law`.
pub fn report(law: &ExplicitLaw) -> LawReport {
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
        hyperplanes: count_hyperplanes(law),
        build_seconds: law.solve.seconds,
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
            format!("{} distinct ({} region rows)", r.hyperplanes, r.halfspaces),
        ),
        (
            "build time",
            format!(
                "{:.2} s ({} candidates, {} LPs, {} QPs)",
                r.build_seconds, r.solve.candidates, r.solve.lps, r.solve.qps
            ),
        ),
    ];
    let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    rows.iter()
        .map(|(k, v)| format!("{k:<width$}  {v}\n"))
        .collect()
}

/// Runs `mpcgen inspect`.
pub fn run(args: &InspectArgs) -> Result<(), Error> {
    let law = read_law(&args.law)?;
    let r = report(&law);
    if args.json {
        let text = serde_json::to_string_pretty(&r)
            .map_err(|e| Error::input(args.law.display().to_string(), e.to_string()))?;
        println!("{text}");
    } else {
        print!("{}", render_table(&r));
    }
    Ok(())
}
