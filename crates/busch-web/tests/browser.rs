//! The participant page in a real browser (Debian's Chromium, headless, over the DevTools
//! protocol): consent, trials pressed at scripted delays after motion onset, T_subject as stored
//! equals the scripted delay within one frame (20 ms), PI^BB updates on schedule, and a
//! screenshot mid-motion shows the arm. Without Chromium the test fails with the reason.

mod common;

use std::time::{Duration, Instant};

use common::cdp::{Browser, decode_png};
use common::{Client, config, short_protocol, start};

#[test]
fn headless_participant_presses_at_scripted_delays() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let protocol = short_protocol();
    let k = protocol.pibb.n_samples;
    let hab = protocol.habituation_trials;
    let n = protocol.n_trials();
    let mut cfg = config(dir.path(), protocol);
    // θ units 4 × the default's (one θ sample moves the hand by twice the buttons' separation):
    // PI^BB's exploration then makes the robot miss both buttons in some trials, which the page
    // must show as such (the default units make a miss rare: about 1 trial in 100).
    cfg.study.policy.theta_unit_fraction = Some(2.0);
    let motion_s = cfg.study.policy.duration + cfg.study.policy.hold;
    let server = start(cfg);
    let c = Client::new(&server);
    let key = c.create("p1", "A");
    let mut b = Browser::launch(&format!("{}/p/p1?key={key}", c.base))?;
    b.wait_for(
        "!!(window.legible && legible.state === 'consent')",
        Duration::from_secs(30),
    )?;
    // The consent text gives the session's own length: its trials and an estimate of the time
    // (fixation 0.8 s + motion + feedback 0.7 s + 1 s per trial, whole minutes).
    let text = b.eval("document.getElementById('consent').textContent")?;
    let minutes = ((n as f64 * (0.8 + 0.7 + motion_s + 1.0)) / 60.0)
        .round()
        .max(1.0) as usize;
    let want = format!(
        "There are {n} short trials (about {minutes} minute{})",
        if minutes == 1 { "" } else { "s" }
    );
    assert!(
        text.as_str().unwrap_or("").contains(&want),
        "consent text {text} lacks `{want}`"
    );
    // Consent: tick the box and press Start with real mouse clicks.
    let pos = |b: &mut Browser, id: &str| -> anyhow::Result<(f64, f64)> {
        let r = b.eval(&format!(
            "(() => {{ const r = document.getElementById('{id}').getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; }})()"
        ))?;
        Ok((r[0].as_f64().unwrap(), r[1].as_f64().unwrap()))
    };
    let (x, y) = pos(&mut b, "agree")?;
    b.click(x, y)?;
    let (x, y) = pos(&mut b, "start")?;
    b.click(x, y)?;
    let mut errors_ms = Vec::new();
    let mut frame_ms: Vec<f64> = Vec::new();
    let mut handling_ms: Vec<f64> = Vec::new();
    let mut stored_t = Vec::new();
    let mut samples = [0usize; 2];
    let mut misses = 0;
    let t0 = Instant::now();
    for t in 0..n {
        let onset = b.eval("legible.waitOnset().then((o) => o.trial)")?;
        assert_eq!(onset.as_u64(), Some(t as u64));
        let hud = b.eval("document.getElementById('hud').textContent")?;
        assert!(
            hud.as_str()
                .unwrap_or("")
                .starts_with(&format!("Trial {} of {n}", t + 1)),
            "progress: {hud}"
        );
        if t == 6 {
            // The pause key during a trial: the pause starts after it.
            b.key('p')?;
        }
        // The page's clock and this process's wall clock are the machine's: the onset in epoch
        // ms is performance.timeOrigin + the first frame's timestamp.
        let onset_epoch = b.eval("legible.onsetEpoch")?.as_f64().unwrap();
        let delay_ms = 450.0 + 61.0 * (t % 9) as f64;
        // The robot's button, or None when it presses none (then any answer is an error; press red).
        let robot = b.eval("legible.robotButton")?.as_u64().map(|v| v as usize);
        let answer = robot.unwrap_or(0);
        let by_click = t == 3 || t == 11;
        if by_click {
            // A click on the coloured box instead of a key, at the scripted moment.
            let (x, y) = pos(&mut b, &format!("key{answer}"))?;
            b.click_at(x, y, onset_epoch + delay_ms)?;
        } else {
            b.key_at(if answer == 0 { 'j' } else { 'f' }, onset_epoch + delay_ms)?;
        }
        if t == 2 {
            // Mid-motion (the motion lasts 3.4 s): the arm's pixels differ from the background.
            let with_arm = b.screenshot()?;
            b.eval("legible.hideArm(true)")?;
            let without = b.screenshot()?;
            b.eval("legible.hideArm(false)")?;
            let (w, h, p1) = decode_png(&with_arm)?;
            let (_, _, p2) = decode_png(&without)?;
            let differ = p1
                .chunks(4)
                .zip(p2.chunks(4))
                .filter(|(a, b)| a.iter().zip(*b).any(|(x, y)| x.abs_diff(*y) > 24))
                .count();
            let frac = differ as f64 / (w * h) as f64;
            println!(
                "screenshot {w}x{h}: arm covers {:.1} % of the pixels",
                100.0 * frac
            );
            assert!(
                frac > 0.01,
                "the arm is visible mid-motion ({:.2} % differ)",
                100.0 * frac
            );
            if let Ok(out) = std::env::var("BUSCH_WEB_SCREENSHOT") {
                std::fs::write(out, &with_arm)?;
            }
        }
        b.wait_for(
            &format!("!!(legible.lastReply && legible.lastReply.json && legible.lastReply.json.record && legible.lastReply.json.record.trial === {t})"),
            Duration::from_secs(20),
        )?;
        let reply = b.eval("legible.lastReply.json")?;
        // Lit: the robot's button once it pressed it, nothing when it pressed none.
        assert_eq!(
            b.eval("legible.lit")?.as_u64(),
            robot.map(|r| r as u64),
            "trial {t}: lit == robot_pressed {robot:?}"
        );
        let feedback = b.eval("legible.feedback")?;
        if robot.is_none() {
            misses += 1;
            assert_eq!(
                feedback.as_str(),
                Some("The robot did not press a button"),
                "trial {t}: neutral feedback when the robot pressed none"
            );
        } else {
            let want = if reply["record"]["error"] == true {
                "✗"
            } else {
                "✓"
            };
            assert_eq!(feedback.as_str(), Some(want), "trial {t}");
        }
        handling_ms.push(
            b.eval("legible.press.handlingMs")?
                .as_f64()
                .unwrap_or(f64::NAN),
        );
        let ft = b.eval("legible.frameTimes.slice(1).map((t, i) => t - legible.frameTimes[i])")?;
        let ft: Vec<f64> = ft
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|v| v.as_f64())
            .collect();
        frame_ms.extend(ft.iter().copied());
        let rec = &reply["record"];
        assert_eq!(
            rec["pressed"].as_u64(),
            Some(answer as u64),
            "trial {t}: the button answered"
        );
        let row = server
            .app()
            .with_store(|s| s.trial("p1", t))?
            .expect("stored");
        assert_eq!(
            row.source,
            if by_click { "click" } else { "key" },
            "trial {t}"
        );
        let err = row.t_subject * 1000.0 - delay_ms;
        errors_ms.push(err);
        stored_t.push(row.t_subject);
        println!(
            "trial {t}: scripted {delay_ms} ms, stored {:.2} ms",
            row.t_subject * 1000.0
        );
        assert!(
            err.abs() <= 20.0,
            "trial {t}: stored {:.1} ms vs scripted {delay_ms} ms",
            row.t_subject * 1000.0
        );
        if t == 6 {
            b.wait_for("legible.state === 'paused'", Duration::from_secs(10))?;
            std::thread::sleep(Duration::from_millis(300));
            assert_eq!(
                b.eval("legible.state")?.as_str(),
                Some("paused"),
                "stays paused"
            );
            b.key('p')?;
        }
        if t == 4 {
            // A reload resumes at the next trial.
            b.call("Page.reload", serde_json::json!({}))?;
            b.wait_for(
                "!!(window.legible && legible.state !== 'loading')",
                Duration::from_secs(30),
            )?;
        }
        // PI^BB: each button's optimiser updates after every K of its samples.
        if t >= hab {
            samples[rec["button"].as_u64().unwrap() as usize] += 1;
        }
        let updates: Vec<u64> = reply["n_updates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(
            updates,
            vec![(samples[0] / k) as u64, (samples[1] / k) as u64],
            "trial {t}"
        );
    }
    assert_eq!(samples, [k, k]);
    // The neutral feedback was exercised (with these θ units trial 9's DMP misses both buttons).
    assert!(misses >= 1, "no trial in which the robot pressed no button");
    println!("trials in which the robot pressed no button: {misses}");
    b.wait_for("legible.state === 'done'", Duration::from_secs(20))?;
    let rows = server.app().with_store(|s| s.trials("p1"))?;
    assert_eq!(rows.len(), n);
    let mean = errors_ms.iter().sum::<f64>() / errors_ms.len() as f64;
    let sd = (errors_ms.iter().map(|e| (e - mean).powi(2)).sum::<f64>()
        / (errors_ms.len() - 1) as f64)
        .sqrt();
    let max = errors_ms.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    // Resolution: the smallest step between the stored press times' sub-millisecond parts.
    let mut frac_us: Vec<i64> = stored_t
        .iter()
        .map(|t| ((t * 1e6).round() as i64) % 1000)
        .collect();
    frac_us.sort_unstable();
    println!(
        "press time - scripted delay over {n} trials: mean {mean:.2} ms, sd {sd:.2} ms, max |.| {max:.2} ms; \
         sub-ms parts (us): {frac_us:?}; wall time {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    handling_ms.sort_by(f64::total_cmp);
    println!("key event time-stamp to handler (ms, sorted): {handling_ms:.1?}");
    frame_ms.sort_by(f64::total_cmp);
    if !frame_ms.is_empty() {
        let q = |p: f64| frame_ms[((frame_ms.len() - 1) as f64 * p).round() as usize];
        println!(
            "frame interval over {} frames: median {:.1} ms, p90 {:.1} ms, max {:.1} ms",
            frame_ms.len(),
            q(0.5),
            q(0.9),
            q(1.0)
        );
    }
    server.stop();
    Ok(())
}

