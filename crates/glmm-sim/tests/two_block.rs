//! Behaviour of the two-block task across modules: scripted grasp, pushing, determinism,
//! replay, and action validation.

mod common;

use glmm_sim::{Cube, TwoBlockConfig, TwoBlockEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Scripted pick of `cube`: returns the actions used and whether/which cube was lifted.
fn scripted_pick(env: &mut TwoBlockEnv, seed: u64, cube: Cube) -> (Vec<[f64; 4]>, Option<Cube>) {
    let mut obs = env.reset(seed);
    let c = obs.cubes[cube.index()].pos;
    let mut actions = Vec::new();
    let mut lifted = None;
    // the lift's 35 steps run past the first success (the tests look at the held cube)
    let phases = common::pick_phases(c, 35);
    for (target, grip, n) in phases {
        for _ in 0..n {
            let a = common::towards(&obs, target, grip);
            actions.push(a);
            let r = env.step(&a).unwrap();
            obs = r.obs;
            if r.success && lifted.is_none() {
                lifted = r.lifted;
            }
        }
    }
    (actions, lifted)
}

#[test]
fn scripted_pick_lifts_the_red_cube() {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let (_, lifted) = scripted_pick(&mut env, 7, Cube::Red);
    assert_eq!(lifted, Some(Cube::Red));
    assert_eq!(env.held(), Some(Cube::Red));
    let z = env.cube_pose(Cube::Red).translation.vector.z;
    assert!(z > 0.8 + 0.1, "red cube at z = {z}");
}

#[test]
fn scripted_pick_lifts_the_green_cube() {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let (_, lifted) = scripted_pick(&mut env, 11, Cube::Green);
    assert_eq!(lifted, Some(Cube::Green));
}

#[test]
fn same_actions_over_empty_table_do_not_succeed() {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let (actions, lifted) = scripted_pick(&mut env, 7, Cube::Red);
    assert_eq!(lifted, Some(Cube::Red));
    // Same actions, cubes moved to the far corners of the table.
    let cfg = TwoBlockConfig {
        cube_xy: [[0.3, 0.35], [0.3, -0.35]],
        ..Default::default()
    };
    let mut empty = TwoBlockEnv::new(cfg).unwrap();
    empty.reset(7);
    for a in &actions {
        let r = empty.step(a).unwrap();
        assert!(!r.success);
    }
    assert_eq!(empty.held(), None);
}

#[test]
fn sweeping_the_closed_hand_through_a_cube_pushes_it() {
    let cfg = TwoBlockConfig {
        placement_noise: 0.0,
        ..Default::default()
    };
    let mut env = TwoBlockEnv::new(cfg).unwrap();
    let mut obs = env.reset(3);
    let c0 = obs.cubes[0].pos;
    // Go low beside the red cube (−x side), gripper closed, then sweep through it along +x.
    for (target, n) in [
        ([c0[0] - 0.12, c0[1], c0[2] + 0.15], 40),
        ([c0[0] - 0.12, c0[1], c0[2] + 0.0], 30),
        ([c0[0] + 0.10, c0[1], c0[2] + 0.0], 40),
    ] {
        for _ in 0..n {
            obs = env.step(&common::towards(&obs, target, 1.0)).unwrap().obs;
        }
    }
    let c1 = obs.cubes[0].pos;
    let moved = ((c1[0] - c0[0]).powi(2) + (c1[1] - c0[1]).powi(2)).sqrt();
    assert!(moved > 0.05, "cube moved only {moved} m");
    assert!(c1[0] > c0[0], "pushed along +x");
    // The green cube was not touched.
    let g = obs.cubes[1].pos;
    let g0 = env.cube_start_positions()[1];
    assert!((g[0] - g0[0]).abs() < 1e-3 && (g[1] - g0[1]).abs() < 1e-3);
}

fn random_rollout(env: &mut TwoBlockEnv, seed: u64, n: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xabcdef);
    let mut out = vec![env.reset(seed).to_flat()];
    for _ in 0..n {
        let a: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.2..1.2));
        out.push(env.step(&a).unwrap().obs.to_flat());
    }
    out
}

fn scripted_rollout(env: &mut TwoBlockEnv, seed: u64) -> Vec<Vec<f64>> {
    let mut obs = env.reset(seed);
    let c = obs.cubes[1].pos;
    let mut out = vec![obs.to_flat()];
    for (t, g, n) in [
        ([c[0], c[1], c[2] + 0.1], -1.0, 30),
        ([c[0], c[1], c[2]], 1.0, 30),
        ([c[0] + 0.2, c[1], c[2] + 0.1], 1.0, 30),
    ] {
        for _ in 0..n {
            obs = env.step(&common::towards(&obs, t, g)).unwrap().obs;
            out.push(obs.to_flat());
        }
    }
    out
}

fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|r| r.iter().map(|x| x.to_bits()).collect())
        .collect()
}

#[test]
fn same_seed_and_actions_give_bitwise_identical_observations() {
    let mut a = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut b = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    assert_eq!(
        bits(&random_rollout(&mut a, 5, 120)),
        bits(&random_rollout(&mut b, 5, 120))
    );
    // Contact-rich episodes, and an env reused after other episodes.
    let first = scripted_rollout(&mut a, 9);
    let _ = scripted_rollout(&mut b, 4);
    let _ = random_rollout(&mut b, 8, 50);
    assert_eq!(bits(&first), bits(&scripted_rollout(&mut b, 9)));
    // Different seeds differ.
    assert_ne!(
        bits(&random_rollout(&mut a, 1, 2)),
        bits(&random_rollout(&mut a, 2, 2))
    );
}

