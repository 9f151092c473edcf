//! The firmware: on a Cortex-M4F (QEMU's mps2-an386), builds the TRIDENT controller from the
//! generated code, steps it through the embedded states of the kinematic mission (a plain
//! pass, then one with the arm-vehicle coordination), and prints through semihosting, for
//! each step, the SysTick ticks it took and `y` as the bits of each component (exact);
//! then the stack's high-water mark. No allocator, its own panic handler.
//!
//! On the host the same binary prints the host's `y` in the same format (no ticks), for
//! reading side by side (computed with the system's libm; `tests/qemu.rs`, which makes the
//! comparison, computes with the firmware's).
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]

/// The scalar the controller runs in: `f32` on the M4F's single-precision FPU (`f64` would
/// be software floating point there; feature `f64` builds it for measurement).
#[cfg(not(feature = "f64"))]
type Scalar = f32;
#[cfg(feature = "f64")]
type Scalar = f64;

/// The exact bits of a component, in hexadecimal.
fn bits(x: Scalar) -> u64 {
    #[cfg(not(feature = "f64"))]
    return u64::from(x.to_bits());
    #[cfg(feature = "f64")]
    return x.to_bits();
}

/// Hex digits of one component.
const DIGITS: usize = core::mem::size_of::<Scalar>() * 2;

#[cfg(not(target_os = "none"))]
fn main() {
    use std::fmt::Write as _;
    println!(
        "tpik-firmware host scalar={} fingerprint={:#018x} states={}",
        core::any::type_name::<Scalar>(),
        tpik_firmware::states::FINGERPRINT,
        tpik_firmware::states::STATES.len()
    );
    let result = tpik_firmware::run::<Scalar>(|pass, k, y| {
        let mut line = format!("y {} {k}", pass.name());
        for v in y.iter() {
            write!(line, " {:0w$x}", bits(*v), w = DIGITS).unwrap();
        }
        println!("{line}");
    });
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    println!("done");
}

#[cfg(target_os = "none")]
mod firmware {
    use core::fmt::Write as _;
    use core::mem::MaybeUninit;
    use core::panic::PanicInfo;

