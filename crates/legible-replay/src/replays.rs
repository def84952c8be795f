//! `replays.safetensors`: the layout is in the crate docs.

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The file name beside `rollouts.json`.
pub const REPLAYS_FILE: &str = "replays.safetensors";
const META_KEY: &str = "legible_replays";
const FORMAT_VERSION: u32 = 1;
/// The columns before the cubes: the joint angles q0–q6 (rad) and the finger opening (m).
pub const FRAME_ARM_COLUMNS: usize = 8;
/// Numbers per cube: centre x y z (m), orientation quaternion x y z w.
const PER_CUBE: usize = 7;
/// The most cubes a file may hold (a bound on what a corrupt header can ask for).
const MAX_CUBES: usize = 16;

/// The columns of a frame with `n_cubes` cubes: `q0`…`q6`, `finger`, then `cube{k}_x`, `_y`,
/// `_z`, `_qx`, `_qy`, `_qz`, `_qw` for each cube `k`.
pub fn columns(n_cubes: usize) -> Vec<String> {
    let mut c: Vec<String> = (0..7).map(|j| format!("q{j}")).collect();
    c.push("finger".into());
    for k in 0..n_cubes {
        for s in ["x", "y", "z", "qx", "qy", "qz", "qw"] {
            c.push(format!("cube{k}_{s}"));
        }
    }
    c
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Meta {
    format_version: u32,
    dt: f64,
    columns: Vec<String>,
    /// Tensor prefix → algorithm name, in the order of `rollouts.json`.
    algorithms: Vec<(String, String)>,
}

/// What [`write_replays`] writes for one algorithm: every rollout's frames, each frame the
/// [`columns`] of the file in order, one after the other (all frames of a file have the same
/// width, `columns(n_cubes).len()`).
#[derive(Clone, Debug)]
pub struct AlgorithmFrames<'a> {
    /// The algorithm's name (as in `rollouts.json`).
    pub name: &'a str,
    /// The tensor prefix (unique in the file; the study uses its file-name slug).
    pub prefix: &'a str,
    /// One slice of frames per rollout, in rollout order: its frames' values, frame after frame.
    pub rollouts: Vec<&'a [f64]>,
}

/// One rollout's frames, as read back: `len()` rows of `width` f32.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    width: usize,
    values: Vec<f32>,
}

impl Replay {
    /// Frames in the rollout.
    pub fn len(&self) -> usize {
        self.values.len() / self.width.max(1)
    }

    /// `true` if there is no frame.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Frame `k` ([`columns`] in order), `None` past the end.
    pub fn frame(&self, k: usize) -> Option<&[f32]> {
        self.values.get(k * self.width..(k + 1) * self.width)
    }

    /// Every frame, in order.
    pub fn frames(&self) -> impl ExactSizeIterator<Item = &[f32]> {
        self.values.chunks_exact(self.width.max(1))
    }

    /// The joint angles q0–q6 of frame `k`.
    pub fn q(&self, k: usize) -> Option<[f64; 7]> {
        self.frame(k)
            .map(|f| std::array::from_fn(|j| f64::from(f[j])))
    }

    /// The finger opening (m) of frame `k`.
    pub fn finger(&self, k: usize) -> Option<f64> {
        self.frame(k).map(|f| f64::from(f[7]))
    }

    /// Cube `c`'s pose `[x, y, z, qx, qy, qz, qw]` in frame `k`.
    pub fn cube(&self, k: usize, c: usize) -> Option<[f64; 7]> {
        let f = self.frame(k)?;
        let at = FRAME_ARM_COLUMNS + PER_CUBE * c;
        let s = f.get(at..at + PER_CUBE)?;
        Some(std::array::from_fn(|j| f64::from(s[j])))
    }
}

/// The replays of one algorithm, as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct AlgorithmReplays {
    /// The algorithm's name (as in `rollouts.json`).
    pub name: String,
    /// One replay per rollout, in rollout order.
    pub rollouts: Vec<Replay>,
}

