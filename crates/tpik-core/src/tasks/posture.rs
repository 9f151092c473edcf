//! Arm posture: one equality row per joint towards a reference configuration.

use nalgebra::SVector;

use super::{Context, Rows, Task, TaskState, gain};
use crate::error::{Error, Result};
use crate::scalar::Real;

/// Drives every arm joint to `reference`: rows `eᵢ`, references `γ (q*ᵢ - qᵢ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmPosture<T: Real, const N: usize> {
    reference: [T; N],
    dof: usize,
    gain: T,
}

impl<T: Real, const N: usize> ArmPosture<T, N> {
    /// Towards `reference` (one entry per arm joint, `N - 6`).
    pub fn new(reference: &[T], gain_: T) -> Result<Self> {
        if reference.len() != N - 6 {
            return Err(Error::WrongLength {
                name: "reference",
                expected: N - 6,
                got: reference.len(),
            });
        }
        let mut r = [T::zero(); N];
        for (i, v) in reference.iter().enumerate() {
            r[i] = crate::error::finite_param("reference", *v, "finite joint positions")?;
        }
        Ok(Self {
            reference: r,
            dof: N - 6,
            gain: gain(gain_)?,
        })
    }
}

impl<T: Real, const N: usize, const F: usize> Task<T, N, F> for ArmPosture<T, N> {
    fn rows(&self) -> usize {
        self.dof
    }

    fn is_equality(&self) -> bool {
        true
    }

    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>> {
        let q = ctx.kinematics.q();
        let mut sq = T::zero();
        for j in 0..self.dof {
            let mut e = SVector::<T, N>::zeros();
            e[j] = T::one();
            let err = self.reference[j] - q[j];
            sq += err * err;
            out.push(&e, T::one(), self.gain * err)?;
        }
        Ok(TaskState {
            value: sq.sqrt(),
            activation: T::one(),
        })
    }
}
