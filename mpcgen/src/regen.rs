//! `mpcgen regen`: rebuild `generated/src` from every `specs/*.json`, or
//! (`--check`) verify that the committed files are exactly what the tool
//! would write now.
//!
//! Written per spec: `NAME.rs` (the emitted module) and `NAME.law.json` (the
//! law, with the solver's wall-clock time and LP count zeroed so that the
//! same spec gives the same bytes, see [`committed_law_json`]), and `lib.rs`
//! listing the modules in spec-file order.
//! Every file is written to a temporary sibling, all of them before the
//! first is renamed into place ([`crate::fsio::write_all_atomic`]); module
//! and law files of specs that no longer exist are removed. `mpcgen build`
//! writes a spec's two files with the same bytes.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::emit::emit_lib;
use crate::emit::TableStats;
use crate::error::Error;
use crate::ir::ExplicitLaw;
use crate::pipeline::{self, SolveOptions};

/// One module of a regeneration.
#[derive(Debug, Clone)]
pub struct RegenModule {
    /// Spec (module) name.
    pub name: String,
    /// The spec file.
    pub spec: PathBuf,
    /// Table and tree sizes.
    pub stats: TableStats,
}

/// What [`regen`] did (or, with `check`, found current).
#[derive(Debug, Clone)]
pub struct RegenReport {
    /// The modules, in spec-file order.
    pub modules: Vec<RegenModule>,
    /// Files written (empty with `check` or when nothing changed).
    pub written: Vec<PathBuf>,
    /// Stale files removed.
    pub removed: Vec<PathBuf>,
    /// Whether this was a `--check` run (it then wrote nothing).
    pub check: bool,
}

impl fmt::Display for RegenReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for m in &self.modules {
            let s = &m.stats;
            writeln!(
                f,
                "{}: {} regions, {} unique laws, tree depth {}, {} nodes, {} table bytes (region table {})",
                m.name, s.regions, s.laws, s.depth, s.nodes, s.table_bytes, s.region_table_bytes
            )?;
        }
        if self.check {
            write!(
                f,
                "regen --check: {} modules are current",
                self.modules.len()
            )
        } else {
            write!(
                f,
                "regen: {} files written, {} unchanged, {} removed",
                self.written.len(),
                2 * self.modules.len() + 1 - self.written.len(),
                self.removed.len()
            )
        }
    }
}

/// The law as committed, with the two solver counters that are not a
/// function of the spec zeroed, so that the same spec gives the same bytes:
/// the wall-clock time, and the LP count (regions are built in parallel, and
/// which thread's LP settles a shared facet first varies run to run).
/// A law file the tool itself would refuse to read back
/// ([`crate::input::MAX_LAW_BYTES`]) is an error, not written.
pub fn committed_law_json(law: &ExplicitLaw) -> Result<String, Error> {
    law_json_within(law, crate::input::MAX_LAW_BYTES)
}

/// [`committed_law_json`] with the size limit given.
fn law_json_within(law: &ExplicitLaw, limit: u64) -> Result<String, Error> {
    let mut law = law.clone();
    law.solve.seconds = 0.0;
    law.solve.lps = 0;
    let json = serde_json::to_string_pretty(&law)
        .map(|s| s + "\n")
        .map_err(|e| Error::Emit(format!("{}: law JSON: {e}", law.provenance.name)))?;
    if json.len() as u64 > limit {
        return Err(Error::Emit(format!(
            "{}: the law file would be {} bytes ({} regions), more than the {limit}-byte \
             limit of a law file that `verify --law`, `eval` and `inspect` read; nothing \
             was written (fewer regions: a shorter horizon or a smaller region box)",
            law.provenance.name,
            json.len(),
            law.regions.len()
        )));
    }
    Ok(json)
}

/// `spec` named as `DIR/FILE`, `DIR` the last component of the directory
/// the spec is in (`specs/unicycle_paper.json`), so the committed bytes do
/// not depend on where the build was run from.
pub fn canonical_spec_file(spec: &Path) -> String {
    let file = spec.file_name().map(|f| f.to_string_lossy().into_owned());
    let parent = match spec.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let dir = parent
        .canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(|f| f.to_string_lossy().into_owned()));
    match (dir, file) {
        (Some(d), Some(f)) => format!("{d}/{f}"),
        (None, Some(f)) => f,
        _ => spec.display().to_string(),
    }
}

