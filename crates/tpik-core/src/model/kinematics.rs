//! Forward kinematics and geometric Jacobians (the model's Data).

use nalgebra::{Isometry3, Matrix3, SMatrix, Translation3, UnitQuaternion, Vector3};

use super::{Joint, Model};
use crate::error::{Error, Input, Result, check_pose};
use crate::scalar::Real;

/// The skew-symmetric matrix of `v`: `[v]× w = v × w`.
pub(crate) fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    Matrix3::new(
        T::zero(),
        -v.z,
        v.y,
        v.z,
        T::zero(),
        -v.x,
        -v.y,
        v.x,
        T::zero(),
    )
}

/// World poses of every frame for one configuration: the workspace the tasks read.
#[derive(Clone, Debug)]
pub struct Kinematics<T: Real, const N: usize, const F: usize> {
    poses: [Isometry3<T>; F],
    q: [T; N],
    count: usize,
}

impl<T: Real, const N: usize, const F: usize> Default for Kinematics<T, N, F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real, const N: usize, const F: usize> Kinematics<T, N, F> {
    /// An empty workspace.
    pub fn new() -> Self {
        Self {
            poses: [Isometry3::identity(); F],
            q: [T::zero(); N],
            count: 0,
        }
    }

    /// Forward kinematics of every frame for joint positions `q` (`N - 6` of them) and the
    /// vehicle pose in the world.
    pub fn update(
        &mut self,
        model: &Model<T, N, F>,
        q: &[T],
        vehicle: &Isometry3<T>,
    ) -> Result<()> {
        if q.len() != N - 6 {
            return Err(Error::WrongLength {
                name: "q",
                expected: N - 6,
                got: q.len(),
            });
        }
        for (i, v) in q.iter().enumerate() {
            if !v.finite() {
                return Err(Error::NonFinite {
                    level: None,
                    input: Input::Value,
                    row: i,
                    col: 0,
                });
            }
        }
        check_pose("vehicle", vehicle)?;
        self.q[..N - 6].copy_from_slice(q);
        self.count = model.frame_count;
        self.poses[0] = *vehicle;
        for f in 1..model.frame_count {
            let frame = &model.frames[f];
            let motion = match frame.joint {
                Joint::Fixed => Isometry3::identity(),
                Joint::Revolute { axis, index } => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&axis, q[index]),
                ),
                Joint::Prismatic { axis, index } => Isometry3::from_parts(
                    Translation3::from(axis.into_inner() * q[index]),
                    UnitQuaternion::identity(),
                ),
            };
            self.poses[f] = self.poses[frame.parent] * frame.origin * motion;
        }
        // positions near the scalar's range overflow as the chain adds its offsets
        for (f, p) in self.poses[..model.frame_count].iter().enumerate() {
            if !p.translation.vector.iter().all(|v| v.finite()) {
                self.count = 0;
                return Err(Error::InvalidParameter {
                    name: "vehicle",
                    value: f as f64,
                    expected: "a position whose frames stay within the scalar's range \
                               (the value is the first frame that overflowed)",
                });
            }
        }
        Ok(())
    }

    /// The world pose of frame `f` (identity for frames beyond the model).
    pub fn pose(&self, f: usize) -> &Isometry3<T> {
        &self.poses[f.min(F - 1)]
    }

    /// The joint positions of the last update.
    pub fn q(&self) -> &[T] {
        &self.q[..N - 6]
    }

    /// The world axis and origin of the joint moving frame `f`.
    pub(crate) fn joint_axis(
        &self,
        model: &Model<T, N, F>,
        f: usize,
    ) -> Option<(Vector3<T>, Vector3<T>, bool, usize)> {
        let pose = &self.poses[f];
        match model.frames[f].joint {
            Joint::Fixed => None,
            Joint::Revolute { axis, index } => Some((
                pose.rotation * axis.into_inner(),
                pose.translation.vector,
                true,
                index,
            )),
            Joint::Prismatic { axis, index } => Some((
                pose.rotation * axis.into_inner(),
                pose.translation.vector,
                false,
                index,
            )),
        }
    }

    /// The geometric Jacobian of frame `f` with respect to `y = [q̇; v]`: rows 0-2 the world
    /// linear velocity of its origin, rows 3-5 its world angular velocity.
    pub fn jacobian(&self, model: &Model<T, N, F>, f: usize) -> Result<SMatrix<T, 6, N>> {
        if f >= self.count || f >= model.frame_count {
            return Err(Error::InvalidParameter {
                name: "frame",
                value: f as f64,
                expected: "a frame of the model",
            });
        }
        let mut j = SMatrix::<T, 6, N>::zeros();
        let p = self.poses[f].translation.vector;
        let mut k = f;
        while k != 0 {
            if let Some((a, o, revolute, index)) = self.joint_axis(model, k) {
                let (lin, ang) = if revolute {
                    (a.cross(&(p - o)), a)
                } else {
                    (a, Vector3::zeros())
                };
                j.fixed_view_mut::<3, 1>(0, index).copy_from(&lin);
                j.fixed_view_mut::<3, 1>(3, index).copy_from(&ang);
            }
            k = model.frames[k].parent;
        }
        // vehicle: ṗ = R v + (R ω) × (p - p_v), ω_world = R ω
        let rv = self.poses[0].rotation.to_rotation_matrix().into_inner();
        let r = p - self.poses[0].translation.vector;
        let v0 = N - 6;
        j.fixed_view_mut::<3, 3>(0, v0).copy_from(&rv);
        j.fixed_view_mut::<3, 3>(0, v0 + 3)
            .copy_from(&(-skew(&r) * rv));
        j.fixed_view_mut::<3, 3>(3, v0 + 3).copy_from(&rv);
        Ok(j)
    }
}
