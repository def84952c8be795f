//! N environments stepped together ([`TwoBlockBatch`]): flat caller-owned buffers, no
//! allocation per step, Gymnasium's three autoreset modes ([`Autoreset`]: NEXT_STEP by default,
//! SAME_STEP, DISABLED) with deterministic reset seeds, and
//! disjoint chunks ([`TwoBlockBatch::step_chunks`]) a caller may run on threads. Sequential by
//! itself: this crate has no thread pool.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{TwoBlockConfig, TwoBlockEnv};
use crate::error::{Error, Result};
use crate::obs::obs_dim;
use crate::osc_position::{ACTION_DIM, check_action};

/// The reset seeds an environment of a [`TwoBlockBatch`] autoresets with after an explicit
/// reset with `seed`: the `u64`s of a ChaCha8 stream seeded with `seed`, in order (the first
/// autoreset takes the first). Use it to replay a batch with single [`TwoBlockEnv`]s.
pub fn autoreset_seeds(seed: u64) -> impl Iterator<Item = u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    std::iter::from_fn(move || Some(rng.next_u64()))
}

/// What a [`TwoBlockBatch`] does when an environment's episode ends (terminated or truncated):
/// Gymnasium's `AutoresetMode`. Every autoreset takes the next seed of [`autoreset_seeds`]`(s)`,
/// `s` the environment's last explicit reset seed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Autoreset {
    /// The step *after* the end resets the environment instead of stepping it: its action is
    /// ignored and the row reports the reset observation with reward 0 and every flag `false`.
    #[default]
    NextStep,
    /// The step that ends the episode resets the environment at once: the row reports the
    /// step's reward and flags with the reset observation, and [`BatchOut::final_obs`] (required
    /// in this mode) gets the episode's last observation.
    SameStep,
    /// No autoreset: the caller resets ended environments ([`TwoBlockBatch::reset_masked`]);
    /// stepping one that ended is [`Error::EpisodeEnded`], with nothing stepped.
    Disabled,
}

impl Autoreset {
    /// Gymnasium's name of the mode (`"next_step"`, `"same_step"`, `"disabled"`), the
    /// `AutoresetMode` enum's value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::NextStep => "next_step",
            Self::SameStep => "same_step",
            Self::Disabled => "disabled",
        }
    }

    /// The mode named by [`Self::as_str`]'s names (`None` for any other text).
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::NextStep, Self::SameStep, Self::Disabled]
            .into_iter()
            .find(|m| m.as_str() == name)
    }
}

/// One environment of the batch and its autoreset state.
#[derive(Debug)]
struct Slot {
    env: TwoBlockEnv,
    /// The last step ended the episode (terminated or truncated): the next step resets.
    needs_reset: bool,
    /// Where the autoreset seeds come from ([`autoreset_seeds`] of the last explicit seed).
    seeds: ChaCha8Rng,
}

impl Slot {
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        self.seeds = ChaCha8Rng::seed_from_u64(seed);
        self.needs_reset = false;
        self.env.reset(seed).write_flat(obs);
    }

    /// One step of this env under `mode`, `out` its rows (one each, `obs` one row of
    /// `obs_dim`; `final_obs` one row in [`Autoreset::SameStep`], which the batch checked).
    fn step(&mut self, action: &[f64; ACTION_DIM], mode: Autoreset, out: BatchOut<'_>) {
        if self.needs_reset && mode == Autoreset::NextStep {
            let seed = self.seeds.next_u64();
            self.needs_reset = false;
            self.env.reset(seed).write_flat(out.obs);
            out.reward[0] = 0.0;
            out.terminated[0] = false;
            out.truncated[0] = false;
            out.success[0] = false;
            return;
        }
        let r = self
            .env
            .step(action)
            .unwrap_or_else(|_| unreachable!("the batch checks every action first"));
        let terminated = r.success || r.info.failure.is_some();
        let truncated = r.info.truncated;
        out.reward[0] = r.reward;
        out.terminated[0] = terminated;
        out.truncated[0] = truncated;
        out.success[0] = r.success;
        let ended = terminated || truncated;
        match (mode, out.final_obs) {
            (Autoreset::SameStep, Some(final_obs)) if ended => {
                r.obs.write_flat(final_obs);
                let seed = self.seeds.next_u64();
                self.env.reset(seed).write_flat(out.obs);
            }
            _ => {
                r.obs.write_flat(out.obs);
                self.needs_reset = ended;
            }
        }
    }
}