/// A `SimulatedObserver` drives the page: its decision for each trial (computed in process by
/// the study's own `LearningSession`) becomes a key press at its T_subject after motion onset.
/// The stored trials and the PI^BB state equal the in-process run's up to the press-time
/// resolution of the page (performance.now() / event.timeStamp, 0.1 ms in Chromium): same
/// buttons, errors and θ, T_subject and costs within 1 ms; replaying the stored press times in
/// process gives the stored session (PI^BB state included) bit for bit; the PI^BB means differ
/// from the pure simulated run's (through the 0.1 ms time differences) by at most 0.05.
#[test]
fn simulated_observer_through_the_browser_equals_the_in_process_run() -> anyhow::Result<()> {
    use busch_study::{BuschStream, Group, seed};
    use busch_study::{
        Evaluator, LearningSession, ObserverParams, PolicyConfig, PolicyKind, Robot,
        SimulatedObserver, StudyConfig, WorldConfig,
    };
    let dir = tempfile::tempdir()?;
    let protocol = short_protocol();
    let n = protocol.n_trials();
    let server = start(config(dir.path(), protocol.clone()));
    let c = Client::new(&server);
    let key = c.create("sim", "A");
    // The in-process twin: the server's participant 0 of A has this seed.
    let mut robot = Robot::new(PolicyConfig::default(), WorldConfig::default().build()?)?;
    let theta0 = robot.theta0_pair(PolicyKind::Dmp);
    let sess_seed = seed(
        StudyConfig::default().seed,
        BuschStream::Session,
        Group::A,
        0,
    );
    let mut twin = LearningSession::new(
        PolicyKind::Dmp,
        &theta0,
        ObserverParams::default(),
        &protocol,
        sess_seed,
    )?;
    let obs_params = ObserverParams {
        seed: 3,
        ..Default::default()
    };
    let mut observer = SimulatedObserver::new(obs_params, &robot.buttons())?;
    let observer: &mut dyn Evaluator = &mut observer;

    let mut b = Browser::launch(&format!("{}/p/sim?key={key}", c.base))?;
    b.wait_for(
        "!!(window.legible && legible.state === 'consent')",
        Duration::from_secs(30),
    )?;
    b.eval(
        "document.getElementById('agree').click(); document.getElementById('start').click(); true",
    )?;
    let mut max_dt = 0.0f64;
    for t in 0..n {
        let plan = twin.next_trial().expect("a trial");
        let exec = robot.execute_plan(&plan)?;
        let expected = twin.tell(&exec, observer)?.clone();
        let onset = b.eval("legible.waitOnset().then((o) => o.trial)")?;
        assert_eq!(onset.as_u64(), Some(t as u64));
        let onset_epoch = b.eval("legible.onsetEpoch")?.as_f64().unwrap();
        b.key_at(
            if expected.pressed == 0 { 'j' } else { 'f' },
            onset_epoch + expected.t_subject * 1000.0,
        )?;
        b.wait_for(
            &format!("!!(legible.lastReply && legible.lastReply.json && legible.lastReply.json.record && legible.lastReply.json.record.trial === {t})"),
            Duration::from_secs(30),
        )?;
        let row = server
            .app()
            .with_store(|s| s.trial("sim", t))?
            .expect("stored");
        let got: busch_study::TrialRecord = serde_json::from_str(&row.record_json)?;
        assert_eq!(
            (
                got.button,
                got.phase,
                &got.label,
                got.pressed,
                got.error,
                got.t_robot,
                got.jerk
            ),
            (
                expected.button,
                expected.phase,
                &expected.label,
                expected.pressed,
                expected.error,
                expected.t_robot,
                expected.jerk
            ),
            "trial {t}"
        );
        let dt = (got.t_subject - expected.t_subject).abs();
        max_dt = max_dt.max(dt);
        assert!(
            dt <= 1e-3,
            "trial {t}: T_subject {} vs {}",
            got.t_subject,
            expected.t_subject
        );
        if let (Some(g), Some(e)) = (got.cost, expected.cost) {
            assert!(
                (g.total - e.total).abs() <= 1e-3,
                "trial {t}: cost {} vs {}",
                g.total,
                e.total
            );
        }
        assert_eq!(
            row.theta_json,
            serde_json::to_string(&match &plan.motion {
                busch_study::PlannedMotion::Policy { theta, .. } => theta.clone(),
                busch_study::PlannedMotion::Presented { .. } => Vec::new(),
            })?,
            "trial {t}: the same θ shown"
        );
    }
    let stored = server
        .app()
        .sessions(busch_study::Experiment::A)
        .unwrap()
        .remove(0)
        .1;
    assert_eq!(twin.n_updates(), [1, 1]);
    let mine = twin.into_session();
    let mut max_theta = 0.0f64;
    for bt in 0..2 {
        for (g, e) in stored.final_theta[bt].iter().zip(&mine.final_theta[bt]) {
            max_theta = max_theta.max((g - e).abs());
        }
    }
    println!(
        "simulated observer via the browser: max |dT_subject| {:.3} ms, max |d theta| after the update {max_theta:.2e}",
        max_dt * 1000.0
    );
    // Given the stored press times, the session is the in-process one bit for bit: replaying
    // them through the same LearningSession gives the stored session exactly.
    let mut replay = LearningSession::new(
        PolicyKind::Dmp,
        &theta0,
        ObserverParams::default(),
        &protocol,
        sess_seed,
    )?;
    for row in server.app().with_store(|s| s.trials("sim"))? {
        let plan = replay.next_trial().expect("a trial");
        let exec = robot.execute_plan(&plan)?;
        replay.tell(
            &exec,
            &mut busch_web::BrowserPress {
                trial: row.trial,
                pressed: row.pressed,
                t_subject: row.t_subject,
            },
        )?;
    }
    assert_eq!(replay.into_session(), stored);
    // The 0.1 ms press-time differences move the PI^BB means only a little.
    assert!(max_theta <= 0.05, "PI^BB means differ by {max_theta}");
    server.stop();
    Ok(())
}

