//! Every derivative against central finite differences, at ≥ 100 random configurations of each
//! robot (planar3, rediestro, and the random URDF arm with prismatic joints).

mod common;

use common::*;
use dexplore::dynamics::{inverse_dynamics, inverse_dynamics_derivatives, mass_matrix};
use dexplore::kinematics::{forward, jdot_qdot, measure_jacobian};
use dexplore::measures::{DciWeights, KinematicMeasures, Measure, dci, dci_gradient, measure_gradient};
use dexplore::util::SplitMix64;
use nalgebra::DMatrix;

const CONFIGS: usize = 100;

#[test]
fn jacobian_matches_finite_differences_of_forward_kinematics() {
    let mut rng = SplitMix64::new(21);
    let h = 1e-6;
    for robot in robots() {
        for _ in 0..CONFIGS {
            let (q, _, _) = random_state(&robot, &mut rng);
            let j = forward(&robot, &q).geometric_jacobian(&robot);
            for k in 0..robot.dof() {
                let (fp, fm) = (forward(&robot, &bump(&q, k, h)), forward(&robot, &bump(&q, k, -h)));
                let dp = (fp.tool.pos - fm.tool.pos) / (2.0 * h);
                // Angular rows: R(q + h e_k) R(q − h e_k)ᵀ ≈ I + 2h[ω]×; read ω from its skew part.
                let d = fp.tool.rot * fm.tool.rot.transpose();
                let dr = nalgebra::Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)])
                    / (4.0 * h);
                for i in 0..3 {
                    assert!((j[(i, k)] - dp[i]).abs() < 1e-7, "{} linear ({i},{k})", robot.name);
                    assert!(
                        (j[(3 + i, k)] - dr[i]).abs() < 1e-7,
                        "{} angular ({i},{k}): {} vs {}",
                        robot.name,
                        j[(3 + i, k)],
                        dr[i]
                    );
                }
            }
        }
    }
}

#[test]
fn jdot_qdot_matches_finite_differences() {
    let mut rng = SplitMix64::new(22);
    let h = 1e-6;
    for robot in robots() {
        for _ in 0..CONFIGS {
            let (q, qd, _) = random_state(&robot, &mut rng);
            let [a, dw] = jdot_qdot(&robot, &forward(&robot, &q), &qd);
            let jp = forward(&robot, &along(&q, &qd, h)).geometric_jacobian(&robot);
            let jm = forward(&robot, &along(&q, &qd, -h)).geometric_jacobian(&robot);
            let fd = (jp - jm) / (2.0 * h) * nalgebra::DVector::from_column_slice(&qd);
            let scale = 1.0 + fd.amax();
            for i in 0..3 {
                assert!((a[i] - fd[i]).abs() < 1e-6 * scale, "{}: J̇q̇ linear {i}: {} vs {}", robot.name, a[i], fd[i]);
                assert!((dw[i] - fd[3 + i]).abs() < 1e-6 * scale, "{}: J̇q̇ angular {i}", robot.name);
            }
        }
    }
}

#[test]
fn inverse_dynamics_derivatives_match_finite_differences() {
    let mut rng = SplitMix64::new(23);
    let h = 1e-6;
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..CONFIGS {
            let (q, qd, qdd) = random_state(&robot, &mut rng);
            let (dq, dqd) = inverse_dynamics_derivatives(&robot, &q, &qd, &qdd);
            for k in 0..n {
                let fq = (inverse_dynamics(&robot, &bump(&q, k, h), &qd, &qdd, true)
                    - inverse_dynamics(&robot, &bump(&q, k, -h), &qd, &qdd, true))
                    / (2.0 * h);
                let fqd = (inverse_dynamics(&robot, &q, &bump(&qd, k, h), &qdd, true)
                    - inverse_dynamics(&robot, &q, &bump(&qd, k, -h), &qdd, true))
                    / (2.0 * h);
                let scale = 1.0 + fq.amax().max(fqd.amax());
                assert!((dq.column(k) - &fq).amax() < 1e-6 * scale, "{}: ∂ID/∂q col {k}", robot.name);
                assert!((dqd.column(k) - &fqd).amax() < 1e-6 * scale, "{}: ∂ID/∂q̇ col {k}", robot.name);
            }
        }
    }
}

fn measure_at(robot: &dexplore::Robot, q: &[f64], m: Measure) -> f64 {
    KinematicMeasures::of(&measure_jacobian(robot, &forward(robot, q))).get(m)
}

