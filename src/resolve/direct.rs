//! A direct method for RRODM's problem (SPEC §5), used to put Newton into its basin: minimize
//! P = φ + ∫ L dt over piecewise-constant torques τ_i (one per RK4 step of the shooting grid),
//! the motion integrated forward by the same RK4 and the running cost by the trapezoidal rule,
//! by iterative LQR ([`descend`]). Every accepted step lowers P, so it cannot stop on a saddle of
//! the necessary conditions the way Newton's method can; it converges linearly where Newton
//! converges quadratically, so it only builds the guess: the states at the nodes and the exact
//! discrete adjoints ∂P/∂y_i there (reverse mode through every RK4 stage), which approximate the
//! costates λ(t_i) (the gradient of the cost to go, Pontryagin).
//!
//! Why it is needed (measured): from a kinematic guess (a path-following motion, its
//! inverse-dynamics torques and the costates they imply) Newton on the TPBVP stalls on the Panda
//! (its optimum reconfigures the 4-dimensional null space of the position task under gravity:
//! the elbow opens by 0.6 rad and the flange joint turns 5 rad within the second), and on
//! REDIESTRO it lands on a minimum with P = 63.1 where one with P = 24.5 exists. From the
//! direct method's guess Newton converges in 2–3 iterations on the thesis's runs.

use super::rrodm::RrodmProblem;
use super::task::{task_error, task_error_at};
use crate::dynamics::{
    WorldInertia, inverse_dynamics_with, mass_matrix_derivatives_with, mass_matrix_with, power_gradient, seeded,
    world_inertias,
};
use crate::error::{Error, Result};
use crate::kinematics::{Chain, forward, tool_along};
use crate::linalg::Cholesky;
use crate::measures::{DciWeights, dci};
use nalgebra::{DMatrix, DVector};

/// Options of [`descend`].
#[derive(Clone, Debug)]
pub struct DescentOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when an iteration lowers P by less than this fraction.
    pub relative_decrease: f64,
}

impl Default for DescentOptions {
    /// 1e-10. Measured: 1e-8 saves 20 % on planar-rrodm and 5 % on REDIESTRO, but leaves the
    /// Panda's position-task line (tests/data/panda/line_position.toml) with a motion from which
    /// Newton stalls. The default solve tries Newton earlier, at
    /// [`HANDOFF_DECREASE`](super::rrodm::HANDOFF_DECREASE), and goes on to this where that fails.
    fn default() -> Self {
        Self { max_iterations: 1000, relative_decrease: 1e-10 }
    }
}

/// What [`descend`] returns.
#[derive(Clone, Debug)]
pub struct Descent {
    /// State y = (q, q̇) at every grid time.
    pub states: Vec<DVector<f64>>,
    /// ∂P/∂y_i, the discrete costate, at every grid time.
    pub adjoints: Vec<DVector<f64>>,
    /// The torque on each step.
    pub torques: Vec<DVector<f64>>,
    /// P of the discretized problem.
    pub objective: f64,
    /// iLQR iterations.
    pub iterations: usize,
}

/// What one evaluation of y' = g(y, τ) = (q̇, M⁻¹(τ − b)) finds at a stage point: the frames,
/// the links' world inertias, the mass matrix, its factor and q̈. A rollout keeps them with its
/// steps, so its state cost, the linearization ([`step_jacobian`]) and the adjoint sweep
/// ([`gradient`]) at the same points start from them instead of evaluating the dynamics again.
struct StagePoint {
    chain: Chain<f64>,
    bodies: Vec<WorldInertia<f64>>,
    mass: DMatrix<f64>,
    chol: Cholesky<f64>,
    /// q̈ = M⁻¹(τ − b).
    a: DVector<f64>,
}

/// y' = g(y, τ) = (q̇, M⁻¹(τ − b)) and what it found on the way.
fn dynamics(p: &RrodmProblem, y: &DVector<f64>, tau: &DVector<f64>) -> Result<(DVector<f64>, StagePoint)> {
    let n = p.robot.dof();
    let (q, v) = (&y.as_slice()[..n], &y.as_slice()[n..]);
    let chain = forward(p.robot, q);
    let bodies = world_inertias(p.robot, &chain);
    let mass = mass_matrix_with(p.robot, &chain, &bodies);
    let chol = Cholesky::new(&mass, "mass matrix")?;
    let b = inverse_dynamics_with(p.robot, &chain, &bodies, v, &vec![0.0; n], true);
    let a = chol.solve(&(tau - b));
    let mut g = DVector::zeros(2 * n);
    g.rows_mut(0, n).copy_from_slice(v);
    g.rows_mut(n, n).copy_from(&a);
    Ok((g, StagePoint { chain, bodies, mass, chol, a }))
}

