//! Every bad spec of the corpus (`tests/bad_specs/`) is refused by
//! `mpcgen build` with its specific error (file, JSON path, reason), exit
//! code 2, and no file written.

use std::path::{Path, PathBuf};
use std::process::Command;

/// (corpus file, JSON path in the message, fragment of the reason).
const CORPUS: &[(&str, &str, &str)] = &[
    (
        "wrong_dimensions.json",
        "weights.q",
        "diagonal must have 2 entries",
    ),
    ("q_not_psd.json", "weights.q", "positive semidefinite"),
    ("q_not_symmetric.json", "weights.q", "symmetric"),
    ("r_not_pd.json", "weights.r", "positive definite"),
    ("unknown_key.json", "constraints.umax", "unknown key"),
    (
        "inverted_bounds.json",
        "constraints.u_min[0]",
        "exceeds upper bound",
    ),
    ("inverted_region.json", "region.x_min[0]", "must be below"),
    (
        "infeasible_everywhere.json",
        "constraints",
        "infeasible for every initial state",
    ),
    (
        "unstabilisable_lqr.json",
        "weights.terminal",
        "not stabilisable",
    ),
    ("horizon_zero.json", "horizon", "at least 1"),
    ("horizon_absurd.json", "horizon", "absurd"),
    ("malformed.json", "(root)", "malformed JSON"),
    ("bad_name.json", "name", "not an identifier"),
    ("two_models.json", "model", "exactly one of"),
    ("negative_ts.json", "model.ts", "must be positive"),
    ("bad_float.json", "codegen.float", "\"f32\" or \"f64\""),
    ("bad_tree.json", "codegen.tree", "\"auto\", \"vertex\" or"),
    (
        "vertex_tree_five_states.json",
        "codegen.tree",
        "at most 4 parameters (this spec has 5)",
    ),
    (
        "negative_table_bytes.json",
        "codegen.table_bytes",
        "an integer from 0 to",
    ),
    (
        "fractional_table_bytes.json",
        "codegen.table_bytes",
        "an integer from 0 to",
    ),
    (
        "zero_tree_effort.json",
        "codegen.tree_effort",
        "an integer from 1 to 100",
    ),
    (
        "huge_tree_effort.json",
        "codegen.tree_effort",
        "an integer from 1 to 100",
    ),
    (
        "fractional_tree_effort.json",
        "codegen.tree_effort",
        "an integer from 1 to 100",
    ),
    ("dlqr_with_horizon.json", "horizon", "unknown key"),
    ("mpqp_h_not_pd.json", "mpqp.h", "positive definite"),
    ("wrong_format.json", "format", "unsupported format"),
    ("missing_region.json", "region", "required"),
    ("duplicate_key.json", "horizon", "duplicate key"),
    ("duplicate_nested_key.json", "weights.q", "duplicate key"),
    ("name_keyword.json", "name", "cannot be a module"),
    ("name_lib.json", "name", "cannot be a module"),
    ("name_too_long.json", "name", "246 characters long"),
    (
        "entry_too_large.json",
        "model.discrete.a[0][0]",
        "1e300 is too large",
    ),
    ("region_too_large.json", "region.x_max[1]", "too large"),
    ("region_too_narrow.json", "region.x_min[0]", "too narrow"),
    (
        "too_many_states.json",
        "model.discrete.a",
        "65 states is more than the 64",
    ),
    ("zoh_overflow.json", "model.ts", "sampling time is too long"),
    (
        "unicycle_huge_reference.json",
        "model.unicycle_error.w_ref",
        "too large",
    ),
    ("condensed_overflow.json", "horizon", "overflows"),
    (
        "condensed_too_large.json",
        "horizon",
        "would hold 163840000 matrix entries",
    ),
];

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_specs")
}

#[test]
fn corpus_is_complete() {
    // Every file of the corpus has an expectation and vice versa.
    let mut files: Vec<String> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut listed: Vec<String> = CORPUS.iter().map(|c| c.0.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
}

#[test]
fn every_bad_spec_is_refused_with_its_error_and_writes_nothing() {
    let out = std::env::temp_dir().join(format!("mpcgen-bad-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    for (file, path, reason) in CORPUS {
        let spec = corpus_dir().join(file);
        let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
            .args(["build", "--quiet", "--out-dir"])
            .arg(&out)
            .arg(&spec)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&res.stderr);
        assert_eq!(
            res.status.code(),
            Some(2),
            "{file}: exit code; stderr: {err}"
        );
        let expected = format!("{}: {path}: ", spec.display());
        assert!(
            err.contains(&expected),
            "{file}: expected {expected:?} in {err:?}"
        );
        assert!(
            err.contains(reason),
            "{file}: expected {reason:?} in {err:?}"
        );
        let written: Vec<_> = std::fs::read_dir(&out).unwrap().collect();
        assert!(written.is_empty(), "{file}: files written: {written:?}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_good_spec_after_a_bad_one_writes_nothing_either() {
    // Specs are all solved before any file is written.
    let out = std::env::temp_dir().join(format!("mpcgen-mixed-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/unicycle_dlqr.json");
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["build", "--quiet", "--out-dir"])
        .arg(&out)
        .arg(&good)
        .arg(corpus_dir().join("r_not_pd.json"))
        .output()
        .unwrap();
    assert_eq!(res.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn two_specs_with_one_name_are_refused_before_solving() {
    // The second would overwrite the first's files.
    let out = std::env::temp_dir().join(format!("mpcgen-samename-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/unicycle_dlqr.json");
    let copy = out.join("copy.json");
    std::fs::copy(&good, &copy).unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["build", "--quiet", "--out-dir"])
        .arg(&out)
        .arg(&good)
        .arg(&copy)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{err}");
    let expected = format!(
        "{}: name: `unicycle_dlqr` is also the name of {}",
        copy.display(),
        good.display()
    );
    assert!(err.contains(&expected), "{err}");
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["copy.json"]);
    std::fs::remove_dir_all(&out).unwrap();
}
