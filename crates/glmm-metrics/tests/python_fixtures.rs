//! The expected values of the Python bindings' metrics tests (`crates/legible-py/tests/
//! test_metrics.py`): this test computes Eq. 8, its normaliser, the goal posterior and the
//! trajectory completion on deterministic inputs and compares them with
//! `crates/legible-py/tests/fixtures/glmm_metrics.json`; `LEGIBLE_BLESS=1` rewrites the file.
//!
//! Inputs are made with integer arithmetic and exact float operations only (no `sin`, no libm), so
//! they are the same on every platform. Inputs are written as JSON numbers (shortest round-trip
//! form, which Python's `float()` parses to the same bits); outputs as the hex of their f64 bits,
//! which pytest compares with `ndarray.view(np.uint64)`.

use std::path::PathBuf;

use glmm_metrics::{
    Eq8Normaliser, GoalPosterior, GoalPosteriorConfig, NormaliserMode, OptimalPathModel, Rollout,
    Weighting, distance_legibility, start_term, summarise_rollouts, trajectory_completion,
};
use serde_json::{Value, json};

/// SplitMix64: a portable stream of u64s.
struct Stream(u64);

impl Stream {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi): 53 random bits, scaled exactly.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        lo + (hi - lo) * u
    }
    fn point(&mut self) -> [f64; 3] {
        [
            self.uniform(0.2, 0.8),
            self.uniform(-0.3, 0.3),
            self.uniform(0.8, 1.2),
        ]
    }
}

fn bits(x: f64) -> Value {
    Value::String(format!("{:016x}", x.to_bits()))
}

fn bits_all(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| bits(x)).collect())
}

/// A path from a random start towards `goal` with random jitter, `n` states.
fn path_to(s: &mut Stream, goal: [f64; 3], n: usize) -> Vec<[f64; 3]> {
    let start = s.point();
    (0..n)
        .map(|i| {
            let a = if n == 1 {
                0.0
            } else {
                i as f64 / (n - 1) as f64
            };
            let mut p = [0.0; 3];
            for c in 0..3 {
                p[c] = start[c] + a * (goal[c] - start[c]) + s.uniform(-0.01, 0.01);
            }
            p
        })
        .collect()
}

fn eq8_cases(s: &mut Stream) -> Value {
    let mut cases = vec![];
    for (n, n_goals) in [(1, 2), (2, 2), (5, 3), (37, 2), (100, 5), (401, 3), (3, 1)] {
        let goals: Vec<[f64; 3]> = (0..n_goals).map(|_| s.point()).collect();
        let path = path_to(s, goals[0], n);
        let mut per_target = vec![];
        for t in 0..n_goals {
            per_target.push(json!({
                "target": t,
                "distance_legibility": bits(distance_legibility(&path, &goals, t).unwrap()),
                "start_term": bits(start_term(&path, &goals, t)),
            }));
        }
        cases.push(json!({ "path": path, "goals": goals, "targets": per_target }));
    }
    Value::Array(cases)
}

fn normaliser_cases(s: &mut Stream) -> Value {
    let scores: Vec<f64> = (0..40).map(|_| s.uniform(10.0, 60.0)).collect();
    let targets: Vec<usize> = (0..40).map(|i| i % 3).collect();
    let queries: Vec<f64> = (0..8).map(|_| s.uniform(0.0, 70.0)).collect();
    let global = Eq8Normaliser::fit_global(&scores).unwrap();
    let per = Eq8Normaliser::fit_per_target(&scores, &targets, 3).unwrap();
    let mut g_out = vec![];
    let mut p_out = vec![];
    for (k, &q) in queries.iter().enumerate() {
        let t = k % 3;
        g_out.push(
            json!({"score": q, "target": t, "normalised": bits(global.normalise(q, t).unwrap())}),
        );
        p_out.push(
            json!({"score": q, "target": t, "normalised": bits(per.normalise(q, t).unwrap())}),
        );
    }
    let range = |n: &Eq8Normaliser, t| {
        let (lo, hi) = n.range(t).unwrap();
        json!([bits(lo), bits(hi)])
    };
    json!({
        "scores": scores,
        "targets": targets,
        "n_targets": 3,
        "global": {"range": range(&global, 0), "queries": g_out},
        "per_target": {
            "ranges": (0..3).map(|t| range(&per, t)).collect::<Vec<_>>(),
            "queries": p_out,
        },
    })
}