/// Where [`TwoBlockBatch::step`] writes, one row per environment: `obs` is `n × obs_dim`
/// (row-major, [`crate::obs_layout`] order), the others have `n` entries each. `Default` is the
/// output of no environment (every slice empty).
#[derive(Debug, Default)]
pub struct BatchOut<'a> {
    /// Observations after the step, `n × obs_dim`, row-major.
    pub obs: &'a mut [f64],
    /// Rewards (1 on success, 0 otherwise, 0 on an autoreset step).
    pub reward: &'a mut [f64],
    /// `success || failure` (Gymnasium's `terminated`).
    pub terminated: &'a mut [bool],
    /// The horizon was reached (Gymnasium's `truncated`; both flags may be set on one step).
    pub truncated: &'a mut [bool],
    /// A cube was lifted and the step did not fail ([`super::StepResult::success`]).
    pub success: &'a mut [bool],
    /// [`Autoreset::SameStep`] only (required there, ignored otherwise): `n × obs_dim`; the row
    /// of an environment whose episode this step ended gets its last observation (its `obs` row
    /// holds the reset's); the other rows are left as they are.
    pub final_obs: Option<&'a mut [f64]>,
}

impl<'a> BatchOut<'a> {
    /// Checks every length against `n` environments of dimension `d` (and `final_obs`'s when
    /// `mode` needs it).
    fn check(&self, n: usize, d: usize, mode: Autoreset) -> Result<()> {
        if mode == Autoreset::SameStep {
            let found = self.final_obs.as_ref().map_or(0, |f| f.len());
            if found != n * d {
                return Err(Error::WrongLength {
                    what: "final_obs (required by the same-step autoreset)",
                    expected: n * d,
                    found,
                });
            }
        }
        let lens = [
            ("obs", self.obs.len(), n * d),
            ("reward", self.reward.len(), n),
            ("terminated", self.terminated.len(), n),
            ("truncated", self.truncated.len(), n),
            ("success", self.success.len(), n),
        ];
        for (what, found, expected) in lens {
            if found != expected {
                return Err(Error::WrongLength {
                    what,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }

    /// Splits off the first `k` rows: `(head, tail)`.
    fn split_at(self, k: usize, d: usize) -> (BatchOut<'a>, BatchOut<'a>) {
        let (o0, o1) = self.obs.split_at_mut(k * d);
        let (r0, r1) = self.reward.split_at_mut(k);
        let (te0, te1) = self.terminated.split_at_mut(k);
        let (tr0, tr1) = self.truncated.split_at_mut(k);
        let (s0, s1) = self.success.split_at_mut(k);
        let (f0, f1) = match self.final_obs {
            Some(f) => {
                let (f0, f1) = f.split_at_mut(k * d);
                (Some(f0), Some(f1))
            }
            None => (None, None),
        };
        (
            BatchOut {
                obs: o0,
                reward: r0,
                terminated: te0,
                truncated: tr0,
                success: s0,
                final_obs: f0,
            },
            BatchOut {
                obs: o1,
                reward: r1,
                terminated: te1,
                truncated: tr1,
                success: s1,
                final_obs: f1,
            },
        )
    }
}

/// Owned output buffers of one batch step and their [`BatchOut`] view, so a caller does not
/// have to hold six vectors ([`TwoBlockBatch::buffers`] sizes them for a batch). `final_obs` is
/// `n × obs_dim` NaNs when asked for (required by [`Autoreset::SameStep`]), else empty, and
/// [`Self::out`] then passes no `final_obs`.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchBuffers {
    /// `n × obs_dim` observations, row-major.
    pub obs: Vec<f64>,
    /// `n` rewards.
    pub reward: Vec<f64>,
    /// `n` terminated flags.
    pub terminated: Vec<bool>,
    /// `n` truncated flags.
    pub truncated: Vec<bool>,
    /// `n` success flags.
    pub success: Vec<bool>,
    /// `n × obs_dim` last observations (NaN until written), or empty.
    pub final_obs: Vec<f64>,
}

impl BatchBuffers {
    /// Buffers for `n` environments of `obs_dim`, with `final_obs` rows when `final_obs`.
    pub fn new(n: usize, obs_dim: usize, final_obs: bool) -> Self {
        Self {
            obs: vec![0.0; n * obs_dim],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            success: vec![false; n],
            final_obs: if final_obs {
                vec![f64::NAN; n * obs_dim]
            } else {
                Vec::new()
            },
        }
    }

    /// The view a step writes into.
    pub fn out(&mut self) -> BatchOut<'_> {
        BatchOut {
            obs: &mut self.obs,
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            success: &mut self.success,
            final_obs: (!self.final_obs.is_empty()).then_some(&mut self.final_obs[..]),
        }
    }
}

/// A contiguous run of a batch's environments with their actions and output rows, from
/// [`TwoBlockBatch::step_chunks`]: [`Self::run`] steps them, once. Chunks share nothing, so they
/// may run on different threads in any order with the same result; `run` takes `&mut self`, so a
/// pool that hands out `&mut` items (`lockstep::Pool::for_each(&mut chunks, BatchChunk::run)`)
/// or one that moves them (rayon's `into_par_iter().for_each(|mut c| c.run())`) both work.
#[derive(Debug)]
pub struct BatchChunk<'a> {
    slots: &'a mut [Slot],
    actions: &'a [[f64; ACTION_DIM]],
    out: BatchOut<'a>,
    obs_dim: usize,
    mode: Autoreset,
}

impl BatchChunk<'_> {
    /// The number of environments the chunk still steps (0 once it ran).
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// `true` when the chunk has no environment left to step: once it ran (a chunk of
    /// `step_chunks` starts with at least one).
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Steps the chunk's environments in order (cannot fail: the actions were checked) and
    /// gives them up: a second call steps nothing.
    pub fn run(&mut self) {
        let d = self.obs_dim;
        let mut out = std::mem::take(&mut self.out);
        let slots = std::mem::take(&mut self.slots);
        let actions = std::mem::take(&mut self.actions);
        for (slot, a) in slots.iter_mut().zip(actions) {
            let (row, rest) = out.split_at(1, d);
            slot.step(a, self.mode, row);
            out = rest;
        }
    }
}

