//! Policy rollouts: the DMP of Busch Exp. A (7 joints × 3 RBFs) and the viapoint policy of Exp. B.
//!
//! `cargo bench --bench policies`

use criterion::{Criterion, criterion_group, criterion_main};
use dmp::{Dmp, DmpConfig, Integrator, Trajectory};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use viapoint::{JerkCostConfig, TaskTrajectory, ViapointPolicy, jerk_cost};

/// 64 seeded weight vectors of length `n`, as an optimiser would propose them.
fn weight_sets(n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..64)
        .map(|_| (0..n).map(|_| rng.random_range(-50.0..50.0)).collect())
        .collect()
}

/// One rollout with new weights: set_weights + integrate_into on a cached plan.
fn bench_dmp(c: &mut Criterion, name: &str, dims: usize, n_basis: usize) {
    let cfg = DmpConfig {
        n_basis,
        ..Default::default()
    };
    let start = vec![0.0; dims];
    let goal: Vec<f64> = (0..dims).map(|d| 0.1 * (d as f64 + 1.0)).collect();
    let mut dmp = Dmp::new(cfg, &start, &goal, 1.0).unwrap();
    let plan = dmp.plan(0.01, 151, Integrator::Rk4).unwrap();
    let mut out = Trajectory::new();
    let sets = weight_sets(dims * n_basis, 7);
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % sets.len();
            dmp.set_weights(&sets[k]).unwrap();
            dmp.integrate_into(&plan, &mut out).unwrap();
            black_box(out.positions()[out.positions().len() - 1])
        })
    });
}

fn dmp_rollout_7dof_3rbf(c: &mut Criterion) {
    bench_dmp(c, "dmp_rollout_7dof_3rbf", 7, 3);
}

/// The PI^BB-bench case (3-D, 7 RBFs, 151 steps), for reference.
fn dmp_rollout_3dof_7rbf(c: &mut Criterion) {
    bench_dmp(c, "dmp_rollout_3dof_7rbf", 3, 7);
}

/// One-off rollout including plan construction and allocation (`Dmp::integrate`).
fn dmp_rollout_7dof_3rbf_uncached(c: &mut Criterion) {
    let dmp = Dmp::new(DmpConfig::default(), &[0.0; 7], &[0.5; 7], 1.0).unwrap();
    c.bench_function("dmp_rollout_7dof_3rbf_uncached", |b| {
        b.iter(|| black_box(dmp.integrate(0.01, 151, Integrator::Rk4).unwrap()))
    });
}

fn viapoint_policy() -> ViapointPolicy {
    ViapointPolicy::new(
        Vector3::new(0.3, 0.0, 0.5),
        Vector3::new(0.6, 0.25, 0.1),
        1.5,
    )
    .unwrap()
}

fn thetas() -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..64)
        .map(|_| [rng.random_range(-0.3..0.3), rng.random_range(-3.2..3.2)])
        .collect()
}

/// One viapoint rollout (T = 1.5 s, dt = 0.01: 151 samples of position/velocity/acceleration/jerk).
fn viapoint_rollout(c: &mut Criterion) {
    let policy = viapoint_policy();
    let thetas = thetas();
    let mut out = TaskTrajectory::default();
    let mut k = 0;
    c.bench_function("viapoint_rollout", |b| {
        b.iter(|| {
            k = (k + 1) % thetas.len();
            policy.sample_into(&thetas[k], 0.01, &mut out).unwrap();
            black_box(out.positions[75])
        })
    });
}

/// Eq. 1's energy term on a 7-D joint trajectory of 151 samples at dt = 0.01 (Δt = 0.2 s).
fn jerk_cost_7dof(c: &mut Criterion) {
    let mut dmp = Dmp::new(DmpConfig::default(), &[0.0; 7], &[0.5; 7], 1.0).unwrap();
    dmp.set_weights(&weight_sets(21, 3)[0]).unwrap();
    let tr = dmp.integrate(0.01, 151, Integrator::Rk4).unwrap();
    let cfg = JerkCostConfig::default();
    c.bench_function("jerk_cost_7dof", |b| {
        b.iter(|| black_box(jerk_cost(black_box(tr.positions()), 7, 0.01, &cfg).unwrap()))
    });
}

criterion_group!(
    benches,
    dmp_rollout_7dof_3rbf,
    dmp_rollout_3dof_7rbf,
    dmp_rollout_7dof_3rbf_uncached,
    viapoint_rollout,
    jerk_cost_7dof
);
criterion_main!(benches);
