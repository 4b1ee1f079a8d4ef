//! The samples of a solved motion and its figures of merit (the objectives of the weight sweep).

use super::RrodmProblem;
use crate::dynamics::{inverse_dynamics_at, mass_matrix_at};
use crate::error::Result;
use crate::kinematics::forward;
use crate::linalg::Cholesky;
use crate::measures::{DciWeights, dci};
use crate::resolve::task::task_error;
use crate::solver::CurvatureDirection;
use nalgebra::DVector;

/// One sample of an RRODM motion (on the integrator's grid).
#[derive(Clone, Debug)]
pub struct RrodmSample {
    /// Time (s).
    pub t: f64,
    /// Joint values.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Optimal torques τ* (4.51).
    pub tau: Vec<f64>,
    /// Bias b = C q̇ + g.
    pub bias: Vec<f64>,
    /// Joint accelerations q̈.
    pub qdd: Vec<f64>,
    /// Task error e = x − x_d (m).
    pub error: Vec<f64>,
    /// DCI with the run's Q.
    pub dci: f64,
    /// DCI with Q = I.
    pub dci_identity: f64,
    /// cond(M).
    pub cond_m: f64,
}

/// Figures of merit of an RRODM motion (the objectives of the weight sweep).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RrodmMetrics {
    /// P = φ + ∫L dt.
    pub objective: f64,
    /// ∫μ dt with the run's Q.
    pub dci_term: f64,
    /// ∫½τᵀRτ dt.
    pub torque_term: f64,
    /// ∫½eᵀSe dt.
    pub tracking_term: f64,
    /// ∫½q̇ᵀVq̇ dt (zero without a joint-rate weight).
    pub rate_term: f64,
    /// φ.
    pub terminal_term: f64,
    /// RMS of ‖e‖ over the motion (m).
    pub track_rms: f64,
    /// ‖e(t_f)‖ (m).
    pub final_error: f64,
    /// ∫τᵀτ dt.
    pub torque_sq: f64,
    /// ∫μ dt with Q = I.
    pub dci_int: f64,
    /// Mean cond(M).
    pub cond_m_mean: f64,
    /// Max cond(M).
    pub cond_m_max: f64,
    /// The largest joint rate max |q̇ᵢ| over the motion (rad/s or m/s): where it is far beyond
    /// the arm's rating, the weights let a free joint spin (see [`Weights::v`](super::Weights::v)).
    pub qdot_max: f64,
}

/// Composite Simpson (even number of uniform intervals) or trapezoid.
pub fn integrate(t: &[f64], y: &[f64]) -> f64 {
    let k = t.len();
    if k < 2 {
        return 0.0;
    }
    let h = (t[k - 1] - t[0]) / (k - 1) as f64;
    if (k - 1).is_multiple_of(2) {
        let mut s = y[0] + y[k - 1];
        for i in 1..k - 1 {
            s += if i % 2 == 1 { 4.0 * y[i] } else { 2.0 * y[i] };
        }
        s * h / 3.0
    } else {
        (0..k - 1).map(|i| 0.5 * (y[i] + y[i + 1]) * (t[i + 1] - t[i])).sum()
    }
}

/// The perturbation study of (4.62)–(4.63) along a motion's samples: relative errors
/// ‖δτ̃‖/‖τ̃‖ and ‖δq̈‖/‖q̈‖ for δτ̃ = scale ∘ τ̃, τ̃ = τ − b, δq̈ = M⁻¹δτ̃ (NaN where M is not positive
/// definite or q̈ = 0).
pub fn acceleration_perturbation(
    robot: &crate::robot::Robot,
    samples: &[RrodmSample],
    scale: &[f64],
) -> Vec<(f64, f64)> {
    samples
        .iter()
        .map(|x| {
            let tt: Vec<f64> = x.tau.iter().zip(&x.bias).map(|(a, b)| a - b).collect();
            let dt: Vec<f64> = tt.iter().enumerate().map(|(i, v)| v * scale[i % scale.len()]).collect();
            let m = crate::dynamics::mass_matrix(robot, &x.q);
            let Some(ch) = m.cholesky() else { return (f64::NAN, f64::NAN) };
            let dq = ch.solve(&DVector::from_column_slice(&dt));
            let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
            let qdd = norm(&x.qdd);
            if qdd < 1e-12 {
                return (f64::NAN, f64::NAN);
            }
            (norm(&dt) / norm(&tt), dq.norm() / qdd)
        })
        .collect()
}