/// The Python keyword arguments of `GoalPosterior(...)` for `cfg`, as the bindings spell them.
fn posterior_kwargs(cfg: &GoalPosteriorConfig) -> Value {
    let mut kw = json!({ "beta": cfg.beta });
    match cfg.optimal_path {
        OptimalPathModel::FixedDuration { duration } => kw["duration"] = json!(duration),
        OptimalPathModel::ConstantSpeed { speed } => kw["speed"] = json!(speed),
        _ => unreachable!("a model this test does not make"),
    }
    match cfg.weighting {
        Weighting::TMinusT => kw["weighting"] = json!("t_minus_t"),
        Weighting::Uniform => kw["weighting"] = json!("uniform"),
        Weighting::Exponential { rate } => {
            kw["weighting"] = json!("exponential");
            kw["rate"] = json!(rate);
        }
        _ => unreachable!("a weighting this test does not make"),
    }
    kw
}

fn posterior_cases(s: &mut Stream) -> Value {
    let configs = [
        GoalPosteriorConfig::default(),
        GoalPosteriorConfig {
            beta: 50.0,
            ..Default::default()
        },
        GoalPosteriorConfig {
            beta: 0.0,
            weighting: Weighting::Uniform,
            ..Default::default()
        },
        GoalPosteriorConfig {
            beta: 20.0,
            optimal_path: OptimalPathModel::FixedDuration { duration: 2.5 },
            weighting: Weighting::Exponential { rate: 1.5 },
        },
        GoalPosteriorConfig {
            beta: 80.0,
            optimal_path: OptimalPathModel::ConstantSpeed { speed: 0.3 },
            weighting: Weighting::Uniform,
        },
        GoalPosteriorConfig {
            beta: 35.0,
            optimal_path: OptimalPathModel::ConstantSpeed { speed: 1.25 },
            weighting: Weighting::TMinusT,
        },
    ];
    let mut cases = vec![];
    for (k, cfg) in configs.iter().enumerate() {
        let n_goals = 2 + k % 3;
        let goals: Vec<[f64; 3]> = (0..n_goals).map(|_| s.point()).collect();
        let prior: Option<Vec<f64>> =
            (k % 2 == 1).then(|| (0..n_goals).map(|_| s.uniform(0.5, 2.0)).collect());
        let obs = match &prior {
            None => GoalPosterior::uniform(goals.clone(), cfg.clone()).unwrap(),
            Some(p) => GoalPosterior::new(goals.clone(), p.clone(), cfg.clone()).unwrap(),
        };
        let n = 10 + 13 * k;
        let positions = path_to(s, goals[k % n_goals], n);
        let mut t = 0.0;
        let times: Vec<f64> = (0..n)
            .map(|_| {
                let now = t;
                t += s.uniform(0.01, 0.1);
                now
            })
            .collect();
        let curves = obs.curves(&times, &positions).unwrap();
        let (start, q, x) = (positions[0], positions[n / 2], s.point());
        cases.push(json!({
            "goals": goals,
            "prior": prior,
            "kwargs": posterior_kwargs(cfg),
            "times": times,
            "positions": positions,
            "normalised_prior": bits_all(obs.prior()),
            "probabilities": curves.probabilities.iter().map(|p| bits_all(p)).collect::<Vec<_>>(),
            "path_cost": bits_all(&curves.path_cost),
            "legibility": (0..n_goals)
                .map(|g| bits(obs.legibility(&times, &positions, g).unwrap()))
                .collect::<Vec<_>>(),
            "posterior": {"start": start, "q": q, "p": bits_all(&obs.posterior(start, q).unwrap())},
            "optimal_cost": {
                "x": x,
                "costs": (0..n_goals)
                    .map(|g| bits(obs.optimal_cost(x, g).unwrap()))
                    .collect::<Vec<_>>(),
            },
        }));
    }
    Value::Array(cases)
}

