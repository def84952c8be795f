//! Cross-module behaviour: the two legibility metrics agree on the ordering of approach modes, and a
//! study summary (normaliser fitted on demos → rollouts scored → box stats / tests) runs end to end.

use approx::assert_relative_eq;
use glmm_metrics::{
    Eq8Normaliser, GoalPosterior, GoalPosteriorConfig, NormaliserMode, Rollout, box_stats,
    distance_legibility, mann_whitney_u, summarise_rollouts,
};

const GOALS: [[f64; 3]; 2] = [[0.0, 0.1, 0.82], [0.0, -0.1, 0.82]];

/// A min-jerk approach from above the table to cube `target` with a lateral swerve of `swerve` metres
/// (positive = away from the other cube), 60 samples at 20 Hz.
fn approach(target: usize, swerve: f64) -> (Vec<f64>, Vec<[f64; 3]>) {
    let start = [-0.15, 0.0, 1.0];
    let g = GOALS[target];
    let away = if g[1] > 0.0 { 1.0 } else { -1.0 };
    let times: Vec<f64> = (0..60).map(|k| k as f64 * 0.05).collect();
    let path = (0..60)
        .map(|k| {
            let s = k as f64 / 59.0;
            let m = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            [
                start[0] + (g[0] - start[0]) * m,
                start[1] + (g[1] - start[1]) * m + away * swerve * (std::f64::consts::PI * m).sin(),
                start[2] + (g[2] - start[2]) * m,
            ]
        })
        .collect();
    (times, path)
}

#[test]
fn eq8_and_dragan_agree_legible_over_straight_over_deceptive() {
    let obs = GoalPosterior::uniform(
        GOALS.to_vec(),
        GoalPosteriorConfig {
            beta: 100.0,
            ..Default::default()
        },
    )
    .unwrap();
    for target in 0..2 {
        let modes = [0.08, 0.0, -0.05]; // legible, straight, deceptive
        let eq8: Vec<f64> = modes
            .iter()
            .map(|&w| distance_legibility(&approach(target, w).1, &GOALS, target).unwrap())
            .collect();
        let dragan: Vec<f64> = modes
            .iter()
            .map(|&w| {
                let (t, x) = approach(target, w);
                obs.legibility(&t, &x, target).unwrap()
            })
            .collect();
        assert!(eq8[0] > eq8[1] && eq8[1] > eq8[2], "Eq. 8 ordering {eq8:?}");
        assert!(
            dragan[0] > dragan[1] && dragan[1] > dragan[2],
            "Dragan ordering {dragan:?}"
        );
        // the deceptive approach first looks like the other goal
        let (t, x) = approach(target, -0.05);
        let curve = obs.curves(&t, &x).unwrap().goal_curve(target).unwrap();
        assert!(curve[10] < 0.5 && curve[59] > 0.5);
    }
}

#[test]
fn study_summary_end_to_end() {
    let demos: Vec<(Vec<f64>, Vec<[f64; 3]>, usize)> = (0..12)
        .map(|k| {
            let (t, x) = approach(k % 2, -0.05 + 0.13 * k as f64 / 11.0);
            (t, x, k % 2)
        })
        .collect();
    let demo_rollouts: Vec<Rollout> = demos
        .iter()
        .map(|(_, x, g)| Rollout {
            path: x,
            goals: &GOALS,
            lifted: Some(*g),
            commanded: None,
        })
        .collect();
    let norm = Eq8Normaliser::fit_rollouts(&demo_rollouts, NormaliserMode::Global).unwrap();
    // the demos themselves span exactly [0, 1]
    let s = summarise_rollouts(&demo_rollouts, &norm).unwrap();
    let b = box_stats(&s.legibility).unwrap();
    assert_relative_eq!(
        s.legibility.iter().copied().fold(f64::INFINITY, f64::min),
        0.0,
        epsilon = 1e-12
    );
    assert_relative_eq!(
        s.legibility
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max),
        1.0,
        epsilon = 1e-12
    );
    assert!(b.q1 <= b.median && b.median <= b.q3);
    // two "algorithms": one swerving away (legible), one deceptive, one of its rollouts failed
    let legible: Vec<_> = (0..6)
        .map(|k| approach(k % 2, 0.07 + 0.002 * k as f64))
        .collect();
    let deceptive: Vec<_> = (0..6)
        .map(|k| approach(k % 2, -0.04 - 0.002 * k as f64))
        .collect();
    let roll = |v: &[(Vec<f64>, Vec<[f64; 3]>)], fail: bool| -> Vec<f64> {
        let r: Vec<Rollout> = v
            .iter()
            .enumerate()
            .map(|(k, (_, x))| Rollout {
                path: x,
                goals: &GOALS,
                lifted: if fail && k == 0 { None } else { Some(k % 2) },
                commanded: Some(k % 2),
            })
            .collect();
        let s = summarise_rollouts(&r, &norm).unwrap();
        assert_eq!(s.goal_accuracy, Some(1.0));
        s.legibility
    };
    let (a, d) = (roll(&legible, false), roll(&deceptive, true));
    assert_eq!((a.len(), d.len()), (6, 5));
    let t = mann_whitney_u(&a, &d).unwrap();
    // complete separation with 6 vs 5, exact: p = 2 / C(11, 5) = 2 / 462;
    // stats.mannwhitneyu([10,11,12,13,14,15],[0,1,2,3,4]) -> statistic=30.0, pvalue=0.004329004329004329
    assert_eq!(t.statistic, 30.0);
    assert_relative_eq!(t.p_value, 2.0 / 462.0, max_relative = 1e-12);
}
