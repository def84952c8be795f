//! Bad files give typed errors naming the file, demo and key; never a panic.

use std::collections::BTreeMap;
use std::path::Path;

use robomimic::Error;
use robomimic::{Dataset, Demo, Matrix};
use rust_hdf5::H5File;

fn small_dataset() -> Dataset {
    let demos = (0..3)
        .map(|i| Demo {
            name: format!("demo_{i}"),
            obs: BTreeMap::from([(
                "robot0_eef_pos".to_string(),
                Matrix::new(3, (0..12).map(|j| j as f64 * 0.1 + i as f64).collect()).unwrap(),
            )]),
            next_obs: None,
            actions: Matrix::new(4, vec![0.25; 16]).unwrap(),
            rewards: vec![0.0, 0.0, 0.0, 1.0],
            dones: vec![false, false, false, true],
            target: Some(i % 2),
            reset_seed: Some(i as u64),
            mode: Some("straight".into()),
        })
        .collect();
    let mut ds = Dataset::new(demos, serde_json::json!({"env_name": "TwoBlock"}));
    ds.masks
        .insert("train".into(), vec!["demo_0".into(), "demo_2".into()]);
    ds.masks.insert("valid".into(), vec!["demo_1".into()]);
    ds
}

/// Writes a robomimic-like file by hand with rust-hdf5, letting `tweak` break one thing.
/// `skip` names datasets/attributes to leave out ("actions", "num_samples", "env_args", "obs").
fn hand_written(path: &Path, skip: &[&str], eef_rows: usize, total: i64, env_args: &str) {
    let f = H5File::create(path).unwrap();
    let data = f.create_group("data").unwrap();
    if !skip.contains(&"env_args") {
        data.set_attr_string("env_args", env_args).unwrap();
    }
    data.set_attr_numeric("total", &total).unwrap();
    for i in 0..2 {
        let g = data.create_group(&format!("demo_{i}")).unwrap();
        if !(skip.contains(&"num_samples") && i == 1) {
            g.set_attr_numeric("num_samples", &4i64).unwrap();
        }
        if !(skip.contains(&"obs") && i == 1) {
            let obs = g.create_group("obs").unwrap();
            let rows = if i == 1 { eef_rows } else { 4 };
            obs.new_dataset::<f64>()
                .shape([rows, 3])
                .create("robot0_eef_pos")
                .unwrap()
                .write_raw(&vec![0.5f64; rows * 3])
                .unwrap();
        }
        if !(skip.contains(&"actions") && i == 1) {
            g.new_dataset::<f64>()
                .shape([4usize, 4])
                .create("actions")
                .unwrap()
                .write_raw(&[0.0f64; 16])
                .unwrap();
        }
        g.new_dataset::<f64>()
            .shape([4usize])
            .create("rewards")
            .unwrap()
            .write_raw(&[0.0f64; 4])
            .unwrap();
        g.new_dataset::<i64>()
            .shape([4usize])
            .create("dones")
            .unwrap()
            .write_raw(&[0i64, 0, 0, 1])
            .unwrap();
    }
    f.close().unwrap();
}

const ENV: &str = r#"{"env_name": "TwoBlock"}"#;

#[test]
fn hand_written_baseline_reads() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ok.hdf5");
    hand_written(&p, &[], 4, 8, ENV);
    let ds = Dataset::read(&p).unwrap();
    assert_eq!(ds.demos.len(), 2);
    assert_eq!(ds.total(), 8);
}

#[test]
fn missing_keys_are_named() {
    let dir = tempfile::tempdir().unwrap();
    for (skip, want_key, want_demo) in [
        ("actions", "data/demo_1/actions", Some("demo_1")),
        ("num_samples", "data/demo_1.num_samples", Some("demo_1")),
        ("obs", "data/demo_1/obs", Some("demo_1")),
        ("env_args", "data.env_args", None),
    ] {
        let p = dir.path().join(format!("missing_{skip}.hdf5"));
        hand_written(&p, &[skip], 4, 8, ENV);
        match Dataset::read(&p) {
            Err(Error::MissingKey { file, demo, key }) => {
                assert_eq!(file, p);
                assert_eq!(key, want_key);
                assert_eq!(demo.as_deref(), want_demo);
                let msg = Error::MissingKey { file, demo, key }.to_string();
                assert!(
                    msg.contains(want_key) && msg.contains(&*p.to_string_lossy()),
                    "{msg}"
                );
            }
            other => panic!("skip {skip}: expected MissingKey, got {other:?}"),
        }
    }
}

