//! RRODM (§4.2.2–4.2.3, SPEC §5): minimize P = φ + ∫ L dt with φ = ½e_fᵀW₁e_f + ½ė_fᵀW₂ė_f and
//! L = μ(q) + ½τᵀRτ + ½eᵀSe (+ ½q̇ᵀVq̇, an optional joint-rate weight beyond the thesis, zero by
//! default) over the dynamics M q̈ + b = τ. Its necessary conditions (Pontryagin,
//! all partials at fixed τ; the errata of (4.52) and (5.14) corrected) form a 4n-dimensional
//! TPBVP in z = (q, q̇, λ₁, λ₂):
//!
//! - q' = q̇,  q̇' = q̈ = M⁻¹(τ* − b),  τ* = −R⁻¹M⁻¹λ₂ (4.51)
//! - λ₁' = −∇μ − J_eᵀSe + [∂ID/∂q]ᵀν,  ν = M⁻¹λ₂, ID = Mq̈ + b at the current q̈
//! - λ₂' = −λ₁ + [∂b/∂q̇]ᵀν − Vq̇
//! - q(t₀) = q₀, q̇(t₀) = q̇₀;  (λ₁, λ₂)(t_f) = ∇_{(q, q̇)} φ (4.53–4.54)
//!
//! The right-hand side's Jacobian is exact: the costate's dynamic terms are the gradient of the
//! power ψ = νᵀID ([`power_gradient`], one sweep), differentiated by dual numbers along each
//! joint angle (frames and world inertias carried along the joint in closed form,
//! [`chain_along`], [`world_inertias_along`]) for ∂ID/∂q, ∂²ψ/∂q² and ∂²ψ/∂q∂q̇; the q̇-derivatives
//! ∂ID/∂q̇ and ∂²ψ/∂q̇² in closed form from ∂M/∂q by the Christoffel symbols
//! ([`velocity_derivatives`]); ∇μ contracted inside the closed form of ∂M/∂q
//! ([`dci_gradient_with`]), its Hessian by the same dual passes; ∂e/∂q and the Hessian of e from
//! the operation point's first and second derivatives in closed form ([`tool_along`],
//! [`tool_along2`]) carried through the task error by dual and hyper-dual numbers.

use super::task::{task_error, task_error_at, task_rate};
use crate::dynamics::{
    inverse_dynamics_at, inverse_dynamics_with, mass_matrix_at, mass_matrix_derivatives_with, mass_matrix_with,
    power_gradient, velocity_derivatives, world_inertias, world_inertias_along,
};
use crate::error::{Error, Result};
use crate::kinematics::{Chain, chain_along, forward, tool_along, tool_along2};
use crate::linalg::Cholesky;
use crate::measures::{DciWeights, dci, dci_gradient_with};
use crate::robot::Robot;
use crate::solver::{Boundary, Rhs};
use crate::spatial::Real;
use crate::trajectory::TaskPath;
use nalgebra::{DMatrix, DVector};
use num_dual::{Dual64, HyperDual64};

/// The weighting matrices of (4.25)–(4.30), all diagonal.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Weights {
    /// Q: n(n+1)/2 entries (DCI).
    pub q: Vec<f64>,
    /// R: n entries (torque).
    pub r: Vec<f64>,
    /// S: m entries (tracking).
    pub s: Vec<f64>,
    /// W₁: m entries (final error).
    pub w1: Vec<f64>,
    /// W₂: m entries (final error rate).
    pub w2: Vec<f64>,
    /// V: n entries (joint rates, ½q̇ᵀVq̇ in L; not in the thesis, zero by default). Where the
    /// task leaves a joint free (the flange in a position task), nothing else in P bounds its
    /// rate, and the optimum can spin a light wrist as a gyroscope (measured on the Panda's
    /// position circle with REDIESTRO's weights: the direct method ends with the flange at
    /// 115 rad/s and P = 6.31, down from 9.07 at an earlier iterate that turned it at 32 rad/s;
    /// the same P with 8× finer integration, so not a discretization artefact).
    pub v: Vec<f64>,
}

impl Weights {
    /// Scalar multiples of identities: Q = q·I, R = r·I, S = s·I, W₁ = w1·I, W₂ = w2·I.
    pub fn scalar(n: usize, m: usize, q: f64, r: f64, s: f64, w1: f64, w2: f64) -> Self {
        Self {
            q: vec![q; n * (n + 1) / 2],
            r: vec![r; n],
            s: vec![s; m],
            w1: vec![w1; m],
            w2: vec![w2; m],
            v: vec![0.0; n],
        }
    }

    /// The same weights with the joint-rate weight V = v·I.
    pub fn with_joint_rate(mut self, v: f64) -> Self {
        self.v = vec![v; self.r.len()];
        self
    }

    /// The same weights with every matrix multiplied by its factor.
    pub fn scaled(&self, q: f64, r: f64, s: f64, w1: f64, w2: f64) -> Self {
        let m = |v: &[f64], k: f64| v.iter().map(|x| x * k).collect();
        Self {
            q: m(&self.q, q),
            r: m(&self.r, r),
            s: m(&self.s, s),
            w1: m(&self.w1, w1),
            w2: m(&self.w2, w2),
            v: self.v.clone(),
        }
    }

    /// Checks sizes and definiteness: R positive definite; Q, S, W₁, W₂, V positive semi-definite.
    pub fn check(&self, n: usize, m: usize) -> Result<()> {
        let bad = |what: &str, reason: String| Err(Error::invalid(format!("weight {what}"), reason));
        for (what, v, len) in [
            ("Q", &self.q, n * (n + 1) / 2),
            ("R", &self.r, n),
            ("S", &self.s, m),
            ("W1", &self.w1, m),
            ("W2", &self.w2, m),
            ("V", &self.v, n),
        ] {
            if v.len() != len {
                return bad(what, format!("needs {len} diagonal entries, got {}", v.len()));
            }
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return bad(what, format!("entry {} is {x}", i + 1));
            }
            let (i, min) =
                v.iter().enumerate().fold((0, f64::INFINITY), |a, (i, x)| if *x < a.1 { (i, *x) } else { a });
            if what == "R" && !(min > 0.0) {
                return bad(what, format!("must be positive definite; entry {} is {min}", i + 1));
            }
            if min < 0.0 {
                return bad(what, format!("must be positive semi-definite; entry {} is {min} (indefinite)", i + 1));
            }
        }
        Ok(())
    }
}

/// The RRODM TPBVP for one robot, path, weights and initial state.
pub struct RrodmProblem<'a> {
    /// The robot.
    pub robot: &'a Robot,
    /// The desired motion.
    pub path: &'a TaskPath,
    /// Weights.
    pub weights: Weights,
    /// q(t₀).
    pub q0: Vec<f64>,
    /// q̇(t₀).
    pub qd0: Vec<f64>,
}

/// Everything at one (t, z): the dynamics, the first derivatives and, on request, the Jacobian.
struct Pieces {
    f: DVector<f64>,
    jac: Option<DMatrix<f64>>,
}

fn seeded_dual(x: &[f64], k: Option<usize>) -> Vec<Dual64> {
    x.iter().enumerate().map(|(i, &v)| Dual64::new(v, if Some(i) == k { 1.0 } else { 0.0 })).collect()
}

fn hyper(x: &[f64], i: Option<usize>, j: Option<usize>) -> Vec<HyperDual64> {
    x.iter()
        .enumerate()
        .map(|(k, &v)| {
            HyperDual64::new(v, if Some(k) == i { 1.0 } else { 0.0 }, if Some(k) == j { 1.0 } else { 0.0 }, 0.0)
        })
        .collect()
}

fn lift<T: Real>(x: &[f64]) -> Vec<T> {
    x.iter().map(|&v| crate::spatial::lift(v)).collect()
}

