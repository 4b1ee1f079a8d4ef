//! Robot models: one serial-chain type for the built-ins, DH-table files and URDF.
//!
//! Every robot is stored in one canonical form. Joint `i` moves about (revolute) or along
//! (prismatic) the z axis of its frame; the chain is
//!
//! `T(q) = base · Z₁(q₁) · next₁ · Z₂(q₂) · next₂ · … · Zₙ(qₙ) · nextₙ`,
//!
//! where `Zᵢ` is `Rz(qᵢ)` or `Tz(qᵢ)` and `nextᵢ` is fixed. The *moving frame* of joint `i` is the
//! frame right after `Zᵢ`; link `i`'s inertial data are stored in it. The operation point is the
//! origin of the frame after `nextₙ`. Standard DH (Table 5.1), modified DH and URDF are all
//! converted into this form when loaded.

mod builtin;
mod dh;
mod urdf;

pub use builtin::{builtin, builtin_names, planar3, rediestro};
pub(crate) use dh::one_line;
pub use dh::{DhConvention, DhFile, DhRow, InertiaReference, ProductsConvention, from_dh};
pub use urdf::to_urdf;

use crate::error::{Error, Result};
use crate::spatial::Frame;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::path::Path;

/// Largest number of joints a robot may have (the batch kernels size their arrays by it).
pub const MAX_DOF: usize = 16;
/// Largest link offset or centre-of-mass distance (m): a larger one is a unit error (mm for m)
/// or an overflow waiting to happen in the dynamics.
pub const MAX_LENGTH: f64 = 1e3;
/// Largest link mass (kg); inertias up to MAX_MASS · MAX_LENGTH² (kg m²).
pub const MAX_MASS: f64 = 1e6;

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// Rotation about the joint's z axis (rad).
    Revolute,
    /// Translation along the joint's z axis (m).
    Prismatic,
}

/// Mass properties of one link, in the moving frame of its joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass (kg·m²).
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// A massless link.
    pub fn zero() -> Self {
        Self { mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros() }
    }

    /// The same body seen from a frame in which `frame` is this body's frame.
    pub fn transformed(&self, frame: &Frame<f64>) -> Self {
        Self { mass: self.mass, com: frame.apply(&self.com), inertia: frame.rot * self.inertia * frame.rot.transpose() }
    }

    /// The rigid union of two bodies given in the same frame (parallel-axis theorem).
    pub fn merged(&self, other: &Inertial) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertial::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Inertial| {
            let d = b.com - com;
            b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        Self { mass, com, inertia: shift(self) + shift(other) }
    }

    /// Checks that the body is physically possible: m ≥ 0, the inertia about the centre of mass
    /// symmetric positive semi-definite, and its principal moments within the triangle inequality.
    pub fn check(&self) -> std::result::Result<(), String> {
        let all = std::iter::once(self.mass).chain(self.com.iter().copied()).chain(self.inertia.iter().copied());
        if all.clone().any(|x| !x.is_finite()) {
            return Err("non-finite mass, centre of mass or inertia".into());
        }
        if self.mass < 0.0 {
            return Err(format!("negative mass {}", self.mass));
        }
        let asym = (self.inertia - self.inertia.transpose()).amax();
        let scale = self.inertia.amax().max(1e-300);
        if asym > 1e-9 * scale {
            return Err("inertia tensor is not symmetric".into());
        }
        let mut ev: Vec<f64> = SymmetricEigen::new(self.inertia).eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        let tol = 1e-9 * scale;
        if ev[0] < -tol {
            return Err(format!("inertia about the centre of mass has a negative principal moment {:e}", ev[0]));
        }
        if ev[0] + ev[1] < ev[2] - tol {
            return Err(format!(
                "principal moments {:e}, {:e}, {:e} violate the triangle inequality",
                ev[0], ev[1], ev[2]
            ));
        }
        Ok(())
    }
}