/// The experimenter page behind the token: the participants' table, the live plot, and the
/// completion and error rates per block (a table beside the plot) equal to the API's, updated
/// live as presses arrive.
#[test]
fn experimenter_page_shows_progress() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    let key = c.create("e1", "B");
    let h = [("x-participant-key", key.as_str())];
    c.post("/api/p/e1/consent", &h, "");
    let press = |t: usize| {
        let (_, view) = c.get("/api/p/e1/trial", &h);
        // Trials 1 and 9 with the other button: errors in both blocks.
        let mut button = common::answer(&view);
        if t == 1 || t == 9 {
            button = 1 - button;
        }
        let body = format!(
            r#"{{"trial":{t},"pressed":{button},"t_subject":{}}}"#,
            1.5 - 0.05 * t as f64
        );
        assert_eq!(c.post("/api/p/e1/press", &h, &body).0, 200);
    };
    for t in 0..12 {
        press(t);
    }
    let mut b = Browser::launch(&format!("{}/experimenter?token={}", c.base, common::TOKEN))?;
    b.wait_for(
        "document.getElementById('rows').textContent.includes('e1') && document.getElementById('rows').textContent.includes('12 / 16')",
        Duration::from_secs(30),
    )?;
    b.wait_for(
        "document.querySelectorAll('#plot polyline').length === 1",
        Duration::from_secs(10),
    )?;
    // The per-block table shows the API's completion and error rates, one decimal.
    let expect_blocks = |b: &mut Browser| -> anyhow::Result<()> {
        let (_, list) = c.exp_get("/api/exp/participants");
        let e1 = &list[0];
        for (measure, field) in [
            ("completion", "completion_percent"),
            ("error", "error_percent"),
        ] {
            let want: Vec<String> = e1[field]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| format!("{:.1}", v.as_f64().unwrap()))
                .collect();
            assert!(!want.is_empty(), "{field}: {e1}");
            let js = format!(
                "JSON.stringify([...document.querySelectorAll('#blocks tr[data-id=\"e1\"][data-measure=\"{measure}\"] td.v')].map((td) => td.textContent).filter((t) => t !== '')) === {:?}",
                serde_json::to_string(&want)?
            );
            b.wait_for(&js, Duration::from_secs(10))?;
        }
        Ok(())
    };
    expect_blocks(&mut b)?;
    let (_, list) = c.exp_get("/api/exp/participants");
    assert_eq!(
        list[0]["error_percent"],
        serde_json::json!([12.5, 25.0]),
        "one error in each block"
    );
    // Live: one more press changes the second block's figures on the page.
    press(12);
    expect_blocks(&mut b)?;
    // Without the token the page shows the refusal and no participant.
    let mut b2 = Browser::launch(&format!("{}/experimenter", c.base))?;
    b2.wait_for(
        "document.getElementById('out').textContent.includes('token')",
        Duration::from_secs(30),
    )?;
    assert_eq!(
        b2.eval("document.getElementById('rows').textContent")?
            .as_str(),
        Some("")
    );
    server.stop();
    Ok(())
}

