//! The second variation at a solution of an optimal-control TPBVP written as a Hamiltonian
//! system z = (y, λ), z' = f(t, z) = (H*_λ, −H*_y), H* the Hamiltonian minimized over the
//! control, whose initial conditions fix y: the Jacobi (conjugate-point) test that certifies a
//! strict local minimum, and, where it finds a conjugate point, a perturbation along which the
//! cost decreases.
//!
//! Both read the linearized system δz' = (∂f/∂z) δz, whose blocks are those of the accessory
//! problem: ∂f/∂z = [[A, −G], [−Ĥ, −Aᵀ]] with A = H*_λy, G = −H*_λλ = f_u H_uu⁻¹ f_uᵀ ⪰ 0 and
//! Ĥ = H*_yy = H_yy − H_yu H_uu⁻¹ H_uy. With the control perturbation written
//! δu = −H_uu⁻¹(H_uy δy + f_uᵀ w), the second variation of the cost is
//! δ²P = ∫ (δyᵀ Ĥ δy + wᵀ G w) dt + δy_fᵀ φ_yy δy_f along δy' = A δy − G w, δy(t₀) = 0.

use super::ode::{Rhs, rk4};
use super::shooting::Boundary;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use std::borrow::Cow;

/// The outcome of the Jacobi test of the second variation ([`conjugate_point_test`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Certificate {
    /// No conjugate point on [t₀, t_f]: with H_uu ≻ 0 a strict (weak) local minimum.
    LocalMinimum {
        /// The smallest σ_min(Y(t)) met, Y from orthonormal columns: the sine of the smallest
        /// angle between the Jacobi fields and those that vanish in y (1 far from a conjugate
        /// point, → 0 close to one).
        margin: f64,
    },
    /// det Y changes sign between these grid times: the second variation is indefinite there,
    /// so the solution is a saddle, not a minimum.
    ConjugatePoint {
        /// The grid time before the sign change (s).
        t: f64,
        /// The grid time after it (s).
        t_next: f64,
    },
}

impl Certificate {
    /// "local minimum" or "conjugate point at t = … s".
    pub fn describe(&self) -> String {
        match self {
            Certificate::LocalMinimum { .. } => "local minimum".into(),
            Certificate::ConjugatePoint { t, t_next } => {
                format!("conjugate point at t = {:.4} s", 0.5 * (t + t_next))
            }
        }
    }
}

