//! [`Pool`]: the caller and `threads − 1` persistent workers take the items of one
//! [`Pool::for_each`] call by ticket (one atomic counter, so a long item does not hold up the
//! short ones); between calls the workers spin for the next call up to the pool's spin budget,
//! then park on a condition variable until it comes.
//!
//! Why spin: on the 2-core VMs this workspace is measured on, threads that sleep between steps
//! lose most of the two-thread gain: a rayon pool (which parks its idle threads, and whose
//! caller sleeps until the pool finished) gained 1.08–1.13× on two threads for a batch of 16
//! two-block environments, where this pool gains 1.62–1.83× and two unsynchronised threads
//! 1.72–2.05× (docs/PERFORMANCE.md). The wake-up itself is short (a condvar ping: median
//! 4–6 µs), so the rest of the loss is what a vCPU that went idle costs after it wakes; that
//! part was not measured.
//!
//! # Unsafe code
//! A worker outlives every call, but the items and the closure of a call are borrowed, so the
//! call hands its workers a lifetime-erased pointer to one `Fn(usize)` (item `i` of the slice).
//! The invariant that makes it sound: **the pointer is dereferenced only by a thread that won a
//! ticket of the call's range `[base, base + len)`, and the call does not return before `done`
//! counts every ticket of that range** (each after its item's closure returned or unwound). A
//! ticket is won once (compare-and-swap on a monotone counter), so item `i` gets one `&mut` at a
//! time; a worker holding a stale copy of an earlier call's pointer finds the counter past that
//! call's range and never dereferences it. Panics are caught where the item ran and re-raised
//! by the caller after every ticket is done; nothing else between a won ticket and its `done`
//! count can unwind (the locks ignore poison, and a second panic payload is leaked rather than
//! dropped, since its destructor could panic). The tests (`tests/pool.rs`) check each item once
//! over many calls, with parked and spinning workers, panics, drops and nested calls; `MIRIFLAGS="-Zmiri-disable-isolation
//! -Zmiri-ignore-leaks" cargo +nightly miri test -p lockstep` runs them under Miri (the leaks are
//! the panic tests' extra payloads, leaked by design).
//!
//! # After `fork`
//! A child process has only the thread that forked; the workers, and any lock one of them held at
//! that moment, stay behind in the parent. So a pool notes its process id when it is made, and in
//! another process (an inherited pool) every call runs on the caller in index order without
//! touching the shared state, and dropping the pool leaks the workers' join handles instead of
//! joining threads that do not exist there (on glibc 2.36 that join returns at once with no
//! result and std panics, "threads should not terminate unexpectedly"). A call that another
//! thread of the parent was running at the moment of the fork leaves its items as far as it had
//! got. `tests/fork.rs` forks after calls and checks the child's calls and drop.

use std::any::Any;
use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::error::{Error, Result};

/// The largest thread count [`Pool::with_spin`] accepts.
pub const MAX_THREADS: usize = 256;
/// The largest spin budget [`Pool::with_spin`] accepts.
pub const MAX_SPIN: Duration = Duration::from_millis(100);
/// The spin budget of [`Pool::new`]: a worker that saw no new call for 200 µs parks. A vector
/// environment stepped in a loop (a random agent, a small policy) calls again well within it;
/// a caller that thinks longer pays one wake-up per call and at most 200 µs of spinning per
/// worker.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(200);

/// How often (in spin iterations) a waiting worker reads the clock.
const CLOCK_EVERY: u32 = 64;

thread_local! {
    /// This thread is running an item of some pool: a nested `for_each` runs inline.
    static IN_ITEM: Cell<bool> = const { Cell::new(false) };
}

/// The closure of one call, `i ↦ f(&mut items[i])`, its lifetime erased.
#[derive(Clone, Copy)]
struct Task(*const (dyn Fn(usize) + Sync));

// SAFETY: the pointee is `Sync`, so calling it from any thread is allowed; that it is alive
// when called is the invariant of the module docs (dereferenced only under a won ticket).
unsafe impl Send for Task {}

/// The items of one call, shared with the workers.
struct Items<T>(*mut T);

