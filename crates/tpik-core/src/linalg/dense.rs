//! Kernels on contiguous columns of fixed-size, column-major matrices. Task rows are stored
//! as columns (a level's `Jᵀ`, `Xᵀ`: `N×M`) so that every inner loop runs over a contiguous
//! slice of known length and vectorizes.

use nalgebra::{SMatrix, SVector};

use crate::scalar::Real;

/// Column `j` of `m` as a slice.
#[inline(always)]
pub(crate) fn col<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, j: usize) -> &[T] {
    &m.as_slice()[j * R..(j + 1) * R]
}

/// Column `j` of `m` as a mutable slice.
#[inline(always)]
pub(crate) fn col_mut<T: Real, const R: usize, const C: usize>(
    m: &mut SMatrix<T, R, C>,
    j: usize,
) -> &mut [T] {
    &mut m.as_mut_slice()[j * R..(j + 1) * R]
}

/// `a · b`.
#[inline(always)]
pub(crate) fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let mut s = T::zero();
    for (x, y) in a.iter().zip(b) {
        s += *x * *y;
    }
    s
}

/// `y += a x`.
#[inline(always)]
pub(crate) fn axpy<T: Real>(y: &mut [T], a: T, x: &[T]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * *x;
    }
}

/// `Σᵢ kᵢ xtᵢ` over the leading `m` columns of `xt` (`Xᵀ k` for rows stored as columns).
#[inline]
pub(crate) fn combine<T: Real, const N: usize, const M: usize>(
    xt: &SMatrix<T, N, M>,
    k: &[T; M],
    m: usize,
) -> SVector<T, N> {
    let mut z = SVector::<T, N>::zeros();
    for i in 0..m {
        axpy(z.as_mut_slice(), k[i], col(xt, i));
    }
    z
}

/// `(xtᵢ · z)ᵢ` for the leading `m` columns (`X z`).
#[inline]
pub(crate) fn dots<T: Real, const N: usize, const M: usize>(
    xt: &SMatrix<T, N, M>,
    z: &SVector<T, N>,
    m: usize,
) -> [T; M] {
    let mut out = [T::zero(); M];
    for i in 0..m {
        out[i] = dot(col(xt, i), z.as_slice());
    }
    out
}

/// The lower triangle of `X Xᵀ` (`m×m`) for the leading `m` columns of `xt = Xᵀ`, into `out`.
#[inline]
pub(crate) fn gram_rows_into<T: Real, const N: usize, const M: usize>(
    xt: &SMatrix<T, N, M>,
    m: usize,
    out: &mut SMatrix<T, N, N>,
) {
    for j in 0..m {
        for i in j..m {
            out[(i, j)] = dot(col(xt, i), col(xt, j));
        }
    }
}

/// The lower triangle of `XᵀX` (`d×d`) for the leading `m` columns of `xt = Xᵀ` (entries
/// beyond `d` zero), into `out`.
#[inline]
pub(crate) fn gram_cols_into<T: Real, const N: usize, const M: usize>(
    xt: &SMatrix<T, N, M>,
    m: usize,
    d: usize,
    out: &mut SMatrix<T, N, N>,
) {
    for j in 0..d {
        for v in &mut col_mut(out, j)[j..d] {
            *v = T::zero();
        }
    }
    for r in 0..m {
        let x = col(xt, r);
        for j in 0..d {
            axpy(&mut col_mut(out, j)[j..d], x[j], &x[j..d]);
        }
    }
}

/// Element-wise product of the leading `m` entries.
#[inline]
pub(crate) fn times<T: Real, const M: usize>(a: &[T; M], b: &[T; M], m: usize) -> [T; M] {
    let mut out = [T::zero(); M];
    for i in 0..m {
        out[i] = a[i] * b[i];
    }
    out
}
