//! The local redundancy-resolution baselines of chapter 2, as velocity-level resolution along the
//! path with drift correction: q̇ = G(q)·(ẋ_d − K·e) (+ a null-space term), integrated by RK4.
//!
//! The task velocity is in the coordinates of the task error e (SPEC §5): (ṗ, L·ω) for a pose, and
//! J is the matching task Jacobian [J_v; L·J_ω].

use crate::dynamics::mass_matrix;
use crate::error::{Error, Result};
use crate::kinematics::{Chain, forward};
use crate::measures::{Measure, measure_gradient};
use crate::robot::{Robot, Task};
use crate::trajectory::{Target, TaskPath};
use nalgebra::{DMatrix, DVector};

/// Weighting of the weighted pseudoinverse (2.8).
#[derive(Clone, Debug, PartialEq)]
pub enum Weighting {
    /// W = M(q): the kinetic-energy metric.
    Mass,
    /// W = diag(w).
    Diagonal(Vec<f64>),
}

/// A local method (SPEC §3).
#[derive(Clone, Debug, PartialEq)]
pub enum LocalMethod {
    /// Pseudoinverse q̇ = J⁺v (2.5).
    Pinv,
    /// Weighted pseudoinverse q̇ = W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹v (2.8).
    WeightedPinv(Weighting),
    /// Gradient projection q̇ = J⁺v + k(I − J⁺J)∇h (2.10–2.13), h = ±measure (maximized).
    GradientProjection {
        /// The measure h follows (signed so that it is maximized).
        measure: Measure,
        /// Gain k (> 0).
        gain: f64,
    },
    /// Dubey–Euler–Babcock (2.28–2.30), no pseudoinverse; needs n = m + 1.
    DubeyEulerBabcock {
        /// The measure h.
        measure: Measure,
        /// Gain k.
        gain: f64,
    },
    /// Damped least squares q̇ = (JᵀJ + ωI)⁻¹Jᵀv (2.33) with fixed ω.
    Dls {
        /// ω (W₂ = ω I).
        damping: f64,
    },
    /// Nakamura–Hanafusa (2.35): ω = ω₀(1 − w/w₀)² for w < w₀, else 0; w = manipulability.
    NakamuraHanafusa {
        /// ω₀, the damping at a singularity.
        omega0: f64,
        /// w₀, the manipulability threshold.
        w0: f64,
    },
    /// Kelmar–Khosla (2.37): ω = ω₀(1 − w_{k+1}/w_k)² when w_{k+1}/w_k < ζ, else 0.
    KelmarKhosla {
        /// ω₀.
        omega0: f64,
        /// ζ.
        zeta: f64,
    },
    /// Chan–Lawrence (2.38): ω = ω₀ q̇ᵀq̇ (previous step).
    ChanLawrence {
        /// ω₀.
        omega0: f64,
    },
}

impl LocalMethod {
    /// The names accepted by `--method`.
    pub const NAMES: [&'static str; 8] = ["pinv", "wpinv", "gp", "deb", "dls", "nakamura", "kelmar", "chan"];

    /// A method by name with its default parameters.
    pub fn by_name(name: &str) -> Result<LocalMethod> {
        Ok(match name {
            "pinv" => LocalMethod::Pinv,
            "wpinv" => LocalMethod::WeightedPinv(Weighting::Mass),
            "gp" => LocalMethod::GradientProjection { measure: Measure::M1, gain: 1.0 },
            "deb" => LocalMethod::DubeyEulerBabcock { measure: Measure::M1, gain: 1.0 },
            "dls" => LocalMethod::Dls { damping: 1e-3 },
            "nakamura" => LocalMethod::NakamuraHanafusa { omega0: 1e-2, w0: 0.05 },
            "kelmar" => LocalMethod::KelmarKhosla { omega0: 1e-2, zeta: 0.999 },
            "chan" => LocalMethod::ChanLawrence { omega0: 1e-4 },
            _ => return Err(Error::invalid("--method", format!("`{name}` is not one of {}", Self::NAMES.join(", ")))),
        })
    }

    /// The method's name.
    pub fn name(&self) -> &'static str {
        match self {
            LocalMethod::Pinv => "pinv",
            LocalMethod::WeightedPinv(_) => "wpinv",
            LocalMethod::GradientProjection { .. } => "gp",
            LocalMethod::DubeyEulerBabcock { .. } => "deb",
            LocalMethod::Dls { .. } => "dls",
            LocalMethod::NakamuraHanafusa { .. } => "nakamura",
            LocalMethod::KelmarKhosla { .. } => "kelmar",
            LocalMethod::ChanLawrence { .. } => "chan",
        }
    }