impl RrodmProblem<'_> {
    fn n(&self) -> usize {
        self.robot.dof()
    }

    fn dci_weights(&self) -> DciWeights {
        DciWeights(Some(self.weights.q.clone()))
    }

    /// The running cost L = μ + ½τᵀRτ + ½eᵀSe + ½q̇ᵀVq̇ at (t, q, q̇, τ).
    pub fn running_cost(&self, t: f64, q: &[f64], qd: &[f64], tau: &[f64]) -> f64 {
        let chain = forward(self.robot, q);
        let mu = dci(&mass_matrix_at(self.robot, &chain), &self.dci_weights());
        let e = task_error(self.robot, &chain, &self.path.at(t));
        let w = &self.weights;
        mu + 0.5 * tau.iter().zip(&w.r).map(|(x, r)| r * x * x).sum::<f64>()
            + 0.5 * e.iter().zip(&w.s).map(|(x, s)| s * x * x).sum::<f64>()
            + 0.5 * qd.iter().zip(&w.v).map(|(x, v)| v * x * x).sum::<f64>()
    }

    /// The terminal cost φ = ½e_fᵀW₁e_f + ½ė_fᵀW₂ė_f at (q, q̇), generic for its derivatives.
    pub fn terminal_cost<T: Real>(&self, q: &[T], qd: &[T]) -> T {
        let chain = forward(self.robot, q);
        let (e, ed) = task_rate(self.robot, &chain, qd, &self.path.at(self.path.duration));
        let w = &self.weights;
        let half = crate::spatial::lift::<T>(0.5);
        let mut phi = T::zero();
        for i in 0..e.len() {
            phi += half * (e[i] * e[i] * crate::spatial::lift(w.w1[i]) + ed[i] * ed[i] * crate::spatial::lift(w.w2[i]));
        }
        phi
    }

    /// τ* = −R⁻¹M⁻¹λ₂ (4.51) at a state–costate z.
    pub fn torque(&self, z: &[f64]) -> Result<Vec<f64>> {
        let n = self.n();
        let m = crate::dynamics::mass_matrix(self.robot, &z[..n]);
        let nu = Cholesky::new(&m, "mass matrix")?.solve(&DVector::from_column_slice(&z[3 * n..]));
        Ok(nu.iter().zip(&self.weights.r).map(|(v, r)| -v / r).collect())
    }

    fn pieces(&self, t: f64, z: &[f64], want_jac: bool) -> Result<Pieces> {
        let n = self.n();
        let (q, v, l1, l2) = (&z[..n], &z[n..2 * n], &z[2 * n..3 * n], &z[3 * n..]);
        let robot = self.robot;
        let target = self.path.at(t);
        let w = &self.weights;
        let chain: Chain<f64> = forward(robot, q);
        let bodies = world_inertias(robot, &chain);
        let m = mass_matrix_with(robot, &chain, &bodies);
        let chol = Cholesky::new(&m, "mass matrix")?;
        let nu = chol.solve(&DVector::from_column_slice(l2));
        let tau: DVector<f64> = DVector::from_iterator(n, nu.iter().zip(&w.r).map(|(x, r)| -x / r));
        let zero = vec![0.0; n];
        let b = inverse_dynamics_with(robot, &chain, &bodies, v, &zero, true);
        let a = chol.solve(&(&tau - &b));
        let e = task_error(robot, &chain, &target);
        let se = DVector::from_iterator(e.len(), e.iter().zip(&w.s).map(|(x, s)| x * s));
        let qw = self.dci_weights();
        // With Q = 0 (S = 0) the DCI (tracking) terms and their derivatives vanish: skip them.
        let with_dci = w.q.iter().any(|x| *x != 0.0);
        let with_tracking = w.s.iter().any(|x| *x != 0.0);
        // The dynamic costate terms [∂ID/∂q]ᵀν, [∂ID/∂q̇]ᵀν in one sweep.
        let power = power_gradient(robot, &chain, &bodies, v, a.as_slice(), nu.as_slice());
        // ∇μ contracted from the closed-form ∂M/∂q; for the Jacobian, every ∂M/∂q_k (∂(Mν)/∂q and
        // the q̇-derivatives below).
        let dm = if want_jac { mass_matrix_derivatives_with(robot, &chain, &bodies) } else { Vec::new() };
        let grad_mu = if with_dci {
            DVector::from_vec(dci_gradient_with(robot, &chain, &bodies, &m, &qw))
        } else {
            DVector::zeros(n)
        };
        // Per joint angle: ∂e/∂q and, for the Jacobian, by one dual chain the q-columns of ∂ID/∂q,
        // of the Hessian of ψ = νᵀID (the power gradient differentiated) and of ∇²μ (the
        // closed-form ∇μ differentiated).
        let mut did_dq = DMatrix::zeros(n, n);
        let mut dm_nu = DMatrix::zeros(n, n);
        let mut t_psi = DMatrix::zeros(2 * n, 2 * n);
        let mut hess_mu = DMatrix::zeros(n, n);
        let mut je = DMatrix::zeros(e.len(), n);
        let (vd, ad, nud): (Vec<Dual64>, Vec<Dual64>, Vec<Dual64>) = (lift(v), lift(a.as_slice()), lift(nu.as_slice()));
        for k in 0..n {
            je.set_column(k, &task_error_at(robot, &tool_along(robot, &chain, k), &target).map(|x| x.eps));
            if !want_jac {
                continue;
            }
            let ck = chain_along(robot, &chain, k);
            dm_nu.set_column(k, &(&dm[k] * &nu));
            let bk = world_inertias_along(robot, &chain, &bodies, k);
            let p = power_gradient(robot, &ck, &bk, &vd, &ad, &nud);
            for i in 0..n {
                did_dq[(i, k)] = p.tau[i].eps;
                t_psi[(i, k)] = p.dq[i].eps;
                t_psi[(n + i, k)] = p.dqd[i].eps;
            }
            if with_dci {
                // M along q_k: its derivative part is ∂M/∂q_k, known in closed form.
                let mk = DMatrix::from_fn(n, n, |i, j| Dual64::new(m[(i, j)], dm[k][(i, j)]));
                let g = dci_gradient_with(robot, &ck, &bk, &mk, &qw);
                for (i, gi) in g.iter().enumerate() {
                    hess_mu[(i, k)] = gi.eps;
                }
            }
        }
        let mut f = DVector::zeros(4 * n);
        f.rows_mut(0, n).copy_from_slice(v);
        f.rows_mut(n, n).copy_from(&a);
        let dl1 = -&grad_mu - je.transpose() * &se + &power.dq;
        let dl2 = -DVector::from_column_slice(l1) + &power.dqd
            - DVector::from_iterator(n, v.iter().zip(&w.v).map(|(x, vw)| x * vw));
        f.rows_mut(2 * n, n).copy_from(&dl1);
        f.rows_mut(3 * n, n).copy_from(&dl2);
        if !want_jac {
            return Ok(Pieces { f, jac: None });
        }
        // The q̇-derivatives in closed form from ∂M/∂q; the mixed block ∂²ψ/∂q∂q̇ is the
        // transpose of what the q-chains above gave.
        let (did_dv, psi_vv) = velocity_derivatives(&dm, v, nu.as_slice());
        for k in 0..n {
            for i in 0..n {
                t_psi[(i, n + k)] = t_psi[(n + k, i)];
                t_psi[(n + i, n + k)] = psi_vv[(i, k)];
            }
        }

        // Second derivatives of e over q: the operation point's, in closed form, through the task
        // error by hyper-dual numbers.
        let mut hess_e = DMatrix::zeros(n, n);
        if with_tracking {
            for i in 0..n {
                for j in i..n {
                    let he: f64 = task_error_at(robot, &tool_along2(robot, &chain, i, j), &target)
                        .iter()
                        .zip(se.iter())
                        .map(|(x, s)| x.eps1eps2 * s)
                        .sum();
                    hess_e[(i, j)] = he;
                    hess_e[(j, i)] = he;
                }
            }
        }
        // ∇²μ symmetric to rounding; symmetrize so the Jacobian keeps the Hamiltonian structure.
        let hess_mu = (&hess_mu + hess_mu.transpose()) * 0.5;
        let hess_e = je.transpose() * DMatrix::from_diagonal(&DVector::from_column_slice(&w.s)) * &je + hess_e;

        let minv = chol.inverse();
        let rinv = DMatrix::from_diagonal(&DVector::from_iterator(n, w.r.iter().map(|r| 1.0 / r)));
        let dnu_dq = -&minv * &dm_nu;
        let dtau_dq = -&rinv * &dnu_dq;
        let da_dq = &minv * (&dtau_dq - &did_dq);
        let da_dv = -&minv * &did_dv;
        let da_dl2 = -&minv * &rinv * &minv;
        let (t_qq, t_qv, t_vv) = (t_psi.view((0, 0), (n, n)), t_psi.view((0, n), (n, n)), t_psi.view((n, n), (n, n)));
        let mut jac = DMatrix::zeros(4 * n, 4 * n);
        jac.view_mut((0, n), (n, n)).copy_from(&DMatrix::identity(n, n));
        jac.view_mut((n, 0), (n, n)).copy_from(&da_dq);
        jac.view_mut((n, n), (n, n)).copy_from(&da_dv);
        jac.view_mut((n, 3 * n), (n, n)).copy_from(&da_dl2);
        let dmt = dm_nu.transpose();
        jac.view_mut((2 * n, 0), (n, n))
            .copy_from(&(-&hess_mu - &hess_e + t_qq + &dmt * &da_dq + did_dq.transpose() * &dnu_dq));
        jac.view_mut((2 * n, n), (n, n)).copy_from(&(t_qv + &dmt * &da_dv));
        jac.view_mut((2 * n, 3 * n), (n, n)).copy_from(&(&dmt * &da_dl2 + did_dq.transpose() * &minv));
        jac.view_mut((3 * n, 0), (n, n)).copy_from(&(t_qv.transpose() + did_dv.transpose() * &dnu_dq));
        jac.view_mut((3 * n, n), (n, n)).copy_from(&(t_vv - DMatrix::from_diagonal(&DVector::from_column_slice(&w.v))));
        jac.view_mut((3 * n, 2 * n), (n, n)).copy_from(&(-DMatrix::identity(n, n)));
        jac.view_mut((3 * n, 3 * n), (n, n)).copy_from(&(did_dv.transpose() * &minv));
        Ok(Pieces { f, jac: Some(jac) })
    }
}

