//! Diagnostics of the diffusion actor (issue 15; docs/GLMM_STUDY.md). Modes:
//! * `stats` — per-dimension statistics of the demos' actions;
//! * `offline DENOISER VAE [STEPS]` — error of the first sampled action against the demo's at the
//!   demos' own states, diffusion against the VAE;
//! * `infer CKPT T_A STEPS none|SCALE N ETA [ACTION_SCALING]` — unguided (or CFG) success on N
//!   evaluation rollouts of a denoiser checkpoint;
//! * `train EPOCHS EVAL_EVERY ACTION_SCALING T_A STEPS LR EMA N` — train a denoiser (scaling 0 =
//!   none, 1 = min–max to [−1, 1], 2 = z-score; EMA 0/1 with diffusion_policy's decay) and report
//!   the unguided success on N evaluation rollouts every EVAL_EVERY epochs.
//! * `libtrain EPOCHS EVAL_EVERY N_EVAL K LR BATCH T_A [P_UNCOND [SEED]]` — the same with the library's
//!   EMA and min–max action scaling, K noise-schedule steps, learning rate, batch size and the
//!   probability of the "no goal" token in training (trainer seed 12345 unless given).
//! `PROBE_CONFIG=configs/glmm_diffusion.json` instead of `PROBE_RUN` generates the config's demos.
//! Only success and action errors are read here, never legibility. The EMA here is hand-rolled (the
//! runs predate `TrainConfig::ema`): its decay is `1 − (1 + n)^−0.75` from the first step, n = steps
//! done, i.e. without the library's two warm-up steps of decay 0.

use std::path::PathBuf;

use glmm_models::{
    DdimConfig, Denoiser, DiffusionPolicy, DiffusionPolicyConfig, Guidance, TrainingSet, WindowConfig,
    load_trained,
};
use glmm_study::policies::Seeded;
use glmm_study::rollouts::{self, RolloutSeeds};
use glmm_study::{Resume, StudyConfig};

/// The seed-0 run of `configs/sweeps/glmm_diffusion_guidance.toml` (its config, demos and
/// checkpoints), from `PROBE_RUN`.
fn run_dir() -> PathBuf {
    PathBuf::from(std::env::var("PROBE_RUN").expect("PROBE_RUN: the seed-0 run folder"))
}

