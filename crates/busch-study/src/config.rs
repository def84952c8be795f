//! The study's configuration: the world and [`StudyConfig`] (the paper's design by default;
//! the experiments themselves are [`Experiment`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::policies::PolicyConfig;
use crate::population::PopulationConfig;
use crate::protocol::ProtocolConfig;
use crate::scene::ButtonWorld;

/// Which robot world the study runs in.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum WorldConfig {
    /// glmm-sim's button-press scene (Panda, red and yellow button a hand-width apart).
    ButtonScene(glmm_sim::ButtonSceneConfig),
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self::ButtonScene(glmm_sim::ButtonSceneConfig::default())
    }
}

impl WorldConfig {
    /// Checks the world's configuration (the error is the world crate's, naming the field).
    pub fn validate(&self) -> Result<()> {
        match self {
            WorldConfig::ButtonScene(c) => Ok(c.validate()?),
        }
    }

    /// Creates the world.
    pub fn build(&self) -> Result<Box<dyn ButtonWorld>> {
        match self {
            WorldConfig::ButtonScene(c) => Ok(Box::new(glmm_sim::ButtonScene::new(c.clone())?)),
        }
    }
}

/// Configuration of the study. [`Default`] is the paper's design.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    /// Master seed: observers, button orders and PI^BB samples derive from it.
    pub seed: u64,
    /// Experiments to run (C and D also run A and B).
    pub experiments: Vec<Experiment>,
    /// Observers in A and in B (paper: 9 each).
    pub observers_ab: usize,
    /// Observers per policy type in C (paper: 4).
    pub observers_c: usize,
    /// Observers in D (paper: 8, §5.1: 16 new subjects in all, 4 + 4 of them in C; 16 is run
    /// as an extra row of the robustness table, `observers_d = 16`).
    pub observers_d: usize,
    /// Random sequences of the 10 (type, button) pairs in D (paper: 4 → 40 trials).
    pub d_sequences: usize,
    /// Schedule, PI^BB, Eq. 1.
    pub protocol: ProtocolConfig,
    /// How observers differ.
    pub population: PopulationConfig,
    /// Policies.
    pub policy: PolicyConfig,
    /// The robot and buttons.
    pub world: WorldConfig,
    /// Worker threads (0: all available cores).
    pub threads: usize,
    /// Output directory for summary.json, trials.json and the figures (None: write nothing).
    pub out: Option<PathBuf>,
    /// Write figures (SVG + PNG) into `out`.
    pub figures: bool,
    /// No progress bar.
    pub quiet: bool,
}

impl Default for StudyConfig {
    fn default() -> Self {
        Self {
            seed: 2016,
            experiments: vec![Experiment::A, Experiment::B, Experiment::C, Experiment::D],
            observers_ab: 9,
            observers_c: 4,
            observers_d: 8,
            d_sequences: 4,
            protocol: ProtocolConfig::default(),
            population: PopulationConfig::default(),
            policy: PolicyConfig::default(),
            world: WorldConfig::default(),
            threads: 0,
            out: Some(PathBuf::from("results/pibb_button_press")),
            figures: true,
            quiet: false,
        }
    }
}

impl StudyConfig {
    /// `threads`, with 0 resolved to the number of available cores.
    pub fn resolved_threads(&self) -> usize {
        if self.threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            self.threads
        }
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.experiments.is_empty() {
            return Err(Error::config(
                "experiments",
                "[]",
                "name at least one of A, B, C, D",
            ));
        }
        let needs_ab = self.runs(Experiment::A) || self.runs(Experiment::B);
        if needs_ab && self.observers_ab == 0 {
            return Err(Error::config("observers_ab", 0, "must be >= 1"));
        }
        if self.runs(Experiment::C) && self.observers_c == 0 {
            return Err(Error::config("observers_c", 0, "must be >= 1"));
        }
        if self.runs(Experiment::D) && (self.observers_d == 0 || self.d_sequences == 0) {
            return Err(Error::config(
                "observers_d",
                format!(
                    "{} observers, {} sequences",
                    self.observers_d, self.d_sequences
                ),
                "both must be >= 1",
            ));
        }
        self.protocol.validate()?;
        self.population.validate()?;
        self.policy.validate()?;
        self.world.validate()
    }

    /// Whether experiment `e` runs (asked for, or needed by C or D).
    pub fn runs(&self, e: Experiment) -> bool {
        let asked = |x| self.experiments.contains(&x);
        match e {
            Experiment::A | Experiment::B => {
                asked(e) || asked(Experiment::C) || asked(Experiment::D)
            }
            _ => asked(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `StudyConfig::validate` did not look at `world`: a config file with a NaN button radius
    /// (or one wider than the separation) validated, and the study failed only once running.
    #[test]
    fn validate_checks_the_world_config() {
        StudyConfig::default().validate().unwrap();
        let world = |f: fn(&mut glmm_sim::ButtonSceneConfig)| {
            let mut c = glmm_sim::ButtonSceneConfig::default();
            f(&mut c);
            StudyConfig {
                world: WorldConfig::ButtonScene(c),
                ..Default::default()
            }
        };
        for (cfg, field) in [
            (world(|c| c.button_radius = f64::NAN), "button_radius"),
            (world(|c| c.button_separation = 0.01), "button_separation"),
        ] {
            match cfg.validate() {
                Err(Error::Sim(glmm_sim::Error::InvalidConfig { field: f, .. })) => {
                    assert_eq!(f, field)
                }
                other => panic!("expected the world's InvalidConfig for {field}, got {other:?}"),
            }
        }
    }
}
