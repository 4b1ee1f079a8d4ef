//! RROKM (§3.2.2, (3.13)): at each sample t_k, optimize a dexterity measure M_i(q) subject to
//! x_d(t_k) − f(q) = 0, by SQP with a BFGS Hessian, warm-started from the previous sample.

use super::task::{KinematicPoint, kinematic_point, project, task_error};
use crate::error::{Error, Miss, Result};
use crate::kinematics::{forward, measure_jacobian};
use crate::measures::{KinematicMeasures, Measure, measure_gradient_from};
use crate::robot::Robot;
use crate::solver::{Nlp, NlpPoint, SqpOptions, sqp};
use crate::trajectory::{Target, TaskPath};
use nalgebra::{DMatrix, DVector};
use std::time::Instant;

/// Options of [`rrokm`].
#[derive(Clone, Debug)]
pub struct RrokmOptions {
    /// The measure optimized (M3 and M1 maximized, M2 minimized, M4 maximized).
    pub objective: Measure,
    /// SQP tolerances.
    pub sqp: SqpOptions,
}

impl Default for RrokmOptions {
    fn default() -> Self {
        Self { objective: Measure::M3, sqp: SqpOptions::default() }
    }
}

/// The per-sample problem (3.13) as an NLP: minimize ∓M_i(q) s.t. e(q) = 0, within joint limits.
pub struct SampleProblem<'a> {
    /// The robot.
    pub robot: &'a Robot,
    /// The desired task at this sample.
    pub target: Target,
    /// The objective measure.
    pub measure: Measure,
}

impl SampleProblem<'_> {
    fn sign(&self) -> f64 {
        if self.measure.maximized() { -1.0 } else { 1.0 }
    }

    /// The point's objective, gradient, constraint and its Jacobian from a [`KinematicPoint`].
    fn nlp_point(&self, kp: &KinematicPoint) -> Result<NlpPoint> {
        let km = KinematicMeasures::of(&kp.j);
        let grad = measure_gradient_from(&kp.j, &kp.dj, self.measure)? * self.sign();
        Ok(NlpPoint { f: self.sign() * km.get(self.measure), grad, c: kp.e.clone(), jac: kp.de.clone() })
    }
}

impl Nlp for SampleProblem<'_> {
    fn n(&self) -> usize {
        self.robot.dof()
    }

    fn values(&self, x: &DVector<f64>) -> Result<(f64, DVector<f64>)> {
        let chain = forward(self.robot, x.as_slice());
        let km = KinematicMeasures::of(&measure_jacobian(self.robot, &chain));
        let f = self.sign() * km.get(self.measure);
        Ok((if f.is_finite() { f } else { f64::MAX }, task_error(self.robot, &chain, &self.target)))
    }

    fn point(&self, x: &DVector<f64>) -> Result<NlpPoint> {
        self.nlp_point(&kinematic_point(self.robot, x.as_slice(), &self.target))
    }

    fn bounds(&self) -> Option<(DVector<f64>, DVector<f64>)> {
        if self.robot.joints.iter().all(|j| j.limits.is_none()) {
            return None;
        }
        let lo = self.robot.joints.iter().map(|j| j.limits.map_or(f64::NEG_INFINITY, |l| l[0]));
        let hi = self.robot.joints.iter().map(|j| j.limits.map_or(f64::INFINITY, |l| l[1]));
        Some((DVector::from_iterator(self.robot.dof(), lo), DVector::from_iterator(self.robot.dof(), hi)))
    }
}

/// One sample of an RROKM motion.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RrokmSample {
    /// Time (s).
    pub t: f64,
    /// Joint values.
    pub q: Vec<f64>,
    /// SQP iterations (0 for the given starting configuration).
    pub iterations: usize,
    /// KKT residual at the solution.
    pub kkt: f64,
    /// ‖x_d − f(q)‖∞ (m).
    pub constraint: f64,
    /// Solve time of this sample (s).
    pub seconds: f64,
}

/// An RROKM motion.
#[derive(Clone, Debug)]
pub struct RrokmRun {
    /// The samples, first = the starting configuration.
    pub samples: Vec<RrokmSample>,
    /// Total solve time (s).
    pub seconds: f64,
}

/// The KKT residual of the per-sample problem at q (projected gradient, SPEC §4).
pub fn kkt_residual(robot: &Robot, q: &[f64], target: &Target, measure: Measure) -> Result<f64> {
    let prob = SampleProblem { robot, target: target.clone(), measure };
    let p = prob.point(&DVector::from_column_slice(q))?;
    let at = p.jac.transpose();
    let lambda = at.clone().svd(true, true).solve(&(-&p.grad), 1e-14).map_err(|e| Error::invalid("KKT", e))?;
    Ok((p.grad + at * lambda).amax())
}