/// The vector–Jacobian product of g at a stage point y (with what [`dynamics`] found there) with
/// w = (w_q, w_v): with ν = M⁻¹w_v and q̈ = g's acceleration, ID(q, q̇, FD(q, q̇, τ)) = τ gives
/// ∂FD/∂(q, q̇) = −M⁻¹∂ID/∂(q, q̇) and ∂FD/∂τ = M⁻¹, so (ȳ, τ̄) = ((−[∂ID/∂q]ᵀν, w_q −
/// [∂ID/∂q̇]ᵀν), ν) from one power-gradient sweep.
fn dynamics_vjp(p: &RrodmProblem, y: &DVector<f64>, at: &StagePoint, w: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
    let n = p.robot.dof();
    let v = &y.as_slice()[n..];
    let nu = at.chol.solve(&w.rows(n, n).into_owned());
    let pg = power_gradient(p.robot, &at.chain, &at.bodies, v, at.a.as_slice(), nu.as_slice());
    let mut ybar = DVector::zeros(2 * n);
    ybar.rows_mut(0, n).copy_from(&-&pg.dq);
    ybar.rows_mut(n, n).copy_from(&(w.rows(0, n) - &pg.dqd));
    (ybar, nu)
}

/// The state part of L, μ(q) + ½eᵀSe + ½q̇ᵀVq̇.
fn state_cost_value(p: &RrodmProblem, t: f64, y: &DVector<f64>) -> f64 {
    let n = p.robot.dof();
    let c = forward(p.robot, &y.as_slice()[..n]);
    state_cost_with(p, t, y, &c, &mass_matrix_with(p.robot, &c, &world_inertias(p.robot, &c)))
}

/// [`state_cost_value`] with the frames and the mass matrix at y known.
fn state_cost_with(p: &RrodmProblem, t: f64, y: &DVector<f64>, chain: &Chain<f64>, mass: &DMatrix<f64>) -> f64 {
    let n = p.robot.dof();
    let e = task_error(p.robot, chain, &p.path.at(t));
    let w = &p.weights;
    let mut l = e.iter().zip(&w.s).map(|(x, s)| 0.5 * s * x * x).sum::<f64>()
        + y.as_slice()[n..].iter().zip(&w.v).map(|(x, v)| 0.5 * v * x * x).sum::<f64>();
    if w.q.iter().any(|x| *x != 0.0) {
        l += dci(mass, &DciWeights(Some(w.q.clone())));
    }
    l
}

/// The stage inputs of one RK4 step, what the dynamics found at each, and its end.
struct Step {
    stages: [DVector<f64>; 4],
    points: [StagePoint; 4],
    end: DVector<f64>,
}

fn rk4_step(p: &RrodmProblem, y: &DVector<f64>, tau: &DVector<f64>, h: f64) -> Result<Step> {
    let (k1, p1) = dynamics(p, y, tau)?;
    let y2 = y + &k1 * (0.5 * h);
    let (k2, p2) = dynamics(p, &y2, tau)?;
    let y3 = y + &k2 * (0.5 * h);
    let (k3, p3) = dynamics(p, &y3, tau)?;
    let y4 = y + &k3 * h;
    let (k4, p4) = dynamics(p, &y4, tau)?;
    let end = y + (&k1 + &k2 * 2.0 + &k3 * 2.0 + &k4) * (h / 6.0);
    Ok(Step { stages: [y.clone(), y2, y3, y4], points: [p1, p2, p3, p4], end })
}

