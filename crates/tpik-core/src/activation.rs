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

    /// The point σ° the reference drives σ to: the inner edge of the nearest band (at the
    /// exact middle of a `between` window, the upper band's).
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
    fn a_between_window_s_target_at_its_exact_middle_is_the_upper_band_s_edge() {
        // bands [0, 1] and [3, 4]: the middle 2 is 1 from both inner edges
        let w = Inequality::between(0.0_f64, 4.0, 1.0).unwrap();
        assert_eq!(w.target(2.0).unwrap(), 3.0);
        assert_eq!(w.target(2.0 - 1e-12).unwrap(), 1.0);
        assert_eq!(w.target(2.0 + 1e-12).unwrap(), 3.0);
    }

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

    /// The raised-cosine bells of REFERENCE §1.2, written out: 1 below `x0`, 0 above `x1`.
    fn bell_down(x: f64, x0: f64, x1: f64) -> f64 {
        if x <= x0 {
            1.0
        } else if x >= x1 {
            0.0
        } else {
            0.5 * (core::f64::consts::PI * (x - x0) / (x1 - x0)).cos() + 0.5
        }
    }

    #[test]
    fn every_window_against_its_closed_form_across_its_range() {
        // σ ≤ 1 (band 0.2), σ ≥ -1 (band 0.3), -1 ≤ σ ≤ 1 (band 0.25), gain 2: activation,
        // target and reference rate of eq. (10) on a grid through every band and edge
        let gain = 2.0;
        let most = Inequality::at_most(1.0_f64, 0.2).unwrap();
        let least = Inequality::at_least(-1.0_f64, 0.3).unwrap();
        let both = Inequality::between(-1.0_f64, 1.0, 0.25).unwrap();
        for k in -300..=300 {
            let s = k as f64 / 200.0;
            // at most: active rising over [0.8, 1], driven down to 0.8 from above it
            let a = 1.0 - bell_down(s, 0.8, 1.0);
            let r = if s > 0.8 { -gain * (s - 0.8) } else { 0.0 };
            assert!(
                (most.activation(s).unwrap() - a).abs() < 1e-12,
                "at most, σ = {s}"
            );
            assert_eq!(most.target(s).unwrap(), 0.8);
            assert!(
                (most.reference_rate(s, gain).unwrap() - r).abs() < 1e-12,
                "σ = {s}"
            );
            // at least: active falling over [-1, -0.7], driven up to -0.7 from below it
            let a = bell_down(s, -1.0, -0.7);
            let r = if s < -0.7 { -gain * (s + 0.7) } else { 0.0 };
            assert!(
                (least.activation(s).unwrap() - a).abs() < 1e-12,
                "at least, σ = {s}"
            );
            assert_eq!(least.target(s).unwrap(), -0.7);
            assert!(
                (least.reference_rate(s, gain).unwrap() - r).abs() < 1e-12,
                "σ = {s}"
            );
            // between: both bands; the target is the inner edge of the nearer one
            let a = bell_down(s, -1.0, -0.75) + 1.0 - bell_down(s, 0.75, 1.0);
            let t = if s < 0.0 { -0.75 } else { 0.75 };
            let r = if !(-0.75..=0.75).contains(&s) {
                -gain * (s - t)
            } else {
                0.0
            };
            assert!(
                (both.activation(s).unwrap() - a).abs() < 1e-12,
                "between, σ = {s}"
            );
            if s != 0.0 {
                assert_eq!(both.target(s).unwrap(), t, "σ = {s}");
            }
            assert!(
                (both.reference_rate(s, gain).unwrap() - r).abs() < 1e-12,
                "σ = {s}"
            );
        }
        // a wider window: 5.4 is nearer the upper band's edge (9, 3.6 away) than the lower's
        // (1, 4.4 away), 4.6 the other way round
        let skew = Inequality::between(0.0_f64, 10.0, 1.0).unwrap();
        assert_eq!(skew.target(5.4).unwrap(), 9.0);
        assert_eq!(skew.target(4.6).unwrap(), 1.0);
    }

    #[test]
    fn reference_gains_zero_negative_and_overflowing() {
        let w = Inequality::at_most(1.0_f64, 0.2).unwrap();
        assert_eq!(w.reference_rate(2.0, 0.0).unwrap(), 0.0);
        assert!(w.reference_rate(2.0, -1.0).is_err());
        assert!(w.reference_rate(2.0, f64::NAN).is_err());
        assert!(w.reference_rate(1e300, 1e300).is_err());
        assert!(w.reference_rate(f64::INFINITY, 1.0).is_err());
        // equality rows: -γ(σ - σ°), any sign of error, a gain >= 0 only
        assert_eq!(equality_rate(3.0_f64, 1.0, 0.5).unwrap(), -1.0);
        assert_eq!(equality_rate(-3.0_f64, 1.0, 0.5).unwrap(), 2.0);
        assert_eq!(equality_rate(3.0_f64, 1.0, 0.0).unwrap(), 0.0);
        assert!(equality_rate(3.0_f64, 1.0, -0.5).is_err());
        assert!(equality_rate(1e300_f64, -1e300, 1e10).is_err());
        assert!(equality_rate(f64::NAN, 1.0, 1.0).is_err());
        assert!(equality_rate(1.0, f64::INFINITY, 1.0).is_err());
    }

    #[test]
    fn a_band_of_zero_or_negative_width_is_named() {
        for band in [0.0, -0.1, f64::NAN] {
            for got in [
                Inequality::at_most(1.0_f64, band),
                Inequality::at_least(1.0, band),
                Inequality::between(0.0, 1.0, band),
            ] {
                match got {
                    Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, "band"),
                    other => panic!("band {band}: {other:?}"),
                }
            }
        }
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
