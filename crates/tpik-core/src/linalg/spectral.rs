//! Spectral functions of small symmetric PSD matrices: the regularized pseudo-inverses of
//! iCAT and of the paper, applied without an eigen-decomposition whenever a Cholesky proves
//! that no regularization applies (REFERENCE §1.2, "Evaluating it fast").
//!
//! For a PSD `S` with pivoted Cholesky `PᵀSP = LLᵀ` of numerical rank `r`:
//! - if every non-zero eigenvalue is above the bell's support (a Cholesky of `S - t·I`, or of
//!   `G - t·I` with `G = LᵀL` when `r < k`, succeeds), `f(S)` is a plain or shifted inverse;
//! - otherwise `f` is applied to the eigenvalues of a bounded symmetric eigen-decomposition
//!   (Householder tridiagonalization and implicit QL).
//!
//! Directions in the exact null space (pivots at rounding level) are dropped, which is what
//! `f` does to them (`g(0) = 0` in iCAT) or is annihilated by the `Xᵀ` every caller applies
//! first (the paper's form).

use nalgebra::SMatrix;

use super::{cholesky, dense, eigen, jacobi};
use crate::regularization::{DROP, Regularization};
use crate::scalar::Real;

/// The spectral function a [`Factor`] applies.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Spectral<T> {
    /// iCAT's `g(s) = s/(s² + p(s))`, zero for `s <= 1e-8`.
    Icat(Regularization<T>),
    /// The paper's eq. (17): `α/(α²s + (1-α) + p̄(α²s))`.
    Paper(Regularization<T>, T),
}

impl<T: Real> Spectral<T> {
    #[inline]
    fn eval(&self, s: T) -> T {
        match *self {
            Spectral::Icat(reg) => reg.icat(s),
            Spectral::Paper(reg, alpha) => reg.paper(s, alpha),
        }
    }

    #[inline]
    fn penalty(&self, s: T) -> T {
        match *self {
            Spectral::Icat(reg) => {
                if s > T::lit(DROP) {
                    reg.penalty(s)
                } else {
                    T::zero()
                }
            }
            Spectral::Paper(reg, alpha) => reg.penalty(alpha * alpha * s),
        }
    }

    /// Eigenvalues strictly above this leave `f` unregularized.
    #[inline]
    fn fast_threshold(&self) -> T {
        match *self {
            Spectral::Icat(reg) => {
                let d = T::lit(DROP);
                if reg.threshold() > d {
                    reg.threshold()
                } else {
                    d
                }
            }
            Spectral::Paper(reg, alpha) => reg.threshold() / (alpha * alpha),
        }
    }

    /// The shift `1 - α` of the paper's form (zero for iCAT): unregularized, `f(S)` is
    /// `α(α²S + (1-α)I)⁻¹`.
    #[inline]
    fn alpha(&self) -> T {
        match *self {
            Spectral::Icat(_) => T::one(),
            Spectral::Paper(_, alpha) => alpha,
        }
    }
}

/// What a factorization found, for the per-level diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FactorInfo<T> {
    /// Numerical rank of the matrix.
    pub rank: usize,
    /// Number of eigen-directions where the bell penalty was non-zero.
    pub regularized: usize,
    /// The largest penalty applied.
    pub max_penalty: T,
    /// Whether the eigen-decomposition fallback ran.
    pub eigen: bool,
    /// Whether a Cholesky certificate that no eigenvalue is in the bell was tried (not for a
    /// zero or 1×1 matrix; [`Factor::compute_apply`] skips it for a matrix its caller
    /// remembers on the spectral path).
    pub certificate: bool,
}

impl<T: Real> FactorInfo<T> {
    pub(crate) fn none() -> Self {
        Self {
            rank: 0,
            regularized: 0,
            max_penalty: T::zero(),
            eigen: false,
            certificate: false,
        }
    }

