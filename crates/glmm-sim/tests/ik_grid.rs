//! IK reaches ≥ 99 % of a grid of reachable targets to 1 mm, always within joint limits.

use glmm_sim::{IkConfig, ik_position};
use glmm_sim::{READY_POSE, ROBOSUITE_INIT_POSE, tcp_position, within_limits};
use nalgebra::Vector3;

#[test]
fn ik_reaches_grid_of_targets_within_limits() {
    // Grid in the robot base frame covering the table workspace of both scenes
    // (two-block cubes sit at base-frame z ≈ −0.09, x ≈ 0.56).
    let cfg = IkConfig::default();
    let mut total = 0;
    let mut ok = 0;
    for ix in 0..6 {
        for iy in 0..7 {
            for iz in 0..5 {
                let t = Vector3::new(
                    0.30 + 0.06 * ix as f64,
                    -0.30 + 0.10 * iy as f64,
                    -0.10 + 0.10 * iz as f64,
                );
                for start in [READY_POSE, ROBOSUITE_INIT_POSE] {
                    total += 1;
                    let r = ik_position(t, &start, &cfg);
                    assert!(within_limits(&r.q), "limits violated for {t:?}: {:?}", r.q);
                    let err = (tcp_position(&r.q) - t).norm();
                    if r.status.converged() {
                        assert!(err < 1e-3);
                    }
                    if err < 1e-3 {
                        ok += 1;
                    }
                }
            }
        }
    }
    let frac = ok as f64 / total as f64;
    assert!(frac >= 0.99, "reached {ok}/{total}");
}

mod props {
    use glmm_sim::RobotDescription;
    use glmm_sim::{IkConfig, ik_position};
    use glmm_sim::{Q_MAX, Q_MIN, panda_chain, tcp_position, within_limits};
    use nalgebra::{Isometry3, Vector3};
    use proptest::prelude::*;

    fn q_strategy() -> impl Strategy<Value = [f64; 7]> {
        proptest::array::uniform7(0.0f64..1.0)
            .prop_map(|u| std::array::from_fn(|i| Q_MIN[i] + u[i] * (Q_MAX[i] - Q_MIN[i])))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn ik_always_returns_joints_within_limits(
            q0 in q_strategy(),
            t in proptest::array::uniform3(-1.2f64..1.2),
        ) {
            let r = ik_position(Vector3::from(t), &q0, &IkConfig::default());
            prop_assert!(within_limits(&r.q));
            let err = (tcp_position(&r.q) - Vector3::from(t)).norm();
            prop_assert!((err - r.status.residual()).abs() < 1e-9 || r.status.converged());
        }

        #[test]
        fn tree_fk_agrees_with_chain_fk(q in q_strategy(), w in 0.0f64..0.04) {
            let desc = RobotDescription::panda();
            let tree = desc.tree();
            let mut c = [0.0; 9];
            c[..7].copy_from_slice(&q);
            c[7] = w;
            c[8] = w;
            let mut poses = vec![Isometry3::identity(); tree.link_names().len()];
            tree.fk_into(&c, &mut poses);
            let chain = panda_chain();
            let frames = chain.fk(&q);
            for (k, n) in chain.frame_names().iter().enumerate() {
                let ti = tree.link_index(n).unwrap();
                prop_assert!((poses[ti].translation.vector - frames[k].translation.vector).norm() < 1e-12);
            }
        }
    }
}
