//! The controller's two solves of a cooperating agent ([`crate::coop`]): the stack as it is,
//! then the cooperative velocity as its highest-priority constraint.

use nalgebra::{SMatrix, Vector6};

use super::{Controller, Input, Output, solve};
use crate::coop::{Local, feasible};
use crate::error::{Error, Result};
use crate::scalar::Real;
use crate::tasks::{AnyTask, Context};

impl<T: Real, const N: usize, const F: usize, const L: usize, const R: usize, const S: usize>
    Controller<T, N, F, L, R, S>
{
    /// Step 1 of the cooperation: every task updated from `input`, the stack solved as it is
    /// down to the object's level (vehicle and arm free, no arm-vehicle coordination), `object_level` the level holding
    /// the object's velocity rows alone (six rows: a [`HeldObject`](crate::tasks::HeldObject)
    /// task). Gives `ẋ̄` (that level's references), `ẋᵢ = J_o ẏᵢ` and `Hᵢ` from the projector
    /// the levels above it leave ([`feasible`]), all in the object's frame (its linear and
    /// angular velocity at its origin, on its own axes as the agent estimates them: the frame
    /// in which two agents' numbers agree whatever their navigation errors); `ẏᵢ` is
    /// [`output`](Self::output)'s `y` (the levels down to the object's: those below it cannot
    /// change `J_o ẏᵢ`).
    pub fn local(&mut self, input: &Input<'_, T>, object_level: usize) -> Result<Local<T>> {
        self.local_level = None;
        if object_level >= self.level_count {
            return Err(Error::InvalidParameter {
                name: "object_level",
                value: object_level as f64,
                expected: "a level of the stack",
            });
        }
        self.ramps = self.prepare(input)?;
        let not_alone = Error::InvalidParameter {
            name: "object_level",
            value: object_level as f64,
            expected: "a level of six rows, the object's twist (a held_object task alone)",
        };
        let mut held = self.tasks[..self.task_count]
            .iter()
            .flatten()
            .filter(|(_, l)| *l == object_level);
        let (Some((AnyTask::HeldObject(task), _)), None) = (held.next(), held.next()) else {
            return Err(not_alone);
        };
        let ctx = Context {
            model: &self.model,
            kinematics: &self.kinematics,
            object: &input.object,
        };
        self.object_rotation = task.object_pose(&ctx).rotation;
        let order: [usize; L] = core::array::from_fn(|i| i);
        // the levels below the object's act in its null space: they cannot change J_o ẏ
        let mut q = SMatrix::<T, N, N>::identity();
        let y = solve(
            &mut self.solver,
            0,
            &self.levels[..self.level_count],
            &self.rows[..self.level_count],
            &self.ramps,
            &order[..=object_level],
            None,
            Some((object_level, &mut q)),
        )?;
        // J_o and ẋ̄ in the object's frame, where both agents' numbers mean the same motion
        // whatever their navigation's errors (each rotates by its own estimate of the object)
        let rows = &self.rows[object_level];
        let r = self
            .object_rotation
            .inverse()
            .to_rotation_matrix()
            .into_inner();
        let j_w = SMatrix::<T, 6, N>::from_fn(|i, c| rows.jt[(c, i)]);
        let mut j_o = j_w;
        let mut desired = Vector6::zeros();
        for b in [0, 3] {
            let jb = r * j_w.fixed_rows::<3>(b).into_owned();
            j_o.fixed_rows_mut::<3>(b).copy_from(&jb);
            let xb = r * nalgebra::Vector3::new(rows.x[b], rows.x[b + 1], rows.x[b + 2]);
            desired.fixed_rows_mut::<3>(b).copy_from(&xb);
        }
        let velocity = j_o * y;
        let h = feasible(&j_o, &q, &self.solver.params().regularization())?;
        self.local_level = Some(object_level);
        self.output = Output {
            y,
            vehicle_reference: Vector6::from_fn(|i, _| y[N - 6 + i]),
            coordinated: false,
        };
        Ok(Local {
            desired,
            velocity,
            feasible: h,
        })
    }

    /// Step 4: the cooperative solve after [`local`](Self::local) (on its rows: the same
    /// state), `J_o ẏ = velocity` (the cooperative `x̃ᵢ`, in the object's frame as `local`
    /// gives its velocities) as the highest-priority equality,
    /// the stack's other levels below it in their order, with the arm-vehicle coordination
    /// when the measured vehicle velocity is given.
    pub fn constrained(
        &mut self,
        velocity: &Vector6<T>,
        vehicle_velocity: Option<Vector6<T>>,
    ) -> Result<&Output<T, N>> {
        let Some(object_level) = self.local_level.take() else {
            return Err(Error::InvalidParameter {
                name: "object_level",
                value: f64::NAN,
                expected: "a `local` solve before the `constrained` one",
            });
        };
        for (r, v) in velocity.iter().enumerate() {
            if !v.finite() {
                return Err(Error::NonFinite {
                    level: Some(0),
                    input: crate::error::Input::Reference,
                    row: r,
                    col: 0,
                });
            }
        }
        let rows = &mut self.rows[object_level];
        let world = [
            self.object_rotation * velocity.fixed_rows::<3>(0).into_owned(),
            self.object_rotation * velocity.fixed_rows::<3>(3).into_owned(),
        ];
        for r in 0..6 {
            rows.x[r] = world[r / 3][r % 3];
            rows.a[r] = T::one();
        }
        // the constraint at full strength, whatever its level's action ramp was
        self.ramps[object_level] = T::one();
        let mut order = [0usize; L];
        order[0] = object_level;
        for (k, l) in (1..).zip((0..self.level_count).filter(|l| *l != object_level)) {
            order[k] = l;
        }
        self.finish(vehicle_velocity, &order[..self.level_count])
    }
}
