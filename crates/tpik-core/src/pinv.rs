//! Regularized pseudo-inverses as stand-alone functions (the solver applies the same
//! formulas through their structure, without forming these matrices).

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, Input, Result};
use crate::linalg::eigen;
use crate::regularization::Regularization;
use crate::scalar::Real;

/// Eq. (17): the regularized pseudo-inverse of the activated row `α h`,
/// `α hᵀ / (α²‖h‖² + (1 - α) + p̄(α²‖h‖²))`; with `α = 1` it is eq. (15).
pub fn row<T: Real, const N: usize>(
    h: &SMatrix<T, 1, N>,
    alpha: T,
    reg: &Regularization<T>,
) -> Result<SVector<T, N>> {
    for c in 0..N {
        if !h[(0, c)].finite() {
            return Err(Error::NonFinite {
                level: None,
                input: Input::Jacobian,
                row: 0,
                col: c,
            });
        }
    }
    if !(alpha.finite() && alpha >= T::zero() && alpha <= T::one()) {
        return Err(Error::InvalidParameter {
            name: "alpha",
            value: alpha.to_f64(),
            expected: "an activation in [0, 1]",
        });
    }
    let s = h.norm_squared();
    if !s.finite() {
        return Err(Error::Overflow { level: 0 });
    }
    Ok(h.transpose() * reg.paper(s, alpha))
}

/// iCAT's regularized pseudo-inverse `P(M) = V diag(σᵢ / (σᵢ² + p(σᵢ))) Uᵀ` of a symmetric
/// matrix (REFERENCE §1.2), singular values `σᵢ <= 1e-8` dropped, computed by a bounded
/// symmetric eigen-decomposition (`σᵢ = |λᵢ|`, `Uᵀ = sign(Λ) Vᵀ`).
pub fn symmetric<T: Real, const K: usize>(
    m: &SMatrix<T, K, K>,
    reg: &Regularization<T>,
) -> Result<SMatrix<T, K, K>> {
    let mut norm = T::zero();
    for c in 0..K {
        for r in 0..K {
            let v = m[(r, c)];
            if !v.finite() {
                return Err(Error::NonFinite {
                    level: None,
                    input: Input::Value,
                    row: r,
                    col: c,
                });
            }
            if v.abs() > norm {
                norm = v.abs();
            }
        }
    }
    let tol = T::lit(1e3) * T::EPSILON * norm;
    for c in 0..K {
        for r in c + 1..K {
            if (m[(r, c)] - m[(c, r)]).abs() > tol {
                return Err(Error::InvalidParameter {
                    name: "m",
                    value: (m[(r, c)] - m[(c, r)]).to_f64(),
                    expected: "a symmetric matrix",
                });
            }
        }
    }
    let mut v = SMatrix::<T, K, K>::zeros();
    let mut lambda = [T::zero(); K];
    if !eigen::symmetric(m, K, &mut v, &mut lambda) {
        return Err(Error::NotConverged { level: 0 });
    }
    let mut out = SMatrix::<T, K, K>::zeros();
    for c in 0..K {
        let l = lambda[c];
        let g = if l >= T::zero() {
            reg.icat(l)
        } else {
            -reg.icat(-l)
        };
        if g != T::zero() {
            let vc = v.column(c).into_owned();
            out.ger(g, &vc, &vc, T::one());
        }
    }
    if out.iter().all(|x| x.finite()) {
        Ok(out)
    } else {
        Err(Error::Overflow { level: 0 })
    }
}
