//! Recruitment links: a participant arrives at `/join/{entry}` with a platform's ids in the URL —
//! Prolific's `PROLIFIC_PID`, `STUDY_ID` and `SESSION_ID`, or a generic `pid` — and is sent (303)
//! to their own page. One participant per platform and external id: a second visit resumes the
//! session. The entry key is derived from the experimenter token (so the token never appears in a
//! participant's URL) and creating participants through it is limited per client address.

use std::collections::{HashMap, VecDeque};
use std::net::IpAddr;
use std::time::{Duration, Instant};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use super::{App, constant_time_eq, hex, lock};
use crate::api_error::{ApiError, ApiResult};
use crate::store::{ExternalIds, Kind};

/// The query of a recruitment link. Unknown parameters (a platform may add its own) are ignored.
#[derive(Deserialize, Debug, Clone, Default, PartialEq)]
#[allow(non_snake_case)]
pub struct JoinQuery {
    /// Prolific's participant id.
    pub PROLIFIC_PID: Option<String>,
    /// Prolific's study id.
    pub STUDY_ID: Option<String>,
    /// Prolific's session id.
    pub SESSION_ID: Option<String>,
    /// A generic platform's participant id.
    pub pid: Option<String>,
}

/// Participants created per client address in a sliding hour.
#[derive(Debug)]
pub(crate) struct Limiter {
    max: u32,
    window: Duration,
    hits: HashMap<IpAddr, VecDeque<Instant>>,
}

/// The most addresses the limiter remembers before it forgets those outside the window.
const MAX_TRACKED: usize = 100_000;

impl Limiter {
    pub(crate) fn new(max: u32) -> Self {
        Self {
            max,
            window: Duration::from_secs(3600),
            hits: HashMap::new(),
        }
    }

    /// Counts one creation by `ip` if it is within its limit. An IPv6 client counts by its /64
    /// (one host's share of a network), an IPv4-mapped address as IPv4. When the limiter already
    /// tracks [`MAX_TRACKED`] addresses inside the window, a new address is refused (the limit
    /// fails closed under a flood of addresses).
    fn allow(&mut self, ip: IpAddr, now: Instant) -> bool {
        let ip = limit_key(ip);
        let window = self.window;
        if self.hits.len() >= MAX_TRACKED && !self.hits.contains_key(&ip) {
            self.hits
                .retain(|_, q| q.back().is_some_and(|t| now.duration_since(*t) < window));
            if self.hits.len() >= MAX_TRACKED {
                return false;
            }
        }
        let q = self.hits.entry(ip).or_default();
        while q.front().is_some_and(|t| now.duration_since(*t) >= window) {
            q.pop_front();
        }
        if q.len() as u64 >= u64::from(self.max) {
            return false;
        }
        q.push_back(now);
        true
    }
}

/// The address a limit counts: IPv4 as it is (IPv4-mapped IPv6 too), IPv6 by its /64.
fn limit_key(ip: IpAddr) -> IpAddr {
    match ip.to_canonical() {
        IpAddr::V6(v6) => {
            let b = v6.octets();
            let mut p = [0u8; 16];
            p[..8].copy_from_slice(&b[..8]);
            IpAddr::V6(std::net::Ipv6Addr::from(p))
        }
        v4 => v4,
    }
}

