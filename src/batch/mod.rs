//! Batch evaluation of the measures over many configurations: one interface, two backends.
//!
//! The CPU backend ([`CpuEvaluator`]) runs an f64 SIMD kernel on rayon, held to the core's f64
//! reference code (kinematics, dynamics, measures) at 1e-12; the
//! GPU backend ([`GpuEvaluator`]) runs `shaders/measures.wgsl` through wgpu in f32 (or f64 where the
//! adapter has `SHADER_F64` and the caller asks). Both return the same [`Eval`] records.
//!
//! Beside them, [`rollout`]: candidate motions for seeding RRODM scored on the same two backends
//! (the f64 CPU twin and the GPU kernel `shaders/rollout.wgsl`), behind one trait.

mod cpu;
mod gpu;
mod kernel;
mod lanes;
mod peak;
pub mod rollout;
mod wgsl;

pub(crate) use cpu::check_batch;
pub use cpu::{CpuEvaluator, ReferenceEvaluator, kernel_work, reference};
pub use gpu::{GpuEvaluator, GpuParams, MAX_CHUNK, Precision, RolloutParams, rollout_source, shader_source};
pub use kernel::{Work, lane_set};
pub use peak::fma_peak;

use crate::error::{Error, Result};
use crate::robot::Robot;

/// What to compute per configuration (the position is always computed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outputs {
    /// M1–M4 of the task Jacobian (cond(J) = M2).
    pub kinematic: bool,
    /// DCI (Q = I) and cond(M).
    pub dynamic: bool,
}

impl Outputs {
    /// Everything: the full measure set.
    pub const ALL: Outputs = Outputs { kinematic: true, dynamic: true };
    /// Kinematic measures only.
    pub const KINEMATIC: Outputs = Outputs { kinematic: true, dynamic: false };
}

/// The measures of one configuration. Fields not requested are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eval {
    /// Position of the operation point (m).
    pub position: [f64; 3],
    /// M1, M2 (= cond J, +∞ at a singularity), M3, M4.
    pub m: [f64; 4],
    /// DCI with Q = I (4.9).
    pub dci: f64,
    /// cond(M).
    pub cond_m: f64,
}

impl Eval {
    /// A record with nothing computed.
    pub fn empty() -> Self {
        Eval { position: [f64::NAN; 3], m: [f64::NAN; 4], dci: f64::NAN, cond_m: f64::NAN }
    }
}

/// A batch evaluator: a robot and N configurations in, one [`Eval`] per configuration out.
pub trait Evaluator: Send + Sync {
    /// What runs the batch, for logs and benchmarks (e.g. `gpu: llvmpipe (Vulkan, Cpu), f32`).
    fn describe(&self) -> String;

    /// The backend that runs the batch: [`Backend::Cpu`] or [`Backend::Gpu`].
    fn kind(&self) -> Backend;

    /// Evaluates `qs` (N × n, row by row). Large batches are streamed in chunks internally.
    fn evaluate(&self, robot: &Robot, qs: &[f64], outputs: Outputs) -> Result<Vec<Eval>>;
}

/// Which backend runs a batch (`--backend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// A hardware GPU if there is one, else the CPU. The fallback adapter (lavapipe) runs on
    /// the same cores, several times slower than the CPU kernel (`dexplore bench` measures the
    /// ratio), so `Auto` passes it over (the rollout scorer, [`rollout_scorer`], still takes it).
    Auto,
    /// A GPU adapter (hardware or fallback); an error if there is none.
    Gpu,
    /// The CPU (rayon, f64).
    Cpu,
}

impl Backend {
    /// Parses `auto`, `gpu` or `cpu`.
    pub fn parse(s: &str) -> Result<Backend> {
        match s {
            "auto" => Ok(Backend::Auto),
            "gpu" => Ok(Backend::Gpu),
            "cpu" => Ok(Backend::Cpu),
            _ => Err(Error::invalid("--backend", format!("`{s}` is not one of auto, gpu, cpu"))),
        }
    }
}

/// The rollout scorer for a backend (the GPU kernel, or the CPU twin), and why it is that one
/// (for the caller to show).
pub fn rollout_scorer(backend: Backend) -> Result<(Box<dyn rollout::RolloutScorer>, String)> {
    let cpu = || {
        let c = rollout::CpuRollouts;
        Box::new(c) as Box<dyn rollout::RolloutScorer>
    };
    match backend {
        Backend::Cpu => Ok((cpu(), "on the CPU twin (requested)".into())),
        Backend::Gpu => {
            let g = GpuEvaluator::new(Precision::F32)?;
            let why = format!("on the {} (requested)", g.describe());
            Ok((Box::new(g), why))
        }
        Backend::Auto => match GpuEvaluator::new(Precision::F32) {
            Ok(g) => {
                let why = format!("on the {}", g.describe());
                Ok((Box::new(g), why))
            }
            Err(e) => Ok((cpu(), format!("on the CPU twin ({e})"))),
        },
    }
}

/// Builds the evaluator for a backend, and says why it is that one (for the caller to show).
pub fn evaluator(backend: Backend, precision: Precision) -> Result<(Box<dyn Evaluator>, String)> {
    match backend {
        Backend::Cpu => Ok((Box::new(CpuEvaluator::new()), "requested".into())),
        Backend::Gpu => Ok((Box::new(GpuEvaluator::new(precision)?), "requested".into())),
        Backend::Auto => match GpuEvaluator::new(precision) {
            Ok(e) if !e.is_fallback() => Ok((Box::new(e), "hardware GPU found".into())),
            Ok(e) => Ok((
                Box::new(CpuEvaluator::new()),
                format!(
                    "no hardware GPU; the CPU kernel does the batch in f64 (the fallback adapter {} runs on \
                     these same cores in f32; `dexplore bench` compares the two, --backend gpu takes the adapter)",
                    e.adapter()
                ),
            )),
            Err(err) => Ok((Box::new(CpuEvaluator::new()), err.to_string())),
        },
    }
}