/// Text that looks like HTML never runs: a hostile id in a participant link, and hostile values
/// typed into the experimenter's form, are shown as text on both pages (no element is made from
/// them, no handler runs), and the server's answer to the link carries nothing of the request.
#[test]
fn hostile_ids_are_shown_as_text_on_both_pages() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    c.create("a1", "A");
    let hostile = "%3Cimg%20src%3Dx%20onerror%3D%22document.title%3D'pwned'%22%3E";
    let mut b = Browser::launch(&format!("{}/p/{hostile}?key=x", c.base))?;
    b.wait_for(
        "!!(window.legible && legible.state === 'error')",
        Duration::from_secs(30),
    )?;
    // The onerror handler would have run by now if an <img> had been made (src=x fails at once).
    std::thread::sleep(Duration::from_millis(300));
    let text = b.eval("document.getElementById('message-text').textContent")?;
    assert_eq!(
        text.as_str(),
        Some("unknown participant or wrong key"),
        "the server's message, as text"
    );
    assert_eq!(
        b.eval("document.querySelectorAll('#message-text img').length")?
            .as_u64(),
        Some(0)
    );
    assert_ne!(b.eval("document.title")?.as_str(), Some("pwned"));
    // The experimenter page: a source id and a participant id that are HTML come back in the
    // server's refusals (the source is named in it), shown as text.
    let mut e = Browser::launch(&format!("{}/experimenter?token={}", c.base, common::TOKEN))?;
    e.wait_for(
        "document.getElementById('rows').textContent.includes('a1')",
        Duration::from_secs(30),
    )?;
    let payload = "<img src=x onerror=\"document.title='pwned'\">";
    for (pid, exp, source) in [("c1", "C", payload), (payload, "A", "")] {
        let js = format!(
            "(() => {{ document.getElementById('created').textContent = ''; \
             document.getElementById('pid').value = {pid:?}; document.getElementById('exp').value = {exp:?}; \
             document.getElementById('source').value = {source:?}; \
             document.getElementById('create').requestSubmit(); return true; }})()"
        );
        e.eval(&js)?;
        e.wait_for(
            "document.getElementById('created').textContent.length > 0",
            Duration::from_secs(10),
        )?;
        std::thread::sleep(Duration::from_millis(300));
        let shown = e.eval("document.getElementById('created').textContent")?;
        let shown = shown.as_str().unwrap_or("");
        assert!(
            !shown.starts_with("Participant link"),
            "{pid:?}/{source:?}: refused, not created: {shown}"
        );
        assert_eq!(
            e.eval("document.querySelectorAll('#created img, #rows img').length")?
                .as_u64(),
            Some(0),
            "{pid:?}/{source:?}: no element made from the text ({shown})"
        );
        assert_ne!(e.eval("document.title")?.as_str(), Some("pwned"));
    }
    server.stop();
    Ok(())
}

