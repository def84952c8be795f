//! Demonstrations in robomimic's HDF5 layout, read and written with a pure-Rust HDF5 library.
//!
//! # Layout
//!
//! ```text
//! /data                      attrs: total (i64, Σ num_samples), env_args (JSON, variable-length UTF-8 string)
//! /data/demo_<i>             attrs: num_samples (i64); ours, optional on read: target (i64), reset_seed (u64), mode (string)
//! /data/demo_<i>/obs/<key>   f64, T × dim (robosuite Stack-style keys: robot0_eef_pos, cubeA_pos, ...)
//! /data/demo_<i>/next_obs/<key>  f64, T × dim, the observation after each action (optional on read)
//! /data/demo_<i>/actions     f64, T × 4 ([dx, dy, dz, grip] in [-1, 1])
//! /data/demo_<i>/rewards     f64, T
//! /data/demo_<i>/dones       i64, T (0/1)
//! /mask/<split>              fixed-length ASCII strings (numpy dtype `S<n>`): demo names, e.g. mask/train, mask/valid
//! ```
//!
//! The commanded target cube is stored as the demo attribute `target` (0 = red = cubeA,
//! 1 = green = cubeB), **not** as an observation key: robomimic's loader only loads the obs keys
//! a config names, so an extra attribute never disturbs a stock config, and a goal-conditioned
//! model builds its one-hot from the attribute. `reset_seed` (the seed passed to
//! `TwoBlockEnv::reset`, so a demo can be replayed) and `mode` (the scripted approach mode) are
//! our extensions too. All three are optional on read (robomimic's own files do not have them).
//!
//! # HDF5 library: `rust-hdf5` 0.7 (pure Rust, no libhdf5)
//!
//! Two pure-Rust crates were tried, `hdf5-pure` 0.47 and `rust-hdf5` 0.7.16. Both write
//! everything above and read what h5py writes with its defaults, but `hdf5-pure` failed on an
//! h5py file written with `libver="latest"` (HDF5 2.0.0 data-layout message v5:
//! `InvalidLayoutVersion(5)`) and aborted the process (allocation of 8·10¹⁴ bytes) on one of 2000
//! randomly truncated / bit-flipped copies of a small h5py file, while `rust-hdf5` read the
//! `libver="latest"` file and returned an error, never a panic or abort, on 2000 corrupted copies
//! of a 3-demo and of a 300-demo h5py file. Hence `rust-hdf5` (features: `deflate` only, so
//! h5py's `compression="gzip"` datasets read).
//!
//! # How the h5py / robomimic compatibility was checked (once, by hand; Python is not a test dependency)
//!
//! With `pip install h5py numpy` (h5py 3.16.0, HDF5 2.0.0), Python 3.11:
//!
//! 1. **Rust → h5py.** A file written by [`Dataset::write_atomic`] (and, for the full set,
//!    `cargo run --release --example make_demos -- --n 280 --seed 0 --out demos.hdf5`) was read
//!    with exactly the accesses robomimic 0.3's `SequenceDataset` and `FileUtils` make:
//!    ```python
//!    import h5py, json, numpy as np
//!    f = h5py.File("demos.hdf5", "r")
//!    env_meta = json.loads(f["data"].attrs["env_args"])             # FileUtils.get_env_metadata_from_dataset
//!    demos = list(f["data"].keys())
//!    inds = np.argsort([int(elem[5:]) for elem in demos])          # SequenceDataset.load_demo_info
//!    n = f["data/demo_0"].attrs["num_samples"]                      # -> numpy.int64
//!    x = f["data/demo_0/obs/robot0_eef_pos"][()]                   # float64 (n, 3)
//!    a_dim = f["data/demo_0/actions"].shape[1]                      # FileUtils.get_shape_metadata_from_dataset: 4
//!    r, d = f["data/demo_0/rewards"][()], f["data/demo_0/dones"][()]
//!    train = [e.decode("utf-8") for e in np.array(f["mask/train"][:])]   # dtype |S<n>, as robomimic writes
//!    assert f["data"].attrs["total"] == sum(f["data/" + k].attrs["num_samples"] for k in demos)
//!    ```
//!    Every access returned the written values (`env_args` as a Python `str`, `num_samples` as
//!    `numpy.int64`, the mask as `|S6`…`|S8` bytes).
//! 2. **robomimic's own loader.** `pip install --no-deps robomimic==0.3.0` plus `tqdm termcolor
//!    psutil tensorboardX imageio`; PyTorch wheels were not reachable, so a 10-line stand-in
//!    package `torch` (just `torch.utils.data.Dataset`, `torch.nn.functional`) was put first on
//!    `sys.path` — the numpy loading path used below never calls torch. Then, on the 280-demo file:
//!    ```python
//!    import robomimic.utils.obs_utils as ObsUtils
//!    from robomimic.utils.dataset import SequenceDataset
//!    keys = ["robot0_eef_pos", "robot0_gripper_qpos", "cubeA_pos", "cubeB_pos", "gripper_to_cubeA"]
//!    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys}})
//!    for fk in [None, "train", "valid"]:
//!        ds = SequenceDataset(hdf5_path="demos.hdf5", obs_keys=keys,
//!                             dataset_keys=("actions", "rewards", "dones"), seq_length=10,
//!                             hdf5_cache_mode="all", filter_by_attribute=fk, load_next_obs=True)
//!        item = ds[0]   # item["actions"].shape == (10, 4), item["obs"]["robot0_eef_pos"].shape == (10, 3)
//!    ```
//!    It loaded 280 / 252 / 28 demos (24 823 / 22 308 / 2 515 sequences). Its default
//!    `load_next_obs=True` is why demos carry `next_obs`: without it the loader raises `KeyError`.
//! 3. **h5py → Rust.** Files written the way robomimic's scripts write them
//!    (`dataset_states_to_obs.py`: `ep.create_dataset("obs/<k>", data=..., compression="gzip")`,
//!    `ep.attrs["num_samples"] = T`, `g.attrs["env_args"] = json.dumps(meta, indent=4)`;
//!    `split_train_val.py`: `f.create_dataset("mask/train", data=np.array(keys, dtype="S"))`),
//!    with 3 and 300 demos under h5py's default `libver` and 20 demos under `libver="latest"`,
//!    were read by [`Dataset::read`] with all values, attributes and masks intact.
//!
//! # Validation
//!
//! Reading checks every key robomimic needs (`data`, `env_args`, `num_samples`, `obs`,
//! `actions`, `rewards`, `dones`), that every per-step array has `num_samples` rows, that
//! `total` (when present) is their sum, that values are finite and that masks name existing
//! demos; each failure is a typed [`Error`] naming the file, the demo and the key. Writing
//! validates the same before touching the disk and is atomic: the file is written to a temporary
//! file in the destination's directory, synced, then renamed over the destination.
//!
//! # Limitations
//!
//! Low-dimensional observations only: an obs dataset of rank > 2 (images) is refused with
//! [`Error::BadValue`]. robomimic's `states` dataset and `model_file` attribute (MuJoCo playback)
//! are neither written nor read. Datasets are written contiguous and uncompressed.

