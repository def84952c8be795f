//! robomimic-layout HDF5: write → read round trips and atomic writes.

use std::collections::BTreeMap;

use robomimic::Error;
use robomimic::{Dataset, Demo, Matrix};

fn demo(i: usize, t: usize) -> Demo {
    let f = |k: usize, j: usize, c: usize| {
        (i * 1000 + j * 10 + c) as f64 * 0.001 + k as f64 + 1.0 / 3.0
    };
    let m = |k: usize, dim: usize| {
        Matrix::new(
            dim,
            (0..t)
                .flat_map(|j| (0..dim).map(move |c| f(k, j, c)))
                .collect(),
        )
        .unwrap()
    };
    Demo {
        name: format!("demo_{i}"),
        obs: BTreeMap::from([
            ("robot0_eef_pos".to_string(), m(0, 3)),
            ("robot0_eef_quat".to_string(), m(1, 4)),
            ("robot0_gripper_qpos".to_string(), m(2, 2)),
            ("cubeA_pos".to_string(), m(3, 3)),
        ]),
        // Every other demo carries next_obs (robomimic's loader reads it by default).
        next_obs: i
            .is_multiple_of(2)
            .then(|| BTreeMap::from([("robot0_eef_pos".to_string(), m(7, 3))])),
        actions: Matrix::new(4, (0..t * 4).map(|j| ((j as f64) * 0.37).sin()).collect()).unwrap(),
        rewards: (0..t).map(|j| if j + 1 == t { 1.0 } else { 0.0 }).collect(),
        dones: (0..t).map(|j| j + 1 == t).collect(),
        target: Some(i % 2),
        reset_seed: Some(u64::MAX - i as u64),
        mode: Some(["legible", "straight", "deceptive", "arc"][i % 4].to_string()),
    }
}

fn dataset(n: usize) -> Dataset {
    let mut ds = Dataset::new(
        (0..n).map(|i| demo(i, 5 + i % 3)).collect(),
        serde_json::json!({"env_name": "TwoBlock", "type": 1, "env_kwargs": {"horizon": 400}}),
    );
    ds.split_train_valid(0.25, 7).unwrap();
    ds
}

#[test]
fn round_trip_is_exact() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    let ds = dataset(12);
    ds.write_atomic(&path)?;
    let back = Dataset::read(&path)?;
    // f64 is stored as f64: bit-for-bit equality, order included (demo_10 after demo_9).
    assert_eq!(back, ds);
    assert_eq!(back.total(), ds.total());
    assert_eq!(back.demos[10].name, "demo_10");
    assert_eq!(back.split("valid").unwrap().len(), 3);
    Ok(())
}

#[test]
fn optional_attributes_may_be_absent() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("plain.hdf5");
    let mut ds = dataset(3);
    ds.masks.clear();
    for d in &mut ds.demos {
        d.target = None;
        d.reset_seed = None;
        d.mode = None;
        d.next_obs = None;
    }
    ds.write_atomic(&path)?;
    assert_eq!(Dataset::read(&path)?, ds);
    Ok(())
}

#[test]
fn atomic_write_replaces_and_leaves_no_temporary_file() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    dataset(2).write_atomic(&path)?;
    let second = dataset(4);
    second.write_atomic(&path)?;
    assert_eq!(Dataset::read(&path)?, second);
    let entries: Vec<_> = std::fs::read_dir(dir.path())?
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(entries, vec![std::ffi::OsString::from("demos.hdf5")]);
    Ok(())
}

#[test]
fn invalid_dataset_is_refused_before_touching_the_destination() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("demos.hdf5");
    let good = dataset(2);
    good.write_atomic(&path)?;
    let before = std::fs::read(&path)?;

    let mut bad = dataset(3);
    bad.demos[1].rewards.pop();
    match bad.write_atomic(&path) {
        Err(Error::LengthMismatch {
            demo,
            key,
            expected,
            found,
            ..
        }) => {
            assert_eq!(demo.as_deref(), Some("demo_1"));
            assert_eq!(key, "data/demo_1/rewards");
            assert_eq!((expected, found), (6, 5));
        }
        other => panic!("expected LengthMismatch, got {other:?}"),
    }
    let mut nan = dataset(3);
    let obs = nan.demos[2].obs.get_mut("cubeA_pos").unwrap();
    let mut v = obs.as_slice().to_vec();
    v[4] = f64::NAN;
    *obs = Matrix::new(3, v)?;
    match nan.write_atomic(&path) {
        Err(Error::BadValue {
            demo, key, reason, ..
        }) => {
            assert_eq!(demo.as_deref(), Some("demo_2"));
            assert_eq!(key, "data/demo_2/obs/cubeA_pos");
            assert!(reason.contains("row 1, column 1"), "{reason}");
        }
        other => panic!("expected BadValue, got {other:?}"),
    }
    let mut short = dataset(3);
    let next = short.demos[0].next_obs.as_mut().unwrap();
    let eef = next.get_mut("robot0_eef_pos").unwrap();
    *eef = Matrix::new(3, eef.as_slice()[3..].to_vec())?;
    match short.write_atomic(&path) {
        Err(Error::LengthMismatch { demo, key, .. }) => {
            assert_eq!(demo.as_deref(), Some("demo_0"));
            assert_eq!(key, "data/demo_0/next_obs/robot0_eef_pos");
        }
        other => panic!("expected LengthMismatch, got {other:?}"),
    }
    let mut dup = dataset(2);
    dup.demos[1].name = "demo_0".into();
    assert!(matches!(
        dup.write_atomic(&path),
        Err(Error::BadValue { .. })
    ));
    let mut mask = dataset(2);
    mask.masks.insert("train".into(), vec!["demo_9".into()]);
    assert!(
        matches!(mask.write_atomic(&path), Err(Error::BadValue { key, .. }) if key == "mask/train")
    );

    assert_eq!(
        std::fs::read(&path)?,
        before,
        "destination changed by a refused write"
    );
    assert_eq!(
        std::fs::read_dir(dir.path())?.count(),
        1,
        "temporary file left behind"
    );
    Ok(())
}

#[test]
fn write_into_missing_directory_is_an_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/dir/demos.hdf5");
    let err = dataset(1).write_atomic(&path).unwrap_err();
    assert!(
        matches!(err, Error::Hdf5 { .. } | Error::Io { .. }),
        "{err:?}"
    );
    assert!(!path.exists());
}

#[test]
fn writes_are_byte_for_byte_reproducible() -> anyhow::Result<()> {
    // No timestamps or other run-dependent bytes: same dataset, same file.
    let dir = tempfile::tempdir()?;
    let (a, b) = (dir.path().join("a.hdf5"), dir.path().join("b.hdf5"));
    let ds = dataset(5);
    ds.write_atomic(&a)?;
    std::thread::sleep(std::time::Duration::from_millis(1100));
    ds.write_atomic(&b)?;
    assert_eq!(std::fs::read(&a)?, std::fs::read(&b)?);
    Ok(())
}
