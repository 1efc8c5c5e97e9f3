//! A counting global allocator, to prove a loop allocates nothing (docs/DESIGN.md section 8).
//!
//! Install it in a binary or test crate with
//! `#[global_allocator] static A: latency::alloc::CountingAlloc = latency::alloc::CountingAlloc;`
//! then compare [`thread_allocs`] before and after the code under test. Counters stay at zero
//! when it is not installed; [`counting_active`] tells the two cases apart.
//!
//! Allocations and reallocations are counted, with their requested bytes, globally (atomics)
//! and per thread (a `thread_local` `Cell` with a const initialiser and no destructor, so the
//! counter is usable at any point of a thread's life and itself never allocates).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// `std::alloc::System`, counting every allocation.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAlloc;

static GLOBAL_ALLOCS: AtomicU64 = AtomicU64::new(0);
static GLOBAL_BYTES: AtomicU64 = AtomicU64::new(0);
static GLOBAL_DEALLOCS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static THREAD_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static THREAD_BYTES: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn note_alloc(bytes: usize) {
    GLOBAL_ALLOCS.fetch_add(1, Ordering::Relaxed);
    GLOBAL_BYTES.fetch_add(bytes as u64, Ordering::Relaxed);
    // try_with: never panic inside the allocator, whatever the thread's state.
    let _ = THREAD_ALLOCS.try_with(|c| c.set(c.get() + 1));
    let _ = THREAD_BYTES.try_with(|c| c.set(c.get() + bytes as u64));
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged; the counting
// touches only atomics and const-initialised thread-locals, neither of which allocates.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        // SAFETY: forwarded contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        // SAFETY: forwarded contract.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_alloc(new_size);
        // SAFETY: forwarded contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        GLOBAL_DEALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded contract.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations (including reallocations) made by the calling thread.
pub fn thread_allocs() -> u64 {
    THREAD_ALLOCS.try_with(Cell::get).unwrap_or(0)
}

/// Bytes requested by the calling thread's allocations.
pub fn thread_alloc_bytes() -> u64 {
    THREAD_BYTES.try_with(Cell::get).unwrap_or(0)
}

/// Allocations (including reallocations) made by all threads.
pub fn global_allocs() -> u64 {
    GLOBAL_ALLOCS.load(Ordering::Relaxed)
}

/// Bytes requested by all threads' allocations.
pub fn global_alloc_bytes() -> u64 {
    GLOBAL_BYTES.load(Ordering::Relaxed)
}

/// Deallocations by all threads.
pub fn global_deallocs() -> u64 {
    GLOBAL_DEALLOCS.load(Ordering::Relaxed)
}

/// Runs `f` and returns its result with the number of allocations the calling thread made in it.
pub fn count_thread_allocs<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = thread_allocs();
    let r = f();
    (r, thread_allocs() - before)
}

/// True when [`CountingAlloc`] is the global allocator (a probe allocation is counted), so that
/// a zero count means "allocated nothing" and not "not counting".
pub fn counting_active() -> bool {
    let before = thread_allocs();
    let probe = std::hint::black_box(Box::new(0u8));
    drop(probe);
    thread_allocs() > before
}
