//! Loading a robot description (URDF): parsing, validation, mesh resolution.
//!
//! Staged like rapier's own loader: [`UrdfLoadOptions`] → [`RobotDescription`] (parsed and
//! checked, meshes resolved to existing files) → [`RobotDescription::chain`] (f64 kinematics)
//! and [`crate::physics::PhysicsWorld::insert_robot`] (rapier bodies; collision meshes are read
//! and become convex colliders there, see `collision_mesh.rs`).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::collision_mesh::MeshColliders;
use crate::error::{Error, Result};
use crate::kinematics::{ChainJoint, JointKind, KinematicChain, KinematicTree};

/// The bundled Franka Panda description (primitive collision geometry, no meshes).
pub const PANDA_URDF: &str = include_str!("../assets/panda.urdf");

/// What to do with the meshes of `<visual>` elements (the scenes never draw them).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum VisualMeshes {
    /// Resolve them like collision meshes: a missing file is [`Error::MissingMesh`].
    #[default]
    Check,
    /// Skip them: not resolved, not listed in [`RobotDescription::meshes`] (for a description
    /// shipped without its visual meshes, like this crate's test fixture).
    Ignore,
}

/// Options for loading a URDF.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct UrdfLoadOptions {
    /// Folder that relative mesh paths are resolved against. `None`: the URDF file's folder
    /// (or the current directory for inline strings).
    pub mesh_dir: Option<PathBuf>,
    /// `package://name/...` → folder that `name` maps to. A key may also name a folder inside
    /// a package (`example-robot-data/robots/panda_description` → a copy of just that
    /// folder); the longest key that is a whole-component prefix of the URI's path wins.
    pub packages: BTreeMap<String, PathBuf>,
    /// Whether `<visual>` meshes are resolved (default) or skipped.
    pub visual_meshes: VisualMeshes,
    /// How `<collision>` meshes become colliders (default: one convex hull each).
    pub mesh_colliders: MeshColliders,
}

/// A mesh referenced by the URDF, resolved to an existing file.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedMesh {
    /// The link that references it.
    pub link: String,
    /// The filename as written in the URDF.
    pub filename: String,
    /// The file it resolved to (exists).
    pub path: PathBuf,
    /// `true` for a `<collision>` mesh, `false` for a `<visual>` one.
    pub collision: bool,
    /// The URDF's `<mesh scale>` (1, 1, 1 when absent); checked finite and non-zero.
    pub scale: [f64; 3],
    /// The element's `<origin>`: the mesh frame in the link frame.
    pub origin: Isometry3<f64>,
}

/// A parsed and validated URDF.
#[derive(Clone, Debug)]
pub struct RobotDescription {
    pub(crate) robot: urdf_rs::Robot,
    meshes: Vec<ResolvedMesh>,
    root: String,
    origin: String,
    mesh_colliders: MeshColliders,
}

/// [`RobotDescription::origin`] of the bundled Panda.
pub const BUNDLED_ORIGIN: &str = "<bundled panda.urdf>";

fn pose_to_isometry(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

/// Largest URDF text accepted (bytes): a real robot description is a few hundred kB at most.
pub const MAX_URDF_BYTES: usize = 16 << 20;

/// Deepest element nesting accepted: URDF needs about five levels (robot → link → collision →
/// geometry → mesh). urdf-rs's parser takes time that grows about cubically with nesting depth
/// (found by the fuzz harness: 72 000 nested `<link>`s took 3.3 s), so deeper files are refused
/// before it sees them.
pub const MAX_URDF_DEPTH: usize = 64;

/// Refuses text that is too large or too deeply nested for a URDF, in one linear scan (tags are
/// counted, not validated: urdf-rs does that).
fn check_xml_shape(xml: &str, origin: &str) -> Result<()> {
    let bad = |message: String| Error::MalformedUrdf {
        origin: origin.to_string(),
        message,
    };
    if xml.len() > MAX_URDF_BYTES {
        return Err(bad(format!(
            "{} bytes, more than the {MAX_URDF_BYTES} a URDF may have",
            xml.len()
        )));
    }
    let b = xml.as_bytes();
    let (mut depth, mut deepest) = (0usize, 0usize);
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let next = b.get(i + 1).copied();
        // Comments, CDATA, declarations and processing instructions do not nest elements.
        if matches!(next, Some(b'!') | Some(b'?')) {
            i += 2;
            continue;
        }
        let close = next == Some(b'/');
        let end = b[i..].iter().position(|&c| c == b'>').map(|k| i + k);
        let self_closing = end.is_some_and(|e| e > i && b[e - 1] == b'/');
        if close {
            depth = depth.saturating_sub(1);
        } else if !self_closing {
            depth += 1;
            deepest = deepest.max(depth);
            if deepest > MAX_URDF_DEPTH {
                return Err(bad(format!(
                    "elements nested more than {MAX_URDF_DEPTH} deep (at byte {i})"
                )));
            }
        }
        i = end.map_or(b.len(), |e| e + 1);
    }
    Ok(())
}