/// The Jacobi (conjugate-point) test at a solution of an optimal-control TPBVP written as a
/// Hamiltonian system z = (y, λ), z' = f(t, z), whose initial conditions fix y (r₀ = y − y₀):
/// the solutions of the linearized system δz' = (∂f/∂z) δz that satisfy the linearized terminal
/// conditions span X(t) (from the null space of ∂r_f/∂z_f at t_f, e.g. (I; φ_yy)); a conjugate
/// point is a time where Y(t) = (∂r₀/∂z) X(t) is singular. X is integrated backward by RK4 on
/// the solution's RK4 steps (`substeps` per segment), ∂f/∂z taken at the step points and at
/// the midpoints by the cubic through the four nearest step points' (`linearization`, as in
/// [`negative_curvature`]), and re-orthonormalized at every step (X = QR, the sign of det Y
/// tracked through R's diagonal), so that σ_min(Y) is the distance from a conjugate point.
/// Against the RK4 flow's own sensitivities (∂f/∂z at all four stages of every step) this takes
/// a quarter of the Jacobians: planar-rrodm's test 172e6 → 110e6 instructions with ∂f/∂z at the
/// midpoints' states (by cubic Hermite); later, reading the solve's trajectory, 87.3e6 with those
/// and 51.4e6 with it interpolated (callgrind, one thread; the whole solve 495.4e6 → 459.0e6),
/// the same certificates, the margins to 1e-11.
/// `trajectory`: the solution at every one of those RK4 steps where the caller has it (a
/// shooting solve's on the same grid), else it is integrated from the nodes.
pub fn conjugate_point_test(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    nodes: &[DVector<f64>],
    substeps: usize,
    trajectory: Option<&[(f64, DVector<f64>)]>,
) -> Result<Certificate> {
    let k = times.len() - 1;
    let n = rhs.dim();
    let j0 = bc.initial(&nodes[0])?.1;
    let jf = bc.terminal(&nodes[k])?.1;
    let m0 = j0.nrows();
    // Null space of ∂r_f/∂z_f: eigenvectors of J_fᵀJ_f with the m0 smallest eigenvalues.
    let eig = nalgebra::SymmetricEigen::new(jf.transpose() * &jf);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
    let mut x = DMatrix::zeros(n, m0);
    for (c, &i) in order.iter().take(m0).enumerate() {
        x.set_column(c, &eig.eigenvectors.column(i));
    }
    let lin = linearization(rhs, times, nodes, substeps, trajectory)?;
    // Orthonormal columns; the sign of det Y relative to t_f is what counts.
    let mut sign = 1.0f64;
    let y_f = &j0 * &x;
    let reference = y_f.determinant().signum();
    let mut margin = y_f.singular_values().min();
    let last = lin.steps.len() - 1;
    let mut t_after = lin.steps[last].0;
    for j in (0..last).rev() {
        // RK4 backward from t_{j+1} to t_j.
        let (t, h) = (lin.steps[j].0, lin.steps[j].0 - lin.steps[j + 1].0);
        // The step of `ode::propagate` on n × m₀ fields (its square kernel, generalized, ran 7.8e6
        // more instructions in planar-rrodm's test).
        let (a1, am, a0) = (&lin.at[j + 1].1, &lin.mid[j], &lin.at[j].1);
        let k1 = a1 * &x;
        let k2 = am * (&x + &k1 * (h / 2.0));
        let k3 = am * (&x + &k2 * (h / 2.0));
        let k4 = a0 * (&x + &k3 * h);
        let back = &x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let qr = back.qr();
        let r = qr.r();
        sign *= (0..m0).map(|d| r[(d, d)].signum()).product::<f64>();
        x = qr.q();
        let y = &j0 * &x;
        let d = y.determinant();
        if (d * sign).signum() != reference || d == 0.0 || !d.is_finite() {
            return Ok(Certificate::ConjugatePoint { t, t_next: t_after });
        }
        margin = margin.min(y.singular_values().min());
        t_after = t;
    }
    Ok(Certificate::LocalMinimum { margin })
}

/// The solution at every RK4 step (`substeps` per segment from the nodes, or `known`, where it
/// has one entry a step) with f and ∂f/∂z there, and ∂f/∂z at the step midpoints: on a uniform
/// grid of at least three steps the cubic through the four nearest step points' (an O(h⁴) error,
/// RK4's own order; ∂f/∂z varies on the motion's time scale, not its fast modes'), else at the
/// state there by cubic Hermite from the two ends: the linearized system the second variation
/// reads, for an RK4 step of δz' = (∂f/∂z) δz.
struct Linearization<'a> {
    /// (t, z) at every step, start included.
    steps: Cow<'a, [(f64, DVector<f64>)]>,
    /// (f, ∂f/∂z) at every step.
    at: Vec<(DVector<f64>, DMatrix<f64>)>,
    /// ∂f/∂z at every step's midpoint.
    mid: Vec<DMatrix<f64>>,
}

