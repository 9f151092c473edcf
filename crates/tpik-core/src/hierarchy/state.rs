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

/// The rounding noise of a squared norm: `(64ε)² · squared_norm` ([`NEW_DIRECTION`]).
pub(crate) fn noise<T: Real>(squared_norm: T) -> T {
    let eps = T::lit(NEW_DIRECTION) * T::EPSILON;
    eps * eps * squared_norm
}

/// The solver's preallocated workspace for one level (capacity `R` rows, nothing zeroed per
/// call: only the leading `m` columns are written and read).
///
/// `jt`, `a`, `x`: the level's rows that can influence the result, those with a non-zero
/// activation (rows with activation 0 contribute nothing to any term of either form: `XᵀA²`
/// and `XᵀAX` vanish on them, so dropping them is exact), stored as columns.
/// `jc`, `e`: the same rows in the coordinates of `Z` (`Zᵀ jᵢᵀ`, after `Z` is extended to
/// cover them) and their residuals `ẋ - Jρ`; `first` tells that no direction was constrained
/// before the level (`Q = I`, so iCAT's `X#Q = X#I`); `identity` is `Some(c)` for the uniform
/// least-priority level `J̃ = c·I_d`. `xt`, `bt`, `xi`, `c`: products of the level.
#[derive(Debug)]
pub(crate) struct Work<T, const N: usize, const R: usize> {
    pub(crate) jt: SMatrix<T, N, R>,
    pub(crate) a: [T; R],
    pub(crate) x: [T; R],
    pub(crate) m: usize,
    pub(crate) jc: SMatrix<T, N, R>,
    pub(crate) e: [T; R],
    pub(crate) first: bool,
    pub(crate) identity: Option<T>,
    pub(crate) xt: SMatrix<T, N, R>,
    pub(crate) bt: SMatrix<T, N, R>,
    pub(crate) xi: SMatrix<T, N, R>,
    pub(crate) c: SMatrix<T, N, R>,
}

impl<T: Real, const N: usize, const R: usize> Work<T, N, R> {
    pub(crate) fn new() -> Self {
        Self {
            jt: SMatrix::zeros(),
            a: [T::zero(); R],
            x: [T::zero(); R],
            m: 0,
            jc: SMatrix::zeros(),
            e: [T::zero(); R],
            first: true,
            identity: None,
            xt: SMatrix::zeros(),
            bt: SMatrix::zeros(),
            xi: SMatrix::zeros(),
            c: SMatrix::zeros(),
        }
    }

    /// [`new`](Self::new) written field by field at `p` (no workspace-sized temporary).
    ///
    /// # Safety
    /// `p` must be valid for writes and aligned; every field is written, nothing is read.
    pub(crate) unsafe fn init_at(p: *mut Self) {
        use core::ptr::addr_of_mut;
        // a field added to `Work` and not written below stops this from compiling
        let _every_field = |w: &Self| {
            let Self {
                jt: _,
                a: _,
                x: _,
                m: _,
                jc: _,
                e: _,
                first: _,
                identity: _,
                xt: _,
                bt: _,
                xi: _,
                c: _,
            } = w;
        };
        // SAFETY: the caller's guarantee; each field is written once, none is read.
        unsafe {
            addr_of_mut!((*p).jt).write(SMatrix::zeros());
            addr_of_mut!((*p).a).write([T::zero(); R]);
            addr_of_mut!((*p).x).write([T::zero(); R]);
            addr_of_mut!((*p).m).write(0);
            addr_of_mut!((*p).jc).write(SMatrix::zeros());
            addr_of_mut!((*p).e).write([T::zero(); R]);
            addr_of_mut!((*p).first).write(true);
            addr_of_mut!((*p).identity).write(None);
            addr_of_mut!((*p).xt).write(SMatrix::zeros());
            addr_of_mut!((*p).bt).write(SMatrix::zeros());
            addr_of_mut!((*p).xi).write(SMatrix::zeros());
            addr_of_mut!((*p).c).write(SMatrix::zeros());
        }
    }

