//! The TPBVP itself: the weights, the right-hand side f(t, z) of the state–costate system with
//! its exact Jacobian, and the boundary conditions.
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

use crate::dynamics::{
    inverse_dynamics_with, mass_matrix_at, mass_matrix_derivatives_with, mass_matrix_with, power_gradient,
    velocity_derivatives, world_inertias, world_inertias_along,
};
use crate::error::{Error, Result};
use crate::kinematics::{Chain, chain_along, forward, tool_along, tool_along2};
use crate::linalg::Cholesky;
use crate::measures::{DciWeights, dci, dci_gradient_with};
use crate::resolve::task::{task_error, task_error_at, task_rate};
use crate::robot::Robot;
use crate::solver::{Boundary, Rhs};
use crate::spatial::Real;
use crate::trajectory::TaskPath;
use nalgebra::{DMatrix, DVector};
use num_dual::{Dual64, HyperDual64};

/// The weighting matrices of (4.25)–(4.30), all diagonal.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
        let bad_entry =
            |what: &str, x: f64, reason: String| Err(Error::bad_number(format!("weight {what}"), x, reason));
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
                return bad_entry(what, *x, format!("entry {} is {x}", i + 1));
            }
            let (i, min) =
                v.iter().enumerate().fold((0, f64::INFINITY), |a, (i, x)| if *x < a.1 { (i, *x) } else { a });
            if what == "R" && !(min > 0.0) {
                return bad_entry(what, min, format!("must be positive definite; entry {} is {min}", i + 1));
            }
            if min < 0.0 {
                return bad_entry(
                    what,
                    min,
                    format!("must be positive semi-definite; entry {} is {min} (indefinite)", i + 1),
                );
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

fn hyper(x: &[f64], i: Option<usize>, j: Option<usize>) -> Vec<HyperDual64> {
    x.iter()
        .enumerate()
        .map(|(k, &v)| {
            HyperDual64::new(v, if Some(k) == i { 1.0 } else { 0.0 }, if Some(k) == j { 1.0 } else { 0.0 }, 0.0)
        })
        .collect()
}

pub(super) fn lift<T: Real>(x: &[f64]) -> Vec<T> {
    x.iter().map(|&v| crate::spatial::lift(v)).collect()
}

impl<'a> RrodmProblem<'a> {
    /// The problem of `robot` following `path` under `weights` from (q₀, q̇₀).
    pub fn new(robot: &'a Robot, path: &'a TaskPath, weights: Weights, q0: &[f64], qd0: &[f64]) -> Self {
        Self { robot, path, weights, q0: q0.to_vec(), qd0: qd0.to_vec() }
    }

    /// The same arm, path and start under other weights.
    pub fn with_weights(&self, weights: Weights) -> Self {
        Self { weights, q0: self.q0.clone(), qd0: self.qd0.clone(), ..*self }
    }

    pub(super) fn n(&self) -> usize {
        self.robot.dof()
    }

    pub(super) fn dci_weights(&self) -> DciWeights {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_indefinite_weight_is_refused_with_the_entry_and_its_value() {
        let w = Weights::scalar(3, 2, 0.01, 0.001, 1.0, 1.0, 1.0);
        let r = Weights { r: vec![0.001, -0.002, 0.001], ..w.clone() };
        match r.check(3, 2) {
            Err(Error::BadNumber { what, value, reason }) => {
                assert_eq!((what.as_str(), value), ("weight R", -0.002));
                assert!(reason.contains("positive definite; entry 2"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        let s = Weights { s: vec![1.0, f64::NAN], ..w.clone() };
        assert!(matches!(s.check(3, 2), Err(Error::BadNumber { value, .. }) if value.is_nan()));
        assert!(w.check(3, 2).is_ok());
    }
}
