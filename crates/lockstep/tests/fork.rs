//! A pool inherited through `fork`: the child has none of the workers, so its calls must run on
//! its one thread and its drop must not join threads it does not have. Without the inherited-pool
//! path in `Drop`, the child below panics in `drop(pool)` (glibc 2.36: the join returns at once
//! with no result, and std panics "threads should not terminate unexpectedly"); a hang would be
//! caught by the parent's bounded wait.
#![cfg(unix)]

use std::time::{Duration, Instant};

use lockstep::Pool;

/// Forks; the child runs `child` on its copy of `pool` (its `true` is exit status 0), the parent
/// waits at most `limit` for it (polling, then `SIGKILL`) and returns its own `pool` with the
/// child's exit status, or `None` if the child had to be killed.
fn in_child(pool: Pool, limit: Duration, child: impl FnOnce(Pool) -> bool) -> (Pool, Option<i32>) {
    // SAFETY: `fork` in a process with other threads (the pool's workers, the test harness): the
    // child runs only this thread, allocates through glibc's malloc (which its fork handlers
    // leave usable in the child), touches no lock another thread could have held except the
    // pool's (which is what is tested), and leaves by `_exit`, running no atexit handler or
    // destructor of the harness.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork failed: {}", std::io::Error::last_os_error());
    if pid == 0 {
        let ok =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| child(pool))).unwrap_or(false);
        // SAFETY: ends the child at once; nothing of it is used after this.
        unsafe { libc::_exit(if ok { 0 } else { 1 }) };
    }
    let deadline = Instant::now() + limit;
    let mut status = 0;
    loop {
        // SAFETY: `pid` is this process's child; `status` is a valid out pointer.
        let r = unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
        assert!(r >= 0, "waitpid: {}", std::io::Error::last_os_error());
        if r == pid {
            return (
                pool,
                libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
            );
        }
        if Instant::now() >= deadline {
            // SAFETY: as above; the child is killed and reaped.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
                libc::waitpid(pid, &mut status, 0);
            }
            return (pool, None);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_forked_child_runs_its_calls_inline_and_drops_the_pool() {
    // Spinning workers (fork lands within their spin budget) and parked ones.
    for spin in [Duration::from_millis(50), Duration::ZERO] {
        let pool = Pool::with_spin(2, spin).unwrap();
        let mut items: Vec<u64> = (0..64).collect();
        pool.for_each(&mut items, |x| *x *= 3);
        assert!(!pool.is_inherited());
        if spin.is_zero() {
            std::thread::sleep(Duration::from_millis(20));
        }
        let (pool, status) = in_child(pool, Duration::from_secs(20), |pool| {
            let me = std::thread::current().id();
            let mut items: Vec<u64> = (0..64).collect();
            let mut on_me = true;
            let seen = std::sync::atomic::AtomicBool::new(true);
            for _ in 0..100 {
                pool.for_each(&mut items, |x| {
                    if std::thread::current().id() != me {
                        seen.store(false, std::sync::atomic::Ordering::Relaxed);
                    }
                    *x += 1;
                });
            }
            on_me &= seen.load(std::sync::atomic::Ordering::Relaxed);
            let right = items == (100..164).collect::<Vec<u64>>();
            let inherited = pool.is_inherited() && pool.threads() == 2;
            drop(pool);
            right && on_me && inherited
        });
        assert_eq!(
            status,
            Some(0),
            "spin {spin:?}: the child failed (Some(1)) or hung and was killed (None)"
        );
        // The parent's pool still has its workers and works.
        pool.for_each(&mut items, |x| *x += 1);
        assert_eq!(items, (0..64).map(|i| 3 * i + 1).collect::<Vec<u64>>());
    }
}
