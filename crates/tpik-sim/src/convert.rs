//! Between nalgebra (tpik's types) and glam (rapier's, from 0.32 on): the one boundary.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};

/// A rapier vector as nalgebra's.
pub fn vector(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// An nalgebra vector as rapier's.
pub fn to_vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// A rapier rotation as nalgebra's.
pub fn rotation(r: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(r.w, r.x, r.y, r.z))
}

/// An nalgebra rotation as rapier's.
pub fn to_rotation(r: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(r.i, r.j, r.k, r.w)
}

/// A rapier pose as nalgebra's.
pub fn pose(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vector(p.translation)),
        rotation(p.rotation),
    )
}

/// An nalgebra pose as rapier's.
pub fn to_pose(p: &Isometry3<f64>) -> Pose {
    Pose::from_parts(to_vector(&p.translation.vector), to_rotation(&p.rotation))
}
