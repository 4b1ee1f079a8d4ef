//! Sequential quadratic programming with a damped-BFGS Hessian of the Lagrangian and an ℓ₁ merit
//! line search (with second-order correction), for min f(x) s.t. c(x) = 0, lo ≤ x ≤ hi — the
//! method of MATLAB's `constr` that the thesis used for RROKM (§3.2.2).

use crate::error::{Error, Result, Solver, Stop};
use nalgebra::{DMatrix, DVector};

/// Objective and constraints at a point, with derivatives.
#[derive(Clone, Debug)]
pub struct NlpPoint {
    /// f(x).
    pub f: f64,
    /// ∇f(x).
    pub grad: DVector<f64>,
    /// c(x) (m).
    pub c: DVector<f64>,
    /// ∂c/∂x (m × n).
    pub jac: DMatrix<f64>,
}

/// An equality-constrained problem with optional bounds.
pub trait Nlp {
    /// Number of variables n.
    fn n(&self) -> usize;
    /// f and c without derivatives (for the line search).
    fn values(&self, x: &DVector<f64>) -> Result<(f64, DVector<f64>)>;
    /// f, c and their derivatives.
    fn point(&self, x: &DVector<f64>) -> Result<NlpPoint>;
    /// Bounds lo ≤ x ≤ hi, if any.
    fn bounds(&self) -> Option<(DVector<f64>, DVector<f64>)> {
        None
    }
}

/// Options of [`sqp`].
#[derive(Clone, Debug)]
pub struct SqpOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when the KKT residual ‖∇f + ∂cᵀλ‖∞ (least-squares λ, bound multipliers projected
    /// out) is below this…
    pub optimality_tol: f64,
    /// …and ‖c‖∞ is below this.
    pub feasibility_tol: f64,
    /// Backtracking steps per line search.
    pub max_backtracks: usize,
}

impl Default for SqpOptions {
    fn default() -> Self {
        Self { max_iterations: 200, optimality_tol: 1e-10, feasibility_tol: 1e-12, max_backtracks: 40 }
    }
}

/// What [`sqp`] did.
#[derive(Clone, Debug)]
pub struct SqpReport {
    /// Iterations (QP solves).
    pub iterations: usize,
    /// Final KKT residual.
    pub optimality: f64,
    /// Final ‖c‖∞.
    pub feasibility: f64,
    /// Final objective.
    pub f: f64,
    /// Final Lagrange multipliers.
    pub lambda: DVector<f64>,
    /// Final BFGS matrix, to warm-start the next solve.
    pub hessian: DMatrix<f64>,
}

/// Least-squares multipliers and the KKT residual. Variables at a bound are left out of the
/// least-squares fit; each contributes instead the part of its Lagrangian gradient ∇f + ∂cᵀλ that
/// has the wrong sign (pushing it back inside), so a slack held at its bound by the constraints
/// alone (∇f = 0 there) counts as optimal.
fn kkt(p: &NlpPoint, x: &DVector<f64>, bounds: &Option<(DVector<f64>, DVector<f64>)>) -> (DVector<f64>, f64) {
    let n = x.len();
    // −1: at the lower bound, +1: at the upper bound, 0: free.
    let side: Vec<i8> = (0..n)
        .map(|i| match bounds {
            Some((lo, hi)) if x[i] <= lo[i] + 1e-12 => -1,
            Some((lo, hi)) if x[i] >= hi[i] - 1e-12 => 1,
            _ => 0,
        })
        .collect();
    let m = p.c.len();
    let free: Vec<usize> = (0..n).filter(|&i| side[i] == 0).collect();
    let lambda = if m == 0 {
        DVector::zeros(0)
    } else {
        let at = DMatrix::from_fn(free.len(), m, |r, c| p.jac[(c, free[r])]);
        let g = DVector::from_iterator(free.len(), free.iter().map(|&i| p.grad[i]));
        at.svd(true, true).solve(&(-&g), 1e-14).unwrap_or_else(|_| DVector::zeros(m))
    };
    let grad_l = &p.grad + p.jac.transpose() * &lambda;
    // At a lower bound ∇L ≥ 0 is optimal (the step would leave), at an upper bound ∇L ≤ 0.
    let r = (0..n)
        .map(|i| match side[i] {
            0 => grad_l[i].abs(),
            -1 => (-grad_l[i]).max(0.0),
            _ => grad_l[i].max(0.0),
        })
        .fold(0.0, f64::max);
    (lambda, r)
}

