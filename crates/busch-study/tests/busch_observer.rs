//! The simulated observer: legible paths are read earlier, habituation makes an idiosyncratic
//! path readable to the observer that learnt it but not to a fresh one.

use busch_study::{ButtonWorld, Evaluator, ObserverParams, SimulatedObserver, Trial};
use nalgebra::Vector3;
use viapoint::ViapointPolicy;
use viapoint::min_jerk_line;

const DT: f64 = 0.02;
const DURATION: f64 = 3.0;

fn scene() -> ([[f64; 3]; 2], [f64; 3]) {
    let scene = glmm_sim::ButtonScene::new(glmm_sim::ButtonSceneConfig::default()).unwrap();
    (ButtonWorld::buttons(&scene), ButtonWorld::home_tcp(&scene))
}

/// A viapoint path from `home` to `goal` whose apex is offset by `offset` (m) from the line.
fn bulged(home: [f64; 3], goal: [f64; 3], h: f64, alpha: f64) -> (Vec<f64>, Vec<[f64; 3]>) {
    let p = ViapointPolicy::new(Vector3::from(home), Vector3::from(goal), DURATION).unwrap();
    let t = p.sample(&[h, alpha], DT).unwrap();
    let path = t.position_arrays();
    (t.times, path)
}

fn show(
    obs: &mut SimulatedObserver,
    times: &[f64],
    tcp: &[[f64; 3]],
    button: usize,
) -> (f64, usize) {
    let r = obs
        .evaluate(&Trial {
            index: 0,
            times,
            tcp,
            t_robot: DURATION,
            robot_button: button,
        })
        .unwrap();
    (r.t_subject, r.pressed)
}

fn quiet_observer() -> ObserverParams {
    ObserverParams {
        noise: 0.0,
        ..ObserverParams::default()
    }
}

/// The offset (h, α) whose apex lies on the far side from the other button (found by scanning
/// α for the largest lateral offset towards `sign` · y).
fn lateral_alpha(home: [f64; 3], goal: [f64; 3], sign: f64) -> f64 {
    let p = ViapointPolicy::new(Vector3::from(home), Vector3::from(goal), DURATION).unwrap();
    (0..360)
        .map(|i| i as f64 * std::f64::consts::PI / 180.0)
        .max_by(|a, b| {
            let ya = p.viapoint(&[0.1, *a]).unwrap().y * sign;
            let yb = p.viapoint(&[0.1, *b]).unwrap().y * sign;
            ya.total_cmp(&yb)
        })
        .unwrap()
}

#[test]
fn exaggerated_path_is_pressed_earlier_than_straight() {
    let (buttons, home) = scene();
    for (b, sign) in [(0usize, 1.0), (1, -1.0)] {
        let (t, straight) = min_jerk_line(home, buttons[b], (DURATION / DT) as usize + 1, DT);
        let alpha = lateral_alpha(home, buttons[b], sign);
        let (t2, exaggerated) = bulged(home, buttons[b], 0.15, alpha);
        let (ts, ps) = show(
            &mut SimulatedObserver::new(quiet_observer(), &buttons).unwrap(),
            &t,
            &straight,
            b,
        );
        let (te, pe) = show(
            &mut SimulatedObserver::new(quiet_observer(), &buttons).unwrap(),
            &t2,
            &exaggerated,
            b,
        );
        assert_eq!((ps, pe), (b, b), "both read correctly");
        assert!(
            te < ts - 0.2,
            "button {b}: exaggerated {te:.2} s vs straight {ts:.2} s"
        );
    }
}

