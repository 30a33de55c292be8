//! Puts `memory.x` where cortex-m-rt's `link.x` looks for it (the linker's
//! search path), for the target build only; and writes `leaf_points.rs`,
//! the suite's states on every walk of each module's tree.
//!
//! `FIRMWARE_LEAF_POINTS` names a directory of `NAME.json` files, as
//! `mpcgen inspect NAME.law.json --leaf-points NAME.json` writes them
//! (`scripts/firmware-check.sh` does); without it no module has leaf
//! states, and the suite's `MOD` lines say `leaf_states=0`.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("OUT_DIR is set by cargo"));
    std::fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=FIRMWARE_LEAF_POINTS");
    let sets = match std::env::var_os("FIRMWARE_LEAF_POINTS") {
        Some(dir) => read_sets(Path::new(&dir)),
        None => Vec::new(),
    };
    std::fs::write(out.join("leaf_points.rs"), source(&sets)).expect("write leaf_points.rs");
}

/// Every `NAME.json` of `dir`: the module name and its states, sorted by
/// name. A file that is not an array of arrays of numbers stops the build
/// with its name.
fn read_sets(dir: &Path) -> Vec<(String, Vec<Vec<f64>>)> {
    println!("cargo:rerun-if-changed={}", dir.display());
    let entries = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("FIRMWARE_LEAF_POINTS={}: {e}", dir.display()));
    let mut sets = Vec::new();
    for entry in entries {
        let path = entry.expect("directory entry").path();
        let Some(name) = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix(".json"))
        else {
            continue;
        };
        println!("cargo:rerun-if-changed={}", path.display());
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let states: Vec<Vec<f64>> = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("{}: not an array of states: {e}", path.display()));
        sets.push((name.to_string(), states));
    }
    sets.sort_by(|a, b| a.0.cmp(&b.0));
    sets
}

/// The Rust source of the sets: one flat `static` per module and a lookup
/// by name.
fn source(sets: &[(String, Vec<Vec<f64>>)]) -> String {
    let mut s = String::new();
    s.push_str("// Written by build.rs from FIRMWARE_LEAF_POINTS.\n");
    for (name, states) in sets {
        let values: Vec<String> = states.iter().flatten().map(|v| format!("{v:?}")).collect();
        let _ = writeln!(
            s,
            "static LEAF_{}: [f64; {}] = [{}];",
            name.to_uppercase(),
            values.len(),
            values.join(", ")
        );
    }
    s.push_str(
        "/// The leaf states of module `name`, flat (`N_X` values a state).\n\
         pub fn leaf_states(name: &str) -> &'static [f64] {\n",
    );
    if sets.is_empty() {
        s.push_str("    let _ = name;\n    &[]\n}\n");
    } else {
        s.push_str("    match name {\n");
        for (name, _) in sets {
            let _ = writeln!(s, "        {name:?} => &LEAF_{},", name.to_uppercase());
        }
        s.push_str("        _ => &[],\n    }\n}\n");
    }
    s
}