/// Solves the QP min ½dᵀBd + gᵀd s.t. A d = −c, lo ≤ d ≤ hi by an active set on the bounds.
fn qp(
    b: &DMatrix<f64>,
    g: &DVector<f64>,
    a: &DMatrix<f64>,
    c: &DVector<f64>,
    lo: Option<(&DVector<f64>, &DVector<f64>)>,
) -> Result<(DVector<f64>, DVector<f64>)> {
    let (n, m) = (g.len(), c.len());
    // Fixed variables: index → value.
    let mut fixed: Vec<Option<f64>> = vec![None; n];
    for _round in 0..(3 * n + 5) {
        let free: Vec<usize> = (0..n).filter(|&i| fixed[i].is_none()).collect();
        let nf = free.len();
        let mut k = DMatrix::zeros(nf + m, nf + m);
        let mut rhs = DVector::zeros(nf + m);
        let dw = DVector::from_iterator(n, (0..n).map(|i| fixed[i].unwrap_or(0.0)));
        let bdw = b * &dw;
        let adw = a * &dw;
        for (r, &i) in free.iter().enumerate() {
            for (s, &j) in free.iter().enumerate() {
                k[(r, s)] = b[(i, j)];
            }
            for l in 0..m {
                k[(r, nf + l)] = a[(l, i)];
                k[(nf + l, r)] = a[(l, i)];
            }
            rhs[r] = -g[i] - bdw[i];
        }
        for l in 0..m {
            rhs[nf + l] = -c[l] - adw[l];
        }
        let sol = k.lu().solve(&rhs).ok_or_else(|| Error::Singular {
            what: "the SQP's KKT system (constraint Jacobian rank-deficient)".into(),
            sigma_min: 0.0,
        })?;
        let mut d = dw.clone();
        for (r, &i) in free.iter().enumerate() {
            d[i] = sol[r];
        }
        let lambda = DVector::from_iterator(m, (0..m).map(|l| sol[nf + l]));
        let Some((lo, hi)) = lo else { return Ok((d, lambda)) };
        // Primal: fix the worst violation at its bound.
        let viol = (0..n)
            .filter(|&i| fixed[i].is_none())
            .map(|i| (i, (lo[i] - d[i]).max(d[i] - hi[i])))
            .filter(|(_, v)| *v > 1e-14)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = viol {
            fixed[i] = Some(d[i].clamp(lo[i], hi[i]));
            continue;
        }
        // Dual: release a fixed variable whose multiplier has the wrong sign.
        let grad_l = b * &d + g + a.transpose() * &lambda;
        let release = (0..n)
            .filter_map(|i| fixed[i].map(|v| (i, v)))
            .filter(|&(i, v)| (v <= lo[i] + 1e-14 && grad_l[i] < -1e-12) || (v >= hi[i] - 1e-14 && grad_l[i] > 1e-12))
            .max_by(|a, b| grad_l[a.0].abs().total_cmp(&grad_l[b.0].abs()));
        match release {
            Some((i, _)) => fixed[i] = None,
            None => return Ok((d, lambda)),
        }
    }
    Err(Error::NotConverged {
        solver: Solver::SqpSubproblem,
        why: Stop::IterationLimit,
        iterations: 3 * n + 5,
        residual: f64::NAN,
        tolerance: 0.0,
        context: String::new(),
    })
}

