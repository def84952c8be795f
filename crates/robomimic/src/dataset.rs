//! [`Dataset`]: the demos of a file, its `env_args` and its train/valid masks.

use std::collections::BTreeMap;
use std::path::Path;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::demo::Demo;
use crate::error::{Error, Result, bad_value};

/// A robomimic-layout dataset: demos, the environment description and the named splits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// The demos, in robomimic's order (`demo_<i>` sorted by `i`).
    pub demos: Vec<Demo>,
    /// `data.attrs["env_args"]`: robomimic's env metadata (`env_name`, `type`, `env_kwargs`).
    pub env_args: serde_json::Value,
    /// `mask/<split>` → demo names (e.g. `train`, `valid`).
    pub masks: BTreeMap<String, Vec<String>>,
}

impl Dataset {
    /// A dataset of `demos` with `env_args` and no masks.
    pub fn new(demos: Vec<Demo>, env_args: serde_json::Value) -> Self {
        Self {
            demos,
            env_args,
            masks: BTreeMap::new(),
        }
    }

    /// Σ `num_samples` (robomimic's `data.attrs["total"]`).
    pub fn total(&self) -> usize {
        self.demos.iter().map(Demo::num_samples).sum()
    }

    /// The demo called `name`.
    pub fn demo(&self, name: &str) -> Option<&Demo> {
        self.demos.iter().find(|d| d.name == name)
    }

    /// The demos of split `split` (`mask/<split>`), in mask order; `None` if there is no such mask.
    pub fn split(&self, split: &str) -> Option<Vec<&Demo>> {
        let names = self.masks.get(split)?;
        Some(names.iter().filter_map(|n| self.demo(n)).collect())
    }

    /// Sets `mask/train` and `mask/valid` like robomimic's `split_train_val.py`: a seeded
    /// shuffle of the demo names, the first `floor(valid_fraction · n)` go to `valid`, the rest to
    /// `train` (each mask sorted by demo index).
    pub fn split_train_valid(&mut self, valid_fraction: f64, seed: u64) -> Result<()> {
        if !(0.0..=1.0).contains(&valid_fraction) {
            return Err(Error::InvalidConfig {
                field: "valid_fraction",
                reason: format!("{valid_fraction} is not in [0, 1]"),
            });
        }
        let mut idx: Vec<usize> = (0..self.demos.len()).collect();
        idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let n_valid = (valid_fraction * self.demos.len() as f64).floor() as usize;
        let (mut valid, mut train) = (idx[..n_valid].to_vec(), idx[n_valid..].to_vec());
        valid.sort_unstable();
        train.sort_unstable();
        let names = |v: Vec<usize>| {
            v.into_iter()
                .map(|i| self.demos[i].name.clone())
                .collect::<Vec<_>>()
        };
        let (valid, train) = (names(valid), names(train));
        self.masks.insert("valid".into(), valid);
        self.masks.insert("train".into(), train);
        Ok(())
    }

    /// The number of cubes of the dataset's demos ([`Demo::n_cubes`]; 0 without demos or for a
    /// file of another task).
    ///
    /// # Errors
    /// [`Error::InconsistentCubeCount`] naming the first demo whose count differs from the first
    /// demo's, both counts; [`Error::BadValue`] for a gap in a demo's cube keys.
    pub fn n_cubes(&self) -> Result<usize> {
        self.n_cubes_in(Path::new(""))
    }

    fn n_cubes_in(&self, file: &Path) -> Result<usize> {
        let counts = self
            .demos
            .iter()
            .map(|d| Ok((d.name.as_str(), d.n_cubes_in(file)?)));
        consistent_cubes(file, counts)
    }

    /// Checks the dataset is writable: every demo valid ([`Demo::validate`]), unique names, the
    /// same number of cubes in every demo ([`Self::n_cubes`]), masks naming existing demos with
    /// ASCII split names.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Path::new(""))
    }

    pub(crate) fn validate_in(&self, file: &Path) -> Result<()> {
        let mut seen = std::collections::BTreeSet::new();
        for d in &self.demos {
            d.validate_in(file)?;
            if !seen.insert(d.name.as_str()) {
                return Err(bad_value(
                    file,
                    Some(d.name.clone()),
                    "data",
                    format!("duplicate demo name {:?}", d.name),
                ));
            }
        }
        self.n_cubes_in(file)?;
        for (split, names) in &self.masks {
            let key = format!("mask/{split}");
            if split.is_empty() || split.contains(['/', '.']) || !split.is_ascii() {
                return Err(bad_value(
                    file,
                    None,
                    &key,
                    "split name must be non-empty ASCII without '/' or '.'".into(),
                ));
            }
            if let Some(n) = names.iter().find(|n| !seen.contains(n.as_str())) {
                return Err(bad_value(
                    file,
                    None,
                    &key,
                    format!("names demo {n:?}, which is not in data/"),
                ));
            }
        }
        Ok(())
    }
}

/// The common cube count of `(demo, count)` pairs, in order; [`Error::InconsistentCubeCount`]
/// at the first that differs from the first.
pub(crate) fn consistent_cubes<'a>(
    file: &Path,
    counts: impl IntoIterator<Item = Result<(&'a str, usize)>>,
) -> Result<usize> {
    let mut first: Option<(&str, usize)> = None;
    for c in counts {
        let (demo, n) = c?;
        match first {
            None => first = Some((demo, n)),
            Some((first_demo, first_n)) if first_n != n => {
                return Err(Error::InconsistentCubeCount {
                    file: file.to_path_buf(),
                    demo: demo.to_string(),
                    found: n,
                    first_demo: first_demo.to_string(),
                    first: first_n,
                });
            }
            Some(_) => {}
        }
    }
    Ok(first.map_or(0, |(_, n)| n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Matrix;

    #[test]
    fn split_is_seeded_and_partitions() {
        let demo = |i: usize| Demo {
            name: format!("demo_{i}"),
            obs: BTreeMap::from([("k".to_string(), Matrix::from_rows(1, &[[0.0]]).unwrap())]),
            next_obs: None,
            actions: Matrix::from_rows(1, &[[0.0]]).unwrap(),
            rewards: vec![0.0],
            dones: vec![true],
            target: None,
            reset_seed: None,
            mode: None,
        };
        let mut a = Dataset::new((0..20).map(demo).collect(), serde_json::json!({}));
        let mut b = a.clone();
        a.split_train_valid(0.1, 3).unwrap();
        b.split_train_valid(0.1, 3).unwrap();
        assert_eq!(a.masks, b.masks);
        assert_eq!(a.masks["valid"].len(), 2);
        assert_eq!(a.masks["train"].len(), 18);
        assert!(
            a.masks["valid"]
                .iter()
                .all(|n| !a.masks["train"].contains(n))
        );
        assert!(a.split_train_valid(1.5, 0).is_err());
    }
}