    /// Merges the information of two factorizations of one level.
    pub(crate) fn merge(&mut self, other: &Self) {
        self.regularized += other.regularized;
        if other.max_penalty > self.max_penalty {
            self.max_penalty = other.max_penalty;
        }
        self.eigen |= other.eigen;
        self.certificate |= other.certificate;
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Zero,
    /// `f(S) = S⁻¹`, from `L⁻¹` of the pivoted factor.
    Inverse,
    /// `f(S) = L G⁻² Lᵀ` on the range of a rank-deficient `S`.
    Compressed,
    /// `f(S) = α (α²S + (1-α)I)⁻¹` (`S⁻¹` for iCAT).
    Shifted,
    /// `f(S) = V f(Λ) Vᵀ`.
    Eigen,
    /// `f(S) v` left to [`Factor::compute_apply`]'s one product.
    Deferred,
}

/// Why a factorization failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fail {
    Overflow,
    NotConverged,
    /// More active rows than the solver's workspace holds.
    Capacity,
}

/// A factorization of a `k×k` PSD matrix (`k <= K`) that applies `f(S)` to vectors.
#[derive(Debug)]
pub(crate) struct Factor<T, const K: usize> {
    k: usize,
    r: usize,
    mode: Mode,
    perm: [usize; K],
    /// pivoted Cholesky factor, or eigenvectors
    l: SMatrix<T, K, K>,
    /// Cholesky of `G` or of the shifted matrix
    g: SMatrix<T, K, K>,
    /// eigen-function values
    w: [T; K],
    scale: T,
    pub(crate) info: FactorInfo<T>,
}

impl<T: Real, const K: usize> Factor<T, K> {
    pub(crate) fn new() -> Self {
        Self {
            k: 0,
            r: 0,
            mode: Mode::Zero,
            perm: [0; K],
            l: SMatrix::zeros(),
            g: SMatrix::zeros(),
            w: [T::zero(); K],
            scale: T::one(),
            info: FactorInfo::none(),
        }
    }

    /// `f(S) v` for one `v`: [`compute`](Self::compute) then [`apply`](Self::apply), except
    /// that where the bell is active the eigen-decomposition gives way to one product
    /// ([`eigen::function_times`]: no eigenvectors formed), in this factor's own matrices and
    /// `spare`, a `K×K` scratch the caller has free. `spectral` is the caller's memory of
    /// this matrix's last call: true when it had an eigenvalue at or below the bell's
    /// support, and then the Cholesky certificate is skipped (a failed one costs three `k³/6`
    /// factorizations before the product, on the path a level's worst step takes); the
    /// result is the same `f(S) v` either way.
    pub(crate) fn compute_apply(
        &mut self,
        m: &SMatrix<T, K, K>,
        k: usize,
        f: Spectral<T>,
        floor: T,
        v: &[T; K],
        (ws, spare, spectral): (&mut eigen::Once<K>, &mut SMatrix<T, K, K>, &mut bool),
    ) -> Result<[T; K], Fail> {
        if *spectral {
            self.k = k;
            self.info = FactorInfo::none();
            if !(max_diagonal(m, k)? > T::zero()) {
                self.mode = Mode::Zero;
                *spectral = false;
                return Ok([T::zero(); K]);
            }
            self.mode = Mode::Deferred;
        } else {
            self.factorize(m, k, f, floor, true)?;
            if self.mode != Mode::Deferred {
                return Ok(self.apply(v));
            }
        }
        let mut out = [T::zero(); K];
        let Self { info, l, g, .. } = self;
        let (t, mut rank, mut in_bell) = (f.fast_threshold(), 0, false);
        let once = eigen::function_times(
            ws,
            m,
            k,
            v,
            |s| {
                note_eigenvalue(info, &f, s);
                rank += usize::from(s > floor);
                in_bell |= s <= t;
                f.eval(s)
            },
            &mut out,
            [l, g, spare],
        );
        if once {
            self.info.eigen = true;
            self.info.rank = rank;
            *spectral = in_bell;
            return Ok(out);
        }
        *spectral = false;
        self.eigen(m, k, &f)?;
        Ok(self.apply(v))
    }

