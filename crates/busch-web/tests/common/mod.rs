//! Shared helpers of the busch-web tests: a server on a free loopback port over a temporary
//! database, a small HTTP client, and (in `cdp`) a minimal DevTools-protocol client for Chromium.

#![allow(dead_code, unreachable_pub)]

pub mod cdp;

use std::path::Path;
use std::time::Duration;

use busch_study::{ProtocolConfig, StudyConfig};
use busch_web::{App, ServerHandle, WebConfig};
use serde_json::Value;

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
