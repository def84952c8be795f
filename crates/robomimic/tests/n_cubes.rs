//! Datasets with N cubes (issue 30): N = 4 round-trips in robomimic's `SequenceDataset` layout,
//! N = 2 writes the bytes it wrote before N cubes existed, and a file of the wrong or of an
//! inconsistent cube count is refused before anything else is read.

use std::collections::BTreeMap;

use robomimic::{Dataset, Demo, Matrix};
use sha2::{Digest, Sha256};

/// The obs keys of the two-block scene with `n` cubes, as glmm-sim's `obs_layout(n)` names
/// them (key, width): the robot's three, then per cube `cube{L}_pos`, `cube{L}_quat`,
/// `gripper_to_cube{L}`, L = A, B, C, …
fn layout(n: usize) -> Vec<(String, usize)> {
    let mut keys = vec![
        ("robot0_eef_pos".to_string(), 3),
        ("robot0_eef_quat".to_string(), 4),
        ("robot0_gripper_qpos".to_string(), 2),
    ];
    for l in ['A', 'B', 'C', 'D', 'E'].into_iter().take(n) {
        keys.push((format!("cube{l}_pos"), 3));
        keys.push((format!("cube{l}_quat"), 4));
        keys.push((format!("gripper_to_cube{l}"), 3));
    }
    keys
}

/// Demo `i` of an `n`-cube dataset, `t` steps, deterministic values.
fn demo(n: usize, i: usize, t: usize) -> Demo {
    let m = |k: usize, dim: usize, shift: usize| {
        Matrix::new(
            dim,
            (0..t)
                .flat_map(|j| {
                    (0..dim).map(move |c| {
                        ((i * 7919 + (j + shift) * 31 + c * 7 + k * 101) as f64 * 0.013).sin()
                    })
                })
                .collect(),
        )
        .unwrap()
    };
    let obs = |shift: usize| {
        layout(n)
            .into_iter()
            .enumerate()
            .map(|(k, (key, dim))| (key, m(k, dim, shift)))
            .collect::<BTreeMap<_, _>>()
    };
    Demo {
        name: format!("demo_{i}"),
        obs: obs(0),
        next_obs: Some(obs(1)),
        actions: Matrix::new(
            4,
            (0..t * 4).map(|j| ((j + i) as f64 * 0.37).cos()).collect(),
        )
        .unwrap(),
        rewards: (0..t).map(|j| if j + 1 == t { 1.0 } else { 0.0 }).collect(),
        dones: (0..t).map(|j| j + 1 == t).collect(),
        target: Some(i % n),
        reset_seed: Some(1000 + i as u64),
        mode: Some(["legible", "arc", "straight", "deceptive"][i % 4].to_string()),
    }
}

fn dataset(n: usize, n_demos: usize) -> Dataset {
    let mut ds = Dataset::new(
        (0..n_demos).map(|i| demo(n, i, 6 + i % 4)).collect(),
        serde_json::json!({
            "env_name": "TwoBlockPick",
            "type": 1,
            "env_kwargs": {"horizon": 400, "n_cubes": n},
        }),
    );
    ds.split_train_valid(0.25, 3).unwrap();
    ds
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// N = 2 writes the bytes it wrote before datasets had N cubes. The hash was recorded by this
/// test against the code of commit 027a030 (before issue 30's stage 2 touched this crate).
#[test]
fn two_cubes_write_the_same_bytes_as_before() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    dataset(2, 10).write_atomic(&path)?;
    let hash = sha256_hex(&std::fs::read(&path)?);
    assert_eq!(
        hash,
        "11eefd6dfc06d3de2f21fd66ae4c11e4bf8e45c45e6f30afccbb4b0788c4e618"
    );
    Ok(())
}

