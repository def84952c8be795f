//! Recruitment links over HTTP: `/join/{entry}` with Prolific's ids or a generic `pid` creates one
//! participant per external id and sends them (303) to their page; a second visit resumes; bad
//! links get a 4xx that names the parameter and echoes nothing; the per-address limit on new
//! sessions, counted per forwarded address only behind the trusted proxy.

mod common;

use std::net::IpAddr;

use busch_web::{Kind, OnlineConfig, ServerHandle, WebConfig};
use common::{Client, TOKEN, config, short_protocol, start, watch_config};

const PID: &str = "5f1a2b3c4d5e6f708192a3b4";
const STUDY: &str = "60aa11bb22cc33dd44ee55ff";
const SESSION: &str = "sess0123456789abcdef";

fn digest(server: &ServerHandle) -> String {
    server.app().with_store(|st| st.digest()).unwrap()
}

fn n_participants(server: &ServerHandle) -> usize {
    server
        .app()
        .with_store(|st| st.participants())
        .unwrap()
        .len()
}

/// The entry path of the server's links (`/join/{entry}`), from the experimenter's links.
fn entry(c: &Client) -> String {
    let (s, links) = c.exp_get("/api/exp/links");
    assert_eq!(s, 200, "{links}");
    let join = links["join"].as_str().unwrap();
    let path = join.strip_suffix("?pid=ID").expect("the generic link");
    assert!(path.starts_with("/join/"), "{join}");
    path.to_string()
}

/// A visit: status, Location and body text, the token never in the Location.
fn visit(c: &Client, path: &str, headers: &[(&str, &str)]) -> (u16, Option<String>, String) {
    let (s, location, body) = c.get_location(path, headers);
    if let Some(l) = &location {
        assert!(!l.contains(TOKEN), "the token in a Location: {l}");
    }
    assert!(!body.contains(TOKEN), "the token in a body: {body}");
    (s, location, body)
}

/// The participant id and key of a participant page's Location (`/w/{id}?key=…` or `/p/…`).
fn page_of(location: &str) -> (String, String) {
    let rest = location
        .strip_prefix("/w/")
        .or_else(|| location.strip_prefix("/p/"))
        .unwrap_or_else(|| panic!("not a participant page: {location}"));
    let (id, key) = rest.split_once("?key=").expect("a key");
    (id.to_string(), key.to_string())
}

/// A new participant through `path`: the 303's page.
fn joined(c: &Client, path: &str, headers: &[(&str, &str)]) -> (String, String) {
    let (s, location, body) = visit(c, path, headers);
    assert_eq!(s, 303, "{path}: {body}");
    page_of(&location.expect("a Location"))
}

fn limited(dir: &std::path::Path, trusted_proxy: Option<IpAddr>) -> WebConfig {
    WebConfig {
        online: OnlineConfig {
            max_sessions_per_client: 3,
            trusted_proxy,
            ..Default::default()
        },
        ..watch_config(dir)
    }
}

#[test]
fn a_prolific_link_creates_one_participant_per_id_and_a_second_visit_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::no_redirects(&server);
    // The links are the experimenter's.
    assert_eq!(c.get("/api/exp/links", &[]).0, 401);
    let wrong = [("authorization", "Bearer wrong-token-wrong-token")];
    assert_eq!(c.get("/api/exp/links", &wrong).0, 401);
    let (s, links) = c.exp_get("/api/exp/links");
    assert_eq!(s, 200, "{links}");
    assert!(!links.to_string().contains(TOKEN), "{links}");
    assert_eq!(links["experiment"], "W");
    let entry = entry(&c);
    let prolific = links["prolific"].as_str().unwrap();
    assert_eq!(
        prolific,
        format!(
            "{entry}?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}}&STUDY_ID={{{{%STUDY_ID%}}}}&SESSION_ID={{{{%SESSION_ID%}}}}"
        )
    );
    let link = prolific
        .replace("{{%PROLIFIC_PID%}}", PID)
        .replace("{{%STUDY_ID%}}", STUDY)
        .replace("{{%SESSION_ID%}}", SESSION);
    let (s, first, body) = visit(&c, &link, &[]);
    assert_eq!(s, 303, "{body}");
    let first = first.unwrap();
    let (id, key) = page_of(&first);
    assert_eq!(key, server.app().participant_key(&id));
    assert!(
        !id.contains(PID),
        "the internal id carries the platform's: {id}"
    );
    let row = server
        .app()
        .with_store(|st| st.participant(&id))
        .unwrap()
        .expect("the participant's row");
    assert_eq!(row.experiment, Kind::Watch);
    let ext = row.external.expect("external ids");
    assert_eq!(ext.platform, "prolific");
    assert_eq!(ext.external_id, PID);
    assert_eq!(ext.study_id.as_deref(), Some(STUDY));
    assert_eq!(ext.session_id.as_deref(), Some(SESSION));
    // The page's key works.
    let (s, st) = c.get(
        &format!("/api/p/{id}/status"),
        &[("x-participant-key", &key)],
    );
    assert_eq!(s, 200, "{st}");
    assert_eq!(
        (&st["kind"], &st["n_trials"]),
        (&"watch".into(), &14.into())
    );
    // The same PROLIFIC_PID again with its SESSION_ID (a returning participant): the same page,
    // no new row; with another SESSION_ID or none (someone who knows the id): refused, no page.
    let before = digest(&server);
    for _ in 0..2 {
        let (s, location, body) = visit(&c, &link, &[]);
        assert_eq!(s, 303, "{body}");
        assert_eq!(location.as_deref(), Some(first.as_str()));
    }
    for other in [
        format!("{entry}?PROLIFIC_PID={PID}&STUDY_ID={STUDY}&SESSION_ID=another0session"),
        format!("{entry}?PROLIFIC_PID={PID}"),
    ] {
        let (s, location, body) = visit(&c, &other, &[]);
        assert_eq!(s, 409, "{other}: {body}");
        assert_eq!(location, None, "{other}: no page");
        assert!(!body.to_string().contains(&key), "{body}");
    }
    assert_eq!(digest(&server), before);
    assert_eq!(n_participants(&server), 1);
    // A generic platform's id.
    let (gid, _) = joined(&c, &format!("{entry}?pid=abc"), &[]);
    assert_ne!(gid, id);
    let ext = server
        .app()
        .with_store(|st| st.participant(&gid))
        .unwrap()
        .unwrap()
        .external
        .unwrap();
    assert_eq!(
        (ext.platform.as_str(), ext.external_id.as_str()),
        ("generic", "abc")
    );
    assert_eq!((ext.study_id, ext.session_id), (None, None));
    // One participant per platform and id: "abc" on Prolific is someone else.
    let (pid_abc, _) = joined(&c, &format!("{entry}?PROLIFIC_PID=abc"), &[]);
    assert!(pid_abc != gid && pid_abc != id);
    assert_eq!(n_participants(&server), 3);
    server.stop();
}

