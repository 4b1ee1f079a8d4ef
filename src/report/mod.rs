//! Writing results: output folders that appear whole or not at all, CSV, JSON, PNG and the report.

pub mod plot;

use crate::error::{Error, Result};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// An output folder that is filled in a hidden sibling staging folder and moved into place by
/// [`StagedDir::commit`]; if the job fails (the value is dropped uncommitted) the staging folder
/// is removed, so nothing half-written is left under the output folder.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Starts an output folder at `target` (created or replaced on commit).
    pub fn new(target: impl Into<PathBuf>) -> Result<Self> {
        let target: PathBuf = target.into();
        if target.exists() && !target.is_dir() {
            return Err(Error::invalid("--out", format!("{} exists and is not a folder", target.display())));
        }
        let name = target.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        }
        fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        Ok(Self { target, staging, committed: false })
    }

    /// The folder to write into now.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The folder the results will have once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// A path inside the staging folder, creating its parent folders.
    pub fn file(&self, rel: impl AsRef<Path>) -> Result<PathBuf> {
        let p = self.staging.join(rel);
        if let Some(d) = p.parent() {
            fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
        }
        Ok(p)
    }

    /// Moves the finished folder into place, replacing what was there.
    pub fn commit(mut self) -> Result<PathBuf> {
        let old = self.staging.with_extension("old");
        if self.target.exists() {
            fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
        }
        fs::rename(&self.staging, &self.target).map_err(|e| Error::io(&self.target, e))?;
        if old.exists() {
            fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}

/// Writes pretty JSON to a file, atomically (see [`write_text`]).
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::invalid("json", e.to_string()))?;
    write_text(path, &(text + "\n"))
}

/// Writes a text file atomically: to a temporary file beside it, then renamed over it, so that a
/// process killed at any moment leaves the old file or the new one, never a cut one.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// A CSV table written row by row: a header, then rows of numbers (`inf`, `-inf`, `nan` spelled
/// out) or text.
pub struct CsvWriter {
    out: std::io::BufWriter<fs::File>,
    path: PathBuf,
    columns: usize,
}

impl CsvWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, header: &[String]) -> Result<Self> {
        let f = fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut w = Self { out: std::io::BufWriter::new(f), path: path.into(), columns: header.len() };
        w.line(&header.join(","))?;
        Ok(w)
    }

    fn line(&mut self, s: &str) -> Result<()> {
        writeln!(self.out, "{s}").map_err(|e| Error::io(&self.path, e))
    }

    /// Writes one row of numbers.
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let s: Vec<String> = values.iter().map(|v| fmt_number(*v)).collect();
        self.line(&s.join(","))
    }

    /// Writes one row of preformatted fields.
    pub fn text_row(&mut self, fields: &[String]) -> Result<()> {
        debug_assert_eq!(fields.len(), self.columns);
        self.line(&fields.join(","))
    }

    /// Flushes the rows written so far to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.path, e))
    }
}

impl Drop for CsvWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

/// A number for CSV: shortest round-trip form, `inf`/`-inf`/`nan` when not finite.
pub fn fmt_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else if v.is_nan() {
        "nan".into()
    } else if v > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}
