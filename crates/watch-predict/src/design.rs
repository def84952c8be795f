//! The experimenter's design: which stimuli, how many trials, catch trials, what a participant
//! reads and where they go at the end. Stored with the experiment (the server's configuration)
//! and, through its hash, with every participant ([`crate::WatchSession::design_hash`]).

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// The design of a watch-and-predict experiment. [`Default`] is a 5-minute session: the paper's
/// three algorithms, 4 trials per algorithm and cube (24) and 4 catch trials.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Design {
    /// The algorithms shown (names as in `rollouts.json`), every one equally often.
    pub algorithms: Vec<String>,
    /// Trials per algorithm and cube: each participant sees `2 · len(algorithms) · this` test
    /// trials, half of them of each cube.
    pub trials_per_cell: usize,
    /// Catch trials per participant (an unambiguous motion: the rollout's last part, from the
    /// first frame within `catch_distance` of its cube), alternating the cubes.
    pub catch_trials: usize,
    /// A catch trial starts at the first frame whose TCP is this close to the lifted cube (m).
    pub catch_distance: f64,
    /// The master seed of the stimulus rotation and of every participant's order.
    pub seed: u64,
    /// Fixation between trials (ms).
    pub fixation_ms: u64,
    /// Ask for a confidence rating (1–7) after each press.
    pub confidence: bool,
    /// The consent text shown before the first trial (plain text; paragraphs split at blank lines).
    pub consent_text: String,
    /// Completion code shown at the end; `None` = none. (Prolific's completion URL already
    /// carries its code: `completion_url` is used as it is.)
    pub completion_code: Option<String>,
    /// Where a participant goes when the session is complete (e.g. Prolific's
    /// `https://app.prolific.com/submissions/complete?cc=CODE`); `None` = stay on the page.
    pub completion_url: Option<String>,
    /// Where a participant goes after `screen_out_after` failed catch trials; `None` = no
    /// screen-out (the failures are still recorded).
    pub screen_out_url: Option<String>,
    /// Failed catch trials that end the session with the screen-out redirect.
    pub screen_out_after: usize,
}

impl Default for Design {
    fn default() -> Self {
        Self {
            algorithms: vec!["VAE".into(), "G-VAE".into(), "GLMM".into()],
            trials_per_cell: 4,
            catch_trials: 4,
            catch_distance: 0.05,
            seed: 0,
            fixation_ms: 800,
            confidence: true,
            consent_text: DEFAULT_CONSENT.into(),
            completion_code: None,
            completion_url: None,
            screen_out_url: None,
            screen_out_after: 2,
        }
    }
}

/// The default consent and instructions.
pub const DEFAULT_CONSENT: &str = "In this study you watch a robot arm reach for one of two cubes, \
a green one on your left and a red one on your right. As soon as you can tell which cube the robot \
is going to pick up, press its key: F for green, J for red (or click the coloured box at the \
bottom). The motion stops at your press. Be as fast as you can, but try to be right.\n\n\
Your key presses and their times are stored under your participant id only. You may stop at any \
time; closing the page keeps your place.";

fn url_ok(u: &str) -> bool {
    (u.starts_with("https://") || u.starts_with("http://"))
        && u.len() <= 2048
        && !u
            .chars()
            .any(|c| c.is_control() || c.is_whitespace() || c == '"' || c == '<' || c == '>')
}

impl Design {
    /// Test trials per participant: `2 · len(algorithms) · trials_per_cell`.
    pub fn n_test_trials(&self) -> usize {
        2 * self.algorithms.len() * self.trials_per_cell
    }

