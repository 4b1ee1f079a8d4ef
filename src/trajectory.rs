//! Desired end-effector paths x_d(t): the cycloidal line (3.16)/(5.4), the circle (5.9) and timed
//! waypoints, with a fixed or interpolated orientation.

use crate::error::{Error, Result};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use std::f64::consts::PI;

/// The cycloidal time law s(t) = t/T − sin(2πt/T)/(2π) of (3.16), with its first two derivatives.
pub fn cycloid(t: f64, duration: f64) -> [f64; 3] {
    let u = (t / duration).clamp(0.0, 1.0);
    let w = 2.0 * PI / duration;
    [u - (2.0 * PI * u).sin() / (2.0 * PI), (1.0 - (w * t).cos()) / duration, w * (w * t).sin() / duration]
}

/// The position part of a path.
#[derive(Clone, Debug, PartialEq)]
pub enum PositionPath {
    /// Straight line from `from` to `to` along the cycloidal profile (3.16)/(5.4).
    Line {
        /// Start point (m).
        from: Vector3<f64>,
        /// End point (m).
        to: Vector3<f64>,
    },
    /// Circle in the plane z = c_z: p = c + r (cos θ, sin θ, 0) with θ = phase + rate·t. The
    /// thesis's (5.9), x = c_x + r cos(πt/2 + π), y = c_y + r sin(πt/2), is phase π, rate −π/2.
    Circle {
        /// Centre (m).
        center: Vector3<f64>,
        /// Radius (m).
        radius: f64,
        /// θ at t = 0 (rad).
        phase: f64,
        /// dθ/dt (rad/s).
        rate: f64,
    },
    /// Natural cubic spline through timed waypoints (C² in time).
    Waypoints {
        /// Strictly increasing times (s), the first one 0.
        times: Vec<f64>,
        /// Points (m).
        points: Vec<Vector3<f64>>,
        /// Second derivatives of the spline at the knots, per coordinate.
        second: Vec<Vector3<f64>>,
    },
}

/// The orientation part of a path (pose tasks only).
#[derive(Clone, Debug, PartialEq)]
pub enum OrientationPath {
    /// Constant orientation (5.3).
    Fixed(Matrix3<f64>),
    /// From one orientation to another about a fixed axis, along the cycloidal profile.
    Interpolated {
        /// Start orientation.
        from: Matrix3<f64>,
        /// End orientation.
        to: Matrix3<f64>,
    },
}

/// A desired end-effector motion over [0, duration].
#[derive(Clone, Debug, PartialEq)]
pub struct TaskPath {
    /// Position.
    pub position: PositionPath,
    /// Orientation (used by pose tasks).
    pub orientation: OrientationPath,
    /// Duration t_f (s).
    pub duration: f64,
}

/// The desired task at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// Time (s).
    pub t: f64,
    /// Position p_d (m).
    pub p: Vector3<f64>,
    /// Velocity ṗ_d (m/s).
    pub v: Vector3<f64>,
    /// Acceleration p̈_d (m/s²).
    pub a: Vector3<f64>,
    /// Orientation R_d.
    pub r: Matrix3<f64>,
    /// Angular velocity ω_d (rad/s).
    pub w: Vector3<f64>,
}

/// The longest path (s): 11.6 days, far beyond any motion an arm plans, and small enough that
/// times and rates stay well inside f64's range.
pub const MAX_DURATION: f64 = 1e6;

/// The closest two waypoint times (s): a microsecond, far below any path's sampling interval;
/// closer, the spline's divided differences overflow.
pub const MIN_WAYPOINT_SPACING: f64 = 1e-6;

impl TaskPath {
    /// A line along the cycloidal profile with a fixed orientation.
    pub fn line(from: Vector3<f64>, to: Vector3<f64>, orientation: Matrix3<f64>, duration: f64) -> Self {
        Self { position: PositionPath::Line { from, to }, orientation: OrientationPath::Fixed(orientation), duration }
    }

