//! The grasp rules (a top-face close lifts the cube only under `GraspRule::Proximity`; a side
//! grasp lifts it under both, with primitive and mesh fingers) and link–table penetration
//! (`TableContact::{Ignore, Report, EndEpisode}`).

mod common;

use std::path::{Path, PathBuf};

use glmm_sim::{
    Cube, FailureReason, GraspConfig, GraspRule, RobotConfig, StepResult, TableContact,
    TableContactConfig, TwoBlockConfig, TwoBlockEnv, UrdfLoadOptions, VisualMeshes,
};

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/example-robot-data/panda_description")
}

fn fixture_options() -> UrdfLoadOptions {
    let mut opts = UrdfLoadOptions {
        visual_meshes: VisualMeshes::Ignore,
        ..Default::default()
    };
    opts.packages.insert(
        "example-robot-data/robots/panda_description".into(),
        fixture_dir(),
    );
    opts
}

/// The example-robot-data Panda as shipped (finger collision = 4 boxes each).
fn fixture_robot() -> RobotConfig {
    RobotConfig::urdf(fixture_dir().join("urdf/panda.urdf"), fixture_options())
}

/// The example-robot-data Panda with its fingers' collision boxes replaced by the finger's own
/// collision mesh (`finger.stl`, the right one turned by π as in its `<visual>`): every
/// collider of the robot is then a mesh hull.
struct MeshFingers {
    _dir: tempfile::TempDir,
    robot: RobotConfig,
}

fn mesh_fingers() -> MeshFingers {
    let text = std::fs::read_to_string(fixture_dir().join("urdf/panda.urdf")).unwrap();
    let mesh = "package://example-robot-data/robots/panda_description/meshes/collision/finger.stl";
    let mut out = String::new();
    let mut rest = text.as_str();
    for (link, rpy) in [
        ("panda_leftfinger", "0 0 0"),
        ("panda_rightfinger", "0 0 3.141592653589793"),
    ] {
        let start = rest.find(&format!("<link name=\"{link}\">")).unwrap();
        let inertial = start + rest[start..].find("<inertial>").unwrap();
        let body = &rest[start..inertial];
        let first = body.find("<collision>").unwrap();
        out.push_str(&rest[..start + first]);
        out.push_str(&format!(
            "<collision><origin rpy=\"{rpy}\" xyz=\"0 0 0\"/><geometry><mesh filename=\"{mesh}\"/>\
             </geometry></collision>\n        "
        ));
        rest = &rest[inertial..];
    }
    out.push_str(rest);
    assert_eq!(out.matches("<box").count(), 0, "all finger boxes replaced");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("panda_mesh_fingers.urdf");
    std::fs::write(&path, out).unwrap();
    MeshFingers {
        _dir: dir,
        robot: RobotConfig::urdf(path, fixture_options()),
    }
}

