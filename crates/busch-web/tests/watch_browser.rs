//! The watch-and-predict page in a real browser (Debian's Chromium, headless, over the DevTools
//! protocol), on the committed stimulus fixture (watch-predict's `tests/fixtures/seed0_trimmed`):
//!
//! * a participant arriving through a Prolific-style link completes consent and every trial with
//!   scripted press delays: the stored press time equals the scripted delay within 20 ms, the
//!   replay stops at the press, a reload mid-replay shows the trial again (recorded as a second
//!   showing), a reload after an early press resumes at the next trial, the order and balance are
//!   the stored design's; the end shows the completion code and redirects to the configured URL;
//!   the same `PROLIFIC_PID` again resumes the finished session instead of starting a new one;
//! * the simulated Dragan-posterior observer driving the page gives the offline per-rollout scores
//!   (watch-predict's `simulate_session` on the same participant), within the frame quantisation;
//! * a failed catch trial leads to the screen-out redirect; a hostile id is shown as text.
//!
//! Without Chromium the tests fail with the reason.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use busch_web::{ServerHandle, WatchConfig, WebConfig};
use common::cdp::Browser;
use common::{Client, config, short_protocol, start};
use watch_predict::{Design, StimulusSet, dragan_posterior_observer, observer_answer};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../watch-predict/tests/fixtures/seed0_trimmed")
}

fn watch_config(dir: &Path, design: Design) -> WebConfig {
    WebConfig {
        watch: Some(WatchConfig {
            stimuli: fixture(),
            design,
            analysis: Default::default(),
        }),
        ..config(dir, short_protocol())
    }
}

/// 2 trials per algorithm and cube (12) and 2 catch trials.
fn small() -> Design {
    Design {
        trials_per_cell: 2,
        catch_trials: 2,
        fixation_ms: 300,
        ..Default::default()
    }
}

/// The participant's session as stored.
fn session(server: &ServerHandle, id: &str) -> watch_predict::WatchSession {
    server
        .app()
        .with_store(|s| s.participant(id)?.expect("stored").watch_state())
        .unwrap()
}

fn only_participant(server: &ServerHandle) -> String {
    let rows = server.app().with_store(|s| s.participants()).unwrap();
    assert_eq!(rows.len(), 1);
    rows[0].id.clone()
}

fn center(b: &mut Browser, id: &str) -> anyhow::Result<(f64, f64)> {
    let r = b.eval(&format!(
        "(() => {{ const r = document.getElementById('{id}').getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; }})()"
    ))?;
    Ok((r[0].as_f64().unwrap(), r[1].as_f64().unwrap()))
}

fn consent(b: &mut Browser) -> anyhow::Result<()> {
    b.wait_for(
        "!!(window.legible && legible.state === 'consent')",
        Duration::from_secs(30),
    )?;
    let (x, y) = center(b, "agree")?;
    b.click(x, y)?;
    let (x, y) = center(b, "start")?;
    b.click(x, y)?;
    Ok(())
}

fn key_of(cube: usize) -> char {
    if cube == 0 { 'j' } else { 'f' }
}

fn wait_reply(b: &mut Browser, t: usize) -> anyhow::Result<()> {
    b.wait_for(
        &format!("!!(legible.lastReply && legible.lastReply.json && legible.lastReply.json.record && legible.lastReply.json.record.trial === {t})"),
        Duration::from_secs(20),
    )
}

