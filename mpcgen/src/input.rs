//! Bounded reading of the input files (spec, `--points`, law files).
//!
//! Every input is a regular file of at most a stated size: a FIFO would
//! block the process until a writer appears, a device such as `/dev/zero`
//! never ends, and a directory is a mistake. The file's type and size are
//! checked before it is opened and again on the opened handle, and the read
//! itself is capped ([`std::io::Read::take`]), so a file that grows while it
//! is read is refused instead of filling memory.

use std::io::Read;
use std::path::Path;

use thiserror::Error;

/// Largest spec file read: 16 MiB. A spec is parsed into a JSON tree of up
/// to ~16 bytes of memory per input byte (a number as short as `0,`
/// becomes a 32-byte value), so this keeps parsing below ~300 MB; the
/// largest spec the size limits admit ([`crate::spec::MAX_MPQP_VARIABLES`])
/// is a few megabytes, and a hand-written one a few kilobytes at most.
pub const MAX_SPEC_BYTES: u64 = 16 << 20;

/// Largest `--points` file read: 16 MiB, about a million points of a
/// few states; parsed straight into vectors (at most ~12 bytes of memory
/// per input byte, `[0],` for a one-state point).
pub const MAX_POINTS_BYTES: u64 = 16 << 20;

/// Largest law file read, and written (`regen::committed_law_json`
/// refuses a larger law): 512 MiB. Parsed straight into the law's tables
/// (at most ~8 bytes of memory per input byte, for lists of empty lists),
/// so at most ~4 GB. A law of about a thousand regions in six states is a
/// few megabytes; random five-state problems of 84,000 regions write
/// 305 MB (pretty-printed, a number a line).
pub const MAX_LAW_BYTES: u64 = 512 << 20;

/// Why an input file was not read.
#[derive(Debug, Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    /// Not a regular file.
    #[error("is {kind}, not a regular file (mpcgen reads regular files only)")]
    NotRegular {
        /// What it is instead ("a directory", "a FIFO", ...).
        kind: &'static str,
    },
    /// Larger than the limit for this kind of input.
    #[error("{size} bytes is more than the {limit}-byte limit for {what}")]
    TooLarge {
        /// Bytes found (at least; a growing file is not read to its end).
        size: u64,
        /// The limit.
        limit: u64,
        /// The kind of input ("a spec", ...).
        what: &'static str,
    },
}

/// What a non-regular file is, for the message.
pub fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_file() {
        "a regular file"
    } else {
        "a special file"
    }
}

fn check_regular(
    meta: &std::fs::Metadata,
    limit: u64,
    what: &'static str,
) -> Result<(), InputError> {
    if !meta.is_file() {
        return Err(InputError::NotRegular {
            kind: file_kind(&meta.file_type()),
        });
    }
    if meta.len() > limit {
        return Err(InputError::TooLarge {
            size: meta.len(),
            limit,
            what,
        });
    }
    Ok(())
}

/// The bytes of the regular file at `path` (symbolic links followed), at
/// most `limit` of them; `what` names the kind of input in the message.
pub fn read_regular(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, InputError> {
    // Checked before opening: opening a FIFO for reading blocks.
    check_regular(&std::fs::metadata(path)?, limit, what)?;
    let file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    check_regular(&meta, limit, what)?;
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    let read = bytes.len() as u64;
    if read > limit {
        return Err(InputError::TooLarge {
            size: read,
            limit,
            what,
        });
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("mpcgen-input-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_regular_file_within_the_limit_is_read_whole() {
        let d = scratch("ok");
        let f = d.join("x.json");
        std::fs::write(&f, b"[1, 2]").unwrap();
        assert_eq!(read_regular(&f, 6, "a test").unwrap(), b"[1, 2]");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_file_above_the_limit_is_refused_without_reading_it() {
        let d = scratch("big");
        let f = d.join("big.json");
        // A sparse file: its size is known without writing the bytes.
        std::fs::File::create(&f)
            .unwrap()
            .set_len(MAX_SPEC_BYTES + 1)
            .unwrap();
        match read_regular(&f, MAX_SPEC_BYTES, "a spec") {
            Err(InputError::TooLarge { size, limit, .. }) => {
                assert_eq!((size, limit), (MAX_SPEC_BYTES + 1, MAX_SPEC_BYTES));
            }
            other => panic!("expected TooLarge, got {other:?}"),
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn directories_and_devices_are_refused_by_kind() {
        let d = scratch("kinds");
        let e = read_regular(&d, MAX_SPEC_BYTES, "a spec").unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        #[cfg(unix)]
        {
            let e = read_regular(Path::new("/dev/zero"), MAX_SPEC_BYTES, "a spec").unwrap_err();
            assert!(e.to_string().contains("character device"), "{e}");
        }
        let e = read_regular(&d.join("missing"), MAX_SPEC_BYTES, "a spec").unwrap_err();
        assert!(matches!(e, InputError::Io(_)), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let d = scratch("fifo");
        let f = d.join("spec.json");
        let made = std::process::Command::new("mkfifo")
            .arg(&f)
            .status()
            .unwrap();
        assert!(made.success());
        let e = read_regular(&f, MAX_SPEC_BYTES, "a spec").unwrap_err();
        assert!(e.to_string().contains("a FIFO"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