    /// Factorizes the leading `k×k` block of `m` (lower triangle read) for `f`. The reported
    /// rank counts only pivots above `floor`: a matrix made of rounding noise (the rows of a
    /// level its higher levels already constrain) has full rank relative to itself.
    pub(crate) fn compute(
        &mut self,
        m: &SMatrix<T, K, K>,
        k: usize,
        f: Spectral<T>,
        floor: T,
    ) -> Result<(), Fail> {
        self.factorize(m, k, f, floor, false)
    }

    /// [`compute`](Self::compute); with `defer`, where the eigen-decomposition would run the
    /// mode is left [`Mode::Deferred`] for [`compute_apply`](Self::compute_apply)'s product.
    fn factorize(
        &mut self,
        m: &SMatrix<T, K, K>,
        k: usize,
        f: Spectral<T>,
        floor: T,
        defer: bool,
    ) -> Result<(), Fail> {
        self.k = k;
        self.info = FactorInfo::none();
        self.mode = Mode::Zero;
        let max_diag = max_diagonal(m, k)?;
        if !(max_diag > T::zero()) {
            return Ok(());
        }
        if k == 1 {
            let s = m[(0, 0)];
            self.w[0] = f.eval(s);
            self.l[(0, 0)] = T::one();
            self.r = 1;
            self.mode = Mode::Eigen;
            note_eigenvalue(&mut self.info, &f, s);
            self.info.rank = usize::from(s > floor);
            return Ok(());
        }
        // Split off the exact null space (pivots at rounding level) by a pivoted Cholesky.
        self.l.copy_from(m);
        // tight: a true null pivot left above it only costs the eigen path, never the result
        let tol = T::lit(8.0) * T::lit(k as f64) * T::EPSILON * max_diag;
        let r = cholesky::pivoted(&mut self.l, k, &mut self.perm, tol);
        self.r = r;
        self.info.rank = (0..r)
            .filter(|&j| self.l[(j, j)] * self.l[(j, j)] > floor)
            .count();
        if r == 0 {
            return Ok(());
        }
        // Every non-zero eigenvalue above the bell? `t·trace(L₁₁⁻ᵀL₁₁⁻¹) < 1` proves it (the
        // non-zero eigenvalues of LLᵀ are those of LᵀL ⪰ L₁₁ᵀL₁₁); failing that, a Cholesky
        // of the shifted matrix decides exactly.
        let t = f.fast_threshold();
        self.info.certificate = true;
        let fro = cholesky::invert_lower(&self.l, r, &mut self.g);
        let certified = t * fro < T::one() || {
            let mut shifted = *m;
            if r < k {
                gram_of_l(&self.l, k, r, &mut shifted);
            }
            cholesky::factor(&mut shifted, r, t)
        };
        if !certified {
            if defer {
                self.mode = Mode::Deferred;
                return Ok(());
            }
            return self.eigen(m, k, &f);
        }
        if f.alpha() != T::one() {
            return self.shifted(m, k, &f);
        }
        if r == k {
            // g holds L⁻¹
            self.mode = Mode::Inverse;
            return Ok(());
        }
        gram_of_l(&self.l, k, r, &mut self.g);
        // G ⪰ L₁₁ᵀL₁₁ ≻ 0
        cholesky::factor(&mut self.g, r, T::zero());
        self.mode = Mode::Compressed;
        Ok(())
    }

