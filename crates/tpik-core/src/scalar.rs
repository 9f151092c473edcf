//! The scalar the core is generic over: `f32` or `f64`.

use nalgebra::RealField;

/// A real scalar the engine computes with: implemented for `f32` and `f64`.
pub trait Real: RealField + Copy + PartialOrd + sealed::Sealed {
    /// The machine epsilon of the type.
    const EPSILON: Self;
    /// Converts an `f64` constant to this type (rounding for `f32`).
    fn lit(x: f64) -> Self;
    /// Widens to `f64` (for error reports).
    fn to_f64(self) -> f64;
    /// `true` when neither NaN nor infinite.
    fn finite(self) -> bool;
}

impl Real for f64 {
    const EPSILON: Self = f64::EPSILON;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

impl Real for f32 {
    const EPSILON: Self = f32::EPSILON;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}
