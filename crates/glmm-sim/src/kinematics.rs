//! Forward kinematics of a serial chain parsed from a URDF, in f64, and the Panda's constants.

use std::sync::OnceLock;

use nalgebra::{
    Dim, Isometry3, Matrix, StorageMut, Translation3, U6, Unit, UnitQuaternion, Vector3,
};

use crate::robot_description::RobotDescription;

/// Number of arm joints of the Panda.
pub const PANDA_DOF: usize = 7;

/// Lower joint limits of the Panda (rad).
pub const Q_MIN: [f64; 7] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint limits of the Panda (rad).
pub const Q_MAX: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Joint velocity limits of the Panda (rad/s).
pub const VELOCITY_LIMITS: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// Maximum opening of one finger (m).
pub const FINGER_MAX: f64 = 0.04;
/// Finger speed (m/s).
pub const FINGER_SPEED: f64 = 0.2;
/// Distance of the TCP (fingertip centre) beyond the hand origin along its z (m).
pub const TCP_OFFSET: f64 = 0.1034;

/// Franka's "ready" pose (move-to-start).
pub const READY_POSE: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// robosuite's initial Panda pose `[0, π/16, 0, −π/2−π/3, 0, π−0.2, π/4]`.
pub const ROBOSUITE_INIT_POSE: [f64; 7] = [
    0.0,
    std::f64::consts::PI / 16.0,
    0.0,
    -std::f64::consts::FRAC_PI_2 - std::f64::consts::FRAC_PI_3,
    0.0,
    std::f64::consts::PI - 0.2,
    std::f64::consts::FRAC_PI_4,
];

/// Names of the frames returned by [`fk_links`], in order.
pub const PANDA_FRAMES: [&str; 11] = [
    "panda_link0",
    "panda_link1",
    "panda_link2",
    "panda_link3",
    "panda_link4",
    "panda_link5",
    "panda_link6",
    "panda_link7",
    "panda_link8",
    "panda_hand",
    "panda_hand_tcp",
];

/// Index of `panda_hand` in [`PANDA_FRAMES`].
pub const HAND_FRAME: usize = 9;
/// Index of the TCP in [`PANDA_FRAMES`].
pub const TCP_FRAME: usize = 10;

/// Type of a joint in a [`KinematicChain`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, limited.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// No motion.
    Fixed,
}

/// One URDF joint of a chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainJoint {
    /// Joint name.
    pub name: String,
    /// Child link name (the frame this joint places).
    pub child: String,
    /// Kind.
    pub kind: JointKind,
    /// Joint origin in the parent link frame.
    pub origin: Isometry3<f64>,
    /// Axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower limit (rad or m).
    pub lower: f64,
    /// Upper limit.
    pub upper: f64,
    /// Velocity limit from the URDF (0 if absent).
    pub velocity: f64,
}

/// A serial chain root → tip with its moving joints, in f64.
#[derive(Clone, Debug, PartialEq)]
pub struct KinematicChain {
    root: String,
    joints: Vec<ChainJoint>,
    moving: Vec<usize>,
}

impl KinematicChain {
    pub(crate) fn new(root: String, joints: Vec<ChainJoint>) -> Self {
        let moving = joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.kind != JointKind::Fixed)
            .map(|(i, _)| i)
            .collect();
        Self {
            root,
            joints,
            moving,
        }
    }

    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.moving.len()
    }

    /// All joints root → tip (fixed ones included).
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    /// Frame names: the root link, then every joint's child link.
    pub fn frame_names(&self) -> Vec<&str> {
        std::iter::once(self.root.as_str())
            .chain(self.joints.iter().map(|j| j.child.as_str()))
            .collect()
    }

    /// Lower limits of the moving joints.
    pub fn lower_limits(&self) -> Vec<f64> {
        self.moving.iter().map(|&i| self.joints[i].lower).collect()
    }

    /// Upper limits of the moving joints.
    pub fn upper_limits(&self) -> Vec<f64> {
        self.moving.iter().map(|&i| self.joints[i].upper).collect()
    }

    /// Velocity limits of the moving joints, as written in the URDF.
    pub fn velocity_limits(&self) -> Vec<f64> {
        self.moving
            .iter()
            .map(|&i| self.joints[i].velocity)
            .collect()
    }

    pub(crate) fn motion(j: &ChainJoint, q: f64) -> Isometry3<f64> {
        match j.kind {
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&j.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(j.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed => Isometry3::identity(),
        }
    }

    /// Poses of every frame ([`Self::frame_names`]) in the root frame, written into `out`
    /// (length `joints().len() + 1`). `q` has [`Self::dof`] entries. Panics on wrong lengths
    /// (internal use; the public wrappers check).
    pub fn fk_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        assert_eq!(q.len(), self.dof());
        assert_eq!(out.len(), self.joints.len() + 1);
        let mut t = Isometry3::identity();
        out[0] = t;
        let mut k = 0;
        for (i, j) in self.joints.iter().enumerate() {
            t *= j.origin;
            if j.kind != JointKind::Fixed {
                t *= Self::motion(j, q[k]);
                k += 1;
            }
            out[i + 1] = t;
        }
    }

    /// Poses of every frame in the root frame.
    pub fn fk(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut out = vec![Isometry3::identity(); self.joints.len() + 1];
        self.fk_into(q, &mut out);
        out
    }

    /// Pose of the tip (last frame).
    pub fn tip_pose(&self, q: &[f64]) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        let mut k = 0;
        for j in &self.joints {
            t *= j.origin;
            if j.kind != JointKind::Fixed {
                t *= Self::motion(j, q[k]);
                k += 1;
            }
        }
        t
    }

    /// Tip pose and the 6×dof geometric Jacobian (rows: linear velocity, angular velocity)
    /// of the tip in the root frame.
    pub fn tip_jacobian<C: Dim, S: StorageMut<f64, U6, C>>(
        &self,
        q: &[f64],
        jac: &mut Matrix<f64, U6, C, S>,
    ) -> Isometry3<f64> {
        let n = self.dof();
        assert_eq!(jac.ncols(), n);
        // Axis positions and directions (world) of each moving joint.
        let mut t = Isometry3::identity();
        let mut k = 0;
        let mut axes = [(Vector3::zeros(), Vector3::zeros(), false); 16];
        let mut big: Vec<(Vector3<f64>, Vector3<f64>, bool)> = Vec::new();
        for j in &self.joints {
            t *= j.origin;
            if j.kind != JointKind::Fixed {
                let a = t.rotation * j.axis.into_inner();
                let entry = (t.translation.vector, a, j.kind == JointKind::Prismatic);
                if k < 16 {
                    axes[k] = entry;
                } else {
                    big.push(entry);
                }
                t *= Self::motion(j, q[k]);
                k += 1;
            }
        }
        let p = t.translation.vector;
        for c in 0..n {
            let (o, a, prismatic) = if c < 16 { axes[c] } else { big[c - 16] };
            if prismatic {
                jac.fixed_view_mut::<3, 1>(0, c).copy_from(&a);
                jac.fixed_view_mut::<3, 1>(3, c).fill(0.0);
            } else {
                jac.fixed_view_mut::<3, 1>(0, c)
                    .copy_from(&a.cross(&(p - o)));
                jac.fixed_view_mut::<3, 1>(3, c).copy_from(&a);
            }
        }
        t
    }
}

