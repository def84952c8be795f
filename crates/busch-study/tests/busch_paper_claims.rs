//! The paper's claims as figures of a run (`summary.claims`), the summary of a run's own sessions
//! (what a browser study's export computes) and the θ units rule's geometry.

use busch_study::{
    DmpPolicy, Experiment, PolicyConfig, PolicyKind, ProtocolConfig, Robot, StraightLine,
    StudyConfig, WorldConfig, run_study, summarise_sessions,
};

fn short(experiments: Vec<Experiment>) -> StudyConfig {
    StudyConfig {
        experiments,
        observers_ab: 2,
        observers_c: 2,
        observers_d: 2,
        d_sequences: 1,
        protocol: ProtocolConfig {
            habituation_trials: 16,
            optimisation_trials: 48,
            ..Default::default()
        },
        threads: 1,
        out: None,
        figures: false,
        quiet: true,
        ..Default::default()
    }
}

#[test]
fn claims_are_the_summarys_own_figures_and_only_for_experiments_that_ran() {
    let s = run_study(&short(vec![Experiment::A])).unwrap();
    let ids: Vec<&str> = s.claims.keys().map(String::as_str).collect();
    assert_eq!(ids, ["A1", "A2", "A3"]);
    let a = s.a.as_ref().unwrap();
    assert_eq!(a.habituation_end_block, 1);
    let (h, e) = (&a.key_blocks[1], a.key_blocks.last().unwrap());
    assert_eq!(h.block, 1);
    assert_eq!(e.block, 7);
    assert_eq!(s.claims["A1"].size, -a.optimisation_change_percent);
    assert_eq!(s.claims["A2"].size, h.completion - e.completion);
    assert_eq!(s.claims["A3"].size, h.errors - e.errors);
    let p = |name: &str| a.tests[name].map(|t| t.p_value);
    assert_eq!(
        s.claims["A1"].p,
        p("wilcoxon_t_subject_habituation_end_vs_optimisation_end")
    );
    assert_eq!(
        s.claims["A3"].p,
        p("wilcoxon_errors_habituation_end_vs_optimisation_end")
    );
    // The robot's misses are part of the errors, block by block.
    for (m, err) in a.blocks.robot_misses.iter().zip(&a.blocks.errors) {
        assert!(*m <= *err + 1e-12, "misses {m} > errors {err}");
    }
    let table = s.tables();
    assert!(table.contains("The paper's claims"), "{table}");
}

#[test]
fn a_runs_summary_is_the_summary_of_its_own_sessions() {
    let cfg = short(vec![Experiment::C, Experiment::D]);
    let s = run_study(&cfg).unwrap();
    for id in ["A1", "B1", "C1", "C2", "D1", "D2"] {
        assert!(s.claims.contains_key(id), "{id} missing: {:?}", s.claims);
    }
    let c = s.c.as_ref().unwrap();
    // C1 in the paper's direction "less legible": C − A; C2 in its direction "no slower than
    // the straight lines" (the paper: no difference, p = .23): B − C. First blocks' T_subject.
    let first = |a: &busch_study::LearningAnalysis| a.blocks.t_subject[0];
    let (a, b) = (s.a.as_ref().unwrap(), s.b.as_ref().unwrap());
    assert_eq!(s.claims["C1"].size, first(&c.dmp) - first(a));
    assert_eq!(s.claims["C2"].size, first(b) - first(&c.viapoint));
    let mut robot = Robot::new(cfg.policy.clone(), cfg.world.build().unwrap()).unwrap();
    let again = summarise_sessions(
        &cfg,
        s.sessions.clone(),
        (c.dmp_source_observer, c.viapoint_source_observer),
        s.d.as_ref().unwrap().sources.clone(),
        &mut robot,
    )
    .unwrap();
    let strip = |x: &busch_study::StudySummary| {
        let mut v = serde_json::to_value(x).unwrap();
        v.as_object_mut().unwrap().remove("wall_time_s");
        v
    };
    assert_eq!(strip(&again), strip(&s));
}

#[test]
fn one_theta_sample_moves_the_hand_by_half_the_button_spacing_for_both_policies() {
    let world = WorldConfig::default();
    let robot = Robot::new(PolicyConfig::default(), world.build().unwrap()).unwrap();
    let [b0, b1] = robot.buttons();
    let sep = ((b0[0] - b1[0]).powi(2) + (b0[1] - b1[1]).powi(2) + (b0[2] - b1[2]).powi(2)).sqrt();
    let resolved = robot.config().clone();
    assert_eq!(resolved.theta_unit_fraction, Some(0.5));
    assert!((resolved.viapoint_h_unit - 0.5 * sep).abs() < 1e-12);
    // The DMP: a unit-variance sample of raw weights moves the TCP by `per_sample` metres, so
    // the resolved weight unit makes one θ sample move it by half the separation.
    let mut w = world.build().unwrap();
    let raw = PolicyConfig {
        dmp_weight_unit: 1.0,
        theta_unit_fraction: None,
        ..PolicyConfig::default()
    };
    let straight = StraightLine::new(&raw, w.as_mut()).unwrap();
    let mut probe = DmpPolicy::new(&raw, &straight).unwrap();
    let per_sample = probe.tcp_per_weight_sample(w.as_mut()).unwrap();
    assert!((resolved.dmp_weight_unit * per_sample - 0.5 * sep).abs() < 1e-12);
    // 21 weights per DMP: about √21 × smaller than matching one coordinate (56.9 before).
    assert!(
        (10.0..15.0).contains(&resolved.dmp_weight_unit),
        "DMP weight unit {}",
        resolved.dmp_weight_unit
    );
    assert_eq!(robot.theta0(PolicyKind::Dmp, 0).len(), 21);
}

#[test]
fn under_the_default_units_the_robot_presses_its_button_in_almost_every_trial() {
    // With the per-coordinate form of the rule the DMP missed both buttons in 76 % of A's
    // optimisation trials; a study whose robot misses is not the paper's study.
    let s = run_study(&short(vec![Experiment::A, Experiment::B])).unwrap();
    let rate = s.robot_misses as f64 / s.n_trials as f64;
    assert!(
        rate < 0.05,
        "robot missed in {} of {} trials",
        s.robot_misses,
        s.n_trials
    );
}
