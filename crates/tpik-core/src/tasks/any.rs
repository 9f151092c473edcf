//! Every task of the library as one type, so a configured stack is plain data.

use super::{
    Altitude, ArmPosture, CameraCentering, Closure, Context, FrameOrientation, FramePosition,
    HeldObject, HorizontalDistance, JointLimits, ManipulabilityTask, Rows, Task, TaskState, Tilt,
    VehicleHeading,
};
use crate::error::Result;
use crate::scalar::Real;

/// One task of the library.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyTask<T: Real, const N: usize> {
    /// [`JointLimits`].
    JointLimits(JointLimits<T, N>),
    /// [`ManipulabilityTask`].
    Manipulability(ManipulabilityTask<T>),
    /// [`CameraCentering`].
    CameraCentering(CameraCentering<T>),
    /// [`HorizontalDistance`].
    HorizontalDistance(HorizontalDistance<T>),
    /// [`Altitude`].
    Altitude(Altitude<T>),
    /// [`Tilt`].
    Tilt(Tilt<T>),
    /// [`FramePosition`].
    FramePosition(FramePosition<T>),
    /// [`FrameOrientation`].
    FrameOrientation(FrameOrientation<T>),
    /// [`VehicleHeading`].
    VehicleHeading(VehicleHeading<T>),
    /// [`ArmPosture`].
    ArmPosture(ArmPosture<T, N>),
    /// [`Closure`].
    Closure(Closure<T>),
    /// [`HeldObject`].
    HeldObject(HeldObject<T>),
}

macro_rules! each {
    ($self:ident, $t:ident => $e:expr) => {
        match $self {
            AnyTask::JointLimits($t) => $e,
            AnyTask::Manipulability($t) => $e,
            AnyTask::CameraCentering($t) => $e,
            AnyTask::HorizontalDistance($t) => $e,
            AnyTask::Altitude($t) => $e,
            AnyTask::Tilt($t) => $e,
            AnyTask::FramePosition($t) => $e,
            AnyTask::FrameOrientation($t) => $e,
            AnyTask::VehicleHeading($t) => $e,
            AnyTask::ArmPosture($t) => $e,
            AnyTask::Closure($t) => $e,
            AnyTask::HeldObject($t) => $e,
        }
    };
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for AnyTask<T, N> {
    fn rows(&self) -> usize {
        each!(self, t => Task::<T, N, F>::rows(t))
    }

    fn is_equality(&self) -> bool {
        each!(self, t => Task::<T, N, F>::is_equality(t))
    }

    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>> {
        each!(self, t => t.write_rows(ctx, out))
    }
}
