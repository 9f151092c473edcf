//! Camera centering, `‖ξ‖ < ξᴹ` (eq. 3): the object grossly centered in the camera's view.

use nalgebra::SVector;

use super::{Context, Rows, Task, TaskState, combine, frame, gain};
use crate::activation::Inequality;
use crate::error::Result;
use crate::model::Model;
use crate::scalar::Real;

/// `σ = ‖ξ‖ = θ`, the angle between the camera's optical (z) axis `a` and the unit vector
/// `b` from the camera to the object. With `ω`, `ṗ` the camera's angular and linear velocity
/// and `r` the distance, `θ̇ = (-(a × b)·ω + (a - cos θ b)·ṗ / r) / sin θ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraCentering<T: Real> {
    camera: usize,
    window: Inequality<T>,
    gain: T,
}

impl<T: Real> CameraCentering<T> {
    /// The object within `max` radians of the optical axis of frame `camera`.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        camera: usize,
        max: T,
        band: T,
        gain_: T,
    ) -> Result<Self> {
        Ok(Self {
            camera: frame(model, camera)?,
            window: Inequality::at_most(max, band)?,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for CameraCentering<T> {
    fn rows(&self) -> usize {
        1
    }

    fn is_equality(&self) -> bool {
        false
    }

    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>> {
        let pose = ctx.kinematics.pose(self.camera);
        let a = pose.rotation * nalgebra::Vector3::z();
        let d = ctx.object.translation.vector - pose.translation.vector;
        let r = d.norm();
        let (theta, row) = if r > T::EPSILON {
            let b = d / r;
            let cross = a.cross(&b);
            let sin = cross.norm();
            let cos = a.dot(&b);
            let theta = sin.atan2(cos);
            let row = if sin > T::lit(1e-9) {
                let j = ctx.kinematics.jacobian(ctx.model, self.camera)?;
                (combine(&j, 0, &((a - b * cos) / r)) - combine(&j, 3, &cross)) / sin
            } else {
                SVector::zeros()
            };
            (theta, row)
        } else {
            (T::zero(), SVector::zeros())
        };
        let act = self.window.activation(theta)?;
        out.push(&row, act, self.window.reference_rate(theta, self.gain)?)?;
        Ok(TaskState {
            value: theta,
            activation: act,
        })
    }
}
