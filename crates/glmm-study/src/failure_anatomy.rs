//! What a failed rollout did, read from its replay (issue 31: "what the U-Net still gets wrong,
//! from the records"). `rollouts.json` says only that an episode timed out or touched the table;
//! its replay frames (`replays.safetensors`: the finger opening and every cube's pose at every
//! control step) and TCP path say how.
//!
//! **The rule** (written 2026-12-25 06:30 UTC, after looking at candidate B's raw rollouts, whose
//! gate had been read, and before candidate C had finished any run; no threshold was changed after
//! it first ran). For each failed rollout, from its frames:
//! - **raised then lost**: some cube rose at least [`RAISED_M`] above its first-frame height (it
//!   was held, then lost or never brought to the success height);
//! - else **closed on nothing**: the fingers closed below half the cube's half-size (each finger
//!   moves to the centre line; a cube between them stops each at its half-size, so below half of
//!   that nothing was between them: the grasp missed);
//! - else **closed on a cube**: the fingers closed at least [`CLOSED_M`] from their first-frame
//!   opening but were stopped, and no cube rose: a grasp that held something and did not lift;
//! - else **never closed**.
//!
//! Beside the kind: whether some cube was **pushed** (its final x–y at least [`PUSHED_M`] from
//! its first-frame x–y), the **nearest cube** (the cube whose start position the TCP path came
//! closest to) and that **closest approach** (m). For every rollout, failed or not, the nearest
//! cube is counted too, so each cube has its attempts, failures and failure rate.
//!
//! **Where the closest approach was** (format 2, committed 2026-12-25 09:47 UTC after reading B's
//! failed paths at the green cube by hand; the kinds and thresholds above are unchanged): at the
//! TCP's closest approach to its nearest cube, its offset from that cube's start position
//! **towards the other cube** (along the x–y line to the nearest other cube; positive: short of
//! this cube, between the cubes; negative: past it) and **above** it (z). Each cube has the means
//! of both over its failed and over its successful attempts.
//!
//! [`write()`] reads a finished run's folder and writes [`FILE_NAME`] into it atomically: the study
//! does so after `summary.json` (the run's `provenance.json` names what made it). For a run that
//! finished before the study wrote it, `sweep failures` calls [`write_later`], which adds the
//! provenance of the program that analysed it (which may be a later commit than the run's).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, read_json};
use crate::rollouts::Rollout;

/// The record's file name in a run folder.
pub const FILE_NAME: &str = "failure_anatomy.json";
/// The version of [`FailureAnatomy`]'s layout and rule.
pub const FORMAT_VERSION: u32 = 2;
/// A cube that rose this far above its first-frame height was raised (m).
pub const RAISED_M: f64 = 0.01;
/// A cube whose final x–y is this far from its first-frame x–y was pushed (m).
pub const PUSHED_M: f64 = 0.01;
/// Fingers this far below their first-frame opening have closed (m).
pub const CLOSED_M: f64 = 0.005;

/// How a failed rollout failed ([`classify`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Some cube rose at least [`RAISED_M`], then the episode ended without a success.
    RaisedThenLost,
    /// The fingers closed past where a cube would have stopped them.
    ClosedOnNothing,
    /// The fingers closed on something and no cube rose.
    ClosedOnCube,
    /// The fingers never closed by [`CLOSED_M`].
    NeverClosed,
}

/// One rollout's frames as [`classify`] reads them: per frame, the finger opening (m) and every
/// cube's position (m).
#[derive(Clone, Debug, PartialEq)]
pub struct Frames {
    /// Finger opening per frame.
    pub finger: Vec<f64>,
    /// Per frame, each cube's `[x, y, z]`.
    pub cubes: Vec<Vec<[f64; 3]>>,
}

/// What one failed rollout did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Failed {
    /// How it failed.
    pub kind: Kind,
    /// Some cube was pushed by [`PUSHED_M`] or more.
    pub pushed: bool,
}

