//! The demonstrator with three and five goals (issue 30): each approach mode reaches the commanded
//! cube on its first attempt in ≥ 95 % of demos, per commanded cube; the recorded observations
//! carry every cube; the deceptive mode heads for another cube first.

use std::collections::BTreeMap;

use demonstrator::{
    ApproachMode, DemonstratorConfig, MakeDemosReport, eq8_scores, make_demos_report,
};
use glmm_sim::{Cube, TwoBlockConfig, TwoBlockEnv, obs_layout};

fn report(n_cubes: usize, n: usize, seed: u64) -> (TwoBlockConfig, MakeDemosReport) {
    let sim = TwoBlockConfig::with_goals(n_cubes, "goals").unwrap();
    let r = make_demos_report(&sim, &DemonstratorConfig::default(), n, seed, |_| {}).unwrap();
    (sim, r)
}

/// Demos whose first attempt succeeded (a demo's failed attempts all come before its success).
fn first_attempt_rate(r: &MakeDemosReport, cube: usize) -> (usize, usize) {
    let demos: Vec<usize> = (0..r.demos.len())
        .filter(|&i| r.demos[i].target == Some(cube))
        .collect();
    let first = demos
        .iter()
        .filter(|&&i| !r.failures.iter().any(|f| f.demo_index == i))
        .count();
    (first, demos.len())
}

#[test]
fn three_and_five_goals_reach_the_commanded_cube_on_first_attempts() {
    for (n_cubes, n) in [(3, 280), (5, 280)] {
        let (sim, r) = report(n_cubes, n, 0);
        assert_eq!(r.demos.len(), n);
        let mut first_all = 0;
        for cube in 0..n_cubes {
            let (first, of) = first_attempt_rate(&r, cube);
            eprintln!("N = {n_cubes}, cube {cube}: {first}/{of} first attempts");
            assert!(
                of == n / n_cubes || of == n / n_cubes + 1,
                "balanced targets"
            );
            assert!(
                first as f64 >= 0.95 * of as f64,
                "N = {n_cubes}, cube {cube}: {first}/{of} first attempts"
            );
            first_all += first;
        }
        assert!(
            first_all as f64 >= 0.95 * n as f64,
            "N = {n_cubes}: {first_all}/{n} first attempts"
        );
        // Every recorded demo, replayed open loop, lifts its commanded cube at its last step.
        let mut env = TwoBlockEnv::new(sim).unwrap();
        for d in &r.demos {
            assert_eq!(d.obs.len(), obs_layout(n_cubes).len(), "{}", d.name);
            for (key, _) in obs_layout(n_cubes) {
                assert!(d.obs.contains_key(*key), "{}: no {key}", d.name);
            }
            env.reset(d.reset_seed.unwrap());
            let mut last = None;
            for a in d.actions.rows() {
                last = Some(env.step(a).unwrap());
            }
            let last = last.unwrap();
            assert!(last.success, "{}", d.name);
            assert_eq!(last.lifted.map(Cube::index), d.target, "{}", d.name);
        }
    }
}

#[test]
fn every_mode_works_on_five_cubes_and_eq8_is_ordered_by_mode() {
    // One mode at a time, so each is exercised on every cube, including the row's middle, where
    // the others' centroid has no side and the legible swerve is radial.
    let sim = TwoBlockConfig::with_goals(5, "goals").unwrap();
    let mut mean = BTreeMap::new();
    for (k, mode) in ApproachMode::ALL.into_iter().enumerate() {
        let mut w = [0.0; 4];
        w[k] = 1.0;
        let cfg = DemonstratorConfig {
            mode_weights: w,
            ..Default::default()
        };
        let r = make_demos_report(&sim, &cfg, 40, 1, |_| {}).unwrap();
        eprintln!("{mode:?}: {} attempts for 40 demos", r.attempts);
        assert!(
            r.attempts <= 42,
            "{mode:?}: {} attempts for 40 demos",
            r.attempts
        );
        let s = eq8_scores(&r.demos).unwrap();
        mean.insert(mode, s.iter().sum::<f64>() / s.len() as f64);
    }
    eprintln!("mean raw Eq. 8 by mode, five cubes: {mean:?}");
    // As with two cubes: away from the others beats straight, which beats towards one of them.
    assert!(
        mean[&ApproachMode::Legible] > mean[&ApproachMode::Straight],
        "{mean:?}"
    );
    assert!(
        mean[&ApproachMode::Straight] > mean[&ApproachMode::Deceptive],
        "{mean:?}"
    );
}
