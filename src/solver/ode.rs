//! Fixed-step classical Runge–Kutta (RK4) with sensitivities Φ = ∂z(t₁)/∂z(t₀): either the
//! exact derivative of the discrete map, propagated through every stage with the right-hand
//! side's Jacobian, or RK4 on the variational equation along the step points at a half or a
//! quarter of the Jacobians ([`Jacobian`]).

use crate::error::Result;
use nalgebra::{DMatrix, DVector};

/// A right-hand side z' = f(t, z), with its Jacobian ∂f/∂z on request.
pub trait Rhs: Sync {
    /// Dimension.
    fn dim(&self) -> usize;
    /// f(t, z).
    fn f(&self, t: f64, z: &DVector<f64>) -> Result<DVector<f64>>;
    /// f(t, z) and ∂f/∂z.
    fn f_jac(&self, t: f64, z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)>;
}

/// How [`rk4`] computes the sensitivity Φ = ∂z(t₁)/∂z(t₀) of a segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Jacobian {
    /// The exact derivative of the discrete RK4 map: ∂f/∂z at all four stages of every step
    /// (Newton's quadratic rate on the shooting equations tests it).
    Exact,
    /// RK4 on the variational equation Φ' = (∂f/∂z) Φ along the step points, ∂f/∂z at each step
    /// point (shared by the steps on either side) and at the step's midpoint, the state there by
    /// cubic Hermite from the two ends: two Jacobians a step instead of four, and it differs from
    /// the exact one by the integrator's own O(h⁴) error (the linearization the second-variation
    /// tests read, [`conjugate_point_test`](super::conjugate_point_test)). A Newton matrix for
    /// the simplified-Newton steps, which converge at the rate of its relative error.
    Linearized,
    /// [`Linearized`](Self::Linearized) on pairs of steps where the step count is even (else as
    /// it): RK4 on the variational equation with step 2h, ∂f/∂z at the step points only, the
    /// pair's middle step point as the midpoint. One Jacobian a step, and 16 times the error of
    /// `Linearized` (still O(h⁴)); a Newton matrix whose simplified-Newton steps
    /// [`shoot`](super::shoot) checks, building a `Linearized` one where they fail.
    Pairs,
}

/// The result of integrating one segment.
#[derive(Clone, Debug)]
pub struct Segment {
    /// z(t₁).
    pub end: DVector<f64>,
    /// ∂z(t₁)/∂z(t₀), when requested.
    pub sensitivity: Option<DMatrix<f64>>,
    /// (t, z) at every step, start included, when requested.
    pub samples: Vec<(f64, DVector<f64>)>,
}

/// Integrates z' = f(t, z) from (t₀, z₀) to t₁ in `steps` RK4 steps, with the sensitivity when
/// `sensitivity` says how.
pub fn rk4(
    rhs: &dyn Rhs,
    t0: f64,
    t1: f64,
    z0: &DVector<f64>,
    steps: usize,
    sensitivity: Option<Jacobian>,
    record: bool,
) -> Result<Segment> {
    let Some(jacobian) = sensitivity else {
        return integrate(rhs, t0, t1, z0, steps, record);
    };
    // `Pairs` needs an even step count; on an odd one it is `Linearized`.
    let jacobian =
        if jacobian == Jacobian::Pairs && !steps.is_multiple_of(2) { Jacobian::Linearized } else { jacobian };
    let h = (t1 - t0) / steps as f64;
    let n = rhs.dim();
    let mut z = z0.clone();
    let mut pm = DMatrix::identity(n, n);
    let (mut stage, mut acc, mut x) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n), DMatrix::zeros(n, n));
    let mut samples = Vec::new();
    if record {
        samples.push((t0, z.clone()));
    }
    // f and ∂f/∂z at the current step point (the linearized sensitivities').
    let mut here = if jacobian == Jacobian::Exact { None } else { Some(rhs.f_jac(t0, &z)?) };
    // ∂f/∂z at the first step point of the current pair (`Pairs`).
    let mut pair_start: Option<DMatrix<f64>> = None;
    for s in 0..steps {
        let t = t0 + h * s as f64;
        match jacobian {
            Jacobian::Pairs => {
                let (k1, a) = here.take().expect("the step point's Jacobian");
                z = step(rhs, t, h, &z, &k1)?;
                let (f1, a1) = rhs.f_jac(t + h, &z)?;
                match pair_start.take() {
                    None => pair_start = Some(a),
                    Some(a0) => propagate(&mut pm, 2.0 * h, [&a0, &a, &a, &a1], (&mut stage, &mut acc, &mut x)),
                }
                here = Some((f1, a1));
            }
            Jacobian::Exact => {
                // Φ' = AΦ through the same four stages: T_i = A_i (Φ + c_i h T_{i−1}).
                let (k1, a1) = rhs.f_jac(t, &z)?;
                let (k2, a2) = rhs.f_jac(t + h / 2.0, &(&z + &k1 * (h / 2.0)))?;
                let (k3, a3) = rhs.f_jac(t + h / 2.0, &(&z + &k2 * (h / 2.0)))?;
                let (k4, a4) = rhs.f_jac(t + h, &(&z + &k3 * h))?;
                propagate(&mut pm, h, [&a1, &a2, &a3, &a4], (&mut stage, &mut acc, &mut x));
                z += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            }
            Jacobian::Linearized => {
                let (k1, a0) = here.take().expect("the step point's Jacobian");
                let next = step(rhs, t, h, &z, &k1)?;
                let (f1, a1) = rhs.f_jac(t + h, &next)?;
                let mid = (&z + &next) * 0.5 + (&k1 - &f1) * (h / 8.0);
                let am = rhs.f_jac(t + h / 2.0, &mid)?.1;
                propagate(&mut pm, h, [&a0, &am, &am, &a1], (&mut stage, &mut acc, &mut x));
                z = next;
                here = Some((f1, a1));
            }
        }
        if record {
            samples.push((t + h, z.clone()));
        }
    }
    Ok(Segment { end: z, sensitivity: Some(pm), samples })
}