/// A rollout from (q₀, q̇₀) with the torque `control(i, y_i)` on step i: P of the discretized
/// problem (trapezoidal quadrature of L on the grid), the steps and the torques applied.
fn rollout(
    p: &RrodmProblem,
    times: &[f64],
    control: impl Fn(usize, &DVector<f64>) -> DVector<f64>,
) -> Result<(f64, Vec<Step>, Series)> {
    let k = times.len() - 1;
    let mut y = DVector::from_iterator(2 * p.q0.len(), p.q0.iter().chain(&p.qd0).copied());
    let (mut steps, mut taus) = (Vec::with_capacity(k), Vec::with_capacity(k));
    // The state cost at each step's start, from its first stage point.
    let mut costs = Vec::with_capacity(k + 1);
    for i in 0..k {
        let h = times[i + 1] - times[i];
        let u = control(i, &y);
        let s = rk4_step(p, &y, &u, h)?;
        costs.push(state_cost_with(p, times[i], &y, &s.points[0].chain, &s.points[0].mass));
        y = s.end.clone();
        if !y.iter().all(|x| x.is_finite()) {
            return Err(Error::invalid("direct method", "the motion blows up"));
        }
        steps.push(s);
        taus.push(u);
    }
    costs.push(state_cost_value(p, times[k], &y));
    let mut total = 0.0;
    for (i, u) in taus.iter().enumerate() {
        let torque: f64 = u.iter().zip(&p.weights.r).map(|(x, r)| 0.5 * r * x * x).sum();
        total += (times[i + 1] - times[i]) * (0.5 * (costs[i] + costs[i + 1]) + torque);
    }
    let n = p.q0.len();
    Ok((total + p.terminal_cost(&y.as_slice()[..n], &y.as_slice()[n..]), steps, taus))
}

/// The torques that make the arm follow a reference motion (q̄, q̄̇ at every grid time) under
/// computed-torque feedback: τ_i = τ̄_i + M(q)(ω²(q̄_i − q) + 2ω(q̄̇_i − q̇)) (critically damped
/// at ω rad/s), applied on step i from the state the rollout reached at its start. An open-loop
/// rollout of τ̄ drifts from the reference wherever the motion is unstable (a null-space motion
/// under gravity); this one stays near it, so the descent starts from the reference motion.
pub fn tracking_torques(
    p: &RrodmProblem,
    times: &[f64],
    (q_ref, v_ref): (&[DVector<f64>], &[DVector<f64>]),
    feedforward: &[DVector<f64>],
    omega: f64,
) -> Result<Vec<DVector<f64>>> {
    let n = p.robot.dof();
    let (_, _, taus) = rollout(p, times, |i, y| {
        let (q, v) = (y.rows(0, n), y.rows(n, n));
        let (qr, vr) = (&q_ref[i], &v_ref[i]);
        let m = crate::dynamics::mass_matrix(p.robot, &y.as_slice()[..n]);
        &feedforward[i] + m * ((qr - q) * (omega * omega) + (vr - v) * (2.0 * omega))
    })?;
    Ok(taus)
}

/// [`rollout`] with given step torques: P and the steps.
fn objective(p: &RrodmProblem, times: &[f64], tau: &[DVector<f64>]) -> Result<(f64, Vec<Step>)> {
    rollout(p, times, |i, _| tau[i].clone()).map(|(f, steps, _)| (f, steps))
}

/// Vectors per grid time or step.
type Series = Vec<DVector<f64>>;

/// A feedback gain K (n × 2n) of one step.
type Gain = DMatrix<f64>;

/// The adjoints ∂P/∂y_i at every grid time and the gradient ∂P/∂τ_i, by reverse mode.
fn gradient(p: &RrodmProblem, times: &[f64], tau: &[DVector<f64>], steps: &[Step]) -> (Series, Series) {
    let k = tau.len();
    let mut adj = vec![DVector::zeros(0); k + 1];
    let mut grad = vec![DVector::zeros(0); k];
    let h_last = times[k] - times[k - 1];
    // The gradients of the Gauss–Newton terms are exact (∇½‖r‖² = Jᵀr).
    let mut ybar =
        terminal_terms(p, &steps[k - 1].end).1 + state_terms(p, times[k], &steps[k - 1].end).1 * (0.5 * h_last);
    adj[k] = ybar.clone();
    for i in (0..k).rev() {
        let h = times[i + 1] - times[i];
        let u = &tau[i];
        let s = &steps[i];
        // y⁺ = y + h/6 (k₁ + 2k₂ + 2k₃ + k₄), k_j = g(Y_j), Y₂ = y + h/2 k₁, Y₃ = y + h/2 k₂, Y₄ = y + h k₃.
        let mut kbar = [&ybar * (h / 6.0), &ybar * (h / 3.0), &ybar * (h / 3.0), &ybar * (h / 6.0)];
        let mut out = ybar.clone();
        let mut ubar = DVector::from_iterator(u.len(), u.iter().zip(&p.weights.r).map(|(x, r)| h * r * x));
        for j in (0..4).rev() {
            let (yb, tb) = dynamics_vjp(p, &s.stages[j], &s.points[j], &kbar[j]);
            out += &yb;
            ubar += tb;
            match j {
                3 => kbar[2] += &yb * h,
                2 => kbar[1] += &yb * (0.5 * h),
                1 => kbar[0] += &yb * (0.5 * h),
                _ => {}
            }
        }
        let h_prev = if i > 0 { times[i] - times[i - 1] } else { 0.0 };
        out += state_terms_with(p, times[i], &s.stages[0], &(&s.points[0]).into()).1 * (0.5 * (h + h_prev));
        ybar = out;
        adj[i] = ybar.clone();
        grad[i] = ubar;
    }
    (adj, grad)
}

