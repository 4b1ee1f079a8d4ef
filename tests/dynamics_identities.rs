//! Physical identities of the dynamics, and agreement with Pinocchio (an independent
//! implementation) on a random URDF arm with revolute, continuous, prismatic and fixed joints.

mod common;

use common::*;
use dexplore::dynamics::*;
use dexplore::kinematics::forward;
use dexplore::util::SplitMix64;
use nalgebra::{DMatrix, DVector};

#[test]
fn crba_equals_the_columns_of_rnea() {
    let mut rng = SplitMix64::new(1);
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..50 {
            let (q, _, _) = random_state(&robot, &mut rng);
            let m = mass_matrix(&robot, &q);
            let zero = vec![0.0; n];
            for k in 0..n {
                let e: Vec<f64> = (0..n).map(|i| if i == k { 1.0 } else { 0.0 }).collect();
                let col = inverse_dynamics(&robot, &q, &zero, &e, false);
                let err = (m.column(k) - &col).amax();
                assert!(err < 1e-12 * (1.0 + m.amax()), "{}: column {k} differs by {err}", robot.name);
            }
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = SplitMix64::new(2);
    for robot in robots() {
        for _ in 0..100 {
            let (q, _, _) = random_state(&robot, &mut rng);
            let m = mass_matrix(&robot, &q);
            assert!((&m - m.transpose()).amax() < 1e-14 * m.amax());
            let ev = m.clone().symmetric_eigen().eigenvalues;
            assert!(ev.min() > 0.0, "{}: eigenvalues {ev}", robot.name);
        }
    }
}

#[test]
fn mdot_minus_2c_is_skew_symmetric_and_c_qdot_is_rnea_bias() {
    let mut rng = SplitMix64::new(3);
    let h = 1e-6;
    for robot in robots() {
        for _ in 0..50 {
            let (q, qd, _) = random_state(&robot, &mut rng);
            // Ṁ by central finite differences along q̇.
            let mdot = (mass_matrix(&robot, &along(&q, &qd, h)) - mass_matrix(&robot, &along(&q, &qd, -h))) / (2.0 * h);
            let c = coriolis_matrix(&robot, &q, &qd);
            let s = &mdot - &c * 2.0;
            let skew = (&s + s.transpose()).amax();
            assert!(skew < 1e-6 * (1.0 + mdot.amax()), "{}: Ṁ − 2C not skew ({skew})", robot.name);
            // The Christoffel C (from ∂M/∂q) reproduces the Newton–Euler velocity terms.
            let cqd = &c * DVector::from_column_slice(&qd);
            let b = bias(&robot, &q, &qd) - gravity(&robot, &q);
            assert!((&cqd - &b).amax() < 1e-10 * (1.0 + b.amax()), "{}: C q̇ ≠ RNEA bias", robot.name);
        }
    }
}

/// The Christoffel-symbol form of ∂ID/∂q̇ and of the q̇-Hessian of ψ = νᵀID (what RRODM's
/// Jacobian uses) against dual numbers through the Newton–Euler recursion itself: ID with a dual
/// q̇ seeded on joint k gives column k of ∂ID/∂q̇, and νᵀ of it differentiated once more (a
/// hyper-dual q̇) the Hessian, at random states with random ν.
#[test]
fn velocity_derivatives_are_those_of_the_newton_euler_recursion() {
    use num_dual::{Dual64, HyperDual64};
    let mut rng = SplitMix64::new(12);
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..20 {
            let (q, qd, qdd) = random_state(&robot, &mut rng);
            let nu: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let (id_dv, psi_vv) = velocity_derivatives(&mass_matrix_derivatives(&robot, &q), &qd, &nu);
            let scale = 1.0 + id_dv.amax() + psi_vv.amax();
            for k in 0..n {
                let qd_k: Vec<Dual64> =
                    qd.iter().enumerate().map(|(i, &x)| Dual64::new(x, if i == k { 1.0 } else { 0.0 })).collect();
                let lift = |x: &[f64]| x.iter().map(|&v| Dual64::from(v)).collect::<Vec<_>>();
                let tau = inverse_dynamics(&robot, &lift(&q), &qd_k, &lift(&qdd), true);
                for i in 0..n {
                    let err = (tau[i].eps - id_dv[(i, k)]).abs();
                    assert!(err < 1e-12 * scale, "{}: ∂ID_{i}/∂q̇_{k} off by {err:e}", robot.name);
                }
                for j in 0..n {
                    let seed = |i: usize, a: usize| if i == a { 1.0 } else { 0.0 };
                    let qd_jk: Vec<HyperDual64> =
                        qd.iter().enumerate().map(|(i, &x)| HyperDual64::new(x, seed(i, j), seed(i, k), 0.0)).collect();
                    let lift2 = |x: &[f64]| x.iter().map(|&v| HyperDual64::from(v)).collect::<Vec<_>>();
                    let tau = inverse_dynamics(&robot, &lift2(&q), &qd_jk, &lift2(&qdd), true);
                    let psi: f64 = tau.iter().zip(&nu).map(|(t, v)| t.eps1eps2 * v).sum();
                    let err = (psi - psi_vv[(j, k)]).abs();
                    assert!(err < 1e-12 * scale, "{}: ∂²ψ/∂q̇_{j}∂q̇_{k} off by {err:e}", robot.name);
                }
            }
        }
    }
}

