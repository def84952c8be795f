//! The study with more than two goals (issue 30): a tiny three-cube study runs end to end with
//! every cube in its records (rollouts, replays, demos, per-goal accuracy, the posterior's N-goal
//! calibration, the classifier's held-out accuracy over three classes); a goal count, scene,
//! model width or demos file that disagree are refused before anything is written.

mod common;

use glmm_study::{Error, StudyConfig};
use legible_replay::{REPLAYS_FILE, read_replays};

fn three(out: &std::path::Path) -> StudyConfig {
    let mut cfg = common::tiny(out);
    cfg.n_demos = 30; // 27 train, 3 held out: one per cube
    cfg.n_rollouts = 6;
    cfg.set_goals(3).unwrap();
    cfg
}

#[test]
fn a_three_goal_study_records_every_cube() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("three");
    let cfg = three(&out);
    assert_eq!(cfg.scene.n_cubes(), 3);
    assert_eq!(cfg.vae_model.obs_dim, 39);
    glmm_study::run(&cfg).unwrap();
    let s = common::summary_json(&out);
    assert_eq!(s["config"]["goals"], 3);
    assert_eq!(s["config"]["scene"]["layout"]["n_cubes"], 3);
    assert_eq!(s["demos"]["n_per_target"], serde_json::json!([10, 10, 10]));
    let cal = &s["diagnostics"]["posterior_legibility"]["calibration"];
    assert_eq!(cal["n_goals"], 3, "{cal}");
    assert!(cal["beta"].as_f64().unwrap() > 0.0);
    for (name, a) in s["algorithms"].as_object().unwrap() {
        let by = a["goal_accuracy_by_goal"].as_object().unwrap();
        assert_eq!(
            by.keys().collect::<Vec<_>>(),
            ["cube0", "cube1", "cube2"],
            "{name}"
        );
        for v in by.values() {
            let v = v.as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{name}: {v}");
        }
    }
    // The classifier's held-out accuracy, over three classes.
    let held_out = s["training"]
        .as_array()
        .unwrap()
        .iter()
        .find_map(|t| t.get("held_out").filter(|h| !h.is_null()))
        .expect("the classifier's held-out accuracy");
    assert_eq!(held_out["n_demos"], 3, "{held_out}");
    let acc = held_out["overall"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&acc));
    // Rollouts: three goals each, commanded i mod 3.
    let glmm = common::rollouts_of(&out, "GLMM");
    for (i, r) in glmm.as_array().unwrap().iter().enumerate() {
        assert_eq!(r["goals"].as_array().unwrap().len(), 3);
        assert_eq!(r["commanded"].as_u64().unwrap() as usize, i % 3);
    }
    // Replays hold three cubes; their first frame's cubes stand at the goals.
    let rep = read_replays(&out.join(REPLAYS_FILE)).unwrap();
    assert_eq!((rep.n_cubes, rep.columns.len()), (3, 8 + 21));
    let g = &rep.algorithm("GLMM").unwrap().rollouts[0];
    let goals = glmm[0]["goals"].as_array().unwrap();
    for (c, goal) in goals.iter().enumerate() {
        for (j, want) in goal.as_array().unwrap().iter().enumerate() {
            assert!((g.cube(0, c).unwrap()[j] - want.as_f64().unwrap()).abs() < 1e-5);
        }
    }
    // The demos file is a three-cube robomimic file the robomimic crate reads back as such.
    let ds = robomimic::Dataset::read_n_cubes(out.join("demos.hdf5"), 3).unwrap();
    assert_eq!(ds.demos.len(), 30);
    assert!(ds.demos[0].obs.contains_key("cubeC_pos"));
    // Tables print the per-goal accuracy.
    let tables = std::fs::read_to_string(out.join("tables.txt")).unwrap();
    assert!(
        tables.contains("Goal accuracy by commanded cube"),
        "{tables}"
    );
}

