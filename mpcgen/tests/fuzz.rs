//! Seeded fuzzing of the two parsers of untrusted files, a bounded number
//! of cases per run so that it runs in `cargo test`:
//!
//! * the spec parser, on mutated shipped and bad specs, and on what it
//!   accepts, the numerical work done before the solver (discretisation,
//!   stabilisability, Riccati, condensing: `pipeline::problem_of`);
//! * the law-file loader, on mutated committed laws (indices, floats,
//!   dimensions, table lengths), and on what it accepts, every use a
//!   command makes of a law (evaluation in both float types, the region
//!   scan, `inspect`'s report, a `plot` slice).
//!
//! Every case must end with a value or an error, never a panic; a failing
//! case names its seed. The seeds are fixed, so a run is reproducible.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

/// Spec cases per run: parsing and the pre-solver numerics of a small
/// spec take well under a millisecond each.
const SPEC_CASES: u64 = 3000;

/// Law cases per run: an accepted law is evaluated, reported and sliced
/// (a few milliseconds each).
const LAW_CASES: u64 = 1000;

/// Tokens that mutations insert: extremes, wrong types, structure and
/// repeated keys.
const TOKENS: &[&str] = &[
    "1e300",
    "-1e300",
    "1e12",
    "1e13",
    "0",
    "-0.0",
    "1e-320",
    "null",
    "[]",
    "{}",
    "\"x\"",
    "[[1e308]]",
    "18446744073709551616",
    "-9223372036854775809",
    "true",
    ",",
    ":",
    "[",
    "}",
    "\"horizon\": 2,",
    "\"name\": \"fn\",",
    "{\"a\": 1, \"a\": 2}",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Numbers that replace a number of a valid spec (it stays JSON).
const NUMBERS: &[&str] = &[
    "1e300", "-1e300", "1e12", "-1e12", "1e13", "0", "-0.0", "1e-320", "2", "0.5", "-3", "1e6",
    "1e-6", "100", "101", "65", "64", "1000", "1.5",
];

/// The specs of one directory, sorted.
fn specs_in(dir: &Path) -> Vec<Vec<u8>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// Byte positions where a number literal starts.
fn number_starts(bytes: &[u8]) -> Vec<usize> {
    (0..bytes.len())
        .filter(|&i| {
            let c = bytes[i];
            (c.is_ascii_digit() || c == b'-')
                && (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'.'))
        })
        .collect()
}

fn mutate_bytes(rng: &mut ChaCha8Rng, bytes: &mut Vec<u8>) {
    for _ in 0..rng.random_range(1..=3) {
        if bytes.is_empty() {
            bytes.extend_from_slice(b"{}");
        }
        let at = rng.random_range(0..bytes.len());
        match rng.random_range(0..20) {
            0..=2 => bytes[at] = rng.random(),
            3..=4 => {
                let end = (at + rng.random_range(1..=8)).min(bytes.len());
                bytes.drain(at..end);
            }
            5..=8 => {
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                bytes.splice(at..at, t.iter().copied());
            }
            _ => {
                // Replace a number: mostly by another number (the spec
                // stays JSON and reaches the numerics), else by any token.
                let starts = number_starts(bytes);
                if let Some(&s) = starts.get(rng.random_range(0..starts.len().max(1))) {
                    let end = (s + 1..bytes.len())
                        .find(|&i| {
                            !matches!(bytes[i], b'0'..=b'9' | b'.' | b'e' | b'E' | b'+' | b'-')
                        })
                        .unwrap_or(bytes.len());
                    let t = if rng.random_bool(0.8) {
                        NUMBERS[rng.random_range(0..NUMBERS.len())]
                    } else {
                        TOKENS[rng.random_range(0..TOKENS.len())]
                    };
                    bytes.splice(s..end, t.bytes());
                }
            }
        }
    }
}

#[test]
fn the_spec_parser_and_the_model_numerics_never_panic() {
    let good = specs_in(&root().join("specs"));
    let bad = specs_in(&root().join("mpcgen/tests/bad_specs"));
    let mut accepted = 0;
    for seed in 0..SPEC_CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bases = if rng.random_bool(0.8) { &good } else { &bad };
        let mut bytes = bases[rng.random_range(0..bases.len())].clone();
        mutate_bytes(&mut rng, &mut bytes);
        let parsed = catch_unwind(|| mpcgen::spec::parse("fuzz.json", &bytes));
        let Ok(parsed) = parsed else {
            panic!(
                "seed {seed}: the spec parser panicked on {:?}",
                String::from_utf8_lossy(&bytes)
            );
        };
        match parsed {
            Ok(spec) => {
                let problem = catch_unwind(AssertUnwindSafe(|| mpcgen::pipeline::problem_of(spec)));
                assert!(
                    problem.is_ok(),
                    "seed {seed}: the model numerics panicked on {:?}",
                    String::from_utf8_lossy(&bytes)
                );
                accepted += 1;
            }
            Err(e) => {
                assert!(
                    !e.path.is_empty() && !e.message.is_empty(),
                    "seed {seed}: {e:?}"
                );
            }
        }
    }
    // The mutations must leave some specs valid, or the numerics were not
    // exercised.
    assert!(accepted > SPEC_CASES / 20, "only {accepted} specs accepted");
}

