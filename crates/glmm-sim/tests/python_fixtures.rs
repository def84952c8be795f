//! The expected values of the Python bindings' environment tests (`crates/legible-py/tests/
//! test_envs.py`): this test runs `TwoBlockEnv` on fixed seeds and actions (seeded random
//! actions and scripted picks, in several scenes), and `ButtonPressEnv` (random actions, and
//! presses of either button) and `ButtonScene` (IK of min-jerk lines, played), and compares every observation and flag with
//! `crates/legible-py/tests/fixtures/env_traces.json`; `LEGIBLE_BLESS=1` rewrites the file.
//! pytest replays the same seeds and actions through `legible.envs.TwoBlock` (built from the
//! case's keyword arguments, which Python turns into a JSON overlay that Rust merges into
//! `TwoBlockConfig::with_goals`) and requires the same bits.
//!
//! Actions are written as JSON numbers (shortest round-trip form, which Python's `float()` parses
//! to the same bits); observations and rewards as the hex of their f64 bits (an observation as
//! one string of 16 hex digits per value).

mod common;

use std::path::PathBuf;

use glmm_sim::{
    Button, ButtonObs, ButtonPressConfig, ButtonPressEnv, ButtonScene, ButtonSceneConfig, Cube,
    GraspRule, TableContact, TwoBlockConfig, TwoBlockEnv,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

fn bits(x: f64) -> Value {
    Value::String(format!("{:016x}", x.to_bits()))
}

/// The hex bits of `xs`, concatenated (16 digits each): one string per observation keeps the
/// file a line per step.
fn bits_all(xs: &[f64]) -> Value {
    Value::String(xs.iter().map(|x| format!("{:016x}", x.to_bits())).collect())
}

/// How the actions of a case are made.
enum Actions {
    /// `n` uniform in [-1.2, 1.2) per entry (so some are clipped), from ChaCha8(`seed`).
    Random { n: usize, seed: u64 },
    /// The scripted pick of `cube` (`common::pick_phases`, 20 lift steps), every phase run in
    /// full (past the success: the env does not refuse steps after the end).
    Pick(Cube),
}

/// One case: the Python keyword arguments, the Rust config they must give, the seed, the
/// actions.
fn run_case(name: &str, kwargs: Value, cfg: TwoBlockConfig, seed: u64, actions: Actions) -> Value {
    let mut env = TwoBlockEnv::new(cfg).unwrap();
    let mut obs = env.reset(seed);
    let reset_obs = obs.to_flat();
    let cube_start: Vec<f64> = env.cube_start_positions().as_flattened().to_vec();
    let mut rng = match actions {
        Actions::Random { seed, .. } => ChaCha8Rng::seed_from_u64(seed),
        Actions::Pick(_) => ChaCha8Rng::seed_from_u64(0),
    };
    let plan: Vec<([f64; 3], f64, usize)> = match actions {
        Actions::Random { n, .. } => vec![([0.0; 3], 0.0, n)],
        Actions::Pick(c) => common::pick_phases(obs.cubes[c.index()].pos, 20).to_vec(),
    };
    let mut acts = vec![];
    let mut steps = vec![];
    let (mut any_end, mut any_physics) = (false, false);
    for (target, grip, n) in plan {
        for _ in 0..n {
            let a: [f64; 4] = match actions {
                Actions::Random { .. } => std::array::from_fn(|_| rng.random_range(-1.2..1.2)),
                Actions::Pick(_) => common::towards(&obs, target, grip),
            };
            let r = env.step(&a).unwrap();
            let terminated = r.success || r.info.failure.is_some();
            any_end |= terminated || r.info.truncated;
            any_physics |= r.info.physics_steps > 0;
            steps.push(json!({
                "obs": bits_all(&r.obs.to_flat()),
                "reward": bits(r.reward),
                "terminated": terminated,
                "truncated": r.info.truncated,
                "success": r.success,
                "lifted": r.lifted.map(|c| c.index()),
                "held": r.info.held.map(|c| c.index()),
                "physics_steps": r.info.physics_steps,
                "failure": r.info.failure.is_some(),
                "step": r.info.step,
            }));
            acts.push(a.to_vec());
            obs = r.obs;
        }
    }
    if let Actions::Pick(_) = actions {
        assert!(
            any_end && any_physics,
            "{name}: the pick must lift the cube"
        );
    }
    json!({
        "name": name,
        "kwargs": kwargs,
        "seed": seed,
        "reset_obs": bits_all(&reset_obs),
        "cube_start": bits_all(&cube_start),
        "actions": acts,
        "steps": steps,
    })
}

fn cases() -> Value {
    let with = |n| TwoBlockConfig::with_goals(n, "n_cubes").unwrap();
    let mut out = vec![];
    for seed in [0, 7] {
        out.push(run_case(
            "default",
            json!({}),
            with(2),
            seed,
            Actions::Random { n: 40, seed },
        ));
    }
    out.push(run_case(
        "n_cubes=3",
        json!({"n_cubes": 3}),
        with(3),
        0,
        Actions::Random { n: 40, seed: 3 },
    ));
    let mut proximity = with(2);
    proximity.grasp.rule = GraspRule::Proximity;
    out.push(run_case(
        "grasp_rule=proximity",
        json!({"grasp_rule": "proximity"}),
        proximity,
        7,
        Actions::Random { n: 40, seed: 4 },
    ));
    let mut short = with(2);
    short.table_contact.mode = TableContact::Ignore;
    short.horizon = 25;
    out.push(run_case(
        "table_contact=ignore,horizon=25",
        json!({"table_contact": "ignore", "horizon": 25}),
        short,
        3,
        Actions::Random { n: 40, seed: 5 },
    ));
    out.push(run_case(
        "pick_red",
        json!({}),
        with(2),
        7,
        Actions::Pick(Cube::Red),
    ));
    let mut noisy = with(3);
    noisy.placement_noise = 0.01;
    noisy.joint_noise = 0.03;
    out.push(run_case(
        "pick_blue,n_cubes=3,noise",
        json!({"n_cubes": 3, "placement_noise": 0.01, "joint_noise": 0.03}),
        noisy,
        2,
        Actions::Pick(Cube::Blue),
    ));
    Value::Array(out)
}

/// One button-press case: `n` random actions (ChaCha8(`seed`), in [-1.2, 1.2)), or full-speed
/// steps towards `goal`'s button until a press.
fn run_button_case(
    name: &str,
    kwargs: Value,
    cfg: ButtonPressConfig,
    seed: u64,
    goal: Option<Button>,
) -> Value {
    let mut env = ButtonPressEnv::new(cfg.clone()).unwrap();
    let mut obs = env.reset(seed);
    let reset_obs = obs.to_flat();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut acts, mut steps) = (vec![], vec![]);
    let towards = |o: &ButtonObs, g: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| ((g[i] - o.robot0_eef_pos[i]) / cfg.max_step).clamp(-1.0, 1.0))
    };
    let n = if goal.is_some() { 300 } else { 40 };
    for _ in 0..n {
        let a: [f64; 3] = match goal {
            None => std::array::from_fn(|_| rng.random_range(-1.2..1.2)),
            Some(b) => {
                let p = env.scene().button_position(b);
                towards(&obs, [p.x, p.y, p.z])
            }
        };
        let r = env.step(&a).unwrap();
        steps.push(json!({
            "obs": bits_all(&r.obs.to_flat()),
            "reward": bits(r.reward),
            "terminated": r.terminated,
            "truncated": r.truncated,
            "pressed": r.pressed.map(|b| b.index()),
            "step": r.step,
        }));
        acts.push(a.to_vec());
        obs = r.obs;
        if r.terminated {
            break;
        }
    }
    if goal.is_some() {
        assert!(steps.last().unwrap()["terminated"] == json!(true), "{name}");
    }
    json!({
        "name": name,
        "kwargs": kwargs,
        "seed": seed,
        "target": env.target().index(),
        "reset_obs": bits_all(&reset_obs),
        "actions": acts,
        "steps": steps,
        "path": bits_all(env.path().as_flattened()),
        "path_times": bits_all(&env.path_times()),
    })
}

