//! `mpcgen plot` and `mpcgen inspect` as processes: files written, exit
//! codes and messages of bad input (`INTERFACES.md`: 2 for bad input).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mpcgen::plot::{parse_slice, slice_polygons};

fn mpcgen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(args)
        .output()
        .expect("mpcgen runs")
}

/// A scratch directory holding the double integrator's law file.
fn scratch(tag: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("mpcgen-plot-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/double_integrator.json");
    let law = mpcgen::pipeline::build_law(&spec, &Default::default()).unwrap();
    let file = dir.join("double_integrator.law.json");
    std::fs::write(&file, serde_json::to_string(&law).unwrap()).unwrap();
    (dir, file)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn plot_writes_the_partition_and_the_heat_map() {
    let (dir, law_file) = scratch("ok");
    let law = mpcgen::inspect::read_law(&law_file).unwrap();
    let svg = dir.join("slice.svg");
    let out = mpcgen(&[
        "plot",
        law_file.to_str().unwrap(),
        "--dims",
        "0,1",
        "-o",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&svg).unwrap();
    let slice = parse_slice(&law, "0,1", &[]).unwrap();
    assert_eq!(
        text.matches("<polygon").count(),
        slice_polygons(&law, &slice).len()
    );

    let heat = dir.join("u0.svg");
    let out = mpcgen(&[
        "plot",
        law_file.to_str().unwrap(),
        "--dims",
        "1,0",
        "--value",
        "u0",
        "--resolution",
        "30",
        "-o",
        heat.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&heat).unwrap();
    assert!(text.starts_with("<svg") && text.contains("\nu0\n</text>"));
    // No temporary file is left behind.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_exits_2_and_names_the_culprit() {
    let (dir, law_file) = scratch("bad");
    let law = law_file.to_str().unwrap();
    let svg = dir.join("never.svg");
    let svg = svg.to_str().unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["plot", law, "--dims", "0,2", "-o", svg], "--dims: '0,2'"),
        (
            &["plot", law, "--dims", "0,1", "--value", "u1", "-o", svg],
            "--value: 'u1'",
        ),
        (
            &["plot", law, "--dims", "0,1", "--at", "1=0", "-o", svg],
            "--at: '1=0'",
        ),
        (
            &[
                "plot",
                law,
                "--dims",
                "0,1",
                "--value",
                "u0",
                "--resolution",
                "0",
                "-o",
                svg,
            ],
            "--resolution",
        ),
        (
            &["plot", "no/such.law.json", "--dims", "0,1", "-o", svg],
            "no/such.law.json: cannot read",
        ),
        (
            &["inspect", "no/such.law.json"],
            "no/such.law.json: cannot read",
        ),
    ];
    for (args, needle) in cases {
        let out = mpcgen(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
    }
    // A file that is JSON but not a law.
    let not_law = dir.join("spec.json");
    std::fs::write(&not_law, "{\"format\": 1}").unwrap();
    let out = mpcgen(&["inspect", not_law.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("not a law file"), "{}", stderr(&out));
    assert!(!Path::new(svg).exists());
    std::fs::remove_dir_all(&dir).ok();
}
