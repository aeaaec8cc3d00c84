//! Numeric aliases: the only file that names nalgebra types.

/// Scalar type of the whole engine (SI units).
pub type Real = f64;
/// A 3-vector (positions, velocities, forces).
pub type Vec3 = nalgebra::Vector3<Real>;

/// Shorthand constructor.
#[inline]
pub fn vec3(x: Real, y: Real, z: Real) -> Vec3 {
    Vec3::new(x, y, z)
}
