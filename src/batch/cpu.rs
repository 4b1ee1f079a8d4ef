//! The CPU backend: the SIMD batch kernel ([`super::kernel`], f64, several configurations per
//! instruction) in parallel on rayon.

use super::kernel::{Plan, Work, evaluate_into, evaluate_vec, lane_set};
use super::{Eval, Evaluator, Outputs};
use crate::error::Result;
use crate::robot::Robot;
use rayon::prelude::*;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};

/// Configurations per rayon task: whole lane groups of every shape the kernel runs (16, 32 and
/// 48 lanes at once; 2⁹·3).
const CHUNK: usize = 1536;

/// Evaluates batches with the SIMD kernel on a rayon thread pool.
pub struct CpuEvaluator {
    pool: Option<rayon::ThreadPool>,
}

impl CpuEvaluator {
    /// Uses all of rayon's global threads.
    pub fn new() -> Self {
        Self { pool: None }
    }

    /// Uses exactly `threads` threads.
    pub fn with_threads(threads: usize) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| crate::Error::invalid("threads", e.to_string()))?;
        Ok(Self { pool: Some(pool) })
    }

    /// The FMA peak (FLOP/s, [`super::fma_peak`]) of this evaluator's own threads, all at once,
    /// each running the chains for `seconds`.
    pub fn fma_peak(&self, f32: bool, seconds: f64) -> f64 {
        super::peak::fma_peak_on(self.pool.as_ref(), f32, seconds)
    }

    fn threads(&self) -> usize {
        self.pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }
}

impl Default for CpuEvaluator {
    fn default() -> Self {
        Self::new()
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        let (isa, lanes) = lane_set();
        format!("cpu: {} thread(s), f64, {isa} ({lanes} lanes)", self.threads())
    }

    fn kind(&self) -> super::Backend {
        super::Backend::Cpu
    }

    fn evaluate(&self, robot: &Robot, qs: &[f64], outputs: Outputs) -> Result<Vec<Eval>> {
        let n = robot.dof();
        check_shape(robot, qs)?;
        let plan = Plan::new(robot);
        // Chunks of CHUNK configurations: whole lane groups, enough work per rayon task. The
        // kernel writes each record once, straight into the output's fresh pages, in parallel
        // (no pass fills them first, and their first touch is not a serial part of the batch).
        // Each chunk's values are tested by the kernel as it takes the chunk (in its instruction
        // set), not in a serial pass before (that pass took 0.12–0.15 ms of planar3's batch of
        // 131 072, timed inside the GPU evaluator, whose batches took about 5 ms); a chunk with a
        // value that is not finite is not evaluated, and the batch is refused.
        let count = qs.len() / n;
        let bad = AtomicBool::new(false);
        let chunk = |(o, q): (&mut [MaybeUninit<Eval>], &[f64])| {
            if evaluate_into::<false>(&plan, q, outputs, o).is_none() {
                bad.store(true, Ordering::Relaxed);
            }
        };
        // The output is made by the calling thread, which frees it too, outside the pool: made
        // on a pool thread and freed by the caller, a batch's output came back to the allocator
        // as a free from another thread, and the next batch's was faulted in afresh (the kernel
        // zeroing its pages took 1.4 % of planar3's samples on one thread; perf, the kernel's
        // example).
        let mut out = Vec::with_capacity(count);
        let slots = &mut out.spare_capacity_mut()[..count];
        match &self.pool {
            // One thread: the chunks in turn on the calling thread, without handing the batch to
            // a pool thread and waiting to be woken when it is done (the scheduler's share of the
            // samples, 2.5 % on planar3, went with it). With the output made here, planar3 took
            // 1.063× its share of the FMA peak (median of 12 alternating 1 s runs, 0.88–1.27×).
            Some(p) if p.current_num_threads() == 1 => {
                slots.chunks_mut(CHUNK).zip(qs.chunks(n * CHUNK)).for_each(chunk)
            }
            Some(p) => p.install(|| slots.par_chunks_mut(CHUNK).zip(qs.par_chunks(n * CHUNK)).for_each(chunk)),
            None => slots.par_chunks_mut(CHUNK).zip(qs.par_chunks(n * CHUNK)).for_each(chunk),
        }
        if bad.load(Ordering::Relaxed) {
            return Err(non_finite(qs, n));
        }
        // SAFETY: every chunk's records were written by evaluate_into (no chunk was bad).
        unsafe { out.set_len(count) };
        Ok(out)
    }
}

/// Checks a batch: a robot of 1 to [`MAX_DOF`](crate::robot::MAX_DOF) joints, whole rows of n
/// finite values.
pub(crate) fn check_batch(robot: &Robot, qs: &[f64]) -> Result<()> {
    check_shape(robot, qs)?;
    check_finite(qs, robot.dof())
}

