//! What a replay of a rollout needs (issue 29): the arm's joint angles, the finger opening and
//! both cubes' poses at every control step, written beside `rollouts.json` as
//! `replays.safetensors` (compact: f32, one tensor per algorithm), so a page can redraw exactly
//! what the simulator did.
//!
//! Layout: for algorithm `a` (its [`slug`](crate::figures::slug)), tensor `a/frames` is
//! `[n_frames, 22]` f32 with the columns [`REPLAY_COLUMNS`] (joint angles q0–q6 in rad, the finger
//! opening in m, then each cube's centre x y z in m and orientation quaternion x y z w), and
//! `a/offsets` is `[n_rollouts + 1]` i64: rollout `i`'s frames are rows `offsets[i]..offsets[i+1]`,
//! `steps + 1` of them (the state before each action, then the state after the last). The
//! metadata `legible_replays` holds the format version, the control period `dt` (s), the columns
//! and, per tensor prefix, the algorithm's name. f32 rounds an angle by at most 2⁻²⁴ of its size
//! (< 0.2 µrad here), far below a pixel.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::figures::slug;
use crate::rollouts::{REPLAY_COLUMNS, Runs};

/// The file name beside `rollouts.json`.
pub const REPLAYS_FILE: &str = "replays.safetensors";
const META_KEY: &str = "legible_replays";
const FORMAT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Meta {
    format_version: u32,
    dt: f64,
    columns: Vec<String>,
    /// Tensor prefix → algorithm name, in the order of `rollouts.json`.
    algorithms: Vec<(String, String)>,
}

/// The replays of one algorithm, as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct AlgorithmReplays {
    /// The algorithm's name (as in `rollouts.json`).
    pub name: String,
    /// One list of frames per rollout, in rollout order.
    pub rollouts: Vec<Vec<[f32; 22]>>,
}

/// A `replays.safetensors` file, as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct Replays {
    /// The control period (s): frame `k` is shown at `k · dt` after motion onset.
    pub dt: f64,
    /// Per algorithm, in the order of `rollouts.json`.
    pub algorithms: Vec<AlgorithmReplays>,
}

fn malformed(path: &Path, reason: impl Into<String>) -> Error {
    Error::MalformedReplays {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Writes every rollout's frames of `runs` to `path` (atomically).
///
/// # Errors
/// A rollout whose frame count is not `steps + 1`, or the write.
pub fn write_replays(path: &Path, runs: &Runs, dt: f64) -> Result<()> {
    let mut owned: Vec<(String, Vec<usize>, safetensors::Dtype, Vec<u8>)> = Vec::new();
    let mut algorithms = Vec::new();
    for (alg, rollouts) in runs {
        let prefix = slug(&alg.name());
        let mut frames = Vec::new();
        let mut offsets: Vec<i64> = vec![0];
        for r in rollouts {
            if r.frames.len() != r.steps + 1 {
                return Err(malformed(
                    path,
                    format!(
                        "{} rollout {}: {} frames for {} steps (expected steps + 1)",
                        alg.name(),
                        r.index,
                        r.frames.len(),
                        r.steps
                    ),
                ));
            }
            for f in &r.frames {
                frames.extend(f.iter().flat_map(|v| (*v as f32).to_le_bytes()));
            }
            offsets.push(offsets[offsets.len() - 1] + r.frames.len() as i64);
        }
        let n = *offsets.last().unwrap_or(&0) as usize;
        owned.push((
            format!("{prefix}/frames"),
            vec![n, REPLAY_COLUMNS.len()],
            safetensors::Dtype::F32,
            frames,
        ));
        let n_off = offsets.len();
        owned.push((
            format!("{prefix}/offsets"),
            vec![n_off],
            safetensors::Dtype::I64,
            offsets.iter().flat_map(|o| o.to_le_bytes()).collect(),
        ));
        algorithms.push((prefix, alg.name()));
    }
    let meta = Meta {
        format_version: FORMAT_VERSION,
        dt,
        columns: REPLAY_COLUMNS.iter().map(|c| c.to_string()).collect(),
        algorithms,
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
/// [`Error::MalformedReplays`] naming the file and what is wrong (not safetensors, no or bad
/// metadata, another format version, a missing tensor, a wrong dtype or shape, offsets that do
/// not rise to the frame count, a non-finite value).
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
    if meta.columns != REPLAY_COLUMNS {
        return Err(malformed(path, format!("columns {:?}", meta.columns)));
    }
    if !(meta.dt.is_finite() && meta.dt > 0.0) {
        return Err(malformed(path, format!("dt {}", meta.dt)));
    }
    let mut seen = BTreeMap::new();
    let mut algorithms = Vec::new();
    for (prefix, name) in &meta.algorithms {
        if seen.insert(prefix.clone(), ()).is_some() {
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
        let w = REPLAY_COLUMNS.len();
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
        let rows: Vec<[f32; 22]> = values
            .chunks_exact(w)
            .map(|c| {
                let mut r = [0.0f32; 22];
                r.copy_from_slice(c);
                r
            })
            .collect();
        let rollouts = offs
            .windows(2)
            .map(|p| rows[p[0] as usize..p[1] as usize].to_vec())
            .collect();
        algorithms.push(AlgorithmReplays {
            name: name.clone(),
            rollouts,
        });
    }
    Ok(Replays {
        dt: meta.dt,
        algorithms,
    })
}
