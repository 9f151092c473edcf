//! Cholesky factorizations of the leading `k×k` block of a symmetric matrix.

use nalgebra::SMatrix;

use crate::scalar::Real;

/// Splits out columns `j < c` of a column-major `K×K` matrix: `(column j, column c)`.
#[inline(always)]
fn two_cols<T: Real, const K: usize>(
    a: &mut SMatrix<T, K, K>,
    j: usize,
    c: usize,
) -> (&[T], &mut [T]) {
    let (left, right) = a.as_mut_slice().split_at_mut(c * K);
    (&left[j * K..(j + 1) * K], &mut right[..K])
}

/// `a[j] ← a[j]·s` and `a[c][c..k] -= a[c][j]·a[j][c..k]` for every `c > j`: the
/// right-looking update of column `j` of a Cholesky factorization.
#[inline(always)]
fn eliminate<T: Real, const K: usize>(a: &mut SMatrix<T, K, K>, k: usize, j: usize, d: T) {
    let inv = T::one() / d;
    {
        let cj = &mut a.as_mut_slice()[j * K..(j + 1) * K];
        cj[j] = d;
        for v in &mut cj[j + 1..k] {
            *v *= inv;
        }
    }
    for c in j + 1..k {
        let (lj, cc) = two_cols(a, j, c);
        let f = lj[c];
        for (x, l) in cc[c..k].iter_mut().zip(&lj[c..k]) {
            *x -= *l * f;
        }
    }
}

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
        eliminate(a, k, j, d.sqrt());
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
    let data = l.as_slice();
    for j in 0..k {
        let lj = &data[j * K..(j + 1) * K];
        let y = b[j] / lj[j];
        b[j] = y;
        for (bi, li) in b[j + 1..k].iter_mut().zip(&lj[j + 1..k]) {
            *bi -= *li * y;
        }
    }
}

/// Solves `Lᵀ x = y` in place.
pub(crate) fn backward<T: Real, const K: usize>(l: &SMatrix<T, K, K>, k: usize, b: &mut [T; K]) {
    let data = l.as_slice();
    for j in (0..k).rev() {
        let lj = &data[j * K..(j + 1) * K];
        let mut s = b[j];
        for (bi, li) in b[j + 1..k].iter().zip(&lj[j + 1..k]) {
            s -= *li * *bi;
        }
        b[j] = s / lj[j];
    }
}

/// Writes `L⁻¹` (lower triangular) for the leading `r×r` block of the Cholesky factor `l`
/// into `out` and returns `‖L⁻¹‖²_F = trace((LLᵀ)⁻¹)`, the sum of the inverse eigenvalues of
/// `LLᵀ`: `t·‖L⁻¹‖²_F < 1` proves that every eigenvalue exceeds `t`.
pub(crate) fn invert_lower<T: Real, const K: usize>(
    l: &SMatrix<T, K, K>,
    r: usize,
    out: &mut SMatrix<T, K, K>,
) -> T {
    let data = l.as_slice();
    let mut inv_diag = [T::zero(); K];
    for (j, d) in inv_diag.iter_mut().enumerate().take(r) {
        *d = T::one() / data[j * K + j];
    }
    let mut fro = T::zero();
    for j in 0..r {
        let x = &mut out.as_mut_slice()[j * K..(j + 1) * K];
        for v in x[..j].iter_mut() {
            *v = T::zero();
        }
        x[j] = T::one();
        for v in x[j + 1..r].iter_mut() {
            *v = T::zero();
        }
        for c in j..r {
            let xc = x[c] * inv_diag[c];
            x[c] = xc;
            let lc = &data[c * K..(c + 1) * K];
            for (xi, li) in x[c + 1..r].iter_mut().zip(&lc[c + 1..r]) {
                *xi -= *li * xc;
            }
        }
        for v in &x[j..r] {
            fro += *v * *v;
        }
    }
    fro
}

/// `(L⁻¹)ᵀ L⁻¹ b` in place, for `linv = L⁻¹` from [`invert_lower`].
pub(crate) fn apply_inverse<T: Real, const K: usize>(
    linv: &SMatrix<T, K, K>,
    r: usize,
    b: &mut [T; K],
) {
    let data = linv.as_slice();
    let mut y = [T::zero(); K];
    for j in 0..r {
        let bj = b[j];
        let cj = &data[j * K..(j + 1) * K];
        for (yi, li) in y[j..r].iter_mut().zip(&cj[j..r]) {
            *yi += *li * bj;
        }
    }
    for j in 0..r {
        let cj = &data[j * K..(j + 1) * K];
        let mut s = T::zero();
        for (yi, li) in y[j..r].iter().zip(&cj[j..r]) {
            s += *li * *yi;
        }
        b[j] = s;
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
        eliminate(a, k, j, d);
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