/// A cost's value, gradient and (Gauss–Newton) Hessian over y.
type Quadratic = (f64, DVector<f64>, DMatrix<f64>);

/// The state cost's Gauss–Newton quadratization at one grid time, with residuals √S e and √Q η
/// (η the DCI's entries, (4.12)), and the exact ½q̇ᵀVq̇.
fn state_terms(p: &RrodmProblem, t: f64, y: &DVector<f64>) -> Quadratic {
    let n = p.robot.dof();
    let chain = forward(p.robot, &y.as_slice()[..n]);
    let bodies = world_inertias(p.robot, &chain);
    let mass = mass_matrix_with(p.robot, &chain, &bodies);
    state_terms_with(p, t, y, &StageFrames { chain: &chain, bodies: &bodies, mass: &mass })
}

/// The frames, world inertias and mass matrix at a state, as a rollout's stage point keeps them.
struct StageFrames<'a> {
    chain: &'a Chain<f64>,
    bodies: &'a [WorldInertia<f64>],
    mass: &'a DMatrix<f64>,
}

impl<'a> From<&'a StagePoint> for StageFrames<'a> {
    fn from(s: &'a StagePoint) -> Self {
        Self { chain: &s.chain, bodies: &s.bodies, mass: &s.mass }
    }
}

/// [`state_terms`] at a state whose frames, world inertias and mass matrix are known.
fn state_terms_with(p: &RrodmProblem, t: f64, y: &DVector<f64>, at: &StageFrames) -> Quadratic {
    let n = p.robot.dof();
    let target = p.path.at(t);
    let w = &p.weights;
    let m = p.robot.task_dim();
    let with_dci = w.q.iter().any(|x| *x != 0.0);
    let rows = m + if with_dci { n * (n + 1) / 2 } else { 0 };
    let mut res = DVector::zeros(rows);
    let mut jr = DMatrix::zeros(rows, n);
    // √S e and its Jacobian, the operation point moved along each joint.
    for k in 0..n {
        let e = task_error_at(p.robot, &tool_along(p.robot, at.chain, k), &target);
        for (i, x) in e.iter().enumerate() {
            res[i] = x.re * w.s[i].sqrt();
            jr[(i, k)] = x.eps * w.s[i].sqrt();
        }
    }
    // √Q η and its Jacobian from the closed-form ∂M/∂q_k.
    if with_dci {
        let (mass, dm) = (at.mass, mass_matrix_derivatives_with(p.robot, at.chain, at.bodies));
        let mean = mass.trace() / n as f64;
        let dmean: Vec<f64> = dm.iter().map(|d| d.trace() / n as f64).collect();
        let mut row = m;
        for i in 0..n {
            for j in i..n {
                let sq = w.q[row - m].sqrt();
                res[row] = sq * if i == j { mass[(i, j)] - mean } else { mass[(i, j)] };
                for k in 0..n {
                    jr[(row, k)] = sq * if i == j { dm[k][(i, j)] - dmean[k] } else { dm[k][(i, j)] };
                }
                row += 1;
            }
        }
    }
    let mut grad = DVector::zeros(2 * n);
    grad.rows_mut(0, n).copy_from(&(jr.transpose() * &res));
    let mut hess = DMatrix::zeros(2 * n, 2 * n);
    hess.view_mut((0, 0), (n, n)).copy_from(&(jr.transpose() * &jr));
    // ½q̇ᵀVq̇, exactly quadratic.
    let mut rate = 0.0;
    for (i, (x, v)) in y.as_slice()[n..].iter().zip(&w.v).enumerate() {
        grad[n + i] = v * x;
        hess[(n + i, n + i)] = *v;
        rate += 0.5 * v * x * x;
    }
    (0.5 * res.norm_squared() + rate, grad, hess)
}

