//! One iCAT level (REFERENCE §1.2), computed through its structure:
//!
//! ```text
//! X = J Q,  B = A^½ X,  S = B Bᵀ (m×m)
//! X#I = P(XᵀAX) XᵀA² = Bᵀ g(S) A^{3/2}         (XᵀA²X + H = XᵀAX has rank ≤ m)
//! X#Q = P(XᵀAX + η(I-Q)ᵀ(I-Q)) XᵀA²            (= X#I while Q = I)
//! W = X X#Q,  ρ ← ρ + Q X#I W (ẋ - J ρ),  Q ← Q (I - X#I X)
//! ```
//!
//! `P`, `g` are the regularized spectral inverse of [`Spectral::Icat`]; each is a Cholesky
//! solve unless the bell is active, and only then an eigen-decomposition.

use nalgebra::{SMatrix, SVector};

use super::state::Rows;
use super::{Solver, Step};
use crate::linalg::dense::{cols_times, gram_rows, rows_t_times, rows_times, times};
use crate::linalg::spectral::{Factor, Fail, Spectral};
use crate::scalar::Real;

impl<T: Real, const N: usize, const L: usize> Solver<T, N, L> {
    /// Applies one iCAT level; `update_q` is false for the last level, whose `Q` nobody reads.
    pub(super) fn icat<const M: usize>(
        &mut self,
        rows: &Rows<T, M, N>,
        update_q: bool,
    ) -> Result<Step<T>, Fail> {
        let m = rows.m;
        if m == 0 {
            return Ok(Step {
                info: crate::linalg::spectral::FactorInfo::none(),
                saturation: T::one(),
            });
        }
        let Self {
            params,
            state,
            scratch,
            saturation,
            ..
        } = self;
        let spectral = Spectral::Icat(params.reg);
        let x = state.project(rows);
        let e = state.residual(rows);
        let mut sa = [T::zero(); M];
        let mut a32 = [T::zero(); M];
        let mut a2 = [T::zero(); M];
        for i in 0..m {
            let a = rows.a[i];
            sa[i] = a.sqrt();
            a32[i] = a * sa[i];
            a2[i] = a * a;
        }
        let mut b = x;
        for c in 0..N {
            for i in 0..m {
                b[(i, c)] *= sa[i];
            }
        }
        let s = gram_rows(&b, m);
        let mut fs = Factor::<T, M>::new();
        fs.compute(&s, m, spectral)?;
        let mut info = fs.info;

        // X#I u = Bᵀ g(S) (a^{3/2} ⊙ u)
        let xi_times = |u: &[T; M]| rows_t_times(&b, &fs.apply(&times(&a32, u, m)), m);

        // W e = X X#Q e
        let we = if state.q_identity {
            rows_times(&x, &xi_times(&e), m)
        } else {
            normal_matrix(&mut scratch.mat, &b, m, &state.q, params.eta);
            scratch.factor.compute(&scratch.mat, N, spectral)?;
            info.merge(&scratch.factor.info);
            let v = rows_t_times(&x, &times(&a2, &e, m), m);
            let z = scratch.factor.apply(&v.into());
            rows_times(&x, &SVector::from(z), m)
        };

        let sat = if update_q {
            // X#I = Bᵀ g(S) A^{3/2}, column by column; C = Q X#I
            let mut xi = SMatrix::<T, N, M>::zeros();
            for col in 0..m {
                let mut unit = [T::zero(); M];
                unit[col] = T::one();
                xi.set_column(col, &xi_times(&unit));
            }
            let c = state.q_times_cols(&xi, m);
            let dy = cols_times(&c, &we, m);
            let sat = Self::add(state, saturation, dy);
            state.subtract(&c, &x, m);
            sat
        } else {
            let dy = state.q_times(&xi_times(&we));
            Self::add(state, saturation, dy)
        };
        Ok(Step {
            info,
            saturation: sat,
        })
    }
}

/// The lower triangle of `BᵀB + η(I-Q)ᵀ(I-Q)`, with
/// `((I-Q)ᵀ(I-Q))ᵢⱼ = δᵢⱼ - Qⱼᵢ - Qᵢⱼ + qᵢ·qⱼ` from the columns `qᵢ` of `Q`.
fn normal_matrix<T: Real, const M: usize, const N: usize>(
    out: &mut SMatrix<T, N, N>,
    b: &SMatrix<T, M, N>,
    m: usize,
    q: &SMatrix<T, N, N>,
    eta: T,
) {
    for j in 0..N {
        let qj = q.column(j);
        let bj = b.column(j);
        for i in j..N {
            let qi = q.column(i);
            let bi = b.column(i);
            let mut bb = T::zero();
            for r in 0..m {
                bb += bi[r] * bj[r];
            }
            let mut r = qi.dot(&qj) - q[(j, i)] - q[(i, j)];
            if i == j {
                r += T::one();
            }
            out[(i, j)] = bb + eta * r;
        }
    }
}