fn check_finite(element: &str, field: &'static str, values: &[f64]) -> Result<()> {
    for &v in values {
        if !v.is_finite() {
            return Err(Error::InvalidUrdfValue {
                element: element.to_string(),
                field,
                value: v,
            });
        }
    }
    Ok(())
}

impl RobotDescription {
    /// The bundled Franka Panda (`assets/panda.urdf`).
    pub fn panda() -> Self {
        Self::parse(PANDA_URDF, &UrdfLoadOptions::default(), BUNDLED_ORIGIN)
            .unwrap_or_else(|e| unreachable!("bundled panda.urdf is valid: {e}"))
    }

    /// Reads and validates a URDF file. Relative meshes resolve against the file's folder
    /// unless `opts.mesh_dir` is set.
    pub fn from_file(path: impl AsRef<Path>, opts: &UrdfLoadOptions) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut opts = opts.clone();
        if opts.mesh_dir.is_none() {
            opts.mesh_dir = Some(path.parent().unwrap_or(Path::new(".")).to_path_buf());
        }
        Self::parse(&text, &opts, &path.display().to_string())
    }

    /// Parses and validates URDF text.
    pub fn from_urdf_str(xml: &str, opts: &UrdfLoadOptions) -> Result<Self> {
        Self::parse(xml, opts, "<string>")
    }

    fn parse(xml: &str, opts: &UrdfLoadOptions, origin: &str) -> Result<Self> {
        check_xml_shape(xml, origin)?;
        let robot = urdf_rs::read_from_string(xml).map_err(|e| Error::MalformedUrdf {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        if robot.links.is_empty() {
            return Err(Error::MalformedUrdf {
                origin: origin.to_string(),
                message: "no <link> element".into(),
            });
        }
        let mut link_names: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_names.insert(l.name.as_str(), i).is_some() {
                return Err(Error::NotATree {
                    reason: format!("link `{}` declared twice", l.name),
                });
            }
        }
        let mut joint_names: HashMap<&str, usize> = HashMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if joint_names.insert(j.name.as_str(), i).is_some() {
                return Err(Error::NotATree {
                    reason: format!("joint `{}` declared twice", j.name),
                });
            }
        }
        let mut parent_of: HashMap<&str, &str> = HashMap::new();
        for j in &robot.joints {
            for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !link_names.contains_key(link.as_str()) {
                    return Err(Error::MissingLink {
                        joint: j.name.clone(),
                        role,
                        link: link.clone(),
                    });
                }
            }
            use urdf_rs::JointType as T;
            match j.joint_type {
                T::Revolute | T::Continuous | T::Prismatic | T::Fixed => {}
                T::Floating | T::Planar | T::Spherical => {
                    return Err(Error::UnsupportedJoint {
                        joint: j.name.clone(),
                        joint_type: format!("{:?}", j.joint_type).to_lowercase(),
                    });
                }
            }
            check_finite(&j.name, "origin", &j.origin.xyz.0)?;
            check_finite(&j.name, "origin rpy", &j.origin.rpy.0)?;
            check_finite(&j.name, "axis", &j.axis.xyz.0)?;
            if matches!(j.joint_type, T::Revolute | T::Prismatic) {
                check_finite(&j.name, "limit", &[j.limit.lower, j.limit.upper])?;
                if j.limit.lower > j.limit.upper {
                    return Err(Error::InvalidUrdfValue {
                        element: j.name.clone(),
                        field: "limit lower (> upper)",
                        value: j.limit.lower,
                    });
                }
            }
            if j.joint_type != T::Fixed && Vector3::from(j.axis.xyz.0).norm() < 1e-9 {
                return Err(Error::InvalidUrdfValue {
                    element: j.name.clone(),
                    field: "axis norm",
                    value: 0.0,
                });
            }
            if let Some(prev) = parent_of.insert(j.child.link.as_str(), j.parent.link.as_str()) {
                return Err(Error::NotATree {
                    reason: format!(
                        "link `{}` has two parents (`{}` and `{}`)",
                        j.child.link, prev, j.parent.link
                    ),
                });
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_of.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(Error::NotATree {
                reason: format!("expected exactly one root link, found {roots:?}"),
            });
        }
        // Cycle check: walking up from every link must reach the root.
        for l in &robot.links {
            let mut cur = l.name.as_str();
            let mut n = 0;
            while let Some(p) = parent_of.get(cur) {
                cur = p;
                n += 1;
                if n > robot.links.len() {
                    return Err(Error::NotATree {
                        reason: format!("cycle through link `{}`", l.name),
                    });
                }
            }
        }
        let root = roots[0].to_string();
        let mut meshes = Vec::new();
        for l in &robot.links {
            let collisions = l.collision.iter().map(|c| (&c.geometry, &c.origin, true));
            let visuals = l
                .visual
                .iter()
                .filter(|_| opts.visual_meshes == VisualMeshes::Check)
                .map(|v| (&v.geometry, &v.origin, false));
            for (g, at, collision) in collisions.chain(visuals) {
                if collision {
                    check_finite(&l.name, "collision origin", &at.xyz.0)?;
                    check_finite(&l.name, "collision origin rpy", &at.rpy.0)?;
                    check_geometry(&l.name, g)?;
                }
                if let urdf_rs::Geometry::Mesh { filename, scale } = g {
                    let scale = scale.map(|s| s.0).unwrap_or([1.0; 3]);
                    for &v in &scale {
                        if !v.is_finite() || v == 0.0 {
                            return Err(Error::InvalidUrdfValue {
                                element: l.name.clone(),
                                field: "mesh scale",
                                value: v,
                            });
                        }
                    }
                    let path = resolve_mesh(&l.name, filename, opts)?;
                    meshes.push(ResolvedMesh {
                        link: l.name.clone(),
                        filename: filename.clone(),
                        path,
                        collision,
                        scale,
                        origin: pose_to_isometry(at),
                    });
                }
            }
        }
        Ok(Self {
            robot,
            meshes,
            root,
            origin: origin.to_string(),
            mesh_colliders: opts.mesh_colliders,
        })
    }

    /// The robot's name attribute.
    pub fn name(&self) -> &str {
        &self.robot.name
    }

    /// The root link (the one no joint has as child).
    pub fn root_link(&self) -> &str {
        &self.root
    }

    /// All link names, in file order.
    pub fn link_names(&self) -> Vec<&str> {
        self.robot.links.iter().map(|l| l.name.as_str()).collect()
    }

    /// All meshes the URDF references, resolved to existing files (visual ones only with
    /// [`VisualMeshes::Check`]).
    pub fn meshes(&self) -> &[ResolvedMesh] {
        &self.meshes
    }

    /// Where the description came from: the file path, `<string>` for inline text, or
    /// [`BUNDLED_ORIGIN`].
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// How its collision meshes become colliders ([`UrdfLoadOptions::mesh_colliders`]).
    pub fn mesh_colliders(&self) -> MeshColliders {
        self.mesh_colliders
    }

    /// Whether a link named `name` exists.
    pub fn has_link(&self, name: &str) -> bool {
        self.robot.links.iter().any(|l| l.name == name)
    }

    /// The joint named `name`: its type (lower case, as in the URDF), parent and child link.
    pub fn joint_info(&self, name: &str) -> Option<(String, &str, &str)> {
        self.robot.joints.iter().find(|j| j.name == name).map(|j| {
            (
                format!("{:?}", j.joint_type).to_lowercase(),
                j.parent.link.as_str(),
                j.child.link.as_str(),
            )
        })
    }

    /// The serial chain from the root link to `tip`, checked to have `expected_dof` moving
    /// joints (revolute, continuous or prismatic).
    pub fn chain(&self, tip: &str, expected_dof: usize) -> Result<KinematicChain> {
        self.chain_between(&self.root, tip, expected_dof)
    }

    /// The serial chain from link `base` down to link `tip`, checked to have `expected_dof`
    /// moving joints. Poses are in the `base` frame. `base` must be an ancestor of `tip` (or
    /// `tip` itself); otherwise [`Error::NotATree`] names both.
    pub fn chain_between(
        &self,
        base: &str,
        tip: &str,
        expected_dof: usize,
    ) -> Result<KinematicChain> {
        for link in [base, tip] {
            if !self.has_link(link) {
                return Err(Error::LinkNotFound {
                    link: link.to_string(),
                });
            }
        }
        let mut rev = Vec::new();
        let mut cur = tip.to_string();
        while cur != base {
            let Some(j) = self.robot.joints.iter().find(|j| j.child.link == cur) else {
                return Err(Error::NotATree {
                    reason: format!("link `{base}` is not an ancestor of `{tip}`"),
                });
            };
            rev.push(j);
            cur = j.parent.link.clone();
        }
        rev.reverse();
        let joints: Vec<ChainJoint> = rev.iter().map(|j| chain_joint(j)).collect();
        let found = joints.iter().filter(|j| j.kind != JointKind::Fixed).count();
        if found != expected_dof {
            return Err(Error::WrongDof {
                root: base.to_string(),
                tip: tip.to_string(),
                expected: expected_dof,
                found,
            });
        }
        Ok(KinematicChain::new(base.to_string(), joints))
    }
}