fn config() -> StudyConfig {
    if let Ok(p) = std::env::var("PROBE_CONFIG") {
        // a study config file (e.g. configs/glmm_diffusion.json): its demos are generated afresh
        let mut cfg: StudyConfig = serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
        cfg.out_dir = std::env::temp_dir().join(format!("probe-out-{}", std::process::id()));
        cfg.quiet = true;
        return cfg;
    }
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run_dir().join("sweep_run.json")).unwrap()).unwrap();
    let mut cfg: StudyConfig = serde_json::from_value(run["config"].clone()).unwrap();
    cfg.demos_path = Some(run_dir().join("demos.hdf5"));
    cfg.out_dir = std::env::temp_dir().join(format!("probe-out-{}", std::process::id()));
    cfg.quiet = true;
    cfg
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cfg = config();
    let mut resume = Resume::open(&cfg).unwrap();
    let demos = glmm_study::demos::obtain(&cfg, &study_kit::progress::bar(0, "", true), &mut resume).unwrap();
    match args[1].as_str() {
        "stats" => {
            let a = 4;
            let mut all: Vec<Vec<f64>> = vec![Vec::new(); a];
            for d in &demos.model_demos {
                for (i, v) in d.actions.iter().enumerate() {
                    all[i % a].push(*v);
                }
            }
            for (j, v) in all.iter().enumerate() {
                let n = v.len() as f64;
                let m = v.iter().sum::<f64>() / n;
                let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
                let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                println!("dim {j}: mean {m:.4} std {s:.4} min {lo:.4} max {hi:.4} n {n}");
            }
            println!("demos {} mean len {}", demos.model_demos.len(),
                demos.model_demos.iter().map(|d| d.actions.len() / 4).sum::<usize>() / demos.model_demos.len());
        }
        "infer" => {
            // infer CKPT TA STEPS GUIDE N ETA
            let ckpt = &args[2];
            let ta: usize = args[3].parse().unwrap();
            let steps: usize = args[4].parse().unwrap();
            let guidance = match args[5].as_str() {
                "none" => Guidance::None,
                s => Guidance::ClassifierFree { scale: s.parse().unwrap() },
            };
            let n: usize = args[6].parse().unwrap();
            let eta: f64 = args.get(7).map(|s| s.parse().unwrap()).unwrap_or(0.0);
            let den = load_trained::<Denoiser>(&PathBuf::from(ckpt)).unwrap();
            let pc = DiffusionPolicyConfig {
                sampler: DdimConfig { steps, eta, clip_sample: args.get(8).map(|s| s != "2").unwrap_or(true) },
                guidance,
                n_samples: 1,
                action_horizon: ta,
            };
            let scale_mode: usize = args.get(8).map(|s| s.parse().unwrap()).unwrap_or(0);
            let affine = affine_of(&demos.model_demos, scale_mode);
            let mut pol = Seeded::new(Unscale { inner: DiffusionPolicy::new(&den, None, None, pc).unwrap(), affine });
            let mut env = rollouts::study_env(&cfg).unwrap();
            let t = std::time::Instant::now();
            let rs = rollouts::run_rollouts(&mut env, &mut pol, n, cfg.horizon, RolloutSeeds::eval(cfg.seed, 3), None).unwrap();
            let ok_goal = rs.iter().filter(|r| r.goal_correct()).count();
            let lifted: Vec<_> = rs.iter().map(|r| r.lifted.map(|l| l as i64).unwrap_or(-1)).collect();
            println!("{ckpt} ta={ta} steps={steps} {} eta={eta}: success {:.3} goal-correct {:.3} ({:.0}s) lifted {:?}",
                args[5], rollouts::success_rate(&rs), ok_goal as f64 / n as f64, t.elapsed().as_secs_f64(), lifted);
        }
        "offline" => {
            // offline DENOISER_CKPT VAE_CKPT : first-action error of samples at demo states
            use rand::SeedableRng;
            let den = load_trained::<Denoiser>(&PathBuf::from(&args[2])).unwrap();
            let vae = load_trained::<glmm_models::Vae>(&PathBuf::from(&args[3])).unwrap();
            let steps: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(10);
            let pc = DiffusionPolicyConfig {
                sampler: DdimConfig { steps, eta: 0.0, clip_sample: true },
                ..Default::default()
            };
            let mut dp = DiffusionPolicy::new(&den, None, None, pc).unwrap();
            let mut vp = glmm_models::VaePolicy::new(&vae, glmm_models::VaePolicyConfig { action_horizon: 1 }).unwrap();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let (mut bias_d, mut bias_v) = ([0f64; 4], [0f64; 4]);
            let (mut mse_d, mut mse_v, mut near_d, mut near_v) = ([0f64; 4], [0f64; 4], 0f64, 0f64);
            let mut count = 0usize;
            let nsamp = 8;
            for (di, d) in demos.model_demos.iter().enumerate().step_by(7) {
                let t_len = d.actions.len() / 4;
                for t in (0..t_len).step_by(9) {
                    let obs = &d.obs[t * 29..(t + 1) * 29];
                    let a = &d.actions[t * 4..(t + 1) * 4];
                    let sd = dp.sample(obs, 0, nsamp, &mut rng).unwrap();
                    let (mut bd, mut bv) = (f64::INFINITY, f64::INFINITY);
                    for i in 0..nsamp {
                        let w = &sd[i * 40..i * 40 + 4];
                        let v = vp.sample_window(obs, 0, &mut rng).unwrap();
                        let (mut ed, mut ev) = (0.0, 0.0);
                        for j in 0..4 {
                            let e1 = w[j] as f64 - a[j];
                            let e2 = v[j] - a[j];
                            bias_d[j] += e1; bias_v[j] += e2;
                            mse_d[j] += e1 * e1; mse_v[j] += e2 * e2;
                            if j < 3 { ed += e1 * e1; ev += e2 * e2; }
                        }
                        bd = bd.min(ed); bv = bv.min(ev);
                    }
                    near_d += bd.sqrt(); near_v += bv.sqrt();
                    count += 1;
                }
                let _ = di;
            }
            let n = (count * nsamp) as f64;
            println!("windows {count} x {nsamp} samples (steps {steps})");
            for j in 0..4 {
                println!("dim {j}: diffusion bias {:+.4} rmse {:.4} | vae bias {:+.4} rmse {:.4}",
                    bias_d[j] / n, (mse_d[j] / n).sqrt(), bias_v[j] / n, (mse_v[j] / n).sqrt());
            }
            println!("nearest-of-{nsamp} xyz error: diffusion {:.4} vae {:.4}", near_d / count as f64, near_v / count as f64);
        }
        "train" => {
            // train EPOCHS EVAL_EVERY SCALE(0=none, 1=minmax) TA STEPS LR
            let epochs: usize = args[2].parse().unwrap();
            let every: usize = args[3].parse().unwrap();
            let scale_mode: usize = args[4].parse().unwrap();
            let ta: usize = args[5].parse().unwrap();
            let steps: usize = args[6].parse().unwrap();
            let lr: f64 = args[7].parse().unwrap();
            let affine = affine_of(&demos.model_demos, scale_mode);
            println!("affine {affine:?}");
            let mut md = demos.model_demos.clone();
            for d in &mut md {
                for (i, v) in d.actions.iter_mut().enumerate() {
                    let (a, b) = affine[i % 4];
                    *v = a * *v + b;
                }
            }
            let wc = WindowConfig { horizon: cfg.vae_model.horizon, action_dim: 4, n_goals: 2 };
            let set = TrainingSet::from_demos(&md, &demos.layout, &wc).unwrap();
            let dcfg = cfg.diffusion.clone().unwrap();
            let mut tc = dcfg.denoiser_training.train.clone();
            tc.adam.lr = lr;
            tc.seed = 12345;
            let mut trainer = glmm_models::Trainer::<Denoiser>::new(dcfg.denoiser.clone(), tc, &set).unwrap();
            let mut env = rollouts::study_env(&cfg).unwrap();
            let t0 = std::time::Instant::now();
            let nroll: usize = args.get(9).map(|s| s.parse().unwrap()).unwrap_or(20);
            let use_ema: bool = args.get(8).map(|s| s == "1").unwrap_or(false);
            let mut ema = trainer.model().params().deep_clone().unwrap();
            let mut step = 0u64;
            for e in 1..=epochs {
                let mut loss = 0.0;
                for _ in 0..100 {
                    loss += trainer.train_step(&set).unwrap()[0];
                    step += 1;
                    if use_ema {
                        let d = (1.0 - (1.0 + step as f64).powf(-0.75)).min(0.9999);
                        for (ev, v) in ema.vars().iter().zip(trainer.model().params().vars()) {
                            let t = ((ev.as_tensor() * d).unwrap() + (v.as_tensor() * (1.0 - d)).unwrap()).unwrap();
                            ev.set(&t).unwrap();
                        }
                    }
                }
                let rec = format!("{:.4}", loss / 100.0);
                if e % every == 0 {
                    let mut model = trainer.trained().unwrap();
                    if use_ema {
                        model.model = Denoiser::from_params(dcfg.denoiser.clone(), ema.deep_clone().unwrap()).unwrap();
                    }
                    let pc = DiffusionPolicyConfig {
                        sampler: DdimConfig { steps, eta: 0.0, clip_sample: scale_mode != 2 },
                        guidance: Guidance::None,
                        n_samples: 1,
                        action_horizon: ta,
                    };
                    let inner = DiffusionPolicy::new(&model, None, None, pc).unwrap();
                    let mut pol = Seeded::new(Unscale { inner, affine });
                    let rs = rollouts::run_rollouts(&mut env, &mut pol, nroll, cfg.horizon, RolloutSeeds::eval(cfg.seed, 3), None).unwrap();
                    println!("epoch {e} loss {} eval success {:.2} ({:.0}s)", rec, rollouts::success_rate(&rs), t0.elapsed().as_secs_f64());
                }
            }
            let out = format!("ckpt-{}-{}-{}-ema{}.safetensors", epochs, scale_mode, lr, use_ema as u8);
            if use_ema {
                for (v, e) in trainer.model().params().vars().iter().zip(ema.vars()) {
                    v.set(e.as_tensor()).unwrap();
                }
            }
            trainer.save_checkpoint(&PathBuf::from(&out)).unwrap();
            println!("saved {out}");
        }
        "libtrain" => {
            // libtrain EPOCHS EVAL_EVERY N_EVAL K LR BATCH TA [P_UNCOND [SEED]]: the library's own EMA
            // (`TrainConfig::ema`) and min–max scaling (`DenoiserConfig::action_scaling`, fitted on
            // the denoiser's windows as the study's `fit_action_scaling` does); K = training steps
            // of the noise schedule; unguided success on N_EVAL evaluation rollouts every
            // EVAL_EVERY epochs (the rule's reading), then the checkpoint is saved.
            let a: Vec<f64> = args[2..9].iter().map(|s| s.parse().unwrap()).collect();
            let (epochs, every, n_eval, k) = (a[0] as usize, a[1] as usize, a[2] as usize, a[3] as usize);
            let (lr, batch, ta) = (a[4], a[5] as usize, a[6] as usize);
            let wc = WindowConfig { horizon: cfg.vae_model.horizon, action_dim: 4, n_goals: 2 };
            let set = TrainingSet::from_demos(&demos.model_demos, &demos.layout, &wc).unwrap();
            let dcfg = cfg.diffusion.clone().unwrap();
            let mut den = dcfg.denoiser.clone();
            den.action_scaling = Some(glmm_models::ActionScaling::fit(&set).unwrap());
            den.schedule.steps = k;
            if let Some(p) = args.get(9) {
                den.p_uncond = p.parse().unwrap();
            }
            println!("scaling {:?}", den.action_scaling);
            let mut tc = dcfg.denoiser_training.train.clone();
            tc.adam.lr = lr;
            tc.batch_size = batch;
            tc.n_epochs = epochs;
            tc.seed = args.get(10).map(|s| s.parse().unwrap()).unwrap_or(12345);
            tc.ema = Some(glmm_models::EmaConfig::default());
            let mut trainer = glmm_models::Trainer::<Denoiser>::new(den, tc, &set).unwrap();
            let mut env = rollouts::study_env(&cfg).unwrap();
            let t0 = std::time::Instant::now();
            let pc = DiffusionPolicyConfig {
                sampler: DdimConfig { steps: 10.min(k), eta: 0.0, clip_sample: true },
                guidance: Guidance::None,
                n_samples: 1,
                action_horizon: ta,
            };
            let opts = glmm_models::FitOptions { eval_every: every, ..Default::default() };
            trainer
                .fit(&set, &opts, &mut (), |ctx| {
                    let model = ctx.trained()?;
                    let mut pol = Seeded::new(DiffusionPolicy::new(&model, None, None, pc.clone())?);
                    let rs = rollouts::run_rollouts(&mut env, &mut pol, n_eval, cfg.horizon, RolloutSeeds::eval(cfg.seed, 3), None)
                        .map_err(|e| glmm_models::Error::InvalidInput { what: "rollouts".into(), reason: e.to_string() })?;
                    let sr = rollouts::success_rate(&rs);
                    let goal = rs.iter().filter(|r| r.goal_correct()).count() as f64 / n_eval as f64;
                    println!("epoch {} loss {:.4} eval success {sr:.3} (goal-correct {goal:.3}) ({:.0}s)",
                        ctx.record.epoch, ctx.record.losses[0].1, t0.elapsed().as_secs_f64());
                    Ok::<_, glmm_models::Error>(Some(sr))
                })
                .unwrap();
            let out = format!("lib-{epochs}-k{k}-lr{lr}-b{batch}.safetensors");
            trainer.save_checkpoint(&PathBuf::from(&out)).unwrap();
            println!("saved {out} (EMA weights deployed by load_trained)");
        }
        _ => panic!("mode"),
    }
    let _ = std::fs::remove_dir_all(&cfg.out_dir);
    let _ = (TrainingSet::from_demos, WindowConfig::default());
}