impl Rhs for RrodmProblem<'_> {
    fn dim(&self) -> usize {
        4 * self.n()
    }

    fn f(&self, t: f64, z: &DVector<f64>) -> Result<DVector<f64>> {
        Ok(self.pieces(t, z.as_slice(), false)?.f)
    }

    fn f_jac(&self, t: f64, z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
        let p = self.pieces(t, z.as_slice(), true)?;
        Ok((p.f, p.jac.expect("jacobian")))
    }
}

impl Boundary for RrodmProblem<'_> {
    fn initial(&self, z0: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
        let n = self.n();
        let mut r = DVector::zeros(2 * n);
        let mut j = DMatrix::zeros(2 * n, 4 * n);
        for i in 0..n {
            r[i] = z0[i] - self.q0[i];
            r[n + i] = z0[n + i] - self.qd0[i];
            j[(i, i)] = 1.0;
            j[(n + i, n + i)] = 1.0;
        }
        Ok((r, j))
    }

    fn terminal(&self, zf: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
        // λ(t_f) = ∇φ(y(t_f)): the gradient and Hessian of φ over y = (q, q̇) by hyper-duals.
        let n = self.n();
        let y = &zf.as_slice()[..2 * n];
        let mut grad = DVector::zeros(2 * n);
        let mut hess = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..2 * n {
            for j in i..2 * n {
                let h = hyper(y, Some(i), Some(j));
                let phi = self.terminal_cost(&h[..n], &h[n..]);
                hess[(i, j)] = phi.eps1eps2;
                hess[(j, i)] = phi.eps1eps2;
                if j == i {
                    grad[i] = phi.eps1;
                }
            }
        }
        let mut r = DVector::zeros(2 * n);
        let mut jac = DMatrix::zeros(2 * n, 4 * n);
        for i in 0..2 * n {
            r[i] = zf[2 * n + i] - grad[i];
            jac[(i, 2 * n + i)] = 1.0;
            for j in 0..2 * n {
                jac[(i, j)] = -hess[(i, j)];
            }
        }
        Ok((r, jac))
    }
}

/// The kinematic motion the default initial guess is built on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SeedKind {
    /// The pseudoinverse from q₀ along the path (drift-corrected).
    Pinv,
    /// RROKM (M3) along the path from the M3 optimum nearest q₀.
    Rrokm,
}

/// Options of [`rrodm`].
#[derive(Clone, Debug)]
pub struct RrodmOptions {
    /// The weights.
    pub weights: Weights,
    /// Number of shooting segments K (nodes at K + 1 equally spaced times).
    pub segments: usize,
    /// Newton and integrator settings.
    pub shooting: crate::solver::ShootingOptions,
    /// The kinematic motion of the default guess.
    pub seed: SeedKind,
    /// If Newton fails from the seed, continue in Q from these multipliers of the DCI weight
    /// (each solution seeds the next) down to the requested Q.
    pub continuation: Vec<f64>,
    /// If that fails too, solve with S multiplied by each of these in turn (tighter tracking
    /// brings the optimal motion towards the kinematic guess) and follow the weights back to the
    /// requested S by [`weight_homotopy`].
    pub tracking_continuation: Vec<f64>,
    /// q̇(t₀) (default: at rest).
    pub initial_velocity: Option<Vec<f64>>,
    /// The direct method that builds the first guess.
    pub descent: super::direct::DescentOptions,
    /// After convergence, solve again with this many RK4 steps per segment from the converged
    /// nodes (a few Newton iterations) when it exceeds `shooting.substeps`: the accuracy of a fine
    /// integrator for the price of a coarse one's iterations.
    pub refine_substeps: usize,
    /// Where the returned solution is a saddle (a conjugate point), leave it along its direction
    /// of negative curvature ([`escape_saddle`]) and return the minimum reached, if any.
    pub escape_saddles: bool,
}

/// The result of [`rrodm`].
#[derive(Clone, Debug)]
pub struct RrodmRun {
    /// The converged TPBVP solution.
    pub solution: crate::solver::ShootingSolution,
    /// The node times.
    pub times: Vec<f64>,
    /// Continuation steps that were needed: (step, Newton iterations), e.g. ("Q × 0.01", 9) or
    /// ("S × 10", 15), ending with the target's; empty if none.
    pub continuation: Vec<(String, usize)>,
    /// Seconds spent building the seed.
    pub seed_seconds: f64,
    /// Newton iterations over all continuation steps.
    pub total_iterations: usize,
    /// Refinement: (substeps, Newton iterations, largest change of any node value).
    pub refinement: Option<(usize, usize, f64)>,
    /// The Newton report of the coarse solve (before refinement); `solution.report` is the last.
    pub coarse_report: crate::solver::ShootingReport,
    /// Which initial guess the solution came from.
    pub guess: String,
    /// Guesses tried before it (label, outcome).
    pub tried: Vec<(String, String)>,
    /// Iterations of the direct method ([`super::direct::descend`]) that built the guess (0: none).
    pub descent_iterations: usize,
    /// RK4 steps per segment of `solution` (before any refinement).
    pub substeps: usize,
    /// The discretization chosen for the problem, when the direct method ran.
    pub grid: Option<Grid>,
    /// The Jacobi test of the second variation at `solution.nodes` on `substeps` RK4 steps per
    /// segment, where it was run (cleared by anything that moves the nodes).
    pub certificate: Option<crate::solver::Certificate>,
    /// Seconds spent on that test.
    pub certificate_seconds: f64,
}

/// The multiple-shooting grid chosen by [`adapted_grid`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Grid {
    /// Segments.
    pub segments: usize,
    /// RK4 steps per segment.
    pub substeps: usize,
    /// The largest real part of an eigenvalue of ∂f/∂z along the guess (1/s): the rate of the
    /// fastest growing mode of the state–costate system.
    pub growth_rate: f64,
    /// The largest eigenvalue modulus (1/s), which sets the RK4 step.
    pub spectral_radius: f64,
    /// RK4 steps per segment of the refinement (see [`RrodmOptions::refine_substeps`]).
    pub refine_substeps: usize,
}

/// The largest growth e^{(max Re λ)·h} of a mode over one segment that [`adapted_grid`] allows.
pub const MAX_SEGMENT_GROWTH_EXPONENT: f64 = 6.0;
/// The largest |λ|·h over one RK4 step that [`adapted_grid`] allows.
pub const MAX_STEP_EXPONENT: f64 = 0.6;
/// The largest |λ|·h over one RK4 step of the refinement: ten times finer, which brings the
/// motion within ~1e-6 rad of its continuous dynamics (measured on REDIESTRO, |λ| ≈ 55/s, where
/// 30 steps per 1/30 s segment, |λ|h = 0.06, do).
pub const MAX_REFINE_STEP_EXPONENT: f64 = 0.06;
/// The most segments [`adapted_grid`] chooses before calling the problem too stiff.
pub const MAX_SEGMENTS: usize = 400;

