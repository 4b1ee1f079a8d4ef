//! Property tests (issue 11): random serial arms within the documented limits (2–16 joints: one
//! joint serves no task; random DH parameters, or random URDF joint origins and axes, masses and
//! physically valid inertias, revolute and prismatic joints) never make `measures`, the batch
//! evaluator, a voxel map or RROKM panic or emit NaN; RROKM either follows a short line to
//! 1e-9 m (recomputed from the returned joints) or says why not; and stretched planar arms,
//! singular by construction, give M2 = ∞ and M1 = M3 = M4 = 0.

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

/// A URDF of a random serial chain: joint origins, axes, kinds, masses and inertias from `links`.
fn urdf_of(links: &[Link], axes: &[[f64; 3]]) -> String {
    let mut text = String::from("<robot name=\"random\">\n<link name=\"base\"/>\n");
    for (i, (&(revolute, a, d, alpha, theta, mass, com, m, rot), axis)) in links.iter().zip(axes).enumerate() {
        let (i1, i2) = (1e-3 + m[0], 1e-3 + m[1]);
        let i3 = (i1 - i2).abs() + m[2] * (i1 + i2 - (i1 - i2).abs());
        let r = Rotation3::from_euler_angles(rot[0], rot[1], rot[2]).into_inner();
        let inertia = r * Matrix3::from_diagonal(&Vector3::new(i1, i2, i3)) * r.transpose();
        let parent = if i == 0 { "base".to_string() } else { format!("link{i}") };
        let kind = if revolute { "revolute" } else { "prismatic" };
        let limit = if revolute { "-3.0\" upper=\"3.0" } else { "-0.5\" upper=\"0.5" };
        text += &format!(
            "<link name=\"link{}\"><inertial><origin xyz=\"{} {} {}\"/><mass value=\"{mass}\"/>\
             <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/></inertial></link>\n\
             <joint name=\"j{i}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"link{}\"/>\
             <origin xyz=\"{a} 0 {d}\" rpy=\"{alpha} 0 {theta}\"/><axis xyz=\"{} {} {}\"/>\
             <limit lower=\"{limit}\" effort=\"100\" velocity=\"2\"/></joint>\n",
            i + 1,
            com[0],
            com[1],
            com[2],
            inertia[(0, 0)],
            inertia[(0, 1)],
            inertia[(0, 2)],
            inertia[(1, 1)],
            inertia[(1, 2)],
            inertia[(2, 2)],
            i + 1,
            axis[0],
            axis[1],
            axis[2],
        );
    }
    text + "</robot>\n"
}

/// A unit axis (a random direction, or a coordinate axis when the draw is short).
fn axis() -> impl Strategy<Value = [f64; 3]> {
    prop::array::uniform3(-1.0..1.0f64).prop_map(|v| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n < 0.1 { [0.0, 0.0, 1.0] } else { [v[0] / n, v[1] / n, v[2] / n] }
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

    #[test]
    fn random_urdf_arms_load_and_give_finite_measures(
        (links, axes, q) in prop::collection::vec((link(), axis()), 2..=16).prop_flat_map(|la| {
            let n = la.len();
            let (links, axes): (Vec<Link>, Vec<[f64; 3]>) = la.into_iter().unzip();
            (Just(links), Just(axes), prop::collection::vec(-0.5..0.5f64, n))
        })
    ) {
        let text = urdf_of(&links, &axes);
        let robot = dexplore::robot::parse_robot(&text, std::path::Path::new("random.urdf"), &Default::default());
        let robot = robot.map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(robot.dof(), links.len());
        let r = dexplore::commands::measures(&robot, &q, Some(&vec![0.5; q.len()])).unwrap();
        for (what, x) in [("m1", r.m1), ("m3", r.m3), ("m4", r.m4), ("dci", r.dci), ("cond_m", r.cond_m)] {
            prop_assert!(x.is_finite(), "{} = {}", what, x);
        }
        prop_assert!(!r.m2.is_nan());
        prop_assert!(r.mass_matrix.iter().flatten().chain(r.gravity.iter()).all(|x| x.is_finite()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 100,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261217),
        ..ProptestConfig::default()
    })]

    #[test]
    fn rrokm_on_random_arms_follows_a_short_line_or_says_why_not(
        (links, q, d) in (prop::collection::vec(link(), 3..=8), prop::array::uniform3(-0.05..0.05f64))
            .prop_flat_map(|(links, d)| {
                let n = links.len();
                (Just(links), prop::collection::vec(-3.0..3.0f64, n), Just(d))
            })
    ) {
        use dexplore::resolve::rrokm::{RrokmOptions, rrokm};
        let robot = robot_of(&links);
        let start = dexplore::kinematics::forward(&robot, &q).tool;
        let path = dexplore::trajectory::TaskPath::line(start.pos, start.pos + Vector3::from(d), start.rot, 1.0);
        let times: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
        match rrokm(&robot, &path, &times, &q, &RrokmOptions::default()) {
            Ok(run) => {
                prop_assert_eq!(run.samples.len(), times.len());
                for s in &run.samples {
                    prop_assert!(s.q.iter().all(|x| x.is_finite()), "{:?}", s.q);
                    let chain = dexplore::kinematics::forward(&robot, &s.q);
                    let e = dexplore::resolve::task::task_error(&robot, &chain, &path.at(s.t));
                    prop_assert!(e.amax() <= 1e-9, "t = {}: {:e} m off the path", s.t, e.amax());
                }
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(!msg.is_empty() && !msg.contains("NaN"), "{}", msg);
            }
        }
    }
}

/// Found by the RROKM property test: the reach pre-check took an unlimited prismatic joint to
/// stay within ±1 m, so a path starting at the arm's own operation point, with the joint
/// extended 3 m, was called out of reach at sample 0.
#[test]
fn an_unlimited_prismatic_joint_does_not_bound_the_reach() {
    let revolute = |a: f64| (true, a, 0.0, 0.0, 0.0, 1.0, [0.0; 3], [0.1, 0.1, 0.1], [0.0; 3]);
    let prismatic = (false, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 1.0, [0.0; 3], [0.1, 0.1, 0.1], [0.0; 3]);
    let robot = robot_of(&[revolute(0.5), prismatic, revolute(0.3)]);
    assert_eq!(robot.reach_bound(), f64::INFINITY);
    let q = [0.3, 3.0, -0.4];
    let start = dexplore::kinematics::forward(&robot, &q).tool;
    assert!(start.pos.norm() > 2.0, "the joint extends the arm beyond the old ±1 m bound");
    let path =
        dexplore::trajectory::TaskPath::line(start.pos, start.pos + Vector3::new(0.0, 0.02, 0.01), start.rot, 1.0);
    let times: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
    let run = dexplore::resolve::rrokm::rrokm(&robot, &path, &times, &q, &Default::default()).unwrap();
    let last = run.samples.last().unwrap();
    let e = dexplore::resolve::task::task_error(&robot, &dexplore::kinematics::forward(&robot, &last.q), &path.at(1.0));
    assert!(e.amax() <= 1e-9, "{e}");
}
