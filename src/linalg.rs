//! Small dense linear algebra, generic where derivatives must pass through it.

use crate::error::{Error, Result};
use crate::spatial::Real;
use nalgebra::{DMatrix, DVector};

/// Cholesky factor L (lower) of a symmetric positive definite matrix, A = L·Lᵀ.
#[derive(Clone, Debug)]
pub struct Cholesky<T: Real> {
    l: DMatrix<T>,
}

impl<T: Real> Cholesky<T> {
    /// Factors `a`; `what` names the matrix in the error when it is not positive definite.
    pub fn new(a: &DMatrix<T>, what: &str) -> Result<Self> {
        let n = a.nrows();
        let mut l = DMatrix::zeros(n, n);
        // Column-major: L_ik is l[k·n + i]; row j of L read across columns, column j down.
        let (src, lv) = (a.as_slice(), l.as_mut_slice());
        for j in 0..n {
            let mut d = src[j * n + j];
            for k in 0..j {
                d -= lv[k * n + j] * lv[k * n + j];
            }
            if !(d.re() > 0.0) {
                return Err(Error::NotPositiveDefinite { what: what.into(), pivot: j + 1, value: d.re() });
            }
            let d = d.sqrt();
            lv[j * n + j] = d;
            for i in j + 1..n {
                let mut s = src[j * n + i];
                for k in 0..j {
                    s -= lv[k * n + i] * lv[k * n + j];
                }
                lv[j * n + i] = s / d;
            }
        }
        Ok(Self { l })
    }

    /// The lower factor.
    pub fn l(&self) -> &DMatrix<T> {
        &self.l
    }

    /// Solves A·x = b.
    pub fn solve(&self, b: &DVector<T>) -> DVector<T> {
        let mut x = b.clone();
        self.solve_in_place(x.as_mut_slice());
        x
    }

    /// Solves A·x = b in place (`x` holds b on entry): forward then back substitution.
    fn solve_in_place(&self, x: &mut [T]) {
        let n = self.l.nrows();
        let l = self.l.as_slice();
        for i in 0..n {
            let mut s = x[i];
            for k in 0..i {
                s -= l[k * n + i] * x[k];
            }
            x[i] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let col = &l[i * n..(i + 1) * n];
            let mut s = x[i];
            for k in i + 1..n {
                s -= col[k] * x[k];
            }
            x[i] = s / col[i];
        }
    }

    /// Solves A·X = B column by column.
    pub fn solve_matrix(&self, b: &DMatrix<T>) -> DMatrix<T> {
        let mut x = b.clone();
        let n = x.nrows();
        for col in x.as_mut_slice().chunks_exact_mut(n.max(1)) {
            self.solve_in_place(col);
        }
        x
    }

    /// The inverse A⁻¹.
    pub fn inverse(&self) -> DMatrix<T> {
        self.solve_matrix(&DMatrix::identity(self.l.nrows(), self.l.nrows()))
    }

    /// det A = Π L_ii².
    pub fn determinant(&self) -> T {
        let mut d = T::one();
        for i in 0..self.l.nrows() {
            d *= self.l[(i, i)] * self.l[(i, i)];
        }
        d
    }
}