#[test]
fn four_cubes_round_trip() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    let ds = dataset(4, 9);
    assert_eq!(ds.n_cubes()?, 4);
    ds.write_atomic(&path)?;
    let back = Dataset::read_n_cubes(&path, 4)?;
    assert_eq!(back, ds);
    assert_eq!(Dataset::read(&path)?, ds);
    assert_eq!(back.n_cubes()?, 4);
    assert_eq!(back.env_args["env_kwargs"]["n_cubes"], 4);
    assert_eq!(back.masks["valid"].len(), 2);
    assert_eq!(back.masks["train"].len(), 7);
    for d in &back.demos {
        for group in [&d.obs, d.next_obs.as_ref().unwrap()] {
            let keys: Vec<(String, usize)> =
                group.iter().map(|(k, m)| (k.clone(), m.dim())).collect();
            let mut want = layout(4);
            want.sort();
            assert_eq!(keys, want, "{}", d.name);
        }
        let starts = d.cube_starts()?;
        assert_eq!(starts.len(), 4);
        for (k, s) in starts.iter().enumerate() {
            let key = robomimic::cube_pos_key(k).unwrap();
            assert_eq!(key, layout(4)[3 + 3 * k].0);
            assert_eq!(&s[..], d.obs[key].row(0).unwrap());
        }
        let e = d.eq8_episode()?;
        assert_eq!((e.goals, e.target), (starts, d.target.unwrap()));
    }
    assert_eq!(robomimic::cube_pos_key(robomimic::MAX_CUBES), None);
    assert_eq!(robomimic::CUBE_POS_KEYS, ["cubeA_pos", "cubeB_pos"]);
    Ok(())
}

/// The HDF5 paths robomimic's `SequenceDataset` reads, in a four-cube file.
#[test]
fn four_cubes_keep_sequence_dataset_layout() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    let ds = dataset(4, 5);
    ds.write_atomic(&path)?;
    let f = rust_hdf5::H5File::open(&path)?;
    let root = f.root_group();
    let mut top = root.group_names()?;
    top.sort();
    assert_eq!(top, ["data", "mask"]);
    let data = root.group("data")?;
    let env: serde_json::Value = serde_json::from_str(&data.attr("env_args")?.read_string()?)?;
    assert_eq!(env, ds.env_args);
    let total = data.attr("total")?.read_numeric_as::<i64>()?;
    assert_eq!(total, [ds.total() as i64]);
    let mut names = data.group_names()?;
    names.sort();
    assert_eq!(names, ["demo_0", "demo_1", "demo_2", "demo_3", "demo_4"]);
    for d in &ds.demos {
        let g = data.group(&d.name)?;
        let t = d.num_samples();
        let n = g.attr("num_samples")?.read_numeric_as::<i64>()?;
        assert_eq!(n, [t as i64]);
        let mut sub = g.group_names()?;
        sub.sort();
        assert_eq!(sub, ["next_obs", "obs"]);
        for (group, _) in [("obs", 0), ("next_obs", 1)] {
            for (key, dim) in layout(4) {
                let p = format!("data/{}/{group}/{key}", d.name);
                assert_eq!(f.dataset(&p)?.shape(), [t, dim], "{p}");
            }
            assert_eq!(g.group(group)?.dataset_names()?.len(), layout(4).len());
        }
        let shape = |k: &str| {
            f.dataset(&format!("data/{}/{k}", d.name))
                .map(|x| x.shape())
        };
        assert_eq!(shape("actions")?, [t, 4]);
        assert_eq!(shape("rewards")?, [t]);
        assert_eq!(shape("dones")?, [t]);
    }
    for split in ["train", "valid"] {
        let names = f.dataset(&format!("mask/{split}"))?.read_strings()?;
        assert_eq!(names, ds.masks[split]);
    }
    Ok(())
}

