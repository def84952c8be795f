//! The pick task's observation (two to five cubes), with robosuite/robomimic key names.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The cubes of the pick scene, in index order: `Red` is index 0 (`cubeA`), `Green` 1 (`cubeB`),
/// then `Blue` (`cubeC`), `Yellow` (`cubeD`) and `Purple` (`cubeE`) for scenes of three to five
/// cubes ([`TwoBlockConfig::layout`](crate::TwoBlockConfig::layout)). The default scene has the
/// first two.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cube {
    /// Red cube, `cubeA`, index 0: on the robot's left (+y) in the default scene.
    Red,
    /// Green cube, `cubeB`, index 1: on the robot's right (−y) in the default scene.
    Green,
    /// Blue cube, `cubeC`, index 2.
    Blue,
    /// Yellow cube, `cubeD`, index 3.
    Yellow,
    /// Purple cube, `cubeE`, index 4.
    Purple,
}

/// The most cubes a scene holds.
pub const MAX_CUBES: usize = 5;

/// The fewest cubes a scene holds.
pub const MIN_CUBES: usize = 2;

impl Cube {
    /// Every cube colour in index order (a scene of `n` cubes has [`Cube::first`]`(n)`).
    pub const ALL: [Cube; MAX_CUBES] = [
        Cube::Red,
        Cube::Green,
        Cube::Blue,
        Cube::Yellow,
        Cube::Purple,
    ];