    use cortex_m::peripheral::SYST;
    use cortex_m::peripheral::syst::SystClkSource;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hio, hprintln};
    use nalgebra::SVector;
    use tpik_core::controller::Input;
    use tpik_firmware::{Measured, PASSES, states, trident};

    use super::{DIGITS, Scalar, bits};

    /// What cortex-m-rt's `paint-stack` fills the stack with before `main`.
    const PAINT: u32 = cortex_m_rt::STACK_PAINT_VALUE;

    unsafe extern "C" {
        /// The top of the stack (cortex-m-rt's link.x: the end of RAM).
        static _stack_start: u32;
        /// The lowest address the stack may reach (the end of .bss and .uninit).
        static _stack_end: u32;
    }

    fn stack_bounds() -> (usize, usize) {
        // only the symbols' addresses are taken, never their values
        (
            &raw const _stack_end as usize,
            &raw const _stack_start as usize,
        )
    }

    /// Bytes of the stack ever written: from the top down to the lowest word that no longer
    /// holds the paint.
    fn high_water() -> usize {
        let (bottom, top) = stack_bounds();
        let mut p = bottom;
        // SAFETY: [bottom, top) is the stack region, word aligned, always mapped.
        while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
            p += 4;
        }
        top - p
    }

    /// Paints the free stack again (from its lowest address to a little below the current
    /// stack pointer), so that a later [`high_water`] measures what ran since.
    #[inline(never)]
    fn repaint() {
        let (bottom, _) = stack_bounds();
        let sp = cortex_m::register::msp::read() as usize - 64;
        let mut p = bottom;
        while p < sp {
            // SAFETY: below the stack pointer, nothing lives (no interrupts are enabled).
            unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
            p += 4;
        }
    }

    /// Stops QEMU with the given outcome.
    fn exit(ok: bool) -> ! {
        debug::exit(if ok {
            debug::EXIT_SUCCESS
        } else {
            debug::EXIT_FAILURE
        });
        loop {
            cortex_m::asm::bkpt();
        }
    }

    #[panic_handler]
    fn panic(info: &PanicInfo) -> ! {
        hprintln!("panic: {}", info);
        exit(false)
    }

    /// SysTick ticks between two readings of its down-counter (24 bits).
    fn ticks(before: u32, after: u32) -> u32 {
        before.wrapping_sub(after) & 0x00FF_FFFF
    }

    /// Exactly `2 n` instructions (`subs`, `bne`), to calibrate the ticks.
    #[inline(always)]
    fn spin(n: u32) {
        // SAFETY: a register-only loop.
        unsafe {
            core::arch::asm!("1:", "subs {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
        }
    }

    /// One controller step between two readings of the SysTick: its `y` and its ticks.
    /// Never inlined, so that nothing of the caller moves inside the timed span (and so that
    /// an execution trace can tell the step's instructions by their call).
    #[inline(never)]
    fn timed_step(
        c: &mut trident::Stack<Scalar>,
        input: &Input<'_, Scalar>,
    ) -> (tpik_core::Result<SVector<Scalar, { trident::N }>>, u32) {
        let t0 = SYST::get_current();
        let result = c.step(input).map(|o| o.y);
        let t1 = SYST::get_current();
        (result, ticks(t0, t1))
    }

    /// Builds the controller into `slot`, in place (`Controller::new_in`: no controller-sized
    /// temporary). Apart from `main`, so that the construction's own temporaries (the model,
    /// one solver matrix at a time) leave the stack before the steps.
    #[inline(never)]
    fn build(
        slot: &'static mut MaybeUninit<trident::Stack<Scalar>>,
    ) -> tpik_core::Result<&'static mut trident::Stack<Scalar>> {
        let model = trident::model::<Scalar>()?;
        let c = trident::Stack::new_in(slot, model.clone(), trident::params()?)?;
        trident::configure(c, &model)?;
        Ok(c)
    }

    /// A line of output assembled on the stack: one semihosting call per line.
    struct Line {
        buf: [u8; 320],
        len: usize,
    }

    impl Line {
        const fn new() -> Self {
            Self {
                buf: [0; 320],
                len: 0,
            }
        }
    }

    impl core::fmt::Write for Line {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            let b = s.as_bytes();
            let end = self.len + b.len();
            if end > self.buf.len() {
                return Err(core::fmt::Error);
            }
            self.buf[self.len..end].copy_from_slice(b);
            self.len = end;
            Ok(())
        }
    }

    #[entry]
    fn main() -> ! {
        // in .bss (cortex-m-rt makes an entry's `static mut` a `&'static mut`): the
        // controller's memory is RAM of its own, apart from the stack its steps use
        static mut CONTROLLER: MaybeUninit<trident::Stack<Scalar>> = MaybeUninit::uninit();
        let Some(cp) = cortex_m::Peripherals::take() else {
            exit(false)
        };
        let mut syst = cp.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();

        hprintln!(
            "tpik-firmware target=thumbv7em-none-eabihf scalar={} fingerprint={:#018x} states={}",
            core::any::type_name::<Scalar>(),
            states::FINGERPRINT,
            states::STATES.len()
        );
        // the timer's rate in instructions (with -icount shift=0: 40 a tick at 25 MHz)
        let t0 = SYST::get_current();
        spin(500_000);
        let t1 = SYST::get_current();
        hprintln!("calibrate instructions=1000000 ticks={}", ticks(t0, t1));

        let c = match build(CONTROLLER) {
            Ok(c) => c,
            Err(e) => {
                hprintln!("error: building the controller: {}", e);
                exit(false)
            }
        };
        let construction = high_water();
        repaint();
        let main_frame = stack_bounds().1 - cortex_m::register::msp::read() as usize;
        let Ok(mut out) = hio::hstdout() else {
            exit(false)
        };
        let mut ok = true;
        for pass in PASSES {
            for (k, s) in states::STATES.iter().enumerate() {
                let m = Measured::<Scalar>::new(s);
                let (result, elapsed) = timed_step(c, &m.input(pass));
                match result {
                    Ok(y) => {
                        let mut line = Line::new();
                        let _ = write!(line, "y {} {k} ticks={elapsed}", pass.name());
                        for v in y.iter() {
                            let _ = write!(line, " {:0w$x}", bits(*v), w = DIGITS);
                        }
                        let _ = writeln!(line);
                        let _ = out.write_all(&line.buf[..line.len]);
                    }
                    Err(e) => {
                        hprintln!("error: {} state {}: {}", pass.name(), k, e);
                        ok = false;
                    }
                }
            }
        }
        let steps = high_water();
        hprintln!(
            "stack construction={} steps={} main={} controller={}",
            construction,
            steps,
            main_frame,
            core::mem::size_of::<trident::Stack<Scalar>>()
        );
        hprintln!("done");
        exit(ok)
    }
}
