//! PI^BB benches (issue 2): `pibb_update_21d` and `pibb_dmp_optimisation`.
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench --bench pibb`.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use dmp::{Dmp, DmpConfig, Integrator, RolloutPlan, Trajectory};
use pibb::{PiBB, PiBBConfig};

/// One PI^BB update (ask + tell) in 21 dimensions with K = 8 and the paper's defaults; the costs
/// are a cheap quadratic so the optimiser's own work dominates. Each iteration starts from the
/// same optimiser state (after 5 updates), cloned outside the timed region, so the history does
/// not grow without bound during the bench.
fn pibb_update_21d(c: &mut Criterion) {
    let cost = |t: &[f64]| {
        t.iter()
            .enumerate()
            .map(|(i, x)| (i as f64 + 1.0) * x * x)
            .sum::<f64>()
    };
    let mut opt = PiBB::new(
        PiBBConfig {
            seed: 1,
            ..Default::default()
        },
        vec![1.0; 21],
    )
    .unwrap();
    opt.minimize(cost, 5).unwrap();
    let mut costs = Vec::with_capacity(8);
    c.bench_function("pibb_update_21d", |b| {
        b.iter_batched(
            || opt.clone(),
            |mut o| {
                let samples = o.ask();
                costs.clear();
                costs.extend(samples.iter().map(|s| cost(s)));
                black_box(o.tell(&costs).unwrap());
                o
            },
            BatchSize::SmallInput,
        )
    });
}

const DT: f64 = 0.01;
const N_STEPS: usize = 151;
const VIAPOINT_STEP: usize = 50; // t = 0.5 s
const VIAPOINT: [f64; 3] = [0.7, 0.1, 0.8];
const ACCELERATION_WEIGHT: f64 = 1e-4;

/// The dmpbbo timing case: a 3-D DMP with 7 RBFs per dimension trained on a minimum-jerk demo
/// from (0, 0, 0) to (1, 0.5, 1) over τ = 1 s (101 samples, ridge 1e-6).
fn trained_dmp() -> Dmp {
    let (times, demo) = viapoint::min_jerk_line([0.0, 0.0, 0.0], [1.0, 0.5, 1.0], 101, 0.01);
    Dmp::train(
        &DmpConfig {
            n_basis: 7,
            ..Default::default()
        },
        &times,
        &demo,
        1e-6,
    )
    .unwrap()
}

/// dmpbbo's viapoint task: distance of y(0.5 s) from the viapoint plus a small penalty on the
/// mean squared acceleration over the 151 samples.
fn viapoint_cost(traj: &Trajectory) -> f64 {
    let y = traj.position(VIAPOINT_STEP);
    let dist = y
        .iter()
        .zip(VIAPOINT)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let acc = traj.accelerations().iter().map(|a| a * a).sum::<f64>() / N_STEPS as f64;
    dist + ACCELERATION_WEIGHT * acc
}

/// Builds the rollout plan, the optimiser and runs 12 updates × (K = 8 samples + 1 mean
/// rollout) = 108 rollouts of 151 steps; returns (cost of the initial mean, of the final mean).
fn dmp_optimisation(dmp: &mut Dmp, theta0: &[f64]) -> (f64, f64) {
    let plan = RolloutPlan::new(dmp, DT, N_STEPS, Integrator::Rk4).unwrap();
    let mut traj = Trajectory::new();
    let mut opt = PiBB::new(
        PiBBConfig {
            seed: 7,
            ..Default::default()
        },
        theta0.to_vec(),
    )
    .unwrap();
    let report = opt
        .minimize(
            |theta| {
                dmp.set_weights(theta).unwrap();
                dmp.integrate_into(&plan, &mut traj).unwrap();
                viapoint_cost(&traj)
            },
            12,
        )
        .unwrap();
    assert_eq!(report.n_evaluations, 108);
    dmp.set_weights(&report.final_mean).unwrap();
    dmp.integrate_into(&plan, &mut traj).unwrap();
    (report.mean_costs[0], viapoint_cost(&traj))
}

fn pibb_dmp_optimisation(c: &mut Criterion) {
    let mut dmp = trained_dmp();
    let theta0 = dmp.weights().to_vec();
    assert_eq!(theta0.len(), 21);
    let (before, after) = dmp_optimisation(&mut dmp, &theta0);
    println!(
        "pibb_dmp_optimisation: viapoint cost of the mean {before:.4} -> {after:.4} after 12 updates"
    );
    c.bench_function("pibb_dmp_optimisation", |b| {
        b.iter(|| black_box(dmp_optimisation(&mut dmp, black_box(&theta0))))
    });
    // Breakdown: the 108 rollouts + costs alone, without PI^BB.
    let plan = RolloutPlan::new(&dmp, DT, N_STEPS, Integrator::Rk4).unwrap();
    let mut traj = Trajectory::new();
    c.bench_function("pibb_dmp_optimisation/108_rollouts_only", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for _ in 0..108 {
                dmp.set_weights(black_box(&theta0)).unwrap();
                dmp.integrate_into(&plan, &mut traj).unwrap();
                total += viapoint_cost(&traj);
            }
            black_box(total)
        })
    });
}

criterion_group!(benches, pibb_update_21d, pibb_dmp_optimisation);
criterion_main!(benches);
