//! The U-Net diffusion actor in the study (issue 31), on the tiny budget and a tiny network: with
//! `diffusion.unet` the U-Net pair replaces the MLP pair, trains on its own windows (T_o = 2,
//! H = 16), checkpoints under its own stems, resumes to the same summary and rolls out beside the
//! paper's algorithms without changing them; its bad settings are named `diffusion.unet.…`
//! before anything runs; without `unet` the config's JSON is what it was.

mod common;

use common::{summary_json, tiny, tiny_diffusion, tiny_unet};
use glmm_models::{UnetDenoiser, UnetNoiseAwareClassifier};
use glmm_study::{StudyConfig, UnetActorConfig};
use serde_json::json;

const DIFFUSION_ROWS: [&str; 5] = [
    "Diffusion",
    "Diffusion CG (w=0)",
    "Diffusion CG (w=2)",
    "Diffusion CFG (scale=1)",
    "Diffusion best-of-N (N=4)",
];

#[test]
fn the_unet_actor_trains_checkpoints_resumes_and_rolls_out() {
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    // The paper's models and algorithms are untouched (own seeds, appended to the list).
    let (va, vb, b) = common::tiny_and_extended(tmp.path(), |c| c.diffusion = Some(tiny_unet()));
    let cb = StudyConfig {
        diffusion: Some(tiny_unet()),
        ..tiny(&b)
    };
    let (ra, rb) = (
        va["algorithms"].as_object().unwrap(),
        vb["algorithms"].as_object().unwrap(),
    );
    assert_eq!(rb.len(), ra.len() + DIFFUSION_ROWS.len());
    let tb = vb["training"].as_array().unwrap();
    assert_eq!(tb.len(), 5);
    assert_eq!(tb[3]["model"], "U-Net denoiser");
    assert_eq!(tb[4]["model"], "U-Net noise-aware classifier");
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
    // The summary's config records the network.
    assert_eq!(
        vb["config"]["diffusion"]["unet"]["denoiser"]["net"]["down_dims"],
        json!([8, 16])
    );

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
    }
    let of = |name: &str| common::rollouts_of(&b, name);
    assert_ne!(of("Diffusion CG (w=0)"), of("Diffusion CG (w=2)"));
    assert_ne!(of("Diffusion"), of("Diffusion best-of-N (N=4)"));

    // Its own checkpoints (the MLP pair does not train), each carrying the one scaling fitted on
    // the U-Net's 16-step windows.
    let ckpt = b.join("checkpoints");
    for f in [
        "unet_denoiser.last.safetensors",
        "unet_denoiser.best.safetensors",
        "unet_noise_aware_classifier.last.safetensors",
    ] {
        assert!(ckpt.join(f).is_file(), "{f}");
    }
    for f in [
        "denoiser.last.safetensors",
        "noise_aware_classifier.last.safetensors",
    ] {
        assert!(!ckpt.join(f).exists(), "{f}");
    }
    let den =
        glmm_models::load_trained::<UnetDenoiser>(&ckpt.join("unet_denoiser.last.safetensors"))
            .unwrap();
    let nac = glmm_models::load_trained::<UnetNoiseAwareClassifier>(
        &ckpt.join("unet_noise_aware_classifier.last.safetensors"),
    )
    .unwrap();
    assert_eq!((den.windows.horizon, den.windows.obs_horizon), (16, 2));
    assert_eq!(nac.windows, den.windows);
    let scaling = den.model.config().action_scaling.clone().expect("fitted");
    assert_eq!(nac.model.config().action_scaling.as_ref(), Some(&scaling));
    assert!(
        (0..4).all(|j| scaling.min[j] < scaling.max[j]),
        "{scaling:?}"
    );

    // A second run into the folder resumes every network and gives the same summary and
    // rollouts.
    let rollouts = std::fs::read(b.join("rollouts.json")).unwrap();
    glmm_study::run(&cb).unwrap();
    let mut again = summary_json(&b);
    let mut first = vb.clone();
    for k in 0..5 {
        assert_eq!(
            again["training"][k]["resumed_from_epoch"].take(),
            json!(2),
            "model {k}"
        );
        first["training"][k]["resumed_from_epoch"].take();
    }
    assert_eq!(again, first);
    assert_eq!(std::fs::read(b.join("rollouts.json")).unwrap(), rollouts);

    // A U-Net checkpoint under the MLP's stem is refused by its kind, naming the file: the
    // paper-only folder `a`, recorded as the MLP actor's, with the U-Net's denoiser copied in.
    let a = tmp.path().join("a");
    let mlp = StudyConfig {
        diffusion: Some(tiny_diffusion()),
        ..tiny(&a)
    };
    let fp_file = a.join(glmm_study::FINGERPRINT_FILE);
    let mut fp: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&fp_file).unwrap()).unwrap();
    fp["config"] = glmm_study::Fingerprint::of_config(&mlp).unwrap().config;
    std::fs::write(&fp_file, serde_json::to_vec(&fp).unwrap()).unwrap();
    std::fs::copy(
        ckpt.join("unet_denoiser.last.safetensors"),
        a.join("checkpoints/denoiser.last.safetensors"),
    )
    .unwrap();
    match glmm_study::run(&mlp) {
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains("denoiser.last.safetensors"), "{msg}");
        }
        Ok(_) => panic!("a U-Net checkpoint resumed as the MLP denoiser"),
    }
}