/// The spec files of `specs_dir` (every `*.json` entry: one that is not a
/// regular file is refused when it is read), sorted by file name.
fn spec_files(specs_dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let dir = std::fs::read_dir(specs_dir)
        .map_err(|e| Error::input(specs_dir.display().to_string(), format!("cannot list: {e}")))?;
    let mut files = Vec::new();
    for entry in dir {
        let entry = entry.map_err(|e| {
            Error::input(specs_dir.display().to_string(), format!("cannot list: {e}"))
        })?;
        let path = entry.path();
        if path.extension().is_some_and(|x| x == "json") {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// The generated files currently in `dir` (`*.rs`, `*.law.json`).
fn existing_files(dir: &Path) -> Result<Vec<String>, Error> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let list = std::fs::read_dir(dir)
        .map_err(|e| Error::input(dir.display().to_string(), format!("cannot list: {e}")))?;
    let mut names = Vec::new();
    for entry in list {
        let entry = entry
            .map_err(|e| Error::input(dir.display().to_string(), format!("cannot list: {e}")))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".rs") || name.ends_with(".law.json") {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

/// Builds every `specs_dir/*.json` (sorted) and writes, or with `check`
/// compares, `generated_src/{NAME.rs, NAME.law.json, lib.rs}`. With `check`
/// nothing is written and any differing, missing or extra file is an
/// [`Error::Verification`] that lists them.
pub fn regen(
    specs_dir: &Path,
    generated_src: &Path,
    check: bool,
    opts: &SolveOptions,
) -> Result<RegenReport, Error> {
    let mut expected: BTreeMap<String, String> = BTreeMap::new();
    let mut modules = Vec::new();
    for spec in spec_files(specs_dir)? {
        let deadline = pipeline::deadline_after(opts.time_limit);
        let within = deadline.map(|d| (d, opts.time_limit));
        let problem = pipeline::load_problem_within(&spec, within)?;
        let mut law = pipeline::law_of(&problem, opts, None)?;
        law.spec_facts = Some(crate::ir::SpecFacts::of(&problem));
        law.provenance.spec_file = canonical_spec_file(&spec);
        // (The spec's validation has checked that the name can be a module.)
        let name = law.provenance.name.clone();
        if modules.iter().any(|m: &RegenModule| m.name == name) {
            return Err(Error::input(
                spec.display().to_string(),
                format!(
                    "name: `{name}` is used by another spec in {}",
                    specs_dir.display()
                ),
            ));
        }
        let (plan, module) = pipeline::emit_within(&problem, &law, deadline, opts.time_limit)?;
        expected.insert(format!("{name}.rs"), module);
        expected.insert(format!("{name}.law.json"), committed_law_json(&law)?);
        modules.push(RegenModule {
            name,
            spec,
            stats: plan.stats,
        });
    }
    let names: Vec<String> = modules.iter().map(|m| m.name.clone()).collect();
    expected.insert("lib.rs".to_string(), emit_lib(&names));

    let existing = existing_files(generated_src)?;
    let extra: Vec<&String> = existing
        .iter()
        .filter(|f| !expected.contains_key(*f))
        .collect();
    let mut differing = Vec::new();
    for (file, text) in &expected {
        let path = generated_src.join(file);
        // One byte more than expected tells a longer file apart.
        let limit = text.len() as u64 + 1;
        match crate::input::read_regular(&path, limit, "a generated file") {
            Ok(old) if old == text.as_bytes() => {}
            Ok(_) | Err(crate::input::InputError::TooLarge { .. }) => {
                differing.push((file.clone(), "differs"))
            }
            Err(crate::input::InputError::NotRegular { .. }) => {
                differing.push((file.clone(), "not a regular file"))
            }
            Err(_) => differing.push((file.clone(), "missing")),
        }
    }
    if check {
        if differing.is_empty() && extra.is_empty() {
            return Ok(RegenReport {
                modules,
                written: Vec::new(),
                removed: Vec::new(),
                check,
            });
        }
        let mut lines: Vec<String> = differing
            .iter()
            .map(|(f, why)| format!("{}: {why}", generated_src.join(f).display()))
            .collect();
        lines.extend(extra.iter().map(|f| {
            format!(
                "{}: not generated by any spec",
                generated_src.join(f).display()
            )
        }));
        return Err(Error::Verification(format!(
            "generated code is stale (run `mpcgen regen`):\n  {}",
            lines.join("\n  ")
        )));
    }
    std::fs::create_dir_all(generated_src).map_err(|e| {
        Error::input(
            generated_src.display().to_string(),
            format!("cannot create: {e}"),
        )
    })?;
    let written: Vec<PathBuf> = differing
        .iter()
        .map(|(file, _)| generated_src.join(file))
        .collect();
    let batch: Vec<(PathBuf, &[u8])> = differing
        .iter()
        .zip(&written)
        .map(|((file, _), path)| (path.clone(), expected[file].as_bytes()))
        .collect();
    crate::fsio::write_all_atomic(&batch)?;
    let mut removed = Vec::new();
    for file in extra {
        let path = generated_src.join(file);
        std::fs::remove_file(&path)
            .map_err(|e| Error::input(path.display().to_string(), format!("cannot remove: {e}")))?;
        removed.push(path);
    }
    Ok(RegenReport {
        modules,
        written,
        removed,
        check,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A law file over the limit is refused with its size and the limit
    /// named; at its own size it passes, byte for byte the same.
    #[test]
    fn a_law_file_over_the_read_limit_is_not_written() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../specs/double_integrator.json");
        let problem = crate::pipeline::load_problem(&path).expect("shipped spec");
        let law = crate::pipeline::law_of(&problem, &Default::default(), None).expect("law");
        let json = committed_law_json(&law).expect("within the limit");
        let size = json.len() as u64;
        assert_eq!(law_json_within(&law, size).expect("at its size"), json);
        match law_json_within(&law, size - 1) {
            Err(Error::Emit(m)) => {
                assert!(
                    m.contains(&format!("{size} bytes"))
                        && m.contains(&format!("{}-byte", size - 1)),
                    "{m}"
                )
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
    }
}
