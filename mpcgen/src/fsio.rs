//! File output that never leaves half a file behind.
//!
//! Each file is written to a temporary sibling with a name of its own
//! (`.FILE.PID-COUNTER-RANDOM.tmp`, so concurrent runs never share one) and
//! renamed over the target. A set of files is written as a batch: every
//! temporary is complete before the first rename, so a failure while
//! writing (a full disk, a bad path) changes none of the targets, and the
//! renames that follow are single directory operations. Temporaries are
//! removed on every error path (a guard removes them when dropped); those
//! of a run killed outright are removed by the next run that writes to the
//! same directory ([`remove_stale_temps`]). Only regular files are replaced:
//! a directory, device or FIFO at a target path is an error, and a symbolic
//! link is followed to the file it names.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::Error;

/// Suffix of every temporary file.
const TEMP_SUFFIX: &str = ".tmp";

/// Attempts at a fresh temporary name before giving up: a clash needs the
/// same process id, counter and 64 random bits, so a second attempt is
/// already a sign of a foreign file.
const TEMP_ATTEMPTS: usize = 4;

/// Per-process counter of temporaries.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary file that is removed when dropped, unless renamed into place.
struct Temp {
    path: PathBuf,
    armed: bool,
}

impl Drop for Temp {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn cannot_write(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::input(path.display().to_string(), format!("cannot write: {e}"))
}

/// The file a write to `path` replaces: `path` itself, or for a symbolic
/// link the file it names. Refuses anything that is not a regular file
/// (or absent).
fn target_of(path: &Path) -> Result<PathBuf, Error> {
    if path.file_name().is_none() {
        return Err(Error::input(
            path.display().to_string(),
            "not a file path (no file name)",
        ));
    }
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).map_err(|e| {
            Error::input(
                path.display().to_string(),
                format!("is a symbolic link that cannot be followed: {e}"),
            )
        })?,
        Ok(_) => path.to_path_buf(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(path.to_path_buf()),
        Err(e) => return Err(cannot_write(path, e)),
    };
    match std::fs::metadata(&target) {
        Ok(m) if m.is_file() => Ok(target),
        Ok(m) => Err(Error::input(
            path.display().to_string(),
            format!(
                "is {}, not a regular file: not replaced",
                crate::input::file_kind(&m.file_type())
            ),
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(target),
        Err(e) => Err(cannot_write(path, e)),
    }
}

/// The directory a file path lives in (`.` for a bare name).
fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `contents` to a fresh temporary beside `target`.
fn write_temp(target: &Path, contents: &[u8]) -> Result<Temp, Error> {
    let name = target
        .file_name()
        .ok_or_else(|| Error::input(target.display().to_string(), "not a file path"))?;
    let mut last = None;
    for _ in 0..TEMP_ATTEMPTS {
        let mut tmp_name = OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(
            ".{}-{}-{:016x}{TEMP_SUFFIX}",
            std::process::id(),
            TEMP_COUNTER.fetch_add(1, Ordering::Relaxed),
            rand::random::<u64>()
        ));
        let path = target.with_file_name(tmp_name);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut file) => {
                let temp = Temp { path, armed: true };
                file.write_all(contents)
                    .and_then(|()| file.flush())
                    .map_err(|e| cannot_write(target, e))?;
                return Ok(temp);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(cannot_write(target, e)),
        }
    }
    Err(cannot_write(
        target,
        last.map_or("no free temporary name".to_string(), |e| e.to_string()),
    ))
}

/// Writes every `(path, contents)` pair: all temporaries first, then the
/// renames, so a failure before the renames changes no target. Stale
/// temporaries of these files ([`remove_stale_temps`]) are removed first.
pub fn write_all_atomic(files: &[(PathBuf, &[u8])]) -> Result<(), Error> {
    let targets: Vec<PathBuf> = files
        .iter()
        .map(|(p, _)| target_of(p))
        .collect::<Result<_, _>>()?;
    for t in &targets {
        if let Some(name) = t.file_name().and_then(|n| n.to_str()) {
            remove_stale_temps(dir_of(t), &[name]);
        }
    }
    let mut temps = Vec::with_capacity(files.len());
    for (t, (_, contents)) in targets.iter().zip(files) {
        temps.push(write_temp(t, contents)?);
    }
    for ((t, (given, _)), temp) in targets.iter().zip(files).zip(&mut temps) {
        std::fs::rename(&temp.path, t).map_err(|e| cannot_write(given, e))?;
        temp.armed = false;
    }
    Ok(())
}