fn chain_joint(j: &urdf_rs::Joint) -> ChainJoint {
    use urdf_rs::JointType as T;
    let kind = match j.joint_type {
        T::Revolute => JointKind::Revolute,
        T::Continuous => JointKind::Continuous,
        T::Prismatic => JointKind::Prismatic,
        _ => JointKind::Fixed,
    };
    let (lower, upper) = match kind {
        JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (j.limit.lower, j.limit.upper),
    };
    ChainJoint {
        name: j.name.clone(),
        child: j.child.link.clone(),
        kind,
        origin: pose_to_isometry(&j.origin),
        axis: Unit::new_normalize(if kind == JointKind::Fixed {
            Vector3::z()
        } else {
            Vector3::from(j.axis.xyz.0)
        }),
        lower,
        upper,
        velocity: j.limit.velocity,
    }
}

impl RobotDescription {
    /// FK of the whole tree; moving joints take coordinates in URDF file order.
    pub fn tree(&self) -> KinematicTree {
        let mut dof_names = Vec::new();
        let mut coord_of: HashMap<&str, usize> = HashMap::new();
        for j in &self.robot.joints {
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                coord_of.insert(j.child.link.as_str(), dof_names.len());
                dof_names.push(j.name.clone());
            }
        }
        // Breadth-first from the root so parents come first.
        let mut names = vec![self.root.clone()];
        let mut parent = vec![None];
        let mut joint = vec![None];
        let mut coord = vec![None];
        let mut k = 0;
        while k < names.len() {
            let here = names[k].clone();
            for j in self.robot.joints.iter().filter(|j| j.parent.link == here) {
                names.push(j.child.link.clone());
                parent.push(Some(k));
                joint.push(Some(chain_joint(j)));
                coord.push(coord_of.get(j.child.link.as_str()).copied());
            }
            k += 1;
        }
        KinematicTree::new(names, parent, joint, coord, dof_names)
    }
}

