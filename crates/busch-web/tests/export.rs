//! The experimenter's side: progress, the export through busch-study's analysis and output code,
//! and Experiments C and D replaying a stored participant's optimised policies.

mod common;

use busch_study::{Session, StudySessions};
use common::{Client, config, short_protocol, start};

fn complete(c: &Client, id: &str, key: &str, n: usize) {
    let h = [("x-participant-key", key)];
    assert_eq!(c.post(&format!("/api/p/{id}/consent"), &h, "").0, 200);
    for t in 0..n {
        let (s, view) = c.get(&format!("/api/p/{id}/trial"), &h);
        assert_eq!(s, 200, "{view}");
        let button = common::answer(&view);
        // Faster as the session goes on: the normalised T_subject falls.
        let ts = 1.8 - 0.05 * t as f64;
        let (s, r) = c.post(
            &format!("/api/p/{id}/press"),
            &h,
            &format!(r#"{{"trial":{t},"pressed":{button},"t_subject":{ts}}}"#),
        );
        assert_eq!(s, 200, "{r}");
    }
}

#[test]
fn export_writes_the_study_outputs_and_c_d_replay_stored_policies() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol();
    let n = protocol.n_trials();
    let server = start(config(dir.path(), protocol));
    let c = Client::new(&server);
    let ka = c.create("a1", "A");
    let kb = c.create("b1", "B");
    complete(&c, "a1", &ka, n);
    complete(&c, "b1", &kb, n);
    // Progress as the experimenter sees it.
    let (s, list) = c.exp_get("/api/exp/participants");
    assert_eq!(s, 200);
    let a1 = list
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["id"] == "a1")
        .unwrap();
    assert_eq!(a1["n_done"].as_u64(), Some(n as u64));
    assert_eq!(a1["n_updates"], serde_json::json!([1, 1]));
    let norm = a1["normalised_t_subject"].as_array().unwrap();
    assert_eq!(norm.len(), 2);
    assert!((norm[0].as_f64().unwrap() - 100.0).abs() < 1e-9);
    assert!(norm[1].as_f64().unwrap() < 100.0);
    // C: a new participant starts from a1's optimised DMP policies.
    let (s, v) = c.exp_post(
        "/api/exp/participants",
        r#"{"id":"c1","experiment":"C","source":"a1"}"#,
    );
    assert_eq!(s, 200, "{v}");
    let kc = v["key"].as_str().unwrap().to_string();
    let a_session = server.app().sessions(busch_study::Experiment::A).unwrap()[0]
        .1
        .clone();
    let c_session = server.app().sessions(busch_study::Experiment::C).unwrap()[0]
        .1
        .clone();
    assert_eq!(c_session.initial_theta, a_session.final_theta);
    assert_ne!(a_session.final_theta, a_session.initial_theta);
    // C's first optimisation θ differ from A's (another start, another seed); its habituation
    // trials show a1's optimised policy.
    complete(&c, "c1", &kc, n);
    // D: a1's and b1's optimised policies and S, in random order.
    let (s, v) = c.exp_post(
        "/api/exp/participants",
        r#"{"id":"d1","experiment":"D","source":"a1,b1"}"#,
    );
    assert_eq!(s, 200, "{v}");
    let kd = v["key"].as_str().unwrap().to_string();
    let nd = v["n_trials"].as_u64().unwrap() as usize;
    assert_eq!(nd, 3 * 2 * busch_study::StudyConfig::default().d_sequences);
    complete(&c, "d1", &kd, nd);
    let d = &server.app().sessions(busch_study::Experiment::D).unwrap()[0].1;
    let mut labels: Vec<&str> = d.trials.iter().map(|t| t.label.as_str()).collect();
    labels.sort_unstable();
    labels.dedup();
    assert_eq!(labels, ["DMP_1", "S", "VP_1"]);
    // Export: the same files as pibb_button_press, from the same code.
    let (s, v) = c.exp_post("/api/exp/export", r#"{"figures":true}"#);
    assert_eq!(s, 200, "{v}");
    let out = dir.path().join("export");
    for f in ["trials.json", "summary.json", "config.json", "tables.txt"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // What made the export (issue 27): the commit, the build, the CPU.
    let p = study_kit::Provenance::read(&out)
        .unwrap()
        .expect("provenance.json");
    assert_eq!(p.cargo_lock_sha256.len(), 64);
    assert!(p.rustc.starts_with("rustc "), "{}", p.rustc);
    let svgs = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "png")
        })
        .count();
    assert!(svgs >= 1, "figures written");
    let sessions: StudySessions =
        serde_json::from_str(&std::fs::read_to_string(out.join("trials.json")).unwrap()).unwrap();
    let a: Vec<Session> = server
        .app()
        .sessions(busch_study::Experiment::A)
        .unwrap()
        .into_iter()
        .map(|x| x.1)
        .collect();
    assert_eq!(sessions.a, a);
    assert_eq!(sessions.d.len(), 1);
    assert_eq!(sessions.c_dmp.len(), 1);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["D"]["sources"],
        serde_json::json!({"DMP_1": 0, "VP_1": 0})
    );
    let tables = std::fs::read_to_string(out.join("tables.txt")).unwrap();
    assert!(tables.contains('A'), "{tables}");
    // Without the token: nothing.
    assert_eq!(c.post("/api/exp/export", &[], "{}").0, 401);
    server.stop();
}

