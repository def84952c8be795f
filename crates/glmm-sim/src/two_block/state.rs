//! The snapshot of a [`TwoBlockEnv`] for exact replay: [`EnvState`], `state` and `set_state`.

use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::RigidBodyType;
use serde::{Deserialize, Serialize};

use super::{Held, TwoBlockEnv};
use crate::error::{Error, Result};
use crate::kinematics::FINGER_MAX;
use crate::physics::{PhysicsSets, from_vec, to_pose, to_vec};

/// Complete environment state, for exact replay.
///
/// `state()` also snapshots rapier's internal state (contacts, islands) in memory, so
/// `set_state(&state())` continues bit-for-bit. After a serde round trip that snapshot is
/// gone: the bodies are restored from the f64 fields and contacts are rebuilt (close, not
/// bitwise — see the crate Limitations).
#[derive(Serialize, Deserialize, Clone)]
pub struct EnvState {
    /// Arm joints.
    pub q: [f64; 7],
    /// Finger opening per finger (m).
    pub finger: f64,
    /// Held cube.
    pub held: Option<Held>,
    /// Control steps taken.
    pub step: usize,
    /// Cube poses `[x, y, z, qx, qy, qz, qw]` (world), one per cube in index order.
    pub cube_poses: Vec<[f64; 7]>,
    /// Cube linear and angular velocities.
    pub cube_velocities: Vec<[f64; 6]>,
    /// Cube sleeping flags.
    pub cube_sleeping: Vec<bool>,
    /// Cube positions at reset.
    pub cube_start: Vec<[f64; 3]>,
    /// Whether rapier's arm pose was in sync with `q`.
    pub synced: bool,
    #[serde(skip)]
    physics: Option<Arc<PhysicsSets>>,
}

impl std::fmt::Debug for EnvState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvState")
            .field("q", &self.q)
            .field("finger", &self.finger)
            .field("held", &self.held)
            .field("step", &self.step)
            .field("cube_poses", &self.cube_poses)
            .field("physics_snapshot", &self.physics.is_some())
            .finish()
    }
}

impl TwoBlockEnv {
    /// Snapshot for exact replay (see [`EnvState`]).
    pub fn state(&self) -> EnvState {
        let n = self.cubes.len();
        let mut cube_poses = vec![[0.0; 7]; n];
        let mut cube_velocities = vec![[0.0; 6]; n];
        let mut cube_sleeping = vec![false; n];
        for i in 0..n {
            let b = &self.world.sets.bodies[self.cubes[i].0];
            let p = crate::physics::from_pose(b.position());
            let t = p.translation.vector;
            let q = p.rotation.quaternion();
            cube_poses[i] = [t.x, t.y, t.z, q.i, q.j, q.k, q.w];
            let lv = from_vec(b.linvel());
            let av = from_vec(b.angvel());
            cube_velocities[i] = [lv.x, lv.y, lv.z, av.x, av.y, av.z];
            cube_sleeping[i] = b.is_sleeping();
        }
        EnvState {
            q: self.q,
            finger: self.finger,
            held: self.held,
            step: self.step,
            cube_poses,
            cube_velocities,
            cube_sleeping,
            cube_start: self.cube_start.clone(),
            synced: self.synced,
            physics: Some(Arc::new(self.world.sets.clone())),
        }
    }

    /// Restores a snapshot from [`Self::state`]. Checks the cube count, joint limits, finger
    /// range and finiteness first; on error the environment is unchanged.
    pub fn set_state(&mut self, s: &EnvState) -> Result<()> {
        let bad = |reason: String| Err(Error::InvalidState { reason });
        let n = self.cubes.len();
        for (what, len) in [
            ("cube_poses", s.cube_poses.len()),
            ("cube_velocities", s.cube_velocities.len()),
            ("cube_sleeping", s.cube_sleeping.len()),
            ("cube_start", s.cube_start.len()),
        ] {
            if len != n {
                return bad(format!("{what} has {len} cubes, the scene {n}"));
            }
        }
        if let Some(h) = s.held
            && h.cube.index() >= n
        {
            return bad(format!("held cube {:?} is not in a scene of {n}", h.cube));
        }
        let (lo, hi) = (self.arm.lower_limits(), self.arm.upper_limits());
        for (i, v) in s.q.iter().enumerate() {
            if !(v.is_finite() && *v >= lo[i] - 1e-9 && *v <= hi[i] + 1e-9) {
                return bad(format!("q[{i}] = {v} outside the joint limits"));
            }
        }
        let [f_lo, f_hi] = self.arm.gripper().map_or([0.0, FINGER_MAX], |g| g.range);
        if !(s.finger.is_finite() && (f_lo..=f_hi).contains(&s.finger)) {
            return bad(format!("finger = {} outside {f_lo}..={f_hi}", s.finger));
        }
        let all = s
            .cube_poses
            .iter()
            .flatten()
            .chain(s.cube_velocities.iter().flatten())
            .chain(s.cube_start.iter().flatten());
        if all.into_iter().any(|v| !v.is_finite()) {
            return bad("cube pose/velocity not finite".into());
        }
        self.q = s.q;
        self.finger = s.finger;
        self.held = s.held;
        self.step = s.step;
        self.cube_start.clone_from(&s.cube_start);
        if let Some(snap) = &s.physics {
            self.world.sets.clone_from(snap);
            self.synced = s.synced;
            return Ok(());
        }
        self.world.sets.clone_from(&self.pristine);
        for i in 0..n {
            let p = s.cube_poses[i];
            let iso = Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(p[6], p[3], p[4], p[5])),
            );
            let v = s.cube_velocities[i];
            let held_here = s.held.map(|h| h.cube.index()) == Some(i);
            let b = &mut self.world.sets.bodies[self.cubes[i].0];
            b.set_position(to_pose(&iso), false);
            if held_here {
                b.set_body_type(RigidBodyType::KinematicPositionBased, false);
            }
            b.set_linvel(to_vec(&Vector3::new(v[0], v[1], v[2])), false);
            b.set_angvel(to_vec(&Vector3::new(v[3], v[4], v[5])), false);
            if s.cube_sleeping[i] {
                b.sleep();
            }
        }
        self.teleport_arm();
        Ok(())
    }
}
