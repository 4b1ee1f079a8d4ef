//! The library's error type: every failure names what went wrong and where.

use std::path::PathBuf;

/// Everything that can go wrong in dexplore, with the numbers that tell why.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A robot name that is neither a built-in nor a file.
    #[error("unknown robot `{name}`: not a built-in ({builtins}) and no such file")]
    UnknownRobot {
        /// The name given.
        name: String,
        /// The built-ins' names, comma-separated.
        builtins: String,
    },

    /// A robot description file that cannot be used.
    #[error("robot file {}: {reason}", path.display())]
    RobotFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// A robot model that is inconsistent (from a file or built in code).
    #[error("invalid robot `{robot}`: {reason}")]
    InvalidRobot {
        /// The robot's name.
        robot: String,
        /// What is inconsistent.
        reason: String,
    },

    /// A vector with the wrong number of entries.
    #[error("{what}: expected {expected} values, got {got}")]
    Dimension {
        /// The vector.
        what: String,
        /// Entries needed.
        expected: usize,
        /// Entries given.
        got: usize,
    },

    /// A value that is NaN or infinite, or outside its allowed range.
    #[error("{what}: {reason}")]
    InvalidValue {
        /// The value (a flag, a file key, a quantity).
        what: String,
        /// Why it cannot be used, with the offending number.
        reason: String,
    },

    /// A number outside its allowed range (NaN, infinite, negative, too large), with the number.
    #[error("{what}: {reason}")]
    BadNumber {
        /// The value (a flag, a file key, a quantity; with the entry where it is one of several).
        what: String,
        /// The offending number.
        value: f64,
        /// What is allowed, in words with the number.
        reason: String,
    },

    /// A matrix that should be symmetric positive definite is not.
    #[error("{what} is not positive definite (pivot {pivot} = {value:e})")]
    NotPositiveDefinite {
        /// The matrix.
        what: String,
        /// The Cholesky pivot (1-based) that failed.
        pivot: usize,
        /// Its value.
        value: f64,
    },

    /// A configuration at which a requested quantity does not exist.
    #[error("{what} is singular at this configuration (smallest singular value {sigma_min:e})")]
    Singular {
        /// The quantity.
        what: String,
        /// The smallest singular value found.
        sigma_min: f64,
    },

    /// A scenario file or built-in scenario that cannot be used.
    #[error("scenario {name}: {reason}")]
    Scenario {
        /// The scenario's name or file.
        name: String,
        /// What is wrong with it.
        reason: String,
    },

    /// A desired path point that the robot cannot reach.
    #[error("path point out of reach at sample {sample} (t = {t:.4} s): {}", miss.describe())]
    OutOfReach {
        /// The sample (0-based).
        sample: usize,
        /// Its time (s).
        t: f64,
        /// How it was found out of reach.
        miss: Miss,
    },

    /// An iterative solver that stopped before reaching its tolerance.
    #[error(
        "{solver} did not converge after {iterations} iterations: residual {residual:.3e} > tolerance {tolerance:e}, \
         {why}{context}"
    )]
    NotConverged {
        /// The solver.
        solver: Solver,
        /// Why it stopped.
        why: Stop,
        /// Iterations run.
        iterations: usize,
        /// The residual it reached.
        residual: f64,
        /// The residual it needed.
        tolerance: f64,
        /// Where and after what it failed, and what to change.
        context: String,
    },

    /// RRODM weights whose state–costate system has a mode too fast for any shooting grid
    /// within the limits.
    #[error(
        "weights: too stiff for this arm: the state–costate system has a mode growing at {growth_rate:.0}/s, which \
         needs {segments_needed} shooting segments (at most {max_segments}); raise R (the torque weight) at least \
         {r_factor:.1}× (the rate scales as R^(-1/4)), or lower S, W1, W2"
    )]
    TooStiff {
        /// The fastest growth rate of the linearized system (1/s).
        growth_rate: f64,
        /// Segments that rate needs.
        segments_needed: usize,
        /// Segments allowed.
        max_segments: usize,
        /// The factor on R that brings the need within the limit.
        r_factor: f64,
    },

    /// No usable GPU adapter for a job that requires one.
    #[error("no GPU adapter: {reason}")]
    NoAdapter {
        /// Why none could be used, and the fallback.
        reason: String,
    },

    /// A failure inside the GPU backend (shader validation, device loss, mapping).
    #[error("GPU: {reason}")]
    Gpu {
        /// What failed.
        reason: String,
    },

    /// A request that would need more memory than allowed.
    #[error("{what} would need {needed_bytes} bytes ({:.1} GiB), more than the limit of {limit_bytes} bytes", *needed_bytes as f64 / (1u64 << 30) as f64)]
    TooLarge {
        /// The request.
        what: String,
        /// Bytes it would need.
        needed_bytes: u64,
        /// Bytes allowed.
        limit_bytes: u64,
    },

    /// A file or folder that cannot be read or written (the OS error is part of the message,
    /// not a separate source, so that a chain printer does not repeat it).
    #[error("{}: {error}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
}

