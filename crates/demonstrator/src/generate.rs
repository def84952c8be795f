//! Generating a demo set: [`make_demos`] / [`make_demos_report`] (balanced targets, one ChaCha8
//! stream per demo, retries), and [`to_dataset`] / [`env_args`] for the robomimic file.

use glmm_sim::{Cube, TwoBlockConfig, TwoBlockEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robomimic::{Dataset, Demo};
use serde::{Deserialize, Serialize};

use crate::config::{ApproachMode, DemonstratorConfig};
use crate::drive::demonstrate;
use crate::error::{Error, Result};
use crate::plan::DemoPlan;

/// A failed attempt, for the report.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FailedAttempt {
    /// Index of the demo being generated.
    pub demo_index: usize,
    /// The plan that failed.
    pub plan: DemoPlan,
    /// Why.
    pub reason: String,
}

/// Everything [`make_demos_report`] produced.
#[derive(Clone, Debug)]
pub struct MakeDemosReport {
    /// The successful demos, `demo_0 … demo_{n-1}`.
    pub demos: Vec<Demo>,
    /// Their plans.
    pub plans: Vec<DemoPlan>,
    /// Number of attempts made (≥ n).
    pub attempts: usize,
    /// The failed attempts.
    pub failures: Vec<FailedAttempt>,
}

impl MakeDemosReport {
    /// What `make_demos` prints first: the number of demos, the wall time `seconds` it took, the
    /// attempts and one line per failed attempt.
    pub fn text(&self, seconds: f64) -> String {
        let mut s = format!(
            "{} successful demos in {seconds:.2} s: {} attempts, {} failed and retried ({:.1} %)\n",
            self.demos.len(),
            self.attempts,
            self.failures.len(),
            100.0 * self.failure_rate()
        );
        for f in &self.failures {
            s.push_str(&format!(
                "  demo {} ({}): {}\n",
                f.demo_index,
                f.plan.mode.as_str(),
                f.reason
            ));
        }
        s
    }

    /// Failed attempts / attempts.
    pub fn failure_rate(&self) -> f64 {
        if self.attempts == 0 {
            0.0
        } else {
            self.failures.len() as f64 / self.attempts as f64
        }
    }
}

/// The random streams of a demo set: every RNG of `make_demos(n, seed)` is ChaCha8 seeded with
/// `seed` on one of these ChaCha streams, so a demo depends only on `(seed, i)`.
///
/// (ChaCha's own stream counter, not `study_kit::seeds::derive`: the demo sets predate the
/// workspace's derivation, and switching would change every demo. A study that wants a demo set
/// derives its `seed` with its own `Stream` enum.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemoStream {
    /// The shuffle of the balanced targets ([`balanced_targets`]): stream 0.
    Targets,
    /// Everything demo `i` draws (mode, plans of every attempt, noise): stream `i + 1`.
    Demo(usize),
}

impl DemoStream {
    /// The ChaCha stream number.
    pub fn id(self) -> u64 {
        match self {
            Self::Targets => 0,
            Self::Demo(i) => i as u64 + 1,
        }
    }

    /// `ChaCha8Rng::seed_from_u64(seed)` on this stream.
    pub fn rng(self, seed: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(self.id());
        rng
    }
}

/// Balanced targets for `n` demos over the first `n_cubes` cubes (demo `i` before the shuffle
/// targets cube `i % n_cubes`: ⌈n/2⌉ red and ⌊n/2⌋ green for two), shuffled by `seed`.
pub fn balanced_targets(n: usize, n_cubes: usize, seed: u64) -> Vec<Cube> {
    use rand::seq::SliceRandom;
    let cubes = Cube::first(n_cubes.max(1));
    let mut t: Vec<Cube> = (0..n).map(|i| cubes[i % cubes.len()]).collect();
    t.shuffle(&mut DemoStream::Targets.rng(seed));
    t
}

fn draw_mode(weights: &[f64; 4], rng: &mut impl Rng) -> ApproachMode {
    let total: f64 = weights.iter().sum();
    let mut u = rng.random_range(0.0..total);
    for (m, w) in ApproachMode::ALL.into_iter().zip(weights) {
        if u < *w {
            return m;
        }
        u -= w;
    }
    ApproachMode::Arc
}

