//! Altitude, `hₘ ≤ ‖h‖ ≤ hᴹ` (eq. 3): the frame between two heights above the object.

use nalgebra::Vector3;

use super::{Context, Rows, Task, TaskState, combine, frame, gain};
use crate::activation::Inequality;
use crate::error::Result;
use crate::model::Model;
use crate::scalar::Real;

/// `σ = |h|`, `h` the height of the frame's origin above the object (world z): `σ̇ = sign(h) ż`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Altitude<T: Real> {
    frame: usize,
    window: Inequality<T>,
    gain: T,
}

impl<T: Real> Altitude<T> {
    /// The origin of `frame` between `min` and `max` metres above (or below) the object.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        frame_: usize,
        min: T,
        max: T,
        band: T,
        gain_: T,
    ) -> Result<Self> {
        Ok(Self {
            frame: frame(model, frame_)?,
            window: Inequality::between(min, max, band)?,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for Altitude<T> {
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
        let h =
            ctx.kinematics.pose(self.frame).translation.vector.z - ctx.object.translation.vector.z;
        let sign = if h >= T::zero() { T::one() } else { -T::one() };
        let j = ctx.kinematics.jacobian(ctx.model, self.frame)?;
        let row = combine(&j, 0, &Vector3::new(T::zero(), T::zero(), sign));
        let sigma = h.abs();
        let a = self.window.activation(sigma)?;
        out.push(&row, a, self.window.reference_rate(sigma, self.gain)?)?;
        Ok(TaskState {
            value: sigma,
            activation: a,
        })
    }
}
