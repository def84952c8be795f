//! The GLMM two-block study (Bronars & Xu, §5–6): demos → VAE, G-VAE, classifier → 100 rollouts
//! each → Tables 1–2, Figs. 3–4, `summary.json`.
//!
//! ```text
//! cargo run --release --example glmm_two_blocks -- [--out DIR] [--profile default|paper]
//!     [--seed N] [--n-rollouts N] [--proposals N] [--demos PATH] [--config FILE.json] [--quiet]
//! ```
//!
//! `--config` reads a whole `StudyConfig` as JSON instead of a profile (fields it omits take
//! `StudyConfig::default()`, the paper's values); the other flags override it.
//!
//! Running again into the same `--out` resumes the training from its checkpoints (an interrupted
//! `--profile paper` run loses at most one evaluation period); use a fresh `--out` to start over.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glmm_study::{self, Profile, StudyConfig};

const USAGE: &str = "usage: glmm_two_blocks [--out DIR] [--profile default|paper] [--seed N] \
                     [--n-rollouts N] [--proposals N] [--demos PATH] [--config FILE.json] [--quiet]";

fn main() -> Result<()> {
    // candle must have one compute pool on this 2-core machine: set before the first candle call.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: single-threaded at this point (nothing else has started yet).
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
    let mut args = std::env::args().skip(1);
    let (mut profile, mut out, mut seed, mut n_rollouts, mut proposals, mut demos, mut quiet) =
        (Profile::Default, None, None, None, None, None, false);
    let mut config_file: Option<PathBuf> = None;
    while let Some(a) = args.next() {
        let mut val = |name: &str| {
            args.next()
                .with_context(|| format!("{name} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(val("--out")?)),
            "--profile" => profile = val("--profile")?.parse()?,
            "--seed" => seed = Some(val("--seed")?.parse::<u64>().context("--seed")?),
            "--n-rollouts" => {
                n_rollouts = Some(
                    val("--n-rollouts")?
                        .parse::<usize>()
                        .context("--n-rollouts")?,
                )
            }
            "--proposals" => {
                proposals = Some(
                    val("--proposals")?
                        .parse::<usize>()
                        .context("--proposals")?,
                )
            }
            "--demos" => demos = Some(PathBuf::from(val("--demos")?)),
            "--config" => config_file = Some(PathBuf::from(val("--config")?)),
            "--quiet" => quiet = true,
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(());
            }
            other => bail!("unknown argument {other:?}\n{USAGE}"),
        }
    }
    let mut cfg = match &config_file {
        Some(p) => serde_json::from_slice::<StudyConfig>(
            &std::fs::read(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => StudyConfig::for_profile(profile),
    };
    cfg.quiet |= quiet;
    if demos.is_some() {
        cfg.demos_path = demos;
    }
    if let Some(o) = out {
        cfg.out_dir = o;
    }
    if let Some(s) = seed {
        cfg.seed = s;
    }
    if let Some(n) = n_rollouts {
        cfg.n_rollouts = n;
    }
    if let Some(n) = proposals {
        cfg.n_proposals = n;
    }
    let t0 = Instant::now();
    let summary = glmm_study::run(&cfg)?;
    if !quiet {
        println!(
            "orderings: GLMM most legible (p<0.01 vs both): {}, VAE success >= GLMM: {}",
            summary.orderings.glmm_most_legible_p01, summary.orderings.vae_success_ge_glmm
        );
        println!(
            "wrote {} ({:.1} s wall)",
            cfg.out_dir.join("summary.json").display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
