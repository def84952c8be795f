//! The step-able sessions: driving `LearningSession` / `PresentationSession` one trial at a time,
//! with the state serialised and restored after every trial (a server restart), gives exactly
//! the in-process run.

use busch_study::{
    LearningSession, ObserverParams, PlannedMotion, PolicyConfig, PolicyKind, PresentationSession,
    ProtocolConfig, Robot, SimulatedObserver, WorldConfig,
};
use busch_study::{Presented, learning_session, presentation_session};

fn short() -> ProtocolConfig {
    ProtocolConfig {
        habituation_trials: 16,
        optimisation_trials: 32,
        ..Default::default()
    }
}

#[test]
fn learning_session_stepped_through_json_equals_the_in_process_run() {
    let mut robot = Robot::new(
        PolicyConfig::default(),
        WorldConfig::default().build().unwrap(),
    )
    .unwrap();
    for kind in [PolicyKind::Viapoint, PolicyKind::Dmp] {
        let theta0 = robot.theta0_pair(kind);
        let params = ObserverParams {
            seed: 11,
            ..Default::default()
        };
        let buttons = robot.buttons();
        let mut obs = SimulatedObserver::new(params.clone(), &buttons).unwrap();
        let whole = learning_session(
            &mut robot,
            kind,
            &theta0,
            &mut obs,
            params.clone(),
            &short(),
            7,
        )
        .unwrap();
        let mut obs = SimulatedObserver::new(params.clone(), &buttons).unwrap();
        let mut s = LearningSession::new(kind, &theta0, params.clone(), &short(), 7).unwrap();
        let mut steps = 0;
        while let Some(plan) = s.next_trial() {
            assert_eq!(
                Some(&plan),
                s.next_trial().as_ref(),
                "next_trial is idempotent"
            );
            let exec = robot.execute_plan(&plan).unwrap();
            let rec = s.tell(&exec, &mut obs).unwrap().clone();
            assert_eq!(rec.trial, plan.trial);
            let json = serde_json::to_string(&s).unwrap();
            s = serde_json::from_str(&json).unwrap();
            steps += 1;
        }
        assert_eq!(steps, 48);
        assert_eq!(
            s.n_updates(),
            [2, 2],
            "K = 8: two updates per button in 32 trials"
        );
        assert!(
            s.tell(&robot.execute(kind, 0, &theta0[0]).unwrap(), &mut obs)
                .is_err()
        );
        assert_eq!(s.into_session(), whole, "{kind:?}");
    }
}

#[test]
fn presentation_session_stepped_equals_the_in_process_run() {
    let mut robot = Robot::new(
        PolicyConfig::default(),
        WorldConfig::default().build().unwrap(),
    )
    .unwrap();
    let presented = vec![Presented {
        label: "S".into(),
        executions: [
            robot.execute(PolicyKind::Straight, 0, &[]).unwrap(),
            robot.execute(PolicyKind::Straight, 1, &[]).unwrap(),
        ],
    }];
    let params = ObserverParams::default();
    let buttons = robot.buttons();
    let mut obs = SimulatedObserver::new(params.clone(), &buttons).unwrap();
    let whole = presentation_session(&presented, 3, &mut obs, params.clone(), 5).unwrap();
    let mut obs = SimulatedObserver::new(params.clone(), &buttons).unwrap();
    let mut s = PresentationSession::new(vec!["S".into()], 3, params, 5).unwrap();
    while let Some(plan) = s.next_trial() {
        let PlannedMotion::Presented { index } = plan.motion else {
            panic!("presentation plans a presented trajectory");
        };
        s.tell(&presented[index].executions[plan.button], &mut obs)
            .unwrap();
        s = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    }
    assert_eq!(s.n_trials(), 6);
    assert_eq!(s.into_session(), whole);
}
