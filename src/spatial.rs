//! Scalars and rigid transforms shared by kinematics and dynamics.
//!
//! Everything numeric in dexplore is written once, generic over [`Real`], so the same code runs on
//! `f64` and on dual numbers (`num_dual::Dual64`, `HyperDual64`, …) for exact derivatives.

use nalgebra::{Matrix3, RealField, Vector3};

/// A real scalar: `f64` or a dual number of `num-dual` (`Dual64` for first, `HyperDual64` for
/// second derivatives).
pub trait Real: RealField + Copy {
    /// The real part (the value without its derivatives).
    fn re(self) -> f64;
}

impl Real for f64 {
    #[inline]
    fn re(self) -> f64 {
        self
    }
}

impl Real for num_dual::Dual64 {
    #[inline]
    fn re(self) -> f64 {
        self.re
    }
}

impl Real for num_dual::HyperDual64 {
    #[inline]
    fn re(self) -> f64 {
        self.re
    }
}

/// Converts an `f64` constant into the scalar type `T`.
#[inline]
pub fn lift<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// A rigid transform `x ↦ rot·x + pos`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<T: Real> {
    /// Rotation matrix (columns are the frame's axes in the parent frame).
    pub rot: Matrix3<T>,
    /// Origin of the frame in the parent frame.
    pub pos: Vector3<T>,
}

impl<T: Real> Frame<T> {
    /// The identity transform.
    pub fn identity() -> Self {
        Self { rot: Matrix3::identity(), pos: Vector3::zeros() }
    }

    /// A pure translation.
    pub fn translation(pos: Vector3<T>) -> Self {
        Self { rot: Matrix3::identity(), pos }
    }

    /// A pure rotation.
    pub fn rotation(rot: Matrix3<T>) -> Self {
        Self { rot, pos: Vector3::zeros() }
    }

    /// `self · other`: `other` expressed in `self`'s parent frame.
    #[inline]
    pub fn compose(&self, other: &Frame<T>) -> Frame<T> {
        Frame { rot: self.rot * other.rot, pos: self.rot * other.pos + self.pos }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Frame<T> {
        let rt = self.rot.transpose();
        Frame { rot: rt, pos: -(rt * self.pos) }
    }

    /// Maps a point of this frame into the parent frame.
    #[inline]
    pub fn apply(&self, p: &Vector3<T>) -> Vector3<T> {
        self.rot * p + self.pos
    }

    /// `self · Rz(angle)`, computed by rotating two columns.
    #[inline]
    pub fn rotated_z(&self, angle: T) -> Frame<T> {
        let (s, c) = angle.sin_cos();
        let x = self.rot.column(0).into_owned();
        let y = self.rot.column(1).into_owned();
        let mut rot = self.rot;
        rot.set_column(0, &(x * c + y * s));
        rot.set_column(1, &(y * c - x * s));
        Frame { rot, pos: self.pos }
    }

    /// `self · Tz(d)`.
    #[inline]
    pub fn translated_z(&self, d: T) -> Frame<T> {
        let z = self.rot.column(2).into_owned();
        Frame { rot: self.rot, pos: self.pos + z * d }
    }
}

impl Frame<f64> {
    /// The same transform in another scalar type.
    pub fn cast<T: Real>(&self) -> Frame<T> {
        Frame { rot: self.rot.map(lift), pos: self.pos.map(lift) }
    }

    /// Rotation about x by `a` (rad).
    pub fn rot_x(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        Self::rotation(Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
    }

    /// Rotation about z by `a` (rad).
    pub fn rot_z(a: f64) -> Self {
        let (s, c) = a.sin_cos();
        Self::rotation(Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
    }

    /// Translation along x.
    pub fn trans_x(d: f64) -> Self {
        Self::translation(Vector3::new(d, 0.0, 0.0))
    }

    /// Translation along z.
    pub fn trans_z(d: f64) -> Self {
        Self::translation(Vector3::new(0.0, 0.0, d))
    }

    /// A transform from a translation and roll–pitch–yaw angles (URDF: R = Rz(yaw)·Ry(pitch)·Rx(roll)).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let rot = nalgebra::Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner();
        Self { rot, pos: Vector3::new(xyz[0], xyz[1], xyz[2]) }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rot.iter().chain(self.pos.iter()).all(|x| x.is_finite())
    }
}

/// The rotation vector θ (axis · angle, |θ| ≤ π) of a rotation matrix: the logarithm map of SO(3).
///
/// Generic so that task errors can be differentiated exactly; uses the series of θ/sin θ near zero.
pub fn rotation_vector<T: Real>(r: &Matrix3<T>) -> Vector3<T> {
    let one = T::one();
    let two = lift::<T>(2.0);
    let cos = ((r[(0, 0)] + r[(1, 1)] + r[(2, 2)] - one) / two).clamp(-one, one);
    let w = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let cos_re = cos.re();
    if cos_re > 1.0 - 1e-6 {
        // θ/(2 sin θ) = ½ (1 + θ²/6 + 7θ⁴/360 + …) with θ² ≈ 2(1 − cos θ) + (1 − cos θ)²/3.
        let x = one - cos;
        let th2 = x * two + x * x / lift(3.0);
        let f = (one + th2 / lift(6.0) + th2 * th2 * lift(7.0 / 360.0)) / two;
        return w * f;
    }
    let theta = cos.acos();
    if cos_re > -1.0 + 1e-6 {
        return w * (theta / (two * theta.sin()));
    }
    // Near θ = π: the axis from the symmetric part, sign from the skew part.
    let b = (r + r.transpose()) / two - Matrix3::identity() * cos;
    let mut k = 0;
    for i in 1..3 {
        if b[(i, i)] > b[(k, k)] {
            k = i;
        }
    }
    let mut axis = b.column(k).into_owned() / (b[(k, k)].max(lift(1e-300))).sqrt();
    if axis.dot(&w) < T::zero() {
        axis = -axis;
    }
    axis * (theta / axis.norm())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_inverts_the_exponential_map() {
        for (axis, angle) in [
            ([1.0, 2.0, -0.5], 1e-9),
            ([0.3, -1.0, 0.2], 1e-4),
            ([0.0, 0.0, 1.0], 0.7),
            ([1.0, 1.0, 1.0], 2.5),
            ([-1.0, 0.5, 0.25], std::f64::consts::PI - 1e-7),
        ] {
            let a = nalgebra::Unit::new_normalize(Vector3::from(axis));
            let r = nalgebra::Rotation3::from_axis_angle(&a, angle).into_inner();
            let th = rotation_vector(&r);
            let expect = a.into_inner() * angle;
            assert!((th - expect).norm() < 1e-9 * (1.0 + angle), "{th} vs {expect}");
        }
    }
}
