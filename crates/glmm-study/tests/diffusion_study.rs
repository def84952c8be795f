//! The diffusion actor in the study (issue 15), on the tiny budget: its algorithms run beside the
//! paper's on the same start states without changing any of them; the denoiser and the
//! noise-aware classifier train, checkpoint and resume like the other models; bad settings are
//! typed errors naming the field before anything runs.

mod common;

use common::{summary_json, tiny, tiny_diffusion};
use glmm_study::DiffusionStudyConfig;
use glmm_study::StudyConfig;
use serde_json::json;

const DIFFUSION_ROWS: [&str; 5] = [
    "Diffusion",
    "Diffusion CG (w=0)",
    "Diffusion CG (w=2)",
    "Diffusion CFG (scale=1)",
    "Diffusion best-of-N (N=4)",
];

#[test]
fn the_diffusion_actor_runs_beside_the_papers_algorithms_and_changes_none_of_them() {
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    // The paper's models and algorithms are untouched (own seeds, appended to the list).
    let (va, vb, b) =
        common::tiny_and_extended(tmp.path(), |c| c.diffusion = Some(tiny_diffusion()));
    let cb = StudyConfig {
        diffusion: Some(tiny_diffusion()),
        ..tiny(&b)
    };
    let (ra, rb) = (
        va["algorithms"].as_object().unwrap(),
        vb["algorithms"].as_object().unwrap(),
    );
    assert_eq!(rb.len(), ra.len() + DIFFUSION_ROWS.len());
    let tb = vb["training"].as_array().unwrap();
    assert_eq!(tb.len(), 5);
    assert_eq!(tb[3]["model"], "denoiser");
    assert_eq!(tb[4]["model"], "noise-aware classifier");
    assert_eq!(tb[3]["epochs"], 2);
    assert_eq!(
        tb[3]["evaluations"].as_array().unwrap().len(),
        2,
        "{}",
        tb[3]
    );
    for t in &tb[3..] {
        assert!(t["final_losses"][0][1].as_f64().unwrap().is_finite(), "{t}");
    }

    // Every diffusion algorithm ran its rollouts, in display order after GLMM's.
    let order: Vec<&str> = vb["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(order[order.len() - 5..], DIFFUSION_ROWS);
    for name in DIFFUSION_ROWS {
        assert_eq!(rb[name]["n_rollouts"], 4, "{name}");
        let sr = rb[name]["success_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&sr), "{name}");
        assert!(
            b.join(format!("fig3_{}.svg", glmm_study::figures::slug(name)))
                .is_file(),
            "{name}"
        );
    }
    // The second legibility measure covers them too.
    let post = vb["diagnostics"]["posterior_legibility"]["algorithms"]
        .as_array()
        .unwrap();
    assert_eq!(post.len(), rb.len());
    // Comparisons: each diffusion algorithm only against the baselines and GLMM.
    for c in vb["comparisons"].as_array().unwrap() {
        if c["a"].as_str().unwrap().starts_with("Diffusion") {
            assert!(
                ["VAE", "G-VAE", "GLMM"].contains(&c["b"].as_str().unwrap()),
                "{c}"
            );
        }
    }
    // Guidance changes the samples: w = 2 and best-of-4 do not roll out what w = 0 does.
    let of = |name: &str| common::rollouts_of(&b, name);
    assert_ne!(of("Diffusion CG (w=0)"), of("Diffusion CG (w=2)"));
    assert_ne!(of("Diffusion"), of("Diffusion best-of-N (N=4)"));

    // Checkpoints like the other models'; a second run into the folder resumes every network
    // and gives the same summary.
    for f in [
        "denoiser.last.safetensors",
        "denoiser.best.safetensors",
        "noise_aware_classifier.last.safetensors",
    ] {
        assert!(b.join("checkpoints").join(f).is_file(), "{f}");
    }
    // Both networks carry the one scaling fitted on the demos (the default
    // `fit_action_scaling`), in their checkpoints; the denoiser's averaged weights are kept.
    let den = glmm_models::load_trained::<glmm_models::Denoiser>(
        &b.join("checkpoints/denoiser.last.safetensors"),
    )
    .unwrap();
    let nac = glmm_models::load_trained::<glmm_models::NoiseAwareClassifier>(
        &b.join("checkpoints/noise_aware_classifier.last.safetensors"),
    )
    .unwrap();
    let scaling = den.model.config().action_scaling.clone().expect("fitted");
    assert_eq!(nac.model.config().action_scaling.as_ref(), Some(&scaling));
    assert_eq!(scaling.min.len(), 4);
    assert!(
        (0..4).all(|j| scaling.min[j] < scaling.max[j]),
        "{scaling:?}"
    );
    glmm_study::run(&cb).unwrap();
    let mut again = summary_json(&b);
    for k in 0..5 {
        assert_eq!(
            again["training"][k]["resumed_from_epoch"].take(),
            json!(2),
            "model {k}"
        );
    }
    assert_eq!(again["algorithms"], vb["algorithms"]);
}

#[test]
fn bad_diffusion_settings_are_named_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    type Edit = fn(&mut DiffusionStudyConfig);
    let cases: [(Edit, &str); 10] = [
        (
            |d| {
                d.denoiser.action_scaling = Some(glmm_models::ActionScaling {
                    min: vec![-1.0; 4],
                    max: vec![1.0; 4],
                })
            },
            "diffusion.denoiser.action_scaling",
        ),
        (
            |d| {
                d.fit_action_scaling = false;
                d.noise_aware_classifier.action_scaling = Some(glmm_models::ActionScaling {
                    min: vec![-1.0; 4],
                    max: vec![1.0; 4],
                })
            },
            "diffusion.noise_aware_classifier.action_scaling",
        ),
        (
            |d| d.classifier_weights = vec![-1.0],
            "diffusion.classifier_weights",
        ),
        (
            |d| d.free_scales = vec![1.0, f64::NAN],
            "diffusion.free_scales",
        ),
        (
            |d| d.classifier_weights = vec![2.0, 2.0],
            "diffusion.classifier_weights",
        ),
        (|d| d.denoiser.p_uncond = 0.0, "diffusion.denoiser.p_uncond"),
        (|d| d.denoiser.horizon = 5, "diffusion.denoiser.horizon"),
        (
            |d| d.noise_aware_classifier.schedule.steps = 50,
            "diffusion.noise_aware_classifier.schedule",
        ),
        (|d| d.sampler.steps = 0, "diffusion.sampler.steps"),
        (
            |d| {
                d.noise_aware_classifier_training
                    .selection
                    .eval_every_epochs = 5
            },
            "diffusion.noise_aware_classifier_training.selection.eval_every_epochs",
        ),
    ];
    for (k, (edit, field)) in cases.into_iter().enumerate() {
        let out = tmp.path().join(k.to_string());
        let mut d = tiny_diffusion();
        edit(&mut d);
        let cfg = StudyConfig {
            diffusion: Some(d),
            ..tiny(&out)
        };
        match glmm_study::run(&cfg) {
            Err(glmm_study::Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
        assert!(!out.exists(), "{field}: nothing may be written");
    }
    // Without the diffusion actor the config JSON has no such key (old folders' fingerprints).
    let v = serde_json::to_value(tiny(tmp.path())).unwrap();
    assert!(v.get("diffusion").is_none());
}

#[test]
fn the_diffusion_actor_writes_the_same_results_for_one_and_two_jobs() {
    // The guidance sweep's seed 4 ran with `--jobs 1` beside seeds run with `--jobs 2`.
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let run = |jobs: usize| {
        let out = tmp.path().join(format!("jobs{jobs}"));
        let cfg = StudyConfig {
            diffusion: Some(tiny_diffusion()),
            ..tiny(&out)
        };
        glmm_study::run_with(&cfg, &glmm_study::RunOptions { jobs }, &|_| Box::new(())).unwrap();
        out
    };
    let (one, two) = (run(1), run(2));
    let (s1, s2) = (summary_json(&one), summary_json(&two));
    assert!(s1["algorithms"].get("Diffusion CG (w=2)").is_some());
    assert_eq!(s1, s2);
    assert_eq!(
        std::fs::read(one.join("rollouts.json")).unwrap(),
        std::fs::read(two.join("rollouts.json")).unwrap()
    );
}