/// Writes `contents` to `path` through a temporary file in the same
/// directory and a rename, so a reader never sees half a file and a failure
/// leaves the old file (or none) in place.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), Error> {
    write_all_atomic(&[(path.to_path_buf(), contents)])
}

/// The error of a failed write to standard output (exit 2).
pub fn stdout_error(e: std::io::Error) -> Error {
    Error::input("(standard output)", format!("cannot write: {e}"))
}

/// Writes `text` to standard output. A closed pipe (`mpcgen … | head`) or
/// a full disk is an error, where `print!` would panic.
pub fn print_stdout(text: &str) -> Result<(), Error> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

/// Whether the process `pid` may still be running. Without `/proc` (not
/// Linux) every process counts as running, so nothing is removed.
fn may_be_running(pid: u32) -> bool {
    pid == std::process::id()
        || !Path::new("/proc/self").exists()
        || Path::new("/proc").join(pid.to_string()).exists()
}

/// Removes the temporaries of `dir/NAME` (for each of `names`) left by runs
/// that were killed while writing: `.NAME.PID-….tmp` whose process is no
/// longer running, and `.NAME.tmp` (a name with no owner to check).
/// Temporaries of running processes are left alone, so concurrent runs
/// into one directory do not disturb each other. Best effort: a directory
/// that cannot be listed, or a file that cannot be removed, is left as it is.
pub fn remove_stale_temps(dir: &Path, names: &[&str]) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(file) = file.to_str() else { continue };
        let stale = names.iter().any(|name| {
            let Some(rest) = file
                .strip_prefix('.')
                .and_then(|f| f.strip_prefix(*name))
                .and_then(|f| f.strip_suffix(TEMP_SUFFIX))
            else {
                return false;
            };
            if rest.is_empty() {
                return true;
            }
            let Some(owner) = rest.strip_prefix('.') else {
                return false;
            };
            let mut parts = owner.split('-');
            match (
                parts.next().map(str::parse::<u32>),
                parts.next(),
                parts.next(),
                parts.next(),
            ) {
                (Some(Ok(pid)), Some(_), Some(_), None) => !may_be_running(pid),
                _ => false,
            }
        });
        if stale && entry.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Checks, before any work, that `dir` can be an output directory: it is a
/// directory, or it does not exist yet and its nearest existing ancestor is
/// a directory (it is then created by [`create_out_dir`]).
pub fn check_out_dir(dir: &Path) -> Result<(), Error> {
    let mut at = dir;
    loop {
        match std::fs::metadata(at) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(m) => {
                let what = crate::input::file_kind(&m.file_type());
                let message = if at == dir {
                    format!("output directory: is {what}, not a directory")
                } else {
                    format!(
                        "output directory: cannot be created, {} is {what}",
                        at.display()
                    )
                };
                return Err(Error::input(dir.display().to_string(), message));
            }
            // Missing, or under a file ("not a directory"): look further up.
            // Any other error shows when the directory is created.
            Err(_) => match at.parent() {
                Some(p) if !p.as_os_str().is_empty() => at = p,
                _ => return Ok(()),
            },
        }
    }
}

