//! Reading a user's input: files (the kind and size checked before any byte is read) and the
//! command line's number lists.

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

/// Parses a command-line list `a,b,c` of finite numbers (`flag` names it in errors).
pub fn parse_numbers(text: &str, flag: &str) -> Result<Vec<f64>> {
    let mut v = Vec::new();
    for (i, s) in text.split(',').enumerate() {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| Error::invalid(flag, format!("entry {} `{}` is not a number", i + 1, s.trim())))?;
        if !x.is_finite() {
            return Err(Error::invalid(flag, format!("entry {} is {x}; the values must be finite", i + 1)));
        }
        v.push(x);
    }
    Ok(v)
}
