//! Law files are checked before any command trusts them: bounded
//! dimensions, finite and bounded boxes, indices in range, a search tree
//! that is a tree (`ExplicitLaw::validate`), unknown and repeated keys
//! refused; and `eval --law` / `verify --law` refuse a law of another spec.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mpcgen::ir::{ExplicitLaw, LawProblem};
use mpcgen::tree::{Child, Node, MAX_DEPTH};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn committed_text(name: &str) -> String {
    std::fs::read_to_string(root().join(format!("generated/src/{name}.law.json"))).unwrap()
}

fn committed(name: &str) -> ExplicitLaw {
    serde_json::from_str(&committed_text(name)).unwrap()
}

/// The first problem `validate` finds: its path and kind.
fn problem(law: &ExplicitLaw) -> (String, LawProblem) {
    let e = law.validate().unwrap_err();
    (e.path, e.problem)
}

#[test]
fn committed_laws_pass() {
    for name in [
        "double_integrator",
        "coupled_masses",
        "unicycle_paper",
        "unicycle_dlqr",
        "three_masses",
    ] {
        assert_eq!(committed(name).validate(), Ok(()), "{name}");
    }
}

#[test]
fn absurd_dimensions_are_refused_before_any_allocation() {
    let good = committed("double_integrator");
    for n_u in [1usize << 40, 1 << 62, 1 << 63, 0] {
        let mut bad = good.clone();
        bad.n_u = n_u;
        assert!(
            matches!(problem(&bad), (p, LawProblem::Dimension { .. }) if p == "n_u"),
            "n_u = {n_u}"
        );
    }
    let mut bad = good.clone();
    bad.n_x = 1 << 40;
    assert_eq!(problem(&bad).0, "n_x");
}

#[test]
fn boxes_must_be_finite_ordered_and_bounded() {
    let good = committed("double_integrator");
    let mut bad = good.clone();
    bad.x_max[0] = 1e308;
    assert!(matches!(problem(&bad), (p, LawProblem::Magnitude { .. }) if p == "x_max[0]"));
    let mut bad = good.clone();
    bad.x_min[1] = -1e10;
    assert!(matches!(problem(&bad), (p, LawProblem::Magnitude { .. }) if p == "x_min[1]"));
    let mut bad = good.clone();
    bad.x_min[1] = bad.x_max[1];
    assert!(matches!(problem(&bad), (p, LawProblem::Unordered { .. }) if p == "x_min[1]"));
    let mut bad = good.clone();
    bad.x_max[0] = bad.x_min[0] + 1e-9;
    assert!(matches!(problem(&bad), (p, LawProblem::Narrow { .. }) if p == "x_min[0]"));
    let mut bad = good;
    bad.x_min[0] = f64::INFINITY;
    assert!(matches!(problem(&bad), (p, LawProblem::NonFinite) if p == "x_min[0]"));
}

#[test]
fn a_cycle_or_a_shared_node_is_not_a_tree() {
    let good = committed("double_integrator");
    assert!(good.tree.nodes.len() > 3);
    // A node whose child is itself.
    let mut bad = good.clone();
    bad.tree.nodes[0].below = Child::Node(0);
    assert!(matches!(problem(&bad), (p, LawProblem::ReachedTwice) if p == "tree.nodes[0]"));
    // A back edge from the last node to the root.
    let mut bad = good.clone();
    let last = bad.tree.nodes.len() - 1;
    bad.tree.nodes[last].above = Child::Node(0);
    assert!(matches!(problem(&bad), (p, LawProblem::ReachedTwice) if p == "tree.nodes[0]"));
    // A node not reached from the root.
    let mut bad = good.clone();
    bad.tree.nodes.push(Node {
        plane: 0,
        below: Child::Leaf(0),
        above: Child::Leaf(0),
    });
    let extra = bad.tree.nodes.len() - 1;
    assert_eq!(
        problem(&bad),
        (format!("tree.nodes[{extra}]"), LawProblem::Unreached)
    );
}

#[test]
fn children_must_be_numbered_after_their_node() {
    // The same tree numbered last to first: still a tree, every node
    // reached once, but the emitted walk (no step count) needs every
    // child after its node.
    let good = committed("double_integrator");
    let last = good.tree.nodes.len() - 1;
    let flip = |c: Child| match c {
        Child::Node(i) => Child::Node(last - i),
        leaf => leaf,
    };
    let mut bad = good.clone();
    bad.tree.root = flip(good.tree.root);
    bad.tree.nodes = good
        .tree
        .nodes
        .iter()
        .rev()
        .map(|n| Node {
            plane: n.plane,
            below: flip(n.below),
            above: flip(n.above),
        })
        .collect();
    let (path, found) = problem(&bad);
    assert!(
        matches!(found, LawProblem::ChildFirst { child } if child < last),
        "{path}: {found:?}"
    );
    assert!(path.starts_with("tree.nodes["), "{path}");
}