/// The kind of a failed rollout's `frames` with cubes of half-size `cube_half_size` (m), or
/// `None` when there are no frames.
pub fn classify(frames: &Frames, cube_half_size: f64) -> Option<Failed> {
    let first_finger = *frames.finger.first()?;
    let first = frames.cubes.first()?;
    let last = frames.cubes.last()?;
    let min_finger = frames.finger.iter().copied().fold(f64::INFINITY, f64::min);
    let raised = frames.cubes.iter().any(|cubes| {
        cubes
            .iter()
            .zip(first)
            .any(|(c, c0)| c[2] - c0[2] >= RAISED_M)
    });
    let pushed = last
        .iter()
        .zip(first)
        .any(|(c, c0)| (c[0] - c0[0]).hypot(c[1] - c0[1]) >= PUSHED_M);
    let kind = if raised {
        Kind::RaisedThenLost
    } else if min_finger < cube_half_size / 2.0 {
        Kind::ClosedOnNothing
    } else if min_finger <= first_finger - CLOSED_M {
        Kind::ClosedOnCube
    } else {
        Kind::NeverClosed
    };
    Some(Failed { kind, pushed })
}

/// A path's closest approach to the cubes' start positions ([`nearest_cube`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approach {
    /// The cube whose start position the path came closest to.
    pub cube: usize,
    /// That distance (m).
    pub distance_m: f64,
    /// The path's point there.
    pub at: [f64; 3],
}

/// The path's closest approach to the cubes' start positions (the first point of the path at
/// its smallest distance, the lower cube index on a tie); `None` without a path or goals.
pub fn nearest_cube(tcp: &[[f64; 3]], goals: &[[f64; 3]]) -> Option<Approach> {
    let mut best: Option<Approach> = None;
    for p in tcp {
        for (k, g) in goals.iter().enumerate() {
            let d = ((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2) + (p[2] - g[2]).powi(2)).sqrt();
            if best.is_none_or(|b| d < b.distance_m) {
                best = Some(Approach {
                    cube: k,
                    distance_m: d,
                    at: *p,
                });
            }
        }
    }
    best
}

/// `point`'s offset from `goals[cube]` along the x–y line towards the nearest other cube (m;
/// positive: between the cubes, short of this one; negative: past it); `None` with no other
/// cube or one at the same x–y.
pub fn toward_other(point: &[f64; 3], goals: &[[f64; 3]], cube: usize) -> Option<f64> {
    let g = goals.get(cube)?;
    let other = goals
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != cube)
        .map(|(_, o)| (o, (o[0] - g[0]).hypot(o[1] - g[1])))
        .filter(|&(_, d)| d > 0.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let (o, d) = other;
    let u = [(o[0] - g[0]) / d, (o[1] - g[1]) / d];
    Some((point[0] - g[0]) * u[0] + (point[1] - g[1]) * u[1])
}

/// Attempts and failures at one cube (the rollouts whose nearest cube it was).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CubeAttempts {
    /// Rollouts whose nearest cube this was.
    pub attempts: usize,
    /// Of those, the failed ones.
    pub failures: usize,
    /// `failures / attempts` (`None` without attempts).
    pub failure_rate: Option<f64>,
    /// The failed attempts' mean offset [`toward_other`] at their closest approach (m; `None`
    /// without failures or another cube).
    pub failure_toward_other_mean_m: Option<f64>,
    /// The successful attempts' mean offset [`toward_other`] at their closest approach (m).
    pub success_toward_other_mean_m: Option<f64>,
    /// The failed attempts' mean height above the cube's start position at their closest
    /// approach (m; `None` without failures).
    pub failure_above_mean_m: Option<f64>,
    /// The successful attempts' mean height above the cube's start position there (m).
    pub success_above_mean_m: Option<f64>,
}