/// Singular values of an m × n matrix with m ≤ n, in descending order, by one-sided Jacobi
/// rotations of its rows (Hestenes): exact to high relative accuracy without forming A·Aᵀ.
/// This is the algorithm of the GPU kernel.
pub fn singular_values(a: &DMatrix<f64>) -> Vec<f64> {
    let (m, n) = a.shape();
    let mut rows: Vec<Vec<f64>> = (0..m).map(|i| a.row(i).iter().copied().collect()).collect();
    if m > n {
        rows = (0..n).map(|j| a.column(j).iter().copied().collect()).collect();
    }
    let k = rows.len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut norms = vec![0.0; k];
    for _sweep in 0..60 {
        // Squared row norms, recomputed each sweep and updated exactly by each rotation.
        for (nr, r) in norms.iter_mut().zip(&rows) {
            *nr = dot(r, r);
        }
        let mut rotated = false;
        for p in 0..k {
            for q in p + 1..k {
                let (alpha, beta) = (norms[p], norms[q]);
                let gamma = dot(&rows[p], &rows[q]);
                if gamma.abs() <= 1e-15 * (alpha * beta).sqrt() || gamma == 0.0 {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = if zeta == 0.0 { 1.0 } else { zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt()) };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                let (lo, hi) = rows.split_at_mut(q);
                for (x, y) in lo[p].iter_mut().zip(hi[0].iter_mut()) {
                    let (xp, yq) = (*x, *y);
                    *x = c * xp - s * yq;
                    *y = s * xp + c * yq;
                }
                norms[p] = alpha - t * gamma;
                norms[q] = beta + t * gamma;
            }
        }
        if !rotated {
            break;
        }
    }
    let mut sv: Vec<f64> = rows.iter().map(|r| r.iter().map(|x| x * x).sum::<f64>().sqrt()).collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    sv
}

/// Eigenvalues of a symmetric matrix in ascending order, by cyclic Jacobi rotations.
pub fn symmetric_eigenvalues(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut m = a.clone();
    for _sweep in 0..60 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[(i, j)].powi(2))
            .sum();
        let diag: f64 = (0..n).map(|i| m[(i, i)].powi(2)).sum();
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[(p, q)];
                if apq.abs() <= 1e-16 * (m[(p, p)] * m[(q, q)]).abs().sqrt() {
                    continue;
                }
                let theta = (m[(q, q)] - m[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[(k, p)], m[(k, q)]);
                    m[(k, p)] = c * mkp - s * mkq;
                    m[(k, q)] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[(p, k)], m[(q, k)]);
                    m[(p, k)] = c * mpk - s * mqk;
                    m[(q, k)] = s * mpk + c * mqk;
                }
            }
        }
    }
    let mut ev: Vec<f64> = (0..n).map(|i| m[(i, i)]).collect();
    ev.sort_by(f64::total_cmp);
    ev
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::SplitMix64;

    fn random(rng: &mut SplitMix64, m: usize, n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(m, n, |_, _| rng.normal())
    }

    #[test]
    fn jacobi_singular_values_match_nalgebra_svd() {
        let mut rng = SplitMix64::new(7);
        for (m, n) in [(2, 3), (3, 7), (6, 7), (6, 16), (4, 4)] {
            for _ in 0..50 {
                let a = random(&mut rng, m, n);
                let mut want: Vec<f64> = a.clone().svd(false, false).singular_values.iter().copied().collect();
                want.sort_by(|a, b| b.total_cmp(a));
                let got = singular_values(&a);
                for (g, w) in got.iter().zip(&want) {
                    assert!((g - w).abs() <= 1e-12 * want[0], "{got:?} vs {want:?}");
                }
            }
        }
    }

    #[test]
    fn jacobi_eigenvalues_match_nalgebra() {
        let mut rng = SplitMix64::new(8);
        for n in [1, 2, 3, 7, 16] {
            let b = random(&mut rng, n, n);
            let a = &b * b.transpose() + DMatrix::identity(n, n) * 1e-3;
            let mut want: Vec<f64> = a.clone().symmetric_eigen().eigenvalues.iter().copied().collect();
            want.sort_by(f64::total_cmp);
            let got = symmetric_eigenvalues(&a);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-11 * want[n - 1], "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn cholesky_solves_and_rejects_indefinite() {
        let mut rng = SplitMix64::new(9);
        let b = random(&mut rng, 5, 5);
        let a = &b * b.transpose() + DMatrix::identity(5, 5);
        let x = DVector::from_fn(5, |_, _| rng.normal());
        let ch = Cholesky::new(&a, "A").unwrap();
        assert!((ch.solve(&(&a * &x)) - &x).amax() < 1e-12);
        assert!((ch.determinant() - a.determinant()).abs() < 1e-10 * a.determinant().abs());
        let mut bad = a.clone();
        bad[(2, 2)] = -1.0;
        assert!(matches!(Cholesky::new(&bad, "A"), Err(Error::NotPositiveDefinite { .. })));
    }
}