/// Checks the numbers of a collision geometry (finite, non-negative sizes).
fn check_geometry(link: &str, g: &urdf_rs::Geometry) -> Result<()> {
    use urdf_rs::Geometry as G;
    let (field, values): (&'static str, Vec<f64>) = match g {
        G::Box { size } => ("box size", size.0.to_vec()),
        G::Cylinder { radius, length } => ("cylinder radius/length", vec![*radius, *length]),
        G::Capsule { radius, length } => ("capsule radius/length", vec![*radius, *length]),
        G::Sphere { radius } => ("sphere radius", vec![*radius]),
        G::Mesh { .. } => return Ok(()),
    };
    for v in values {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::InvalidUrdfValue {
                element: link.to_string(),
                field,
                value: v,
            });
        }
    }
    Ok(())
}

/// The folder a `package://` URI's path (`name/inner/...`) lives in: the longest key of
/// `packages` that is a whole-component prefix of it, joined with the rest.
fn resolve_package(rest: &str, packages: &BTreeMap<String, PathBuf>) -> Option<PathBuf> {
    packages
        .iter()
        .filter_map(|(key, dir)| {
            let key = key.trim_end_matches('/');
            let tail = rest.strip_prefix(key)?;
            let tail = if tail.is_empty() {
                tail
            } else {
                tail.strip_prefix('/')?
            };
            Some((key.len(), dir.join(tail)))
        })
        .max_by_key(|(n, _)| *n)
        .map(|(_, p)| p)
}

/// Resolves a URDF mesh filename to an existing path.
fn resolve_mesh(link: &str, filename: &str, opts: &UrdfLoadOptions) -> Result<PathBuf> {
    let path = if let Some(rest) = filename.strip_prefix("package://") {
        let Some(p) = resolve_package(rest, &opts.packages) else {
            let package = rest.split_once('/').map_or(rest, |(p, _)| p);
            return Err(Error::UnmappedPackage {
                link: link.to_string(),
                filename: filename.to_string(),
                package: package.to_string(),
            });
        };
        p
    } else {
        let f = filename.strip_prefix("file://").unwrap_or(filename);
        let p = Path::new(f);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            opts.mesh_dir
                .clone()
                .unwrap_or_else(|| PathBuf::from("."))
                .join(p)
        }
    };
    if !path.is_file() {
        return Err(Error::MissingMesh {
            link: link.to_string(),
            filename: filename.to_string(),
            resolved: path,
        });
    }
    Ok(path)
}
