//! The paper's form of the recursion (section 3.3-3.4).
//!
//! Scalar inequality rows, eq. (20) with the row pseudo-inverse of eq. (17):
//!
//! ```text
//! ĥ = h Q,   Ĝ^# = α ĥᵀ / (α²‖ĥ‖² + (1 - α) + p̄(α²‖ĥ‖²))
//! ρ ← ρ + Q Ĝ^# α (σ̇̄ - h ρ),   Q ← Q (I - Ĝ^# α ĥ)
//! ```
//!
//! Eq. (20) as printed writes `Gᵢ` rather than `Ĝᵢ = GᵢQᵢ₋₁` in the `Q` update; from the
//! second row on that lets lower levels disturb higher ones (`Gᵢ Qᵢ = Ĝᵢ - Gᵢ ≠ 0`), so we use
//! `Ĝᵢ`, as Casalino et al. (2012) and iCAT do. Equality levels, eq. (22), use the matrix form
//! of the same pseudo-inverse, `(αX)^# = Xᵀ f(XXᵀ)` with `f` from [`Spectral::Paper`].

use nalgebra::{SMatrix, SVector};

use super::state::Rows;
use super::{Solver, Step};
use crate::linalg::dense::{cols_times, gram_rows, rows_t_times};
use crate::linalg::spectral::{Factor, FactorInfo, Fail, Spectral};
use crate::scalar::Real;

impl<T: Real, const N: usize, const L: usize> Solver<T, N, L> {
    /// The active rows of a level, each its own priority, in order.
    pub(super) fn paper_rows<const M: usize>(
        &mut self,
        rows: &Rows<T, M, N>,
    ) -> Result<Step<T>, Fail> {
        let Self {
            params,
            state,
            saturation,
            ..
        } = self;
        let reg = params.reg;
        let mut info = FactorInfo::none();
        let mut sat = T::one();
        let tiny = T::EPSILON * T::EPSILON;
        for i in 0..rows.m {
            let a = rows.a[i];
            let h = SVector::<T, N>::from_fn(|c, _| rows.j[(i, c)]);
            let hq = if state.q_identity {
                h
            } else {
                state.q.tr_mul(&h)
            };
            let s = hq.norm_squared();
            if !s.finite() {
                return Err(Fail::Overflow);
            }
            if s > tiny * h.norm_squared() {
                info.rank += 1;
            }
            let p = reg.penalty(a * a * s);
            if p > T::zero() {
                info.regularized += 1;
                if p > info.max_penalty {
                    info.max_penalty = p;
                }
            }
            let g = hq * reg.paper(s, a);
            let qg = state.q_times(&g);
            let e = rows.x[i] - h.dot(&state.rho);
            let f = Self::add(state, saturation, qg * (a * e));
            if f < sat {
                sat = f;
            }
            state.q.ger(-a, &qg, &hq, T::one());
            state.q_identity = false;
        }
        Ok(Step {
            info,
            saturation: sat,
        })
    }

    /// An equality level with one activation `alpha` (eq. 22); `update_q` as in iCAT.
    pub(super) fn paper_equality<const M: usize>(
        &mut self,
        rows: &Rows<T, M, N>,
        alpha: T,
        update_q: bool,
    ) -> Result<Step<T>, Fail> {
        let m = rows.m;
        if m == 0 {
            return Ok(Step {
                info: FactorInfo::none(),
                saturation: T::one(),
            });
        }
        let Self {
            params,
            state,
            saturation,
            ..
        } = self;
        let x = state.project(rows);
        let mut e = state.residual(rows);
        for v in e.iter_mut().take(m) {
            *v *= alpha;
        }
        let s = gram_rows(&x, m);
        let mut fs = Factor::<T, M>::new();
        fs.compute(&s, m, Spectral::Paper(params.reg, alpha))?;
        let pinv_times = |u: &[T; M]| rows_t_times(&x, &fs.apply(u), m);
        let sat = if update_q {
            let mut gp = SMatrix::<T, N, M>::zeros();
            for col in 0..m {
                let mut unit = [T::zero(); M];
                unit[col] = T::one();
                gp.set_column(col, &pinv_times(&unit));
            }
            let c = state.q_times_cols(&gp, m);
            let sat = Self::add(state, saturation, cols_times(&c, &e, m));
            let ax = x * alpha;
            state.subtract(&c, &ax, m);
            sat
        } else {
            let dy = state.q_times(&pinv_times(&e));
            Self::add(state, saturation, dy)
        };
        Ok(Step {
            info: fs.info,
            saturation: sat,
        })
    }
}
