//! `sweep failures` and the aggregate's `failure_anatomy.*` metrics: each finished GLMM run's
//! `failure_anatomy.json` (written by the study; `sweep failures` writes it again for runs that
//! finished before it existed), exported with the records, aggregated over seeds beside
//! `summary.json`'s numbers and drawn as `sweep_failure_kinds`; an exported folder (no rollouts, no replays) is an error naming
//! the run.

mod common;

use common::{stdout, sweep, tiny_sweep};

fn json(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

#[test]
fn the_failure_anatomy_is_written_exported_and_aggregated() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tiny_sweep(tmp.path(), "a", &[0, 1]);
    let out = tmp.path().join("a_out");
    let path = |p: &std::path::Path| p.to_str().unwrap().to_string();
    sweep(
        &["run", &path(&file), "--out", &path(&out), "--quiet"],
        true,
    );
    let plan = sweep::Plan::open(&out).unwrap();
    let anatomy = glmm_study::failure_anatomy::FILE_NAME;
    let run0 = plan.run_dir(&plan.runs()[0]);
    let by_study = json(&run0.join(anatomy));

    // a run that finished before the study wrote it: `sweep failures` writes the same record
    for r in plan.runs() {
        std::fs::remove_file(plan.run_dir(r).join(anatomy)).unwrap();
    }
    let o = sweep(&["failures", &path(&out)], true);
    assert_eq!(stdout(&o).matches("wrote ").count(), plan.runs().len());
    let again = json(&run0.join(anatomy));
    assert_eq!(again["algorithms"], by_study["algorithms"]);
    assert_eq!(again["thresholds"], by_study["thresholds"]);
    assert_eq!(
        again["format_version"],
        glmm_study::failure_anatomy::FORMAT_VERSION
    );
    assert!(
        by_study["made_by"].is_null(),
        "the run's provenance.json names its maker"
    );
    assert!(
        again["made_by"]["commit"].is_string(),
        "the analyser names itself"
    );

    // aggregated beside summary.json's numbers: the mean over the configuration's seeds
    sweep(&["aggregate", &path(&out)], true);
    let s = json(&out.join("sweep_summary.json"));
    let config = &plan.runs()[0].config_id;
    let metrics = s["configurations"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == *config)
        .unwrap()["metrics"]
        .clone();
    let runs: Vec<_> = plan
        .runs()
        .iter()
        .filter(|r| &r.config_id == config)
        .map(|r| json(&plan.run_dir(r).join(anatomy)))
        .collect();
    assert_eq!(runs.len(), 2);
    for field in ["n_failures", "closed_on_nothing", "never_closed"] {
        let want: f64 = runs
            .iter()
            .map(|a| a["algorithms"]["VAE"][field].as_f64().unwrap())
            .sum::<f64>()
            / 2.0;
        let m = &metrics[format!("failure_anatomy.VAE.{field}")];
        assert!(
            (m["mean"].as_f64().unwrap() - want).abs() < 1e-12,
            "{field}: {m} against {want}"
        );
    }
    assert!(
        metrics
            .get("failure_anatomy.VAE.by_nearest_cube.1.attempts")
            .is_some()
    );
    // one figure per configuration (the tiny sweep has two), the kinds on its x axis
    for i in 0..2 {
        let svg =
            std::fs::read_to_string(out.join(format!("sweep_failure_kinds_{i}.svg"))).unwrap();
        assert!(
            svg.contains("closed on nothing") && svg.contains("VAE"),
            "figure {i}"
        );
        // grouped bars with whiskers, not the line chart's bands across the kinds
        assert!(!svg.contains("<polygon"), "figure {i} has bands");
        assert!(out.join(format!("sweep_failure_kinds_{i}.png")).is_file());
    }
    // the thresholds and the analyser's provenance are not results
    assert!(
        !metrics
            .as_object()
            .unwrap()
            .keys()
            .any(|k| k.contains("made_by") || k.contains("thresholds"))
    );

    // exported with the records, which aggregate to the same summary
    let rec = tmp.path().join("records");
    sweep(&["export", &path(&out), &path(&rec)], true);
    assert_eq!(
        json(
            &sweep::Plan::open(&rec)
                .unwrap()
                .run_dir(&plan.runs()[0])
                .join(anatomy)
        ),
        again
    );
    sweep(&["aggregate", &path(&rec)], true);
    assert_eq!(
        std::fs::read(rec.join("sweep_summary.json")).unwrap(),
        std::fs::read(out.join("sweep_summary.json")).unwrap()
    );
    // but has nothing to measure it from
    let o = sweep(&["failures", &path(&rec)], false);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&plan.runs()[0].id) && err.contains("rollouts.json"),
        "{err}"
    );
}