#[test]
fn a_recruited_participant_predicts_at_scripted_delays_and_is_sent_to_the_completion_url()
-> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let done_url = "http://127.0.0.1:9/complete?cc=C0DE42";
    let design = Design {
        completion_code: Some("C0DE42".into()),
        completion_url: Some(done_url.into()),
        ..small()
    };
    let n = design.n_trials();
    let server = start(watch_config(dir.path(), design));
    let c = Client::new(&server);
    let (s, links) = c.exp_get("/api/exp/links");
    assert_eq!(s, 200, "{links}");
    let pid = "5f1a2b3c4d5e6f708192a3b4";
    let link = links["prolific"]
        .as_str()
        .unwrap()
        .replace("{{%PROLIFIC_PID%}}", pid)
        .replace("{{%STUDY_ID%}}", "study01")
        .replace("{{%SESSION_ID%}}", "sess01");
    let mut b = Browser::launch(&format!("{}{link}", c.base))?;
    consent(&mut b)?;
    let id = only_participant(&server);
    let row = server.app().with_store(|s| s.participant(&id))?.unwrap();
    let ext = row.external.expect("external ids stored");
    assert_eq!(
        (ext.platform.as_str(), ext.external_id.as_str()),
        ("prolific", pid)
    );
    assert_eq!(ext.study_id.as_deref(), Some("study01"));
    assert_eq!(ext.session_id.as_deref(), Some("sess01"));
    let plan = session(&server, &id).plan;
    assert_eq!(plan.len(), n);
    let set = StimulusSet::load(&fixture())?;
    let mut errors_ms = Vec::new();
    let mut frame_ms: Vec<f64> = Vec::new();
    let mut lag_frames: Vec<f64> = Vec::new();
    let mut t = 0;
    let mut reloaded = false;
    while t < n {
        // Trial t in motion (after a reload too): its onset has been taken, no press yet.
        b.wait_for(
            &format!("!!(window.legible && legible.trial === {t} && legible.state === 'motion' && legible.onset !== null)"),
            Duration::from_secs(30),
        )?;
        let onset_epoch = b.eval("legible.onsetEpoch")?.as_f64().unwrap();
        let dt = b.eval("legible.dt")?.as_f64().unwrap();
        let answer = plan[t].answer;
        if t == 4 && !reloaded {
            reloaded = true;
            // A reload mid-replay, before any press: the same trial is shown again.
            std::thread::sleep(Duration::from_millis(400));
            b.eval("(window.__before_reload = true, location.reload(), true)")?;
            b.wait_for(
                "!window.__before_reload && !!(window.legible && legible.trial === 4 && legible.state === 'motion')",
                Duration::from_secs(30),
            )?;
            let shows = server.app().with_store(|s| s.showings(&id))?;
            assert_eq!(
                shows.iter().filter(|s| s.trial == 4).count(),
                2,
                "the replay is a second showing: {shows:?}"
            );
            continue; // its onset again
        }
        let delay_ms = 350.0 + 57.0 * (t % 7) as f64;
        b.key_at(key_of(answer), onset_epoch + delay_ms)?;
        if t == 7 {
            // Pressed early, reloaded before the rating: the press is stored, the reloaded page
            // asks for the missing rating first, then resumes at the next trial.
            b.wait_for("legible.state === 'rating'", Duration::from_secs(10))?;
            b.eval("(window.__before_reload = true, location.reload(), true)")?;
            b.wait_for(
                "!window.__before_reload && !!(window.legible && legible.state === 'rating')",
                Duration::from_secs(30),
            )?;
            b.key('4')?;
            b.wait_for(
                "!!(window.legible && legible.trial === 8)",
                Duration::from_secs(30),
            )?;
            let ratings = server.app().with_store(|s| s.ratings(&id))?;
            assert_eq!(ratings.last().map(|r| (r.0, r.1)), Some((7, 4)));
            let row = server
                .app()
                .with_store(|s| s.trial(&id, 7))?
                .expect("stored");
            assert!(((row.t_subject * 1000.0) - delay_ms).abs() < 20.0);
            t += 1;
            continue;
        }
        wait_reply(&mut b, t)?;
        // The replay stops at the press: the frame on screen then is never one after the time the
        // page handled the press, and no frame follows. The press's time stamp is the scheduled
        // one; a loaded machine can run the handler later (`legible.press.handlingMs` after the
        // stamp), and the frames drawn meanwhile are on screen before the page knows of the
        // press, so the bound is the handling time's frame (the press's own frame when the
        // handler runs at once). The display can also lag: an earlier frame is fine.
        let stopped = b.eval("legible.stoppedFrame")?.as_u64().unwrap() as f64;
        let handling_ms = b
            .eval("legible.press.handlingMs")?
            .as_f64()
            .unwrap()
            .max(0.0);
        let at_press = (delay_ms / 1000.0 / dt).floor();
        let at_handling = ((delay_ms + handling_ms) / 1000.0 / dt).floor();
        assert!(
            stopped <= at_handling + 1.0,
            "trial {t}: stopped at frame {stopped}, after frame {at_handling} when the press \
             was handled ({handling_ms:.1} ms after its stamp; the press's own frame {at_press})"
        );
        lag_frames.push(at_press - stopped);
        let frames = b.eval("legible.frames")?.as_u64();
        let ft = b.eval("legible.frameTimes.slice(1).map((t, i) => t - legible.frameTimes[i])")?;
        frame_ms.extend(ft.as_array().unwrap().iter().filter_map(|v| v.as_f64()));
        std::thread::sleep(Duration::from_millis(150));
        assert_eq!(
            b.eval("legible.frames")?.as_u64(),
            frames,
            "trial {t}: no frame after the press"
        );
        // The rating, 1-7, by key.
        b.wait_for("legible.state === 'rating'", Duration::from_secs(10))?;
        let rating = (1 + t % 7) as u8;
        b.key(char::from(b'0' + rating))?;
        b.wait_for(
            &format!("!!(legible.lastRating && legible.lastRating.trial === {t})"),
            Duration::from_secs(10),
        )?;
        let row = server
            .app()
            .with_store(|s| s.trial(&id, t))?
            .expect("stored");
        errors_ms.push(row.t_subject * 1000.0 - delay_ms);
        assert_eq!(row.pressed, answer, "trial {t}");
        assert_eq!(
            row.label,
            plan[t].stimulus.to_string(),
            "trial {t}: the stored order"
        );
        let ratings = server.app().with_store(|s| s.ratings(&id))?;
        assert_eq!(ratings.last().map(|r| (r.0, r.1)), Some((t, rating)));
        t += 1;
    }
    b.wait_for("legible.state === 'done'", Duration::from_secs(20))?;
    let text = b.eval("document.getElementById('message-text').textContent")?;
    assert!(
        text.as_str()
            .unwrap_or("")
            .contains("Your completion code: C0DE42"),
        "{text}"
    );
    assert_eq!(b.eval("legible.redirect")?.as_str(), Some(done_url));
    // The page goes on to the URL (nothing listens there: the browser shows its error page).
    b.wait_for(
        "!window.legible || location.href.startsWith('http://127.0.0.1:9/') || location.href.startsWith('chrome-error')",
        Duration::from_secs(10),
    )?;
    // Stored: every press within 20 ms of the scripted delay; balance as designed.
    let max_err = errors_ms.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    println!(
        "press-time error over {} trials: max {max_err:.2} ms; frame intervals {} samples; \
         the frame on screen at the press lagged the press's by {:?} frames",
        errors_ms.len(),
        frame_ms.len(),
        lag_frames
    );
    assert!(max_err < 20.0, "{errors_ms:?}");
    let s = session(&server, &id);
    assert_eq!(s.n_done(), n);
    let mut cells = std::collections::BTreeMap::new();
    for r in s.records.iter().filter(|r| !r.catch) {
        *cells
            .entry((r.stimulus.algorithm.clone(), r.answer))
            .or_insert(0) += 1;
        assert_eq!(set.get(&r.stimulus).unwrap().lifted, r.answer);
    }
    assert_eq!(cells.len(), 6);
    assert!(cells.values().all(|&k| k == 2), "{cells:?}");
    assert_eq!(s.records.iter().filter(|r| r.catch).count(), 2);
    // The same PROLIFIC_PID again resumes (the finished session), no new participant.
    let mut again = Browser::launch(&format!("{}{link}", c.base))?;
    again.wait_for(
        "!!(window.legible && legible.state === 'done')",
        Duration::from_secs(30),
    )?;
    assert_eq!(only_participant(&server), id);
    Ok(())
}

