//! URDF: the serial chain from the root link to a tip link, fixed joints folded in.

use super::{Inertial, Joint, JointKind, Robot, Task};
use crate::error::{Error, Result};
use crate::spatial::Frame;
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::collections::HashMap;
use std::path::Path;

thread_local! {
    /// Set while this thread parses URDF text, so that the panic hook stays silent there.
    static PARSING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// urdf-rs's parse of `text`, with a panic inside it (its XML reader, RustyXML, panics on an
/// unbound namespace prefix such as `xmlns:xmlns="…"`; found by fuzz/fuzz_targets/urdf.rs) turned
/// into an error, and no panic message printed.
fn read_xml(text: &str) -> std::result::Result<urdf_rs::Robot, String> {
    static QUIET: std::sync::Once = std::sync::Once::new();
    QUIET.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !PARSING.with(|p| p.get()) {
                default(info);
            }
        }));
    });
    PARSING.with(|p| p.set(true));
    let parsed = std::panic::catch_unwind(|| urdf_rs::read_from_string(text));
    PARSING.with(|p| p.set(false));
    match parsed {
        Ok(Ok(robot)) => Ok(robot),
        Ok(Err(e)) => Err(super::dh::one_line(&e.to_string())),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "the XML reader failed".into());
            Err(format!("malformed XML: {what}"))
        }
    }
}

/// The robot as URDF text: links `base_link`, `link_1` … `link_n` and `tool` (the operation
/// point, massless, on a fixed joint), joint i moving about its frame's z axis with the
/// transform from the previous frame as its `<origin>` (a revolute joint without limits is
/// `continuous`), each link's inertial at its centre of mass in its joint's frame. What a file
/// cannot say is left out: gravity (URDF readers take (0, 0, −9.81)), the characteristic
/// length, the home configuration and the task. Numbers are written in shortest round-trip
/// form, so the URDF reader ([`crate::robot::parse_robot`]) of the text gives back the same chain.
pub fn to_urdf(robot: &Robot) -> String {
    use std::fmt::Write;
    let origin = |f: &Frame<f64>| {
        let (r, p, y) = Rotation3::from_matrix_unchecked(f.rot).euler_angles();
        format!("<origin xyz=\"{:?} {:?} {:?}\" rpy=\"{r:?} {p:?} {y:?}\"/>", f.pos.x, f.pos.y, f.pos.z)
    };
    let mut s = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">\n  <link name=\"base_link\"/>\n",
        xml_escape(&robot.name)
    );
    let mut parent = "base_link".to_string();
    let mut placement = robot.base;
    for (i, j) in robot.joints.iter().enumerate() {
        let child = format!("link_{}", i + 1);
        let (kind, limit) = match (j.kind, j.limits) {
            (JointKind::Revolute, None) => ("continuous", String::new()),
            (JointKind::Revolute, Some([lo, hi])) => {
                ("revolute", format!("\n    <limit lower=\"{lo:?}\" upper=\"{hi:?}\" effort=\"0\" velocity=\"0\"/>"))
            }
            (JointKind::Prismatic, lim) => {
                let [lo, hi] = lim.unwrap_or([-1e9, 1e9]);
                ("prismatic", format!("\n    <limit lower=\"{lo:?}\" upper=\"{hi:?}\" effort=\"0\" velocity=\"0\"/>"))
            }
        };
        let _ = write!(
            s,
            "  <joint name=\"{}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n    {}\n    <axis xyz=\"0 0 1\"/>{limit}\n  </joint>\n",
            xml_escape(&j.name),
            origin(&placement)
        );
        let (c, m) = (j.inertial.com, j.inertial.inertia);
        let _ = write!(
            s,
            "  <link name=\"{child}\">\n    <inertial>\n      <origin xyz=\"{:?} {:?} {:?}\" rpy=\"0 0 0\"/>\n      <mass value=\"{:?}\"/>\n      <inertia ixx=\"{:?}\" ixy=\"{:?}\" ixz=\"{:?}\" iyy=\"{:?}\" iyz=\"{:?}\" izz=\"{:?}\"/>\n    </inertial>\n  </link>\n",
            c.x,
            c.y,
            c.z,
            j.inertial.mass,
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 2)]
        );
        parent = child;
        placement = j.next;
    }
    let _ = write!(
        s,
        "  <joint name=\"tool_joint\" type=\"fixed\">\n    <parent link=\"{parent}\"/>\n    <child link=\"tool\"/>\n    {}\n  </joint>\n  <link name=\"tool\"/>\n</robot>\n",
        origin(&placement)
    );
    s
}