/// φ's Gauss–Newton quadratization: residuals (√W₁ e_f, √W₂ ė_f) over y = (q, q̇).
fn terminal_terms(p: &RrodmProblem, y: &DVector<f64>) -> Quadratic {
    let n2 = y.len();
    let n = n2 / 2;
    let target = p.path.at(p.path.duration);
    let w = &p.weights;
    let m = w.w1.len();
    let mut jr = DMatrix::zeros(2 * m, n2);
    let mut rv = DVector::zeros(2 * m);
    for k in 0..n2 {
        let x = seeded(y.as_slice(), k);
        let c = forward(p.robot, &x[..n]);
        let (e, ed) = super::task::task_rate(p.robot, &c, &x[n..], &target);
        for i in 0..m {
            rv[i] = e[i].re * w.w1[i].sqrt();
            rv[m + i] = ed[i].re * w.w2[i].sqrt();
            jr[(i, k)] = e[i].eps * w.w1[i].sqrt();
            jr[(m + i, k)] = ed[i].eps * w.w2[i].sqrt();
        }
    }
    (0.5 * rv.norm_squared(), jr.transpose() * &rv, jr.transpose() * &jr)
}

/// The derivative over (y, τ) of one RK4 stage k = g(Y, τ) = (q̇, q̈) at a stage point Y (with
/// what [`dynamics`] found there) whose derivative is D = ∂Y/∂(y, τ) (2n × 3n, rows D_q, D_v;
/// `None`: the first stage's D = [I 0]): since ∂q̈/∂(q, q̇) = −M⁻¹∂ID/∂(q, q̇) at q̈ = FD and
/// ∂q̈/∂τ = M⁻¹, ∂k/∂(y, τ) = (D_v; M⁻¹([0 0 I] − W D)) with W = [∂ID/∂q ∂ID/∂q̇], M⁻¹ from the
/// factor: two products (n × 2n by 2n × 3n, n × n by n × 3n), one at the first stage
/// (M⁻¹[−W I]), where the full ∂g/∂y times D is a 2n × 2n product. Against three products at
/// every stage: planar-rrodm's solve 749.0e6 → 742.4e6 instructions (callgrind, one thread;
/// rediestro-rrodm's 6.214e9 before this and the state-cost reuse of [`state_terms_with`],
/// 6.058e9 after both).
fn stage_jacobian(p: &RrodmProblem, y: &DVector<f64>, at: &StagePoint, d: Option<&DMatrix<f64>>) -> DMatrix<f64> {
    let n = p.robot.dof();
    let v = &y.as_slice()[n..];
    let (did_dq, did_dv) =
        crate::dynamics::inverse_dynamics_derivatives_with(p.robot, &at.chain, &at.bodies, v, at.a.as_slice());
    let mut w = DMatrix::zeros(n, 3 * n);
    w.columns_mut(0, n).copy_from(&did_dq);
    w.columns_mut(n, n).copy_from(&did_dv);
    let mut dk = DMatrix::zeros(2 * n, 3 * n);
    let mut rhs = match d {
        None => {
            dk.view_mut((0, n), (n, n)).fill_with_identity();
            w.neg_mut();
            w
        }
        Some(d) => {
            dk.rows_mut(0, n).copy_from(&d.rows(n, n));
            -(w.columns(0, 2 * n) * d)
        }
    };
    for i in 0..n {
        rhs[(i, 2 * n + i)] += 1.0;
    }
    dk.rows_mut(n, n).copy_from(&(at.chol.inverse() * rhs));
    dk
}

/// The Jacobian [A B] over (y, τ) of an RK4 step of a rollout, through every stage.
fn step_jacobian(p: &RrodmProblem, step: &Step, h: f64) -> DMatrix<f64> {
    let n2 = step.end.len();
    let mut dy = DMatrix::zeros(n2, n2 + n2 / 2);
    dy.view_mut((0, 0), (n2, n2)).fill_with_identity();
    let stage = |j: usize, d: Option<&DMatrix<f64>>| stage_jacobian(p, &step.stages[j], &step.points[j], d);
    let d1 = stage(0, None);
    let d2 = stage(1, Some(&(&dy + &d1 * (0.5 * h))));
    let d3 = stage(2, Some(&(&dy + &d2 * (0.5 * h))));
    let d4 = stage(3, Some(&(&dy + &d3 * h)));
    dy + (d1 + d2 * 2.0 + d3 * 2.0 + d4) * (h / 6.0)
}

