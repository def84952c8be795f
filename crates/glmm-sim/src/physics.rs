//! The rapier world and the one place where f64/nalgebra meets f32/glam.
//!
//! **The escape hatch.** The scenes ([`crate::TwoBlockEnv`], [`crate::ButtonScene`]) are the
//! supported API and use this module internally; it is public (as rapier's own sets are) for
//! users who need the raw rapier world: their own bodies and collision groups, the f64 ↔ f32
//! conversions, or the robot as a rapier **multibody** ([`PhysicsWorld::insert_robot`], tested
//! against the f64 FK in `tests/physics_robot.rs`, but used by no scene; see the README's
//! Limitations). Its types expose rapier (f32, glam) and may change with rapier's versions.
//!
//! The robot is inserted through `rapier3d-urdf` as a multibody with a fixed root and
//! kinematic joints: its joint coordinates are whatever the caller prescribes (computed in
//! f64 by `kinematics.rs`); rapier only moves them with the prescribed joint velocities,
//! so that contacts with dynamic bodies (cubes) see the arm's real motion.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::collision_mesh::{is_supported_mesh, load_collider_shape};
use crate::error::{Error, Result};
use crate::kinematics::KinematicTree;
use crate::robot_description::{ResolvedMesh, RobotDescription};

/// Collision group of robot links.
pub const GROUP_ROBOT: Group = Group::GROUP_1;
/// Collision group of movable objects (cubes).
pub const GROUP_OBJECT: Group = Group::GROUP_2;
/// Collision group of static scenery (table, floor).
pub const GROUP_STATIC: Group = Group::GROUP_3;

/// f64 isometry → rapier pose (f32).
pub fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// rapier pose (f32) → f64 isometry.
pub fn from_pose(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::new_normalize(Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

/// rapier vector (f32) → f64.
pub fn from_vec(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// f64 → rapier vector (f32).
pub fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// All of rapier's state that evolves (cloneable, so a world can be snapshot and restored).
#[derive(Clone)]
pub struct PhysicsSets {
    /// Rigid bodies.
    pub bodies: RigidBodySet,
    /// Colliders.
    pub colliders: ColliderSet,
    /// Impulse joints (unused by the scenes, kept for completeness).
    pub impulse_joints: ImpulseJointSet,
    /// Multibody joints (the robot).
    pub multibody_joints: MultibodyJointSet,
    /// Islands.
    pub islands: IslandManager,
    /// Broad phase.
    pub broad_phase: DefaultBroadPhase,
    /// Narrow phase (contacts).
    pub narrow_phase: NarrowPhase,
}

/// A rapier world with z-up gravity and a fixed time step.
pub struct PhysicsWorld {
    /// The evolving state.
    pub sets: PhysicsSets,
    /// Integration parameters (dt).
    pub params: IntegrationParameters,
    /// Gravity (m/s²).
    pub gravity: Vector,
    pipeline: PhysicsPipeline,
    ccd: CCDSolver,
    soft: SoftBodySet,
}

impl std::fmt::Debug for PhysicsSets {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PhysicsSets")
            .field("bodies", &self.bodies.len())
            .field("colliders", &self.colliders.len())
            .finish_non_exhaustive()
    }
}

impl std::fmt::Debug for PhysicsWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PhysicsWorld")
            .field("sets", &self.sets)
            .field("dt", &self.params.dt)
            .field("gravity", &self.gravity)
            .finish_non_exhaustive()
    }
}

/// A moving joint of an inserted robot and where its coordinate lives in the multibody.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotDof {
    /// URDF joint name.
    pub joint: String,
    /// Index in the multibody's generalized coordinates.
    pub dof: usize,
    /// Link index of the joint's child in the multibody.
    pub link: usize,
    /// Index into the joint coordinate vector (3 = rotation about the joint axis, 0 = slide).
    pub coord: usize,
}