    /// The cubes of a scene of `n` cubes, in index order (`n` is capped at [`MAX_CUBES`]).
    pub fn first(n: usize) -> &'static [Cube] {
        &Self::ALL[..n.min(MAX_CUBES)]
    }

    /// The index: 0 for red, 1 for green, … 4 for purple.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The cube with index `i` (0 ..= 4).
    pub fn from_index(i: usize) -> Option<Cube> {
        Self::ALL.get(i).copied()
    }

    /// Its colour's name: `"red"`, `"green"`, `"blue"`, `"yellow"`, `"purple"`.
    pub fn colour_name(self) -> &'static str {
        ["red", "green", "blue", "yellow", "purple"][self as usize]
    }

    /// Its colour as drawn in figures and on the study pages (sRGB).
    pub fn rgb(self) -> [u8; 3] {
        [
            [220, 40, 40],
            [40, 170, 60],
            [40, 90, 220],
            [230, 190, 30],
            [140, 60, 180],
        ][self as usize]
    }

    /// The robosuite-style letter of its observation keys: `A` for red, `B` for green, … `E`.
    pub fn letter(self) -> char {
        (b'A' + self as u8) as char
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

/// The observed cubes of one observation, in index order: a fixed-capacity set of
/// 2 ..= [`MAX_CUBES`] [`CubeObs`] (`Copy`, no allocation), read as a slice (`obs.cubes[k]`,
/// `obs.cubes.iter()`, `obs.cubes.len()`). It serialises as the sequence of its cubes, so a
/// two-cube observation's JSON is that of `[CubeObs; 2]`.
#[derive(Clone, Copy)]
pub struct CubeObsSet {
    cubes: [CubeObs; MAX_CUBES],
    len: usize,
}

impl CubeObsSet {
    /// `n` zeroed cubes; `n` outside 2 ..= [`MAX_CUBES`] is an error.
    pub fn zeroed(n: usize) -> Result<Self> {
        check_cube_count("cubes", n)?;
        Ok(Self {
            cubes: [CubeObs::default(); MAX_CUBES],
            len: n,
        })
    }

    /// The cubes of `cubes`; a count outside 2 ..= [`MAX_CUBES`] is an error.
    pub fn from_slice(cubes: &[CubeObs]) -> Result<Self> {
        let mut s = Self::zeroed(cubes.len())?;
        s.cubes[..cubes.len()].copy_from_slice(cubes);
        Ok(s)
    }
}

impl From<[CubeObs; 2]> for CubeObsSet {
    fn from(c: [CubeObs; 2]) -> Self {
        let mut cubes = [CubeObs::default(); MAX_CUBES];
        cubes[..2].copy_from_slice(&c);
        Self { cubes, len: 2 }
    }
}

impl Default for CubeObsSet {
    /// Two zeroed cubes (the default scene).
    fn default() -> Self {
        [CubeObs::default(); 2].into()
    }
}

impl std::ops::Deref for CubeObsSet {
    type Target = [CubeObs];
    fn deref(&self) -> &[CubeObs] {
        &self.cubes[..self.len]
    }
}

impl std::ops::DerefMut for CubeObsSet {
    fn deref_mut(&mut self) -> &mut [CubeObs] {
        &mut self.cubes[..self.len]
    }
}

impl PartialEq for CubeObsSet {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl std::fmt::Debug for CubeObsSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl Serialize for CubeObsSet {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        (**self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for CubeObsSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Vec::<CubeObs>::deserialize(d)?;
        Self::from_slice(&v).map_err(serde::de::Error::custom)
    }
}

/// `n` cubes in 2 ..= [`MAX_CUBES`], else [`Error::CubeCount`] naming `field`.
pub(crate) fn check_cube_count(field: &'static str, n: usize) -> Result<()> {
    if (MIN_CUBES..=MAX_CUBES).contains(&n) {
        Ok(())
    } else {
        Err(Error::CubeCount {
            field,
            min: MIN_CUBES,
            max: MAX_CUBES,
            found: n,
        })
    }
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
    /// Every cube in index order: `[red (cubeA), green (cubeB), …]`.
    pub cubes: CubeObsSet,
}

/// Length of [`Obs::to_flat`] in the default two-cube scene (= [`obs_dim`]`(2)`).
pub const OBS_DIM: usize = 29;

/// Length of [`Obs::to_flat`] with `n_cubes` cubes: 9 robot entries and 10 per cube.
pub const fn obs_dim(n_cubes: usize) -> usize {
    9 + 10 * n_cubes
}

/// Key → index range of the flat observation of the default two-cube scene (robosuite
/// Stack-style keys; = [`obs_layout`]`(2)`).
pub const OBS_LAYOUT: &[(&str, Range<usize>)] = OBS_LAYOUT_MAX.split_at(3 + 3 * 2).0;

/// The layout of [`MAX_CUBES`] cubes: [`OBS_LAYOUT`] with `cubeC` … `cubeE` appended.
const OBS_LAYOUT_MAX: &[(&str, Range<usize>)] = &[
    ("robot0_eef_pos", 0..3),
    ("robot0_eef_quat", 3..7),
    ("robot0_gripper_qpos", 7..9),
    ("cubeA_pos", 9..12),
    ("cubeA_quat", 12..16),
    ("gripper_to_cubeA", 16..19),
    ("cubeB_pos", 19..22),
    ("cubeB_quat", 22..26),
    ("gripper_to_cubeB", 26..29),
    ("cubeC_pos", 29..32),
    ("cubeC_quat", 32..36),
    ("gripper_to_cubeC", 36..39),
    ("cubeD_pos", 39..42),
    ("cubeD_quat", 42..46),
    ("gripper_to_cubeD", 46..49),
    ("cubeE_pos", 49..52),
    ("cubeE_quat", 52..56),
    ("gripper_to_cubeE", 56..59),
];

/// Key → index range of the flat observation with `n_cubes` cubes (capped at [`MAX_CUBES`]):
/// the robot's three keys, then per cube `k` (letter [`Cube::letter`]) `cube{L}_pos`,
/// `cube{L}_quat`, `gripper_to_cube{L}`. A scene's layout is a prefix of a larger one's, so a
/// key's range never depends on the count.
pub fn obs_layout(n_cubes: usize) -> &'static [(&'static str, Range<usize>)] {
    &OBS_LAYOUT_MAX[..3 + 3 * n_cubes.min(MAX_CUBES)]
}

/// The index range of `key` in the flat observation (of any scene that has the key's cube).
pub fn obs_range(key: &str) -> Option<Range<usize>> {
    OBS_LAYOUT_MAX
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, r)| r.clone())
}

impl Obs {
    /// The flat length, [`obs_dim`]`(self.cubes.len())`.
    pub fn flat_len(&self) -> usize {
        obs_dim(self.cubes.len())
    }

