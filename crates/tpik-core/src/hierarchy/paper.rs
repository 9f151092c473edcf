//! The paper's form of the recursion (section 3.3-3.4), in the coordinates of `Z`.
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

use nalgebra::SVector;

use super::state::noise;
use super::{Solver, Step};
use crate::linalg::dense::{axpy, col, col_mut, dot};
use crate::linalg::spectral::{FactorInfo, Fail, Spectral};
use crate::scalar::Real;

impl<T: Real, const N: usize, const L: usize, const R: usize> Solver<T, N, L, R> {
    /// The active rows of a level, each its own priority, in order.
    pub(super) fn paper_rows(&mut self) -> Result<Step<T>, Fail> {
        let Self {
            params,
            state,
            saturation,
            work,
            ..
        } = self;
        let (rows, lv) = (&*work, &*work);
        let reg = params.reg;
        let mut info = FactorInfo::none();
        let mut sat = T::one();
        for i in 0..lv.m {
            let a = lv.a[i];
            // ĥ = h Q, with Q as the rows before this one left it
            let hq = state.project_row(col(&lv.jc, i));
            let s = hq.norm_squared();
            if !s.finite() {
                return Err(Fail::Overflow);
            }
            let h = col(&rows.jt, i);
            if s > noise(dot(h, h)) {
                info.rank += 1;
            }
            let p = reg.penalty(a * a * s);
            if p > T::zero() {
                info.regularized += 1;
                if p > info.max_penalty {
                    info.max_penalty = p;
                }
            }
            let cg = state.i_minus_k(&(hq * reg.paper(s, a)));
            let e = rows.x[i] - dot(h, state.rho.as_slice());
            let f = Self::add(state, saturation, state.expand(&(cg * (a * e))));
            if f < sat {
                sat = f;
            }
            // Q ← Q (I - Ĝ^# α ĥ)  ⇔  K ← K + (I - K) Ĝ^# (α ĥ)
            state.rank_one(&cg, &(hq * a));
        }
        Ok(Step {
            info,
            saturation: sat,
        })
    }

    /// An equality level with one activation `alpha` (eq. 22); `update_q` as in iCAT.
    pub(super) fn paper_equality(&mut self, alpha: T, update_q: bool) -> Result<Step<T>, Fail> {
        let m = self.work.m;
        if m == 0 {
            return Ok(Step {
                info: FactorInfo::none(),
                saturation: T::one(),
            });
        }
        let Self {
            params,
            state,
            scratch,
            saturation,
            work,
            ..
        } = self;
        state.project(work);
        let mut e = work.e;
        for v in e.iter_mut().take(m) {
            *v *= alpha;
        }
        // (αX)^# = Xᵀ K(XXᵀ), K the spectral function of eq. (17)
        let d = state.d;
        let xt = &work.xt;
        scratch.rows.factor_rows(
            xt,
            m,
            d,
            Spectral::Paper(params.reg, alpha),
            work.noise_floor(false),
        )?;
        let pinv = &scratch.rows;
        let pinv_times = |u: &[T; R]| pinv.pinv(xt, m, d, u);
        let sat = if update_q {
            for c in 0..m {
                let mut unit = [T::zero(); R];
                unit[c] = T::one();
                col_mut(&mut work.xi, c).copy_from_slice(pinv_times(&unit).as_slice());
            }
            state.i_minus_k_cols(&work.xi, m, &mut work.c);
            let mut delta = SVector::<T, N>::zeros();
            for i in 0..m {
                axpy(delta.as_mut_slice(), e[i], col(&work.c, i));
            }
            let sat = Self::add(state, saturation, state.expand(&delta));
            // Q ← Q (I - (αX)^# αX): K += C̃ (α X̃)
            for i in 0..m {
                for v in col_mut(&mut work.bt, i).iter_mut().zip(col(&work.xt, i)) {
                    *v.0 = *v.1 * alpha;
                }
            }
            state.update(&work.c, &work.bt, m);
            sat
        } else {
            let delta = state.i_minus_k(&pinv_times(&e));
            Self::add(state, saturation, state.expand(&delta))
        };
        Ok(Step {
            info: scratch.rows.factor.info,
            saturation: sat,
        })
    }
}
