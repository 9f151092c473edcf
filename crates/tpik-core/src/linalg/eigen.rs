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
    let mut scale = T::zero();
    for j in 0..k {
        for i in j..k {
            let x = a[(i, j)].abs();
            if !x.finite() {
                return false;
            }
            if x > scale {
                scale = x;
            }
        }
    }
    if scale == T::zero() {
        v.fill(T::zero());
        for i in 0..k {
            v[(i, i)] = T::one();
            w[i] = T::zero();
        }
        return true;
    }
    let inv = T::one() / scale;
    for j in 0..k {
        for i in j..k {
            let x = a[(i, j)] * inv;
            v[(i, j)] = x;
            v[(j, i)] = x;
        }
    }
    let mut e = [T::zero(); K];
    tridiagonalize(v, k, w, &mut e);
    let ok = ql(v, k, w, &mut e);
    for x in w.iter_mut().take(k) {
        *x *= scale;
    }
    ok
}

/// Householder reduction of the symmetric `v` to tridiagonal form (diagonal `d`,
/// sub-diagonal `e[1..]`), accumulating the orthogonal transformation in `v`.
fn tridiagonalize<T: Real, const K: usize>(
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

/// Implicit QL iterations on the tridiagonal `(d, e)`, rotating the eigenvectors in `v`.
fn ql<T: Real, const K: usize>(
    v: &mut SMatrix<T, K, K>,
    n: usize,
    d: &mut [T; K],
    e: &mut [T; K],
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
                let mut r = p.hypot(T::one());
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
                    r = p.hypot(e[i]);
                    e[i + 1] = s * r;
                    s = e[i] / r;
                    c = p / r;
                    p = c * d[i] - s * g;
                    d[i + 1] = h + s * (c * g + s * d[i]);
                    for kk in 0..n {
                        let hk = v[(kk, i + 1)];
                        let vk = v[(kk, i)];
                        v[(kk, i + 1)] = s * vk + c * hk;
                        v[(kk, i)] = c * vk - s * hk;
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
