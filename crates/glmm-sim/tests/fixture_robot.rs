//! The example-robot-data Panda (`tests/fixtures/example-robot-data/panda_description`, see its
//! README): its FK equals the bundled URDF's, its collision meshes become colliders, and the
//! two-block task and the button scene run on it.

mod common;

use std::path::{Path, PathBuf};

use glmm_sim::physics::PhysicsWorld;
use glmm_sim::{
    Button, ButtonScene, ButtonSceneConfig, Cube, MeshColliders, RobotConfig, RobotDescription,
    RobotSource, TwoBlockConfig, TwoBlockEnv, UrdfLoadOptions, VisualMeshes,
};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::ShapeType;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/example-robot-data/panda_description")
}

fn fixture_urdf() -> PathBuf {
    fixture_dir().join("urdf/panda.urdf")
}

/// Maps the URDF's `package://example-robot-data/robots/panda_description/…` to the fixture;
/// visual meshes (not in the fixture) are skipped.
fn fixture_options(mesh_colliders: MeshColliders) -> UrdfLoadOptions {
    let mut opts = UrdfLoadOptions {
        visual_meshes: VisualMeshes::Ignore,
        mesh_colliders,
        ..Default::default()
    };
    opts.packages.insert(
        "example-robot-data/robots/panda_description".into(),
        fixture_dir(),
    );
    opts
}

fn fixture_robot() -> RobotConfig {
    RobotConfig::urdf(fixture_urdf(), fixture_options(MeshColliders::ConvexHull))
}

#[test]
fn fixture_fk_equals_the_bundled_urdf_for_every_common_frame() {
    let fixture =
        RobotDescription::from_file(fixture_urdf(), &fixture_options(MeshColliders::ConvexHull))
            .unwrap();
    let bundled = RobotDescription::panda();
    let (tf, tb) = (fixture.tree(), bundled.tree());
    assert_eq!(tf.dof_names(), tb.dof_names());
    let common: Vec<(usize, usize, &str)> = tb
        .link_names()
        .iter()
        .filter_map(|n| Some((tf.link_index(n)?, tb.link_index(n)?, n.as_str())))
        .collect();
    // Every frame of the bundled URDF is in the fixture (13 links: link0…8, hand, TCP, fingers).
    assert_eq!(common.len(), tb.link_names().len());
    let lo = bundled.chain("panda_hand_tcp", 7).unwrap().lower_limits();
    let hi = bundled.chain("panda_hand_tcp", 7).unwrap().upper_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut pf = vec![Isometry3::identity(); tf.link_names().len()];
    let mut pb = vec![Isometry3::identity(); tb.link_names().len()];
    let mut worst: (f64, f64) = (0.0, 0.0);
    for _ in 0..2000 {
        let mut q: Vec<f64> = (0..7).map(|i| rng.random_range(lo[i]..hi[i])).collect();
        let w = rng.random_range(0.0..0.04);
        q.extend([w, w]);
        tf.fk_into(&q, &mut pf);
        tb.fk_into(&q, &mut pb);
        for &(i, j, name) in &common {
            let d = (pf[i].translation.vector - pb[j].translation.vector).norm();
            let a = pf[i].rotation.angle_to(&pb[j].rotation);
            assert!(d <= 1e-12, "{name}: {d} m at q = {q:?}");
            assert!(a <= 1e-12, "{name}: {a} rad at q = {q:?}");
            worst = (worst.0.max(d), worst.1.max(a));
        }
    }
    println!("worst FK difference: {:e} m, {:e} rad", worst.0, worst.1);
}