/// The shape half of [`check_batch`]: a robot of 1 to [`MAX_DOF`](crate::robot::MAX_DOF)
/// joints, whole rows of n values. The evaluators that read every value anyway test them as
/// they go ([`all_finite`] on each piece, in parallel) and name the first offender with
/// [`check_finite`] only where a piece has one.
pub(crate) fn check_shape(robot: &Robot, qs: &[f64]) -> Result<()> {
    let n = robot.dof();
    if n == 0 || n > crate::robot::MAX_DOF {
        return Err(crate::Error::invalid(
            "robot",
            format!("{} has {n} joints; the batch evaluators take 1 to {}", robot.name, crate::robot::MAX_DOF),
        ));
    }
    if !qs.len().is_multiple_of(n) {
        return Err(crate::Error::Dimension {
            what: format!("batch of {}-joint configurations", n),
            expected: qs.len().div_ceil(n) * n,
            got: qs.len(),
        });
    }
    Ok(())
}

/// Whether every value is finite: one pass without early exit over the values' bits, their
/// largest magnitude below infinity's (an unsigned maximum the compiler vectorizes; as
/// `position` took it, a few % of planar3's batch time, and as a fold of `is_finite` on
/// AVX-512 1 %). Inlined, so that it runs in the caller's instruction set (the batch kernel's
/// AVX-512 or AVX2).
#[inline(always)]
pub(crate) fn all_finite(v: &[f64]) -> bool {
    const MAGNITUDE: u64 = !(1 << 63);
    v.iter().fold(0, |m: u64, x| m.max(x.to_bits() & MAGNITUDE)) < f64::INFINITY.to_bits()
}

/// The error of a batch of rows of n values in which a piece failed [`all_finite`]: the first
/// offender's, from [`check_finite`].
pub(crate) fn non_finite(qs: &[f64], n: usize) -> crate::Error {
    match check_finite(qs, n) {
        Err(e) => e,
        Ok(()) => crate::Error::invalid("batch configurations", "a value that is not finite"),
    }
}

/// The finite half of [`check_batch`] for rows of n values: the first value that is not finite,
/// as an error naming its configuration and joint.
pub(crate) fn check_finite(qs: &[f64], n: usize) -> Result<()> {
    if !all_finite(qs)
        && let Some(i) = qs.iter().position(|x| !x.is_finite())
    {
        return Err(crate::Error::bad_number(
            "batch configurations",
            qs[i],
            format!("configuration {} joint {} is {}", i / n + 1, i % n + 1, qs[i]),
        ));
    }
    Ok(())
}

/// The kernel's Jacobi sweeps and rotations on `qs` (one thread, the full measure set), for its
/// operation count ([`Work::flops_per_config`]).
pub fn kernel_work(robot: &Robot, qs: &[f64]) -> Result<Work> {
    check_batch(robot, qs)?;
    evaluate_vec::<true>(&Plan::new(robot), qs, Outputs::ALL)
        .map(|(_, work)| work)
        .ok_or_else(|| non_finite(qs, robot.dof()))
}

/// The measures of one configuration by the core's f64 reference code — the kinematics, the
/// CRBA and the measures that the solvers use, with their Jacobi singular values and
/// eigenvalues — one configuration at a time, with allocation. The batch kernel is held to it
/// (tests/batch.rs) and measured against it ([`ReferenceEvaluator`]); batch work should use
/// [`CpuEvaluator`].
pub fn reference(robot: &Robot, q: &[f64], outputs: Outputs) -> Eval {
    use crate::measures::{DciWeights, KinematicMeasures, condition_number_spd, dci};
    let chain = crate::kinematics::forward(robot, q);
    let p = chain.tool.pos;
    let mut e = Eval::empty();
    e.position = [p.x, p.y, p.z];
    if outputs.kinematic {
        let km = KinematicMeasures::of(&crate::kinematics::measure_jacobian(robot, &chain));
        e.m = [km.m1, km.m2, km.m3, km.m4];
    }
    if outputs.dynamic {
        let m = crate::dynamics::mass_matrix_at(robot, &chain);
        e.dci = dci(&m, &DciWeights::identity());
        e.cond_m = condition_number_spd(&m);
    }
    e
}

/// [`reference()`] as an evaluator: one configuration at a time on the calling thread, what the CPU
/// backend ran before its SIMD kernel — the baseline of the kernel's speed-up in `dexplore bench`
/// and `cargo bench --bench batch`.
pub struct ReferenceEvaluator;

impl Evaluator for ReferenceEvaluator {
    fn describe(&self) -> String {
        "cpu: the f64 reference, one configuration at a time, 1 thread".into()
    }

    fn kind(&self) -> super::Backend {
        super::Backend::Cpu
    }

    fn evaluate(&self, robot: &Robot, qs: &[f64], outputs: Outputs) -> Result<Vec<Eval>> {
        check_batch(robot, qs)?;
        Ok(qs.chunks(robot.dof()).map(|q| reference(robot, q, outputs)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    /// [`all_finite`] by the bits agrees with `f64::is_finite` on the edge values (NaNs of
    /// either sign and any payload, both infinities, the largest finite value, subnormals, −0),
    /// at every position of slices longer and shorter than a vector.
    #[test]
    fn all_finite_agrees_with_is_finite() {
        let edges = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            f64::from_bits(0xfff8_dead_beef_0001),
        ];
        for len in [1, 3, 8, 17] {
            for pos in 0..len {
                for &x in &edges {
                    let mut v = vec![1.5; len];
                    v[pos] = x;
                    assert_eq!(all_finite(&v), x.is_finite(), "{x:e} ({:#x}) at {pos} of {len}", x.to_bits());
                }
            }
        }
        assert!(all_finite(&[]));
    }
}
