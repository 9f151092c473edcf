//! Pose of an object a frame holds, `‖[r; ϑ]‖ = 0`: six equality rows in the object's own
//! velocity `ẋ_o = [v_o; ω_o]` (world, at its origin), the variable the cooperation of two
//! agents exchanges (Simetti & Casalino 2017; `crate::coop`).

use nalgebra::{Isometry3, Matrix3, SVector};

use super::{Context, Goal, Rows, Task, TaskState, checked, clamp_norm, frame, gain, speed};
use crate::error::{Result, check_pose};
use crate::model::Model;
use crate::scalar::Real;

/// Drives an object rigidly held by `frame` (at `grasp`, the object's pose in the frame) to
/// the goal's pose. The object's twist from the frame's, `r = p_o − p_f`:
///
/// ```text
/// v_o = v_f + ω_f × r,   ω_o = ω_f   ⇒   J_o = [I  −[r]×; 0  I] J_f
/// ```
///
/// reference `[γ (p̄ − p_o); γ ϑ]` (eq. 12), each part capped (`max_speed` m/s, `max_rate`
/// rad/s), `ϑ` the misalignment vector turning the object onto the goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldObject<T: Real> {
    frame: usize,
    grasp: Isometry3<T>,
    goal: Goal<T>,
    gain: T,
    max_speed: T,
    max_rate: T,
}

impl<T: Real> HeldObject<T> {
    /// The object held by `frame` at `grasp` (its pose in the frame) to `goal`.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        frame_: usize,
        grasp: Isometry3<T>,
        goal: Goal<T>,
        gain_: T,
        max_speed: T,
        max_rate: T,
    ) -> Result<Self> {
        check_pose("grasp", &grasp)?;
        Ok(Self {
            frame: frame(model, frame_)?,
            grasp,
            goal: checked(goal)?,
            gain: gain(gain_)?,
            max_speed: speed(max_speed)?,
            max_rate: speed(max_rate)?,
        })
    }

    /// Changes the goal (a finite pose with a unit rotation).
    pub fn set_goal(&mut self, goal: Goal<T>) -> Result<()> {
        self.goal = checked(goal)?;
        Ok(())
    }

    /// The object's pose in the world, from the holding frame's.
    pub fn object_pose<const N: usize, const F: usize>(
        &self,
        ctx: &Context<'_, T, N, F>,
    ) -> Isometry3<T> {
        ctx.kinematics.pose(self.frame) * self.grasp
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for HeldObject<T> {
    fn rows(&self) -> usize {
        6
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
        let held = ctx.kinematics.pose(self.frame);
        let object = held * self.grasp;
        let r = object.translation.vector - held.translation.vector;
        let e = goal.translation.vector - object.translation.vector;
        let theta = (goal.rotation * object.rotation.inverse()).scaled_axis();
        let v = clamp_norm(e * self.gain, self.max_speed);
        let w = clamp_norm(theta * self.gain, self.max_rate);
        let j = ctx.kinematics.jacobian(ctx.model, self.frame)?;
        // −[r]× (row-major), so that the linear rows are v_f + (−[r]×) ω_f
        let m = -Matrix3::new(
            T::zero(),
            -r.z,
            r.y,
            r.z,
            T::zero(),
            -r.x,
            -r.y,
            r.x,
            T::zero(),
        );
        for k in 0..3 {
            let mut row: SVector<T, N> = j.row(k).transpose();
            for c in 0..3 {
                row += j.row(3 + c).transpose() * m[(k, c)];
            }
            out.push(&row, T::one(), v[k])?;
        }
        for k in 0..3 {
            out.push(&j.row(3 + k).transpose(), T::one(), w[k])?;
        }
        Ok(TaskState {
            value: (e.norm_squared() + theta.norm_squared()).sqrt(),
            activation: T::one(),
        })
    }
}