/// Checks that every path point is within the robot's reach bound before any solve.
pub fn check_reach(robot: &Robot, path: &TaskPath, times: &[f64]) -> Result<()> {
    let reach = robot.reach_bound();
    let base = robot.base.pos;
    for (k, &t) in times.iter().enumerate() {
        let p = path.at(t).p;
        let d = match robot.task {
            crate::robot::Task::Planar => ((p.x - base.x).powi(2) + (p.y - base.y).powi(2)).sqrt(),
            _ => (p - base).norm(),
        };
        if d > reach {
            return Err(Error::OutOfReach { sample: k, t, miss: Miss::BeyondReach(d - reach) });
        }
    }
    Ok(())
}

/// Solves one sample from `q_start`, with feasibility restoration and a reach diagnosis on failure.
pub fn solve_sample(
    robot: &Robot,
    target: &Target,
    q_start: &[f64],
    hessian: Option<DMatrix<f64>>,
    opts: &RrokmOptions,
    sample: usize,
) -> Result<(Vec<f64>, crate::solver::SqpReport)> {
    let prob = SampleProblem { robot, target: target.clone(), measure: opts.objective };
    let x0 = DVector::from_column_slice(q_start);
    match sqp(&prob, &x0, hessian, &opts.sqp) {
        Ok((x, r)) => Ok((x.as_slice().to_vec(), r)),
        Err(first) => {
            // Restore feasibility first, then optimize again with a fresh Hessian.
            let (qp, dist) = project(robot, q_start, target, 200, 1e-12);
            if dist > 1e-7 {
                return Err(Error::OutOfReach { sample, t: target.t, miss: Miss::Closest(dist) });
            }
            match sqp(&prob, &DVector::from_column_slice(&qp), None, &opts.sqp) {
                Ok((x, r)) => Ok((x.as_slice().to_vec(), r)),
                Err(_) => Err(first.with_context(format!(" at sample {sample} (t = {:.4} s)", target.t))),
            }
        }
    }
}

/// RROKM along a path: `q0` (on the path at `times[0]`) is used as is; every later sample is
/// solved by SQP warm-started from the previous one (configuration and BFGS matrix).
pub fn rrokm(robot: &Robot, path: &TaskPath, times: &[f64], q0: &[f64], opts: &RrokmOptions) -> Result<RrokmRun> {
    robot.check_q("initial configuration", q0)?;
    check_reach(robot, path, times)?;
    let start = Instant::now();
    let t0 = path.at(times[0]);
    let off = task_error(robot, &forward(robot, q0), &t0).amax();
    if off > 1e-9 {
        return Err(Error::invalid(
            "initial configuration",
            format!("its operation point is {off:.3e} m off the path at t = {} s", times[0]),
        ));
    }
    let kkt0 = kkt_residual(robot, q0, &t0, opts.objective).unwrap_or(f64::NAN);
    let mut samples =
        vec![RrokmSample { t: times[0], q: q0.to_vec(), iterations: 0, kkt: kkt0, constraint: off, seconds: 0.0 }];
    let mut hessian = None;
    let mut q = q0.to_vec();
    for (k, &t) in times.iter().enumerate().skip(1) {
        let ts = Instant::now();
        let target = path.at(t);
        let (qk, r) = solve_sample(robot, &target, &q, hessian.take(), opts, k)?;
        hessian = Some(r.hessian.clone());
        q = qk;
        samples.push(RrokmSample {
            t,
            q: q.clone(),
            iterations: r.iterations,
            kkt: r.optimality,
            constraint: r.feasibility,
            seconds: ts.elapsed().as_secs_f64(),
        });
    }
    Ok(RrokmRun { samples, seconds: start.elapsed().as_secs_f64() })
}

/// The perturbation study of (3.26)–(3.31) along a motion (`qs` at `times` on `path`): at each
/// sample ẋ = ẋ_d, q̇ = J⁺ẋ, δq̇ = J⁺δẋ; (t, ‖δẋ‖/‖ẋ‖, ‖δq̇‖/‖q̇‖) for δẋ = diag(scale)·ẋ at every
/// sample where the path moves (at rest, ẋ = 0, both ratios are 0/0: those samples are left out).
pub fn velocity_perturbation(
    robot: &Robot,
    path: &TaskPath,
    times: &[f64],
    qs: &[Vec<f64>],
    scale: &[f64],
) -> Vec<(f64, f64, f64)> {
    times
        .iter()
        .zip(qs)
        .filter_map(|(t, q)| {
            let j = measure_jacobian(robot, &forward(robot, q));
            // ẋ in the coordinates of J_N: (ṗ, L·ω) / L for a pose.
            let mut xd = super::local::target_velocity(robot, &path.at(*t));
            if robot.task == crate::robot::Task::Pose {
                xd /= robot.length_scale();
            }
            let dx = DVector::from_iterator(xd.len(), xd.iter().enumerate().map(|(i, v)| v * scale[i % scale.len()]));
            if xd.norm() < 1e-12 {
                return None;
            }
            let pinv = j.clone().pseudo_inverse(1e-14).unwrap_or_else(|_| j.transpose());
            let (qd, dqd) = (&pinv * &xd, &pinv * &dx);
            Some((*t, dx.norm() / xd.norm(), dqd.norm() / qd.norm()))
        })
        .collect()
}
