//! Malformed URDF fixtures (inline strings) give the right typed errors.

use glmm_sim::{Error, RobotDescription, UrdfLoadOptions};

fn load(xml: &str) -> Result<RobotDescription, Error> {
    RobotDescription::from_urdf_str(xml, &UrdfLoadOptions::default())
}

const TWO_LINKS: &str = r#"<robot name="r">
  <link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;

#[test]
fn valid_two_link_robot_loads() {
    let d = load(TWO_LINKS).unwrap();
    assert_eq!(d.root_link(), "a");
    assert_eq!(d.chain("b", 1).unwrap().dof(), 1);
}

#[test]
fn malformed_xml_is_malformed_urdf() {
    let err = load("<robot name=\"r\"><link name=\"a\"></robot>").unwrap_err();
    assert!(matches!(err, Error::MalformedUrdf { .. }), "{err:?}");
}

#[test]
fn missing_child_link_is_named() {
    let xml = TWO_LINKS.replace("<child link=\"b\"/>", "<child link=\"nope\"/>");
    match load(&xml).unwrap_err() {
        Error::MissingLink { joint, role, link } => {
            assert_eq!(
                (joint.as_str(), role, link.as_str()),
                ("j", "child", "nope")
            );
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn missing_parent_link_is_named() {
    let xml = TWO_LINKS.replace("<parent link=\"a\"/>", "<parent link=\"ghost\"/>");
    assert!(matches!(
        load(&xml).unwrap_err(),
        Error::MissingLink { role: "parent", .. }
    ));
}

#[test]
fn floating_joint_is_unsupported() {
    let xml = TWO_LINKS.replace("type=\"revolute\"", "type=\"floating\"");
    match load(&xml).unwrap_err() {
        Error::UnsupportedJoint { joint, joint_type } => {
            assert_eq!(joint, "j");
            assert_eq!(joint_type, "floating");
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn planar_joint_is_unsupported() {
    let xml = TWO_LINKS.replace("type=\"revolute\"", "type=\"planar\"");
    assert!(matches!(
        load(&xml).unwrap_err(),
        Error::UnsupportedJoint { .. }
    ));
}

#[test]
fn wrong_dof_is_reported() {
    let d = load(TWO_LINKS).unwrap();
    match d.chain("b", 7).unwrap_err() {
        Error::WrongDof {
            expected, found, ..
        } => assert_eq!((expected, found), (7, 1)),
        e => panic!("{e:?}"),
    }
}

#[test]
fn unknown_tip_link_is_reported() {
    let d = load(TWO_LINKS).unwrap();
    assert!(matches!(
        d.chain("zzz", 1).unwrap_err(),
        Error::LinkNotFound { .. }
    ));
}

#[test]
fn two_parents_is_not_a_tree() {
    let xml = TWO_LINKS.replace(
        "</robot>",
        r#"<link name="c"/><joint name="k" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#,
    );
    assert!(matches!(load(&xml).unwrap_err(), Error::NotATree { .. }));
}

#[test]
fn a_joint_declared_twice_is_not_a_tree() {
    let xml = TWO_LINKS.replace(
        "</robot>",
        r#"<link name="c"/><joint name="j" type="fixed"><parent link="b"/><child link="c"/></joint></robot>"#,
    );
    match load(&xml).unwrap_err() {
        Error::NotATree { reason } => assert!(reason.contains("`j` declared twice"), "{reason}"),
        e => panic!("{e:?}"),
    }
}

#[test]
fn limit_lower_above_upper_is_invalid() {
    let xml = TWO_LINKS.replace("lower=\"-1\" upper=\"1\"", "lower=\"2\" upper=\"1\"");
    assert!(matches!(
        load(&xml).unwrap_err(),
        Error::InvalidUrdfValue { .. }
    ));
}

const MESH_LINK: &str = r#"<robot name="r">
  <link name="a"><collision><geometry><mesh filename="MESH"/></geometry></collision></link>
</robot>"#;

#[test]
fn missing_mesh_is_an_error_naming_link_and_path() {
    let xml = MESH_LINK.replace("MESH", "meshes/nothere.stl");
    match load(&xml).unwrap_err() {
        Error::MissingMesh { link, filename, .. } => {
            assert_eq!(link, "a");
            assert_eq!(filename, "meshes/nothere.stl");
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn unmapped_package_is_an_error() {
    let xml = MESH_LINK.replace("MESH", "package://franka/meshes/link0.stl");
    assert!(matches!(
        load(&xml).unwrap_err(),
        Error::UnmappedPackage { package, .. } if package == "franka"
    ));
}

#[test]
fn meshes_resolve_relative_to_mesh_dir_and_package_map() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/l.stl"), b"solid x\nendsolid x\n").unwrap();
    let opts = UrdfLoadOptions {
        mesh_dir: Some(dir.path().to_path_buf()),
        ..Default::default()
    };
    let d =
        RobotDescription::from_urdf_str(&MESH_LINK.replace("MESH", "meshes/l.stl"), &opts).unwrap();
    assert_eq!(d.meshes()[0].path, dir.path().join("meshes/l.stl"));

    let mut opts = UrdfLoadOptions::default();
    opts.packages.insert("pkg".into(), dir.path().to_path_buf());
    let d = RobotDescription::from_urdf_str(
        &MESH_LINK.replace("MESH", "package://pkg/meshes/l.stl"),
        &opts,
    )
    .unwrap();
    assert_eq!(d.meshes()[0].path, dir.path().join("meshes/l.stl"));

    // From a file: relative to the file's folder.
    let f = dir.path().join("r.urdf");
    std::fs::write(&f, MESH_LINK.replace("MESH", "meshes/l.stl")).unwrap();
    let d = RobotDescription::from_file(&f, &UrdfLoadOptions::default()).unwrap();
    assert!(d.meshes()[0].path.is_file());
}

#[test]
fn missing_file_is_io_error() {
    let err = RobotDescription::from_file("/nonexistent/x.urdf", &UrdfLoadOptions::default())
        .unwrap_err();
    assert!(matches!(err, Error::Io { .. }));
}

#[test]
fn bundled_panda_has_seven_dof_chain_and_no_meshes() {
    let d = RobotDescription::panda();
    assert_eq!(d.root_link(), "panda_link0");
    assert!(d.meshes().is_empty());
    let c = d.chain("panda_hand_tcp", 7).unwrap();
    assert_eq!(c.frame_names().len(), 11);
    assert!(d.chain("panda_leftfinger", 7).is_err()); // 8 moving joints on that branch
}

#[test]
fn deeply_nested_or_huge_text_is_refused_before_the_xml_parser_sees_it() {
    use glmm_sim::MAX_URDF_BYTES;
    // Regression: crates/legible-fuzz/findings/urdf/hang-deep-nesting.urdf (72 000 nested
    // `<link>`s) took 3.3 s inside urdf-rs.
    let deep = format!(
        "<robot name=\"r\">{}{}</robot>",
        "<link name=\"n\">".repeat(72_000),
        "</link>".repeat(72_000)
    );
    let t = std::time::Instant::now();
    let e = RobotDescription::from_urdf_str(&deep, &UrdfLoadOptions::default()).unwrap_err();
    assert!(t.elapsed().as_secs_f64() < 0.5, "{:?}", t.elapsed());
    assert!(e.to_string().contains("nested more than 64"), "{e}");
    let huge = format!("<robot name=\"r\">{}</robot>", " ".repeat(MAX_URDF_BYTES));
    let e = RobotDescription::from_urdf_str(&huge, &UrdfLoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("bytes"), "{e}");
    // The bundled description passes the scan.
    let _ = RobotDescription::panda();
}
