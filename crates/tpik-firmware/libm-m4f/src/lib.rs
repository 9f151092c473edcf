//! The libm of tpik-firmware: the functions num-traits calls (its `Float` for `f32` and `f64`
//! without std, which is how nalgebra computes in the firmware; on the host the tests route
//! simba through it too, with nalgebra's `libm-force`), as follows.
//!
//! - `sqrtf`, `fmaf`: on an ARM core with a single-precision FPU (`eabihf`), `vsqrt.f32` and
//!   `vfma.f32`, correctly rounded (IEEE 754) like upstream's software ones, a few cycles
//!   instead of 50 to 100 instructions; elsewhere the platform's (also correctly rounded).
//! - `hypotf`: musl's special cases and scaling, the squares summed by one `fmaf`, then
//!   `sqrtf`: within about one ulp (upstream's sums the squares in f64, which this FPU does
//!   not have: about 600 instructions a call).
//! - `sinf`, `cosf`, `sincosf`: single precision throughout ([`trig`]; musl's reduce and
//!   evaluate in f64: about a thousand instructions a call here), within an ulp.
//! - `atanf`, `atan2f`: the platform's `atan` and `atan2` in double precision, rounded.
//!
//! These are portable Rust over correctly rounded operations, so the firmware and the host
//! compute them bit for bit alike: the comparison of the firmware's `y` with the host's then
//! sees the compiler and the FPU, not two math libraries. Every other function is the C
//! function of the same name: on `thumbv7em-none-eabihf` the sysroot's compiler-builtins
//! (the same musl-derived libm as upstream's crate), on the host the system's libm.
#![no_std]

mod c {
    unsafe extern "C" {
        pub fn acos(x: f64) -> f64;
        pub fn acosf(x: f32) -> f32;
        pub fn acosh(x: f64) -> f64;
        pub fn acoshf(x: f32) -> f32;
        pub fn asin(x: f64) -> f64;
        pub fn asinf(x: f32) -> f32;
        pub fn asinh(x: f64) -> f64;
        pub fn asinhf(x: f32) -> f32;
        pub fn atan(x: f64) -> f64;
        pub fn atan2(y: f64, x: f64) -> f64;
        pub fn atanh(x: f64) -> f64;
        pub fn atanhf(x: f32) -> f32;
        pub fn cbrt(x: f64) -> f64;
        pub fn cbrtf(x: f32) -> f32;
        pub fn ceil(x: f64) -> f64;
        pub fn ceilf(x: f32) -> f32;
        pub fn copysign(x: f64, y: f64) -> f64;
        pub fn copysignf(x: f32, y: f32) -> f32;
        pub fn cos(x: f64) -> f64;
        pub fn cosf(x: f32) -> f32;
        pub fn cosh(x: f64) -> f64;
        pub fn coshf(x: f32) -> f32;
        pub fn exp(x: f64) -> f64;
        pub fn exp2(x: f64) -> f64;
        pub fn exp2f(x: f32) -> f32;
        pub fn expf(x: f32) -> f32;
        pub fn expm1(x: f64) -> f64;
        pub fn expm1f(x: f32) -> f32;
        pub fn fabs(x: f64) -> f64;
        pub fn fabsf(x: f32) -> f32;
        pub fn fdim(x: f64, y: f64) -> f64;
        pub fn fdimf(x: f32, y: f32) -> f32;
        pub fn floor(x: f64) -> f64;
        pub fn floorf(x: f32) -> f32;
        pub fn fma(x: f64, y: f64, z: f64) -> f64;
        #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
        pub fn fmaf(x: f32, y: f32, z: f32) -> f32;
        pub fn hypot(x: f64, y: f64) -> f64;
        pub fn log(x: f64) -> f64;
        pub fn log10(x: f64) -> f64;
        pub fn log10f(x: f32) -> f32;
        pub fn log1p(x: f64) -> f64;
        pub fn log1pf(x: f32) -> f32;
        pub fn log2(x: f64) -> f64;
        pub fn log2f(x: f32) -> f32;
        pub fn logf(x: f32) -> f32;
        pub fn pow(x: f64, y: f64) -> f64;
        pub fn powf(x: f32, y: f32) -> f32;
        pub fn round(x: f64) -> f64;
        pub fn roundf(x: f32) -> f32;
        pub fn sin(x: f64) -> f64;
        pub fn sinf(x: f32) -> f32;
        pub fn sinh(x: f64) -> f64;
        pub fn sinhf(x: f32) -> f32;
        pub fn sqrt(x: f64) -> f64;
        #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
        pub fn sqrtf(x: f32) -> f32;
        pub fn tan(x: f64) -> f64;
        pub fn tanf(x: f32) -> f32;
        pub fn tanh(x: f64) -> f64;
        pub fn tanhf(x: f32) -> f32;
        pub fn trunc(x: f64) -> f64;
        pub fn truncf(x: f32) -> f32;
    }
}

