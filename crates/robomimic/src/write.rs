//! Writing a dataset in robomimic's layout: [`Dataset::write_atomic`].

use std::path::Path;

use rust_hdf5::{DatatypeMessage, H5File, H5Group, Hdf5Error};

use crate::dataset::Dataset;
use crate::error::{Error, Result, bad_value};

impl Dataset {
    /// Writes the dataset to `path` atomically: validate, write a temporary file next to `path`,
    /// sync it, rename it over `path` (`study_kit::fs::write_atomic_with`). On error the
    /// destination is untouched and the temporary file removed. The destination's directory must
    /// exist ([`Error::Io`] otherwise).
    ///
    /// The bytes depend only on the dataset (no timestamps): the same dataset writes the same file.
    pub fn write_atomic(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        self.validate_in(path)?;
        if path.file_name().is_none() {
            return Err(bad_value(
                path,
                None,
                "/",
                "destination has no file name".into(),
            ));
        }
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        // A missing directory is the caller's mistake, not something to create.
        std::fs::metadata(dir).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: format!("open the destination directory {}", dir.display()),
            source,
        })?;
        study_kit::fs::write_atomic_with(path, |tmp| self.write_to(tmp))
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
