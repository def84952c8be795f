//! A Busch sweep end to end on the local backend: Experiments A and B with 2 observers on a short
//! schedule, 2 PI^BB decay rates × 3 seeds; the aggregate has the per-configuration metrics, the A vs
//! B test across seeds (Wilcoxon over seeds, Welch pooled over observers) and skips the wall time.

mod common;

use busch_study::{Experiment, ProtocolConfig, StudyConfig};
use common::{stdout, sweep};

#[test]
fn busch_sweep_runs_and_aggregates_a_vs_b() {
    let tmp = tempfile::tempdir().unwrap();
    let base = StudyConfig {
        experiments: vec![Experiment::A, Experiment::B],
        observers_ab: 2,
        protocol: ProtocolConfig {
            habituation_trials: 16,
            optimisation_trials: 32,
            ..Default::default()
        },
        threads: 1,
        figures: false,
        ..Default::default()
    };
    std::fs::write(
        tmp.path().join("base.json"),
        serde_json::to_string(&base).unwrap(),
    )
    .unwrap();
    let file = tmp.path().join("busch.toml");
    std::fs::write(
        &file,
        "study = \"busch\"\nbase = \"base.json\"\nseeds = [0, 1, 2]\n[grid]\n\"protocol.pibb.lambda\" = [0.9, 0.8]\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = sweep(
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        true,
    );
    assert!(
        stdout(&o).contains("6 runs, 0 already done, 6 to run"),
        "{}",
        stdout(&o)
    );
    let bytes = std::fs::read(out.join("sweep_summary.json")).unwrap();
    let s: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(s["study"], "busch");
    let cfgs = s["configurations"].as_array().unwrap();
    assert_eq!(cfgs.len(), 2);
    assert_eq!(cfgs[0]["id"], "protocol.pibb.lambda=0.9");
    let m = &cfgs[0]["metrics"]["A.optimisation_change_percent"];
    assert_eq!(m["n"], 3);
    assert!(m["ci"]["low"].as_f64().unwrap() <= m["mean"].as_f64().unwrap());
    assert!(cfgs[0]["metrics"].get("wall_time_s").is_none());
    assert_eq!(s["skipped"]["wall_time_s"], "input or timing, not a result");
    let tests = s["tests"].as_array().unwrap();
    assert_eq!(tests.len(), 2);
    let t = &tests[1];
    assert_eq!((t["a"].as_str(), t["b"].as_str()), (Some("A"), Some("B")));
    assert_eq!(t["seeds"], serde_json::json!([0, 1, 2]));
    assert_eq!(t["pooled_n"], serde_json::json!([6, 6]));
    let p = t["wilcoxon"]["p_value"].as_f64().unwrap();
    assert!(p > 0.0 && p <= 1.0, "{p}");
    assert!(t["pooled_welch"]["p_value"].as_f64().is_some(), "{t}");
    // the same runs aggregate to the same bytes; the figure has both experiments
    sweep(&["aggregate", out.to_str().unwrap()], true);
    assert!(std::fs::read(out.join("sweep_summary.json")).unwrap() == bytes);
    let svg = std::fs::read_to_string(out.join("sweep_optimisation_change_percent.svg")).unwrap();
    assert!(svg.contains("protocol.pibb.lambda"), "numeric axis");
    let md = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(md.contains("| protocol.pibb.lambda=0.8 | 3 | B |"), "{md}");
}

/// A robustness sweep (two observer models, one sensitivity variant): the aggregate has every
/// claim's mean ± CI per configuration and `robustness.md`, the claims table per model.
#[test]
fn busch_robustness_sweep_writes_the_claims_table() {
    let tmp = tempfile::tempdir().unwrap();
    let base = StudyConfig {
        experiments: vec![Experiment::A, Experiment::B],
        observers_ab: 2,
        protocol: ProtocolConfig {
            habituation_trials: 16,
            optimisation_trials: 16,
            ..Default::default()
        },
        threads: 1,
        figures: false,
        ..Default::default()
    };
    std::fs::write(
        tmp.path().join("base.json"),
        serde_json::to_string(&base).unwrap(),
    )
    .unwrap();
    let file = tmp.path().join("robust.toml");
    std::fs::write(
        &file,
        "study = \"busch\"\nbase = \"base.json\"\nseeds = [0, 1]\nlist = [\n  \
         { \"population.model\" = \"DraganMemory\" },\n  \
         { \"population.model\" = \"DraganMemory\", \"population.base.beta\" = 270.0 },\n  \
         { \"population.model\" = \"LearningOnly\" },\n]\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    sweep(
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        true,
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("sweep_summary.json")).unwrap()).unwrap();
    let m = &s["configurations"][0]["metrics"]["claims.A1.size"];
    assert_eq!(m["n"], 2, "{m}");
    let md = std::fs::read_to_string(out.join("robustness.md")).unwrap();
    assert!(
        md.contains("| claim | dragan_memory (default) | learning_only (default) |"),
        "{md}"
    );
    assert!(md.contains("### dragan_memory: sensitivity"), "{md}");
    assert!(md.contains("population.base.beta = 270.0"), "{md}");
    assert!(!md.contains("### learning_only: sensitivity"), "{md}");
    let a1 = md
        .lines()
        .find(|l| l.starts_with("| A1 A: T_subject falls"))
        .unwrap_or_else(|| panic!("no A1 row: {md}"));
    // two model columns, each "mean · sign/2 · for/against (median p)"
    assert_eq!(a1.matches("/2 · ").count(), 2, "{a1}");
    assert!(!md.contains("| C1"), "C did not run: {md}");
}
