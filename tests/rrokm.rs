//! RROKM on the thesis's scenarios: constraints, optimality against dense sampling and
//! finite-difference KKT residuals, the claims of SPEC §6, and bad input.

mod common;

use common::*;
use dexplore::batch::CpuEvaluator;
use dexplore::commands::{Motion, motion_rows, run_rrokm};
use dexplore::explore::map::planar3r_ik;
use dexplore::kinematics::{forward, measure_jacobian};
use dexplore::measures::{KinematicMeasures, Measure};
use dexplore::resolve::rrokm::velocity_perturbation;
use dexplore::scenario::{Scenario, builtin_scenario, builtin_scenario_names};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::sync::OnceLock;

fn run(name: &str, m: Measure) -> (Scenario, Motion) {
    let s = builtin_scenario(name).unwrap();
    let motion = run_rrokm(&s, Some(m), &CpuEvaluator::new()).unwrap();
    (s, motion)
}

/// The runs every test looks at, computed once.
fn runs() -> &'static Vec<(String, Measure, Scenario, Motion)> {
    static RUNS: OnceLock<Vec<(String, Measure, Scenario, Motion)>> = OnceLock::new();
    RUNS.get_or_init(|| {
        let mut v = Vec::new();
        for name in builtin_scenario_names() {
            for m in [Measure::M3, Measure::M1, Measure::M2] {
                if name.starts_with("rediestro") && m != Measure::M3 {
                    continue;
                }
                let (s, motion) = run(name, m);
                v.push((name.to_string(), m, s, motion));
            }
        }
        v
    })
}

fn get(name: &str, m: Measure) -> &'static (String, Measure, Scenario, Motion) {
    runs().iter().find(|r| r.0 == name && r.1 == m).unwrap()
}

fn measure(robot: &dexplore::Robot, q: &[f64], m: Measure) -> f64 {
    KinematicMeasures::of(&measure_jacobian(robot, &forward(robot, q))).get(m)
}

#[test]
fn the_path_constraint_holds_at_every_sample_of_every_builtin_scenario() {
    for (name, m, s, motion) in runs() {
        let rows = motion_rows(&s.robot, s, motion);
        let worst = rows.error.iter().copied().fold(0.0, f64::max);
        eprintln!("{name} ({}): worst constraint error {worst:e} m", m.name());
        assert!(worst <= 1e-12, "{name} ({}): constraint error {worst:e}", m.name());
        assert_eq!(motion.q.len(), s.samples);
    }
}

#[test]
fn line_b_starts_at_the_best_of_a_dense_sampling_of_the_self_motion_set() {
    for m in [Measure::M3, Measure::M1] {
        let (_, _, s, motion) = get("planar-rrokm-line-b", m);
        let target = s.path.at(0.0);
        let mut dense = f64::MIN;
        for i in 0..5000 {
            for elbow in [1.0, -1.0] {
                if let Some(q) =
                    planar3r_ik(&[1.0, 1.0, 1.0], target.p.x, target.p.y, 2.0 * PI * i as f64 / 5000.0, elbow)
                {
                    dense = dense.max(measure(&s.robot, &q, m));
                }
            }
        }
        let start = measure(&s.robot, &motion.q[0], m);
        assert!(start >= dense - 1e-12, "{}: start {start} below dense sampling {dense}", m.name());
        assert!(start - dense <= 1e-6, "{}: start {start} vs dense sampling {dense}", m.name());
    }
}

/// KKT residual with an independent gradient (central differences of the measure) and the
/// analytic position Jacobian rows: ‖(I − A⁺A)∇f‖∞.
fn fd_kkt(robot: &dexplore::Robot, q: &[f64], m: Measure) -> f64 {
    let h = 1e-6;
    let g = DVector::from_iterator(
        q.len(),
        (0..q.len()).map(|k| (measure(robot, &bump(q, k, h), m) - measure(robot, &bump(q, k, -h), m)) / (2.0 * h)),
    );
    let j = forward(robot, q).geometric_jacobian(robot);
    // The constraint's rows: the task's (x, y; x, y, z; or all six, whose range is the pose
    // error's).
    let a: DMatrix<f64> = match robot.task {
        dexplore::robot::Task::Planar => j.rows(0, 2).into_owned(),
        dexplore::robot::Task::Position => j.rows(0, 3).into_owned(),
        dexplore::robot::Task::Pose => j,
    };
    let lambda = (&a * a.transpose()).lu().solve(&(&a * &g)).unwrap();
    (g - a.transpose() * lambda).amax()
}

