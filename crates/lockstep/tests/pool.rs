//! `Pool::for_each` across threads: every item exactly once per call, over many calls, with
//! spinning and parked workers, panics, nested and concurrent calls.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::ThreadId;
use std::time::{Duration, Instant};

use lockstep::{DEFAULT_SPIN, Pool};
use proptest::prelude::*;

/// Under Miri every test runs a few calls only.
const CALLS: usize = if cfg!(miri) { 3 } else { 200 };

#[test]
fn pool_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Pool>();
}

#[test]
fn every_item_once_per_call_with_spinning_and_parked_workers() {
    for spin in [DEFAULT_SPIN, Duration::ZERO] {
        for threads in [2, 3] {
            let pool = Pool::with_spin(threads, spin).unwrap();
            assert_eq!(pool.threads(), threads);
            let mut items = vec![0usize; 17];
            for call in 0..CALLS {
                pool.for_each(&mut items, |x| *x += 1);
                assert!(items.iter().all(|&x| x == call + 1), "{items:?}");
            }
        }
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let work = |x: &mut (u64, u64)| {
        let mut h = x.0;
        for _ in 0..100 {
            h = h
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
        }
        x.1 = h;
    };
    let mut alone: Vec<(u64, u64)> = (0..33).map(|i| (i, 0)).collect();
    alone.iter_mut().for_each(work);
    for threads in [1, 2, 4] {
        let pool = Pool::new(threads).unwrap();
        let mut items: Vec<(u64, u64)> = (0..33).map(|i| (i, 0)).collect();
        pool.for_each(&mut items, work);
        assert_eq!(items, alone);
    }
}

#[test]
fn workers_take_items_even_after_parking() {
    // Each item waits (bounded) until two threads have entered items of the call, so the call
    // can only finish in time if the parked worker wakes and takes one: deterministic, unlike
    // items that merely sleep. Three calls, each after the worker has had time to park.
    let pool = Pool::with_spin(2, Duration::ZERO).unwrap();
    for call in 0..3 {
        std::thread::sleep(Duration::from_millis(5)); // spin 0: the worker parks at once
        let entered: Mutex<Vec<ThreadId>> = Mutex::new(Vec::new());
        let mut items = [(); 4];
        pool.for_each(&mut items, |_| {
            let id = std::thread::current().id();
            {
                let mut e = entered.lock().unwrap();
                if !e.contains(&id) {
                    e.push(id);
                }
            }
            let deadline = Instant::now() + Duration::from_secs(10);
            while entered.lock().unwrap().len() < 2 && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        assert_eq!(
            entered.into_inner().unwrap().len(),
            2,
            "call {call}: the parked worker did not take an item within 10 s"
        );
    }
}

#[test]
fn a_panic_is_raised_after_every_item_finished_and_the_pool_stays_usable() {
    let pool = Pool::new(2).unwrap();
    let mut items: Vec<usize> = (0..16).collect();
    let ran = AtomicUsize::new(0);
    let r = catch_unwind(AssertUnwindSafe(|| {
        pool.for_each(&mut items, |x| {
            ran.fetch_add(1, Ordering::SeqCst);
            if *x == 5 {
                panic!("item five");
            }
            *x += 100;
        })
    }));
    let payload = r.expect_err("the item's panic reaches the caller");
    assert_eq!(payload.downcast_ref::<&str>(), Some(&"item five"));
    assert_eq!(ran.load(Ordering::SeqCst), 16);
    assert_eq!(items[5], 5);
    assert!(
        items
            .iter()
            .enumerate()
            .all(|(i, &x)| i == 5 || x == i + 100)
    );
    pool.for_each(&mut items, |x| *x += 1);
    assert_eq!(items[5], 6);
    assert_eq!(items[0], 101);
}

/// A panic payload whose destructor panics: the pool must never drop one (a second panic
/// while unwinding out of the pool would free a call's items under a running worker).
struct Bomb(usize);

impl Drop for Bomb {
    fn drop(&mut self) {
        panic!("Bomb {} dropped", self.0);
    }
}

#[test]
fn several_panicking_items_on_any_thread_count_run_every_item_and_raise_one() {
    for threads in [1, 2, 3] {
        let pool = Pool::new(threads).unwrap();
        let mut items: Vec<usize> = (0..16).collect();
        let ran = AtomicUsize::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            pool.for_each(&mut items, |x| {
                ran.fetch_add(1, Ordering::SeqCst);
                if *x % 4 == 3 {
                    std::panic::panic_any(Bomb(*x));
                }
                *x += 100;
            })
        }));
        let payload = r.expect_err("a panic reaches the caller");
        let bomb = payload.downcast::<Bomb>().expect("a Bomb payload");
        assert_eq!(bomb.0 % 4, 3);
        if threads == 1 {
            assert_eq!(bomb.0, 3, "on one thread the lowest index");
        }
        std::mem::forget(bomb);
        assert_eq!(ran.load(Ordering::SeqCst), 16, "{threads} threads");
        assert!(items.iter().enumerate().all(|(i, &x)| if i % 4 == 3 {
            x == i
        } else {
            x == i + 100
        }));
        pool.for_each(&mut items, |x| *x += 1);
        assert_eq!(items[0], 101);
    }
}

