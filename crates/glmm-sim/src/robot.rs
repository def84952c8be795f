//! Which robot a scene runs, and the links and joints the tasks need from it.
//!
//! A [`RobotConfig`] names a robot description ([`RobotSource`]: the bundled Panda, or a URDF
//! file with its [`UrdfLoadOptions`]) and the parts the tasks use: the arm's base and TCP links
//! (a 7-DOF serial chain between them), the hand link (the frame a grasped cube is held in),
//! and the two finger links with their prismatic joints. [`Robot::load_arm`] (button scene) and
//! [`Robot::load`] (two-block task) check all of it and name what is missing or wrong.
//!
//! The defaults are the Panda's names, so `RobotConfig::default()` is the bundled Panda and any
//! Franka description that keeps Franka's link names (franka_description, example-robot-data)
//! needs only `description` changed.

use std::path::PathBuf;
use std::sync::OnceLock;

use nalgebra::{Isometry3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::kinematics::{JointKind, KinematicChain, KinematicTree};
use crate::robot_description::{BUNDLED_ORIGIN, RobotDescription, UrdfLoadOptions};

/// Number of arm joints the tasks drive (the Panda's 7).
pub const ARM_DOF: usize = 7;

/// Where the robot description comes from.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RobotSource {
    /// The bundled Panda (`assets/panda.urdf`, primitive collision geometry).
    #[default]
    Bundled,
    /// A URDF file; relative meshes resolve against its folder unless `options.mesh_dir` says
    /// otherwise, `package://` URIs through `options.packages`.
    Urdf {
        /// The `.urdf` file (a relative path is relative to the process's working directory).
        path: PathBuf,
        /// Mesh folder, package map, visual-mesh policy, mesh → collider conversion.
        #[serde(default)]
        options: UrdfLoadOptions,
    },
}

/// A robot description and the names of the parts the tasks use. `Default` = the bundled
/// Panda with Franka's link and joint names.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// The description.
    pub description: RobotSource,
    /// The arm's base link: the frame the scene places (`robot_base`), and the chain's start.
    /// Only fixed joints may lie between the URDF's root and it.
    pub base_link: String,
    /// The TCP link (fingertip centre): the controlled point, end of the 7-DOF chain.
    pub tcp_link: String,
    /// The hand link on that chain: a grasped cube is held fixed in its frame, and the grasp
    /// rule measures pad heights along its z axis.
    pub hand_link: String,
    /// The left and right finger links (children of `finger_joints`).
    pub finger_links: [String; 2],
    /// The two prismatic finger joints; both get the same opening (a `<mimic>` is not needed).
    pub finger_joints: [String; 2],
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            description: RobotSource::Bundled,
            base_link: "panda_link0".into(),
            tcp_link: "panda_hand_tcp".into(),
            hand_link: "panda_hand".into(),
            finger_links: ["panda_leftfinger".into(), "panda_rightfinger".into()],
            finger_joints: ["panda_finger_joint1".into(), "panda_finger_joint2".into()],
        }
    }
}

impl RobotConfig {
    /// A URDF file with Franka's link and joint names (the other fields at their defaults).
    pub fn urdf(path: impl Into<PathBuf>, options: UrdfLoadOptions) -> Self {
        Self {
            description: RobotSource::Urdf {
                path: path.into(),
                options,
            },
            ..Default::default()
        }
    }

    /// `true` for [`RobotConfig::default`] (the configs skip serialising it then, so the JSON
    /// of a default config is what it was before robots were configurable).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the fields that can be checked without reading the URDF (non-empty names and
    /// path); [`Robot::load`] checks the rest.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: &str| {
            Err(Error::InvalidConfig {
                field,
                reason: reason.to_string(),
            })
        };
        if let RobotSource::Urdf { path, .. } = &self.description
            && path.as_os_str().is_empty()
        {
            return bad("robot.description", "the URDF path is empty");
        }
        for (field, name) in [
            ("robot.base_link", &self.base_link),
            ("robot.tcp_link", &self.tcp_link),
            ("robot.hand_link", &self.hand_link),
            ("robot.finger_links", &self.finger_links[0]),
            ("robot.finger_links", &self.finger_links[1]),
            ("robot.finger_joints", &self.finger_joints[0]),
            ("robot.finger_joints", &self.finger_joints[1]),
        ] {
            if name.is_empty() {
                return bad(field, "empty name");
            }
        }
        Ok(())
    }

    /// Reads (or, for the bundled Panda, reuses) the description.
    pub fn description(&self) -> Result<RobotDescription> {
        match &self.description {
            RobotSource::Bundled => Ok(bundled().clone()),
            RobotSource::Urdf { path, options } => RobotDescription::from_file(path, options),
        }
    }
}

