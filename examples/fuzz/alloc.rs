//! The counting allocator: the system allocator, plus the bytes live now and
//! the most live since the last [`reset_peak`], so each iteration's peak can
//! be checked against its bound. A request that would take the live total
//! past the hard cap ([`set_hard_cap`]) is not attempted: the input is saved
//! and the process stops, before the machine runs out of memory.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};

/// The allocator the driver installs as `#[global_allocator]`.
pub struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static HARD_CAP: AtomicUsize = AtomicUsize::new(usize::MAX);
static IN_HANDLER: AtomicBool = AtomicBool::new(false);

/// Bytes live now.
pub fn current() -> usize {
    CURRENT.load(Relaxed)
}

/// Most bytes live since the last [`reset_peak`].
pub fn peak() -> usize {
    PEAK.load(Relaxed)
}

/// Starts a new peak measurement from the bytes live now.
pub fn reset_peak() {
    PEAK.store(CURRENT.load(Relaxed), Relaxed);
}

/// Live bytes past which an allocation stops the process (see the module docs).
pub fn set_hard_cap(bytes: usize) {
    HARD_CAP.store(bytes, Relaxed);
}

fn grow(n: usize) {
    let now = CURRENT.fetch_add(n, Relaxed) + n;
    PEAK.fetch_max(now, Relaxed);
}

fn check(n: usize) {
    let live = CURRENT.load(Relaxed);
    if live.saturating_add(n) > HARD_CAP.load(Relaxed) && !IN_HANDLER.swap(true, Relaxed) {
        // Allocations made from here on (saving the input) are not capped.
        HARD_CAP.store(usize::MAX, Relaxed);
        super::runner::over_hard_cap(n, live);
    }
}

// SAFETY: every call is forwarded to `System` with the caller's arguments;
// the counters are plain atomics and never touch the returned memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        let p = System.alloc(layout);
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        CURRENT.fetch_sub(layout.size(), Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            check(new_size - layout.size());
        }
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            if new_size > layout.size() {
                grow(new_size - layout.size());
            } else {
                CURRENT.fetch_sub(layout.size() - new_size, Relaxed);
            }
        }
        p
    }
}