#[test]
fn a_panic_on_the_caller_or_on_a_worker_reaches_the_caller() {
    let pool = Pool::new(2).unwrap();
    let me = std::thread::current().id();
    for on_caller in [true, false] {
        for _ in 0..if cfg!(miri) { 2 } else { 20 } {
            let ran_there = AtomicUsize::new(0);
            let mut items = [(); 8];
            let r = catch_unwind(AssertUnwindSafe(|| {
                pool.for_each(&mut items, |_| {
                    std::thread::sleep(Duration::from_micros(200));
                    if (std::thread::current().id() == me) == on_caller {
                        ran_there.fetch_add(1, Ordering::SeqCst);
                        panic!("on the {}", if on_caller { "caller" } else { "worker" });
                    }
                })
            }));
            // Whichever thread ran an item of the panicking kind, the call panicked.
            assert_eq!(r.is_err(), ran_there.load(Ordering::SeqCst) > 0);
        }
    }
}

#[test]
fn more_threads_than_items_or_cores() {
    let pool = Pool::new(4).unwrap();
    let mut two = [0u8; 2];
    for _ in 0..CALLS {
        pool.for_each(&mut two, |x| *x = x.wrapping_add(1));
    }
    assert_eq!(two, [(CALLS % 256) as u8; 2]);
    let pool = Pool::new(8).unwrap();
    let mut items = vec![0usize; 16];
    for call in 0..CALLS {
        pool.for_each(&mut items, |x| *x += 1);
        assert!(items.iter().all(|&x| x == call + 1));
    }
}

#[test]
fn a_pool_that_never_ran_drops() {
    drop(Pool::new(3).unwrap());
    drop(Pool::with_spin(2, Duration::ZERO).unwrap());
}

#[test]
fn a_call_into_another_pool_from_an_item_runs_inline() {
    let (a, b) = (Pool::new(2).unwrap(), Pool::new(2).unwrap());
    let mut outer = [[0u8; 3]; 4];
    a.for_each(&mut outer, |inner| b.for_each(inner, |x| *x += 1));
    assert_eq!(outer, [[1; 3]; 4]);
}

#[test]
fn a_nested_call_runs_inline() {
    let pool = Pool::new(2).unwrap();
    let mut outer = [[0u8; 3]; 4];
    pool.for_each(&mut outer, |inner| pool.for_each(inner, |x| *x += 1));
    assert_eq!(outer, [[1; 3]; 4]);
}

#[test]
fn concurrent_callers_take_turns() {
    let pool = Pool::new(2).unwrap();
    let pool = &pool;
    std::thread::scope(|s| {
        for k in 1..=2usize {
            s.spawn(move || {
                let mut items = vec![0usize; 9];
                for _ in 0..CALLS {
                    pool.for_each(&mut items, |x| *x += k);
                }
                assert!(items.iter().all(|&x| x == k * CALLS));
            });
        }
    });
}

#[test]
fn empty_and_single_item_calls() {
    let pool = Pool::new(2).unwrap();
    let mut none: [u8; 0] = [];
    pool.for_each(&mut none, |_| unreachable!());
    let mut one = [7u8];
    pool.for_each(&mut one, |x| *x += 1);
    assert_eq!(one, [8]);
}

#[test]
fn dropping_joins_spinning_and_parked_workers() {
    for spin in [DEFAULT_SPIN, Duration::ZERO] {
        let pool = Pool::with_spin(3, spin).unwrap();
        let mut items = [0u8; 5];
        pool.for_each(&mut items, |x| *x += 1);
        std::thread::sleep(Duration::from_millis(1));
        drop(pool);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: if cfg!(miri) { 1 } else { 48 }, ..ProptestConfig::default() })]
    /// Any lengths, any thread count: each call adds its index to every item once.
    #[test]
    fn every_item_once_for_any_lengths(lens in proptest::collection::vec(0usize..40, 1..12), threads in 1usize..5) {
        let pool = Pool::with_spin(threads, Duration::from_micros(50)).unwrap();
        let mut items = vec![0usize; 40];
        let mut expect = vec![0usize; 40];
        for (c, &n) in lens.iter().enumerate() {
            pool.for_each(&mut items[..n], |x| *x += c + 1);
            for e in &mut expect[..n] {
                *e += c + 1;
            }
        }
        prop_assert_eq!(items, expect);
    }
}
