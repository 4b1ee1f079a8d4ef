//! Denavit–Hartenberg tables: the standard (distal) convention of Table 5.1 and the modified
//! (proximal) one, in code and as TOML files.

use super::{Inertial, Joint, JointKind, Robot, Task};
use crate::error::{Error, Result};
use crate::spatial::Frame;
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::Path;

/// Which DH convention a table uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DhConvention {
    /// Distal (Paul, Angeles, Table 5.1): `T(i−1→i) = Rz(θᵢ)·Tz(dᵢ)·Tx(aᵢ)·Rx(αᵢ)`; joint i moves
    /// about z of frame i−1; link i's inertial data are in frame i.
    Standard,
    /// Proximal (Craig): row i holds `(α_{i−1}, a_{i−1}, dᵢ, θᵢ)`,
    /// `T(i−1→i) = Rx(α_{i−1})·Tx(a_{i−1})·Rz(θᵢ)·Tz(dᵢ)`; joint i moves about z of frame i.
    Modified,
}

/// Where a link's moments and products of inertia are taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InertiaReference {
    /// About the centre of mass, axes parallel to the link frame.
    #[default]
    Com,
    /// About the origin of the link frame (Paul's notation, Tables 5.2–5.4).
    Origin,
}

/// How products of inertia are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ProductsConvention {
    /// `xy` is the tensor entry I₁₂ (as in URDF).
    #[default]
    Tensor,
    /// `xy` is the product ∫xy dm, so the tensor entry is −∫xy dm (Table 5.2).
    Integral,
}

/// One row of a DH table, in SI units (m, rad), with the link's inertial data in its DH frame.
#[derive(Clone, Debug, PartialEq)]
pub struct DhRow {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Link length a (m).
    pub a: f64,
    /// Joint offset d (b in the thesis) (m); for a prismatic joint, added to q.
    pub d: f64,
    /// Twist α (rad).
    pub alpha: f64,
    /// Joint-angle offset θ (rad); for a revolute joint, added to q.
    pub theta: f64,
    /// Inertial data of the link, in the link's DH frame.
    pub inertial: Inertial,
    /// Joint range, if any.
    pub limits: Option<[f64; 2]>,
}

/// Builds the canonical chain of a DH table (see the module doc of [`crate::robot`]).
pub fn from_dh(name: &str, convention: DhConvention, rows: &[DhRow], tool: Frame<f64>) -> Robot {
    let n = rows.len();
    // Fixed part of a row that follows the joint motion: Rz(θ)·Tz(d) commute with Rz(q) and Tz(q).
    let offsets = |r: &DhRow| Frame::rot_z(r.theta).compose(&Frame::trans_z(r.d));
    let twist = |a: f64, alpha: f64| Frame::trans_x(a).compose(&Frame::rot_x(alpha));
    let mut joints = Vec::with_capacity(n);
    let base = match convention {
        DhConvention::Standard => Frame::identity(),
        DhConvention::Modified => {
            rows.first().map(|r| twist(r.a, r.alpha).compose(&offsets(r))).unwrap_or(Frame::identity())
        }
    };
    for (i, r) in rows.iter().enumerate() {
        let (next, inertial) = match convention {
            DhConvention::Standard => {
                // Moving frame i = frame i−1 · Z(qᵢ); frame i = moving · Rz(θ)Tz(d)Tx(a)Rx(α).
                let next = offsets(r).compose(&twist(r.a, r.alpha));
                let next = if i + 1 == n { next.compose(&tool) } else { next };
                let link_frame = offsets(r).compose(&twist(r.a, r.alpha));
                (next, r.inertial.transformed(&link_frame))
            }
            DhConvention::Modified => {
                // Moving frame i = frame i; the next row's twist and offsets lead to frame i+1.
                let next = match rows.get(i + 1) {
                    Some(nr) => twist(nr.a, nr.alpha).compose(&offsets(nr)),
                    None => tool,
                };
                (next, r.inertial)
            }
        };
        joints.push(Joint { name: format!("q{}", i + 1), kind: r.kind, next, inertial, limits: r.limits });
    }
    Robot {
        name: name.into(),
        base,
        joints,
        gravity: Vector3::zeros(),
        characteristic_length: None,
        task: Task::Pose,
        home: None,
    }
}

/// A DH-table robot file (TOML). See the README for the format.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhFile {
    /// Robot name.
    pub name: String,
    /// `standard` or `modified`.
    pub convention: DhConvention,
    /// Unit of `a`, `d`, `characteristic_length` and the tool offset: `m` (default) or `mm`.
    #[serde(default = "default_length_unit")]
    pub length_unit: String,
    /// Unit of `alpha`, `theta`, revolute limits and `home`: `rad` (default) or `deg`.
    #[serde(default = "default_angle_unit")]
    pub angle_unit: String,
    /// `planar`, `position` or `pose` (default).
    #[serde(default = "default_task")]
    pub task: Task,
    /// Characteristic length (in `length_unit`).
    pub characteristic_length: Option<f64>,
    /// Gravity in the base frame, m/s² (default: none).
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Home configuration (revolute entries in `angle_unit`, prismatic in `length_unit`).
    pub home: Option<Vec<f64>>,
    /// Where the moments of inertia are taken: `com` (default) or `origin` of the link frame.
    #[serde(default)]
    pub inertia_about: InertiaReference,
    /// `tensor` (default) or `integral` products of inertia.
    #[serde(default)]
    pub inertia_products: ProductsConvention,
    /// Fixed transform from the last DH frame to the operation point.
    pub tool: Option<ToolEntry>,
    /// The rows of the table, base to tip.
    #[serde(rename = "joint")]
    pub joints: Vec<DhEntry>,
}

