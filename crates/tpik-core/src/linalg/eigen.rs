//! A bounded symmetric eigensolver for the leading `k×k` block of a matrix: Householder
//! reduction to tridiagonal form, then the implicit QL algorithm with Wilkinson-like shifts
//! (the EISPACK `tred2`/`tql2` pair). About six times fewer operations than cyclic Jacobi on
//! the matrices the engine forms, and every loop is bounded: at most [`MAX_ITERATIONS`] QL
//! sweeps per eigenvalue, after which it reports failure instead of looping.

use nalgebra::SMatrix;

use crate::scalar::Real;

/// QL sweeps allowed per eigenvalue (convergence is cubic; 30 is EISPACK's bound).
const MAX_ITERATIONS: usize = 30;

/// Eigen-decomposition of the symmetric leading `k×k` block of `a` (lower triangle read):
/// eigenvalues into `w`, eigenvectors into the columns of `v`. Returns `false` on non-finite
/// input or if an eigenvalue did not converge within the bound.
pub(crate) fn symmetric<T: Real, const K: usize>(
    a: &SMatrix<T, K, K>,
    k: usize,
    v: &mut SMatrix<T, K, K>,
    w: &mut [T; K],
) -> bool {
    if k == 0 {
        return true;
    }
    // work on a / max|aᵢⱼ| so that squares cannot overflow
    let Some(scale) = max_abs_lower(a, k) else {
        return false;
    };
    if scale == T::zero() {
        v.fill(T::zero());
        for i in 0..k {
            v[(i, i)] = T::one();
            w[i] = T::zero();
        }
        return true;
    }
    copy_scaled(a, k, T::one() / scale, v);
    let mut e = [T::zero(); K];
    tridiagonalize(v, k, w, &mut e);
    let ok = ql(k, w, &mut e, |i, c, s| {
        for kk in 0..k {
            let hk = v[(kk, i + 1)];
            let vk = v[(kk, i)];
            v[(kk, i + 1)] = s * vk + c * hk;
            v[(kk, i)] = c * vk - s * hk;
        }
        true
    });
    for x in w.iter_mut().take(k) {
        *x *= scale;
    }
    ok
}

/// `max |aᵢⱼ|` over the lower triangle of the leading `k×k` block; `None` if an entry is
/// not finite.
fn max_abs_lower<T: Real, const K: usize>(a: &SMatrix<T, K, K>, k: usize) -> Option<T> {
    let mut scale = T::zero();
    for j in 0..k {
        for i in j..k {
            let x = a[(i, j)].abs();
            if !x.finite() {
                return None;
            }
            if x > scale {
                scale = x;
            }
        }
    }
    Some(scale)
}

/// The leading `k×k` block of the symmetric `a` (lower triangle read) times `inv`, both
/// triangles, into `out`.
fn copy_scaled<T: Real, const K: usize>(
    a: &SMatrix<T, K, K>,
    k: usize,
    inv: T,
    out: &mut SMatrix<T, K, K>,
) {
    for j in 0..k {
        for i in j..k {
            let x = a[(i, j)] * inv;
            out[(i, j)] = x;
            out[(j, i)] = x;
        }
    }
}

/// Householder reduction of the symmetric `v` to tridiagonal form (diagonal `d`,
/// sub-diagonal `e[1..]`), accumulating the orthogonal transformation in `v`.
fn tridiagonalize<T: Real, const K: usize>(
    v: &mut SMatrix<T, K, K>,
    n: usize,
    d: &mut [T; K],
    e: &mut [T; K],
) {
    reduce(v, n, d, e);
    accumulate(v, n, d, e);
}

