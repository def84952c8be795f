//! Concurrency does not change results (issue 18): the tiny study run with one job, two jobs and
//! more jobs than it has work for writes the same files, byte for byte (only `timings.json`,
//! `provenance.json` and the output folder recorded in `summary.json` differ).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{require_one_compute_thread, summary_json, tiny};
use glmm_study::RunOptions;

/// Every file under `dir` but `timings.json`, `provenance.json` (it records the jobs) and
/// `summary.json` (relative path → bytes).
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut all = common::files(dir);
    all.retain(|rel, _| {
        !["timings.json", "provenance.json", "summary.json"]
            .iter()
            .any(|f| rel == Path::new(f))
    });
    all
}

#[test]
fn one_two_and_many_jobs_write_identical_files() {
    require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let run = |jobs: usize| {
        let out = tmp.path().join(format!("jobs{jobs}"));
        glmm_study::run_with(&tiny(&out), &RunOptions { jobs }, &|_| Box::new(())).unwrap();
        out
    };
    let one = run(1);
    let reference = files(&one);
    assert!(
        reference.contains_key(Path::new("rollouts.json"))
            && reference.contains_key(Path::new("checkpoints/classifier.best.safetensors")),
        "{:?}",
        reference.keys().collect::<Vec<_>>()
    );
    for jobs in [2, 5] {
        let other = run(jobs);
        assert_eq!(
            summary_json(&one),
            summary_json(&other),
            "summary.json, jobs {jobs}"
        );
        let got = files(&other);
        assert_eq!(
            reference.keys().collect::<Vec<_>>(),
            got.keys().collect::<Vec<_>>(),
            "jobs {jobs}"
        );
        for (rel, bytes) in &reference {
            assert!(
                got[rel] == *bytes,
                "{} differs with {jobs} jobs",
                rel.display()
            );
        }
        // The phase timings of the concurrent rollouts are all there.
        let t: serde_json::Value =
            serde_json::from_slice(&std::fs::read(other.join("timings.json")).unwrap()).unwrap();
        let phases: Vec<&str> = t["phases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p[0].as_str().unwrap())
            .collect();
        for p in [
            "demos",
            "training",
            "rollouts GLMM",
            "rollouts (wall)",
            "tables and figures",
        ] {
            assert!(phases.contains(&p), "{p} missing from {phases:?}");
        }
    }
}
