//! Reading a user's input: files (the kind and size checked before any byte is read) and the
//! command line's number lists and joint vectors.

use crate::error::{Error, Result};
use crate::robot::{JointKind, Robot};
use std::path::Path;

/// The largest scenario, robot or waypoint file read (bytes).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Reads a user's text file after checking that it is a regular file of at most
/// [`MAX_FILE_BYTES`] (a device such as /dev/zero, or a huge file, is refused before any read).
pub fn read_input(path: &Path, what: &str) -> Result<String> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::invalid(what, format!("{} is not a regular file", path.display())));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(Error::invalid(
            what,
            format!("{} holds {} bytes; at most {} MiB are read", path.display(), meta.len(), MAX_FILE_BYTES >> 20),
        ));
    }
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// Parses a command-line list `a,b,c` of finite numbers (`flag` names it in errors).
pub fn parse_numbers(text: &str, flag: &str) -> Result<Vec<f64>> {
    let mut v = Vec::new();
    for (i, s) in text.split(',').enumerate() {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| Error::invalid(flag, format!("entry {} `{}` is not a number", i + 1, s.trim())))?;
        if !x.is_finite() {
            return Err(Error::bad_number(flag, x, format!("entry {} is {x}; the values must be finite", i + 1)));
        }
        v.push(x);
    }
    Ok(v)
}

/// The unit a user gave a joint vector's revolute entries in; prismatic entries are in metres
/// either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AngleUnit {
    /// Degrees, converted to radians.
    Degrees,
    /// Radians, as given.
    Radians,
}

/// A joint vector from a command-line list `a,b,c` (`flag` names it in errors) in SI units: the
/// revolute entries converted from `unit` to radians, the prismatic ones (m) as given; one finite
/// value per joint of `robot`.
pub fn joint_values(robot: &Robot, text: &str, flag: &str, unit: AngleUnit) -> Result<Vec<f64>> {
    let mut q = parse_numbers(text, flag)?;
    robot.check_q(flag, &q)?;
    if unit == AngleUnit::Degrees {
        for (x, j) in q.iter_mut().zip(&robot.joints) {
            if j.kind == JointKind::Revolute {
                *x = x.to_radians();
            }
        }
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Degrees become radians on revolute joints only (π/2 = 1.5707963267948966 exactly as
    /// `f64::consts::FRAC_PI_2`); metres stay metres; a wrong count or a NaN names the flag.
    #[test]
    fn joint_values_convert_revolute_degrees_only() {
        let mut robot = crate::robot::planar3();
        robot.joints[1].kind = JointKind::Prismatic;
        let q = joint_values(&robot, "90, 0.25, -180", "--q-deg", AngleUnit::Degrees).unwrap();
        assert_eq!(q, vec![std::f64::consts::FRAC_PI_2, 0.25, -std::f64::consts::PI]);
        let q = joint_values(&robot, "1.5,0.25,-3", "--q-rad", AngleUnit::Radians).unwrap();
        assert_eq!(q, vec![1.5, 0.25, -3.0]);
        let e = joint_values(&robot, "1,2", "--q-deg", AngleUnit::Degrees).unwrap_err().to_string();
        assert!(e.contains("--q-deg") && e.contains("expected 3 values, got 2"), "{e}");
        let e = joint_values(&robot, "1,nan,2", "--q-rad", AngleUnit::Radians).unwrap_err().to_string();
        assert!(e.contains("--q-rad") && e.contains("entry 2"), "{e}");
        // The error carries the number itself, not only its text.
        match parse_numbers("1, inf", "--q-rad") {
            Err(Error::BadNumber { what, value, .. }) => assert_eq!((what.as_str(), value), ("--q-rad", f64::INFINITY)),
            other => panic!("{other:?}"),
        }
    }
}