    /// True for the damped methods, which trade tracking error for bounded joint rates.
    pub fn damped(&self) -> bool {
        matches!(
            self,
            LocalMethod::Dls { .. }
                | LocalMethod::NakamuraHanafusa { .. }
                | LocalMethod::KelmarKhosla { .. }
                | LocalMethod::ChanLawrence { .. }
        )
    }
}

/// Options of [`local`].
#[derive(Clone, Debug)]
pub struct LocalOptions {
    /// The method.
    pub method: LocalMethod,
    /// Drift-correction gain K (1/s).
    pub feedback: f64,
    /// RK4 steps per sample interval.
    pub substeps: usize,
}

impl Default for LocalOptions {
    fn default() -> Self {
        Self { method: LocalMethod::Pinv, feedback: 50.0, substeps: 10 }
    }
}

/// The task Jacobian in error coordinates: rows of the geometric Jacobian, angular rows × L.
pub fn task_jacobian(robot: &Robot, chain: &Chain<f64>) -> DMatrix<f64> {
    let j = chain.geometric_jacobian(robot);
    match robot.task {
        Task::Planar => j.rows(0, 2).into_owned(),
        Task::Position => j.rows(0, 3).into_owned(),
        Task::Pose => {
            let mut j = j;
            let l = robot.length_scale();
            j.rows_mut(3, 3).iter_mut().for_each(|x| *x *= l);
            j
        }
    }
}

/// The desired task velocity in error coordinates.
pub fn target_velocity(robot: &Robot, target: &Target) -> DVector<f64> {
    let (v, w) = (target.v, target.w * robot.length_scale());
    match robot.task {
        Task::Planar => DVector::from_vec(vec![v.x, v.y]),
        Task::Position => DVector::from_vec(vec![v.x, v.y, v.z]),
        Task::Pose => DVector::from_vec(vec![v.x, v.y, v.z, w.x, w.y, w.z]),
    }
}

/// q̇ = Jᵀ(JJᵀ + ωI)⁻¹v, or an error at a singularity when ω = 0.
fn damped_solve(j: &DMatrix<f64>, v: &DVector<f64>, omega: f64) -> Option<DVector<f64>> {
    let m = j.nrows();
    let a = j * j.transpose() + DMatrix::identity(m, m) * omega;
    a.cholesky().map(|c| j.transpose() * c.solve(v))
}

fn manipulability(j: &DMatrix<f64>) -> f64 {
    (j * j.transpose()).determinant().max(0.0).sqrt()
}

/// State carried between steps by the history-dependent methods.
#[derive(Clone, Debug, Default)]
struct History {
    w_prev: Option<f64>,
    qd_prev: Option<DVector<f64>>,
}

/// The damping ω of a damped method at J (with the previous step's history).
fn damping(method: &LocalMethod, j: &DMatrix<f64>, h: &History) -> f64 {
    match method {
        LocalMethod::Dls { damping } => *damping,
        LocalMethod::NakamuraHanafusa { omega0, w0 } => {
            let w = manipulability(j);
            if w < *w0 { omega0 * (1.0 - w / w0).powi(2) } else { 0.0 }
        }
        LocalMethod::KelmarKhosla { omega0, zeta } => {
            let w = manipulability(j);
            match h.w_prev {
                Some(wp) if wp > 0.0 && w / wp < *zeta => omega0 * (1.0 - w / wp).powi(2),
                _ => 0.0,
            }
        }
        LocalMethod::ChanLawrence { omega0 } => h.qd_prev.as_ref().map_or(0.0, |v| omega0 * v.norm_squared()),
        _ => 0.0,
    }
}