#[test]
fn missing_data_group_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("empty.hdf5");
    let f = H5File::create(&p).unwrap();
    f.create_group("other").unwrap();
    f.close().unwrap();
    assert!(
        matches!(Dataset::read(&p), Err(Error::MissingKey { key, demo: None, .. }) if key == "data")
    );
}

#[test]
fn mismatched_lengths_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rows.hdf5");
    hand_written(&p, &[], 5, 8, ENV);
    match Dataset::read(&p) {
        Err(Error::LengthMismatch {
            demo,
            key,
            expected,
            found,
            ..
        }) => {
            assert_eq!(demo.as_deref(), Some("demo_1"));
            assert_eq!(key, "data/demo_1/obs/robot0_eef_pos");
            assert_eq!((expected, found), (4, 5));
        }
        other => panic!("expected LengthMismatch, got {other:?}"),
    }
    let p = dir.path().join("total.hdf5");
    hand_written(&p, &[], 4, 9, ENV);
    assert!(matches!(
        Dataset::read(&p),
        Err(Error::LengthMismatch { key, expected: 8, found: 9, .. }) if key == "data.total"
    ));
}

#[test]
fn bad_json_and_nan_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("json.hdf5");
    hand_written(&p, &[], 4, 8, "{not json");
    assert!(
        matches!(Dataset::read(&p), Err(Error::BadValue { key, .. }) if key == "data.env_args")
    );

    let p = dir.path().join("nan.hdf5");
    let f = H5File::create(&p).unwrap();
    let data = f.create_group("data").unwrap();
    data.set_attr_string("env_args", ENV).unwrap();
    let g = data.create_group("demo_0").unwrap();
    g.set_attr_numeric("num_samples", &2i64).unwrap();
    let obs = g.create_group("obs").unwrap();
    obs.new_dataset::<f64>()
        .shape([2usize, 1])
        .create("x")
        .unwrap()
        .write_raw(&[1.0, f64::INFINITY])
        .unwrap();
    g.new_dataset::<f64>()
        .shape([2usize, 4])
        .create("actions")
        .unwrap()
        .write_raw(&[0.0f64; 8])
        .unwrap();
    g.new_dataset::<f64>()
        .shape([2usize])
        .create("rewards")
        .unwrap()
        .write_raw(&[0.0f64; 2])
        .unwrap();
    g.new_dataset::<i64>()
        .shape([2usize])
        .create("dones")
        .unwrap()
        .write_raw(&[0i64, 1])
        .unwrap();
    f.close().unwrap();
    match Dataset::read(&p) {
        Err(Error::BadValue {
            demo, key, reason, ..
        }) => {
            assert_eq!(demo.as_deref(), Some("demo_0"));
            assert_eq!(key, "data/demo_0/obs/x");
            assert!(reason.contains("row 1"), "{reason}");
        }
        other => panic!("expected BadValue, got {other:?}"),
    }
}

#[test]
fn missing_file_and_non_hdf5_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("absent.hdf5");
    assert!(matches!(Dataset::read(&p), Err(Error::Io { file, .. }) if file == p));
    let p = dir.path().join("text.hdf5");
    std::fs::write(
        &p,
        "this is not an HDF5 file, just some text that is long enough",
    )
    .unwrap();
    assert!(matches!(Dataset::read(&p), Err(Error::Hdf5 { file, .. }) if file == p));
}

