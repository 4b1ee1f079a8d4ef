//! The library's error type: every failure names what went wrong and where.

use std::path::PathBuf;

/// Everything that can go wrong in dexplore, with the numbers that tell why.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A robot name that is neither a built-in nor a file.
    #[error("unknown robot `{name}`: not a built-in ({builtins}) and no such file")]
    UnknownRobot { name: String, builtins: String },

    /// A robot description file that cannot be used.
    #[error("robot file {}: {reason}", path.display())]
    RobotFile { path: PathBuf, reason: String },

    /// A robot model that is inconsistent (from a file or built in code).
    #[error("invalid robot `{robot}`: {reason}")]
    InvalidRobot { robot: String, reason: String },

    /// A vector with the wrong number of entries.
    #[error("{what}: expected {expected} values, got {got}")]
    Dimension { what: String, expected: usize, got: usize },

    /// A value that is NaN or infinite, or outside its allowed range.
    #[error("{what}: {reason}")]
    InvalidValue { what: String, reason: String },

    /// A matrix that should be symmetric positive definite is not.
    #[error("{what} is not positive definite (pivot {pivot} = {value:e})")]
    NotPositiveDefinite { what: String, pivot: usize, value: f64 },

    /// A configuration at which a requested quantity does not exist.
    #[error("{what} is singular at this configuration (smallest singular value {sigma_min:e})")]
    Singular { what: String, sigma_min: f64 },

    /// A scenario file or built-in scenario that cannot be used.
    #[error("scenario {name}: {reason}")]
    Scenario { name: String, reason: String },

    /// A desired path point that the robot cannot reach.
    #[error("path point out of reach at sample {sample} (t = {t:.4} s): {}", miss.describe())]
    OutOfReach { sample: usize, t: f64, miss: Miss },

    /// An iterative solver that stopped before reaching its tolerance.
    #[error(
        "{solver} did not converge after {iterations} iterations: residual {residual:.3e} > tolerance {tolerance:e}{context}"
    )]
    NotConverged { solver: String, iterations: usize, residual: f64, tolerance: f64, context: String },

    /// No usable GPU adapter for a job that requires one.
    #[error("no GPU adapter: {reason}")]
    NoAdapter { reason: String },

    /// A failure inside the GPU backend (shader validation, device loss, mapping).
    #[error("GPU: {reason}")]
    Gpu { reason: String },

    /// A request that would need more memory than allowed.
    #[error("{what} would need {needed_bytes} bytes ({:.1} GiB), more than the limit of {limit_bytes} bytes", *needed_bytes as f64 / (1u64 << 30) as f64)]
    TooLarge { what: String, needed_bytes: u64, limit_bytes: u64 },

    /// A file or folder that cannot be read or written (the OS error is part of the message,
    /// not a separate source, so that a chain printer does not repeat it).
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A [`Error::NotConverged`] with `extra` appended to its context (where and after what it
    /// failed); any other error unchanged.
    pub fn with_context(self, extra: impl std::fmt::Display) -> Self {
        match self {
            Error::NotConverged { solver, iterations, residual, tolerance, context } => {
                Error::NotConverged { solver, iterations, residual, tolerance, context: format!("{context}{extra}") }
            }
            other => other,
        }
    }

    /// Shorthand for [`Error::InvalidValue`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidValue { what: what.into(), reason: reason.into() }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), error: source }
    }
}

/// A number as a user typed it: plain, or in exponent form when very large or small (1e300,
/// not three hundred digits).
pub fn show(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-4..1e6).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}

/// Checks that every value is finite; names the first offender.
pub fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(what, format!("entry {} is {}", i + 1, values[i]))),
    }
}

/// How a path point was found out of reach ([`Error::OutOfReach`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Miss {
    /// Farther from the first joint than the arm's reach bound, by this much (m): no
    /// configuration comes closer.
    BeyondReach(f64),
    /// The closest configuration the solver found misses it by this much (m).
    Closest(f64),
    /// No sampled configuration of the self-motion reaches it.
    NoSample,
}

impl Miss {
    fn describe(&self) -> String {
        match self {
            Miss::BeyondReach(d) => format!("it lies {d:.3e} m beyond the arm's reach"),
            Miss::Closest(d) => format!("the closest configuration found misses it by {d:.3e} m"),
            Miss::NoSample => "no sampled configuration reaches it".into(),
        }
    }
}
