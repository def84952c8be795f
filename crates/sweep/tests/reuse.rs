//! `sweep export` and `sweep run --reuse-from`: a sweep's exported records aggregate to its own
//! summary; a run whose study config another finished sweep already ran (here with a different
//! override that gives the same config) is copied from those records, not run again; its files
//! equal the origin's byte for byte and its marker names the origin; a run with another config
//! still runs.

mod common;

use common::{stdout, sweep, tiny_glmm, tiny_sweep};

#[test]
fn a_run_with_the_same_config_is_copied_from_the_other_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    // sweep A: n_proposals ∈ {4, 8}, seed 0 (the tiny base has n_proposals 8, KL weight 1e-3)
    let a_file = tiny_sweep(tmp.path(), "a", &[0]);
    let a = tmp.path().join("a_out");
    sweep(
        &[
            "run",
            a_file.to_str().unwrap(),
            "--out",
            a.to_str().unwrap(),
            "--quiet",
        ],
        true,
    );
    // A's records (no checkpoints, demos or rollouts), as kept in git between machines: they
    // aggregate to A's own bytes, and B reuses from them
    let rec = tmp.path().join("a_records");
    let o = sweep(
        &["export", a.to_str().unwrap(), rec.to_str().unwrap()],
        true,
    );
    assert!(
        stdout(&o).contains("exported the records of 2 of 2 runs"),
        "{}",
        stdout(&o)
    );
    sweep(&["aggregate", rec.to_str().unwrap()], true);
    assert!(
        std::fs::read(rec.join("sweep_summary.json")).unwrap()
            == std::fs::read(a.join("sweep_summary.json")).unwrap(),
        "the records aggregate to the sweep's own summary"
    );
    assert_eq!(tiny_glmm().n_proposals, 8);
    assert_eq!(tiny_glmm().vae_model.kl_weight, 1e-2);
    // sweep B: KL weight ∈ {1e-2, 0.5} over the same base: its first run computes what A's
    // n_proposals = 8 run computed
    let b_file = tmp.path().join("b.toml");
    std::fs::write(
        &b_file,
        "study = \"glmm\"\nbase = \"base.json\"\nseeds = [0]\n\n[grid]\n\"vae_model.kl_weight\" = [0.01, 0.5]\n",
    )
    .unwrap();
    let b = tmp.path().join("b_out");
    let o = sweep(
        &[
            "run",
            b_file.to_str().unwrap(),
            "--out",
            b.to_str().unwrap(),
            "--reuse-from",
            rec.to_str().unwrap(),
            "--quiet",
        ],
        true,
    );
    let text = stdout(&o);
    assert!(text.contains("reused 1 finished runs from"), "{text}");
    assert!(text.contains("2 runs, 1 already done, 1 to run"), "{text}");
    assert!(
        text.contains("ran 1 runs, skipped 1 finished ones"),
        "{text}"
    );

    let a_plan = sweep::Plan::open(&a).unwrap();
    let rec_plan = sweep::Plan::open(&rec).unwrap();
    let b_plan = sweep::Plan::open(&b).unwrap();
    let origin = a_plan
        .runs()
        .iter()
        .find(|r| r.config_id == "n_proposals=8")
        .unwrap();
    let copied = b_plan
        .runs()
        .iter()
        .find(|r| r.config_id == "vae_model.kl_weight=0.01")
        .unwrap();
    // Every record file the origin has (`checkpoints_from.json` only when it took its models).
    for f in sweep::RECORD_FILES {
        let read = |p: std::path::PathBuf| std::fs::read(p).ok();
        let theirs = read(a_plan.run_dir(origin).join(f));
        assert!(
            theirs.is_some() || f == glmm_study::CHECKPOINTS_FROM_FILE,
            "{f} missing"
        );
        assert!(
            theirs == read(b_plan.run_dir(copied).join(f)),
            "{f} differs from the origin's"
        );
    }
    let marker: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b_plan.marker(copied)).unwrap()).unwrap();
    assert_eq!(
        marker["reused_from"].as_str().unwrap(),
        rec_plan.run_dir(origin).to_str().unwrap()
    );
    for heavy in ["checkpoints", "rollouts.json", "demos.hdf5"] {
        assert!(
            !rec_plan.run_dir(origin).join(heavy).exists(),
            "{heavy} exported"
        );
    }
    // the copy has no exec log: it was never run here; the other run was
    assert!(!b_plan.run_dir(copied).join("sweep_exec.log").exists());
    let other = b_plan.runs().iter().find(|r| r.id != copied.id).unwrap();
    assert!(b_plan.run_dir(other).join("sweep_exec.log").is_file());
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b_plan.marker(other)).unwrap()).unwrap();
    assert!(m.get("reused_from").is_none(), "{m}");
}