/// Minimizes f subject to c(x) = 0 (and bounds) from `x0`, optionally warm-started with a BFGS
/// matrix. Fails with [`Error::NotConverged`] (and the residual reached) if it cannot meet the
/// tolerances.
pub fn sqp(
    nlp: &dyn Nlp,
    x0: &DVector<f64>,
    hessian: Option<DMatrix<f64>>,
    opts: &SqpOptions,
) -> Result<(DVector<f64>, SqpReport)> {
    let n = nlp.n();
    let bounds = nlp.bounds();
    let mut x = x0.clone();
    if let Some((lo, hi)) = &bounds {
        for i in 0..n {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
    }
    let mut b = hessian.filter(|h| h.nrows() == n).unwrap_or_else(|| DMatrix::identity(n, n));
    let mut p = nlp.point(&x)?;
    let mut mu = 1.0f64;
    let mut last = (f64::INFINITY, f64::INFINITY);
    for it in 0..=opts.max_iterations {
        let (lambda, opt) = kkt(&p, &x, &bounds);
        let feas = p.c.amax();
        last = (opt, feas);
        if opt <= opts.optimality_tol && feas <= opts.feasibility_tol {
            return Ok((
                x,
                SqpReport { iterations: it, optimality: opt, feasibility: feas, f: p.f, lambda, hessian: b },
            ));
        }
        if it == opts.max_iterations {
            break;
        }
        let db = bounds.as_ref().map(|(lo, hi)| (lo - &x, hi - &x));
        let (mut d, lam) = qp(&b, &p.grad, &p.jac, &p.c, db.as_ref().map(|(l, h)| (l, h)))?;
        mu = mu.max(1.1 * lam.amax() + 1e-8);
        let c1 = p.c.abs().sum();
        let merit0 = p.f + mu * c1;
        let mut slope = p.grad.dot(&d) - mu * c1;
        if slope >= 0.0 {
            // Not a descent direction for the merit: restart the quasi-Newton model.
            b = DMatrix::identity(n, n);
            let (d2, _) = qp(&b, &p.grad, &p.jac, &p.c, db.as_ref().map(|(l, h)| (l, h)))?;
            d = d2;
            slope = p.grad.dot(&d) - mu * c1;
        }
        let merit = |y: &DVector<f64>| -> Result<(f64, DVector<f64>)> {
            let (f, c) = nlp.values(y)?;
            Ok((f + mu * c.abs().sum(), c))
        };
        // Steps this small change the merit below rounding: take them whole.
        let negligible = slope.abs() <= 1e-15 * (1.0 + merit0.abs());
        let mut alpha = 1.0;
        let mut x_new = &x + &d;
        let mut accepted = negligible;
        if !accepted {
            let (m1, c_full) = merit(&x_new)?;
            if m1 <= merit0 + 1e-4 * slope {
                accepted = true;
            } else if !c_full.is_empty() {
                // Second-order correction: back onto the constraints with a minimum-norm step.
                let a = &p.jac;
                if let Some(corr) = (a * a.transpose()).lu().solve(&c_full) {
                    let x_soc = &x_new - a.transpose() * corr;
                    let in_bounds =
                        bounds.as_ref().is_none_or(|(lo, hi)| (0..n).all(|i| x_soc[i] >= lo[i] && x_soc[i] <= hi[i]));
                    if in_bounds && merit(&x_soc)?.0 <= merit0 + 1e-4 * slope {
                        x_new = x_soc;
                        accepted = true;
                    }
                }
            }
            while !accepted {
                alpha *= 0.5;
                if alpha < 0.5f64.powi(opts.max_backtracks as i32) {
                    break;
                }
                x_new = &x + &d * alpha;
                if merit(&x_new)?.0 <= merit0 + 1e-4 * alpha * slope {
                    accepted = true;
                }
            }
        }
        if !accepted {
            return Err(Error::NotConverged {
                solver: Solver::Sqp,
                why: Stop::Stalled,
                iterations: it,
                residual: opt.max(feas),
                tolerance: opts.optimality_tol,
                context: " (line search)".into(),
            });
        }
        let p_new = nlp.point(&x_new)?;
        // Damped BFGS (Powell) on the Lagrangian's gradient with the QP multipliers.
        let s = &x_new - &x;
        let grad_l = |q: &NlpPoint| &q.grad + q.jac.transpose() * &lam;
        let mut y = grad_l(&p_new) - grad_l(&p);
        let bs = &b * &s;
        let sbs = s.dot(&bs);
        if sbs > 1e-300 {
            let sy = s.dot(&y);
            if sy < 0.2 * sbs {
                let theta = 0.8 * sbs / (sbs - sy);
                y = &y * theta + &bs * (1.0 - theta);
            }
            let sy = s.dot(&y);
            if sy > 1e-300 {
                b = &b + &y * y.transpose() / sy - &bs * bs.transpose() / sbs;
            }
        }
        x = x_new;
        p = p_new;
    }
    Err(Error::NotConverged {
        solver: Solver::Sqp,
        why: Stop::IterationLimit,
        iterations: opts.max_iterations,
        residual: last.0.max(last.1),
        tolerance: opts.optimality_tol,
        context: format!(" (KKT residual {:.1e}, constraint {:.1e})", last.0, last.1),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min (x−1)² + (y−2)² + z² s.t. x + y + z = 1, x·y = 0.2; the KKT conditions are checked by
    /// hand with the returned multipliers.
    struct Toy;
    impl Nlp for Toy {
        fn n(&self) -> usize {
            3
        }
        fn values(&self, x: &DVector<f64>) -> Result<(f64, DVector<f64>)> {
            let f = (x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2) + x[2] * x[2];
            Ok((f, DVector::from_vec(vec![x[0] + x[1] + x[2] - 1.0, x[0] * x[1] - 0.2])))
        }
        fn point(&self, x: &DVector<f64>) -> Result<NlpPoint> {
            let (f, c) = self.values(x)?;
            Ok(NlpPoint {
                f,
                grad: DVector::from_vec(vec![2.0 * (x[0] - 1.0), 2.0 * (x[1] - 2.0), 2.0 * x[2]]),
                c,
                jac: DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 1.0, x[1], x[0], 0.0]),
            })
        }
    }

    #[test]
    fn sqp_meets_the_kkt_conditions_of_a_small_problem() {
        let (x, r) = sqp(&Toy, &DVector::from_vec(vec![0.5, 0.5, 0.0]), None, &SqpOptions::default()).unwrap();
        assert!(r.optimality < 1e-10 && r.feasibility < 1e-12, "{r:?}");
        // Independent check: the KKT residual with the returned multipliers, by hand.
        let g = [2.0 * (x[0] - 1.0), 2.0 * (x[1] - 2.0), 2.0 * x[2]];
        let l = &r.lambda;
        let res = [g[0] + l[0] + l[1] * x[1], g[1] + l[0] + l[1] * x[0], g[2] + l[0]];
        assert!(res.iter().all(|v| v.abs() < 1e-9), "{res:?}");
        assert!((x[0] * x[1] - 0.2).abs() < 1e-12 && (x.sum() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sqp_respects_bounds() {
        struct Bounded;
        impl Nlp for Bounded {
            fn n(&self) -> usize {
                2
            }
            fn values(&self, x: &DVector<f64>) -> Result<(f64, DVector<f64>)> {
                Ok(((x[0] - 3.0).powi(2) + (x[1] + 1.0).powi(2), DVector::from_vec(vec![x[0] - x[1] - 0.5])))
            }
            fn point(&self, x: &DVector<f64>) -> Result<NlpPoint> {
                let (f, c) = self.values(x)?;
                Ok(NlpPoint {
                    f,
                    grad: DVector::from_vec(vec![2.0 * (x[0] - 3.0), 2.0 * (x[1] + 1.0)]),
                    c,
                    jac: DMatrix::from_row_slice(1, 2, &[1.0, -1.0]),
                })
            }
            fn bounds(&self) -> Option<(DVector<f64>, DVector<f64>)> {
                Some((DVector::from_vec(vec![-1.0, -1.0]), DVector::from_vec(vec![1.0, 1.0])))
            }
        }
        // Without bounds the optimum is (1.25, 0.75); with x ≤ 1 it is (1, 0.5).
        let (x, r) = sqp(&Bounded, &DVector::from_vec(vec![0.0, 0.0]), None, &SqpOptions::default()).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12, "{x} {r:?}");
    }

    #[test]
    fn sqp_converges_with_a_slack_held_at_its_bound() {
        // min (x − 2)² + (y − 1)² s.t. x − s = 0, s ∈ [−1, 1]: f does not depend on the slack s,
        // only the constraint holds it at s = 1; the optimum is (x, y, s) = (1, 1, 1), λ = 2.
        struct Slack;
        impl Nlp for Slack {
            fn n(&self) -> usize {
                3
            }
            fn values(&self, x: &DVector<f64>) -> Result<(f64, DVector<f64>)> {
                Ok(((x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2), DVector::from_vec(vec![x[0] - x[2]])))
            }
            fn point(&self, x: &DVector<f64>) -> Result<NlpPoint> {
                let (f, c) = self.values(x)?;
                Ok(NlpPoint {
                    f,
                    grad: DVector::from_vec(vec![2.0 * (x[0] - 2.0), 2.0 * (x[1] - 1.0), 0.0]),
                    c,
                    jac: DMatrix::from_row_slice(1, 3, &[1.0, 0.0, -1.0]),
                })
            }
            fn bounds(&self) -> Option<(DVector<f64>, DVector<f64>)> {
                let inf = f64::INFINITY;
                Some((DVector::from_vec(vec![-inf, -inf, -1.0]), DVector::from_vec(vec![inf, inf, 1.0])))
            }
        }
        let (x, r) = sqp(&Slack, &DVector::from_vec(vec![0.0, 0.0, 0.0]), None, &SqpOptions::default()).unwrap();
        assert!((&x - DVector::from_vec(vec![1.0, 1.0, 1.0])).amax() < 1e-10, "{x} {r:?}");
        assert!((r.lambda[0].abs() - 2.0).abs() < 1e-8, "{r:?}");
    }
}
