//! The watch-and-predict experiment over HTTP: a "W" participant's consent, trials (the replay
//! draws the recorded rollout), presses and ratings (stored once, every bad request a 4xx that
//! changes nothing), a whole session answered by the Dragan observer equal to watch-predict's
//! offline `simulate_session`, screen-out and completion, a restart, the export, and 50
//! participants at once.

mod common;

use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use busch_web::ServerHandle;
use common::{Client, TOKEN, small_design, start, watch_config, watch_config_with, watch_fixture};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use watch_predict::{
    Design, PlannedTrial, StimulusId, StimulusSet, TrialRecord, WatchSession,
    dragan_posterior_observer, observer_answer, simulate_session, trial_score,
};

fn key_header(key: &str) -> [(&str, &str); 1] {
    [("x-participant-key", key)]
}

fn stimuli() -> StimulusSet {
    StimulusSet::load(&watch_fixture()).expect("stimuli")
}

fn digest(server: &ServerHandle) -> String {
    server.app().with_store(|st| st.digest()).unwrap()
}

/// The participant's session as stored.
fn stored_session(server: &ServerHandle, id: &str) -> WatchSession {
    server
        .app()
        .with_store(|st| st.participant(id))
        .unwrap()
        .expect("participant row")
        .watch_state()
        .expect("a watch-and-predict state")
}

fn press_body(trial: usize, pressed: usize, t: f64) -> String {
    json!({"trial": trial, "pressed": pressed, "t_subject": t, "onset_epoch_ms": 1_765_800_000_000.5})
        .to_string()
}

fn show(c: &Client, id: &str, key: &str) -> Value {
    let (s, view) = c.get(&format!("/api/p/{id}/trial"), &key_header(key));
    assert_eq!(s, 200, "{view}");
    view
}

fn press(c: &Client, id: &str, key: &str, trial: usize, pressed: usize, t: f64) -> (u16, Value) {
    c.post(
        &format!("/api/p/{id}/press"),
        &key_header(key),
        &press_body(trial, pressed, t),
    )
}

/// Creates `id` as a "W" participant and consents; returns its key.
fn consented(c: &Client, id: &str) -> String {
    let key = c.create(id, "W");
    let (s, v) = c.post(&format!("/api/p/{id}/consent"), &key_header(&key), "");
    assert_eq!(s, 200, "{v}");
    key
}

/// Shows trial `i` and answers it as the Dragan observer does offline; returns the reply.
fn observer_trial(
    c: &Client,
    id: &str,
    key: &str,
    set: &StimulusSet,
    plan: &[PlannedTrial],
    i: usize,
) -> Value {
    let view = show(c, id, key);
    assert_eq!(view["trial"].as_u64(), Some(i as u64), "{id}");
    let a = observer_answer(&dragan_posterior_observer(140.0, 0.05), set, i, &plan[i]).unwrap();
    let (s, r) = press(c, id, key, i, a.choice, a.t_press);
    assert_eq!(s, 200, "{id} trial {i}: {r}");
    assert_eq!(r["duplicate"], false);
    r
}

fn assert_records_bit_equal(got: &[TrialRecord], want: &[TrialRecord]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g, w, "trial {}", w.trial);
        assert_eq!(
            g.t_press.to_bits(),
            w.t_press.to_bits(),
            "trial {}",
            w.trial
        );
        assert_eq!(g.score.to_bits(), w.score.to_bits(), "trial {}", w.trial);
        assert_eq!(
            g.duration.to_bits(),
            w.duration.to_bits(),
            "trial {}",
            w.trial
        );
    }
}

#[test]
fn a_watch_participant_consents_and_the_replay_draws_what_the_simulator_did() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::new(&server);
    let set = stimuli();
    let (s, created) = c.exp_post("/api/exp/participants", r#"{"id":"w1","experiment":"W"}"#);
    assert_eq!(s, 200, "{created}");
    assert_eq!(created["n_trials"], 14);
    assert_eq!(created["experiment"], "W");
    let key = created["key"].as_str().unwrap().to_string();
    let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
    assert_eq!(s, 200, "{st}");
    assert_eq!(st["kind"], "watch");
    assert_eq!(st["n_trials"], 14);
    assert_eq!(st["n_done"], 0);
    assert_eq!(st["consent"], false);
    assert_eq!(st["done"], false);
    assert_eq!(st["consent_text"], watch_predict::DEFAULT_CONSENT);
    let mean_motion =
        set.stimuli.iter().map(|s| s.duration()).sum::<f64>() / set.stimuli.len() as f64;
    let minutes = small_design().estimated_minutes(mean_motion);
    assert!(minutes >= 1);
    assert_eq!(st["minutes"].as_u64(), Some(minutes), "{st}");
    // No trial before consent.
    let (s, v) = c.get("/api/p/w1/trial", &key_header(&key));
    assert_eq!(s, 409, "{v}");
    let (s, st) = c.post("/api/p/w1/consent", &key_header(&key), "");
    assert_eq!((s, &st["consent"]), (200, &Value::Bool(true)), "{st}");

    let (s, scene) = c.get("/api/scene/watch", &[]);
    assert_eq!(s, 200, "{scene}");
    let tcp = scene["link_names"]
        .as_array()
        .unwrap()
        .iter()
        .position(|n| n == "panda_hand_tcp")
        .expect("the scene names the TCP link");
    let plan = stored_session(&server, "w1").plan;
    assert_eq!(plan.len(), 14);
    let st0 = set.get(&plan[0].stimulus).unwrap();
    let view = show(&c, "w1", &key);
    assert_eq!(view["kind"], "watch");
    assert_eq!(view["trial"], 0);
    assert_eq!(view["n_trials"], 14);
    assert!(
        (view["dt"].as_f64().unwrap() - 0.05).abs() < 1e-12,
        "{}",
        view["dt"]
    );
    let links = view["links"].as_array().unwrap();
    let cubes = view["cubes"].as_array().unwrap();
    let n_frames = st0.replay.len() - plan[0].start_frame;
    assert_eq!(links.len(), n_frames, "one frame per recorded frame shown");
    assert_eq!(cubes.len(), n_frames);
    let duration = view["duration"].as_f64().unwrap();
    assert!(
        (duration - (n_frames - 1) as f64 * 0.05).abs() < 1e-9,
        "duration {duration} for {n_frames} frames"
    );
    // The replay draws exactly what the simulator did: the TCP link at every frame is the
    // stimulus' TCP (FK of the recorded joints, base offset), the cubes their recorded poses.
    let num = |v: &Value| v.as_f64().expect("a number");
    for (k, (frame, cube)) in links.iter().zip(cubes).enumerate() {
        let f = plan[0].start_frame + k;
        let pose = &frame[tcp];
        for j in 0..3 {
            let err = (num(&pose[j]) - st0.tcp[f][j]).abs();
            assert!(err <= 2e-5, "frame {k} axis {j}: {err} m");
        }
        for c in 0..2 {
            let want = st0.replay.cube(f, c).unwrap();
            for j in 0..7 {
                let err = (num(&cube[c][j]) - want[j]).abs();
                assert!(err <= 1e-6, "frame {k} cube {c} [{j}]: {err}");
            }
        }
    }
    // A reload shows the same trial again, recorded as a second showing.
    let again = show(&c, "w1", &key);
    assert_eq!(again, view);
    let showings = server.app().with_store(|st| st.showings("w1")).unwrap();
    assert_eq!(
        showings
            .iter()
            .map(|s| (s.trial, s.showing))
            .collect::<Vec<_>>(),
        [(0, 0), (0, 1)]
    );
    server.stop();
}