/// A `replays.safetensors` file, as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct Replays {
    /// The control period (s): frame `k` is shown at `k · dt` after motion onset.
    pub dt: f64,
    /// The cubes every frame holds.
    pub n_cubes: usize,
    /// The columns of a frame ([`columns`]`(n_cubes)`).
    pub columns: Vec<String>,
    /// Per algorithm, in the order of `rollouts.json`.
    pub algorithms: Vec<AlgorithmReplays>,
}

impl Replays {
    /// The replays of the algorithm called `name`.
    pub fn algorithm(&self, name: &str) -> Option<&AlgorithmReplays> {
        self.algorithms.iter().find(|a| a.name == name)
    }
}

fn malformed(path: &Path, reason: impl Into<String>) -> Error {
    Error::Malformed {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Writes every algorithm's frames of a scene with `n_cubes` cubes to `path` (atomically), with
/// control period `dt` (s).
///
/// # Errors
/// Two algorithms with one prefix, a non-finite or non-positive `dt`, a cube count outside
/// 1 ..= 16, a rollout whose length is not a whole number of frames, or the write.
pub fn write_replays(
    path: &Path,
    dt: f64,
    n_cubes: usize,
    algorithms: &[AlgorithmFrames<'_>],
) -> Result<()> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(malformed(path, format!("dt {dt}: must be finite and > 0")));
    }
    if !(1..=MAX_CUBES).contains(&n_cubes) {
        return Err(malformed(
            path,
            format!("n_cubes {n_cubes}: must be in 1..={MAX_CUBES}"),
        ));
    }
    let cols = columns(n_cubes);
    let width = cols.len();
    let mut owned: Vec<(String, Vec<usize>, safetensors::Dtype, Vec<u8>)> = Vec::new();
    let mut names = Vec::new();
    let mut prefixes = BTreeSet::new();
    for a in algorithms {
        if !prefixes.insert(a.prefix) {
            return Err(malformed(path, format!("prefix `{}` twice", a.prefix)));
        }
        let mut frames = Vec::new();
        let mut offsets: Vec<i64> = vec![0];
        for (i, r) in a.rollouts.iter().enumerate() {
            if r.len() % width != 0 {
                return Err(malformed(
                    path,
                    format!(
                        "{} rollout {i}: {} values is not a whole number of {width}-value frames \
                         ({n_cubes} cubes)",
                        a.name,
                        r.len()
                    ),
                ));
            }
            frames.extend(r.iter().flat_map(|v| (*v as f32).to_le_bytes()));
            offsets.push(offsets[offsets.len() - 1] + (r.len() / width) as i64);
        }
        let n = *offsets.last().unwrap_or(&0) as usize;
        owned.push((
            format!("{}/frames", a.prefix),
            vec![n, width],
            safetensors::Dtype::F32,
            frames,
        ));
        owned.push((
            format!("{}/offsets", a.prefix),
            vec![offsets.len()],
            safetensors::Dtype::I64,
            offsets.iter().flat_map(|o| o.to_le_bytes()).collect(),
        ));
        names.push((a.prefix.to_string(), a.name.to_string()));
    }
    let meta = Meta {
        format_version: FORMAT_VERSION,
        dt,
        columns: cols,
        algorithms: names,
    };
    let mut info = HashMap::new();
    info.insert(
        META_KEY.to_string(),
        serde_json::to_string(&meta).map_err(|e| malformed(path, e.to_string()))?,
    );
    let views = owned
        .iter()
        .map(|(n, s, d, b)| {
            safetensors::tensor::TensorView::new(*d, s.clone(), b).map(|v| (n.clone(), v))
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| malformed(path, e.to_string()))?;
    let bytes =
        safetensors::serialize(views, Some(info)).map_err(|e| malformed(path, e.to_string()))?;
    Ok(study_kit::fs::write_atomic(path, &bytes)?)
}

/// Reads a `replays.safetensors` file back, checking its layout.
///
/// # Errors
/// [`Error::Malformed`] naming the file and what is wrong (not safetensors, no or bad metadata,
/// another format version, columns that are not [`columns`] of some cube count, a missing
/// tensor, a wrong dtype or shape, offsets that do not rise to the frame count, a non-finite
/// value).
pub fn read_replays(path: &Path) -> Result<Replays> {
    let bytes = std::fs::read(path).map_err(|e| malformed(path, e.to_string()))?;
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| malformed(path, e.to_string()))?;
    let (_, md) = safetensors::SafeTensors::read_metadata(&bytes)
        .map_err(|e| malformed(path, e.to_string()))?;
    let json = md
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY))
        .ok_or_else(|| malformed(path, format!("no `{META_KEY}` metadata")))?;
    let meta: Meta =
        serde_json::from_str(json).map_err(|e| malformed(path, format!("metadata: {e}")))?;
    if meta.format_version != FORMAT_VERSION {
        return Err(malformed(
            path,
            format!(
                "format_version {} (this build reads {FORMAT_VERSION})",
                meta.format_version
            ),
        ));
    }
    let w = meta.columns.len();
    let n_cubes = w.saturating_sub(FRAME_ARM_COLUMNS) / PER_CUBE;
    if w < FRAME_ARM_COLUMNS + PER_CUBE || n_cubes > MAX_CUBES || meta.columns != columns(n_cubes) {
        return Err(malformed(path, format!("columns {:?}", meta.columns)));
    }
    if !(meta.dt.is_finite() && meta.dt > 0.0) {
        return Err(malformed(path, format!("dt {}", meta.dt)));
    }
    let mut seen = BTreeSet::new();
    let mut algorithms = Vec::new();
    for (prefix, name) in &meta.algorithms {
        if !seen.insert(prefix.clone()) {
            return Err(malformed(path, format!("algorithm `{prefix}` twice")));
        }
        let tensor = |suffix: &str, dtype: safetensors::Dtype| {
            let n = format!("{prefix}/{suffix}");
            let v = st
                .tensor(&n)
                .map_err(|e| malformed(path, format!("tensor `{n}`: {e}")))?;
            if v.dtype() != dtype {
                return Err(malformed(
                    path,
                    format!("tensor `{n}` is {:?}, expected {dtype:?}", v.dtype()),
                ));
            }
            Ok(v)
        };
        let frames = tensor("frames", safetensors::Dtype::F32)?;
        let offsets = tensor("offsets", safetensors::Dtype::I64)?;
        if frames.shape().len() != 2 || frames.shape()[1] != w {
            return Err(malformed(
                path,
                format!(
                    "`{prefix}/frames` has shape {:?}, expected [n, {w}]",
                    frames.shape()
                ),
            ));
        }
        let n = frames.shape()[0];
        let offs: Vec<i64> = offsets
            .data()
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        if offs.first() != Some(&0)
            || offs.last().copied() != Some(n as i64)
            || offs.windows(2).any(|p| p[1] <= p[0])
        {
            return Err(malformed(
                path,
                format!("`{prefix}/offsets` do not rise from 0 to the {n} frames"),
            ));
        }
        let values: Vec<f32> = frames
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap_or([0; 4])))
            .collect();
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(malformed(
                path,
                format!("`{prefix}/frames` row {}: not finite", i / w),
            ));
        }
        let rollouts = offs
            .windows(2)
            .map(|p| Replay {
                width: w,
                values: values[p[0] as usize * w..p[1] as usize * w].to_vec(),
            })
            .collect();
        algorithms.push(AlgorithmReplays {
            name: name.clone(),
            rollouts,
        });
    }
    Ok(Replays {
        dt: meta.dt,
        n_cubes,
        columns: meta.columns,
        algorithms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(k: usize) -> [f64; 22] {
        std::array::from_fn(|j| (k * 100 + j) as f64 * 0.001)
    }

    fn flat(frames: &[[f64; 22]]) -> Vec<f64> {
        frames.iter().flatten().copied().collect()
    }

    #[test]
    fn round_trip_keeps_every_frame_and_its_columns() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(REPLAYS_FILE);
        let a = flat(&(0..4).map(frame).collect::<Vec<_>>());
        let b = flat(&(10..12).map(frame).collect::<Vec<_>>());
        write_replays(
            &p,
            0.05,
            2,
            &[
                AlgorithmFrames {
                    name: "VAE",
                    prefix: "vae",
                    rollouts: vec![&a, &b],
                },
                AlgorithmFrames {
                    name: "GLMM",
                    prefix: "glmm",
                    rollouts: vec![&b],
                },
            ],
        )
        .unwrap();
        let r = read_replays(&p).unwrap();
        assert_eq!((r.dt, r.n_cubes, r.columns.len()), (0.05, 2, 22));
        assert_eq!(r.columns[8], "cube0_x");
        assert_eq!(r.columns[21], "cube1_qw");
        let vae = r.algorithm("VAE").unwrap();
        assert_eq!(vae.rollouts.len(), 2);
        assert_eq!(vae.rollouts[0].len(), 4);
        assert_eq!(vae.rollouts[1].len(), 2);
        assert_eq!(vae.rollouts[1].frame(1).unwrap()[3], 1.103f32);
        assert_eq!(vae.rollouts[0].q(2).unwrap()[6], f64::from(0.206f32));
        assert_eq!(vae.rollouts[0].finger(0).unwrap(), f64::from(0.007f32));
        assert_eq!(vae.rollouts[0].cube(0, 1).unwrap()[0], f64::from(0.015f32));
        assert!(vae.rollouts[0].cube(0, 2).is_none());
        assert!(vae.rollouts[0].frame(4).is_none());
        assert_eq!(r.algorithm("GLMM").unwrap().rollouts[0], vae.rollouts[1]);
    }

    #[test]
    fn bad_files_and_arguments_are_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.safetensors");
        let a = flat(&(0..3).map(frame).collect::<Vec<_>>());
        let one = |prefix| AlgorithmFrames {
            name: "A",
            prefix,
            rollouts: vec![&a],
        };
        assert!(write_replays(&p, 0.0, 2, &[one("a")]).is_err());
        assert!(write_replays(&p, 0.05, 2, &[one("a"), one("a")]).is_err());
        assert!(write_replays(&p, 0.05, 0, &[one("a")]).is_err());
        // 66 values are not a whole number of 5-cube (43-value) frames
        match write_replays(&p, 0.05, 5, &[one("a")]) {
            Err(Error::Malformed { reason, .. }) => assert!(reason.contains("43"), "{reason}"),
            other => panic!("{other:?}"),
        }
        assert!(!p.exists(), "nothing written on a refusal");
        write_replays(&p, 0.05, 2, &[one("a")]).unwrap();
        let good = std::fs::read(&p).unwrap();
        let cut = good[..good.len() / 2].to_vec();
        for bad in [b"not safetensors".to_vec(), cut] {
            std::fs::write(&p, bad).unwrap();
            match read_replays(&p) {
                Err(Error::Malformed { path, .. }) => assert_eq!(path, p),
                other => panic!("expected Malformed, got {other:?}"),
            }
        }
        assert!(read_replays(&dir.path().join("missing")).is_err());
    }

    #[test]
    fn five_cubes_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(REPLAYS_FILE);
        let w = columns(5).len();
        let a: Vec<f64> = (0..3 * w).map(|j| j as f64 * 0.001).collect();
        write_replays(
            &p,
            0.05,
            5,
            &[AlgorithmFrames {
                name: "GLMM",
                prefix: "glmm",
                rollouts: vec![&a],
            }],
        )
        .unwrap();
        let r = read_replays(&p).unwrap();
        assert_eq!((r.n_cubes, r.columns.len()), (5, 43));
        let g = &r.algorithm("GLMM").unwrap().rollouts[0];
        assert_eq!(g.len(), 3);
        // frame 2, cube 4's qw: value 2·43 + 8 + 4·7 + 6
        assert_eq!(
            g.cube(2, 4).unwrap()[6],
            f64::from(((2 * 43 + 42) as f64 * 0.001) as f32)
        );
        assert!(g.cube(2, 5).is_none());
    }

    #[test]
    fn columns_name_every_cube() {
        assert_eq!(columns(2).len(), 22);
        assert_eq!(columns(5).len(), 8 + 35);
        assert_eq!(columns(5)[42], "cube4_qw");
    }
}
