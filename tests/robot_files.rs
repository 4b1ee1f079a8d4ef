//! Robot files written by hand give the same kinematics and dynamics as the built-ins.

mod common;

use common::*;
use dexplore::dynamics::mass_matrix;
use dexplore::kinematics::{forward, measure_jacobian};
use dexplore::robot::{LoadOptions, Task, load, planar3, rediestro};
use dexplore::util::SplitMix64;

fn same_model(a: &dexplore::Robot, b: &dexplore::Robot, seed: u64) {
    assert_eq!(a.dof(), b.dof());
    assert_eq!(a.task, b.task);
    let mut rng = SplitMix64::new(seed);
    for _ in 0..200 {
        let (q, _, _) = random_state(a, &mut rng);
        let (fa, fb) = (forward(a, &q), forward(b, &q));
        assert!((fa.tool.pos - fb.tool.pos).amax() < 1e-12, "FK position");
        assert!((fa.tool.rot - fb.tool.rot).amax() < 1e-12, "FK rotation");
        assert!((measure_jacobian(a, &fa) - measure_jacobian(b, &fb)).amax() < 1e-12, "Jacobian");
        assert!((mass_matrix(a, &q) - mass_matrix(b, &q)).amax() < 1e-12, "mass matrix");
        assert!((dexplore::dynamics::gravity(a, &q) - dexplore::dynamics::gravity(b, &q)).amax() < 1e-12, "gravity");
    }
}

#[test]
fn planar3_urdf_equals_the_builtin() {
    let r = load(data("planar3.urdf").to_str().unwrap(), &LoadOptions::default()).unwrap();
    assert_eq!(r.task, Task::Planar, "all axes along z: the task is planar");
    let mut builtin = planar3();
    builtin.gravity = r.gravity; // URDF robots have gravity −z; it is normal to the plane here.
    same_model(&r, &builtin, 31);
    assert!(dexplore::dynamics::gravity(&r, &[0.3, -0.2, 1.0]).amax() == 0.0);
}

#[test]
fn rediestro_dh_toml_equals_the_builtin() {
    let r = load(data("rediestro.toml").to_str().unwrap(), &LoadOptions::default()).unwrap();
    assert_eq!(r.characteristic_length, rediestro().characteristic_length);
    let home = r.home.clone().unwrap();
    for (a, b) in home.iter().zip(rediestro().home.unwrap()) {
        assert!((a - b).abs() < 1e-15);
    }
    same_model(&r, &rediestro(), 32);
}

#[test]
fn modified_dh_describes_the_same_arm_as_standard_dh() {
    // The same 3R spatial arm in both conventions: standard row i (a_i, α_i) is modified row i+1.
    use dexplore::robot::{DhConvention, DhRow, Inertial, JointKind, from_dh};
    use dexplore::spatial::Frame;
    let (a, alpha, d) = ([0.3, 0.5, 0.2], [1.0, -0.7, 0.0], [0.1, 0.0, -0.2]);
    let inert = |i: usize| Inertial {
        mass: 1.0 + i as f64,
        com: nalgebra::Vector3::new(0.1, -0.05 * i as f64, 0.02),
        inertia: nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.02, 0.03, 0.04)),
    };
    let std_rows: Vec<DhRow> = (0..3)
        .map(|i| DhRow {
            kind: JointKind::Revolute,
            a: a[i],
            d: d[i],
            alpha: alpha[i],
            theta: 0.0,
            inertial: inert(i),
            limits: None,
        })
        .collect();
    let standard = from_dh("s", DhConvention::Standard, &std_rows, Frame::identity());
    // The proximal table: row i holds the standard twist of row i−1; the last twist becomes the tool.
    let mod_rows: Vec<DhRow> = (0..3)
        .map(|i| DhRow {
            kind: JointKind::Revolute,
            a: if i == 0 { 0.0 } else { a[i - 1] },
            d: d[i],
            alpha: if i == 0 { 0.0 } else { alpha[i - 1] },
            theta: 0.0,
            // Craig's frame i sits d_i further along the joint axis than the standard moving frame.
            inertial: standard.joints[i].inertial.transformed(&Frame::trans_z(-d[i])),
            limits: None,
        })
        .collect();
    let tool = Frame::trans_x(a[2]).compose(&Frame::rot_x(alpha[2]));
    let modified = from_dh("m", DhConvention::Modified, &mod_rows, tool);
    let mut rng = SplitMix64::new(33);
    for _ in 0..100 {
        let q: Vec<f64> = (0..3).map(|_| rng.range(-3.0, 3.0)).collect();
        let (fs, fm) = (forward(&standard, &q), forward(&modified, &q));
        assert!((fs.tool.pos - fm.tool.pos).amax() < 1e-12);
        assert!((fs.tool.rot - fm.tool.rot).amax() < 1e-12);
        assert!((mass_matrix(&standard, &q) - mass_matrix(&modified, &q)).amax() < 1e-12);
    }
}
