//! Activation functions (the paper's section 3.3) and the reference rate of eq. (10).
//!
//! An inequality objective on a scalar error σ is active (α = 1) outside its validity
//! interval, inactive (α = 0) well inside it, and passes through a raised-cosine transition
//! band in between, so the velocity reference stays continuous as the task comes and goes.

use crate::error::{Error, Input, Result};
use crate::scalar::Real;

/// The decreasing raised-cosine bell on `[x0, x1]` (the authors' convention): 1 for
/// `x <= x0`, 0 for `x >= x1`, `½cos(π(x - x0)/(x1 - x0)) + ½` in between.
/// `x0 < x1` and finite `x` are the caller's to guarantee.
#[inline]
pub(crate) fn decreasing_bell<T: Real>(x: T, x0: T, x1: T) -> T {
    if x <= x0 {
        T::one()
    } else if x >= x1 {
        T::zero()
    } else {
        let arg = (x - x0) / (x1 - x0) * T::pi();
        T::lit(0.5) * arg.cos() + T::lit(0.5)
    }
}

/// The increasing bell, `1 - decreasing_bell`.
#[inline]
pub(crate) fn increasing_bell<T: Real>(x: T, x0: T, x1: T) -> T {
    T::one() - decreasing_bell(x, x0, x1)
}

fn check_value<T: Real>(x: T) -> Result<T> {
    if x.finite() {
        Ok(x)
    } else {
        Err(Error::NonFinite {
            level: None,
            input: Input::Value,
            row: 0,
            col: 0,
        })
    }
}

/// A smooth transition band `[x0, x1]`: the building block of every activation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bell<T> {
    x0: T,
    x1: T,
}

impl<T: Real> Bell<T> {
    /// A band from `x0` to `x1`; both finite and `x0 < x1`.
    pub fn new(x0: T, x1: T) -> Result<Self> {
        let x0 = crate::error::finite_param("x0", x0, "a finite band start")?;
        let x1 = crate::error::finite_param("x1", x1, "a finite band end")?;
        let width = x1 - x0;
        if !(width > T::zero()) || !width.finite() {
            return Err(Error::InvalidParameter {
                name: "x1",
                value: x1.to_f64(),
                expected: "a band end above its start (finite, non-zero width)",
            });
        }
        Ok(Self { x0, x1 })
    }

    /// The band's start.
    pub fn start(&self) -> T {
        self.x0
    }

    /// The band's end.
    pub fn end(&self) -> T {
        self.x1
    }

    /// 0 below the band, 1 above it, a raised cosine in between.
    pub fn increasing(&self, x: T) -> Result<T> {
        Ok(increasing_bell(check_value(x)?, self.x0, self.x1))
    }

    /// 1 below the band, 0 above it, a raised cosine in between.
    pub fn decreasing(&self, x: T) -> Result<T> {
        Ok(decreasing_bell(check_value(x)?, self.x0, self.x1))
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind<T> {
    AtMost(Bell<T>),
    AtLeast(Bell<T>),
    Between(Bell<T>, Bell<T>),
}

/// A scalar inequality objective with its transition band: `σ ≤ σᴹ`, `σ ≥ σₘ`, or
/// `σₘ ≤ σ ≤ σᴹ` (the paper's eqs. 1-4).
///
/// For `σ ≤ σᴹ` with band `b`, α rises from 0 at `σᴹ - b` to 1 at `σᴹ`, and the reference
/// rate drives σ back to `σᴹ - b`, the point where the task lets go; `σ ≥ σₘ` mirrors it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inequality<T> {
    kind: Kind<T>,
}

impl<T: Real> Inequality<T> {
    fn band(band: T) -> Result<T> {
        let band = crate::error::finite_param("band", band, "a finite, positive band width")?;
        if band > T::zero() {
            Ok(band)
        } else {
            Err(Error::InvalidParameter {
                name: "band",
                value: band.to_f64(),
                expected: "a positive band width",
            })
        }
    }

    /// `σ ≤ max`, with a transition band of width `band` below `max`.
    pub fn at_most(max: T, band: T) -> Result<Self> {
        let band = Self::band(band)?;
        let max = crate::error::finite_param("max", max, "a finite upper bound")?;
        Ok(Self {
            kind: Kind::AtMost(Bell::new(max - band, max)?),
        })
    }

    /// `σ ≥ min`, with a transition band of width `band` above `min`.
    pub fn at_least(min: T, band: T) -> Result<Self> {
        let band = Self::band(band)?;
        let min = crate::error::finite_param("min", min, "a finite lower bound")?;
        Ok(Self {
            kind: Kind::AtLeast(Bell::new(min, min + band)?),
        })
    }

    /// `min ≤ σ ≤ max`, with a band inside each bound; the two bands may not overlap.
    pub fn between(min: T, max: T, band: T) -> Result<Self> {
        let band = Self::band(band)?;
        let min = crate::error::finite_param("min", min, "a finite lower bound")?;
        let max = crate::error::finite_param("max", max, "a finite upper bound")?;
        if !(min + band <= max - band) {
            return Err(Error::InvalidParameter {
                name: "max",
                value: max.to_f64(),
                expected: "max - band >= min + band (the two transition bands may not overlap)",
            });
        }
        Ok(Self {
            kind: Kind::Between(Bell::new(min, min + band)?, Bell::new(max - band, max)?),
        })
    }

