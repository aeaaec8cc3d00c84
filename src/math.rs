//! Numeric aliases: the only file that names nalgebra types.

/// Scalar type of the whole engine (SI units).
pub type Real = f64;
/// A 3-vector (positions, velocities, forces).
pub type Vec3 = nalgebra::Vector3<Real>;
/// 3x3 matrix (inertia tensors, rotations).
pub type Mat3 = nalgebra::Matrix3<Real>;
/// Unit quaternion (orientations of rigid bodies).
pub type Quat = nalgebra::UnitQuaternion<Real>;

/// Arithmetic shared by a scalar and the force pass's four-lane type (`engine::lanes`),
/// so that formulas such as the periodic image are written once for both.
pub trait Lane:
    Copy + std::ops::Add<Output = Self> + std::ops::Sub<Output = Self> + std::ops::Mul<Output = Self>
{
    fn splat(a: Real) -> Self;
}

impl Lane for Real {
    #[inline(always)]
    fn splat(a: Real) -> Real {
        a
    }
}

/// Shorthand constructor.
#[inline]
pub fn vec3(x: Real, y: Real, z: Real) -> Vec3 {
    Vec3::new(x, y, z)
}
