//! The experiment on the committed stimulus fixture (`tests/fixtures/seed0_trimmed`: the first 16
//! rollouts of VAE, G-VAE and GLMM of the default seed-0 study run, trimmed by
//! `scripts/trim_study_output.py`): loading, the replay against the study's records, the balanced
//! seeded schedule, sessions and the simulated observers.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use watch_predict::{
    Answer, Design, Error, StimulusSet, WatchSession, dragan_posterior_observer, observer_answer,
    schedule, simulate_session,
};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/seed0_trimmed")
}

fn small() -> Design {
    Design {
        trials_per_cell: 2,
        catch_trials: 2,
        ..Default::default()
    }
}

#[test]
fn the_stimuli_are_the_successful_rollouts_and_replay_what_the_study_recorded() {
    let set = StimulusSet::load(&fixture()).unwrap();
    assert_eq!(set.algorithms, ["VAE", "G-VAE", "GLMM"]);
    let rec: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture().join("rollouts.json")).unwrap()).unwrap();
    let mut n_success = 0;
    for alg in rec.as_array().unwrap() {
        for r in alg["rollouts"].as_array().unwrap() {
            if !r["success"].as_bool().unwrap() {
                continue;
            }
            n_success += 1;
            let id = watch_predict::StimulusId {
                run: ".".into(),
                algorithm: alg["name"].as_str().unwrap().into(),
                index: r["index"].as_u64().unwrap() as usize,
            };
            let s = set.get(&id).unwrap();
            assert_eq!(s.lifted as u64, r["lifted"].as_u64().unwrap());
            assert_eq!(s.replay.len(), s.steps + 1);
            assert!((s.dt - 0.05).abs() < 1e-12);
            // Forward kinematics of the recorded joint angles is the recorded TCP (f32 frames).
            let tcp = r["tcp"].as_array().unwrap();
            assert_eq!(tcp.len(), s.steps);
            for (k, p) in tcp.iter().enumerate() {
                for j in 0..3 {
                    let want = p[j].as_f64().unwrap();
                    assert!((s.tcp[k][j] - want).abs() < 2e-5, "{id} frame {k}");
                }
            }
            // Eq. 8 on the study's normaliser (fitted to the demos: a rollout may lie outside
            // [0, 1]); the posterior measure is a probability integral.
            assert!(s.eq8.is_finite() && (0.0..=1.0).contains(&s.posterior));
        }
    }
    assert_eq!(set.stimuli.len(), n_success);
    assert!((set.scene.table_height - 0.8).abs() < 1e-12);
}

#[test]
fn each_participant_sees_every_algorithm_and_cube_equally_often_in_a_seeded_order() {
    let set = StimulusSet::load(&fixture()).unwrap();
    let d = small();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for p in 0..8 {
        let plan = schedule(&d, &set, p).unwrap();
        assert_eq!(plan.len(), d.n_trials());
        assert_eq!(plan, schedule(&d, &set, p).unwrap(), "same seed, same plan");
        let mut cells: BTreeMap<(String, usize), usize> = BTreeMap::new();
        for t in plan.iter().filter(|t| !t.catch) {
            *cells
                .entry((t.stimulus.algorithm.clone(), t.answer))
                .or_default() += 1;
            *seen.entry(t.stimulus.to_string()).or_default() += 1;
            assert_eq!(set.get(&t.stimulus).unwrap().lifted, t.answer);
        }
        assert_eq!(cells.len(), 6);
        assert!(cells.values().all(|&n| n == 2), "{cells:?}");
        let catches: Vec<_> = plan.iter().enumerate().filter(|(_, t)| t.catch).collect();
        assert_eq!(catches.len(), 2);
        assert!(
            catches.iter().all(|(i, _)| *i >= 2),
            "never the first two trials"
        );
        assert_ne!(
            catches[0].1.answer, catches[1].1.answer,
            "catch cubes alternate"
        );
        for (_, c) in catches {
            let s = set.get(&c.stimulus).unwrap();
            let g = s.goals[s.lifted];
            let p = s.tcp[c.start_frame];
            let dist =
                ((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2) + (p[2] - g[2]).powi(2)).sqrt();
            assert!(dist <= d.catch_distance + 1e-12 && c.start_frame > 0);
        }
    }
    assert_ne!(
        schedule(&d, &set, 0).unwrap(),
        schedule(&d, &set, 1).unwrap()
    );
    // The rotation spreads the participants over the rollouts: 8 participants × 12 test trials
    // over the eligible rollouts, none shown more than ⌈8·2/m⌉ times within its cell.
    let max = *seen.values().max().unwrap();
    assert!(max <= 4, "a rollout shown {max} times");
}