    /// The activation α(σ) ∈ [0, 1]: 1 outside the validity interval, 0 well inside.
    pub fn activation(&self, sigma: T) -> Result<T> {
        let s = check_value(sigma)?;
        Ok(match self.kind {
            Kind::AtMost(b) => increasing_bell(s, b.x0, b.x1),
            Kind::AtLeast(b) => decreasing_bell(s, b.x0, b.x1),
            Kind::Between(lo, hi) => {
                decreasing_bell(s, lo.x0, lo.x1) + increasing_bell(s, hi.x0, hi.x1)
            }
        })
    }

    /// The point σ° the reference drives σ to: the inner edge of the nearest band.
    pub fn target(&self, sigma: T) -> Result<T> {
        let s = check_value(sigma)?;
        Ok(match self.kind {
            Kind::AtMost(b) => b.x0,
            Kind::AtLeast(b) => b.x1,
            Kind::Between(lo, hi) => {
                if s - lo.x1 < hi.x0 - s {
                    lo.x1
                } else {
                    hi.x0
                }
            }
        })
    }

    /// The reference rate of eq. (10), `σ̇̄ = -γ(σ - σ°)β(σ)`, with β = 1 only on the side
    /// of σ° the objective pushes away from: zero wherever the task lets go.
    pub fn reference_rate(&self, sigma: T, gain: T) -> Result<T> {
        let gain = crate::error::finite_param("gain", gain, "a finite, non-negative gain")?;
        if gain < T::zero() {
            return Err(Error::InvalidParameter {
                name: "gain",
                value: gain.to_f64(),
                expected: "a non-negative gain",
            });
        }
        let s = check_value(sigma)?;
        let target = self.target(s)?;
        let outside = match self.kind {
            Kind::AtMost(_) => s > target,
            Kind::AtLeast(_) => s < target,
            Kind::Between(lo, hi) => s < lo.x1 || s > hi.x0,
        };
        let rate = if outside {
            -gain * (s - target)
        } else {
            T::zero()
        };
        if rate.finite() {
            Ok(rate)
        } else {
            Err(Error::InvalidParameter {
                name: "gain",
                value: gain.to_f64(),
                expected: "a gain whose product with the error stays finite",
            })
        }
    }
}

/// The reference rate of an equality objective (eq. 10 with β ≡ 1, eq. 12 per component):
/// `-γ(σ - σ°)`.
pub fn equality_rate<T: Real>(sigma: T, target: T, gain: T) -> Result<T> {
    let gain = crate::error::finite_param("gain", gain, "a finite, non-negative gain")?;
    let s = check_value(sigma)?;
    let t = check_value(target)?;
    let rate = -gain * (s - t);
    if gain >= T::zero() && rate.finite() {
        Ok(rate)
    } else {
        Err(Error::InvalidParameter {
            name: "gain",
            value: gain.to_f64(),
            expected: "a non-negative gain whose product with the error stays finite",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bell_endpoints_and_midpoint() {
        let b = Bell::new(1.0_f64, 3.0).unwrap();
        assert_eq!(b.decreasing(0.5).unwrap(), 1.0);
        assert_eq!(b.decreasing(3.5).unwrap(), 0.0);
        assert!((b.decreasing(2.0).unwrap() - 0.5).abs() < 1e-15);
        assert!((b.increasing(2.5).unwrap() - (1.0 - b.decreasing(2.5).unwrap())).abs() < 1e-15);
        assert!(Bell::new(1.0_f64, 1.0).is_err());
        assert!(b.increasing(f64::NAN).is_err());
    }

    #[test]
    fn at_most_activation_and_reference() {
        let ineq = Inequality::at_most(1.0_f64, 0.2).unwrap();
        assert_eq!(ineq.activation(0.7).unwrap(), 0.0);
        assert_eq!(ineq.activation(1.1).unwrap(), 1.0);
        assert!((ineq.activation(0.9).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(ineq.reference_rate(0.7, 2.0).unwrap(), 0.0);
        assert!((ineq.reference_rate(1.0, 2.0).unwrap() + 0.4).abs() < 1e-12);
    }

    #[test]
    fn between_uses_nearest_band() {
        let ineq = Inequality::between(0.0_f64, 1.0, 0.1).unwrap();
        assert_eq!(ineq.activation(0.5).unwrap(), 0.0);
        assert_eq!(ineq.activation(-0.5).unwrap(), 1.0);
        assert_eq!(ineq.activation(1.5).unwrap(), 1.0);
        assert!(ineq.reference_rate(-0.5, 1.0).unwrap() > 0.0);
        assert!(ineq.reference_rate(1.5, 1.0).unwrap() < 0.0);
        assert!(Inequality::between(0.0_f64, 0.1, 0.1).is_err());
    }
}
