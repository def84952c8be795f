//! The press round trip over HTTP on 127.0.0.1 (issue 29's "numbers to report"): one
//! participant's `POST /api/p/{id}/press` from send to reply (the study's `tell`, PI^BB, one SQLite
//! transaction, the next trial executed before the reply), and 50 participants pressing at once.
//! Besides criterion's estimates, each bench prints the p50 / p99 of every press it timed.
//!
//! `RAYON_NUM_THREADS=1 cargo bench -p busch-web --bench press` (with
//! `LEGIBLE_BENCH_RECORD=$PWD/docs/benches/press_round_trip` it also writes the record PERFORMANCE.md shows).

use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};

// The tests' server and HTTP client (one copy of that plumbing).
#[path = "../tests/common/mod.rs"]
mod common;
use common::{Client, config, short_protocol, start};

/// A participant of experiment A, consented, with the number of its next trial.
struct Participant {
    id: String,
    key: String,
    next: usize,
    n: usize,
}

fn participant(c: &Client, serial: &mut usize) -> Participant {
    *serial += 1;
    let id = format!("b{serial}");
    let key = c.create(&id, "A");
    let h = [("x-participant-key", key.as_str())];
    let (s, st) = c.post(&format!("/api/p/{id}/consent"), &h, "");
    assert_eq!(s, 200, "{st}");
    let (_, st) = c.get(&format!("/api/p/{id}/status"), &h);
    let n = st["n_trials"].as_u64().unwrap() as usize;
    Participant {
        id,
        key,
        next: 0,
        n,
    }
}

/// Shows `p`'s next trial (untimed), then times its press; `None` once `p` is done.
fn press(c: &Client, p: &mut Participant) -> Option<Duration> {
    if p.next == p.n {
        return None;
    }
    let h = [("x-participant-key", p.key.as_str())];
    let (s, view) = c.get(&format!("/api/p/{}/trial", p.id), &h);
    assert_eq!(s, 200, "{view}");
    let button = common::answer(&view);
    let body = format!(
        r#"{{"trial":{},"pressed":{button},"t_subject":0.8}}"#,
        p.next
    );
    let t0 = Instant::now();
    let (s, reply) = c.post(&format!("/api/p/{}/press", p.id), &h, &body);
    let dt = t0.elapsed();
    assert_eq!(s, 200, "{reply}");
    p.next += 1;
    Some(dt)
}

/// Prints the p50 / p99 / max of `v` (ms) and returns them as a row of the record's table.
fn quantiles(name: &str, v: &mut [f64]) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name}: {} presses, p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        v.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
    format!(
        "| {name} | {} | {:.2} ms | {:.2} ms | {:.2} ms |",
        v.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    )
}

/// With `LEGIBLE_BENCH_RECORD=DIR`, writes the quantile table (`press_round_trip.md`) and what
/// made it (`provenance.json`: commit, CPU, instruction set, versions) into `DIR`, the record
/// docs/PERFORMANCE.md shows through `sweep docs`.
fn write_record(rows: &[String], load: &str, wall_s: f64) {
    let Ok(dir) = std::env::var("LEGIBLE_BENCH_RECORD") else {
        return;
    };
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).unwrap();
    let table = format!(
        "| press round trip | presses | p50 | p99 | max |\n|---|---|---|---|---|\n{}\n\nLoad \
         average before the bench (`/proc/loadavg`): {load}.\n",
        rows.join("\n")
    );
    study_kit::fs::write_atomic(&dir.join("press_round_trip.md"), table.as_bytes()).unwrap();
    study_kit::Provenance::collect(1, wall_s)
        .write(dir)
        .unwrap();
}

fn bench_press(c: &mut Criterion) {
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into());
    let t_start = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let srv = start(config(dir.path(), short_protocol()));
    let client = Client::new(&srv);
    let mut rows = Vec::new();
    let mut serial = 0;
    let mut current = participant(&client, &mut serial);
    let mut all_ms = Vec::new();
    c.bench_function("press_round_trip_1_participant", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let dt = loop {
                    match press(&client, &mut current) {
                        Some(dt) => break dt,
                        None => current = participant(&client, &mut serial),
                    }
                };
                all_ms.push(dt.as_secs_f64() * 1e3);
                total += dt;
            }
            total
        })
    });
    rows.push(quantiles("press_round_trip_1_participant", &mut all_ms));

    // 50 participants, each on its own thread, at the same moment: one iteration is one round in
    // which each shows its next trial and presses (the round's wall time); every press's own
    // round trip (the POST alone) is kept for the quantiles.
    const N: usize = 50;
    let clients: Vec<Client> = (0..N).map(|_| Client::new(&srv)).collect();
    let mut group: Vec<Participant> = (0..N).map(|_| participant(&client, &mut serial)).collect();
    let each_ms = Mutex::new(Vec::new());
    c.bench_function("press_round_trip_50_concurrent", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if group[0].next == group[0].n {
                    group = (0..N).map(|_| participant(&client, &mut serial)).collect();
                }
                let t0 = Instant::now();
                std::thread::scope(|s| {
                    for (p, cl) in group.iter_mut().zip(&clients) {
                        let each_ms = &each_ms;
                        s.spawn(move || {
                            let dt = press(cl, p).expect("a trial left");
                            each_ms.lock().unwrap().push(dt.as_secs_f64() * 1e3);
                        });
                    }
                });
                total += t0.elapsed();
            }
            total
        })
    });
    rows.push(quantiles(
        "press_round_trip_50_concurrent (each press)",
        &mut each_ms.into_inner().unwrap(),
    ));
    srv.stop();
    write_record(&rows, &load, t_start.elapsed().as_secs_f64());
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(8));
    targets = bench_press
}
criterion_main!(benches);
