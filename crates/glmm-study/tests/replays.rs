//! `replays.safetensors` (issue 29): every rollout's joint angles, finger opening and cube poses
//! at every control step, beside `rollouts.json`; read back with its layout checked. The frames
//! are what the simulator did: forward kinematics of each recorded q gives the TCP that
//! `rollouts.json` records (within f32 rounding), the first frame's cubes stand at the goals.

mod common;

use glmm_sim::{TwoBlockConfig, TwoBlockEnv, tcp_position};
use legible_replay::{Error, REPLAYS_FILE, read_replays};

#[test]
fn every_rollout_is_replayable_and_matches_its_record() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    glmm_study::run(&common::tiny(&out)).unwrap();
    let replays = read_replays(&out.join(REPLAYS_FILE)).unwrap();
    assert!(
        (replays.dt - 0.05).abs() < 1e-12,
        "20 Hz control: dt {}",
        replays.dt
    );
    let all: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("rollouts.json")).unwrap()).unwrap();
    let all = all.as_array().unwrap();
    assert_eq!(replays.algorithms.len(), all.len());
    let env = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let base = env.robot_base();
    let mut frames = 0;
    for (rep, rec) in replays.algorithms.iter().zip(all) {
        assert_eq!(rep.name, rec["name"].as_str().unwrap());
        let rollouts = rec["rollouts"].as_array().unwrap();
        assert_eq!(rep.rollouts.len(), rollouts.len(), "{}", rep.name);
        for (f, r) in rep.rollouts.iter().zip(rollouts) {
            let steps = r["steps"].as_u64().unwrap() as usize;
            assert_eq!(f.len(), steps + 1, "{}: steps + 1 frames", rep.name);
            let tcp = r["tcp"].as_array().unwrap();
            for (k, p) in tcp.iter().enumerate() {
                let q = f.q(k).unwrap();
                let world = base * nalgebra::Point3::from(tcp_position(&q));
                for (a, want) in [world.x, world.y, world.z]
                    .iter()
                    .zip(p.as_array().unwrap())
                {
                    let want = want.as_f64().unwrap();
                    assert!(
                        (a - want).abs() < 2e-5,
                        "{} step {k}: FK of the recorded q {a} vs recorded TCP {want}",
                        rep.name
                    );
                }
            }
            let goals = r["goals"].as_array().unwrap();
            for (c, g) in goals.iter().enumerate() {
                for (j, want) in g.as_array().unwrap().iter().enumerate() {
                    let got = f.cube(0, c).unwrap()[j];
                    assert!(
                        (got - want.as_f64().unwrap()).abs() < 1e-5,
                        "cube {c} start"
                    );
                }
            }
            frames += f.len();
        }
    }
    assert!(frames > 0);
    // A file that is not a replays file, or is cut short, is refused naming it.
    for bad in [b"not safetensors at all".to_vec(), {
        let mut b = std::fs::read(out.join(REPLAYS_FILE)).unwrap();
        b.truncate(b.len() / 2);
        b
    }] {
        let p = dir.path().join("bad.safetensors");
        std::fs::write(&p, bad).unwrap();
        match read_replays(&p) {
            Err(Error::Malformed { path, .. }) => assert_eq!(path, p),
            other => panic!("expected MalformedReplays, got {other:?}"),
        }
    }
    // A checkpoint is safetensors too, but not a replays file.
    let ckpt = out.join("checkpoints").join("vae.last.safetensors");
    assert!(ckpt.exists(), "{}", ckpt.display());
    assert!(matches!(read_replays(&ckpt), Err(Error::Malformed { .. })));
}