fn linearization<'a>(
    rhs: &dyn Rhs,
    times: &[f64],
    nodes: &[DVector<f64>],
    substeps: usize,
    known: Option<&'a [(f64, DVector<f64>)]>,
) -> Result<Linearization<'a>> {
    let k = times.len() - 1;
    let steps = match known.filter(|s| s.len() == k * substeps + 1) {
        Some(s) => Cow::Borrowed(s),
        None => {
            let mut steps = Vec::new();
            for i in 0..k {
                let seg = rk4(rhs, times[i], times[i + 1], &nodes[i], substeps, None, true)?;
                steps.extend(seg.samples.into_iter().skip(if i == 0 { 0 } else { 1 }));
            }
            Cow::Owned(steps)
        }
    };
    let at: Vec<(DVector<f64>, DMatrix<f64>)> = steps.iter().map(|(t, z)| rhs.f_jac(*t, z)).collect::<Result<_>>()?;
    let intervals = steps.len() - 1;
    let h = (steps[intervals].0 - steps[0].0) / intervals as f64;
    let uniform = steps.windows(2).all(|w| ((w[1].0 - w[0].0) - h).abs() <= 1e-9 * h.abs());
    let mid = (0..intervals)
        .map(|j| {
            if uniform && intervals >= 3 {
                // The cubic through the four nearest step points at the midpoint: weights
                // (−1, 9, 9, −1)/16 inside, one-sided (5, 15, −5, 1)/16 in the end intervals.
                let (first, w) = match j {
                    0 => (0, [5.0, 15.0, -5.0, 1.0]),
                    _ if j + 1 == intervals => (j - 2, [1.0, -5.0, 15.0, 5.0]),
                    _ => (j - 1, [-1.0, 9.0, 9.0, -1.0]),
                };
                let mut a = &at[first].1 * (w[0] / 16.0);
                for (i, wi) in w.iter().enumerate().skip(1) {
                    a += &at[first + i].1 * (wi / 16.0);
                }
                return Ok(a);
            }
            let (t0, z0) = &steps[j];
            let (t1, z1) = &steps[j + 1];
            let h = t1 - t0;
            let z = (z0 + z1) * 0.5 + (&at[j].0 - &at[j + 1].0) * (h / 8.0);
            Ok(rhs.f_jac(0.5 * (t0 + t1), &z)?.1)
        })
        .collect::<Result<_>>()?;
    Ok(Linearization { steps, at, mid })
}

/// The most knots of the piecewise-linear w in [`negative_curvature`]: the cost grows with the
/// square of their number, and 64 resolve the REDIESTRO saddle's direction (its δ²P agrees
/// with P's second difference to 0.2 %).
pub const MAX_CURVATURE_KNOTS: usize = 64;

/// A direction of least second variation found by [`negative_curvature`]: the state
/// perturbation δy(t) (δy(t₀) = 0) and its rate δy'(t) at every RK4 step of the solution, and
/// the value of the second variation along it, normalized to ∫ wᵀ G w dt = 1.
#[derive(Clone, Debug)]
pub struct CurvatureDirection {
    /// The RK4 step times.
    pub times: Vec<f64>,
    /// The solution z = (y, λ) at each time.
    pub states: Vec<DVector<f64>>,
    /// δy at each time.
    pub dy: Vec<DVector<f64>>,
    /// δy' = A δy − G w at each time.
    pub dy_rate: Vec<DVector<f64>>,
    /// δ²P along it: P(ε) = P(0) + ε ∇P·δ + ½ ε² δ²P + O(ε³), with ∇P = 0 at a solution.
    /// Negative: the solution is not a minimum, and this direction lowers P.
    pub second_variation: f64,
}