/// Minimizes the discretized P over the step torques from `tau` (one per step of `times`) by
/// iterative LQR (Li & Todorov 2004; Tassa, Erez & Todorov 2012): a Riccati sweep of the
/// Gauss–Newton quadratization along the current motion gives feedforward and feedback terms,
/// the new motion is rolled out under that feedback (which keeps the rollout of an unstable or
/// chaotic null-space motion near the nominal), with a line search on P and a Levenberg–
/// Marquardt term on the torque Hessian.
pub fn descend(p: &RrodmProblem, times: &[f64], tau: Vec<DVector<f64>>, opts: &DescentOptions) -> Result<Descent> {
    use rayon::prelude::*;
    let n = p.robot.dof();
    let k = tau.len();
    if k + 1 != times.len() || k == 0 {
        return Err(Error::invalid("direct method", format!("{} torques for {} grid times", k, times.len())));
    }
    let mut u = tau;
    let (mut f, mut steps) = objective(p, times, &u)?;
    let mut rho = 1e-6;
    let mut it = 0;
    let r = DMatrix::from_diagonal(&DVector::from_column_slice(&p.weights.r));
    while it < opts.max_iterations {
        let xs: Vec<DVector<f64>> =
            std::iter::once(steps[0].stages[0].clone()).chain(steps.iter().map(|s| s.end.clone())).collect();
        // Linearization and quadratization along the motion, in parallel over the steps.
        let lin: Vec<(DMatrix<f64>, Quadratic)> = (0..k)
            .into_par_iter()
            .map(|i| {
                let s = &steps[i];
                (
                    step_jacobian(p, s, times[i + 1] - times[i]),
                    state_terms_with(p, times[i], &xs[i], &(&s.points[0]).into()),
                )
            })
            .collect();
        let weight = |i: usize| {
            let before = if i > 0 { times[i] - times[i - 1] } else { 0.0 };
            let after = if i < k { times[i + 1] - times[i] } else { 0.0 };
            0.5 * (before + after)
        };
        let (_, vx_f, vxx_f) = terminal_terms(p, &xs[k]);
        let (_, lx_k, lxx_k) = state_terms(p, times[k], &xs[k]);
        // Backward Riccati sweep (feedforward k_i, feedback K_i, expected decrease); raise ρ
        // until every Q_uu is positive definite.
        let sweep = |rho: f64| -> Option<(Series, Vec<DMatrix<f64>>, f64)> {
            let mut vx = vx_f.clone() + &lx_k * weight(k);
            let mut vxx = vxx_f.clone() + &lxx_k * weight(k);
            let (mut ks, mut gains) = (vec![DVector::zeros(n); k], vec![DMatrix::zeros(n, 2 * n); k]);
            let mut expected = 0.0;
            for i in (0..k).rev() {
                let h = times[i + 1] - times[i];
                let (ab, (_, lx, lxx)) = &lin[i];
                // [A B]ᵀ V_xx [A B] and [A B]ᵀ V_x in two products and one matrix–vector
                // product (against five and two, A and B apart: planar-rrodm's solve
                // 742.4e6 → 735.8e6 instructions, callgrind, one thread).
                let abt = ab.transpose();
                let q_all = &abt * (&vxx * ab);
                let q_lin = &abt * &vx;
                let qx = lx * weight(i) + q_lin.rows(0, 2 * n);
                let qu = &r * &u[i] * h + q_lin.rows(2 * n, n);
                let qxx = lxx * weight(i) + q_all.view((0, 0), (2 * n, 2 * n));
                let quu = &r * h + q_all.view((2 * n, 2 * n), (n, n));
                let qux = q_all.view((2 * n, 0), (n, 2 * n)).into_owned();
                let reg = &quu + DMatrix::identity(n, n) * (rho * quu.diagonal().amax().max(1e-300));
                let chol = reg.cholesky()?;
                let kk = -chol.solve(&qu);
                let gg = -chol.solve(&qux);
                let (quu_k, quu_g) = (&quu * &kk, &quu * &gg);
                expected += kk.dot(&qu) + 0.5 * kk.dot(&quu_k);
                let (ggt, quxt) = (gg.transpose(), qux.transpose());
                vx = &qx + &ggt * (quu_k + &qu) + &quxt * &kk;
                vxx = &qxx + &ggt * (quu_g + &qux) + &quxt * &gg;
                vxx = (&vxx + vxx.transpose()) * 0.5;
                ks[i] = kk;
                gains[i] = gg;
            }
            Some((ks, gains, expected))
        };
        let mut swept = None;
        while rho < 1e6 {
            if let Some(s) = sweep(rho) {
                swept = Some(s);
                break;
            }
            rho *= 10.0;
        }
        let Some((ks, gains, expected)) = swept else { break };
        let accepted = line_search(p, times, (&u, &ks, &gains), &xs, f, expected);
        it += 1;
        match accepted {
            Some((trial, ft, st, alpha)) => {
                let decrease = f - ft;
                (u, f, steps) = (trial, ft, st);
                rho = if alpha < 0.25 { rho * 4.0 } else { (rho / 3.0).max(1e-9) };
                if decrease <= opts.relative_decrease * f.abs().max(1e-300) {
                    break;
                }
            }
            None => {
                rho *= 10.0;
                if rho >= 1e6 {
                    break;
                }
            }
        }
    }
    let (adjoints, _) = gradient(p, times, &u, &steps);
    let y0 = DVector::from_iterator(2 * n, p.q0.iter().chain(&p.qd0).copied());
    let states = std::iter::once(y0).chain(steps.iter().map(|s| s.end.clone())).collect();
    Ok(Descent { states, adjoints, torques: u, objective: f, iterations: it })
}