mod error;
pub use error::{Error, Result};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rust_hdf5::{DatatypeMessage, H5File, H5Group, Hdf5Error};
use serde::{Deserialize, Serialize};

/// The observation key holding the end-effector position (the path Eq. 8 scores).
pub const EEF_POS_KEY: &str = "robot0_eef_pos";

/// A row-major `n_rows × dim` matrix of f64: one row per time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Matrix {
    dim: usize,
    values: Vec<f64>,
}

impl Matrix {
    /// A matrix of rows of width `dim` from row-major `values`.
    ///
    /// Errors if `dim` is 0 or `values.len()` is not a multiple of `dim`.
    pub fn new(dim: usize, values: Vec<f64>) -> Result<Self> {
        if dim == 0 {
            return Err(bad_value(
                Path::new(""),
                None,
                "matrix",
                "row width (dim) is 0".into(),
            ));
        }
        if !values.len().is_multiple_of(dim) {
            return Err(Error::LengthMismatch {
                file: PathBuf::new(),
                demo: None,
                key: "matrix".into(),
                what: "a multiple of dim values; values",
                expected: values.len().div_ceil(dim) * dim,
                found: values.len(),
            });
        }
        Ok(Self { dim, values })
    }

    /// An empty matrix with rows of width `dim` (0 is allowed here; [`Demo::validate`] refuses it).
    pub fn with_dim(dim: usize) -> Self {
        Self {
            dim,
            values: Vec::new(),
        }
    }