/// [`rk4`] without sensitivities: the residual-only integrations (Newton's damping test, the
/// chord refinement), a function of its own so that profiles tell them apart.
#[inline(never)]
fn integrate(rhs: &dyn Rhs, t0: f64, t1: f64, z0: &DVector<f64>, steps: usize, record: bool) -> Result<Segment> {
    let h = (t1 - t0) / steps as f64;
    let mut z = z0.clone();
    let mut samples = Vec::new();
    if record {
        samples.push((t0, z.clone()));
    }
    for s in 0..steps {
        let t = t0 + h * s as f64;
        z = step(rhs, t, h, &z, &rhs.f(t, &z)?)?;
        if record {
            samples.push((t + h, z.clone()));
        }
    }
    Ok(Segment { end: z, sensitivity: None, samples })
}

/// One RK4 step of z' = f(t, z) from (t, z), given k₁ = f(t, z): z + h/6 (k₁ + 2k₂ + 2k₃ + k₄).
fn step(rhs: &dyn Rhs, t: f64, h: f64, z: &DVector<f64>, k1: &DVector<f64>) -> Result<DVector<f64>> {
    let k2 = rhs.f(t + h / 2.0, &(z + k1 * (h / 2.0)))?;
    let k3 = rhs.f(t + h / 2.0, &(z + &k2 * (h / 2.0)))?;
    let k4 = rhs.f(t + h, &(z + &k3 * h))?;
    Ok(z + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0))
}

/// Φ ← Φ + h/6 (T₁ + 2T₂ + 2T₃ + T₄), T₁ = A₁Φ, T_i = A_i (Φ + c_i h T_{i−1}) (c = ½, ½, 1): one
/// RK4 step of Φ' = AΦ with A at the four stages; `work` holds three n × n scratch matrices.
fn propagate(
    pm: &mut DMatrix<f64>,
    h: f64,
    a: [&DMatrix<f64>; 4],
    (stage, acc, x): (&mut DMatrix<f64>, &mut DMatrix<f64>, &mut DMatrix<f64>),
) {
    gemm(a[0], pm, stage);
    acc.copy_from(stage);
    for (ai, c) in [(a[1], 0.5), (a[2], 0.5), (a[3], 1.0)] {
        x.copy_from(pm);
        axpy(x, c * h, stage);
        gemm(ai, x, stage);
        axpy(acc, if c == 1.0 { 1.0 } else { 2.0 }, stage);
    }
    axpy(pm, h / 6.0, acc);
}

/// y += α·x, entrywise.
fn axpy(y: &mut DMatrix<f64>, alpha: f64, x: &DMatrix<f64>) {
    y.iter_mut().zip(x.iter()).for_each(|(a, b)| *a += alpha * b);
}