#[test]
fn a_unet_checkpoint_without_a_fingerprint_is_refused() {
    // `first_checkpoint` sees the U-Net's stems: a folder holding only a U-Net checkpoint and
    // no fingerprint is not adopted.
    let tmp = tempfile::tempdir().unwrap();
    let ckpt = tmp.path().join("checkpoints");
    std::fs::create_dir_all(&ckpt).unwrap();
    std::fs::write(
        ckpt.join("unet_noise_aware_classifier.last.safetensors"),
        b"x",
    )
    .unwrap();
    let cfg = StudyConfig {
        diffusion: Some(tiny_unet()),
        ..tiny(tmp.path())
    };
    match glmm_study::run(&cfg) {
        Err(glmm_study::Error::ResumeWithoutFingerprint { checkpoint, .. }) => assert!(
            checkpoint.ends_with("unet_noise_aware_classifier.last.safetensors"),
            "{checkpoint:?}"
        ),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_unet_actor_writes_the_same_results_for_one_and_two_jobs() {
    // With two jobs it trains on the G-VAE's thread.
    common::require_one_compute_thread();
    let tmp = tempfile::tempdir().unwrap();
    let run = |jobs: usize| {
        let out = tmp.path().join(format!("jobs{jobs}"));
        let cfg = StudyConfig {
            diffusion: Some(tiny_unet()),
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

#[test]
fn bad_unet_settings_are_named_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    type Edit = fn(&mut UnetActorConfig);
    let cases: [(Edit, &str); 6] = [
        (
            |u| u.denoiser.obs_dim = 28,
            "diffusion.unet.denoiser.obs_dim",
        ),
        (
            |u| u.noise_aware_classifier.horizon = 12,
            "diffusion.unet.noise_aware_classifier.horizon",
        ),
        (|u| u.action_horizon = 16, "diffusion.unet.action_horizon"),
        (
            |u| u.denoiser.net.down_dims = vec![6, 16],
            "diffusion.unet.denoiser.net.down_dims[0]",
        ),
        // best-of-4 needs T_o − 1 + T_p = 11 ≤ H
        (
            |u| {
                u.denoiser.horizon = 8;
                u.noise_aware_classifier.horizon = 8;
                u.action_horizon = 4;
            },
            "diffusion.unet.denoiser.horizon",
        ),
        (
            |u| {
                u.noise_aware_classifier.action_scaling = Some(glmm_models::ActionScaling {
                    min: vec![-1.0; 4],
                    max: vec![1.0; 4],
                })
            },
            "diffusion.unet.noise_aware_classifier.action_scaling",
        ),
    ];
    for (k, (edit, field)) in cases.into_iter().enumerate() {
        let out = tmp.path().join(k.to_string());
        let mut d = tiny_unet();
        edit(d.unet.as_mut().unwrap());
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
}

#[test]
fn without_unet_the_config_json_and_fingerprint_are_unchanged() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = StudyConfig {
        diffusion: Some(tiny_diffusion()),
        ..tiny(tmp.path())
    };
    // The diffusion block's keys are the ones it had before the U-Net existed.
    let v = serde_json::to_value(&cfg).unwrap();
    let mut keys: Vec<&str> = v["diffusion"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "best_of_n",
            "classifier_weights",
            "denoiser",
            "denoiser_training",
            "fit_action_scaling",
            "free_scales",
            "noise_aware_classifier",
            "noise_aware_classifier_training",
            "sampler"
        ]
    );
    let fp = glmm_study::Fingerprint::of_config(&cfg).unwrap();
    assert!(fp.config["diffusion"].get("unet").is_none());
    assert!(!serde_json::to_string(&fp).unwrap().contains("unet"));
    // An explicit `"unet": null` reads as the MLP actor and writes as before.
    let mut with_null = v.clone();
    with_null["diffusion"]["unet"] = serde_json::Value::Null;
    let back: StudyConfig = serde_json::from_value(with_null).unwrap();
    assert_eq!(serde_json::to_value(&back).unwrap(), v);
    // With the U-Net the folder's fingerprint differs from the MLP actor's at `diffusion.unet`.
    let unet = StudyConfig {
        diffusion: Some(tiny_unet()),
        ..cfg.clone()
    };
    let diffs = glmm_study::config_differences(&fp.config, &unet).unwrap();
    assert_eq!(diffs.len(), 1, "{diffs:?}");
    assert_eq!(diffs[0].field, "diffusion.unet");
}