/// (what, body, expected status)
type Bad<'a> = (&'a str, String, u16);

#[test]
fn a_press_is_stored_once_and_bad_presses_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::new(&server);
    let key = consented(&c, "w1");
    let plan = stored_session(&server, "w1").plan;
    let before = digest(&server);
    // Trial 0 has not been shown yet.
    let (s, v) = press(&c, "w1", &key, 0, plan[0].answer, 0.5);
    assert_eq!(s, 409, "{v}");
    assert_eq!(v["error"], "trial 0 has not been shown yet");
    assert_eq!(digest(&server), before);
    let view = show(&c, "w1", &key);
    let before = digest(&server);
    let bad: Vec<Bad> = vec![
        ("no such cube", press_body(0, 2, 0.5), 422),
        ("negative time", press_body(0, 0, -0.01), 422),
        (
            "NaN as a string is not a number (malformed)",
            r#"{"trial":0,"pressed":0,"t_subject":"NaN"}"#.into(),
            400,
        ),
        ("absurd time", press_body(0, 0, 1e9), 422),
        ("past max_t_subject (60 s)", press_body(0, 0, 60.5), 422),
        (
            "unknown field",
            r#"{"trial":0,"pressed":0,"t_subject":0.5,"x":1}"#.into(),
            400,
        ),
        (
            "bad source",
            r#"{"trial":0,"pressed":0,"t_subject":0.5,"source":"voice"}"#.into(),
            422,
        ),
        (
            "bad onset clock",
            r#"{"trial":0,"pressed":0,"t_subject":0.5,"onset_epoch_ms":-5}"#.into(),
            422,
        ),
        ("not the current trial", press_body(5, 0, 0.5), 409),
    ];
    for (what, body, status) in &bad {
        let (s, v) = c.post("/api/p/w1/press", &key_header(&key), body);
        assert_eq!(s, *status, "{what}: {v}");
        assert!(
            v["error"].as_str().is_some_and(|m| !m.is_empty()) || (*status == 400 && v.is_string()),
            "{what}: a message: {v}"
        );
        assert_eq!(digest(&server), before, "{what}: the database changed");
    }
    // A wrong key, no key: the unknown-participant answer, nothing stored.
    for h in [vec![("x-participant-key", "wrong")], vec![]] {
        let (s, _) = c.post("/api/p/w1/press", &h, &press_body(0, 0, 0.5));
        assert_eq!(s, 404);
    }
    assert_eq!(digest(&server), before);

    // The press: correct cube at 0.5 s.
    let t_motion = view["duration"].as_f64().unwrap();
    let (s, r) = press(&c, "w1", &key, 0, plan[0].answer, 0.5);
    assert_eq!(s, 200, "{r}");
    assert_eq!(r["duplicate"], false);
    assert_eq!(
        (r["n_done"].as_u64(), r["n_trials"].as_u64()),
        (Some(1), Some(14))
    );
    assert_eq!(
        (&r["finished"], &r["screened_out"]),
        (&json!(false), &json!(false))
    );
    let rec: TrialRecord = serde_json::from_value(r["record"].clone()).unwrap();
    assert_eq!(
        (rec.trial, rec.choice, rec.answer),
        (0, plan[0].answer, plan[0].answer)
    );
    assert_eq!(rec.t_press, 0.5);
    assert!(rec.correct);
    assert!(
        (rec.duration - t_motion).abs() < 1e-12,
        "{} vs {t_motion}",
        rec.duration
    );
    let want = (1.0 - 0.5 / t_motion).max(0.0);
    assert!(
        (rec.score - want).abs() < 1e-12,
        "score {} vs {want}",
        rec.score
    );
    let rows = server.app().with_store(|st| st.trials("w1")).unwrap();
    assert_eq!(rows.len(), 1);
    let row = &rows[0];
    assert_eq!(
        (row.trial, row.pressed, row.button),
        (0, plan[0].answer, plan[0].answer)
    );
    assert_eq!(row.t_subject, 0.5);
    assert_eq!(row.label, plan[0].stimulus.to_string());
    assert_eq!(row.phase, if plan[0].catch { "Catch" } else { "Test" });
    assert_eq!(row.onset_epoch_ms, Some(1_765_800_000_000.5));
    assert_eq!(row.source, "key");
    assert_eq!(
        serde_json::from_str::<TrialRecord>(&row.record_json).unwrap(),
        rec
    );
    assert_eq!(
        stored_session(&server, "w1").records,
        std::slice::from_ref(&rec)
    );

    // A resent identical press: the stored record, nothing new.
    let after = digest(&server);
    for _ in 0..3 {
        let (s, again) = press(&c, "w1", &key, 0, plan[0].answer, 0.5);
        assert_eq!(s, 200, "{again}");
        assert_eq!(again["duplicate"], true);
        assert_eq!(again["record"], r["record"]);
        assert_eq!(again["n_done"], 1);
    }
    assert_eq!(digest(&server), after);
    // Another press for the stored trial (other cube, or the same cube at another time): 409.
    for (what, body) in [
        ("other cube", press_body(0, 1 - plan[0].answer, 0.5)),
        ("other time", press_body(0, plan[0].answer, 0.500_000_1)),
        ("other cube, bad value", press_body(0, 2, 0.5)),
    ] {
        let (s, v) = c.post("/api/p/w1/press", &key_header(&key), &body);
        assert_eq!(s, 409, "{what}: {v}");
        assert_eq!(digest(&server), after, "{what}");
    }
    // Trial 1 is current but not shown yet.
    let (s, v) = press(&c, "w1", &key, 1, 0, 0.5);
    assert_eq!(s, 409, "{v}");
    assert_eq!(v["error"], "trial 1 has not been shown yet");
    assert_eq!(digest(&server), after);
    // Shown, a wrong press: correct false, score 0.
    let view1 = show(&c, "w1", &key);
    assert_eq!(view1["trial"], 1);
    let (s, r1) = press(&c, "w1", &key, 1, 1 - plan[1].answer, 0.3);
    assert_eq!(s, 200, "{r1}");
    assert_eq!(r1["record"]["correct"], false);
    assert_eq!(r1["record"]["score"].as_f64(), Some(0.0));
    assert_eq!(
        server.app().with_store(|st| st.trials("w1")).unwrap().len(),
        2
    );
    server.stop();
}

