//! The expected values of the Python bindings' viapoint tests (`crates/legible-py/tests/
//! test_viapoint.py`): policy samples, viapoints, states, jerk costs and the minimum-jerk line on
//! fixed inputs, compared with `crates/legible-py/tests/fixtures/viapoint.json`;
//! `LEGIBLE_BLESS=1` rewrites the file. Inputs are JSON numbers (Python's `float()` parses them
//! to the same bits), outputs hex f64 bits (16 digits per value, row-major).

use std::path::PathBuf;

use nalgebra::Vector3;
use serde_json::{Value, json};
use viapoint::{JerkCostConfig, JerkNorm, ViapointPolicy, jerk_cost, min_jerk_line};

fn hex(xs: impl IntoIterator<Item = f64>) -> Value {
    Value::String(
        xs.into_iter()
            .map(|x| format!("{:016x}", x.to_bits()))
            .collect(),
    )
}

fn hex3(v: &[Vector3<f64>]) -> Value {
    hex(v.iter().flat_map(|p| [p.x, p.y, p.z]))
}

fn policy_cases() -> Value {
    let mut out = vec![];
    for (start, goal, duration, up) in [
        ([0.307, 0.0, 0.59], [0.55, 0.05, 0.03], 1.5, None),
        (
            [0.1, -0.2, 0.4],
            [0.6, 0.3, 0.1],
            2.0,
            Some([0.0, 1.0, 0.0]),
        ),
    ] {
        let mut p =
            ViapointPolicy::new(Vector3::from(start), Vector3::from(goal), duration).unwrap();
        if let Some(u) = up {
            p.up = Vector3::from(u);
        }
        let mut thetas = vec![];
        for theta in [[0.0, 0.0], [0.05, 0.7], [-0.12, 2.5]] {
            let tr = p.sample(&theta, 0.02).unwrap();
            let s = p.state_at(&theta, 0.37).unwrap();
            let flat: Vec<f64> = tr.positions.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
            let costs: Vec<f64> = [JerkNorm::Abs, JerkNorm::Squared, JerkNorm::Euclidean]
                .into_iter()
                .map(|norm| {
                    jerk_cost(&flat, 3, 0.02, &JerkCostConfig { delta_t: 0.2, norm }).unwrap()
                })
                .collect();
            thetas.push(json!({
                "theta": theta,
                "viapoint": hex3(&[p.viapoint(&theta).unwrap()]),
                "times": hex(tr.times.iter().copied()),
                "positions": hex3(&tr.positions),
                "velocities": hex3(&tr.velocities),
                "accelerations": hex3(&tr.accelerations),
                "jerks": hex3(&tr.jerks),
                "state_at_0.37": hex3(&[s.position, s.velocity, s.acceleration, s.jerk]),
                "jerk_costs_abs_squared_euclidean": hex(costs),
            }));
        }
        out.push(
            json!({"start": start, "goal": goal, "duration": duration, "up": up, "thetas": thetas}),
        );
    }
    Value::Array(out)
}

#[test]
fn python_fixture_is_current() {
    let (t, p) = min_jerk_line([0.3, 0.0, 0.6], [0.55, -0.05, 0.03], 41, 0.025);
    let fixture = json!({
        "about": "expected values of crates/legible-py/tests/test_viapoint.py, written by \
                  crates/viapoint/tests/python_fixtures.rs (LEGIBLE_BLESS=1 rewrites it); hex f64 bits",
        "policies": policy_cases(),
        "min_jerk_line": {"a": [0.3, 0.0, 0.6], "b": [0.55, -0.05, 0.03], "n": 41, "dt": 0.025,
                          "times": hex(t), "positions": hex(p.as_flattened().iter().copied())},
    });
    let text = serde_json::to_string_pretty(&fixture).unwrap() + "\n";
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../legible-py/tests/fixtures/viapoint.json");
    if let Err(e) = study_kit::golden::check(&path, &text, "viapoint") {
        panic!("{e}");
    }
}
