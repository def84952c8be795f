//! The same configuration gives the same bits on any CPU: the tiny study's `summary.json` equals
//! the committed fixture `tests/fixtures/tiny_summary.json` byte for byte (but for `out_dir`). The
//! fixture was written on 2026-12-24 on an AMD EPYC with AVX-512 (the kernels' AVX-512 path; the
//! same bits came from `LEGIBLE_ISA=avx2` and `scalar`); the records in `docs/sweeps` were made on
//! AVX2 machines, so CI on either kind of machine checks the other's bits. After an intended change
//! of results, rewrite it:
//! `LEGIBLE_WRITE_FIXTURE=1 RAYON_NUM_THREADS=1 cargo test --release -p glmm-study --test same_bits_on_any_cpu`.

mod common;

use std::path::Path;

const FIXTURE: &str = "tests/fixtures/tiny_summary.json";

fn without_out_dir(summary: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(summary).unwrap()).unwrap();
    let cfg = v["config"].as_object_mut().expect("summary.config");
    cfg.remove("out_dir").expect("config.out_dir");
    v
}

#[test]
fn the_tiny_study_gives_the_committed_bits() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    glmm_study::run(&common::tiny(dir.path())).unwrap();
    let got =
        serde_json::to_string_pretty(&without_out_dir(&dir.path().join("summary.json"))).unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE);
    if std::env::var("LEGIBLE_WRITE_FIXTURE").as_deref() == Ok("1") {
        std::fs::write(&fixture, format!("{got}\n")).unwrap();
    }
    let want = std::fs::read_to_string(&fixture).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (write it with LEGIBLE_WRITE_FIXTURE=1)",
            fixture.display()
        )
    });
    let isa = kernels::isa::active().name();
    assert!(
        got.trim_end() == want.trim_end(),
        "the tiny study's summary.json differs from {FIXTURE} on this CPU (kernels' instruction set \
         {isa}); the first differing line: {:?}",
        got.lines().zip(want.lines()).find(|(a, b)| a != b)
    );
}
