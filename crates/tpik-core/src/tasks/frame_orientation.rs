//! Orientation of a frame, `‖ϑ‖ = 0` (eq. 5): three equality rows.

use super::{Context, Goal, Rows, Task, TaskState, checked, clamp_norm, frame, gain, row, speed};
use crate::error::Result;
use crate::model::Model;
use crate::scalar::Real;

/// Drives the orientation of `frame` to the goal's: rows of the world angular-velocity
/// Jacobian, reference `γ ϑ`, `ϑ` the misalignment vector (axis × angle, world) that turns the
/// frame onto the goal (the "versor lemma"; the antiparallel case is well defined through
/// the quaternion), capped at `max_speed` rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOrientation<T: Real> {
    frame: usize,
    goal: Goal<T>,
    gain: T,
    max_speed: T,
}

impl<T: Real> FrameOrientation<T> {
    /// `frame` to the orientation of `goal`.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        frame_: usize,
        goal: Goal<T>,
        gain_: T,
        max_speed: T,
    ) -> Result<Self> {
        Ok(Self {
            frame: frame(model, frame_)?,
            goal: checked(goal)?,
            gain: gain(gain_)?,
            max_speed: speed(max_speed)?,
        })
    }

    /// Changes the goal (a finite pose with a unit rotation).
    pub fn set_goal(&mut self, goal: Goal<T>) -> Result<()> {
        self.goal = checked(goal)?;
        Ok(())
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for FrameOrientation<T> {
    fn rows(&self) -> usize {
        3
    }

    fn is_equality(&self) -> bool {
        true
    }

    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>> {
        let goal = self.goal.resolve(ctx.object);
        let current = ctx.kinematics.pose(self.frame).rotation;
        let theta = (goal.rotation * current.inverse()).scaled_axis();
        let reference = clamp_norm(theta * self.gain, self.max_speed);
        let j = ctx.kinematics.jacobian(ctx.model, self.frame)?;
        for k in 0..3 {
            out.push(&row(&j, 3 + k), T::one(), reference[k])?;
        }
        Ok(TaskState {
            value: theta.norm(),
            activation: T::one(),
        })
    }
}