#[test]
fn measure_gradients_match_finite_differences() {
    let mut rng = SplitMix64::new(24);
    let h = 1e-6;
    for robot in robots() {
        let mut tested = 0;
        while tested < CONFIGS {
            let (q, _, _) = random_state(&robot, &mut rng);
            let km = KinematicMeasures::of(&measure_jacobian(&robot, &forward(&robot, &q)));
            // Stay away from singularities and from (nearly) repeated σ₁ or σ_m, where M2 and M4
            // are not differentiable.
            let sv = &km.singular_values;
            let m = sv.len();
            if km.m2 > 1e3 || (m > 1 && ((sv[0] - sv[1]) < 1e-3 * sv[0] || (sv[m - 2] - sv[m - 1]) < 1e-3 * sv[0])) {
                continue;
            }
            tested += 1;
            for measure in Measure::ALL {
                let g = measure_gradient(&robot, &q, measure).unwrap();
                for k in 0..robot.dof() {
                    let fd = (measure_at(&robot, &bump(&q, k, h), measure)
                        - measure_at(&robot, &bump(&q, k, -h), measure))
                        / (2.0 * h);
                    let scale = 1.0 + g.amax();
                    assert!(
                        (g[k] - fd).abs() < 1e-6 * scale,
                        "{} {}: ∂/∂q{k} = {} but finite differences give {fd}",
                        robot.name,
                        measure.name(),
                        g[k]
                    );
                }
            }
        }
    }
}

#[test]
fn m1_and_m3_gradients_are_exact_where_singular_values_repeat() {
    // At REDIESTRO's home all six singular values are (nearly) equal; M1 and M3 stay smooth.
    let robot = dexplore::robot::rediestro();
    let q = robot.home.clone().unwrap();
    let h = 1e-6;
    for measure in [Measure::M1, Measure::M3] {
        let g = measure_gradient(&robot, &q, measure).unwrap();
        for k in 0..7 {
            let fd = (measure_at(&robot, &bump(&q, k, h), measure) - measure_at(&robot, &bump(&q, k, -h), measure))
                / (2.0 * h);
            assert!((g[k] - fd).abs() < 1e-7, "{}: {} vs {fd}", measure.name(), g[k]);
        }
    }
}

/// ∇μ (contracted inside the closed form of ∂M/∂q) against central differences of μ and, to
/// rounding, against μ in dual numbers through the CRBA (forward mode, a second algorithm).
#[test]
fn dci_gradient_matches_finite_differences() {
    use num_dual::Dual64;
    let mut rng = SplitMix64::new(25);
    let h = 1e-6;
    for robot in robots() {
        let n = robot.dof();
        let weights: Vec<f64> = (0..n * (n + 1) / 2).map(|_| rng.range(0.1, 2.0)).collect();
        for q_weights in [DciWeights::identity(), DciWeights(Some(weights))] {
            for _ in 0..CONFIGS {
                let (q, _, _) = random_state(&robot, &mut rng);
                let g = dci_gradient(&robot, &q, &q_weights);
                let mu = |q: &[f64]| dci::<f64>(&mass_matrix(&robot, q), &q_weights);
                for k in 0..n {
                    let fd = (mu(&bump(&q, k, h)) - mu(&bump(&q, k, -h))) / (2.0 * h);
                    assert!((g[k] - fd).abs() < 1e-6 * (1.0 + g.amax()), "{}: ∂μ/∂q{k}", robot.name);
                    let seeded: Vec<Dual64> =
                        q.iter().enumerate().map(|(i, &x)| Dual64::new(x, if i == k { 1.0 } else { 0.0 })).collect();
                    let want = dci(&mass_matrix(&robot, &seeded), &q_weights).eps;
                    assert!(
                        (g[k] - want).abs() < 1e-12 * (1.0 + want.abs()),
                        "{}: ∂μ/∂q{k}: {} vs {want}",
                        robot.name,
                        g[k]
                    );
                }
            }
        }
    }
}

#[test]
fn dci_of_an_isotropic_mass_matrix_is_zero_and_matches_its_definition() {
    let m = DMatrix::<f64>::identity(4, 4) * 3.0;
    assert_eq!(dci(&m, &DciWeights::identity()), 0.0);
    // A hand-computed case: M = [[2, 1], [1, 4]]: ε = 3, η = (−1, 1, 1), μ = ½(1 + 1 + 1).
    let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 4.0]);
    assert!((dci(&m, &DciWeights::identity()) - 1.5).abs() < 1e-15);
    let w = DciWeights(Some(vec![1.0, 2.0, 3.0]));
    assert!((dci(&m, &w) - 0.5 * (1.0 + 2.0 + 3.0)).abs() < 1e-15);
}