impl<T> Clone for Items<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Items<T> {}

// SAFETY: the pointer is only used to form `&mut items[i]` for a won ticket `i`, one thread per
// item at a time, which needs `T: Send` (the item moves to that thread for the call) and nothing
// shared between items.
unsafe impl<T: Send> Sync for Items<T> {}

/// The call the workers are to help with.
struct Job {
    base: u64,
    len: u64,
    task: Option<Task>,
}

struct Shared {
    job: Mutex<Job>,
    /// Bumped once per call (and at shutdown); a worker waits for it to change.
    epoch: AtomicU64,
    /// The next ticket; a call's tickets are `[base, base + len)`.
    ticket: AtomicU64,
    /// Tickets whose item finished.
    done: AtomicU64,
    /// The first panic of the current call's items.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Workers parked (or about to park) on `wake`.
    parked: AtomicUsize,
    sleep: Mutex<()>,
    wake: Condvar,
    shutdown: AtomicBool,
    spin: Duration,
}

/// Locks, ignoring poison: no code panics while holding these locks, and their data (plain
/// numbers and a pointer) is valid at every point.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A persistent pool of `threads − 1` worker threads plus the caller, for calls that come one
/// after another within microseconds (a vector environment's steps). Each
/// [`for_each`](Self::for_each) runs a closure on every item of a slice once and returns when
/// all are done; the items are taken by ticket in index order, so which thread runs an item
/// varies from call to call, and the closure must give each item the same result wherever it
/// runs (a batch of independent environments does).
///
/// Between calls each worker spins for the pool's spin budget, then parks; dropping the pool
/// stops and joins them.
#[derive(Debug)]
pub struct Pool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// Serialises calls; holds the next call's first ticket.
    next: Mutex<u64>,
    /// The process that made the pool (and its workers): in any other, an inherited pool after
    /// `fork`, calls run inline and drop joins nothing (module docs).
    pid: u32,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("epoch", &self.epoch)
            .field("parked", &self.parked)
            .field("spin", &self.spin)
            .finish_non_exhaustive()
    }
}

impl Pool {
    /// A pool of `threads` threads (the caller and `threads − 1` workers) spinning
    /// [`DEFAULT_SPIN`] between calls.
    ///
    /// # Errors
    /// As [`Self::with_spin`].
    pub fn new(threads: usize) -> Result<Self> {
        Self::with_spin(threads, DEFAULT_SPIN)
    }

    /// A pool of `threads` threads whose workers spin up to `spin` for the next call before
    /// parking (`Duration::ZERO` parks at once). One thread starts no worker: every call runs
    /// on the caller, in index order.
    ///
    /// # Errors
    /// [`Error::Threads`] outside `1..=`[`MAX_THREADS`], [`Error::Spin`] above [`MAX_SPIN`],
    /// [`Error::Spawn`] when the operating system refuses a thread (the ones started are
    /// stopped again).
    pub fn with_spin(threads: usize, spin: Duration) -> Result<Self> {
        if !(1..=MAX_THREADS).contains(&threads) {
            return Err(Error::Threads {
                value: threads,
                max: MAX_THREADS,
            });
        }
        if spin > MAX_SPIN {
            return Err(Error::Spin {
                value: spin,
                max: MAX_SPIN,
            });
        }
        let shared = Arc::new(Shared {
            job: Mutex::new(Job {
                base: 0,
                len: 0,
                task: None,
            }),
            epoch: AtomicU64::new(0),
            ticket: AtomicU64::new(0),
            done: AtomicU64::new(0),
            panic: Mutex::new(None),
            parked: AtomicUsize::new(0),
            sleep: Mutex::new(()),
            wake: Condvar::new(),
            shutdown: AtomicBool::new(false),
            spin,
        });
        let mut pool = Self {
            shared,
            workers: Vec::with_capacity(threads - 1),
            next: Mutex::new(0),
            pid: std::process::id(),
        };
        for index in 1..threads {
            let s = Arc::clone(&pool.shared);
            let spawned = std::thread::Builder::new()
                .name(format!("lockstep-{index}"))
                .spawn(move || worker(&s));
            match spawned {
                Ok(h) => pool.workers.push(h),
                // Dropping `pool` stops the workers started so far.
                Err(source) => {
                    return Err(Error::Spawn {
                        index,
                        threads,
                        source,
                    });
                }
            }
        }
        Ok(pool)
    }