#[test]
fn fixture_loads_with_mesh_colliders_and_none_left_without() {
    for mode in [
        MeshColliders::ConvexHull,
        MeshColliders::ConvexDecomposition,
    ] {
        let desc = RobotDescription::from_file(fixture_urdf(), &fixture_options(mode)).unwrap();
        let meshes: Vec<_> = desc.meshes().iter().filter(|m| m.collision).collect();
        assert_eq!(
            meshes.len(),
            9,
            "link0…7 and the hand (the fingers are boxes)"
        );
        assert_eq!(desc.meshes().len(), 9, "visual meshes skipped");
        let tree = desc.tree();
        let mut w = PhysicsWorld::new(0.01);
        let r = w
            .insert_robot_kinematic_bodies(&desc, &tree, &Isometry3::identity())
            .unwrap();
        assert!(r.meshes_without_collider.is_empty());
        for m in &meshes {
            let cs = r.colliders(&m.link);
            assert_eq!(cs.len(), 1, "{}", m.link);
            let c = &w.sets.colliders[cs[0]];
            // Both are compounds of convex polyhedra: the hull a one-part compound (a cheap
            // bounding box), the decomposition several parts.
            let parts = c.shape().as_compound().unwrap().shapes();
            assert!(
                parts
                    .iter()
                    .all(|(_, s)| s.shape_type() == ShapeType::ConvexPolyhedron),
                "{}",
                m.link
            );
            match mode {
                MeshColliders::ConvexHull => assert_eq!(parts.len(), 1, "{}", m.link),
                _ => assert!(parts.len() >= 2, "{}: {} parts", m.link, parts.len()),
            }
            // Franka's link meshes are 10–30 cm across.
            let bb = c.shape().compute_local_aabb();
            let size = (bb.maxs - bb.mins).max_element();
            assert!((0.08..0.4).contains(&size), "{}: {size} m", m.link);
        }
        // The fingers keep their four primitive boxes each.
        assert_eq!(r.colliders("panda_leftfinger").len(), 4);
        assert_eq!(r.colliders("panda_rightfinger").len(), 4);
        // The multibody loader gets the same colliders.
        let mut w = PhysicsWorld::new(0.01);
        let mb = w.insert_robot(&desc, &Isometry3::identity()).unwrap();
        assert!(mb.meshes_without_collider.is_empty());
        for m in &meshes {
            assert_eq!(mb.colliders(&m.link).len(), 1, "{}", m.link);
        }
    }
}