/// `n` [`TwoBlockEnv`]s of one config, reset and stepped together into caller-owned flat
/// buffers (no allocation per step), with Gymnasium's **NEXT_STEP autoreset** by default: the
/// step after an environment's episode ended (terminated or truncated) resets it instead,
/// ignores its action, and reports the reset observation with reward 0 and every flag `false`.
/// The seed of that reset is the next of [`autoreset_seeds`]`(s)`, `s` the environment's last
/// explicit reset seed, so a batch replays exactly. [`Self::with_autoreset`] picks SAME_STEP or
/// DISABLED instead ([`Autoreset`]).
///
/// Each environment gives the bits a single `TwoBlockEnv` gives for the same seeds and actions
/// (the tests check it, autoresets included); how the batch is chunked does not matter.
///
/// ```
/// use glmm_sim::{BatchOut, TwoBlockBatch, TwoBlockConfig, obs_dim};
///
/// let n = 3;
/// let mut batch = TwoBlockBatch::new(TwoBlockConfig::default(), n)?;
/// let d = obs_dim(2);
/// let mut obs = vec![0.0; n * d];
/// batch.reset(&[10, 11, 12], &mut obs)?;
/// let (mut reward, mut term, mut trunc, mut success) =
///     (vec![0.0; n], vec![false; n], vec![false; n], vec![false; n]);
/// let actions = [0.0, 0.0, -1.0, -1.0].repeat(n); // n × 4, row-major
/// batch.step(&actions, BatchOut {
///     obs: &mut obs, reward: &mut reward, terminated: &mut term,
///     truncated: &mut trunc, success: &mut success, final_obs: None,
/// })?;
/// assert!(term.iter().all(|t| !t));
/// # Ok::<(), glmm_sim::Error>(())
/// ```
#[derive(Debug)]
pub struct TwoBlockBatch {
    slots: Vec<Slot>,
    obs_dim: usize,
    /// The checked actions of the current step (reused: no allocation per step).
    actions: Vec<[f64; ACTION_DIM]>,
    autoreset: Autoreset,
}

