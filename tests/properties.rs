//! Property tests (issue 11): random serial arms within the documented limits (2–16 joints: one
//! joint serves no task,
//! random DH parameters, masses and physically valid inertias, revolute and prismatic joints)
//! never make `measures`, the batch evaluator or a voxel map panic or emit NaN, and stretched
//! planar arms, singular by construction, give M2 = ∞ and M1 = M3 = M4 = 0.

use dexplore::batch::{CpuEvaluator, Evaluator, Outputs};
use dexplore::robot::{DhConvention, DhRow, from_dh};
use dexplore::robot::{Inertial, JointKind, Robot, Task};
use dexplore::spatial::Frame;
use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;

/// One link: kind, a, d, α, θ, mass, centre of mass, principal moments (I₃ within the triangle
/// inequality of I₁, I₂) and the rotation of the principal axes.
type Link = (bool, f64, f64, f64, f64, f64, [f64; 3], [f64; 3], [f64; 3]);

fn link() -> impl Strategy<Value = Link> {
    (
        prop::bool::weighted(0.8),
        -1.0..1.0f64,
        -1.0..1.0f64,
        -3.2..3.2f64,
        -3.2..3.2f64,
        0.05..20.0f64,
        prop::array::uniform3(-0.3..0.3f64),
        prop::array::uniform3(0.0..1.0f64),
        prop::array::uniform3(-3.2..3.2f64),
    )
}

fn robot_of(links: &[Link]) -> Robot {
    let rows: Vec<DhRow> = links
        .iter()
        .map(|&(revolute, a, d, alpha, theta, mass, com, m, axes)| {
            // Principal moments ≥ 1e-3 kg m² satisfying I₃ ∈ [|I₁ − I₂|, I₁ + I₂].
            let (i1, i2) = (1e-3 + m[0], 1e-3 + m[1]);
            let i3 = (i1 - i2).abs() + m[2] * (i1 + i2 - (i1 - i2).abs());
            let r = Rotation3::from_euler_angles(axes[0], axes[1], axes[2]).into_inner();
            let inertia = r * Matrix3::from_diagonal(&Vector3::new(i1, i2, i3)) * r.transpose();
            DhRow {
                kind: if revolute { JointKind::Revolute } else { JointKind::Prismatic },
                a,
                d,
                alpha,
                theta,
                inertial: Inertial { mass, com: Vector3::from(com), inertia: (inertia + inertia.transpose()) * 0.5 },
                limits: None,
            }
        })
        .collect();
    let mut robot = from_dh("random", DhConvention::Standard, &rows, Frame::identity());
    robot.gravity = Vector3::new(0.0, 0.0, -9.81);
    robot.task = match robot.dof() {
        n if n >= 6 => Task::Pose,
        n if n >= 3 => Task::Position,
        _ => Task::Planar,
    };
    robot
}

fn arm_and_q() -> impl Strategy<Value = (Vec<Link>, Vec<f64>)> {
    prop::collection::vec(link(), 2..=16).prop_flat_map(|links| {
        let n = links.len();
        (Just(links), prop::collection::vec(-3.2..3.2f64, n))
    })
}

proptest! {
    // A fixed seed, so that a failure is reproducible (the shrunk input is printed).
    #![proptest_config(ProptestConfig {
        cases: 500,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261216),
        ..ProptestConfig::default()
    })]

    #[test]
    fn measures_are_finite_and_in_range_on_random_arms((links, q) in arm_and_q()) {
        let robot = robot_of(&links);
        prop_assert!(robot.validate().is_ok(), "{:?}", robot.validate());
        let r = dexplore::commands::measures(&robot, &q, Some(&vec![0.5; q.len()])).unwrap();
        for (what, x) in [("m1", r.m1), ("m3", r.m3), ("m4", r.m4), ("dci", r.dci), ("cond_m", r.cond_m)] {
            prop_assert!(x.is_finite(), "{what} = {x}");
        }
        prop_assert!(r.m2.is_finite() || r.m2 == f64::INFINITY, "m2 = {}", r.m2);
        prop_assert!(r.m1 >= 0.0 && r.m4 >= 0.0 && (0.0..=1.0 + 1e-12).contains(&r.m3), "{} {} {}", r.m1, r.m3, r.m4);
        prop_assert!(r.m2 >= 1.0 - 1e-12 && r.cond_m >= 1.0 - 1e-12, "{} {}", r.m2, r.cond_m);
        for row in r.mass_matrix.iter().chain(r.jacobian.iter()) {
            prop_assert!(row.iter().all(|x| x.is_finite()));
        }
        prop_assert!(r.gravity.iter().chain(r.bias.iter().flatten()).all(|x| x.is_finite()));
    }

    #[test]
    fn the_batch_evaluator_matches_measures_on_random_arms((links, q) in arm_and_q()) {
        let robot = robot_of(&links);
        let e = CpuEvaluator::new().evaluate(&robot, &q, Outputs::ALL).unwrap();
        let r = dexplore::commands::measures(&robot, &q, None).unwrap();
        let rel = |a: f64, b: f64| if a == b { 0.0 } else { (a - b).abs() / b.abs().max(1e-300) };
        prop_assert!(e[0].m.iter().all(|x| !x.is_nan()) && !e[0].dci.is_nan() && !e[0].cond_m.is_nan(), "{:?}", e[0]);
        for (x, y) in [(e[0].m[0], r.m1), (e[0].m[2], r.m3), (e[0].m[3], r.m4), (e[0].dci, r.dci)] {
            prop_assert!(rel(x, y) <= 1e-9 || (x - y).abs() <= 1e-12, "{x} vs {y}");
        }
    }

    #[test]
    fn stretched_planar_arms_are_singular((lengths, q0) in (prop::collection::vec(0.1..2.0f64, 2..=16), 0.0..1.0f64)) {
        // All axes parallel (α = 0), q = 0: the links lie along x, the 2-row Jacobian has rank 1.
        let links: Vec<Link> = lengths
            .iter()
            .map(|&a| (true, a, 0.0, 0.0, 0.0, 1.0, [0.0; 3], [0.1, 0.1, 0.5], [0.0; 3]))
            .collect();
        let mut robot = robot_of(&links);
        robot.task = Task::Planar;
        let _ = q0;
        let r = dexplore::commands::measures(&robot, &vec![0.0; lengths.len()], None).unwrap();
        prop_assert!(r.m2 == f64::INFINITY, "M2 = {}", r.m2);
        prop_assert!(r.m1 == 0.0 && r.m3 == 0.0 && r.m4 == 0.0, "M1 {} M3 {} M4 {}", r.m1, r.m3, r.m4);
        let e = CpuEvaluator::new().evaluate(&robot, &vec![0.0; lengths.len()], Outputs::ALL).unwrap();
        prop_assert!(e[0].m[1] == f64::INFINITY && e[0].m[0] == 0.0 && e[0].m[2] == 0.0 && e[0].m[3] == 0.0, "{:?}", e[0]);
    }

    #[test]
    fn voxel_maps_of_random_arms_are_finite(links in prop::collection::vec(link(), 3..=8)) {
        let robot = robot_of(&links);
        let opts = dexplore::explore::map::VoxelMapOptions { voxel: 0.2, samples: 500, seed: 3 };
        let map = dexplore::explore::map::voxel_map(&robot, &CpuEvaluator::new(), &opts).unwrap();
        prop_assert!(!map.voxels.is_empty());
        for v in map.voxels.values() {
            prop_assert!(v.best.iter().all(|x| !x.is_nan()), "{:?}", v.best);
        }
    }
}