fn create_from(c: &Client, id: &str, exp: &str, source: &str) -> (String, usize) {
    let (s, v) = c.exp_post(
        "/api/exp/participants",
        &format!(r#"{{"id":"{id}","experiment":"{exp}","source":"{source}"}}"#),
    );
    assert_eq!(s, 200, "{v}");
    (
        v["key"].as_str().unwrap().to_string(),
        v["n_trials"].as_u64().unwrap() as usize,
    )
}

/// Regressions: a half-finished D participant is not exported (D sessions have no policy kind,
/// so the old filter let any D participant with a trial through); C's source observers are the
/// stored sources' indices among the exported A and B sessions (they were always (0, 0)); D's
/// label → source mapping is the same for every exported D participant, and when two differ the
/// export refuses (409) and writes nothing.
#[test]
fn export_takes_sources_from_the_rows_and_only_complete_d_participants() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol();
    let n = protocol.n_trials();
    let server = start(config(dir.path(), protocol));
    let c = Client::new(&server);
    for (id, exp) in [("a1", "A"), ("a2", "A"), ("b1", "B")] {
        let k = c.create(id, exp);
        complete(&c, id, &k, n);
    }
    // C-DMP from a2 (index 1 among A), C-VP from b1 (index 0 among B).
    let (k, _) = create_from(&c, "c1", "C", "a2");
    complete(&c, "c1", &k, n);
    let (k, _) = create_from(&c, "c2", "C", "b1");
    complete(&c, "c2", &k, n);
    // D: d1 complete from a2 and b1; d2 from a1 and b1, half-finished.
    let (k1, nd) = create_from(&c, "d1", "D", "a2,b1");
    complete(&c, "d1", &k1, nd);
    let (k2, _) = create_from(&c, "d2", "D", "a1,b1");
    complete(&c, "d2", &k2, nd / 2);
    let (s, v) = c.exp_post("/api/exp/export", r#"{"figures":false}"#);
    assert_eq!(s, 200, "{v}");
    let ids: Vec<&str> = v["participants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        ["a1", "a2", "b1", "c1", "c2", "d1"],
        "d2 is half-finished"
    );
    assert_eq!(
        v["sources"],
        serde_json::json!({"c1": "a2", "c2": "b1", "d1": "a2,b1"})
    );
    let out = dir.path().join("export");
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let sessions: StudySessions = serde_json::from_str(&read("trials.json")).unwrap();
    assert_eq!(sessions.d.len(), 1);
    assert_eq!(sessions.d[0].trials.len(), nd);
    let summary: serde_json::Value = serde_json::from_str(&read("summary.json")).unwrap();
    assert_eq!(summary["C"]["dmp_source_observer"], 1, "a2 is A's second");
    assert_eq!(summary["C"]["viapoint_source_observer"], 0);
    assert_eq!(
        summary["D"]["sources"],
        serde_json::json!({"DMP_1": 1, "VP_1": 0})
    );
    // d2 finishes: its DMP_1 is a1 (index 0), d1's is a2 (index 1): refused, nothing written.
    let before = (
        read("trials.json"),
        read("summary.json"),
        read("tables.txt"),
    );
    let h = [("x-participant-key", k2.as_str())];
    for t in nd / 2..nd {
        let (_, view) = c.get("/api/p/d2/trial", &h);
        let button = common::answer(&view);
        let (s, r) = c.post(
            "/api/p/d2/press",
            &h,
            &format!(r#"{{"trial":{t},"pressed":{button},"t_subject":1.0}}"#),
        );
        assert_eq!(s, 200, "{r}");
    }
    let (s, v) = c.exp_post("/api/exp/export", r#"{"figures":false}"#);
    assert_eq!(s, 409, "{v}");
    let msg = v["error"].as_str().unwrap();
    assert!(msg.contains("`d1`") && msg.contains("`d2`"), "{msg}");
    assert_eq!(
        (
            read("trials.json"),
            read("summary.json"),
            read("tables.txt")
        ),
        before
    );
    server.stop();
}

/// SHA-256 of `bytes`, hex.
fn sha256(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A scripted study through the API (A, B; C from a1; D from a1 and b1; every press at a fixed
/// time): the export's files and every stored session state, as digests. Two builds that print
/// the same digests gave the same export and wrote the same database states (the check that a
/// refactoring changed neither); the test itself checks that two runs agree.
#[test]
fn scripted_study_export_and_stored_states_are_reproducible() {
    let run = || {
        let dir = tempfile::tempdir().unwrap();
        let protocol = short_protocol();
        let n = protocol.n_trials();
        let server = start(config(dir.path(), protocol));
        let c = Client::new(&server);
        let ka = c.create("a1", "A");
        let kb = c.create("b1", "B");
        complete(&c, "a1", &ka, n);
        complete(&c, "b1", &kb, n);
        let (kc, _) = create_from(&c, "c1", "C", "a1");
        complete(&c, "c1", &kc, n);
        let (kd, nd) = create_from(&c, "d1", "D", "a1,b1");
        complete(&c, "d1", &kd, nd);
        let (s, v) = c.exp_post("/api/exp/export", r#"{"figures":false}"#);
        assert_eq!(s, 200, "{v}");
        let out = dir.path().join("export");
        let mut digests: Vec<(String, String)> = ["trials.json", "summary.json", "tables.txt"]
            .iter()
            .map(|f| (f.to_string(), sha256(&std::fs::read(out.join(f)).unwrap())))
            .collect();
        let rows = server.app().with_store(|s| s.participants()).unwrap();
        for row in rows {
            digests.push((
                format!("state {}", row.id),
                sha256(row.state_json.as_bytes()),
            ));
            let trials = server.app().with_store(|s| s.trials(&row.id)).unwrap();
            let records: String = trials.iter().map(|t| t.record_json.as_str()).collect();
            digests.push((format!("records {}", row.id), sha256(records.as_bytes())));
        }
        server.stop();
        digests
    };
    let first = run();
    for (what, d) in &first {
        println!("scripted export digest: {what}: {d}");
    }
    assert_eq!(run(), first);
}
