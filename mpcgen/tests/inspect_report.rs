//! `mpcgen inspect`: the figures of a law against independent counts — a
//! hand-made partition, the hyperplanes counted from the region rows, the
//! sizes of the `static` tables and the constants of the emitted module
//! (parsed with `syn`), and the output of the `mpcgen inspect --json` binary;
//! `inspect --leaf-points` writes what `mpcgen::coverage` computes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use mpcgen::geometry::Bounds;
use mpcgen::inspect::{control_worst_case, report, LawReport};
use mpcgen::ir::{ControllerKind, ExplicitLaw, FloatKind, Provenance};
use mpcgen::partition::{AffineLaw, CriticalRegion, Halfspace, Partition, SolveStats};

/// Two copies of one facet computed from different KKT systems differ by
/// round-off; the hand-made copies below differ by 1e-13, distinct facets
/// by O(1).
const SAME_PLANE: f64 = 1e-9;

fn halfspace(a: &[f64], b: f64) -> Halfspace {
    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    Halfspace {
        a: a.iter().map(|v| v / norm).collect(),
        b: b / norm,
    }
}

fn region(halfspaces: Vec<Halfspace>, g: f64) -> CriticalRegion {
    CriticalRegion {
        active_set: vec![],
        halfspaces,
        law: AffineLaw {
            f: vec![0.0, 0.0],
            g: vec![g],
        },
        interior_point: vec![0.0; 2],
        inscribed_radius: 0.1,
        bounds: None,
    }
}

/// Box [-2,2]×[-1,1]: R0 = {x0 <= 0}, R1 = {x0 >= 0, x1 <= 0, x0 + x1 <= 1.5},
/// R2 = {x0 >= 0, x1 >= 0, x0 + x1 <= 1.5}; R1 and R2 share a law. Seven
/// rows on three hyperplanes (x0 = 0, x1 = 0, x0 + x1 = 1.5); one copy of
/// x0 = 0 is perturbed by round-off.
fn planar() -> ExplicitLaw {
    let p = Partition {
        n_theta: 2,
        n_out: 1,
        region: Bounds {
            lo: vec![-2.0, -1.0],
            hi: vec![2.0, 1.0],
        },
        regions: vec![
            region(vec![halfspace(&[1.0, 0.0], 0.0)], 0.5),
            region(
                vec![
                    halfspace(&[-1.0, 1e-13], 0.0),
                    halfspace(&[0.0, 1.0], 0.0),
                    halfspace(&[1.0, 1.0], 1.5),
                ],
                -1.0,
            ),
            region(
                vec![
                    halfspace(&[-1.0, 0.0], 0.0),
                    halfspace(&[0.0, -1.0], 0.0),
                    halfspace(&[1.0, 1.0], 1.5),
                ],
                -1.0,
            ),
        ],
        boundary: vec![halfspace(&[1.0, 1.0], 1.5)],
        stats: SolveStats {
            candidates: 5,
            lps: 12,
            qps: 3,
            licq_rejected: 0,
            lower_dimensional: 2,
            seconds: 0.25,
        },
    };
    mpcgen::pipeline::law_from_partition(
        Provenance {
            name: "planar".into(),
            spec_file: "specs/planar.json".into(),
            spec_hash: "ab".repeat(32),
            tool_version: "test".into(),
        },
        ControllerKind::Mpc,
        FloatKind::F32,
        &p,
    )
    .expect("law tables")
}

/// Distinct hyperplanes among the region rows, by pairwise comparison up
/// to orientation (quadratic, fine for a test).
fn distinct_hyperplanes(law: &ExplicitLaw) -> usize {
    let n = law.n_x;
    let mut seen: Vec<Vec<f64>> = Vec::new();
    for r in &law.regions {
        for (a, b) in r.a.chunks_exact(n).zip(&r.b) {
            let row: Vec<f64> = a.iter().chain(std::iter::once(b)).copied().collect();
            let same = |p: &Vec<f64>, sign: f64| {
                p.iter()
                    .zip(&row)
                    .all(|(x, y)| (x - sign * y).abs() < SAME_PLANE)
            };
            if !seen.iter().any(|p| same(p, 1.0) || same(p, -1.0)) {
                seen.push(row);
            }
        }
    }
    seen.len()
}

