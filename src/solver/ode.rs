//! Fixed-step classical Runge–Kutta (RK4) with exact sensitivities of the discrete map:
//! Φ = ∂z(t₁)/∂z(t₀) propagated through every stage with the right-hand side's Jacobian, so that
//! Newton's method on shooting equations sees the exact derivative of what it solves.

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

/// The result of integrating one segment.
#[derive(Clone, Debug)]
pub struct Segment {
    /// z(t₁).
    pub end: DVector<f64>,
    /// ∂z(t₁)/∂z(t₀), when requested.
    pub sensitivity: Option<DMatrix<f64>>,
    /// (t, z) at every step, start included, when requested.
    pub samples: Vec<(f64, DVector<f64>)>,
    /// ∂z(t)/∂z(t₀) at every step, start included, when both sensitivities and samples are
    /// requested (the fine grid of the conjugate-point test).
    pub step_sensitivities: Vec<DMatrix<f64>>,
}

/// Integrates z' = f(t, z) from (t₀, z₀) to t₁ in `steps` RK4 steps.
pub fn rk4(
    rhs: &dyn Rhs,
    t0: f64,
    t1: f64,
    z0: &DVector<f64>,
    steps: usize,
    sensitivity: bool,
    record: bool,
) -> Result<Segment> {
    let h = (t1 - t0) / steps as f64;
    let n = rhs.dim();
    let mut z = z0.clone();
    let mut p = if sensitivity { Some(DMatrix::identity(n, n)) } else { None };
    let (mut stage, mut acc, mut x) = if sensitivity {
        (DMatrix::zeros(n, n), DMatrix::zeros(n, n), DMatrix::zeros(n, n))
    } else {
        (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0), DMatrix::zeros(0, 0))
    };
    let mut samples = Vec::new();
    let mut step_sensitivities = Vec::new();
    if record {
        samples.push((t0, z.clone()));
        if let Some(pm) = &p {
            step_sensitivities.push(pm.clone());
        }
    }
    for s in 0..steps {
        let t = t0 + h * s as f64;
        if let Some(pm) = p.as_mut() {
            // Φ' = AΦ through the same four stages: T_i = A_i (Φ + c_i h T_{i−1}).
            let (k1, a1) = rhs.f_jac(t, &z)?;
            let (k2, a2) = rhs.f_jac(t + h / 2.0, &(&z + &k1 * (h / 2.0)))?;
            let (k3, a3) = rhs.f_jac(t + h / 2.0, &(&z + &k2 * (h / 2.0)))?;
            let (k4, a4) = rhs.f_jac(t + h, &(&z + &k3 * h))?;
            gemm(&a1, pm, &mut stage);
            acc.copy_from(&stage);
            for (a, c) in [(&a2, 0.5), (&a3, 0.5), (&a4, 1.0)] {
                x.copy_from(pm);
                axpy(&mut x, c * h, &stage);
                gemm(a, &x, &mut stage);
                axpy(&mut acc, if c == 1.0 { 1.0 } else { 2.0 }, &stage);
            }
            axpy(pm, h / 6.0, &acc);
            z += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        } else {
            let k1 = rhs.f(t, &z)?;
            let k2 = rhs.f(t + h / 2.0, &(&z + &k1 * (h / 2.0)))?;
            let k3 = rhs.f(t + h / 2.0, &(&z + &k2 * (h / 2.0)))?;
            let k4 = rhs.f(t + h, &(&z + &k3 * h))?;
            z += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        if record {
            samples.push((t + h, z.clone()));
            if let Some(pm) = &p {
                step_sensitivities.push(pm.clone());
            }
        }
    }
    Ok(Segment { end: z, sensitivity: p, samples, step_sensitivities })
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
        let seg = rk4(&Linear, 0.0, 1.0, &z0, 200, true, false).unwrap();
        // Flow of the homogeneous part: rotation-like with ω = 2.
        let (c, s) = (2.0f64.cos(), 2.0f64.sin());
        let phi = DMatrix::from_row_slice(2, 2, &[c, s / 2.0, -2.0 * s, c]);
        assert!((seg.sensitivity.unwrap() - phi).amax() < 1e-8);
        // Particular solution by variation of constants, checked against a fine reference run.
        let fine = rk4(&Linear, 0.0, 1.0, &z0, 4000, false, false).unwrap();
        assert!((seg.end - fine.end).amax() < 1e-9);
    }
}