/// The perturbation of least second variation at a solution (`nodes` at `times`, `substeps`
/// RK4 steps per segment): the smallest eigenvalue of the accessory problem's quadratic form
/// δ²P(w) (module doc) relative to ∫ wᵀ G w dt, with w = K δy + v: K a stabilizing feedback
/// (below) and v(t) piecewise linear on the segment nodes and their midpoints (at most
/// [`MAX_CURVATURE_KNOTS`] knots), in the range of G. A second algorithm beside [`conjugate_point_test`]:
/// for H_uu ≻ 0 the form is positive definite exactly when there is no conjugate point on
/// (t₀, t_f], so a conjugate point shows up as a negative value, and its direction is a
/// perturbation that lowers P.
///
/// The linear system δy' = A δy − G w is integrated with the same RK4 steps as the solution,
/// ∂f/∂z taken at the step points and interpolated at the midpoints (as in
/// [`conjugate_point_test`]); the cost by
/// Simpson's rule on each step. The terminal Hessian is φ_yy = −(∂r_f/∂λ_f)⁻¹ ∂r_f/∂y_f.
/// The steps need |λ|h ≤ 0.3 for the eigenvalues λ of ∂f/∂z, twice as fine as the shooting
/// grid's 0.6: there the quadrature of the fastest modes can turn the sign (measured on the
/// KUKA iiwa 14 line: −1.07 on the shooting grid, then 9.49e-3, 9.53e-3, 9.53e-3 at 2, 3 and
/// 4 times finer steps, the Jacobi test a minimum on all four).
pub fn negative_curvature(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    nodes: &[DVector<f64>],
    substeps: usize,
) -> Result<CurvatureDirection> {
    let nz = rhs.dim();
    let ny = nz / 2;
    if bc.initial(&nodes[0])?.1.nrows() != ny {
        return Err(Error::invalid("the second variation", "it needs initial conditions that fix y = z[..dim/2]"));
    }
    // The solution at every RK4 step with ∂f/∂z there and at the midpoints.
    let Linearization { steps, at, mid } = linearization(rhs, times, nodes, substeps, None)?;
    let n_steps = steps.len() - 1;
    type Blocks = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);
    let blocks = |j: &DMatrix<f64>| -> Blocks {
        let a = j.view((0, 0), (ny, ny)).clone_owned();
        let g = -j.view((0, ny), (ny, ny)).clone_owned();
        let hy = -j.view((ny, 0), (ny, ny)).clone_owned();
        (a, (&g + g.transpose()) * 0.5, (&hy + hy.transpose()) * 0.5)
    };
    let point: Vec<_> = at.iter().map(|(_, j)| blocks(j)).collect();
    let half: Vec<_> = mid.iter().map(blocks).collect();
    // w = U v in the range of G (constant along the motion when the control enters a fixed set
    // of the state's rates, as torques enter q̈).
    let gsum = point.iter().fold(DMatrix::zeros(ny, ny), |s, p| s + &p.1);
    let eig = nalgebra::SymmetricEigen::new(gsum);
    let top = eig.eigenvalues.amax();
    let range: Vec<usize> = (0..ny).filter(|&i| eig.eigenvalues[i] > 1e-9 * top).collect();
    if range.is_empty() {
        return Err(Error::invalid("the second variation", "the control does not enter the dynamics (G = 0)"));
    }
    let r = range.len();
    let u = DMatrix::from_fn(ny, r, |i, c| eig.eigenvectors[(i, range[c])]);
    // Hat functions on the segment nodes and midpoints (step indices), at most
    // [`MAX_CURVATURE_KNOTS`] of them, r coefficients each.
    let stride = (substeps / 2).max(1).max(n_steps.div_ceil(MAX_CURVATURE_KNOTS - 1));
    let mut knots: Vec<usize> = (0..=n_steps).step_by(stride).collect();
    if *knots.last().expect("knots") != n_steps {
        knots.push(n_steps);
    }
    let dim = knots.len() * r;
    // hat(s): the hat weights at fractional step index s.
    let hat = |s: f64| -> Vec<(usize, f64)> {
        let i = knots.partition_point(|&kn| (kn as f64) <= s).clamp(1, knots.len() - 1);
        let (a, b) = (knots[i - 1] as f64, knots[i] as f64);
        let x = (s - a) / (b - a);
        vec![(i - 1, 1.0 - x), (i, x)]
    };
    // W(s) = U Φ(s) (ny × dim): w at fractional step index s as a linear map of the coefficients.
    let w_of = |s: f64| -> DMatrix<f64> {
        let mut w = DMatrix::zeros(ny, dim);
        for (kn, x) in hat(s) {
            if x != 0.0 {
                w.view_mut((0, kn * r), (ny, r)).copy_from(&(&u * x));
            }
        }
        w
    };
    // φ_yy from the terminal conditions r_f = 0 with ∂r_f/∂z_f = [R_y, R_λ].
    let jf = bc.terminal(&steps[n_steps].1)?.1;
    let r_l = jf.view((0, ny), (jf.nrows(), ny)).clone_owned();
    let phi_yy = r_l
        .lu()
        .solve(&(-jf.view((0, 0), (jf.nrows(), ny)).clone_owned()))
        .ok_or_else(|| Error::Singular { what: "∂r_f/∂λ_f (second variation)".into(), sigma_min: 0.0 })?;
    let phi_yy = (&phi_yy + phi_yy.transpose()) * 0.5;
    // The open-loop map from w to δy grows like the motion's fastest mode (e^100 and more over
    // a REDIESTRO motion), which would drown the form in rounding. So w = K δy + v, with K the
    // gain of the LQ regulator of |Ĥ| (a Riccati sweep, −K' = AᵀK + KA − KGK + |Ĥ|, K(t_f) = 0:
    // a terminal |φ_yy| far above the steady gain would make the sweep stiff). That change of
    // variables keeps δy' = (A − GK) δy − G v bounded and leaves the form and its metric
    // ∫ wᵀGw dt as they are, now in the coefficients of v.
    let abs = |m: &DMatrix<f64>| {
        let e = nalgebra::SymmetricEigen::new(m.clone());
        let d = DMatrix::from_diagonal(&e.eigenvalues.map(f64::abs));
        &e.eigenvectors * d * e.eigenvectors.transpose()
    };
    let riccati = |k: &DMatrix<f64>, (a, g, hy): &(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)| {
        -(a.transpose() * k + k * a - k * g * k + abs(hy))
    };
    let mut gain = vec![DMatrix::zeros(ny, ny); n_steps + 1];
    let mut gain_mid = vec![DMatrix::zeros(ny, ny); n_steps];
    for j in (0..n_steps).rev() {
        // RK4 backward in time from t_{j+1} to t_j.
        let h = -(steps[j + 1].0 - steps[j].0);
        let k = &gain[j + 1];
        let k1 = riccati(k, &point[j + 1]);
        let k2 = riccati(&(k + &k1 * (h / 2.0)), &half[j]);
        let k3 = riccati(&(k + &k2 * (h / 2.0)), &half[j]);
        let k4 = riccati(&(k + &k3 * h), &point[j]);
        let next = k + (&k1 + &k2 * 2.0 + &k3 * 2.0 + &k4) * (h / 6.0);
        let next = (&next + next.transpose()) * 0.5;
        // K at the midpoint by cubic Hermite.
        let rate0 = riccati(&next, &point[j]);
        gain_mid[j] = (&next + k) * 0.5 + (&rate0 - &k1) * (-h / 8.0);
        gain[j] = next;
    }
    // δy = Y c at every step: Y' = (A − GK) Y − G V, by RK4 on the step grid.
    let closed = |(a, g, _): &(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>), k: &DMatrix<f64>| a - g * k;
    let mut y = DMatrix::zeros(ny, dim);
    let mut quad = DMatrix::zeros(dim, dim);
    let mut metric = DMatrix::zeros(dim, dim);
    let mut dy = vec![DMatrix::zeros(ny, dim); n_steps + 1];
    let mut rate = vec![DMatrix::zeros(ny, dim); n_steps + 1];
    for j in 0..=n_steps {
        let v = w_of(j as f64);
        rate[j] = closed(&point[j], &gain[j]) * &y - &point[j].1 * &v;
        dy[j] = y.clone();
        if j == n_steps {
            break;
        }
        let h = steps[j + 1].0 - steps[j].0;
        let am = closed(&half[j], &gain_mid[j]);
        let a1 = closed(&point[j + 1], &gain[j + 1]);
        let fm = &half[j].1 * w_of(j as f64 + 0.5);
        let k1 = &rate[j];
        let k2 = &am * (&y + k1 * (h / 2.0)) - &fm;
        let k3 = &am * (&y + &k2 * (h / 2.0)) - &fm;
        let k4 = &a1 * (&y + &k3 * h) - &point[j + 1].1 * w_of(j as f64 + 1.0);
        y += (k1 + &k2 * 2.0 + &k3 * 2.0 + &k4) * (h / 6.0);
    }
    // Simpson on every step (the weights of shared step points merged), δy at the midpoints by
    // cubic Hermite. δy and w at s depend only on the coefficients of the knots up to the one
    // after s, so each term touches that leading block only.
    let active = |s: f64| ((s / stride as f64).floor() as usize + 2).min(knots.len()) * r;
    let mut term = |wt: f64, yy: &DMatrix<f64>, (_, g, hy): &Blocks, k: &DMatrix<f64>, s: f64| {
        let c = active(s);
        let yy = yy.columns(0, c);
        let w = k * yy + w_of(s).columns(0, c);
        let ww = w.transpose() * g * &w;
        let mut q = quad.view_mut((0, 0), (c, c));
        q += (yy.transpose() * hy * yy + &ww) * wt;
        let mut m = metric.view_mut((0, 0), (c, c));
        m += ww * wt;
    };
    for j in 0..=n_steps {
        let before = if j > 0 { steps[j].0 - steps[j - 1].0 } else { 0.0 };
        let after = if j < n_steps { steps[j + 1].0 - steps[j].0 } else { 0.0 };
        term((before + after) / 6.0, &dy[j], &point[j], &gain[j], j as f64);
        if j < n_steps {
            let ym = (&dy[j] + &dy[j + 1]) * 0.5 + (&rate[j] - &rate[j + 1]) * (after / 8.0);
            term(4.0 * after / 6.0, &ym, &half[j], &gain_mid[j], j as f64 + 0.5);
        }
    }
    quad += dy[n_steps].transpose() * &phi_yy * &dy[n_steps];
    // The least eigenvalue of quad relative to metric: metric = L Lᵀ, L⁻¹ quad L⁻ᵀ.
    let chol = nalgebra::Cholesky::new((&metric + metric.transpose()) * 0.5)
        .ok_or_else(|| Error::Singular { what: "∫ wᵀ G w (second variation)".into(), sigma_min: 0.0 })?;
    let l = chol.l();
    let linv = l
        .clone()
        .try_inverse()
        .ok_or_else(|| Error::Singular { what: "L (second variation)".into(), sigma_min: 0.0 })?;
    let c = &linv * &quad * linv.transpose();
    let e = nalgebra::SymmetricEigen::new((&c + c.transpose()) * 0.5);
    let i = e.eigenvalues.imin();
    let coef = linv.transpose() * e.eigenvectors.column(i);
    Ok(CurvatureDirection {
        times: steps.iter().map(|(t, _)| *t).collect(),
        states: steps.into_owned().into_iter().map(|(_, z)| z).collect(),
        dy: dy.iter().map(|m| m * &coef).collect(),
        dy_rate: rate.iter().map(|m| m * &coef).collect(),
        second_variation: e.eigenvalues[i],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min ½∫₀ᵀ (u² − ω²x²) dt, x' = u, x(0) = 0: H = ½u² − ½ω²x² + λu, u* = −λ, so
    /// z = (x, λ), x' = −λ, λ' = ω²x, λ(T) = 0. The zero motion is stationary; the Jacobi field
    /// from T is δx = cos ω(T − t), so a conjugate point sits at t = T − π/(2ω) when ωT > π/2
    /// (and P(ε) = ½ε²∫(ẋ² − ω²x²) < 0 along x = sin(πt/2T) there), none when ωT < π/2.
    struct Lq(f64);
    impl Rhs for Lq {
        fn dim(&self) -> usize {
            2
        }
        fn f(&self, _t: f64, z: &DVector<f64>) -> Result<DVector<f64>> {
            Ok(DVector::from_vec(vec![-z[1], self.0 * self.0 * z[0]]))
        }
        fn f_jac(&self, t: f64, z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((self.f(t, z)?, DMatrix::from_row_slice(2, 2, &[0.0, -1.0, self.0 * self.0, 0.0])))
        }
    }
    struct LqBc;
    impl Boundary for LqBc {
        fn initial(&self, z0: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::from_vec(vec![z0[0]]), DMatrix::from_row_slice(1, 2, &[1.0, 0.0])))
        }
        fn terminal(&self, zf: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::from_vec(vec![zf[1]]), DMatrix::from_row_slice(1, 2, &[0.0, 1.0])))
        }
    }

    #[test]
    fn the_jacobi_test_finds_the_closed_form_conjugate_point() {
        let times: Vec<f64> = (0..=10).map(|i| i as f64 / 10.0).collect();
        let nodes = vec![DVector::zeros(2); 11];
        // ωT = 1 < π/2: a minimum, with the margin cos(ωT) = cos 1 (the unit Jacobi field
        // (cos ω(T − t), −ω sin ω(T − t)) at t = 0).
        match conjugate_point_test(&Lq(1.0), &LqBc, &times, &nodes, 20, None).unwrap() {
            Certificate::LocalMinimum { margin } => assert!((margin - 1.0f64.cos()).abs() < 1e-6, "{margin}"),
            c => panic!("ωT = 1: {c:?}"),
        }
        // ωT = 2, 4: conjugate points at 1 − π/4 and 1 − π/8 (the last one met going back).
        for (w, tc) in [(2.0, 1.0 - std::f64::consts::PI / 4.0), (4.0, 1.0 - std::f64::consts::PI / 8.0)] {
            match conjugate_point_test(&Lq(w), &LqBc, &times, &nodes, 20, None).unwrap() {
                Certificate::ConjugatePoint { t, t_next } => {
                    assert!(
                        t <= tc + 1e-12 && tc <= t_next + 1e-12 && t_next - t < 0.0051,
                        "ω = {w}: {t}..{t_next} vs {tc}"
                    )
                }
                c => panic!("ω = {w}: {c:?}"),
            }
        }
    }

    /// The least second variation of the LQ example has the closed form 1 − (2ωT/π)² (the
    /// Rayleigh quotient of ∫(ẋ² − ω²x²) over ∫ẋ², x(0) = 0, free end, is least at
    /// x = sin(πt/2T)): negative exactly when the Jacobi test finds a conjugate point, and then
    /// along that sine.
    #[test]
    fn the_least_second_variation_is_the_closed_form_one() {
        let times: Vec<f64> = (0..=10).map(|i| i as f64 / 10.0).collect();
        let nodes = vec![DVector::zeros(2); 11];
        for w in [1.0, 2.0, 4.0] {
            let d = negative_curvature(&Lq(w), &LqBc, &times, &nodes, 20).unwrap();
            let exact = 1.0 - (2.0 * w / std::f64::consts::PI).powi(2);
            assert!(
                (d.second_variation - exact).abs() < 2e-3 * exact.abs().max(1.0),
                "ω = {w}: {} vs {exact}",
                d.second_variation
            );
            if w == 2.0 {
                // δx ∝ sin(πt/2), normalized to ∫ẋ² = 1 (w = −ẋ, G = 1).
                let a = (2.0f64).sqrt() * 2.0 / std::f64::consts::PI;
                let sign = d.dy.last().unwrap()[0].signum();
                for (t, x) in d.times.iter().zip(&d.dy) {
                    let exact = sign * a * (std::f64::consts::PI * t / 2.0).sin();
                    assert!((x[0] - exact).abs() < 2e-2 * a, "t = {t}: {} vs {exact}", x[0]);
                }
            }
        }
    }
}
