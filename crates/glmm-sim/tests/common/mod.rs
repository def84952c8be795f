//! What the simulator's integration tests share: the P-controller and the scripted pick.
#![allow(dead_code)] // each test binary uses a part

use glmm_sim::{Cube, Obs, TwoBlockEnv};

/// P-controller towards `target` (world), gripper command `grip`: robosuite's OSC_POSITION
/// scale (1.0 moves the goal 5 cm), clipped to [-1, 1].
pub(crate) fn towards(obs: &Obs, target: [f64; 3], grip: f64) -> [f64; 4] {
    let mut a = [0.0, 0.0, 0.0, grip];
    for i in 0..3 {
        a[i] = ((target[i] - obs.robot0_eef_pos[i]) / 0.05).clamp(-1.0, 1.0);
    }
    a
}

/// The scripted pick of a cube centred at `c`, as `(target, grip, steps)` phases: above the cube
/// (open), descend, close, lift for `lift_steps`.
pub(crate) fn pick_phases(c: [f64; 3], lift_steps: usize) -> [([f64; 3], f64, usize); 4] {
    [
        ([c[0], c[1], c[2] + 0.12], -1.0, 40),
        ([c[0], c[1], c[2] + 0.005], -1.0, 30),
        ([c[0], c[1], c[2] + 0.005], 1.0, 10),
        ([c[0], c[1], c[2] + 0.20], 1.0, lift_steps),
    ]
}

/// [`pick_phases`] of `cube` from `env.reset(seed)`, stopping at the first success; returns the
/// cube lifted then.
pub(crate) fn scripted_pick(
    env: &mut TwoBlockEnv,
    seed: u64,
    cube: Cube,
    lift_steps: usize,
) -> Option<Cube> {
    let mut obs = env.reset(seed);
    for (target, grip, n) in pick_phases(obs.cubes[cube.index()].pos, lift_steps) {
        for _ in 0..n {
            let r = env.step(&towards(&obs, target, grip)).unwrap();
            obs = r.obs;
            if r.success {
                return r.lifted;
            }
        }
    }
    None
}
