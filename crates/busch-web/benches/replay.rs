//! The watch-and-predict replay in headless Chromium (issue 29's "numbers to report"): how smooth
//! a trial is — the interval between the `requestAnimationFrame` frames of the replay, p50 / p99 —
//! and the press-time error (stored press time − the key event's scripted time). One iteration is
//! one trial: its onset, a key time-stamped 600 ms later, the stored reply.
//!
//! `cargo bench -p busch-web --bench replay` (with `LEGIBLE_BENCH_RECORD=$PWD/docs/benches/replay_frames`
//! it also writes the record PERFORMANCE.md shows). Needs Debian's chromium, as the browser tests.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/mod.rs"]
mod common;
use busch_web::{WatchConfig, WebConfig};
use common::cdp::Browser;
use common::{Client, config, short_protocol, start};
use watch_predict::Design;

const DELAY_MS: f64 = 600.0;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../watch-predict/tests/fixtures/seed0_trimmed")
}

/// One page of a fresh participant, consented.
fn open(c: &Client, serial: &mut usize) -> (Browser, String) {
    *serial += 1;
    let id = format!("r{serial}");
    let key = c.create(&id, "W");
    let h = [("x-participant-key", key.as_str())];
    let (s, v) = c.post(&format!("/api/p/{id}/consent"), &h, "");
    assert_eq!(s, 200, "{v}");
    let b = Browser::launch(&format!("{}/w/{id}?key={key}", c.base)).expect("chromium");
    (b, id)
}

fn quantiles(name: &str, unit: &str, v: &mut [f64]) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name}: {} samples, p50 {:.2} {unit}, p99 {:.2} {unit}, max {:.2} {unit}",
        v.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
    format!(
        "| {name} | {} | {:.2} {unit} | {:.2} {unit} | {:.2} {unit} |",
        v.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    )
}

fn bench_replay(c: &mut Criterion) {
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into());
    let t_start = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let design = Design {
        trials_per_cell: 6,
        catch_trials: 0,
        confidence: false,
        fixation_ms: 200,
        ..Default::default()
    };
    let n = design.n_trials();
    let cfg = WebConfig {
        watch: Some(WatchConfig {
            stimuli: fixture(),
            design,
            analysis: Default::default(),
        }),
        ..config(dir.path(), short_protocol())
    };
    let srv = start(cfg);
    let client = Client::new(&srv);
    let mut serial = 0;
    let (mut page, mut id) = open(&client, &mut serial);
    let mut t = 0;
    let mut frame_ms = Vec::new();
    let mut error_ms = Vec::new();
    c.bench_function("watch_trial_onset_to_stored_press", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if t == n {
                    (page, id) = open(&client, &mut serial);
                    t = 0;
                }
                page.wait_for(
                    &format!("!!(window.legible && legible.trial === {t} && legible.state === 'motion' && legible.onset !== null)"),
                    Duration::from_secs(30),
                )
                .unwrap();
                let t0 = Instant::now();
                let onset = page.eval("legible.onsetEpoch").unwrap().as_f64().unwrap();
                page.key_at('j', onset + DELAY_MS).unwrap();
                page.wait_for(
                    &format!("!!(legible.lastReply && legible.lastReply.json && legible.lastReply.json.record && legible.lastReply.json.record.trial === {t})"),
                    Duration::from_secs(20),
                )
                .unwrap();
                total += t0.elapsed();
                let ft = page
                    .eval("legible.frameTimes.slice(1).map((t, i) => t - legible.frameTimes[i])")
                    .unwrap();
                frame_ms.extend(ft.as_array().unwrap().iter().filter_map(|v| v.as_f64()));
                let row = srv
                    .app()
                    .with_store(|s| s.trial(&id, t))
                    .unwrap()
                    .expect("stored");
                error_ms.push(row.t_subject * 1000.0 - DELAY_MS);
                t += 1;
            }
            total
        })
    });
    let rows = [
        quantiles("replay frame interval", "ms", &mut frame_ms),
        quantiles("press-time error (stored − scripted)", "ms", &mut error_ms),
    ];
    srv.stop();
    if let Ok(out) = std::env::var("LEGIBLE_BENCH_RECORD") {
        let out = Path::new(&out);
        std::fs::create_dir_all(out).unwrap();
        let table = format!(
            "| headless Chromium, watch-and-predict replay | samples | p50 | p99 | max |\n|---|---|---|---|---|\n{}\n\n\
             Trials: {} (a key {DELAY_MS} ms after each onset). Load average before the bench \
             (`/proc/loadavg`): {load}.\n",
            rows.join("\n"),
            error_ms.len()
        );
        study_kit::fs::write_atomic(&out.join("replay_frames.md"), table.as_bytes()).unwrap();
        study_kit::Provenance::collect(1, t_start.elapsed().as_secs_f64())
            .write(out)
            .unwrap();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(20));
    targets = bench_replay
}
criterion_main!(benches);
