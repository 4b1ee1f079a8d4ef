//! Reading a user's files: the kind and size checked before any byte is read.

use crate::error::{Error, Result};
use std::path::Path;

/// The largest scenario, robot or waypoint file read (bytes).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Reads a user's text file after checking that it is a regular file of at most
/// [`MAX_FILE_BYTES`] (a device such as /dev/zero, or a huge file, is refused before any read).
pub fn read_input(path: &Path, what: &str) -> Result<String> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::invalid(what, format!("{} is not a regular file", path.display())));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(Error::invalid(
            what,
            format!("{} holds {} bytes; at most {} MiB are read", path.display(), meta.len(), MAX_FILE_BYTES >> 20),
        ));
    }
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}