/// JSON pointers to every number of `v`.
fn number_pointers(v: &Value, at: &mut String, out: &mut Vec<String>) {
    match v {
        Value::Number(_) => out.push(at.clone()),
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let len = at.len();
                at.push_str(&format!("/{i}"));
                number_pointers(item, at, out);
                at.truncate(len);
            }
        }
        Value::Object(map) => {
            for (k, item) in map {
                let len = at.len();
                at.push('/');
                at.push_str(k);
                number_pointers(item, at, out);
                at.truncate(len);
            }
        }
        _ => {}
    }
}

/// JSON pointers to every array of `v`.
fn array_pointers(v: &Value, at: &mut String, out: &mut Vec<String>) {
    match v {
        Value::Array(items) => {
            out.push(at.clone());
            for (i, item) in items.iter().enumerate() {
                let len = at.len();
                at.push_str(&format!("/{i}"));
                array_pointers(item, at, out);
                at.truncate(len);
            }
        }
        Value::Object(map) => {
            for (k, item) in map {
                let len = at.len();
                at.push('/');
                at.push_str(k);
                array_pointers(item, at, out);
                at.truncate(len);
            }
        }
        _ => {}
    }
}

fn mutate_law(rng: &mut ChaCha8Rng, law: &mut Value) {
    for _ in 0..rng.random_range(1..=3) {
        // Half the mutations aim at the tree, where cycles and bad
        // indices live.
        let mut scope = if rng.random_bool(0.5) {
            "/tree".to_string()
        } else {
            String::new()
        };
        let target = law.pointer(&scope).cloned().unwrap_or(Value::Null);
        let mut numbers = Vec::new();
        number_pointers(&target, &mut scope.clone(), &mut numbers);
        let mut arrays = Vec::new();
        array_pointers(&target, &mut scope, &mut arrays);
        if rng.random_bool(0.75) && !numbers.is_empty() {
            let p = &numbers[rng.random_range(0..numbers.len())];
            let new: Value = match rng.random_range(0..9) {
                0..=3 => rng.random_range(0..40u64).into(),
                4 => (1u64 << rng.random_range(30..64)).into(),
                5 => u64::MAX.into(),
                6 => (-1i64).into(),
                7 => [1e308, -1e308, 1e10, 0.5, -0.0, 1e-300][rng.random_range(0..6)].into(),
                _ => Value::Null,
            };
            if let Some(slot) = law.pointer_mut(p) {
                *slot = new;
            }
        } else if !arrays.is_empty() {
            let p = &arrays[rng.random_range(0..arrays.len())];
            if let Some(Value::Array(items)) = law.pointer_mut(p) {
                if items.is_empty() || rng.random_bool(0.3) {
                    let copy = items.first().cloned().unwrap_or(Value::from(0));
                    items.push(copy);
                } else {
                    let i = rng.random_range(0..items.len());
                    items.remove(i);
                }
            }
        }
    }
}

/// Every use a command makes of an accepted law.
fn exercise(law: &mpcgen::ir::ExplicitLaw, rng: &mut ChaCha8Rng) {
    for _ in 0..8 {
        let x: Vec<f64> = law
            .x_min
            .iter()
            .zip(&law.x_max)
            .map(|(lo, hi)| {
                let w = hi - lo;
                rng.random_range((lo - 0.1 * w)..=(hi + 0.1 * w))
            })
            .collect();
        let _ = law.evaluate(&x);
        let _ = law.evaluate_emitted(&x);
        let _ = law.evaluate_scan(&x);
        let _ = law.infeasibility(&x, true);
    }
    let _ = law.evaluate(&vec![f64::NAN; law.n_x]);
    let _ = mpcgen::inspect::render_table(&mpcgen::inspect::report(law));
    if law.n_x >= 2 {
        if let Ok(slice) = mpcgen::plot::parse_slice(law, "0,1", &[]) {
            let _ = mpcgen::plot::slice_polygons(law, &slice);
        }
    }
}

#[test]
fn the_law_loader_and_every_use_of_an_accepted_law_never_panic() {
    let bases: Vec<Value> = ["double_integrator", "unicycle_dlqr"]
        .iter()
        .map(|n| {
            let text = std::fs::read(root().join(format!("generated/src/{n}.law.json"))).unwrap();
            serde_json::from_slice(&text).unwrap()
        })
        .collect();
    let (mut accepted, mut refused) = (0, 0);
    for seed in 0..LAW_CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut law = bases[rng.random_range(0..bases.len())].clone();
        mutate_law(&mut rng, &mut law);
        let bytes = serde_json::to_vec(&law).unwrap();
        let loaded = catch_unwind(|| mpcgen::inspect::parse_law("fuzz.law.json", &bytes));
        let Ok(loaded) = loaded else {
            panic!("seed {seed}: the law loader panicked");
        };
        match loaded {
            Ok(law) => {
                let used = catch_unwind(AssertUnwindSafe(|| exercise(&law, &mut rng)));
                assert!(
                    used.is_ok(),
                    "seed {seed}: an accepted law made a command panic"
                );
                accepted += 1;
            }
            Err(e) => {
                assert_eq!(e.exit_code(), 2, "seed {seed}: {e}");
                refused += 1;
            }
        }
    }
    eprintln!("{accepted} laws accepted, {refused} refused");
    assert!(
        accepted > 10 && refused > 10,
        "{accepted} accepted, {refused} refused"
    );
}
