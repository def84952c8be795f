//! The default two-cube scene, pinned: hashes of its observations, step results and states over
//! seeded random-action episodes and a scripted pick, recorded at commit 681f8d1 (before the
//! N-cube scene). Any change to the default task's bits fails here.

mod common;

use glmm_sim::{Obs, TwoBlockConfig, TwoBlockEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// FNV-1a over bytes.
fn fnv(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h ^= *b as u64;
        *h = h.wrapping_mul(0x0100_0000_01b3);
    }
}

/// `[obs bits, step-result JSON, state JSON]` hashes.
fn hashes() -> [u64; 3] {
    let mut env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let mut h = [0xcbf2_9ce4_8422_2325u64; 3];
    let record = |h: &mut [u64; 3], env: &TwoBlockEnv, obs: &Obs, r: Option<String>| {
        let flat = obs.to_flat();
        assert_eq!(flat.len(), 29);
        for v in flat {
            fnv(&mut h[0], &v.to_bits().to_le_bytes());
        }
        if let Some(r) = r {
            fnv(&mut h[1], r.as_bytes());
        }
        fnv(
            &mut h[2],
            serde_json::to_string(&env.state()).unwrap().as_bytes(),
        );
    };
    for seed in 0..3u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let obs = env.reset(seed);
        record(&mut h, &env, &obs, None);
        for _ in 0..200 {
            let a: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
            let r = env.step(&a).unwrap();
            let json = serde_json::to_string(&r).unwrap();
            record(&mut h, &env, &r.obs, Some(json));
            if r.done {
                break;
            }
        }
    }
    // A scripted pick of each cube (grasp, lift, success and `lifted`).
    for (seed, k) in [(7u64, 0usize), (11, 1)] {
        let mut obs = env.reset(seed);
        record(&mut h, &env, &obs, None);
        let c = obs.cubes[k].pos;
        for (target, grip, n) in common::pick_phases(c, 35) {
            for _ in 0..n {
                let r = env.step(&common::towards(&obs, target, grip)).unwrap();
                let json = serde_json::to_string(&r).unwrap();
                obs = r.obs;
                record(&mut h, &env, &obs, Some(json));
            }
        }
        assert!(env.held().is_some());
    }
    h
}

/// Recorded at commit 681f8d1 (the two-cube code before the N-cube scene), release build.
const PINNED: [u64; 3] = [0x1f8b2fb1a25190fc, 0x4ec6f55506379ab2, 0x7ab35c8d1139a047];

#[test]
fn default_two_cube_scene_is_bit_identical_to_681f8d1() {
    let h = hashes();
    println!("hashes: [{:#018x}, {:#018x}, {:#018x}]", h[0], h[1], h[2]);
    assert_eq!(
        h, PINNED,
        "got [{:#018x}, {:#018x}, {:#018x}]",
        h[0], h[1], h[2]
    );
}