#[test]
fn bad_links_get_their_4xx_name_the_parameter_and_echo_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(watch_config(dir.path()));
    let c = Client::no_redirects(&server);
    let entry = entry(&c);
    let before = digest(&server);
    let long = "a".repeat(65);
    // (what, path, status, the parameter the message names, what must not be echoed)
    let cases: Vec<(&str, String, u16, &str, &str)> = vec![
        (
            "a wrong entry",
            format!("/join/0123456789abcdef01234567?PROLIFIC_PID={PID}"),
            404,
            "",
            PID,
        ),
        ("no id", format!("{entry}?STUDY_ID={STUDY}"), 422, "", STUDY),
        ("no query", entry.clone(), 422, "", ""),
        (
            "a hostile PROLIFIC_PID",
            format!("{entry}?PROLIFIC_PID=%3Cscript%3Ealert(1)%3C%2Fscript%3E"),
            422,
            "PROLIFIC_PID",
            "script",
        ),
        (
            "a 65-character PROLIFIC_PID",
            format!("{entry}?PROLIFIC_PID={long}"),
            422,
            "PROLIFIC_PID",
            &long[..20],
        ),
        (
            "an empty PROLIFIC_PID",
            format!("{entry}?PROLIFIC_PID=&pid=abc"),
            422,
            "PROLIFIC_PID",
            "abc",
        ),
        (
            "a hostile pid",
            format!("{entry}?pid=%3Cimg%20src%3Dx%20onerror%3Dalert(1)%3E"),
            422,
            "pid",
            "onerror",
        ),
        (
            "a hostile STUDY_ID",
            format!("{entry}?PROLIFIC_PID={PID}&STUDY_ID=%3Cscript%3E"),
            422,
            "STUDY_ID",
            "script",
        ),
        (
            "a 65-character SESSION_ID",
            format!("{entry}?PROLIFIC_PID={PID}&SESSION_ID={long}"),
            422,
            "SESSION_ID",
            &long[..20],
        ),
    ];
    for (what, path, status, names, not_echoed) in &cases {
        let (s, location, body) = visit(&c, path, &[]);
        assert_eq!(s, *status, "{what}: {body}");
        assert_eq!(location, None, "{what}");
        let v: serde_json::Value = serde_json::from_str(&body).expect("a JSON error");
        let msg = v["error"].as_str().expect("an error message");
        assert!(
            msg.contains(&format!("`{names}`")) || names.is_empty(),
            "{what}: {msg}"
        );
        assert!(
            not_echoed.is_empty() || !body.contains(not_echoed),
            "{what}: echoed: {body}"
        );
        assert_eq!(digest(&server), before, "{what}: the database changed");
    }
    assert_eq!(n_participants(&server), 0);
    server.stop();
}