#[test]
fn every_later_sample_is_a_local_optimum() {
    for m in [Measure::M3, Measure::M1] {
        for name in ["planar-rrokm-line-a", "planar-rrokm-line-b"] {
            let (_, _, s, motion) = get(name, m);
            for (k, (t, q)) in motion.t.iter().zip(&motion.q).enumerate().skip(1) {
                // Finite-difference gradient projected on the constraint's tangent (not the SQP's
                // own KKT measure, which it stops on).
                let r = fd_kkt(&s.robot, q, m);
                assert!(r <= 1e-7, "{name} {}: FD KKT residual {r} at t = {t}", m.name());
                // Dense sampling of the self-motion set within 0.05 rad finds nothing better.
                if k % 10 == 0 {
                    let target = s.path.at(*t);
                    let phi: f64 = q.iter().sum();
                    let best = measure(&s.robot, q, m);
                    for i in 0..=2000 {
                        let p = phi - 0.1 + 0.2 * i as f64 / 2000.0;
                        for elbow in [1.0, -1.0] {
                            if let Some(qq) = planar3r_ik(&[1.0, 1.0, 1.0], target.p.x, target.p.y, p, elbow) {
                                let near = qq
                                    .iter()
                                    .zip(q)
                                    .all(|(a, b)| ((a - b + PI).rem_euclid(2.0 * PI) - PI).abs() <= 0.05);
                                if near {
                                    assert!(
                                        measure(&s.robot, &qq, m) <= best + 1e-9,
                                        "{name}: a nearby point is better at t = {t}"
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn kkt_residuals_are_tiny_on_rediestro_after_the_start() {
    // Recomputed independently of the SQP (central differences of M3, the geometric Jacobian's
    // task rows), at every sample after the start.
    for name in ["rediestro-rrokm-line", "rediestro-rrokm-circle"] {
        let (_, _, s, motion) = get(name, Measure::M3);
        let worst = motion.q.iter().skip(1).map(|q| fd_kkt(&s.robot, q, Measure::M3)).fold(0.0, f64::max);
        eprintln!("{name}: worst FD KKT residual {worst:e}");
        assert!(worst <= 1e-7, "{name}: FD KKT residual {worst}");
    }
}

#[test]
fn cond_j_under_m3_is_below_cond_j_under_m1_along_all_of_line_b() {
    let (_, _, s, m3) = get("planar-rrokm-line-b", Measure::M3);
    let (_, _, _, m1) = get("planar-rrokm-line-b", Measure::M1);
    for (a, b) in m3.q.iter().zip(&m1.q) {
        let (c3, c1) = (measure(&s.robot, a, Measure::M2), measure(&s.robot, b, Measure::M2));
        assert!(c3 < c1, "cond under M3 {c3} not below cond under M1 {c1}");
    }
}

#[test]
fn m2_and_m3_give_the_same_planar_motion() {
    for name in ["planar-rrokm-line-a", "planar-rrokm-line-b"] {
        let (_, _, _, a) = get(name, Measure::M2);
        let (_, _, _, b) = get(name, Measure::M3);
        let d = a.q.iter().zip(&b.q).flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs())).fold(0.0, f64::max);
        assert!(d <= 1e-6, "{name}: M2 and M3 motions differ by {d} rad");
    }
}

#[test]
fn proportional_perturbations_give_equal_relative_errors() {
    for m in [Measure::M3, Measure::M1] {
        let (_, _, s, motion) = get("planar-rrokm-line-b", m);
        let p = velocity_perturbation(&s.robot, &s.path, &motion.t, &motion.q, &[1e-3]);
        // At rest (t = 0 here) the ratios are 0/0: those samples are left out, the rest finite.
        assert!(!p.is_empty() && p.len() < motion.t.len() && p.iter().all(|x| x.1.is_finite() && x.2.is_finite()));
        for (_, task, joint) in &p {
            assert!((task - 1e-3).abs() < 1e-12 && (joint - task).abs() < 1e-12, "{task} vs {joint}");
        }
        // The mixed perturbation does not: the joint error differs from the task error.
        let p = velocity_perturbation(&s.robot, &s.path, &motion.t, &motion.q, &[1e-3, 1e-4]);
        assert!(p.iter().any(|(_, a, b)| (a - b).abs() > 1e-6));
    }
}

#[test]
fn rediestro_starts_isotropic_and_the_circle_is_cyclic() {
    for name in ["rediestro-rrokm-line", "rediestro-rrokm-circle"] {
        let (_, _, s, motion) = get(name, Measure::M3);
        let c = measure(&s.robot, &motion.q[0], Measure::M2);
        assert!(c <= 1.001, "{name}: starts at cond {c}");
    }
    let (_, _, _, motion) = get("rediestro-rrokm-circle", Measure::M3);
    let d = motion.q[0].iter().zip(motion.q.last().unwrap()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d <= 1e-6, "the circle does not close: {d} rad");
}
