//! Candidate motions for seeding RRODM, scored by the RRODM index P.
//!
//! A candidate is a velocity-level resolution along the path from the fixed initial state:
//!
//! q̇ = J⁺(ẋ_d + δẋ − K·(x − x_d − δx)) + (I − J⁺J)·u,
//! u = K_r·(q_ref(t) − q) + Σ_b c_b sin(bπt/T),  δx(t) = Σ_b d_b sin(bπt/T),
//!
//! integrated by explicit Euler on a uniform grid. The null-space term follows a reference
//! motion q_ref (the default kinematic seed, RROKM or the pseudoinverse) and the coefficients c_b
//! (null-space excitation, n each) and d_b (a task-space offset that lets a candidate trade
//! tracking for torque, m each) span the family around it; c = d = 0 reproduces the reference. Along the motion the torques
//! come from inverse dynamics with q̈ by central differences of q̇, and the candidate is scored by
//! P̃ = φ + ∫(μ + ½τᵀRτ + ½eᵀSe) dt (trapezoid rule), with the orientation error of a pose task
//! taken as L·vee((R R_dᵀ − R_d Rᵀ)/2) (equal to L·θ to second order). The GPU kernel
//! (`shaders/rollout.wgsl`) computes the same score in f32; this is its f64 twin.

use crate::dynamics::{inverse_dynamics_with, mass_matrix_with, world_inertias};
use crate::error::{Error, Result};
use crate::kinematics::forward;
use crate::measures::{DciWeights, dci};
use crate::resolve::rrodm::Weights;
use crate::robot::{Robot, Task};
use crate::trajectory::{Target, TaskPath};
use nalgebra::{DMatrix, DVector, Vector3};
use rayon::prelude::*;

/// A rollout family: robot, path samples, weights and the grid.
#[derive(Clone, Debug)]
pub struct RolloutProblem {
    /// The robot.
    pub robot: Robot,
    /// The RRODM weights the candidates are scored with.
    pub weights: Weights,
    /// Initial configuration (the candidates start at rest).
    pub q0: Vec<f64>,
    /// Desired task at t_k = k·h, k = 0…K.
    pub targets: Vec<Target>,
    /// Step (s).
    pub h: f64,
    /// Number of sine basis functions B.
    pub basis: usize,
    /// Drift-correction gain K (1/s).
    pub feedback: f64,
    /// Reference motion at every grid point (empty: none, K_r = 0).
    pub reference: Vec<Vec<f64>>,
    /// Null-space gain K_r toward the reference (1/s).
    pub reference_gain: f64,
}

/// The score of one candidate: P̃ and its parts.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RolloutScore {
    /// P̃ = φ + ∫L dt.
    pub objective: f64,
    /// ∫μ dt.
    pub dci: f64,
    /// ∫½τᵀRτ dt.
    pub torque: f64,
    /// ∫½eᵀSe dt.
    pub tracking: f64,
    /// φ.
    pub terminal: f64,
}

impl RolloutProblem {
    /// A family on `steps` Euler steps over the path, with `basis` sine functions.
    pub fn new(
        robot: &Robot,
        path: &TaskPath,
        weights: &Weights,
        q0: &[f64],
        steps: usize,
        basis: usize,
    ) -> Result<Self> {
        if steps < 2 || basis == 0 {
            return Err(Error::invalid("rollouts", "need at least 2 steps and 1 basis function"));
        }
        let h = path.duration / steps as f64;
        Ok(Self {
            robot: robot.clone(),
            weights: weights.clone(),
            q0: q0.to_vec(),
            targets: (0..=steps).map(|k| path.at(h * k as f64)).collect(),
            h,
            basis,
            feedback: 50.0,
            reference: Vec::new(),
            reference_gain: 0.0,
        })
    }

    /// Coefficients per candidate: B·n null-space, then B·m offset coefficients.
    pub fn coefficients(&self) -> usize {
        self.basis * (self.robot.dof() + self.robot.task_dim())
    }

    /// Number of steps K.
    pub fn steps(&self) -> usize {
        self.targets.len() - 1
    }

    /// The task error (rollout form) and the task Jacobian in error coordinates.
    fn error_and_jacobian(&self, q: &[f64], k: usize) -> (DVector<f64>, DMatrix<f64>, crate::kinematics::Chain<f64>) {
        let robot = &self.robot;
        let chain = forward(robot, q);
        let j = crate::resolve::local::task_jacobian(robot, &chain);
        let t = &self.targets[k];
        let p = chain.tool.pos - t.p;
        let e = match robot.task {
            Task::Planar => DVector::from_vec(vec![p.x, p.y]),
            Task::Position => DVector::from_vec(vec![p.x, p.y, p.z]),
            Task::Pose => {
                let ee = chain.tool.rot * t.r.transpose();
                let l = robot.length_scale() * 0.5;
                let w = Vector3::new(ee[(2, 1)] - ee[(1, 2)], ee[(0, 2)] - ee[(2, 0)], ee[(1, 0)] - ee[(0, 1)]) * l;
                DVector::from_vec(vec![p.x, p.y, p.z, w.x, w.y, w.z])
            }
        };
        (e, j, chain)
    }

    /// The sine basis and its derivative at step k.
    fn basis_at(&self, k: usize) -> (Vec<f64>, Vec<f64>) {
        let t = self.h * k as f64;
        let tf = self.h * self.steps() as f64;
        (1..=self.basis)
            .map(|b| {
                let w = b as f64 * std::f64::consts::PI / tf;
                ((w * t).sin(), w * (w * t).cos())
            })
            .unzip()
    }

