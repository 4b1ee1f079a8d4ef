//! Banded LU with partial pivoting (the algorithm of LAPACK's `dgbtrf`/`dgbtrs`), for the
//! almost-block-diagonal Newton systems of multiple shooting.

use crate::error::{Error, Result};

/// A square band matrix with `kl` sub- and `ku` super-diagonals, stored with `kl` extra rows of
/// room for the fill-in of pivoting.
#[derive(Clone, Debug)]
pub struct BandMatrix {
    n: usize,
    kl: usize,
    ku: usize,
    /// Column-major band storage: entry (i, j) at `data[j * ld + (kl + ku + i − j)]`.
    data: Vec<f64>,
    ld: usize,
}

impl BandMatrix {
    /// A zero n × n band matrix.
    pub fn zeros(n: usize, kl: usize, ku: usize) -> Self {
        let ld = 2 * kl + ku + 1;
        Self { n, kl, ku, data: vec![0.0; ld * n], ld }
    }

    /// Dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    fn idx(&self, i: usize, j: usize) -> usize {
        j * self.ld + (self.kl + self.ku + i - j)
    }

    /// True when (i, j) lies inside the declared band.
    pub fn in_band(&self, i: usize, j: usize) -> bool {
        i <= j + self.kl && j <= i + self.ku
    }

    /// Sets entry (i, j), which must lie in the band.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        assert!(self.in_band(i, j), "entry ({i}, {j}) outside the band ({}, {})", self.kl, self.ku);
        let k = self.idx(i, j);
        self.data[k] = v;
    }

    /// Entry (i, j) (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        if self.in_band(i, j) { self.data[self.idx(i, j)] } else { 0.0 }
    }

    /// Multiplies by a vector (for residual checks).
    pub fn mul(&self, x: &[f64]) -> Vec<f64> {
        (0..self.n)
            .map(|i| {
                let lo = i.saturating_sub(self.kl);
                let hi = (i + self.ku + 1).min(self.n);
                (lo..hi).map(|j| self.get(i, j) * x[j]).sum()
            })
            .collect()
    }

    /// Solves A·x = b ([`BandMatrix::factor`], then [`BandLu::solve`]).
    pub fn solve(&self, b: &[f64]) -> Result<Vec<f64>> {
        Ok(self.factor()?.solve(b))
    }

    /// The LU factors (`dgbtrf`): row and column equilibration (each row, then each column,
    /// scaled to a largest entry of 1), then LU with partial pivoting within the band. Factor
    /// once, solve for many right-hand sides ([`BandLu::solve`], `dgbtrs`).
    pub fn factor(&self) -> Result<BandLu> {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let mut a = self.clone();
        let mut rs = vec![0.0f64; n];
        let mut cs = vec![0.0f64; n];
        for j in 0..n {
            for i in j.saturating_sub(ku)..(j + kl + 1).min(n) {
                rs[i] = rs[i].max(a.get(i, j).abs());
            }
        }
        for r in rs.iter_mut() {
            *r = if *r > 0.0 { 1.0 / *r } else { 1.0 };
        }
        for j in 0..n {
            for i in j.saturating_sub(ku)..(j + kl + 1).min(n) {
                cs[j] = cs[j].max((a.get(i, j) * rs[i]).abs());
            }
        }
        for c in cs.iter_mut() {
            *c = if *c > 0.0 { 1.0 / *c } else { 1.0 };
        }
        for j in 0..n {
            for i in j.saturating_sub(ku)..(j + kl + 1).min(n) {
                let k = a.idx(i, j);
                a.data[k] *= rs[i] * cs[j];
            }
        }
        let mut pivots = vec![0usize; n];
        let kv = kl + ku; // upper bandwidth of U after pivoting
        for j in 0..n {
            // Pivot: largest |a(i, j)| for i in j..=j+kl.
            let last = (j + kl).min(n - 1);
            let mut p = j;
            let mut best = 0.0;
            for i in j..=last {
                let v = a.data[a.idx_fill(i, j)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if !(best > 1e-300) {
                return Err(Error::Singular { what: "the multiple-shooting Newton matrix".into(), sigma_min: best });
            }
            pivots[j] = p;
            let jmax = (j + kv).min(n - 1);
            if p != j {
                for c in j..=jmax {
                    let (ia, ib) = (a.idx_fill(j, c), a.idx_fill(p, c));
                    a.data.swap(ia, ib);
                }
            }
            let piv = a.data[a.idx_fill(j, j)];
            for i in j + 1..=last {
                let k = a.idx_fill(i, j);
                let l = a.data[k] / piv;
                a.data[k] = l;
                if l == 0.0 {
                    continue;
                }
                for c in j + 1..=jmax {
                    let (src, dst) = (a.idx_fill(j, c), a.idx_fill(i, c));
                    a.data[dst] -= l * a.data[src];
                }
            }
        }
        Ok(BandLu { lu: a, pivots, rs, cs })
    }

    /// Index of (i, j) allowing the fill-in rows above the declared upper band.
    fn idx_fill(&self, i: usize, j: usize) -> usize {
        debug_assert!(i <= j + self.kl && j <= i + self.kl + self.ku);
        j * self.ld + (self.kl + self.ku + i - j)
    }
}

/// The LU factors of an equilibrated [`BandMatrix`] ([`BandMatrix::factor`]).
#[derive(Clone, Debug)]
pub struct BandLu {
    /// L below the diagonal (multipliers), U on and above it (bandwidth kl + ku).
    lu: BandMatrix,
    /// Row exchanged with row j at step j.
    pivots: Vec<usize>,
    /// Row scales.
    rs: Vec<f64>,
    /// Column scales.
    cs: Vec<f64>,
}

impl BandLu {
    /// Solves A·x = b with the factors (`dgbtrs`).
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let a = &self.lu;
        let (n, kl, kv) = (a.n, a.kl, a.kl + a.ku);
        let mut x: Vec<f64> = b.iter().zip(&self.rs).map(|(v, r)| v * r).collect();
        for j in 0..n {
            x.swap(j, self.pivots[j]);
            let last = (j + kl).min(n - 1);
            for i in j + 1..=last {
                x[i] -= a.data[a.idx_fill(i, j)] * x[j];
            }
        }
        // Back substitution with U (bandwidth kv).
        for j in (0..n).rev() {
            let jmax = (j + kv).min(n - 1);
            let mut s = x[j];
            for c in j + 1..=jmax {
                s -= a.data[a.idx_fill(j, c)] * x[c];
            }
            x[j] = s / a.data[a.idx_fill(j, j)];
        }
        x.iter().zip(&self.cs).map(|(v, c)| v * c).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::SplitMix64;

    #[test]
    fn banded_solve_matches_dense_lu_with_pivoting() {
        let mut rng = SplitMix64::new(3);
        for (n, kl, ku) in [(1, 0, 0), (5, 1, 1), (40, 5, 7), (60, 11, 11), (30, 0, 4)] {
            let mut a = BandMatrix::zeros(n, kl, ku);
            let mut dense = nalgebra::DMatrix::zeros(n, n);
            for i in 0..n {
                for j in 0..n {
                    if a.in_band(i, j) {
                        // Small diagonal entries force row exchanges.
                        let v = if i == j { 1e-3 * rng.normal() } else { rng.normal() };
                        a.set(i, j, v);
                        dense[(i, j)] = v;
                    }
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let x = a.solve(&b).unwrap();
            let want = dense.clone().lu().solve(&nalgebra::DVector::from_column_slice(&b)).unwrap();
            let err = x.iter().zip(want.iter()).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            assert!(err < 1e-8 * (1.0 + want.amax()), "n = {n}: {err}");
            let r = a.mul(&x);
            let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(r.iter().zip(&b).all(|(p, q)| (p - q).abs() < 1e-10 * (1.0 + xmax)), "residual");
        }
    }
}