/// One joint and the link it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name (from the file, or `q1`, `q2`, …).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Fixed transform from this joint's moving frame to the next joint's frame (before its
    /// motion), or to the operation point after the last joint.
    pub next: Frame<f64>,
    /// The link moved by this joint, in this joint's moving frame.
    pub inertial: Inertial,
    /// Joint range `[lower, upper]` (rad or m), when the robot has one.
    pub limits: Option<[f64; 2]>,
}

/// What the end-effector task is, and so which rows the task Jacobian has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Tip position (x, y) in the base plane: m = 2.
    Planar,
    /// Tip position (x, y, z): m = 3.
    Position,
    /// Position and orientation: m = 6.
    Pose,
}

impl Task {
    /// Task-space dimension m.
    pub fn dim(self) -> usize {
        match self {
            Task::Planar => 2,
            Task::Position => 3,
            Task::Pose => 6,
        }
    }

    /// Parses `planar`, `position` or `pose`.
    pub fn parse(s: &str) -> Result<Task> {
        match s {
            "planar" => Ok(Task::Planar),
            "position" => Ok(Task::Position),
            "pose" => Ok(Task::Pose),
            _ => Err(Error::invalid("task", format!("`{s}` is not one of planar, position, pose"))),
        }
    }

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Task::Planar => "planar",
            Task::Position => "position",
            Task::Pose => "pose",
        }
    }
}

/// A serial manipulator with fixed base.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Name.
    pub name: String,
    /// Transform from the world (base) frame to the first joint's frame.
    pub base: Frame<f64>,
    /// Joints from base to tip.
    pub joints: Vec<Joint>,
    /// Gravitational acceleration in the base frame (m/s²).
    pub gravity: Vector3<f64>,
    /// Characteristic length L (m) that normalizes the linear rows of the pose Jacobian (§5.2).
    pub characteristic_length: Option<f64>,
    /// The end-effector task.
    pub task: Task,
    /// A reference configuration (the robot's home), when it has one.
    pub home: Option<Vec<f64>>,
}

impl Robot {
    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Task-space dimension m.
    pub fn task_dim(&self) -> usize {
        self.task.dim()
    }

    /// The characteristic length, 1 when the robot has none.
    pub fn length_scale(&self) -> f64 {
        self.characteristic_length.unwrap_or(1.0)
    }