fn button_cases() -> Value {
    let red = ButtonPressConfig {
        target: Some(Button::Red),
        ..Default::default()
    };
    let fast = ButtonPressConfig {
        max_step: 0.008,
        horizon: 30,
        ..Default::default()
    };
    Value::Array(vec![
        run_button_case("random", json!({}), ButtonPressConfig::default(), 0, None),
        run_button_case("random", json!({}), ButtonPressConfig::default(), 1, None),
        run_button_case(
            "max_step=0.008,horizon=30",
            json!({"max_step": 0.008, "horizon": 30}),
            fast,
            2,
            None,
        ),
        run_button_case(
            "press_red,target=red",
            json!({"target": "red"}),
            red.clone(),
            3,
            Some(Button::Red),
        ),
        run_button_case(
            "press_yellow,target=red",
            json!({"target": "red"}),
            red,
            4,
            Some(Button::Yellow),
        ),
    ])
}

/// The episodic scene: a min-jerk line from home to each button (and one to a point beside
/// them), IK'd into joints and played.
fn button_scene_cases() -> Value {
    let scene = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
    let h = scene.home_tcp();
    let beside = nalgebra::Vector3::new(0.45, 0.2, 0.1);
    let mut out = vec![];
    for (name, g) in [
        ("red", scene.button_position(Button::Red)),
        ("yellow", scene.button_position(Button::Yellow)),
        ("beside", beside),
    ] {
        let (times, path) = viapoint::min_jerk_line([h.x, h.y, h.z], [g.x, g.y, g.z], 61, 0.025);
        let (traj, worst) = scene.task_path_to_joints(&times, &path).unwrap();
        let r = scene.play(&traj).unwrap();
        out.push(json!({
            "name": name,
            "times": times,
            "tcp_path": path,
            "q": bits_all(traj.q.as_flattened()),
            "ik_converged": worst.converged(),
            "ik_residual": bits(worst.residual()),
            "t_robot": r.t_robot.map(bits),
            "pressed": r.pressed.map(|b| b.index()),
            "press_index": r.press_index,
            "played_tcp": bits_all(r.tcp.as_flattened()),
            "limits_clamped": r.limits_clamped,
        }));
    }
    Value::Array(out)
}

#[test]
fn python_fixture_is_current() {
    let fixture = json!({
        "about": "expected values of crates/legible-py/tests/test_envs.py, written by \
                  crates/glmm-sim/tests/python_fixtures.rs (LEGIBLE_BLESS=1 rewrites it); \
                  observations and rewards are hex f64 bits",
        "two_block": cases(),
        "button_press": button_cases(),
        "button_scene": button_scene_cases(),
    });
    let text = serde_json::to_string_pretty(&fixture).unwrap() + "\n";
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../legible-py/tests/fixtures/env_traces.json");
    if let Err(e) = study_kit::golden::check(&path, &text, "glmm-sim") {
        panic!("{e}");
    }
}
