//! Vehicle tilt, `‖φ‖ ≤ φₘ` (eq. 4).

use nalgebra::{SVector, Vector3};

use super::{Context, Rows, Task, TaskState, combine, gain};
use crate::activation::Inequality;
use crate::error::Result;
use crate::scalar::Real;

/// `σ = ‖φ‖`, the angle between the world's vertical `e_z` and the vehicle's z axis `z_v`:
/// `σ̇ = -(z_v × e_z)·ω / sin σ`, `ω` the vehicle's world angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tilt<T: Real> {
    window: Inequality<T>,
    gain: T,
}

impl<T: Real> Tilt<T> {
    /// The vehicle's tilt at most `max` radians.
    pub fn new(max: T, band: T, gain_: T) -> Result<Self> {
        Ok(Self {
            window: Inequality::at_most(max, band)?,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for Tilt<T> {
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
        let zv = ctx.kinematics.pose(0).rotation * Vector3::z();
        let cross = zv.cross(&Vector3::z());
        let sin = cross.norm();
        let sigma = sin.atan2(zv.z);
        let row = if sin > T::lit(1e-9) {
            let j = ctx.kinematics.jacobian(ctx.model, 0)?;
            combine(&j, 3, &(-cross / sin))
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
