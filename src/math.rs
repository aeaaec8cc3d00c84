//! Numeric aliases: the only file that names nalgebra types.

/// Scalar type of the whole engine (SI units).
pub type Real = f64;
/// A 3-vector (positions, velocities, forces).
pub type Vec3 = nalgebra::Vector3<Real>;
/// 3x3 matrix (inertia tensors, rotations).
pub type Mat3 = nalgebra::Matrix3<Real>;
/// Unit quaternion (orientations of rigid bodies).
pub type Quat = nalgebra::UnitQuaternion<Real>;

/// Shorthand constructor.
#[inline]
pub fn vec3(x: Real, y: Real, z: Real) -> Vec3 {
    Vec3::new(x, y, z)
}