impl RrodmProblem<'_> {
    /// The samples of a solution's trajectory.
    pub fn samples(&self, trajectory: &[(f64, DVector<f64>)]) -> Result<Vec<RrodmSample>> {
        let n = self.n();
        trajectory
            .iter()
            .map(|(t, z)| {
                let (q, qd) = (&z.as_slice()[..n], &z.as_slice()[n..2 * n]);
                let chain = forward(self.robot, q);
                let m = mass_matrix_at(self.robot, &chain);
                let tau = self.torque(z.as_slice())?;
                let bias = inverse_dynamics_at(self.robot, &chain, qd, &vec![0.0; n], true);
                let qdd = Cholesky::new(&m, "mass matrix")?.solve(&(DVector::from_column_slice(&tau) - &bias));
                Ok(RrodmSample {
                    t: *t,
                    q: q.to_vec(),
                    qd: qd.to_vec(),
                    tau,
                    bias: bias.as_slice().to_vec(),
                    qdd: qdd.as_slice().to_vec(),
                    error: task_error(self.robot, &chain, &self.path.at(*t)).as_slice().to_vec(),
                    dci: dci(&m, &self.dci_weights()),
                    dci_identity: dci(&m, &DciWeights::identity()),
                    cond_m: crate::measures::condition_number_spd(&m),
                })
            })
            .collect()
    }

    /// P = φ + ∫L dt of the motion q + εδq along a direction of
    /// [`negative_curvature`](crate::solver::negative_curvature) (δq, δq̇, δq̈ from its δy and
    /// δy'), the torques by inverse dynamics (so the motion is exactly the perturbed one), by
    /// Simpson's rule on the direction's RK4 steps: P(ε) = P(0) + ½ε²δ²P + O(ε³) at a solution.
    pub fn perturbed_objective(&self, d: &CurvatureDirection, eps: f64) -> Result<f64> {
        let mut running = Vec::with_capacity(d.times.len());
        let mut end = (Vec::new(), Vec::new());
        for (j, t) in d.times.iter().enumerate() {
            let (q, qd, tau) = self.perturbed_point(d, j, eps)?;
            running.push(self.running_cost(*t, &q, &qd, tau.as_slice()));
            end = (q, qd);
        }
        Ok(integrate(&d.times, &running) + self.terminal_cost(&end.0, &end.1))
    }

    /// The motion q + εδq of [`RrodmProblem::perturbed_objective`] at `d`'s sample `j`: q, q̇
    /// and the torque by inverse dynamics.
    pub(super) fn perturbed_point(
        &self,
        d: &CurvatureDirection,
        j: usize,
        eps: f64,
    ) -> Result<(Vec<f64>, Vec<f64>, DVector<f64>)> {
        let n = self.n();
        let (z, dy, rate) = (d.states[j].as_slice(), &d.dy[j], &d.dy_rate[j]);
        let tau = self.torque(z)?;
        let qdd = crate::dynamics::forward_dynamics(self.robot, &z[..n], &z[n..2 * n], &tau)?;
        let q: Vec<f64> = (0..n).map(|i| z[i] + eps * dy[i]).collect();
        let qd: Vec<f64> = (0..n).map(|i| z[n + i] + eps * dy[n + i]).collect();
        let a: Vec<f64> = (0..n).map(|i| qdd[i] + eps * rate[n + i]).collect();
        let tau = crate::dynamics::inverse_dynamics(self.robot, &q, &qd, &a, true);
        Ok((q, qd, tau))
    }

    /// The objective (with this problem's weights) and its parts along a sampled motion.
    pub fn metrics(&self, s: &[RrodmSample]) -> RrodmMetrics {
        let t: Vec<f64> = s.iter().map(|x| x.t).collect();
        let w = &self.weights;
        let col = |f: &dyn Fn(&RrodmSample) -> f64| s.iter().map(f).collect::<Vec<f64>>();
        let qw = self.dci_weights();
        let dci_term = integrate(&t, &col(&|x| dci(&crate::dynamics::mass_matrix(self.robot, &x.q), &qw)));
        let torque_term = integrate(&t, &col(&|x| 0.5 * x.tau.iter().zip(&w.r).map(|(a, r)| r * a * a).sum::<f64>()));
        let tracking_term =
            integrate(&t, &col(&|x| 0.5 * x.error.iter().zip(&w.s).map(|(a, r)| r * a * a).sum::<f64>()));
        let rate_term = integrate(&t, &col(&|x| 0.5 * x.qd.iter().zip(&w.v).map(|(a, v)| v * a * a).sum::<f64>()));
        let last = s.last().expect("samples");
        let terminal_term = self.terminal_cost(&last.q, &last.qd);
        let err2 = col(&|x| x.error.iter().map(|e| e * e).sum::<f64>());
        let duration = t[t.len() - 1] - t[0];
        RrodmMetrics {
            objective: dci_term + torque_term + tracking_term + rate_term + terminal_term,
            dci_term,
            torque_term,
            tracking_term,
            rate_term,
            terminal_term,
            track_rms: (integrate(&t, &err2) / duration).sqrt(),
            final_error: err2[err2.len() - 1].sqrt(),
            torque_sq: integrate(&t, &col(&|x| x.tau.iter().map(|a| a * a).sum::<f64>())),
            dci_int: integrate(&t, &col(&|x| x.dci_identity)),
            cond_m_mean: integrate(&t, &col(&|x| x.cond_m)) / duration,
            cond_m_max: s.iter().map(|x| x.cond_m).fold(0.0, f64::max),
            qdot_max: s.iter().flat_map(|x| x.qd.iter()).fold(0.0, |a: f64, b| a.max(b.abs())),
        }
    }
}