/// The reduction of [`tridiagonalize`] (EISPACK `tred2`'s first half): the tridiagonal's
/// diagonal is left on `v`'s, its sub-diagonal in `e[1..]`; for `j ≥ 1` the reflector
/// `Pⱼ = I - uⱼuⱼᵀ/hⱼ` on coordinates `0..j` has `uⱼ` in column `j` of `v` (rows `0..j`) and
/// `hⱼ = d[j]` (0: the identity), and `v = Q T Qᵀ` with `Q = P_{n-1} ⋯ P₁`.
fn reduce<T: Real, const K: usize>(
    v: &mut SMatrix<T, K, K>,
    n: usize,
    d: &mut [T; K],
    e: &mut [T; K],
) {
    for j in 0..n {
        d[j] = v[(n - 1, j)];
    }
    for i in (1..n).rev() {
        let mut scale = T::zero();
        let mut h = T::zero();
        for x in d.iter().take(i) {
            scale += x.abs();
        }
        if scale == T::zero() {
            e[i] = d[i - 1];
            for j in 0..i {
                d[j] = v[(i - 1, j)];
                v[(i, j)] = T::zero();
                v[(j, i)] = T::zero();
            }
        } else {
            for x in d.iter_mut().take(i) {
                *x /= scale;
                h += *x * *x;
            }
            let mut f = d[i - 1];
            let mut g = h.sqrt();
            if f > T::zero() {
                g = -g;
            }
            e[i] = scale * g;
            h -= f * g;
            d[i - 1] = f - g;
            for x in e.iter_mut().take(i) {
                *x = T::zero();
            }
            for j in 0..i {
                f = d[j];
                v[(j, i)] = f;
                g = e[j] + v[(j, j)] * f;
                for kk in j + 1..i {
                    g += v[(kk, j)] * d[kk];
                    e[kk] += v[(kk, j)] * f;
                }
                e[j] = g;
            }
            f = T::zero();
            for j in 0..i {
                e[j] /= h;
                f += e[j] * d[j];
            }
            let hh = f / (h + h);
            for j in 0..i {
                e[j] -= hh * d[j];
            }
            for j in 0..i {
                f = d[j];
                g = e[j];
                for kk in j..i {
                    v[(kk, j)] -= f * e[kk] + g * d[kk];
                }
                d[j] = v[(i - 1, j)];
                v[(i, j)] = T::zero();
            }
        }
        d[i] = h;
    }
}

/// Forms `Q` of [`reduce`] in `v` and moves the diagonal into `d`.
fn accumulate<T: Real, const K: usize>(
    v: &mut SMatrix<T, K, K>,
    n: usize,
    d: &mut [T; K],
    e: &mut [T; K],
) {
    for i in 0..n - 1 {
        v[(n - 1, i)] = v[(i, i)];
        v[(i, i)] = T::one();
        let h = d[i + 1];
        if h != T::zero() {
            for kk in 0..=i {
                d[kk] = v[(kk, i + 1)] / h;
            }
            for j in 0..=i {
                let mut g = T::zero();
                for kk in 0..=i {
                    g += v[(kk, i + 1)] * v[(kk, j)];
                }
                for kk in 0..=i {
                    v[(kk, j)] -= g * d[kk];
                }
            }
        }
        for kk in 0..=i {
            v[(kk, i + 1)] = T::zero();
        }
    }
    for j in 0..n {
        d[j] = v[(n - 1, j)];
        v[(n - 1, j)] = T::zero();
    }
    v[(n - 1, n - 1)] = T::one();
    e[0] = T::zero();
}

/// Implicit QL iterations on the tridiagonal `(d, e)`; every plane rotation of the
/// eigenvector matrix `U ← U G` (columns `i`, `i + 1`: `c`, `s`) goes to `rotate`, which
/// returns false to stop (then so does `ql`).
fn ql<T: Real, const K: usize>(
    n: usize,
    d: &mut [T; K],
    e: &mut [T; K],
    mut rotate: impl FnMut(usize, T, T) -> bool,
) -> bool {
    for i in 1..n {
        e[i - 1] = e[i];
    }
    e[n - 1] = T::zero();
    let mut f = T::zero();
    let mut tst1 = T::zero();
    let eps = T::EPSILON;
    for l in 0..n {
        let t = d[l].abs() + e[l].abs();
        if t > tst1 {
            tst1 = t;
        }
        let mut m = l;
        while m < n - 1 && e[m].abs() > eps * tst1 {
            m += 1;
        }
        if m > l {
            let mut iterations = 0;
            loop {
                iterations += 1;
                if iterations > MAX_ITERATIONS {
                    return false;
                }
                let mut g = d[l];
                let mut p = (d[l + 1] - g) / (e[l] + e[l]);
                let mut r = norm2(p, T::one());
                if p < T::zero() {
                    r = -r;
                }
                d[l] = e[l] / (p + r);
                d[l + 1] = e[l] * (p + r);
                let dl1 = d[l + 1];
                let mut h = g - d[l];
                for x in d.iter_mut().take(n).skip(l + 2) {
                    *x -= h;
                }
                f += h;
                p = d[m];
                let mut c = T::one();
                let mut c2 = c;
                let mut c3 = c;
                let el1 = e[l + 1];
                let mut s = T::zero();
                let mut s2 = T::zero();
                for i in (l..m).rev() {
                    c3 = c2;
                    c2 = c;
                    s2 = s;
                    g = c * e[i];
                    h = c * p;
                    r = norm2(p, e[i]);
                    e[i + 1] = s * r;
                    s = e[i] / r;
                    c = p / r;
                    p = c * d[i] - s * g;
                    d[i + 1] = h + s * (c * g + s * d[i]);
                    if !rotate(i, c, s) {
                        return false;
                    }
                }
                p = -s * s2 * c3 * el1 * e[l] / dl1;
                e[l] = s * p;
                d[l] = c * p;
                if !(e[l].abs() > eps * tst1) {
                    break;
                }
            }
        }
        d[l] += f;
        e[l] = T::zero();
    }
    d.iter().take(n).all(|x| x.finite())
}

