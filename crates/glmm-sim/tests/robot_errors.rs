//! Bad robot descriptions and robot configs give typed errors naming the file, field or
//! count, never a panic: missing, unreadable, empty, flat or non-finite meshes, a non-finite
//! mesh scale, a 6-DOF arm, links and joints that are missing or of the wrong kind.

use std::path::{Path, PathBuf};

use glmm_sim::physics::PhysicsWorld;
use glmm_sim::{
    ButtonScene, ButtonSceneConfig, Error, MeshColliders, RobotConfig, RobotDescription,
    TwoBlockConfig, TwoBlockEnv, UrdfLoadOptions, VisualMeshes,
};
use nalgebra::Isometry3;
use rapier3d::prelude::ShapeType;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/example-robot-data/panda_description")
}

/// A copy of the fixture in a temporary folder, its URDF text passed through `edit`.
struct Copy {
    dir: tempfile::TempDir,
}

impl Copy {
    fn new(edit: impl FnOnce(String) -> String) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir_all(root.join("urdf")).unwrap();
        std::fs::create_dir_all(root.join("meshes/collision")).unwrap();
        for e in std::fs::read_dir(fixture_dir().join("meshes/collision")).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), root.join("meshes/collision").join(e.file_name())).unwrap();
        }
        let text = std::fs::read_to_string(fixture_dir().join("urdf/panda.urdf")).unwrap();
        std::fs::write(root.join("urdf/panda.urdf"), edit(text)).unwrap();
        Self { dir }
    }

    fn mesh(&self, name: &str) -> PathBuf {
        self.dir.path().join("meshes/collision").join(name)
    }

    fn options(&self) -> UrdfLoadOptions {
        let mut opts = UrdfLoadOptions {
            visual_meshes: VisualMeshes::Ignore,
            ..Default::default()
        };
        opts.packages.insert(
            "example-robot-data/robots/panda_description".into(),
            self.dir.path().to_path_buf(),
        );
        opts
    }

    fn robot(&self) -> RobotConfig {
        RobotConfig::urdf(self.dir.path().join("urdf/panda.urdf"), self.options())
    }

    fn env(&self) -> Result<TwoBlockEnv, Error> {
        self.env_with(self.robot())
    }

    fn env_with(&self, robot: RobotConfig) -> Result<TwoBlockEnv, Error> {
        TwoBlockEnv::new(TwoBlockConfig {
            robot,
            ..Default::default()
        })
    }
}