/// The classic multiple-shooting rule (Stoer & Bulirsch §7.3.5; Bock & Plitt 1984): segments
/// short enough that no mode of the linearized state–costate system grows by more than
/// e^6 ≈ 400 over one (so the Newton matrix stays well conditioned and its linear model
/// holds), and RK4 steps with |λ|h ≤ 0.6 for every eigenvalue λ of ∂f/∂z (well inside RK4's
/// stability region, accurate to ~1e-4 per step on the fastest mode), refined after convergence
/// to |λ|h ≤ 0.06 (see [`MAX_REFINE_STEP_EXPONENT`]). The eigenvalues are those
/// of ∂f/∂z at the node guesses. Never coarser than the scenario's grid. A problem whose fastest
/// mode needs more than [`MAX_SEGMENTS`] segments is too stiff: the error names R, the weight
/// that sets the costates' gain on the accelerations (−M⁻¹R⁻¹M⁻¹), and the factor by which
/// raising it would bring the grid within the limit (the rate scales as R^(−1/4)).
pub fn adapted_grid(
    problem: &RrodmProblem,
    times: &[f64],
    nodes: &[DVector<f64>],
    segments: usize,
    substeps: usize,
) -> Result<Grid> {
    let duration = times[times.len() - 1] - times[0];
    let (mut growth, mut radius) = (0.0f64, 0.0f64);
    for (t, z) in times.iter().zip(nodes) {
        let (_, j) = problem.f_jac(*t, z)?;
        for e in j.complex_eigenvalues().iter() {
            growth = growth.max(e.re);
            radius = radius.max(e.norm());
        }
    }
    // A motion with modes beyond 1e6/s is a guess gone astray, not a property of the weights.
    if !(growth.is_finite() && radius.is_finite() && radius < 1e6) {
        return Err(Error::invalid(
            "multiple-shooting grid",
            format!("the guess is unusable (∂f/∂z has an eigenvalue of modulus {radius:e}/s)"),
        ));
    }
    let need = (growth * duration / MAX_SEGMENT_GROWTH_EXPONENT).ceil() as usize;
    if need > MAX_SEGMENTS {
        let factor = (need as f64 / MAX_SEGMENTS as f64).powi(4);
        return Err(Error::TooStiff {
            growth_rate: growth,
            segments_needed: need,
            max_segments: MAX_SEGMENTS,
            r_factor: factor,
        });
    }
    let segments = segments.max(need);
    let h = duration / segments as f64;
    let substeps = substeps.max((radius * h / MAX_STEP_EXPONENT).ceil() as usize);
    let refine_substeps = (radius * h / MAX_REFINE_STEP_EXPONENT).ceil() as usize;
    Ok(Grid { segments, substeps, growth_rate: growth, spectral_radius: radius, refine_substeps })
}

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
            let opts = super::local::LocalOptions::default();
            super::local::local(robot, path, fine, q0, &opts)?.q
        }
        SeedKind::Rrokm => {
            let opts = super::rrokm::RrokmOptions::default();
            let (start, _) = super::rrokm::solve_sample(robot, &path.at(0.0), q0, None, &opts, 0)?;
            let motion = super::rrokm::rrokm(robot, path, fine, &start, &opts)?;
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
    let fine = fine_grid(path, times, substeps);
    let qs = kinematic_motion(robot, path, q0, seed, &fine)?;
    guess_from_motion(robot, weights, &qs, fine[1] - fine[0], substeps)
}

/// A joint rate (rad/s) far beyond common arms' ratings (the Panda's: 2.175–2.61 rad/s): a
/// direct method's motion that reaches it spins a joint the task leaves free, and the failure
/// message suggests a joint-rate weight.
const SPIN_RATE: f64 = 10.0;

/// ω·t_f of the feedback that tracks the kinematic motion in the descent's first rollout
/// ([`tracking_torques`](super::direct::tracking_torques)).
const TRACKING_BANDWIDTH: f64 = 20.0;

/// The RK4 grid of `substeps` steps in each interval of `times` (uniform over the path).
fn fine_grid(path: &TaskPath, times: &[f64], substeps: usize) -> Vec<f64> {
    let k = times.len() - 1;
    (0..=k * substeps).map(|i| path.duration * i as f64 / (k * substeps) as f64).collect()
}

/// A guess from the direct method ([`super::direct::descend`]): the torques of a kinematic
/// motion `qs` ([`kinematic_motion`] on the RK4 grid of `times` with `substeps` steps per
/// interval; inverse dynamics at the midpoint of every step, with feedback that keeps the
/// rollout on the motion) lowered by iterative LQR on the discretized P
/// ([`descend`](super::direct::descend)); the states and discrete costates at the nodes.
#[allow(clippy::too_many_arguments)]
pub fn descent_guess(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    weights: &Weights,
    qs: &[Vec<f64>],
    times: &[f64],
    substeps: usize,
    opts: &super::direct::DescentOptions,
) -> Result<(Vec<DVector<f64>>, super::direct::Descent)> {
    let fine = fine_grid(path, times, substeps);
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
    let p = RrodmProblem { robot, path, weights: weights.clone(), q0: q0.to_vec(), qd0: qd0.to_vec() };
    // The descent starts from the kinematic motion tracked under feedback with a time constant
    // of 1/20 of the motion: the open-loop rollout of its torques can drift without bound
    // (measured on the Panda's 2 s circle: 106 rad/s and P = 3.9e6 from a motion that tracks the
    // circle at P = 10.4 under feedback).
    let start = super::direct::tracking_torques(&p, &fine, (&q, &v), &mid, TRACKING_BANDWIDTH / path.duration)?;
    let d = super::direct::descend(&p, &fine, start, opts)?;
    Ok((super::direct::nodes(&d, substeps), d))
}

/// [`descent_guess`] again on a finer grid (`segments` × `substeps` steps), from the torques of
/// a descent `d` on another grid (each new step takes the torque of the old step it starts in).
pub fn refine_descent(
    problem: &RrodmProblem,
    d: &super::direct::Descent,
    segments: usize,
    substeps: usize,
    opts: &super::direct::DescentOptions,
) -> Result<(Vec<DVector<f64>>, super::direct::Descent)> {
    let duration = problem.path.duration;
    let steps = segments * substeps;
    let fine: Vec<f64> = (0..=steps).map(|i| duration * i as f64 / steps as f64).collect();
    let old = d.torques.len();
    let tau = (0..steps)
        .map(|i| d.torques[(((i as f64 + 0.5) / steps as f64 * old as f64) as usize).min(old - 1)].clone())
        .collect();
    let d = super::direct::descend(problem, &fine, tau, opts)?;
    Ok((super::direct::nodes(&d, substeps), d))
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
    let mut dv = Vec::with_capacity(q.len());
    for i in 0..q.len() {
        let chain = forward(robot, q[i].as_slice());
        let m = mass_matrix_at(robot, &chain);
        let tau = inverse_dynamics_at(robot, &chain, v[i].as_slice(), a[i].as_slice(), true);
        let rtau = DVector::from_iterator(n, tau.iter().zip(&weights.r).map(|(t, r)| t * r));
        l2.push(-(&m * rtau));
        // [∂b/∂q̇]ᵀ M⁻¹ λ₂.
        let nu = Cholesky::new(&m, "mass matrix")?.solve(&l2[i]);
        let chain_d: Chain<Dual64> = forward(robot, &lift::<Dual64>(q[i].as_slice()));
        let ad: Vec<Dual64> = lift(a[i].as_slice());
        let mut g = DVector::zeros(n);
        for j in 0..n {
            let col =
                inverse_dynamics_at(robot, &chain_d, &seeded_dual(v[i].as_slice(), Some(j)), &ad, true).map(|x| x.eps);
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
            z.rows_mut(2 * n, n).copy_from(&(-&dl2[i] + &dv[i]));
            z.rows_mut(3 * n, n).copy_from(&l2[i]);
            z
        })
        .collect())
}

/// Solves RRODM: Newton from the kinematic guess, and if that fails, continuation in Q, then in S
/// (see `solve_coarse`).
pub fn rrodm(robot: &Robot, path: &TaskPath, q0: &[f64], qd0: &[f64], opts: &RrodmOptions) -> Result<RrodmRun> {
    rrodm_with(robot, path, q0, qd0, opts, &[], 1, true)
}

/// A labelled node guess for the TPBVP (the nodes z = (y, λ) at the shooting times).
pub type Guess = (String, Vec<DVector<f64>>);