impl TwoBlockBatch {
    /// `n` environments of `cfg` (each built by [`TwoBlockEnv::new`], so in the state of
    /// `reset(0)`; call [`Self::reset`] first). `n = 0` is [`Error::InvalidConfig`].
    pub fn new(cfg: TwoBlockConfig, n: usize) -> Result<Self> {
        if n == 0 {
            return Err(Error::InvalidConfig {
                field: "n_envs",
                reason: "a batch needs at least one environment, got 0".into(),
            });
        }
        let obs_dim = obs_dim(cfg.n_cubes());
        let slots = (0..n)
            .map(|_| {
                Ok(Slot {
                    env: TwoBlockEnv::new(cfg.clone())?,
                    needs_reset: false,
                    seeds: ChaCha8Rng::seed_from_u64(0),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            slots,
            obs_dim,
            actions: vec![[0.0; ACTION_DIM]; n],
            autoreset: Autoreset::NextStep,
        })
    }

    /// The batch with autoreset mode `mode` (NEXT_STEP when not set).
    pub fn with_autoreset(mut self, mode: Autoreset) -> Self {
        self.autoreset = mode;
        self
    }

    /// The autoreset mode.
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }

    /// The number of environments.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Output buffers for a step of this batch (with `final_obs` rows in
    /// [`Autoreset::SameStep`]).
    pub fn buffers(&self) -> BatchBuffers {
        BatchBuffers::new(
            self.len(),
            self.obs_dim,
            self.autoreset == Autoreset::SameStep,
        )
    }

    /// Always `false`: a batch has at least one environment.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The length of one observation row, [`obs_dim`]`(n_cubes)`.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The environments, in order (read-only: goals, poses, config).
    pub fn envs(&self) -> impl ExactSizeIterator<Item = &TwoBlockEnv> {
        self.slots.iter().map(|s| &s.env)
    }

    /// Environment `i` (`None` past the end).
    pub fn env(&self, i: usize) -> Option<&TwoBlockEnv> {
        self.slots.get(i).map(|s| &s.env)
    }

    /// Whether environment `i`'s episode has ended and it was not reset since (so its next step
    /// autoresets with NEXT_STEP, or is refused with DISABLED; never `true` with SAME_STEP).
    pub fn needs_reset(&self, i: usize) -> Option<bool> {
        self.slots.get(i).map(|s| s.needs_reset)
    }

    /// Resets environment `i` with `seeds[i]` (restarting its autoreset seed stream) and writes
    /// the observations into `obs_out` (`n × obs_dim`). A wrong length is
    /// [`Error::WrongLength`], with nothing reset.
    pub fn reset(&mut self, seeds: &[u64], obs_out: &mut [f64]) -> Result<()> {
        self.reset_masked(seeds, None, obs_out)
    }

    /// As [`Self::reset`], but only the environments whose `mask` entry is `true` (the others'
    /// rows of `obs_out` are left as they are). `mask = None` resets all.
    pub fn reset_masked(
        &mut self,
        seeds: &[u64],
        mask: Option<&[bool]>,
        obs_out: &mut [f64],
    ) -> Result<()> {
        let (n, d) = (self.slots.len(), self.obs_dim);
        for (what, found, expected) in [
            ("seeds", seeds.len(), n),
            ("obs_out", obs_out.len(), n * d),
            ("reset mask", mask.map_or(n, <[bool]>::len), n),
        ] {
            if found != expected {
                return Err(Error::WrongLength {
                    what,
                    expected,
                    found,
                });
            }
        }
        for (i, (slot, row)) in self.slots.iter_mut().zip(obs_out.chunks_mut(d)).enumerate() {
            if mask.is_none_or(|m| m[i]) {
                slot.reset(seeds[i], row);
            }
        }
        Ok(())
    }

    /// Steps every environment (or autoresets it, see [`TwoBlockBatch`]) with its row of
    /// `actions` (`n × 4`, row-major) and writes the results into `out`. A wrong length, a
    /// NaN/∞ action anywhere, or (DISABLED) an environment whose episode ended, is an error with
    /// no environment changed.
    pub fn step(&mut self, actions: &[f64], out: BatchOut<'_>) -> Result<()> {
        let n = self.slots.len();
        for mut chunk in self.step_chunks(actions, out, n)? {
            chunk.run();
        }
        Ok(())
    }

    /// [`Self::step`] split into chunks of `chunk_size` environments (the last may be shorter;
    /// 0 is taken as 1): checks everything first (the same errors, nothing changed), then gives
    /// the disjoint chunks, each to be [`BatchChunk::run`] once, on any thread. Chunks that are
    /// not run leave their environments unstepped and their output rows unwritten.
    pub fn step_chunks<'a>(
        &'a mut self,
        actions: &[f64],
        out: BatchOut<'a>,
        chunk_size: usize,
    ) -> Result<impl ExactSizeIterator<Item = BatchChunk<'a>> + 'a> {
        let (n, d) = (self.slots.len(), self.obs_dim);
        if actions.len() != n * ACTION_DIM {
            return Err(Error::WrongLength {
                what: "actions",
                expected: n * ACTION_DIM,
                found: actions.len(),
            });
        }
        out.check(n, d, self.autoreset)?;
        if self.autoreset == Autoreset::Disabled
            && let Some(index) = self.slots.iter().position(|s| s.needs_reset)
        {
            return Err(Error::EpisodeEnded { index });
        }
        for (i, (a, row)) in self
            .actions
            .iter_mut()
            .zip(actions.chunks_exact(ACTION_DIM))
            .enumerate()
        {
            *a = check_action(row).map_err(|e| match e {
                Error::NonFinite { value, index, .. } => Error::NonFinite {
                    what: "actions",
                    index: i * ACTION_DIM + index,
                    value,
                },
                e => e,
            })?;
        }
        let k = chunk_size.max(1);
        let mode = self.autoreset;
        let mut rest = Some(out);
        let chunks =
            self.slots
                .chunks_mut(k)
                .zip(self.actions.chunks(k))
                .map(move |(slots, actions)| {
                    let (head, tail) = rest
                        .take()
                        .unwrap_or_else(|| unreachable!("one output part per chunk"))
                        .split_at(slots.len(), d);
                    rest = Some(tail);
                    BatchChunk {
                        slots,
                        actions,
                        out: head,
                        obs_dim: d,
                        mode,
                    }
                });
        Ok(chunks)
    }
}

