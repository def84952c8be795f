//! IK reaches ≥ 99 % of a grid of reachable targets to 1 mm, always within joint limits.

use glmm_sim::ik::{IkConfig, ik_position};
use glmm_sim::kinematics::{READY_POSE, ROBOSUITE_INIT_POSE, tcp_position, within_limits};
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
