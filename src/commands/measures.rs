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
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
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
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub m1: f64,
    /// Condition number σ₁/σ_m (3.9).
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub m2: f64,
    /// Kim–Khosla isotropy (3.10).
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub m3: f64,
    /// Smallest singular value (3.11).
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub m4: f64,
    /// Mass matrix M(q), rows (kg·m², kg·m, kg).
    pub mass_matrix: Vec<Vec<f64>>,
    /// λmax/λmin of M.
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub cond_m: f64,
    /// Dynamic conditioning index with Q = I (4.9).
    #[serde(deserialize_with = "crate::report::nullable::f64")]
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

/// The matrices of a [`MeasureBatch`], row-major per configuration (f64, CPU).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeasureMatrices {
    /// Orientation of the operation-point frame, N × 3 × 3.
    pub rotation: Vec<f64>,
    /// The task Jacobian the measures use (normalized by L for a pose task), N × m × n.
    pub jacobian: Vec<f64>,
    /// The geometric Jacobian (5.1) at the operation point, base axes, linear rows first, N × 6 × n.
    pub geometric_jacobian: Vec<f64>,
    /// Singular values of `jacobian`, descending, N × min(m, n).
    pub singular_values: Vec<f64>,
    /// Mass matrix M(q), N × n × n.
    pub mass_matrix: Vec<f64>,
    /// Gravity torques g(q), N × n.
    pub gravity: Vec<f64>,
}

/// The measures of SPEC §2 for a batch of configurations, one flat array per quantity
/// (structure of arrays, configuration-major): what [`measures_batch`] returns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeasureBatch {
    /// Configurations N.
    pub count: usize,
    /// Operation point (x, y, z), N × 3 (m).
    pub position: Vec<f64>,
    /// Manipulability (3.7), N.
    pub m1: Vec<f64>,
    /// Condition number σ₁/σ_m (3.9), +∞ at a singularity, N.
    pub m2: Vec<f64>,
    /// Kim–Khosla isotropy (3.10), N.
    pub m3: Vec<f64>,
    /// Smallest singular value (3.11), N.
    pub m4: Vec<f64>,
    /// λmax/λmin of M, N.
    pub cond_m: Vec<f64>,
    /// Dynamic conditioning index with Q = I (4.9), N.
    pub dci: Vec<f64>,
    /// The matrices, when asked for (always f64 on the CPU).
    pub matrices: Option<MeasureMatrices>,
    /// What computed the scalar measures (the evaluator's description).
    pub backend: String,
}

/// Every measure of SPEC §2 for N configurations `qs` (N × n, row by row): the scalar measures
/// by the batch evaluator of `backend` (f64 on the CPU; `precision` on a GPU), and with
/// `matrices` also the rotation, both Jacobians, the singular values, M(q) and g(q), in f64 on
/// the CPU in the same pass (so `matrices` asks for the CPU: `Backend::Gpu` is refused with it).
pub fn measures_batch(
    robot: &Robot,
    qs: &[f64],
    backend: crate::batch::Backend,
    precision: crate::batch::Precision,
    matrices: bool,
) -> Result<MeasureBatch> {
    use crate::batch::{Backend, Outputs};
    use rayon::prelude::*;
    let n = robot.dof();
    if matrices && backend == Backend::Gpu {
        return Err(crate::Error::invalid(
            "backend",
            "the matrices (rotation, Jacobians, singular values, M, g) are computed in f64 on the CPU only: \
             ask for the scalar measures alone to run them on a GPU, or for the CPU backend",
        ));
    }
    if !matrices {
        let (ev, why) = crate::batch::evaluator(backend, precision)?;
        let evals = ev.evaluate(robot, qs, Outputs::ALL)?;
        let mut b =
            MeasureBatch { count: evals.len(), backend: format!("{} ({why})", ev.describe()), ..Default::default() };
        for e in &evals {
            b.position.extend_from_slice(&e.position);
            b.m1.push(e.m[0]);
            b.m2.push(e.m[1]);
            b.m3.push(e.m[2]);
            b.m4.push(e.m[3]);
            b.cond_m.push(e.cond_m);
            b.dci.push(e.dci);
        }
        return Ok(b);
    }
    crate::batch::check_batch(robot, qs)?;
    /// One configuration's measures, scattered into the batch's arrays afterwards.
    struct One {
        position: [f64; 3],
        m: [f64; 4],
        cond_m: f64,
        dci: f64,
        rotation: [f64; 9],
        jacobian: DMatrix<f64>,
        geometric: DMatrix<f64>,
        sv: Vec<f64>,
        mass: DMatrix<f64>,
        gravity: nalgebra::DVector<f64>,
    }
    let zero = vec![0.0; n];
    let ones: Vec<One> = qs
        .par_chunks(n)
        .map(|q| {
            let chain = forward(robot, q);
            let geometric = chain.geometric_jacobian(robot);
            let jacobian = measure_jacobian(robot, &chain);
            let km = KinematicMeasures::of(&jacobian);
            let bodies = crate::dynamics::world_inertias(robot, &chain);
            let mass = crate::dynamics::mass_matrix_with(robot, &chain, &bodies);
            let gravity = crate::dynamics::inverse_dynamics_with(robot, &chain, &bodies, &zero, &zero, true);
            let (p, r) = (chain.tool.pos, chain.tool.rot);
            One {
                position: [p.x, p.y, p.z],
                m: [km.m1, km.m2, km.m3, km.m4],
                cond_m: condition_number_spd(&mass),
                dci: dci(&mass, &DciWeights::identity()),
                rotation: std::array::from_fn(|k| r[(k / 3, k % 3)]),
                jacobian,
                geometric,
                sv: km.singular_values,
                mass,
                gravity,
            }
        })
        .collect();
    let row_major = |m: &DMatrix<f64>, out: &mut Vec<f64>| out.extend(m.transpose().iter());
    let threads = rayon::current_num_threads();
    let mut b =
        MeasureBatch { count: ones.len(), backend: format!("cpu: {threads} thread(s), f64"), ..Default::default() };
    let mut x = MeasureMatrices::default();
    for o in &ones {
        b.position.extend_from_slice(&o.position);
        b.m1.push(o.m[0]);
        b.m2.push(o.m[1]);
        b.m3.push(o.m[2]);
        b.m4.push(o.m[3]);
        b.cond_m.push(o.cond_m);
        b.dci.push(o.dci);
        if matrices {
            x.rotation.extend_from_slice(&o.rotation);
            row_major(&o.jacobian, &mut x.jacobian);
            row_major(&o.geometric, &mut x.geometric_jacobian);
            x.singular_values.extend_from_slice(&o.sv);
            row_major(&o.mass, &mut x.mass_matrix);
            x.gravity.extend(o.gravity.iter());
        }
    }
    b.matrices = matrices.then_some(x);
    Ok(b)
}
