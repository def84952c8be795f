//! The fuzz targets: each is a parser a user feeds a file to, called through its public entry
//! point exactly as a user would, plus what a user does next with an accepted file (a loaded
//! optimiser is asked for samples, a resumed trainer takes a step, a read dataset is validated).

use std::path::Path;

use crate::mutate::Format;

/// What a target did with one input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The file was accepted (and the follow-up calls succeeded).
    Accepted,
    /// The file was refused with a typed error (its message).
    Rejected(String),
}

impl Outcome {
    fn from_result<T, E: std::fmt::Display>(r: std::result::Result<T, E>) -> Self {
        match r {
            Ok(_) => Outcome::Accepted,
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

/// A parser under test.
pub trait Target: Send + Sync {
    /// The target's name (also its corpus and findings folder).
    fn name(&self) -> &'static str;
    /// The crate that owns the parser.
    fn owner(&self) -> &'static str;
    /// The file format (selects the structure-aware mutations and the reproducer's extension).
    fn format(&self) -> Format;
    /// A stable number for seed derivation (distinct per target).
    fn id(&self) -> u64;
    /// Feeds `input` (mutated from the corpus file `seed_name`) to the parser; `scratch` is a
    /// private folder for inputs that must be files.
    fn run(&self, seed_name: &str, input: &[u8], scratch: &Path) -> Outcome;
}

/// The file extension of a format's reproducers.
pub fn extension(f: Format) -> &'static str {
    match f {
        Format::Json => "json",
        Format::Xml => "urdf",
        Format::Hdf5 => "hdf5",
        Format::Safetensors => "safetensors",
    }
}

fn write_scratch(scratch: &Path, ext: &str, input: &[u8]) -> std::io::Result<std::path::PathBuf> {
    let p = scratch.join(format!("input.{ext}"));
    std::fs::write(&p, input)?;
    Ok(p)
}

/// Every target, in a fixed order.
pub fn all() -> Vec<Box<dyn Target>> {
    vec![
        Box::new(Urdf),
        Box::new(RobomimicHdf5),
        Box::new(GlmmStudyConfig),
        Box::new(BuschStudyConfig),
        Box::new(ModelConfigs),
        Box::new(Checkpoint::default()),
        Box::new(PibbState),
        Box::new(Replays),
        Box::new(WatchDesign),
    ]
}

/// `legible_replay::read_replays` (a study's `replays.safetensors`), then every frame's accessors.
#[derive(Debug)]
pub struct Replays;

impl Target for Replays {
    fn name(&self) -> &'static str {
        "replays"
    }
    fn owner(&self) -> &'static str {
        "legible-replay"
    }
    fn format(&self) -> Format {
        Format::Safetensors
    }
    fn id(&self) -> u64 {
        8
    }
    fn run(&self, _seed: &str, input: &[u8], scratch: &Path) -> Outcome {
        let p = match write_scratch(scratch, "safetensors", input) {
            Ok(p) => p,
            Err(e) => return Outcome::Rejected(e.to_string()),
        };
        Outcome::from_result(legible_replay::read_replays(&p).map(|r| {
            for a in &r.algorithms {
                for rollout in &a.rollouts {
                    for k in 0..rollout.len() {
                        let _ = (
                            rollout.q(k),
                            rollout.finger(k),
                            rollout.cube(k, r.n_cubes - 1),
                        );
                    }
                }
            }
        }))
    }
}

/// watch-predict's `Design` (the watch-and-predict experiment's design) through serde_json, then
/// `validate`.
#[derive(Debug)]
pub struct WatchDesign;

