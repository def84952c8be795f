//! [`Demo`]: one demonstration (`data/demo_<i>`), its validation and the Eq. 8 episode it holds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, bad_value, check_finite};
use crate::matrix::Matrix;

/// The observation key holding the end-effector position (the path Eq. 8 scores).
pub const EEF_POS_KEY: &str = "robot0_eef_pos";

/// The observation keys holding the two cubes' positions (robosuite Stack's names): index 0 is
/// cubeA (red), index 1 cubeB (green), the same indices as [`Demo::target`]. The first two of
/// [`cube_pos_key`]'s keys.
pub const CUBE_POS_KEYS: [&str; 2] = ["cubeA_pos", "cubeB_pos"];

/// The most cubes a dataset's observation keys name (`cubeA` … `cubeE`, as glmm-sim's scene).
pub const MAX_CUBES: usize = 5;

/// `cube{L}_pos` for L = A … E: glmm-sim's `obs_layout(n)` names (robosuite Stack's, with the
/// letters continued past cubeB).
const ALL_CUBE_POS_KEYS: [&str; MAX_CUBES] = [
    "cubeA_pos",
    "cubeB_pos",
    "cubeC_pos",
    "cubeD_pos",
    "cubeE_pos",
];

/// The observation key of cube `k`'s position: `cubeA_pos` for 0 (red), `cubeB_pos` for 1
/// (green), then `cubeC_pos` … `cubeE_pos` (glmm-sim's names); `None` for `k ≥` [`MAX_CUBES`].
/// Index `k` is also the value of [`Demo::target`] that commands that cube.
pub fn cube_pos_key(k: usize) -> Option<&'static str> {
    ALL_CUBE_POS_KEYS.get(k).copied()
}

/// The number of cubes a set of obs keys names: how many of `cubeA_pos`, `cubeB_pos`, … are
/// present from the first on. A gap (`cubeC_pos` without `cubeB_pos`) is `Err((k, key))`: the
/// first missing index and a key present after it.
pub(crate) fn count_cubes<'a>(
    keys: impl IntoIterator<Item = &'a str> + Clone,
) -> std::result::Result<usize, (usize, &'static str)> {
    let has = |key: &str| keys.clone().into_iter().any(|k| k == key);
    let n = ALL_CUBE_POS_KEYS.iter().take_while(|k| has(k)).count();
    match ALL_CUBE_POS_KEYS[n.min(MAX_CUBES)..]
        .iter()
        .find(|k| has(k))
    {
        Some(k) => Err((n, k)),
        None => Ok(n),
    }
}

/// What GLMM Eq. 8 scores in a demo ([`Demo::eq8_episode`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Eq8Episode {
    /// The end-effector path: every `obs/robot0_eef_pos` row.
    pub path: Vec<[f64; 3]>,
    /// The goals: the cubes' start positions ([`Demo::cube_starts`]), one per cube.
    pub goals: Vec<[f64; 3]>,
    /// g*: the commanded target cube (`0 .. goals.len()`).
    pub target: usize,
}

/// One demonstration: `T` time steps of observations, actions, rewards and dones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Demo {
    /// Group name under `data/`, e.g. `demo_0`.
    pub name: String,
    /// Observation key → `T × dim` matrix.
    pub obs: BTreeMap<String, Matrix>,
    /// `next_obs/<key>`: the observation after each action (robomimic's loader reads it unless
    /// `hdf5_load_next_obs` is off). `None` when the file has no `next_obs` group.
    pub next_obs: Option<BTreeMap<String, Matrix>>,
    /// `T × A` actions (A = 4 for the two-block task).
    pub actions: Matrix,
    /// `T` rewards.
    pub rewards: Vec<f64>,
    /// `T` done flags.
    pub dones: Vec<bool>,
    /// The commanded target cube (0 = red = cubeA, 1 = green = cubeB, `k` = [`cube_pos_key`]`(k)`),
    /// attribute `target`.
    pub target: Option<usize>,
    /// The seed passed to the simulator's `reset` for this demo, attribute `reset_seed`.
    pub reset_seed: Option<u64>,
    /// The demonstrator's approach mode, attribute `mode`.
    pub mode: Option<String>,
}

impl Demo {
    /// Number of time steps `T` (= rows of `actions`; robomimic's `num_samples`).
    pub fn num_samples(&self) -> usize {
        self.actions.n_rows()
    }

    /// The end-effector path (`obs/robot0_eef_pos` rows), if that key is present with width 3.
    pub fn eef_path(&self) -> Option<Vec<[f64; 3]>> {
        let m = self.obs.get(EEF_POS_KEY)?;
        (m.dim() == 3).then(|| m.rows().map(|r| [r[0], r[1], r[2]]).collect())
    }

    /// The number of cubes the demo's obs keys name ([`cube_pos_key`]: `cubeA_pos`, `cubeB_pos`,
    /// … present from the first on; 0 for a file of another task).
    ///
    /// # Errors
    /// [`Error::BadValue`] naming the key for a gap (`cubeC_pos` without `cubeB_pos`).
    pub fn n_cubes(&self) -> Result<usize> {
        self.n_cubes_in(Path::new(""))
    }