/// A bare file in the layout's shape, demo `name` with `n` cubes' `obs/cube{L}_pos` and
/// nothing else: no `env_args`, no `num_samples`, no actions. A reader that reports the cube
/// count of such a file checked it before anything else.
fn bare_file(path: &std::path::Path, demos: &[(&str, usize)]) -> anyhow::Result<()> {
    let f = rust_hdf5::H5File::create(path)?;
    let data = f.create_group("data")?;
    for &(name, n) in demos {
        let obs = data.create_group(name)?.create_group("obs")?;
        for k in 0..n {
            obs.new_dataset::<f64>()
                .shape([1, 3])
                .create(robomimic::cube_pos_key(k).unwrap())?
                .write_raw(&[0.5, 0.1 * k as f64, 0.82])?;
        }
    }
    f.close()?;
    Ok(())
}

#[test]
fn a_file_of_another_cube_count_is_refused_naming_file_demo_and_counts() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    dataset(4, 3).write_atomic(&path)?;
    let err = Dataset::read_n_cubes(&path, 2).unwrap_err();
    assert!(
        matches!(&err, robomimic::Error::CubeCount { file, demo, expected: 2, found: 4 }
            if file == &path && demo == "demo_0"),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("demo_0") && msg.contains('4') && msg.contains('2'),
        "{msg}"
    );

    // Before anything else: a file with nothing but three cubes' keys.
    let bare = dir.path().join("bare.hdf5");
    bare_file(&bare, &[("demo_0", 3), ("demo_1", 3)])?;
    assert!(matches!(
        Dataset::read_n_cubes(&bare, 4),
        Err(robomimic::Error::CubeCount {
            expected: 4,
            found: 3,
            ..
        })
    ));
    // With the right count the reader goes on and finds what is missing.
    assert!(matches!(
        Dataset::read_n_cubes(&bare, 3),
        Err(robomimic::Error::MissingKey { .. })
    ));
    Ok(())
}

#[test]
fn demos_of_different_cube_counts_are_refused_before_anything_else() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let bare = dir.path().join("mixed.hdf5");
    bare_file(&bare, &[("demo_0", 4), ("demo_1", 4), ("demo_2", 3)])?;
    for err in [
        Dataset::read(&bare).unwrap_err(),
        Dataset::read_n_cubes(&bare, 4).unwrap_err(),
    ] {
        assert!(
            matches!(&err, robomimic::Error::InconsistentCubeCount {
                file, demo, found: 3, first_demo, first: 4 }
                if file == &bare && demo == "demo_2" && first_demo == "demo_0"),
            "{err:?}"
        );
        assert!(err.to_string().contains("demo_2"));
    }

    // Writing such a dataset is refused too, before touching the disk.
    let mut ds = dataset(4, 3);
    for k in ["cubeD_pos", "cubeD_quat", "gripper_to_cubeD"] {
        ds.demos[1].obs.remove(k);
    }
    let path = dir.path().join("never.hdf5");
    assert!(matches!(
        ds.write_atomic(&path),
        Err(robomimic::Error::InconsistentCubeCount {
            found: 3,
            first: 4,
            ..
        })
    ));
    assert!(!path.exists());

    // A gap in the cube keys names the key after it.
    let mut d = demo(4, 0, 3);
    d.obs.remove("cubeB_pos");
    assert!(matches!(
        d.n_cubes(),
        Err(robomimic::Error::BadValue { key, .. }) if key == "data/demo_0/obs/cubeC_pos"
    ));
    Ok(())
}

#[test]
fn a_target_that_is_not_a_cube_is_refused_naming_demo_and_both_numbers() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    let mut ds = dataset(4, 3);
    ds.demos[2].target = Some(4);
    let err = ds.demos[2].eq8_episode().unwrap_err();
    assert!(matches!(
        &err,
        robomimic::Error::TargetOutOfRange { demo, target: 4, n_cubes: 4, .. } if demo == "demo_2"
    ));
    ds.write_atomic(&path)?; // the format itself does not know targets
    let err = Dataset::read_n_cubes(&path, 4).unwrap_err();
    assert!(
        matches!(&err, robomimic::Error::TargetOutOfRange { file, demo, target: 4, n_cubes: 4 }
            if file == &path && demo == "demo_2"),
        "{err:?}"
    );
    assert!(err.to_string().contains("demo_2"));
    Ok(())
}
