//! The participant API over HTTP: consent, trials, presses; every bad input gets its 4xx and
//! leaves the database unchanged; a resent press is idempotent; a killed server resumes.

mod common;

use common::{Client, TOKEN, config, short_protocol, start};
use serde_json::Value;

fn key_header(key: &str) -> [(&str, &str); 1] {
    [("x-participant-key", key)]
}

/// Fetches the current trial and presses the robot's button at 0.5 s (or `t`).
fn do_trial(c: &Client, id: &str, key: &str, t: f64) -> Value {
    let (s, view) = c.get(&format!("/api/p/{id}/trial"), &key_header(key));
    assert_eq!(s, 200, "{view}");
    let trial = view["trial"].as_u64().unwrap();
    let button = common::answer(&view);
    let (s, reply) = c.post(
        &format!("/api/p/{id}/press"),
        &key_header(key),
        &format!(r#"{{"trial":{trial},"pressed":{button},"t_subject":{t},"onset_epoch_ms":1765800000000.5}}"#),
    );
    assert_eq!(s, 200, "{reply}");
    reply
}

/// (what, path, headers, body, expected status)
type Case<'a> = (&'a str, &'a str, Vec<(&'a str, String)>, String, u16);

#[test]
fn bad_inputs_get_their_4xx_and_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    let key = c.create("p1", "A");
    let key2 = c.create("p2", "B");
    let (s, _) = c.post("/api/p/p1/consent", &key_header(&key), "");
    assert_eq!(s, 200);
    do_trial(&c, "p1", &key, 0.5);
    // Show trial 1 (so a press for it would be valid).
    let (s, view) = c.get("/api/p/p1/trial", &key_header(&key));
    assert_eq!((s, view["trial"].as_u64()), (200, Some(1)));
    let digest = || server.app().with_store(|st| st.digest()).unwrap();
    let before = digest();
    let big = format!(
        r#"{{"trial":1,"pressed":0,"t_subject":0.5,"source":"{}"}}"#,
        "x".repeat(40_000)
    );
    let cases: Vec<Case> = vec![
        (
            "malformed JSON",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            "{trial: 1".into(),
            400,
        ),
        (
            "NaN is not JSON",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":NaN}"#.into(),
            400,
        ),
        (
            "unknown field",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":0.5,"x":1}"#.into(),
            400,
        ),
        (
            "oversized body",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            big,
            413,
        ),
        (
            "unknown participant",
            "/api/p/nobody/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":0.5}"#.into(),
            404,
        ),
        (
            "another participant's key (answered as an unknown id: ids cannot be enumerated)",
            "/api/p/p1/press",
            vec![("x-participant-key", key2.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":0.5}"#.into(),
            404,
        ),
        (
            "no key",
            "/api/p/p1/press",
            vec![],
            r#"{"trial":1,"pressed":0,"t_subject":0.5}"#.into(),
            404,
        ),
        (
            "a consent request with a body",
            "/api/p/p2/consent",
            vec![("x-participant-key", key2.clone())],
            r#"{"agree":true,"padding":"xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx"}"#.into(),
            400,
        ),
        (
            "not the current trial",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":5,"pressed":0,"t_subject":0.5}"#.into(),
            409,
        ),
        (
            "absurd trial id",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":18446744073709551615,"pressed":0,"t_subject":0.5}"#.into(),
            409,
        ),
        (
            "negative trial id",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":-1,"pressed":0,"t_subject":0.5}"#.into(),
            400,
        ),
        (
            "trial 0 again with another press",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":0,"pressed":1,"t_subject":0.9}"#.into(),
            409,
        ),
        (
            "negative time (before motion onset)",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":-0.01}"#.into(),
            422,
        ),
        (
            "absurd time",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":1e9}"#.into(),
            422,
        ),
        (
            "overflowing number",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":1e400}"#.into(),
            400,
        ),
        (
            "no such button",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":2,"t_subject":0.5}"#.into(),
            422,
        ),
        (
            "bad onset clock",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":0.5,"onset_epoch_ms":-5}"#.into(),
            422,
        ),
        (
            "bad source",
            "/api/p/p1/press",
            vec![("x-participant-key", key.clone())],
            r#"{"trial":1,"pressed":0,"t_subject":0.5,"source":"voice"}"#.into(),
            422,
        ),
        (
            "press for a trial never shown (p2, no consent)",
            "/api/p/p2/press",
            vec![("x-participant-key", key2.clone())],
            r#"{"trial":0,"pressed":0,"t_subject":0.5}"#.into(),
            409,
        ),
        (
            "experimenter list without token",
            "/api/exp/participants",
            vec![],
            "{}".into(),
            401,
        ),
        (
            "experimenter create with a wrong token",
            "/api/exp/participants",
            vec![("authorization", "Bearer wrong-token-wrong-token".into())],
            r#"{"id":"p3","experiment":"A"}"#.into(),
            401,
        ),
        (
            "bad participant id",
            "/api/exp/participants",
            vec![("authorization", format!("Bearer {TOKEN}"))],
            r#"{"id":"a b/c","experiment":"A"}"#.into(),
            422,
        ),
        (
            "existing participant",
            "/api/exp/participants",
            vec![("authorization", format!("Bearer {TOKEN}"))],
            r#"{"id":"p1","experiment":"A"}"#.into(),
            409,
        ),
        (
            "unknown experiment",
            "/api/exp/participants",
            vec![("authorization", format!("Bearer {TOKEN}"))],
            r#"{"id":"p9","experiment":"E"}"#.into(),
            422,
        ),
        (
            "C from an unfinished source",
            "/api/exp/participants",
            vec![("authorization", format!("Bearer {TOKEN}"))],
            r#"{"id":"p9","experiment":"C","source":"p1"}"#.into(),
            422,
        ),
    ];
    for (what, path, headers, body, status) in &cases {
        let h: Vec<(&str, &str)> = headers.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let (s, v) = c.post(path, &h, body);
        assert_eq!(s, *status, "{what}: {v}");
        assert!(
            v.get("error")
                .and_then(Value::as_str)
                .is_some_and(|m| !m.is_empty())
                || *status == 413
                || (*status == 400 && v.is_string()),
            "{what}: a message: {v}"
        );
        assert_eq!(digest(), before, "{what}: the database changed");
    }
    // GETs: a trial of an unknown participant, a wrong key, before consent.
    assert_eq!(c.get("/api/p/nobody/trial", &key_header(&key)).0, 404);
    assert_eq!(c.get("/api/p/p1/trial", &key_header(&key2)).0, 404);
    assert_eq!(c.get("/api/p/p2/trial", &key_header(&key2)).0, 409);
    assert_eq!(c.get("/api/exp/participants", &[]).0, 401);
    assert_eq!(digest(), before);
    // And the valid press still goes through.
    do_trial(&c, "p1", &key, 0.61);
    assert_ne!(digest(), before);
    server.stop();
}

