//! Reading a robomimic-layout file (ours, or one h5py/robomimic wrote): [`Dataset::read`].

use std::collections::BTreeMap;
use std::path::Path;

use rust_hdf5::{H5File, H5Group, Hdf5Error};

use crate::dataset::{Dataset, consistent_cubes};
use crate::demo::{Demo, check_target, count_cubes, cube_gap};
use crate::error::{Error, Result, bad_value, check_finite};
use crate::matrix::Matrix;

impl Dataset {
    /// Reads a robomimic-layout file (ours or one h5py/robomimic wrote).
    ///
    /// Demos are ordered like robomimic's `SequenceDataset` (by the integer after `demo_`, then
    /// by name). Errors: [`Error::Io`] if the file cannot be opened, [`Error::Hdf5`] if it is
    /// not (or no longer, e.g. truncated) valid HDF5, [`Error::MissingKey`],
    /// [`Error::LengthMismatch`] and [`Error::BadValue`] naming the demo and key.
    ///
    /// Before anything else is read, the demos' cube counts (their `obs/cubeA_pos`,
    /// `obs/cubeB_pos`, … keys) are checked to agree: [`Error::InconsistentCubeCount`] otherwise.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        Self::read_checked(path.as_ref(), None)
    }

    /// Reads a dataset of `n_cubes` cubes: as [`Self::read`], and before anything but the demos'
    /// obs key names is read, every demo must name `n_cubes` cubes ([`Demo::n_cubes`]); after
    /// reading, every demo's `target` (when present) must be below `n_cubes`.
    ///
    /// # Errors
    /// As [`Self::read`]; [`Error::CubeCount`] naming the file, the first demo of another count
    /// and both counts (checked after [`Error::InconsistentCubeCount`], so a file whose demos
    /// agree on another count is a `CubeCount` naming its first demo);
    /// [`Error::TargetOutOfRange`] naming the demo, its target and `n_cubes`.
    pub fn read_n_cubes(path: impl AsRef<Path>, n_cubes: usize) -> Result<Self> {
        Self::read_checked(path.as_ref(), Some(n_cubes))
    }

    fn read_checked(path: &Path, expect_cubes: Option<usize>) -> Result<Self> {
        let file_len = std::fs::metadata(path)
            .map_err(|source| Error::Io {
                file: path.to_path_buf(),
                action: "open".into(),
                source,
            })?
            .len();
        let r = Reader {
            file: path,
            file_len,
        };
        let f = H5File::open(path).map_err(|e| r.hdf5("/", None, e))?;
        let root = f.root_group();
        let data = r.group(&root, "data", None)?;
        let mut names = data.group_names().map_err(|e| r.hdf5("data", None, e))?;
        names.sort_by(|a, b| demo_index(a).cmp(&demo_index(b)).then_with(|| a.cmp(b)));
        r.check_cube_counts(&data, &names, expect_cubes)?;
        let env_args_str = r
            .attr_string(&data, "data", "env_args", None)?
            .ok_or_else(|| r.missing("data.env_args", None))?;
        let env_args: serde_json::Value = serde_json::from_str(&env_args_str)
            .map_err(|e| bad_value(path, None, "data.env_args", format!("not valid JSON: {e}")))?;
        let total = r.attr_i64(&data, "data", "total", None)?;

        let mut demos = Vec::with_capacity(names.len());
        for name in &names {
            let demo = r.demo(&f, &data, name)?;
            if let (Some(n), Some(target)) = (expect_cubes, demo.target) {
                check_target(path, name, target, n)?;
            }
            demos.push(demo);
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
                r.check_declared_size(&ds, &key, None)?;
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

/// deflate's largest possible compression ratio (a 258-byte match in ≈ 2 bits): no compressed
/// dataset can hold more than this many bytes per byte of file.
pub(crate) const MAX_DEFLATE_RATIO: u64 = 1032;

/// Reading context: the file path for error messages, its length for bounding declared sizes.
struct Reader<'a> {
    file: &'a Path,
    file_len: u64,
}

impl Reader<'_> {
    /// Refuses a dataset whose declared size (shape × element size) cannot come from this file:
    /// more bytes than the file has (uncompressed), or more than [`MAX_DEFLATE_RATIO`] times
    /// that (filtered). Checked before anything is allocated for it, so a file declaring a
    /// 10^12-element dataset is a [`Error::BadValue`], not an out-of-memory abort.
    fn check_declared_size(
        &self,
        ds: &rust_hdf5::H5Dataset,
        key: &str,
        demo: Option<&str>,
    ) -> Result<()> {
        let filtered = !ds
            .filters()
            .map_err(|e| self.hdf5(key, demo, e))?
            .is_empty();
        let ratio = if filtered { MAX_DEFLATE_RATIO } else { 1 };
        let limit = self.file_len.saturating_mul(ratio);
        let elem = ds.element_size().max(1);
        // The dataset's shape, and (chunked layout) the chunk shape: a chunk is decoded into a
        // buffer of its full size, whatever the dataset's shape.
        let shapes = [
            Some(("shape", ds.shape())),
            ds.chunk_dims().map(|c| ("chunk shape", c)),
        ];
        for (what, shape) in shapes.into_iter().flatten() {
            let bytes = shape
                .iter()
                .try_fold(elem as u64, |acc, &d| acc.checked_mul(d as u64));
            if bytes.is_some_and(|b| b <= limit) {
                continue;
            }
            return Err(bad_value(
                self.file,
                demo.map(str::to_string),
                key,
                format!(
                    "declares {what} {shape:?} of {elem}-byte elements ({} bytes), more than a \
                     {}-byte file can hold{}",
                    bytes.map_or_else(|| "over 2^64".to_string(), |b| b.to_string()),
                    self.file_len,
                    if filtered {
                        format!(" even compressed ({MAX_DEFLATE_RATIO}:1, deflate's maximum)")
                    } else {
                        String::new()
                    }
                ),
            ));
        }
        Ok(())
    }

    /// The demos' cube counts from their obs key names only (nothing else is read): they must
    /// agree, and equal `expect` when given. A demo without an `obs` group is skipped (reading
    /// it reports the missing key).
    fn check_cube_counts(
        &self,
        data: &H5Group,
        names: &[String],
        expect: Option<usize>,
    ) -> Result<()> {
        let mut counts = Vec::with_capacity(names.len());
        for name in names {
            let d = Some(name.as_str());
            let gkey = format!("data/{name}");
            let g = self.group(data, name, d)?;
            let groups = g.group_names().map_err(|e| self.hdf5(&gkey, d, e))?;
            if !groups.iter().any(|s| s == "obs") {
                continue;
            }
            let okey = format!("{gkey}/obs");
            let keys = g
                .group("obs")
                .and_then(|o| o.dataset_names())
                .map_err(|e| self.hdf5(&okey, d, e))?;
            let n = count_cubes(keys.iter().map(String::as_str))
                .map_err(|(k, key)| cube_gap(self.file, name, k, key))?;
            counts.push((name.as_str(), n));
        }
        consistent_cubes(self.file, counts.iter().map(|&c| Ok(c)))?;
        if let (Some(expected), Some(&(demo, found))) = (expect, counts.first())
            && found != expected
        {
            return Err(Error::CubeCount {
                file: self.file.to_path_buf(),
                demo: demo.to_string(),
                expected,
                found,
            });
        }
        Ok(())
    }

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
        self.check_declared_size(&ds, key, Some(demo))?;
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
    fn demo_index_orders_like_robomimic() {
        let mut names = vec!["demo_10", "demo_2", "demo_1", "x"];
        names.sort_by(|a, b| demo_index(a).cmp(&demo_index(b)).then_with(|| a.cmp(b)));
        assert_eq!(names, ["demo_1", "demo_2", "demo_10", "x"]);
    }
}
