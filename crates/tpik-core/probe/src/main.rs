//! Links tpik-core into a bare-metal Cortex-M4F binary with no allocator and its own panic
//! handler, and runs one solve of a 13-DOF hierarchy in f32.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::panic::PanicInfo;

use nalgebra::{SMatrix, SVector};
use tpik_core::{Params, Solver};

/// Parks the core: with no runtime there is nowhere to report to.
fn halt() -> ! {
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    halt()
}

/// The entry point (no runtime crate: the probe only has to link).
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    let Ok(params) = Params::<f32>::icat(1e-3, 1e-4, 1.0) else {
        halt()
    };
    let mut solver = Solver::<f32, 13>::new(params);
    let j = black_box(SMatrix::<f32, 6, 13>::from_fn(|i, k| {
        ((i * 13 + k) % 7) as f32 - 3.0
    }));
    let a = black_box(SVector::<f32, 6>::repeat(1.0));
    let x = black_box(SVector::<f32, 6>::repeat(0.1));
    solver.reset();
    let ok =
        solver.level(&j, &a, &x).is_ok() && solver.least_priority(&SVector::repeat(1.0)).is_ok();
    let y = solver.finish();
    black_box((ok, y.map(|y| y[0]).unwrap_or(0.0)));
    halt()
}
