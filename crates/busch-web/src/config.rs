//! The server's configuration: where it listens, the database, the study design.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use busch_study::{Experiment, StudyConfig};
use serde::{Deserialize, Serialize};
use watch_predict::Design;

use crate::error::{Error, Result};
use crate::store::Kind;

/// The watch-and-predict experiment a server runs beside the Busch study.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WatchConfig {
    /// A `glmm_two_blocks` output folder (or a sweep folder with `runs/*/`) whose recorded
    /// rollouts are the stimuli.
    pub stimuli: PathBuf,
    /// The design: algorithms, trials, catch trials, consent text, completion and screen-out.
    #[serde(default)]
    pub design: Design,
    /// The analysis of the export, fixed before any participant takes part.
    #[serde(default)]
    pub analysis: watch_predict::AnalysisConfig,
}

/// TLS served directly (rustls): a PEM certificate chain and its private key.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    /// The certificate chain (PEM), leaf first.
    pub cert: PathBuf,
    /// The private key (PEM: PKCS#8, PKCS#1 or SEC1).
    pub key: PathBuf,
}

/// Serving on a public address.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct OnlineConfig {
    /// The reverse proxy in front of the server: only a connection from this address may say
    /// who the client is (`X-Forwarded-For`'s last entry); from anyone else the header is
    /// ignored. `None` = no proxy: the connection's address is the client.
    pub trusted_proxy: Option<IpAddr>,
    /// Serve HTTPS directly with this certificate (`None` = plain HTTP, e.g. behind a proxy
    /// that terminates TLS).
    pub tls: Option<TlsConfig>,
    /// Participants a client address may create through the recruitment link per hour.
    pub max_sessions_per_client: u32,
    /// The experiment a recruitment link creates ("W", "A" or "B"; C and D need sources).
    pub join_experiment: Kind,
}

impl Default for OnlineConfig {
    fn default() -> Self {
        Self {
            trusted_proxy: None,
            tls: None,
            max_sessions_per_client: 5,
            join_experiment: Kind::Watch,
        }
    }
}

/// Settings of the browser experiment.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WebConfig {
    /// Address to listen on. Anything but loopback needs `token` (a lab network).
    pub addr: SocketAddr,
    /// The SQLite database (created if missing; WAL mode).
    pub db: PathBuf,
    /// The experimenter token (participants are created and exported with it). `None` =
    /// generate one at start-up from the OS's random source; required for a non-loopback `addr`.
    pub token: Option<String>,
    /// The study design: protocol (32 + 96 trials, K = 8), policies, world, master seed
    /// (the observer and output fields are not used).
    pub study: StudyConfig,
    /// Largest request body accepted (bytes).
    pub max_body_bytes: usize,
    /// Largest T_subject accepted (s): a later press is an absurd time (4xx).
    pub max_t_subject: f64,
    /// Threads that execute robot motions (each holds one world).
    pub robot_workers: usize,
    /// Folder of the experimenter's export (trials.json, summary.json, tables.txt, figures).
    pub export_dir: PathBuf,
    /// The watch-and-predict experiment, if the server runs one ("W" participants).
    pub watch: Option<WatchConfig>,
    /// Recruitment links, the reverse proxy, TLS.
    pub online: OnlineConfig,
}

impl Default for WebConfig {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            db: PathBuf::from("study.sqlite"),
            token: None,
            study: StudyConfig::default(),
            max_body_bytes: 16 * 1024,
            max_t_subject: 60.0,
            robot_workers: 2,
            export_dir: PathBuf::from("export"),
            watch: None,
            online: OnlineConfig::default(),
        }
    }
}

impl WebConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if !self.addr.ip().is_loopback() && self.token.is_none() {
            return Err(Error::config(
                "addr",
                self.addr,
                "binding a non-loopback address needs the experimenter token (`token`)",
            ));
        }
        if let Some(t) = &self.token
            && (t.len() < 16
                || !t
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_'))
        {
            return Err(Error::config(
                "token",
                format!("{} characters", t.len()),
                "must be >= 16 characters of [A-Za-z0-9_-]",
            ));
        }
        if !(self.max_t_subject.is_finite() && self.max_t_subject > 0.0) {
            return Err(Error::config(
                "max_t_subject",
                self.max_t_subject,
                "must be finite and > 0",
            ));
        }
        if !(256..=(1 << 20)).contains(&self.max_body_bytes) {
            return Err(Error::config(
                "max_body_bytes",
                self.max_body_bytes,
                "must lie in [256, 1 MiB]",
            ));
        }
        if !(1..=64).contains(&self.robot_workers) {
            return Err(Error::config(
                "robot_workers",
                self.robot_workers,
                "must lie in [1, 64]",
            ));
        }
        if !(1..=10_000).contains(&self.online.max_sessions_per_client) {
            return Err(Error::config(
                "online.max_sessions_per_client",
                self.online.max_sessions_per_client,
                "must lie in [1, 10000]",
            ));
        }
        if let Kind::Busch(Experiment::C | Experiment::D) = self.online.join_experiment {
            return Err(Error::config(
                "online.join_experiment",
                self.online.join_experiment,
                "a recruitment link creates W, A or B participants (C and D need sources)",
            ));
        }
        if let Some(w) = &self.watch {
            w.design.validate()?;
            w.analysis.validate()?;
        }
        self.study.protocol.validate()?;
        self.study.policy.validate()?;
        Ok(())
    }
}

/// A fresh experimenter token: 32 hex characters from `/dev/urandom` (not a seed: nothing
/// the study computes depends on it).
pub fn random_token() -> Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|source| Error::Io {
            what: "reading /dev/urandom for the experimenter token".into(),
            source,
        })?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_loopback_needs_a_token() {
        let c = WebConfig {
            addr: "0.0.0.0:8080".parse().unwrap(),
            ..Default::default()
        };
        assert!(matches!(
            c.validate(),
            Err(Error::InvalidConfig { field: "addr", .. })
        ));
        let c = WebConfig {
            token: Some("short".into()),
            ..Default::default()
        };
        assert!(matches!(
            c.validate(),
            Err(Error::InvalidConfig { field: "token", .. })
        ));
        let c = WebConfig {
            addr: "0.0.0.0:8080".parse().unwrap(),
            token: Some(random_token().unwrap()),
            ..Default::default()
        };
        c.validate().unwrap();
        WebConfig::default().validate().unwrap();
    }
}