#[test]
fn the_per_address_limit_counts_new_ids_and_a_returning_id_still_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(limited(dir.path(), None));
    let c = Client::no_redirects(&server);
    let entry = entry(&c);
    // Without a trusted proxy X-Forwarded-For is the client's claim: ignored, every visit is
    // 127.0.0.1's.
    let mut first = None;
    for (i, fwd) in ["203.0.113.7", "203.0.113.8", "203.0.113.9"]
        .iter()
        .enumerate()
    {
        let (s, location, body) = visit(
            &c,
            &format!("{entry}?pid=p{i}"),
            &[("x-forwarded-for", fwd)],
        );
        assert_eq!(s, 303, "new id {i}: {body}");
        first.get_or_insert(location.unwrap());
    }
    let before = digest(&server);
    for fwd in ["203.0.113.10", "198.51.100.1, 203.0.113.11"] {
        let (s, location, body) =
            visit(&c, &format!("{entry}?pid=p3"), &[("x-forwarded-for", fwd)]);
        assert_eq!((s, location), (429, None), "{fwd}: {body}");
    }
    let (s, _, body) = visit(&c, &format!("{entry}?pid=p4"), &[]);
    assert_eq!(s, 429, "{body}");
    assert_eq!(digest(&server), before);
    assert_eq!(n_participants(&server), 3);
    // A returning id is not a new session: it resumes.
    let (s, location, body) = visit(&c, &format!("{entry}?pid=p0"), &[]);
    assert_eq!(s, 303, "{body}");
    assert_eq!(location, first);
    server.stop();
}

#[test]
fn behind_the_trusted_proxy_the_limit_counts_per_forwarded_address() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(limited(dir.path(), Some("127.0.0.1".parse().unwrap())));
    let c = Client::no_redirects(&server);
    let entry = entry(&c);
    let from = |fwd: &'static str| [("x-forwarded-for", fwd)];
    for i in 0..3 {
        joined(&c, &format!("{entry}?pid=a{i}"), &from("203.0.113.7"));
    }
    let (s, _, body) = visit(&c, &format!("{entry}?pid=a3"), &from("203.0.113.7"));
    assert_eq!(s, 429, "{body}");
    // The proxy appends the address it saw: earlier entries are the client's own claims.
    let (s, _, body) = visit(
        &c,
        &format!("{entry}?pid=a4"),
        &from("198.51.100.1, 203.0.113.7"),
    );
    assert_eq!(s, 429, "a client's claim before the proxy's entry: {body}");
    // Another forwarded address has its own count; so has the proxy's own (no header).
    joined(&c, &format!("{entry}?pid=b0"), &from("203.0.113.8"));
    joined(&c, &format!("{entry}?pid=c0"), &[]);
    // A returning id from the limited address resumes.
    let (s, _, body) = visit(&c, &format!("{entry}?pid=a0"), &from("203.0.113.7"));
    assert_eq!(s, 303, "{body}");
    assert_eq!(n_participants(&server), 5);
    server.stop();
}

/// Regression: the last `X-Forwarded-For` entry is the proxy's; when it is not a bare address
/// (a proxy that writes `ip:port`), the address counted must not become an earlier entry — the
/// client's own claim, which a client can change at every visit to escape the limit.
#[test]
fn an_unparsable_last_forwarded_entry_does_not_count_the_clients_own_claim() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(limited(dir.path(), Some("127.0.0.1".parse().unwrap())));
    let c = Client::no_redirects(&server);
    let entry = entry(&c);
    let mut statuses = Vec::new();
    for i in 0..5 {
        let fwd = format!("198.51.100.{i}, 203.0.113.7:5555");
        let (s, _, _) = visit(
            &c,
            &format!("{entry}?pid=d{i}"),
            &[("x-forwarded-for", &fwd)],
        );
        statuses.push(s);
    }
    // Three new sessions from one (real) client, then the limit.
    assert_eq!(statuses, [303, 303, 303, 429, 429]);
    server.stop();
}

/// Regression: a link on a server whose join experiment cannot be created (watch and predict
/// without a `watch` config, the default) is refused; it must not send the visitor to the page
/// of a participant that was never created.
#[test]
fn a_link_whose_participant_cannot_be_created_does_not_redirect_to_a_missing_one() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::no_redirects(&server);
    let entry = entry(&c);
    let (s, location, body) = visit(&c, &format!("{entry}?pid=abc"), &[]);
    assert_eq!(n_participants(&server), 0);
    assert_eq!(
        location, None,
        "sent to a participant that does not exist: {body}"
    );
    assert_eq!(s, 409, "{body}");
    server.stop();
}

#[test]
fn a_busch_join_experiment_creates_busch_participants() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = WebConfig {
        online: OnlineConfig {
            join_experiment: Kind::Busch(busch_study::Experiment::A),
            ..Default::default()
        },
        ..config(dir.path(), short_protocol())
    };
    let server = start(cfg);
    let c = Client::no_redirects(&server);
    let entry = entry(&c);
    let (s, location, body) = visit(&c, &format!("{entry}?pid=abc"), &[]);
    assert_eq!(s, 303, "{body}");
    let location = location.unwrap();
    assert!(location.starts_with("/p/"), "{location}");
    let (id, key) = page_of(&location);
    let row = server
        .app()
        .with_store(|st| st.participant(&id))
        .unwrap()
        .unwrap();
    assert_eq!(row.experiment, Kind::Busch(busch_study::Experiment::A));
    let (s, st) = c.get(
        &format!("/api/p/{id}/status"),
        &[("x-participant-key", &key)],
    );
    assert_eq!((s, &st["kind"]), (200, &"busch".into()), "{st}");
    server.stop();
}
