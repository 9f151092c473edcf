//! Position of a frame, `‖r‖ = 0` (eq. 5 for the end-effector; the vehicle's position with
//! frame 0): three equality rows.

use super::{Context, Goal, Rows, Task, TaskState, checked, clamp_norm, frame, gain, row, speed};
use crate::error::Result;
use crate::model::Model;
use crate::scalar::Real;

/// Drives the origin of `frame` to the goal's: rows of the world linear-velocity Jacobian,
/// reference `γ r` (eq. 12, `r` the position error) capped at `max_speed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramePosition<T: Real> {
    frame: usize,
    goal: Goal<T>,
    gain: T,
    max_speed: T,
}

impl<T: Real> FramePosition<T> {
    /// `frame` to `goal`, at a reference speed of at most `max_speed` (m/s; `inf` for none).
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

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for FramePosition<T> {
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
        let r = goal.translation.vector - ctx.kinematics.pose(self.frame).translation.vector;
        let reference = clamp_norm(r * self.gain, self.max_speed);
        let j = ctx.kinematics.jacobian(ctx.model, self.frame)?;
        for k in 0..3 {
            out.push(&row(&j, k), T::one(), reference[k])?;
        }
        Ok(TaskState {
            value: r.norm(),
            activation: T::one(),
        })
    }
}