#[cfg(test)]
mod tests {
    use rand::Rng;

    use super::*;
    use crate::two_block::TableContact;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// A short horizon, so episodes end (truncation) and autoresets happen within the test.
    fn short(n_cubes: usize) -> TwoBlockConfig {
        TwoBlockConfig {
            horizon: 7,
            ..TwoBlockConfig::with_goals(n_cubes, "n_cubes").unwrap()
        }
    }

    /// The batch in `mode` against `n` single envs on the same seeds and actions, step for step,
    /// bit for bit, with the single envs reset by hand as the mode prescribes (DISABLED: the test
    /// resets ended envs with a mask, with seeds of its own).
    fn batch_matches_single_envs(
        cfg: TwoBlockConfig,
        mode: Autoreset,
        n: usize,
        chunk: usize,
        steps: usize,
    ) {
        let d = obs_dim(cfg.n_cubes());
        let mut batch = TwoBlockBatch::new(cfg.clone(), n)
            .unwrap()
            .with_autoreset(mode);
        assert_eq!(batch.autoreset(), mode);
        let mut singles: Vec<_> = (0..n)
            .map(|_| TwoBlockEnv::new(cfg.clone()).unwrap())
            .collect();
        let seeds: Vec<u64> = (0..n as u64).map(|i| 100 + i).collect();
        let mut streams: Vec<_> = seeds.iter().map(|&s| autoreset_seeds(s)).collect();
        let mut b = BatchBuffers::new(n, d, true);
        batch.reset(&seeds, &mut b.obs).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            assert_eq!(
                bits(&e.reset(seeds[i]).to_flat()),
                bits(&b.obs[i * d..][..d])
            );
        }
        let mut done = vec![false; n];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut resets = 0;
        for t in 0..steps {
            if mode == Autoreset::Disabled && done.iter().any(|&x| x) {
                // The caller's reset of the ended envs only, with its own seeds.
                let fresh: Vec<u64> = (0..n as u64).map(|i| 1000 + 10 * t as u64 + i).collect();
                let before = b.obs.clone();
                batch.reset_masked(&fresh, Some(&done), &mut b.obs).unwrap();
                for i in 0..n {
                    let row = &b.obs[i * d..][..d];
                    if done[i] {
                        let o = singles[i].reset(fresh[i]);
                        assert_eq!(bits(&o.to_flat()), bits(row), "masked reset env {i}");
                        assert_eq!(batch.needs_reset(i), Some(false));
                        resets += 1;
                        done[i] = false;
                    } else {
                        assert_eq!(bits(&before[i * d..][..d]), bits(row), "unmasked row {i}");
                    }
                }
            }
            let actions: Vec<f64> = (0..n * 4).map(|_| rng.random_range(-1.2..1.2)).collect();
            b.final_obs.fill(f64::NAN);
            for mut c in batch.step_chunks(&actions, b.out(), chunk).unwrap() {
                c.run();
            }
            for i in 0..n {
                let row = &b.obs[i * d..][..d];
                let final_row = &b.final_obs[i * d..][..d];
                if done[i] {
                    assert_eq!(
                        mode,
                        Autoreset::NextStep,
                        "only NEXT_STEP steps an ended env"
                    );
                    resets += 1;
                    let o = singles[i].reset(streams[i].next().unwrap());
                    assert_eq!(bits(&o.to_flat()), bits(row), "autoreset env {i} t {t}");
                    assert_eq!(b.reward[i].to_bits(), 0.0f64.to_bits());
                    assert!(!b.terminated[i] && !b.truncated[i] && !b.success[i]);
                    done[i] = false;
                    continue;
                }
                let r = singles[i].step(&actions[i * 4..][..4]).unwrap();
                let term = r.success || r.info.failure.is_some();
                let ended = term || r.info.truncated;
                assert_eq!(r.reward.to_bits(), b.reward[i].to_bits());
                assert_eq!(term, b.terminated[i]);
                assert_eq!(r.info.truncated, b.truncated[i]);
                assert_eq!(r.success, b.success[i]);
                if mode == Autoreset::SameStep && ended {
                    resets += 1;
                    assert_eq!(
                        bits(&r.obs.to_flat()),
                        bits(final_row),
                        "final env {i} t {t}"
                    );
                    let o = singles[i].reset(streams[i].next().unwrap());
                    assert_eq!(
                        bits(&o.to_flat()),
                        bits(row),
                        "same-step reset env {i} t {t}"
                    );
                    assert_eq!(batch.needs_reset(i), Some(false));
                    continue;
                }
                assert_eq!(bits(&r.obs.to_flat()), bits(row), "env {i} t {t}");
                assert!(
                    final_row.iter().all(|x| x.is_nan()),
                    "final_obs row {i} untouched"
                );
                done[i] = ended;
                assert_eq!(batch.needs_reset(i), Some(done[i]));
            }
        }
        assert!(resets >= n, "{resets} resets");
    }

    /// `run` takes `&mut self` (a pool may hand out `&mut` chunks) and steps a chunk once: the
    /// second call steps nothing and writes nothing.
    #[test]
    fn a_chunk_runs_once() {
        let mut batch = TwoBlockBatch::new(short(2), 3).unwrap();
        let d = batch.obs_dim();
        let mut b = BatchBuffers::new(3, d, true);
        batch.reset(&[0, 1, 2], &mut b.obs).unwrap();
        let mut chunks: Vec<_> = batch.step_chunks(&[0.1; 12], b.out(), 2).unwrap().collect();
        assert_eq!(
            chunks.iter().map(BatchChunk::len).collect::<Vec<_>>(),
            [2, 1]
        );
        for c in &mut chunks {
            c.run();
            assert!(c.is_empty());
            c.run();
        }
        drop(chunks);
        for i in 0..3 {
            assert_eq!(batch.env(i).unwrap().steps_taken(), 1, "env {i}");
        }
    }

    /// A caller may move the batch, and its chunks, to other threads.
    #[test]
    fn batch_and_chunks_are_send() {
        fn send<T: Send>() {}
        send::<TwoBlockBatch>();
        send::<BatchChunk<'static>>();
    }

    #[test]
    fn batch_is_n_single_envs_bit_for_bit_with_autoreset() {
        batch_matches_single_envs(short(2), Autoreset::NextStep, 4, 4, 20);
    }

    #[test]
    fn same_step_autoreset_is_n_single_envs_bit_for_bit() {
        batch_matches_single_envs(short(2), Autoreset::SameStep, 4, 4, 20);
    }

    #[test]
    fn disabled_autoreset_is_n_single_envs_reset_by_the_caller() {
        batch_matches_single_envs(short(2), Autoreset::Disabled, 4, 4, 20);
    }

    #[test]
    fn any_chunking_gives_the_same_bits() {
        for mode in [
            Autoreset::NextStep,
            Autoreset::SameStep,
            Autoreset::Disabled,
        ] {
            for chunk in [0, 1, 3, 5] {
                batch_matches_single_envs(short(3), mode, 5, chunk, 12);
            }
        }
    }

    #[test]
    fn mode_names_are_gymnasiums() {
        for (m, name) in [
            (Autoreset::NextStep, "next_step"),
            (Autoreset::SameStep, "same_step"),
            (Autoreset::Disabled, "disabled"),
        ] {
            assert_eq!(m.as_str(), name);
            assert_eq!(Autoreset::from_name(name), Some(m));
        }
        assert_eq!(Autoreset::from_name("NEXT_STEP"), None);
        assert_eq!(Autoreset::default(), Autoreset::NextStep);
    }

    #[test]
    fn disabled_refuses_an_ended_env_and_same_step_needs_final_obs() {
        let cfg = short(2);
        let d = obs_dim(2);
        let mut batch = TwoBlockBatch::new(cfg.clone(), 2)
            .unwrap()
            .with_autoreset(Autoreset::Disabled);
        let mut b = BatchBuffers::new(2, d, true);
        batch.reset(&[1, 2], &mut b.obs).unwrap();
        let a = [0.0; 8];
        for _ in 0..cfg.horizon {
            batch.step(&a, b.out()).unwrap();
        }
        assert!(b.truncated.iter().all(|&t| t));
        let before = (b.obs.clone(), batch.env(0).unwrap().steps_taken());
        let e = batch.step(&a, b.out()).unwrap_err();
        assert!(matches!(e, Error::EpisodeEnded { index: 0 }), "{e}");
        assert!(
            e.to_string().contains("environment 0's episode has ended"),
            "{e}"
        );
        assert_eq!((b.obs.clone(), batch.env(0).unwrap().steps_taken()), before);
        // Resetting only env 0 still leaves env 1 ended.
        batch
            .reset_masked(&[3, 4], Some(&[true, false]), &mut b.obs)
            .unwrap();
        let e = batch.step(&a, b.out()).unwrap_err();
        assert!(matches!(e, Error::EpisodeEnded { index: 1 }), "{e}");

        let mut same = TwoBlockBatch::new(cfg, 2)
            .unwrap()
            .with_autoreset(Autoreset::SameStep);
        same.reset(&[1, 2], &mut b.obs).unwrap();
        let out = BatchOut {
            final_obs: None,
            ..b.out()
        };
        let e = same.step(&a, out).unwrap_err();
        assert!(
            matches!(e, Error::WrongLength { expected, found: 0, .. } if expected == 2 * d),
            "{e}"
        );
        assert_eq!(same.env(0).unwrap().steps_taken(), 0);
    }

    #[test]
    fn terminated_by_table_contact_autoresets() {
        // Straight down with the table contact ending the episode: a failure, so terminated.
        let cfg = TwoBlockConfig {
            horizon: 60,
            min_tcp_height: -0.2,
            ..TwoBlockConfig::default()
        };
        assert_eq!(cfg.table_contact.mode, TableContact::EndEpisode);
        let mut batch = TwoBlockBatch::new(cfg.clone(), 2).unwrap();
        let d = batch.obs_dim();
        let mut b = BatchBuffers::new(2, d, true);
        batch.reset(&[1, 2], &mut b.obs).unwrap();
        let down = [0.0, 0.0, -1.0, 1.0].repeat(2);
        let mut ended = None;
        for t in 0..60 {
            batch.step(&down, b.out()).unwrap();
            if b.terminated[0] {
                assert!(!b.success[0] && b.reward[0] == 0.0);
                ended = Some(t);
                break;
            }
        }
        let Some(_) = ended else {
            panic!("the arm never reached the table")
        };
        batch.step(&down, b.out()).unwrap();
        let mut single = TwoBlockEnv::new(cfg).unwrap();
        let o = single.reset(autoreset_seeds(1).next().unwrap());
        assert_eq!(bits(&o.to_flat()), bits(&b.obs[..d]));
        assert!(!b.terminated[0]);
    }

    #[test]
    fn bad_input_is_a_typed_error_and_changes_nothing() {
        assert!(matches!(
            TwoBlockBatch::new(TwoBlockConfig::default(), 0),
            Err(Error::InvalidConfig {
                field: "n_envs",
                ..
            })
        ));
        let mut batch = TwoBlockBatch::new(TwoBlockConfig::default(), 2).unwrap();
        let d = batch.obs_dim();
        let mut b = BatchBuffers::new(2, d, true);
        assert!(matches!(
            batch.reset(&[1], &mut b.obs),
            Err(Error::WrongLength {
                what: "seeds",
                expected: 2,
                found: 1
            })
        ));
        batch.reset(&[1, 2], &mut b.obs).unwrap();
        let before = b.obs.clone();
        assert!(matches!(
            batch.step(&[0.0; 7], b.out()),
            Err(Error::WrongLength {
                what: "actions",
                expected: 8,
                found: 7
            })
        ));
        let mut a = [0.0; 8];
        a[6] = f64::NAN;
        let e = batch.step(&a, b.out()).unwrap_err();
        assert!(matches!(
            e,
            Error::NonFinite {
                what: "actions",
                index: 6,
                ..
            }
        ));
        assert_eq!(e.to_string(), "actions[6] is not finite (NaN)");
        let mut short_reward = [0.0; 1];
        let e = batch
            .step(
                &[0.0; 8],
                BatchOut {
                    obs: &mut b.obs,
                    reward: &mut short_reward,
                    terminated: &mut b.terminated,
                    truncated: &mut b.truncated,
                    success: &mut b.success,
                    final_obs: None,
                },
            )
            .unwrap_err();
        assert!(matches!(e, Error::WrongLength { what: "reward", .. }));
        assert_eq!(bits(&b.obs), bits(&before));
        assert!(batch.envs().all(|e| e.steps_taken() == 0));
    }

    #[test]
    fn reset_masked_resets_only_the_masked_envs() {
        let mut batch = TwoBlockBatch::new(TwoBlockConfig::default(), 2).unwrap();
        let d = batch.obs_dim();
        let mut b = BatchBuffers::new(2, d, true);
        batch.reset(&[1, 2], &mut b.obs).unwrap();
        batch.step(&[0.5; 8], b.out()).unwrap();
        let kept = b.obs[d..].to_vec();
        batch
            .reset_masked(&[3, 4], Some(&[true, false]), &mut b.obs)
            .unwrap();
        assert_eq!(bits(&b.obs[d..]), bits(&kept));
        assert_eq!(batch.env(0).unwrap().steps_taken(), 0);
        assert_eq!(batch.env(1).unwrap().steps_taken(), 1);
    }
}