/// `text` with the five XML special characters escaped, for attribute values.
fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

/// Reads a URDF robot: the chain from the root to `tip` (default: the last link in the file).
///
/// Revolute, continuous and prismatic joints move; fixed joints are folded into the transforms
/// and their links' inertials merged into the moving link they hang from. Branches off the
/// root–tip path are ignored, except links rigidly attached to it. Gravity is (0, 0, −9.81) in
/// the root frame; the task is `planar` when every joint axis is parallel to the root's z axis,
/// else `pose` for n ≥ 6, `position` for 3 ≤ n < 6, and `planar` (the x–y position, the largest
/// task fewer joints can serve) below.
pub(crate) fn parse_urdf(text: &str, path: &Path, tip: Option<&str>) -> Result<Robot> {
    let bad = |reason: String| Error::RobotFile { path: path.into(), reason };
    let urdf = read_xml(text).map_err(bad)?;
    let link_index: HashMap<&str, usize> = urdf.links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
    if link_index.len() != urdf.links.len() {
        return Err(bad("two links share a name".into()));
    }
    // The joint that has each link as its child.
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    for (ji, j) in urdf.joints.iter().enumerate() {
        for end in [&j.parent.link, &j.child.link] {
            if !link_index.contains_key(end.as_str()) {
                return Err(bad(format!("joint `{}` refers to link `{end}`, which does not exist", j.name)));
            }
        }
        if let Some(prev) = parent_joint.insert(j.child.link.as_str(), ji) {
            return Err(bad(format!(
                "link `{}` is the child of two joints (`{}` and `{}`): the model has a loop, not a tree",
                j.child.link, urdf.joints[prev].name, j.name
            )));
        }
    }
    let tip_name = match tip {
        Some(t) => {
            if !link_index.contains_key(t) {
                let names: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
                return Err(bad(format!("tip link `{t}` does not exist (links: {})", names.join(", "))));
            }
            t
        }
        None => urdf.links.last().map(|l| l.name.as_str()).ok_or_else(|| bad("no links".into()))?,
    };
    // Walk up from the tip to the root.
    let mut path = Vec::new();
    let mut link = tip_name;
    while let Some(&ji) = parent_joint.get(link) {
        if path.contains(&ji) || path.len() > urdf.joints.len() {
            return Err(bad(format!("the joints above link `{tip_name}` form a loop")));
        }
        path.push(ji);
        link = urdf.joints[ji].parent.link.as_str();
    }
    path.reverse();
    let roots: Vec<&str> =
        urdf.links.iter().map(|l| l.name.as_str()).filter(|l| !parent_joint.contains_key(l)).collect();
    if roots.len() != 1 {
        return Err(bad(format!("expected one root link, found {} ({})", roots.len(), roots.join(", "))));
    }

    for l in &urdf.links {
        let (m, t) = (l.inertial.mass.value, &l.inertial.inertia);
        if !(m.is_finite() && m >= 0.0) {
            return Err(bad(format!("link `{}` has mass {m}; a mass is finite and ≥ 0", l.name)));
        }
        if [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz].iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("link `{}` has a non-finite inertia", l.name)));
        }
    }
    // Inertial of a link in its own link frame.
    let link_inertial = |name: &str| -> Inertial {
        let l = &urdf.links[link_index[name]];
        let i = &l.inertial;
        let frame = Frame::from_xyz_rpy(i.origin.xyz.0, i.origin.rpy.0);
        let t = &i.inertia;
        let tensor = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
        Inertial { mass: i.mass.value, com: Vector3::zeros(), inertia: tensor }.transformed(&frame)
    };
    // Links rigidly attached below `name` (through fixed joints off the path), in `name`'s frame.
    fn attached(urdf: &urdf_rs::Robot, name: &str, skip: &[usize], inertial: &dyn Fn(&str) -> Inertial) -> Inertial {
        let mut total = Inertial::zero();
        for (ji, j) in urdf.joints.iter().enumerate() {
            if j.parent.link == name && j.joint_type == urdf_rs::JointType::Fixed && !skip.contains(&ji) {
                let o = Frame::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
                let child = inertial(&j.child.link).merged(&attached(urdf, &j.child.link, skip, inertial));
                total = total.merged(&child.transformed(&o));
            }
        }
        total
    }

    let mut base = Frame::identity();
    let mut joints: Vec<Joint> = Vec::new();
    // Transform from the current moving frame (or the root frame) to the current link's frame.
    let mut pending = Frame::identity();
    for &ji in &path {
        let j = &urdf.joints[ji];
        let origin = Frame::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        if !origin.is_finite() {
            return Err(bad(format!("joint `{}` has a non-finite origin", j.name)));
        }
        if j.mimic.is_some() && j.joint_type != urdf_rs::JointType::Fixed {
            return Err(bad(format!(
                "joint `{}` mimics joint `{}`; coupled joints are not supported (each joint moves independently here)",
                j.name,
                j.mimic.as_ref().map(|m| m.joint.as_str()).unwrap_or("?")
            )));
        }
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => None,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Some(JointKind::Revolute),
            urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic),
            ref other => {
                return Err(bad(format!(
                    "joint `{}` has type {other:?}; a serial chain needs revolute, continuous, prismatic or fixed joints",
                    j.name
                )));
            }
        };
        let child = j.child.link.as_str();
        let body = link_inertial(child).merged(&attached(&urdf, child, &path, &link_inertial));
        match kind {
            None => {
                pending = pending.compose(&origin);
                if let Some(last) = joints.last_mut() {
                    last.inertial = last.inertial.merged(&body.transformed(&pending));
                }
            }
            Some(kind) => {
                let axis = Vector3::from(j.axis.xyz.0);
                let norm = axis.norm();
                if !(norm.is_finite() && norm > 1e-12) {
                    return Err(bad(format!("joint `{}` has a zero or non-finite axis", j.name)));
                }
                let axis = axis / norm;
                let align = Rotation3::rotation_between(&Vector3::z(), &axis)
                    .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
                    .into_inner();
                let pre = pending.compose(&origin).compose(&Frame::rotation(align));
                match joints.last_mut() {
                    Some(last) => last.next = pre,
                    None => base = pre,
                }
                pending = Frame::rotation(align.transpose());
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                let limits = match j.joint_type {
                    urdf_rs::JointType::Continuous => None,
                    _ if !(lo.is_finite() && hi.is_finite()) => {
                        return Err(bad(format!("joint `{}` has non-finite limits [{lo}, {hi}]", j.name)));
                    }
                    _ if lo < hi => Some([lo, hi]),
                    // <limit> absent (urdf-rs reads lower = upper = 0): no limits.
                    _ if lo == 0.0 && hi == 0.0 => None,
                    _ => {
                        return Err(bad(format!(
                            "joint `{}` has reversed or empty limits (lower {lo} ≥ upper {hi})",
                            j.name
                        )));
                    }
                };
                joints.push(Joint {
                    name: j.name.clone(),
                    kind,
                    next: Frame::identity(),
                    inertial: body.transformed(&pending),
                    limits,
                });
            }
        }
    }
    match joints.last_mut() {
        Some(last) => last.next = pending,
        None => return Err(bad(format!("no moving joint between the root and link `{tip_name}`"))),
    }

    // Task from the joint axes at q = 0.
    let mut frame = base;
    let mut planar = true;
    for j in &joints {
        planar &= frame.rot.column(2).cross(&Vector3::z()).norm() < 1e-9;
        frame = frame.compose(&j.next);
    }
    let n = joints.len();
    let task = if planar || n < 3 {
        Task::Planar
    } else if n >= 6 {
        Task::Pose
    } else {
        Task::Position
    };
    Ok(Robot {
        name: if urdf.name.is_empty() { "urdf".into() } else { urdf.name.clone() },
        base,
        joints,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        characteristic_length: None,
        task,
        home: None,
    })
}