/// Handles of a robot inserted into a [`PhysicsWorld`].
#[derive(Clone, Debug)]
pub struct RobotHandles {
    /// `(link name, body, colliders)` for every link rapier kept (empty links are squeezed).
    pub links: Vec<(String, RigidBodyHandle, Vec<ColliderHandle>)>,
    /// The multibody.
    pub multibody: MultibodyIndex,
    /// The moving joints.
    pub dofs: Vec<RobotDof>,
    /// Collision meshes in a format no loader reads (anything but STL, OBJ and COLLADA): they
    /// have no collider, the link keeps its other geometry. Listed here instead of being
    /// dropped silently; empty when every collision mesh is STL/OBJ/DAE.
    pub meshes_without_collider: Vec<ResolvedMesh>,
}

impl RobotHandles {
    /// Body of the link named `name`.
    pub fn body(&self, name: &str) -> Option<RigidBodyHandle> {
        self.links.iter().find(|l| l.0 == name).map(|l| l.1)
    }

    /// Colliders of the link named `name`.
    pub fn colliders(&self, name: &str) -> &[ColliderHandle] {
        self.links
            .iter()
            .find(|l| l.0 == name)
            .map(|l| l.2.as_slice())
            .unwrap_or(&[])
    }

    /// The DOF entry of joint `name`.
    pub fn dof(&self, name: &str) -> Option<&RobotDof> {
        self.dofs.iter().find(|d| d.joint == name)
    }
}

/// A robot inserted as one kinematic (position-driven) rigid body per link, posed from
/// f64 FK every step — the fast path the scenes use (see the crate Limitations).
#[derive(Clone, Debug)]
pub struct KinematicRobotHandles {
    /// `(link name, index in the description's [`KinematicTree`], body, colliders)`.
    pub links: Vec<(String, usize, RigidBodyHandle, Vec<ColliderHandle>)>,
    /// See [`RobotHandles::meshes_without_collider`].
    pub meshes_without_collider: Vec<ResolvedMesh>,
    /// Robot base pose (world).
    pub base: Isometry3<f64>,
}

impl KinematicRobotHandles {
    /// Colliders of the link named `name`.
    pub fn colliders(&self, name: &str) -> &[ColliderHandle] {
        self.links
            .iter()
            .find(|l| l.0 == name)
            .map(|l| l.3.as_slice())
            .unwrap_or(&[])
    }
}

fn robot_collider_blueprint() -> ColliderBuilder {
    ColliderBuilder::default()
        .density(0.0)
        .friction(1.0)
        .collision_groups(InteractionGroups::new(
            GROUP_ROBOT,
            GROUP_OBJECT,
            InteractionTestMode::And,
        ))
}

fn robot_loader_options(base: &Isometry3<f64>) -> UrdfLoaderOptions {
    UrdfLoaderOptions {
        create_colliders_from_collision_shapes: true,
        create_colliders_from_visual_shapes: false,
        apply_imported_mass_props: true,
        enable_joint_collisions: false,
        make_roots_fixed: true,
        shift: to_pose(base),
        collider_blueprint: robot_collider_blueprint(),
        ..Default::default()
    }
}

/// Colliders (in their link's frame) with their link's name.
type LinkColliders = Vec<(String, Collider)>;

/// The description's collision meshes as colliders, and the collision meshes no loader reads.
/// rapier3d-urdf is built without its mesh features, so it skips `<mesh>` geometry and this is
/// the only place meshes become colliders.
fn mesh_colliders(desc: &RobotDescription) -> Result<(LinkColliders, Vec<ResolvedMesh>)> {
    let mut colliders = Vec::new();
    let mut without = Vec::new();
    for m in desc.meshes().iter().filter(|m| m.collision) {
        if !is_supported_mesh(&m.path) {
            without.push(m.clone());
            continue;
        }
        let shape = load_collider_shape(m, desc.mesh_colliders())?;
        let mut b = robot_collider_blueprint();
        b.shape = shape;
        colliders.push((m.link.clone(), b.position(to_pose(&m.origin)).build()));
    }
    Ok((colliders, without))
}

