//! The thesis's robots: the 3-link planar arm (§3.3, §4.3) and REDIESTRO (§5.2, Tables 5.1–5.4),
//! read as SPEC §1 fixes.

use super::dh::{InertiaEntry, InertiaReference, ProductsConvention, com_inertia};
use super::{DhConvention, DhRow, Inertial, JointKind, Robot, Task, from_dh};
use crate::spatial::Frame;
use nalgebra::{Matrix3, Vector3};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Names of the built-in robots.
pub fn builtin_names() -> Vec<&'static str> {
    vec!["planar3", "rediestro"]
}

/// A built-in robot by name.
pub fn builtin(name: &str) -> Option<Robot> {
    match name {
        "planar3" => Some(planar3()),
        "rediestro" => Some(rediestro()),
        _ => None,
    }
}

/// The 3-link planar arm: l₁ = l₂ = l₃ = 1 m, a 10 kg point mass at the distal end of each link,
/// horizontal (no gravity), task (x, y) (§3.3, §4.3).
pub fn planar3() -> Robot {
    let row = DhRow {
        kind: JointKind::Revolute,
        a: 1.0,
        d: 0.0,
        alpha: 0.0,
        theta: 0.0,
        inertial: Inertial { mass: 10.0, com: Vector3::zeros(), inertia: Matrix3::zeros() },
        limits: None,
    };
    let mut r = from_dh("planar3", DhConvention::Standard, &[row.clone(), row.clone(), row], Frame::identity());
    r.task = Task::Planar;
    r.home = Some(vec![-35.0 * DEG, 135.0 * DEG, -135.0 * DEG]);
    r
}

/// REDIESTRO: standard DH Table 5.1 (mm → m), inertial data of Tables 5.2–5.4 in Paul's notation
/// (moments and products ∫xy dm about the frame origin), L = 220.6505 mm, gravity −z.
pub fn rediestro() -> Robot {
    const A: [f64; 7] = [0.0, 231.13, 0.0, 398.84, 0.0, 135.59, 234.44];
    const B: [f64; 7] = [0.0, -22.91, 36.93, 0.0, -471.59, 578.21, -145.05];
    const ALPHA: [f64; 7] = [-58.31, -20.0289, 105.26, 60.91, 59.88, -75.47, 0.0];
    const IXX: [f64; 7] = [0.89926, 0.02573, 1.6620, 0.09297, 0.8284, 0.6541, 2.4e-5];
    const IYY: [f64; 7] = [0.31342, 0.13223, 0.7860, 0.8881, 0.7019, 0.6714, 1.136e-3];
    const IZZ: [f64; 7] = [0.62745, 0.11099, 0.9387, 0.8753, 0.1317, 0.0374, 1.135e-3];
    const IXY: [f64; 7] = [-2.7e-5, -0.0045, 0.0001, -0.1203, 0.00009, -0.00839, 0.0];
    const IYZ: [f64; 7] = [0.3698, 0.0012, 0.1221, -0.0204, 0.26852, 0.04574, 0.0];
    const IXZ: [f64; 7] = [-1.2e-5, -0.0404, 0.0003, 0.1411, 0.00016, -0.12596, 0.0];
    const MASS: [f64; 7] = [17.313, 5.58, 28.586, 7.390, 5.987, 2.557, 0.2];
    const COM: [[f64; 3]; 7] = [
        [0.00048, -0.1607, -0.1186],
        [0.1155, -0.0036, -0.0618],
        [-0.0011, -0.1176, -0.1170],
        [0.3071, -0.0408, 0.0699],
        [0.0, -0.1326, -0.3209],
        [-0.0919, 0.03434, 0.49],
        [0.06345, 0.0, -0.0034],
    ];
    let rows: Vec<DhRow> = (0..7)
        .map(|i| {
            let com = Vector3::from(COM[i]);
            let entry = InertiaEntry { xx: IXX[i], yy: IYY[i], zz: IZZ[i], xy: IXY[i], yz: IYZ[i], xz: IXZ[i] };
            DhRow {
                kind: JointKind::Revolute,
                a: A[i] * 1e-3,
                d: B[i] * 1e-3,
                alpha: ALPHA[i] * DEG,
                theta: 0.0,
                inertial: Inertial {
                    mass: MASS[i],
                    com,
                    inertia: com_inertia(&entry, ProductsConvention::Integral, InertiaReference::Origin, MASS[i], com),
                },
                limits: None,
            }
        })
        .collect();
    let mut r = from_dh("rediestro", DhConvention::Standard, &rows, Frame::identity());
    r.task = Task::Pose;
    r.gravity = Vector3::new(0.0, 0.0, -9.81);
    r.characteristic_length = Some(0.2206505);
    r.home = Some([0.0, -11.01, 91.94, 113.93, -2.26, 150.25, 63.76].iter().map(|d| d * DEG).collect());
    r
}
