//! `dexplore measures`: every quantity of SPEC §2 at one configuration.

use crate::dynamics::{bias, gravity, mass_matrix_at};
use crate::error::Result;
use crate::kinematics::{forward, measure_jacobian};
use crate::measures::{
    DciWeights, KinematicMeasures, condition_number_spd, dci, dynamic_manipulability, inertia_ellipsoid,
};
use crate::robot::{Robot, Task};
use nalgebra::DMatrix;
use serde::Serialize;

/// The JSON object of `dexplore measures` (SPEC §7). Non-finite numbers are written as `null`.
#[derive(Clone, Debug, Serialize)]
pub struct MeasuresReport {
    /// Robot name.
    pub robot: String,
    /// Task (planar, position, pose).
    pub task: Task,
    /// Joint values (rad, m).
    pub q: Vec<f64>,
    /// Operation point: (x, y) for planar tasks, (x, y, z) otherwise (m).
    pub position: Vec<f64>,
    /// Orientation of the operation-point frame, rows.
    pub rotation: Vec<Vec<f64>>,
    /// The task Jacobian the measures use, rows (normalized by L for a pose task).
    pub jacobian: Vec<Vec<f64>>,
    /// Singular values of `jacobian`, descending.
    pub singular_values: Vec<f64>,
    /// Manipulability (3.7).
    pub m1: f64,
    /// Condition number σ₁/σ_m (3.9).
    pub m2: f64,
    /// Kim–Khosla isotropy (3.10).
    pub m3: f64,
    /// Smallest singular value (3.11).
    pub m4: f64,
    /// Mass matrix M(q), rows (kg·m², kg·m, kg).
    pub mass_matrix: Vec<Vec<f64>>,
    /// λmax/λmin of M.
    pub cond_m: f64,
    /// Dynamic conditioning index with Q = I (4.9).
    pub dci: f64,
    /// Gravity torques g(q) (N·m, N).
    pub gravity: Vec<f64>,
    /// C(q, q̇)q̇ + g(q), when q̇ was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias: Option<Vec<f64>>,
    /// Dynamic manipulability (4.4), `null` when M is singular.
    pub dynamic_manipulability: Option<f64>,
    /// Generalized inertia tensor (J M⁻¹ Jᵀ)⁻¹ (4.2), rows; `null` at a singularity.
    pub inertia_ellipsoid: Option<Vec<Vec<f64>>>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// The largest joint rate `measures` takes (rad/s, m/s): far above any arm's, and far below
/// where the bias terms (quadratic in q̇) overflow.
pub const MAX_JOINT_RATE: f64 = 1e4;

/// Every measure of SPEC §2 at one configuration (and the bias terms at a joint velocity).
pub fn measures(robot: &Robot, q: &[f64], qd: Option<&[f64]>) -> Result<MeasuresReport> {
    robot.check_q("joint values", q)?;
    if let Some(qd) = qd {
        robot.check_q("joint velocities", qd)?;
        if let Some(v) = qd.iter().find(|v| v.abs() > MAX_JOINT_RATE) {
            return Err(crate::Error::invalid(
                "--qdot-rad",
                format!("{}: joint rates are at most {MAX_JOINT_RATE:e} rad/s (m/s)", crate::error::show(*v)),
            ));
        }
    }
    let chain = forward(robot, q);
    let j = measure_jacobian(robot, &chain);
    let km = KinematicMeasures::of(&j);
    let m = mass_matrix_at(robot, &chain);
    let p = chain.tool.pos;
    let position = if robot.task == Task::Planar { vec![p.x, p.y] } else { vec![p.x, p.y, p.z] };
    Ok(MeasuresReport {
        robot: robot.name.clone(),
        task: robot.task,
        q: q.to_vec(),
        position,
        rotation: rows(&DMatrix::from_iterator(3, 3, chain.tool.rot.iter().copied())),
        jacobian: rows(&j),
        singular_values: km.singular_values.clone(),
        m1: km.m1,
        m2: km.m2,
        m3: km.m3,
        m4: km.m4,
        mass_matrix: rows(&m),
        cond_m: condition_number_spd(&m),
        dci: dci(&m, &DciWeights::identity()),
        gravity: gravity(robot, q).iter().copied().collect(),
        bias: qd.map(|qd| bias(robot, q, qd).iter().copied().collect()),
        dynamic_manipulability: dynamic_manipulability(&j, &m).ok(),
        inertia_ellipsoid: inertia_ellipsoid(&j, &m).ok().map(|x| rows(&x)),
    })
}