/// Generates `n` successful demos with seed `seed` and the default configs.
///
/// Errors if the simulator fails, or [`Error::GaveUp`] if a demo still fails after
/// `max_attempts`.
pub fn make_demos(n: usize, seed: u64) -> Result<Vec<Demo>> {
    Ok(make_demos_report(
        &TwoBlockConfig::default(),
        &DemonstratorConfig::default(),
        n,
        seed,
        |_| {},
    )?
    .demos)
}

/// [`make_demos`] with explicit configs and a progress callback (called with the number of
/// finished demos), returning the plans and the failure count too.
pub fn make_demos_report(
    sim: &TwoBlockConfig,
    cfg: &DemonstratorConfig,
    n: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Result<MakeDemosReport> {
    cfg.validate()?;
    let mut env = TwoBlockEnv::new(sim.clone())?;
    let targets = balanced_targets(n, env.n_cubes(), seed);
    let mut report = MakeDemosReport {
        demos: Vec::with_capacity(n),
        plans: Vec::with_capacity(n),
        attempts: 0,
        failures: Vec::new(),
    };
    for (i, &target) in targets.iter().enumerate() {
        let mut rng = DemoStream::Demo(i).rng(seed);
        let mode = draw_mode(&cfg.mode_weights, &mut rng);
        let mut done = false;
        for _ in 0..cfg.max_attempts {
            let plan = DemoPlan::draw(cfg, target, mode, &mut rng);
            report.attempts += 1;
            let attempt = demonstrate(&mut env, cfg, &plan, &mut rng)?;
            if attempt.success {
                let mut demo = attempt.demo;
                demo.name = format!("demo_{i}");
                report.demos.push(demo);
                report.plans.push(plan);
                done = true;
                break;
            }
            report.failures.push(FailedAttempt {
                demo_index: i,
                plan,
                reason: attempt.failure.unwrap_or_default(),
            });
        }
        if !done {
            return Err(Error::GaveUp {
                demo_index: i,
                target: format!("{target:?}"),
                mode: mode.as_str().to_string(),
                attempts: cfg.max_attempts,
                last_failure: report
                    .failures
                    .last()
                    .map(|f| f.reason.clone())
                    .unwrap_or_default(),
            });
        }
        progress(i + 1);
    }
    Ok(report)
}

/// robomimic's `env_args` for our demos: `env_name`, `type` and the simulator config as
/// `env_kwargs`.
pub fn env_args(sim: &TwoBlockConfig, cfg: &DemonstratorConfig) -> serde_json::Value {
    serde_json::json!({
        "env_name": "TwoBlockPick",
        // robomimic's EnvType.ROBOSUITE_TYPE: the task follows robosuite's conventions; the
        // simulator is glmm-sim (rapier3d), named below.
        "type": 1,
        "simulator": "glmm-sim",
        "env_kwargs": sim,
        "demonstrator": cfg,
    })
}

/// The demos as a robomimic [`Dataset`] with a seeded 90/10 train/valid split.
pub fn to_dataset(
    demos: Vec<Demo>,
    sim: &TwoBlockConfig,
    cfg: &DemonstratorConfig,
    seed: u64,
) -> Result<Dataset> {
    let mut ds = Dataset::new(demos, env_args(sim, cfg));
    ds.split_train_valid(0.1, seed)?;
    Ok(ds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;

    #[test]
    fn streams_are_the_ones_the_demo_sets_were_made_with() {
        // The implicit reservation this names: targets on stream 0, demo i on stream i + 1.
        for (stream, id) in [
            (DemoStream::Targets, 0),
            (DemoStream::Demo(0), 1),
            (DemoStream::Demo(279), 280),
        ] {
            let mut expected = ChaCha8Rng::seed_from_u64(5);
            expected.set_stream(id);
            assert_eq!(stream.rng(5).next_u64(), expected.next_u64());
        }
    }

    #[test]
    fn balanced_targets_are_balanced_and_seeded() {
        let t = balanced_targets(281, 2, 5);
        assert_eq!(t.iter().filter(|c| **c == Cube::Red).count(), 141);
        assert_eq!(t, balanced_targets(281, 2, 5));
        assert_ne!(t, balanced_targets(281, 2, 6));
        for n_cubes in [3, 5] {
            let t = balanced_targets(280, n_cubes, 5);
            for (k, cube) in Cube::first(n_cubes).iter().enumerate() {
                let count = t.iter().filter(|c| *c == cube).count();
                // 280 = q·n + r: the first r cubes get one more.
                let expected = 280 / n_cubes + usize::from(k < 280 % n_cubes);
                assert_eq!(count, expected, "{n_cubes} cubes, cube {k}");
            }
        }
    }
}