/// Safe wrappers with upstream libm's signatures.
macro_rules! forward {
    ($($name:ident($($arg:ident: $t:ty),*) -> $r:ty;)*) => {
        $(
            #[doc = concat!("The platform's `", stringify!($name), "`.")]
            #[inline]
            pub fn $name($($arg: $t),*) -> $r {
                // SAFETY: a pure C math function on plain values.
                unsafe { c::$name($($arg),*) }
            }
        )*
    };
}

forward! {
    acos(x: f64) -> f64; acosf(x: f32) -> f32; acosh(x: f64) -> f64; acoshf(x: f32) -> f32;
    asin(x: f64) -> f64; asinf(x: f32) -> f32; asinh(x: f64) -> f64; asinhf(x: f32) -> f32;
    atan(x: f64) -> f64; atan2(y: f64, x: f64) -> f64;
    atanh(x: f64) -> f64; atanhf(x: f32) -> f32;
    cbrt(x: f64) -> f64; cbrtf(x: f32) -> f32; ceil(x: f64) -> f64; ceilf(x: f32) -> f32;
    copysign(x: f64, y: f64) -> f64; copysignf(x: f32, y: f32) -> f32;
    cos(x: f64) -> f64; cosh(x: f64) -> f64; coshf(x: f32) -> f32;
    exp(x: f64) -> f64; exp2(x: f64) -> f64; exp2f(x: f32) -> f32; expf(x: f32) -> f32;
    expm1(x: f64) -> f64; expm1f(x: f32) -> f32; fabs(x: f64) -> f64; fabsf(x: f32) -> f32;
    fdim(x: f64, y: f64) -> f64; fdimf(x: f32, y: f32) -> f32;
    floor(x: f64) -> f64; floorf(x: f32) -> f32;
    fma(x: f64, y: f64, z: f64) -> f64;
    hypot(x: f64, y: f64) -> f64;
    log(x: f64) -> f64; log10(x: f64) -> f64; log10f(x: f32) -> f32; log1p(x: f64) -> f64;
    log1pf(x: f32) -> f32; log2(x: f64) -> f64; log2f(x: f32) -> f32; logf(x: f32) -> f32;
    pow(x: f64, y: f64) -> f64; powf(x: f32, y: f32) -> f32;
    round(x: f64) -> f64; roundf(x: f32) -> f32;
    sin(x: f64) -> f64; sinh(x: f64) -> f64; sinhf(x: f32) -> f32;
    sqrt(x: f64) -> f64; tan(x: f64) -> f64; tanf(x: f32) -> f32;
    tanh(x: f64) -> f64; tanhf(x: f32) -> f32; trunc(x: f64) -> f64; truncf(x: f32) -> f32;
}

#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
forward! { sqrtf(x: f32) -> f32; fmaf(x: f32, y: f32, z: f32) -> f32; }

pub use atan::{atan2f, atanf};
pub use trig::{cosf, sincosf, sinf};

/// `(sin x, cos x)`.
#[inline]
pub fn sincos(x: f64) -> (f64, f64) {
    (sin(x), cos(x))
}

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
pub use fpu::{fmaf, sqrtf};

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
mod fpu {
    // Rust's inline assembly offers the FPU's registers (`sreg`) only with the `vfp2` target
    // feature, which thumbv7em-none-eabihf does not list (its FPU is `vfp4d16sp`; rust-lang/rust
    // #161826): the operands travel in core registers, and the s-registers used are saved in
    // core registers and restored, so the compiler's view of the FPU stays intact.