fn bundled() -> &'static RobotDescription {
    static DESC: OnceLock<RobotDescription> = OnceLock::new();
    DESC.get_or_init(RobotDescription::panda)
}

/// The parallel gripper of a loaded [`Robot`].
#[derive(Clone, Debug, PartialEq)]
pub struct Gripper {
    /// Tree coordinates of the left and right finger joints.
    pub coords: [usize; 2],
    /// Tree link indices of the left and right finger links.
    pub links: [usize; 2],
    /// Opening range per finger `[lo, hi]` (m): the intersection of the two joints' limits.
    pub range: [f64; 2],
    /// Each finger joint's axis (opening direction) in its finger link's frame.
    pub axes: [Unit<Vector3<f64>>; 2],
}

/// A robot description checked against a [`RobotConfig`]: the 7-DOF arm chain, the whole-tree
/// kinematics and where the arm and finger coordinates sit in it.
#[derive(Clone, Debug)]
pub struct Robot {
    desc: RobotDescription,
    chain: KinematicChain,
    tree: KinematicTree,
    root_to_base: Option<Isometry3<f64>>,
    arm_coords: [usize; ARM_DOF],
    lower: [f64; ARM_DOF],
    upper: [f64; ARM_DOF],
    velocity: [f64; ARM_DOF],
    hand_frame: usize,
    hand_link: usize,
    gripper: Option<Gripper>,
}

impl Robot {
    /// The arm only (base, TCP, hand): what the button scene needs.
    pub fn load_arm(cfg: &RobotConfig) -> Result<Self> {
        cfg.validate()?;
        Self::from_description(cfg.description()?, cfg, false)
    }

    /// Arm and gripper: what the two-block task needs.
    pub fn load(cfg: &RobotConfig) -> Result<Self> {
        cfg.validate()?;
        Self::from_description(cfg.description()?, cfg, true)
    }

    /// Checks `desc` against `cfg`'s names (see [`Self::load`]); `gripper` also checks the
    /// finger links and joints.
    pub fn from_description(
        desc: RobotDescription,
        cfg: &RobotConfig,
        gripper: bool,
    ) -> Result<Self> {
        let urdf = desc.origin().to_string();
        let not_found =
            |field: &'static str, kind: &'static str, name: &str| Error::RobotPartNotFound {
                field,
                kind,
                name: name.to_string(),
                urdf: urdf.clone(),
            };
        for (field, link) in [
            ("base_link", &cfg.base_link),
            ("tcp_link", &cfg.tcp_link),
            ("hand_link", &cfg.hand_link),
        ] {
            if !desc.has_link(link) {
                return Err(not_found(field, "link", link));
            }
        }
        let chain = desc
            .chain_between(&cfg.base_link, &cfg.tcp_link, ARM_DOF)
            .map_err(|e| match e {
                Error::NotATree { .. } => Error::RobotStructure {
                    field: "base_link",
                    expected: format!("an ancestor of tcp_link `{}`", cfg.tcp_link),
                    found: format!("`{}` is not", cfg.base_link),
                },
                e => e,
            })?;
        let root_to_base = if desc.root_link() == cfg.base_link {
            None
        } else {
            let lead = desc
                .chain_between(desc.root_link(), &cfg.base_link, 0)
                .map_err(|e| match e {
                    Error::WrongDof { found, .. } => Error::RobotStructure {
                        field: "base_link",
                        expected: format!(
                            "only fixed joints between the root link `{}` and the base",
                            desc.root_link()
                        ),
                        found: format!("{found} moving joints"),
                    },
                    e => e,
                })?;
            Some(lead.tip_pose(&[]))
        };
        let frames = chain.frame_names();
        let hand_frame = frames
            .iter()
            .position(|f| *f == cfg.hand_link)
            .ok_or_else(|| Error::RobotStructure {
                field: "hand_link",
                expected: format!(
                    "a link on the chain `{}` → `{}`",
                    cfg.base_link, cfg.tcp_link
                ),
                found: format!("`{}` is not on it", cfg.hand_link),
            })?;
        let tree = desc.tree();
        let coord_of = |joint: &str| tree.dof_names().iter().position(|n| n == joint);
        let mut arm_coords = [0; ARM_DOF];
        let mut lower = [0.0; ARM_DOF];
        let mut upper = [0.0; ARM_DOF];
        let mut velocity = [0.0; ARM_DOF];
        let moving = chain.joints().iter().filter(|j| j.kind != JointKind::Fixed);
        for (i, j) in moving.enumerate() {
            arm_coords[i] = coord_of(&j.name)
                .unwrap_or_else(|| unreachable!("a moving chain joint is a tree coordinate"));
            lower[i] = j.lower;
            upper[i] = j.upper;
            velocity[i] = j.velocity;
            if !(j.velocity.is_finite() && j.velocity > 0.0) {
                return Err(Error::RobotStructure {
                    field: "description",
                    expected: "a finite velocity limit > 0 on every arm joint".into(),
                    found: format!("joint `{}` velocity = {}", j.name, j.velocity),
                });
            }
        }
        let hand_link = tree
            .link_index(&cfg.hand_link)
            .unwrap_or_else(|| unreachable!("checked above"));
        let gripper = if gripper {
            Some(Self::check_gripper(&desc, &tree, cfg, &not_found)?)
        } else {
            None
        };
        Ok(Self {
            desc,
            chain,
            tree,
            root_to_base,
            arm_coords,
            lower,
            upper,
            velocity,
            hand_frame,
            hand_link,
            gripper,
        })
    }