#[test]
fn power_gradient_matches_finite_differences_of_nu_dot_inverse_dynamics() {
    // ψ(q, q̇) = νᵀ ID(q, q̇, q̈) at fixed q̈, ν: its analytic gradient (one sweep, rigid-motion
    // invariance) against central differences of the RNEA, and τ, Mν against RNEA and CRBA.
    use dexplore::dynamics::{power_gradient, world_inertias};
    let mut rng = SplitMix64::new(29);
    let h = 1e-6;
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..CONFIGS {
            let (q, qd, qdd) = random_state(&robot, &mut rng);
            let nu: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let chain = forward(&robot, &q);
            let p = power_gradient(&robot, &chain, &world_inertias(&robot, &chain), &qd, &qdd, &nu);
            let psi = |q: &[f64], qd: &[f64]| -> f64 {
                inverse_dynamics(&robot, q, qd, &qdd, true).iter().zip(&nu).map(|(a, b)| a * b).sum()
            };
            let tau = inverse_dynamics(&robot, &q, &qd, &qdd, true);
            let m_nu = mass_matrix(&robot, &q) * nalgebra::DVector::from_column_slice(&nu);
            let scale = 1.0 + tau.amax() + m_nu.amax();
            assert!((&p.tau - &tau).amax() < 1e-9 * scale, "{}: τ", robot.name);
            assert!((&p.m_nu - &m_nu).amax() < 1e-9 * scale, "{}: Mν", robot.name);
            for k in 0..n {
                let dq = (psi(&bump(&q, k, h), &qd) - psi(&bump(&q, k, -h), &qd)) / (2.0 * h);
                let dv = (psi(&q, &bump(&qd, k, h)) - psi(&q, &bump(&qd, k, -h))) / (2.0 * h);
                let s = 1.0 + dq.abs() + dv.abs();
                assert!((p.dq[k] - dq).abs() < 1e-6 * s, "{}: ∂ψ/∂q{k}: {} vs FD {dq}", robot.name, p.dq[k]);
                assert!((p.dqd[k] - dv).abs() < 1e-6 * s, "{}: ∂ψ/∂q̇{k}: {} vs FD {dv}", robot.name, p.dqd[k]);
            }
        }
    }
}

/// The closed-form ∂M/∂q_k against central differences of the CRBA and against dual numbers
/// through the CRBA (a second algorithm), on every test robot (prismatic joints included).
#[test]
fn mass_matrix_derivatives_match_finite_differences_and_dual_numbers() {
    use dexplore::dynamics::mass_matrix_derivatives;
    use num_dual::Dual64;
    let mut rng = SplitMix64::new(26);
    let h = 1e-6;
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..CONFIGS {
            let (q, _, _) = random_state(&robot, &mut rng);
            let dm = mass_matrix_derivatives(&robot, &q);
            for k in 0..n {
                let fd = (mass_matrix(&robot, &bump(&q, k, h)) - mass_matrix(&robot, &bump(&q, k, -h))) / (2.0 * h);
                let qd: Vec<Dual64> =
                    q.iter().enumerate().map(|(i, &v)| Dual64::new(v, if i == k { 1.0 } else { 0.0 })).collect();
                let dual = mass_matrix(&robot, &qd).map(|x| x.eps);
                let scale = 1.0 + fd.amax();
                assert!((&dm[k] - &fd).amax() < 1e-6 * scale, "{}: ∂M/∂q_{k} vs differences", robot.name);
                assert!((&dm[k] - &dual).amax() < 1e-11 * scale, "{}: ∂M/∂q_{k} vs dual numbers", robot.name);
            }
        }
    }
}

