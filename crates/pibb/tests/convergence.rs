//! Convergence on standard test functions. Thresholds come from 200-seed sweeps (seeds 0..200)
//! run while writing these tests; the worst seed is quoted next to each threshold, and the tests
//! use 20 seeds (0..20), so they fail if the algorithm gets markedly worse.

use pibb::{CovarianceDecay, PiBB, PiBBConfig};

fn sphere(t: &[f64]) -> f64 {
    t.iter().map(|x| x * x).sum()
}

fn rosenbrock(t: &[f64]) -> f64 {
    (1.0 - t[0]).powi(2) + 100.0 * (t[1] - t[0] * t[0]).powi(2)
}

/// Final cost of the mean for each seed in 0..20.
fn finals(cfg: &PiBBConfig, theta0: &[f64], f: fn(&[f64]) -> f64, n_updates: usize) -> Vec<f64> {
    (0..20)
        .map(|seed| {
            let mut o = PiBB::new(
                PiBBConfig {
                    seed,
                    ..cfg.clone()
                },
                theta0.to_vec(),
            )
            .unwrap();
            o.minimize(f, n_updates).unwrap();
            f(o.mean())
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

#[test]
fn sphere_2d_paper_defaults_converge_in_100_updates() {
    // Start cost 13. 200-seed sweep: median 1.4e-5, worst 1.4e-4.
    let f = finals(&PiBBConfig::default(), &[3.0, -2.0], sphere, 100);
    for (seed, c) in f.iter().enumerate() {
        assert!(*c < 1e-3, "seed {seed}: sphere cost {c} after 100 updates");
    }
}

#[test]
fn sphere_21d_paper_defaults_converge_in_100_updates() {
    // 21-D like Busch's DMP weights. Start cost 84. 200-seed sweep: median 6.5e-3, worst 2.1e-2.
    let f = finals(&PiBBConfig::default(), &[2.0; 21], sphere, 100);
    for (seed, c) in f.iter().enumerate() {
        assert!(*c < 0.05, "seed {seed}: sphere cost {c} after 100 updates");
    }
}

#[test]
fn rosenbrock_2d_reward_weighted_covariance_converges_in_500_updates() {
    // K = 8 as in the paper, reward-weighted covariance adaptation (eigenvalues in [1e-6, 1]),
    // Σ₀ = 0.5 I, from (−1.2, 1) (cost 24.2). 200-seed sweep: median 3.9e-5, worst 5.3e-3.
    let cfg = PiBBConfig {
        sigma0: 0.5,
        decay: CovarianceDecay::RewardWeighted {
            floor: 1e-6,
            ceiling: 1.0,
        },
        ..Default::default()
    };
    let f = finals(&cfg, &[-1.2, 1.0], rosenbrock, 500);
    for (seed, c) in f.iter().enumerate() {
        assert!(
            *c < 1e-2,
            "seed {seed}: Rosenbrock cost {c} after 500 updates"
        );
    }
}

#[test]
fn rosenbrock_2d_paper_defaults_get_close_in_200_updates() {
    // The paper's Σ ← λΣ shrinks exploration geometrically, so on the curved valley it usually
    // ends near (1, 1) but can stall: 200-seed sweep median 8.9e-2, 90th percentile 0.15,
    // worst 14 (one seed stalls). Hence a median criterion here.
    let f = finals(&PiBBConfig::default(), &[-1.2, 1.0], rosenbrock, 200);
    let m = median(f);
    assert!(m < 0.3, "median Rosenbrock cost {m} after 200 updates");
}

#[test]
fn minimize_counts_evaluations_like_dmpbbo() {
    let mut o = PiBB::new(PiBBConfig::default(), vec![1.0; 3]).unwrap();
    let mut calls = 0;
    let r = o
        .minimize(
            |t| {
                calls += 1;
                sphere(t)
            },
            12,
        )
        .unwrap();
    assert_eq!(calls, 108);
    assert_eq!(r.n_evaluations, 108);
    assert_eq!(r.mean_costs.len(), 12);
    assert_eq!(r.updates, 0..12);
    assert_eq!(o.history().len(), 12);
    assert_eq!(r.final_mean, o.mean());
    // mean_costs[i] is the cost of the mean the i-th update sampled around.
    for (i, rec) in o.history().iter().enumerate() {
        assert_eq!(r.mean_costs[i], sphere(&rec.mean));
    }
    assert!(r.best_cost <= r.mean_costs.iter().copied().fold(f64::INFINITY, f64::min));
    assert_eq!(sphere(&r.best_theta), r.best_cost);
}
