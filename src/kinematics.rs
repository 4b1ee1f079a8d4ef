//! Forward kinematics, the geometric Jacobian (5.1), the task Jacobian and J̇q̇, generic over
//! [`Real`] scalars.

use crate::robot::{JointKind, Robot, Task};
use crate::spatial::{Frame, Real, lift, rotation_vector};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The frames of a configuration, in base coordinates.
#[derive(Clone, Debug)]
pub struct Chain<T: Real> {
    /// Moving frame of each joint (its z axis is the joint axis, its origin on the axis).
    pub joint: Vec<Frame<T>>,
    /// Frame of the operation point.
    pub tool: Frame<T>,
}

/// Forward kinematics (2.1): every joint's moving frame and the operation point.
pub fn forward<T: Real>(robot: &Robot, q: &[T]) -> Chain<T> {
    debug_assert_eq!(q.len(), robot.dof());
    let mut frame: Frame<T> = robot.base.cast();
    let mut joint = Vec::with_capacity(robot.dof());
    for (j, &qi) in robot.joints.iter().zip(q) {
        let moving = match j.kind {
            JointKind::Revolute => frame.rotated_z(qi),
            JointKind::Prismatic => frame.translated_z(qi),
        };
        joint.push(moving);
        frame = moving.compose(&j.next.cast());
    }
    Chain { joint, tool: frame }
}

impl<T: Real> Chain<T> {
    /// Position of the operation point.
    pub fn position(&self) -> Vector3<T> {
        self.tool.pos
    }

