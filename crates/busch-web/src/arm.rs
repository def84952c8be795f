//! The arm as the participant page draws it: every link of the bundled Panda URDF (the same
//! description and forward kinematics as glmm-sim's `ButtonScene`), as the URDF's primitive
//! collision shapes, posed per frame on the server.
//!
//! The page receives the shapes once per trial ([`ArmModel::shapes`]) and, per motion sample,
//! one pose `[x, y, z, qx, qy, qz, qw]` per link (world frame = robot base frame, z up), so the
//! browser computes no kinematics of its own.

use glmm_sim::KinematicTree;
use glmm_sim::RobotDescription;
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// One primitive shape of a link, in the link's frame.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Shape {
    /// Index of the link (into [`ArmModel::link_names`]).
    pub link: usize,
    /// "box", "cylinder", "capsule" or "sphere" (URDF conventions: cylinder and capsule
    /// along the shape frame's z axis).
    pub kind: String,
    /// box: the three sizes; cylinder/capsule: `[radius, length]`; sphere: `[radius]`.
    pub size: Vec<f64>,
    /// The shape's origin in the link frame, `[x, y, z, qx, qy, qz, qw]`.
    pub origin: [f64; 7],
}

/// The Panda's links and shapes and its whole-tree forward kinematics.
#[derive(Clone, Debug)]
pub struct ArmModel {
    tree: KinematicTree,
    shapes: Vec<Shape>,
    /// Finger opening (m) used for the two prismatic finger joints.
    finger: f64,
}

/// A pose as 7 numbers rounded to 0.01 mm / 1e-5 (what the page needs, a third of the JSON).
fn pose7(p: &Isometry3<f64>) -> [f64; 7] {
    let r = |v: f64| (v * 1e5).round() / 1e5;
    let t = p.translation.vector;
    let q = p.rotation.coords;
    [r(t.x), r(t.y), r(t.z), r(q.x), r(q.y), r(q.z), r(q.w)]
}

impl ArmModel {
    /// The bundled Panda (`glmm_sim::PANDA_URDF`), fingers 4 cm open.
    pub fn panda() -> Result<Self> {
        let desc = RobotDescription::panda();
        let tree = desc.tree();
        let urdf = urdf_rs::read_from_string(glmm_sim::PANDA_URDF)
            .map_err(|e| Error::Robot(e.to_string()))?;
        let mut shapes = Vec::new();
        for l in &urdf.links {
            let Some(link) = tree.link_index(&l.name) else {
                return Err(Error::Robot(format!("link `{}` not in the tree", l.name)));
            };
            for c in &l.collision {
                let (kind, size) = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => ("box", size.0.to_vec()),
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        ("cylinder", vec![*radius, *length])
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        ("capsule", vec![*radius, *length])
                    }
                    urdf_rs::Geometry::Sphere { radius } => ("sphere", vec![*radius]),
                    urdf_rs::Geometry::Mesh { filename, .. } => {
                        return Err(Error::Robot(format!(
                            "link `{}`: mesh `{filename}`: the page draws primitives only",
                            l.name
                        )));
                    }
                };
                let [x, y, z] = c.origin.xyz.0;
                let [ro, pi, ya] = c.origin.rpy.0;
                let iso = Isometry3::from_parts(
                    nalgebra::Translation3::new(x, y, z),
                    nalgebra::UnitQuaternion::from_euler_angles(ro, pi, ya),
                );
                shapes.push(Shape {
                    link,
                    kind: kind.into(),
                    size,
                    origin: pose7(&iso),
                });
            }
        }
        if tree.dof() < 7 {
            return Err(Error::Robot(format!(
                "{} moving joints, need 7",
                tree.dof()
            )));
        }
        Ok(Self {
            tree,
            shapes,
            finger: 0.04,
        })
    }

    /// Link names, in the order of the poses.
    pub fn link_names(&self) -> &[String] {
        self.tree.link_names()
    }

    /// The shapes to draw.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// Poses of every link at arm joints `q` (the extra finger joints at the fixed opening).
    pub fn link_poses(&self, q: &[f64; 7]) -> Vec<[f64; 7]> {
        let mut full = vec![self.finger; self.tree.dof()];
        full[..7].copy_from_slice(q);
        let mut out = vec![Isometry3::identity(); self.tree.link_names().len()];
        self.tree.fk_into(&full, &mut out);
        out.iter().map(pose7).collect()
    }

    /// Poses of every link at arm joints `q` with the fingers `finger` (m) open, the base at
    /// `base` (world frame, m; the base is not rotated).
    pub fn link_poses_at(&self, q: &[f64; 7], finger: f64, base: [f64; 3]) -> Vec<[f64; 7]> {
        let mut full = vec![finger; self.tree.dof()];
        full[..7].copy_from_slice(q);
        let mut out = vec![Isometry3::identity(); self.tree.link_names().len()];
        self.tree.fk_into(&full, &mut out);
        let b = nalgebra::Translation3::new(base[0], base[1], base[2]);
        out.iter().map(|p| pose7(&(b * p))).collect()
    }

    /// Poses of every link for each sample of a joint trajectory.
    pub fn frames(&self, q: &[[f64; 7]]) -> Vec<Vec<[f64; 7]>> {
        q.iter().map(|q| self.link_poses(q)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tcp_link_matches_glmm_sim_fk() {
        let arm = ArmModel::panda().unwrap();
        let q = [0.1, -0.4, 0.2, -2.1, 0.05, 1.8, 0.7];
        let poses = arm.link_poses(&q);
        let tcp = arm
            .link_names()
            .iter()
            .position(|n| n == "panda_hand_tcp")
            .unwrap();
        let p = glmm_sim::tcp_position(&q);
        for k in 0..3 {
            assert!(
                (poses[tcp][k] - p[k]).abs() < 2e-5,
                "{k}: {} vs {}",
                poses[tcp][k],
                p[k]
            );
        }
        // every link with a collision element has a shape; the fingers are drawn too.
        assert!(arm.shapes().len() >= 12);
        let fingers = arm
            .link_names()
            .iter()
            .filter(|n| n.contains("finger"))
            .count();
        assert_eq!(fingers, 2);
    }
}