    /// A matrix from rows, all of width `dim`.
    ///
    /// Errors naming the first row of a different width.
    pub fn from_rows<R: AsRef<[f64]>>(dim: usize, rows: &[R]) -> Result<Self> {
        let mut m = Self::with_dim(dim);
        for (i, r) in rows.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != dim {
                return Err(Error::LengthMismatch {
                    file: PathBuf::new(),
                    demo: None,
                    key: format!("matrix row {i}"),
                    what: "columns",
                    expected: dim,
                    found: r.len(),
                });
            }
            m.values.extend_from_slice(r);
        }
        Ok(m)
    }

    /// Appends one row. Errors if its width is not [`Self::dim`].
    pub fn push_row(&mut self, row: &[f64]) -> Result<()> {
        if row.len() != self.dim {
            return Err(Error::LengthMismatch {
                file: PathBuf::new(),
                demo: None,
                key: format!("matrix row {}", self.n_rows()),
                what: "columns",
                expected: self.dim,
                found: row.len(),
            });
        }
        self.values.extend_from_slice(row);
        Ok(())
    }

    /// Row width.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of rows (time steps).
    pub fn n_rows(&self) -> usize {
        self.values.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Row `i`, or `None` past the end.
    pub fn row(&self, i: usize) -> Option<&[f64]> {
        let start = i.checked_mul(self.dim)?;
        self.values.get(start..start + self.dim)
    }

    /// The rows, in order.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.values.chunks_exact(self.dim.max(1))
    }

    /// All values, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }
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

    /// Checks the demo is writable: a valid name, `T ≥ 1`, every obs key, `rewards` and `dones`
    /// of length `T`, non-zero widths, finite values.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Path::new(""))
    }

    fn validate_in(&self, file: &Path) -> Result<()> {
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

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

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

    /// Checks the dataset is writable: every demo valid ([`Demo::validate`]), unique names, masks
    /// naming existing demos with ASCII split names.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(Path::new(""))
    }

    fn validate_in(&self, file: &Path) -> Result<()> {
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

    /// Writes the dataset to `path` atomically: validate, write a temporary file next to `path`,
    /// sync it, rename it over `path`. On error the destination is untouched and the temporary
    /// file removed.
    pub fn write_atomic(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        self.validate_in(path)?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let file_name = path
            .file_name()
            .ok_or_else(|| bad_value(path, None, "/", "destination has no file name".into()))?
            .to_string_lossy()
            .into_owned();
        let tmp = dir.join(format!(
            ".{file_name}.tmp-{}-{}",
            std::process::id(),
            TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let result = self.write_to(&tmp).and_then(|()| {
            std::fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|source| Error::Io {
                    file: tmp.clone(),
                    action: "sync temporary file".into(),
                    source,
                })?;
            std::fs::rename(&tmp, path).map_err(|source| Error::Io {
                file: path.to_path_buf(),
                action: format!("rename {} over it", tmp.display()),
                source,
            })?;
            // Persist the rename; not every filesystem supports syncing a directory, so a
            // failure here is not an error.
            if let Ok(d) = std::fs::File::open(&dir) {
                let _ = d.sync_all();
            }
            Ok(())
        });
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }

    fn write_to(&self, tmp: &Path) -> Result<()> {
        let h5 = |key: &str, demo: Option<&str>| {
            let key = key.to_string();
            let demo = demo.map(str::to_string);
            move |source| Error::Hdf5 {
                file: tmp.to_path_buf(),
                demo,
                key,
                source: Box::new(source),
            }
        };
        let f = H5File::create(tmp).map_err(h5("/", None))?;
        let data = f.create_group("data").map_err(h5("data", None))?;
        let env_args = serde_json::to_string_pretty(&self.env_args)
            .map_err(|e| bad_value(tmp, None, "data.env_args", format!("cannot serialise: {e}")))?;
        data.set_attr_string("env_args", &env_args)
            .map_err(h5("data.env_args", None))?;
        data.set_attr_numeric("total", &(self.total() as i64))
            .map_err(h5("data.total", None))?;
        for d in &self.demos {
            let name = d.name.as_str();
            let key = |k: &str| format!("data/{name}/{k}");
            let g = data.create_group(name).map_err(h5(&key(""), Some(name)))?;
            let t = d.num_samples();
            g.set_attr_numeric("num_samples", &(t as i64))
                .map_err(h5(&key("num_samples"), Some(name)))?;
            if let Some(target) = d.target {
                g.set_attr_numeric("target", &(target as i64))
                    .map_err(h5(&key("target"), Some(name)))?;
            }
            if let Some(seed) = d.reset_seed {
                g.set_attr_numeric("reset_seed", &seed)
                    .map_err(h5(&key("reset_seed"), Some(name)))?;
            }
            if let Some(mode) = &d.mode {
                g.set_attr_string("mode", mode)
                    .map_err(h5(&key("mode"), Some(name)))?;
            }
            let obs = g.create_group("obs").map_err(h5(&key("obs"), Some(name)))?;
            for (k, m) in &d.obs {
                let ok = key(&format!("obs/{k}"));
                write_f64(&obs, k, &[t, m.dim()], m.as_slice()).map_err(h5(&ok, Some(name)))?;
            }
            if let Some(next_obs) = &d.next_obs {
                let next = g
                    .create_group("next_obs")
                    .map_err(h5(&key("next_obs"), Some(name)))?;
                for (k, m) in next_obs {
                    let ok = key(&format!("next_obs/{k}"));
                    write_f64(&next, k, &[t, m.dim()], m.as_slice())
                        .map_err(h5(&ok, Some(name)))?;
                }
            }
            write_f64(&g, "actions", &[t, d.actions.dim()], d.actions.as_slice())
                .map_err(h5(&key("actions"), Some(name)))?;
            write_f64(&g, "rewards", &[t], &d.rewards).map_err(h5(&key("rewards"), Some(name)))?;
            let dones: Vec<i64> = d.dones.iter().map(|&b| i64::from(b)).collect();
            g.new_dataset::<i64>()
                .shape([t])
                .create("dones")
                .and_then(|ds| ds.write_raw(&dones))
                .map_err(h5(&key("dones"), Some(name)))?;
        }
        if !self.masks.is_empty() {
            let mask = f.create_group("mask").map_err(h5("mask", None))?;
            for (split, names) in &self.masks {
                let key = format!("mask/{split}");
                write_fixed_ascii(&mask, split, names).map_err(h5(&key, None))?;
            }
        }
        f.close().map_err(h5("/", None))?;
        Ok(())
    }

    /// Reads a robomimic-layout file (ours or one h5py/robomimic wrote).
    ///
    /// Demos are ordered like robomimic's `SequenceDataset` (by the integer after `demo_`, then
    /// by name). Errors: [`Error::Io`] if the file cannot be opened, [`Error::Hdf5`] if it is
    /// not (or no longer, e.g. truncated) valid HDF5, [`Error::MissingKey`],
    /// [`Error::LengthMismatch`] and [`Error::BadValue`] naming the demo and key.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        std::fs::metadata(path).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "open".into(),
            source,
        })?;
        let r = Reader { file: path };
        let f = H5File::open(path).map_err(|e| r.hdf5("/", None, e))?;
        let root = f.root_group();
        let data = r.group(&root, "data", None)?;
        let env_args_str = r
            .attr_string(&data, "data", "env_args", None)?
            .ok_or_else(|| r.missing("data.env_args", None))?;
        let env_args: serde_json::Value = serde_json::from_str(&env_args_str)
            .map_err(|e| bad_value(path, None, "data.env_args", format!("not valid JSON: {e}")))?;
        let total = r.attr_i64(&data, "data", "total", None)?;

        let mut names = data.group_names().map_err(|e| r.hdf5("data", None, e))?;
        names.sort_by(|a, b| demo_index(a).cmp(&demo_index(b)).then_with(|| a.cmp(b)));
        let mut demos = Vec::with_capacity(names.len());
        for name in &names {
            demos.push(r.demo(&f, &data, name)?);
        }
        let sum: usize = demos.iter().map(Demo::num_samples).sum();
        if let Some(total) = total
            && usize::try_from(total).ok() != Some(sum)
        {
            return Err(Error::LengthMismatch {
                file: path.to_path_buf(),
                demo: None,
                key: "data.total".into(),
                what: "samples (Σ num_samples)",
                expected: sum,
                found: total.max(0) as usize,
            });
        }

        let mut masks = BTreeMap::new();
        let root_groups = root.group_names().map_err(|e| r.hdf5("/", None, e))?;
        if root_groups.iter().any(|g| g == "mask") {
            let mask = r.group(&root, "mask", None)?;
            let splits = mask.dataset_names().map_err(|e| r.hdf5("mask", None, e))?;
            for split in splits {
                let key = format!("mask/{split}");
                let ds = f.dataset(&key).map_err(|e| r.hdf5(&key, None, e))?;
                let list = ds
                    .read_strings()
                    .or_else(|_| ds.read_vlen_strings())
                    .map_err(|e| r.hdf5(&key, None, e))?;
                if let Some(n) = list.iter().find(|n| !names.contains(n)) {
                    return Err(bad_value(
                        path,
                        None,
                        &key,
                        format!("names demo {n:?}, which is not in data/"),
                    ));
                }
                masks.insert(split, list);
            }
        }
        Ok(Self {
            demos,
            env_args,
            masks,
        })
    }
}

