//! The recursion's state `(ρ, Q)` and the rows of the level being solved.

use nalgebra::{SMatrix, SVector};

use crate::scalar::Real;

/// The rows of a level that can influence the result: those with a non-zero activation and
/// a non-zero Jacobian row. Rows with activation 0 contribute nothing to any term of either
/// form (`XᵀA²` and `XᵀAX` vanish on them), so dropping them is exact.
pub(crate) struct Rows<T, const M: usize, const N: usize> {
    pub(crate) j: SMatrix<T, M, N>,
    pub(crate) a: [T; M],
    pub(crate) x: [T; M],
    pub(crate) m: usize,
}

impl<T: Real, const M: usize, const N: usize> Rows<T, M, N> {
    /// Gathers the rows whose activation `a[i]` is positive.
    pub(crate) fn gather(j: &SMatrix<T, M, N>, a: &SVector<T, M>, x: &SVector<T, M>) -> Self {
        let mut rows = Self {
            j: SMatrix::zeros(),
            a: [T::zero(); M],
            x: [T::zero(); M],
            m: 0,
        };
        for r in 0..M {
            if a[r] > T::zero() {
                let k = rows.m;
                for c in 0..N {
                    rows.j[(k, c)] = j[(r, c)];
                }
                rows.a[k] = a[r];
                rows.x[k] = x[r];
                rows.m += 1;
            }
        }
        rows
    }
}

impl<T: Real, const N: usize> Rows<T, N, N> {
    /// The rows `w_i e_iᵀ` of a least-priority level `min ‖diag(w) y‖²` (zero weights dropped).
    pub(crate) fn weights(w: &SVector<T, N>) -> Self {
        let mut rows = Self {
            j: SMatrix::zeros(),
            a: [T::zero(); N],
            x: [T::zero(); N],
            m: 0,
        };
        for i in 0..N {
            if w[i] != T::zero() {
                let k = rows.m;
                rows.j[(k, i)] = w[i];
                rows.a[k] = T::one();
                rows.m += 1;
            }
        }
        rows
    }
}

/// `ρ` (the velocity so far) and `Q` (what the levels above leave free), eq. (20).
pub(crate) struct State<T, const N: usize> {
    pub(crate) rho: SVector<T, N>,
    pub(crate) q: SMatrix<T, N, N>,
    /// `Q` is exactly the identity (no level has run yet): products with it are skipped.
    pub(crate) q_identity: bool,
}

impl<T: Real, const N: usize> State<T, N> {
    pub(crate) fn new() -> Self {
        Self {
            rho: SVector::zeros(),
            q: SMatrix::identity(),
            q_identity: true,
        }
    }

    pub(crate) fn reset(&mut self) {
        self.rho.fill(T::zero());
        self.q.fill_with_identity();
        self.q_identity = true;
    }

    /// `X = J Q` for the leading `m` rows.
    pub(crate) fn project<const M: usize>(&self, rows: &Rows<T, M, N>) -> SMatrix<T, M, N> {
        if self.q_identity {
            return rows.j;
        }
        let m = rows.m;
        let mut x = SMatrix::<T, M, N>::zeros();
        for c in 0..N {
            let qc = self.q.column(c);
            for k in 0..N {
                let f = qc[k];
                if f != T::zero() {
                    let jk = rows.j.column(k);
                    for i in 0..m {
                        x[(i, c)] += jk[i] * f;
                    }
                }
            }
        }
        x
    }

    /// `ẋ - J ρ` for the leading `m` rows.
    pub(crate) fn residual<const M: usize>(&self, rows: &Rows<T, M, N>) -> [T; M] {
        let jr = crate::linalg::dense::rows_times(&rows.j, &self.rho, rows.m);
        let mut e = rows.x;
        for i in 0..rows.m {
            e[i] -= jr[i];
        }
        e
    }

    /// `Q v`.
    pub(crate) fn q_times(&self, v: &SVector<T, N>) -> SVector<T, N> {
        if self.q_identity { *v } else { self.q * v }
    }

    /// `Q C` for the leading `m` columns of `c`.
    pub(crate) fn q_times_cols<const M: usize>(
        &self,
        c: &SMatrix<T, N, M>,
        m: usize,
    ) -> SMatrix<T, N, M> {
        if self.q_identity {
            return *c;
        }
        let mut out = SMatrix::<T, N, M>::zeros();
        for j in 0..m {
            let cj = c.column(j);
            let mut oj = out.column_mut(j);
            for k in 0..N {
                oj.axpy(cj[k], &self.q.column(k), T::one());
            }
        }
        out
    }

    /// `Q ← Q - C X` for the leading `m` columns of `c` and rows of `x`.
    pub(crate) fn subtract<const M: usize>(
        &mut self,
        c: &SMatrix<T, N, M>,
        x: &SMatrix<T, M, N>,
        m: usize,
    ) {
        for col in 0..N {
            let mut qc = self.q.column_mut(col);
            for i in 0..m {
                let f = x[(i, col)];
                if f != T::zero() {
                    qc.axpy(-f, &c.column(i), T::one());
                }
            }
        }
        self.q_identity = false;
    }
}