struct Unscale<P> {
    inner: P,
    affine: [(f64, f64); 4],
}

impl<P: glmm_models::Policy> glmm_models::Policy for Unscale<P> {
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn act(&mut self, obs: &[f64], goal: usize, rng: &mut dyn rand::RngCore) -> glmm_models::Result<Vec<f64>> {
        let a = self.inner.act(obs, goal, rng)?;
        Ok(a.iter().enumerate().map(|(j, v)| (v - self.affine[j].1) / self.affine[j].0).collect())
    }
}

fn affine_of(demos: &[glmm_models::Demo], scale_mode: usize) -> [(f64, f64); 4] {
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let mut sum = [0f64; 4];
    let mut sq = [0f64; 4];
    let mut n = 0f64;
    for d in demos {
        for (i, v) in d.actions.iter().enumerate() {
            lo[i % 4] = lo[i % 4].min(*v);
            hi[i % 4] = hi[i % 4].max(*v);
            sum[i % 4] += v;
            sq[i % 4] += v * v;
            if i % 4 == 0 { n += 1.0; }
        }
    }
    std::array::from_fn(|j| match scale_mode {
        1 if hi[j] - lo[j] > 1e-9 => {
            let sc = 2.0 / (hi[j] - lo[j]);
            (sc, -1.0 - lo[j] * sc)
        }
        2 if j < 3 => {
            let m = sum[j] / n;
            let sd = (sq[j] / n - m * m).sqrt();
            (1.0 / sd, -m / sd)
        }
        _ => (1.0, 0.0),
    })
}