/// [`rrodm`] from given node guesses first (labelled and ranked; e.g. a solved neighbour in a
/// weight sweep, or GPU seeds): they are tried in order by Newton alone until `accept` have
/// converged, and the converged solution with the lowest P wins; if none converges, the
/// kinematic guess with continuation follows (when `fallback`; else an error).
#[allow(clippy::too_many_arguments)]
pub fn rrodm_with(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    opts: &RrodmOptions,
    guesses: &[Guess],
    accept: usize,
    fallback: bool,
) -> Result<RrodmRun> {
    let times: Vec<f64> = (0..=opts.segments).map(|i| path.duration * i as f64 / opts.segments.max(1) as f64).collect();
    let problem = RrodmProblem { robot, path, weights: opts.weights.clone(), q0: q0.to_vec(), qd0: qd0.to_vec() };
    let mut best: Option<(f64, RrodmRun)> = None;
    let mut tried = Vec::new();
    if !guesses.is_empty() {
        opts.weights.check(robot.dof(), robot.task_dim())?;
    }
    let mut converged = 0;
    for (label, g) in guesses {
        if converged >= accept.max(1) {
            break;
        }
        match crate::solver::shoot(&problem, &problem, &times, g.clone(), &opts.shooting) {
            Ok(sol) => {
                let p = problem.metrics(&problem.samples(&sol.trajectory)?).objective;
                converged += 1;
                tried.push((label.clone(), format!("converged in {} iterations, P = {p:.6}", sol.report.iterations)));
                if best.as_ref().is_none_or(|b| p < b.0) {
                    let total_iterations = sol.report.iterations;
                    let run = RrodmRun {
                        coarse_report: sol.report.clone(),
                        solution: sol,
                        times: times.clone(),
                        continuation: Vec::new(),
                        seed_seconds: 0.0,
                        total_iterations,
                        refinement: None,
                        guess: label.clone(),
                        tried: Vec::new(),
                        descent_iterations: 0,
                        substeps: opts.shooting.substeps,
                        grid: None,
                        certificate: None,
                        certificate_seconds: 0.0,
                    };
                    best = Some((p, run));
                }
            }
            Err(e) => tried.push((label.clone(), format!("failed: {e}"))),
        }
    }
    if best.is_none() && !guesses.is_empty() && !opts.tracking_continuation.is_empty() {
        // Tighter tracking from the best-ranked guess, then back along the weights.
        match tracking_continuation(robot, path, q0, qd0, opts, &times, guesses[0].1.clone()) {
            Ok((solution, steps, m)) => {
                let total_iterations = steps.iter().map(|s| s.1).sum();
                let p = problem.metrics(&problem.samples(&solution.trajectory)?).objective;
                best = Some((
                    p,
                    RrodmRun {
                        coarse_report: solution.report.clone(),
                        solution,
                        times: times.clone(),
                        continuation: steps,
                        seed_seconds: 0.0,
                        total_iterations,
                        refinement: None,
                        guess: format!("{} with continuation in S from × {m}", guesses[0].0),
                        tried: Vec::new(),
                        descent_iterations: 0,
                        substeps: opts.shooting.substeps,
                        grid: None,
                        certificate: None,
                        certificate_seconds: 0.0,
                    },
                ));
            }
            Err(e) => tried.push((format!("{} with continuation in S", guesses[0].0), format!("failed: {e}"))),
        }
    }
    let mut run = match best {
        Some((_, run)) => run,
        None if fallback => solve_coarse(robot, path, q0, qd0, opts)?,
        None => {
            return Err(Error::NotConverged {
                solver: "multiple-shooting Newton".into(),
                iterations: 0,
                residual: f64::NAN,
                tolerance: opts.shooting.tolerance,
                context: format!(
                    " from any of {} guesses: {}",
                    tried.len(),
                    tried.iter().map(|(l, o)| format!("{l}: {o}")).collect::<Vec<_>>().join("; ")
                ),
            });
        }
    };
    tried.append(&mut run.tried);
    run.tried = tried;
    refine(robot, path, q0, qd0, opts, &mut run)?;
    Ok(run)
}

/// The refinement of a converged run: the chord method ([`refine_chord`](crate::solver::refine_chord),
/// the run's Newton matrix with the finer integrator's residual) from its nodes with
/// `opts.refine_substeps` RK4 steps per segment, or the grid's ([`Grid::refine_substeps`]) where
/// more, when that exceeds the run's.
pub fn refine(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    opts: &RrodmOptions,
    run: &mut RrodmRun,
) -> Result<()> {
    let target = run.grid.map_or(opts.refine_substeps, |g| g.refine_substeps.max(opts.refine_substeps));
    if target <= run.substeps || run.refinement.is_some() {
        return Ok(());
    }
    let p = RrodmProblem { robot, path, weights: opts.weights.clone(), q0: q0.to_vec(), qd0: qd0.to_vec() };
    let o = crate::solver::ShootingOptions { substeps: target, ..opts.shooting.clone() };
    let fine = crate::solver::refine_chord(
        &p,
        &p,
        &run.times,
        run.solution.nodes.clone(),
        run.solution.newton.as_ref(),
        &o,
        run.substeps,
    )?;
    let change = fine.nodes.iter().zip(&run.solution.nodes).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
    run.total_iterations += fine.report.iterations;
    run.refinement = Some((target, fine.report.iterations, change));
    run.certificate = None;
    let mut report = fine.report.clone();
    report.seconds += run.solution.report.seconds;
    run.solution = crate::solver::ShootingSolution { report, ..fine };
    Ok(())
}

/// A run for `to` by [`weight_homotopy`] from a solution (`nodes` at `times`) for the weights
/// `from`; `label` names where the nodes came from.
#[allow(clippy::too_many_arguments)]
pub fn continue_in_weights(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    times: Vec<f64>,
    shooting: &crate::solver::ShootingOptions,
    from: &Weights,
    to: &Weights,
    nodes: Vec<DVector<f64>>,
    label: &str,
) -> Result<RrodmRun> {
    let (solution, steps) = weight_homotopy(robot, path, q0, qd0, &times, shooting, from, to, nodes, HALVINGS)?;
    let total_iterations = steps.iter().map(|x| x.1).sum();
    let guess = if steps.len() > 1 { format!("{label} in {} weight steps", steps.len()) } else { label.to_string() };
    Ok(RrodmRun {
        coarse_report: solution.report.clone(),
        solution,
        times,
        continuation: steps,
        seed_seconds: 0.0,
        total_iterations,
        refinement: None,
        guess,
        tried: Vec::new(),
        descent_iterations: 0,
        substeps: shooting.substeps,
        grid: None,
        certificate: None,
        certificate_seconds: 0.0,
    })
}

/// Weights a fraction `t` of the way from `a` to `b`: geometric in every entry (linear where an
/// entry is 0 at either end).
pub fn weights_between(a: &Weights, b: &Weights, t: f64) -> Weights {
    let mix = |x: &[f64], y: &[f64]| -> Vec<f64> {
        x.iter()
            .zip(y)
            .map(|(&u, &v)| if u > 0.0 && v > 0.0 { u.powf(1.0 - t) * v.powf(t) } else { u + t * (v - u) })
            .collect()
    };
    Weights {
        q: mix(&a.q, &b.q),
        r: mix(&a.r, &b.r),
        s: mix(&a.s, &b.s),
        w1: mix(&a.w1, &b.w1),
        w2: mix(&a.w2, &b.w2),
        v: mix(&a.v, &b.v),
    }
}

/// Continuation in the weights: Newton from `nodes`, a solution at weights `from`, to the
/// solution at `to` along [`weights_between`], in one step or, where Newton fails, in steps
/// halved (at most `halvings` times; a step that converges lets the next one double). Returns
/// the solution and the steps taken (fraction of the way, Newton iterations).
#[allow(clippy::too_many_arguments)]
pub fn weight_homotopy(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    times: &[f64],
    shooting: &crate::solver::ShootingOptions,
    from: &Weights,
    to: &Weights,
    nodes: Vec<DVector<f64>>,
    halvings: u32,
) -> Result<(crate::solver::ShootingSolution, Vec<(String, usize)>)> {
    let (mut t, mut h) = (0.0f64, 1.0f64);
    let mut cur = nodes;
    let mut steps = Vec::new();
    let mut last = None;
    while t < 1.0 {
        let next = (t + h).min(1.0);
        let w = if next >= 1.0 { to.clone() } else { weights_between(from, to, next) };
        let p = RrodmProblem { robot, path, weights: w, q0: q0.to_vec(), qd0: qd0.to_vec() };
        match crate::solver::shoot(&p, &p, times, cur.clone(), shooting) {
            Ok(sol) => {
                steps.push((
                    if next >= 1.0 { "target".to_string() } else { format!("{next:.3} of the way") },
                    sol.report.iterations,
                ));
                cur = sol.nodes.clone();
                last = Some(sol);
                t = next;
                h *= 2.0;
            }
            Err(e) if h <= 0.5f64.powi(halvings as i32) => {
                return Err(e.with_context(format!("; in weight continuation at {next:.3} of the way, step {h}")));
            }
            Err(_) => h /= 2.0,
        }
    }
    Ok((last.ok_or_else(|| Error::invalid("weight continuation", "no step"))?, steps))
}

/// The most halvings of a continuation step in the weights.
pub const HALVINGS: u32 = 3;

/// Continuation in S from `guess`: Newton at S × m for each m of `opts.tracking_continuation`
/// until one converges, then [`weight_homotopy`] back to the requested weights. Returns the
/// solution, the steps and the m that worked.
/// A solve by continuation: the solution, its steps (label, Newton iterations) and the last multiplier.
type Continued = (crate::solver::ShootingSolution, Vec<(String, usize)>, f64);