/// One algorithm's failed rollouts, by kind.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct AlgorithmAnatomy {
    /// Rollouts.
    pub n_rollouts: usize,
    /// Failed rollouts.
    pub n_failures: usize,
    /// Failures of kind [`Kind::RaisedThenLost`].
    pub raised_then_lost: usize,
    /// Failures of kind [`Kind::ClosedOnNothing`].
    pub closed_on_nothing: usize,
    /// Failures of kind [`Kind::ClosedOnCube`].
    pub closed_on_cube: usize,
    /// Failures of kind [`Kind::NeverClosed`].
    pub never_closed: usize,
    /// Failures in which some cube was pushed.
    pub pushed_a_cube: usize,
    /// The failures' mean closest approach to their nearest cube (m; `None` without failures).
    pub failure_closest_approach_mean_m: Option<f64>,
    /// The successes' mean closest approach to their nearest cube (m; `None` without successes).
    pub success_closest_approach_mean_m: Option<f64>,
    /// Per cube (by index, as a string key: `"0"`, `"1"`, …).
    pub by_nearest_cube: BTreeMap<String, CubeAttempts>,
}

/// The `failure_anatomy.json` record of a run folder.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct FailureAnatomy {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The thresholds it was classified with (m): `raised`, `pushed`, `closed`, and the cube
    /// half-size of the run's scene.
    pub thresholds: BTreeMap<String, f64>,
    /// Per algorithm, by its name in `rollouts.json`.
    pub algorithms: BTreeMap<String, AlgorithmAnatomy>,
    /// What analysed it, when that was not the run itself ([`write_later`]: `sweep failures` on
    /// a run that finished before the study wrote this record, maybe at a later commit). `None`
    /// when the study wrote it ([`write()`]): the run's own `provenance.json` says what made it,
    /// and the record stays the same bits on any machine, as `summary.json` does.
    pub made_by: Option<study_kit::Provenance>,
}

fn bad(file: &Path, reason: impl Into<String>) -> Error {
    Error::FailureAnatomy {
        file: file.to_path_buf(),
        reason: reason.into(),
    }
}

#[derive(Deserialize)]
struct AlgorithmRecord {
    name: String,
    rollouts: Vec<Rollout>,
}

#[derive(Deserialize)]
struct SummaryScene {
    config: SummaryConfig,
}

#[derive(Deserialize)]
struct SummaryConfig {
    scene: glmm_sim::TwoBlockConfig,
}

/// Closest approaches' offsets from their cube: [`toward_other`] and above (m).
#[derive(Default)]
struct Offsets {
    toward: Vec<f64>,
    above: Vec<f64>,
}