/// `√(a² + b²)` with one square root where the squares stay well inside the exponent range
/// (always, on the scaled matrices but for extreme gradings), `hypot` otherwise: libm's
/// `hypot` was a third of the QL iterations' instructions.
#[inline(always)]
fn norm2<T: Real>(a: T, b: T) -> T {
    let s = a * a + b * b;
    if s > T::lit(1e-30) && s < T::lit(1e30) {
        s.sqrt()
    } else {
        a.hypot(b)
    }
}

/// The QL sweeps of [`function_times`] (at most `4K`, three times what the TRIDENT stack's
/// decompositions take): its only memory of its own, the matrices being the caller's.
#[derive(Debug)]
pub(crate) struct Once<const K: usize> {
    /// Each sweep's first (highest) rotation index and its count.
    sweeps: [[(u8, u8); K]; 4],
}

impl<const K: usize> Once<K> {
    pub(crate) fn new() -> Self {
        const { assert!(K <= 256, "rotation indices are stored as u8") };
        Self {
            sweeps: [[(0, 0); K]; 4],
        }
    }
}

/// `out = f(A) v` for the symmetric leading `k×k` block of `a` (lower triangle read), with
/// `f` called once per eigenvalue, without forming eigenvectors: `A = Q T Qᵀ` by [`reduce`]
/// (in `work[0]`, reflectors kept), `T = U Λ Uᵀ` by [`ql`] (the rotations' cosines in
/// `work[1]`, sines in `work[2]`), and `f(A) v = Q U f(Λ) Uᵀ Qᵀ v` as reflections and
/// rotations of one vector, when one product is all a caller needs. Room for `K²`
/// rotations: the TRIDENT stack's 13×13 decompositions take up to 148 (0.88`K²`) in its
/// closed-loop run and 198 over 10 000 adversarial states. Returns false, with `f` not
/// called and `a` untouched, on non-finite input, an eigenvalue that did not converge, or
/// more rotations or sweeps than there is room for: the caller then takes the full
/// decomposition.
pub(crate) fn function_times<T: Real, const K: usize>(
    ws: &mut Once<K>,
    a: &SMatrix<T, K, K>,
    k: usize,
    v: &[T; K],
    mut f: impl FnMut(T) -> T,
    out: &mut [T; K],
    work: [&mut SMatrix<T, K, K>; 3],
) -> bool {
    let Some(scale) = max_abs_lower(a, k) else {
        return false;
    };
    *out = [T::zero(); K];
    if k == 0 {
        return true;
    }
    if scale == T::zero() {
        let w = f(T::zero());
        for i in 0..k {
            out[i] = w * v[i];
        }
        return true;
    }
    let [m, cos, sin] = work;
    let sweeps = &mut ws.sweeps;
    copy_scaled(a, k, T::one() / scale, m);
    let (mut d, mut e) = ([T::zero(); K], [T::zero(); K]);
    reduce(m, k, &mut d, &mut e);
    let h = d;
    for i in 0..k {
        d[i] = m[(i, i)];
    }
    e[0] = T::zero();
    // x = Qᵀ v = P₁ ⋯ P_{k-1} v
    let mut x = *v;
    for j in (1..k).rev() {
        reflect(m, j, h[j], &mut x);
    }
    // x ← Uᵀ x as the rotations come (each G acts on x as on a row of U), kept for U
    let (cos, sin) = (cos.as_mut_slice(), sin.as_mut_slice());
    // a sweep runs i = m-1 down to l: `next` is the index that continues the current one
    let (mut len, mut nsweeps, mut next) = (0, 0, usize::MAX);
    let ok = ql(k, &mut d, &mut e, |i, c, s| {
        if len == K * K {
            return false;
        }
        if i != next {
            if nsweeps == 4 * K {
                return false;
            }
            sweeps[nsweeps / K][nsweeps % K] = (i as u8, 0);
            nsweeps += 1;
        }
        sweeps[(nsweeps - 1) / K][(nsweeps - 1) % K].1 += 1;
        next = i.wrapping_sub(1);
        let (xi, xj) = (x[i], x[i + 1]);
        x[i + 1] = s * xi + c * xj;
        x[i] = c * xi - s * xj;
        (cos[len], sin[len]) = (c, s);
        len += 1;
        true
    });
    if !ok {
        return false;
    }
    for i in 0..k {
        x[i] *= f(d[i] * scale);
    }
    // U x = G₁ ⋯ G_len x, the last rotation first
    let mut r = len;
    for w in (0..nsweeps).rev() {
        let (top, count) = sweeps[w / K][w % K];
        let bottom = top as usize + 1 - count as usize;
        for i in bottom..=top as usize {
            r -= 1;
            let (c, s) = (cos[r], sin[r]);
            let (xi, xj) = (x[i], x[i + 1]);
            x[i] = c * xi + s * xj;
            x[i + 1] = c * xj - s * xi;
        }
    }
    // Q x = P_{k-1} ⋯ P₁ x
    for j in 1..k {
        reflect(m, j, h[j], &mut x);
    }
    out[..k].copy_from_slice(&x[..k]);
    true
}

