//! The hostile-input corpus: every command of `mpcgen` on hostile specs,
//! law files, points files, special files (FIFOs, devices, directories,
//! files above the size limits), flags and output paths, each run under a
//! memory cap (`ulimit -v`) and a time limit. Every run must
//!
//! * exit with code 2 (bad input) or 3 (the solver could not finish), not
//!   by a signal (an abort, or the kill at the time limit);
//! * say why on standard error (`mpcgen: ...`), and never "panicked";
//! * print nothing on standard output (no partial result);
//! * leave the scratch directory exactly as it was (no partial, temporary
//!   or replaced file).
//!
//! The static part of the corpus is `tests/hostile/{specs,laws}` (one file
//! per class, named after it); the special files are made at run time.
//! Output safety under concurrency and after a killed run is tested below
//! the corpus.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Address-space cap of each run (KiB for `ulimit -v`): 2 GiB. A normal
/// run of these commands reserves a few hundred MB (thread stacks and
/// allocator arenas); the runs grew to 2-5 GB on `/dev/zero`.
const MEMORY_CAP_KIB: u64 = 2 << 20;

/// Wall-clock limit of each run: the refusals take milliseconds, the
/// issue's hangs ran until killed.
const TIME_LIMIT: Duration = Duration::from_secs(20);

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn corpus(kind: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(manifest().join("tests/hostile").join(kind))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mpcgen-hostile-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One finished (or killed) run.
struct Run {
    code: Option<i32>,
    stdout: Vec<u8>,
    stderr: String,
    timed_out: bool,
}

/// Runs `mpcgen ARGS` under the memory cap and the time limit.
fn capped(args: &[OsString]) -> Run {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEMORY_CAP_KIB} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_mpcgen"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh runs");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let err_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let start = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > TIME_LIMIT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    Run {
        code: status.code(),
        stdout: out_reader.join().unwrap(),
        stderr: String::from_utf8_lossy(&err_reader.join().unwrap()).into_owned(),
        timed_out,
    }
}

/// Every entry under `dir` (not following links) with its type and, for
/// regular files, its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, (String, Vec<u8>)> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let t = e.file_type().unwrap();
            let bytes = if t.is_file() && e.metadata().unwrap().len() < (1 << 20) {
                std::fs::read(e.path()).unwrap()
            } else {
                Vec::new()
            };
            if t.is_dir() {
                todo.push(e.path());
            }
            out.insert(e.path(), (format!("{t:?}"), bytes));
        }
    }
    out
}

