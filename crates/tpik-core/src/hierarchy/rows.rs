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

#[cfg(test)]
mod tests {
    use super::*;

    fn row(v: f64) -> SVector<f64, 3> {
        SVector::from([v, 2.0 * v, 3.0 * v])
    }

    #[test]
    fn rows_fill_to_capacity_and_a_row_beyond_it_is_named() {
        let mut rows = LevelRows::<f64, 3, 2>::new();
        assert!(rows.is_empty());
        rows.push(&row(1.0), 0.5, 0.1).unwrap();
        assert!(!rows.is_empty());
        rows.push(&row(2.0), 1.0, 0.2).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            rows.push(&row(3.0), 1.0, 0.3),
            Err(Error::TooManyRows { capacity: 2 })
        );
        assert_eq!(rows.len(), 2);
        assert_eq!(rows.row(1), Some((&[2.0, 4.0, 6.0][..], 1.0, 0.2)));
        assert_eq!(rows.row(2), None);
        rows.clear();
        assert!(rows.is_empty());
        assert_eq!(rows.row(0), None);
    }

    #[test]
    fn a_block_that_fits_exactly_is_kept_and_one_that_overflows_is_named_and_kept_out() {
        let j = SMatrix::<f64, 2, 3>::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        let a = SVector::from([0.25, 0.75]);
        let x = SVector::from([-1.0, 1.0]);
        let mut rows = LevelRows::<f64, 3, 3>::new();
        rows.push(&row(1.0), 1.0, 0.0).unwrap();
        rows.push_block(&j, &a, &x).unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows.row(1), Some((&[1.0, 2.0, 3.0][..], 0.25, -1.0)));
        assert_eq!(rows.row(2), Some((&[4.0, 5.0, 6.0][..], 0.75, 1.0)));
        rows.clear();
        rows.push(&row(1.0), 1.0, 0.0).unwrap();
        rows.push(&row(1.0), 1.0, 0.0).unwrap();
        assert_eq!(
            rows.push_block(&j, &a, &x),
            Err(Error::TooManyRows { capacity: 3 })
        );
        assert_eq!(rows.len(), 2);
        let mut one = LevelRows::<f64, 3, 1>::new();
        assert_eq!(
            one.push_block(&j, &a, &x),
            Err(Error::TooManyRows { capacity: 1 })
        );
        assert!(one.is_empty());
    }

    #[test]
    fn scaling_multiplies_the_activations_of_the_rows_written() {
        let mut rows = LevelRows::<f64, 3, 2>::new();
        rows.push(&row(1.0), 0.5, 0.1).unwrap();
        rows.scale_activations(0.5);
        assert_eq!(rows.row(0), Some((&[1.0, 2.0, 3.0][..], 0.25, 0.1)));
    }
}
