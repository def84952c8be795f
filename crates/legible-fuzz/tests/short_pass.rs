//! The short fuzz pass (CI): [`INPUTS`] (1000) inputs per target, seeded, under the allocation cap.
//! Fails on any new panic, hang or over-cap allocation; findings already recorded in
//! `findings/<target>/` (open issues in crates being changed elsewhere) are reported, not failed.

use std::time::Duration;

use legible_fuzz::runner::{self, Options};

#[global_allocator]
static ALLOC: legible_fuzz::alloc::CappedAlloc = legible_fuzz::alloc::CappedAlloc;

/// Inputs per target in the short pass.
const INPUTS: u64 = 1000;
/// The short pass's master seed.
const SEED: u64 = 0x5EED;

fn short_pass(name: &str) {
    let target = legible_fuzz::targets_named(name).unwrap().remove(0);
    let opts = Options {
        seed: SEED,
        iterations: INPUTS,
        time_limit: Duration::from_secs(2),
        ..Options::default()
    };
    let r = runner::run_target(target, &opts).unwrap();
    eprintln!(
        "{name}: {} inputs in {:.2?} ({} accepted, {} rejected), {} findings ({} known), peak heap {} MiB",
        r.inputs,
        r.elapsed,
        r.accepted,
        r.rejected,
        r.findings.len(),
        r.findings.iter().filter(|f| f.known).count(),
        r.peak_bytes >> 20
    );
    assert_eq!(r.inputs, INPUTS);
    assert!(
        r.accepted > 0,
        "{name}: no input was accepted (corpus broken?)"
    );
    let new: Vec<_> = r.new_findings().collect();
    assert!(new.is_empty(), "{name}: new findings: {new:#?}");
}

#[test]
fn urdf() {
    short_pass("urdf");
}

#[test]
fn robomimic_hdf5() {
    short_pass("robomimic_hdf5");
}

#[test]
fn glmm_study_config() {
    short_pass("glmm_study_config");
}

#[test]
fn busch_study_config() {
    short_pass("busch_study_config");
}

#[test]
fn model_configs() {
    short_pass("model_configs");
}

#[test]
fn checkpoint() {
    short_pass("checkpoint");
}

#[test]
fn pibb_state() {
    short_pass("pibb_state");
}

#[test]
fn replays() {
    short_pass("replays");
}

#[test]
fn watch_design() {
    short_pass("watch_design");
}

/// Every seed file is accepted by its target (so mutations start from files that reach the
/// checks behind the parser), and the counting allocator is the global one.
#[test]
fn every_corpus_file_is_accepted() {
    for target in legible_fuzz::targets_named("all").unwrap() {
        let seeds = runner::load_corpus(&runner::corpus_dir(), target.name()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in &seeds {
            let o = target.run(name, bytes, dir.path());
            assert_eq!(
                o,
                legible_fuzz::Outcome::Accepted,
                "{}/{name}",
                target.name()
            );
        }
    }
    assert!(legible_fuzz::alloc::live_bytes() > 0);
}

/// The same seed gives the same inputs.
#[test]
fn inputs_are_reproducible() {
    let target = legible_fuzz::targets_named("pibb_state").unwrap().remove(0);
    let seeds = runner::load_corpus(&runner::corpus_dir(), target.name()).unwrap();
    for i in [0u64, 10, 999] {
        assert_eq!(
            runner::input(target.as_ref(), &seeds, 3, i),
            runner::input(target.as_ref(), &seeds, 3, i)
        );
    }
    assert_ne!(
        runner::input(target.as_ref(), &seeds, 3, 10),
        runner::input(target.as_ref(), &seeds, 4, 10)
    );
}
