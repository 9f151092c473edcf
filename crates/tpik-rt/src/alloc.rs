//! A counting global allocator: the system allocator, with every allocation (and
//! reallocation) counted for the whole process and for the calling thread. The binary
//! installs it, so its reports say how many allocations the loop made after start-up
//! (none); the tests and the soak install it to prove that.
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOCATOR: tpik_rt::alloc::Counting = tpik_rt::alloc::Counting;
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static PROCESS: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // const-initialized, no destructor: usable from inside the allocator
    static THREAD: Cell<u64> = const { Cell::new(0) };
}

/// The system allocator, counting.
pub struct Counting;

fn count(size: usize) {
    PROCESS.fetch_add(1, Ordering::Relaxed);
    BYTES.fetch_add(size as u64, Ordering::Relaxed);
    // `try_with`: during a thread's teardown the slot may be gone; count it globally only
    let _ = THREAD.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every method forwards to `System` with the same arguments; counting has no
// effect on the memory returned.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: the caller's contract is System's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made by the whole process so far (0 if [`Counting`] is not the global
/// allocator).
pub fn process() -> u64 {
    PROCESS.load(Ordering::Relaxed)
}

/// Bytes requested by the whole process so far.
pub fn process_bytes() -> u64 {
    BYTES.load(Ordering::Relaxed)
}

/// Allocations made by the calling thread so far.
pub fn thread() -> u64 {
    THREAD.try_with(Cell::get).unwrap_or(0)
}

/// Whether [`Counting`] is the global allocator (it has counted something: every process
/// allocates before `main`).
pub fn installed() -> bool {
    process() > 0
}
