//! The controller's two solves of a cooperating agent ([`crate::coop`]): the stack as it is,
//! then the cooperative velocity as its highest-priority constraint.

use nalgebra::{SMatrix, Vector6};

use super::{Controller, Input, Output, solve};
use crate::coop::{Local, feasible};
use crate::error::{Error, Result};
use crate::scalar::Real;

impl<T: Real, const N: usize, const F: usize, const L: usize, const R: usize, const S: usize>
    Controller<T, N, F, L, R, S>
{
    /// Step 1 of the cooperation: every task updated from `input`, the stack solved as it is
    /// (vehicle and arm free, no arm-vehicle coordination), `object_level` the level holding
    /// the object's velocity rows alone (six rows: a [`HeldObject`](crate::tasks::HeldObject)
    /// task). Gives `ẋ̄` (that level's references), `ẋᵢ = J_o ẏᵢ` and `Hᵢ` from the projector
    /// the levels above it leave ([`feasible`]).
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
        let rows = &self.rows[object_level];
        if rows.len != 6 {
            return Err(Error::InvalidParameter {
                name: "object_level",
                value: rows.len as f64,
                expected: "a level of six rows, the object's twist (a held_object task alone)",
            });
        }
        let mut order = [0usize; L];
        for (i, o) in order.iter_mut().enumerate() {
            *o = i;
        }
        let mut q = SMatrix::<T, N, N>::identity();
        let y = solve(
            &mut self.solver,
            0,
            &self.levels[..self.level_count],
            &self.rows[..self.level_count],
            &self.ramps,
            &order[..self.level_count],
            &self.weights,
            Some((object_level, &mut q)),
        )?;
        let rows = &self.rows[object_level];
        let j_o = SMatrix::<T, 6, N>::from_fn(|r, c| rows.jt[(c, r)]);
        let desired = Vector6::from_fn(|r, _| rows.x[r]);
        let velocity = j_o * y;
        let h = feasible(&j_o, &q, &self.solver.params().regularization())?;
        self.local_level = Some(object_level);
        Ok(Local {
            desired,
            velocity,
            feasible: h,
        })
    }

    /// Step 4: the cooperative solve after [`local`](Self::local) (on its rows: the same
    /// state), `J_o ẏ = velocity` (the cooperative `x̃ᵢ`) as the highest-priority equality,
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
        for r in 0..6 {
            rows.x[r] = velocity[r];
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