/// A chain of `len` nodes from the root; node i's children are
/// `children(i)`.
fn chain(
    good: &ExplicitLaw,
    len: usize,
    children: impl Fn(usize) -> (Child, Child),
) -> ExplicitLaw {
    let mut law = good.clone();
    law.tree.nodes = (0..len)
        .map(|i| {
            let (below, above) = children(i);
            Node {
                plane: 0,
                below,
                above,
            }
        })
        .collect();
    law.tree.root = Child::Node(0);
    law
}

#[test]
fn a_diamond_chain_is_refused_in_linear_time() {
    // 64 nodes whose two children are both the next node: 2^64 paths.
    let good = committed("double_integrator");
    let next = |i: usize| {
        if i + 1 < 64 {
            (Child::Node(i + 1), Child::Node(i + 1))
        } else {
            (Child::Leaf(0), Child::Leaf(1))
        }
    };
    let bad = chain(&good, 64, next);
    assert!(matches!(problem(&bad), (p, LawProblem::ReachedTwice) if p.starts_with("tree.nodes[")));
}

#[test]
fn depth_must_be_the_longest_path_and_within_the_construction_limit() {
    let good = committed("double_integrator");
    let mut bad = good.clone();
    bad.tree.depth += 1;
    assert!(matches!(
        problem(&bad),
        (p, LawProblem::Depth { stated, actual }) if p == "tree.depth" && stated == actual + 1
    ));
    // A proper chain (one child a leaf) longer than MAX_DEPTH.
    let len = MAX_DEPTH + 1;
    let step = |i: usize| {
        let below = if i + 1 < len {
            Child::Node(i + 1)
        } else {
            Child::Leaf(0)
        };
        (below, Child::Leaf(0))
    };
    let mut bad = chain(&good, len, step);
    bad.tree.depth = len;
    assert!(matches!(problem(&bad), (_, LawProblem::TooDeep)));
    // At MAX_DEPTH it is a valid (if poor) tree.
    let len = MAX_DEPTH;
    let step = |i: usize| {
        let below = if i + 1 < len {
            Child::Node(i + 1)
        } else {
            Child::Leaf(0)
        };
        (below, Child::Leaf(0))
    };
    let mut ok = chain(&good, len, step);
    ok.tree.depth = len;
    assert_eq!(ok.validate(), Ok(()));
}

#[test]
fn indices_out_of_range_are_named() {
    let good = committed("double_integrator");
    let planes = good.tree.plane_count();
    let mut bad = good.clone();
    bad.tree.nodes[2].plane = planes;
    assert!(matches!(
        problem(&bad),
        (p, LawProblem::Index { index, len, .. }) if p == "tree.nodes[2].plane" && index == planes && len == planes
    ));
    let mut bad = good.clone();
    bad.tree.nodes[1].above = Child::Leaf(usize::MAX);
    assert_eq!(problem(&bad).0, "tree.nodes[1].above");
    let mut bad = good.clone();
    bad.tree.region_facets[0][0].plane = usize::MAX;
    assert_eq!(problem(&bad).0, "tree.region_facets[0][0].plane");
    let mut bad = good.clone();
    let leaf = bad
        .tree
        .leaves
        .iter()
        .position(|l| l.law.is_some() && !l.regions.is_empty())
        .unwrap();
    let other = (0..bad.regions.len())
        .find(|&r| Some(bad.regions[r].law) != bad.tree.leaves[leaf].law)
        .unwrap();
    bad.tree.leaves[leaf].regions[0] = other;
    assert!(matches!(problem(&bad), (_, LawProblem::LeafRegion { .. })));
    let mut bad = good;
    bad.regions[0].b.push(0.0);
    assert!(matches!(
        problem(&bad),
        (p, LawProblem::Length { .. }) if p == "regions[0].a"
    ));
}

