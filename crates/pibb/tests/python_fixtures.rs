//! The expected values of the Python bindings' PI^BB tests (`crates/legible-py/tests/
//! test_pibb.py`): this test runs ask/tell and `minimize` on a fixed quadratic cost and compares
//! every sample, cost, mean and covariance with `crates/legible-py/tests/fixtures/pibb.json`;
//! `LEGIBLE_BLESS=1` rewrites the file. pytest runs the same optimisers (same config JSON, same
//! cost formula, evaluated in the same order of IEEE operations) and requires the same bits.

use std::path::PathBuf;

use nalgebra::DMatrix;
use pibb::{CovarianceDecay, PiBB, PiBBConfig};
use serde_json::{Value, json};

/// Hex f64 bits, concatenated (16 digits each), row-major.
fn hex(xs: impl IntoIterator<Item = f64>) -> Value {
    Value::String(
        xs.into_iter()
            .map(|x| format!("{:016x}", x.to_bits()))
            .collect(),
    )
}

fn hex_matrix(m: &DMatrix<f64>) -> Value {
    let (r, c) = m.shape();
    hex((0..r).flat_map(|i| (0..c).map(move |j| m[(i, j)])))
}

/// The cost, written so Python evaluates the same operations in the same order:
/// `(x0 - 1)² + 2 (x1 + 0.5)² + 0.5 x2²`.
fn cost(x: &[f64]) -> f64 {
    let a = x[0] - 1.0;
    let b = x[1] + 0.5;
    a * a + 2.0 * (b * b) + 0.5 * (x[2] * x[2])
}

fn case(name: &str, cfg: PiBBConfig, covariance: Option<DMatrix<f64>>) -> Value {
    let theta0 = vec![0.3, -2.0, 1.25];
    let make = || match &covariance {
        None => PiBB::new(cfg.clone(), theta0.clone()).unwrap(),
        Some(c) => PiBB::with_covariance(cfg.clone(), theta0.clone(), c.clone()).unwrap(),
    };
    let mut opt = make();
    let mut updates = vec![];
    for _ in 0..5 {
        let samples = opt.ask();
        let costs: Vec<f64> = samples.iter().map(|s| cost(s)).collect();
        let r = opt.tell(&costs).unwrap();
        updates.push(json!({
            "samples": hex(samples.iter().flatten().copied()),
            "costs": hex(costs.iter().copied()),
            "weights": hex(r.weights.iter().copied()),
            "new_mean": hex(r.new_mean.iter().copied()),
            "new_covariance": hex_matrix(&r.new_covariance),
        }));
    }
    let mut fresh = make();
    let report = fresh.minimize(cost, 3).unwrap();
    json!({
        "name": name,
        "config": serde_json::to_value(&cfg).unwrap(),
        "theta0": theta0,
        "covariance": covariance.map(|c| (0..3).map(|i| (0..3).map(|j| c[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>()),
        "updates": updates,
        "minimize": {
            "mean_costs": hex(report.mean_costs.iter().copied()),
            "final_mean": hex(report.final_mean.iter().copied()),
            "best_theta": hex(report.best_theta.iter().copied()),
            "best_cost": hex([report.best_cost]),
            "n_evaluations": report.n_evaluations,
        },
    })
}

#[test]
fn python_fixture_is_current() {
    let cov = DMatrix::from_row_slice(3, 3, &[0.5, 0.1, 0.0, 0.1, 0.4, 0.05, 0.0, 0.05, 0.2]);
    let fixture = json!({
        "about": "expected values of crates/legible-py/tests/test_pibb.py, written by \
                  crates/pibb/tests/python_fixtures.rs (LEGIBLE_BLESS=1 rewrites it); hex f64 bits",
        "cases": [
            case("default,seed=3", PiBBConfig { seed: 3, ..Default::default() }, None),
            case(
                "reward_weighted,k=6,covariance",
                PiBBConfig {
                    n_samples: 6,
                    seed: 11,
                    eliteness: 7.5,
                    decay: CovarianceDecay::RewardWeighted { floor: 1e-3, ceiling: 2.0 },
                    ..Default::default()
                },
                Some(cov),
            ),
            case(
                "lambda_squared",
                PiBBConfig { decay: CovarianceDecay::LambdaSquared, lambda: 0.8, seed: 5, ..Default::default() },
                None,
            ),
        ],
    });
    let text = serde_json::to_string_pretty(&fixture).unwrap() + "\n";
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../legible-py/tests/fixtures/pibb.json");
    if let Err(e) = study_kit::golden::check(&path, &text, "pibb") {
        panic!("{e}");
    }
}