/// One algorithm's anatomy from its rollouts and their frames (in the same order).
///
/// # Errors
/// `FailureAnatomy` naming `file` when the counts differ or a rollout has no frames.
pub fn of_algorithm(
    name: &str,
    rollouts: &[Rollout],
    frames: &[Frames],
    cube_half_size: f64,
    file: &Path,
) -> Result<AlgorithmAnatomy> {
    if rollouts.len() != frames.len() {
        return Err(bad(
            file,
            format!(
                "`{name}`: {} replays for {} rollouts",
                frames.len(),
                rollouts.len()
            ),
        ));
    }
    let mut a = AlgorithmAnatomy {
        n_rollouts: rollouts.len(),
        ..AlgorithmAnatomy::default()
    };
    for k in 0..rollouts.first().map_or(0, |r| r.goals.len()) {
        a.by_nearest_cube
            .insert(k.to_string(), CubeAttempts::default());
    }
    let (mut fail_d, mut ok_d) = (Vec::new(), Vec::new());
    // per cube, the closest approaches' offsets: [failed, successful]
    let mut offsets: BTreeMap<String, [Offsets; 2]> = BTreeMap::new();
    for (r, f) in rollouts.iter().zip(frames) {
        if let Some(n) = nearest_cube(&r.tcp, &r.goals) {
            let key = n.cube.to_string();
            let c = a.by_nearest_cube.entry(key.clone()).or_default();
            c.attempts += 1;
            if r.success {
                ok_d.push(n.distance_m);
            } else {
                c.failures += 1;
                fail_d.push(n.distance_m);
            }
            let o = &mut offsets.entry(key).or_default()[usize::from(r.success)];
            o.toward.extend(toward_other(&n.at, &r.goals, n.cube));
            o.above.push(n.at[2] - r.goals[n.cube][2]);
        }
        if r.success {
            continue;
        }
        a.n_failures += 1;
        let failed = classify(f, cube_half_size).ok_or_else(|| {
            bad(
                file,
                format!("`{name}` rollout {}: no replay frames", r.index),
            )
        })?;
        match failed.kind {
            Kind::RaisedThenLost => a.raised_then_lost += 1,
            Kind::ClosedOnNothing => a.closed_on_nothing += 1,
            Kind::ClosedOnCube => a.closed_on_cube += 1,
            Kind::NeverClosed => a.never_closed += 1,
        }
        a.pushed_a_cube += usize::from(failed.pushed);
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    for (k, c) in &mut a.by_nearest_cube {
        c.failure_rate = (c.attempts > 0).then(|| c.failures as f64 / c.attempts as f64);
        if let Some([failed, succeeded]) = offsets.get(k) {
            c.failure_toward_other_mean_m = mean(&failed.toward);
            c.failure_above_mean_m = mean(&failed.above);
            c.success_toward_other_mean_m = mean(&succeeded.toward);
            c.success_above_mean_m = mean(&succeeded.above);
        }
    }
    a.failure_closest_approach_mean_m = mean(&fail_d);
    a.success_closest_approach_mean_m = mean(&ok_d);
    Ok(a)
}

/// The anatomy of the finished run in `dir`, from its `summary.json` (the scene),
/// `rollouts.json` and `replays.safetensors`.
///
/// # Errors
/// I/O and JSON errors naming the file; `Replays` for a malformed replay file;
/// `FailureAnatomy` naming the file when an algorithm has no replays or their counts differ.
pub fn measure(dir: &Path) -> Result<FailureAnatomy> {
    let summary: SummaryScene = read_json(&dir.join("summary.json"), "read")?;
    let scene = summary.config.scene;
    let rpath = dir.join("rollouts.json");
    let records: Vec<AlgorithmRecord> = read_json(&rpath, "read")?;
    let replay_path = dir.join(legible_replay::REPLAYS_FILE);
    let replays = legible_replay::read_replays(&replay_path)?;
    let mut algorithms = BTreeMap::new();
    for rec in &records {
        let rep = replays.algorithm(&rec.name).ok_or_else(|| {
            bad(
                &replay_path,
                format!("no replays of `{}` (it is in rollouts.json)", rec.name),
            )
        })?;
        let frames: Vec<Frames> = rep
            .rollouts
            .iter()
            .map(|replay| Frames {
                finger: (0..replay.len()).filter_map(|k| replay.finger(k)).collect(),
                cubes: (0..replay.len())
                    .map(|k| {
                        (0..replays.n_cubes)
                            .filter_map(|c| replay.cube(k, c).map(|p| [p[0], p[1], p[2]]))
                            .collect()
                    })
                    .collect(),
            })
            .collect();
        let a = of_algorithm(
            &rec.name,
            &rec.rollouts,
            &frames,
            scene.cube_half_size,
            &replay_path,
        )?;
        algorithms.insert(rec.name.clone(), a);
    }
    let thresholds = BTreeMap::from([
        ("raised_m".to_string(), RAISED_M),
        ("pushed_m".to_string(), PUSHED_M),
        ("closed_m".to_string(), CLOSED_M),
        ("cube_half_size_m".to_string(), scene.cube_half_size),
    ]);
    Ok(FailureAnatomy {
        format_version: FORMAT_VERSION,
        thresholds,
        algorithms,
        made_by: None,
    })
}

/// [`measure`] the run in `dir` and write [`FILE_NAME`] into it atomically, without `made_by`
/// (what the study does: the run's `provenance.json` names what made it); returns its path.
///
/// # Errors
/// Those of [`measure`]; the write's.
pub fn write(dir: &Path) -> Result<PathBuf> {
    write_record(dir, &measure(dir)?)
}

/// [`write()`] for a run that finished before the study wrote this record: `made_by` is this
/// program's provenance (commit, CPU, the analysis's wall time).
///
/// # Errors
/// Those of [`measure`]; the write's.
pub fn write_later(dir: &Path) -> Result<PathBuf> {
    let t0 = std::time::Instant::now();
    let mut a = measure(dir)?;
    a.made_by = Some(study_kit::Provenance::collect(
        1,
        t0.elapsed().as_secs_f64(),
    ));
    write_record(dir, &a)
}

fn write_record(dir: &Path, a: &FailureAnatomy) -> Result<PathBuf> {
    let path = dir.join(FILE_NAME);
    study_kit::fs::write_json_atomic(&path, a)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 0.02;

    fn frames(finger: &[f64], cube_z: &[f64], cube_x_last: f64) -> Frames {
        let n = finger.len();
        Frames {
            finger: finger.to_vec(),
            cubes: (0..n)
                .map(|k| {
                    let x = if k + 1 == n { cube_x_last } else { 0.0 };
                    vec![[x, 0.1, cube_z[k]], [0.0, -0.1, 0.82]]
                })
                .collect(),
        }
    }

    #[test]
    fn each_kind_by_its_frames() {
        let z = [0.82, 0.82, 0.82];
        let closed_nothing = frames(&[0.04, 0.02, 0.0], &z, 0.0);
        assert_eq!(
            classify(&closed_nothing, H).unwrap().kind,
            Kind::ClosedOnNothing
        );
        // stopped by a cube at its half-size
        let on_cube = frames(&[0.04, 0.03, 0.0199], &z, 0.0);
        assert_eq!(classify(&on_cube, H).unwrap().kind, Kind::ClosedOnCube);
        // exactly half the half-size is still "stopped" (the rule is strictly below)
        let edge = frames(&[0.04, 0.03, H / 2.0], &z, 0.0);
        assert_eq!(classify(&edge, H).unwrap().kind, Kind::ClosedOnCube);
        let never = frames(&[0.04, 0.037, 0.0351], &z, 0.0);
        assert_eq!(classify(&never, H).unwrap().kind, Kind::NeverClosed);
        // raised wins over the fingers: a cube held, then dropped, then the fingers shut
        let raised = frames(&[0.04, 0.02, 0.0], &[0.82, 0.835, 0.82], 0.0);
        assert_eq!(classify(&raised, H).unwrap().kind, Kind::RaisedThenLost);
        let below = frames(&[0.04, 0.02, 0.0], &[0.82, 0.8299, 0.82], 0.0);
        assert_eq!(classify(&below, H).unwrap().kind, Kind::ClosedOnNothing);
    }

    #[test]
    fn pushed_by_the_final_x_y() {
        let z = [0.82, 0.82, 0.82];
        assert!(
            classify(&frames(&[0.04, 0.04, 0.04], &z, 0.011), H)
                .unwrap()
                .pushed
        );
        assert!(
            !classify(&frames(&[0.04, 0.04, 0.04], &z, 0.009), H)
                .unwrap()
                .pushed
        );
        assert!(
            classify(
                &Frames {
                    finger: vec![],
                    cubes: vec![]
                },
                H
            )
            .is_none()
        );
    }

    #[test]
    fn nearest_cube_is_the_closest_approach() {
        let goals = [[0.0, 0.1, 0.82], [0.0, -0.1, 0.82]];
        let tcp = [[0.0, 0.0, 1.0], [0.0, -0.08, 0.83], [0.0, 0.05, 0.9]];
        let n = nearest_cube(&tcp, &goals).unwrap();
        assert_eq!((n.cube, n.at), (1, tcp[1]));
        assert!((n.distance_m - (0.02f64.powi(2) + 0.01f64.powi(2)).sqrt()).abs() < 1e-12);
        assert!(nearest_cube(&[], &goals).is_none());
    }

    #[test]
    fn toward_other_is_signed_along_the_line_to_the_nearest_other_cube() {
        let goals = [[0.0, 0.1, 0.82], [0.0, -0.1, 0.82], [0.3, -0.1, 0.82]];
        // short of cube 1, towards cube 0 (its nearest other cube, .2 away; cube 2 is .3 away)
        let short = toward_other(&[0.05, -0.07, 0.9], &goals, 1).unwrap();
        assert!((short - 0.03).abs() < 1e-12, "{short}");
        // past it, away from cube 0
        let past = toward_other(&[0.0, -0.14, 0.82], &goals, 1).unwrap();
        assert!((past + 0.04).abs() < 1e-12, "{past}");
        // from cube 2 the nearest other cube is cube 1, along −x
        let from2 = toward_other(&[0.25, -0.1, 0.82], &goals, 2).unwrap();
        assert!((from2 - 0.05).abs() < 1e-12, "{from2}");
        // no other cube, or one at the same x–y, or no such cube
        assert!(toward_other(&[0.0; 3], &goals[..1], 0).is_none());
        assert!(toward_other(&[0.0; 3], &[[0.0; 3], [0.0, 0.0, 1.0]], 0).is_none());
        assert!(toward_other(&[0.0; 3], &goals, 3).is_none());
    }

    fn rollout(index: usize, success: bool, tcp: Vec<[f64; 3]>) -> Rollout {
        Rollout {
            index,
            env_seed: 0,
            commanded: 0,
            success,
            lifted: success.then_some(0),
            steps: tcp.len(),
            tcp,
            goals: vec![[0.0, 0.1, 0.82], [0.0, -0.1, 0.82]],
            legibility_raw: None,
            failure: None,
            frames: vec![],
        }
    }

    #[test]
    fn counts_add_up_per_algorithm_and_cube() {
        let z = [0.82, 0.82, 0.82];
        let rs = vec![
            rollout(0, true, vec![[0.0, 0.1, 0.825]]),
            rollout(1, false, vec![[0.0, -0.07, 0.82]]),
            rollout(2, false, vec![[0.0, -0.09, 0.82]]),
        ];
        let fs = vec![
            frames(&[0.04, 0.02, 0.02], &[0.82, 0.9, 0.9], 0.0),
            frames(&[0.04, 0.02, 0.0], &z, 0.02),
            frames(&[0.04, 0.04, 0.04], &z, 0.0),
        ];
        let a = of_algorithm("X", &rs, &fs, H, Path::new("f")).unwrap();
        assert_eq!((a.n_rollouts, a.n_failures), (3, 2));
        assert_eq!((a.closed_on_nothing, a.never_closed), (1, 1));
        assert_eq!((a.raised_then_lost, a.closed_on_cube), (0, 0));
        assert_eq!(a.pushed_a_cube, 1);
        let c1 = &a.by_nearest_cube["1"];
        assert_eq!(
            (c1.attempts, c1.failures, c1.failure_rate),
            (2, 2, Some(1.0))
        );
        let c0 = &a.by_nearest_cube["0"];
        assert_eq!(
            (c0.attempts, c0.failures, c0.failure_rate),
            (1, 0, Some(0.0))
        );
        assert!((a.failure_closest_approach_mean_m.unwrap() - 0.02).abs() < 1e-12);
        // the failures at cube 1 stopped .03 and .01 short of it, towards cube 0, at its height
        assert!((c1.failure_toward_other_mean_m.unwrap() - 0.02).abs() < 1e-12);
        assert!(c1.failure_above_mean_m.unwrap().abs() < 1e-12);
        assert_eq!(
            (c1.success_toward_other_mean_m, c1.success_above_mean_m),
            (None, None)
        );
        // the success at cube 0 was on it, .005 above
        assert!(c0.success_toward_other_mean_m.unwrap().abs() < 1e-12);
        assert!((c0.success_above_mean_m.unwrap() - 0.005).abs() < 1e-12);
        assert_eq!(c0.failure_toward_other_mean_m, None);
        assert!((a.success_closest_approach_mean_m.unwrap() - 0.005).abs() < 1e-12);
        let err = of_algorithm("X", &rs, &fs[..2], H, Path::new("f")).unwrap_err();
        assert!(
            err.to_string().contains("2 replays for 3 rollouts"),
            "{err}"
        );
    }
}
