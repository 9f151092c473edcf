//! Joint limits, `q_m ≤ qᵢ ≤ q_M` (eq. 1): one scalar inequality row per arm joint.

use nalgebra::SVector;

use super::{Context, Rows, Task, TaskState, gain};
use crate::activation::Inequality;
use crate::error::Result;
use crate::model::Model;
use crate::scalar::Real;

/// Keeps every limited arm joint inside its range, activating within `band` of a limit and
/// driving the joint back to `band` inside it. Unlimited (continuous) joints write an
/// inactive row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits<T: Real, const N: usize> {
    windows: [Option<Inequality<T>>; N],
    dof: usize,
    gain: T,
}

impl<T: Real, const N: usize> JointLimits<T, N> {
    /// For every joint of `model`, with a band of `band` inside each limit.
    pub fn new<const F: usize>(model: &Model<T, N, F>, band: T, gain_: T) -> Result<Self> {
        let mut windows = [None; N];
        for (j, w) in windows.iter_mut().enumerate().take(model.dof()) {
            if let Some(l) = model.limits(j)
                && l.lower.finite()
                && l.upper.finite()
            {
                *w = Some(Inequality::between(l.lower, l.upper, band)?);
            }
        }
        Ok(Self {
            windows,
            dof: model.dof(),
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for JointLimits<T, N> {
    fn rows(&self) -> usize {
        self.dof
    }

    fn is_equality(&self) -> bool {
        false
    }

    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>> {
        let q = ctx.kinematics.q();
        let mut state = TaskState {
            value: T::zero(),
            activation: T::zero(),
        };
        for j in 0..self.dof {
            let mut e = SVector::<T, N>::zeros();
            e[j] = T::one();
            let (a, x) = match &self.windows[j] {
                Some(w) => (w.activation(q[j])?, w.reference_rate(q[j], self.gain)?),
                None => (T::zero(), T::zero()),
            };
            if a > state.activation {
                state.activation = a;
                state.value = q[j];
            }
            out.push(&e, a, x)?;
        }
        Ok(state)
    }
}
