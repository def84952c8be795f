//! 20 simulated participants at once over HTTP: every trial stored exactly once, in order; the
//! round trip (press → stored → next trial ready, then fetched) measured.

mod common;

use std::time::Instant;

use common::{Client, config, short_protocol, start};

#[test]
fn twenty_concurrent_participants_lose_and_double_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol();
    let n = protocol.n_trials();
    let server = start(config(dir.path(), protocol));
    let c = Client::new(&server);
    let ids: Vec<String> = (0..20).map(|i| format!("c{i:02}")).collect();
    let keys: Vec<String> = ids
        .iter()
        .map(|id| {
            c.create(
                id,
                if id.ends_with(['0', '2', '4', '6', '8']) {
                    "A"
                } else {
                    "B"
                },
            )
        })
        .collect();
    let t0 = Instant::now();
    let round_trips: Vec<Vec<f64>> = std::thread::scope(|s| {
        let handles: Vec<_> = ids
            .iter()
            .zip(&keys)
            .map(|(id, key)| {
                let c = Client::new(&server);
                s.spawn(move || {
                    let h = [("x-participant-key", key.as_str())];
                    assert_eq!(c.post(&format!("/api/p/{id}/consent"), &h, "").0, 200);
                    let (st, mut view) = c.get(&format!("/api/p/{id}/trial"), &h);
                    assert_eq!(st, 200);
                    let mut rts = Vec::new();
                    for t in 0..n {
                        assert_eq!(view["trial"].as_u64(), Some(t as u64));
                        let button = common::answer(&view);
                        let body = format!(
                            r#"{{"trial":{t},"pressed":{button},"t_subject":{}}}"#,
                            0.4 + 0.001 * t as f64
                        );
                        let start = Instant::now();
                        let (st, reply) = c.post(&format!("/api/p/{id}/press"), &h, &body);
                        assert_eq!(st, 200, "{reply}");
                        // A resent press (a flaky network) changes nothing.
                        if t % 5 == 0 {
                            let (st, again) = c.post(&format!("/api/p/{id}/press"), &h, &body);
                            assert_eq!((st, &again["duplicate"]), (200, &serde_json::json!(true)));
                        }
                        if t + 1 < n {
                            let (st, v) = c.get(&format!("/api/p/{id}/trial"), &h);
                            assert_eq!(st, 200);
                            view = v;
                        }
                        rts.push(start.elapsed().as_secs_f64() * 1000.0);
                    }
                    rts
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let wall = t0.elapsed().as_secs_f64();
    for id in &ids {
        let rows = server.app().with_store(|s| s.trials(id)).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.trial).collect::<Vec<_>>(),
            (0..n).collect::<Vec<_>>(),
            "{id}"
        );
        let p = server
            .app()
            .with_store(|s| s.participant(id))
            .unwrap()
            .unwrap();
        assert_eq!(p.n_done, n);
    }
    let mut all: Vec<f64> = round_trips.into_iter().flatten().collect();
    all.sort_by(f64::total_cmp);
    let q = |p: f64| all[((all.len() - 1) as f64 * p).round() as usize];
    println!(
        "20 participants x {n} trials in {wall:.1} s: round trip (press -> stored -> next trial fetched) \
         median {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        q(0.5),
        q(0.99),
        q(1.0)
    );
    server.stop();
}

#[test]
fn single_participant_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut protocol = short_protocol();
    protocol.habituation_trials = 16;
    protocol.optimisation_trials = 48;
    let n = protocol.n_trials();
    let server = start(config(dir.path(), protocol));
    let c = Client::new(&server);
    let key = c.create("solo", "A");
    let h = [("x-participant-key", key.as_str())];
    c.post("/api/p/solo/consent", &h, "");
    let (_, mut view) = c.get("/api/p/solo/trial", &h);
    let mut rts = Vec::new();
    for t in 0..n {
        let button = common::answer(&view);
        let body = format!(r#"{{"trial":{t},"pressed":{button},"t_subject":0.5}}"#);
        let start = Instant::now();
        assert_eq!(c.post("/api/p/solo/press", &h, &body).0, 200);
        if t + 1 < n {
            view = c.get("/api/p/solo/trial", &h).1;
        }
        rts.push(start.elapsed().as_secs_f64() * 1000.0);
    }
    rts.sort_by(f64::total_cmp);
    let q = |p: f64| rts[((rts.len() - 1) as f64 * p).round() as usize];
    println!(
        "1 participant x {n} trials (DMP): round trip median {:.1} ms, p99 {:.1} ms",
        q(0.5),
        q(0.99)
    );
    server.stop();
}

/// Regression (the seed race): participants created at the same moment each get their own seed
/// index, 0, 1, 2, ... per experiment, as if created one after the other. Counting the
/// experiment's participants and inserting the new one used to take two separate locks, so two
/// creations could both count n and both get seed n.
#[test]
fn concurrent_creations_get_distinct_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), short_protocol()));
    let n = 8;
    let barrier = std::sync::Barrier::new(2 * n);
    std::thread::scope(|s| {
        for i in 0..2 * n {
            let (server, barrier) = (&server, &barrier);
            s.spawn(move || {
                let c = Client::new(server);
                let exp = if i % 2 == 0 { "A" } else { "B" };
                barrier.wait();
                let (st, v) = c.exp_post(
                    "/api/exp/participants",
                    &format!(r#"{{"id":"s{i:02}","experiment":"{exp}"}}"#),
                );
                assert_eq!(st, 200, "{v}");
            });
        }
    });
    let rows = server.app().with_store(|s| s.participants()).unwrap();
    assert_eq!(rows.len(), 2 * n);
    for exp in [busch_study::Experiment::A, busch_study::Experiment::B] {
        let mut seeds: Vec<u64> = rows
            .iter()
            .filter(|r| r.experiment == exp)
            .map(|r| r.seed)
            .collect();
        seeds.sort_unstable();
        assert_eq!(seeds, (0..n as u64).collect::<Vec<_>>(), "experiment {exp}");
    }
    server.stop();
}