#[test]
fn a_five_goal_study_runs_with_every_cube() {
    common::require_one_compute_thread();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("five");
    let mut cfg = common::tiny(&out);
    cfg.n_demos = 50;
    cfg.n_rollouts = 10;
    cfg.set_goals(5).unwrap();
    assert_eq!(cfg.scene.table_size[1], 1.0);
    glmm_study::run(&cfg).unwrap();
    let s = common::summary_json(&out);
    assert_eq!(
        s["demos"]["n_per_target"],
        serde_json::json!([10, 10, 10, 10, 10])
    );
    assert_eq!(
        s["diagnostics"]["posterior_legibility"]["calibration"]["n_goals"],
        5
    );
    let rep = read_replays(&out.join(REPLAYS_FILE)).unwrap();
    assert_eq!(rep.n_cubes, 5);
    let glmm = common::rollouts_of(&out, "GLMM");
    for (i, r) in glmm.as_array().unwrap().iter().enumerate() {
        assert_eq!(r["commanded"].as_u64().unwrap() as usize, i % 5);
    }
}

#[test]
fn disagreeing_goal_counts_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    // Out of range.
    for n in [0, 1, 6] {
        let mut c = common::tiny(&out);
        let before = c.clone();
        match c.set_goals(n) {
            Err(Error::Sim(glmm_sim::Error::CubeCount { field, found, .. })) => {
                assert_eq!((field, found), ("goals", n));
            }
            other => panic!("goals {n}: {other:?}"),
        }
        assert_eq!(c, before, "a refused set_goals leaves the config as it was");
        c.goals = n;
        match glmm_study::run(&c) {
            Err(Error::InvalidConfig { field, reason }) => {
                assert_eq!(field, "goals");
                assert!(reason.contains(&n.to_string()), "{reason}");
            }
            other => panic!("goals {n}: {:?}", other.map(|_| ())),
        }
    }
    // A scene of four cubes for three goals.
    let mut c = three(&out);
    c.scene.layout.as_mut().unwrap().n_cubes = 4;
    match glmm_study::run(&c) {
        Err(Error::GoalCount {
            field,
            goals,
            found,
            ..
        }) => assert_eq!(
            (field.as_str(), goals, found),
            ("scene.layout.n_cubes", 3, 4)
        ),
        other => panic!("{:?}", other.map(|_| ())),
    }
    // Three goals with the two-cube observation width.
    let mut c = three(&out);
    c.vae_model.obs_dim = 29;
    match glmm_study::run(&c) {
        Err(Error::InvalidConfig { field, reason }) => {
            assert_eq!(field, "vae_model.obs_dim");
            assert!(reason.contains("29") && reason.contains("39"), "{reason}");
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    // Three goals without a scene layout: `goals` alone is resolved, not silently two cubes.
    let mut c = common::tiny(&out);
    c.goals = 3;
    c.vae_model.obs_dim = 39;
    assert!(matches!(
        glmm_study::run(&c),
        Err(Error::GoalCount {
            found: 2,
            goals: 3,
            ..
        })
    ));
    c.resolve_goals().unwrap();
    assert_eq!(c.scene.n_cubes(), 3);
    assert!(!out.exists(), "nothing written for a refused config");
    // A two-cube demos file for a three-goal study.
    let demos = dir.path().join("two_cube_demos.hdf5");
    let ds = demonstrator::to_dataset(
        demonstrator::make_demos(4, 0).unwrap(),
        &glmm_sim::TwoBlockConfig::default(),
        &demonstrator::DemonstratorConfig::default(),
        0,
    )
    .unwrap();
    ds.write_atomic(&demos).unwrap();
    let mut c = three(&out);
    c.demos_path = Some(demos.clone());
    match glmm_study::run(&c) {
        Err(Error::Dataset(robomimic::Error::CubeCount {
            file,
            expected,
            found,
            ..
        })) => {
            assert_eq!(file, demos);
            assert_eq!((expected, found), (3, 2));
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    assert!(!out.exists(), "nothing written for a refused demos file");
}
