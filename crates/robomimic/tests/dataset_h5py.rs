//! Files written by h5py the way robomimic writes them are read correctly.
//!
//! The fixtures were produced once by `tests/dataset_fixtures/make_h5py_fixtures.py`
//! (h5py 3.16.0 / HDF5 2.0.0; see that script); Python is not needed to run this test.

use approx::assert_relative_eq;
use robomimic::Dataset;

fn check(file: &str) {
    let path = format!(
        "{}/tests/dataset_fixtures/{file}",
        env!("CARGO_MANIFEST_DIR")
    );
    let ds = Dataset::read(&path).unwrap();
    assert_eq!(ds.env_args["env_name"], "Stack");
    assert_eq!(ds.env_args["env_kwargs"]["control_freq"], 20);
    // Numeric order, starting at demo_1 as robomimic's human datasets do.
    let names: Vec<_> = ds.demos.iter().map(|d| d.name.as_str()).collect();
    let expected: Vec<String> = (1..=12).map(|i| format!("demo_{i}")).collect();
    assert_eq!(names, expected);
    assert_eq!(ds.masks["train"], expected[..10]);
    assert_eq!(ds.masks["valid"], expected[10..]);
    for (k, d) in ds.demos.iter().enumerate() {
        let i = k + 1;
        let t = 3 + i % 4;
        assert_eq!(d.num_samples(), t);
        // obs/robot0_eef_pos = arange(T*3).reshape(T, 3) * 0.01 + i, gzip-compressed, float64.
        let eef = &d.obs["robot0_eef_pos"];
        assert_eq!((eef.n_rows(), eef.dim()), (t, 3));
        for (j, v) in eef.as_slice().iter().enumerate() {
            assert_relative_eq!(*v, j as f64 * 0.01 + i as f64, epsilon = 1e-12);
        }
        // float32 obs widen exactly: 0.04f32.
        assert!(
            d.obs["robot0_gripper_qpos"]
                .as_slice()
                .iter()
                .all(|&v| v == f64::from(0.04f32))
        );
        // actions = linspace(-1, 1, T*4).reshape(T, 4).
        let a = d.actions.as_slice();
        assert_eq!(d.actions.dim(), 4);
        for (j, v) in a.iter().enumerate() {
            assert_relative_eq!(
                *v,
                -1.0 + 2.0 * j as f64 / (t * 4 - 1) as f64,
                epsilon = 1e-12
            );
        }
        // rewards/dones = one-hot on the last step (dones int64).
        assert_eq!(d.rewards.iter().filter(|&&r| r == 1.0).count(), 1);
        assert_eq!(d.rewards[t - 1], 1.0);
        assert_eq!(d.dones, (0..t).map(|j| j + 1 == t).collect::<Vec<_>>());
        assert_eq!(
            (d.target, d.reset_seed, d.mode.as_deref()),
            (None, None, None)
        );
    }
    assert_eq!(ds.total(), (1..=12).map(|i| 3 + i % 4).sum::<usize>());
}

#[test]
fn reads_h5py_default_format() {
    check("h5py_robomimic_style.hdf5");
}

#[test]
fn reads_h5py_libver_latest_format() {
    check("h5py_robomimic_style_latest.hdf5");
}