/// The bundled Panda's chain `panda_link0 → panda_hand_tcp` (7 DOF), parsed once.
pub fn panda_chain() -> &'static KinematicChain {
    static CHAIN: OnceLock<KinematicChain> = OnceLock::new();
    CHAIN.get_or_init(|| {
        RobotDescription::panda()
            .chain("panda_hand_tcp", PANDA_DOF)
            .unwrap_or_else(|e| unreachable!("bundled panda.urdf has a 7-DOF chain: {e}"))
    })
}

/// Poses (robot base frame) of the Panda's 11 frames [`PANDA_FRAMES`] at `q`.
pub fn fk_links(q: &[f64; 7]) -> Vec<Isometry3<f64>> {
    panda_chain().fk(q)
}

/// Pose of the Panda's TCP (fingertip centre) in the robot base frame.
pub fn tcp_pose(q: &[f64; 7]) -> Isometry3<f64> {
    panda_chain().tip_pose(q)
}

/// Position of the Panda's TCP in the robot base frame.
pub fn tcp_position(q: &[f64; 7]) -> Vector3<f64> {
    tcp_pose(q).translation.vector
}

/// `true` if every joint of `q` lies within the Panda's limits (inclusive).
pub fn within_limits(q: &[f64; 7]) -> bool {
    q.iter()
        .zip(Q_MIN.iter().zip(Q_MAX.iter()))
        .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
}

/// Forward kinematics of a whole URDF tree (every link), in f64.
///
/// Moving joints (revolute, continuous, prismatic) take their coordinates in URDF file order;
/// mimic tags are ignored (each moving joint has its own coordinate).
#[derive(Clone, Debug, PartialEq)]
pub struct KinematicTree {
    /// Link names, parents before children.
    names: Vec<String>,
    /// Per link (same order): parent index, joint origin, axis, kind, coordinate index.
    parent: Vec<Option<usize>>,
    joint: Vec<Option<ChainJoint>>,
    coord: Vec<Option<usize>>,
    dof: usize,
    dof_names: Vec<String>,
}

impl KinematicTree {
    pub(crate) fn new(
        names: Vec<String>,
        parent: Vec<Option<usize>>,
        joint: Vec<Option<ChainJoint>>,
        coord: Vec<Option<usize>>,
        dof_names: Vec<String>,
    ) -> Self {
        let dof = dof_names.len();
        Self {
            names,
            parent,
            joint,
            coord,
            dof,
            dof_names,
        }
    }

    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Names of the moving joints, in coordinate order.
    pub fn dof_names(&self) -> &[String] {
        &self.dof_names
    }

    /// Link names in the order of [`Self::fk_into`]'s output.
    pub fn link_names(&self) -> &[String] {
        &self.names
    }

    /// Index of link `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The joint that places link `link` (by index) in its parent; `None` for the root.
    pub fn joint(&self, link: usize) -> Option<&ChainJoint> {
        self.joint.get(link).and_then(|j| j.as_ref())
    }

    /// Poses of every link in the root frame for coordinates `q` ([`Self::dof`] entries),
    /// written into `out` ([`Self::link_names`] entries). Panics on wrong lengths.
    pub fn fk_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        assert_eq!(q.len(), self.dof);
        assert_eq!(out.len(), self.names.len());
        for i in 0..self.names.len() {
            out[i] = match (self.parent[i], &self.joint[i]) {
                (Some(p), Some(j)) => {
                    let mut t = out[p] * j.origin;
                    if let Some(c) = self.coord[i] {
                        t *= KinematicChain::motion(j, q[c]);
                    }
                    t
                }
                _ => Isometry3::identity(),
            };
        }
    }
}
