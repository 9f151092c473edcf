//! Velocity saturation carried from level to level, as the authors' library does it.

use nalgebra::SVector;

use crate::error::{Error, Result};
use crate::scalar::Real;

/// Per-component bounds on `y`, and the budget left to lower levels.
///
/// After each level its increment `Δy` is scaled uniformly (its direction kept) so that it
/// fits the remaining budget; the budget then shrinks by `Δy` but never below `floor` times
/// the original bound, so lower levels keep some authority (the authors use `floor = 0.1`).
/// With `floor > 0` the sum may leave the bounds by up to `floor` per level, so
/// [`Solver::finish`](super::Solver::finish) scales the final `y` uniformly into the
/// original bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Saturation<T, const N: usize> {
    lower: SVector<T, N>,
    upper: SVector<T, N>,
    lo: SVector<T, N>,
    hi: SVector<T, N>,
    floor: T,
}

impl<T: Real, const N: usize> Saturation<T, N> {
    pub(crate) fn new(lower: &SVector<T, N>, upper: &SVector<T, N>, floor: T) -> Result<Self> {
        for i in 0..N {
            let (l, u) = (lower[i], upper[i]);
            if !(l <= T::zero()) {
                return Err(Error::InvalidParameter {
                    name: "lower",
                    value: l.to_f64(),
                    expected: "a lower bound <= 0 (or -inf) for every component",
                });
            }
            if !(u >= T::zero()) {
                return Err(Error::InvalidParameter {
                    name: "upper",
                    value: u.to_f64(),
                    expected: "an upper bound >= 0 (or +inf) for every component",
                });
            }
        }
        if !(floor >= T::zero() && floor <= T::one()) {
            return Err(Error::InvalidParameter {
                name: "floor",
                value: floor.to_f64(),
                expected: "a budget floor in [0, 1]",
            });
        }
        Ok(Self {
            lower: *lower,
            upper: *upper,
            lo: *lower,
            hi: *upper,
            floor,
        })
    }

    pub(crate) fn reset(&mut self) {
        self.lo = self.lower;
        self.hi = self.upper;
    }

    /// The largest factor in `[0, 1]` that keeps every component of `d` within `[lo, hi]`.
    fn factor(d: &SVector<T, N>, lo: &SVector<T, N>, hi: &SVector<T, N>) -> T {
        let mut factor = T::one();
        for i in 0..N {
            let f = if d[i] > hi[i] {
                (hi[i] / d[i]).abs()
            } else if d[i] < lo[i] {
                (lo[i] / d[i]).abs()
            } else {
                T::one()
            };
            if f < factor {
                factor = f;
            }
        }
        factor
    }

    /// Scales `dy` into the remaining budget and spends it; returns the factor applied.
    pub(crate) fn limit(&mut self, dy: &mut SVector<T, N>) -> T {
        let factor = Self::factor(dy, &self.lo, &self.hi);
        if factor < T::one() {
            *dy *= factor;
        }
        for i in 0..N {
            if self.upper[i].finite() {
                let h = self.hi[i] - dy[i];
                let f = self.floor * self.upper[i];
                self.hi[i] = if h > f { h } else { f };
            }
            if self.lower[i].finite() {
                let l = self.lo[i] - dy[i];
                let f = self.floor * self.lower[i];
                self.lo[i] = if l < f { l } else { f };
            }
        }
        factor
    }

    /// Scales `y` uniformly into the original bounds.
    pub(crate) fn clamp(&self, y: &mut SVector<T, N>) {
        let factor = Self::factor(y, &self.lower, &self.upper);
        if factor < T::one() {
            *y *= factor;
        }
    }
}