    /// The geometric Jacobian (5.1), 6 × n: rows 1–3 the velocity of the operation point,
    /// rows 4–6 the angular velocity, both in base coordinates.
    pub fn geometric_jacobian(&self, robot: &Robot) -> DMatrix<T> {
        let n = self.joint.len();
        let p = self.tool.pos;
        let mut j = DMatrix::zeros(6, n);
        for (i, (f, jt)) in self.joint.iter().zip(&robot.joints).enumerate() {
            let z = f.rot.column(2).into_owned();
            let (lin, ang) = match jt.kind {
                JointKind::Revolute => (z.cross(&(p - f.pos)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&ang);
        }
        j
    }
}

/// The operation-point frame moved along joint k to first order, as a dual-number frame: the
/// derivative parts are ∂p/∂q_k = z_k × (p − o_k) and ∂R/∂q_k = \[z_k\]× R for a revolute joint,
/// z_k and 0 for a prismatic one (the k-th column of the geometric Jacobian (5.1) acting on the
/// frame). The tool frame of [`forward`] at q seeded on k, from the f64 frames alone.
pub fn tool_along(robot: &Robot, chain: &Chain<f64>, k: usize) -> Frame<num_dual::Dual64> {
    moved_along(robot, chain, k, &chain.tool)
}

/// Every frame of [`forward`] at q seeded on joint k, from the f64 frames alone (no
/// trigonometry in dual numbers): the frames before joint k do not move, joint k's and every
/// later one move as [`tool_along`] moves the operation point.
pub fn chain_along(robot: &Robot, chain: &Chain<f64>, k: usize) -> Chain<num_dual::Dual64> {
    let still =
        |f: &Frame<f64>| Frame { rot: f.rot.map(num_dual::Dual64::from), pos: f.pos.map(num_dual::Dual64::from) };
    Chain {
        joint: chain
            .joint
            .iter()
            .enumerate()
            .map(|(j, f)| if j < k { still(f) } else { moved_along(robot, chain, k, f) })
            .collect(),
        tool: moved_along(robot, chain, k, &chain.tool),
    }
}

/// A frame carried by joint k (one of joint k's or a later link's), with its first derivative
/// along q_k as the dual part.
fn moved_along(robot: &Robot, chain: &Chain<f64>, k: usize, f: &Frame<f64>) -> Frame<num_dual::Dual64> {
    let (dp, dr) = frame_derivative(robot, chain, k, f);
    Frame {
        rot: Matrix3::from_fn(|a, b| num_dual::Dual64::new(f.rot[(a, b)], dr[(a, b)])),
        pos: Vector3::from_fn(|a, _| num_dual::Dual64::new(f.pos[a], dp[a])),
    }
}

/// The operation-point frame moved along joints i and j to second order, as a hyper-dual frame
/// (ε₁ along i, ε₂ along j): for the earlier joint a = min(i, j) and the later b, with
/// revolute joints ∂²p/∂q_a∂q_b = z_a × (z_b × (p − o_b)) and ∂²R/∂q_a∂q_b = \[z_a\]×\[z_b\]× R; a
/// prismatic b after a revolute a gives z_a × z_b and 0; a prismatic a gives 0 (a translation
/// moves p and every later axis alike). The tool frame of [`forward`] at q seeded on i and j.
pub fn tool_along2(robot: &Robot, chain: &Chain<f64>, i: usize, j: usize) -> Frame<num_dual::HyperDual64> {
    let (a, b) = (i.min(j), i.max(j));
    let ((dpi, dri), (dpj, drj)) =
        (frame_derivative(robot, chain, i, &chain.tool), frame_derivative(robot, chain, j, &chain.tool));
    let (p, r) = (chain.tool.pos, chain.tool.rot);
    let (za, zb) = (chain.joint[a].rot.column(2).into_owned(), chain.joint[b].rot.column(2).into_owned());
    let (ddp, ddr) = match (robot.joints[a].kind, robot.joints[b].kind) {
        (JointKind::Revolute, JointKind::Revolute) => {
            (za.cross(&zb.cross(&(p - chain.joint[b].pos))), za.cross_matrix() * zb.cross_matrix() * r)
        }
        (JointKind::Revolute, JointKind::Prismatic) => (za.cross(&zb), Matrix3::zeros()),
        (JointKind::Prismatic, _) => (Vector3::zeros(), Matrix3::zeros()),
    };
    Frame {
        rot: Matrix3::from_fn(|x, y| num_dual::HyperDual64::new(r[(x, y)], dri[(x, y)], drj[(x, y)], ddr[(x, y)])),
        pos: Vector3::from_fn(|x, _| num_dual::HyperDual64::new(p[x], dpi[x], dpj[x], ddp[x])),
    }
}

/// ∂p/∂q_k and ∂R/∂q_k of a frame carried by joint k (joint k's own or a later one's).
fn frame_derivative(robot: &Robot, chain: &Chain<f64>, k: usize, f: &Frame<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let z = chain.joint[k].rot.column(2).into_owned();
    match robot.joints[k].kind {
        JointKind::Revolute => (z.cross(&(f.pos - chain.joint[k].pos)), z.cross_matrix() * f.rot),
        JointKind::Prismatic => (z, Matrix3::zeros()),
    }
}

/// The task Jacobian that the dexterity measures use (§2, §5.3): 2 × n (planar), 3 × n
/// (position) or the normalized 6 × n `J_N = [(eᵢ × rᵢ)/L ; eᵢ]` (pose; L = 1 without a
/// characteristic length).
pub fn measure_jacobian<T: Real>(robot: &Robot, chain: &Chain<T>) -> DMatrix<T> {
    let j = chain.geometric_jacobian(robot);
    match robot.task {
        Task::Planar => j.rows(0, 2).into_owned(),
        Task::Position => j.rows(0, 3).into_owned(),
        Task::Pose => {
            let mut j = j;
            let inv_l = lift::<T>(1.0 / robot.length_scale());
            j.rows_mut(0, 3).iter_mut().for_each(|x| *x *= inv_l);
            j
        }
    }
}

/// Task coordinates x(q) of a configuration (SPEC §7): (x, y) planar, (x, y, z) position, or for
/// the pose (p, L·θ) with θ the rotation vector of R·R₀ᵀ and `r0` the reference orientation.
pub fn task_coordinates<T: Real>(robot: &Robot, chain: &Chain<T>, r0: &Matrix3<f64>) -> DVector<T> {
    let p = chain.tool.pos;
    match robot.task {
        Task::Planar => DVector::from_vec(vec![p.x, p.y]),
        Task::Position => DVector::from_vec(vec![p.x, p.y, p.z]),
        Task::Pose => {
            let th = rotation_vector(&(chain.tool.rot * r0.transpose().map(lift::<T>)));
            let l = lift::<T>(robot.length_scale());
            DVector::from_vec(vec![p.x, p.y, p.z, th.x * l, th.y * l, th.z * l])
        }
    }
}

/// The velocity and acceleration of one link for given q̇, q̈ and base acceleration: the forward
/// pass shared by the Newton–Euler recursion and J̇q̇.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LinkMotion<T: Real> {
    /// Angular velocity of the link.
    pub omega: Vector3<T>,
    /// Angular acceleration of the link.
    pub alpha: Vector3<T>,
    /// Linear acceleration of the origin of its joint's moving frame.
    pub accel: Vector3<T>,
}

/// Forward Newton–Euler pass in base coordinates: every link's [`LinkMotion`].
pub(crate) fn motion<T: Real>(
    robot: &Robot,
    chain: &Chain<T>,
    qd: &[T],
    qdd: &[T],
    base_accel: Vector3<T>,
) -> Vec<LinkMotion<T>> {
    let n = robot.dof();
    let mut m = Vec::with_capacity(n);
    let two = lift::<T>(2.0);
    let (mut w, mut dw, mut a, mut o) = (Vector3::zeros(), Vector3::zeros(), base_accel, chain.joint[0].pos);
    for i in 0..n {
        let f = &chain.joint[i];
        let z = f.rot.column(2).into_owned();
        let r = f.pos - o;
        let mut acc = a + dw.cross(&r) + w.cross(&w.cross(&r));
        let (wi, dwi) = match robot.joints[i].kind {
            JointKind::Revolute => (w + z * qd[i], dw + z * qdd[i] + w.cross(&z) * qd[i]),
            JointKind::Prismatic => {
                acc += z * qdd[i] + w.cross(&z) * (qd[i] * two);
                (w, dw)
            }
        };
        m.push(LinkMotion { omega: wi, alpha: dwi, accel: acc });
        (w, dw, a, o) = (wi, dwi, acc, f.pos);
    }
    m
}

/// J̇q̇ of the geometric Jacobian: the acceleration of the operation point and the angular
/// acceleration of the last link when q̈ = 0 (the term of (2.3)).
pub fn jdot_qdot<T: Real>(robot: &Robot, chain: &Chain<T>, qd: &[T]) -> [Vector3<T>; 2] {
    let zeros = vec![T::zero(); robot.dof()];
    let m = motion(robot, chain, qd, &zeros, Vector3::zeros());
    let n = robot.dof();
    let r = chain.tool.pos - chain.joint[n - 1].pos;
    let last = &m[n - 1];
    let (w, dw) = (last.omega, last.alpha);
    [last.accel + dw.cross(&r) + w.cross(&w.cross(&r)), dw]
}
