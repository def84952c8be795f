//! The protocols end to end in glmm-sim's button scene: Experiment A with 2 observers and a short
//! schedule lowers T_subject; the same seed gives the same results for any number of threads.

use busch_study::{Experiment, ProtocolConfig, StudyConfig, run_study};

fn short(experiments: Vec<Experiment>, threads: usize) -> StudyConfig {
    StudyConfig {
        experiments,
        observers_ab: 2,
        observers_c: 1,
        observers_d: 2,
        d_sequences: 1,
        protocol: ProtocolConfig {
            habituation_trials: 16,
            optimisation_trials: 64,
            ..Default::default()
        },
        threads,
        out: None,
        figures: false,
        quiet: true,
        ..Default::default()
    }
}

#[test]
fn experiment_a_with_two_observers_lowers_t_subject() {
    let s = run_study(&short(vec![Experiment::A], 2)).unwrap();
    let a = s.a.unwrap();
    assert_eq!(a.n_observers, 2);
    assert_eq!(a.blocks.normalised_t_subject.len(), 10);
    let hab_end = a.blocks.normalised_t_subject[1];
    let last = *a.blocks.normalised_t_subject.last().unwrap();
    assert!(
        (hab_end - 100.0).abs() < 1e-9,
        "normalised to the habituation end"
    );
    assert!(
        last < 95.0,
        "T_subject falls during optimisation: last block {last:.1}"
    );
    assert!(s.b.is_none() && s.c.is_none() && s.d.is_none());
}

#[test]
fn same_seed_same_results_for_any_thread_count() {
    let all = vec![Experiment::A, Experiment::B, Experiment::C, Experiment::D];
    let mut one = run_study(&short(all.clone(), 1)).unwrap();
    let mut two = run_study(&short(all.clone(), 2)).unwrap();
    one.wall_time_s = 0.0;
    two.wall_time_s = 0.0;
    assert_eq!(one, two);
    assert_eq!(one.sessions, two.sessions);
    assert!(one.d.is_some() && one.c.is_some());
    let other = run_study(&StudyConfig {
        seed: 7,
        ..short(all, 2)
    })
    .unwrap();
    assert_ne!(other.sessions, one.sessions);
}

#[test]
fn bad_config_names_the_field() {
    let cfg = StudyConfig {
        observers_ab: 0,
        ..short(vec![Experiment::A], 1)
    };
    match run_study(&cfg) {
        Err(busch_study::Error::InvalidConfig { field, .. }) => assert_eq!(field, "observers_ab"),
        other => panic!("expected InvalidConfig, got {other:?}"),
    }
    assert!("E".parse::<Experiment>().is_err());
}
