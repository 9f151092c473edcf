//! One iCAT level (REFERENCE §1.2), computed through its structure, in the coordinates of
//! `Z` (see [`super::state`]; `Q = I - Z K Zᵀ`, tildes mark coordinates):
//!
//! ```text
//! X̃ = J̃ (I - K),  B̃ = A^½ X̃,  S = B̃ B̃ᵀ (m×m)
//! X#I = P(XᵀAX) XᵀA² = Bᵀ g(S) A^{3/2}              (XᵀA²X + H = XᵀAX has rank ≤ m)
//! X#Q = P(XᵀAX + η(I-Q)ᵀ(I-Q)) XᵀA², with M̃ = B̃ᵀB̃ + η KᵀK   (= X#I while Q = I)
//! W = X X#Q,  ρ ← ρ + Q X#I W (ẋ - J ρ),  Q ← Q (I - X#I X)  ⇔  K ← K + (I - K) X̃#I X̃
//! ```
//!
//! `P`, `g` are the regularized spectral inverse of [`Spectral::Icat`]; each is a Cholesky
//! solve unless the bell is active, and only then an eigen-decomposition.

use nalgebra::SVector;

use super::{RowPinv, Scratch, Solver, Step};
use crate::linalg::dense::{axpy, col, col_mut, combine, dots, times};
use crate::linalg::spectral::{FactorInfo, Fail, Spectral};
use crate::scalar::Real;

impl<T: Real, const N: usize, const L: usize, const R: usize> Solver<T, N, L, R> {
    /// Applies the iCAT level in the workspace; `update_q` is false for the last level,
    /// whose `Q` nobody reads.
    pub(super) fn icat(&mut self, update_q: bool) -> Result<Step<T>, Fail> {
        let m = self.work.m;
        if m == 0 {
            return Ok(Step {
                info: FactorInfo::none(),
                saturation: T::one(),
            });
        }
        // the hints follow the levels with rows, so that a skipped level shifts nothing
        let (level, pass) = (self.filled, self.pass);
        self.filled += 1;
        let Self {
            params,
            state,
            scratch,
            saturation,
            work,
            hints,
            ..
        } = self;
        let mut no_hint = false;
        let hint = hints[pass].get_mut(level).unwrap_or(&mut no_hint);
        let spectral = Spectral::Icat(params.reg);
        let d = state.d;
        state.project(work);
        let mut sa = [T::zero(); R];
        let mut a32 = [T::zero(); R];
        let mut a2 = [T::zero(); R];
        for i in 0..m {
            let a = work.a[i];
            sa[i] = a.sqrt();
            a32[i] = a * sa[i];
            a2[i] = a * a;
        }
        for i in 0..m {
            let b = col_mut(&mut work.bt, i);
            b.copy_from_slice(col(&work.xt, i));
            for v in b {
                *v *= sa[i];
            }
        }
        let (xt, bt) = (&work.xt, &work.bt);
        // X̃#I u = B̃ᵀ g(B̃B̃ᵀ) (a^{3/2} ⊙ u), from one factorization of size min(m, d)
        scratch
            .rows
            .factor_rows(bt, m, d, spectral, work.noise_floor(true))?;
        let mut info = scratch.rows.factor.info;
        let Scratch {
            mat,
            factor,
            once,
            rows: RowPinv { gram, factor: rows },
        } = scratch;
        // the Gram matrix is factored: its buffer is the spare of P(M̃)'s one product
        let rows = &*rows;
        let xi_times = |u: &[T; R]| RowPinv::pinv_with(rows, bt, m, d, &times(&a32, u, m));

        // W e = X X#Q e
        let we = if work.first {
            dots(xt, &xi_times(&work.e), m)
        } else {
            if let Some(c) = work.identity {
                // B̃ᵀB̃ = c²(I-K)ᵀ(I-K) = c²(I - K - Kᵀ + KᵀK)
                let c2 = c * c;
                state.normal(c2, c2 + params.eta, mat);
            } else {
                state.normal(T::zero(), params.eta, mat);
                for r in 0..m {
                    let b = col(bt, r);
                    for j in 0..d {
                        axpy(&mut col_mut(mat, j)[j..d], b[j], &b[j..d]);
                    }
                }
            }
            let v = combine(xt, &times(&a2, &work.e, m), m).into();
            // P(M̃) is applied to this one vector: no eigenvectors needed
            let z = factor.compute_apply(mat, d, spectral, T::zero(), &v, (once, gram, hint))?;
            info.merge(&factor.info);
            dots(xt, &SVector::from(z), m)
        };

        let sat = if update_q {
            // X̃#I column by column; C̃ = (I - K) X̃#I
            for c in 0..m {
                let mut unit = [T::zero(); R];
                unit[c] = T::one();
                col_mut(&mut work.xi, c).copy_from_slice(xi_times(&unit).as_slice());
            }
            let c = if work.first {
                &work.xi
            } else {
                state.i_minus_k_cols(&work.xi, m, &mut work.c);
                &work.c
            };
            let mut delta = SVector::<T, N>::zeros();
            for i in 0..m {
                axpy(delta.as_mut_slice(), we[i], col(c, i));
            }
            let sat = Self::add(state, saturation, state.expand(&delta));
            state.update(c, &work.xt, m);
            sat
        } else {
            let delta = xi_times(&we);
            let delta = if work.first {
                delta
            } else {
                state.i_minus_k(&delta)
            };
            Self::add(state, saturation, state.expand(&delta))
        };
        Ok(Step {
            info,
            saturation: sat,
        })
    }
}
