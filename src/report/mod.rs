//! Writing results: output folders that appear whole or not at all, CSV, JSON, PNG and the report.

pub mod plot;

/// Reading back what JSON cannot hold: NaN and ±∞ are written `null` (serde_json), and these
/// read `null` as NaN, so that a summary reads back into its type.
pub mod nullable {
    use serde::{Deserialize, Deserializer};

    /// An f64 that may be `null`.
    pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// A list of f64 whose entries may be `null`, itself possibly absent.
    pub fn option_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
        Ok(Option::<Vec<Option<f64>>>::deserialize(d)?.map(|v| v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()))
    }
}

use crate::error::{Error, Result};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where a command writes its results folder.
#[derive(Clone, Debug)]
pub struct Output {
    /// The folder.
    pub path: PathBuf,
    /// Whether an earlier output of the same command there may be replaced (`--force`).
    pub replace: bool,
    /// Files and folders the command reads: the output may be none of them, nor hold one.
    pub inputs: Vec<PathBuf>,
}

impl Output {
    /// `path`, replacing nothing, with no inputs to protect.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into(), replace: false, inputs: Vec::new() }
    }
}

/// The file that marks a folder as a dexplore command's output: `{"command": …, "version": …}`.
pub const OUTPUT_MARKER: &str = ".dexplore-output.json";

/// The content of an [`OUTPUT_MARKER`].
#[derive(serde::Serialize, serde::Deserialize)]
struct Marker {
    command: String,
    version: String,
}

/// Marks `dir` as an output of `command` ([`OUTPUT_MARKER`]).
pub fn mark_output(dir: &Path, command: &str) -> Result<()> {
    let marker = Marker { command: command.into(), version: env!("CARGO_PKG_VERSION").into() };
    write_json(&dir.join(OUTPUT_MARKER), &marker)
}

/// The command whose output `dir` is, from its [`OUTPUT_MARKER`].
pub fn output_of(dir: &Path) -> Option<String> {
    let text = fs::read_to_string(dir.join(OUTPUT_MARKER)).ok()?;
    serde_json::from_str::<Marker>(&text).ok().map(|m| m.command)
}

/// The staging folders of running commands, removed by the SIGINT/SIGTERM handler.
static STAGING: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Installs the handler that removes every staging folder on SIGINT or SIGTERM, then exits
/// with status 130, so that an interrupted run leaves no half-written folder behind.
pub fn remove_staging_on_signal() {
    let _ = ctrlc::set_handler(|| {
        if let Ok(list) = STAGING.lock() {
            for d in list.iter() {
                let _ = fs::remove_dir_all(d);
            }
        }
        match SIGNAL_NOTE.lock().ok().and_then(|n| n.clone()) {
            Some(note) => eprintln!("error: interrupted; {note}"),
            None => eprintln!("error: interrupted; no results were written"),
        }
        std::process::exit(130);
    });
}

/// What the SIGINT/SIGTERM handler says instead of "no results were written", for a command
/// that keeps its finished work on purpose (a sweep's points, for `--resume`).
static SIGNAL_NOTE: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Sets the handler's message (see `SIGNAL_NOTE`).
pub fn note_on_signal(note: impl Into<String>) {
    if let Ok(mut n) = SIGNAL_NOTE.lock() {
        *n = Some(note.into());
    }
}

/// Removes the staging folders `.NAME.partial-PID` (and `….old`) beside `target` whose process
/// is gone (a run killed by SIGKILL or a power cut).
fn sweep_stale(parent: &Path, name: &str) {
    let Ok(entries) = fs::read_dir(parent) else { return };
    let prefix = format!(".{name}.partial-");
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else { continue };
        let pid = rest.strip_suffix(".old").unwrap_or(rest);
        if pid.parse::<u32>().is_ok_and(|p| p != std::process::id() && !Path::new(&format!("/proc/{p}")).exists()) {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

/// `a` equals `b` or lies inside it (both made absolute and canonical where they exist).
fn within(a: &Path, b: &Path) -> bool {
    let full = |p: &Path| fs::canonicalize(p).unwrap_or_else(|_| std::path::absolute(p).unwrap_or(p.to_path_buf()));
    full(a).starts_with(full(b))
}

/// An output folder that is filled in a hidden sibling staging folder and moved into place by
/// [`StagedDir::commit`]; if the job fails (the value is dropped uncommitted) or is interrupted
/// (see [`remove_staging_on_signal`]) the staging folder is removed, so nothing half-written is
/// left. An existing folder is replaced only when it is empty, or when it is an earlier output
/// of the same command ([`OUTPUT_MARKER`]) and [`Output::replace`] is set; anything else there,
/// a symbolic link, or an output that is (or holds) one of the inputs is refused before any
/// work.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Starts the output folder of `command` (checked as above; created or replaced on commit).
    pub fn new(out: &Output, command: &str) -> Result<Self> {
        let target = out.path.clone();
        let shown = target.display();
        let meta = fs::symlink_metadata(&target).ok();
        if meta.as_ref().is_some_and(|m| m.file_type().is_symlink()) {
            return Err(Error::invalid(
                "--out",
                format!("{shown} is a symbolic link; give the folder itself (nothing is replaced through a link)"),
            ));
        }
        if meta.as_ref().is_some_and(|m| !m.is_dir()) {
            return Err(Error::invalid("--out", format!("{shown} exists and is not a folder")));
        }
        if let Some(input) = out.inputs.iter().find(|i| i.exists() && within(i, &target)) {
            return Err(Error::invalid(
                "--out",
                format!("{shown} is or holds the input {}; choose another output folder", input.display()),
            ));
        }
        if meta.is_some() && fs::read_dir(&target).map_err(|e| Error::io(&target, e))?.next().is_some() {
            match output_of(&target) {
                Some(c) if c == command && out.replace => {}
                Some(c) if c == command => {
                    return Err(Error::invalid(
                        "--out",
                        format!(
                            "{shown} holds an earlier `{command}` output: add --force to replace it, or choose another folder"
                        ),
                    ));
                }
                Some(c) => {
                    return Err(Error::invalid(
                        "--out",
                        format!("{shown} holds a `{c}` output, not a `{command}` one: choose another folder"),
                    ));
                }
                None => {
                    return Err(Error::invalid(
                        "--out",
                        format!(
                            "{shown} is not empty and is not a dexplore output: choose another folder (nothing was written)"
                        ),
                    ));
                }
            }
        }
        let name = target.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        sweep_stale(parent, &name);
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        }
        fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        if let Ok(mut list) = STAGING.lock() {
            list.push(staging.clone());
        }
        let dir = Self { target, staging, committed: false };
        mark_output(&dir.staging, command)?;
        Ok(dir)
    }

    /// The folder to write into now.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// A path inside the staging folder, creating its parent folders.
    pub fn file(&self, rel: impl AsRef<Path>) -> Result<PathBuf> {
        let p = self.staging.join(rel);
        if let Some(d) = p.parent() {
            fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
        }
        Ok(p)
    }

    /// Moves the finished folder into place, replacing what was there (two renames: the old
    /// folder aside, the new one in, then the old one removed).
    pub fn commit(mut self) -> Result<PathBuf> {
        let old = self.staging.with_extension("old");
        if self.target.exists() {
            fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
        }
        fs::rename(&self.staging, &self.target).map_err(|e| Error::io(&self.target, e))?;
        self.unregister();
        if old.exists() {
            fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }

    fn unregister(&self) {
        if let Ok(mut list) = STAGING.lock() {
            list.retain(|d| d != &self.staging);
        }
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            self.unregister();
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