/// robomimic's sort key: the integer after `demo_` (names without one sort last).
fn demo_index(name: &str) -> u64 {
    name.strip_prefix("demo_")
        .and_then(|s| s.parse().ok())
        .unwrap_or(u64::MAX)
}

fn bad_value(file: &Path, demo: Option<String>, key: &str, reason: String) -> Error {
    Error::BadValue {
        file: file.to_path_buf(),
        demo,
        key: key.to_string(),
        reason,
    }
}

fn check_finite(file: &Path, demo: &str, key: &str, dim: usize, values: &[f64]) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        let (row, col) = (i / dim.max(1), i % dim.max(1));
        return Err(bad_value(
            file,
            Some(demo.to_string()),
            key,
            format!("non-finite value {} at row {row}, column {col}", values[i]),
        ));
    }
    Ok(())
}

fn write_f64(
    g: &H5Group,
    name: &str,
    shape: &[usize],
    values: &[f64],
) -> std::result::Result<(), Hdf5Error> {
    g.new_dataset::<f64>()
        .shape(shape)
        .create(name)?
        .write_raw(values)
}

/// A 1-D fixed-length, null-padded ASCII string dataset: numpy's `S<n>`, what robomimic's
/// `split_train_val.py` writes (`np.array(keys, dtype="S")`).
fn write_fixed_ascii(
    g: &H5Group,
    name: &str,
    values: &[String],
) -> std::result::Result<(), Hdf5Error> {
    let width = values.iter().map(String::len).max().unwrap_or(0).max(1);
    let mut bytes = vec![0u8; width * values.len()];
    for (chunk, v) in bytes.chunks_exact_mut(width).zip(values) {
        chunk[..v.len()].copy_from_slice(v.as_bytes());
    }
    let dt = DatatypeMessage::FixedString {
        size: width as u32,
        padding: 1,
        charset: 0,
    };
    let ds = g
        .new_dataset::<u8>()
        .datatype(dt)
        .shape([values.len()])
        .create(name)?;
    if values.is_empty() {
        // An empty split: the dataset exists with shape (0,), no data to write.
        return Ok(());
    }
    ds.write_raw_bytes(&bytes)
}

