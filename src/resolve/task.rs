//! The task error e(q, t) = x(q) − x_d(t) and its exact Jacobian: (x, y) planar, p position, and
//! (p − p_d, L·θ) for the pose, θ the rotation vector of R·R_dᵀ (SPEC §5).

use crate::dynamics::seeded;
use crate::kinematics::{Chain, forward, measure_jacobian};
use crate::robot::{Robot, Task};
use crate::spatial::{Real, lift, rotation_vector};
use crate::trajectory::Target;
use nalgebra::{DMatrix, DVector};

/// e = x(q) − x_d: m entries, all lengths (m).
pub fn task_error<T: Real>(robot: &Robot, chain: &Chain<T>, target: &Target) -> DVector<T> {
    task_error_at(robot, &chain.tool, target)
}

/// [`task_error`] of an operation-point frame.
pub fn task_error_at<T: Real>(robot: &Robot, tool: &crate::spatial::Frame<T>, target: &Target) -> DVector<T> {
    let p = tool.pos;
    let pd = target.p.map(lift::<T>);
    match robot.task {
        Task::Planar => DVector::from_vec(vec![p.x - pd.x, p.y - pd.y]),
        Task::Position => DVector::from_vec(vec![p.x - pd.x, p.y - pd.y, p.z - pd.z]),
        Task::Pose => {
            let th = rotation_vector(&(tool.rot * target.r.transpose().map(lift::<T>)));
            let l = lift::<T>(robot.length_scale());
            DVector::from_vec(vec![p.x - pd.x, p.y - pd.y, p.z - pd.z, th.x * l, th.y * l, th.z * l])
        }
    }
}

/// Everything the per-sample problems need at one configuration, from one forward pass and n
/// dual-number passes: the measure Jacobian J and ∂J/∂q_k, the task error e and ∂e/∂q.
#[derive(Clone, Debug)]
pub struct KinematicPoint {
    /// The measure Jacobian (J_N for a pose task).
    pub j: DMatrix<f64>,
    /// ∂J/∂q_k for k = 1…n.
    pub dj: Vec<DMatrix<f64>>,
    /// Task error e.
    pub e: DVector<f64>,
    /// ∂e/∂q (m × n).
    pub de: DMatrix<f64>,
}

/// Evaluates a [`KinematicPoint`].
pub fn kinematic_point(robot: &Robot, q: &[f64], target: &Target) -> KinematicPoint {
    let n = robot.dof();
    let chain = forward(robot, q);
    let j = measure_jacobian(robot, &chain);
    let e = task_error(robot, &chain, target);
    let mut dj = Vec::with_capacity(n);
    let mut de = DMatrix::zeros(e.len(), n);
    for k in 0..n {
        let c = forward(robot, &seeded(q, k));
        dj.push(measure_jacobian(robot, &c).map(|x| x.eps));
        de.set_column(k, &task_error(robot, &c, target).map(|x| x.eps));
    }
    KinematicPoint { j, dj, e, de }
}

/// Task coordinates x(q) for output (SPEC §7): position, and L·θ of R·R₀ᵀ for a pose.
pub fn coordinates(robot: &Robot, q: &[f64], r0: &nalgebra::Matrix3<f64>) -> DVector<f64> {
    crate::kinematics::task_coordinates(robot, &forward(robot, q), r0)
}

/// Desired task coordinates x_d(t) for output, on the same reference orientation.
pub fn desired_coordinates(robot: &Robot, target: &Target, r0: &nalgebra::Matrix3<f64>) -> DVector<f64> {
    let p = target.p;
    match robot.task {
        Task::Planar => DVector::from_vec(vec![p.x, p.y]),
        Task::Position => DVector::from_vec(vec![p.x, p.y, p.z]),
        Task::Pose => {
            let th = rotation_vector(&(target.r * r0.transpose())) * robot.length_scale();
            DVector::from_vec(vec![p.x, p.y, p.z, th.x, th.y, th.z])
        }
    }
}

/// Projects q onto the task x(q) = x_d by Gauss–Newton steps with minimum-norm corrections;
/// returns the configuration and the remaining ‖e‖∞.
pub fn project(robot: &Robot, q: &[f64], target: &Target, iterations: usize, tol: f64) -> (Vec<f64>, f64) {
    let n = robot.dof();
    let mut q = q.to_vec();
    let mut it = 0;
    loop {
        it += 1;
        let e = task_error(robot, &forward(robot, &q), target);
        let err = e.amax();
        if err <= tol || it > iterations {
            return (q, err);
        }
        let mut de = DMatrix::zeros(e.len(), n);
        for k in 0..n {
            de.set_column(k, &task_error(robot, &forward(robot, &seeded(&q, k)), target).map(|x| x.eps));
        }
        // Levenberg-damped minimum-norm step, limited to 0.5 rad per iteration.
        let jjt = &de * de.transpose() + DMatrix::identity(e.len(), e.len()) * 1e-10;
        let Some(y) = jjt.lu().solve(&e) else { return (q, err) };
        let mut dq = de.transpose() * y;
        let big = dq.amax();
        if big > 0.5 {
            dq *= 0.5 / big;
        }
        for (qi, d) in q.iter_mut().zip(dq.iter()) {
            *qi -= d;
        }
    }
}

/// The inverse of the left Jacobian of SO(3), J_l⁻¹(θ) = I − ½\[θ\]× + c(θ)\[θ\]×², which maps the
/// spatial angular velocity of a rotation to the rate of its rotation vector.
pub fn left_jacobian_inverse<T: Real>(th: &nalgebra::Vector3<T>) -> nalgebra::Matrix3<T> {
    let k = nalgebra::Matrix3::new(T::zero(), -th.z, th.y, th.z, T::zero(), -th.x, -th.y, th.x, T::zero());
    let a2 = th.norm_squared();
    let c = if a2.re() < 1e-6 {
        lift::<T>(1.0 / 12.0) + a2 / lift(720.0) + a2 * a2 / lift(30240.0)
    } else {
        let a = a2.sqrt();
        T::one() / a2 - (T::one() + a.cos()) / (lift::<T>(2.0) * a * a.sin())
    };
    nalgebra::Matrix3::identity() - k * lift::<T>(0.5) + k * k * c
}

/// The task error e(q, t) and its rate ė = ∂e/∂q·q̇ + ∂e/∂t, in closed form (no inner
/// derivatives, so that second derivatives of functions of ė are plain dual-number passes).
pub fn task_rate<T: Real>(robot: &Robot, chain: &Chain<T>, qd: &[T], target: &Target) -> (DVector<T>, DVector<T>) {
    let j = chain.geometric_jacobian(robot);
    let twist = &j * DVector::from_column_slice(qd);
    let (vp, w) = (twist.fixed_rows::<3>(0).into_owned(), twist.fixed_rows::<3>(3).into_owned());
    let e = task_error(robot, chain, target);
    let dp = vp - target.v.map(lift::<T>);
    let rate = match robot.task {
        Task::Planar => DVector::from_vec(vec![dp.x, dp.y]),
        Task::Position => DVector::from_vec(vec![dp.x, dp.y, dp.z]),
        Task::Pose => {
            let l = lift::<T>(robot.length_scale());
            let ee = chain.tool.rot * target.r.transpose().map(lift::<T>);
            let th = rotation_vector(&ee);
            let we = w - ee * target.w.map(lift::<T>);
            let dth = left_jacobian_inverse(&th) * we * l;
            DVector::from_vec(vec![dp.x, dp.y, dp.z, dth.x, dth.y, dth.z])
        }
    };
    (e, rate)
}
