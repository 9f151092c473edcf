//! The recursion's state `(ρ, Q)` and the rows of the level being solved.
//!
//! `Q` is never formed. Every level changes `Q` only on the span of the rows it constrains,
//! so `Q = I - Z K Zᵀ` with `Z` (`N×d`) an orthonormal basis of the directions the levels so
//! far constrain and `K` a `d×d` matrix: the recursion runs in those `d ≤ N` coordinates,
//! which is exact (every term of eq. 20 and of iCAT lives in `span(Z)`) and cheap while few
//! directions are constrained.

use nalgebra::{SMatrix, SVector};

use crate::linalg::dense::{axpy, col, col_mut, dot};
use crate::linalg::spectral::Fail;
use crate::scalar::Real;

/// Relative residual, in units of the scalar's epsilon, below which a row adds no new
/// direction to `Z` (rounding level: a row in `span(Z)` leaves a few epsilons after two
/// Gram-Schmidt passes; 64ε is 1.4e-14 in f64).
const NEW_DIRECTION: f64 = 64.0;

/// The rows of a level that can influence the result: those with a non-zero activation.
/// Rows with activation 0 contribute nothing to any term of either form (`XᵀA²` and `XᵀAX`
/// vanish on them), so dropping them is exact. Rows are stored as the columns of `jt`.
pub(crate) struct Rows<T, const M: usize, const N: usize> {
    pub(crate) jt: SMatrix<T, N, M>,
    pub(crate) a: [T; M],
    pub(crate) x: [T; M],
    pub(crate) m: usize,
}

impl<T: Real, const M: usize, const N: usize> Rows<T, M, N> {
    /// Gathers the rows whose activation `a[i]` is positive.
    pub(crate) fn gather(j: &SMatrix<T, M, N>, a: &SVector<T, M>, x: &SVector<T, M>) -> Self {
        let mut rows = Self {
            jt: SMatrix::zeros(),
            a: [T::zero(); M],
            x: [T::zero(); M],
            m: 0,
        };
        for r in 0..M {
            if a[r] > T::zero() {
                let k = rows.m;
                let dst = col_mut(&mut rows.jt, k);
                for (c, d) in dst.iter_mut().enumerate() {
                    *d = j[(r, c)];
                }
                rows.a[k] = a[r];
                rows.x[k] = x[r];
                rows.m += 1;
            }
        }
        rows
    }
}

impl<T: Real, const M: usize, const N: usize> Rows<T, M, N> {
    /// Gathers the active rows of a run-time level (every row at `alpha` when given).
    pub(crate) fn from_level(level: &super::LevelRows<T, N, M>, alpha: Option<T>) -> Self {
        let mut rows = Self {
            jt: SMatrix::zeros(),
            a: [T::zero(); M],
            x: [T::zero(); M],
            m: 0,
        };
        for r in 0..level.len {
            let a = alpha.unwrap_or(level.a[r]);
            if a > T::zero() {
                let k = rows.m;
                col_mut(&mut rows.jt, k).copy_from_slice(col(&level.jt, r));
                rows.a[k] = a;
                rows.x[k] = level.x[r];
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
            jt: SMatrix::zeros(),
            a: [T::zero(); N],
            x: [T::zero(); N],
            m: 0,
        };
        for i in 0..N {
            if w[i] != T::zero() {
                let k = rows.m;
                rows.jt[(i, k)] = w[i];
                rows.a[k] = T::one();
                rows.m += 1;
            }
        }
        rows
    }
}

/// A level in the coordinates of `Z`: `jc` holds `Zᵀ jᵢᵀ` (column `i` for row `i`), `e` the
/// residual `ẋ - Jρ`, and `first` tells that no direction was constrained before it
/// (`Q = I`, so iCAT's `X#Q = X#I`).
pub(crate) struct Coords<T, const M: usize, const N: usize> {
    pub(crate) jc: SMatrix<T, N, M>,
    pub(crate) a: [T; M],
    pub(crate) e: [T; M],
    pub(crate) m: usize,
    pub(crate) first: bool,
    /// `Some(c)` when `J̃ = c·I_d` (the uniform least-priority level, activations 1).
    pub(crate) identity: Option<T>,
}

/// `ρ` (the velocity so far) and `Q = I - Z K Zᵀ` (what the levels above leave free), eq. (20).
///
/// `K` is zero outside its leading `d×d` block and coordinate vectors are zero beyond `d`, so
/// every vector operation runs over the full, compile-time length `N`.
pub(crate) struct State<T, const N: usize> {
    pub(crate) rho: SVector<T, N>,
    /// Orthonormal columns `0..d`.
    z: SMatrix<T, N, N>,
    /// Leading `d×d` block used.
    k: SMatrix<T, N, N>,
    pub(crate) d: usize,
}

impl<T: Real, const N: usize> State<T, N> {
    pub(crate) fn new() -> Self {
        Self {
            rho: SVector::zeros(),
            z: SMatrix::zeros(),
            k: SMatrix::zeros(),
            d: 0,
        }
    }