    /// `f(S) = α(α²S + (1-α)I)⁻¹`: the paper's form with `α < 1`, unregularized.
    fn shifted(&mut self, m: &SMatrix<T, K, K>, k: usize, f: &Spectral<T>) -> Result<(), Fail> {
        let alpha = f.alpha();
        let (a2, shift) = (alpha * alpha, T::one() - alpha);
        for j in 0..k {
            for i in j..k {
                self.g[(i, j)] = a2 * m[(i, j)];
            }
            self.g[(j, j)] += shift;
        }
        if !cholesky::factor(&mut self.g, k, T::zero()) {
            return self.eigen(m, k, f);
        }
        self.scale = alpha;
        self.mode = Mode::Shifted;
        Ok(())
    }

    fn eigen(&mut self, m: &SMatrix<T, K, K>, k: usize, f: &Spectral<T>) -> Result<(), Fail> {
        let mut lambda = [T::zero(); K];
        if !eigen::symmetric(m, k, &mut self.l, &mut lambda) {
            // QL's sweep bound can be hit on extremely graded matrices; cyclic Jacobi converges
            // on any finite symmetric matrix (and is bounded too)
            let mut a = *m;
            if !jacobi::eigen(&mut a, k, &mut self.l) {
                return Err(Fail::NotConverged);
            }
            for (i, l) in lambda.iter_mut().enumerate().take(k) {
                *l = a[(i, i)];
            }
        }
        self.info.eigen = true;
        for i in 0..k {
            self.w[i] = f.eval(lambda[i]);
            note_eigenvalue(&mut self.info, f, lambda[i]);
        }
        self.mode = Mode::Eigen;
        Ok(())
    }

    /// `f(S) v` for the leading `k` entries of `v`.
    pub(crate) fn apply(&self, v: &[T; K]) -> [T; K] {
        let k = self.k;
        let mut out = [T::zero(); K];
        match self.mode {
            // Deferred: `compute_apply` made its one product itself
            Mode::Zero | Mode::Deferred => {}
            Mode::Inverse => {
                let mut x = [T::zero(); K];
                for i in 0..k {
                    x[i] = v[self.perm[i]];
                }
                cholesky::apply_inverse(&self.g, k, &mut x);
                for i in 0..k {
                    out[self.perm[i]] = x[i];
                }
            }
            Mode::Compressed => {
                let r = self.r;
                let mut x = [T::zero(); K];
                for i in 0..k {
                    x[i] = v[self.perm[i]];
                }
                let mut t = [T::zero(); K];
                for a in 0..r {
                    let mut s = T::zero();
                    for i in a..k {
                        s += self.l[(i, a)] * x[i];
                    }
                    t[a] = s;
                }
                cholesky::solve(&self.g, r, &mut t);
                cholesky::solve(&self.g, r, &mut t);
                for i in 0..k {
                    let mut s = T::zero();
                    for a in 0..r.min(i + 1) {
                        s += self.l[(i, a)] * t[a];
                    }
                    out[self.perm[i]] = s;
                }
            }
            Mode::Shifted => {
                out[..k].copy_from_slice(&v[..k]);
                cholesky::solve(&self.g, k, &mut out);
                for o in out.iter_mut().take(k) {
                    *o *= self.scale;
                }
            }
            Mode::Eigen => {
                for c in 0..k {
                    let mut s = T::zero();
                    for i in 0..k {
                        s += self.l[(i, c)] * v[i];
                    }
                    let s = s * self.w[c];
                    for i in 0..k {
                        out[i] += self.l[(i, c)] * s;
                    }
                }
            }
        }
        out
    }
}

/// The largest diagonal entry of the leading `k×k` block (0 for none positive); a
/// non-finite one is an overflow.
fn max_diagonal<T: Real, const K: usize>(m: &SMatrix<T, K, K>, k: usize) -> Result<T, Fail> {
    let mut max_diag = T::zero();
    for i in 0..k {
        let d = m[(i, i)];
        if !d.finite() {
            return Err(Fail::Overflow);
        }
        if d > max_diag {
            max_diag = d;
        }
    }
    Ok(max_diag)
}

