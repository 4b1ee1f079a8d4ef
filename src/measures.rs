//! Dexterity measures (§3.2.1, §4.2.1): M1–M4 of the Jacobian, the dynamic conditioning index,
//! cond(M), dynamic manipulability, the generalized inertia ellipsoid, and exact gradients.

use crate::dynamics::seeded;
use crate::error::{Error, Result};
use crate::kinematics::{forward, measure_jacobian};
use crate::linalg::{Cholesky, singular_values, symmetric_eigenvalues};
use crate::robot::Robot;
use crate::spatial::{Real, lift};
use nalgebra::{DMatrix, DVector};

/// One of the kinematic dexterity measures of §3.2.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Measure {
    /// Manipulability Π σᵢ = √det(J Jᵀ) (3.7), maximized.
    M1,
    /// Condition number σ₁/σ_m (3.9), minimized.
    M2,
    /// Kim–Khosla isotropy (Π σᵢ²)^(1/m) / ((1/m) Σ σᵢ²) (3.10), in (0, 1], maximized.
    M3,
    /// Smallest singular value σ_m (3.11), maximized.
    M4,
}

impl Measure {
    /// All four, in order.
    pub const ALL: [Measure; 4] = [Measure::M1, Measure::M2, Measure::M3, Measure::M4];

    /// `m1` … `m4`.
    pub fn name(self) -> &'static str {
        match self {
            Measure::M1 => "m1",
            Measure::M2 => "m2",
            Measure::M3 => "m3",
            Measure::M4 => "m4",
        }
    }

    /// Parses `m1` … `m4`.
    pub fn parse(s: &str) -> Result<Measure> {
        Measure::ALL
            .into_iter()
            .find(|m| m.name() == s.to_ascii_lowercase())
            .ok_or_else(|| Error::invalid("measure", format!("`{s}` is not one of m1, m2, m3, m4")))
    }

    /// True for the measures that are better when larger (M1, M3, M4).
    pub fn maximized(self) -> bool {
        self != Measure::M2
    }

    /// The measure's value from the singular values (descending).
    pub fn from_singular_values(self, sv: &[f64]) -> f64 {
        let m = sv.len() as f64;
        let smin = *sv.last().unwrap_or(&0.0);
        match self {
            Measure::M1 => sv.iter().product(),
            Measure::M2 => {
                if smin > 0.0 {
                    sv[0] / smin
                } else {
                    f64::INFINITY
                }
            }
            Measure::M3 => {
                let sum: f64 = sv.iter().map(|s| s * s).sum();
                if smin <= 0.0 || sum <= 0.0 {
                    0.0
                } else {
                    let log_geo = 2.0 / m * sv.iter().map(|s| s.ln()).sum::<f64>();
                    log_geo.exp() / (sum / m)
                }
            }
            Measure::M4 => smin,
        }
    }
}

/// M1–M4 of one Jacobian.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct KinematicMeasures {
    /// σ₁ ≥ … ≥ σ_m.
    pub singular_values: Vec<f64>,
    /// Manipulability (3.7).
    pub m1: f64,
    /// Condition number (3.9); +∞ at a singularity.
    pub m2: f64,
    /// Kim–Khosla isotropy (3.10).
    pub m3: f64,
    /// Smallest singular value (3.11).
    pub m4: f64,
}

impl KinematicMeasures {
    /// The measures of an m × n Jacobian (m ≤ n).
    pub fn of(j: &DMatrix<f64>) -> Self {
        let sv = singular_values(j);
        Self {
            m1: Measure::M1.from_singular_values(&sv),
            m2: Measure::M2.from_singular_values(&sv),
            m3: Measure::M3.from_singular_values(&sv),
            m4: Measure::M4.from_singular_values(&sv),
            singular_values: sv,
        }
    }

    /// The value of one measure.
    pub fn get(&self, m: Measure) -> f64 {
        match m {
            Measure::M1 => self.m1,
            Measure::M2 => self.m2,
            Measure::M3 => self.m3,
            Measure::M4 => self.m4,
        }
    }
}

/// Diagonal DCI weights Q (4.9), n(n+1)/2 entries; `None` means Q = I.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct DciWeights(pub Option<Vec<f64>>);

impl DciWeights {
    /// Q = I.
    pub fn identity() -> Self {
        Self(None)
    }

    fn weight(&self, k: usize) -> f64 {
        self.0.as_ref().map_or(1.0, |w| w[k])
    }
}

/// The dynamic conditioning index μ = ½ ηᵀ Q η (4.9): E = M − (tr M / n) I (4.10–4.11), η the
/// upper-triangular entries of E row by row (4.12).
pub fn dci<T: Real>(m: &DMatrix<T>, q: &DciWeights) -> T {
    let n = m.nrows();
    let eps = m.trace() / lift(n as f64);
    let mut mu = T::zero();
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            let e = if i == j { m[(i, j)] - eps } else { m[(i, j)] };
            mu += e * e * lift(0.5 * q.weight(k));
            k += 1;
        }
    }
    mu
}

/// The coefficients C of ∇μ as a linear form in ∂M/∂q_k: ∂μ/∂q_k = Σ_{i≤j} C_ij ∂M_ij/∂q_k
/// (4.9–4.12), with C_ij = Q_ij E_ij above the diagonal and C_ii = Q_ii E_ii − (Σ_l Q_ll E_ll)/n
/// (the trace part of E moves with every diagonal entry). Upper triangle; zeros below.
fn dci_coefficients<T: Real>(m: &DMatrix<T>, q: &DciWeights) -> DMatrix<T> {
    let n = m.nrows();
    let mean = m.trace() / lift::<T>(n as f64);
    let mut c = DMatrix::zeros(n, n);
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            c[(i, j)] = if i == j { m[(i, j)] - mean } else { m[(i, j)] } * lift(q.weight(k));
            k += 1;
        }
    }
    let diag = (0..n).fold(T::zero(), |acc, i| acc + c[(i, i)]) / lift::<T>(n as f64);
    for i in 0..n {
        c[(i, i)] -= diag;
    }
    c
}