impl PhysicsWorld {
    /// Inserts a robot description as kinematic position-based bodies (one per link that
    /// rapier keeps), with colliders from rapier3d-urdf; no joints. Drive it with
    /// [`Self::drive_kinematic_robot`].
    pub fn insert_robot_kinematic_bodies(
        &mut self,
        desc: &RobotDescription,
        tree: &KinematicTree,
        base: &Isometry3<f64>,
    ) -> Result<KinematicRobotHandles> {
        let (mut meshes, meshes_without_collider) = mesh_colliders(desc)?;
        let robot = UrdfRobot::from_robot(
            &desc.robot,
            robot_loader_options(base),
            std::path::Path::new("."),
        );
        let mut links = Vec::new();
        for link in robot.links {
            let name = desc.robot.links[link.urdf_link_index].name.clone();
            let Some(ti) = tree.link_index(&name) else {
                return Err(Error::LinkNotFound { link: name });
            };
            let mut body = link.body;
            body.set_body_type(RigidBodyType::KinematicPositionBased, false);
            let h = self.sets.bodies.insert(body);
            let mut cs: Vec<ColliderHandle> = link
                .colliders
                .into_iter()
                .map(|c| {
                    self.sets
                        .colliders
                        .insert_with_parent(c.collider, h, &mut self.sets.bodies)
                })
                .collect();
            for (_, c) in meshes.extract_if(.., |(l, _)| *l == name) {
                cs.push(
                    self.sets
                        .colliders
                        .insert_with_parent(c, h, &mut self.sets.bodies),
                );
            }
            links.push((name, ti, h, cs));
        }
        if let Some((link, _)) = meshes.first() {
            return Err(Error::LinkNotFound { link: link.clone() });
        }
        Ok(KinematicRobotHandles {
            links,
            meshes_without_collider,
            base: *base,
        })
    }

    /// Poses the kinematic robot from tree FK poses (root frame): `teleport` places the
    /// bodies at once (no velocity); otherwise they reach the poses over the next step.
    pub fn drive_kinematic_robot(
        &mut self,
        robot: &KinematicRobotHandles,
        tree_poses: &[Isometry3<f64>],
        teleport: bool,
    ) {
        for (_, ti, h, _) in &robot.links {
            let p = to_pose(&(robot.base * tree_poses[*ti]));
            let b = &mut self.sets.bodies[*h];
            if teleport {
                b.set_position(p, false);
                b.set_next_kinematic_position(p);
            } else {
                b.set_next_kinematic_position(p);
            }
        }
    }

    /// An empty world stepping at `dt` seconds.
    pub fn new(dt: f64) -> Self {
        let params = IntegrationParameters {
            dt: dt as f32,
            ..Default::default()
        };
        let mut pipeline = PhysicsPipeline::new();
        pipeline.counters.disable();
        Self {
            sets: PhysicsSets {
                bodies: RigidBodySet::new(),
                colliders: ColliderSet::new(),
                impulse_joints: ImpulseJointSet::new(),
                multibody_joints: MultibodyJointSet::new(),
                islands: IslandManager::new(),
                broad_phase: DefaultBroadPhase::default(),
                narrow_phase: NarrowPhase::new(),
            },
            params,
            gravity: Vector::new(0.0, 0.0, -9.81),
            pipeline,
            ccd: CCDSolver::new(),
            soft: SoftBodySet::new(),
        }
    }