fn valid_external(v: &str) -> bool {
    (1..=64).contains(&v.len())
        && v.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl App {
    /// The key of the study's recruitment link (`/join/{key}`): derived from the experimenter
    /// token, so the link can be published without it.
    pub fn entry_key(&self) -> String {
        let mut h = Sha256::new();
        h.update(self.token.as_bytes());
        h.update(b":entry:");
        hex(&h.finalize()[..12])
    }

    /// The recruitment link's path and query for Prolific (its `{{%…%}}` placeholders).
    pub fn prolific_link(&self) -> String {
        format!(
            "/join/{}?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}}&STUDY_ID={{{{%STUDY_ID%}}}}&SESSION_ID={{{{%SESSION_ID%}}}}",
            self.entry_key()
        )
    }

    /// A recruitment link's arrival from `client`: the path of the participant's page (created on
    /// the first visit, the same on every later one).
    ///
    /// 404 for a wrong entry key; 422 for no id or an id that is not 1–64 characters of
    /// `[A-Za-z0-9_-]` (naming the parameter); 429 when `client` has created its limit of
    /// participants in the last hour.
    pub fn join(&self, entry: &str, q: &JoinQuery, client: IpAddr) -> ApiResult<String> {
        if !constant_time_eq(entry.as_bytes(), self.entry_key().as_bytes()) {
            return Err(ApiError::new(404, "unknown study link"));
        }
        let (platform, external_id) = match (&q.PROLIFIC_PID, &q.pid) {
            (Some(p), _) => ("prolific", p.clone()),
            (None, Some(p)) => ("generic", p.clone()),
            (None, None) => {
                return Err(ApiError::new(
                    422,
                    "the link carries no participant id (PROLIFIC_PID or pid)",
                ));
            }
        };
        for (name, v) in [
            (
                if platform == "prolific" {
                    "PROLIFIC_PID"
                } else {
                    "pid"
                },
                Some(&external_id),
            ),
            ("STUDY_ID", q.STUDY_ID.as_ref()),
            ("SESSION_ID", q.SESSION_ID.as_ref()),
        ] {
            if let Some(v) = v
                && !valid_external(v)
            {
                return Err(ApiError::new(
                    422,
                    format!("parameter `{name}`: 1-64 characters of [A-Za-z0-9_-]"),
                ));
            }
        }
        let kind = self.cfg.online.join_experiment;
        let page = |id: &str| self.page_url(id, kind);
        let known = lock(&self.store)?.participant_by_external(platform, &external_id)?;
        if let Some(id) = known {
            // A Prolific participant resumes only in the session it started (Prolific sends the
            // same SESSION_ID when a participant returns): knowing someone's PROLIFIC_PID is not
            // enough to take over their session. A generic `pid` is the participant's only
            // credential (the docs say so: give unguessable ids).
            let stored = lock(&self.store)?
                .participant(&id)?
                .and_then(|r| r.external)
                .and_then(|x| x.session_id);
            if let Some(s) = stored
                && q.SESSION_ID.as_deref() != Some(s.as_str())
            {
                return Err(ApiError::new(
                    409,
                    "this participant id is taking part in another session",
                ));
            }
            return Ok(page(&id));
        }
        if kind == Kind::Watch {
            // A server without the experiment answers before counting the visit.
            self.watch()?;
        }
        if !lock(&self.joins)?.allow(client, Instant::now()) {
            return Err(ApiError::new(
                429,
                "too many new sessions from this address; try again later",
            ));
        }
        // The internal id is derived from the external one: the same person always gets the
        // same id, and the id carries nothing of the platform's.
        let mut h = Sha256::new();
        h.update(self.token.as_bytes());
        h.update(format!(":external:{platform}:{external_id}").as_bytes());
        let id = format!("x{}", hex(&h.finalize()[..10]));
        let external = ExternalIds {
            platform: platform.into(),
            external_id,
            study_id: q.STUDY_ID.clone(),
            session_id: q.SESSION_ID.clone(),
        };
        match self.create(&id, kind, None, Some(external)) {
            Ok(_) => Ok(page(&id)),
            // Two visits at once: the other one created it.
            Err(e) if e.status == 409 && lock(&self.store)?.participant(&id)?.is_some() => {
                Ok(page(&id))
            }
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limiter_counts_per_address_in_a_sliding_window() {
        let mut l = Limiter::new(2);
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        let t0 = Instant::now();
        assert!(l.allow(a, t0) && l.allow(a, t0));
        assert!(!l.allow(a, t0 + Duration::from_secs(10)));
        assert!(l.allow(b, t0));
        assert!(l.allow(a, t0 + Duration::from_secs(3601)));
        // IPv6 by /64; IPv4-mapped as IPv4.
        let mut l = Limiter::new(1);
        assert!(l.allow("2001:db8:1:2::1".parse().unwrap(), t0));
        assert!(!l.allow("2001:db8:1:2:ffff::9".parse().unwrap(), t0));
        assert!(l.allow("2001:db8:1:3::1".parse().unwrap(), t0));
        assert!(l.allow("10.0.0.9".parse().unwrap(), t0));
        assert!(!l.allow("::ffff:10.0.0.9".parse().unwrap(), t0));
    }
}
