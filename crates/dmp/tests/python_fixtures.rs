//! The expected values of the Python bindings' DMP tests (`crates/legible-py/tests/test_dmp.py`):
//! integration (RK4 and Euler) of DMPs with set weights, training on a demonstration, and the JSON
//! form, compared with `crates/legible-py/tests/fixtures/dmp.json`; `LEGIBLE_BLESS=1` rewrites it.
//! Inputs are JSON numbers (Python's `float()` parses them to the same bits), outputs hex f64 bits
//! (16 digits per value, row-major).

use std::path::PathBuf;

use dmp::{Dmp, DmpConfig, Integrator};
use serde_json::{Value, json};

fn hex(xs: &[f64]) -> Value {
    Value::String(xs.iter().map(|x| format!("{:016x}", x.to_bits())).collect())
}

fn rollout(d: &Dmp, integrator: Integrator) -> Value {
    let t = d.integrate(0.01, 151, integrator).unwrap();
    json!({
        "times": hex(t.times()),
        "positions": hex(t.positions()),
        "velocities": hex(t.velocities()),
        "accelerations": hex(t.accelerations()),
    })
}

#[test]
fn python_fixture_is_current() {
    let cfg = DmpConfig {
        n_basis: 5,
        ..Default::default()
    };
    let start = [0.1, -0.4, 0.25];
    let goal = [0.6, 0.2, -0.3];
    let weights: Vec<f64> = (0..15).map(|i| (i as f64 - 7.0) * 12.5).collect();
    let mut d = Dmp::new(cfg.clone(), &start, &goal, 1.2).unwrap();
    d.set_weights(&weights).unwrap();
    // A demonstration: a quintic blend with a bump, 121 samples over 1.2 s (exact arithmetic
    // aside from the products, which Rust and Python evaluate the same way; the input is written
    // as JSON numbers anyway).
    let times: Vec<f64> = (0..121).map(|i| i as f64 * 0.01).collect();
    let demo: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| {
            let s = t / 1.2;
            let u = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            vec![0.2 + 0.5 * u, -0.1 + 0.3 * u + 0.2 * s * (1.0 - s)]
        })
        .collect();
    let trained = Dmp::train(&DmpConfig::default(), &times, &demo, 1e-6).unwrap();
    let fixture = json!({
        "about": "expected values of crates/legible-py/tests/test_dmp.py, written by \
                  crates/dmp/tests/python_fixtures.rs (LEGIBLE_BLESS=1 rewrites it); hex f64 bits",
        "set_weights": {
            "config": serde_json::to_value(&cfg).unwrap(),
            "start": start, "goal": goal, "tau": 1.2, "weights": weights,
            "rk4": rollout(&d, Integrator::Rk4),
            "euler": rollout(&d, Integrator::Euler),
            "forcing_at_0.5": hex(&d.forcing(0.5)),
            "json": serde_json::to_string(&d).unwrap(),
        },
        "trained": {
            "times": times, "positions": demo, "regularisation": 1e-6,
            "weights": hex(trained.weights()),
            "start": hex(trained.start()), "goal": hex(trained.goal()), "tau": hex(&[trained.tau()]),
            "rk4": rollout(&trained, Integrator::Rk4),
        },
    });
    let text = serde_json::to_string_pretty(&fixture).unwrap() + "\n";
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../legible-py/tests/fixtures/dmp.json");
    if let Err(e) = study_kit::golden::check(&path, &text, "dmp") {
        panic!("{e}");
    }
}
