//! The press round trip over HTTP on 127.0.0.1 (issue 29's "numbers to report"): one
//! participant's `POST /api/p/{id}/press` from send to reply (the study's `tell`, PI^BB, one SQLite
//! transaction, the next trial executed before the reply), and 50 participants pressing at once.
//! Besides criterion's estimates, each bench prints the p50 / p99 of every press it timed.
//!
//! `RAYON_NUM_THREADS=1 cargo bench -p busch-web --bench press`

use std::sync::Mutex;
use std::time::{Duration, Instant};

use busch_study::{ProtocolConfig, StudyConfig};
use busch_web::{App, ServerHandle, WebConfig};
use criterion::{Criterion, criterion_group, criterion_main};
use serde_json::Value;

const TOKEN: &str = "bench-experimenter-token-0123";

struct Client {
    agent: ureq::Agent,
    base: String,
}

impl Client {
    fn new(server: &ServerHandle) -> Self {
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(60)))
            .build()
            .into();
        Self {
            agent,
            base: format!("http://{}", server.addr()),
        }
    }

    fn call(&self, method: &str, path: &str, key: Option<&str>, body: &str) -> (u16, Value) {
        let url = format!("{}{path}", self.base);
        let mut r = match method {
            "GET" => {
                let mut q = self.agent.get(&url);
                if let Some(k) = key {
                    q = q.header("x-participant-key", k);
                }
                q.call()
            }
            _ => {
                let mut q = self
                    .agent
                    .post(&url)
                    .header("content-type", "application/json");
                q = match key {
                    Some(k) => q.header("x-participant-key", k),
                    None => q.header("authorization", format!("Bearer {TOKEN}")),
                };
                q.send(body)
            }
        }
        .expect("request");
        let status = r.status().as_u16();
        let text = r
            .body_mut()
            .with_config()
            .limit(64 << 20)
            .read_to_string()
            .expect("body");
        (status, serde_json::from_str(&text).unwrap_or(Value::Null))
    }
}

/// A participant of experiment A, consented, with the number of its next trial.
struct Participant {
    id: String,
    key: String,
    next: usize,
    n: usize,
}

fn participant(c: &Client, serial: &mut usize) -> Participant {
    *serial += 1;
    let id = format!("b{serial}");
    let (s, v) = c.call(
        "POST",
        "/api/exp/participants",
        None,
        &format!(r#"{{"id":"{id}","experiment":"A"}}"#),
    );
    assert_eq!(s, 200, "{v}");
    let key = v["key"].as_str().unwrap().to_string();
    let (s, st) = c.call("POST", &format!("/api/p/{id}/consent"), Some(&key), "");
    assert_eq!(s, 200, "{st}");
    let (_, st) = c.call("GET", &format!("/api/p/{id}/status"), Some(&key), "");
    let n = st["n_trials"].as_u64().unwrap() as usize;
    Participant {
        id,
        key,
        next: 0,
        n,
    }
}

/// Shows `p`'s next trial (untimed), then times its press; `None` once `p` is done.
fn press(c: &Client, p: &mut Participant) -> Option<Duration> {
    if p.next == p.n {
        return None;
    }
    let (s, view) = c.call("GET", &format!("/api/p/{}/trial", p.id), Some(&p.key), "");
    assert_eq!(s, 200, "{view}");
    let button = view["robot_pressed"].as_u64().unwrap_or(0);
    let body = format!(
        r#"{{"trial":{},"pressed":{button},"t_subject":0.8}}"#,
        p.next
    );
    let t0 = Instant::now();
    let (s, reply) = c.call(
        "POST",
        &format!("/api/p/{}/press", p.id),
        Some(&p.key),
        &body,
    );
    let dt = t0.elapsed();
    assert_eq!(s, 200, "{reply}");
    p.next += 1;
    Some(dt)
}

fn quantiles(name: &str, v: &mut [f64]) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name}: {} presses, p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        v.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
}

fn server() -> (tempfile::TempDir, ServerHandle) {
    let dir = tempfile::tempdir().unwrap();
    let mut protocol = ProtocolConfig {
        habituation_trials: 8,
        optimisation_trials: 8,
        ..Default::default()
    };
    protocol.pibb.n_samples = 4;
    let cfg = WebConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        db: dir.path().join("study.sqlite"),
        token: Some(TOKEN.into()),
        export_dir: dir.path().join("export"),
        study: StudyConfig {
            protocol,
            ..Default::default()
        },
        ..Default::default()
    };
    let app = App::new(cfg, TOKEN.into()).expect("app");
    (dir, ServerHandle::start(app).expect("server"))
}

fn bench_press(c: &mut Criterion) {
    let (_dir, srv) = server();
    let client = Client::new(&srv);
    let mut serial = 0;
    let mut current = participant(&client, &mut serial);
    let mut all_ms = Vec::new();
    c.bench_function("press_round_trip_1_participant", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let dt = loop {
                    match press(&client, &mut current) {
                        Some(dt) => break dt,
                        None => current = participant(&client, &mut serial),
                    }
                };
                all_ms.push(dt.as_secs_f64() * 1e3);
                total += dt;
            }
            total
        })
    });
    quantiles("press_round_trip_1_participant", &mut all_ms);

    // 50 participants, each on its own thread, at the same moment: one iteration is one round in
    // which each shows its next trial and presses (the round's wall time); every press's own
    // round trip (the POST alone) is kept for the quantiles.
    const N: usize = 50;
    let clients: Vec<Client> = (0..N).map(|_| Client::new(&srv)).collect();
    let mut group: Vec<Participant> = (0..N).map(|_| participant(&client, &mut serial)).collect();
    let each_ms = Mutex::new(Vec::new());
    c.bench_function("press_round_trip_50_concurrent", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if group[0].next == group[0].n {
                    group = (0..N).map(|_| participant(&client, &mut serial)).collect();
                }
                let t0 = Instant::now();
                std::thread::scope(|s| {
                    for (p, cl) in group.iter_mut().zip(&clients) {
                        let each_ms = &each_ms;
                        s.spawn(move || {
                            let dt = press(cl, p).expect("a trial left");
                            each_ms.lock().unwrap().push(dt.as_secs_f64() * 1e3);
                        });
                    }
                });
                total += t0.elapsed();
            }
            total
        })
    });
    quantiles(
        "press_round_trip_50_concurrent (each press)",
        &mut each_ms.into_inner().unwrap(),
    );
    srv.stop();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(8));
    targets = bench_press
}
criterion_main!(benches);
