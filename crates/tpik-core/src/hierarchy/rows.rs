//! Levels assembled at run time, as tasks write them.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, Result};
use crate::linalg::dense::{col, col_mut};
use crate::scalar::Real;

/// A level of up to `R` rows, each a Jacobian row (stored as a column, `N` long) with its
/// activation and reference: what tasks write when the row count is known only at run time
/// (a stack read from a file, several tasks sharing a level).
#[derive(Clone, Debug)]
pub struct LevelRows<T, const N: usize, const R: usize> {
    pub(crate) jt: SMatrix<T, N, R>,
    pub(crate) a: [T; R],
    pub(crate) x: [T; R],
    pub(crate) len: usize,
}

impl<T: Real, const N: usize, const R: usize> Default for LevelRows<T, N, R> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real, const N: usize, const R: usize> LevelRows<T, N, R> {
    /// An empty level.
    pub fn new() -> Self {
        Self {
            jt: SMatrix::zeros(),
            a: [T::zero(); R],
            x: [T::zero(); R],
            len: 0,
        }
    }

    /// Removes every row.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Rows written.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when no row was written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds the row `jacobian_rowᵀ` with its activation and reference (checked by the solver).
    pub fn push(
        &mut self,
        jacobian_row: &SVector<T, N>,
        activation: T,
        reference: T,
    ) -> Result<()> {
        if self.len >= R {
            return Err(Error::TooManyRows { capacity: R });
        }
        col_mut(&mut self.jt, self.len).copy_from_slice(jacobian_row.as_slice());
        self.a[self.len] = activation;
        self.x[self.len] = reference;
        self.len += 1;
        Ok(())
    }

    /// Adds the `M` rows of `jacobian`, each with its activation and reference.
    pub fn push_block<const M: usize>(
        &mut self,
        jacobian: &SMatrix<T, M, N>,
        activation: &SVector<T, M>,
        reference: &SVector<T, M>,
    ) -> Result<()> {
        if self.len + M > R {
            return Err(Error::TooManyRows { capacity: R });
        }
        for r in 0..M {
            let dst = col_mut(&mut self.jt, self.len);
            for (c, d) in dst.iter_mut().enumerate() {
                *d = jacobian[(r, c)];
            }
            self.a[self.len] = activation[r];
            self.x[self.len] = reference[r];
            self.len += 1;
        }
        Ok(())
    }

    /// Row `i`'s Jacobian (transposed), activation and reference.
    pub fn row(&self, i: usize) -> Option<(&[T], T, T)> {
        (i < self.len).then(|| (col(&self.jt, i), self.a[i], self.x[i]))
    }

    /// Multiplies every activation by `ramp` (an action transition).
    pub fn scale_activations(&mut self, ramp: T) {
        for a in self.a.iter_mut().take(self.len) {
            *a *= ramp;
        }
    }
}