    /// The pool's thread count, the caller included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// How long a worker spins for the next call before it parks.
    pub fn spin(&self) -> Duration {
        self.shared.spin
    }

    /// Whether this pool was inherited through `fork` (made in another process): its workers are
    /// not here, so its calls run on the caller.
    pub fn is_inherited(&self) -> bool {
        std::process::id() != self.pid
    }

    /// Runs `f` on every item of `items` once, on the caller and the workers, and returns when
    /// all are done. The caller never sleeps in a call: once no item is left to take it spins
    /// (then yields) until the items still running on workers finish.
    ///
    /// **Panics.** Every item runs, whether or not others panic (on any thread count); then
    /// one panic is re-raised here: the first recorded (on one thread, the lowest index). The
    /// other payloads are leaked, not dropped, so that a payload whose destructor panics cannot
    /// unwind through the pool.
    ///
    /// **Calls from several threads** take turns (a lock, in no fair order). A call from inside
    /// an item runs on that thread, in index order, and so does every call of a pool inherited
    /// through `fork` ([`Self::is_inherited`]). An item must not wait for another thread
    /// that calls `for_each` on the same pool: that call waits for this one, a deadlock.
    pub fn for_each<T: Send>(&self, items: &mut [T], f: impl Fn(&mut T) + Sync) {
        if self.workers.is_empty() || items.len() <= 1 || IN_ITEM.get() || self.is_inherited() {
            let mut first = None;
            for item in items.iter_mut() {
                if let Err(p) = catch_unwind(AssertUnwindSafe(|| f(item))) {
                    keep_first(&mut first, p);
                }
            }
            if let Some(p) = first {
                resume_unwind(p);
            }
            return;
        }
        let s = &*self.shared;
        let mut next = lock(&self.next);
        let base = *next;
        let len = items.len() as u64;
        let ptr = Items(items.as_mut_ptr());
        let call = move |i: usize| {
            // Capture the whole wrapper (it is `Sync`), not its raw-pointer field.
            let ptr = ptr;
            // SAFETY: `i < len` is the index of a ticket this thread won (module docs), so no
            // other `&mut` to item `i` exists, and `items` outlives every such call.
            f(unsafe { &mut *ptr.0.add(i) })
        };
        let call: &(dyn Fn(usize) + Sync + '_) = &call;
        // SAFETY: only the lifetime changes (same fat-pointer layout). The erased pointer is
        // dereferenced only under a won ticket of `[base, base + len)`, and this function does
        // not return (so `call`, `f` and `items` stay alive) before `done` reaches
        // `base + len`, below.
        let task = Task(unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(call)
        });
        *lock(&s.job) = Job {
            base,
            len,
            task: Some(task),
        };
        s.epoch.fetch_add(1, Ordering::SeqCst);
        if s.parked.load(Ordering::SeqCst) > 0 {
            let _g = lock(&s.sleep);
            s.wake.notify_all();
        }
        work(s, base, len, task);
        let end = base + len;
        let mut spins = 0u32;
        while s.done.load(Ordering::Acquire) < end {
            // The last items are running on workers: at most one item's time.
            if spins < 1 << 14 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        lock(&s.job).task = None;
        *next = end;
        drop(next);
        if let Some(p) = lock(&s.panic).take() {
            resume_unwind(p);
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        if self.is_inherited() {
            // The workers live in the parent: joining (or detaching) their handles here would
            // act on threads this process does not have, and their locks may be held forever.
            for w in self.workers.drain(..) {
                std::mem::forget(w);
            }
            return;
        }
        let s = &*self.shared;
        s.shutdown.store(true, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        {
            let _g = lock(&s.sleep);
            s.wake.notify_all();
        }
        for w in self.workers.drain(..) {
            // A worker catches its items' panics, so joining cannot fail; nothing to report.
            let _ = w.join();
        }
    }
}

/// Takes tickets of `[base, base + len)` until none is left, running each one's item.
fn work(s: &Shared, base: u64, len: u64, task: Task) {
    let end = base + len;
    loop {
        let t = s.ticket.load(Ordering::Acquire);
        if t < base || t >= end {
            return;
        }
        if s.ticket
            .compare_exchange_weak(t, t + 1, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            continue;
        }
        IN_ITEM.set(true);
        // SAFETY: ticket `t` of `[base, base + len)` is this thread's alone, and the call that
        // published `task` waits for `done` to count it (module docs), so the closure is alive.
        let r = catch_unwind(AssertUnwindSafe(|| unsafe {
            (*task.0)((t - base) as usize)
        }));
        IN_ITEM.set(false);
        if let Err(p) = r {
            keep_first(&mut lock(&s.panic), p);
        }
        s.done.fetch_add(1, Ordering::Release);
    }
}

/// Keeps `p` if no payload is kept yet; else leaks it. Dropping it could run a destructor that
/// panics, and nothing between a won ticket and its `done` count may unwind (module docs).
fn keep_first(first: &mut Option<Box<dyn Any + Send>>, p: Box<dyn Any + Send>) {
    if first.is_none() {
        *first = Some(p);
    } else {
        std::mem::forget(p);
    }
}

/// A worker: waits for each call (spinning, then parked) and helps with it.
fn worker(s: &Shared) {
    let mut seen = 0u64;
    loop {
        let mut since = Instant::now();
        let mut n = 0u32;
        loop {
            let e = s.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                break;
            }
            n = n.wrapping_add(1);
            if n.is_multiple_of(CLOCK_EVERY) && since.elapsed() >= s.spin {
                park(s, seen);
                since = Instant::now();
            } else {
                std::hint::spin_loop();
            }
        }
        if s.shutdown.load(Ordering::SeqCst) {
            return;
        }
        let (base, len, task) = {
            let j = lock(&s.job);
            (j.base, j.len, j.task)
        };
        if let Some(task) = task {
            work(s, base, len, task);
        }
    }
}

/// Parks until the epoch moves past `seen` (a call or shutdown). The caller bumps the epoch
/// before it reads `parked`, and a worker counts itself in `parked` before it reads the epoch
/// (all `SeqCst`), so one of the two sees the other: no wake-up is lost.
fn park(s: &Shared, seen: u64) {
    let mut g = lock(&s.sleep);
    s.parked.fetch_add(1, Ordering::SeqCst);
    while s.epoch.load(Ordering::SeqCst) == seen {
        g = s.wake.wait(g).unwrap_or_else(PoisonError::into_inner);
    }
    s.parked.fetch_sub(1, Ordering::SeqCst);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_thread_runs_in_order_on_the_caller() {
        let pool = Pool::new(1).unwrap();
        let me = std::thread::current().id();
        let mut seen = Vec::new();
        let order = Mutex::new(&mut seen);
        let mut items: Vec<usize> = (0..10).collect();
        pool.for_each(&mut items, |i| {
            assert_eq!(std::thread::current().id(), me);
            lock(&order).push(*i);
        });
        assert_eq!(seen, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(matches!(
            Pool::new(0),
            Err(Error::Threads {
                value: 0,
                max: MAX_THREADS
            })
        ));
        assert!(matches!(
            Pool::new(MAX_THREADS + 1),
            Err(Error::Threads { .. })
        ));
        let e = Pool::with_spin(2, Duration::from_secs(1)).unwrap_err();
        assert!(e.to_string().contains("spin = 1s"), "{e}");
    }

    #[test]
    fn tickets_continue_across_calls() {
        let pool = Pool::with_spin(2, Duration::ZERO).unwrap();
        let mut items = [0u32; 5];
        for _ in 0..3 {
            pool.for_each(&mut items, |x| *x += 1);
        }
        assert_eq!(items, [3; 5]);
        assert_eq!(*lock(&pool.next), 15);
        assert_eq!(pool.shared.done.load(Ordering::SeqCst), 15);
        assert!(lock(&pool.shared.job).task.is_none());
    }
}
