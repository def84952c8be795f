//! Kill the server (SIGKILL, a separate process) mid-session, while presses are in flight, and
//! restart it on the same database: the session resumes at the right trial and every earlier trial
//! is stored exactly once.
//!
//! A `harness = false` test: the same binary is the server when `BUSCH_WEB_CHILD_DB` is set.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use busch_web::{App, ServerHandle, Store};

use common::{TOKEN, config, short_protocol};

fn child_server() {
    let db = std::env::var("BUSCH_WEB_CHILD_DB").expect("db");
    let addr = std::env::var("BUSCH_WEB_CHILD_ADDR").expect("addr");
    let dir = std::path::Path::new(&db)
        .parent()
        .expect("dir")
        .to_path_buf();
    let mut cfg = config(&dir, short_protocol());
    cfg.addr = addr.parse().expect("addr");
    let server = ServerHandle::start(App::new(cfg, TOKEN.into()).expect("app")).expect("server");
    println!("listening {}", server.addr());
    // Exit when the parent test goes away (its end of stdin closes), even if it panicked.
    let mut sink = String::new();
    let _ = std::io::stdin().read_line(&mut sink);
    std::process::exit(0);
}

fn spawn(db: &str, addr: &str) -> (Child, String) {
    let mut child = Command::new(std::env::current_exe().expect("exe"))
        .env("BUSCH_WEB_CHILD_DB", db)
        .env("BUSCH_WEB_CHILD_ADDR", addr)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn the server process");
    let mut line = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("server's first line");
    let addr = line
        .trim()
        .strip_prefix("listening ")
        .unwrap_or_else(|| panic!("server said {line:?}"))
        .to_string();
    (child, addr)
}

fn parent() {
    let t0 = Instant::now();
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("study.sqlite");
    let db_s = db.display().to_string();
    let (mut child, addr) = spawn(&db_s, "127.0.0.1:0");
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(10)))
        .build()
        .into();
    let base = format!("http://{addr}");
    let call = |method: &str,
                path: &str,
                key: Option<&str>,
                body: &str|
     -> Option<(u16, serde_json::Value)> {
        let url = format!("{base}{path}");
        let r = if method == "GET" {
            let mut q = agent.get(&url);
            if let Some(k) = key {
                q = q.header("x-participant-key", k);
            }
            q.call()
        } else {
            let mut q = agent
                .post(&url)
                .header("authorization", format!("Bearer {TOKEN}"));
            if let Some(k) = key {
                q = q.header("x-participant-key", k);
            }
            q.send(body)
        };
        let mut r = r.ok()?;
        let s = r.status().as_u16();
        let text = r
            .body_mut()
            .with_config()
            .limit(64 << 20)
            .read_to_string()
            .ok()?;
        Some((s, serde_json::from_str(&text).ok()?))
    };
    let (s, v) = call(
        "POST",
        "/api/exp/participants",
        None,
        r#"{"id":"k1","experiment":"A"}"#,
    )
    .expect("create");
    assert_eq!(s, 200, "{v}");
    let key = v["key"].as_str().expect("key").to_string();
    assert_eq!(
        call("POST", "/api/p/k1/consent", Some(&key), "")
            .expect("consent")
            .0,
        200
    );
    let n = short_protocol().n_trials();
    let mut acknowledged = 0usize; // presses answered with 200
    let mut kills = 0;
    let mut killed_at: Vec<usize> = Vec::new();
    let mut trial = 0usize;
    while trial < n {
        // Kill right after showing trials 3 and 11, and while the press of trial 7 is in flight.
        let view = call("GET", "/api/p/k1/trial", Some(&key), "");
        let Some((200, view)) = view else {
            panic!("trial {trial}: {view:?}");
        };
        assert_eq!(
            view["trial"].as_u64(),
            Some(trial as u64),
            "resumed at the right trial"
        );
        if (trial == 3 || trial == 11) && !killed_at.contains(&trial) {
            killed_at.push(trial);
            child.kill().expect("SIGKILL");
            child.wait().expect("reaped");
            kills += 1;
            (child, _) = spawn(&db_s, &addr);
            if trial == 3 {
                continue; // the page reloads: show the same trial again
            }
            // The page kept the trial on screen and presses it: the new process knows from the
            // database that it was shown.
            let button = common::answer(&view);
            let body = format!(
                r#"{{"trial":{trial},"pressed":{button},"t_subject":{}}}"#,
                0.5 + 0.01 * trial as f64
            );
            let r = call("POST", "/api/p/k1/press", Some(&key), &body).expect("press");
            assert_eq!(r.0, 200, "{r:?}");
            assert_eq!(r.1["duplicate"], false);
            acknowledged += 1;
            trial += 1;
            continue;
        }
        let button = common::answer(&view);
        let body = format!(
            r#"{{"trial":{trial},"pressed":{button},"t_subject":{}}}"#,
            0.5 + 0.01 * trial as f64
        );
        let reply = if trial == 7 && !killed_at.contains(&trial) {
            killed_at.push(trial);
            // The press and the kill race: the press may or may not have been stored.
            let b2 = body.clone();
            let url = format!("{base}/api/p/k1/press");
            let k2 = key.clone();
            let h = std::thread::spawn(move || {
                let a: ureq::Agent = ureq::Agent::config_builder()
                    .http_status_as_error(false)
                    .timeout_global(Some(Duration::from_secs(5)))
                    .build()
                    .into();
                a.post(&url)
                    .header("x-participant-key", &k2)
                    .send(&b2)
                    .map(|r| r.status().as_u16())
                    .ok()
            });
            std::thread::sleep(Duration::from_millis(2));
            child.kill().expect("SIGKILL");
            child.wait().expect("reaped");
            kills += 1;
            let first = h.join().expect("press thread");
            (child, _) = spawn(&db_s, &addr);
            // The page resends the same press: stored now, or recognised as a duplicate.
            let again = call("POST", "/api/p/k1/press", Some(&key), &body).expect("resend");
            assert_eq!(again.0, 200, "{again:?}");
            println!(
                "in-flight press before the kill: {first:?}; resent: duplicate = {}",
                again.1["duplicate"]
            );
            again
        } else {
            call("POST", "/api/p/k1/press", Some(&key), &body).expect("press")
        };
        assert_eq!(reply.0, 200, "{reply:?}");
        acknowledged += 1;
        trial += 1;
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let store = Store::open(&db).expect("db");
    let rows = store.trials("k1").expect("rows");
    assert_eq!(
        rows.iter().map(|r| r.trial).collect::<Vec<_>>(),
        (0..n).collect::<Vec<_>>()
    );
    for r in &rows {
        assert_eq!(
            r.t_subject,
            0.5 + 0.01 * r.trial as f64,
            "trial {}",
            r.trial
        );
    }
    let p = store.participant("k1").expect("db").expect("row");
    assert_eq!((p.n_done, acknowledged, kills), (n, n, 3));
    assert_eq!(killed_at, [3, 7, 11]);
    println!(
        "test kill_restart ... ok ({n} trials, {kills} SIGKILLs, {:.1} s)\n1 passed, 0 failed",
        t0.elapsed().as_secs_f64()
    );
}

fn main() {
    if std::env::var_os("BUSCH_WEB_CHILD_DB").is_some() {
        child_server();
    } else {
        parent();
    }
}