/// A press is stored when it is made, not when the motion ends: pressed at 0.5 s, the page
/// reloaded at 1.5 s (the motion lasts 3.4 s), the press is kept and the page resumes at the next
/// trial. A reload before any press shows the trial again, and both showings are recorded; the
/// stored press carries the second showing's time, and the export lists every showing.
#[test]
fn a_press_survives_a_reload_and_every_showing_is_recorded() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let server = start(config(dir.path(), short_protocol()));
    let c = Client::new(&server);
    let key = c.create("r1", "A");
    assert_eq!(
        c.post(
            "/api/p/r1/consent",
            &[("x-participant-key", key.as_str())],
            ""
        )
        .0,
        200
    );
    let url = format!("{}/p/r1?key={key}", c.base);
    let mut b = Browser::launch(&url)?;
    let onset_of = |b: &mut Browser, trial: u64| -> anyhow::Result<f64> {
        b.wait_for("!!window.legible", Duration::from_secs(30))?;
        let onset = b.eval("legible.waitOnset().then((o) => o.trial)")?;
        assert_eq!(onset.as_u64(), Some(trial));
        Ok(b.eval("legible.onsetEpoch")?.as_f64().unwrap())
    };
    // Trial 0: the press at 0.5 s, the reload at 1.5 s, long before the motion ends.
    let onset = onset_of(&mut b, 0)?;
    let robot = b.eval("legible.robotButton")?.as_u64().unwrap_or(0);
    b.key_at(if robot == 0 { 'j' } else { 'f' }, onset + 500.0)?;
    let now_ms = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64()
            * 1000.0
    };
    std::thread::sleep(Duration::from_secs_f64(
        ((onset + 1500.0 - now_ms()) / 1000.0).max(0.0),
    ));
    assert_eq!(
        b.eval("legible.state")?.as_str(),
        Some("motion"),
        "the motion still plays at the reload"
    );
    b.call("Page.reload", serde_json::json!({}))?;
    // The page resumes at trial 1: trial 0's press was stored at the press.
    let onset1 = onset_of(&mut b, 1)?;
    let row0 = server
        .app()
        .with_store(|s| s.trial("r1", 0))?
        .expect("trial 0's press is stored");
    assert!(
        (row0.t_subject * 1000.0 - 500.0).abs() <= 20.0,
        "stored {} s, pressed at 0.5 s",
        row0.t_subject
    );
    assert_eq!(row0.pressed as u64, robot);
    // Trial 1: reloaded at 1 s with no press, so it is shown again; pressed in the replay.
    std::thread::sleep(Duration::from_secs_f64(
        ((onset1 + 1000.0 - now_ms()) / 1000.0).max(0.0),
    ));
    b.call("Page.reload", serde_json::json!({}))?;
    let onset1b = onset_of(&mut b, 1)?;
    let robot = b.eval("legible.robotButton")?.as_u64().unwrap_or(0);
    b.key_at(if robot == 0 { 'j' } else { 'f' }, onset1b + 700.0)?;
    b.wait_for(
        "!!(legible.lastReply && legible.lastReply.json && legible.lastReply.json.record && legible.lastReply.json.record.trial === 1)",
        Duration::from_secs(20),
    )?;
    let showings = server.app().with_store(|s| s.showings("r1"))?;
    let of = |t: usize| showings.iter().filter(|s| s.trial == t).collect::<Vec<_>>();
    assert_eq!(of(0).len(), 1, "trial 0 shown once: {showings:?}");
    assert_eq!(
        of(1).len(),
        2,
        "trial 1 shown twice (a replay): {showings:?}"
    );
    assert_eq!(
        of(1).iter().map(|s| s.showing).collect::<Vec<_>>(),
        vec![0, 1]
    );
    let row1 = server
        .app()
        .with_store(|s| s.trial("r1", 1))?
        .expect("trial 1 stored");
    assert_eq!(
        row1.served_ms,
        of(1)[1].served_ms,
        "the press carries the showing it was made in"
    );
    assert!((row1.t_subject * 1000.0 - 700.0).abs() <= 20.0);
    server.stop();
    Ok(())
}
