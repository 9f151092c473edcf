//! Products of fixed-capacity matrices whose leading `m` rows (or columns) are in use.

use nalgebra::{SMatrix, SVector};

use crate::scalar::Real;

/// `Xᵀ k` for the leading `m` rows of `x`: `Σᵢ kᵢ xᵢ`.
#[inline]
pub(crate) fn rows_t_times<T: Real, const M: usize, const N: usize>(
    x: &SMatrix<T, M, N>,
    k: &[T; M],
    m: usize,
) -> SVector<T, N> {
    let mut z = SVector::<T, N>::zeros();
    for c in 0..N {
        let col = x.column(c);
        let mut s = T::zero();
        for i in 0..m {
            s += col[i] * k[i];
        }
        z[c] = s;
    }
    z
}

/// `X z` for the leading `m` rows of `x`.
#[inline]
pub(crate) fn rows_times<T: Real, const M: usize, const N: usize>(
    x: &SMatrix<T, M, N>,
    z: &SVector<T, N>,
    m: usize,
) -> [T; M] {
    let mut out = [T::zero(); M];
    for c in 0..N {
        let zc = z[c];
        let col = x.column(c);
        for i in 0..m {
            out[i] += col[i] * zc;
        }
    }
    out
}

/// `C v` for the leading `m` columns of `c`.
#[inline]
pub(crate) fn cols_times<T: Real, const N: usize, const M: usize>(
    c: &SMatrix<T, N, M>,
    v: &[T; M],
    m: usize,
) -> SVector<T, N> {
    let mut out = SVector::<T, N>::zeros();
    for j in 0..m {
        out.axpy(v[j], &c.column(j), T::one());
    }
    out
}

/// The lower triangle of `X Xᵀ` for the leading `m` rows of `x`.
#[inline]
pub(crate) fn gram_rows<T: Real, const M: usize, const N: usize>(
    x: &SMatrix<T, M, N>,
    m: usize,
) -> SMatrix<T, M, M> {
    let mut s = SMatrix::<T, M, M>::zeros();
    for c in 0..N {
        let col = x.column(c);
        for j in 0..m {
            let xj = col[j];
            for i in j..m {
                s[(i, j)] += col[i] * xj;
            }
        }
    }
    s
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