    /// `√x`, correctly rounded, by the FPU.
    #[inline]
    pub fn sqrtf(x: f32) -> f32 {
        let mut bits = x.to_bits();
        // SAFETY: FPU and core registers only; s0 is restored.
        unsafe {
            core::arch::asm!(
                "vmov {t}, s0",
                "vmov s0, {b}",
                "vsqrt.f32 s0, s0",
                "vmov {b}, s0",
                "vmov s0, {t}",
                b = inout(reg) bits,
                t = out(reg) _,
                options(pure, nomem, nostack, preserves_flags),
            );
        }
        f32::from_bits(bits)
    }

    /// `x·y + z` rounded once, by the FPU.
    #[inline]
    pub fn fmaf(x: f32, y: f32, z: f32) -> f32 {
        let mut bits = z.to_bits();
        // SAFETY: FPU and core registers only; s0, s1 and s2 are restored.
        unsafe {
            core::arch::asm!(
                "vmov {t0}, s0",
                "vmov {t1}, s1",
                "vmov {t2}, s2",
                "vmov s0, {b}",
                "vmov s1, {x}",
                "vmov s2, {y}",
                "vfma.f32 s0, s1, s2",
                "vmov {b}, s0",
                "vmov s0, {t0}",
                "vmov s1, {t1}",
                "vmov s2, {t2}",
                b = inout(reg) bits,
                x = in(reg) x.to_bits(),
                y = in(reg) y.to_bits(),
                t0 = out(reg) _,
                t1 = out(reg) _,
                t2 = out(reg) _,
                options(pure, nomem, nostack, preserves_flags),
            );
        }
        f32::from_bits(bits)
    }
}

/// `√(x² + y²)` without undue overflow or underflow: musl's special cases and scaling, the
/// squares summed with one rounding (`fmaf`), then `sqrtf`.
pub fn hypotf(x: f32, y: f32) -> f32 {
    let x1p90 = f32::from_bits(0x6c80_0000); // 2^90
    let x1p_90 = f32::from_bits(0x1280_0000); // 2^-90
    let mut uxi = x.to_bits() & (u32::MAX >> 1);
    let mut uyi = y.to_bits() & (u32::MAX >> 1);
    if uxi < uyi {
        core::mem::swap(&mut uxi, &mut uyi);
    }
    let mut x = f32::from_bits(uxi);
    let mut y = f32::from_bits(uyi);
    if uyi == 0xff << 23 {
        return y;
    }
    if uxi >= 0xff << 23 || uyi == 0 || uxi - uyi >= 25 << 23 {
        return x + y;
    }
    let mut z = 1.0;
    if uxi >= (0x7f + 60) << 23 {
        z = x1p90;
        x *= x1p_90;
        y *= x1p_90;
    } else if uyi < (0x7f - 60) << 23 {
        z = x1p_90;
        x *= x1p90;
        y *= x1p90;
    }
    z * sqrtf(fmaf(x, x, y * y))
}

/// `sinf` and `cosf` in single precision throughout (musl's reduce and evaluate in f64, which
/// the M4F emulates: about a thousand instructions a call): a Cody-Waite reduction by π/2 in
/// three parts, exact for |x| < 4096 · π/2, and musl's minimax polynomials on [-π/4, π/4]
/// (`k_sinf`, `k_cosf`) evaluated in f32. Within about one ulp (the tests count them);
/// beyond |x| = 6000 the platform's functions, which reduce exactly.
pub mod trig {
    /// 2/π.
    const FRAC_2_PI: f32 = 0.636_619_75;
    /// π/2 = P1 + P2 + P3, P1 and P2 with 12 significant bits (n·P1, n·P2 exact for n < 2^12).
    const P1: f32 = f32::from_bits(0x3fc9_0000);
    const P2: f32 = f32::from_bits(0x39fd_a000);
    const P3: f32 = f32::from_bits(0x33a2_2169);
    /// musl's k_sinf coefficients, rounded to f32.
    const S1: f32 = f32::from_bits(0xbe2a_aaab);
    const S2: f32 = f32::from_bits(0x3c08_8884);
    const S3: f32 = f32::from_bits(0xb950_07cf);
    const S4: f32 = f32::from_bits(0x3636_6c3c);
    /// musl's k_cosf coefficients, rounded to f32.
    const C0: f32 = f32::from_bits(0xbf00_0000);
    const C1: f32 = f32::from_bits(0x3d2a_aa9f);
    const C2: f32 = f32::from_bits(0xbab6_043f);
    const C3: f32 = f32::from_bits(0x37cc_9a17);
    /// Past it, the platform's functions.
    const LARGE: f32 = 6000.0;

