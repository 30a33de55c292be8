//! Conformance suite helpers; the tests live in `tests/tests/`.
//!
//! Every module of `generated/` is checked against a reference written here
//! independently of `mpcgen`'s condensing, online solver and Riccati solver
//! ([`reference`](mod@reference), [`riccati`]); only the parsed spec and its discrete model
//! (A, B) come from `mpcgen`.

pub mod admissible;
pub mod closed_loop;
pub mod corpus;
pub mod cover;
pub mod online;
pub mod reference;
pub mod riccati;
pub mod sample;
pub mod tol;
pub mod zoh;

use std::path::PathBuf;

use mpcgen::pipeline::{load_problem, Problem};

/// `specs/NAME.json` of the workspace.
pub fn spec_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("specs")
        .join(format!("{name}.json"))
}

/// The spec a generated module was built from.
pub fn load(name: &str) -> Problem {
    let path = spec_path(name);
    match load_problem(&path) {
        Ok(p) => p,
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

/// Names of every `specs/*.json` (sorted), read from the directory so the
/// list cannot drift from the specs.
pub fn spec_names() -> Vec<String> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("specs");
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) => panic!("{}: {e}", dir.display()),
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| {
            let p = e.ok()?.path();
            if p.extension()? != "json" {
                return None;
            }
            p.file_stem()?.to_str().map(String::from)
        })
        .collect();
    names.sort();
    names
}

/// Every generated module, with a `Law` of this crate that implements
/// `runtime::ControlLaw` (`runtime::impl_control_law!`).
pub mod laws {
    macro_rules! law {
        ($name:ident) => {
            runtime::impl_control_law!(pub mod $name = generated::$name);
        };
    }
    generated::for_each_module!(law);
}
