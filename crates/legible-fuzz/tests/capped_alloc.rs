//! The crate's only `unsafe`: `unsafe impl GlobalAlloc for CappedAlloc` (`src/alloc.rs`). Every
//! method must hand the caller's layout and pointer to `System` unchanged (so what it returns is
//! `System`'s: aligned, zeroed for `alloc_zeroed`, contents kept by `realloc`) and count the
//! bytes; a cap violation must run the reporter (which allocates, so the allocator is disarmed
//! first) and exit the process with status 3 instead of returning.

use std::process::Command;

use legible_fuzz::alloc::{self, CappedAlloc, MAX_LIVE_BYTES, MAX_SINGLE_ALLOC};

#[global_allocator]
static ALLOC: CappedAlloc = CappedAlloc;

const MIB: usize = 1 << 20;
/// Slack for what the test harness's other threads allocate or free meanwhile.
const SLACK: usize = 4 * MIB;

/// `live_bytes` moved from `before` by `delta` (± [`SLACK`]).
fn assert_moved(before: usize, delta: isize, what: &str) {
    let now = alloc::live_bytes() as isize;
    let expected = before as isize + delta;
    assert!(
        (now - expected).unsigned_abs() <= SLACK,
        "{what}: live {now} bytes, expected {expected} ± {SLACK}"
    );
}

#[repr(C, align(4096))]
struct PageAligned([u8; 4096]);

#[test]
fn every_method_forwards_to_system_and_counts() {
    // alloc / dealloc.
    let before = alloc::live_bytes();
    let mut v: Vec<u8> = Vec::with_capacity(64 * MIB);
    assert_moved(before, 64 * MIB as isize, "alloc");
    v.extend((0..64 * MIB).map(|i| i as u8));
    assert!(v.iter().enumerate().all(|(i, &b)| b == i as u8));
    assert!(alloc::peak_bytes() >= alloc::live_bytes());
    drop(v);
    assert_moved(before, 0, "dealloc");

    // alloc_zeroed (what `vec![0; n]` calls): System's zeroed memory.
    let z = vec![0u8; 32 * MIB];
    assert_moved(before, 32 * MIB as isize, "alloc_zeroed");
    assert!(z.iter().all(|&b| b == 0));
    drop(z);
    assert_moved(before, 0, "dealloc of zeroed");

    // An over-aligned layout keeps its alignment.
    let page = Box::new(PageAligned([7; 4096]));
    assert_eq!(&*page as *const PageAligned as usize % 4096, 0);
    assert!(page.0.iter().all(|&b| b == 7));
    drop(page);

    // realloc, growing then shrinking: contents kept, the difference counted.
    let mut r: Vec<u8> = Vec::with_capacity(MIB);
    r.extend((0..MIB).map(|i| (i % 251) as u8));
    assert_moved(before, MIB as isize, "alloc before realloc");
    r.reserve_exact(63 * MIB);
    assert!(r.capacity() >= 64 * MIB);
    assert_moved(before, r.capacity() as isize, "realloc up");
    assert!(r.iter().enumerate().all(|(i, &b)| b == (i % 251) as u8));
    r.shrink_to_fit();
    assert_eq!(r.capacity(), MIB);
    assert_moved(before, MIB as isize, "realloc down");
    assert!(r.iter().enumerate().all(|(i, &b)| b == (i % 251) as u8));
    drop(r);
    assert_moved(before, 0, "dealloc after realloc");

    alloc::reset_peak();
    assert!(alloc::peak_bytes() <= alloc::live_bytes() + SLACK);
}

/// Set in the child process: which violation to commit.
const CHILD_ENV: &str = "LEGIBLE_FUZZ_ALLOC_CHILD";

fn reporter(what: &str) {
    // Allocates (a String), which only works because the allocator disarmed itself first.
    let line = format!("reporter called: {what}");
    eprintln!("{line}");
}

/// In the child: commit the violation `case` (never returns).
fn child(case: &str) -> ! {
    alloc::set_reporter(reporter);
    match case {
        "single" => {
            let v: Vec<u8> = Vec::with_capacity(MAX_SINGLE_ALLOC + 1);
            eprintln!("not stopped: {}", v.capacity());
        }
        "live" => {
            // 255 MiB at a time (each under the single cap, never touched) until the live
            // total passes 2 GiB.
            let mut held: Vec<Vec<u8>> = Vec::with_capacity(16);
            for _ in 0..(MAX_LIVE_BYTES / (255 * MIB) + 1) {
                held.push(Vec::with_capacity(255 * MIB));
            }
            eprintln!("not stopped: {} blocks", held.len());
        }
        "realloc" => {
            // Grown past the single cap by realloc: the increment (100 MiB) is under it, the
            // new size (300 MiB) is not.
            let mut v: Vec<u8> = Vec::with_capacity(200 * MIB);
            v.reserve_exact(300 * MIB);
            eprintln!("not stopped: {}", v.capacity());
        }
        other => panic!("unknown case {other}"),
    }
    std::process::exit(0)
}

#[test]
fn a_cap_violation_runs_the_reporter_and_exits_with_status_3() {
    if let Ok(case) = std::env::var(CHILD_ENV) {
        child(&case);
    }
    let test = "a_cap_violation_runs_the_reporter_and_exits_with_status_3";
    for (case, expected) in [
        (
            "single",
            format!("one allocation of {} bytes", MAX_SINGLE_ALLOC + 1),
        ),
        ("live", "live total".to_string()),
        ("realloc", format!("one allocation of {} bytes", 300 * MIB)),
    ] {
        let out = Command::new(std::env::current_exe().unwrap())
            .args([test, "--exact", "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, case)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(3),
            "{case}: {}\n{stderr}",
            out.status
        );
        assert!(
            stderr.contains(&format!("reporter called: {expected}")),
            "{case}: {stderr}"
        );
        assert!(!stderr.contains("not stopped"), "{case}: {stderr}");
    }
}