#[test]
fn a_session_records_answers_ratings_and_catch_failures_and_refuses_bad_ones() {
    let set = StimulusSet::load(&fixture()).unwrap();
    let d = Design {
        screen_out_url: Some("https://example.org/out".into()),
        screen_out_after: 1,
        ..small()
    };
    let mut s = WatchSession::new(&d, &set, 3).unwrap();
    let bad = |s: &mut WatchSession, a: Answer, field: &str| match s.answer(&set, &a) {
        Err(Error::Answer { field: f, .. }) => assert_eq!(f, field),
        other => panic!("{field}: {other:?}"),
    };
    bad(
        &mut s,
        Answer {
            trial: 1,
            choice: 0,
            t_press: 1.0,
        },
        "trial",
    );
    bad(
        &mut s,
        Answer {
            trial: 0,
            choice: 2,
            t_press: 1.0,
        },
        "choice",
    );
    bad(
        &mut s,
        Answer {
            trial: 0,
            choice: 0,
            t_press: f64::NAN,
        },
        "t_press",
    );
    bad(
        &mut s,
        Answer {
            trial: 0,
            choice: 0,
            t_press: -0.1,
        },
        "t_press",
    );
    assert_eq!(s.n_done(), 0);
    while let Some((i, p)) = s.next_trial() {
        let (catch, answer) = (p.catch, p.answer);
        let choice = if catch { 1 - answer } else { answer };
        let r = s
            .answer(
                &set,
                &Answer {
                    trial: i,
                    choice,
                    t_press: 1.0,
                },
            )
            .unwrap();
        assert_eq!(r.correct, !catch);
        if r.correct {
            assert!((r.score - (1.0 - 1.0 / r.duration)).abs() < 1e-12);
        } else {
            assert_eq!(r.score, 0.0);
        }
        s.rate(i, 5).unwrap();
        s.rate(i, 5).unwrap();
        assert!(s.rate(i, 6).is_err() && s.rate(i, 0).is_err() && s.rate(i + 1, 5).is_err());
        if s.screened_out(&d) {
            break;
        }
    }
    assert_eq!(s.failed_catches(), 1);
    assert!(
        s.finished(&d) && s.n_done() < s.n_trials(),
        "screened out at the first failed catch"
    );
    assert_eq!(s.records.last().unwrap().confidence, Some(5));
    let back: WatchSession = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    assert_eq!(back, s);
}

#[test]
fn the_dragan_observer_answers_from_the_path_alone() {
    let set = StimulusSet::load(&fixture()).unwrap();
    let d = small();
    let obs = dragan_posterior_observer(140.0, 0.05);
    let a = simulate_session(&d, &set, 0, &obs).unwrap();
    assert_eq!(a, simulate_session(&d, &set, 0, &obs).unwrap());
    assert_eq!(a.n_done(), d.n_trials());
    // Most motions are read correctly. A catch trial starts at the cube: from there the path's
    // displacement says little to the posterior (it is relative to the first frame shown), so the
    // observer may only answer at the end — the robot's cube, correct.
    let correct = a.records.iter().filter(|r| r.correct).count();
    assert!(correct * 10 >= a.n_done() * 7, "{correct}/{}", a.n_done());
    for r in &a.records {
        assert!(r.t_press >= obs.reaction_time - 1e-9);
        if r.catch {
            assert!(r.correct, "catch trial {r:?}");
        }
        let again = observer_answer(&obs, &set, r.trial, &a.plan[r.trial]).unwrap();
        assert_eq!((again.choice, again.t_press), (r.choice, r.t_press));
    }
}

