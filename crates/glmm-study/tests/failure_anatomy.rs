//! `failure_anatomy.json`: a finished run's failed rollouts classified from their replays. The
//! study writes it after `summary.json`; measuring the folder again gives the same record (but for
//! who analysed it); its counts add up to `rollouts.json`'s; records that cannot be read together
//! are errors naming the file.

mod common;

use glmm_study::failure_anatomy::{FILE_NAME, FailureAnatomy, measure};

#[test]
fn the_study_writes_the_anatomy_of_its_failed_rollouts() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    glmm_study::run(&common::tiny(&out)).unwrap();
    let written: FailureAnatomy =
        serde_json::from_slice(&std::fs::read(out.join(FILE_NAME)).unwrap()).unwrap();
    let again = measure(&out).unwrap();
    assert_eq!(written.algorithms, again.algorithms);
    assert_eq!(written.thresholds, again.thresholds);
    assert_eq!(written.thresholds["cube_half_size_m"], 0.02);

    let all: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("rollouts.json")).unwrap()).unwrap();
    let all = all.as_array().unwrap();
    assert_eq!(written.algorithms.len(), all.len());
    let mut failures = 0;
    for rec in all {
        let name = rec["name"].as_str().unwrap();
        let rs = rec["rollouts"].as_array().unwrap();
        let a = &written.algorithms[name];
        let failed = rs
            .iter()
            .filter(|r| !r["success"].as_bool().unwrap())
            .count();
        assert_eq!((a.n_rollouts, a.n_failures), (rs.len(), failed), "{name}");
        assert_eq!(
            a.raised_then_lost + a.closed_on_nothing + a.closed_on_cube + a.never_closed,
            failed,
            "{name}: every failure has one kind"
        );
        assert!(a.pushed_a_cube <= failed);
        let cubes = a.by_nearest_cube.values();
        assert_eq!(cubes.clone().map(|c| c.attempts).sum::<usize>(), rs.len());
        assert_eq!(cubes.map(|c| c.failures).sum::<usize>(), failed);
        assert_eq!(a.failure_closest_approach_mean_m.is_some(), failed > 0);
        failures += failed;
    }
    // 40-step episodes of models trained for 10 steps: there is something to classify
    assert!(failures > 0);
}

#[test]
fn records_that_do_not_go_together_are_errors_naming_the_file() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    glmm_study::run(&common::tiny(&out)).unwrap();
    let rollouts = out.join("rollouts.json");
    let good = std::fs::read(&rollouts).unwrap();

    // one rollout fewer than there are replays
    let mut v: serde_json::Value = serde_json::from_slice(&good).unwrap();
    v[0]["rollouts"].as_array_mut().unwrap().pop();
    std::fs::write(&rollouts, serde_json::to_vec(&v).unwrap()).unwrap();
    let e = measure(&out).unwrap_err().to_string();
    assert!(
        e.contains("replays.safetensors") && e.contains("replays for"),
        "{e}"
    );

    // an algorithm the replays do not have
    let mut v: serde_json::Value = serde_json::from_slice(&good).unwrap();
    v[0]["name"] = "Nobody".into();
    std::fs::write(&rollouts, serde_json::to_vec(&v).unwrap()).unwrap();
    let e = measure(&out).unwrap_err().to_string();
    assert!(e.contains("no replays of `Nobody`"), "{e}");

    // a cut-off rollouts.json
    std::fs::write(&rollouts, &good[..good.len() / 2]).unwrap();
    let e = measure(&out).unwrap_err().to_string();
    assert!(e.contains("rollouts.json"), "{e}");

    // no replays (an exported folder)
    std::fs::write(&rollouts, &good).unwrap();
    std::fs::remove_file(out.join("replays.safetensors")).unwrap();
    let e = measure(&out).unwrap_err().to_string();
    assert!(e.contains("replays.safetensors"), "{e}");
}
