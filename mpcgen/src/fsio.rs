//! File output that never leaves half a file behind.

use std::path::Path;

use crate::error::Error;

/// Writes `contents` to `path` through a temporary file in the same
/// directory and a rename, so a reader never sees half a file and a failure
/// leaves the old file (or none) in place.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), Error> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::input(path.display().to_string(), "not a file path"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let fail =
        |e: std::io::Error| Error::input(path.display().to_string(), format!("cannot write: {e}"));
    std::fs::write(&tmp, contents).map_err(fail)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail(e)
    })
}