/// A path or a goal set.
type Path = Vec<[f64; 3]>;

/// Rollouts with 3 goals each: successes, failures, commanded or not, right or wrong goal.
fn rollout_cases(s: &mut Stream) -> Value {
    let spec: [(Option<usize>, Option<usize>); 8] = [
        (Some(0), Some(0)),
        (Some(1), Some(0)),
        (None, Some(2)),
        (Some(2), None),
        (None, None),
        (Some(1), Some(1)),
        (Some(0), None),
        (Some(2), Some(2)),
    ];
    let data: Vec<(Path, Path)> = spec
        .iter()
        .enumerate()
        .map(|(k, &(lifted, _))| {
            let goals: Vec<[f64; 3]> = (0..3).map(|_| s.point()).collect();
            let path = path_to(s, goals[lifted.unwrap_or(k % 3)], 20 + 7 * k);
            (path, goals)
        })
        .collect();
    let rollouts: Vec<Rollout<'_>> = data
        .iter()
        .zip(spec)
        .map(|((path, goals), (lifted, commanded))| Rollout {
            path,
            goals,
            lifted,
            commanded,
        })
        .collect();
    let mut fitted = serde_json::Map::new();
    for (name, mode) in [
        ("global", NormaliserMode::Global),
        ("per_target", NormaliserMode::PerTarget),
    ] {
        let n = Eq8Normaliser::fit_rollouts(&rollouts, mode).unwrap();
        let s = summarise_rollouts(&rollouts, &n).unwrap();
        fitted.insert(
            name.into(),
            json!({
                "ranges": (0..3).map(|t| {
                    let (lo, hi) = n.range(t).unwrap();
                    json!([bits(lo), bits(hi)])
                }).collect::<Vec<_>>(),
                "summary": {
                    "n_rollouts": s.n_rollouts,
                    "n_successful": s.n_successful,
                    "success_rate": bits(s.success_rate),
                    "scored": s.scored,
                    "raw": bits_all(&s.raw),
                    "legibility": bits_all(&s.legibility),
                    "n_commanded": s.n_commanded,
                    "n_commanded_successful": s.n_commanded_successful,
                    "n_goal_correct": s.n_goal_correct,
                    "goal_accuracy": s.goal_accuracy.map(bits),
                    "commanded_success_rate": s.commanded_success_rate.map(bits),
                },
            }),
        );
    }
    json!({
        "rollouts": rollouts
            .iter()
            .map(|r| json!({"path": r.path, "goals": r.goals, "lifted": r.lifted, "commanded": r.commanded}))
            .collect::<Vec<_>>(),
        "fitted": fitted,
    })
}

fn completion_cases(s: &mut Stream) -> Value {
    let mut pairs = vec![(1.0, 0.5), (2.0, 2.0), (3.0, 4.5), (0.7, 0.0)];
    pairs.extend((0..6).map(|_| (s.uniform(0.5, 5.0), s.uniform(0.0, 6.0))));
    Value::Array(
        pairs
            .into_iter()
            .map(|(r, u)| json!({"t_robot": r, "t_subject": u, "completion": bits(trajectory_completion(r, u).unwrap())}))
            .collect(),
    )
}

#[test]
fn python_fixture_is_current() {
    let mut s = Stream(32);
    let fixture = json!({
        "about": "expected values of crates/legible-py/tests/test_metrics.py, written by \
                  crates/glmm-metrics/tests/python_fixtures.rs (LEGIBLE_BLESS=1 rewrites it); \
                  outputs are hex f64 bits",
        "eq8": eq8_cases(&mut s),
        "normaliser": normaliser_cases(&mut s),
        "posterior": posterior_cases(&mut s),
        "completion": completion_cases(&mut s),
        "rollouts": rollout_cases(&mut s),
    });
    let text = serde_json::to_string_pretty(&fixture).unwrap() + "\n";
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../legible-py/tests/fixtures/glmm_metrics.json");
    if let Err(e) = study_kit::golden::check(&path, &text, "glmm-metrics") {
        panic!("{e}");
    }
}