/// The analytic first and second derivatives of the operation-point frame
/// (`kinematics::tool_along`, `tool_along2`) against central differences of forward kinematics
/// (first: of the frame; second: of the first derivative), on every robot including prismatic
/// joints, every pair of joints.
#[test]
fn tool_frame_derivatives_match_finite_differences() {
    use dexplore::kinematics::{tool_along, tool_along2};
    let mut rng = SplitMix64::new(29);
    let h = 1e-5;
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..20 {
            let (q, _, _) = random_state(&robot, &mut rng);
            let c = forward(&robot, &q);
            for i in 0..n {
                let (fp, fm) = (forward(&robot, &bump(&q, i, h)), forward(&robot, &bump(&q, i, -h)));
                let d = tool_along(&robot, &c, i);
                let fd_p = (fp.tool.pos - fm.tool.pos) / (2.0 * h);
                let fd_r = (fp.tool.rot - fm.tool.rot) / (2.0 * h);
                assert!((d.pos.map(|x| x.eps) - fd_p).amax() < 1e-8, "{} ∂p/∂q{i}", robot.name);
                assert!((d.rot.map(|x| x.eps) - fd_r).amax() < 1e-8, "{} ∂R/∂q{i}", robot.name);
                for j in 0..n {
                    // ∂²/∂q_i∂q_j as the central difference along q_i of ∂/∂q_j.
                    let (gp, gm) = (tool_along(&robot, &fp, j), tool_along(&robot, &fm, j));
                    let fd2_p = (gp.pos.map(|x| x.eps) - gm.pos.map(|x| x.eps)) / (2.0 * h);
                    let fd2_r = (gp.rot.map(|x| x.eps) - gm.rot.map(|x| x.eps)) / (2.0 * h);
                    let d2 = tool_along2(&robot, &c, i, j);
                    assert!((d2.pos.map(|x| x.eps1eps2) - fd2_p).amax() < 1e-7, "{} ∂²p/∂q{i}∂q{j}", robot.name);
                    assert!((d2.rot.map(|x| x.eps1eps2) - fd2_r).amax() < 1e-7, "{} ∂²R/∂q{i}∂q{j}", robot.name);
                    // The first-order parts are the two directions' own derivatives.
                    assert_eq!(d2.pos.map(|x| x.eps1), d.pos.map(|x| x.eps));
                    assert_eq!(d2.rot.map(|x| x.eps2), tool_along(&robot, &c, j).rot.map(|x| x.eps));
                }
            }
        }
    }
}

/// Every frame of `kinematics::chain_along` (the dual chain RRODM's Jacobian differentiates
/// through, built from the f64 frames) against forward kinematics run in dual numbers seeded on
/// the same joint, and `dynamics::world_inertias_along` against the world inertias of those
/// dual frames, on every robot including prismatic joints.
#[test]
fn chain_along_is_forward_kinematics_in_dual_numbers() {
    use dexplore::kinematics::chain_along;
    use num_dual::Dual64;
    let mut rng = SplitMix64::new(31);
    for robot in robots() {
        let n = robot.dof();
        for _ in 0..20 {
            let (q, _, _) = random_state(&robot, &mut rng);
            let c = forward(&robot, &q);
            for k in 0..n {
                let seeded: Vec<Dual64> =
                    q.iter().enumerate().map(|(i, &x)| Dual64::new(x, if i == k { 1.0 } else { 0.0 })).collect();
                let want = forward(&robot, &seeded);
                let got = chain_along(&robot, &c, k);
                // The links' world inertias carried along, through M and ID, which read all of them.
                let bodies = dexplore::dynamics::world_inertias(&robot, &c);
                let along = dexplore::dynamics::world_inertias_along(&robot, &c, &bodies, k);
                let direct = dexplore::dynamics::world_inertias(&robot, &want);
                let qd: Vec<Dual64> = (0..n).map(|i| Dual64::from(0.3 + 0.1 * i as f64)).collect();
                let m = |b: &[_]| dexplore::dynamics::mass_matrix_with(&robot, &want, b);
                let id = |b: &[_]| dexplore::dynamics::inverse_dynamics_with(&robot, &want, b, &qd, &qd, true);
                for (a, b) in m(&along).iter().zip(m(&direct).iter()).chain(id(&along).iter().zip(id(&direct).iter())) {
                    assert!(
                        (a.re - b.re).abs() < 1e-12 * (1.0 + b.re.abs())
                            && (a.eps - b.eps).abs() < 1e-12 * (1.0 + b.eps.abs()),
                        "{}: inertias along joint {k}: {a} vs {b}",
                        robot.name
                    );
                }
                let frames = want.joint.iter().zip(&got.joint).chain([(&want.tool, &got.tool)]);
                for (j, (w, g)) in frames.enumerate() {
                    for (a, b) in w.rot.iter().zip(g.rot.iter()).chain(w.pos.iter().zip(g.pos.iter())) {
                        assert!(
                            (a.re - b.re).abs() < 1e-12 && (a.eps - b.eps).abs() < 1e-12,
                            "{}: frame {j} along joint {k}: {a} vs {b}",
                            robot.name
                        );
                    }
                }
            }
        }
    }
}
