//! The rapier multibody follows the f64 kinematics.

use glmm_sim::RobotDescription;
use glmm_sim::physics::PhysicsWorld;
use glmm_sim::{READY_POSE, fk_links, panda_chain};
use nalgebra::Isometry3;

#[test]
fn multibody_link_poses_match_fk_after_teleport_and_velocity_steps() {
    let mut w = PhysicsWorld::new(0.01);
    let r = w
        .insert_robot(&RobotDescription::panda(), &Isometry3::identity())
        .unwrap();
    assert_eq!(r.dofs.len(), 9);
    let names: Vec<&str> = r.dofs.iter().map(|d| d.joint.as_str()).collect();
    assert_eq!(
        &names[..7],
        &[
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
            "panda_joint6",
            "panda_joint7"
        ]
    );
    let mut q = [0.0; 9];
    q[..7].copy_from_slice(&READY_POSE);
    q[7] = 0.02;
    q[8] = 0.02;
    w.set_robot_coords(&r, &q);
    let check = |w: &PhysicsWorld, q7: &[f64; 7]| {
        let f = fk_links(q7);
        let names = panda_chain().frame_names();
        for (k, n) in names.iter().enumerate() {
            if let Some(b) = r.body(n) {
                let p = w.body_pose(b);
                let d = (p.translation.vector - f[k].translation.vector).norm();
                assert!(d < 1e-4, "{n}: {d}");
                let a = p.rotation.angle_to(&f[k].rotation);
                assert!(a < 1e-3, "{n}: rot {a}");
            }
        }
    };
    check(&w, &READY_POSE);
    // Drive with velocities for 10 steps.
    let qd = [0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.4, 0.0, 0.0];
    for _ in 0..10 {
        w.set_robot_velocities(&r, &qd);
        w.step();
    }
    let mut q7 = READY_POSE;
    for i in 0..7 {
        q7[i] += qd[i] * 0.1;
    }
    let mut coords = [0.0; 9];
    w.robot_coords(&r, &mut coords);
    for i in 0..7 {
        assert!(
            (coords[i] - q7[i]).abs() < 1e-4,
            "joint {i}: {} vs {}",
            coords[i],
            q7[i]
        );
    }
    check(&w, &q7);
}

#[test]
fn kinematic_bodies_follow_tree_fk_and_fingers_slide() {
    let desc = RobotDescription::panda();
    let tree = desc.tree();
    assert_eq!(tree.dof(), 9);
    let base = Isometry3::translation(-0.56, 0.0, 0.912);
    let mut w = PhysicsWorld::new(0.01);
    let r = w
        .insert_robot_kinematic_bodies(&desc, &tree, &base)
        .unwrap();
    let mut q = [0.0; 9];
    q[..7].copy_from_slice(&READY_POSE);
    q[7] = 0.03;
    q[8] = 0.03;
    let mut poses = vec![Isometry3::identity(); tree.link_names().len()];
    tree.fk_into(&q, &mut poses);
    w.drive_kinematic_robot(&r, &poses, false);
    w.step();
    let chain_frames = fk_links(&READY_POSE);
    for (name, ti, body, _) in &r.links {
        let p = w.body_pose(*body);
        let expect = base * poses[*ti];
        assert!(
            (p.translation.vector - expect.translation.vector).norm() < 1e-5,
            "{name}"
        );
        if let Some(k) = panda_chain().frame_names().iter().position(|n| n == name) {
            let c = base * chain_frames[k];
            assert!(
                (c.translation.vector - expect.translation.vector).norm() < 1e-12,
                "{name}"
            );
        }
    }
    // Fingers are 2 × 0.03 apart along the hand's y axis.
    let l = poses[tree.link_index("panda_leftfinger").unwrap()]
        .translation
        .vector;
    let rr = poses[tree.link_index("panda_rightfinger").unwrap()]
        .translation
        .vector;
    assert!(((l - rr).norm() - 0.06).abs() < 1e-12);
}