fn os(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<OsString> {
    args.iter().map(|a| a.as_ref().to_os_string()).collect()
}

/// Runs one hostile case and returns what is wrong with it (empty: fine).
fn check(label: &str, args: &[OsString], area: &Path) -> Vec<String> {
    let before = snapshot(area);
    let run = capped(args);
    let mut wrong = Vec::new();
    if run.timed_out {
        wrong.push(format!("ran past {TIME_LIMIT:?}"));
    }
    match run.code {
        Some(2) | Some(3) => {}
        Some(c) => wrong.push(format!("exit code {c}")),
        None => wrong.push("killed by a signal".into()),
    }
    let message = run.stderr.trim();
    if !message.starts_with("mpcgen: ") || message.len() <= "mpcgen: ".len() {
        wrong.push(format!("no message on stderr: {message:?}"));
    }
    if message.contains("panicked") || message.contains("RUST_BACKTRACE") {
        wrong.push(format!("panic: {message}"));
    }
    if !run.stdout.is_empty() {
        wrong.push(format!(
            "printed a result: {:?}",
            String::from_utf8_lossy(&run.stdout)
        ));
    }
    let after = snapshot(area);
    if after != before {
        let added: Vec<_> = after.keys().filter(|k| !before.contains_key(*k)).collect();
        let gone: Vec<_> = before.keys().filter(|k| !after.contains_key(*k)).collect();
        wrong.push(format!(
            "changed the scratch files (added {added:?}, removed {gone:?})"
        ));
    }
    wrong
        .into_iter()
        .map(|w| format!("{label}: {w}\n    stderr: {message}"))
        .collect()
}

#[test]
fn every_command_refuses_hostile_input_cleanly() {
    let area = scratch("corpus");
    let out = area.join("out");
    std::fs::create_dir(&out).unwrap();
    let regen_specs = area.join("regen-specs");
    std::fs::create_dir(&regen_specs).unwrap();
    let points = area.join("points.json");
    std::fs::write(&points, "[[0.1, 0.2]]").unwrap();
    let root = manifest().join("..");
    let di_spec = root.join("specs/double_integrator.json");
    let di_law = root.join("generated/src/double_integrator.law.json");
    let dlqr_spec = root.join("specs/unicycle_dlqr.json");

    // Special files.
    let special = area.join("special");
    std::fs::create_dir(&special).unwrap();
    let fifo = special.join("fifo.json");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let dir_json = special.join("dir.json");
    std::fs::create_dir(&dir_json).unwrap();
    let sparse = |name: &str, len: u64| {
        let p = special.join(name);
        std::fs::File::create(&p).unwrap().set_len(len).unwrap();
        p
    };
    let big_spec = sparse("big.json", mpcgen::input::MAX_SPEC_BYTES + 1);
    let big_points = sparse("big_points.json", mpcgen::input::MAX_POINTS_BYTES + 1);
    let big_law = sparse("big.law.json", mpcgen::input::MAX_LAW_BYTES + 1);
    let full_link = special.join("full.svg");
    std::os::unix::fs::symlink("/dev/full", &full_link).unwrap();
    let fifo_svg = special.join("fifo.svg");
    assert!(Command::new("mkfifo")
        .arg(&fifo_svg)
        .status()
        .unwrap()
        .success());
    let a_file = special.join("a_file");
    std::fs::write(&a_file, "").unwrap();
    // An output directory whose NAME.law.json is a directory: the build
    // must not write NAME.rs either.
    let law_is_dir = area.join("law-is-dir");
    std::fs::create_dir_all(law_is_dir.join("unicycle_dlqr.law.json")).unwrap();

    let mut cases: Vec<(String, Vec<OsString>)> = Vec::new();
    let mut specs: Vec<PathBuf> = corpus("specs");
    specs.extend([
        fifo.clone(),
        dir_json.clone(),
        big_spec.clone(),
        "/dev/zero".into(),
        "/dev/null".into(),
        special.join("missing.json"),
    ]);
    for spec in &specs {
        let name = spec.file_name().unwrap().to_string_lossy().into_owned();
        let regen_dir = regen_specs.join(&name);
        std::fs::create_dir(&regen_dir).unwrap();
        std::os::unix::fs::symlink(spec, regen_dir.join("spec.json")).unwrap();
        let commands = [
            os(&[&"build", &"--quiet", &"--out-dir", &out, spec]),
            os(&[&"eval", &"--quiet", spec, &"--points", &points]),
            os(&[&"verify", &"--quiet", &"--samples", &"5", spec]),
            os(&[&"solve", &"--quiet", spec]),
            os(&[&"export-mpqp", spec]),
            os(&[
                &"regen",
                &"--quiet",
                &"--specs",
                &regen_dir,
                &"--out-dir",
                &out,
            ]),
            os(&[
                &"regen",
                &"--quiet",
                &"--check",
                &"--specs",
                &regen_dir,
                &"--out-dir",
                &out,
            ]),
        ];
        for c in commands {
            cases.push((format!("spec {name}: {}", c[0].to_string_lossy()), c));
        }
    }
    let mut laws: Vec<PathBuf> = corpus("laws");
    laws.extend([
        fifo.clone(),
        dir_json.clone(),
        big_law.clone(),
        "/dev/zero".into(),
        special.join("missing.law.json"),
    ]);
    for law in &laws {
        let name = law.file_name().unwrap().to_string_lossy().into_owned();
        let commands = [
            os(&[&"inspect", law]),
            os(&[&"inspect", &"--json", law]),
            os(&[
                &"plot",
                law,
                &"--dims",
                &"0,1",
                &"-o",
                &out.join("slice.svg"),
            ]),
            os(&[
                &"plot",
                law,
                &"--dims",
                &"0,1",
                &"--value",
                &"u0",
                &"--resolution",
                &"20",
                &"-o",
                &out.join("u0.svg"),
            ]),
            os(&[&"eval", &di_spec, &"--points", &points, &"--law", law]),
            os(&[
                &"verify",
                &"--quiet",
                &di_spec,
                &"--samples",
                &"5",
                &"--law",
                law,
            ]),
        ];
        for c in commands {
            cases.push((format!("law {name}: {}", c[0].to_string_lossy()), c));
        }
    }
    for p in [
        fifo.clone(),
        dir_json.clone(),
        big_points.clone(),
        "/dev/zero".into(),
        corpus("specs")[0].clone(),
    ] {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        cases.push((
            format!("points {name}: eval --law"),
            os(&[&"eval", &di_spec, &"--points", &p, &"--law", &di_law]),
        ));
        cases.push((
            format!("points {name}: eval"),
            os(&[&"eval", &"--quiet", &di_spec, &"--points", &p]),
        ));
    }
    let flags_and_outputs: Vec<(&str, Vec<OsString>)> = vec![
        (
            "--threads 100000",
            os(&[&"solve", &"--threads", &"100000", &di_spec]),
        ),
        (
            // Hours of online solves: the time limit ends the sampling.
            "verify --samples 1e9 --time-limit 1",
            os(&[
                &"verify",
                &"--quiet",
                &"--samples",
                &"1000000000",
                &"--time-limit",
                &"1",
                &di_spec,
            ]),
        ),
        (
            "verify --partition-only --samples 1e9 --time-limit 1",
            os(&[
                &"verify",
                &"--quiet",
                &"--partition-only",
                &"--samples",
                &"1000000000",
                &"--time-limit",
                &"1",
                &di_spec,
            ]),
        ),
        (
            "--threads 257 (build)",
            os(&[
                &"build",
                &"--threads",
                &"257",
                &"--out-dir",
                &out,
                &dlqr_spec,
            ]),
        ),
        (
            "--threads 100000 (eval --law)",
            os(&[
                &"eval",
                &di_spec,
                &"--points",
                &points,
                &"--law",
                &di_law,
                &"--threads",
                &"100000",
            ]),
        ),
        (
            "plot -o a link to /dev/full",
            os(&[&"plot", &di_law, &"--dims", &"0,1", &"-o", &full_link]),
        ),
        (
            "plot -o a FIFO",
            os(&[&"plot", &di_law, &"--dims", &"0,1", &"-o", &fifo_svg]),
        ),
        (
            "plot -o a directory",
            os(&[&"plot", &di_law, &"--dims", &"0,1", &"-o", &out]),
        ),
        (
            "build --out-dir a file",
            os(&[&"build", &"--quiet", &"--out-dir", &a_file, &dlqr_spec]),
        ),
        (
            "build --out-dir under a file",
            os(&[
                &"build",
                &"--quiet",
                &"--out-dir",
                &a_file.join("sub"),
                &dlqr_spec,
            ]),
        ),
        (
            "build with NAME.law.json a directory",
            os(&[&"build", &"--quiet", &"--out-dir", &law_is_dir, &dlqr_spec]),
        ),
        (
            "build of one spec twice",
            os(&[
                &"build",
                &"--quiet",
                &"--out-dir",
                &out,
                &dlqr_spec,
                &dlqr_spec,
            ]),
        ),
    ];
    for (label, c) in flags_and_outputs {
        cases.push((label.to_string(), c));
    }

    let start = Instant::now();
    let mut wrong = Vec::new();
    for (label, args) in &cases {
        wrong.extend(check(label, args, &area));
    }
    assert!(
        wrong.is_empty(),
        "{} of {} hostile runs misbehaved:\n{}",
        wrong.len(),
        cases.len(),
        wrong.join("\n")
    );
    // The special files are still what they were.
    assert!(std::fs::symlink_metadata(&full_link)
        .unwrap()
        .file_type()
        .is_symlink());
    eprintln!("{} hostile runs in {:?}", cases.len(), start.elapsed());
    std::fs::remove_dir_all(&area).unwrap();
}

#[test]
fn the_cap_leaves_good_runs_alone() {
    // The corpus' cap and limit do not themselves make runs fail.
    let root = manifest().join("..");
    let area = scratch("good");
    let points = area.join("points.json");
    std::fs::write(&points, "[[0.1, 0.2]]").unwrap();
    for args in [
        os(&[
            &"inspect",
            &root.join("generated/src/unicycle_paper.law.json"),
        ]),
        os(&[
            &"eval",
            &root.join("specs/double_integrator.json"),
            &"--points",
            &points,
        ]),
        os(&[
            &"build",
            &"--quiet",
            &"--out-dir",
            &area.join("new/nested/dir"),
            &root.join("specs/unicycle_dlqr.json"),
        ]),
    ] {
        let run = capped(&args);
        assert_eq!(run.code, Some(0), "{args:?}: {}", run.stderr);
    }
    assert!(area.join("new/nested/dir/unicycle_dlqr.rs").is_file());
    std::fs::remove_dir_all(&area).unwrap();
}

fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn concurrent_builds_of_one_spec_into_one_directory_all_succeed() {
    // They shared one fixed temporary name: 11 failures in 200.
    let area = scratch("concurrent");
    let spec = manifest().join("../specs/unicycle_dlqr.json");
    for _ in 0..10 {
        let children: Vec<_> = (0..3)
            .map(|_| {
                Command::new(env!("CARGO_BIN_EXE_mpcgen"))
                    .args(["build", "--quiet", "--out-dir"])
                    .arg(&area)
                    .arg(&spec)
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let out = c.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    let committed = manifest().join("../generated/src");
    for f in ["unicycle_dlqr.rs", "unicycle_dlqr.law.json"] {
        assert!(std::fs::read(area.join(f)).unwrap() == std::fs::read(committed.join(f)).unwrap());
    }
    assert!(temporaries(&area).is_empty(), "{:?}", temporaries(&area));
    std::fs::remove_dir_all(&area).unwrap();
}

#[test]
fn a_build_removes_the_temporaries_of_killed_runs_only() {
    let area = scratch("stale");
    // Left by a killed run: a pid above the kernel's largest (4194304).
    let dead = ".unicycle_dlqr.law.json.4294967295-0-00000000deadbeef.tmp";
    // Of a run still going (this test process).
    let live = format!(
        ".unicycle_dlqr.rs.{}-0-00000000000000aa.tmp",
        std::process::id()
    );
    for f in [dead, live.as_str()] {
        std::fs::write(area.join(f), "partial").unwrap();
    }
    // A second spec that loads but then fails (its zero-order hold
    // overflows): the cleanup happens once the names are known, before
    // any solve.
    let bad = area.join("bad.json");
    let text = std::fs::read_to_string(manifest().join("../specs/unicycle_dlqr.json"))
        .unwrap()
        .replace("\"unicycle_dlqr\"", "\"other\"")
        .replace("\"ts\": 0.1", "\"ts\": 1e12")
        .replace("\"v_ref\": 0.3", "\"v_ref\": 1e12");
    std::fs::write(&bad, text).unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
        .args(["build", "--quiet", "--out-dir"])
        .arg(&area)
        .arg(manifest().join("../specs/unicycle_dlqr.json"))
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mut left = temporaries(&area);
    left.sort();
    if Path::new("/proc/self").exists() {
        assert_eq!(left, [live]);
    }
    std::fs::remove_dir_all(&area).unwrap();
}

#[test]
fn a_closed_standard_output_is_an_error_not_a_panic() {
    // `mpcgen … | head`: print! panicked on the closed pipe. The child's
    // standard output is a pipe whose reading end is closed before it
    // starts, so its first write fails whatever the scheduling.
    let root = manifest().join("..");
    let area = scratch("pipe");
    let points = area.join("points.json");
    std::fs::write(&points, "[[0.1, 0.2]]").unwrap();
    let spec = root.join("specs/double_integrator.json");
    for args in [
        os(&[&"verify", &"--quiet", &"--samples", &"300", &spec]),
        os(&[&"eval", &"--quiet", &spec, &"--points", &points]),
        os(&[&"solve", &"--quiet", &spec]),
    ] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(env!("CARGO_BIN_EXE_mpcgen"))
            .args(&args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("(standard output): cannot write"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&area).unwrap();
}