#[test]
fn ratings_are_stored_once_and_bad_ratings_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::new(&server);
    let key = consented(&c, "w1");
    let plan = stored_session(&server, "w1").plan;
    let view = show(&c, "w1", &key);
    assert_eq!(view["confidence"], true);
    let (s, r) = press(&c, "w1", &key, 0, plan[0].answer, 0.7);
    assert_eq!(s, 200, "{r}");
    let rate = |body: &str| c.post("/api/p/w1/rating", &key_header(&key), body);
    let before = digest(&server);
    for (what, body, status) in [
        ("rating 0", r#"{"trial":0,"rating":0}"#, 422),
        ("rating 8", r#"{"trial":0,"rating":8}"#, 422),
        (
            "an unanswered (future) trial",
            r#"{"trial":1,"rating":4}"#,
            422,
        ),
        ("a rating past u8", r#"{"trial":0,"rating":300}"#, 400),
        ("unknown field", r#"{"trial":0,"rating":4,"x":1}"#, 400),
        ("malformed", r#"{"trial":0,"#, 400),
    ] {
        let (s, v) = rate(body);
        assert_eq!(s, status, "{what}: {v}");
        assert_eq!(digest(&server), before, "{what}: the database changed");
    }
    let (s, _) = c.post(
        "/api/p/w1/rating",
        &key_header("wrong"),
        r#"{"trial":0,"rating":5}"#,
    );
    assert_eq!(s, 404);
    assert_eq!(digest(&server), before);
    // The rating, once.
    let (s, v) = rate(r#"{"trial":0,"rating":5}"#);
    assert_eq!(s, 200, "{v}");
    assert_eq!(v, json!({"trial": 0, "rating": 5, "duplicate": false}));
    let after = digest(&server);
    assert_ne!(after, before);
    let (s, v) = rate(r#"{"trial":0,"rating":5}"#);
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["duplicate"], true);
    assert_eq!(digest(&server), after);
    let (s, v) = rate(r#"{"trial":0,"rating":3}"#);
    assert_eq!(s, 409, "{v}");
    assert_eq!(digest(&server), after);
    // In the store's ratings and in the session state.
    let ratings = server.app().with_store(|st| st.ratings("w1")).unwrap();
    assert_eq!(
        ratings.iter().map(|r| (r.0, r.1)).collect::<Vec<_>>(),
        [(0, 5)]
    );
    assert_eq!(stored_session(&server, "w1").records[0].confidence, Some(5));
    // A Busch participant has nothing to rate.
    let bkey = c.create("b1", "A");
    let (s, v) = c.post(
        "/api/p/b1/rating",
        &key_header(&bkey),
        r#"{"trial":0,"rating":5}"#,
    );
    assert_eq!(s, 409, "{v}");
    server.stop();
}

#[test]
fn a_session_answered_by_the_dragan_observer_through_the_api_equals_simulate_session() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::new(&server);
    let set = stimuli();
    // A first participant takes index 0; the one checked is the second (index 1).
    c.create("w0", "W");
    let key = consented(&c, "w1");
    let row = server
        .app()
        .with_store(|st| st.participant("w1"))
        .unwrap()
        .unwrap();
    assert_eq!(row.seed, 1);
    let plan = row.watch_state().unwrap().plan;
    // Balance: every algorithm × cube twice, two catch trials.
    let mut cells: BTreeMap<(String, usize), usize> = BTreeMap::new();
    for t in plan.iter().filter(|t| !t.catch) {
        *cells
            .entry((t.stimulus.algorithm.clone(), t.answer))
            .or_default() += 1;
    }
    assert_eq!(cells.len(), 6, "{cells:?}");
    assert!(cells.values().all(|&n| n == 2), "{cells:?}");
    assert_eq!(plan.iter().filter(|t| t.catch).count(), 2);
    let mut last = Value::Null;
    for i in 0..14 {
        last = observer_trial(&c, "w1", &key, &set, &plan, i);
        assert_eq!(last["finished"], i == 13, "trial {i}");
    }
    let want = simulate_session(
        &small_design(),
        &set,
        row.seed,
        &dragan_posterior_observer(140.0, 0.05),
    )
    .unwrap();
    assert_eq!(want.records.len(), 14);
    let got = stored_session(&server, "w1");
    assert_eq!(got.plan, want.plan);
    assert_eq!(got.design_hash, want.design_hash);
    assert_records_bit_equal(&got.records, &want.records);
    // The trial rows hold the same records and presses.
    let rows = server.app().with_store(|st| st.trials("w1")).unwrap();
    let from_rows: Vec<TrialRecord> = rows
        .iter()
        .map(|r| serde_json::from_str(&r.record_json).unwrap())
        .collect();
    assert_records_bit_equal(&from_rows, &want.records);
    for (r, w) in rows.iter().zip(&want.records) {
        assert_eq!(
            (r.pressed, r.t_subject.to_bits()),
            (w.choice, w.t_press.to_bits())
        );
    }
    assert_eq!(last["screened_out"], false);
    let (s, v) = c.get("/api/p/w1/trial", &key_header(&key));
    assert_eq!(s, 410, "{v}");
    let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
    assert_eq!(s, 200);
    assert_eq!(
        (&st["done"], &st["n_done"]),
        (&json!(true), &json!(14)),
        "{st}"
    );
    assert_eq!(st["redirect"], Value::Null);
    assert_eq!(st["completion_code"], Value::Null);
    // A press past the end: 410, nothing stored.
    let before = digest(&server);
    let (s, v) = press(&c, "w1", &key, 14, 0, 0.5);
    assert_eq!(s, 410, "{v}");
    assert_eq!(digest(&server), before);
    server.stop();
}

#[test]
fn a_failed_catch_trial_screens_out_with_the_redirect() {
    let dir = tempfile::tempdir().unwrap();
    let design = Design {
        screen_out_url: Some("https://example.org/out".into()),
        screen_out_after: 1,
        ..small_design()
    };
    let server = start(watch_config_with(dir.path(), design));
    let c = Client::new(&server);
    let key = consented(&c, "w1");
    let plan = stored_session(&server, "w1").plan;
    let first_catch = plan.iter().position(|t| t.catch).unwrap();
    assert!(first_catch >= 2);
    for (i, p) in plan.iter().enumerate().take(first_catch) {
        show(&c, "w1", &key);
        let (s, r) = press(&c, "w1", &key, i, p.answer, 0.4);
        assert_eq!(s, 200, "{r}");
        assert_eq!(
            (&r["finished"], &r["screened_out"]),
            (&json!(false), &json!(false))
        );
    }
    let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
    assert_eq!(
        (s, &st["redirect"], &st["done"]),
        (200, &Value::Null, &json!(false))
    );
    // The catch trial answered wrongly.
    show(&c, "w1", &key);
    let (s, r) = press(
        &c,
        "w1",
        &key,
        first_catch,
        1 - plan[first_catch].answer,
        0.2,
    );
    assert_eq!(s, 200, "{r}");
    assert_eq!(r["record"]["catch"], true);
    assert_eq!(r["record"]["correct"], false);
    assert_eq!(
        (&r["finished"], &r["screened_out"]),
        (&json!(true), &json!(true)),
        "{r}"
    );
    let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
    assert_eq!(s, 200);
    assert_eq!(st["redirect"], "https://example.org/out", "{st}");
    assert_eq!(
        (&st["done"], &st["screened_out"]),
        (&json!(true), &json!(true))
    );
    assert_eq!(st["completion_code"], Value::Null);
    let (s, v) = c.get("/api/p/w1/trial", &key_header(&key));
    assert_eq!(s, 410, "{v}");
    let before = digest(&server);
    let (s, v) = press(&c, "w1", &key, first_catch + 1, 0, 0.5);
    assert_eq!(s, 410, "{v}");
    assert_eq!(digest(&server), before);
    assert_eq!(
        server.app().with_store(|st| st.trials("w1")).unwrap().len(),
        first_catch + 1
    );
    server.stop();
}

#[test]
fn a_completed_session_shows_the_completion_code_and_redirect() {
    let dir = tempfile::tempdir().unwrap();
    let url = "https://app.prolific.com/submissions/complete?cc=ABC123";
    let design = Design {
        completion_code: Some("ABC123".into()),
        completion_url: Some(url.into()),
        ..small_design()
    };
    let server = start(watch_config_with(dir.path(), design));
    let c = Client::new(&server);
    let key = consented(&c, "w1");
    let plan = stored_session(&server, "w1").plan;
    for (i, p) in plan.iter().enumerate() {
        let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
        assert_eq!(s, 200);
        assert_eq!(
            (&st["completion_code"], &st["redirect"]),
            (&Value::Null, &Value::Null),
            "before the end: {st}"
        );
        show(&c, "w1", &key);
        let (s, r) = press(&c, "w1", &key, i, p.answer, 0.4);
        assert_eq!(s, 200, "{r}");
    }
    let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
    assert_eq!(s, 200);
    assert_eq!(st["done"], true, "{st}");
    assert_eq!(st["completion_code"], "ABC123", "{st}");
    assert_eq!(st["redirect"], url, "{st}");
    assert_eq!(c.get("/api/p/w1/trial", &key_header(&key)).0, 410);
    server.stop();
}

#[test]
fn a_restarted_server_resumes_at_the_next_trial() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = watch_config(dir.path());
    let set = stimuli();
    let mut server = start(cfg.clone());
    let key = consented(&Client::new(&server), "w1");
    let plan = stored_session(&server, "w1").plan;
    for i in 0..14 {
        let c = Client::new(&server);
        if i == 3 {
            // Restart mid-trial: trial 3 shown, not pressed; the press after the restart is
            // still a press for a shown trial.
            let view = show(&c, "w1", &key);
            assert_eq!(view["trial"], 3);
            let served = server
                .app()
                .with_store(|st| st.last_showing("w1", 3))
                .unwrap();
            drop(server);
            server = start(cfg.clone());
            let c = Client::new(&server);
            let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
            assert_eq!((s, st["n_done"].as_u64()), (200, Some(3)), "{st}");
            let a = observer_answer(&dragan_posterior_observer(140.0, 0.05), &set, 3, &plan[3])
                .unwrap();
            let (s, r) = press(&c, "w1", &key, 3, a.choice, a.t_press);
            assert_eq!(s, 200, "{r}");
            let row = server
                .app()
                .with_store(|st| st.trial("w1", 3))
                .unwrap()
                .unwrap();
            assert_eq!(Some(row.served_ms), served);
            continue;
        }
        if i == 8 {
            // Restart between trials.
            drop(server);
            server = start(cfg.clone());
        }
        let c = Client::new(&server);
        let (s, st) = c.get("/api/p/w1/status", &key_header(&key));
        assert_eq!((s, st["n_done"].as_u64()), (200, Some(i as u64)), "{st}");
        observer_trial(&c, "w1", &key, &set, &plan, i);
    }
    let want = simulate_session(
        &small_design(),
        &set,
        0,
        &dragan_posterior_observer(140.0, 0.05),
    )
    .unwrap();
    assert_records_bit_equal(&stored_session(&server, "w1").records, &want.records);
    let rows = server.app().with_store(|st| st.trials("w1")).unwrap();
    assert_eq!(
        rows.iter().map(|r| r.trial).collect::<Vec<_>>(),
        (0..14).collect::<Vec<_>>()
    );
    let c = Client::new(&server);
    assert_eq!(c.get("/api/p/w1/trial", &key_header(&key)).0, 410);
    server.stop();
}

fn salted(salt: &str, v: &str) -> String {
    let mut h = Sha256::new();
    h.update(salt.as_bytes());
    h.update(b":");
    h.update(v.as_bytes());
    h.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn read_json(path: &std::path::Path) -> Value {
    serde_json::from_slice(
        &std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

/// Every file under `dir` whose bytes contain `needle`.
fn files_containing(dir: &std::path::Path, needle: &str) -> Vec<String> {
    let mut hits = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                if bytes.windows(needle.len()).any(|w| w == needle.as_bytes()) {
                    hits.push(p.display().to_string());
                }
            }
        }
    }
    hits
}

#[test]
fn the_watch_export_writes_the_stored_data_and_hashes_external_ids() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = watch_config(dir.path());
    let out = cfg.export_dir.join(busch_web::WATCH_EXPORT_DIR);
    let server = start(cfg);
    let c = Client::new(&server);
    let set = stimuli();
    // Nobody has answered yet: nothing to analyse.
    let (s, v) = c.exp_post("/api/exp/export", r#"{"experiment":"W"}"#);
    assert_eq!(s, 409, "{v}");
    // Four whole sessions (participant 3 sees rollouts participant 0 saw in the cells of 7
    // rollouts: the rotation wraps), and a recruited participant with three trials and a rating.
    for id in ["w1", "w2", "w3", "w4"] {
        let key = consented(&c, id);
        let plan = stored_session(&server, id).plan;
        for i in 0..14 {
            observer_trial(&c, id, &key, &set, &plan, i);
        }
    }
    let pid = "5f1a2b3c4d5e6f708192a3b4";
    let (study, session) = ("60aa11bb22cc33dd44ee55ff", "sess0123456789abcdef");
    let (s, links) = c.exp_get("/api/exp/links");
    assert_eq!(s, 200, "{links}");
    let link = links["prolific"]
        .as_str()
        .unwrap()
        .replace("{{%PROLIFIC_PID%}}", pid)
        .replace("{{%STUDY_ID%}}", study)
        .replace("{{%SESSION_ID%}}", session);
    let (s, location, body) = Client::no_redirects(&server).get_location(&link, &[]);
    assert_eq!(s, 303, "{body}");
    let location = location.unwrap();
    assert!(!location.contains(TOKEN), "{location}");
    let page = location
        .strip_prefix("/w/")
        .or_else(|| location.strip_prefix("/p/"));
    let (id, key) = page.unwrap().split_once("?key=").unwrap();
    let (id, key) = (id.to_string(), key.to_string());
    let (s, _) = c.post(&format!("/api/p/{id}/consent"), &key_header(&key), "");
    assert_eq!(s, 200);
    let plan = stored_session(&server, &id).plan;
    for i in 0..3 {
        observer_trial(&c, &id, &key, &set, &plan, i);
    }
    let (s, v) = c.post(
        &format!("/api/p/{id}/rating"),
        &key_header(&key),
        r#"{"trial":1,"rating":6}"#,
    );
    assert_eq!(s, 200, "{v}");

    // The experimenter's list shows watch-and-predict participants with their progress.
    let (s, list) = c.exp_get("/api/exp/participants");
    assert_eq!(s, 200, "{list}");
    let list = list.as_array().unwrap();
    assert_eq!(list.len(), 5);
    for p in list {
        let recruited = p["id"] == id.as_str();
        assert_eq!(p["experiment"], "W", "{p}");
        assert_eq!(p["n_done"], if recruited { 3 } else { 14 }, "{p}");
        assert_eq!(p["n_trials"], 14, "{p}");
        assert_eq!(p["failed_catches"], 0, "{p}");
        assert_eq!(
            p["platform"],
            if recruited {
                json!("prolific")
            } else {
                Value::Null
            }
        );
    }
    let (s, v) = c.exp_post("/api/exp/export", r#"{"experiment":"W","figures":true}"#);
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["n_trials"], 59);
    for f in [
        "summary.json",
        "tables.txt",
        "trials.json",
        "ratings.json",
        "showings.json",
        "participants.json",
        "design.json",
        "provenance.json",
        "fraction_correct_by_time.svg",
        "fraction_correct_by_time.png",
        "human_vs_metrics.svg",
        "human_vs_metrics.png",
    ] {
        let p = out.join(f);
        assert!(
            p.is_file() && std::fs::metadata(&p).unwrap().len() > 0,
            "{} missing or empty",
            p.display()
        );
    }
    // trials.json is the database's rows, field by field.
    let ids = ["w1", "w2", "w3", "w4", id.as_str()];
    let mut rows = HashMap::new();
    for p in ids {
        for r in server.app().with_store(|st| st.trials(p)).unwrap() {
            rows.insert((r.participant.clone(), r.trial), r);
        }
    }
    let trials = read_json(&out.join("trials.json"));
    let trials = trials.as_array().unwrap();
    assert_eq!(trials.len(), rows.len());
    assert_eq!(rows.len(), 59);
    for t in trials {
        let key = (
            t["participant"].as_str().unwrap().to_string(),
            t["trial"].as_u64().unwrap() as usize,
        );
        let r = rows
            .get(&key)
            .unwrap_or_else(|| panic!("{key:?} not in the database"));
        assert_eq!(t["phase"], r.phase.as_str());
        assert_eq!(t["answer"].as_u64(), Some(r.button as u64));
        assert_eq!(t["stimulus"], r.label.as_str());
        assert_eq!(t["traj_hash"], r.traj_hash.as_str());
        assert_eq!(t["served_ms"].as_i64(), Some(r.served_ms));
        assert_eq!(t["onset_epoch_ms"].as_f64(), r.onset_epoch_ms);
        assert_eq!(t["pressed"].as_u64(), Some(r.pressed as u64));
        assert_eq!(
            t["t_subject"].as_f64().map(f64::to_bits),
            Some(r.t_subject.to_bits())
        );
        assert_eq!(t["source"], r.source.as_str());
        assert_eq!(t["received_ms"].as_i64(), Some(r.received_ms));
        let rec: TrialRecord = serde_json::from_value(t["record"].clone()).unwrap();
        assert_eq!(
            rec,
            serde_json::from_str::<TrialRecord>(&r.record_json).unwrap()
        );
        assert_eq!(t.as_object().unwrap().len(), 13, "{t}");
    }
    // ratings.json and showings.json: the store's.
    let ratings = read_json(&out.join("ratings.json"));
    assert_eq!(ratings.as_array().unwrap().len(), 1);
    assert_eq!(
        (
            &ratings[0]["participant"],
            &ratings[0]["trial"],
            &ratings[0]["rating"]
        ),
        (&json!(id), &json!(1), &json!(6))
    );
    let n_showings: usize = ids
        .iter()
        .map(|p| server.app().with_store(|st| st.showings(p)).unwrap().len())
        .sum();
    assert_eq!(
        read_json(&out.join("showings.json"))
            .as_array()
            .unwrap()
            .len(),
        n_showings
    );
    // The summary's per-rollout human score: the mean of the stored scores of the test trials
    // of each stimulus (nobody is excluded: the observer passes the catch trials).
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["counts"]["participants"], 5);
    assert_eq!(summary["excluded"], json!([]), "{}", summary["excluded"]);
    let mut by: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for r in rows.values().filter(|r| r.phase == "Test") {
        let rec: TrialRecord = serde_json::from_str(&r.record_json).unwrap();
        by.entry(r.label.clone()).or_default().push(rec.score);
    }
    let rollouts = summary["rollouts"].as_array().unwrap();
    assert_eq!(rollouts.len(), by.len());
    for r in rollouts {
        let sid: StimulusId = serde_json::from_value(r["id"].clone()).unwrap();
        let scores = &by[&sid.to_string()];
        let mean = scores.iter().sum::<f64>() / scores.len() as f64;
        assert_eq!(r["views"].as_u64(), Some(scores.len() as u64), "{sid}");
        let got = r["human_score"].as_f64().unwrap();
        assert!(
            (got - mean).abs() < 1e-12,
            "{sid}: {got} vs {mean} of {scores:?}"
        );
    }
    // And by hand for the first rollout shown twice: the two presses' scores from the records.
    let twice = by
        .iter()
        .find(|(_, v)| v.len() >= 2)
        .expect("a rollout seen twice");
    let hand: Vec<f64> = rows
        .values()
        .filter(|r| r.phase == "Test" && &r.label == twice.0)
        .map(|r| {
            let rec: TrialRecord = serde_json::from_str(&r.record_json).unwrap();
            trial_score(r.pressed == r.button, r.t_subject, rec.duration)
        })
        .collect();
    let hand_mean = hand.iter().sum::<f64>() / hand.len() as f64;
    let listed = rollouts
        .iter()
        .find(|r| {
            serde_json::from_value::<StimulusId>(r["id"].clone())
                .unwrap()
                .to_string()
                == *twice.0
        })
        .unwrap();
    assert!((listed["human_score"].as_f64().unwrap() - hand_mean).abs() < 1e-12);
    // participants.json carries the platform's ids as stored (unhashed export).
    let parts = read_json(&out.join("participants.json"));
    let recruited = parts
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["id"] == id.as_str())
        .unwrap()
        .clone();
    assert_eq!(recruited["platform"], "prolific");
    assert_eq!(recruited["external_id"], pid);
    assert!(
        !files_containing(&out, pid).is_empty(),
        "the unhashed export names the id"
    );

    // Bad hashing requests change nothing and get a 422.
    for body in [
        r#"{"experiment":"W","hash_external_ids":true,"salt":"short"}"#,
        r#"{"experiment":"W","hash_external_ids":true}"#,
        r#"{"experiment":"W","salt":"0123456789"}"#,
        r#"{"hash_external_ids":true,"salt":"0123456789"}"#,
        r#"{"experiment":"busch","hash_external_ids":true,"salt":"0123456789"}"#,
    ] {
        let (s, v) = c.exp_post("/api/exp/export", body);
        assert_eq!(s, 422, "{body}: {v}");
    }
    let (s, v) = c.post(
        "/api/exp/export",
        &[],
        r#"{"experiment":"W","hash_external_ids":true,"salt":"0123456789"}"#,
    );
    assert_eq!(s, 401, "{v}");
    // The hashed export: salted hashes instead of the platform's ids, nowhere a raw one.
    let (s, v) = c.exp_post(
        "/api/exp/export",
        r#"{"experiment":"W","figures":true,"hash_external_ids":true,"salt":"0123456789"}"#,
    );
    assert_eq!(s, 200, "{v}");
    let parts = read_json(&out.join("participants.json"));
    let recruited = parts
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["id"] == id.as_str())
        .unwrap()
        .clone();
    assert_eq!(recruited["platform"], "prolific");
    assert_eq!(recruited["external_id"], salted("0123456789", pid));
    assert_eq!(recruited["study_id"], salted("0123456789", study));
    assert_eq!(recruited["session_id"], salted("0123456789", session));
    for raw in [pid, study, session] {
        let hits = files_containing(dir.path().join("export").as_path(), raw);
        assert!(hits.is_empty(), "{raw} in {hits:?}");
    }
    // The other participants have no platform ids.
    for p in parts
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["id"] != id.as_str())
    {
        assert_eq!(
            (&p["platform"], &p["external_id"]),
            (&Value::Null, &Value::Null)
        );
    }
    server.stop();
}