#[test]
fn forward_then_inverse_dynamics_round_trips() {
    let mut rng = SplitMix64::new(4);
    for robot in robots() {
        for _ in 0..100 {
            let (q, qd, tau) = random_state(&robot, &mut rng);
            let tau: Vec<f64> = tau.iter().map(|t| t * 10.0).collect();
            let qdd = forward_dynamics(&robot, &q, &qd, &tau).unwrap();
            let back = inverse_dynamics(&robot, &q, &qd, qdd.as_slice(), true);
            let err = (back - DVector::from_column_slice(&tau)).amax();
            assert!(err < 1e-10 * (1.0 + amax(tau.iter().copied())), "{}: round trip error {err}", robot.name);
        }
    }
}

#[test]
fn kinetic_energy_changes_by_the_power_of_the_torques() {
    // Energy balance along a simulated motion without gravity: d/dt(½ q̇ᵀMq̇) = τᵀq̇.
    let mut rng = SplitMix64::new(5);
    let mut robot = dexplore::robot::rediestro();
    robot.gravity = nalgebra::Vector3::zeros();
    let (mut q, mut qd, _) = random_state(&robot, &mut rng);
    let tau: Vec<f64> = (0..7).map(|_| rng.normal()).collect();
    let energy = |q: &[f64], qd: &[f64]| {
        let v = DVector::from_column_slice(qd);
        0.5 * (v.transpose() * mass_matrix(&robot, q) * &v)[0]
    };
    let (dt, steps) = (1e-4, 200);
    let e0 = energy(&q, &qd);
    let mut work = 0.0;
    for _ in 0..steps {
        // RK4 on (q, q̇) with constant τ; the work integrates τᵀq̇ with the same stages.
        let f = |q: &[f64], qd: &[f64]| forward_dynamics(&robot, q, qd, &tau).unwrap();
        let k1v = f(&q, &qd);
        let k1x = qd.clone();
        let x2 = along(&q, &k1x, dt / 2.0);
        let v2 = along(&qd, k1v.as_slice(), dt / 2.0);
        let k2v = f(&x2, &v2);
        let x3 = along(&q, &v2, dt / 2.0);
        let v3 = along(&qd, k2v.as_slice(), dt / 2.0);
        let k3v = f(&x3, &v3);
        let x4 = along(&q, &v3, dt);
        let v4 = along(&qd, k3v.as_slice(), dt);
        let k4v = f(&x4, &v4);
        let p = |v: &[f64]| v.iter().zip(&tau).map(|(a, b)| a * b).sum::<f64>();
        work += dt / 6.0 * (p(&qd) + 2.0 * p(&v2) + 2.0 * p(&v3) + p(&v4));
        for i in 0..7 {
            q[i] += dt / 6.0 * (k1x[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
    }
    let e1 = energy(&q, &qd);
    assert!(((e1 - e0) - work).abs() < 1e-8 * (1.0 + e0.abs()), "ΔE = {} but work = {work}", e1 - e0);
}

fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn vector(v: &serde_json::Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

#[test]
fn random_urdf_arm_agrees_with_pinocchio() {
    let robot = random_arm();
    assert_eq!(robot.dof(), 7);
    let text = std::fs::read_to_string(data("random_arm_pinocchio.json")).unwrap();
    let fixture: serde_json::Value = serde_json::from_str(&text).unwrap();
    let samples = fixture["samples"].as_array().unwrap();
    assert!(samples.len() >= 20);
    for s in samples {
        let (q, qd, qdd) = (vector(&s["q"]), vector(&s["qd"]), vector(&s["qdd"]));
        let chain = forward(&robot, &q);
        let p = vector(&s["tool_position"]);
        assert!(amax((0..3).map(|i| chain.tool.pos[i] - p[i])) < 1e-12, "tool position");
        let r = matrix(&s["tool_rotation"]);
        assert!(amax((0..9).map(|k| chain.tool.rot[(k / 3, k % 3)] - r[(k / 3, k % 3)])) < 1e-12, "tool rotation");
        assert!((chain.geometric_jacobian(&robot) - matrix(&s["jacobian"])).amax() < 1e-12, "jacobian");
        assert!((mass_matrix(&robot, &q) - matrix(&s["mass_matrix"])).amax() < 1e-11, "mass matrix");
        let tau = inverse_dynamics(&robot, &q, &qd, &qdd, true);
        assert!(amax(tau.iter().zip(vector(&s["tau"])).map(|(a, b)| a - b)) < 1e-10, "rnea");
        assert!(amax(gravity(&robot, &q).iter().zip(vector(&s["gravity_torque"])).map(|(a, b)| a - b)) < 1e-10);
        assert!(amax(bias(&robot, &q, &qd).iter().zip(vector(&s["bias"])).map(|(a, b)| a - b)) < 1e-10);
        let (dq, dqd) = inverse_dynamics_derivatives(&robot, &q, &qd, &qdd);
        assert!((dq - matrix(&s["dtau_dq"])).amax() < 1e-9, "∂ID/∂q");
        assert!((dqd - matrix(&s["dtau_dqd"])).amax() < 1e-9, "∂ID/∂q̇");
    }
}

/// `robot::to_urdf` read back by the URDF parser (a separate code path: urdf-rs, fixed-joint
/// folding, rpy angles) gives the same operation-point frame, geometric Jacobian, mass matrix
/// and bias torques at random states, on the DH-built arms and on the random URDF arm. The
/// Python tests load the same text into Pinocchio.
#[test]
fn a_written_urdf_reads_back_as_the_same_arm() {
    let mut rng = SplitMix64::new(17);
    for robot in robots() {
        let text = dexplore::robot::to_urdf(&robot);
        let back = dexplore::robot::parse_robot(&text, std::path::Path::new("written.urdf"), &Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}\n{text}", robot.name));
        assert_eq!(back.dof(), robot.dof());
        assert_eq!(back.joint_ranges(), robot.joint_ranges(), "{}", robot.name);
        for _ in 0..20 {
            let (q, qd, _) = random_state(&robot, &mut rng);
            let (a, b) = (forward(&robot, &q), forward(&back, &q));
            assert!((a.tool.pos - b.tool.pos).amax() < 1e-13, "{}", robot.name);
            assert!((a.tool.rot - b.tool.rot).amax() < 1e-13, "{}", robot.name);
            let (ja, jb) = (a.geometric_jacobian(&robot), b.geometric_jacobian(&back));
            assert!((&ja - &jb).amax() < 1e-12, "{}", robot.name);
            let (ma, mb) = (mass_matrix(&robot, &q), mass_matrix(&back, &q));
            assert!((&ma - &mb).amax() < 1e-12 * (1.0 + ma.amax()), "{}", robot.name);
            // Gravity: a URDF has none, and its readers take (0, 0, −9.81).
            let mut with_urdf_gravity = robot.clone();
            with_urdf_gravity.gravity = back.gravity;
            let (ba, bb) = (bias(&with_urdf_gravity, &q, &qd), bias(&back, &q, &qd));
            assert!((&ba - &bb).amax() < 1e-11 * (1.0 + ba.amax()), "{}", robot.name);
        }
    }
}