/// The operation point relative to the last DH frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolEntry {
    /// Translation (in `length_unit`).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (in `angle_unit`), R = Rz(yaw)·Ry(pitch)·Rx(roll).
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// One row of a DH file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhEntry {
    /// `revolute` (default) or `prismatic`.
    #[serde(default = "default_kind")]
    pub kind: String,
    /// Link length.
    #[serde(default)]
    pub a: f64,
    /// Joint offset (the thesis's b).
    #[serde(default, alias = "b")]
    pub d: f64,
    /// Twist.
    #[serde(default)]
    pub alpha: f64,
    /// Joint-angle offset.
    #[serde(default)]
    pub theta: f64,
    /// Joint range.
    pub limits: Option<[f64; 2]>,
    /// Link mass (kg).
    #[serde(default)]
    pub mass: f64,
    /// Centre of mass in the link's DH frame (m).
    #[serde(default)]
    pub com: [f64; 3],
    /// Moments and products of inertia (kg·m²).
    #[serde(default)]
    pub inertia: InertiaEntry,
}

/// Moments and products of inertia of one link.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InertiaEntry {
    #[serde(default)]
    pub xx: f64,
    #[serde(default)]
    pub yy: f64,
    #[serde(default)]
    pub zz: f64,
    #[serde(default)]
    pub xy: f64,
    #[serde(default)]
    pub yz: f64,
    #[serde(default)]
    pub xz: f64,
}

fn default_length_unit() -> String {
    "m".into()
}
fn default_angle_unit() -> String {
    "rad".into()
}
fn default_task() -> Task {
    Task::Pose
}
fn default_kind() -> String {
    "revolute".into()
}

/// The inertia about the centre of mass from a file entry.
pub(crate) fn com_inertia(
    e: &InertiaEntry,
    products: ProductsConvention,
    about: InertiaReference,
    mass: f64,
    com: Vector3<f64>,
) -> Matrix3<f64> {
    let s = match products {
        ProductsConvention::Tensor => 1.0,
        ProductsConvention::Integral => -1.0,
    };
    let i = Matrix3::new(e.xx, s * e.xy, s * e.xz, s * e.xy, e.yy, s * e.yz, s * e.xz, s * e.yz, e.zz);
    match about {
        InertiaReference::Com => i,
        InertiaReference::Origin => i - (Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass,
    }
}

/// Reads a DH-table TOML robot file.
pub(crate) fn parse_dh_toml(text: &str, path: &Path) -> Result<Robot> {
    let bad = |reason: String| Error::RobotFile { path: path.into(), reason };
    let file: DhFile = toml::from_str(text).map_err(|e| bad(one_line(&e.to_string())))?;
    let length = match file.length_unit.as_str() {
        "m" => 1.0,
        "mm" => 1e-3,
        u => return Err(bad(format!("length_unit `{u}` is not m or mm"))),
    };
    let angle = match file.angle_unit.as_str() {
        "rad" => 1.0,
        "deg" => std::f64::consts::PI / 180.0,
        u => return Err(bad(format!("angle_unit `{u}` is not rad or deg"))),
    };
    let mut rows = Vec::new();
    for (i, e) in file.joints.iter().enumerate() {
        let kind = match e.kind.as_str() {
            "revolute" => JointKind::Revolute,
            "prismatic" => JointKind::Prismatic,
            k => return Err(bad(format!("joint {}: unknown kind `{k}` (revolute or prismatic)", i + 1))),
        };
        let q_unit = if kind == JointKind::Revolute { angle } else { length };
        let com = Vector3::from(e.com);
        rows.push(DhRow {
            kind,
            a: e.a * length,
            d: e.d * length,
            alpha: e.alpha * angle,
            theta: e.theta * angle,
            inertial: Inertial {
                mass: e.mass,
                com,
                inertia: com_inertia(&e.inertia, file.inertia_products, file.inertia_about, e.mass, com),
            },
            limits: e.limits.map(|[lo, hi]| [lo * q_unit, hi * q_unit]),
        });
    }
    if rows.is_empty() {
        return Err(bad("no [[joint]] rows".into()));
    }
    let tool = file
        .tool
        .as_ref()
        .map(|t| Frame::from_xyz_rpy(t.xyz.map(|x| x * length), t.rpy.map(|x| x * angle)))
        .unwrap_or(Frame::identity());
    let mut robot = from_dh(&file.name, file.convention, &rows, tool);
    robot.task = file.task;
    robot.gravity = Vector3::from(file.gravity);
    robot.characteristic_length = file.characteristic_length.map(|l| l * length);
    robot.home = file.home.map(|h| {
        h.iter()
            .zip(&rows)
            .map(|(x, r)| x * if r.kind == JointKind::Revolute { angle } else { length })
            .chain(h.iter().skip(rows.len()).copied())
            .collect()
    });
    Ok(robot)
}

/// Folds a multi-line parser message into one line.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