#[test]
fn fifty_participants_at_once_each_store_three_trials_once() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::new(&server);
    let n = 50;
    let keys: Vec<(String, String)> = (0..n)
        .map(|p| {
            let id = format!("w{p:02}");
            let key = c.create(&id, "W");
            (id, key)
        })
        .collect();
    let plans: Vec<Vec<PlannedTrial>> = keys
        .iter()
        .map(|(id, _)| stored_session(&server, id).plan)
        .collect();
    let t0 = Instant::now();
    std::thread::scope(|s| {
        for ((id, key), plan) in keys.iter().zip(&plans) {
            let server = &server;
            s.spawn(move || {
                let c = Client::new(server);
                let (st, v) = c.post(&format!("/api/p/{id}/consent"), &key_header(key), "");
                assert_eq!(st, 200, "{v}");
                for (i, p) in plan.iter().enumerate().take(3) {
                    let view = show(&c, id, key);
                    assert_eq!(view["trial"].as_u64(), Some(i as u64), "{id}");
                    let t = 0.25 + 0.01 * i as f64;
                    // The same press sent twice at once (a resent press racing the first).
                    let replies: Vec<(u16, Value)> = std::thread::scope(|s2| {
                        let hs: Vec<_> = (0..2)
                            .map(|_| {
                                s2.spawn(move || {
                                    press(&Client::new(server), id, key, i, p.answer, t)
                                })
                            })
                            .collect();
                        hs.into_iter().map(|h| h.join().unwrap()).collect()
                    });
                    for (st, r) in &replies {
                        assert_eq!(*st, 200, "{id} trial {i}: {r}");
                    }
                    let fresh = replies
                        .iter()
                        .filter(|(_, r)| r["duplicate"] == false)
                        .count();
                    assert_eq!(fresh, 1, "{id} trial {i}: {replies:?}");
                    assert_eq!(replies[0].1["record"], replies[1].1["record"]);
                }
            });
        }
    });
    let elapsed = t0.elapsed();
    eprintln!("50 participants × 3 trials (2 presses each): {elapsed:?}");
    assert!(elapsed < Duration::from_secs(60), "{elapsed:?}");
    for (id, _) in &keys {
        let rows = server.app().with_store(|st| st.trials(id)).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.trial).collect::<Vec<_>>(),
            [0, 1, 2],
            "{id}"
        );
        let row = server
            .app()
            .with_store(|st| st.participant(id))
            .unwrap()
            .unwrap();
        assert_eq!(row.n_done, 3, "{id}");
        assert_eq!(row.watch_state().unwrap().n_done(), 3, "{id}");
        let showings = server.app().with_store(|st| st.showings(id)).unwrap();
        assert_eq!(showings.len(), 3, "{id}");
    }
    // Distinct seeds: participant p is the p-th.
    let mut seeds: Vec<u64> = keys
        .iter()
        .map(|(id, _)| {
            server
                .app()
                .with_store(|st| st.participant(id))
                .unwrap()
                .unwrap()
                .seed
        })
        .collect();
    seeds.sort_unstable();
    assert_eq!(seeds, (0..n as u64).collect::<Vec<_>>());
    server.stop();
}

