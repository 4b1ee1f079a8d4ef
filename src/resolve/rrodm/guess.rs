//! Initial guesses for the TPBVP: kinematic motions (pseudoinverse, RROKM), the costates they
//! imply, and the direct method (iLQR) from them.

use super::grid::grid_times;
use super::problem::lift;
use super::{RrodmProblem, SeedKind, Weights};
use crate::dynamics::{inverse_dynamics_at, mass_matrix_at, seeded};
use crate::error::{Error, Result};
use crate::kinematics::{Chain, forward};
use crate::linalg::Cholesky;
use crate::resolve::direct::{Descent, DescentOptions, descend, nodes, tracking_torques};
use crate::robot::Robot;
use crate::trajectory::TaskPath;
use nalgebra::DVector;
use num_dual::Dual64;

/// Central finite differences of samples on a uniform grid (second-order one-sided at the ends),
/// used only to build the initial guess.
fn derivative(x: &[DVector<f64>], h: f64) -> Vec<DVector<f64>> {
    let k = x.len();
    if k < 3 {
        // One interval: the one-sided difference at both ends (none: at rest).
        let d = if k == 2 { (&x[1] - &x[0]) / h } else { x[0].map(|_| 0.0) };
        return vec![d; k];
    }
    (0..k)
        .map(|i| {
            if i == 0 {
                (&x[1] * 4.0 - &x[0] * 3.0 - &x[2]) / (2.0 * h)
            } else if i == k - 1 {
                (&x[k - 3] + &x[k - 1] * 3.0 - &x[k - 2] * 4.0) / (2.0 * h)
            } else {
                (&x[i + 1] - &x[i - 1]) / (2.0 * h)
            }
        })
        .collect()
}

/// The kinematic motion a default guess is built on, sampled at `fine` (from q₀ at rest).
pub fn kinematic_motion(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    seed: SeedKind,
    fine: &[f64],
) -> Result<Vec<Vec<f64>>> {
    Ok(match seed {
        SeedKind::Pinv => {
            // One RK4 step per interval of `fine` (the shooting's RK4 grid): against ten, the
            // motion moves by at most 1.5e-8 rad and tracks the path to 1e-8 m on the lines of
            // planar3, REDIESTRO, the Panda, the Kinova Gen3 and the iiwa 14 (3.5e-6 rad and
            // 1.4e-6 m on REDIESTRO's 4 s circle), far inside the O(h²) error of the central
            // differences the guess takes of it; ten steps cost 6.5 % of the planar-rrodm solve.
            let opts = crate::resolve::local::LocalOptions { substeps: 1, ..Default::default() };
            crate::resolve::local::local(robot, path, fine, q0, &opts)?.q
        }
        SeedKind::Rrokm => {
            let opts = crate::resolve::rrokm::RrokmOptions::default();
            let (start, _) = crate::resolve::rrokm::solve_sample(robot, &path.at(0.0), q0, None, &opts, 0)?;
            let motion = crate::resolve::rrokm::rrokm(robot, path, fine, &start, &opts)?;
            // RROKM starts at the optimum nearest q₀; blend the offset out smoothly (cycloidal
            // weight) so that the guess starts exactly at q₀ at rest.
            motion
                .samples
                .into_iter()
                .map(|s| {
                    let w = 1.0 - crate::trajectory::cycloid(s.t, path.duration)[0];
                    s.q.iter().zip(q0.iter().zip(&start)).map(|(q, (a, b))| q + w * (a - b)).collect()
                })
                .collect()
        }
    })
}

/// The default initial guess at the node times: a kinematically consistent motion, its
/// inverse-dynamics torques τ(t), λ₂ = −M R τ (from (4.51)) and λ₁ from the λ₂ equation.
pub fn kinematic_guess(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    weights: &Weights,
    seed: SeedKind,
    times: &[f64],
    substeps: usize,
) -> Result<Vec<DVector<f64>>> {
    let fine = grid_times(path.duration, (times.len() - 1) * substeps);
    let qs = kinematic_motion(robot, path, q0, seed, &fine)?;
    guess_from_motion(robot, weights, &qs, fine[1] - fine[0], substeps)
}

/// ω·t_f of the feedback that tracks the kinematic motion in the descent's first rollout
/// ([`tracking_torques`]).
const TRACKING_BANDWIDTH: f64 = 20.0;