#[test]
fn habituated_observer_reads_a_trained_idiosyncratic_path_sooner_than_a_fresh_one() {
    let (buttons, home) = scene();
    // Idiosyncratic: red is announced by a swing straight up (world z, orthogonal to the line
    // between the buttons, so the Dragan prior ignores it); yellow is a straight line.
    let (t, mut up) = min_jerk_line(home, buttons[0], (DURATION / DT) as usize + 1, DT);
    for (ti, p) in t.iter().zip(up.iter_mut()) {
        let u = ti / DURATION;
        // u(1 − u)³ peaks at u = 1/4 with 27/256: a 16 cm swing up early in the motion.
        p[2] += 0.16 * u * (1.0 - u).powi(3) * 256.0 / 27.0;
    }
    let (t1, straight) = min_jerk_line(home, buttons[1], (DURATION / DT) as usize + 1, DT);
    let mut trained = SimulatedObserver::new(quiet_observer(), &buttons).unwrap();
    for _ in 0..16 {
        show(&mut trained, &t, &up, 0);
        show(&mut trained, &t1, &straight, 1);
    }
    assert!(trained.memory_weight() > 0.5);
    let (t_trained, p_trained) = show(&mut trained.clone(), &t, &up, 0);
    let mut fresh = SimulatedObserver::new(quiet_observer(), &buttons).unwrap();
    let (t_fresh, p_fresh) = show(&mut fresh, &t, &up, 0);
    assert_eq!((p_trained, p_fresh), (0, 0));
    assert!(
        t_trained < t_fresh - 0.15,
        "trained {t_trained:.2} s vs fresh {t_fresh:.2} s"
    );
    // For the fresh observer the swing carries no information: not read earlier than a
    // straight line to the same button.
    let (ts, s) = min_jerk_line(home, buttons[0], (DURATION / DT) as usize + 1, DT);
    let (t_straight, _) = show(
        &mut SimulatedObserver::new(quiet_observer(), &buttons).unwrap(),
        &ts,
        &s,
        0,
    );
    assert!(
        t_fresh >= t_straight - 1e-9,
        "fresh: swing {t_fresh:.2} s, straight {t_straight:.2} s"
    );
}

#[test]
fn a_deceptive_path_makes_a_fast_observer_press_the_wrong_button() {
    let (buttons, home) = scene();
    // Towards red, but first swinging far over to the yellow side.
    let alpha = lateral_alpha(home, buttons[0], -1.0);
    let (t, deceptive) = bulged(home, buttons[0], 0.3, alpha);
    let hasty = ObserverParams {
        threshold: 0.8,
        ..quiet_observer()
    };
    let (_, pressed) = show(
        &mut SimulatedObserver::new(hasty, &buttons).unwrap(),
        &t,
        &deceptive,
        0,
    );
    assert_eq!(pressed, 1, "δ = 1: the observer pressed yellow");
}

#[test]
fn malformed_trials_are_typed_errors() {
    let (buttons, _) = scene();
    let mut obs = SimulatedObserver::new(quiet_observer(), &buttons).unwrap();
    let times = [0.0, 0.1, 0.1];
    let tcp = [[0.0; 3]; 3];
    let trial = Trial {
        index: 7,
        times: &times,
        tcp: &tcp,
        t_robot: 1.0,
        robot_button: 0,
    };
    match obs.evaluate(&trial) {
        Err(busch_study::Error::BadTrial {
            index: 7,
            field: "times",
            ..
        }) => {}
        other => panic!("expected BadTrial(times), got {other:?}"),
    }
    let nan = [[f64::NAN, 0.0, 0.0]; 3];
    let times = [0.0, 0.1, 0.2];
    let trial = Trial {
        tcp: &nan,
        times: &times,
        ..trial
    };
    assert!(matches!(
        obs.evaluate(&trial),
        Err(busch_study::Error::BadTrial { field: "tcp", .. })
    ));
    let trial = Trial {
        tcp: &tcp,
        robot_button: 5,
        ..trial
    };
    assert!(matches!(
        obs.evaluate(&trial),
        Err(busch_study::Error::BadTrial {
            field: "robot_button",
            ..
        })
    ));
    assert!(SimulatedObserver::new(quiet_observer(), &buttons[..1]).is_err());
}
