//! The task's settings: [`TwoBlockConfig`] (robosuite-like defaults) and its `validate`.

use serde::{Deserialize, Serialize};

use super::{CubeLayout, GraspConfig, TableContactConfig};
use crate::error::{Error, Result};
use crate::kinematics::{FINGER_MAX, Q_MAX, Q_MIN, ROBOSUITE_INIT_POSE};
use crate::osc_position::OscPositionConfig;
use crate::robot::{RobotConfig, RobotSource};

/// Settings of the pick task (two cubes, or two to five with a [`CubeLayout`]). `Default` =
/// robosuite-like values, two cubes.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TwoBlockConfig {
    /// Episode length in control steps (robomimic rollouts: 400).
    pub horizon: usize,
    /// Physics steps per control step (5 → 100 Hz physics at 20 Hz control).
    pub substeps: usize,
    /// Controller.
    pub control: OscPositionConfig,
    /// Table top height (m). robosuite: 0.8.
    pub table_height: f64,
    /// Table size x, y (m). robosuite: 0.8 × 0.8.
    pub table_size: [f64; 2],
    /// Robot base position (world). robosuite's Panda: (−0.56, 0, 0.912).
    pub robot_base: [f64; 3],
    /// Cube half-size (m).
    pub cube_half_size: f64,
    /// Nominal cube centres x, y (world) before noise: `[red, green]` (the default two-cube
    /// scene; ignored when [`Self::layout`] is set).
    pub cube_xy: [[f64; 2]; 2],
    /// The N-cube scene: how many cubes (2 ..= 5) and where ([`CubeLayout`]). `None` (the
    /// default) is the two cubes at [`Self::cube_xy`]; it is left out of the JSON then, so a
    /// default config serialises as it did before this field existed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<CubeLayout>,
    /// Uniform placement noise half-range in x and y (m).
    pub placement_noise: f64,
    /// Uniform yaw noise half-range (rad); 0 keeps the cubes square to the gripper.
    pub yaw_noise: f64,
    /// Std of Gaussian noise on the initial joints (rad). robosuite: 0.02.
    pub joint_noise: f64,
    /// Initial joints before noise. robosuite's init pose.
    pub init_q: [f64; 7],
    /// Initial finger opening (m per finger).
    pub init_finger: f64,
    /// Cube density (kg/m³).
    pub cube_density: f64,
    /// Friction coefficient of cubes and fingers.
    pub friction: f64,
    /// Success when a cube centre is this far above the table top (robosuite Lift: 0.04).
    pub success_height: f64,
    /// Finger–cube distance that counts as touching (m).
    pub touch_tolerance: f64,
    /// The TCP goal is kept this far above the table top (m) (fingertips reach ~1 cm below the
    /// TCP).
    pub min_tcp_height: f64,
    /// The robot (default: the bundled Panda). It is left out of the JSON when at its default,
    /// so a default config serialises as it did before it existed (the two fields below are
    /// always written).
    #[serde(skip_serializing_if = "RobotConfig::is_default")]
    pub robot: RobotConfig,
    /// When a closing gripper grasps a cube (default:
    /// [`GraspRule::BetweenPads`](super::GraspRule::BetweenPads); a file written before this field
    /// existed ran with [`GraspRule::Proximity`](super::GraspRule::Proximity)).
    pub grasp: GraspConfig,
    /// Link–table penetration (default:
    /// [`TableContact::EndEpisode`](super::TableContact::EndEpisode); a file written before this
    /// field existed ran with [`TableContact::Ignore`](super::TableContact::Ignore)).
    pub table_contact: TableContactConfig,
}

impl Default for TwoBlockConfig {
    fn default() -> Self {
        Self {
            horizon: 400,
            substeps: 5,
            control: OscPositionConfig::default(),
            table_height: 0.8,
            table_size: [0.8, 0.8],
            robot_base: [-0.56, 0.0, 0.912],
            cube_half_size: 0.02,
            cube_xy: [[0.0, 0.10], [0.0, -0.10]],
            layout: None,
            placement_noise: 0.02,
            yaw_noise: 0.0,
            joint_noise: 0.02,
            init_q: ROBOSUITE_INIT_POSE,
            init_finger: FINGER_MAX,
            cube_density: 1000.0,
            friction: 1.0,
            success_height: 0.04,
            touch_tolerance: 1e-3,
            min_tcp_height: 0.012,
            robot: RobotConfig::default(),
            grasp: GraspConfig::default(),
            table_contact: TableContactConfig::default(),
        }
    }
}

impl TwoBlockConfig {
    /// The number of cubes: [`CubeLayout::n_cubes`], or 2 without a layout.
    pub fn n_cubes(&self) -> usize {
        self.layout.as_ref().map_or(2, |l| l.n_cubes)
    }

