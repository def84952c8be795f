//! Shared helpers of the busch-web tests: a server on a free loopback port over a temporary
//! database, a small HTTP client, and (in `cdp`) a minimal DevTools-protocol client for Chromium.

#![allow(dead_code, unreachable_pub)]

pub mod cdp;

use std::path::Path;
use std::time::Duration;

use std::path::PathBuf;

use busch_study::{ProtocolConfig, StudyConfig};
use busch_web::{App, ServerHandle, WatchConfig, WebConfig};
use serde_json::Value;
use watch_predict::Design;

pub const TOKEN: &str = "test-experimenter-token-0123";

/// 8 habituation + 8 optimisation trials with K = 4: one PI^BB update of each button at the end
/// of the second block (buttons balanced per 2K = 8 trials).
pub fn short_protocol() -> ProtocolConfig {
    let mut p = ProtocolConfig {
        habituation_trials: 8,
        optimisation_trials: 8,
        ..Default::default()
    };
    p.pibb.n_samples = 4;
    p
}

pub fn config(dir: &Path, protocol: ProtocolConfig) -> WebConfig {
    WebConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        db: dir.join("study.sqlite"),
        token: Some(TOKEN.into()),
        export_dir: dir.join("export"),
        study: StudyConfig {
            protocol,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The watch-and-predict stimuli of the tests: watch-predict's trimmed seed-0 study output.
pub fn watch_fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../watch-predict/tests/fixtures/seed0_trimmed")
}

/// A small watch-and-predict design: 3 algorithms × 2 cubes × 2 trials + 2 catch trials = 14.
pub fn small_design() -> Design {
    Design {
        trials_per_cell: 2,
        catch_trials: 2,
        ..Default::default()
    }
}

/// [`config`] (the short Busch protocol) with a watch-and-predict experiment of `design` over
/// [`watch_fixture`] and the default analysis.
pub fn watch_config_with(dir: &Path, design: Design) -> WebConfig {
    WebConfig {
        watch: Some(WatchConfig {
            stimuli: watch_fixture(),
            design,
            analysis: Default::default(),
        }),
        ..config(dir, short_protocol())
    }
}

/// [`watch_config_with`] the [`small_design`].
pub fn watch_config(dir: &Path) -> WebConfig {
    watch_config_with(dir, small_design())
}

pub fn start(cfg: WebConfig) -> ServerHandle {
    let app = App::new(cfg, TOKEN.into()).expect("app");
    ServerHandle::start(app).expect("server")
}

pub struct Client {
    agent: ureq::Agent,
    pub base: String,
}

impl Client {
    pub fn new(server: &ServerHandle) -> Self {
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

    /// A client that does not follow redirects (a 303 is returned as it is), 20 s per request.
    pub fn no_redirects(server: &ServerHandle) -> Self {
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .max_redirects(0)
            .timeout_global(Some(Duration::from_secs(20)))
            .build()
            .into();
        Self {
            agent,
            base: format!("http://{}", server.addr()),
        }
    }

    /// A GET answered with its status, `Location` header (if any) and body text.
    pub fn get_location(
        &self,
        path: &str,
        headers: &[(&str, &str)],
    ) -> (u16, Option<String>, String) {
        let mut req = self.agent.get(format!("{}{path}", self.base));
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let mut r = req.call().expect("request");
        let location = r
            .headers()
            .get("location")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let text = r.body_mut().read_to_string().expect("body");
        (r.status().as_u16(), location, text)
    }

    fn finish(r: Result<ureq::http::Response<ureq::Body>, ureq::Error>) -> (u16, Value) {
        let mut r = r.expect("request");
        let status = r.status().as_u16();
        let text = r
            .body_mut()
            .with_config()
            .limit(64 << 20)
            .read_to_string()
            .expect("body");
        (
            status,
            serde_json::from_str(&text).unwrap_or(Value::String(text)),
        )
    }

    pub fn get(&self, path: &str, headers: &[(&str, &str)]) -> (u16, Value) {
        let mut req = self.agent.get(format!("{}{path}", self.base));
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        Self::finish(req.call())
    }

    pub fn post(&self, path: &str, headers: &[(&str, &str)], body: &str) -> (u16, Value) {
        let mut req = self
            .agent
            .post(format!("{}{path}", self.base))
            .header("content-type", "application/json");
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        Self::finish(req.send(body))
    }

    pub fn exp_get(&self, path: &str) -> (u16, Value) {
        let auth = format!("Bearer {TOKEN}");
        self.get(path, &[("authorization", &auth)])
    }

    pub fn exp_post(&self, path: &str, body: &str) -> (u16, Value) {
        let auth = format!("Bearer {TOKEN}");
        self.post(path, &[("authorization", &auth)], body)
    }

    /// Creates participant `id` in `experiment`; returns its key.
    pub fn create(&self, id: &str, experiment: &str) -> String {
        let (s, v) = self.exp_post(
            "/api/exp/participants",
            &format!(r#"{{"id":"{id}","experiment":"{experiment}"}}"#),
        );
        assert_eq!(s, 200, "{v}");
        v["key"].as_str().unwrap().to_string()
    }
}

/// The button a scripted participant presses for a trial view: the robot's, or red (0) when the
/// robot pressed none (`robot_pressed: null`, PI^BB's exploration can make it miss). Any press is
/// valid then; the study counts the trial as an error whichever button is pressed.
pub fn answer(view: &Value) -> u64 {
    match &view["robot_pressed"] {
        Value::Null => 0,
        v => v.as_u64().expect("robot_pressed: a button or null"),
    }
}
