//! The closure constraint of two arms holding one object (eqs. 26-29): six equality rows
//! that keep the two grasp frames moving as one rigid body.

use nalgebra::{Isometry3, Vector3};

use super::{Context, Rows, Task, TaskState, frame, gain, row};
use crate::error::{Error, Result, check_pose};
use crate::model::Model;
use crate::scalar::Real;

/// Keeps frame `b` at the pose `relative` in frame `a` (the grasp of one rigid object by
/// both hands). With `y = [q̇ᵃ; q̇ᵇ; v]` (eq. 25), the rows are the relative twist of `b`
/// with respect to the point of `a`'s body where `b` should be,
/// `[v_b − v_a − ω_a × (p_b* − p_a); ω_b − ω_a]`, i.e. `Jᵇ y − Jᵃ y` with `Jᵃ` carried to
/// that point (eq. 27: `Jᵃq̇ᵃ = Jᵇq̇ᵇ`, the vehicle's columns common to both). The
/// reference `γ [r; ϑ]` (`r`, `ϑ` the position and misalignment of `b` from where it should
/// be) cancels the drift of the integration; with no error it is zero, and at the top of the
/// hierarchy no lower task can move the hands apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closure<T: Real> {
    a: usize,
    b: usize,
    relative: Isometry3<T>,
    gain: T,
}

impl<T: Real> Closure<T> {
    /// Frame `b` held at `relative` (its pose in frame `a`), drift corrected with `gain`.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        a: usize,
        b: usize,
        relative: Isometry3<T>,
        gain_: T,
    ) -> Result<Self> {
        let (a, b) = (frame(model, a)?, frame(model, b)?);
        if a == b {
            return Err(Error::InvalidParameter {
                name: "b",
                value: b as f64,
                expected: "a frame other than a",
            });
        }
        check_pose("relative", &relative)?;
        Ok(Self {
            a,
            b,
            relative,
            gain: gain(gain_)?,
        })
    }

    /// Changes the held relative pose (a new grasp; a finite pose with a unit rotation).
    pub fn set_relative(&mut self, relative: Isometry3<T>) -> Result<()> {
        check_pose("relative", &relative)?;
        self.relative = relative;
        Ok(())
    }

    /// The relative pose held.
    pub fn relative(&self) -> &Isometry3<T> {
        &self.relative
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for Closure<T> {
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
        let pa = ctx.kinematics.pose(self.a);
        let pb = ctx.kinematics.pose(self.b);
        let target = pa * self.relative;
        let r = target.translation.vector - pb.translation.vector;
        let theta = (target.rotation * pb.rotation.inverse()).scaled_axis();
        let ja = ctx.kinematics.jacobian(ctx.model, self.a)?;
        let jb = ctx.kinematics.jacobian(ctx.model, self.b)?;
        // the velocity of a's body point at b's target is v_a + ω_a × d, and
        // (ω × d)_k = (d × e_k) · ω
        let d = target.translation.vector - pa.translation.vector;
        for k in 0..3 {
            let c = d.cross(&Vector3::ith(k, T::one()));
            let mut jrow = row(&jb, k) - row(&ja, k);
            for i in 0..3 {
                jrow -= row(&ja, 3 + i) * c[i];
            }
            out.push(&jrow, T::one(), self.gain * r[k])?;
        }
        for k in 0..3 {
            let jrow = row(&jb, 3 + k) - row(&ja, 3 + k);
            out.push(&jrow, T::one(), self.gain * theta[k])?;
        }
        Ok(TaskState {
            value: (r.norm_squared() + theta.norm_squared()).sqrt(),
            activation: T::one(),
        })
    }
}