/// Regression: a rating outside 1–7 is a bad value (422) whether or not the trial is rated
/// already; a rated trial answered 409 with the message "8 is not in 1-7" (the status chosen by
/// the error's field, `rating`, not by what is wrong).
#[test]
fn an_out_of_range_rating_is_a_422_also_for_a_rated_trial() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::new(&server);
    let key = consented(&c, "w1");
    let plan = stored_session(&server, "w1").plan;
    show(&c, "w1", &key);
    assert_eq!(press(&c, "w1", &key, 0, plan[0].answer, 0.7).0, 200);
    let rate = |body: &str| c.post("/api/p/w1/rating", &key_header(&key), body);
    assert_eq!(rate(r#"{"trial":0,"rating":5}"#).0, 200);
    let before = digest(&server);
    for body in [r#"{"trial":0,"rating":0}"#, r#"{"trial":0,"rating":8}"#] {
        let (s, v) = rate(body);
        assert_eq!(s, 422, "{body}: {v}");
        assert_eq!(digest(&server), before, "{body}");
    }
    server.stop();
}

/// A session is never continued under another design than it was created under: after a restart
/// with another design the participant gets a 409 naming both, and nothing changes; the old design
/// again resumes it.
#[test]
fn a_session_is_not_continued_under_another_design() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(common::watch_config(dir.path()));
    let c = Client::new(&server);
    let key = consented(&c, "d1");
    let (s, v) = press(&c, "d1", &key, 0, 0, 1.0);
    assert_eq!(s, 409, "not shown yet: {v}");
    show(&c, "d1", &key);
    let (s, v) = press(&c, "d1", &key, 0, 0, 1.0);
    assert_eq!(s, 200, "{v}");
    drop(c);
    server.stop();
    let other = common::watch_config_with(
        dir.path(),
        watch_predict::Design {
            seed: 7,
            ..common::small_design()
        },
    );
    let server = start(other);
    let before = digest(&server);
    let c = Client::new(&server);
    // Without the key nothing is said about the participant (the same 404 as an unknown id).
    let (s, v) = c.get("/api/p/d1/status", &[]);
    assert_eq!(
        (s, &v["error"]),
        (404, &"unknown participant or wrong key".into())
    );
    let (s, v) = c.get("/api/p/d1/status", &key_header(&key));
    assert_eq!(s, 409, "{v}");
    assert!(v["error"].as_str().unwrap().contains("design"), "{v}");
    assert_eq!(digest(&server), before);
    drop(c);
    server.stop();
    let server = start(common::watch_config(dir.path()));
    let c = Client::new(&server);
    let (s, v) = c.get("/api/p/d1/status", &key_header(&key));
    assert_eq!((s, v["n_done"].as_u64()), (200, Some(1)), "{v}");
}