#[test]
fn set_state_replays_exactly() {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut obs = env.reset(21);
    let c = obs.cubes[0].pos;
    for _ in 0..45 {
        obs = env
            .step(&common::towards(&obs, [c[0], c[1], c[2]], -1.0))
            .unwrap()
            .obs;
    }
    let s = env.state();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let actions: Vec<[f64; 4]> = (0..40)
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
        .collect();
    let run = |env: &mut TwoBlockEnv| -> Vec<Vec<f64>> {
        actions
            .iter()
            .map(|a| env.step(a).unwrap().obs.to_flat())
            .collect()
    };
    let first = run(&mut env);
    env.set_state(&s).unwrap();
    assert_eq!(bits(&first), bits(&run(&mut env)));
    // Serde round trip keeps the f64 state.
    let json = serde_json::to_string(&s).unwrap();
    let s2: glmm_sim::EnvState = serde_json::from_str(&json).unwrap();
    env.set_state(&s2).unwrap();
    // (serde_json without `float_roundtrip` may change the last bit, so compare to s2.)
    assert_eq!(env.q(), s2.q);
    for i in 0..7 {
        assert!((s2.q[i] - s.q[i]).abs() < 1e-12);
    }
    assert_eq!(env.steps_taken(), s.step);
}

#[test]
fn nan_and_wrong_length_actions_are_rejected_without_changing_state() {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    env.reset(2);
    env.step(&[0.3, 0.1, -0.2, 0.5]).unwrap();
    let before = env.observe().to_flat();
    let (q, w, n) = (env.q(), env.finger_opening(), env.steps_taken());
    for bad in [
        vec![f64::NAN, 0.0, 0.0, 0.0],
        vec![0.0, 0.0, f64::INFINITY, 0.0],
        vec![0.0, 0.0, 0.0, f64::NEG_INFINITY],
        vec![0.0; 3],
        vec![0.0; 5],
    ] {
        assert!(env.step(&bad).is_err());
    }
    assert_eq!(bits(&[before]), bits(&[env.observe().to_flat()]));
    assert_eq!(
        (env.q(), env.finger_opening(), env.steps_taken()),
        (q, w, n)
    );
}

#[test]
fn out_of_range_actions_are_clipped() {
    let mut a = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut b = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    a.reset(0);
    b.reset(0);
    let ra = a.step(&[5.0, -7.0, 0.0, 3.0]).unwrap();
    let rb = b.step(&[1.0, -1.0, 0.0, 1.0]).unwrap();
    assert_eq!(ra.obs, rb.obs);
}

#[test]
fn horizon_ends_the_episode_and_reset_observation_is_sane() {
    let cfg = TwoBlockConfig {
        horizon: 5,
        ..Default::default()
    };
    let mut env = TwoBlockEnv::new(cfg).unwrap();
    let obs = env.reset(0);
    // robosuite's init pose puts the TCP near (−0.10, 0, 1.00).
    assert!((obs.robot0_eef_pos[0] + 0.10).abs() < 0.03);
    assert!((obs.robot0_eef_pos[2] - 1.00).abs() < 0.03);
    assert_eq!(obs.robot0_gripper_qpos, [0.04, -0.04]);
    let mut last = None;
    for _ in 0..5 {
        last = Some(env.step(&[0.0; 4]).unwrap());
    }
    let last = last.unwrap();
    assert!(last.done && last.info.truncated && !last.success);
}

#[test]
fn random_actions_honour_joint_velocity_and_finger_speed_limits() {
    use glmm_sim::{Q_MAX, Q_MIN, VELOCITY_LIMITS};
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    env.reset(77);
    for _ in 0..300 {
        let (q0, w0) = (env.q(), env.finger_opening());
        let a: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.5..1.5));
        let r = env.step(&a).unwrap();
        let q1 = env.q();
        for i in 0..7 {
            assert!((q1[i] - q0[i]).abs() <= VELOCITY_LIMITS[i] * 0.05 + 1e-12);
            assert!(q1[i] >= Q_MIN[i] && q1[i] <= Q_MAX[i]);
        }
        let w1 = env.finger_opening();
        assert!((w1 - w0).abs() <= 0.2 * 0.05 + 1e-12 && (0.0..=0.04).contains(&w1));
        // The TCP goal is clamped 1.2 cm above the table; a velocity-limited (joint-space
        // scaled) step may dip a little below the straight line.
        assert!(r.info.tcp_goal[2] >= 0.8 + 0.012 - 1e-9, "{:?}", r.info);
        assert!(
            r.obs.robot0_eef_pos[2] >= 0.8 + 0.012 - 0.003,
            "{:?} {:?}",
            r.obs.robot0_eef_pos,
            r.info
        );
        if !r.info.velocity_limited && r.info.ik.converged() {
            for i in 0..3 {
                assert!((r.obs.robot0_eef_pos[i] - r.info.tcp_goal[i]).abs() < 2e-4);
            }
        }
        if r.done {
            env.reset(78);
        }
    }
}
