//! What a decoder allocates for bytes from elsewhere: a global allocator for test binaries that
//! notes the largest single allocation a thread makes while it asks ([`largest_allocation`]), so
//! that a fuzz test can bound it by the input's size.
//!
//! A test binary installs it with
//! `#[global_allocator] static ALLOC: msgs::alloc_watch::Counting = msgs::alloc_watch::Counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The largest single allocation by the measuring thread since its measurement began.
static LARGEST: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are measured (not the test harness's, on its threads).
    static MEASURED: Cell<bool> = const { Cell::new(false) };
}

fn note(size: usize) {
    if MEASURED.try_with(Cell::get).unwrap_or(false) {
        LARGEST.fetch_max(size, Ordering::Relaxed);
    }
}

/// The system allocator, noting sizes for [`largest_allocation`].
pub struct Counting;

// SAFETY: every call is forwarded unchanged to the system allocator; noting a size allocates
// nothing.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: forwarded as given.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as given.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: forwarded as given.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns what it returned with the largest single allocation it made on this
/// thread, bytes (0 unless the binary's global allocator is [`Counting`]). Measurements take
/// turns: one thread at a time.
pub fn largest_allocation<R>(f: impl FnOnce() -> R) -> (R, usize) {
    static ONE: Mutex<()> = Mutex::new(());
    let _turn = ONE.lock().unwrap_or_else(|p| p.into_inner());
    LARGEST.store(0, Ordering::Relaxed);
    MEASURED.with(|m| m.set(true));
    let r = f();
    MEASURED.with(|m| m.set(false));
    (r, LARGEST.load(Ordering::Relaxed))
}