    fn push(&mut self, row: impl Fn(usize) -> T, a: T, x: T) -> Result<(), Fail> {
        if self.m >= R {
            return Err(Fail::Capacity);
        }
        for (c, d) in col_mut(&mut self.jt, self.m).iter_mut().enumerate() {
            *d = row(c);
        }
        self.a[self.m] = a;
        self.x[self.m] = x;
        self.m += 1;
        Ok(())
    }

    /// Gathers the rows of a typed level whose activation is positive.
    pub(crate) fn gather<const M: usize>(
        &mut self,
        j: &SMatrix<T, M, N>,
        a: &SVector<T, M>,
        x: &SVector<T, M>,
    ) -> Result<(), Fail> {
        self.m = 0;
        for r in 0..M {
            if a[r] > T::zero() {
                self.push(|c| j[(r, c)], a[r], x[r])?;
            }
        }
        Ok(())
    }

    /// Gathers the active rows of a run-time level (every row at `alpha` when given).
    pub(crate) fn gather_level<const R2: usize>(
        &mut self,
        level: &super::LevelRows<T, N, R2>,
        alpha: Option<T>,
    ) -> Result<(), Fail> {
        self.m = 0;
        for r in 0..level.len {
            let a = alpha.unwrap_or(level.a[r]);
            if a > T::zero() {
                self.push(|c| level.jt[(c, r)], a, level.x[r])?;
            }
        }
        Ok(())
    }

    /// The rounding [`noise`] of the largest squared norm of the level's rows in coordinates
    /// before the projection by `Q` (times the activation when `weighted`, as iCAT's
    /// `B̃ = A^½ X̃`): projected directions below it add no rank.
    pub(crate) fn noise_floor(&self, weighted: bool) -> T {
        let mut s = T::zero();
        for i in 0..self.m {
            let c = col(&self.jc, i);
            let n = dot(c, c) * if weighted { self.a[i] } else { T::one() };
            if n > s {
                s = n;
            }
        }
        noise(s)
    }

    /// The rows `w_i e_iᵀ` of a least-priority level `min ‖diag(w) y‖²` (zero weights dropped).
    pub(crate) fn gather_weights(&mut self, w: &SVector<T, N>) -> Result<(), Fail> {
        self.m = 0;
        for i in 0..N {
            if w[i] != T::zero() {
                self.push(
                    |c| if c == i { w[i] } else { T::zero() },
                    T::one(),
                    T::zero(),
                )?;
            }
        }
        Ok(())
    }
}

