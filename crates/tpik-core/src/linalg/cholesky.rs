//! Cholesky factorizations of the leading `k×k` block of a symmetric matrix.

use nalgebra::SMatrix;

use crate::scalar::Real;

/// In-place Cholesky of the leading `k×k` block of `a - shift·I` (its lower triangle is read
/// and overwritten with `L`). Returns `false` when the block is not positive definite, which
/// is how the engine proves that no eigenvalue lies at or below `shift`.
pub(crate) fn factor<T: Real, const K: usize>(
    a: &mut SMatrix<T, K, K>,
    k: usize,
    shift: T,
) -> bool {
    for j in 0..k {
        let d = a[(j, j)] - shift;
        if !(d > T::zero()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        let inv = T::one() / d;
        for i in j + 1..k {
            a[(i, j)] *= inv;
        }
        for c in j + 1..k {
            let f = a[(c, j)];
            for i in c..k {
                let lij = a[(i, j)];
                a[(i, c)] -= lij * f;
            }
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place for the factor left by [`factor`] (leading `k` entries).
pub(crate) fn solve<T: Real, const K: usize>(l: &SMatrix<T, K, K>, k: usize, b: &mut [T; K]) {
    forward(l, k, b);
    backward(l, k, b);
}

/// Solves `L y = b` in place.
pub(crate) fn forward<T: Real, const K: usize>(l: &SMatrix<T, K, K>, k: usize, b: &mut [T; K]) {
    for j in 0..k {
        let y = b[j] / l[(j, j)];
        b[j] = y;
        for i in j + 1..k {
            b[i] -= l[(i, j)] * y;
        }
    }
}

/// Solves `Lᵀ x = y` in place.
pub(crate) fn backward<T: Real, const K: usize>(l: &SMatrix<T, K, K>, k: usize, b: &mut [T; K]) {
    for j in (0..k).rev() {
        let mut s = b[j];
        for i in j + 1..k {
            s -= l[(i, j)] * b[i];
        }
        b[j] = s / l[(j, j)];
    }
}

/// Cholesky with diagonal pivoting of the leading `k×k` block of the symmetric PSD matrix `a`
/// (lower triangle read). Stops when every remaining pivot is at or below `tol`, and returns
/// the rank `r`: then `Pᵀ A P ≈ L Lᵀ` with `L` (`k×r`, lower trapezoidal) in the first `r`
/// columns of `a`'s lower triangle, and `perm[i]` the original index of permuted row `i`.
pub(crate) fn pivoted<T: Real, const K: usize>(
    a: &mut SMatrix<T, K, K>,
    k: usize,
    perm: &mut [usize; K],
    tol: T,
) -> usize {
    for (i, p) in perm.iter_mut().enumerate().take(k) {
        *p = i;
    }
    for j in 0..k {
        let mut p = j;
        let mut best = a[(j, j)];
        for i in j + 1..k {
            if a[(i, i)] > best {
                best = a[(i, i)];
                p = i;
            }
        }
        if !(best > tol) {
            return j;
        }
        if p != j {
            swap_symmetric(a, k, j, p);
            perm.swap(j, p);
        }
        let d = a[(j, j)].sqrt();
        a[(j, j)] = d;
        let inv = T::one() / d;
        for i in j + 1..k {
            a[(i, j)] *= inv;
        }
        for c in j + 1..k {
            let f = a[(c, j)];
            for i in c..k {
                let lij = a[(i, j)];
                a[(i, c)] -= lij * f;
            }
        }
    }
    k
}

/// Swaps indices `j < p` of a symmetric matrix stored in its lower triangle, including the
/// already computed columns `0..j` of `L`.
fn swap_symmetric<T: Real, const K: usize>(a: &mut SMatrix<T, K, K>, k: usize, j: usize, p: usize) {
    a.swap((j, j), (p, p));
    for c in 0..j {
        a.swap((j, c), (p, c));
    }
    for i in j + 1..p {
        a.swap((i, j), (p, i));
    }
    for i in p + 1..k {
        a.swap((i, j), (i, p));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    #[test]
    fn factor_and_solve_recover_the_system() {
        let b = SMatrix::<f64, 4, 4>::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5);
        let m = b * b.transpose() + SMatrix::<f64, 4, 4>::identity();
        let mut l = m;
        assert!(factor(&mut l, 4, 0.0));
        let mut x = [1.0, -2.0, 0.5, 3.0];
        solve(&l, 4, &mut x);
        let r = m * nalgebra::Vector4::from(x) - nalgebra::Vector4::new(1.0, -2.0, 0.5, 3.0);
        assert!(r.norm() < 1e-12);
        let mut l2 = m;
        assert!(!factor(&mut l2, 4, 1e6));
    }

    #[test]
    fn pivoted_finds_the_rank_and_reconstructs() {
        // rank 2 in 4 dimensions
        let u = SMatrix::<f64, 4, 2>::new(1.0, 0.0, 2.0, 1.0, -1.0, 3.0, 0.5, 0.5);
        let m = u * u.transpose();
        let mut a = m;
        let mut perm = [0; 4];
        let r = pivoted(&mut a, 4, &mut perm, 1e-12);
        assert_eq!(r, 2);
        // Pᵀ M P = L Lᵀ
        let mut l = SMatrix::<f64, 4, 2>::zeros();
        for c in 0..2 {
            for i in c..4 {
                l[(i, c)] = a[(i, c)];
            }
        }
        let llt = l * l.transpose();
        for i in 0..4 {
            for j in 0..4 {
                assert!((llt[(i, j)] - m[(perm[i], perm[j])]).abs() < 1e-12);
            }
        }
    }
}
