//! The GLMM two-block study (Bronars & Xu, §5–6): demos → VAE, G-VAE, classifier → 100 rollouts
//! each → Tables 1–2, Figs. 3–4, `summary.json`.
//!
//! ```text
//! cargo run --release --example glmm_two_blocks -- [--out DIR] [--profile default|paper]
//!     [--seed N] [--goals N] [--n-rollouts N] [--proposals N] [--demos PATH] [--config FILE.json]
//!     [--jobs N] [--checkpoints-from DIR] [--quiet]
//! ```
//!
//! `--goals N` (2 ..= 5) runs the study with N cubes (docs/GLMM_STUDY.md, "Beyond two blocks"):
//! the pre-registered row of N cubes, the classifier over N classes, the G-VAE's one-hot of N, and
//! the models' observation width `9 + 10 · N`.
//!
//! `--config` reads a whole `StudyConfig` as JSON instead of a profile (fields it omits take
//! `StudyConfig::default()`, the paper's values); the other flags override it. `--help` lists
//! every flag and its default.
//!
//! `--jobs N` (default: every core) runs that many jobs at a time; the output files do not depend
//! on it (only `timings.json`).
//!
//! Running again into the same `--out` resumes the training from its checkpoints (an interrupted
//! `--profile paper` run loses at most one evaluation period); use a fresh `--out` to start over.
//! A run whose configuration (any field but `--out` and `--quiet`) or demos differ from the
//! folder's `fingerprint.json` is refused with the field's name.
//!
//! `--checkpoints-from DIR` starts a fresh `--out` from the trained models of the finished run in
//! DIR when the configurations differ only in what the test rollouts roll out (the diffusion
//! actor's guidance lists and best-of-N; `glmm_study::CheckpointSource`): no model trains again,
//! and `checkpoints_from.json` records the copy.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use legible::glmm_study::{Profile, StudyConfig};

/// The GLMM two-block study: demos, VAE / G-VAE / classifier training, rollouts, tables, figures.
#[derive(Parser, Debug)]
#[command(name = "glmm_two_blocks")]
struct Args {
    /// Output directory; running again into it with the same configuration resumes training
    /// from its checkpoints (another configuration is refused)
    /// [default: results/glmm_two_blocks, or the config file's].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Budget profile ("default": the ten-minute budget; "paper": the paper's).
    #[arg(long, default_value = "default")]
    profile: Profile,
    /// Master seed [default: 0, or the config file's].
    #[arg(long)]
    seed: Option<u64>,
    /// Number of goals (cubes), 2 ..= 5: the scene becomes the pre-registered row of that many
    /// cubes (unless the config file names a layout) and every model's widths follow
    /// [default: 2, or the config file's].
    #[arg(long)]
    goals: Option<usize>,
    /// Test rollouts per algorithm [default: the profile's (100)].
    #[arg(long)]
    n_rollouts: Option<usize>,
    /// GLMM proposals per planning step N [default: the profile's (64)].
    #[arg(long)]
    proposals: Option<usize>,
    /// Load the demonstrations from this robomimic HDF5 file instead of generating them.
    #[arg(long)]
    demos: Option<PathBuf>,
    /// Read the whole StudyConfig from this JSON file instead of a profile (omitted fields take
    /// the paper's values); the other flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Jobs at a time, each on one core: the G-VAE trains beside the VAE and the classifier,
    /// the algorithms' rollouts run concurrently. Results do not depend on it
    /// [default: the number of cores].
    #[arg(long)]
    jobs: Option<usize>,
    /// Take the trained models of the finished run in this folder (its configuration may differ
    /// only in the diffusion actor's guidance lists and best-of-N) instead of training.
    #[arg(long, value_name = "DIR")]
    checkpoints_from: Option<PathBuf>,
    /// No progress bars or printed tables.
    #[arg(long)]
    quiet: bool,
}

fn main() -> Result<()> {
    // SAFETY: the first statement of main, before any other thread exists.
    unsafe { legible::glmm_models::set_single_compute_thread() };
    let args = Args::parse();
    let mut cfg = match &args.config {
        Some(p) => serde_json::from_slice::<StudyConfig>(
            &std::fs::read(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => StudyConfig::for_profile(args.profile),
    };
    cfg.quiet |= args.quiet;
    if args.demos.is_some() {
        cfg.demos_path = args.demos;
    }
    if let Some(o) = args.out {
        cfg.out_dir = o;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(n) = args.n_rollouts {
        cfg.n_rollouts = n;
    }
    match args.goals {
        Some(n) => cfg.set_goals(n)?,
        None => cfg.resolve_goals()?,
    }
    if let Some(n) = args.proposals {
        cfg.n_proposals = n;
    }
    if let Some(from) = &args.checkpoints_from {
        let source = legible::glmm_study::CheckpointSource::open(from)?;
        match source.copy_into(&cfg)? {
            Some(r) => println!(
                "took {} checkpoints from {} (differing in: {})",
                r.files.len(),
                r.from.display(),
                r.differences
                    .iter()
                    .map(|d| d.field.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => println!(
                "{} already has a fingerprint: resuming it, nothing copied",
                cfg.out_dir.display()
            ),
        }
    }
    let t0 = Instant::now();
    let opts = legible::glmm_study::RunOptions {
        jobs: args.jobs.unwrap_or(0),
    };
    let summary = legible::glmm_study::run_with(&cfg, &opts, &|_| Box::new(()))?;
    if !args.quiet {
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