#[test]
fn planar_report_counts_by_hand() {
    let law = planar();
    let r = report(&law);
    assert_eq!((r.n_x, r.n_u), (2, 1));
    assert_eq!(r.regions, 3);
    assert_eq!(r.unique_laws, 2);
    assert_eq!(r.halfspaces, 7);
    assert_eq!(r.hyperplanes, 3);
    assert_eq!(distinct_hyperplanes(&law), 3);
    assert_eq!(r.spec_hash, "ab".repeat(32));
    assert_eq!(r.build_seconds, Some(0.25));
    assert_eq!(r.solve.lps, 12);
    // Two laws need at least one test to tell apart.
    assert!(r.tree.depth >= 1 && r.tree.nodes >= 1, "{:?}", r.tree);
    // Table bytes: each scalar type's figure is the static tables of the
    // module emitted in that type, counted from its source (the grid, sized
    // from the bytes the region table leaves, may differ between types);
    // f64 tables hold at least the f32 entries' count, at twice the size.
    for (float, bytes) in [
        (FloatKind::F32, r.table_bytes.f32),
        (FloatKind::F64, r.table_bytes.f64),
    ] {
        let mut as_float = law.clone();
        as_float.float = float;
        let module = parse_emitted(&mpcgen::emit::emit_module(&as_float).unwrap());
        assert_eq!(module.table_bytes, bytes, "{float:?}");
    }
    let reals = (r.unique_laws * r.n_u) * (r.n_x + 1);
    assert!(r.table_bytes.f64 >= r.table_bytes.f32 + 4 * reals);
    assert_eq!(r.table_bytes.emitted, r.table_bytes.f32);
    let text = mpcgen::inspect::render_table(&r);
    assert!(text.contains("regions") && text.contains(&"ab".repeat(32)));
}

#[test]
fn a_law_without_facets_costs_the_box_test_and_one_law() {
    // One region covering the box (the DLQR form): no tree test, so a call
    // is the box test (2 comparisons per coordinate) and u = F x + g.
    let p = Partition {
        n_theta: 3,
        n_out: 2,
        region: Bounds {
            lo: vec![-1.0; 3],
            hi: vec![1.0; 3],
        },
        regions: vec![CriticalRegion {
            active_set: vec![],
            halfspaces: vec![],
            law: AffineLaw {
                f: vec![1.0; 6],
                g: vec![0.0; 2],
            },
            interior_point: vec![0.0; 3],
            inscribed_radius: 1.0,
            bounds: None,
        }],
        boundary: vec![],
        stats: SolveStats::default(),
    };
    let law = mpcgen::pipeline::law_from_partition(
        Provenance {
            name: "lqr".into(),
            spec_file: "specs/lqr.json".into(),
            spec_hash: String::new(),
            tool_version: "test".into(),
        },
        ControllerKind::Dlqr,
        FloatKind::F64,
        &p,
    )
    .expect("law tables");
    let w = control_worst_case(&law);
    assert_eq!((w.comparisons, w.multiply_adds, w.additions), (6, 6, 2));
    assert_eq!(report(&law).tree.depth, 0);
    // No solve ran: no build time to report.
    assert_eq!(report(&law).build_seconds, None);
    assert!(mpcgen::inspect::render_table(&report(&law)).contains("not recorded"));
}