    fn check_gripper(
        desc: &RobotDescription,
        tree: &KinematicTree,
        cfg: &RobotConfig,
        not_found: &dyn Fn(&'static str, &'static str, &str) -> Error,
    ) -> Result<Gripper> {
        if cfg.finger_joints[0] == cfg.finger_joints[1]
            || cfg.finger_links[0] == cfg.finger_links[1]
        {
            return Err(Error::RobotStructure {
                field: "finger_joints",
                expected: "two different finger joints and links".into(),
                found: format!("{:?} / {:?}", cfg.finger_joints, cfg.finger_links),
            });
        }
        let mut coords = [0; 2];
        let mut links = [0; 2];
        let mut range = [f64::NEG_INFINITY, f64::INFINITY];
        let mut axes = [Vector3::y_axis(); 2];
        for k in 0..2 {
            let (joint, link) = (&cfg.finger_joints[k], &cfg.finger_links[k]);
            if !desc.has_link(link) {
                return Err(not_found("finger_links", "link", link));
            }
            let Some((kind, _parent, child)) = desc.joint_info(joint) else {
                return Err(not_found("finger_joints", "joint", joint));
            };
            if kind != "prismatic" {
                return Err(Error::RobotStructure {
                    field: "finger_joints",
                    expected: format!("joint `{joint}` prismatic"),
                    found: kind,
                });
            }
            if child != link.as_str() {
                return Err(Error::RobotStructure {
                    field: "finger_joints",
                    expected: format!("joint `{joint}` moving finger link `{link}`"),
                    found: format!("its child is `{child}`"),
                });
            }
            let li = tree
                .link_index(link)
                .unwrap_or_else(|| unreachable!("link checked above"));
            let j = tree
                .joint(li)
                .unwrap_or_else(|| unreachable!("a joint's child has a joint"));
            coords[k] = tree
                .dof_names()
                .iter()
                .position(|n| n == joint)
                .unwrap_or_else(|| unreachable!("a prismatic joint is a tree coordinate"));
            links[k] = li;
            axes[k] = j.axis;
            range[0] = range[0].max(j.lower);
            range[1] = range[1].min(j.upper);
        }
        if !(range[0].is_finite() && range[1].is_finite() && range[0] < range[1]) {
            return Err(Error::RobotStructure {
                field: "finger_joints",
                expected: "finite, overlapping limits lower < upper".into(),
                found: format!("common range [{}, {}]", range[0], range[1]),
            });
        }
        Ok(Gripper {
            coords,
            links,
            range,
            axes,
        })
    }

    /// The description.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// `true` for the bundled Panda.
    pub fn is_bundled(&self) -> bool {
        self.desc.origin() == BUNDLED_ORIGIN
    }

    /// The 7-DOF chain base → TCP (poses in the base frame).
    pub fn chain(&self) -> &KinematicChain {
        &self.chain
    }