    pub(crate) fn reset(&mut self) {
        self.rho.fill(T::zero());
        self.k.fill(T::zero());
        self.d = 0;
    }

    /// The coordinates of `v` in `Z`, after adding to `Z` the direction of `v` outside it
    /// (classical Gram-Schmidt, reorthogonalized when needed). `K`'s new row and column are
    /// zero (it is zero outside its `d×d` block), since `Q` is the identity on the new
    /// direction.
    fn extend(&mut self, v: &[T]) -> Result<[T; N], Fail> {
        let d = self.d;
        let nv = dot(v, v).sqrt();
        if !nv.finite() {
            return Err(Fail::Overflow);
        }
        let mut c = [T::zero(); N];
        let mut r = [T::zero(); N];
        r.copy_from_slice(v);
        let mut nr = nv;
        if d > 0 {
            self.orthogonalize(&mut r, &mut c);
            nr = dot(&r, &r).sqrt();
            // a second pass only when the first cancelled much ("twice is enough")
            if nr < nv * T::lit(core::f64::consts::FRAC_1_SQRT_2) {
                self.orthogonalize(&mut r, &mut c);
                nr = dot(&r, &r).sqrt();
            }
        }
        if d < N && nr > T::lit(NEW_DIRECTION) * T::EPSILON * nv {
            let inv = T::one() / nr;
            for (zi, ri) in col_mut(&mut self.z, d).iter_mut().zip(&r) {
                *zi = *ri * inv;
            }
            c[d] = nr;
            self.d = d + 1;
        }
        Ok(c)
    }

    /// One classical Gram-Schmidt pass of `r` against `Z`, its coefficients added to `c`.
    fn orthogonalize(&self, r: &mut [T; N], c: &mut [T; N]) {
        for (i, ci) in c.iter_mut().enumerate().take(self.d) {
            let p = dot(col(&self.z, i), r);
            *ci += p;
            axpy(r, -p, col(&self.z, i));
        }
    }

    /// The level's rows in coordinates, `Z` extended to cover them.
    pub(crate) fn coords<const M: usize>(
        &mut self,
        rows: &Rows<T, M, N>,
    ) -> Result<Coords<T, M, N>, Fail> {
        let first = self.d == 0;
        let mut jc = SMatrix::<T, N, M>::zeros();
        for i in 0..rows.m {
            let c = self.extend(col(&rows.jt, i))?;
            col_mut(&mut jc, i).copy_from_slice(&c);
        }
        let mut e = rows.x;
        for (i, ei) in e.iter_mut().enumerate().take(rows.m) {
            *ei -= dot(col(&rows.jt, i), self.rho.as_slice());
        }
        Ok(Coords {
            jc,
            a: rows.a,
            e,
            m: rows.m,
            first,
            identity: None,
        })
    }

    /// The least-priority level `J = c·I` in coordinates: its rows outside `span(Z)` see
    /// `Q = I` and a zero residual (`ρ ∈ span(Z)`), so they contribute nothing; inside, it is
    /// `J̃ = c·I_d` with residual `-c Zᵀρ`.
    pub(crate) fn identity_coords(&self, c: T) -> Coords<T, N, N> {
        let d = self.d;
        let mut jc = SMatrix::<T, N, N>::zeros();
        let mut e = [T::zero(); N];
        for (i, ei) in e.iter_mut().enumerate().take(d) {
            jc[(i, i)] = c;
            *ei = -c * dot(col(&self.z, i), self.rho.as_slice());
        }
        Coords {
            jc,
            a: [T::one(); N],
            e,
            m: d,
            first: false,
            identity: Some(c),
        }
    }

