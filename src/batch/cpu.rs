//! The CPU backend: the core's f64 kinematics, dynamics and measures, in parallel on rayon.

use super::{Eval, Evaluator, Outputs};
use crate::dynamics::mass_matrix_at;
use crate::error::Result;
use crate::kinematics::{forward, measure_jacobian};
use crate::measures::{DciWeights, KinematicMeasures, condition_number_spd, dci};
use crate::robot::Robot;
use rayon::prelude::*;

/// Evaluates batches with the f64 reference code on a rayon thread pool.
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

    fn threads(&self) -> usize {
        self.pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }
}

impl Default for CpuEvaluator {
    fn default() -> Self {
        Self::new()
    }
}

/// The measures of one configuration, in f64.
pub fn evaluate_one(robot: &Robot, q: &[f64], outputs: Outputs) -> Eval {
    let chain = forward(robot, q);
    let p = chain.tool.pos;
    let mut e = Eval::empty();
    e.position = [p.x, p.y, p.z];
    if outputs.kinematic {
        let km = KinematicMeasures::of(&measure_jacobian(robot, &chain));
        e.m = [km.m1, km.m2, km.m3, km.m4];
    }
    if outputs.dynamic {
        let m = mass_matrix_at(robot, &chain);
        e.dci = dci(&m, &DciWeights::identity());
        e.cond_m = condition_number_spd(&m);
    }
    e
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!("cpu: {} thread(s), f64", self.threads())
    }

    fn kind(&self) -> super::Backend {
        super::Backend::Cpu
    }

    fn evaluate(&self, robot: &Robot, qs: &[f64], outputs: Outputs) -> Result<Vec<Eval>> {
        let n = robot.dof();
        check_batch(robot, qs)?;
        let run = || qs.par_chunks(n).map(|q| evaluate_one(robot, q, outputs)).collect();
        Ok(match &self.pool {
            Some(p) => p.install(run),
            None => run(),
        })
    }
}

/// Checks a batch: whole rows of n finite values.
pub(crate) fn check_batch(robot: &Robot, qs: &[f64]) -> Result<()> {
    let n = robot.dof();
    if !qs.len().is_multiple_of(n) {
        return Err(crate::Error::Dimension {
            what: format!("batch of {}-joint configurations", n),
            expected: qs.len().div_ceil(n) * n,
            got: qs.len(),
        });
    }
    if let Some(i) = qs.iter().position(|x| !x.is_finite()) {
        return Err(crate::Error::invalid(
            "batch configurations",
            format!("configuration {} joint {} is {}", i / n + 1, i % n + 1, qs[i]),
        ));
    }
    Ok(())
}