/// The forward rollout of one iLQR iteration under the feedback, τ_i = u_i + α k_i + K_i (y − x_i),
/// with a line search on the feedforward's α from 1, halved until P falls by at least 1e-4 of
/// the decrease the quadratic model predicts (`expected`, negative) or α < 1e-4: the new torques,
/// P, the steps and α; none where no α passes.
#[inline(never)]
fn line_search(
    p: &RrodmProblem,
    times: &[f64],
    (u, ks, gains): (&[DVector<f64>], &[DVector<f64>], &[Gain]),
    xs: &[DVector<f64>],
    f: f64,
    expected: f64,
) -> Option<(Series, f64, Vec<Step>, f64)> {
    let mut alpha = 1.0;
    loop {
        let trial = rollout(p, times, |i, y| &u[i] + &ks[i] * alpha + &gains[i] * (y - &xs[i]));
        if let Ok((ft, st, taus)) = trial {
            let predicted = -(alpha * expected).min(0.0);
            if ft < f && (f - ft) >= 1e-4 * predicted.min(f - ft + 1.0) {
                return Some((taus, ft, st, alpha));
            }
        }
        alpha *= 0.5;
        if alpha < 1e-4 {
            return None;
        }
    }
}

/// Node guesses z = (y, λ) for the TPBVP at every `every`-th grid time of a [`Descent`].
pub fn nodes(d: &Descent, every: usize) -> Vec<DVector<f64>> {
    (0..d.states.len())
        .step_by(every)
        .map(|i| {
            let n2 = d.states[i].len();
            let mut z = DVector::zeros(2 * n2);
            z.rows_mut(0, n2).copy_from(&d.states[i]);
            z.rows_mut(n2, n2).copy_from(&d.adjoints[i]);
            z
        })
        .collect()
}