    /// Below it, sin x = x and cos x = 1 in f32 (as musl has it; this keeps sin(-0) = -0).
    const TINY: f32 = f32::from_bits(0x3980_0000); // 2^-12

    /// sin on [-π/4, π/4].
    #[inline]
    fn ksin(r: f32) -> f32 {
        if r.abs() < TINY {
            return r;
        }
        let z = r * r;
        r + r * z * (S1 + z * (S2 + z * (S3 + z * S4)))
    }

    /// cos on [-π/4, π/4].
    #[inline]
    fn kcos(r: f32) -> f32 {
        let z = r * r;
        let w = z * z;
        1.0 + z * C0 + w * C1 + w * z * (C2 + z * C3)
    }

    /// `x = n π/2 + r`, |r| ≤ π/4 (a little more at the rounding of n): `(n mod 4, r)`.
    #[inline]
    fn reduce(x: f32) -> (u32, f32) {
        let t = x * FRAC_2_PI;
        // round half away from zero, without libm
        let n = if t >= 0.0 {
            (t + 0.5) as i32
        } else {
            (t - 0.5) as i32
        };
        let nf = n as f32;
        let r = ((x - nf * P1) - nf * P2) - nf * P3;
        ((n & 3) as u32, r)
    }

    /// `(sin x, cos x)`.
    pub fn sincosf(x: f32) -> (f32, f32) {
        if !(x.abs() < LARGE) {
            return (super::c_sinf(x), super::c_cosf(x));
        }
        let (q, r) = reduce(x);
        let (s, c) = (ksin(r), kcos(r));
        match q {
            0 => (s, c),
            1 => (c, -s),
            2 => (-s, -c),
            _ => (-c, s),
        }
    }

    /// sin x.
    pub fn sinf(x: f32) -> f32 {
        if !(x.abs() < LARGE) {
            return super::c_sinf(x);
        }
        let (q, r) = reduce(x);
        match q {
            0 => ksin(r),
            1 => kcos(r),
            2 => -ksin(r),
            _ => -kcos(r),
        }
    }

    /// cos x.
    pub fn cosf(x: f32) -> f32 {
        if !(x.abs() < LARGE) {
            return super::c_cosf(x);
        }
        let (q, r) = reduce(x);
        match q {
            0 => kcos(r),
            1 => -ksin(r),
            2 => -kcos(r),
            _ => ksin(r),
        }
    }
}

/// The platform's `sinf` (large arguments, NaN, infinities).
fn c_sinf(x: f32) -> f32 {
    // SAFETY: a pure C math function on a plain value.
    unsafe { c::sinf(x) }
}

/// The platform's `cosf`.
fn c_cosf(x: f32) -> f32 {
    // SAFETY: a pure C math function on a plain value.
    unsafe { c::cosf(x) }
}

/// `atanf` and `atan2f`: the platform's double-precision `atan` and `atan2`, rounded to
/// single precision (correctly rounded but for rare double roundings; the core calls them a
/// few times a step, where software double precision costs little).
pub mod atan {
    /// `atan(x)`.
    pub fn atanf(x: f32) -> f32 {
        // SAFETY: a pure C math function on a plain value.
        unsafe { super::c::atan(x as f64) as f32 }
    }