fn with_rule(robot: RobotConfig, rule: GraspRule) -> TwoBlockConfig {
    TwoBlockConfig {
        robot,
        grasp: GraspConfig {
            rule,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Runs phases `(target offset from the cube centre, grip, steps)`; returns the cube lifted
/// (first success) and the last step.
fn run(
    env: &mut TwoBlockEnv,
    seed: u64,
    cube: Cube,
    phases: &[([f64; 3], f64, usize)],
) -> (Option<Cube>, StepResult) {
    let mut obs = env.reset(seed);
    let c = obs.cubes[cube.index()].pos;
    let mut lifted = None;
    let mut last = None;
    for &(d, grip, n) in phases {
        for _ in 0..n {
            let r = env
                .step(&common::towards(
                    &obs,
                    [c[0] + d[0], c[1] + d[1], c[2] + d[2]],
                    grip,
                ))
                .unwrap();
            obs = r.obs;
            if r.success && lifted.is_none() {
                lifted = r.lifted;
            }
            last = Some(r);
        }
    }
    (lifted, last.unwrap())
}

/// A side grasp: open above the cube, descend to its centre, close, lift.
const SIDE_PICK: [([f64; 3], f64, usize); 4] = [
    ([0.0, 0.0, 0.12], -1.0, 40),
    ([0.0, 0.0, 0.005], -1.0, 30),
    ([0.0, 0.0, 0.005], 1.0, 10),
    ([0.0, 0.0, 0.20], 1.0, 30),
];

/// How far below the TCP each robot's fingertips reach (m): the bundled boxes 10 mm, the
/// fixture's rubber-tip boxes 9.5 mm, `finger.stl` 8.8 mm.
const TIP_BUNDLED: f64 = 0.0100;
const TIP_FIXTURE: f64 = 0.0095;
const TIP_MESH: f64 = 0.0088;

/// Half-closed above the cube (3 steps × 1 cm), down until the fingertips rest on the top face
/// (0.02 above the centre) holding that opening, close there, lift.
fn top_face_close(tip: f64) -> Vec<([f64; 3], f64, usize)> {
    let top = 0.02 + tip;
    vec![
        ([0.0, 0.0, 0.10], -1.0, 40),
        ([0.0, 0.0, 0.10], 1.0, 3),
        ([0.0, 0.0, top], 0.0, 30),
        ([0.0, 0.0, top], 1.0, 10),
        ([0.0, 0.0, 0.20], 1.0, 30),
    ]
}

/// Open at the top face's height, close there (the fingertips slide over the top edges).
fn top_edge_close(tip: f64) -> Vec<([f64; 3], f64, usize)> {
    let top = 0.02 + tip;
    vec![
        ([0.0, 0.0, 0.10], -1.0, 40),
        ([0.0, 0.0, top], -1.0, 30),
        ([0.0, 0.0, top], 1.0, 10),
        ([0.0, 0.0, 0.20], 1.0, 30),
    ]
}

#[test]
fn a_top_face_close_lifts_the_cube_only_under_the_proximity_rule() {
    let fingers = mesh_fingers();
    for (name, robot, tip) in [
        ("bundled", RobotConfig::default(), TIP_BUNDLED),
        ("fixture", fixture_robot(), TIP_FIXTURE),
        ("mesh fingers", fingers.robot.clone(), TIP_MESH),
    ] {
        for (phases, what) in [
            (top_face_close(tip), "top-face close"),
            (top_edge_close(tip), "top-edge close"),
        ] {
            let mut old = TwoBlockEnv::new(with_rule(robot.clone(), GraspRule::Proximity)).unwrap();
            let mut new =
                TwoBlockEnv::new(with_rule(robot.clone(), GraspRule::BetweenPads)).unwrap();
            for (seed, cube) in [(7, Cube::Red), (11, Cube::Green)] {
                let (lifted, _) = run(&mut old, seed, cube, &phases);
                // The old rule's flaw (`Proximity`, kept only to reproduce old results;
                // `BetweenPads` is the default).
                assert_eq!(lifted, Some(cube), "{name}, {what}, proximity, seed {seed}");
                let (lifted, last) = run(&mut new, seed, cube, &phases);
                assert_eq!(lifted, None, "{name}, {what}, between pads, seed {seed}");
                assert_eq!(last.info.held, None, "{name}, {what}");
                let z = new.cube_pose(cube).translation.vector.z;
                assert!(z < 0.8 + 0.02 + 0.005, "{name}, {what}: cube at z = {z}");
            }
        }
    }
}

#[test]
fn a_side_grasp_lifts_the_cube_under_both_rules() {
    let fingers = mesh_fingers();
    for (name, robot) in [
        ("bundled", RobotConfig::default()),
        ("fixture", fixture_robot()),
        ("mesh fingers", fingers.robot.clone()),
    ] {
        for rule in [GraspRule::Proximity, GraspRule::BetweenPads] {
            let mut env = TwoBlockEnv::new(with_rule(robot.clone(), rule)).unwrap();
            for (seed, cube) in [(7, Cube::Red), (11, Cube::Green), (3, Cube::Red)] {
                let (lifted, last) = run(&mut env, seed, cube, &SIDE_PICK);
                assert_eq!(lifted, Some(cube), "{name}, {rule:?}, seed {seed}");
                assert_eq!(last.info.held, Some(cube), "{name}, {rule:?}");
                let z = env.cube_pose(cube).translation.vector.z;
                assert!(z > 0.8 + 0.1, "{name}, {rule:?}: cube at z = {z}");
            }
        }
    }
}

#[test]
fn between_pads_needs_the_pads_to_overlap_the_cube_in_height() {
    // Closing with only the lowest 3 mm of the pads beside the cube's top edge: under
    // BetweenPads with a 5 mm minimum overlap it does not grasp; with 2 mm it does.
    let shallow: [([f64; 3], f64, usize); 4] = [
        ([0.0, 0.0, 0.10], -1.0, 40),
        ([0.0, 0.0, 0.02 + TIP_BUNDLED - 0.003], -1.0, 30),
        ([0.0, 0.0, 0.02 + TIP_BUNDLED - 0.003], 1.0, 10),
        ([0.0, 0.0, 0.20], 1.0, 30),
    ];
    for (min_pad_overlap, want) in [(0.005, None), (0.002, Some(Cube::Red))] {
        let mut env = TwoBlockEnv::new(TwoBlockConfig {
            grasp: GraspConfig {
                rule: GraspRule::BetweenPads,
                min_pad_overlap,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
        let (lifted, _) = run(&mut env, 7, Cube::Red, &shallow);
        assert_eq!(lifted, want, "min_pad_overlap {min_pad_overlap}");
    }
}

#[test]
fn grasp_and_table_configs_are_validated_and_round_trip() {
    let bad = TwoBlockConfig {
        grasp: GraspConfig {
            max_normal_angle: 2.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(glmm_sim::Error::InvalidConfig {
            field: "grasp.max_normal_angle",
            ..
        })
    ));
    let bad = TwoBlockConfig {
        table_contact: TableContactConfig {
            tolerance: f64::NAN,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(glmm_sim::Error::InvalidConfig {
            field: "table_contact.tolerance",
            ..
        })
    ));
    let cfg = TwoBlockConfig {
        grasp: GraspConfig {
            rule: GraspRule::BetweenPads,
            ..Default::default()
        },
        table_contact: TableContactConfig {
            mode: TableContact::EndEpisode,
            ..Default::default()
        },
        ..Default::default()
    };
    let json = serde_json::to_string(&cfg).unwrap();
    assert!(
        json.contains("\"between_pads\"") && json.contains("\"end_episode\""),
        "{json}"
    );
    assert_eq!(serde_json::from_str::<TwoBlockConfig>(&json).unwrap(), cfg);
    // Older JSON (without the fields) reads as the defaults.
    let old: TwoBlockConfig = serde_json::from_str(r#"{"horizon": 400}"#).unwrap();
    assert_eq!(old, TwoBlockConfig::default());
}

/// Over the free middle of the table (between the cubes), gripper open, down to 2 cm under the
/// table top (the TCP floor lowered to allow it), then back up.
fn into_the_table(env: &mut TwoBlockEnv) -> Vec<StepResult> {
    let mut obs = env.reset(4);
    let mut out = Vec::new();
    for (target, n) in [
        ([0.0, 0.0, 0.9], 30),
        ([0.0, 0.0, 0.78], 30),
        ([0.0, 0.0, 0.95], 20),
    ] {
        for _ in 0..n {
            let r = env.step(&common::towards(&obs, target, -1.0)).unwrap();
            obs = r.obs;
            out.push(r);
        }
    }
    out
}

fn table_cfg(robot: RobotConfig, mode: TableContact) -> TwoBlockConfig {
    TwoBlockConfig {
        robot,
        min_tcp_height: -0.03,
        table_contact: TableContactConfig {
            mode,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn driving_the_hand_into_the_table_is_detected_and_ends_the_episode_when_configured() {
    let fingers = mesh_fingers();
    for (name, robot) in [
        ("bundled", RobotConfig::default()),
        ("fixture", fixture_robot()),
        ("mesh fingers", fingers.robot.clone()),
    ] {
        let ignore = into_the_table(
            &mut TwoBlockEnv::new(table_cfg(robot.clone(), TableContact::Ignore)).unwrap(),
        );
        let report = into_the_table(
            &mut TwoBlockEnv::new(table_cfg(robot.clone(), TableContact::Report)).unwrap(),
        );
        let end = into_the_table(
            &mut TwoBlockEnv::new(table_cfg(robot.clone(), TableContact::EndEpisode)).unwrap(),
        );
        // Ignore: not checked, the episode goes on.
        assert!(
            ignore
                .iter()
                .all(|r| r.info.table_penetration.is_none() && !r.done)
        );
        // Detection changes nothing else: same observations.
        for (a, b) in ignore.iter().zip(&report) {
            assert_eq!(a.obs, b.obs);
        }
        let first = report
            .iter()
            .position(|r| r.info.table_penetration.is_some())
            .unwrap_or_else(|| panic!("{name}: not detected"));
        let deepest = report
            .iter()
            .filter_map(|r| r.info.table_penetration.as_ref())
            .max_by(|a, b| a.depth.total_cmp(&b.depth))
            .unwrap();
        // The fingertips reach ≈ 1 cm below the TCP, which went 2 cm under the table top.
        assert!(
            deepest.link.contains("finger") && (0.02..0.04).contains(&deepest.depth),
            "{name}: {deepest:?}"
        );
        assert!(
            report[..first]
                .iter()
                .all(|r| r.info.table_penetration.is_none())
        );
        assert!(report.iter().all(|r| !r.done && r.info.failure.is_none()));
        // Back above the table: no penetration any more.
        assert!(report.last().unwrap().info.table_penetration.is_none());
        // EndEpisode: the same step ends the episode as a failure with the reason.
        let r = &end[first];
        assert!(r.done && !r.success && r.reward == 0.0, "{name}: {r:?}");
        let p = r.info.table_penetration.clone().unwrap();
        assert_eq!(
            r.info.failure,
            Some(FailureReason::TablePenetration {
                link: p.link.clone(),
                depth: p.depth
            })
        );
        assert_eq!(Some(&p), report[first].info.table_penetration.as_ref());
        assert!(end[..first].iter().all(|r| !r.done));
    }
}

#[test]
fn a_normal_pick_does_not_touch_the_table() {
    let fingers = mesh_fingers();
    for robot in [
        RobotConfig::default(),
        fixture_robot(),
        fingers.robot.clone(),
    ] {
        let mut env = TwoBlockEnv::new(TwoBlockConfig {
            robot,
            table_contact: TableContactConfig {
                mode: TableContact::EndEpisode,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
        let (lifted, last) = run(&mut env, 7, Cube::Red, &SIDE_PICK);
        assert_eq!(lifted, Some(Cube::Red));
        assert!(last.info.failure.is_none());
    }
}