    /// Kinematics of every link (poses in the URDF root frame).
    pub fn tree(&self) -> &KinematicTree {
        &self.tree
    }

    /// The base link's pose in the root frame, `None` when the base is the root.
    pub fn root_to_base(&self) -> Option<Isometry3<f64>> {
        self.root_to_base
    }

    /// The world pose of the URDF root for a base link placed at `base` (world).
    pub fn root_pose(&self, base: &Isometry3<f64>) -> Isometry3<f64> {
        match &self.root_to_base {
            None => *base,
            Some(rb) => base * rb.inverse(),
        }
    }

    /// Lower joint limits of the arm (rad).
    pub fn lower_limits(&self) -> &[f64; ARM_DOF] {
        &self.lower
    }

    /// Upper joint limits of the arm (rad).
    pub fn upper_limits(&self) -> &[f64; ARM_DOF] {
        &self.upper
    }

    /// Velocity limits of the arm (rad/s, from the URDF).
    pub fn velocity_limits(&self) -> &[f64; ARM_DOF] {
        &self.velocity
    }

    /// `true` if `q` lies within the arm's limits (inclusive).
    pub fn within_limits(&self, q: &[f64; ARM_DOF]) -> bool {
        (0..ARM_DOF).all(|i| q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }

    /// Index of the hand link in [`KinematicChain::frame_names`].
    pub fn hand_frame(&self) -> usize {
        self.hand_frame
    }

    /// Index of the hand link in [`KinematicTree::link_names`].
    pub fn hand_link(&self) -> usize {
        self.hand_link
    }

    /// The gripper ([`Self::load`] only).
    pub fn gripper(&self) -> Option<&Gripper> {
        self.gripper.as_ref()
    }

    /// Writes the tree coordinates for arm joints `q` and finger opening `finger` into `out`
    /// ([`KinematicTree::dof`] entries); other moving joints of the tree stay at 0.
    pub fn tree_coords(&self, q: &[f64; ARM_DOF], finger: f64, out: &mut [f64]) {
        out.fill(0.0);
        for (i, &c) in self.arm_coords.iter().enumerate() {
            out[c] = q[i];
        }
        if let Some(g) = &self.gripper {
            out[g.coords[0]] = finger;
            out[g.coords[1]] = finger;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{FINGER_MAX, Q_MAX, Q_MIN, VELOCITY_LIMITS, panda_chain};

    #[test]
    fn bundled_robot_matches_the_panda_constants_bit_for_bit() {
        let r = Robot::load(&RobotConfig::default()).unwrap();
        assert!(r.is_bundled());
        assert_eq!(r.chain(), panda_chain());
        assert_eq!(r.root_to_base(), None);
        assert_eq!(r.lower_limits().map(f64::to_bits), Q_MIN.map(f64::to_bits));
        assert_eq!(r.upper_limits().map(f64::to_bits), Q_MAX.map(f64::to_bits));
        assert_eq!(
            r.velocity_limits().map(f64::to_bits),
            VELOCITY_LIMITS.map(f64::to_bits)
        );
        let g = r.gripper().unwrap();
        assert_eq!(g.range, [0.0, FINGER_MAX]);
        assert_eq!(g.coords, [7, 8]);
        let mut c = [9.0; 9];
        r.tree_coords(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0], 0.5, &mut c);
        assert_eq!(c, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 0.5, 0.5]);
        assert_eq!(r.chain().frame_names()[r.hand_frame()], "panda_hand");
    }

    #[test]
    fn default_config_is_default_and_serialises_compactly() {
        let c = RobotConfig::default();
        assert!(c.is_default());
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains("\"description\":\"bundled\""), "{json}");
        let back: RobotConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back, c);
        let u = RobotConfig::urdf("x.urdf", UrdfLoadOptions::default());
        let back: RobotConfig = serde_json::from_str(&serde_json::to_string(&u).unwrap()).unwrap();
        assert_eq!(back, u);
        assert!(serde_json::from_str::<RobotConfig>(r#"{"tip":"x"}"#).is_err());
    }

    #[test]
    fn validate_names_empty_fields() {
        let c = RobotConfig {
            tcp_link: String::new(),
            ..Default::default()
        };
        assert!(matches!(
            c.validate(),
            Err(Error::InvalidConfig {
                field: "robot.tcp_link",
                ..
            })
        ));
    }
}