/// Counts an eigenvalue `s` the bell of `f` penalizes in `info`.
fn note_eigenvalue<T: Real>(info: &mut FactorInfo<T>, f: &Spectral<T>, s: T) {
    let p = f.penalty(s);
    if p > T::zero() {
        info.regularized += 1;
        if p > info.max_penalty {
            info.max_penalty = p;
        }
    }
}

/// The lower triangle of `G = LᵀL` (`r×r`) for the `k×r` pivoted factor `l`, into `out`.
fn gram_of_l<T: Real, const K: usize>(
    l: &SMatrix<T, K, K>,
    k: usize,
    r: usize,
    out: &mut SMatrix<T, K, K>,
) {
    let data = l.as_slice();
    for b in 0..r {
        for a in b..r {
            let ca = &data[a * K + a..a * K + k];
            let cb = &data[b * K + a..b * K + k];
            out[(a, b)] = dense::dot(ca, cb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference_apply<const K: usize>(
        m: &SMatrix<f64, K, K>,
        f: &Spectral<f64>,
        v: &[f64; K],
    ) -> [f64; K] {
        let mut a = *m;
        let mut vecs = SMatrix::<f64, K, K>::zeros();
        assert!(jacobi::eigen(&mut a, K, &mut vecs));
        let mut out = [0.0; K];
        for c in 0..K {
            let s: f64 = (0..K).map(|i| vecs[(i, c)] * v[i]).sum::<f64>() * f.eval(a[(c, c)]);
            for i in 0..K {
                out[i] += vecs[(i, c)] * s;
            }
        }
        out
    }

    /// `compute` then `apply`, and `compute_apply`, against the eigen definition.
    fn check<const K: usize>(m: SMatrix<f64, K, K>, f: Spectral<f64>, v: [f64; K]) -> Mode {
        let mut fac = Factor::<f64, K>::new();
        fac.compute(&m, K, f, 0.0).unwrap();
        let mode = fac.mode;
        let info = fac.info;
        let got = fac.apply(&v);
        let once = fac
            .compute_apply(
                &m,
                K,
                f,
                0.0,
                &v,
                (&mut eigen::Once::new(), &mut SMatrix::zeros(), &mut false),
            )
            .unwrap();
        assert_eq!(
            (fac.info.rank, fac.info.regularized),
            (info.rank, info.regularized)
        );
        let want = reference_apply(&m, &f, &v);
        let scale = want.iter().fold(1.0_f64, |a, b| a.max(b.abs()));
        for i in 0..K {
            assert!(
                (got[i] - want[i]).abs() < 1e-10 * scale
                    && (once[i] - want[i]).abs() < 1e-10 * scale,
                "{mode:?}: {got:?}, {once:?} vs {want:?}"
            );
        }
        mode
    }

    #[test]
    fn every_mode_agrees_with_the_eigen_definition() {
        let reg = Regularization::new(1e-3, 1e-2).unwrap();
        let b = SMatrix::<f64, 5, 5>::from_fn(|i, j| ((i * 3 + j * 5) % 7) as f64 * 0.3 - 0.9);
        let full = b * b.transpose() + SMatrix::<f64, 5, 5>::identity() * 0.1;
        let u = SMatrix::<f64, 5, 2>::from_fn(|i, j| (i + 2 * j) as f64 * 0.4 - 0.7);
        let low = u * u.transpose();
        let v = [1.0, -0.5, 2.0, 0.25, -1.5];
        assert_eq!(check(full, Spectral::Icat(reg), v), Mode::Inverse);
        assert_eq!(check(low, Spectral::Icat(reg), v), Mode::Compressed);
        assert_eq!(check(full, Spectral::Paper(reg, 0.7), v), Mode::Shifted);
        let tiny = full * 1e-3;
        assert_eq!(check(tiny, Spectral::Icat(reg), v), Mode::Eigen);
        assert_eq!(check(tiny, Spectral::Paper(reg, 1.0), v), Mode::Eigen);
    }
}