/// A guess from the direct method ([`descend`]): the torques of a kinematic
/// motion `qs` ([`kinematic_motion`] on the RK4 grid of `times` with `substeps` steps per
/// interval; inverse dynamics at the midpoint of every step, with feedback that keeps the
/// rollout on the motion) lowered by iterative LQR on the discretized P
/// ([`descend`]); the states and discrete costates at the nodes.
pub fn descent_guess(
    p: &RrodmProblem,
    qs: &[Vec<f64>],
    times: &[f64],
    substeps: usize,
    opts: &DescentOptions,
) -> Result<(Vec<DVector<f64>>, Descent)> {
    let robot = p.robot;
    let fine = grid_times(p.path.duration, (times.len() - 1) * substeps);
    if qs.len() != fine.len() {
        return Err(Error::Dimension { what: "kinematic motion".into(), expected: fine.len(), got: qs.len() });
    }
    let h = fine[1] - fine[0];
    let q: Vec<DVector<f64>> = qs.iter().map(|x| DVector::from_column_slice(x)).collect();
    let v = derivative(&q, h);
    let a = derivative(&v, h);
    let tau: Vec<DVector<f64>> = (0..q.len())
        .map(|i| inverse_dynamics_at(robot, &forward(robot, q[i].as_slice()), v[i].as_slice(), a[i].as_slice(), true))
        .collect();
    let mid: Vec<DVector<f64>> = (0..q.len() - 1).map(|i| (&tau[i] + &tau[i + 1]) * 0.5).collect();
    // The descent starts from the kinematic motion tracked under feedback with a time constant
    // of 1/20 of the motion: the open-loop rollout of its torques can drift without bound
    // (measured on the Panda's 2 s circle: 106 rad/s and P = 3.9e6 from a motion that tracks the
    // circle at P = 10.4 under feedback).
    let start = tracking_torques(p, &fine, (&q, &v), &mid, TRACKING_BANDWIDTH / p.path.duration)?;
    let d = descend(p, &fine, start, opts)?;
    Ok((nodes(&d, substeps), d))
}

/// [`descent_guess`] again on a finer grid (`segments` × `substeps` steps), from the torques of
/// a descent `d` on another grid (each new step takes the torque of the old step it starts in).
pub fn refine_descent(
    problem: &RrodmProblem,
    d: &Descent,
    segments: usize,
    substeps: usize,
    opts: &DescentOptions,
) -> Result<(Vec<DVector<f64>>, Descent)> {
    let steps = segments * substeps;
    let fine = grid_times(problem.path.duration, steps);
    let old = d.torques.len();
    let tau = (0..steps)
        .map(|i| d.torques[(((i as f64 + 0.5) / steps as f64 * old as f64) as usize).min(old - 1)].clone())
        .collect();
    let d = descend(problem, &fine, tau, opts)?;
    Ok((nodes(&d, substeps), d))
}

/// Node guesses from a kinematic motion sampled every `h` seconds (the nodes every `every`
/// samples): velocities and accelerations by finite differences of the samples, the
/// inverse-dynamics torques τ, λ₂ = −M R τ (4.51) and λ₁ = −λ̇₂ + [∂b/∂q̇]ᵀM⁻¹λ₂.
pub fn guess_from_motion(
    robot: &Robot,
    weights: &Weights,
    qs: &[Vec<f64>],
    h: f64,
    every: usize,
) -> Result<Vec<DVector<f64>>> {
    let n = robot.dof();
    let k = (qs.len() - 1) / every;
    let q: Vec<DVector<f64>> = qs.iter().map(|x| DVector::from_column_slice(x)).collect();
    let v = derivative(&q, h);
    let a = derivative(&v, h);
    let mut l2 = Vec::with_capacity(q.len());
    // [∂b/∂q̇]ᵀ M⁻¹ λ₂ at the nodes (λ₂ is needed at every sample, for its derivative).
    let mut dv = Vec::with_capacity(k + 1);
    for i in 0..q.len() {
        let chain = forward(robot, q[i].as_slice());
        let m = mass_matrix_at(robot, &chain);
        let tau = inverse_dynamics_at(robot, &chain, v[i].as_slice(), a[i].as_slice(), true);
        let rtau = DVector::from_iterator(n, tau.iter().zip(&weights.r).map(|(t, r)| t * r));
        l2.push(-(&m * rtau));
        if i % every != 0 || i / every > k {
            continue;
        }
        let nu = Cholesky::new(&m, "mass matrix")?.solve(&l2[i]);
        let chain_d: Chain<Dual64> = forward(robot, &lift::<Dual64>(q[i].as_slice()));
        let ad: Vec<Dual64> = lift(a[i].as_slice());
        let mut g = DVector::zeros(n);
        for j in 0..n {
            let col = inverse_dynamics_at(robot, &chain_d, &seeded(v[i].as_slice(), j), &ad, true).map(|x| x.eps);
            g[j] = col.dot(&nu);
        }
        dv.push(g);
    }
    let dl2 = derivative(&l2, h);
    Ok((0..=k)
        .map(|node| {
            let i = node * every;
            let mut z = DVector::zeros(4 * n);
            z.rows_mut(0, n).copy_from(&q[i]);
            z.rows_mut(n, n).copy_from(&v[i]);
            z.rows_mut(2 * n, n).copy_from(&(-&dl2[i] + &dv[node]));
            z.rows_mut(3 * n, n).copy_from(&l2[i]);
            z
        })
        .collect())
}