#[test]
fn one_split_and_one_guard_cost_by_hand() {
    // Box [-2, 2]: R0 = {x <= 0} with u = 2x, R1 = {0 <= x <= 1} with u = 1;
    // infeasible for x > 1. The only split that separates the two laws is
    // x <= 0 (one node); the feasible set's facet x <= 1 cuts only R1's
    // cell, so that leaf has one guard. Worst case (R1's leaf): box 2 +
    // test 1 + guard 1 comparisons; (1 test + 1 guard) · 1 + 1 · 1 law
    // multiply-adds; 1 guard subtraction + 1 offset addition.
    let line = |a: f64, b: f64| Halfspace { a: vec![a], b };
    let p = Partition {
        n_theta: 1,
        n_out: 1,
        region: Bounds {
            lo: vec![-2.0],
            hi: vec![2.0],
        },
        regions: vec![
            CriticalRegion {
                active_set: vec![],
                halfspaces: vec![line(1.0, 0.0)],
                law: AffineLaw {
                    f: vec![2.0],
                    g: vec![0.0],
                },
                interior_point: vec![-1.0],
                inscribed_radius: 1.0,
                bounds: None,
            },
            CriticalRegion {
                active_set: vec![0],
                halfspaces: vec![line(-1.0, 0.0), line(1.0, 1.0)],
                law: AffineLaw {
                    f: vec![0.0],
                    g: vec![1.0],
                },
                interior_point: vec![0.5],
                inscribed_radius: 0.5,
                bounds: None,
            },
        ],
        boundary: vec![line(1.0, 1.0)],
        stats: SolveStats::default(),
    };
    let law = mpcgen::pipeline::law_from_partition(
        Provenance {
            name: "line".into(),
            spec_file: "specs/line.json".into(),
            spec_hash: String::new(),
            tool_version: "test".into(),
        },
        ControllerKind::Mpc,
        FloatKind::F64,
        &p,
    )
    .expect("law tables");
    let r = report(&law);
    assert_eq!((r.tree.depth, r.tree.nodes, r.hyperplanes), (1, 1, 2));
    let w = r.control_worst_case;
    // The region table (2 rows) leaves bytes for a grid in front of the
    // tree: its cell index adds 1 multiplication and 1 subtraction.
    assert!(r.tree.grid_cells > 0);
    assert_eq!(
        (w.comparisons, w.multiply_adds, w.additions),
        (4, 3 + 1, 2 + 1)
    );
    // The law itself: infeasible beyond x = 1.
    assert!(law.evaluate(&[0.9]).feasible && !law.evaluate(&[1.1]).feasible);
}

#[test]
fn inconsistent_laws_are_rejected_with_the_key() {
    let good = planar();
    assert_eq!(good.validate(), Ok(()));
    let path = |law: &ExplicitLaw| law.validate().unwrap_err().path;
    let mut bad = good.clone();
    bad.format = 99;
    assert_eq!(path(&bad), "format");
    let mut bad = good.clone();
    bad.regions[1].law = 7;
    assert_eq!(path(&bad), "regions[1].law");
    let mut bad = good.clone();
    bad.regions[2].a.pop();
    assert_eq!(path(&bad), "regions[2].a");
    let mut bad = good.clone();
    bad.x_max[0] = f64::NAN;
    assert_eq!(path(&bad), "x_max[0]");
    let mut bad = good;
    bad.laws[0].g.clear();
    assert_eq!(path(&bad), "laws[0].g");
}

/// The constants and `static` table sizes of an emitted module, read from
/// its source.
struct Emitted {
    consts: BTreeMap<String, usize>,
    table_bytes: usize,
    /// Whether the module has scan leaves (a `REGION_LAW` table).
    scan: bool,
}

fn eval(expr: &syn::Expr, consts: &BTreeMap<String, usize>) -> usize {
    match expr {
        syn::Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Int(i),
            ..
        }) => i.base10_parse().unwrap(),
        syn::Expr::Path(p) => consts[&p.path.get_ident().unwrap().to_string()],
        syn::Expr::Binary(b) => {
            let (l, r) = (eval(&b.left, consts), eval(&b.right, consts));
            match b.op {
                syn::BinOp::Add(_) => l + r,
                syn::BinOp::Mul(_) => l * r,
                _ => panic!("operator in an array length"),
            }
        }
        syn::Expr::Paren(p) => eval(&p.expr, consts),
        _ => panic!("unexpected array length"),
    }
}

fn type_bytes(
    ty: &syn::Type,
    consts: &BTreeMap<String, usize>,
    aliases: &BTreeMap<String, String>,
) -> usize {
    match ty {
        syn::Type::Array(a) => eval(&a.len, consts) * type_bytes(&a.elem, consts, aliases),
        syn::Type::Path(p) => {
            let name = p.path.get_ident().unwrap().to_string();
            match aliases
                .get(&name)
                .map(String::as_str)
                .unwrap_or(name.as_str())
            {
                "f32" | "u32" => 4,
                "f64" | "u64" => 8,
                "u16" => 2,
                "u8" => 1,
                other => panic!("unknown element type {other}"),
            }
        }
        _ => panic!("unexpected table type"),
    }
}