/// A lattice leaf of the wrong shape (not a scan leaf, too many laws, a
/// term past its laws, unsorted or empty, a term list per input missing)
/// or naming a law past the table is refused, with its path.
#[test]
fn malformed_lattices_are_named() {
    let good = committed("three_masses");
    let k = good
        .tree
        .leaves
        .iter()
        .position(|l| l.lattice.is_some())
        .expect("three_masses has lattice leaves");
    let path = format!("tree.leaves[{k}].lattice");
    let shape = |bad: &ExplicitLaw| matches!(problem(bad), (p, LawProblem::LatticeShape { .. }) if p == path);
    type Corrupt = fn(&mut mpcgen::tree::Leaf);
    let corruptions: [(&str, Corrupt); 6] = [
        ("not a scan leaf", |l| l.scan = false),
        ("nine laws", |l| {
            let lat = l.lattice.as_mut().unwrap();
            lat.laws = (0..9).collect();
        }),
        ("a term past its laws", |l| {
            let lat = l.lattice.as_mut().unwrap();
            let past = lat.laws.len();
            lat.terms[0][0] = vec![past];
        }),
        ("an unsorted term", |l| {
            let lat = l.lattice.as_mut().unwrap();
            lat.terms[0][0] = vec![1, 0];
        }),
        ("an empty term", |l| {
            l.lattice.as_mut().unwrap().terms[0][0].clear();
        }),
        ("no terms for the input", |l| {
            l.lattice.as_mut().unwrap().terms.clear();
        }),
    ];
    for (what, corrupt) in corruptions {
        let mut bad = good.clone();
        corrupt(&mut bad.tree.leaves[k]);
        assert!(shape(&bad), "{what}: {:?}", bad.validate());
    }
    let mut bad = good.clone();
    let laws = bad.laws.len();
    bad.tree.leaves[k].lattice.as_mut().unwrap().laws[0] = laws;
    assert!(matches!(
        problem(&bad),
        (p, LawProblem::Index { index, .. }) if p == format!("{path}.laws[0]") && index == laws
    ));
}

#[test]
fn unknown_and_repeated_keys_are_refused() {
    let text = committed_text("unicycle_dlqr");
    let unknown = text.replacen("\"n_x\"", "\"n_y\": 1, \"n_x\"", 1);
    let e = mpcgen::inspect::parse_law("law.json", unknown.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("unknown field `n_y`"), "{e}");
    let repeated = text.replacen("\"n_x\"", "\"n_u\": 7, \"n_x\"", 1);
    let e = mpcgen::inspect::parse_law("law.json", repeated.as_bytes()).unwrap_err();
    assert!(e.to_string().contains("duplicate field `n_u`"), "{e}");
    assert!(mpcgen::inspect::parse_law("law.json", text.as_bytes()).is_ok());
}

fn mpcgen_cmd(args: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(args)
        .output()
        .unwrap()
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mpcgen-lawfiles-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn eval_and_verify_refuse_a_law_of_another_spec() {
    let dir = scratch("other");
    let points = dir.join("points.json");
    std::fs::write(&points, "[[0.1, 0.2]]").unwrap();
    let spec = root().join("specs/double_integrator.json");
    let own = root().join("generated/src/double_integrator.law.json");
    // The law of another spec with the same dimensions: only its hash tells.
    let mut other: ExplicitLaw = committed("double_integrator");
    other.provenance.spec_hash = "0".repeat(64);
    let other_file = dir.join("other.law.json");
    std::fs::write(&other_file, serde_json::to_string(&other).unwrap()).unwrap();
    // A law of other dimensions.
    let wide = root().join("generated/src/coupled_masses.law.json");

    let ok = mpcgen_cmd(&[
        Path::new("eval"),
        &spec,
        Path::new("--points"),
        &points,
        Path::new("--law"),
        &own,
    ]);
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );

    let eval = mpcgen_cmd(&[
        Path::new("eval"),
        &spec,
        Path::new("--points"),
        &points,
        Path::new("--law"),
        &other_file,
    ]);
    let err = String::from_utf8_lossy(&eval.stderr);
    assert_eq!(eval.status.code(), Some(2), "{err}");
    assert!(err.contains(&other_file.display().to_string()), "{err}");
    assert!(err.contains(&spec.display().to_string()), "{err}");
    assert!(err.contains("sha256"), "{err}");
    assert!(eval.stdout.is_empty());

    for args in [
        vec![
            Path::new("eval"),
            &spec,
            Path::new("--points"),
            &points,
            Path::new("--law"),
            &wide,
        ],
        vec![Path::new("verify"), &spec, Path::new("--law"), &wide],
    ] {
        let out = mpcgen_cmd(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("has n_x = 4, n_u = 1"), "{err}");
        assert!(err.contains(&wide.display().to_string()), "{err}");
        assert!(err.contains(&spec.display().to_string()), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