/// ∇μ at a configuration whose frames and world inertias are known: ∂μ/∂q_k = Σ_{i≤j} C_ij
/// ∂M_ij/∂q_k with C_ij = Q_ij E_ij above the diagonal and C_ii = Q_ii E_ii − (Σ_l Q_ll E_ll)/n,
/// contracted with ∂M/∂q in O(n²) spatial products
/// ([`mass_matrix_derivatives_contracted`](crate::dynamics::mass_matrix_derivatives_contracted)),
/// without forming the n matrices ∂M/∂q_k. Generic, so dual numbers through it give ∇²μ.
pub fn dci_gradient_with<T: Real>(
    robot: &Robot,
    chain: &crate::kinematics::Chain<T>,
    bodies: &[crate::dynamics::WorldInertia<T>],
    m: &DMatrix<T>,
    q: &DciWeights,
) -> Vec<T> {
    crate::dynamics::mass_matrix_derivatives_contracted(robot, chain, bodies, &dci_coefficients(m, q))
}

/// cond(M) = λmax/λmin of a symmetric positive definite matrix (+∞ if singular).
pub fn condition_number_spd(m: &DMatrix<f64>) -> f64 {
    let ev = symmetric_eigenvalues(m);
    let (lo, hi) = (ev[0], ev[ev.len() - 1]);
    if lo > 0.0 { hi / lo } else { f64::INFINITY }
}

/// Dynamic manipulability √det(J (MᵀM)⁻¹ Jᵀ) = Π σᵢ(J M⁻¹) (4.4, 4.8).
pub fn dynamic_manipulability(j: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<f64> {
    let jm = Cholesky::new(m, "mass matrix")?.solve_matrix(&j.transpose()).transpose();
    Ok(singular_values(&jm).iter().product())
}

/// The generalized inertia tensor Mx = (J M⁻¹ Jᵀ)⁻¹ (4.2).
pub fn inertia_ellipsoid(j: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let minv_jt = Cholesky::new(m, "mass matrix")?.solve_matrix(&j.transpose());
    let a = j * minv_jt;
    let sigma_min = singular_values(j).last().copied().unwrap_or(0.0);
    Cholesky::new(&a, "J M⁻¹ Jᵀ")
        .map(|c| c.inverse())
        .map_err(|_| Error::Singular { what: "J M⁻¹ Jᵀ".into(), sigma_min })
}

/// Exact gradient of a kinematic measure with respect to q, from dσᵢ = uᵢᵀ (∂J/∂q_k) vᵢ.
///
/// Exact wherever the measure is differentiable: everywhere off singularities for M1 and M3
/// (repeated singular values included), and where σ₁ and σ_m are simple for M2 and M4.
pub fn measure_gradient(robot: &Robot, q: &[f64], measure: Measure) -> Result<DVector<f64>> {
    let j = measure_jacobian(robot, &forward(robot, q));
    let dj: Vec<DMatrix<f64>> =
        (0..robot.dof()).map(|k| measure_jacobian(robot, &forward(robot, &seeded(q, k))).map(|x| x.eps)).collect();
    measure_gradient_from(&j, &dj, measure)
}

/// [`measure_gradient`] from the Jacobian J and its partial derivatives ∂J/∂q_k.
pub fn measure_gradient_from(j: &DMatrix<f64>, dj: &[DMatrix<f64>], measure: Measure) -> Result<DVector<f64>> {
    let m = j.nrows();
    let svd = j.clone().svd(true, true);
    let (u, vt) = (svd.u.as_ref().expect("u"), svd.v_t.as_ref().expect("v"));
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sv: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let smin = sv[m - 1];
    if smin <= 1e-12 * sv[0].max(1e-300) && measure != Measure::M4 {
        return Err(Error::Singular { what: format!("the gradient of {}", measure.name()), sigma_min: smin });
    }
    let value = measure.from_singular_values(&sv);
    let mut grad = DVector::zeros(dj.len());
    for (k, djk) in dj.iter().enumerate() {
        let ds: Vec<f64> = order.iter().map(|&i| (u.column(i).transpose() * djk * vt.row(i).transpose())[0]).collect();
        let rel: f64 = ds.iter().zip(&sv).map(|(d, s)| d / s).sum();
        grad[k] = match measure {
            Measure::M1 => value * rel,
            Measure::M2 => value * (ds[0] / sv[0] - ds[m - 1] / smin),
            Measure::M3 => {
                let sum2: f64 = sv.iter().map(|s| s * s).sum();
                let dsum2: f64 = ds.iter().zip(&sv).map(|(d, s)| 2.0 * s * d).sum();
                value * (2.0 / m as f64 * rel - dsum2 / sum2)
            }
            Measure::M4 => ds[m - 1],
        };
    }
    Ok(grad)
}

/// Exact gradient ∇μ(q) of the DCI ([`dci_gradient_with`]).
pub fn dci_gradient(robot: &Robot, q: &[f64], weights: &DciWeights) -> DVector<f64> {
    let chain = crate::kinematics::forward(robot, q);
    let bodies = crate::dynamics::world_inertias(robot, &chain);
    let m = crate::dynamics::mass_matrix_with(robot, &chain, &bodies);
    DVector::from_vec(dci_gradient_with(robot, &chain, &bodies, &m, weights))
}
