//! robomimic benches: writing and reading a synthetic dataset shaped like the GLMM study's
//! (280 demos of 88 steps, the two-block task's nine obs keys, obs and next_obs, 4-D actions,
//! a 90/10 split). The real 280-demo file is benched by the root `benches/demos.rs`.
//!
//! Run: `cargo bench -p robomimic`.

use std::collections::BTreeMap;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robomimic::{Dataset, Demo, Matrix};

/// The two-block task's observation keys and widths (`glmm_sim::OBS_LAYOUT`).
const KEYS: [(&str, usize); 9] = [
    ("robot0_eef_pos", 3),
    ("robot0_eef_quat", 4),
    ("robot0_gripper_qpos", 2),
    ("cubeA_pos", 3),
    ("cubeA_quat", 4),
    ("gripper_to_cubeA", 3),
    ("cubeB_pos", 3),
    ("cubeB_quat", 4),
    ("gripper_to_cubeB", 3),
];

fn synthetic(n_demos: usize, steps: usize) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut matrix = |dim: usize| {
        let v: Vec<f64> = (0..steps * dim)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        Matrix::new(dim, v).unwrap()
    };
    let demos = (0..n_demos)
        .map(|i| {
            let obs: BTreeMap<String, Matrix> = KEYS
                .iter()
                .map(|(k, d)| (k.to_string(), matrix(*d)))
                .collect();
            let next_obs = KEYS
                .iter()
                .map(|(k, d)| (k.to_string(), matrix(*d)))
                .collect();
            Demo {
                name: format!("demo_{i}"),
                obs,
                next_obs: Some(next_obs),
                actions: matrix(4),
                rewards: (0..steps)
                    .map(|t| f64::from(u8::from(t + 1 == steps)))
                    .collect(),
                dones: (0..steps).map(|t| t + 1 == steps).collect(),
                target: Some(i % 2),
                reset_seed: Some(i as u64),
                mode: Some("legible".into()),
            }
        })
        .collect();
    let mut ds = Dataset::new(
        demos,
        serde_json::json!({"env_name": "TwoBlockPick", "type": 1}),
    );
    ds.split_train_valid(0.1, 0).unwrap();
    ds
}

fn write_read_280(c: &mut Criterion) {
    let ds = synthetic(280, 88);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic.hdf5");
    // Written once up front so `read_synthetic_280` also runs on its own.
    ds.write_atomic(&path).unwrap();
    let mut g = c.benchmark_group("robomimic");
    g.sample_size(10);
    g.bench_function("write_synthetic_280", |b| {
        b.iter(|| ds.write_atomic(black_box(&path)).unwrap())
    });
    g.bench_function("read_synthetic_280", |b| {
        b.iter(|| Dataset::read(black_box(&path)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, write_read_280);
criterion_main!(benches);
