//! Horizontal distance, `‖d‖ ≤ dᴹ` (eq. 3): close to the vertical line through the object.

use nalgebra::{SVector, Vector3};

use super::{Context, Rows, Task, TaskState, combine, frame, gain};
use crate::activation::Inequality;
use crate::error::Result;
use crate::model::Model;
use crate::scalar::Real;

/// `σ = ‖d‖`, `d` the horizontal (world x-y) vector from the frame's origin to the object:
/// `σ̇ = -(d/σ)·ṗ` over the horizontal components.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HorizontalDistance<T: Real> {
    frame: usize,
    window: Inequality<T>,
    gain: T,
}

impl<T: Real> HorizontalDistance<T> {
    /// The origin of `frame` within `max` metres of the object's vertical.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        frame_: usize,
        max: T,
        band: T,
        gain_: T,
    ) -> Result<Self> {
        Ok(Self {
            frame: frame(model, frame_)?,
            window: Inequality::at_most(max, band)?,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for HorizontalDistance<T> {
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
        let p = ctx.kinematics.pose(self.frame).translation.vector;
        let o = ctx.object.translation.vector;
        let d = Vector3::new(o.x - p.x, o.y - p.y, T::zero());
        let sigma = d.norm();
        let row = if sigma > T::EPSILON {
            let j = ctx.kinematics.jacobian(ctx.model, self.frame)?;
            combine(&j, 0, &(-d / sigma))
        } else {
            SVector::zeros()
        };
        let a = self.window.activation(sigma)?;
        out.push(&row, a, self.window.reference_rate(sigma, self.gain)?)?;
        Ok(TaskState {
            value: sigma,
            activation: a,
        })
    }
}
