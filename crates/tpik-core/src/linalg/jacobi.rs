//! A bounded cyclic Jacobi eigensolver for the leading `k×k` block of a symmetric matrix.
//!
//! Jacobi is slower than tridiagonal QR but simple, accurate on the small symmetric PSD
//! matrices iCAT forms, and its work is capped by a sweep limit: it cannot loop forever.

use nalgebra::SMatrix;

use crate::scalar::Real;

/// More sweeps than cyclic Jacobi ever needs on finite input (it converges quadratically).
const MAX_SWEEPS: usize = 64;

/// Diagonalizes the leading `k×k` block of the symmetric `a` in place (eigenvalues on its
/// diagonal) and writes the eigenvectors as the columns of `v`. Returns `false` if it did not
/// converge within the sweep cap (only on non-finite input).
pub(crate) fn eigen<T: Real, const K: usize>(
    a: &mut SMatrix<T, K, K>,
    k: usize,
    v: &mut SMatrix<T, K, K>,
) -> bool {
    v.fill(T::zero());
    for i in 0..k {
        v[(i, i)] = T::one();
        for j in 0..i {
            // symmetrize from the lower triangle, which is what callers fill
            a[(j, i)] = a[(i, j)];
        }
    }
    // work on a / max|aᵢⱼ| so that sums of squares cannot overflow
    let mut scale = T::zero();
    for j in 0..k {
        for i in 0..k {
            let v = a[(i, j)].abs();
            if !v.finite() {
                return false;
            }
            if v > scale {
                scale = v;
            }
        }
    }
    if scale == T::zero() {
        return true;
    }
    let inv = T::one() / scale;
    let mut norm = T::zero();
    for j in 0..k {
        for i in 0..k {
            a[(i, j)] *= inv;
            norm += a[(i, j)] * a[(i, j)];
        }
    }
    let eps = T::EPSILON;
    let tol = eps * eps * norm;
    let converged = sweep(a, k, v, tol);
    for i in 0..k {
        a[(i, i)] *= scale;
    }
    converged
}

/// Jacobi sweeps until the off-diagonal mass is at most `tol`.
fn sweep<T: Real, const K: usize>(
    a: &mut SMatrix<T, K, K>,
    k: usize,
    v: &mut SMatrix<T, K, K>,
    tol: T,
) -> bool {
    for _ in 0..MAX_SWEEPS {
        let mut off = T::zero();
        for q in 1..k {
            for p in 0..q {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if !(off > tol) {
            return true;
        }
        for p in 0..k {
            for q in p + 1..k {
                let apq = a[(p, q)];
                if apq == T::zero() {
                    continue;
                }
                let app = a[(p, p)];
                let aqq = a[(q, q)];
                let theta = (aqq - app) / (apq + apq);
                let t = if theta.abs() > T::lit(1e60) {
                    T::lit(0.5) / theta
                } else {
                    let s = if theta >= T::zero() {
                        T::one()
                    } else {
                        -T::one()
                    };
                    s / (theta.abs() + (theta * theta + T::one()).sqrt())
                };
                let c = T::one() / (t * t + T::one()).sqrt();
                let s = t * c;
                a[(p, p)] = app - t * apq;
                a[(q, q)] = aqq + t * apq;
                a[(p, q)] = T::zero();
                a[(q, p)] = T::zero();
                for r in 0..k {
                    if r != p && r != q {
                        let arp = a[(r, p)];
                        let arq = a[(r, q)];
                        let np = c * arp - s * arq;
                        let nq = s * arp + c * arq;
                        a[(r, p)] = np;
                        a[(p, r)] = np;
                        a[(r, q)] = nq;
                        a[(q, r)] = nq;
                    }
                }
                for r in 0..k {
                    let vrp = v[(r, p)];
                    let vrq = v[(r, q)];
                    v[(r, p)] = c * vrp - s * vrq;
                    v[(r, q)] = s * vrp + c * vrq;
                }
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstructs_a_symmetric_matrix() {
        let b = SMatrix::<f64, 5, 5>::from_fn(|i, j| ((i * 3 + j * 5) % 7) as f64 - 3.0);
        let m = b * b.transpose();
        let mut a = m;
        let mut v = SMatrix::<f64, 5, 5>::zeros();
        assert!(eigen(&mut a, 5, &mut v));
        let d = SMatrix::<f64, 5, 5>::from_diagonal(&a.diagonal());
        let r = v * d * v.transpose() - m;
        assert!(r.norm() < 1e-10 * m.norm());
        assert!((v.transpose() * v - SMatrix::<f64, 5, 5>::identity()).norm() < 1e-12);
        // the eigenvalues of a Gram matrix sum to its trace
        assert!((a.diagonal().sum() - m.trace()).abs() < 1e-10);
    }

    #[test]
    fn refuses_non_finite_input() {
        let mut a = SMatrix::<f64, 3, 3>::identity();
        a[(1, 0)] = f64::NAN;
        let mut v = SMatrix::<f64, 3, 3>::zeros();
        assert!(!eigen(&mut a, 3, &mut v));
    }
}