#[test]
fn a_resent_press_is_stored_once() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    let key = c.create("p1", "A");
    c.post("/api/p/p1/consent", &key_header(&key), "");
    let first = do_trial(&c, "p1", &key, 0.4321);
    assert_eq!(first["duplicate"], false);
    let button = first["record"]["pressed"].as_u64().unwrap();
    let digest = server.app().with_store(|st| st.digest()).unwrap();
    for _ in 0..3 {
        let (s, again) = c.post(
            "/api/p/p1/press",
            &key_header(&key),
            &format!(r#"{{"trial":0,"pressed":{button},"t_subject":0.4321}}"#),
        );
        assert_eq!(s, 200, "{again}");
        assert_eq!(again["duplicate"], true);
        assert_eq!(again["record"], first["record"]);
        assert_eq!(again["n_done"], 1);
    }
    assert_eq!(server.app().with_store(|st| st.digest()).unwrap(), digest);
    let rows = server.app().with_store(|st| st.trials("p1")).unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].t_subject, 0.4321);
    assert_eq!(
        server.app().with_store(|st| st.journal_mode()).unwrap(),
        "wal"
    );
    server.stop();
}

#[test]
fn a_killed_server_resumes_at_the_right_trial() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), short_protocol());
    let mut server = start(cfg.clone());
    // Restarts bind the same port, as a lab's server would.
    cfg.addr = server.addr();
    let c = Client::new(&server);
    let key = c.create("p1", "A");
    c.post("/api/p/p1/consent", &key_header(&key), "");
    let mut records = Vec::new();
    // 16 trials with a restart after 3, 9 and 12 (mid-trial: a trial shown but not pressed).
    for t in 0..16 {
        if [3, 9, 12].contains(&t) {
            let (s, view) = c.get("/api/p/p1/trial", &key_header(&key));
            assert_eq!((s, view["trial"].as_u64()), (200, Some(t)));
            drop(server);
            server = start(cfg.clone());
        }
        let c = Client::new(&server);
        let (s, st) = c.get("/api/p/p1/status", &key_header(&key));
        assert_eq!((s, st["n_done"].as_u64()), (200, Some(t)), "{st}");
        let r = do_trial(&c, "p1", &key, 0.3 + 0.01 * t as f64);
        assert_eq!(r["record"]["trial"].as_u64(), Some(t));
        records.push(r["record"].clone());
    }
    let c = Client::new(&server);
    let (s, st) = c.get("/api/p/p1/status", &key_header(&key));
    assert_eq!(s, 200);
    assert_eq!(st["done"], true);
    assert_eq!(st["n_updates"], serde_json::json!([1, 1]));
    assert_eq!(c.get("/api/p/p1/trial", &key_header(&key)).0, 410);
    let rows = server.app().with_store(|st| st.trials("p1")).unwrap();
    assert_eq!(
        rows.iter().map(|r| r.trial).collect::<Vec<_>>(),
        (0..16).collect::<Vec<_>>()
    );
    for (row, rec) in rows.iter().zip(&records) {
        assert_eq!(
            &serde_json::from_str::<Value>(&row.record_json).unwrap(),
            rec
        );
    }
    // The same presses without restarts give the same session (θ, costs, PI^BB).
    let dir2 = tempfile::tempdir().unwrap();
    let s2 = start(config(dir2.path(), short_protocol()));
    let c2 = Client::new(&s2);
    let key2 = c2.create("p1", "A");
    c2.post("/api/p/p1/consent", &key_header(&key2), "");
    for t in 0..16 {
        do_trial(&c2, "p1", &key2, 0.3 + 0.01 * t as f64);
    }
    let a = &server.app().sessions(busch_study::Experiment::A).unwrap()[0].1;
    let b = &s2.app().sessions(busch_study::Experiment::A).unwrap()[0].1;
    assert_eq!(a, b);
    server.stop();
    s2.stop();
}