    /// `X̃ = J̃ (I - K)`: the rows of `X = JQ` in coordinates (`x̃ᵢ = cᵢ - Kᵀcᵢ`).
    pub(crate) fn project<const M: usize>(&self, lv: &Coords<T, M, N>) -> SMatrix<T, N, M> {
        if lv.first {
            return lv.jc;
        }
        if let Some(c) = lv.identity {
            // x̃ᵢ = c (eᵢ - Kᵀeᵢ): the rows of c (I - K)
            let mut xt = SMatrix::<T, N, M>::zeros();
            for i in 0..self.d {
                for a in 0..self.d {
                    xt[(a, i)] = -c * self.k[(i, a)];
                }
                xt[(i, i)] += c;
            }
            return xt;
        }
        let mut xt = lv.jc;
        for i in 0..lv.m {
            let c = col(&lv.jc, i);
            let x = col_mut(&mut xt, i);
            for (a, xa) in x.iter_mut().enumerate().take(self.d) {
                *xa -= dot(col(&self.k, a), c);
            }
        }
        xt
    }

    /// `c - Kᵀc`: one row of `X = JQ` in coordinates.
    pub(crate) fn project_row(&self, c: &[T]) -> SVector<T, N> {
        let mut x = SVector::<T, N>::from_column_slice(c);
        for a in 0..self.d {
            x[a] -= dot(col(&self.k, a), c);
        }
        x
    }

    /// `K ← K + u vᵀ` in coordinates.
    pub(crate) fn rank_one(&mut self, u: &SVector<T, N>, v: &SVector<T, N>) {
        for j in 0..self.d {
            axpy(col_mut(&mut self.k, j), v[j], u.as_slice());
        }
    }

    /// `(I - K) v` in coordinates.
    pub(crate) fn i_minus_k(&self, v: &SVector<T, N>) -> SVector<T, N> {
        let mut out = *v;
        for b in 0..self.d {
            axpy(out.as_mut_slice(), -v[b], col(&self.k, b));
        }
        out
    }

    /// `(I - K) C` for the leading `m` columns of `c`.
    pub(crate) fn i_minus_k_cols<const M: usize>(
        &self,
        c: &SMatrix<T, N, M>,
        m: usize,
    ) -> SMatrix<T, N, M> {
        let mut out = *c;
        for j in 0..m {
            let v = self.i_minus_k(&c.column(j).into_owned());
            out.set_column(j, &v);
        }
        out
    }

    /// The lower triangle of `u (I - K - Kᵀ) + w KᵀK` (`d×d`) into `out`: `η KᵀK` is
    /// `η (I-Q)ᵀ(I-Q)` in coordinates, `(I-K)ᵀ(I-K)` is `QᵀQ`.
    pub(crate) fn normal(&self, u: T, w: T, out: &mut SMatrix<T, N, N>) {
        let d = self.d;
        for b in 0..d {
            for a in b..d {
                let mut x = w * dot(col(&self.k, a), col(&self.k, b));
                if u != T::zero() {
                    x -= u * (self.k[(a, b)] + self.k[(b, a)]);
                    if a == b {
                        x += u;
                    }
                }
                out[(a, b)] = x;
            }
        }
    }

    /// `K ← K + C X̃` (`c`: `d×m`, `xt = X̃ᵀ`: `d×m`), i.e. `Q ← Q (I - X# X)` when
    /// `c = (I - K) X#`.
    pub(crate) fn update<const M: usize>(
        &mut self,
        c: &SMatrix<T, N, M>,
        xt: &SMatrix<T, N, M>,
        m: usize,
    ) {
        for j in 0..self.d {
            let kj = col_mut(&mut self.k, j);
            for i in 0..m {
                axpy(kj, xt[(j, i)], col(c, i));
            }
        }
    }

    /// `ρ ← ρ + Z δ`: the velocity increment of a level from its coordinates.
    pub(crate) fn expand(&self, delta: &SVector<T, N>) -> SVector<T, N> {
        let mut dy = SVector::<T, N>::zeros();
        for i in 0..self.d {
            axpy(dy.as_mut_slice(), delta[i], col(&self.z, i));
        }
        dy
    }
}