/// `ρ` (the velocity so far) and `Q = I - Z K Zᵀ` (what the levels above leave free), eq. (20).
///
/// `K` is zero outside its leading `d×d` block and coordinate vectors are zero beyond `d`, so
/// every vector operation runs over the full, compile-time length `N`.
#[derive(Debug)]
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
    pub(crate) fn coords<const R: usize>(&mut self, w: &mut Work<T, N, R>) -> Result<(), Fail> {
        w.first = self.d == 0;
        w.identity = None;
        for i in 0..w.m {
            let c = self.extend(col(&w.jt, i))?;
            col_mut(&mut w.jc, i).copy_from_slice(&c);
            w.e[i] = w.x[i] - dot(col(&w.jt, i), self.rho.as_slice());
        }
        Ok(())
    }

    /// The least-priority level `J = c·I` in coordinates: its rows outside `span(Z)` see
    /// `Q = I` and a zero residual (`ρ ∈ span(Z)`), so they contribute nothing; inside, it is
    /// `J̃ = c·I_d` with residual `-c Zᵀρ` (needs `R ≥ N`).
    pub(crate) fn identity_coords<const R: usize>(&self, c: T, w: &mut Work<T, N, R>) {
        let d = self.d;
        for i in 0..d {
            let jci = col_mut(&mut w.jc, i);
            jci.fill(T::zero());
            jci[i] = c;
            w.e[i] = -c * dot(col(&self.z, i), self.rho.as_slice());
            w.a[i] = T::one();
        }
        w.m = d;
        w.first = false;
        w.identity = Some(c);
    }

    /// `X̃ = J̃ (I - K)` into `w.xt`: the rows of `X = JQ` in coordinates (`x̃ᵢ = cᵢ - Kᵀcᵢ`).
    pub(crate) fn project<const R: usize>(&self, w: &mut Work<T, N, R>) {
        let d = self.d;
        for i in 0..w.m {
            let x = col_mut(&mut w.xt, i);
            x.copy_from_slice(col(&w.jc, i));
            if w.first {
                continue;
            }
            if let Some(c) = w.identity {
                // x̃ᵢ = c (eᵢ - Kᵀeᵢ): the rows of c (I - K)
                for (a, xa) in x.iter_mut().enumerate().take(d) {
                    *xa -= c * self.k[(i, a)];
                }
            } else {
                let jc = col(&w.jc, i);
                for (a, xa) in x.iter_mut().enumerate().take(d) {
                    *xa -= dot(col(&self.k, a), jc);
                }
            }
        }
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

    /// `dst ← (I - K) src` for the leading `m` columns.
    pub(crate) fn i_minus_k_cols<const R: usize>(
        &self,
        src: &SMatrix<T, N, R>,
        m: usize,
        dst: &mut SMatrix<T, N, R>,
    ) {
        for j in 0..m {
            let s = col(src, j);
            let out = col_mut(dst, j);
            out.copy_from_slice(s);
            for b in 0..self.d {
                axpy(out, -s[b], col(&self.k, b));
            }
        }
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

    /// `Q = I - Z K Zᵀ`, formed (`N×N`).
    pub(crate) fn projector(&self) -> SMatrix<T, N, N> {
        let d = self.d;
        let mut q = SMatrix::<T, N, N>::identity();
        for a in 0..d {
            for b in 0..d {
                let k = self.k[(a, b)];
                if k != T::zero() {
                    let (za, zb) = (col(&self.z, a), col(&self.z, b));
                    for c in 0..N {
                        axpy(col_mut(&mut q, c), -k * zb[c], za);
                    }
                }
            }
        }
        q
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Classical Gram-Schmidt against `Z`'s first column, `passes` times, written out: the
    /// coefficient and the residual's norm `extend` must give, bit for bit.
    fn by_hand(z: &[f64], v: &[f64; 4], passes: usize) -> (f64, f64, f64) {
        let mut r = *v;
        let mut c = 0.0;
        let mut last = 0.0;
        for _ in 0..passes {
            last = dot(z, &r);
            c += last;
            axpy(&mut r, -last, z);
        }
        (c, dot(&r, &r).sqrt(), last)
    }

    #[test]
    fn a_second_gram_schmidt_pass_runs_only_when_the_first_cancelled_much() {
        for (v, passes) in [
            // far from Z: the first pass keeps most of it (one pass)
            ([0.3, -0.7, 1.1, 0.2], 1),
            // almost along Z: the first pass cancels nearly all of it (two passes)
            ([1.0 + 3e-4, 2.0 - 1e-4, 3.0, 4.0 + 2e-4], 2),
        ] {
            let mut s = State::<f64, 4>::new();
            s.extend(&[1.0, 2.0, 3.0, 4.0]).unwrap();
            let z: [f64; 4] = core::array::from_fn(|i| s.z[(i, 0)]);
            let c = s.extend(&v).unwrap();
            let (c0, nr, _) = by_hand(&z, &v, passes);
            assert_eq!((c[0], c[1]), (c0, nr), "{v:?}");
            // the other count of passes gives other bits: the case tells them apart
            let (other, _, second) = by_hand(&z, &v, 3 - passes);
            assert_ne!(other, c0, "{v:?}");
            assert_ne!(second, 0.0, "{v:?}");
        }
    }
}