    /// A natural cubic spline through timed waypoints.
    pub fn waypoints(times: Vec<f64>, points: Vec<Vector3<f64>>, orientation: OrientationPath) -> Result<Self> {
        if times.len() != points.len() || times.len() < 2 {
            return Err(Error::invalid("waypoints", "need at least two (time, point) rows"));
        }
        if times[0] != 0.0 || times.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(Error::invalid("waypoints", "times must start at 0 and increase strictly"));
        }
        if let Some(w) = times.windows(2).find(|w| w[1] - w[0] < MIN_WAYPOINT_SPACING) {
            return Err(Error::invalid(
                "waypoints",
                format!("times {} and {} are closer than {MIN_WAYPOINT_SPACING} s", w[0], w[1]),
            ));
        }
        let last = *times.last().expect("two times");
        if last > MAX_DURATION {
            return Err(Error::bad_number(
                "waypoints",
                last,
                format!("the last time is {last} s; at most {MAX_DURATION} s"),
            ));
        }
        let bound = crate::robot::MAX_LENGTH;
        if let Some(p) = points.iter().find(|p| p.iter().any(|x| !(x.abs() <= bound))) {
            return Err(Error::invalid(
                "waypoints",
                format!("point ({}, {}, {}): coordinates must be finite and within ±{bound} m", p.x, p.y, p.z),
            ));
        }
        // Natural spline: tridiagonal system for the second derivatives, zero at both ends.
        let k = times.len();
        let mut second = vec![Vector3::zeros(); k];
        if k > 2 {
            let mut diag = vec![0.0; k];
            let mut rhs = vec![Vector3::zeros(); k];
            let mut sub = vec![0.0; k];
            for i in 1..k - 1 {
                let (h0, h1) = (times[i] - times[i - 1], times[i + 1] - times[i]);
                sub[i] = h0;
                diag[i] = 2.0 * (h0 + h1);
                rhs[i] = ((points[i + 1] - points[i]) / h1 - (points[i] - points[i - 1]) / h0) * 6.0;
            }
            // Thomas algorithm on rows 1..k−1.
            let mut c = vec![0.0; k];
            let mut d = vec![Vector3::zeros(); k];
            for i in 1..k - 1 {
                let sup = times[i + 1] - times[i];
                let den = diag[i] - sub[i] * c[i - 1];
                c[i] = sup / den;
                d[i] = (rhs[i] - d[i - 1] * sub[i]) / den;
            }
            for i in (1..k - 1).rev() {
                second[i] = d[i] - second[i + 1] * c[i];
            }
        }
        let duration = *times.last().expect("times");
        Ok(Self { position: PositionPath::Waypoints { times, points, second }, orientation, duration })
    }

    /// The desired task at time t (clamped to [0, duration]).
    pub fn at(&self, t: f64) -> Target {
        let t = t.clamp(0.0, self.duration);
        let (p, v, a) = match &self.position {
            PositionPath::Line { from, to } => {
                let [s, ds, dds] = cycloid(t, self.duration);
                let d = to - from;
                (from + d * s, d * ds, d * dds)
            }
            PositionPath::Circle { center, radius, phase, rate } => {
                let (s, c) = (phase + rate * t).sin_cos();
                let p = center + Vector3::new(radius * c, radius * s, 0.0);
                let v = Vector3::new(-radius * rate * s, radius * rate * c, 0.0);
                let a = Vector3::new(-radius * rate * rate * c, -radius * rate * rate * s, 0.0);
                (p, v, a)
            }
            PositionPath::Waypoints { times, points, second } => {
                let i = times.partition_point(|x| *x <= t).clamp(1, times.len() - 1) - 1;
                let h = times[i + 1] - times[i];
                let (u, w) = ((times[i + 1] - t) / h, (t - times[i]) / h);
                let (m0, m1) = (second[i], second[i + 1]);
                let (p0, p1) = (points[i], points[i + 1]);
                let p = m0 * (u * u * u * h * h / 6.0)
                    + m1 * (w * w * w * h * h / 6.0)
                    + (p0 - m0 * (h * h / 6.0)) * u
                    + (p1 - m1 * (h * h / 6.0)) * w;
                let v = -m0 * (u * u * h / 2.0) + m1 * (w * w * h / 2.0) + (p1 - p0) / h - (m1 - m0) * (h / 6.0);
                let a = m0 * u + m1 * w;
                (p, v, a)
            }
        };
        let (r, w) = match &self.orientation {
            OrientationPath::Fixed(r) => (*r, Vector3::zeros()),
            OrientationPath::Interpolated { from, to } => {
                let rel = Rotation3::from_matrix_unchecked(to * from.transpose());
                let axis_angle = rel.scaled_axis();
                let [s, ds, _] = cycloid(t, self.duration);
                let step = Rotation3::from_scaled_axis(axis_angle * s);
                (step.into_inner() * from, axis_angle * ds)
            }
        };
        Target { t, p, v, a, r, w }
    }

    /// The orientation the pose coordinates x₄…x₆ = L·θ are measured from (SPEC §7): the
    /// orientation at t = 0.
    pub fn reference_orientation(&self) -> Matrix3<f64> {
        self.at(0.0).r
    }

    /// The thesis's circle (5.9): centre c, radius r, p = (c_x + r cos(πt/2 + π), c_y + r sin(πt/2), c_z).
    pub fn thesis_circle(center: Vector3<f64>, radius: f64, orientation: Matrix3<f64>, duration: f64) -> Self {
        Self {
            position: PositionPath::Circle { center, radius, phase: PI, rate: -PI / 2.0 },
            orientation: OrientationPath::Fixed(orientation),
            duration,
        }
    }

    /// An orientation path that turns about `axis` by `angle` (rad) from `from`.
    pub fn turn(from: Matrix3<f64>, axis: Vector3<f64>, angle: f64) -> OrientationPath {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle).into_inner() * from;
        OrientationPath::Interpolated { from, to: r }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by fuzzing (fuzz/fuzz_targets/waypoints.rs): finite but extreme waypoint times gave
    /// NaN positions; now they are refused, as are times closer than a microsecond and
    /// coordinates beyond the robots' length bound.
    #[test]
    fn extreme_waypoints_are_refused() {
        let fixed = || OrientationPath::Fixed(Matrix3::identity());
        let p = |x: f64| Vector3::new(x, 0.0, 0.0);
        let err = TaskPath::waypoints(vec![0.0, 0.14, 1.0, 2e168], vec![p(0.0), p(3.0), p(5.0), p(0.0)], fixed());
        assert!(err.unwrap_err().to_string().contains("at most 1000000 s"));
        let err = TaskPath::waypoints(vec![0.0, 1e-9], vec![p(0.0), p(1.0)], fixed());
        assert!(err.unwrap_err().to_string().contains("closer than"));
        let err = TaskPath::waypoints(vec![0.0, 1.0], vec![p(0.0), p(2e3)], fixed());
        assert!(err.unwrap_err().to_string().contains("within ±1000 m"));
        // At the bounds the spline is finite everywhere.
        let path = TaskPath::waypoints(vec![0.0, 1e-6, 1e6], vec![p(-1e3), p(1e3), p(-1e3)], fixed()).unwrap();
        for k in 0..=100 {
            let target = path.at(1e6 * k as f64 / 100.0);
            assert!(target.p.iter().chain(target.v.iter()).chain(target.a.iter()).all(|x| x.is_finite()));
        }
    }

    fn fd_check(path: &TaskPath) {
        let h = 1e-6;
        for k in 1..40 {
            let t = path.duration * k as f64 / 40.0;
            let (a, b, c) = (path.at(t - h), path.at(t), path.at(t + h));
            assert!(((c.p - a.p) / (2.0 * h) - b.v).norm() < 1e-6 * (1.0 + b.v.norm()), "velocity at {t}");
            assert!(((c.v - a.v) / (2.0 * h) - b.a).norm() < 1e-5 * (1.0 + b.a.norm()), "acceleration at {t}");
            let dr = c.r * a.r.transpose();
            let w = Vector3::new(dr[(2, 1)] - dr[(1, 2)], dr[(0, 2)] - dr[(2, 0)], dr[(1, 0)] - dr[(0, 1)]) / (4.0 * h);
            assert!((w - b.w).norm() < 1e-6, "angular velocity at {t}");
        }
    }

    #[test]
    fn cycloidal_line_starts_and_ends_at_rest() {
        let p = TaskPath::line(Vector3::new(0.8, 0.0, 0.0), Vector3::new(2.5, 0.0, 0.0), Matrix3::identity(), 1.0);
        assert_eq!(p.at(0.0).p, Vector3::new(0.8, 0.0, 0.0));
        assert!((p.at(1.0).p - Vector3::new(2.5, 0.0, 0.0)).norm() < 1e-15);
        assert!(p.at(0.0).v.norm() < 1e-15 && p.at(1.0).v.norm() < 1e-12);
        // (3.16) at t = 0.25 s: s = 0.25 − sin(π/2)/(2π).
        let s = 0.25 - 1.0 / (2.0 * PI);
        assert!((p.at(0.25).p.x - (0.8 + 1.7 * s)).abs() < 1e-15);
        fd_check(&p);
    }

    #[test]
    fn thesis_circle_matches_5_9_and_closes() {
        let c = Vector3::new(0.3118, 0.2314, 0.1747);
        let p = TaskPath::thesis_circle(c, 0.25, Matrix3::identity(), 4.0);
        for t in [0.0, 0.7, 1.9, 3.3, 4.0] {
            let want = Vector3::new(c.x + 0.25 * (PI * t / 2.0 + PI).cos(), c.y + 0.25 * (PI * t / 2.0).sin(), c.z);
            assert!((p.at(t).p - want).norm() < 1e-15);
        }
        assert!((p.at(0.0).p - p.at(4.0).p).norm() < 1e-15);
        fd_check(&p);
    }

    #[test]
    fn spline_interpolates_waypoints_smoothly() {
        let times = vec![0.0, 0.3, 0.5, 1.0];
        let pts = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.1, 0.2, 0.0),
            Vector3::new(0.3, 0.1, 0.1),
            Vector3::new(0.2, 0.0, 0.3),
        ];
        let o = TaskPath::turn(Matrix3::identity(), Vector3::new(1.0, 1.0, 0.0), 0.5);
        let p = TaskPath::waypoints(times.clone(), pts.clone(), o).unwrap();
        for (t, q) in times.iter().zip(&pts) {
            assert!((p.at(*t).p - q).norm() < 1e-14);
        }
        fd_check(&p);
        assert!(
            TaskPath::waypoints(vec![0.0, 0.0], pts[..2].to_vec(), OrientationPath::Fixed(Matrix3::identity()))
                .is_err()
        );
    }
}
