//! Bounded allocation: [`CappedAlloc`], a counting global allocator that stops the run when one
//! allocation exceeds [`MAX_SINGLE_ALLOC`] or the live total exceeds [`MAX_LIVE_BYTES`], and
//! reports the input being parsed at that moment.
//!
//! Install it in the binary or test that runs the targets:
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: legible_fuzz::alloc::CappedAlloc = legible_fuzz::alloc::CappedAlloc;
//! ```
//!
//! An allocator must not unwind, so the cap cannot be a panic: on the first violation the
//! allocator disarms itself (later allocations go straight to the system allocator), calls the
//! reporter installed with [`set_reporter`] (the runner's: it saves the current input as a
//! finding and prints it), and exits the process with status 3.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The largest single allocation allowed (256 MiB).
pub const MAX_SINGLE_ALLOC: usize = 256 << 20;
/// The largest live total allowed (2 GiB).
pub const MAX_LIVE_BYTES: usize = 2 << 30;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static TRIPPED: AtomicBool = AtomicBool::new(false);
static REPORTER: OnceLock<fn(&str)> = OnceLock::new();

/// The counting, capped allocator (forwards to [`System`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct CappedAlloc;

/// Installs the function called (once) with a description of the violation before the process
/// exits. Later calls are ignored.
pub fn set_reporter(f: fn(&str)) {
    let _ = REPORTER.set(f);
}

/// Bytes currently allocated through [`CappedAlloc`] (0 when it is not the global allocator).
pub fn live_bytes() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// The highest live total seen so far.
pub fn peak_bytes() -> usize {
    PEAK.load(Ordering::Relaxed)
}

/// Resets the peak to the current live total.
pub fn reset_peak() {
    PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
}

#[cold]
fn violation(size: usize, live: usize) -> ! {
    // Disarm first: the reporter allocates.
    TRIPPED.store(true, Ordering::SeqCst);
    let what = if size > MAX_SINGLE_ALLOC {
        format!(
            "one allocation of {size} bytes (cap {MAX_SINGLE_ALLOC} bytes = {} MiB)",
            MAX_SINGLE_ALLOC >> 20
        )
    } else {
        format!(
            "live total {} bytes after an allocation of {size} bytes (cap {MAX_LIVE_BYTES} bytes = {} MiB)",
            live,
            MAX_LIVE_BYTES >> 20
        )
    };
    if let Some(f) = REPORTER.get() {
        f(&what);
    } else {
        eprintln!("legible-fuzz: allocation cap exceeded: {what}");
    }
    std::process::exit(3)
}

impl CappedAlloc {
    /// Counts `size` new bytes; diverges on a cap violation (unless already tripped).
    #[inline]
    fn admit(size: usize) {
        if TRIPPED.load(Ordering::Relaxed) {
            return;
        }
        if size > MAX_SINGLE_ALLOC {
            violation(size, LIVE.load(Ordering::Relaxed));
        }
        let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
        if live > MAX_LIVE_BYTES {
            violation(size, live);
        }
        PEAK.fetch_max(live, Ordering::Relaxed);
    }

    #[inline]
    fn release(size: usize) {
        if !TRIPPED.load(Ordering::Relaxed) {
            LIVE.fetch_sub(size, Ordering::Relaxed);
        }
    }
}

// SAFETY: every method forwards to `System` with the caller's layout/pointer unchanged (the
// `GlobalAlloc` contract is `System`'s); the counters are atomics and never unwind. A cap
// violation exits the process instead of returning, which the contract allows.
unsafe impl GlobalAlloc for CappedAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::admit(layout.size());
        // SAFETY: forwarded unchanged (see the impl's comment).
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::admit(layout.size());
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        Self::release(layout.size());
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            Self::admit(new_size - layout.size());
            if new_size > MAX_SINGLE_ALLOC && !TRIPPED.load(Ordering::Relaxed) {
                violation(new_size, LIVE.load(Ordering::Relaxed));
            }
        } else {
            Self::release(layout.size() - new_size);
        }
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