/// A consented participant's press for the current trial before the page fetched it (the trial
/// was never shown): 409 with the reason, nothing stored, and the trial can then be shown and
/// pressed as usual.
#[test]
fn a_press_for_a_trial_never_shown_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    let key = c.create("p1", "A");
    assert_eq!(c.post("/api/p/p1/consent", &key_header(&key), "").0, 200);
    let digest = || server.app().with_store(|st| st.digest()).unwrap();
    let before = digest();
    for _ in 0..2 {
        let (s, v) = c.post(
            "/api/p/p1/press",
            &key_header(&key),
            r#"{"trial":0,"pressed":0,"t_subject":0.5}"#,
        );
        assert_eq!(s, 409, "{v}");
        assert_eq!(
            v["error"].as_str(),
            Some("trial 0 has not been shown yet"),
            "{v}"
        );
        assert_eq!(digest(), before, "the database changed");
    }
    let row = server
        .app()
        .with_store(|st| st.participant("p1"))
        .unwrap()
        .unwrap();
    assert_eq!((row.n_done, row.shown), (0, None));
    let (s, st) = c.get("/api/p/p1/status", &key_header(&key));
    assert_eq!((s, st["n_done"].as_u64()), (200, Some(0)));
    // Shown, then pressed: stored as trial 0.
    let r = do_trial(&c, "p1", &key, 0.5);
    assert_eq!(r["record"]["trial"].as_u64(), Some(0));
    assert_eq!(r["duplicate"], false);
    server.stop();
}

/// An unknown id and a known id with a wrong key get the same answer, byte for byte, and no part
/// of the request (a hostile id included) is echoed back; consent takes no body but `{}`.
#[test]
fn unknown_ids_and_wrong_keys_are_answered_alike_and_nothing_is_echoed() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    let key = c.create("p1", "A");
    let hostile = "%3Cimg%20src%3Dx%20onerror%3Dalert(1)%3E";
    let mut answers = Vec::new();
    for (path, k) in [
        (format!("/api/p/{hostile}/status"), key.as_str()),
        ("/api/p/nobody/status".to_string(), key.as_str()),
        ("/api/p/p1/status".to_string(), "wrong"),
        ("/api/p/p1/status".to_string(), ""),
    ] {
        let (s, v) = c.get(&path, &key_header(k));
        let text = v.to_string();
        assert!(
            !text.contains("img") && !text.contains("nobody"),
            "{path}: echoed: {text}"
        );
        answers.push((s, text));
    }
    assert!(
        answers.iter().all(|a| a == &answers[0]),
        "answers differ: {answers:?}"
    );
    assert_eq!(answers[0].0, 404);
    // Consent: no body, or the empty object; anything else is refused and changes nothing.
    assert_eq!(
        c.post("/api/p/p1/consent", &key_header(&key), "[1, 2, 3]")
            .0,
        400
    );
    assert_eq!(
        c.get("/api/p/p1/status", &key_header(&key)).1["consent"],
        false
    );
    assert_eq!(
        c.post("/api/p/p1/consent", &key_header(&key), " {} ").0,
        200
    );
    assert_eq!(
        c.get("/api/p/p1/status", &key_header(&key)).1["consent"],
        true
    );
    server.stop();
}