    pub(crate) fn n_cubes_in(&self, file: &Path) -> Result<usize> {
        count_cubes(self.obs.keys().map(String::as_str))
            .map_err(|(k, key)| cube_gap(file, &self.name, k, key))
    }

    /// The cubes' start positions: row 0 of `obs/cubeA_pos`, `obs/cubeB_pos`, … for each of the
    /// demo's [`Self::n_cubes`] cubes (at least two), the goals of the demo's Eq. 8 score.
    ///
    /// # Errors
    /// [`Error::MissingKey`] for an absent `cubeA_pos` or `cubeB_pos`, [`Error::LengthMismatch`]
    /// if a key is not 3 wide, [`Error::BadValue`] if it has no rows or the keys have a gap.
    pub fn cube_starts(&self) -> Result<Vec<[f64; 3]>> {
        let n = self.n_cubes()?;
        if n < 2 {
            return Err(Error::MissingKey {
                file: PathBuf::new(),
                demo: Some(self.name.clone()),
                key: self.key(&format!("obs/{}", ALL_CUBE_POS_KEYS[n])),
            });
        }
        ALL_CUBE_POS_KEYS[..n]
            .iter()
            .map(|key| {
                let r = self.obs_3(key)?.row(0).ok_or_else(|| {
                    bad_value(
                        Path::new(""),
                        Some(self.name.clone()),
                        &self.key(&format!("obs/{key}")),
                        "no rows".into(),
                    )
                })?;
                Ok([r[0], r[1], r[2]])
            })
            .collect()
    }

    /// The demo as an Eq. 8 episode ([`Eq8Episode`]): every `obs/robot0_eef_pos` row (the
    /// observation before each action), the cubes' start positions ([`Self::cube_starts`]) and
    /// the commanded target (the `target` attribute, below the number of cubes).
    ///
    /// # Errors
    /// As [`Self::cube_starts`] for `obs/robot0_eef_pos` too; [`Error::MissingKey`] without a
    /// `target` attribute, [`Error::TargetOutOfRange`] for a target that is not a cube index.
    pub fn eq8_episode(&self) -> Result<Eq8Episode> {
        let path = self
            .obs_3(EEF_POS_KEY)?
            .rows()
            .map(|r| [r[0], r[1], r[2]])
            .collect();
        let goals = self.cube_starts()?;
        let target = self.target.ok_or_else(|| Error::MissingKey {
            file: PathBuf::new(),
            demo: Some(self.name.clone()),
            key: self.key("target"),
        })?;
        check_target(Path::new(""), &self.name, target, goals.len())?;
        Ok(Eq8Episode {
            path,
            goals,
            target,
        })
    }

    /// `data/<name>/<k>`.
    fn key(&self, k: &str) -> String {
        format!("data/{}/{k}", self.name)
    }

    /// `obs/<key>`, which must be 3 wide.
    fn obs_3(&self, key: &str) -> Result<&Matrix> {
        let k = self.key(&format!("obs/{key}"));
        let m = self.obs.get(key).ok_or_else(|| Error::MissingKey {
            file: PathBuf::new(),
            demo: Some(self.name.clone()),
            key: k.clone(),
        })?;
        if m.dim() != 3 {
            return Err(Error::LengthMismatch {
                file: PathBuf::new(),
                demo: Some(self.name.clone()),
                key: k,
                what: "columns",
                expected: 3,
                found: m.dim(),
            });
        }
        Ok(m)
    }

    /// Checks the demo is writable: a valid name, `T ≥ 1`, every obs key, `rewards` and `dones`
    /// of length `T`, non-zero widths, finite values.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Path::new(""))
    }

    pub(crate) fn validate_in(&self, file: &Path) -> Result<()> {
        let demo = Some(self.name.clone());
        if self.name.is_empty()
            || !self.name.is_ascii()
            || self.name.contains(['/', '.'])
            || self.name.chars().any(|c| c.is_ascii_control())
        {
            return Err(bad_value(
                file,
                demo,
                "name",
                format!(
                    "demo name {:?} must be non-empty printable ASCII without '/' or '.'",
                    self.name
                ),
            ));
        }
        let t = self.num_samples();
        let key = |k: &str| format!("data/{}/{k}", self.name);
        if t == 0 {
            return Err(bad_value(
                file,
                demo,
                &key("actions"),
                "a demo needs at least one time step".into(),
            ));
        }
        if self.actions.dim() == 0 {
            return Err(bad_value(
                file,
                demo,
                &key("actions"),
                "row width is 0".into(),
            ));
        }
        check_finite(
            file,
            &self.name,
            &key("actions"),
            self.actions.dim(),
            self.actions.as_slice(),
        )?;
        let len_err = |k: String, found: usize| Error::LengthMismatch {
            file: file.to_path_buf(),
            demo: Some(self.name.clone()),
            key: k,
            what: "rows",
            expected: t,
            found,
        };
        if self.rewards.len() != t {
            return Err(len_err(key("rewards"), self.rewards.len()));
        }
        check_finite(file, &self.name, &key("rewards"), 1, &self.rewards)?;
        if self.dones.len() != t {
            return Err(len_err(key("dones"), self.dones.len()));
        }
        if self.obs.is_empty() {
            return Err(Error::MissingKey {
                file: file.to_path_buf(),
                demo,
                key: key("obs/<any key>"),
            });
        }
        let next = self
            .next_obs
            .iter()
            .flatten()
            .map(|(k, m)| ("next_obs", k, m));
        for (group, k, m) in self.obs.iter().map(|(k, m)| ("obs", k, m)).chain(next) {
            let ok = key(&format!("{group}/{k}"));
            if k.is_empty() || k.contains(['/', '.']) || !k.is_ascii() {
                return Err(bad_value(
                    file,
                    demo,
                    &ok,
                    "obs key must be non-empty ASCII without '/' or '.'".into(),
                ));
            }
            if m.dim() == 0 {
                return Err(bad_value(file, demo, &ok, "row width is 0".into()));
            }
            if m.n_rows() != t {
                return Err(len_err(ok, m.n_rows()));
            }
            check_finite(file, &self.name, &ok, m.dim(), m.as_slice())?;
        }
        if let Some(mode) = &self.mode
            && mode.contains('\0')
        {
            return Err(bad_value(
                file,
                demo,
                &key("mode"),
                "contains a NUL byte".into(),
            ));
        }
        Ok(())
    }
}