#[test]
fn every_truncation_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.hdf5");
    small_dataset().write_atomic(&full).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.hdf5");
    // Every prefix, in steps of 7 bytes plus the last few: always Err, never a panic.
    let lens: Vec<usize> = (0..bytes.len())
        .step_by(7)
        .chain(bytes.len().saturating_sub(8)..bytes.len())
        .collect();
    for len in lens {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        assert!(
            Dataset::read(&cut).is_err(),
            "prefix of {len} / {} bytes read without error",
            bytes.len()
        );
    }
}

#[test]
fn bit_flips_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.hdf5");
    let original = small_dataset();
    original.write_atomic(&full).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let flipped = dir.path().join("flipped.hdf5");
    // A fixed LCG so the test is deterministic.
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let (mut ok, mut err) = (0, 0);
    for _ in 0..400 {
        let mut b = bytes.clone();
        for _ in 0..3 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let i = (s >> 33) as usize % b.len();
            b[i] ^= 1 << ((s >> 20) % 8);
        }
        std::fs::write(&flipped, &b).unwrap();
        // Any outcome but a panic is acceptable: a flip in raw data is undetectable without checksums.
        match Dataset::read(&flipped) {
            Ok(ds) => {
                ok += 1;
                // Whatever was read satisfies the per-step length invariants.
                for d in &ds.demos {
                    let t = d.num_samples();
                    assert!(d.obs.values().all(|m| m.n_rows() == t));
                    assert_eq!((d.rewards.len(), d.dones.len()), (t, t));
                }
            }
            Err(_) => err += 1,
        }
    }
    assert_eq!(ok + err, 400);
    assert!(err > 0, "no flip was detected at all");
}

/// The h5py fixture (HDF5 "earliest" format: no checksums) with `patch` applied at `offset`.
fn patched_fixture(dir: &Path, offset: usize, patch: &[u8]) -> std::path::PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/dataset_fixtures/h5py_robomimic_style.hdf5");
    let mut bytes = std::fs::read(fixture).unwrap();
    bytes[offset..offset + patch.len()].copy_from_slice(patch);
    let p = dir.join("patched.hdf5");
    std::fs::write(&p, &bytes).unwrap();
    p
}

fn declared_size_error(path: &Path, expected_key: &str) -> String {
    match Dataset::read(path) {
        Err(Error::BadValue { key, reason, .. }) => {
            assert_eq!(key, expected_key);
            reason
        }
        other => panic!("expected BadValue, got {other:?}"),
    }
}

/// Found by legible-fuzz (robomimic_hdf5, seed 2, input 246): the dataspace of
/// `data/demo_2/obs/robot0_gripper_qpos` (5 × 2 f32, at byte 15320 of the fixture) inflated to
/// 5 × 3906250000 made `Dataset::read` allocate 78 GB for an 88 KB file. Here it declares
/// 5 × 2·10^11 = 10^12 elements: a typed error, raised before anything is allocated.
#[test]
fn dataset_declaring_more_elements_than_the_file_holds_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = patched_fixture(dir.path(), 15328, &200_000_000_000u64.to_le_bytes());
    let reason = declared_size_error(&p, "data/demo_2/obs/robot0_gripper_qpos");
    assert!(
        reason.contains("shape [5, 200000000000] of 4-byte elements"),
        "{reason}"
    );
    assert!(reason.contains("4000000000000 bytes"), "{reason}");
    assert!(reason.contains("88104-byte file"), "{reason}");
}

/// Found by legible-fuzz (robomimic_hdf5, seed 2, input 4281): one byte of the chunk shape of the
/// gzip dataset `data/demo_11/obs/robot0_eef_pos` (6 × 3 f64) set to 0xff made its chunk
/// 6 × 4278190083 and the reader allocate a 205 GB decompression buffer.
#[test]
fn chunk_declaring_more_bytes_than_the_file_can_decompress_to_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = patched_fixture(dir.path(), 69874, &[0xff]);
    let reason = declared_size_error(&p, "data/demo_11/obs/robot0_eef_pos");
    assert!(reason.contains("chunk shape [6, 4278190083]"), "{reason}");
    assert!(reason.contains("deflate's maximum"), "{reason}");
}