/// Nor on other stimuli with the same names (a study folder re-run in place): 409 naming both
/// fingerprints, and the export refuses to mix them.
#[test]
fn a_session_is_not_continued_on_other_stimuli() {
    let dir = tempfile::tempdir().unwrap();
    let stimuli = dir.path().join("study");
    std::fs::create_dir_all(&stimuli).unwrap();
    for f in ["rollouts.json", "summary.json", "replays.safetensors"] {
        std::fs::copy(common::watch_fixture().join(f), stimuli.join(f)).unwrap();
    }
    let cfg = |dir: &std::path::Path| {
        let mut c = common::watch_config(dir);
        c.watch.as_mut().unwrap().stimuli = stimuli.clone();
        c
    };
    let server = start(cfg(dir.path()));
    let c = Client::new(&server);
    let key = consented(&c, "s1");
    show(&c, "s1", &key);
    assert_eq!(press(&c, "s1", &key, 0, 0, 1.0).0, 200);
    drop(c);
    server.stop();
    // The same study, re-run: other bytes under the same names.
    let sp = stimuli.join("summary.json");
    let mut text = std::fs::read_to_string(&sp).unwrap();
    text.push('\n');
    std::fs::write(&sp, text).unwrap();
    let server = start(cfg(dir.path()));
    let c = Client::new(&server);
    let (s, v) = c.get("/api/p/s1/status", &key_header(&key));
    assert_eq!(s, 409, "{v}");
    assert!(v["error"].as_str().unwrap().contains("stimuli"), "{v}");
    let (s, v) = c.exp_post("/api/exp/export", r#"{"experiment":"W"}"#);
    assert_eq!(s, 409, "{v}");
    assert!(v["error"].as_str().unwrap().contains("`s1`"), "{v}");
}

/// A rating asked for but not given (the page closed while asking) is pending in the status; a
/// design without ratings refuses one.
#[test]
fn a_missing_rating_is_pending_and_a_design_without_ratings_refuses_one() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(common::watch_config(dir.path()));
    let c = Client::new(&server);
    let key = consented(&c, "r1");
    let (_, st) = c.get("/api/p/r1/status", &key_header(&key));
    assert_eq!(st["pending_rating"], Value::Null);
    show(&c, "r1", &key);
    assert_eq!(press(&c, "r1", &key, 0, 0, 1.0).0, 200);
    let (_, st) = c.get("/api/p/r1/status", &key_header(&key));
    assert_eq!(st["pending_rating"], 0);
    let (s, v) = c.post(
        "/api/p/r1/rating",
        &key_header(&key),
        r#"{"trial":0,"rating":4}"#,
    );
    assert_eq!(s, 200, "{v}");
    let (_, st) = c.get("/api/p/r1/status", &key_header(&key));
    assert_eq!(st["pending_rating"], Value::Null);
    drop(c);
    server.stop();
    let dir = tempfile::tempdir().unwrap();
    let server = start(common::watch_config_with(
        dir.path(),
        watch_predict::Design {
            confidence: false,
            ..common::small_design()
        },
    ));
    let c = Client::new(&server);
    let key = consented(&c, "r2");
    show(&c, "r2", &key);
    assert_eq!(press(&c, "r2", &key, 0, 0, 1.0).0, 200);
    let (_, st) = c.get("/api/p/r2/status", &key_header(&key));
    assert_eq!(st["pending_rating"], Value::Null);
    let before = digest(&server);
    let (s, v) = c.post(
        "/api/p/r2/rating",
        &key_header(&key),
        r#"{"trial":0,"rating":4}"#,
    );
    assert_eq!(s, 409, "{v}");
    assert_eq!(digest(&server), before);
}
