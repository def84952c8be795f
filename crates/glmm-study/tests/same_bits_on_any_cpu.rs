//! The same configuration gives the same bits on any CPU: the tiny study's `summary.json` equals
//! the committed fixture `tests/fixtures/tiny_summary.json` byte for byte (but for `out_dir`). The
//! fixture was written on 2026-12-24 on an AMD EPYC with AVX-512 (the kernels' AVX-512 path; the
//! same bits came from `LEGIBLE_ISA=avx2` and `scalar`); the records in `docs/sweeps` were made on
//! AVX2 machines, so CI on either kind of machine checks the other's bits. After an intended change
//! of results, rewrite it:
//! `LEGIBLE_WRITE_FIXTURE=1 RAYON_NUM_THREADS=1 cargo test --release -p glmm-study --test same_bits_on_any_cpu`.
//!
//! The tiny study with the tiny U-Net diffusion actor (issue 31; `common::tiny_unet`) has its own
//! fixture, `tests/fixtures/tiny_unet_summary.json`, written on 2026-12-24 on an AMD EPYC with
//! AVX-512 (the U-Net's host kernels are glmm-models' own; a change of their summation order is
//! an intended change of results: rewrite it as above).

mod common;

use std::path::Path;

const FIXTURE: &str = "tests/fixtures/tiny_summary.json";
const UNET_FIXTURE: &str = "tests/fixtures/tiny_unet_summary.json";

fn without_out_dir(summary: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(summary).unwrap()).unwrap();
    let cfg = v["config"].as_object_mut().expect("summary.config");
    cfg.remove("out_dir").expect("config.out_dir");
    v
}

/// Runs `cfg` and compares its `summary.json` (without `out_dir`) with `fixture` (written when
/// `LEGIBLE_WRITE_FIXTURE=1`).
fn gives_the_committed_bits(cfg: &glmm_study::StudyConfig, fixture: &str) {
    glmm_study::run(cfg).unwrap();
    let got =
        serde_json::to_string_pretty(&without_out_dir(&cfg.out_dir.join("summary.json"))).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(fixture);
    if std::env::var("LEGIBLE_WRITE_FIXTURE").as_deref() == Ok("1") {
        std::fs::write(&path, format!("{got}\n")).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (write it with LEGIBLE_WRITE_FIXTURE=1)",
            path.display()
        )
    });
    let isa = kernels::isa::active().name();
    assert!(
        got.trim_end() == want.trim_end(),
        "the study's summary.json differs from {fixture} on this CPU (kernels' instruction set \
         {isa}); the first differing line: {:?}",
        got.lines().zip(want.lines()).find(|(a, b)| a != b)
    );
}

#[test]
fn the_tiny_study_gives_the_committed_bits() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    gives_the_committed_bits(&common::tiny(dir.path()), FIXTURE);
}

#[test]
fn the_tiny_unet_study_gives_the_committed_bits() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    let cfg = glmm_study::StudyConfig {
        diffusion: Some(common::tiny_unet()),
        ..common::tiny(dir.path())
    };
    gives_the_committed_bits(&cfg, UNET_FIXTURE);
}