    /// One physics step of `params.dt`.
    pub fn step(&mut self) {
        let s = &mut self.sets;
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut s.islands,
            &mut s.broad_phase,
            &mut s.narrow_phase,
            &mut s.bodies,
            &mut s.colliders,
            &mut s.impulse_joints,
            &mut s.multibody_joints,
            &mut self.soft,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// Inserts a fixed box (half extents, f64 pose) in the static group.
    pub fn add_static_box(&mut self, pose: &Isometry3<f64>, half: Vector3<f64>) -> ColliderHandle {
        let c = ColliderBuilder::cuboid(half.x as f32, half.y as f32, half.z as f32)
            .position(to_pose(pose))
            .friction(1.0)
            .collision_groups(InteractionGroups::new(
                GROUP_STATIC,
                GROUP_OBJECT,
                InteractionTestMode::And,
            ))
            .build();
        self.sets.colliders.insert(c)
    }

    /// Inserts a dynamic box (half extents, density kg/m³, friction).
    pub fn add_dynamic_box(
        &mut self,
        pose: &Isometry3<f64>,
        half: Vector3<f64>,
        density: f64,
        friction: f64,
    ) -> (RigidBodyHandle, ColliderHandle) {
        let b = RigidBodyBuilder::dynamic().pose(to_pose(pose)).build();
        let h = self.sets.bodies.insert(b);
        let c = ColliderBuilder::cuboid(half.x as f32, half.y as f32, half.z as f32)
            .density(density as f32)
            .friction(friction as f32)
            .collision_groups(InteractionGroups::new(
                GROUP_OBJECT,
                GROUP_ROBOT | GROUP_OBJECT | GROUP_STATIC,
                InteractionTestMode::And,
            ))
            .build();
        let ch = self
            .sets
            .colliders
            .insert_with_parent(c, h, &mut self.sets.bodies);
        (h, ch)
    }

    /// Inserts a robot description as a kinematic multibody with a fixed root at `base`.
    pub fn insert_robot(
        &mut self,
        desc: &RobotDescription,
        base: &Isometry3<f64>,
    ) -> Result<RobotHandles> {
        let options = robot_loader_options(base);
        // Meshes were resolved (and checked to exist) when the description was parsed; they
        // are read and become colliders here (rapier3d-urdf skips them).
        let (mut meshes, meshes_without_collider) = mesh_colliders(desc)?;
        let mesh_dir = std::path::Path::new(".");
        let mut robot = UrdfRobot::from_robot(&desc.robot, options, mesh_dir);
        // rapier 0.36 panics when building limit constraints for kinematic multibody joints
        // (its augmented mass has no kinematic rows); limits are enforced in f64 by the
        // controller and IK instead, so they are cleared on the rapier side.
        for j in &mut robot.joints {
            j.joint.limit_axes = JointAxesMask::empty();
        }
        let link_names: Vec<String> = robot
            .links
            .iter()
            .map(|l| desc.robot.links[l.urdf_link_index].name.clone())
            .collect();
        let joint_src: Vec<usize> = robot
            .joints
            .iter()
            .map(|j| j.source_urdf_joint_index())
            .collect();
        let handles = robot.insert_using_multibody_joints(
            &mut self.sets.bodies,
            &mut self.sets.colliders,
            &mut self.sets.multibody_joints,
            UrdfMultibodyOptions::JOINTS_ARE_KINEMATIC
                | UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let mut links: Vec<(String, RigidBodyHandle, Vec<ColliderHandle>)> = handles
            .links
            .iter()
            .zip(link_names)
            .map(|(l, n)| (n, l.body, l.colliders.iter().map(|c| c.handle).collect()))
            .collect();
        for (name, body, cs) in &mut links {
            for (_, c) in meshes.extract_if(.., |(l, _)| l == name) {
                cs.push(
                    self.sets
                        .colliders
                        .insert_with_parent(c, *body, &mut self.sets.bodies),
                );
            }
        }
        if let Some((link, _)) = meshes.first() {
            return Err(Error::LinkNotFound { link: link.clone() });
        }
        let root_body = links.first().map(|l| l.1).ok_or_else(|| Error::NotATree {
            reason: "no links".into(),
        })?;
        // Let rapier settle the root type (fixed) so DOF indices are final.
        let mbs: Vec<MultibodyIndex> = handles
            .joints
            .iter()
            .filter_map(|j| {
                self.sets
                    .multibody_joints
                    .rigid_body_link(j.link2)
                    .map(|l| l.multibody)
            })
            .collect();
        for m in mbs {
            if let Some(mb) = self.sets.multibody_joints.get_multibody_mut(m) {
                mb.forward_kinematics(&self.sets.bodies, true);
                mb.update_rigid_bodies(&mut self.sets.bodies, true);
            }
        }
        let mut dofs = Vec::new();
        let mut multibody = None;
        for (jh, src) in handles.joints.iter().zip(joint_src) {
            let uj = &desc.robot.joints[src];
            use urdf_rs::JointType as T;
            let coord = match uj.joint_type {
                T::Revolute | T::Continuous => 3,
                T::Prismatic => 0,
                _ => continue,
            };
            let Some(link_id) = self
                .sets
                .multibody_joints
                .rigid_body_link(jh.link2)
                .copied()
            else {
                return Err(Error::NotATree {
                    reason: format!("joint `{}` did not join the multibody", uj.name),
                });
            };
            multibody = Some(link_id.multibody);
            let mb = &self.sets.multibody_joints[link_id.multibody];
            let link = mb
                .link(link_id.id)
                .unwrap_or_else(|| unreachable!("link id from rapier"));
            dofs.push(RobotDof {
                joint: uj.name.clone(),
                dof: link.assembly_id(),
                link: link_id.id,
                coord,
            });
        }
        let multibody = match multibody {
            Some(m) => m,
            None => self
                .sets
                .multibody_joints
                .rigid_body_link(root_body)
                .map(|l| l.multibody)
                .ok_or_else(|| Error::WrongDof {
                    root: desc.root_link().to_string(),
                    tip: "-".into(),
                    expected: 1,
                    found: 0,
                })?,
        };
        Ok(RobotHandles {
            links,
            multibody,
            dofs,
            meshes_without_collider,
        })
    }

    /// Current joint coordinates of the robot's DOFs (f32 → f64), in `robot.dofs` order.
    pub fn robot_coords(&self, robot: &RobotHandles, out: &mut [f64]) {
        let mb = &self.sets.multibody_joints[robot.multibody];
        for (o, d) in out.iter_mut().zip(&robot.dofs) {
            let link = mb.link(d.link).unwrap_or_else(|| unreachable!());
            *o = link.joint().coords()[d.coord] as f64;
        }
    }

    /// Teleports the robot to coordinates `q` (in `robot.dofs` order), zero joint velocity.
    pub fn set_robot_coords(&mut self, robot: &RobotHandles, q: &[f64]) {
        let mut cur = [0.0; 16];
        let n = robot.dofs.len().min(16);
        self.robot_coords(robot, &mut cur[..n]);
        let Some(mb) = self
            .sets
            .multibody_joints
            .get_multibody_mut(robot.multibody)
        else {
            return;
        };
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, d) in robot.dofs.iter().enumerate().take(n) {
            disp[d.dof] = (q[i] - cur[i]) as f32;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.sets.bodies, false);
        mb.update_rigid_bodies(&mut self.sets.bodies, true);
    }

    /// Prescribes joint velocities (in `robot.dofs` order) for the next step.
    pub fn set_robot_velocities(&mut self, robot: &RobotHandles, qd: &[f64]) {
        let Some(mb) = self
            .sets
            .multibody_joints
            .get_multibody_mut(robot.multibody)
        else {
            return;
        };
        let mut v = mb.generalized_velocity_mut();
        for (i, d) in robot.dofs.iter().enumerate() {
            v[d.dof] = qd[i] as f32;
        }
    }

    /// World pose of a body (f64).
    pub fn body_pose(&self, h: RigidBodyHandle) -> Isometry3<f64> {
        from_pose(self.sets.bodies[h].position())
    }

    /// Separation distance between two colliders at their current poses (0 when touching).
    pub fn collider_distance(&self, a: ColliderHandle, b: ColliderHandle) -> f64 {
        let (Some(ca), Some(cb)) = (self.sets.colliders.get(a), self.sets.colliders.get(b)) else {
            return f64::INFINITY;
        };
        rapier3d::parry::query::distance(ca.position(), ca.shape(), cb.position(), cb.shape())
            .map(|d| d.distance as f64)
            .unwrap_or(f64::INFINITY)
    }
}