/// The solver of an [`Error::NotConverged`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Solver {
    /// Newton on the multiple-shooting conditions ([`crate::solver::shoot`]).
    MultipleShooting,
    /// SQP with BFGS ([`sqp`](fn@crate::solver::sqp)).
    Sqp,
    /// The active-set QP inside an SQP step.
    SqpSubproblem,
    /// SQP from every screened starting configuration.
    StartConfiguration,
    /// Cross-entropy search over GPU rollouts for RRODM seeds.
    GpuSeeding,
    /// RRODM's default solve over every guess and fallback.
    Rrodm,
    /// RRODM's escape from a saddle.
    SaddleEscape,
}

impl std::fmt::Display for Solver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Solver::MultipleShooting => "multiple-shooting Newton",
            Solver::Sqp => "SQP",
            Solver::SqpSubproblem => "SQP active-set QP",
            Solver::StartConfiguration => "SQP (starting configuration)",
            Solver::GpuSeeding => "GPU seeding (cross-entropy over rollouts)",
            Solver::Rrodm => "RRODM (every guess)",
            Solver::SaddleEscape => "saddle escape",
        })
    }
}

/// Why a solver stopped short of its tolerance ([`Error::NotConverged`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Stop {
    /// It ran out of iterations.
    IterationLimit,
    /// No damped step (line search) lowered its merit function.
    Stalled,
    /// Its Newton matrix (or QP system) is singular.
    SingularMatrix,
    /// Its starting point cannot be evaluated, or every trial diverged.
    Diverged,
    /// None of its candidates (guesses, starts, directions) succeeded.
    NoCandidate,
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stop::IterationLimit => "iteration limit",
            Stop::Stalled => "stalled: no damped step reduces the residual",
            Stop::SingularMatrix => "singular Newton matrix",
            Stop::Diverged => "the guess diverges",
            Stop::NoCandidate => "every attempt failed",
        })
    }
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A [`Error::NotConverged`] with `extra` appended to its context (where and after what it
    /// failed); any other error unchanged.
    pub fn with_context(self, extra: impl std::fmt::Display) -> Self {
        match self {
            Error::NotConverged { solver, why, iterations, residual, tolerance, context } => Error::NotConverged {
                solver,
                why,
                iterations,
                residual,
                tolerance,
                context: format!("{context}{extra}"),
            },
            other => other,
        }
    }

    /// Shorthand for [`Error::InvalidValue`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidValue { what: what.into(), reason: reason.into() }
    }

    /// Shorthand for [`Error::BadNumber`].
    pub fn bad_number(what: impl Into<String>, value: f64, reason: impl Into<String>) -> Self {
        Error::BadNumber { what: what.into(), value, reason: reason.into() }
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
        Some(i) => Err(Error::bad_number(what, values[i], format!("entry {} is {}", i + 1, values[i]))),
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