#[test]
fn fixture_hull_of_link0_matches_its_stl_bounds() {
    // The hull keeps the mesh's extent: compare with the raw STL's bounding box.
    let bytes = std::fs::read(fixture_dir().join("meshes/collision/link0.stl")).unwrap();
    let n = (bytes.len() - 84) / 50;
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for t in 0..n {
        for v in 0..3 {
            for k in 0..3 {
                let o = 84 + t * 50 + 12 + v * 12 + k * 4;
                let x = f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    let desc =
        RobotDescription::from_file(fixture_urdf(), &fixture_options(MeshColliders::ConvexHull))
            .unwrap();
    let mut w = PhysicsWorld::new(0.01);
    let r = w
        .insert_robot_kinematic_bodies(&desc, &desc.tree(), &Isometry3::identity())
        .unwrap();
    let bb = w.sets.colliders[r.colliders("panda_link0")[0]]
        .shape()
        .compute_local_aabb();
    for k in 0..3 {
        assert!((bb.mins[k] - lo[k]).abs() < 1e-6 && (bb.maxs[k] - hi[k]).abs() < 1e-6);
    }
}

#[test]
fn visual_meshes_are_checked_by_default() {
    // The fixture has no visual meshes: with the default options that is a typed error.
    let mut opts = fixture_options(MeshColliders::ConvexHull);
    opts.visual_meshes = VisualMeshes::Check;
    match RobotDescription::from_file(fixture_urdf(), &opts).unwrap_err() {
        glmm_sim::Error::MissingMesh { link, filename, .. } => {
            assert_eq!(link, "panda_link0");
            assert!(filename.ends_with("visual/link0.dae"), "{filename}");
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn two_block_task_runs_on_the_fixture_robot() {
    let cfg = TwoBlockConfig {
        robot: fixture_robot(),
        ..Default::default()
    };
    let mut env = TwoBlockEnv::new(cfg.clone()).unwrap();
    assert!(env.robot_bodies().meshes_without_collider.is_empty());
    let mut bundled = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    // Same kinematics: identical observations right after reset.
    assert_eq!(env.reset(3), bundled.reset(3));
    assert_eq!(
        common::scripted_pick(&mut env, 7, Cube::Red, 30),
        Some(Cube::Red)
    );
    assert_eq!(
        common::scripted_pick(&mut env, 11, Cube::Green, 30),
        Some(Cube::Green)
    );
    // Random actions: no panic, deterministic.
    let run = |env: &mut TwoBlockEnv| -> Vec<u64> {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut out = Vec::new();
        env.reset(5);
        for _ in 0..300 {
            let a: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.2..1.2));
            let r = env.step(&a).unwrap();
            out.extend(r.obs.to_flat().iter().map(|v| v.to_bits()));
            if r.done {
                env.reset(6);
            }
        }
        out
    };
    let a = run(&mut env);
    let mut other = TwoBlockEnv::new(cfg).unwrap();
    assert_eq!(a, run(&mut other));
}

#[test]
fn button_scene_runs_on_the_fixture_robot() {
    let scene = ButtonScene::new(ButtonSceneConfig {
        robot: fixture_robot(),
        ..Default::default()
    })
    .unwrap();
    let bundled = ButtonScene::new(ButtonSceneConfig::default()).unwrap();
    assert_eq!(scene.home_tcp(), bundled.home_tcp());
    for b in Button::ALL {
        let (s, g) = (scene.home_tcp(), scene.button_position(b));
        let times: Vec<f64> = (0..61).map(|i| i as f64 * 0.025).collect();
        let path: Vec<[f64; 3]> = times
            .iter()
            .map(|t| {
                let p = s + (g - s) * (t / 1.5);
                [p.x, p.y, p.z]
            })
            .collect();
        let (traj, worst) = scene.task_path_to_joints(&times, &path).unwrap();
        assert!(worst.converged());
        assert_eq!(scene.play(&traj).unwrap(), bundled.play(&traj).unwrap());
        assert_eq!(scene.play(&traj).unwrap().pressed, Some(b));
    }
}

#[test]
fn a_base_link_below_the_urdf_root_is_placed_by_robot_base() {
    // A `world` root 1 m below and rotated, fixed to panda_link0: robot_base places
    // panda_link0, so the task sees the same robot.
    let text = std::fs::read_to_string(fixture_urdf()).unwrap();
    let text = text.replacen(
        "<link name=\"panda_link0\">",
        "<link name=\"world\"/>\n<joint name=\"world_joint\" type=\"fixed\"><parent link=\"world\"/>\
         <child link=\"panda_link0\"/><origin xyz=\"0.3 -0.2 1.0\" rpy=\"0 0 0.7\"/></joint>\n\
         <link name=\"panda_link0\">",
        1,
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("panda_world.urdf");
    std::fs::write(&path, text).unwrap();
    let robot = RobotConfig::urdf(&path, fixture_options(MeshColliders::ConvexHull));
    let mut env = TwoBlockEnv::new(TwoBlockConfig {
        robot,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(env.robot().description().root_link(), "world");
    let mut bundled = TwoBlockEnv::new(TwoBlockConfig::default()).unwrap();
    let (a, b) = (env.reset(2), bundled.reset(2));
    for i in 0..3 {
        assert!((a.robot0_eef_pos[i] - b.robot0_eef_pos[i]).abs() < 1e-12);
    }
    assert_eq!(
        common::scripted_pick(&mut env, 7, Cube::Red, 30),
        Some(Cube::Red)
    );
}

#[test]
fn robot_source_round_trips_through_json() {
    let cfg = TwoBlockConfig {
        robot: fixture_robot(),
        ..Default::default()
    };
    let json = serde_json::to_string(&cfg).unwrap();
    assert!(json.contains("\"robot\""));
    let back: TwoBlockConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, cfg);
    assert!(matches!(back.robot.description, RobotSource::Urdf { .. }));
    // A default config leaves the bundled robot out, but always records the grasp and table
    // rules (so a demos file says which rule made it).
    let json = serde_json::to_string(&TwoBlockConfig::default()).unwrap();
    assert!(!json.contains("\"robot\""), "{json}");
    for key in ["\"grasp\"", "\"table_contact\""] {
        assert!(json.contains(key), "{key} not in {json}");
    }
    let json = serde_json::to_string(&ButtonSceneConfig::default()).unwrap();
    assert!(!json.contains("\"robot\""), "{json}");
    let cfg = ButtonSceneConfig {
        robot: fixture_robot(),
        ..Default::default()
    };
    let back: ButtonSceneConfig =
        serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
    assert_eq!(back, cfg);
}