#[test]
fn bad_folders_and_designs_are_refused_naming_the_file_or_field() {
    let dir = tempfile::tempdir().unwrap();
    match StimulusSet::load(dir.path()) {
        Err(Error::Stimuli { path, .. }) => assert_eq!(path, dir.path()),
        other => panic!("{other:?}"),
    }
    for f in ["rollouts.json", "summary.json", "replays.safetensors"] {
        std::fs::copy(fixture().join(f), dir.path().join(f)).unwrap();
    }
    StimulusSet::load(dir.path()).unwrap();
    // A summary whose scores do not match the rollouts.
    let sp = dir.path().join("summary.json");
    let mut s: serde_json::Value = serde_json::from_slice(&std::fs::read(&sp).unwrap()).unwrap();
    s["algorithms"]["GLMM"]["legibility"]
        .as_array_mut()
        .unwrap()
        .pop();
    std::fs::write(&sp, serde_json::to_vec(&s).unwrap()).unwrap();
    match StimulusSet::load(dir.path()) {
        Err(Error::Stimuli { path, reason }) => {
            assert_eq!(path, sp);
            assert!(reason.contains("GLMM"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    // A study of three goals is not a red-or-green stimulus.
    let mut s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture().join("summary.json")).unwrap()).unwrap();
    s["config"]["goals"] = 3.into();
    std::fs::write(&sp, serde_json::to_vec(&s).unwrap()).unwrap();
    match StimulusSet::load(dir.path()) {
        Err(Error::Stimuli { path, reason }) => {
            assert_eq!(path, sp);
            assert!(reason.contains("3 goals"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    std::fs::write(&sp, b"{").unwrap();
    assert!(
        matches!(StimulusSet::load(dir.path()), Err(Error::Stimuli { path, .. }) if path == sp)
    );
    std::fs::copy(fixture().join("summary.json"), &sp).unwrap();
    std::fs::write(dir.path().join("replays.safetensors"), b"nope").unwrap();
    assert!(matches!(
        StimulusSet::load(dir.path()),
        Err(Error::Replay(_))
    ));
    // Designs that do not fit the stimuli.
    let set = StimulusSet::load(&fixture()).unwrap();
    for (d, field) in [
        (
            Design {
                algorithms: vec!["DDPM".into()],
                ..small()
            },
            "algorithms",
        ),
        (
            Design {
                trials_per_cell: 40,
                ..small()
            },
            "trials_per_cell",
        ),
        (
            Design {
                catch_distance: 1e-6,
                ..small()
            },
            "catch_distance",
        ),
    ] {
        match schedule(&d, &set, 0) {
            Err(Error::Design { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
}

#[test]
fn a_sweep_folder_gives_the_stimuli_of_every_run_named_by_run() {
    let dir = tempfile::tempdir().unwrap();
    for run in ["seed=0", "seed=1"] {
        let d = dir.path().join("runs").join(run);
        std::fs::create_dir_all(&d).unwrap();
        for f in ["rollouts.json", "summary.json", "replays.safetensors"] {
            std::fs::copy(fixture().join(f), d.join(f)).unwrap();
        }
    }
    // A run folder without records (a run not finished) is not a stimulus source.
    std::fs::create_dir_all(dir.path().join("runs").join("seed=2")).unwrap();
    let one = StimulusSet::load(&fixture()).unwrap();
    let sweep = StimulusSet::load(dir.path()).unwrap();
    assert_eq!(sweep.stimuli.len(), 2 * one.stimuli.len());
    assert_eq!(sweep.algorithms, one.algorithms);
    assert_eq!(sweep.posterior_beta, one.posterior_beta);
    let runs: std::collections::BTreeSet<&str> =
        sweep.stimuli.iter().map(|s| s.id.run.as_str()).collect();
    assert_eq!(runs.into_iter().collect::<Vec<_>>(), ["seed=0", "seed=1"]);
    assert!(sweep.stimuli[0].id.to_string().starts_with("seed=0/VAE/"));
    // Twice the rollouts per cell: a design one run could not fill is scheduled.
    let d = Design {
        trials_per_cell: 10,
        catch_trials: 0,
        ..Default::default()
    };
    assert!(schedule(&d, &one, 0).is_err());
    assert_eq!(schedule(&d, &sweep, 0).unwrap().len(), 60);
}