fn tracking_continuation(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    opts: &RrodmOptions,
    times: &[f64],
    guess: Vec<DVector<f64>>,
) -> Result<Continued> {
    let mut last = Error::invalid("continuation in S", "no multipliers given");
    for &m in &opts.tracking_continuation {
        let w = Weights { s: opts.weights.s.iter().map(|x| x * m).collect(), ..opts.weights.clone() };
        let p = RrodmProblem { robot, path, weights: w.clone(), q0: q0.to_vec(), qd0: qd0.to_vec() };
        match crate::solver::shoot(&p, &p, times, guess.clone(), &opts.shooting) {
            Ok(sol) => {
                let first = (format!("S × {m}"), sol.report.iterations);
                match weight_homotopy(
                    robot,
                    path,
                    q0,
                    qd0,
                    times,
                    &opts.shooting,
                    &w,
                    &opts.weights,
                    sol.nodes,
                    HALVINGS,
                ) {
                    Ok((sol, mut steps)) => {
                        steps.insert(0, first);
                        return Ok((sol, steps, m));
                    }
                    Err(e) => last = e,
                }
            }
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// A converged run, its certificate and P.
struct Candidate {
    run: RrodmRun,
    certified: bool,
    objective: f64,
}

impl Candidate {
    /// The run refined ([`refine`]), then certified at the nodes it returns.
    fn of(problem: &RrodmProblem, opts: &RrodmOptions, mut run: RrodmRun) -> Result<Self> {
        refine(problem.robot, problem.path, &problem.q0, &problem.qd0, opts, &mut run)?;
        let t = std::time::Instant::now();
        let certificate =
            crate::solver::conjugate_point_test(problem, problem, &run.times, &run.solution.nodes, run.substeps)?;
        run.certificate = Some(certificate);
        run.certificate_seconds = t.elapsed().as_secs_f64();
        let certified = matches!(certificate, crate::solver::Certificate::LocalMinimum { .. });
        let objective = problem.metrics(&problem.samples(&run.solution.trajectory)?).objective;
        Ok(Self { run, certified, objective })
    }

    /// Certified before not, then the lower P.
    fn better_than(&self, other: &Candidate) -> bool {
        (self.certified, -self.objective) > (other.certified, -other.objective)
    }
}

/// The relative decrease of P per iteration at which the direct method first hands over to
/// Newton, before it goes on to [`DescentOptions::relative_decrease`](super::direct::DescentOptions):
/// the descent's tail converges linearly (P's decrease shrinks ≈ 0.4× per iteration on
/// planar-rrodm) where Newton converges quadratically. Measured at f61026a (callgrind,
/// instructions of the whole `dexplore rrodm` command, one thread, hand-over at 1e-10 (none) /
/// 1e-6 / 1e-7 / 1e-8):
/// planar-rrodm 2.040 / 1.852 / 1.709 / 1.843 e9 (19 iLQR + 3 Newton iterations without,
/// 11 + 4 at 1e-7), its Q = 0 run 1.485 / 1.382 / 1.401 / 1.401 e9, rediestro-rrodm
/// 10.94 / 11.88 / 10.34 / 10.61 e9, each with the same P and a certified minimum.
pub const HANDOFF_DECREASE: f64 = 1e-7;

/// Newton iterations of the early attempt at [`HANDOFF_DECREASE`]: from a guess in its basin
/// Newton converges in under 10 (2–4 on the built-in runs); where it does not, the descent goes on.
const HANDOFF_ITERATIONS: usize = 12;

/// How much higher than the descent's discretized P the early attempt's P may be (quadrature and
/// integrator differences are ≈ 1e-5 relative on the built-in grids); above it the attempt is
/// taken to have found another stationary point.
const HANDOFF_OBJECTIVE: f64 = 1e-3;

/// The default solve: the direct method ([`descent_guess`]) from the configured seed's kinematic
/// motion and Newton from its states and discrete costates; where that gives no certified
/// minimum, the same from the other seed's motion; where neither does, the older chain
/// ([`solve_chain`]: Newton from the kinematic guess, continuation in Q, then in S). Of all
/// that converged, the certified solution with the lowest P is returned, else the lowest P.
fn solve_coarse(robot: &Robot, path: &TaskPath, q0: &[f64], qd0: &[f64], opts: &RrodmOptions) -> Result<RrodmRun> {
    let (n, m) = (robot.dof(), robot.task_dim());
    opts.weights.check(n, m)?;
    robot.check_q("initial configuration", q0)?;
    robot.check_q("initial velocity", qd0)?;
    if opts.segments < 1 {
        return Err(Error::invalid(
            "shooting nodes",
            format!("need at least 2 nodes (1 segment), got {}", opts.segments + 1),
        ));
    }
    let times: Vec<f64> = (0..=opts.segments).map(|i| path.duration * i as f64 / opts.segments as f64).collect();
    let problem = RrodmProblem { robot, path, weights: opts.weights.clone(), q0: q0.to_vec(), qd0: qd0.to_vec() };
    // Weights too stiff for any grid within the limits, told before any solve: the fastest mode
    // along the pseudoinverse guess (the eigenvalues depend on the state far more than on the
    // costates).
    let fine = fine_grid(path, &times, opts.shooting.substeps);
    let pinv_motion = kinematic_motion(robot, path, q0, SeedKind::Pinv, &fine)?;
    let kinematic = guess_from_motion(robot, &opts.weights, &pinv_motion, fine[1] - fine[0], opts.shooting.substeps)?;
    if let Err(e) = adapted_grid(&problem, &times, &kinematic, opts.segments, opts.shooting.substeps)
        && matches!(e, Error::TooStiff { .. })
    {
        return Err(e);
    }
    let other = if opts.seed == SeedKind::Rrokm { SeedKind::Pinv } else { SeedKind::Rrokm };
    let mut best: Option<Candidate> = None;
    let mut tried = Vec::new();
    let mut spent = 0.0;
    // The closest any attempt came (its final scaled residual) and the fastest mode seen.
    let mut closest = f64::INFINITY;
    let mut rate: Option<f64> = None;
    // The fastest joint of any descent's motion: (joint, rad/s).
    let mut spin: Option<(usize, f64)> = None;
    let mut note = |e: &Error| {
        if let Error::NotConverged { residual, .. } = e
            && residual.is_finite()
        {
            closest = closest.min(*residual);
        }
    };
    for seed in [opts.seed, other] {
        if best.as_ref().is_some_and(|b| b.certified) {
            break;
        }
        let label = format!("direct (iLQR) from the {} motion", format!("{seed:?}").to_lowercase());
        let t = std::time::Instant::now();
        // The pseudoinverse motion is the one the stiffness check above computed.
        let motion = if seed == SeedKind::Pinv {
            Ok(pinv_motion.clone())
        } else {
            kinematic_motion(robot, path, q0, seed, &fine)
        };
        // Newton from a descent's nodes on the grid its motion needs: the certified candidate.
        let finish = |nodes: Vec<DVector<f64>>,
                      d: super::direct::Descent,
                      shooting: &crate::solver::ShootingOptions,
                      handoff: Option<f64>,
                      rate: &mut Option<f64>|
         -> Result<Candidate> {
            // The grid the problem needs, from the eigenvalues along the descent's motion.
            let grid = adapted_grid(&problem, &times, &nodes, opts.segments, opts.shooting.substeps)?;
            *rate = Some(grid.growth_rate);
            let descent = super::direct::DescentOptions {
                relative_decrease: handoff.unwrap_or(opts.descent.relative_decrease),
                ..opts.descent.clone()
            };
            let (times, nodes, d) = if (grid.segments, grid.substeps) == (opts.segments, opts.shooting.substeps) {
                (times.clone(), nodes, d)
            } else {
                let (nodes, d2) = refine_descent(&problem, &d, grid.segments, grid.substeps, &descent)?;
                let t: Vec<f64> =
                    (0..=grid.segments).map(|i| path.duration * i as f64 / grid.segments as f64).collect();
                (t, nodes, super::direct::Descent { iterations: d.iterations + d2.iterations, ..d2 })
            };
            let seconds = t.elapsed().as_secs_f64();
            let shooting = crate::solver::ShootingOptions { substeps: grid.substeps, ..shooting.clone() };
            let (solution, costates) = match handoff {
                // The early attempt: one Newton run from the adjoint costates, its iterations
                // capped (from the torques' it fails as well where these do, measured on the
                // Kinova Gen3's pose line: 12 iterations to a residual of 1.3e2).
                Some(_) => (crate::solver::shoot(&problem, &problem, &times, nodes, &shooting)?, "adjoint costates"),
                None => newton_from_descent(&problem, &times, &d, nodes, shooting.substeps, |g| {
                    shoot_either(&problem, &times, g, &shooting)
                })?,
            };
            let stop = handoff.map_or(String::new(), |r| format!(" (to a relative decrease of {r:.0e})"));
            let run = RrodmRun {
                coarse_report: solution.report.clone(),
                total_iterations: solution.report.iterations,
                solution,
                times,
                continuation: Vec::new(),
                seed_seconds: seconds,
                refinement: None,
                guess: format!("{label}, {} iterations{stop}, {costates}", d.iterations),
                tried: Vec::new(),
                descent_iterations: d.iterations,
                substeps: grid.substeps,
                grid: Some(grid),
                certificate: None,
                certificate_seconds: 0.0,
            };
            Candidate::of(&problem, opts, run)
        };
        let outcome = motion.and_then(|qs| {
            let handoff = HANDOFF_DECREASE.max(opts.descent.relative_decrease);
            let loose = super::direct::DescentOptions { relative_decrease: handoff, ..opts.descent.clone() };
            let (mut nodes, mut d) =
                descent_guess(robot, path, q0, qd0, &opts.weights, &qs, &times, opts.shooting.substeps, &loose)?;
            if handoff > opts.descent.relative_decrease && d.iterations < loose.max_iterations {
                let early = crate::solver::ShootingOptions {
                    max_iterations: HANDOFF_ITERATIONS.min(opts.shooting.max_iterations),
                    damping: crate::solver::Damping::Natural,
                    ..opts.shooting.clone()
                };
                // Accepted only as a certified minimum no higher than the descent reached: Newton
                // from a less converged motion must not land on another stationary point.
                match finish(nodes.clone(), d.clone(), &early, Some(handoff), &mut rate) {
                    Ok(c) if c.certified && c.objective <= d.objective * (1.0 + HANDOFF_OBJECTIVE) => return Ok(c),
                    Ok(c) => tried.push((
                        c.run.guess.clone(),
                        format!(
                            "not taken: P = {:.6} against the descent's {:.6}{}",
                            c.objective,
                            d.objective,
                            if c.certified { "" } else { ", not a minimum" }
                        ),
                    )),
                    Err(e) => tried
                        .push((format!("{label} (to a relative decrease of {handoff:.0e})"), format!("failed: {e}"))),
                }
                // The descent goes on from where it stopped, on the same RK4 grid.
                let d2 = super::direct::descend(&problem, &fine, d.torques.clone(), &opts.descent)?;
                d = super::direct::Descent { iterations: d.iterations + d2.iterations, ..d2 };
                nodes = super::direct::nodes(&d, opts.shooting.substeps);
            }
            for y in &d.states {
                for (j, w) in y.rows(n, n).iter().map(|x| x.abs()).enumerate() {
                    if spin.is_none_or(|(_, most)| w > most) {
                        spin = Some((j, w));
                    }
                }
            }
            finish(nodes, d, &opts.shooting, None, &mut rate)
        });
        spent += t.elapsed().as_secs_f64();
        match outcome {
            Ok(c) => {
                tried.push((
                    c.run.guess.clone(),
                    format!(
                        "converged in {} Newton iterations, P = {:.6}{}",
                        c.run.total_iterations,
                        c.objective,
                        if c.certified { ", a local minimum" } else { ", not a minimum (conjugate point)" }
                    ),
                ));
                if best.as_ref().is_none_or(|b| c.better_than(b)) {
                    best = Some(c);
                }
            }
            // A grid too fine for the limits along this attempt's motion fails the attempt only:
            // the weights themselves were judged on the kinematic guess above, and a descent
            // whose motion drifts far (an open-loop rollout of a poor seed) can ask for any grid.
            Err(e) => {
                note(&e);
                tried.push((label, format!("failed: {e}")));
            }
        }
    }
    if !best.as_ref().is_some_and(|b| b.certified) {
        let t = std::time::Instant::now();
        let chain = match solve_chain(robot, path, q0, qd0, opts, opts.seed) {
            Err(e @ (Error::NotConverged { .. } | Error::NotPositiveDefinite { .. } | Error::Singular { .. }))
                if opts.seed == SeedKind::Rrokm =>
            {
                solve_chain(robot, path, q0, qd0, opts, SeedKind::Pinv)
                    .map_err(|e2| e2.with_context(format!("; and before that, from the RROKM guess: {e}")))
            }
            other => other,
        };
        spent += t.elapsed().as_secs_f64();
        match chain.and_then(|run| Candidate::of(&problem, opts, run)) {
            Ok(c) => {
                tried.push((c.run.guess.clone(), format!("converged, P = {:.6}", c.objective)));
                if best.as_ref().is_none_or(|b| c.better_than(b)) {
                    best = Some(c);
                }
            }
            Err(e) => {
                note(&e);
                tried.push(("kinematic guess with continuation".into(), format!("failed: {e}")));
            }
        }
    }
    match best {
        Some(c) => {
            let mut run = c.run;
            // The whole time of every attempt counts as the guess's.
            run.seed_seconds = spent - run.solution.report.seconds - run.certificate_seconds;
            run.tried = tried;
            Ok(run)
        }
        None => Err(Error::NotConverged {
            solver: "RRODM (every guess)".into(),
            iterations: opts.shooting.max_iterations,
            residual: closest,
            tolerance: opts.shooting.tolerance,
            context: format!(
                " after {spent:.1} s in all. To try: more shooting nodes (--samples, now {}), more iterations of \
                 the direct method ([rrodm] direct_iterations, now {}) or of Newton (max_iterations, now {}){}. \
                 Attempts: {}",
                opts.segments + 1,
                opts.descent.max_iterations,
                opts.shooting.max_iterations,
                rate.map_or(String::new(), |g| format!(
                    ", or a larger R (the state–costate system's fastest mode grows at {g:.0}/s, as R^(-1/4))"
                )) + &spin
                    .filter(|&(_, w)| w > SPIN_RATE && opts.weights.v.iter().all(|v| *v == 0.0))
                    .map_or(String::new(), |(j, w)| format!(
                        ", or a joint-rate weight ([rrodm] v, e.g. 0.3 × each joint's diagonal of M(q₀)): the direct \
                         method's motion turns joint {} at {w:.0} rad/s, where the task leaves a light joint free it can spin as a gyroscope",
                        j + 1
                    )),
                tried.iter().map(|(l, o)| format!("{l}: {o}")).collect::<Vec<_>>().join("; ")
            ),
        }),
    }
}

/// Newton (`newton`) from a descent's states with two guesses of the costates: the adjoints
/// (`nodes`, on `times`) and those its torques imply ([`torque_nodes`](super::direct::torque_nodes),
/// λ₂ = −MRτ), the one whose multiple-shooting residual is smaller first, the other where that
/// fails. Short of convergence the two differ by the descent's gradient ∂P/∂τ, and a stiff
/// state–costate system amplifies that: measured on the Kinova Gen3's pose line
/// (tests/data/kinova_gen3/line_pose.toml, 136 segments, growth 812/s), after the full descent
/// Newton from the adjoints fails and from the torques' converges; starting from the smaller
/// residual skips the failed run (the whole solve 82.6 s → 52.0 s, one thread). The solution
/// and which costates it started from.
fn newton_from_descent(
    problem: &RrodmProblem,
    times: &[f64],
    descent: &super::direct::Descent,
    nodes: Vec<DVector<f64>>,
    substeps: usize,
    newton: impl Fn(Vec<DVector<f64>>) -> Result<crate::solver::ShootingSolution>,
) -> Result<(crate::solver::ShootingSolution, &'static str)> {
    let torques = super::direct::torque_nodes(problem, descent, substeps);
    let residual = |g: &[DVector<f64>]| crate::solver::scaled_residual(problem, problem, times, g, substeps);
    let mut guesses = [(nodes, "adjoint costates"), (torques, "costates from its torques")];
    if residual(&guesses[1].0) < residual(&guesses[0].0) {
        guesses.swap(0, 1);
    }
    let [(first, first_label), (second, second_label)] = guesses;
    match newton(first) {
        Ok(s) => Ok((s, first_label)),
        Err(e @ Error::NotConverged { .. }) => newton(second)
            .map(|s| (s, second_label))
            .map_err(|e2| e2.with_context(format!(" (from the {second_label}); and from the {first_label}: {e}"))),
        Err(e) => Err(e),
    }
}

/// Newton with the natural monotonicity test, and if it stalls, again from the same guess with
/// the residual test (measured: planar-rrodm converges in 17 iterations with the first and 36
/// with the second from its kinematic guess; rediestro-rrodm stalls with the first and
/// converges with the second).
fn shoot_either(
    p: &RrodmProblem,
    times: &[f64],
    g: Vec<DVector<f64>>,
    o: &crate::solver::ShootingOptions,
) -> Result<crate::solver::ShootingSolution> {
    match crate::solver::shoot(p, p, times, g.clone(), o) {
        Err(Error::NotConverged { .. }) if o.damping == crate::solver::Damping::Natural => {
            let o = crate::solver::ShootingOptions { damping: crate::solver::Damping::Residual, ..o.clone() };
            crate::solver::shoot(p, p, times, g, &o)
        }
        other => other,
    }
}

/// The largest joint displacement (rad or m) of the perturbation that leaves a saddle in
/// [`escape_saddle`]: far enough that the direct method starts clearly below the saddle's P,
/// small against any joint's range.
pub const ESCAPE_STEP: f64 = 0.05;

/// An escape from a stationary point that is not a minimum (its Jacobi test found a conjugate
/// point): the motion moved along the direction of negative second variation `d` by ±ε
/// (max |εδq| = [`ESCAPE_STEP`]), lowers P for either sign; its torques by inverse dynamics at the
/// midpoint of every RK4 step of the run's grid start the direct method, which lowers P further
/// (every accepted step does), and Newton solves from its states and costates. Of the two signs,
/// the certified solution with the lower P; an error where neither gives a minimum below `run`.
pub fn escape_saddle(
    problem: &RrodmProblem,
    opts: &RrodmOptions,
    run: &RrodmRun,
    d: &crate::solver::CurvatureDirection,
) -> Result<RrodmRun> {
    let n = problem.n();
    let saddle = problem.metrics(&problem.samples(&run.solution.trajectory)?).objective;
    let size = d.dy.iter().map(|y| y.rows(0, n).amax()).fold(0.0, f64::max);
    if !(size > 0.0 && d.second_variation < 0.0) {
        return Err(Error::invalid("saddle escape", "the direction does not lower P"));
    }
    let (times, substeps) = (&run.times, run.substeps);
    let k = times.len() - 1;
    let steps = k * substeps;
    let fine: Vec<f64> = (0..=steps).map(|i| problem.path.duration * i as f64 / steps as f64).collect();
    let nearest = |t: f64| {
        let j = d.times.partition_point(|x| *x < t).min(d.times.len() - 1);
        if j > 0 && (d.times[j - 1] - t).abs() < (d.times[j] - t).abs() { j - 1 } else { j }
    };
    let shooting = crate::solver::ShootingOptions { substeps, ..opts.shooting.clone() };
    let mut best: Option<Candidate> = None;
    let mut tried = Vec::new();
    let t0 = std::time::Instant::now();
    for sign in [1.0, -1.0] {
        let eps = sign * ESCAPE_STEP / size;
        let label = format!("escape from the saddle (P = {saddle:.4}) along δq × {:+.3}", eps);
        let outcome = (|| {
            let tau = (0..steps)
                .map(|i| Ok(problem.perturbed_point(d, nearest(0.5 * (fine[i] + fine[i + 1])), eps)?.2))
                .collect::<Result<Vec<_>>>()?;
            let descent = super::direct::descend(problem, &fine, tau, &opts.descent)?;
            let nodes = super::direct::nodes(&descent, substeps);
            let (solution, _) = newton_from_descent(problem, times, &descent, nodes, substeps, |g| {
                shoot_either(problem, times, g, &shooting)
            })?;
            let run = RrodmRun {
                coarse_report: solution.report.clone(),
                total_iterations: solution.report.iterations,
                solution,
                times: times.clone(),
                continuation: Vec::new(),
                seed_seconds: 0.0,
                refinement: None,
                guess: format!("{label}, {} iterations of the direct method", descent.iterations),
                tried: Vec::new(),
                descent_iterations: descent.iterations,
                substeps,
                grid: run.grid,
                certificate: None,
                certificate_seconds: 0.0,
            };
            Candidate::of(problem, opts, run)
        })();
        match outcome {
            Ok(c) => {
                tried.push((
                    label,
                    format!(
                        "converged, P = {:.6}{}",
                        c.objective,
                        if c.certified { ", a local minimum" } else { ", not a minimum (conjugate point)" }
                    ),
                ));
                if c.certified && c.objective < saddle && best.as_ref().is_none_or(|b| c.better_than(b)) {
                    best = Some(c);
                }
            }
            Err(e) => tried.push((label, format!("failed: {e}"))),
        }
    }
    let Some(mut best) = best else {
        return Err(Error::NotConverged {
            solver: "saddle escape".into(),
            iterations: 0,
            residual: f64::NAN,
            tolerance: opts.shooting.tolerance,
            context: format!(
                ": no certified minimum below P = {saddle:.4} ({})",
                tried.iter().map(|(l, o)| format!("{l}: {o}")).collect::<Vec<_>>().join("; ")
            ),
        });
    };
    best.run.seed_seconds = t0.elapsed().as_secs_f64();
    best.run.tried = tried;
    Ok(best.run)
}

/// Newton from the kinematic guess of `seed`; if it fails, continuation in Q, then in S.
fn solve_chain(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    opts: &RrodmOptions,
    seed: SeedKind,
) -> Result<RrodmRun> {
    let times: Vec<f64> = (0..=opts.segments).map(|i| path.duration * i as f64 / opts.segments as f64).collect();
    let t = std::time::Instant::now();
    let guess = kinematic_guess(robot, path, q0, &opts.weights, seed, &times, opts.shooting.substeps)?;
    let seed_seconds = t.elapsed().as_secs_f64();
    let label = format!("kinematic ({seed:?})").to_lowercase();
    let problem = |w: &Weights| RrodmProblem { robot, path, weights: w.clone(), q0: q0.to_vec(), qd0: qd0.to_vec() };
    let finish = |solution: crate::solver::ShootingSolution, continuation: Vec<(String, usize)>, guess: String| {
        let total_iterations = continuation.iter().map(|c| c.1).sum::<usize>().max(solution.report.iterations);
        RrodmRun {
            coarse_report: solution.report.clone(),
            solution,
            times: times.clone(),
            continuation,
            seed_seconds,
            total_iterations,
            refinement: None,
            guess,
            tried: Vec::new(),
            descent_iterations: 0,
            substeps: opts.shooting.substeps,
            grid: None,
            certificate: None,
            certificate_seconds: 0.0,
        }
    };
    let shoot = |p: &RrodmProblem, g: Vec<DVector<f64>>| shoot_either(p, &times, g, &opts.shooting);
    let first = match shoot(&problem(&opts.weights), guess.clone()) {
        Ok(solution) => return Ok(finish(solution, Vec::new(), label)),
        Err(e) => e,
    };
    let mut failures = Vec::new();
    if !opts.continuation.is_empty() {
        // Continuation in Q: solve with smaller DCI weights first, each solution seeding the next.
        let base = &opts.weights;
        let q_ref = base.q.iter().copied().fold(0.0, f64::max);
        let mut nodes = guess.clone();
        let mut steps = Vec::new();
        let mut ladder: Vec<f64> = opts.continuation.clone();
        ladder.push(f64::NAN); // the target itself
        let mut last = None;
        for c in ladder {
            let w = if c.is_nan() {
                base.clone()
            } else {
                // Q = c·I where the target has Q = 0, else c times the target's Q.
                Weights {
                    q: if q_ref > 0.0 { base.q.iter().map(|x| x * c).collect() } else { vec![c; base.q.len()] },
                    ..base.clone()
                }
            };
            match shoot(&problem(&w), nodes.clone()) {
                Ok(sol) => {
                    steps.push((
                        if c.is_nan() { "target".to_string() } else { format!("Q × {c}") },
                        sol.report.iterations,
                    ));
                    nodes = sol.nodes.clone();
                    last = Some(sol);
                }
                Err(e) => {
                    failures.push(format!("continuation in Q at × {c}: {e}"));
                    last = None;
                    break;
                }
            }
        }
        if let Some(sol) = last {
            return Ok(finish(sol, steps, format!("{label} with continuation in Q")));
        }
    }
    if !opts.tracking_continuation.is_empty() {
        match tracking_continuation(robot, path, q0, qd0, opts, &times, guess) {
            Ok((sol, steps, m)) => return Ok(finish(sol, steps, format!("{label} with continuation in S from × {m}"))),
            Err(e) => failures.push(format!("continuation in S: {e}")),
        }
    }
    Err(if failures.is_empty() {
        first
    } else {
        first.with_context(format!(" from the {label} guess; then {}", failures.join("; then ")))
    })
}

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
#[derive(Clone, Debug, Default, serde::Serialize)]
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
    /// the arm's rating, the weights let a free joint spin (see [`Weights::v`]).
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
    pub fn perturbed_objective(&self, d: &crate::solver::CurvatureDirection, eps: f64) -> Result<f64> {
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
    fn perturbed_point(
        &self,
        d: &crate::solver::CurvatureDirection,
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
