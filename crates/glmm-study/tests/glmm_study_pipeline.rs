//! The whole GLMM two-block study on a tiny budget: demos → training → rollouts → tables, figures,
//! summary. Checks the summary's structure, the files, that the same seed gives the same summary,
//! and that `demos_path` reloads the generated demos.

mod common;

use std::path::Path;

use common::{summary_json, tiny};
use glmm_models::VaeConfig;
use glmm_study::{self, Algorithm, Error, StudyConfig};

#[test]
fn tiny_study_end_to_end_is_structured_and_deterministic() {
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let sa = glmm_study::run(&tiny(&a)).unwrap();

    let v = summary_json(&a);
    assert_eq!(v["seed"], 0);
    assert!(v["config"].is_object());
    for name in ["VAE", "G-VAE", "GLMM"] {
        let alg = &v["algorithms"][name];
        assert!(alg.is_object(), "{name} missing from summary");
        assert_eq!(alg["n_rollouts"], 4, "{name}");
        let sr = alg["success_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&sr));
        // legibility is null exactly when nothing succeeded
        assert_eq!(
            alg["legibility_mean"].is_null(),
            alg["n_successes"] == 0,
            "{name}"
        );
        assert!(alg.get("legibility_std").is_some());
    }
    let n_alg = v["algorithms"].as_object().unwrap().len();
    assert_eq!(n_alg, 6, "VAE, G-VAE, GLMM, n-th best, two OOD filters");
    assert_eq!(v["order"][0], "VAE");
    assert_eq!(v["training"].as_array().unwrap().len(), 3);
    assert_eq!(v["demos"]["n_demos"], 4);
    for f in [
        "tables.txt",
        "rollouts.json",
        "timings.json",
        "provenance.json",
        "demos.hdf5",
        "fig4_legibility.svg",
        "fig4_legibility.png",
        "fig3_glmm.svg",
        "fig3_glmm.png",
        "fig3_vae.svg",
        "fig3_g_vae.png",
        "fig2b_all_demos.svg",
        "fig2c_top10_eq8.png",
    ] {
        assert!(a.join(f).is_file(), "{f} not written");
    }
    // The second legibility measure, beside Eq. 8: β from the demos, one value in [0, 1] per
    // successful rollout of every algorithm, and the length-adjusted paired comparisons.
    let post = &v["diagnostics"]["posterior_legibility"];
    assert!(
        post["calibration"]["beta"].as_f64().unwrap() > 0.0,
        "{post}"
    );
    assert_eq!(post["algorithms"].as_array().unwrap().len(), 6);
    for a in post["algorithms"].as_array().unwrap() {
        let name = a["name"].as_str().unwrap();
        let row = &v["algorithms"][name];
        let n = row["n_successes"].as_u64().unwrap() as usize;
        // The per-rollout values sit in the algorithm's row, where `aggregate` reads them.
        let vals = row["posterior_legibility"].as_array().unwrap();
        assert_eq!(vals.len(), n, "{name}");
        assert_eq!(row["posterior_legibility_mean"], a["mean"], "{name}");
        assert!(
            vals.iter()
                .all(|x| (0.0..=1.0).contains(&x.as_f64().unwrap()))
        );
    }
    assert!(
        std::fs::read_to_string(a.join("tables.txt"))
            .unwrap()
            .contains("Dragan legibility")
    );
    // The last epoch's losses per model as scalars (a sweep aggregates the VAE's KL in nats).
    for t in v["training"].as_array().unwrap() {
        let model = t["model"].as_str().unwrap();
        for pair in t["final_losses"].as_array().unwrap() {
            let (name, value) = (pair[0].as_str().unwrap(), &pair[1]);
            assert_eq!(&v["final_losses"][model][name], value, "{model} {name}");
        }
    }
    assert!(v["final_losses"]["VAE"]["kl"].as_f64().unwrap().is_finite());
    assert_eq!(sa.algorithms["GLMM"].n_rollouts, 4);
    assert_eq!(sa.get(&Algorithm::GLMM).unwrap().n_rollouts, 4);
    assert_eq!(sa.order[0], Algorithm::Vae);

    // Same seed, same summary (bit for bit, as JSON).
    let mut cb = tiny(&b);
    cb.demos_path = Some(a.join("demos.hdf5"));
    let sb = glmm_study::run(&cb).unwrap();
    let vb = summary_json(&b);
    assert_eq!(v["algorithms"], vb["algorithms"]);
    assert_eq!(v["training"], vb["training"]);
    assert_eq!(v["demos"]["normaliser"], vb["demos"]["normaliser"]);
    assert_eq!(sa.algorithms, sb.algorithms);

    // A bad config is a typed error naming the field, before anything runs.
    let bad = StudyConfig {
        n_rollouts: 1,
        ..tiny(&tmp.path().join("c"))
    };
    let err = glmm_study::run(&bad).unwrap_err().to_string();
    assert!(err.contains("n_rollouts"), "{err}");
    assert!(!tmp.path().join("c").exists());
}

#[test]
fn other_proposal_counts_add_glmm_runs_and_change_no_other_result() {
    // Issue 14, question 4: GLMM at other N on the same trained models. The models, the paper's
    // six algorithms and their rollouts must be those of the run without the extra counts.
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let (va, vb, b) =
        common::tiny_and_extended(tmp.path(), |c| c.other_proposal_counts = vec![16, 2]);
    assert_eq!(va["training"], vb["training"]);
    let (ra, rb) = (
        va["algorithms"].as_object().unwrap(),
        vb["algorithms"].as_object().unwrap(),
    );
    assert_eq!(ra.len(), 6);
    assert_eq!(rb.len(), 8);
    for name in ["GLMM (N=2)", "GLMM (N=16)"] {
        assert_eq!(rb[name]["n_rollouts"], 4, "{name}");
    }
    // The Welch tests of the paper's algorithms are unchanged (the new rows get theirs when
    // they have two successes; `tables` tests the pairing of every GLMM variant).
    let original: Vec<&serde_json::Value> = vb["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| ra.contains_key(c["a"].as_str().unwrap()))
        .collect();
    let before: Vec<&serde_json::Value> = va["comparisons"].as_array().unwrap().iter().collect();
    assert_eq!(original, before);
    // displayed by N between the n-th best and the OOD filters
    let order: Vec<&str> = vb["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(
        order[3..6],
        ["GLMM n-th best (n=2)", "GLMM (N=2)", "GLMM (N=16)"]
    );
    for f in ["fig3_glmm_n_2.svg", "fig3_glmm_n_16.png"] {
        assert!(b.join(f).is_file(), "{f} not written");
    }
    let tables = std::fs::read_to_string(b.join("tables.txt")).unwrap();
    assert!(tables.contains("GLMM (N=16)"), "{tables}");
    // Two proposal counts give different rollouts: the policy really uses its N.
    let actions_of = |name: &str| common::rollouts_of(&b, name);
    assert_ne!(actions_of("GLMM (N=2)"), actions_of("GLMM (N=16)"));
}

#[test]
fn an_interrupted_study_resumes_to_the_uninterrupted_result() {
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let four = |out: &Path| {
        let mut c = tiny(out);
        for b in [&mut c.vae, &mut c.gvae, &mut c.classifier] {
            b.train.n_epochs = 4;
        }
        c
    };
    let (full, cut) = (tmp.path().join("full"), tmp.path().join("cut"));
    glmm_study::run(&four(&full)).unwrap();

    // "Interrupted" after 2 of 4 epochs: the same run with a smaller budget into `cut` (a budget
    // may grow from an evaluated epoch; tests/resume.rs kills a run part-way instead).
    glmm_study::run(&tiny(&cut)).unwrap();
    // And the VAE's latest checkpoint lost (as if killed between the best and the last write):
    // the VAE resumes from its best checkpoint instead.
    let ckpt = cut.join("checkpoints");
    assert!(ckpt.join("vae.best.safetensors").is_file());
    std::fs::remove_file(ckpt.join("vae.last.safetensors")).unwrap();
    glmm_study::run(&four(&cut)).unwrap();

    let (a, mut b) = (summary_json(&full), summary_json(&cut));
    let resumed: Vec<_> = (0..3)
        .map(|k| b["training"][k]["resumed_from_epoch"].take())
        .collect();
    assert_eq!(
        a["training"][0]["resumed_from_epoch"],
        serde_json::Value::Null
    );
    // VAE from its best checkpoint (epoch 1 or 2), G-VAE and classifier from epoch 2.
    let vae_best = a["training"][0]["evaluations"][0]["success_rate"]
        .as_f64()
        .unwrap()
        >= a["training"][0]["evaluations"][1]["success_rate"]
            .as_f64()
            .unwrap();
    assert_eq!(resumed[0], if vae_best { 1 } else { 2 });
    assert_eq!(resumed[1], 2);
    assert_eq!(resumed[2], 2);
    assert_eq!(a["training"], b["training"]);
    assert_eq!(a["algorithms"], b["algorithms"]);

    // Another configuration is refused before anything runs, naming the field (the folder's
    // fingerprint; tests/resume.rs has one test per field group).
    let four_cut = four(&cut);
    let other = StudyConfig {
        vae_model: VaeConfig {
            kl_weight: 0.5,
            ..four_cut.vae_model.clone()
        },
        ..four_cut
    };
    match glmm_study::run(&other) {
        Err(Error::ResumeMismatch { field, .. }) => assert_eq!(field, "vae_model.kl_weight"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_classifier_is_measured_on_the_held_out_demos() {
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("held_out");
    // 10 demos: the demonstrator's 10 % split holds one out.
    let cfg = StudyConfig {
        n_demos: 10,
        ..tiny(&out)
    };
    glmm_study::run(&cfg).unwrap();
    let v = summary_json(&out);
    let clf = &v["training"][2];
    assert_eq!(clf["model"], "classifier");
    let h = &clf["held_out"];
    assert_eq!(h["n_demos"], 1, "{h}");
    let n_windows = h["n_windows"].as_u64().unwrap();
    assert!(n_windows > 0);
    let bins = h["reliability"].as_array().unwrap();
    assert_eq!(bins.len(), 10);
    let in_bins: u64 = bins.iter().map(|b| b["n"].as_u64().unwrap()).sum();
    assert_eq!(in_bins, n_windows, "every window in one bin");
    let ece = h["ece"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&ece));
    let modes: u64 = h["by_mode"]
        .as_object()
        .unwrap()
        .values()
        .map(|m| m["n_windows"].as_u64().unwrap())
        .sum();
    assert_eq!(
        modes, n_windows,
        "the demonstrator records every demo's mode"
    );
    assert!(out.join("classifier_reliability.svg").is_file());
    assert!(out.join("classifier_reliability.png").is_file());
    assert!(
        std::fs::read_to_string(out.join("tables.txt"))
            .unwrap()
            .contains("held-out demos")
    );

    // The split is the file's masks: a demo in both is refused, naming the option.
    let mut ds = robomimic::Dataset::read(out.join("demos.hdf5")).unwrap();
    let split = glmm_study::classifier_holdout::split(&ds).unwrap().unwrap();
    assert_eq!((split.train.len(), split.valid.len()), (9, 1));
    let valid = ds.masks["valid"].clone();
    ds.masks.get_mut("train").unwrap().extend(valid);
    let err = glmm_study::classifier_holdout::split(&ds)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("classifier_holdout") && err.contains("both"),
        "{err}"
    );
    ds.masks.remove("valid");
    let err = glmm_study::classifier_holdout::split(&ds)
        .unwrap_err()
        .to_string();
    assert!(err.contains("mask/valid"), "{err}");

    // Without hold-out the classifier trains on every demo and nothing is held out.
    let all = tmp.path().join("all");
    glmm_study::run(&StudyConfig {
        classifier_holdout: false,
        ..StudyConfig {
            n_demos: 10,
            ..tiny(&all)
        }
    })
    .unwrap();
    assert!(summary_json(&all)["training"][2]["held_out"].is_null());
    assert!(!all.join("classifier_reliability.svg").exists());
}