    /// Checks the model: joint count, finite parameters, physical inertias, a sensible task.
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| Error::InvalidRobot { robot: self.name.clone(), reason };
        let n = self.dof();
        if n == 0 {
            return Err(bad("it has no moving joints".into()));
        }
        if n > MAX_DOF {
            return Err(bad(format!("it has {n} joints; dexplore supports at most {MAX_DOF}")));
        }
        if n < self.task_dim() {
            return Err(bad(format!(
                "{n} joints cannot serve a {} task of dimension {}; choose a smaller task",
                self.task.name(),
                self.task_dim()
            )));
        }
        if !self.base.is_finite() || self.gravity.iter().any(|g| !g.is_finite()) {
            return Err(bad("non-finite base transform or gravity".into()));
        }
        if let Some(l) = self.characteristic_length
            && !(l.is_finite() && l > 0.0)
        {
            return Err(bad(format!("characteristic length must be positive, got {l}")));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if !j.next.is_finite() {
                return Err(bad(format!("joint {} ({}) has a non-finite transform", i + 1, j.name)));
            }
            let offset = j.next.pos.amax().max(j.inertial.com.amax());
            if offset > MAX_LENGTH {
                return Err(bad(format!(
                    "link {} ({}) reaches {offset:e} m; dexplore takes links of at most {MAX_LENGTH:e} m (SI units: m, not mm)",
                    i + 1,
                    j.name
                )));
            }
            if j.inertial.mass > MAX_MASS || j.inertial.inertia.amax() > MAX_MASS * MAX_LENGTH * MAX_LENGTH {
                return Err(bad(format!(
                    "link {} ({}) has mass {:e} kg; dexplore takes at most {MAX_MASS:e} kg per link (SI units)",
                    i + 1,
                    j.name,
                    j.inertial.mass
                )));
            }
            j.inertial.check().map_err(|e| bad(format!("link {} ({}): {e}", i + 1, j.name)))?;
            if let Some([lo, hi]) = j.limits
                && !(lo.is_finite() && hi.is_finite() && lo < hi)
            {
                return Err(bad(format!("joint {} ({}) has invalid limits [{lo}, {hi}]", i + 1, j.name)));
            }
        }
        if let Some(h) = &self.home {
            self.check_q("home configuration", h)?;
        }
        Ok(())
    }

    /// Checks a joint vector: its length and that every entry is finite.
    pub fn check_q(&self, what: &str, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(Error::Dimension {
                what: format!("{what} of {} ({} joints)", self.name, self.dof()),
                expected: self.dof(),
                got: q.len(),
            });
        }
        crate::error::check_finite(what, q)
    }

    /// The sampling range of each joint: its limits, or [−π, π] (revolute) / [−1, 1] m (prismatic).
    pub fn joint_ranges(&self) -> Vec<[f64; 2]> {
        self.joints
            .iter()
            .map(|j| {
                j.limits.unwrap_or(match j.kind {
                    JointKind::Revolute => [-std::f64::consts::PI, std::f64::consts::PI],
                    JointKind::Prismatic => [-1.0, 1.0],
                })
            })
            .collect()
    }

    /// An upper bound on the distance from the first joint axis origin to the operation point (m):
    /// infinite where a prismatic joint has no limits.
    pub fn reach_bound(&self) -> f64 {
        if self.joints.iter().any(|j| j.kind == JointKind::Prismatic && j.limits.is_none()) {
            return f64::INFINITY;
        }
        self.sampled_reach()
    }

    /// An upper bound on that distance over the configurations within [`Robot::joint_ranges`]
    /// (what maps sample: a prismatic joint without limits within ±1 m).
    pub fn sampled_reach(&self) -> f64 {
        let mut r = 0.0;
        for (j, [lo, hi]) in self.joints.iter().zip(self.joint_ranges()) {
            r += j.next.pos.norm();
            if j.kind == JointKind::Prismatic {
                r += lo.abs().max(hi.abs());
            }
        }
        r
    }
}

/// Options for reading a robot description.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// URDF only: the link whose origin is the operation point (default: the last link).
    pub tip: Option<String>,
    /// Overrides the task (default: the file's, or chosen from the joint axes for URDF).
    pub task: Option<Task>,
}

/// Loads a robot by built-in name or from a file (`.toml`: DH table, `.urdf`: URDF).
pub fn load(spec: &str, opts: &LoadOptions) -> Result<Robot> {
    let mut robot = if let Some(r) = builtin(spec) {
        if opts.tip.is_some() {
            return Err(Error::invalid("--tip", format!("only applies to URDF files, not to the built-in `{spec}`")));
        }
        r
    } else {
        let path = Path::new(spec);
        if !path.exists() {
            return Err(Error::UnknownRobot { name: spec.into(), builtins: builtin_names().join(", ") });
        }
        let text = crate::input::read_input(path, "--robot")?;
        return parse_robot(&text, path, opts);
    };
    if let Some(t) = opts.task {
        robot.task = t;
    }
    robot.validate()?;
    Ok(robot)
}

/// Reads a robot description from its text, the format by `path`'s extension (`.toml`: DH
/// table, `.urdf`/`.xml`: URDF; `path` also names the file in errors), then checks it
/// ([`Robot::validate`]). What [`load`] does with a file's contents.
pub fn parse_robot(text: &str, path: &Path, opts: &LoadOptions) -> Result<Robot> {
    let mut robot = match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("toml") => {
            if opts.tip.is_some() {
                return Err(Error::invalid("--tip", "only applies to URDF files"));
            }
            dh::parse_dh_toml(text, path)?
        }
        Some("urdf") | Some("xml") => urdf::parse_urdf(text, path, opts.tip.as_deref())?,
        _ => {
            return Err(Error::RobotFile {
                path: path.into(),
                reason: "unknown format: use a .toml DH table or a .urdf file".into(),
            });
        }
    };
    if let Some(t) = opts.task {
        robot.task = t;
    }
    robot.validate()?;
    Ok(robot)
}
