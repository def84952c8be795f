//! GLMM Fig. 2b/2c: demo paths over the two-block scene, coloured by approach mode.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glmm_sim::{TwoBlockConfig, TwoBlockEnv};
use legible_figures::pictures::{PathStyle, SceneSketch, SideAxis, StyledPath, draw_scene};
use robomimic::{Demo, EEF_POS_KEY};

use crate::config::ApproachMode;
use crate::error::Result;

/// Colour of an approach mode in the figures.
pub fn mode_colour(mode: Option<&str>) -> [u8; 3] {
    match mode.and_then(ApproachMode::from_name) {
        Some(ApproachMode::Legible) => [31, 90, 200],
        Some(ApproachMode::Straight) => [110, 110, 110],
        Some(ApproachMode::Deceptive) => [200, 40, 160],
        Some(ApproachMode::Arc) => [0, 150, 140],
        None => [0, 0, 0],
    }
}

/// GLMM Fig. 2b/2c: the end-effector paths of `demos[i]` for `i` in `indices`, top view (x–y)
/// and side view (y–z), coloured by approach mode (one legend entry per mode, with its count),
/// over the two-block scene of `sim` with the cubes at their mean start position over those
/// demos. Drawn by `legible_figures::pictures`; writes `<stem>.svg` and `<stem>.png` (atomically) and
/// returns their paths.
pub fn plot_demo_paths(
    sim: &TwoBlockConfig,
    demos: &[Demo],
    indices: &[usize],
    stem: &Path,
    title: &str,
) -> Result<Vec<PathBuf>> {
    let mut paths = Vec::with_capacity(indices.len());
    let mut cube_sum = vec![[0.0; 3]; sim.n_cubes()];
    for &i in indices {
        let d = demos.get(i).ok_or_else(|| legible_figures::Error::Plot {
            file: stem.to_path_buf(),
            reason: format!("demo index {i} out of range ({} demos)", demos.len()),
        })?;
        let path = d.eef_path().ok_or_else(|| robomimic::Error::MissingKey {
            file: PathBuf::new(),
            demo: Some(d.name.clone()),
            key: format!("data/{}/obs/{EEF_POS_KEY}", d.name),
        })?;
        for (sum, start) in cube_sum.iter_mut().zip(d.cube_starts()?) {
            for k in 0..3 {
                sum[k] += start[k] / indices.len() as f64;
            }
        }
        paths.push((d.mode.as_deref(), path));
    }
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for (m, _) in &paths {
        *counts.entry(m.unwrap_or("?")).or_default() += 1;
    }
    let mut labelled = std::collections::BTreeSet::new();
    let styled: Vec<StyledPath> = paths
        .iter()
        .map(|(mode, p)| {
            let name = mode.unwrap_or("?");
            // One legend entry per mode: only its first path carries the label.
            let label = if labelled.insert(name) {
                format!("{name} ({})", counts[name])
            } else {
                String::new()
            };
            StyledPath {
                points: p,
                style: PathStyle {
                    label,
                    color: mode_colour(*mode),
                    dashed: false,
                },
            }
        })
        .collect();
    let mut env = TwoBlockEnv::new(sim.clone())?;
    env.reset(0);
    let mut sketch = SceneSketch::two_block(&env);
    sketch.title = format!("{title} (n = {})", paths.len());
    sketch.side = SideAxis::YZ;
    // Like the paper's Fig. 2b/2c, zoom on the paths: no table outline or robot base marker
    // (they would set the axes' extent).
    sketch.table = None;
    sketch.robot_base = None;
    if !indices.is_empty() {
        for (obj, c) in sketch.objects.iter_mut().zip(cube_sum.iter().copied()) {
            obj.center = c;
        }
    }
    let (svg, png) = draw_scene(stem, &sketch, &styled)?;
    Ok(vec![svg, png])
}

/// GLMM Fig. 2b (all `demos`) and Fig. 2c (the demos at `top`, e.g. [`crate::DemoReport::top`]),
/// written to `dir` (created if missing; empty = the current directory) as
/// `fig2b_all_demos.{svg,png}` and `fig2c_top10_eq8.{svg,png}`. Returns the four paths.
pub fn plot_fig2(
    sim: &TwoBlockConfig,
    demos: &[Demo],
    top: &[usize],
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let all: Vec<usize> = (0..demos.len()).collect();
    let mut written = Vec::with_capacity(4);
    for (stem, indices, title) in [
        (
            "fig2b_all_demos",
            &all[..],
            "GLMM Fig. 2b: all demonstrations",
        ),
        ("fig2c_top10_eq8", top, "GLMM Fig. 2c: top 10 % by Eq. 8"),
    ] {
        written.extend(plot_demo_paths(
            sim,
            demos,
            indices,
            &dir.join(stem),
            title,
        )?);
    }
    Ok(written)
}
