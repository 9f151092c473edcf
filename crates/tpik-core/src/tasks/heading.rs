//! Vehicle heading: one equality row on the yaw rate.

use nalgebra::Vector3;

use super::{Context, Rows, Task, TaskState, combine, gain};
use crate::error::{Result, finite_param};
use crate::scalar::Real;

/// Drives the vehicle's heading (yaw of its x axis about the world vertical, from east,
/// counter-clockwise) to `yaw`: row `e_zᵀ J_ω` of the vehicle, reference `γ (yaw* - yaw)`
/// with the difference wrapped to `(-π, π]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleHeading<T: Real> {
    yaw: T,
    gain: T,
}

impl<T: Real> VehicleHeading<T> {
    /// Heading `yaw` radians.
    pub fn new(yaw: T, gain_: T) -> Result<Self> {
        Ok(Self {
            yaw: finite_param("yaw", yaw, "a finite heading")?,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for VehicleHeading<T> {
    fn rows(&self) -> usize {
        1
    }

    fn is_equality(&self) -> bool {
        true
    }

    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>> {
        let x = ctx.kinematics.pose(0).rotation * Vector3::x();
        let yaw = x.y.atan2(x.x);
        let two_pi = T::two_pi();
        let mut e = self.yaw - yaw;
        e -= two_pi * ((e + T::pi()) / two_pi).floor();
        let j = ctx.kinematics.jacobian(ctx.model, 0)?;
        out.push(&combine(&j, 3, &Vector3::z()), T::one(), self.gain * e)?;
        Ok(TaskState {
            value: e.abs(),
            activation: T::one(),
        })
    }
}