    /// All trials per participant (test and catch).
    pub fn n_trials(&self) -> usize {
        self.n_test_trials() + self.catch_trials
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.algorithms.is_empty() || self.algorithms.len() > 16 {
            return Err(Error::design(
                "algorithms",
                self.algorithms.len(),
                "name 1 to 16 algorithms",
            ));
        }
        for (i, a) in self.algorithms.iter().enumerate() {
            if self.algorithms[..i].contains(a) {
                return Err(Error::design("algorithms", a, "named twice"));
            }
        }
        if !(1..=50).contains(&self.trials_per_cell) {
            return Err(Error::design(
                "trials_per_cell",
                self.trials_per_cell,
                "must lie in [1, 50]",
            ));
        }
        if self.catch_trials > 50 {
            return Err(Error::design(
                "catch_trials",
                self.catch_trials,
                "must lie in [0, 50]",
            ));
        }
        if !(self.catch_distance.is_finite()
            && self.catch_distance > 0.0
            && self.catch_distance < 0.5)
        {
            return Err(Error::design(
                "catch_distance",
                self.catch_distance,
                "must lie in (0, 0.5) m",
            ));
        }
        if self.fixation_ms > 10_000 {
            return Err(Error::design(
                "fixation_ms",
                self.fixation_ms,
                "must lie in [0, 10000]",
            ));
        }
        if self.consent_text.trim().is_empty() || self.consent_text.len() > 20_000 {
            return Err(Error::design(
                "consent_text",
                format!("{} bytes", self.consent_text.len()),
                "must be non-empty and at most 20000 bytes",
            ));
        }
        if let Some(c) = &self.completion_code
            && (c.is_empty()
                || c.len() > 64
                || !c
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_'))
        {
            return Err(Error::design(
                "completion_code",
                format!("{c:?}"),
                "1-64 characters of [A-Za-z0-9_-]",
            ));
        }
        for (field, u) in [
            ("completion_url", &self.completion_url),
            ("screen_out_url", &self.screen_out_url),
        ] {
            if let Some(u) = u
                && !url_ok(u)
            {
                return Err(Error::design(
                    field,
                    format!("{u:?}"),
                    "must be an http(s) URL without spaces or quotes",
                ));
            }
        }
        if self.screen_out_url.is_some()
            && !(1..=self.catch_trials.max(1)).contains(&self.screen_out_after)
        {
            return Err(Error::design(
                "screen_out_after",
                self.screen_out_after,
                "must lie in [1, catch_trials] when screen_out_url is set",
            ));
        }
        Ok(())
    }

    /// SHA-256 (hex) of the design's canonical JSON: stored with every participant, so a
    /// participant created under one design is never continued under another.
    pub fn hash(&self) -> String {
        let json = serde_json::to_vec(self).unwrap_or_default();
        let d = Sha256::digest(&json);
        d.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// About how long a session takes (min, at least 1): per trial the fixation, the mean motion
    /// length `motion_s`, 1.5 s for the press and rating.
    pub fn estimated_minutes(&self, motion_s: f64) -> u64 {
        let per = self.fixation_ms as f64 / 1000.0 + motion_s + 1.5;
        ((self.n_trials() as f64 * per / 60.0).round() as u64).max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_valid_and_bad_fields_are_named() {
        Design::default().validate().unwrap();
        assert_eq!(Design::default().n_trials(), 28);
        let cases: Vec<(Design, &str)> = vec![
            (
                Design {
                    algorithms: vec![],
                    ..Default::default()
                },
                "algorithms",
            ),
            (
                Design {
                    algorithms: vec!["A".into(), "A".into()],
                    ..Default::default()
                },
                "algorithms",
            ),
            (
                Design {
                    trials_per_cell: 0,
                    ..Default::default()
                },
                "trials_per_cell",
            ),
            (
                Design {
                    catch_distance: f64::NAN,
                    ..Default::default()
                },
                "catch_distance",
            ),
            (
                Design {
                    completion_code: Some("a b".into()),
                    ..Default::default()
                },
                "completion_code",
            ),
            (
                Design {
                    completion_url: Some("javascript:alert(1)".into()),
                    ..Default::default()
                },
                "completion_url",
            ),
            (
                Design {
                    screen_out_url: Some("https://x.org/\"><script>".into()),
                    ..Default::default()
                },
                "screen_out_url",
            ),
            (
                Design {
                    screen_out_url: Some("https://x.org/out".into()),
                    screen_out_after: 9,
                    ..Default::default()
                },
                "screen_out_after",
            ),
            (
                Design {
                    consent_text: " ".into(),
                    ..Default::default()
                },
                "consent_text",
            ),
        ];
        for (d, want) in cases {
            match d.validate() {
                Err(Error::Design { field, .. }) => assert_eq!(field, want),
                other => panic!("{want}: {other:?}"),
            }
        }
        let mut d = Design::default();
        let h = d.hash();
        d.seed = 1;
        assert_ne!(h, d.hash());
    }
}