/// [`nodes`] with λ₂ = −M(q) R τ(t_i) (4.51): τ(t_i) the mean of the torques of the steps on
/// either side of the node (extrapolated linearly at the ends), λ₁ the discrete adjoint's. These
/// costates give back the descent's torques exactly through τ* = −R⁻¹M⁻¹λ₂, which the discrete
/// adjoint does only at the discrete optimum: on a light wrist, whose costates act on the
/// accelerations through M⁻¹R⁻¹M⁻¹, a descent stopped short of it gives adjoint costates that
/// Newton cannot start from (measured on the Kinova Gen3: scaled continuity defects 2.6e4 from
/// the adjoint, 1.3e2 from these).
pub fn torque_nodes(p: &RrodmProblem, d: &Descent, every: usize) -> Vec<DVector<f64>> {
    let n = p.robot.dof();
    let steps = d.torques.len();
    let u = &d.torques;
    let at = |i: usize| -> DVector<f64> {
        if steps == 1 {
            u[0].clone()
        } else if i == 0 {
            &u[0] * 1.5 - &u[1] * 0.5
        } else if i >= steps {
            &u[steps - 1] * 1.5 - &u[steps - 2] * 0.5
        } else {
            (&u[i - 1] + &u[i]) * 0.5
        }
    };
    nodes(d, every)
        .into_iter()
        .enumerate()
        .map(|(j, mut z)| {
            let tau = at(j * every);
            let m = crate::dynamics::mass_matrix(p.robot, &z.as_slice()[..n]);
            let r_tau = DVector::from_iterator(n, tau.iter().zip(&p.weights.r).map(|(x, r)| x * r));
            z.rows_mut(3 * n, n).copy_from(&-(m * r_tau));
            z
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resolve::rrodm::Weights;
    use crate::trajectory::TaskPath;
    use nalgebra::{Matrix3, Vector3};

    /// The RK4 step's Jacobian [A B] that the Riccati sweep uses, against central differences of
    /// the step, on REDIESTRO (gravity, all couplings) at a random state and torque.
    #[test]
    fn the_step_jacobian_is_the_derivative_of_the_rk4_step() {
        let robot = crate::robot::rediestro();
        let q0 = robot.home.clone().unwrap();
        let start = forward(&robot, &q0).tool;
        let path = TaskPath::line(start.pos, start.pos + Vector3::new(0.1, 0.0, 0.0), start.rot, 1.0);
        let weights = Weights::scalar(7, 6, 0.01, 0.02, 2000.0, 1500.0, 1500.0);
        let p = RrodmProblem::new(&robot, &path, weights, &q0, &[0.0; 7]);
        let mut rng = crate::util::SplitMix64::new(9);
        let y = DVector::from_fn(14, |i, _| if i < 7 { q0[i] + 0.3 * rng.normal() } else { rng.normal() });
        let tau = DVector::from_fn(7, |_, _| 10.0 * rng.normal());
        let h = 0.01;
        let jac = step_jacobian(&p, &rk4_step(&p, &y, &tau, h).unwrap(), h);
        let step = |y: &DVector<f64>, tau: &DVector<f64>| rk4_step(&p, y, tau, h).unwrap().end;
        let d = 1e-6;
        for k in 0..21 {
            let (mut yp, mut ym, mut tp, mut tm) = (y.clone(), y.clone(), tau.clone(), tau.clone());
            if k < 14 {
                yp[k] += d;
                ym[k] -= d;
            } else {
                tp[k - 14] += d;
                tm[k - 14] -= d;
            }
            let fd = (step(&yp, &tp) - step(&ym, &tm)) / (2.0 * d);
            let err = (jac.column(k) - &fd).amax();
            assert!(err < 1e-7 * (1.0 + fd.amax()), "column {k}: {err:e}");
        }
    }

    /// The reverse-mode gradient of the discretized P against central differences, on planar3
    /// with every term of P active and random torques.
    #[test]
    fn the_discrete_adjoint_is_the_gradient_of_the_discretized_objective() {
        let robot = crate::robot::planar3();
        let q0 = robot.home.clone().unwrap();
        let start = forward(&robot, &q0).tool;
        let path = TaskPath::line(start.pos, Vector3::new(1.8, 0.1, 0.0), Matrix3::identity(), 1.0);
        let weights = Weights::scalar(3, 2, 0.01, 0.002, 1e4, 1e3, 1e3).with_joint_rate(0.3);
        let p = RrodmProblem::new(&robot, &path, weights, &q0, &[0.3, -0.2, 0.1]);
        let k = 12;
        let times: Vec<f64> = (0..=k).map(|i| i as f64 / k as f64).collect();
        let mut rng = crate::util::SplitMix64::new(5);
        let tau: Vec<DVector<f64>> = (0..k).map(|_| DVector::from_fn(3, |_, _| 20.0 * rng.normal())).collect();
        let (_, steps) = objective(&p, &times, &tau).unwrap();
        let (_, grad) = gradient(&p, &times, &tau, &steps);
        let mut worst: f64 = 0.0;
        for i in 0..k {
            for j in 0..3 {
                let h = 1e-5;
                let mut up = tau.clone();
                up[i][j] += h;
                let mut dn = tau.clone();
                dn[i][j] -= h;
                let fd = (objective(&p, &times, &up).unwrap().0 - objective(&p, &times, &dn).unwrap().0) / (2.0 * h);
                worst = worst.max((fd - grad[i][j]).abs() / (1.0 + fd.abs()));
            }
        }
        assert!(worst < 1e-6, "relative gradient error {worst:e}");
    }
}