/// `x ← (I - uuᵀ/h) x` on coordinates `0..j`, `u` column `j` of `m` (nothing when `h = 0`).
fn reflect<T: Real, const K: usize>(m: &SMatrix<T, K, K>, j: usize, h: T, x: &mut [T; K]) {
    if h == T::zero() {
        return;
    }
    let u = &m.as_slice()[j * K..j * K + j];
    let mut g = T::zero();
    for (ui, xi) in u.iter().zip(x.iter()) {
        g += *ui * *xi;
    }
    let g = g / h;
    for (ui, xi) in u.iter().zip(x.iter_mut()) {
        *xi -= g * *ui;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check<const K: usize>(m: SMatrix<f64, K, K>) {
        let mut v = SMatrix::<f64, K, K>::zeros();
        let mut w = [0.0; K];
        assert!(symmetric(&m, K, &mut v, &mut w));
        let d = SMatrix::<f64, K, K>::from_diagonal(&nalgebra::SVector::from(w));
        let r = v * d * v.transpose() - m;
        assert!(r.norm() <= 1e-12 * m.norm().max(1.0), "{}", r.norm());
        assert!((v.transpose() * v - SMatrix::<f64, K, K>::identity()).norm() < 1e-12);
        assert!((w.iter().sum::<f64>() - m.trace()).abs() < 1e-10 * m.norm().max(1.0));
    }

    #[test]
    fn decomposes_full_rank_deficient_and_repeated_spectra() {
        let b = SMatrix::<f64, 7, 7>::from_fn(|i, j| ((i * 3 + j * 5) % 7) as f64 - 3.0);
        check(b * b.transpose());
        let u = SMatrix::<f64, 7, 2>::from_fn(|i, j| (i + 3 * j) as f64 * 0.1 - 0.4);
        check(u * u.transpose());
        check(SMatrix::<f64, 7, 7>::identity() * 2.5);
        check(SMatrix::<f64, 1, 1>::new(3.0));
        let mut t = SMatrix::<f64, 5, 5>::zeros();
        for i in 0..5 {
            t[(i, i)] = (i % 2) as f64;
        }
        check(t);
    }

    /// `function_times` against `V f(Λ) Vᵀ v` written out from cyclic Jacobi's decomposition
    /// (an independent algorithm) and against closed forms: `f(s) = s` gives `A v`,
    /// `f(s) = 1` gives `v`. The 9×9 blocks sit in 12×12 storage (room for 144 rotations;
    /// they take about 100) with NaN outside them; in 9×9 storage the first needs more
    /// rotations than there is room for, and says so.
    #[test]
    fn one_product_equals_the_full_decomposition_s() {
        let b = SMatrix::<f64, 9, 9>::from_fn(|i, j| ((i * 5 + j * 7) % 11) as f64 * 0.2 - 1.0);
        let u = SMatrix::<f64, 9, 3>::from_fn(|i, j| (i + 4 * j) as f64 * 0.1 - 0.9);
        let mut tiny = SMatrix::<f64, 9, 9>::zeros();
        tiny[(8, 8)] = 1e-9;
        let embed = |m: SMatrix<f64, 9, 9>| {
            SMatrix::<f64, 12, 12>::from_fn(
                |i, j| if i < 9 && j < 9 { m[(i, j)] } else { f64::NAN },
            )
        };
        let v: [f64; 12] = core::array::from_fn(|i| (i as f64 * 0.7).sin() + 0.1);
        let g = |s: f64| if s > 1e-8 { s / (s * s + 1e-4) } else { 0.0 };
        let mut ws = Once::<12>::new();
        let mut w = [SMatrix::<f64, 12, 12>::zeros(); 3];
        for m9 in [
            b * b.transpose(),
            u * u.transpose(),
            u * u.transpose() + tiny,
        ] {
            let m = embed(m9);
            for k in [9, 6, 1] {
                let mut vecs = SMatrix::<f64, 9, 9>::zeros();
                let mut lam = m9;
                assert!(crate::linalg::jacobi::eigen(&mut lam, k, &mut vecs));
                let mut want = [0.0; 12];
                for c in 0..k {
                    let p: f64 = (0..k).map(|i| vecs[(i, c)] * v[i]).sum::<f64>() * g(lam[(c, c)]);
                    for i in 0..k {
                        want[i] += vecs[(i, c)] * p;
                    }
                }
                let mut got = [0.0; 12];
                let mut calls = 0;
                let f = |s| {
                    calls += 1;
                    g(s)
                };
                assert!(function_times(
                    &mut ws,
                    &m,
                    k,
                    &v,
                    f,
                    &mut got,
                    w.each_mut()
                ));
                assert_eq!(calls, k);
                let scale = want.iter().fold(1e-300_f64, |a, b| a.max(b.abs()));
                for i in 0..12 {
                    assert!(
                        (got[i] - want[i]).abs() <= 1e-12 * scale,
                        "k {k}: {got:?} vs {want:?}"
                    );
                }
                let (mut av, mut one) = ([0.0; 12], [0.0; 12]);
                assert!(function_times(
                    &mut ws,
                    &m,
                    k,
                    &v,
                    |s| s,
                    &mut av,
                    w.each_mut()
                ));
                assert!(function_times(
                    &mut ws,
                    &m,
                    k,
                    &v,
                    |_| 1.0,
                    &mut one,
                    w.each_mut()
                ));
                for i in 0..k {
                    let direct: f64 = (0..k).map(|j| m9[(i.max(j), i.min(j))] * v[j]).sum();
                    assert!((av[i] - direct).abs() <= 1e-12 * m9.norm() * 10.0, "{av:?}");
                    assert!((one[i] - v[i]).abs() <= 1e-13, "{one:?}");
                }
                assert!(av[k..].iter().chain(&one[k..]).all(|x| *x == 0.0));
            }
        }
        let mut bad = embed(b * b.transpose());
        bad[(3, 2)] = f64::NAN;
        let mut out = [0.0; 12];
        assert!(!function_times(
            &mut ws,
            &bad,
            9,
            &v,
            |s| s,
            &mut out,
            w.each_mut()
        ));
        // 9×9 storage: room for 81 rotations, the first matrix takes about 100
        let mut small = [SMatrix::<f64, 9, 9>::zeros(); 3];
        let v9: [f64; 9] = core::array::from_fn(|i| v[i]);
        let mut out9 = [0.0; 9];
        let mut called = false;
        let f = |s: f64| {
            called = true;
            s
        };
        let m9 = b * b.transpose();
        assert!(!function_times(
            &mut Once::<9>::new(),
            &m9,
            9,
            &v9,
            f,
            &mut out9,
            small.each_mut()
        ));
        assert!(!called);
    }

    #[test]
    fn uses_only_the_leading_block() {
        let b = SMatrix::<f64, 6, 6>::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
        let mut m = b * b.transpose();
        let small = m.fixed_view::<4, 4>(0, 0).into_owned();
        m[(5, 5)] = f64::NAN;
        let mut v = SMatrix::<f64, 6, 6>::zeros();
        let mut w = [0.0; 6];
        assert!(symmetric(&m, 4, &mut v, &mut w));
        let vv = v.fixed_view::<4, 4>(0, 0).into_owned();
        let d =
            SMatrix::<f64, 4, 4>::from_diagonal(&nalgebra::Vector4::new(w[0], w[1], w[2], w[3]));
        assert!((vv * d * vv.transpose() - small).norm() < 1e-11 * small.norm());
        assert!(!symmetric(&m, 6, &mut v, &mut w));
    }
}