/// [`Error::TargetOutOfRange`] unless `target < n_cubes`.
pub(crate) fn check_target(file: &Path, demo: &str, target: usize, n_cubes: usize) -> Result<()> {
    if target < n_cubes {
        return Ok(());
    }
    Err(Error::TargetOutOfRange {
        file: file.to_path_buf(),
        demo: demo.to_string(),
        target,
        n_cubes,
    })
}

/// The error of a gap in the cube keys: cube `k`'s key missing, `present` (a later one) there.
pub(crate) fn cube_gap(file: &Path, demo: &str, k: usize, present: &str) -> Error {
    bad_value(
        file,
        Some(demo.to_string()),
        &format!("data/{demo}/obs/{present}"),
        format!(
            "present without `{}`: cube keys must be cubeA_pos, cubeB_pos, ... from the first on",
            ALL_CUBE_POS_KEYS[k]
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> Demo {
        let m = |rows: &[[f64; 3]]| Matrix::from_rows(3, rows).unwrap();
        Demo {
            name: "demo_4".into(),
            obs: BTreeMap::from([
                (
                    EEF_POS_KEY.to_string(),
                    m(&[[0.0, 0.0, 1.0], [0.1, 0.0, 0.9]]),
                ),
                (
                    "cubeA_pos".to_string(),
                    m(&[[0.5, 0.1, 0.8], [9.0, 9.0, 9.0]]),
                ),
                (
                    "cubeB_pos".to_string(),
                    m(&[[0.5, -0.1, 0.8], [9.0, 9.0, 9.0]]),
                ),
            ]),
            next_obs: None,
            actions: Matrix::from_rows(4, &[[0.0; 4], [0.0; 4]]).unwrap(),
            rewards: vec![0.0, 1.0],
            dones: vec![false, true],
            target: Some(1),
            reset_seed: None,
            mode: None,
        }
    }

    #[test]
    fn cube_starts_and_eq8_episode() {
        let d = demo();
        let goals = [[0.5, 0.1, 0.8], [0.5, -0.1, 0.8]];
        assert_eq!(d.cube_starts().unwrap(), goals);
        assert_eq!(d.n_cubes().unwrap(), 2);
        let e = d.eq8_episode().unwrap();
        assert_eq!(e.path, d.eef_path().unwrap());
        assert_eq!((e.goals, e.target), (goals.to_vec(), 1));
    }

    #[test]
    fn eq8_episode_errors_name_the_key() {
        let mut d = demo();
        d.target = None;
        assert!(
            matches!(d.eq8_episode(), Err(Error::MissingKey { key, .. }) if key == "data/demo_4/target")
        );
        d.target = Some(2);
        assert!(matches!(
            d.eq8_episode(),
            Err(Error::TargetOutOfRange { demo, target: 2, n_cubes: 2, .. }) if demo == "demo_4"
        ));
        let mut d = demo();
        d.obs.remove("cubeB_pos");
        assert!(
            matches!(d.cube_starts(), Err(Error::MissingKey { key, .. }) if key == "data/demo_4/obs/cubeB_pos")
        );
        let mut d = demo();
        d.obs.insert(
            "cubeA_pos".into(),
            Matrix::from_rows(2, &[[0.0, 0.0]]).unwrap(),
        );
        assert!(matches!(
            d.cube_starts(),
            Err(Error::LengthMismatch {
                expected: 3,
                found: 2,
                ..
            })
        ));
        let mut d = demo();
        d.obs.insert(EEF_POS_KEY.into(), Matrix::with_dim(2));
        assert!(matches!(d.eq8_episode(), Err(Error::LengthMismatch { .. })));
        let mut d = demo();
        d.obs.insert("cubeA_pos".into(), Matrix::with_dim(3));
        assert!(matches!(d.cube_starts(), Err(Error::BadValue { .. })));
    }
}
