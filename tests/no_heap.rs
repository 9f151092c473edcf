//! No heap: a counting global allocator proves that solving allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::SVector;
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn ten_thousand_solves_allocate_nothing() {
    let before = allocations();
    let probe = vec![1u8; 16];
    assert!(allocations() > before, "the counter counts");
    drop(probe);

    let demos = [Demo::<f64>::new(), Demo::<f64>::transitional()];
    let mut icat = Solver::<f64, DOF>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    let mut paper = Solver::<f64, DOF>::new(Params::paper(1e-3, 1e-4).unwrap());
    let bound = SVector::<f64, DOF>::repeat(0.3);
    icat.set_bounds(&-bound, &bound, 0.1).unwrap();
    let mut sum = 0.0;
    let start = allocations();
    for k in 0..10_000 {
        let d = &demos[k % 2];
        let s = if k % 4 < 2 { &mut icat } else { &mut paper };
        let y = d.solve(s).unwrap();
        sum += y[0] + s.reports().len() as f64;
    }
    assert_eq!(allocations() - start, 0, "solves allocated");
    assert!(sum.is_finite());
}
