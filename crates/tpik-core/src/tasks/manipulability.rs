//! Manipulability, `μ ≥ μₘ` (eq. 2): one scalar inequality row.

use super::{Context, Rows, Task, TaskState, frame, gain};
use crate::activation::Inequality;
use crate::error::Result;
use crate::model::{ManipulabilityRows, Model};
use crate::scalar::Real;

/// Keeps the arm away from singular postures: `μ` of the chain to `frame` above `min`,
/// active within `band` above it. The activation and the reference rate (eq. 10) are those of
/// `μ`; the row is written for `ln μ`, i.e. `∂μ/∂q` and the reference both divided by `μ`:
/// the same constraint, but `∂μ/∂q` vanishes with `μ` and would otherwise sit inside the
/// regularization's bell exactly where the task is needed (the vehicle does not change `μ`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManipulabilityTask<T: Real> {
    frame: usize,
    rows: ManipulabilityRows,
    window: Inequality<T>,
    gain: T,
}

impl<T: Real> ManipulabilityTask<T> {
    /// `μ` of the chain to `frame` (rows: full or position) at least `min`.
    pub fn new<const N: usize, const F: usize>(
        model: &Model<T, N, F>,
        frame_: usize,
        rows: ManipulabilityRows,
        min: T,
        band: T,
        gain_: T,
    ) -> Result<Self> {
        Ok(Self {
            frame: frame(model, frame_)?,
            rows,
            window: Inequality::at_least(min, band)?,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for ManipulabilityTask<T> {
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
        let m = ctx
            .kinematics
            .manipulability(ctx.model, self.frame, self.rows)?;
        let a = self.window.activation(m.value)?;
        let rate = self.window.reference_rate(m.value, self.gain)?;
        if m.value > T::lit(1e-9) {
            out.push(&(m.gradient / m.value), a, rate / m.value)?;
        } else {
            out.push(&m.gradient, a, T::zero())?;
        }
        Ok(TaskState {
            value: m.value,
            activation: a,
        })
    }
}
