//! The bell-shaped regularization of the pseudo-inverses (eqs. 15-17 and iCAT's
//! singular-value-oriented form, REFERENCE §1.2).

use crate::error::{Error, Result, finite_param};
use crate::scalar::Real;

/// Eigenvalues of a normal matrix at or below this are treated as zero and dropped (iCAT,
/// as the authors' code does).
pub const DROP: f64 = 1e-8;

/// A raised-cosine bell of height `lambda` on `[0, threshold]`: the regularization `p`.
///
/// `threshold` is compared with eigenvalues of the normal matrix `XᵀX` (squared singular
/// values of `X`) in both of the engine's forms, so `lambda` and `threshold` mean the same in
/// each; the paper's `p̄(‖A‖)` of eq. (15) is this bell evaluated at `‖A‖²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Regularization<T> {
    lambda: T,
    threshold: T,
}

impl<T: Real> Regularization<T> {
    /// `lambda >= 0` and `threshold > 0`, both finite.
    pub fn new(lambda: T, threshold: T) -> Result<Self> {
        let lambda = finite_param("lambda", lambda, "a finite, non-negative bell height")?;
        let threshold = finite_param("threshold", threshold, "a finite, positive threshold")?;
        if lambda < T::zero() {
            return Err(Error::InvalidParameter {
                name: "lambda",
                value: lambda.to_f64(),
                expected: "a non-negative bell height",
            });
        }
        if !(threshold > T::zero()) {
            return Err(Error::InvalidParameter {
                name: "threshold",
                value: threshold.to_f64(),
                expected: "a positive threshold",
            });
        }
        Ok(Self { lambda, threshold })
    }

    /// The bell's height λ.
    pub fn lambda(&self) -> T {
        self.lambda
    }

    /// The bell's support `[0, threshold]`.
    pub fn threshold(&self) -> T {
        self.threshold
    }

    /// `p(s) = λ(½cos(π|s|/th) + ½)` for `|s| <= th`, else 0.
    #[inline]
    pub fn penalty(&self, s: T) -> T {
        let s = s.abs();
        if s <= self.threshold {
            self.lambda * (T::lit(0.5) * (s / self.threshold * T::pi()).cos() + T::lit(0.5))
        } else {
            T::zero()
        }
    }

    /// iCAT's spectral function `g(s) = s / (s² + p(s))`, zero for `s <= 1e-8`: the
    /// regularized pseudo-inverse of a symmetric PSD matrix has eigenvalues `g(sᵢ)`.
    #[inline]
    pub(crate) fn icat(&self, s: T) -> T {
        if s <= T::lit(DROP) {
            T::zero()
        } else {
            s / (s * s + self.penalty(s))
        }
    }

    /// The paper's eq. (17) as a spectral function of `s = ‖h‖²` (or an eigenvalue of `XXᵀ`):
    /// `α / (α²s + (1 - α) + p̄(α²s))`, so that `(αX)^# = Xᵀ f(XXᵀ)`.
    #[inline]
    pub(crate) fn paper(&self, s: T, alpha: T) -> T {
        let s = if s > T::zero() { s } else { T::zero() };
        let x = alpha * alpha * s;
        let d = x + (T::one() - alpha) + self.penalty(x);
        if d > T::zero() { alpha / d } else { T::zero() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bell_shape() {
        let r = Regularization::new(1e-3_f64, 1e-2).unwrap();
        assert_eq!(r.penalty(0.0), 1e-3);
        assert_eq!(r.penalty(2e-2), 0.0);
        assert!((r.penalty(5e-3) - 0.5e-3).abs() < 1e-15);
        assert_eq!(r.icat(1e-9), 0.0);
        assert!((r.icat(0.5) - 2.0).abs() < 1e-15);
        assert!(Regularization::new(1e-3_f64, 0.0).is_err());
        assert!(Regularization::new(-1.0_f64, 1.0).is_err());
        assert!(Regularization::new(f64::NAN, 1.0).is_err());
    }
}