    /// The scene of the N-goal study (docs/GLMM_STUDY.md, "Beyond two blocks", rules fixed before
    /// any run): today's scene for `n_cubes = 2` (no layout, so its config and results are
    /// unchanged), otherwise the cubes in a row at x = 0 with 0.2 m between neighbours and the
    /// table's y extent `max(0.8, (N − 1)·0.2 + 0.2)` m. A count outside 2 ..= 5 is
    /// [`Error::CubeCount`] naming `field`.
    pub fn with_goals(n_cubes: usize, field: &'static str) -> Result<Self> {
        crate::obs::check_cube_count(field, n_cubes)?;
        let mut cfg = Self::default();
        if n_cubes != 2 {
            let spacing = 0.2;
            cfg.layout = Some(CubeLayout {
                n_cubes,
                placement: super::layout::Placement::Row { x: 0.0, spacing },
                ..CubeLayout::default()
            });
            cfg.table_size[1] = cfg.table_size[1].max((n_cubes - 1) as f64 * spacing + 0.2);
        }
        Ok(cfg)
    }

    /// The nominal cube centres x, y (world, before the noise), cube 0 first:
    /// [`CubeLayout::nominal_xy`], or [`Self::cube_xy`] without a layout.
    pub fn nominal_cube_xy(&self) -> Vec<[f64; 2]> {
        match &self.layout {
            Some(l) => l.nominal_xy(),
            None => self.cube_xy.to_vec(),
        }
    }

    /// Whether cube `k`'s nominal position has a side: the nominal centroid of the other cubes
    /// lies more than 1e-6 m (horizontally) from it. `false` only for the middle cube of an odd
    /// row (and for `k` out of range); with two cubes always `true`. Decided on the noise-free
    /// layout, so the placement noise of a reset never changes it.
    pub fn cube_has_side(&self, k: usize) -> bool {
        let xy = self.nominal_cube_xy();
        let Some(t) = xy.get(k) else {
            return false;
        };
        let others = xy.len() - 1;
        if others == 0 {
            return false;
        }
        let (mut cx, mut cy) = (0.0, 0.0);
        for (o, p) in xy.iter().enumerate() {
            if o != k {
                cx += p[0];
                cy += p[1];
            }
        }
        let (dx, dy) = (t[0] - cx / others as f64, t[1] - cy / others as f64);
        (dx * dx + dy * dy).sqrt() > 1e-6
    }

    /// Checks every field, naming the bad one. The joint limits and finger range of a robot loaded
    /// from a URDF are checked by [`TwoBlockEnv::new`](super::TwoBlockEnv::new), which reads it.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        let bundled = self.robot.description == RobotSource::Bundled;
        if self.horizon == 0 {
            return bad("horizon", "must be ≥ 1".into());
        }
        if self.substeps == 0 || self.substeps > 100 {
            return bad(
                "substeps",
                format!("must be in 1..=100, got {}", self.substeps),
            );
        }
        self.control.validate()?;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        for (f, v, ok) in [
            (
                "table_height",
                self.table_height,
                self.table_height.is_finite(),
            ),
            (
                "table_size",
                self.table_size[0],
                pos(self.table_size[0]) && pos(self.table_size[1]),
            ),
            (
                "cube_half_size",
                self.cube_half_size,
                pos(self.cube_half_size) && self.cube_half_size < 0.04,
            ),
            (
                "placement_noise",
                self.placement_noise,
                nonneg(self.placement_noise),
            ),
            ("yaw_noise", self.yaw_noise, nonneg(self.yaw_noise)),
            ("joint_noise", self.joint_noise, nonneg(self.joint_noise)),
            (
                "init_finger",
                self.init_finger,
                nonneg(self.init_finger) && (!bundled || self.init_finger <= FINGER_MAX),
            ),
            ("cube_density", self.cube_density, pos(self.cube_density)),
            ("friction", self.friction, nonneg(self.friction)),
            (
                "success_height",
                self.success_height,
                pos(self.success_height),
            ),
            (
                "touch_tolerance",
                self.touch_tolerance,
                nonneg(self.touch_tolerance),
            ),
            (
                "min_tcp_height",
                self.min_tcp_height,
                self.min_tcp_height.is_finite(),
            ),
        ] {
            if !ok {
                return bad(f, format!("out of range: {v}"));
            }
        }
        if self
            .robot_base
            .iter()
            .chain(self.cube_xy.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return bad("robot_base/cube_xy", "must be finite".into());
        }
        for (i, v) in self.init_q.iter().enumerate() {
            if !(v.is_finite() && (!bundled || (*v >= Q_MIN[i] && *v <= Q_MAX[i]))) {
                return bad("init_q", format!("joint {i} = {v} outside the limits"));
            }
        }
        if let Some(l) = &self.layout {
            l.validate(
                self.table_size,
                self.cube_half_size,
                self.placement_noise,
                self.yaw_noise,
            )?;
        }
        self.robot.validate()?;
        self.grasp.validate()?;
        self.table_contact.validate()
    }
}