/// Reading context: the file path for error messages.
struct Reader<'a> {
    file: &'a Path,
}

impl Reader<'_> {
    fn hdf5(&self, key: &str, demo: Option<&str>, source: Hdf5Error) -> Error {
        Error::Hdf5 {
            file: self.file.to_path_buf(),
            demo: demo.map(str::to_string),
            key: key.to_string(),
            source: Box::new(source),
        }
    }

    fn missing(&self, key: &str, demo: Option<&str>) -> Error {
        Error::MissingKey {
            file: self.file.to_path_buf(),
            demo: demo.map(str::to_string),
            key: key.to_string(),
        }
    }

    /// Child group `name` of `parent` (whose HDF5 path is `parent_key`), MissingKey if absent.
    fn group(&self, parent: &H5Group, name: &str, demo: Option<&str>) -> Result<H5Group> {
        let key = match parent.name() {
            "/" | "" => name.to_string(),
            p => format!("{}/{name}", p.trim_start_matches('/')),
        };
        let children = parent
            .group_names()
            .map_err(|e| self.hdf5(parent.name(), demo, e))?;
        if !children.iter().any(|c| c == name) {
            return Err(self.missing(&key, demo));
        }
        parent.group(name).map_err(|e| self.hdf5(&key, demo, e))
    }

    fn has_attr(&self, g: &H5Group, gkey: &str, name: &str, demo: Option<&str>) -> Result<bool> {
        let names = g.attr_names().map_err(|e| self.hdf5(gkey, demo, e))?;
        Ok(names.iter().any(|n| n == name))
    }

    fn attr_i64(
        &self,
        g: &H5Group,
        gkey: &str,
        name: &str,
        demo: Option<&str>,
    ) -> Result<Option<i64>> {
        if !self.has_attr(g, gkey, name, demo)? {
            return Ok(None);
        }
        let key = format!("{gkey}.{name}");
        let v = g
            .attr(name)
            .and_then(|a| a.read_numeric_as::<i64>())
            .map_err(|e| self.hdf5(&key, demo, e))?;
        match v.as_slice() {
            [x] => Ok(Some(*x)),
            _ => Err(bad_value(
                self.file,
                demo.map(str::to_string),
                &key,
                format!("expected a scalar, found {} values", v.len()),
            )),
        }
    }

    fn attr_string(
        &self,
        g: &H5Group,
        gkey: &str,
        name: &str,
        demo: Option<&str>,
    ) -> Result<Option<String>> {
        if !self.has_attr(g, gkey, name, demo)? {
            return Ok(None);
        }
        let key = format!("{gkey}.{name}");
        g.attr(name)
            .and_then(|a| a.read_string())
            .map(Some)
            .map_err(|e| self.hdf5(&key, demo, e))
    }

    /// Reads dataset `key` as f64 with `t` rows; returns (dim, values). Rank 1 is dim 1.
    fn matrix(&self, f: &H5File, key: &str, demo: &str, t: usize) -> Result<(usize, Vec<f64>)> {
        let ds = f.dataset(key).map_err(|e| self.hdf5(key, Some(demo), e))?;
        let shape = ds.shape();
        let (rows, dim) = match shape.as_slice() {
            [r] => (*r, 1),
            [r, c] => (*r, *c),
            s => {
                return Err(bad_value(
                    self.file,
                    Some(demo.to_string()),
                    key,
                    format!("expected rank 1 or 2 (T or T × dim), found shape {s:?}"),
                ));
            }
        };
        if rows != t {
            return Err(Error::LengthMismatch {
                file: self.file.to_path_buf(),
                demo: Some(demo.to_string()),
                key: key.to_string(),
                what: "rows (num_samples)",
                expected: t,
                found: rows,
            });
        }
        let values = match ds.read_numeric_as::<f64>() {
            Ok(v) => v,
            // rust-hdf5 refuses integer → f64; integers that fit f64 exactly are fine here.
            Err(Hdf5Error::TypeMismatch(_)) => ds
                .read_numeric_as::<i64>()
                .map_err(|e| self.hdf5(key, Some(demo), e))?
                .into_iter()
                .map(|x| x as f64)
                .collect(),
            Err(e) => return Err(self.hdf5(key, Some(demo), e)),
        };
        if values.len() != rows * dim {
            return Err(Error::LengthMismatch {
                file: self.file.to_path_buf(),
                demo: Some(demo.to_string()),
                key: key.to_string(),
                what: "values (rows × dim)",
                expected: rows * dim,
                found: values.len(),
            });
        }
        check_finite(self.file, demo, key, dim, &values)?;
        Ok((dim, values))
    }

    /// Every dataset of `data/<demo>/<group>` as a `t`-row matrix.
    fn obs_group(
        &self,
        f: &H5File,
        g: &H5Group,
        demo: &str,
        group: &str,
        t: usize,
    ) -> Result<BTreeMap<String, Matrix>> {
        let gkey = format!("data/{demo}/{group}");
        let obs_g = self.group(g, group, Some(demo))?;
        let mut obs = BTreeMap::new();
        for k in obs_g
            .dataset_names()
            .map_err(|e| self.hdf5(&gkey, Some(demo), e))?
        {
            let (dim, values) = self.matrix(f, &format!("{gkey}/{k}"), demo, t)?;
            obs.insert(k, Matrix { dim, values });
        }
        Ok(obs)
    }

    fn demo(&self, f: &H5File, data: &H5Group, name: &str) -> Result<Demo> {
        let gkey = format!("data/{name}");
        let d = Some(name);
        let g = self.group(data, name, d)?;
        let n = self
            .attr_i64(&g, &gkey, "num_samples", d)?
            .ok_or_else(|| self.missing(&format!("{gkey}.num_samples"), d))?;
        let t = usize::try_from(n).map_err(|_| {
            bad_value(
                self.file,
                Some(name.to_string()),
                &format!("{gkey}.num_samples"),
                format!("negative: {n}"),
            )
        })?;
        let datasets = g.dataset_names().map_err(|e| self.hdf5(&gkey, d, e))?;
        for k in ["actions", "rewards", "dones"] {
            if !datasets.iter().any(|x| x == k) {
                return Err(self.missing(&format!("{gkey}/{k}"), d));
            }
        }
        let obs = self.obs_group(f, &g, name, "obs", t)?;
        let subgroups = g.group_names().map_err(|e| self.hdf5(&gkey, d, e))?;
        let next_obs = if subgroups.iter().any(|s| s == "next_obs") {
            Some(self.obs_group(f, &g, name, "next_obs", t)?)
        } else {
            None
        };
        let (a_dim, a) = self.matrix(f, &format!("{gkey}/actions"), name, t)?;
        let (r_dim, rewards) = self.matrix(f, &format!("{gkey}/rewards"), name, t)?;
        let (d_dim, dones) = self.matrix(f, &format!("{gkey}/dones"), name, t)?;
        for (k, dim) in [("rewards", r_dim), ("dones", d_dim)] {
            if dim != 1 {
                return Err(Error::LengthMismatch {
                    file: self.file.to_path_buf(),
                    demo: Some(name.to_string()),
                    key: format!("{gkey}/{k}"),
                    what: "columns",
                    expected: 1,
                    found: dim,
                });
            }
        }
        let target = match self.attr_i64(&g, &gkey, "target", d)? {
            None => None,
            Some(x) => Some(usize::try_from(x).map_err(|_| {
                bad_value(
                    self.file,
                    Some(name.to_string()),
                    &format!("{gkey}.target"),
                    format!("negative: {x}"),
                )
            })?),
        };
        let reset_seed = if self.has_attr(&g, &gkey, "reset_seed", d)? {
            let key = format!("{gkey}.reset_seed");
            let v = g
                .attr("reset_seed")
                .and_then(|a| a.read_numeric_as::<u64>())
                .map_err(|e| self.hdf5(&key, d, e))?;
            match v.as_slice() {
                [x] => Some(*x),
                _ => {
                    return Err(bad_value(
                        self.file,
                        Some(name.to_string()),
                        &key,
                        "expected a scalar".into(),
                    ));
                }
            }
        } else {
            None
        };
        let mode = self.attr_string(&g, &gkey, "mode", d)?;
        Ok(Demo {
            name: name.to_string(),
            obs,
            next_obs,
            actions: Matrix {
                dim: a_dim,
                values: a,
            },
            rewards,
            dones: dones.into_iter().map(|x| x != 0.0).collect(),
            target,
            reset_seed,
            mode,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_rows_and_errors() {
        let m = Matrix::from_rows(2, &[[1.0, 2.0], [3.0, 4.0]]).unwrap();
        assert_eq!(m.n_rows(), 2);
        assert_eq!(m.row(1), Some(&[3.0, 4.0][..]));
        assert_eq!(m.row(2), None);
        assert!(Matrix::new(0, vec![]).is_err());
        assert!(matches!(
            Matrix::new(3, vec![1.0; 4]),
            Err(Error::LengthMismatch { found: 4, .. })
        ));
        assert!(Matrix::from_rows(2, &[vec![1.0], vec![2.0, 3.0]]).is_err());
    }

    #[test]
    fn demo_index_orders_like_robomimic() {
        let mut names = vec!["demo_10", "demo_2", "demo_1", "x"];
        names.sort_by(|a, b| demo_index(a).cmp(&demo_index(b)).then_with(|| a.cmp(b)));
        assert_eq!(names, ["demo_1", "demo_2", "demo_10", "x"]);
    }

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