/// Creates the output directory `dir` with its parents, as Cargo and
/// rustc do (nothing when it exists).
pub fn create_out_dir(dir: &Path) -> Result<(), Error> {
    check_out_dir(dir)?;
    std::fs::create_dir_all(dir).map_err(|e| {
        Error::input(
            dir.display().to_string(),
            format!("output directory: cannot create: {e}"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mpcgen-fsio-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn listing(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_batch_writes_every_file_and_leaves_no_temporary() {
        let d = scratch("batch");
        std::fs::write(d.join("a.rs"), b"old").unwrap();
        write_all_atomic(&[(d.join("a.rs"), b"new a"), (d.join("b.json"), b"new b")]).unwrap();
        assert_eq!(listing(&d), ["a.rs", "b.json"]);
        assert_eq!(std::fs::read(d.join("a.rs")).unwrap(), b"new a");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_directory_among_the_targets_changes_no_file() {
        let d = scratch("dir-target");
        std::fs::write(d.join("a.rs"), b"old").unwrap();
        std::fs::create_dir(d.join("a.law.json")).unwrap();
        let e = write_all_atomic(&[(d.join("a.rs"), b"new"), (d.join("a.law.json"), b"law")])
            .unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        assert_eq!(std::fs::read(d.join("a.rs")).unwrap(), b"old");
        assert_eq!(listing(&d), ["a.law.json", "a.rs"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_temporary_write_removes_the_ones_already_written() {
        let d = scratch("fail");
        // The second target's directory does not exist: its temporary
        // cannot be created after the first one was written.
        let e = write_all_atomic(&[(d.join("a.rs"), b"a"), (d.join("missing/b.rs"), b"b")])
            .unwrap_err();
        assert!(e.to_string().contains("cannot write"), "{e}");
        assert!(listing(&d).is_empty(), "{:?}", listing(&d));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_device_behind_a_symbolic_link_is_not_replaced() {
        let d = scratch("device");
        let link = d.join("out.svg");
        std::os::unix::fs::symlink("/dev/full", &link).unwrap();
        let e = write_atomic(&link, b"<svg/>").unwrap_err();
        assert!(e.to_string().contains("character device"), "{e}");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(listing(&d), ["out.svg"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_a_regular_file_is_followed() {
        let d = scratch("link");
        std::fs::write(d.join("real.svg"), b"old").unwrap();
        std::os::unix::fs::symlink(d.join("real.svg"), d.join("out.svg")).unwrap();
        write_atomic(&d.join("out.svg"), b"new").unwrap();
        assert_eq!(std::fs::read(d.join("real.svg")).unwrap(), b"new");
        assert!(std::fs::symlink_metadata(d.join("out.svg"))
            .unwrap()
            .file_type()
            .is_symlink());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed_live_ones_kept() {
        let d = scratch("stale");
        let own = std::process::id();
        // No process has a pid above the kernel's limit (4194304).
        let dead = ".x.rs.4294967295-0-0000000000000000.tmp";
        let live = format!(".x.rs.{own}-7-0000000000000001.tmp");
        let other = ".y.rs.4294967295-0-0000000000000000.tmp";
        for f in [dead, live.as_str(), ".x.rs.tmp", other, "x.rs"] {
            std::fs::write(d.join(f), b"").unwrap();
        }
        remove_stale_temps(&d, &["x.rs"]);
        if Path::new("/proc/self").exists() {
            assert_eq!(listing(&d), [live.as_str(), other, "x.rs"]);
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn concurrent_writers_of_one_file_never_collide() {
        let d = scratch("concurrent");
        let target = d.join("m.rs");
        std::thread::scope(|s| {
            for k in 0..4u8 {
                let target = &target;
                s.spawn(move || {
                    for _ in 0..50 {
                        write_atomic(target, &[k; 64]).unwrap();
                    }
                });
            }
        });
        assert_eq!(listing(&d), ["m.rs"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn out_dir_is_created_with_parents_and_a_file_is_named() {
        let d = scratch("outdir");
        let nested = d.join("a/b/c");
        check_out_dir(&nested).unwrap();
        create_out_dir(&nested).unwrap();
        assert!(nested.is_dir());
        std::fs::write(d.join("file"), b"").unwrap();
        let e = check_out_dir(&d.join("file")).unwrap_err();
        assert!(
            e.to_string().contains("is a regular file, not a directory"),
            "{e}"
        );
        let e = check_out_dir(&d.join("file/sub")).unwrap_err();
        assert!(e.to_string().contains("cannot be created"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