/// c = a·b for square column-major matrices of one size, by the blocked kernel of
/// `matrixmultiply` (nalgebra's generic product is several times slower at these sizes).
fn gemm(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &mut DMatrix<f64>) {
    let n = a.nrows();
    debug_assert!(a.ncols() == n && b.nrows() == n && b.ncols() == n && c.nrows() == n && c.ncols() == n);
    // SAFETY: all three are n × n, contiguous, column-major (row stride 1, column stride n), and
    // `c` is a distinct, exclusively borrowed buffer.
    unsafe {
        matrixmultiply::dgemm(
            n,
            n,
            n,
            1.0,
            a.as_ptr(),
            1,
            n as isize,
            b.as_ptr(),
            1,
            n as isize,
            0.0,
            c.as_mut_ptr(),
            1,
            n as isize,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// z' = A z + (sin t, 0): the exact flow and its sensitivity e^{A h} are known.
    struct Linear;
    impl Rhs for Linear {
        fn dim(&self) -> usize {
            2
        }
        fn f(&self, t: f64, z: &DVector<f64>) -> Result<DVector<f64>> {
            Ok(DVector::from_vec(vec![z[1] + t.sin(), -4.0 * z[0]]))
        }
        fn f_jac(&self, t: f64, z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((self.f(t, z)?, DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, 0.0])))
        }
    }

    #[test]
    fn rk4_sensitivity_is_the_exact_flow_derivative_of_a_linear_system() {
        let z0 = DVector::from_vec(vec![0.3, -0.2]);
        // Flow of the homogeneous part: rotation-like with ω = 2; for a linear system both
        // sensitivities are RK4 of the same variational equation.
        let (c, s) = (2.0f64.cos(), 2.0f64.sin());
        let phi = DMatrix::from_row_slice(2, 2, &[c, s / 2.0, -2.0 * s, c]);
        for jac in [Jacobian::Exact, Jacobian::Linearized, Jacobian::Pairs] {
            let seg = rk4(&Linear, 0.0, 1.0, &z0, 200, Some(jac), false).unwrap();
            assert!((seg.sensitivity.unwrap() - &phi).amax() < 1e-8, "{jac:?}");
            // Particular solution by variation of constants, checked against a fine reference run.
            let fine = rk4(&Linear, 0.0, 1.0, &z0, 4000, None, false).unwrap();
            assert!((seg.end - fine.end).amax() < 1e-9);
        }
    }

    /// The pendulum z' = (z₁, −sin z₀), whose flow derivative has no closed form.
    struct Pendulum;
    impl Rhs for Pendulum {
        fn dim(&self) -> usize {
            2
        }
        fn f(&self, _t: f64, z: &DVector<f64>) -> Result<DVector<f64>> {
            Ok(DVector::from_vec(vec![z[1], -z[0].sin()]))
        }
        fn f_jac(&self, t: f64, z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((self.f(t, z)?, DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -z[0].cos(), 0.0])))
        }
    }

    #[test]
    fn both_sensitivities_are_fourth_order_in_the_step_on_a_nonlinear_system() {
        // Against central differences of a 4000-step run (the flow to 1e-13), over a swing of
        // 2 rad: the exact sensitivity is the derivative of its own discrete map (to the
        // differences' 1e-9), the linearized one converges to the flow's derivative at h⁴
        // (16× less error at half the step).
        let z0 = DVector::from_vec(vec![2.0, 0.0]);
        let flow = |z: &DVector<f64>, steps| rk4(&Pendulum, 0.0, 3.0, z, steps, None, false).unwrap().end;
        let derivative = |steps| {
            let d = 1e-6;
            DMatrix::from_fn(2, 2, |i, k| {
                let mut e = DVector::zeros(2);
                e[k] = d;
                (flow(&(&z0 + &e), steps)[i] - flow(&(&z0 - &e), steps)[i]) / (2.0 * d)
            })
        };
        let exact = rk4(&Pendulum, 0.0, 3.0, &z0, 30, Some(Jacobian::Exact), false).unwrap().sensitivity.unwrap();
        assert!((&exact - derivative(30)).amax() < 1e-8, "{exact}");
        let truth = derivative(4000);
        let error = |steps, jac| {
            let lin = rk4(&Pendulum, 0.0, 3.0, &z0, steps, Some(jac), false).unwrap();
            (lin.sensitivity.unwrap() - &truth).amax()
        };
        let (e30, e60) = (error(30, Jacobian::Linearized), error(60, Jacobian::Linearized));
        eprintln!("linearized sensitivity: error {e30:.3e} at 30 steps, {e60:.3e} at 60, ratio {:.2}", e30 / e60);
        assert!(e30 < 1e-3 && (12.0..20.0).contains(&(e30 / e60)), "{e30:e} {e60:e}");
        // On pairs of steps: the same at twice the step (16× the error at h⁴), and on an odd
        // step count the same as `Linearized`.
        let (p60, p120) = (error(60, Jacobian::Pairs), error(120, Jacobian::Pairs));
        eprintln!("on pairs: error {p60:.3e} at 60 steps, {p120:.3e} at 120, ratio {:.2}", p60 / p120);
        assert!((12.0..20.0).contains(&(p60 / p120)), "{p60:e} {p120:e}");
        assert!((p60 / e30 - 1.0).abs() < 0.2, "{p60:e} against {e30:e}");
        assert_eq!(error(31, Jacobian::Pairs), error(31, Jacobian::Linearized));
    }
}