    /// Runs one candidate; returns its score and the joint values at every step.
    pub fn run(&self, coef: &[f64]) -> Result<(RolloutScore, Vec<Vec<f64>>)> {
        let robot = &self.robot;
        let (n, m, k_steps) = (robot.dof(), robot.task_dim(), self.steps());
        if coef.len() != self.coefficients() {
            return Err(Error::Dimension {
                what: "rollout coefficients".into(),
                expected: self.coefficients(),
                got: coef.len(),
            });
        }
        let (c, d) = coef.split_at(self.basis * n);
        let mut q = DVector::from_column_slice(&self.q0);
        let mut qs = Vec::with_capacity(k_steps + 1);
        let mut qds: Vec<DVector<f64>> = Vec::with_capacity(k_steps + 1);
        let mut errs = Vec::with_capacity(k_steps + 1);
        let mut jac_last = DMatrix::zeros(m, n);
        for k in 0..=k_steps {
            let (e, j, _) = self.error_and_jacobian(q.as_slice(), k);
            let (phi, dphi) = self.basis_at(k);
            let mut dx = DVector::zeros(m);
            let mut ddx = DVector::zeros(m);
            let mut u = DVector::zeros(n);
            for b in 0..self.basis {
                for i in 0..m {
                    dx[i] += d[b * m + i] * phi[b];
                    ddx[i] += d[b * m + i] * dphi[b];
                }
                for i in 0..n {
                    u[i] += c[b * n + i] * phi[b];
                }
            }
            if let Some(r) = self.reference.get(k) {
                for i in 0..n {
                    u[i] += self.reference_gain * (r[i] - q[i]);
                }
            }
            let v = crate::resolve::local::target_velocity(robot, &self.targets[k]) + ddx - (&e - &dx) * self.feedback;
            let a = &j * j.transpose();
            let chol = crate::linalg::Cholesky::new(&a, "J Jᵀ of a rollout")
                .map_err(|_| Error::Singular { what: format!("a rollout's Jacobian at step {k}"), sigma_min: 0.0 })?;
            let qd = j.transpose() * chol.solve(&v) + &u - j.transpose() * chol.solve(&(&j * &u));
            qs.push(q.as_slice().to_vec());
            errs.push(e);
            if k == k_steps {
                jac_last = j;
            } else {
                q += &qd * self.h;
            }
            qds.push(qd);
        }
        // Score.
        let w = &self.weights;
        let qw = DciWeights(Some(w.q.clone()));
        let mut run = vec![[0.0f64; 3]; k_steps + 1];
        for k in 0..=k_steps {
            let qdd = if k == 0 {
                (&qds[1] - &qds[0]) / self.h
            } else if k == k_steps {
                (&qds[k] - &qds[k - 1]) / self.h
            } else {
                (&qds[k + 1] - &qds[k - 1]) / (2.0 * self.h)
            };
            let chain = forward(robot, &qs[k]);
            let bodies = world_inertias(robot, &chain);
            let tau = inverse_dynamics_with(robot, &chain, &bodies, qds[k].as_slice(), qdd.as_slice(), true);
            let mu = dci(&mass_matrix_with(robot, &chain, &bodies), &qw);
            let tr = 0.5 * tau.iter().zip(&w.r).map(|(x, r)| r * x * x).sum::<f64>();
            let ts = 0.5 * errs[k].iter().zip(&w.s).map(|(x, s)| s * x * x).sum::<f64>();
            run[k] = [mu, tr, ts];
        }
        let trap = |i: usize| (0..k_steps).map(|k| 0.5 * (run[k][i] + run[k + 1][i]) * self.h).sum::<f64>();
        let (mu, tr, ts) = (trap(0), trap(1), trap(2));
        let ed = &jac_last * &qds[k_steps] - crate::resolve::local::target_velocity(robot, &self.targets[k_steps]);
        let ef = &errs[k_steps];
        let phi = 0.5 * (0..m).map(|i| w.w1[i] * ef[i] * ef[i] + w.w2[i] * ed[i] * ed[i]).sum::<f64>();
        Ok((RolloutScore { objective: mu + tr + ts + phi, dci: mu, torque: tr, tracking: ts, terminal: phi }, qs))
    }
}

/// Scores many candidates (rows of `coefs`, each [`RolloutProblem::coefficients`] long).
pub trait RolloutScorer: Send + Sync {
    /// What runs the rollouts.
    fn describe(&self) -> String;
    /// One score per candidate; a candidate that fails (a singular Jacobian) scores +∞.
    fn score(&self, problem: &RolloutProblem, coefs: &[f64]) -> Result<Vec<RolloutScore>>;
}

/// The CPU twin: f64 rollouts on rayon.
pub struct CpuRollouts;

impl RolloutScorer for CpuRollouts {
    fn describe(&self) -> String {
        format!("cpu: {} thread(s), f64", rayon::current_num_threads())
    }

    fn score(&self, problem: &RolloutProblem, coefs: &[f64]) -> Result<Vec<RolloutScore>> {
        let k = problem.coefficients();
        if !coefs.len().is_multiple_of(k) {
            return Err(Error::Dimension {
                what: "rollout coefficient batch".into(),
                expected: coefs.len().div_ceil(k) * k,
                got: coefs.len(),
            });
        }
        let inf = RolloutScore {
            objective: f64::INFINITY,
            dci: f64::INFINITY,
            torque: f64::INFINITY,
            tracking: f64::INFINITY,
            terminal: f64::INFINITY,
        };
        Ok(coefs.par_chunks(k).map(|c| problem.run(c).map(|r| r.0).unwrap_or(inf)).collect())
    }
}
