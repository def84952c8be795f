//! The two-block task's observation, with robosuite/robomimic key names.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The two cubes. `Red` is index 0 (`cubeA`), `Green` index 1 (`cubeB`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cube {
    /// Red cube, `cubeA`, on the robot's left (+y).
    Red,
    /// Green cube, `cubeB`, on the robot's right (−y).
    Green,
}

impl Cube {
    /// Both cubes in index order.
    pub const ALL: [Cube; 2] = [Cube::Red, Cube::Green];

    /// 0 for red, 1 for green.
    pub fn index(self) -> usize {
        match self {
            Cube::Red => 0,
            Cube::Green => 1,
        }
    }

    /// The cube with index `i` (0 or 1).
    pub fn from_index(i: usize) -> Option<Cube> {
        match i {
            0 => Some(Cube::Red),
            1 => Some(Cube::Green),
            _ => None,
        }
    }
}

/// Observation of one cube (world frame).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct CubeObs {
    /// Centre position (m).
    pub pos: [f64; 3],
    /// Orientation quaternion `[x, y, z, w]`.
    pub quat: [f64; 4],
    /// `robot0_eef_pos − pos` (robosuite's `gripper_to_cube*` convention).
    pub gripper_to_cube: [f64; 3],
}

/// Observation, world frame (robosuite's: table top at z = 0.8).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub struct Obs {
    /// TCP (fingertip centre) position.
    pub robot0_eef_pos: [f64; 3],
    /// TCP orientation `[x, y, z, w]`.
    pub robot0_eef_quat: [f64; 4],
    /// Finger joints `[q, −q]` (robosuite's Panda gripper: 0…0.04 and −0.04…0).
    pub robot0_gripper_qpos: [f64; 2],
    /// `[red (cubeA), green (cubeB)]`.
    pub cubes: [CubeObs; 2],
}

/// Length of [`Obs::to_flat`].
pub const OBS_DIM: usize = 29;

/// Key → index range of the flat observation (robosuite Stack-style keys).
pub const OBS_LAYOUT: &[(&str, Range<usize>)] = &[
    ("robot0_eef_pos", 0..3),
    ("robot0_eef_quat", 3..7),
    ("robot0_gripper_qpos", 7..9),
    ("cubeA_pos", 9..12),
    ("cubeA_quat", 12..16),
    ("gripper_to_cubeA", 16..19),
    ("cubeB_pos", 19..22),
    ("cubeB_quat", 22..26),
    ("gripper_to_cubeB", 26..29),
];

/// The index range of `key` in the flat observation.
pub fn obs_range(key: &str) -> Option<Range<usize>> {
    OBS_LAYOUT
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, r)| r.clone())
}

impl Obs {
    /// Writes the flat vector into `out` (length [`OBS_DIM`]).
    pub fn write_flat(&self, out: &mut [f64; OBS_DIM]) {
        out[0..3].copy_from_slice(&self.robot0_eef_pos);
        out[3..7].copy_from_slice(&self.robot0_eef_quat);
        out[7..9].copy_from_slice(&self.robot0_gripper_qpos);
        for (c, base) in self.cubes.iter().zip([9, 19]) {
            out[base..base + 3].copy_from_slice(&c.pos);
            out[base + 3..base + 7].copy_from_slice(&c.quat);
            out[base + 7..base + 10].copy_from_slice(&c.gripper_to_cube);
        }
    }

    /// The flat vector laid out as [`OBS_LAYOUT`].
    pub fn to_flat(&self) -> Vec<f64> {
        let mut out = [0.0; OBS_DIM];
        self.write_flat(&mut out);
        out.to_vec()
    }

    /// Inverse of [`Obs::to_flat`]; checks length and finiteness.
    pub fn from_flat(v: &[f64]) -> Result<Obs> {
        if v.len() != OBS_DIM {
            return Err(Error::WrongLength {
                what: "flat observation",
                expected: OBS_DIM,
                found: v.len(),
            });
        }
        if let Some((i, &x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(Error::NonFinite {
                what: "flat observation",
                index: i,
                value: x,
            });
        }
        let a3 = |r: Range<usize>| -> [f64; 3] { [v[r.start], v[r.start + 1], v[r.start + 2]] };
        let a4 = |s: usize| -> [f64; 4] { [v[s], v[s + 1], v[s + 2], v[s + 3]] };
        let cube = |b: usize| CubeObs {
            pos: a3(b..b + 3),
            quat: a4(b + 3),
            gripper_to_cube: a3(b + 7..b + 10),
        };
        Ok(Obs {
            robot0_eef_pos: a3(0..3),
            robot0_eef_quat: a4(3),
            robot0_gripper_qpos: [v[7], v[8]],
            cubes: [cube(9), cube(19)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_contiguous_and_round_trips() {
        let mut end = 0;
        for (_, r) in OBS_LAYOUT {
            assert_eq!(r.start, end);
            end = r.end;
        }
        assert_eq!(end, OBS_DIM);
        let v: Vec<f64> = (0..OBS_DIM).map(|i| i as f64 * 0.5).collect();
        let o = Obs::from_flat(&v).unwrap();
        assert_eq!(o.to_flat(), v);
        assert_eq!(o.cubes[1].pos[0], v[obs_range("cubeB_pos").unwrap().start]);
        assert!(Obs::from_flat(&v[..5]).is_err());
    }
}