fn parse_emitted(source: &str) -> Emitted {
    let file = syn::parse_file(source).expect("the emitted module parses");
    let mut consts = BTreeMap::new();
    let mut aliases = BTreeMap::new();
    for item in &file.items {
        match item {
            syn::Item::Const(c) if matches!(&*c.ty, syn::Type::Path(p) if p.path.is_ident("usize")) =>
            {
                let v = eval(&c.expr, &consts);
                consts.insert(c.ident.to_string(), v);
            }
            syn::Item::Type(t) => {
                if let syn::Type::Path(p) = &*t.ty {
                    aliases.insert(t.ident.to_string(), p.path.get_ident().unwrap().to_string());
                }
            }
            _ => {}
        }
    }
    let table_bytes = file
        .items
        .iter()
        .filter_map(|item| match item {
            syn::Item::Static(s) => Some(type_bytes(&s.ty, &consts, &aliases)),
            _ => None,
        })
        .sum();
    let scan = file
        .items
        .iter()
        .any(|item| matches!(item, syn::Item::Static(s) if s.ident == "REGION_LAW"));
    Emitted {
        consts,
        table_bytes,
        scan,
    }
}

fn assert_matches_module(r: &LawReport, module: &Emitted, float: FloatKind, what: &str) {
    let c = &module.consts;
    assert_eq!(c["N_X"], r.n_x, "{what}: N_X");
    assert_eq!(c["N_U"], r.n_u, "{what}: N_U");
    assert_eq!(c["N_REGIONS"], r.regions, "{what}: N_REGIONS");
    assert_eq!(c["DEPTH"], r.tree.depth, "{what}: DEPTH");
    let bytes = match float {
        FloatKind::F32 => r.table_bytes.f32,
        FloatKind::F64 => r.table_bytes.f64,
    };
    assert_eq!(module.table_bytes, bytes, "{what}: static table bytes");
    // The worst case walks at most DEPTH tests after the 2·N_X box
    // comparisons, then at most N_GUARDS guards (and a scan leaf's facets,
    // at most N_FACETS).
    let guards = c.get("N_GUARDS").copied().unwrap_or(0)
        + if module.scan {
            c.get("N_FACETS").copied().unwrap_or(0)
        } else {
            0
        };
    let w = r.control_worst_case;
    assert!(w.comparisons >= 2 * c["N_X"] + c["DEPTH"], "{what}");
    assert!(
        w.comparisons <= 2 * c["N_X"] + c["DEPTH"] + guards,
        "{what}"
    );
    // A grid adds one multiplication per coordinate (the cell index).
    let grid = if c.contains_key("N_CELLS") {
        c["N_X"]
    } else {
        0
    };
    assert!(
        w.multiply_adds <= (c["DEPTH"] + guards) * c["N_X"] + c["N_U"] * c["N_X"] + grid,
        "{what}"
    );
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `mpcgen inspect --json FILE` run as a process, parsed.
fn inspect_json(law_file: &Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .arg("inspect")
        .arg(law_file)
        .arg("--json")
        .output()
        .expect("mpcgen runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("inspect --json prints JSON")
}

#[test]
fn double_integrator_figures_agree_with_its_emitted_modules() {
    let spec = root().join("specs/double_integrator.json");
    let law = mpcgen::pipeline::build_law(&spec, &Default::default()).unwrap();
    let r = report(&law);
    assert_eq!(r.hyperplanes, distinct_hyperplanes(&law));
    for float in [FloatKind::F32, FloatKind::F64] {
        let mut as_float = law.clone();
        as_float.float = float;
        let module = parse_emitted(&mpcgen::emit::emit_module(&as_float).unwrap());
        assert_matches_module(
            &r,
            &module,
            float,
            &format!("double_integrator as {float:?}"),
        );
    }

    // The binary reads the written law file and prints the same figures.
    let dir = std::env::temp_dir().join(format!("mpcgen-inspect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("double_integrator.law.json");
    std::fs::write(&file, serde_json::to_string(&law).unwrap()).unwrap();
    let json = inspect_json(&file);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(json, serde_json::to_value(&r).unwrap());
}

#[test]
fn committed_modules_agree_with_inspect_of_their_laws() {
    let dir = root().join("generated/src");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let Some(name) = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix(".law.json"))
        else {
            continue;
        };
        let module_file = dir.join(format!("{name}.rs"));
        let module = parse_emitted(&std::fs::read_to_string(&module_file).unwrap());
        let json = inspect_json(&path);
        let r: ExplicitLaw = mpcgen::inspect::read_law(&path).unwrap();
        let figures = report(&r);
        assert_eq!(json, serde_json::to_value(&figures).unwrap(), "{name}");
        assert_matches_module(&figures, &module, r.float, name);
        assert_eq!(figures.hyperplanes, distinct_hyperplanes(&r), "{name}");
        checked += 1;
    }
    // Every spec has its committed module (`mpcgen regen`).
    let specs = std::fs::read_dir(root().join("specs"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "json")
        })
        .count();
    assert_eq!(checked, specs, "one committed law and module per spec");
}

/// `mpcgen ARGS...` run as a process.
fn mpcgen_run(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(args)
        .output()
        .expect("mpcgen runs")
}

#[test]
fn inspect_writes_leaf_points_as_a_points_file() {
    let law_file = root().join("generated/src/double_integrator.law.json");
    let dir = std::env::temp_dir().join(format!("mpcgen-coverage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out_file = dir.join("points.json");
    let out = mpcgen_run(&[
        "inspect".as_ref(),
        law_file.as_ref(),
        "--leaf-points".as_ref(),
        out_file.as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let law = mpcgen::inspect::read_law(&law_file).expect("law file");
    let cover = mpcgen::coverage::leaf_points(&law).expect("LPs solve");
    let written: Vec<Vec<f64>> =
        serde_json::from_slice(&std::fs::read(&out_file).expect("written")).expect("JSON");
    assert_eq!(written, cover.points);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary = format!(
        "{} states on {} of {} walks",
        cover.points.len(),
        cover.covered(),
        cover.walks
    );
    assert!(stdout.contains(&summary), "{stdout}");
    // `eval` reads the same file, and answers every state as the law does.
    let spec = root().join("specs/double_integrator.json");
    let eval = mpcgen_run(&[
        "eval".as_ref(),
        spec.as_ref(),
        "--law".as_ref(),
        law_file.as_ref(),
        "--points".as_ref(),
        out_file.as_ref(),
    ]);
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let answers: Vec<serde_json::Value> = serde_json::from_slice(&eval.stdout).expect("JSON");
    assert_eq!(answers.len(), cover.points.len());
    for (a, x) in answers.iter().zip(&cover.points) {
        assert_eq!(a["feasible"], law.evaluate(x).feasible, "{x:?}: {a}");
    }
    // With --json the report is refused, not silently dropped.
    let other = dir.join("other.json");
    let both = mpcgen_run(&[
        "inspect".as_ref(),
        law_file.as_ref(),
        "--json".as_ref(),
        "--leaf-points".as_ref(),
        other.as_ref(),
    ]);
    assert_eq!(both.status.code(), Some(2));
    assert!(!other.exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// `inspect --leaf-points` under a time limit: one that passes at once
/// stops with exit 3 and writes nothing; a zero limit is exit 2; the
/// limit without `--leaf-points` is refused by the parser.
#[test]
fn inspect_leaf_points_holds_its_time_limit() {
    let law_file = root().join("generated/src/three_masses.law.json");
    let dir = std::env::temp_dir().join(format!("mpcgen-coverage-limit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out_file = dir.join("points.json");
    let run = |limit: &str| {
        mpcgen_run(&[
            "inspect".as_ref(),
            law_file.as_ref(),
            "--leaf-points".as_ref(),
            out_file.as_ref(),
            "--time-limit".as_ref(),
            limit.as_ref(),
        ])
    };
    let out = run("1e-6");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("time limit reached"), "{err}");
    assert!(!out_file.exists(), "nothing written");
    let out = run("0");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--time-limit"));
    let out = mpcgen_run(&[
        "inspect".as_ref(),
        law_file.as_ref(),
        "--time-limit".as_ref(),
        "5".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!out_file.exists());
    std::fs::remove_dir_all(&dir).expect("cleanup");
}