/// A binary STL with the given triangles.
fn binary_stl(triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend((triangles.len() as u32).to_le_bytes());
    for t in triangles {
        b.extend([0u8; 12]);
        for v in t {
            for x in v {
                b.extend(x.to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    b
}

/// The 12 triangles of an axis-aligned box `[-h, h]³`.
fn box_triangles(h: f32) -> Vec<[[f32; 3]; 3]> {
    let c = |i: u8| {
        [
            if i & 1 == 0 { -h } else { h },
            if i & 2 == 0 { -h } else { h },
            if i & 4 == 0 { -h } else { h },
        ]
    };
    let quads = [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ];
    quads
        .iter()
        .flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]])
        .collect()
}

#[test]
fn a_missing_collision_mesh_is_missing_mesh() {
    let copy = Copy::new(|t| t);
    std::fs::remove_file(copy.mesh("link3.stl")).unwrap();
    match copy.env().unwrap_err() {
        Error::MissingMesh {
            link,
            filename,
            resolved,
        } => {
            assert_eq!(link, "panda_link3");
            assert!(filename.ends_with("collision/link3.stl"));
            assert_eq!(resolved, copy.mesh("link3.stl"));
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn an_unreadable_mesh_is_a_typed_error_naming_the_file() {
    let copy = Copy::new(|t| t);
    let garbage: [&[u8]; 3] = [
        b"this is not a mesh at all",
        // A binary STL cut in the middle of a triangle.
        &binary_stl(&box_triangles(0.05))[..84 + 50 * 3 + 17],
        // An ASCII STL with a broken facet.
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zero\n",
    ];
    for bytes in garbage {
        std::fs::write(copy.mesh("link3.stl"), bytes).unwrap();
        // Parsing only resolves files; reading them is part of building the scene.
        RobotDescription::from_file(copy.dir.path().join("urdf/panda.urdf"), &copy.options())
            .unwrap();
        let err = copy.env().unwrap_err();
        match &err {
            Error::MeshUnreadable { link, path, .. } => {
                assert_eq!(link, "panda_link3");
                assert_eq!(path, &copy.mesh("link3.stl"));
            }
            e => panic!("{e:?}"),
        }
        assert!(err.to_string().contains("link3.stl"), "{err}");
    }
}

#[test]
fn empty_flat_and_non_finite_meshes_give_no_collider() {
    let copy = Copy::new(|t| t);
    let nan = f32::NAN;
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("no triangles", b"solid empty\nendsolid empty\n".to_vec()),
        ("no triangles", binary_stl(&[])),
        (
            "convex hull",
            binary_stl(&[[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]]),
        ),
        (
            "convex hull",
            binary_stl(&[[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]]),
        ),
        (
            "not finite",
            binary_stl(&[[[0.0, 0.0, 0.0], [nan, 0.0, 0.0], [0.0, 0.1, 0.1]]]),
        ),
    ];
    for (what, bytes) in cases {
        std::fs::write(copy.mesh("hand.stl"), &bytes).unwrap();
        match copy.env().expect_err(what) {
            Error::MeshCollider { link, path, reason } => {
                assert_eq!(link, "panda_hand");
                assert_eq!(path, copy.mesh("hand.stl"));
                assert!(reason.contains(what), "{what}: {reason}");
            }
            e => panic!("{what}: {e:?}"),
        }
    }
}

#[test]
fn a_non_finite_or_zero_mesh_scale_is_invalid() {
    for scale in ["1 nan 1", "inf 1 1", "1 1 -inf", "0 1 1"] {
        let copy = Copy::new(|t| {
            t.replacen(
                "collision/link2.stl\" />",
                &format!("collision/link2.stl\" scale=\"{scale}\"/>"),
                1,
            )
        });
        match copy.env().unwrap_err() {
            Error::InvalidUrdfValue {
                element,
                field,
                value,
            } => {
                assert_eq!((element.as_str(), field), ("panda_link2", "mesh scale"));
                assert!(!value.is_finite() || value == 0.0, "{scale}: {value}");
            }
            e => panic!("{scale}: {e:?}"),
        }
    }
}

#[test]
fn a_mesh_scale_scales_the_collider() {
    let copy = Copy::new(|t| {
        t.replacen(
            "collision/link2.stl\" />",
            "collision/link2.stl\" scale=\"2 2 2\"/>",
            1,
        )
    });
    let plain = Copy::new(|t| t);
    let size = |c: &Copy| {
        let desc = RobotDescription::from_file(c.dir.path().join("urdf/panda.urdf"), &c.options())
            .unwrap();
        let mut w = PhysicsWorld::new(0.01);
        let r = w
            .insert_robot_kinematic_bodies(&desc, &desc.tree(), &Isometry3::identity())
            .unwrap();
        let bb = w.sets.colliders[r.colliders("panda_link2")[0]]
            .shape()
            .compute_local_aabb();
        (bb.maxs - bb.mins).length()
    };
    let (a, b) = (size(&copy), size(&plain));
    assert!((a / b - 2.0).abs() < 1e-5, "{a} vs {b}");
}

#[test]
fn a_six_dof_arm_is_wrong_dof_naming_the_count() {
    // Joint 7 welded: the chain panda_link0 → panda_hand_tcp has 6 moving joints.
    let copy = Copy::new(|t| {
        t.replacen(
            "<joint name=\"panda_joint7\" type=\"revolute\">",
            "<joint name=\"panda_joint7\" type=\"fixed\">",
            1,
        )
    });
    let check = |err: Error| match &err {
        Error::WrongDof {
            root,
            tip,
            expected,
            found,
        } => {
            assert_eq!(
                (root.as_str(), tip.as_str()),
                ("panda_link0", "panda_hand_tcp")
            );
            assert_eq!((*expected, *found), (7, 6));
            assert!(err.to_string().contains("6 moving joints"), "{err}");
        }
        e => panic!("{e:?}"),
    };
    check(copy.env().unwrap_err());
    check(
        ButtonScene::new(ButtonSceneConfig {
            robot: copy.robot(),
            ..Default::default()
        })
        .unwrap_err(),
    );
}

#[test]
fn missing_and_misused_links_and_joints_are_named() {
    let copy = Copy::new(|t| t);
    let base = copy.robot();
    let not_found = |robot: RobotConfig| match copy.env_with(robot).unwrap_err() {
        Error::RobotPartNotFound {
            field, kind, name, ..
        } => (field, kind, name),
        e => panic!("{e:?}"),
    };
    assert_eq!(
        not_found(RobotConfig {
            tcp_link: "panda_tcp".into(),
            ..base.clone()
        }),
        ("tcp_link", "link", "panda_tcp".to_string())
    );
    assert_eq!(
        not_found(RobotConfig {
            base_link: "world".into(),
            ..base.clone()
        }),
        ("base_link", "link", "world".to_string())
    );
    assert_eq!(
        not_found(RobotConfig {
            finger_joints: ["panda_finger_joint1".into(), "finger2".into()],
            ..base.clone()
        }),
        ("finger_joints", "joint", "finger2".to_string())
    );
    assert_eq!(
        not_found(RobotConfig {
            finger_links: ["panda_leftfinger".into(), "rightfinger".into()],
            ..base.clone()
        }),
        ("finger_links", "link", "rightfinger".to_string())
    );
    let structure = |robot: RobotConfig| match copy.env_with(robot).unwrap_err() {
        Error::RobotStructure { field, .. } => field,
        e => panic!("{e:?}"),
    };
    // A revolute joint as a finger joint.
    assert_eq!(
        structure(RobotConfig {
            finger_joints: ["panda_joint7".into(), "panda_finger_joint2".into()],
            ..base.clone()
        }),
        "finger_joints"
    );
    // Finger joints swapped: joint 1 moves the left finger, not the right one.
    assert_eq!(
        structure(RobotConfig {
            finger_joints: ["panda_finger_joint2".into(), "panda_finger_joint1".into()],
            ..base.clone()
        }),
        "finger_joints"
    );
    // The same finger twice.
    assert_eq!(
        structure(RobotConfig {
            finger_joints: ["panda_finger_joint1".into(), "panda_finger_joint1".into()],
            finger_links: ["panda_leftfinger".into(), "panda_leftfinger".into()],
            ..base.clone()
        }),
        "finger_joints"
    );
    // The hand must be on the arm chain; the base an ancestor of the TCP.
    assert_eq!(
        structure(RobotConfig {
            hand_link: "panda_leftfinger".into(),
            ..base.clone()
        }),
        "hand_link"
    );
    assert_eq!(
        structure(RobotConfig {
            base_link: "panda_leftfinger".into(),
            ..base.clone()
        }),
        "base_link"
    );
    // A missing file.
    assert!(matches!(
        copy.env_with(RobotConfig::urdf("/nonexistent/panda.urdf", copy.options()))
            .unwrap_err(),
        Error::Io { .. }
    ));
}

#[test]
fn a_non_finite_box_is_invalid() {
    let copy = Copy::new(|t| {
        t.replacen(
            "<box size=\"22e-3 15e-3 20e-3\"/>",
            "<box size=\"22e-3 nan 20e-3\"/>",
            1,
        )
    });
    assert!(matches!(
        copy.env().unwrap_err(),
        Error::InvalidUrdfValue {
            field: "box size",
            ..
        }
    ));
}

#[test]
fn obj_meshes_become_colliders_and_other_formats_are_listed() {
    let copy = Copy::new(|t| {
        t.replacen("collision/link3.stl", "collision/link3.obj", 1)
            .replacen("collision/link4.stl", "collision/link4.ply", 1)
    });
    let mut obj = String::new();
    let h = 0.05;
    for i in 0..8u8 {
        let c = |b: u8| if i & b == 0 { -h } else { h };
        obj += &format!("v {} {} {}\n", c(1), c(2), c(4));
    }
    for q in [
        [1, 2, 4, 3],
        [5, 7, 8, 6],
        [1, 5, 6, 2],
        [3, 4, 8, 7],
        [1, 3, 7, 5],
        [2, 6, 8, 4],
    ] {
        obj += &format!(
            "f {} {} {}\nf {} {} {}\n",
            q[0], q[1], q[2], q[0], q[2], q[3]
        );
    }
    std::fs::write(copy.mesh("link3.obj"), obj).unwrap();
    std::fs::write(
        copy.mesh("link4.ply"),
        b"ply\nformat ascii 1.0\nend_header\n",
    )
    .unwrap();
    let env = copy.env().unwrap();
    let bodies = env.robot_bodies();
    let without: Vec<&str> = bodies
        .meshes_without_collider
        .iter()
        .map(|m| m.link.as_str())
        .collect();
    assert_eq!(without, ["panda_link4"]);
    assert!(bodies.colliders("panda_link4").is_empty());
    let desc = env.robot().description().clone();
    let mut w = PhysicsWorld::new(0.01);
    let r = w
        .insert_robot_kinematic_bodies(&desc, &desc.tree(), &Isometry3::identity())
        .unwrap();
    let c = &w.sets.colliders[r.colliders("panda_link3")[0]];
    let parts = c.shape().as_compound().unwrap().shapes();
    assert_eq!(parts.len(), 1);
    assert_eq!(parts[0].1.shape_type(), ShapeType::ConvexPolyhedron);
    let bb = c.shape().compute_local_aabb();
    assert!(((bb.maxs - bb.mins).max_element() - 0.1).abs() < 1e-6);
}

/// A tetrahedron in COLLADA 1.4 (triangles, one geometry instanced by the scene).
const TETRA_DAE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tetra" name="tetra"><mesh>
      <source id="tetra-pos">
        <float_array id="tetra-pos-array" count="12">0 0 0 0.1 0 0 0 0.1 0 0 0 0.1</float_array>
        <technique_common><accessor source="#tetra-pos-array" count="4" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common>
      </source>
      <vertices id="tetra-vtx"><input semantic="POSITION" source="#tetra-pos"/></vertices>
      <triangles count="4"><input semantic="VERTEX" source="#tetra-vtx" offset="0"/>
        <p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="scene">
    <node id="n"><instance_geometry url="#tetra"/></node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##;

#[test]
fn collada_meshes_become_colliders() {
    let copy = Copy::new(|t| t.replacen("collision/link5.stl", "collision/link5.dae", 1));
    std::fs::write(copy.mesh("link5.dae"), TETRA_DAE).unwrap();
    let desc =
        RobotDescription::from_file(copy.dir.path().join("urdf/panda.urdf"), &copy.options())
            .unwrap();
    let mut w = PhysicsWorld::new(0.01);
    let r = w
        .insert_robot_kinematic_bodies(&desc, &desc.tree(), &Isometry3::identity())
        .unwrap();
    assert!(r.meshes_without_collider.is_empty());
    let c = &w.sets.colliders[r.colliders("panda_link5")[0]];
    let parts = c.shape().as_compound().unwrap().shapes();
    assert_eq!(parts.len(), 1);
    assert_eq!(parts[0].1.shape_type(), ShapeType::ConvexPolyhedron);
    let bb = c.shape().compute_local_aabb();
    assert!(((bb.maxs - bb.mins).max_element() - 0.1).abs() < 1e-6);
    // Broken XML in a .dae is unreadable, not a panic.
    std::fs::write(copy.mesh("link5.dae"), &TETRA_DAE[..400]).unwrap();
    assert!(matches!(
        copy.env().unwrap_err(),
        Error::MeshUnreadable { link, .. } if link == "panda_link5"
    ));
}

#[test]
fn a_flat_mesh_has_no_convex_decomposition_either() {
    let copy = Copy::new(|t| t);
    std::fs::write(
        copy.mesh("hand.stl"),
        binary_stl(&[
            [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
            [[0.1, 0.0, 0.0], [0.1, 0.1, 0.0], [0.0, 0.1, 0.0]],
        ]),
    )
    .unwrap();
    let mut opts = copy.options();
    opts.mesh_colliders = MeshColliders::ConvexDecomposition;
    let robot = RobotConfig::urdf(copy.dir.path().join("urdf/panda.urdf"), opts);
    assert!(matches!(
        copy.env_with(robot).unwrap_err(),
        Error::MeshCollider { link, .. } if link == "panda_hand"
    ));
}

mod mutated_meshes {
    //! Mutated STL, OBJ and COLLADA files give a collider or a typed error, never a panic.

    use super::*;
    use glmm_sim::ResolvedMesh;
    use glmm_sim::load_collider_shape;
    use proptest::prelude::*;

    fn seeds() -> Vec<(&'static str, Vec<u8>)> {
        vec![
            ("stl", binary_stl(&box_triangles(0.05))),
            (
                "stl",
                std::fs::read(fixture_dir().join("meshes/collision/finger.stl")).unwrap(),
            ),
            ("dae", TETRA_DAE.as_bytes().to_vec()),
            (
                "obj",
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
                    .to_vec(),
            ),
        ]
    }

    /// The case CI's fuzzing found (one byte of the COLLADA seed edited, so that a `#ref`
    /// names no id): mesh-loader panics inside; the caller gets a typed error.
    #[test]
    fn a_dangling_collada_reference_is_a_typed_error() {
        let dae = TETRA_DAE.replacen(r##"source="#tetra-pos""##, r##"source="#tetra-pos ""##, 1);
        assert_ne!(dae, TETRA_DAE);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.dae");
        std::fs::write(&path, dae).unwrap();
        let mesh = ResolvedMesh {
            link: "l".into(),
            filename: "m".into(),
            path: path.clone(),
            collision: true,
            scale: [1.0; 3],
            origin: Isometry3::identity(),
        };
        for mode in [
            MeshColliders::ConvexHull,
            MeshColliders::ConvexDecomposition,
        ] {
            match load_collider_shape(&mesh, mode) {
                Err(Error::MeshUnreadable {
                    link,
                    path: p,
                    reason,
                }) => {
                    assert_eq!(link, "l");
                    assert_eq!(p, path);
                    assert!(reason.contains("panicked"), "{reason}");
                }
                other => panic!("expected MeshUnreadable, got {other:?}"),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
        #[test]
        fn never_panics(
            which in 0usize..4,
            edits in proptest::collection::vec((any::<u16>(), any::<u8>()), 1..8),
            cut in any::<u16>(),
            decompose in any::<bool>(),
        ) {
            let (ext, mut bytes) = seeds().swap_remove(which);
            for (at, b) in edits {
                let i = at as usize % bytes.len();
                bytes[i] = b;
            }
            if cut % 4 == 0 {
                bytes.truncate(cut as usize % bytes.len());
            }
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join(format!("m.{ext}"));
            std::fs::write(&path, &bytes).unwrap();
            let mesh = ResolvedMesh {
                link: "l".into(),
                filename: "m".into(),
                path,
                collision: true,
                scale: [1.0; 3],
                origin: Isometry3::identity(),
            };
            let mode = if decompose {
                MeshColliders::ConvexDecomposition
            } else {
                MeshColliders::ConvexHull
            };
            match load_collider_shape(&mesh, mode) {
                Ok(shape) => {
                    let bb = shape.compute_local_aabb();
                    prop_assert!(bb.mins.is_finite() && bb.maxs.is_finite());
                }
                Err(Error::MeshUnreadable { .. } | Error::MeshCollider { .. }) => {}
                Err(e) => prop_assert!(false, "unexpected error {e:?}"),
            }
        }
    }
}
