//! [`Demo`]: one demonstration (`data/demo_<i>`), its validation and the Eq. 8 episode it holds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, bad_value, check_finite};
use crate::matrix::Matrix;

/// The observation key holding the end-effector position (the path Eq. 8 scores).
pub const EEF_POS_KEY: &str = "robot0_eef_pos";

/// The observation keys holding the two cubes' positions (robosuite Stack's names): index 0 is
/// cubeA (red), index 1 cubeB (green), the same indices as [`Demo::target`].
pub const CUBE_POS_KEYS: [&str; 2] = ["cubeA_pos", "cubeB_pos"];

/// What GLMM Eq. 8 scores in a demo ([`Demo::eq8_episode`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Eq8Episode {
    /// The end-effector path: every `obs/robot0_eef_pos` row.
    pub path: Vec<[f64; 3]>,
    /// The goals: the cubes' start positions ([`Demo::cube_starts`]).
    pub goals: [[f64; 3]; 2],
    /// g*: the commanded target cube (0 or 1).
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
    /// The commanded target cube (0 = red = cubeA, 1 = green = cubeB), attribute `target`.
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

    /// The cubes' start positions: row 0 of `obs/cubeA_pos` and `obs/cubeB_pos`
    /// ([`CUBE_POS_KEYS`]), the goals of the demo's Eq. 8 score.
    ///
    /// # Errors
    /// [`Error::MissingKey`] for an absent key, [`Error::LengthMismatch`] if it is not 3 wide,
    /// [`Error::BadValue`] if it has no rows.
    pub fn cube_starts(&self) -> Result<[[f64; 3]; 2]> {
        let mut out = [[0.0; 3]; 2];
        for (o, key) in out.iter_mut().zip(CUBE_POS_KEYS) {
            let r = self.obs_3(key)?.row(0).ok_or_else(|| {
                bad_value(
                    Path::new(""),
                    Some(self.name.clone()),
                    &self.key(&format!("obs/{key}")),
                    "no rows".into(),
                )
            })?;
            *o = [r[0], r[1], r[2]];
        }
        Ok(out)
    }

    /// The demo as an Eq. 8 episode ([`Eq8Episode`]): every `obs/robot0_eef_pos` row (the
    /// observation before each action), the cubes' start positions ([`Self::cube_starts`]) and
    /// the commanded target (the `target` attribute, 0 or 1).
    ///
    /// # Errors
    /// As [`Self::cube_starts`] for `obs/robot0_eef_pos` too; [`Error::MissingKey`] without a
    /// `target` attribute, [`Error::BadValue`] for a target other than 0 or 1.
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
        if target >= goals.len() {
            return Err(bad_value(
                Path::new(""),
                Some(self.name.clone()),
                &self.key("target"),
                format!("{target} is not a cube index (0 or 1)"),
            ));
        }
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
        let e = d.eq8_episode().unwrap();
        assert_eq!(e.path, d.eef_path().unwrap());
        assert_eq!((e.goals, e.target), (goals, 1));
    }

    #[test]
    fn eq8_episode_errors_name_the_key() {
        let mut d = demo();
        d.target = None;
        assert!(
            matches!(d.eq8_episode(), Err(Error::MissingKey { key, .. }) if key == "data/demo_4/target")
        );
        d.target = Some(2);
        assert!(
            matches!(d.eq8_episode(), Err(Error::BadValue { key, .. }) if key == "data/demo_4/target")
        );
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