    /// Writes the flat vector, laid out as [`obs_layout`]`(self.cubes.len())`, into the first
    /// [`Self::flat_len`] entries of `out`.
    ///
    /// # Panics
    /// If `out` is shorter than [`Self::flat_len`].
    pub fn write_flat(&self, out: &mut [f64]) {
        out[0..3].copy_from_slice(&self.robot0_eef_pos);
        out[3..7].copy_from_slice(&self.robot0_eef_quat);
        out[7..9].copy_from_slice(&self.robot0_gripper_qpos);
        for (k, c) in self.cubes.iter().enumerate() {
            let base = 9 + 10 * k;
            out[base..base + 3].copy_from_slice(&c.pos);
            out[base + 3..base + 7].copy_from_slice(&c.quat);
            out[base + 7..base + 10].copy_from_slice(&c.gripper_to_cube);
        }
    }

    /// The flat vector laid out as [`obs_layout`]`(self.cubes.len())` ([`OBS_LAYOUT`] for two
    /// cubes).
    pub fn to_flat(&self) -> Vec<f64> {
        let mut out = [0.0; obs_dim(MAX_CUBES)];
        self.write_flat(&mut out);
        out[..self.flat_len()].to_vec()
    }

    /// Inverse of [`Obs::to_flat`]; the cube count is read from the length
    /// ([`obs_dim`]`(n)` for `n` in 2 ..= [`MAX_CUBES`]; any other length is
    /// [`Error::WrongLength`] expecting [`OBS_DIM`], the default scene's). Checks finiteness.
    pub fn from_flat(v: &[f64]) -> Result<Obs> {
        let n = v.len().saturating_sub(9) / 10;
        if !(MIN_CUBES..=MAX_CUBES).contains(&n) || v.len() != obs_dim(n) {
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
        let mut cubes = CubeObsSet::zeroed(n)?;
        for (k, c) in cubes.iter_mut().enumerate() {
            let b = 9 + 10 * k;
            *c = CubeObs {
                pos: a3(b..b + 3),
                quat: a4(b + 3),
                gripper_to_cube: a3(b + 7..b + 10),
            };
        }
        Ok(Obs {
            robot0_eef_pos: a3(0..3),
            robot0_eef_quat: a4(3),
            robot0_gripper_qpos: [v[7], v[8]],
            cubes,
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

    #[test]
    fn layouts_of_every_count_extend_the_two_cube_one() {
        assert_eq!(obs_layout(2), OBS_LAYOUT);
        for n in MIN_CUBES..=MAX_CUBES {
            let l = obs_layout(n);
            assert_eq!(l.len(), 3 + 3 * n);
            let mut end = 0;
            for (_, r) in l {
                assert_eq!(r.start, end);
                end = r.end;
            }
            assert_eq!(end, obs_dim(n));
            for (k, cube) in Cube::first(n).iter().enumerate() {
                assert_eq!(cube.index(), k);
                assert_eq!(Cube::from_index(k), Some(*cube));
                let key = format!("cube{}_pos", cube.letter());
                assert_eq!(obs_range(&key), Some(9 + 10 * k..12 + 10 * k));
                assert!(
                    l.iter()
                        .any(|(name, _)| *name == format!("gripper_to_cube{}", cube.letter()))
                );
            }
            let v: Vec<f64> = (0..obs_dim(n)).map(|i| i as f64 * 0.25).collect();
            let o = Obs::from_flat(&v).unwrap();
            assert_eq!(o.cubes.len(), n);
            assert_eq!(o.to_flat(), v);
            let json = serde_json::to_string(&o).unwrap();
            assert_eq!(serde_json::from_str::<Obs>(&json).unwrap(), o);
        }
        assert!(Obs::from_flat(&[0.0; 19]).is_err());
        assert!(Obs::from_flat(&[0.0; 69]).is_err());
        assert!(Obs::from_flat(&[0.0; 30]).is_err());
        assert_eq!(Cube::from_index(5), None);
    }

    #[test]
    fn two_cube_set_serialises_as_the_array_did() {
        let c = CubeObs {
            pos: [1.0, 2.0, 3.0],
            quat: [0.0, 0.0, 0.0, 1.0],
            gripper_to_cube: [0.5, -0.5, 0.25],
        };
        let arr = [c, CubeObs::default()];
        let set: CubeObsSet = arr.into();
        assert_eq!(
            serde_json::to_string(&set).unwrap(),
            serde_json::to_string(&arr).unwrap()
        );
        assert!(serde_json::from_str::<CubeObsSet>("[]").is_err());
        assert!(matches!(
            CubeObsSet::zeroed(6),
            Err(Error::CubeCount {
                min: 2,
                max: 5,
                found: 6,
                ..
            })
        ));
    }
}