#[test]
fn the_dragan_observer_through_the_page_gives_the_offline_scores() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let design = Design {
        confidence: false,
        ..small()
    };
    let server = start(watch_config(dir.path(), design.clone()));
    let c = Client::new(&server);
    let set = StimulusSet::load(&fixture())?;
    let obs = dragan_posterior_observer(140.0, 0.05);
    // Two participants (seeds 0 and 1 of the design), both driven by the observer.
    for p in 0..2usize {
        let id = format!("sim{p}");
        let key = c.create(&id, "W");
        let mut b = Browser::launch(&format!("{}/w/{id}?key={key}", c.base))?;
        consent(&mut b)?;
        let plan = session(&server, &id).plan;
        for (t, planned) in plan.iter().enumerate() {
            let onset = b.eval("legible.waitOnset().then((o) => o.trial)")?;
            assert_eq!(onset.as_u64(), Some(t as u64));
            let onset_epoch = b.eval("legible.onsetEpoch")?.as_f64().unwrap();
            let a = observer_answer(&obs, &set, t, planned)?;
            b.key_at(key_of(a.choice), onset_epoch + a.t_press * 1000.0)?;
            wait_reply(&mut b, t)?;
        }
        b.wait_for("legible.state === 'done'", Duration::from_secs(20))?;
        let online = session(&server, &id);
        let offline = watch_predict::simulate_session(&design, &set, p as u64, &obs)?;
        assert_eq!(online.plan, offline.plan);
        for (on, off) in online.records.iter().zip(&offline.records) {
            assert_eq!(on.choice, off.choice, "trial {}", on.trial);
            // The page time-stamps the key event at the scripted moment; the press time is
            // measured from the rAF timestamp of the first frame, so the two agree to within the
            // timer resolution, far inside one frame (16.7 ms at 60 Hz).
            assert!(
                (on.t_press - off.t_press).abs() < 0.020,
                "trial {}: page {} s vs offline {} s",
                on.trial,
                on.t_press,
                off.t_press
            );
            assert!((on.score - off.score).abs() <= 0.020 / on.duration + 1e-12);
        }
    }
    // The export's per-rollout human scores equal the offline analysis of the offline sessions
    // within the same quantisation.
    let (s, v) = c.exp_post("/api/exp/export", r#"{"experiment":"W"}"#);
    assert_eq!(s, 200, "{v}");
    let exported: watch_predict::WatchSummary = serde_json::from_slice(&std::fs::read(
        dir.path()
            .join("export")
            .join(busch_web::WATCH_EXPORT_DIR)
            .join("summary.json"),
    )?)?;
    let offline: Vec<watch_predict::ParticipantTrials> = (0..2u64)
        .map(|p| {
            Ok(watch_predict::ParticipantTrials {
                participant: format!("sim{p}"),
                records: watch_predict::simulate_session(&design, &set, p, &obs)?.records,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let want = watch_predict::analyse(&offline, &set, &Default::default())?;
    assert_eq!(exported.rollouts.len(), want.rollouts.len());
    for (e, w) in exported.rollouts.iter().zip(&want.rollouts) {
        assert_eq!(e.id, w.id);
        assert!(
            (e.human_score - w.human_score).abs() < 0.02 / 2.0,
            "{}: page {} vs offline {}",
            e.id,
            e.human_score,
            w.human_score
        );
    }
    Ok(())
}

#[test]
fn a_failed_catch_trial_leads_to_the_screen_out_redirect_and_hostile_ids_stay_text()
-> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let out_url = "http://127.0.0.1:9/screened-out";
    let design = Design {
        confidence: false,
        screen_out_url: Some(out_url.into()),
        screen_out_after: 1,
        ..small()
    };
    let server = start(watch_config(dir.path(), design));
    let c = Client::new(&server);
    let key = c.create("w1", "W");
    // The Busch page sends a watch participant on to the watch page.
    let mut b = Browser::launch(&format!("{}/p/w1?key={key}", c.base))?;
    consent(&mut b)?;
    assert!(
        b.eval("location.pathname")?
            .as_str()
            .unwrap()
            .starts_with("/w/")
    );
    let plan = session(&server, "w1").plan;
    let first_catch = plan.iter().position(|p| p.catch).unwrap();
    for (t, planned) in plan.iter().enumerate().take(first_catch + 1) {
        b.eval("legible.waitOnset().then((o) => o.trial)")?;
        let onset_epoch = b.eval("legible.onsetEpoch")?.as_f64().unwrap();
        let choice = if planned.catch {
            1 - planned.answer
        } else {
            planned.answer
        };
        b.key_at(key_of(choice), onset_epoch + 300.0)?;
        wait_reply(&mut b, t)?;
    }
    b.wait_for("legible.state === 'done'", Duration::from_secs(20))?;
    assert_eq!(b.eval("legible.redirect")?.as_str(), Some(out_url));
    assert!(session(&server, "w1").n_done() == first_catch + 1);
    let (s, _) = c.get("/api/p/w1/trial", &[("x-participant-key", &key)]);
    assert_eq!(s, 410, "no trial after the screen-out");
    // A hostile id on the watch page: the server's refusal, as text.
    let hostile = "%3Cimg%20src%3Dx%20onerror%3D%22document.title%3D'pwned'%22%3E";
    let mut h = Browser::launch(&format!("{}/w/{hostile}?key=x", c.base))?;
    h.wait_for(
        "!!(window.legible && legible.state === 'error')",
        Duration::from_secs(30),
    )?;
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        h.eval("document.getElementById('message-text').textContent")?
            .as_str(),
        Some("unknown participant or wrong key")
    );
    assert_eq!(
        h.eval("document.querySelectorAll('img').length")?.as_u64(),
        Some(0)
    );
    assert_ne!(h.eval("document.title")?.as_str(), Some("pwned"));
    Ok(())
}
