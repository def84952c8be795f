//! The seed corpus: small valid files of every target, written by the libraries themselves
//! (`cargo run --release -p legible-fuzz -- --make-corpus` regenerates `corpus/`; the output is
//! deterministic and committed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::targets::checkpoint_fixture as fx;

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf> {
    let path = dir.join(name);
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    std::fs::write(&path, bytes).map_err(|source| Error::Io {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

fn json<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut s = serde_json::to_vec_pretty(v).unwrap_or_default();
    s.push(b'\n');
    s
}

fn corpus_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Corpus {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// A three-link arm with every supported joint kind and primitive geometry.
const SMALL_URDF: &str = r#"<?xml version="1.0"?>
<robot name="fuzz_arm">
  <link name="base">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="upper">
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
    <inertial><mass value="1.0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="fore"/>
  <link name="slider"/>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.1"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 0.2" rpy="0 1.5708 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="extend" type="prismatic">
    <parent link="fore"/><child link="slider"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.1" effort="10" velocity="0.5"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="slider"/><child link="tip"/><origin xyz="0.05 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"#;

fn robomimic_demo(i: usize, t: usize) -> Result<robomimic::Demo> {
    let m = |k: usize, dim: usize| {
        robomimic::Matrix::new(
            dim,
            (0..t * dim)
                .map(|j| ((i * 100 + k * 10 + j) as f64 * 0.1).sin())
                .collect(),
        )
    };
    let mk = |r: robomimic::Result<robomimic::Matrix>| {
        r.map_err(|e| corpus_err(Path::new("robomimic demo"), e))
    };
    Ok(robomimic::Demo {
        name: format!("demo_{i}"),
        obs: BTreeMap::from([
            ("robot0_eef_pos".to_string(), mk(m(0, 3))?),
            ("cubeA_pos".to_string(), mk(m(1, 3))?),
            ("cubeB_pos".to_string(), mk(m(2, 3))?),
        ]),
        next_obs: (i == 0).then(BTreeMap::new),
        actions: mk(m(3, 4))?,
        rewards: (0..t).map(|j| if j + 1 == t { 1.0 } else { 0.0 }).collect(),
        dones: (0..t).map(|j| j + 1 == t).collect(),
        target: Some(i % 2),
        reset_seed: Some(40 + i as u64),
        mode: Some(["legible", "straight"][i % 2].to_string()),
    })
}

/// Writes every target's seed files under `dir` (`dir/<target>/...`); returns the files.
pub fn make(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .and_then(Path::parent)
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let read = |rel: &str| {
        let p = root.join(rel);
        std::fs::read(&p).map_err(|source| Error::Io { path: p, source })
    };

    // URDF
    let d = dir.join("urdf");
    out.push(write(&d, "panda.urdf", glmm_sim::PANDA_URDF.as_bytes())?);
    out.push(write(&d, "small_arm.urdf", SMALL_URDF.as_bytes())?);

    // robomimic HDF5: ours (tiny) and the two h5py fixtures.
    let d = dir.join("robomimic_hdf5");
    let mut ds = robomimic::Dataset::new(
        vec![robomimic_demo(0, 3)?, robomimic_demo(1, 4)?],
        serde_json::json!({"env_name": "TwoBlock", "type": 1, "env_kwargs": {"horizon": 400}}),
    );
    ds.split_train_valid(0.5, 1)
        .map_err(|e| corpus_err(&d, e))?;
    let p = d.join("ours_two_demos.hdf5");
    std::fs::create_dir_all(&d).map_err(|source| Error::Io {
        path: d.clone(),
        source,
    })?;
    ds.write_atomic(&p).map_err(|e| corpus_err(&p, e))?;
    out.push(p);
    for f in [
        "h5py_robomimic_style.hdf5",
        "h5py_robomimic_style_latest.hdf5",
    ] {
        let bytes = read(&format!("crates/robomimic/tests/dataset_fixtures/{f}"))?;
        out.push(write(&d, f, &bytes)?);
    }

    // GLMM study configs
    let d = dir.join("glmm_study_config");
    out.push(write(
        &d,
        "paper.json",
        &json(&glmm_study::StudyConfig::default()),
    )?);
    out.push(write(
        &d,
        "default_profile.json",
        &json(&glmm_study::StudyConfig::for_profile(
            glmm_study::Profile::Default,
        )),
    )?);
    out.push(write(
        &d,
        "glmm_robomimic_loss.json",
        &read("configs/glmm_robomimic_loss.json")?,
    )?);

    // Busch study configs
    let d = dir.join("busch_study_config");
    out.push(write(
        &d,
        "paper.json",
        &json(&busch_study::StudyConfig::default()),
    )?);
    out.push(write(
        &d,
        "experiment_a_quick.json",
        &json(&busch_study::StudyConfig {
            experiments: vec![busch_study::Experiment::A],
            observers_ab: 2,
            out: None,
            figures: false,
            quiet: true,
            ..Default::default()
        }),
    )?);

    // Replay files: a small one written here (two rollouts of one algorithm).
    let d = dir.join("replays");
    std::fs::create_dir_all(&d).map_err(|source| Error::Io {
        path: d.clone(),
        source,
    })?;
    let frames: Vec<f64> = (0..3 * 22).map(|j| j as f64 * 0.01).collect();
    let p = d.join("small.safetensors");
    legible_replay::write_replays(
        &p,
        0.05,
        2,
        &[legible_replay::AlgorithmFrames {
            name: "GLMM",
            prefix: "glmm",
            rollouts: vec![&frames, &frames[..2 * 22]],
        }],
    )
    .map_err(|e| corpus_err(&p, e))?;
    out.push(p);

    // Watch-and-predict designs
    let d = dir.join("watch_design");
    out.push(write(
        &d,
        "default.json",
        &json(&watch_predict::Design::default()),
    )?);
    out.push(write(
        &d,
        "online.json",
        &json(&watch_predict::Design {
            completion_code: Some("C0DE42".into()),
            completion_url: Some("https://app.prolific.com/submissions/complete?cc=C0DE42".into()),
            screen_out_url: Some("https://example.org/out".into()),
            ..Default::default()
        }),
    )?);

    // Model configs
    let d = dir.join("model_configs");
    use glmm_models as m;
    out.push(write(
        &d,
        "vae_config.json",
        &json(&m::VaeConfig::default()),
    )?);
    out.push(write(&d, "vae_config.fixture.json", &json(&fx::vae()))?);
    out.push(write(
        &d,
        "train_config.json",
        &json(&m::TrainConfig::default()),
    )?);
    out.push(write(
        &d,
        "classifier_config.json",
        &json(&m::ClassifierConfig::default()),
    )?);
    out.push(write(
        &d,
        "adam_config.json",
        &json(&m::AdamConfig::default()),
    )?);
    out.push(write(
        &d,
        "gmm_prior_config.json",
        &json(&m::GmmPriorConfig::default()),
    )?);
    out.push(write(
        &d,
        "window_config.json",
        &json(&m::WindowConfig::default()),
    )?);
    out.push(write(
        &d,
        "obs_normaliser.json",
        &json(fx::set().normaliser()),
    )?);
    out.push(write(
        &d,
        "glmm_config.json",
        &json(&m::GlmmConfig::default()),
    )?);
    out.push(write(
        &d,
        "vae_policy_config.json",
        &json(&m::VaePolicyConfig::default()),
    )?);
    out.push(write(
        &d,
        "pibb_config.json",
        &json(&pibb::PiBBConfig::default()),
    )?);

    // Checkpoints: a VAE and a classifier after one epoch.
    let d = dir.join("checkpoint");
    std::fs::create_dir_all(&d).map_err(|source| Error::Io {
        path: d.clone(),
        source,
    })?;
    let set = fx::set();
    let p = d.join("vae.safetensors");
    let mut t =
        m::Trainer::<m::Vae>::new(fx::vae(), fx::train(), &set).map_err(|e| corpus_err(&p, e))?;
    t.run_epoch(&set).map_err(|e| corpus_err(&p, e))?;
    t.save_checkpoint(&p).map_err(|e| corpus_err(&p, e))?;
    out.push(p);
    let p = d.join("classifier.safetensors");
    let mut t = m::Trainer::<m::LegibilityClassifier>::new(fx::classifier(), fx::train(), &set)
        .map_err(|e| corpus_err(&p, e))?;
    t.run_epoch(&set).map_err(|e| corpus_err(&p, e))?;
    t.save_checkpoint(&p).map_err(|e| corpus_err(&p, e))?;
    out.push(p);

    // PI^BB states: fresh, after two updates, with pending samples, reward-weighted decay.
    let d = dir.join("pibb_state");
    let cfg = pibb::PiBBConfig {
        n_samples: 3,
        seed: 7,
        ..Default::default()
    };
    let pe = |e: pibb::Error| corpus_err(&d, e);
    let fresh = pibb::PiBB::new(cfg.clone(), vec![1.0, -2.0, 0.5]).map_err(pe)?;
    out.push(write(&d, "fresh.json", fresh.to_json().as_bytes())?);
    let mut two = fresh.clone();
    for _ in 0..2 {
        let s = two.ask();
        let c: Vec<f64> = s.iter().map(|x| x.iter().map(|v| v * v).sum()).collect();
        two.tell(&c).map_err(pe)?;
    }
    out.push(write(&d, "two_updates.json", two.to_json().as_bytes())?);
    let mut pending = two.clone();
    let _ = pending.ask();
    out.push(write(&d, "pending.json", pending.to_json().as_bytes())?);
    let mut rw = pibb::PiBB::new(
        pibb::PiBBConfig {
            decay: pibb::CovarianceDecay::RewardWeighted {
                floor: 0.01,
                ceiling: 5.0,
            },
            ..cfg
        },
        vec![0.0, 1.0],
    )
    .map_err(pe)?;
    let s = rw.ask();
    rw.tell(&(0..s.len()).map(|k| k as f64).collect::<Vec<_>>())
        .map_err(pe)?;
    out.push(write(&d, "reward_weighted.json", rw.to_json().as_bytes())?);
    Ok(out)
}