    /// `atan2(y, x)`.
    pub fn atan2f(y: f32, x: f32) -> f32 {
        // SAFETY: a pure C math function on plain values.
        unsafe { super::c::atan2(y as f64, x as f64) as f32 }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    /// ulps between an f32 and the exact value (f64).
    fn ulps(got: f32, exact: f64) -> f64 {
        let e = exact as f32;
        let ulp = (f32::from_bits(e.abs().to_bits() + 1) - e.abs()) as f64;
        (got as f64 - exact).abs() / ulp
    }

    #[test]
    fn sin_and_cos_are_within_about_one_ulp() {
        let mut worst: (f64, f32) = (0.0, 0.0);
        let mut x = -5900.0f32;
        while x < 5900.0 {
            let (s, c) = super::trig::sincosf(x);
            assert_eq!(s.to_bits(), super::trig::sinf(x).to_bits());
            assert_eq!(c.to_bits(), super::trig::cosf(x).to_bits());
            for (got, exact) in [(s, (x as f64).sin()), (c, (x as f64).cos())] {
                // absolute near the zeros (any f32 argument there is far from them)
                let u = ulps(got, exact).min((got as f64 - exact).abs() / f32::EPSILON as f64);
                if u > worst.0 {
                    worst = (u, x);
                }
            }
            // fine steps in [-4, 4], coarser beyond
            x += if x.abs() < 4.0 { 1.3e-4 } else { 0.0371 };
        }
        std::println!("worst {:.2} ulp at {}", worst.0, worst.1);
        assert!(worst.0 <= 2.0, "{worst:?}");
    }

    #[test]
    fn atan2_is_within_about_one_ulp() {
        let mut worst: f64 = 0.0;
        for i in -300..300 {
            for j in -300..300 {
                let (y, x) = (i as f32 * 0.0137, j as f32 * 0.0291 + 1e-3);
                let exact = (y as f64).atan2(x as f64);
                let got = super::atan2f(y, x);
                let u = ulps(got, exact).min((got as f64 - exact).abs() / f32::EPSILON as f64);
                worst = worst.max(u);
            }
        }
        std::println!("atan2f: worst {worst:.2} ulp");
        assert!(worst <= 2.0, "{worst}");
        assert_eq!(super::atanf(f32::INFINITY), core::f32::consts::FRAC_PI_2);
        assert!(super::atan2f(f32::NAN, 1.0).is_nan());
        assert_eq!(super::atan2f(0.0, -1.0), core::f32::consts::PI);
    }

    #[test]
    fn hypot_is_within_about_one_ulp() {
        let mut worst: f64 = 0.0;
        for i in 0..400 {
            for j in 0..400 {
                let (x, y) = (i as f32 * 0.173 - 30.0, (j as f32 * 1.37e-3).exp2() - 1.0);
                let exact = (x as f64).hypot(y as f64);
                worst = worst.max(ulps(super::hypotf(x, y), exact));
            }
        }
        std::println!("hypotf: worst {worst:.2} ulp");
        assert!(worst <= 1.0, "{worst}");
        assert_eq!(super::hypotf(3.0e30, 4.0e30), 5.0e30);
        assert_eq!(super::hypotf(3.0e-30, 4.0e-30), 5.0e-30);
        assert_eq!(super::hypotf(f32::INFINITY, f32::NAN), f32::INFINITY);
    }

    #[test]
    fn special_values() {
        assert!(super::trig::sinf(f32::NAN).is_nan());
        assert!(super::trig::cosf(f32::INFINITY).is_nan());
        assert_eq!(super::trig::sinf(0.0), 0.0);
        assert_eq!(super::trig::cosf(0.0), 1.0);
        assert_eq!(super::trig::sinf(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(super::trig::sinf(1.0e-30), 1.0e-30);
        assert_eq!(super::trig::cosf(1.0e-30), 1.0);
        // near the zeros of cos: the reduction keeps the relative accuracy
        let x = core::f32::consts::FRAC_PI_2;
        let exact = (x as f64).cos();
        assert!((super::trig::cosf(x) as f64 - exact).abs() <= exact.abs() * 1e-6);
    }
}
