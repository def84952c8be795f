//! glmm-metrics benches (issue 4): `eq8_400` and `posterior_400` (the study statistics' benches
//! moved to legible-stats with the statistics).
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench --bench metrics`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glmm_metrics::{GoalPosterior, GoalPosteriorConfig, distance_legibility};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Two cubes 0.2 m apart on the table (z = 0.82) as in the two-block task.
const GOALS: [[f64; 3]; 2] = [[0.0, 0.1, 0.82], [0.0, -0.1, 0.82]];

/// A seeded 400-step end-effector path (the two-block horizon at 20 Hz): a swerving min-jerk-like approach
/// to cube 0 with small correlated noise, and its sample times.
fn path_400(seed: u64) -> (Vec<f64>, Vec<[f64; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start = [-0.1, 0.0, 1.0];
    let mut noise = [0.0f64; 3];
    let times: Vec<f64> = (0..400).map(|k| k as f64 * 0.05).collect();
    let path = (0..400)
        .map(|k| {
            let s = k as f64 / 399.0;
            let m = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s); // min-jerk timing
            for n in &mut noise {
                *n = 0.9 * *n + 0.001 * rng.random_range(-1.0..1.0);
            }
            [
                start[0] + (GOALS[0][0] - start[0]) * m + noise[0],
                start[1]
                    + (GOALS[0][1] - start[1]) * m
                    + 0.08 * (std::f64::consts::PI * m).sin()
                    + noise[1],
                start[2] + (GOALS[0][2] - start[2]) * m + noise[2],
            ]
        })
        .collect();
    (times, path)
}

fn eq8_400(c: &mut Criterion) {
    let (_, path) = path_400(0);
    c.bench_function("eq8_400", |b| {
        b.iter(|| black_box(distance_legibility(black_box(&path), &GOALS, 0).unwrap()))
    });
}

/// Posterior curves at all 400 prefixes (Eq. 2) plus the Eq. 1 legibility integral with f(t) = T − t.
fn posterior_400(c: &mut Criterion) {
    let (times, path) = path_400(0);
    let obs = GoalPosterior::uniform(
        GOALS.to_vec(),
        GoalPosteriorConfig {
            beta: 50.0,
            ..Default::default()
        },
    )
    .unwrap();
    c.bench_function("posterior_400", |b| {
        b.iter(|| {
            black_box(
                obs.legibility(black_box(&times), black_box(&path), 0)
                    .unwrap(),
            )
        })
    });
}

criterion_group!(benches, eq8_400, posterior_400);
criterion_main!(benches);