impl Target for WatchDesign {
    fn name(&self) -> &'static str {
        "watch_design"
    }
    fn owner(&self) -> &'static str {
        "watch-predict"
    }
    fn format(&self) -> Format {
        Format::Json
    }
    fn id(&self) -> u64 {
        9
    }
    fn run(&self, _seed: &str, input: &[u8], _scratch: &Path) -> Outcome {
        match serde_json::from_slice::<watch_predict::Design>(input) {
            Ok(d) => Outcome::from_result(d.validate()),
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

/// `glmm_sim::RobotDescription::from_urdf_str` (default options), then the kinematic tree.
#[derive(Debug)]
pub struct Urdf;

impl Target for Urdf {
    fn name(&self) -> &'static str {
        "urdf"
    }
    fn owner(&self) -> &'static str {
        "glmm-sim"
    }
    fn format(&self) -> Format {
        Format::Xml
    }
    fn id(&self) -> u64 {
        1
    }
    fn run(&self, _seed: &str, input: &[u8], _scratch: &Path) -> Outcome {
        // from_file reads with read_to_string: non-UTF-8 is an I/O error there.
        let Ok(text) = std::str::from_utf8(input) else {
            return Outcome::Rejected("not UTF-8".into());
        };
        let opts = glmm_sim::UrdfLoadOptions::default();
        match glmm_sim::RobotDescription::from_urdf_str(text, &opts) {
            Ok(r) => {
                let _ = r.tree();
                Outcome::Accepted
            }
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

/// `robomimic::Dataset::read` on the bytes written to a file, then `validate` and each demo's
/// Eq. 8 episode.
#[derive(Debug)]
pub struct RobomimicHdf5;

impl Target for RobomimicHdf5 {
    fn name(&self) -> &'static str {
        "robomimic_hdf5"
    }
    fn owner(&self) -> &'static str {
        "robomimic"
    }
    fn format(&self) -> Format {
        Format::Hdf5
    }
    fn id(&self) -> u64 {
        2
    }
    fn run(&self, _seed: &str, input: &[u8], scratch: &Path) -> Outcome {
        let path = match write_scratch(scratch, "hdf5", input) {
            Ok(p) => p,
            Err(e) => return Outcome::Rejected(format!("scratch write: {e}")),
        };
        match robomimic::Dataset::read(&path) {
            Ok(ds) => {
                for d in &ds.demos {
                    let _ = d.eq8_episode();
                }
                Outcome::from_result(ds.validate())
            }
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

/// `glmm_study::StudyConfig` through serde_json, then `validate`.
#[derive(Debug)]
pub struct GlmmStudyConfig;

impl Target for GlmmStudyConfig {
    fn name(&self) -> &'static str {
        "glmm_study_config"
    }
    fn owner(&self) -> &'static str {
        "glmm-study"
    }
    fn format(&self) -> Format {
        Format::Json
    }
    fn id(&self) -> u64 {
        3
    }
    fn run(&self, _seed: &str, input: &[u8], _scratch: &Path) -> Outcome {
        match serde_json::from_slice::<glmm_study::StudyConfig>(input) {
            Ok(c) => Outcome::from_result(c.validate()),
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

/// `busch_study::StudyConfig` through serde_json, then `validate`.
#[derive(Debug)]
pub struct BuschStudyConfig;

impl Target for BuschStudyConfig {
    fn name(&self) -> &'static str {
        "busch_study_config"
    }
    fn owner(&self) -> &'static str {
        "busch-study"
    }
    fn format(&self) -> Format {
        Format::Json
    }
    fn id(&self) -> u64 {
        4
    }
    fn run(&self, _seed: &str, input: &[u8], _scratch: &Path) -> Outcome {
        match serde_json::from_slice::<busch_study::StudyConfig>(input) {
            Ok(c) => Outcome::from_result(c.validate()),
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

/// glmm-models' serde configurations (and pibb's), each through serde_json and its `validate`.
/// The corpus file's name says which type it is (`vae_config.json`, `glmm_config.json`, ...).
#[derive(Debug)]
pub struct ModelConfigs;

fn parse_validate<T: serde::de::DeserializeOwned, E: std::fmt::Display>(
    input: &[u8],
    validate: impl FnOnce(&T) -> std::result::Result<(), E>,
) -> Outcome {
    match serde_json::from_slice::<T>(input) {
        Ok(c) => Outcome::from_result(validate(&c)),
        Err(e) => Outcome::Rejected(e.to_string()),
    }
}

impl Target for ModelConfigs {
    fn name(&self) -> &'static str {
        "model_configs"
    }
    fn owner(&self) -> &'static str {
        "glmm-models"
    }
    fn format(&self) -> Format {
        Format::Json
    }
    fn id(&self) -> u64 {
        5
    }
    fn run(&self, seed: &str, input: &[u8], _scratch: &Path) -> Outcome {
        use glmm_models as m;
        let kind = seed.split('.').next().unwrap_or(seed);
        match kind {
            "vae_config" => parse_validate(input, m::VaeConfig::validate),
            "train_config" => parse_validate(input, m::TrainConfig::validate),
            "classifier_config" => parse_validate(input, m::ClassifierConfig::validate),
            "adam_config" => parse_validate(input, m::AdamConfig::validate),
            "gmm_prior_config" => parse_validate(input, m::GmmPriorConfig::validate),
            "window_config" => parse_validate(input, m::WindowConfig::validate),
            "obs_normaliser" => parse_validate(input, m::ObsNormaliser::validate),
            "glmm_config" => parse_validate(input, |c: &m::GlmmConfig| c.validate(10)),
            "vae_policy_config" => {
                parse_validate(input, |_: &m::VaePolicyConfig| Ok::<(), m::Error>(()))
            }
            "pibb_config" => parse_validate(input, pibb::PiBBConfig::validate),
            other => Outcome::Rejected(format!("no config type for corpus file {other}")),
        }
    }
}

/// A tiny VAE + classifier training set and configs: the corpus checkpoints are written from it,
/// and the target resumes against it.
pub mod checkpoint_fixture {
    use glmm_models::{
        ClassifierConfig, Demo, GmmPriorConfig, ObsLayout, TrainConfig, TrainingSet, VaeConfig,
        WindowConfig,
    };

    /// The observation layout (3-d).
    pub fn layout() -> ObsLayout {
        ObsLayout::new([("pos", 2), ("vel", 1)])
            .unwrap_or_else(|e| unreachable!("fixed layout is valid: {e}"))
    }

    /// The window config (T_p = 2, 2-d actions, 2 goals).
    pub fn windows() -> WindowConfig {
        WindowConfig {
            horizon: 2,
            action_dim: 2,
            n_goals: 2,
            ..Default::default()
        }
    }

    /// Four 5-step demos with deterministic values.
    pub fn set() -> TrainingSet {
        let demos: Vec<Demo> = (0..4)
            .map(|i| Demo {
                obs: (0..15)
                    .map(|k| ((i * 15 + k) as f64 * 0.37).sin())
                    .collect(),
                actions: (0..10)
                    .map(|k| ((i * 10 + k) as f64 * 0.11).cos() * 0.5)
                    .collect(),
                target: i % 2,
            })
            .collect();
        TrainingSet::from_demos(&demos, &layout(), &windows())
            .unwrap_or_else(|e| unreachable!("fixed demos are valid: {e}"))
    }

    /// The VAE config (hidden widths 4).
    pub fn vae() -> VaeConfig {
        VaeConfig {
            obs_dim: 3,
            action_dim: 2,
            horizon: 2,
            goal_dim: 0,
            latent_dim: 2,
            encoder_hidden: vec![4],
            decoder_hidden: vec![4],
            prior: GmmPriorConfig {
                n_modes: 2,
                hidden: vec![4],
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// The classifier config (hidden width 4).
    pub fn classifier() -> ClassifierConfig {
        ClassifierConfig {
            obs_dim: 3,
            action_dim: 2,
            horizon: 2,
            n_goals: 2,
            hidden: vec![4],
        }
    }

    /// The training config (batch 4, 2 steps per epoch).
    pub fn train() -> TrainConfig {
        TrainConfig {
            batch_size: 4,
            steps_per_epoch: 2,
            n_epochs: 4,
            seed: 5,
            ..Default::default()
        }
    }
}

/// safetensors checkpoints: `glmm_models::load_trained` (inference) and `Trainer::resume`
/// (resumption, against the fixture's configs and training set) followed by one training step.
/// Corpus files named `vae*` are loaded as a VAE, `classifier*` as a legibility classifier.
pub struct Checkpoint {
    set: glmm_models::TrainingSet,
}

impl std::fmt::Debug for Checkpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checkpoint").finish_non_exhaustive()
    }
}

impl Default for Checkpoint {
    fn default() -> Self {
        Self {
            set: checkpoint_fixture::set(),
        }
    }
}

impl Checkpoint {
    fn load<M: glmm_models::TrainableModel>(&self, path: &Path, cfg: M::Config) -> Outcome {
        use checkpoint_fixture as fx;
        if let Err(e) = glmm_models::load_trained::<M>(path) {
            return Outcome::Rejected(e.to_string());
        }
        match glmm_models::Trainer::<M>::resume(path, cfg, fx::train(), &self.set) {
            Ok(mut t) => Outcome::from_result(t.train_step(&self.set)),
            Err(e) => Outcome::Rejected(e.to_string()),
        }
    }
}

impl Target for Checkpoint {
    fn name(&self) -> &'static str {
        "checkpoint"
    }
    fn owner(&self) -> &'static str {
        "glmm-models"
    }
    fn format(&self) -> Format {
        Format::Safetensors
    }
    fn id(&self) -> u64 {
        6
    }
    fn run(&self, seed: &str, input: &[u8], scratch: &Path) -> Outcome {
        let path = match write_scratch(scratch, "safetensors", input) {
            Ok(p) => p,
            Err(e) => return Outcome::Rejected(format!("scratch write: {e}")),
        };
        if seed.starts_with("classifier") {
            self.load::<glmm_models::LegibilityClassifier>(&path, checkpoint_fixture::classifier())
        } else {
            self.load::<glmm_models::Vae>(&path, checkpoint_fixture::vae())
        }
    }
}

/// `pibb::PiBB::load_json` (from a file) / `from_json` (alternating by input length), then one
/// ask/tell round and `to_json`: the crate promises every deserialised optimiser is usable.
#[derive(Debug)]
pub struct PibbState;

impl Target for PibbState {
    fn name(&self) -> &'static str {
        "pibb_state"
    }
    fn owner(&self) -> &'static str {
        "pibb"
    }
    fn format(&self) -> Format {
        Format::Json
    }
    fn id(&self) -> u64 {
        7
    }
    fn run(&self, _seed: &str, input: &[u8], scratch: &Path) -> Outcome {
        let loaded = if input.len().is_multiple_of(2) {
            match write_scratch(scratch, "json", input) {
                Ok(p) => pibb::PiBB::load_json(&p).map_err(|e| e.to_string()),
                Err(e) => return Outcome::Rejected(format!("scratch write: {e}")),
            }
        } else {
            match std::str::from_utf8(input) {
                Ok(s) => pibb::PiBB::from_json(s).map_err(|e| e.to_string()),
                Err(e) => Err(e.to_string()),
            }
        };
        let mut opt = match loaded {
            Ok(o) => o,
            Err(e) => return Outcome::Rejected(e),
        };
        let samples = opt.ask();
        let costs: Vec<f64> = (0..samples.len()).map(|k| k as f64).collect();
        let told = opt.tell(&costs);
        let _ = opt.to_json();
        Outcome::from_result(told)
    }
}