/// The joint velocity of a method at (q, t), with damping ω frozen for damped methods.
fn joint_velocity(robot: &Robot, q: &[f64], target: &Target, opts: &LocalOptions, omega: f64) -> Result<DVector<f64>> {
    let chain = forward(robot, q);
    let j = task_jacobian(robot, &chain);
    let e = crate::resolve::task::task_error(robot, &chain, target);
    let v = target_velocity(robot, target) - e * opts.feedback;
    let singular = || Error::Singular {
        what: format!("{} at t = {:.4} s: J Jᵀ", opts.method.name(), target.t),
        sigma_min: crate::linalg::singular_values(&j).last().copied().unwrap_or(0.0),
    };
    let n = robot.dof();
    let qd = match &opts.method {
        LocalMethod::Pinv => damped_solve(&j, &v, 0.0).ok_or_else(singular)?,
        LocalMethod::WeightedPinv(w) => {
            let winv = match w {
                Weighting::Mass => mass_matrix(robot, q).try_inverse().ok_or_else(singular)?,
                Weighting::Diagonal(d) => DMatrix::from_diagonal(&DVector::from_iterator(n, d.iter().map(|x| 1.0 / x))),
            };
            let a = &j * &winv * j.transpose();
            let y = a.cholesky().ok_or_else(singular)?.solve(&v);
            winv * j.transpose() * y
        }
        LocalMethod::GradientProjection { measure, gain } => {
            let grad = measure_gradient(robot, q, *measure)? * if measure.maximized() { 1.0 } else { -1.0 };
            let base = damped_solve(&j, &v, 0.0).ok_or_else(singular)?;
            let jg = &j * &grad;
            let proj = &grad - damped_solve(&j, &jg, 0.0).ok_or_else(singular)?;
            base + proj * *gain
        }
        LocalMethod::DubeyEulerBabcock { measure, gain } => {
            if n != j.nrows() + 1 {
                return Err(Error::invalid(
                    "deb",
                    format!("Dubey–Euler–Babcock needs n = m + 1 (here n = {n}, m = {})", j.nrows()),
                ));
            }
            let grad = measure_gradient(robot, q, *measure)? * if measure.maximized() { 1.0 } else { -1.0 };
            let vcol = j.column(0).into_owned();
            let jp = j.columns(1, n - 1).into_owned();
            let lu = jp.lu();
            // (2.29)–(2.30) with ẋ replaced by ẋ − kJ∇h, then (2.28).
            let xr = &v - &j * &grad * *gain;
            let qr_tail = lu.solve(&xr).ok_or_else(singular)?;
            let qn_tail = -lu.solve(&vcol).ok_or_else(singular)?;
            let mut qr = DVector::zeros(n);
            qr.rows_mut(1, n - 1).copy_from(&qr_tail);
            let mut qn = DVector::zeros(n);
            qn[0] = 1.0;
            qn.rows_mut(1, n - 1).copy_from(&qn_tail);
            let k = qr.dot(&qn) / qn.dot(&qn);
            qr - qn * k + grad * *gain
        }
        _ => damped_solve(&j, &v, omega).ok_or_else(singular)?,
    };
    if qd.iter().any(|x| !x.is_finite()) {
        return Err(singular());
    }
    Ok(qd)
}

/// A local-method motion.
#[derive(Clone, Debug)]
pub struct LocalRun {
    /// Joint values per sample.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities per sample: the largest commanded over the sample interval's RK4 stages.
    pub qd: Vec<Vec<f64>>,
    /// ‖e‖∞ per sample (m).
    pub error: Vec<f64>,
}

/// Integrates a local method along the path from `q0` (which should be on the path).
pub fn local(robot: &Robot, path: &TaskPath, times: &[f64], q0: &[f64], opts: &LocalOptions) -> Result<LocalRun> {
    robot.check_q("initial configuration", q0)?;
    crate::resolve::rrokm::check_reach(robot, path, times)?;
    let mut q = DVector::from_column_slice(q0);
    let mut hist = History::default();
    let mut run = LocalRun { q: Vec::new(), qd: Vec::new(), error: Vec::new() };
    let record = |run: &mut LocalRun, q: &DVector<f64>, qd: &DVector<f64>, t: f64| {
        let e = crate::resolve::task::task_error(robot, &forward(robot, q.as_slice()), &path.at(t)).amax();
        run.q.push(q.as_slice().to_vec());
        run.qd.push(qd.as_slice().to_vec());
        run.error.push(e);
    };
    let f = |q: &DVector<f64>, t: f64, omega: f64| joint_velocity(robot, q.as_slice(), &path.at(t), opts, omega);
    let j0 = task_jacobian(robot, &forward(robot, q0));
    let qd0 = f(&q, times[0], damping(&opts.method, &j0, &hist))?;
    record(&mut run, &q, &qd0, times[0]);
    for w in times.windows(2) {
        let dt = (w[1] - w[0]) / opts.substeps as f64;
        let mut qd_peak = DVector::zeros(robot.dof());
        for s in 0..opts.substeps {
            let t = w[0] + dt * s as f64;
            let j = task_jacobian(robot, &forward(robot, q.as_slice()));
            let omega = damping(&opts.method, &j, &hist);
            let k1 = f(&q, t, omega)?;
            let k2 = f(&(&q + &k1 * (dt / 2.0)), t + dt / 2.0, omega)?;
            let k3 = f(&(&q + &k2 * (dt / 2.0)), t + dt / 2.0, omega)?;
            let k4 = f(&(&q + &k3 * dt), t + dt, omega)?;
            q += (&k1 + &k2 * 2.0 + &k3 * 2.0 + &k4) * (dt / 6.0);
            hist.w_prev = Some(manipulability(&j));
            hist.qd_prev = Some(k1.clone());
            for k in [&k1, &k2, &k3, &k4] {
                if k.norm() > qd_peak.norm() {
                    qd_peak = k.clone();
                }
            }
        }
        record(&mut run, &q, &qd_peak, w[1]);
    }
    Ok(run)
}
